//! `rovmap-bench stages`: the native side of the benchmark harness (`bench/run.mjs`)
//! and of the browser benchmark page (`www/bench.html`). Both time the same
//! core calls on the same recordings: reading and decoding a frame at a time
//! (`frame_at`), JPEG decoding alone, HSV segmentation of the overhead frames
//! (and of a 1920x1080 one), detection on the ROV frames, tract's forward
//! pass alone, opening and fully reading a large recording, and the replay.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use rovmap_core::msgs::{Image, RosMessage};
use rovmap_core::pipeline::offline::replay;
use rovmap_core::pipeline::setup::Setup;
use rovmap_core::pipeline::viewer::MessageLookup;
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::MessageFilter;
use rovmap_core::segmentation::{ChannelOrder, Segmenter};

use rovmap_stage_profile::replay_stages;

use crate::{load_detector, open};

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

pub fn timing(mut ms: Vec<f64>) -> Timing {
    ms.sort_by(f64::total_cmp);
    let samples = ms.len();
    let median_ms = if samples == 0 { f64::NAN } else { ms[samples / 2] };
    Timing { samples, median_ms, mean_ms: ms.iter().sum::<f64>() / samples.max(1) as f64 }
}

pub fn time_ms<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let started = Instant::now();
    let out = f();
    (out, started.elapsed().as_secs_f64() * 1e3)
}

/// The fixed detector input every runtime of the harness is timed on
/// (`x[i] = (i mod 255) / 255`, NCHW): `bench/peers.py` and `www/bench.js`
/// build the same tensor.
fn harness_input(len: usize) -> Vec<f32> {
    (0..len).map(|i| (i % 255) as f32 / 255.0).collect()
}

/// `rovmap-bench stages REC [--frames N] [--large L] [--model M]... [--inputs DIR]`:
/// prints one JSON object.
pub fn bench(
    path: &Path,
    frames: usize,
    large: Option<&Path>,
    models: &[std::path::PathBuf],
    inputs: Option<&Path>,
) -> Result<()> {
    let (recording, mut source) = open(path)?;
    let profile = rovmap_core::pipeline::profile::Profile::default();
    let setup =
        Setup::read(&recording, &mut source, profile.clone()).with_context(|| format!("`{}`", path.display()))?;
    let decoders = &mut ChannelDecoders::new(&recording);
    let span = recording.end_nanos - recording.start_nanos;
    let times: Vec<u64> =
        (0..frames).map(|i| recording.start_nanos + span * (2 * i as u64 + 1) / (2 * frames as u64)).collect();
    let seg = &profile.segmentation;
    let mut segmenter = Segmenter::from_config(seg);
    let detector = Arc::new(load_detector(None, None)?);
    let thresholds = profile.detection;

    let (mut read_ms, mut decode_ms, mut segment_ms, mut detect_ms) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // The peer for the decoder choice: zune-jpeg (the `image` crate's).
    let (mut zune_ms, mut zune_differing, mut samples) = (Vec::new(), 0usize, 0usize);
    let mut overhead_size = (0, 0);
    let mut lookup = MessageLookup { recording: &recording, source: &mut source, decoders, cache: None };
    if let Some(topic) = &setup.roles.overhead_image {
        for &t in &times {
            let (frame, ms) = time_ms(|| lookup.frame(topic, t));
            let frame = frame?;
            read_ms.push(ms);
            if let Ok(jpeg) = lookup.compressed_image(topic, t) {
                let (decoded, ms) = time_ms(|| jpeg.to_rgb());
                let decoded = decoded?;
                decode_ms.push(ms);
                let (zune, ms) = time_ms(|| {
                    image::load_from_memory_with_format(&jpeg.data, image::ImageFormat::Jpeg).map(|i| i.to_rgb8())
                });
                zune_ms.push(ms);
                let zune = zune?;
                zune_differing += zune.as_raw().iter().zip(&decoded.data).filter(|(a, b)| a != b).count();
                samples += decoded.data.len();
            }
            overhead_size = (frame.frame.width, frame.frame.height);
            let (result, ms) = time_ms(|| {
                segmenter
                    .segment(&frame.frame.data, frame.frame.width, frame.frame.height, ChannelOrder::Rgb)
                    .map(|_| ())
            });
            result?;
            segment_ms.push(ms);
        }
    }
    if let Some(topic) = &setup.roles.rov_image {
        for &t in &times {
            let frame = lookup.frame(topic, t)?;
            let (result, ms) = time_ms(|| {
                detector.detect(&frame.frame.data, frame.frame.width, frame.frame.height, &thresholds).map(|_| ())
            });
            result?;
            detect_ms.push(ms);
        }
    }
    let mut forward = Vec::new();
    for model in models {
        let detector = load_detector(Some(model), None)?;
        let (w, h) = detector.input_size();
        let input = harness_input(3 * w as usize * h as usize);
        detector.run_raw(&input)?; // warm-up
        let ms = (0..frames).map(|_| time_ms(|| detector.run_raw(&input).map(|_| ())).1).collect();
        forward
            .push(serde_json::json!({ "model": model.display().to_string(), "input": [w, h], "timing": timing(ms) }));
    }
    let large = match large {
        Some(large) => Some(bench_large(large, frames, &mut segmenter, inputs)?),
        None => None,
    };
    let hsv_bounds = [seg.hue[0], seg.hue[1], seg.saturation[0], seg.saturation[1], seg.value[0], seg.value[1]];
    let (result, replay_ms) =
        time_ms(|| replay(&recording, &mut source, profile, Some(detector.clone()), &mut |_, _| {}));
    let result = result?;
    // Where the replay goes, stage by stage (the benchmark page times the same calls).
    let started = Instant::now();
    let clock = || started.elapsed().as_secs_f64() * 1e3;
    let offset = result.yaw_offset.applied_deg;
    let profile_stages = replay_stages(&recording, &mut source, &setup, &detector, offset, &clock)?;
    let report = serde_json::json!({
        "replay_stages": profile_stages,
        "hsv_bounds": hsv_bounds,
        "jpeg_decode": timing(decode_ms),
        "jpeg_decode_zune": timing(zune_ms),
        "jpeg_zune_samples_differing_percent": 100.0 * zune_differing as f64 / samples.max(1) as f64,
        "forward_pass": forward,
        "large": large,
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

/// Opening and fully reading a large recording, and segmenting its middle
/// overhead frame `frames` times; that frame is written to `inputs` as raw
/// RGB (`frame1080.rgb`, with `frame1080.json`) for the OpenCV peer.
fn bench_large(
    path: &Path,
    frames: usize,
    segmenter: &mut Segmenter,
    inputs: Option<&Path>,
) -> Result<serde_json::Value> {
    let bytes = std::fs::metadata(path).with_context(|| format!("`{}`", path.display()))?.len();
    let (opened, open_ms) = time_ms(|| open(path));
    let (recording, mut source) = opened?;
    let (read, read_ms) = time_ms(|| recording.read_all(&mut source));
    let (messages, payload) = read.with_context(|| format!("reading `{}`", path.display()))?;
    let profile = rovmap_core::pipeline::profile::Profile::default();
    let setup = Setup::read(&recording, &mut source, profile)?;
    let topic = setup.roles.overhead_image.context("the large recording has no overhead camera")?;
    let middle = recording.start_nanos + (recording.end_nanos - recording.start_nanos) / 2;
    let decoders = &mut ChannelDecoders::new(&recording);
    let frame = MessageLookup { recording: &recording, source: &mut source, decoders, cache: None }
        .frame(&topic, middle)?
        .frame;
    // What it finds, for comparing with the OpenCV peer's largest component.
    let largest = segmenter.segment(&frame.data, frame.width, frame.height, ChannelOrder::Rgb)?.largest;
    // The raw path against the compressed one, as a replay meets them: from
    // the middle on, `frames` consecutive raw messages read in order (each
    // chunk inflated once, its cost spread over its frames: the mean is the
    // figure), decoded and converted to RGB; and the middle frame as a JPEG
    // (quality 90, a camera driver's) decoded to RGB.
    let mut raw_ms = Vec::new();
    let mut decoders = ChannelDecoders::new(&recording);
    let filter = MessageFilter { topics: Some([topic.clone()].into()), start_nanos: Some(middle), end_nanos: None };
    let mut warnings = Vec::new();
    let mut raw_messages = decoders.read(&recording, &mut source, filter, &mut warnings);
    for _ in 0..frames {
        let (frame, ms) = time_ms(|| {
            let message = raw_messages.next()?;
            Some(
                Image::from_value(&message.value)
                    .map_err(|e| e.to_string())
                    .and_then(|i| i.to_rgb().map_err(|e| e.to_string())),
            )
        });
        match frame {
            Some(Ok(_)) => raw_ms.push(ms),
            Some(Err(e)) => anyhow::bail!("a raw frame of `{topic}`: {e}"),
            None => break,
        }
    }
    drop(raw_messages);
    let mut jpeg = Vec::new();
    let rgb = image::RgbImage::from_raw(frame.width, frame.height, frame.data.clone()).context("frame size")?;
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90).encode_image(&rgb)?;
    let jpeg_ms = (0..frames)
        .map(|_| time_ms(|| rovmap_core::msgs::decode_image(&jpeg)))
        .map(|(r, ms)| r.map(|_| ms))
        .collect::<Result<Vec<_>, _>>()?;
    let segment_ms = (0..frames)
        .map(|_| time_ms(|| segmenter.segment(&frame.data, frame.width, frame.height, ChannelOrder::Rgb).map(|_| ())))
        .map(|(r, ms)| r.map(|_| ms))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(dir) = inputs {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create `{}`", dir.display()))?;
        std::fs::write(dir.join("frame1080.rgb"), &frame.data)?;
        std::fs::write(
            dir.join("frame1080.json"),
            serde_json::json!({ "width": frame.width, "height": frame.height, "topic": topic, "log_time": middle })
                .to_string(),
        )?;
    }
    Ok(serde_json::json!({
        "recording": path.display().to_string(),
        "bytes": bytes,
        "open_ms": open_ms,
        "read_all_ms": read_ms,
        "messages": messages,
        "payload_bytes": payload,
        "overhead_frame": [frame.width, frame.height],
        "raw_frame_to_rgb": timing(raw_ms),
        "jpeg_frame_to_rgb": timing(jpeg_ms),
        "jpeg_frame_bytes": jpeg.len(),
        "segmentation": timing(segment_ms),
        "largest_area_px": largest.as_ref().map(|r| r.area_px),
        "centroid_px": largest.as_ref().map(|r| r.centroid),
    }))
}
