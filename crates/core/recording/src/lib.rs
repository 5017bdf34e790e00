//! rovmap's recordings, the lowest layer of its core: containers (MCAP, ROS 1
//! bags, their split folders) read through a byte-range source, message
//! decoding by each channel's schema, ROS message types, images and
//! transforms. No file or network I/O: it takes bytes and returns values.
#![deny(missing_docs)]
// The unit tests read fixtures and time themselves; the library never does
// (crates/core/clippy.toml, which clippy finds from this crate's folder).
#![cfg_attr(test, allow(clippy::disallowed_methods, clippy::disallowed_types))]

pub mod csv;
pub mod decode;
pub mod jpeg;
pub mod msgs;
pub mod recording;
pub mod ros_names;
pub mod tf;
pub mod yaml;
