//! Recording access: MCAP files and ROS 1 bags read by byte range through a
//! [`ByteSource`], behind one [`Recording`] and one [`MessageReader`].
//!
//! A container goes in as a module of its own that opens into a
//! [`Recording`] (channels with their schemas, chunk locations, the recovery
//! report of a scan) and loads a chunk into MCAP message records: `ros1.rs`
//! for ROS 1 bags (its own time-ordered merge, [`ros1::BagMessages`]), MCAP
//! here and in `reader.rs`. [`Recording::open`] tells them apart by their
//! first bytes.
//!
//! [`Recording::open`] reads the footer and summary with the `mcap` crate's
//! sans-IO [`SummaryReader`](mcap::sans_io::summary_reader::SummaryReader).
//! With chunk indexes present, only the chunks a query needs are read later.
//! Without them (an unfinished or truncated recording), the data section is
//! scanned once, record by record, building the same chunk table, and the scan
//! reports how much of the file it could recover.
//!
//! Messages come out of [`MessageReader`], which drives the crate's sans-IO
//! [`IndexedReader`](mcap::sans_io::indexed_reader::IndexedReader) in log-time
//! order. rovmap inflates chunks itself (`chunk.rs`: libzstd into a buffer of
//! the declared size, lz4_flex, the CRC checked, implausible sizes refused),
//! so that a [`ChunkCache`] can keep them, and hands the reader a summary
//! whose chunks are already uncompressed, see [`ChunkLocation`].

pub mod bag;
mod chunk;
pub mod convert;
mod parts;
mod reader;
pub mod ros1;
mod scan;
pub mod source;
mod validate;

use std::collections::BTreeMap;
use std::io::SeekFrom;
use std::sync::Arc;

use mcap::records::op;
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

pub use chunk::ChunkCache;
pub use parts::PartSpan;
pub use reader::MessageReader;
pub use source::{ByteSource, MemorySource, SourceError};

/// Which messages to read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MessageFilter {
    /// Only these topics (`None`: all).
    pub topics: Option<std::collections::BTreeSet<String>>,
    /// Only messages logged at or after this time, nanoseconds.
    pub start_nanos: Option<u64>,
    /// Only messages logged before this time, nanoseconds.
    pub end_nanos: Option<u64>,
}

impl MessageFilter {
    /// All messages of the given topics.
    pub fn topics<I: IntoIterator<Item = S>, S: Into<String>>(topics: I) -> Self {
        MessageFilter { topics: Some(topics.into_iter().map(Into::into).collect()), ..Default::default() }
    }
}

/// One message as stored: channel, times and undecoded bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct RawMessage {
    /// Channel id (see [`Recording::channels`]).
    pub channel_id: u16,
    /// Publisher sequence number.
    pub sequence: u32,
    /// Time the recorder received it, nanoseconds.
    pub log_time: u64,
    /// Time it was published, nanoseconds.
    pub publish_time: u64,
    /// Encoded message.
    pub data: Vec<u8>,
}

/// The eight bytes every MCAP file starts (and, when complete, ends) with.
pub const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// A channel of the recording with its schema.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    /// Channel id within the file.
    pub id: u16,
    /// ROS topic name.
    pub topic: String,
    /// Message encoding, e.g. `cdr`.
    pub message_encoding: String,
    /// Schema name, e.g. `sensor_msgs/msg/Imu`; empty without a schema.
    pub schema_name: String,
    /// Schema encoding, e.g. `ros2msg`; empty without a schema.
    pub schema_encoding: String,
    /// Schema text (or bytes).
    pub schema_data: Arc<[u8]>,
    /// Channel metadata (rosbag2 stores QoS profiles here).
    pub metadata: BTreeMap<String, String>,
    /// Number of messages, when the summary's statistics or a scan counted them.
    pub message_count: Option<u64>,
}

/// Name of the metadata record rovmap's simulator writes (the scenario it
/// rendered): a recording with it is the simulator's.
pub const SIMULATOR_METADATA: &str = "rovmap.simulator";

/// The container a recording's bytes are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// MCAP (a ROS 2 bag of the mcap storage, Foxglove, rovmap's own).
    Mcap,
    /// A ROS 1 bag (format 2.0, `rosbag record`).
    Ros1Bag,
}

impl Container {
    /// What users call it.
    pub fn name(self) -> &'static str {
        match self {
            Container::Mcap => "MCAP",
            Container::Ros1Bag => "ROS 1 bag",
        }
    }

    /// What its index is made of, as `rovmap info` says how it was opened.
    pub fn index_name(self) -> &'static str {
        match self {
            Container::Mcap => "summary and chunk indexes",
            Container::Ros1Bag => "connection and chunk info records",
        }
    }
}

/// A metadata record (name and key/value pairs).
#[derive(Clone, Debug, PartialEq)]
pub struct MetadataRecord {
    /// Record name.
    pub name: String,
    /// Key/value pairs.
    pub entries: BTreeMap<String, String>,
}

/// How a recording's messages are found.
#[derive(Clone, Debug, PartialEq)]
pub enum Access {
    /// From the summary's chunk indexes: only requested chunks are read.
    Indexed,
    /// The summary was missing or unusable; the data section was scanned.
    Scanned(ScanReport),
}

/// What a linear scan found.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanReport {
    /// Why the summary could not be used.
    pub reason: String,
    /// Bytes in the file.
    pub file_bytes: u64,
    /// Bytes up to the end of the last record that could be read.
    pub recovered_bytes: u64,
    /// Chunks recovered.
    pub chunks: usize,
    /// Messages recovered.
    pub messages: u64,
    /// Where and why the scan stopped early, if it did.
    pub stopped: Option<String>,
    /// The file does not end with MCAP's closing magic: the writer never
    /// closed it (a recorder killed, a copy cut short).
    pub cut_off: bool,
}

impl ScanReport {
    /// One sentence for the user: what happened to the file and what was
    /// recovered, in the terms of a recording rather than of its records.
    pub fn describe(&self) -> String {
        let recovered = format!(
            "{} complete chunk{} ({} message{}) recovered, up to byte {}",
            self.chunks,
            if self.chunks == 1 { "" } else { "s" },
            self.messages,
            if self.messages == 1 { "" } else { "s" },
            self.recovered_bytes
        );
        if self.cut_off {
            format!(
                "the file ends at byte {}, before its summary: was the recording cut off? {recovered}; \
                 what was recovered is replayed",
                self.file_bytes
            )
        } else {
            let stopped = self.stopped.as_ref().map(|s| format!(" (the scan stopped: {s})")).unwrap_or_default();
            format!("it has no usable index ({}), so it was scanned: {recovered}{stopped}", self.reason)
        }
    }
}

/// What [`Recording::verify`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct VerifyReport {
    /// Chunks (and unchunked runs) read.
    pub chunks: usize,
    /// Their bytes in the file.
    pub bytes: u64,
    /// One line per damaged chunk, naming its offset and what is wrong, and
    /// one when the data section's CRC (in DataEnd) does not match its bytes.
    pub problems: Vec<String>,
}

/// Where the records of one chunk (or one run of unchunked records) are.
///
/// `summary_index` is the chunk index rovmap gives the crate's `IndexedReader`:
/// compression `""`, sizes equal to the inflated size, and a synthetic
/// `chunk_start_offset` that identifies this entry when the reader asks for it.
#[derive(Clone, Debug)]
pub(crate) struct ChunkLocation {
    /// Byte offset of the chunk record (or of the first unchunked record).
    pub record_offset: u64,
    /// Length of the chunk record including opcode and length (or of the run).
    pub record_len: u64,
    /// `false` for a run of unchunked records in the data section.
    pub is_chunk: bool,
    /// The index handed to the `IndexedReader`.
    pub summary_index: mcap::records::ChunkIndex,
    /// For a part of a split recording: its channel ids -> the recording's.
    pub channel_map: Option<parts::ChannelMap>,
    /// For a ROS 1 bag's chunk: its connection ids -> the recording's channels.
    pub bag_connections: Option<Arc<ros1::ConnectionMap>>,
}

/// Spacing of the synthetic chunk offsets; larger than the reader's fixed header.
const SYNTHETIC_CHUNK_STRIDE: u64 = 1 << 16;

/// An error opening or reading a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The bytes are neither MCAP nor a ROS 1 bag.
    #[error("not an MCAP file or a ROS 1 bag: {}", describe_non_mcap(.found))]
    NotARecording {
        /// What the file starts with.
        found: Vec<u8>,
    },
    /// The caller's byte source failed.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// A record could not be parsed.
    #[error("record at byte {offset}: {reason}")]
    BadRecord {
        /// Offset of the record.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// A chunk could not be read, inflated or indexed.
    #[error("chunk at byte {offset}: {reason}")]
    BadChunk {
        /// Offset of the chunk record.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// A chunk is not what the summary's index says it is (another place,
    /// length or time span): the summary cannot be trusted, and the reader
    /// goes on from a scan of the data section.
    #[error("chunk at byte {offset}: {reason}; the summary is wrong there, so the data section was scanned and reading goes on from the scan")]
    SummaryContradicted {
        /// Offset the chunk index gives.
        offset: u64,
        /// What contradicts the index.
        reason: String,
    },
    /// One file of a split recording cannot be opened.
    #[error("part {part} of {of}: {error}")]
    Part {
        /// 1-based.
        part: usize,
        /// Parts in all.
        of: usize,
        /// What is wrong with it.
        error: Box<RecordingError>,
    },
    /// Nothing in the file could be recovered.
    #[error("no records could be read: {reason}")]
    Empty {
        /// What the scan found.
        reason: String,
    },
    /// The files given cannot be read as one recording.
    #[error("{reason}")]
    Mismatched {
        /// How they differ.
        reason: String,
    },
}

/// What a file that is not MCAP seems to be, from its first bytes: the
/// formats a ROS user is likely to have instead, and what to do with them.
fn describe_non_mcap(head: &[u8]) -> String {
    let hex = format!("{head:02x?}");
    if head.is_empty() {
        return "the file is empty".into();
    }
    if head.starts_with(b"SQLite f") {
        return "it is an SQLite database, as a ROS 2 bag recorded with the sqlite3 storage (.db3) is; \
                convert it with `ros2 bag convert` (output storage_id: mcap), or record with `ros2 bag record -s mcap`"
            .into();
    }
    if head.starts_with(b"#ROSBAG") {
        return "it is a ROS 1 bag of a format before 2.0, which rovmap does not read; \
                `rosbag filter IN.bag OUT.bag True` rewrites it in format 2.0"
            .into();
    }
    if head.starts_with(&MCAP_MAGIC[..head.len().min(5)]) && head.len() < 8 {
        return format!("it ends after {} bytes, inside MCAP's magic", head.len());
    }
    if !head.is_empty() && head.iter().all(|b| b.is_ascii_graphic() || *b == b' ' || b.is_ascii_whitespace()) {
        let text = String::from_utf8_lossy(head);
        return format!("it starts with the text `{}`, not MCAP's magic (bytes {hex})", text.trim_end());
    }
    format!("its first bytes are {hex}, not MCAP's magic 89 4d 43 41 50 30 0d 0a")
}

/// An opened recording: its channels, time span and where its messages are.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Size of the file in bytes.
    pub size_bytes: u64,
    /// Channels by id.
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Log time of the first message, nanoseconds.
    pub start_nanos: u64,
    /// Log time of the last message, nanoseconds.
    pub end_nanos: u64,
    /// Number of messages (as indexed or scanned).
    pub message_count: u64,
    /// Metadata records (rovmap's simulator stores ground truth here).
    pub metadata: Vec<MetadataRecord>,
    /// How messages are found.
    pub access: Access,
    /// Non-fatal problems found while opening.
    pub warnings: Vec<String>,
    /// How much memory one decoded message may take (bytes): the decoders
    /// built from this recording (`rovmap_core::pipeline::ChannelDecoders`)
    /// refuse a message past it. [`MAX_DECODED_MESSAGE_BYTES`](crate::decode::MAX_DECODED_MESSAGE_BYTES)
    /// unless the user raises it.
    pub max_decoded_message_bytes: u64,
    /// What the bytes are.
    pub container: Container,
    pub(crate) chunks: Vec<ChunkLocation>,
}

impl Recording {
    /// Opens a recording: summary and indexes if present, otherwise a scan.
    ///
    /// `progress` is called with `(bytes_done, bytes_total)` during a scan.
    pub fn open(source: &mut dyn ByteSource, progress: &mut dyn FnMut(u64, u64)) -> Result<Recording, RecordingError> {
        let size = source.size();
        if size >= ros1::ROS1_MAGIC.len() as u64 && source.read_vec_at(0, ros1::ROS1_MAGIC.len())? == ros1::ROS1_MAGIC {
            return ros1::open(source, progress);
        }
        let head = source.read_vec_at(0, size.min(8) as usize)?;
        if head.as_slice() != MCAP_MAGIC {
            return Err(RecordingError::NotARecording { found: head });
        }
        // A recorder that is killed, or a copy cut short, leaves no footer: the
        // last bytes are then the middle of a record, and reading them as a
        // footer gives nonsense offsets. The closing magic tells the two apart.
        let tail = source.read_vec_at(size.saturating_sub(8), size.min(8) as usize)?;
        if size < 16 || tail.as_slice() != MCAP_MAGIC {
            return scan::scan(source, format!("the file ends at byte {size} without MCAP's closing magic"), progress);
        }
        match read_summary(source) {
            Ok(Some(summary)) if !summary.chunk_indexes.is_empty() => Recording::from_summary(source, summary),
            Ok(Some(_)) => scan::scan(source, "the summary has no chunk indexes".into(), progress),
            Ok(None) => scan::scan(source, "the file has no summary section".into(), progress),
            Err(e) => scan::scan(source, format!("the summary cannot be read ({e})"), progress),
        }
    }

    fn from_summary(source: &mut dyn ByteSource, summary: mcap::Summary) -> Result<Recording, RecordingError> {
        let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
        let channels = summary
            .channels
            .values()
            .map(|c| {
                let info = channel_info(c);
                let count = counts.map(|m| m.get(&c.id).copied().unwrap_or(0));
                (c.id, ChannelInfo { message_count: count, ..info })
            })
            .collect();
        let mut chunks: Vec<ChunkLocation> = summary
            .chunk_indexes
            .iter()
            .map(|index| ChunkLocation {
                record_offset: index.chunk_start_offset,
                record_len: index.chunk_length,
                is_chunk: true,
                summary_index: mcap::records::ChunkIndex {
                    compression: String::new(),
                    compressed_size: index.uncompressed_size,
                    ..index.clone()
                },
                channel_map: None,
                bag_connections: None,
            })
            .collect();
        number_chunks(&mut chunks);
        let (start, end) = match &summary.stats {
            Some(s) => (s.message_start_time, s.message_end_time),
            None => time_span(&chunks),
        };
        let mut warnings = Vec::new();
        let mut metadata = Vec::new();
        for index in &summary.metadata_indexes {
            match read_metadata(source, index.offset, index.length) {
                Ok(record) => metadata.push(record),
                Err(e) => warnings.push(format!("metadata `{}`: {e}", index.name)),
            }
        }
        let message_count = summary.stats.as_ref().map(|s| s.message_count).unwrap_or(0);
        Ok(Recording {
            size_bytes: source.size(),
            channels,
            start_nanos: start,
            end_nanos: end,
            message_count,
            metadata,
            access: Access::Indexed,
            warnings,
            max_decoded_message_bytes: crate::decode::MAX_DECODED_MESSAGE_BYTES,
            container: Container::Mcap,
            chunks,
        })
    }

    /// Duration between the first and the last message, seconds.
    pub fn duration_secs(&self) -> f64 {
        self.end_nanos.saturating_sub(self.start_nanos) as f64 * 1e-9
    }

    /// The channel with this topic, if any.
    pub fn channel_by_topic(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.values().find(|c| c.topic == topic)
    }

    /// Reads every message in log-time order (chunks inflated and checked,
    /// nothing decoded): `(messages, payload bytes)`. A full read, as the
    /// benchmark harness times it.
    pub fn read_all(&self, source: &mut dyn ByteSource) -> Result<(u64, u64), RecordingError> {
        let (mut messages, mut payload) = (0u64, 0u64);
        for message in self.messages(source, MessageFilter::default()) {
            payload += message?.data.len() as u64;
            messages += 1;
        }
        Ok((messages, payload))
    }

    /// Byte offsets of the chunk records messages are read from (a chunk is
    /// inflated by one read at its offset): for tools that count how many
    /// chunks a read inflates.
    pub fn chunk_record_offsets(&self) -> impl Iterator<Item = u64> + '_ {
        self.chunks.iter().filter(|c| c.is_chunk).map(|c| c.record_offset)
    }

    /// Reads every chunk (and run of unchunked records) once and checks it:
    /// the chunk inflates to its declared size and CRC, and every record in
    /// it parses. Each problem is named by the chunk's byte offset, as
    /// Foxglove's `mcap doctor` does; `progress` gets `(bytes_done, bytes_total)`.
    pub fn verify(&self, source: &mut dyn ByteSource, progress: &mut dyn FnMut(u64, u64)) -> VerifyReport {
        let total: u64 = self.chunks.iter().map(|c| c.record_len).sum();
        let mut report = VerifyReport { chunks: 0, bytes: 0, problems: Vec::new() };
        for location in &self.chunks {
            let what = if location.is_chunk { "chunk" } else { "unchunked records" };
            match reader::load_chunk(source, location) {
                Ok(chunk::Inflated { records, damage }) => {
                    if let Some(damage) = damage {
                        report.problems.push(format!("{what} at byte {}: {damage}", location.record_offset));
                    }
                    let bad = chunk::records(&records)
                        .map(|r| r.and_then(|(op, body)| validate::parse_checked(op, body).map(|_| ())))
                        .find_map(Result::err);
                    if let Some(reason) = bad {
                        report.problems.push(format!("{what} at byte {}: {reason}", location.record_offset));
                    }
                }
                Err(fault) => report.problems.push(format!("{what} at byte {}: {fault}", location.record_offset)),
            }
            report.chunks += 1;
            report.bytes += location.record_len;
            progress(report.bytes, total);
        }
        // The data section's CRC (DataEnd) covers what lies between chunks
        // too; a split recording has one per file, which are not told apart here.
        if self.container == Container::Mcap && self.chunks.iter().all(|c| c.channel_map.is_none()) {
            match data_section_crc(source) {
                Ok(Some((stored, computed))) if stored != computed => report.problems.push(format!(
                    "data section: CRC mismatch: DataEnd says {stored:#010x}, the bytes give {computed:#010x}"
                )),
                Ok(_) => {}
                Err(reason) => report.problems.push(format!("data section: {reason}")),
            }
        }
        report
    }

    /// Reads the messages that pass `filter`, in log-time order.
    pub fn messages<'a>(&'a self, source: &'a mut dyn ByteSource, filter: MessageFilter) -> MessageReader<'a> {
        MessageReader::new(self, source, filter, None)
    }

    /// [`messages`](Self::messages), taking inflated chunks from `cache`
    /// and leaving the ones it inflates there.
    pub fn messages_cached<'a>(
        &'a self,
        source: &'a mut dyn ByteSource,
        filter: MessageFilter,
        cache: &'a mut ChunkCache,
    ) -> MessageReader<'a> {
        MessageReader::new(self, source, filter, Some(cache))
    }
}

fn channel_info(c: &mcap::Channel<'_>) -> ChannelInfo {
    let (schema_name, schema_encoding, schema_data) = match &c.schema {
        Some(s) => (s.name.clone(), s.encoding.clone(), Arc::from(&s.data[..])),
        None => (String::new(), String::new(), Arc::from(&[][..])),
    };
    ChannelInfo {
        id: c.id,
        topic: c.topic.clone(),
        message_encoding: c.message_encoding.clone(),
        schema_name,
        schema_encoding,
        schema_data,
        metadata: c.metadata.clone(),
        message_count: None,
    }
}

/// Gives every chunk its synthetic offset (see [`ChunkLocation`]).
fn number_chunks(chunks: &mut [ChunkLocation]) {
    for (i, chunk) in chunks.iter_mut().enumerate() {
        chunk.summary_index.chunk_start_offset = i as u64 * SYNTHETIC_CHUNK_STRIDE;
    }
}

fn time_span(chunks: &[ChunkLocation]) -> (u64, u64) {
    let start = chunks.iter().map(|c| c.summary_index.message_start_time).min().unwrap_or(0);
    let end = chunks.iter().map(|c| c.summary_index.message_end_time).max().unwrap_or(0);
    (start, end)
}

/// Checks the summary section before the crate's reader parses it: its CRC
/// (when the footer has one) and every record in it (see `validate.rs`).
fn check_summary_section(source: &mut dyn ByteSource) -> Result<(), String> {
    let size = source.size();
    // Footer record: opcode (1), length (8), summary_start (8),
    // summary_offset_start (8), summary_crc (4); then the magic (8).
    let footer_start = size.checked_sub(8 + 1 + 8 + 20).ok_or("file too short for a footer")?;
    let footer = source.read_vec_at(footer_start, 29).map_err(|e| e.to_string())?;
    let summary_start = u64::from_le_bytes(footer[9..17].try_into().unwrap_or_default());
    let summary_crc = u32::from_le_bytes(footer[25..29].try_into().unwrap_or_default());
    if summary_start == 0 {
        return Ok(());
    }
    if summary_start >= footer_start {
        return Err(format!("footer points to a summary at byte {summary_start}, past the footer at {footer_start}"));
    }
    let section =
        source.read_vec_at(summary_start, (footer_start - summary_start) as usize).map_err(|e| e.to_string())?;
    // MCAP: the CRC-32 of the summary section and the footer up to the CRC
    // field; 0 means the writer did not compute one.
    if summary_crc != 0 {
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&section);
        hasher.update(&footer[..25]);
        let computed = hasher.finalize();
        if computed != summary_crc {
            return Err(format!(
                "the summary's CRC does not match (footer {summary_crc:#010x}, bytes {computed:#010x}): \
                 the summary at byte {summary_start} is damaged"
            ));
        }
    }
    for record in chunk::records(&section) {
        let (opcode, body) = record?;
        validate::check_record(opcode, body).map_err(|e| format!("summary record: {e}"))?;
    }
    Ok(())
}

/// Reads the footer and summary section with the crate's sans-IO reader.
fn read_summary(source: &mut dyn ByteSource) -> Result<Option<mcap::Summary>, String> {
    check_summary_section(source)?;
    let size = source.size();
    let mut reader = SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    let mut pos = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            SummaryReadEvent::SeekRequest(to) => {
                pos = match to {
                    SeekFrom::Start(p) => Some(p),
                    SeekFrom::End(d) => size.checked_add_signed(d),
                    SeekFrom::Current(d) => pos.checked_add_signed(d),
                }
                .filter(|&p| p <= size)
                .ok_or_else(|| format!("seek outside the {size}-byte file"))?;
                reader.notify_seeked(pos);
            }
            SummaryReadEvent::ReadRequest(n) => {
                let n = n.min((size - pos) as usize);
                source.read_exact_at(pos, &mut reader.insert(n)[..n]).map_err(|e| e.to_string())?;
                reader.notify_read(n);
                pos += n as u64;
            }
        }
    }
    let Some(summary) = reader.finish() else { return Ok(None) };
    check_chunk_indexes(&summary.chunk_indexes, size)?;
    Ok(Some(summary))
}

/// Chunk indexes must point inside the data section (after the magic,
/// before the footer) without overlapping: an index the summary's CRC did
/// not catch (a writer's bug, or no CRC) would otherwise lose the chunks it
/// misplaces, which a scan finds.
fn check_chunk_indexes(indexes: &[mcap::records::ChunkIndex], file_size: u64) -> Result<(), String> {
    const FOOTER_AND_MAGIC: u64 = 1 + 8 + 20 + 8;
    let data_end = file_size.saturating_sub(FOOTER_AND_MAGIC);
    let mut spans: Vec<(u64, u64)> = Vec::with_capacity(indexes.len());
    for index in indexes {
        let start = index.chunk_start_offset;
        let end = start
            .checked_add(index.chunk_length)
            .filter(|&end| start >= 8 && end <= data_end && index.chunk_length >= 9);
        let Some(end) = end else {
            return Err(format!(
                "a chunk index points to {} bytes at byte {start}, outside the data section (bytes 8..{data_end})",
                index.chunk_length
            ));
        };
        spans.push((start, end));
    }
    spans.sort_unstable();
    if let Some(pair) = spans.windows(2).find(|w| w[1].0 < w[0].1) {
        return Err(format!(
            "chunk indexes overlap: the chunk at byte {} starts inside the one at byte {}",
            pair[1].0, pair[0].0
        ));
    }
    Ok(())
}

/// The data section's CRC as DataEnd stores it and as its bytes give it, or
/// `None` when the writer left it 0 (the spec allows that). DataEnd sits just
/// before the summary section, or before the footer when there is none.
fn data_section_crc(source: &mut dyn ByteSource) -> Result<Option<(u32, u32)>, String> {
    const FOOTER: u64 = 1 + 8 + 8 + 8 + 4;
    const DATA_END: u64 = 1 + 8 + 4;
    let size = source.size();
    let footer_at = size.checked_sub(FOOTER + 8).ok_or("the file is too short for a footer")?;
    let footer = source.read_vec_at(footer_at, FOOTER as usize).map_err(|e| e.to_string())?;
    let summary_start = u64::from_le_bytes(footer[9..17].try_into().unwrap_or_default());
    let end = if summary_start == 0 { footer_at } else { summary_start };
    let at = end.checked_sub(DATA_END).filter(|&a| a >= 8).ok_or("no DataEnd record before the summary")?;
    let record = source.read_vec_at(at, DATA_END as usize).map_err(|e| e.to_string())?;
    if record[0] != op::DATA_END || record[1..9] != 4u64.to_le_bytes() {
        return Err(format!("no DataEnd record at byte {at}"));
    }
    let stored = u32::from_le_bytes(record[9..13].try_into().unwrap_or_default());
    if stored == 0 {
        return Ok(None);
    }
    let mut hasher = crc32fast::Hasher::new();
    let mut pos = 0;
    while pos < at {
        let n = (at - pos).min(8 << 20) as usize;
        hasher.update(&source.read_vec_at(pos, n).map_err(|e| e.to_string())?);
        pos += n as u64;
    }
    Ok(Some((stored, hasher.finalize())))
}

fn read_metadata(source: &mut dyn ByteSource, offset: u64, length: u64) -> Result<MetadataRecord, RecordingError> {
    let bytes = source.read_vec_at(offset, usize::try_from(length).unwrap_or(usize::MAX))?;
    let bad = |reason: String| RecordingError::BadRecord { offset, reason };
    match bytes.split_first() {
        Some((&op::METADATA, _)) if bytes.len() >= 9 => {}
        _ => return Err(bad("expected a metadata record".into())),
    }
    match validate::parse_checked(op::METADATA, &bytes[9..]).map_err(bad)? {
        mcap::records::Record::Metadata(m) => Ok(MetadataRecord { name: m.name, entries: m.metadata }),
        _ => Err(bad("expected a metadata record".into())),
    }
}

#[cfg(test)]
mod tests;
