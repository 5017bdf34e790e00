//! The generic value tree every decoder produces and every typed view reads.

use std::fmt;

/// A decoded message (or part of one), independent of its wire encoding.
///
/// Decoders keep the widest faithful variant: signed integers as [`Value::Int`],
/// unsigned as [`Value::UInt`], `float32`/`float64` as [`Value::Float`], and
/// `uint8[]`/`byte[]`/`char[]` sequences as [`Value::Bytes`] so that image data
/// stays one contiguous buffer. Struct fields keep their schema order.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `bool`.
    Bool(bool),
    /// `int8` .. `int64`.
    Int(i64),
    /// `uint8` .. `uint64` (and `byte`, `char` outside arrays).
    UInt(u64),
    /// `float32`, `float64`.
    Float(f64),
    /// `string`, `wstring`.
    String(String),
    /// `uint8[]`, `byte[]`, `char[]` (fixed or variable length).
    Bytes(Vec<u8>),
    /// Any other array or sequence.
    Array(Vec<Value>),
    /// A nested message: field names and values in schema order.
    Struct(Vec<(String, Value)>),
}

/// A typed view asked a value for something it does not hold.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("field `{path}`: expected {expected}, found {found}")]
pub struct ViewError {
    /// Dotted path of the field, e.g. `header.stamp.sec`.
    pub path: String,
    /// What the view expected, e.g. `a number`.
    pub expected: &'static str,
    /// What was there instead.
    pub found: String,
}

impl ViewError {
    /// Builds an error for `path`.
    pub fn new(path: impl Into<String>, expected: &'static str, found: impl Into<String>) -> Self {
        ViewError { path: path.into(), expected, found: found.into() }
    }

    /// Prefixes the path with an enclosing field name.
    pub fn within(mut self, parent: &str) -> Self {
        self.path = if self.path.is_empty() { parent.to_string() } else { format!("{parent}.{}", self.path) };
        self
    }
}

impl Value {
    /// A short name of the variant, for error messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Bool(_) => "a bool",
            Value::Int(_) | Value::UInt(_) => "an integer",
            Value::Float(_) => "a float",
            Value::String(_) => "a string",
            Value::Bytes(_) => "bytes",
            Value::Array(_) => "an array",
            Value::Struct(_) => "a struct",
        }
    }

    /// The field `name` of a struct.
    pub fn field(&self, name: &str) -> Result<&Value, ViewError> {
        match self {
            Value::Struct(fields) => fields
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, v)| v)
                .ok_or_else(|| ViewError::new(name, "a field", "nothing")),
            other => Err(ViewError::new(name, "a struct", other.kind())),
        }
    }

    /// The field `name` if present.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.field(name).ok()
    }

    /// Any numeric value as `f64` (JSON decoders cannot tell ints from floats).
    pub fn as_f64(&self) -> Result<f64, ViewError> {
        match *self {
            Value::Float(x) => Ok(x),
            Value::Int(x) => Ok(x as f64),
            Value::UInt(x) => Ok(x as f64),
            Value::Bool(b) => Ok(b as u8 as f64),
            ref other => Err(ViewError::new("", "a number", other.kind())),
        }
    }

    /// Any integral value as `i64`.
    pub fn as_i64(&self) -> Result<i64, ViewError> {
        match *self {
            Value::Int(x) => Ok(x),
            Value::UInt(x) => i64::try_from(x).map_err(|_| ViewError::new("", "an i64", x.to_string())),
            Value::Float(x) if x.fract() == 0.0 && x.abs() < 9.0e18 => Ok(x as i64),
            ref other => Err(ViewError::new("", "an integer", other.kind())),
        }
    }

    /// Any non-negative integral value as `u64`.
    pub fn as_u64(&self) -> Result<u64, ViewError> {
        match *self {
            Value::UInt(x) => Ok(x),
            Value::Int(x) if x >= 0 => Ok(x as u64),
            Value::Float(x) if x.fract() == 0.0 && (0.0..1.8e19).contains(&x) => Ok(x as u64),
            ref other => Err(ViewError::new("", "an unsigned integer", other.to_string())),
        }
    }

    /// A boolean.
    pub fn as_bool(&self) -> Result<bool, ViewError> {
        match *self {
            Value::Bool(b) => Ok(b),
            Value::UInt(x) => Ok(x != 0),
            Value::Int(x) => Ok(x != 0),
            ref other => Err(ViewError::new("", "a bool", other.kind())),
        }
    }

    /// A string.
    pub fn as_str(&self) -> Result<&str, ViewError> {
        match self {
            Value::String(s) => Ok(s),
            other => Err(ViewError::new("", "a string", other.kind())),
        }
    }

    /// An array's elements (bytes are not elements; use [`Value::to_bytes`]).
    pub fn as_array(&self) -> Result<&[Value], ViewError> {
        match self {
            Value::Array(items) => Ok(items),
            other => Err(ViewError::new("", "an array", other.kind())),
        }
    }

    /// Byte data: [`Value::Bytes`], an array of small integers (JSON), or a
    /// base64 string (the rosbridge / Foxglove JSON convention for `uint8[]`).
    pub fn to_bytes(&self) -> Result<std::borrow::Cow<'_, [u8]>, ViewError> {
        use base64::Engine as _;
        match self {
            Value::Bytes(b) => Ok(std::borrow::Cow::Borrowed(b)),
            Value::Array(items) => items
                .iter()
                .map(|v| v.as_u64().ok().and_then(|x| u8::try_from(x).ok()))
                .collect::<Option<Vec<u8>>>()
                .map(std::borrow::Cow::Owned)
                .ok_or_else(|| ViewError::new("", "bytes", "an array with non-byte elements")),
            Value::String(s) => base64::engine::general_purpose::STANDARD
                .decode(s)
                .map(std::borrow::Cow::Owned)
                .map_err(|_| ViewError::new("", "bytes (base64)", "a string that is not base64")),
            other => Err(ViewError::new("", "bytes", other.kind())),
        }
    }

    /// The numbers of an array (of any numeric element type) as `f64`s.
    pub fn to_f64_vec(&self) -> Result<Vec<f64>, ViewError> {
        match self {
            Value::Bytes(b) => Ok(b.iter().map(|&x| x as f64).collect()),
            Value::Array(items) => {
                items.iter().enumerate().map(|(i, v)| v.as_f64().map_err(|e| e.within(&format!("[{i}]")))).collect()
            }
            other => Err(ViewError::new("", "an array of numbers", other.kind())),
        }
    }

    /// The value as JSON, the way `mcap cat --json` and rosbridge print messages:
    /// bytes become a base64 string, non-finite floats become `null`.
    pub fn to_json(&self) -> serde_json::Value {
        use base64::Engine as _;
        use serde_json::Value as J;
        match self {
            Value::Bool(b) => J::Bool(*b),
            Value::Int(x) => J::from(*x),
            Value::UInt(x) => J::from(*x),
            Value::Float(x) => serde_json::Number::from_f64(*x).map(J::Number).unwrap_or(J::Null),
            Value::String(s) => J::String(s.clone()),
            Value::Bytes(b) => J::String(base64::engine::general_purpose::STANDARD.encode(b)),
            Value::Array(items) => J::Array(items.iter().map(Value::to_json).collect()),
            Value::Struct(fields) => J::Object(fields.iter().map(|(k, v)| (k.clone(), v.to_json())).collect()),
        }
    }

    /// Builds a struct value from `(name, value)` pairs.
    pub fn record<I, S>(fields: I) -> Value
    where
        I: IntoIterator<Item = (S, Value)>,
        S: Into<String>,
    {
        Value::Struct(fields.into_iter().map(|(k, v)| (k.into(), v)).collect())
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.to_json())
    }
}

impl From<f64> for Value {
    fn from(x: f64) -> Self {
        Value::Float(x)
    }
}

impl From<bool> for Value {
    fn from(x: bool) -> Self {
        Value::Bool(x)
    }
}

impl From<&str> for Value {
    fn from(x: &str) -> Self {
        Value::String(x.to_string())
    }
}

impl From<String> for Value {
    fn from(x: String) -> Self {
        Value::String(x)
    }
}

impl From<Vec<f64>> for Value {
    fn from(x: Vec<f64>) -> Self {
        Value::Array(x.into_iter().map(Value::Float).collect())
    }
}
