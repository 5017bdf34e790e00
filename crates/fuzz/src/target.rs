//! The fuzz target: open a recording, read and decode every message, read each
//! through the typed view of its schema, replay them through an EKF node, and
//! run the pipeline's own EKF replay.
//!
//! Everything here is deterministic and silent; the only output is the
//! [`Observation`] the fuzzer uses as a cheap stand-in for coverage.

use std::collections::BTreeSet;
use std::sync::OnceLock;

use rovmap_core::decode::{Value, ViewError};
use rovmap_core::ekf::config::EkfConfig;
use rovmap_core::ekf::node::EkfNode;
use rovmap_core::msgs::{
    ros_type_of, CameraInfo, CompressedImage, Float64, FluidPressure, Image, Imu, Odometry, PoseStamped,
    PoseWithCovarianceStamped, RosMessage, TfMessage, TwistWithCovarianceStamped,
};
use rovmap_core::pipeline::{replay_ekf, ChannelDecoders, DecodedMessage};
use rovmap_core::recording::{Access, MemorySource, MessageFilter, Recording};

use crate::inputs::Kinds;
use crate::oracle::Recovered;

/// The IMU topic the target's EKF listens to (the husky fixture's).
pub const IMU_TOPIC: &str = "/imu/data";
/// The odometry topic the target's EKF listens to (the husky fixture's).
pub const ODOM_TOPIC: &str = "/husky_velocity_controller/odom";
/// The pose topic the target's EKF listens to.
pub const POSE_TOPIC: &str = "/pose";
/// The twist topic the target's EKF listens to.
pub const TWIST_TOPIC: &str = "/twist";

/// The robot_localization parameters of the target's EKF node: an IMU and an
/// odometry input as in the husky test, plus a differential pose and a twist input.
pub const EKF_YAML: &str = r#"
fuzz_ekf:
  ros__parameters:
    frequency: 30.0
    sensor_timeout: 0.1
    two_d_mode: false
    odom_frame: odom
    base_link_frame: base_link
    world_frame: odom
    odom0: /husky_velocity_controller/odom
    odom0_config: [true, true, false,
                   false, false, false,
                   true, true, true,
                   false, false, false,
                   false, false, false]
    odom0_pose_rejection_threshold: 5.0
    imu0: /imu/data
    imu0_config: [false, false, false,
                  true,  true,  true,
                  false, false, false,
                  true,  true,  false,
                  true,  true,  true]
    imu0_remove_gravitational_acceleration: true
    pose0: /pose
    pose0_config: [true, true, true,
                   true, true, true,
                   false, false, false,
                   false, false, false,
                   false, false, false]
    pose0_differential: true
    twist0: /twist
    twist0_config: [false, false, false,
                    false, false, false,
                    true, true, true,
                    true, true, true,
                    false, false, false]
"#;

/// The parsed [`EKF_YAML`], parsed once.
pub fn ekf_config() -> &'static EkfConfig {
    static CONFIG: OnceLock<EkfConfig> = OnceLock::new();
    CONFIG.get_or_init(|| EkfConfig::from_ros_yaml(EKF_YAML, None).expect("the fuzz target's EKF configuration parses"))
}

/// What one run of the target saw: the cheap "coverage" the fuzzer keys its corpus on.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Observation {
    /// Whether [`Recording::open`] succeeded.
    pub opened: bool,
    /// Whether the recording was opened from its indexes (not scanned).
    pub indexed: bool,
    /// Messages decoded.
    pub messages: u64,
    /// Distinct problems (errors and warnings), normalised by [`normalize_problem`].
    pub problems: BTreeSet<String>,
    /// Bit `i` set: a message was read through typed view `i` (see [`VIEW_NAMES`]).
    pub views: u32,
    /// Bit `i` set: reading a message through view `i` failed.
    pub view_errors: u32,
    /// What rovmap's open and read recovered, for the oracle ([`crate::oracle`]).
    pub recovered: Option<Recovered>,
}

/// The typed views the target tries, in the bit order of [`Observation::views`].
pub const VIEW_NAMES: [&str; 13] = [
    Imu::TYPE_NAME,
    Odometry::TYPE_NAME,
    TfMessage::TYPE_NAME,
    CameraInfo::TYPE_NAME,
    Image::TYPE_NAME,
    CompressedImage::TYPE_NAME,
    FluidPressure::TYPE_NAME,
    Float64::TYPE_NAME,
    PoseStamped::TYPE_NAME,
    PoseWithCovarianceStamped::TYPE_NAME,
    TwistWithCovarianceStamped::TYPE_NAME,
    "rgb",
    "compressed rgb",
];

impl Observation {
    /// The observation's features, each a 64-bit hash: every distinct problem
    /// alone and with the number of decoded messages bucketed by log2, every
    /// view that worked or failed, and the message bucket with how the file
    /// was opened. An input with a feature no earlier input had joins the corpus.
    pub fn features(&self) -> Vec<u64> {
        let bucket = 64 - self.messages.leading_zeros();
        let feature = |tag: u8, a: &[u8], b: u32| {
            let mut h = Fnv::new();
            h.write(&[tag]);
            h.write(a);
            h.write(&b.to_le_bytes());
            h.finish()
        };
        let mut out = vec![feature(0, &[self.opened as u8, self.indexed as u8], bucket)];
        for bit in 0..32 {
            if self.views & (1 << bit) != 0 {
                out.push(feature(1, &[], bit));
            }
            if self.view_errors & (1 << bit) != 0 {
                out.push(feature(2, &[], bit));
            }
        }
        for p in &self.problems {
            out.push(feature(3, p.as_bytes(), 0));
            out.push(feature(4, p.as_bytes(), bucket));
        }
        out
    }

    pub(crate) fn problem(&mut self, text: impl AsRef<str>) {
        self.problems.insert(normalize_problem(text.as_ref()));
    }
}

/// FNV-1a, 64 bits: a hash that is the same on every platform and Rust version.
#[derive(Clone, Copy, Debug)]
pub struct Fnv(u64);

impl Fnv {
    /// A fresh hasher.
    pub fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    /// Mixes in bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }

    /// The hash of `bytes`.
    pub fn hash(bytes: &[u8]) -> u64 {
        let mut h = Fnv::new();
        h.write(bytes);
        h.finish()
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Fnv::new()
    }
}

/// A problem message reduced to its kind: back-quoted names (topics, types,
/// which mutations vary endlessly) and every word holding a digit (offsets,
/// sizes, hex CRCs) removed; then the first 40 characters outside brackets,
/// plus the first 40 of its last `: `-separated part (the innermost cause).
pub fn normalize_problem(text: &str) -> String {
    let mut out = String::with_capacity(text.len().min(256));
    let mut word = String::new();
    let mut quoted = false;
    let flush = |word: &mut String, out: &mut String| {
        if !word.bytes().any(|b| b.is_ascii_digit()) {
            out.push_str(word);
        }
        word.clear();
    };
    for c in text.chars().take(4096) {
        if c == '`' {
            quoted = !quoted;
            out.push('`');
        } else if quoted {
        } else if c.is_alphanumeric() || c == '_' {
            word.push(c);
        } else {
            flush(&mut word, &mut out);
            out.push(c);
        }
    }
    flush(&mut word, &mut out);
    // Without bracketed details (byte lists; in the head, schema names too).
    let strip = |text: &str, open: &[char], close: &[char]| -> String {
        let mut depth = 0usize;
        text.chars()
            .filter(|c| {
                if open.contains(c) {
                    depth += 1;
                } else if close.contains(c) {
                    depth = depth.saturating_sub(1);
                } else {
                    return depth == 0;
                }
                false
            })
            .collect()
    };
    let head: String = strip(&out, &['(', '['], &[')', ']']).chars().take(40).collect();
    let out = strip(&out, &['['], &[']']);
    match out.rsplit_once(": ") {
        Some((_, last)) => format!("{head}|{}", last.chars().take(40).collect::<String>()),
        None => head,
    }
}

/// Which parts of the target run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Target {
    /// Replay the messages through the EKF node (on by default; off to explore
    /// the decoders past a known EKF bug).
    pub ekf: bool,
    /// Compare the messages recovered with the `mcap` crate's linear reader
    /// ([`crate::oracle`]; on by default).
    pub oracle: bool,
    /// The input kinds a run fuzzes (all by default).
    pub kinds: Kinds,
    /// Losses the oracle explains by a known core gap ([`crate::oracle::gap`])
    /// are findings too (off by default, so that the CI run tests for new
    /// losses; on to check a fix of the core).
    pub strict_oracle: bool,
}

impl Default for Target {
    fn default() -> Self {
        Target { ekf: true, oracle: true, kinds: Kinds::ALL, strict_oracle: false }
    }
}

/// Runs the target on one input; panics only if rovmap-core does.
pub fn fuzz_one(data: &[u8]) {
    let _ = observe(data);
}

/// Runs the whole target on one input and reports what it saw.
pub fn observe(data: &[u8]) -> Observation {
    observe_with(data, Target::default())
}

/// Runs the parts of the target `target` selects on one input.
pub fn observe_with(data: &[u8], target: Target) -> Observation {
    let mut seen = Observation::default();
    let mut source = MemorySource(data);
    let recording = match Recording::open(&mut source, &mut |_, _| {}) {
        Ok(r) => r,
        Err(e) => {
            seen.problem(e.to_string());
            return seen;
        }
    };
    seen.opened = true;
    match &recording.access {
        Access::Indexed => seen.indexed = true,
        Access::Scanned(report) => {
            seen.problem(format!("scanned: {}", report.reason));
            if let Some(stopped) = &report.stopped {
                seen.problem(format!("scan stopped: {stopped}"));
            }
        }
    }
    for w in &recording.warnings {
        seen.problem(w);
    }
    let _ = (recording.duration_secs(), recording.channel_by_topic(IMU_TOPIC));
    // Every message as stored, for the oracle.
    let mut recovered = Recovered {
        indexed: seen.indexed,
        chunk_offsets: recording.chunk_record_offsets().collect(),
        ..Recovered::default()
    };
    for message in recording.messages(&mut source, MessageFilter::default()) {
        match message {
            Ok(_) => recovered.messages += 1,
            Err(_) => recovered.read_errors += 1,
        }
    }
    seen.recovered = Some(recovered);

    let mut decoders = ChannelDecoders::new(&recording);
    for id in recording.channels.keys() {
        if let Err(e) = decoders.decoder(*id) {
            seen.problem(e);
        }
    }
    let mut node = EkfNode::new(ekf_config().clone());
    let mut node_warnings = Vec::new();
    let mut read_warnings = Vec::new();
    let mut messages = 0u64;
    let mut view_results = Vec::new();
    {
        let decoded = decoders.read(&recording, &mut source, MessageFilter::default(), &mut read_warnings);
        for message in decoded {
            messages += 1;
            view(&message, &mut view_results);
            if !target.ekf {
                continue;
            }
            if ros_type_of(&message.schema_name) == TfMessage::TYPE_NAME {
                if let Ok(tf) = TfMessage::from_value(&message.value) {
                    node_warnings.extend(node.handle_tf_static(&tf));
                }
            } else {
                drop(node.handle_message(&message.topic, message.log_time_secs(), &message.value));
            }
        }
    }
    drop(node.finish());
    if target.ekf {
        // The pipeline's own replay (as the CLI and the browser run it).
        match replay_ekf(&recording, &mut source, ekf_config().clone(), &mut |_, _| {}) {
            Ok(replay) => {
                for w in &replay.warnings {
                    seen.problem(format!("replay: {w}"));
                }
            }
            Err(e) => seen.problem(e.to_string()),
        }
    }
    seen.messages = messages;
    for (bit, result) in view_results {
        match result {
            Ok(()) => seen.views |= 1 << bit,
            Err(e) => {
                seen.view_errors |= 1 << bit;
                seen.problem(e);
            }
        }
    }
    for w in read_warnings.iter().chain(&node_warnings) {
        seen.problem(w);
    }
    for report in node.reports() {
        if let Some(problem) = &report.last_problem {
            seen.problem(problem);
        }
    }
    seen
}

/// Reads `message` through the typed view its schema names (and converts
/// images to RGB), recording `(view bit, outcome)`.
fn view(message: &DecodedMessage, out: &mut Vec<(u32, Result<(), String>)>) {
    fn typed<T: RosMessage>(value: &Value) -> Result<T, ViewError> {
        let typed = T::from_value(value)?;
        // The view's own layout must be writable too.
        drop(typed.to_value());
        Ok(typed)
    }
    let name = ros_type_of(&message.schema_name);
    let Some(bit) = VIEW_NAMES.iter().position(|n| *n == name) else { return };
    let bit = bit as u32;
    let value = &message.value;
    let result: Result<(), String> = match bit {
        0 => typed::<Imu>(value).map(drop).map_err(|e| e.to_string()),
        1 => typed::<Odometry>(value).map(drop).map_err(|e| e.to_string()),
        2 => typed::<TfMessage>(value).map(drop).map_err(|e| e.to_string()),
        3 => typed::<CameraInfo>(value).map(drop).map_err(|e| e.to_string()),
        4 => match typed::<Image>(value) {
            Ok(image) => {
                // Whatever size the header claims: the core bounds the conversion.
                out.push((11, image.to_rgb().map(drop).map_err(|e| e.to_string())));
                Ok(())
            }
            Err(e) => Err(e.to_string()),
        },
        5 => match typed::<CompressedImage>(value) {
            Ok(image) => {
                // Whatever size the PNG or JPEG header claims: the core has a pixel limit.
                out.push((12, image.to_rgb().map(drop).map_err(|e| e.to_string())));
                Ok(())
            }
            Err(e) => Err(e.to_string()),
        },
        6 => typed::<FluidPressure>(value).map(drop).map_err(|e| e.to_string()),
        7 => typed::<Float64>(value).map(drop).map_err(|e| e.to_string()),
        8 => typed::<PoseStamped>(value).map(drop).map_err(|e| e.to_string()),
        9 => typed::<PoseWithCovarianceStamped>(value).map(drop).map_err(|e| e.to_string()),
        _ => typed::<TwistWithCovarianceStamped>(value).map(drop).map_err(|e| e.to_string()),
    };
    out.push((bit, result));
}

/// Width and height a PNG or JPEG header declares, if it can be found.
pub fn compressed_dimensions(data: &[u8]) -> Option<(u32, u32)> {
    if data.starts_with(b"\x89PNG\r\n\x1a\n") {
        let w = u32::from_be_bytes(data.get(16..20)?.try_into().ok()?);
        let h = u32::from_be_bytes(data.get(20..24)?.try_into().ok()?);
        return Some((w, h));
    }
    if !data.starts_with(&[0xff, 0xd8]) {
        return None;
    }
    // Walk the JPEG marker segments up to a start-of-frame.
    let mut i = 2;
    while i + 4 <= data.len() {
        if data[i] != 0xff {
            return None;
        }
        let marker = data[i + 1];
        if marker == 0xff {
            i += 1;
            continue;
        }
        let len = u16::from_be_bytes([data[i + 2], data[i + 3]]) as usize;
        let is_sof = matches!(marker, 0xc0..=0xcf) && !matches!(marker, 0xc4 | 0xc8 | 0xcc);
        if is_sof {
            let h = u16::from_be_bytes(data.get(i + 5..i + 7)?.try_into().ok()?);
            let w = u16::from_be_bytes(data.get(i + 7..i + 9)?.try_into().ok()?);
            return Some((w as u32, h as u32));
        }
        i += 2 + len;
    }
    None
}
