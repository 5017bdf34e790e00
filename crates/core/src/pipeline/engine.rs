//! The replay engine: one pass over a recording in log-time order that turns
//! overhead frames, IMU samples and pressures into a filtered pose, emitting
//! every intermediate result. Seekable through periodic snapshots of its state.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use nalgebra::{Isometry3, Point2, UnitQuaternion, Vector3};

use super::channels::{ChannelDecoders, DecodedMessage};
use super::litter::{DetectionEvent, LitterCounts, LitterState, MapEvent};
use super::profile::TopicRoles;
use super::profile::{
    lab_overhead_calibration, lab_overhead_pose, lab_rov_calibration, DetectionParams, Profile, DEPTH_TOPIC,
    OVERHEAD_FIX_TOPIC,
};
use super::roles::assign_roles;
use super::{PipelineError, TF_STATIC_TOPIC};
use crate::camera::{pixel_to_plane, FlatInterface, PinholeCamera};
use crate::decode::Value;
use crate::detect::{Detection, DetectionThresholds, Detector};
use crate::ekf::config::{EkfConfig, SensorKind};
use crate::ekf::filter::index::*;
use crate::ekf::node::{EkfNode, FilteredState};
use crate::evaluation::PoseSample;
use crate::mapping::RovCameraMount;
use crate::msgs::{
    normalize_type_name, CameraInfo, CompressedImage, Float64, FluidPressure, Header, Image, Imu, Odometry,
    PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, RgbFrame, RosMessage, TfMessage, Time,
};
use crate::recording::{ByteSource, MessageFilter, Recording};
use crate::segmentation::{ChannelOrder, HsvBounds, Region, Segmenter, SegmenterOptions};
use crate::tf::TransformBuffer;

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

/// The recording- and profile-dependent set-up, resolved once.
#[derive(Clone, Debug)]
pub struct Setup {
    /// Topic per role.
    pub roles: TopicRoles,
    /// The overhead camera calibration in use (and where it came from).
    pub overhead_camera: Option<PinholeCamera>,
    /// Where the calibration came from.
    pub overhead_camera_source: &'static str,
    /// `world_from_camera` of the overhead camera (optical frame).
    pub world_from_overhead: Isometry3<f64>,
    /// Where the camera pose came from.
    pub overhead_pose_source: &'static str,
    /// The water surface, when refraction is on.
    pub interface: Option<FlatInterface>,
    /// The pressure sensor's position in base_link, metres.
    pub pressure_sensor_in_base: Vector3<f64>,
    /// The EKF configuration, inputs pointed at the engine's topics.
    pub ekf: EkfConfig,
    /// Static transforms.
    pub transforms: TransformBuffer,
    /// The ROV camera's calibration from the profile (else the camera_info
    /// topic, else the lab's).
    pub rov_camera: Option<PinholeCamera>,
    /// The ROV camera's mount (from /tf_static, else the lab's).
    pub rov_camera_mount: RovCameraMount,
    /// Where the mount came from.
    pub rov_camera_mount_source: &'static str,
    /// Problems found while setting up.
    pub warnings: Vec<String>,
}

/// The state a snapshot restores; everything the future output depends on.
#[derive(Clone)]
struct EngineState {
    node: EkfNode,
    /// Camera from a camera_info message, when the profile gives none.
    camera_from_topic: Option<PinholeCamera>,
    last_depth: Option<(f64, f64)>,
    last_pressure_stamp: Option<f64>,
    last_accepted_fix: Option<(f64, f64, f64)>,
    counts: ReplayCounts,
    litter: LitterState,
}

/// A jump-gated fix older than this no longer gates: the next fix is trusted.
const GATE_MEMORY_S: f64 = 2.0;

/// The replay engine over one recording and profile.
pub struct ReplayEngine<'r> {
    recording: &'r Recording,
    profile: Profile,
    setup: Setup,
    decoders: Option<ChannelDecoders>,
    segmenter: Segmenter,
    topics: BTreeSet<String>,
    state: EngineState,
    /// The litter detector; without one, ROV frames are skipped.
    detector: Option<Arc<Detector>>,
    /// Detections per ROV frame (by log time): they depend only on the image
    /// and the detector, so they survive seeks.
    detection_cache: BTreeMap<u64, Arc<FrameDetections>>,
    /// Log time of the next message to process.
    position: u64,
    /// (log time, state before the first message at or after it), sorted.
    snapshots: Vec<(u64, EngineState)>,
}

/// Builds the EKF configuration: the profile's parameters, with `imuN` on the
/// IMU topic and the engine's inputs on its pseudo-topics.
fn ekf_config(profile: &Profile, roles: &TopicRoles) -> Result<EkfConfig, PipelineError> {
    let mut config = EkfConfig::from_ros_yaml(&profile.ekf_parameters, None)
        .map_err(|e| PipelineError::Profile(format!("ekf_parameters: {e}")))?;
    config.world_frame = profile.frames.world.clone();
    config.base_link_frame = profile.frames.base_link.clone();
    for sensor in &mut config.sensors {
        if sensor.kind == SensorKind::Imu {
            if let Some(imu) = &roles.imu {
                sensor.topic = imu.clone();
            }
        } else if sensor.name == profile.ekf_inputs.overhead_fix {
            sensor.topic = OVERHEAD_FIX_TOPIC.into();
        } else if sensor.name == profile.ekf_inputs.depth {
            sensor.topic = DEPTH_TOPIC.into();
        }
    }
    Ok(config)
}

impl<'r> ReplayEngine<'r> {
    /// Sets up a replay: assigns topics, reads /tf_static and the overhead
    /// camera's calibration, builds the filter.
    pub fn new(
        recording: &'r Recording,
        source: &mut dyn ByteSource,
        profile: Profile,
    ) -> Result<ReplayEngine<'r>, PipelineError> {
        let roles = assign_roles(recording, &profile.topics);
        let mut warnings = Vec::new();
        if roles.overhead_image.is_none() && roles.imu.is_none() && roles.pressure.is_none() {
            return Err(PipelineError::NoUsableTopic {
                present: recording
                    .channels
                    .values()
                    .map(|c| format!("{} ({})", c.topic, c.schema_name))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        for (role, topic) in
            [("overhead camera", &roles.overhead_image), ("IMU", &roles.imu), ("pressure", &roles.pressure)]
        {
            if topic.is_none() {
                warnings.push(format!("no {role} topic: the pose is estimated without it"));
            }
        }
        let mut decoders = ChannelDecoders::new(recording);
        let mut transforms = TransformBuffer::new();
        let mut camera_info = None;
        let mut static_transforms = Vec::new();
        let mut read_warnings = Vec::new();
        // Every /tf_static message (latched, few), but only the first
        // camera_info: reading that topic to the end would inflate every chunk.
        for m in decoders.read(recording, source, MessageFilter::topics([TF_STATIC_TOPIC]), &mut read_warnings) {
            match TfMessage::from_value(&m.value) {
                Ok(tf) => {
                    warnings.extend(transforms.add_static(&tf));
                    static_transforms.push(tf);
                }
                Err(e) => warnings.push(format!("{TF_STATIC_TOPIC}: {e}")),
            }
        }
        if let Some(topic) = &roles.overhead_camera_info {
            if let Some(m) =
                decoders.read(recording, source, MessageFilter::topics([topic.clone()]), &mut read_warnings).next()
            {
                camera_info = Some(CameraInfo::from_value(&m.value).map_err(|e| e.to_string()).and_then(|info| {
                    PinholeCamera::from_camera_info(info.width, info.height, &info.k, &info.distortion_model, &info.d)
                        .map_err(|e| e.to_string())
                }));
            }
        }
        warnings.extend(read_warnings);

        let (overhead_camera, overhead_camera_source) = match (&profile.overhead_camera.calibration, camera_info) {
            (Some(c), _) => (Some(c.clone()), "profile"),
            (None, Some(Ok(c))) => (Some(c), "camera_info topic"),
            (None, Some(Err(e))) => {
                warnings.push(format!("overhead camera_info unusable ({e}); using the lab's GoPro calibration"));
                (Some(lab_overhead_calibration()), "lab default (camera_info unusable)")
            }
            (None, None) => {
                if roles.overhead_image.is_some() {
                    warnings.push("no overhead camera_info: using the lab's GoPro calibration".into());
                }
                (Some(lab_overhead_calibration()), "lab default")
            }
        };
        let frames = &profile.frames;
        let (world_from_overhead, overhead_pose_source) = match profile.overhead_camera.pose {
            Some(p) => (p.to_isometry(), "profile"),
            None => match transforms.lookup(&frames.world, &frames.overhead_camera) {
                Ok(t) => (t, "/tf_static"),
                Err(_) => (lab_overhead_pose().to_isometry(), "lab default (0, 0, 1.2) m looking down"),
            },
        };
        let pressure_sensor_in_base = transforms
            .lookup(&frames.base_link, &frames.pressure_sensor)
            .map(|t| t.translation.vector)
            .unwrap_or_else(|_| Vector3::zeros());
        let interface = profile.overhead_camera.refraction.then_some(FlatInterface {
            surface_z: profile.overhead_camera.water_surface_z_m,
            refractive_index: profile.overhead_camera.refractive_index,
        });
        let ekf = ekf_config(&profile, &roles)?;
        let (rov_camera_mount, rov_camera_mount_source) = match (
            transforms.lookup(&frames.base_link, &frames.rov_camera_link),
            transforms.lookup(&frames.rov_camera_link, &frames.rov_camera_optical),
        ) {
            (Ok(base_from_link), Ok(link_from_optical)) => {
                (RovCameraMount { base_from_link, link_from_optical }, "/tf_static")
            }
            _ => (RovCameraMount::lab(), "lab default (0.017, 0.003, 0) m"),
        };
        let mut node = EkfNode::new(ekf.clone());
        for tf in &static_transforms {
            node.handle_tf_static(tf);
        }
        let mut topics: BTreeSet<String> = BTreeSet::new();
        topics.extend(
            [&roles.overhead_image, &roles.imu, &roles.pressure, &roles.ground_truth].into_iter().flatten().cloned(),
        );
        let seg = &profile.segmentation;
        let segmenter = Segmenter::new(
            HsvBounds { h: seg.hue, s: seg.saturation, v: seg.value },
            SegmenterOptions { opening_radius_px: seg.opening_radius_px },
        );
        let state = EngineState {
            node,
            camera_from_topic: None,
            last_depth: None,
            last_pressure_stamp: None,
            last_accepted_fix: None,
            counts: ReplayCounts::default(),
            litter: LitterState::new(&profile),
        };
        let setup = Setup {
            roles,
            overhead_camera,
            overhead_camera_source,
            world_from_overhead,
            overhead_pose_source,
            interface,
            pressure_sensor_in_base,
            ekf,
            transforms,
            rov_camera: profile.rov_camera.calibration.clone(),
            rov_camera_mount,
            rov_camera_mount_source,
            warnings,
        };
        let position = recording.start_nanos;
        let snapshots = vec![(position, state.clone())];
        Ok(ReplayEngine {
            recording,
            profile,
            setup,
            decoders: Some(decoders),
            segmenter,
            topics,
            state,
            detector: None,
            detection_cache: BTreeMap::new(),
            position,
            snapshots,
        })
    }

    /// Adds the litter stage: ROV frames are run through `detector`, tracked
    /// and mapped. Call before the first `run`.
    pub fn set_detector(&mut self, detector: Arc<Detector>) {
        let roles = &self.setup.roles;
        if roles.rov_image.is_none() {
            self.setup.warnings.push("no ROV camera topic: no litter is detected".into());
        }
        self.topics.extend([&roles.rov_image, &roles.rov_camera_info, &roles.tilt].into_iter().flatten().cloned());
        self.detector = Some(detector);
    }

    /// Starts from detections made earlier by the same detector with the same
    /// thresholds (a re-run after a pose or mapping parameter changed): frames
    /// found here are not run through the detector again.
    pub fn reuse_detections(&mut self, cache: BTreeMap<u64, Arc<FrameDetections>>) {
        self.detection_cache = cache;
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
        &self.profile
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
        let interval = (self.profile.snapshot_interval_s.max(0.01) * 1e9) as u64;
        let filter =
            MessageFilter { topics: Some(self.topics.clone()), start_nanos: Some(self.position), end_nanos: until };
        let mut warnings = Vec::new();
        let recording = self.recording;
        // The decoders are lent out while `process` borrows the engine.
        let Some(mut decoders) = self.decoders.take() else { return };
        for message in decoders.read(recording, source, filter, &mut warnings) {
            let latest_snapshot = self.snapshots.last().map_or(0, |(t, _)| *t);
            if message.log_time >= latest_snapshot.saturating_add(interval) {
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
                for state in self.state.node.finish() {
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
        let topic = Some(&message.topic);
        let log_time = message.log_time;
        let log_secs = message.log_time_secs();
        let mut emit = |e| sink(log_time, e);
        if topic == self.setup.roles.overhead_image.as_ref() {
            self.overhead_frame(message, &mut emit);
        } else if topic == self.setup.roles.imu.as_ref() {
            self.state.counts.imu_samples += 1;
            let value = self.imu_in_pool_frame(&message.value);
            let topic = message.topic.clone();
            self.feed(&topic, log_secs, &value, &mut emit);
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
            } else if topic == self.setup.roles.rov_camera_info.as_ref()
                && self.state.litter.camera_from_topic.is_none()
            {
                match CameraInfo::from_value(&message.value).map_err(|e| e.to_string()).and_then(|info| {
                    PinholeCamera::from_camera_info(info.width, info.height, &info.k, &info.distortion_model, &info.d)
                        .map_err(|e| e.to_string())
                }) {
                    Ok(camera) => self.state.litter.camera_from_topic = Some(camera),
                    Err(e) => emit(PipelineEvent::Warning(format!(
                        "{}: {e}; using the profile's or the lab's calibration",
                        message.topic
                    ))),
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

    /// Hands a message to the EKF node and emits the states it outputs.
    fn feed(&mut self, topic: &str, log_secs: f64, value: &Value, emit: &mut dyn FnMut(PipelineEvent)) {
        for state in self.state.node.handle_message(topic, log_secs, value) {
            emit(PipelineEvent::Pose(Box::new(state)));
        }
    }

    /// The IMU's orientation turned from its own yaw reference into the pool's.
    fn imu_in_pool_frame(&self, value: &Value) -> Value {
        let offset = self.profile.imu.yaw_offset_deg;
        if offset == 0.0 {
            return value.clone();
        }
        match Imu::from_value(value) {
            Ok(mut imu) => {
                if let Some(q) = imu.orientation.to_na() {
                    let pool_from_imu_world = UnitQuaternion::from_euler_angles(0.0, 0.0, -offset.to_radians());
                    imu.orientation = Quaternion::from_na(&(pool_from_imu_world * q));
                }
                imu.to_value()
            }
            Err(_) => value.clone(),
        }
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
        let d = &self.profile.depth;
        let mut covariance = [0.0; 36];
        covariance[2 * 6 + 2] = d.std_m * d.std_m;
        let stamp = Time::from_nanos((sample.stamp_secs.max(0.0) * 1e9) as u64);
        let measurement = pose_measurement(&self.profile.frames.world, stamp, [0.0, 0.0, z], covariance);
        self.feed(DEPTH_TOPIC, message.log_time_secs(), &measurement, emit);
    }

    fn pressure(&mut self, message: &DecodedMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        if normalize_type_name(&message.schema_name) != FluidPressure::TYPE_NAME {
            return self.depth_from_pose(message, emit);
        }
        let pressure = match FluidPressure::from_value(&message.value) {
            Ok(p) => p,
            Err(e) => return emit(PipelineEvent::Warning(format!("{}: {e}", message.topic))),
        };
        let stamp = pressure.header.stamp.to_secs();
        if let Some(previous) = self.state.last_pressure_stamp {
            let gap_ms = ((stamp - previous).max(0.0) * 1e3) as u64;
            self.state.counts.depth_longest_gap_ms = self.state.counts.depth_longest_gap_ms.max(gap_ms);
        }
        self.state.last_pressure_stamp = Some(stamp);
        let d = &self.profile.depth;
        let depth_m = (pressure.fluid_pressure - d.atmospheric_pressure_pa) / (d.water_density_kg_m3 * d.gravity_m_s2);
        if !depth_m.is_finite() {
            self.state.counts.depth_rejected += 1;
            emit(PipelineEvent::Depth(DepthEvent {
                stamp_secs: stamp,
                pressure_pa: pressure.fluid_pressure,
                z_m: f64::NAN,
            }));
            return emit(PipelineEvent::Warning(format!(
                "{}: pressure at {stamp:.3} s is not finite; sample skipped",
                message.topic
            )));
        }
        // The sensor sits below base_link: base z = sensor z - (R · offset).z.
        let sensor_z = self.profile.overhead_camera.water_surface_z_m - depth_m;
        let z = sensor_z - (self.attitude() * self.setup.pressure_sensor_in_base).z;
        self.state.counts.depth_used += 1;
        self.state.last_depth = Some((stamp, z));
        emit(PipelineEvent::Depth(DepthEvent { stamp_secs: stamp, pressure_pa: pressure.fluid_pressure, z_m: z }));
        let mut covariance = [0.0; 36];
        covariance[2 * 6 + 2] = d.std_m * d.std_m;
        let measurement =
            pose_measurement(&self.profile.frames.world, pressure.header.stamp, [0.0, 0.0, z], covariance);
        self.feed(DEPTH_TOPIC, message.log_time_secs(), &measurement, emit);
    }

    /// An ROV frame: detections (cached by log time), then tracking and mapping.
    fn rov_frame(&mut self, message: &DecodedMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        let Some(detector) = self.detector.clone() else { return };
        let cached = self.detection_cache.get(&message.log_time).cloned();
        let frame = match cached {
            Some(frame) => frame,
            None => match detect_frame(&detector, &self.profile.detection, message) {
                Ok(frame) => {
                    let frame = Arc::new(frame);
                    self.detection_cache.insert(message.log_time, frame.clone());
                    frame
                }
                Err(DetectFailure::Decode(e)) => {
                    self.state.litter.counts.undecodable += 1;
                    return emit(PipelineEvent::Warning(format!(
                        "{}: frame at {} ns: {e}",
                        message.topic, message.log_time
                    )));
                }
                Err(DetectFailure::Detect(e)) => {
                    return emit(PipelineEvent::Warning(format!(
                        "{}: detection at {} ns: {e}",
                        message.topic, message.log_time
                    )))
                }
            },
        };
        let (stamp, width, height, detections) =
            (frame.stamp_secs, frame.width, frame.height, frame.detections.clone());
        let calibration = self
            .setup
            .rov_camera
            .clone()
            .or_else(|| self.state.litter.camera_from_topic.clone())
            .unwrap_or_else(lab_rov_calibration);
        let camera = calibration.scaled_to(width, height);
        let tilt = self.state.litter.tilt_deg.unwrap_or(self.profile.rov_camera.tilt_deg);
        let base_from_optical = self.setup.rov_camera_mount.base_from_optical(tilt);
        let before = self.state.litter.counts.mapped;
        let event = self.state.litter.frame(
            &self.profile.mapping,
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

    fn overhead_frame(&mut self, message: &DecodedMessage, emit: &mut dyn FnMut(PipelineEvent)) {
        let (header, frame) = match decode_frame(message) {
            Ok(x) => x,
            Err(e) => {
                self.state.counts.overhead_undecodable += 1;
                return emit(PipelineEvent::Warning(format!(
                    "{}: frame at {} ns: {e}",
                    message.topic, message.log_time
                )));
            }
        };
        let stamp = header.stamp.to_secs();
        self.state.counts.overhead_frames += 1;
        let segmentation = match self.segmenter.segment(&frame.data, frame.width, frame.height, ChannelOrder::Rgb) {
            Ok(s) => s,
            Err(e) => return emit(PipelineEvent::Warning(format!("{}: {e}", message.topic))),
        };
        let patch = segmentation.largest.filter(|r| r.area_px >= self.profile.segmentation.min_area_px);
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
        let camera = self.state.camera_from_topic.clone().or_else(|| self.setup.overhead_camera.clone());
        let Some(camera) = camera else { return };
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
        let patch_offset = attitude * Vector3::new(0.0, 0.0, self.profile.overhead_fix.patch_height_m);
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
        let half = self.profile.overhead_fix.patch_size_m / 2.0;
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
            let tolerance = self.profile.overhead_fix.area_tolerance.max(1.0);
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
            if distance_m > self.profile.overhead_fix.jump_gate_m && stamp - t < GATE_MEMORY_S {
                self.state.counts.fixes_rejected_jump += 1;
                return emit(PipelineEvent::OverheadFix(fix(FixStatus::Jump { distance_m }, Some((x, y)))));
            }
        }
        self.state.last_accepted_fix = Some((stamp, x, y));
        self.state.counts.fixes_used += 1;
        emit(PipelineEvent::OverheadFix(fix(FixStatus::Used, Some((x, y)))));
        let p = &self.profile.overhead_fix;
        let mut covariance = [0.0; 36];
        covariance[0] = p.std_x_m * p.std_x_m;
        covariance[7] = p.std_y_m * p.std_y_m;
        let measurement = pose_measurement(&self.profile.frames.world, header.stamp, [x, y, 0.0], covariance);
        self.feed(OVERHEAD_FIX_TOPIC, message.log_time_secs(), &measurement, emit);
    }
}

/// Decodes an `Image` or `CompressedImage` message to RGB.
pub(crate) fn decode_frame(message: &DecodedMessage) -> Result<(Header, RgbFrame), String> {
    match normalize_type_name(&message.schema_name).as_str() {
        CompressedImage::TYPE_NAME => CompressedImage::from_value(&message.value)
            .map_err(|e| e.to_string())
            .and_then(|m| m.to_rgb().map(|f| (m.header, f)).map_err(|e| e.to_string())),
        _ => Image::from_value(&message.value)
            .map_err(|e| e.to_string())
            .and_then(|m| m.to_rgb().map(|f| (m.header, f)).map_err(|e| e.to_string())),
    }
}

/// Why an ROV frame has no detections.
enum DetectFailure {
    /// The image did not decode.
    Decode(String),
    /// The detector failed on it.
    Detect(String),
}

/// One ROV frame through the detector, as the replay runs it.
fn detect_frame(
    detector: &Detector,
    params: &DetectionParams,
    message: &DecodedMessage,
) -> Result<FrameDetections, DetectFailure> {
    let (header, image) = decode_frame(message).map_err(DetectFailure::Decode)?;
    let thresholds =
        DetectionThresholds { confidence: params.confidence, iou: params.iou, max_detections: params.max_detections };
    let detections = detector
        .detect(&image.data, image.width, image.height, &thresholds)
        .map_err(|e| DetectFailure::Detect(e.to_string()))?;
    Ok(FrameDetections {
        stamp_secs: header.stamp.to_secs(),
        width: image.width,
        height: image.height,
        detections: Arc::new(detections),
    })
}

/// The detections of every `of`-th frame on `rov_topic`, from the
/// `share`-th (log-time order), made exactly as a replay makes them: one
/// worker's part of [`replay_reusing`]'s cache when detection, the replay's
/// costliest stage, is split across workers. Frames that fail to decode or
/// detect are left out; the replay meets them again and warns. `progress`
/// gets (frames of this share done, frames of this share).
pub fn detect_rov_share(
    recording: &Recording,
    source: &mut dyn ByteSource,
    rov_topic: &str,
    params: &DetectionParams,
    detector: &Detector,
    (share, of): (usize, usize),
    progress: &mut dyn FnMut(usize, usize),
) -> BTreeMap<u64, Arc<FrameDetections>> {
    let of = of.max(1);
    let total = recording
        .channel_by_topic(rov_topic)
        .and_then(|c| c.message_count)
        .map_or(0, |n| (n as usize + of - 1 - share.min(of)) / of);
    let mut decoders = ChannelDecoders::new(recording);
    let mut warnings = Vec::new();
    let mut out = BTreeMap::new();
    let messages = decoders.read(recording, source, MessageFilter::topics([rov_topic]), &mut warnings);
    for (done, message) in messages.skip(share).step_by(of).enumerate() {
        if let Ok(frame) = detect_frame(detector, params, &message) {
            out.insert(message.log_time, Arc::new(frame));
        }
        progress(done + 1, total);
    }
    out
}

/// A `PoseWithCovarianceStamped` in the world frame, the form robot_localization's
/// `poseN` inputs take.
fn pose_measurement(frame: &str, stamp: Time, xyz: [f64; 3], covariance: [f64; 36]) -> Value {
    let mut m = PoseWithCovarianceStamped {
        header: Header { stamp, frame_id: frame.to_string() },
        pose: PoseWithCovariance { covariance, ..Default::default() },
    };
    m.pose.pose.position.x = xyz[0];
    m.pose.pose.position.y = xyz[1];
    m.pose.pose.position.z = xyz[2];
    m.to_value()
}

/// A ground-truth pose from a PoseStamped, PoseWithCovarianceStamped or Odometry.
fn ground_truth_sample(message: &DecodedMessage) -> Option<PoseSample> {
    let (header, pose) = match normalize_type_name(&message.schema_name).as_str() {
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
    pub sensors: Vec<crate::ekf::node::SensorReport>,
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
    pub map_history: Vec<(u64, MapEvent)>,
    /// Every ROV frame's detections by log time, for [`replay_reusing`].
    pub detection_cache: BTreeMap<u64, Arc<FrameDetections>>,
}

/// Replays the whole recording through the pose pipeline. `progress` gets
/// `(log time done, log time total)` in nanoseconds.
pub fn replay_pose(
    recording: &Recording,
    source: &mut dyn ByteSource,
    profile: Profile,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Replay, PipelineError> {
    replay(recording, source, profile, None, progress)
}

/// Replays the whole recording through the whole pipeline: the pose, and
/// with a `detector` the litter detections, tracks and maps.
pub fn replay(
    recording: &Recording,
    source: &mut dyn ByteSource,
    profile: Profile,
    detector: Option<Arc<Detector>>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Replay, PipelineError> {
    replay_reusing(recording, source, profile, detector, BTreeMap::new(), progress)
}

/// [`replay`], reusing the detections of an earlier replay with the same
/// detector and detection thresholds (its [`Replay::detection_cache`]).
pub fn replay_reusing(
    recording: &Recording,
    source: &mut dyn ByteSource,
    profile: Profile,
    detector: Option<Arc<Detector>>,
    detections: BTreeMap<u64, Arc<FrameDetections>>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Replay, PipelineError> {
    let mut engine = ReplayEngine::new(recording, source, profile)?;
    if let Some(detector) = detector {
        engine.set_detector(detector);
        engine.reuse_detections(detections);
    }
    let mut out = Replay {
        trajectory: Vec::new(),
        ground_truth: Vec::new(),
        fixes: Vec::new(),
        depths: Vec::new(),
        counts: ReplayCounts::default(),
        sensors: Vec::new(),
        warnings: engine.setup().warnings.clone(),
        frames: Vec::new(),
        maps: MapEvent { fused: Vec::new(), nearest_rule: Vec::new() },
        litter_counts: LitterCounts::default(),
        segmentations: Vec::new(),
        map_history: Vec::new(),
        detection_cache: BTreeMap::new(),
    };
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
            PipelineEvent::Map(m) => out.map_history.push((log_time, *m)),
        }
    });
    progress(span, span);
    out.counts = engine.counts().clone();
    out.sensors = engine.node().reports().to_vec();
    out.maps = engine.maps();
    out.litter_counts = engine.litter_counts().clone();
    out.detection_cache = engine.detection_cache().clone();
    Ok(out)
}
