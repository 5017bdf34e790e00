//! A 15-state extended Kalman filter with robot_localization's semantics.
//!
//! [`filter`] is the math (robot_localization's `Ekf` and `FilterBase`);
//! [`config`] reads robot_localization's ROS 2 parameter YAML into an
//! [`EkfConfig`], whose [`EkfConfig::filter_params`] builds the filter.

pub mod config;
pub mod filter;
pub mod node;

pub use config::{ConfigError, EkfConfig, SensorConfig, SensorKind};
pub use filter::{
    index, wrap_angle, Counters, Ekf, FilterParams, Measurement, Outcome, StateMatrix, StateVector, STATE_SIZE,
};
