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
//! [`fuzz_for`] mutates seed recordings ([`seeds`]) for a while and keeps a
//! corpus of inputs that produced a new [`Observation`] feature (a cheap
//! stand-in for coverage). Panics, hangs and oversized allocations are saved
//! to `fuzz/regressions/`, whose files the crate's tests replay.
//!
//! This crate installs a counting global allocator ([`guard`]) in every
//! binary that links it.
#![deny(missing_docs)]

pub mod guard;
pub mod mutate;
pub mod runner;
pub mod seeds;
pub mod target;

pub use runner::{fuzz_for, fuzz_with, minimize, replay, Finding, FindingKind, FuzzOptions, Report, DEFAULT_SEED};
pub use target::{fuzz_one, observe, observe_with, Observation, Target};

#[global_allocator]
static ALLOCATOR: guard::CountingAlloc = guard::CountingAlloc;

/// The workspace's `fuzz/regressions` folder (reproducers of past findings).
pub fn regressions_dir() -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions");
    dir.canonicalize().unwrap_or(dir)
}
