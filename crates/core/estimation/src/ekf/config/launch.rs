//! robot_localization configured by a roslaunch file (ROS 1's `.launch` and
//! `.test`): the filter node's private parameters read as a ROS 2 parameter
//! file's, the node's remappings applied to its inputs, the file's
//! `static_transform_publisher`s as static transforms, and a `<test>`
//! element's expected final position.

use super::{parse_config, ConfigError, EkfConfig, Executable, FilterNode, Params};
use crate::roslaunch::{resolve_name, LaunchFile, LaunchNode, NodeElement};

/// What a rostest `<test>` expects of the filter's last position
/// (robot_localization's bag regressions: `final_x`, `final_y`, `final_z`,
/// `tolerance`, metres in the world frame).
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedFinalPosition {
    /// The test's name (`test-name`).
    pub test: String,
    /// Where it is written: `file:line`.
    pub place: String,
    /// `[final_x, final_y, final_z]`, metres.
    pub position: [f64; 3],
    /// The largest distance that passes, metres.
    pub tolerance: f64,
}

impl ExpectedFinalPosition {
    /// The distance from `position` to the expected one, metres.
    pub fn distance(&self, position: [f64; 3]) -> f64 {
        (0..3).map(|i| (position[i] - self.position[i]).powi(2)).sum::<f64>().sqrt()
    }

    /// Whether `position` passes the test (within the tolerance, as
    /// robot_localization's test checks it).
    pub fn passes(&self, position: [f64; 3]) -> bool {
        self.distance(position) < self.tolerance
    }
}

/// The filter a node runs, if it is one of robot_localization's.
fn filter_executable(node: &LaunchNode) -> Option<Executable> {
    if node.element != NodeElement::Node || node.pkg != "robot_localization" {
        return None;
    }
    match node.executable.as_str() {
        "ekf_localization_node" | "ekf_node" => Some(Executable::Extended),
        "ukf_localization_node" | "ukf_node" => Some(Executable::Unscented),
        _ => None,
    }
}

impl EkfConfig {
    /// Reads robot_localization's configuration from either form it comes
    /// in: a roslaunch file (the text starts with `<launch>`; `read_file`
    /// answers for the files it includes, see [`LaunchFile::parse`]) or a
    /// ROS 2 parameter file. `node` picks the filter node and starts it as
    /// the command line would (namespace, launch arguments).
    pub fn from_text(
        text: &str,
        file: &str,
        node: &FilterNode,
        read_file: &mut dyn FnMut(&str) -> Option<String>,
    ) -> Result<EkfConfig, ConfigError> {
        let name = node.name.as_deref();
        if LaunchFile::looks_like_launch(text) {
            let args: Vec<(String, String)> = node.launch_args.clone().into_iter().collect();
            let namespace = node.namespace.as_deref().unwrap_or("/");
            let launch = LaunchFile::parse_in(text, file, &args, namespace, read_file)?;
            EkfConfig::from_launch(&launch, name)
        } else {
            let mut config = EkfConfig::from_ros_yaml(text, name)?;
            if !node.launch_args.is_empty() {
                let names: Vec<&str> = node.launch_args.keys().map(String::as_str).collect();
                config
                    .warnings
                    .push(format!("launch arguments {} not used: a parameter file takes none", names.join(", ")));
            }
            if let Some(namespace) = &node.namespace {
                config.set_namespace(namespace);
            }
            Ok(config)
        }
    }

    /// Adds the static transforms a launch file publishes (a robot's
    /// transform tree beside a ROS 2 parameter file), after the
    /// configuration's own, with what of the file could not be read.
    pub fn add_launch_transforms(&mut self, launch: &LaunchFile) {
        let (statics, problems) = launch.static_transforms();
        self.static_transforms.extend(statics.into_iter().map(|s| s.transform));
        self.warnings.extend(problems);
        self.warnings.extend(launch.notes.iter().cloned());
    }

    /// The names of the robot_localization filters a launch file starts.
    pub fn filter_nodes(launch: &LaunchFile) -> Vec<String> {
        launch.nodes.iter().filter(|n| filter_executable(n).is_some()).map(|n| n.name.clone()).collect()
    }

    /// The configuration of a robot_localization filter a launch file starts:
    /// `node` by full name or by its own name; without it, the file's only
    /// filter.
    pub fn from_launch(launch: &LaunchFile, node: Option<&str>) -> Result<EkfConfig, ConfigError> {
        let filters: Vec<&LaunchNode> = launch.nodes.iter().filter(|n| filter_executable(n).is_some()).collect();
        let names = |list: &[&LaunchNode]| list.iter().map(|n| n.name.clone()).collect::<Vec<_>>();
        let chosen: &LaunchNode = match node {
            Some(wanted) => {
                let full = resolve_name("/", wanted);
                let exact: Vec<&LaunchNode> = filters.iter().copied().filter(|n| n.name == full).collect();
                let matches = if exact.is_empty() {
                    filters.iter().copied().filter(|n| n.base_name() == wanted.trim_start_matches('/')).collect()
                } else {
                    exact
                };
                match matches.as_slice() {
                    [one] => one,
                    [] => return Err(ConfigError::NodeNotFound { node: wanted.to_string(), nodes: names(&filters) }),
                    _ => return Err(ConfigError::AmbiguousNode { nodes: names(&matches) }),
                }
            }
            None => match filters.as_slice() {
                [one] => one,
                [] => {
                    let nodes =
                        launch.nodes.iter().map(|n| format!("{} ({}/{})", n.name, n.pkg, n.executable)).collect();
                    return Err(ConfigError::NoFilterNode { nodes });
                }
                _ => return Err(ConfigError::AmbiguousNode { nodes: names(&filters) }),
            },
        };
        let mut params = Params::default();
        for (key, value) in launch.private_params(chosen) {
            // ROS 1 nests parameters with `/`; the reader, like ROS 2, with `.`.
            params.insert(key.replace('/', "."), value);
        }
        let executable = filter_executable(chosen);
        let mut config = parse_config(chosen.name.trim_start_matches('/').to_string(), params, executable)?;

        // The node's remappings, applied to its inputs as ROS applies them.
        for sensor in &mut config.sensors {
            let as_written = resolve_name(chosen.namespace(), &sensor.topic);
            let remapped = chosen.remapped(&sensor.topic);
            if remapped != as_written && !sensor.topic.starts_with('~') {
                config.warnings.push(format!("{}: `{}` remapped to `{remapped}`", sensor.name, sensor.topic));
                sensor.topic = remapped;
            }
        }
        config.add_launch_transforms(launch);
        config.expected_final = expected_final(launch)?;
        let others: Vec<String> = launch
            .nodes
            .iter()
            .filter(|n| {
                n.element == NodeElement::Node
                    && n.name != chosen.name
                    && n.executable != "static_transform_publisher"
                    && filter_executable(n).is_none()
            })
            .map(|n| format!("{} ({} {})", n.name, n.pkg, n.executable))
            .collect();
        if !others.is_empty() {
            config.warnings.push(format!("not run by rovmap (it replays the recording itself): {}", others.join(", ")));
        }
        Ok(config)
    }
}

/// The first `<test>` with `final_x`, `final_y`, `final_z` and `tolerance`.
fn expected_final(launch: &LaunchFile) -> Result<Option<ExpectedFinalPosition>, ConfigError> {
    for test in launch.nodes.iter().filter(|n| n.element == NodeElement::Test) {
        let private = launch.private_params(test);
        let number = |name: &str| -> Result<Option<f64>, ConfigError> {
            let Some((_, value)) = private.iter().find(|(k, _)| k == name) else { return Ok(None) };
            let mut p = Params::default();
            p.insert(name.to_string(), value.clone());
            p.f64(name).map(|v| v.filter(|v| v.is_finite()))
        };
        if let (Some(x), Some(y), Some(z), Some(tolerance)) =
            (number("final_x")?, number("final_y")?, number("final_z")?, number("tolerance")?)
        {
            return Ok(Some(ExpectedFinalPosition {
                test: test.base_name().to_string(),
                place: test.place.clone(),
                position: [x, y, z],
                tolerance,
            }));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::filter::FilterKind;

    fn fixture(name: &str) -> &'static str {
        match name {
            "husky_bag1_ekf.test" => include_str!("../../../../../../fixtures/robot_localization/husky_bag1_ekf.test"),
            "husky_bag1_ukf.test" => include_str!("../../../../../../fixtures/robot_localization/husky_bag1_ukf.test"),
            "husky_bag1_ekf.yaml" => include_str!("../../../../../../fixtures/robot_localization/husky_bag1_ekf.yaml"),
            "husky_bag1_ukf.yaml" => include_str!("../../../../../../fixtures/robot_localization/husky_bag1_ukf.yaml"),
            _ => unreachable!("{name}"),
        }
    }

    #[test]
    fn upstream_ros1_tests_read_as_the_ros2_parameter_files_with_the_transform_and_the_expectation() {
        for (test, yaml, unscented, expected) in [
            ("husky_bag1_ekf.test", "husky_bag1_ekf.yaml", false, ([-40.0454, -76.9988, -2.6974], 1.0452)),
            ("husky_bag1_ukf.test", "husky_bag1_ukf.yaml", true, ([-39.7333, -76.9820, -2.4427], 1.2910)),
        ] {
            let text = fixture(test);
            let from_launch = EkfConfig::from_text(text, test, &FilterNode::default(), &mut |_| None).expect(test);
            let ros2 = EkfConfig::from_ros_yaml(fixture(yaml), None).unwrap();
            assert_eq!(matches!(from_launch.filter_kind, FilterKind::Unscented(_)), unscented, "{test}");
            assert_eq!(from_launch.filter_kind, ros2.filter_kind, "{test}");
            assert_eq!(from_launch.sensors, ros2.sensors, "{test}");
            for (a, b) in [
                (from_launch.frequency, ros2.frequency),
                (from_launch.sensor_timeout, ros2.sensor_timeout),
                (from_launch.gravitational_acceleration, ros2.gravitational_acceleration),
            ] {
                assert_eq!(a, b, "{test}");
            }
            assert_eq!(from_launch.process_noise_covariance, ros2.process_noise_covariance, "{test}");
            assert_eq!(from_launch.initial_estimate_covariance, ros2.initial_estimate_covariance, "{test}");
            assert_eq!((from_launch.world_frame.as_str(), from_launch.base_link_frame.as_str()), ("odom", "base_link"));
            let expectation = from_launch.expected_final.as_ref().expect("the <test> element");
            assert_eq!((expectation.position, expectation.tolerance), expected, "{test}");
            assert_eq!(from_launch.static_transforms.len(), 1);
            assert_eq!(from_launch.static_transforms[0].child_frame_id, "imu_link");
            assert!(
                from_launch.warnings.iter().any(|w| w.contains("/rosbagplay (rosbag play)")),
                "{:?}",
                from_launch.warnings
            );
        }
    }

    #[test]
    fn a_file_with_several_filters_asks_for_one_and_remaps_apply_to_inputs() {
        let text = r#"<launch>
  <node pkg="robot_localization" type="ekf_localization_node" name="ekf_odom">
    <param name="odom0" value="wheel/odom"/>
    <rosparam param="odom0_config">[false, false, false, false, false, false,
      true, true, false, false, false, false, false, false, false]</rosparam>
    <remap from="wheel/odom" to="/husky/odom"/>
  </node>
  <group ns="global">
    <node pkg="robot_localization" type="ukf_localization_node" name="ukf_map">
      <param name="imu0" value="imu"/>
      <rosparam param="imu0_config">[false, false, false, true, true, true,
        false, false, false, false, false, false, false, false, false]</rosparam>
    </node>
  </group>
  <node pkg="rosbag" type="play" name="player" args="run.bag"/>
</launch>"#;
        let err = EkfConfig::from_text(text, "two.launch", &FilterNode::default(), &mut |_| None).unwrap_err();
        assert_eq!(
            err.to_string(),
            "several nodes match: /ekf_odom, /global/ukf_map; choose one with `--node NAME` (in the page: import the file with the node chosen)"
        );
        let odom = EkfConfig::from_text(text, "two.launch", &FilterNode::named("ekf_odom"), &mut |_| None).unwrap();
        assert_eq!(odom.sensors[0].topic, "/husky/odom");
        assert_eq!(odom.filter_kind, FilterKind::Extended);
        let map =
            EkfConfig::from_text(text, "two.launch", &FilterNode::named("/global/ukf_map"), &mut |_| None).unwrap();
        assert!(matches!(map.filter_kind, FilterKind::Unscented(_)));
        assert_eq!(map.namespace(), "/global");
        let mut resolved = map.clone();
        assert!(
            resolved.resolve_topics(["/global/imu"]).is_empty(),
            "a relative input resolves in the node's namespace"
        );
        let err = EkfConfig::from_text(text, "two.launch", &FilterNode::named("nope"), &mut |_| None).unwrap_err();
        assert!(err.to_string().starts_with("node `nope` is not in the file"), "{err}");
        let none = EkfConfig::from_text(
            "<launch><node pkg='rosbag' type='play' name='p'/></launch>",
            "x",
            &FilterNode::default(),
            &mut |_| None,
        );
        assert_eq!(
            none.unwrap_err().to_string(),
            "the launch file starts no robot_localization filter (ekf_localization_node, ukf_localization_node, ekf_node, ukf_node); its nodes: /p (rosbag/play)"
        );
    }
}
