//! A recording split across files: `ros2 bag record` writes a folder of
//! `NAME_0.mcap`, `NAME_1.mcap`, ... (and `metadata.yaml`), each file a
//! complete MCAP with its own channel ids. The adapter serves the files as one
//! byte range, one after the other ([`PartSpan`]); each is opened on its own
//! and the parts are merged into one [`Recording`]: channels unified by topic
//! and schema under new ids, every chunk's messages renumbered to them as the
//! chunk is read, so one reader yields the whole recording in log-time order.

use std::collections::BTreeMap;
use std::sync::Arc;

use mcap::records::op;

use super::{Access, ByteSource, ChannelInfo, Recording, RecordingError, ScanReport, SourceError};

/// Where one file of a split recording lies in the adapter's byte range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PartSpan {
    /// First byte.
    pub offset: u64,
    /// Length, bytes.
    pub len: u64,
}

impl PartSpan {
    /// Consecutive spans of files of these sizes, in order.
    pub fn consecutive(sizes: &[u64]) -> Vec<PartSpan> {
        let mut offset = 0;
        sizes
            .iter()
            .map(|&len| {
                let span = PartSpan { offset, len };
                offset += len;
                span
            })
            .collect()
    }
}

/// One part's bytes as a source of their own.
struct PartSource<'a> {
    inner: &'a mut dyn ByteSource,
    span: PartSpan,
}

impl ByteSource for PartSource<'_> {
    fn size(&self) -> u64 {
        self.span.len
    }

    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        if offset.checked_add(buf.len() as u64).is_none_or(|end| end > self.span.len) {
            return Err(SourceError {
                offset,
                len: buf.len() as u64,
                reason: format!("past the end of the {}-byte part", self.span.len),
            });
        }
        self.inner.read_exact_at(self.span.offset + offset, buf)
    }
}

/// Local channel id -> the merged recording's, per part.
pub(crate) type ChannelMap = Arc<[(u16, u16)]>;

/// Renumbers the channel id of every message record in `records` (a chunk's
/// inflated records, or a run of unchunked ones).
pub(crate) fn renumber_channels(records: &mut [u8], map: &[(u16, u16)]) -> Result<(), String> {
    let mut at = 0usize;
    while at < records.len() {
        let header = records.get(at..at + 9).ok_or_else(|| format!("record header cut short at byte {at}"))?;
        let len = u64::from_le_bytes(header[1..9].try_into().map_err(|_| "record header".to_string())?);
        let body = at + 9;
        let end = usize::try_from(len).ok().and_then(|l| body.checked_add(l)).filter(|&e| e <= records.len());
        let end = end.ok_or_else(|| format!("record at byte {at} claims {len} bytes"))?;
        if header[0] == op::MESSAGE && end - body >= 2 {
            let local = u16::from_le_bytes([records[body], records[body + 1]]);
            if let Some(&(_, global)) = map.iter().find(|(l, _)| *l == local) {
                records[body..body + 2].copy_from_slice(&global.to_le_bytes());
            }
        }
        at = end;
    }
    Ok(())
}

impl Recording {
    /// Opens a recording split across files, served one after the other in
    /// `source` at `parts` (in recording order). One part at the start of
    /// the source is [`Recording::open`]. A part that cannot be opened is an
    /// error naming it (1-based).
    pub fn open_parts(
        source: &mut dyn ByteSource,
        parts: &[PartSpan],
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Recording, RecordingError> {
        if let [only] = parts {
            if only.offset == 0 && only.len == source.size() {
                return Recording::open(source, progress);
            }
        }
        if parts.is_empty() {
            return Err(RecordingError::Empty { reason: "no file was given".into() });
        }
        let total: u64 = parts.iter().map(|p| p.len).sum();
        let mut opened = Vec::new();
        for (index, &span) in parts.iter().enumerate() {
            let done: u64 = parts[..index].iter().map(|p| p.len).sum();
            let mut part = PartSource { inner: &mut *source, span };
            let recording = Recording::open(&mut part, &mut |d, _| progress(done + d, total))
                .map_err(|e| RecordingError::Part { part: index + 1, of: parts.len(), error: Box::new(e) })?;
            opened.push((span, recording));
        }
        progress(total, total);
        if let Some((i, (_, odd))) = opened.iter().enumerate().find(|(_, (_, r))| r.container != opened[0].1.container)
        {
            return Err(RecordingError::Part {
                part: i + 1,
                of: parts.len(),
                error: Box::new(RecordingError::Mismatched {
                    reason: format!(
                        "it is a {}, part 1 a {}: the files of one recording must be of one kind",
                        odd.container.name(),
                        opened[0].1.container.name()
                    ),
                }),
            });
        }
        Ok(merge(opened))
    }
}

/// Same channel in two files: same topic, schema and encodings.
type ChannelKey = (String, String, String, String, Arc<[u8]>);

fn merge(parts: Vec<(PartSpan, Recording)>) -> Recording {
    let of = parts.len();
    let container = parts.first().map_or(super::Container::Mcap, |(_, p)| p.container);
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut ids: BTreeMap<ChannelKey, u16> = BTreeMap::new();
    let mut merged = Recording {
        size_bytes: parts.iter().map(|(s, _)| s.len).sum(),
        channels: BTreeMap::new(),
        start_nanos: u64::MAX,
        end_nanos: 0,
        message_count: 0,
        metadata: Vec::new(),
        access: Access::Indexed,
        warnings: Vec::new(),
        max_decoded_message_bytes: crate::decode::MAX_DECODED_MESSAGE_BYTES,
        container,
        chunks: Vec::new(),
    };
    let mut scans: Vec<(usize, ScanReport)> = Vec::new();
    let mut indexed_bytes = 0;
    for (index, (span, part)) in parts.into_iter().enumerate() {
        let mut map = Vec::new();
        for c in part.channels.values() {
            let key = (
                c.topic.clone(),
                c.schema_name.clone(),
                c.schema_encoding.clone(),
                c.message_encoding.clone(),
                c.schema_data.clone(),
            );
            let next = u16::try_from(ids.len() + 1).unwrap_or(u16::MAX);
            let id = *ids.entry(key).or_insert(next);
            let channel = channels.entry(id).or_insert_with(|| ChannelInfo { id, message_count: Some(0), ..c.clone() });
            channel.message_count = channel.message_count.zip(c.message_count).map(|(a, b)| a + b);
            map.push((c.id, id));
        }
        let map: super::parts::ChannelMap = map.into();
        for mut chunk in part.chunks {
            chunk.record_offset += span.offset;
            let offsets = std::mem::take(&mut chunk.summary_index.message_index_offsets);
            chunk.summary_index.message_index_offsets = offsets
                .into_iter()
                .filter_map(|(local, at)| map.iter().find(|(l, _)| *l == local).map(|&(_, global)| (global, at)))
                .collect();
            chunk.channel_map = Some(map.clone());
            merged.chunks.push(chunk);
        }
        if part.message_count > 0 {
            merged.start_nanos = merged.start_nanos.min(part.start_nanos);
            merged.end_nanos = merged.end_nanos.max(part.end_nanos);
        }
        merged.message_count += part.message_count;
        merged.metadata.extend(part.metadata);
        merged.warnings.extend(part.warnings.into_iter().map(|w| format!("part {} of {of}: {w}", index + 1)));
        match part.access {
            Access::Indexed => indexed_bytes += span.len,
            Access::Scanned(report) => scans.push((index + 1, report)),
        }
    }
    if merged.start_nanos == u64::MAX {
        merged.start_nanos = 0;
    }
    if !scans.is_empty() {
        let say = |f: &dyn Fn(&ScanReport) -> Option<String>| {
            let said: Vec<String> =
                scans.iter().filter_map(|(n, r)| f(r).map(|s| format!("part {n} of {of}: {s}"))).collect();
            (!said.is_empty()).then(|| said.join("; "))
        };
        merged.access = Access::Scanned(ScanReport {
            reason: say(&|r| Some(r.reason.clone())).unwrap_or_default(),
            file_bytes: merged.size_bytes,
            recovered_bytes: indexed_bytes + scans.iter().map(|(_, r)| r.recovered_bytes).sum::<u64>(),
            chunks: scans.iter().map(|(_, r)| r.chunks).sum(),
            messages: scans.iter().map(|(_, r)| r.messages).sum(),
            stopped: say(&|r| r.stopped.clone()),
            cut_off: scans.iter().any(|(_, r)| r.cut_off),
        });
    }
    super::number_chunks(&mut merged.chunks);
    merged.channels = channels;
    merged
}
