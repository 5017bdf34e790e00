//! A 15-state extended Kalman filter with robot_localization's semantics.
