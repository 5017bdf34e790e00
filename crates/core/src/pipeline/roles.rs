//! Which pipeline input a topic could be, judged from its message type.

use crate::msgs::normalize_type_name;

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
    /// Depth from the barometer (`sensor_msgs/FluidPressure`).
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
    match normalize_type_name(schema_name).as_str() {
        "sensor_msgs/msg/Image" | "sensor_msgs/msg/CompressedImage" => &[Role::OverheadCamera, Role::RovCamera],
        "sensor_msgs/msg/CameraInfo" => &[Role::CameraInfo],
        "sensor_msgs/msg/Imu" => &[Role::Imu],
        "sensor_msgs/msg/FluidPressure" => &[Role::Depth],
        "std_msgs/msg/Float64" => &[Role::CameraTilt],
        "tf2_msgs/msg/TFMessage" => &[Role::Transforms],
        "nav_msgs/msg/Odometry" => &[Role::Odometry, Role::Depth],
        "geometry_msgs/msg/PoseWithCovarianceStamped" => &[Role::Pose, Role::Depth],
        "geometry_msgs/msg/PoseStamped" => &[Role::Pose],
        "geometry_msgs/msg/TwistWithCovarianceStamped" => &[Role::Twist],
        _ => &[],
    }
}
