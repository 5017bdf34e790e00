//! `cargo bench -p rovmap-core --bench segmentation`: yellow-patch segmentation
//! of one 1920x1080 frame (`fixtures/segmentation/synthetic_pool.png`), rovmap
//! vs opencv-python on the same frame in the same run, printed (never
//! asserted).
//!
//! rovmap: `Segmenter::segment` with the lab's bounds (HSV, in-range mask,
//! largest 8-connected region), reused from frame to frame, also with a
//! radius-2 opening. Peer: `python3` running `cv2.cvtColor(BGR2HSV)` +
//! `cv2.inRange` + `cv2.connectedComponentsWithStats(connectivity=8)` + the
//! largest component's argmax, timed inside Python (no interpreter start-up),
//! with `cv2.setNumThreads(1)` and with OpenCV's default thread count. If
//! python3 or cv2 is missing the peer is reported as skipped.
//!
//! Each figure: one warm-up run, then the median (and the minimum, steadier on
//! a busy machine) of N runs (N = 50, or 5 with `ROVMAP_BENCH_QUICK=1`).
//! Plain `fn main()` harness (no criterion).
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)

use std::path::PathBuf;
use std::time::Duration;

use rovmap_core::segmentation::{ChannelOrder, HsvBounds, Segmentation, Segmenter, SegmenterOptions};
use rovmap_test_support::timing;

const PEER: &str = r#"
import json, sys, time
try:
    import cv2
    import numpy as np
except Exception as e:
    print(json.dumps({"error": "cannot import cv2/numpy: %s" % e}))
    sys.exit(0)
path, runs = sys.argv[1], int(sys.argv[2])
bgr = cv2.imread(path, cv2.IMREAD_COLOR)
if bgr is None:
    print(json.dumps({"error": "cv2.imread failed on " + path}))
    sys.exit(0)
lo, hi = (20, 98, 115), (50, 255, 255)
def segment():
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, lo, hi)
    k, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if k < 2:
        return 0, (float("nan"), float("nan"))
    i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return int(stats[i, cv2.CC_STAT_AREA]), (float(cents[i][0]), float(cents[i][1]))
def timed():
    segment()
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        r = segment()
        ts.append(time.perf_counter() - t)
    ts.sort()
    return ts[len(ts) // 2] * 1e3, ts[0] * 1e3, r
out = {"version": cv2.__version__}
out["all_threads"] = cv2.getNumThreads()
out["all_ms"], out["all_min_ms"], r = timed()
cv2.setNumThreads(1)
out["one_threads"] = cv2.getNumThreads()
out["one_ms"], out["one_min_ms"], r = timed()
out["area"], out["centroid"] = r[0], list(r[1])
print(json.dumps(out))
"#;

struct Peer {
    version: String,
    one_ms: f64,
    one_min_ms: f64,
    all_ms: f64,
    all_min_ms: f64,
    all_threads: i64,
    area: u64,
    centroid: (f64, f64),
}

fn run_peer(path: &std::path::Path, runs: usize) -> Result<Peer, String> {
    let args = [path.display().to_string(), runs.to_string()];
    let line = timing::python_peer(PEER, &args)?;
    let v: serde_json::Value = serde_json::from_str(&line).map_err(|_| format!("the peer printed no JSON: {line}"))?;
    if let Some(e) = v.get("error").and_then(|e| e.as_str()) {
        return Err(e.to_string());
    }
    let f = |k: &str| v.get(k).and_then(|x| x.as_f64()).ok_or_else(|| format!("peer output lacks {k}"));
    let c = v.get("centroid").and_then(|c| c.as_array()).ok_or("peer output lacks centroid")?;
    let ci = |i: usize| c.get(i).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
    Ok(Peer {
        version: v.get("version").and_then(|s| s.as_str()).unwrap_or("?").to_string(),
        one_ms: f("one_ms")?,
        one_min_ms: f("one_min_ms")?,
        all_ms: f("all_ms")?,
        all_min_ms: f("all_min_ms")?,
        all_threads: v.get("all_threads").and_then(|x| x.as_i64()).unwrap_or(0),
        area: f("area")? as u64,
        centroid: (ci(0), ci(1)),
    })
}

fn main() {
    let (runs, quick) = timing::runs(50);
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/segmentation/synthetic_pool.png");
    let img = image::open(&path).expect("synthetic_pool.png").to_rgb8();
    let (w, h) = img.dimensions();
    let rgb = img.into_raw();
    let bgr: Vec<u8> = rgb.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();

    println!("# segmentation bench ({w}x{h} synthetic pool frame, lab bounds H 20-50 S 98-255 V 115-255)");
    println!(
        "{} runs per figure (median after one warm-up){}; {}",
        runs,
        if quick { ", ROVMAP_BENCH_QUICK" } else { "" },
        if cfg!(debug_assertions) { "debug build: figures not meaningful" } else { "optimised build" }
    );

    let mut seg = Segmenter::new(HsvBounds::LAB, SegmenterOptions::default());
    let mut result: Option<Segmentation> = None;
    let t_rgb = timing::median_and_min(runs, || result = seg.segment(&rgb, w, h, ChannelOrder::Rgb).ok());
    let t_bgr = timing::median_and_min(runs, || seg.segment(&bgr, w, h, ChannelOrder::Bgr).ok());
    let mut opened = Segmenter::new(HsvBounds::LAB, SegmenterOptions { opening_radius_px: 2 });
    let t_open = timing::median_and_min(runs, || opened.segment(&rgb, w, h, ChannelOrder::Rgb).ok());
    let largest = result.and_then(|r| r.largest);

    let peer = run_peer(&path, runs);
    println!();
    println!("| measurement | ms/frame (median) | min | time ratio rovmap/OpenCV, medians (<1: rovmap faster) |");
    println!("|---|---:|---:|---|");
    let ratio = |(t, _): (Duration, Duration)| match &peer {
        Ok(p) => format!(
            "{:.2} vs 1 thread, {:.2} vs {} threads",
            timing::ms(t) / p.one_ms,
            timing::ms(t) / p.all_ms,
            p.all_threads
        ),
        Err(_) => "peer skipped".to_string(),
    };
    let row = |what: &str, t: (Duration, Duration), r: String| {
        println!("| {what} | {:.3} | {:.3} | {r} |", timing::ms(t.0), timing::ms(t.1));
    };
    row("rovmap, rgb8", t_rgb, ratio(t_rgb));
    row("rovmap, bgr8", t_bgr, ratio(t_bgr));
    row("rovmap, rgb8 + opening r=2 (OpenCV not timed with it)", t_open, "-".into());
    match &peer {
        Ok(p) => {
            println!("| OpenCV {} (python), 1 thread | {:.3} | {:.3} | 1 |", p.version, p.one_ms, p.one_min_ms);
            println!(
                "| OpenCV {} (python), default {} threads | {:.3} | {:.3} | 1 |",
                p.version, p.all_threads, p.all_ms, p.all_min_ms
            );
        }
        Err(e) => println!("| OpenCV (python) | skipped: {e} | - | - |"),
    }
    println!();
    if let Some(l) = largest {
        println!(
            "rovmap largest region: area {} px, centroid ({:.6}, {:.6}), bbox {:?}",
            l.area_px, l.centroid.0, l.centroid.1, l.bbox
        );
    }
    if let Ok(p) = &peer {
        println!("OpenCV largest component: area {} px, centroid ({:.6}, {:.6})", p.area, p.centroid.0, p.centroid.1);
        if let Some(l) = largest {
            let same = l.area_px == p.area
                && (l.centroid.0 - p.centroid.0).abs() < 1e-9
                && (l.centroid.1 - p.centroid.1).abs() < 1e-9;
            println!("results agree: {same}");
        }
    }
}
