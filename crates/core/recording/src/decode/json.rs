//! The `json` message encoding (schema encoding `jsonschema`, or no schema).
//!
//! Objects become [`Value::Struct`] with keys in document order, non-negative
//! integers [`Value::UInt`], negative ones [`Value::Int`], other numbers
//! [`Value::Float`], `null` `Float(NaN)`. The JSON schema itself is not used:
//! the document is taken as it is. Nesting is limited by serde_json's recursion
//! limit (128), so hostile input cannot exhaust the stack.

use std::fmt;

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};

use super::Value;

/// A JSON message could not be parsed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("json: {message}")]
pub struct JsonError {
    /// serde_json's description, with line and column.
    pub message: String,
}

/// Parses a JSON message into a [`Value`].
pub fn decode_json(data: &[u8]) -> Result<Value, JsonError> {
    serde_json::from_slice::<JsonValue>(data).map(|v| v.0).map_err(|e| JsonError { message: e.to_string() })
}

/// Writes `value` as JSON via [`Value::to_json`] (bytes as base64, non-finite floats as `null`).
pub fn encode_json(value: &Value) -> Vec<u8> {
    serde_json::to_vec(&value.to_json()).unwrap_or_default()
}

/// A [`Value`] built straight from the JSON tokens, keeping object key order.
struct JsonValue(Value);

impl<'de> Deserialize<'de> for JsonValue {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(ValueVisitor).map(JsonValue)
    }
}

struct ValueVisitor;

impl<'de> Visitor<'de> for ValueVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Value, E> {
        Ok(if v >= 0 { Value::UInt(v as u64) } else { Value::Int(v) })
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Value, E> {
        Ok(Value::UInt(v))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Value, E> {
        Ok(Value::Float(v))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_owned()))
    }

    fn visit_string<E: de::Error>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }

    fn visit_unit<E: de::Error>(self) -> Result<Value, E> {
        Ok(Value::Float(f64::NAN))
    }

    fn visit_none<E: de::Error>(self) -> Result<Value, E> {
        Ok(Value::Float(f64::NAN))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        // The size hint is not trusted for allocation.
        let mut items = Vec::new();
        while let Some(JsonValue(v)) = seq.next_element()? {
            items.push(v);
        }
        Ok(Value::Array(items))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut fields = Vec::new();
        while let Some((k, JsonValue(v))) = map.next_entry::<String, JsonValue>()? {
            fields.push((k, v));
        }
        Ok(Value::Struct(fields))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_in_document_order() {
        let v = decode_json(br#"{"z": 1, "a": -2, "m": [1.5, "s", true, null, {}], "b": {"y": 0}}"#).unwrap();
        let Value::Struct(fields) = &v else { panic!("{v:?}") };
        let keys: Vec<&str> = fields.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["z", "a", "m", "b"]);
        assert_eq!(v.get("z"), Some(&Value::UInt(1)));
        assert_eq!(v.get("a"), Some(&Value::Int(-2)));
        let m = v.get("m").unwrap().as_array().unwrap();
        assert_eq!(m[0], Value::Float(1.5));
        assert_eq!(m[1], Value::from("s"));
        assert_eq!(m[2], Value::Bool(true));
        assert!(matches!(m[3], Value::Float(x) if x.is_nan()));
        assert_eq!(m[4], Value::Struct(vec![]));
    }

    #[test]
    fn round_trips_through_to_json() {
        let v = Value::record([
            ("bytes", Value::Bytes(vec![0, 1, 255])),
            ("neg", Value::Int(-5)),
            ("f", Value::Float(0.1)),
            ("nan", Value::Float(f64::NAN)),
            ("s", Value::from("é\"\n")),
            ("arr", Value::Array(vec![Value::UInt(u64::MAX), Value::Bool(false)])),
        ]);
        let back = decode_json(&encode_json(&v)).unwrap();
        assert_eq!(back.to_json(), v.to_json());
        assert_eq!(back.get("bytes").unwrap().to_bytes().unwrap().as_ref(), &[0, 1, 255]);
    }

    #[test]
    fn bad_json_errors() {
        for bad in [&b""[..], b"{", b"[1,", b"{\"a\" 1}", b"\xff", b"nul"] {
            let e = decode_json(bad).unwrap_err();
            assert!(e.to_string().starts_with("json: "), "{e}");
        }
        let deep = "[".repeat(100_000);
        assert!(decode_json(deep.as_bytes()).unwrap_err().message.contains("recursion"));
    }
}
