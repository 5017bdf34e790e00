//! `rovmap-fuzz`: run the mutation fuzzer, replay or minimise reproducers.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use rovmap_fuzz::runner::kind_of_path;
use rovmap_fuzz::{fuzz_with, minimize_kind, regressions_dir, replay, FuzzOptions, Kind, Kinds, Target, DEFAULT_SEED};

const USAGE: &str = "\
usage:
  rovmap-fuzz run [--seconds N] [--seed S] [--out DIR] [--no-ekf] [--no-oracle]
      [--strict-oracle] [--only T,T]
      fuzz for N seconds (default 60) from PRNG seed S (decimal or 0x hex;
      default 0x5eed0ff022c0de00); reproducers go to DIR (default fuzz/regressions).
      --no-ekf leaves the EKF out of the recording target, --no-oracle the
      message-count comparison with the mcap crate's reader; --strict-oracle
      makes losses in known core gaps findings too; --only fuzzes
      just the targets named (mcap, profile, ekfyaml, camera, truth,
      checkpoints, onnx, pipeline). Exit status 1 if anything was found.
  rovmap-fuzz replay DIR
      run the target its extension names on every reproducer of DIR (.mcap,
      .profile, .onnx, ...); exit status 1 on a panic, an allocation over
      256 MiB or a silent loss (a hang ends it with status 1 after 20 s).
  rovmap-fuzz minimize FILE [--seconds N] [--out DIR] [--no-ekf]
      shrink a reproducer while it fails the same way (default 30 s) and
      write the result to DIR (default: FILE's folder).";

fn parse_u64(s: &str) -> Result<u64, String> {
    let parsed = match s.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(&hex.replace('_', ""), 16),
        None => s.replace('_', "").parse(),
    };
    parsed.map_err(|e| format!("`{s}`: {e}"))
}

struct Options {
    seconds: u64,
    seed: u64,
    out: Option<PathBuf>,
    target: Target,
    positional: Vec<String>,
}

fn options(args: &[String], default_seconds: u64) -> Result<Options, String> {
    let mut o = Options {
        seconds: default_seconds,
        seed: DEFAULT_SEED,
        out: None,
        target: Target::default(),
        positional: Vec::new(),
    };
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{arg} needs a value"));
        match arg.as_str() {
            "--seconds" => o.seconds = parse_u64(value()?)?,
            "--seed" => o.seed = parse_u64(value()?)?,
            "--out" => o.out = Some(PathBuf::from(value()?)),
            "--no-ekf" => o.target.ekf = false,
            "--no-oracle" => o.target.oracle = false,
            "--strict-oracle" => o.target.strict_oracle = true,
            "--only" => o.target.kinds = Kinds::parse(value()?)?,
            "-h" | "--help" => return Err(String::new()),
            s if s.starts_with('-') => return Err(format!("unknown option {s}")),
            s => o.positional.push(s.to_string()),
        }
    }
    Ok(o)
}

fn run(args: &[String]) -> Result<ExitCode, String> {
    let (command, rest) = args.split_first().ok_or_else(String::new)?;
    match command.as_str() {
        "run" => {
            let o = options(rest, 60)?;
            if !o.positional.is_empty() {
                return Err(format!("unexpected argument {}", o.positional[0]));
            }
            let out = o.out.unwrap_or_else(regressions_dir);
            eprintln!("rovmap-fuzz: fuzzing for {} s, seed {:#x}, reproducers to {}", o.seconds, o.seed, out.display());
            let options =
                FuzzOptions { duration: Duration::from_secs(o.seconds), seed: o.seed, out_dir: out, target: o.target };
            let report = fuzz_with(&options);
            for f in &report.findings {
                let path = f.path.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "(not saved)".into());
                println!("{}: {} ({} bytes)\n    {}", f.kind.name(), path, f.len, f.message);
            }
            println!("rovmap-fuzz: seed {:#x}; {report}", report.seed);
            Ok(if report.findings.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        "replay" => {
            let o = options(rest, 0)?;
            let [dir] = o.positional.as_slice() else { return Err("replay needs one DIR".into()) };
            let results = replay(&PathBuf::from(dir)).map_err(|e| format!("{dir}: {e}"))?;
            let mut failed = 0;
            for r in &results {
                match &r.panic {
                    Some(p) => {
                        failed += 1;
                        println!(
                            "PANIC {}: at {}: {}\n    frames: {}",
                            r.path.display(),
                            p.location,
                            p.message,
                            p.frames()
                        );
                    }
                    None if r.loss.is_some() => {
                        failed += 1;
                        println!("LOSS  {}: {}", r.path.display(), r.loss.as_deref().unwrap_or_default());
                    }
                    None if r.usage.peak > rovmap_fuzz::runner::ALLOC_LIMIT => {
                        failed += 1;
                        println!(
                            "ALLOC {}: {} MiB at once\n    at: {}",
                            r.path.display(),
                            r.usage.peak >> 20,
                            r.alloc_site.as_deref().unwrap_or("?")
                        );
                    }
                    None => println!("ok    {} ({:.3} s)", r.path.display(), r.elapsed.as_secs_f64()),
                }
            }
            println!("rovmap-fuzz: {} files, {failed} failed", results.len());
            Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        "minimize" => {
            let o = options(rest, 30)?;
            let [file] = o.positional.as_slice() else { return Err("minimize needs one FILE".into()) };
            let file = PathBuf::from(file);
            let data = std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
            let input = kind_of_path(&file).unwrap_or(Kind::Recording);
            let small = minimize_kind(input, &data, Duration::from_secs(o.seconds), o.target);
            let kind = file
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.split('-').next())
                .unwrap_or("min")
                .to_string();
            let dir = o.out.or_else(|| file.parent().map(PathBuf::from)).unwrap_or_default();
            let path = rovmap_fuzz::runner::save_input(&dir, &kind, input, &small).map_err(|e| e.to_string())?;
            println!("{} bytes -> {} bytes: {}", data.len(), small.len(), path.display());
            Ok(ExitCode::SUCCESS)
        }
        other => Err(format!("unknown command {other}")),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(code) => code,
        Err(e) => {
            if !e.is_empty() {
                eprintln!("rovmap-fuzz: {e}");
            }
            eprintln!("{USAGE}");
            ExitCode::from(2)
        }
    }
}
