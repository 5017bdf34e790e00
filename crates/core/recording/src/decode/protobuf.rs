//! The `protobuf` message encoding: the schema record holds a serialized
//! `google.protobuf.FileDescriptorSet`, the schema name is the message's full
//! name (e.g. `foxglove.CompressedImage`), as Foxglove's SDK and
//! `mcap-protobuf-support` write them.
//!
//! Messages decode by descriptor into [`Value::Struct`] with fields in
//! declaration order. proto3 leaves fields at their default off the wire, so
//! every field of the descriptor is present in the tree with its default
//! value, except members of a real `oneof`, which appear only when set.
//! `bytes` become [`Value::Bytes`], enums [`Value::Int`], maps a struct keyed
//! by the key's text.

use prost::Message;
use prost_reflect::prost_types::FileDescriptorSet;
use prost_reflect::{DescriptorPool, DynamicMessage, FieldDescriptor, Kind, MapKey, MessageDescriptor, ReflectMessage};

use super::{EncodeError, EncodeErrorKind, Value};

/// A protobuf schema or message could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ProtobufError {
    /// The schema data is not a FileDescriptorSet.
    #[error("protobuf schema `{schema_name}`: the schema data is not a FileDescriptorSet: {message}")]
    Descriptors {
        /// The schema's name.
        schema_name: String,
        /// prost-reflect's description.
        message: String,
    },
    /// The FileDescriptorSet does not define the schema's message.
    #[error("protobuf schema `{schema_name}`: its FileDescriptorSet defines no message of that name (it defines: {defined})")]
    NoSuchMessage {
        /// The schema's name.
        schema_name: String,
        /// Messages it does define (the first few).
        defined: String,
    },
    /// A message's bytes do not parse.
    #[error("protobuf: {message}")]
    Message {
        /// prost's description.
        message: String,
    },
}

/// Finds the message `schema_name` in a serialized FileDescriptorSet.
pub fn protobuf_descriptor(schema_name: &str, descriptor_set: &[u8]) -> Result<MessageDescriptor, ProtobufError> {
    let error = |message: String| ProtobufError::Descriptors { schema_name: schema_name.to_string(), message };
    let set = FileDescriptorSet::decode(descriptor_set).map_err(|e| error(e.to_string()))?;
    // prost-reflect 0.16 panics building its error for an unknown `syntax`
    // (found by rovmap-fuzz): refused here first, by name.
    for file in &set.file {
        if let Some(syntax) = file.syntax.as_deref().filter(|s| !matches!(*s, "proto2" | "proto3")) {
            return Err(error(format!(
                "file `{}` declares syntax `{syntax}`; proto2 and proto3 are read",
                file.name.as_deref().unwrap_or("")
            )));
        }
    }
    let pool = DescriptorPool::from_file_descriptor_set(set).map_err(|e| error(e.to_string()))?;
    let name = schema_name.trim_start_matches('.');
    pool.get_message_by_name(name).ok_or_else(|| {
        let defined: Vec<String> = pool.all_messages().take(8).map(|m| m.full_name().to_string()).collect();
        ProtobufError::NoSuchMessage { schema_name: schema_name.to_string(), defined: defined.join(", ") }
    })
}

/// Decodes one protobuf message of type `descriptor`.
pub fn decode_protobuf(descriptor: &MessageDescriptor, data: &[u8]) -> Result<Value, ProtobufError> {
    let message = DynamicMessage::decode(descriptor.clone(), data)
        .map_err(|e| ProtobufError::Message { message: format!("{} (message of {} bytes)", e, data.len()) })?;
    Ok(message_value(&message))
}

/// Encodes `value` as a protobuf message of type `descriptor`: the inverse of
/// [`decode_protobuf`]. Fields the value lacks are left at their defaults.
pub fn encode_protobuf(descriptor: &MessageDescriptor, value: &Value) -> Result<Vec<u8>, EncodeError> {
    Ok(dynamic_message(descriptor, value)?.encode_to_vec())
}

fn dynamic_message(descriptor: &MessageDescriptor, value: &Value) -> Result<DynamicMessage, EncodeError> {
    let Value::Struct(_) = value else {
        return Err(wrong_type("a struct", value));
    };
    let mut message = DynamicMessage::new(descriptor.clone());
    for field in descriptor.fields() {
        let Some(v) = value.get(field.name()) else { continue };
        let encoded = field_of(&field, v).map_err(|e| e.within_field(field.name()))?;
        message.set_field(&field, encoded);
    }
    Ok(message)
}

fn wrong_type(expected: &'static str, found: &Value) -> EncodeError {
    EncodeError::new(EncodeErrorKind::WrongType { expected, found: found.kind().to_string() })
}

fn field_of(field: &FieldDescriptor, value: &Value) -> Result<prost_reflect::Value, EncodeError> {
    if field.is_list() {
        let items: Result<Vec<prost_reflect::Value>, EncodeError> = match value {
            Value::Bytes(bytes) => bytes.iter().map(|&b| scalar_of(&field.kind(), &Value::UInt(b.into()))).collect(),
            Value::Array(items) => items
                .iter()
                .enumerate()
                .map(|(i, v)| scalar_of(&field.kind(), v).map_err(|e| e.within_index(i)))
                .collect(),
            other => return Err(wrong_type("an array", other)),
        };
        return Ok(prost_reflect::Value::List(items?));
    }
    if field.is_map() {
        return Err(EncodeError::new(EncodeErrorKind::WrongType { expected: "no map field", found: "a map".into() }));
    }
    scalar_of(&field.kind(), value)
}

fn scalar_of(kind: &Kind, value: &Value) -> Result<prost_reflect::Value, EncodeError> {
    use prost_reflect::Value as P;
    let int = |ty: &'static str| value.as_i64().map_err(|_| wrong_type("an integer", value)).map(|x| (x, ty));
    let out_of_range =
        |x: i64, ty: &'static str| EncodeError::new(EncodeErrorKind::OutOfRange { value: x.to_string(), ty });
    Ok(match kind {
        Kind::Double => P::F64(value.as_f64().map_err(|_| wrong_type("a number", value))?),
        Kind::Float => P::F32(value.as_f64().map_err(|_| wrong_type("a number", value))? as f32),
        Kind::Bool => match value {
            Value::Bool(b) => P::Bool(*b),
            other => return Err(wrong_type("a bool", other)),
        },
        Kind::Int32 | Kind::Sint32 | Kind::Sfixed32 => {
            let (x, ty) = int("int32")?;
            P::I32(i32::try_from(x).map_err(|_| out_of_range(x, ty))?)
        }
        Kind::Int64 | Kind::Sint64 | Kind::Sfixed64 => P::I64(int("int64")?.0),
        Kind::Uint32 | Kind::Fixed32 => {
            let (x, ty) = int("uint32")?;
            P::U32(u32::try_from(x).map_err(|_| out_of_range(x, ty))?)
        }
        Kind::Uint64 | Kind::Fixed64 => P::U64(value.as_u64().map_err(|_| wrong_type("a uint64", value))?),
        Kind::Enum(_) => {
            let (x, ty) = int("enum")?;
            P::EnumNumber(i32::try_from(x).map_err(|_| out_of_range(x, ty))?)
        }
        Kind::String => P::String(value.as_str().map_err(|_| wrong_type("a string", value))?.to_string()),
        Kind::Bytes => P::Bytes(value.to_bytes().map_err(|_| wrong_type("bytes", value))?.to_vec().into()),
        Kind::Message(descriptor) => P::Message(dynamic_message(descriptor, value)?),
    })
}

fn message_value(message: &DynamicMessage) -> Value {
    let fields = message
        .descriptor()
        .fields()
        .filter(|f| f.containing_oneof().is_none_or(|o| o.is_synthetic()) || message.has_field(f))
        .map(|f| (f.name().to_string(), field_value(&message.get_field(&f))))
        .collect();
    Value::Struct(fields)
}

fn field_value(value: &prost_reflect::Value) -> Value {
    use prost_reflect::Value as P;
    match value {
        P::Bool(b) => Value::Bool(*b),
        P::I32(x) => Value::Int(i64::from(*x)),
        P::I64(x) => Value::Int(*x),
        P::U32(x) => Value::UInt(u64::from(*x)),
        P::U64(x) => Value::UInt(*x),
        P::F32(x) => Value::Float(f64::from(*x)),
        P::F64(x) => Value::Float(*x),
        P::String(s) => Value::String(s.clone()),
        P::Bytes(b) => Value::Bytes(b.to_vec()),
        P::EnumNumber(x) => Value::Int(i64::from(*x)),
        P::Message(m) => message_value(m),
        P::List(items) => Value::Array(items.iter().map(field_value).collect()),
        P::Map(entries) => {
            let mut fields: Vec<(String, Value)> =
                entries.iter().map(|(k, v)| (map_key_text(k), field_value(v))).collect();
            fields.sort_by(|a, b| a.0.cmp(&b.0));
            Value::Struct(fields)
        }
    }
}

fn map_key_text(key: &MapKey) -> String {
    match key {
        MapKey::Bool(b) => b.to_string(),
        MapKey::I32(x) => x.to_string(),
        MapKey::I64(x) => x.to_string(),
        MapKey::U32(x) => x.to_string(),
        MapKey::U64(x) => x.to_string(),
        MapKey::String(s) => s.clone(),
    }
}

#[cfg(test)]
mod tests {
    use prost_reflect::prost_types::{
        field_descriptor_proto::{Label, Type},
        DescriptorProto, FieldDescriptorProto, FileDescriptorProto,
    };

    use super::*;

    fn field(name: &str, number: i32, ty: Type, label: Label, type_name: Option<&str>) -> FieldDescriptorProto {
        FieldDescriptorProto {
            name: Some(name.into()),
            number: Some(number),
            r#type: Some(ty as i32),
            label: Some(label as i32),
            type_name: type_name.map(str::to_string),
            ..Default::default()
        }
    }

    /// `test.Outer { double x = 1; repeated double v = 2; bytes data = 3; Inner inner = 4; string s = 5; }`,
    /// `test.Inner { uint32 n = 1; }`.
    fn descriptor_set() -> Vec<u8> {
        let inner = DescriptorProto {
            name: Some("Inner".into()),
            field: vec![field("n", 1, Type::Uint32, Label::Optional, None)],
            ..Default::default()
        };
        let outer = DescriptorProto {
            name: Some("Outer".into()),
            field: vec![
                field("x", 1, Type::Double, Label::Optional, None),
                field("v", 2, Type::Double, Label::Repeated, None),
                field("data", 3, Type::Bytes, Label::Optional, None),
                field("inner", 4, Type::Message, Label::Optional, Some(".test.Inner")),
                field("s", 5, Type::String, Label::Optional, None),
            ],
            ..Default::default()
        };
        let file = FileDescriptorProto {
            name: Some("test.proto".into()),
            package: Some("test".into()),
            message_type: vec![outer, inner],
            syntax: Some("proto3".into()),
            ..Default::default()
        };
        FileDescriptorSet { file: vec![file] }.encode_to_vec()
    }

    #[test]
    fn decodes_by_descriptor_with_defaults_filled_in() {
        let descriptor = protobuf_descriptor("test.Outer", &descriptor_set()).unwrap();
        // x = 1.5 (tag 1, fixed64), v = [2, -3] packed (tag 2), data = [7, 8] (tag 3); inner and s unset.
        let mut wire = vec![0x09];
        wire.extend(1.5f64.to_le_bytes());
        wire.extend([0x12, 16]);
        wire.extend(2.0f64.to_le_bytes());
        wire.extend((-3.0f64).to_le_bytes());
        wire.extend([0x1a, 2, 7, 8]);
        let v = decode_protobuf(&descriptor, &wire).unwrap();
        assert_eq!(v.get("x"), Some(&Value::Float(1.5)));
        assert_eq!(v.get("v"), Some(&Value::Array(vec![Value::Float(2.0), Value::Float(-3.0)])));
        assert_eq!(v.get("data"), Some(&Value::Bytes(vec![7, 8])));
        assert_eq!(v.get("inner"), Some(&Value::Struct(vec![("n".into(), Value::UInt(0))])));
        assert_eq!(v.get("s"), Some(&Value::String(String::new())));
    }

    #[test]
    fn encodes_back() {
        let descriptor = protobuf_descriptor("test.Outer", &descriptor_set()).unwrap();
        let v = Value::record([
            ("x", Value::Float(-0.25)),
            ("v", Value::Array(vec![Value::UInt(4), Value::Float(0.5)])),
            ("data", Value::Bytes(vec![1, 2, 3])),
            ("inner", Value::record([("n", Value::UInt(9))])),
            ("s", Value::from("é")),
        ]);
        let back = decode_protobuf(&descriptor, &encode_protobuf(&descriptor, &v).unwrap()).unwrap();
        assert_eq!(back.get("v").unwrap().to_f64_vec().unwrap(), [4.0, 0.5]);
        assert_eq!(back.get("inner").unwrap().get("n"), Some(&Value::UInt(9)));
        assert_eq!(back.get("s"), Some(&Value::from("é")));
        assert_eq!(back.get("data"), Some(&Value::Bytes(vec![1, 2, 3])));
        let e = encode_protobuf(&descriptor, &Value::record([("inner", Value::record([("n", Value::Int(-1))]))]));
        assert_eq!(e.unwrap_err().path, "inner.n");
    }

    #[test]
    fn bad_schemas_and_messages_are_named() {
        let e = protobuf_descriptor("test.Missing", &descriptor_set()).unwrap_err().to_string();
        assert!(e.contains("test.Missing") && e.contains("test.Outer"), "{e}");
        let e = protobuf_descriptor("test.Outer", b"\xff\xff\xff").unwrap_err().to_string();
        assert!(e.contains("not a FileDescriptorSet"), "{e}");
        // An unknown syntax (prost-reflect would panic on it).
        let mut set = FileDescriptorSet::decode(descriptor_set().as_slice()).unwrap();
        set.file[0].syntax = Some("editions".into());
        let e = protobuf_descriptor("test.Outer", &set.encode_to_vec()).unwrap_err().to_string();
        assert!(e.contains("declares syntax `editions`"), "{e}");
        let descriptor = protobuf_descriptor("test.Outer", &descriptor_set()).unwrap();
        // A length-delimited field running past the end.
        let e = decode_protobuf(&descriptor, &[0x1a, 50, 1]).unwrap_err().to_string();
        assert!(e.starts_with("protobuf: "), "{e}");
    }
}
