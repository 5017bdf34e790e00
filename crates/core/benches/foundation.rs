//! `cargo bench -p rovmap-core --bench foundation`: the foundation's speed,
//! printed (never asserted) as rovmap's figure, a named peer's figure measured
//! in the same run on the same input, and their ratio.
//!
//! 1. MCAP open (summary + chunk indexes), in memory: `Recording::open` vs the
//!    mcap crate's `Summary::read`, on the Husky recording and on synthetic
//!    files with the same number of chunks but 40x different sizes.
//! 2. Full read (inflate + iterate, no decode) of the Husky recording:
//!    `Recording::messages` vs the mcap crate's `MessageStream`.
//! 3. Decode: CDR IMU messages (peer: JSON parse of the same messages), a
//!    1920x1080 bgr8 image (peer: memcpy of the same bytes), typed `Imu` view.
//! 4. EKF replay of the whole Husky recording: messages/s and real-time factor
//!    (robot_localization itself cannot run here, so no peer ratio).
//!
//! Each figure: one warm-up run, then runs until at least 1 s and at least 5
//! runs have passed; the median is reported. `ROVMAP_BENCH_QUICK=1` does a
//! single run of each, for CI.
//!
//! Plain `fn main()` harness (no criterion) to keep compile time down.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)

use std::collections::BTreeMap;
use std::hint::black_box;
use std::io::Cursor;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use rovmap_core::decode::definitions::ros2_definition;
use rovmap_core::decode::{encode_cdr, parse_ros2msg, MessageDecoder, Value};
use rovmap_core::ekf::config::EkfConfig;
use rovmap_core::msgs::{Image, Imu, RosMessage};
use rovmap_core::pipeline::replay_ekf;
use rovmap_core::recording::{MemorySource, MessageFilter, Recording};

const IMU_TOPIC: &str = "/imu/data";
const MB: f64 = 1e6;

// ---- measurement -----------------------------------------------------------

struct Bench {
    quick: bool,
}

impl Bench {
    /// Median wall time of `f`: one warm-up, then runs until >= 1 s and >= 5
    /// runs (a single run in quick mode). Also returns the number of timed runs.
    fn median<T>(&self, mut f: impl FnMut() -> T) -> (Duration, usize) {
        if self.quick {
            let t = Instant::now();
            black_box(f());
            return (t.elapsed(), 1);
        }
        black_box(f());
        let mut samples = Vec::new();
        let start = Instant::now();
        while samples.len() < 5 || start.elapsed() < Duration::from_secs(1) {
            let t = Instant::now();
            black_box(f());
            samples.push(t.elapsed());
        }
        samples.sort_unstable();
        (samples[samples.len() / 2], samples.len())
    }
}

// ---- output ----------------------------------------------------------------

/// One line of the table.
struct Row {
    what: String,
    rovmap: String,
    peer_name: String,
    peer: String,
    /// Speed ratio, rovmap / peer (> 1: rovmap faster), or a note.
    ratio: String,
    runs: String,
}

fn rate(x: f64, unit: &str) -> String {
    if x >= 1e9 {
        format!("{:.2} G{unit}", x / 1e9)
    } else if x >= 1e6 {
        format!("{:.2} M{unit}", x / 1e6)
    } else if x >= 1e3 {
        format!("{:.1} k{unit}", x / 1e3)
    } else {
        format!("{x:.1} {unit}")
    }
}

fn micros(d: Duration) -> String {
    format!("{:.1} µs", d.as_secs_f64() * 1e6)
}

fn speed_ratio(rovmap: Duration, peer: Duration) -> String {
    format!("{:.2}x", peer.as_secs_f64() / rovmap.as_secs_f64())
}

fn runs(a: usize, b: Option<usize>) -> String {
    match b {
        Some(b) => format!("{a}/{b}"),
        None => a.to_string(),
    }
}

fn print_table(title: &str, rows: &[Row], notes: &[&str]) {
    let headers = ["measurement", "rovmap", "peer", "peer figure", "ratio", "runs"];
    let cells: Vec<[&str; 6]> =
        rows.iter().map(|r| [&*r.what, &*r.rovmap, &*r.peer_name, &*r.peer, &*r.ratio, &*r.runs]).collect();
    let mut widths = headers.map(|h| h.chars().count());
    for row in &cells {
        for (w, c) in widths.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cols: [&str; 6]| {
        let mut s = String::from("|");
        for (i, (c, w)) in cols.iter().zip(widths).enumerate() {
            let pad = w - c.chars().count();
            // Numbers right-aligned, names left-aligned.
            if matches!(i, 1 | 3 | 4 | 5) {
                s.push_str(&format!(" {}{c} |", " ".repeat(pad)));
            } else {
                s.push_str(&format!(" {c}{} |", " ".repeat(pad)));
            }
        }
        s
    };
    println!("\n## {title}\n");
    println!("{}", line(headers));
    let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w + 2)).collect();
    println!("|{}|", rule.join("|"));
    for row in cells {
        println!("{}", line(row));
    }
    if !notes.is_empty() {
        println!();
    }
    for note in notes {
        println!("- {note}");
    }
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let nproc = std::thread::available_parallelism().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    let os = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| format!(", Linux {}", s.trim()))
        .unwrap_or_default();
    format!("{cpu}, {nproc} logical CPUs{os} ({} {})", std::env::consts::OS, std::env::consts::ARCH)
}

fn profile() -> &'static str {
    if cfg!(debug_assertions) {
        "debug assertions ON (unoptimised build: figures are not meaningful)"
    } else {
        "optimised, debug assertions off (cargo bench profile)"
    }
}

fn rustc_version() -> String {
    std::process::Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()))
        .arg("--version")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "rustc (version unknown)".into())
}

// ---- inputs ----------------------------------------------------------------

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/robot_localization")
}

/// An uncompressed MCAP file of `chunks` chunks, each one message of `payload` bytes.
fn synthetic_mcap(chunks: usize, payload: usize) -> Vec<u8> {
    let options = mcap::WriteOptions::new().compression(None).chunk_size(Some(1));
    let mut writer =
        options.create(Cursor::new(Vec::with_capacity(chunks * (payload + 200) + (1 << 20)))).expect("writer");
    let schema = writer.add_schema("std_msgs/msg/UInt8MultiArray", "ros2msg", b"uint8[] data").expect("schema");
    let channel = writer.add_channel(schema, "/synthetic", "cdr", &BTreeMap::new()).expect("channel");
    let data: Vec<u8> = (0..payload).map(|i| (i * 31 % 251) as u8).collect();
    for i in 0..chunks {
        let t = 1_000_000_000 + i as u64 * 10_000_000;
        let header =
            mcap::records::MessageHeader { channel_id: channel, sequence: i as u32, log_time: t, publish_time: t };
        writer.write_to_known_channel(&header, &data).expect("write");
    }
    writer.finish().expect("finish");
    writer.into_inner().into_inner()
}

fn open(bytes: &[u8]) -> Recording {
    Recording::open(&mut MemorySource(bytes), &mut |_, _| {}).expect("open")
}

/// Reads every message with rovmap's reader: (messages, payload bytes).
fn rovmap_read_all(recording: &Recording, bytes: &[u8]) -> (u64, u64) {
    let mut source = MemorySource(bytes);
    let (mut n, mut total) = (0u64, 0u64);
    for m in recording.messages(&mut source, MessageFilter::default()) {
        let m = m.expect("message");
        n += 1;
        total += black_box(&m.data).len() as u64;
    }
    (n, total)
}

/// Reads every message with the mcap crate's linear reader: (messages, payload bytes).
fn mcap_read_all(bytes: &[u8]) -> (u64, u64) {
    let (mut n, mut total) = (0u64, 0u64);
    for m in mcap::MessageStream::new(bytes).expect("stream") {
        let m = m.expect("message");
        n += 1;
        total += black_box(&m.data).len() as u64;
    }
    (n, total)
}

// ---- the benchmarks --------------------------------------------------------

fn bench_open(b: &Bench, husky: &[u8]) -> Vec<Row> {
    let small = synthetic_mcap(2000, 1_000);
    let large = synthetic_mcap(2000, 50_000);
    let mut rows = Vec::new();
    for (name, bytes) in [
        ("Husky recording".to_string(), husky),
        ("synthetic, 2000 chunks x 1 KB".to_string(), &small[..]),
        ("synthetic, 2000 chunks x 50 KB".to_string(), &large[..]),
    ] {
        let chunks = match mcap::Summary::read(bytes).expect("summary") {
            Some(summary) => summary.chunk_indexes.len(),
            None => panic!("{name}: no summary"),
        };
        let (ours, n_ours) = b.median(|| open(bytes));
        let (peer, n_peer) = b.median(|| mcap::Summary::read(bytes).expect("summary"));
        rows.push(Row {
            what: format!("open {name} ({:.1} MB, {} chunks)", bytes.len() as f64 / MB, chunks),
            rovmap: micros(ours),
            peer_name: "mcap crate Summary::read".into(),
            peer: micros(peer),
            ratio: speed_ratio(ours, peer),
            runs: runs(n_ours, Some(n_peer)),
        });
    }
    rows
}

fn bench_read(b: &Bench, husky: &[u8]) -> Vec<Row> {
    let recording = open(husky);
    let (n, payload) = rovmap_read_all(&recording, husky);
    let (n_peer, payload_peer) = mcap_read_all(husky);
    assert_eq!((n, payload), (n_peer, payload_peer), "rovmap and the mcap crate read different messages");
    let (ours, n_ours) = b.median(|| rovmap_read_all(&recording, husky));
    let (peer, n_p) = b.median(|| mcap_read_all(husky));
    let mbs = |d: Duration| payload as f64 / MB / d.as_secs_f64();
    let msgs = |d: Duration| n as f64 / d.as_secs_f64();
    let what = format!("Husky, {n} messages, {:.1} MB payload", payload as f64 / MB);
    vec![
        Row {
            what: format!("full read (inflate + iterate): {what}"),
            rovmap: rate(mbs(ours) * MB, "B/s"),
            peer_name: "mcap crate MessageStream".into(),
            peer: rate(mbs(peer) * MB, "B/s"),
            ratio: speed_ratio(ours, peer),
            runs: runs(n_ours, Some(n_p)),
        },
        Row {
            what: "  same, in messages".into(),
            rovmap: rate(msgs(ours), "msg/s"),
            peer_name: "mcap crate MessageStream".into(),
            peer: rate(msgs(peer), "msg/s"),
            ratio: speed_ratio(ours, peer),
            runs: String::new(),
        },
    ]
}

fn bench_decode(b: &Bench, husky: &[u8]) -> Vec<Row> {
    let mut rows = Vec::new();

    // (a) the Husky IMU messages, CDR.
    let recording = open(husky);
    let channel = recording.channel_by_topic(IMU_TOPIC).expect("IMU topic");
    let decoder = MessageDecoder::new(
        &channel.schema_name,
        &channel.schema_encoding,
        &channel.schema_data,
        &channel.message_encoding,
    )
    .expect("IMU decoder");
    let mut source = MemorySource(husky);
    let imu: Vec<Vec<u8>> =
        recording.messages(&mut source, MessageFilter::topics([IMU_TOPIC])).map(|m| m.expect("message").data).collect();
    let cdr_bytes: usize = imu.iter().map(Vec::len).sum();
    let values: Vec<Value> = imu.iter().map(|d| decoder.decode(d).expect("decode")).collect();
    let json: Vec<Vec<u8>> = values.iter().map(|v| serde_json::to_vec(&v.to_json()).expect("json")).collect();
    let json_bytes: usize = json.iter().map(Vec::len).sum();
    let n = imu.len() as f64;
    let (ours, n_ours) = b.median(|| {
        for d in &imu {
            black_box(decoder.decode(black_box(d)).expect("decode"));
        }
    });
    let (peer, n_peer) = b.median(|| {
        for d in &json {
            black_box(serde_json::from_slice::<serde_json::Value>(black_box(d)).expect("json"));
        }
    });
    let peer_name = "JSON parse of the same messages (serde_json)*";
    rows.push(Row {
        what: format!("CDR decode, Husky IMU: {} messages", imu.len()),
        rovmap: rate(n / ours.as_secs_f64(), "msg/s"),
        peer_name: peer_name.into(),
        peer: rate(n / peer.as_secs_f64(), "msg/s"),
        ratio: speed_ratio(ours, peer),
        runs: runs(n_ours, Some(n_peer)),
    });
    rows.push(Row {
        what: format!("  same, in bytes (CDR {:.2} MB; JSON {:.2} MB)", cdr_bytes as f64 / MB, json_bytes as f64 / MB),
        rovmap: rate(cdr_bytes as f64 / ours.as_secs_f64(), "B/s"),
        peer_name: "  (MB/s of the JSON text)".into(),
        peer: rate(json_bytes as f64 / peer.as_secs_f64(), "B/s"),
        ratio: "(see msg/s)".into(),
        runs: String::new(),
    });

    // (c) the typed view over the decoded values.
    let (view, n_view) = b.median(|| {
        for v in &values {
            black_box(Imu::from_value(black_box(v)).expect("Imu view"));
        }
    });
    rows.push(Row {
        what: format!("typed view Imu::from_value, {} messages", values.len()),
        rovmap: rate(n / view.as_secs_f64(), "msg/s"),
        peer_name: "none".into(),
        peer: "-".into(),
        ratio: "-".into(),
        runs: runs(n_view, None),
    });

    // (b) a 1920x1080 bgr8 image.
    let definition = ros2_definition(Image::TYPE_NAME).expect("Image definition");
    let schema = parse_ros2msg(Image::TYPE_NAME, definition).expect("Image schema");
    let image = Image {
        height: 1080,
        width: 1920,
        encoding: "bgr8".into(),
        step: 1920 * 3,
        data: (0..1920 * 1080 * 3).map(|i| (i * 7 % 253) as u8).collect(),
        ..Default::default()
    };
    let bytes = encode_cdr(&schema, &image.to_value()).expect("encode image");
    let decoder =
        MessageDecoder::new(Image::TYPE_NAME, "ros2msg", definition.as_bytes(), "cdr").expect("Image decoder");
    assert_eq!(Image::from_value(&decoder.decode(&bytes).expect("decode")).expect("view"), image);
    let (ours, n_ours) = b.median(|| decoder.decode(black_box(&bytes)).expect("decode"));
    let (peer, n_peer) = b.median(|| black_box(&bytes[..]).to_vec());
    let len = bytes.len() as f64;
    rows.push(Row {
        what: format!("CDR decode, 1920x1080 bgr8 Image ({:.1} MB)", len / MB),
        rovmap: rate(len / ours.as_secs_f64(), "B/s"),
        peer_name: "memcpy of the same bytes (to_vec)".into(),
        peer: rate(len / peer.as_secs_f64(), "B/s"),
        ratio: format!("{} decode/memcpy", speed_ratio(ours, peer)),
        runs: runs(n_ours, Some(n_peer)),
    });
    rows
}

fn bench_ekf(b: &Bench, husky: &[u8], config: &EkfConfig) -> Vec<Row> {
    let replay = || {
        let mut source = MemorySource(husky);
        let recording = Recording::open(&mut source, &mut |_, _| {}).expect("open");
        let replay = replay_ekf(&recording, &mut source, config.clone(), &mut |_, _| {}).expect("replay");
        (recording.duration_secs(), replay)
    };
    let (duration, first) = replay();
    let last = first.trajectory.last().expect("trajectory");
    let messages = first.messages_read as f64;
    let (wall, n) = b.median(replay);
    let secs = wall.as_secs_f64();
    vec![
        Row {
            what: format!(
                "replay_ekf, Husky ({} messages, {:.0} s; open + read + decode + filter)",
                first.messages_read, duration
            ),
            rovmap: rate(messages / secs, "msg/s"),
            peer_name: "robot_localization (cannot run here: no ROS)".into(),
            peer: "-".into(),
            ratio: "-".into(),
            runs: runs(n, None),
        },
        Row {
            what: format!(
                "  same, wall time {:.1} ms; final x, y, z = {:.2}, {:.2}, {:.2}",
                secs * 1e3,
                last.state[0],
                last.state[1],
                last.state[2]
            ),
            rovmap: format!("{:.0}x real time", duration / secs),
            peer_name: "real-time factor instead of a peer ratio".into(),
            peer: "-".into(),
            ratio: "-".into(),
            runs: String::new(),
        },
    ]
}

/// The pose pipeline over the bundled demo (decode JPEG, segment, project, filter).
fn bench_pose_replay(b: &Bench, demo: &[u8]) -> Vec<Row> {
    let replay = || {
        let mut source = MemorySource(demo);
        let recording = Recording::open(&mut source, &mut |_, _| {}).expect("open demo");
        let replay =
            rovmap_core::pipeline::offline::replay_pose(&recording, &mut source, Default::default(), &mut |_, _| {})
                .expect("replay demo");
        (recording.duration_secs(), replay.counts.overhead_frames)
    };
    let (duration, frames) = replay();
    let (wall, n) = b.median(replay);
    let secs = wall.as_secs_f64();
    vec![Row {
        what: format!("replay_pose, demo ({duration:.0} s, {frames} overhead frames; JPEG decode + segment + project + EKF), wall {:.0} ms", secs * 1e3),
        rovmap: format!("{:.1}x real time", duration / secs),
        peer_name: "real time (the lab ran it live)".into(),
        peer: "1x".into(),
        ratio: format!("{:.1}x", duration / secs),
        runs: runs(n, None),
    }]
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is not supported.
    let quick = std::env::var("ROVMAP_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0");
    let b = Bench { quick };
    let started = Instant::now();

    let dir = fixtures();
    let husky = std::fs::read(dir.join("husky_bag1.mcap")).expect("read fixtures/robot_localization/husky_bag1.mcap");
    let yaml = std::fs::read_to_string(dir.join("husky_bag1_ekf.yaml")).expect("read husky_bag1_ekf.yaml");
    let config = EkfConfig::from_ros_yaml(&yaml, None).expect("EKF config");

    println!("# rovmap foundation benchmarks");
    println!();
    println!("machine:  {}", machine());
    println!("build:    {}; {}", profile(), rustc_version());
    println!(
        "method:   {}; inputs held in memory",
        if quick {
            "ROVMAP_BENCH_QUICK: one run per figure, no warm-up (CI smoke run; figures are noisy)"
        } else {
            "one warm-up, then >= 5 runs and >= 1 s per figure, median reported"
        }
    );
    println!("ratio:    speed of rovmap / speed of the peer, same input, same run (> 1: rovmap faster)");
    println!("runs:     timed runs, rovmap/peer");

    print_table(
        "1. MCAP open (footer + summary + chunk indexes), µs per open",
        &bench_open(&b, &husky),
        &[
            "the two synthetic files have the same chunk count and 40x different sizes: open time follows the \
             number of chunk indexes, not the file size",
            "rovmap's open also builds its channel table and reads metadata records; Summary::read only parses",
        ],
    );
    print_table(
        "2. Full read of all messages (inflate + iterate, no decode)",
        &bench_read(&b, &husky),
        &[
            "payload = uncompressed message bytes; both readers yield the same messages (checked)",
            "rovmap: chunk-indexed reader in log-time order, zstd inflated by libzstd (C, one call into a buffer of the declared size); \
             peer: linear stream in file order, zstd inflated by libzstd's streaming API",
        ],
    );
    print_table(
        "3. Decode throughput",
        &bench_decode(&b, &husky),
        &[
            "* no schema-driven (dynamic) ROS 2 CDR decoder is available to this workspace to compare with; the JSON parse \
             (Value::to_json, encoded once beforehand, parsed into serde_json::Value) is a reference point, not a peer",
            "the image decode copies the pixel buffer once into Value::Bytes, hence the memcpy peer",
            "typed view: no peer (it is rovmap's own value-tree accessor)",
        ],
    );
    print_table(
        "4. EKF (robot_localization-compatible ekf_node)",
        &bench_ekf(&b, &husky, &config),
        &[
            "robot_localization (C++/ROS 2) cannot run in this environment, so the figure is reported as a \
             real-time factor (recording duration / wall time) instead of a peer ratio",
            "messages = /tf_static + the configured sensor topics (odom0, imu0); /fix is not read",
        ],
    );
    match std::fs::read(dir.join("../demo.mcap")) {
        Ok(demo) => print_table(
            "5. Pose pipeline replay (native, one thread)",
            &bench_pose_replay(&b, &demo),
            &["the browser runs the same engine compiled to wasm"],
        ),
        Err(e) => println!("\n(5. pose pipeline replay skipped: fixtures/demo.mcap: {e})"),
    }
    println!("\n(total benchmark time {:.1} s)", started.elapsed().as_secs_f64());
}
