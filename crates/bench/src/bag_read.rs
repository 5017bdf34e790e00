//! `rovmap-bench bag-read BAG... [--runs N]`: the native side of the harness's
//! ROS 1 bag rows (`bench/run.mjs`; its peer is `rosbags` in `bench/peers.py`).
//!
//! One "full read" is what a user of a reader does from a closed file: open
//! the bag (rovmap: the bag header and the index at its end) and read every
//! message in log-time order (`Recording::read_all`: each chunk read in one
//! range and inflated, its message records parsed, every message's bytes
//! copied out; nothing deserialised). The peer does the same work with
//! `rosbags.rosbag1.Reader` (`messages()` yields each message's raw bytes).
//!
//! `--breakdown` adds where the time goes, from outside the core: the chunk
//! spans read alone (positioned reads, as `read_all` does them), open alone.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rovmap_core::recording::ByteSource;

use crate::open;
use crate::stages::{time_ms, timing};

/// Prints one JSON object: `{"bags": [...]}`, one entry per bag.
pub fn bench(bags: &[PathBuf], runs: usize, breakdown: bool) -> Result<()> {
    let mut out = Vec::new();
    for bag in bags {
        out.push(bench_one(bag, runs, breakdown)?);
    }
    println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "bags": out }))?);
    Ok(())
}

fn bench_one(path: &Path, runs: usize, breakdown: bool) -> Result<serde_json::Value> {
    let bytes = std::fs::metadata(path).with_context(|| format!("`{}`", path.display()))?.len();
    let full_read = || -> Result<(u64, u64, f64, f64)> {
        let (opened, open_ms) = time_ms(|| open(path));
        let (recording, mut source) = opened?;
        anyhow::ensure!(
            recording.container == rovmap_core::recording::Container::Ros1Bag,
            "`{}` is not a ROS 1 bag",
            path.display()
        );
        let (read, read_ms) = time_ms(|| recording.read_all(&mut source));
        let (messages, payload) = read.with_context(|| format!("reading `{}`", path.display()))?;
        Ok((messages, payload, open_ms, read_ms))
    };
    let (messages, payload, _, _) = full_read()?; // warm-up: the file in the page cache, as the peer's
    let (mut open_ms, mut read_ms, mut total_ms) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..runs {
        let (m, p, open, read) = full_read()?;
        anyhow::ensure!((m, p) == (messages, payload), "two reads of `{}` disagree", path.display());
        open_ms.push(open);
        read_ms.push(read);
        total_ms.push(open + read);
    }
    let (recording, _) = open(path)?;
    let mut report = serde_json::json!({
        "bag": path.display().to_string(),
        "bytes": bytes,
        "messages": messages,
        "payload_bytes": payload,
        "indexed_messages": recording.message_count,
        "chunks": recording.chunk_record_offsets().count(),
        "full_read": timing(total_ms),
        "open": timing(open_ms),
        "read_all": timing(read_ms),
    });
    if breakdown {
        report["breakdown"] = breakdown_of(path, runs)?;
    }
    Ok(report)
}

/// The chunk spans read alone (the file's share of a full read): from each
/// chunk record's offset to the next one's, as the bag reader reads them.
fn breakdown_of(path: &Path, runs: usize) -> Result<serde_json::Value> {
    let (recording, mut source) = open(path)?;
    let mut offsets: Vec<u64> = recording.chunk_record_offsets().collect();
    offsets.sort_unstable();
    let ends: Vec<u64> = offsets.iter().skip(1).copied().chain([source.size()]).collect();
    let mut read_ms = Vec::new();
    let mut copy_ms = Vec::new();
    for _ in 0..runs {
        let (spans, ms) = time_ms(|| -> Result<Vec<Vec<u8>>> {
            offsets.iter().zip(&ends).map(|(&at, &end)| Ok(source.read_vec_at(at, (end - at) as usize)?)).collect()
        });
        let spans = spans?;
        read_ms.push(ms);
        // One more copy of every byte, the unit of what read_all does per message several times.
        let ((), ms) = time_ms(|| {
            let copies: Vec<Vec<u8>> = spans.iter().map(|s| s.to_vec()).collect();
            std::hint::black_box(copies);
        });
        copy_ms.push(ms);
    }
    Ok(serde_json::json!({
        "chunk_spans_read": timing(read_ms),
        "one_copy_of_the_chunk_bytes": timing(copy_ms),
    }))
}
