//! Reading messages in log-time order, one requested chunk at a time.

use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;

use mcap::records::{op, Record};
use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions};

use super::chunk::{decompress_chunk, ChunkBuffers, ChunkCache, ChunkFault, Inflated};
use super::{Access, ByteSource, ChunkLocation, MessageFilter, RawMessage, Recording, RecordingError};

/// Iterator over a recording's messages in log-time order, whatever its
/// container.
///
/// A chunk that cannot be read or inflated yields one [`RecordingError::BadChunk`]
/// and is skipped; reading goes on with the next chunk.
pub struct MessageReader<'a>(Messages<'a>);

enum Messages<'a> {
    Mcap(Box<McapMessages<'a>>),
    Ros1(Box<super::ros1::BagMessages<'a>>),
}

impl<'a> MessageReader<'a> {
    pub(crate) fn new(
        recording: &'a Recording,
        source: &'a mut dyn ByteSource,
        filter: MessageFilter,
        cache: Option<&'a mut ChunkCache>,
    ) -> Self {
        MessageReader(match recording.container {
            super::Container::Mcap => Messages::Mcap(Box::new(McapMessages::new(recording, source, filter, cache))),
            super::Container::Ros1Bag => {
                Messages::Ros1(Box::new(super::ros1::BagMessages::new(recording, source, filter, cache)))
            }
        })
    }
}

impl Iterator for MessageReader<'_> {
    type Item = Result<RawMessage, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        match &mut self.0 {
            Messages::Mcap(m) => m.next(),
            Messages::Ros1(m) => m.next(),
        }
    }
}

/// An MCAP recording's messages, by the `mcap` crate's indexed reader.
///
/// A chunk that contradicts the summary it was found by (not where its index
/// says, or messages outside the index's time span) means the summary cannot
/// be trusted for the rest of the read: it yields one
/// [`RecordingError::SummaryContradicted`], the data section is scanned, and
/// reading goes on from the scan's chunk table, without losing or repeating
/// what was already yielded.
struct McapMessages<'a> {
    recording: &'a Recording,
    /// The recording as a scan found it, once the summary was contradicted.
    rescanned: Option<Box<Recording>>,
    /// Channel ids of the scan -> the summary's (same topic and encoding),
    /// so that messages keep the ids the caller's decoders know.
    rescanned_channels: HashMap<u16, u16>,
    source: &'a mut dyn ByteSource,
    filter: MessageFilter,
    /// The time window and chunks the current reader covers.
    pass: Pass,
    /// What to read once the current pass ends.
    next_pass: Option<Pass>,
    reader: Option<IndexedReader>,
    /// Chunks skipped because they are corrupt.
    skipped_chunks: BTreeSet<usize>,
    /// Synthetic data offset -> chunk number.
    chunk_by_offset: HashMap<u64, usize>,
    /// File offsets of the chunks handed to a reader from the summary's table.
    loaded_offsets: BTreeSet<u64>,
    /// Log time of the last message yielded, and how many were yielded at it.
    last_yielded: Option<(u64, usize)>,
    /// Messages at `last_yielded`'s time still to skip after a rebuild.
    to_skip_at_last: usize,
    /// Inflated chunks shared with earlier reads, when the caller keeps them.
    cache: Option<&'a mut ChunkCache>,
    /// What the chunk just loaded lost to unreadable records (yielded as an
    /// error, and the reading goes on).
    damaged: Option<RecordingError>,
}

/// One sweep of an `IndexedReader` over part of the chunk table.
#[derive(Clone, Debug, Default)]
struct Pass {
    /// Chunk numbers read (`None`: all).
    chunks: Option<BTreeSet<usize>>,
    /// Log time window, nanoseconds: `start` inclusive, `end` exclusive.
    start: Option<u64>,
    end: Option<u64>,
    /// Already yielded when the pass begins: the last time and how many at it.
    resume: Option<(u64, usize)>,
}

enum Step {
    Chunk { data_offset: u64 },
    Message(RawMessage),
    Failed(RecordingError),
    End,
}

impl<'a> McapMessages<'a> {
    fn new(
        recording: &'a Recording,
        source: &'a mut dyn ByteSource,
        filter: MessageFilter,
        cache: Option<&'a mut ChunkCache>,
    ) -> Self {
        let pass = Pass { start: filter.start_nanos, end: filter.end_nanos, ..Default::default() };
        let mut reader = McapMessages {
            recording,
            rescanned: None,
            rescanned_channels: HashMap::new(),
            source,
            filter,
            pass,
            next_pass: None,
            reader: None,
            skipped_chunks: BTreeSet::new(),
            chunk_by_offset: HashMap::new(),
            loaded_offsets: BTreeSet::new(),
            last_yielded: None,
            to_skip_at_last: 0,
            cache,
            damaged: None,
        };
        reader.begin_pass();
        reader
    }

    /// The chunk table and channels being read: the summary's, or the scan's.
    fn table(&self) -> &Recording {
        self.rescanned.as_deref().unwrap_or(self.recording)
    }

    /// Whether loaded chunks are checked against the summary's index: only
    /// while reading from a summary, and not for split recordings (each of
    /// their parts would need its own scan).
    fn checks_summary(&self) -> bool {
        self.rescanned.is_none()
            && self.recording.access == Access::Indexed
            && self.recording.chunks.iter().all(|c| c.channel_map.is_none())
    }

    fn begin_pass(&mut self) {
        self.chunk_by_offset = (self.table().chunks.iter().enumerate())
            .filter_map(|(i, c)| Some((c.summary_index.compressed_data_offset().ok()?, i)))
            .collect();
        self.skipped_chunks.clear();
        self.last_yielded = self.pass.resume;
        self.to_skip_at_last = self.pass.resume.map_or(0, |(_, n)| n);
        let start = self.pass.resume.map(|(t, _)| t).or(self.pass.start);
        self.reader = self.build_reader(start);
    }

    /// An `IndexedReader` over the pass's chunks not skipped, from `start` on.
    fn build_reader(&self, start: Option<u64>) -> Option<IndexedReader> {
        let table = self.table();
        let channels = (table.channels.values())
            .map(|c| {
                let channel = mcap::Channel {
                    id: c.id,
                    topic: c.topic.clone(),
                    schema: None,
                    message_encoding: c.message_encoding.clone(),
                    metadata: Default::default(),
                };
                (c.id, Arc::new(channel))
            })
            .collect();
        let in_pass = |i: &usize| self.pass.chunks.as_ref().is_none_or(|set| set.contains(i));
        let chunk_indexes = (table.chunks.iter().enumerate())
            .filter(|(i, _)| !self.skipped_chunks.contains(i) && in_pass(i))
            .map(|(_, c)| c.summary_index.clone())
            .collect();
        let summary = mcap::Summary { channels, chunk_indexes, ..Default::default() };
        let mut options = IndexedReaderOptions::new();
        if let Some(topics) = &self.filter.topics {
            // mcap's IndexedReader takes a topic set that matches no channel
            // as no filter at all: a recording without the topic asked for
            // would yield every message. It yields none.
            if !table.channels.values().any(|c| topics.contains(&c.topic)) {
                return None;
            }
            options = options.include_topics(topics.iter().cloned());
        }
        if let Some(start) = start {
            options = options.log_time_on_or_after(start);
        }
        if let Some(end) = self.pass.end {
            options = options.log_time_before(end);
        }
        IndexedReader::new_with_options(&summary, options).ok()
    }

    fn step(&mut self) -> Step {
        let Some(reader) = self.reader.as_mut() else { return Step::End };
        match reader.next_event() {
            None => Step::End,
            Some(Err(e)) => Step::Failed(RecordingError::BadRecord { offset: 0, reason: e.to_string() }),
            Some(Ok(IndexedReadEvent::ReadChunkRequest { offset, .. })) => Step::Chunk { data_offset: offset },
            Some(Ok(IndexedReadEvent::Message { header, data })) => Step::Message(RawMessage {
                channel_id: self.rescanned_channels.get(&header.channel_id).copied().unwrap_or(header.channel_id),
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.to_vec(),
            }),
        }
    }

    /// Loads the chunk the reader asked for; on failure skips it and rebuilds,
    /// or, when the chunk contradicts the summary, goes over to a scan.
    fn serve_chunk(&mut self, data_offset: u64) -> Result<(), RecordingError> {
        let Some(&number) = self.chunk_by_offset.get(&data_offset) else {
            self.reader = None;
            return Err(RecordingError::BadRecord {
                offset: data_offset,
                reason: "reader asked for a chunk rovmap does not know".into(),
            });
        };
        let location = self.table().chunks[number].clone();
        let cached = self.cache.as_mut().and_then(|c| c.get(number));
        let records = match cached {
            Some(records) => Ok(records),
            None => load_chunk(self.source, &location).and_then(|Inflated { records, damage }| {
                if self.checks_summary() {
                    let index = &location.summary_index;
                    super::chunk::check_message_times(&records, index.message_start_time, index.message_end_time)
                        .map_err(ChunkFault::Contradicts)?;
                }
                let (records, unreadable) = match super::chunk::readable_records(&records) {
                    Some((readable, why)) => (readable, Some(why)),
                    None => (records, None),
                };
                let said: Vec<String> = damage.into_iter().chain(unreadable).collect();
                if !said.is_empty() {
                    let reason = said.join("; ");
                    self.damaged = Some(RecordingError::BadChunk { offset: location.record_offset, reason });
                }
                Ok(Arc::new(records))
            }),
        };
        let records = match records {
            Err(ChunkFault::Contradicts(reason)) if self.checks_summary() => {
                return Err(self.rescan(location.record_offset, reason));
            }
            other => other.map_err(|fault| fault.to_string()),
        };
        let loaded = records.and_then(|records| {
            let reader = self.reader.as_mut().ok_or_else(|| "reader closed".to_string())?;
            reader.insert_chunk_record_data(data_offset, &records).map_err(|e| e.to_string())?;
            if let Some(cache) = self.cache.as_mut() {
                cache.put(number, records);
            }
            Ok(())
        });
        if loaded.is_ok() && self.rescanned.is_none() {
            self.loaded_offsets.insert(location.record_offset);
        }
        loaded.map_err(|reason| {
            self.skipped_chunks.insert(number);
            let resume = self.last_yielded.map(|(t, _)| t).or(self.pass.start);
            self.to_skip_at_last = self.last_yielded.map_or(0, |(_, n)| n);
            self.reader = self.build_reader(resume);
            self.damaged = None;
            RecordingError::BadChunk { offset: location.record_offset, reason }
        })
    }

    /// Goes over from the summary to a scan of the data section, after the
    /// chunk at `offset` contradicted it. What was yielded so far came from
    /// chunks that agreed with their index, so it is every message before
    /// `last_yielded` of the chunks loaded so far: first the messages before
    /// that time of the other chunks (late, but not lost), then everything
    /// from that time on, less what was already yielded at it.
    fn rescan(&mut self, offset: u64, reason: String) -> RecordingError {
        let contradiction = RecordingError::SummaryContradicted { offset, reason };
        let scanned = match super::scan::scan(self.source, contradiction.to_string(), &mut |_, _| {}) {
            Ok(scanned) => scanned,
            Err(e) => {
                self.reader = None;
                return RecordingError::BadChunk {
                    offset,
                    reason: format!("{contradiction}, and the scan failed: {e}"),
                };
            }
        };
        self.rescanned_channels = (scanned.channels.values())
            .filter_map(|c| {
                let same = |s: &&super::ChannelInfo| s.topic == c.topic && s.message_encoding == c.message_encoding;
                Some((c.id, self.recording.channels.values().find(same)?.id))
            })
            .collect();
        // The scan's chunk numbers are not the summary's: the shared cache
        // must not serve them.
        self.cache = None;
        let whole = Pass { start: self.filter.start_nanos, end: self.filter.end_nanos, ..Default::default() };
        (self.pass, self.next_pass) = match self.last_yielded {
            None => (whole, None),
            Some((t, n)) => {
                let unread: BTreeSet<usize> = (scanned.chunks.iter().enumerate())
                    .filter(|(_, c)| !self.loaded_offsets.contains(&c.record_offset))
                    .map(|(i, _)| i)
                    .collect();
                let after = Pass { start: Some(t), resume: Some((t, n)), ..whole.clone() };
                let before = Pass { chunks: Some(unread), end: Some(whole.end.map_or(t, |e| e.min(t))), ..whole };
                (before, Some(after))
            }
        };
        self.rescanned = Some(Box::new(scanned));
        self.damaged = None;
        self.begin_pass();
        contradiction
    }
}

impl Iterator for McapMessages<'_> {
    type Item = Result<RawMessage, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.step() {
                Step::End => {
                    self.pass = self.next_pass.take()?;
                    self.begin_pass();
                }
                Step::Failed(e) => {
                    self.reader = None;
                    return Some(Err(e));
                }
                Step::Chunk { data_offset } => {
                    if let Err(e) = self.serve_chunk(data_offset) {
                        return Some(Err(e));
                    }
                    // A chunk read in part: said once, before its messages.
                    if let Some(e) = self.damaged.take() {
                        return Some(Err(e));
                    }
                }
                Step::Message(message) => {
                    // After skipping a corrupt chunk the reader restarts at the last
                    // yielded time; drop what was already yielded at that instant.
                    if let Some((t, _)) = self.last_yielded {
                        if message.log_time == t && self.to_skip_at_last > 0 {
                            self.to_skip_at_last -= 1;
                            continue;
                        }
                    }
                    self.to_skip_at_last = 0;
                    self.last_yielded = match self.last_yielded {
                        Some((t, n)) if t == message.log_time => Some((t, n + 1)),
                        _ => Some((message.log_time, 1)),
                    };
                    return Some(Ok(message));
                }
            }
        }
    }
}

/// The inflated records of a chunk (or the raw bytes of an unchunked run).
pub(crate) fn load_chunk(source: &mut dyn ByteSource, location: &ChunkLocation) -> Result<Inflated, ChunkFault> {
    load_chunk_with(source, location, &mut ChunkBuffers::default())
}

/// [`load_chunk`] reusing `buffers` (a ROS 1 bag's chunks are read into them).
fn load_chunk_with(
    source: &mut dyn ByteSource,
    location: &ChunkLocation,
    buffers: &mut ChunkBuffers,
) -> Result<Inflated, ChunkFault> {
    let mut inflated = load_records(source, location, buffers)?;
    if let Some(map) = &location.channel_map {
        super::parts::renumber_channels(&mut inflated.records, map).map_err(ChunkFault::Damaged)?;
    }
    Ok(inflated)
}

fn load_records(
    source: &mut dyn ByteSource,
    location: &ChunkLocation,
    buffers: &mut ChunkBuffers,
) -> Result<Inflated, ChunkFault> {
    if let Some(connections) = &location.bag_connections {
        return super::ros1::load_chunk(source, location, connections, buffers);
    }
    let len = usize::try_from(location.record_len)
        .map_err(|_| ChunkFault::Damaged(format!("record length {} does not fit in memory", location.record_len)))?;
    let bytes = source.read_vec_at(location.record_offset, len).map_err(|e| ChunkFault::Damaged(e.to_string()))?;
    if !location.is_chunk {
        return Ok(Inflated { records: bytes, damage: None });
    }
    // The index must point at a chunk record of the length it gives.
    if bytes.len() < 9 || bytes[0] != op::CHUNK {
        return Err(ChunkFault::Contradicts(format!("expected a chunk record (opcode {:#04x})", op::CHUNK)));
    }
    let framed = u64::from_le_bytes(bytes[1..9].try_into().unwrap_or_default()).saturating_add(9);
    if framed != location.record_len {
        return Err(ChunkFault::Contradicts(format!(
            "the chunk record is {framed} bytes long, its index says {}",
            location.record_len
        )));
    }
    match super::validate::parse_checked(op::CHUNK, &bytes[9..]).map_err(ChunkFault::Damaged)? {
        Record::Chunk { header, data } => {
            let expected = location.summary_index.compressed_size;
            if header.uncompressed_size != expected {
                return Err(ChunkFault::Contradicts(format!(
                    "chunk header says {} uncompressed bytes, the index {expected}",
                    header.uncompressed_size
                )));
            }
            decompress_chunk(&header.compression, &data, header.uncompressed_size, header.uncompressed_crc)
                .map_err(ChunkFault::Damaged)
        }
        _ => Err(ChunkFault::Damaged("expected a chunk record".into())),
    }
}
