//! The `rovmap` binary run as a user would, on data nobody here wrote.

use rovmap_core::msgs::{Odometry, RosMessage};
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::{MemorySource, MessageFilter, Recording};
use std::path::PathBuf;
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(name)
}

fn rovmap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rovmap")).args(args).output().expect("run rovmap")
}

/// `rovmap pose fixtures/demo.mcap`, run once for every test of this binary
/// that compares a variant of the demo with it (they run side by side).
struct DemoPose {
    /// The trajectory's TUM file.
    tum: String,
    stdout: String,
    stderr: String,
}

fn demo_pose() -> &'static DemoPose {
    static POSE: std::sync::OnceLock<DemoPose> = std::sync::OnceLock::new();
    POSE.get_or_init(|| {
        let prefix = scratch_dir("demo-pose").join("demo");
        let out =
            rovmap(&["pose", fixture("demo.mcap").to_str().expect("utf-8"), "-o", prefix.to_str().expect("utf-8")]);
        let (stdout, stderr) =
            (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
        assert!(out.status.success(), "rovmap pose on the demo: {stdout}\n{stderr}");
        DemoPose { tum: std::fs::read_to_string(prefix.with_extension("tum")).expect("tum"), stdout, stderr }
    })
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rovmap-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Runs `rovmap ekf` with `config` on the Husky recording, writing under
/// `prefix`; returns the TUM text and stdout.
fn filter_husky(config: &std::path::Path, prefix: &std::path::Path) -> (String, String) {
    let output = rovmap(&[
        "ekf",
        "--config",
        config.to_str().expect("utf-8"),
        fixture("robot_localization/husky_bag1.mcap").to_str().expect("utf-8"),
        "-o",
        prefix.to_str().expect("utf-8"),
    ]);
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "rovmap ekf --config {config:?} failed:\n{stdout}\n{stderr}");
    (std::fs::read_to_string(prefix.with_extension("tum")).expect("tum written"), stdout)
}

/// The last pose of a TUM trajectory: (stamp, x, y, z, qx, qy, qz, qw).
fn last_tum_pose(tum: &str) -> Vec<f64> {
    let last = tum.lines().rfind(|l| !l.starts_with('#')).expect("poses");
    let v: Vec<f64> = last.split_whitespace().map(|x| x.parse().expect("number")).collect();
    assert_eq!(v.len(), 8, "TUM line: {last}");
    v
}

fn distance(v: &[f64], expected: [f64; 3]) -> f64 {
    ((v[1] - expected[0]).powi(2) + (v[2] - expected[1]).powi(2) + (v[3] - expected[2]).powi(2)).sqrt()
}

/// robot_localization's own regression (test_ekf_localization_node_bag1): after
/// the whole Husky recording, the filtered position must lie within 1.0452 m of
/// (-40.0454, -76.9988, -2.6974).
#[test]
fn ekf_on_the_robot_localization_husky_recording_ends_within_its_tolerance() {
    let dir = scratch_dir("husky");
    let prefix = dir.join("husky");
    let (tum, stdout) = filter_husky(&fixture("robot_localization/husky_bag1_ekf.yaml"), &prefix);
    let v = last_tum_pose(&tum);
    let distance = distance(&v, [-40.0454, -76.9988, -2.6974]);
    println!(
        "final position ({:.4}, {:.4}, {:.4}), {distance:.4} m from robot_localization's expected point",
        v[1], v[2], v[3]
    );
    assert!(distance < 1.0452, "final position {v:?} is {distance} m away");
    // The filter fused every sensor the configuration names, and said so.
    assert!(stdout.contains("odom0 (/husky_velocity_controller/odom): 3952 messages"), "{stdout}");
    assert!(stdout.contains("imu0 (/imu/data): 11865 messages"), "{stdout}");
    // The printed final pose is the trajectory's last pose.
    assert!(stdout.contains(&format!("x {:.4} m", v[1])), "{stdout}");

    let csv = std::fs::read_to_string(prefix.with_extension("csv")).expect("csv written");
    assert_eq!(csv.lines().count(), tum.lines().count(), "one CSV row per TUM pose");
    // Stamps increase.
    let stamps: Vec<f64> = tum
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split(' ').next().unwrap_or("").parse().unwrap_or(f64::NAN))
        .collect();
    assert!(stamps.windows(2).all(|w| w[0] < w[1]));

    // The same configuration written as most users write it: topics relative
    // to a namespaced node (ROS resolves them in the namespace, then at the
    // root, where the bag recorded them). Same filter, same final pose.
    let yaml = std::fs::read_to_string(fixture("robot_localization/husky_bag1_ekf.yaml")).expect("yaml");
    let relative = yaml
        .replacen("test_ekf_localization_node_bag1_ekf:", "/husky/test_ekf_localization_node_bag1_ekf:", 1)
        .replace("odom0: /husky_velocity_controller/odom", "odom0: husky_velocity_controller/odom")
        .replace("imu0: /imu/data", "imu0: imu/data");
    assert_ne!(relative, yaml, "the fixture's names changed: update this test");
    let relative_yaml = dir.join("relative.yaml");
    std::fs::write(&relative_yaml, relative).expect("write");
    let (relative_tum, _) = filter_husky(&relative_yaml, &dir.join("relative"));
    assert_eq!(relative_tum, tum, "relative topic names changed the trajectory");
}

/// robot_localization's UKF regression (test_ukf_localization_node_bag1): the
/// unscented filter's final position must lie within 1.2910 m of
/// (-39.7333, -76.9820, -2.4427); and it is a different filter from the EKF,
/// so it does not end where the EKF does.
#[test]
fn ukf_on_the_robot_localization_husky_recording_ends_within_its_tolerance() {
    let dir = scratch_dir("husky-ukf");
    let (ukf, stdout) = filter_husky(&fixture("robot_localization/husky_bag1_ukf.yaml"), &dir.join("ukf"));
    assert!(stdout.contains("UKF (ukf_node: alpha 0.001, kappa 0, beta 2)"), "{stdout}");
    let v = last_tum_pose(&ukf);
    let from_expected = distance(&v, [-39.7333, -76.9820, -2.4427]);
    println!(
        "UKF final position ({:.4}, {:.4}, {:.4}), {from_expected:.4} m from the expected point",
        v[1], v[2], v[3]
    );
    assert!(from_expected < 1.2910, "final position {v:?} is {from_expected} m away");

    let (ekf, _) = filter_husky(&fixture("robot_localization/husky_bag1_ekf.yaml"), &dir.join("ekf"));
    let e = last_tum_pose(&ekf);
    let apart = distance(&v, [e[1], e[2], e[3]]);
    println!("EKF final position ({:.4}, {:.4}, {:.4}), {apart:.4} m from the UKF's", e[1], e[2], e[3]);
    assert!(apart > 0.05, "the UKF ended {apart} m from the EKF: is it running the EKF?");
}

#[test]
fn info_lists_topics_counts_rates_and_roles() {
    let output = rovmap(&["info", fixture("robot_localization/husky_bag1.mcap").to_str().expect("utf-8")]);
    assert!(output.status.success());
    let stdout = String::from_utf8_lossy(&output.stdout);
    let imu = stdout.lines().find(|l| l.starts_with("/imu/data")).expect("imu line");
    assert!(imu.contains("sensor_msgs/msg/Imu") && imu.contains("ros2msg/cdr") && imu.contains("11865"), "{imu}");
    assert!(imu.contains("30.0") && imu.contains("IMU"), "{imu}");
    assert!(stdout.contains("duration:  395.3"), "{stdout}");
    assert!(stdout.contains("indexed"), "{stdout}");
}

#[test]
fn cat_prints_decoded_json_lines_of_one_topic() {
    let output = rovmap(&[
        "cat",
        fixture("robot_localization/husky_bag1.mcap").to_str().expect("utf-8"),
        "--topic",
        "/tf_static",
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1);
    let v: serde_json::Value = serde_json::from_str(lines[0]).expect("json");
    assert_eq!(v["topic"], "/tf_static");
    let t = &v["message"]["transforms"][0];
    assert_eq!(t["header"]["frame_id"], "base_link");
    assert_eq!(t["child_frame_id"], "imu_link");
    assert!((t["transform"]["translation"]["z"].as_f64().expect("z") - 0.52).abs() < 1e-12);

    let output = rovmap(&[
        "cat",
        fixture("robot_localization/husky_bag1.mcap").to_str().expect("utf-8"),
        "--topic",
        "/imu/data",
        "--limit",
        "5",
    ]);
    assert_eq!(String::from_utf8_lossy(&output.stdout).lines().count(), 5);
}

#[test]
fn errors_name_the_file_and_what_was_expected() {
    let dir = scratch_dir("errors");
    let not_mcap = dir.join("notes.mcap");
    std::fs::write(&not_mcap, b"this is a text file, not a recording").expect("write");
    let output = rovmap(&["info", not_mcap.to_str().expect("utf-8")]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("notes.mcap") && stderr.contains("not an MCAP file"), "{stderr}");

    let output =
        rovmap(&["cat", fixture("robot_localization/husky_bag1.mcap").to_str().expect("utf-8"), "--topic", "/nope"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("no topic `/nope`") && stderr.contains("/imu/data"),
        "{stderr}"
    );

    let missing = dir.join("missing.mcap");
    let output = rovmap(&["info", missing.to_str().expect("utf-8")]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("cannot open") && stderr.contains("missing.mcap"), "{stderr}");

    // A FIFO is refused at once (opening it would block until a writer came).
    let fifo = dir.join("pipe.mcap");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    let output = Command::new("timeout")
        .args(["20", env!("CARGO_BIN_EXE_rovmap"), "info", fifo.to_str().expect("utf-8")])
        .output()
        .expect("run rovmap");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "refused, not timed out (124): {stderr}");
    assert!(stderr.contains("pipe.mcap") && stderr.contains("not a regular file"), "{stderr}");

    // A profile naming a topic the recording lacks: an error with the closest
    // recorded names, not a silent fallback to another topic.
    // Exit code 1, whichever command: the pose alone, or the whole pipeline.
    for (command, role, typo, recorded) in [
        ("pose", "imu", "/mavros/imu/dta", "/mavros/imu/data"),
        ("process", "overhead_image", "/overhead/image_raw/compresed", "/overhead/image_raw/compressed"),
    ] {
        let profile = dir.join(format!("typo_{role}.toml"));
        std::fs::write(&profile, format!("[topics]\n{role} = \"{typo}\"\n")).expect("write");
        let out = dir.join(format!("typo_{role}"));
        let output = rovmap(&[
            command,
            "--profile",
            profile.to_str().expect("utf-8"),
            fixture("demo.mcap").to_str().expect("utf-8"),
            "-o",
            out.to_str().expect("utf-8"),
        ]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{command}: {stderr}");
        assert!(
            stderr.contains(&format!("`topics.{role}` is `{typo}`, which is not in the recording"))
                && stderr.contains(&format!("closest recorded: `{recorded}`")),
            "{command}: {stderr}"
        );
    }

    let bad_yaml = dir.join("ekf.yaml");
    std::fs::write(&bad_yaml, "ekf:\n  ros__parameters:\n    odom0: /odom\n    odom0_config: [true, false]\n")
        .expect("write");
    let output = rovmap(&[
        "ekf",
        "--config",
        bad_yaml.to_str().expect("utf-8"),
        fixture("robot_localization/husky_bag1.mcap").to_str().expect("utf-8"),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("ekf.yaml") && stderr.contains("odom0_config"), "{stderr}");
}

#[test]
fn a_truncated_recording_is_scanned_and_the_recovery_reported() {
    let bytes = std::fs::read(fixture("robot_localization/husky_bag1.mcap")).expect("fixture");
    let dir = scratch_dir("truncated");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).expect("write");
    let output = rovmap(&["info", cut.to_str().expect("utf-8")]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stderr}");
    // In a user's terms: where the file ends, that it was cut off, what was recovered.
    let size = bytes.len() * 6 / 10;
    assert!(
        stderr.contains(&format!("the file ends at byte {size}, before its summary: was the recording cut off?"))
            && stderr.contains("complete chunks ("),
        "{stderr}"
    );
    assert!(!stderr.contains("footer points"), "{stderr}");
    assert!(stdout.contains("scanned"), "{stdout}");
}

/// A recording with one good IMU message, one cut short, and a channel in an
/// encoding rovmap does not read.
fn recording_with_bad_messages(path: &std::path::Path) {
    use rovmap_core::decode::{definitions::ros2_definition, encode_cdr, parse_ros2msg};
    use rovmap_core::msgs::{Imu, RosMessage};
    let definition = ros2_definition(Imu::TYPE_NAME).expect("definition");
    let schema = parse_ros2msg(Imu::TYPE_NAME, definition).expect("schema");
    let good = encode_cdr(&schema, &Imu::default().to_value()).expect("encode");
    let mut writer = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(std::fs::File::create(path).expect("create")))
        .expect("writer");
    let imu_schema = writer.add_schema(Imu::TYPE_NAME, "ros2msg", definition.as_bytes()).expect("schema");
    let imu = writer.add_channel(imu_schema, "/imu", "cdr", &Default::default()).expect("channel");
    let proto_schema = writer.add_schema("foo.Bar", "protobuf", b"\x0a\x03foo").expect("schema");
    let proto = writer.add_channel(proto_schema, "/proto", "protobuf", &Default::default()).expect("channel");
    let header = |channel_id, t| mcap::records::MessageHeader { channel_id, sequence: 0, log_time: t, publish_time: t };
    writer.write_to_known_channel(&header(imu, 1), &good).expect("write");
    // Five short messages: three described, the other two counted.
    for t in 2..7 {
        writer.write_to_known_channel(&header(imu, t), &good[..good.len() / 2]).expect("write");
    }
    for t in 7..10 {
        writer.write_to_known_channel(&header(proto, t), b"\x08\x01").expect("write");
    }
    writer.finish().expect("finish");
}

#[test]
fn short_messages_and_unknown_encodings_are_warnings_naming_topic_and_field() {
    let dir = scratch_dir("bad-messages");
    let path = dir.join("bad.mcap");
    recording_with_bad_messages(&path);
    let output = rovmap(&["cat", path.to_str().expect("utf-8")]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert_eq!(stdout.lines().count(), 1, "only the good message is printed: {stdout}");
    let short = stderr.lines().find(|l| l.contains("`/imu`")).expect("warning for the short message");
    assert!(short.contains("logged at 2 ns") && short.contains("field") && short.contains("byte"), "{short}");
    let proto = stderr.lines().find(|l| l.contains("`/proto`")).expect("warning for protobuf");
    assert!(proto.contains("foo.Bar") && proto.contains("not a FileDescriptorSet"), "{proto}");
    // The channel's reason is given once, its three messages counted.
    assert_eq!(stderr.matches("not a FileDescriptorSet").count(), 1, "{stderr}");
    assert!(stderr.contains("topic `/proto`: 3 messages skipped (the channel cannot be decoded)"), "{stderr}");
    assert_eq!(stderr.matches("`/imu`, message logged at").count(), 3, "{stderr}");
    assert!(stderr.contains("topic `/imu`: 2 more undecodable messages (only the first 3 are described)"), "{stderr}");
    // Asked for the undecodable topic alone, nothing can be printed: exit 1, naming it.
    let output = rovmap(&["cat", path.to_str().expect("utf-8"), "--topic", "/proto"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no message of `/proto` could be decoded"), "{stderr}");
    assert!(output.stdout.is_empty());
}

/// A `ros2 bag record -s mcap` folder: `metadata.yaml` and the recording
/// split in three files, each numbering its channels its own way (here:
/// robot_localization's Husky bag, cut in thirds). It opens as one recording
/// with the bag's counts, and the EKF over it ends where it ends over the
/// single file.
#[test]
fn a_ros2_bag_folder_of_split_files_reads_as_one_recording() {
    use std::collections::BTreeMap;
    let whole = fixture("robot_localization/husky_bag1.mcap");
    let bytes = std::fs::read(&whole).expect("husky");
    let messages: Vec<mcap::Message> =
        mcap::MessageStream::new(&bytes).expect("mcap").map(|m| m.expect("message")).collect();
    let dir = scratch_dir("bag-folder");
    // Kept under target/tmp: the page's test opens the same folder (tests/browser/bag.mjs).
    let bag = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("husky_bag");
    let _ = std::fs::remove_dir_all(&bag);
    std::fs::create_dir_all(&bag).expect("bag dir");
    let third = messages.len().div_ceil(3);
    let mut counts: BTreeMap<String, (String, u64)> = BTreeMap::new();
    let mut files = Vec::new();
    for (part, slice) in messages.chunks(third).enumerate() {
        let name = format!("husky_bag_{part}.mcap");
        let mut writer =
            mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(bag.join(&name)).expect("create")))
                .expect("writer");
        let mut ids: BTreeMap<String, u16> = BTreeMap::new();
        let mut channels: Vec<&std::sync::Arc<mcap::Channel>> = slice.iter().map(|m| &m.channel).collect();
        channels.dedup_by_key(|c| c.topic.clone());
        channels.sort_by_key(|c| c.topic.clone());
        if part % 2 == 1 {
            channels.reverse(); // other channel ids in this file
        }
        for c in channels {
            if ids.contains_key(&c.topic) {
                continue;
            }
            let schema = c.schema.as_ref().expect("schema");
            let schema_id = writer.add_schema(&schema.name, &schema.encoding, &schema.data).expect("schema");
            ids.insert(
                c.topic.clone(),
                writer.add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata).expect("channel"),
            );
        }
        for m in slice {
            let header = mcap::records::MessageHeader {
                channel_id: ids[&m.channel.topic],
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            writer.write_to_known_channel(&header, &m.data).expect("write");
            let type_name = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
            counts.entry(m.channel.topic.clone()).or_insert((type_name, 0)).1 += 1;
        }
        writer.finish().expect("finish");
        files.push(name);
    }
    let topics: String = counts
        .iter()
        .map(|(topic, (type_name, n))| {
            format!("    - topic_metadata:\n        name: {topic}\n        type: {type_name}\n        serialization_format: cdr\n      message_count: {n}\n")
        })
        .collect();
    let metadata = format!(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  message_count: {}\n  topics_with_message_count:\n{topics}  relative_file_paths:\n{}",
        messages.len(),
        files.iter().map(|f| format!("    - {f}\n")).collect::<String>()
    );
    std::fs::write(bag.join("metadata.yaml"), metadata).expect("metadata.yaml");

    let info = rovmap(&["info", bag.to_str().expect("utf-8")]);
    let stdout = String::from_utf8_lossy(&info.stdout);
    let stderr = String::from_utf8_lossy(&info.stderr);
    assert!(info.status.success(), "{stdout}\n{stderr}");
    assert!(!stderr.contains("warning"), "the bag's counts and the files' differ: {stderr}");
    assert!(stdout.contains(&format!("messages:  {}", messages.len())), "{stdout}");
    let imu = stdout.lines().find(|l| l.starts_with("/imu/data")).expect("imu line");
    assert!(imu.contains(&counts["/imu/data"].1.to_string()), "{imu}");

    let ekf = |recording: &std::path::Path, prefix: &std::path::Path| {
        let out = rovmap(&[
            "ekf",
            "--config",
            fixture("robot_localization/husky_bag1_ekf.yaml").to_str().expect("utf-8"),
            recording.to_str().expect("utf-8"),
            "-o",
            prefix.to_str().expect("utf-8"),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        std::fs::read_to_string(prefix.with_extension("tum")).expect("tum")
    };
    let (split, single) = (ekf(&bag, &dir.join("split")), ekf(&whole, &dir.join("single")));
    assert_eq!(split, single, "the split bag's trajectory differs from the single file's");

    // A metadata.yaml whose counts are not the files': said, and the files read.
    let miscounted = dir.join("miscounted_bag");
    std::fs::create_dir_all(&miscounted).expect("dir");
    for f in &files {
        std::fs::copy(bag.join(f), miscounted.join(f)).expect("copy");
    }
    let imu_count = counts["/imu/data"].1;
    let text = std::fs::read_to_string(bag.join("metadata.yaml")).expect("metadata.yaml");
    let wrong = text.replace(&format!("message_count: {imu_count}\n"), &format!("message_count: {}\n", imu_count + 7));
    assert_ne!(wrong, text, "the IMU's count is in the metadata");
    std::fs::write(miscounted.join("metadata.yaml"), wrong).expect("metadata.yaml");
    let said = rovmap(&["info", miscounted.to_str().expect("utf-8")]);
    let stderr = String::from_utf8_lossy(&said.stderr);
    assert!(said.status.success(), "{stderr}");
    let want = format!("/imu/data`: metadata.yaml says {} messages, the files hold {imu_count}", imu_count + 7);
    assert!(stderr.contains(&want), "{stderr}");

    // A file the metadata lists but the folder lacks is named.
    let incomplete = dir.join("incomplete_bag");
    std::fs::create_dir_all(&incomplete).expect("dir");
    for f in [&files[0], &files[2], &"metadata.yaml".to_string()] {
        std::fs::copy(bag.join(f), incomplete.join(f)).expect("copy");
    }
    let missing = rovmap(&["info", incomplete.to_str().expect("utf-8")]);
    assert!(!missing.status.success());
    assert!(
        String::from_utf8_lossy(&missing.stderr).contains("husky_bag_1.mcap"),
        "{}",
        String::from_utf8_lossy(&missing.stderr)
    );
}

/// `rovmap check`: robot_localization's own file is usable, every parameter
/// accounted for; a dual-EKF file without `--node` is not, and says so.
#[test]
fn check_reports_each_file_and_fails_on_an_unusable_one() {
    let husky = fixture("robot_localization/husky_bag1_ekf.yaml");
    let out = rovmap(&["check", husky.to_str().expect("utf-8")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("robot_localization parameters (usable)"), "{stdout}");
    assert!(
        stdout.contains("odom0 (nav_msgs/msg/Odometry) on `/husky_velocity_controller/odom` fuses vx, vy, vz"),
        "{stdout}"
    );
    assert!(stdout.contains("ignored  `debug`"), "{stdout}");
    let dir = scratch_dir("check");
    let dual = dir.join("dual_ekf.yaml");
    let sensor = "odom0: odom\n    odom0_config: [true, true, false, false, false, false, false, false, false, false, false, false, false, false, false]";
    std::fs::write(
        &dual,
        format!("ekf_local:\n  ros__parameters:\n    {sensor}\nekf_global:\n  ros__parameters:\n    {sensor}\n"),
    )
    .expect("write");
    let out = rovmap(&["check", husky.to_str().expect("utf-8"), dual.to_str().expect("utf-8")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{stdout}");
    assert!(stdout.contains("NOT usable") && stdout.contains("--node"), "{stdout}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("dual_ekf.yaml"));
}

/// `rovmap pose` decodes and segments the overhead frames ahead of the filter
/// on threads: the trajectories (filtered and smoothed) are the same bits
/// with one thread and with three (stretches of a third), and the default
/// run's.
#[test]
fn pose_on_three_threads_writes_what_one_thread_writes() {
    let dir = scratch_dir("pose-threads");
    let demo = fixture("demo.mcap");
    let written = |threads: &str| {
        let prefix = dir.join(format!("threads{threads}"));
        let out = rovmap(&[
            "pose",
            demo.to_str().expect("utf-8"),
            "-o",
            prefix.to_str().expect("utf-8"),
            "--threads",
            threads,
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let read =
            |suffix: &str| std::fs::read_to_string(dir.join(format!("threads{threads}{suffix}"))).expect("written");
        (read(".tum"), read("_smoothed.tum"))
    };
    let (one, three) = (written("1"), written("3"));
    assert!(one.0.lines().count() > 1000 && one.1.lines().count() == one.0.lines().count());
    assert!(one == three, "the trajectories differ between 1 and 3 threads");
    assert_eq!(one.0, demo_pose().tum, "the default run's trajectory differs");
}

/// `--overhead-camera FILE`: a ROS calibration file replaces the recording's
/// (the pose moves with it); a broken one is named before anything runs.
#[test]
fn a_camera_calibration_file_is_used_and_a_broken_one_named() {
    let dir = scratch_dir("camera-file");
    let demo = fixture("demo.mcap");
    let final_pose = |extra: &[&str], name: &str| {
        let prefix = dir.join(name);
        let mut args = vec!["pose", demo.to_str().expect("utf-8"), "-o", prefix.to_str().expect("utf-8")];
        args.extend_from_slice(extra);
        let out = rovmap(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .find(|l| l.starts_with("final pose"))
            .expect("final pose")
            .to_string()
    };
    let calibration = dir.join("overhead.yaml");
    std::fs::write(
        &calibration,
        "image_width: 960\nimage_height: 540\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [600, 0, 480, 0, 600, 270, 0, 0, 1]\n\
         distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n",
    )
    .expect("write");
    let recorded = demo_pose().stdout.lines().find(|l| l.starts_with("final pose")).expect("final pose").to_string();
    let from_file = final_pose(&["--overhead-camera", calibration.to_str().expect("utf-8")], "from_file");
    assert_ne!(recorded, from_file, "the calibration file made no difference");
    let broken = dir.join("broken.yaml");
    std::fs::write(&broken, "image_width: 960\n").expect("write");
    let out = rovmap(&["pose", demo.to_str().expect("utf-8"), "--overhead-camera", broken.to_str().expect("utf-8")]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("broken.yaml"), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A decode bomb (issue 19): a few KB on disk, one zstd-compressed message on
/// an `Imu` topic whose schema is 100 M empty structs (one wire byte each,
/// 32 bytes each once decoded: 3.2 GB). Decoding it must be refused with an
/// error naming the topic and the limit, within bounded memory, while the
/// good message next to it is still read; a raised limit is honoured.
fn decode_bomb(path: &std::path::Path, elements: u32) {
    let schema_text =
        "std_msgs/Empty[] items\n================================================================================\n\
                       MSG: std_msgs/Empty\n";
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(std::io::BufWriter::new(std::fs::File::create(path).expect("create")))
        .expect("writer");
    let schema = writer.add_schema("sensor_msgs/msg/Imu", "ros2msg", schema_text.as_bytes()).expect("schema");
    let imu = writer.add_channel(schema, "/imu", "cdr", &Default::default()).expect("channel");
    let header = |t| mcap::records::MessageHeader { channel_id: imu, sequence: 0, log_time: t, publish_time: t };
    let mut bomb = vec![0u8, 1, 0, 0];
    bomb.extend_from_slice(&elements.to_le_bytes());
    bomb.resize(bomb.len() + elements as usize, 0);
    writer.write_to_known_channel(&header(1), &[0, 1, 0, 0, 2, 0, 0, 0, 0, 0]).expect("write");
    writer.write_to_known_channel(&header(2), &bomb).expect("write");
    writer.finish().expect("finish");
}

/// Runs rovmap under an address-space limit (`ulimit -v`, KiB).
fn rovmap_within(kib: u64, args: &[&str]) -> std::process::Output {
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!("ulimit -v {kib} && exec '{}' {}", env!("CARGO_BIN_EXE_rovmap"), quoted.join(" "));
    Command::new("sh").args(["-c", &script]).output().expect("run rovmap")
}

#[test]
fn a_decode_bomb_is_refused_within_bounded_memory_and_named() {
    let dir = scratch_dir("decode-bomb");
    // Kept under target/tmp: the page's test opens the same file (tests/browser/hostile.mjs).
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("decode_bomb.mcap");
    decode_bomb(&path, 100_000_000);
    let bytes = std::fs::metadata(&path).expect("size").len();
    assert!(bytes < 64 << 10, "the bomb is small on disk: {bytes} bytes");
    let path = path.to_str().expect("utf-8");
    // 1.5 GiB of address space: the 100 MB chunk inflates, its 3.2 GB of values must not.
    let output = rovmap_within(1536 << 10, &["cat", path]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "exit {:?}: {stderr}", output.status.code());
    assert_eq!(String::from_utf8_lossy(&output.stdout).lines().count(), 1, "the good message is printed");
    let refused = stderr.lines().find(|l| l.contains("`/imu`") && l.contains("logged at 2 ns")).expect(&stderr);
    assert!(refused.contains("over the per-message limit of 256 MiB") && refused.contains("items"), "{refused}");
    // The pose pipeline reads the same topic as its IMU: an error or a
    // warning, never an abort.
    let output = rovmap_within(1536 << 10, &["pose", path, "-o", dir.join("pose").to_str().expect("utf-8")]);
    assert!(output.status.code().is_some_and(|c| c <= 1), "pose exits cleanly: {:?}", output.status);
    // The limit is the flag's: 500 000 empty structs (16 MB of values) decode
    // under the default and are refused under `--max-message-mib 8`.
    let small = dir.join("small.mcap");
    decode_bomb(&small, 500_000);
    let small = small.to_str().expect("utf-8");
    let output = rovmap(&["cat", small]);
    assert_eq!(
        String::from_utf8_lossy(&output.stdout).lines().count(),
        2,
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let output = rovmap(&["--max-message-mib", "8", "cat", small]);
    assert_eq!(String::from_utf8_lossy(&output.stdout).lines().count(), 1);
    assert!(String::from_utf8_lossy(&output.stderr).contains("over the per-message limit of 8 MiB"));
}

/// `rovmap info --verify` reads every chunk: the demo is intact (exit 0);
/// with one byte flipped in its middle, the damaged chunk is named by offset,
/// the data section's CRC fails too, and the exit status is 1.
#[test]
fn info_verify_names_a_damaged_chunk() {
    let demo = fixture("demo.mcap");
    let output = rovmap(&["info", "--verify", demo.to_str().expect("utf-8")]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success() && stdout.contains("all intact"), "{stdout}");
    let mut bytes = std::fs::read(&demo).expect("read");
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x5a;
    let damaged = scratch_dir("verify").join("damaged.mcap");
    std::fs::write(&damaged, bytes).expect("write");
    let output = rovmap(&["info", "--verify", damaged.to_str().expect("utf-8")]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(output.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("2 problems")
            && stdout.contains("chunk at byte")
            && stdout.contains("data section: CRC mismatch"),
        "{stdout}"
    );
}

/// `rovmap detect -o DIR` makes DIR (and its parents) first, says what the
/// model is (layout, input size, classes, and when a quantised model's
/// integer products run as float ones) and how long a frame took.
#[test]
fn detect_creates_its_output_folder_and_names_a_quantised_model() {
    let dir = scratch_dir("detect_output").join("not/yet/there");
    let _ = std::fs::remove_dir_all(&dir);
    let model = fixture("detector/test_models/v8_int8_dynamic.onnx");
    let image = fixture("detector/reference/image_0.jpg");
    let out =
        rovmap(&["detect", "--model", model.to_str().unwrap(), "-o", dir.to_str().unwrap(), image.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(dir.join("image_0_boxes.png").is_file(), "{stderr}");
    assert!(stderr.contains("integer-quantised: its 2 integer products run as float ones"), "{stderr}");
    assert!(stderr.contains("model: YOLOv8 [1, 6, 64] output, 64x64 input, 2 classes (red, green)"), "{stderr}");
    assert!(stderr.contains("1 image, ") && stderr.contains(" ms a frame"), "{stderr}");
}

/// A raw YOLOv5 head: `rovmap detect` refuses it naming `--anchors` values
/// to give, decodes it with them (and says so), and names a malformed list.
#[test]
fn detect_decodes_a_raw_yolov5_head_with_the_anchors_given() {
    let dir = scratch_dir("detect_anchors");
    let model = fixture("detector/test_models/yolov5_raw.onnx");
    let image = fixture("detector/ultralytics/scene.png");
    let run = |extra: &[&str]| {
        let mut args = vec!["detect", "--model", model.to_str().unwrap(), "-o", dir.to_str().unwrap()];
        args.extend_from_slice(extra);
        args.push(image.to_str().unwrap());
        rovmap(&args)
    };
    let refused = run(&[]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && stderr.contains("raw YOLOv5 head") && stderr.contains("0 anchors given"),
        "{stderr}"
    );
    let anchors = "8,8 16,16 12,24 16,16 32,32 24,48 32,32 64,64 48,96";
    let decoded = run(&["--anchors", anchors]);
    let stderr = String::from_utf8_lossy(&decoded.stderr);
    assert!(decoded.status.success(), "{stderr}");
    assert!(stderr.contains("raw YOLOv5 head: boxes decoded on its grids with the given anchors"), "{stderr}");
    assert!(String::from_utf8_lossy(&decoded.stdout).contains("\"bbox\""));
    let odd = run(&["--anchors", "8,8 16"]);
    assert!(
        String::from_utf8_lossy(&odd.stderr).contains("--anchors: 3 numbers"),
        "{}",
        String::from_utf8_lossy(&odd.stderr)
    );
}

/// `--imgsz H,W` runs a dynamic=True export at that size (ultralytics'
/// height-then-width order); a fixed-size model refuses another size.
#[test]
fn detect_runs_a_dynamic_export_at_the_size_given() {
    let dir = scratch_dir("detect_imgsz");
    let image = fixture("detector/ultralytics/scene.png");
    let run = |model: &str, imgsz: &str| {
        let model = fixture(model);
        rovmap(&[
            "detect",
            "--model",
            model.to_str().unwrap(),
            "--imgsz",
            imgsz,
            "-o",
            dir.to_str().unwrap(),
            image.to_str().unwrap(),
        ])
    };
    let dynamic = run("detector/ultralytics/v8_dynamic.onnx", "96,160");
    let stderr = String::from_utf8_lossy(&dynamic.stderr);
    assert!(dynamic.status.success(), "{stderr}");
    assert!(stderr.contains("model: YOLOv8 [1, 6, 315] output, 160x96 input, 2 classes (red, green)"), "{stderr}");
    let fixed = run("detector/ultralytics/v8.onnx", "96,160");
    let stderr = String::from_utf8_lossy(&fixed.stderr);
    assert!(!fixed.status.success() && stderr.contains("fixed size 128x128"), "{stderr}");
}

/// `rovmap process --mcap OUT.mcap --with-source` writes one file that rovmap
/// reads back: every message of rovmap's topics decodes, without a warning;
/// the filtered odometry is the TUM trajectory pose for pose; the report is in
/// its metadata; and replaying the file (the recording's own topics are in it)
/// gives the same report. (`tests/browser/results_mcap.mjs` validates the
/// same file with @mcap/core and Foxglove's JSON schemas.)
#[test]
fn the_results_mcap_reads_back_and_replays_to_the_same_report() {
    let dir = scratch_dir("results-mcap");
    let (prefix, results) = (dir.join("demo"), dir.join("demo_results.mcap"));
    let output = rovmap(&[
        "process",
        fixture("demo.mcap").to_str().expect("utf-8"),
        "-o",
        prefix.to_str().expect("utf-8"),
        "--mcap",
        results.to_str().expect("utf-8"),
        "--with-source",
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("demo_results.layout.json")).expect("layout written"))
            .expect("layout is JSON");
    assert!(layout["configById"]["Image!rov"]["imageMode"]["imageTopic"] == "/rov/camera/image_raw/compressed");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("demo_report.json")).expect("report")).expect("json");

    let bytes = std::fs::read(&results).expect("results written");
    let mut source = MemorySource(bytes);
    let recording = Recording::open(&mut source, &mut |_, _| {}).expect("the results open");
    let stored: serde_json::Value = serde_json::from_str(
        &recording.metadata.iter().find(|m| m.name == "rovmap.report").expect("report metadata").entries["report.json"],
    )
    .expect("json");
    assert_eq!(stored, report, "the metadata holds the report written beside it");
    let mut decoders = ChannelDecoders::new(&recording);
    let mut warnings = Vec::new();
    let ours = MessageFilter::topics(
        recording.channels.values().map(|c| c.topic.clone()).filter(|t| t.starts_with("/rovmap/") || t == "/tf"),
    );
    let messages: Vec<_> = decoders.read(&recording, &mut source, ours, &mut warnings).collect();
    assert!(warnings.is_empty(), "{warnings:?}");
    let tum = std::fs::read_to_string(dir.join("demo_pose.tum")).expect("tum");
    let tum: Vec<Vec<f64>> = tum
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|x| x.parse().expect("number")).collect())
        .collect();
    let odometry: Vec<Odometry> = messages
        .iter()
        .filter(|m| m.topic == "/rovmap/odometry/filtered")
        .map(|m| Odometry::from_value(&m.value).expect("odometry"))
        .collect();
    assert_eq!(odometry.len(), tum.len(), "one odometry message per filter output");
    for (o, t) in odometry.iter().zip(&tum) {
        assert!((o.header.stamp.to_secs() - t[0]).abs() < 1e-6);
        let p = o.pose.pose.position;
        assert!((p.x - t[1]).abs() < 1e-8 && (p.y - t[2]).abs() < 1e-8 && (p.z - t[3]).abs() < 1e-8);
        assert!(o.pose.covariance[0] > 0.0 && o.header.frame_id == "map" && o.child_frame_id == "base_link");
    }
    for topic in ["/rovmap/overhead/annotations", "/rovmap/rov_camera/annotations", "/rovmap/map/final", "/tf"] {
        assert!(messages.iter().any(|m| m.topic == topic), "{topic} written");
    }

    let again = dir.join("again");
    let output = rovmap(&["process", results.to_str().expect("utf-8"), "-o", again.to_str().expect("utf-8")]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let replayed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("again_report.json")).expect("report")).expect("json");
    assert_eq!(replayed, report, "the results file replays as the recording it holds");
}

/// robot_localization's ROS 1 bag, unchanged, in `info` and `cat`; and the
/// same messages split across three bags (`rosbag record --split`'s
/// NAME_0.bag, NAME_1.bag, ...: uncompressed, bz2, lz4) read as one recording.
#[test]
fn a_ros1_bag_and_a_split_one_open_in_info_and_cat() {
    use rovmap_core::recording::ros1::{BagCompression, BagConnection, BagWriter};
    let bag = fixture("robot_localization/husky_bag1.bag");
    let output = rovmap(&["info", bag.to_str().expect("utf-8")]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("(ROS 1 bag)") && stdout.contains("indexed (connection and chunk info records)"),
        "{stdout}"
    );
    let imu = stdout.lines().find(|l| l.starts_with("/imu/data")).expect("imu line");
    assert!(
        imu.contains("sensor_msgs/Imu") && imu.contains("ros1msg/ros1") && imu.contains("11865") && imu.contains("IMU"),
        "{imu}"
    );
    let output = rovmap(&["cat", bag.to_str().expect("utf-8"), "--topic", "/fix", "--limit", "2"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(stdout.lines().count(), 2, "{stdout}");
    let fix: serde_json::Value = serde_json::from_str(stdout.lines().next().expect("line")).expect("json");
    assert!(fix["message"]["latitude"].as_f64().is_some_and(f64::is_finite), "{fix}");

    // Split into three files, one compression each, by time.
    let bytes = std::fs::read(&bag).expect("bag");
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let messages: Vec<_> =
        recording.messages(&mut MemorySource(&bytes), MessageFilter::default()).map(|m| m.expect("message")).collect();
    // Kept under target/tmp: the page's test opens the same files (tests/browser/bag.mjs).
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("husky_ros1_split");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("split dir");
    let third = messages.len().div_ceil(3);
    let compressions = [BagCompression::None, BagCompression::Bz2, BagCompression::Lz4];
    for (part, (slice, compression)) in messages.chunks(third).zip(compressions).enumerate() {
        let mut writer = BagWriter::new(std::io::Cursor::new(Vec::new()), compression, 64 << 10).expect("writer");
        let mut conns = std::collections::BTreeMap::new();
        for m in slice {
            let c = &recording.channels[&m.channel_id];
            let conn = *conns.entry(m.channel_id).or_insert_with(|| {
                writer.add_connection(BagConnection {
                    topic: c.topic.clone(),
                    type_name: c.schema_name.clone(),
                    md5sum: c.metadata["md5sum"].clone(),
                    message_definition: String::from_utf8_lossy(&c.schema_data).into_owned(),
                    latching: false,
                })
            });
            writer.write(conn, m.log_time, &m.data).expect("write");
        }
        let out = writer.finish().expect("finish").into_inner();
        std::fs::write(dir.join(format!("husky_split_{part}.bag")), out).expect("write part");
    }
    let output = rovmap(&["info", dir.to_str().expect("utf-8")]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains(&format!("messages:  {}", messages.len())), "{stdout}");
    assert!(stdout.lines().any(|l| l.starts_with("/imu/data") && l.contains("11865")), "{stdout}");
    let output = rovmap(&["cat", dir.to_str().expect("utf-8"), "--topic", "/husky_velocity_controller/odom"]);
    assert_eq!(String::from_utf8_lossy(&output.stdout).lines().count(), 3952);
}

/// `rovmap convert` writes robot_localization's ROS 1 bag as a standard MCAP
/// (ros1msg schemas, profile ros1), which the `mcap` crate's own linear
/// reader (not rovmap's indexed one) reads back message for message.
#[test]
fn convert_writes_a_ros1_bag_as_a_standard_mcap() {
    let bag = fixture("robot_localization/husky_bag1.bag");
    let out = scratch_dir("convert").join("husky_bag1.mcap");
    let output = rovmap(&["convert", bag.to_str().expect("utf-8"), "-o", out.to_str().expect("utf-8")]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let said = String::from_utf8_lossy(&output.stdout);
    assert!(
        said.contains("16806 messages on 3 channels from the ROS 1 bag") && said.contains("profile ros1"),
        "{said}"
    );

    let bytes = std::fs::read(&bag).expect("bag");
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let expected: Vec<(String, u64, Vec<u8>)> = recording
        .messages(&mut MemorySource(&bytes), MessageFilter::default())
        .map(|m| m.expect("message"))
        .map(|m| (recording.channels[&m.channel_id].topic.clone(), m.log_time, m.data))
        .collect();
    let written = std::fs::read(&out).expect("converted");
    let got: Vec<(String, u64, Vec<u8>)> = mcap::MessageStream::new(&written)
        .expect("mcap")
        .map(|m| m.expect("message"))
        .map(|m| {
            let schema = m.channel.schema.as_ref().expect("schema");
            assert_eq!((schema.encoding.as_str(), m.channel.message_encoding.as_str()), ("ros1msg", "ros1"));
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect();
    assert_eq!(got, expected);
    let summary = mcap::Summary::read(&written).expect("summary").expect("a summary section");
    assert!(!summary.chunk_indexes.is_empty());
    assert_eq!(summary.stats.expect("statistics").message_count, 16806);
}

/// robot_localization's own ROS 1 regressions as upstream runs them: the
/// `.test` launch file (the filter node's `<param>`s and `<rosparam>` lists,
/// its `static_transform_publisher`, its `<test>` figures) on the original
/// bag; `rovmap ekf` prints the distance and fails when it is over.
#[test]
fn upstream_ros1_test_files_run_on_the_original_bag_within_their_tolerance() {
    let dir = scratch_dir("husky-ros1-tests");
    let bag = fixture("robot_localization/husky_bag1.bag");
    for (test, expected, tolerance) in [
        ("husky_bag1_ekf.test", [-40.0454, -76.9988, -2.6974], 1.0452),
        ("husky_bag1_ukf.test", [-39.7333, -76.9820, -2.4427], 1.2910),
    ] {
        let prefix = dir.join(test);
        let config = fixture(&format!("robot_localization/{test}"));
        let out = rovmap(&[
            "ekf",
            "--config",
            config.to_str().expect("utf-8"),
            bag.to_str().expect("utf-8"),
            "-o",
            prefix.to_str().expect("utf-8"),
        ]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{test}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        let tum = std::fs::read_to_string(prefix.with_extension("tum")).expect("tum");
        let d = distance(&last_tum_pose(&tum), expected);
        assert!(d < tolerance, "{test}: {d} m from the expected final position");
        let verdict = stdout.lines().find(|l| l.starts_with("test `")).unwrap_or_else(|| panic!("{stdout}"));
        assert!(verdict.contains(&format!("final position {d:.4} m from")) && verdict.ends_with("passed"), "{verdict}");

        // The same file with an expectation the run cannot meet fails, saying so.
        let strict = dir.join(format!("strict_{test}"));
        let text = std::fs::read_to_string(&config).expect("test file");
        std::fs::write(&strict, text.replace(&format!("value=\"{tolerance:.4}\""), "value=\"0.01\"")).expect("write");
        let out = rovmap(&[
            "ekf",
            "--config",
            strict.to_str().unwrap(),
            bag.to_str().unwrap(),
            "-o",
            prefix.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{test} with tolerance 0.01 passed");
        assert!(stderr.contains("the final position is") && stderr.contains("over 0.01 m"), "{stderr}");
    }
}

/// Upstream's EKF `.test` with its IMU topic made a launch argument whose
/// default the bag lacks: `--launch-arg imu_topic:=/imu/data`, as on
/// roslaunch's command line, runs it exactly as upstream's file.
#[test]
fn a_launch_argument_given_on_the_command_line_sets_the_filters_input() {
    let dir = scratch_dir("launch-arg");
    let bag = fixture("robot_localization/husky_bag1.bag");
    let upstream = fixture("robot_localization/husky_bag1_ekf.test");
    let text = std::fs::read_to_string(&upstream).expect("test file");
    assert!(text.contains(r#"<param name="imu0" value="/imu/data"/>"#));
    let with_arg = text
        .replacen("<launch>", "<launch>\n  <arg name=\"imu_topic\" default=\"/imu/nowhere\"/>", 1)
        .replace(r#"<param name="imu0" value="/imu/data"/>"#, r#"<param name="imu0" value="$(arg imu_topic)"/>"#);
    let argued = dir.join("husky_bag1_ekf_arg.test");
    std::fs::write(&argued, with_arg).expect("write");
    let run = |config: &std::path::Path, extra: &[&str], name: &str| {
        let prefix = dir.join(name);
        let mut args = vec!["ekf", "--config", config.to_str().unwrap()];
        args.extend_from_slice(extra);
        args.extend([bag.to_str().unwrap(), "-o", prefix.to_str().unwrap()]);
        let out = rovmap(&args);
        let said = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        (std::fs::read_to_string(prefix.with_extension("tum")).unwrap_or_default(), said)
    };
    let (reference, _) = run(&upstream, &[], "upstream");
    let (defaulted, said) = run(&argued, &[], "default");
    assert!(said.contains("imu0: topic `/imu/nowhere`"), "the default names a topic the bag lacks: {said}");
    assert!(defaulted != reference);
    let (given, said) = run(&argued, &["--launch-arg", "imu_topic:=/imu/data"], "given");
    assert!(given == reference && !reference.is_empty(), "--launch-arg did not give upstream's run: {said}");
    let out =
        rovmap(&["ekf", "--config", argued.to_str().unwrap(), "--launch-arg", "imu_topic", bag.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected NAME:=VALUE"));
}

/// One parameter file for a robot recorded under a namespace, as ROS runs a
/// node with `__ns:=/coug1`: the Husky recording with its topics under
/// /coug1 and the file's inputs written relative. `--ns /coug1` filters to
/// exactly the original's trajectory; without it, the error says where the
/// inputs were recorded and how to run the node there.
#[test]
fn a_namespace_for_the_filter_node_resolves_its_relative_inputs_there() {
    let dir = scratch_dir("namespace");
    let bytes = std::fs::read(fixture("robot_localization/husky_bag1.mcap")).expect("husky");
    let pushed = dir.join("coug1_husky.mcap");
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(std::fs::File::create(&pushed).expect("create")))
        .expect("writer");
    let mut channels = std::collections::HashMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("stream") {
        let message = message.expect("message");
        let c = &message.channel;
        let id = *channels.entry(c.id).or_insert_with(|| {
            let s = c.schema.as_ref().expect("schema");
            let schema = writer.add_schema(&s.name, &s.encoding, &s.data).expect("schema");
            let topic = if c.topic == "/tf_static" { c.topic.clone() } else { format!("/coug1{}", c.topic) };
            writer.add_channel(schema, &topic, &c.message_encoding, &c.metadata).expect("channel")
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: message.sequence,
            log_time: message.log_time,
            publish_time: message.publish_time,
        };
        writer.write_to_known_channel(&header, &message.data).expect("write");
    }
    writer.finish().expect("finish");
    let yaml = std::fs::read_to_string(fixture("robot_localization/husky_bag1_ekf.yaml")).expect("yaml");
    let relative = yaml.replace("odom0: /husky", "odom0: husky").replace("imu0: /imu", "imu0: imu");
    assert!(relative != yaml);
    let config = dir.join("relative.yaml");
    std::fs::write(&config, relative).expect("write");

    let (reference, _) = filter_husky(&fixture("robot_localization/husky_bag1_ekf.yaml"), &dir.join("reference"));
    let prefix = dir.join("pushed");
    let args = ["ekf", "--config", config.to_str().unwrap(), pushed.to_str().unwrap(), "-o", prefix.to_str().unwrap()];
    let out = rovmap(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the relative inputs resolve at the root, where nothing was recorded");
    assert!(
        stderr.contains("recorded under namespace `/coug1` (`/coug1/imu/data`): run the node there (`--ns /coug1`"),
        "{stderr}"
    );
    let out = rovmap(&[&args[..], &["--ns", "/coug1"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let tum = std::fs::read_to_string(prefix.with_extension("tum")).expect("tum");
    assert!(tum == reference, "in /coug1 the pushed recording filters as the original");
}

/// The ROS 1 bag (no /tf_static) with the ROS 2 parameter file and the
/// transform the MCAP conversion carries, given as a launch file: the very
/// trajectory of the MCAP.
#[test]
fn the_bag_with_a_launch_files_transform_filters_exactly_as_its_mcap_conversion() {
    let dir = scratch_dir("husky-bag-tf");
    let yaml = fixture("robot_localization/husky_bag1_ekf.yaml");
    let run = |recording: &str, extra: &[&str], name: &str| {
        let prefix = dir.join(name);
        let mut args = vec!["ekf", "--config", yaml.to_str().unwrap()];
        args.extend_from_slice(extra);
        let recording = fixture(recording);
        args.extend([recording.to_str().unwrap(), "-o", prefix.to_str().unwrap()]);
        let out = rovmap(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (
            std::fs::read_to_string(prefix.with_extension("tum")).expect("tum"),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let tf = fixture("robot_localization/husky_bag1_tf.launch");
    let (from_bag, _) = run("robot_localization/husky_bag1.bag", &["--tf", tf.to_str().unwrap()], "bag");
    let (from_mcap, _) = run("robot_localization/husky_bag1.mcap", &[], "mcap");
    assert_eq!(from_bag.lines().count(), 11589);
    assert!(from_bag == from_mcap, "the bag + husky_bag1_tf.launch differs from the MCAP's trajectory");
    // Without the transform, the IMU cannot be used, and the run says why.
    let (without, stderr) = run("robot_localization/husky_bag1.bag", &[], "bare");
    assert!(without.lines().count() < 11589 / 2, "{}", without.lines().count());
    assert!(stderr.contains("no transform from `imu_link` to `base_link`"), "{stderr}");
}

/// A lab's launch file in its own form: the filter with inline params and
/// rosparam lists, a transform tree included from another package (found
/// beside it), the lab's other nodes named as not run.
#[test]
fn check_reads_a_launch_file_with_its_include_and_names_what_it_does_not_run() {
    let dir = scratch_dir("launch-check");
    std::fs::write(
        dir.join("rov_tf.launch"),
        r#"<launch>
  <node pkg="tf2_ros" type="static_transform_publisher" name="imu" args="0.02 0 0.08 0 0 0 1 base_link imu_link"/>
</launch>"#,
    )
    .expect("write");
    let main = dir.join("pool.launch");
    std::fs::write(
        &main,
        r#"<launch>
  <include file="$(find rov_description)/launch/rov_tf.launch"/>
  <node pkg="rosbag" type="play" name="player" args="/data/run.bag"/>
  <node pkg="robot_localization" type="ekf_localization_node" name="ekf" clear_params="true">
    <param name="frequency" value="20"/>
    <param name="odom_frame" value="world"/>
    <param name="world_frame" value="world"/>
    <param name="imu0" value="/rov/imu"/>
    <rosparam param="imu0_config">[false, false, false, true, true, true,
                                   false, false, false, true, true, true,
                                   false, false, false]</rosparam>
  </node>
</launch>"#,
    )
    .expect("write");
    let out = rovmap(&["check", main.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("pool.launch: roslaunch file (usable)"), "{stdout}");
    assert!(stdout.contains("node `ekf` (namespace `/`): robot_localization's EKF"), "{stdout}");
    assert!(stdout.contains("static transform `base_link` -> `imu_link`: xyz (0.02, 0, 0.08)"), "{stdout}");
    assert!(stdout.contains("not run by rovmap (it replays the recording itself): /player (rosbag play)"), "{stdout}");
    // Without the included file, what is missing is named with where it was looked for.
    std::fs::remove_file(dir.join("rov_tf.launch")).expect("remove");
    let out = rovmap(&["check", main.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("pool.launch:2: included file `$(find rov_description)/launch/rov_tf.launch` not found"),
        "{stdout}"
    );
}

/// The demo with its barometer as the paper's lab records it: inside mavros'
/// raw MAVLink stream (`/mavlink/from`, `SCALED_PRESSURE2` with press_abs in
/// hPa as a float32, MAVLink 2-truncated, among HEARTBEAT and ATTITUDE
/// messages), and as a plain `std_msgs/Float32` in hPa named by a profile.
/// Returns the MAVLink and the Float32 recordings' paths.
fn demo_with_depth_as_mavlink_and_float(dir: &std::path::Path) -> (PathBuf, PathBuf) {
    use rovmap_core::decode::definitions::ros2_definition;
    use rovmap_core::decode::{decode_cdr, encode_cdr, parse_ros2msg, Value};
    use rovmap_core::msgs::mavlink::{Mavlink, ScaledPressure};
    use rovmap_core::msgs::FluidPressure;
    let bytes = std::fs::read(fixture("demo.mcap")).expect("demo");
    let write = |path: &std::path::Path, mavlink: bool| {
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .create(std::io::BufWriter::new(std::fs::File::create(path).expect("create")))
            .expect("writer");
        let (depth_type, depth_topic) =
            if mavlink { ("mavros_msgs/msg/Mavlink", "/mavlink/from") } else { ("std_msgs/msg/Float32", "/bar30/hpa") };
        let depth_text = ros2_definition(depth_type).expect("definition");
        let depth_schema = parse_ros2msg(depth_type, depth_text).expect("schema");
        let depth_schema_id = writer.add_schema(depth_type, "ros2msg", depth_text.as_bytes()).expect("schema");
        let depth_channel =
            writer.add_channel(depth_schema_id, depth_topic, "cdr", &Default::default()).expect("channel");
        let pressure_schema =
            parse_ros2msg("sensor_msgs/msg/FluidPressure", ros2_definition("sensor_msgs/msg/FluidPressure").unwrap())
                .unwrap();
        let mut copied = std::collections::HashMap::new();
        let mut sequence = 0;
        let mut write_depth = |writer: &mut mcap::Writer<_>, log_time: u64, value: &Value| {
            sequence += 1;
            let header =
                mcap::records::MessageHeader { channel_id: depth_channel, sequence, log_time, publish_time: log_time };
            writer.write_to_known_channel(&header, &encode_cdr(&depth_schema, value).expect("encode")).expect("write");
        };
        for message in mcap::MessageStream::new(&bytes).expect("stream") {
            let message = message.expect("message");
            if message.channel.topic != "/mavros/imu/static_pressure" {
                let c = &message.channel;
                let id = *copied.entry(c.id).or_insert_with(|| {
                    let s = c.schema.as_ref().expect("schema");
                    let schema = writer.add_schema(&s.name, &s.encoding, &s.data).expect("schema");
                    writer.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata).expect("channel")
                });
                let header = mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: message.sequence,
                    log_time: message.log_time,
                    publish_time: message.publish_time,
                };
                writer.write_to_known_channel(&header, &message.data).expect("copy");
                continue;
            }
            let pressure =
                FluidPressure::from_value(&decode_cdr(&pressure_schema, &message.data).expect("cdr")).unwrap();
            let hpa = (pressure.fluid_pressure / 100.0) as f32;
            if !mavlink {
                let value = Value::record([("data", Value::Float(f64::from(hpa)))]);
                write_depth(&mut writer, message.log_time, &value);
                continue;
            }
            // What else the autopilot sends around each barometer reading.
            let heartbeat = Mavlink::with_payload(pressure.header.clone(), 0, &[0, 0, 0, 0, 2, 12, 81, 4, 3]);
            let attitude = Mavlink::with_payload(pressure.header.clone(), 30, &[7; 28]);
            let reading =
                ScaledPressure { time_boot_ms: 1000, press_abs_hpa: hpa, press_diff_hpa: 0.0, temperature_cdeg: 1850 };
            let bar30 = Mavlink::with_payload(pressure.header.clone(), 137, &reading.to_payload());
            let autopilot = ScaledPressure { press_abs_hpa: 1002.5, ..reading };
            let own_barometer = Mavlink::with_payload(pressure.header.clone(), 29, &autopilot.to_payload());
            for m in [heartbeat, own_barometer, bar30, attitude] {
                write_depth(&mut writer, message.log_time, &m.to_value());
            }
        }
        writer.finish().expect("finish");
    };
    let (mavlink, float) = (dir.join("demo_mavlink.mcap"), dir.join("demo_float_hpa.mcap"));
    write(&mavlink, true);
    write(&float, false);
    (mavlink, float)
}

#[test]
fn depth_from_mavros_mavlink_or_a_plain_float_gives_the_barometers_pose() {
    let dir = scratch_dir("mavlink-depth");
    let (mavlink, float) = demo_with_depth_as_mavlink_and_float(&dir);
    let pose = |recording: &std::path::Path, profile: Option<&std::path::Path>, name: &str| {
        let prefix = dir.join(name);
        let mut args = vec!["pose".to_string()];
        if let Some(p) = profile {
            args.extend(["--profile".into(), p.display().to_string()]);
        }
        args.extend([recording.display().to_string(), "-o".into(), prefix.display().to_string()]);
        let out = rovmap(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "{name}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        (std::fs::read_to_string(prefix.with_extension("tum")).expect("tum"), stdout)
    };
    let (reference, reference_out) = (&demo_pose().tum, &demo_pose().stdout);
    let (from_mavlink, mavlink_out) = pose(&mavlink, None, "mavlink");
    let profile = dir.join("float.toml");
    std::fs::write(&profile, "[topics]\npressure = \"/bar30/hpa\"\n[depth]\nfloat_unit = \"mbar\"\n").expect("profile");
    let (from_float, _) = pose(&float, Some(&profile), "float");
    let depth_line = |s: &str| s.lines().find(|l| l.starts_with("depth:")).unwrap_or_default().to_string();
    // Every barometer reading used; the three other MAVLink messages per reading skipped and counted.
    assert!(depth_line(reference_out).starts_with("depth: 601 used, 0 rejected"), "{reference_out}");
    assert!(
        depth_line(&mavlink_out).starts_with("depth: 601 used, 0 rejected")
            && depth_line(&mavlink_out).contains("1803 other messages on its topic skipped"),
        "{mavlink_out}"
    );
    // The same trajectory but for press_abs's float32 rounding (under 1 mm of depth).
    let poses = |tum: &str| -> Vec<Vec<f64>> {
        tum.lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let want = poses(reference);
    for (name, got) in [("mavlink", poses(&from_mavlink)), ("float", poses(&from_float))] {
        assert_eq!(got.len(), want.len(), "{name}");
        let worst_z = got.iter().zip(&want).map(|(a, b)| (a[3] - b[3]).abs()).fold(0.0, f64::max);
        let worst_xy =
            got.iter().zip(&want).map(|(a, b)| (a[1] - b[1]).abs().max((a[2] - b[2]).abs())).fold(0.0, f64::max);
        assert!(worst_z < 1e-3 && worst_xy < 1e-3, "{name}: z differs by up to {worst_z} m, x/y by {worst_xy} m");
        assert!(got.iter().zip(&want).any(|(a, b)| a[3] != b[3]), "{name}: the depth was not read from the new topic");
    }
}

/// A scenario written as the paper's lab records it (a ROS 1 bag: raw bgr8
/// overhead on `/TestOps/Camera`, the Bar30 only inside `/mavlink/from`, the
/// IMU with its yaw offset, no camera_info, no `/tf_static`), processed with
/// the lab's kind of launch file (its transforms as static_transform_publisher
/// nodes, its EKF's inputs named after topics the bag does not have) as the
/// profile's robot_localization parameters: the same report, map and pose as
/// its MCAP twin (`rovmap convert`; one processed with the frame stages on
/// one thread, the other on three), the inputs' bindings said, the pose and
/// the map within the demo's floors.
#[test]
fn a_lab_form_bag_with_the_labs_launch_file_processes_as_its_mcap_twin() {
    let dir = scratch_dir("lab-form");
    let text = std::fs::read_to_string(fixture("scenarios/lab_form.toml")).expect("scenario");
    let scenario = rovmap_sim::Scenario::from_toml(&text).expect("scenario");
    assert_eq!(scenario.output.form, rovmap_sim::scenario::OutputForm::LabBag);
    let bag = dir.join("lab.bag");
    rovmap_sim::simulate_to_file(&scenario, &bag, &mut |_| {}).expect("simulate");
    let (_, profile) = rovmap_sim::lab::lab_setup(&scenario);
    let profile_path = dir.join("lab_profile.toml");
    std::fs::write(&profile_path, profile.to_toml()).expect("profile");
    let world = rovmap_sim::World::new(&scenario).expect("world");
    let litter: Vec<serde_json::Value> = world
        .litter()
        .iter()
        .map(|o| serde_json::json!({ "id": o.id, "class": o.class.name(), "x": o.center[0], "y": o.center[1] }))
        .collect();
    let truth = dir.join("truth.json");
    std::fs::write(&truth, serde_json::json!({ "litter": litter }).to_string()).expect("truth");

    let info = rovmap(&["info", bag.to_str().unwrap()]);
    let info_out = String::from_utf8_lossy(&info.stdout);
    assert!(info_out.contains("(ROS 1 bag)"), "{info_out}");
    for (topic, ty) in [("/TestOps/Camera", "sensor_msgs/Image"), ("/mavlink/from", "mavros_msgs/Mavlink")] {
        assert!(info_out.lines().any(|l| l.starts_with(topic) && l.contains(ty)), "{topic}: {info_out}");
    }
    assert!(!info_out.contains("camera_info") && !info_out.contains("/tf_static"), "{info_out}");

    let twin = dir.join("twin.mcap");
    let out = rovmap(&["convert", bag.to_str().unwrap(), "-o", twin.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let results = dir.join("bag_results.mcap");
    let process = |recording: &std::path::Path, name: &str| {
        let prefix = dir.join(name);
        let mut args = vec![
            "process",
            recording.to_str().unwrap(),
            "--profile",
            profile_path.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
            "-o",
            prefix.to_str().unwrap(),
        ];
        // The frame stages on one thread for the bag and three for its twin:
        // the same results either way.
        if name == "bag" {
            args.extend(["--mcap", results.to_str().unwrap(), "--threads", "1"]);
        } else {
            args.extend(["--threads", "3"]);
        }
        let out = rovmap(&args);
        let said = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "{name}: {said}");
        let read = |suffix: &str| std::fs::read_to_string(format!("{}{suffix}", prefix.display())).expect(suffix);
        (read("_report.json"), read("_map.json"), read("_pose.tum"), said)
    };
    let (report, map, pose, said) = process(&bag, "bag");
    let (twin_report, twin_map, twin_pose, _) = process(&twin, "twin");
    assert!(map == twin_map && pose == twin_pose, "the bag's map or pose differs from its MCAP twin's");
    let a: serde_json::Value = serde_json::from_str(&report).unwrap();
    let b: serde_json::Value = serde_json::from_str(&twin_report).unwrap();
    assert_eq!(a, b, "the bag's report differs from its MCAP twin's");

    // The lab's inputs bound to rovmap's stages, and said.
    for binding in [
        "bound: odom0 (`/BlueRov2/real_coord`, not in the recording; fuses x, y) to the overhead camera's patch fix",
        "bound: odom1 (`/BlueRov2/odom/depth`, not in the recording; fuses z) to the barometer's depth",
        "bound: imu0 (`/BlueRov2/imu`, not in the recording) to the IMU `/mavros/imu/data`",
    ] {
        assert!(said.contains(binding) || report.contains(binding), "{binding}: {said}");
    }
    // Its header stamps are six days before its log times (the scenario's
    // `output.header_stamp_offset_s`): said, the filter on the stamps, the
    // results MCAP logged on the recording's clock (beside its messages) with
    // the stamps in the headers.
    assert!(said.contains("header stamps are 518400.0 s (6.00 days) before the log times"), "{said}");
    let results_bytes = std::fs::read(&results).expect("results MCAP");
    let summary = mcap::Summary::read(&results_bytes).expect("summary").expect("a summary");
    let stats = summary.stats.expect("statistics");
    let bag_start = scenario.start_time_s as f64;
    let (first, last) = (stats.message_start_time as f64 * 1e-9, stats.message_end_time as f64 * 1e-9);
    assert!(
        first >= bag_start - 1.0 && last <= bag_start + scenario.duration_s + 1.0,
        "results logged from {first} to {last} s, the bag from {bag_start} s for {} s",
        scenario.duration_s
    );
    let odometry = mcap::MessageStream::new(&results_bytes)
        .expect("stream")
        .map(|m| m.expect("message"))
        .find(|m| m.channel.topic == "/rovmap/odometry/filtered")
        .expect("an odometry message");
    let stamp = u32::from_le_bytes(odometry.data[4..8].try_into().unwrap()) as f64;
    let logged = odometry.log_time as f64 * 1e-9;
    assert!((logged - stamp - 518_400.0).abs() < 1.0, "odometry stamped {stamp} s, logged at {logged} s");

    // The demo's floors: the pose within centimetres, every item mapped.
    let number = |path: &str| a.pointer(path).and_then(serde_json::Value::as_f64);
    let pose_rmse = number("/pose_rmse/x_m").zip(number("/pose_rmse/y_m")).map(|(x, y)| x.hypot(y));
    let map_rmse = number("/fused/evaluation/rmse_m");
    println!("lab form: pose RMSE {pose_rmse:?} m, map RMSE {map_rmse:?} m");
    assert!(pose_rmse.is_some_and(|r| r < 0.05), "pose RMSE {pose_rmse:?}: {report}");
    assert!(map_rmse.is_some_and(|r| r < 0.10), "map RMSE {map_rmse:?}: {report}");
    // 96 MB each: not kept.
    let _ = std::fs::remove_file(&bag);
    let _ = std::fs::remove_file(&twin);
}

/// The demo re-recorded with its header stamps six days before its log times
/// (every header, as a bag recorded while another played back): the replay
/// says by how much, runs on header stamps by default, and on the log times
/// with `clock = "log_time"`, where it is the demo's replay exactly.
#[test]
fn header_stamps_days_from_the_log_times_are_said_and_the_log_time_clock_replays_the_original() {
    use rovmap_core::decode::{decode_cdr, encode_cdr, parse_ros2msg, Value};
    const SHIFT_S: i64 = 6 * 86_400;
    fn shift(value: &mut Value) {
        if let Value::Struct(fields) = value {
            for (name, v) in fields.iter_mut() {
                match (name.as_str(), &mut *v) {
                    ("stamp", Value::Struct(stamp)) => {
                        if let Some((_, Value::Int(sec))) = stamp.iter_mut().find(|(n, _)| n == "sec") {
                            *sec -= SHIFT_S;
                        }
                    }
                    _ => shift(v),
                }
            }
        } else if let Value::Array(items) = value {
            items.iter_mut().for_each(shift);
        }
    }
    let dir = scratch_dir("clock");
    let shifted = dir.join("demo_stamps_six_days_early.mcap");
    let bytes = std::fs::read(fixture("demo.mcap")).expect("demo");
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(std::fs::File::create(&shifted).expect("create")))
        .expect("writer");
    let mut channels = std::collections::HashMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("stream") {
        let message = message.expect("message");
        let c = &message.channel;
        let s = c.schema.as_ref().expect("schema");
        let (id, schema) = channels.entry(c.id).or_insert_with(|| {
            let schema_id = writer.add_schema(&s.name, &s.encoding, &s.data).expect("schema");
            let id = writer.add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata).expect("channel");
            (id, parse_ros2msg(&s.name, std::str::from_utf8(&s.data).expect("text")).expect("ros2msg"))
        });
        let mut value = decode_cdr(schema, &message.data).expect("cdr");
        shift(&mut value);
        let header = mcap::records::MessageHeader {
            channel_id: *id,
            sequence: message.sequence,
            log_time: message.log_time,
            publish_time: message.publish_time,
        };
        writer.write_to_known_channel(&header, &encode_cdr(schema, &value).expect("encode")).expect("write");
    }
    writer.finish().expect("finish");

    let pose = |recording: &std::path::Path, profile: Option<&str>, name: &str| {
        let prefix = dir.join(name);
        let mut args =
            vec!["pose".to_string(), recording.display().to_string(), "-o".into(), prefix.display().to_string()];
        if let Some(text) = profile {
            let path = dir.join(format!("{name}.toml"));
            std::fs::write(&path, text).expect("profile");
            args.extend(["--profile".into(), path.display().to_string()]);
        }
        let out = rovmap(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let said = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "{name}: {said}");
        (std::fs::read_to_string(prefix.with_extension("tum")).expect("tum"), said)
    };
    let reference = &demo_pose().tum;
    let reference_said = format!("{}{}", demo_pose().stdout, demo_pose().stderr);
    assert!(!reference_said.contains("header stamps are"), "{reference_said}");
    let (on_headers, said) = pose(&shifted, None, "headers");
    assert!(
        said.contains("/mavros/imu/data: header stamps are 518400.0 s (6.00 days) before the log times")
            && said.contains("`clock = \"log_time\"`"),
        "{said}"
    );
    let first_stamp = |tum: &str| -> f64 {
        tum.lines().find(|l| !l.starts_with('#')).and_then(|l| l.split_whitespace().next()).unwrap().parse().unwrap()
    };
    assert!((first_stamp(reference) - first_stamp(&on_headers) - SHIFT_S as f64).abs() < 1e-3);
    let (on_log_times, said) = pose(&shifted, Some("clock = \"log_time\"\n"), "log_times");
    assert!(said.contains("the replay runs on the log times"), "{said}");
    assert!(&on_log_times == reference, "on the log times, the shifted recording replays as the original");
}
