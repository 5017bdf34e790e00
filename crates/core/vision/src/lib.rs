//! rovmap's vision layer: camera models (pinhole, ROS distortion models) and
//! their projections to and from the pool's planes, and the HSV segmentation
//! that finds the ROV's patch in an overhead frame.
#![deny(missing_docs)]
// The unit tests read fixtures and time themselves; the library never does
// (crates/core/clippy.toml, which clippy finds from this crate's folder).
#![cfg_attr(test, allow(clippy::disallowed_methods, clippy::disallowed_types))]

pub mod camera;
pub mod segmentation;

// Paths inside the moved modules (`crate::yaml`) resolve through the layer below.
use rovmap_recording::yaml;
