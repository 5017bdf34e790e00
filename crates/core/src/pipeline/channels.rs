//! One decoder per channel, built from its schema once, and the decoded stream.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::Arc;

use crate::decode::{MessageDecoder, Value};
use crate::msgs::foxglove::to_ros_layout;
use crate::recording::{ByteSource, ChunkCache, MessageFilter, Recording};

/// A message decoded into a value tree, with where it came from.
#[derive(Clone, Debug)]
pub struct DecodedMessage {
    /// Channel id.
    pub channel_id: u16,
    /// Topic.
    pub topic: String,
    /// Schema name as stored.
    pub schema_name: String,
    /// Log time, nanoseconds.
    pub log_time: u64,
    /// Publish time, nanoseconds.
    pub publish_time: u64,
    /// The message (a Foxglove schema's in its ROS twin's layout, see
    /// [`crate::msgs::foxglove`]).
    pub value: Value,
}

impl DecodedMessage {
    /// Log time in seconds.
    pub fn log_time_secs(&self) -> f64 {
        self.log_time as f64 * 1e-9
    }
}

/// Decoders for a recording's channels, each built from its schema once;
/// clones share them.
#[derive(Clone)]
pub struct ChannelDecoders {
    by_channel: Arc<HashMap<u16, Result<MessageDecoder, String>>>,
    /// Problems already reported once per channel.
    reported: HashMap<u16, u64>,
    /// Channels without a decoder whose reason has been given.
    described_undecodable: HashSet<u16>,
}

impl ChannelDecoders {
    /// Decoders for `recording`'s channels, within its per-message limit.
    pub fn new(recording: &Recording) -> Self {
        let by_channel = recording
            .channels
            .values()
            .map(|c| {
                let decoder =
                    MessageDecoder::new(&c.schema_name, &c.schema_encoding, &c.schema_data, &c.message_encoding)
                        .map(|d| d.with_max_decoded_bytes(recording.max_decoded_message_bytes))
                        .map_err(|e| format!("topic `{}` ({}): {e}", c.topic, c.schema_name));
                (c.id, decoder)
            })
            .collect();
        ChannelDecoders {
            by_channel: Arc::new(by_channel),
            reported: HashMap::new(),
            described_undecodable: HashSet::new(),
        }
    }

    /// The decoder of a channel, or why there is none.
    pub fn decoder(&self, channel_id: u16) -> Result<&MessageDecoder, String> {
        match self.by_channel.get(&channel_id) {
            Some(Ok(d)) => Ok(d),
            Some(Err(e)) => Err(e.clone()),
            None => Err(format!("channel {channel_id} is not in the recording's channel list")),
        }
    }

    /// Reads and decodes the messages passing `filter`, in log-time order.
    /// Unreadable chunks and messages are skipped; the first few problems of
    /// each channel go to `warnings`, with a count at the end.
    pub fn read<'a>(
        &'a mut self,
        recording: &'a Recording,
        source: &'a mut dyn ByteSource,
        filter: MessageFilter,
        warnings: &'a mut Vec<String>,
    ) -> impl Iterator<Item = DecodedMessage> + 'a {
        self.read_with(recording, source, filter, None, warnings)
    }

    /// [`read`](Self::read), taking inflated chunks from `cache` (when given)
    /// and leaving the ones it inflates there.
    pub fn read_with<'a>(
        &'a mut self,
        recording: &'a Recording,
        source: &'a mut dyn ByteSource,
        filter: MessageFilter,
        cache: Option<&'a mut ChunkCache>,
        warnings: &'a mut Vec<String>,
    ) -> impl Iterator<Item = DecodedMessage> + 'a {
        const REPORTED_PER_CHANNEL: u64 = 3;
        let mut reader = match cache {
            Some(cache) => recording.messages_cached(source, filter, cache),
            None => recording.messages(source, filter),
        };
        // Problems past the first few of a channel, counted in this read and
        // summed up once when it ends; a channel that cannot be decoded at
        // all is described once, then only counted.
        let mut unreported: BTreeMap<u16, u64> = BTreeMap::new();
        let mut skipped: BTreeMap<u16, u64> = BTreeMap::new();
        std::iter::from_fn(move || loop {
            let Some(next) = reader.next() else {
                let topic = |channel: u16| recording.channels.get(&channel).map_or("?", |c| c.topic.as_str());
                for (channel, n) in std::mem::take(&mut unreported) {
                    warnings.push(format!(
                        "topic `{}`: {n} more undecodable message{} (only the first {REPORTED_PER_CHANNEL} are described)",
                        topic(channel),
                        if n == 1 { "" } else { "s" }
                    ));
                }
                for (channel, n) in std::mem::take(&mut skipped) {
                    warnings.push(format!(
                        "topic `{}`: {n} message{} skipped (the channel cannot be decoded)",
                        topic(channel),
                        if n == 1 { "" } else { "s" }
                    ));
                }
                return None;
            };
            let raw = match next {
                Ok(raw) => raw,
                Err(e) => {
                    warnings.push(e.to_string());
                    continue;
                }
            };
            let Some(channel) = recording.channels.get(&raw.channel_id) else { continue };
            let decoder = match self.decoder(raw.channel_id) {
                Ok(decoder) => decoder,
                Err(e) => {
                    if self.described_undecodable.insert(raw.channel_id) {
                        warnings.push(e);
                    }
                    *skipped.entry(raw.channel_id).or_insert(0) += 1;
                    continue;
                }
            };
            // A Foxglove schema's message is handed on in its ROS twin's layout.
            let decoded = decoder
                .decode(&raw.data)
                .map_err(|e| e.to_string())
                .and_then(|v| to_ros_layout(&channel.schema_name, v).map_err(|e| e.to_string()))
                .map_err(|e| format!("topic `{}`, message logged at {} ns: {e}", channel.topic, raw.log_time));
            match decoded {
                Ok(value) => {
                    return Some(DecodedMessage {
                        channel_id: raw.channel_id,
                        topic: channel.topic.clone(),
                        schema_name: channel.schema_name.clone(),
                        log_time: raw.log_time,
                        publish_time: raw.publish_time,
                        value,
                    });
                }
                Err(e) => {
                    let count = self.reported.entry(raw.channel_id).or_insert(0);
                    *count += 1;
                    if *count <= REPORTED_PER_CHANNEL {
                        warnings.push(e);
                    } else {
                        *unreported.entry(raw.channel_id).or_insert(0) += 1;
                    }
                }
            }
        })
    }
}
