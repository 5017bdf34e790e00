//! rovmap's simulator: BlueROV2 pool experiments rendered into ROS 2 MCAP
//! recordings that look, to rovmap's algorithms, like the lab's.
//!
//! A [`Scenario`] (TOML, every key defaulted) describes the pool, the ROV and
//! its yellow patch, the scripted drive, the sensors, the lighting and the
//! litter. [`simulate`] runs it: a 200 Hz motion model, the IMU and barometer
//! with the lab's noise, and two ray-cast cameras (the overhead camera seeing
//! through the refracting water surface, and the ROV's tilting camera), then
//! writes everything, with ground truth, to MCAP. Same scenario and seed give
//! byte-identical files.
//!
//! Conventions (frames, topics) are in [`frames`] and [`record`].
#![deny(missing_docs)]

pub mod frames;
pub mod lab;
pub mod motion;
pub mod record;
pub mod render;
mod rng;
pub mod scenario;
pub mod world;

pub use record::{simulate, simulate_to, simulate_to_file, topics, Scene};
pub use render::{
    random_rov_camera_pose, render_rov_view, set_render_threads, LitterBox, RovRenderer, RovView, RovViewOptions,
};
pub use scenario::{LitterClass, PathKind, Scenario};
pub use world::World;

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario text is not valid TOML, has an unknown key or a value of
    /// the wrong type (the message names the key and its line).
    #[error("scenario: {message}")]
    Scenario {
        /// The parser's message.
        message: String,
    },
    /// A value is out of range.
    #[error("scenario key `{key}`: {reason}")]
    Invalid {
        /// The key, dotted (`imu.rate_hz`).
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// Encoding or writing the recording failed.
    #[error("writing the recording: {message}")]
    Output {
        /// What failed.
        message: String,
    },
}
