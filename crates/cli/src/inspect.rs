//! The commands that look at a recording or a file without replaying it:
//! `info`, `cat`, `convert`, `check`.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use rovmap_core::pipeline::{roles::candidate_roles, ChannelDecoders};
use rovmap_core::recording::{Access, MessageFilter};
use rovmap_core::roslaunch::LaunchFile;

use crate::files::read_beside;
use crate::open::*;

pub(crate) fn info(path: &Path, verify: bool) -> Result<()> {
    let (recording, mut source) = open(path)?;
    let mut out = std::io::stdout().lock();
    let access = match &recording.access {
        Access::Indexed => format!("indexed ({})", recording.container.index_name()),
        Access::Scanned(r) => {
            format!("scanned: {}", r.describe())
        }
    };
    writeln!(out, "recording: {} ({})", path.display(), recording.container.name())?;
    writeln!(out, "size:      {:.1} MB, {access}", recording.size_bytes as f64 / 1e6)?;
    writeln!(
        out,
        "duration:  {:.3} s (log time {:.3} .. {:.3} s)",
        recording.duration_secs(),
        recording.start_nanos as f64 * 1e-9,
        recording.end_nanos as f64 * 1e-9
    )?;
    writeln!(out, "messages:  {}", recording.message_count)?;
    writeln!(out)?;
    let width = recording.channels.values().map(|c| c.topic.len()).max().unwrap_or(5).max(5);
    let type_width = recording.channels.values().map(|c| c.schema_name.len()).max().unwrap_or(4).max(4);
    writeln!(
        out,
        "{:width$}  {:type_width$}  {:<14}  {:>8}  {:>8}  could be",
        "topic", "type", "encoding", "count", "rate Hz"
    )?;
    let duration = recording.duration_secs();
    for c in recording.channels.values() {
        let count = c.message_count.map(|n| n.to_string()).unwrap_or_else(|| "?".into());
        let rate = match c.message_count {
            Some(n) if n > 1 && duration > 0.0 => format!("{:.2}", (n - 1) as f64 / duration),
            _ => "-".into(),
        };
        let roles: Vec<&str> = candidate_roles(&c.schema_name).iter().map(|r| r.describe()).collect();
        let roles = if roles.is_empty() { "-".to_string() } else { roles.join(", ") };
        let encoding =
            format!("{}/{}", if c.schema_encoding.is_empty() { "-" } else { &c.schema_encoding }, c.message_encoding);
        writeln!(
            out,
            "{:width$}  {:type_width$}  {encoding:<14}  {count:>8}  {rate:>8}  {roles}",
            c.topic, c.schema_name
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
        let report = recording.verify(&mut source, &mut |done, total| {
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
    let (recording, mut source) = open(path)?;
    let file = std::fs::File::create(output).with_context(|| format!("cannot create `{}`", output.display()))?;
    let bar = progress_bar("converting", recording.message_count);
    let (_, report) = rovmap_core::recording::convert::write_mcap(
        std::io::BufWriter::new(file),
        &recording,
        &mut source,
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
    let (recording, mut source) = open(path)?;
    for topic in &topics {
        if recording.channel_by_topic(topic).is_none() {
            let present: Vec<&str> = recording.channels.values().map(|c| c.topic.as_str()).collect();
            bail!("`{}` has no topic `{topic}` (topics: {})", path.display(), present.join(", "));
        }
    }
    let filter =
        if topics.is_empty() { MessageFilter::default() } else { MessageFilter::topics(topics.iter().cloned()) };
    let mut decoders = ChannelDecoders::new(&recording);
    let mut warnings = Vec::new();
    let mut decoded: BTreeMap<String, u64> = BTreeMap::new();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let limit = limit.unwrap_or(usize::MAX);
    for message in decoders.read(&recording, &mut source, filter, &mut warnings).take(limit) {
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
