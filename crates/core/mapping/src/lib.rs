//! rovmap's mapping layer: assignment, tracking detections across frames,
//! litter maps on the pool floor, and the evaluation of maps and poses
//! against ground truth.
#![deny(missing_docs)]
// The unit tests read fixtures and time themselves; the library never does
// (crates/core/clippy.toml, which clippy finds from this crate's folder).
#![cfg_attr(test, allow(clippy::disallowed_methods, clippy::disallowed_types))]

pub mod assignment;
pub mod evaluation;
pub mod mapping;
pub mod tracking;

use rovmap_estimation::ekf;
use rovmap_recording::{csv, recording};
use rovmap_vision::camera;
