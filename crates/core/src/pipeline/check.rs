//! `rovmap check`: what rovmap will do with a file a user brings — a
//! robot_localization parameter file, a rovmap profile, a camera
//! calibration — parameter by parameter: what it honours, what it ignores
//! and why, and what would make it unusable. The CLI prints this report and
//! the page shows it when a file is imported.

use serde::Serialize;

use super::profile::Profile;
use crate::camera::CalibrationFile;
use crate::ekf::config::EkfConfig;
use crate::roslaunch::LaunchFile;

/// How much a line matters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    /// What rovmap does with it.
    Uses,
    /// Set but without effect on the estimate (logging, ROS plumbing).
    Ignored,
    /// Set, changes robot_localization's result, not honoured by rovmap.
    Departure,
    /// Worth knowing (a suspicious value, a fallback).
    Warning,
    /// Makes the file unusable.
    Error,
}

/// One line of a report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckLine {
    /// How much it matters.
    pub level: Level,
    /// What it says.
    pub text: String,
}

/// What rovmap makes of one file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckReport {
    /// What the file was read as.
    pub kind: &'static str,
    /// Whether rovmap can use it.
    pub usable: bool,
    /// Line by line.
    pub lines: Vec<CheckLine>,
}

const STATE_NAMES: [&str; 15] =
    ["x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "vroll", "vpitch", "vyaw", "ax", "ay", "az"];

fn line(level: Level, text: impl Into<String>) -> CheckLine {
    CheckLine { level, text: text.into() }
}

/// Checks a file by what it looks like: a roslaunch file or
/// `ros__parameters` YAML (robot_localization), a camera calibration (ROS, OpenCV FileStorage or
/// Kalibr YAML), or a rovmap profile (TOML or JSON).
pub fn check_file(text: &str) -> CheckReport {
    check_file_with(text, &mut |_| None)
}

/// [`check_file`], `read_file` answering for the files a launch file
/// includes (see [`LaunchFile::parse`]).
pub fn check_file_with(text: &str, read_file: &mut dyn FnMut(&str) -> Option<String>) -> CheckReport {
    // A profile is TOML (`[table]`, `key = value`) or JSON; the others YAML.
    if LaunchFile::looks_like_launch(text) {
        return check_launch(text, "the launch file", read_file);
    }
    let first = text.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#')).unwrap_or("");
    if first.starts_with('[') || first.starts_with('{') || first.contains('=') {
        check_profile(text)
    } else if text.contains("ros__parameters") {
        check_robot_localization(text)
    } else if ["camera_matrix", "!!opencv-matrix", "%YAML", "distortion_coeff", "intrinsics:"]
        .iter()
        .any(|k| text.contains(k))
    {
        check_camera(text)
    } else {
        check_profile(text)
    }
}

/// A robot_localization ROS 2 parameter file.
pub fn check_robot_localization(text: &str) -> CheckReport {
    match EkfConfig::from_ros_yaml(text, None) {
        Ok(config) => report("robot_localization parameters", config_lines(&config)),
        Err(e) => report("robot_localization parameters", vec![line(Level::Error, e.to_string())]),
    }
}

/// A roslaunch file: each robot_localization filter it starts (every one of
/// a file with several, each line prefixed by its node), its static
/// transforms and its `<test>` expectation. `read_file` answers for the
/// files it includes (see [`LaunchFile::parse`]).
pub fn check_launch(text: &str, file: &str, read_file: &mut dyn FnMut(&str) -> Option<String>) -> CheckReport {
    const KIND: &str = "roslaunch file";
    let launch = match LaunchFile::parse(text, file, &[], read_file) {
        Ok(l) => l,
        Err(e) => return report(KIND, vec![line(Level::Error, e.to_string())]),
    };
    let filters = EkfConfig::filter_nodes(&launch);
    let (statics, _) = launch.static_transforms();
    let mut lines = Vec::new();
    if filters.is_empty() {
        // A transform tree alone (`rovmap ekf --tf`), or a file rovmap cannot use.
        let mut config = EkfConfig::default();
        config.add_launch_transforms(&launch);
        if statics.is_empty() {
            let e = EkfConfig::from_launch(&launch, None).err().map(|e| e.to_string()).unwrap_or_default();
            lines.push(line(Level::Error, e));
        }
        lines.extend(transform_lines(&config));
        lines.extend(config.warnings.iter().map(|w| line(Level::Warning, w.clone())));
    }
    for name in &filters {
        let prefix = if filters.len() > 1 { format!("{name}: ") } else { String::new() };
        let node_lines = match EkfConfig::from_launch(&launch, Some(name)) {
            Ok(config) => config_lines(&config),
            Err(e) => vec![line(Level::Error, e.to_string())],
        };
        lines.extend(node_lines.into_iter().map(|l| CheckLine { text: format!("{prefix}{}", l.text), ..l }));
    }
    report(KIND, lines)
}

fn report(kind: &'static str, lines: Vec<CheckLine>) -> CheckReport {
    let usable = !lines.iter().any(|l| l.level == Level::Error);
    CheckReport { kind, usable, lines }
}

/// The static transforms a configuration publishes.
fn transform_lines(config: &EkfConfig) -> Vec<CheckLine> {
    config
        .static_transforms
        .iter()
        .map(|t| {
            let v = t.transform.translation;
            let (roll, pitch, yaw) = t.transform.rotation.to_na().map(|q| q.euler_angles()).unwrap_or_default();
            line(
                Level::Uses,
                format!(
                    "static transform `{}` -> `{}`: xyz ({}, {}, {}) m, rpy ({:.4}, {:.4}, {:.4}) rad (the recording's /tf_static wins)",
                    t.header.frame_id, t.child_frame_id, v.x, v.y, v.z, roll, pitch, yaw
                ),
            )
        })
        .collect()
}

/// What rovmap does with one filter's configuration, line by line.
fn config_lines(config: &EkfConfig) -> Vec<CheckLine> {
    let mut lines = vec![line(
        Level::Uses,
        format!(
            "node `{}` (namespace `{}`): robot_localization's {} at {} Hz, world frame `{}`, base `{}`{}{}{}",
            config.node_name,
            config.namespace(),
            config.filter_kind,
            config.frequency,
            config.world_frame,
            config.base_link_frame,
            if config.two_d_mode { ", 2D mode" } else { "" },
            if config.predict_to_current_time { ", predicting to each cycle's time" } else { "" },
            if config.dynamic_process_noise_covariance { ", process noise scaled by velocity" } else { "" },
        ),
    )];
    for s in &config.sensors {
        let fused: Vec<&str> = (0..15).filter(|&i| s.update[i]).map(|i| STATE_NAMES[i]).collect();
        let mode = match (s.differential, s.relative) {
            (true, _) => ", differential",
            (_, true) => ", relative",
            _ => "",
        };
        lines.push(line(
            Level::Uses,
            format!("{} ({}) on `{}` fuses {}{mode}", s.name, s.kind.type_name(), s.topic, fused.join(", ")),
        ));
    }
    if config.sensors.is_empty() {
        lines.push(line(Level::Error, "no sensor input (odomN, poseN, twistN, imuN) is configured"));
    }
    for w in &config.warnings {
        let level = if w.starts_with("departure") { Level::Departure } else { Level::Warning };
        lines.push(line(level, w.clone()));
    }
    for k in &config.ignored {
        lines.push(line(Level::Ignored, format!("`{k}` is not used by rovmap (no effect on the estimate)")));
    }
    lines.extend(transform_lines(config));
    if let Some(test) = &config.expected_final {
        let [x, y, z] = test.position;
        lines.push(line(
            Level::Uses,
            format!(
                "test `{}` ({}): the final position within {} m of ({x}, {y}, {z}), said by `rovmap ekf`",
                test.test, test.place, test.tolerance
            ),
        ));
    }
    lines
}

/// A camera calibration file (ROS `camera_calibration`'s YAML, OpenCV
/// FileStorage YAML, a Kalibr camchain; see [`CalibrationFile::parse`]).
pub fn check_camera(text: &str) -> CheckReport {
    let kind = "camera calibration";
    let file = match CalibrationFile::parse(text) {
        Ok(f) => f,
        Err(e) => return CheckReport { kind, usable: false, lines: vec![line(Level::Error, e)] },
    };
    let camera = &file.calibration.camera;
    let coefficients: Vec<String> = camera.distortion.coefficients().iter().map(f64::to_string).collect();
    let mut lines = vec![line(
        Level::Uses,
        format!(
            "{}: {}x{} px, fx {:.2}, fy {:.2}, cx {:.2}, cy {:.2}, {} D [{}]",
            file.format,
            camera.width,
            camera.height,
            camera.fx,
            camera.fy,
            camera.cx,
            camera.cy,
            camera.distortion.model_name(),
            coefficients.join(", ")
        ),
    )];
    lines.extend(file.notes.into_iter().map(|n| line(Level::Uses, n)));
    CheckReport { kind, usable: true, lines }
}

/// A rovmap profile (TOML, or JSON), with its embedded robot_localization
/// parameters checked too.
pub fn check_profile(text: &str) -> CheckReport {
    let kind = "rovmap profile";
    let profile = match Profile::from_text(text) {
        Ok(p) => p,
        Err(e) => return CheckReport { kind, usable: false, lines: vec![line(Level::Error, e.to_string())] },
    };
    let mut lines = Vec::new();
    let t = &profile.topics;
    let role = |r: &Option<String>| r.clone().unwrap_or_else(|| "chosen from the recording".into());
    lines.push(line(
        Level::Uses,
        format!(
            "topics: overhead camera {}, IMU {}, pressure {}, ROV camera {}",
            role(&t.overhead_image),
            role(&t.imu),
            role(&t.pressure),
            role(&t.rov_image)
        ),
    ));
    for (name, calibration) in
        [("overhead camera", &profile.overhead_camera.calibration), ("ROV camera", &profile.rov_camera.calibration)]
    {
        let from = if calibration.is_some() { "the profile" } else { "the recording's camera_info, else the lab's" };
        lines.push(line(Level::Uses, format!("{name} calibration from {from}")));
    }
    let ekf = if LaunchFile::looks_like_launch(&profile.ekf_parameters) {
        check_launch(&profile.ekf_parameters, "ekf_parameters", &mut |_| None)
    } else {
        check_robot_localization(&profile.ekf_parameters)
    };
    lines.extend(ekf.lines.into_iter().map(|l| CheckLine { text: format!("ekf_parameters: {}", l.text), ..l }));
    let usable = !lines.iter().any(|l| l.level == Level::Error);
    CheckReport { kind, usable, lines }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn levels(r: &CheckReport, level: Level) -> Vec<&str> {
        r.lines.iter().filter(|l| l.level == level).map(|l| l.text.as_str()).collect()
    }

    /// Configurations in the shapes users write them.
    #[test]
    fn real_world_shapes_are_accepted_or_the_parameter_that_cannot_be_honoured_is_named() {
        let namespaced_2d_twist = "/bluerov/ekf_local:\n  ros__parameters:\n    frequency: 30.0\n    two_d_mode: true\n    twist0: dvl/twist\n    twist0_config: [false, false, false, false, false, false, true, true, true, false, false, false, false, false, false]\n    imu0: imu/data\n    imu0_config: [false, false, false, true, true, true, false, false, false, false, false, true, false, false, false]\n    debug: false\n";
        let r = check_file(namespaced_2d_twist);
        assert!(r.usable && r.kind == "robot_localization parameters", "{r:?}");
        assert!(
            levels(&r, Level::Uses)[0].contains("namespace `/bluerov`")
                && levels(&r, Level::Uses)[0].contains("2D mode")
        );
        assert!(levels(&r, Level::Uses)
            .iter()
            .any(|l| l
                .starts_with("twist0 (geometry_msgs/msg/TwistWithCovarianceStamped) on `dvl/twist` fuses vx, vy, vz")));
        assert_eq!(levels(&r, Level::Ignored), ["`debug` is not used by rovmap (no effect on the estimate)"]);

        let ukf = "ukf_se:\n  ros__parameters:\n    filter_type: ukf\n    alpha: 0.001\n    odom0: odom\n    odom0_config: [true, true, false, false, false, true, false, false, false, false, false, false, false, false, false]\n";
        let r = check_file(ukf);
        assert!(r.usable);
        assert!(levels(&r, Level::Uses)[0].contains("UKF (ukf_node: alpha 0.001, kappa 0, beta 2)"), "{r:?}");
        assert!(levels(&r, Level::Departure).is_empty(), "{r:?}");

        // Dual EKF + navsat: which node is meant must be said.
        let dual = "ekf_local:\n  ros__parameters:\n    odom0: odom\n    odom0_config: [true, true, false, false, false, false, false, false, false, false, false, false, false, false, false]\nekf_global:\n  ros__parameters:\n    odom0: odometry/gps\n    odom0_config: [true, true, false, false, false, false, false, false, false, false, false, false, false, false, false]\nnavsat_transform:\n  ros__parameters:\n    magnetic_declination_radians: 0.0\n";
        let r = check_file(dual);
        assert!(!r.usable && r.lines[0].text.contains("--node"), "{r:?}");

        let broken = "ekf:\n  ros__parameters:\n    frequency: fast\n    imu0: imu\n";
        let r = check_file(broken);
        assert!(!r.usable && r.lines[0].text.contains("frequency"), "{r:?}");
    }

    #[test]
    fn launch_files_report_every_filter_they_start_and_a_transform_tree_alone_is_usable() {
        let dual = r#"<launch>
  <node pkg="robot_localization" type="ekf_localization_node" name="ekf_local">
    <param name="odom0" value="odom"/>
    <rosparam param="odom0_config">[true, true, false, false, false, false, false, false, false, false, false, false, false, false, false]</rosparam>
  </node>
  <node pkg="robot_localization" type="ukf_localization_node" name="ukf_global">
    <param name="frequency" value="x"/>
  </node>
</launch>"#;
        let r = check_file(dual);
        assert_eq!(r.kind, "roslaunch file");
        assert!(levels(&r, Level::Uses)[0].starts_with("/ekf_local: node `ekf_local`"), "{r:?}");
        assert_eq!(
            levels(&r, Level::Error),
            ["/ukf_global: parameter `frequency`: expected a number, found the string \"x\""]
        );
        assert!(!r.usable);

        let tree = "<launch><node pkg='tf2_ros' type='static_transform_publisher' name='cam' args='0 0 0.1 0 0 0 base_link camera'/></launch>";
        let r = check_file(tree);
        assert!(r.usable, "{r:?}");
        assert!(
            levels(&r, Level::Uses)[0].starts_with("static transform `base_link` -> `camera`: xyz (0, 0, 0.1)"),
            "{r:?}"
        );

        let nothing = "<launch><node pkg='rosbag' type='play' name='player'/></launch>";
        let r = check_file(nothing);
        assert!(!r.usable && r.lines[0].text.contains("starts no robot_localization filter"), "{r:?}");

        // A profile whose parameters are a launch file is checked as one.
        let single = dual.replace("ukf_localization_node", "not_a_filter");
        let profile = Profile::default()
            .with_import(super::super::profile::ProfileImport::RobotLocalization, &single)
            .expect("imports");
        let r = check_profile(&profile.to_toml());
        assert!(r.usable, "{r:?}");
        assert!(r.lines.iter().any(|l| l.text.starts_with("ekf_parameters: node `ekf_local`")), "{r:?}");
    }

    #[test]
    fn profiles_and_calibrations_are_reported() {
        let r = check_file(&Profile::default().to_toml());
        assert!(r.usable && r.kind == "rovmap profile", "{r:?}");
        assert!(r.lines.iter().any(|l| l.text.starts_with("ekf_parameters: imu0")), "{r:?}");
        let r = check_file("[topics]\nimu = \"/imu\"\nunknown_key = 1\n");
        assert!(!r.usable && r.lines[0].text.contains("unknown_key"), "{r:?}");

        let camera = "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.1, -0.05, 0, 0, 0]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [0.99, 0.01, 0, -0.01, 0.99, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [500, 0, 320, 0, 0, 500, 240, 0, 0, 0, 1, 0]\n";
        let r = check_file(camera);
        assert!(r.usable && r.kind == "camera calibration", "{r:?}");
        let uses = levels(&r, Level::Uses);
        assert!(uses[0].starts_with("ROS camera calibration YAML: 640x480 px, fx 500.00"), "{uses:?}");
        assert!(uses[0].ends_with("plumb_bob D [0.1, -0.05, 0, 0, 0]"), "{uses:?}");
        // R and P are said: a stereo pair's R does not apply to raw images.
        assert!(uses.iter().any(|l| l.contains("R (rectification) is not the identity")), "{uses:?}");
        assert!(uses.iter().any(|l| l.contains("P is used for rectified image topics")), "{uses:?}");
        let fisheye = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 300., 0., 320., 0., 300., 240., 0., 0., 1. ]\ndistortion_model: equidistant\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0.01, 0.002, 0., 0. ]\n";
        let r = check_file(fisheye);
        assert!(r.usable && levels(&r, Level::Uses)[0].contains("OpenCV FileStorage YAML"), "{r:?}");
        assert!(levels(&r, Level::Uses)[0].contains("equidistant D [0.01, 0.002, 0, 0]"), "{r:?}");
        let ambiguous = fisheye.replace("distortion_model: equidistant\n", "");
        let r = check_file(&ambiguous);
        assert!(!r.usable && r.lines[0].text.contains("4 distortion coefficients"), "{r:?}");
    }
}
