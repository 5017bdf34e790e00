//! `cargo bench -p rovmap-core --bench detection`: one YOLO forward pass,
//! tract (`Detector::run_raw`) vs onnxruntime (python) on the same model and
//! the same input in the same run, printed (never asserted).
//!
//! Model: `fixtures/detector/litter.onnx` (the lab's litter detector); if that
//! file is absent, `fixtures/detector/test_models/v8.onnx` (a 64x64 test
//! model, `tools/detector_test_models.py`), said so in the output. Input: a
//! fixed pseudo-random `[1, 3, H, W]` tensor in `[0, 1]`, written to a
//! temporary file that the peer reads, so both runtimes see the same values.
//!
//! rovmap: tract's optimised plan (single-threaded), `run_raw` (model only:
//! no letterbox, no decoding). Peer: `python3` running an onnxruntime
//! `InferenceSession` (CPU provider, `intra_op_num_threads = 1`,
//! `inter_op_num_threads = 1`), timed inside Python (no interpreter
//! start-up); it also reports the largest difference from tract's output. If
//! python3 or onnxruntime is missing the peer is reported as skipped.
//!
//! Each figure: one warm-up run, then the median (and the minimum, steadier on
//! a busy machine) of N runs (N = 50, or 5 with `ROVMAP_BENCH_QUICK=1`).
//! Plain `fn main()` harness (no criterion).
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)

use std::path::{Path, PathBuf};

use rovmap_core::detect::{Detector, DetectorOptions};
use rovmap_test_support::timing;

const PEER: &str = r#"
import json, sys, time
try:
    import numpy as np
    import onnxruntime as ort
except Exception as e:
    print(json.dumps({"error": "cannot import onnxruntime/numpy: %s" % e}))
    sys.exit(0)
model, input_path, tract_path, h, w, runs = sys.argv[1:7]
h, w, runs = int(h), int(w), int(runs)
opts = ort.SessionOptions()
opts.intra_op_num_threads = 1
opts.inter_op_num_threads = 1
sess = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
inp = sess.get_inputs()[0]
x = np.fromfile(input_path, dtype="<f4").reshape(1, 3, h, w)
if inp.type == "tensor(float16)":
    x = x.astype(np.float16)
feed = {inp.name: x}
out_name = sess.get_outputs()[0].name
y = sess.run([out_name], feed)[0]
ts = []
for _ in range(runs):
    t = time.perf_counter()
    y = sess.run([out_name], feed)[0]
    ts.append(time.perf_counter() - t)
ts.sort()
tract = np.fromfile(tract_path, dtype="<f4")
y = y.astype(np.float32).ravel()
diff = float(np.abs(y - tract).max()) if y.shape == tract.shape else None
print(json.dumps({"version": ort.__version__, "ms": ts[len(ts) // 2] * 1e3, "min_ms": ts[0] * 1e3,
                  "shape": list(sess.get_outputs()[0].shape), "max_abs_diff": diff}))
"#;

struct Peer {
    version: String,
    ms: f64,
    min_ms: f64,
    max_abs_diff: Option<f64>,
}

fn run_peer(model: &Path, input: &Path, tract_output: &Path, size: (u32, u32), runs: usize) -> Result<Peer, String> {
    let path = |p: &Path| p.display().to_string();
    let args = [path(model), path(input), path(tract_output), size.1.to_string(), size.0.to_string(), runs.to_string()];
    let line = timing::python_peer(PEER, &args)?;
    let v: serde_json::Value = serde_json::from_str(&line).map_err(|_| format!("the peer printed no JSON: {line}"))?;
    if let Some(e) = v.get("error").and_then(|e| e.as_str()) {
        return Err(e.to_string());
    }
    let f = |k: &str| v.get(k).and_then(|x| x.as_f64()).ok_or_else(|| format!("peer output lacks {k}"));
    Ok(Peer {
        version: v.get("version").and_then(|s| s.as_str()).unwrap_or("?").to_string(),
        ms: f("ms")?,
        min_ms: f("min_ms")?,
        max_abs_diff: v.get("max_abs_diff").and_then(|x| x.as_f64()),
    })
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn main() {
    let (runs, quick) = timing::runs(50);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let litter = root.join("fixtures/detector/litter.onnx");
    let (path, note) = if litter.is_file() {
        (litter, String::new())
    } else {
        (
            root.join("fixtures/detector/test_models/v8.onnx"),
            format!(
                "NOTE: {} is absent; timing the 64x64 test model fixtures/detector/test_models/v8.onnx instead",
                litter.display()
            ),
        )
    };
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let detector =
        Detector::from_onnx(&bytes, DetectorOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (w, h) = detector.input_size();
    // A fixed pseudo-random input in [0, 1] (Knuth's multiplicative hash).
    let input: Vec<f32> = (0..3 * w as usize * h as usize)
        .map(|i| ((i as u32).wrapping_mul(2_654_435_761) >> 24) as f32 / 255.0)
        .collect();

    let name = path.file_name().map_or_else(|| "?".into(), |n| n.to_string_lossy().into_owned());
    println!(
        "# detection bench ({name}: input {w}x{h}, output {:?}, {:?}, {} classes)",
        detector.output_shape(),
        detector.layout(),
        detector.class_names().len()
    );
    if !note.is_empty() {
        println!("{note}");
    }
    println!(
        "{} runs per figure (median after one warm-up){}; {}",
        runs,
        if quick { ", ROVMAP_BENCH_QUICK" } else { "" },
        if cfg!(debug_assertions) { "debug build: figures not meaningful" } else { "optimised build" }
    );

    let mut output = Vec::new();
    let tract = timing::median_and_min(runs, || {
        output = detector.run_raw(&input).expect("run_raw");
    });

    let dir = std::env::temp_dir();
    let input_path = dir.join(format!("rovmap_detection_bench_input_{}.f32", std::process::id()));
    let output_path = dir.join(format!("rovmap_detection_bench_tract_{}.f32", std::process::id()));
    let peer = std::fs::write(&input_path, f32_bytes(&input))
        .and_then(|()| std::fs::write(&output_path, f32_bytes(&output)))
        .map_err(|e| format!("cannot write the input for the peer: {e}"))
        .and_then(|()| run_peer(&path, &input_path, &output_path, (w, h), runs));
    let _ = std::fs::remove_file(&input_path);
    let _ = std::fs::remove_file(&output_path);

    println!();
    println!("| runtime | ms/inference (median) | min | time ratio tract/onnxruntime, medians (<1: tract faster) |");
    println!("|---|---:|---:|---|");
    let ratio = match &peer {
        Ok(p) => format!("{:.2}", timing::ms(tract.0) / p.ms),
        Err(_) => "peer skipped".to_string(),
    };
    println!("| tract (rovmap, 1 thread) | {:.3} | {:.3} | {ratio} |", timing::ms(tract.0), timing::ms(tract.1));
    match &peer {
        Ok(p) => println!("| onnxruntime {} (python), 1 thread | {:.3} | {:.3} | 1 |", p.version, p.ms, p.min_ms),
        Err(e) => println!("| onnxruntime (python) | skipped: {e} | - | - |"),
    }
    println!();
    if let Ok(p) = &peer {
        match p.max_abs_diff {
            Some(d) => println!("max |tract - onnxruntime| over the {} output values: {d:e}", output.len()),
            None => println!("onnxruntime's output has another shape than tract's {:?}", detector.output_shape()),
        }
    }
}
