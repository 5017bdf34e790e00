//! `rovmap ekf`: robot_localization's filter alone over a recording.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use rovmap_core::ekf::config::{EkfConfig, FilterNode};
use rovmap_core::ekf::filter::index::*;
use rovmap_core::roslaunch::LaunchFile;

use crate::files::{read_beside, write_trajectory};
use crate::open::*;

pub(crate) fn ekf(
    config_path: &Path,
    node: &FilterNode,
    transforms: &[PathBuf],
    output: Option<PathBuf>,
    path: &Path,
) -> Result<()> {
    let text =
        std::fs::read_to_string(config_path).with_context(|| format!("cannot read `{}`", config_path.display()))?;
    let shown = config_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut config = EkfConfig::from_text(&text, &shown, node, &mut read_beside(config_path))
        .with_context(|| format!("`{}`", config_path.display()))?;
    for launch_path in transforms {
        let text =
            std::fs::read_to_string(launch_path).with_context(|| format!("cannot read `{}`", launch_path.display()))?;
        let shown = launch_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let launch = LaunchFile::parse(&text, &shown, &[], &mut read_beside(launch_path))
            .with_context(|| format!("`{}`", launch_path.display()))?;
        config.add_launch_transforms(&launch);
    }
    let expected = config.expected_final.clone();
    for name in &config.ignored {
        eprintln!("rovmap: note: `{}`: parameter `{name}` is not used by rovmap", config_path.display());
    }
    println!("filter: robot_localization's {} at {} Hz", config.filter_kind, config.frequency);
    let mut session = open_session(path)?;
    let bar = progress_bar("filtering", 1);
    let replay = session
        .run_ekf_config(config, &mut |done, total| {
            bar.set_length(total.max(1));
            bar.set_position(done);
        })
        .with_context(|| format!("`{}`", path.display()))?;
    bar.finish_and_clear();
    for w in &replay.warnings {
        eprintln!("rovmap: warning: {w}");
    }
    let Some(last) = replay.trajectory.last() else {
        bail!("the filter produced no output: no measurement of `{}` could be fused", path.display());
    };
    let (tum_path, csv_path) = write_trajectory(path, output, "ekf", &replay.trajectory)?;

    let s = &last.state;
    println!("final pose at {:.3} s:", last.stamp_secs);
    println!("  position  x {:.4} m, y {:.4} m, z {:.4} m", s[X], s[Y], s[Z]);
    println!("  attitude  roll {:.4} rad, pitch {:.4} rad, yaw {:.4} rad", s[ROLL], s[PITCH], s[YAW]);
    println!("sensors:");
    for report in &replay.sensors {
        println!(
            "  {} ({}): {} messages{}",
            report.name,
            report.topic,
            report.messages,
            if report.unreadable > 0 { format!(", {} unreadable", report.unreadable) } else { String::new() }
        );
        for (part, counts) in &report.parts {
            println!(
                "    {:<20} used {:>6}  rejected {:>4} (outlier {}, NaN/inf {}, other {})",
                part.label(),
                counts.used,
                counts.rejected(),
                counts.rejected_outlier,
                counts.rejected_non_finite,
                counts.rejected_other
            );
        }
    }
    println!("wrote {} ({} poses) and {}", tum_path.display(), replay.trajectory.len(), csv_path.display());
    if let Some(test) = expected {
        let [x, y, z] = test.position;
        let distance = test.distance([s[X], s[Y], s[Z]]);
        let verdict = if test.passes([s[X], s[Y], s[Z]]) { "passed" } else { "FAILED" };
        println!(
            "test `{}` ({}): final position {distance:.4} m from ({x}, {y}, {z}), tolerance {} m: {verdict}",
            test.test, test.place, test.tolerance
        );
        if !test.passes([s[X], s[Y], s[Z]]) {
            bail!(
                "test `{}`: the final position is {distance:.4} m from the expected one, over {} m",
                test.test,
                test.tolerance
            );
        }
    }
    Ok(())
}
