//! ROS 1 serialization (`ros1` message encoding).
//!
//! Little-endian, no alignment and no header: fields back to back in schema
//! order; strings and variable-length arrays are prefixed with a `uint32`
//! length (strings carry no NUL); fixed arrays have no prefix; `time` is
//! `uint32 sec, uint32 nsec` and `duration` `int32 sec, int32 nsec`, decoded as
//! structs `{sec, nsec}`; empty messages take no bytes.

use super::msgdef::Schema;
use super::wire::{self, EncodeError, Format, WireError};
use super::Value;

const FORMAT: Format = Format {
    name: "ros1",
    big_endian: false,
    max_align: 1,
    origin: 0,
    nul_strings: false,
    empty_struct_byte: false,
    dheader: false,
    wchar_size: 4,
};

/// Decodes one ROS 1 serialized message of the schema's root type, within
/// the default per-message limit ([`wire::MAX_DECODED_MESSAGE_BYTES`]).
pub fn decode_ros1(schema: &Schema, data: &[u8]) -> Result<Value, WireError> {
    decode_ros1_within(schema, data, wire::MAX_DECODED_MESSAGE_BYTES)
}

/// [`decode_ros1`], building at most `max_decoded_bytes` of values.
pub fn decode_ros1_within(schema: &Schema, data: &[u8], max_decoded_bytes: u64) -> Result<Value, WireError> {
    wire::decode(schema, FORMAT, data, 0, max_decoded_bytes)
}

/// Encodes `value` in ROS 1 serialization, accepting the same variants as
/// [`super::cdr::encode_cdr`].
pub fn encode_ros1(schema: &Schema, value: &Value) -> Result<Vec<u8>, EncodeError> {
    wire::encode(schema, FORMAT, value, &[])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::msgdef::parse_ros1msg;

    #[test]
    fn known_bytes() {
        let schema =
            parse_ros1msg("std_msgs/Float64Stamped", "Header header\nfloat64 data\nbyte b\nchar c\nduration d\n")
                .unwrap();
        let v = Value::record([
            (
                "header",
                Value::record([
                    ("seq", Value::UInt(7)),
                    ("stamp", Value::record([("sec", Value::UInt(1)), ("nsec", Value::UInt(2))])),
                    ("frame_id", Value::from("map")),
                ]),
            ),
            ("data", Value::Float(1.5)),
            ("b", Value::Int(-1)),
            ("c", Value::UInt(200)),
            ("d", Value::record([("sec", Value::Int(-3)), ("nsec", Value::Int(-4))])),
        ]);
        let mut expected = vec![7, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'm', b'a', b'p'];
        expected.extend_from_slice(&1.5f64.to_le_bytes());
        expected.extend_from_slice(&[0xff, 200]);
        expected.extend_from_slice(&(-3i32).to_le_bytes());
        expected.extend_from_slice(&(-4i32).to_le_bytes());
        assert_eq!(encode_ros1(&schema, &v).unwrap(), expected);
        assert_eq!(decode_ros1(&schema, &expected).unwrap(), v);
        let e = decode_ros1(&schema, &expected[..17]).unwrap_err();
        assert_eq!(e.to_string(), "ros1: field `header.frame_id` at byte 12: string of 3 bytes, 1 remain");
        let e = decode_ros1(&schema, &expected[..20]).unwrap_err();
        assert_eq!(e.to_string(), "ros1: message ends at byte 20 inside field `data` (expected 7 more bytes)");
    }

    #[test]
    fn empty_messages_take_no_bytes() {
        let schema = parse_ros1msg("a/B", "std_msgs/Empty e\nuint8[] x\n===\nMSG: std_msgs/Empty\n").unwrap();
        let v = Value::record([("e", Value::Struct(vec![])), ("x", Value::Bytes(vec![1, 2]))]);
        let bytes = encode_ros1(&schema, &v).unwrap();
        assert_eq!(bytes, [2, 0, 0, 0, 1, 2]);
        assert_eq!(decode_ros1(&schema, &bytes).unwrap(), v);
    }
}
