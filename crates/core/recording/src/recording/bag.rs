//! A `ros2 bag record -s mcap` folder: `metadata.yaml` (rosbag2's bag
//! information: the files in order, message counts per topic) beside split
//! `NAME_0.mcap`, `NAME_1.mcap`, ... This reads the metadata and puts the
//! files in recording order; the files themselves are opened as one
//! recording by [`Recording::open_parts`](super::Recording::open_parts).

use serde_yaml::Value;

/// rosbag2's name for the bag information file.
pub const BAG_METADATA_FILE: &str = "metadata.yaml";

/// One topic as `metadata.yaml` lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct BagTopic {
    /// Topic name.
    pub name: String,
    /// Message type.
    pub type_name: String,
    /// Messages recorded.
    pub message_count: u64,
}

/// What `metadata.yaml` says about the bag.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BagMetadata {
    /// The storage plugin (`mcap`, `sqlite3`).
    pub storage: String,
    /// The files, in recording order, relative to the folder.
    pub files: Vec<String>,
    /// Messages in all files.
    pub message_count: Option<u64>,
    /// Per topic.
    pub topics: Vec<BagTopic>,
}

impl BagMetadata {
    /// Reads a rosbag2 `metadata.yaml`.
    pub fn parse(text: &str) -> Result<BagMetadata, String> {
        let root: Value = crate::yaml::from_str(text).map_err(|e| format!("{BAG_METADATA_FILE}: {e}"))?;
        let info = root
            .get("rosbag2_bagfile_information")
            .ok_or_else(|| format!("{BAG_METADATA_FILE}: no `rosbag2_bagfile_information` (not a rosbag2 bag)"))?;
        let text_of = |v: Option<&Value>| v.and_then(Value::as_str).unwrap_or_default().to_string();
        let mut files: Vec<String> = info
            .get("relative_file_paths")
            .and_then(Value::as_sequence)
            .map(|s| s.iter().filter_map(Value::as_str).map(str::to_string).collect())
            .unwrap_or_default();
        if files.is_empty() {
            // Older writers list only `files: [{path, ...}]`.
            files = info
                .get("files")
                .and_then(Value::as_sequence)
                .map(|s| s.iter().filter_map(|f| f.get("path").and_then(Value::as_str)).map(str::to_string).collect())
                .unwrap_or_default();
        }
        let topics = info
            .get("topics_with_message_count")
            .and_then(Value::as_sequence)
            .map(|s| {
                s.iter()
                    .filter_map(|t| {
                        let meta = t.get("topic_metadata")?;
                        Some(BagTopic {
                            name: text_of(meta.get("name")),
                            type_name: text_of(meta.get("type")),
                            message_count: t.get("message_count").and_then(Value::as_u64).unwrap_or(0),
                        })
                    })
                    .collect()
            })
            .unwrap_or_default();
        Ok(BagMetadata {
            storage: text_of(info.get("storage_identifier")),
            files,
            message_count: info.get("message_count").and_then(Value::as_u64),
            topics,
        })
    }

    /// Where the counts the bag says differ from the recording's (a bag
    /// cut short, a file missing): one line per difference.
    pub fn count_differences(&self, recording: &super::Recording) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(n) = self.message_count.filter(|&n| n != recording.message_count) {
            out.push(format!("{BAG_METADATA_FILE} says {n} messages, the files hold {}", recording.message_count));
        }
        for t in &self.topics {
            let held = recording.channel_by_topic(&t.name).and_then(|c| c.message_count);
            match held {
                None if recording.channel_by_topic(&t.name).is_none() => {
                    out.push(format!("{BAG_METADATA_FILE} lists `{}`, which no file has", t.name))
                }
                Some(h) if h != t.message_count => out.push(format!(
                    "`{}`: {BAG_METADATA_FILE} says {} messages, the files hold {h}",
                    t.name, t.message_count
                )),
                _ => {}
            }
        }
        out
    }
}

/// A recording split across files, as a bag folder holds it: its files in
/// recording order and its `metadata.yaml`, read the same way by the CLI (a
/// folder on disk) and the page (files picked or dropped together).
#[derive(Clone, Debug, PartialEq)]
pub struct BagFolder {
    /// Indices into the file names given, in recording order ([`bag_file_order`]).
    pub order: Vec<usize>,
    /// The folder's `metadata.yaml`, parsed, when there is one.
    pub metadata: Option<BagMetadata>,
}

impl BagFolder {
    /// `names`: the folder's file names (no folders); `metadata_yaml`: the
    /// text of its [`BAG_METADATA_FILE`], when it has one.
    pub fn read(names: &[String], metadata_yaml: Option<&str>) -> Result<BagFolder, String> {
        let metadata = metadata_yaml.map(BagMetadata::parse).transpose()?;
        let order = bag_file_order(names, metadata.as_ref())?;
        Ok(BagFolder { order, metadata })
    }
}

/// The recording files of a bag folder in recording order, by index into
/// `names` (file names, no folders): the order `metadata` lists them in when
/// given (every listed file must be there), else by the split index before
/// the extension (`NAME_0.mcap`, `NAME_1.mcap`, ..., `NAME_10.mcap`, as
/// rosbag2 writes them; `NAME_0.bag`, `NAME_1.bag`, ..., as `rosbag record
/// --split` does). MCAP files when there are any, else ROS 1 bags.
pub fn bag_file_order(names: &[String], metadata: Option<&BagMetadata>) -> Result<Vec<usize>, String> {
    let base = |path: &str| path.rsplit(['/', '\\']).next().unwrap_or(path).to_string();
    if let Some(m) = metadata.filter(|m| !m.files.is_empty()) {
        return m
            .files
            .iter()
            .map(|f| {
                let f = base(f);
                names
                    .iter()
                    .position(|n| base(n) == f)
                    .ok_or_else(|| format!("{BAG_METADATA_FILE} lists `{f}`, which is not among the files given"))
            })
            .collect();
    }
    let with = |extension: &str| -> Vec<usize> {
        (0..names.len()).filter(|&i| names[i].to_ascii_lowercase().ends_with(extension)).collect()
    };
    let (mut files, extension) = match (with(".mcap"), with(".bag")) {
        (mcaps, _) if !mcaps.is_empty() => (mcaps, ".mcap"),
        (_, bags) if !bags.is_empty() => (bags, ".bag"),
        _ => return Err("no .mcap or .bag file among the files given".into()),
    };
    let split_index = |name: &str| -> (String, u64) {
        let stem = &name[..name.len() - extension.len()];
        match stem.rsplit_once('_') {
            Some((head, n)) if n.chars().all(|c| c.is_ascii_digit()) && !n.is_empty() => {
                (head.to_string(), n.parse().unwrap_or(u64::MAX))
            }
            _ => (stem.to_string(), 0),
        }
    };
    files.sort_by_key(|&i| split_index(&base(&names[i])));
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    const METADATA: &str = "rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 3000000000
  message_count: 30
  topics_with_message_count:
    - topic_metadata:
        name: /imu
        type: sensor_msgs/msg/Imu
        serialization_format: cdr
        offered_qos_profiles: \"\"
      message_count: 30
  compression_format: \"\"
  relative_file_paths:
    - run_0.mcap
    - run_1.mcap
    - run_2.mcap
";

    #[test]
    fn metadata_gives_the_files_in_order_and_the_counts() {
        let m = BagMetadata::parse(METADATA).unwrap();
        assert_eq!(m.storage, "mcap");
        assert_eq!(m.files, ["run_0.mcap", "run_1.mcap", "run_2.mcap"]);
        assert_eq!(m.message_count, Some(30));
        assert_eq!(
            m.topics,
            [BagTopic { name: "/imu".into(), type_name: "sensor_msgs/msg/Imu".into(), message_count: 30 }]
        );
        let names: Vec<String> = ["run_2.mcap", "metadata.yaml", "run_0.mcap", "run_1.mcap"].map(String::from).into();
        assert_eq!(bag_file_order(&names, Some(&m)).unwrap(), [2, 3, 0]);
        let folder = BagFolder::read(&names, Some(METADATA)).unwrap();
        assert_eq!((folder.order, folder.metadata), (vec![2, 3, 0], Some(m.clone())));
        assert!(BagFolder::read(&names, Some("not: [a bag")).is_err());
        let missing: Vec<String> = ["run_0.mcap", "run_2.mcap"].map(String::from).into();
        assert!(bag_file_order(&missing, Some(&m)).unwrap_err().contains("run_1.mcap"));
        assert!(BagMetadata::parse("a: 1").unwrap_err().contains("not a rosbag2 bag"));
    }

    #[test]
    fn without_metadata_files_go_by_their_split_index() {
        let names: Vec<String> = ["b_10.mcap", "b_2.mcap", "notes.txt", "b_0.mcap"].map(String::from).into();
        assert_eq!(bag_file_order(&names, None).unwrap(), [3, 1, 0]);
        assert!(bag_file_order(&["x.yaml".to_string()], None).is_err());
        let bags: Vec<String> = ["run_1.bag", "run_0.bag", "notes.txt", "run_10.bag"].map(String::from).into();
        assert_eq!(bag_file_order(&bags, None).unwrap(), [1, 0, 3]);
    }
}
