//! rovmap in the browser: wasm-bindgen types over rovmap-core, and nothing else.
//!
//! The page (or its worker) hands over the recording's bytes; everything is
//! computed by the same core functions the CLI calls.

use wasm_bindgen::prelude::*;

use rovmap_core::ekf::config::EkfConfig;
use rovmap_core::ekf::filter::index::*;
use rovmap_core::pipeline::{self, engine::replay_pose, evaluation::pose_rmse, export, profile::Profile, roles::candidate_roles};
use rovmap_core::recording::{Access, MemorySource, Recording};

/// An opened recording held in memory.
#[wasm_bindgen]
pub struct WasmRecording {
    bytes: Vec<u8>,
    recording: Recording,
}

#[wasm_bindgen]
impl WasmRecording {
    /// Opens a recording from its bytes (summary and index, or a scan).
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: Vec<u8>) -> Result<WasmRecording, JsError> {
        let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {})
            .map_err(|e| JsError::new(&e.to_string()))?;
        Ok(WasmRecording { bytes, recording })
    }

    /// Topics, types, counts, roles and how the file was read, as JSON.
    #[wasm_bindgen(js_name = infoJson)]
    pub fn info_json(&self) -> String {
        let r = &self.recording;
        let channels: Vec<_> = r
            .channels
            .values()
            .map(|c| {
                serde_json::json!({
                    "topic": c.topic,
                    "type": c.schema_name,
                    "encoding": format!("{}/{}", c.schema_encoding, c.message_encoding),
                    "count": c.message_count,
                    "roles": candidate_roles(&c.schema_name).iter().map(|role| role.describe()).collect::<Vec<_>>(),
                })
            })
            .collect();
        let access = match &r.access {
            Access::Indexed => serde_json::json!({ "indexed": true }),
            Access::Scanned(s) => serde_json::json!({
                "indexed": false, "reason": s.reason, "recovered_bytes": s.recovered_bytes,
                "file_bytes": s.file_bytes, "stopped": s.stopped,
            }),
        };
        serde_json::json!({
            "size_bytes": r.size_bytes,
            "duration_secs": r.duration_secs(),
            "message_count": r.message_count,
            "access": access,
            "channels": channels,
            "warnings": r.warnings,
        })
        .to_string()
    }

    /// Runs robot_localization's EKF (ROS 2 parameter YAML) and returns the
    /// trajectory as TUM text.
    #[wasm_bindgen(js_name = runEkfTum)]
    pub fn run_ekf_tum(&self, parameters_yaml: &str) -> Result<String, JsError> {
        let config = EkfConfig::from_ros_yaml(parameters_yaml, None).map_err(|e| JsError::new(&e.to_string()))?;
        let replay = pipeline::replay_ekf(&self.recording, &mut MemorySource(&self.bytes), config, &mut |_, _| {})
            .map_err(|e| JsError::new(&e.to_string()))?;
        Ok(export::tum(&replay.trajectory))
    }

    /// Runs the pose pipeline (overhead camera + IMU + barometer -> EKF) with a
    /// profile (TOML; empty: the lab's) and returns JSON: the trajectory, the
    /// ground truth, the RMSE against it and the counts.
    #[wasm_bindgen(js_name = replayPoseJson)]
    pub fn replay_pose_json(&self, profile_toml: &str) -> Result<String, JsError> {
        let profile = Profile::from_toml(profile_toml).map_err(|e| JsError::new(&e.to_string()))?;
        let replay = replay_pose(&self.recording, &mut MemorySource(&self.bytes), profile, &mut |_, _| {})
            .map_err(|e| JsError::new(&e.to_string()))?;
        let rmse = pose_rmse(&replay.trajectory, &replay.ground_truth, 1.0);
        let trajectory: Vec<[f64; 5]> =
            replay.trajectory.iter().map(|s| [s.stamp_secs, s.state[X], s.state[Y], s.state[Z], s.state[YAW]]).collect();
        let truth: Vec<[f64; 5]> =
            replay.ground_truth.iter().map(|g| [g.stamp_secs, g.position[0], g.position[1], g.position[2], g.rpy[2]]).collect();
        let c = &replay.counts;
        Ok(serde_json::json!({
            "trajectory": trajectory,
            "truth": truth,
            "rmse": rmse,
            "counts": {
                "overhead_frames": c.overhead_frames, "patch_found": c.patch_found, "patch_lost": c.patch_lost,
                "fixes_used": c.fixes_used, "fixes_rejected_jump": c.fixes_rejected_jump, "depth_used": c.depth_used,
            },
            "warnings": replay.warnings,
        })
        .to_string())
    }
}
