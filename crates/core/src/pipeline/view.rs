//! What a viewer draws from a replay, typed: rows per pose (with its
//! covariance ellipse), ground truth, fixes, depths, segmentations, ROV
//! frames and the map's history. The page receives this as it is.

use serde::Serialize;

use super::engine::{FixEvent, ReplayCounts, ReplayWork, SegmentationEvent};
use super::litter::{DetectionEvent, LitterCounts};
use super::replay::{Replay, YawOffsetReport};
use super::report::mapped_items;
use crate::ekf::filter::index::*;
use crate::ekf::node::FilteredState;
use crate::evaluation::MappedItem;
use crate::mapping::triangulation::FloorEstimate;
use crate::recording::Recording;

/// Semi-axes (metres) and the major axis's angle from x (radians,
/// counter-clockwise) of the `sigmas`-σ ellipse of an x, y covariance.
pub fn covariance_ellipse(var_x: f64, cov_xy: f64, var_y: f64, sigmas: f64) -> [f64; 3] {
    let (half_trace, det) = ((var_x + var_y) / 2.0, var_x * var_y - cov_xy * cov_xy);
    let spread = (half_trace * half_trace - det).max(0.0).sqrt();
    let (major, minor) = (half_trace + spread, half_trace - spread);
    let angle = 0.5 * (2.0 * cov_xy).atan2(var_x - var_y);
    [sigmas * major.max(0.0).sqrt(), sigmas * minor.max(0.0).sqrt(), angle]
}

/// The litter maps at a log time.
#[derive(Clone, Debug, Serialize)]
pub struct MapAt {
    /// Log time of the ROV frame that changed them, seconds.
    pub log_time_secs: f64,
    /// The fused map.
    pub fused: Vec<MappedItem>,
    /// The paper's 30 cm rule.
    pub nearest_rule: Vec<MappedItem>,
}

/// Everything a viewer draws over the recording's time line.
#[derive(Clone, Debug, Serialize)]
pub struct Timeline {
    /// First log time, seconds.
    pub start: f64,
    /// Last log time, seconds.
    pub end: f64,
    /// Every stamp below (`t` columns, `stamp_secs`) plus this is on the
    /// log-time axis of `start` and `end`, seconds ([`super::clock::StampOffset`]).
    pub stamp_offset: f64,
    /// The detector's class names.
    pub class_names: Vec<String>,
    /// Per filter output: `[t, x, y, z, yaw, var_x, cov_xy, var_y, major, minor,
    /// angle]` (the last three: the 2σ ellipse of x, y).
    pub trajectory: Vec<[f64; 11]>,
    /// The smoothed trajectory, rows as [`trajectory`](Self::trajectory)'s.
    pub smoothed: Vec<[f64; 11]>,
    /// Stretches without overhead fixes bridged with the IMU's track, `[start, end]` seconds.
    pub bridged_gaps: Vec<[f64; 2]>,
    /// The IMU's yaw offset applied, and the recording's estimate.
    pub yaw_offset: YawOffsetReport,
    /// The floor's height the items' triangulations measured.
    pub floor: Option<FloorEstimate>,
    /// The final map (from the profile's trajectory, items triangulated).
    pub final_map: Vec<MappedItem>,
    /// Ground truth: `[t, x, y, z, yaw]`.
    pub truth: Vec<[f64; 5]>,
    /// Overhead fixes.
    pub fixes: Vec<FixEvent>,
    /// Depths: `[t, z]`.
    pub depths: Vec<[f64; 2]>,
    /// Segmented overhead frames.
    pub segmentations: Vec<SegmentationEvent>,
    /// ROV frames: detections, tracks, floor projections.
    pub frames: Vec<DetectionEvent>,
    /// The maps after each change.
    pub maps: Vec<MapAt>,
    /// Pose-stage counts.
    pub counts: ReplayCounts,
    /// Litter-stage counts.
    pub litter_counts: LitterCounts,
    /// Set-up and replay warnings.
    pub warnings: Vec<String>,
    /// The frames the replay segmented or detected itself (the rest came
    /// from an earlier replay's caches).
    pub work: ReplayWork,
}

fn trajectory_rows(trajectory: &[FilteredState]) -> Vec<[f64; 11]> {
    trajectory
        .iter()
        .map(|s| {
            let c = &s.covariance;
            let [major, minor, angle] = covariance_ellipse(c[(X, X)], c[(X, Y)], c[(Y, Y)], 2.0);
            let x = &s.state;
            [s.stamp_secs, x[X], x[Y], x[Z], x[YAW], c[(X, X)], c[(X, Y)], c[(Y, Y)], major, minor, angle]
        })
        .collect()
}

impl Timeline {
    /// The timeline of a full replay.
    pub fn of_replay(replay: &Replay, recording: &Recording, class_names: &[String]) -> Timeline {
        Timeline {
            class_names: class_names.to_vec(),
            trajectory: trajectory_rows(&replay.trajectory),
            smoothed: trajectory_rows(&replay.smoothed),
            bridged_gaps: replay.bridged_gaps.iter().map(|&(a, b)| [a, b]).collect(),
            yaw_offset: replay.yaw_offset,
            floor: replay.final_map.floor,
            final_map: mapped_items(&replay.final_map.objects, class_names),
            truth: replay
                .ground_truth
                .iter()
                .map(|g| [g.stamp_secs, g.position[0], g.position[1], g.position[2], g.rpy[2]])
                .collect(),
            fixes: replay.fixes.clone(),
            depths: replay.depths.iter().map(|d| [d.stamp_secs, d.z_m]).collect(),
            segmentations: replay.segmentations.clone(),
            frames: replay.frames.clone(),
            maps: replay
                .map_history
                .iter()
                .map(|(t, m)| MapAt {
                    log_time_secs: *t as f64 * 1e-9,
                    fused: mapped_items(&m.fused, class_names),
                    nearest_rule: mapped_items(&m.nearest_rule, class_names),
                })
                .collect(),
            counts: replay.counts.clone(),
            litter_counts: replay.litter_counts.clone(),
            warnings: replay.warnings.clone(),
            work: replay.work,
            stamp_offset: replay.stamp_offset_secs,
            ..Timeline::empty(recording)
        }
    }

    /// The timeline of a filter run alone (robot_localization's EKF over its
    /// own inputs): poses only.
    pub fn of_ekf_replay(replay: &super::ekf_replay::EkfReplay, recording: &Recording) -> Timeline {
        Timeline {
            trajectory: trajectory_rows(&replay.trajectory),
            warnings: replay.warnings.clone(),
            stamp_offset: replay.stamp_offset_secs,
            ..Timeline::empty(recording)
        }
    }

    fn empty(recording: &Recording) -> Timeline {
        Timeline {
            start: recording.start_nanos as f64 * 1e-9,
            end: recording.end_nanos as f64 * 1e-9,
            stamp_offset: 0.0,
            class_names: Vec::new(),
            trajectory: Vec::new(),
            smoothed: Vec::new(),
            bridged_gaps: Vec::new(),
            yaw_offset: YawOffsetReport::default(),
            floor: None,
            final_map: Vec::new(),
            truth: Vec::new(),
            fixes: Vec::new(),
            depths: Vec::new(),
            segmentations: Vec::new(),
            frames: Vec::new(),
            maps: Vec::new(),
            counts: ReplayCounts::default(),
            litter_counts: LitterCounts::default(),
            warnings: Vec::new(),
            work: ReplayWork::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::covariance_ellipse;

    #[test]
    fn the_ellipse_of_a_rotated_covariance_has_its_axes_and_angle() {
        // Standard deviations 0.3 and 0.1 m, major axis at 30° from x.
        let (a, b, t) = (0.3f64, 0.1f64, 30f64.to_radians());
        let (c, s) = (t.cos(), t.sin());
        let var_x = a * a * c * c + b * b * s * s;
        let var_y = a * a * s * s + b * b * c * c;
        let cov_xy = (a * a - b * b) * c * s;
        let [major, minor, angle] = covariance_ellipse(var_x, cov_xy, var_y, 2.0);
        assert!((major - 0.6).abs() < 1e-12 && (minor - 0.2).abs() < 1e-12, "{major} {minor}");
        assert!((angle - t).abs() < 1e-12, "{angle}");
    }
}

/// One topic as a viewer lists it.
#[derive(Clone, Debug, Serialize)]
pub struct TopicSummary {
    /// Topic.
    pub topic: String,
    /// Schema name.
    #[serde(rename = "type")]
    pub type_name: String,
    /// `schema encoding/message encoding`.
    pub encoding: String,
    /// Messages, when indexed.
    pub count: Option<u64>,
    /// Mean rate over the recording's span, Hz (with two or more messages).
    pub rate_hz: Option<f64>,
    /// The roles a topic of this type could play.
    pub roles: Vec<&'static str>,
}

/// How the messages were found.
#[derive(Clone, Debug, Serialize)]
pub struct AccessSummary {
    /// Through the summary's indexes.
    pub indexed: bool,
    /// Why the file was scanned instead.
    pub reason: Option<String>,
    /// Bytes recovered by the scan.
    pub recovered_bytes: Option<u64>,
    /// The file's size.
    pub file_bytes: Option<u64>,
    /// Where and why the scan stopped.
    pub stopped: Option<String>,
    /// What happened and what was recovered, in a sentence
    /// ([`ScanReport::describe`](crate::recording::ScanReport::describe)).
    pub description: Option<String>,
}

/// A recording as a viewer lists it: topics, types, counts, roles, span.
#[derive(Clone, Debug, Serialize)]
pub struct RecordingSummary {
    /// The container's name (`MCAP`, `ROS 1 bag`).
    pub container: &'static str,
    /// Bytes.
    pub size_bytes: u64,
    /// Seconds.
    pub duration_secs: f64,
    /// First log time, seconds.
    pub start: f64,
    /// Last log time, seconds.
    pub end: f64,
    /// Messages.
    pub message_count: u64,
    /// How it was read.
    pub access: AccessSummary,
    /// Its topics.
    pub channels: Vec<TopicSummary>,
    /// Problems met opening it.
    pub warnings: Vec<String>,
}

impl RecordingSummary {
    /// The summary of an opened recording.
    pub fn of(r: &Recording) -> RecordingSummary {
        use crate::recording::Access;
        let duration = r.duration_secs();
        let channels = r
            .channels
            .values()
            .map(|c| TopicSummary {
                topic: c.topic.clone(),
                type_name: c.schema_name.clone(),
                encoding: format!(
                    "{}/{}",
                    if c.schema_encoding.is_empty() { "-" } else { &c.schema_encoding },
                    c.message_encoding
                ),
                count: c.message_count,
                rate_hz: c.message_count.filter(|&n| n > 1 && duration > 0.0).map(|n| (n - 1) as f64 / duration),
                roles: super::roles::candidate_roles(&c.schema_name).iter().map(|role| role.describe()).collect(),
            })
            .collect();
        let access = match &r.access {
            Access::Indexed => AccessSummary {
                indexed: true,
                reason: None,
                recovered_bytes: None,
                file_bytes: None,
                stopped: None,
                description: Some(format!("indexed ({})", r.container.index_name())),
            },
            Access::Scanned(s) => AccessSummary {
                indexed: false,
                reason: Some(s.reason.clone()),
                recovered_bytes: Some(s.recovered_bytes),
                file_bytes: Some(s.file_bytes),
                stopped: s.stopped.clone(),
                description: Some(s.describe()),
            },
        };
        RecordingSummary {
            container: r.container.name(),
            size_bytes: r.size_bytes,
            duration_secs: duration,
            start: r.start_nanos as f64 * 1e-9,
            end: r.end_nanos as f64 * 1e-9,
            message_count: r.message_count,
            access,
            channels,
            warnings: r.warnings.clone(),
        }
    }
}

/// A resolved set-up as a viewer shows it: each role's topic, the
/// calibrations, where each came from, and warnings.
#[derive(Clone, Debug, Serialize)]
pub struct SetupSummary {
    /// Topic per role.
    pub roles: super::profile::TopicRoles,
    /// The overhead calibration in use.
    pub overhead_camera: Option<crate::camera::PinholeCamera>,
    /// Where it came from.
    pub overhead_camera_source: &'static str,
    /// The overhead camera's position in the world, metres.
    pub overhead_camera_position: [f64; 3],
    /// Where its pose came from.
    pub overhead_pose_source: &'static str,
    /// Whether refraction at the water surface is modelled.
    pub refraction: bool,
    /// The ROV camera's calibration in use.
    pub rov_camera: crate::camera::PinholeCamera,
    /// Where it came from.
    pub rov_camera_source: &'static str,
    /// Where the ROV camera's mount came from.
    pub rov_camera_mount_source: &'static str,
    /// The pool floor, metres.
    pub floor_z_m: f64,
    /// The plane labels are clicked on, metres.
    pub label_z_m: f64,
    /// The floor the overhead camera sees on that plane, `[x, y]` corners
    /// ([`Setup::overhead_footprint`](super::setup::Setup::overhead_footprint)).
    pub overhead_footprint: Vec<[f64; 2]>,
    /// The segmentation settings.
    pub segmentation: crate::segmentation::SegmentationConfig,
    /// The filter node as the profile starts it (`[ekf_node]`).
    pub filter_node: crate::ekf::config::FilterNode,
    /// The filter node's full name as it runs (`coug1/ekf_filter_node`).
    pub filter_node_name: String,
    /// The namespace it runs in (`/`, `/coug1`).
    pub filter_namespace: String,
    /// Problems found setting up.
    pub warnings: Vec<String>,
}

impl SetupSummary {
    /// The summary of a set-up.
    pub fn of(setup: &super::setup::Setup) -> SetupSummary {
        let t = setup.world_from_overhead.translation.vector;
        SetupSummary {
            roles: setup.roles.clone(),
            overhead_camera: setup.overhead_camera.clone(),
            overhead_camera_source: setup.overhead_camera_source,
            overhead_camera_position: [t.x, t.y, t.z],
            overhead_pose_source: setup.overhead_pose_source,
            refraction: setup.interface.is_some(),
            rov_camera: setup.rov_camera.clone(),
            rov_camera_source: setup.rov_camera_source,
            rov_camera_mount_source: setup.rov_camera_mount_source,
            floor_z_m: setup.profile.mapping.floor_z_m,
            label_z_m: setup.label_plane_z(),
            overhead_footprint: setup.overhead_footprint(),
            segmentation: setup.profile.segmentation.clone(),
            filter_node: setup.profile.ekf_node.clone(),
            filter_node_name: setup.ekf.node_name.clone(),
            filter_namespace: setup.ekf.namespace(),
            warnings: setup.warnings.clone(),
        }
    }
}
