//! The fallback for recordings without a usable summary: one pass over the data
//! section, record by record, that rebuilds the chunk table and stops cleanly at
//! the first record it cannot read (a truncated or corrupted tail).

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use mcap::records::{op, ChunkIndex, Record};

use super::chunk::{decompress_chunk, records, Inflated};
use super::validate::parse_checked;
use super::{
    number_chunks, time_span, Access, ByteSource, ChannelInfo, ChunkLocation, MetadataRecord, Recording,
    RecordingError, ScanReport, MCAP_MAGIC,
};

/// Schemas and channels seen so far, and per-channel counts.
#[derive(Default)]
struct Catalog {
    schemas: HashMap<u16, (String, String, Arc<[u8]>)>,
    channels: BTreeMap<u16, ChannelInfo>,
    metadata: Vec<MetadataRecord>,
}

impl Catalog {
    /// Takes note of a schema, channel or metadata record; returns the message
    /// header for message records.
    fn note(&mut self, record: Record<'_>) -> Option<mcap::records::MessageHeader> {
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(header.id, (header.name, header.encoding, Arc::from(&data[..])));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding, schema_data) = self
                    .schemas
                    .get(&c.schema_id)
                    .cloned()
                    .unwrap_or_else(|| (String::new(), String::new(), Arc::from(&[][..])));
                self.channels.entry(c.id).or_insert(ChannelInfo {
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema_name,
                    schema_encoding,
                    schema_data,
                    metadata: c.metadata,
                    message_count: Some(0),
                });
            }
            Record::Metadata(m) => {
                self.metadata.push(MetadataRecord { name: m.name, entries: m.metadata });
            }
            Record::Message { header, .. } => {
                if let Some(c) = self.channels.get_mut(&header.channel_id) {
                    *c.message_count.get_or_insert(0) += 1;
                }
                return Some(header);
            }
            _ => {}
        }
        None
    }
}

/// Time span and channels of the messages in one chunk or run.
#[derive(Default)]
struct Span {
    start: u64,
    end: u64,
    messages: u64,
    channels: BTreeMap<u16, u64>,
}

impl Span {
    fn add(&mut self, header: &mcap::records::MessageHeader) {
        if self.messages == 0 || header.log_time < self.start {
            self.start = header.log_time;
        }
        self.end = self.end.max(header.log_time);
        self.messages += 1;
        self.channels.insert(header.channel_id, 0);
    }

    fn location(self, record_offset: u64, record_len: u64, is_chunk: bool, inflated: u64) -> ChunkLocation {
        ChunkLocation {
            record_offset,
            record_len,
            is_chunk,
            summary_index: ChunkIndex {
                message_start_time: self.start,
                message_end_time: self.end,
                chunk_start_offset: 0,
                chunk_length: record_len,
                message_index_offsets: self.channels,
                message_index_length: 0,
                compression: String::new(),
                compressed_size: inflated,
                uncompressed_size: inflated,
            },
            channel_map: None,
            bag_connections: None,
        }
    }
}

/// A run of unchunked records being collected.
struct Run {
    offset: u64,
    len: u64,
    span: Span,
}

pub(super) fn scan(
    source: &mut dyn ByteSource,
    reason: String,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Recording, RecordingError> {
    let size = source.size();
    let mut catalog = Catalog::default();
    let mut chunks = Vec::new();
    let mut warnings = Vec::new();
    let mut run: Option<Run> = None;
    let mut messages = 0u64;
    let mut pos = MCAP_MAGIC.len() as u64;
    let mut stopped = None;
    let mut last_progress = 0u64;

    let close_run = |run: &mut Option<Run>, chunks: &mut Vec<ChunkLocation>| {
        if let Some(r) = run.take() {
            if r.span.messages > 0 {
                chunks.push(r.span.location(r.offset, r.len, false, r.len));
            }
        }
    };

    while pos < size {
        if pos - last_progress > (8 << 20) {
            progress(pos, size);
            last_progress = pos;
        }
        let header = match source.read_vec_at(pos, 9) {
            Ok(h) => h,
            Err(_) => {
                stopped = Some(format!("file ends inside a record header at byte {pos}"));
                break;
            }
        };
        let opcode = header[0];
        let len = u64::from_le_bytes(header[1..9].try_into().unwrap_or_default());
        let body_end = pos.checked_add(9).and_then(|p| p.checked_add(len));
        if body_end.is_none_or(|end| end > size) {
            stopped = Some(format!(
                "record (opcode {opcode:#04x}) at byte {pos} claims {len} bytes, the file has {} left",
                size - pos - 9
            ));
            break;
        }
        let body = match source.read_vec_at(pos + 9, len as usize) {
            Ok(b) => b,
            Err(e) => {
                stopped = Some(e.to_string());
                break;
            }
        };
        if opcode == op::DATA_END || opcode == op::FOOTER {
            break;
        }
        let record_len = 9 + len;
        let record = match parse_checked(opcode, &body) {
            Ok(r) => r,
            // The framing (opcode + length) is intact, so the next record is
            // found: skip this one, as `mcap recover` does. The current run
            // ends before it, so that no later read meets it again.
            Err(e) => {
                close_run(&mut run, &mut chunks);
                warnings.push(format!("record (opcode {opcode:#04x}) at byte {pos} skipped: {e}"));
                pos += record_len;
                continue;
            }
        };
        match record {
            Record::Chunk { header, data } => {
                close_run(&mut run, &mut chunks);
                match decompress_chunk(&header.compression, &data, header.uncompressed_size, header.uncompressed_crc) {
                    Ok(Inflated { records: inflated, damage }) => {
                        if let Some(damage) = damage {
                            warnings.push(format!("chunk at byte {pos}: {damage}"));
                        }
                        let mut span = Span::default();
                        let mut at = 0usize;
                        for item in records(&inflated) {
                            let (op, body) = match item {
                                Ok(record) => record,
                                Err(e) => {
                                    warnings.push(format!("chunk at byte {pos}: {e}; rest of chunk skipped"));
                                    break;
                                }
                            };
                            // Framing intact: a record that does not parse is
                            // skipped and the chunk's later records kept.
                            match parse_checked(op, body) {
                                Ok(r) => {
                                    if let Some(h) = catalog.note(r) {
                                        span.add(&h);
                                    }
                                }
                                Err(e) => warnings.push(format!(
                                    "chunk at byte {pos}: record (opcode {op:#04x}) at byte {at} of the chunk skipped: {e}"
                                )),
                            }
                            at += 9 + body.len();
                        }
                        messages += span.messages;
                        if span.messages > 0 {
                            chunks.push(span.location(pos, record_len, true, inflated.len() as u64));
                        }
                    }
                    Err(e) => warnings.push(format!("chunk at byte {pos} skipped: {e}")),
                }
            }
            other => {
                let is_message = matches!(other, Record::Message { .. });
                let header = catalog.note(other);
                let r = run.get_or_insert(Run { offset: pos, len: 0, span: Span::default() });
                r.len = pos + record_len - r.offset;
                if let Some(h) = header {
                    r.span.add(&h);
                    messages += 1;
                } else if !is_message && r.span.messages == 0 {
                    // Leading non-message records need not be re-read later.
                    run = None;
                }
            }
        }
        pos += record_len;
    }
    close_run(&mut run, &mut chunks);
    progress(pos.min(size), size);
    if catalog.channels.is_empty() && chunks.is_empty() {
        return Err(RecordingError::Empty {
            reason: stopped.unwrap_or_else(|| format!("{reason}, and the data section holds no channels")),
        });
    }
    number_chunks(&mut chunks);
    let (start, end) = time_span(&chunks);
    let report = ScanReport {
        reason,
        file_bytes: size,
        recovered_bytes: pos.min(size),
        chunks: chunks.iter().filter(|c| c.is_chunk).count(),
        messages,
        stopped,
        cut_off: !matches!(source.read_vec_at(size.saturating_sub(8), 8), Ok(tail) if tail == MCAP_MAGIC),
    };
    Ok(Recording {
        size_bytes: size,
        channels: catalog.channels,
        start_nanos: start,
        end_nanos: end,
        message_count: messages,
        metadata: catalog.metadata,
        access: Access::Scanned(report),
        warnings,
        max_decoded_message_bytes: crate::decode::MAX_DECODED_MESSAGE_BYTES,
        container: super::Container::Mcap,
        chunks,
    })
}
