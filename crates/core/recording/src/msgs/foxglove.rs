//! Foxglove's schemas (`foxglove.CompressedImage`, `foxglove.PoseInFrame`, ...)
//! read as their ROS 2 twins, so a recording made with the Foxglove SDK, in
//! protobuf or JSON, feeds the same views and roles as a ROS 2 bag.
//!
//! A Foxglove message keeps its stamp in `timestamp` (protobuf's
//! `google.protobuf.Timestamp` `{seconds, nanos}`, or JSON's `{sec, nsec}`)
//! and its frame in `frame_id`; [`to_ros_layout`] moves them into a ROS
//! `header` and renames the rest. Nothing is converted in units: Foxglove's
//! schemas use metres, radians and row-major matrices, as ROS does.

use crate::decode::{Value, ViewError};

use super::read;

/// The ROS 2 type a Foxglove schema is read as, if it has one.
pub fn ros_twin(schema_name: &str) -> Option<&'static str> {
    Some(match schema_name.trim_start_matches('.') {
        "foxglove.CompressedImage" => "sensor_msgs/msg/CompressedImage",
        "foxglove.RawImage" => "sensor_msgs/msg/Image",
        "foxglove.CameraCalibration" => "sensor_msgs/msg/CameraInfo",
        "foxglove.PoseInFrame" | "foxglove.PosesInFrame" => "geometry_msgs/msg/PoseStamped",
        "foxglove.FrameTransform" | "foxglove.FrameTransforms" => "tf2_msgs/msg/TFMessage",
        _ => return None,
    })
}

/// Rewrites a decoded Foxglove message into its ROS twin's layout; other
/// messages pass unchanged. `PosesInFrame` becomes its first pose (a
/// recording with none is an error naming the field).
pub fn to_ros_layout(schema_name: &str, value: Value) -> Result<Value, ViewError> {
    let Some(twin) = ros_twin(schema_name) else { return Ok(value) };
    let header = || -> Result<Value, ViewError> {
        Ok(Value::record([("stamp", read(&value, "timestamp", stamp)?), ("frame_id", field(&value, "frame_id")?)]))
    };
    Ok(match (schema_name.trim_start_matches('.'), twin) {
        ("foxglove.CompressedImage", _) => Value::record([
            ("header", header()?),
            ("format", field(&value, "format")?),
            ("data", field(&value, "data")?),
        ]),
        ("foxglove.RawImage", _) => Value::record([
            ("header", header()?),
            ("height", field(&value, "height")?),
            ("width", field(&value, "width")?),
            ("encoding", field(&value, "encoding")?),
            ("is_bigendian", Value::UInt(0)),
            ("step", field(&value, "step")?),
            ("data", field(&value, "data")?),
        ]),
        ("foxglove.CameraCalibration", _) => Value::record([
            ("header", header()?),
            ("height", field(&value, "height")?),
            ("width", field(&value, "width")?),
            ("distortion_model", field(&value, "distortion_model")?),
            ("d", field(&value, "D")?),
            ("k", field(&value, "K")?),
            ("r", field(&value, "R")?),
            ("p", field(&value, "P")?),
            ("binning_x", Value::UInt(0)),
            ("binning_y", Value::UInt(0)),
            (
                "roi",
                Value::record([
                    ("x_offset", Value::UInt(0)),
                    ("y_offset", Value::UInt(0)),
                    ("height", Value::UInt(0)),
                    ("width", Value::UInt(0)),
                    ("do_rectify", Value::Bool(false)),
                ]),
            ),
        ]),
        ("foxglove.PoseInFrame", _) => Value::record([("header", header()?), ("pose", field(&value, "pose")?)]),
        ("foxglove.PosesInFrame", _) => {
            let first = read(&value, "poses", |p| {
                p.as_array()?.first().cloned().ok_or_else(|| ViewError::new("[0]", "a pose", "an empty list"))
            })?;
            Value::record([("header", header()?), ("pose", first)])
        }
        ("foxglove.FrameTransform", _) => Value::record([("transforms", Value::Array(vec![transform(&value)?]))]),
        _ => {
            let transforms = read(&value, "transforms", |t| {
                t.as_array()?
                    .iter()
                    .enumerate()
                    .map(|(i, t)| transform(t).map_err(|e| e.within(&format!("[{i}]"))))
                    .collect::<Result<Vec<_>, _>>()
            })?;
            Value::record([("transforms", Value::Array(transforms))])
        }
    })
}

fn field(value: &Value, name: &str) -> Result<Value, ViewError> {
    value.field(name).cloned()
}

/// A Foxglove `Time` (JSON `{sec, nsec}`, protobuf `{seconds, nanos}`) as ROS's `{sec, nanosec}`.
fn stamp(value: &Value) -> Result<Value, ViewError> {
    let sec =
        value.get("sec").or_else(|| value.get("seconds")).ok_or_else(|| ViewError::new("sec", "a field", "nothing"))?;
    let nanos =
        value.get("nsec").or_else(|| value.get("nanos")).ok_or_else(|| ViewError::new("nsec", "a field", "nothing"))?;
    Ok(Value::record([("sec", Value::Int(sec.as_i64()?)), ("nanosec", Value::UInt(nanos.as_u64()?))]))
}

/// A `foxglove.FrameTransform` as a `geometry_msgs/TransformStamped`.
fn transform(value: &Value) -> Result<Value, ViewError> {
    Ok(Value::record([
        (
            "header",
            Value::record([
                ("stamp", read(value, "timestamp", stamp)?),
                ("frame_id", field(value, "parent_frame_id")?),
            ]),
        ),
        ("child_frame_id", field(value, "child_frame_id")?),
        (
            "transform",
            Value::record([("translation", field(value, "translation")?), ("rotation", field(value, "rotation")?)]),
        ),
    ]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::decode_json;
    use crate::msgs::{CameraInfo, CompressedImage, PoseStamped, RosMessage, TfMessage};

    fn twin(schema: &str, json: &str) -> Value {
        to_ros_layout(schema, decode_json(json.as_bytes()).unwrap()).unwrap()
    }

    #[test]
    fn json_foxglove_messages_read_as_ros() {
        let image = twin(
            "foxglove.CompressedImage",
            r#"{"timestamp":{"sec":3,"nsec":5},"frame_id":"cam","data":"AAE=","format":"jpeg"}"#,
        );
        let image = CompressedImage::from_value(&image).unwrap();
        assert_eq!((image.header.stamp.sec, image.header.stamp.nanosec), (3, 5));
        assert_eq!((image.header.frame_id.as_str(), image.format.as_str()), ("cam", "jpeg"));
        assert_eq!(image.data, [0, 1]);

        let pose = twin(
            "foxglove.PosesInFrame",
            r#"{"timestamp":{"sec":1,"nsec":0},"frame_id":"map","poses":[
                {"position":{"x":1,"y":2,"z":-0.5},"orientation":{"x":0,"y":0,"z":0,"w":1}}]}"#,
        );
        let pose = PoseStamped::from_value(&pose).unwrap();
        assert_eq!((pose.pose.position.x, pose.pose.position.z), (1.0, -0.5));

        let tf = twin(
            "foxglove.FrameTransforms",
            r#"{"transforms":[{"timestamp":{"sec":0,"nsec":0},"parent_frame_id":"base_link","child_frame_id":"cam",
                "translation":{"x":0.1,"y":0,"z":0},"rotation":{"x":0,"y":0,"z":0,"w":1}}]}"#,
        );
        let tf = TfMessage::from_value(&tf).unwrap();
        assert_eq!(tf.transforms[0].header.frame_id, "base_link");
        assert_eq!(tf.transforms[0].transform.translation.x, 0.1);

        let info = twin(
            "foxglove.CameraCalibration",
            r#"{"timestamp":{"sec":0,"nsec":0},"frame_id":"cam","width":640,"height":480,"distortion_model":"plumb_bob",
                "D":[0,0,0,0,0],"K":[500,0,320,0,500,240,0,0,1],"R":[1,0,0,0,1,0,0,0,1],"P":[500,0,320,0,0,500,240,0,0,0,1,0]}"#,
        );
        let info = CameraInfo::from_value(&info).unwrap();
        assert_eq!((info.width, info.k[2]), (640, 320.0));
    }

    #[test]
    fn protobuf_stamps_and_missing_fields() {
        let v = Value::record([
            ("timestamp", Value::record([("seconds", Value::Int(7)), ("nanos", Value::Int(9))])),
            ("frame_id", Value::from("map")),
        ]);
        let e = to_ros_layout("foxglove.PoseInFrame", v.clone()).unwrap_err();
        assert_eq!(e.path, "pose");
        let empty = Value::record([
            ("timestamp", v.get("timestamp").unwrap().clone()),
            ("frame_id", "m".into()),
            ("poses", Value::Array(vec![])),
        ]);
        assert!(to_ros_layout("foxglove.PosesInFrame", empty).unwrap_err().to_string().contains("empty"));
        // Not a Foxglove schema: unchanged.
        assert_eq!(to_ros_layout("sensor_msgs/msg/Imu", v.clone()).unwrap(), v);
    }
}
