//! ROS 2 CDR, as Fast-DDS / Cyclone DDS and rosbag2 write it.
//!
//! A message is a 4-byte encapsulation header (representation id, big-endian,
//! then two option bytes) followed by the fields in schema order:
//!
//! * `0x0000` / `0x0001`: plain CDR (XCDR1), big / little endian. Primitives are
//!   naturally aligned (1, 2, 4, 8) relative to the end of the header.
//! * `0x0006` / `0x0007`: plain XCDR2 (final types), the same but aligned to at
//!   most 4 bytes, with a `uint32` DHEADER (byte length) before each sequence or
//!   array whose elements are not primitive (strings and structs).
//!
//! Strings are a `uint32` length counting a terminating NUL, the bytes, the NUL;
//! sequences are a `uint32` count then the elements; fixed arrays have no count;
//! nested messages are inline; an empty message takes one byte (rosidl's
//! `structure_needs_at_least_one_member`). `wstring` is a `uint32` character
//! count then 4-byte (XCDR1) or 2-byte (XCDR2) characters. Parameter-list and
//! delimited representations are rejected with an error naming them. Trailing
//! bytes after the last field (padding) are ignored.

use super::msgdef::Schema;
use super::wire::{self, EncodeError, Format, WireError, WireErrorKind};
use super::Value;

/// The representation written in a CDR encapsulation header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encapsulation {
    /// `0x0000`: plain CDR, big endian.
    CdrBigEndian,
    /// `0x0001`: plain CDR, little endian (what rosbag2 records).
    CdrLittleEndian,
    /// `0x0006`: plain XCDR2, big endian.
    Xcdr2BigEndian,
    /// `0x0007`: plain XCDR2, little endian.
    Xcdr2LittleEndian,
}

impl Encapsulation {
    /// The 16-bit representation identifier.
    pub fn id(self) -> u16 {
        match self {
            Encapsulation::CdrBigEndian => 0x0000,
            Encapsulation::CdrLittleEndian => 0x0001,
            Encapsulation::Xcdr2BigEndian => 0x0006,
            Encapsulation::Xcdr2LittleEndian => 0x0007,
        }
    }

    /// The representation for an identifier, if supported.
    pub fn from_id(id: u16) -> Option<Self> {
        Some(match id {
            0x0000 => Encapsulation::CdrBigEndian,
            0x0001 => Encapsulation::CdrLittleEndian,
            0x0006 => Encapsulation::Xcdr2BigEndian,
            0x0007 => Encapsulation::Xcdr2LittleEndian,
            _ => return None,
        })
    }

    fn format(self) -> Format {
        let xcdr2 = matches!(self, Encapsulation::Xcdr2BigEndian | Encapsulation::Xcdr2LittleEndian);
        Format {
            name: "cdr",
            big_endian: matches!(self, Encapsulation::CdrBigEndian | Encapsulation::Xcdr2BigEndian),
            max_align: if xcdr2 { 4 } else { 8 },
            origin: HEADER_LEN,
            nul_strings: true,
            empty_struct_byte: true,
            dheader: xcdr2,
            wchar_size: if xcdr2 { 2 } else { 4 },
        }
    }
}

const HEADER_LEN: usize = 4;

/// Reads the encapsulation header of a CDR message.
pub fn read_encapsulation(data: &[u8]) -> Result<Encapsulation, WireError> {
    let Some(&[hi, lo, _, _]) = data.get(..HEADER_LEN) else {
        return Err(WireError {
            encoding: "cdr",
            path: String::new(),
            offset: 0,
            kind: WireErrorKind::Truncated { len: data.len(), missing: HEADER_LEN.saturating_sub(data.len()) },
        });
    };
    let id = u16::from_be_bytes([hi, lo]);
    Encapsulation::from_id(id).ok_or(WireError {
        encoding: "cdr",
        path: String::new(),
        offset: 0,
        kind: WireErrorKind::Encapsulation { id },
    })
}

/// Decodes one CDR message (header included) of the schema's root type,
/// within the default per-message limit ([`wire::MAX_DECODED_MESSAGE_BYTES`]).
pub fn decode_cdr(schema: &Schema, data: &[u8]) -> Result<Value, WireError> {
    decode_cdr_within(schema, data, wire::MAX_DECODED_MESSAGE_BYTES)
}

/// [`decode_cdr`], building at most `max_decoded_bytes` of values.
pub fn decode_cdr_within(schema: &Schema, data: &[u8], max_decoded_bytes: u64) -> Result<Value, WireError> {
    let encapsulation = read_encapsulation(data)?;
    wire::decode(schema, encapsulation.format(), data, HEADER_LEN, max_decoded_bytes)
}

/// Encodes `value` as little-endian plain CDR with header `00 01 00 00`.
///
/// Each field accepts the variants a decoder produces; numeric fields take any
/// numeric variant (range-checked), byte arrays take `Bytes`, an `Array` of
/// small integers or a base64 string. Extra struct fields are ignored.
pub fn encode_cdr(schema: &Schema, value: &Value) -> Result<Vec<u8>, EncodeError> {
    encode_cdr_as(schema, value, Encapsulation::CdrLittleEndian)
}

/// Encodes `value` in the given representation (see [`encode_cdr`]).
pub fn encode_cdr_as(schema: &Schema, value: &Value, encapsulation: Encapsulation) -> Result<Vec<u8>, EncodeError> {
    let [hi, lo] = encapsulation.id().to_be_bytes();
    wire::encode(schema, encapsulation.format(), value, &[hi, lo, 0, 0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::msgdef::parse_ros2msg;

    fn hex(s: &str) -> Vec<u8> {
        let s: String = s.split_whitespace().collect();
        (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
    }

    const STAMPED: &str = "std_msgs/Header header\nfloat64 data\n";

    fn stamped(sec: i64, nanosec: u64, frame: &str, data: f64) -> Value {
        Value::record([
            (
                "header",
                Value::record([
                    ("stamp", Value::record([("sec", Value::Int(sec)), ("nanosec", Value::UInt(nanosec))])),
                    ("frame_id", Value::from(frame)),
                ]),
            ),
            ("data", Value::Float(data)),
        ])
    }

    #[test]
    fn known_bytes_little_endian() {
        let schema = parse_ros2msg("test_msgs/msg/Stamped", STAMPED).unwrap();
        // header | sec=1 | nanosec=2 | len=4 "map\0" | pad to 8 (offset 16 rel) | 1.5
        let bytes = hex("00010000 01000000 02000000 04000000 6d617000 \
             000000000000f83f");
        // rel offset after string = 16, already 8-aligned: no padding.
        let v = stamped(1, 2, "map", 1.5);
        assert_eq!(encode_cdr(&schema, &v).unwrap(), bytes);
        assert_eq!(decode_cdr(&schema, &bytes).unwrap(), v);

        // A 1-byte frame id ("a"): len=2 "a\0" ends at rel 14 -> 2 bytes pad.
        let bytes = hex("00010000 01000000 02000000 02000000 6100 0000 000000000000f83f");
        let v = stamped(1, 2, "a", 1.5);
        assert_eq!(encode_cdr(&schema, &v).unwrap(), bytes);
        assert_eq!(decode_cdr(&schema, &bytes).unwrap(), v);
    }

    #[test]
    fn known_bytes_big_endian() {
        let schema = parse_ros2msg("test_msgs/msg/Stamped", STAMPED).unwrap();
        // Empty frame id: len=1 "\0" ends at rel 13 -> 3 bytes pad.
        let bytes = hex("00000000 ffffffff 3b9ac9ff 00000001 00 000000 3ff8000000000000");
        let v = stamped(-1, 999_999_999, "", 1.5);
        assert_eq!(decode_cdr(&schema, &bytes).unwrap(), v);
        assert_eq!(encode_cdr_as(&schema, &v, Encapsulation::CdrBigEndian).unwrap(), bytes);
    }

    #[test]
    fn xcdr2_aligns_to_four_and_uses_dheaders() {
        let schema = parse_ros2msg("t/msg/X", "uint8 a\nfloat64 b\nstring[] names\n").unwrap();
        let v = Value::record([
            ("a", Value::UInt(7)),
            ("b", Value::Float(2.0)),
            ("names", Value::Array(vec![Value::from("ab")])),
        ]);
        let bytes = encode_cdr_as(&schema, &v, Encapsulation::Xcdr2LittleEndian).unwrap();
        let expected = hex("00070000 07000000 0000000000000040 \
             0b000000 01000000 03000000 616200");
        assert_eq!(bytes, expected);
        assert_eq!(decode_cdr(&schema, &bytes).unwrap(), v);
        // A wrong DHEADER is caught.
        let mut bad = expected.clone();
        bad[16] = 0x0a;
        let e = decode_cdr(&schema, &bad).unwrap_err();
        assert!(e.to_string().contains("DHEADER declares 10 bytes but the elements take 11"), "{e}");
    }

    #[test]
    fn rejects_other_encapsulations() {
        let schema = parse_ros2msg("t/msg/X", "uint8 a\n").unwrap();
        for id in [0x0002u16, 0x0003, 0x0008, 0x0009, 0x000a, 0x000b, 0x0100] {
            let [hi, lo] = id.to_be_bytes();
            let e = decode_cdr(&schema, &[hi, lo, 0, 0, 1]).unwrap_err();
            assert!(matches!(e.kind, WireErrorKind::Encapsulation { .. }));
            assert!(e.to_string().starts_with(&format!("cdr: unsupported encapsulation 0x{id:04x}")), "{e}");
        }
        let e = decode_cdr(&schema, &[0, 1]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cdr: message ends at byte 2 inside the encapsulation header (expected 2 more bytes)"
        );
    }

    #[test]
    fn huge_sequence_errors_without_allocating() {
        let schema = parse_ros2msg("t/msg/X", "uint32 a\nfloat64[] data\n").unwrap();
        // a = 5, then count 1_000_000 with 12 bytes following.
        let mut bytes = hex("00010000 05000000 40420f00");
        bytes.extend_from_slice(&[0; 12]);
        let e = decode_cdr(&schema, &bytes).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cdr: field `data` at byte 8: sequence of 1000000 elements needs 8000000 bytes, 12 remain"
        );
        // Same for strings and u32::MAX counts.
        let schema = parse_ros2msg("t/msg/X", "string s\nuint8[] b\n").unwrap();
        let e = decode_cdr(&schema, &hex("00010000 ffffffff 00")).unwrap_err();
        assert_eq!(e.to_string(), "cdr: field `s` at byte 4: string of 4294967295 bytes, 1 remain");
        let e = decode_cdr(&schema, &hex("00010000 01000000 00 000000 ffffffff")).unwrap_err();
        assert!(e.to_string().contains("field `b` at byte 12: sequence of 4294967295 elements"), "{e}");
    }

    #[test]
    fn empty_message_takes_one_byte() {
        let schema = parse_ros2msg("t/msg/X", "std_msgs/Empty[] e\nuint8 x\n===\nMSG: std_msgs/Empty\n").unwrap();
        let v = Value::record([
            ("e", Value::Array(vec![Value::Struct(vec![]), Value::Struct(vec![])])),
            ("x", Value::UInt(9)),
        ]);
        let bytes = encode_cdr(&schema, &v).unwrap();
        assert_eq!(bytes, hex("00010000 02000000 00 00 09"));
        assert_eq!(decode_cdr(&schema, &bytes).unwrap(), v);
    }

    #[test]
    fn lenient_strings() {
        let schema = parse_ros2msg("t/msg/X", "string a\nstring b\n").unwrap();
        // Length 0 (no NUL) and invalid UTF-8.
        let v = decode_cdr(&schema, &hex("00010000 00000000 03000000 ff6100")).unwrap();
        assert_eq!(v.get("a"), Some(&Value::from("")));
        assert_eq!(v.get("b"), Some(&Value::from("\u{fffd}a")));
    }

    #[test]
    fn wstrings() {
        let schema = parse_ros2msg("t/msg/X", "wstring w\nwstring<=3 v\n").unwrap();
        let v = Value::record([("w", Value::from("hé✓")), ("v", Value::from(""))]);
        for enc in [Encapsulation::CdrLittleEndian, Encapsulation::Xcdr2BigEndian] {
            let bytes = encode_cdr_as(&schema, &v, enc).unwrap();
            assert_eq!(decode_cdr(&schema, &bytes).unwrap(), v);
        }
        let long = Value::record([("w", Value::from("")), ("v", Value::from("abcd"))]);
        let e = encode_cdr(&schema, &long).unwrap_err();
        assert_eq!(e.to_string(), "encode: field `v`: 4 exceeds the bound of 3");
    }

    #[test]
    fn encode_errors_name_the_field() {
        let schema = parse_ros2msg("test_msgs/msg/Stamped", STAMPED).unwrap();
        let v = Value::record([
            ("header", Value::record([("stamp", Value::record([("sec", Value::Int(1))]))])),
            ("data", Value::Float(0.0)),
        ]);
        let e = encode_cdr(&schema, &v).unwrap_err();
        assert_eq!(e.to_string(), "encode: field `header.stamp.nanosec`: missing");
        let mut v = stamped(1, 2, "x", 0.0);
        if let Value::Struct(fields) = &mut v {
            fields[1].1 = Value::from("nope");
        }
        let e = encode_cdr(&schema, &v).unwrap_err();
        assert_eq!(e.to_string(), "encode: field `data`: expected a number, found a string");
        let v = stamped(1, 1 << 40, "x", 0.0);
        let e = encode_cdr(&schema, &v).unwrap_err();
        assert_eq!(e.to_string(), "encode: field `header.stamp.nanosec`: 1099511627776 does not fit in uint32");
        let arr = parse_ros2msg("t/msg/A", "float64[3] k\n").unwrap();
        let e = encode_cdr(&arr, &Value::record([("k", Value::from(vec![1.0, 2.0]))])).unwrap_err();
        assert_eq!(e.to_string(), "encode: field `k`: fixed array of 3 elements, found 2");
    }
}
