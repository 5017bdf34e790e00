//! Message decoding by schema: `ros2msg`/`cdr`, `ros1msg`/`ros1`, `jsonschema`/`json`,
//! `protobuf`/`protobuf`.
//!
//! Nothing here looks at topic names: a channel's schema encoding, schema text
//! and message encoding alone decide how its bytes are read.
//!
//! Build one [`MessageDecoder`] per channel, then call [`MessageDecoder::decode`]
//! for each message. Decoders never panic on any input bytes: counts and
//! lengths are checked against the remaining bytes before anything is
//! allocated, and errors name the field path and byte offset.

pub mod cdr;
pub mod definitions;
pub mod json;
pub mod msgdef;
pub mod protobuf;
pub mod ros1;
pub mod ros1_md5;
pub mod value;
mod wire;

pub use cdr::{decode_cdr, decode_cdr_within, encode_cdr, encode_cdr_as, Encapsulation};
pub use json::{decode_json, encode_json, JsonError};
pub use msgdef::{parse_ros1msg, parse_ros2msg, Schema, SchemaError};
pub use protobuf::{decode_protobuf, encode_protobuf, protobuf_descriptor, ProtobufError};
pub use ros1::{decode_ros1, decode_ros1_within, encode_ros1};
pub use value::{Value, ViewError};
pub use wire::{EncodeError, EncodeErrorKind, WireError, WireErrorKind, MAX_DECODED_MESSAGE_BYTES};

/// Why a channel cannot be decoded, or a message could not be.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The pair of schema and message encodings is not one this crate reads.
    #[error(
        "unsupported encoding: schema `{schema_encoding}` / message `{message_encoding}` \
         (supported: ros2msg/cdr, ros1msg/ros1, jsonschema/json, protobuf/protobuf)"
    )]
    UnsupportedEncoding {
        /// The channel's schema encoding (empty when it has no schema).
        schema_encoding: String,
        /// The channel's message encoding.
        message_encoding: String,
    },
    /// The schema record's data is not UTF-8 text.
    #[error("schema `{schema_name}`: definition text is not valid UTF-8 (at byte {valid_up_to})")]
    SchemaNotText {
        /// The schema's name.
        schema_name: String,
        /// Length of the valid UTF-8 prefix.
        valid_up_to: usize,
    },
    /// The definition text could not be parsed.
    #[error("{source}")]
    Schema {
        /// The parse error (names the type and line).
        #[from]
        source: SchemaError,
    },
    /// A binary (CDR or ROS 1) message is malformed.
    #[error("{source}")]
    Wire {
        /// The decode error (names the field path and byte offset).
        #[from]
        source: WireError,
    },
    /// A JSON message is malformed.
    #[error("{source}")]
    Json {
        /// The parse error.
        #[from]
        source: JsonError,
    },
    /// A protobuf schema or message is malformed.
    #[error("{source}")]
    Protobuf {
        /// The error (names the schema, or the message's problem).
        #[from]
        source: ProtobufError,
    },
    /// A message is larger than the per-message limit on decoded memory.
    #[error("message of {bytes} bytes is over the limit of {limit} bytes one message may decode to")]
    TooLarge {
        /// The message's size.
        bytes: usize,
        /// The limit.
        limit: u64,
    },
}

/// The decoding a channel uses.
#[derive(Clone, Debug, PartialEq)]
enum Codec {
    Cdr(Schema),
    Ros1(Schema),
    Json,
    Protobuf(prost_reflect::MessageDescriptor),
}

/// Decodes the messages of one channel, built once from its schema and encodings.
#[derive(Clone, Debug, PartialEq)]
pub struct MessageDecoder {
    codec: Codec,
    schema_encoding: String,
    message_encoding: String,
    /// Bytes of values one message may build (CDR and ROS 1; a JSON text's
    /// tree is bounded by its own length).
    max_decoded_bytes: u64,
}

impl MessageDecoder {
    /// Prepares decoding for a channel: `schema_name`, `schema_encoding` and
    /// `schema_data` from its schema record (empty when it has none),
    /// `message_encoding` from the channel.
    ///
    /// Supported: (`ros2msg`, `cdr`), (`ros1msg`, `ros1`), (`jsonschema`, `json`),
    /// (no schema, `json`) and (`protobuf`, `protobuf`). An empty `ros2msg`/`ros1msg` text for a type of
    /// [`definitions`] uses that standard definition.
    pub fn new(
        schema_name: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        message_encoding: &str,
    ) -> Result<Self, DecodeError> {
        let text = || {
            std::str::from_utf8(schema_data).map_err(|e| DecodeError::SchemaNotText {
                schema_name: schema_name.to_string(),
                valid_up_to: e.valid_up_to(),
            })
        };
        // Some writers leave the schema text empty: well-known types then fall
        // back to the standard definitions of [`definitions`].
        let codec = match (schema_encoding, message_encoding) {
            ("ros2msg", "cdr") => {
                let text = text()?;
                let text = match definitions::ros2_definition(schema_name) {
                    Some(standard) if text.trim().is_empty() => standard,
                    _ => text,
                };
                Codec::Cdr(parse_ros2msg(schema_name, text)?)
            }
            ("ros1msg", "ros1") => {
                let text = text()?;
                let text = match definitions::ros1_definition(schema_name) {
                    Some(standard) if text.trim().is_empty() => standard,
                    _ => text,
                };
                Codec::Ros1(parse_ros1msg(schema_name, text)?)
            }
            ("jsonschema" | "", "json") => Codec::Json,
            ("protobuf", "protobuf") => Codec::Protobuf(protobuf_descriptor(schema_name, schema_data)?),
            _ => {
                return Err(DecodeError::UnsupportedEncoding {
                    schema_encoding: schema_encoding.to_string(),
                    message_encoding: message_encoding.to_string(),
                })
            }
        };
        Ok(MessageDecoder {
            codec,
            schema_encoding: schema_encoding.to_string(),
            message_encoding: message_encoding.to_string(),
            max_decoded_bytes: MAX_DECODED_MESSAGE_BYTES,
        })
    }

    /// This decoder with another per-message limit on decoded memory (bytes;
    /// the default is [`MAX_DECODED_MESSAGE_BYTES`]).
    pub fn with_max_decoded_bytes(self, max_decoded_bytes: u64) -> Self {
        MessageDecoder { max_decoded_bytes, ..self }
    }

    /// Decodes one message's bytes.
    pub fn decode(&self, data: &[u8]) -> Result<Value, DecodeError> {
        Ok(match &self.codec {
            Codec::Cdr(schema) => decode_cdr_within(schema, data, self.max_decoded_bytes)?,
            Codec::Ros1(schema) => decode_ros1_within(schema, data, self.max_decoded_bytes)?,
            Codec::Json => decode_json(data)?,
            Codec::Protobuf(descriptor) => {
                // The decoded tree of a protobuf message can be several times
                // its wire size (packed numbers); the wire size is bounded here.
                if data.len() as u64 > self.max_decoded_bytes {
                    return Err(DecodeError::TooLarge { bytes: data.len(), limit: self.max_decoded_bytes });
                }
                decode_protobuf(descriptor, data)?
            }
        })
    }

    /// The parsed schema (`None` for JSON and protobuf channels).
    pub fn schema(&self) -> Option<&Schema> {
        match &self.codec {
            Codec::Cdr(schema) | Codec::Ros1(schema) => Some(schema),
            Codec::Json | Codec::Protobuf(_) => None,
        }
    }

    /// The schema encoding this decoder was built for.
    pub fn schema_encoding(&self) -> &str {
        &self.schema_encoding
    }

    /// The message encoding this decoder was built for.
    pub fn message_encoding(&self) -> &str {
        &self.message_encoding
    }

    /// Encodes `value` back into this channel's message encoding (CDR little
    /// endian, ROS 1, JSON or protobuf): the inverse of [`MessageDecoder::decode`].
    pub fn encode(&self, value: &Value) -> Result<Vec<u8>, EncodeError> {
        match &self.codec {
            Codec::Cdr(schema) => encode_cdr(schema, value),
            Codec::Ros1(schema) => encode_ros1(schema, value),
            Codec::Json => Ok(encode_json(value)),
            Codec::Protobuf(descriptor) => encode_protobuf(descriptor, value),
        }
    }
}

#[cfg(test)]
mod tests;
