//! `rovmap pose`: the pose pipeline over a recording, with RMSE against ground truth.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use rovmap_core::ekf::config::FilterNode;
use rovmap_core::ekf::filter::index::*;
use rovmap_core::evaluation::Checkpoint;
use rovmap_core::pipeline::formats::parse_checkpoints;
use rovmap_core::pipeline::profile::{Profile, ProfileImport};
use rovmap_core::pipeline::replay::{YawOffsetReport, YawOffsetSource};
use rovmap_core::pipeline::report::PoseFigures;

use crate::files::write_trajectory;
use crate::litter::frames_ahead;
use crate::open::{open_session, progress_bar};

/// Camera calibrations given as files (ROS `camera_calibration` YAML), over the profile's.
#[derive(clap::Args, Debug)]
pub struct CameraFiles {
    /// The overhead camera's calibration (ROS camera calibration YAML).
    #[arg(long)]
    overhead_camera: Option<PathBuf>,
    /// The ROV camera's calibration (ROS camera calibration YAML).
    #[arg(long)]
    rov_camera: Option<PathBuf>,
}

/// Which robot_localization node runs and how it is started: over the
/// profile's `[ekf_node]`, as `rosrun`/`ros2 run` and roslaunch are told.
#[derive(clap::Args, Debug)]
pub struct FilterNodeArgs {
    /// The filter node in the configuration (default: the one that configures sensors).
    #[arg(long)]
    node: Option<String>,
    /// The namespace the filter node runs in, as ROS's `__ns` remap (e.g. /coug1): its relative topics resolve under it.
    #[arg(long = "ns", value_name = "NAMESPACE")]
    namespace: Option<String>,
    /// A roslaunch argument, as on roslaunch's command line (repeatable).
    #[arg(long = "launch-arg", value_name = "NAME:=VALUE", value_parser = parse_launch_arg)]
    launch_args: Vec<(String, String)>,
}

fn parse_launch_arg(text: &str) -> Result<(String, String), String> {
    match text.split_once(":=") {
        Some((name, value)) if !name.trim().is_empty() => Ok((name.trim().to_string(), value.to_string())),
        _ => Err(format!("`{text}`: expected NAME:=VALUE, as on roslaunch's command line")),
    }
}

impl FilterNodeArgs {
    /// `node` with what the command line gives put over it.
    pub fn over(&self, mut node: FilterNode) -> FilterNode {
        node.name = self.node.clone().or(node.name);
        node.namespace = self.namespace.clone().or(node.namespace);
        node.launch_args.extend(self.launch_args.iter().cloned());
        node
    }
}

/// The profile a replaying command (`pose`, `process`) runs with, as its
/// command line gives it.
#[derive(clap::Args, Debug)]
pub struct ProfileArgs {
    /// Experiment profile (TOML, or JSON by extension); default: the lab's.
    #[arg(long)]
    profile: Option<PathBuf>,
    #[command(flatten)]
    cameras: CameraFiles,
    #[command(flatten)]
    node: FilterNodeArgs,
}

impl ProfileArgs {
    /// The profile: [`read_profile`] of these arguments.
    pub fn read(&self) -> Result<Profile> {
        read_profile(self.profile.as_deref(), &self.cameras, &self.node)
    }
}

/// Reads a profile file (TOML, or JSON by extension; the lab's defaults
/// without one), merges the calibration files into it and starts its filter
/// node as the command line says.
fn read_profile(path: Option<&Path>, cameras: &CameraFiles, node: &FilterNodeArgs) -> Result<Profile> {
    let mut profile = match path {
        None => Profile::default(),
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read `{}`", path.display()))?;
            let profile = if path.extension().is_some_and(|e| e == "json") {
                Profile::from_json(&text)
            } else {
                Profile::from_toml(&text)
            };
            profile.with_context(|| format!("`{}`", path.display()))?
        }
    };
    for (file, kind) in
        [(&cameras.overhead_camera, ProfileImport::OverheadCamera), (&cameras.rov_camera, ProfileImport::RovCamera)]
    {
        if let Some(file) = file {
            let text = std::fs::read_to_string(file).with_context(|| format!("cannot read `{}`", file.display()))?;
            profile = profile.with_import(kind, &text).with_context(|| format!("`{}`", file.display()))?;
        }
    }
    profile.ekf_node = node.over(std::mem::take(&mut profile.ekf_node));
    Ok(profile)
}

/// Check points: CSV lines `stamp_secs,x,y[,z]` (rovmap-core's one parser).
fn read_checkpoints(path: &Path) -> Result<Vec<Checkpoint>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read `{}`", path.display()))?;
    parse_checkpoints(&text).with_context(|| format!("`{}`", path.display()))
}

/// Prints the IMU yaw offset applied and the recording's estimate.
pub fn print_yaw_offset(y: &YawOffsetReport) {
    println!(
        "IMU yaw offset: {:.2}° applied ({}){}",
        y.applied_deg,
        match y.source {
            YawOffsetSource::Profile => "the profile's",
            YawOffsetSource::Estimated => "estimated from the recording",
            YawOffsetSource::Undetermined => "unset, and the recording does not determine it",
        },
        y.estimate.map_or(String::new(), |e| format!(
            "; the recording says {:.2}° ± {:.2}° ({} windows, accelerometer scale {:.3})",
            e.offset_deg, e.std_deg, e.windows, e.scale
        ))
    );
}

/// Writes the ground truth as TUM at `tum` (beside the estimate's TUM, for
/// `evo_ape`) and prints both trajectories' evo-style error.
pub fn write_truth_and_print_evo_ape(
    tum: &Path,
    estimate_tum: &Path,
    truth: &[rovmap_core::evaluation::PoseSample],
    ape: &rovmap_core::pipeline::report::PoseApeEvo,
) -> Result<()> {
    std::fs::write(tum, rovmap_core::pipeline::export::ground_truth_tum(truth))
        .with_context(|| format!("cannot write `{}`", tum.display()))?;
    for (label, ape) in [("filtered", Some(ape.filtered)), ("smoothed", ape.smoothed)] {
        let Some(a) = ape else { continue };
        println!(
            "pose APE as evo_ape computes it, {label} ({} pairs, nearest stamp within 10 ms, no alignment): RMSE {:.5} m, mean {:.5} m, max {:.5} m",
            a.pairs, a.rmse_m, a.mean_m, a.max_m
        );
    }
    println!("  reproduce: evo_ape tum {} {}", tum.display(), estimate_tum.display());
    Ok(())
}

/// Runs the command: the session's replay without a detector, its overhead
/// frames decoded and segmented ahead of the filter on `threads` threads.
pub fn pose(
    path: &Path,
    profile: Profile,
    truth: Option<&Path>,
    output: Option<PathBuf>,
    threads: Option<usize>,
) -> Result<()> {
    let mut session = open_session(path)?;
    session.set_profile(profile).with_context(|| format!("`{}`", path.display()))?;
    frames_ahead(path, &mut session, threads)?;
    let bar = progress_bar("replaying", 1);
    session
        .process(&mut |done, total| {
            bar.set_length(total.max(1));
            bar.set_position(done);
        })
        .with_context(|| format!("`{}`", path.display()))?;
    bar.finish_and_clear();
    let replay = session.replay()?;
    for w in &replay.warnings {
        eprintln!("rovmap: warning: {w}");
    }
    let Some(last) = replay.trajectory.last() else {
        bail!("the filter produced no output for `{}`", path.display());
    };
    // The smoothed trajectory beside the filtered one: OUT_smoothed.tum/.csv.
    let smoothed_output = output.as_ref().map(|o| {
        let name = o.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        o.with_file_name(format!("{name}_smoothed"))
    });
    let (tum_path, csv_path) = write_trajectory(path, output, "pose", &replay.trajectory)?;
    let (smoothed_tum, _) = write_trajectory(path, smoothed_output, "pose_smoothed", &replay.smoothed)?;
    let c = &replay.counts;
    println!(
        "final pose at {:.3} s: x {:.4} m, y {:.4} m, z {:.4} m, yaw {:.4} rad",
        last.stamp_secs, last.state[X], last.state[Y], last.state[Z], last.state[YAW]
    );
    println!("overhead: {} frames, patch found {} lost {}, {} with reflections; fixes used {}, rejected as jumps {}, unusable {}",
        c.overhead_frames, c.patch_found, c.patch_lost, c.frames_with_reflections, c.fixes_used, c.fixes_rejected_jump, c.fixes_unusable);
    println!(
        "depth: {} used, {} rejected, longest gap {:.1} s{}; IMU: {} samples",
        c.depth_used,
        c.depth_rejected,
        c.depth_longest_gap_ms as f64 / 1e3,
        if c.depth_other_messages > 0 {
            format!(", {} other messages on its topic skipped", c.depth_other_messages)
        } else {
            String::new()
        },
        c.imu_samples
    );
    for report in &replay.sensors {
        let parts: Vec<String> = report
            .parts
            .iter()
            .map(|(p, n)| format!("{} used {} rejected {}", p.label(), n.used, n.rejected()))
            .collect();
        println!("  {} ({}): {}", report.name, report.topic, parts.join("; "));
    }
    print_yaw_offset(&replay.yaw_offset);
    let figures = PoseFigures::of(replay);
    for (label, rmse) in [("", figures.pose_rmse), (", smoothed", figures.smoothed_pose_rmse)] {
        if let Some(r) = rmse {
            println!(
                "pose RMSE vs ground truth{label} ({} samples): x {:.4} m, y {:.4} m, z {:.4} m, yaw {:.4} rad (max horizontal error {:.4} m)",
                r.samples, r.x_m, r.y_m, r.z_m, r.yaw_rad, r.max_horizontal_m
            );
        }
    }
    let truth_tum = (!replay.ground_truth.is_empty()).then(|| {
        let stem = tum_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        tum_path.with_file_name(format!("{stem}_truth.tum"))
    });
    if let (Some(truth_tum), Some(ape)) = (&truth_tum, &figures.pose_ape_evo) {
        write_truth_and_print_evo_ape(truth_tum, &tum_path, &replay.ground_truth, ape)?;
    }
    if let Some(truth) = truth {
        let points = read_checkpoints(truth)?;
        let r = session.checkpoint_rmse(&points)?;
        for [t, x, y, dx, dy] in &r.errors {
            println!("  check point at {t:.3} s: truth ({:.3}, {:.3}), estimate ({x:.3}, {y:.3})", x - dx, y - dy);
        }
        if r.outside > 0 {
            eprintln!("rovmap: warning: {} check point(s) outside the trajectory", r.outside);
        }
        if r.points > 0 {
            println!("check-point RMSE ({} points): x {:.4} m, y {:.4} m", r.points, r.x_m, r.y_m);
        }
    }
    println!(
        "wrote {} and {} (filtered), {} (smoothed)",
        tum_path.display(),
        csv_path.display(),
        smoothed_tum.display()
    );
    Ok(())
}
