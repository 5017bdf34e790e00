//! rovmap's detector layer: YOLO-family ONNX models loaded and run by tract.
//! The only layer that compiles tract.
#![deny(missing_docs)]
// The unit tests read fixtures and time themselves; the library never does
// (crates/core/clippy.toml, which clippy finds from this crate's folder).
#![cfg_attr(test, allow(clippy::disallowed_methods, clippy::disallowed_types))]

pub mod detect;

use rovmap_recording::yaml;
