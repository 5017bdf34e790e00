//! The seed inputs, built in memory with the `mcap` crate's writer.
//!
//! Most seeds are uncompressed (unchunked, or in small uncompressed chunks) and
//! carry no CRCs, so that mutations reach record parsing and message decoding
//! instead of dying in a decompressor or a checksum; a few carry zstd and lz4
//! chunks with CRCs for the inflation and checking paths.

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use rovmap_core::decode::definitions::{ros1_definition, ros2_definition};
use rovmap_core::decode::ros1_md5::ros1_md5sum;
use rovmap_core::decode::{
    encode_cdr, encode_json, encode_protobuf, encode_ros1, parse_ros1msg, parse_ros2msg, protobuf_descriptor, Value,
};
use rovmap_core::msgs::to_ros1_layout;
use rovmap_core::msgs::{
    CameraInfo, CompressedImage, Float64, FluidPressure, Header, Image, Imu, Odometry, Pose, PoseStamped,
    PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, RegionOfInterest, RosMessage, TfMessage, Time,
    Transform, TransformStamped, Twist, TwistWithCovariance, TwistWithCovarianceStamped, Vector3,
};
use rovmap_core::recording::ros1::{BagCompression, BagConnection, BagWriter};
use rovmap_core::recording::{MemorySource, MessageFilter, Recording};

use crate::target::{IMU_TOPIC, ODOM_TOPIC, POSE_TOPIC, TWIST_TOPIC};

/// robot_localization's original ROS 1 bag (uncompressed chunks, indexed).
pub const HUSKY_BAG: &[u8] =
    include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/robot_localization/husky_bag1.bag"));

/// The robot_localization husky recording (ROS 2 CDR, zstd chunks, indexed).
pub const HUSKY_MCAP: &[u8] =
    include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/robot_localization/husky_bag1.mcap"));

/// A named seed input.
#[derive(Clone, Debug)]
pub struct Seed {
    /// What the seed is.
    pub name: String,
    /// Its bytes.
    pub data: Vec<u8>,
}

/// A channel to write: topic, schema (name, encoding, text) and message encoding.
struct Channel {
    topic: String,
    schema_name: String,
    schema_encoding: String,
    schema_data: Vec<u8>,
    message_encoding: String,
}

/// A message to write: index into the channel list, log time, bytes.
type Message = (usize, u64, Vec<u8>);

/// Writes `channels` and `messages` (in the given order) with `options`.
fn write(channels: &[Channel], messages: &[Message], options: WriteOptions, metadata: bool) -> Vec<u8> {
    let mut writer = options.create(Cursor::new(Vec::new())).expect("mcap writer");
    let mut ids = Vec::new();
    for c in channels {
        let schema = if c.schema_encoding.is_empty() && c.schema_name.is_empty() {
            0
        } else {
            writer.add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data).expect("schema")
        };
        let qos = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
        ids.push(writer.add_channel(schema, &c.topic, &c.message_encoding, &qos).expect("channel"));
    }
    for (seq, (channel, t, data)) in messages.iter().enumerate() {
        let header = MessageHeader { channel_id: ids[*channel], sequence: seq as u32, log_time: *t, publish_time: *t };
        writer.write_to_known_channel(&header, data).expect("message");
    }
    if metadata {
        let entries = BTreeMap::from([("seed".to_string(), "rovmap-fuzz".to_string())]);
        writer.write_metadata(&Metadata { name: "fuzz".into(), metadata: entries }).expect("metadata");
    }
    writer.finish().expect("finish");
    writer.into_inner().into_inner()
}

/// `channels` and `messages` (ROS 1 encoded) as a ROS 1 bag of ~1 KiB chunks.
fn write_bag(channels: &[Channel], messages: &[Message], compression: BagCompression) -> Vec<u8> {
    let mut writer = BagWriter::new(Cursor::new(Vec::new()), compression, 1024).expect("bag writer");
    let connections: Vec<u32> = channels
        .iter()
        .map(|c| {
            let definition = String::from_utf8_lossy(&c.schema_data).into_owned();
            writer.add_connection(BagConnection {
                topic: c.topic.clone(),
                type_name: c.schema_name.clone(),
                md5sum: ros1_md5sum(&c.schema_name, &definition).unwrap_or_else(|_| "*".into()),
                message_definition: definition,
                latching: c.topic == "/tf_static",
            })
        })
        .collect();
    for (channel, t, data) in messages {
        writer.write(connections[*channel], *t, data).expect("bag message");
    }
    writer.finish().expect("bag finish").into_inner()
}

/// Write options without CRCs (0 means "not computed"), so that a mutated
/// byte reaches the parsers instead of failing a checksum.
fn no_crcs() -> WriteOptions {
    WriteOptions::new()
        .calculate_chunk_crcs(false)
        .calculate_data_section_crc(false)
        .calculate_summary_section_crc(false)
}

/// Small uncompressed chunks without CRCs.
fn small_chunks() -> WriteOptions {
    no_crcs().compression(None).chunk_size(Some(4096))
}

/// Unchunked, small uncompressed chunks, and small uncompressed chunks without
/// chunk indexes (opened by a scan); none with CRCs.
fn uncompressed_variants(name: &str, channels: &[Channel], messages: &[Message], out: &mut Vec<Seed>) {
    let variants = [
        ("unchunked", no_crcs().use_chunks(false)),
        ("chunks", small_chunks()),
        ("chunks-unindexed", small_chunks().emit_chunk_indexes(false)),
    ];
    for (suffix, options) in variants {
        out.push(Seed { name: format!("{name}-{suffix}"), data: write(channels, messages, options, true) });
    }
}

/// A subset of the husky recording (the /tf_static message, 50 IMU, 20
/// odometry and 5 /fix messages), re-written uncompressed.
fn husky_subset(out: &mut Vec<Seed>) {
    let recording = Recording::open(&mut MemorySource(HUSKY_MCAP), &mut |_, _| {}).expect("husky fixture opens");
    let wanted = [("/tf_static", 1usize), (IMU_TOPIC, 50), (ODOM_TOPIC, 20), ("/fix", 5)];
    let channels: Vec<Channel> = wanted
        .iter()
        .map(|(topic, _)| {
            let c = recording.channel_by_topic(topic).expect("husky topic");
            Channel {
                topic: c.topic.clone(),
                schema_name: c.schema_name.clone(),
                schema_encoding: c.schema_encoding.clone(),
                schema_data: c.schema_data.to_vec(),
                message_encoding: c.message_encoding.clone(),
            }
        })
        .collect();
    let mut messages = Vec::new();
    let mut source = MemorySource(HUSKY_MCAP);
    for (i, (topic, count)) in wanted.iter().enumerate() {
        let read = recording.messages(&mut source, MessageFilter::topics([*topic]));
        for m in read.take(*count) {
            let m = m.expect("husky message");
            messages.push((i, m.log_time, m.data));
        }
    }
    messages.sort_by_key(|(c, t, _)| (*t, *c));
    uncompressed_variants("husky-subset", &channels, &messages, out);
}

fn header(frame: &str, sec: i32) -> Header {
    Header { stamp: Time { sec, nanosec: 250_000_000 }, frame_id: frame.into() }
}

fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn quat() -> Quaternion {
    // roll 0.1, pitch -0.2, yaw 0.3
    Quaternion { x: 0.0342708, y: -0.1060205, z: 0.1435721, w: 0.9833474 }
}

fn covariance<const N: usize>(scale: f64) -> [f64; N] {
    std::array::from_fn(|i| if i % (1 + (N as f64).sqrt() as usize) == 0 { scale } else { 0.0 })
}

/// One instance of every typed message (several images), as (topic, type, value).
pub fn typed_samples() -> Vec<(&'static str, &'static str, Value)> {
    let pose = Pose { position: v3(1.5, -2.25, -0.75), orientation: quat() };
    let twist = Twist { linear: v3(0.3, -0.1, 0.05), angular: v3(0.01, 0.02, -0.3) };
    let image = |encoding: &str, width: u32, height: u32, step: u32| Image {
        header: header("camera_optical", 7),
        height,
        width,
        encoding: encoding.into(),
        is_bigendian: 0,
        step,
        data: (0..step * height).map(|i| (i * 37 % 251) as u8).collect(),
    };
    let tf = TfMessage {
        transforms: vec![
            TransformStamped {
                header: header("base_link", 1),
                child_frame_id: "imu_link".into(),
                transform: Transform { translation: v3(0.0, -0.3, 0.52), rotation: quat() },
            },
            TransformStamped {
                header: header("base_link", 1),
                child_frame_id: "camera".into(),
                transform: Transform { translation: v3(0.017, 0.003, 0.0), rotation: Quaternion::default() },
            },
        ],
    };
    let imu = |sec| Imu {
        header: header("imu_link", sec),
        orientation: quat(),
        orientation_covariance: covariance(1e-4),
        angular_velocity: v3(0.1, 0.2, 0.3),
        angular_velocity_covariance: covariance(1e-5),
        linear_acceleration: v3(0.0, 0.1, 9.81),
        linear_acceleration_covariance: covariance(1e-3),
    };
    let odom = Odometry {
        header: header("odom", 3),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance { pose, covariance: covariance(0.01) },
        twist: TwistWithCovariance { twist, covariance: covariance(0.02) },
    };
    vec![
        ("/tf_static", TfMessage::TYPE_NAME, tf.to_value()),
        (IMU_TOPIC, Imu::TYPE_NAME, imu(2).to_value()),
        (ODOM_TOPIC, Odometry::TYPE_NAME, odom.to_value()),
        (
            POSE_TOPIC,
            PoseWithCovarianceStamped::TYPE_NAME,
            PoseWithCovarianceStamped {
                header: header("odom", 4),
                pose: PoseWithCovariance { pose, covariance: covariance(0.03) },
            }
            .to_value(),
        ),
        (
            TWIST_TOPIC,
            TwistWithCovarianceStamped::TYPE_NAME,
            TwistWithCovarianceStamped {
                header: header("base_link", 5),
                twist: TwistWithCovariance { twist, covariance: covariance(0.04) },
            }
            .to_value(),
        ),
        (IMU_TOPIC, Imu::TYPE_NAME, imu(6).to_value()),
        ("/camera/image", Image::TYPE_NAME, image("bgr8", 5, 3, 15).to_value()),
        ("/camera/mono", Image::TYPE_NAME, image("mono8", 3, 2, 4).to_value()),
        ("/camera/yuv", Image::TYPE_NAME, image("yuv422", 3, 2, 6).to_value()),
        ("/camera/rgba", Image::TYPE_NAME, image("rgba8", 2, 2, 8).to_value()),
        (
            "/camera/png",
            CompressedImage::TYPE_NAME,
            CompressedImage { header: header("camera", 8), format: "png".into(), data: tiny_png() }.to_value(),
        ),
        (
            "/camera/jpeg",
            CompressedImage::TYPE_NAME,
            CompressedImage { header: header("camera", 8), format: "jpeg".into(), data: tiny_jpeg() }.to_value(),
        ),
        (
            "/camera/info",
            CameraInfo::TYPE_NAME,
            CameraInfo {
                header: header("camera_optical", 9),
                height: 480,
                width: 640,
                distortion_model: "plumb_bob".into(),
                d: vec![0.05, 0.07, -0.11, 0.05, 0.0],
                k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
                r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: [500.0, 0.0, 320.0, 0.0, 0.0, 500.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                binning_x: 1,
                binning_y: 2,
                roi: RegionOfInterest { x_offset: 3, y_offset: 4, height: 5, width: 6, do_rectify: true },
            }
            .to_value(),
        ),
        (
            "/depth",
            FluidPressure::TYPE_NAME,
            FluidPressure { header: header("bar30", 10), fluid_pressure: 104_500.25, variance: 4.0 }.to_value(),
        ),
        ("/tilt", Float64::TYPE_NAME, Float64 { data: 37.5 }.to_value()),
        ("/goal", PoseStamped::TYPE_NAME, PoseStamped { header: header("map", 11), pose }.to_value()),
    ]
}

/// Channels (one per topic) and messages for `samples`, via `encode`.
fn sample_file(
    samples: &[(&'static str, &'static str, Value)],
    mut encode: impl FnMut(&str, &Value) -> Option<(Channel, Vec<u8>)>,
) -> (Vec<Channel>, Vec<Message>) {
    let mut channels: Vec<Channel> = Vec::new();
    let mut messages = Vec::new();
    for (i, (topic, type_name, value)) in samples.iter().enumerate() {
        let Some((mut channel, bytes)) = encode(type_name, value) else { continue };
        channel.topic = topic.to_string();
        let index = match channels.iter().position(|c| c.topic == channel.topic) {
            Some(index) => index,
            None => {
                channels.push(channel);
                channels.len() - 1
            }
        };
        messages.push((index, 1_000_000_000 + i as u64 * 20_000_000, bytes));
    }
    (channels, messages)
}

fn cdr(type_name: &str, value: &Value) -> Option<(Channel, Vec<u8>)> {
    let definition = ros2_definition(type_name)?;
    let schema = parse_ros2msg(type_name, definition).expect("standard definition parses");
    let bytes = encode_cdr(&schema, value).expect("sample encodes");
    let channel = Channel {
        topic: String::new(),
        schema_name: type_name.into(),
        schema_encoding: "ros2msg".into(),
        schema_data: definition.as_bytes().to_vec(),
        message_encoding: "cdr".into(),
    };
    Some((channel, bytes))
}

fn ros1(type_name: &str, value: &Value) -> Option<(Channel, Vec<u8>)> {
    let name = type_name.replace("/msg/", "/");
    let definition = ros1_definition(&name)?;
    let schema = parse_ros1msg(&name, definition).expect("standard definition parses");
    let bytes = encode_ros1(&schema, &to_ros1_layout(value)).expect("sample encodes in ROS 1");
    let channel = Channel {
        topic: String::new(),
        schema_name: name,
        schema_encoding: "ros1msg".into(),
        schema_data: definition.as_bytes().to_vec(),
        message_encoding: "ros1".into(),
    };
    Some((channel, bytes))
}

fn json(type_name: &str, value: &Value) -> Option<(Channel, Vec<u8>)> {
    let channel = Channel {
        topic: String::new(),
        schema_name: type_name.into(),
        schema_encoding: "jsonschema".into(),
        schema_data: br#"{"type":"object"}"#.to_vec(),
        message_encoding: "json".into(),
    };
    Some((channel, encode_json(value)))
}

/// ROS-shaped protobuf messages (`sensor_msgs.msg.Imu`, `FluidPressure`,
/// `std_msgs.msg.Float64`, ROS's field names), as a lab recording in protobuf
/// declares them: one FileDescriptorSet holding every type they use.
fn ros_shaped_descriptor_set() -> Vec<u8> {
    use prost::Message as _;
    use prost_reflect::prost_types::field_descriptor_proto::{Label, Type};
    use prost_reflect::prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};
    let field = |name: &str, number: i32, ty: Type, type_name: Option<&str>, repeated: bool| FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        r#type: Some(ty as i32),
        label: Some(if repeated { Label::Repeated } else { Label::Optional } as i32),
        type_name: type_name.map(str::to_string),
        ..Default::default()
    };
    let message = |name: &str, fields: Vec<FieldDescriptorProto>| DescriptorProto {
        name: Some(name.into()),
        field: fields,
        ..Default::default()
    };
    let double = |name: &str, number: i32| field(name, number, Type::Double, None, false);
    let nested = |name: &str, number: i32, ty: &str| field(name, number, Type::Message, Some(ty), false);
    let covariance = |name: &str, number: i32| field(name, number, Type::Double, None, true);
    let file = |package: &str, deps: &[&str], messages: Vec<DescriptorProto>| FileDescriptorProto {
        name: Some(format!("{}.proto", package.replace('.', "/"))),
        package: Some(package.into()),
        dependency: deps.iter().map(|d| d.to_string()).collect(),
        message_type: messages,
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    let set = FileDescriptorSet {
        file: vec![
            file(
                "builtin_interfaces.msg",
                &[],
                vec![message(
                    "Time",
                    vec![field("sec", 1, Type::Int32, None, false), field("nanosec", 2, Type::Uint32, None, false)],
                )],
            ),
            file(
                "std_msgs.msg",
                &["builtin_interfaces/msg.proto"],
                vec![
                    message(
                        "Header",
                        vec![
                            nested("stamp", 1, ".builtin_interfaces.msg.Time"),
                            field("frame_id", 2, Type::String, None, false),
                        ],
                    ),
                    message("Float64", vec![double("data", 1)]),
                ],
            ),
            file(
                "geometry_msgs.msg",
                &[],
                vec![
                    message("Vector3", vec![double("x", 1), double("y", 2), double("z", 3)]),
                    message("Quaternion", vec![double("x", 1), double("y", 2), double("z", 3), double("w", 4)]),
                ],
            ),
            file(
                "sensor_msgs.msg",
                &["std_msgs/msg.proto", "geometry_msgs/msg.proto"],
                vec![
                    message(
                        "Imu",
                        vec![
                            nested("header", 1, ".std_msgs.msg.Header"),
                            nested("orientation", 2, ".geometry_msgs.msg.Quaternion"),
                            covariance("orientation_covariance", 3),
                            nested("angular_velocity", 4, ".geometry_msgs.msg.Vector3"),
                            covariance("angular_velocity_covariance", 5),
                            nested("linear_acceleration", 6, ".geometry_msgs.msg.Vector3"),
                            covariance("linear_acceleration_covariance", 7),
                        ],
                    ),
                    message(
                        "FluidPressure",
                        vec![
                            nested("header", 1, ".std_msgs.msg.Header"),
                            double("fluid_pressure", 2),
                            double("variance", 3),
                        ],
                    ),
                ],
            ),
        ],
    };
    set.encode_to_vec()
}

/// A sample as a protobuf channel, for the types [`ros_shaped_descriptor_set`] declares.
fn protobuf(type_name: &str, value: &Value) -> Option<(Channel, Vec<u8>)> {
    let name = match type_name {
        "sensor_msgs/msg/Imu" => "sensor_msgs.msg.Imu",
        "sensor_msgs/msg/FluidPressure" => "sensor_msgs.msg.FluidPressure",
        "std_msgs/msg/Float64" => "std_msgs.msg.Float64",
        _ => return None,
    };
    let set = ros_shaped_descriptor_set();
    let descriptor = protobuf_descriptor(name, &set).expect("the seed's descriptors are valid");
    let bytes = encode_protobuf(&descriptor, value).expect("sample encodes");
    let channel = Channel {
        topic: String::new(),
        schema_name: name.into(),
        schema_encoding: "protobuf".into(),
        schema_data: set,
        message_encoding: "protobuf".into(),
    };
    Some((channel, bytes))
}

/// Every seed: the husky subset (uncompressed), the typed samples in CDR in
/// every chunk layout, ROS 1, JSON and protobuf sample files, and the original husky file.
pub fn seeds() -> Vec<Seed> {
    let mut out = Vec::new();
    husky_subset(&mut out);

    let samples = typed_samples();
    let (channels, messages) = sample_file(&samples, cdr);
    uncompressed_variants("typed-cdr", &channels, &messages, &mut out);
    for (suffix, compression) in [("zstd", Compression::Zstd), ("lz4", Compression::Lz4)] {
        let options = WriteOptions::new().compression(Some(compression)).chunk_size(Some(2048));
        out.push(Seed { name: format!("typed-cdr-{suffix}"), data: write(&channels, &messages, options, true) });
    }

    let (channels, messages) = sample_file(&samples, ros1);
    out.push(Seed {
        name: "typed-ros1-unchunked".into(),
        data: write(&channels, &messages, no_crcs().use_chunks(false), false),
    });
    // The same messages as ROS 1 bags, in small chunks of each compression.
    for (suffix, compression) in
        [("none", BagCompression::None), ("bz2", BagCompression::Bz2), ("lz4", BagCompression::Lz4)]
    {
        out.push(Seed { name: format!("typed-ros1-bag-{suffix}"), data: write_bag(&channels, &messages, compression) });
    }
    let (mut channels, mut messages) = sample_file(&samples, json);
    // A schema-less JSON channel too.
    channels.push(Channel {
        topic: "/schemaless".into(),
        schema_name: String::new(),
        schema_encoding: String::new(),
        schema_data: Vec::new(),
        message_encoding: "json".into(),
    });
    messages.push((channels.len() - 1, 3_000_000_000, br#"{"data": [1, -2.5, "x", null, {"a": true}]}"#.to_vec()));
    out.push(Seed { name: "typed-json-chunks".into(), data: write(&channels, &messages, small_chunks(), false) });
    // Protobuf where the seed declares the type, CDR for the rest (/tf_static, the EKF's inputs).
    let (channels, messages) = sample_file(&samples, |t, v| protobuf(t, v).or_else(|| cdr(t, v)));
    out.push(Seed { name: "typed-protobuf-chunks".into(), data: write(&channels, &messages, small_chunks(), false) });

    out.push(Seed { name: "husky-original".into(), data: HUSKY_MCAP.to_vec() });
    out.push(Seed { name: "husky-original-bag".into(), data: HUSKY_BAG.to_vec() });
    out.extend(bombs());
    out
}

/// Elements in the decode bomb's array (one CDR byte each, 32 bytes each
/// decoded: 960 MB, well over the per-message limit). A third of issue 19's
/// 100 M (which `tests/cli.rs` writes and runs under `ulimit -v`): the 30 MB
/// the chunk really inflates to, held about three times over by a read
/// (chunk, the crate's copy, the message), stays under the fuzzer's 256 MiB
/// allocation limit, so that mutants of the bomb are judged by what they claim.
pub const BOMB_ELEMENTS: u32 = 30_000_000;

/// PNG width and height the image bombs claim (144 Mpx, past the core's pixel limit).
pub const BOMB_PNG_SIDE: u32 = 12_000;

/// The decode bombs of issue 19, which the core must refuse within its memory
/// limits (the guard stays quiet on them): a zstd chunk holding one message
/// of 30 M empty structs on the IMU topic, images whose headers claim
/// 12000x12000 pixels, and a recording without chunk indexes whose metadata
/// record claims a 2^31-byte name (the scan must skip it and recover the rest).
pub fn bombs() -> Vec<Seed> {
    vec![
        Seed { name: "bomb-empty-structs-zstd".into(), data: empty_struct_bomb() },
        Seed { name: "bomb-images".into(), data: image_bomb() },
        Seed { name: "bomb-metadata-name".into(), data: metadata_bomb() },
    ]
}

/// A ros2msg schema for `std_msgs/Empty[] items`, with the empty type's section.
pub const BOMB_SCHEMA: &str =
    "std_msgs/Empty[] items\n================================================================================\nMSG: std_msgs/Empty\n";

/// One zstd chunk, one message on [`IMU_TOPIC`] (schema named `sensor_msgs/msg/Imu`,
/// text [`BOMB_SCHEMA`]): CDR header `00 01 00 00`, count [`BOMB_ELEMENTS`],
/// one zero byte per element. 30 MB inflated, a few kilobytes on disk.
pub fn empty_struct_bomb() -> Vec<u8> {
    let channel = Channel {
        topic: IMU_TOPIC.into(),
        schema_name: Imu::TYPE_NAME.into(),
        schema_encoding: "ros2msg".into(),
        schema_data: BOMB_SCHEMA.as_bytes().to_vec(),
        message_encoding: "cdr".into(),
    };
    let placeholder = vec![0, 1, 0, 0, 0, 0, 0, 0];
    let options = WriteOptions::new().compression(Some(Compression::Zstd)).chunk_size(None);
    let small = write(&[channel], &[(0, 1_000_000_000, placeholder)], options, false);
    let mut parsed = crate::structure::parse(&small).expect("the writer's file parses");
    for top in &mut parsed.records {
        if let crate::structure::Top::Chunk(chunk) = top {
            for (opcode, body) in &mut chunk.records {
                if *opcode == mcap::records::op::MESSAGE {
                    body.truncate(22);
                    body.extend_from_slice(&[0, 1, 0, 0]);
                    body.extend_from_slice(&BOMB_ELEMENTS.to_le_bytes());
                    body.resize(body.len() + BOMB_ELEMENTS as usize, 0);
                }
            }
        }
    }
    crate::structure::write(&parsed)
}

/// [`tiny_png`] with its header claiming `side` x `side` pixels (IHDR CRC fixed).
pub fn png_claiming(side: u32) -> Vec<u8> {
    let mut png = tiny_png();
    png[16..20].copy_from_slice(&side.to_be_bytes());
    png[20..24].copy_from_slice(&side.to_be_bytes());
    let crc = crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
    png
}

/// Two CompressedImage messages whose PNG claims 12000x12000 and an Image
/// message whose header claims 12000x12000 RGB with a few bytes of data.
pub fn image_bomb() -> Vec<u8> {
    let png = CompressedImage { header: header("camera", 8), format: "png".into(), data: png_claiming(BOMB_PNG_SIDE) };
    let raw = Image {
        header: header("camera", 9),
        height: BOMB_PNG_SIDE,
        width: BOMB_PNG_SIDE,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: BOMB_PNG_SIDE * 3,
        data: vec![7; 48],
    };
    let samples = [
        ("/camera/png", CompressedImage::TYPE_NAME, png.to_value()),
        ("/camera/png", CompressedImage::TYPE_NAME, png.to_value()),
        ("/camera/image", Image::TYPE_NAME, raw.to_value()),
    ];
    let (channels, messages) = sample_file(&samples, cdr);
    let options = WriteOptions::new().compression(Some(Compression::Zstd)).chunk_size(Some(2048));
    write(&channels, &messages, options, false)
}

/// The typed samples in small uncompressed chunks without chunk indexes (so
/// rovmap scans), with a metadata record after the header whose name length
/// claims 2^31 bytes; its framing (opcode and record length) is intact.
pub fn metadata_bomb() -> Vec<u8> {
    let (channels, messages) = sample_file(&typed_samples(), cdr);
    let file = write(&channels, &messages, small_chunks().emit_chunk_indexes(false), false);
    let mut parsed = crate::structure::parse(&file).expect("the writer's file parses");
    let mut body = (1u32 << 31).to_le_bytes().to_vec();
    body.extend_from_slice(b"fuzz");
    body.extend_from_slice(&0u32.to_le_bytes());
    let at = parsed.offsets[1];
    parsed.records.insert(1, crate::structure::Top::Raw { opcode: mcap::records::op::METADATA, body });
    // The inserted record has no original offset: give it one no other record has.
    parsed.offsets.insert(1, at + u64::MAX / 2);
    crate::structure::write(&parsed)
}

/// CRC-32 (IEEE), as PNG uses it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// A 3x2 RGB PNG (one stored deflate block).
pub fn tiny_png() -> Vec<u8> {
    let (w, h) = (3u32, 2u32);
    let mut raw = Vec::new();
    for y in 0..h {
        raw.push(0); // filter: none
        for x in 0..w {
            raw.extend_from_slice(&[(x * 80) as u8, (y * 120) as u8, 200]);
        }
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &byte in &raw {
        a = (a + byte as u32) % 65521;
        b = (b + a) % 65521;
    }
    let mut zlib = vec![0x78, 0x01, 0x01];
    zlib.extend_from_slice(&(raw.len() as u16).to_le_bytes());
    zlib.extend_from_slice(&(!(raw.len() as u16)).to_le_bytes());
    zlib.extend_from_slice(&raw);
    zlib.extend_from_slice(&((b << 16) | a).to_be_bytes());

    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8; 4], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]); // 8-bit RGB, deflate, no filter, no interlace
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &zlib);
    chunk(b"IEND", &[]);
    png
}

/// An 8x8 mid-grey baseline JPEG (one block, every coefficient zero).
pub fn tiny_jpeg() -> Vec<u8> {
    let mut j = vec![0xff, 0xd8];
    // Quantisation table 0: all ones.
    j.extend_from_slice(&[0xff, 0xdb, 0x00, 0x43, 0x00]);
    j.extend_from_slice(&[1; 64]);
    // Baseline frame: 8 bits, 8x8, one component (id 1, 1x1 sampling, table 0).
    j.extend_from_slice(&[0xff, 0xc0, 0x00, 0x0b, 0x08, 0x00, 0x08, 0x00, 0x08, 0x01, 0x01, 0x11, 0x00]);
    // Huffman tables: DC 0 and AC 0, each one 2-bit code (`00`) for symbol 0.
    for class in [0x00u8, 0x10] {
        j.extend_from_slice(&[0xff, 0xc4, 0x00, 0x14, class, 0, 1]);
        j.extend_from_slice(&[0; 14]);
        j.push(0);
    }
    // Scan: DC difference category 0, then end of block; padded with ones.
    j.extend_from_slice(&[0xff, 0xda, 0x00, 0x08, 0x01, 0x01, 0x00, 0x00, 0x3f, 0x00]);
    j.extend_from_slice(&[0b0000_1111, 0xff, 0xd9]);
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The protobuf seed's messages read back as the same typed messages as
    /// the CDR seed's, so mutants of it start from a file the pipeline uses.
    #[test]
    fn the_protobuf_seed_decodes_to_the_cdr_seeds_messages() {
        let read = |name: &str| {
            let seed = seeds().into_iter().find(|s| s.name == name).expect("seed");
            let mut source = MemorySource(seed.data);
            let recording = Recording::open(&mut source, &mut |_, _| {}).expect("opens");
            let mut decoders = rovmap_core::pipeline::ChannelDecoders::new(&recording);
            let mut warnings = Vec::new();
            let messages: Vec<_> =
                decoders.read(&recording, &mut source, MessageFilter::default(), &mut warnings).collect();
            assert!(warnings.is_empty(), "{name}: {warnings:?}");
            messages
        };
        let protobuf: Vec<_> =
            read("typed-protobuf-chunks").into_iter().filter(|m| m.schema_name.contains('.')).collect();
        let cdr = read("typed-cdr-unchunked");
        assert!(protobuf.len() >= 3, "{} protobuf messages", protobuf.len());
        for m in &protobuf {
            let twin = cdr.iter().find(|c| c.log_time == m.log_time).expect("the same sample in CDR");
            match m.schema_name.as_str() {
                "sensor_msgs.msg.Imu" => assert_eq!(Imu::from_value(&m.value), Imu::from_value(&twin.value)),
                "sensor_msgs.msg.FluidPressure" => {
                    assert_eq!(FluidPressure::from_value(&m.value), FluidPressure::from_value(&twin.value))
                }
                _ => assert_eq!(Float64::from_value(&m.value), Float64::from_value(&twin.value)),
            }
        }
    }

    #[test]
    fn the_tiny_images_decode() {
        let png = CompressedImage { format: "png".into(), data: tiny_png(), ..Default::default() };
        let frame = png.to_rgb().expect("png decodes");
        assert_eq!((frame.width, frame.height), (3, 2));
        assert_eq!(&frame.data[3..6], &[80, 0, 200]);
        let jpeg = CompressedImage { format: "jpeg".into(), data: tiny_jpeg(), ..Default::default() };
        let frame = jpeg.to_rgb().expect("jpeg decodes");
        assert_eq!((frame.width, frame.height), (8, 8));
        assert!(frame.data.iter().all(|&v| (120..=136).contains(&v)), "{:?}", &frame.data[..6]);
        assert_eq!(crate::target::compressed_dimensions(&tiny_png()), Some((3, 2)));
        assert_eq!(crate::target::compressed_dimensions(&tiny_jpeg()), Some((8, 8)));
    }
}
