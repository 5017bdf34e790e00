//! `rovmap-sim SCENARIO.toml -o OUT.mcap [--seed N]`: renders a scenario to MCAP.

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
    eprintln!(
        "\r{}: {:.1} s simulated, {:.2} MB, in {:.1} s",
        args.output.display(),
        scenario.duration_s,
        size as f64 / 1e6,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
