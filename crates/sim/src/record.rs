//! Sensors and the MCAP writer: turns the trajectory and the renderers into
//! a time-ordered ROS 2 recording.

use std::collections::BTreeSet;
use std::io::{Cursor, Read, Seek, SeekFrom, Write};

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rovmap_core::decode::definitions::{ros1_definition, ros2_definition};
use rovmap_core::decode::ros1_md5::ros1_md5sum;
use rovmap_core::decode::{encode_cdr, encode_ros1, parse_ros1msg, parse_ros2msg, Schema, Value};
use rovmap_core::msgs::mavlink::{Mavlink, ScaledPressure};
use rovmap_core::msgs::to_ros1_layout;
use rovmap_core::msgs::{
    CompressedImage, Float64, FluidPressure, Header, Image, Imu, Pose, PoseStamped, Quaternion, RgbFrame, RosMessage,
    TfMessage, Time, Transform, TransformStamped, Vector3 as RosVector3,
};
use rovmap_core::recording::ros1::{BagCompression, BagConnection, BagWriter};

use crate::frames::{camera_info, overhead_world_from_optical, rov_link_from_optical, scaled_camera};
use crate::motion::{simulate_motion, Trajectory};
use crate::render::{OverheadRenderer, RovRenderer, RovViewOptions};
use crate::rng::{mix64, Rng, Stream};
use crate::scenario::{OutputForm, Scenario};
use crate::world::World;
use crate::SimError;

/// Topic names.
pub mod topics {
    /// IMU.
    pub const IMU: &str = "/mavros/imu/data";
    /// Barometer.
    pub const PRESSURE: &str = "/mavros/imu/static_pressure";
    /// Overhead JPEG frames.
    pub const OVERHEAD_COMPRESSED: &str = "/overhead/image_raw/compressed";
    /// Overhead raw frames (when `overhead_camera.raw`).
    pub const OVERHEAD_RAW: &str = "/overhead/image_raw";
    /// Overhead calibration.
    pub const OVERHEAD_INFO: &str = "/overhead/camera_info";
    /// ROV camera JPEG frames.
    pub const ROV_COMPRESSED: &str = "/rov/camera/image_raw/compressed";
    /// ROV camera raw frames (when `rov_camera.raw`).
    pub const ROV_RAW: &str = "/rov/camera/image_raw";
    /// ROV camera calibration.
    pub const ROV_INFO: &str = "/rov/camera/camera_info";
    /// Camera tilt, degrees.
    pub const TILT: &str = "/rov/camera/tilt";
    /// Static transforms.
    pub const TF_STATIC: &str = "/tf_static";
    /// Ground-truth base_link pose in map.
    pub const GROUND_TRUTH: &str = "/ground_truth/pose";
    /// The lab's overhead GoPro, raw `bgr8` (the lab form).
    pub const LAB_OVERHEAD: &str = "/TestOps/Camera";
    /// mavros' MAVLink stream from the autopilot, the Bar30 inside it (the lab form).
    pub const LAB_MAVLINK: &str = "/mavlink/from";
}

/// Frame ids.
pub mod frame_ids {
    /// World.
    pub const MAP: &str = "map";
    /// ROV body.
    pub const BASE_LINK: &str = "base_link";
    /// IMU.
    pub const IMU: &str = "imu_link";
    /// Pressure sensor.
    pub const BAR30: &str = "bar30";
    /// Overhead camera.
    pub const OVERHEAD_OPTICAL: &str = "overhead_camera_optical";
    /// ROV camera mount (before the tilt).
    pub const ROV_CAMERA_LINK: &str = "rov_camera_link";
    /// ROV camera optical frame.
    pub const ROV_CAMERA_OPTICAL: &str = "rov_camera_optical";
    /// The yellow patch.
    pub const PATCH: &str = "patch";
}

/// Name of the ground-truth metadata record.
pub const GROUND_TRUTH_METADATA: &str = "rovmap.ground_truth";
pub use rovmap_core::recording::SIMULATOR_METADATA;

fn encode_err(what: &str, e: impl std::fmt::Display) -> SimError {
    SimError::Output { message: format!("{what}: {e}") }
}

struct Channel {
    id: u16,
    schema: Schema,
    sequence: u32,
}

struct Out<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: Vec<Channel>,
}

impl<W: Write + Seek> Out<W> {
    fn channel(&mut self, topic: &str, type_name: &str) -> Result<usize, SimError> {
        let text =
            ros2_definition(type_name).ok_or_else(|| encode_err("schema", format!("no definition of {type_name}")))?;
        let schema = parse_ros2msg(type_name, text).map_err(|e| encode_err(type_name, e))?;
        let schema_id =
            self.writer.add_schema(type_name, "ros2msg", text.as_bytes()).map_err(|e| encode_err("mcap schema", e))?;
        let id = self
            .writer
            .add_channel(schema_id, topic, "cdr", &Default::default())
            .map_err(|e| encode_err("mcap channel", e))?;
        self.channels.push(Channel { id, schema, sequence: 0 });
        Ok(self.channels.len() - 1)
    }

    fn write(&mut self, channel: usize, time_ns: u64, value: &Value) -> Result<(), SimError> {
        let ch = self.channels.get_mut(channel).ok_or_else(|| encode_err("channel", channel))?;
        let data = encode_cdr(&ch.schema, value).map_err(|e| encode_err("cdr", e))?;
        ch.sequence = ch.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: ch.id,
            sequence: ch.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer.write_to_known_channel(&header, &data).map_err(|e| encode_err("mcap write", e))
    }
}

/// A ROS 1 bag being written: each connection with its ROS 1 schema.
struct BagOut<W: Write + Seek> {
    writer: BagWriter<W>,
    connections: Vec<(u32, Schema)>,
}

impl<W: Write + Seek> BagOut<W> {
    /// A connection for `type_name` (the ROS 2 name; the bag gets the ROS 1
    /// type, its definition and md5sum).
    fn channel(&mut self, topic: &str, type_name: &str) -> Result<usize, SimError> {
        let ros1_type = type_name.replace("/msg/", "/");
        let text = ros1_definition(&ros1_type)
            .ok_or_else(|| encode_err("schema", format!("no ROS 1 definition of {ros1_type}")))?;
        let schema = parse_ros1msg(&ros1_type, text).map_err(|e| encode_err(&ros1_type, e))?;
        let md5sum = ros1_md5sum(&ros1_type, text).map_err(|e| encode_err(&ros1_type, e))?;
        let conn = self.writer.add_connection(BagConnection {
            topic: topic.into(),
            type_name: ros1_type,
            md5sum,
            message_definition: text.into(),
            latching: false,
        });
        self.connections.push((conn, schema));
        Ok(self.connections.len() - 1)
    }

    fn write(&mut self, channel: usize, time_ns: u64, value: &Value) -> Result<(), SimError> {
        let (conn, schema) = self.connections.get(channel).ok_or_else(|| encode_err("connection", channel))?;
        let data = encode_ros1(schema, &to_ros1_layout(value)).map_err(|e| encode_err("ros1", e))?;
        self.writer.write(*conn, time_ns, &data).map_err(|e| encode_err("bag write", e))
    }
}

/// Where the simulator's messages go.
enum Sink<W: Write + Seek> {
    Mcap(Box<Out<W>>),
    Bag(BagOut<W>),
}

impl<W: Write + Seek> Sink<W> {
    fn channel(&mut self, topic: &str, type_name: &str) -> Result<usize, SimError> {
        match self {
            Sink::Mcap(out) => out.channel(topic, type_name),
            Sink::Bag(out) => out.channel(topic, type_name),
        }
    }

    fn write(&mut self, channel: usize, time_ns: u64, value: &Value) -> Result<(), SimError> {
        match self {
            Sink::Mcap(out) => out.write(channel, time_ns, value),
            Sink::Bag(out) => out.write(channel, time_ns, value),
        }
    }
}

/// What happens at one instant, in the order written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Event {
    GroundTruth(u64),
    Imu(u64),
    Pressure(u64),
    Tilt(u64),
    Overhead(u64),
    RovImage(u64),
}

impl Event {
    fn rank(&self) -> u8 {
        match self {
            Event::GroundTruth(_) => 0,
            Event::Imu(_) => 1,
            Event::Pressure(_) => 2,
            Event::Tilt(_) => 3,
            Event::Overhead(_) => 4,
            Event::RovImage(_) => 5,
        }
    }
}

/// Sample times of a sensor at `rate_hz` over the run, ns since the start.
fn sample_times(duration_s: f64, rate_hz: f64) -> impl Iterator<Item = (u64, u64)> {
    let count = (duration_s * rate_hz + 1e-9).floor() as u64;
    (0..=count).map(move |k| (k, (k as f64 * 1e9 / rate_hz).round() as u64))
}

/// The header stamp of a message logged `offset_ns` after the start, its
/// clock `shift_ns` from the log times (`output.header_stamp_offset_s`).
fn stamp(start_ns: u64, offset_ns: u64, shift_ns: i64) -> Time {
    Time::from_nanos((start_ns + offset_ns).saturating_add_signed(shift_ns))
}

fn ros_vec(v: &Vector3<f64>) -> RosVector3 {
    RosVector3 { x: v.x, y: v.y, z: v.z }
}

fn transform(parent: &str, child: &str, iso: &Isometry3<f64>, time: Time) -> TransformStamped {
    TransformStamped {
        header: Header { stamp: time, frame_id: parent.into() },
        child_frame_id: child.into(),
        transform: Transform {
            translation: ros_vec(&iso.translation.vector),
            rotation: Quaternion::from_na(&iso.rotation),
        },
    }
}

fn translation(v: [f64; 3]) -> Isometry3<f64> {
    Isometry3::translation(v[0], v[1], v[2])
}

/// Baseline JPEG, 4:2:0 chroma subsampling, standard Huffman tables.
fn jpeg(frame: &RgbFrame, quality: u8) -> Result<Vec<u8>, SimError> {
    let (w, h) = match (u16::try_from(frame.width), u16::try_from(frame.height)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => return Err(encode_err("jpeg", format!("{}x{} is too large for JPEG", frame.width, frame.height))),
    };
    let mut buf = Vec::new();
    let mut encoder = jpeg_encoder::Encoder::new(&mut buf, quality);
    encoder.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_0);
    // Optimised Huffman tables with 4:2:0 are misdecoded by zune-jpeg 0.5
    // (the image crate's decoder, which rovmap-core uses): keep the standard tables.
    encoder.set_optimized_huffman_tables(false);
    encoder.encode(&frame.data, w, h, jpeg_encoder::ColorType::Rgb).map_err(|e| encode_err("jpeg", e))?;
    Ok(buf)
}

fn image_value(frame: RgbFrame, header: Header, raw: bool, quality: u8) -> Result<Value, SimError> {
    if raw {
        Ok(Image {
            header,
            height: frame.height,
            width: frame.width,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: frame.width * 3,
            data: frame.data,
        }
        .to_value())
    } else {
        Ok(CompressedImage { header, format: "jpeg".into(), data: jpeg(&frame, quality)? }.to_value())
    }
}

/// A frame as cv_bridge publishes OpenCV's: raw `bgr8`.
fn bgr8_image(frame: RgbFrame, header: Header) -> Value {
    let mut data = frame.data;
    for pixel in data.chunks_exact_mut(3) {
        pixel.swap(0, 2);
    }
    Image {
        header,
        height: frame.height,
        width: frame.width,
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: frame.width * 3,
        data,
    }
    .to_value()
}

/// What mavros relays from the autopilot around one Bar30 reading: the
/// reading as `SCALED_PRESSURE2` (press_abs in hPa, a float32), the
/// autopilot's own barometer (`SCALED_PRESSURE`, at the surface), `ATTITUDE`,
/// and a `HEARTBEAT` once a second.
fn autopilot_stream(bar30: &FluidPressure, state: &crate::motion::TruthState, k: u64, rate_hz: f64) -> Vec<Mavlink> {
    let boot_ms = (bar30.header.stamp.to_secs() * 1e3) as u32;
    let reading = |pa: f64| ScaledPressure {
        time_boot_ms: boot_ms,
        press_abs_hpa: (pa / 100.0) as f32,
        press_diff_hpa: 0.0,
        temperature_cdeg: 1850,
    };
    let header = bar30.header.clone();
    let mut attitude = boot_ms.to_le_bytes().to_vec();
    for v in [state.euler.x, state.euler.y, state.euler.z, 0.0, 0.0, 0.0] {
        attitude.extend_from_slice(&(v as f32).to_le_bytes());
    }
    let mut stream = vec![
        Mavlink::with_payload(header.clone(), 137, &reading(bar30.fluid_pressure).to_payload()),
        Mavlink::with_payload(header.clone(), 29, &reading(101_325.0).to_payload()),
        Mavlink::with_payload(header.clone(), 30, &attitude),
    ];
    if k.is_multiple_of(rate_hz.round().max(1.0) as u64) {
        stream.push(Mavlink::with_payload(header, 0, &[0, 0, 0, 0, 12, 3, 81, 4, 3]));
    }
    stream
}

/// The ground truth stored in the `rovmap.ground_truth` metadata record.
#[derive(serde::Serialize)]
struct LitterTruth<'a> {
    id: usize,
    class: &'a str,
    variant: &'a str,
    x: f64,
    y: f64,
    z: f64,
    yaw: f64,
    length: f64,
    width: f64,
    height: f64,
}

/// Simulates `scenario` into an MCAP recording written to `writer`.
/// `progress` gets the fraction done (0..1).
///
/// The writer must also be readable: mcap 0.25 writes the summary's schema
/// and channel records in hash-map order, so they are put back in id order
/// afterwards (see [`canonicalize_summary`]), making the file byte-identical
/// across runs.
pub fn simulate_to<W: Read + Write + Seek>(
    scenario: &Scenario,
    writer: W,
    progress: &mut dyn FnMut(f64),
) -> Result<W, SimError> {
    scenario.validate()?;
    let world = World::new(scenario)?;
    let trajectory = simulate_motion(scenario);
    let start_ns = scenario.start_time_s * 1_000_000_000;
    let duration = scenario.duration_s;

    let lab = scenario.output.form == OutputForm::LabBag;
    let mut out = if lab {
        // `rosbag record`'s default: uncompressed chunks.
        let chunk = usize::try_from(scenario.output.chunk_size_bytes).unwrap_or(usize::MAX);
        let writer = BagWriter::new(writer, BagCompression::None, chunk).map_err(|e| encode_err("bag", e))?;
        Sink::Bag(BagOut { writer, connections: Vec::new() })
    } else {
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(scenario.output.zstd_level)
            .compression_threads(0)
            .chunk_size(Some(scenario.output.chunk_size_bytes))
            .profile("ros2")
            .library(concat!("rovmap-sim ", env!("CARGO_PKG_VERSION")));
        let writer = options.create(writer).map_err(|e| encode_err("mcap", e))?;
        Sink::Mcap(Box::new(Out { writer, channels: Vec::new() }))
    };

    let oc = &scenario.overhead_camera;
    let rc = &scenario.rov_camera;
    let ch_tf = if lab { usize::MAX } else { out.channel(topics::TF_STATIC, TfMessage::TYPE_NAME)? };
    let ch_gt = out.channel(topics::GROUND_TRUTH, PoseStamped::TYPE_NAME)?;
    let ch_imu = out.channel(topics::IMU, Imu::TYPE_NAME)?;
    let ch_pressure = if lab {
        out.channel(topics::LAB_MAVLINK, Mavlink::TYPE_NAME)?
    } else {
        out.channel(topics::PRESSURE, FluidPressure::TYPE_NAME)?
    };
    let ch_tilt = out.channel(topics::TILT, Float64::TYPE_NAME)?;
    let (ch_over_info, ch_over_img) = if oc.enabled && lab {
        (usize::MAX, out.channel(topics::LAB_OVERHEAD, Image::TYPE_NAME)?)
    } else if oc.enabled {
        let info = out.channel(topics::OVERHEAD_INFO, "sensor_msgs/msg/CameraInfo")?;
        let img = if oc.raw {
            out.channel(topics::OVERHEAD_RAW, Image::TYPE_NAME)?
        } else {
            out.channel(topics::OVERHEAD_COMPRESSED, CompressedImage::TYPE_NAME)?
        };
        (info, img)
    } else {
        (usize::MAX, usize::MAX)
    };
    let (ch_rov_info, ch_rov_img) = if rc.enabled {
        let info = if lab { usize::MAX } else { out.channel(topics::ROV_INFO, "sensor_msgs/msg/CameraInfo")? };
        let img = if rc.raw {
            out.channel(topics::ROV_RAW, Image::TYPE_NAME)?
        } else {
            out.channel(topics::ROV_COMPRESSED, CompressedImage::TYPE_NAME)?
        };
        (info, img)
    } else {
        (usize::MAX, usize::MAX)
    };

    // Metadata: ground truth and the simulator.
    let litter: Vec<LitterTruth> = world
        .litter()
        .iter()
        .map(|o| LitterTruth {
            id: o.id,
            class: o.class.name(),
            variant: &o.variant,
            x: o.center[0],
            y: o.center[1],
            z: o.center[2],
            yaw: o.yaw,
            length: o.length,
            width: o.width,
            height: o.height,
        })
        .collect();
    let mut gt = std::collections::BTreeMap::new();
    gt.insert("litter".to_string(), serde_json::to_string(&litter).map_err(|e| encode_err("json", e))?);
    gt.insert(
        "patch".to_string(),
        serde_json::json!({ "size_m": scenario.rov.patch_size_m, "height_m": scenario.rov.patch_height_m }).to_string(),
    );
    gt.insert("scenario".to_string(), scenario.to_toml()?);
    gt.insert("seed".to_string(), scenario.seed.to_string());
    gt.insert(
        "frames".to_string(),
        serde_json::json!({
            "world": "map: ENU, origin at the pool centre on the water surface, z up",
            "overhead_camera_optical": "looks straight down; image x = world +x, image y = world -y",
            "rov_camera_optical": "base_link -> rov_camera_link (static) -> Ry(tilt from /rov/camera/tilt, positive down) -> standard optical rotation",
            "imu_yaw_offset_deg": scenario.imu.yaw_offset_deg,
        })
        .to_string(),
    );
    // A bag has no metadata records: the lab form's ground truth is its pose topic alone.
    if let Sink::Mcap(mcap_out) = &mut out {
        mcap_out
            .writer
            .write_metadata(&mcap::records::Metadata { name: GROUND_TRUTH_METADATA.into(), metadata: gt })
            .map_err(|e| encode_err("mcap metadata", e))?;
        let mut sim = std::collections::BTreeMap::new();
        sim.insert("name".to_string(), "rovmap-sim".to_string());
        sim.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        sim.insert("format".to_string(), "1".to_string());
        mcap_out
            .writer
            .write_metadata(&mcap::records::Metadata { name: SIMULATOR_METADATA.into(), metadata: sim })
            .map_err(|e| encode_err("mcap metadata", e))?;
    }

    // Static transforms.
    let shift_ns = (scenario.output.header_stamp_offset_s * 1e9).round() as i64;
    let t0 = stamp(start_ns, 0, shift_ns);
    let tf = TfMessage {
        transforms: vec![
            transform(frame_ids::MAP, frame_ids::OVERHEAD_OPTICAL, &overhead_world_from_optical(oc.position_m), t0),
            transform(frame_ids::BASE_LINK, frame_ids::IMU, &translation(scenario.imu.translation_m), t0),
            transform(frame_ids::BASE_LINK, frame_ids::BAR30, &translation(scenario.pressure.translation_m), t0),
            transform(frame_ids::BASE_LINK, frame_ids::ROV_CAMERA_LINK, &translation(rc.translation_m), t0),
            transform(
                frame_ids::ROV_CAMERA_LINK,
                frame_ids::ROV_CAMERA_OPTICAL,
                &Isometry3::from_parts(nalgebra::Translation3::identity(), rov_link_from_optical()),
                t0,
            ),
            transform(
                frame_ids::BASE_LINK,
                frame_ids::PATCH,
                &translation([0.0, 0.0, scenario.rov.patch_height_m]),
                t0,
            ),
        ],
    };
    if !lab {
        out.write(ch_tf, start_ns, &tf.to_value())?;
    }

    // The schedule.
    let mut events: Vec<(u64, Event)> = Vec::new();
    events
        .extend(sample_times(duration, scenario.output.ground_truth_rate_hz).map(|(k, t)| (t, Event::GroundTruth(k))));
    events.extend(sample_times(duration, scenario.imu.rate_hz).map(|(k, t)| (t, Event::Imu(k))));
    let dropouts = &scenario.events.pressure_dropouts_s;
    events.extend(
        sample_times(duration, scenario.pressure.rate_hz)
            .filter(|(_, t)| {
                let s = *t as f64 * 1e-9;
                !dropouts.iter().any(|w| s >= w[0] && s <= w[1])
            })
            .map(|(k, t)| (t, Event::Pressure(k))),
    );
    events.extend(sample_times(duration, rc.tilt_rate_hz).map(|(k, t)| (t, Event::Tilt(k))));
    if oc.enabled {
        events.extend(sample_times(duration, oc.rate_hz).map(|(k, t)| (t, Event::Overhead(k))));
    }
    if rc.enabled {
        events.extend(sample_times(duration, rc.rate_hz).map(|(k, t)| (t, Event::RovImage(k))));
    }
    events.sort_by_key(|(t, e)| (*t, e.rank(), *e));
    let frames_total =
        events.iter().filter(|(_, e)| matches!(e, Event::Overhead(_) | Event::RovImage(_))).count().max(1);
    let nan_imu: BTreeSet<u64> =
        scenario.events.nan_imu_at_s.iter().map(|t| (t * scenario.imu.rate_hz).round().max(0.0) as u64).collect();

    let over_camera = scaled_camera(&oc.calibration, oc.resolution_scale);
    let overhead = oc.enabled.then(|| OverheadRenderer::new(scenario, &world, over_camera.clone(), &trajectory));
    let rov_camera = scaled_camera(&rc.calibration, rc.resolution_scale);
    let rov_renderer = rc.enabled.then(|| RovRenderer::new(scenario, rov_camera.clone()));

    let mut imu = ImuModel::new(scenario);
    let mut pressure_rng = Rng::new(scenario.seed, Stream::Pressure);
    let pr = &scenario.pressure;
    let rho_g = pr.water_density_kg_m3 * scenario.gravity_m_s2;
    let mut frames_done = 0usize;
    progress(0.0);
    for (t_ns, event) in events {
        let time = stamp(start_ns, t_ns, shift_ns);
        let log = start_ns + t_ns;
        let t_s = t_ns as f64 * 1e-9;
        match event {
            Event::GroundTruth(_) => {
                let state = trajectory.at(t_s);
                let msg = PoseStamped {
                    header: Header { stamp: time, frame_id: frame_ids::MAP.into() },
                    pose: Pose {
                        position: ros_vec(&state.position),
                        orientation: Quaternion::from_na(&state.rotation()),
                    },
                };
                out.write(ch_gt, log, &msg.to_value())?;
            }
            Event::Imu(k) => {
                let msg = imu.sample(&trajectory, t_s, time, nan_imu.contains(&k));
                out.write(ch_imu, log, &msg.to_value())?;
            }
            Event::Pressure(k) => {
                let state = trajectory.at(t_s);
                let bar30 = state.world_from_base() * Point3::from(Vector3::from(pr.translation_m));
                let depth = (-bar30.z).max(0.0);
                let noise = pressure_rng.gaussian() * pr.noise_m;
                let msg = FluidPressure {
                    header: Header { stamp: time, frame_id: frame_ids::BAR30.into() },
                    fluid_pressure: pr.atmospheric_pa + rho_g * (depth + noise),
                    variance: (pr.noise_m * rho_g).powi(2),
                };
                if lab {
                    for m in autopilot_stream(&msg, &state, k, pr.rate_hz) {
                        out.write(ch_pressure, log, &m.to_value())?;
                    }
                } else {
                    out.write(ch_pressure, log, &msg.to_value())?;
                }
            }
            Event::Tilt(_) => {
                let msg = Float64 { data: trajectory.at(t_s).tilt_deg };
                out.write(ch_tilt, log, &msg.to_value())?;
            }
            Event::Overhead(k) => {
                if let Some(renderer) = &overhead {
                    let state = trajectory.at(t_s);
                    let frame = renderer.render(&world, &state, t_s, k);
                    let header = Header { stamp: time, frame_id: frame_ids::OVERHEAD_OPTICAL.into() };
                    let value = if lab {
                        bgr8_image(frame, header)
                    } else {
                        out.write(ch_over_info, log, &camera_info(&over_camera, header.clone()).to_value())?;
                        image_value(frame, header, oc.raw, oc.jpeg_quality)?
                    };
                    out.write(ch_over_img, log, &value)?;
                }
                frames_done += 1;
                progress(frames_done as f64 / frames_total as f64);
            }
            Event::RovImage(k) => {
                if let Some(renderer) = &rov_renderer {
                    let state = trajectory.at(t_s);
                    let world_from_base = state.world_from_base();
                    let pose = world_from_base * crate::frames::base_from_rov_optical(rc.translation_m, state.tilt_deg);
                    let opts = RovViewOptions {
                        time_s: t_s,
                        noise_std: rc.noise_std,
                        noise_seed: mix64(scenario.seed ^ k.wrapping_mul(0x9E37_79B9)),
                        headlight_strength: rc.headlight_strength,
                        blur_px: rc.blur_px,
                        world_from_base: Some(world_from_base),
                    };
                    let view = renderer.render(&world, &pose, &opts);
                    let header = Header { stamp: time, frame_id: frame_ids::ROV_CAMERA_OPTICAL.into() };
                    if !lab {
                        out.write(ch_rov_info, log, &camera_info(&rov_camera, header.clone()).to_value())?;
                    }
                    let value = image_value(view.image, header, rc.raw, rc.jpeg_quality)?;
                    out.write(ch_rov_img, log, &value)?;
                }
                frames_done += 1;
                progress(frames_done as f64 / frames_total as f64);
            }
        }
    }
    let inner = match out {
        Sink::Mcap(mut mcap_out) => {
            mcap_out.writer.finish().map_err(|e| encode_err("mcap finish", e))?;
            let mut inner = mcap_out.writer.into_inner();
            canonicalize_summary(&mut inner)?;
            inner
        }
        Sink::Bag(bag) => bag.writer.finish().map_err(|e| encode_err("bag finish", e))?,
    };
    progress(1.0);
    Ok(inner)
}

/// Simulates `scenario` straight into the file at `path` (created or
/// truncated), streaming: memory stays at a few frames whatever the
/// recording's length. Returns the file's size in bytes. `rovmap-sim` writes
/// recordings through this.
pub fn simulate_to_file(
    scenario: &Scenario,
    path: &std::path::Path,
    progress: &mut dyn FnMut(f64),
) -> Result<u64, SimError> {
    let io_err =
        |what: &str, e: std::io::Error| SimError::Output { message: format!("{what} `{}`: {e}", path.display()) };
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(path)
        .map_err(|e| io_err("creating", e))?;
    let file = simulate_to(scenario, ReadableBufWriter(std::io::BufWriter::with_capacity(1 << 20, file)), progress)?;
    let file = file.0.into_inner().map_err(|e| io_err("writing", e.into_error()))?;
    file.sync_all().map_err(|e| io_err("writing", e))?;
    file.metadata().map(|m| m.len()).map_err(|e| io_err("reading the size of", e))
}

/// A buffered file that can also be read back: the writer rewrites the summary
/// section once the recording is written ([`canonicalize_summary`]).
struct ReadableBufWriter(std::io::BufWriter<std::fs::File>);

impl Write for ReadableBufWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

impl Seek for ReadableBufWriter {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.seek(pos)
    }
}

impl Read for ReadableBufWriter {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.flush()?;
        self.0.get_mut().read(buf)
    }
}

/// Simulates `scenario` into an in-memory MCAP recording.
pub fn simulate(scenario: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<Vec<u8>, SimError> {
    Ok(simulate_to(scenario, Cursor::new(Vec::new()), progress)?.into_inner())
}

/// The IMU: truth plus white noise and constant biases.
struct ImuModel {
    rng: Rng,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
    orientation_std: [f64; 3],
    gyro_std: f64,
    accel_std: f64,
    yaw_offset: f64,
    lever: Vector3<f64>,
    gravity: f64,
}

impl ImuModel {
    fn new(s: &Scenario) -> ImuModel {
        let mut rng = Rng::new(s.seed, Stream::Imu);
        let i = &s.imu;
        let gb = i.gyro_bias_deg_s.to_radians();
        let gyro_bias = Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()) * gb;
        let accel_bias = Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()) * i.accel_bias_m_s2;
        ImuModel {
            rng,
            gyro_bias,
            accel_bias,
            orientation_std: i.orientation_noise_rad,
            gyro_std: i.gyro_noise_deg_s.to_radians(),
            accel_std: i.accel_noise_m_s2,
            yaw_offset: i.yaw_offset_deg.to_radians(),
            lever: Vector3::from(i.translation_m),
            gravity: s.gravity_m_s2,
        }
    }

    fn sample(&mut self, trajectory: &Trajectory, t_s: f64, time: Time, nan: bool) -> Imu {
        let state = trajectory.at(t_s);
        let mut g = || self.rng.gaussian();
        let (roll, pitch, yaw) = (state.euler.x, state.euler.y, state.euler.z);
        let [sr, sp, sy] = self.orientation_std;
        let noisy =
            UnitQuaternion::from_euler_angles(roll + sr * g(), pitch + sp * g(), yaw + sy * g() + self.yaw_offset);
        let omega = state.angular_velocity_body();
        let gyro = omega + self.gyro_bias + Vector3::new(g(), g(), g()) * self.gyro_std;
        // Specific force at the IMU: R_imu_world (a_imu + g z), with the lever arm.
        let rot = state.rotation();
        let alpha = trajectory.angular_acceleration_body(t_s);
        let lever_acc_body = alpha.cross(&self.lever) + omega.cross(&omega.cross(&self.lever));
        let specific = rot.inverse() * (state.acceleration + Vector3::new(0.0, 0.0, self.gravity)) + lever_acc_body;
        let accel = specific + self.accel_bias + Vector3::new(g(), g(), g()) * self.accel_std;
        let diag = |v: [f64; 3]| [v[0], 0.0, 0.0, 0.0, v[1], 0.0, 0.0, 0.0, v[2]];
        let mut msg = Imu {
            header: Header { stamp: time, frame_id: frame_ids::IMU.into() },
            orientation: Quaternion::from_na(&noisy),
            orientation_covariance: diag([sr * sr, sp * sp, sy * sy]),
            angular_velocity: ros_vec(&gyro),
            angular_velocity_covariance: diag([self.gyro_std.powi(2); 3]),
            linear_acceleration: ros_vec(&accel),
            linear_acceleration_covariance: diag([self.accel_std.powi(2); 3]),
        };
        if nan {
            let n = f64::NAN;
            msg.orientation = Quaternion { x: n, y: n, z: n, w: n };
            msg.angular_velocity = RosVector3 { x: n, y: n, z: n };
            msg.linear_acceleration = RosVector3 { x: n, y: n, z: n };
        }
        msg
    }
}

/// A scenario ready to render: world, trajectory and both cameras' renderers.
pub struct Scene {
    scenario: Scenario,
    world: World,
    trajectory: Trajectory,
    overhead: OverheadRenderer,
    rov: RovRenderer,
}

impl Scene {
    /// Builds the world, runs the motion model and prepares both renderers.
    pub fn new(scenario: &Scenario) -> Result<Scene, SimError> {
        scenario.validate()?;
        let world = World::new(scenario)?;
        let trajectory = simulate_motion(scenario);
        let oc = &scenario.overhead_camera;
        let rc = &scenario.rov_camera;
        let overhead =
            OverheadRenderer::new(scenario, &world, scaled_camera(&oc.calibration, oc.resolution_scale), &trajectory);
        let rov = RovRenderer::new(scenario, scaled_camera(&rc.calibration, rc.resolution_scale));
        Ok(Scene { scenario: scenario.clone(), world, trajectory, overhead, rov })
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The ROV's true motion.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The overhead renderer (its camera and pose).
    pub fn overhead(&self) -> &OverheadRenderer {
        &self.overhead
    }

    /// The ROV camera renderer.
    pub fn rov(&self) -> &RovRenderer {
        &self.rov
    }

    /// The overhead image at `time_s` (`frame_index` seeds its noise).
    pub fn render_overhead(&self, time_s: f64, frame_index: u64) -> RgbFrame {
        self.overhead.render(&self.world, &self.trajectory.at(time_s), time_s, frame_index)
    }

    /// The ROV camera's image and litter boxes at `time_s`.
    pub fn render_rov(&self, time_s: f64, frame_index: u64) -> crate::render::RovView {
        let rc = &self.scenario.rov_camera;
        let state = self.trajectory.at(time_s);
        let world_from_base = state.world_from_base();
        let pose = world_from_base * crate::frames::base_from_rov_optical(rc.translation_m, state.tilt_deg);
        let opts = RovViewOptions {
            time_s,
            noise_std: rc.noise_std,
            noise_seed: mix64(self.scenario.seed ^ frame_index.wrapping_mul(0x9E37_79B9)),
            headlight_strength: rc.headlight_strength,
            blur_px: rc.blur_px,
            world_from_base: Some(world_from_base),
        };
        self.rov.render(&self.world, &pose, &opts)
    }
}

/// Sorts the runs of schema and channel records in an MCAP file's summary
/// section by id and recomputes the footer's summary CRC.
///
/// The `mcap` crate's writer (0.25) emits them in `HashMap` iteration order,
/// which differs from run to run. Reordering records within a run keeps every
/// group's offset and length, so the summary offsets stay valid.
pub fn canonicalize_summary<F: Read + Write + Seek>(file: &mut F) -> Result<(), SimError> {
    const FOOTER_LEN: u64 = 1 + 8 + 8 + 8 + 4;
    const MAGIC_LEN: u64 = 8;
    let io = |e: std::io::Error| encode_err("rewriting the summary", e);
    let bad = |what: &str| encode_err("rewriting the summary", what);
    let end = file.seek(SeekFrom::End(0)).map_err(io)?;
    let footer_at = end.checked_sub(FOOTER_LEN + MAGIC_LEN).ok_or_else(|| bad("file too short"))?;
    file.seek(SeekFrom::Start(footer_at)).map_err(io)?;
    let mut footer = [0u8; FOOTER_LEN as usize];
    file.read_exact(&mut footer).map_err(io)?;
    if footer[0] != mcap::records::op::FOOTER {
        return Err(bad("no footer record"));
    }
    let word = |b: &[u8]| u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
    let summary_start = word(&footer[9..17]);
    let old_crc = u32::from_le_bytes(footer[25..29].try_into().unwrap_or([0; 4]));
    if summary_start == 0 {
        return Ok(());
    }
    if summary_start > footer_at {
        return Err(bad("summary start past the footer"));
    }
    let len = usize::try_from(footer_at - summary_start).map_err(|_| bad("summary too large"))?;
    file.seek(SeekFrom::Start(summary_start)).map_err(io)?;
    let mut summary = vec![0u8; len];
    file.read_exact(&mut summary).map_err(io)?;

    // Split into records; sort each run of schemas (by id) and of channels (by id).
    let mut records: Vec<(u8, &[u8])> = Vec::new();
    let mut pos = 0usize;
    while pos < summary.len() {
        let head = summary.get(pos..pos + 9).ok_or_else(|| bad("truncated record"))?;
        let body_len = usize::try_from(word(&head[1..9])).map_err(|_| bad("record too large"))?;
        let rec_end =
            pos.checked_add(9 + body_len).filter(|&e| e <= summary.len()).ok_or_else(|| bad("truncated record"))?;
        records.push((head[0], &summary[pos..rec_end]));
        pos = rec_end;
    }
    let id_of = |r: &[u8]| r.get(9..11).map(|b| u16::from_le_bytes([b[0], b[1]])).unwrap_or(0);
    let mut out = Vec::with_capacity(summary.len());
    let mut i = 0;
    while i < records.len() {
        let op = records[i].0;
        let mut j = i;
        while j < records.len() && records[j].0 == op {
            j += 1;
        }
        let mut run: Vec<&[u8]> = records[i..j].iter().map(|r| r.1).collect();
        if op == mcap::records::op::SCHEMA || op == mcap::records::op::CHANNEL {
            run.sort_by_key(|r| id_of(r));
        }
        for r in run {
            out.extend_from_slice(r);
        }
        i = j;
    }
    if out == summary {
        return Ok(());
    }
    file.seek(SeekFrom::Start(summary_start)).map_err(io)?;
    file.write_all(&out).map_err(io)?;
    if old_crc != 0 {
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&out);
        hasher.update(&footer[..25]);
        file.seek(SeekFrom::Start(footer_at + 25)).map_err(io)?;
        file.write_all(&hasher.finalize().to_le_bytes()).map_err(io)?;
    }
    file.seek(SeekFrom::End(0)).map_err(io)?;
    Ok(())
}
