//! rovmap's core: everything the pipeline computes, with no I/O of its own.
//!
//! The crate takes bytes (an MCAP recording behind a [`recording::ByteSource`],
//! a YAML parameter file as text, decoded frames) and returns values. The CLI and
//! the browser are thin adapters over it.
#![deny(missing_docs)]
// The unit tests read fixtures and time themselves; the library never does
// (crates/core/clippy.toml).
#![cfg_attr(test, allow(clippy::disallowed_methods, clippy::disallowed_types))]

pub mod assignment;
pub mod camera;
mod csv;
pub mod decode;
pub mod detect;
pub mod ekf;
pub mod evaluation;
pub mod imu_track;
pub mod jpeg;
pub mod mapping;
pub mod msgs;
pub mod pipeline;
pub mod recording;
mod ros_names;
pub mod roslaunch;
pub mod segmentation;
pub mod tf;
pub mod tracking;
mod yaml;
pub mod yaw_offset;
