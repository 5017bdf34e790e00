//! Message definitions (`ros2msg`, `ros1msg`) parsed into a schema registry.
//!
//! Both encodings share one layout, the one rosbag2 and rosbag write into MCAP
//! schema records: the root type's definition, then one section per dependency,
//! each introduced by a line of `=` characters and a line `MSG: pkg/Type`:
//!
//! ```text
//! std_msgs/Header header
//! float64 x
//! ================================================================================
//! MSG: std_msgs/Header
//! builtin_interfaces/Time stamp
//! string frame_id
//! ```
//!
//! Type names are normalized so that `geometry_msgs/msg/Pose` and
//! `geometry_msgs/Pose` are one type; the registry's keys are `pkg/Type`.
//! `builtin_interfaces/Time` and `Duration` (ROS 2) and `std_msgs/Header` (both)
//! are known even when the text leaves them out.

use std::collections::HashMap;

use super::Value;

/// How deeply message types may nest (a guard against stack exhaustion when
/// decoding; real ROS types nest fewer than ten levels).
pub const MAX_DEPTH: usize = 64;

/// Largest fixed array size or bound accepted in a definition.
pub const MAX_ARRAY_LEN: usize = u32::MAX as usize;

/// Which ROS generation a definition follows: it decides the built-in types
/// (`time`/`duration` vs `builtin_interfaces/Time`, `byte` signedness) and how
/// bare `Header` resolves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Dialect {
    /// `ros1msg`: `byte` is `int8`, `char` is `uint8`, `time`/`duration` built in.
    Ros1,
    /// `ros2msg`: `byte` is an unsigned octet, `char` is `uint8`.
    Ros2,
}

/// A built-in (non-message) field type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Primitive {
    /// `bool`: one byte.
    Bool,
    /// `byte`: an unsigned octet in ROS 2, `int8` in ROS 1.
    Byte,
    /// `char`: `uint8` in both dialects.
    Char,
    /// `int8`.
    Int8,
    /// `uint8`.
    UInt8,
    /// `int16`.
    Int16,
    /// `uint16`.
    UInt16,
    /// `int32`.
    Int32,
    /// `uint32`.
    UInt32,
    /// `int64`.
    Int64,
    /// `uint64`.
    UInt64,
    /// `float32`.
    Float32,
    /// `float64`.
    Float64,
    /// `string` (optionally bounded, `string<=N`).
    String,
    /// `wstring` (ROS 2 only).
    WString,
    /// ROS 1 `time`: `uint32 sec`, `uint32 nsec`.
    Time,
    /// ROS 1 `duration`: `int32 sec`, `int32 nsec`.
    Duration,
}

impl Primitive {
    /// The name as written in a definition.
    pub fn name(self) -> &'static str {
        match self {
            Primitive::Bool => "bool",
            Primitive::Byte => "byte",
            Primitive::Char => "char",
            Primitive::Int8 => "int8",
            Primitive::UInt8 => "uint8",
            Primitive::Int16 => "int16",
            Primitive::UInt16 => "uint16",
            Primitive::Int32 => "int32",
            Primitive::UInt32 => "uint32",
            Primitive::Int64 => "int64",
            Primitive::UInt64 => "uint64",
            Primitive::Float32 => "float32",
            Primitive::Float64 => "float64",
            Primitive::String => "string",
            Primitive::WString => "wstring",
            Primitive::Time => "time",
            Primitive::Duration => "duration",
        }
    }

    /// Looks a built-in type name up in `dialect`.
    pub fn from_name(name: &str, dialect: Dialect) -> Option<Primitive> {
        Some(match name {
            "bool" => Primitive::Bool,
            "byte" => Primitive::Byte,
            "char" => Primitive::Char,
            "int8" => Primitive::Int8,
            "uint8" => Primitive::UInt8,
            "int16" => Primitive::Int16,
            "uint16" => Primitive::UInt16,
            "int32" => Primitive::Int32,
            "uint32" => Primitive::UInt32,
            "int64" => Primitive::Int64,
            "uint64" => Primitive::UInt64,
            "float32" => Primitive::Float32,
            "float64" => Primitive::Float64,
            "string" => Primitive::String,
            "wstring" if dialect == Dialect::Ros2 => Primitive::WString,
            "time" if dialect == Dialect::Ros1 => Primitive::Time,
            "duration" if dialect == Dialect::Ros1 => Primitive::Duration,
            _ => return None,
        })
    }

    /// Size on the wire for fixed-size types (`None` for strings).
    pub fn fixed_size(self) -> Option<usize> {
        match self {
            Primitive::Bool | Primitive::Byte | Primitive::Char | Primitive::Int8 | Primitive::UInt8 => Some(1),
            Primitive::Int16 | Primitive::UInt16 => Some(2),
            Primitive::Int32 | Primitive::UInt32 | Primitive::Float32 => Some(4),
            Primitive::Int64 | Primitive::UInt64 | Primitive::Float64 => Some(8),
            Primitive::Time | Primitive::Duration => Some(8),
            Primitive::String | Primitive::WString => None,
        }
    }

    /// The fewest bytes one value can take on the wire (a string's length prefix).
    pub fn min_size(self) -> usize {
        self.fixed_size().unwrap_or(4)
    }

    /// Whether arrays of this type decode to [`Value::Bytes`] (`uint8`, `byte`, `char`).
    pub fn is_byte_like(self) -> bool {
        matches!(self, Primitive::UInt8 | Primitive::Byte | Primitive::Char)
    }

    /// Whether `byte` is signed in `dialect` (true in ROS 1) or this is any other signed integer.
    pub fn is_signed_int(self, dialect: Dialect) -> bool {
        match self {
            Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64 => true,
            Primitive::Byte => dialect == Dialect::Ros1,
            _ => false,
        }
    }
}

/// Index of a message type inside one [`Schema`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TypeId(usize);

/// The element type of a field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseType {
    /// A built-in type.
    Primitive(Primitive),
    /// A nested message, see [`Schema::message`].
    Message(TypeId),
}

/// How many elements an array field holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArrayLen {
    /// `T[N]`: exactly N, no count on the wire.
    Fixed(usize),
    /// `T[<=N]`: at most N, counted on the wire.
    Bounded(usize),
    /// `T[]`: any number, counted on the wire.
    Unbounded,
}

/// A field's full type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FieldType {
    /// The element type.
    pub base: BaseType,
    /// `None` for a single value.
    pub array: Option<ArrayLen>,
    /// `N` of `string<=N` / `wstring<=N`.
    pub string_bound: Option<usize>,
}

/// One field of a message, in wire order.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// Field name.
    pub name: String,
    /// Field type.
    pub ty: FieldType,
    /// 1-based line in the schema text where the field is declared (0 for built-ins).
    pub line: usize,
}

/// A constant declared in a message (`int8 FOO=3`); not part of the wire layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Constant {
    /// Constant name.
    pub name: String,
    /// Its type.
    pub ty: Primitive,
    /// Its value: `Int`/`UInt`/`Float`/`Bool`/`String` by type.
    pub value: Value,
    /// 1-based line in the schema text.
    pub line: usize,
}

/// One message type of a schema.
#[derive(Clone, Debug, PartialEq)]
pub struct MessageDef {
    /// Normalized name, `pkg/Type` (the root keeps its normalized given name).
    pub name: String,
    /// Fields in wire order.
    pub fields: Vec<Field>,
    /// Constants, in declaration order.
    pub constants: Vec<Constant>,
    min_size: usize,
}

impl MessageDef {
    /// A lower bound on this type's size on the wire (an empty message counts as
    /// one byte, as in CDR). Decoders check array counts against it before
    /// allocating.
    pub fn min_wire_size(&self) -> usize {
        self.min_size
    }

    /// The field `name`.
    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// The constant `name`.
    pub fn constant(&self, name: &str) -> Option<&Constant> {
        self.constants.iter().find(|c| c.name == name)
    }
}

/// A parsed definition: the root type and every type it depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct Schema {
    name: String,
    dialect: Dialect,
    root: TypeId,
    types: Vec<MessageDef>,
    index: HashMap<String, TypeId>,
}

impl Schema {
    /// The root type name as given to the parser (e.g. `sensor_msgs/msg/Imu`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The dialect the text was parsed as.
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// The root type's id.
    pub fn root_id(&self) -> TypeId {
        self.root
    }

    /// The root type.
    pub fn root(&self) -> &MessageDef {
        // The parser always registers the root first; `types` is never empty.
        match self.types.get(self.root.0) {
            Some(def) => def,
            None => &EMPTY_DEF,
        }
    }

    /// A type of this schema by id (`None` for an id from another schema).
    pub fn message(&self, id: TypeId) -> Option<&MessageDef> {
        self.types.get(id.0)
    }

    /// A type by name, in any spelling (`pkg/Type` or `pkg/msg/Type`).
    pub fn get(&self, type_name: &str) -> Option<&MessageDef> {
        self.id_of(type_name).and_then(|id| self.message(id))
    }

    /// The id of a type by name, in any spelling.
    pub fn id_of(&self, type_name: &str) -> Option<TypeId> {
        self.index.get(&normalize_type_name(type_name)).copied()
    }

    /// The fields of a type by name, in wire order.
    pub fn fields(&self, type_name: &str) -> Option<std::slice::Iter<'_, Field>> {
        self.get(type_name).map(|def| def.fields.iter())
    }

    /// Every type of the registry, root first.
    pub fn types(&self) -> impl Iterator<Item = &MessageDef> {
        self.types.iter()
    }
}

static EMPTY_DEF: MessageDef =
    MessageDef { name: String::new(), fields: Vec::new(), constants: Vec::new(), min_size: 1 };

/// A definition could not be parsed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("schema `{schema}`, line {line}: {message}")]
pub struct SchemaError {
    /// The root type name given to the parser.
    pub schema: String,
    /// 1-based line of the schema text.
    pub line: usize,
    /// What is wrong, e.g. "unknown type `geometry_msgs/Quaternio`".
    pub message: String,
}

/// `pkg/msg/Type` → `pkg/Type`; other spellings unchanged (trimmed).
pub fn normalize_type_name(name: &str) -> String {
    let name = name.trim();
    let mut parts = name.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(pkg), Some("msg"), Some(ty), None) => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

/// Parses `ros2msg` schema text for the type `type_name`.
pub fn parse_ros2msg(type_name: &str, text: &str) -> Result<Schema, SchemaError> {
    parse(type_name, text, Dialect::Ros2)
}

/// Parses `ros1msg` schema text for the type `type_name`.
pub fn parse_ros1msg(type_name: &str, text: &str) -> Result<Schema, SchemaError> {
    parse(type_name, text, Dialect::Ros1)
}

/// Parses schema text in either dialect.
pub fn parse(type_name: &str, text: &str, dialect: Dialect) -> Result<Schema, SchemaError> {
    Parser { schema: type_name, dialect }.run(text)
}

const ROS2_BUILTINS: &[(&str, &str)] = &[
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"),
    ("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"),
];

const ROS1_BUILTINS: &[(&str, &str)] = &[("std_msgs/Header", "uint32 seq\ntime stamp\nstring frame_id\n")];

/// A type reference before resolution.
#[derive(Debug)]
enum RawBase {
    Primitive(Primitive),
    Named {
        /// Normalized name to look up.
        primary: String,
        /// Tried when `primary` is unknown (bare `Header` in ROS 2).
        fallback: Option<String>,
        /// As written, for errors.
        written: String,
    },
}

#[derive(Debug)]
struct RawField {
    name: String,
    base: RawBase,
    array: Option<ArrayLen>,
    string_bound: Option<usize>,
    line: usize,
}

#[derive(Debug)]
struct Section {
    name: String,
    fields: Vec<RawField>,
    constants: Vec<Constant>,
    /// Line of the `MSG:` header (1 for the root), for errors about the section.
    line: usize,
}

struct Parser<'a> {
    schema: &'a str,
    dialect: Dialect,
}

fn is_separator(line: &str) -> bool {
    line.len() >= 3 && line.bytes().all(|b| b == b'=')
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

fn strip_comment(s: &str) -> &str {
    match s.find('#') {
        Some(i) => s.get(..i).unwrap_or(s),
        None => s,
    }
    .trim()
}

fn package_of(type_name: &str) -> Option<&str> {
    type_name.split_once('/').map(|(pkg, _)| pkg)
}

impl Parser<'_> {
    fn err(&self, line: usize, message: impl Into<String>) -> SchemaError {
        SchemaError { schema: self.schema.to_string(), line, message: message.into() }
    }

    fn run(&self, text: &str) -> Result<Schema, SchemaError> {
        let root_name = normalize_type_name(self.schema);
        let mut sections = self.split_sections(&root_name, text, 0)?;
        self.resolve(&mut sections)
    }

    /// Splits `text` into sections and parses their lines. `line_base` offsets
    /// line numbers (0 for the schema text itself).
    fn split_sections(&self, root_name: &str, text: &str, line_base: usize) -> Result<Vec<Section>, SchemaError> {
        let mut sections =
            vec![Section { name: root_name.to_string(), fields: Vec::new(), constants: Vec::new(), line: 1 }];
        let mut expect_msg = false;
        for (i, raw) in text.lines().enumerate() {
            let line_no = line_base + i + 1;
            let line = raw.trim();
            if is_separator(line) {
                expect_msg = true;
                continue;
            }
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if let Some(rest) = line.strip_prefix("MSG:") {
                let name = normalize_type_name(strip_comment(rest));
                if name.is_empty() || !name.chars().all(|c| is_ident_char(c) || c == '/') {
                    return Err(self.err(line_no, format!("invalid type name `{}` in `MSG:` line", rest.trim())));
                }
                sections.push(Section { name, fields: Vec::new(), constants: Vec::new(), line: line_no });
                expect_msg = false;
                continue;
            }
            if expect_msg {
                return Err(
                    self.err(line_no, format!("expected `MSG: pkg/Type` after the separator line, found `{line}`"))
                );
            }
            let Some(section) = sections.last_mut() else {
                return Err(self.err(line_no, "internal: no section"));
            };
            self.parse_line(section, line, line_no)?;
        }
        if expect_msg {
            return Err(self.err(line_base + text.lines().count(), "separator line not followed by `MSG: pkg/Type`"));
        }
        Ok(sections)
    }

    fn parse_line(&self, section: &mut Section, line: &str, line_no: usize) -> Result<(), SchemaError> {
        let (type_tok, rest) = match line.split_once(char::is_whitespace) {
            Some((t, r)) => (t, r.trim_start()),
            None => return Err(self.err(line_no, format!("expected `TYPE NAME`, found `{line}`"))),
        };
        let name_len = rest.find(|c: char| !is_ident_char(c)).unwrap_or(rest.len());
        let (name, tail) = rest.split_at(name_len);
        let starts_ok = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
        let tail_ok = tail.chars().next().is_none_or(|c| c.is_whitespace() || c == '=' || c == '#');
        if !starts_ok || !tail_ok {
            let shown = rest.split_whitespace().next().unwrap_or("");
            return Err(self.err(line_no, format!("invalid field name `{shown}` (after type `{type_tok}`)")));
        }
        let tail = tail.trim_start();
        let (base, array, string_bound) = self.parse_type(type_tok, &section.name, line_no)?;

        if section.fields.iter().any(|f| f.name == name) || section.constants.iter().any(|c| c.name == name) {
            return Err(self.err(line_no, format!("duplicate field `{name}`")));
        }

        if let Some(value_text) = tail.strip_prefix('=') {
            let prim = match (&base, array) {
                (RawBase::Primitive(p), None) if !matches!(p, Primitive::Time | Primitive::Duration) => *p,
                _ => {
                    return Err(self.err(
                        line_no,
                        format!("constant `{name}` must have a primitive non-array type, not `{type_tok}`"),
                    ))
                }
            };
            let value = self.parse_constant(prim, value_text.trim(), line_no)?;
            section.constants.push(Constant { name: name.to_string(), ty: prim, value, line: line_no });
        } else {
            // Anything after the name is a default value (ROS 2) or a comment: ignored.
            section.fields.push(RawField { name: name.to_string(), base, array, string_bound, line: line_no });
        }
        Ok(())
    }

    fn parse_constant(&self, prim: Primitive, text: &str, line_no: usize) -> Result<Value, SchemaError> {
        let bad = || self.err(line_no, format!("invalid constant value `{text}` for type `{}`", prim.name()));
        match prim {
            Primitive::String | Primitive::WString => {
                if self.dialect == Dialect::Ros1 {
                    // ROS 1 takes the rest of the line verbatim, `#` included.
                    return Ok(Value::String(text.to_string()));
                }
                match text.chars().next() {
                    Some(q @ ('"' | '\'')) => parse_quoted(text, q).map(Value::String).ok_or_else(bad),
                    _ => Ok(Value::String(strip_comment(text).to_string())),
                }
            }
            Primitive::Bool => match strip_comment(text) {
                "true" | "True" | "TRUE" | "1" => Ok(Value::Bool(true)),
                "false" | "False" | "FALSE" | "0" => Ok(Value::Bool(false)),
                _ => Err(bad()),
            },
            Primitive::Float32 | Primitive::Float64 => {
                strip_comment(text).parse::<f64>().map(Value::Float).map_err(|_| bad())
            }
            _ => {
                let x: i128 = strip_comment(text).parse().map_err(|_| bad())?;
                let (lo, hi): (i128, i128) = match prim {
                    Primitive::Int8 => (i8::MIN.into(), i8::MAX.into()),
                    Primitive::Byte if self.dialect == Dialect::Ros1 => (i8::MIN.into(), i8::MAX.into()),
                    Primitive::Byte | Primitive::Char | Primitive::UInt8 => (0, u8::MAX.into()),
                    Primitive::Int16 => (i16::MIN.into(), i16::MAX.into()),
                    Primitive::UInt16 => (0, u16::MAX.into()),
                    Primitive::Int32 => (i32::MIN.into(), i32::MAX.into()),
                    Primitive::UInt32 => (0, u32::MAX.into()),
                    Primitive::Int64 => (i64::MIN.into(), i64::MAX.into()),
                    _ => (0, u64::MAX.into()),
                };
                if x < lo || x > hi {
                    return Err(bad());
                }
                if prim.is_signed_int(self.dialect) {
                    i64::try_from(x).map(Value::Int).map_err(|_| bad())
                } else {
                    u64::try_from(x).map(Value::UInt).map_err(|_| bad())
                }
            }
        }
    }

    fn parse_size(&self, text: &str, line_no: usize, what: &str) -> Result<usize, SchemaError> {
        // Parsed as u64 so the bound means the same on 32-bit targets (wasm32),
        // where `usize` cannot exceed it.
        match text.trim().parse::<u64>() {
            Ok(n) if n <= MAX_ARRAY_LEN as u64 => Ok(n as usize),
            _ => Err(self.err(line_no, format!("invalid {what} `{text}`"))),
        }
    }

    fn parse_type(
        &self,
        tok: &str,
        section_name: &str,
        line_no: usize,
    ) -> Result<(RawBase, Option<ArrayLen>, Option<usize>), SchemaError> {
        let (base_tok, array) = match tok.strip_suffix(']') {
            Some(head) => {
                let Some(open) = head.rfind('[') else {
                    return Err(self.err(line_no, format!("invalid type `{tok}`")));
                };
                let inner = head.get(open + 1..).unwrap_or("");
                let base = head.get(..open).unwrap_or("");
                let len = if inner.is_empty() {
                    ArrayLen::Unbounded
                } else if let Some(bound) = inner.strip_prefix("<=") {
                    ArrayLen::Bounded(self.parse_size(bound, line_no, "array bound")?)
                } else {
                    ArrayLen::Fixed(self.parse_size(inner, line_no, "array size")?)
                };
                (base, Some(len))
            }
            None => (tok, None),
        };
        if self.dialect == Dialect::Ros2 {
            for (prefix, prim) in [("string<=", Primitive::String), ("wstring<=", Primitive::WString)] {
                if let Some(bound) = base_tok.strip_prefix(prefix) {
                    let bound = self.parse_size(bound, line_no, "string bound")?;
                    return Ok((RawBase::Primitive(prim), array, Some(bound)));
                }
            }
        }
        if let Some(prim) = Primitive::from_name(base_tok, self.dialect) {
            return Ok((RawBase::Primitive(prim), array, None));
        }
        if base_tok.is_empty() || !base_tok.chars().all(|c| is_ident_char(c) || c == '/') {
            return Err(self.err(line_no, format!("invalid type `{tok}`")));
        }
        let written = base_tok.to_string();
        let parts: Vec<&str> = base_tok.split('/').collect();
        let (primary, fallback) = match parts.as_slice() {
            [ty] => {
                let in_pkg = match package_of(section_name) {
                    Some(pkg) => format!("{pkg}/{ty}"),
                    None => ty.to_string(),
                };
                match (*ty, self.dialect) {
                    ("Header", Dialect::Ros1) => ("std_msgs/Header".to_string(), None),
                    ("Header", Dialect::Ros2) => (in_pkg, Some("std_msgs/Header".to_string())),
                    _ => (in_pkg, None),
                }
            }
            [pkg, ty] if !pkg.is_empty() && !ty.is_empty() => (format!("{pkg}/{ty}"), None),
            [pkg, "msg", ty] if !pkg.is_empty() && !ty.is_empty() => (format!("{pkg}/{ty}"), None),
            _ => return Err(self.err(line_no, format!("invalid type `{tok}`"))),
        };
        Ok((RawBase::Named { primary, fallback, written }, array, None))
    }

    fn builtin_text(&self, name: &str) -> Option<&'static str> {
        let table = match self.dialect {
            Dialect::Ros1 => ROS1_BUILTINS,
            Dialect::Ros2 => ROS2_BUILTINS,
        };
        table.iter().find(|(n, _)| *n == name).map(|(_, text)| *text)
    }

    fn resolve(&self, sections: &mut Vec<Section>) -> Result<Schema, SchemaError> {
        // Register names; later duplicates of a name are ignored.
        let mut index: HashMap<String, TypeId> = HashMap::new();
        let mut kept: Vec<Section> = Vec::with_capacity(sections.len());
        for section in sections.drain(..) {
            if !index.contains_key(&section.name) {
                index.insert(section.name.clone(), TypeId(kept.len()));
                kept.push(section);
            }
        }
        // Resolve field types, adding built-in definitions on demand.
        let mut resolved: Vec<Vec<Field>> = Vec::with_capacity(kept.len());
        let mut i = 0;
        while let Some(section) = kept.get(i) {
            let mut fields = Vec::with_capacity(section.fields.len());
            let mut extra: Vec<Section> = Vec::new();
            for raw in &section.fields {
                let base = match &raw.base {
                    RawBase::Primitive(p) => BaseType::Primitive(*p),
                    RawBase::Named { primary, fallback, written } => {
                        let candidates = std::iter::once(primary).chain(fallback.iter());
                        let mut found = None;
                        for name in candidates.clone() {
                            if let Some(id) = index.get(name.as_str()) {
                                found = Some(*id);
                                break;
                            }
                        }
                        if found.is_none() {
                            for name in candidates {
                                if let Some(text) = self.builtin_text(name) {
                                    let id = TypeId(kept.len() + extra.len());
                                    index.insert(name.clone(), id);
                                    let mut parsed = self.split_sections(name, text, 0)?;
                                    for s in parsed.iter_mut() {
                                        for f in s.fields.iter_mut() {
                                            f.line = 0;
                                        }
                                        s.line = 0;
                                    }
                                    extra.extend(parsed);
                                    found = Some(id);
                                    break;
                                }
                            }
                        }
                        match found {
                            Some(id) => BaseType::Message(id),
                            None if written == primary => {
                                return Err(self.err(raw.line, format!("unknown type `{written}`")))
                            }
                            None => {
                                return Err(
                                    self.err(raw.line, format!("unknown type `{written}` (looked up as `{primary}`)"))
                                )
                            }
                        }
                    }
                };
                fields.push(Field {
                    name: raw.name.clone(),
                    ty: FieldType { base, array: raw.array, string_bound: raw.string_bound },
                    line: raw.line,
                });
            }
            resolved.push(fields);
            kept.extend(extra);
            i += 1;
        }

        let mut types: Vec<MessageDef> = kept
            .into_iter()
            .zip(resolved)
            .map(|(s, fields)| MessageDef { name: s.name, fields, constants: s.constants, min_size: 0 })
            .collect();

        // Reject cycles and deep nesting; compute minimal wire sizes.
        let mut state = vec![Visit::New; types.len()];
        for id in 0..types.len() {
            self.visit(&types, &mut state, id, 0)?;
        }
        for (def, st) in types.iter_mut().zip(&state) {
            if let Visit::Done { min_size, .. } = st {
                def.min_size = *min_size;
            }
        }
        Ok(Schema { name: self.schema.to_string(), dialect: self.dialect, root: TypeId(0), types, index })
    }

    /// Depth-first walk: returns (minimal wire size, nesting height) of `id`.
    fn visit(
        &self,
        types: &[MessageDef],
        state: &mut [Visit],
        id: usize,
        depth: usize,
    ) -> Result<(usize, usize), SchemaError> {
        match state.get(id) {
            Some(Visit::Done { min_size, height }) => return Ok((*min_size, *height)),
            Some(Visit::Active) => return Err(self.err(0, "internal: cycle not caught")),
            Some(Visit::New) => {}
            None => return Err(self.err(0, "internal: bad type id")),
        }
        let Some(def) = types.get(id) else { return Err(self.err(0, "internal: bad type id")) };
        if let Some(s) = state.get_mut(id) {
            *s = Visit::Active;
        }
        let mut total: usize = 0;
        let mut height = 0;
        for field in &def.fields {
            let elem = match field.ty.base {
                BaseType::Primitive(p) => p.min_size(),
                BaseType::Message(TypeId(child)) => {
                    let child_name = types.get(child).map(|d| d.name.as_str()).unwrap_or("?");
                    if matches!(state.get(child), Some(Visit::Active)) {
                        return Err(self.err(
                            field.line,
                            format!(
                                "type `{}` contains itself (field `{}` of type `{child_name}`)",
                                def.name, field.name
                            ),
                        ));
                    }
                    if depth + 1 >= MAX_DEPTH {
                        return Err(self.err(
                            field.line,
                            format!("message types nest deeper than {MAX_DEPTH} levels (field `{}`)", field.name),
                        ));
                    }
                    let (size, h) = self.visit(types, state, child, depth + 1)?;
                    if h + depth + 1 >= MAX_DEPTH {
                        return Err(self.err(
                            field.line,
                            format!("message types nest deeper than {MAX_DEPTH} levels (field `{}`)", field.name),
                        ));
                    }
                    height = height.max(h + 1);
                    size
                }
            };
            let size = match field.ty.array {
                None => elem,
                Some(ArrayLen::Fixed(n)) => elem.saturating_mul(n),
                Some(_) => 4,
            };
            total = total.saturating_add(size);
        }
        let min_size = total.max(1);
        if let Some(s) = state.get_mut(id) {
            *s = Visit::Done { min_size, height };
        }
        Ok((min_size, height))
    }
}

#[derive(Clone, Copy, Debug)]
enum Visit {
    New,
    Active,
    Done { min_size: usize, height: usize },
}

/// Parses a quoted ROS 2 string literal starting at `text[0] == quote`.
fn parse_quoted(text: &str, quote: char) -> Option<String> {
    let mut out = String::new();
    let mut chars = text.chars().skip(1);
    while let Some(c) = chars.next() {
        match c {
            '\\' => match chars.next()? {
                'n' => out.push('\n'),
                't' => out.push('\t'),
                other => out.push(other),
            },
            c if c == quote => {
                let rest: String = chars.collect();
                let rest = rest.trim();
                return (rest.is_empty() || rest.starts_with('#')).then_some(out);
            }
            c => out.push(c),
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const IMU: &str = "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w 1.0\n";

    fn names(schema: &Schema, ty: &str) -> Vec<String> {
        schema.fields(ty).unwrap().map(|f| f.name.clone()).collect()
    }

    #[test]
    fn parses_sections_and_builtin_time() {
        let s = parse_ros2msg("sensor_msgs/msg/Imu", IMU).unwrap();
        assert_eq!(s.name(), "sensor_msgs/msg/Imu");
        assert_eq!(s.root().name, "sensor_msgs/Imu");
        assert_eq!(names(&s, "sensor_msgs/Imu"), ["header", "orientation", "orientation_covariance"]);
        assert_eq!(names(&s, "geometry_msgs/msg/Quaternion"), ["x", "y", "z", "w"]);
        assert_eq!(names(&s, "builtin_interfaces/Time"), ["sec", "nanosec"]);
        let cov = s.root().field("orientation_covariance").unwrap();
        assert_eq!(cov.ty.array, Some(ArrayLen::Fixed(9)));
        assert_eq!(cov.ty.base, BaseType::Primitive(Primitive::Float64));
        // header: 4+4+4, quaternion: 32, covariance: 72
        assert_eq!(s.root().min_wire_size(), 12 + 32 + 72);
    }

    #[test]
    fn normalizes_names() {
        assert_eq!(normalize_type_name("geometry_msgs/msg/Pose"), "geometry_msgs/Pose");
        assert_eq!(normalize_type_name("geometry_msgs/Pose"), "geometry_msgs/Pose");
        assert_eq!(normalize_type_name("Pose"), "Pose");
        let text = "geometry_msgs/msg/Point p\nPoint q\n===\nMSG: geometry_msgs/msg/Point\nfloat64 x\n";
        let s = parse_ros2msg("geometry_msgs/msg/Thing", text).unwrap();
        let p = s.root().field("p").unwrap().ty.base;
        let q = s.root().field("q").unwrap().ty.base;
        assert_eq!(p, q);
        assert_eq!(s.types().count(), 2);
    }

    #[test]
    fn constants_defaults_comments_bounds() {
        let text = "# leading comment\n\
            int8 FOO=-3   # trailing\n\
            uint8 BAR = 200\n\
            string S=\"a # not a comment\"\n\
            string T='x'\n\
            float64 HALF=0.25\n\
            bool B=true\n\
            float64 x 0.5  # default ignored\n\
            int32[] xs [1, 2, 3]\n\
            string<=10 name\n\
            int16[<=5] few\n\
            wstring w\n\
            byte b\n\
            char c\n";
        let s = parse_ros2msg("pkg/msg/C", text).unwrap();
        let root = s.root();
        assert_eq!(root.fields.len(), 7);
        assert_eq!(root.constant("FOO").unwrap().value, Value::Int(-3));
        assert_eq!(root.constant("BAR").unwrap().value, Value::UInt(200));
        assert_eq!(root.constant("S").unwrap().value, Value::String("a # not a comment".into()));
        assert_eq!(root.constant("T").unwrap().value, Value::String("x".into()));
        assert_eq!(root.constant("HALF").unwrap().value, Value::Float(0.25));
        assert_eq!(root.constant("B").unwrap().value, Value::Bool(true));
        assert_eq!(root.field("name").unwrap().ty.string_bound, Some(10));
        assert_eq!(root.field("few").unwrap().ty.array, Some(ArrayLen::Bounded(5)));
        assert_eq!(root.field("xs").unwrap().ty.array, Some(ArrayLen::Unbounded));
    }

    #[test]
    fn ros1_builtins_and_header() {
        let text = "Header header\ntime t\nduration d\nbyte b\nchar c\nstring S=raw # kept\n";
        let s = parse_ros1msg("pkg/T", text).unwrap();
        assert_eq!(names(&s, "std_msgs/Header"), ["seq", "stamp", "frame_id"]);
        assert_eq!(s.root().constant("S").unwrap().value, Value::String("raw # kept".into()));
        assert_eq!(s.root().field("t").unwrap().ty.base, BaseType::Primitive(Primitive::Time));
        // `time` is not a ROS 2 type.
        let e = parse_ros2msg("pkg/T", "time t\n").unwrap_err();
        assert_eq!(e.to_string(), "schema `pkg/T`, line 1: unknown type `time` (looked up as `pkg/time`)");
    }

    #[test]
    fn errors_name_type_and_line() {
        let text = "std_msgs/Header header\n\n# c\ngeometry_msgs/Quaternio q\n";
        let e = parse_ros2msg("sensor_msgs/msg/Imu", text).unwrap_err();
        assert_eq!(e.to_string(), "schema `sensor_msgs/msg/Imu`, line 4: unknown type `geometry_msgs/Quaternio`");
        let cases: &[(&str, usize, &str)] = &[
            ("float64\n", 1, "expected `TYPE NAME`"),
            ("float64 x\nfloat64 9x\n", 2, "invalid field name"),
            ("float64 x\nfloat64 x\n", 2, "duplicate field"),
            ("float64[abc] x\n", 1, "invalid array size"),
            ("float64[99999999999999] x\n", 1, "invalid array size"),
            ("int8 X=300\n", 1, "invalid constant value"),
            ("int8[] X=3\n", 1, "constant `X`"),
            ("float64 x\n=====\nfloat64 y\n", 3, "expected `MSG: pkg/Type`"),
            ("float64 x\n=====\n", 2, "separator line"),
            ("a/b/c/d x\n", 1, "invalid type"),
            ("f!oat x\n", 1, "invalid type"),
            ("pkg/A a\n===\nMSG: pkg/A\npkg/B b\n===\nMSG: pkg/B\nA[] a\n", 7, "contains itself"),
            ("pkg/R self\n", 1, "contains itself"),
        ];
        for (text, line, needle) in cases {
            let e = parse_ros2msg("pkg/R", text).unwrap_err();
            assert_eq!(e.line, *line, "{text:?}: {e}");
            assert!(e.message.contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn deep_nesting_is_rejected() {
        let mut text = String::from("pkg/T0 f\n");
        for i in 0..100 {
            text.push_str(&format!("===\nMSG: pkg/T{i}\npkg/T{} f\n", i + 1));
        }
        text.push_str("===\nMSG: pkg/T100\nint8 x\n");
        let e = parse_ros2msg("pkg/Root", &text).unwrap_err();
        assert!(e.message.contains("nest deeper"), "{e}");
    }

    #[test]
    fn garbage_never_panics() {
        let samples = [
            "",
            "\n\n",
            "===",
            "MSG:",
            "MSG: \n",
            "[]",
            "x[",
            "x] y",
            "string<= s",
            "string<=5[<=] x",
            "\u{feff}int8 x",
            "int8 x=",
            "string s=\"",
            "uint8[4294967295] big\n",
        ];
        for s in samples {
            let _ = parse_ros2msg("a/B", s);
            let _ = parse_ros1msg("a/B", s);
        }
        let s = parse_ros2msg("a/B", "uint8[4294967295] big\n").unwrap();
        assert_eq!(s.root().min_wire_size(), 4294967295);
    }
}
