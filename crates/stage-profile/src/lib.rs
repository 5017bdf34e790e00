//! Where a whole replay's time goes, stage by stage, on one thread: each
//! stage run on its own over the whole recording with the core's own
//! functions (the replay interleaves them). One profile for `rovmap-bench
//! stages` (natively, `std::time::Instant`) and the benchmark page (in wasm,
//! the worker's clock): the caller gives the clock, so the two measure the
//! same calls.

use std::sync::Arc;

use serde::Serialize;

use rovmap_core::detect::Detector;
use rovmap_core::msgs::{CompressedImage, RosMessage};
use rovmap_core::pipeline::engine::{frame_caches_share, FrameCaches, FrameStages};
use rovmap_core::pipeline::offline::replay_whole;
use rovmap_core::pipeline::report::build_report;
use rovmap_core::pipeline::setup::Setup;
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::{ByteSource, MessageFilter, Recording, RecordingError};
use rovmap_core::segmentation::{ChannelOrder, Segmenter};

/// Seconds spent in each stage of a whole replay.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct ReplayStages {
    /// Chunks read and inflated.
    pub read: f64,
    /// Every message decoded (CDR or ROS 1), beyond reading it.
    pub cdr_decode: f64,
    /// Every overhead frame decoded to pixels.
    pub overhead_decode: f64,
    /// Every overhead frame segmented.
    pub segmentation: f64,
    /// Every ROV frame decoded to pixels.
    pub rov_decode: f64,
    /// Every ROV frame through the detector (letterbox, forward pass, NMS).
    pub detection: f64,
    /// What the yaw-offset survey pass adds to the replay.
    pub survey: f64,
    /// A replay from the frames' caches without detections, the yaw offset
    /// given: its reads and decodes, fixes, EKF, smoother.
    pub pose: f64,
    /// What detections add to it: tracks, live maps, the final map's
    /// triangulation.
    pub tracking_mapping: f64,
    /// The report.
    pub report: f64,
}

/// Times each stage of replaying `recording` with `setup` and `detector`
/// (`yaw_offset_deg`: the offset the whole replay applied, given to the
/// replays that skip the survey). `clock()` is a monotonic time in
/// milliseconds.
pub fn replay_stages(
    recording: &Recording,
    source: &mut dyn ByteSource,
    setup: &Setup,
    detector: &Arc<Detector>,
    yaw_offset_deg: f64,
    clock: &dyn Fn() -> f64,
) -> Result<ReplayStages, RecordingError> {
    let time = |f: &mut dyn FnMut()| {
        let started = clock();
        f();
        clock() - started
    };
    let mut read = Ok((0, 0));
    let read_ms = time(&mut || read = recording.read_all(source));
    read?;
    let mut warnings = Vec::new();
    let read_decode_ms = time(&mut || {
        ChannelDecoders::new(recording).read(recording, source, MessageFilter::default(), &mut warnings).for_each(drop)
    });
    // Every frame decoded and run through its stage, each part timed.
    let mut segmenter = Segmenter::from_config(&setup.profile.segmentation);
    let (mut overhead_decode, mut segmentation, mut rov_decode, mut detection) = (0.0, 0.0, 0.0, 0.0);
    let topics = [setup.roles.overhead_image.clone(), setup.roles.rov_image.clone()];
    let filter = MessageFilter { topics: Some(topics.iter().flatten().cloned().collect()), ..Default::default() };
    for message in ChannelDecoders::new(recording).read(recording, source, filter, &mut warnings) {
        let Ok(image) = CompressedImage::from_value(&message.value) else { continue };
        let mut frame = None;
        let decode_ms = time(&mut || frame = image.to_rgb().ok());
        let Some(frame) = frame else { continue };
        if Some(&message.topic) == topics[0].as_ref() {
            overhead_decode += decode_ms;
            segmentation +=
                time(&mut || drop(segmenter.segment(&frame.data, frame.width, frame.height, ChannelOrder::Rgb)));
        } else {
            rov_decode += decode_ms;
            let thresholds = &setup.profile.detection;
            detection += time(&mut || drop(detector.detect(&frame.data, frame.width, frame.height, thresholds)));
        }
    }
    // The replay from the frames' caches: with the survey, without it (the
    // offset given), and without detections (the pose stages alone).
    let stages = FrameStages { segment: true, detector: Some(detector) };
    let caches = frame_caches_share(
        recording,
        source,
        &mut ChannelDecoders::new(recording),
        setup,
        stages,
        (0, 1),
        &mut |_, _| {},
    );
    let decoders = ChannelDecoders::new(recording);
    let mut replay_ms = |setup: Setup, with_detector: bool, caches: FrameCaches| {
        let (setup, detector) = (Arc::new(setup), with_detector.then(|| detector.clone()));
        let (mut caches, mut replay) = (Some(caches), None);
        let ms = time(&mut || {
            let caches = caches.take().unwrap_or_default();
            let replayed =
                replay_whole(recording, source, &decoders, setup.clone(), detector.clone(), caches, &mut |_, _| {});
            replay = Some(replayed);
        });
        (replay.expect("replayed"), ms)
    };
    let (_, surveyed_ms) = replay_ms(setup.clone(), true, caches.clone());
    let mut given = setup.clone();
    given.profile.imu.yaw_offset_deg = Some(yaw_offset_deg);
    let (replay, litter_ms) = replay_ms(given.clone(), true, caches.clone());
    let (_, pose_ms) = replay_ms(given, false, FrameCaches { detections: Default::default(), ..caches });
    let class_names = detector.class_names().to_vec();
    let report_ms = time(&mut || drop(build_report(&replay, &setup.profile, &class_names, None, None)));
    // Stages measured as the difference of two totals can come out a little
    // below zero when they cost next to nothing: none costs less than nothing.
    let secs = |ms: f64| ms.max(0.0) / 1e3;
    Ok(ReplayStages {
        read: secs(read_ms),
        cdr_decode: secs(read_decode_ms - read_ms),
        overhead_decode: secs(overhead_decode),
        segmentation: secs(segmentation),
        rov_decode: secs(rov_decode),
        detection: secs(detection),
        survey: secs(surveyed_ms - litter_ms),
        pose: secs(pose_ms),
        tracking_mapping: secs(litter_ms - pose_ms),
        report: secs(report_ms),
    })
}
