//! Decoding by schema, end to end: MCAP files written with the `mcap` crate's
//! writer hold every typed message rovmap reads, in CDR, ROS 1 and JSON; reading
//! them back through `Recording` and the channel decoders gives equal values.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::MessageHeader;
use rovmap_core::decode::definitions::{ros1_definition, ros2_definition};
use rovmap_core::decode::{encode_cdr, encode_json, encode_ros1, parse_ros1msg, parse_ros2msg, Value};
use rovmap_core::msgs::*;
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::{MemorySource, MessageFilter, Recording};

fn header(frame: &str, sec: i32) -> Header {
    Header { stamp: Time { sec, nanosec: 123_456_789 }, frame_id: frame.into() }
}

fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn quat() -> Quaternion {
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 2.9);
    Quaternion::from_na(&q)
}

fn covariance<const N: usize>(scale: f64) -> [f64; N] {
    std::array::from_fn(|i| scale * (i as f64 + 0.5) - 0.25)
}

/// One non-trivial instance of every typed message, as (type name, value).
fn samples() -> Vec<(&'static str, Value)> {
    let pose = Pose { position: v3(1.5, -2.25, -0.75), orientation: quat() };
    let twist = Twist { linear: v3(0.3, -0.1, 0.05), angular: v3(0.01, 0.02, -0.3) };
    vec![
        (
            Image::TYPE_NAME,
            Image {
                header: header("overhead_camera_optical", 7),
                height: 3,
                width: 5,
                encoding: "bgr8".into(),
                is_bigendian: 0,
                step: 15,
                data: (0..45u8).collect(),
            }
            .to_value(),
        ),
        (
            CompressedImage::TYPE_NAME,
            CompressedImage { header: header("rov_camera", 8), format: "jpeg".into(), data: vec![0xff, 0xd8, 1, 2, 3] }
                .to_value(),
        ),
        (
            Imu::TYPE_NAME,
            Imu {
                header: header("pixhawk", 9),
                orientation: quat(),
                orientation_covariance: covariance(1e-4),
                angular_velocity: v3(0.1, 0.2, 0.3),
                angular_velocity_covariance: covariance(1e-5),
                linear_acceleration: v3(0.0, 0.1, 9.81),
                linear_acceleration_covariance: covariance(1e-3),
            }
            .to_value(),
        ),
        (
            FluidPressure::TYPE_NAME,
            FluidPressure { header: header("bar30", 10), fluid_pressure: 104_500.25, variance: 4.0 }.to_value(),
        ),
        (
            CameraInfo::TYPE_NAME,
            CameraInfo {
                header: header("overhead_camera_optical", 11),
                height: 1080,
                width: 1920,
                distortion_model: "plumb_bob".into(),
                d: vec![0.05, 0.07, -0.11, 0.05, 0.0],
                k: [927.09127, 0.0, 957.570804, 0.0, 919.995427, 533.540912, 0.0, 0.0, 1.0],
                r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: covariance(2.0),
                binning_x: 1,
                binning_y: 2,
                roi: RegionOfInterest { x_offset: 3, y_offset: 4, height: 5, width: 6, do_rectify: true },
            }
            .to_value(),
        ),
        (
            Odometry::TYPE_NAME,
            Odometry {
                header: header("odom", 12),
                child_frame_id: "base_link".into(),
                pose: PoseWithCovariance { pose, covariance: covariance(0.01) },
                twist: TwistWithCovariance { twist, covariance: covariance(0.02) },
            }
            .to_value(),
        ),
        (PoseStamped::TYPE_NAME, PoseStamped { header: header("map", 13), pose }.to_value()),
        (
            PoseWithCovarianceStamped::TYPE_NAME,
            PoseWithCovarianceStamped {
                header: header("map", 14),
                pose: PoseWithCovariance { pose, covariance: covariance(0.03) },
            }
            .to_value(),
        ),
        (
            TwistWithCovarianceStamped::TYPE_NAME,
            TwistWithCovarianceStamped {
                header: header("base_link", 15),
                twist: TwistWithCovariance { twist, covariance: covariance(0.04) },
            }
            .to_value(),
        ),
        (Float64::TYPE_NAME, Float64 { data: 37.5 }.to_value()),
        (
            TfMessage::TYPE_NAME,
            TfMessage {
                transforms: vec![
                    TransformStamped {
                        header: header("base_link", 16),
                        child_frame_id: "camera".into(),
                        transform: Transform { translation: v3(0.017, 0.003, 0.0), rotation: quat() },
                    },
                    TransformStamped {
                        header: header("base_link", 16),
                        child_frame_id: "pixhawk".into(),
                        transform: Transform { translation: v3(-0.023, 0.02, 0.079), rotation: Quaternion::default() },
                    },
                ],
            }
            .to_value(),
        ),
    ]
}

/// Reads a decoded value back as the typed view of `type_name` and re-emits it.
fn through_view(type_name: &str, value: &Value) -> Value {
    fn view<T: RosMessage>(v: &Value) -> Value {
        T::from_value(v).unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME)).to_value()
    }
    match type_name {
        Image::TYPE_NAME => view::<Image>(value),
        CompressedImage::TYPE_NAME => view::<CompressedImage>(value),
        Imu::TYPE_NAME => view::<Imu>(value),
        FluidPressure::TYPE_NAME => view::<FluidPressure>(value),
        CameraInfo::TYPE_NAME => view::<CameraInfo>(value),
        Odometry::TYPE_NAME => view::<Odometry>(value),
        PoseStamped::TYPE_NAME => view::<PoseStamped>(value),
        PoseWithCovarianceStamped::TYPE_NAME => view::<PoseWithCovarianceStamped>(value),
        TwistWithCovarianceStamped::TYPE_NAME => view::<TwistWithCovarianceStamped>(value),
        Float64::TYPE_NAME => view::<Float64>(value),
        TfMessage::TYPE_NAME => view::<TfMessage>(value),
        other => panic!("no view for {other}"),
    }
}

#[test]
fn every_typed_message_round_trips_through_mcap_in_cdr_and_json() {
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(Cursor::new(Vec::new()))
        .expect("writer");
    let mut expected = BTreeMap::new();
    for (i, (type_name, value)) in samples().into_iter().enumerate() {
        let definition = ros2_definition(type_name).expect("definition");
        let schema = parse_ros2msg(type_name, definition).expect("schema parses");
        let cdr_schema = writer.add_schema(type_name, "ros2msg", definition.as_bytes()).expect("schema");
        let json_schema = writer.add_schema(type_name, "jsonschema", br#"{"type":"object"}"#).expect("schema");
        for (suffix, schema_id, encoding, bytes) in [
            ("cdr", cdr_schema, "cdr", encode_cdr(&schema, &value).expect("cdr")),
            ("json", json_schema, "json", encode_json(&value)),
        ] {
            let topic = format!("/sample{i}/{suffix}");
            let channel = writer.add_channel(schema_id, &topic, encoding, &BTreeMap::new()).expect("channel");
            let t = 1_000 + i as u64;
            writer
                .write_to_known_channel(
                    &MessageHeader { channel_id: channel, sequence: 0, log_time: t, publish_time: t },
                    &bytes,
                )
                .expect("write");
            expected.insert(topic, (type_name, value.clone()));
        }
    }
    writer.finish().expect("finish");
    let bytes = writer.into_inner().into_inner();

    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let mut decoders = ChannelDecoders::new(&recording);
    let mut warnings = Vec::new();
    let mut source = MemorySource(&bytes);
    let messages: Vec<_> = decoders.read(&recording, &mut source, MessageFilter::default(), &mut warnings).collect();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(messages.len(), expected.len());
    for m in messages {
        let (type_name, value) = &expected[&m.topic];
        assert_eq!(&through_view(type_name, &m.value), value, "{} ({type_name})", m.topic);
    }
}

#[test]
fn ros1_encoded_messages_decode_to_the_same_views() {
    for (type_name, value) in samples() {
        let Some(definition) = ros1_definition(type_name) else { continue };
        let schema = parse_ros1msg(type_name, definition).expect("ros1 schema");
        // The ROS 1 layout differs (Header.seq, upper-case CameraInfo matrices):
        // build it from the ROS 2 value, then compare the views.
        let ros1_value = to_ros1_layout(&value);
        let bytes = encode_ros1(&schema, &ros1_value).unwrap_or_else(|e| panic!("{type_name}: {e}"));
        let decoder = rovmap_core::decode::MessageDecoder::new(type_name, "ros1msg", definition.as_bytes(), "ros1")
            .expect("decoder");
        let decoded = decoder.decode(&bytes).expect("decode");
        assert_eq!(through_view(type_name, &decoded), value, "{type_name}");
    }
}

/// Rewrites a ROS 2 value in ROS 1's field names.
fn to_ros1_layout(value: &Value) -> Value {
    match value {
        Value::Struct(fields) => {
            let mut out = Vec::new();
            for (name, v) in fields {
                if name == "header" {
                    let stamp = v.field("stamp").expect("stamp");
                    out.push((
                        "header".to_string(),
                        Value::record([
                            ("seq", Value::UInt(0)),
                            (
                                "stamp",
                                Value::record([
                                    ("sec", stamp.field("sec").expect("sec").clone()),
                                    ("nsec", stamp.field("nanosec").expect("ns").clone()),
                                ]),
                            ),
                            ("frame_id", v.field("frame_id").expect("frame").clone()),
                        ]),
                    ));
                    continue;
                }
                let renamed = match name.as_str() {
                    "d" | "k" | "r" | "p" if fields.iter().any(|(n, _)| n == "distortion_model") => name.to_uppercase(),
                    _ => name.clone(),
                };
                out.push((renamed, to_ros1_layout(v)));
            }
            Value::Struct(out)
        }
        Value::Array(items) => Value::Array(items.iter().map(to_ros1_layout).collect()),
        other => other.clone(),
    }
}

#[test]
fn every_message_of_the_robot_localization_recording_decodes() {
    let bytes =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/robot_localization/husky_bag1.mcap"))
            .expect("fixture");
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let mut decoders = ChannelDecoders::new(&recording);
    let mut warnings = Vec::new();
    let mut source = MemorySource(&bytes);
    let mut counts = BTreeMap::<String, u64>::new();
    for m in decoders.read(&recording, &mut source, MessageFilter::default(), &mut warnings) {
        match ros_type_of(&m.schema_name).as_str() {
            Imu::TYPE_NAME => {
                let imu = Imu::from_value(&m.value).expect("imu view");
                assert_eq!(imu.header.frame_id, "imu_link");
                assert!(imu.orientation.to_na().is_some());
            }
            Odometry::TYPE_NAME => {
                let odom = Odometry::from_value(&m.value).expect("odometry view");
                assert_eq!(odom.child_frame_id, "base_link");
            }
            TfMessage::TYPE_NAME => assert_eq!(TfMessage::from_value(&m.value).expect("tf view").transforms.len(), 1),
            _ => assert!(m.value.get("header").is_some()),
        }
        *counts.entry(m.topic).or_default() += 1;
    }
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(counts.values().sum::<u64>(), 16807);
    assert_eq!(counts["/imu/data"], 11865);
    assert_eq!(counts["/fix"], 989);
}

/// robot_localization's own ROS 1 bag, read by range, against its MCAP
/// conversion (ROS 2 CDR; one /tf_static added): the same messages at the
/// same log times, decoding to the same typed views.
#[test]
fn robot_localizations_ros1_bag_reads_as_its_mcap_conversion() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/robot_localization");
    let bag = std::fs::read(dir.join("husky_bag1.bag")).expect("husky_bag1.bag");
    let mcap = std::fs::read(dir.join("husky_bag1.mcap")).expect("husky_bag1.mcap");
    let open = |bytes: &[u8]| Recording::open(&mut MemorySource(bytes), &mut |_, _| {}).expect("open");
    let (bag_recording, mcap_recording) = (open(&bag), open(&mcap));
    assert_eq!(bag_recording.container, rovmap_core::recording::Container::Ros1Bag);
    assert_eq!(bag_recording.access, rovmap_core::recording::Access::Indexed);
    // Every connection's md5sum (ROS's own) is its definition's, as rovmap computes it.
    assert!(bag_recording.warnings.is_empty(), "{:?}", bag_recording.warnings);
    let counts = |r: &Recording| -> BTreeMap<String, Option<u64>> {
        r.channels.values().filter(|c| c.topic != "/tf_static").map(|c| (c.topic.clone(), c.message_count)).collect()
    };
    assert_eq!(counts(&bag_recording), counts(&mcap_recording));
    assert_eq!(counts(&bag_recording)["/imu/data"], Some(11865));
    let imu = bag_recording.channel_by_topic("/imu/data").unwrap();
    assert_eq!((imu.schema_name.as_str(), imu.schema_encoding.as_str()), ("sensor_msgs/Imu", "ros1msg"));

    let decoded = |bytes: &[u8], r: &Recording| -> Vec<(String, u64, String)> {
        let mut warnings = Vec::new();
        let topics = ["/imu/data", "/husky_velocity_controller/odom", "/fix"];
        let out = ChannelDecoders::new(r)
            .read(r, &mut MemorySource(bytes), MessageFilter::topics(topics), &mut warnings)
            .map(|m| {
                let topic = r.channels[&m.channel_id].topic.clone();
                // The typed views the pipeline reads; NavSatFix, which it does not, by its fields.
                let view = match topic.as_str() {
                    "/imu/data" => format!("{:?}", Imu::from_value(&m.value).expect("imu")),
                    "/husky_velocity_controller/odom" => format!("{:?}", Odometry::from_value(&m.value).expect("odom")),
                    _ => ["latitude", "longitude", "altitude"]
                        .map(|f| m.value.field(f).and_then(|v| v.as_f64()).expect("fix field").to_string())
                        .join(" "),
                };
                (topic, m.log_time, view)
            })
            .collect();
        assert!(warnings.is_empty(), "{warnings:?}");
        out
    };
    let (from_bag, from_mcap) = (decoded(&bag, &bag_recording), decoded(&mcap, &mcap_recording));
    assert_eq!(from_bag.len(), 11865 + 3952 + 989);
    // The same multiset: the conversion may order messages of one instant differently.
    let sorted = |mut v: Vec<(String, u64, String)>| {
        v.sort();
        v
    };
    assert_eq!(sorted(from_bag.clone()), sorted(from_mcap));
    assert!(from_bag.windows(2).all(|w| w[0].1 <= w[1].1), "in log-time order");
}
