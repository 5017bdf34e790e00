//! rovmap in the browser: wasm-bindgen types over rovmap-core, and nothing else.
//!
//! The page's worker reads the recording by byte range through a callback
//! ([`WasmSession`]); everything is computed by the same core functions the
//! CLI calls.

use wasm_bindgen::prelude::*;

use rovmap_core::detect::{DetectionThresholds, Detector, DetectorOptions};
use rovmap_core::pipeline::roles::candidate_roles;
use rovmap_core::recording::{Access, Recording};

mod session;

pub use session::{default_profile_toml, import_into_profile, profile_with, WasmFrame, WasmSession};

fn js_error(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// Topics, types, counts, roles, time span and how the file was read, as JSON.
fn info_json(r: &Recording) -> String {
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
        "start": r.start_nanos as f64 * 1e-9,
        "end": r.end_nanos as f64 * 1e-9,
        "message_count": r.message_count,
        "access": access,
        "channels": channels,
        "warnings": r.warnings,
    })
    .to_string()
}

/// Decodes a JPEG or PNG (as a `sensor_msgs/CompressedImage`'s payload is
/// decoded in the replay) to a frame: for timing rovmap's decoder.
#[wasm_bindgen(js_name = decodeImage)]
pub fn decode_image(encoded: &[u8]) -> Result<session::WasmFrame, JsError> {
    let image = rovmap_core::msgs::CompressedImage { data: encoded.to_vec(), ..Default::default() };
    let frame = image.to_rgb().map_err(js_error)?;
    Ok(session::WasmFrame::from_rgb(frame))
}

/// A YOLO detector loaded from ONNX bytes (optimised once, reused).
#[wasm_bindgen]
pub struct WasmDetector {
    pub(crate) detector: Detector,
}

#[wasm_bindgen]
impl WasmDetector {
    /// Loads an ONNX export; `names` (optional) is a sidecar class list
    /// (ultralytics data YAML, JSON or one name per line).
    #[wasm_bindgen(constructor)]
    pub fn new(model: &[u8], names: Option<String>) -> Result<WasmDetector, JsError> {
        let class_names =
            names.map(|text| rovmap_core::detect::parse_class_names(&text)).transpose().map_err(js_error)?;
        let detector =
            Detector::from_onnx(model, DetectorOptions { class_names, ..Default::default() }).map_err(js_error)?;
        Ok(WasmDetector { detector })
    }

    /// Class names, JSON array.
    #[wasm_bindgen(js_name = classNamesJson)]
    pub fn class_names_json(&self) -> String {
        serde_json::to_string(self.detector.class_names()).unwrap_or_default()
    }

    /// The model's input size, `[width, height]` pixels.
    #[wasm_bindgen(js_name = inputSize)]
    pub fn input_size(&self) -> Vec<u32> {
        let (w, h) = self.detector.input_size();
        vec![w, h]
    }

    /// The model's forward pass alone on an NCHW `[1, 3, h, w]` tensor: its
    /// first output, flat (benchmarks; no letterbox, no decoding).
    #[wasm_bindgen(js_name = runRaw)]
    pub fn run_raw(&self, input_nchw: &[f32]) -> Result<Vec<f32>, JsError> {
        self.detector.run_raw(input_nchw).map_err(js_error)
    }

    /// Detects in an encoded image (JPEG, PNG): JSON `{width, height,
    /// detections: [{class_id, class, score, bbox}]}`, boxes in the image's
    /// pixels (edges).
    #[wasm_bindgen(js_name = detectEncodedJson)]
    pub fn detect_encoded_json(&self, encoded: &[u8], confidence: f32, iou: f32) -> Result<String, JsError> {
        let image =
            image::load_from_memory(encoded).map_err(|e| js_error(format!("cannot decode the image: {e}")))?.to_rgb8();
        self.detect_rgb_json(image.as_raw(), image.width(), image.height(), confidence, iou)
    }

    /// Detects in a packed RGB buffer (`width * height * 3` bytes), as
    /// [`detect_encoded_json`](Self::detect_encoded_json).
    #[wasm_bindgen(js_name = detectRgbJson)]
    pub fn detect_rgb_json(
        &self,
        rgb: &[u8],
        width: u32,
        height: u32,
        confidence: f32,
        iou: f32,
    ) -> Result<String, JsError> {
        let thresholds = DetectionThresholds { confidence, iou, ..Default::default() };
        let detections = self.detector.detect(rgb, width, height, &thresholds).map_err(js_error)?;
        let listed: Vec<serde_json::Value> = detections
            .iter()
            .map(|d| serde_json::json!({"class_id": d.class_id, "class": self.detector.class_names().get(d.class_id), "score": d.score, "bbox": d.bbox}))
            .collect();
        Ok(serde_json::json!({"width": width, "height": height, "detections": listed}).to_string())
    }
}
