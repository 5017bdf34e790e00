//! The 15-state extended and unscented Kalman filters of robot_localization, with its semantics.
//!
//! [`filter`] is the math (robot_localization's `Ekf`, `Ukf` and `FilterBase`);
//! [`config`] reads robot_localization's ROS 2 parameter YAML into an
//! [`EkfConfig`], whose [`EkfConfig::filter_params`] builds the filter.

pub mod config;
pub mod filter;
pub mod node;
pub mod packed_covariance;
pub mod smoother;
pub mod step_log;

pub use config::{ConfigError, EkfConfig, SensorConfig, SensorKind};
pub use filter::{
    index, wrap_angle, Counters, Filter, FilterKind, FilterParams, Measurement, Outcome, StateMatrix, StateVector,
    UnscentedParams, STATE_SIZE,
};
