//! rovmap's core: everything the pipeline computes, with no I/O of its own.
//!
//! The crate takes bytes (an MCAP recording behind a [`recording::ByteSource`],
//! a YAML parameter file as text, decoded frames) and returns values. The CLI and
//! the browser are thin adapters over it.
//!
//! Its layers are crates of their own under `crates/core/`, each depending
//! only on the ones below it (so Cargo refuses an import that runs up a layer,
//! and a change compiles only what depends on it), re-exported here under
//! their module names:
//!
//! | layer | crate | modules |
//! |---|---|---|
//! | recordings | `rovmap-recording` | [`decode`], [`jpeg`], [`msgs`], [`recording`], [`tf`] |
//! | vision | `rovmap-vision` | [`camera`], [`segmentation`] |
//! | detection | `rovmap-detect` (the only one with tract) | [`detect`] |
//! | estimation | `rovmap-estimation` | [`ekf`], [`imu_track`], [`roslaunch`], [`yaw_offset`] |
//! | mapping | `rovmap-mapping` | [`assignment`], [`tracking`], [`mapping`], [`evaluation`] |
//! | application | `rovmap-core` (this crate) | [`pipeline`]: the replay stages, the setup, the session and its reports |
#![deny(missing_docs)]
// The unit tests read fixtures and time themselves; the library never does
// (crates/core/clippy.toml).
#![cfg_attr(test, allow(clippy::disallowed_methods, clippy::disallowed_types))]

pub mod pipeline;

pub use rovmap_detect::detect;
pub use rovmap_estimation::{ekf, imu_track, roslaunch, yaw_offset};
pub use rovmap_mapping::{assignment, evaluation, mapping, tracking};
pub use rovmap_recording::{decode, jpeg, msgs, recording, tf};
pub use rovmap_vision::{camera, segmentation};

use rovmap_recording::{csv, ros_names};
