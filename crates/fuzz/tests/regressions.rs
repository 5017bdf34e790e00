//! Every input the fuzzer ever found a problem with (`fuzz/regressions/*.mcap`)
//! runs through the target without panicking, hanging, allocating without
//! bound or recovering fewer messages than the `mcap` crate's reader: the
//! corpus of findings so far stays as tests.

use rovmap_fuzz::runner::{ALLOC_LIMIT, REPLAY_LIMIT};
use rovmap_fuzz::{regressions_dir, replay};

#[test]
fn every_saved_reproducer_runs_cleanly() {
    let dir = regressions_dir();
    assert!(dir.join("README.md").is_file(), "{} should hold a README.md", dir.display());
    // A reproducer that still hangs (past REPLAY_LIMIT) or still allocates past
    // the hard limit ends this test process with status 1, naming the file.
    let results = replay(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut failures = Vec::new();
    for r in &results {
        let name = r.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if let Some(p) = &r.panic {
            failures.push(format!("{name}: panicked at {}: {}\n    frames: {}", p.location, p.message, p.frames()));
        } else if r.usage.peak > ALLOC_LIMIT {
            failures.push(format!(
                "{name}: allocated {} MiB at once (limit {} MiB; largest single allocation {} bytes)\n    at: {}",
                r.usage.peak >> 20,
                ALLOC_LIMIT >> 20,
                r.usage.largest,
                r.alloc_site.as_deref().unwrap_or("?")
            ));
        }
        if let Some(loss) = &r.loss {
            failures.push(format!("{name}: silent loss: {loss}"));
        }
        eprintln!("{name}: {:.3} s", r.elapsed.as_secs_f64());
    }
    assert!(
        failures.is_empty(),
        "{} of {} reproducers in {} fail (hang limit {} s):\n{}",
        failures.len(),
        results.len(),
        dir.display(),
        REPLAY_LIMIT.as_secs(),
        failures.join("\n")
    );
}
