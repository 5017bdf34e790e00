//! The page's worker holds one [`WasmSession`]: rovmap-core's `Session` over
//! a recording read by byte range through a JavaScript callback
//! (`Blob.slice` + `FileReaderSync`, or HTTP range requests). Every figure
//! and every decision comes from rovmap-core; this file only converts.

use std::sync::Arc;

use js_sys::{Function, Uint8Array};
use wasm_bindgen::prelude::*;

use rovmap_core::ekf::config::FilterNode;
use rovmap_core::evaluation::{Checkpoint, GroundTruthItem};
use rovmap_core::msgs::RgbFrame;
use rovmap_core::pipeline::formats;
use rovmap_core::pipeline::profile::{Profile, ProfileImport, TrajectoryChoice};
use rovmap_core::pipeline::report::ProcessReport;
use rovmap_core::pipeline::session::{Session, SharedFrames, SharedSegmentations};
use rovmap_core::pipeline::view::{RecordingSummary, SetupSummary, Timeline};
use rovmap_core::recording::bag::{BagFolder, BagMetadata};
use rovmap_core::recording::{ByteSource, PartSpan, SourceError};
use rovmap_core::segmentation::SegmentationConfig;

use crate::{from_js, js_error, to_js, to_js_bigints, WasmDetector};

/// A recording served by `read(offset, length) -> Uint8Array`. Each call is
/// a `Blob.slice` or an HTTP range request, costly next to the MCAP reader's
/// many small reads (records of the summary, chunk and message indexes), so
/// reads under a block are served from a few cached 256 KiB blocks.
pub(crate) struct JsSource {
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
    log_time: u64,
    stamp_secs: f64,
    pub(crate) frame: RgbFrame,
    /// The segmentation settings of the session that read it (its profile's).
    segmentation: SegmentationConfig,
}

impl WasmFrame {
    /// A frame of decoded pixels that no recording logged (log time 0),
    /// segmented with the default settings.
    pub(crate) fn from_rgb(frame: RgbFrame) -> WasmFrame {
        WasmFrame { log_time: 0, stamp_secs: 0.0, frame, segmentation: SegmentationConfig::default() }
    }
}

#[wasm_bindgen]
impl WasmFrame {
    /// Width, pixels.
    #[wasm_bindgen(getter)]
    pub fn width(&self) -> u32 {
        self.frame.width
    }
    /// Height, pixels.
    #[wasm_bindgen(getter)]
    pub fn height(&self) -> u32 {
        self.frame.height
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
        self.frame.to_rgba()
    }
    /// This frame segmented as the replay segments it: with the
    /// `[segmentation]` settings of the profile the session had when it read
    /// the frame, `overrides` (an object of the same keys, such as the
    /// sliders' `{hue, saturation, value, opening_radius_px}`; `null`: none)
    /// on top. `{segmentation, patch, settings, mask}`: what the segmenter
    /// found (`largest`, `region_count`, ...), the patch the replay takes
    /// from it (`null` when the largest region is under `min_area_px`), the
    /// settings used, and (when asked for) the mask as an RGBA overlay:
    /// foreground opaque yellow-green, background transparent.
    pub fn segment(&self, overrides: JsValue, with_mask: bool) -> Result<JsValue, JsError> {
        let settings = with_overrides(&self.segmentation, overrides)?;
        let colour = with_mask.then_some([40, 255, 90, 150]);
        let preview =
            settings.preview(&self.frame.data, self.frame.width, self.frame.height, colour).map_err(js_error)?;
        let out = js_sys::Object::new();
        let set = |key: &str, value: &JsValue| {
            js_sys::Reflect::set(&out, &key.into(), value).map(|_| ()).map_err(|_| js_error("segment"))
        };
        set("segmentation", &to_js(&preview.segmentation)?)?;
        set("patch", &to_js(&preview.patch)?)?;
        set("settings", &to_js(&settings)?)?;
        if let Some(mask) = &preview.mask_rgba {
            set("mask", &Uint8Array::from(&mask[..]).into())?;
        }
        Ok(out.into())
    }
}

/// `base` with the keys of the object `overrides` replaced (unknown keys and
/// wrong types are errors naming them).
fn with_overrides(base: &SegmentationConfig, overrides: JsValue) -> Result<SegmentationConfig, JsError> {
    let mut settings = serde_json::to_value(base).map_err(js_error)?;
    if !overrides.is_null() && !overrides.is_undefined() {
        let overrides: serde_json::Map<String, serde_json::Value> = from_js(overrides, "segmentation settings")?;
        if let Some(object) = settings.as_object_mut() {
            object.extend(overrides);
        }
    }
    serde_json::from_value(settings).map_err(|e| JsError::new(&format!("segmentation settings: {e}")))
}

/// A log time given in seconds (JS numbers), in nanoseconds.
pub(crate) fn nanos_from_secs(secs: f64) -> u64 {
    (secs.max(0.0) * 1e9).round() as u64
}

/// Calls a JS `progress(done, total)`; a throwing callback is ignored.
fn report(progress: &Function, done: f64, total: f64) {
    let _ = progress.call2(&JsValue::NULL, &JsValue::from_f64(done), &JsValue::from_f64(total));
}

/// One opened recording and the pipeline over it: rovmap-core's `Session`.
#[wasm_bindgen]
pub struct WasmSession {
    pub(crate) session: Session<JsSource>,
}

impl WasmSession {
    /// The report against `truth` (ground-truth items, or null/undefined for
    /// the recording's own).
    fn report_against(&self, truth: JsValue) -> Result<ProcessReport, JsError> {
        let truth: Option<Vec<GroundTruthItem>> =
            if truth.is_null() || truth.is_undefined() { None } else { Some(from_js(truth, "ground truth")?) };
        self.session.report_or_recorded(truth).map_err(js_error)
    }
}

/// The order to open a bag folder's files in (indices into `names`, file
/// names): `metadata.yaml`'s (its text, when given), else by split index.
#[wasm_bindgen(js_name = bagFileOrder)]
pub fn bag_file_order(names: Vec<String>, metadata: Option<String>) -> Result<Vec<u32>, JsError> {
    let folder = BagFolder::read(&names, metadata.as_deref()).map_err(js_error)?;
    Ok(folder.order.into_iter().map(|i| i as u32).collect())
}

#[wasm_bindgen]
impl WasmSession {
    /// Opens a recording of `size` bytes served by `read(offset, length)`.
    /// An indexed file costs its summary only; an unindexed one is scanned,
    /// `progress(done, total)` in bytes.
    pub fn open(size: f64, read: Function, progress: Function) -> Result<WasmSession, JsError> {
        let source = JsSource { size: size as u64, read, blocks: Vec::new() };
        let session =
            Session::open(source, &mut |done, total| report(&progress, done as f64, total as f64)).map_err(js_error)?;
        Ok(WasmSession { session })
    }

    /// Opens a recording split across files (a `ros2 bag record` folder's,
    /// in [`bagFileOrder`](bag_file_order)'s order) served one after the
    /// other by `read`; `sizes` are the files' sizes, `metadata` the bag's
    /// `metadata.yaml` text (its counts are checked against the files').
    #[wasm_bindgen(js_name = openParts)]
    pub fn open_parts(
        size: f64,
        read: Function,
        progress: Function,
        sizes: Vec<f64>,
        metadata: Option<String>,
    ) -> Result<WasmSession, JsError> {
        let source = JsSource { size: size as u64, read, blocks: Vec::new() };
        let spans = PartSpan::consecutive(&sizes.iter().map(|&s| s as u64).collect::<Vec<_>>());
        let mut session =
            Session::open_parts(source, &spans, &mut |done, total| report(&progress, done as f64, total as f64))
                .map_err(js_error)?;
        if let Some(text) = metadata {
            session.check_bag_metadata(&BagMetadata::parse(&text).map_err(js_error)?);
        }
        Ok(WasmSession { session })
    }

    /// Topics, types, counts, roles, time span and how the file was read.
    pub fn info(&self) -> Result<JsValue, JsError> {
        to_js(&RecordingSummary::of(self.session.recording()))
    }

    /// Uses this profile (TOML) from now on and returns the resolved set-up:
    /// the topic of each role, the calibrations, where each came from, and
    /// warnings. Call [`process`](Self::process) to replay with it.
    #[wasm_bindgen(js_name = setProfile)]
    pub fn set_profile(&mut self, profile_toml: &str) -> Result<JsValue, JsError> {
        let profile = Profile::from_toml(profile_toml).map_err(js_error)?;
        to_js(&SetupSummary::of(self.session.set_profile(profile).map_err(js_error)?))
    }

    /// Sets keys of the profile in use, typed in the session (`edits`:
    /// `[{key, value}]`, dotted keys such as `segmentation.hue`, `null`
    /// clearing an optional one), and returns `{profile, setup}`: the
    /// profile as TOML (for its editor) and the set-up, as
    /// [`set_profile`](Self::set_profile)'s.
    #[wasm_bindgen(js_name = editProfile)]
    pub fn edit_profile(&mut self, edits: JsValue) -> Result<JsValue, JsError> {
        #[derive(serde::Deserialize)]
        struct Edit {
            key: String,
            value: serde_json::Value,
        }
        let edits: Vec<Edit> = from_js(edits, "profile edits")?;
        let edits: Vec<(String, serde_json::Value)> = edits.into_iter().map(|e| (e.key, e.value)).collect();
        let setup = self.session.edit_profile(&edits).map_err(js_error)?;
        #[derive(serde::Serialize)]
        struct Edited {
            profile: String,
            setup: SetupSummary,
        }
        to_js(&Edited { profile: setup.profile.to_toml(), setup: SetupSummary::of(setup) })
    }

    /// Loads the litter stage's detector from ONNX bytes (optional `names`,
    /// `imgsz` and `anchors` as [`WasmDetector::new`]'s) and returns its
    /// class names; `model` empty: no litter stage. The last replay is dropped.
    #[wasm_bindgen(js_name = setDetector)]
    pub fn set_detector(
        &mut self,
        model: &[u8],
        names: Option<String>,
        imgsz: Option<String>,
        anchors: Option<String>,
    ) -> Result<JsValue, JsError> {
        self.session.set_detector(None);
        if !model.is_empty() {
            let detector = WasmDetector::new(model, names, imgsz, anchors)?;
            self.session.set_detector(Some(Arc::new(detector.detector)));
        }
        to_js(self.session.class_names())
    }

    /// What the detector is (`null` without one): `{layout, inputWidth,
    /// inputHeight, classes, notes, msPerFrame, simulated}`. `msPerFrame` is
    /// the median of three detections on a grey frame of the model's input
    /// size, timed here; `simulated` whether the recording is rovmap's
    /// simulator's (the bundled model knows only its frames).
    #[wasm_bindgen(js_name = detectorInfo)]
    pub fn detector_info(&self) -> Result<JsValue, JsError> {
        let Some(detector) = self.session.detector() else { return Ok(JsValue::NULL) };
        let (width, height) = detector.input_size();
        let grey = vec![rovmap_core::detect::PAD_VALUE; width as usize * height as usize * 3];
        let thresholds = rovmap_core::detect::DetectionThresholds::default();
        let mut times = Vec::with_capacity(3);
        for _ in 0..3 {
            let started = js_sys::Date::now();
            detector.detect(&grey, width, height, &thresholds).map_err(js_error)?;
            times.push(js_sys::Date::now() - started);
        }
        times.sort_by(f64::total_cmp);
        to_js(&DetectorInfo {
            layout: detector.layout().to_string(),
            input_width: width,
            input_height: height,
            classes: detector.class_names().to_vec(),
            notes: detector.notes(),
            ms_per_frame: times[1],
            simulated: self.session.is_simulated(),
        })
    }

    /// Replays the whole recording (pose, and with a detector the litter
    /// stage), `progress(done, total)` in log-time nanoseconds, and returns
    /// what a viewer draws (rovmap-core's `Timeline`).
    pub fn process(&mut self, progress: Function) -> Result<JsValue, JsError> {
        self.session.process(&mut |done, total| report(&progress, done as f64, total as f64)).map_err(js_error)?;
        to_js(&self.session.timeline().map_err(js_error)?)
    }

    /// The report `rovmap process` writes for the last replay, against
    /// `truth`: ground-truth items `[{id, class, x, y}]` (the user's
    /// labels), or `null`/`undefined` for the recording's own.
    pub fn report(&self, truth: JsValue) -> Result<JsValue, JsError> {
        to_js(&self.report_against(truth)?)
    }

    /// The last replay's trajectory against ROV check points (a list of
    /// `{stamp_secs, x, y}`): RMSE in x and y and the per-point errors.
    #[wasm_bindgen(js_name = checkpointRmse)]
    pub fn checkpoint_rmse(&self, points: JsValue) -> Result<JsValue, JsError> {
        let points: Vec<Checkpoint> = from_js(points, "check points")?;
        to_js(&self.session.checkpoint_rmse(&points).map_err(js_error)?)
    }

    /// The litter ground truth stored in the recording, if any (else `null`).
    #[wasm_bindgen(js_name = recordedTruth)]
    pub fn recorded_truth(&self) -> Result<JsValue, JsError> {
        to_js(&self.session.recorded_truth())
    }

    /// The last replay's trajectory as TUM text: `smoothed` true for the
    /// smoothed one, else the filtered.
    #[wasm_bindgen(js_name = trajectoryTum)]
    pub fn trajectory_tum(&self, smoothed: bool) -> Result<String, JsError> {
        let choice = if smoothed { TrajectoryChoice::Smoothed } else { TrajectoryChoice::Filtered };
        self.session.trajectory_tum(choice).map_err(js_error)
    }

    /// The last replay's filtered (or, with `smoothed`, smoothed) trajectory
    /// minus the ground truth at each ground-truth sample: rows `[stamp, x,
    /// y, z, yaw]` (m, rad), the errors the report's pose RMSE averages.
    #[wasm_bindgen(js_name = poseResiduals)]
    pub fn pose_residuals(&self, smoothed: bool) -> Result<JsValue, JsError> {
        let choice = if smoothed { TrajectoryChoice::Smoothed } else { TrajectoryChoice::Filtered };
        to_js(&self.session.pose_residuals(choice).map_err(js_error)?)
    }

    /// The last replay's results as an MCAP file for Foxglove or Lichtblick,
    /// evaluated against `truth` (as [`report`](Self::report)); with
    /// `with_source`, the recording's own messages copied in.
    #[wasm_bindgen(js_name = resultsMcap)]
    pub fn results_mcap(&mut self, truth: JsValue, with_source: bool) -> Result<Vec<u8>, JsError> {
        let report = self.report_against(truth)?;
        let out = std::io::Cursor::new(Vec::new());
        Ok(self.session.write_results_mcap(out, &report, with_source).map_err(js_error)?.into_inner())
    }

    /// A Foxglove/Lichtblick layout for [`results_mcap`](Self::results_mcap)'s file.
    #[wasm_bindgen(js_name = foxgloveLayout)]
    pub fn foxglove_layout(&self) -> Result<String, JsError> {
        Ok(rovmap_core::pipeline::results_mcap::foxglove_layout(self.session.setup().map_err(js_error)?))
    }

    /// The last replay's map (the profile's mode) as CSV (`id,class,x_m,y_m,
    /// cov_xx_m2,cov_xy_m2,cov_yy_m2,observations` under a schema line).
    #[wasm_bindgen(js_name = mapCsv)]
    pub fn map_csv(&self) -> Result<String, JsError> {
        self.session.map_csv().map_err(js_error)
    }

    /// The last replay's map (the profile's mode) as JSON (`{schema, frame_id, units, items}`).
    #[wasm_bindgen(js_name = mapJson)]
    pub fn map_json(&self) -> Result<String, JsError> {
        self.session.map_json().map_err(js_error)
    }

    /// The image on `topic` at `log_time` (seconds): the last one logged at or
    /// before it.
    pub fn frame(&mut self, topic: &str, log_time: f64) -> Result<WasmFrame, JsError> {
        let f = self.session.frame(topic, nanos_from_secs(log_time)).map_err(js_error)?;
        let segmentation = self.session.segmentation_settings();
        Ok(WasmFrame { log_time: f.log_time, stamp_secs: f.stamp_secs, frame: f.frame, segmentation })
    }

    /// The frame stages the next [`process`](Self::process) still has to run,
    /// `{segment, detect}` (booleans): splitting a replay across workers
    /// gains only where one is true.
    #[wasm_bindgen(js_name = pendingFrameWork)]
    pub fn pending_frame_work(&self) -> Result<JsValue, JsError> {
        to_js(&self.session.pending_frame_work())
    }

    /// The `share`-th of `of` stretches of the recording through the frame
    /// stages `work` names (`{segment, detect}`: the replaying worker's
    /// [`pending_frame_work`](Self::pending_frame_work)), exactly as the
    /// replay runs them, for splitting a replay across workers:
    /// `{segmentations, detections}` (`null` for a stage not asked for; log
    /// times as BigInt) for [`add_frames`](Self::add_frames) in the worker
    /// that replays. `progress(done, total)` counts frames.
    #[wasm_bindgen(js_name = frameShare)]
    pub fn frame_share(
        &mut self,
        share: usize,
        of: usize,
        work: JsValue,
        progress: Function,
    ) -> Result<JsValue, JsError> {
        let work = from_js(work, "frame work")?;
        let shared = self
            .session
            .frame_share((share, of), work, &mut |done, total| report(&progress, done as f64, total as f64))
            .map_err(js_error)?;
        to_js_bigints(&shared)
    }

    /// Keeps what [`frame_share`](Self::frame_share) made (in a worker with
    /// the same recording and detector) for the next [`process`](Self::process),
    /// which uses each stage's while its settings are the profile's.
    /// `whole`: these and the shares added before since the last replay are
    /// a whole earlier split replay's (the page keeps them), so the next
    /// replay detects nothing.
    #[wasm_bindgen(js_name = addFrames)]
    pub fn add_frames(&mut self, shared: JsValue, whole: Option<bool>) -> Result<(), JsError> {
        let shared: SharedFrames = from_js(shared, "shared frames")?;
        self.session.add_frames(shared);
        if whole == Some(true) {
            self.session.detections_are_whole();
        }
        Ok(())
    }

    /// The last replay's overhead segmentations (`null` before one), for
    /// [`add_segmentations`](Self::add_segmentations) in a later session
    /// over the same recording (the page keeps them across reloads; log
    /// times as BigInt).
    pub fn segmentations(&self) -> Result<JsValue, JsError> {
        to_js_bigints(&self.session.segmentations())
    }

    /// Keeps segmentations a session over the same recording made for the
    /// next [`process`](Self::process), which uses them if its segmentation
    /// settings are theirs.
    #[wasm_bindgen(js_name = addSegmentations)]
    pub fn add_segmentations(&mut self, shared: JsValue) -> Result<(), JsError> {
        let shared: SharedSegmentations = from_js(shared, "shared segmentations")?;
        self.session.add_segmentations(shared);
        Ok(())
    }

    /// Where a pixel of a `width` x `height` overhead frame meets the plane
    /// `z = plane_z` (default: the one litter labels live on), `[x, y]`
    /// metres in the world frame; empty if it does not.
    #[wasm_bindgen(js_name = floorFromOverheadPixel)]
    pub fn floor_from_overhead_pixel(&self, u: f64, v: f64, width: u32, height: u32, plane_z: Option<f64>) -> Vec<f64> {
        self.session.floor_from_overhead_pixel(u, v, (width, height), plane_z).map(Vec::from).unwrap_or_default()
    }

    /// Where the point (`x`, `y`, `z`; default `z`: the labelling plane)
    /// appears in a `width` x `height` overhead frame, `[u, v]`; empty if out
    /// of view.
    #[wasm_bindgen(js_name = overheadPixelFromFloor)]
    pub fn overhead_pixel_from_floor(&self, x: f64, y: f64, width: u32, height: u32, z: Option<f64>) -> Vec<f64> {
        self.session.overhead_pixel_from_floor(x, y, z, (width, height)).map(Vec::from).unwrap_or_default()
    }

    /// Runs robot_localization's EKF alone (a ROS 2 parameter file or a
    /// roslaunch file) and returns its timeline (poses only); `node`:
    /// `{name, namespace, launch_args}` (each optional), which filter node
    /// runs and how it is started.
    #[wasm_bindgen(js_name = runEkf)]
    pub fn run_ekf(&mut self, parameters: &str, node: JsValue) -> Result<JsValue, JsError> {
        let node: FilterNode =
            if node.is_undefined() || node.is_null() { FilterNode::default() } else { from_js(node, "node")? };
        let replay = self.session.run_ekf(parameters, &node).map_err(js_error)?;
        to_js(&Timeline::of_ekf_replay(&replay, self.session.recording()))
    }
}

/// Merges a file the user imports into a profile (TOML) and returns the new
/// profile: `kind` is `profile` (rovmap TOML or JSON, replaces it),
/// `robot_localization` (ROS 2 parameter YAML), `overhead_camera` or
/// `rov_camera` (a ROS camera calibration YAML).
#[wasm_bindgen(js_name = importIntoProfile)]
pub fn import_into_profile(profile_toml: &str, kind: &str, text: &str) -> Result<String, JsError> {
    let profile = Profile::from_toml(profile_toml).map_err(js_error)?;
    let kind: ProfileImport = kind.parse().map_err(js_error)?;
    Ok(profile.with_import(kind, text).map_err(js_error)?.to_toml())
}

/// The profile (TOML) with robot_localization's configuration picked as
/// several files (`[[name, text], ...]`: a launch file and the files it
/// includes; the one no other names is the configuration, the rest are kept
/// for it in `ekf_files`).
#[wasm_bindgen(js_name = importRobotLocalizationFiles)]
pub fn import_robot_localization_files(profile_toml: &str, files: JsValue) -> Result<String, JsError> {
    let profile = Profile::from_toml(profile_toml).map_err(js_error)?;
    let files: Vec<(String, String)> = from_js(files, "files")?;
    Ok(profile.with_robot_localization_files(&files).map_err(js_error)?.to_toml())
}

/// The lab's profile (every key at its default), TOML.
#[wasm_bindgen(js_name = defaultProfileToml)]
pub fn default_profile_toml() -> String {
    Profile::default().to_toml()
}

/// The profile (TOML) with one key set: `path` is dotted (`topics.imu`,
/// `segmentation.hue`), `value` its new value (`null` clears an optional
/// key). Unknown keys and wrong types are errors naming the key.
#[wasm_bindgen(js_name = profileWith)]
pub fn profile_with(profile_toml: &str, path: &str, value: JsValue) -> Result<String, JsError> {
    let profile = Profile::from_toml(profile_toml).map_err(js_error)?;
    let value: serde_json::Value = from_js(value, path)?;
    Ok(profile.with_key(path, value).map_err(js_error)?.to_toml())
}

/// Reads a labels file (rovmap-core's one parser: `{litter, rov_checkpoints}`
/// JSON, a list of litter items, or CSV `id,class,x,y`).
#[wasm_bindgen(js_name = parseLabels)]
pub fn parse_labels(text: &str) -> Result<JsValue, JsError> {
    to_js(&formats::parse_labels(text).map_err(js_error)?)
}

/// Writes labels (`{litter, rov_checkpoints}`) as `json` or `csv` (litter only).
#[wasm_bindgen(js_name = writeLabels)]
pub fn write_labels(labels: JsValue, format: &str) -> Result<String, JsError> {
    let labels: formats::Labels = from_js(labels, "labels")?;
    match format {
        "json" => Ok(formats::labels_json(&labels)),
        "csv" => Ok(formats::labels_csv(&labels)),
        other => Err(JsError::new(&format!("unknown labels format `{other}` (json, csv)"))),
    }
}

/// What rovmap does with a file (a robot_localization YAML or launch file, a
/// profile, a camera calibration): `rovmap check`'s report, `{kind, usable,
/// lines}`; or, given a profile instead, with its robot_localization
/// configuration (the files it includes from the profile's `ekf_files`).
#[wasm_bindgen(js_name = checkFile)]
pub fn check_file(text: Option<String>, profile_toml: Option<String>) -> Result<JsValue, JsError> {
    use rovmap_core::pipeline::check::{check_file, check_file_with};
    match (text, profile_toml) {
        (Some(text), None) => to_js(&check_file(&text)),
        (None, Some(toml)) => {
            // The profile's robot_localization configuration, its included files from `ekf_files`.
            let profile = Profile::from_toml(&toml).map_err(js_error)?;
            to_js(&check_file_with(&profile.ekf_parameters, &mut |name| profile.ekf_file(name)))
        }
        _ => Err(JsError::new("checkFile: a file's text, or a profile (TOML), not both")),
    }
}

/// What [`WasmSession::detector_info`] returns.
#[derive(serde::Serialize)]
#[serde(rename_all = "camelCase")]
struct DetectorInfo {
    layout: String,
    input_width: u32,
    input_height: u32,
    classes: Vec<String>,
    notes: Vec<String>,
    ms_per_frame: f64,
    simulated: bool,
}
