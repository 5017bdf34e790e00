//! The commands that look at a recording or a file without replaying it:
//! `info`, `cat`, `convert`, `check`.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use rovmap_core::pipeline::view::RecordingSummary;
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::MessageFilter;
use rovmap_core::roslaunch::LaunchFile;

use crate::files::read_beside;
use crate::open::*;

pub(crate) fn info(path: &Path, verify: bool) -> Result<()> {
    let mut session = open_session(path)?;
    let summary = RecordingSummary::of(session.recording());
    let (recording, source) = session.recording_and_source();
    let mut out = std::io::stdout().lock();
    // The access's description: "indexed (...)" or "scanned: why, what was recovered".
    let access = summary.access.description.as_deref().unwrap_or("indexed");
    let access = if summary.access.indexed { access.to_string() } else { format!("scanned: {access}") };
    writeln!(out, "recording: {} ({})", path.display(), summary.container)?;
    writeln!(out, "size:      {:.1} MB, {access}", summary.size_bytes as f64 / 1e6)?;
    writeln!(out, "duration:  {:.3} s (log time {:.3} .. {:.3} s)", summary.duration_secs, summary.start, summary.end)?;
    writeln!(out, "messages:  {}", summary.message_count)?;
    writeln!(out)?;
    let width = summary.channels.iter().map(|c| c.topic.len()).max().unwrap_or(5).max(5);
    let type_width = summary.channels.iter().map(|c| c.type_name.len()).max().unwrap_or(4).max(4);
    writeln!(
        out,
        "{:width$}  {:type_width$}  {:<14}  {:>8}  {:>8}  could be",
        "topic", "type", "encoding", "count", "rate Hz"
    )?;
    for c in &summary.channels {
        let count = c.count.map(|n| n.to_string()).unwrap_or_else(|| "?".into());
        let rate = c.rate_hz.map(|r| format!("{r:.2}")).unwrap_or_else(|| "-".into());
        let roles = if c.roles.is_empty() { "-".to_string() } else { c.roles.join(", ") };
        writeln!(
            out,
            "{:width$}  {:type_width$}  {:<14}  {count:>8}  {rate:>8}  {roles}",
            c.topic, c.type_name, c.encoding
        )?;
    }
    if !recording.metadata.is_empty() {
        writeln!(out)?;
        for m in &recording.metadata {
            writeln!(out, "metadata `{}`: {} keys", m.name, m.entries.len())?;
        }
    }
    if verify {
        drop(out);
        let bar = progress_bar("verifying", recording.size_bytes);
        let report = recording.verify(source, &mut |done, total| {
            bar.set_length(total);
            bar.set_position(done);
        });
        bar.finish_and_clear();
        let mut out = std::io::stdout().lock();
        writeln!(out)?;
        writeln!(
            out,
            "verified:  {} chunks, {:.1} MB: {}",
            report.chunks,
            report.bytes as f64 / 1e6,
            if report.problems.is_empty() {
                "all intact".to_string()
            } else {
                plural(report.problems.len(), "problem")
            }
        )?;
        for problem in &report.problems {
            writeln!(out, "  {problem}")?;
        }
        if !report.problems.is_empty() {
            anyhow::bail!("`{}`: {} found by --verify", path.display(), plural(report.problems.len(), "problem"));
        }
    }
    Ok(())
}

pub(crate) fn convert(path: &Path, output: &Path) -> Result<()> {
    let mut session = open_session(path)?;
    let (recording, source) = session.recording_and_source();
    let file = std::fs::File::create(output).with_context(|| format!("cannot create `{}`", output.display()))?;
    let bar = progress_bar("converting", recording.message_count);
    let (_, report) = rovmap_core::recording::convert::write_mcap(
        std::io::BufWriter::new(file),
        recording,
        source,
        &mut |done, total| {
            bar.set_length(total.max(done));
            bar.set_position(done);
        },
    )
    .with_context(|| format!("writing `{}`", output.display()))?;
    bar.finish_and_clear();
    for skipped in &report.skipped {
        eprintln!("rovmap: warning: `{}`: {skipped}; its messages are not in the output", path.display());
    }
    let profile = if report.profile.is_empty() {
        "no profile: mixed encodings".to_string()
    } else {
        format!("profile {}", report.profile)
    };
    println!(
        "wrote `{}`: {} messages on {} channels from the {} `{}` (MCAP, {profile})",
        output.display(),
        report.messages,
        report.channels,
        recording.container.name(),
        path.display()
    );
    if !report.skipped.is_empty() {
        bail!("{} damaged chunk(s) were left out", report.skipped.len());
    }
    Ok(())
}

pub(crate) fn cat(path: &Path, topics: Vec<String>, limit: Option<usize>) -> Result<()> {
    let mut session = open_session(path)?;
    let (recording, source) = session.recording_and_source();
    for topic in &topics {
        if recording.channel_by_topic(topic).is_none() {
            let present: Vec<&str> = recording.channels.values().map(|c| c.topic.as_str()).collect();
            bail!("`{}` has no topic `{topic}` (topics: {})", path.display(), present.join(", "));
        }
    }
    let filter =
        if topics.is_empty() { MessageFilter::default() } else { MessageFilter::topics(topics.iter().cloned()) };
    let mut decoders = ChannelDecoders::new(recording);
    let mut warnings = Vec::new();
    let mut decoded: BTreeMap<String, u64> = BTreeMap::new();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let limit = limit.unwrap_or(usize::MAX);
    for message in decoders.read(recording, source, filter, &mut warnings).take(limit) {
        *decoded.entry(message.topic.clone()).or_default() += 1;
        let line = serde_json::json!({
            "log_time": message.log_time,
            "publish_time": message.publish_time,
            "topic": message.topic,
            "message": message.value.to_json(),
        });
        if writeln!(out, "{line}").is_err() {
            break; // stdout closed (e.g. piped into `head`)
        }
    }
    drop(out);
    for w in &warnings {
        eprintln!("rovmap: warning: `{}`: {w}", path.display());
    }
    // Nothing decoded of what was asked for, where there was something to
    // decode, is a failure: a script piping `cat` must not read silence as
    // "no messages".
    // A channel's count is unknown (None) when the file has no statistics.
    let may_hold_messages = |topic: &str| recording.channel_by_topic(topic).is_some_and(|c| c.message_count != Some(0));
    let failed: Vec<&str> = if topics.is_empty() {
        let any_stored = recording.message_count > 0 || !warnings.is_empty();
        if decoded.is_empty() && any_stored && limit > 0 {
            vec!["any topic"]
        } else {
            vec![]
        }
    } else if decoded.values().sum::<u64>() as usize >= limit {
        vec![]
    } else {
        topics.iter().map(String::as_str).filter(|t| !decoded.contains_key(*t) && may_hold_messages(t)).collect()
    };
    if !failed.is_empty() {
        bail!(
            "`{}`: no message of {} could be decoded (see the warnings above)",
            path.display(),
            failed
                .iter()
                .map(|t| if *t == "any topic" { t.to_string() } else { format!("`{t}`") })
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}

/// `rovmap check`.
pub(crate) fn check(files: &[PathBuf]) -> Result<()> {
    use rovmap_core::pipeline::check::{check_file, check_launch, Level};
    let mut unusable = Vec::new();
    for path in files {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read `{}`", path.display()))?;
        let report = if LaunchFile::looks_like_launch(&text) {
            let shown = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            check_launch(&text, &shown, &mut read_beside(path))
        } else {
            check_file(&text)
        };
        println!("{}: {} ({})", path.display(), report.kind, if report.usable { "usable" } else { "NOT usable" });
        for l in &report.lines {
            let tag = match l.level {
                Level::Uses => "uses",
                Level::Ignored => "ignored",
                Level::Departure => "DEPARTS",
                Level::Warning => "warning",
                Level::Error => "ERROR",
            };
            println!("  {tag:<8} {}", l.text);
        }
        if !report.usable {
            unusable.push(path.display().to_string());
        }
    }
    if !unusable.is_empty() {
        bail!("not usable: {}", unusable.join(", "));
    }
    Ok(())
}

/// `1 problem`, `2 problems`.
pub(crate) fn plural(count: usize, noun: &str) -> String {
    if count == 1 {
        format!("1 {noun}")
    } else {
        format!("{count} {noun}s")
    }
}
