//! Opening a recording from the command line: a file, or a `ros2 bag record`
//! folder's files in recording order, as one byte source; a progress bar while
//! it is scanned; its warnings printed.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};

use rovmap_core::pipeline::session::{Session, SessionError};
use rovmap_core::recording::bag::{BagFolder, BagMetadata, BAG_METADATA_FILE};
use rovmap_core::recording::{Access, Recording, RecordingError};

use crate::file_source::FileSource;

/// `--max-message-mib` in bytes, set once by `main` before any recording is
/// opened (a process-wide setting of this binary, read by `open` and
/// `open_session`).
pub(crate) static MAX_DECODED_MESSAGE_BYTES: std::sync::OnceLock<u64> = std::sync::OnceLock::new();

pub(crate) fn max_decoded_message_bytes() -> u64 {
    *MAX_DECODED_MESSAGE_BYTES.get().unwrap_or(&rovmap_core::decode::MAX_DECODED_MESSAGE_BYTES)
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub(crate) fn progress_bar(message: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({eta} left)") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(message.to_string());
    bar
}

/// The files of a recording: the file itself, or a `ros2 bag record`
/// folder's MCAP files in recording order (by its `metadata.yaml` when
/// there), with that metadata.
pub(crate) fn recording_files(path: &Path) -> Result<(Vec<PathBuf>, Option<BagMetadata>)> {
    if !path.is_dir() {
        return Ok((vec![path.to_path_buf()], None));
    }
    let names: Vec<String> = std::fs::read_dir(path)
        .with_context(|| format!("cannot list `{}`", path.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let metadata_yaml = std::fs::read_to_string(path.join(BAG_METADATA_FILE)).ok();
    let folder =
        BagFolder::read(&names, metadata_yaml.as_deref()).map_err(|e| anyhow::anyhow!("`{}`: {e}", path.display()))?;
    Ok((folder.order.into_iter().map(|i| path.join(&names[i])).collect(), folder.metadata))
}

/// The recording's files as one source, and where each lies in it.
pub(crate) fn open_files(path: &Path) -> Result<(FileSource, Vec<PathBuf>, Option<BagMetadata>)> {
    let (files, metadata) = recording_files(path)?;
    let source = FileSource::open_all(&files).with_context(|| format!("cannot open `{}`", path.display()))?;
    Ok((source, files, metadata))
}

/// `bar` following a scan's `(bytes done, bytes total)`.
fn scan_progress(bar: &ProgressBar) -> impl FnMut(u64, u64) + '_ {
    |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    }
}

/// Names the file of a split recording's failing part.
pub(crate) fn part_context(files: &[PathBuf], e: &RecordingError) -> String {
    match e {
        RecordingError::Part { part, .. } => files.get(part - 1).map(|f| format!(" (`{}`)", f.display())),
        _ => None,
    }
    .unwrap_or_default()
}

/// A session over the recording (the page's `Session`, natively).
pub(crate) fn open_session(path: &Path) -> Result<Session<FileSource>> {
    let (source, files, metadata) = open_files(path)?;
    let bar = progress_bar("scanning", source.len());
    let spans = source.spans();
    let mut session = Session::open_parts(source, &spans, &mut scan_progress(&bar)).map_err(|e| {
        let context = match &e {
            SessionError::Recording(r) => part_context(&files, r),
            _ => String::new(),
        };
        anyhow::Error::from(e).context(format!("`{}`{context} is not a readable recording", path.display()))
    })?;
    bar.finish_and_clear();
    if max_decoded_message_bytes() != session.recording().max_decoded_message_bytes {
        session.set_max_decoded_message_bytes(max_decoded_message_bytes());
    }
    if let Some(metadata) = &metadata {
        session.check_bag_metadata(metadata);
    }
    warn_about(path, session.recording());
    Ok(session)
}

/// How the recording was read, when not by its index, and what was wrong
/// with it (a bag folder's `metadata.yaml` disagreeing with its files included).
fn warn_about(path: &Path, recording: &Recording) {
    if let Access::Scanned(report) = &recording.access {
        eprintln!("rovmap: warning: `{}`: {}", path.display(), report.describe());
    }
    for w in &recording.warnings {
        eprintln!("rovmap: warning: `{}`: {w}", path.display());
    }
}
