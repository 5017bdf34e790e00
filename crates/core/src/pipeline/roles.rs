//! Which pipeline input a topic could be, judged from its message type.

use crate::msgs::ros_type_of;

use super::profile::TopicRoles;

/// A pipeline input a topic can feed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    /// Overhead camera frames (raw or compressed images).
    OverheadCamera,
    /// The ROV's own camera frames.
    RovCamera,
    /// A camera calibration.
    CameraInfo,
    /// The ROV's IMU (robot_localization `imuN`).
    Imu,
    /// Depth from the barometer (`sensor_msgs/FluidPressure`, mavros'
    /// `mavros_msgs/Mavlink`, a plain `std_msgs` float).
    Depth,
    /// Camera tilt servo angle (`std_msgs/Float64`, degrees).
    CameraTilt,
    /// Static transforms.
    Transforms,
    /// An `odomN` input to the EKF, or ground truth.
    Odometry,
    /// A `poseN` input to the EKF, or ground truth.
    Pose,
    /// A `twistN` input to the EKF.
    Twist,
}

impl Role {
    /// A short description for listings.
    pub fn describe(self) -> &'static str {
        match self {
            Role::OverheadCamera => "overhead camera",
            Role::RovCamera => "ROV camera",
            Role::CameraInfo => "camera calibration",
            Role::Imu => "IMU (EKF imuN)",
            Role::Depth => "depth",
            Role::CameraTilt => "camera tilt",
            Role::Transforms => "transforms",
            Role::Odometry => "EKF odomN / ground truth",
            Role::Pose => "EKF poseN / ground truth",
            Role::Twist => "EKF twistN",
        }
    }
}

/// The roles a topic of this schema could play (empty: none).
pub fn candidate_roles(schema_name: &str) -> &'static [Role] {
    match ros_type_of(schema_name).as_str() {
        "sensor_msgs/msg/Image" | "sensor_msgs/msg/CompressedImage" => &[Role::OverheadCamera, Role::RovCamera],
        "sensor_msgs/msg/CameraInfo" => &[Role::CameraInfo],
        "sensor_msgs/msg/Imu" => &[Role::Imu],
        "sensor_msgs/msg/FluidPressure" | "mavros_msgs/msg/Mavlink" => &[Role::Depth],
        "std_msgs/msg/Float64" => &[Role::CameraTilt, Role::Depth],
        "std_msgs/msg/Float32" => &[Role::Depth],
        "tf2_msgs/msg/TFMessage" => &[Role::Transforms],
        "nav_msgs/msg/Odometry" => &[Role::Odometry, Role::Depth],
        "geometry_msgs/msg/PoseWithCovarianceStamped" => &[Role::Pose, Role::Depth],
        "geometry_msgs/msg/PoseStamped" => &[Role::Pose, Role::Depth],
        "geometry_msgs/msg/TwistWithCovarianceStamped" => &[Role::Twist],
        _ => &[],
    }
}

/// Assigns topics to roles (the same struct the profile uses, every role the
/// recording can fill filled in): what the profile names, else the first topic whose
/// type fits, preferring names that say what they are (`overhead`, `rov`,
/// `tilt`, `ground_truth`); camera_info topics sit next to their images.
pub fn assign_roles(recording: &crate::recording::Recording, chosen: &TopicRoles) -> TopicRoles {
    let of_types = |types: &[&str]| -> Vec<&str> {
        recording
            .channels
            .values()
            .filter(|c| types.contains(&ros_type_of(&c.schema_name).as_str()))
            .map(|c| c.topic.as_str())
            .collect()
    };
    let named = |topics: &[&str], words: &[&str]| {
        topics.iter().find(|t| words.iter().any(|w| t.to_lowercase().contains(w))).map(|t| t.to_string())
    };
    let images = of_types(&["sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"]);
    let rov_words = ["rov", "bluerov", "front", "onboard"];
    let overhead_image =
        chosen.overhead_image.clone().or_else(|| named(&images, &["overhead", "top", "gopro", "ceiling"])).or_else(
            || images.iter().find(|t| !rov_words.iter().any(|w| t.to_lowercase().contains(w))).map(|t| t.to_string()),
        );
    let rov_image = chosen.rov_image.clone().or_else(|| {
        images
            .iter()
            .find(|t| Some(t.to_string()) != overhead_image && rov_words.iter().any(|w| t.to_lowercase().contains(w)))
            .map(|t| t.to_string())
    });
    let infos = of_types(&["sensor_msgs/msg/CameraInfo"]);
    // `/overhead/image_raw/compressed` pairs with `/overhead/camera_info`.
    let info_for = |image: &Option<String>| {
        let image = image.as_deref()?;
        infos
            .iter()
            .max_by_key(|info| info.chars().zip(image.chars()).take_while(|(a, b)| a == b).count())
            .filter(|info| info.chars().zip(image.chars()).take_while(|(a, b)| a == b).count() > 1)
            .map(|t| t.to_string())
    };
    let floats = of_types(&["std_msgs/msg/Float64"]);
    let poses = of_types(&[
        "geometry_msgs/msg/PoseStamped",
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        "nav_msgs/msg/Odometry",
    ]);
    TopicRoles {
        overhead_camera_info: chosen.overhead_camera_info.clone().or_else(|| info_for(&overhead_image)),
        rov_camera_info: chosen.rov_camera_info.clone().or_else(|| info_for(&rov_image)),
        imu: chosen.imu.clone().or_else(|| of_types(&["sensor_msgs/msg/Imu"]).first().map(|t| t.to_string())),
        pressure: chosen
            .pressure
            .clone()
            .or_else(|| of_types(&["sensor_msgs/msg/FluidPressure"]).first().map(|t| t.to_string()))
            // mavros' raw MAVLink: what the autopilot sends (`/mavlink/from`), not what it is sent.
            .or_else(|| {
                let mavlink = of_types(&["mavros_msgs/msg/Mavlink"]);
                named(&mavlink, &["from"]).or_else(|| mavlink.first().map(|t| t.to_string()))
            }),
        tilt: chosen.tilt.clone().or_else(|| named(&floats, &["tilt"])),
        ground_truth: chosen
            .ground_truth
            .clone()
            .or_else(|| named(&poses, &["ground_truth", "truth", "groundtruth", "mocap", "vicon"])),
        overhead_image,
        rov_image,
    }
}
