//! A session: one opened recording and everything worked out over it. It
//! owns the byte source, the recording's index, the channel decoders (built
//! once), what the recording says regardless of the profile (read once), the
//! resolved set-up, the detector (loaded and optimised once, shared), the
//! detection cache and the last replay. The page's workers and the CLI are
//! adapters over this: they convert, they do not decide.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::channels::ChannelDecoders;
use super::ekf_replay::{replay_ekf, EkfReplay};
use super::engine::{frame_caches_share, FrameCaches, FrameDetections, FrameStages, SegmentationCache, SegmentedFrame};
use super::error::PipelineError;
use super::export;
use super::formats::parse_ground_truth;
use super::offline::replay_whole;
use super::profile::{MappingMode, Profile, TrajectoryChoice};
use super::replay::Replay;
use super::report::{build_report, mapped_items, ProcessReport};
use super::results_mcap::{write_results_mcap, ResultsMcapInput};
use super::setup::{RecordingStatics, Setup};
use super::view::Timeline;
use super::viewer::{MessageLookup, ViewerFrame};
use crate::detect::{Detection, DetectionThresholds, Detector};
use crate::ekf::config::{EkfConfig, FilterNode};
use crate::evaluation::litter_boxes::litter_boxes_from_metadata;
use crate::evaluation::litter_map::ground_truth_from_metadata;
use crate::evaluation::pose::pose_residuals;
use crate::evaluation::{checkpoint_rmse, Checkpoint, CheckpointRmse, GroundTruthItem};
use crate::msgs::CompressedImage;
use crate::recording::bag::BagMetadata;
use crate::recording::{ByteSource, ChunkCache, PartSpan, Recording, RecordingError};
use crate::segmentation::SegmentationConfig;

/// What a session cannot do.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The recording cannot be opened.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The profile or the recording does not allow it.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// A file the user gave is unreadable.
    #[error("{0}")]
    Input(String),
    /// It needs something not there yet (a replay, a detector, a set-up).
    #[error("{0}")]
    NotReady(&'static str),
}

/// One ROV frame's detections as they pass between sessions over the same
/// recording (the page's workers): log time (ns), stamp (s), width, height, boxes.
pub type SharedFrame = (u64, f64, u32, u32, Vec<Detection>);

/// A replay's overhead segmentations as they pass between sessions over the
/// same recording (the page keeps the last few recordings' across reloads):
/// [`Session::segmentations`], for [`Session::add_segmentations`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SharedSegmentations {
    /// The settings they were made with.
    pub segmentation: SegmentationConfig,
    /// The frames, by log time (ns).
    pub frames: Vec<(u64, SegmentedFrame)>,
}

/// Detections made by [`Session::frame_share`], for [`Session::add_detections`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SharedDetections {
    /// The thresholds they were made with.
    pub detection: DetectionThresholds,
    /// The frames.
    pub frames: Vec<SharedFrame>,
}

/// What [`Session::frame_share`] made of its stretch, for [`Session::add_frames`]:
/// each stage's results, `None` for a stage the replay did not need.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SharedFrames {
    /// The overhead frames' segmentations.
    pub segmentations: Option<SharedSegmentations>,
    /// The ROV frames' detections.
    pub detections: Option<SharedDetections>,
}

/// The frame stages a replay still has to run ([`Session::pending_frame_work`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PendingFrameWork {
    /// Segment the overhead frames.
    pub segment: bool,
    /// Detect litter in the ROV frames.
    pub detect: bool,
}

/// Detections by ROV frame log time, and the thresholds they were made with.
#[derive(Default)]
struct DetectionCache {
    thresholds: Option<DetectionThresholds>,
    frames: BTreeMap<u64, Arc<FrameDetections>>,
}

/// One opened recording and the pipeline over it.
pub struct Session<S> {
    source: S,
    recording: Recording,
    decoders: ChannelDecoders,
    statics: RecordingStatics,
    setup: Option<Arc<Setup>>,
    detector: Option<Arc<Detector>>,
    /// Detections of the last replay, or of shares added since, with their thresholds.
    detections: DetectionCache,
    /// Whether `detections` covers the last replay's every ROV frame.
    detections_complete: bool,
    /// The last replay's overhead segmentations, with the settings they were
    /// made with: a re-run with other filter or mapping settings reuses them.
    segmentations: Option<(SegmentationConfig, SegmentationCache)>,
    /// Whether `segmentations` covers every overhead frame (a replay's, not
    /// only shares).
    segmentations_complete: bool,
    replay: Option<Replay>,
    /// Chunks inflated for [`frame`](Self::frame): scrubbing and playback
    /// inflate each chunk once, not once a frame.
    frame_chunks: ChunkCache,
}

/// How many bytes of inflated chunks a session keeps for its frames.
pub const FRAME_CHUNK_CACHE_BYTES: usize = 32 << 20;

impl<S: ByteSource> Session<S> {
    /// Opens a recording: its summary (or a scan, `progress(done, total)` in
    /// bytes), its decoders, its static transforms and calibrations.
    pub fn open(source: S, progress: &mut dyn FnMut(u64, u64)) -> Result<Session<S>, SessionError> {
        let whole = [PartSpan { offset: 0, len: source.size() }];
        Session::open_parts(source, &whole, progress)
    }

    /// [`open`](Self::open) for a recording split across files (a `ros2 bag
    /// record` folder), served one after the other at `parts`.
    pub fn open_parts(
        mut source: S,
        parts: &[PartSpan],
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Session<S>, SessionError> {
        let recording = Recording::open_parts(&mut source, parts, progress)?;
        let mut decoders = ChannelDecoders::new(&recording);
        let statics = RecordingStatics::read(&recording, &mut source, &mut decoders);
        Ok(Session {
            source,
            recording,
            decoders,
            statics,
            setup: None,
            detector: None,
            detections: DetectionCache::default(),
            detections_complete: false,
            segmentations: None,
            segmentations_complete: false,
            replay: None,
            frame_chunks: ChunkCache::new(FRAME_CHUNK_CACHE_BYTES),
        })
    }

    /// Checks the recording against its bag folder's `metadata.yaml`: where
    /// the counts differ is added to the recording's warnings.
    pub fn check_bag_metadata(&mut self, metadata: &BagMetadata) {
        let differences = metadata.count_differences(&self.recording);
        self.recording.warnings.extend(differences);
    }

    /// Changes the per-message decode limit
    /// ([`Recording::max_decoded_message_bytes`]): the decoders are rebuilt and
    /// the statics read again; a profile set before must be set again.
    pub fn set_max_decoded_message_bytes(&mut self, bytes: u64) {
        self.recording.max_decoded_message_bytes = bytes;
        self.decoders = ChannelDecoders::new(&self.recording);
        self.statics = RecordingStatics::read(&self.recording, &mut self.source, &mut self.decoders);
        self.setup = None;
        self.segmentations = None;
        self.replay = None;
    }

    /// The recording.
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    /// The byte source (for reads the session does not make itself).
    pub fn source_mut(&mut self) -> &mut S {
        &mut self.source
    }

    /// The recording and its byte source together, for reads the session
    /// does not make itself (a conversion, a dump, a check of every chunk).
    pub fn recording_and_source(&mut self) -> (&Recording, &mut S) {
        (&self.recording, &mut self.source)
    }

    /// Resolves `profile` against the recording (nothing is read again) and
    /// uses it from now on.
    pub fn set_profile(&mut self, profile: Profile) -> Result<&Setup, SessionError> {
        let setup = Arc::new(Setup::resolve(profile, &self.recording, &self.statics)?);
        Ok(self.setup.insert(setup))
    }

    /// Sets keys of the profile in use (dotted paths such as
    /// `segmentation.hue` or `topics.imu`, JSON values; `null` clears an
    /// optional key: [`Profile::with_key`]) and uses the result, as
    /// [`set_profile`](Self::set_profile) does. Nothing changes when a key
    /// is wrong; the error names it.
    pub fn edit_profile(&mut self, edits: &[(String, serde_json::Value)]) -> Result<&Setup, SessionError> {
        let mut profile = self.setup()?.profile.clone();
        for (key, value) in edits {
            profile = profile.with_key(key, value.clone()).map_err(|e| SessionError::Input(e.to_string()))?;
        }
        self.set_profile(profile)
    }

    /// The set-up in use.
    pub fn setup(&self) -> Result<&Setup, SessionError> {
        self.setup.as_deref().ok_or(SessionError::NotReady("no profile is set"))
    }

    /// Uses this detector for the litter stage (`None`: no litter stage).
    /// The last replay and every detection are dropped.
    pub fn set_detector(&mut self, detector: Option<Arc<Detector>>) {
        self.detector = detector;
        self.detections = DetectionCache::default();
        self.detections_complete = false;
        self.replay = None;
    }

    /// The detector in use.
    pub fn detector(&self) -> Option<&Arc<Detector>> {
        self.detector.as_ref()
    }

    /// The detector's class names (none without a detector).
    pub fn class_names(&self) -> &[String] {
        self.detector.as_ref().map_or(&[], |d| d.class_names())
    }

    /// Whether the next [`process`](Self::process) reuses the last replay's
    /// detections whole (same detector, same thresholds): then splitting
    /// detection gains nothing.
    pub fn detections_reusable(&self) -> bool {
        let thresholds = self.setup.as_ref().map(|s| s.profile.detection);
        self.detections_complete && self.detections.thresholds.is_some() && self.detections.thresholds == thresholds
    }

    /// The frame stages the next [`process`](Self::process) still has to
    /// run: segmentation unless a whole replay's (or its shares') are kept
    /// with the profile's settings, detection (with a detector and an ROV
    /// camera) unless [`detections_reusable`](Self::detections_reusable).
    /// A caller splits only this work across sessions.
    pub fn pending_frame_work(&self) -> PendingFrameWork {
        let Some(setup) = self.setup.as_deref() else { return PendingFrameWork::default() };
        let segmented = self
            .segmentations
            .as_ref()
            .is_some_and(|(made_with, _)| self.segmentations_complete && *made_with == setup.profile.segmentation);
        PendingFrameWork {
            segment: setup.roles.overhead_image.is_some() && !segmented,
            detect: self.detector.is_some() && setup.roles.rov_image.is_some() && !self.detections_reusable(),
        }
    }

    /// The `share`-th of `of` stretches of the recording through the frame
    /// stages `work` names (the replaying session's
    /// [`pending_frame_work`](Self::pending_frame_work)), exactly as the
    /// replay runs them, for [`add_frames`](Self::add_frames) in the session
    /// that replays (the page's workers split a replay so). A stage not asked
    /// for is `None`. `progress(done, total)` counts this share's frames.
    pub fn frame_share(
        &mut self,
        (share, of): (usize, usize),
        work: PendingFrameWork,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<SharedFrames, SessionError> {
        let setup = self.setup.clone().ok_or(SessionError::NotReady("no profile is set"))?;
        if work.detect && self.detector.is_none() {
            return Err(SessionError::NotReady("no detector is loaded"));
        }
        let detector = self.detector.clone().filter(|_| work.detect);
        let stages = FrameStages { segment: work.segment, detector: detector.as_deref() };
        let caches = frame_caches_share(
            &self.recording,
            &mut self.source,
            &mut self.decoders,
            &setup,
            stages,
            (share, of),
            progress,
        );
        let detections = work.detect.then(|| SharedDetections {
            detection: setup.profile.detection,
            frames: caches
                .detections
                .into_iter()
                .map(|(t, f)| (t, f.stamp_secs, f.width, f.height, f.detections.as_ref().clone()))
                .collect(),
        });
        let segmentations = work.segment.then(|| SharedSegmentations {
            segmentation: setup.profile.segmentation.clone(),
            frames: caches.segmentations.into_iter().collect(),
        });
        Ok(SharedFrames { segmentations, detections })
    }

    /// Marks the detections added since the last replay as every ROV frame's
    /// (the shares of a whole earlier split replay, kept by the page): the
    /// next replay then needs no detection ([`pending_frame_work`](Self::pending_frame_work)).
    pub fn detections_are_whole(&mut self) {
        self.detections_complete = self.detections.thresholds.is_some();
    }

    /// Keeps what [`frame_share`](Self::frame_share) made (here or in a
    /// session over the same recording with the same detector) for the next
    /// replay, which uses each stage's while its settings are the profile's.
    pub fn add_frames(&mut self, shared: SharedFrames) {
        if let Some(detections) = shared.detections {
            self.add_detections(detections);
        }
        if let Some(segmentations) = shared.segmentations {
            self.merge_segmentations(segmentations);
            self.segmentations_complete = false;
        }
    }

    /// Keeps frame results made by [`frame_caches_share`] (on other threads,
    /// over the same recording, with this session's set-up and detector) for
    /// the next replay.
    pub fn add_frame_caches(&mut self, caches: FrameCaches) -> Result<(), SessionError> {
        let setup = self.setup.clone().ok_or(SessionError::NotReady("no profile is set"))?;
        let thresholds = setup.profile.detection;
        if self.detections.thresholds != Some(thresholds) {
            self.detections = DetectionCache { thresholds: Some(thresholds), frames: BTreeMap::new() };
        }
        self.detections_complete = false;
        self.detections.frames.extend(caches.detections);
        self.segmentations_complete = false;
        self.merge_segmentations(SharedSegmentations {
            segmentation: setup.profile.segmentation.clone(),
            frames: caches.segmentations.into_iter().collect(),
        });
        Ok(())
    }

    /// Keeps detections made by [`frame_share`](Self::frame_share) (here or
    /// in a session with the same detector) for the next replay, which uses
    /// them while its thresholds are theirs.
    pub fn add_detections(&mut self, shared: SharedDetections) {
        if self.detections.thresholds != Some(shared.detection) {
            self.detections = DetectionCache { thresholds: Some(shared.detection), frames: BTreeMap::new() };
        }
        self.detections_complete = false;
        self.detections.frames.extend(shared.frames.into_iter().map(|(t, stamp_secs, width, height, detections)| {
            (t, Arc::new(FrameDetections { stamp_secs, width, height, detections: Arc::new(detections) }))
        }));
    }

    /// The last replay's overhead segmentations (`None` before one), to hand
    /// to a later session over the same recording.
    pub fn segmentations(&self) -> Option<SharedSegmentations> {
        let (segmentation, frames) = self.segmentations.as_ref()?;
        Some(SharedSegmentations {
            segmentation: segmentation.clone(),
            frames: frames.iter().map(|(&t, &f)| (t, f)).collect(),
        })
    }

    /// Keeps a replay's segmentations made by a session over the same
    /// recording ([`segmentations`](Self::segmentations)) for the next
    /// replay, which uses them while its segmentation settings are theirs.
    /// With the same settings as this session's own, the frames it lacks are
    /// added.
    pub fn add_segmentations(&mut self, shared: SharedSegmentations) {
        self.merge_segmentations(shared);
        // A replay's: every overhead frame.
        self.segmentations_complete = true;
    }

    fn merge_segmentations(&mut self, shared: SharedSegmentations) {
        if self.segmentations.as_ref().is_some_and(|(made_with, _)| *made_with != shared.segmentation) {
            self.segmentations = None;
        }
        let (_, frames) = self.segmentations.get_or_insert_with(|| (shared.segmentation, SegmentationCache::new()));
        for (t, frame) in shared.frames {
            frames.entry(t).or_insert(frame);
        }
    }

    /// Replays the whole recording with the set-up (pose, and with a detector
    /// the litter stage), reusing detections made with the same thresholds.
    /// `progress(done, total)` in log-time nanoseconds.
    pub fn process(&mut self, progress: &mut dyn FnMut(u64, u64)) -> Result<&Replay, SessionError> {
        let setup = self.setup.clone().ok_or(SessionError::NotReady("no profile is set"))?;
        let thresholds = setup.profile.detection;
        let detections = match self.detections.thresholds == Some(thresholds) {
            true => std::mem::take(&mut self.detections.frames),
            false => BTreeMap::new(),
        };
        let segmentation = setup.profile.segmentation.clone();
        let segmentations = match self.segmentations.take() {
            Some((made_with, cache)) if made_with == segmentation => cache,
            _ => SegmentationCache::new(),
        };
        let reuse = FrameCaches { detections, segmentations };
        let mut replay = replay_whole(
            &self.recording,
            &mut self.source,
            &self.decoders,
            setup,
            self.detector.clone(),
            reuse,
            progress,
        );
        self.segmentations = Some((segmentation, std::mem::take(&mut replay.segmentation_cache)));
        self.segmentations_complete = true;
        if self.detector.is_some() {
            self.detections =
                DetectionCache { thresholds: Some(thresholds), frames: std::mem::take(&mut replay.detection_cache) };
            self.detections_complete = true;
        }
        Ok(self.replay.insert(replay))
    }

    /// The last replay.
    pub fn replay(&self) -> Result<&Replay, SessionError> {
        self.replay.as_ref().ok_or(SessionError::NotReady("nothing replayed yet"))
    }

    /// What a viewer draws of the last replay.
    pub fn timeline(&self) -> Result<Timeline, SessionError> {
        Ok(Timeline::of_replay(self.replay()?, &self.recording, self.class_names()))
    }

    /// Whether the recording is rovmap's simulator's (it has the
    /// simulator's metadata record): the bundled detector was trained on
    /// such frames only.
    pub fn is_simulated(&self) -> bool {
        self.recording.metadata.iter().any(|m| m.name == crate::recording::SIMULATOR_METADATA)
    }

    /// The litter ground truth stored in the recording's metadata, if any.
    pub fn recorded_truth(&self) -> Option<Vec<GroundTruthItem>> {
        ground_truth_from_metadata(&self.recording.metadata).ok()
    }

    /// The report `rovmap process` writes for the last replay, against
    /// `truth` (JSON or CSV text; `None`: the recording's own).
    pub fn report(&self, truth: Option<&str>) -> Result<ProcessReport, SessionError> {
        self.replay()?;
        let truth = match truth {
            Some(text) => {
                Some(parse_ground_truth(text).map_err(|e| SessionError::Input(format!("ground truth: {e}")))?)
            }
            None => None,
        };
        self.report_or_recorded(truth)
    }

    /// [`report`](Self::report) against ground truth already parsed (`None`:
    /// the recording's own).
    pub fn report_or_recorded(&self, truth: Option<Vec<GroundTruthItem>>) -> Result<ProcessReport, SessionError> {
        let truth = truth.or_else(|| self.recorded_truth());
        self.report_against(truth.as_deref())
    }

    /// [`report`](Self::report) against ground truth already parsed.
    pub fn report_against(&self, truth: Option<&[GroundTruthItem]>) -> Result<ProcessReport, SessionError> {
        let boxes = litter_boxes_from_metadata(&self.recording.metadata);
        let (replay, setup) = (self.replay()?, self.setup()?);
        Ok(build_report(replay, &setup.profile, self.class_names(), truth, boxes.as_deref()))
    }

    /// The last replay's results as an MCAP file for Foxglove or Lichtblick
    /// (see [`results_mcap`](super::results_mcap)), with `report`'s labels
    /// and figures; with `with_source`, the recording's own messages too.
    pub fn write_results_mcap<W: std::io::Write + std::io::Seek>(
        &mut self,
        out: W,
        report: &ProcessReport,
        with_source: bool,
    ) -> Result<W, SessionError> {
        let replay =
            self.replay.as_ref().ok_or(SessionError::NotReady("no replay yet: process the recording first"))?;
        let setup = self.setup.as_ref().ok_or(SessionError::NotReady("no set-up yet"))?;
        let class_names = self.detector.as_ref().map(|d| d.class_names().to_vec()).unwrap_or_default();
        let input = ResultsMcapInput { replay, report, setup, class_names: &class_names };
        let source = with_source.then_some((&self.recording, &mut self.source as &mut dyn ByteSource));
        write_results_mcap(out, &input, source).map_err(|e| SessionError::Input(e.to_string()))
    }

    /// The last replay's trajectory against ROV check points.
    pub fn checkpoint_rmse(&self, points: &[Checkpoint]) -> Result<CheckpointRmse, SessionError> {
        Ok(checkpoint_rmse(&self.replay()?.trajectory, points))
    }

    /// The last replay's trajectory as TUM text: the filtered one, or the smoothed.
    pub fn trajectory_tum(&self, trajectory: TrajectoryChoice) -> Result<String, SessionError> {
        let replay = self.replay()?;
        Ok(export::tum(match trajectory {
            TrajectoryChoice::Filtered => &replay.trajectory,
            TrajectoryChoice::Smoothed => &replay.smoothed,
        }))
    }

    /// The last replay's filtered or smoothed trajectory minus its ground
    /// truth at each ground-truth sample it covers, `[stamp, x, y, z, yaw]`
    /// ([`pose_residuals`]: what the report's pose RMSE averages, before
    /// its settling time); empty without ground truth.
    pub fn pose_residuals(&self, trajectory: TrajectoryChoice) -> Result<Vec<[f64; 5]>, SessionError> {
        let replay = self.replay()?;
        let estimate = match trajectory {
            TrajectoryChoice::Filtered => &replay.trajectory,
            TrajectoryChoice::Smoothed => &replay.smoothed,
        };
        Ok(pose_residuals(estimate, &replay.ground_truth))
    }

    /// The last replay's map (the profile's mode), its items as the report
    /// states them.
    fn chosen_map(&self) -> Result<Vec<crate::evaluation::MappedItem>, SessionError> {
        let replay = self.replay()?;
        let objects = match self.setup()?.profile.mapping.mode {
            MappingMode::Fused => &replay.final_map.objects,
            MappingMode::NearestRule => &replay.maps.nearest_rule,
        };
        Ok(mapped_items(objects, self.class_names()))
    }

    /// The last replay's map (the profile's mode) as CSV (`formats::map_csv`).
    pub fn map_csv(&self) -> Result<String, SessionError> {
        Ok(super::formats::map_csv(&self.chosen_map()?, &self.setup()?.profile.frames.world))
    }

    /// The last replay's map (the profile's mode) as JSON (`formats::map_json`).
    pub fn map_json(&self) -> Result<String, SessionError> {
        Ok(super::formats::map_json(&self.chosen_map()?, &self.setup()?.profile.frames.world))
    }

    /// The segmentation settings the next replay uses: the profile's
    /// `[segmentation]`, the defaults before a profile is set.
    pub fn segmentation_settings(&self) -> SegmentationConfig {
        self.setup.as_ref().map_or_else(SegmentationConfig::default, |s| s.profile.segmentation.clone())
    }

    /// The image on `topic` at `log_time` (ns): the last one logged at or before it.
    pub fn frame(&mut self, topic: &str, log_time: u64) -> Result<ViewerFrame, SessionError> {
        Ok(self.lookup().frame(topic, log_time)?)
    }

    /// The compressed image (undecoded) [`frame`](Self::frame) would decode.
    pub fn compressed_image(&mut self, topic: &str, log_time: u64) -> Result<CompressedImage, SessionError> {
        Ok(self.lookup().compressed_image(topic, log_time)?)
    }

    /// The recording for lookups by log time, with the viewer's chunk cache.
    fn lookup(&mut self) -> MessageLookup<'_> {
        MessageLookup {
            recording: &self.recording,
            source: &mut self.source,
            decoders: &mut self.decoders,
            cache: Some(&mut self.frame_chunks),
        }
    }

    /// Where the overhead frame's pixel meets the plane `z = plane_z`
    /// (default: the labelling plane), `[x, y]` metres.
    pub fn floor_from_overhead_pixel(
        &self,
        u: f64,
        v: f64,
        size: (u32, u32),
        plane_z: Option<f64>,
    ) -> Option<[f64; 2]> {
        let setup = self.setup.as_ref()?;
        setup.floor_from_overhead_pixel(u, v, size.0, size.1, plane_z.unwrap_or_else(|| setup.label_plane_z()))
    }

    /// Where the world point appears in the overhead frame (default `z`: the
    /// labelling plane), `[u, v]`.
    pub fn overhead_pixel_from_floor(&self, x: f64, y: f64, z: Option<f64>, size: (u32, u32)) -> Option<[f64; 2]> {
        let setup = self.setup.as_ref()?;
        setup.overhead_pixel_from_floor(x, y, z.unwrap_or_else(|| setup.label_plane_z()), size.0, size.1)
    }

    /// robot_localization's filter alone over the recording: its
    /// configuration as a ROS 2 parameter file or a roslaunch file (without
    /// includes: those are named as not read), `node` of it started as given.
    pub fn run_ekf(&mut self, parameters: &str, node: &FilterNode) -> Result<EkfReplay, SessionError> {
        let config = EkfConfig::from_text(parameters, "robot_localization parameters", node, &mut |_| None)
            .map_err(|e| SessionError::Input(format!("robot_localization parameters: {e}")))?;
        self.run_ekf_config(config, &mut |_, _| {})
    }

    /// robot_localization's filter alone over the recording with a
    /// configuration already read (its includes and launch transforms
    /// resolved by the caller); `progress(done, total)` as it filters.
    pub fn run_ekf_config(
        &mut self,
        config: EkfConfig,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<EkfReplay, SessionError> {
        Ok(replay_ekf(&self.recording, &mut self.source, config, progress)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::MemorySource;
    use crate::segmentation::{Region, Segmentation};

    /// A session over the bundled demo recording, no profile set.
    fn demo() -> Session<MemorySource<Vec<u8>>> {
        let bytes = std::fs::read(rovmap_test_support::fixture("demo.mcap")).expect("fixtures/demo.mcap");
        Session::open(MemorySource(bytes), &mut |_, _| {}).expect("opens")
    }

    /// [`demo`] replayed with the default profile.
    fn replayed_demo() -> Session<MemorySource<Vec<u8>>> {
        let mut session = demo();
        session.set_profile(Profile::default()).expect("the default profile");
        session.process(&mut |_, _| {}).expect("replays");
        session
    }

    /// The overhead frame at `secs` into the demo, previewed with the
    /// session's segmentation settings, against what the session's replay
    /// took from the same frame.
    fn preview_and_replay(
        session: &mut Session<MemorySource<Vec<u8>>>,
        secs: f64,
    ) -> (Option<Region>, Option<Region>, Segmentation) {
        let topic = session.setup().expect("set up").roles.overhead_image.clone().expect("an overhead topic");
        let log_time = session.recording().start_nanos + (secs * 1e9) as u64;
        let frame = session.frame(&topic, log_time).expect("a frame");
        let preview = session
            .segmentation_settings()
            .preview(&frame.frame.data, frame.frame.width, frame.frame.height, None)
            .expect("segments");
        let replayed =
            session.replay().expect("replayed").segmentations.iter().find(|s| s.stamp_secs == frame.stamp_secs);
        (preview.patch, replayed.expect("the replay segmented that frame").patch, preview.segmentation)
    }

    #[test]
    fn a_profile_is_edited_by_key_in_the_session() {
        let mut session = demo();
        assert!(session.edit_profile(&[]).is_err(), "no profile to edit yet");
        session.set_profile(Profile::default()).expect("the default profile");
        let edits = [
            ("segmentation.hue".to_string(), serde_json::json!([10, 40])),
            ("segmentation.min_area_px".to_string(), serde_json::json!(99)),
            ("topics.imu".to_string(), serde_json::Value::Null),
        ];
        let setup = session.edit_profile(&edits).expect("edited");
        assert_eq!((setup.profile.segmentation.hue, setup.profile.segmentation.min_area_px), ([10, 40], 99));
        assert_eq!(session.segmentation_settings().min_area_px, 99, "the next replay's settings");
        // A wrong key changes nothing, and is named.
        let wrong = [
            ("segmentation.hue".to_string(), serde_json::json!([1, 2])),
            ("segmentation.hew".to_string(), serde_json::json!(1)),
        ];
        let e = session.edit_profile(&wrong).unwrap_err().to_string();
        assert!(e.contains("segmentation.hew"), "{e}");
        assert_eq!(session.setup().expect("set up").profile.segmentation.hue, [10, 40]);
    }

    #[test]
    fn the_residuals_are_what_the_pose_rmse_averages() {
        let session = replayed_demo();
        let report = session.report(None).expect("a report");
        let replay = session.replay().expect("replayed");
        for (choice, trajectory, rmse) in [
            (TrajectoryChoice::Filtered, &replay.trajectory, report.pose_rmse.expect("pose RMSE")),
            (TrajectoryChoice::Smoothed, &replay.smoothed, report.smoothed_pose_rmse.expect("smoothed RMSE")),
        ] {
            let residuals = session.pose_residuals(choice).expect("residuals");
            assert!(!residuals.is_empty() && residuals.len() <= replay.ground_truth.len());
            let settled = trajectory[0].stamp_secs + super::super::report::POSE_SETTLE_SECS;
            let kept: Vec<_> = residuals.iter().filter(|r| r[0] >= settled).collect();
            assert_eq!(kept.len(), rmse.samples);
            let rms = |k: usize| (kept.iter().map(|r| r[k] * r[k]).sum::<f64>() / kept.len() as f64).sqrt();
            for (k, want) in [(1, rmse.x_m), (2, rmse.y_m), (3, rmse.z_m), (4, rmse.yaw_rad)] {
                assert!((rms(k) - want).abs() <= 1e-12 * want.max(1.0), "{choice:?} axis {k}: {} vs {want}", rms(k));
            }
        }
    }

    #[test]
    fn the_preview_takes_the_patch_the_replay_takes_min_area_included() {
        let mut session = replayed_demo();
        let (preview, replayed, found) = preview_and_replay(&mut session, 30.0);
        let patch = preview.expect("a patch at 30 s");
        assert_eq!(Some(patch), replayed);
        assert_eq!(found.largest, Some(patch));

        // One pixel more than that patch: neither takes it, though the
        // segmenter still finds the region.
        let mut strict = Profile::default();
        strict.segmentation.min_area_px = patch.area_px + 1;
        session.set_profile(strict).expect("the strict profile");
        assert_eq!(session.segmentation_settings().min_area_px, patch.area_px + 1);
        session.process(&mut |_, _| {}).expect("replays");
        let (preview, replayed, found) = preview_and_replay(&mut session, 30.0);
        assert_eq!((preview, replayed), (None, None));
        assert_eq!(found.largest, Some(patch));
    }
}
