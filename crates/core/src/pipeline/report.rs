//! The report of a full replay: the pose's RMSE, both litter maps against
//! ground truth, and the tracker's identity switches. The CLI's `process` and
//! the browser build it with this one function, so their figures agree.

use serde::Serialize;

use super::engine::ReplayCounts;
use super::litter::LitterCounts;
use super::profile::{MappingMode, Profile};
use super::replay::{Replay, YawOffsetReport};
use crate::evaluation::litter_boxes::{project_litter_boxes, LitterBox3d};
use crate::evaluation::{
    ape_nearest_stamp, evaluate_map, pose_rmse, GroundTruthItem, MapEvaluation, MappedItem, NearestStampApe, PoseRmse,
    PoseSample, EVO_MAX_DIFF_SECS,
};
use crate::mapping::triangulation::FloorEstimate;
use crate::mapping::{MapItem, MapObject};
use crate::tracking::metrics::{evaluate_identities_at, FrameTruth, IdentityReport, TrackBox, TruthBox};

/// Ground-truth boxes must overlap a track this much to match it when
/// identities are counted. Lower than CLEAR MOT's 0.5: the ground-truth boxes
/// are the items' projected 3D boxes, looser than the tight boxes a detector
/// draws around a bottle seen obliquely.
pub const IDENTITY_IOU_THRESHOLD: f64 = 0.3;

/// Seconds of filter settling left out of the pose RMSE.
pub const POSE_SETTLE_SECS: f64 = 1.0;

/// `evo_ape`'s figures for both trajectories.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PoseApeEvo {
    /// The filtered trajectory (`OUT_pose.tum`).
    pub filtered: NearestStampApe,
    /// The smoothed trajectory (`OUT_pose_smoothed.tum`), if any.
    pub smoothed: Option<NearestStampApe>,
}

/// The pose against the replay's ground truth: both trajectories' RMSE
/// after [`POSE_SETTLE_SECS`] and their APE as `evo_ape` computes it; all
/// `None` without ground truth, the smoothed ones without a smoothed
/// trajectory. What the report states and `rovmap pose` prints.
#[derive(Clone, Copy, Debug)]
pub struct PoseFigures {
    /// The filtered trajectory's RMSE.
    pub pose_rmse: Option<PoseRmse>,
    /// The smoothed trajectory's RMSE.
    pub smoothed_pose_rmse: Option<PoseRmse>,
    /// Both trajectories' APE, nearest stamps within 10 ms.
    pub pose_ape_evo: Option<PoseApeEvo>,
}

impl PoseFigures {
    /// The figures of `replay`.
    pub fn of(replay: &Replay) -> PoseFigures {
        let truth = &replay.ground_truth;
        let (has_truth, has_smoothed) = (!truth.is_empty(), !replay.smoothed.is_empty());
        PoseFigures {
            pose_rmse: has_truth.then(|| pose_rmse(&replay.trajectory, truth, POSE_SETTLE_SECS)),
            smoothed_pose_rmse: (has_truth && has_smoothed)
                .then(|| pose_rmse(&replay.smoothed, truth, POSE_SETTLE_SECS)),
            pose_ape_evo: has_truth.then(|| PoseApeEvo {
                filtered: ape_nearest_stamp(&replay.trajectory, truth, EVO_MAX_DIFF_SECS),
                smoothed: has_smoothed.then(|| ape_nearest_stamp(&replay.smoothed, truth, EVO_MAX_DIFF_SECS)),
            }),
        }
    }
}

/// One map and, with ground truth, its evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct MapReport {
    /// The objects, with class names.
    pub objects: Vec<MappedItem>,
    /// Against ground truth.
    pub evaluation: Option<MapEvaluation>,
}

/// Everything `rovmap process` reports (`schemas/report.v1.schema.json`).
#[derive(Clone, Debug, Serialize)]
pub struct ProcessReport {
    /// [`REPORT_SCHEMA`](super::formats::REPORT_SCHEMA): the file's schema and version.
    pub schema: &'static str,
    /// The world frame every position is in (the profile's `frames.world`;
    /// REP 103: x east, y north, z up), metres, seconds and radians throughout.
    pub frame_id: String,
    /// The map the profile's mode selects.
    pub mode: MappingMode,
    /// Pose RMSE of the filtered trajectory (what the filter knew) against
    /// the recording's ground-truth pose topic.
    pub pose_rmse: Option<PoseRmse>,
    /// Pose RMSE of the smoothed trajectory (what the ROV did).
    pub smoothed_pose_rmse: Option<PoseRmse>,
    /// Both trajectories' absolute position error as `evo_ape` computes it
    /// (no settling skip, nearest stamps within 10 ms): `evo_ape tum
    /// OUT_truth.tum OUT_pose.tum` reproduces `filtered`.
    pub pose_ape_evo: Option<PoseApeEvo>,
    /// The IMU's yaw offset applied, and the recording's estimate of it.
    pub yaw_offset: YawOffsetReport,
    /// The floor's height measured from the items' triangulations, with the
    /// profile's as a prior.
    pub floor: Option<FloorEstimate>,
    /// The fused map: the final one, from the profile's trajectory (smoothed
    /// by default), items at their triangulated heights.
    pub fused: MapReport,
    /// The fused map as the replay built it live: the filtered pose, the
    /// profile's flat floor.
    pub fused_live: MapReport,
    /// The paper's 30 cm rule (live, the filtered pose, the profile's flat floor).
    pub nearest_rule: MapReport,
    /// Tracker identities against projected ground-truth boxes (needs the
    /// items' extents and the ground-truth pose).
    pub identities: Option<IdentityReport>,
    /// Pose-pipeline counts.
    pub counts: ReplayCounts,
    /// Litter-stage counts.
    pub litter_counts: LitterCounts,
    /// Ground-truth items used.
    pub ground_truth: Vec<GroundTruthItem>,
    /// Warnings of the replay.
    pub warnings: Vec<String>,
}

impl ProcessReport {
    /// The map the profile's mode selects, and its evaluation.
    pub fn chosen(&self) -> &MapReport {
        match self.mode {
            MappingMode::Fused => &self.fused,
            MappingMode::NearestRule => &self.nearest_rule,
        }
    }
}

/// Map objects as the evaluation sees them, classes named.
pub fn mapped_items<'a, T: 'a>(objects: &'a [T], class_names: &[String]) -> Vec<MappedItem>
where
    &'a T: Into<MapItem>,
{
    objects
        .iter()
        .map(Into::into)
        .map(|o: MapItem| MappedItem {
            id: o.id,
            class: class_names.get(o.class_id).cloned(),
            x: o.xy[0],
            y: o.xy[1],
            covariance_m2: Some(o.covariance),
            observations: Some(o.observations),
        })
        .collect()
}

/// Builds the report. `truth` is the litter ground truth (the recording's, a
/// file's or the user's clicks); `boxes` the items' extents, for identities.
pub fn build_report(
    replay: &Replay,
    profile: &Profile,
    class_names: &[String],
    truth: Option<&[GroundTruthItem]>,
    boxes: Option<&[LitterBox3d]>,
) -> ProcessReport {
    let gate = profile.evaluation.match_gate_m;
    let map_report = |objects: &[MapObject]| {
        let items = mapped_items(objects, class_names);
        MapReport { evaluation: truth.map(|t| evaluate_map(&items, t, gate)), objects: items }
    };
    let PoseFigures { pose_rmse, smoothed_pose_rmse, pose_ape_evo } = PoseFigures::of(replay);
    ProcessReport {
        schema: super::formats::REPORT_SCHEMA,
        frame_id: profile.frames.world.clone(),
        mode: profile.mapping.mode,
        pose_rmse,
        smoothed_pose_rmse,
        pose_ape_evo,
        yaw_offset: replay.yaw_offset,
        floor: replay.final_map.floor,
        fused: map_report(&replay.final_map.objects),
        fused_live: map_report(&replay.maps.fused),
        nearest_rule: map_report(&replay.maps.nearest_rule),
        identities: boxes
            .filter(|_| !replay.ground_truth.is_empty() && !replay.frames.is_empty())
            .map(|b| identities(replay, b)),
        counts: replay.counts.clone(),
        litter_counts: replay.litter_counts.clone(),
        ground_truth: truth.map(<[GroundTruthItem]>::to_vec).unwrap_or_default(),
        warnings: replay.warnings.clone(),
    }
}

/// The ground-truth pose nearest in time to `stamp_secs`.
fn nearest_truth(truth: &[PoseSample], stamp_secs: f64) -> Option<&PoseSample> {
    let i = truth.partition_point(|s| s.stamp_secs < stamp_secs);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|k| truth.get(k))
        .min_by(|a, b| (a.stamp_secs - stamp_secs).abs().total_cmp(&(b.stamp_secs - stamp_secs).abs()))
}

/// CLEAR MOT identities of the confirmed, matched tracks of every ROV frame
/// against the items' boxes projected from the ground-truth pose.
pub fn identities(replay: &Replay, items: &[LitterBox3d]) -> IdentityReport {
    let frames: Vec<FrameTruth> = replay
        .frames
        .iter()
        .filter_map(|frame| {
            let truth = nearest_truth(&replay.ground_truth, frame.stamp_secs)
                .filter(|t| (t.stamp_secs - frame.stamp_secs).abs() < 0.05)?;
            let [x, y, z] = truth.position;
            let [r, p, yaw] = truth.rpy;
            let world_from_base = nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(x, y, z),
                nalgebra::UnitQuaternion::from_euler_angles(r, p, yaw),
            );
            let world_from_camera = world_from_base * frame.base_from_optical;
            let ground_truth = project_litter_boxes(&frame.camera, &world_from_camera, items, 0.6)
                .into_iter()
                .filter_map(|(id, bbox)| {
                    items.iter().position(|i| i.id == id).map(|k| TruthBox { object_id: k as u64, bbox })
                })
                .collect();
            let tracks = frame
                .tracks
                .iter()
                .filter(|t| t.confirmed)
                .filter_map(|t| {
                    t.observation
                        .and_then(|k| frame.detections.get(k))
                        .map(|d| TrackBox { track_id: t.track_id, bbox: d.bbox })
                })
                .collect();
            Some(FrameTruth { ground_truth, tracks })
        })
        .collect();
    evaluate_identities_at(&frames, IDENTITY_IOU_THRESHOLD)
}
