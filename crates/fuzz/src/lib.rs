//! rovmap's fuzzer: a stable-Rust mutation fuzzer over rovmap-core's
//! open + decode path.
//!
//! [`fuzz_one`] is the target: [`Recording::open`](rovmap_core::recording::Recording::open)
//! on the input bytes, every message read and decoded through
//! [`ChannelDecoders`](rovmap_core::pipeline::ChannelDecoders), each message read
//! through the typed view its schema names (images also converted to RGB),
//! and everything replayed through an [`EkfNode`](rovmap_core::ekf::node::EkfNode)
//! and through [`replay_ekf`](rovmap_core::pipeline::replay_ekf).
//! It must never panic, hang or allocate without bound, whatever the bytes.
//!
//! Every recording is also read by the `mcap` crate's linear reader, and
//! rovmap recovering fewer messages is a finding ([`oracle`]).
//!
//! Besides recordings, the fuzzer has targets ([`inputs::Kind`]) for the
//! profile, robot_localization YAML, camera calibration, ground truth and
//! check-point parsers, ONNX loading, and the pipeline's stages
//! (segmentation, projection, tracking, mapping) on numbers from the bytes.
//!
//! [`fuzz_for`] mutates seed inputs ([`seeds`], [`inputs::seeds_of`]; decode
//! bombs among them) for a while, recordings half the time with the
//! structured mutator ([`structure`]: records inside chunks changed, chunks
//! re-compressed and checksummed), and keeps a corpus per target of inputs
//! that produced a new [`Observation`] feature (a cheap stand-in for
//! coverage). Panics, hangs, oversized allocations and silent losses are
//! saved to `fuzz/regressions/`, whose files the crate's tests replay.
//!
//! This crate installs a counting global allocator ([`guard`]) in every
//! binary that links it.
#![deny(missing_docs)]

pub mod guard;
pub mod inputs;
pub mod mutate;
pub mod oracle;
pub mod runner;
pub mod seeds;
pub mod structure;
pub mod target;

pub use inputs::{observe_kind, Kind, Kinds};
pub use runner::{
    fuzz_for, fuzz_with, minimize, minimize_kind, replay, Finding, FindingKind, FuzzOptions, Report, DEFAULT_SEED,
};
pub use target::{fuzz_one, observe, observe_with, Observation, Target};

#[global_allocator]
static ALLOCATOR: guard::CountingAlloc = guard::CountingAlloc;

/// The workspace's `fuzz/regressions` folder (reproducers of past findings).
pub fn regressions_dir() -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions");
    dir.canonicalize().unwrap_or(dir)
}
