//! Message decoding by schema: `ros2msg`/`cdr`, `ros1msg`/`ros1`, `jsonschema`/`json`.
//!
//! Nothing here looks at topic names: a channel's schema encoding, schema text
//! and message encoding alone decide how its bytes are read.

pub mod value;

pub use value::{Value, ViewError};
