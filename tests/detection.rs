//! YOLO detection end to end: the tiny models of
//! `tools/detector_test_models.py` (`fixtures/detector/test_models/`) loaded
//! through `Detector::from_onnx`, their raw outputs against onnxruntime's,
//! boxes in original-frame pixels, NMS, class names, input sizes, and every
//! kind of bad input as an error (never a panic); `letterbox` against
//! ultralytics' `LetterBox` (`tools/letterbox_reference.py`,
//! `fixtures/detector/letterbox/`); and the lab's litter detector
//! (`fixtures/detector/litter.onnx`).
//!
//! The test models share one head on a stride-8 grid (see the script): an 8x8
//! cell of pure red makes its anchor fire class 0 (`red`) with score
//! `sigmoid(10)` and a 16x16 box centred on the cell, pure green class 1; grey
//! padding and black fire nothing.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use rovmap_core::detect::{
    letterbox, non_max_suppression, parse_class_names, Detection, DetectionThresholds, Detector, DetectorError,
    DetectorOptions, OutputLayout, PAD_VALUE,
};

/// `sigmoid(10)`: the score of a pure red (green) cell for class red (green).
const FULL_SCORE: f32 = 0.999_954_6;

/// Model-input pixels per anchor cell.
const CELL: u32 = 8;

fn repo_path(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(relative)
}

fn model_bytes(name: &str) -> Vec<u8> {
    let path = repo_path("fixtures/detector/test_models").join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn load_with(name: &str, options: DetectorOptions) -> Result<Detector, DetectorError> {
    Detector::from_onnx(&model_bytes(name), options)
}

fn load(name: &str) -> Detector {
    load_with(name, DetectorOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn reference() -> serde_json::Value {
    let path = repo_path("fixtures/detector/test_models/reference.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("reference.json is JSON")
}

/// The script's fixed NCHW input for a `width x height` model input.
fn reference_input(width: u32, height: u32, red_cell: (u32, u32), green_cell: (u32, u32)) -> Vec<f32> {
    let (w, h) = (width as usize, height as usize);
    let mut x = vec![0.0f32; 3 * w * h];
    for c in 0..3 {
        for y in 0..h {
            for col in 0..w {
                x[(c * h + y) * w + col] = ((31 * c + 7 * y + 3 * col) % 256) as f32 / 255.0;
            }
        }
    }
    for ((row, cell_col), colour) in [(red_cell, [1.0, 0.0, 0.0]), (green_cell, [0.0, 1.0, 0.0])] {
        for (c, value) in colour.into_iter().enumerate() {
            for y in row * CELL..(row + 1) * CELL {
                for col in cell_col * CELL..(cell_col + 1) * CELL {
                    x[(c * h + y as usize) * w + col as usize] = value;
                }
            }
        }
    }
    x
}

/// A black RGB frame.
fn frame(width: u32, height: u32) -> Vec<u8> {
    vec![0; (width * height * 3) as usize]
}

/// Paints `[x0, x1) x [y0, y1)` of an RGB frame.
fn paint(rgb: &mut [u8], width: u32, (x0, y0, x1, y1): (u32, u32, u32, u32), colour: [u8; 3]) {
    for y in y0..y1 {
        for x in x0..x1 {
            let i = ((y * width + x) * 3) as usize;
            rgb[i..i + 3].copy_from_slice(&colour);
        }
    }
}

fn thresholds(confidence: f32, iou: f32) -> DetectionThresholds {
    DetectionThresholds { confidence, iou, ..DetectionThresholds::default() }
}

/// Checks that `found` holds exactly the `expected` boxes, in any order: boxes
/// whose scores tie (or differ in the last bit, which depends on the CPU's
/// kernels) may come out of sorting and NMS in either order.
fn assert_boxes(found: &[Detection], expected: &[([f64; 4], f32, usize)], what: &str) {
    assert_eq!(found.len(), expected.len(), "{what}: {found:?}");
    let mut unmatched: Vec<&Detection> = found.iter().collect();
    for &(bbox, score, class_id) in expected {
        let same = |d: &&Detection| {
            let box_error = d.bbox.iter().zip(bbox).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            box_error < 1e-3 && (d.score - score).abs() < 1e-5 && d.class_id == class_id
        };
        let Some(at) = unmatched.iter().position(same) else {
            panic!("{what}: no box matches bbox {bbox:?} score {score} class {class_id} (all: {found:?})");
        };
        unmatched.swap_remove(at);
    }
}

// ---- layouts ---------------------------------------------------------------

#[test]
fn layouts_are_recognised_from_the_output_shape() {
    let cases = [
        ("v8.onnx", OutputLayout::YoloV8 { num_classes: 2, num_candidates: 64 }, [1, 6, 64]),
        ("v8_fp16.onnx", OutputLayout::YoloV8 { num_classes: 2, num_candidates: 64 }, [1, 6, 64]),
        ("v5.onnx", OutputLayout::YoloV5 { num_classes: 2, num_candidates: 64 }, [1, 64, 7]),
        ("e2e.onnx", OutputLayout::EndToEnd { max_detections: 300 }, [1, 300, 6]),
        // 80x48 (metadata imgsz [48, 80]): a 10x6 grid.
        ("dynamic.onnx", OutputLayout::YoloV8 { num_classes: 3, num_candidates: 60 }, [1, 7, 60]),
    ];
    for (name, layout, shape) in cases {
        let detector = load(name);
        assert_eq!(detector.layout(), layout, "{name}");
        assert_eq!(detector.output_shape(), shape, "{name}");
        assert_eq!(detector.layout().output_shape(), shape, "{name}");
    }
    // The end-to-end export's class count comes from its names, not its shape.
    assert_eq!(load("e2e.onnx").layout().num_classes(), None);
    assert_eq!(load("e2e.onnx").class_names(), ["red", "green"]);
}

// ---- tract against onnxruntime ------------------------------------------------

#[test]
fn tract_raw_outputs_match_onnxruntime() {
    let reference = reference();
    let cell = |key: &str| {
        let v = &reference[key];
        (v[0].as_u64().expect("row") as u32, v[1].as_u64().expect("col") as u32)
    };
    let (red, green) = (cell("red_cell"), cell("green_cell"));
    let models = reference["models"].as_object().expect("models");
    assert_eq!(models.len(), 5, "reference.json models: {:?}", models.keys().collect::<Vec<_>>());
    for (name, model) in models {
        let file = model["file"].as_str().expect("file");
        let width = model["input_width"].as_u64().expect("input_width") as u32;
        let height = model["input_height"].as_u64().expect("input_height") as u32;
        let shape: Vec<usize> =
            model["output_shape"].as_array().expect("shape").iter().map(|v| v.as_u64().unwrap() as usize).collect();
        let expected: Vec<f32> =
            model["output"].as_array().expect("output").iter().map(|v| v.as_f64().unwrap() as f32).collect();
        let detector = load(file);
        assert_eq!(detector.input_size(), (width, height), "{name}");
        assert_eq!(detector.output_shape().to_vec(), shape, "{name}");
        let found = detector.run_raw(&reference_input(width, height, red, green)).expect("run_raw");
        assert_eq!(found.len(), expected.len(), "{name}");
        // float32 models: 1e-4 absolute (values are scores in [0, 1] and box
        // sizes/centres up to 64 px, so this is ~1e-6 relative). The float16
        // model: both runtimes round to half precision, whose spacing is 2^-11
        // relative (0.03 px at 60), and a score is a sigmoid whose half-
        // precision intermediates (1 + e^-x, 1 - s) are spaced 2^-10 near 1:
        // which of two neighbours a runtime lands on depends on its kernels
        // (seen: tract 2^-10 where onnxruntime gives 0, on an AVX2 AMD CPU).
        // So allow one half-precision ulp at max(|value|, 1) on top of 1e-4.
        let half = model["output_dtype"].as_str() == Some("float16");
        // End-to-end rows come out of TopK, whose order among tied scores
        // (boxes whose scores differ in the last bit, which depends on the
        // CPU's kernels) is not defined. So rows scoring 1e-3 or more are
        // compared as a set: each reference row must match a distinct tract
        // row in all six values. Below 1e-3 are background anchors whose
        // scores tie to within f32 rounding (many rows of sigmoid(-15), a
        // row's two class scores equal), so which anchors TopK keeps and
        // ArgMax's class among them depend on the last bit: those are
        // compared as a sorted list of scores.
        if name == "e2e" {
            let (found_high, found_low) = split_end_to_end_rows(&found);
            let (expected_high, expected_low) = split_end_to_end_rows(&expected);
            assert_eq!(found_high.len(), expected_high.len(), "e2e: rows scoring 1e-3 or more");
            let worst = assert_same_rows(&found_high, &expected_high, 6, 1e-4);
            assert_eq!(found_low.len(), expected_low.len(), "e2e: rows below 1e-3");
            let low_worst = found_low.iter().zip(&expected_low).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            assert!(low_worst <= 1e-4, "e2e low scores: {found_low:?} vs {expected_low:?}");
            eprintln!("{name}: rows matched as a set, max |tract - onnxruntime| = {worst:e}");
            continue;
        }
        let mut worst = (0.0f32, 0usize);
        for (i, (&a, &b)) in found.iter().zip(&expected).enumerate() {
            let tolerance = if half { 1e-4 + b.abs().max(1.0) / 1024.0 } else { 1e-4 };
            let excess = (a - b).abs() - tolerance;
            assert!(
                excess <= 0.0 && a.is_finite(),
                "{name}: value {i}: tract {a}, onnxruntime {b} (tolerance {tolerance})"
            );
            if (a - b).abs() > worst.0 {
                worst = ((a - b).abs(), i);
            }
        }
        eprintln!("{name}: max |tract - onnxruntime| = {:e} at {}", worst.0, worst.1);
    }
}

/// Integer-quantised exports (tools/detector_graph_test_models.py: onnxruntime's
/// own `quantize_dynamic` with uint8 and int8 weights, a MatMul
/// head, and `quantize_static` QDQ) give onnxruntime's outputs. The dynamic
/// ones' ConvInteger / MatMulInteger all run as float products (none left
/// integer), their activations' DynamicQuantizeLinear in float operators and
/// their scale multiplies folded into the products. Bound: 1e-4 absolute, as
/// for the float models (measured: 2e-6); the quantisation
/// error itself (each model against its float original, in the reference
/// file) is 2e-4 to 0.16, so an error of the rewrite (a zero point dropped)
/// shows.
#[test]
fn quantised_models_run_as_float_and_match_onnxruntime() {
    let path = repo_path("fixtures/detector/test_models/quantized_reference.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("quantized_reference.json")).expect("JSON");
    let cell = |key: &str| {
        let v = &reference[key];
        (v[0].as_u64().expect("row") as u32, v[1].as_u64().expect("col") as u32)
    };
    let size = |key: &str| reference[key].as_u64().expect("input size") as u32;
    let input = reference_input(size("input_width"), size("input_height"), cell("red_cell"), cell("green_cell"));
    let models = reference["models"].as_object().expect("models");
    assert_eq!(models.len(), 5, "{:?}", models.keys().collect::<Vec<_>>());
    for (name, model) in models {
        let detector = load(model["file"].as_str().expect("file"));
        let ops = &model["ops"];
        let integer = ["ConvInteger", "MatMulInteger"].iter().map(|op| ops[*op].as_u64().unwrap_or(0)).sum::<u64>();
        let rewritten = detector.integer_ops();
        assert_eq!((rewritten.rewritten as u64, rewritten.left.len()), (integer, 0), "{name}: {rewritten:?}");
        // onnxruntime's quantiser always writes the scale multiply after the
        // product and quantises with DynamicQuantizeLinear: all are folded.
        assert_eq!(rewritten.scales_folded as u64, integer, "{name}: {rewritten:?}");
        assert_eq!(rewritten.dynamic_quantizers as u64, ops["DynamicQuantizeLinear"].as_u64().unwrap_or(0), "{name}");
        let expected: Vec<f32> =
            model["output"].as_array().expect("output").iter().map(|v| v.as_f64().unwrap() as f32).collect();
        let found = detector.run_raw(&input).expect("run_raw");
        assert_eq!(found.len(), expected.len(), "{name}");
        let worst = found.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        let quantisation = model["max_abs_error_vs_float"].as_f64();
        eprintln!("{name}: {integer} integer products as float; max |tract - onnxruntime| = {worst:e} (quantisation error {quantisation:?})");
        assert!(worst <= 1e-4 && found.iter().all(|v| v.is_finite()), "{name}: max |tract - onnxruntime| = {worst}");
    }
}

/// rovmap's float DynamicQuantizeLinear (what quantised models' activations
/// go through) gives onnxruntime's values, scale and zero point exactly: ties
/// round to even, a negative range gets its zero point, all zeros scale 1.
#[test]
fn the_float_dynamic_quantizer_equals_onnxruntime_exactly() {
    use tract_onnx::prelude::*;
    let onnx = tract_onnx::onnx();
    let path = repo_path("fixtures/detector/test_models/dynamic_quantize.onnx");
    let mut proto = onnx.proto_model_for_path(&path).expect("dynamic_quantize.onnx");
    let report = rovmap_core::detect::run_integer_ops_as_float(proto.graph.as_mut().expect("graph"));
    assert_eq!(report.dynamic_quantizers, 1);
    assert!(proto.graph.as_ref().unwrap().node.iter().all(|n| n.op_type != "DynamicQuantizeLinear"));
    let plan = onnx.model_for_proto_model(&proto).and_then(|m| m.into_optimized()).and_then(|m| m.into_runnable());
    let plan = plan.expect("plan");
    let path = repo_path("fixtures/detector/test_models/quantized_reference.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("quantized_reference.json")).expect("JSON");
    let cases = reference["dynamic_quantize"].as_object().expect("cases");
    assert_eq!(cases.len(), 3);
    for (name, case) in cases {
        let floats =
            |key: &str| case[key].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect::<Vec<_>>();
        let x = tract_ndarray::Array2::from_shape_vec((1, 16), floats("x")).unwrap();
        let out: Vec<Tensor> =
            plan.run(tvec!(Tensor::from(x).into())).expect("run").into_iter().map(|v| v.into_tensor()).collect();
        let values =
            |t: &Tensor| t.try_as_plain_ram().and_then(|v| v.as_slice::<u8>().map(<[u8]>::to_vec)).expect("u8");
        let y = values(&out[0]);
        let want: Vec<u8> = case["y"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u8).collect();
        assert_eq!(y, want, "{name}: y");
        let scale = out[1].try_as_plain_ram().and_then(|v| v.as_slice::<f32>().map(|s| s[0])).expect("scale");
        assert_eq!(scale, case["y_scale"].as_f64().unwrap() as f32, "{name}: scale");
        assert_eq!(values(&out[2]), [case["y_zero_point"].as_u64().unwrap() as u8], "{name}: zero point");
    }
}

/// Splits an end-to-end output (rows of x1, y1, x2, y2, score, class) into
/// the rows scoring 1e-3 or more, flattened, and the sorted scores of the rest.
fn split_end_to_end_rows(output: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let (mut high, mut low) = (Vec::new(), Vec::new());
    for row in output.chunks_exact(6) {
        if row[4] >= 1e-3 {
            high.extend_from_slice(row);
        } else {
            low.push(row[4]);
        }
    }
    low.sort_by(f32::total_cmp);
    (high, low)
}

/// Matches the rows of `expected` (each `width` values) to distinct rows of
/// `found` that equal them within `tolerance` in every value, whatever their
/// order, and returns the largest difference of a matched pair. Rows are
/// taken best-first among the candidates, so equal rows are interchangeable.
fn assert_same_rows(found: &[f32], expected: &[f32], width: usize, tolerance: f32) -> f32 {
    let distance = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    let mut unmatched: Vec<&[f32]> = found.chunks_exact(width).collect();
    let mut worst = 0.0f32;
    for (row, want) in expected.chunks_exact(width).enumerate() {
        let best =
            unmatched.iter().enumerate().map(|(at, got)| (at, distance(got, want))).min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((at, d)) if d <= tolerance && unmatched[at].iter().all(|v| v.is_finite()) => {
                worst = worst.max(d);
                unmatched.swap_remove(at);
            }
            _ => panic!(
                "reference row {row} {want:?} has no tract row within {tolerance} (closest: {:?})",
                best.map(|(at, d)| (unmatched[at], d))
            ),
        }
    }
    worst
}

// ---- detect(): boxes in the original frame ------------------------------------

/// A 128x96 black frame with a full red, a full green and a dim red square.
/// Letterboxed into 64x64 it is halved (r = 0.5, 64x48, 8 grey rows above and
/// below), so each 16x16 square becomes one 8x8 cell.
fn three_squares() -> (Vec<u8>, u32, u32) {
    let (w, h) = (128, 96);
    let mut rgb = frame(w, h);
    // letterbox x [40, 48), y [16, 24): cell (row 2, col 5)
    paint(&mut rgb, w, (80, 16, 96, 32), [255, 0, 0]);
    // letterbox x [8, 16), y [40, 48): cell (row 5, col 1)
    paint(&mut rgb, w, (16, 64, 32, 80), [0, 255, 0]);
    // letterbox x [8, 16), y [16, 24): cell (row 2, col 1), R = 153/255 = 0.6
    paint(&mut rgb, w, (16, 16, 32, 32), [153, 0, 0]);
    (rgb, w, h)
}

/// The boxes `three_squares` gives, in its own pixels.
///
/// Red: anchor centre (44, 20), box 16x16 -> letterbox [36, 12, 52, 28] ->
/// frame ((x - 0) / 0.5, (y - 8) / 0.5) = [72, 8, 104, 40]. Green: centre (12,
/// 44) -> [4, 36, 20, 52] -> [8, 56, 40, 88]. Dim red: logit
/// 20 (1.2 - 0.6) - 10 = 2, box side 8 + 8 * 0.6 = 12.8 around (12, 20) ->
/// [5.6, 13.6, 18.4, 26.4] -> [11.2, 11.2, 36.8, 36.8].
fn three_squares_expected(full: f32, dim: f32) -> Vec<([f64; 4], f32, usize)> {
    vec![([72.0, 8.0, 104.0, 40.0], full, 0), ([8.0, 56.0, 40.0, 88.0], full, 1), ([11.2, 11.2, 36.8, 36.8], dim, 0)]
}

const DIM_SCORE: f32 = 0.880_797_1; // sigmoid(2)

#[test]
fn detect_returns_boxes_in_original_frame_pixels() {
    let (rgb, w, h) = three_squares();
    let detector = load("v8.onnx");
    let geometry = detector.letterbox_geometry(w, h).expect("geometry");
    assert_eq!((geometry.resized_width, geometry.resized_height, geometry.pad_left, geometry.pad_top), (64, 48, 0, 8));
    let found = detector.detect(&rgb, w, h, &DetectionThresholds::default()).expect("detect");
    assert_boxes(&found, &three_squares_expected(FULL_SCORE, DIM_SCORE), "v8");
    // Equal scores keep anchor order (red is anchor 21, green 41).
    assert_eq!(detector.class_names()[found[0].class_id], "red");

    // YOLOv5: the score is objectness x class score; objectness of a pure
    // red cell is sigmoid(20 - 10), of the dim one sigmoid(12 - 10).
    let found = load("v5.onnx").detect(&rgb, w, h, &DetectionThresholds::default()).expect("v5");
    assert_boxes(&found, &three_squares_expected(FULL_SCORE * FULL_SCORE, DIM_SCORE * DIM_SCORE), "v5");

    // End-to-end: the model's own rows, same boxes.
    let found = load("e2e.onnx").detect(&rgb, w, h, &DetectionThresholds::default()).expect("e2e");
    assert_boxes(&found, &three_squares_expected(FULL_SCORE, DIM_SCORE), "e2e");

    // float16: the same boxes to half precision.
    let found = load("v8_fp16.onnx").detect(&rgb, w, h, &DetectionThresholds::default()).expect("fp16");
    assert_eq!(found.len(), 3, "fp16: {found:?}");
    for (d, (bbox, score, class_id)) in found.iter().zip(three_squares_expected(FULL_SCORE, DIM_SCORE)) {
        let box_error = d.bbox.iter().zip(bbox).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(box_error < 0.1 && (d.score - score).abs() < 2e-3 && d.class_id == class_id, "fp16: {d:?}");
    }

    // Thresholds: confidence above the dim square's score drops it;
    // max_detections keeps the best.
    let found = detector.detect(&rgb, w, h, &thresholds(0.9, 0.45)).expect("detect");
    assert_boxes(&found, &three_squares_expected(FULL_SCORE, DIM_SCORE)[..2], "confidence 0.9");
    let one = DetectionThresholds { max_detections: 1, ..DetectionThresholds::default() };
    let found = detector.detect(&rgb, w, h, &one).expect("detect");
    assert_boxes(&found, &three_squares_expected(FULL_SCORE, DIM_SCORE)[..1], "max_detections 1");
}

#[test]
fn boxes_are_clipped_to_the_frame() {
    // A portrait 48x96 frame: r = 2/3, resized 32x64, 16 grey columns each
    // side. A red square at the top-left corner, [0, 12) x [0, 12), becomes
    // letterbox [16, 24) x [0, 8): cell (row 0, col 2), box [12, -4, 28, 12],
    // which maps to x (v - 16) * 1.5 = [-6, 18] and y [-6, 18], clipped to
    // [0, 0, 18, 18].
    let (w, h) = (48, 96);
    let mut rgb = frame(w, h);
    paint(&mut rgb, w, (0, 0, 12, 12), [255, 0, 0]);
    let detector = load("v8.onnx");
    let g = detector.letterbox_geometry(w, h).expect("geometry");
    assert_eq!((g.resized_width, g.resized_height, g.pad_left, g.pad_top), (32, 64, 16, 0));
    let found = detector.detect(&rgb, w, h, &DetectionThresholds::default()).expect("detect");
    assert_boxes(&found, &[([0.0, 0.0, 18.0, 18.0], FULL_SCORE, 0)], "corner");
}

// ---- NMS ------------------------------------------------------------------------

#[test]
fn nms_is_class_aware_and_skipped_for_end_to_end() {
    // 64x64 frame (no resize): two horizontally adjacent red cells, the
    // second a little dimmer, and a green cell right below the first.
    // Neighbouring 16x16 boxes 8 px apart overlap with IoU 128 / 384 = 1/3.
    let (w, h) = (64, 64);
    let mut rgb = frame(w, h);
    paint(&mut rgb, w, (16, 16, 24, 24), [255, 0, 0]); // cell (2, 2), box [12, 12, 28, 28]
    paint(&mut rgb, w, (24, 16, 32, 24), [230, 0, 0]); // cell (2, 3), box around (28, 20)
    paint(&mut rgb, w, (16, 24, 24, 32), [0, 255, 0]); // cell (3, 2), box [12, 20, 28, 36]
    let detector = load("v8.onnx");

    // IoU threshold 0.45: nothing overlaps that much; all three are kept.
    let found = detector.detect(&rgb, w, h, &thresholds(0.25, 0.45)).expect("detect");
    assert_eq!(found.len(), 3, "{found:?}");
    // IoU threshold 0.3: the dimmer red box is suppressed by the red one;
    // the green box, overlapping the red one as much, is another class.
    let found = detector.detect(&rgb, w, h, &thresholds(0.25, 0.3)).expect("detect");
    assert_boxes(
        &found,
        &[([12.0, 12.0, 28.0, 28.0], FULL_SCORE, 0), ([12.0, 20.0, 28.0, 36.0], FULL_SCORE, 1)],
        "iou 0.3",
    );
    // The end-to-end model does its own de-duplication (here: none), so
    // rovmap runs no NMS on it: all three survive any IoU threshold.
    let found = load("e2e.onnx").detect(&rgb, w, h, &thresholds(0.25, 0.0)).expect("e2e");
    assert_eq!(found.len(), 3, "e2e: {found:?}");
    // YOLOv5 output goes through the same NMS.
    let found = load("v5.onnx").detect(&rgb, w, h, &thresholds(0.25, 0.3)).expect("v5");
    assert_eq!(found.iter().map(|d| d.class_id).collect::<Vec<_>>(), [0, 1], "v5: {found:?}");

    // The public function on the same kind of candidates.
    let det = |bbox, score, class_id| Detection { bbox, score, class_id };
    let a = det([0.0, 0.0, 16.0, 16.0], 0.9, 0);
    let b = det([8.0, 0.0, 24.0, 16.0], 0.8, 0);
    let c = det([0.0, 8.0, 16.0, 24.0], 0.85, 1);
    assert_eq!(non_max_suppression(&[b, c, a], 0.3, 10), [a, c]);
    assert_eq!(non_max_suppression(&[b, c, a], 0.34, 10), [a, c, b]);
    assert_eq!(non_max_suppression(&[b, c, a], 0.3, 1), [a]);
}

// ---- class names ------------------------------------------------------------------

#[test]
fn class_names_from_metadata_sidecar_and_overrides() {
    assert_eq!(load("v8.onnx").class_names(), ["red", "green"]);
    assert_eq!(load("v5.onnx").class_names(), ["red", "green"]);
    // No metadata names: placeholders.
    assert_eq!(load("dynamic.onnx").class_names(), ["class0", "class1", "class2"]);

    // Sidecars: an ultralytics data yaml and a one-per-line file.
    for sidecar in ["dynamic.yaml", "dynamic.txt"] {
        let text = String::from_utf8(model_bytes(sidecar)).expect("utf-8");
        let names = parse_class_names(&text).unwrap_or_else(|e| panic!("{sidecar}: {e}"));
        assert_eq!(names, ["red", "green", "blue"], "{sidecar}");
        let options = DetectorOptions { class_names: Some(names), ..DetectorOptions::default() };
        let detector = load_with("dynamic.onnx", options).expect(sidecar);
        assert_eq!(detector.class_names(), ["red", "green", "blue"], "{sidecar}");
    }

    // An override wins over the metadata.
    let names = vec!["plastic".to_owned(), "glass".to_owned()];
    let options = DetectorOptions { class_names: Some(names.clone()), ..DetectorOptions::default() };
    assert_eq!(load_with("v8.onnx", options).expect("override").class_names(), names);

    // A count that does not fit the output is an error naming both counts.
    let options =
        DetectorOptions { class_names: Some(vec!["a".into(), "b".into(), "c".into()]), ..DetectorOptions::default() };
    match load_with("v8.onnx", options) {
        Err(e @ DetectorError::ClassCount { given: 3, expected: 2, .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("3 class names") && text.contains("2 classes") && text.contains("[1, 6, 64]"),
                "{text}"
            );
        }
        other => panic!("3 names for 2 classes: {other:?}"),
    }
    let options = DetectorOptions { class_names: Some(vec!["only".into()]), ..DetectorOptions::default() };
    assert!(matches!(load_with("dynamic.onnx", options), Err(DetectorError::ClassCount { given: 1, expected: 3, .. })));
    // A data yaml whose nc disagrees with its names.
    match parse_class_names("nc: 4\nnames:\n  0: red\n  1: green\n  2: blue\n") {
        Err(DetectorError::ClassNames { reason }) => assert!(reason.contains("nc"), "{reason}"),
        other => panic!("nc mismatch: {other:?}"),
    }
}

// ---- input size --------------------------------------------------------------------

/// A `dynamic=True` export: batch, height and width symbolic, and every
/// intermediate shape declared with those symbols (value_info, as onnxslim
/// writes it). tract failed it ("Impossible to unify Sym(batch) with
/// Val(1)"); it loads at its metadata size and at another, and gives the
/// outputs of the same model without the symbols.
#[test]
fn a_fully_dynamic_export_with_declared_intermediate_shapes_loads() {
    let plain = load("dynamic.onnx");
    let symbolic = load("dynamic_batch.onnx");
    assert_eq!(symbolic.input_size(), (80, 48));
    let input: Vec<f32> = (0..3 * 80 * 48).map(|i| (i % 97) as f32 / 97.0).collect();
    assert_eq!(symbolic.run_raw(&input).expect("run"), plain.run_raw(&input).expect("run"));
    let options = DetectorOptions { input_size: Some((96, 64)), ..DetectorOptions::default() };
    assert_eq!(load_with("dynamic_batch.onnx", options).expect("96x64").output_shape(), [1, 7, 12 * 8]);
}

#[test]
fn dynamic_input_size_is_honoured() {
    // Default: the metadata's imgsz [48, 80] is [height, width].
    assert_eq!(load("dynamic.onnx").input_size(), (80, 48));

    let options = DetectorOptions { input_size: Some((96, 64)), ..DetectorOptions::default() };
    let detector = load_with("dynamic.onnx", options).expect("96x64");
    assert_eq!(detector.input_size(), (96, 64));
    assert_eq!(detector.output_shape(), [1, 7, 12 * 8]);
    assert_eq!(detector.run_raw(&vec![0.5; 3 * 96 * 64]).expect("run_raw").len(), 7 * 96);
    // A 96x64 frame runs unscaled: a blue cell at (row 3, col 10) is anchor
    // 3 * 12 + 10 with centre (84, 28) on the 12-wide grid.
    let (w, h) = (96, 64);
    let mut rgb = frame(w, h);
    paint(&mut rgb, w, (80, 24, 88, 32), [0, 0, 255]);
    let found = detector.detect(&rgb, w, h, &DetectionThresholds::default()).expect("detect");
    assert_boxes(&found, &[([76.0, 20.0, 92.0, 36.0], FULL_SCORE, 2)], "dynamic 96x64");

    // Sizes the model cannot take.
    let options = DetectorOptions { input_size: Some((100, 64)), ..DetectorOptions::default() };
    match load_with("dynamic.onnx", options) {
        Err(e @ DetectorError::InputSize { width: 100, height: 64, .. }) => {
            assert!(e.to_string().contains("stride 8"), "{e}")
        }
        other => panic!("100x64 with stride 8: {other:?}"),
    }
    // A huge input is refused before tract allocates it (issue 19).
    let options = DetectorOptions { input_size: Some((30000, 30000)), ..DetectorOptions::default() };
    match load_with("dynamic.onnx", options) {
        Err(e @ DetectorError::InputSize { width: 30000, height: 30000, .. }) => {
            assert!(e.to_string().contains("limit of 16777216 input pixels"), "{e}")
        }
        other => panic!("30000x30000: {other:?}"),
    }
    let options = DetectorOptions { input_size: Some((96, 64)), ..DetectorOptions::default() };
    match load_with("v8.onnx", options) {
        Err(e @ DetectorError::InputSize { .. }) => assert!(e.to_string().contains("fixed size 64x64"), "{e}"),
        other => panic!("96x64 on a fixed 64x64 model: {other:?}"),
    }
    let options = DetectorOptions { input_size: Some((64, 64)), ..DetectorOptions::default() };
    assert_eq!(load_with("v8.onnx", options).expect("its own size").input_size(), (64, 64));
}

// ---- models that are not detectors ----------------------------------------------------

#[test]
fn truncated_onnx_is_not_onnx() {
    let full = model_bytes("v8.onnx");
    let truncated = model_bytes("v8_truncated.onnx");
    assert_eq!(truncated[..], full[..full.len() / 2], "v8_truncated.onnx is the first half of v8.onnx");
    match Detector::from_onnx(&truncated, DetectorOptions::default()) {
        Err(e @ DetectorError::NotOnnx { .. }) => {
            let text = e.to_string();
            assert!(text.starts_with("not an ONNX model: protobuf decoding failed"), "{text}");
            assert!(text.contains("truncated"), "{text}");
        }
        other => panic!("truncated: {other:?}"),
    }
    assert!(matches!(Detector::from_onnx(&[], DetectorOptions::default()), Err(DetectorError::NotOnnx { .. })));
}

#[test]
fn classifier_is_not_a_detector() {
    match load_with("classifier.onnx", DetectorOptions::default()) {
        Err(e @ DetectorError::NotADetector { .. }) => {
            let DetectorError::NotADetector { name, shape, .. } = &e else { unreachable!() };
            assert_eq!((name.as_str(), shape.as_str()), ("output0", "[1, 1000]"));
            assert!(e.to_string().contains("has shape [1, 1000]"), "{e}");
        }
        other => panic!("classifier: {other:?}"),
    }
}

/// Heads whose boxes are not decoded to input pixels are refused at load
/// with the reason, from the output's values (their shapes are a YOLOv8
/// head's): normalised boxes and cell-relative offsets. The same head with
/// pixel boxes (matmul.onnx) loads.
#[test]
fn heads_whose_boxes_are_not_pixels_are_refused_with_the_reason() {
    assert!(load_with("matmul.onnx", DetectorOptions::default()).is_ok());
    for (file, largest) in [("normalised.onnx", 60.0 / 64.0), ("offsets.onnx", 0.5)] {
        match load_with(file, DetectorOptions::default()) {
            Err(e @ DetectorError::Undecoded { .. }) => {
                let DetectorError::Undecoded { cx, cy, width, height } = e else { unreachable!() };
                assert_eq!((width, height), (64, 64), "{file}");
                assert!((cx - largest).abs() < 1e-4 && (cy - largest).abs() < 1e-4, "{file}: ({cx}, {cy})");
                let text = e.to_string();
                assert!(
                    text.contains("not in input pixels") && text.contains("box decoding inside the graph"),
                    "{text}"
                );
            }
            other => panic!("{file}: {other:?}"),
        }
    }
}

/// A raw YOLOX head (`yolox.onnx`, tools/detector_graph_test_models.py):
/// no metadata, rows over the stride 8/16/32 grids with cell offsets and
/// log sizes, BGR 0-255 input. rovmap recognises it, feeds it YOLOX's
/// input, and decodes its rows as YOLOX's `decode_outputs` does.
#[test]
fn a_yolox_head_is_decoded_on_its_grids_with_its_input_convention() {
    let names = Some(vec!["red".to_owned(), "green".to_owned()]);
    let detector = load_with("yolox.onnx", DetectorOptions { class_names: names, ..Default::default() }).unwrap();
    assert_eq!(detector.grid_head(), Some(&rovmap_core::detect::GridHead::Yolox));
    assert_eq!(detector.input_convention(), rovmap_core::detect::InputConvention::YOLOX);
    assert_eq!(detector.layout(), OutputLayout::YoloV5 { num_classes: 2, num_candidates: 84 });
    let frame = grid_test_frame();
    let input = detector.model_input(&frame, 64, 64).unwrap();
    // BGR planes, 0-255: the red square is in the last plane.
    assert_eq!((input[32 * 64 + 16], input[2 * 4096 + 32 * 64 + 16]), (0.0, 255.0));
    let decoded = detector.run_raw(&input).unwrap();
    let path = repo_path("fixtures/detector/test_models/yolox_reference.json");
    let reference: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let expected: Vec<f32> =
        reference["decoded"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
    let worst = decoded.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-4, "decoded rows differ from YOLOX's decoding of onnxruntime's by {worst}");
    let found = detector.detect(&frame, 64, 64, &DetectionThresholds::default()).unwrap();
    // Boxes are two strides wide, centred on their cells: the stride-16
    // cell holding the red square gives [8, 24, 40, 56], the green square's
    // stride-8 cell [44, 4, 60, 20]; every detection sits on its square.
    let has = |class: usize, bbox: [f64; 4]| found.iter().any(|d| d.class_id == class && d.bbox == bbox);
    assert!(has(0, [8.0, 24.0, 40.0, 56.0]) && has(1, [44.0, 4.0, 60.0, 20.0]), "{found:?}");
    for d in &found {
        let (cx, cy) = ((d.bbox[0] + d.bbox[2]) / 2.0, (d.bbox[1] + d.bbox[3]) / 2.0);
        let inside = if d.class_id == 0 {
            (16.0..32.0).contains(&cx) && (32.0..48.0).contains(&cy)
        } else {
            (48.0..56.0).contains(&cx) && (8.0..16.0).contains(&cy)
        };
        assert!(inside, "a detection off its square: {d:?}");
    }
}

/// A raw YOLOv5 head (`yolov5_raw.onnx`): sigmoid rows, three anchors per
/// cell of the stride 8/16/32 grids. Refused without its anchors, naming
/// them; with them, decoded as YOLOv5's Detect layer does.
#[test]
fn a_raw_yolov5_head_is_decoded_with_its_anchors_and_refused_without() {
    match load_with("yolov5_raw.onnx", DetectorOptions::default()) {
        Err(e @ DetectorError::Anchors { given: 0 }) => {
            let text = e.to_string();
            assert!(text.contains("raw YOLOv5 head") && text.contains("nine (width, height)"), "{text}");
        }
        other => panic!("without anchors: {other:?}"),
    }
    let path = repo_path("fixtures/detector/test_models/yolox_reference.json");
    let reference: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let anchors: Vec<[f32; 2]> = reference["yolov5_anchors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| [a[0].as_f64().unwrap() as f32, a[1].as_f64().unwrap() as f32])
        .collect();
    let too_few = DetectorOptions { anchors: Some(anchors[..6].to_vec()), ..Default::default() };
    assert!(matches!(load_with("yolov5_raw.onnx", too_few), Err(DetectorError::Anchors { given: 6 })));
    let options = DetectorOptions {
        anchors: Some(anchors.clone()),
        class_names: Some(vec!["red".to_owned(), "green".to_owned()]),
        ..Default::default()
    };
    let detector = load_with("yolov5_raw.onnx", options).unwrap();
    assert_eq!(detector.grid_head(), Some(&rovmap_core::detect::GridHead::YoloV5 { anchors }));
    let frame = grid_test_frame();
    let decoded = detector.run_raw(&detector.model_input(&frame, 64, 64).unwrap()).unwrap();
    let expected: Vec<f32> =
        reference["yolov5_decoded"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
    let worst = decoded.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-4, "decoded rows differ from YOLOv5's decoding of onnxruntime's by {worst}");
    // The stride-16 cell on the red square with its 16x16 anchor is the
    // square's box; the green square's stride-8 cell with its 8x8 anchor.
    let found = detector.detect(&frame, 64, 64, &DetectionThresholds::default()).unwrap();
    let has = |class: usize, bbox: [f64; 4]| found.iter().any(|d| d.class_id == class && d.bbox == bbox);
    assert!(has(0, [16.0, 32.0, 32.0, 48.0]) && has(1, [48.0, 8.0, 56.0, 16.0]), "{found:?}");
}

/// The frame of tools/detector_graph_test_models.py's `yolox_frame()`:
/// grey, a red 16x16 square at x 16-32, y 32-48, a green 8x8 one at x
/// 48-56, y 8-16.
fn grid_test_frame() -> Vec<u8> {
    let mut frame = vec![PAD_VALUE; 64 * 64 * 3];
    let mut paint = |x0: usize, y0: usize, side: usize, rgb: [u8; 3]| {
        for y in y0..y0 + side {
            for x in x0..x0 + side {
                frame[(y * 64 + x) * 3..(y * 64 + x) * 3 + 3].copy_from_slice(&rgb);
            }
        }
    };
    paint(16, 32, 16, [255, 0, 0]);
    paint(48, 8, 8, [0, 255, 0]);
    frame
}

#[test]
fn nhwc_input_is_rejected_clearly() {
    match load_with("nhwc.onnx", DetectorOptions::default()) {
        Err(e @ DetectorError::InputShape { .. }) => {
            let DetectorError::InputShape { name, shape, reason } = &e else { unreachable!() };
            assert_eq!((name.as_str(), shape.as_str()), ("images", "[1, 64, 64, 3]"));
            assert!(reason.contains("channels") && reason.contains("NHWC"), "{reason}");
            assert!(e.to_string().contains("[1, 3, H, W] (NCHW)"), "{e}");
        }
        other => panic!("nhwc: {other:?}"),
    }
}

// ---- bad frames and thresholds ----------------------------------------------------------

#[test]
fn bad_frames_and_thresholds_are_errors() {
    let detector = load("v8.onnx");
    let ok = frame(8, 6);
    let defaults = DetectionThresholds::default();
    assert_eq!(detector.detect(&[], 0, 6, &defaults), Err(DetectorError::EmptyImage { width: 0, height: 6 }));
    assert_eq!(detector.detect(&[], 8, 0, &defaults), Err(DetectorError::EmptyImage { width: 8, height: 0 }));
    assert_eq!(
        detector.detect(&ok[1..], 8, 6, &defaults),
        Err(DetectorError::PixelBuffer { width: 8, height: 6, expected: 144, found: 143 })
    );
    // A size whose byte count overflows is a PixelBuffer error, not a panic.
    assert!(matches!(
        detector.detect(&ok, u32::MAX, u32::MAX, &defaults),
        Err(DetectorError::PixelBuffer { found: 144, .. })
    ));
    for (t, name) in [
        (thresholds(f32::NAN, 0.45), "confidence"),
        (thresholds(0.25, f32::NAN), "iou"),
        (thresholds(-0.1, 0.45), "confidence"),
        (thresholds(0.25, 1.5), "iou"),
    ] {
        match detector.detect(&ok, 8, 6, &t) {
            Err(e @ DetectorError::Threshold { .. }) => {
                let DetectorError::Threshold { name: found, .. } = e else { unreachable!() };
                assert_eq!(found, name, "{t:?}");
                assert!(e.to_string().contains(&format!("thresholds.{name}")), "{e}");
            }
            other => panic!("{t:?}: {other:?}"),
        }
    }
    // The bounds themselves are valid: at confidence 0 every one of the 64
    // anchors (scores sigmoid(-10) on black, ~6e-9 on grey) is above it, and
    // IoU 1 suppresses nothing.
    assert_eq!(detector.detect(&ok, 8, 6, &thresholds(0.0, 1.0)).map(|d| d.len()), Ok(64));
    assert_eq!(
        detector.run_raw(&[0.0; 10]),
        Err(DetectorError::RawInput { expected: 3 * 64 * 64, found: 10, width: 64, height: 64 })
    );
    assert_eq!(letterbox(&[], 0, 0, (64, 64)).map(|_| ()), Err(DetectorError::EmptyImage { width: 0, height: 0 }));
    assert_eq!(letterbox(&ok, 8, 6, (0, 64)).map(|_| ()), Err(DetectorError::EmptyImage { width: 0, height: 64 }));
}

#[test]
fn hostile_input_never_panics() {
    let full = model_bytes("v8.onnx");
    let mut inputs: Vec<(String, Vec<u8>)> = Vec::new();
    for len in (0..full.len()).step_by(97) {
        inputs.push((format!("prefix {len}"), full[..len].to_vec()));
    }
    for (i, position) in (0..full.len()).step_by(211).enumerate() {
        let mut bytes = full.clone();
        bytes[position] ^= 1 << (i % 8);
        inputs.push((format!("bit flip at {position}"), bytes));
    }
    inputs.push(("garbage".into(), (0..4096u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8).collect()));
    for (what, bytes) in &inputs {
        let result = catch_unwind(AssertUnwindSafe(|| {
            Detector::from_onnx(bytes, DetectorOptions::default())
                .map(|d| d.detect(&frame(5, 3), 5, 3, &DetectionThresholds::default()).map(|v| v.len()))
        }));
        let outcome = result.unwrap_or_else(|_| panic!("{what}: panicked"));
        // Up to half of the file the graph is incomplete, so nothing loads.
        if let Some(len) = what.strip_prefix("prefix ").and_then(|n| n.parse::<usize>().ok()) {
            if len <= full.len() / 2 {
                assert!(outcome.is_err(), "{what}: a prefix of the model loaded");
            }
        }
    }
    // Extreme frames.
    let detector = load("v8.onnx");
    for (w, h) in [(1, 1), (1, 3000), (3000, 1), (65, 63)] {
        let rgb = vec![255u8; (w * h * 3) as usize];
        let result = catch_unwind(AssertUnwindSafe(|| detector.detect(&rgb, w, h, &DetectionThresholds::default())));
        let found = result.unwrap_or_else(|_| panic!("{w}x{h}: panicked")).expect("detect");
        for d in found {
            let [x0, y0, x1, y1] = d.bbox;
            assert!(
                0.0 <= x0 && x0 <= x1 && x1 <= f64::from(w) && 0.0 <= y0 && y0 <= y1 && y1 <= f64::from(h),
                "{w}x{h}: {d:?}"
            );
        }
    }
}

// ---- letterbox against ultralytics ---------------------------------------------------------

#[test]
fn letterbox_matches_ultralytics() {
    let dir = repo_path("fixtures/detector/letterbox");
    let text = std::fs::read_to_string(dir.join("reference.json")).expect("letterbox reference.json");
    let reference: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let cases = reference["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 9);
    let read = |name: &str| image::open(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}")).to_rgb8();
    let number = |case: &serde_json::Value, key: &str| case[key].as_u64().unwrap_or_else(|| panic!("{key}")) as u32;
    for case in cases {
        let source = read(case["source"].as_str().expect("source"));
        let expected = read(case["output"].as_str().expect("output"));
        let (w, h) = source.dimensions();
        assert_eq!((w, h), (number(case, "source_width"), number(case, "source_height")));
        let target = (number(case, "target_width"), number(case, "target_height"));
        let what = format!("{}x{} -> {}x{}", w, h, target.0, target.1);
        let boxed = letterbox(source.as_raw(), w, h, target).expect(&what);
        let g = boxed.geometry;
        // Placement: exact.
        assert_eq!(
            (g.resized_width, g.resized_height, g.pad_left, g.pad_top),
            (
                number(case, "resized_width"),
                number(case, "resized_height"),
                number(case, "pad_left"),
                number(case, "pad_top")
            ),
            "{what}"
        );
        assert_eq!(g.target_width - g.resized_width - g.pad_left, number(case, "pad_right"), "{what}");
        assert_eq!(g.target_height - g.resized_height - g.pad_top, number(case, "pad_bottom"), "{what}");
        assert!((g.scale - case["ratio"].as_f64().expect("ratio")).abs() < 1e-12, "{what}");
        // Pixels: OpenCV's 8-bit INTER_LINEAR is fixed point (11-bit weights,
        // rounding shift); letterbox.rs reproduces it, so the levels should be
        // equal. Allow at most 1 level per channel (a rounding difference in
        // that arithmetic), on at most 1% of the values; the padding must be
        // exactly 114.
        assert_eq!(boxed.rgb.len(), expected.as_raw().len(), "{what}");
        let diffs: Vec<u8> = boxed.rgb.iter().zip(expected.as_raw()).map(|(a, b)| a.abs_diff(*b)).collect();
        let max = diffs.iter().copied().max().unwrap_or(0);
        let off = diffs.iter().filter(|&&d| d > 0).count();
        assert!(max <= 1 && off * 100 <= diffs.len(), "{what}: max difference {max} levels, {off} values differ");
        for y in 0..g.target_height {
            for x in 0..g.target_width {
                let inside = (g.pad_left..g.pad_left + g.resized_width).contains(&x)
                    && (g.pad_top..g.pad_top + g.resized_height).contains(&y);
                let i = ((y * g.target_width + x) * 3) as usize;
                if !inside {
                    assert_eq!(boxed.rgb[i..i + 3], [PAD_VALUE; 3], "{what}: padding at ({x}, {y})");
                }
            }
        }
        if off > 0 {
            eprintln!("{what}: {off} of {} values differ by 1 level", diffs.len());
        }
    }
}

// ---- the lab's litter detector -----------------------------------------------------------

#[test]
fn litter_detector_loads() {
    let path = repo_path("fixtures/detector/litter.onnx");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let detector = Detector::from_onnx(&bytes, DetectorOptions::default()).expect("litter.onnx");
    assert!(matches!(detector.layout(), OutputLayout::YoloV8 { num_classes: 4, .. }), "{:?}", detector.layout());
    assert_eq!(detector.class_names(), ["plastic", "glass", "carton", "metal"]);
    assert_eq!(detector.input_size(), (320, 320));
}

fn read_f32(relative: &str) -> Vec<f32> {
    let bytes = std::fs::read(repo_path(relative)).unwrap_or_else(|e| panic!("{relative}: {e}"));
    bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

/// tract's raw output on the bundled model against onnxruntime's, for the
/// inputs `tools/detector/onnxruntime_reference.py` committed: boxes (input
/// pixels, up to 320, where an f32 step is 3e-5) within 1e-4 relative, scores
/// within 1e-4 absolute.
#[test]
fn bundled_model_matches_onnxruntime_on_the_committed_references() {
    let detector = load_with("../litter.onnx", DetectorOptions::default()).expect("litter.onnx");
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo_path("fixtures/detector/reference/reference.json")).unwrap(),
    )
    .unwrap();
    let cases = reference["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 3);
    let n = 3 * 320 * 320;
    for (k, case) in cases.iter().enumerate() {
        let input = match case["input"]["file"].as_str() {
            Some(file) => read_f32(&format!("fixtures/detector/reference/{file}")),
            None => vec![114.0f32 / 255.0; n],
        };
        assert_eq!(input.len(), n, "case {k}");
        let want = read_f32(&format!("fixtures/detector/reference/{}", case["output"]["file"].as_str().unwrap()));
        let got = detector.run_raw(&input).expect("tract runs");
        assert_eq!(got.len(), want.len(), "case {k}");
        let anchors = want.len() / 8;
        let (mut worst_box, mut worst_score) = (0.0f32, 0.0f32);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            let d = (g - w).abs();
            if i < 4 * anchors {
                worst_box = worst_box.max(d / w.abs().max(1.0));
            } else {
                worst_score = worst_score.max(d);
            }
        }
        println!("case {k}: boxes within {worst_box:.2e} relative, scores within {worst_score:.2e}");
        assert!(worst_box <= 1e-4 && worst_score <= 1e-4, "case {k}: boxes {worst_box:e}, scores {worst_score:e}");
    }
}
