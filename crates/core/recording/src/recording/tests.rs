//! Recording access against files written in memory by the `mcap` crate's own writer.

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};

use super::*;

/// (channel, log_time, payload) of one test message.
type Sample = (u16, u64, Vec<u8>);

/// The messages the test files hold.
fn sample_messages() -> Vec<Sample> {
    (0..600u64)
        .map(|i| {
            let channel = (i % 3) as u16;
            // Channel 2 is logged slightly out of order, as real recorders do.
            let t = 1_000_000_000 + i * 10_000_000 - if channel == 2 { 15_000_000 } else { 0 };
            (channel, t, format!("message {i} on {channel}").into_bytes().repeat(1 + (i % 7) as usize))
        })
        .collect()
}

fn write_mcap(options: WriteOptions) -> (Vec<u8>, Vec<Sample>) {
    let mut writer = options.create(Cursor::new(Vec::new())).expect("writer");
    let schema = writer.add_schema("std_msgs/msg/String", "ros2msg", b"string data").expect("schema");
    let mut ids = Vec::new();
    for topic in ["/a", "/b", "/c"] {
        ids.push(writer.add_channel(schema, topic, "cdr", &BTreeMap::new()).expect("channel"));
    }
    let messages = sample_messages();
    for (seq, (channel, t, data)) in messages.iter().enumerate() {
        let header =
            MessageHeader { channel_id: ids[*channel as usize], sequence: seq as u32, log_time: *t, publish_time: *t };
        writer.write_to_known_channel(&header, data).expect("write");
    }
    writer
        .write_metadata(&mcap::records::Metadata {
            name: "truth".into(),
            metadata: BTreeMap::from([("k".to_string(), "v".to_string())]),
        })
        .expect("metadata");
    writer.finish().expect("finish");
    (writer.into_inner().into_inner(), messages)
}

fn open(bytes: &[u8]) -> Result<Recording, RecordingError> {
    Recording::open(&mut MemorySource(bytes), &mut |_, _| {})
}

fn read_all(recording: &Recording, bytes: &[u8], filter: MessageFilter) -> (Vec<RawMessage>, Vec<RecordingError>) {
    let mut source = MemorySource(bytes);
    let (mut ok, mut errors) = (Vec::new(), Vec::new());
    for item in recording.messages(&mut source, filter) {
        match item {
            Ok(m) => ok.push(m),
            Err(e) => errors.push(e),
        }
    }
    (ok, errors)
}

/// The sample messages sorted by log time, as (topic index, time, payload).
fn expected_in_log_time_order() -> Vec<Sample> {
    let mut m = sample_messages();
    m.sort_by_key(|(c, t, _)| (*t, *c));
    m
}

fn small_chunks(compression: Option<Compression>) -> WriteOptions {
    WriteOptions::new().compression(compression).chunk_size(Some(2048))
}

#[test]
fn indexed_files_read_back_in_log_time_order_for_every_compression() {
    for compression in [None, Some(Compression::Zstd), Some(Compression::Lz4)] {
        let (bytes, _) = write_mcap(small_chunks(compression));
        let recording = open(&bytes).expect("open");
        assert_eq!(recording.access, Access::Indexed, "{compression:?}");
        assert!(recording.chunks.len() > 10, "{compression:?}: {} chunks", recording.chunks.len());
        assert_eq!(recording.message_count, 600);
        assert_eq!(recording.metadata.len(), 1);
        assert_eq!(recording.metadata[0].entries["k"], "v");
        let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
        assert!(errors.is_empty(), "{errors:?}");
        let got: Vec<u64> = messages.iter().map(|m| m.log_time).collect();
        let want: Vec<u64> = expected_in_log_time_order().iter().map(|m| m.1).collect();
        assert_eq!(got, want, "{compression:?}");
        let mut payloads: Vec<_> = messages.iter().map(|m| m.data.clone()).collect();
        let mut want_payloads: Vec<_> = sample_messages().into_iter().map(|m| m.2).collect();
        payloads.sort();
        want_payloads.sort();
        assert_eq!(payloads, want_payloads);
    }
}

#[test]
fn topic_and_time_filters_select_only_matching_chunks_and_messages() {
    let (bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let recording = open(&bytes).expect("open");
    let b = recording.channel_by_topic("/b").expect("/b").id;
    let (messages, _) = read_all(&recording, &bytes, MessageFilter::topics(["/b"]));
    assert_eq!(messages.len(), 200);
    assert!(messages.iter().all(|m| m.channel_id == b));
    let filter =
        MessageFilter { start_nanos: Some(2_000_000_000), end_nanos: Some(3_000_000_000), ..Default::default() };
    let (messages, _) = read_all(&recording, &bytes, filter);
    let want = sample_messages().iter().filter(|m| (2_000_000_000..3_000_000_000).contains(&m.1)).count();
    assert_eq!(messages.len(), want);
}

/// A source that counts the bytes it serves, to show that queries read only what they need.
struct CountingSource<'a> {
    inner: MemorySource<&'a [u8]>,
    served: u64,
}

impl ByteSource for CountingSource<'_> {
    fn size(&self) -> u64 {
        self.inner.size()
    }
    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), SourceError> {
        self.served += buf.len() as u64;
        self.inner.read_exact_at(offset, buf)
    }
}

#[test]
fn opening_an_indexed_file_reads_only_its_summary_and_a_time_window_only_its_chunks() {
    let (bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let mut source = CountingSource { inner: MemorySource(&bytes), served: 0 };
    let recording = Recording::open(&mut source, &mut |_, _| {}).expect("open");
    let summary_bytes = source.served;
    assert!(summary_bytes < bytes.len() as u64 / 4, "open read {summary_bytes} of {} bytes", bytes.len());
    source.served = 0;
    let filter =
        MessageFilter { start_nanos: Some(3_000_000_000), end_nanos: Some(3_100_000_000), ..Default::default() };
    let n = recording.messages(&mut source, filter).filter(|m| m.is_ok()).count();
    assert!(n > 0);
    assert!(source.served < bytes.len() as u64 / 10, "a 0.1 s window read {} bytes", source.served);
}

#[test]
fn a_chunk_cache_serves_repeat_reads_without_reading_them_again_and_keeps_its_budget() {
    let (bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let mut source = CountingSource { inner: MemorySource(&bytes), served: 0 };
    let recording = Recording::open(&mut source, &mut |_, _| {}).expect("open");
    let window = |from: u64| MessageFilter {
        start_nanos: Some(from),
        end_nanos: Some(from + 200_000_000),
        ..Default::default()
    };
    let uncached: Vec<RawMessage> =
        recording.messages(&mut source, window(3_000_000_000)).map(|m| m.expect("message")).collect();
    let mut cache = ChunkCache::new(usize::MAX);
    source.served = 0;
    let first: Vec<RawMessage> = recording
        .messages_cached(&mut source, window(3_000_000_000), &mut cache)
        .map(|m| m.expect("message"))
        .collect();
    assert!(source.served > 0 && cache.held_bytes() > 0);
    assert_eq!(first, uncached, "the cache changes what is read");
    source.served = 0;
    let again: Vec<RawMessage> = recording
        .messages_cached(&mut source, window(3_000_000_000), &mut cache)
        .map(|m| m.expect("message"))
        .collect();
    assert_eq!((again, source.served), (uncached, 0), "a repeat read went to the source");
    // A budget of one byte keeps only the latest chunk.
    let (mut small, mut big) = (ChunkCache::new(1), ChunkCache::new(usize::MAX));
    for from in [1_000_000_000, 2_000_000_000, 4_000_000_000] {
        recording.messages_cached(&mut source, window(from), &mut small).for_each(drop);
        recording.messages_cached(&mut source, window(from), &mut big).for_each(drop);
    }
    let latest_only = small.held_bytes();
    assert!(latest_only > 0 && latest_only < big.held_bytes(), "{latest_only} vs {}", big.held_bytes());
}

#[test]
fn unchunked_files_are_scanned_and_fully_recovered() {
    let (bytes, _) = write_mcap(WriteOptions::new().use_chunks(false));
    let recording = open(&bytes).expect("open");
    let Access::Scanned(report) = &recording.access else { panic!("expected a scan, got {:?}", recording.access) };
    assert_eq!(report.messages, 600);
    assert!(report.stopped.is_none(), "{report:?}");
    let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
    assert!(errors.is_empty(), "{errors:?}");
    assert_eq!(messages.len(), 600);
    assert!(messages.windows(2).all(|w| w[0].log_time <= w[1].log_time));
    assert_eq!(recording.channel_by_topic("/c").and_then(|c| c.message_count), Some(200));
}

#[test]
fn truncated_files_recover_a_prefix_and_say_where_they_stopped() {
    for compression in [None, Some(Compression::Zstd), Some(Compression::Lz4)] {
        let (bytes, _) = write_mcap(small_chunks(compression));
        let all = sample_messages();
        let mut previous = 0usize;
        for tenth in 1..=10 {
            let cut = bytes.len() * tenth / 10 - if tenth == 10 { 3 } else { 0 };
            let truncated = &bytes[..cut];
            match open(truncated) {
                Ok(recording) => {
                    let Access::Scanned(report) = &recording.access else {
                        panic!("a file cut at {cut} cannot be indexed");
                    };
                    assert!(report.recovered_bytes <= cut as u64);
                    let (messages, errors) = read_all(&recording, truncated, MessageFilter::default());
                    assert!(errors.is_empty(), "cut {cut}: {errors:?}");
                    assert_eq!(messages.len() as u64, report.messages);
                    // Every recovered message is one that was written.
                    for m in &messages {
                        assert!(all.iter().any(|(_, t, d)| *t == m.log_time && *d == m.data));
                    }
                    assert!(messages.len() >= previous, "more file, fewer messages");
                    previous = messages.len();
                }
                Err(e) => {
                    let text = e.to_string();
                    assert!(!text.is_empty());
                    assert!(cut < bytes.len() / 5, "cut at {cut} recovered nothing: {text}");
                }
            }
        }
        assert!(previous > 500, "{compression:?}: the 99% file recovered only {previous} messages");
    }
}

#[test]
fn a_flipped_byte_in_a_chunk_is_reported_with_its_offset_and_the_rest_is_read() {
    let (mut bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let recording = open(&bytes).expect("open");
    let victim = &recording.chunks[3];
    let offset = victim.record_offset as usize + victim.record_len as usize - 20;
    bytes[offset] ^= 0x5a;
    let recording = open(&bytes).expect("a corrupt chunk does not stop opening");
    let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
    assert_eq!(errors.len(), 1, "{errors:?}");
    let text = errors[0].to_string();
    assert!(text.contains(&format!("chunk at byte {}", victim.record_offset)), "{text}");
    assert!(messages.len() < 600 && messages.len() > 500, "{}", messages.len());
    assert!(messages.windows(2).all(|w| w[0].log_time <= w[1].log_time));
}

/// `verify` reads every chunk: an intact file has no problems, a flipped
/// byte is named by its chunk's offset.
#[test]
fn verify_names_each_damaged_chunk_by_offset() {
    let (mut bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let recording = open(&bytes).expect("open");
    let report = recording.verify(&mut MemorySource(&bytes[..]), &mut |_, _| {});
    assert_eq!((report.chunks, report.problems.len()), (recording.chunks.len(), 0), "{report:?}");
    let victim = recording.chunks[5].record_offset;
    let offset = victim as usize + recording.chunks[5].record_len as usize - 20;
    bytes[offset] ^= 0x5a;
    let report = recording.verify(&mut MemorySource(&bytes[..]), &mut |_, _| {});
    // The chunk, and the data section's CRC over it.
    assert_eq!(report.problems.len(), 2, "{report:?}");
    assert!(report.problems[0].starts_with(&format!("chunk at byte {victim}: ")), "{:?}", report.problems);
    assert!(report.problems[1].starts_with("data section: CRC mismatch"), "{:?}", report.problems);
}

#[test]
fn a_damaged_summary_fails_its_crc_and_the_file_is_scanned_whole() {
    let (mut bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let summary_start = u64::from_le_bytes(bytes[bytes.len() - 37 + 9..][..8].try_into().unwrap()) as usize;
    assert_eq!(open(&bytes).expect("open").access, Access::Indexed);
    // Five flipped bits in the summary's statistics and chunk indexes: the
    // records still parse, so only the CRC tells (an indexed read of them
    // would lose messages).
    for (k, bit) in [3usize, 17, 40, 77, 120].into_iter().enumerate() {
        let at = summary_start + 40 + bit * 7 + k;
        assert!(at < bytes.len() - 37, "flip {k} lands in the summary section");
        bytes[at] ^= 1 << (bit % 8);
    }
    let recording = open(&bytes).expect("a damaged summary does not stop opening");
    let Access::Scanned(report) = &recording.access else { panic!("expected a scan, got {:?}", recording.access) };
    assert!(report.reason.contains("CRC does not match"), "{}", report.reason);
    assert!(report.reason.contains(&format!("at byte {summary_start}")), "{}", report.reason);
    let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
    assert!(errors.is_empty(), "{errors:?}");
    assert_eq!(messages.len(), 600, "every message is recovered by the scan");
}

#[test]
fn a_filter_on_topics_the_recording_lacks_yields_nothing_of_them() {
    for options in [small_chunks(Some(Compression::Zstd)), WriteOptions::new().use_chunks(false)] {
        let (bytes, _) = write_mcap(options);
        let recording = open(&bytes).expect("open");
        let (messages, errors) = read_all(&recording, &bytes, MessageFilter::topics(["/tf_static"]));
        assert!(errors.is_empty(), "{errors:?}");
        assert_eq!(messages.len(), 0, "{:?}: a missing topic selects no message", recording.access);
        let (messages, _) = read_all(&recording, &bytes, MessageFilter::topics(["/tf_static", "/b"]));
        let b = recording.channel_by_topic("/b").expect("/b").id;
        assert_eq!(messages.len(), 200);
        assert!(messages.iter().all(|m| m.channel_id == b));
    }
}

#[test]
fn not_mcap_and_empty_inputs_give_clear_errors() {
    let e = open(b"hello world, this is not mcap").unwrap_err();
    assert!(e.to_string().starts_with("not an MCAP file or a ROS 1 bag"), "{e}");
    let e = open(b"").unwrap_err();
    assert!(e.to_string().starts_with("not an MCAP file or a ROS 1 bag"), "{e}");
    let e = open(MCAP_MAGIC).unwrap_err();
    assert!(e.to_string().contains("no records"), "{e}");
}

#[test]
fn the_robot_localization_recording_opens_from_its_index() {
    let bytes = std::fs::read(rovmap_test_support::fixture("robot_localization/husky_bag1.mcap")).expect("fixture");
    let recording = open(&bytes).expect("open");
    assert_eq!(recording.access, Access::Indexed);
    let count = |topic: &str| recording.channel_by_topic(topic).and_then(|c| c.message_count);
    assert_eq!(count("/imu/data"), Some(11865));
    assert_eq!(count("/husky_velocity_controller/odom"), Some(3952));
    assert_eq!(count("/fix"), Some(989));
    assert_eq!(count("/tf_static"), Some(1));
    let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
    assert!(errors.is_empty());
    assert_eq!(messages.len() as u64, recording.message_count);
    assert!(messages.windows(2).all(|w| w[0].log_time <= w[1].log_time));
    assert!((recording.duration_secs() - 395.0).abs() < 10.0, "{}", recording.duration_secs());
}

/// One file of a split bag: the messages of `[from, to)` of the samples, its
/// channels added in `order` (so the files' channel ids differ), and
/// `unindexed` leaves the summary out (a file cut short).
fn write_part(range: std::ops::Range<usize>, order: [usize; 3], unindexed: bool) -> Vec<u8> {
    let options = small_chunks(Some(Compression::Lz4));
    let options = if unindexed { options.emit_summary_records(false).emit_summary_offsets(false) } else { options };
    let mut writer = options.create(Cursor::new(Vec::new())).expect("writer");
    let schema = writer.add_schema("std_msgs/msg/String", "ros2msg", b"string data").expect("schema");
    let topics = ["/a", "/b", "/c"];
    let mut ids = [0u16; 3];
    for k in order {
        ids[k] = writer.add_channel(schema, topics[k], "cdr", &BTreeMap::new()).expect("channel");
    }
    for (seq, (channel, t, data)) in sample_messages()[range].iter().enumerate() {
        let header =
            MessageHeader { channel_id: ids[*channel as usize], sequence: seq as u32, log_time: *t, publish_time: *t };
        writer.write_to_known_channel(&header, data).expect("write");
    }
    writer.finish().expect("finish");
    writer.into_inner().into_inner()
}

#[test]
fn a_split_bag_reads_as_one_recording_whatever_each_file_numbers_its_channels() {
    let files = [
        write_part(0..200, [0, 1, 2], false),
        write_part(200..450, [2, 0, 1], false),
        write_part(450..600, [1, 2, 0], true),
    ];
    let bytes: Vec<u8> = files.concat();
    let spans = PartSpan::consecutive(&files.iter().map(|f| f.len() as u64).collect::<Vec<_>>());
    let recording = Recording::open_parts(&mut MemorySource(&bytes), &spans, &mut |_, _| {}).expect("open");
    assert_eq!(recording.channels.len(), 3, "{:?}", recording.channels.values().map(|c| &c.topic).collect::<Vec<_>>());
    assert_eq!(recording.message_count, 600);
    assert_eq!(recording.size_bytes, bytes.len() as u64);
    assert!(
        matches!(&recording.access, Access::Scanned(r) if r.reason.starts_with("part 3 of 3")),
        "{:?}",
        recording.access
    );
    let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
    assert!(errors.is_empty(), "{errors:?}");
    let topic = |m: &RawMessage| recording.channels[&m.channel_id].topic.clone();
    let got: Vec<(String, u64, Vec<u8>)> = messages.iter().map(|m| (topic(m), m.log_time, m.data.clone())).collect();
    let topics = ["/a", "/b", "/c"];
    let mut want: Vec<(String, u64, Vec<u8>)> =
        sample_messages().into_iter().map(|(c, t, d)| (topics[c as usize].to_string(), t, d)).collect();
    want.sort_by(|a, b| (a.1, &a.0).cmp(&(b.1, &b.0)));
    let mut got_sorted = got.clone();
    got_sorted.sort_by(|a, b| (a.1, &a.0).cmp(&(b.1, &b.0)));
    assert_eq!(got_sorted, want, "every message, on its topic, once");
    assert!(got.windows(2).all(|w| w[0].1 <= w[1].1), "not in log-time order");
    let (only_b, _) = read_all(&recording, &bytes, MessageFilter::topics(["/b"]));
    assert_eq!(only_b.len(), 200);
    assert!(only_b.iter().all(|m| topic(m) == "/b"));

    // A part that is not MCAP is named.
    let mut broken = bytes.clone();
    broken[spans[1].offset as usize] ^= 0xff;
    let e = Recording::open_parts(&mut MemorySource(&broken), &spans, &mut |_, _| {}).unwrap_err();
    assert!(e.to_string().starts_with("part 2 of 3: not an MCAP file or a ROS 1 bag"), "{e}");
}

/// Issue 19: a record whose framing is intact but whose body does not parse
/// (a metadata record whose name claims 2^31 bytes) is skipped with a
/// warning naming it, and the scan recovers every message after it.
#[test]
fn a_scan_skips_a_malformed_record_with_intact_framing_and_recovers_the_rest() {
    for options in [small_chunks(Some(Compression::Zstd)), WriteOptions::new().use_chunks(false)] {
        let (bytes, _) = write_mcap(options);
        let header_len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
        let after_header = 8 + 9 + header_len;
        let mut bad = vec![0x0c];
        bad.extend_from_slice(&8u64.to_le_bytes());
        bad.extend_from_slice(&(1u32 << 31).to_le_bytes());
        bad.extend_from_slice(b"name");
        // Cut before the summary: no footer, so the file is scanned.
        let summary_start = u64::from_le_bytes(bytes[bytes.len() - 37 + 9..][..8].try_into().unwrap()) as usize;
        let crafted = [&bytes[..after_header], &bad, &bytes[after_header..summary_start]].concat();
        let recording = open(&crafted).expect("open");
        let Access::Scanned(report) = &recording.access else { panic!("expected a scan, got {:?}", recording.access) };
        assert_eq!(report.messages, 600, "{report:?}");
        let skipped = format!("record (opcode 0x0c) at byte {after_header} skipped");
        assert!(recording.warnings.iter().any(|w| w.starts_with(&skipped)), "{:?}", recording.warnings);
        let (messages, errors) = read_all(&recording, &crafted, MessageFilter::default());
        assert!(errors.is_empty(), "{errors:?}");
        assert_eq!(messages.len(), 600);
    }
}

/// The messages read, as a sorted multiset of (log time, channel, payload):
/// what must match whatever order a contradicted summary forced.
fn as_multiset(messages: &[RawMessage]) -> Vec<(u64, u16, Vec<u8>)> {
    let mut set: Vec<_> = messages.iter().map(|m| (m.log_time, m.channel_id, m.data.clone())).collect();
    set.sort();
    set
}

fn contradictions(errors: &[RecordingError]) -> usize {
    errors.iter().filter(|e| matches!(e, RecordingError::SummaryContradicted { .. })).count()
}

/// A summary whose chunk indexes are wrong in a way its CRC cannot catch (a
/// writer's bug, or a summary written without a CRC): the read goes over
/// to a scan when a chunk contradicts its index, and every message comes out
/// exactly once, whether the contradiction shows before anything was
/// yielded or half-way through.
#[test]
fn a_chunk_that_contradicts_its_index_sends_the_read_to_a_scan_and_nothing_is_lost_or_repeated() {
    let (bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let truth = open(&bytes).expect("open");
    let (all, errors) = read_all(&truth, &bytes, MessageFilter::default());
    assert!(errors.is_empty() && all.len() == 600, "{errors:?}");
    let last = truth.chunks.len() - 1;
    type Lie = fn(&mut ChunkLocation);
    let lies: [(&str, usize, Lie); 4] = [
        // Claims to be earlier than it is: loaded first, caught before anything is yielded.
        ("span in the past", 6, |c| (c.summary_index.message_start_time, c.summary_index.message_end_time) = (0, 0)),
        // Claims to be later: loaded after messages later than its own were yielded.
        ("span in the future", 4, |c| {
            let shift = 2_000_000_000;
            c.summary_index.message_start_time += shift;
            c.summary_index.message_end_time += shift;
        }),
        ("wrong length", last / 2, |c| c.record_len -= 3),
        ("another place", last, |c| c.record_offset -= 1),
    ];
    for (what, victim, lie) in lies {
        let mut recording = truth.clone();
        lie(&mut recording.chunks[victim]);
        let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
        assert_eq!(contradictions(&errors), 1, "{what}: {errors:?}");
        assert_eq!(errors.len(), 1, "{what}: {errors:?}");
        assert!(errors[0].to_string().contains(&format!("chunk at byte {}", recording.chunks[victim].record_offset)));
        assert_eq!(as_multiset(&messages), as_multiset(&all), "{what}: every message once");
    }
}

/// The case the fuzzer found: one chunk fails its CRC, so the reader resumes
/// from the last time it yielded, and a chunk whose index span lies would
/// lose the messages that resume skips. The lie is caught and the scan
/// recovers all but the damaged chunk's messages.
#[test]
fn a_damaged_chunk_and_a_lying_index_lose_only_the_damaged_chunk() {
    let (mut bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let truth = open(&bytes).expect("open");
    let (all, _) = read_all(&truth, &bytes, MessageFilter::default());
    let damaged = &truth.chunks[3];
    bytes[(damaged.record_offset + damaged.record_len) as usize - 20] ^= 0x5a;
    let (survivors, errors) = read_all(&truth, &bytes, MessageFilter::default());
    assert_eq!((errors.len(), contradictions(&errors)), (1, 0), "{errors:?}");
    assert!(survivors.len() < all.len());
    let mut recording = truth.clone();
    let liar = &mut recording.chunks[8].summary_index;
    // Ends before the time the reader resumes from after chunk 3.
    liar.message_end_time = truth.chunks[2].summary_index.message_start_time;
    liar.message_start_time = liar.message_end_time;
    let (messages, errors) = read_all(&recording, &bytes, MessageFilter::default());
    assert_eq!(contradictions(&errors), 1, "{errors:?}");
    assert_eq!(as_multiset(&messages), as_multiset(&survivors));
}

#[test]
fn a_file_that_is_not_mcap_is_said_to_be_what_it_looks_like() {
    let said = |bytes: &[u8]| match open(bytes) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("opened"),
    };
    assert!(said(b"SQLite format 3\0...").contains("ros2 bag convert"), "{}", said(b"SQLite format 3\0"));
    assert!(said(b"#ROSBAG V2.0\n").contains("ROS 1 bag's header record"), "{}", said(b"#ROSBAG V2.0\n"));
    assert!(said(b"#ROSBAG V1.2\n").contains("format before 2.0"), "{}", said(b"#ROSBAG V1.2\n"));
    assert!(said(b"this is not a recording\n").contains("starts with the text `this is`"));
    assert!(said(b"").contains("empty"));
    assert!(said(&[0x89, b'M', b'C']).contains("inside MCAP's magic"));
    assert!(said(&[0, 1, 2, 3, 4, 5, 6, 7, 8]).contains("00, 01, 02"));
}

#[test]
fn a_cut_off_recording_says_where_it_ends_and_what_was_recovered() {
    let (bytes, _) = write_mcap(small_chunks(Some(Compression::Zstd)));
    let cut = bytes.len() * 7 / 10;
    let r = open(&bytes[..cut]).expect("scanned");
    let Access::Scanned(report) = &r.access else { panic!("indexed") };
    assert!(report.cut_off);
    let said = report.describe();
    assert!(
        said.starts_with(&format!("the file ends at byte {cut}, before its summary: was the recording cut off?")),
        "{said}"
    );
    assert!(said.contains(&format!("({} message", r.message_count)), "{said}");
    // The whole file is not cut off.
    let whole = open(&bytes).expect("opens");
    assert!(matches!(whole.access, Access::Indexed));
}
