//! What only the benchmark page (`www/bench.html`, `www/bench-worker.js`)
//! calls: the same core calls `rovmap-bench stages` times natively, on the
//! recording's own frames. Not used by the product page.

use wasm_bindgen::prelude::*;

use rovmap_core::detect::DetectionThresholds;

use crate::session::{nanos_from_secs, WasmFrame, WasmSession};
use crate::{js_error, to_js, WasmDetector};

/// Decodes a JPEG or PNG (as a `sensor_msgs/CompressedImage`'s payload is
/// decoded in the replay) to a frame: for timing rovmap's decoder.
#[wasm_bindgen(js_name = decodeImage)]
pub fn decode_image(encoded: &[u8]) -> Result<WasmFrame, JsError> {
    let image = rovmap_core::msgs::CompressedImage { data: encoded.to_vec(), ..Default::default() };
    Ok(WasmFrame::from_rgb(image.to_rgb().map_err(js_error)?))
}

#[wasm_bindgen]
impl WasmSession {
    /// The compressed image (JPEG/PNG bytes, undecoded) [`frame`](Self::frame)
    /// would decode: for timing decoders on the recording's own frames.
    #[wasm_bindgen(js_name = compressedImage)]
    pub fn compressed_image(&mut self, topic: &str, log_time: f64) -> Result<Vec<u8>, JsError> {
        Ok(self.session.compressed_image(topic, nanos_from_secs(log_time)).map_err(js_error)?.data)
    }

    /// Reads every message of the recording in log-time order (chunks
    /// inflated, nothing decoded): `{messages, payload_bytes}`. The "full
    /// read" of the benchmark harness.
    #[wasm_bindgen(js_name = readAll)]
    pub fn read_all(&mut self) -> Result<JsValue, JsError> {
        let recording = self.session.recording().clone();
        let (messages, payload_bytes) = recording.read_all(self.session.source_mut()).map_err(js_error)?;
        to_js(&serde_json::json!({ "messages": messages, "payload_bytes": payload_bytes }))
    }

    /// Where the last replay's time went, stage by stage, each stage run alone
    /// over the whole recording on this worker's one thread (seconds; the
    /// same calls `rovmap-bench stages` times natively: rovmap-stage-profile).
    #[wasm_bindgen(js_name = replayStages)]
    pub fn replay_stages(&mut self) -> Result<JsValue, JsError> {
        let offset = self.session.replay().map_err(js_error)?.yaw_offset.applied_deg;
        let setup = self.session.setup().map_err(js_error)?.clone();
        let detector = self.session.detector().cloned().ok_or_else(|| JsError::new("no detector loaded"))?;
        let recording = self.session.recording().clone();
        // The worker's `performance.now()` (microseconds; `Date.now()` counts
        // whole milliseconds, too coarse for a frame's segmentation).
        let global = js_sys::global();
        let performance =
            js_sys::Reflect::get(&global, &"performance".into()).map_err(|_| JsError::new("no performance"))?;
        let now: js_sys::Function = js_sys::Reflect::get(&performance, &"now".into())
            .ok()
            .and_then(|f| f.dyn_into().ok())
            .ok_or_else(|| JsError::new("no performance.now"))?;
        let clock = || now.call0(&performance).ok().and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        let stages = rovmap_stage_profile::replay_stages(
            &recording,
            self.session.source_mut(),
            &setup,
            &detector,
            offset,
            &clock,
        )
        .map_err(js_error)?;
        to_js(&stages)
    }

    /// Runs the session's detector on a frame with the profile's thresholds;
    /// returns the number of boxes (the benchmark page times this call).
    #[wasm_bindgen(js_name = detectFrame)]
    pub fn detect_frame(&self, frame: &WasmFrame) -> Result<usize, JsError> {
        let thresholds = self.session.setup().map_err(js_error)?.profile.detection;
        let detector = self.session.detector().ok_or_else(|| JsError::new("no detector loaded"))?;
        let f = &frame.frame;
        Ok(detector.detect(&f.data, f.width, f.height, &thresholds).map_err(js_error)?.len())
    }
}

#[wasm_bindgen]
impl WasmDetector {
    /// The model's forward pass alone on an NCHW `[1, 3, h, w]` tensor: its
    /// first output, flat (no letterbox, no decoding).
    #[wasm_bindgen(js_name = runRaw)]
    pub fn run_raw(&self, input_nchw: &[f32]) -> Result<Vec<f32>, JsError> {
        self.detector.run_raw(input_nchw).map_err(js_error)
    }

    /// Detects in an encoded image (JPEG, PNG): `{width, height, detections:
    /// [{class_id, class, score, bbox}]}`, boxes in the image's pixels (edges).
    #[wasm_bindgen(js_name = detectEncoded)]
    pub fn detect_encoded(&self, encoded: &[u8], confidence: f32, iou: f32) -> Result<JsValue, JsError> {
        let image =
            rovmap_core::msgs::decode_image(encoded).map_err(|e| js_error(format!("cannot decode the image: {e}")))?;
        let thresholds = DetectionThresholds { confidence, iou, ..Default::default() };
        let (width, height) = (image.width, image.height);
        let detections = self.detector.detect(&image.data, width, height, &thresholds).map_err(js_error)?;
        let names = self.detector.class_names();
        let listed: Vec<serde_json::Value> = detections
            .iter()
            .map(|d| serde_json::json!({"class_id": d.class_id, "class": names.get(d.class_id), "score": d.score, "bbox": d.bbox}))
            .collect();
        to_js(&serde_json::json!({"width": width, "height": height, "detections": listed}))
    }
}
