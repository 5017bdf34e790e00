//! MCAP structure for the structured mutator: the top-level records of a file
//! and the records inside its chunks, parsed, changed and written back with
//! every chunk valid (re-compressed as it was, its uncompressed size and CRC
//! fixed) and the summary's offsets, lengths and CRCs following the records
//! that moved, so that a mutation reaches the decoders instead of dying at a
//! chunk CRC or a stale chunk index.
//!
//! Compression without a compressor dependency: a zstd chunk is written back
//! as a zstd frame of raw and RLE blocks, an lz4 chunk as an lz4 frame of
//! stored blocks. Both are valid frames libzstd and lz4_flex inflate (and
//! long runs of one byte, the shape of a decode bomb, stay tiny as RLE).
//! Chunks are inflated with libzstd and lz4_flex, the codecs the `mcap` crate uses.

use std::collections::HashMap;
use std::sync::OnceLock;

use mcap::records::op;

use crate::mutate::{mutate_once, Rng, MAX_INPUT_LEN};

/// The MCAP magic.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Chunks declaring more than this (8 MiB) uncompressed are left opaque:
/// inflating and re-writing them on every mutation would dominate the run.
pub const MAX_STRUCTURED_CHUNK: u64 = 8 << 20;

/// CRC-32 (IEEE), table-driven.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32_update(0, bytes)
}

/// Continues a CRC-32 (`crc` is the CRC of the bytes so far).
pub fn crc32_update(crc: u32, bytes: &[u8]) -> u32 {
    static TABLE: OnceLock<[u32; 256]> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { (c >> 1) ^ 0xedb8_8320 } else { c >> 1 };
            }
            c
        })
    });
    let mut c = !crc;
    for &b in bytes {
        c = table[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// A chunk record, inflated.
#[derive(Clone, Debug, PartialEq)]
pub struct Chunk {
    /// `message_start_time`.
    pub start: u64,
    /// `message_end_time`.
    pub end: u64,
    /// Whether the chunk carried a CRC (0 means none); a rebuilt chunk gets a
    /// fresh one when it did.
    pub had_crc: bool,
    /// `zstd`, `lz4` or `""`.
    pub compression: String,
    /// The records inside, `(opcode, body)`.
    pub records: Vec<(u8, Vec<u8>)>,
}

/// One top-level record.
#[derive(Clone, Debug, PartialEq)]
pub enum Top {
    /// Any record kept as bytes (including chunks that did not inflate).
    Raw {
        /// Opcode.
        opcode: u8,
        /// Body.
        body: Vec<u8>,
    },
    /// A chunk that inflated.
    Chunk(Chunk),
}

impl Top {
    /// The record's opcode.
    pub fn opcode(&self) -> u8 {
        match self {
            Top::Raw { opcode, .. } => *opcode,
            Top::Chunk(_) => op::CHUNK,
        }
    }
}

/// A file as records.
#[derive(Clone, Debug, PartialEq)]
pub struct Parsed {
    /// The records after the magic, in file order.
    pub records: Vec<Top>,
    /// Where each record started in the original file.
    pub offsets: Vec<u64>,
    /// The bytes after the last complete record (the closing magic, or a cut tail).
    pub tail: Vec<u8>,
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// Parses `data` into records; `None` if it does not start with the magic.
pub fn parse(data: &[u8]) -> Option<Parsed> {
    if !data.starts_with(MAGIC) {
        return None;
    }
    let mut parsed = Parsed { records: Vec::new(), offsets: Vec::new(), tail: Vec::new() };
    let mut pos = MAGIC.len();
    while pos + 9 <= data.len() {
        let opcode = data[pos];
        let len = u64_at(data, pos + 1)?;
        let Some(end) = (pos as u64 + 9).checked_add(len).filter(|&e| e <= data.len() as u64) else { break };
        let body = &data[pos + 9..end as usize];
        let record = match opcode {
            op::CHUNK => inflate(body).map(Top::Chunk),
            _ => None,
        };
        parsed.records.push(record.unwrap_or_else(|| Top::Raw { opcode, body: body.to_vec() }));
        parsed.offsets.push(pos as u64);
        pos = end as usize;
    }
    parsed.tail = data[pos..].to_vec();
    Some(parsed)
}

/// A chunk record's body with its header fields read (MCAP Chunk: message
/// start and end times, uncompressed size, CRC, compression, then the
/// length-prefixed compressed records).
pub struct ChunkHeader<'a> {
    /// `message_start_time`.
    pub start: u64,
    /// `message_end_time`.
    pub end: u64,
    /// `uncompressed_size`.
    pub uncompressed_size: u64,
    /// `uncompressed_crc` (0: none).
    pub crc: u32,
    /// `compression`.
    pub compression: &'a str,
    /// The compressed records.
    pub data: &'a [u8],
}

impl<'a> ChunkHeader<'a> {
    /// Reads the header of a chunk record's `body`; `None` when it is cut
    /// short or its compression name is not UTF-8.
    pub fn parse(body: &'a [u8]) -> Option<Self> {
        let name_len = u32_at(body, 28)? as usize;
        let name_end = 32usize.checked_add(name_len)?;
        let data_len = usize::try_from(u64_at(body, name_end)?).ok()?;
        let data_at = name_end + 8;
        Some(ChunkHeader {
            start: u64_at(body, 0)?,
            end: u64_at(body, 8)?,
            uncompressed_size: u64_at(body, 16)?,
            crc: u32_at(body, 24)?,
            compression: std::str::from_utf8(body.get(32..name_end)?).ok()?,
            data: body.get(data_at..data_at.checked_add(data_len)?)?,
        })
    }

    /// The records inflated with the reference codecs (libzstd, lz4_flex),
    /// at most `limit` bytes: `Err` with what inflated before a failure, or
    /// `None` for an unknown compression. Not the `mcap` crate's sans-IO
    /// decompression: it loops forever on a stream that wants more input than
    /// the chunk holds (mcap 0.25, `decompress_inner`).
    pub fn inflate(&self, limit: u64) -> Option<Result<Vec<u8>, Vec<u8>>> {
        use std::io::Read;
        let mut out = Vec::new();
        let read = match self.compression {
            "" => {
                out.extend_from_slice(&self.data[..self.data.len().min(limit as usize)]);
                Ok(out.len())
            }
            "zstd" => {
                zstd::stream::read::Decoder::with_buffer(self.data).and_then(|d| d.take(limit).read_to_end(&mut out))
            }
            "lz4" => lz4_flex::frame::FrameDecoder::new(self.data).take(limit).read_to_end(&mut out),
            _ => return None,
        };
        Some(match read {
            Ok(_) => Ok(out),
            Err(_) => Err(out),
        })
    }
}

/// Inflates a chunk body (size and CRC checked) into its records, or `None`.
pub fn inflate(body: &[u8]) -> Option<Chunk> {
    let header = ChunkHeader::parse(body)?;
    if header.uncompressed_size > MAX_STRUCTURED_CHUNK {
        return None;
    }
    let inflated = header.inflate(header.uncompressed_size + 1)?.ok()?;
    if inflated.len() as u64 != header.uncompressed_size || (header.crc != 0 && crc32(&inflated) != header.crc) {
        return None;
    }
    let mut records = Vec::new();
    let mut rest = inflated.as_slice();
    while !rest.is_empty() {
        let len = usize::try_from(u64_at(rest, 1)?).ok()?;
        let body = rest.get(9..9usize.checked_add(len)?)?;
        records.push((rest[0], body.to_vec()));
        rest = &rest[9 + len..];
    }
    Some(Chunk {
        start: header.start,
        end: header.end,
        had_crc: header.crc != 0,
        compression: header.compression.to_string(),
        records,
    })
}

/// The records of a chunk, serialised.
pub fn chunk_records(records: &[(u8, Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::new();
    for (opcode, body) in records {
        out.push(*opcode);
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(body);
    }
    out
}

/// A chunk record's body for these uncompressed records.
pub fn chunk_body(chunk: &Chunk, uncompressed: &[u8]) -> Vec<u8> {
    let compressed = compress(&chunk.compression, uncompressed);
    let mut body = Vec::with_capacity(compressed.len() + 48);
    body.extend_from_slice(&chunk.start.to_le_bytes());
    body.extend_from_slice(&chunk.end.to_le_bytes());
    body.extend_from_slice(&(uncompressed.len() as u64).to_le_bytes());
    body.extend_from_slice(&(if chunk.had_crc { crc32(uncompressed) } else { 0 }).to_le_bytes());
    body.extend_from_slice(&(chunk.compression.len() as u32).to_le_bytes());
    body.extend_from_slice(chunk.compression.as_bytes());
    body.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
    body.extend_from_slice(&compressed);
    body
}

/// Compresses `data` for a chunk: `zstd` (raw and RLE blocks), `lz4` (stored
/// blocks) or `""`.
pub fn compress(compression: &str, data: &[u8]) -> Vec<u8> {
    match compression {
        "zstd" => zstd_frame(data),
        "lz4" => lz4_frame(data),
        _ => data.to_vec(),
    }
}

/// A zstd frame (single segment, content size given, no checksum) of raw
/// blocks, with RLE blocks for runs of at least 64 equal bytes.
pub fn zstd_frame(data: &[u8]) -> Vec<u8> {
    const MAX_BLOCK: usize = 128 << 10;
    let mut out = vec![0x28, 0xb5, 0x2f, 0xfd, 0xe0];
    out.extend_from_slice(&(data.len() as u64).to_le_bytes());
    let mut blocks: Vec<(u32, &[u8])> = Vec::new(); // (type, bytes): raw = 0, RLE = 1
    let mut i = 0;
    let mut raw_start = 0;
    while i < data.len() {
        let run = data[i..].iter().take(MAX_BLOCK).take_while(|&&b| b == data[i]).count();
        if run >= 64 {
            let mut at = raw_start;
            while at < i {
                let n = (i - at).min(MAX_BLOCK);
                blocks.push((0, &data[at..at + n]));
                at += n;
            }
            blocks.push((1, &data[i..i + run]));
            i += run;
            raw_start = i;
        } else {
            i += run;
        }
    }
    let mut at = raw_start;
    while at < data.len() {
        let n = (data.len() - at).min(MAX_BLOCK);
        blocks.push((0, &data[at..at + n]));
        at += n;
    }
    if blocks.is_empty() {
        blocks.push((0, &[]));
    }
    let last = blocks.len() - 1;
    for (k, (kind, bytes)) in blocks.into_iter().enumerate() {
        let header = (k == last) as u32 | (kind << 1) | ((bytes.len() as u32) << 3);
        out.extend_from_slice(&header.to_le_bytes()[..3]);
        if kind == 1 {
            out.push(bytes[0]);
        } else {
            out.extend_from_slice(bytes);
        }
    }
    out
}

/// xxHash32 (for the lz4 frame header checksum).
pub fn xxh32(data: &[u8], seed: u32) -> u32 {
    const P1: u32 = 0x9e37_79b1;
    const P2: u32 = 0x85eb_ca77;
    const P3: u32 = 0xc2b2_ae3d;
    const P4: u32 = 0x27d4_eb2f;
    const P5: u32 = 0x1656_67b1;
    let round = |acc: u32, lane: u32| acc.wrapping_add(lane.wrapping_mul(P2)).rotate_left(13).wrapping_mul(P1);
    let lane = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let mut rest = data;
    let mut h = if data.len() >= 16 {
        let mut v = [seed.wrapping_add(P1).wrapping_add(P2), seed.wrapping_add(P2), seed, seed.wrapping_sub(P1)];
        while rest.len() >= 16 {
            for (k, acc) in v.iter_mut().enumerate() {
                *acc = round(*acc, lane(&rest[4 * k..]));
            }
            rest = &rest[16..];
        }
        v[0].rotate_left(1)
            .wrapping_add(v[1].rotate_left(7))
            .wrapping_add(v[2].rotate_left(12))
            .wrapping_add(v[3].rotate_left(18))
    } else {
        seed.wrapping_add(P5)
    };
    h = h.wrapping_add(data.len() as u32);
    while rest.len() >= 4 {
        h = h.wrapping_add(lane(rest).wrapping_mul(P3)).rotate_left(17).wrapping_mul(P4);
        rest = &rest[4..];
    }
    for &b in rest {
        h = h.wrapping_add((b as u32).wrapping_mul(P5)).rotate_left(11).wrapping_mul(P1);
    }
    h ^= h >> 15;
    h = h.wrapping_mul(P2);
    h ^= h >> 13;
    h = h.wrapping_mul(P3);
    h ^ (h >> 16)
}

/// An lz4 frame (independent 4 MiB blocks, no checksums) of stored blocks.
pub fn lz4_frame(data: &[u8]) -> Vec<u8> {
    let descriptor = [0x60u8, 0x70];
    let mut out = vec![0x04, 0x22, 0x4d, 0x18];
    out.extend_from_slice(&descriptor);
    out.push((xxh32(&descriptor, 0) >> 8) as u8);
    for block in data.chunks(4 << 20) {
        out.extend_from_slice(&(block.len() as u32 | 0x8000_0000).to_le_bytes());
        out.extend_from_slice(block);
    }
    out.extend_from_slice(&0u32.to_le_bytes());
    out
}

/// Writes `parsed` back. Records that moved or changed size are followed by
/// the summary: chunk, metadata and attachment indexes, summary offsets and
/// the footer point at their new places; the data-section and summary CRCs
/// are recomputed when they were set.
pub fn write(parsed: &Parsed) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    let mut bodies: Vec<(u8, Vec<u8>)> = Vec::with_capacity(parsed.records.len());
    for record in &parsed.records {
        match record {
            Top::Raw { opcode, body } => bodies.push((*opcode, body.clone())),
            Top::Chunk(chunk) => bodies.push((op::CHUNK, chunk_body(chunk, &chunk_records(&chunk.records)))),
        }
    }
    // Old record start -> (new start, new length); the end of the last record too.
    let mut moved: HashMap<u64, (u64, u64)> = HashMap::new();
    let mut at = MAGIC.len() as u64;
    for (k, (_, body)) in bodies.iter().enumerate() {
        let len = 9 + body.len() as u64;
        if let Some(&old) = parsed.offsets.get(k) {
            moved.entry(old).or_insert((at, len));
        }
        at += len;
    }
    let remap = |old: u64| moved.get(&old).map(|&(new, _)| new);
    let new_len = |old: u64| moved.get(&old).map(|&(_, len)| len);
    // Old chunk start -> the rebuilt chunk's (compression, compressed size, uncompressed size).
    let chunk_sizes: HashMap<u64, (Vec<u8>, u64, u64)> = bodies
        .iter()
        .zip(&parsed.offsets)
        .filter(|((opcode, _), _)| *opcode == op::CHUNK)
        .filter_map(|((_, body), &old)| {
            let name_len = u32_at(body, 28)? as usize;
            let name = body.get(32..32 + name_len)?.to_vec();
            Some((old, (name, u64_at(body, 32 + name_len)?, u64_at(body, 16)?)))
        })
        .collect();
    for (opcode, body) in bodies.iter_mut() {
        match *opcode {
            op::CHUNK_INDEX if body.len() >= 32 => {
                let old = u64_at(body, 16).unwrap_or(0);
                if let (Some(start), Some(len)) = (remap(old), new_len(old)) {
                    body[16..24].copy_from_slice(&start.to_le_bytes());
                    body[24..32].copy_from_slice(&len.to_le_bytes());
                    fix_chunk_index(body, &remap, chunk_sizes.get(&old));
                }
            }
            op::METADATA_INDEX | op::ATTACHMENT_INDEX if body.len() >= 16 => {
                let old = u64_at(body, 0).unwrap_or(0);
                if let (Some(start), Some(len)) = (remap(old), new_len(old)) {
                    body[0..8].copy_from_slice(&start.to_le_bytes());
                    body[8..16].copy_from_slice(&len.to_le_bytes());
                }
            }
            op::SUMMARY_OFFSET if body.len() >= 17 => {
                let old = u64_at(body, 1).unwrap_or(0);
                let old_len = u64_at(body, 9).unwrap_or(0);
                if let Some(start) = remap(old) {
                    // The group ends where a record starts (the next group, or the footer).
                    let end = old.checked_add(old_len).and_then(remap);
                    body[1..9].copy_from_slice(&start.to_le_bytes());
                    if let Some(end) = end {
                        body[9..17].copy_from_slice(&end.saturating_sub(start).to_le_bytes());
                    }
                }
            }
            _ => {}
        }
    }
    for (opcode, body) in &bodies {
        let start = out.len();
        out.push(*opcode);
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(body);
        match *opcode {
            op::DATA_END if body.len() >= 4 && u32_at(body, 0) != Some(0) => {
                let crc = crc32(&out[..start]);
                out[start + 9..start + 13].copy_from_slice(&crc.to_le_bytes());
            }
            op::FOOTER if body.len() >= 20 => {
                let summary_start = u64_at(body, 0).unwrap_or(0);
                let offset_start = u64_at(body, 8).unwrap_or(0);
                let new_summary = if summary_start == 0 { 0 } else { remap(summary_start).unwrap_or(summary_start) };
                let new_offsets = if offset_start == 0 { 0 } else { remap(offset_start).unwrap_or(offset_start) };
                out[start + 9..start + 17].copy_from_slice(&new_summary.to_le_bytes());
                out[start + 17..start + 25].copy_from_slice(&new_offsets.to_le_bytes());
                if u32_at(body, 16) != Some(0) && new_summary != 0 && (new_summary as usize) <= start {
                    let crc = crc32(&out[new_summary as usize..start + 25]);
                    out[start + 25..start + 29].copy_from_slice(&crc.to_le_bytes());
                }
            }
            _ => {}
        }
    }
    out.extend_from_slice(&parsed.tail);
    out
}

/// Points a chunk index's message index offsets at their records' new places
/// and its sizes and compression at the rebuilt chunk's.
fn fix_chunk_index(body: &mut Vec<u8>, remap: &dyn Fn(u64) -> Option<u64>, sizes: Option<&(Vec<u8>, u64, u64)>) {
    let Some(map_len) = u32_at(body, 32).map(|n| n as usize) else { return };
    let map_end = 36 + map_len;
    if body.len() < map_end + 8 || map_len % 10 != 0 {
        return;
    }
    for entry in (36..map_end).step_by(10) {
        let old = u64_at(body, entry + 2).unwrap_or(0);
        if let Some(new) = remap(old) {
            body[entry + 2..entry + 10].copy_from_slice(&new.to_le_bytes());
        }
    }
    // message_index_length (8), compression (4 + n), compressed_size (8), uncompressed_size (8).
    let Some((name, compressed, uncompressed)) = sizes else { return };
    let at = map_end + 8;
    let Some(name_len) = u32_at(body, at).map(|n| n as usize) else { return };
    let end = at + 4 + name_len + 16;
    if body.len() < end {
        return;
    }
    let mut fixed = body[..at].to_vec();
    fixed.extend_from_slice(&(name.len() as u32).to_le_bytes());
    fixed.extend_from_slice(name);
    fixed.extend_from_slice(&compressed.to_le_bytes());
    fixed.extend_from_slice(&uncompressed.to_le_bytes());
    fixed.extend_from_slice(&body[end..]);
    *body = fixed;
}

/// ROS 2 field types a schema mutation swaps in.
const SCHEMA_TYPES: [&str; 14] = [
    "uint8[]",
    "std_msgs/Empty[]",
    "string",
    "string[]",
    "float64[100000000]",
    "bool[<=3]",
    "uint32",
    "int8",
    "float32[]",
    "wstring",
    "builtin_interfaces/Time[]",
    "geometry_msgs/Vector3[]",
    "char",
    "std_msgs/Header",
];

/// Interesting u32 values for counts and lengths inside records.
const COUNTS: [u32; 9] = [0, 1, 2, 0xff, 0xffff, 100_000_000, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff];

/// Where message records are: `(top-level index, Some(index inside chunk))`.
fn records_where(parsed: &Parsed, want: impl Fn(u8) -> bool) -> Vec<(usize, Option<usize>)> {
    let mut out = Vec::new();
    for (k, top) in parsed.records.iter().enumerate() {
        match top {
            Top::Chunk(chunk) => {
                out.extend(chunk.records.iter().enumerate().filter(|(_, (o, _))| want(*o)).map(|(i, _)| (k, Some(i))))
            }
            Top::Raw { opcode, .. } if want(*opcode) && *opcode != op::CHUNK => out.push((k, None)),
            _ => {}
        }
    }
    out
}

fn body_of(parsed: &mut Parsed, at: (usize, Option<usize>)) -> Option<&mut Vec<u8>> {
    match (parsed.records.get_mut(at.0)?, at.1) {
        (Top::Chunk(chunk), Some(i)) => chunk.records.get_mut(i).map(|(_, b)| b),
        (Top::Raw { body, .. }, None) => Some(body),
        _ => None,
    }
}

/// Names of the structured mutations, in the order of [`mutate_structured`]'s choice.
pub const STRUCTURED_MUTATIONS: [&str; 10] = [
    "message data (byte mutation)",
    "message data (count or length)",
    "message header field",
    "record field (count or length)",
    "schema field type",
    "inner record: delete, duplicate, swap, opcode",
    "chunk bytes (byte mutation inside the inflated chunk)",
    "chunk compression",
    "record from the other input",
    "chunk CRC dropped",
];

/// Applies one structured mutation to `data` (an MCAP file); returns `false`
/// (and leaves `data` alone) when it has no records to work on.
pub fn mutate_structured(rng: &mut Rng, data: &mut Vec<u8>, other: &[u8]) -> bool {
    let Some(mut parsed) = parse(data) else { return false };
    if !apply(rng, &mut parsed, other) {
        return false;
    }
    let out = write(&parsed);
    if out.len() > MAX_INPUT_LEN {
        return false;
    }
    *data = out;
    true
}

fn apply(rng: &mut Rng, parsed: &mut Parsed, other: &[u8]) -> bool {
    let choice = rng.below(STRUCTURED_MUTATIONS.len());
    match choice {
        0 | 1 => {
            let messages = records_where(parsed, |o| o == op::MESSAGE);
            if messages.is_empty() {
                return false;
            }
            let at = messages[rng.below(messages.len())];
            let Some(body) = body_of(parsed, at) else { return false };
            if body.len() <= 22 {
                return false;
            }
            let mut payload = body.split_off(22);
            if choice == 0 {
                for _ in 0..1 + rng.below(3) {
                    mutate_once(rng, &mut payload, &[]);
                }
            } else if payload.len() >= 4 {
                // CDR counts and lengths are 4-aligned after the 4-byte encapsulation header.
                let slots = (payload.len() - 4) / 4 + 1;
                let at = if rng.one_in(2) { 4 * rng.below(slots) } else { rng.below(payload.len() - 3) };
                let v = COUNTS[rng.below(COUNTS.len())];
                payload[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
            body.extend_from_slice(&payload);
        }
        2 => {
            let messages = records_where(parsed, |o| o == op::MESSAGE);
            if messages.is_empty() {
                return false;
            }
            let at = messages[rng.below(messages.len())];
            let Some(body) = body_of(parsed, at) else { return false };
            if body.len() < 22 {
                return false;
            }
            match rng.below(3) {
                0 => {
                    let id = [0u16, 1, 2, 3, 0xffff][rng.below(5)];
                    body[..2].copy_from_slice(&id.to_le_bytes());
                }
                1 => {
                    let t = [0u64, 1, u64::MAX, 1 << 63][rng.below(4)];
                    body[6..14].copy_from_slice(&t.to_le_bytes());
                }
                _ => body[2..6].copy_from_slice(&(rng.next_u64() as u32).to_le_bytes()),
            }
        }
        3 => {
            let any = records_where(parsed, |o| o != op::CHUNK && o != op::FOOTER);
            if any.is_empty() {
                return false;
            }
            let at = any[rng.below(any.len())];
            let Some(body) = body_of(parsed, at) else { return false };
            if body.len() < 4 {
                return false;
            }
            let at = rng.below(body.len().min(96) - 3);
            let v = COUNTS[rng.below(COUNTS.len())];
            body[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        4 => {
            let schemas = records_where(parsed, |o| o == op::SCHEMA);
            if schemas.is_empty() {
                return false;
            }
            let at = schemas[rng.below(schemas.len())];
            let Some(body) = body_of(parsed, at) else { return false };
            return mutate_schema(rng, body);
        }
        5 => {
            let chunks: Vec<usize> = (0..parsed.records.len())
                .filter(|&k| matches!(&parsed.records[k], Top::Chunk(c) if !c.records.is_empty()))
                .collect();
            if chunks.is_empty() {
                return false;
            }
            let k = chunks[rng.below(chunks.len())];
            let Top::Chunk(chunk) = &mut parsed.records[k] else { return false };
            let n = chunk.records.len();
            let i = rng.below(n);
            match rng.below(4) {
                0 => drop(chunk.records.remove(i)),
                1 => {
                    let copy = chunk.records[i].clone();
                    chunk.records.insert(rng.below(n + 1), copy);
                }
                2 => chunk.records.swap(i, rng.below(n)),
                _ => {
                    let opcodes =
                        [op::SCHEMA, op::CHANNEL, op::MESSAGE, op::METADATA, op::ATTACHMENT, 0x00, 0x80, 0xff];
                    chunk.records[i].0 = opcodes[rng.below(opcodes.len())];
                }
            }
        }
        6 => {
            let chunks: Vec<usize> =
                (0..parsed.records.len()).filter(|&k| matches!(parsed.records[k], Top::Chunk(_))).collect();
            if chunks.is_empty() {
                return false;
            }
            let k = chunks[rng.below(chunks.len())];
            let Top::Chunk(chunk) = &parsed.records[k] else { return false };
            // Framing mutations inside the chunk (lengths, opcodes): the chunk
            // becomes opaque bytes, re-compressed and checksummed.
            let mut inner = chunk_records(&chunk.records);
            for _ in 0..1 + rng.below(2) {
                mutate_once(rng, &mut inner, other);
            }
            let body = chunk_body(chunk, &inner);
            parsed.records[k] = Top::Raw { opcode: op::CHUNK, body };
        }
        7 => {
            let chunks: Vec<usize> =
                (0..parsed.records.len()).filter(|&k| matches!(parsed.records[k], Top::Chunk(_))).collect();
            if chunks.is_empty() {
                return false;
            }
            let k = chunks[rng.below(chunks.len())];
            let Top::Chunk(chunk) = &mut parsed.records[k] else { return false };
            chunk.compression = ["", "zstd", "lz4"][rng.below(3)].to_string();
        }
        8 => {
            let Some(theirs) = parse(other) else { return false };
            let pool: Vec<(u8, Vec<u8>)> = theirs
                .records
                .iter()
                .flat_map(|t| match t {
                    Top::Chunk(c) => c.records.clone(),
                    Top::Raw { opcode, body } if *opcode != op::CHUNK && body.len() < (1 << 20) => {
                        vec![(*opcode, body.clone())]
                    }
                    _ => Vec::new(),
                })
                .filter(|(o, _)| matches!(*o, op::SCHEMA | op::CHANNEL | op::MESSAGE))
                .collect();
            if pool.is_empty() {
                return false;
            }
            let record = pool[rng.below(pool.len())].clone();
            let chunks: Vec<usize> =
                (0..parsed.records.len()).filter(|&k| matches!(parsed.records[k], Top::Chunk(_))).collect();
            if chunks.is_empty() {
                return false;
            }
            let Top::Chunk(chunk) = &mut parsed.records[chunks[rng.below(chunks.len())]] else { return false };
            let at = rng.below(chunk.records.len() + 1);
            chunk.records.insert(at, record);
        }
        _ => {
            let chunks: Vec<usize> = (0..parsed.records.len())
                .filter(|&k| matches!(&parsed.records[k], Top::Chunk(c) if c.had_crc))
                .collect();
            if chunks.is_empty() {
                return false;
            }
            let Top::Chunk(chunk) = &mut parsed.records[chunks[rng.below(chunks.len())]] else { return false };
            chunk.had_crc = false;
        }
    }
    true
}

/// Replaces one field type of a ROS 2 schema's text (the record's data field).
fn mutate_schema(rng: &mut Rng, body: &mut Vec<u8>) -> bool {
    // id (2), name (4 + n), encoding (4 + n), data (4 + n).
    let mut at = 2usize;
    for _ in 0..2 {
        let Some(n) = u32_at(body, at) else { return false };
        at += 4 + n as usize;
    }
    let Some(n) = u32_at(body, at) else { return false };
    let Some(text) = body.get(at + 4..at + 4 + n as usize) else { return false };
    let Ok(text) = std::str::from_utf8(text) else { return false };
    let lines: Vec<&str> = text.lines().collect();
    let fields: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim();
            !l.is_empty() && !l.starts_with('#') && !l.starts_with('=') && !l.starts_with("MSG:")
        })
        .collect();
    if fields.is_empty() {
        return false;
    }
    let i = fields[rng.below(fields.len())];
    let name = lines[i].split_whitespace().nth(1).unwrap_or("x").to_string();
    let new_line = format!("{} {name}", SCHEMA_TYPES[rng.below(SCHEMA_TYPES.len())]);
    let mut new_lines: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    new_lines[i] = new_line;
    let new_text = new_lines.join("\n");
    let mut fixed = body[..at].to_vec();
    fixed.extend_from_slice(&(new_text.len() as u32).to_le_bytes());
    fixed.extend_from_slice(new_text.as_bytes());
    fixed.extend_from_slice(&body[at + 4 + n as usize..]);
    *body = fixed;
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chunk whose compressed stream is cut short is left as raw bytes
    /// (the `mcap` crate's sans-IO reader loops forever on one: this parse
    /// once hung the fuzzer's mutator, outside the watchdog's reach).
    #[test]
    fn a_cut_compressed_stream_is_kept_raw_and_a_whole_one_inflates() {
        let records = [op::MESSAGE].iter().copied().chain(30u64.to_le_bytes()).chain([7; 30]).collect::<Vec<u8>>();
        for compression in ["zstd", "lz4", ""] {
            let chunk = Chunk { start: 1, end: 2, had_crc: true, compression: compression.into(), records: vec![] };
            let body = chunk_body(&chunk, &records);
            let whole = inflate(&body).expect("a whole chunk inflates");
            assert_eq!(whole.records, vec![(op::MESSAGE, vec![7; 30])], "{compression}");
            // Drop the stream's last 5 bytes; the lengths are fixed to match.
            let name_end = 32 + compression.len();
            let mut cut = body[..body.len() - 5].to_vec();
            let data_len = (body.len() - name_end - 8 - 5) as u64;
            cut[name_end..name_end + 8].copy_from_slice(&data_len.to_le_bytes());
            assert!(inflate(&cut).is_none(), "{compression}");
            let mut file = MAGIC.to_vec();
            file.push(op::CHUNK);
            file.extend_from_slice(&(cut.len() as u64).to_le_bytes());
            file.extend_from_slice(&cut);
            let parsed = parse(&file).expect("parses");
            assert!(matches!(parsed.records[..], [Top::Raw { opcode: op::CHUNK, .. }]), "{compression}");
        }
    }

    #[test]
    fn crc_and_xxh32_match_reference_values() {
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
        assert_eq!(xxh32(b"", 0), 0x02cc_5d05);
        assert_eq!(xxh32(b"abc", 0), 0x32d1_53ff);
        assert_eq!(xxh32(b"Nobody inspects the spammish repetition", 0), 0xe229_3b2f);
    }
}
