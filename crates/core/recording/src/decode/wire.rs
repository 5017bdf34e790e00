//! The binary engine shared by the CDR and ROS 1 codecs, and their errors.
//!
//! Both formats walk the schema the same way; they differ only in the knobs of
//! [`Format`]: byte order, alignment, NUL-terminated strings, the byte an empty
//! struct takes, and XCDR2's DHEADERs.

use std::fmt;

use super::msgdef::{ArrayLen, BaseType, Dialect, FieldType, MessageDef, Primitive, Schema, TypeId};
use super::Value;

/// How a binary format lays values out.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Format {
    /// `cdr` or `ros1`, for error messages.
    pub name: &'static str,
    pub big_endian: bool,
    /// Largest alignment applied (1 = none, 8 = XCDR1, 4 = XCDR2).
    pub max_align: usize,
    /// Offset in the buffer that alignment is measured from.
    pub origin: usize,
    /// CDR strings carry a terminating NUL counted in their length.
    pub nul_strings: bool,
    /// An empty struct takes one byte (CDR: rosidl's `structure_needs_at_least_one_member`).
    pub empty_struct_byte: bool,
    /// XCDR2: collections of non-primitive elements are preceded by a DHEADER.
    pub dheader: bool,
    /// Bytes per `wstring` character.
    pub wchar_size: usize,
}

/// Where in a message something went wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WireError {
    /// `cdr` or `ros1`.
    pub encoding: &'static str,
    /// Dotted path of the field, e.g. `transforms[2].header.frame_id` (empty for the header).
    pub path: String,
    /// Byte offset (from the start of the message, header included) of the item being read.
    pub offset: usize,
    /// What went wrong.
    pub kind: WireErrorKind,
}

/// The kinds of [`WireError`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WireErrorKind {
    /// The message ended inside a value.
    Truncated {
        /// Length of the message in bytes.
        len: usize,
        /// How many more bytes the value needed.
        missing: usize,
    },
    /// A count or length prefix promises more than the rest of the message holds.
    TooLong {
        /// `sequence`, `array`, `string` or `wstring`.
        what: &'static str,
        /// The declared element count (bytes for a string).
        count: u64,
        /// The fewest bytes that many elements take.
        needs: u64,
        /// Bytes left after the prefix.
        remain: usize,
    },
    /// The CDR encapsulation header names a representation this decoder does not read.
    Encapsulation {
        /// The 16-bit representation identifier (bytes 0–1 of the message).
        id: u16,
    },
    /// An XCDR2 DHEADER disagrees with the bytes its collection took.
    DHeader {
        /// Length the DHEADER declares.
        declared: u64,
        /// Bytes the elements actually took.
        used: usize,
    },
    /// Decoded, the message would take more memory than the per-message
    /// limit ([`MAX_DECODED_MESSAGE_BYTES`] unless raised): a decode bomb, or a
    /// message larger than this decoder is allowed to build.
    OverLimit {
        /// The limit in bytes.
        limit: u64,
        /// What the value tree would have needed so far, in bytes.
        needs: u64,
    },
    /// The schema handed to the decoder is inconsistent (a bug, not bad input).
    Internal,
}

/// How much memory one decoded message may take by default (256 MiB): room
/// for a raw 4K frame or a million-point cloud, far below what a crafted
/// count (100 M empty structs, 3.2 GB of values from a 4 KB file) asks for.
pub const MAX_DECODED_MESSAGE_BYTES: u64 = 256 << 20;

fn encapsulation_name(id: u16) -> &'static str {
    match id {
        0x0002 => "PL_CDR_BE, parameter-list CDR",
        0x0003 => "PL_CDR_LE, parameter-list CDR",
        0x0008 => "D_CDR2_BE, delimited XCDR2 (appendable types)",
        0x0009 => "D_CDR2_LE, delimited XCDR2 (appendable types)",
        0x000a => "PL_CDR2_BE, parameter-list XCDR2 (mutable types)",
        0x000b => "PL_CDR2_LE, parameter-list XCDR2 (mutable types)",
        _ => "unknown",
    }
}

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let enc = self.encoding;
        let path = &self.path;
        match &self.kind {
            WireErrorKind::Truncated { len, missing } if path.is_empty() => {
                write!(f, "{enc}: message ends at byte {len} inside the encapsulation header (expected {missing} more bytes)")
            }
            WireErrorKind::Truncated { len, missing } => {
                write!(f, "{enc}: message ends at byte {len} inside field `{path}` (expected {missing} more bytes)")
            }
            WireErrorKind::TooLong { what, count, remain, .. } if what.ends_with("string") => {
                write!(f, "{enc}: field `{path}` at byte {}: {what} of {count} bytes, {remain} remain", self.offset)
            }
            WireErrorKind::TooLong { what, count, needs, remain } => write!(
                f,
                "{enc}: field `{path}` at byte {}: {what} of {count} element{} needs {needs} bytes, {remain} remain",
                self.offset,
                if *count == 1 { "" } else { "s" }
            ),
            WireErrorKind::Encapsulation { id } => write!(
                f,
                "{enc}: unsupported encapsulation 0x{id:04x} ({}); supported: plain CDR (0x0000 big-endian, \
                 0x0001 little-endian) and plain XCDR2 (0x0006, 0x0007)",
                encapsulation_name(*id)
            ),
            WireErrorKind::DHeader { declared, used } => write!(
                f,
                "{enc}: field `{path}` at byte {}: XCDR2 DHEADER declares {declared} bytes but the elements take {used}",
                self.offset
            ),
            WireErrorKind::OverLimit { limit, needs } => write!(
                f,
                "{enc}: field `{path}` at byte {}: decoding would take at least {} MiB, over the per-message \
                 limit of {} MiB",
                self.offset,
                needs.div_ceil(1 << 20),
                limit >> 20
            ),
            WireErrorKind::Internal => write!(f, "{enc}: field `{path}`: schema refers to an unknown type (internal error)"),
        }
    }
}

impl std::error::Error for WireError {}

/// Prefixes `path` with a field name.
fn prefix_field(path: &mut String, name: &str) {
    if path.is_empty() {
        path.push_str(name);
    } else if path.starts_with('[') {
        path.insert_str(0, name);
    } else {
        path.insert(0, '.');
        path.insert_str(0, name);
    }
}

/// Prefixes `path` with an array index.
fn prefix_index(path: &mut String, index: usize) {
    let seg = format!("[{index}]");
    if !path.is_empty() && !path.starts_with('[') {
        path.insert(0, '.');
    }
    path.insert_str(0, &seg);
}

impl WireError {
    fn within_field(mut self, name: &str) -> Self {
        prefix_field(&mut self.path, name);
        self
    }

    fn within_index(mut self, index: usize) -> Self {
        prefix_index(&mut self.path, index);
        self
    }
}

/// A value could not be encoded against its schema.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("encode: field `{path}`: {kind}")]
pub struct EncodeError {
    /// Dotted path of the field, e.g. `header.frame_id`.
    pub path: String,
    /// What is wrong.
    pub kind: EncodeErrorKind,
}

/// The kinds of [`EncodeError`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EncodeErrorKind {
    /// The struct value has no field of this name.
    #[error("missing")]
    Missing,
    /// The value's variant does not fit the field.
    #[error("expected {expected}, found {found}")]
    WrongType {
        /// What the field's type needs.
        expected: &'static str,
        /// What the value was.
        found: String,
    },
    /// An integer does not fit the field's type.
    #[error("{value} does not fit in {ty}")]
    OutOfRange {
        /// The value, printed.
        value: String,
        /// The field's type name.
        ty: &'static str,
    },
    /// A fixed-size array got the wrong number of elements.
    #[error("fixed array of {expected} elements, found {found}")]
    FixedLength {
        /// The schema's size.
        expected: usize,
        /// Elements given.
        found: usize,
    },
    /// A bounded array or string got too many elements or bytes.
    #[error("{found} exceeds the bound of {bound}")]
    Bound {
        /// The schema's bound.
        bound: usize,
        /// Elements (or bytes) given.
        found: usize,
    },
    /// A length does not fit the 32-bit prefix.
    #[error("length {found} does not fit a 32-bit count")]
    TooLong {
        /// The length.
        found: usize,
    },
    /// The schema handed to the encoder is inconsistent (a bug).
    #[error("schema refers to an unknown type (internal error)")]
    Internal,
}

impl EncodeError {
    pub(crate) fn new(kind: EncodeErrorKind) -> Self {
        EncodeError { path: String::new(), kind }
    }

    pub(crate) fn within_field(mut self, name: &str) -> Self {
        prefix_field(&mut self.path, name);
        self
    }

    pub(crate) fn within_index(mut self, index: usize) -> Self {
        prefix_index(&mut self.path, index);
        self
    }
}

fn is_plain_primitive(base: BaseType) -> bool {
    matches!(base, BaseType::Primitive(p) if p.fixed_size().is_some() && !matches!(p, Primitive::Time | Primitive::Duration))
}

// ---------------------------------------------------------------------------
// Decoding
// ---------------------------------------------------------------------------

/// Reads one message of `schema` from `data`, starting at `start`, building
/// at most `max_decoded_bytes` of values.
pub(crate) fn decode(
    schema: &Schema,
    format: Format,
    data: &[u8],
    start: usize,
    max_decoded_bytes: u64,
) -> Result<Value, WireError> {
    let mut reader = Reader {
        data,
        pos: start.min(data.len()),
        fmt: format,
        schema,
        dialect: schema.dialect(),
        limit: max_decoded_bytes,
        spent: 0,
    };
    reader.read_struct(schema.root())
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    fmt: Format,
    schema: &'a Schema,
    dialect: Dialect,
    /// The decode budget: bytes of values this message may build, and spent so far.
    limit: u64,
    spent: u64,
}

type R<T> = Result<T, WireError>;

impl<'a> Reader<'a> {
    fn error(&self, offset: usize, kind: WireErrorKind) -> WireError {
        WireError { encoding: self.fmt.name, path: String::new(), offset, kind }
    }

    /// Charges `bytes` of value memory against the budget before it is allocated.
    fn charge(&mut self, at: usize, bytes: u64) -> R<()> {
        self.spent = self.spent.saturating_add(bytes);
        if self.spent > self.limit {
            return Err(self.error(at, WireErrorKind::OverLimit { limit: self.limit, needs: self.spent }));
        }
        Ok(())
    }

    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    fn padding(&self, align: usize) -> usize {
        let a = align.min(self.fmt.max_align);
        if a <= 1 {
            return 0;
        }
        let rel = self.pos.saturating_sub(self.fmt.origin);
        (a - rel % a) % a
    }

    /// Where a value of alignment `align` would start (clamped to the end).
    fn aligned(&self, align: usize) -> usize {
        self.pos.saturating_add(self.padding(align)).min(self.data.len())
    }

    /// Skips alignment padding for `align`, then takes `n` bytes.
    fn take(&mut self, align: usize, n: usize) -> R<&'a [u8]> {
        let start = self.pos.saturating_add(self.padding(align));
        let end = start.saturating_add(n);
        match self.data.get(start..end) {
            Some(bytes) => {
                self.pos = end;
                Ok(bytes)
            }
            None => {
                let len = self.data.len();
                Err(self.error(self.pos, WireErrorKind::Truncated { len, missing: end.saturating_sub(len) }))
            }
        }
    }

    fn array<const N: usize>(&mut self, align: usize) -> R<[u8; N]> {
        let bytes = self.take(align, N)?;
        let mut out = [0u8; N];
        for (d, s) in out.iter_mut().zip(bytes) {
            *d = *s;
        }
        Ok(out)
    }

    fn u8(&mut self) -> R<u8> {
        Ok(self.array::<1>(1)?[0])
    }

    fn u16(&mut self) -> R<u16> {
        let b = self.array::<2>(2)?;
        Ok(if self.fmt.big_endian { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) })
    }

    fn u32(&mut self) -> R<u32> {
        let b = self.array::<4>(4)?;
        Ok(if self.fmt.big_endian { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) })
    }

    fn u64(&mut self) -> R<u64> {
        let b = self.array::<8>(8)?;
        Ok(if self.fmt.big_endian { u64::from_be_bytes(b) } else { u64::from_le_bytes(b) })
    }

    fn read_struct(&mut self, def: &MessageDef) -> R<Value> {
        if def.fields.is_empty() && self.fmt.empty_struct_byte {
            self.u8()?;
        }
        let names: usize = def.fields.iter().map(|f| f.name.len()).sum();
        let entries = def.fields.len() * std::mem::size_of::<(String, Value)>();
        self.charge(self.pos, (entries + names) as u64)?;
        let mut fields = Vec::with_capacity(def.fields.len());
        for field in &def.fields {
            let value = self.read_field(&field.ty).map_err(|e| e.within_field(&field.name))?;
            fields.push((field.name.clone(), value));
        }
        Ok(Value::Struct(fields))
    }

    fn message(&self, id: TypeId) -> R<&'a MessageDef> {
        self.schema.message(id).ok_or_else(|| self.error(self.pos, WireErrorKind::Internal))
    }

    fn read_field(&mut self, ty: &FieldType) -> R<Value> {
        let Some(len) = ty.array else {
            return self.read_single(ty.base);
        };
        let dheader = self.fmt.dheader && !is_plain_primitive(ty.base);
        let mut dh = None;
        if dheader {
            let at = self.aligned(4);
            let declared = self.u32()?;
            if declared as usize > self.remaining() {
                let remain = self.remaining();
                return Err(self.error(
                    at,
                    WireErrorKind::TooLong { what: "sequence", count: declared.into(), needs: declared.into(), remain },
                ));
            }
            dh = Some((at, declared, self.pos));
        }
        let at = if matches!(len, ArrayLen::Fixed(_)) { self.pos } else { self.aligned(4) };
        let (count, what) = match len {
            ArrayLen::Fixed(n) => (n, "array"),
            ArrayLen::Bounded(_) | ArrayLen::Unbounded => (self.u32()? as usize, "sequence"),
        };
        let elem_min = match ty.base {
            BaseType::Primitive(p) => p.min_size(),
            BaseType::Message(id) => self.message(id)?.min_wire_size(),
        }
        .max(1);
        let needs = (count as u64).saturating_mul(elem_min as u64);
        let remain = self.remaining();
        if needs > remain as u64 {
            return Err(self.error(at, WireErrorKind::TooLong { what, count: count as u64, needs, remain }));
        }
        let value = self.read_elements(ty.base, count)?;
        if let Some((at, declared, body)) = dh {
            let used = self.pos.saturating_sub(body);
            if used as u64 != u64::from(declared) {
                return Err(self.error(at, WireErrorKind::DHeader { declared: declared.into(), used }));
            }
        }
        Ok(value)
    }

    /// Reads `count` elements; `count` was checked against the remaining bytes.
    fn read_elements(&mut self, base: BaseType, count: usize) -> R<Value> {
        if let BaseType::Primitive(p) = base {
            if p.is_byte_like() {
                self.charge(self.pos, count as u64)?;
                return Ok(Value::Bytes(self.take(1, count)?.to_vec()));
            }
        }
        // Each element is a `Value`, however few wire bytes it took.
        self.charge(self.pos, (count as u64).saturating_mul(std::mem::size_of::<Value>() as u64))?;
        if let BaseType::Primitive(p) = base {
            if let Some(size) = p.fixed_size().filter(|_| is_plain_primitive(base)) {
                if count == 0 {
                    return Ok(Value::Array(Vec::new()));
                }
                let bytes = self.take(size, size.saturating_mul(count))?;
                return Ok(Value::Array(self.bulk(p, bytes)));
            }
        }
        let mut items = Vec::with_capacity(count);
        for i in 0..count {
            items.push(self.read_single(base).map_err(|e| e.within_index(i))?);
        }
        Ok(Value::Array(items))
    }

    /// Converts contiguous fixed-size primitives.
    fn bulk(&self, p: Primitive, bytes: &[u8]) -> Vec<Value> {
        let be = self.fmt.big_endian;
        macro_rules! conv {
            ($n:literal, $t:ty, $wrap:expr) => {
                bytes
                    .chunks_exact($n)
                    .map(|c| {
                        let mut a = [0u8; $n];
                        for (d, s) in a.iter_mut().zip(c) {
                            *d = *s;
                        }
                        let x = if be { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) };
                        $wrap(x)
                    })
                    .collect()
            };
        }
        match p {
            Primitive::Bool => bytes.iter().map(|&b| Value::Bool(b != 0)).collect(),
            Primitive::Int8 => bytes.iter().map(|&b| Value::Int(b as i8 as i64)).collect(),
            Primitive::Byte | Primitive::Char | Primitive::UInt8 => {
                bytes.iter().map(|&b| Value::UInt(b.into())).collect()
            }
            Primitive::Int16 => conv!(2, i16, |x: i16| Value::Int(x.into())),
            Primitive::UInt16 => conv!(2, u16, |x: u16| Value::UInt(x.into())),
            Primitive::Int32 => conv!(4, i32, |x: i32| Value::Int(x.into())),
            Primitive::UInt32 => conv!(4, u32, |x: u32| Value::UInt(x.into())),
            Primitive::Int64 => conv!(8, i64, Value::Int),
            Primitive::UInt64 => conv!(8, u64, Value::UInt),
            Primitive::Float32 => conv!(4, f32, |x: f32| Value::Float(x.into())),
            Primitive::Float64 => conv!(8, f64, Value::Float),
            Primitive::String | Primitive::WString | Primitive::Time | Primitive::Duration => Vec::new(),
        }
    }

    fn read_single(&mut self, base: BaseType) -> R<Value> {
        match base {
            BaseType::Message(id) => {
                let def = self.message(id)?;
                self.read_struct(def)
            }
            BaseType::Primitive(p) => self.read_primitive(p),
        }
    }

    fn read_primitive(&mut self, p: Primitive) -> R<Value> {
        Ok(match p {
            Primitive::Bool => Value::Bool(self.u8()? != 0),
            Primitive::Byte if self.dialect == Dialect::Ros1 => Value::Int((self.u8()? as i8).into()),
            Primitive::Byte | Primitive::Char | Primitive::UInt8 => Value::UInt(self.u8()?.into()),
            Primitive::Int8 => Value::Int((self.u8()? as i8).into()),
            Primitive::Int16 => Value::Int((self.u16()? as i16).into()),
            Primitive::UInt16 => Value::UInt(self.u16()?.into()),
            Primitive::Int32 => Value::Int((self.u32()? as i32).into()),
            Primitive::UInt32 => Value::UInt(self.u32()?.into()),
            Primitive::Int64 => Value::Int(self.u64()? as i64),
            Primitive::UInt64 => Value::UInt(self.u64()?),
            Primitive::Float32 => Value::Float(f32::from_bits(self.u32()?).into()),
            Primitive::Float64 => Value::Float(f64::from_bits(self.u64()?)),
            Primitive::String => Value::String(self.read_string()?),
            Primitive::WString => Value::String(self.read_wstring()?),
            Primitive::Time => {
                let sec = self.u32()?;
                let nsec = self.u32()?;
                Value::record([("sec", Value::UInt(sec.into())), ("nsec", Value::UInt(nsec.into()))])
            }
            Primitive::Duration => {
                let sec = self.u32()? as i32;
                let nsec = self.u32()? as i32;
                Value::record([("sec", Value::Int(sec.into())), ("nsec", Value::Int(nsec.into()))])
            }
        })
    }

    fn read_string(&mut self) -> R<String> {
        let at = self.aligned(4);
        let len = self.u32()? as usize;
        let remain = self.remaining();
        if len > remain {
            return Err(
                self.error(at, WireErrorKind::TooLong { what: "string", count: len as u64, needs: len as u64, remain })
            );
        }
        self.charge(at, len as u64)?;
        let mut bytes = self.take(1, len)?;
        if self.fmt.nul_strings {
            if let Some((0, head)) = bytes.split_last() {
                bytes = head;
            }
        }
        Ok(match std::str::from_utf8(bytes) {
            Ok(s) => s.to_owned(),
            Err(_) => String::from_utf8_lossy(bytes).into_owned(),
        })
    }

    fn read_wstring(&mut self) -> R<String> {
        let at = self.aligned(4);
        let count = self.u32()? as usize;
        let size = self.fmt.wchar_size.max(1);
        let needs = (count as u64).saturating_mul(size as u64);
        let remain = self.remaining();
        if needs > remain as u64 {
            return Err(self.error(at, WireErrorKind::TooLong { what: "wstring", count: needs, needs, remain }));
        }
        self.charge(at, needs)?;
        let mut units = Vec::with_capacity(count);
        for _ in 0..count {
            units.push(if size == 2 { u32::from(self.u16()?) } else { self.u32()? });
        }
        // Tolerate a terminating NUL some writers count.
        if units.last() == Some(&0) {
            units.pop();
        }
        Ok(if size == 2 {
            let u16s: Vec<u16> = units.iter().map(|&u| u as u16).collect();
            String::from_utf16_lossy(&u16s)
        } else {
            units.iter().map(|&u| char::from_u32(u).unwrap_or(char::REPLACEMENT_CHARACTER)).collect()
        })
    }
}

// ---------------------------------------------------------------------------
// Encoding
// ---------------------------------------------------------------------------

/// Writes `value` as one message of `schema` after `prefix` (e.g. a CDR header).
pub(crate) fn encode(schema: &Schema, format: Format, value: &Value, prefix: &[u8]) -> Result<Vec<u8>, EncodeError> {
    let mut writer = Writer { out: prefix.to_vec(), fmt: format, schema, dialect: schema.dialect() };
    writer.write_struct(schema.root(), value)?;
    Ok(writer.out)
}

struct Writer<'a> {
    out: Vec<u8>,
    fmt: Format,
    schema: &'a Schema,
    dialect: Dialect,
}

type W = Result<(), EncodeError>;

fn wrong(expected: &'static str, found: &Value) -> EncodeError {
    EncodeError::new(EncodeErrorKind::WrongType { expected, found: found.kind().to_string() })
}

/// Any numeric value as an integer (floats only when integral).
fn integer(value: &Value) -> Option<i128> {
    match *value {
        Value::Int(x) => Some(x.into()),
        Value::UInt(x) => Some(x.into()),
        Value::Bool(b) => Some(b.into()),
        Value::Float(x) if x.fract() == 0.0 && x.abs() < 1.9e19 => Some(x as i128),
        _ => None,
    }
}

impl Writer<'_> {
    fn pad(&mut self, align: usize) {
        let a = align.min(self.fmt.max_align);
        if a > 1 {
            let rel = self.out.len().saturating_sub(self.fmt.origin);
            let pad = (a - rel % a) % a;
            self.out.resize(self.out.len() + pad, 0);
        }
    }

    fn bytes(&mut self, align: usize, b: &[u8]) {
        self.pad(align);
        self.out.extend_from_slice(b);
    }

    fn u16(&mut self, x: u16) {
        let b = if self.fmt.big_endian { x.to_be_bytes() } else { x.to_le_bytes() };
        self.bytes(2, &b);
    }

    fn u32(&mut self, x: u32) {
        let b = if self.fmt.big_endian { x.to_be_bytes() } else { x.to_le_bytes() };
        self.bytes(4, &b);
    }

    fn u64(&mut self, x: u64) {
        let b = if self.fmt.big_endian { x.to_be_bytes() } else { x.to_le_bytes() };
        self.bytes(8, &b);
    }

    fn count(&mut self, n: usize) -> W {
        let n32 = u32::try_from(n).map_err(|_| EncodeError::new(EncodeErrorKind::TooLong { found: n }))?;
        self.u32(n32);
        Ok(())
    }

    fn write_struct(&mut self, def: &MessageDef, value: &Value) -> W {
        let Value::Struct(given) = value else {
            return Err(wrong("a struct", value));
        };
        if def.fields.is_empty() && self.fmt.empty_struct_byte {
            self.out.push(0);
        }
        for field in &def.fields {
            let Some((_, v)) = given.iter().find(|(n, _)| *n == field.name) else {
                return Err(EncodeError::new(EncodeErrorKind::Missing).within_field(&field.name));
            };
            self.write_field(&field.ty, v).map_err(|e| e.within_field(&field.name))?;
        }
        Ok(())
    }

    fn write_field(&mut self, ty: &FieldType, value: &Value) -> W {
        let Some(len) = ty.array else {
            return self.write_single(ty.base, ty.string_bound, value);
        };
        let dheader = self.fmt.dheader && !is_plain_primitive(ty.base);
        let mut dh_at = None;
        if dheader {
            self.u32(0);
            dh_at = Some(self.out.len());
        }
        let check_len = |n: usize| -> W {
            match len {
                ArrayLen::Fixed(expected) if n != expected => {
                    Err(EncodeError::new(EncodeErrorKind::FixedLength { expected, found: n }))
                }
                ArrayLen::Bounded(bound) if n > bound => {
                    Err(EncodeError::new(EncodeErrorKind::Bound { bound, found: n }))
                }
                _ => Ok(()),
            }
        };
        let counted = !matches!(len, ArrayLen::Fixed(_));
        match ty.base {
            BaseType::Primitive(p) if p.is_byte_like() => {
                let bytes = value.to_bytes().map_err(|_| wrong("bytes or an array of bytes", value))?;
                check_len(bytes.len())?;
                if counted {
                    self.count(bytes.len())?;
                }
                self.out.extend_from_slice(&bytes);
            }
            base => {
                let items = value.as_array().map_err(|_| wrong("an array", value))?;
                check_len(items.len())?;
                if counted {
                    self.count(items.len())?;
                }
                for (i, item) in items.iter().enumerate() {
                    self.write_single(base, ty.string_bound, item).map_err(|e| e.within_index(i))?;
                }
            }
        }
        if let Some(body) = dh_at {
            let used = self.out.len().saturating_sub(body);
            let used32 = u32::try_from(used).map_err(|_| EncodeError::new(EncodeErrorKind::TooLong { found: used }))?;
            let b = if self.fmt.big_endian { used32.to_be_bytes() } else { used32.to_le_bytes() };
            if let Some(slot) = self.out.get_mut(body.saturating_sub(4)..body) {
                slot.copy_from_slice(&b);
            }
        }
        Ok(())
    }

    fn write_single(&mut self, base: BaseType, string_bound: Option<usize>, value: &Value) -> W {
        match base {
            BaseType::Message(id) => {
                let def = self.schema.message(id).ok_or_else(|| EncodeError::new(EncodeErrorKind::Internal))?;
                self.write_struct(def, value)
            }
            BaseType::Primitive(p) => self.write_primitive(p, string_bound, value),
        }
    }

    fn int_in(&self, p: Primitive, value: &Value, lo: i128, hi: i128) -> Result<i128, EncodeError> {
        let x = integer(value).ok_or_else(|| wrong("an integer", value))?;
        if x < lo || x > hi {
            return Err(EncodeError::new(EncodeErrorKind::OutOfRange { value: x.to_string(), ty: p.name() }));
        }
        Ok(x)
    }

    fn write_primitive(&mut self, p: Primitive, string_bound: Option<usize>, value: &Value) -> W {
        match p {
            Primitive::Bool => {
                let b = value.as_bool().map_err(|_| wrong("a bool", value))?;
                self.out.push(b.into());
            }
            Primitive::Byte if self.dialect == Dialect::Ros1 => {
                let x = self.int_in(p, value, i8::MIN.into(), u8::MAX.into())?;
                self.out.push(x as u8);
            }
            Primitive::Byte | Primitive::Char | Primitive::UInt8 => {
                let x = self.int_in(p, value, 0, u8::MAX.into())?;
                self.out.push(x as u8);
            }
            Primitive::Int8 => {
                let x = self.int_in(p, value, i8::MIN.into(), i8::MAX.into())?;
                self.out.push(x as i8 as u8);
            }
            Primitive::Int16 => {
                let x = self.int_in(p, value, i16::MIN.into(), i16::MAX.into())?;
                self.u16(x as i16 as u16);
            }
            Primitive::UInt16 => {
                let x = self.int_in(p, value, 0, u16::MAX.into())?;
                self.u16(x as u16);
            }
            Primitive::Int32 => {
                let x = self.int_in(p, value, i32::MIN.into(), i32::MAX.into())?;
                self.u32(x as i32 as u32);
            }
            Primitive::UInt32 => {
                let x = self.int_in(p, value, 0, u32::MAX.into())?;
                self.u32(x as u32);
            }
            Primitive::Int64 => {
                let x = self.int_in(p, value, i64::MIN.into(), i64::MAX.into())?;
                self.u64(x as i64 as u64);
            }
            Primitive::UInt64 => {
                let x = self.int_in(p, value, 0, u64::MAX.into())?;
                self.u64(x as u64);
            }
            Primitive::Float32 => {
                let x = value.as_f64().map_err(|_| wrong("a number", value))?;
                self.u32((x as f32).to_bits());
            }
            Primitive::Float64 => {
                let x = value.as_f64().map_err(|_| wrong("a number", value))?;
                self.u64(x.to_bits());
            }
            Primitive::String => {
                let s = value.as_str().map_err(|_| wrong("a string", value))?;
                if let Some(bound) = string_bound.filter(|b| s.len() > *b) {
                    return Err(EncodeError::new(EncodeErrorKind::Bound { bound, found: s.len() }));
                }
                let nul = usize::from(self.fmt.nul_strings);
                self.count(s.len() + nul)?;
                self.out.extend_from_slice(s.as_bytes());
                if nul == 1 {
                    self.out.push(0);
                }
            }
            Primitive::WString => {
                let s = value.as_str().map_err(|_| wrong("a string", value))?;
                let n = s.chars().count();
                if let Some(bound) = string_bound.filter(|b| n > *b) {
                    return Err(EncodeError::new(EncodeErrorKind::Bound { bound, found: n }));
                }
                if self.fmt.wchar_size == 2 {
                    let units: Vec<u16> = s.encode_utf16().collect();
                    self.count(units.len())?;
                    for u in units {
                        self.u16(u);
                    }
                } else {
                    self.count(n)?;
                    for c in s.chars() {
                        self.u32(c.into());
                    }
                }
            }
            Primitive::Time | Primitive::Duration => {
                let signed = p == Primitive::Duration;
                let (lo, hi): (i128, i128) =
                    if signed { (i32::MIN.into(), i32::MAX.into()) } else { (0, u32::MAX.into()) };
                for name in ["sec", "nsec"] {
                    let part = value.field(name).map_err(|_| match value {
                        Value::Struct(_) => EncodeError::new(EncodeErrorKind::Missing).within_field(name),
                        other => wrong("a struct {sec, nsec}", other),
                    })?;
                    let x = self.int_in(p, part, lo, hi).map_err(|e| e.within_field(name))?;
                    self.u32(x as u32);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_prefixes() {
        let mut p = String::new();
        prefix_field(&mut p, "frame_id");
        prefix_field(&mut p, "header");
        prefix_index(&mut p, 3);
        prefix_field(&mut p, "transforms");
        assert_eq!(p, "transforms[3].header.frame_id");
        let mut q = String::new();
        prefix_index(&mut q, 1);
        prefix_index(&mut q, 2);
        prefix_field(&mut q, "m");
        assert_eq!(q, "m[2][1]");
    }
}
