//! robot_localization's ROS 2 parameter file, read into an [`EkfConfig`].
//!
//! A ROS 2 parameter file maps node names to `ros__parameters` blocks:
//!
//! ```yaml
//! ekf_filter_node:
//!   ros__parameters:
//!     frequency: 30.0
//!     odom0: /wheel/odometry
//!     odom0_config: [false, false, false, false, false, false,
//!                    true,  true,  true,  false, false, false,
//!                    false, false, false]
//! ```
//!
//! Node keys may be namespaced (`/ns/ekf_filter_node:`), nested
//! (`ns: { ekf_filter_node: { ros__parameters: ... } }`, read as
//! `ns/ekf_filter_node`) or wildcards (`/**:`, `/**/ekf_filter_node:`), whose
//! parameters apply to every node they match; when several blocks apply to a
//! node, later ones override earlier ones, as in ROS. Nested mappings inside
//! `ros__parameters` are flattened with dots (`a: {b: 1}` is `a.b`).
//!
//! Parameter names and defaults are robot_localization's (ros_filter.cpp,
//! `RosFilter::loadParams`). Values are read leniently: numbers given as strings
//! (YAML 1.1 readers, ROS's among them, read `1e-9` as a string) and integers
//! where floats are expected are accepted, as are the YAML 1.1 boolean spellings
//! (`yes`/`no`/`on`/`off`) given as strings. Parameters the reader does not use
//! are listed in [`EkfConfig::ignored`].

mod launch;

pub use launch::ExpectedFinalPosition;

use crate::msgs::TransformStamped;
use crate::ros_names::{closest_names, ros_name_candidates};
use std::collections::{BTreeMap, HashMap, HashSet};

use serde_yaml::{Mapping, Value};

use super::filter::{
    default_initial_estimate_covariance, default_process_noise_covariance, FilterKind, FilterParams, StateMatrix,
    StateVector, UnscentedParams, STATE_SIZE,
};

/// The kind of message a sensor input publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SensorKind {
    /// `nav_msgs/Odometry` (`odomN`).
    Odom,
    /// `geometry_msgs/PoseWithCovarianceStamped` (`poseN`).
    Pose,
    /// `geometry_msgs/TwistWithCovarianceStamped` (`twistN`).
    Twist,
    /// `sensor_msgs/Imu` (`imuN`).
    Imu,
}

impl SensorKind {
    /// All kinds, in the order robot_localization subscribes to them.
    pub const ALL: [SensorKind; 4] = [SensorKind::Odom, SensorKind::Pose, SensorKind::Twist, SensorKind::Imu];

    /// The parameter prefix: `odom`, `pose`, `twist` or `imu`.
    pub fn prefix(self) -> &'static str {
        match self {
            SensorKind::Odom => "odom",
            SensorKind::Pose => "pose",
            SensorKind::Twist => "twist",
            SensorKind::Imu => "imu",
        }
    }

    /// The ROS message type the input subscribes to.
    pub fn type_name(self) -> &'static str {
        use crate::msgs::{Imu, Odometry, PoseWithCovarianceStamped, RosMessage, TwistWithCovarianceStamped};
        match self {
            SensorKind::Odom => Odometry::TYPE_NAME,
            SensorKind::Pose => PoseWithCovarianceStamped::TYPE_NAME,
            SensorKind::Twist => TwistWithCovarianceStamped::TYPE_NAME,
            SensorKind::Imu => Imu::TYPE_NAME,
        }
    }
}

/// One sensor input (`odom0`, `imu1`, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// The message kind.
    pub kind: SensorKind,
    /// The parameter name, e.g. `odom0`.
    pub name: String,
    /// The index in the name (0 for `odom0`).
    pub index: usize,
    /// The topic (the value of the `odom0` parameter).
    pub topic: String,
    /// `<name>_config`: which state members to fuse (all false if absent, as in
    /// robot_localization), in state order.
    pub update: [bool; STATE_SIZE],
    /// `<name>_differential` (odom, pose, imu; default false). When both this and
    /// `relative` are set, robot_localization uses differential mode, and so
    /// does this reader (`relative` is then false).
    pub differential: bool,
    /// `<name>_relative` (odom, pose, imu; default false).
    pub relative: bool,
    /// `<name>_pose_use_child_frame` (odom only; default false).
    pub pose_use_child_frame: bool,
    /// `imuN_remove_gravitational_acceleration` (imu only; default false).
    pub remove_gravitational_acceleration: bool,
    /// Mahalanobis threshold for the pose part: `odomN_pose_rejection_threshold`,
    /// `poseN_rejection_threshold`, `imuN_pose_rejection_threshold` (default `f64::MAX`).
    pub pose_rejection_threshold: f64,
    /// Mahalanobis threshold for the twist part: `odomN_twist_rejection_threshold`,
    /// `twistN_rejection_threshold`, `imuN_twist_rejection_threshold` (default `f64::MAX`).
    pub twist_rejection_threshold: f64,
    /// `imuN_linear_acceleration_rejection_threshold` (default `f64::MAX`).
    pub linear_acceleration_rejection_threshold: f64,
    /// `<name>_queue_size` (default 10).
    pub queue_size: usize,
    /// `<name>_nodelay` (a ROS 1 parameter; default false).
    pub nodelay: bool,
}

impl SensorConfig {
    /// Whether the sensor fuses any member (robot_localization does not
    /// subscribe to a sensor whose configuration is all false).
    pub fn fuses_anything(&self) -> bool {
        self.update.iter().any(|&u| u)
    }
}

/// Which robot_localization node of a configuration file runs, and how it
/// is started: what `rosrun`/`ros2 run` and roslaunch would be told on the
/// command line. The profile's `[ekf_node]`; the CLI's `--node`, `--ns` and
/// `--launch-arg`.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterNode {
    /// The node, by full name or its own name; default: the file's one
    /// filter (in a parameter file, the one block that configures sensors).
    pub name: Option<String>,
    /// The namespace the node runs in (ROS 2's `__ns` remap, ROS 1's
    /// `ROS_NAMESPACE`; `/coug1`): its relative input topics resolve under
    /// it, so one configuration serves `/coug1` and `/coug2`. Default: the
    /// file's own.
    pub namespace: Option<String>,
    /// A roslaunch file's arguments, as on its command line (`name:=value`).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub launch_args: BTreeMap<String, String>,
}

impl FilterNode {
    /// The node called `name`, started as the file says.
    pub fn named(name: &str) -> FilterNode {
        FilterNode { name: Some(name.to_string()), ..FilterNode::default() }
    }
}

/// robot_localization's `ekf_node` configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfConfig {
    /// The node the parameters were read for (as written in the file, without a
    /// leading `/`; a wildcard pattern if only a wildcard block configured sensors).
    pub node_name: String,
    /// `frequency` in Hz (default 30).
    pub frequency: f64,
    /// `sensor_timeout` in seconds (default 1 / frequency).
    pub sensor_timeout: f64,
    /// `two_d_mode` (default false).
    pub two_d_mode: bool,
    /// `map_frame` (default `map`).
    pub map_frame: String,
    /// `odom_frame` (default `odom`).
    pub odom_frame: String,
    /// `base_link_frame` (default `base_link`).
    pub base_link_frame: String,
    /// `world_frame` (default: `odom_frame`).
    pub world_frame: String,
    /// `publish_tf` (default true).
    pub publish_tf: bool,
    /// `predict_to_current_time` (default false): each cycle predicts to its
    /// own time and outputs that state.
    pub predict_to_current_time: bool,
    /// The filter: `ukf_node`'s unscented filter when `filter_type` is `ukf`,
    /// or (no `filter_type`) when `alpha`, `kappa` or `beta` is set or the
    /// node's name says `ukf`; `ekf_node`'s extended filter otherwise.
    pub filter_kind: FilterKind,
    /// `dynamic_process_noise_covariance` (default false).
    pub dynamic_process_noise_covariance: bool,
    /// `gravitational_acceleration` in m/s² (default 9.80665).
    pub gravitational_acceleration: f64,
    /// `initial_state` (15 numbers), if given.
    pub initial_state: Option<[f64; STATE_SIZE]>,
    /// `process_noise_covariance` (225 numbers row-major, or 15 for the
    /// diagonal; default robot_localization's diagonal).
    pub process_noise_covariance: StateMatrix,
    /// `initial_estimate_covariance` (as above; default 1e-9 on the diagonal).
    pub initial_estimate_covariance: StateMatrix,
    /// The sensors, ordered odom, pose, twist, imu, then by index.
    pub sensors: Vec<SensorConfig>,
    /// Static transforms the configuration file publishes (a launch file's
    /// `static_transform_publisher` nodes), given to the filter before the
    /// recording's `/tf_static`, which overrides them.
    pub static_transforms: Vec<TransformStamped>,
    /// A `<test>` element's expected final position (robot_localization's
    /// own regressions), when the file has one.
    pub expected_final: Option<ExpectedFinalPosition>,
    /// Parameters of the node that this reader does not use, in file order.
    pub ignored: Vec<String>,
    /// Things robot_localization would complain about or treat differently
    /// (index gaps, sensors that fuse nothing, differential and relative both
    /// set, clashing frame names).
    pub warnings: Vec<String>,
}

impl Default for EkfConfig {
    /// robot_localization's defaults, no sensors, node name empty.
    fn default() -> Self {
        EkfConfig {
            node_name: String::new(),
            frequency: DEFAULT_FREQUENCY,
            sensor_timeout: 1.0 / DEFAULT_FREQUENCY,
            two_d_mode: false,
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_link_frame: "base_link".into(),
            world_frame: "odom".into(),
            publish_tf: true,
            predict_to_current_time: false,
            filter_kind: FilterKind::Extended,
            dynamic_process_noise_covariance: false,
            gravitational_acceleration: DEFAULT_GRAVITY,
            initial_state: None,
            process_noise_covariance: default_process_noise_covariance(),
            initial_estimate_covariance: default_initial_estimate_covariance(),
            sensors: Vec::new(),
            static_transforms: Vec::new(),
            expected_final: None,
            ignored: Vec::new(),
            warnings: Vec::new(),
        }
    }
}

const DEFAULT_FREQUENCY: f64 = 30.0;
const DEFAULT_GRAVITY: f64 = 9.80665;
const DEFAULT_QUEUE_SIZE: usize = 10;
const MATRIX_LEN: usize = STATE_SIZE * STATE_SIZE;

/// Why a parameter file could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not YAML.
    #[error("invalid yaml: {message}")]
    Yaml {
        /// The YAML parser's message.
        message: String,
    },
    /// The file has no `ros__parameters` block (it may be empty).
    #[error("the file holds no `ros__parameters` block")]
    NoParameters,
    /// A roslaunch file that could not be loaded.
    #[error(transparent)]
    Launch(#[from] crate::roslaunch::LaunchError),
    /// A roslaunch file that starts no robot_localization filter.
    #[error("the launch file starts no robot_localization filter (ekf_localization_node, ukf_localization_node, ekf_node, ukf_node){}", if .nodes.is_empty() { String::new() } else { format!("; its nodes: {}", .nodes.join(", ")) })]
    NoFilterNode {
        /// The nodes it starts (`name (pkg/executable)`).
        nodes: Vec<String>,
    },
    /// The requested node is not in the file.
    #[error("node `{node}` is not in the file (nodes: {})", .nodes.join(", "))]
    NodeNotFound {
        /// The requested node.
        node: String,
        /// The nodes in the file.
        nodes: Vec<String>,
    },
    /// No node was requested and none configures a sensor.
    #[error("no node in the file configures a sensor (nodes: {})", .nodes.join(", "))]
    NoSensorNode {
        /// The nodes in the file.
        nodes: Vec<String>,
    },
    /// No node was requested and several configure sensors, or the requested
    /// name matches several nodes.
    #[error("several nodes match: {}; choose one with `--node NAME` (in the page: import the file with the node chosen)", .nodes.join(", "))]
    AmbiguousNode {
        /// The matching nodes.
        nodes: Vec<String>,
    },
    /// A parameter has the wrong type.
    #[error("parameter `{param}`: expected {expected}, found {found}")]
    WrongType {
        /// The parameter.
        param: String,
        /// What was expected.
        expected: &'static str,
        /// What was found.
        found: String,
    },
    /// A list parameter has the wrong length.
    #[error("parameter `{param}`: expected {expected}, found {found}")]
    WrongLength {
        /// The parameter.
        param: String,
        /// What was expected, e.g. "15 booleans".
        expected: &'static str,
        /// The number of elements found.
        found: usize,
    },
    /// An element of a list parameter has the wrong type.
    #[error("parameter `{param}`: element {index}: expected {expected}, found {found}")]
    WrongElement {
        /// The parameter.
        param: String,
        /// The element's position (from 0).
        index: usize,
        /// What was expected.
        expected: &'static str,
        /// What was found.
        found: String,
    },
    /// A parameter's value is out of range.
    #[error("parameter `{param}`: {reason}")]
    InvalidValue {
        /// The parameter.
        param: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl EkfConfig {
    /// Reads robot_localization's parameters from a ROS 2 parameter file.
    ///
    /// With `node` given, its parameters are read (matched by full name, with or
    /// without a leading `/`, or else by the last name segment; wildcard blocks
    /// that match it apply too). With `node` `None`, the single node whose
    /// parameters name at least one sensor (`odomN`, `poseN`, `twistN`, `imuN`)
    /// is chosen.
    pub fn from_ros_yaml(text: &str, node: Option<&str>) -> Result<Self, ConfigError> {
        let mut root: Value = crate::yaml::from_str(text).map_err(|e| ConfigError::Yaml { message: e.to_string() })?;
        root.apply_merge().map_err(|e| ConfigError::Yaml { message: e.to_string() })?;
        let mut blocks = Vec::new();
        if let Value::Mapping(map) = untag(&root) {
            collect_blocks(map, &mut Vec::new(), &mut blocks)?;
        }
        if blocks.is_empty() {
            return Err(ConfigError::NoParameters);
        }
        let (name, params) = select_node(&blocks, node)?;
        parse_config(name, params, None)
    }

    /// The filter parameters this configuration gives.
    pub fn filter_params(&self) -> FilterParams {
        FilterParams {
            process_noise_covariance: self.process_noise_covariance,
            initial_estimate_covariance: self.initial_estimate_covariance,
            initial_state: self.initial_state.map(StateVector::from),
            two_d_mode: self.two_d_mode,
            kind: self.filter_kind,
            dynamic_process_noise_covariance: self.dynamic_process_noise_covariance,
        }
    }

    /// The sensor called `name` (e.g. `imu0`), if configured.
    pub fn sensor(&self, name: &str) -> Option<&SensorConfig> {
        self.sensors.iter().find(|s| s.name == name)
    }

    /// Runs the node in `namespace` (ROS 2's `__ns` remap): its own name
    /// kept, its namespace replaced, so its relative topics resolve there.
    pub fn set_namespace(&mut self, namespace: &str) {
        let base = self.node_name.rsplit('/').next().unwrap_or("").to_string();
        let ns = namespace.trim_matches('/');
        self.node_name = if ns.is_empty() { base } else { format!("{ns}/{base}") };
    }

    /// The node's namespace, `/` or `/a/b` (from the parameter file's node key).
    pub fn namespace(&self) -> String {
        match self.node_name.rsplit_once('/') {
            Some((ns, _)) if !ns.is_empty() => format!("/{}", ns.trim_matches('/')),
            _ => "/".into(),
        }
    }

    /// Points each sensor at the topic a recording has for it, resolving its
    /// name as ROS does: absolute names as they are; relative ones
    /// (`imu/data`) in the node's namespace, then at the root (a bag often
    /// records the root name while the file was written for a namespaced
    /// node); private ones (`~/x`) under the node. Returns, for each sensor
    /// whose topic the recording does not have, what is wrong and the
    /// closest recorded names.
    pub fn resolve_topics<'a>(&mut self, recorded: impl IntoIterator<Item = &'a str> + Clone) -> Vec<String> {
        let namespace = self.namespace();
        let node = self.node_name.rsplit('/').next().unwrap_or("").to_string();
        let mut missing = Vec::new();
        for sensor in &mut self.sensors {
            let candidates = ros_name_candidates(&sensor.topic, &namespace, &node);
            match candidates.iter().find(|c| recorded.clone().into_iter().any(|r| r == c.as_str())) {
                Some(found) => sensor.topic = found.clone(),
                None => {
                    let hint = match namespaced_elsewhere(&sensor.topic, recorded.clone()) {
                        Some((ns, found)) if !sensor.topic.starts_with('/') => format!(
                            "; recorded under namespace `{ns}` (`{found}`): run the node there \
                             (`--ns {ns}`; the profile's `ekf_node.namespace`; in the page, the filter \
                             namespace or `?ns={ns}`)"
                        ),
                        Some((_, found)) => format!(
                            "; `{found}` is recorded, but an absolute name does not move with the node's \
                             namespace: write it relative (`{}`) and give the namespace, or remap it",
                            sensor.topic.trim_start_matches('/')
                        ),
                        None => {
                            let close = closest_names(&candidates[0], recorded.clone());
                            if close.is_empty() {
                                String::new()
                            } else {
                                format!("; closest recorded: {}", close.join(", "))
                            }
                        }
                    };
                    missing.push(format!(
                        "{}: topic `{}` (resolved: {}) is not in the recording{hint}",
                        sensor.name,
                        sensor.topic,
                        candidates.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(" or "),
                    ));
                    sensor.topic = candidates[0].clone();
                }
            }
        }
        missing
    }
}

/// A recorded name that is `topic` under some namespace (`/coug1/imu/data`
/// for `imu/data` or `/imu/data`), with that namespace: the first in name
/// order, for a hint that the node runs elsewhere.
fn namespaced_elsewhere<'a>(topic: &str, recorded: impl IntoIterator<Item = &'a str>) -> Option<(String, String)> {
    let relative = topic.trim_start_matches('/');
    if relative.is_empty() || relative.starts_with('~') {
        return None;
    }
    let suffix = format!("/{relative}");
    let mut found: Vec<&str> =
        recorded.into_iter().filter(|r| r.len() > suffix.len() && r.ends_with(&suffix)).collect();
    found.sort_unstable();
    let name = found.first()?;
    Some((name[..name.len() - suffix.len()].to_string(), name.to_string()))
}

/// The filter a launch file starts (its node's executable).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Executable {
    /// `ekf_localization_node` (ROS 1), `ekf_node` (ROS 2).
    Extended,
    /// `ukf_localization_node`, `ukf_node`.
    Unscented,
}

/// Which of robot_localization's filters a parameter file is for. ROS 2
/// picks it by executable (`ekf_node` or `ukf_node`), which the file does not
/// name; rovmap reads `filter_type` (what robot_localization's listener and
/// tests use), else takes `alpha`/`kappa`/`beta` (read only by `ukf_node`) or
/// a node name containing `ukf` as the sign, and says so.
fn filter_kind(
    p: &mut Params,
    node_name: &str,
    executable: Option<Executable>,
    warnings: &mut Vec<String>,
) -> Result<FilterKind, ConfigError> {
    let filter_type = p.string("filter_type")?;
    let mut constant = |name: &str, default: f64| -> Result<(f64, bool), ConfigError> {
        let value = p.f64(name)?;
        match value {
            Some(v) if !v.is_finite() => {
                Err(ConfigError::InvalidValue { param: name.into(), reason: format!("must be finite, found {v}") })
            }
            Some(v) => Ok((v, true)),
            None => Ok((default, false)),
        }
    };
    let defaults = UnscentedParams::default();
    let (alpha, alpha_set) = constant("alpha", defaults.alpha)?;
    let (kappa, kappa_set) = constant("kappa", defaults.kappa)?;
    let (beta, beta_set) = constant("beta", defaults.beta)?;
    if alpha == 0.0 {
        return Err(ConfigError::InvalidValue { param: "alpha".into(), reason: "must not be 0".into() });
    }
    let constants_set = alpha_set || kappa_set || beta_set;
    let unscented = FilterKind::Unscented(UnscentedParams { alpha, kappa, beta });
    let base = node_name.rsplit('/').next().unwrap_or(node_name);
    match executable {
        Some(Executable::Unscented) => return Ok(unscented),
        Some(Executable::Extended) => {
            if constants_set {
                warnings.push("alpha/kappa/beta are set but the node is an EKF: they are not used".into());
            }
            return Ok(FilterKind::Extended);
        }
        None => {}
    }
    match filter_type.as_deref().map(str::to_ascii_lowercase).as_deref() {
        Some("ukf") => Ok(unscented),
        Some("ekf") => {
            if constants_set {
                warnings.push("alpha/kappa/beta are set but filter_type is ekf: they are not used".into());
            }
            Ok(FilterKind::Extended)
        }
        Some(other) => Err(ConfigError::InvalidValue {
            param: "filter_type".into(),
            reason: format!("must be `ekf` or `ukf`, found `{other}`"),
        }),
        None if constants_set => {
            warnings
                .push("no filter_type: running the unscented filter (ukf_node), since alpha/kappa/beta are set".into());
            Ok(unscented)
        }
        None if base.to_ascii_lowercase().contains("ukf") => {
            warnings.push(format!(
                "no filter_type: running the unscented filter (ukf_node), since the node is called `{base}`"
            ));
            Ok(unscented)
        }
        None => Ok(FilterKind::Extended),
    }
}

/// Why a set parameter rovmap does not use changes the result, if it does.
fn departure(key: &str, value: &Value) -> Option<&'static str> {
    let on = as_bool(untag(value)) == Some(true);
    match key {
        "use_control" => on.then_some("control inputs (cmd_vel) are not fused"),
        "smooth_lagged_data" => {
            on.then_some("a late measurement is fused at its arrival, not by rewinding the history")
        }
        _ => None,
    }
}

/// One `ros__parameters` block: the node key path and its flattened parameters.
struct Block {
    name: String,
    params: Vec<(String, Value)>,
}

impl Block {
    fn is_wildcard(&self) -> bool {
        self.name.contains('*')
    }
}

fn untag(v: &Value) -> &Value {
    let mut v = v;
    while let Value::Tagged(t) = v {
        v = &t.value;
    }
    v
}

fn key_string(k: &Value) -> String {
    match untag(k) {
        Value::String(s) => s.clone(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::Null => "null".into(),
        other => describe(other),
    }
}

fn collect_blocks(map: &Mapping, path: &mut Vec<String>, out: &mut Vec<Block>) -> Result<(), ConfigError> {
    for (k, v) in map {
        let key = key_string(k);
        if key == "ros__parameters" {
            let mut params = Vec::new();
            match untag(v) {
                Value::Mapping(m) => flatten(m, "", &mut params),
                Value::Null => {}
                other => {
                    return Err(ConfigError::WrongType {
                        param: "ros__parameters".into(),
                        expected: "a mapping of parameters",
                        found: describe(other),
                    })
                }
            }
            out.push(Block { name: join_node_path(path), params });
        } else if let Value::Mapping(m) = untag(v) {
            path.push(key);
            collect_blocks(m, path, out)?;
            path.pop();
        }
    }
    Ok(())
}

fn join_node_path(path: &[String]) -> String {
    path.iter().flat_map(|p| p.split('/')).filter(|s| !s.is_empty()).collect::<Vec<_>>().join("/")
}

fn flatten(map: &Mapping, prefix: &str, out: &mut Vec<(String, Value)>) {
    for (k, v) in map {
        let key = if prefix.is_empty() { key_string(k) } else { format!("{prefix}.{}", key_string(k)) };
        match untag(v) {
            Value::Mapping(m) => flatten(m, &key, out),
            other => out.push((key, other.clone())),
        }
    }
}

/// Matches a node name against a pattern of `/`-separated segments where `*`
/// matches one segment and `**` any number of them (a segment may also contain
/// `*` as a within-segment wildcard).
fn glob_match(pattern: &[&str], name: &[&str]) -> bool {
    match pattern.split_first() {
        None => name.is_empty(),
        Some((&"**", rest)) => (0..=name.len()).any(|skip| glob_match(rest, &name[skip..])),
        Some((p, rest)) => match name.split_first() {
            Some((n, name_rest)) => segment_match(p, n) && glob_match(rest, name_rest),
            None => false,
        },
    }
}

fn segment_match(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let mut rest = name;
    for (i, part) in parts.iter().enumerate() {
        if i == 0 {
            match rest.strip_prefix(part) {
                Some(r) => rest = r,
                None => return false,
            }
        } else if i == parts.len() - 1 {
            return rest.ends_with(part);
        } else {
            match rest.find(part) {
                Some(pos) => rest = &rest[pos + part.len()..],
                None => return false,
            }
        }
    }
    true
}

fn segments(name: &str) -> Vec<&str> {
    name.split('/').filter(|s| !s.is_empty()).collect()
}

/// An ordered parameter set where later entries override earlier ones.
#[derive(Default)]
struct Params {
    entries: Vec<(String, Value)>,
    position: HashMap<String, usize>,
    used: HashSet<String>,
}

impl Params {
    fn insert(&mut self, key: String, value: Value) {
        if let Some(&i) = self.position.get(&key) {
            self.entries[i].1 = value;
        } else {
            self.position.insert(key.clone(), self.entries.len());
            self.entries.push((key, value));
        }
    }

    /// The value of `name`, marking it used; `None` if absent or null.
    fn get(&mut self, name: &str) -> Option<Value> {
        let &i = self.position.get(name)?;
        self.used.insert(name.to_string());
        match &self.entries[i].1 {
            Value::Null => None,
            v => Some(v.clone()),
        }
    }

    fn f64(&mut self, name: &str) -> Result<Option<f64>, ConfigError> {
        match self.get(name) {
            None => Ok(None),
            Some(v) => as_f64(&v).map(Some).ok_or_else(|| ConfigError::WrongType {
                param: name.into(),
                expected: "a number",
                found: describe(&v),
            }),
        }
    }

    /// A number that must not be NaN.
    fn threshold(&mut self, name: &str) -> Result<f64, ConfigError> {
        let v = self.f64(name)?.unwrap_or(f64::MAX);
        if v.is_nan() {
            return Err(ConfigError::InvalidValue { param: name.into(), reason: "must be a number, found NaN".into() });
        }
        Ok(v)
    }

    fn bool(&mut self, name: &str, default: bool) -> Result<bool, ConfigError> {
        match self.get(name) {
            None => Ok(default),
            Some(v) => as_bool(&v).ok_or_else(|| ConfigError::WrongType {
                param: name.into(),
                expected: "a boolean",
                found: describe(&v),
            }),
        }
    }

    fn string(&mut self, name: &str) -> Result<Option<String>, ConfigError> {
        match self.get(name) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(ConfigError::WrongType { param: name.into(), expected: "a string", found: describe(&v) }),
        }
    }

    fn usize(&mut self, name: &str, default: usize) -> Result<usize, ConfigError> {
        let Some(v) = self.get(name) else {
            return Ok(default);
        };
        let wrong =
            || ConfigError::WrongType { param: name.into(), expected: "a non-negative integer", found: describe(&v) };
        let n: f64 = match &v {
            Value::Number(n) => {
                if let Some(u) = n.as_u64() {
                    return usize::try_from(u).map_err(|_| wrong());
                }
                n.as_f64().ok_or_else(wrong)?
            }
            Value::String(s) => {
                if let Ok(u) = s.trim().parse::<usize>() {
                    return Ok(u);
                }
                s.trim().parse::<f64>().map_err(|_| wrong())?
            }
            _ => return Err(wrong()),
        };
        if n.is_finite() && n >= 0.0 && n.fract() == 0.0 && n <= usize::MAX as f64 {
            Ok(n as usize)
        } else {
            Err(wrong())
        }
    }

    fn list(&mut self, name: &str, expected: &'static str) -> Result<Option<Vec<Value>>, ConfigError> {
        match self.get(name) {
            None => Ok(None),
            Some(Value::Sequence(items)) => Ok(Some(items.iter().map(|v| untag(v).clone()).collect())),
            Some(v) => Err(ConfigError::WrongType { param: name.into(), expected, found: describe(&v) }),
        }
    }

    fn f64_list(&mut self, name: &str) -> Result<Option<Vec<f64>>, ConfigError> {
        let Some(items) = self.list(name, "a list of numbers")? else {
            return Ok(None);
        };
        items
            .iter()
            .enumerate()
            .map(|(index, v)| {
                let x = as_f64(v).ok_or_else(|| ConfigError::WrongElement {
                    param: name.into(),
                    index,
                    expected: "a number",
                    found: describe(v),
                })?;
                if x.is_finite() {
                    Ok(x)
                } else {
                    Err(ConfigError::WrongElement {
                        param: name.into(),
                        index,
                        expected: "a finite number",
                        found: describe(v),
                    })
                }
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    fn update_vector(&mut self, name: &str) -> Result<[bool; STATE_SIZE], ConfigError> {
        let Some(items) = self.list(name, "a list of 15 booleans")? else {
            return Ok([false; STATE_SIZE]);
        };
        if items.len() != STATE_SIZE {
            return Err(ConfigError::WrongLength { param: name.into(), expected: "15 booleans", found: items.len() });
        }
        let mut out = [false; STATE_SIZE];
        for (index, v) in items.iter().enumerate() {
            out[index] = as_bool(v).ok_or_else(|| ConfigError::WrongElement {
                param: name.into(),
                index,
                expected: "a boolean",
                found: describe(v),
            })?;
        }
        Ok(out)
    }

    fn matrix(&mut self, name: &str, default: StateMatrix) -> Result<StateMatrix, ConfigError> {
        let Some(values) = self.f64_list(name)? else {
            return Ok(default);
        };
        match values.len() {
            MATRIX_LEN => Ok(StateMatrix::from_row_slice(&values)),
            STATE_SIZE => Ok(StateMatrix::from_diagonal(&StateVector::from_column_slice(&values))),
            n => Err(ConfigError::WrongLength {
                param: name.into(),
                expected: "225 numbers (or 15 for the diagonal)",
                found: n,
            }),
        }
    }
}

fn as_f64(v: &Value) -> Option<f64> {
    match untag(v) {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => {
            let t = s.trim();
            match t {
                ".inf" | ".Inf" | ".INF" | "+.inf" | "+.Inf" | "+.INF" => Some(f64::INFINITY),
                "-.inf" | "-.Inf" | "-.INF" => Some(f64::NEG_INFINITY),
                ".nan" | ".NaN" | ".NAN" => Some(f64::NAN),
                _ => t.parse::<f64>().ok(),
            }
        }
        _ => None,
    }
}

fn as_bool(v: &Value) -> Option<bool> {
    match untag(v) {
        Value::Bool(b) => Some(*b),
        Value::String(s) => match s.trim().to_ascii_lowercase().as_str() {
            "true" | "yes" | "on" | "y" => Some(true),
            "false" | "no" | "off" | "n" => Some(false),
            _ => None,
        },
        _ => None,
    }
}

fn describe(v: &Value) -> String {
    match untag(v) {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("the boolean {b}"),
        Value::Number(n) => format!("the number {n}"),
        Value::String(s) => {
            let shown: String = s.chars().take(40).collect();
            let ellipsis = if s.chars().count() > 40 { "…" } else { "" };
            format!("the string \"{shown}{ellipsis}\"")
        }
        Value::Sequence(items) => format!("a list of {} elements", items.len()),
        Value::Mapping(_) => "a mapping".into(),
        Value::Tagged(_) => "a tagged value".into(),
    }
}

/// Splits a sensor parameter name (`odom0`, `imu12`) into kind and index; the
/// index must be written as robot_localization writes it (no leading zeros).
fn parse_sensor_key(key: &str) -> Option<(SensorKind, usize)> {
    SensorKind::ALL.iter().find_map(|&kind| {
        let digits = key.strip_prefix(kind.prefix())?;
        let canonical = !digits.is_empty()
            && digits.bytes().all(|b| b.is_ascii_digit())
            && (digits == "0" || !digits.starts_with('0'));
        if canonical {
            digits.parse::<usize>().ok().map(|i| (kind, i))
        } else {
            None
        }
    })
}

fn names_sensor(params: &[(String, Value)]) -> bool {
    params.iter().any(|(k, v)| !matches!(v, Value::Null) && parse_sensor_key(k).is_some())
}

/// Picks the node and merges the blocks that apply to it, in file order.
fn select_node<'a>(blocks: &'a [Block], node: Option<&str>) -> Result<(String, Params), ConfigError> {
    let concrete: Vec<&'a Block> = blocks.iter().filter(|b| !b.is_wildcard()).collect();
    let all_names = || {
        let mut names: Vec<String> = Vec::new();
        for b in blocks {
            if !names.contains(&b.name) {
                names.push(b.name.clone());
            }
        }
        names
    };
    let merged_for = |name: &str| -> Params {
        let segs = segments(name);
        let mut params = Params::default();
        for b in blocks {
            let applies = if b.is_wildcard() { glob_match(&segments(&b.name), &segs) } else { b.name == name };
            if applies {
                for (k, v) in &b.params {
                    params.insert(k.clone(), v.clone());
                }
            }
        }
        params
    };
    let unique_names = |list: Vec<&Block>| {
        let mut names: Vec<String> = Vec::new();
        for b in list {
            if !names.contains(&b.name) {
                names.push(b.name.clone());
            }
        }
        names
    };

    if let Some(wanted) = node {
        let wanted_name = join_node_path(&[wanted.to_string()]);
        let exact: Vec<&Block> = concrete.iter().copied().filter(|b| b.name == wanted_name).collect();
        let matches = if exact.is_empty() {
            let base = wanted_name.rsplit('/').next().unwrap_or("");
            unique_names(concrete.iter().copied().filter(|b| b.name.rsplit('/').next() == Some(base)).collect())
        } else {
            vec![wanted_name.clone()]
        };
        return match matches.len() {
            1 => {
                let name = matches[0].clone();
                let params = merged_for(&name);
                Ok((name, params))
            }
            0 => {
                let wildcard_applies =
                    blocks.iter().any(|b| b.is_wildcard() && glob_match(&segments(&b.name), &segments(&wanted_name)));
                if wildcard_applies {
                    let params = merged_for(&wanted_name);
                    Ok((wanted_name, params))
                } else {
                    Err(ConfigError::NodeNotFound { node: wanted.to_string(), nodes: all_names() })
                }
            }
            _ => Err(ConfigError::AmbiguousNode { nodes: matches }),
        };
    }

    let concrete_names = unique_names(concrete);
    let with_sensors: Vec<String> =
        concrete_names.iter().filter(|n| names_sensor(&merged_for(n).entries)).cloned().collect();
    match with_sensors.len() {
        1 => {
            let name = with_sensors[0].clone();
            let params = merged_for(&name);
            Ok((name, params))
        }
        0 => {
            // Only wildcard blocks may configure sensors: take the single one.
            let wild: Vec<String> =
                unique_names(blocks.iter().filter(|b| b.is_wildcard() && names_sensor(&b.params)).collect());
            match wild.len() {
                0 => Err(ConfigError::NoSensorNode { nodes: all_names() }),
                1 => {
                    let name = wild[0].clone();
                    let mut params = Params::default();
                    for b in blocks.iter().filter(|b| b.name == name) {
                        for (k, v) in &b.params {
                            params.insert(k.clone(), v.clone());
                        }
                    }
                    Ok((name, params))
                }
                _ => Err(ConfigError::AmbiguousNode { nodes: wild }),
            }
        }
        _ => Err(ConfigError::AmbiguousNode { nodes: with_sensors }),
    }
}

/// robot_localization's parameters of one node; `executable`: the filter
/// the file starts it as (a launch file's `ukf_localization_node`), if it says.
fn parse_config(node_name: String, mut p: Params, executable: Option<Executable>) -> Result<EkfConfig, ConfigError> {
    let mut warnings = Vec::new();

    let frequency = p.f64("frequency")?.unwrap_or(DEFAULT_FREQUENCY);
    if !(frequency.is_finite() && frequency > 0.0) {
        return Err(ConfigError::InvalidValue {
            param: "frequency".into(),
            reason: format!("must be a positive finite number, found {frequency}"),
        });
    }
    let sensor_timeout = p.f64("sensor_timeout")?.unwrap_or(1.0 / frequency);
    if sensor_timeout.is_nan() || sensor_timeout < 0.0 {
        return Err(ConfigError::InvalidValue {
            param: "sensor_timeout".into(),
            reason: format!("must be a non-negative number, found {sensor_timeout}"),
        });
    }
    let two_d_mode = p.bool("two_d_mode", false)?;
    let map_frame = p.string("map_frame")?.unwrap_or_else(|| "map".into());
    let odom_frame = p.string("odom_frame")?.unwrap_or_else(|| "odom".into());
    let base_link_frame = p.string("base_link_frame")?.unwrap_or_else(|| "base_link".into());
    let world_frame = p.string("world_frame")?.unwrap_or_else(|| odom_frame.clone());
    if map_frame == odom_frame || odom_frame == base_link_frame || map_frame == base_link_frame {
        warnings.push(
            "map_frame, odom_frame and base_link_frame must be unique; robot_localization \
             reports an invalid frame configuration"
                .to_string(),
        );
    }
    if world_frame != map_frame && world_frame != odom_frame {
        warnings.push(format!(
            "world_frame `{world_frame}` is neither map_frame `{map_frame}` nor odom_frame \
             `{odom_frame}`"
        ));
    }
    let publish_tf = p.bool("publish_tf", true)?;
    let predict_to_current_time = p.bool("predict_to_current_time", false)?;
    let dynamic_process_noise_covariance = p.bool("dynamic_process_noise_covariance", false)?;
    let filter_kind = filter_kind(&mut p, &node_name, executable, &mut warnings)?;
    let gravitational_acceleration = p.f64("gravitational_acceleration")?.unwrap_or(DEFAULT_GRAVITY);
    if !gravitational_acceleration.is_finite() {
        return Err(ConfigError::InvalidValue {
            param: "gravitational_acceleration".into(),
            reason: format!("must be finite, found {gravitational_acceleration}"),
        });
    }
    let initial_state = match p.f64_list("initial_state")? {
        None => None,
        Some(values) => {
            let array: [f64; STATE_SIZE] = values.as_slice().try_into().map_err(|_| ConfigError::WrongLength {
                param: "initial_state".into(),
                expected: "15 numbers",
                found: values.len(),
            })?;
            Some(array)
        }
    };
    let process_noise_covariance = p.matrix("process_noise_covariance", default_process_noise_covariance())?;
    let initial_estimate_covariance = p.matrix("initial_estimate_covariance", default_initial_estimate_covariance())?;

    // Sensors, with any index.
    let mut keys: Vec<(SensorKind, usize, String)> =
        p.entries.iter().filter_map(|(k, _)| parse_sensor_key(k).map(|(kind, i)| (kind, i, k.clone()))).collect();
    keys.sort();
    let mut sensors = Vec::with_capacity(keys.len());
    for (kind, index, name) in keys {
        let topic = match p.get(&name) {
            Some(Value::String(s)) => s,
            None => continue, // `odom0:` with no value: robot_localization sees no sensor
            Some(v) => {
                return Err(ConfigError::WrongType {
                    param: name,
                    expected: "a topic name (string)",
                    found: describe(&v),
                })
            }
        };
        let param = |suffix: &str| format!("{name}_{suffix}");
        let update = p.update_vector(&param("config"))?;
        let queue_size = p.usize(&param("queue_size"), DEFAULT_QUEUE_SIZE)?;
        let nodelay = p.bool(&param("nodelay"), false)?;
        let mut s = SensorConfig {
            kind,
            name: name.clone(),
            index,
            topic,
            update,
            differential: false,
            relative: false,
            pose_use_child_frame: false,
            remove_gravitational_acceleration: false,
            pose_rejection_threshold: f64::MAX,
            twist_rejection_threshold: f64::MAX,
            linear_acceleration_rejection_threshold: f64::MAX,
            queue_size,
            nodelay,
        };
        match kind {
            SensorKind::Odom => {
                s.differential = p.bool(&param("differential"), false)?;
                s.relative = p.bool(&param("relative"), false)?;
                s.pose_use_child_frame = p.bool(&param("pose_use_child_frame"), false)?;
                s.pose_rejection_threshold = p.threshold(&param("pose_rejection_threshold"))?;
                s.twist_rejection_threshold = p.threshold(&param("twist_rejection_threshold"))?;
            }
            SensorKind::Pose => {
                s.differential = p.bool(&param("differential"), false)?;
                s.relative = p.bool(&param("relative"), false)?;
                s.pose_rejection_threshold = p.threshold(&param("rejection_threshold"))?;
            }
            SensorKind::Twist => {
                s.twist_rejection_threshold = p.threshold(&param("rejection_threshold"))?;
            }
            SensorKind::Imu => {
                s.differential = p.bool(&param("differential"), false)?;
                s.relative = p.bool(&param("relative"), false)?;
                s.pose_rejection_threshold = p.threshold(&param("pose_rejection_threshold"))?;
                s.twist_rejection_threshold = p.threshold(&param("twist_rejection_threshold"))?;
                s.linear_acceleration_rejection_threshold =
                    p.threshold(&param("linear_acceleration_rejection_threshold"))?;
                s.remove_gravitational_acceleration = p.bool(&param("remove_gravitational_acceleration"), false)?;
            }
        }
        if s.differential && s.relative {
            warnings.push(format!(
                "both {name}_differential and {name}_relative are true; using differential mode, \
                 as robot_localization does"
            ));
            s.relative = false;
        }
        if !s.fuses_anything() {
            warnings
                .push(format!("{name} ({}) is listed as an input, but all its update variables are false", s.topic));
        }
        sensors.push(s);
    }
    for kind in SensorKind::ALL {
        let indices: Vec<usize> = sensors.iter().filter(|s| s.kind == kind).map(|s| s.index).collect();
        for (expected, &found) in indices.iter().enumerate() {
            if expected != found {
                warnings.push(format!(
                    "{p}{found} is configured but {p}{expected} is not; robot_localization stops \
                     at the first missing index and would ignore {p}{found}",
                    p = kind.prefix()
                ));
                break;
            }
        }
    }

    let mut ignored: Vec<String> =
        p.entries.iter().filter(|(k, _)| !p.used.contains(k)).map(|(k, _)| k.clone()).collect();
    // Unused parameters that change robot_localization's output, when set:
    // said as departures, apart from the harmless unused ones.
    for (key, value) in &p.entries {
        let Some(why) = departure(key, value) else { continue };
        ignored.retain(|k| k != key);
        warnings.push(format!("departure from robot_localization: `{key}` is set but {why}"));
    }

    Ok(EkfConfig {
        node_name,
        frequency,
        sensor_timeout,
        two_d_mode,
        map_frame,
        odom_frame,
        base_link_frame,
        world_frame,
        publish_tf,
        predict_to_current_time,
        filter_kind,
        dynamic_process_noise_covariance,
        gravitational_acceleration,
        initial_state,
        process_noise_covariance,
        initial_estimate_covariance,
        sensors,
        static_transforms: Vec::new(),
        expected_final: None,
        ignored,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_resolve_as_ros_resolves_them_and_missing_ones_name_the_closest() {
        let yaml = "/robot/ekf_node:\n  ros__parameters:\n    odom0: dvl/odometry\n    imu0: imu/data\n    twist0: ~/twist\n    pose0: /gps/pose\n";
        let mut c = EkfConfig::from_ros_yaml(yaml, None).expect("config");
        assert_eq!(c.namespace(), "/robot");
        let recorded = ["/robot/dvl/odometry", "/imu/data", "/robot/ekf_node/twist", "/gps/pos"];
        let missing = c.resolve_topics(recorded);
        let topic = |name: &str| c.sensor(name).expect(name).topic.clone();
        // In the namespace first; at the root when only that was recorded; private under the node.
        assert_eq!(topic("odom0"), "/robot/dvl/odometry");
        assert_eq!(topic("imu0"), "/imu/data");
        assert_eq!(topic("twist0"), "/robot/ekf_node/twist");
        assert_eq!(missing.len(), 1, "{missing:?}");
        assert!(
            missing[0].starts_with("pose0: topic `/gps/pose`") && missing[0].contains("closest recorded: `/gps/pos`"),
            "{}",
            missing[0]
        );
        // A node at the root: relative names are root names.
        let mut root =
            EkfConfig::from_ros_yaml("ekf:\n  ros__parameters:\n    imu0: imu/data\n", None).expect("config");
        assert_eq!(root.namespace(), "/");
        assert!(root.resolve_topics(["/imu/data"]).is_empty());
        assert_eq!(root.sensor("imu0").unwrap().topic, "/imu/data");
    }

    #[test]
    fn one_configuration_serves_two_robots_by_namespace_and_a_missing_one_says_where_its_topics_are() {
        let yaml =
            "ekf_filter_node:\n  ros__parameters:\n    odom0: odometry/dvl\n    imu0: imu/data\n    pose0: /gps/pose\n";
        let recorded =
            ["/coug1/odometry/dvl", "/coug1/imu/data", "/coug2/odometry/dvl", "/coug2/imu/data", "/coug2/gps/pose"];
        let read = |namespace: Option<&str>| {
            let node = FilterNode { namespace: namespace.map(str::to_string), ..FilterNode::default() };
            EkfConfig::from_text(yaml, "ekf.yaml", &node, &mut |_| None).expect("config")
        };
        for ns in ["/coug1", "coug2"] {
            let mut c = read(Some(ns));
            let missing = c.resolve_topics(recorded);
            let ns = format!("/{}", ns.trim_start_matches('/'));
            assert_eq!(c.namespace(), ns);
            assert_eq!(c.sensor("odom0").unwrap().topic, format!("{ns}/odometry/dvl"));
            assert_eq!(c.sensor("imu0").unwrap().topic, format!("{ns}/imu/data"));
            // An absolute name stays where it is, wherever the node runs.
            assert_eq!(missing.len(), 1, "{missing:?}");
            assert!(
                missing[0].contains("`/coug2/gps/pose` is recorded, but an absolute name does not move"),
                "{missing:?}"
            );
        }
        // Without the namespace: each relative input says where it was recorded.
        let missing = read(None).resolve_topics(recorded);
        assert_eq!(missing.len(), 3, "{missing:?}");
        assert!(
            missing[0].starts_with("odom0: topic `odometry/dvl`")
                && missing[0].contains(
                    "recorded under namespace `/coug1` (`/coug1/odometry/dvl`): run the node there (`--ns /coug1`"
                ),
            "{}",
            missing[0]
        );
        // A launch file runs whole in the namespace: its node, its remaps.
        let launch = "<launch><node pkg='robot_localization' type='ekf_localization_node' name='ekf'>\n\
            <param name='odom0' value='odometry/dvl'/><rosparam param='odom0_config'>[true, true, false, false, false, false, false, false, false, false, false, false, false, false, false]</rosparam>\n\
            <param name='imu0' value='imu'/><remap from='imu' to='imu/data'/>\n\
            <rosparam param='imu0_config'>[false, false, false, true, true, true, false, false, false, false, false, false, false, false, false]</rosparam>\n\
            </node></launch>";
        let node = FilterNode { namespace: Some("/coug2".into()), ..FilterNode::named("ekf") };
        let mut c = EkfConfig::from_text(launch, "ekf.launch", &node, &mut |_| None).expect("launch");
        assert_eq!(c.node_name, "coug2/ekf");
        assert!(c.resolve_topics(recorded).is_empty());
        assert_eq!(c.sensor("imu0").unwrap().topic, "/coug2/imu/data");
        assert_eq!(c.sensor("odom0").unwrap().topic, "/coug2/odometry/dvl");
    }

    #[test]
    fn a_launch_files_arguments_are_taken_from_the_command_line_and_unused_ones_said_for_yaml() {
        let launch = "<launch><arg name='imu' default='/imu/raw'/>\n\
            <node pkg='robot_localization' type='ekf_localization_node' name='ekf'>\n\
            <param name='imu0' value='$(arg imu)'/>\n\
            <rosparam param='imu0_config'>[false, false, false, true, true, true, false, false, false, false, false, false, false, false, false]</rosparam>\n\
            </node></launch>";
        let default = EkfConfig::from_text(launch, "ekf.launch", &FilterNode::default(), &mut |_| None).unwrap();
        assert_eq!(default.sensor("imu0").unwrap().topic, "/imu/raw");
        let node =
            FilterNode { launch_args: [("imu".to_string(), "/imu/data".to_string())].into(), ..FilterNode::default() };
        let given = EkfConfig::from_text(launch, "ekf.launch", &node, &mut |_| None).unwrap();
        assert_eq!(given.sensor("imu0").unwrap().topic, "/imu/data");
        let yaml =
            EkfConfig::from_text("ekf:\n  ros__parameters:\n    imu0: /imu\n", "e.yaml", &node, &mut |_| None).unwrap();
        assert!(yaml.warnings.iter().any(|w| w.contains("launch arguments imu not used")), "{:?}", yaml.warnings);
    }

    #[test]
    fn parameters_that_change_the_result_are_said_apart_from_harmless_unused_ones() {
        let yaml = "ekf:\n  ros__parameters:\n    imu0: /imu\n    smooth_lagged_data: true\n    use_control: true\n    debug: true\n    predict_to_current_time: true\n";
        let c = EkfConfig::from_ros_yaml(yaml, None).expect("config");
        let departures: Vec<&String> = c.warnings.iter().filter(|w| w.starts_with("departure")).collect();
        assert_eq!(departures.len(), 2, "{:?}", c.warnings);
        assert!(departures[0].contains("`smooth_lagged_data`"), "{}", departures[0]);
        assert!(departures[1].contains("`use_control`") && departures[1].contains("not fused"), "{}", departures[1]);
        assert!(c.ignored.iter().any(|k| k == "debug"), "{:?}", c.ignored);
        assert!(!c.ignored.iter().any(|k| k == "use_control" || k == "predict_to_current_time"), "{:?}", c.ignored);
        assert!(c.predict_to_current_time);
    }

    #[test]
    fn the_filter_is_the_one_the_file_is_for() {
        let kind = |yaml: &str| EkfConfig::from_ros_yaml(yaml, None).map(|c| (c.filter_kind, c.warnings));
        let body = "\n  ros__parameters:\n    imu0: /imu\n    imu0_config: [false, false, false, true, true, true, false, false, false, false, false, false, false, false, false]\n";
        assert_eq!(kind(&format!("ekf_se:{body}")).unwrap().0, FilterKind::Extended);
        let (ukf, warnings) = kind(&format!("ekf_se:{body}    filter_type: ukf\n    alpha: 0.01\n")).unwrap();
        assert_eq!(ukf, FilterKind::Unscented(UnscentedParams { alpha: 0.01, kappa: 0.0, beta: 2.0 }));
        assert!(warnings.is_empty(), "{warnings:?}");
        // ukf_node's own parameters, or its name, without filter_type: said.
        let (ukf, warnings) = kind(&format!("ekf_se:{body}    kappa: 1.0\n")).unwrap();
        assert_eq!(ukf, FilterKind::Unscented(UnscentedParams { alpha: 0.001, kappa: 1.0, beta: 2.0 }));
        assert!(warnings[0].contains("alpha/kappa/beta"), "{warnings:?}");
        let (ukf, warnings) = kind(&format!("/robot/ukf_localization:{body}")).unwrap();
        assert_eq!(ukf, FilterKind::Unscented(UnscentedParams::default()));
        assert!(warnings[0].contains("`ukf_localization`"), "{warnings:?}");
        let (ekf, warnings) = kind(&format!("ukf_se:{body}    filter_type: ekf\n    beta: 1.0\n")).unwrap();
        assert_eq!(ekf, FilterKind::Extended);
        assert!(warnings[0].contains("not used"), "{warnings:?}");
        let wrong = kind(&format!("ekf_se:{body}    filter_type: pf\n")).unwrap_err();
        assert!(wrong.to_string().contains("filter_type"), "{wrong}");
        assert!(kind(&format!("ekf_se:{body}    alpha: 0.0\n")).unwrap_err().to_string().contains("alpha"));
    }
    use crate::ekf::filter::index::*;

    const HUSKY: &str = include_str!("../../../../../fixtures/robot_localization/husky_bag1_ekf.yaml");

    fn cfg(text: &str) -> Result<EkfConfig, ConfigError> {
        EkfConfig::from_ros_yaml(text, None)
    }

    fn flags(on: &[usize]) -> [bool; STATE_SIZE] {
        let mut f = [false; STATE_SIZE];
        for &i in on {
            f[i] = true;
        }
        f
    }

    fn list(values: impl IntoIterator<Item = String>) -> String {
        format!("[{}]", values.into_iter().collect::<Vec<_>>().join(", "))
    }

    #[test]
    fn parses_the_husky_bag1_file() {
        let c = cfg(HUSKY).unwrap();
        assert_eq!(c.node_name, "test_ekf_localization_node_bag1_ekf");
        assert_eq!(c.frequency, 30.0);
        assert_eq!(c.sensor_timeout, 0.1);
        assert!(!c.two_d_mode);
        assert_eq!(c.map_frame, "map");
        assert_eq!(c.odom_frame, "odom");
        assert_eq!(c.base_link_frame, "base_link");
        assert_eq!(c.world_frame, "odom");
        assert!(c.publish_tf);
        assert!(!c.predict_to_current_time);
        assert_eq!(c.gravitational_acceleration, 9.80665);
        assert_eq!(c.initial_state, None);
        assert_eq!(c.sensors.len(), 2);

        let odom = c.sensor("odom0").unwrap();
        assert_eq!(odom.kind, SensorKind::Odom);
        assert_eq!(odom.topic, "/husky_velocity_controller/odom");
        assert_eq!(odom.update, flags(&[VX, VY, VZ]));
        assert!(!odom.differential && !odom.relative);
        assert_eq!(odom.queue_size, 10);
        assert_eq!(odom.pose_rejection_threshold, f64::MAX);
        assert_eq!(odom.twist_rejection_threshold, f64::MAX);

        let imu = c.sensor("imu0").unwrap();
        assert_eq!(imu.kind, SensorKind::Imu);
        assert_eq!(imu.topic, "/imu/data");
        assert_eq!(imu.update, flags(&[ROLL, PITCH, YAW, VROLL, VPITCH, AX, AY, AZ]));
        assert!(imu.remove_gravitational_acceleration);
        assert_eq!(imu.linear_acceleration_rejection_threshold, f64::MAX);
        assert_eq!(c.sensors[0].name, "odom0");
        assert_eq!(c.sensors[1].name, "imu0");

        let q = [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015];
        for (i, &qi) in q.iter().enumerate() {
            for j in 0..STATE_SIZE {
                let expected_q = if i == j { qi } else { 0.0 };
                assert_eq!(c.process_noise_covariance[(i, j)], expected_q);
                let expected_p = if i == j { 1e-9 } else { 0.0 };
                assert_eq!(c.initial_estimate_covariance[(i, j)], expected_p);
            }
        }
        assert_eq!(c.process_noise_covariance, default_process_noise_covariance());

        for name in ["use_sim_time", "clear_params", "print_diagnostics"] {
            assert!(c.ignored.iter().any(|k| k == name), "{name} not in {:?}", c.ignored);
        }
        assert_eq!(c.filter_kind, FilterKind::Extended);
        for name in ["frequency", "odom0", "imu0_config", "odom0_queue_size", "filter_type"] {
            assert!(!c.ignored.iter().any(|k| k == name), "{name} ignored");
        }
        assert!(c.warnings.is_empty(), "{:?}", c.warnings);

        let fp = c.filter_params();
        assert_eq!(fp.process_noise_covariance, c.process_noise_covariance);
        assert_eq!(fp.initial_estimate_covariance, c.initial_estimate_covariance);
        assert_eq!(fp.initial_state, None);
        assert!(!fp.two_d_mode);
    }

    #[test]
    fn the_husky_file_nodes_can_be_named() {
        let c = EkfConfig::from_ros_yaml(HUSKY, Some("/test_ekf_localization_node_bag1_ekf")).unwrap();
        assert_eq!(c.sensors.len(), 2);
        // The second node has no sensors, but may be read when asked for.
        let c = EkfConfig::from_ros_yaml(HUSKY, Some("test_ekf_localization_node_bag1_pose")).unwrap();
        assert!(c.sensors.is_empty());
        assert!(c.ignored.iter().any(|k| k == "final_x"));
        let err = EkfConfig::from_ros_yaml(HUSKY, Some("ekf_filter_node")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "node `ekf_filter_node` is not in the file (nodes: \
             test_ekf_localization_node_bag1_ekf, test_ekf_localization_node_bag1_pose)"
        );
    }

    #[test]
    fn string_and_integer_numbers_are_accepted() {
        let diag = list((0..STATE_SIZE).map(|_| "\"1e-9\"".to_string()));
        let text = format!(
            "ekf:\n  ros__parameters:\n    frequency: 50\n    sensor_timeout: \"0.5\"\n    \
             odom0: /odom\n    odom0_queue_size: \"4\"\n    odom0_pose_rejection_threshold: 3\n    \
             two_d_mode: \"yes\"\n    initial_estimate_covariance: {diag}\n    \
             initial_state: {}\n",
            list((0..STATE_SIZE).map(|i| format!("{i}")))
        );
        let c = cfg(&text).unwrap();
        assert_eq!(c.frequency, 50.0);
        assert_eq!(c.sensor_timeout, 0.5);
        assert!(c.two_d_mode);
        assert_eq!(c.sensors[0].queue_size, 4);
        assert_eq!(c.sensors[0].pose_rejection_threshold, 3.0);
        assert_eq!(c.initial_estimate_covariance, StateMatrix::identity() * 1e-9);
        assert_eq!(c.initial_state.unwrap()[14], 14.0);
        assert_eq!(c.filter_params().initial_state.unwrap()[3], 3.0);
        assert!(c.filter_params().two_d_mode);
    }

    #[test]
    fn defaults_follow_robot_localization() {
        let c = cfg("ekf:\n  ros__parameters:\n    frequency: 20.0\n    odom_frame: o2\n    \
                     odom0: /odom\n")
        .unwrap();
        assert_eq!(c.sensor_timeout, 1.0 / 20.0);
        assert_eq!(c.world_frame, "o2");
        assert_eq!(c.gravitational_acceleration, 9.80665);
        assert_eq!(c.process_noise_covariance, default_process_noise_covariance());
        assert_eq!(c.initial_estimate_covariance, StateMatrix::identity() * 1e-9);
        let s = &c.sensors[0];
        assert_eq!(s.update, [false; STATE_SIZE]);
        assert_eq!(s.queue_size, 10);
        assert!(!s.nodelay && !s.differential && !s.relative);
        assert!(c.warnings.iter().any(|w| w.contains("all its update variables are false")));
        let d = cfg("ekf:\n  ros__parameters:\n    imu0: /imu\n").unwrap();
        assert_eq!(d.frequency, 30.0);
        assert_eq!(d.sensor_timeout, 1.0 / 30.0);
        assert_eq!(
            EkfConfig {
                node_name: d.node_name.clone(),
                sensors: d.sensors.clone(),
                warnings: d.warnings.clone(),
                ..EkfConfig::default()
            },
            d
        );
    }

    #[test]
    fn node_keys_may_be_wildcards_namespaced_or_nested() {
        let c = cfg("/**:\n  ros__parameters:\n    frequency: 10.0\n    twist0: /cmd\n").unwrap();
        assert_eq!(c.node_name, "**");
        assert_eq!(c.frequency, 10.0);
        assert_eq!(c.sensors[0].kind, SensorKind::Twist);

        let c = cfg("/robot/ekf_filter_node:\n  ros__parameters:\n    pose0: /p\n").unwrap();
        assert_eq!(c.node_name, "robot/ekf_filter_node");
        let c = EkfConfig::from_ros_yaml(
            "/robot/ekf_filter_node:\n  ros__parameters:\n    pose0: /p\n",
            Some("ekf_filter_node"),
        )
        .unwrap();
        assert_eq!(c.node_name, "robot/ekf_filter_node");

        let c = cfg("robot:\n  ekf:\n    ros__parameters:\n      imu0: /imu\n").unwrap();
        assert_eq!(c.node_name, "robot/ekf");

        // A wildcard block applies under a named node; the named block overrides it.
        let text = "/**:\n  ros__parameters:\n    frequency: 10.0\n    two_d_mode: true\n\
                    ekf:\n  ros__parameters:\n    frequency: 40.0\n    odom0: /odom\n";
        let c = cfg(text).unwrap();
        assert_eq!(c.node_name, "ekf");
        assert_eq!(c.frequency, 40.0);
        assert!(c.two_d_mode);
        // A node only a wildcard matches.
        let c = EkfConfig::from_ros_yaml(text, Some("other")).unwrap();
        assert_eq!(c.node_name, "other");
        assert_eq!(c.frequency, 10.0);
        assert!(c.sensors.is_empty());
        // Pattern with a name.
        let text = "/**/ekf:\n  ros__parameters:\n    odom0: /odom\n\
                    /ns/ekf:\n  ros__parameters:\n    frequency: 5.0\n";
        let c = cfg(text).unwrap();
        assert_eq!(c.node_name, "ns/ekf");
        assert_eq!(c.frequency, 5.0);
        assert_eq!(c.sensors.len(), 1);
    }

    #[test]
    fn sensors_with_any_index_and_per_kind_parameters() {
        let text = "ekf:\n  ros__parameters:\n    odom2: /o2\n    odom0: /o0\n    imu0: /imu\n\
                    \x20   pose0: /pose\n    twist0: /twist\n    odom01: /not_a_sensor\n\
                    \x20   pose0_rejection_threshold: 2.0\n    twist0_rejection_threshold: 3.0\n\
                    \x20   imu0_pose_rejection_threshold: 4.0\n    imu0_twist_rejection_threshold: 5.0\n\
                    \x20   imu0_linear_acceleration_rejection_threshold: 6.0\n\
                    \x20   odom0_differential: true\n    odom0_relative: true\n\
                    \x20   odom2_pose_use_child_frame: true\n    odom2_nodelay: true\n\
                    \x20   twist0_differential: true\n";
        let c = cfg(text).unwrap();
        let names: Vec<&str> = c.sensors.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["odom0", "odom2", "pose0", "twist0", "imu0"]);
        assert_eq!(c.sensor("pose0").unwrap().pose_rejection_threshold, 2.0);
        assert_eq!(c.sensor("twist0").unwrap().twist_rejection_threshold, 3.0);
        let imu = c.sensor("imu0").unwrap();
        assert_eq!(
            (imu.pose_rejection_threshold, imu.twist_rejection_threshold, imu.linear_acceleration_rejection_threshold),
            (4.0, 5.0, 6.0)
        );
        let odom0 = c.sensor("odom0").unwrap();
        assert!(odom0.differential && !odom0.relative);
        let odom2 = c.sensor("odom2").unwrap();
        assert!(odom2.pose_use_child_frame && odom2.nodelay && odom2.index == 2);
        assert!(c.warnings.iter().any(|w| w.contains("odom2 is configured but odom1")));
        assert!(c.warnings.iter().any(|w| w.contains("using differential mode")));
        // twist sensors have no differential mode in robot_localization.
        assert!(c.ignored.iter().any(|k| k == "twist0_differential"));
        assert!(c.ignored.iter().any(|k| k == "odom01"));
    }

    #[test]
    fn wrong_config_length_is_an_error() {
        let text = format!(
            "ekf:\n  ros__parameters:\n    odom0: /odom\n    odom0_config: {}\n",
            list((0..14).map(|_| "false".to_string()))
        );
        let err = cfg(&text).unwrap_err();
        assert_eq!(err, ConfigError::WrongLength { param: "odom0_config".into(), expected: "15 booleans", found: 14 });
        assert_eq!(err.to_string(), "parameter `odom0_config`: expected 15 booleans, found 14");
        let text = format!(
            "ekf:\n  ros__parameters:\n    odom0: /odom\n    odom0_config: {}\n",
            list((0..15).map(|i| if i == 3 { "3".into() } else { "true".to_string() }))
        );
        assert_eq!(
            cfg(&text).unwrap_err().to_string(),
            "parameter `odom0_config`: element 3: expected a boolean, found the number 3"
        );
        let err = cfg("ekf:\n  ros__parameters:\n    odom0: /odom\n    odom0_config: true\n").unwrap_err();
        assert!(matches!(err, ConfigError::WrongType { ref param, .. } if param == "odom0_config"));
    }

    #[test]
    fn wrong_matrix_length_is_an_error() {
        let text = format!(
            "ekf:\n  ros__parameters:\n    odom0: /odom\n    process_noise_covariance: {}\n",
            list((0..224).map(|_| "0.0".to_string()))
        );
        assert_eq!(
            cfg(&text).unwrap_err().to_string(),
            "parameter `process_noise_covariance`: expected 225 numbers (or 15 for the \
             diagonal), found 224"
        );
        // 15 numbers are the diagonal, as robot_localization reads them.
        let text = format!(
            "ekf:\n  ros__parameters:\n    odom0: /odom\n    initial_estimate_covariance: {}\n",
            list((0..15).map(|i| format!("{}", i + 1)))
        );
        let c = cfg(&text).unwrap();
        assert_eq!(c.initial_estimate_covariance[(14, 14)], 15.0);
        assert_eq!(c.initial_estimate_covariance[(0, 1)], 0.0);
        // Row-major.
        let text = format!(
            "ekf:\n  ros__parameters:\n    odom0: /odom\n    process_noise_covariance: {}\n",
            list((0..225).map(|i| format!("{i}")))
        );
        let c = cfg(&text).unwrap();
        assert_eq!(c.process_noise_covariance[(0, 1)], 1.0);
        assert_eq!(c.process_noise_covariance[(1, 0)], 15.0);
        // Non-finite and non-numeric entries.
        let text = "ekf:\n  ros__parameters:\n    odom0: /odom\n    initial_state: [0, .nan]\n";
        assert!(matches!(cfg(text).unwrap_err(), ConfigError::WrongElement { index: 1, .. }));
        let text = "ekf:\n  ros__parameters:\n    odom0: /odom\n    initial_state: [0, 1]\n";
        assert_eq!(cfg(text).unwrap_err().to_string(), "parameter `initial_state`: expected 15 numbers, found 2");
    }

    #[test]
    fn node_selection_errors() {
        let err = cfg("a:\n  ros__parameters:\n    frequency: 1.0\nb:\n  ros__parameters: {}\n").unwrap_err();
        assert_eq!(err.to_string(), "no node in the file configures a sensor (nodes: a, b)");
        let err = cfg("a:\n  ros__parameters:\n    odom0: /x\nb:\n  ros__parameters:\n    imu0: /y\n").unwrap_err();
        assert_eq!(err, ConfigError::AmbiguousNode { nodes: vec!["a".into(), "b".into()] });
        let c = EkfConfig::from_ros_yaml(
            "a:\n  ros__parameters:\n    odom0: /x\nb:\n  ros__parameters:\n    imu0: /y\n",
            Some("b"),
        )
        .unwrap();
        assert_eq!(c.sensors[0].name, "imu0");
        let err = EkfConfig::from_ros_yaml(
            "/n1/ekf:\n  ros__parameters:\n    odom0: /x\n/n2/ekf:\n  ros__parameters:\n    odom0: /y\n",
            Some("ekf"),
        )
        .unwrap_err();
        assert!(matches!(err, ConfigError::AmbiguousNode { .. }), "{err}");
    }

    #[test]
    fn malformed_files_are_errors_not_panics() {
        assert_eq!(cfg("").unwrap_err(), ConfigError::NoParameters);
        assert_eq!(cfg("# only a comment\n").unwrap_err(), ConfigError::NoParameters);
        assert_eq!(cfg("- a\n- b\n").unwrap_err(), ConfigError::NoParameters);
        assert_eq!(cfg("just text").unwrap_err(), ConfigError::NoParameters);
        assert!(matches!(cfg("a: [1, 2").unwrap_err(), ConfigError::Yaml { .. }));
        assert!(matches!(cfg("a: 1\n---\nb: 2\n").unwrap_err(), ConfigError::Yaml { .. }));
        assert!(matches!(cfg("a:\n  ros__parameters: 3\n").unwrap_err(), ConfigError::WrongType { .. }));
        let err = cfg("ekf:\n  ros__parameters:\n    odom0: 5\n").unwrap_err();
        assert_eq!(err.to_string(), "parameter `odom0`: expected a topic name (string), found the number 5");
        let err = cfg("ekf:\n  ros__parameters:\n    odom0: /o\n    frequency: 0\n").unwrap_err();
        assert!(err.to_string().starts_with("parameter `frequency`: must be a positive"));
        let err = cfg("ekf:\n  ros__parameters:\n    odom0: /o\n    frequency: fast\n").unwrap_err();
        assert_eq!(err.to_string(), "parameter `frequency`: expected a number, found the string \"fast\"");
        let err = cfg("ekf:\n  ros__parameters:\n    odom0: /o\n    odom0_queue_size: -1\n").unwrap_err();
        assert!(matches!(err, ConfigError::WrongType { .. }));
        let err = cfg("ekf:\n  ros__parameters:\n    odom0: /o\n    two_d_mode: 2\n").unwrap_err();
        assert!(matches!(err, ConfigError::WrongType { .. }));
        // A sensor key with no value is no sensor (robot_localization sees none).
        let err = cfg("ekf:\n  ros__parameters:\n    odom0:\n").unwrap_err();
        assert!(matches!(err, ConfigError::NoSensorNode { .. }), "{err}");
    }

    #[test]
    fn nested_parameters_are_flattened_and_anchors_merge() {
        let text = "base: &base\n  frequency: 15.0\nekf:\n  ros__parameters:\n    <<: *base\n    \
                    odom0: /o\n    some:\n      nested: 1\n";
        let c = cfg(text).unwrap();
        assert_eq!(c.frequency, 15.0);
        assert!(c.ignored.iter().any(|k| k == "some.nested"));
    }
}
