//! ROS 1 bags (format 2.0, what `rosbag record` writes), read by byte range.
//!
//! A bag is the line `#ROSBAG V2.0`, a bag header record (where the index
//! starts, how many connections and chunks), the chunks (each followed by
//! its index data records) and, from `index_pos` to the end, the index: one
//! connection record per connection (topic, type, md5sum, definition) and
//! one chunk info record per chunk (its position, time span and messages per
//! connection). Opening reads the header and the index, nothing else, so a
//! 100 GB bag opens in two reads.
//!
//! A chunk is read in one range, from its position to the next chunk's,
//! inflated (`none`, `bz2`, `lz4`: roslz4 writes LZ4 frames) and turned into
//! MCAP message records, so that the chunk cache, `verify` and the recovery
//! report are the MCAP ones. Messages are merged across chunks in log-time
//! order by [`BagMessages`] (the `mcap` crate's indexed reader needs every
//! chunk's inflated size up front, which a bag's index does not give).
//!
//! A bag without a usable index (`index_pos` 0: the recorder was killed, what
//! `rosbag reindex` is for) is scanned record by record; every complete chunk
//! is kept and the scan says how much was recovered.
//!
//! Connections are unified by topic, type and md5sum: several connections on
//! one topic (two publishers, a recorder restarted) are one channel.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap};
use std::sync::Arc;

use mcap::records::op;

use super::chunk::{ChunkCache, ChunkFault};
use super::{
    chunk, Access, ByteSource, ChannelInfo, ChunkLocation, Container, MessageFilter, RawMessage, Recording,
    RecordingError, ScanReport,
};

/// The line every ROS 1 bag of format 2.0 starts with.
pub const ROS1_MAGIC: &[u8; 13] = b"#ROSBAG V2.0\n";

/// Record opcodes of format 2.0.
mod opcode {
    pub const MESSAGE_DATA: u8 = 0x02;
    pub const BAG_HEADER: u8 = 0x03;
    pub const INDEX_DATA: u8 = 0x04;
    pub const CHUNK: u8 = 0x05;
    pub const CHUNK_INFO: u8 = 0x06;
    pub const CONNECTION: u8 = 0x07;
}

/// Largest record header rovmap reads (connection headers hold message
/// definitions, a few KB; anything near this is corrupt).
const MAX_HEADER_BYTES: u32 = 16 << 20;
/// Largest index (connections and chunk infos) read at open: a 100 GB bag of
/// 768 KB chunks has about 30 MB.
const MAX_INDEX_BYTES: u64 = 1 << 30;

/// Largest chunk record rovmap reads (its compressed data; 1 GiB inflated is
/// the inflater's own limit).
const MAX_CHUNK_SPAN: u64 = 1 << 30;

/// Bag connection id -> the recording's channel id.
pub(crate) type ConnectionMap = BTreeMap<u32, u16>;

/// A record header's fields (`name=value`, values binary).
#[derive(Debug, Default)]
struct Fields(Vec<(String, Vec<u8>)>);

impl Fields {
    fn parse(mut bytes: &[u8]) -> Result<Fields, String> {
        let mut fields = Vec::new();
        while !bytes.is_empty() {
            let Some((len, rest)) = bytes.split_first_chunk::<4>() else {
                return Err("a header field's length is cut short".into());
            };
            let len = u32::from_le_bytes(*len) as usize;
            if len > rest.len() {
                return Err(format!("a header field claims {len} bytes, {} remain", rest.len()));
            }
            let (field, rest) = rest.split_at(len);
            let eq = field.iter().position(|&b| b == b'=').ok_or("a header field has no `=`")?;
            fields.push((String::from_utf8_lossy(&field[..eq]).into_owned(), field[eq + 1..].to_vec()));
            bytes = rest;
        }
        Ok(Fields(fields))
    }

    fn get(&self, name: &str) -> Option<&[u8]> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }

    fn fixed<const N: usize>(&self, name: &str) -> Result<[u8; N], String> {
        let value = self.get(name).ok_or_else(|| format!("no `{name}` field"))?;
        value.try_into().map_err(|_| format!("`{name}` is {} bytes, not {N}", value.len()))
    }

    fn op(&self) -> Result<u8, String> {
        Ok(self.fixed::<1>("op")?[0])
    }

    fn u32(&self, name: &str) -> Result<u32, String> {
        self.fixed(name).map(u32::from_le_bytes)
    }

    fn u64(&self, name: &str) -> Result<u64, String> {
        self.fixed(name).map(u64::from_le_bytes)
    }

    /// A ROS time (seconds, then nanoseconds, both u32) as nanoseconds.
    fn time(&self, name: &str) -> Result<u64, String> {
        self.fixed::<8>(name).map(|b| ros_time_nanos(&b))
    }

    fn text(&self, name: &str) -> Option<String> {
        self.get(name).map(|v| String::from_utf8_lossy(v).into_owned())
    }
}

fn ros_time_nanos(b: &[u8; 8]) -> u64 {
    let secs = u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64;
    let nanos = u32::from_le_bytes([b[4], b[5], b[6], b[7]]) as u64;
    secs * 1_000_000_000 + nanos
}

/// Splits bag bytes into records: `(header fields, data)`. Stops at the first
/// record whose framing breaks, with the byte it starts at.
fn records(bytes: &[u8]) -> impl Iterator<Item = Result<(Fields, &[u8]), (usize, String)>> {
    let mut at = 0usize;
    let mut broken = false;
    std::iter::from_fn(move || {
        if broken || at >= bytes.len() {
            return None;
        }
        let record = frame(&bytes[at..]).and_then(|(header, data, len)| Ok((Fields::parse(header)?, data, len)));
        match record {
            Ok((fields, data, len)) => {
                at += len;
                Some(Ok((fields, data)))
            }
            Err(reason) => {
                broken = true;
                Some(Err((at, reason)))
            }
        }
    })
}

/// One record's header and data at the start of `bytes`, and its length.
fn frame(bytes: &[u8]) -> Result<(&[u8], &[u8], usize), String> {
    let len_at = |at: usize| -> Result<usize, String> {
        let b = bytes.get(at..at + 4).ok_or("the record is cut short")?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let header_len = len_at(0)?;
    let data_len_at = 4usize.checked_add(header_len).ok_or("header length overflows")?;
    let data_len = len_at(data_len_at)?;
    let end = data_len_at.checked_add(4 + data_len).ok_or("data length overflows")?;
    if end > bytes.len() {
        return Err(format!("the record's {data_len} data bytes run past the {} there are", bytes.len()));
    }
    Ok((&bytes[4..data_len_at], &bytes[data_len_at + 4..end], end))
}

/// One connection: what its connection record says.
#[derive(Clone, Debug)]
struct Connection {
    topic: String,
    type_name: String,
    md5sum: String,
    definition: Vec<u8>,
    latching: bool,
    callerid: Option<String>,
}

fn connection(fields: &Fields, data: &[u8]) -> Result<(u32, Connection), String> {
    let conn = fields.u32("conn")?;
    let header = Fields::parse(data).map_err(|e| format!("connection {conn}'s header: {e}"))?;
    let topic =
        header.text("topic").or_else(|| fields.text("topic")).ok_or(format!("connection {conn} has no topic"))?;
    Ok((
        conn,
        Connection {
            topic,
            type_name: header.text("type").unwrap_or_default(),
            md5sum: header.text("md5sum").unwrap_or_default(),
            definition: header.get("message_definition").unwrap_or_default().to_vec(),
            latching: header.get("latching").is_some_and(|v| v == b"1"),
            callerid: header.text("callerid"),
        },
    ))
}

/// A chunk as the index (or a scan) describes it.
#[derive(Clone, Debug)]
struct ChunkEntry {
    position: u64,
    /// Bytes from `position` that hold the chunk record (and, from the index,
    /// the index data records after it).
    span: u64,
    start_nanos: u64,
    end_nanos: u64,
    /// Messages per connection.
    counts: BTreeMap<u32, u64>,
}

/// Opens a ROS 1 bag: its index if it has a usable one, else a scan.
pub(crate) fn open(
    source: &mut dyn ByteSource,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Recording, RecordingError> {
    let (header_end, index_pos) = bag_header(source)?;
    match read_index(source, header_end, index_pos) {
        Ok((connections, chunks)) => Ok(recording(source, connections, chunks)),
        Err(reason) => scan(source, header_end, reason, progress),
    }
}

/// The bag header record after the magic: where it ends and `index_pos`.
fn bag_header(source: &mut dyn ByteSource) -> Result<(u64, u64), RecordingError> {
    let at = ROS1_MAGIC.len() as u64;
    let bad = |reason: String| RecordingError::BadRecord {
        offset: at,
        reason: format!("the ROS 1 bag's header record: {reason}"),
    };
    let head = read_record_header(source, at).map_err(|e| bad(e.reason))?;
    if head.fields.op().map_err(bad)? != opcode::BAG_HEADER {
        return Err(bad("not a bag header record".into()));
    }
    Ok((head.end, head.fields.u64("index_pos").map_err(bad)?))
}

/// The header of the record at `offset`, or why it cannot be read.
struct RecordHead {
    fields: Fields,
    /// Where its data starts.
    data_at: u64,
    /// Where the record ends.
    end: u64,
}

/// Why a record header could not be read; `past_end` when the record runs
/// past the end of the file (a file cut off mid-record).
struct HeadError {
    reason: String,
    past_end: bool,
}

/// Reads the header of the record at `offset`.
fn read_record_header(source: &mut dyn ByteSource, offset: u64) -> Result<RecordHead, HeadError> {
    let size = source.size();
    let past_end = |reason: String| HeadError { reason, past_end: true };
    let read_u32 = |source: &mut dyn ByteSource, at: u64| -> Result<u32, HeadError> {
        let b = source.read_vec_at(at, 4).map_err(|e| past_end(e.to_string()))?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let header_len = read_u32(source, offset)?;
    if header_len > MAX_HEADER_BYTES {
        return Err(HeadError {
            reason: format!("a {header_len}-byte header (limit {MAX_HEADER_BYTES})"),
            past_end: false,
        });
    }
    if offset + 8 + header_len as u64 > size {
        return Err(past_end(format!("its {header_len}-byte header runs past the end of the {size}-byte file")));
    }
    let header = source.read_vec_at(offset + 4, header_len as usize).map_err(|e| past_end(e.to_string()))?;
    let data_at = offset + 8 + header_len as u64;
    let data_len = read_u32(source, data_at - 4)?;
    let end = data_at + data_len as u64;
    if end > size {
        return Err(past_end(format!("its {data_len} data bytes run past the end of the {size}-byte file")));
    }
    let fields = Fields::parse(&header).map_err(|reason| HeadError { reason, past_end: false })?;
    Ok(RecordHead { fields, data_at, end })
}

/// The connections and chunks the index at `index_pos` lists, or why it cannot be used.
fn read_index(
    source: &mut dyn ByteSource,
    header_end: u64,
    index_pos: u64,
) -> Result<(BTreeMap<u32, Connection>, Vec<ChunkEntry>), String> {
    let size = source.size();
    if index_pos == 0 {
        return Err("the bag header's index position is 0: the recorder did not close the bag".into());
    }
    if index_pos < header_end || index_pos >= size {
        return Err(format!("the bag header's index position {index_pos} is outside the {size}-byte file"));
    }
    if size - index_pos > MAX_INDEX_BYTES {
        return Err(format!("the index is {} bytes (limit {MAX_INDEX_BYTES})", size - index_pos));
    }
    let index = source.read_vec_at(index_pos, (size - index_pos) as usize).map_err(|e| e.to_string())?;
    let mut connections = BTreeMap::new();
    let mut chunks = Vec::new();
    for record in records(&index) {
        let (fields, data) =
            record.map_err(|(at, why)| format!("index record at byte {}: {why}", index_pos + at as u64))?;
        match fields.op()? {
            opcode::CONNECTION => {
                let (conn, c) = connection(&fields, data)?;
                connections.insert(conn, c);
            }
            opcode::CHUNK_INFO => {
                let mut counts = BTreeMap::new();
                for pair in data.chunks_exact(8) {
                    let conn = u32::from_le_bytes([pair[0], pair[1], pair[2], pair[3]]);
                    *counts.entry(conn).or_insert(0) += u32::from_le_bytes([pair[4], pair[5], pair[6], pair[7]]) as u64;
                }
                chunks.push(ChunkEntry {
                    position: fields.u64("chunk_pos")?,
                    span: 0,
                    start_nanos: fields.time("start_time")?,
                    end_nanos: fields.time("end_time")?,
                    counts,
                });
            }
            _ => {}
        }
    }
    chunks.sort_by_key(|c| c.position);
    // Each chunk runs to the next one (its index data records in between), the last to the index.
    let ends: Vec<u64> = chunks.iter().skip(1).map(|c| c.position).chain([index_pos]).collect();
    for (chunk, end) in chunks.iter_mut().zip(ends) {
        if chunk.position < header_end || chunk.position >= end {
            return Err(format!("a chunk info points at byte {}, outside the data section", chunk.position));
        }
        chunk.span = end - chunk.position;
        if let Some(conn) = chunk.counts.keys().find(|c| !connections.contains_key(c)) {
            return Err(format!(
                "the chunk at byte {} has messages of connection {conn}, which the index lacks",
                chunk.position
            ));
        }
    }
    Ok((connections, chunks))
}

/// The [`Recording`] of these connections and chunks, as read from an index.
fn recording(source: &dyn ByteSource, connections: BTreeMap<u32, Connection>, chunks: Vec<ChunkEntry>) -> Recording {
    // Connections unified by topic, type and md5sum, numbered in order of first appearance.
    let mut map = ConnectionMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut warnings = Vec::new();
    // Each definition checked against its md5sum, as ROS's subscribers do:
    // a recorder that stored another definition than the publisher's makes
    // the bytes decode as the wrong layout.
    let mut checked = BTreeSet::new();
    for c in connections.values() {
        if !checked.insert((c.type_name.clone(), c.md5sum.clone(), c.definition.clone())) || c.md5sum == "*" {
            continue;
        }
        let definition = String::from_utf8_lossy(&c.definition);
        match crate::decode::ros1_md5::ros1_md5sum(&c.type_name, &definition) {
            Ok(md5) if md5 == c.md5sum => {}
            Ok(md5) => warnings.push(format!(
                "topic `{}` ({}): the connection's md5sum {} is not its definition's ({md5}): its messages may not decode as recorded",
                c.topic, c.type_name, c.md5sum
            )),
            Err(e) => warnings.push(format!("topic `{}` ({}): its md5sum cannot be checked: {e}", c.topic, c.type_name)),
        }
    }
    for (conn, c) in &connections {
        let same = channels.values().find(|ch| {
            ch.topic == c.topic && ch.schema_name == c.type_name && ch.metadata.get("md5sum") == Some(&c.md5sum)
        });
        let id = match same {
            Some(ch) => ch.id,
            None => {
                if channels.values().any(|ch| ch.topic == c.topic) {
                    warnings.push(format!(
                        "topic `{}` has connections of different types or definitions; each is its own channel",
                        c.topic
                    ));
                }
                let id = channels.len() as u16 + 1;
                let mut metadata = BTreeMap::from([("md5sum".to_string(), c.md5sum.clone())]);
                if c.latching {
                    metadata.insert("latching".into(), "1".into());
                }
                if let Some(callerid) = &c.callerid {
                    metadata.insert("callerid".into(), callerid.clone());
                }
                channels.insert(
                    id,
                    ChannelInfo {
                        id,
                        topic: c.topic.clone(),
                        message_encoding: "ros1".into(),
                        schema_name: c.type_name.clone(),
                        schema_encoding: "ros1msg".into(),
                        schema_data: Arc::from(&c.definition[..]),
                        metadata,
                        message_count: Some(0),
                    },
                );
                id
            }
        };
        map.insert(*conn, id);
    }
    let map = Arc::new(map);
    let mut message_count = 0;
    let locations: Vec<ChunkLocation> = chunks
        .iter()
        .map(|chunk| {
            let mut offsets = BTreeMap::new();
            for (conn, n) in &chunk.counts {
                if let Some(ch) = map.get(conn).and_then(|id| channels.get_mut(id)) {
                    *ch.message_count.get_or_insert(0) += n;
                    offsets.insert(ch.id, 0);
                }
                message_count += n;
            }
            ChunkLocation {
                record_offset: chunk.position,
                record_len: chunk.span,
                is_chunk: true,
                summary_index: mcap::records::ChunkIndex {
                    message_start_time: chunk.start_nanos,
                    message_end_time: chunk.end_nanos,
                    chunk_start_offset: chunk.position,
                    chunk_length: chunk.span,
                    message_index_offsets: offsets,
                    message_index_length: 0,
                    compression: String::new(),
                    compressed_size: 0,
                    uncompressed_size: 0,
                },
                channel_map: None,
                bag_connections: Some(map.clone()),
            }
        })
        .collect();
    let start_nanos = chunks.iter().map(|c| c.start_nanos).min().unwrap_or(0);
    let end_nanos = chunks.iter().map(|c| c.end_nanos).max().unwrap_or(0);
    Recording {
        size_bytes: source.size(),
        channels,
        start_nanos,
        end_nanos,
        message_count,
        metadata: Vec::new(),
        access: Access::Indexed,
        warnings,
        max_decoded_message_bytes: crate::decode::MAX_DECODED_MESSAGE_BYTES,
        container: Container::Ros1Bag,
        chunks: locations,
    }
}

/// The bag names its compression `none`; rovmap's inflater, as MCAP, ``.
fn compression_name(bag: &[u8]) -> Result<&'static str, String> {
    match bag {
        b"none" => Ok(""),
        b"lz4" => Ok("lz4"),
        b"bz2" => Ok("bz2"),
        other => {
            Err(format!("unsupported compression `{}` (supported: none, bz2, lz4)", String::from_utf8_lossy(other)))
        }
    }
}

/// A chunk record's inflated records (bag records): an uncompressed
/// chunk's own bytes (`rosbag record`'s default), not a copy of them.
fn inflate_chunk<'a>(fields: &Fields, data: &'a [u8]) -> Result<std::borrow::Cow<'a, [u8]>, String> {
    let compression = compression_name(fields.get("compression").unwrap_or(b"none"))?;
    let size = fields.u32("size")? as u64;
    if compression == "none" && size == data.len() as u64 {
        return Ok(std::borrow::Cow::Borrowed(data));
    }
    chunk::inflate_exactly(compression, data, size).map(std::borrow::Cow::Owned)
}

/// Reads and inflates the chunk at `location` into MCAP message records
/// (channel ids through `connections`, log and publish time the bag's time).
pub(crate) fn load_chunk(
    source: &mut dyn ByteSource,
    location: &ChunkLocation,
    connections: &ConnectionMap,
    buffers: &mut chunk::ChunkBuffers,
) -> Result<chunk::Inflated, ChunkFault> {
    // The span runs to the next chunk the index names: one read, unless the
    // index puts the next chunk implausibly far (then the record alone).
    let len = if location.record_len <= MAX_CHUNK_SPAN {
        location.record_len
    } else {
        let head = read_record_header(source, location.record_offset).map_err(|e| ChunkFault::Contradicts(e.reason))?;
        head.end - location.record_offset
    };
    if len > MAX_CHUNK_SPAN {
        return Err(ChunkFault::Damaged(format!("the chunk record is {len} bytes (limit {MAX_CHUNK_SPAN})")));
    }
    let bytes = &mut buffers.read;
    bytes.clear();
    bytes.resize(len as usize, 0);
    source.read_exact_at(location.record_offset, bytes).map_err(|e| ChunkFault::Damaged(e.to_string()))?;
    let (header, data, _) = frame(bytes).map_err(ChunkFault::Contradicts)?;
    let fields = Fields::parse(header).map_err(ChunkFault::Contradicts)?;
    if fields.op().map_err(ChunkFault::Contradicts)? != opcode::CHUNK {
        return Err(ChunkFault::Contradicts("the index points at a record that is not a chunk".into()));
    }
    let inflated = inflate_chunk(&fields, data).map_err(ChunkFault::Damaged)?;
    let mut out = std::mem::take(&mut buffers.records);
    out.clear();
    out.reserve(inflated.len());
    let mut damage = None;
    let mut unknown = BTreeSet::new();
    for record in records(&inflated) {
        let (fields, data) = match record {
            Ok(r) => r,
            Err((at, why)) => {
                damage =
                    Some(format!("record at byte {at} of the inflated chunk: {why}; the messages before it were read"));
                break;
            }
        };
        if fields.op() != Ok(opcode::MESSAGE_DATA) {
            continue; // connection records (also in the index)
        }
        let (Ok(conn), Ok(time)) = (fields.u32("conn"), fields.time("time")) else {
            damage = Some("a message record without `conn` or `time`".into());
            continue;
        };
        let Some(&channel) = connections.get(&conn) else {
            unknown.insert(conn);
            continue;
        };
        push_message_record(&mut out, channel, time, data);
    }
    if !unknown.is_empty() {
        let list: Vec<String> = unknown.iter().map(u32::to_string).collect();
        let said = format!("messages of connection(s) {} the index does not list were skipped", list.join(", "));
        damage = Some(damage.map_or(said.clone(), |d| format!("{d}; {said}")));
    }
    Ok(chunk::Inflated { records: out, damage })
}

/// Appends an MCAP message record.
fn push_message_record(out: &mut Vec<u8>, channel: u16, time: u64, data: &[u8]) {
    out.push(op::MESSAGE);
    out.extend_from_slice(&((2 + 4 + 8 + 8 + data.len()) as u64).to_le_bytes());
    out.extend_from_slice(&channel.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&time.to_le_bytes());
    out.extend_from_slice(&time.to_le_bytes());
    out.extend_from_slice(data);
}

/// A bag read record by record from `header_end`, for lack of a usable index.
fn scan(
    source: &mut dyn ByteSource,
    header_end: u64,
    reason: String,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Recording, RecordingError> {
    let size = source.size();
    let mut connections = BTreeMap::new();
    let mut chunks = Vec::new();
    let mut warnings = Vec::new();
    let (mut at, mut stopped, mut truncated) = (header_end, None, false);
    while at < size {
        let RecordHead { fields, data_at, end } = match read_record_header(source, at) {
            Ok(head) => head,
            Err(e) => {
                truncated = e.past_end;
                stopped = Some(format!("record at byte {at}: {}", e.reason));
                break;
            }
        };
        match fields.op() {
            Ok(opcode::CHUNK) => {
                let data = source.read_vec_at(data_at, (end - data_at) as usize)?;
                match inflate_chunk(&fields, &data) {
                    Ok(inflated) => {
                        let mut entry = ChunkEntry {
                            position: at,
                            span: end - at,
                            start_nanos: u64::MAX,
                            end_nanos: 0,
                            counts: BTreeMap::new(),
                        };
                        for record in records(&inflated) {
                            let Ok((inner, data)) = record else { break };
                            match inner.op() {
                                Ok(opcode::CONNECTION) => {
                                    if let Ok((conn, c)) = connection(&inner, data) {
                                        connections.entry(conn).or_insert(c);
                                    }
                                }
                                Ok(opcode::MESSAGE_DATA) => {
                                    if let (Ok(conn), Ok(time)) = (inner.u32("conn"), inner.time("time")) {
                                        *entry.counts.entry(conn).or_insert(0) += 1;
                                        entry.start_nanos = entry.start_nanos.min(time);
                                        entry.end_nanos = entry.end_nanos.max(time);
                                    }
                                }
                                _ => {}
                            }
                        }
                        if !entry.counts.is_empty() {
                            chunks.push(entry);
                        }
                    }
                    Err(why) => warnings.push(format!("chunk at byte {at}: {why}; skipped")),
                }
            }
            Ok(opcode::CONNECTION) => {
                let data = source.read_vec_at(data_at, (end - data_at) as usize)?;
                if let Ok((conn, c)) = connection(&fields, &data) {
                    connections.entry(conn).or_insert(c);
                }
            }
            Ok(opcode::INDEX_DATA | opcode::CHUNK_INFO | opcode::BAG_HEADER) => {}
            Ok(other) => warnings.push(format!("record at byte {at} has unknown opcode {other:#04x}; skipped")),
            Err(why) => {
                stopped = Some(format!("record at byte {at}: {why}"));
                break;
            }
        }
        at = end;
        progress(at, size);
    }
    // Messages of connections never seen cannot be decoded (reading them says so).
    for chunk in &mut chunks {
        chunk.counts.retain(|conn, _| connections.contains_key(conn));
    }
    chunks.retain(|c| !c.counts.is_empty());
    let mut recording = recording(&*source, connections, chunks);
    let report = ScanReport {
        reason,
        file_bytes: size,
        recovered_bytes: at,
        chunks: recording.chunks.len(),
        messages: recording.message_count,
        stopped,
        cut_off: truncated,
    };
    recording.access = Access::Scanned(report);
    recording.warnings.extend(warnings);
    Ok(recording)
}

/// A message waiting to be yielded, ordered by log time, then by the order
/// chunks were read and messages found in them.
#[derive(Debug)]
struct Pending {
    log_time: u64,
    order: u64,
    message: RawMessage,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        (self.log_time, self.order) == (other.log_time, other.order)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.log_time, self.order).cmp(&(other.log_time, other.order))
    }
}

/// A bag's messages in log-time order: chunks are read by their start time,
/// a chunk only once every message before its start has been yielded, so
/// memory holds the chunks that overlap in time (one, in a recorded bag).
/// A chunk that cannot be read yields one [`RecordingError::BadChunk`] and
/// reading goes on.
pub(crate) struct BagMessages<'a> {
    recording: &'a Recording,
    source: &'a mut dyn ByteSource,
    cache: Option<&'a mut ChunkCache>,
    filter: MessageFilter,
    channels: Option<BTreeSet<u16>>,
    /// Chunk numbers to read, by start time.
    queue: Vec<usize>,
    next_chunk: usize,
    pending: BinaryHeap<Reverse<Pending>>,
    found: u64,
    /// Kept from chunk to chunk ([`chunk::ChunkBuffers`]).
    buffers: chunk::ChunkBuffers,
}

impl<'a> BagMessages<'a> {
    pub(crate) fn new(
        recording: &'a Recording,
        source: &'a mut dyn ByteSource,
        filter: MessageFilter,
        cache: Option<&'a mut ChunkCache>,
    ) -> Self {
        let channels: Option<BTreeSet<u16>> = filter
            .topics
            .as_ref()
            .map(|topics| recording.channels.values().filter(|c| topics.contains(&c.topic)).map(|c| c.id).collect());
        let (start, end) = (filter.start_nanos.unwrap_or(0), filter.end_nanos.unwrap_or(u64::MAX));
        let mut queue: Vec<usize> = (recording.chunks.iter().enumerate())
            .filter(|(_, c)| {
                let index = &c.summary_index;
                let wanted =
                    channels.as_ref().is_none_or(|set| index.message_index_offsets.keys().any(|id| set.contains(id)));
                wanted && index.message_end_time >= start && index.message_start_time < end
            })
            .map(|(i, _)| i)
            .collect();
        queue.sort_by_key(|&i| (recording.chunks[i].summary_index.message_start_time, i));
        BagMessages {
            recording,
            source,
            cache,
            filter,
            channels,
            queue,
            next_chunk: 0,
            pending: BinaryHeap::new(),
            found: 0,
            buffers: chunk::ChunkBuffers::default(),
        }
    }

    /// Reads chunk `number` into `pending`; a chunk read in part is said as an error.
    fn load(&mut self, number: usize) -> Result<(), RecordingError> {
        let location = &self.recording.chunks[number];
        let bad = |reason: String| RecordingError::BadChunk { offset: location.record_offset, reason };
        let cached = self.cache.as_mut().and_then(|c| c.get(number));
        let (records, damage) = match cached {
            Some(records) => (records, None),
            None => {
                let connections =
                    location.bag_connections.as_ref().ok_or_else(|| bad("not a ROS 1 bag's chunk".into()))?;
                let chunk::Inflated { mut records, damage } =
                    load_chunk(self.source, location, connections, &mut self.buffers)
                        .map_err(|f| bad(f.to_string()))?;
                // Renumbered to the recording's channels when the bag is split.
                if let Some(map) = &location.channel_map {
                    super::parts::renumber_channels(&mut records, map).map_err(bad)?;
                }
                let records = Arc::new(records);
                if let Some(cache) = self.cache.as_mut() {
                    cache.put(number, records.clone());
                }
                (records, damage)
            }
        };
        let (start, end) = (self.filter.start_nanos.unwrap_or(0), self.filter.end_nanos.unwrap_or(u64::MAX));
        for record in chunk::records(&records) {
            let Ok((op::MESSAGE, body)) = record else { continue };
            let Some(message) = message_of(body) else { continue };
            let wanted = self.channels.as_ref().is_none_or(|set| set.contains(&message.channel_id));
            if wanted && message.log_time >= start && message.log_time < end {
                self.found += 1;
                self.pending.push(Reverse(Pending { log_time: message.log_time, order: self.found, message }));
            }
        }
        // Not kept by a cache: its buffer serves the next chunk.
        if let Ok(buffer) = Arc::try_unwrap(records) {
            self.buffers.records = buffer;
        }
        match damage {
            Some(reason) => Err(bad(reason)),
            None => Ok(()),
        }
    }
}

/// A message record's body as a [`RawMessage`].
fn message_of(body: &[u8]) -> Option<RawMessage> {
    let channel_id = u16::from_le_bytes(body.get(0..2)?.try_into().ok()?);
    let sequence = u32::from_le_bytes(body.get(2..6)?.try_into().ok()?);
    let log_time = u64::from_le_bytes(body.get(6..14)?.try_into().ok()?);
    let publish_time = u64::from_le_bytes(body.get(14..22)?.try_into().ok()?);
    Some(RawMessage { channel_id, sequence, log_time, publish_time, data: body[22..].to_vec() })
}

impl Iterator for BagMessages<'_> {
    type Item = Result<RawMessage, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(&number) = self.queue.get(self.next_chunk) {
            let starts = self.recording.chunks[number].summary_index.message_start_time;
            if self.pending.peek().is_some_and(|Reverse(p)| p.log_time < starts) {
                break;
            }
            self.next_chunk += 1;
            if let Err(e) = self.load(number) {
                return Some(Err(e));
            }
        }
        self.pending.pop().map(|Reverse(p)| Ok(p.message))
    }
}

/// How a [`BagWriter`] compresses its chunks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BagCompression {
    /// `none`.
    None,
    /// `bz2`.
    Bz2,
    /// `lz4` (LZ4 frames, as roslz4 writes them).
    Lz4,
}

/// A connection a [`BagWriter`] writes messages on.
#[derive(Clone, Debug)]
pub struct BagConnection {
    /// Topic.
    pub topic: String,
    /// ROS 1 type, e.g. `sensor_msgs/Imu`.
    pub type_name: String,
    /// The type's md5sum, as `rosmsg md5` gives it.
    pub md5sum: String,
    /// The full definition (the type's, then each dependency after a `===` line).
    pub message_definition: String,
    /// A latched topic (`/tf_static`).
    pub latching: bool,
}

/// Writes a ROS 1 bag (format 2.0) as `rosbag record` lays it out: the
/// 4096-byte bag header rewritten at the end, chunks of about `chunk_bytes`
/// each followed by their index data, then connections and chunk infos.
/// Into any `Write + Seek` (a file for the simulator, memory for tests).
pub struct BagWriter<W: std::io::Write + std::io::Seek> {
    out: W,
    compression: BagCompression,
    chunk_bytes: usize,
    connections: Vec<BagConnection>,
    /// Records of the chunk being filled, uncompressed.
    chunk: Vec<u8>,
    /// Connections already written into the current chunk.
    in_chunk: BTreeSet<u32>,
    /// (time, offset in the chunk) per connection of the current chunk.
    index: BTreeMap<u32, Vec<(u64, u32)>>,
    infos: Vec<ChunkEntry>,
}

fn field(out: &mut Vec<u8>, name: &str, value: &[u8]) {
    out.extend_from_slice(&((name.len() + 1 + value.len()) as u32).to_le_bytes());
    out.extend_from_slice(name.as_bytes());
    out.push(b'=');
    out.extend_from_slice(value);
}

fn ros_time(nanos: u64) -> [u8; 8] {
    let mut b = [0u8; 8];
    b[..4].copy_from_slice(&((nanos / 1_000_000_000) as u32).to_le_bytes());
    b[4..].copy_from_slice(&((nanos % 1_000_000_000) as u32).to_le_bytes());
    b
}

fn record(out: &mut Vec<u8>, header: &[u8], data: &[u8]) {
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

/// The bag header record, padded (in its data) to 4096 bytes in all.
fn bag_header_record(index_pos: u64, conn_count: u32, chunk_count: u32) -> Vec<u8> {
    let mut header = Vec::new();
    field(&mut header, "op", &[opcode::BAG_HEADER]);
    field(&mut header, "index_pos", &index_pos.to_le_bytes());
    field(&mut header, "conn_count", &conn_count.to_le_bytes());
    field(&mut header, "chunk_count", &chunk_count.to_le_bytes());
    let padding = vec![b' '; 4096 - 8 - header.len()];
    let mut out = Vec::new();
    record(&mut out, &header, &padding);
    out
}

fn connection_record(out: &mut Vec<u8>, conn: u32, c: &BagConnection) {
    let mut header = Vec::new();
    field(&mut header, "op", &[opcode::CONNECTION]);
    field(&mut header, "conn", &conn.to_le_bytes());
    field(&mut header, "topic", c.topic.as_bytes());
    let mut data = Vec::new();
    field(&mut data, "topic", c.topic.as_bytes());
    field(&mut data, "type", c.type_name.as_bytes());
    field(&mut data, "md5sum", c.md5sum.as_bytes());
    field(&mut data, "message_definition", c.message_definition.as_bytes());
    field(&mut data, "callerid", b"/rovmap_sim");
    if c.latching {
        field(&mut data, "latching", b"1");
    }
    record(out, &header, &data);
}

impl<W: std::io::Write + std::io::Seek> BagWriter<W> {
    /// Starts a bag in `out`.
    pub fn new(mut out: W, compression: BagCompression, chunk_bytes: usize) -> std::io::Result<Self> {
        out.write_all(ROS1_MAGIC)?;
        out.write_all(&bag_header_record(0, 0, 0))?;
        Ok(BagWriter {
            out,
            compression,
            chunk_bytes,
            connections: Vec::new(),
            chunk: Vec::new(),
            in_chunk: BTreeSet::new(),
            index: BTreeMap::new(),
            infos: Vec::new(),
        })
    }

    /// Adds a connection; returns its id for [`write`](Self::write).
    pub fn add_connection(&mut self, connection: BagConnection) -> u32 {
        self.connections.push(connection);
        self.connections.len() as u32 - 1
    }

    /// Writes one message (already serialised in ROS 1's encoding) received at `time_nanos`.
    pub fn write(&mut self, conn: u32, time_nanos: u64, data: &[u8]) -> std::io::Result<()> {
        let c = self.connections.get(conn as usize).ok_or_else(|| std::io::Error::other("unknown connection"))?;
        if self.in_chunk.insert(conn) {
            connection_record(&mut self.chunk, conn, c);
        }
        let offset = self.chunk.len() as u32;
        let mut header = Vec::new();
        field(&mut header, "op", &[opcode::MESSAGE_DATA]);
        field(&mut header, "conn", &conn.to_le_bytes());
        field(&mut header, "time", &ros_time(time_nanos));
        record(&mut self.chunk, &header, data);
        self.index.entry(conn).or_default().push((time_nanos, offset));
        if self.chunk.len() >= self.chunk_bytes {
            self.flush_chunk()?;
        }
        Ok(())
    }

    fn flush_chunk(&mut self) -> std::io::Result<()> {
        if self.index.is_empty() {
            return Ok(());
        }
        let (name, data): (&[u8], Vec<u8>) = match self.compression {
            BagCompression::None => (b"none", std::mem::take(&mut self.chunk)),
            BagCompression::Lz4 => {
                let mut encoder = lz4_flex::frame::FrameEncoder::new(Vec::new());
                std::io::Write::write_all(&mut encoder, &self.chunk)?;
                (b"lz4", encoder.finish().map_err(std::io::Error::other)?)
            }
            BagCompression::Bz2 => {
                let mut encoder = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
                std::io::Write::write_all(&mut encoder, &self.chunk)?;
                (b"bz2", encoder.finish()?)
            }
        };
        let size = if self.compression == BagCompression::None { data.len() } else { self.chunk.len() };
        let position = self.out.stream_position()?;
        let mut out = Vec::new();
        let mut header = Vec::new();
        field(&mut header, "op", &[opcode::CHUNK]);
        field(&mut header, "compression", name);
        field(&mut header, "size", &(size as u32).to_le_bytes());
        record(&mut out, &header, &data);
        let mut entry = ChunkEntry { position, span: 0, start_nanos: u64::MAX, end_nanos: 0, counts: BTreeMap::new() };
        for (conn, entries) in std::mem::take(&mut self.index) {
            let mut header = Vec::new();
            field(&mut header, "op", &[opcode::INDEX_DATA]);
            field(&mut header, "ver", &1u32.to_le_bytes());
            field(&mut header, "conn", &conn.to_le_bytes());
            field(&mut header, "count", &(entries.len() as u32).to_le_bytes());
            let mut data = Vec::new();
            for (time, offset) in &entries {
                data.extend_from_slice(&ros_time(*time));
                data.extend_from_slice(&offset.to_le_bytes());
                entry.start_nanos = entry.start_nanos.min(*time);
                entry.end_nanos = entry.end_nanos.max(*time);
            }
            record(&mut out, &header, &data);
            entry.counts.insert(conn, entries.len() as u64);
        }
        self.out.write_all(&out)?;
        self.infos.push(entry);
        self.chunk.clear();
        self.in_chunk.clear();
        Ok(())
    }

    /// Writes the last chunk and the index, rewrites the bag header, and
    /// returns the output.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.flush_chunk()?;
        let index_pos = self.out.stream_position()?;
        let mut out = Vec::new();
        for (conn, c) in self.connections.iter().enumerate() {
            connection_record(&mut out, conn as u32, c);
        }
        for info in &self.infos {
            let mut header = Vec::new();
            field(&mut header, "op", &[opcode::CHUNK_INFO]);
            field(&mut header, "ver", &1u32.to_le_bytes());
            field(&mut header, "chunk_pos", &info.position.to_le_bytes());
            field(&mut header, "start_time", &ros_time(info.start_nanos));
            field(&mut header, "end_time", &ros_time(info.end_nanos));
            field(&mut header, "count", &(info.counts.len() as u32).to_le_bytes());
            let mut data = Vec::new();
            for (conn, n) in &info.counts {
                data.extend_from_slice(&conn.to_le_bytes());
                data.extend_from_slice(&(*n as u32).to_le_bytes());
            }
            record(&mut out, &header, &data);
        }
        self.out.write_all(&out)?;
        let end = self.out.stream_position()?;
        self.out.seek(std::io::SeekFrom::Start(ROS1_MAGIC.len() as u64))?;
        self.out.write_all(&bag_header_record(index_pos, self.connections.len() as u32, self.infos.len() as u32))?;
        self.out.seek(std::io::SeekFrom::Start(end))?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests;
