//! `rovmap-bench`: timings for developers, kept out of the product CLI.
//!
//! - `stages`: the native side of the benchmark harness (`bench/run.mjs`);
//! - `app-layer`: the application layer's costs (set-up per profile change,
//!   a scrubbed frame, chunks inflated per ROV frame by the split detection);
//! - `bag-read`: the full read of ROS 1 bags (open + every message), the
//!   native side of the harness's bag rows (its peer: `rosbags`).

mod app_layer;
mod bag_read;
mod stages;

// The CLI's positioned-read file source, shared rather than copied.
#[path = "../../cli/src/file_source.rs"]
mod file_source;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use rovmap_core::detect::{Detector, DetectorOptions};
use rovmap_core::recording::Recording;

use file_source::FileSource;

#[derive(Parser)]
#[command(name = "rovmap-bench", about = "rovmap's benchmarks (JSON on stdout)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Time the stages natively (frame read+decode, JPEG decode, segmentation, detection, forward pass, a large
    /// recording's open and full read, the whole replay): the native column of `bench/run.mjs`.
    Stages {
        /// The recording (.mcap).
        recording: PathBuf,
        /// Frames timed per stage, spread over the recording.
        #[arg(long, default_value_t = 20)]
        frames: usize,
        /// A large recording with a 1920x1080 overhead camera: times opening it, reading every message, and
        /// segmenting its middle frame (written to `--inputs` for the OpenCV peer).
        #[arg(long)]
        large: Option<PathBuf>,
        /// Also time tract's forward pass alone on these models (repeatable), on the harness's fixed input.
        #[arg(long)]
        model: Vec<PathBuf>,
        /// Where to write the inputs the peers time (`bench/run.mjs`).
        #[arg(long)]
        inputs: Option<PathBuf>,
    },
    /// The application layer: set-up per profile change, ms per scrubbed frame, chunks inflated per ROV frame when
    /// detection is split in two shares.
    AppLayer {
        /// The recording (.mcap).
        recording: PathBuf,
    },
    /// The full read of ROS 1 bags: open, then every message's bytes in log-time order (nothing deserialised),
    /// median of `--runs` after a warm-up: the native rovmap column of the harness's bag rows.
    BagRead {
        /// The bags (.bag, format 2.0).
        #[arg(required = true)]
        bags: Vec<PathBuf>,
        /// Timed full reads per bag.
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Also time the chunk spans read alone and one copy of their bytes.
        #[arg(long)]
        breakdown: bool,
    },
}

/// The bundled litter detector.
const BUNDLED_MODEL: &[u8] = include_bytes!("../../../fixtures/detector/litter.onnx");

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Stages { recording, frames, large, model, inputs } => {
            stages::bench(&recording, frames.max(1), large.as_deref(), &model, inputs.as_deref())
        }
        Command::AppLayer { recording } => app_layer::bench(&recording),
        Command::BagRead { bags, runs, breakdown } => bag_read::bench(&bags, runs.max(1), breakdown),
    }
}

/// Opens a recording file.
fn open(path: &Path) -> Result<(Recording, FileSource)> {
    let mut source =
        FileSource::open_all(&[path.to_path_buf()]).with_context(|| format!("cannot open `{}`", path.display()))?;
    anyhow::ensure!(source.len() >= 8, "`{}` is {} bytes long: not an MCAP recording", path.display(), source.len());
    let spans = source.spans();
    let recording = Recording::open_parts(&mut source, &spans, &mut |_, _| {})
        .with_context(|| format!("`{}` is not a readable recording", path.display()))?;
    Ok((recording, source))
}

/// Loads `model` (default: the bundled detector).
fn load_detector(model: Option<&Path>, _names: Option<&Path>) -> Result<Detector> {
    let bytes = match model {
        Some(p) => std::fs::read(p).with_context(|| format!("cannot read `{}`", p.display()))?,
        None => BUNDLED_MODEL.to_vec(),
    };
    Detector::from_onnx(&bytes, DetectorOptions::default()).context("loading the detector")
}
