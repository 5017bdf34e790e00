//! MAVLink as mavros records it: `mavros_msgs/Mavlink` (`/mavlink/from`,
//! every message the autopilot sends), and the one payload the pipeline
//! reads from it: the barometers' `SCALED_PRESSURE` family (a BlueROV2's
//! Bar30 is `SCALED_PRESSURE2`).

use super::{header_of, read, Header, RosMessage, Value, ViewError};

/// `mavros_msgs/Mavlink`: one raw MAVLink message (mavros 1.x and 2.x).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mavlink {
    /// Header: the time mavros received the message.
    pub header: Header,
    /// The message id (`SCALED_PRESSURE2` is 137).
    pub msgid: u32,
    /// The payload's length in bytes (MAVLink 2 drops trailing zero bytes,
    /// so it can be shorter than the message's full size).
    pub len: u8,
    /// The payload, little-endian, padded to whole `uint64`s.
    pub payload64: Vec<u64>,
}

impl RosMessage for Mavlink {
    const TYPE_NAME: &'static str = "mavros_msgs/msg/Mavlink";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        let len = read(v, "len", Value::as_u64)?;
        let payload64 = read(v, "payload64", |p| p.as_array()?.iter().map(Value::as_u64).collect())?;
        Ok(Mavlink {
            header: header_of(v)?,
            msgid: super::u32_of(v, "msgid")?,
            len: u8::try_from(len).map_err(|_| ViewError::new("len", "a uint8", len.to_string()))?,
            payload64,
        })
    }

    fn to_value(&self) -> Value {
        Value::record([
            ("header", self.header.to_value()),
            ("framing_status", Value::UInt(1)),
            ("magic", Value::UInt(0xFD)),
            ("len", Value::UInt(self.len.into())),
            ("incompat_flags", Value::UInt(0)),
            ("compat_flags", Value::UInt(0)),
            ("seq", Value::UInt(0)),
            ("sysid", Value::UInt(1)),
            ("compid", Value::UInt(1)),
            ("msgid", Value::UInt(self.msgid.into())),
            ("checksum", Value::UInt(0)),
            ("payload64", Value::Array(self.payload64.iter().map(|&w| Value::UInt(w)).collect())),
            ("signature", Value::Bytes(Vec::new())),
        ])
    }
}

impl Mavlink {
    /// The payload's bytes: `len` of them (at most what `payload64` holds).
    pub fn payload(&self) -> Vec<u8> {
        let mut bytes: Vec<u8> = self.payload64.iter().flat_map(|w| w.to_le_bytes()).collect();
        bytes.truncate(usize::from(self.len));
        bytes
    }

    /// A message carrying `payload` (the simulator's and the tests').
    pub fn with_payload(header: Header, msgid: u32, payload: &[u8]) -> Mavlink {
        let payload64 = payload
            .chunks(8)
            .map(|c| {
                let mut word = [0u8; 8];
                word[..c.len()].copy_from_slice(c);
                u64::from_le_bytes(word)
            })
            .collect();
        Mavlink { header, msgid, len: payload.len().min(255) as u8, payload64 }
    }
}

/// The barometer messages of MAVLink's common set, all of one layout.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ScaledPressureMessage {
    /// `SCALED_PRESSURE` (msgid 29): the autopilot's own barometer.
    #[serde(rename = "SCALED_PRESSURE")]
    ScaledPressure,
    /// `SCALED_PRESSURE2` (msgid 137): the second barometer, a BlueROV2's Bar30.
    #[default]
    #[serde(rename = "SCALED_PRESSURE2")]
    ScaledPressure2,
    /// `SCALED_PRESSURE3` (msgid 143).
    #[serde(rename = "SCALED_PRESSURE3")]
    ScaledPressure3,
}

impl ScaledPressureMessage {
    /// The MAVLink message id.
    pub fn msgid(self) -> u32 {
        match self {
            ScaledPressureMessage::ScaledPressure => 29,
            ScaledPressureMessage::ScaledPressure2 => 137,
            ScaledPressureMessage::ScaledPressure3 => 143,
        }
    }

    /// The message's name.
    pub fn name(self) -> &'static str {
        match self {
            ScaledPressureMessage::ScaledPressure => "SCALED_PRESSURE",
            ScaledPressureMessage::ScaledPressure2 => "SCALED_PRESSURE2",
            ScaledPressureMessage::ScaledPressure3 => "SCALED_PRESSURE3",
        }
    }
}

/// A `SCALED_PRESSURE`-family payload.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaledPressure {
    /// Milliseconds since the autopilot booted.
    pub time_boot_ms: u32,
    /// Absolute pressure, hPa.
    pub press_abs_hpa: f32,
    /// Differential pressure, hPa.
    pub press_diff_hpa: f32,
    /// Temperature, centi-degrees Celsius.
    pub temperature_cdeg: i16,
}

impl ScaledPressure {
    /// Full payload size of the MAVLink 1 fields (MAVLink 2 adds
    /// `temperature_press_diff`, 2 more bytes, not read here).
    const SIZE: usize = 14;

    /// Reads a payload; MAVLink 2's truncated payloads (trailing zero bytes
    /// dropped) are padded back with zeros, as MAVLink specifies.
    pub fn from_payload(payload: &[u8]) -> ScaledPressure {
        let mut b = [0u8; Self::SIZE];
        let n = payload.len().min(Self::SIZE);
        b[..n].copy_from_slice(&payload[..n]);
        ScaledPressure {
            time_boot_ms: u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            press_abs_hpa: f32::from_le_bytes([b[4], b[5], b[6], b[7]]),
            press_diff_hpa: f32::from_le_bytes([b[8], b[9], b[10], b[11]]),
            temperature_cdeg: i16::from_le_bytes([b[12], b[13]]),
        }
    }

    /// The payload, MAVLink 2-truncated (trailing zero bytes dropped).
    pub fn to_payload(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(Self::SIZE + 2);
        b.extend_from_slice(&self.time_boot_ms.to_le_bytes());
        b.extend_from_slice(&self.press_abs_hpa.to_le_bytes());
        b.extend_from_slice(&self.press_diff_hpa.to_le_bytes());
        b.extend_from_slice(&self.temperature_cdeg.to_le_bytes());
        b.extend_from_slice(&0i16.to_le_bytes());
        while b.len() > 1 && b.last() == Some(&0) {
            b.pop();
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_truncated_mavlink2_payload_reads_as_its_full_form() {
        let reading =
            ScaledPressure { time_boot_ms: 123_456, press_abs_hpa: 1013.25, press_diff_hpa: 0.0, temperature_cdeg: 0 };
        let payload = reading.to_payload();
        assert_eq!(payload.len(), 8, "press_diff and temperature are zero: MAVLink 2 drops them");
        let message = Mavlink::with_payload(Header::default(), 137, &payload);
        assert_eq!((message.len, message.payload64.len()), (8, 1));
        let back = Mavlink::from_value(&message.to_value()).expect("round trip");
        assert_eq!(back, message);
        assert_eq!(ScaledPressure::from_payload(&back.payload()), reading);
        // The lab's own figure: 1013.25 hPa as press_abs, little-endian at byte 4.
        assert_eq!(&back.payload()[4..8], &1013.25f32.to_le_bytes());
        let full = ScaledPressure { temperature_cdeg: -150, press_diff_hpa: 0.5, ..reading };
        assert_eq!(ScaledPressure::from_payload(&full.to_payload()), full);
        assert_eq!(ScaledPressureMessage::default().msgid(), 137);
    }
}
