//! rovmap against other people's tools, on their own terms: a recording the
//! Foxglove schemas' own Python packages wrote in protobuf, and `evo_ape`
//! reading rovmap's TUM files.
//!
//! These need a Python environment with PyPI's `mcap`, `mcap-ros2-support`,
//! `mcap-protobuf-support`, `foxglove-schemas-protobuf` and `evo`:
//! `scripts/tool-venv.sh` makes it and `scripts/test.sh` runs them with
//! `ROVMAP_TOOL_VENV` set. Plain `cargo test` leaves them out (ignored).

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

/// The tool venv's `bin/` directory.
fn venv_bin() -> PathBuf {
    let venv = std::env::var_os("ROVMAP_TOOL_VENV")
        .expect("ROVMAP_TOOL_VENV must name the tool venv (bash scripts/tool-venv.sh makes it)");
    PathBuf::from(venv).join("bin")
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("interop-{name}"));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn run(command: &mut Command) -> String {
    let output = command.output().unwrap_or_else(|e| panic!("cannot run {command:?}: {e}"));
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(output.status.success(), "{command:?} failed:\n{stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    stdout
}

/// `rovmap process RECORDING -o PREFIX`; returns the report.
fn process(recording: &Path, prefix: &Path) -> serde_json::Value {
    run(Command::new(env!("CARGO_BIN_EXE_rovmap")).arg("process").arg(recording).arg("-o").arg(prefix));
    let report = std::fs::read_to_string(
        prefix.with_file_name(format!("{}_report.json", prefix.file_name().unwrap().to_string_lossy())),
    )
    .expect("report written");
    serde_json::from_str(&report).expect("report is JSON")
}

/// `rovmap process fixtures/demo.mcap`, run once for both tests of this
/// binary (they run side by side): its output prefix and report.
fn demo_processed() -> &'static (PathBuf, serde_json::Value) {
    static DEMO: std::sync::OnceLock<(PathBuf, serde_json::Value)> = std::sync::OnceLock::new();
    DEMO.get_or_init(|| {
        let prefix = scratch_dir("demo").join("demo");
        let report = process(&repo("fixtures/demo.mcap"), &prefix);
        (prefix, report)
    })
}

fn sibling(prefix: &Path, suffix: &str) -> PathBuf {
    prefix.with_file_name(format!("{}{suffix}", prefix.file_name().unwrap().to_string_lossy()))
}

/// The demo written again by `tools/protobuf_twin.py` (Foxglove's
/// CompressedImage, CameraCalibration, PoseInFrame and FrameTransforms from
/// `foxglove-schemas-protobuf`, ROS-shaped protobuf for the IMU, pressure and
/// tilt), in protobuf and in Foxglove's JSON encoding, replays to the same
/// report, map and trajectories as the original, to the bit.
#[test]
#[ignore = "needs the tool venv (scripts/tool-venv.sh); scripts/test.sh runs it"]
fn foxglove_schema_twins_in_protobuf_and_json_replay_as_their_ros2_original() {
    let dir = scratch_dir("foxglove-twins");
    let (ros, original) = demo_processed();
    assert!(original["fused"]["evaluation"]["rmse_m"].as_f64().is_some(), "the demo's map is evaluated");
    for (encoding, flags) in [("protobuf", &[][..]), ("json", &["--json"][..])] {
        let twin = dir.join(format!("demo_{encoding}.mcap"));
        run(Command::new(venv_bin().join("python"))
            .arg(repo("tools/protobuf_twin.py"))
            .arg(repo("fixtures/demo.mcap"))
            .arg(&twin)
            .args(flags));
        let info = run(Command::new(env!("CARGO_BIN_EXE_rovmap")).arg("info").arg(&twin));
        let wire = if encoding == "json" { "jsonschema/json" } else { "protobuf/protobuf" };
        for schema in [
            "foxglove.CompressedImage",
            "foxglove.CameraCalibration",
            "foxglove.PoseInFrame",
            "foxglove.FrameTransforms",
        ] {
            assert!(info.contains(schema) && info.contains(wire), "{schema} in {wire}:\n{info}");
        }
        let prefix = dir.join(encoding);
        let replayed = process(&twin, &prefix);
        assert_eq!(&replayed, original, "{encoding}: the same report");
        for suffix in ["_map.json", "_map.csv", "_pose.tum", "_pose_smoothed.tum", "_truth.tum"] {
            let a = std::fs::read(sibling(ros, suffix)).expect("written");
            let b = std::fs::read(sibling(&prefix, suffix)).expect("written");
            assert!(a == b, "{encoding}: {suffix} differs");
        }
    }
}

/// `evo_ape tum TRUTH.tum ESTIMATE.tum` on the two files `rovmap process`
/// writes gives the RMSE the report states as evo's, to 0.1 mm, for both
/// trajectories, over the same number of pairs.
#[test]
#[ignore = "needs the tool venv (scripts/tool-venv.sh); scripts/test.sh runs it"]
fn evo_ape_on_rovmaps_tum_files_reproduces_the_reported_ape() {
    let dir = scratch_dir("evo");
    let (prefix, report) = demo_processed();
    for (suffix, key) in [("_pose.tum", "filtered"), ("_pose_smoothed.tum", "smoothed")] {
        let stated = &report["pose_ape_evo"][key];
        let out = run(Command::new(venv_bin().join("evo_ape"))
            .env("MPLBACKEND", "Agg")
            .env("HOME", &dir)
            .args(["tum", "-v"])
            .arg(sibling(prefix, "_truth.tum"))
            .arg(sibling(prefix, suffix)));
        let figure = |name: &str| -> f64 {
            let line =
                out.lines().find(|l| l.trim_start().starts_with(name)).unwrap_or_else(|| panic!("{name} in\n{out}"));
            line.split_whitespace().nth(1).expect("value").parse().expect("number")
        };
        let (rmse, stated_rmse) = (figure("rmse"), stated["rmse_m"].as_f64().expect("rmse_m"));
        assert!((rmse - stated_rmse).abs() < 1e-4, "{key}: evo {rmse} m, rovmap {stated_rmse} m\n{out}");
        assert!((figure("max") - stated["max_m"].as_f64().unwrap()).abs() < 1e-4, "{key}: max\n{out}");
        let pairs = stated["pairs"].as_u64().expect("pairs");
        assert!(out.contains(&format!("Found {pairs} of max.")), "{key}: {pairs} pairs\n{out}");
        eprintln!("{key}: evo_ape {rmse:.6} m, rovmap {stated_rmse:.6} m, {pairs} pairs");
    }
}
