//! Typed views of the ROS messages the pipeline uses, over the generic [`Value`].
//!
//! Each view reads both the ROS 2 layout and the ROS 1 one (`Header.seq`,
//! `time` as `secs`/`nsecs`, `CameraInfo` with upper-case `D`, `K`, `R`, `P`), and
//! JSON-decoded values (numbers of any kind, base64 byte strings). [`RosMessage::to_value`]
//! writes the ROS 2 layout, which `decode::encode_cdr` turns into bytes.

pub mod foxglove;
mod image_msgs;
pub mod mavlink;

use crate::decode::{Value, ViewError};

pub use image_msgs::{decode_image, CompressedImage, Image, ImageError, RgbFrame};

/// A message type rovmap understands.
pub trait RosMessage: Sized {
    /// The ROS 2 type name, e.g. `sensor_msgs/msg/Imu`.
    const TYPE_NAME: &'static str;
    /// Reads the view from a decoded value.
    fn from_value(value: &Value) -> Result<Self, ViewError>;
    /// The ROS 2 layout of the message as a value.
    fn to_value(&self) -> Value;
}

/// The ROS 2 type (`pkg/msg/Type`) a schema name stands for: `pkg/Type` and
/// `pkg/msg/Type` name the same message, protobuf's dotted `pkg.msg.Type` or
/// `pkg.Type` too, and a Foxglove schema with a ROS twin stands for that twin
/// ([`foxglove::ros_twin`]; its messages are rewritten by
/// [`foxglove::to_ros_layout`]).
pub fn ros_type_of(name: &str) -> String {
    if let Some(twin) = foxglove::ros_twin(name) {
        return twin.to_string();
    }
    let separator = if !name.contains('/') && name.contains('.') { '.' } else { '/' };
    let mut parts: Vec<&str> = name.split(separator).filter(|p| !p.is_empty()).collect();
    if parts.len() == 2 {
        parts.insert(1, "msg");
    }
    parts.join("/")
}

/// A message built in ROS 2's layout, in ROS 1's: headers gain their `seq`
/// (0), times are `{sec, nsec}`, `CameraInfo`'s matrices are upper-case
/// (`D`, `K`, `R`, `P`). For writing ROS 1 bags (the simulator's lab form,
/// the fuzzer's seeds).
pub fn to_ros1_layout(value: &Value) -> Value {
    match value {
        Value::Struct(fields) => {
            let is_header = fields.iter().any(|(n, _)| n == "stamp") && fields.iter().any(|(n, _)| n == "frame_id");
            let is_camera_info = fields.iter().any(|(n, _)| n == "distortion_model");
            let mut out: Vec<(String, Value)> = Vec::with_capacity(fields.len() + 1);
            if is_header && !fields.iter().any(|(n, _)| n == "seq") {
                out.push(("seq".into(), Value::UInt(0)));
            }
            for (name, v) in fields {
                let renamed = match name.as_str() {
                    "nanosec" => "nsec".to_string(),
                    "d" | "k" | "r" | "p" if is_camera_info => name.to_uppercase(),
                    _ => name.clone(),
                };
                out.push((renamed, to_ros1_layout(v)));
            }
            Value::Struct(out)
        }
        Value::Array(items) => Value::Array(items.iter().map(to_ros1_layout).collect()),
        other => other.clone(),
    }
}

/// Reads field `name` with `read`, prefixing errors with the field name.
pub(crate) fn read<T>(
    value: &Value,
    name: &str,
    read: impl FnOnce(&Value) -> Result<T, ViewError>,
) -> Result<T, ViewError> {
    value.field(name).and_then(read).map_err(|e| e.within(name))
}

/// Reads the first of several alternative field names that is present (ROS 1 vs ROS 2).
pub(crate) fn read_any<T>(
    value: &Value,
    names: &[&str],
    read: impl FnOnce(&Value) -> Result<T, ViewError>,
) -> Result<T, ViewError> {
    let name = names.iter().copied().find(|n| value.get(n).is_some()).unwrap_or(names[0]);
    self::read(value, name, read)
}

pub(crate) fn f64_of(value: &Value, name: &str) -> Result<f64, ViewError> {
    read(value, name, Value::as_f64)
}

pub(crate) fn u32_of(value: &Value, name: &str) -> Result<u32, ViewError> {
    read(value, name, |v| {
        let x = v.as_u64()?;
        u32::try_from(x).map_err(|_| ViewError::new("", "a uint32", x.to_string()))
    })
}

pub(crate) fn string_of(value: &Value, name: &str) -> Result<String, ViewError> {
    read(value, name, |v| v.as_str().map(str::to_string))
}

/// A fixed-size float array such as a covariance.
pub(crate) fn array_of<const N: usize>(value: &Value, names: &[&str]) -> Result<[f64; N], ViewError> {
    read_any(value, names, |v| {
        let items = v.to_f64_vec()?;
        items.try_into().map_err(|items: Vec<f64>| {
            ViewError::new("", "a fixed-size array", format!("{} elements, expected {N}", items.len()))
        })
    })
}

fn floats(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| Value::Float(x)).collect())
}

/// `builtin_interfaces/Time` (ROS 1 `time`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The time in nanoseconds (negative seconds saturate at 0).
    pub fn to_nanos(self) -> u64 {
        (self.sec.max(0) as u64) * 1_000_000_000 + self.nanosec as u64
    }

    /// The time in seconds.
    pub fn to_secs(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// The time of `nanos` nanoseconds since the epoch.
    pub fn from_nanos(nanos: u64) -> Time {
        Time { sec: (nanos / 1_000_000_000) as i32, nanosec: (nanos % 1_000_000_000) as u32 }
    }

    fn from_value(v: &Value) -> Result<Time, ViewError> {
        let sec = read_any(v, &["sec", "secs"], Value::as_i64)?;
        let nanosec = read_any(v, &["nanosec", "nsec", "nsecs"], Value::as_i64)?;
        let sec = i32::try_from(sec).map_err(|_| ViewError::new("sec", "an int32", sec.to_string()))?;
        let nanosec = u32::try_from(nanosec).map_err(|_| ViewError::new("nanosec", "a uint32", nanosec.to_string()))?;
        Ok(Time { sec, nanosec })
    }

    fn to_value(self) -> Value {
        Value::record([("sec", Value::Int(self.sec as i64)), ("nanosec", Value::UInt(self.nanosec as u64))])
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// Frame the data is expressed in.
    pub frame_id: String,
}

impl Header {
    fn from_value(v: &Value) -> Result<Header, ViewError> {
        Ok(Header { stamp: read(v, "stamp", Time::from_value)?, frame_id: string_of(v, "frame_id")? })
    }

    fn to_value(&self) -> Value {
        Value::record([("stamp", self.stamp.to_value()), ("frame_id", self.frame_id.as_str().into())])
    }
}

/// The `header` field of a decoded message.
pub fn header_of(v: &Value) -> Result<Header, ViewError> {
    read(v, "header", Header::from_value)
}

/// `geometry_msgs/Vector3` (also used for `Point`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Vector3 {
    fn from_value(v: &Value) -> Result<Vector3, ViewError> {
        Ok(Vector3 { x: f64_of(v, "x")?, y: f64_of(v, "y")?, z: f64_of(v, "z")? })
    }

    fn to_value(self) -> Value {
        Value::record([("x", self.x.into()), ("y", self.y.into()), ("z", self.z.into())])
    }

    /// As an nalgebra vector.
    pub fn to_na(self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.x, self.y, self.z)
    }

    /// All components finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

/// `geometry_msgs/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl Quaternion {
    fn from_value(v: &Value) -> Result<Quaternion, ViewError> {
        Ok(Quaternion { x: f64_of(v, "x")?, y: f64_of(v, "y")?, z: f64_of(v, "z")?, w: f64_of(v, "w")? })
    }

    fn to_value(self) -> Value {
        Value::record([("x", self.x.into()), ("y", self.y.into()), ("z", self.z.into()), ("w", self.w.into())])
    }

    /// As a normalised nalgebra rotation; `None` if not finite or of zero norm.
    pub fn to_na(self) -> Option<nalgebra::UnitQuaternion<f64>> {
        let q = nalgebra::Quaternion::new(self.w, self.x, self.y, self.z);
        let norm = q.norm();
        (norm.is_finite() && norm > 1e-9).then(|| nalgebra::UnitQuaternion::from_quaternion(q))
    }

    /// From an nalgebra rotation.
    pub fn from_na(q: &nalgebra::UnitQuaternion<f64>) -> Quaternion {
        Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    fn from_value(v: &Value) -> Result<Pose, ViewError> {
        Ok(Pose {
            position: read(v, "position", Vector3::from_value)?,
            orientation: read(v, "orientation", Quaternion::from_value)?,
        })
    }

    fn to_value(self) -> Value {
        Value::record([("position", self.position.to_value()), ("orientation", self.orientation.to_value())])
    }
}

/// `geometry_msgs/PoseWithCovariance`: covariance row-major over (x, y, z, rot x, rot y, rot z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// 6x6 row-major covariance.
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        PoseWithCovariance { pose: Pose::default(), covariance: [0.0; 36] }
    }
}

impl PoseWithCovariance {
    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(PoseWithCovariance { pose: read(v, "pose", Pose::from_value)?, covariance: array_of(v, &["covariance"])? })
    }

    fn to_value(self) -> Value {
        Value::record([("pose", self.pose.to_value()), ("covariance", floats(&self.covariance))])
    }
}

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

impl Twist {
    fn from_value(v: &Value) -> Result<Twist, ViewError> {
        Ok(Twist { linear: read(v, "linear", Vector3::from_value)?, angular: read(v, "angular", Vector3::from_value)? })
    }

    fn to_value(self) -> Value {
        Value::record([("linear", self.linear.to_value()), ("angular", self.angular.to_value())])
    }
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwistWithCovariance {
    /// Twist.
    pub twist: Twist,
    /// 6x6 row-major covariance.
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        TwistWithCovariance { twist: Twist::default(), covariance: [0.0; 36] }
    }
}

impl TwistWithCovariance {
    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(TwistWithCovariance {
            twist: read(v, "twist", Twist::from_value)?,
            covariance: array_of(v, &["covariance"])?,
        })
    }

    fn to_value(self) -> Value {
        Value::record([("twist", self.twist.to_value()), ("covariance", floats(&self.covariance))])
    }
}

/// Declares a stamped message: `header` plus the listed fields.
macro_rules! stamped {
    ($(#[$doc:meta])* $name:ident, $type_name:literal, { $($(#[$fdoc:meta])* $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Debug, Default, PartialEq)]
        pub struct $name {
            /// Header.
            pub header: Header,
            $($(#[$fdoc])* pub $field: $ty,)*
        }

        impl RosMessage for $name {
            const TYPE_NAME: &'static str = $type_name;

            fn from_value(v: &Value) -> Result<Self, ViewError> {
                Ok($name { header: header_of(v)?, $($field: read(v, stringify!($field), <$ty>::from_value)?,)* })
            }

            fn to_value(&self) -> Value {
                Value::record([("header", self.header.to_value()), $((stringify!($field), self.$field.to_value()),)*])
            }
        }
    };
}

stamped!(
    /// `geometry_msgs/PoseStamped`.
    PoseStamped, "geometry_msgs/msg/PoseStamped", { /// Pose.
    pose: Pose });
stamped!(
    /// `geometry_msgs/PoseWithCovarianceStamped`.
    PoseWithCovarianceStamped, "geometry_msgs/msg/PoseWithCovarianceStamped", { /// Pose and covariance.
    pose: PoseWithCovariance });
stamped!(
    /// `geometry_msgs/TwistWithCovarianceStamped`.
    TwistWithCovarianceStamped, "geometry_msgs/msg/TwistWithCovarianceStamped", { /// Twist and covariance.
    twist: TwistWithCovariance });

/// `nav_msgs/Odometry`: pose in `header.frame_id`, twist in `child_frame_id`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Odometry {
    /// Header; `frame_id` is the pose's frame.
    pub header: Header,
    /// Frame of the twist (the body).
    pub child_frame_id: String,
    /// Pose and covariance.
    pub pose: PoseWithCovariance,
    /// Twist and covariance.
    pub twist: TwistWithCovariance,
}

impl RosMessage for Odometry {
    const TYPE_NAME: &'static str = "nav_msgs/msg/Odometry";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(Odometry {
            header: header_of(v)?,
            child_frame_id: string_of(v, "child_frame_id")?,
            pose: read(v, "pose", PoseWithCovariance::from_value)?,
            twist: read(v, "twist", TwistWithCovariance::from_value)?,
        })
    }

    fn to_value(&self) -> Value {
        Value::record([
            ("header", self.header.to_value()),
            ("child_frame_id", self.child_frame_id.as_str().into()),
            ("pose", self.pose.to_value()),
            ("twist", self.twist.to_value()),
        ])
    }
}

/// `sensor_msgs/Imu`. A covariance whose first element is -1 marks that
/// quantity as not provided (ROS convention).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Imu {
    /// Header; `frame_id` is the IMU's frame.
    pub header: Header,
    /// Orientation of the IMU frame in its world frame.
    pub orientation: Quaternion,
    /// Orientation covariance (row-major, rad²).
    pub orientation_covariance: [f64; 9],
    /// Angular velocity in the IMU frame, rad/s.
    pub angular_velocity: Vector3,
    /// Angular velocity covariance.
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration in the IMU frame, m/s² (gravity included).
    pub linear_acceleration: Vector3,
    /// Linear acceleration covariance.
    pub linear_acceleration_covariance: [f64; 9],
}

impl RosMessage for Imu {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/Imu";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(Imu {
            header: header_of(v)?,
            orientation: read(v, "orientation", Quaternion::from_value)?,
            orientation_covariance: array_of(v, &["orientation_covariance"])?,
            angular_velocity: read(v, "angular_velocity", Vector3::from_value)?,
            angular_velocity_covariance: array_of(v, &["angular_velocity_covariance"])?,
            linear_acceleration: read(v, "linear_acceleration", Vector3::from_value)?,
            linear_acceleration_covariance: array_of(v, &["linear_acceleration_covariance"])?,
        })
    }

    fn to_value(&self) -> Value {
        Value::record([
            ("header", self.header.to_value()),
            ("orientation", self.orientation.to_value()),
            ("orientation_covariance", floats(&self.orientation_covariance)),
            ("angular_velocity", self.angular_velocity.to_value()),
            ("angular_velocity_covariance", floats(&self.angular_velocity_covariance)),
            ("linear_acceleration", self.linear_acceleration.to_value()),
            ("linear_acceleration_covariance", floats(&self.linear_acceleration_covariance)),
        ])
    }
}

/// `sensor_msgs/FluidPressure`: absolute pressure in pascals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FluidPressure {
    /// Header.
    pub header: Header,
    /// Absolute pressure, Pa.
    pub fluid_pressure: f64,
    /// Variance, Pa² (0 = unknown).
    pub variance: f64,
}

impl RosMessage for FluidPressure {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/FluidPressure";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(FluidPressure {
            header: header_of(v)?,
            fluid_pressure: f64_of(v, "fluid_pressure")?,
            variance: f64_of(v, "variance")?,
        })
    }

    fn to_value(&self) -> Value {
        Value::record([
            ("header", self.header.to_value()),
            ("fluid_pressure", self.fluid_pressure.into()),
            ("variance", self.variance.into()),
        ])
    }
}

/// `std_msgs/Float64` (the BlueROV2 camera tilt, in degrees, is one).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Float64 {
    /// The value.
    pub data: f64,
}

impl RosMessage for Float64 {
    const TYPE_NAME: &'static str = "std_msgs/msg/Float64";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(Float64 { data: f64_of(v, "data")? })
    }

    fn to_value(&self) -> Value {
        Value::record([("data", self.data.into())])
    }
}

/// `sensor_msgs/RegionOfInterest`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RegionOfInterest {
    /// Left edge, px.
    pub x_offset: u32,
    /// Top edge, px.
    pub y_offset: u32,
    /// Height, px.
    pub height: u32,
    /// Width, px.
    pub width: u32,
    /// Whether rectification applies.
    pub do_rectify: bool,
}

impl RegionOfInterest {
    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(RegionOfInterest {
            x_offset: u32_of(v, "x_offset")?,
            y_offset: u32_of(v, "y_offset")?,
            height: u32_of(v, "height")?,
            width: u32_of(v, "width")?,
            do_rectify: read(v, "do_rectify", Value::as_bool)?,
        })
    }

    fn to_value(self) -> Value {
        Value::record([
            ("x_offset", Value::UInt(self.x_offset.into())),
            ("y_offset", Value::UInt(self.y_offset.into())),
            ("height", Value::UInt(self.height.into())),
            ("width", Value::UInt(self.width.into())),
            ("do_rectify", self.do_rectify.into()),
        ])
    }
}

/// `sensor_msgs/CameraInfo`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraInfo {
    /// Header; `frame_id` is the optical frame.
    pub header: Header,
    /// Image height, px.
    pub height: u32,
    /// Image width, px.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant` or empty.
    pub distortion_model: String,
    /// Distortion coefficients (plumb_bob: k1, k2, p1, p2, k3).
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major.
    pub k: [f64; 9],
    /// Rectification rotation, row-major.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3x4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

impl RosMessage for CameraInfo {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/CameraInfo";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(CameraInfo {
            header: header_of(v)?,
            height: u32_of(v, "height")?,
            width: u32_of(v, "width")?,
            distortion_model: string_of(v, "distortion_model")?,
            d: read_any(v, &["d", "D"], Value::to_f64_vec)?,
            k: array_of(v, &["k", "K"])?,
            r: array_of(v, &["r", "R"])?,
            p: array_of(v, &["p", "P"])?,
            binning_x: u32_of(v, "binning_x")?,
            binning_y: u32_of(v, "binning_y")?,
            roi: read(v, "roi", RegionOfInterest::from_value)?,
        })
    }

    fn to_value(&self) -> Value {
        Value::record([
            ("header", self.header.to_value()),
            ("height", Value::UInt(self.height.into())),
            ("width", Value::UInt(self.width.into())),
            ("distortion_model", self.distortion_model.as_str().into()),
            ("d", floats(&self.d)),
            ("k", floats(&self.k)),
            ("r", floats(&self.r)),
            ("p", floats(&self.p)),
            ("binning_x", Value::UInt(self.binning_x.into())),
            ("binning_y", Value::UInt(self.binning_y.into())),
            ("roi", self.roi.to_value()),
        ])
    }
}

/// `geometry_msgs/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Transform {
    /// Translation, m.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TransformStamped {
    /// Header; `frame_id` is the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Transform,
}

impl TransformStamped {
    fn from_value(v: &Value) -> Result<Self, ViewError> {
        let transform = read(v, "transform", |t| {
            Ok(Transform {
                translation: read(t, "translation", Vector3::from_value)?,
                rotation: read(t, "rotation", Quaternion::from_value)?,
            })
        })?;
        Ok(TransformStamped { header: header_of(v)?, child_frame_id: string_of(v, "child_frame_id")?, transform })
    }

    fn to_value(&self) -> Value {
        let transform = Value::record([
            ("translation", self.transform.translation.to_value()),
            ("rotation", self.transform.rotation.to_value()),
        ]);
        Value::record([
            ("header", self.header.to_value()),
            ("child_frame_id", self.child_frame_id.as_str().into()),
            ("transform", transform),
        ])
    }
}

/// `tf2_msgs/TFMessage`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl RosMessage for TfMessage {
    const TYPE_NAME: &'static str = "tf2_msgs/msg/TFMessage";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        let transforms = read(v, "transforms", |t| {
            t.as_array()?
                .iter()
                .enumerate()
                .map(|(i, item)| TransformStamped::from_value(item).map_err(|e| e.within(&format!("[{i}]"))))
                .collect()
        })?;
        Ok(TfMessage { transforms })
    }

    fn to_value(&self) -> Value {
        Value::record([("transforms", Value::Array(self.transforms.iter().map(TransformStamped::to_value).collect()))])
    }
}
