//! What a whole replay produced ([`Replay`]): the engine's events collected
//! from the recording's start to its end ([`ReplayEngine::replay_all`]), and
//! what the passes over the whole recording add to them (the smoothed
//! trajectory, the yaw offset applied, the final map; computed in
//! [`offline`](super::offline)).

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::Serialize;

use super::engine::{
    DepthEvent, FixEvent, FrameDetections, PipelineEvent, ReplayCounts, ReplayEngine, ReplayWork, SegmentationCache,
    SegmentationEvent,
};
use super::litter::{DetectionEvent, LitterCounts, MapEvent, MapsAt};
use super::profile::TrajectoryChoice;
use super::setup::Setup;
use crate::ekf::node::{FilteredState, SensorReport};
use crate::ekf::smoother::smooth_log;
use crate::ekf::step_log::StepLog;
use crate::evaluation::PoseSample;
use crate::imu_track::ImuSample;
use crate::mapping::triangulation::FloorEstimate;
use crate::mapping::MapObject;
use crate::recording::ByteSource;
use crate::yaw_offset::YawOffsetEstimate;

/// Everything a straight replay produced.
#[derive(Clone, Debug)]
pub struct Replay {
    /// Filter outputs.
    pub trajectory: Vec<FilteredState>,
    /// Ground truth found in the recording.
    pub ground_truth: Vec<PoseSample>,
    /// Overhead fixes (used and rejected).
    pub fixes: Vec<FixEvent>,
    /// Depth measurements.
    pub depths: Vec<DepthEvent>,
    /// Counts.
    pub counts: ReplayCounts,
    /// Per-sensor filter reports.
    pub sensors: Vec<SensorReport>,
    /// Set-up and replay warnings.
    pub warnings: Vec<String>,
    /// ROV frames through detection, tracking and mapping (with a detector).
    pub frames: Vec<DetectionEvent>,
    /// The maps at the end.
    pub maps: MapEvent,
    /// Counts of the litter stage.
    pub litter_counts: LitterCounts,
    /// Every segmented overhead frame (a viewer draws the region).
    pub segmentations: Vec<SegmentationEvent>,
    /// The maps after each ROV frame that changed them, with its log time
    /// (nanoseconds): a viewer shows the map as it was at any instant.
    pub map_history: Vec<(u64, MapsAt)>,
    /// Every ROV frame's detections by log time, for [`replay_reusing`](super::offline::replay_reusing).
    pub detection_cache: BTreeMap<u64, Arc<FrameDetections>>,
    /// Every overhead frame's segmentation by log time, for a next pass with
    /// the same segmentation settings ([`ReplayEngine::reuse_segmentations`]).
    pub segmentation_cache: SegmentationCache,
    /// The frames decoded and segmented or detected, not taken from a cache
    /// (both passes of [`replay_whole`](super::offline::replay_whole)).
    pub work: ReplayWork,
    /// The trajectory smoothed (fixed-interval RTS over every filter step):
    /// one state per [`trajectory`](Self::trajectory) state, same stamps.
    pub smoothed: Vec<FilteredState>,
    /// The IMU samples as recorded, for estimating the yaw offset.
    pub imu: Vec<ImuSample>,
    /// Stretches without overhead fixes whose smoothed positions were
    /// bridged with the IMU's track ([`super::offline::bridge_gaps`]),
    /// (start, end) stamps in seconds.
    pub bridged_gaps: Vec<(f64, f64)>,
    /// The IMU's yaw offset applied, and what the recording says of it.
    pub yaw_offset: YawOffsetReport,
    /// The final litter map: from the whole trajectory (smoothed by
    /// default), each item triangulated, the floor's height measured.
    pub final_map: FinalMap,
    /// The recording's log time minus the replay's stamps, seconds
    /// ([`clock::StampOffset`]): a stamp plus this is on the timeline's axis.
    pub stamp_offset_secs: f64,
}

/// The smoothed estimate of each output state (`trajectory`, in the order the
/// node output them): the smoothed step it copies, stamped as it is; a state
/// that copies no step stays as it is.
fn smoothed_outputs(
    filter: &crate::ekf::filter::Filter,
    steps: &StepLog,
    trajectory: &[FilteredState],
) -> Vec<FilteredState> {
    let mut smoothed = trajectory.to_vec();
    let outputs = steps.outputs();
    if outputs.len() != trajectory.len() {
        return smoothed; // not the node's outputs: nothing to pair them with
    }
    // Outputs copy steps in order: walk them back as the smoother does.
    let mut next = outputs.len();
    smooth_log(filter, steps, &mut |k, step| {
        while next > 0 && outputs[next - 1].is_none_or(|copied| copied >= k) {
            next -= 1;
            if outputs[next] == Some(k) {
                smoothed[next].state = step.state;
                smoothed[next].covariance = (&step.covariance).into();
            }
        }
    });
    smoothed
}

/// Where the yaw offset the replay applied came from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum YawOffsetSource {
    /// The profile's `imu.yaw_offset_deg`.
    Profile,
    /// Estimated from this recording.
    Estimated,
    /// Neither: the profile leaves it unset and the recording does not
    /// determine it; 0 was applied.
    #[default]
    Undetermined,
}

/// The IMU's yaw offset: applied, and what the recording says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct YawOffsetReport {
    /// The offset the replay applied, degrees.
    pub applied_deg: f64,
    /// Where it came from.
    pub source: YawOffsetSource,
    /// The recording's own estimate (also when the profile gives one).
    pub estimate: Option<YawOffsetEstimate>,
}

impl YawOffsetReport {
    /// What a set-up applies, before anything is estimated.
    pub fn applied(setup: &Setup) -> YawOffsetReport {
        let source = match setup.profile.imu.yaw_offset_deg {
            Some(_) => YawOffsetSource::Profile,
            None => YawOffsetSource::Undetermined,
        };
        YawOffsetReport { applied_deg: setup.imu_yaw_offset_deg, source, estimate: None }
    }
}

/// One item's height as its triangulation measured it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ItemHeight {
    /// The track.
    pub track_id: u64,
    /// Where it lies, world x, y, metres.
    pub xy: [f64; 2],
    /// Height of the point its box centres show, metres (world z).
    pub z_m: f64,
    /// Its std, metres.
    pub z_std_m: f64,
    /// Rays (observations) used.
    pub rays: usize,
}

/// The final litter map.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FinalMap {
    /// The trajectory it was built from.
    pub trajectory: Option<TrajectoryChoice>,
    /// The objects (fused tracks), as the live fused map builds them.
    pub objects: Vec<MapObject>,
    /// The floor's height: the items' heights with the profile's as a prior.
    pub floor: Option<FloorEstimate>,
    /// Each confirmed track's own height (triangulated without a prior).
    pub items: Vec<ItemHeight>,
}

impl ReplayEngine<'_> {
    /// Runs from the recording's start to its end, collecting everything
    /// ([`Replay`]). `progress` gets `(log time done, log time total)` in
    /// nanoseconds.
    pub fn replay_all(mut self, source: &mut dyn ByteSource, progress: &mut dyn FnMut(u64, u64)) -> Replay {
        self.seekable = false;
        let recording = self.recording();
        let engine = &mut self;
        let mut out = Replay {
            trajectory: Vec::new(),
            ground_truth: Vec::new(),
            fixes: Vec::new(),
            depths: Vec::new(),
            counts: ReplayCounts::default(),
            sensors: Vec::new(),
            warnings: engine.warnings().to_vec(),
            frames: Vec::new(),
            maps: MapEvent { fused: Vec::new(), nearest_rule: Vec::new() },
            litter_counts: LitterCounts::default(),
            segmentations: Vec::new(),
            map_history: Vec::new(),
            detection_cache: BTreeMap::new(),
            segmentation_cache: SegmentationCache::new(),
            work: ReplayWork::default(),
            smoothed: Vec::new(),
            imu: Vec::new(),
            bridged_gaps: Vec::new(),
            yaw_offset: YawOffsetReport::applied(engine.setup()),
            final_map: FinalMap::default(),
            stamp_offset_secs: 0.0,
        };
        // Every filter step, and for each output state the step it copies.
        let mut steps = StepLog::default();
        let (start, span) = (recording.start_nanos, recording.end_nanos.saturating_sub(recording.start_nanos));
        let mut last_progress = 0;
        engine.run(source, None, &mut |log_time, event| {
            let done = log_time.saturating_sub(start);
            if done.saturating_sub(last_progress) > span / 100 {
                progress(done, span);
                last_progress = done;
            }
            match event {
                PipelineEvent::Pose(s) => out.trajectory.push(*s),
                PipelineEvent::FilterSteps(segment) => steps.append(*segment),
                PipelineEvent::Imu(sample) => out.imu.push(sample),
                PipelineEvent::GroundTruth(g) => out.ground_truth.push(g),
                PipelineEvent::OverheadFix(f) => out.fixes.push(f),
                PipelineEvent::Depth(d) => out.depths.push(d),
                PipelineEvent::Warning(w) => {
                    if out.warnings.len() < 100 {
                        out.warnings.push(w)
                    }
                }
                PipelineEvent::Detections(d) => out.frames.push(*d),
                PipelineEvent::Segmentation(s) => out.segmentations.push(s),
                PipelineEvent::Map(m) => out.map_history.push((log_time, MapsAt::from(&*m))),
            }
        });
        progress(span, span);
        out.counts = engine.counts().clone();
        out.sensors = engine.node().reports().to_vec();
        out.maps = engine.maps();
        out.litter_counts = engine.litter_counts().clone();
        out.detection_cache = std::mem::take(&mut engine.detection_cache);
        out.segmentation_cache = std::mem::take(&mut engine.segmentation_cache);
        out.work = engine.work;
        out.stamp_offset_secs = engine.stamp_offset_secs();
        out.smoothed = smoothed_outputs(engine.node().filter(), &steps, &out.trajectory);
        out
    }
}
