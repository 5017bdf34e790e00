//! What the paper's lab keeps beside a recording in its own form
//! ([`OutputForm::LabBag`](crate::scenario::OutputForm)): a roslaunch file
//! (the ROV's transform tree as `static_transform_publisher` nodes, `rosbag
//! play`, and robot_localization's EKF with inputs named after the topics
//! the lab's own nodes publish while the bag plays, none of them in the
//! bag), and the settings its nodes hard-code (the cameras' K and D, the
//! overhead camera's pose), as a rovmap profile.

use rovmap_core::pipeline::profile::{PoseConfig, Profile};

use crate::frames::{rov_link_from_optical, scaled_camera};
use crate::record::frame_ids;
use crate::scenario::Scenario;

/// The lab's files for a lab-form recording of `scenario`: the launch file
/// and the profile whose `ekf_parameters` it is.
pub fn lab_setup(scenario: &Scenario) -> (String, Profile) {
    let oc = &scenario.overhead_camera;
    let rc = &scenario.rov_camera;
    let xyz = |v: [f64; 3]| format!("{} {} {}", v[0], v[1], v[2]);
    let q = rov_link_from_optical();
    let publisher = |name: &str, args: String| {
        format!("  <node pkg=\"tf2_ros\" type=\"static_transform_publisher\" name=\"{name}\" args=\"{args}\"/>\n")
    };
    let mut launch = String::from("<launch>\n  <!-- The ROV's transform tree (x y z qx qy qz qw parent child). -->\n");
    let base = frame_ids::BASE_LINK;
    launch += &publisher("imu", format!("{} 0 0 0 1 {base} {}", xyz(scenario.imu.translation_m), frame_ids::IMU));
    launch +=
        &publisher("bar30", format!("{} 0 0 0 1 {base} {}", xyz(scenario.pressure.translation_m), frame_ids::BAR30));
    launch += &publisher("camera", format!("{} 0 0 0 1 {base} {}", xyz(rc.translation_m), frame_ids::ROV_CAMERA_LINK));
    launch += &publisher(
        "camera_optical",
        format!(
            "0 0 0 {} {} {} {} {} {}",
            q.i,
            q.j,
            q.k,
            q.w,
            frame_ids::ROV_CAMERA_LINK,
            frame_ids::ROV_CAMERA_OPTICAL
        ),
    );
    launch +=
        &publisher("yellow_patch", format!("0 0 {} 0 0 0 1 {base} {}", scenario.rov.patch_height_m, frame_ids::PATCH));
    let config = |fused: &[usize]| {
        let flags: Vec<&str> = (0..15).map(|i| if fused.contains(&i) { "true" } else { "false" }).collect();
        format!("[{}]", flags.join(", "))
    };
    launch += &format!(
        r#"  <arg name="bag" default="run.bag"/>
  <node pkg="rosbag" type="play" name="data_play" args="$(arg bag)"/>
  <!-- The patch's fix (x, y), the Bar30 depth (z) and the rotated IMU are
       published by the lab's own nodes while the bag plays. -->
  <node pkg="robot_localization" type="ekf_localization_node" name="ekf_localization" clear_params="true">
    <param name="frequency" value="20"/>
    <param name="sensor_timeout" value="0.1"/>
    <param name="two_d_mode" value="false"/>
    <param name="map_frame" value="map"/>
    <param name="odom_frame" value="odom"/>
    <param name="base_link_frame" value="{base}"/>
    <param name="world_frame" value="map"/>
    <param name="imu0" value="/BlueRov2/imu"/>
    <rosparam param="imu0_config">{imu}</rosparam>
    <param name="imu0_remove_gravitational_acceleration" value="true"/>
    <param name="odom0" value="/BlueRov2/real_coord"/>
    <rosparam param="odom0_config">{xy}</rosparam>
    <param name="odom1" value="/BlueRov2/odom/depth"/>
    <rosparam param="odom1_config">{z}</rosparam>
    <rosparam param="process_noise_covariance">[0.1, 0.1, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015]</rosparam>
    <rosparam param="initial_estimate_covariance">[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]</rosparam>
  </node>
</launch>
"#,
        imu = config(&[3, 4, 5, 9, 10, 11]),
        xy = config(&[0, 1]),
        z = config(&[2]),
    );
    let mut profile = Profile { ekf_parameters: launch.clone(), ..Profile::default() };
    // What the lab's nodes hard-code: no camera_info is recorded.
    profile.overhead_camera.calibration = Some(scaled_camera(&oc.calibration, oc.resolution_scale));
    profile.overhead_camera.pose = Some(PoseConfig { xyz_m: oc.position_m, rpy_deg: [180.0, 0.0, 0.0] });
    profile.rov_camera.calibration = Some(scaled_camera(&rc.calibration, rc.resolution_scale));
    (launch, profile)
}
