//! Standard ROS message definitions, in the text layout rosbag2 (ROS 2) and
//! rosbag (ROS 1) write into MCAP schema records: the root definition, then for
//! every dependency a line of 80 `=` and a line `MSG: pkg/Type` followed by
//! that type's definition. Comments are dropped; field names and types are the
//! ROS 2 Humble/Jazzy ones (and ROS 1 Noetic for the `ROS1_` constants).
//!
//! Useful for building fixtures and for recordings whose schema records are
//! empty.

macro_rules! sep {
    () => {
        "================================================================================\n"
    };
}

macro_rules! section {
    ($name:literal, $body:literal) => {
        concat!(sep!(), "MSG: ", $name, "\n", $body)
    };
}

// ---- ROS 2 sections --------------------------------------------------------

macro_rules! time2 {
    () => {
        section!("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n")
    };
}
macro_rules! header2 {
    () => {
        concat!(section!("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"), time2!())
    };
}
macro_rules! quaternion2 {
    () => {
        section!("geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n")
    };
}
macro_rules! vector3 {
    () => {
        section!("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n")
    };
}
macro_rules! point {
    () => {
        section!("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n")
    };
}
macro_rules! pose2 {
    () => {
        concat!(section!("geometry_msgs/Pose", "Point position\nQuaternion orientation\n"), point!(), quaternion2!())
    };
}
macro_rules! pose_cov2 {
    () => {
        concat!(section!("geometry_msgs/PoseWithCovariance", "Pose pose\nfloat64[36] covariance\n"), pose2!())
    };
}
macro_rules! twist {
    () => {
        concat!(section!("geometry_msgs/Twist", "Vector3  linear\nVector3  angular\n"), vector3!())
    };
}
macro_rules! twist_cov {
    () => {
        concat!(section!("geometry_msgs/TwistWithCovariance", "Twist twist\nfloat64[36] covariance\n"), twist!())
    };
}

/// `sensor_msgs/msg/Image`.
pub const SENSOR_MSGS_IMAGE: &str = concat!(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
    header2!()
);

/// `sensor_msgs/msg/CompressedImage`.
pub const SENSOR_MSGS_COMPRESSED_IMAGE: &str =
    concat!("std_msgs/Header header\nstring format\nuint8[] data\n", header2!());

/// `sensor_msgs/msg/Imu`.
pub const SENSOR_MSGS_IMU: &str = concat!(
    "std_msgs/Header header\n",
    "geometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n",
    "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n",
    "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    header2!(),
    quaternion2!(),
    vector3!()
);

/// `sensor_msgs/msg/FluidPressure`.
pub const SENSOR_MSGS_FLUID_PRESSURE: &str =
    concat!("std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n", header2!());

/// `sensor_msgs/msg/CameraInfo` (with `sensor_msgs/RegionOfInterest`).
pub const SENSOR_MSGS_CAMERA_INFO: &str = concat!(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n",
    "float64[] d\nfloat64[9]  k\nfloat64[9]  r\nfloat64[12] p\n",
    "uint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n",
    header2!(),
    section!(
        "sensor_msgs/RegionOfInterest",
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    )
);

/// `sensor_msgs/msg/NavSatFix` (with `sensor_msgs/NavSatStatus`).
pub const SENSOR_MSGS_NAV_SAT_FIX: &str = concat!(
    "uint8 COVARIANCE_TYPE_UNKNOWN = 0\nuint8 COVARIANCE_TYPE_APPROXIMATED = 1\n",
    "uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\nuint8 COVARIANCE_TYPE_KNOWN = 3\n",
    "std_msgs/Header header\nNavSatStatus status\nfloat64 latitude\nfloat64 longitude\nfloat64 altitude\n",
    "float64[9] position_covariance\nuint8 position_covariance_type\n",
    header2!(),
    section!(
        "sensor_msgs/NavSatStatus",
        "int8 STATUS_NO_FIX =  -1\nint8 STATUS_FIX =      0\nint8 STATUS_SBAS_FIX = 1\nint8 STATUS_GBAS_FIX = 2\n\
         int8 status\nuint16 SERVICE_GPS =     1\nuint16 SERVICE_GLONASS = 2\nuint16 SERVICE_COMPASS = 4\n\
         uint16 SERVICE_GALILEO = 8\nuint16 service\n"
    )
);

/// `nav_msgs/msg/Odometry`.
pub const NAV_MSGS_ODOMETRY: &str = concat!(
    "std_msgs/Header header\nstring child_frame_id\n",
    "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    header2!(),
    pose_cov2!(),
    twist_cov!()
);

/// `geometry_msgs/msg/PoseStamped`.
pub const GEOMETRY_MSGS_POSE_STAMPED: &str = concat!("std_msgs/Header header\nPose pose\n", header2!(), pose2!());

/// `geometry_msgs/msg/PoseWithCovarianceStamped`.
pub const GEOMETRY_MSGS_POSE_WITH_COVARIANCE_STAMPED: &str =
    concat!("std_msgs/Header header\nPoseWithCovariance pose\n", header2!(), pose_cov2!());

/// `geometry_msgs/msg/TwistWithCovarianceStamped`.
pub const GEOMETRY_MSGS_TWIST_WITH_COVARIANCE_STAMPED: &str =
    concat!("std_msgs/Header header\nTwistWithCovariance twist\n", header2!(), twist_cov!());

/// `std_msgs/msg/Float64`.
pub const STD_MSGS_FLOAT64: &str = "float64 data\n";

/// `std_msgs/msg/Float32`.
pub const STD_MSGS_FLOAT32: &str = "float32 data\n";

/// `mavros_msgs/msg/Mavlink` (mavros 2.x; mavros 1.x's is the same but for
/// ROS 1's header): one raw MAVLink message, its payload in `payload64`.
pub const MAVROS_MSGS_MAVLINK: &str = concat!(
    "uint8 FRAMING_OK=1\nuint8 FRAMING_BAD_CRC=2\nuint8 FRAMING_BAD_SIGNATURE=3\n",
    "uint8 MAVLINK_V10=254\nuint8 MAVLINK_V20=253\n",
    "std_msgs/Header header\nuint8 framing_status\nuint8 magic\nuint8 len\nuint8 incompat_flags\n",
    "uint8 compat_flags\nuint8 seq\nuint8 sysid\nuint8 compid\nuint32 msgid\nuint16 checksum\n",
    "uint64[] payload64\nuint8[] signature\n",
    header2!()
);

/// `tf2_msgs/msg/TFMessage`.
pub const TF2_MSGS_TF_MESSAGE: &str = concat!(
    "geometry_msgs/TransformStamped[] transforms\n",
    section!("geometry_msgs/TransformStamped", "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"),
    header2!(),
    section!("geometry_msgs/Transform", "Vector3 translation\nQuaternion rotation\n"),
    vector3!(),
    quaternion2!()
);

/// Every ROS 2 definition of this module: `(type name, text)`.
pub const ROS2_DEFINITIONS: &[(&str, &str)] = &[
    ("sensor_msgs/msg/Image", SENSOR_MSGS_IMAGE),
    ("sensor_msgs/msg/CompressedImage", SENSOR_MSGS_COMPRESSED_IMAGE),
    ("sensor_msgs/msg/Imu", SENSOR_MSGS_IMU),
    ("sensor_msgs/msg/FluidPressure", SENSOR_MSGS_FLUID_PRESSURE),
    ("sensor_msgs/msg/CameraInfo", SENSOR_MSGS_CAMERA_INFO),
    ("sensor_msgs/msg/NavSatFix", SENSOR_MSGS_NAV_SAT_FIX),
    ("nav_msgs/msg/Odometry", NAV_MSGS_ODOMETRY),
    ("geometry_msgs/msg/PoseStamped", GEOMETRY_MSGS_POSE_STAMPED),
    ("geometry_msgs/msg/PoseWithCovarianceStamped", GEOMETRY_MSGS_POSE_WITH_COVARIANCE_STAMPED),
    ("geometry_msgs/msg/TwistWithCovarianceStamped", GEOMETRY_MSGS_TWIST_WITH_COVARIANCE_STAMPED),
    ("std_msgs/msg/Float64", STD_MSGS_FLOAT64),
    ("std_msgs/msg/Float32", STD_MSGS_FLOAT32),
    ("tf2_msgs/msg/TFMessage", TF2_MSGS_TF_MESSAGE),
    ("mavros_msgs/msg/Mavlink", MAVROS_MSGS_MAVLINK),
];

// ---- ROS 1 sections --------------------------------------------------------

macro_rules! header1 {
    () => {
        section!("std_msgs/Header", "uint32 seq\ntime stamp\nstring frame_id\n")
    };
}
macro_rules! quaternion1 {
    () => {
        section!("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n")
    };
}
macro_rules! pose1 {
    () => {
        concat!(section!("geometry_msgs/Pose", "Point position\nQuaternion orientation\n"), point!(), quaternion1!())
    };
}

/// ROS 1 `sensor_msgs/Imu`.
pub const ROS1_SENSOR_MSGS_IMU: &str = concat!(
    "Header header\n",
    "geometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n",
    "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n",
    "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    header1!(),
    quaternion1!(),
    vector3!()
);

/// ROS 1 `nav_msgs/Odometry`.
pub const ROS1_NAV_MSGS_ODOMETRY: &str = concat!(
    "Header header\nstring child_frame_id\n",
    "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    header1!(),
    section!("geometry_msgs/PoseWithCovariance", "Pose pose\nfloat64[36] covariance\n"),
    pose1!(),
    twist_cov!()
);

/// ROS 1 `tf2_msgs/TFMessage`.
pub const ROS1_TF2_MSGS_TF_MESSAGE: &str = concat!(
    "geometry_msgs/TransformStamped[] transforms\n",
    section!("geometry_msgs/TransformStamped", "Header header\nstring child_frame_id\nTransform transform\n"),
    header1!(),
    section!("geometry_msgs/Transform", "Vector3 translation\nQuaternion rotation\n"),
    vector3!(),
    quaternion1!()
);

/// ROS 1 `sensor_msgs/CameraInfo` (upper-case `D`, `K`, `R`, `P`).
pub const ROS1_SENSOR_MSGS_CAMERA_INFO: &str = concat!(
    "Header header\nuint32 height\nuint32 width\nstring distortion_model\n",
    "float64[] D\nfloat64[9]  K\nfloat64[9]  R\nfloat64[12] P\n",
    "uint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n",
    header1!(),
    section!(
        "sensor_msgs/RegionOfInterest",
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    )
);

/// ROS 1 `sensor_msgs/Image`.
pub const ROS1_SENSOR_MSGS_IMAGE: &str = concat!(
    "Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
    header1!()
);

/// ROS 1 `sensor_msgs/CompressedImage`.
pub const ROS1_SENSOR_MSGS_COMPRESSED_IMAGE: &str = concat!("Header header\nstring format\nuint8[] data\n", header1!());

/// ROS 1 `std_msgs/Float64`.
pub const ROS1_STD_MSGS_FLOAT64: &str = "float64 data\n";

/// ROS 1 `geometry_msgs/PoseStamped`.
pub const ROS1_GEOMETRY_MSGS_POSE_STAMPED: &str = concat!("Header header\nPose pose\n", header1!(), pose1!());

/// mavros 1.x's `mavros_msgs/Mavlink` (`/mavlink/from`): one raw MAVLink
/// message, its payload in `payload64`.
pub const ROS1_MAVROS_MSGS_MAVLINK: &str = concat!(
    "uint8 FRAMING_OK=1\nuint8 FRAMING_BAD_CRC=2\nuint8 FRAMING_BAD_SIGNATURE=3\n",
    "uint8 MAVLINK_V10=254\nuint8 MAVLINK_V20=253\n",
    "std_msgs/Header header\nuint8 framing_status\nuint8 magic\nuint8 len\nuint8 incompat_flags\n",
    "uint8 compat_flags\nuint8 seq\nuint8 sysid\nuint8 compid\nuint32 msgid\nuint16 checksum\n",
    "uint64[] payload64\nuint8[] signature\n",
    header1!()
);

/// Every ROS 1 definition of this module: `(type name, text)`.
pub const ROS1_DEFINITIONS: &[(&str, &str)] = &[
    ("sensor_msgs/Imu", ROS1_SENSOR_MSGS_IMU),
    ("nav_msgs/Odometry", ROS1_NAV_MSGS_ODOMETRY),
    ("tf2_msgs/TFMessage", ROS1_TF2_MSGS_TF_MESSAGE),
    ("sensor_msgs/CameraInfo", ROS1_SENSOR_MSGS_CAMERA_INFO),
    ("sensor_msgs/Image", ROS1_SENSOR_MSGS_IMAGE),
    ("sensor_msgs/CompressedImage", ROS1_SENSOR_MSGS_COMPRESSED_IMAGE),
    ("std_msgs/Float64", ROS1_STD_MSGS_FLOAT64),
    ("geometry_msgs/PoseStamped", ROS1_GEOMETRY_MSGS_POSE_STAMPED),
    ("mavros_msgs/Mavlink", ROS1_MAVROS_MSGS_MAVLINK),
];

fn lookup(table: &'static [(&'static str, &'static str)], type_name: &str) -> Option<&'static str> {
    let wanted = super::msgdef::normalize_type_name(type_name);
    table.iter().find(|(name, _)| super::msgdef::normalize_type_name(name) == wanted).map(|(_, text)| *text)
}

/// The ROS 2 definition of `type_name` (`pkg/msg/Type` or `pkg/Type`), if this module has it.
pub fn ros2_definition(type_name: &str) -> Option<&'static str> {
    lookup(ROS2_DEFINITIONS, type_name)
}

/// The ROS 1 definition of `type_name` (`pkg/Type`), if this module has it.
pub fn ros1_definition(type_name: &str) -> Option<&'static str> {
    lookup(ROS1_DEFINITIONS, type_name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::msgdef::{parse_ros1msg, parse_ros2msg, ArrayLen};

    #[test]
    fn every_definition_parses() {
        for (name, text) in ROS2_DEFINITIONS {
            let s = parse_ros2msg(name, text).unwrap_or_else(|e| panic!("{e}"));
            assert!(s.types().count() >= 1, "{name}");
            // Each section header is exactly 80 `=` then `MSG: pkg/Type`.
            for chunk in text.split(sep!()).skip(1) {
                let first = chunk.lines().next().unwrap();
                assert!(first.starts_with("MSG: ") && first.matches('/').count() == 1, "{first}");
            }
        }
        for (name, text) in ROS1_DEFINITIONS {
            parse_ros1msg(name, text).unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn field_names_match_ros() {
        let ci = parse_ros2msg("sensor_msgs/msg/CameraInfo", SENSOR_MSGS_CAMERA_INFO).unwrap();
        let names: Vec<&str> = ci.root().fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            ["header", "height", "width", "distortion_model", "d", "k", "r", "p", "binning_x", "binning_y", "roi"]
        );
        assert_eq!(ci.root().field("p").unwrap().ty.array, Some(ArrayLen::Fixed(12)));
        let roi: Vec<&str> = ci.fields("sensor_msgs/RegionOfInterest").unwrap().map(|f| f.name.as_str()).collect();
        assert_eq!(roi, ["x_offset", "y_offset", "height", "width", "do_rectify"]);
        let header: Vec<&str> = ci.fields("std_msgs/msg/Header").unwrap().map(|f| f.name.as_str()).collect();
        assert_eq!(header, ["stamp", "frame_id"]);
        let time: Vec<&str> = ci.fields("builtin_interfaces/msg/Time").unwrap().map(|f| f.name.as_str()).collect();
        assert_eq!(time, ["sec", "nanosec"]);

        let ci1 = parse_ros1msg("sensor_msgs/CameraInfo", ROS1_SENSOR_MSGS_CAMERA_INFO).unwrap();
        assert!(ci1.root().field("D").is_some() && ci1.root().field("K").is_some());
        let h1: Vec<&str> = ci1.fields("std_msgs/Header").unwrap().map(|f| f.name.as_str()).collect();
        assert_eq!(h1, ["seq", "stamp", "frame_id"]);

        let fix = parse_ros2msg("sensor_msgs/msg/NavSatFix", SENSOR_MSGS_NAV_SAT_FIX).unwrap();
        assert_eq!(fix.root().constants.len(), 4);
        let status = fix.get("sensor_msgs/NavSatStatus").unwrap();
        assert_eq!(status.constant("STATUS_NO_FIX").unwrap().value, crate::decode::Value::Int(-1));
    }

    #[test]
    fn lookup_accepts_both_spellings() {
        assert_eq!(ros2_definition("sensor_msgs/msg/Imu"), Some(SENSOR_MSGS_IMU));
        assert_eq!(ros2_definition("sensor_msgs/Imu"), Some(SENSOR_MSGS_IMU));
        assert_eq!(ros1_definition("tf2_msgs/TFMessage"), Some(ROS1_TF2_MSGS_TF_MESSAGE));
        assert_eq!(ros2_definition("sensor_msgs/msg/PointCloud2"), None);
    }
}
