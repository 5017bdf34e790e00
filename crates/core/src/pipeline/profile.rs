//! The experiment profile: which topic plays which role, calibrations, frames,
//! thresholds and EKF parameters. Serde (TOML or JSON), with the lab's values
//! (`../shared/seed/LAB_SETUP.md`) as defaults, so an empty profile runs the
//! paper's pipeline.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::camera::PinholeCamera;
use crate::detect::DetectionThresholds;
use crate::ekf::config::{EkfConfig, FilterNode};
use crate::msgs::mavlink::ScaledPressureMessage;
use crate::segmentation::SegmentationConfig;

/// The pseudo-topic on which the engine hands overhead fixes to the EKF.
pub const OVERHEAD_FIX_TOPIC: &str = "/rovmap/overhead_fix";
/// The pseudo-topic on which the engine hands barometer depths to the EKF.
pub const DEPTH_TOPIC: &str = "/rovmap/depth";

/// The lab's robot_localization configuration: imu0 = roll, pitch, yaw and
/// their rates; pose0 = overhead-camera x, y; pose1 = barometer z; 20 Hz; the
/// lab's process noise. The engine points `imu0` at the IMU topic and the pose
/// inputs at its own pseudo-topics (see [`EkfInputs`]).
pub const LAB_EKF_PARAMETERS: &str = r#"rovmap_ekf:
  ros__parameters:
    frequency: 20.0
    sensor_timeout: 0.1
    two_d_mode: false
    map_frame: map
    odom_frame: odom
    base_link_frame: base_link
    world_frame: map
    imu0: /mavros/imu/data
    imu0_config: [false, false, false,
                  true,  true,  true,
                  false, false, false,
                  true,  true,  true,
                  false, false, false]
    imu0_remove_gravitational_acceleration: true
    pose0: /rovmap/overhead_fix
    pose0_config: [true,  true,  false,
                   false, false, false,
                   false, false, false,
                   false, false, false,
                   false, false, false]
    pose1: /rovmap/depth
    pose1_config: [false, false, true,
                   false, false, false,
                   false, false, false,
                   false, false, false,
                   false, false, false]
    process_noise_covariance: [0.1, 0.1, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015]
    initial_estimate_covariance: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
"#;

/// Everything an experiment's replay depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Profile {
    /// Which topic plays which role (empty: chosen from types and names).
    pub topics: TopicRoles,
    /// Frame names.
    pub frames: Frames,
    /// The overhead camera.
    pub overhead_camera: OverheadCamera,
    /// HSV segmentation of the patch.
    pub segmentation: SegmentationConfig,
    /// From the patch's pixel to an EKF position measurement.
    pub overhead_fix: OverheadFixParams,
    /// From pressure to depth.
    pub depth: DepthParams,
    /// IMU corrections.
    pub imu: ImuParams,
    /// Which robot_localization inputs carry the engine's measurements.
    pub ekf_inputs: EkfInputs,
    /// The ROV's camera.
    pub rov_camera: RovCamera,
    /// Litter detection in the ROV camera.
    pub detection: DetectionThresholds,
    /// Multi-object tracking of the detections.
    pub tracking: crate::tracking::TrackerConfig,
    /// From tracked detections to the litter map.
    pub mapping: MappingParams,
    /// Matching the map to ground truth.
    pub evaluation: EvaluationParams,
    /// robot_localization's configuration: a ROS 2 parameter file (YAML) or a
    /// roslaunch file (XML), as text.
    pub ekf_parameters: String,
    /// Which node of `ekf_parameters` runs, in which namespace, with which
    /// launch arguments (`name`, `namespace`, `launch_args`).
    pub ekf_node: FilterNode,
    /// The files `ekf_parameters` names (a launch file's `<include>`s and
    /// `<rosparam command="load">` files), by file name: the page has no
    /// folder to look beside the launch file in, so they travel with the
    /// profile (picked with the launch file on import).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub ekf_files: BTreeMap<String, String>,
    /// Filter snapshots for seeking are taken this often (log time), seconds.
    pub snapshot_interval_s: f64,
    /// The clock the replay runs on: header stamps (`"header"`,
    /// robot_localization's way) or log times (`"log_time"`, for recordings
    /// whose stamps are zero or far from when they were recorded).
    pub clock: super::clock::Clock,
}

impl Default for Profile {
    fn default() -> Self {
        Profile {
            topics: TopicRoles::default(),
            frames: Frames::default(),
            overhead_camera: OverheadCamera::default(),
            segmentation: SegmentationConfig::default(),
            overhead_fix: OverheadFixParams::default(),
            depth: DepthParams::default(),
            imu: ImuParams::default(),
            ekf_inputs: EkfInputs::default(),
            rov_camera: RovCamera::default(),
            detection: DetectionThresholds::default(),
            tracking: crate::tracking::TrackerConfig::default(),
            mapping: MappingParams::default(),
            evaluation: EvaluationParams::default(),
            ekf_parameters: LAB_EKF_PARAMETERS.to_string(),
            ekf_node: FilterNode::default(),
            ekf_files: BTreeMap::new(),
            snapshot_interval_s: 2.0,
            clock: super::clock::Clock::Header,
        }
    }
}

/// A path's last component (`$(find pkg)/launch/x.launch` -> `x.launch`).
fn file_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

/// A profile that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// TOML syntax or an unknown/mistyped key.
    #[error("profile (TOML): {0}")]
    Toml(String),
    /// JSON syntax or an unknown/mistyped key.
    #[error("profile (JSON): {0}")]
    Json(String),
    /// A key set by name that the profile does not have, or a wrong value.
    #[error("{0}")]
    Key(String),
    /// A file imported into the profile is unreadable.
    #[error("{0}")]
    Import(String),
    /// Values out of their range (NaN, a zero gravity, a negative density,
    /// a zero-size calibration): each named with its key.
    #[error("profile: {}", .0.join("; "))]
    Invalid(Vec<String>),
}

/// A file a user imports into a profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProfileImport {
    /// A whole rovmap profile (TOML or JSON): replaces it.
    Profile,
    /// robot_localization's configuration: ROS 2 parameter YAML or a roslaunch file.
    RobotLocalization,
    /// A ROS camera calibration YAML for the overhead camera.
    OverheadCamera,
    /// A ROS camera calibration YAML for the ROV camera.
    RovCamera,
}

impl std::str::FromStr for ProfileImport {
    type Err = ProfileError;
    fn from_str(kind: &str) -> Result<Self, ProfileError> {
        Ok(match kind {
            "profile" => ProfileImport::Profile,
            "robot_localization" => ProfileImport::RobotLocalization,
            "overhead_camera" => ProfileImport::OverheadCamera,
            "rov_camera" => ProfileImport::RovCamera,
            other => return Err(ProfileError::Import(format!("unknown profile import `{other}`"))),
        })
    }
}

impl Profile {
    /// Reads a profile from TOML text; missing keys take the lab's defaults.
    pub fn from_toml(text: &str) -> Result<Profile, ProfileError> {
        toml::from_str::<Profile>(text).map_err(|e| ProfileError::Toml(e.to_string()))?.validated()
    }

    /// Reads a profile from JSON text; missing keys take the lab's defaults.
    pub fn from_json(text: &str) -> Result<Profile, ProfileError> {
        serde_json::from_str::<Profile>(text).map_err(|e| ProfileError::Json(e.to_string()))?.validated()
    }

    /// The profile if every value is in its range, else every one that is not,
    /// by key: numbers finite; physical constants, noise levels, gates and
    /// calibrations positive; thresholds in 0..=1. Every way of making a
    /// profile (text, a key set, an import) checks it, so a bad value is named
    /// here rather than blamed on the data later.
    pub fn validated(self) -> Result<Profile, ProfileError> {
        let mut problems = Vec::new();
        if let Ok(tree) = toml::Value::try_from(&self) {
            non_finite_numbers(&tree, "", &mut problems);
        }
        let positive = |problems: &mut Vec<String>, key: &str, v: f64| {
            if v.is_finite() && v <= 0.0 {
                problems.push(format!("`{key}` is {v}, expected > 0"));
            }
        };
        positive(&mut problems, "overhead_fix.patch_size_m", self.overhead_fix.patch_size_m);
        positive(&mut problems, "overhead_fix.std_x_m", self.overhead_fix.std_x_m);
        positive(&mut problems, "overhead_fix.std_y_m", self.overhead_fix.std_y_m);
        positive(&mut problems, "overhead_fix.jump_gate_m", self.overhead_fix.jump_gate_m);
        positive(&mut problems, "depth.water_density_kg_m3", self.depth.water_density_kg_m3);
        positive(&mut problems, "depth.gravity_m_s2", self.depth.gravity_m_s2);
        positive(&mut problems, "depth.std_m", self.depth.std_m);
        positive(&mut problems, "overhead_camera.refractive_index", self.overhead_camera.refractive_index);
        positive(&mut problems, "mapping.pixel_std_px", self.mapping.pixel_std_px);
        positive(&mut problems, "mapping.nearest_radius_m", self.mapping.nearest_radius_m);
        positive(&mut problems, "mapping.floor_prior_std_m", self.mapping.floor_prior_std_m);
        if let Some(v) = self.mapping.item_height_std_m {
            positive(&mut problems, "mapping.item_height_std_m", v);
        }
        positive(&mut problems, "evaluation.match_gate_m", self.evaluation.match_gate_m);
        positive(&mut problems, "snapshot_interval_s", self.snapshot_interval_s);
        for (key, camera) in [
            ("overhead_camera.calibration", &self.overhead_camera.calibration),
            ("rov_camera.calibration", &self.rov_camera.calibration),
        ] {
            if let Some(c) = camera {
                if c.width == 0 || c.height == 0 {
                    problems.push(format!("`{key}` is {}x{} pixels, expected a positive size", c.width, c.height));
                }
                positive(&mut problems, &format!("{key}.fx"), c.fx);
                positive(&mut problems, &format!("{key}.fy"), c.fy);
            }
        }
        for (key, v) in [("detection.confidence", self.detection.confidence), ("detection.iou", self.detection.iou)] {
            if !(0.0..=1.0).contains(&v) && v.is_finite() {
                problems.push(format!("`{key}` is {v}, expected 0..=1"));
            }
        }
        if problems.is_empty() {
            Ok(self)
        } else {
            Err(ProfileError::Invalid(problems))
        }
    }

    /// The profile as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Reads TOML, or JSON when the text starts with `{`.
    pub fn from_text(text: &str) -> Result<Profile, ProfileError> {
        if text.trim_start().starts_with('{') {
            Profile::from_json(text)
        } else {
            Profile::from_toml(text)
        }
    }

    /// The profile with robot_localization's configuration picked as one or
    /// several files `(name, text)` (a launch file and the files it
    /// includes): the configuration is the first file no other one names,
    /// the others are kept in `ekf_files` for it. Checked now.
    pub fn with_robot_localization_files(mut self, files: &[(String, String)]) -> Result<Profile, ProfileError> {
        let named_by_another =
            |i: usize| files.iter().enumerate().any(|(j, (_, text))| j != i && text.contains(file_name(&files[i].0)));
        let Some(entry) = (0..files.len()).find(|&i| !named_by_another(i)).or((!files.is_empty()).then_some(0)) else {
            return Err(ProfileError::Import("no robot_localization file given".into()));
        };
        self.ekf_files = files
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != entry)
            .map(|(_, (n, t))| (file_name(n).into(), t.clone()))
            .collect();
        let (name, text) = &files[entry];
        self.ekf_parameters = text.clone();
        self.ekf_config(name).map_err(|e| ProfileError::Import(e.to_string()))?;
        self.validated()
    }

    /// robot_localization's configuration as the profile gives it:
    /// `ekf_parameters` (named `file` in messages), its node started as
    /// `ekf_node` says, the files it includes from `ekf_files`.
    pub fn ekf_config(&self, file: &str) -> Result<EkfConfig, crate::ekf::config::ConfigError> {
        EkfConfig::from_text(&self.ekf_parameters, file, &self.ekf_node, &mut |name| self.ekf_file(name))
    }

    /// The text of a file `ekf_parameters` names (as a launch file names it:
    /// `rosparam/ekf.yaml`, `$(find pkg)/launch/x.launch` asked as
    /// `x.launch`), from `ekf_files`: by that name, else by its file name.
    pub fn ekf_file(&self, name: &str) -> Option<String> {
        self.ekf_files.get(name).or_else(|| self.ekf_files.get(file_name(name))).cloned()
    }

    /// The profile with one key set: `path` dotted (`topics.imu`,
    /// `segmentation.hue`), `value` its new value (`null` clears an optional
    /// key). Unknown keys and wrong types are errors naming the key.
    pub fn with_key(&self, path: &str, value: serde_json::Value) -> Result<Profile, ProfileError> {
        let mut tree = serde_json::to_value(self).map_err(|e| ProfileError::Json(e.to_string()))?;
        let mut slot = &mut tree;
        for key in path.split('.') {
            slot = slot.get_mut(key).ok_or_else(|| ProfileError::Key(format!("the profile has no key `{path}`")))?;
        }
        *slot = value;
        serde_json::from_value::<Profile>(tree).map_err(|e| ProfileError::Key(format!("`{path}`: {e}")))?.validated()
    }

    /// The profile with a file merged in; the file is checked now, so a bad
    /// one is named here rather than at the replay.
    pub fn with_import(mut self, kind: ProfileImport, text: &str) -> Result<Profile, ProfileError> {
        let import = |e: &dyn std::fmt::Display| ProfileError::Import(e.to_string());
        match kind {
            ProfileImport::Profile => return Profile::from_text(text),
            ProfileImport::RobotLocalization => {
                return self.with_robot_localization_files(&[("robot_localization parameters".into(), text.into())]);
            }
            ProfileImport::OverheadCamera => {
                self.overhead_camera.calibration =
                    Some(PinholeCamera::from_calibration_yaml(text).map_err(|e| import(&e))?)
            }
            ProfileImport::RovCamera => {
                self.rov_camera.calibration = Some(PinholeCamera::from_calibration_yaml(text).map_err(|e| import(&e))?)
            }
        }
        self.validated()
    }
}

/// Every NaN or infinite number in a profile's tree, by dotted key.
fn non_finite_numbers(value: &toml::Value, key: &str, problems: &mut Vec<String>) {
    match value {
        toml::Value::Float(v) if !v.is_finite() => problems.push(format!("`{key}` is {v}, expected a finite number")),
        toml::Value::Table(table) => {
            for (name, v) in table {
                let path = if key.is_empty() { name.clone() } else { format!("{key}.{name}") };
                non_finite_numbers(v, &path, problems);
            }
        }
        toml::Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                non_finite_numbers(v, &format!("{key}[{i}]"), problems);
            }
        }
        _ => {}
    }
}

/// Topic names per role; `None` lets the engine choose.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TopicRoles {
    /// Overhead camera images (`sensor_msgs/Image` or `CompressedImage`).
    pub overhead_image: Option<String>,
    /// Overhead camera calibration (`sensor_msgs/CameraInfo`).
    pub overhead_camera_info: Option<String>,
    /// The ROV's IMU (`sensor_msgs/Imu`).
    pub imu: Option<String>,
    /// The ROV's depth: a pressure sensor (`sensor_msgs/FluidPressure`),
    /// mavros' raw MAVLink (`mavros_msgs/Mavlink`: `depth.mavlink_message`),
    /// a plain `std_msgs/Float64` or `Float32` (`depth.float_unit`), or the
    /// z of an `Odometry` / `PoseWithCovarianceStamped` topic.
    pub pressure: Option<String>,
    /// The ROV camera's images.
    pub rov_image: Option<String>,
    /// The ROV camera's calibration.
    pub rov_camera_info: Option<String>,
    /// The ROV camera's tilt (`std_msgs/Float64`, degrees).
    pub tilt: Option<String>,
    /// Ground-truth pose of base_link (`PoseStamped`, `PoseWithCovarianceStamped` or `Odometry`).
    pub ground_truth: Option<String>,
}

/// Frame names (REP 105).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Frames {
    /// The pool frame: ENU, origin at the pool centre on the water surface.
    pub world: String,
    /// The ROV body (FLU).
    pub base_link: String,
    /// The overhead camera's optical frame.
    pub overhead_camera: String,
    /// The pressure sensor's frame.
    pub pressure_sensor: String,
    /// The ROV camera's tilt-servo frame (the tilt turns about its y axis).
    pub rov_camera_link: String,
    /// The ROV camera's optical frame (at tilt 0 in /tf_static).
    pub rov_camera_optical: String,
}

impl Default for Frames {
    fn default() -> Self {
        Frames {
            world: "map".into(),
            base_link: "base_link".into(),
            overhead_camera: "overhead_camera_optical".into(),
            pressure_sensor: "bar30".into(),
            rov_camera_link: "rov_camera_link".into(),
            rov_camera_optical: "rov_camera_optical".into(),
        }
    }
}

/// A pose given by position and roll/pitch/yaw (degrees, R = Rz Ry Rx).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// Position, metres.
    pub xyz_m: [f64; 3],
    /// Roll, pitch, yaw, degrees.
    pub rpy_deg: [f64; 3],
}

impl PoseConfig {
    /// As an isometry.
    pub fn to_isometry(self) -> nalgebra::Isometry3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(self.xyz_m[0], self.xyz_m[1], self.xyz_m[2]),
            nalgebra::UnitQuaternion::from_euler_angles(r, p, y),
        )
    }
}

/// The overhead camera: calibration, pose and the water surface it looks through.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OverheadCamera {
    /// Calibration; `None`: from the camera_info topic, else the lab's GoPro.
    pub calibration: Option<PinholeCamera>,
    /// `world_from_camera` (optical frame); `None`: from /tf_static, else the
    /// lab's (0, 0, 1.2) m looking straight down.
    pub pose: Option<PoseConfig>,
    /// Refract rays at the flat water surface (Snell).
    pub refraction: bool,
    /// Height of the water surface in the world frame, metres.
    pub water_surface_z_m: f64,
    /// Refractive index of the water.
    pub refractive_index: f64,
}

impl Default for OverheadCamera {
    fn default() -> Self {
        OverheadCamera {
            calibration: None,
            pose: None,
            refraction: true,
            water_surface_z_m: 0.0,
            refractive_index: crate::camera::WATER_REFRACTIVE_INDEX,
        }
    }
}

/// The lab's overhead camera (GoPro HERO 9, 1920x1080).
pub fn lab_overhead_calibration() -> PinholeCamera {
    PinholeCamera {
        width: 1920,
        height: 1080,
        fx: 927.091270,
        fy: 919.995427,
        cx: 957.570804,
        cy: 533.540912,
        distortion: crate::camera::RadialTangential::plumb_bob(0.05, 0.07, -0.11, 0.05, 0.0).into(),
    }
}

/// The lab's overhead camera pose: at (0, 0, 1.2) m, optical z pointing down,
/// image x along world +x and image y along world -y.
pub fn lab_overhead_pose() -> PoseConfig {
    PoseConfig { xyz_m: [0.0, 0.0, 1.2], rpy_deg: [180.0, 0.0, 0.0] }
}

/// From the patch's centroid to a position measurement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OverheadFixParams {
    /// Height of the patch above base_link, metres.
    pub patch_height_m: f64,
    /// Side of the (square) patch, metres.
    pub patch_size_m: f64,
    /// A region counts as the patch only if its area is within this factor of
    /// the area the patch would have there (reflections are smaller, glare larger).
    pub area_tolerance: f64,
    /// Fixes farther than this from the filter's estimate are rejected as jumps.
    pub jump_gate_m: f64,
    /// Measurement standard deviation in x, metres.
    pub std_x_m: f64,
    /// Measurement standard deviation in y, metres.
    pub std_y_m: f64,
}

impl Default for OverheadFixParams {
    fn default() -> Self {
        OverheadFixParams {
            patch_height_m: 0.13,
            patch_size_m: 0.12,
            area_tolerance: 2.5,
            jump_gate_m: 1.5,
            std_x_m: 0.012,
            std_y_m: 0.08,
        }
    }
}

/// Depth from absolute pressure: `depth = (p - p_atm) / (rho g)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthParams {
    /// Atmospheric pressure, Pa.
    pub atmospheric_pressure_pa: f64,
    /// Water density, kg/m³.
    pub water_density_kg_m3: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// Measurement standard deviation, metres.
    pub std_m: f64,
    /// On a `mavros_msgs/Mavlink` topic: the barometer message read
    /// (`SCALED_PRESSURE2`, a BlueROV2's Bar30, by default; or
    /// `SCALED_PRESSURE`, `SCALED_PRESSURE3`); the others are skipped and counted.
    pub mavlink_message: ScaledPressureMessage,
    /// On a `std_msgs/Float64` or `Float32` topic: what its number is.
    pub float_unit: FloatDepthUnit,
}

/// What a plain float depth topic holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FloatDepthUnit {
    /// Absolute pressure, pascals.
    #[default]
    Pa,
    /// Absolute pressure, hectopascals (millibars: `mbar` is read as `hpa`).
    #[serde(alias = "mbar")]
    Hpa,
    /// Depth below the water surface, metres (positive down).
    DepthM,
}

impl Default for DepthParams {
    fn default() -> Self {
        DepthParams {
            atmospheric_pressure_pa: 97_000.0,
            water_density_kg_m3: 1000.0,
            gravity_m_s2: 9.80675,
            std_m: 0.0024,
            mavlink_message: ScaledPressureMessage::default(),
            float_unit: FloatDepthUnit::default(),
        }
    }
}

/// IMU corrections.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuParams {
    /// The IMU's yaw minus the pool frame's yaw, degrees (the lab rotated by
    /// 138°). Unset: estimated from the recording (the IMU's integrated
    /// accelerations against the overhead fixes) and applied when the
    /// recording determines it; set: applied, and a warning when the
    /// recording disagrees.
    pub yaw_offset_deg: Option<f64>,
}

/// Which robot_localization inputs of [`Profile::ekf_parameters`] carry the
/// engine's own measurements; every `imuN` listens to the IMU role's topic.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EkfInputs {
    /// The `poseN` fed with overhead fixes.
    pub overhead_fix: String,
    /// The `poseN` fed with barometer depths.
    pub depth: String,
}

impl Default for EkfInputs {
    fn default() -> Self {
        EkfInputs { overhead_fix: "pose0".into(), depth: "pose1".into() }
    }
}

/// The ROV's camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RovCamera {
    /// Calibration; `None`: from the camera_info topic, else the lab's
    /// BlueROV2 camera scaled to the frames' size.
    pub calibration: Option<PinholeCamera>,
    /// Tilt when the recording has no tilt topic, degrees (positive looks down).
    pub tilt_deg: f64,
}

impl Default for RovCamera {
    fn default() -> Self {
        RovCamera { calibration: None, tilt_deg: 35.0 }
    }
}

/// The lab's ROV camera (BlueROV2 low-light camera, 1920x1080).
pub fn lab_rov_calibration() -> PinholeCamera {
    PinholeCamera {
        width: 1920,
        height: 1080,
        fx: 1075.166267,
        fy: 1070.497776,
        cx: 948.291239,
        cy: 547.863205,
        distortion: crate::camera::RadialTangential::plumb_bob(0.041068, -0.005382, 0.002886, -0.006773, 0.0).into(),
    }
}

/// How the map is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MappingMode {
    /// Fuse every projection of a track (rovmap's default).
    Fused,
    /// The paper's rule: add an object unless one is within `nearest_radius_m`.
    NearestRule,
}

/// Which estimate of the ROV's trajectory a result uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryChoice {
    /// The fixed-interval smoothed one: given every measurement, before and
    /// after (what the ROV did; the default).
    Smoothed,
    /// The filter's: given the measurements up to each instant (what it knew).
    Filtered,
}

/// From tracked detections to the litter map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappingParams {
    /// Which map the results report (both are built).
    pub mode: MappingMode,
    /// The pool floor's height in the world frame, metres: the paper's
    /// planar projection uses it as it is; the final map takes it as a prior
    /// (std [`floor_prior_std_m`](Self::floor_prior_std_m)) on the height
    /// the items' triangulations measure.
    pub floor_z_m: f64,
    /// How far the floor may be from `floor_z_m`, metres (one std).
    pub floor_prior_std_m: f64,
    /// How far one item's height may sit from the floor's (a slope, a step,
    /// an item on another), metres (one std): the prior each item's
    /// triangulation starts from. Unset: measured, as the items' scatter
    /// about the floor beyond their own uncertainty (on a flat floor, items
    /// then sit at the floor's height, measured from all of them).
    pub item_height_std_m: Option<f64>,
    /// The trajectory the final map is built from.
    pub trajectory: TrajectoryChoice,
    /// Height above the floor of the point a box centre shows (half an item's
    /// height), metres.
    pub object_height_m: f64,
    /// The paper's radius, metres.
    pub nearest_radius_m: f64,
    /// Uncertainty of a box centre, pixels.
    pub pixel_std_px: f64,
    /// Detections made while the pose's horizontal std exceeds this are not
    /// mapped (fused mode), metres. The lab's filter settles near 0.12 m
    /// with fixes (its overhead-fix covariance is conservative) and grows
    /// past this within seconds of losing the patch.
    pub max_position_std_m: f64,
    /// Detections made while the yaw's std exceeds this are not mapped
    /// (fused mode), degrees.
    pub max_yaw_std_deg: f64,
    /// Boxes within this many pixels of the image border are not mapped
    /// (fused mode): a cut box's centre is not the object's.
    pub border_margin_px: f64,
    /// Projections farther than this from the camera are not mapped (fused
    /// mode), metres.
    pub max_range_m: f64,
    /// Track fusion.
    pub fusion: crate::mapping::FusionParams,
}

impl Default for MappingParams {
    fn default() -> Self {
        MappingParams {
            mode: MappingMode::Fused,
            floor_z_m: -1.0,
            floor_prior_std_m: 0.5,
            item_height_std_m: None,
            trajectory: TrajectoryChoice::Smoothed,
            object_height_m: 0.035,
            nearest_radius_m: 0.3,
            pixel_std_px: 3.0,
            max_position_std_m: 0.25,
            max_yaw_std_deg: 5.0,
            border_margin_px: 3.0,
            max_range_m: 3.0,
            fusion: crate::mapping::FusionParams::default(),
        }
    }
}

/// Matching the map to ground truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvaluationParams {
    /// A map object and a ground-truth item farther apart than this are not a
    /// pair, metres.
    pub match_gate_m: f64,
}

impl Default for EvaluationParams {
    fn default() -> Self {
        EvaluationParams { match_gate_m: 0.3 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_launch_file_picked_with_the_files_it_includes_keeps_them_for_the_replay() {
        let launch = "<launch>\n  <node pkg=\"robot_localization\" type=\"ekf_localization_node\" name=\"ekf\">\n    \
            <rosparam command=\"load\" file=\"$(find my_rov)/params/ekf.yaml\"/>\n  </node>\n</launch>\n";
        let params = "frequency: 20\nimu0: /imu/data\nimu0_config: [false, false, false, true, true, true, \
            false, false, false, false, false, false, false, false, false]\n";
        let config = |p: &Profile| p.ekf_config("ekf");
        for files in [
            vec![("ekf.launch".to_string(), launch.to_string()), ("ekf.yaml".to_string(), params.to_string())],
            vec![("ekf.yaml".to_string(), params.to_string()), ("ekf.launch".to_string(), launch.to_string())],
        ] {
            let p = Profile::default().with_robot_localization_files(&files).expect("imports");
            assert_eq!(p.ekf_parameters, launch, "the file no other names is the configuration");
            assert_eq!(p.ekf_files.keys().collect::<Vec<_>>(), ["ekf.yaml"]);
            let c = config(&p).expect("config");
            assert_eq!((c.frequency, c.sensor("imu0").map(|s| s.topic.as_str())), (20.0, Some("/imu/data")));
            // Through TOML (the page keeps the profile as text) and back.
            let again = Profile::from_toml(&p.to_toml()).expect("toml");
            assert_eq!(config(&again).unwrap().sensor("imu0").unwrap().topic, "/imu/data");
        }
        // The launch file alone: the include is named as not read, and the filter has no input.
        let alone = Profile::default().with_import(ProfileImport::RobotLocalization, launch).expect("imports");
        assert!(alone.ekf_files.is_empty());
        let c = config(&alone).unwrap();
        assert!(
            c.sensors.is_empty() && c.warnings.iter().any(|w| w.contains("ekf.yaml") && w.contains("not read")),
            "{:?}",
            c.warnings
        );
    }

    #[test]
    fn an_empty_profile_is_the_lab_and_round_trips_through_toml_and_json() {
        let p = Profile::from_toml("").expect("empty");
        assert_eq!(p, Profile::default());
        assert_eq!(p.segmentation.hue, [20, 50]);
        assert_eq!(Profile::from_toml(&p.to_toml()).expect("toml"), p);
        let json = serde_json::to_string(&p).expect("json");
        assert_eq!(Profile::from_json(&json).expect("json"), p);
        let config = crate::ekf::EkfConfig::from_ros_yaml(&p.ekf_parameters, None).expect("lab EKF parameters");
        assert_eq!(config.frequency, 20.0);
        assert_eq!(config.sensors.len(), 3);
    }

    #[test]
    fn unknown_keys_are_errors_naming_them() {
        let e = Profile::from_toml("[segmentation]\nhue = [20, 50]\nsaturaton = [1, 2]\n").unwrap_err().to_string();
        assert!(e.contains("saturaton"), "{e}");
    }

    /// Issue 19: out-of-range values are refused by key, whichever way the
    /// profile is made (TOML, JSON, a key set, an import).
    #[test]
    fn values_out_of_range_are_refused_naming_each_key() {
        let e = Profile::from_toml("[depth]\ngravity_m_s2 = 0.0\nwater_density_kg_m3 = -997.0\nstd_m = nan\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`depth.gravity_m_s2` is 0, expected > 0"), "{e}");
        assert!(e.contains("`depth.water_density_kg_m3` is -997, expected > 0"), "{e}");
        assert!(e.contains("`depth.std_m` is NaN, expected a finite number"), "{e}");
        let e = Profile::from_toml("[overhead_camera.calibration]\nwidth = 0\nheight = 480\nfx = 500.0\nfy = 500.0\ncx = 0.0\ncy = 0.0\ndistortion = { k1 = 0.0, k2 = 0.0, p1 = 0.0, p2 = 0.0, k3 = 0.0 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`overhead_camera.calibration` is 0x480 pixels"), "{e}");
        let e = Profile::default().with_key("detection.confidence", serde_json::json!(1.5)).unwrap_err().to_string();
        assert!(e.contains("`detection.confidence` is 1.5, expected 0..=1"), "{e}");
        let e = Profile::from_json(r#"{"snapshot_interval_s": -1}"#).unwrap_err().to_string();
        assert!(e.contains("snapshot_interval_s"), "{e}");
        // The lab's own profile, and each value at a sane edge, pass.
        assert!(Profile::default().validated().is_ok());
        assert!(Profile::from_toml("[detection]\nconfidence = 0.0\niou = 1.0\n").is_ok());
    }

    #[test]
    fn the_lab_overhead_pose_looks_down_with_image_x_along_world_x() {
        let pose = lab_overhead_pose().to_isometry();
        let forward = pose.rotation * nalgebra::Vector3::z();
        let image_x = pose.rotation * nalgebra::Vector3::x();
        let image_y = pose.rotation * nalgebra::Vector3::y();
        assert!((forward - nalgebra::Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((image_x - nalgebra::Vector3::x()).norm() < 1e-12);
        assert!((image_y + nalgebra::Vector3::y()).norm() < 1e-12);
    }
}
