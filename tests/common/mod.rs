//! Helpers the pipeline integration tests share: the workspace, the demo
//! recording, committed scenarios rendered by the simulator, the bundled
//! detector, and replays shared by every test of a binary.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, LazyLock, Mutex, OnceLock};

use rovmap_core::detect::{Detector, DetectorOptions};
use rovmap_core::pipeline::offline::replay;
use rovmap_core::pipeline::profile::Profile;
use rovmap_core::pipeline::replay::Replay;
use rovmap_core::recording::{MemorySource, Recording};

/// The workspace root.
pub fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Renders a committed scenario (optionally shortened) to MCAP bytes, with the
/// profile a user of that set-up would write (the IMU's yaw offset).
///
/// Renders are cached under cargo's per-target scratch folder, keyed by the
/// scenario text, the duration and every source file of the simulator and the
/// core, so the pose and litter test binaries render each scenario once per
/// change of the code, not once per test.
pub fn render(name: &str, duration_s: Option<f64>) -> (Vec<u8>, Profile) {
    let text = std::fs::read_to_string(workspace().join("fixtures/scenarios").join(name)).expect("scenario");
    let mut scenario = rovmap_sim::Scenario::from_toml(&text).expect("scenario parses");
    if let Some(d) = duration_s {
        scenario.duration_s = d;
    }
    let mut profile = Profile::default();
    profile.imu.yaw_offset_deg = Some(scenario.imu.yaw_offset_deg);
    let folder = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("scenario-renders");
    let stem = format!("{name}-{}", duration_s.map_or("full".to_string(), |d| format!("{d}s")));
    let cached = folder.join(format!("{stem}-{:016x}.mcap", render_key(&text, duration_s)));
    // One render per scenario and duration in this binary: a test asking
    // while another renders it waits for that render (not a second one).
    type Cells = Mutex<HashMap<PathBuf, Arc<OnceLock<Vec<u8>>>>>;
    static RENDERS: LazyLock<Cells> = LazyLock::new(Default::default);
    let cell = RENDERS.lock().expect("render cells").entry(cached.clone()).or_default().clone();
    let bytes = cell.get_or_init(|| render_cached(&scenario, &folder, &stem, &cached)).clone();
    (bytes, profile)
}

/// The render at `cached` if an earlier run left it, or a new one written
/// there (and older renders of the same `stem` removed).
fn render_cached(scenario: &rovmap_sim::Scenario, folder: &std::path::Path, stem: &str, cached: &PathBuf) -> Vec<u8> {
    if let Ok(bytes) = std::fs::read(cached) {
        return bytes;
    }
    let bytes = rovmap_sim::simulate(scenario, &mut |_| {}).expect("simulate");
    std::fs::create_dir_all(folder).expect("render cache folder");
    // Renders of older code are removed, so the cache holds one per scenario.
    for entry in std::fs::read_dir(folder).expect("render cache folder").flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        if file.starts_with(&format!("{stem}-")) && file.ends_with(".mcap") && &entry.path() != cached {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    // Written aside and renamed, so a concurrent test never reads half a file.
    let partial = cached.with_extension(format!("{}.{:?}.partial", std::process::id(), std::thread::current().id()));
    std::fs::write(&partial, &bytes).expect("render cache write");
    std::fs::rename(&partial, cached).expect("render cache rename");
    bytes
}

/// What a render depends on: the scenario, its duration, and the code that
/// renders and encodes it: every file under `crates/sim/src` and the two
/// core layers the simulator draws and writes with (`rovmap-recording`: the
/// messages and the MCAP writer; `rovmap-vision`: the camera models); so a
/// change to the estimation, mapping, detection or application layers
/// replays the cached renders instead of rendering every scenario again.
fn render_key(scenario_text: &str, duration_s: Option<f64>) -> u64 {
    use std::hash::{Hash, Hasher};
    fn hash_tree(dir: &std::path::Path, hasher: &mut impl Hasher) {
        let mut entries: Vec<_> =
            std::fs::read_dir(dir).expect("source folder").map(|e| e.expect("entry").path()).collect();
        entries.sort();
        for path in entries {
            if path.is_dir() {
                hash_tree(&path, hasher);
            } else {
                path.strip_prefix(workspace()).unwrap_or(&path).hash(hasher);
                std::fs::read(&path).expect("source file").hash(hasher);
            }
        }
    }
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    scenario_text.hash(&mut hasher);
    duration_s.map(f64::to_bits).hash(&mut hasher);
    for dir in ["crates/sim/src", "crates/core/recording/src", "crates/core/vision/src"] {
        hash_tree(&workspace().join(dir), &mut hasher);
    }
    std::fs::read(workspace().join("Cargo.lock")).expect("Cargo.lock").hash(&mut hasher);
    hasher.finish()
}

/// The bundled demo recording.
pub fn demo() -> Vec<u8> {
    std::fs::read(workspace().join("fixtures/demo.mcap")).expect("fixtures/demo.mcap")
}

/// The bundled detector, loaded (and optimised by tract) once per test binary.
pub fn detector() -> Arc<Detector> {
    static DETECTOR: LazyLock<Arc<Detector>> = LazyLock::new(|| {
        let bytes =
            std::fs::read(workspace().join("fixtures/detector/litter.onnx")).expect("fixtures/detector/litter.onnx");
        Arc::new(Detector::from_onnx(&bytes, DetectorOptions::default()).expect("the bundled detector loads"))
    });
    DETECTOR.clone()
}

/// The whole replay of the recording `bytes` with `profile`, with the bundled
/// detector or without, run once per test binary: every test asking for the
/// same recording (by content), profile and detector gets the same replay (a
/// test asking while another runs it waits for it).
pub fn replayed(bytes: &[u8], profile: &Profile, with_detector: bool) -> Arc<Replay> {
    type Cells = Mutex<HashMap<String, Arc<OnceLock<Arc<Replay>>>>>;
    static REPLAYS: LazyLock<Cells> = LazyLock::new(Default::default);
    use std::hash::{Hash, Hasher};
    let mut content = std::collections::hash_map::DefaultHasher::new();
    bytes.hash(&mut content);
    let key = format!(
        "{:016x}, detector {with_detector}, {}",
        content.finish(),
        serde_json::to_string(profile).expect("the profile serialises")
    );
    let cell = REPLAYS.lock().expect("replay cache").entry(key).or_default().clone();
    cell.get_or_init(|| {
        let recording = Recording::open(&mut MemorySource(bytes), &mut |_, _| {}).expect("open");
        let detector = with_detector.then(detector);
        let replay = replay(&recording, &mut MemorySource(bytes), profile.clone(), detector, &mut |_, _| {});
        Arc::new(replay.expect("replay"))
    })
    .clone()
}
