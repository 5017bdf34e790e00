//! rovmap's estimation layer: robot_localization's EKF and UKF and their
//! parameters (ROS 2 YAML and roslaunch XML), the RTS smoother over their
//! steps, and the IMU's yaw offset estimated against overhead fixes.
#![deny(missing_docs)]
// The unit tests read fixtures and time themselves; the library never does
// (crates/core/clippy.toml, which clippy finds from this crate's folder).
#![cfg_attr(test, allow(clippy::disallowed_methods, clippy::disallowed_types))]

pub mod ekf;
pub mod imu_track;
pub mod roslaunch;
pub mod yaw_offset;

use rovmap_recording::{decode, msgs, ros_names, tf, yaml};
