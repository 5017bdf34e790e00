//! The page's worker holds one [`WasmSession`]: a recording read by byte range
//! through a JavaScript callback (`Blob.slice` + `FileReaderSync`), the
//! profile, the detector, and the last replay. Every figure comes from
//! rovmap-core; this file only converts.

use std::collections::BTreeMap;
use std::sync::Arc;

use js_sys::{Function, Uint8Array};
use wasm_bindgen::prelude::*;

use rovmap_core::camera::PinholeCamera;
use rovmap_core::detect::{Detection, Detector};
use rovmap_core::ekf::filter::index::*;
use rovmap_core::evaluation::litter_boxes::litter_boxes_from_metadata;
use rovmap_core::evaluation::litter_map::{ground_truth_from_csv, ground_truth_from_json, ground_truth_from_metadata};
use rovmap_core::evaluation::GroundTruthItem;
use rovmap_core::pipeline::engine::{detect_rov_share, replay_reusing, FrameDetections, Replay, ReplayEngine, Setup};
use rovmap_core::pipeline::export;
use rovmap_core::pipeline::profile::{DetectionParams, MappingMode, Profile};
use rovmap_core::pipeline::report::{build_report, mapped_items};
use rovmap_core::pipeline::viewer::{compressed_image_at, frame_at};
use rovmap_core::recording::{ByteSource, Recording, SourceError};
use rovmap_core::segmentation::{ChannelOrder, HsvBounds, Segmenter, SegmenterOptions};

use crate::{info_json, js_error, WasmDetector};

/// A recording served by `read(offset, length) -> Uint8Array`. Each call is
/// a `Blob.slice` or an HTTP range request, costly next to the MCAP reader's
/// many small reads (records of the summary, chunk and message indexes), so
/// reads under a block are served from a few cached 256 KiB blocks.
struct JsSource {
    size: u64,
    read: Function,
    /// Most recently used last: (block start, bytes).
    blocks: Vec<(u64, Vec<u8>)>,
}

const BLOCK_BYTES: u64 = 256 * 1024;
const CACHED_BLOCKS: usize = 8;

impl JsSource {
    fn fetch(&self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        let fail = |reason: String| SourceError { offset, len: buf.len() as u64, reason };
        let value = self
            .read
            .call2(&JsValue::NULL, &JsValue::from_f64(offset as f64), &JsValue::from_f64(buf.len() as f64))
            .map_err(|e| {
                fail(format!(
                    "the browser could not read the file: {}",
                    e.as_string().unwrap_or_else(|| format!("{e:?}"))
                ))
            })?;
        let bytes = Uint8Array::new(&value);
        if bytes.length() as usize != buf.len() {
            return Err(fail(format!("the browser returned {} bytes", bytes.length())));
        }
        bytes.copy_to(buf);
        Ok(())
    }

    fn block(&mut self, start: u64) -> Result<&[u8], SourceError> {
        if let Some(i) = self.blocks.iter().position(|(s, _)| *s == start) {
            let hit = self.blocks.remove(i);
            self.blocks.push(hit);
        } else {
            let mut bytes = vec![0; BLOCK_BYTES.min(self.size - start) as usize];
            self.fetch(start, &mut bytes)?;
            if self.blocks.len() == CACHED_BLOCKS {
                self.blocks.remove(0);
            }
            self.blocks.push((start, bytes));
        }
        Ok(&self.blocks.last().expect("just pushed").1)
    }
}

impl ByteSource for JsSource {
    fn size(&self) -> u64 {
        self.size
    }

    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        if offset.checked_add(buf.len() as u64).is_none_or(|end| end > self.size) {
            return Err(SourceError {
                offset,
                len: buf.len() as u64,
                reason: format!("past the end of the {}-byte recording", self.size),
            });
        }
        if buf.len() as u64 >= BLOCK_BYTES {
            return self.fetch(offset, buf);
        }
        let mut done = 0;
        while done < buf.len() {
            let at = offset + done as u64;
            let start = at / BLOCK_BYTES * BLOCK_BYTES;
            let block = self.block(start)?;
            let from = (at - start) as usize;
            let n = (block.len() - from).min(buf.len() - done);
            buf[done..done + n].copy_from_slice(&block[from..from + n]);
            done += n;
        }
        Ok(())
    }
}

/// A decoded image for a canvas: RGBA bytes and where it came from.
#[wasm_bindgen]
pub struct WasmFrame {
    width: u32,
    height: u32,
    log_time: u64,
    stamp_secs: f64,
    rgb: Vec<u8>,
}

impl WasmFrame {
    /// A frame of decoded pixels that no recording logged (log time 0).
    pub(crate) fn from_rgb(frame: rovmap_core::msgs::RgbFrame) -> WasmFrame {
        WasmFrame { width: frame.width, height: frame.height, log_time: 0, stamp_secs: 0.0, rgb: frame.data }
    }
}

#[wasm_bindgen]
impl WasmFrame {
    /// Width, pixels.
    #[wasm_bindgen(getter)]
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height, pixels.
    #[wasm_bindgen(getter)]
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Log time, seconds.
    #[wasm_bindgen(getter, js_name = logTime)]
    pub fn log_time(&self) -> f64 {
        self.log_time as f64 * 1e-9
    }
    /// Header stamp, seconds.
    #[wasm_bindgen(getter)]
    pub fn stamp(&self) -> f64 {
        self.stamp_secs
    }
    /// The pixels as RGBA (for `ImageData`).
    pub fn rgba(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.rgb.len() / 3 * 4);
        for p in self.rgb.chunks_exact(3) {
            out.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
        out
    }
    /// The HSV segmentation of this frame with the given bounds (OpenCV
    /// ranges: hue 0-179, saturation and value 0-255): RGBA mask overlay
    /// (foreground opaque yellow-green, background transparent), followed by
    /// nothing else; the regions come from [`segmentJson`](Self::segment_json).
    #[wasm_bindgen(js_name = maskRgba)]
    pub fn mask_rgba(&self, bounds: &[u8], opening_radius_px: u32) -> Result<Vec<u8>, JsError> {
        let mut segmenter = segmenter(bounds, opening_radius_px)?;
        segmenter.segment(&self.rgb, self.width, self.height, ChannelOrder::Rgb).map_err(js_error)?;
        let mut out = vec![0u8; self.rgb.len() / 3 * 4];
        for (m, px) in segmenter.mask().iter().zip(out.chunks_exact_mut(4)) {
            if *m != 0 {
                px.copy_from_slice(&[40, 255, 90, 150]);
            }
        }
        Ok(out)
    }
    /// The same segmentation's largest and second-largest regions, JSON.
    #[wasm_bindgen(js_name = segmentJson)]
    pub fn segment_json(&self, bounds: &[u8], opening_radius_px: u32) -> Result<String, JsError> {
        let mut segmenter = segmenter(bounds, opening_radius_px)?;
        let s = segmenter.segment(&self.rgb, self.width, self.height, ChannelOrder::Rgb).map_err(js_error)?;
        serde_json::to_string(&s).map_err(js_error)
    }
}

fn segmenter(bounds: &[u8], opening_radius_px: u32) -> Result<Segmenter, JsError> {
    let [h0, h1, s0, s1, v0, v1] =
        <[u8; 6]>::try_from(bounds).map_err(|_| JsError::new("HSV bounds: six numbers (h, s, v low/high)"))?;
    Ok(Segmenter::new(HsvBounds { h: [h0, h1], s: [s0, s1], v: [v0, v1] }, SegmenterOptions { opening_radius_px }))
}

/// One opened recording and the pipeline over it.
#[wasm_bindgen]
pub struct WasmSession {
    source: JsSource,
    recording: Recording,
    profile: Profile,
    setup: Option<Setup>,
    detector: Option<Arc<Detector>>,
    replay: Option<Replay>,
    /// The detection thresholds of `replay`'s detections.
    detected_with: Option<DetectionParams>,
    /// Detections made in shares ([`detect_share_json`](Self::detect_share_json),
    /// here or in another worker) for the next replay, with their thresholds.
    shared: Option<(DetectionParams, BTreeMap<u64, Arc<FrameDetections>>)>,
}

/// A log time given in seconds (JS numbers), in nanoseconds.
fn nanos_from_secs(secs: f64) -> u64 {
    (secs.max(0.0) * 1e9).round() as u64
}

/// One ROV frame's detections as [`WasmSession::detect_share_json`] passes
/// them between workers: log time (ns), stamp (s), width, height, boxes.
/// The log time stays an integer in the JSON text, which JS never parses.
type SharedFrame = (u64, f64, u32, u32, Vec<Detection>);

#[wasm_bindgen]
impl WasmSession {
    /// Opens a recording of `size` bytes served by `read(offset, length)`.
    /// An indexed file costs its summary only; an unindexed one is scanned,
    /// `progress(done, total)` in bytes.
    pub fn open(size: f64, read: Function, progress: Function) -> Result<WasmSession, JsError> {
        let mut source = JsSource { size: size as u64, read, blocks: Vec::new() };
        let recording = Recording::open(&mut source, &mut |done, total| {
            let _ = progress.call2(&JsValue::NULL, &JsValue::from_f64(done as f64), &JsValue::from_f64(total as f64));
        })
        .map_err(js_error)?;
        Ok(WasmSession {
            source,
            recording,
            profile: Profile::default(),
            setup: None,
            detector: None,
            replay: None,
            detected_with: None,
            shared: None,
        })
    }

    /// Topics, types, counts, roles, time span and how the file was read, JSON.
    #[wasm_bindgen(js_name = infoJson)]
    pub fn info_json(&self) -> String {
        info_json(&self.recording)
    }

    /// Uses this profile (TOML) from now on and returns the resolved set-up,
    /// JSON: the topic of each role, the calibrations, where each came from,
    /// and warnings. Call [`process`](Self::process) to replay with it.
    #[wasm_bindgen(js_name = setProfile)]
    pub fn set_profile(&mut self, profile_toml: &str) -> Result<String, JsError> {
        let profile = Profile::from_toml(profile_toml).map_err(js_error)?;
        let engine = ReplayEngine::new(&self.recording, &mut self.source, profile.clone()).map_err(js_error)?;
        let setup = engine.setup().clone();
        drop(engine);
        let t = setup.world_from_overhead.translation.vector;
        let json = serde_json::json!({
            "roles": setup.roles,
            "overhead_camera": setup.overhead_camera,
            "overhead_camera_source": setup.overhead_camera_source,
            "overhead_camera_position": [t.x, t.y, t.z],
            "overhead_pose_source": setup.overhead_pose_source,
            "refraction": setup.interface.is_some(),
            "rov_camera_mount_source": setup.rov_camera_mount_source,
            "floor_z_m": profile.mapping.floor_z_m,
            "label_z_m": label_plane_z(&profile),
            "segmentation": profile.segmentation,
            "warnings": setup.warnings,
        });
        self.profile = profile;
        self.setup = Some(setup);
        Ok(json.to_string())
    }

    /// Loads the litter stage's detector from ONNX bytes (`names`: optional
    /// sidecar class list) and returns its class names, JSON; `model` empty:
    /// no litter stage. The last replay is dropped.
    #[wasm_bindgen(js_name = setDetector)]
    pub fn set_detector(&mut self, model: &[u8], names: Option<String>) -> Result<String, JsError> {
        self.replay = None;
        self.shared = None;
        if model.is_empty() {
            self.detector = None;
            return Ok("[]".into());
        }
        self.detector = None;
        let detector = WasmDetector::new(model, names)?;
        let json = detector.class_names_json();
        self.detector = Some(Arc::new(detector.detector));
        Ok(json)
    }

    /// Replays the whole recording (pose, and with a detector the litter
    /// stage), `progress(done, total)` in log-time nanoseconds, and returns
    /// what a viewer draws, JSON: `trajectory` rows `[t, x, y, z, yaw, var_x,
    /// cov_xy, var_y]`, `truth` rows `[t, x, y, z, yaw]`, `fixes`, `depths`
    /// rows `[t, z]`, `segmentations`, `frames` (detections, tracks,
    /// observations), `maps` (`[log time s, fused, nearest_rule]`), counts and
    /// warnings.
    pub fn process(&mut self, progress: Function) -> Result<String, JsError> {
        // Detections of the last replay are reused while the detector and its
        // thresholds are unchanged (set_detector drops the replay).
        let mut reusable = match &self.replay {
            Some(last) if self.detections_reusable() => last.detection_cache.clone(),
            _ => Default::default(),
        };
        if let Some((params, shared)) = self.shared.take() {
            if params == self.profile.detection {
                reusable.extend(shared);
            }
        }
        self.detected_with = Some(self.profile.detection.clone());
        let result = replay_reusing(
            &self.recording,
            &mut self.source,
            self.profile.clone(),
            self.detector.clone(),
            reusable,
            &mut |done, total| {
                let _ =
                    progress.call2(&JsValue::NULL, &JsValue::from_f64(done as f64), &JsValue::from_f64(total as f64));
            },
        )
        .map_err(js_error)?;
        let names = self.class_names();
        let trajectory: Vec<[f64; 8]> = result
            .trajectory
            .iter()
            .map(|s| {
                let c = &s.covariance;
                [s.stamp_secs, s.state[X], s.state[Y], s.state[Z], s.state[YAW], c[(X, X)], c[(X, Y)], c[(Y, Y)]]
            })
            .collect();
        let truth: Vec<[f64; 5]> = result
            .ground_truth
            .iter()
            .map(|g| [g.stamp_secs, g.position[0], g.position[1], g.position[2], g.rpy[2]])
            .collect();
        let depths: Vec<[f64; 2]> = result.depths.iter().map(|d| [d.stamp_secs, d.z_m]).collect();
        let maps: Vec<serde_json::Value> = result
            .map_history
            .iter()
            .map(|(t, m)| {
                serde_json::json!([
                    *t as f64 * 1e-9,
                    mapped_items(&m.fused, &names),
                    mapped_items(&m.nearest_rule, &names)
                ])
            })
            .collect();
        let json = serde_json::json!({
            "start": self.recording.start_nanos as f64 * 1e-9,
            "end": self.recording.end_nanos as f64 * 1e-9,
            "class_names": names,
            "trajectory": trajectory,
            "truth": truth,
            "fixes": result.fixes,
            "depths": depths,
            "segmentations": result.segmentations,
            "frames": result.frames,
            "maps": maps,
            "counts": result.counts,
            "litter_counts": result.litter_counts,
            "warnings": result.warnings,
        });
        self.replay = Some(result);
        serde_json::to_string(&json).map_err(js_error)
    }

    /// The report `rovmap process` writes for the last replay, against
    /// `truth` (JSON or CSV ground truth; `None`: the recording's own).
    #[wasm_bindgen(js_name = reportJson)]
    pub fn report_json(&self, truth: Option<String>) -> Result<String, JsError> {
        let replay = self.replay.as_ref().ok_or_else(|| JsError::new("nothing replayed yet"))?;
        let truth = match truth {
            Some(text) => Some(parse_truth(&text)?),
            None => ground_truth_from_metadata(&self.recording.metadata).ok(),
        };
        let boxes = litter_boxes_from_metadata(&self.recording.metadata);
        let report = build_report(replay, &self.profile, &self.class_names(), truth.as_deref(), boxes.as_deref());
        serde_json::to_string(&report).map_err(js_error)
    }

    /// The last replay's trajectory against ROV check points (JSON list of
    /// `{stamp_secs, x, y}`): RMSE in x and y and the per-point errors, JSON.
    #[wasm_bindgen(js_name = checkpointRmseJson)]
    pub fn checkpoint_rmse_json(&self, points_json: &str) -> Result<String, JsError> {
        let replay = self.replay.as_ref().ok_or_else(|| JsError::new("nothing replayed yet"))?;
        let points: Vec<rovmap_core::evaluation::Checkpoint> =
            serde_json::from_str(points_json).map_err(|e| JsError::new(&format!("check points: {e}")))?;
        serde_json::to_string(&rovmap_core::evaluation::checkpoint_rmse(&replay.trajectory, &points)).map_err(js_error)
    }

    /// The litter ground truth stored in the recording (JSON list), if any.
    #[wasm_bindgen(js_name = recordedTruthJson)]
    pub fn recorded_truth_json(&self) -> Option<String> {
        ground_truth_from_metadata(&self.recording.metadata).ok().and_then(|t| serde_json::to_string(&t).ok())
    }

    /// The last replay's trajectory as TUM text.
    #[wasm_bindgen(js_name = trajectoryTum)]
    pub fn trajectory_tum(&self) -> Result<String, JsError> {
        Ok(export::tum(&self.replay.as_ref().ok_or_else(|| JsError::new("nothing replayed yet"))?.trajectory))
    }

    /// The last replay's map (the profile's mode) as CSV `id,class,x,y`.
    #[wasm_bindgen(js_name = mapCsv)]
    pub fn map_csv(&self) -> Result<String, JsError> {
        let replay = self.replay.as_ref().ok_or_else(|| JsError::new("nothing replayed yet"))?;
        let objects = match self.profile.mapping.mode {
            MappingMode::Fused => &replay.maps.fused,
            MappingMode::NearestRule => &replay.maps.nearest_rule,
        };
        Ok(export::map_csv(&mapped_items(objects, &self.class_names())))
    }

    /// The image on `topic` at `log_time` (seconds): the last one logged at or
    /// before it.
    pub fn frame(&mut self, topic: &str, log_time: f64) -> Result<WasmFrame, JsError> {
        let nanos = nanos_from_secs(log_time);
        let f = frame_at(&self.recording, &mut self.source, topic, nanos).map_err(js_error)?;
        Ok(WasmFrame {
            width: f.frame.width,
            height: f.frame.height,
            log_time: f.log_time,
            stamp_secs: f.stamp_secs,
            rgb: f.frame.data,
        })
    }

    /// Whether the next [`process`](Self::process) reuses the last replay's
    /// detections (same detector, same thresholds): then splitting detection
    /// across workers gains nothing.
    #[wasm_bindgen(js_name = detectionsReusable)]
    pub fn detections_reusable(&self) -> bool {
        self.replay.is_some() && self.detected_with.as_ref() == Some(&self.profile.detection)
    }

    /// Detects every `of`-th ROV frame from the `share`-th (log-time order)
    /// exactly as the replay would, for splitting detection, the replay's
    /// costliest stage, across workers: JSON for
    /// [`add_detections_json`](Self::add_detections_json) in the worker that
    /// replays. `progress(done, total)` counts this share's frames.
    #[wasm_bindgen(js_name = detectShareJson)]
    pub fn detect_share_json(&mut self, share: usize, of: usize, progress: Function) -> Result<String, JsError> {
        let detector = self.detector.clone().ok_or_else(|| js_error("no detector is loaded"))?;
        let setup = self.setup.as_ref().ok_or_else(|| js_error("no profile is set"))?;
        let topic = setup.roles.rov_image.clone().ok_or_else(|| js_error("no topic has the ROV camera role"))?;
        let frames = detect_rov_share(
            &self.recording,
            &mut self.source,
            &topic,
            &self.profile.detection,
            &detector,
            (share, of),
            &mut |done, total| {
                let _ =
                    progress.call2(&JsValue::NULL, &JsValue::from_f64(done as f64), &JsValue::from_f64(total as f64));
            },
        );
        let frames: Vec<SharedFrame> = frames
            .into_iter()
            .map(|(t, f)| (t, f.stamp_secs, f.width, f.height, f.detections.as_ref().clone()))
            .collect();
        Ok(serde_json::json!({ "detection": self.profile.detection, "frames": frames }).to_string())
    }

    /// Keeps detections made by [`detect_share_json`](Self::detect_share_json)
    /// (with the same detector) for the next [`process`](Self::process),
    /// which uses them if its detection thresholds are theirs.
    #[wasm_bindgen(js_name = addDetectionsJson)]
    pub fn add_detections_json(&mut self, json: &str) -> Result<(), JsError> {
        #[derive(serde::Deserialize)]
        struct Shared {
            detection: DetectionParams,
            frames: Vec<SharedFrame>,
        }
        let shared: Shared = serde_json::from_str(json).map_err(|e| js_error(format!("shared detections: {e}")))?;
        let (params, mut kept) =
            self.shared.take().filter(|(p, _)| *p == shared.detection).unwrap_or((shared.detection, BTreeMap::new()));
        kept.extend(shared.frames.into_iter().map(|(t, stamp_secs, width, height, detections)| {
            (t, Arc::new(FrameDetections { stamp_secs, width, height, detections: Arc::new(detections) }))
        }));
        self.shared = Some((params, kept));
        Ok(())
    }

    /// The compressed image (JPEG/PNG bytes, undecoded) [`frame`](Self::frame)
    /// would decode: for timing decoders on the recording's own frames.
    #[wasm_bindgen(js_name = compressedImage)]
    pub fn compressed_image(&mut self, topic: &str, log_time: f64) -> Result<Vec<u8>, JsError> {
        let nanos = nanos_from_secs(log_time);
        Ok(compressed_image_at(&self.recording, &mut self.source, topic, nanos).map_err(js_error)?.data)
    }

    /// Reads every message of the recording in log-time order (chunks
    /// inflated, nothing decoded): JSON `{messages, payload_bytes}`. The
    /// "full read" of the benchmark harness.
    #[wasm_bindgen(js_name = readAllJson)]
    pub fn read_all_json(&mut self) -> Result<String, JsError> {
        let (messages, payload) = self.recording.read_all(&mut self.source).map_err(js_error)?;
        Ok(serde_json::json!({ "messages": messages, "payload_bytes": payload }).to_string())
    }

    /// Where a pixel of a `width` x `height` overhead frame meets the plane
    /// `z = plane_z` (default: the one litter labels live on, the floor plus
    /// half an item's height), `[x, y]` metres in the world frame; empty if it
    /// does not.
    #[wasm_bindgen(js_name = floorFromOverheadPixel)]
    pub fn floor_from_overhead_pixel(&self, u: f64, v: f64, width: u32, height: u32, plane_z: Option<f64>) -> Vec<f64> {
        let z = plane_z.unwrap_or_else(|| label_plane_z(&self.profile));
        self.setup
            .as_ref()
            .and_then(|s| s.floor_from_overhead_pixel(u, v, width, height, z))
            .map(Vec::from)
            .unwrap_or_default()
    }

    /// Where the point (`x`, `y`, `z`; default `z`: the labelling plane)
    /// appears in a `width` x `height` overhead frame, `[u, v]`; empty if out
    /// of view.
    #[wasm_bindgen(js_name = overheadPixelFromFloor)]
    pub fn overhead_pixel_from_floor(&self, x: f64, y: f64, width: u32, height: u32, z: Option<f64>) -> Vec<f64> {
        let z = z.unwrap_or_else(|| label_plane_z(&self.profile));
        self.setup
            .as_ref()
            .and_then(|s| s.overhead_pixel_from_floor(x, y, z, width, height))
            .map(Vec::from)
            .unwrap_or_default()
    }

    /// Runs the session's detector on a frame with the profile's thresholds;
    /// returns the number of boxes (the benchmark page times this call).
    #[wasm_bindgen(js_name = detectFrame)]
    pub fn detect_frame(&self, frame: &WasmFrame) -> Result<usize, JsError> {
        let detector = self.detector.as_ref().ok_or_else(|| JsError::new("no detector loaded"))?;
        let d = &self.profile.detection;
        let thresholds = rovmap_core::detect::DetectionThresholds {
            confidence: d.confidence,
            iou: d.iou,
            max_detections: d.max_detections,
        };
        Ok(detector.detect(&frame.rgb, frame.width, frame.height, &thresholds).map_err(js_error)?.len())
    }

    /// Runs robot_localization's EKF alone (ROS 2 parameter YAML) and returns
    /// the trajectory as TUM text.
    #[wasm_bindgen(js_name = runEkfTum)]
    pub fn run_ekf_tum(&mut self, parameters_yaml: &str) -> Result<String, JsError> {
        let config = rovmap_core::ekf::config::EkfConfig::from_ros_yaml(parameters_yaml, None).map_err(js_error)?;
        let replay = rovmap_core::pipeline::replay_ekf(&self.recording, &mut self.source, config, &mut |_, _| {})
            .map_err(js_error)?;
        Ok(export::tum(&replay.trajectory))
    }

    fn class_names(&self) -> Vec<String> {
        self.detector.as_ref().map(|d| d.class_names().to_vec()).unwrap_or_default()
    }
}

/// Labels are clicked on an item's visible centre: half its height above the
/// floor, the point the mapping projects box centres to.
fn label_plane_z(profile: &Profile) -> f64 {
    profile.mapping.floor_z_m + profile.mapping.object_height_m
}

fn parse_truth(text: &str) -> Result<Vec<GroundTruthItem>, JsError> {
    let trimmed = text.trim_start();
    if trimmed.starts_with('[') || trimmed.starts_with('{') {
        ground_truth_from_json(text).map_err(js_error)
    } else {
        ground_truth_from_csv(text).map_err(js_error)
    }
}

/// Merges a file the user imports into a profile (TOML) and returns the new
/// profile: `kind` is `profile` (rovmap TOML or JSON, replaces it),
/// `robot_localization` (ROS 2 parameter YAML), `overhead_camera` or
/// `rov_camera` (a ROS camera calibration YAML).
#[wasm_bindgen(js_name = importIntoProfile)]
pub fn import_into_profile(profile_toml: &str, kind: &str, text: &str) -> Result<String, JsError> {
    let mut profile = Profile::from_toml(profile_toml).map_err(js_error)?;
    match kind {
        "profile" => {
            profile =
                if text.trim_start().starts_with('{') { Profile::from_json(text) } else { Profile::from_toml(text) }
                    .map_err(js_error)?
        }
        "robot_localization" => {
            // Checked now, so a bad file is named here rather than at the replay.
            rovmap_core::ekf::config::EkfConfig::from_ros_yaml(text, None).map_err(js_error)?;
            profile.ekf_parameters = text.to_string();
        }
        "overhead_camera" => {
            profile.overhead_camera.calibration = Some(PinholeCamera::from_calibration_yaml(text).map_err(js_error)?)
        }
        "rov_camera" => {
            profile.rov_camera.calibration = Some(PinholeCamera::from_calibration_yaml(text).map_err(js_error)?)
        }
        other => return Err(JsError::new(&format!("unknown profile import `{other}`"))),
    }
    Ok(profile.to_toml())
}

/// The lab's profile (every key at its default), TOML.
#[wasm_bindgen(js_name = defaultProfileToml)]
pub fn default_profile_toml() -> String {
    Profile::default().to_toml()
}

/// The profile (TOML) with one key set: `path` is dotted (`topics.imu`,
/// `segmentation.hue`), `value_json` its new value as JSON (`null` clears an
/// optional key). Unknown keys and wrong types are errors naming the key.
#[wasm_bindgen(js_name = profileWith)]
pub fn profile_with(profile_toml: &str, path: &str, value_json: &str) -> Result<String, JsError> {
    let profile = Profile::from_toml(profile_toml).map_err(js_error)?;
    let mut tree = serde_json::to_value(&profile).map_err(js_error)?;
    let value: serde_json::Value =
        serde_json::from_str(value_json).map_err(|e| JsError::new(&format!("`{path}`: {e}")))?;
    let mut slot = &mut tree;
    for key in path.split('.') {
        slot = slot.get_mut(key).ok_or_else(|| JsError::new(&format!("the profile has no key `{path}`")))?;
    }
    *slot = value;
    let profile: Profile = serde_json::from_value(tree).map_err(|e| JsError::new(&format!("`{path}`: {e}")))?;
    Ok(profile.to_toml())
}
