//! The application layer: a recording replayed through rovmap's pipeline.
//! The replay stages (`engine`: one pass; `replay`: what a whole replay
//! produced; `offline`: the passes that need the whole recording;
//! `ekf_replay`: the filter alone), the set-up (`profile`, `roles`, `setup`),
//! the session the CLI and the page both drive (`session`), and what they
//! show and write (`view`, `viewer`, `report`, `formats`, `export`,
//! `results_mcap`, `check`). Files depend on one another without circles:
//! each names the file that defines what it uses, and this one only
//! declares and re-exports.

mod channels;
pub mod check;
pub mod clock;
pub mod ekf_replay;
pub mod engine;
mod error;
pub mod export;
pub mod formats;
mod input_binding;
pub mod litter;
pub mod offline;
pub mod profile;
pub mod replay;
pub mod report;
pub mod results_mcap;
pub mod roles;
pub mod session;
pub mod setup;
pub mod view;
pub mod viewer;

pub use channels::{ChannelDecoders, DecodedMessage};
pub use ekf_replay::{replay_ekf, EkfReplay, TF_STATIC_TOPIC};
pub use error::PipelineError;
