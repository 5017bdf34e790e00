//! ROS 1 bags written by [`BagWriter`] in memory, read back by range.

use std::io::Cursor;

use super::*;
use crate::recording::{MemorySource, SourceError};

fn connection(topic: &str) -> BagConnection {
    BagConnection {
        topic: topic.into(),
        type_name: "std_msgs/String".into(),
        md5sum: "992ce8a1687cec8c8bd883ec73ca41d1".into(),
        message_definition: "string data\n".into(),
        latching: topic == "/tf_static",
    }
}

/// (connection, time, payload) of the messages written: two connections on
/// `/a` (one channel), one on `/b`, one latched on `/tf_static`; `/b` is
/// received out of order, as recorders do.
fn samples() -> Vec<(u32, u64, Vec<u8>)> {
    (0..400u64)
        .map(|i| {
            let conn = (i % 4) as u32;
            let t = 5_000_000_000 + i * 10_000_000 - if conn == 2 { 25_000_000 } else { 0 };
            (conn, t, format!("message {i}").into_bytes().repeat(1 + (i % 5) as usize))
        })
        .collect()
}

fn write_bag(compression: BagCompression, chunk_bytes: usize) -> Vec<u8> {
    let mut writer = BagWriter::new(Cursor::new(Vec::new()), compression, chunk_bytes).expect("writer");
    for topic in ["/a", "/a", "/b", "/tf_static"] {
        writer.add_connection(connection(topic));
    }
    for (conn, t, data) in samples() {
        writer.write(conn, t, &data).expect("write");
    }
    writer.finish().expect("finish").into_inner()
}

/// A source that counts what it was asked for.
struct Counting {
    bytes: Vec<u8>,
    reads: usize,
    read_bytes: u64,
}

impl ByteSource for Counting {
    fn size(&self) -> u64 {
        self.bytes.len() as u64
    }
    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        self.reads += 1;
        self.read_bytes += buf.len() as u64;
        MemorySource(&self.bytes).read_exact_at(offset, buf)
    }
}

/// What the reader should yield of the first `written` messages written:
/// topics and payloads, by log time (ties in the order written).
fn expected_of(written: usize, filter: impl Fn(&str, u64) -> bool) -> Vec<(String, u64, Vec<u8>)> {
    let topics = ["/a", "/a", "/b", "/tf_static"];
    let mut all: Vec<(String, u64, Vec<u8>)> = samples()
        .into_iter()
        .take(written)
        .map(|(conn, t, data)| (topics[conn as usize].to_string(), t, data))
        .filter(|(topic, t, _)| filter(topic, *t))
        .collect();
    all.sort_by_key(|(_, t, _)| *t);
    all
}

fn expected(filter: impl Fn(&str, u64) -> bool) -> Vec<(String, u64, Vec<u8>)> {
    expected_of(usize::MAX, filter)
}

/// Where the bag header says the index starts.
fn index_pos(bytes: &[u8]) -> u64 {
    let at = bytes.windows(10).position(|w| w == b"index_pos=").unwrap() + 10;
    u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
}

fn read(recording: &Recording, source: &mut dyn ByteSource, filter: MessageFilter) -> Vec<(String, u64, Vec<u8>)> {
    recording
        .messages(source, filter)
        .map(|m| {
            let m = m.expect("message");
            (recording.channels[&m.channel_id].topic.clone(), m.log_time, m.data)
        })
        .collect()
}

#[test]
fn a_bag_opens_from_its_index_alone_and_reads_in_log_time_order_in_every_compression() {
    for compression in [BagCompression::None, BagCompression::Bz2, BagCompression::Lz4] {
        let bytes = write_bag(compression, 2000);
        let index_bytes = bytes.len() as u64 - index_pos(&bytes);
        let mut source = Counting { bytes, reads: 0, read_bytes: 0 };
        let recording = Recording::open(&mut source, &mut |_, _| {}).expect("open");
        // The magic, the bag header record and the index: no chunk.
        assert!(source.reads <= 6, "{compression:?}: {} reads at open", source.reads);
        assert!(
            source.read_bytes <= 13 + 13 + 4096 + index_bytes,
            "{compression:?}: {} bytes at open",
            source.read_bytes
        );
        assert_eq!(recording.container, Container::Ros1Bag);
        assert_eq!(recording.access, Access::Indexed);
        assert!(recording.chunks.len() > 10, "{compression:?}: {} chunks", recording.chunks.len());
        // Two connections on /a are one channel.
        let topics: Vec<&str> = recording.channels.values().map(|c| c.topic.as_str()).collect();
        assert_eq!(topics, ["/a", "/b", "/tf_static"]);
        let a = recording.channel_by_topic("/a").unwrap();
        assert_eq!(
            (a.message_count, a.schema_encoding.as_str(), a.message_encoding.as_str()),
            (Some(200), "ros1msg", "ros1")
        );
        assert_eq!(&*a.schema_data, b"string data\n");
        assert_eq!(
            recording.channel_by_topic("/tf_static").unwrap().metadata.get("latching").map(String::as_str),
            Some("1")
        );
        assert_eq!(recording.message_count, 400);
        assert!(recording.warnings.is_empty(), "the md5sums match: {:?}", recording.warnings);
        assert_eq!(recording.start_nanos, samples().iter().map(|s| s.1).min().unwrap());

        assert_eq!(read(&recording, &mut source, MessageFilter::default()), expected(|_, _| true), "{compression:?}");
        let window = MessageFilter {
            topics: Some(["/b".to_string()].into()),
            start_nanos: Some(6_000_000_000),
            end_nanos: Some(7_000_000_000),
        };
        let got = read(&recording, &mut source, window);
        assert!(!got.is_empty());
        assert_eq!(got, expected(|topic, t| topic == "/b" && (6_000_000_000..7_000_000_000).contains(&t)));
        assert!(read(&recording, &mut source, MessageFilter::topics(["/nothing"])).is_empty());

        // A cached read is the same read.
        let mut cache = crate::recording::ChunkCache::new(1 << 20);
        let cached: Vec<_> = (recording.messages_cached(&mut source, MessageFilter::default(), &mut cache))
            .map(|m| m.expect("message").log_time)
            .collect();
        assert_eq!(cached, expected(|_, _| true).iter().map(|e| e.1).collect::<Vec<_>>());
        assert!(cache.held_bytes() > 0);
        assert!(recording.verify(&mut source, &mut |_, _| {}).problems.is_empty());
    }
}

#[test]
fn a_cut_off_bag_keeps_every_complete_chunk_and_says_how_much() {
    let bytes = write_bag(BagCompression::Lz4, 2000);
    let whole = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let cut = bytes.len() / 2;
    let complete: Vec<&ChunkLocation> =
        whole.chunks.iter().filter(|c| c.record_offset + c.record_len <= cut as u64).collect();
    let mut source = MemorySource(&bytes[..cut]);
    let recording = Recording::open(&mut source, &mut |_, _| {}).expect("open cut");
    let Access::Scanned(report) = &recording.access else { panic!("not scanned: {:?}", recording.access) };
    assert!(report.cut_off, "{report:?}");
    // The last complete chunk may lack its index data records: it is kept too.
    assert!(
        report.chunks >= complete.len() && report.chunks <= complete.len() + 1,
        "{report:?}, {} complete",
        complete.len()
    );
    let messages = read(&recording, &mut source, MessageFilter::default());
    assert_eq!(messages.len() as u64, report.messages);
    assert!(report.messages >= 150, "{report:?}");
    // The chunks kept hold the first messages written.
    assert_eq!(messages, expected_of(messages.len(), |_, _| true));
    assert!(report.describe().contains("complete chunk"), "{}", report.describe());

    // A bag the recorder never closed (index_pos 0) is scanned whole.
    let mut unclosed = bytes.clone();
    let at = unclosed.windows(10).position(|w| w == b"index_pos=").unwrap() + 10;
    assert_eq!(index_pos(&unclosed), whole.chunks.last().map(|c| c.record_offset + c.record_len).unwrap());
    unclosed[at..at + 8].fill(0);
    let recording = Recording::open(&mut MemorySource(&unclosed), &mut |_, _| {}).expect("open unclosed");
    let Access::Scanned(report) = &recording.access else { panic!("not scanned") };
    assert!(!report.cut_off && report.reason.contains("index position is 0"), "{report:?}");
    assert!(
        report.describe().starts_with("it has no usable index (the bag header's index position is 0"),
        "{}",
        report.describe()
    );
    assert_eq!((report.chunks, report.messages), (whole.chunks.len(), 400));
    assert_eq!(read(&recording, &mut MemorySource(&unclosed), MessageFilter::default()), expected(|_, _| true));
}

#[test]
fn a_damaged_chunk_is_named_by_its_offset_and_reading_goes_on() {
    let mut bytes = write_bag(BagCompression::Lz4, 2000);
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let victim = &recording.chunks[3];
    let (offset, len) = (victim.record_offset as usize, victim.record_len as usize);
    // Garble the middle of its compressed data.
    for b in &mut bytes[offset + len / 2..offset + len / 2 + 16] {
        *b ^= 0x5a;
    }
    let mut source = MemorySource(&bytes);
    let (mut good, mut errors) = (0, Vec::new());
    for m in recording.messages(&mut source, MessageFilter::default()) {
        match m {
            Ok(_) => good += 1,
            Err(e) => errors.push(e.to_string()),
        }
    }
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains(&format!("chunk at byte {offset}")), "{errors:?}");
    assert!((300..400).contains(&good), "{good} messages read");
    let problems = recording.verify(&mut source, &mut |_, _| {}).problems;
    assert!(problems.len() == 1 && problems[0].contains(&offset.to_string()), "{problems:?}");
}

#[test]
fn hostile_headers_are_refused_by_name_not_allocated() {
    let bytes = write_bag(BagCompression::None, 2000);
    // A chunk claiming 4 GiB uncompressed.
    let mut huge = bytes.clone();
    let at = huge.windows(5).position(|w| w == b"size=").unwrap() + 5;
    huge[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let recording = Recording::open(&mut MemorySource(&huge), &mut |_, _| {}).expect("open");
    let first = recording.messages(&mut MemorySource(&huge), MessageFilter::default()).find_map(Result::err);
    assert!(first.is_some_and(|e| e.to_string().contains("chunk at byte")), "the huge chunk is named");
    // A bag header whose header length is absurd.
    let mut broken = bytes[..13].to_vec();
    broken.extend_from_slice(&u32::MAX.to_le_bytes());
    let e = Recording::open(&mut MemorySource(&broken), &mut |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("ROS 1 bag's header record"), "{e}");
}

#[test]
fn a_definition_that_is_not_its_md5sums_is_said() {
    let mut writer = BagWriter::new(Cursor::new(Vec::new()), BagCompression::None, 2000).expect("writer");
    let conn = writer.add_connection(BagConnection { message_definition: "int32 data\n".into(), ..connection("/a") });
    writer.write(conn, 1_000_000_000, &[1, 0, 0, 0]).expect("write");
    let bytes = writer.finish().expect("finish").into_inner();
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    assert!(
        recording
            .warnings
            .iter()
            .any(|w| w.contains("`/a`") && w.contains("992ce8a1687cec8c8bd883ec73ca41d1 is not its definition's")),
        "{:?}",
        recording.warnings
    );
}

/// A bag with 3 GiB of nothing between its last chunk and its index (as a
/// lying index or a damaged file may put it): the last chunk is read by its
/// own length, not to the index, and no read is near the hole's size.
#[test]
fn a_chunk_far_from_the_next_is_read_by_its_own_length() {
    const HOLE: u64 = 3 << 30;
    struct Holed {
        head: Vec<u8>,
        tail: Vec<u8>,
    }
    impl ByteSource for Holed {
        fn size(&self) -> u64 {
            (self.head.len() + self.tail.len()) as u64 + HOLE
        }
        fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
            assert!(buf.len() < 1 << 28, "a read of {} bytes", buf.len());
            let head = self.head.len() as u64;
            if offset + buf.len() as u64 <= head {
                MemorySource(&self.head).read_exact_at(offset, buf)
            } else if offset >= head + HOLE {
                MemorySource(&self.tail).read_exact_at(offset - head - HOLE, buf)
            } else {
                buf.fill(0);
                Ok(())
            }
        }
    }
    let bytes = write_bag(BagCompression::Lz4, 2000);
    let at = index_pos(&bytes) as usize;
    let mut head = bytes[..at].to_vec();
    let field = head.windows(10).position(|w| w == b"index_pos=").unwrap() + 10;
    head[field..field + 8].copy_from_slice(&(at as u64 + HOLE).to_le_bytes());
    let mut source = Holed { head, tail: bytes[at..].to_vec() };
    let recording = Recording::open(&mut source, &mut |_, _| {}).expect("open");
    assert!(recording.chunks.last().unwrap().record_len > HOLE);
    assert_eq!(read(&recording, &mut source, MessageFilter::default()), expected(|_, _| true));
}
