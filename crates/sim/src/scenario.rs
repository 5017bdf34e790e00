//! The scenario file: every parameter of a simulated experiment, with the
//! lab's values as defaults (an empty file is a valid scenario).
//!
//! Scenarios are TOML. Unknown keys are errors that name the key, and
//! [`Scenario::validate`] names the key of any out-of-range value.
//!
//! Units are in the key names (`_m`, `_s`, `_hz`, `_deg`, ...). Positions are
//! in the world frame: ENU, origin at the pool centre on the water surface,
//! z up. The ROV's `depth_range_m` holds z values of `base_link` (negative
//! below the surface).

use serde::{Deserialize, Serialize};

use crate::SimError;
use rovmap_core::camera::PinholeCamera;

/// A complete simulated experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Length of the recording, seconds.
    pub duration_s: f64,
    /// Seed of every random choice (noise, litter placement, manual drive,
    /// specks). `rovmap-sim --seed N` overrides it.
    pub seed: u64,
    /// Simulated time of the first message, whole seconds since the Unix epoch
    /// (header stamps and log times start here).
    pub start_time_s: u64,
    /// Gravity, m/s² (IMU specific force and barometer).
    pub gravity_m_s2: f64,
    /// The pool.
    pub pool: PoolConfig,
    /// The ROV's body and yellow patch.
    pub rov: RovConfig,
    /// How the ROV moves.
    pub path: PathConfig,
    /// `/mavros/imu/data`.
    pub imu: ImuConfig,
    /// `/mavros/imu/static_pressure`.
    pub pressure: PressureConfig,
    /// The fixed overhead camera.
    pub overhead_camera: OverheadCameraConfig,
    /// The ROV's tilting camera.
    pub rov_camera: RovCameraConfig,
    /// Light, water and surface effects.
    pub lighting: LightingConfig,
    /// Litter on the pool floor.
    pub litter: LitterConfig,
    /// Scripted faults and disturbances.
    pub events: EventsConfig,
    /// Ground truth and file options.
    pub output: OutputConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            duration_s: 60.0,
            seed: 1,
            start_time_s: 1_700_000_000,
            gravity_m_s2: 9.80675,
            pool: PoolConfig::default(),
            rov: RovConfig::default(),
            path: PathConfig::default(),
            imu: ImuConfig::default(),
            pressure: PressureConfig::default(),
            overhead_camera: OverheadCameraConfig::default(),
            rov_camera: RovCameraConfig::default(),
            lighting: LightingConfig::default(),
            litter: LitterConfig::default(),
            events: EventsConfig::default(),
            output: OutputConfig::default(),
        }
    }
}

/// The pool: a tiled box of water.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoolConfig {
    /// Inner length along world x, m.
    pub length_m: f64,
    /// Inner width along world y, m.
    pub width_m: f64,
    /// Water depth at the pool's centre, m (the floor is at z =
    /// -water_depth_m there).
    pub water_depth_m: f64,
    /// How much the floor rises per metre along world x and y (0, 0: flat;
    /// a pool with a deep end slopes): the floor is at
    /// `z = -water_depth_m + slope[0]·x + slope[1]·y`.
    pub floor_slope: [f64; 2],
    /// Height of the walls above the water surface, m.
    pub wall_height_m: f64,
    /// Side of the square floor and wall tiles, m.
    pub tile_size_m: f64,
    /// Width of the grout lines, m.
    pub grout_width_m: f64,
    /// Tile albedo, RGB in 0..1.
    pub tile_color: [f64; 3],
    /// Grout albedo, RGB in 0..1.
    pub grout_color: [f64; 3],
    /// Refractive index of the water (air is 1).
    pub refractive_index: f64,
}

impl Default for PoolConfig {
    fn default() -> Self {
        PoolConfig {
            length_m: 5.5,
            width_m: 2.7,
            water_depth_m: 1.0,
            floor_slope: [0.0, 0.0],
            wall_height_m: 0.2,
            tile_size_m: 0.25,
            grout_width_m: 0.006,
            tile_color: [0.62, 0.84, 0.93],
            grout_color: [0.44, 0.58, 0.66],
            refractive_index: 1.333,
        }
    }
}

/// The ROV: a BlueROV2-like body with a yellow square on top.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RovConfig {
    /// Body length (x), width (y) and height (z), m.
    pub body_size_m: [f64; 3],
    /// Side of the yellow square patch, m.
    pub patch_size_m: f64,
    /// Height of the patch above `base_link` (the body's top surface), m.
    pub patch_height_m: f64,
    /// Patch albedo, RGB in 0..1 (saturated yellow).
    pub patch_color: [f64; 3],
}

impl Default for RovConfig {
    fn default() -> Self {
        RovConfig {
            body_size_m: [0.46, 0.34, 0.25],
            patch_size_m: 0.12,
            patch_height_m: 0.13,
            patch_color: [1.0, 0.76, 0.04],
        }
    }
}

/// The kind of scripted drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// Back-and-forth lanes along x covering `area_m`, then back again.
    Lawnmower,
    /// The corners of `area_m` in turn, pausing at each (the lab's tank-corner runs).
    Square,
    /// A smooth random-looking drive (sum of sinusoids from the seed), or
    /// `waypoints_m` in a loop when given.
    Manual,
}

/// The scripted drive and the vehicle's dynamics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PathConfig {
    /// Which drive.
    pub kind: PathKind,
    /// Region the drive covers, `[x_min, x_max, y_min, y_max]`, m (base_link).
    pub area_m: [f64; 4],
    /// Lawnmower lane spacing, m.
    pub lane_spacing_m: f64,
    /// Square: pause at each corner, s.
    pub corner_pause_s: f64,
    /// Manual: waypoints `[[x, y], ...]` driven in a loop; empty = sinusoids.
    pub waypoints_m: Vec<[f64; 2]>,
    /// Speed of the reference point along the path, m/s.
    pub cruise_speed_m_s: f64,
    /// Hard limit of the ROV's horizontal speed, m/s.
    pub max_speed_m_s: f64,
    /// Limit of the horizontal acceleration, m/s².
    pub max_accel_m_s2: f64,
    /// Natural frequency of the critically damped position tracking, rad/s.
    pub tracking_bandwidth_rad_s: f64,
    /// Yaw rate limit, deg/s (yaw follows the direction of travel).
    pub yaw_rate_max_deg_s: f64,
    /// Range of base_link z, `[lowest, highest]`, m (negative = under water).
    pub depth_range_m: [f64; 2],
    /// Period of the slow depth variation, s.
    pub depth_period_s: f64,
    /// Amplitude of the small roll and pitch oscillations, deg.
    pub roll_pitch_amplitude_deg: f64,
    /// The ROV holds still at the start for this long, s.
    pub start_hold_s: f64,
}

impl Default for PathConfig {
    fn default() -> Self {
        PathConfig {
            kind: PathKind::Lawnmower,
            area_m: [-1.2, 1.2, -0.6, 0.6],
            lane_spacing_m: 0.4,
            corner_pause_s: 2.0,
            waypoints_m: Vec::new(),
            cruise_speed_m_s: 0.2,
            max_speed_m_s: 0.3,
            max_accel_m_s2: 0.2,
            tracking_bandwidth_rad_s: 1.0,
            yaw_rate_max_deg_s: 30.0,
            depth_range_m: [-0.7, -0.3],
            depth_period_s: 40.0,
            roll_pitch_amplitude_deg: 2.0,
            start_hold_s: 2.0,
        }
    }
}

/// The Pixhawk IMU as mavros publishes it (orientation fused by ArduSub).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuConfig {
    /// Publication rate, Hz.
    pub rate_hz: f64,
    /// base_link -> imu_link translation, m.
    pub translation_m: [f64; 3],
    /// Orientation noise std (roll, pitch, yaw), rad.
    pub orientation_noise_rad: [f64; 3],
    /// Constant offset added to the reported yaw, deg (the lab's was 138).
    pub yaw_offset_deg: f64,
    /// Angular velocity white-noise std, deg/s.
    pub gyro_noise_deg_s: f64,
    /// Std of the constant per-axis gyro bias, deg/s.
    pub gyro_bias_deg_s: f64,
    /// Linear acceleration white-noise std, m/s².
    pub accel_noise_m_s2: f64,
    /// Std of the constant per-axis accelerometer bias, m/s².
    pub accel_bias_m_s2: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        ImuConfig {
            rate_hz: 50.0,
            translation_m: [-0.023, 0.020, 0.079],
            orientation_noise_rad: [0.0018, 0.0003, 0.0054],
            yaw_offset_deg: 0.0,
            gyro_noise_deg_s: 0.04,
            gyro_bias_deg_s: 0.02,
            accel_noise_m_s2: 0.01,
            accel_bias_m_s2: 0.005,
        }
    }
}

/// The Bar30 pressure sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PressureConfig {
    /// Publication rate, Hz.
    pub rate_hz: f64,
    /// base_link -> bar30 translation, m.
    pub translation_m: [f64; 3],
    /// Atmospheric pressure at the surface, Pa.
    pub atmospheric_pa: f64,
    /// Water density, kg/m³.
    pub water_density_kg_m3: f64,
    /// Noise std, expressed in metres of water.
    pub noise_m: f64,
}

impl Default for PressureConfig {
    fn default() -> Self {
        PressureConfig {
            rate_hz: 10.0,
            translation_m: [0.016, 0.006, -0.06],
            atmospheric_pa: 97_000.0,
            water_density_kg_m3: 1000.0,
            noise_m: 0.0024,
        }
    }
}

/// A full-resolution pinhole calibration with a ROS distortion model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Full-resolution width, px.
    pub width: u32,
    /// Full-resolution height, px.
    pub height: u32,
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
    /// `plumb_bob` (the default), `rational_polynomial` or `equidistant`.
    #[serde(default = "plumb_bob")]
    pub distortion_model: String,
    /// The model's coefficients in CameraInfo `D` order (plumb_bob: k1, k2,
    /// p1, p2, k3; equidistant: k1..k4).
    pub distortion: Vec<f64>,
}

fn plumb_bob() -> String {
    "plumb_bob".into()
}

impl CalibrationConfig {
    /// The full-resolution camera, or why the calibration is not one.
    pub fn camera(&self) -> Result<PinholeCamera, String> {
        let k = [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0];
        PinholeCamera::from_camera_info(self.width, self.height, &k, &self.distortion_model, &self.distortion)
            .map_err(|e| e.to_string().replacen("camera_info: ", "", 1))
    }
}

impl CalibrationConfig {
    /// The lab's GoPro HERO 9 calibration.
    pub fn lab_overhead() -> Self {
        CalibrationConfig {
            width: 1920,
            height: 1080,
            fx: 927.091270,
            fy: 919.995427,
            cx: 957.570804,
            cy: 533.540912,
            distortion_model: plumb_bob(),
            distortion: vec![0.05, 0.07, -0.11, 0.05, 0.0],
        }
    }

    /// The lab's BlueROV2 low-light camera calibration.
    pub fn lab_rov() -> Self {
        CalibrationConfig {
            width: 1920,
            height: 1080,
            fx: 1075.166267,
            fy: 1070.497776,
            cx: 948.291239,
            cy: 547.863205,
            distortion_model: plumb_bob(),
            distortion: vec![0.041068, -0.005382, 0.002886, -0.006773, 0.0],
        }
    }
}

/// The overhead camera above the pool, looking straight down.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OverheadCameraConfig {
    /// Write its images at all.
    pub enabled: bool,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Optical centre in the world, m.
    pub position_m: [f64; 3],
    /// Full-resolution calibration.
    pub calibration: CalibrationConfig,
    /// Output size relative to the calibration (0.5: 960x540); K is scaled,
    /// the distortion is not.
    pub resolution_scale: f64,
    /// JPEG quality, 1-100.
    pub jpeg_quality: u8,
    /// Write raw `sensor_msgs/Image` rgb8 on `/overhead/image_raw` instead of JPEG.
    pub raw: bool,
    /// Gaussian sensor noise std, 8-bit levels.
    pub noise_std: f64,
    /// Optical blur (lens, water), Gaussian std in pixels, at most 1.5.
    pub blur_px: f64,
}

impl Default for OverheadCameraConfig {
    fn default() -> Self {
        OverheadCameraConfig {
            enabled: true,
            rate_hz: 10.0,
            position_m: [0.0, 0.0, 1.2],
            calibration: CalibrationConfig::lab_overhead(),
            resolution_scale: 0.5,
            jpeg_quality: 70,
            raw: false,
            noise_std: 1.5,
            blur_px: 1.0,
        }
    }
}

/// The ROV's camera on its tilt servo.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RovCameraConfig {
    /// Write its images at all.
    pub enabled: bool,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// base_link -> rov_camera_link translation, m.
    pub translation_m: [f64; 3],
    /// Full-resolution calibration (underwater).
    pub calibration: CalibrationConfig,
    /// Output size relative to the calibration.
    pub resolution_scale: f64,
    /// JPEG quality, 1-100.
    pub jpeg_quality: u8,
    /// Write raw `sensor_msgs/Image` rgb8 on `/rov/camera/image_raw` instead of JPEG.
    pub raw: bool,
    /// Gaussian sensor noise std, 8-bit levels.
    pub noise_std: f64,
    /// Optical blur, Gaussian std in pixels, at most 1.5.
    pub blur_px: f64,
    /// Tilt when no schedule is given, deg (0 = forward, positive = down).
    pub tilt_deg: f64,
    /// Tilt commands `[[time_s, tilt_deg], ...]`; the servo moves towards each
    /// from its time on.
    pub tilt_schedule: Vec<[f64; 2]>,
    /// Servo limits `[min, max]`, deg.
    pub tilt_limits_deg: [f64; 2],
    /// Servo speed, deg/s.
    pub tilt_speed_deg_s: f64,
    /// Rate of `/rov/camera/tilt`, Hz.
    pub tilt_rate_hz: f64,
    /// Strength of the ROV's forward lights (0 = off).
    pub headlight_strength: f64,
}

impl Default for RovCameraConfig {
    fn default() -> Self {
        RovCameraConfig {
            enabled: true,
            rate_hz: 5.0,
            translation_m: [0.017, 0.003, 0.0],
            calibration: CalibrationConfig::lab_rov(),
            resolution_scale: 1.0 / 3.0,
            jpeg_quality: 70,
            raw: false,
            noise_std: 2.5,
            blur_px: 0.6,
            tilt_deg: 35.0,
            tilt_schedule: Vec::new(),
            tilt_limits_deg: [-45.0, 45.0],
            tilt_speed_deg_s: 20.0,
            tilt_rate_hz: 2.0,
            headlight_strength: 0.5,
        }
    }
}

/// Lighting, water optics and surface effects.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightingConfig {
    /// Overall brightness (1 = the lab's hall lights).
    pub brightness: f64,
    /// Beer-Lambert attenuation per metre of water, (R, G, B).
    pub attenuation_per_m: [f64; 3],
    /// Colour of the light scattered by the water towards the camera (veiling light).
    pub water_color: [f64; 3],
    /// How fast the veiling light builds up with path length, 1/m.
    pub scattering_per_m: f64,
    /// Horizontal distance from the pool centre at which the light halves, m.
    pub falloff_radius_m: f64,
    /// Caustics on the floor and objects (0 = none).
    pub caustics_strength: f64,
    /// Size of a caustic cell, m.
    pub caustics_scale_m: f64,
    /// Drift speed of the caustic pattern, m/s.
    pub caustics_speed_m_s: f64,
    /// Specular glare of the ceiling lights on the surface (overhead view).
    pub glare_strength: f64,
    /// Height of the ceiling lights, m.
    pub ceiling_height_m: f64,
    /// Ceiling light panels `[[x, y, length_x, width_y], ...]`, m.
    pub ceiling_lights: Vec<[f64; 4]>,
    /// Surface ripple amplitude (slope), breaks the glare into sparkles.
    pub ripple_slope: f64,
    /// Number of small yellowish reflections on the surface.
    pub specks_count: u32,
    /// Radius of the specks, m (keep them smaller than the patch).
    pub specks_radius_m: f64,
    /// Speck colour, RGB in 0..1.
    pub specks_color: [f64; 3],
}

impl Default for LightingConfig {
    fn default() -> Self {
        LightingConfig {
            brightness: 1.0,
            attenuation_per_m: [0.45, 0.10, 0.07],
            water_color: [0.05, 0.28, 0.34],
            scattering_per_m: 0.25,
            falloff_radius_m: 3.5,
            caustics_strength: 0.28,
            caustics_scale_m: 0.45,
            caustics_speed_m_s: 0.04,
            glare_strength: 1.0,
            ceiling_height_m: 3.2,
            ceiling_lights: vec![[-0.9, 0.35, 1.2, 0.2], [0.9, -0.25, 1.2, 0.2]],
            ripple_slope: 0.04,
            specks_count: 4,
            specks_radius_m: 0.018,
            specks_color: [0.98, 0.86, 0.18],
        }
    }
}

/// A litter class of the paper's detector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LitterClass {
    /// Plastic bottle (clear or light blue), ~0.22 x 0.07 m.
    Plastic,
    /// Glass bottle (green or brown), ~0.25 x 0.075 m.
    Glass,
    /// Carton box (white or brown), ~0.20 x 0.10 x 0.07 m.
    Carton,
    /// Metal can (silver or red), ~0.12 x 0.066 m.
    Metal,
}

impl LitterClass {
    /// All classes, in the detector's order.
    pub const ALL: [LitterClass; 4] =
        [LitterClass::Plastic, LitterClass::Glass, LitterClass::Carton, LitterClass::Metal];

    /// The class name (`plastic`, `glass`, `carton`, `metal`).
    pub fn name(self) -> &'static str {
        match self {
            LitterClass::Plastic => "plastic",
            LitterClass::Glass => "glass",
            LitterClass::Carton => "carton",
            LitterClass::Metal => "metal",
        }
    }

    /// The class index (0-3, the order of [`LitterClass::ALL`]).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The colour variants of the class; the first is the default.
    pub fn variants(self) -> &'static [&'static str] {
        match self {
            LitterClass::Plastic => &["clear", "blue"],
            LitterClass::Glass => &["green", "brown"],
            LitterClass::Carton => &["white", "brown"],
            LitterClass::Metal => &["silver", "red"],
        }
    }
}

/// One litter item placed by hand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LitterItem {
    /// Class.
    pub class: LitterClass,
    /// Centre x on the floor, m.
    pub x_m: f64,
    /// Centre y on the floor, m.
    pub y_m: f64,
    /// Heading of the item's long axis from world x, deg.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Colour variant (see [`LitterClass::variants`]); default: chosen by the seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
}

/// Litter on the floor: hand-placed items plus seeded random ones.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LitterConfig {
    /// Random plastic bottles.
    pub plastic: u32,
    /// Random glass bottles.
    pub glass: u32,
    /// Random cartons.
    pub carton: u32,
    /// Random metal cans.
    pub metal: u32,
    /// Where random items go, `[x_min, x_max, y_min, y_max]`, m.
    pub area_m: [f64; 4],
    /// Minimum distance between item centres, m.
    pub min_separation_m: f64,
    /// Hand-placed items (`[[litter.items]]` tables).
    pub items: Vec<LitterItem>,
}

impl Default for LitterConfig {
    fn default() -> Self {
        LitterConfig {
            plastic: 2,
            glass: 2,
            carton: 2,
            metal: 2,
            area_m: [-1.6, 1.6, -0.9, 0.9],
            min_separation_m: 0.4,
            items: Vec::new(),
        }
    }
}

/// Scripted faults and disturbances.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EventsConfig {
    /// Times at which the IMU sample (the one nearest) is all NaN, s.
    pub nan_imu_at_s: Vec<f64>,
    /// Time ranges `[[start, end], ...]` without pressure messages, s.
    pub pressure_dropouts_s: Vec<[f64; 2]>,
    /// Times at which a yellow reflection larger than the patch appears, s.
    pub large_reflection_at_s: Vec<f64>,
    /// How long each large reflection lasts, s.
    pub large_reflection_duration_s: f64,
    /// Radius of the large reflection, m.
    pub large_reflection_radius_m: f64,
    /// Time ranges `[[start, end], ...]` during which the ROV drives out of
    /// the overhead camera's view (to |x| = `leave_view_x_m`) and back.
    pub leave_view_s: Vec<[f64; 2]>,
    /// Where the ROV goes to leave the view, |x| in m.
    pub leave_view_x_m: f64,
}

impl Default for EventsConfig {
    fn default() -> Self {
        EventsConfig {
            nan_imu_at_s: Vec::new(),
            pressure_dropouts_s: Vec::new(),
            large_reflection_at_s: Vec::new(),
            large_reflection_duration_s: 1.0,
            large_reflection_radius_m: 0.12,
            leave_view_s: Vec::new(),
            leave_view_x_m: 2.35,
        }
    }
}

/// Ground truth and MCAP writing options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Rate of `/ground_truth/pose`, Hz.
    pub ground_truth_rate_hz: f64,
    /// zstd level of the chunks (1-19).
    pub zstd_level: u32,
    /// Target uncompressed chunk size, bytes.
    pub chunk_size_bytes: u64,
    /// What is written: a ROS 2 MCAP recording, or the paper's lab's own form.
    pub form: OutputForm,
    /// Header stamps minus log times, seconds (0: the recorder's clock is
    /// the sensors'): e.g. -518400 for a bag re-recorded six days after the
    /// run, while another played back.
    pub header_stamp_offset_s: f64,
}

/// The form of the recording the simulator writes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputForm {
    /// A ROS 2 MCAP recording: JPEG (or raw rgb8) frames with camera_info,
    /// `sensor_msgs/FluidPressure`, `/tf_static`, the ground truth as metadata.
    #[default]
    Mcap,
    /// As the paper's lab records (`rosbag record`): a ROS 1 bag, uncompressed
    /// chunks; the overhead camera raw `bgr8` on `/TestOps/Camera`; the Bar30
    /// only inside mavros' MAVLink stream (`/mavlink/from`, SCALED_PRESSURE2
    /// among HEARTBEAT and ATTITUDE); the IMU as mavros gives it; no
    /// camera_info and no `/tf_static` (the lab hard-codes its calibration and
    /// publishes its transforms from a launch file); the ground truth only as
    /// `/ground_truth/pose` (a bag has no metadata).
    LabBag,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            ground_truth_rate_hz: 50.0,
            zstd_level: 3,
            chunk_size_bytes: 4 << 20,
            form: OutputForm::Mcap,
            header_stamp_offset_s: 0.0,
        }
    }
}

/// Collects the first failed check as a [`SimError::Invalid`].
struct Checker {
    error: Option<SimError>,
}

impl Checker {
    fn check(&mut self, key: &str, ok: bool, expected: impl FnOnce() -> String) {
        if self.error.is_none() && !ok {
            self.error = Some(SimError::Invalid { key: key.to_string(), reason: expected() });
        }
    }

    fn positive(&mut self, key: &str, value: f64) {
        self.check(key, value.is_finite() && value > 0.0, || format!("must be a positive number, got {value}"));
    }

    fn non_negative(&mut self, key: &str, value: f64) {
        self.check(key, value.is_finite() && value >= 0.0, || format!("must be a number >= 0, got {value}"));
    }

    fn finite(&mut self, key: &str, values: &[f64]) {
        self.check(key, values.iter().all(|v| v.is_finite()), || format!("must be finite numbers, got {values:?}"));
    }

    fn range(&mut self, key: &str, value: f64, lo: f64, hi: f64) {
        self.check(key, value.is_finite() && value >= lo && value <= hi, || {
            format!("must lie in [{lo}, {hi}], got {value}")
        });
    }

    fn unit_color(&mut self, key: &str, c: [f64; 3]) {
        self.check(key, c.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)), || {
            format!("must be three numbers in [0, 1], got {c:?}")
        });
    }

    fn area(&mut self, key: &str, a: [f64; 4]) {
        self.check(key, a.iter().all(|v| v.is_finite()) && a[0] < a[1] && a[2] < a[3], || {
            format!("must be [x_min, x_max, y_min, y_max] with min < max, got {a:?}")
        });
    }

    fn windows(&mut self, key: &str, w: &[[f64; 2]]) {
        self.check(key, w.iter().all(|[a, b]| a.is_finite() && b.is_finite() && a <= b), || {
            format!("must be a list of [start, end] with start <= end, got {w:?}")
        });
    }

    fn calibration(&mut self, key: &str, c: &CalibrationConfig) {
        self.check(key, c.width > 0 && c.height > 0, || {
            format!("width and height must be > 0, got {}x{}", c.width, c.height)
        });
        self.positive(&format!("{key}.fx"), c.fx);
        self.positive(&format!("{key}.fy"), c.fy);
        self.finite(&format!("{key}.cx"), &[c.cx]);
        self.finite(&format!("{key}.cy"), &[c.cy]);
        self.finite(&format!("{key}.distortion"), &c.distortion);
        if let Err(reason) = c.camera() {
            self.check(key, false, || reason);
        }
    }
}

impl Scenario {
    /// Parses and validates a scenario. Missing keys take their defaults; an
    /// unknown key, a value of the wrong type or out of range is an error
    /// naming the key.
    pub fn from_toml(text: &str) -> Result<Scenario, SimError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| SimError::Scenario { message: e.to_string() })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// The scenario as TOML text, every key written (defaults resolved):
    /// parsing it gives this scenario back.
    pub fn to_toml(&self) -> Result<String, SimError> {
        toml::to_string(self)
            .map_err(|e| SimError::Scenario { message: format!("cannot write the scenario as TOML: {e}") })
    }

    /// Checks every value's range; the error names the first bad key.
    pub fn validate(&self) -> Result<(), SimError> {
        let mut c = Checker { error: None };
        // Up to a day: the render streams, a long lab session is hours.
        c.range("duration_s", self.duration_s, 1e-3, 86_400.0);
        c.check("start_time_s", self.start_time_s <= i32::MAX as u64 - 100_000, || {
            format!("must fit a ROS 2 time (int32 seconds), got {}", self.start_time_s)
        });
        c.positive("gravity_m_s2", self.gravity_m_s2);

        let p = &self.pool;
        c.range("pool.length_m", p.length_m, 1.0, 100.0);
        c.range("pool.width_m", p.width_m, 1.0, 100.0);
        c.range("pool.water_depth_m", p.water_depth_m, 0.3, 20.0);
        c.range("pool.floor_slope[0]", p.floor_slope[0], -0.2, 0.2);
        c.range("pool.floor_slope[1]", p.floor_slope[1], -0.2, 0.2);
        c.range("pool.wall_height_m", p.wall_height_m, 0.0, 10.0);
        c.range("pool.tile_size_m", p.tile_size_m, 0.01, 10.0);
        c.check(
            "pool.grout_width_m",
            p.grout_width_m.is_finite() && p.grout_width_m >= 0.0 && p.grout_width_m < p.tile_size_m / 2.0,
            || format!("must lie in [0, tile_size_m / 2), got {}", p.grout_width_m),
        );
        c.unit_color("pool.tile_color", p.tile_color);
        c.unit_color("pool.grout_color", p.grout_color);
        c.range("pool.refractive_index", p.refractive_index, 1.0, 2.0);

        let r = &self.rov;
        c.check("rov.body_size_m", r.body_size_m.iter().all(|v| v.is_finite() && *v >= 0.05 && *v <= 3.0), || {
            format!("must be three sizes in [0.05, 3] m, got {:?}", r.body_size_m)
        });
        c.check(
            "rov.patch_size_m",
            r.patch_size_m.is_finite()
                && r.patch_size_m > 0.0
                && r.patch_size_m <= r.body_size_m[0].min(r.body_size_m[1]),
            || format!("must be positive and fit on the body's top, got {}", r.patch_size_m),
        );
        c.range("rov.patch_height_m", r.patch_height_m, 0.0, r.body_size_m[2].max(0.0));
        c.unit_color("rov.patch_color", r.patch_color);

        let path = &self.path;
        c.area("path.area_m", path.area_m);
        c.range("path.lane_spacing_m", path.lane_spacing_m, 0.01, 100.0);
        c.non_negative("path.corner_pause_s", path.corner_pause_s);
        c.check("path.waypoints_m", path.waypoints_m.iter().flatten().all(|v| v.is_finite()), || {
            "must be finite [x, y] pairs".into()
        });
        c.check("path.waypoints_m", path.kind != PathKind::Manual || path.waypoints_m.len() != 1, || {
            "needs at least two waypoints (or none for the random drive)".into()
        });
        c.positive("path.cruise_speed_m_s", path.cruise_speed_m_s);
        c.positive("path.max_speed_m_s", path.max_speed_m_s);
        c.positive("path.max_accel_m_s2", path.max_accel_m_s2);
        c.range("path.tracking_bandwidth_rad_s", path.tracking_bandwidth_rad_s, 0.05, 20.0);
        c.positive("path.yaw_rate_max_deg_s", path.yaw_rate_max_deg_s);
        let [lo, hi] = path.depth_range_m;
        c.check(
            "path.depth_range_m",
            lo.is_finite() && hi.is_finite() && lo <= hi && hi <= 0.0 && lo > -p.water_depth_m,
            || {
                format!(
                    "must be [lowest, highest] base_link z with -water_depth_m < lowest <= highest <= 0, got {:?}",
                    path.depth_range_m
                )
            },
        );
        c.positive("path.depth_period_s", path.depth_period_s);
        c.range("path.roll_pitch_amplitude_deg", path.roll_pitch_amplitude_deg, 0.0, 30.0);
        c.non_negative("path.start_hold_s", path.start_hold_s);

        let imu = &self.imu;
        c.range("imu.rate_hz", imu.rate_hz, 0.1, 1000.0);
        c.finite("imu.translation_m", &imu.translation_m);
        c.check(
            "imu.orientation_noise_rad",
            imu.orientation_noise_rad.iter().all(|v| v.is_finite() && *v >= 0.0),
            || "must be three numbers >= 0".into(),
        );
        c.finite("imu.yaw_offset_deg", &[imu.yaw_offset_deg]);
        c.non_negative("imu.gyro_noise_deg_s", imu.gyro_noise_deg_s);
        c.non_negative("imu.gyro_bias_deg_s", imu.gyro_bias_deg_s);
        c.non_negative("imu.accel_noise_m_s2", imu.accel_noise_m_s2);
        c.non_negative("imu.accel_bias_m_s2", imu.accel_bias_m_s2);

        let pr = &self.pressure;
        c.range("pressure.rate_hz", pr.rate_hz, 0.1, 1000.0);
        c.finite("pressure.translation_m", &pr.translation_m);
        c.positive("pressure.atmospheric_pa", pr.atmospheric_pa);
        c.positive("pressure.water_density_kg_m3", pr.water_density_kg_m3);
        c.non_negative("pressure.noise_m", pr.noise_m);

        let o = &self.overhead_camera;
        c.range("overhead_camera.rate_hz", o.rate_hz, 0.01, 120.0);
        c.finite("overhead_camera.position_m", &o.position_m);
        c.check("overhead_camera.position_m", o.position_m[2] > 0.0, || {
            "the camera must be above the water (z > 0)".into()
        });
        c.calibration("overhead_camera.calibration", &o.calibration);
        c.range("overhead_camera.resolution_scale", o.resolution_scale, 0.01, 2.0);
        c.range("overhead_camera.jpeg_quality", o.jpeg_quality as f64, 1.0, 100.0);
        c.range("overhead_camera.noise_std", o.noise_std, 0.0, 100.0);
        c.range("overhead_camera.blur_px", o.blur_px, 0.0, 1.5);

        let rc = &self.rov_camera;
        c.range("rov_camera.rate_hz", rc.rate_hz, 0.01, 120.0);
        c.finite("rov_camera.translation_m", &rc.translation_m);
        c.calibration("rov_camera.calibration", &rc.calibration);
        c.range("rov_camera.resolution_scale", rc.resolution_scale, 0.01, 2.0);
        c.range("rov_camera.jpeg_quality", rc.jpeg_quality as f64, 1.0, 100.0);
        c.range("rov_camera.noise_std", rc.noise_std, 0.0, 100.0);
        c.range("rov_camera.blur_px", rc.blur_px, 0.0, 1.5);
        let [tmin, tmax] = rc.tilt_limits_deg;
        c.check(
            "rov_camera.tilt_limits_deg",
            tmin.is_finite() && tmax.is_finite() && tmin <= tmax && tmin >= -90.0 && tmax <= 90.0,
            || format!("must be [min, max] within [-90, 90], got {:?}", rc.tilt_limits_deg),
        );
        c.finite("rov_camera.tilt_deg", &[rc.tilt_deg]);
        c.check("rov_camera.tilt_schedule", rc.tilt_schedule.iter().flatten().all(|v| v.is_finite()), || {
            "must be finite [time_s, tilt_deg] pairs".into()
        });
        c.positive("rov_camera.tilt_speed_deg_s", rc.tilt_speed_deg_s);
        c.range("rov_camera.tilt_rate_hz", rc.tilt_rate_hz, 0.01, 1000.0);
        c.range("rov_camera.headlight_strength", rc.headlight_strength, 0.0, 100.0);

        let l = &self.lighting;
        c.range("lighting.brightness", l.brightness, 0.0, 100.0);
        c.check(
            "lighting.attenuation_per_m",
            l.attenuation_per_m.iter().all(|v| v.is_finite() && *v >= 0.0 && *v <= 50.0),
            || format!("must be three numbers in [0, 50], got {:?}", l.attenuation_per_m),
        );
        c.unit_color("lighting.water_color", l.water_color);
        c.range("lighting.scattering_per_m", l.scattering_per_m, 0.0, 50.0);
        c.positive("lighting.falloff_radius_m", l.falloff_radius_m);
        c.range("lighting.caustics_strength", l.caustics_strength, 0.0, 10.0);
        c.range("lighting.caustics_scale_m", l.caustics_scale_m, 0.01, 100.0);
        c.non_negative("lighting.caustics_speed_m_s", l.caustics_speed_m_s);
        c.range("lighting.glare_strength", l.glare_strength, 0.0, 100.0);
        c.positive("lighting.ceiling_height_m", l.ceiling_height_m);
        c.check(
            "lighting.ceiling_lights",
            l.ceiling_lights.iter().all(|v| v.iter().all(|x| x.is_finite()) && v[2] > 0.0 && v[3] > 0.0),
            || "must be [x, y, length_x, width_y] with positive sizes".into(),
        );
        c.range("lighting.ripple_slope", l.ripple_slope, 0.0, 1.0);
        c.check("lighting.specks_count", l.specks_count <= 10_000, || {
            format!("must be <= 10000, got {}", l.specks_count)
        });
        c.range("lighting.specks_radius_m", l.specks_radius_m, 0.0, 10.0);
        c.unit_color("lighting.specks_color", l.specks_color);

        let lt = &self.litter;
        let total = lt.plastic as u64 + lt.glass as u64 + lt.carton as u64 + lt.metal as u64 + lt.items.len() as u64;
        c.check("litter", total <= 1000, || format!("at most 1000 items, got {total}"));
        c.area("litter.area_m", lt.area_m);
        c.non_negative("litter.min_separation_m", lt.min_separation_m);
        for (i, item) in lt.items.iter().enumerate() {
            let key = format!("litter.items[{i}]");
            c.finite(&key, &[item.x_m, item.y_m, item.yaw_deg]);
            c.check(&key, item.x_m.abs() < p.length_m / 2.0 && item.y_m.abs() < p.width_m / 2.0, || {
                format!("({}, {}) is outside the pool", item.x_m, item.y_m)
            });
            if let Some(v) = &item.variant {
                c.check(&format!("{key}.variant"), item.class.variants().contains(&v.as_str()), || {
                    format!("`{v}` is not a variant of {} (one of {:?})", item.class.name(), item.class.variants())
                });
            }
        }

        let e = &self.events;
        c.finite("events.nan_imu_at_s", &e.nan_imu_at_s);
        c.windows("events.pressure_dropouts_s", &e.pressure_dropouts_s);
        c.finite("events.large_reflection_at_s", &e.large_reflection_at_s);
        c.non_negative("events.large_reflection_duration_s", e.large_reflection_duration_s);
        c.range("events.large_reflection_radius_m", e.large_reflection_radius_m, 0.0, 10.0);
        c.windows("events.leave_view_s", &e.leave_view_s);
        c.range("events.leave_view_x_m", e.leave_view_x_m, 0.0, p.length_m / 2.0);

        let out = &self.output;
        c.range("output.ground_truth_rate_hz", out.ground_truth_rate_hz, 0.1, 1000.0);
        c.range("output.zstd_level", out.zstd_level as f64, 1.0, 19.0);
        c.range("output.chunk_size_bytes", out.chunk_size_bytes as f64, 1024.0, (1u64 << 32) as f64);
        // Shifted stamps stay a ROS time (not before 1970, int32 seconds).
        c.range("output.header_stamp_offset_s", out.header_stamp_offset_s, -(self.start_time_s as f64), 1e8);

        match c.error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
