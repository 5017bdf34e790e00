//! Cross-module tests: the husky recording's schemas and messages, round trips
//! of every standard definition, truncations, and random bytes.

use super::definitions::{ROS1_DEFINITIONS, ROS2_DEFINITIONS};
use super::msgdef::{ArrayLen, BaseType, Dialect, MessageDef, Primitive};
use super::*;
use rovmap_test_support::SplitMix64 as Rng;

fn hex(s: &str) -> Vec<u8> {
    (0..s.len() / 2).map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).unwrap()).collect()
}

/// Lengths that exercise alignment: strings of 0, 1, 3 bytes, odd arrays.
const LENGTHS: [usize; 6] = [0, 1, 3, 2, 5, 7];

/// Builds a value of `def` with varied contents, shaped as a decoder would produce it.
fn sample(schema: &Schema, def: &MessageDef, rng: &mut Rng) -> Value {
    Value::Struct(
        def.fields
            .iter()
            .map(|f| {
                let count = |rng: &mut Rng| match f.ty.array {
                    Some(ArrayLen::Fixed(n)) => n,
                    Some(ArrayLen::Bounded(b)) => LENGTHS[rng.below(6)].min(b),
                    Some(ArrayLen::Unbounded) => LENGTHS[rng.below(6)],
                    None => 1,
                };
                let v = match (f.ty.base, f.ty.array) {
                    (BaseType::Primitive(p), Some(_)) if p.is_byte_like() => {
                        let n = count(rng);
                        Value::Bytes((0..n).map(|_| rng.next_u64() as u8).collect())
                    }
                    (base, Some(_)) => {
                        let n = count(rng);
                        Value::Array((0..n).map(|_| single(schema, base, rng)).collect())
                    }
                    (base, None) => single(schema, base, rng),
                };
                (f.name.clone(), v)
            })
            .collect(),
    )
}

fn single(schema: &Schema, base: BaseType, rng: &mut Rng) -> Value {
    let ros1 = schema.dialect() == Dialect::Ros1;
    match base {
        BaseType::Message(id) => sample(schema, schema.message(id).unwrap(), rng),
        BaseType::Primitive(p) => match p {
            Primitive::Bool => Value::Bool(rng.next_u64() & 1 == 1),
            Primitive::Byte if ros1 => Value::Int(rng.next_u64() as i8 as i64),
            Primitive::Byte | Primitive::Char | Primitive::UInt8 => Value::UInt(rng.next_u64() as u8 as u64),
            Primitive::Int8 => Value::Int(rng.next_u64() as i8 as i64),
            Primitive::Int16 => Value::Int(rng.next_u64() as i16 as i64),
            Primitive::UInt16 => Value::UInt(rng.next_u64() as u16 as u64),
            Primitive::Int32 => Value::Int(rng.next_u64() as i32 as i64),
            Primitive::UInt32 => Value::UInt(rng.next_u64() as u32 as u64),
            Primitive::Int64 => Value::Int(rng.next_u64() as i64),
            Primitive::UInt64 => Value::UInt(rng.next_u64()),
            Primitive::Float32 => Value::Float((rng.next_u64() as i16) as f64 / 8.0),
            Primitive::Float64 => Value::Float((rng.next_u64() as i64) as f64 / 1e9),
            Primitive::String | Primitive::WString => {
                let n = LENGTHS[rng.below(6)];
                Value::String((0..n).map(|i| if i == 1 { 'é' } else { (b'a' + rng.below(26) as u8) as char }).collect())
            }
            Primitive::Time => Value::record([
                ("sec", Value::UInt(rng.next_u64() as u32 as u64)),
                ("nsec", Value::UInt(rng.below(1_000_000_000) as u64)),
            ]),
            Primitive::Duration => Value::record([
                ("sec", Value::Int(rng.next_u64() as i32 as i64)),
                ("nsec", Value::Int(rng.next_u64() as i32 as i64)),
            ]),
        },
    }
}

/// Every prefix of a valid message fails, never panics, and names a field.
fn check_truncations(encoding: &str, bytes: &[u8], decode: impl Fn(&[u8]) -> Result<Value, WireError>) {
    for cut in 0..bytes.len() {
        let e = decode(&bytes[..cut]).expect_err("a truncated message must not decode");
        let text = e.to_string();
        assert!(text.starts_with(&format!("{encoding}: ")), "{text}");
        if encoding == "cdr" && cut < 4 {
            assert!(text.contains("encapsulation header"), "{text}");
        } else {
            assert!(!e.path.is_empty() && text.contains(&format!("field `{}`", e.path)), "{text}");
        }
    }
}

/// `value` through ROS 1 serialization and back; with `truncations`, every
/// cut-off of its bytes refused too.
fn assert_ros1_round_trip(schema: &Schema, value: &Value, name: &str, truncations: bool) {
    let bytes = encode_ros1(schema, value).unwrap();
    assert_eq!(decode_ros1(schema, &bytes).unwrap(), *value, "{name} ros1");
    if truncations {
        check_truncations("ros1", &bytes, |b| decode_ros1(schema, b));
    }
}

#[test]
fn round_trip_every_ros2_definition() {
    for_each_sample(ROS2_DEFINITIONS, parse_ros2msg, 0x9e37_79b9_7f4a_7c15, |schema, value, name, _, round| {
        for enc in [
            Encapsulation::CdrLittleEndian,
            Encapsulation::CdrBigEndian,
            Encapsulation::Xcdr2LittleEndian,
            Encapsulation::Xcdr2BigEndian,
        ] {
            let bytes = encode_cdr_as(schema, value, enc).unwrap();
            assert_eq!(decode_cdr(schema, &bytes).unwrap(), *value, "{name} {enc:?}");
            if round < 3 {
                check_truncations("cdr", &bytes, |b| decode_cdr(schema, b));
            }
        }
        assert_eq!(encode_cdr(schema, value).unwrap()[..4], [0, 1, 0, 0]);
        // The same value through ROS 1 serialization and JSON.
        assert_ros1_round_trip(schema, value, name, round < 3);
        // JSON: serde_json's float parsing may be off by one ulp, hence "close".
        let json = decode_json(&encode_json(value)).unwrap();
        assert_json_close(&json.to_json(), &value.to_json(), name);
        // The JSON form (bytes as base64, ints as UInt) encodes back to CDR.
        let again = decode_cdr(schema, &encode_cdr(schema, &json).unwrap()).unwrap();
        assert_json_close(&again.to_json(), &value.to_json(), name);
    });
}

#[test]
fn round_trip_every_ros1_definition() {
    for_each_sample(ROS1_DEFINITIONS, parse_ros1msg, 42, |schema, value, name, text, round| {
        assert_ros1_round_trip(schema, value, name, round < 3);
        let decoder = MessageDecoder::new(name, "ros1msg", text.as_bytes(), "ros1").unwrap();
        assert_eq!(decoder.decode(&decoder.encode(value).unwrap()).unwrap(), *value);
    });
}

/// Twelve random values of each definition (drawn from one generator seeded
/// with `seed`, in order): `check(schema, value, name, text, round)`.
fn for_each_sample<E: std::fmt::Debug>(
    definitions: &[(&str, &str)],
    parse: impl Fn(&str, &str) -> Result<Schema, E>,
    seed: u64,
    mut check: impl FnMut(&Schema, &Value, &str, &str, usize),
) {
    let mut rng = Rng(seed);
    for &(name, text) in definitions {
        let schema = parse(name, text).unwrap();
        for round in 0..12 {
            let value = sample(&schema, schema.root(), &mut rng);
            check(&schema, &value, name, text, round);
        }
    }
}

#[test]
fn husky_schemas_parse() {
    for (name, encoding, text) in HUSKY_SCHEMAS {
        assert_eq!(*encoding, "ros2msg");
        let schema = parse_ros2msg(name, text).unwrap_or_else(|e| panic!("{e}"));
        // The standard definitions describe the same wire layout.
        let standard = parse_ros2msg(name, definitions::ros2_definition(name).unwrap()).unwrap();
        for def in schema.types() {
            let other = standard.get(&def.name).unwrap_or_else(|| panic!("{name}: {}", def.name));
            let a: Vec<_> = def.fields.iter().map(|f| (&f.name, f.ty.array, f.ty.string_bound)).collect();
            let b: Vec<_> = other.fields.iter().map(|f| (&f.name, f.ty.array, f.ty.string_bound)).collect();
            assert_eq!(a, b, "{name}: {}", def.name);
            assert_eq!(def.min_wire_size(), other.min_wire_size());
        }
    }
    // The MSG: lines are `MSG: pkg/Type` (no `/msg/`), after exactly 80 `=`.
    let (_, _, tf) = HUSKY_SCHEMAS[0];
    assert!(tf.contains(&format!("\n{}\nMSG: geometry_msgs/TransformStamped\n", "=".repeat(80))));
}

/// Compares JSON trees, numbers to 1e-12 relative (serde_json's float parsing
/// is not always correctly rounded).
fn assert_json_close(a: &serde_json::Value, b: &serde_json::Value, path: &str) {
    use serde_json::Value as J;
    match (a, b) {
        (J::Number(x), J::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-12 * x.abs().max(y.abs()), "{path}: {x} vs {y}");
        }
        (J::Object(x), J::Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>(), "{path}");
            for (k, v) in x {
                assert_json_close(v, &y[k], &format!("{path}.{k}"));
            }
        }
        (J::Array(x), J::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}");
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                assert_json_close(v, w, &format!("{path}[{i}]"));
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

#[test]
fn husky_messages_match_reference_decoder() {
    for (schema_name, topic, hex_bytes, expected) in HUSKY_MESSAGES {
        let (_, encoding, text) = HUSKY_SCHEMAS.iter().find(|(n, _, _)| n == schema_name).unwrap();
        let decoder = MessageDecoder::new(schema_name, encoding, text.as_bytes(), "cdr").unwrap();
        let bytes = hex(hex_bytes);
        let value = decoder.decode(&bytes).unwrap_or_else(|e| panic!("{topic}: {e}"));
        let expected: serde_json::Value = serde_json::from_str(expected).unwrap();
        assert_json_close(&value.to_json(), &expected, topic);
        // Re-encoding reproduces the recorded bytes exactly.
        assert_eq!(decoder.encode(&value).unwrap(), bytes, "{topic}");
        check_truncations("cdr", &bytes, |b| {
            decoder.decode(b).map_err(|e| match e {
                DecodeError::Wire { source } => source,
                other => panic!("{other}"),
            })
        });
    }
}

#[test]
fn husky_imu_typed_fields() {
    let (_, _, text) = HUSKY_SCHEMAS.iter().find(|(n, _, _)| *n == "sensor_msgs/msg/Imu").unwrap();
    let decoder = MessageDecoder::new("sensor_msgs/msg/Imu", "ros2msg", text.as_bytes(), "cdr").unwrap();
    let (_, _, hex_bytes, _) = HUSKY_MESSAGES.iter().find(|m| m.1 == "/imu/data").unwrap();
    let v = decoder.decode(&hex(hex_bytes)).unwrap();
    let header = v.field("header").unwrap();
    assert_eq!(header.field("frame_id").unwrap().as_str().unwrap(), "imu_link");
    assert_eq!(header.field("stamp").unwrap().field("sec").unwrap(), &Value::Int(1432235497));
    assert_eq!(header.field("stamp").unwrap().field("nanosec").unwrap(), &Value::UInt(988949113));
    assert_eq!(v.field("orientation_covariance").unwrap().to_f64_vec().unwrap().len(), 9);
}

#[test]
fn unsupported_encodings_error() {
    let e = MessageDecoder::new("x", "ros2idl", b"", "cdr").unwrap_err();
    assert_eq!(
        e.to_string(),
        "unsupported encoding: schema `ros2idl` / message `cdr` (supported: ros2msg/cdr, ros1msg/ros1, jsonschema/json, protobuf/protobuf)"
    );
    for (s, m) in [("ros2msg", "json"), ("protobuf", "json"), ("", "cdr"), ("ros1msg", "cdr"), ("jsonschema", "ros1")] {
        let e = MessageDecoder::new("x", s, b"", m).unwrap_err();
        assert_eq!(e, DecodeError::UnsupportedEncoding { schema_encoding: s.into(), message_encoding: m.into() });
    }
}

#[test]
fn bad_schemas_error_with_line() {
    let e = MessageDecoder::new("pkg/msg/X", "ros2msg", b"int32 a\n\nfoo bar baz\n", "cdr").unwrap_err();
    assert_eq!(e.to_string(), "schema `pkg/msg/X`, line 3: unknown type `foo` (looked up as `pkg/foo`)");
    let e = MessageDecoder::new("pkg/msg/X", "ros2msg", b"int32 a\n\xff\n", "cdr").unwrap_err();
    assert_eq!(e.to_string(), "schema `pkg/msg/X`: definition text is not valid UTF-8 (at byte 8)");
    let e = MessageDecoder::new("pkg/X", "ros1msg", b"int32 a\nint32\n", "ros1").unwrap_err();
    assert_eq!(e.to_string(), "schema `pkg/X`, line 2: expected `TYPE NAME`, found `int32`");
}

#[test]
fn empty_schema_text_falls_back_to_standard_definitions() {
    let d = MessageDecoder::new("sensor_msgs/msg/Imu", "ros2msg", b"", "cdr").unwrap();
    assert_eq!(d.schema().unwrap().root().fields.len(), 7);
    let d = MessageDecoder::new("nav_msgs/Odometry", "ros1msg", b"\n", "ros1").unwrap();
    assert_eq!(d.schema().unwrap().root().fields.len(), 4);
    // Unknown types keep their (empty) definition.
    let d = MessageDecoder::new("std_msgs/msg/Empty", "ros2msg", b"", "cdr").unwrap();
    assert_eq!(d.decode(&[0, 1, 0, 0, 0]).unwrap(), Value::Struct(vec![]));
}

#[test]
fn json_channels() {
    for schema_encoding in ["jsonschema", ""] {
        let d = MessageDecoder::new("foo", schema_encoding, b"{\"type\":\"object\"}", "json").unwrap();
        assert!(d.schema().is_none());
        let v = d.decode(br#"{"x": 1.5, "frame": "map"}"#).unwrap();
        assert_eq!(v.get("x"), Some(&Value::Float(1.5)));
        assert!(d.decode(b"{").unwrap_err().to_string().starts_with("json: "));
    }
}

#[test]
fn huge_counts_do_not_allocate() {
    let schema = parse_ros2msg("sensor_msgs/msg/Image", definitions::SENSOR_MSGS_IMAGE).unwrap();
    let value = sample(&schema, schema.root(), &mut Rng(7));
    let mut bytes = encode_cdr(&schema, &value).unwrap();
    // Patch the data count (the last sequence) to u32::MAX.
    let n = value.field("data").unwrap().to_bytes().unwrap().len();
    let at = bytes.len() - n - 4;
    bytes[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = decode_cdr(&schema, &bytes).unwrap_err();
    assert!(e.to_string().contains(&format!("field `data` at byte {at}: sequence of 4294967295 elements")), "{e}");

    // Nested struct sequences: the count is checked against the element's minimal size.
    let schema = parse_ros2msg("tf2_msgs/msg/TFMessage", definitions::TF2_MSGS_TF_MESSAGE).unwrap();
    let e = decode_cdr(&schema, &[0, 1, 0, 0, 0, 0, 0, 16, 1, 2, 3]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "cdr: field `transforms` at byte 4: sequence of 268435456 elements needs 19327352832 bytes, 3 remain"
    );
}

#[test]
fn zero_size_ros1_elements_are_bounded() {
    // ROS 1 empty messages take no bytes; counts of them are still bounded by the input.
    let text = "pkg/A[] a\n===\nMSG: pkg/A\npkg/E[1000] e\n===\nMSG: pkg/E\n";
    let schema = parse_ros1msg("pkg/Root", text).unwrap();
    let mut bytes = 1000u32.to_le_bytes().to_vec();
    bytes.extend_from_slice(&[0; 100]);
    let e = decode_ros1(&schema, &bytes).unwrap_err();
    assert!(e.to_string().contains("sequence of 1000 elements needs 1000000 bytes, 100 remain"), "{e}");
}

fn fuzz(decoder: &MessageDecoder, valid: &[u8], rng: &mut Rng, iterations: usize) -> usize {
    let mut ok = 0;
    for i in 0..iterations {
        let data: Vec<u8> = match i % 3 {
            // Pure noise, sometimes behind a valid CDR header.
            0 => {
                let n = rng.below(600);
                let mut d: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
                if rng.next_u64() & 1 == 0 && d.len() >= 4 {
                    d[..4].copy_from_slice(&[0, 1, 0, 0]);
                }
                d
            }
            // A valid message with a few bytes changed.
            1 => {
                let mut d = valid.to_vec();
                for _ in 0..1 + rng.below(4) {
                    let at = rng.below(d.len());
                    d[at] = rng.next_u64() as u8;
                }
                d
            }
            // A valid message cut short or extended.
            _ => {
                let mut d = valid.to_vec();
                d.truncate(rng.below(d.len() + 1));
                d.extend((0..rng.below(16)).map(|_| rng.next_u64() as u8));
                d
            }
        };
        if decoder.decode(&data).is_ok() {
            ok += 1;
        }
    }
    ok
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    for name in ["sensor_msgs/msg/Imu", "sensor_msgs/msg/Image"] {
        let text = definitions::ros2_definition(name).unwrap();
        let decoder = MessageDecoder::new(name, "ros2msg", text.as_bytes(), "cdr").unwrap();
        let value = sample(decoder.schema().unwrap(), decoder.schema().unwrap().root(), &mut rng);
        let valid = decoder.encode(&value).unwrap();
        let ok = fuzz(&decoder, &valid, &mut rng, 10_000);
        assert!(ok > 0, "{name}: the mutations should leave some messages decodable");
    }
    for (name, text) in ROS1_DEFINITIONS.iter().take(2) {
        let decoder = MessageDecoder::new(name, "ros1msg", text.as_bytes(), "ros1").unwrap();
        let value = sample(decoder.schema().unwrap(), decoder.schema().unwrap().root(), &mut rng);
        let valid = decoder.encode(&value).unwrap();
        fuzz(&decoder, &valid, &mut rng, 3_000);
    }
    let json = MessageDecoder::new("", "", b"", "json").unwrap();
    fuzz(&json, br#"{"a": [1, 2.5, {"b": "c"}], "d": null}"#, &mut rng, 3_000);
}

#[test]
fn random_schema_text_never_panics() {
    let mut rng = Rng(99);
    let words = [
        "int8",
        "uint8[]",
        "string<=3",
        "float64[2]",
        "Header",
        "pkg/T",
        "pkg/msg/T",
        "x",
        "X=1",
        "=",
        "#",
        "\n",
        "===\n",
        "MSG: pkg/T\n",
        "MSG: pkg/U\n",
        "pkg/U",
        "T[<=2]",
        "time",
        "\"q\"",
        "[",
        "]",
        " ",
    ];
    for _ in 0..5_000 {
        let n = rng.below(24);
        let text: String = (0..n).map(|_| words[rng.below(words.len())]).collect::<Vec<_>>().join(" ");
        for dialect in [Dialect::Ros1, Dialect::Ros2] {
            if let Ok(schema) = msgdef::parse("pkg/T", &text, dialect) {
                let _ = decode_cdr(&schema, &[0, 1, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8]);
                let _ = decode_ros1(&schema, &[1, 0, 0, 0, 2, 3, 4, 5, 6, 7, 8]);
            }
        }
    }
}

/// `cargo test --release -- --ignored --nocapture image_throughput`
#[test]
#[ignore]
fn image_throughput() {
    let schema = parse_ros2msg("sensor_msgs/msg/Image", definitions::SENSOR_MSGS_IMAGE).unwrap();
    let (w, h) = (1920u64, 1080u64);
    let value = Value::record([
        (
            "header",
            Value::record([
                ("stamp", Value::record([("sec", Value::Int(1)), ("nanosec", Value::UInt(2))])),
                ("frame_id", Value::from("camera")),
            ]),
        ),
        ("height", Value::UInt(h)),
        ("width", Value::UInt(w)),
        ("encoding", Value::from("rgb8")),
        ("is_bigendian", Value::UInt(0)),
        ("step", Value::UInt(w * 3)),
        ("data", Value::Bytes((0..w * h * 3).map(|i| i as u8).collect())),
    ]);
    let bytes = encode_cdr(&schema, &value).unwrap();
    let n = 50;
    let start = std::time::Instant::now();
    for _ in 0..n {
        let v = decode_cdr(&schema, std::hint::black_box(&bytes)).unwrap();
        std::hint::black_box(v);
    }
    let secs = start.elapsed().as_secs_f64() / n as f64;
    println!(
        "decode {:.1} MB Image: {:.2} ms/message, {:.0} MB/s",
        bytes.len() as f64 / 1e6,
        secs * 1e3,
        bytes.len() as f64 / 1e6 / secs
    );
}

/// The schema records of `husky_bag1.mcap`: (name, encoding, text).
pub(super) const HUSKY_SCHEMAS: &[(&str, &str, &str)] = &[
    ("tf2_msgs/msg/TFMessage", "ros2msg", "geometry_msgs/TransformStamped[] transforms\n================================================================================\nMSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n================================================================================\nMSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n================================================================================\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"),
    ("sensor_msgs/msg/Imu", "ros2msg", "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n================================================================================\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"),
    ("nav_msgs/msg/Odometry", "ros2msg", "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n================================================================================\nMSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n================================================================================\nMSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n================================================================================\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n================================================================================\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n================================================================================\nMSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n================================================================================\nMSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"),
    ("sensor_msgs/msg/NavSatFix", "ros2msg", "uint8 COVARIANCE_TYPE_UNKNOWN=0\nuint8 COVARIANCE_TYPE_APPROXIMATED=1\nuint8 COVARIANCE_TYPE_DIAGONAL_KNOWN=2\nuint8 COVARIANCE_TYPE_KNOWN=3\nstd_msgs/Header header\nsensor_msgs/NavSatStatus status\nfloat64 latitude\nfloat64 longitude\nfloat64 altitude\nfloat64[9] position_covariance\nuint8 position_covariance_type\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n================================================================================\nMSG: sensor_msgs/NavSatStatus\nint8 STATUS_NO_FIX=-1\nint8 STATUS_FIX=0\nint8 STATUS_SBAS_FIX=1\nint8 STATUS_GBAS_FIX=2\nuint16 SERVICE_GPS=1\nuint16 SERVICE_GLONASS=2\nuint16 SERVICE_COMPASS=4\nuint16 SERVICE_GALILEO=8\nint8 status\nuint16 service\n"),
];
/// Messages of `husky_bag1.mcap`: (schema name, topic, CDR bytes as hex, mcap-ros2-support's decoding as JSON).
pub(super) const HUSKY_MESSAGES: &[(&str, &str, &str, &str)] = &[
    (
        "tf2_msgs/msg/TFMessage",
        "/tf_static",
        concat!(
            "0001000001000000ea2d5e5562207e010a000000626173655f6c696e6b00000009000000696d755f6c696e6b00000000",
            "000000000000000000000000333333333333d3bfa4703d0ad7a3e03f000000000000e0bf38180e000000e0bf00000000",
            "0000e03f8fcfe3ffffffdf3f"
        ),
        r#"{"transforms": [{"header": {"stamp": {"sec": 1432235498, "nanosec": 25043042}, "frame_id": "base_link"}, "child_frame_id": "imu_link", "transform": {"translation": {"x": 0.0, "y": -0.3, "z": 0.52}, "rotation": {"x": -0.5, "y": -0.5000000001025517, "z": 0.5, "w": 0.4999999998974482}}}]}"#,
    ),
    (
        "sensor_msgs/msg/Imu",
        "/imu/data",
        concat!(
            "00010000e92d5e55792af23a09000000696d755f6c696e6b00000000a4812918336ddc3fe9becccc956fe1bf37e4e4e6",
            "ab9fe1bf9c8c13dc1bcddc3f6fa301bc0512543f0000000000000000000000000000000000000000000000006fa301bc",
            "0512543f0000000000000000000000000000000000000000000000006fa301bc0512543f00000000ab149a3f000000c0",
            "060e86bf0000006079d48ebf2d431cebe2363a3f0000000000000000000000000000000000000000000000002d431ceb",
            "e2363a3f0000000000000000000000000000000000000000000000002d431cebe2363a3f68229c7f4d5ee13f24288e89",
            "683723401da728cdf25bca3f2049490f43ab833f0000000000000000000000000000000000000000000000002049490f",
            "43ab833f0000000000000000000000000000000000000000000000002049490f43ab833f"
        ),
        r#"{"header": {"stamp": {"sec": 1432235497, "nanosec": 988949113}, "frame_id": "imu_link"}, "orientation": {"x": 0.4441650138815254, "y": -0.544871234893404, "z": -0.5507411489153416, "w": 0.45001884929497193}, "orientation_covariance": [0.0012250000000000002, 0.0, 0.0, 0.0, 0.0012250000000000002, 0.0, 0.0, 0.0, 0.0012250000000000002], "angular_velocity": {"x": 0.025469467043876648, "y": -0.010768940672278404, "z": -0.015053699724376202}, "angular_velocity_covariance": [0.0004, 0.0, 0.0, 0.0, 0.0004, 0.0, 0.0, 0.0, 0.0004], "linear_acceleration": {"x": 0.5427615635281429, "y": 9.608219431498647, "z": 0.20593104379195717}, "linear_acceleration_covariance": [0.009604000000000001, 0.0, 0.0, 0.0, 0.009604000000000001, 0.0, 0.0, 0.0, 0.009604000000000001]}"#,
    ),
    (
        "nav_msgs/msg/Odometry",
        "/husky_velocity_controller/odom",
        concat!(
            "00010000ea2d5e555ee1aa01050000006f646f6d000000000a000000626173655f6c696e6b00000000000000ba389cd6",
            "cc802040799a5dc95e83d3bf00000000000000000000000000000000000000000000000068fd2c714068c1bfcd735bbe",
            "e4b3ef3ffca9f1d24d62503f000000000000000000000000000000000000000000000000000000000000000000000000",
            "000000000000000000000000fca9f1d24d62503f00000000000000000000000000000000000000000000000000000000",
            "0000000000000000000000000000000000000000fca9f1d24d62503f0000000000000000000000000000000000000000",
            "00000000000000000000000000000000000000000000000000000000fca9f1d24d62503f000000000000000000000000",
            "000000000000000000000000000000000000000000000000000000000000000000000000fca9f1d24d62503f00000000",
            "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000b81e85eb",
            "51b89e3ff2c83d3519c2c63f00000000000000000000000000000000000000000000000000000000000000007866b194",
            "b3074c3ffca9f1d24d62503f000000000000000000000000000000000000000000000000000000000000000000000000",
            "000000000000000000000000fca9f1d24d62503f00000000000000000000000000000000000000000000000000000000",
            "0000000000000000000000000000000000000000fca9f1d24d62503f0000000000000000000000000000000000000000",
            "00000000000000000000000000000000000000000000000000000000fca9f1d24d62503f000000000000000000000000",
            "000000000000000000000000000000000000000000000000000000000000000000000000fca9f1d24d62503f00000000",
            "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000b81e85eb",
            "51b89e3f"
        ),
        r#"{"header": {"stamp": {"sec": 1432235498, "nanosec": 27976030}, "frame_id": "odom"}, "child_frame_id": "base_link", "pose": {"pose": {"position": {"x": 8.251562792367952, "y": -0.30489320435155026, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": -0.1359940102210928, "w": 0.9907096593775521}}, "covariance": [0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.03]}, "twist": {"twist": {"linear": {"x": 0.17779841518092315, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.00085541027636822}}, "covariance": [0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.03]}}"#,
    ),
    (
        "sensor_msgs/msg/NavSatFix",
        "/fix",
        concat!(
            "00010000ea2d5e55fe765402050000002f6770730001010000000000e1b88c9b1a3045400b3c0aea6ec951c030333333",
            "33331d40ec51b81e85ebe93f000000000000000000000000000000000000000000000000ec51b81e85ebe93f00000000",
            "0000000000000000000000000000000000000000ec51b81e85eb094001"
        ),
        r#"{"header": {"stamp": {"sec": 1432235498, "nanosec": 39089918}, "frame_id": "/gps"}, "status": {"status": 1, "service": 1}, "latitude": 42.375812, "longitude": -71.14739466666667, "altitude": 7.299999999999997, "position_covariance": [0.81, 0.0, 0.0, 0.0, 0.81, 0.0, 0.0, 0.0, 3.24], "position_covariance_type": 1}"#,
    ),
    (
        "sensor_msgs/msg/Imu",
        "/imu/data",
        concat!(
            "00010000ea2d5e55f2cd530109000000696d755f6c696e6b000000008c5ef94aaa69dc3fcb782d54ae70e1bf0afa1c8e",
            "77a3e1bf71c78cc7a4c4dc3f6fa301bc0512543f0000000000000000000000000000000000000000000000006fa301bc",
            "0512543f0000000000000000000000000000000000000000000000006fa301bc0512543f000000000f74553f000000c0",
            "b34676bf0000002005418dbf2d431cebe2363a3f0000000000000000000000000000000000000000000000002d431ceb",
            "e2363a3f0000000000000000000000000000000000000000000000002d431cebe2363a3f6abcd4b38b69dabf8f53244d",
            "f9872340b459d56d4e60e03f2049490f43ab833f0000000000000000000000000000000000000000000000002049490f",
            "43ab833f0000000000000000000000000000000000000000000000002049490f43ab833f"
        ),
        r#"{"header": {"stamp": {"sec": 1432235498, "nanosec": 22269426}, "frame_id": "imu_link"}, "orientation": {"x": 0.4439492923897681, "y": -0.5450050014585711, "z": -0.5512044692657707, "w": 0.44950217711731627}, "orientation_covariance": [0.0012250000000000002, 0.0, 0.0, 0.0, 0.0012250000000000002, 0.0, 0.0, 0.0, 0.0012250000000000002], "angular_velocity": {"x": 0.0013094088062644005, "y": -0.005438520573079586, "z": -0.014284172095358372}, "angular_velocity_covariance": [0.0004, 0.0, 0.0, 0.0, 0.0004, 0.0, 0.0, 0.0, 0.0004], "linear_acceleration": {"x": -0.412691999069415, "y": 9.765573893246055, "z": 0.5117561478789896}, "linear_acceleration_covariance": [0.009604000000000001, 0.0, 0.0, 0.0, 0.009604000000000001, 0.0, 0.0, 0.0, 0.009604000000000001]}"#,
    ),
    (
        "nav_msgs/msg/Odometry",
        "/husky_velocity_controller/odom",
        concat!(
            "00010000ea2d5e55becf9207050000006f646f6d000000000a000000626173655f6c696e6b00000000000000f484b535",
            "a28c20402f818fa253edd3bf00000000000000000000000000000000000000000000000068fd2c714068c1bfcd735bbe",
            "e4b3ef3ffca9f1d24d62503f000000000000000000000000000000000000000000000000000000000000000000000000",
            "000000000000000000000000fca9f1d24d62503f00000000000000000000000000000000000000000000000000000000",
            "0000000000000000000000000000000000000000fca9f1d24d62503f0000000000000000000000000000000000000000",
            "00000000000000000000000000000000000000000000000000000000fca9f1d24d62503f000000000000000000000000",
            "000000000000000000000000000000000000000000000000000000000000000000000000fca9f1d24d62503f00000000",
            "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000b81e85eb",
            "51b89e3f12dc1d10c9dbc93f00000000000000000000000000000000000000000000000000000000000000007866b194",
            "b3074c3ffca9f1d24d62503f000000000000000000000000000000000000000000000000000000000000000000000000",
            "000000000000000000000000fca9f1d24d62503f00000000000000000000000000000000000000000000000000000000",
            "0000000000000000000000000000000000000000fca9f1d24d62503f0000000000000000000000000000000000000000",
            "00000000000000000000000000000000000000000000000000000000fca9f1d24d62503f000000000000000000000000",
            "000000000000000000000000000000000000000000000000000000000000000000000000fca9f1d24d62503f00000000",
            "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000b81e85eb",
            "51b89e3f"
        ),
        r#"{"header": {"stamp": {"sec": 1432235498, "nanosec": 127061950}, "frame_id": "odom"}, "child_frame_id": "base_link", "pose": {"pose": {"position": {"x": 8.274675062568782, "y": -0.3113602721696393, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": -0.1359940102210928, "w": 0.9907096593775521}}, "covariance": [0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.03]}, "twist": {"twist": {"linear": {"x": 0.2020198181814697, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.00085541027636822}}, "covariance": [0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.03]}}"#,
    ),
    (
        "sensor_msgs/msg/NavSatFix",
        "/fix",
        concat!(
            "00010000ea2d5e55add8291a050000002f6770730001010000000000c16024a11a304540e3cd07f16ec951c0d0cccccc",
            "cccc1c40ec51b81e85ebe93f000000000000000000000000000000000000000000000000ec51b81e85ebe93f00000000",
            "0000000000000000000000000000000000000000ec51b81e85eb094001"
        ),
        r#"{"header": {"stamp": {"sec": 1432235498, "nanosec": 438950061}, "frame_id": "/gps"}, "status": {"status": 1, "service": 1}, "latitude": 42.37581266666667, "longitude": -71.14739633333333, "altitude": 7.200000000000003, "position_covariance": [0.81, 0.0, 0.0, 0.0, 0.81, 0.0, 0.0, 0.0, 3.24], "position_covariance_type": 1}"#,
    ),
];
