//! The filter alone over a recording (`rovmap ekf`, robot_localization's own
//! regression): robot_localization's parameters, the recording's sensor
//! topics and `/tf_static`, no camera stages.

use std::collections::BTreeSet;

use super::channels::ChannelDecoders;
use super::clock;
use super::error::PipelineError;
use crate::ekf::config::EkfConfig;
use crate::ekf::node::{EkfNode, FilteredState, SensorReport};
use crate::msgs::{ros_type_of, RosMessage, TfMessage};
use crate::recording::{ByteSource, MessageFilter, Recording};

/// The latched topic robot_localization reads static transforms from.
pub const TF_STATIC_TOPIC: &str = "/tf_static";

/// The outcome of an EKF replay.
#[derive(Clone, Debug)]
pub struct EkfReplay {
    /// Filter output, one state per filter cycle that fused something.
    pub trajectory: Vec<FilteredState>,
    /// Per-sensor counts.
    pub sensors: Vec<SensorReport>,
    /// Messages read from the recording.
    pub messages_read: u64,
    /// Problems met on the way (missing topics, unreadable chunks or messages).
    pub warnings: Vec<String>,
    /// The recording's log time minus the filter's stamps, seconds
    /// ([`clock::StampOffset`]).
    pub stamp_offset_secs: f64,
}

/// Runs robot_localization's ekf_node over a recording, in log-time order.
///
/// `/tf_static` is read first (it is latched: a node sees it whenever it
/// starts). `progress` gets `(log time done, log time total)` in nanoseconds.
pub fn replay_ekf(
    recording: &Recording,
    source: &mut dyn ByteSource,
    config: EkfConfig,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<EkfReplay, PipelineError> {
    let mut config = config;
    let mut warnings = Vec::new();
    let present: Vec<&str> = recording.channels.values().map(|c| c.topic.as_str()).collect();
    let missing = config.resolve_topics(present.iter().copied());
    if !config.sensors.is_empty() && missing.len() == config.sensors.len() {
        return Err(PipelineError::NoSensorTopic { wanted: missing.join("; "), present: present.join(", ") });
    }
    warnings.extend(missing);
    warnings.extend(config.warnings.iter().cloned());
    let mut node = EkfNode::new(config);
    let wanted: BTreeSet<String> = node.sensor_topics().map(str::to_string).collect();

    let mut decoders = ChannelDecoders::new(recording);
    let mut messages_read = 0u64;
    let tf_static = MessageFilter::topics([TF_STATIC_TOPIC]);
    let mut read_warnings = Vec::new();
    let tf_messages: Vec<_> = decoders.read(recording, source, tf_static, &mut read_warnings).collect();
    for message in tf_messages {
        messages_read += 1;
        if ros_type_of(&message.schema_name) != TfMessage::TYPE_NAME {
            continue;
        }
        match TfMessage::from_value(&message.value) {
            Ok(tf) => warnings.extend(node.handle_tf_static(&tf)),
            Err(e) => warnings.push(format!("{TF_STATIC_TOPIC} at {:.3} s: {e}", message.log_time_secs())),
        }
    }

    let mut trajectory = Vec::new();
    let (start, end) = (recording.start_nanos, recording.end_nanos);
    let span = end.saturating_sub(start);
    let mut last_progress = 0;
    let mut stamp_offset = clock::StampOffset::default();
    let sensors = MessageFilter { topics: Some(wanted), ..Default::default() };
    for message in decoders.read(recording, source, sensors, &mut read_warnings) {
        messages_read += 1;
        stamp_offset.observe(&message);
        let done = message.log_time.saturating_sub(start);
        if done - last_progress.min(done) > span / 200 {
            progress(done, span);
            last_progress = done;
        }
        trajectory.extend(node.handle_message(&message.topic, message.log_time_secs(), &message.value));
    }
    trajectory.extend(node.finish());
    warnings.extend(read_warnings);
    progress(span, span);
    for report in node.reports() {
        if let Some(problem) = &report.last_problem {
            warnings.push(format!("{} ({}): last problem: {problem}", report.name, report.topic));
        }
    }
    Ok(EkfReplay {
        trajectory,
        sensors: node.reports().to_vec(),
        messages_read,
        warnings,
        stamp_offset_secs: stamp_offset.secs(),
    })
}
