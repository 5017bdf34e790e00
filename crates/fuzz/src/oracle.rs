//! The message-count oracle: every mutated recording is also read with the
//! `mcap` crate's own linear reader, and rovmap must recover at least as many
//! messages as it yields, or the input is a finding ("silent loss").
//!
//! The reference ([`linear_count`]) is the crate's sans-IO
//! [`LinearReader`](mcap::sans_io::LinearReader) — what
//! [`mcap::MessageStream`] runs on — with the rules of `MessageStream`: it
//! stops at its first error, and counts a message only if its channel was
//! defined before it (schemas and channels checked for conflicts the way the
//! crate's channel accumulator does). To compare like with like:
//!
//! * **Chunk CRCs are checked before a chunk's records are yielded**
//!   (`prevalidate_chunk_crcs`). `MessageStream` yields a damaged chunk's
//!   records and fails at its end; rovmap refuses the whole chunk, which is
//!   what a checksum is for. So the reference stops *before* such a chunk.
//! * **It stops at the first top-level Data End record**: what follows is the
//!   summary section, where the spec allows no messages; rovmap reads none there.
//! * **A chunk declaring more than 1 GiB uncompressed stops it**: rovmap refuses
//!   such chunks as implausible (`recording/chunk.rs`), and so must every reader
//!   that bounds its memory.
//! * Record fields are parsed here with their lengths checked against the
//!   record (the crate's parser would allocate what a corrupt length says).
//!
//! One class is excluded from the comparison ([`judge`]): a recording rovmap
//! opened **from its summary** whose chunk indexes do not cover every chunk the
//! data section holds messages in, or whose data section has messages outside
//! chunks. An indexed reader trusts the summary (that is what makes it
//! indexed; the summary CRC, when the writer computed one, is checked and a
//! bad one makes rovmap scan instead); without a summary CRC a summary that
//! lists fewer chunks is indistinguishable from a complete one short of
//! scanning the file, which the indexed path exists to avoid.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::structure::ChunkHeader;

/// rovmap refuses chunks declaring more uncompressed bytes than this (`recording/chunk.rs`).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// What the reference reader recovered.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Linear {
    /// Messages with a known channel, up to the first error.
    pub messages: u64,
    /// Of those, messages outside chunks.
    pub unchunked_messages: u64,
    /// Offsets of the chunk records the messages came from.
    pub chunk_offsets: BTreeSet<u64>,
    /// Why it stopped, if not at the end of the data section.
    pub stopped: Option<String>,
    /// Messages from chunks in a known core gap (see [`judge`]), by gap.
    pub in_known_gaps: BTreeMap<&'static str, u64>,
}

/// Known gaps: classes of chunk rovmap refuses whole while the crate's
/// reader yields their records. They are reported to the core, not findings
/// unless the oracle is strict ([`crate::target::Target::strict_oracle`]).
pub mod gap {
    /// The chunk's records end in one that does not frame or parse (cut
    /// short, or a length past the chunk): the crate yields the complete
    /// records before it. rovmap now reads them too (the tail becomes
    /// padding, `recording/chunk.rs`), so a loss here is rare: it comes with
    /// another gap in the same chunk (`--strict-oracle` shows them).
    pub const BROKEN_TAIL: &str = "chunk records ending in a broken record";
    /// The chunk's compressed stream fails part-way (no CRC to refuse it
    /// first): the crate yields the records inflated before the damage, and
    /// so does rovmap (`recording/chunk.rs`, `Inflated::damage`) unless the
    /// declared size is implausible for the compressed bytes.
    pub const DAMAGED_STREAM: &str = "chunk whose compressed stream fails part-way";
    /// An uncompressed chunk whose header's uncompressed size differs from
    /// its records' length: the crate reads every record, rovmap those
    /// within the declared size ("inflates to N bytes, header says M").
    pub const SIZE_MISMATCH: &str = "uncompressed chunk whose declared size differs from its records";
}

/// What rovmap recovered: [`Recording::open`](rovmap_core::recording::Recording::open)
/// then every message read (errors skipped).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Recovered {
    /// Messages read.
    pub messages: u64,
    /// Whether the recording was opened from its summary.
    pub indexed: bool,
    /// The chunk record offsets rovmap reads messages from.
    pub chunk_offsets: BTreeSet<u64>,
    /// Errors the read yielded (and went on after).
    pub read_errors: u64,
}

/// The oracle's verdict on one input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// rovmap recovered at least as many messages.
    Kept,
    /// The input is in the excluded class (see the module documentation).
    Excluded(String),
    /// rovmap recovered fewer, all of them explained by a known gap ([`gap`]).
    Known(String),
    /// rovmap recovered fewer: a finding.
    Loss(String),
}

/// Compares what rovmap recovered with the reference.
pub fn judge(rovmap: &Recovered, reference: &Linear) -> Verdict {
    if rovmap.messages >= reference.messages {
        return Verdict::Kept;
    }
    if rovmap.indexed {
        let missing: Vec<u64> = reference.chunk_offsets.difference(&rovmap.chunk_offsets).copied().collect();
        if !missing.is_empty() || reference.unchunked_messages > 0 {
            return Verdict::Excluded(format!(
                "the summary indexes {} of the chunks holding messages ({} not indexed), {} messages outside chunks",
                reference.chunk_offsets.len() - missing.len(),
                missing.len(),
                reference.unchunked_messages
            ));
        }
    }
    let explained: u64 = reference.in_known_gaps.values().sum();
    let what = format!(
        "rovmap recovered {} messages ({}, {} read errors), the mcap crate's linear reader {}{}",
        rovmap.messages,
        if rovmap.indexed { "indexed" } else { "scanned" },
        rovmap.read_errors,
        reference.messages,
        reference.stopped.as_ref().map(|s| format!(" (then stopped: {s})")).unwrap_or_default()
    );
    if rovmap.messages + explained >= reference.messages {
        let gaps: Vec<String> = reference.in_known_gaps.iter().map(|(g, n)| format!("{n} in a {g}")).collect();
        return Verdict::Known(format!("{what}; known gap: {}", gaps.join(", ")));
    }
    Verdict::Loss(what)
}

/// Length-checked field reader over a record body.
struct Fields<'a>(&'a [u8]);

impl<'a> Fields<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if n > self.0.len() {
            return None;
        }
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        Some(head)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn bytes(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn string(&mut self) -> Option<&'a str> {
        std::str::from_utf8(self.bytes()?).ok()
    }
    fn map(&mut self) -> Option<BTreeMap<&'a str, &'a str>> {
        let mut inner = Fields(self.bytes()?);
        let mut out = BTreeMap::new();
        while !inner.0.is_empty() {
            let k = inner.string()?;
            let v = inner.string()?;
            out.insert(k, v);
        }
        Some(out)
    }
}

type ChannelKey = (String, u16, String, BTreeMap<String, String>);

/// Schemas and channels seen, as the crate's channel accumulator keeps them.
#[derive(Default)]
struct Channels {
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, ChannelKey>,
}

impl Channels {
    /// Takes note of a record; `Ok(true)` for a message with a known channel.
    fn note(&mut self, opcode: u8, body: &[u8]) -> Result<bool, String> {
        let mut f = Fields(body);
        let bad = |what: &str| format!("bad {what} record");
        match opcode {
            op::SCHEMA => {
                let id = f.u16().ok_or_else(|| bad("schema"))?;
                let name = f.string().ok_or_else(|| bad("schema"))?;
                let encoding = f.string().ok_or_else(|| bad("schema"))?;
                let data = f.bytes().ok_or_else(|| bad("schema"))?;
                if id == 0 {
                    return Err("schema id 0".into());
                }
                match self.schemas.get(&id) {
                    Some((n, e, d)) if (n.as_str(), e.as_str(), d.as_slice()) != (name, encoding, data) => {
                        Err(format!("conflicting schemas {id}"))
                    }
                    Some(_) => Ok(false),
                    None => {
                        self.schemas.insert(id, (name.into(), encoding.into(), data.to_vec()));
                        Ok(false)
                    }
                }
            }
            op::CHANNEL => {
                let id = f.u16().ok_or_else(|| bad("channel"))?;
                let schema_id = f.u16().ok_or_else(|| bad("channel"))?;
                let topic = f.string().ok_or_else(|| bad("channel"))?;
                let encoding = f.string().ok_or_else(|| bad("channel"))?;
                let metadata = f.map().ok_or_else(|| bad("channel"))?;
                if schema_id != 0 && !self.schemas.contains_key(&schema_id) {
                    return Err(format!("channel {id} names unknown schema {schema_id}"));
                }
                let metadata = metadata.into_iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
                let key = (topic.to_string(), schema_id, encoding.to_string(), metadata);
                match self.channels.get(&id) {
                    Some(old) if *old != key => Err(format!("conflicting channels {id}")),
                    Some(_) => Ok(false),
                    None => {
                        self.channels.insert(id, key);
                        Ok(false)
                    }
                }
            }
            op::MESSAGE => {
                if body.len() < 22 {
                    return Err(bad("message"));
                }
                let channel = u16::from_le_bytes([body[0], body[1]]);
                if self.channels.contains_key(&channel) {
                    Ok(true)
                } else {
                    Err(format!("message on unknown channel {channel}"))
                }
            }
            _ => Ok(false),
        }
    }
}

/// Drives a sans-IO linear reader over `input`, handing each record to `each`
/// (which returns `false` to stop); `Err` with the reader's first error.
fn drive(
    options: LinearReaderOptions,
    mut input: &[u8],
    each: &mut dyn FnMut(u8, &[u8]) -> bool,
) -> Result<(), String> {
    let mut reader = LinearReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(input.len());
                reader.insert(n).copy_from_slice(&input[..n]);
                reader.notify_read(n);
                input = &input[n..];
            }
            LinearReadEvent::Record { data, opcode } => {
                if !each(opcode, data) {
                    return Ok(());
                }
            }
        }
    }
    Ok(())
}

/// Counts the messages the `mcap` crate's linear reader recovers from `data`
/// (see the module documentation for the rules).
pub fn linear_count(data: &[u8]) -> Linear {
    let mut out = Linear::default();
    let mut channels = Channels::default();
    let mut stopped: Option<String> = None;
    let mut pos = 8u64;
    // Chunks are emitted whole and inflated with a reader of their own, so
    // that each message's chunk is known.
    let top = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_emit_chunks(true)
        .with_validate_data_section_crc(false)
        .with_record_length_limit(data.len());
    let result = drive(top, data, &mut |opcode, body| {
        let offset = pos;
        pos += 9 + body.len() as u64;
        match opcode {
            op::DATA_END | op::FOOTER => false,
            op::CHUNK => {
                let declared = body.get(16..24).map_or(0, |b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])));
                if declared > MAX_CHUNK_BYTES {
                    stopped = Some(format!("chunk at byte {offset} declares {declared} bytes"));
                    return false;
                }
                let (body, inflation_failed) = match inflate_stream(body) {
                    Some(StreamCheck::Damaged(uncompressed)) => (uncompressed, true),
                    _ => (body.to_vec(), false),
                };
                let mut record = vec![op::CHUNK];
                record.extend_from_slice(&(body.len() as u64).to_le_bytes());
                record.extend_from_slice(&body);
                let inner = LinearReaderOptions::default()
                    .with_skip_start_magic(true)
                    .with_skip_end_magic(true)
                    .with_prevalidate_chunk_crcs(true)
                    .with_record_length_limit(MAX_CHUNK_BYTES as usize);
                let mut records = Vec::new();
                let mut known_gap = None;
                if let Err(e) = drive(inner, &record, &mut |op, b| {
                    records.push((op, b.to_vec()));
                    true
                }) {
                    // Records before an error inside a chunk count (the crate
                    // streams them), except after a CRC mismatch, found before
                    // any record is yielded.
                    let framing = e.contains("middle of a record") || e.contains("exceeds limit");
                    known_gap = Some(if framing { gap::BROKEN_TAIL } else { gap::DAMAGED_STREAM });
                    stopped = Some(format!("chunk at byte {offset}: {e}"));
                }
                if inflation_failed {
                    known_gap = Some(gap::DAMAGED_STREAM);
                    stopped
                        .get_or_insert_with(|| format!("chunk at byte {offset}: its compressed stream fails part-way"));
                }
                if known_gap.is_none() && chunk_is_uncompressed_with_wrong_size(&body) {
                    known_gap = Some(gap::SIZE_MISMATCH);
                }
                for (op, b) in &records {
                    match channels.note(*op, b) {
                        Ok(true) => {
                            out.messages += 1;
                            out.chunk_offsets.insert(offset);
                            if let Some(g) = known_gap {
                                *out.in_known_gaps.entry(g).or_default() += 1;
                            }
                        }
                        Ok(false) => {}
                        Err(e) => {
                            stopped = Some(format!("in chunk at byte {offset}: {e}"));
                            return false;
                        }
                    }
                }
                stopped.is_none()
            }
            _ => match channels.note(opcode, body) {
                Ok(true) => {
                    out.messages += 1;
                    out.unchunked_messages += 1;
                    true
                }
                Ok(false) => true,
                Err(e) => {
                    stopped = Some(format!("record at byte {offset}: {e}"));
                    false
                }
            },
        }
    });
    if let Err(e) = result {
        stopped.get_or_insert(e);
    }
    out.stopped = stopped;
    out
}

/// What inflating a chunk's compressed stream with the reference codecs gives.
enum StreamCheck {
    /// It inflates to exactly the declared size.
    Whole,
    /// It fails or ends early: the chunk rebuilt uncompressed around the
    /// bytes inflated before the damage (none when the chunk has a CRC; the
    /// rebuilt one has none), for the crate to parse.
    Damaged(Vec<u8>),
}

/// Inflates a compressed chunk's stream (zstd or lz4) before the crate's
/// reader sees it: the crate's sans-IO decompression loops forever on a
/// stream that wants more input than the chunk holds (mcap 0.25,
/// `decompress_inner`), which would make the oracle, not rovmap, hang.
/// `None` for an uncompressed chunk or a header that does not parse.
fn inflate_stream(body: &[u8]) -> Option<StreamCheck> {
    let header = ChunkHeader::parse(body)?;
    if header.compression.is_empty() {
        return None;
    }
    let declared = header.uncompressed_size;
    let mut out = match header.inflate(declared.min(MAX_CHUNK_BYTES) + 1)? {
        Ok(out) if out.len() as u64 == declared => return Some(StreamCheck::Whole),
        Ok(out) | Err(out) => out,
    };
    out.truncate(declared as usize);
    // With a CRC the crate inflates the whole chunk to check it first
    // (`prevalidate_chunk_crcs`), fails, and yields none of its records.
    if header.crc != 0 {
        out.clear();
    }
    let mut rebuilt = body[..16].to_vec();
    rebuilt.extend_from_slice(&(out.len() as u64).to_le_bytes());
    rebuilt.extend_from_slice(&0u32.to_le_bytes()); // no CRC over a prefix
    rebuilt.extend_from_slice(&0u32.to_le_bytes()); // compression ""
    rebuilt.extend_from_slice(&(out.len() as u64).to_le_bytes());
    rebuilt.extend_from_slice(&out);
    Some(StreamCheck::Damaged(rebuilt))
}

/// Whether a chunk body says compression `""` with an uncompressed size that
/// differs from its records' length.
fn chunk_is_uncompressed_with_wrong_size(body: &[u8]) -> bool {
    ChunkHeader::parse(body).is_some_and(|h| h.compression.is_empty() && h.data.len() as u64 != h.uncompressed_size)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fewer_messages_than_the_reference_is_a_loss_unless_the_summary_is_incomplete() {
        let reference = Linear {
            messages: 5,
            unchunked_messages: 0,
            chunk_offsets: BTreeSet::from([100, 900]),
            stopped: None,
            in_known_gaps: BTreeMap::new(),
        };
        let all = Recovered { messages: 5, indexed: true, chunk_offsets: BTreeSet::from([100, 900]), read_errors: 0 };
        assert_eq!(judge(&all, &reference), Verdict::Kept);
        let lost = Recovered { messages: 4, ..all.clone() };
        assert!(matches!(judge(&lost, &reference), Verdict::Loss(_)));
        let scanned = Recovered { indexed: false, chunk_offsets: BTreeSet::new(), ..lost.clone() };
        assert!(matches!(judge(&scanned, &reference), Verdict::Loss(_)));
        let unindexed = Recovered { chunk_offsets: BTreeSet::from([100]), ..lost };
        assert!(matches!(judge(&unindexed, &reference), Verdict::Excluded(_)));
        let gap = Linear { in_known_gaps: BTreeMap::from([(gap::BROKEN_TAIL, 1)]), ..reference.clone() };
        assert!(matches!(judge(&scanned, &gap), Verdict::Known(_)));
        let two_lost = Recovered { messages: 3, ..scanned };
        assert!(matches!(judge(&two_lost, &gap), Verdict::Loss(_)));
    }
}
