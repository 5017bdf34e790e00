//! The replay engine: one pass over a recording in log-time order that turns
//! overhead frames, IMU samples and pressures into a filtered pose, emitting
//! every intermediate result. Seekable through periodic snapshots of its state.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use nalgebra::{Point2, UnitQuaternion, Vector3};

use super::channels::{ChannelDecoders, DecodedMessage};
use super::clock;
use super::litter::{DetectionEvent, LitterCounts, LitterState, MapEvent};
use super::profile::{FloatDepthUnit, Profile, DEPTH_TOPIC, OVERHEAD_FIX_TOPIC};
pub use super::setup::Setup;
use crate::camera::pixel_to_plane;
use crate::decode::ViewError;
use crate::detect::{Detection, DetectionThresholds, Detector};
use crate::ekf::filter::index::*;
use crate::ekf::node::{EkfNode, FilteredState, SensorMessage};
use crate::ekf::step_log::StepLog;
use crate::evaluation::PoseSample;
use crate::imu_track::ImuSample;
use crate::msgs::mavlink::{Mavlink, ScaledPressure};
use crate::msgs::{
    ros_type_of, CompressedImage, Float64, FluidPressure, Header, Image, Imu, Odometry, PoseStamped,
    PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, RgbFrame, RosMessage, Time,
};
use crate::recording::{ByteSource, MessageFilter, Recording};
use crate::segmentation::{ChannelOrder, Region, Segmentation, Segmenter};

/// What the engine emits, each tagged by the caller with the log time of the
/// message that caused it.
#[derive(Clone, Debug, PartialEq)]
pub enum PipelineEvent {
    /// The overhead frame was segmented.
    Segmentation(SegmentationEvent),
    /// The patch's pixel became (or failed to become) a position measurement.
    OverheadFix(FixEvent),
    /// A pressure became a depth measurement.
    Depth(DepthEvent),
    /// The filter's output at one of its cycles (boxed: a 15x15 covariance).
    Pose(Box<FilteredState>),
    /// A ground-truth pose from the recording.
    GroundTruth(PoseSample),
    /// An ROV camera frame's detections, tracks and floor projections.
    Detections(Box<DetectionEvent>),
    /// The litter maps after an ROV frame that changed them.
    Map(Box<MapEvent>),
    /// An IMU sample as recorded (before the yaw offset), for estimating it.
    Imu(ImuSample),
    /// The filter's steps (its estimate after each measurement and
    /// prediction) since the last such event, as a segment of the log the
    /// smoother reads, with the step each [`Pose`](Self::Pose) after it copies.
    FilterSteps(Box<StepLog>),
    /// Something the user should know about this message.
    Warning(String),
}

/// One segmented overhead frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SegmentationEvent {
    /// Frame stamp, seconds.
    pub stamp_secs: f64,
    /// Frame size, pixels.
    pub width: u32,
    /// Frame size, pixels.
    pub height: u32,
    /// The largest region, if it is large enough to be the patch.
    pub patch: Option<Region>,
    /// Number of regions in the mask.
    pub region_count: usize,
    /// Area of the second-largest region (a reflection, typically), pixels.
    pub second_area_px: u64,
}

/// Why an overhead fix was or was not fused.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum FixStatus {
    /// Handed to the EKF.
    Used,
    /// No region large enough: the patch is out of view or hidden.
    Lost,
    /// The largest region's area is implausible for the patch at that place
    /// (a reflection, glare, or the patch half out of view).
    WrongSize {
        /// Region area, pixels.
        area_px: u64,
        /// The area the patch would have there, pixels.
        expected_px: f64,
    },
    /// Farther than the jump gate from the last accepted fix.
    Jump {
        /// Distance from the last accepted fix, metres.
        distance_m: f64,
    },
    /// No depth yet to fix the patch's plane.
    NoDepth,
    /// The pixel's ray does not reach the patch's plane.
    NoIntersection,
}

/// One overhead fix.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FixEvent {
    /// Frame stamp, seconds.
    pub stamp_secs: f64,
    /// Patch centroid in the calibration's pixels (when found).
    pub pixel: Option<(f64, f64)>,
    /// base_link position in the world frame (when computed), metres.
    pub position_m: Option<(f64, f64)>,
    /// What happened.
    pub status: FixStatus,
}

/// One depth measurement.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DepthEvent {
    /// Stamp, seconds.
    pub stamp_secs: f64,
    /// Absolute pressure, Pa.
    pub pressure_pa: f64,
    /// base_link z in the world frame, metres (NaN when rejected).
    pub z_m: f64,
}

/// What a depth topic's message says.
#[derive(Clone, Copy, Debug)]
enum DepthReading {
    /// Absolute pressure, Pa.
    Pressure(f64),
    /// Depth below the surface, metres.
    Depth(f64),
}

/// Counts the report shows.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ReplayCounts {
    /// Overhead frames segmented.
    pub overhead_frames: u64,
    /// Overhead frames that could not be decoded.
    pub overhead_undecodable: u64,
    /// Frames where the patch was found.
    pub patch_found: u64,
    /// Frames where it was not (out of view, hidden).
    pub patch_lost: u64,
    /// Frames with more than one region (reflections).
    pub frames_with_reflections: u64,
    /// Fixes handed to the EKF.
    pub fixes_used: u64,
    /// Fixes rejected by the jump gate.
    pub fixes_rejected_jump: u64,
    /// Fixes without depth or intersection.
    pub fixes_unusable: u64,
    /// Pressure samples used.
    pub depth_used: u64,
    /// Pressure samples rejected (NaN, inf).
    pub depth_rejected: u64,
    /// Longest gap between pressure samples, milliseconds.
    pub depth_longest_gap_ms: u64,
    /// Messages on the depth topic that carry no depth: a MAVLink stream's
    /// other messages (all but the profile's `SCALED_PRESSURE` one), skipped.
    pub depth_other_messages: u64,
    /// IMU samples passed to the EKF.
    pub imu_samples: u64,
}

/// The detector's output for one ROV frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameDetections {
    /// Frame stamp, seconds.
    pub stamp_secs: f64,
    /// Frame size, pixels.
    pub width: u32,
    /// Frame size, pixels.
    pub height: u32,
    /// Boxes in the frame's pixels.
    pub detections: Arc<Vec<Detection>>,
}

/// One overhead frame as the segmentation left it: what the fix stage needs
/// of the image. It depends only on the image and the profile's segmentation
/// settings, so a replay keeps it by log time for the next pass over the same
/// frames (the yaw-offset survey's, a seek, a re-run with other filter or
/// mapping settings) instead of decoding and segmenting the frame again.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmentedFrame {
    /// A hash of the encoded image: a second frame at the same log time (a
    /// recording can hold one) is segmented itself, not given the first's.
    content: u64,
    /// The frame's header stamp.
    pub stamp: Time,
    /// Frame size, pixels.
    pub width: u32,
    /// Frame size, pixels.
    pub height: u32,
    /// What the segmenter found.
    pub segmentation: Segmentation,
}

/// Segmented overhead frames by log time ([`SegmentedFrame`]).
pub type SegmentationCache = BTreeMap<u64, SegmentedFrame>;

/// The frames a replay decoded and ran through a stage itself, not taken
/// from a cache ([`FrameCaches`]): the page says what a re-run reused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ReplayWork {
    /// Overhead frames decoded and segmented.
    pub overhead_frames_segmented: u64,
    /// ROV frames decoded and run through the detector.
    pub rov_frames_detected: u64,
}

impl std::ops::AddAssign for ReplayWork {
    fn add_assign(&mut self, other: ReplayWork) {
        self.overhead_frames_segmented += other.overhead_frames_segmented;
        self.rov_frames_detected += other.rov_frames_detected;
    }
}

/// What an earlier pass over the same recording computed frame by frame, for
/// a replay to reuse: detections (made by the same detector with the same
/// thresholds) and overhead segmentations (with the same segmentation
/// settings). Frames missing from either are computed.
#[derive(Clone, Debug, Default)]
pub struct FrameCaches {
    /// ROV frames' detections by log time.
    pub detections: BTreeMap<u64, Arc<FrameDetections>>,
    /// Overhead frames' segmentations by log time.
    pub segmentations: SegmentationCache,
}

/// A 64-bit hash of an encoded image, 8 bytes a step (not cryptographic: it
/// only tells two frames at one log time apart).
fn content_hash(bytes: &[u8]) -> u64 {
    const K: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut chunks = bytes.chunks_exact(8);
    let mut h = (bytes.len() as u64).wrapping_mul(K);
    for c in &mut chunks {
        let word = u64::from_le_bytes(c.try_into().expect("8 bytes"));
        h = (h ^ word).wrapping_mul(K).rotate_left(29);
    }
    for &b in chunks.remainder() {
        h = (h ^ u64::from(b)).wrapping_mul(K).rotate_left(29);
    }
    h
}

/// The state a snapshot restores; everything the future output depends on.
#[derive(Clone)]
struct EngineState {
    node: EkfNode,
    last_depth: Option<(f64, f64)>,
    last_pressure_stamp: Option<f64>,
    last_accepted_fix: Option<(f64, f64, f64)>,
    counts: ReplayCounts,
    litter: LitterState,
    /// Topics whose first message's clock was checked.
    clock_checked: BTreeSet<String>,
    /// Log time minus stamp, sampled from the first messages.
    stamp_offset: clock::StampOffset,
}

/// A jump-gated fix older than this no longer gates: the next fix is trusted.
const GATE_MEMORY_S: f64 = 2.0;

/// The replay engine over one recording and profile.
pub struct ReplayEngine<'r> {
    recording: &'r Recording,
    setup: Arc<Setup>,
    /// The set-up's warnings, and the engine's.
    warnings: Vec<String>,
    decoders: Option<ChannelDecoders>,
    segmenter: Segmenter,
    topics: BTreeSet<String>,
    state: EngineState,
    /// The litter detector; without one, ROV frames are skipped.
    detector: Option<Arc<Detector>>,
    /// Detections per ROV frame (by log time): they depend only on the image
    /// and the detector, so they survive seeks.
    pub(super) detection_cache: BTreeMap<u64, Arc<FrameDetections>>,
    /// Segmented overhead frames by log time: they too survive seeks.
    pub(super) segmentation_cache: SegmentationCache,
    /// Frames this engine decoded and segmented or detected itself (across
    /// seeks: work done, not state).
    pub(super) work: ReplayWork,
    /// Log time of the next message to process.
    position: u64,
    /// (log time, state before the first message at or after it), sorted.
    snapshots: Vec<(u64, EngineState)>,
    /// Whether [`run`](Self::run) takes snapshots (not for a replay that
    /// runs once to the end: on a long recording they would add up).
    pub(super) seekable: bool,
}

impl<'r> ReplayEngine<'r> {
    /// The recording's log time minus the replay's stamps so far, seconds
    /// ([`clock::StampOffset`]).
    pub(super) fn stamp_offset_secs(&self) -> f64 {
        self.state.stamp_offset.secs()
    }

    /// The recording it replays.
    pub(super) fn recording(&self) -> &'r Recording {
        self.recording
    }

    /// A replay of `recording` with this set-up, from its start.
    pub fn new(recording: &'r Recording, setup: Arc<Setup>) -> ReplayEngine<'r> {
        ReplayEngine::with_decoders(recording, setup, ChannelDecoders::new(recording))
    }

    /// [`new`](Self::new) with the recording's decoders, built once by the caller.
    pub fn with_decoders(recording: &'r Recording, setup: Arc<Setup>, decoders: ChannelDecoders) -> ReplayEngine<'r> {
        let mut node = EkfNode::new(setup.ekf.clone());
        node.record_steps();
        for tf in &setup.static_transforms {
            node.handle_tf_static(tf);
        }
        let roles = &setup.roles;
        let topics: BTreeSet<String> = [&roles.overhead_image, &roles.imu, &roles.pressure, &roles.ground_truth]
            .into_iter()
            .flatten()
            .cloned()
            .collect();
        let state = EngineState {
            node,
            last_depth: None,
            last_pressure_stamp: None,
            last_accepted_fix: None,
            counts: ReplayCounts::default(),
            litter: LitterState::new(&setup.profile),
            clock_checked: BTreeSet::new(),
            stamp_offset: clock::StampOffset::default(),
        };
        let position = recording.start_nanos;
        let snapshots = vec![(position, state.clone())];
        ReplayEngine {
            recording,
            segmenter: Segmenter::from_config(&setup.profile.segmentation),
            warnings: setup.warnings.clone(),
            setup,
            decoders: Some(decoders),
            topics,
            state,
            detector: None,
            detection_cache: BTreeMap::new(),
            segmentation_cache: SegmentationCache::new(),
            work: ReplayWork::default(),
            position,
            snapshots,
            seekable: true,
        }
    }

    /// Adds the litter stage: ROV frames are run through `detector`, tracked
    /// and mapped. Call before the first `run`.
    pub fn set_detector(&mut self, detector: Arc<Detector>) {
        let roles = &self.setup.roles;
        if roles.rov_image.is_none() {
            self.warnings.push("no ROV camera topic: no litter is detected".into());
        }
        self.topics.extend([&roles.rov_image, &roles.tilt].into_iter().flatten().cloned());
        self.detector = Some(detector);
    }

    /// Starts from detections made earlier by the same detector with the same
    /// thresholds (a re-run after a pose or mapping parameter changed): frames
    /// found here are not run through the detector again.
    pub fn reuse_detections(&mut self, cache: BTreeMap<u64, Arc<FrameDetections>>) {
        self.detection_cache = cache;
    }

    /// Starts from overhead frames segmented earlier with the same
    /// segmentation settings (the survey pass's, or a re-run's after a filter
    /// or mapping parameter changed): frames found here are not decoded or
    /// segmented again.
    pub fn reuse_segmentations(&mut self, cache: SegmentationCache) {
        self.segmentation_cache = cache;
    }

    /// Overhead frames segmented so far, by log time.
    pub fn segmentation_cache(&self) -> &SegmentationCache {
        &self.segmentation_cache
    }

    /// Counts of the litter stage.
    pub fn litter_counts(&self) -> &LitterCounts {
        &self.state.litter.counts
    }

    /// The litter maps now.
    pub fn maps(&self) -> MapEvent {
        self.state.litter.maps()
    }

    /// Detections computed so far, by the log time of their frame.
    pub fn detection_cache(&self) -> &BTreeMap<u64, Arc<FrameDetections>> {
        &self.detection_cache
    }

    /// The resolved set-up.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// The profile in use.
    pub fn profile(&self) -> &Profile {
        &self.setup.profile
    }

    /// The set-up's warnings and the engine's own (a detector without an ROV
    /// camera topic).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Counts so far.
    pub fn counts(&self) -> &ReplayCounts {
        &self.state.counts
    }

    /// The filter node (per-sensor reports).
    pub fn node(&self) -> &EkfNode {
        &self.state.node
    }

    /// Log time of the next message to be processed, nanoseconds.
    pub fn position(&self) -> u64 {
        self.position
    }

    /// Processes messages from the current position up to (not including) log
    /// time `until` (`None`: to the end), handing `(log time, event)` to `sink`.
    /// At the end of the recording the filter's last cycle runs too.
    pub fn run(&mut self, source: &mut dyn ByteSource, until: Option<u64>, sink: &mut dyn FnMut(u64, PipelineEvent)) {
        let interval = (self.setup.profile.snapshot_interval_s.max(0.01) * 1e9) as u64;
        let filter =
            MessageFilter { topics: Some(self.topics.clone()), start_nanos: Some(self.position), end_nanos: until };
        let mut warnings = Vec::new();
        let recording = self.recording;
        // The decoders are lent out while `process` borrows the engine.
        let Some(mut decoders) = self.decoders.take() else { return };
        for message in decoders.read(recording, source, filter, &mut warnings) {
            let latest_snapshot = self.snapshots.last().map_or(0, |(t, _)| *t);
            if self.seekable && message.log_time >= latest_snapshot.saturating_add(interval) {
                self.snapshots.push((message.log_time, self.state.clone()));
            }
            self.process(&message, sink);
            self.position = message.log_time;
        }
        self.decoders = Some(decoders);
        for w in warnings {
            sink(self.position, PipelineEvent::Warning(w));
        }
        match until {
            Some(t) if t <= self.recording.end_nanos => self.position = t,
            _ => {
                let log_time = self.recording.end_nanos;
                let states = self.state.node.finish();
                sink(log_time, PipelineEvent::FilterSteps(Box::new(self.state.node.take_steps())));
                for state in states {
                    sink(log_time, PipelineEvent::Pose(Box::new(state)));
                }
                self.position = log_time.saturating_add(1);
            }
        }
    }

    /// Moves to log time `to` without emitting: restores the latest snapshot at
    /// or before it and replays forward. The output from there on is bitwise
    /// what a straight run gives.
    pub fn seek(&mut self, source: &mut dyn ByteSource, to: u64) {
        let index = self.snapshots.partition_point(|(t, _)| *t <= to).saturating_sub(1);
        if let Some((t, state)) = self.snapshots.get(index) {
            // Beyond the last snapshot and ahead of it: keep going from here instead.
            let resume_from_here = index + 1 == self.snapshots.len() && self.position >= *t && self.position <= to;
            if !resume_from_here {
                self.state = state.clone();
                self.position = *t;
            }
        }
        if self.position < to {
            self.run(source, Some(to), &mut |_, _| {});
        }
    }

    fn process(&mut self, message: &DecodedMessage, sink: &mut dyn FnMut(u64, PipelineEvent)) {
        let clock = self.setup.profile.clock;
        if !self.state.clock_checked.contains(&message.topic) {
            self.state.clock_checked.insert(message.topic.clone());
            if let Some(said) = clock::disagreement(message, clock) {
                sink(message.log_time, PipelineEvent::Warning(said));
            }
        }
        let message = &*clock::on_clock(message, clock);
        self.state.stamp_offset.observe(message);
        let topic = Some(&message.topic);
        let log_time = message.log_time;
        let log_secs = message.log_time_secs();
        let mut emit = |e| sink(log_time, e);
        if topic == self.setup.roles.overhead_image.as_ref() {
            self.overhead_frame(message, &mut emit);
        } else if topic == self.setup.roles.imu.as_ref() {
            self.state.counts.imu_samples += 1;
            match Imu::from_value(&message.value) {
                Ok(imu) => {
                    if let Some(orientation) = imu.orientation.to_na() {
                        let a = &imu.linear_acceleration;
                        emit(PipelineEvent::Imu(ImuSample {
                            stamp_secs: imu.header.stamp.to_secs(),
                            orientation,
                            linear_acceleration: Vector3::new(a.x, a.y, a.z),
                            position_in_base: self
                                .setup
                                .transforms
                                .lookup(&self.setup.profile.frames.base_link, &imu.header.frame_id)
                                .map_or_else(|_| Vector3::zeros(), |t| t.translation.vector),
                        }));
                    }
                    let imu = SensorMessage::Imu(self.imu_in_pool_frame(imu));
                    self.feed(&message.topic, log_secs, &imu, &mut emit);
                }
                // The node counts it as unreadable and says why.
                Err(_) => {
                    let states = self.state.node.handle_message(&message.topic, log_secs, &message.value);
                    self.emit_states(states, &mut emit);
                }
            }
        } else if topic == self.setup.roles.pressure.as_ref() {
            self.pressure(message, &mut emit);
        } else if self.detector.is_some() {
            if topic == self.setup.roles.rov_image.as_ref() {
                self.rov_frame(message, &mut emit);
            } else if topic == self.setup.roles.tilt.as_ref() {
                match Float64::from_value(&message.value) {
                    Ok(t) if t.data.is_finite() => self.state.litter.tilt_deg = Some(t.data),
                    Ok(t) => emit(PipelineEvent::Warning(format!(
                        "{}: tilt {} is not finite; keeping the last",
                        message.topic, t.data
                    ))),
                    Err(e) => emit(PipelineEvent::Warning(format!("{}: {e}", message.topic))),
                }
            }
        }
        // A topic may be both ground truth and a depth source.
        if topic == self.setup.roles.ground_truth.as_ref() {
            if let Some(sample) = ground_truth_sample(message) {
                emit(PipelineEvent::GroundTruth(sample));
            }
        }
    }

    /// Hands a measurement to the EKF node and emits the states it outputs.
    fn feed(&mut self, topic: &str, log_secs: f64, message: &SensorMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        let states = self.state.node.handle_sensor_message(topic, log_secs, message);
        self.emit_states(states, emit);
    }

    /// Hands on the filter's estimates since the last call, then the states
    /// its cycles output (each a copy of one of those estimates).
    fn emit_states(&mut self, states: Vec<FilteredState>, emit: &mut dyn FnMut(PipelineEvent)) {
        let steps = self.state.node.take_steps();
        if !(steps.is_empty() && steps.outputs().is_empty()) {
            emit(PipelineEvent::FilterSteps(Box::new(steps)));
        }
        for state in states {
            emit(PipelineEvent::Pose(Box::new(state)));
        }
    }

    /// The IMU's orientation turned from its own yaw reference into the pool's.
    fn imu_in_pool_frame(&self, mut imu: Imu) -> Imu {
        let offset = self.setup.imu_yaw_offset_deg;
        if offset != 0.0 {
            if let Some(q) = imu.orientation.to_na() {
                let pool_from_imu_world = UnitQuaternion::from_euler_angles(0.0, 0.0, -offset.to_radians());
                imu.orientation = Quaternion::from_na(&(pool_from_imu_world * q));
            }
        }
        imu
    }

    /// The filter's attitude (identity before initialisation).
    fn attitude(&self) -> UnitQuaternion<f64> {
        let s = self.state.node.filter().state();
        if self.state.node.filter().is_initialized() {
            UnitQuaternion::from_euler_angles(s[ROLL], s[PITCH], s[YAW])
        } else {
            UnitQuaternion::identity()
        }
    }

    /// A depth from a pose-like message (Odometry, PoseWithCovarianceStamped):
    /// its z is base_link's z in the world frame, used as is.
    fn depth_from_pose(&mut self, message: &DecodedMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        let Some(sample) = ground_truth_sample(message) else {
            return emit(PipelineEvent::Warning(format!("{}: not a pose with a z", message.topic)));
        };
        let z = sample.position[2];
        if !z.is_finite() {
            self.state.counts.depth_rejected += 1;
            return;
        }
        self.state.counts.depth_used += 1;
        self.state.last_depth = Some((sample.stamp_secs, z));
        emit(PipelineEvent::Depth(DepthEvent { stamp_secs: sample.stamp_secs, pressure_pa: f64::NAN, z_m: z }));
        let d = &self.setup.profile.depth;
        let mut covariance = [0.0; 36];
        covariance[2 * 6 + 2] = d.std_m * d.std_m;
        let stamp = Time::from_nanos((sample.stamp_secs.max(0.0) * 1e9) as u64);
        let measurement = pose_measurement(&self.setup.profile.frames.world, stamp, [0.0, 0.0, z], covariance);
        self.feed(DEPTH_TOPIC, message.log_time_secs(), &measurement, emit);
    }

    /// A depth sample: a barometer's pressure (`FluidPressure`, mavros'
    /// MAVLink `SCALED_PRESSURE` family, a plain float in the profile's unit)
    /// or a plain depth, then base_link's z from it.
    fn pressure(&mut self, message: &DecodedMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        let d = &self.setup.profile.depth;
        let ty = ros_type_of(&message.schema_name);
        let read: Result<Option<(Time, DepthReading)>, ViewError> = match ty.as_str() {
            FluidPressure::TYPE_NAME => FluidPressure::from_value(&message.value)
                .map(|p| Some((p.header.stamp, DepthReading::Pressure(p.fluid_pressure)))),
            Mavlink::TYPE_NAME => Mavlink::from_value(&message.value).map(|m| {
                (m.msgid == d.mavlink_message.msgid()).then(|| {
                    let hpa = ScaledPressure::from_payload(&m.payload()).press_abs_hpa;
                    (m.header.stamp, DepthReading::Pressure(f64::from(hpa) * 100.0))
                })
            }),
            // No header: the log time is the sample's time.
            "std_msgs/msg/Float64" | "std_msgs/msg/Float32" => Float64::from_value(&message.value).map(|f| {
                let reading = match d.float_unit {
                    FloatDepthUnit::Pa => DepthReading::Pressure(f.data),
                    FloatDepthUnit::Hpa => DepthReading::Pressure(f.data * 100.0),
                    FloatDepthUnit::DepthM => DepthReading::Depth(f.data),
                };
                Some((Time::from_nanos(message.log_time), reading))
            }),
            _ => return self.depth_from_pose(message, emit),
        };
        let (stamp_time, reading) = match read {
            Ok(Some(r)) => r,
            Ok(None) => {
                // Another MAVLink message on the autopilot's stream.
                self.state.counts.depth_other_messages += 1;
                return;
            }
            Err(e) => return emit(PipelineEvent::Warning(format!("{}: {e}", message.topic))),
        };
        let pressure_pa = match reading {
            DepthReading::Pressure(pa) => pa,
            DepthReading::Depth(_) => f64::NAN,
        };
        let stamp = stamp_time.to_secs();
        if let Some(previous) = self.state.last_pressure_stamp {
            let gap_ms = ((stamp - previous).max(0.0) * 1e3) as u64;
            self.state.counts.depth_longest_gap_ms = self.state.counts.depth_longest_gap_ms.max(gap_ms);
        }
        self.state.last_pressure_stamp = Some(stamp);
        let d = &self.setup.profile.depth;
        let depth_m = match reading {
            DepthReading::Pressure(pa) => (pa - d.atmospheric_pressure_pa) / (d.water_density_kg_m3 * d.gravity_m_s2),
            DepthReading::Depth(m) => m,
        };
        if !depth_m.is_finite() {
            self.state.counts.depth_rejected += 1;
            emit(PipelineEvent::Depth(DepthEvent { stamp_secs: stamp, pressure_pa, z_m: f64::NAN }));
            return emit(PipelineEvent::Warning(format!(
                "{}: pressure at {stamp:.3} s is not finite; sample skipped",
                message.topic
            )));
        }
        // The sensor sits below base_link: base z = sensor z - (R · offset).z.
        let sensor_z = self.setup.profile.overhead_camera.water_surface_z_m - depth_m;
        let z = sensor_z - (self.attitude() * self.setup.pressure_sensor_in_base).z;
        self.state.counts.depth_used += 1;
        self.state.last_depth = Some((stamp, z));
        emit(PipelineEvent::Depth(DepthEvent { stamp_secs: stamp, pressure_pa, z_m: z }));
        let mut covariance = [0.0; 36];
        covariance[2 * 6 + 2] = d.std_m * d.std_m;
        let measurement = pose_measurement(&self.setup.profile.frames.world, stamp_time, [0.0, 0.0, z], covariance);
        self.feed(DEPTH_TOPIC, message.log_time_secs(), &measurement, emit);
    }

    /// An ROV frame: detections (cached by log time), then tracking and mapping.
    fn rov_frame(&mut self, message: &DecodedMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        let Some(detector) = self.detector.clone() else { return };
        let cached = self.detection_cache.get(&message.log_time).cloned();
        let frame = match cached {
            Some(frame) => frame,
            None => match detect_frame(&detector, &self.setup.profile.detection, message) {
                Ok(frame) => {
                    self.work.rov_frames_detected += 1;
                    let frame = Arc::new(frame);
                    self.detection_cache.insert(message.log_time, frame.clone());
                    frame
                }
                Err(FrameFailure::Decode(e)) => {
                    self.state.litter.counts.undecodable += 1;
                    return emit(PipelineEvent::Warning(format!(
                        "{}: frame at {} ns: {e}",
                        message.topic, message.log_time
                    )));
                }
                Err(FrameFailure::Stage(e)) => {
                    return emit(PipelineEvent::Warning(format!(
                        "{}: detection at {} ns: {e}",
                        message.topic, message.log_time
                    )))
                }
            },
        };
        let (stamp, width, height, detections) =
            (frame.stamp_secs, frame.width, frame.height, frame.detections.clone());
        let camera = self.setup.rov_camera.scaled_to(width, height);
        let tilt = self.state.litter.tilt_deg.unwrap_or(self.setup.profile.rov_camera.tilt_deg);
        let base_from_optical = self.setup.rov_camera_mount.base_from_optical(tilt);
        let before = self.state.litter.counts.mapped;
        let event = self.state.litter.frame(
            &self.setup.profile.mapping,
            self.state.node.filter(),
            &camera,
            &base_from_optical,
            stamp,
            tilt,
            detections,
        );
        emit(PipelineEvent::Detections(Box::new(event)));
        if self.state.litter.counts.mapped != before {
            emit(PipelineEvent::Map(Box::new(self.state.litter.maps())));
        }
    }

    /// The overhead frame of `message` segmented: from the cache, or decoded
    /// and segmented now (and cached).
    fn segment_overhead(&mut self, message: &DecodedMessage) -> Result<SegmentedFrame, FrameFailure> {
        let image = ImageMessage::parse(message).map_err(FrameFailure::Decode)?;
        let content = content_hash(image.bytes());
        if let Some(cached) = self.segmentation_cache.get(&message.log_time).filter(|c| c.content == content) {
            return Ok(*cached);
        }
        let segmented = segment_image(&mut self.segmenter, &image, content)?;
        self.work.overhead_frames_segmented += 1;
        self.segmentation_cache.entry(message.log_time).or_insert(segmented);
        Ok(segmented)
    }

    fn overhead_frame(&mut self, message: &DecodedMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        let frame = match self.segment_overhead(message) {
            Ok(frame) => frame,
            Err(FrameFailure::Decode(e)) => {
                self.state.counts.overhead_undecodable += 1;
                return emit(PipelineEvent::Warning(format!(
                    "{}: frame at {} ns: {e}",
                    message.topic, message.log_time
                )));
            }
            Err(FrameFailure::Stage(e)) => {
                self.state.counts.overhead_frames += 1; // decoded, so counted
                return emit(PipelineEvent::Warning(format!("{}: {e}", message.topic)));
            }
        };
        let (stamp, segmentation) = (frame.stamp.to_secs(), frame.segmentation);
        self.state.counts.overhead_frames += 1;
        let patch = self.setup.profile.segmentation.patch(&segmentation);
        if segmentation.region_count > 1 {
            self.state.counts.frames_with_reflections += 1;
        }
        emit(PipelineEvent::Segmentation(SegmentationEvent {
            stamp_secs: stamp,
            width: frame.width,
            height: frame.height,
            patch,
            region_count: segmentation.region_count,
            second_area_px: segmentation.second_largest_area_px,
        }));
        let Some(patch) = patch else {
            self.state.counts.patch_lost += 1;
            return emit(PipelineEvent::OverheadFix(FixEvent {
                stamp_secs: stamp,
                pixel: None,
                position_m: None,
                status: FixStatus::Lost,
            }));
        };
        self.state.counts.patch_found += 1;
        let Some(camera) = self.setup.overhead_camera.clone() else { return };
        // A calibration for another resolution is scaled to the frame's.
        let (sx, sy) = (camera.width as f64 / frame.width as f64, camera.height as f64 / frame.height as f64);
        let pixel = ((patch.centroid.0 + 0.5) * sx - 0.5, (patch.centroid.1 + 0.5) * sy - 0.5);
        let fix = |status, position_m| FixEvent { stamp_secs: stamp, pixel: Some(pixel), position_m, status };

        let filter = self.state.node.filter();
        let base_z = if filter.is_initialized() && self.state.last_depth.is_some() {
            Some(filter.state()[Z])
        } else {
            self.state.last_depth.map(|(_, z)| z)
        };
        let Some(base_z) = base_z else {
            self.state.counts.fixes_unusable += 1;
            return emit(PipelineEvent::OverheadFix(fix(FixStatus::NoDepth, None)));
        };
        let attitude = self.attitude();
        let patch_offset = attitude * Vector3::new(0.0, 0.0, self.setup.profile.overhead_fix.patch_height_m);
        let plane_z = base_z + patch_offset.z;
        let hit = pixel_to_plane(
            &camera,
            &self.setup.world_from_overhead,
            Point2::new(pixel.0, pixel.1),
            plane_z,
            self.setup.interface.as_ref(),
        );
        let Some(hit) = hit else {
            self.state.counts.fixes_unusable += 1;
            return emit(PipelineEvent::OverheadFix(fix(FixStatus::NoIntersection, None)));
        };
        let (x, y) = (hit.x - patch_offset.x, hit.y - patch_offset.y);
        // The patch seen there would cover this many pixels (its corners
        // projected back through the same camera and water surface).
        let half = self.setup.profile.overhead_fix.patch_size_m / 2.0;
        let corners: Option<Vec<Point2<f64>>> = [(-half, -half), (half, -half), (half, half), (-half, half)]
            .iter()
            .map(|(dx, dy)| {
                let corner = nalgebra::Point3::new(hit.x + dx, hit.y + dy, plane_z);
                crate::camera::plane_to_pixel(
                    &camera,
                    &self.setup.world_from_overhead,
                    corner,
                    self.setup.interface.as_ref(),
                )
            })
            .collect();
        if let Some(c) = corners {
            // Shoelace area, scaled from calibration pixels to frame pixels.
            let twice: f64 = (0..4).map(|i| c[i].x * c[(i + 1) % 4].y - c[(i + 1) % 4].x * c[i].y).sum();
            let expected_px = twice.abs() / 2.0 / (sx * sy);
            let tolerance = self.setup.profile.overhead_fix.area_tolerance.max(1.0);
            let area = patch.area_px as f64;
            if expected_px > 0.0 && (area > expected_px * tolerance || area < expected_px / tolerance) {
                self.state.counts.patch_lost += 1;
                self.state.counts.patch_found -= 1;
                return emit(PipelineEvent::OverheadFix(fix(
                    FixStatus::WrongSize { area_px: patch.area_px, expected_px },
                    Some((x, y)),
                )));
            }
        }
        if let Some((t, lx, ly)) = self.state.last_accepted_fix {
            let distance_m = ((x - lx).powi(2) + (y - ly).powi(2)).sqrt();
            if distance_m > self.setup.profile.overhead_fix.jump_gate_m && stamp - t < GATE_MEMORY_S {
                self.state.counts.fixes_rejected_jump += 1;
                return emit(PipelineEvent::OverheadFix(fix(FixStatus::Jump { distance_m }, Some((x, y)))));
            }
        }
        self.state.last_accepted_fix = Some((stamp, x, y));
        self.state.counts.fixes_used += 1;
        emit(PipelineEvent::OverheadFix(fix(FixStatus::Used, Some((x, y)))));
        let p = &self.setup.profile.overhead_fix;
        let mut covariance = [0.0; 36];
        covariance[0] = p.std_x_m * p.std_x_m;
        covariance[7] = p.std_y_m * p.std_y_m;
        let measurement = pose_measurement(&self.setup.profile.frames.world, frame.stamp, [x, y, 0.0], covariance);
        self.feed(OVERHEAD_FIX_TOPIC, message.log_time_secs(), &measurement, emit);
    }
}

/// An overhead image decoded and segmented (`content`: its hash).
fn segment_image(
    segmenter: &mut Segmenter,
    image: &ImageMessage,
    content: u64,
) -> Result<SegmentedFrame, FrameFailure> {
    let frame = image.to_rgb().map_err(FrameFailure::Decode)?;
    let segmentation = segmenter
        .segment(&frame.data, frame.width, frame.height, ChannelOrder::Rgb)
        .map_err(|e| FrameFailure::Stage(e.to_string()))?;
    Ok(SegmentedFrame { content, stamp: image.header().stamp, width: frame.width, height: frame.height, segmentation })
}

/// Decodes an `Image` or `CompressedImage` message to RGB.
pub(crate) fn decode_frame(message: &DecodedMessage) -> Result<(Header, RgbFrame), String> {
    let image = ImageMessage::parse(message)?;
    let frame = image.to_rgb()?;
    Ok((image.header().clone(), frame))
}

/// An image message read but its pixels not yet decoded.
enum ImageMessage {
    Compressed(CompressedImage),
    Raw(Image),
}

impl ImageMessage {
    fn parse(message: &DecodedMessage) -> Result<ImageMessage, String> {
        match ros_type_of(&message.schema_name).as_str() {
            CompressedImage::TYPE_NAME => CompressedImage::from_value(&message.value).map(ImageMessage::Compressed),
            _ => Image::from_value(&message.value).map(ImageMessage::Raw),
        }
        .map_err(|e| e.to_string())
    }

    fn header(&self) -> &Header {
        match self {
            ImageMessage::Compressed(m) => &m.header,
            ImageMessage::Raw(m) => &m.header,
        }
    }

    /// The image's bytes as recorded (encoded, or raw rows).
    fn bytes(&self) -> &[u8] {
        match self {
            ImageMessage::Compressed(m) => &m.data,
            ImageMessage::Raw(m) => &m.data,
        }
    }

    fn to_rgb(&self) -> Result<RgbFrame, String> {
        match self {
            ImageMessage::Compressed(m) => m.to_rgb(),
            ImageMessage::Raw(m) => m.to_rgb(),
        }
        .map_err(|e| e.to_string())
    }
}

/// Why an image frame has no stage result (detections, a segmentation).
enum FrameFailure {
    /// The image did not decode.
    Decode(String),
    /// The stage (the detector, the segmenter) failed on it.
    Stage(String),
}

/// One ROV frame through the detector, as the replay runs it.
fn detect_frame(
    detector: &Detector,
    thresholds: &DetectionThresholds,
    message: &DecodedMessage,
) -> Result<FrameDetections, FrameFailure> {
    let (header, image) = decode_frame(message).map_err(FrameFailure::Decode)?;
    let detections = detector
        .detect(&image.data, image.width, image.height, thresholds)
        .map_err(|e| FrameFailure::Stage(e.to_string()))?;
    Ok(FrameDetections {
        stamp_secs: header.stamp.to_secs(),
        width: image.width,
        height: image.height,
        detections: Arc::new(detections),
    })
}

/// Which frame stages [`frame_caches_share`] runs.
#[derive(Clone, Copy)]
pub struct FrameStages<'d> {
    /// Segment every overhead frame.
    pub segment: bool,
    /// Detect litter in every ROV frame, with this detector.
    pub detector: Option<&'d Detector>,
}

/// What the replay's frame stages make of the `share`-th of `of` equal
/// stretches of the recording (log time): each overhead frame's
/// segmentation, each ROV frame's detections (as `stages` asks); made
/// as the replay makes them (the same functions on the same messages, on the
/// profile's clock). A caller runs stretches on other threads (the CLI) or
/// workers (the page) ahead of the replay, whose filter stays sequential,
/// and hands it the [`FrameCaches`]; frames that fail are left out, for the
/// replay to report. Consecutive stretches, not every `of`-th frame, so each
/// caller inflates only the chunks of its own stretch. `progress(done,
/// total)` counts this stretch's frames (the total estimated from the
/// topics' counts).
pub fn frame_caches_share(
    recording: &Recording,
    source: &mut dyn ByteSource,
    decoders: &mut ChannelDecoders,
    setup: &Setup,
    stages: FrameStages,
    (share, of): (usize, usize),
    progress: &mut dyn FnMut(usize, usize),
) -> FrameCaches {
    let FrameStages { segment, detector } = stages;
    let overhead = setup.roles.overhead_image.as_ref().filter(|_| segment);
    let rov = setup.roles.rov_image.as_ref().filter(|_| detector.is_some());
    let topics: BTreeSet<String> = overhead.into_iter().chain(rov).cloned().collect();
    let mut out = FrameCaches::default();
    if topics.is_empty() {
        progress(0, 0);
        return out;
    }
    let of = of.max(1) as u64;
    let share = (share as u64).min(of - 1);
    let (start, end) = (recording.start_nanos, recording.end_nanos);
    let span = u128::from(end.saturating_sub(start)) + 1;
    // [from, to) in log time; the last stretch ends after the last message.
    let bound = |k: u64| start + (span * u128::from(k) / u128::from(of)) as u64;
    let (from, to) = (bound(share), if share + 1 == of { None } else { Some(bound(share + 1)) });
    let total: u64 = topics.iter().filter_map(|t| recording.channel_by_topic(t).and_then(|c| c.message_count)).sum();
    let total = (total as usize).div_ceil(of as usize);
    let mut segmenter = Segmenter::from_config(&setup.profile.segmentation);
    let mut warnings = Vec::new();
    let filter = MessageFilter { topics: Some(topics), start_nanos: Some(from), end_nanos: to };
    let mut done = 0;
    for message in decoders.read(recording, source, filter, &mut warnings) {
        let message = &*clock::on_clock(&message, setup.profile.clock);
        if Some(&message.topic) == overhead {
            if let Ok(image) = ImageMessage::parse(message) {
                let content = content_hash(image.bytes());
                if let Ok(frame) = segment_image(&mut segmenter, &image, content) {
                    out.segmentations.insert(message.log_time, frame);
                }
            }
        }
        if let (Some(detector), true) = (detector, Some(&message.topic) == rov) {
            if let Ok(frame) = detect_frame(detector, &setup.profile.detection, message) {
                out.detections.insert(message.log_time, Arc::new(frame));
            }
        }
        done += 1;
        progress(done, total.max(done));
    }
    progress(done, done);
    out
}

/// A `PoseWithCovarianceStamped` in the world frame, the form robot_localization's
/// `poseN` inputs take.
fn pose_measurement(frame: &str, stamp: Time, xyz: [f64; 3], covariance: [f64; 36]) -> SensorMessage {
    let mut m = PoseWithCovarianceStamped {
        header: Header { stamp, frame_id: frame.to_string() },
        pose: PoseWithCovariance { covariance, ..Default::default() },
    };
    m.pose.pose.position.x = xyz[0];
    m.pose.pose.position.y = xyz[1];
    m.pose.pose.position.z = xyz[2];
    SensorMessage::Pose(m)
}

/// A ground-truth pose from a PoseStamped, PoseWithCovarianceStamped or Odometry.
fn ground_truth_sample(message: &DecodedMessage) -> Option<PoseSample> {
    let (header, pose) = match ros_type_of(&message.schema_name).as_str() {
        PoseStamped::TYPE_NAME => PoseStamped::from_value(&message.value).ok().map(|m| (m.header, m.pose))?,
        PoseWithCovarianceStamped::TYPE_NAME => {
            PoseWithCovarianceStamped::from_value(&message.value).ok().map(|m| (m.header, m.pose.pose))?
        }
        Odometry::TYPE_NAME => Odometry::from_value(&message.value).ok().map(|m| (m.header, m.pose.pose))?,
        _ => return None,
    };
    let q = pose.orientation.to_na()?;
    let (r, p, y) = q.euler_angles();
    let v = pose.position;
    Some(PoseSample { stamp_secs: header.stamp.to_secs(), position: [v.x, v.y, v.z], rpy: [r, p, y] })
}
