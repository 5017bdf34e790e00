//! The fuzzer itself: its seeds are valid, and a short run finds new features.

use std::time::{Duration, Instant};

use rovmap_fuzz::seeds::seeds;
use rovmap_fuzz::target::VIEW_NAMES;
use rovmap_fuzz::{fuzz_with, observe, FuzzOptions, Target};

#[test]
fn every_seed_opens_and_decodes_without_problems() {
    let mut views = 0;
    for seed in seeds().into_iter().filter(|s| !s.name.starts_with("bomb-")) {
        let start = Instant::now();
        let seen = observe(&seed.data);
        eprintln!(
            "{}: {} bytes, {} messages, {:.3} s, {:?}",
            seed.name,
            seed.data.len(),
            seen.messages,
            start.elapsed().as_secs_f64(),
            seen.problems
        );
        assert!(seen.opened && seen.messages > 0, "{}: {seen:?}", seed.name);
        // Allowed: the scan notice; the EKF rejecting outliers (the odometry
        // pose gate is tight on purpose); seeds without the pose/twist topics;
        // the original ROS 1 bag, which has no /tf_static for its IMU.
        let expected = |p: &str| {
            // (Problems are normalised and cut at 40 characters: "is not in the record|...".)
            p.starts_with("scanned: ")
                || p.contains("Mahalanobis distance")
                || p.contains("is not in the record")
                || p.contains("no /tf_static was received")
        };
        let unexpected: Vec<_> = seen.problems.iter().filter(|p| !expected(p)).collect();
        assert!(unexpected.is_empty(), "{}: {unexpected:?}", seed.name);
        assert_eq!(seen.view_errors, 0, "{}", seed.name);
        views |= seen.views;
    }
    let missing: Vec<_> = (0..VIEW_NAMES.len()).filter(|i| views & (1 << i) == 0).map(|i| VIEW_NAMES[i]).collect();
    assert!(missing.is_empty(), "no seed reaches {missing:?}");
}

#[test]
fn a_short_run_executes_inputs_and_grows_the_corpus() {
    let out = std::env::temp_dir().join(format!("rovmap-fuzz-harness-{}", std::process::id()));
    // This checks the harness, not the core: without the EKF, whose known
    // bugs (fuzz/regressions/) would end the run, and which `fuzz_for` and the
    // CI run include.
    let options = FuzzOptions {
        duration: Duration::from_secs(3),
        seed: 0x1234_5678,
        out_dir: out.clone(),
        target: Target { ekf: false, ..Target::default() },
    };
    let report = fuzz_with(&options);
    eprintln!("{report}");
    assert!(report.executions > 100, "{report}");
    assert!(report.corpus_size > report.seeds, "{report}");
    let _ = std::fs::remove_dir_all(&out);
}
