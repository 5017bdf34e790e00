//! rovmap in the browser: wasm-bindgen types over rovmap-core, and nothing else.
//!
//! The page (or its worker) hands over the recording's bytes; everything is
//! computed by the same core functions the CLI calls.

use wasm_bindgen::prelude::*;

use rovmap_core::ekf::config::EkfConfig;
use rovmap_core::ekf::filter::index::*;
use rovmap_core::detect::{DetectionThresholds, Detector, DetectorOptions};
use rovmap_core::evaluation::litter_boxes::litter_boxes_from_metadata;
use rovmap_core::evaluation::litter_map::{ground_truth_from_json, ground_truth_from_metadata};
use rovmap_core::evaluation::pose_rmse;
use rovmap_core::pipeline::{self, engine::replay, engine::replay_pose, export, profile::Profile, report::build_report, roles::candidate_roles};
use rovmap_core::recording::{Access, MemorySource, Recording};

fn js_error(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// A YOLO detector loaded from ONNX bytes (optimised once, reused).
#[wasm_bindgen]
pub struct WasmDetector {
    detector: Detector,
}

#[wasm_bindgen]
impl WasmDetector {
    /// Loads an ONNX export; `names` (optional) is a sidecar class list
    /// (ultralytics data YAML, JSON or one name per line).
    #[wasm_bindgen(constructor)]
    pub fn new(model: &[u8], names: Option<String>) -> Result<WasmDetector, JsError> {
        let class_names = names.map(|text| rovmap_core::detect::parse_class_names(&text)).transpose().map_err(js_error)?;
        let detector = Detector::from_onnx(model, DetectorOptions { class_names, ..Default::default() }).map_err(js_error)?;
        Ok(WasmDetector { detector })
    }

    /// Class names, JSON array.
    #[wasm_bindgen(js_name = classNamesJson)]
    pub fn class_names_json(&self) -> String {
        serde_json::to_string(self.detector.class_names()).unwrap_or_default()
    }

    /// Detects in an encoded image (JPEG, PNG): JSON `{width, height,
    /// detections: [{class_id, class, score, bbox}]}`, boxes in the image's
    /// pixels (edges).
    #[wasm_bindgen(js_name = detectEncodedJson)]
    pub fn detect_encoded_json(&self, encoded: &[u8], confidence: f32, iou: f32) -> Result<String, JsError> {
        let image = image::load_from_memory(encoded).map_err(|e| js_error(format!("cannot decode the image: {e}")))?.to_rgb8();
        self.detect_rgb_json(image.as_raw(), image.width(), image.height(), confidence, iou)
    }

    /// Detects in a packed RGB buffer (`width * height * 3` bytes), as
    /// [`detect_encoded_json`](Self::detect_encoded_json).
    #[wasm_bindgen(js_name = detectRgbJson)]
    pub fn detect_rgb_json(&self, rgb: &[u8], width: u32, height: u32, confidence: f32, iou: f32) -> Result<String, JsError> {
        let thresholds = DetectionThresholds { confidence, iou, ..Default::default() };
        let detections = self.detector.detect(rgb, width, height, &thresholds).map_err(js_error)?;
        let listed: Vec<serde_json::Value> = detections
            .iter()
            .map(|d| serde_json::json!({"class_id": d.class_id, "class": self.detector.class_names().get(d.class_id), "score": d.score, "bbox": d.bbox}))
            .collect();
        Ok(serde_json::json!({"width": width, "height": height, "detections": listed}).to_string())
    }
}

/// An opened recording held in memory.
#[wasm_bindgen]
pub struct WasmRecording {
    bytes: Vec<u8>,
    recording: Recording,
}

#[wasm_bindgen]
impl WasmRecording {
    /// Opens a recording from its bytes (summary and index, or a scan).
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: Vec<u8>) -> Result<WasmRecording, JsError> {
        let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {})
            .map_err(|e| JsError::new(&e.to_string()))?;
        Ok(WasmRecording { bytes, recording })
    }

    /// Topics, types, counts, roles and how the file was read, as JSON.
    #[wasm_bindgen(js_name = infoJson)]
    pub fn info_json(&self) -> String {
        let r = &self.recording;
        let channels: Vec<_> = r
            .channels
            .values()
            .map(|c| {
                serde_json::json!({
                    "topic": c.topic,
                    "type": c.schema_name,
                    "encoding": format!("{}/{}", c.schema_encoding, c.message_encoding),
                    "count": c.message_count,
                    "roles": candidate_roles(&c.schema_name).iter().map(|role| role.describe()).collect::<Vec<_>>(),
                })
            })
            .collect();
        let access = match &r.access {
            Access::Indexed => serde_json::json!({ "indexed": true }),
            Access::Scanned(s) => serde_json::json!({
                "indexed": false, "reason": s.reason, "recovered_bytes": s.recovered_bytes,
                "file_bytes": s.file_bytes, "stopped": s.stopped,
            }),
        };
        serde_json::json!({
            "size_bytes": r.size_bytes,
            "duration_secs": r.duration_secs(),
            "message_count": r.message_count,
            "access": access,
            "channels": channels,
            "warnings": r.warnings,
        })
        .to_string()
    }

    /// Runs robot_localization's EKF (ROS 2 parameter YAML) and returns the
    /// trajectory as TUM text.
    #[wasm_bindgen(js_name = runEkfTum)]
    pub fn run_ekf_tum(&self, parameters_yaml: &str) -> Result<String, JsError> {
        let config = EkfConfig::from_ros_yaml(parameters_yaml, None).map_err(|e| JsError::new(&e.to_string()))?;
        let replay = pipeline::replay_ekf(&self.recording, &mut MemorySource(&self.bytes), config, &mut |_, _| {})
            .map_err(|e| JsError::new(&e.to_string()))?;
        Ok(export::tum(&replay.trajectory))
    }

    /// Runs the pose pipeline (overhead camera + IMU + barometer -> EKF) with a
    /// profile (TOML; empty: the lab's) and returns JSON: the trajectory, the
    /// ground truth, the RMSE against it and the counts.
    #[wasm_bindgen(js_name = replayPoseJson)]
    pub fn replay_pose_json(&self, profile_toml: &str) -> Result<String, JsError> {
        let profile = Profile::from_toml(profile_toml).map_err(|e| JsError::new(&e.to_string()))?;
        let replay = replay_pose(&self.recording, &mut MemorySource(&self.bytes), profile, &mut |_, _| {})
            .map_err(|e| JsError::new(&e.to_string()))?;
        let rmse = pose_rmse(&replay.trajectory, &replay.ground_truth, 1.0);
        let trajectory: Vec<[f64; 5]> =
            replay.trajectory.iter().map(|s| [s.stamp_secs, s.state[X], s.state[Y], s.state[Z], s.state[YAW]]).collect();
        let truth: Vec<[f64; 5]> =
            replay.ground_truth.iter().map(|g| [g.stamp_secs, g.position[0], g.position[1], g.position[2], g.rpy[2]]).collect();
        let c = &replay.counts;
        Ok(serde_json::json!({
            "trajectory": trajectory,
            "truth": truth,
            "rmse": rmse,
            "counts": {
                "overhead_frames": c.overhead_frames, "patch_found": c.patch_found, "patch_lost": c.patch_lost,
                "fixes_used": c.fixes_used, "fixes_rejected_jump": c.fixes_rejected_jump, "depth_used": c.depth_used,
            },
            "warnings": replay.warnings,
        })
        .to_string())
    }

    /// The full pipeline (pose, detections, tracks, both maps) with a profile
    /// (TOML; empty: the lab's) and a detector; `truth_json` (optional)
    /// overrides the recording's litter ground truth. Returns the report
    /// `rovmap process` writes, as JSON.
    #[wasm_bindgen(js_name = processJson)]
    pub fn process_json(&self, profile_toml: &str, detector: &WasmDetector, truth_json: Option<String>) -> Result<String, JsError> {
        let profile = Profile::from_toml(profile_toml).map_err(js_error)?;
        let truth = match truth_json {
            Some(text) => Some(ground_truth_from_json(&text).map_err(js_error)?),
            None => ground_truth_from_metadata(&self.recording.metadata).ok(),
        };
        let boxes = litter_boxes_from_metadata(&self.recording.metadata);
        let result = replay(&self.recording, &mut MemorySource(&self.bytes), profile.clone(), Some(std::sync::Arc::new(detector.detector.clone())), &mut |_, _| {})
            .map_err(js_error)?;
        let report = build_report(&result, &profile, detector.detector.class_names(), truth.as_deref(), boxes.as_deref());
        serde_json::to_string(&report).map_err(js_error)
    }
}
