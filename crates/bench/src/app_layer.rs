//! `rovmap-bench app-layer REC`: what the application layer costs, natively.

use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result};

use rovmap_core::pipeline::profile::Profile;
use rovmap_core::pipeline::session::Session;
use rovmap_core::recording::{ByteSource, MemorySource, SourceError};

use crate::stages::{time_ms, timing};
use crate::{load_detector, open};

/// A source that counts the chunk records read from it.
struct ChunkCounter<S> {
    inner: S,
    chunk_offsets: BTreeSet<u64>,
    chunks_read: u64,
}

impl<S: ByteSource> ByteSource for ChunkCounter<S> {
    fn size(&self) -> u64 {
        self.inner.size()
    }
    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        if self.chunk_offsets.contains(&offset) && buf.len() > 9 {
            self.chunks_read += 1;
        }
        self.inner.read_exact_at(offset, buf)
    }
}

/// Prints one JSON object.
pub fn bench(path: &Path) -> Result<()> {
    let (recording, _) = open(path)?;
    let bytes = std::fs::read(path).with_context(|| format!("cannot read `{}`", path.display()))?;
    let source = ChunkCounter {
        inner: MemorySource(bytes),
        chunk_offsets: recording.chunk_record_offsets().collect(),
        chunks_read: 0,
    };
    let mut session = Session::open(source, &mut |_, _| {})?;
    let profile = Profile::default();

    // A profile change: the set-up resolved again.
    let setup_ms: Vec<f64> = (0..15).map(|_| time_ms(|| session.set_profile(profile.clone()).map(|_| ())).1).collect();
    let setup = session.set_profile(profile)?.clone();

    // Scrubbing: scattered instants on the overhead topic.
    let topic = setup.roles.overhead_image.clone().context("no overhead camera topic")?;
    let span = recording.end_nanos - recording.start_nanos;
    let mut frame_ms = Vec::new();
    for i in 0..40u64 {
        let t = recording.start_nanos + span * ((i * 7919) % 40 * 2 + 1) / 80;
        let (frame, ms) = time_ms(|| session.frame(&topic, t).map(|_| ()));
        frame?;
        frame_ms.push(ms);
    }

    // Playback: 40 consecutive instants 0.1 s apart from the middle.
    let middle = recording.start_nanos + span / 2;
    let mut playback_ms = Vec::new();
    for i in 0..40u64 {
        let (frame, ms) = time_ms(|| session.frame(&topic, middle + i * 100_000_000).map(|_| ()));
        frame?;
        playback_ms.push(ms);
    }

    // The split frame stages: two shares, as the page's two workers make them.
    session.set_detector(Some(Arc::new(load_detector(None, None)?)));
    let before = session.source_mut().chunks_read;
    let mut frames = 0;
    let work = session.pending_frame_work();
    for share in 0..2 {
        let shared = session.frame_share((share, 2), work, &mut |_, _| {})?;
        frames += shared.detections.map_or(0, |d| d.frames.len());
        frames += shared.segmentations.map_or(0, |s| s.frames.len());
    }
    let chunks = session.source_mut().chunks_read - before;
    let report = serde_json::json!({
        "recording": path.display().to_string(),
        "setup_per_profile_change": timing(setup_ms),
        "scrub_frame": timing(frame_ms),
        "playback_frame": timing(playback_ms),
        "split_frame_stages": {
            "frames": frames,
            "chunks_inflated": chunks,
            "chunks_per_frame": chunks as f64 / frames.max(1) as f64,
        },
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
