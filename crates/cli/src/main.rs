//! `rovmap`: the command-line face of rovmap-core. Every command is a thin
//! adapter: it reads files, calls the core, prints and writes results. This
//! file only parses the arguments and hands each command to its module
//! (`open`: recordings from files and folders; `files`: what is read and
//! written beside them; `inspect`: info, cat,
//! convert, check; `ekf`; `pose`; `litter`: process, detect, eval), and
//! prints an error's chain.

mod ekf;
mod file_source;
mod files;
mod inspect;
mod litter;
mod open;
mod pose;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

use rovmap_core::ekf::config::FilterNode;

use ekf::ekf;
use inspect::{cat, check, convert, info};
use open::MAX_DECODED_MESSAGE_BYTES;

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
        #[command(flatten)]
        profile: pose::ProfileArgs,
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
        #[command(flatten)]
        profile: pose::ProfileArgs,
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
        #[arg(long, default_value_t = rovmap_core::detect::DetectionThresholds::default().confidence)]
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
        #[arg(long, default_value_t = rovmap_core::pipeline::profile::EvaluationParams::default().match_gate_m)]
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
        Command::Pose { profile, truth, output, threads, recording } => {
            pose::pose(&recording, profile.read()?, truth.as_deref(), output, threads)
        }
        Command::Process { profile, model, truth, output, mcap, with_source, threads, recording } => litter::process(
            &recording,
            profile.read()?,
            &model,
            truth.as_deref(),
            output,
            mcap.map(|path| (path, with_source)),
            threads,
        ),
        Command::Detect { model, confidence, output, images } => {
            litter::detect(&model, confidence, &images, output.as_deref())
        }
        Command::Eval { map, truth, gate, json } => litter::eval(&map, &truth, gate, json),
    }
}
