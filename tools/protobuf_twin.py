"""Write a recording's protobuf twin, as the Foxglove SDK would record it.

    python tools/protobuf_twin.py IN.mcap OUT.mcap [--json]

Reads a ROS 2 recording (CDR, with mcap-ros2-support) and writes every
message again in protobuf (with mcap-protobuf-support), so that rovmap can be
checked to replay both the same way. Types with a Foxglove schema take it,
from `foxglove-schemas-protobuf`:

    sensor_msgs/CompressedImage -> foxglove.CompressedImage
    sensor_msgs/Image           -> foxglove.RawImage
    sensor_msgs/CameraInfo      -> foxglove.CameraCalibration
    geometry_msgs/PoseStamped   -> foxglove.PoseInFrame
    tf2_msgs/TFMessage          -> foxglove.FrameTransforms

Types Foxglove has no schema for (IMU, pressure, a Float64) are written as
ROS-shaped protobuf messages (`sensor_msgs.msg.Imu`, ...) declared here, as a
lab using protobuf throughout would declare its own. The recording's
metadata records are copied. Nothing here is rovmap's code: the test compares
rovmap's replay of the twin with its replay of the original.

With --json the same messages are written in Foxglove's JSON encoding
instead (`json` channels, `jsonschema` schemas; times as {sec, nsec}, bytes
as base64), the ROS-shaped ones under their ROS names (`sensor_msgs/msg/Imu`).

Needs: pip install mcap mcap-ros2-support mcap-protobuf-support foxglove-schemas-protobuf
"""

import base64
import json
import sys

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from mcap_protobuf.writer import Writer
from mcap_ros2.decoder import DecoderFactory

from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

F = descriptor_pb2.FieldDescriptorProto


def ros_shaped_types():
    """ROS 2 messages without a Foxglove schema, declared in protobuf."""
    pool = descriptor_pool.DescriptorPool()

    def add(package, deps, messages):
        file = descriptor_pb2.FileDescriptorProto(
            name=package.replace(".", "/") + ".proto", package=package, syntax="proto3", dependency=deps
        )
        for name, fields in messages:
            m = file.message_type.add(name=name)
            for number, (field_name, kind, type_name, repeated) in enumerate(fields, start=1):
                f = m.field.add(name=field_name, number=number, type=kind)
                f.label = F.LABEL_REPEATED if repeated else F.LABEL_OPTIONAL
                if type_name:
                    f.type_name = type_name
        pool.Add(file)

    def msg(type_name):
        return (F.TYPE_MESSAGE, type_name)

    add("builtin_interfaces.msg", [], [("Time", [("sec", F.TYPE_INT32, None, False), ("nanosec", F.TYPE_UINT32, None, False)])])
    add(
        "std_msgs.msg",
        ["builtin_interfaces/msg.proto"],
        [
            ("Header", [("stamp", *msg(".builtin_interfaces.msg.Time"), False), ("frame_id", F.TYPE_STRING, None, False)]),
            ("Float64", [("data", F.TYPE_DOUBLE, None, False)]),
        ],
    )
    xyz = [(axis, F.TYPE_DOUBLE, None, False) for axis in "xyz"]
    add("geometry_msgs.msg", [], [("Vector3", xyz), ("Quaternion", xyz + [("w", F.TYPE_DOUBLE, None, False)])])
    header = ("header", *msg(".std_msgs.msg.Header"), False)
    covariance = lambda name: (name, F.TYPE_DOUBLE, None, True)  # noqa: E731
    add(
        "sensor_msgs.msg",
        ["std_msgs/msg.proto", "geometry_msgs/msg.proto"],
        [
            (
                "Imu",
                [
                    header,
                    ("orientation", *msg(".geometry_msgs.msg.Quaternion"), False),
                    covariance("orientation_covariance"),
                    ("angular_velocity", *msg(".geometry_msgs.msg.Vector3"), False),
                    covariance("angular_velocity_covariance"),
                    ("linear_acceleration", *msg(".geometry_msgs.msg.Vector3"), False),
                    covariance("linear_acceleration_covariance"),
                ],
            ),
            ("FluidPressure", [header, ("fluid_pressure", F.TYPE_DOUBLE, None, False), ("variance", F.TYPE_DOUBLE, None, False)]),
        ],
    )
    return {
        name: message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
        for name in ["std_msgs.msg.Float64", "sensor_msgs.msg.Imu", "sensor_msgs.msg.FluidPressure"]
    }


def stamp(t):
    return Timestamp(seconds=t.sec, nanos=t.nanosec)


def copy_fields(target, source, names):
    for name in names:
        value = getattr(source, name)
        field = getattr(target, name)
        if hasattr(field, "extend"):
            field.extend(value)
        elif hasattr(field, "CopyFrom"):
            copy_fields(field, value, [f.name for f in field.DESCRIPTOR.fields])
        else:
            setattr(target, name, value)


def ros_header(target, source):
    target.header.stamp.sec = source.header.stamp.sec
    target.header.stamp.nanosec = source.header.stamp.nanosec
    target.header.frame_id = source.header.frame_id


def convert(schema, m, ros):
    if schema.endswith("CompressedImage"):
        return CompressedImage(timestamp=stamp(m.header.stamp), frame_id=m.header.frame_id, data=bytes(m.data), format=m.format)
    if schema.endswith("/Image"):
        return RawImage(
            timestamp=stamp(m.header.stamp), frame_id=m.header.frame_id, width=m.width, height=m.height,
            encoding=m.encoding, step=m.step, data=bytes(m.data),
        )
    if schema.endswith("CameraInfo"):
        return CameraCalibration(
            timestamp=stamp(m.header.stamp), frame_id=m.header.frame_id, width=m.width, height=m.height,
            distortion_model=m.distortion_model, D=list(m.d), K=list(m.k), R=list(m.r), P=list(m.p),
        )
    if schema.endswith("PoseStamped"):
        out = PoseInFrame(timestamp=stamp(m.header.stamp), frame_id=m.header.frame_id)
        copy_fields(out.pose.position, m.pose.position, "xyz")
        copy_fields(out.pose.orientation, m.pose.orientation, "xyzw")
        return out
    if schema.endswith("TFMessage"):
        out = FrameTransforms()
        for t in m.transforms:
            f = FrameTransform(
                timestamp=stamp(t.header.stamp), parent_frame_id=t.header.frame_id, child_frame_id=t.child_frame_id
            )
            copy_fields(f.translation, t.transform.translation, "xyz")
            copy_fields(f.rotation, t.transform.rotation, "xyzw")
            out.transforms.append(f)
        return out
    if schema.endswith("Imu"):
        out = ros["sensor_msgs.msg.Imu"]()
        ros_header(out, m)
        copy_fields(out, m, [f.name for f in out.DESCRIPTOR.fields if f.name != "header"])
        return out
    if schema.endswith("FluidPressure"):
        out = ros["sensor_msgs.msg.FluidPressure"]()
        ros_header(out, m)
        out.fluid_pressure, out.variance = m.fluid_pressure, m.variance
        return out
    if schema.endswith("Float64"):
        return ros["std_msgs.msg.Float64"](data=m.data)
    raise SystemExit(f"protobuf_twin: no protobuf twin for `{schema}`")


def json_value(message):
    """A protobuf message in Foxglove's JSON encoding."""
    out = {}
    for field in message.DESCRIPTOR.fields:
        value = getattr(message, field.name)
        one = lambda v: json_value(v) if field.message_type else (  # noqa: E731
            base64.b64encode(v).decode() if isinstance(v, bytes) else v
        )
        if field.message_type and field.message_type.full_name == "google.protobuf.Timestamp":
            out[field.name] = {"sec": value.seconds, "nsec": value.nanos}
        elif field.is_repeated if hasattr(field, "is_repeated") else field.label == F.LABEL_REPEATED:
            out[field.name] = [one(v) for v in value]
        else:
            out[field.name] = one(value)
    return out


class JsonWriter:
    """The protobuf writer's interface, writing Foxglove's JSON encoding."""

    def __init__(self, output):
        self._writer = McapWriter(output)
        self._writer.start(profile="", library="rovmap tools/protobuf_twin.py --json")
        self._channels = {}

    def add_metadata(self, name, data):
        self._writer.add_metadata(name, data)

    def write_message(self, topic, message, log_time, publish_time):
        if topic not in self._channels:
            name = message.DESCRIPTOR.full_name
            if not name.startswith("foxglove."):
                package, _, kind = name.rpartition(".")
                name = package.replace(".", "/") + "/" + kind
            schema = json.dumps({"title": name, "type": "object"}).encode()
            schema_id = self._writer.register_schema(name=name, encoding="jsonschema", data=schema)
            self._channels[topic] = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
        data = json.dumps(json_value(message)).encode()
        self._writer.add_message(self._channels[topic], log_time=log_time, data=data, publish_time=publish_time)

    def finish(self):
        self._writer.finish()


def main(source, target, as_json=False):
    ros = ros_shaped_types()
    with open(source, "rb") as f_in, open(target, "wb") as f_out:
        reader = make_reader(f_in, decoder_factories=[DecoderFactory()])
        writer = JsonWriter(f_out) if as_json else Writer(f_out)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, dict(record.metadata))
        count = 0
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out = convert(schema.name, decoded, ros)
            writer.write_message(channel.topic, out, log_time=message.log_time, publish_time=message.publish_time)
            count += 1
        writer.finish()
    print(f"protobuf_twin: wrote {target} ({count} messages)")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--json"]
    if len(args) != 2:
        raise SystemExit(__doc__)
    main(args[0], args[1], as_json="--json" in sys.argv[1:])
