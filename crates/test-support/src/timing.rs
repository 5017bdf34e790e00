//! The benches' plain harness (no criterion): timed calls, the quick mode,
//! and a peer measured by a Python script in the same run.

use std::hint::black_box;
use std::process::Command;
use std::time::{Duration, Instant};

/// Median and minimum of `runs` timed calls after one warm-up.
pub fn median_and_min<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, Duration) {
    black_box(f());
    let mut samples: Vec<Duration> = (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            black_box(f());
            t.elapsed()
        })
        .collect();
    samples.sort_unstable();
    (samples[samples.len() / 2], samples[0])
}

/// How many runs a figure takes: `full`, or 5 with `ROVMAP_BENCH_QUICK=1`;
/// and whether that quick mode is on.
pub fn runs(full: usize) -> (usize, bool) {
    let quick = std::env::var("ROVMAP_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0");
    (if quick { 5 } else { full }, quick)
}

/// Runs `python3 -c SCRIPT ARGS..` and returns the last line it printed
/// (the peer's JSON), or why it could not (python3 missing, a failed run
/// with its standard error).
pub fn python_peer(script: &str, args: &[String]) -> Result<String, String> {
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .map_err(|e| format!("python3 not runnable: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    match text.lines().last() {
        Some(line) if out.status.success() || line.starts_with('{') => Ok(line.to_string()),
        _ => Err(format!("python3 exited with {}: {}", out.status, String::from_utf8_lossy(&out.stderr).trim())),
    }
}

/// Milliseconds.
pub fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
