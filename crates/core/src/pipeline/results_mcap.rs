//! A replay's results as an MCAP file that Foxglove and Lichtblick open: the
//! pose as `nav_msgs/Odometry` and `/tf` (ROS 2 CDR), the overhead fix and
//! the ROV camera's boxes as `foxglove.ImageAnnotations`, the maps, the
//! trajectories and the ground truth as `foxglove.SceneUpdate` (JSON), the
//! report, the labels and the profile as metadata records. Optionally the
//! recording's own channels are copied in, so one file opens everything.
//!
//! Everything is on the recording's header-stamp timeline: a message's log
//! time is its stamp, as the image panel matches annotations to images by
//! stamp. Whole-run content (the final map, the ground truth, the
//! trajectories) is stamped at the recording's first instant, so it shows
//! from the start of playback. The topics are [`topics`]; [`foxglove_layout`]
//! is a Foxglove/Lichtblick layout that opens panels on them.

use std::collections::HashMap;
use std::io::{Seek, Write};

use serde_json::{json, Value as Json};

use super::engine::{FixEvent, FixStatus};
use super::replay::Replay;
use super::report::ProcessReport;
use super::setup::Setup;
use crate::decode::definitions::ros2_definition;
use crate::decode::{encode_cdr, parse_ros2msg, Schema};
use crate::ekf::filter::index::*;
use crate::ekf::node::FilteredState;
use crate::evaluation::GroundTruthItem;
use crate::mapping::{MapItem, MapObject};
use crate::msgs::{
    Header, Odometry, Pose, PoseWithCovariance, Quaternion, RosMessage, TfMessage, Time, Transform, TransformStamped,
    Twist, TwistWithCovariance, Vector3,
};
use crate::recording::{ByteSource, MessageFilter, Recording};

/// The topics rovmap writes.
pub mod topics {
    /// The filtered pose (`nav_msgs/Odometry`).
    pub const ODOMETRY_FILTERED: &str = "/rovmap/odometry/filtered";
    /// The smoothed pose (`nav_msgs/Odometry`).
    pub const ODOMETRY_SMOOTHED: &str = "/rovmap/odometry/smoothed";
    /// world -> base_link (filtered) and world -> base_link_smoothed
    /// (`tf2_msgs/TFMessage`); `/rovmap/tf` instead when the copied
    /// recording has a `/tf` of its own.
    pub const TF: &str = "/tf";
    /// [`TF`] when the recording's own `/tf` is copied in.
    pub const TF_BESIDE_SOURCE: &str = "/rovmap/tf";
    /// The overhead fix: centroid, region and status (`foxglove.ImageAnnotations`).
    pub const OVERHEAD_ANNOTATIONS: &str = "/rovmap/overhead/annotations";
    /// The ROV camera's boxes, class, score and track (`foxglove.ImageAnnotations`).
    pub const ROV_ANNOTATIONS: &str = "/rovmap/rov_camera/annotations";
    /// The live fused map as it grew (`foxglove.SceneUpdate`).
    pub const MAP_LIVE: &str = "/rovmap/map/live";
    /// The final map, items with their 2σ ellipses (`foxglove.SceneUpdate`).
    pub const MAP_FINAL: &str = "/rovmap/map/final";
    /// The litter ground truth and each matched item's error line (`foxglove.SceneUpdate`).
    pub const GROUND_TRUTH: &str = "/rovmap/ground_truth";
    /// Both trajectories as lines, and the ground-truth pose's (`foxglove.SceneUpdate`).
    pub const TRAJECTORIES: &str = "/rovmap/trajectories";
}

/// Metadata record names.
pub mod metadata {
    /// `report.json`: the [`ProcessReport`](super::ProcessReport).
    pub const REPORT: &str = "rovmap.report";
    /// `labels.json`: the litter ground truth the report used.
    pub const LABELS: &str = "rovmap.labels";
    /// `profile.toml`: the profile the replay ran with.
    pub const PROFILE: &str = "rovmap.profile";
}

/// The results MCAP could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ResultsMcapError {
    /// The MCAP writer failed (the output's I/O, or a record).
    #[error("writing the results MCAP: {0}")]
    Write(String),
    /// A recorded message could not be copied.
    #[error("copying the recording into the results MCAP: {0}")]
    Source(String),
}

fn write_err(e: impl std::fmt::Display) -> ResultsMcapError {
    ResultsMcapError::Write(e.to_string())
}

/// What the file is made from.
pub struct ResultsMcapInput<'a> {
    /// The whole replay.
    pub replay: &'a Replay,
    /// Its report (the labels are `report.ground_truth`).
    pub report: &'a ProcessReport,
    /// The set-up it ran with (frames, topics, profile).
    pub setup: &'a Setup,
    /// The detector's class names.
    pub class_names: &'a [String],
}

/// One message to write, in memory until all are sorted by log time.
struct Outgoing {
    channel: u16,
    log_time: u64,
    data: Vec<u8>,
}

/// Writes the results to `out`; with `source`, the recording's metadata,
/// channels and messages too (schemas, topics and bytes as recorded), merged
/// in log time with rovmap's. Returns the writer.
pub fn write_results_mcap<W: Write + Seek>(
    out: W,
    input: &ResultsMcapInput,
    source: Option<(&Recording, &mut dyn ByteSource)>,
) -> Result<W, ResultsMcapError> {
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile("ros2")
        .library(concat!("rovmap ", env!("CARGO_PKG_VERSION")));
    let mut writer = options.create(out).map_err(write_err)?;
    let source_has_tf = source.as_ref().is_some_and(|(r, _)| r.channel_by_topic(topics::TF).is_some());
    let tf_topic = if source_has_tf { topics::TF_BESIDE_SOURCE } else { topics::TF };
    let mut results = Results { writer: &mut writer, messages: Vec::new(), cdr: HashMap::new() };
    results.write_all(input, tf_topic)?;
    let mut ours = std::mem::take(&mut results.messages);
    ours.sort_by_key(|m| m.log_time);
    let mut ours = ours.into_iter().peekable();
    let mut sequence = 0u32;
    let mut write_ours = |writer: &mut mcap::Writer<W>, m: Outgoing| {
        sequence = sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: m.channel,
            sequence,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        writer.write_to_known_channel(&header, &m.data).map_err(write_err)
    };
    if let Some((recording, bytes)) = source {
        let copied = crate::recording::convert::add_channels(&mut writer, recording).map_err(write_err)?;
        for raw in recording.messages(bytes, MessageFilter::default()) {
            let raw = raw.map_err(|e| ResultsMcapError::Source(e.to_string()))?;
            while ours.peek().is_some_and(|m| m.log_time <= raw.log_time) {
                write_ours(&mut writer, ours.next().expect("peeked"))?;
            }
            crate::recording::convert::write_message(&mut writer, &copied, &raw).map_err(write_err)?;
        }
    }
    for m in ours {
        write_ours(&mut writer, m)?;
    }
    let report = serde_json::to_string(input.report).map_err(write_err)?;
    let labels = serde_json::to_string(&input.report.ground_truth).map_err(write_err)?;
    for (name, key, value) in [
        (metadata::REPORT, "report.json", report),
        (metadata::LABELS, "labels.json", labels),
        (metadata::PROFILE, "profile.toml", input.setup.profile.to_toml()),
    ] {
        let record = mcap::records::Metadata { name: name.into(), metadata: [(key.to_string(), value)].into() };
        writer.write_metadata(&record).map_err(write_err)?;
    }
    writer.finish().map_err(write_err)?;
    Ok(writer.into_inner())
}

/// Channels and messages being gathered.
struct Results<'w, W: Write + Seek> {
    writer: &'w mut mcap::Writer<W>,
    messages: Vec<Outgoing>,
    /// Parsed ROS 2 schemas, by channel.
    cdr: HashMap<u16, Schema>,
}

impl<W: Write + Seek> Results<'_, W> {
    /// A ROS 2 (CDR) channel of a standard type.
    fn ros_channel(&mut self, topic: &str, type_name: &str) -> Result<u16, ResultsMcapError> {
        let text = ros2_definition(type_name).ok_or_else(|| write_err(format!("no definition of {type_name}")))?;
        let schema = parse_ros2msg(type_name, text).map_err(write_err)?;
        let schema_id = self.writer.add_schema(type_name, "ros2msg", text.as_bytes()).map_err(write_err)?;
        let id = self.writer.add_channel(schema_id, topic, "cdr", &Default::default()).map_err(write_err)?;
        self.cdr.insert(id, schema);
        Ok(id)
    }

    /// A Foxglove-schema JSON channel.
    fn json_channel(&mut self, topic: &str, schema_name: &str) -> Result<u16, ResultsMcapError> {
        let schema = foxglove_json_schema(schema_name);
        let schema_id = self.writer.add_schema(schema_name, "jsonschema", schema.as_bytes()).map_err(write_err)?;
        self.writer.add_channel(schema_id, topic, "json", &Default::default()).map_err(write_err)
    }

    fn push_ros(&mut self, channel: u16, log_time: u64, message: &impl RosMessage) -> Result<(), ResultsMcapError> {
        let schema = &self.cdr[&channel];
        let data = encode_cdr(schema, &message.to_value()).map_err(write_err)?;
        self.messages.push(Outgoing { channel, log_time, data });
        Ok(())
    }

    fn push_json(&mut self, channel: u16, log_time: u64, message: &Json) {
        self.messages.push(Outgoing { channel, log_time, data: message.to_string().into_bytes() });
    }

    fn write_all(&mut self, input: &ResultsMcapInput, tf_topic: &str) -> Result<(), ResultsMcapError> {
        let replay = input.replay;
        let frames = &input.setup.profile.frames;
        let world = frames.world.as_str();
        let smoothed_base = format!("{}_smoothed", frames.base_link);
        // Whole-run content is stamped at the first instant of the run.
        let start = replay
            .trajectory
            .first()
            .map(|s| s.stamp_secs)
            .into_iter()
            .chain(replay.segmentations.first().map(|s| s.stamp_secs))
            .chain(replay.frames.first().map(|f| f.stamp_secs))
            .fold(f64::INFINITY, f64::min);
        let start = if start.is_finite() { start } else { 0.0 };
        // Messages are logged on the recording's clock (a stamp plus the
        // replay's offset), so they interleave with the source's messages and
        // sit on Foxglove's timeline beside them; their headers and
        // `timestamp` fields keep the stamps (an annotation's must match its
        // image's header stamp).
        let logged = |stamp_secs: f64| nanos(stamp_secs + replay.stamp_offset_secs);

        let tf = self.ros_channel(tf_topic, TfMessage::TYPE_NAME)?;
        for (topic, trajectory, child) in [
            (topics::ODOMETRY_FILTERED, &replay.trajectory, frames.base_link.as_str()),
            (topics::ODOMETRY_SMOOTHED, &replay.smoothed, smoothed_base.as_str()),
        ] {
            if trajectory.is_empty() {
                continue;
            }
            let odometry = self.ros_channel(topic, Odometry::TYPE_NAME)?;
            for s in trajectory.iter() {
                let message = odometry_of(s, world, &frames.base_link);
                self.push_ros(odometry, logged(s.stamp_secs), &message)?;
                let transform = TransformStamped {
                    header: message.header.clone(),
                    child_frame_id: child.to_string(),
                    transform: Transform {
                        translation: Vector3 {
                            x: message.pose.pose.position.x,
                            y: message.pose.pose.position.y,
                            z: message.pose.pose.position.z,
                        },
                        rotation: message.pose.pose.orientation,
                    },
                };
                self.push_ros(tf, logged(s.stamp_secs), &TfMessage { transforms: vec![transform] })?;
            }
        }

        if !replay.segmentations.is_empty() {
            let channel = self.json_channel(topics::OVERHEAD_ANNOTATIONS, "foxglove.ImageAnnotations")?;
            let fixes: HashMap<u64, &FixEvent> = replay.fixes.iter().map(|f| (nanos(f.stamp_secs), f)).collect();
            for s in &replay.segmentations {
                let t = nanos(s.stamp_secs);
                let fix = fixes.get(&t);
                let used = fix.is_some_and(|f| f.status == FixStatus::Used);
                let colour = if used { GREEN } else { RED };
                let mut circles = Vec::new();
                let mut points = Vec::new();
                let mut texts = Vec::new();
                if let Some(region) = &s.patch {
                    let (x0, y0, x1, y1) = region.bbox;
                    let (cx, cy) = region.centroid;
                    circles.push(circle(t, cx, cy, 10.0, colour));
                    points.push(line_loop(
                        t,
                        &[(x0, y0), (x1, y0), (x1, y1), (x0, y1)].map(|(x, y)| (x as f64, y as f64)),
                        colour,
                    ));
                    let status = fix.map_or("no fix".to_string(), |f| format!("fix {:?}", f.status).to_lowercase());
                    let at = fix
                        .and_then(|f| f.position_m)
                        .map_or(String::new(), |(x, y)| format!(" at ({x:.3}, {y:.3}) m"));
                    texts.push(text(t, x0 as f64, y0 as f64 - 4.0, &format!("{status}{at}"), colour));
                }
                let message = json!({ "timestamp": time(t), "circles": circles, "points": points, "texts": texts });
                self.push_json(channel, logged(s.stamp_secs), &message);
            }
        }

        if !replay.frames.is_empty() {
            let channel = self.json_channel(topics::ROV_ANNOTATIONS, "foxglove.ImageAnnotations")?;
            for frame in &replay.frames {
                let t = nanos(frame.stamp_secs);
                let mut points = Vec::new();
                let mut texts = Vec::new();
                for (k, d) in frame.detections.iter().enumerate() {
                    let colour = class_colour(d.class_id);
                    let [x0, y0, x1, y1] = d.bbox;
                    points.push(line_loop(t, &[(x0, y0), (x1, y0), (x1, y1), (x0, y1)], colour));
                    let track = frame.tracks.iter().find(|u| u.observation == Some(k));
                    let label = format!(
                        "{} {:.2}{}",
                        class_name(input.class_names, d.class_id),
                        d.score,
                        track.map_or(String::new(), |u| format!(
                            " #{}{}",
                            u.track_id,
                            if u.confirmed { "" } else { "?" }
                        ))
                    );
                    texts.push(text(t, x0, y0 - 4.0, &label, colour));
                }
                let message = json!({ "timestamp": time(t), "circles": [], "points": points, "texts": texts });
                self.push_json(channel, logged(frame.stamp_secs), &message);
            }
        }

        let floor = input.setup.profile.mapping.floor_z_m;
        if !replay.map_history.is_empty() {
            let channel = self.json_channel(topics::MAP_LIVE, "foxglove.SceneUpdate")?;
            for (log_time, map) in &replay.map_history {
                let entities: Vec<Json> = map
                    .fused
                    .iter()
                    .map(|o| item_entity(*log_time, world, &format!("live/{}", o.id), o, floor, input.class_names))
                    .collect();
                let message = json!({ "deletions": [deletion_of_all(*log_time)], "entities": entities });
                self.push_json(channel, *log_time, &message);
            }
        }

        let t0 = logged(start);
        if !replay.final_map.objects.is_empty() || replay.final_map.trajectory.is_some() {
            let channel = self.json_channel(topics::MAP_FINAL, "foxglove.SceneUpdate")?;
            let height = |o: &MapObject| replay.final_map.floor.map_or(floor, |f| f.height_at(o.xy[0], o.xy[1]).0);
            let entities: Vec<Json> = replay
                .final_map
                .objects
                .iter()
                .map(|o| item_entity(t0, world, &format!("final/{}", o.id), &o.into(), height(o), input.class_names))
                .collect();
            self.push_json(channel, t0, &json!({ "deletions": [], "entities": entities }));
        }

        let truth = &input.report.ground_truth;
        if !truth.is_empty() {
            let channel = self.json_channel(topics::GROUND_TRUTH, "foxglove.SceneUpdate")?;
            let chosen = input.report.chosen();
            let mut entities: Vec<Json> = truth.iter().map(|g| truth_entity(t0, world, g, floor)).collect();
            if let Some(evaluation) = &chosen.evaluation {
                let lines: Vec<Json> = evaluation
                    .pairs
                    .iter()
                    .filter_map(|p| {
                        let g = truth.iter().find(|g| g.id == p.truth_id)?;
                        Some(line(&[[g.x, g.y, floor], [g.x + p.dx_m, g.y + p.dy_m, floor]], 0.01, ORANGE, 0))
                    })
                    .collect();
                entities.push(entity(t0, world, "errors", json!({ "lines": lines })));
            }
            self.push_json(channel, t0, &json!({ "deletions": [], "entities": entities }));
        }

        let paths: Vec<(&str, Vec<[f64; 3]>, Rgba)> = [
            ("filtered", replay.trajectory.iter().map(|s| [s.state[X], s.state[Y], s.state[Z]]).collect(), BLUE),
            ("smoothed", replay.smoothed.iter().map(|s| [s.state[X], s.state[Y], s.state[Z]]).collect(), GREEN),
            ("ground_truth", replay.ground_truth.iter().map(|g| g.position).collect(), GREY),
        ]
        .into_iter()
        .filter(|(_, points, _): &(&str, Vec<[f64; 3]>, Rgba)| points.len() > 1)
        .collect();
        if !paths.is_empty() {
            let channel = self.json_channel(topics::TRAJECTORIES, "foxglove.SceneUpdate")?;
            let entities: Vec<Json> = paths
                .iter()
                .map(|(id, points, colour)| entity(t0, world, id, json!({ "lines": [line(points, 0.01, *colour, 0)] })))
                .collect();
            self.push_json(channel, t0, &json!({ "deletions": [], "entities": entities }));
        }
        Ok(())
    }
}

/// A filter state as robot_localization publishes it: pose in `world`, twist
/// in the body frame, the 6x6 covariances from the state's.
fn odometry_of(s: &FilteredState, world: &str, base_link: &str) -> Odometry {
    let block = |first: usize| {
        let mut c = [0.0; 36];
        for r in 0..6 {
            for k in 0..6 {
                c[r * 6 + k] = s.covariance[(first + r, first + k)];
            }
        }
        c
    };
    let q = s.orientation();
    Odometry {
        header: Header { stamp: Time::from_nanos(nanos(s.stamp_secs)), frame_id: world.to_string() },
        child_frame_id: base_link.to_string(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Vector3 { x: s.state[X], y: s.state[Y], z: s.state[Z] },
                orientation: Quaternion::from_na(&q),
            },
            covariance: block(X),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 { x: s.state[VX], y: s.state[VY], z: s.state[VZ] },
                angular: Vector3 { x: s.state[VROLL], y: s.state[VPITCH], z: s.state[VYAW] },
            },
            covariance: block(VX),
        },
    }
}

/// Seconds as integer nanoseconds (negative stamps clamp to 0).
fn nanos(secs: f64) -> u64 {
    (secs.max(0.0) * 1e9).round() as u64
}

fn time(nanos: u64) -> Json {
    json!({ "sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000 })
}

type Rgba = [f64; 4];
const GREEN: Rgba = [0.2, 0.8, 0.3, 1.0];
const RED: Rgba = [0.9, 0.2, 0.2, 1.0];
const BLUE: Rgba = [0.2, 0.45, 0.9, 1.0];
const ORANGE: Rgba = [1.0, 0.55, 0.0, 1.0];
const GREY: Rgba = [0.6, 0.6, 0.6, 1.0];
const PALETTE: [Rgba; 6] = [
    [0.95, 0.3, 0.3, 1.0],
    [0.3, 0.6, 0.95, 1.0],
    [0.95, 0.75, 0.2, 1.0],
    [0.6, 0.4, 0.9, 1.0],
    [0.3, 0.85, 0.75, 1.0],
    [0.95, 0.5, 0.8, 1.0],
];

fn class_colour(class_id: usize) -> Rgba {
    PALETTE[class_id % PALETTE.len()]
}

fn class_name(names: &[String], class_id: usize) -> String {
    names.get(class_id).cloned().unwrap_or_else(|| format!("class {class_id}"))
}

fn colour(c: Rgba) -> Json {
    json!({ "r": c[0], "g": c[1], "b": c[2], "a": c[3] })
}

fn circle(t: u64, x: f64, y: f64, diameter: f64, c: Rgba) -> Json {
    json!({
        "timestamp": time(t), "position": { "x": x, "y": y }, "diameter": diameter, "thickness": 2.0,
        "fill_color": colour([c[0], c[1], c[2], 0.3]), "outline_color": colour(c)
    })
}

/// `foxglove.PointsAnnotation` of type LINE_LOOP (2).
fn line_loop(t: u64, corners: &[(f64, f64)], c: Rgba) -> Json {
    let points: Vec<Json> = corners.iter().map(|&(x, y)| json!({ "x": x, "y": y })).collect();
    json!({
        "timestamp": time(t), "type": 2, "points": points, "outline_color": colour(c), "outline_colors": [],
        "fill_color": colour([0.0, 0.0, 0.0, 0.0]), "thickness": 2.0
    })
}

fn text(t: u64, x: f64, y: f64, text: &str, c: Rgba) -> Json {
    json!({
        "timestamp": time(t), "position": { "x": x, "y": y.max(12.0) }, "text": text, "font_size": 14.0,
        "text_color": colour(c), "background_color": colour([0.0, 0.0, 0.0, 0.6])
    })
}

fn pose_at(p: [f64; 3]) -> Json {
    json!({ "position": { "x": p[0], "y": p[1], "z": p[2] }, "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } })
}

/// `foxglove.LinePrimitive`; `kind` 0 is LINE_STRIP, 1 LINE_LOOP.
fn line(points: &[[f64; 3]], thickness: f64, c: Rgba, kind: u8) -> Json {
    let points: Vec<Json> = points.iter().map(|p| json!({ "x": p[0], "y": p[1], "z": p[2] })).collect();
    json!({
        "type": kind, "pose": pose_at([0.0; 3]), "thickness": thickness, "scale_invariant": false,
        "points": points, "color": colour(c), "colors": [], "indices": []
    })
}

fn text_primitive(p: [f64; 3], text: &str, c: Rgba) -> Json {
    json!({ "pose": pose_at(p), "billboard": true, "font_size": 14.0, "scale_invariant": true, "color": colour(c), "text": text })
}

/// A `foxglove.SceneEntity` with the primitives in `parts` (`{"spheres": [...], ...}`),
/// the other primitive lists empty.
fn entity(t: u64, frame: &str, id: &str, parts: Json) -> Json {
    let mut e = json!({
        "timestamp": time(t), "frame_id": frame, "id": id, "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": false, "metadata": [], "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": []
    });
    if let (Json::Object(e), Json::Object(parts)) = (&mut e, parts) {
        e.extend(parts);
    }
    e
}

fn deletion_of_all(t: u64) -> Json {
    json!({ "timestamp": time(t), "type": 1, "id": "" })
}

/// A map item: a sphere at its position, its 2σ ellipse, and a label.
fn item_entity(t: u64, frame: &str, id: &str, o: &MapItem, z: f64, names: &[String]) -> Json {
    let c = class_colour(o.class_id);
    let centre = [o.xy[0], o.xy[1], z];
    let sphere = json!({ "pose": pose_at(centre), "size": { "x": 0.05, "y": 0.05, "z": 0.05 }, "color": colour(c) });
    let label = format!("{} #{} ({} obs.)", class_name(names, o.class_id), o.id, o.observations);
    entity(
        t,
        frame,
        id,
        json!({
            "spheres": [sphere],
            "lines": [line(&ellipse_2sigma(o.xy, o.covariance, z), 0.005, c, 1)],
            "texts": [text_primitive([centre[0], centre[1], z + 0.08], &label, c)],
        }),
    )
}

/// The 2σ ellipse of a 2x2 covariance (row-major) around `xy`, as 32 points.
fn ellipse_2sigma(xy: [f64; 2], covariance: [f64; 4], z: f64) -> Vec<[f64; 3]> {
    let m = nalgebra::Matrix2::new(covariance[0], covariance[1], covariance[2], covariance[3]);
    let m = (m + m.transpose()) * 0.5;
    let eig = m.symmetric_eigen();
    (0..32)
        .map(|k| {
            let a = k as f64 / 32.0 * std::f64::consts::TAU;
            let local = nalgebra::Vector2::new(
                2.0 * eig.eigenvalues[0].max(0.0).sqrt() * a.cos(),
                2.0 * eig.eigenvalues[1].max(0.0).sqrt() * a.sin(),
            );
            let p = eig.eigenvectors * local;
            [xy[0] + p[0], xy[1] + p[1], z]
        })
        .collect()
}

/// A ground-truth item: a grey cube and its id.
fn truth_entity(t: u64, frame: &str, g: &GroundTruthItem, z: f64) -> Json {
    let cube =
        json!({ "pose": pose_at([g.x, g.y, z]), "size": { "x": 0.04, "y": 0.04, "z": 0.01 }, "color": colour(GREY) });
    let label = format!("truth {}{}", g.id, g.class.as_deref().map_or(String::new(), |c| format!(" ({c})")));
    entity(
        t,
        frame,
        &format!("truth/{}", g.id),
        json!({ "cubes": [cube], "texts": [text_primitive([g.x, g.y, z + 0.05], &label, GREY)] }),
    )
}

/// A JSON Schema for the channel's schema record: the message's top-level
/// fields and their JSON types. Foxglove and Lichtblick recognise the
/// message by the schema's name; the text documents the fields for message
/// paths. The full definitions are Foxglove's (`@foxglove/schemas`), against
/// which the tests validate every message written.
fn foxglove_json_schema(name: &str) -> String {
    let time =
        json!({ "type": "object", "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } } });
    let array = json!({ "type": "array", "items": { "type": "object" } });
    let properties = match name {
        "foxglove.ImageAnnotations" => json!({ "timestamp": time, "circles": array, "points": array, "texts": array }),
        _ => json!({ "deletions": array, "entities": array }),
    };
    json!({ "title": name, "type": "object", "properties": properties }).to_string()
}

/// A Foxglove/Lichtblick layout (File > Import layout) for a results MCAP:
/// the 3D panel in the world frame with the maps, the ground truth and the
/// trajectories; the overhead and ROV images (the recording's own topics,
/// present with `--with-source`) with rovmap's annotations; x, y and yaw
/// of both trajectories plotted.
pub fn foxglove_layout(setup: &Setup) -> String {
    let world = &setup.profile.frames.world;
    let image = |topic: &Option<String>, annotations: &str| {
        json!({
            "imageMode": {
                "imageTopic": topic.clone().unwrap_or_default(),
                "annotations": { annotations: { "visible": true } },
                "synchronize": false
            },
            "cameraState": {}
        })
    };
    let scene_topics: serde_json::Map<String, Json> =
        [topics::MAP_FINAL, topics::MAP_LIVE, topics::GROUND_TRUTH, topics::TRAJECTORIES, topics::ODOMETRY_FILTERED]
            .iter()
            .map(|t| (t.to_string(), json!({ "visible": *t != topics::MAP_LIVE })))
            .collect();
    let path = |topic: &str, field: &str| json!({ "value": format!("{topic}.{field}"), "enabled": true, "timestampMethod": "headerStamp" });
    let plot = |field: &str| {
        json!({
            "paths": [path(topics::ODOMETRY_FILTERED, field), path(topics::ODOMETRY_SMOOTHED, field)],
            "showLegend": true,
            "legendDisplay": "floating",
            "showXAxisLabels": true,
            "showYAxisLabels": true,
            "isSynced": true,
            "xAxisVal": "timestamp"
        })
    };
    let layout = json!({
        "configById": {
            "3D!rovmap": {
                "followTf": world,
                "followMode": "follow-none",
                "scene": {},
                "transforms": {},
                "topics": scene_topics,
                "layers": {
                    "grid": { "visible": true, "layerId": "foxglove.Grid", "frameId": world, "size": 4, "divisions": 8,
                              "position": [0.0, 0.0, setup.profile.mapping.floor_z_m], "rotation": [0.0, 0.0, 0.0] }
                },
                "cameraState": { "distance": 6.0, "perspective": true, "phi": 45.0, "thetaOffset": 45.0,
                                 "targetOffset": [0.0, 0.0, 0.0], "target": [0.0, 0.0, 0.0],
                                 "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01, "far": 500.0 }
            },
            "Image!overhead": image(&setup.roles.overhead_image, topics::OVERHEAD_ANNOTATIONS),
            "Image!rov": image(&setup.roles.rov_image, topics::ROV_ANNOTATIONS),
            "Plot!x": plot("pose.pose.position.x"),
            "Plot!y": plot("pose.pose.position.y")
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": { "speed": 1.0 },
        "layout": {
            "direction": "row",
            "splitPercentage": 45,
            "first": "3D!rovmap",
            "second": {
                "direction": "column",
                "splitPercentage": 66,
                "first": { "direction": "row", "first": "Image!overhead", "second": "Image!rov" },
                "second": { "direction": "row", "first": "Plot!x", "second": "Plot!y" }
            }
        }
    });
    serde_json::to_string_pretty(&layout).unwrap_or_default()
}
