//! Chunk decompression, the same code natively and on wasm32: zstd by libzstd
//! (C, vendored by zstd-sys; clang builds it for wasm32), lz4 by lz4_flex,
//! bz2 (ROS 1 bags) by libbz2-rs-sys (Rust).

use std::io::Read;
use std::sync::Arc;

/// Largest chunk rovmap will inflate (1 GiB); anything larger is treated as corrupt.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// A chunk's inflated records.
/// Buffers a reader keeps from one chunk to the next: the chunk's bytes as
/// read and the records made of them. Allocated afresh for every chunk,
/// buffers of megabytes go back to the kernel when freed and are faulted in
/// again page by page (glibc maps blocks above its mmap threshold): most of
/// an uncompressed raw-image bag's read time, before they were kept.
#[derive(Debug, Default)]
pub(crate) struct ChunkBuffers {
    /// The chunk record as read.
    pub(crate) read: Vec<u8>,
    /// Its records, for the next [`Inflated::records`].
    pub(crate) records: Vec<u8>,
}

pub(crate) struct Inflated {
    /// Exactly the declared uncompressed size.
    pub(crate) records: Vec<u8>,
    /// What was lost, when the stream failed or ended away from the declared
    /// size in a chunk without a CRC: the complete records inflated before
    /// that point are kept and the rest is one padding record.
    pub(crate) damage: Option<String>,
}

/// Inflates a chunk's records and checks them against the chunk's CRC
/// (`expected_crc == 0` means the writer did not compute one, as the spec
/// allows). Without a CRC, a stream that fails part-way, or inflates to
/// another size than declared, keeps its complete records ([`Inflated::damage`])
/// when the declared size is plausible for the compressed bytes.
pub(crate) fn decompress_chunk(
    compression: &str,
    compressed: &[u8],
    uncompressed_size: u64,
    expected_crc: u32,
) -> Result<Inflated, String> {
    let inflated = inflate(compression, compressed, uncompressed_size, expected_crc);
    let plausible = (compressed.len() as u64).saturating_mul(32).saturating_add(1 << 16);
    match inflated {
        Ok(records) => Ok(Inflated { records, damage: None }),
        Err(Partial { reason, prefix }) if prefix.is_empty() || expected_crc != 0 || uncompressed_size > plausible => {
            Err(reason)
        }
        Err(Partial { reason, mut prefix }) => {
            let size = uncompressed_size as usize;
            let (complete, last_start) = complete_prefix(&prefix[..prefix.len().min(size)]);
            if complete == 0 {
                return Err(reason);
            }
            prefix.truncate(complete);
            prefix.resize(size, 0);
            if !pad_tail(&mut prefix, complete, last_start) {
                return Err(reason);
            }
            let damage = format!("{reason}; the {complete} bytes of complete records before that were read");
            Ok(Inflated { records: prefix, damage: Some(damage) })
        }
    }
}

/// Inflates `compressed` to exactly `uncompressed_size` bytes (no CRC: ROS 1
/// bags have none), or says why not.
pub(crate) fn inflate_exactly(compression: &str, compressed: &[u8], uncompressed_size: u64) -> Result<Vec<u8>, String> {
    inflate(compression, compressed, uncompressed_size, 0).map_err(|p| p.reason)
}

/// A chunk that did not inflate to its declared size and CRC: why, and what
/// inflated before the failure.
struct Partial {
    reason: String,
    prefix: Vec<u8>,
}

fn inflate(
    compression: &str,
    compressed: &[u8],
    uncompressed_size: u64,
    expected_crc: u32,
) -> Result<Vec<u8>, Partial> {
    let fail = |reason: String, prefix: Vec<u8>| Partial { reason, prefix };
    if uncompressed_size > MAX_CHUNK_BYTES {
        return Err(fail(
            format!("declares {uncompressed_size} uncompressed bytes (limit {MAX_CHUNK_BYTES})"),
            Vec::new(),
        ));
    }
    // The declared size is untrusted: a buffer of that size is allocated up
    // front only when a plausible compression ratio allows it; otherwise the
    // data is streamed into a growing buffer, so a corrupt header cannot make
    // rovmap reserve a gigabyte for a few bytes.
    let plausible = (compressed.len() as u64).saturating_mul(32).saturating_add(1 << 16);
    let trusted_size = uncompressed_size <= plausible;
    let mut out = Vec::with_capacity(uncompressed_size.min(plausible) as usize);
    // Streams read one byte more than declared so that an over-long one is detected.
    let limit = uncompressed_size + 1;
    match compression {
        "" => out.extend_from_slice(compressed),
        // One call into a buffer of the declared size: libzstd refuses a frame
        // that inflates to more ("destination buffer is too small").
        "zstd" if trusted_size => {
            if let Err(code) = zstd::zstd_safe::decompress(&mut out, compressed) {
                let reason = format!("zstd: {}", zstd::zstd_safe::get_error_name(code));
                // One call leaves nothing behind; the stream gives what came before the damage.
                out.clear();
                if let Ok(decoder) = zstd::stream::read::Decoder::with_buffer(compressed) {
                    let _ = read_growing(decoder, &mut out, limit);
                }
                return Err(fail(reason, out));
            }
        }
        "zstd" => {
            let decoder = match zstd::stream::read::Decoder::with_buffer(compressed) {
                Ok(decoder) => decoder,
                Err(e) => return Err(fail(format!("zstd: {e}"), out)),
            };
            if let Err(e) = read_growing(decoder, &mut out, limit) {
                return Err(fail(format!("zstd: {e}"), out));
            }
        }
        "lz4" => {
            if let Err(e) = read_growing(lz4_flex::frame::FrameDecoder::new(compressed), &mut out, limit) {
                return Err(fail(format!("lz4: {e}"), out));
            }
        }
        "bz2" => {
            if let Err(e) = read_growing(bzip2::read::BzDecoder::new(compressed), &mut out, limit) {
                return Err(fail(format!("bz2: {e}"), out));
            }
        }
        other => {
            return Err(fail(
                format!("unsupported compression `{other}` (supported: zstd, lz4, bz2, none)"),
                Vec::new(),
            ))
        }
    }
    if out.len() as u64 != uncompressed_size {
        return Err(fail(format!("inflates to {} bytes, header says {uncompressed_size}", out.len()), out));
    }
    if expected_crc != 0 {
        let crc = crc32fast::hash(&out);
        if crc != expected_crc {
            return Err(fail(format!("CRC mismatch: header says {expected_crc:#010x}, data gives {crc:#010x}"), out));
        }
    }
    Ok(out)
}

/// Reads `reader` to its end or to `limit` bytes into `out`, doubling the
/// buffer as data arrives but never past `limit` (`read_to_end` would grow
/// a 100 MB chunk's buffer to 128-170 MB).
fn read_growing(reader: impl Read, out: &mut Vec<u8>, limit: u64) -> std::io::Result<()> {
    let limit = usize::try_from(limit).unwrap_or(usize::MAX);
    let mut reader = reader.take(limit as u64);
    let mut filled = out.len();
    loop {
        if filled == out.len() {
            if filled >= limit {
                break;
            }
            // The first round fills what the caller reserved.
            let grow = filled.max(out.capacity() - filled).max(1 << 16).min(limit - filled);
            out.try_reserve_exact(grow).map_err(std::io::Error::other)?;
            out.resize(filled + grow, 0);
        }
        match reader.read(&mut out[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                // What came before the failure stays, for a caller that keeps it.
                out.truncate(filled);
                return Err(e);
            }
        }
    }
    out.truncate(filled);
    Ok(())
}

/// Splits a chunk's (or the data section's) bytes into `(opcode, body)` records.
pub(crate) fn records(mut data: &[u8]) -> impl Iterator<Item = Result<(u8, &[u8]), String>> {
    let mut consumed = 0usize;
    std::iter::from_fn(move || {
        if data.is_empty() {
            return None;
        }
        let (&[opcode], rest) = data.split_first_chunk::<1>()?;
        let Some((len, rest)) = rest.split_first_chunk::<8>() else {
            data = &[];
            return Some(Err(format!("record header cut short at byte {consumed} of the chunk")));
        };
        let len = u64::from_le_bytes(*len);
        if len > rest.len() as u64 {
            data = &[];
            return Some(Err(format!(
                "record at byte {consumed} of the chunk claims {len} bytes, {} remain",
                rest.len()
            )));
        }
        let (body, rest) = rest.split_at(len as usize);
        data = rest;
        consumed += 9 + len as usize;
        Some(Ok((opcode, body)))
    })
}

/// A message record's fixed header: channel id (2), sequence (4), log and
/// publish times (8 + 8).
const MESSAGE_HEADER_BYTES: usize = 2 + 4 + 8 + 8;

/// An opcode in MCAP's private range (0x80 and up), which readers skip: what
/// unreadable records are turned into, so that the chunk keeps its length
/// (the crate's indexed reader checks it against the index).
const PADDING_OPCODE: u8 = 0x80;

/// The records of `data` made readable by the crate's indexed reader, when
/// some are not: message records too short for their header, and the tail
/// from a record whose framing breaks, become padding records, a tail too
/// short for one joining the record before it (the crate refuses the whole
/// chunk on either, though the records around them are complete). `None`
/// when every record frames (the usual case: nothing is copied), or when
/// nothing in it does. The text says what was skipped, for a warning.
pub(crate) fn readable_records(data: &[u8]) -> Option<(Vec<u8>, String)> {
    let mut skipped = Vec::new();
    let mut short_messages = Vec::new();
    let mut last_start = None;
    let mut at = 0usize;
    let mut tail = None;
    for record in records(data) {
        match record {
            Ok((opcode, body)) => {
                if opcode == mcap::records::op::MESSAGE && body.len() < MESSAGE_HEADER_BYTES {
                    skipped.push(format!("a {}-byte message record at byte {at}", body.len()));
                    short_messages.push(at);
                }
                last_start = Some(at);
                at += 9 + body.len();
            }
            Err(reason) => {
                tail = Some(reason);
                break;
            }
        }
    }
    if short_messages.is_empty() && tail.is_none() {
        return None;
    }
    let mut out = data.to_vec();
    for start in short_messages {
        out[start] = PADDING_OPCODE;
    }
    if let Some(reason) = tail {
        skipped.push(format!("the rest from byte {at} ({reason})"));
        if !pad_tail(&mut out, at, last_start) {
            return None;
        }
    }
    Some((out, format!("skipped {}; the complete records around them were read", skipped.join(", "))))
}

/// Checks that every message in a chunk's records was logged within the
/// span its chunk index claims (`start..=end`, nanoseconds). The indexed
/// reader trusts the span to order chunks and to resume after a skipped one:
/// a chunk outside it would lose messages, so it must be caught before any of
/// its messages are yielded.
pub(crate) fn check_message_times(data: &[u8], start: u64, end: u64) -> Result<(), String> {
    for (opcode, body) in records(data).map_while(Result::ok) {
        if opcode != mcap::records::op::MESSAGE || body.len() < MESSAGE_HEADER_BYTES {
            continue;
        }
        let log_time = u64::from_le_bytes(body[6..14].try_into().unwrap_or_default());
        if !(start..=end).contains(&log_time) {
            return Err(format!(
                "holds a message logged at {log_time} ns, outside the {start}..={end} ns its chunk index gives"
            ));
        }
    }
    Ok(())
}

/// The length of the complete records at the start of `data`, and where the
/// last of them starts.
fn complete_prefix(data: &[u8]) -> (usize, Option<usize>) {
    let (mut at, mut last_start) = (0, None);
    for (_, body) in records(data).map_while(Result::ok) {
        last_start = Some(at);
        at += 9 + body.len();
    }
    (at, last_start)
}

/// Makes `records[at..]` one padding record or, when fewer than 9 bytes
/// remain, part of the record starting at `previous` (a message's data then
/// ends in them; CDR and the other encodings ignore trailing bytes). False
/// when neither can be done.
fn pad_tail(records: &mut [u8], at: usize, previous: Option<usize>) -> bool {
    let rest = records.len() - at;
    if rest >= 9 {
        records[at] = PADDING_OPCODE;
        records[at + 1..at + 9].copy_from_slice(&((rest - 9) as u64).to_le_bytes());
        return true;
    }
    let Some(previous) = previous else { return rest == 0 };
    let len = u64::from_le_bytes(records[previous + 1..previous + 9].try_into().unwrap_or_default());
    records[previous + 1..previous + 9].copy_from_slice(&(len + rest as u64).to_le_bytes());
    true
}

/// Inflated chunks of one recording kept between reads, most recently used
/// last, up to a byte budget: a viewer asking for frame after frame inflates
/// each chunk once instead of once a frame. Use one cache per recording.
#[derive(Debug)]
pub struct ChunkCache {
    budget_bytes: usize,
    /// (chunk number, its inflated records).
    held: Vec<(usize, Arc<Vec<u8>>)>,
}

impl ChunkCache {
    /// A cache holding at most `budget_bytes` of inflated chunks (always the
    /// last one, even when larger).
    pub fn new(budget_bytes: usize) -> Self {
        ChunkCache { budget_bytes, held: Vec::new() }
    }

    pub(crate) fn get(&mut self, chunk: usize) -> Option<Arc<Vec<u8>>> {
        let i = self.held.iter().position(|(n, _)| *n == chunk)?;
        let hit = self.held.remove(i);
        self.held.push(hit.clone());
        Some(hit.1)
    }

    pub(crate) fn put(&mut self, chunk: usize, records: Arc<Vec<u8>>) {
        self.held.retain(|(n, _)| *n != chunk);
        self.held.push((chunk, records));
        let mut total: usize = self.held.iter().map(|(_, r)| r.len()).sum();
        while total > self.budget_bytes && self.held.len() > 1 {
            total -= self.held.remove(0).1.len();
        }
    }

    /// Bytes held.
    pub fn held_bytes(&self) -> usize {
        self.held.iter().map(|(_, r)| r.len()).sum()
    }
}

/// Why a chunk could not be read.
pub(crate) enum ChunkFault {
    /// What is in the file is not what the summary's chunk index describes.
    Contradicts(String),
    /// The chunk is where its index says, but its bytes are damaged.
    Damaged(String),
}

impl std::fmt::Display for ChunkFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ChunkFault::Contradicts(why) | ChunkFault::Damaged(why) => f.write_str(why),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{decompress_chunk, readable_records, records};

    /// A record: opcode, little-endian length, body.
    fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
        let mut out = vec![opcode];
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(body);
        out
    }

    #[test]
    fn unreadable_records_become_padding_and_the_rest_is_kept() {
        let message = record(mcap::records::op::MESSAGE, &[0; 30]);
        let short = record(mcap::records::op::MESSAGE, &[0; 5]);
        let padding = |len: usize| record(super::PADDING_OPCODE, &vec![0; len]);
        let intact = [message.clone(), message.clone()].concat();
        assert!(readable_records(&intact).is_none());
        let (kept, why) = readable_records(&[message.clone(), short, message.clone()].concat()).expect("repaired");
        assert_eq!(kept, [message.clone(), padding(5), message.clone()].concat());
        assert!(why.contains("a 5-byte message record at byte 39"), "{why}");
        // A tail whose length runs past the chunk becomes one padding record.
        let mut cut = intact.clone();
        cut.extend_from_slice(&message[..20]);
        let (kept, why) = readable_records(&cut).expect("repaired");
        assert_eq!(kept, [intact.clone(), padding(11)].concat());
        assert!(
            why.contains("the rest from byte 78 (record at byte 78 of the chunk claims 30 bytes, 11 remain)"),
            "{why}"
        );
        // A tail too short for a header joins the record before it.
        let mut cut = intact.clone();
        cut.extend_from_slice(&[1, 2, 3]);
        let (kept, _) = readable_records(&cut).expect("repaired");
        let longer = record(mcap::records::op::MESSAGE, &[[0; 30].as_slice(), &[1, 2, 3]].concat());
        assert_eq!(kept, [message.clone(), longer].concat());
    }

    fn zstd_frame(data: &[u8]) -> Vec<u8> {
        zstd::bulk::compress(data, 1).expect("compress")
    }

    #[test]
    fn a_chunk_inflates_to_its_declared_size_and_crc() {
        let data: Vec<u8> = (0..100_000u32).map(|i| (i % 251) as u8).collect();
        let crc = crc32fast::hash(&data);
        for (compression, compressed) in [("zstd", zstd_frame(&data)), ("", data.clone())] {
            let out = decompress_chunk(compression, &compressed, data.len() as u64, crc).expect(compression);
            assert!(out.damage.is_none());
            assert_eq!(out.records, data, "{compression}");
            let err = decompress_chunk(compression, &compressed, data.len() as u64, crc ^ 1).err().expect("an error");
            assert!(err.starts_with("CRC mismatch"), "{compression}: {err}");
        }
    }

    /// Without a CRC, a stream cut part-way keeps its complete records; with
    /// one, the chunk is refused. An uncompressed chunk declaring more than
    /// its records is read to their end.
    #[test]
    fn a_damaged_stream_without_a_crc_keeps_its_complete_records() {
        // Incompressible bodies, so that the frame has several blocks (128 KiB each).
        let mut state = 1u32;
        let mut noise = |n: usize| -> Vec<u8> {
            (0..n)
                .map(|_| (state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223), (state >> 24) as u8).1)
                .collect()
        };
        let data: Vec<u8> = (0..2000).flat_map(|_| record(mcap::records::op::MESSAGE, &noise(200))).collect();
        let mut frame = zstd_frame(&data);
        frame.truncate(frame.len() * 2 / 3);
        let out = decompress_chunk("zstd", &frame, data.len() as u64, 0).expect("the complete records");
        assert_eq!(out.records.len(), data.len());
        let kept = records(&out.records).map_while(Result::ok).filter(|(op, _)| *op == mcap::records::op::MESSAGE);
        let kept = kept.count();
        assert!(kept > 500 && kept < 2000, "{kept} messages kept");
        assert!(out.damage.as_deref().is_some_and(|d| d.starts_with("zstd: ")), "{:?}", out.damage);
        assert!(decompress_chunk("zstd", &frame, data.len() as u64, crc32fast::hash(&data)).is_err());
        let out = decompress_chunk("", &data, data.len() as u64 + 100, 0).expect("read to the records' end");
        assert_eq!(out.records[..data.len()], data[..]);
        assert_eq!(out.records[data.len()], super::PADDING_OPCODE);
    }

    #[test]
    fn a_declared_size_that_disagrees_with_the_data_is_refused() {
        let data = vec![7u8; 50_000];
        let frame = zstd_frame(&data);
        // Declared too small: the exact-size buffer cannot hold the frame.
        // (Not records: nothing is kept from them, so these are errors.)
        let err = decompress_chunk("zstd", &frame, 49_999, 0).err().expect("an error");
        assert!(err.contains("zstd") && err.contains("too small"), "{err}");
        // Declared too large: the frame ends early.
        let err = decompress_chunk("zstd", &frame, 50_001, 0).err().expect("an error");
        assert_eq!(err, "inflates to 50000 bytes, header says 50001");
    }

    #[test]
    fn an_implausible_declared_size_streams_instead_of_reserving_it() {
        // 1 MiB of zeros compresses to a few dozen bytes: beyond the plausible
        // ratio, so it is streamed (and still read whole).
        let data = vec![0u8; 1 << 20];
        let frame = zstd_frame(&data);
        assert!((frame.len() as u64) * 32 + (1 << 16) < data.len() as u64, "{} bytes", frame.len());
        assert_eq!(decompress_chunk("zstd", &frame, data.len() as u64, 0).expect("inflate").records, data);
        // A corrupt header claiming a gigabyte for those bytes is an error, not an allocation.
        let err = decompress_chunk("zstd", &frame, 1 << 30, 0).err().expect("an error");
        assert_eq!(err, format!("inflates to {} bytes, header says {}", 1 << 20, 1u64 << 30));
        let err = decompress_chunk("zstd", b"not a zstd frame", 1 << 30, 0).err().expect("an error");
        assert!(err.starts_with("zstd: "), "{err}");
    }
}
