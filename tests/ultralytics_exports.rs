//! Every kind of ultralytics ONNX export, made by ultralytics itself
//! (`tools/ultralytics_test_models.py`, `fixtures/detector/ultralytics/`):
//! tiny YOLOv8, YOLOv10, YOLO26 and RT-DETR models trained on red and green
//! squares, exported plain, `dynamic=True`, `nms=True`, `half=True`,
//! rectangular, static int8 (QDQ) and dynamic int8. For each, rovmap's
//! detections on `scene.png` are checked against ultralytics' own `predict`
//! on the same file (its preprocessing, onnxruntime, its postprocessing),
//! and rovmap's raw output against onnxruntime's on ultralytics' input.
//!
//! Bounds (stated per export in [`bounds`]) are the measured differences
//! with a margin; the int8 ones are the model's own quantisation error
//! (onnxruntime's int8 output against its fp32 one), which the int8 rewrite
//! in `detect/integer_ops.rs` must stay within.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)

use std::path::PathBuf;

use rovmap_core::detect::{Detection, DetectionThresholds, Detector, DetectorOptions, OutputLayout};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/detector/ultralytics").join(name)
}

fn reference() -> serde_json::Value {
    let text = std::fs::read_to_string(fixture("reference.json")).expect("reference.json");
    serde_json::from_str(&text).expect("reference.json is JSON")
}

/// `scene.png` as tightly packed RGB.
fn scene() -> (Vec<u8>, u32, u32) {
    let image = image::open(fixture("scene.png")).expect("scene.png").to_rgb8();
    let (w, h) = image.dimensions();
    (image.into_raw(), w, h)
}

fn load(name: &str) -> Detector {
    let bytes = std::fs::read(fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    Detector::from_onnx(&bytes, DetectorOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// How far rovmap may be from ultralytics on one export.
#[derive(Debug)]
struct Bounds {
    /// Largest difference of any raw output value (pixels or scores).
    raw: f32,
    /// Largest difference of a detection's box corner, in frame pixels.
    bbox: f64,
    /// Largest difference of a detection's score.
    score: f32,
}

/// A float export: float rounding only (tract's kernels against
/// onnxruntime's: measured 9e-5 px at most, scores 1e-6). Boxes: rovmap
/// maps each axis exactly where ultralytics' `scale_boxes` divides by one
/// ratio; on this frame (a whole pad) the two agree to 1e-4 px.
const FLOAT: Bounds = Bounds { raw: 1e-3, bbox: 0.01, score: 1e-5 };

/// fp16 and int8 exports: their own error, i.e. how far onnxruntime's
/// outputs (of the candidates above [`CANDIDATE_FLOOR`]) and ultralytics'
/// detections for them are from those of the fp32 export (`v8.onnx`), and
/// never less than [`FLOAT`]'s.
fn own_error(refs: &serde_json::Value, name: &str) -> Bounds {
    let models = &refs["models"];
    let (quantised, float) = (&models[name], &models["v8.onnx"]);
    let (q, f) = (values(&quantised["raw"]), values(&float["raw"]));
    let n = quantised["raw_shape"][2].as_u64().unwrap() as usize;
    let raw = max_diff_of_candidates(&q, &f, &q, n);
    let (mut bbox, mut score) = (0.0f64, 0.0f32);
    for (q, f) in matched(&detections_of(&quantised["detections"]), &detections_of(&float["detections"])) {
        bbox = bbox.max(corner_diff(q, f));
        score = score.max((q.score - f.score).abs());
    }
    Bounds { raw: raw.max(FLOAT.raw), bbox: bbox.max(FLOAT.bbox), score: score.max(FLOAT.score) }
}

fn values(json: &serde_json::Value) -> Vec<f32> {
    json.as_array().expect("values").iter().map(|v| v.as_f64().unwrap() as f32).collect()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

/// Score a candidate needs in the reference to enter the raw comparison of
/// a quantised export: below it a box is a background anchor's, which one
/// rounding flip in an early layer moves by pixels and no threshold keeps.
const CANDIDATE_FLOOR: f32 = 0.01;

/// [`max_diff`] over the candidates of an attribute-major `[1, 4 + nc, n]`
/// output whose best class in `reference` scores above [`CANDIDATE_FLOOR`].
fn max_diff_of_candidates(a: &[f32], b: &[f32], reference: &[f32], n: usize) -> f32 {
    let classes = reference.len() / n - 4;
    (0..n)
        .filter(|&i| (0..classes).any(|c| reference[(4 + c) * n + i] > CANDIDATE_FLOOR))
        .flat_map(|i| (0..4 + classes).map(move |row| row * n + i))
        .map(|k| (a[k] - b[k]).abs())
        .fold(0.0, f32::max)
}

/// Each of `theirs` with the one of `ours` nearest it, of the same class if
/// any (order among near-equal scores may differ between runtimes, and an
/// end-to-end head can give one box two classes).
fn matched<'a>(ours: &'a [Detection], theirs: &'a [Detection]) -> Vec<(&'a Detection, &'a Detection)> {
    let distance = |o: &Detection, t: &Detection| (o.class_id != t.class_id, corner_diff(o, t));
    theirs
        .iter()
        .filter_map(|t| {
            ours.iter()
                .min_by(|a, b| {
                    let (a, b) = (distance(a, t), distance(b, t));
                    a.0.cmp(&b.0).then(a.1.total_cmp(&b.1))
                })
                .map(|o| (o, t))
        })
        .collect()
}

fn detections_of(json: &serde_json::Value) -> Vec<Detection> {
    json.as_array()
        .expect("detections")
        .iter()
        .map(|d| Detection {
            bbox: std::array::from_fn(|i| d["bbox"][i].as_f64().unwrap()),
            score: d["score"].as_f64().unwrap() as f32,
            class_id: d["class_id"].as_u64().unwrap() as usize,
        })
        .collect()
}

/// The raw outputs as rows of detections, for the end-to-end layouts whose
/// row order among equal scores is the runtime's (top-k ties): compared
/// as sets of rows above a score floor.
fn rows_above(values: &[f32], width: usize, score_column: usize, floor: f32) -> Vec<Vec<f32>> {
    let mut rows: Vec<Vec<f32>> =
        values.chunks_exact(width).filter(|r| r[score_column] > floor).map(<[f32]>::to_vec).collect();
    rows.sort_by(|a, b| b[score_column].total_cmp(&a[score_column]));
    rows
}

#[test]
fn every_export_gives_ultralytics_detections_and_onnxruntimes_outputs() {
    let refs = reference();
    let (rgb, width, height) = scene();
    let thresholds = DetectionThresholds {
        confidence: refs["conf"].as_f64().unwrap() as f32,
        iou: refs["iou"].as_f64().unwrap() as f32,
        max_detections: 300,
    };
    let models = refs["models"].as_object().expect("models");
    assert!(models.len() >= 10, "the script writes ten exports");
    let mut report = Vec::new();
    for (name, expected) in models {
        let detector = load(name);
        let quantised = name.contains("half") || name.contains("int8");
        let bounds = if quantised { own_error(&refs, name) } else { FLOAT };
        // Two approximations of the fp32 export, each within the export's
        // own error of it, are within twice that of each other.
        let spread = if quantised { 2.0 } else { 1.0 };
        let [h, w] = [0, 1].map(|i| expected["imgsz"][i].as_u64().unwrap() as u32);
        assert_eq!(detector.input_size(), (w, h), "{name}: input size");
        assert_eq!(detector.class_names(), ["red", "green"], "{name}: names");

        // Raw output on ultralytics' preprocessing of the scene, which
        // rovmap's own (letterbox or stretch, OpenCV-exact) must equal.
        let input = detector.model_input(&rgb, width, height).unwrap();
        let mean = input.iter().map(|&v| f64::from(v)).sum::<f64>() / input.len() as f64;
        let expected_mean = expected["input_mean"].as_f64().unwrap();
        assert!((mean - expected_mean).abs() < 1e-6, "{name}: input mean {mean} vs ultralytics' {expected_mean}");
        let raw = detector.run_raw(&input).unwrap();
        // A cut nms=True export computes the plain export's output.
        let raw_of = if name == "v8_nms.onnx" { &models["v8.onnx"] } else { expected };
        let ort = values(&raw_of["raw"]);
        let shape: Vec<usize> =
            raw_of["raw_shape"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
        assert_eq!(detector.output_shape().to_vec(), shape, "{name}: output shape");
        let raw_diff = match detector.layout() {
            OutputLayout::YoloV8 { num_candidates, .. } if quantised => {
                max_diff_of_candidates(&raw, &ort, &ort, num_candidates)
            }
            OutputLayout::YoloV5 { .. } | OutputLayout::YoloV8 { .. } => max_diff(&raw, &ort),
            // Rows of detections: the same rows above a floor, in score order.
            _ => {
                let width = shape[2];
                let score_column = 4;
                let (ours, theirs) =
                    (rows_above(&raw, width, score_column, 0.05), rows_above(&ort, width, score_column, 0.05));
                assert_eq!(ours.len(), theirs.len(), "{name}: rows above 0.05");
                ours.iter().flatten().zip(theirs.iter().flatten()).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max)
            }
        };
        if quantised {
            // Both runtimes approximate the fp32 export: rovmap's output is
            // checked against it (within 1.25x onnxruntime's own error;
            // measured 0.24x fp16, 1.12x dynamic int8, 1.0x static int8)
            // and against onnxruntime's (within twice that error).
            let float = values(&models["v8.onnx"]["raw"]);
            let from_float = max_diff_of_candidates(&raw, &float, &ort, shape[2]);
            let fp32 = format!("{name}: raw outputs from the fp32 export's (onnxruntime's own error {})", bounds.raw);
            assert_within(from_float, 1.25 * bounds.raw, &fp32);
            assert_within(
                raw_diff,
                spread as f32 * bounds.raw,
                &format!("{name}: raw outputs ({spread} x {})", bounds.raw),
            );
        } else {
            assert_within(raw_diff, bounds.raw, &format!("{name}: raw outputs"));
        }

        // Detections against ultralytics' predict.
        let ours = detector.detect(&rgb, width, height, &thresholds).unwrap();
        // rovmap clips boxes to the frame; ultralytics' RT-DETR postprocess
        // does not (its YOLO one does).
        let theirs: Vec<Detection> = detections_of(&expected["detections"])
            .into_iter()
            .map(|d| {
                let [x0, y0, x1, y1] = d.bbox;
                let (w, h) = (f64::from(width), f64::from(height));
                Detection { bbox: [x0.clamp(0.0, w), y0.clamp(0.0, h), x1.clamp(0.0, w), y1.clamp(0.0, h)], ..d }
            })
            .collect();
        assert_eq!(ours.len(), theirs.len(), "{name}: {ours:?} vs ultralytics' {theirs:?}");
        let (mut box_diff, mut score_diff) = (0.0f64, 0.0f32);
        for (o, t) in matched(&ours, &theirs) {
            assert_eq!(o.class_id, t.class_id, "{name}: class of {t:?}: {o:?}");
            box_diff = box_diff.max(corner_diff(o, t));
            score_diff = score_diff.max((o.score - t.score).abs());
        }
        assert_within(box_diff, spread * bounds.bbox, &format!("{name}: boxes, px ({spread} x {})", bounds.bbox));
        assert_within(
            score_diff,
            spread as f32 * bounds.score,
            &format!("{name}: scores ({spread} x {})", bounds.score),
        );
        report.push(format!(
            "{name}: {} detections; raw {raw_diff:.2e} (bound {:.2e}), box {box_diff:.2e} px ({:.2e}), score {score_diff:.2e} ({:.2e})",
            ours.len(),
            bounds.raw,
            bounds.bbox,
            bounds.score
        ));
    }
    println!("{}", report.join("\n"));
}

fn corner_diff(a: &Detection, b: &Detection) -> f64 {
    a.bbox.iter().zip(&b.bbox).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Each export is recognised for what it is.
#[test]
fn each_export_is_named_for_its_head() {
    let cases = [
        ("v8.onnx", "YOLOv8 [1, 6, 336]"),
        ("v8_rect.onnx", "YOLOv8 [1, 6, 315]"),
        // Cut before its NonMaxSuppression: the head inside.
        ("v8_nms.onnx", "YOLOv8 [1, 6, 336]"),
        ("v10.onnx", "end-to-end [1, 300, 6]"),
        ("yolo26.onnx", "end-to-end [1, 300, 6]"),
        ("rtdetr.onnx", "RT-DETR [1, 50, 6]"),
    ];
    for (name, layout) in cases {
        assert_eq!(load(name).layout().to_string(), layout, "{name}");
    }
}

/// Fails, naming `what`, the difference and its bound, when `difference` exceeds `bound`.
fn assert_within<T: PartialOrd + std::fmt::Display>(difference: T, bound: T, what: &str) {
    assert!(difference <= bound, "{what}: differ by {difference} (bound {bound})");
}
