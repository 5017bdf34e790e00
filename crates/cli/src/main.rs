//! `rovmap`: the command-line face of rovmap-core. Every command is a thin
//! adapter: it reads files, calls the core, prints and writes results.

mod file_source;
mod litter;
mod pose;

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use rovmap_core::ekf::config::{EkfConfig, FilterNode};
use rovmap_core::ekf::filter::index::*;
use rovmap_core::pipeline::session::{Session, SessionError};
use rovmap_core::pipeline::{self, export, roles::candidate_roles, ChannelDecoders};
use rovmap_core::recording::bag::{bag_file_order, BagMetadata, BAG_METADATA_FILE};
use rovmap_core::recording::{Access, MessageFilter, Recording, RecordingError};
use rovmap_core::roslaunch::LaunchFile;

use file_source::FileSource;

#[derive(Parser)]
#[command(name = "rovmap", version, about = "Replay BlueROV2 pool recordings (MCAP) through rovmap's pipeline")]
struct Cli {
    /// Largest decoded message, in MiB: a message whose values would take more
    /// (a decode bomb, or a huge array) is refused with an error naming it.
    #[arg(long, global = true, default_value_t = rovmap_core::decode::MAX_DECODED_MESSAGE_BYTES >> 20)]
    max_message_mib: u64,
    #[command(subcommand)]
    command: Command,
}

/// `--max-message-mib` in bytes, set once by `main` before any recording is
/// opened (a process-wide setting of this binary, read by `open` and
/// `open_session`).
static MAX_DECODED_MESSAGE_BYTES: std::sync::OnceLock<u64> = std::sync::OnceLock::new();

fn max_decoded_message_bytes() -> u64 {
    *MAX_DECODED_MESSAGE_BYTES.get().unwrap_or(&rovmap_core::decode::MAX_DECODED_MESSAGE_BYTES)
}

#[derive(Subcommand)]
enum Command {
    /// Topics, types, encodings, counts, rates, duration, and what each topic could feed.
    Info {
        /// Also read and check every chunk (CRC, size, records): problems are
        /// listed by byte offset, and the exit status is 1 if there are any.
        #[arg(long)]
        verify: bool,
        /// The recording (.mcap, .bag, or a bag folder).
        recording: PathBuf,
    },
    /// Write a recording (a ROS 1 bag, a split bag folder, an MCAP file) as one standard MCAP file: every channel with its schema as recorded (ros1msg for a ROS 1 bag), every message, with a summary and indexes.
    Convert {
        /// The MCAP file to write.
        #[arg(long, short)]
        output: PathBuf,
        /// The recording (.mcap, .bag, or a bag folder).
        recording: PathBuf,
    },
    /// Run robot_localization's filter (ekf_node, or ukf_node when the file says `filter_type: ukf`) over a recording; write the trajectory as TUM and CSV.
    Ekf {
        /// robot_localization's configuration: a ROS 2 parameter file (YAML) or a roslaunch file (.launch, .test; its includes and rosparam files are looked for beside it).
        #[arg(long)]
        config: PathBuf,
        #[command(flatten)]
        node: pose::FilterNodeArgs,
        /// A roslaunch file whose static_transform_publisher nodes give static transforms (the recording's /tf_static wins); repeatable.
        #[arg(long = "tf", value_name = "LAUNCH")]
        transforms: Vec<PathBuf>,
        /// Output prefix: writes PREFIX.tum and PREFIX.csv (default: the recording's name + `_ekf`).
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// The recording (.mcap, .bag, or a bag folder).
        recording: PathBuf,
    },
    /// Run the pose pipeline (overhead camera + IMU + barometer -> EKF); write TUM and CSV, print RMSE.
    Pose {
        /// Experiment profile (TOML, or JSON by extension); default: the lab's.
        #[arg(long)]
        profile: Option<PathBuf>,
        #[command(flatten)]
        cameras: pose::CameraFiles,
        #[command(flatten)]
        node: pose::FilterNodeArgs,
        /// Check points (CSV `stamp_secs,x,y[,z]`), e.g. the tank corners.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Output prefix: writes PREFIX.tum and PREFIX.csv (default: the recording's name + `_pose`).
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// Threads for the overhead frames' decoding and segmentation, run ahead of the
        /// sequential filter; default: every core. The results are the same for any number.
        #[arg(long)]
        threads: Option<usize>,
        /// The recording (.mcap, .bag, or a bag folder).
        recording: PathBuf,
    },
    /// The whole pipeline: pose, litter detections, tracks and the map; writes the map (JSON, CSV), a report (JSON) and the trajectory.
    Process {
        /// Experiment profile (TOML, or JSON by extension); default: the lab's.
        #[arg(long)]
        profile: Option<PathBuf>,
        #[command(flatten)]
        cameras: pose::CameraFiles,
        #[command(flatten)]
        node: pose::FilterNodeArgs,
        #[command(flatten)]
        model: litter::ModelArgs,
        /// Litter ground truth (JSON or CSV with x, y[, class, id]); default: the recording's metadata.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Output prefix: writes PREFIX_map.json/.csv, PREFIX_report.json, PREFIX_pose.tum/.csv.
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// Also write the results as MCAP for Foxglove or Lichtblick: pose (Odometry, /tf), image
        /// annotations, maps and ground truth (SceneUpdate), the report as metadata; and
        /// OUT.layout.json, a layout that opens panels on them.
        #[arg(long, value_name = "OUT.mcap")]
        mcap: Option<PathBuf>,
        /// With --mcap: copy the recording's own topics in, so one file opens everything.
        #[arg(long, requires = "mcap")]
        with_source: bool,
        /// Threads for the frame stages (decoding, segmentation, detection), run ahead of the
        /// sequential filter; default: every core. The results are the same for any number.
        #[arg(long)]
        threads: Option<usize>,
        /// The recording (.mcap, .bag, or a bag folder).
        recording: PathBuf,
    },
    /// Detect litter in images; writes each with its boxes drawn as NAME_boxes.png and prints the boxes as JSON lines.
    Detect {
        #[command(flatten)]
        model: litter::ModelArgs,
        /// Confidence threshold.
        #[arg(long, default_value_t = 0.25)]
        confidence: f32,
        /// Folder for the drawn images (default: beside each image).
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// Images (JPEG, PNG).
        images: Vec<PathBuf>,
    },
    /// Compare a litter map with ground truth: RMSE, precision, recall, duplicates.
    Eval {
        /// The map (JSON or CSV from `rovmap process`).
        map: PathBuf,
        /// Ground truth (JSON or CSV with x, y[, class, id]).
        truth: PathBuf,
        /// Pairs farther apart than this are not matched, metres.
        #[arg(long, default_value_t = 0.3)]
        gate: f64,
        /// Print the evaluation as JSON.
        #[arg(long)]
        json: bool,
    },
    /// What rovmap will do with each file (a robot_localization YAML, a profile, a camera calibration): what it
    /// uses, ignores and why, what it cannot honour. Exit 0 when every file is usable, 1 otherwise.
    Check {
        /// The files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Print decoded messages as JSON lines (log time, topic, message), like `mcap cat --json`.
    Cat {
        /// The recording (.mcap, .bag, or a bag folder).
        recording: PathBuf,
        /// Only these topics (repeatable).
        #[arg(long)]
        topic: Vec<String>,
        /// Stop after this many messages.
        #[arg(long)]
        limit: Option<usize>,
    },
}

fn main() {
    let cli = Cli::parse();
    MAX_DECODED_MESSAGE_BYTES.get_or_init(|| cli.max_message_mib.saturating_mul(1 << 20));
    if let Err(e) = run(cli) {
        eprintln!("rovmap: error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Info { recording, verify } => info(&recording, verify),
        Command::Check { files } => check(&files),
        Command::Convert { recording, output } => convert(&recording, &output),
        Command::Ekf { config, node, transforms, output, recording } => {
            ekf(&config, &node.over(FilterNode::default()), &transforms, output, &recording)
        }
        Command::Cat { recording, topic, limit } => cat(&recording, topic, limit),
        Command::Pose { profile, cameras, node, truth, output, threads, recording } => {
            let profile = pose::read_profile(profile.as_deref(), &cameras, &node)?;
            pose::pose(&recording, profile, truth.as_deref(), output, threads)
        }
        Command::Process { profile, cameras, node, model, truth, output, mcap, with_source, threads, recording } => {
            litter::process(
                &recording,
                pose::read_profile(profile.as_deref(), &cameras, &node)?,
                &model,
                truth.as_deref(),
                output,
                mcap.map(|path| (path, with_source)),
                threads,
            )
        }
        Command::Detect { model, confidence, output, images } => {
            litter::detect(&model, confidence, &images, output.as_deref())
        }
        Command::Eval { map, truth, gate, json } => litter::eval(&map, &truth, gate, json),
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
fn progress_bar(message: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({eta} left)") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(message.to_string());
    bar
}

/// The files of a recording: the file itself, or a `ros2 bag record`
/// folder's MCAP files in recording order (by its `metadata.yaml` when
/// there), with that metadata.
fn recording_files(path: &Path) -> Result<(Vec<PathBuf>, Option<BagMetadata>)> {
    if !path.is_dir() {
        return Ok((vec![path.to_path_buf()], None));
    }
    let names: Vec<String> = std::fs::read_dir(path)
        .with_context(|| format!("cannot list `{}`", path.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let metadata = match std::fs::read_to_string(path.join(BAG_METADATA_FILE)) {
        Ok(text) => Some(BagMetadata::parse(&text).map_err(|e| anyhow::anyhow!("`{}`: {e}", path.display()))?),
        Err(_) => None,
    };
    let order = bag_file_order(&names, metadata.as_ref()).map_err(|e| anyhow::anyhow!("`{}`: {e}", path.display()))?;
    Ok((order.into_iter().map(|i| path.join(&names[i])).collect(), metadata))
}

/// The recording's files as one source, and where each lies in it.
fn open_files(path: &Path) -> Result<(FileSource, Vec<PathBuf>, Option<BagMetadata>)> {
    let (files, metadata) = recording_files(path)?;
    let source = FileSource::open_all(&files).with_context(|| format!("cannot open `{}`", path.display()))?;
    Ok((source, files, metadata))
}

/// Names the file of a split recording's failing part.
fn part_context(files: &[PathBuf], e: &RecordingError) -> String {
    match e {
        RecordingError::Part { part, .. } => files.get(part - 1).map(|f| format!(" (`{}`)", f.display())),
        _ => None,
    }
    .unwrap_or_default()
}

fn open(path: &Path) -> Result<(Recording, FileSource)> {
    let (mut source, files, metadata) = open_files(path)?;
    let bar = progress_bar("scanning", source.len());
    let spans = source.spans();
    let mut recording = Recording::open_parts(&mut source, &spans, &mut |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    })
    .map_err(|e| {
        let context = format!("`{}`{} is not a readable recording", path.display(), part_context(&files, &e));
        anyhow::Error::from(e).context(context)
    })?;
    bar.finish_and_clear();
    recording.max_decoded_message_bytes = max_decoded_message_bytes();
    warn_about(path, &recording, metadata.as_ref());
    Ok((recording, source))
}

/// A session over the recording (the page's `Session`, natively).
fn open_session(path: &Path) -> Result<Session<FileSource>> {
    let (source, files, metadata) = open_files(path)?;
    let bar = progress_bar("scanning", source.len());
    let spans = source.spans();
    let mut session = Session::open_parts(source, &spans, &mut |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    })
    .map_err(|e| {
        let context = match &e {
            SessionError::Recording(r) => part_context(&files, r),
            _ => String::new(),
        };
        anyhow::Error::from(e).context(format!("`{}`{context} is not a readable recording", path.display()))
    })?;
    bar.finish_and_clear();
    if max_decoded_message_bytes() != session.recording().max_decoded_message_bytes {
        session.set_max_decoded_message_bytes(max_decoded_message_bytes());
    }
    warn_about(path, session.recording(), metadata.as_ref());
    Ok(session)
}

/// How the recording was read, when not by its index, and what was wrong with it.
fn warn_about(path: &Path, recording: &Recording, bag: Option<&BagMetadata>) {
    for difference in bag.map(|b| b.count_differences(recording)).unwrap_or_default() {
        eprintln!("rovmap: warning: `{}`: {difference}", path.display());
    }
    if let Access::Scanned(report) = &recording.access {
        eprintln!("rovmap: warning: `{}`: {}", path.display(), report.describe());
    }
    for w in &recording.warnings {
        eprintln!("rovmap: warning: `{}`: {w}", path.display());
    }
}

fn info(path: &Path, verify: bool) -> Result<()> {
    let (recording, mut source) = open(path)?;
    let mut out = std::io::stdout().lock();
    let access = match &recording.access {
        Access::Indexed => format!("indexed ({})", recording.container.index_name()),
        Access::Scanned(r) => {
            format!("scanned: {}", r.describe())
        }
    };
    writeln!(out, "recording: {} ({})", path.display(), recording.container.name())?;
    writeln!(out, "size:      {:.1} MB, {access}", recording.size_bytes as f64 / 1e6)?;
    writeln!(
        out,
        "duration:  {:.3} s (log time {:.3} .. {:.3} s)",
        recording.duration_secs(),
        recording.start_nanos as f64 * 1e-9,
        recording.end_nanos as f64 * 1e-9
    )?;
    writeln!(out, "messages:  {}", recording.message_count)?;
    writeln!(out)?;
    let width = recording.channels.values().map(|c| c.topic.len()).max().unwrap_or(5).max(5);
    let type_width = recording.channels.values().map(|c| c.schema_name.len()).max().unwrap_or(4).max(4);
    writeln!(
        out,
        "{:width$}  {:type_width$}  {:<14}  {:>8}  {:>8}  could be",
        "topic", "type", "encoding", "count", "rate Hz"
    )?;
    let duration = recording.duration_secs();
    for c in recording.channels.values() {
        let count = c.message_count.map(|n| n.to_string()).unwrap_or_else(|| "?".into());
        let rate = match c.message_count {
            Some(n) if n > 1 && duration > 0.0 => format!("{:.2}", (n - 1) as f64 / duration),
            _ => "-".into(),
        };
        let roles: Vec<&str> = candidate_roles(&c.schema_name).iter().map(|r| r.describe()).collect();
        let roles = if roles.is_empty() { "-".to_string() } else { roles.join(", ") };
        let encoding =
            format!("{}/{}", if c.schema_encoding.is_empty() { "-" } else { &c.schema_encoding }, c.message_encoding);
        writeln!(
            out,
            "{:width$}  {:type_width$}  {encoding:<14}  {count:>8}  {rate:>8}  {roles}",
            c.topic, c.schema_name
        )?;
    }
    if !recording.metadata.is_empty() {
        writeln!(out)?;
        for m in &recording.metadata {
            writeln!(out, "metadata `{}`: {} keys", m.name, m.entries.len())?;
        }
    }
    if verify {
        drop(out);
        let bar = progress_bar("verifying", recording.size_bytes);
        let report = recording.verify(&mut source, &mut |done, total| {
            bar.set_length(total);
            bar.set_position(done);
        });
        bar.finish_and_clear();
        let mut out = std::io::stdout().lock();
        writeln!(out)?;
        writeln!(
            out,
            "verified:  {} chunks, {:.1} MB: {}",
            report.chunks,
            report.bytes as f64 / 1e6,
            if report.problems.is_empty() {
                "all intact".to_string()
            } else {
                plural(report.problems.len(), "problem")
            }
        )?;
        for problem in &report.problems {
            writeln!(out, "  {problem}")?;
        }
        if !report.problems.is_empty() {
            anyhow::bail!("`{}`: {} found by --verify", path.display(), plural(report.problems.len(), "problem"));
        }
    }
    Ok(())
}

/// Writes `PREFIX.tum` and `PREFIX.csv`; the prefix defaults to the
/// recording's path with `_SUFFIX` appended to its stem.
fn write_trajectory(
    recording: &Path,
    output: Option<PathBuf>,
    suffix: &str,
    trajectory: &[rovmap_core::ekf::node::FilteredState],
) -> Result<(PathBuf, PathBuf)> {
    let prefix = output.unwrap_or_else(|| {
        let stem =
            recording.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "recording".into());
        recording.with_file_name(format!("{stem}_{suffix}"))
    });
    let (tum, csv) = (prefix.with_extension("tum"), prefix.with_extension("csv"));
    std::fs::write(&tum, export::tum(trajectory)).with_context(|| format!("cannot write `{}`", tum.display()))?;
    std::fs::write(&csv, export::csv(trajectory)).with_context(|| format!("cannot write `{}`", csv.display()))?;
    Ok((tum, csv))
}

/// Reads the files a launch file names (includes, rosparam files): by
/// absolute path, else beside the launch file.
fn read_beside(launch: &Path) -> impl FnMut(&str) -> Option<String> {
    let dir = launch.parent().map(Path::to_path_buf).unwrap_or_default();
    move |name: &str| {
        let path = Path::new(name);
        let path = if path.is_absolute() { path.to_path_buf() } else { dir.join(path) };
        std::fs::read_to_string(path).ok()
    }
}

fn ekf(
    config_path: &Path,
    node: &FilterNode,
    transforms: &[PathBuf],
    output: Option<PathBuf>,
    path: &Path,
) -> Result<()> {
    let text =
        std::fs::read_to_string(config_path).with_context(|| format!("cannot read `{}`", config_path.display()))?;
    let shown = config_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut config = EkfConfig::from_text(&text, &shown, node, &mut read_beside(config_path))
        .with_context(|| format!("`{}`", config_path.display()))?;
    for launch_path in transforms {
        let text =
            std::fs::read_to_string(launch_path).with_context(|| format!("cannot read `{}`", launch_path.display()))?;
        let shown = launch_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let launch = LaunchFile::parse(&text, &shown, &[], &mut read_beside(launch_path))
            .with_context(|| format!("`{}`", launch_path.display()))?;
        config.add_launch_transforms(&launch);
    }
    let expected = config.expected_final.clone();
    for name in &config.ignored {
        eprintln!("rovmap: note: `{}`: parameter `{name}` is not used by rovmap", config_path.display());
    }
    println!("filter: robot_localization's {} at {} Hz", config.filter_kind, config.frequency);
    let (recording, mut source) = open(path)?;
    let bar = progress_bar("filtering", 1);
    let replay = pipeline::replay_ekf(&recording, &mut source, config, &mut |done, total| {
        bar.set_length(total.max(1));
        bar.set_position(done);
    })
    .with_context(|| format!("`{}`", path.display()))?;
    bar.finish_and_clear();
    for w in &replay.warnings {
        eprintln!("rovmap: warning: {w}");
    }
    let Some(last) = replay.trajectory.last() else {
        bail!("the filter produced no output: no measurement of `{}` could be fused", path.display());
    };
    let (tum_path, csv_path) = write_trajectory(path, output, "ekf", &replay.trajectory)?;

    let s = &last.state;
    println!("final pose at {:.3} s:", last.stamp_secs);
    println!("  position  x {:.4} m, y {:.4} m, z {:.4} m", s[X], s[Y], s[Z]);
    println!("  attitude  roll {:.4} rad, pitch {:.4} rad, yaw {:.4} rad", s[ROLL], s[PITCH], s[YAW]);
    println!("sensors:");
    for report in &replay.sensors {
        println!(
            "  {} ({}): {} messages{}",
            report.name,
            report.topic,
            report.messages,
            if report.unreadable > 0 { format!(", {} unreadable", report.unreadable) } else { String::new() }
        );
        for (part, counts) in &report.parts {
            println!(
                "    {:<20} used {:>6}  rejected {:>4} (outlier {}, NaN/inf {}, other {})",
                part.label(),
                counts.used,
                counts.rejected(),
                counts.rejected_outlier,
                counts.rejected_non_finite,
                counts.rejected_other
            );
        }
    }
    println!("wrote {} ({} poses) and {}", tum_path.display(), replay.trajectory.len(), csv_path.display());
    if let Some(test) = expected {
        let [x, y, z] = test.position;
        let distance = test.distance([s[X], s[Y], s[Z]]);
        let verdict = if test.passes([s[X], s[Y], s[Z]]) { "passed" } else { "FAILED" };
        println!(
            "test `{}` ({}): final position {distance:.4} m from ({x}, {y}, {z}), tolerance {} m: {verdict}",
            test.test, test.place, test.tolerance
        );
        if !test.passes([s[X], s[Y], s[Z]]) {
            bail!(
                "test `{}`: the final position is {distance:.4} m from the expected one, over {} m",
                test.test,
                test.tolerance
            );
        }
    }
    Ok(())
}

fn convert(path: &Path, output: &Path) -> Result<()> {
    let (recording, mut source) = open(path)?;
    let file = std::fs::File::create(output).with_context(|| format!("cannot create `{}`", output.display()))?;
    let bar = progress_bar("converting", recording.message_count);
    let (_, report) = rovmap_core::recording::convert::write_mcap(
        std::io::BufWriter::new(file),
        &recording,
        &mut source,
        &mut |done, total| {
            bar.set_length(total.max(done));
            bar.set_position(done);
        },
    )
    .with_context(|| format!("writing `{}`", output.display()))?;
    bar.finish_and_clear();
    for skipped in &report.skipped {
        eprintln!("rovmap: warning: `{}`: {skipped}; its messages are not in the output", path.display());
    }
    let profile = if report.profile.is_empty() {
        "no profile: mixed encodings".to_string()
    } else {
        format!("profile {}", report.profile)
    };
    println!(
        "wrote `{}`: {} messages on {} channels from the {} `{}` (MCAP, {profile})",
        output.display(),
        report.messages,
        report.channels,
        recording.container.name(),
        path.display()
    );
    if !report.skipped.is_empty() {
        bail!("{} damaged chunk(s) were left out", report.skipped.len());
    }
    Ok(())
}

fn cat(path: &Path, topics: Vec<String>, limit: Option<usize>) -> Result<()> {
    let (recording, mut source) = open(path)?;
    for topic in &topics {
        if recording.channel_by_topic(topic).is_none() {
            let present: Vec<&str> = recording.channels.values().map(|c| c.topic.as_str()).collect();
            bail!("`{}` has no topic `{topic}` (topics: {})", path.display(), present.join(", "));
        }
    }
    let filter =
        if topics.is_empty() { MessageFilter::default() } else { MessageFilter::topics(topics.iter().cloned()) };
    let mut decoders = ChannelDecoders::new(&recording);
    let mut warnings = Vec::new();
    let mut decoded: BTreeMap<String, u64> = BTreeMap::new();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let limit = limit.unwrap_or(usize::MAX);
    for message in decoders.read(&recording, &mut source, filter, &mut warnings).take(limit) {
        *decoded.entry(message.topic.clone()).or_default() += 1;
        let line = serde_json::json!({
            "log_time": message.log_time,
            "publish_time": message.publish_time,
            "topic": message.topic,
            "message": message.value.to_json(),
        });
        if writeln!(out, "{line}").is_err() {
            break; // stdout closed (e.g. piped into `head`)
        }
    }
    drop(out);
    for w in &warnings {
        eprintln!("rovmap: warning: `{}`: {w}", path.display());
    }
    // Nothing decoded of what was asked for, where there was something to
    // decode, is a failure: a script piping `cat` must not read silence as
    // "no messages".
    // A channel's count is unknown (None) when the file has no statistics.
    let may_hold_messages = |topic: &str| recording.channel_by_topic(topic).is_some_and(|c| c.message_count != Some(0));
    let failed: Vec<&str> = if topics.is_empty() {
        let any_stored = recording.message_count > 0 || !warnings.is_empty();
        if decoded.is_empty() && any_stored && limit > 0 {
            vec!["any topic"]
        } else {
            vec![]
        }
    } else if decoded.values().sum::<u64>() as usize >= limit {
        vec![]
    } else {
        topics.iter().map(String::as_str).filter(|t| !decoded.contains_key(*t) && may_hold_messages(t)).collect()
    };
    if !failed.is_empty() {
        bail!(
            "`{}`: no message of {} could be decoded (see the warnings above)",
            path.display(),
            failed
                .iter()
                .map(|t| if *t == "any topic" { t.to_string() } else { format!("`{t}`") })
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}

/// `rovmap check`.
fn check(files: &[PathBuf]) -> Result<()> {
    use rovmap_core::pipeline::check::{check_file, check_launch, Level};
    let mut unusable = Vec::new();
    for path in files {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read `{}`", path.display()))?;
        let report = if LaunchFile::looks_like_launch(&text) {
            let shown = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            check_launch(&text, &shown, &mut read_beside(path))
        } else {
            check_file(&text)
        };
        println!("{}: {} ({})", path.display(), report.kind, if report.usable { "usable" } else { "NOT usable" });
        for l in &report.lines {
            let tag = match l.level {
                Level::Uses => "uses",
                Level::Ignored => "ignored",
                Level::Departure => "DEPARTS",
                Level::Warning => "warning",
                Level::Error => "ERROR",
            };
            println!("  {tag:<8} {}", l.text);
        }
        if !report.usable {
            unusable.push(path.display().to_string());
        }
    }
    if !unusable.is_empty() {
        bail!("not usable: {}", unusable.join(", "));
    }
    Ok(())
}

/// `1 problem`, `2 problems`.
fn plural(count: usize, noun: &str) -> String {
    if count == 1 {
        format!("1 {noun}")
    } else {
        format!("{count} {noun}s")
    }
}
