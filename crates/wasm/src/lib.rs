//! rovmap in the browser: wasm-bindgen types over rovmap-core, and nothing else.
//!
//! The page's worker holds a [`WasmSession`] (rovmap-core's `Session` over a
//! recording read by byte range through a callback); results cross as typed
//! JS objects (serde-wasm-bindgen), not JSON text. What only the benchmark
//! page calls is in [`bench`].

use wasm_bindgen::prelude::*;

use rovmap_core::detect::{Detector, DetectorOptions};

pub mod bench;
mod session;

pub use session::{
    bag_file_order, check_file, default_profile_toml, import_into_profile, import_robot_localization_files,
    parse_labels, profile_with, write_labels, WasmFrame, WasmSession,
};

fn js_error(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// A value as a plain JS object (maps as objects, `None` as `null`).
fn to_js<T: serde::Serialize + ?Sized>(value: &T) -> Result<JsValue, JsError> {
    value.serialize(&serde_wasm_bindgen::Serializer::json_compatible()).map_err(js_error)
}

/// [`to_js`] with 64-bit integers as BigInt (log times in nanoseconds do
/// not fit a double).
fn to_js_bigints<T: serde::Serialize + ?Sized>(value: &T) -> Result<JsValue, JsError> {
    let serializer = serde_wasm_bindgen::Serializer::json_compatible().serialize_large_number_types_as_bigints(true);
    value.serialize(&serializer).map_err(js_error)
}

/// A JS value read as `T`; errors name `what`.
fn from_js<T: serde::de::DeserializeOwned>(value: JsValue, what: &str) -> Result<T, JsError> {
    serde_wasm_bindgen::from_value(value).map_err(|e| JsError::new(&format!("{what}: {e}")))
}

/// A YOLO detector loaded from ONNX bytes (optimised once, reused).
#[wasm_bindgen]
pub struct WasmDetector {
    pub(crate) detector: Detector,
}

#[wasm_bindgen]
impl WasmDetector {
    /// Loads an ONNX export; optional: `names`, a sidecar class list
    /// (ultralytics data YAML, JSON or one name per line), `imgsz` (`S` or
    /// `H,W`, for a model with a symbolic input size) and `anchors` (a raw
    /// YOLOv5 head's, width-height pairs), as `rovmap --names --imgsz
    /// --anchors` read them.
    #[wasm_bindgen(constructor)]
    pub fn new(
        model: &[u8],
        names: Option<String>,
        imgsz: Option<String>,
        anchors: Option<String>,
    ) -> Result<WasmDetector, JsError> {
        let options =
            DetectorOptions::from_text(names.as_deref(), imgsz.as_deref(), anchors.as_deref()).map_err(js_error)?;
        let detector = Detector::from_onnx(model, options).map_err(js_error)?;
        Ok(WasmDetector { detector })
    }

    /// Class names.
    #[wasm_bindgen(js_name = classNames)]
    pub fn class_names(&self) -> Result<JsValue, JsError> {
        to_js(self.detector.class_names())
    }

    /// The model's input size, `[width, height]` pixels.
    #[wasm_bindgen(js_name = inputSize)]
    pub fn input_size(&self) -> Vec<u32> {
        let (w, h) = self.detector.input_size();
        vec![w, h]
    }
}
