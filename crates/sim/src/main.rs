//! `rovmap-sim SCENARIO.toml -o OUT.mcap [--seed N] [--duration S]`: renders a scenario to MCAP
//! (with `output.form = "lab_bag"`: a ROS 1 bag in the paper's lab's form,
//! and beside it the lab's launch file and profile, `OUT.launch` and
//! `OUT_profile.toml`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use rovmap_sim::{simulate_to_file, Scenario};

/// Simulate a BlueROV2 pool experiment into a ROS 2 MCAP recording.
#[derive(Parser)]
#[command(name = "rovmap-sim", version)]
struct Args {
    /// Scenario file (TOML; an empty file is the default scenario).
    scenario: PathBuf,
    /// Output recording.
    #[arg(short, long)]
    output: PathBuf,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override the scenario's duration (seconds).
    #[arg(long)]
    duration: Option<f64>,
    /// Print the fully resolved scenario and exit.
    #[arg(long)]
    print_scenario: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let text =
        std::fs::read_to_string(&args.scenario).with_context(|| format!("reading {}", args.scenario.display()))?;
    let mut scenario = Scenario::from_toml(&text).with_context(|| format!("in {}", args.scenario.display()))?;
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    if let Some(duration) = args.duration {
        scenario.duration_s = duration;
        scenario.validate().with_context(|| format!("--duration {duration}"))?;
    }
    if args.print_scenario {
        print!("{}", scenario.to_toml()?);
        return Ok(());
    }
    let started = Instant::now();
    let mut last = -1i64;
    let mut progress = |f: f64| {
        let pct = (f * 100.0).floor() as i64;
        if pct / 10 != last / 10 {
            eprint!("\r{pct:3}%");
            last = pct;
        }
    };
    let size = simulate_to_file(&scenario, &args.output, &mut progress)?;
    if scenario.output.form == rovmap_sim::scenario::OutputForm::LabBag {
        let (launch, profile) = rovmap_sim::lab::lab_setup(&scenario);
        let stem = args.output.with_extension("");
        let (launch_path, profile_path) =
            (stem.with_extension("launch"), PathBuf::from(format!("{}_profile.toml", stem.display())));
        std::fs::write(&launch_path, launch).with_context(|| format!("writing {}", launch_path.display()))?;
        std::fs::write(&profile_path, profile.to_toml())
            .with_context(|| format!("writing {}", profile_path.display()))?;
        eprintln!("the lab's files: {} and {}", launch_path.display(), profile_path.display());
    }
    eprintln!(
        "\r{}: {:.1} s simulated, {:.2} MB, in {:.1} s",
        args.output.display(),
        scenario.duration_s,
        size as f64 / 1e6,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
