//! The files the commands read and write beside a recording: the files a
//! launch file names, and the trajectory (TUM and CSV) every replaying
//! command writes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use rovmap_core::ekf::node::FilteredState;
use rovmap_core::pipeline::export;

/// Writes `PREFIX.tum` and `PREFIX.csv`; the prefix defaults to the
/// recording's path with `_SUFFIX` appended to its stem.
pub(crate) fn write_trajectory(
    recording: &Path,
    output: Option<PathBuf>,
    suffix: &str,
    trajectory: &[FilteredState],
) -> Result<(PathBuf, PathBuf)> {
    let prefix = output.unwrap_or_else(|| {
        let stem =
            recording.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "recording".into());
        recording.with_file_name(format!("{stem}_{suffix}"))
    });
    let (tum, csv) = (prefix.with_extension("tum"), prefix.with_extension("csv"));
    std::fs::write(&tum, export::tum(trajectory)).with_context(|| format!("cannot write `{}`", tum.display()))?;
    std::fs::write(&csv, export::csv(trajectory)).with_context(|| format!("cannot write `{}`", csv.display()))?;
    Ok((tum, csv))
}

/// Reads the files a launch file names (includes, rosparam files): by
/// absolute path, else beside the launch file.
pub(crate) fn read_beside(launch: &Path) -> impl FnMut(&str) -> Option<String> {
    let dir = launch.parent().map(Path::to_path_buf).unwrap_or_default();
    move |name: &str| {
        let path = Path::new(name);
        let path = if path.is_absolute() { path.to_path_buf() } else { dir.join(path) };
        std::fs::read_to_string(path).ok()
    }
}
