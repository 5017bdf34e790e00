//! `rovmap bench`: the native side of the browser benchmark page
//! (`www/bench.html`). Both time the same core calls on the same recording:
//! reading and decoding a frame at a time (`frame_at`), HSV segmentation of
//! the overhead frames, detection on the ROV frames, and the whole replay.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use rovmap_core::pipeline::engine::{replay, ReplayEngine};
use rovmap_core::pipeline::viewer::frame_at;
use rovmap_core::segmentation::{ChannelOrder, HsvBounds, Segmenter, SegmenterOptions};
use rovmap_core::detect::DetectionThresholds;

use crate::litter::load_detector;
use crate::open;

/// Milliseconds per call: median and mean over the samples.
#[derive(Serialize)]
pub struct Timing {
    /// Calls timed.
    pub samples: usize,
    /// Median, milliseconds.
    pub median_ms: f64,
    /// Mean, milliseconds.
    pub mean_ms: f64,
}

fn timing(mut ms: Vec<f64>) -> Timing {
    ms.sort_by(f64::total_cmp);
    let samples = ms.len();
    let median_ms = if samples == 0 { f64::NAN } else { ms[samples / 2] };
    Timing { samples, median_ms, mean_ms: ms.iter().sum::<f64>() / samples.max(1) as f64 }
}

fn time_ms<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let started = Instant::now();
    let out = f();
    (out, started.elapsed().as_secs_f64() * 1e3)
}

/// `rovmap bench REC [--frames N]`: prints one JSON object.
pub fn bench(path: &Path, frames: usize) -> Result<()> {
    let (recording, mut source) = open(path)?;
    let profile = rovmap_core::pipeline::profile::Profile::default();
    let setup = ReplayEngine::new(&recording, &mut source, profile.clone()).with_context(|| format!("`{}`", path.display()))?.setup().clone();
    let span = recording.end_nanos - recording.start_nanos;
    let times: Vec<u64> = (0..frames).map(|i| recording.start_nanos + span * (2 * i as u64 + 1) / (2 * frames as u64)).collect();
    let seg = &profile.segmentation;
    let mut segmenter = Segmenter::new(HsvBounds { h: seg.hue, s: seg.saturation, v: seg.value }, SegmenterOptions { opening_radius_px: seg.opening_radius_px });
    let detector = Arc::new(load_detector(None, None)?);
    let d = &profile.detection;
    let thresholds = DetectionThresholds { confidence: d.confidence, iou: d.iou, max_detections: d.max_detections };

    let (mut read_ms, mut segment_ms, mut detect_ms) = (Vec::new(), Vec::new(), Vec::new());
    let mut overhead_size = (0, 0);
    if let Some(topic) = &setup.roles.overhead_image {
        for &t in &times {
            let (frame, ms) = time_ms(|| frame_at(&recording, &mut source, topic, t));
            let frame = frame?;
            read_ms.push(ms);
            overhead_size = (frame.frame.width, frame.frame.height);
            let (result, ms) = time_ms(|| segmenter.segment(&frame.frame.data, frame.frame.width, frame.frame.height, ChannelOrder::Rgb).map(|_| ()));
            result?;
            segment_ms.push(ms);
        }
    }
    if let Some(topic) = &setup.roles.rov_image {
        for &t in &times {
            let frame = frame_at(&recording, &mut source, topic, t)?;
            let (result, ms) = time_ms(|| detector.detect(&frame.frame.data, frame.frame.width, frame.frame.height, &thresholds).map(|_| ()));
            result?;
            detect_ms.push(ms);
        }
    }
    let (result, replay_ms) = time_ms(|| replay(&recording, &mut source, profile, Some(detector.clone()), &mut |_, _| {}));
    let result = result?;
    let report = serde_json::json!({
        "recording": path.display().to_string(),
        "duration_s": recording.duration_secs(),
        "overhead_frame": [overhead_size.0, overhead_size.1],
        "frame_read_decode": timing(read_ms),
        "segmentation": timing(segment_ms),
        "detection": timing(detect_ms),
        "replay_s": replay_ms / 1e3,
        "replay_x_realtime": recording.duration_secs() / (replay_ms / 1e3),
        "rov_frames": result.litter_counts.frames,
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
