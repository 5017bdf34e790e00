//! YOLO object detection on RGB frames with an ONNX model, run by tract.
//!
//! [`Detector::from_onnx`] takes the bytes of an ultralytics (YOLOv5,
//! YOLOv8, YOLO11, or end-to-end YOLOv10/YOLO26) ONNX export, float32,
//! float16 or int8-quantised, and prepares it once: the input size is fixed
//! (a dynamic export runs at [`DetectorOptions::input_size`], the metadata's
//! `imgsz`, or 640x640), the graph is optimised, and the plan is shared
//! (`Clone` is an `Arc` bump). [`Detector::detect`] then runs ultralytics'
//! inference pipeline on a frame:
//!
//! 1. [`letterbox`] the frame into the model's input size (scale to fit,
//!    centre, pad with grey 114, OpenCV-exact bilinear resize) and scale it to
//!    `[0, 1]` NCHW `f32`;
//! 2. run the model;
//! 3. decode the output ([`OutputLayout`], recognised from its shape) into
//!    candidates scoring above [`DetectionThresholds::confidence`], each with
//!    its best class;
//! 4. [`non_max_suppression`] per class (skipped for end-to-end exports);
//! 5. map the boxes back to the frame and clip them to it.
//!
//! # Conventions
//!
//! * **Frames** are 8-bit RGB (not BGR), interleaved and tightly packed, row
//!   stride `3 * width`; the buffer must be exactly `width * height * 3`
//!   bytes.
//! * **Boxes** are `[x_min, y_min, x_max, y_max]` in pixels of the original
//!   frame with the pixel-edge convention: pixel `(u, v)` covers `[u, u + 1)
//!   x [v, v + 1)`, so a box around that pixel alone is `[u, v, u + 1, v +
//!   1]` and the whole frame is `[0, 0, width, height]` (ultralytics'
//!   `xyxy`).
//! * **Sizes** are `(width, height)` everywhere in this module (ultralytics'
//!   `imgsz` metadata is `[height, width]`).
//! * **Scores** are in `[0, 1]`: the best class score (YOLOv8/11), or
//!   objectness times the best class score (YOLOv5).
//!
//! # Class names
//!
//! From [`DetectorOptions::class_names`] if given, else the model's
//! `metadata_props["names"]` (ultralytics and YOLOv5 write one), else
//! `class0`, `class1`, ... Sidecar files can be read with
//! [`parse_class_names`].
//!
//! # Robustness
//!
//! Nothing here panics on any input: bytes that are not a detector, frames
//! of the wrong size and NaN outputs give a [`DetectorError`] (or, for NaN
//! candidates, are skipped), with a message naming what was expected and
//! what was found.

mod embedded_nms;
mod float16;
mod grid_head;
mod integer_ops;
mod layout;
mod letterbox;
mod model;
mod names;
mod nms;
mod options;

use std::fmt;
use std::sync::Arc;

use thiserror::Error;

pub use grid_head::{GridHead, YOLOX_STRIDES};
pub use integer_ops::{run_integer_ops_as_float, IntegerOps};
pub use layout::OutputLayout;
pub use letterbox::{letterbox, place, InputConvention, Letterbox, LetterboxGeometry, Placement, PAD_VALUE};
pub use model::unfold_inner_axis_softmax;
pub use names::parse_class_names;
pub use nms::{iou, non_max_suppression};
pub use options::{parse_anchors, parse_input_size};

/// Input size used for models with a symbolic height/width when neither
/// [`DetectorOptions::input_size`] nor the metadata's `imgsz` gives one.
pub const DEFAULT_INPUT_SIZE: (u32, u32) = (640, 640);

/// Ultralytics' cap on the candidates that enter NMS (`max_nms`): the
/// highest-scoring ones are kept.
pub const MAX_NMS_CANDIDATES: usize = 30_000;

/// How to load a model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DetectorOptions {
    /// Class names indexed by class id, overriding the model's metadata
    /// (e.g. from a sidecar file through [`parse_class_names`]). Their count
    /// must equal the model's class count.
    pub class_names: Option<Vec<String>>,
    /// `(width, height)` to run a model with a symbolic input size at. `None`
    /// uses the metadata's `imgsz`, else [`DEFAULT_INPUT_SIZE`]. For a model
    /// with a fixed size it must be `None` or that size.
    pub input_size: Option<(u32, u32)>,
    /// The anchors of a raw YOLOv5 head (one whose boxes the graph leaves
    /// on the grid): nine `(width, height)` in input pixels, three per
    /// level, levels in stride order 8, 16, 32 (YOLOv5's `anchors` in its
    /// model yaml). Such a head is refused without them.
    pub anchors: Option<Vec<[f32; 2]>>,
}

/// Filtering applied to the model's candidates (the profile's `[detection]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectionThresholds {
    /// Keep candidates whose score is strictly greater than this, in `[0, 1]`.
    pub confidence: f32,
    /// NMS suppresses a box whose IoU with a higher-scoring box of the same
    /// class is strictly greater than this, in `[0, 1]`.
    pub iou: f32,
    /// At most this many detections are returned (the highest-scoring).
    pub max_detections: usize,
}

impl Default for DetectionThresholds {
    /// Ultralytics' `predict` defaults: confidence 0.25, IoU 0.45 (YOLOv5's
    /// `detect.py`; ultralytics' own `predict` uses 0.7), 300 detections.
    fn default() -> Self {
        DetectionThresholds { confidence: 0.25, iou: 0.45, max_detections: 300 }
    }
}

/// One detected object.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    /// `[x_min, y_min, x_max, y_max]` in original-frame pixels, pixel-edge
    /// convention (see the [module documentation](self)).
    pub bbox: [f64; 4],
    /// Confidence in `[0, 1]`.
    pub score: f32,
    /// Index into [`Detector::class_names`].
    pub class_id: usize,
}

/// Everything that can go wrong loading a model or detecting.
#[derive(Clone, Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum DetectorError {
    /// The bytes are not a (complete) ONNX protobuf.
    #[error("not an ONNX model: {reason} (truncated, or not an .onnx file?)")]
    NotOnnx {
        /// What the protobuf decoder or the graph check said.
        reason: String,
    },
    /// tract could not load, analyse or optimise the graph.
    #[error("the ONNX model could not be {stage}: {reason}")]
    Model {
        /// `"loaded"`, `"analysed"` or `"optimised"`.
        stage: &'static str,
        /// tract's error chain.
        reason: String,
    },
    /// The graph does not have exactly one input.
    #[error("the model has {found} inputs ({names}); a YOLO detector has exactly one, the image [1, 3, H, W]")]
    InputCount {
        /// Number of graph inputs (initialisers excluded).
        found: usize,
        /// Their names, comma-separated.
        names: String,
    },
    /// The input is not `[1, 3, H, W]`.
    #[error("input `{name}` has shape {shape}; a YOLO detector takes [1, 3, H, W] (NCHW): {reason}")]
    InputShape {
        /// The input's name.
        name: String,
        /// Its declared shape, symbolic dimensions by name.
        shape: String,
        /// Which dimension is wrong.
        reason: String,
    },
    /// The input's element type is not a float.
    #[error("input `{name}` has element type {found}; a YOLO detector takes float32 or float16")]
    InputType {
        /// The input's name.
        name: String,
        /// The ONNX element type found.
        found: String,
    },
    /// A loading option given as text is malformed (`imgsz`, `anchors`).
    #[error("{0}")]
    Options(String),
    /// The requested input size cannot be used.
    #[error("input size {width}x{height}: {reason}")]
    InputSize {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
        /// Why it cannot be used.
        reason: String,
    },
    /// The model is not a detector (e.g. a classifier) or an unknown kind.
    #[error("output `{name}` has shape {shape}; a YOLO detector outputs [1, 4+nc, N] (YOLOv8/11) or [1, N, 5+nc] (YOLOv5){detail}")]
    NotADetector {
        /// The output's name.
        name: String,
        /// Its shape at the input size used.
        shape: String,
        /// More specific context (may be empty).
        detail: String,
    },
    /// The output's boxes are not in input pixels: a head whose box
    /// decoding is not in the graph.
    #[error(
        "the model's boxes are not in input pixels: on a grey frame its box centres reach only ({cx:.2}, {cy:.2}) \
         of the {width}x{height} input, where a decoded head's anchors span it. Its boxes are normalised (0-1) or \
         grid offsets left undecoded (a YOLOv5-Lite export?); rovmap reads heads that decode boxes to input \
         pixels, as ultralytics' exports do, and decodes YOLOX's own grids (rows over strides 8, 16, 32) itself: \
         export with the box decoding inside the graph"
    )]
    Undecoded {
        /// The largest box centre found.
        cx: f32,
        /// The largest box centre found.
        cy: f32,
        /// Model input width.
        width: u32,
        /// Model input height.
        height: u32,
    },
    /// A raw YOLOv5 head (boxes left on the grid) without its anchors.
    #[error(
        "the model's rows are a raw YOLOv5 head: three anchors per cell of the stride 8, 16 and 32 grids, boxes \
         left on the grid (values 0-1), which decode only with the anchors it was trained with; {given} anchors \
         given, expected nine (width, height) in input pixels, three per stride (YOLOv5's `anchors` in its model \
         yaml, e.g. 10,13 16,30 33,23 30,61 62,45 59,119 116,90 156,198 373,326 for the defaults), or export with \
         the Detect layer's decoding in the graph"
    )]
    Anchors {
        /// How many anchors were given.
        given: usize,
    },
    /// The metadata says the model is for another task.
    #[error("the model's metadata says task `{task}`; only detection models (task `detect`) can be decoded")]
    Task {
        /// The metadata's `task`.
        task: String,
    },
    /// The number of class names disagrees with the model.
    #[error("{origin} has {given} class names, but output `{output}` of shape {shape} has {expected} classes")]
    ClassCount {
        /// Where the names came from.
        origin: &'static str,
        /// How many names there are.
        given: usize,
        /// How many classes the output has.
        expected: usize,
        /// The output's name.
        output: String,
        /// The output's shape.
        shape: String,
    },
    /// Class-name text could not be parsed.
    #[error("class names could not be parsed: {reason}")]
    ClassNames {
        /// What is wrong, where.
        reason: String,
    },
    /// The model's `names` metadata could not be parsed.
    #[error(
        "the model's metadata `names` could not be parsed ({reason}); pass DetectorOptions::class_names to override it"
    )]
    MetadataNames {
        /// The parser's complaint.
        reason: String,
    },
    /// A frame (or letterbox target) with no pixels.
    #[error("image is {width}x{height}; expected at least 1x1")]
    EmptyImage {
        /// Width given.
        width: u32,
        /// Height given.
        height: u32,
    },
    /// The pixel buffer's length does not match the frame size.
    #[error("rgb buffer has {found} bytes; a {width}x{height} RGB image needs width * height * 3 = {expected}")]
    PixelBuffer {
        /// Width given.
        width: u32,
        /// Height given.
        height: u32,
        /// `width * height * 3` (`usize::MAX` if that overflows).
        expected: usize,
        /// Length of the buffer.
        found: usize,
    },
    /// [`Detector::run_raw`] got a tensor of the wrong length.
    #[error(
        "input tensor has {found} values; the model takes [1, 3, {height}, {width}] = {expected} f32 values (NCHW)"
    )]
    RawInput {
        /// Values expected.
        expected: usize,
        /// Values given.
        found: usize,
        /// Model input width.
        width: u32,
        /// Model input height.
        height: u32,
    },
    /// tract failed while running the model.
    #[error("inference failed: {reason}")]
    Inference {
        /// tract's error chain.
        reason: String,
    },
    /// A threshold is NaN or outside `[0, 1]`.
    #[error("thresholds.{name} is {value}; expected a number in [0, 1]")]
    Threshold {
        /// `"confidence"` or `"iou"`.
        name: &'static str,
        /// The value given.
        value: f32,
    },
}

/// A loaded, optimised YOLO detector. Cheap to clone (shared plan); `Send +
/// Sync`, so clones can run on several threads at once.
#[derive(Clone)]
pub struct Detector {
    inner: Arc<model::Model>,
}

impl fmt::Debug for Detector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Detector")
            .field("input", &self.inner.input_name)
            .field("input_size", &self.input_size())
            .field("output", &self.inner.output_name)
            .field("layout", &self.inner.layout)
            .field("class_names", &self.inner.class_names.len())
            .finish_non_exhaustive()
    }
}

impl Detector {
    /// Loads an ONNX export from its bytes (see the [module
    /// documentation](self)). The model is parsed, checked, sized and
    /// optimised here, once.
    ///
    /// # Errors
    ///
    /// [`DetectorError::NotOnnx`] for bytes that are not ONNX;
    /// [`DetectorError::InputCount`], [`DetectorError::InputShape`],
    /// [`DetectorError::InputType`], [`DetectorError::InputSize`] for inputs
    /// that are not one `[1, 3, H, W]` float image (or a size that does not
    /// fit); [`DetectorError::NotADetector`] or [`DetectorError::Task`] for
    /// other kinds of model; [`DetectorError::ClassCount`] or
    /// [`DetectorError::MetadataNames`] for names that do not fit;
    /// [`DetectorError::Model`] if tract cannot load or optimise the graph.
    pub fn from_onnx(model_bytes: &[u8], options: DetectorOptions) -> Result<Detector, DetectorError> {
        Ok(Detector { inner: Arc::new(model::Model::load(model_bytes, options)?) })
    }

    /// Class names indexed by class id.
    pub fn class_names(&self) -> &[String] {
        &self.inner.class_names
    }

    /// `(width, height)` the model runs at: frames are letterboxed to it.
    pub fn input_size(&self) -> (u32, u32) {
        (self.inner.input_width, self.inner.input_height)
    }

    /// The integer products (`ConvInteger`, `MatMulInteger`) of a
    /// dynamically quantised model that run as float ones, and any left.
    pub fn integer_ops(&self) -> &IntegerOps {
        &self.inner.integer_ops
    }

    /// Whether the model was exported in float16 and runs widened to
    /// float32 (its weights' float16 values, float32 arithmetic).
    pub fn float16_widened(&self) -> bool {
        self.inner.float16_widened
    }

    /// What rovmap does to run this model as exported, one sentence each
    /// (empty for a plain float32 ultralytics export): for a model summary.
    pub fn notes(&self) -> Vec<String> {
        let m = &self.inner;
        let mut notes = Vec::new();
        if m.integer_ops.rewritten > 0 {
            notes
                .push(format!("integer-quantised: its {} integer products run as float ones", m.integer_ops.rewritten));
        }
        notes.extend(m.integer_ops.left.iter().map(|left| format!("{left}: on tract's (slow) integer kernels")));
        if m.float16_widened {
            notes.push("float16: its float16 weights run in float32 arithmetic".to_owned());
        }
        if m.corner_boxes {
            notes.push(
                "nms=True: cut before its NonMaxSuppression; rovmap's NMS runs with the profile's thresholds"
                    .to_owned(),
            );
        }
        match &m.grid {
            Some(GridHead::Yolox) => {
                notes.push("YOLOX: boxes decoded on its stride 8/16/32 grids; input BGR 0-255, top-left".to_owned())
            }
            Some(GridHead::YoloV5 { .. }) => {
                notes.push("raw YOLOv5 head: boxes decoded on its grids with the given anchors".to_owned())
            }
            None => {}
        }
        if m.input.placement == Placement::Stretched {
            notes.push("RT-DETR: frames stretched to the input, one detection per query, no NMS".to_owned());
        }
        notes
    }

    /// The layout of the model's detection output.
    pub fn layout(&self) -> OutputLayout {
        self.inner.layout
    }

    /// Shape of the tensor [`run_raw`](Self::run_raw) returns.
    pub fn output_shape(&self) -> [usize; 3] {
        self.inner.layout.output_shape()
    }

    /// Where a `width x height` frame goes inside the model input.
    ///
    /// # Errors
    ///
    /// [`DetectorError::EmptyImage`] for a zero size.
    pub fn letterbox_geometry(&self, width: u32, height: u32) -> Result<LetterboxGeometry, DetectorError> {
        LetterboxGeometry::placed(width, height, self.input_size(), self.inner.input.placement)
    }

    /// How frames become model input: placement, channel order, scale
    /// ([`InputConvention::ULTRALYTICS`]; [`InputConvention::STRETCHED`] for
    /// RT-DETR; [`InputConvention::YOLOX`] for a YOLOX head).
    pub fn input_convention(&self) -> InputConvention {
        self.inner.input
    }

    /// The head whose boxes rovmap decodes on the grid (YOLOX, raw
    /// YOLOv5 with the given anchors), if the graph does not.
    pub fn grid_head(&self) -> Option<&GridHead> {
        self.inner.grid.as_ref()
    }

    /// The model input [`detect`](Self::detect) makes of an RGB frame (see
    /// [`input_convention`](Self::input_convention)), NCHW `f32`, for
    /// [`run_raw`](Self::run_raw).
    ///
    /// # Errors
    ///
    /// As [`detect`](Self::detect) for a bad frame.
    pub fn model_input(&self, rgb: &[u8], width: u32, height: u32) -> Result<Vec<f32>, DetectorError> {
        Ok(self.placed(rgb, width, height)?.to_nchw(&self.inner.input))
    }

    /// The frame placed in the model input as the model's convention says.
    fn placed(&self, rgb: &[u8], width: u32, height: u32) -> Result<Letterbox, DetectorError> {
        place(rgb, width, height, self.input_size(), self.inner.input.placement)
    }

    /// Detects objects in an RGB frame: letterbox, model, decode, NMS, map
    /// back (see the [module documentation](self)). Detections are sorted by
    /// decreasing score.
    ///
    /// # Errors
    ///
    /// [`DetectorError::Threshold`] for a NaN or out-of-range threshold,
    /// [`DetectorError::EmptyImage`] / [`DetectorError::PixelBuffer`] for a
    /// bad frame, [`DetectorError::Inference`] if tract fails.
    pub fn detect(
        &self,
        rgb: &[u8],
        width: u32,
        height: u32,
        thresholds: &DetectionThresholds,
    ) -> Result<Vec<Detection>, DetectorError> {
        for (name, value) in [("confidence", thresholds.confidence), ("iou", thresholds.iou)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(DetectorError::Threshold { name, value });
            }
        }
        let boxed = self.placed(rgb, width, height)?;
        let output = self.inner.run(boxed.to_nchw(&self.inner.input))?;
        let layout = self.inner.layout;
        let mut candidates =
            layout.candidates(&output, thresholds.confidence, Some(self.inner.class_names.len()), self.input_size());
        let mut detections = if layout.is_nms_free() {
            candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
            candidates.truncate(thresholds.max_detections);
            candidates
        } else {
            if candidates.len() > MAX_NMS_CANDIDATES {
                candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
                candidates.truncate(MAX_NMS_CANDIDATES);
            }
            non_max_suppression(&candidates, thresholds.iou, thresholds.max_detections)
        };
        for detection in &mut detections {
            detection.bbox = boxed.geometry.source_box_from_letterbox(detection.bbox);
        }
        Ok(detections)
    }

    /// Runs the model on a ready `[1, 3, H, W]` NCHW `f32` input (H, W from
    /// [`input_size`](Self::input_size)) and returns the detection output,
    /// row-major, of shape [`output_shape`](Self::output_shape). For checks
    /// against other runtimes.
    ///
    /// # Errors
    ///
    /// [`DetectorError::RawInput`] for a wrong length,
    /// [`DetectorError::Inference`] if tract fails.
    pub fn run_raw(&self, input_nchw: &[f32]) -> Result<Vec<f32>, DetectorError> {
        let (width, height) = self.input_size();
        let expected = 3 * width as usize * height as usize;
        if input_nchw.len() != expected {
            return Err(DetectorError::RawInput { expected, found: input_nchw.len(), width, height });
        }
        self.inner.run(input_nchw.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detector_is_send_sync_clone() {
        fn check<T: Send + Sync + Clone>() {}
        check::<Detector>();
    }

    #[test]
    fn default_thresholds() {
        let t = DetectionThresholds::default();
        assert_eq!((t.confidence, t.iou, t.max_detections), (0.25, 0.45, 300));
    }

    #[test]
    fn error_messages_name_expected_and_found() {
        let e = DetectorError::NotADetector { name: "logits".into(), shape: "[1, 1000]".into(), detail: String::new() };
        assert_eq!(
            e.to_string(),
            "output `logits` has shape [1, 1000]; a YOLO detector outputs [1, 4+nc, N] (YOLOv8/11) or [1, N, 5+nc] (YOLOv5)"
        );
        let e = DetectorError::PixelBuffer { width: 2, height: 2, expected: 12, found: 11 };
        assert_eq!(e.to_string(), "rgb buffer has 11 bytes; a 2x2 RGB image needs width * height * 3 = 12");
        assert_eq!(
            DetectorError::EmptyImage { width: 0, height: 0 }.to_string(),
            "image is 0x0; expected at least 1x1"
        );
    }
}
