//! Helpers the pipeline integration tests share: the workspace, the demo
//! recording, and committed scenarios rendered by the simulator.

use std::path::PathBuf;

use rovmap_core::pipeline::profile::Profile;

/// The workspace root.
pub fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Renders a committed scenario (optionally shortened) to MCAP bytes, with the
/// profile a user of that set-up would write (the IMU's yaw offset).
pub fn render(name: &str, duration_s: Option<f64>) -> (Vec<u8>, Profile) {
    let text = std::fs::read_to_string(workspace().join("fixtures/scenarios").join(name)).expect("scenario");
    let mut scenario = rovmap_sim::Scenario::from_toml(&text).expect("scenario parses");
    if let Some(d) = duration_s {
        scenario.duration_s = d;
    }
    let mut profile = Profile::default();
    profile.imu.yaw_offset_deg = scenario.imu.yaw_offset_deg;
    (rovmap_sim::simulate(&scenario, &mut |_| {}).expect("simulate"), profile)
}

/// The bundled demo recording.
pub fn demo() -> Vec<u8> {
    std::fs::read(workspace().join("fixtures/demo.mcap")).expect("fixtures/demo.mcap")
}
