//! Any recording rovmap reads written out as a standard MCAP file: every
//! channel with its schema as recorded (a ROS 1 bag's connections become
//! `ros1msg` schemas and `ros1` channels, as `mcap convert` writes them),
//! every message with its log and publish time, the metadata records. The
//! results MCAP's `--with-source` copies the recording through the same two
//! calls, [`add_channels`] and [`write_message`].

use std::collections::HashMap;
use std::io::{Seek, Write};

use super::{ByteSource, MessageFilter, RawMessage, Recording};

/// What [`write_mcap`] wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ConvertReport {
    /// Messages written.
    pub messages: u64,
    /// Channels written.
    pub channels: usize,
    /// The MCAP profile in the header (`ros1`, `ros2`, or empty for a mix).
    pub profile: String,
    /// Chunks that could not be read (their messages are missing), by offset.
    pub skipped: Vec<String>,
}

/// Adds `recording`'s metadata records and channels (schemas and encodings
/// as recorded) to `writer`; returns the recording's channel ids -> the writer's.
pub fn add_channels<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    recording: &Recording,
) -> Result<HashMap<u16, u16>, mcap::McapError> {
    for record in &recording.metadata {
        writer
            .write_metadata(&mcap::records::Metadata { name: record.name.clone(), metadata: record.entries.clone() })?;
    }
    let mut copied = HashMap::new();
    for c in recording.channels.values() {
        let schema = writer.add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data)?;
        copied.insert(c.id, writer.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)?);
    }
    Ok(copied)
}

/// Writes a recorded message on its channel copied by [`add_channels`]
/// (a message of a channel not copied is left out).
pub fn write_message<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    copied: &HashMap<u16, u16>,
    raw: &RawMessage,
) -> Result<(), mcap::McapError> {
    let Some(&channel_id) = copied.get(&raw.channel_id) else { return Ok(()) };
    let header = mcap::records::MessageHeader {
        channel_id,
        sequence: raw.sequence,
        log_time: raw.log_time,
        publish_time: raw.publish_time,
    };
    writer.write_to_known_channel(&header, &raw.data)
}

/// The profile an MCAP of these channels declares: `ros1` or `ros2` when
/// every channel is of one, else none.
fn profile_of(recording: &Recording) -> &'static str {
    let all = |encoding: &str| recording.channels.values().all(|c| c.message_encoding == encoding);
    match () {
        _ if recording.channels.is_empty() => "",
        _ if all("ros1") => "ros1",
        _ if all("cdr") => "ros2",
        _ => "",
    }
}

/// Writes the whole of `recording` (read through `source`) to `out` as MCAP
/// with a summary and chunk indexes; `progress` gets `(messages done, total)`.
/// A chunk that cannot be read is left out and named in the report.
pub fn write_mcap<W: Write + Seek>(
    out: W,
    recording: &Recording,
    source: &mut dyn ByteSource,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<(W, ConvertReport), mcap::McapError> {
    let profile = profile_of(recording);
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile(profile)
        .library(concat!("rovmap ", env!("CARGO_PKG_VERSION")));
    let mut writer = options.create(out)?;
    let copied = add_channels(&mut writer, recording)?;
    let mut report = ConvertReport { channels: copied.len(), profile: profile.into(), ..Default::default() };
    for raw in recording.messages(source, MessageFilter::default()) {
        match raw {
            Ok(raw) => {
                write_message(&mut writer, &copied, &raw)?;
                report.messages += 1;
                if report.messages.is_multiple_of(1024) {
                    progress(report.messages, recording.message_count);
                }
            }
            Err(e) => report.skipped.push(e.to_string()),
        }
    }
    progress(report.messages, recording.message_count);
    writer.finish()?;
    Ok((writer.into_inner(), report))
}
