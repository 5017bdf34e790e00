//! `rovmap-sim SCENARIO.toml -o OUT.mcap [--seed N]`: renders a scenario to MCAP.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use rovmap_sim::{simulate_to, Scenario};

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

/// A buffered file that can also be read back (the simulator rewrites the
/// summary section once the recording is written).
struct BufferedFile(std::io::BufWriter<std::fs::File>);

impl std::io::Write for BufferedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

impl std::io::Seek for BufferedFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.seek(pos)
    }
}

impl std::io::Read for BufferedFile {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        use std::io::Write;
        self.0.flush()?;
        self.0.get_mut().read(buf)
    }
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
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    let started = Instant::now();
    let mut last = -1i64;
    let mut progress = |f: f64| {
        let pct = (f * 100.0).floor() as i64;
        if pct / 10 != last / 10 {
            eprint!("\r{pct:3}%");
            last = pct;
        }
    };
    let file = simulate_to(&scenario, BufferedFile(std::io::BufWriter::with_capacity(1 << 20, file)), &mut progress)?;
    let file = file.0.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {}", args.output.display(), e.error()))?;
    file.sync_all().with_context(|| format!("writing {}", args.output.display()))?;
    let size = std::fs::metadata(&args.output).map(|m| m.len()).unwrap_or(0);
    eprintln!(
        "\r{}: {:.1} s simulated, {:.2} MB, in {:.1} s",
        args.output.display(),
        scenario.duration_s,
        size as f64 / 1e6,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
