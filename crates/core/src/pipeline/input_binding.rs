//! Binding a robot_localization configuration's inputs to the engine's own
//! stages. A lab's configuration names the topics its own nodes published
//! while the bag played (the paper's lab: `/BlueRov2/real_coord`, the
//! patch's fix; `/BlueRov2/odom/depth`, the Bar30 depth; `/BlueRov2/imu`,
//! the rotated IMU), none of which is in the recording: rovmap computes
//! those itself, so each such input is bound to the stage that measures what
//! its `_config` selects: x and y, the overhead camera's fix; z alone, the
//! depth; an `imuN`, the IMU role's topic. Inputs the profile names
//! (`ekf_inputs`) are bound by name, as before; inputs whose topic the
//! recording has are left to it.

use super::profile::{EkfInputs, DEPTH_TOPIC, OVERHEAD_FIX_TOPIC};
use crate::ekf::config::{EkfConfig, SensorConfig, SensorKind};
use crate::ekf::filter::index::{X, Y, Z};
use crate::ros_names::ros_name_candidates;

const STATE_NAMES: [&str; 15] =
    ["x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "vroll", "vpitch", "vyaw", "ax", "ay", "az"];

/// The engine stage an input can be bound to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    OverheadFix,
    Depth,
}

impl Stage {
    fn topic(self) -> &'static str {
        match self {
            Stage::OverheadFix => OVERHEAD_FIX_TOPIC,
            Stage::Depth => DEPTH_TOPIC,
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Stage::OverheadFix => "the overhead camera's patch fix",
            Stage::Depth => "the barometer's depth",
        }
    }

    fn profile_key(self) -> &'static str {
        match self {
            Stage::OverheadFix => "ekf_inputs.overhead_fix",
            Stage::Depth => "ekf_inputs.depth",
        }
    }
}

/// The stage whose measurement `sensor` asks for, if one does: a pose
/// (odometry or pose input) of x and y, or of z alone, and nothing else.
fn stage_for(sensor: &SensorConfig) -> Option<Stage> {
    if !matches!(sensor.kind, SensorKind::Odom | SensorKind::Pose) {
        return None;
    }
    let fused: Vec<usize> = (0..15).filter(|&i| sensor.update[i]).collect();
    let planar = fused.iter().all(|&i| i == X || i == Y) && !fused.is_empty();
    if planar {
        Some(Stage::OverheadFix)
    } else if fused == [Z] {
        Some(Stage::Depth)
    } else {
        None
    }
}

fn fused_names(sensor: &SensorConfig) -> String {
    (0..15).filter(|&i| sensor.update[i]).map(|i| STATE_NAMES[i]).collect::<Vec<_>>().join(", ")
}

/// Points `config`'s inputs at the engine's stages: every `imuN` at
/// `imu_topic`, the profile's named inputs at their stages, and the inputs
/// whose topics `recorded` lacks at the stage their `_config` selects.
/// Returns what was bound and what could not be (both said in the set-up);
/// `say_imu`: whether an `imuN` bound to another topic is said (not for
/// rovmap's own default configuration, whose `imu0` is the lab's topic only
/// as an example).
pub(crate) fn bind_inputs(
    config: &mut EkfConfig,
    inputs: &EkfInputs,
    imu_topic: Option<&str>,
    recorded: &[&str],
    say_imu: bool,
) -> Vec<String> {
    let namespace = config.namespace();
    let node = config.node_name.rsplit('/').next().unwrap_or("").to_string();
    let in_recording =
        |topic: &str| ros_name_candidates(topic, &namespace, &node).iter().any(|c| recorded.contains(&c.as_str()));
    let named = |stage: Stage| match stage {
        Stage::OverheadFix => inputs.overhead_fix.as_str(),
        Stage::Depth => inputs.depth.as_str(),
    };
    let mut notes = Vec::new();
    for stage in [Stage::OverheadFix, Stage::Depth] {
        if let Some(sensor) = config.sensors.iter_mut().find(|s| s.name == named(stage) && s.kind != SensorKind::Imu) {
            sensor.topic = stage.topic().into();
            // The engine feeds poses; an odometry input's pose part is the same.
            sensor.kind = SensorKind::Pose;
            continue;
        }
        // Not named: the inputs whose topics are not recorded and that ask for this stage.
        let unbound: Vec<usize> = (0..config.sensors.len())
            .filter(|&i| {
                let s = &config.sensors[i];
                s.topic != OVERHEAD_FIX_TOPIC
                    && s.topic != DEPTH_TOPIC
                    && !in_recording(&s.topic)
                    && stage_for(s) == Some(stage)
            })
            .collect();
        match unbound.as_slice() {
            [] => {}
            [i] => {
                let sensor = &mut config.sensors[*i];
                notes.push(format!(
                    "bound: {} (`{}`, not in the recording; fuses {}) to {}",
                    sensor.name,
                    sensor.topic,
                    fused_names(sensor),
                    stage.describe()
                ));
                sensor.topic = stage.topic().into();
                // An odometry input fusing only its pose is robot_localization's
                // pose input with the same vector: the engine feeds poses.
                sensor.kind = SensorKind::Pose;
            }
            several => notes.push(format!(
                "{} all fuse {} from topics not in the recording: set `{}` to the one {} feeds",
                several.iter().map(|&i| config.sensors[i].name.as_str()).collect::<Vec<_>>().join(", "),
                fused_names(&config.sensors[several[0]]),
                stage.profile_key(),
                stage.describe()
            )),
        }
    }
    if let Some(imu) = imu_topic {
        for sensor in config.sensors.iter_mut().filter(|s| s.kind == SensorKind::Imu) {
            if say_imu && sensor.topic != imu && !in_recording(&sensor.topic) {
                notes.push(format!(
                    "bound: {} (`{}`, not in the recording) to the IMU `{imu}`",
                    sensor.name, sensor.topic
                ));
            }
            sensor.topic = imu.to_string();
        }
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::config::FilterNode;

    /// The paper's lab's form: odom0 x,y and odom1 z from its own nodes' topics, imu0 republished.
    const LAB_FORM: &str = r#"<launch>
  <node pkg="robot_localization" type="ekf_localization_node" name="ekf_localization">
    <param name="imu0" value="/BlueRov2/imu"/>
    <rosparam param="imu0_config">[false, false, false, true, true, true, false, false, false, true, true, true, false, false, false]</rosparam>
    <param name="odom0" value="/BlueRov2/real_coord"/>
    <rosparam param="odom0_config">[true, true, false, false, false, false, false, false, false, false, false, false, false, false, false]</rosparam>
    <param name="odom1" value="/BlueRov2/odom/depth"/>
    <rosparam param="odom1_config">[false, false, true, false, false, false, false, false, false, false, false, false, false, false, false]</rosparam>
    <param name="odom2" value="/dvl/odom"/>
    <rosparam param="odom2_config">[false, false, false, false, false, false, true, true, false, false, false, false, false, false, false]</rosparam>
  </node>
</launch>"#;

    #[test]
    fn the_labs_inputs_bind_to_the_stages_that_measure_what_they_fuse() {
        let mut config =
            EkfConfig::from_text(LAB_FORM, "filter.launch", &FilterNode::default(), &mut |_| None).unwrap();
        let recorded = ["/mavros/imu/data", "/TestOps/Camera", "/mavlink/from", "/dvl/odom"];
        let notes = bind_inputs(&mut config, &EkfInputs::default(), Some("/mavros/imu/data"), &recorded, true);
        let mut quiet = EkfConfig::from_text(LAB_FORM, "filter.launch", &FilterNode::default(), &mut |_| None).unwrap();
        let quiet_notes = bind_inputs(&mut quiet, &EkfInputs::default(), Some("/mavros/imu/data"), &recorded, false);
        assert_eq!((quiet_notes.len(), quiet.sensor("imu0").unwrap().topic.as_str()), (2, "/mavros/imu/data"));
        let topic = |name: &str| config.sensor(name).map(|s| (s.topic.clone(), s.kind)).unwrap();
        assert_eq!(topic("odom0"), (OVERHEAD_FIX_TOPIC.to_string(), SensorKind::Pose));
        assert_eq!(topic("odom1"), (DEPTH_TOPIC.to_string(), SensorKind::Pose));
        assert_eq!(topic("imu0"), ("/mavros/imu/data".to_string(), SensorKind::Imu));
        assert_eq!(
            topic("odom2"),
            ("/dvl/odom".to_string(), SensorKind::Odom),
            "a recorded input is left to the recording"
        );
        assert_eq!(
            notes,
            [
                "bound: odom0 (`/BlueRov2/real_coord`, not in the recording; fuses x, y) to the overhead camera's patch fix",
                "bound: odom1 (`/BlueRov2/odom/depth`, not in the recording; fuses z) to the barometer's depth",
                "bound: imu0 (`/BlueRov2/imu`, not in the recording) to the IMU `/mavros/imu/data`",
            ]
        );
    }

    #[test]
    fn named_inputs_win_and_ambiguous_ones_are_asked_for() {
        // Two x,y inputs from topics not recorded: which one is the fix must be said.
        let two = LAB_FORM.replace(
            "odom2_config\">[false, false, false, false, false, false, true, true",
            "odom2_config\">[true, true, false, false, false, false, false, false",
        );
        let mut config = EkfConfig::from_text(&two, "filter.launch", &FilterNode::default(), &mut |_| None).unwrap();
        let notes = bind_inputs(&mut config, &EkfInputs::default(), None, &["/mavros/imu/data"], true);
        assert!(
            notes.iter().any(|n| n == "odom0, odom2 all fuse x, y from topics not in the recording: set `ekf_inputs.overhead_fix` to the one the overhead camera's patch fix feeds"),
            "{notes:?}"
        );
        assert_eq!(config.sensor("odom0").unwrap().topic, "/BlueRov2/real_coord");
        // Named in the profile: bound by name, kind kept.
        let inputs = EkfInputs { overhead_fix: "odom2".into(), depth: "odom1".into() };
        let mut config = EkfConfig::from_text(&two, "filter.launch", &FilterNode::default(), &mut |_| None).unwrap();
        let notes = bind_inputs(&mut config, &inputs, None, &["/mavros/imu/data"], true);
        assert_eq!(
            config.sensor("odom2").map(|s| (s.topic.as_str(), s.kind)),
            Some((OVERHEAD_FIX_TOPIC, SensorKind::Pose))
        );
        assert_eq!(config.sensor("odom0").unwrap().topic, "/BlueRov2/real_coord");
        assert_eq!(config.sensor("odom1").unwrap().topic, DEPTH_TOPIC);
        assert!(notes.is_empty(), "{notes:?}");
    }
}
