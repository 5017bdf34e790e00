//! Which clock a replay runs on: messages' header stamps (robot_localization's
//! way, the default) or their log times (when the recorder wrote them), and
//! how far apart the two are. Real recordings disagree: stamps of zero from
//! a driver that never sets them, or hours and days away from the log times
//! (a bag re-recorded while another played, a robot without a synced clock).

use serde::{Deserialize, Serialize};

use super::channels::DecodedMessage;
use crate::decode::Value;
use crate::msgs::header_of;

/// The clock the filter, the plots and the reports run on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Clock {
    /// Each message's `header.stamp`, as robot_localization uses them
    /// (messages without a header: their log time).
    #[default]
    Header,
    /// Each message's log time: every header stamp is read as it.
    LogTime,
}

/// Stamps further than this from the log times are said, seconds.
pub const DISAGREEMENT_S: f64 = 1.0;

/// What a topic's first message says of its clock, if it should be said:
/// its header stamp is zero, or more than [`DISAGREEMENT_S`] from its log time.
pub fn disagreement(message: &DecodedMessage, clock: Clock) -> Option<String> {
    let header = header_of(&message.value).ok()?;
    let stamp = header.stamp.to_secs();
    let log = message.log_time_secs();
    let remedy = match clock {
        Clock::Header => "the replay runs on header stamps, as robot_localization does; `clock = \"log_time\"` in the profile runs it on the log times",
        Clock::LogTime => "the replay runs on the log times (the profile's `clock`)",
    };
    if header.stamp.sec == 0 && header.stamp.nanosec == 0 {
        return Some(format!("{}: header stamps are zero (log time {log:.3} s); {remedy}", message.topic));
    }
    let gap = log - stamp;
    (gap.abs() > DISAGREEMENT_S).then(|| {
        let (amount, side) = if gap > 0.0 { (gap, "before") } else { (-gap, "after") };
        format!(
            "{}: header stamps are {amount:.1} s ({:.2} days) {side} the log times (re-recorded, or a clock not synced?); {remedy}",
            message.topic,
            amount / 86_400.0
        )
    })
}

/// How far a replay's stamps are from the recording's log times: the median
/// of `log time - header stamp` over the first [`StampOffset::SAMPLES`]
/// messages with a non-zero stamp (integer nanoseconds: the same on every
/// CPU). A viewer adds it to a stamp to put the stamp on the recording's
/// log-time axis (the timeline's), so the plots, the frames and the results
/// MCAP share one clock whichever the filter runs on; it is the recorder's
/// latency on a well-synced recording, and days on a re-recorded one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StampOffset {
    samples: Vec<i64>,
}

impl StampOffset {
    /// Messages sampled: enough for a median, few enough to copy with every
    /// engine snapshot.
    pub const SAMPLES: usize = 63;

    /// Takes `message` (as the replay reads it: restamped on the log-time
    /// clock) into the sample, while it is not full.
    pub fn observe(&mut self, message: &DecodedMessage) {
        if self.samples.len() >= Self::SAMPLES {
            return;
        }
        let Ok(header) = header_of(&message.value) else { return };
        let stamp = i128::from(header.stamp.sec) * 1_000_000_000 + i128::from(header.stamp.nanosec);
        if stamp != 0 {
            let gap = i128::from(message.log_time) - stamp;
            self.samples.push(gap.clamp(i64::MIN.into(), i64::MAX.into()) as i64);
        }
    }

    /// Log time minus stamp, seconds (0 before any stamped message).
    pub fn secs(&self) -> f64 {
        let mut sorted = self.samples.clone();
        sorted.sort_unstable();
        sorted.get(sorted.len() / 2).map_or(0.0, |&nanos| nanos as f64 * 1e-9)
    }
}

/// The message as a replay on `clock` reads it: restamped on the log-time
/// clock (when it has a header), as it is on the header clock.
pub fn on_clock(message: &DecodedMessage, clock: Clock) -> std::borrow::Cow<'_, DecodedMessage> {
    match clock {
        Clock::LogTime => restamped(message).map_or(std::borrow::Cow::Borrowed(message), std::borrow::Cow::Owned),
        Clock::Header => std::borrow::Cow::Borrowed(message),
    }
}

/// The message as the log-time clock reads it: its header stamp set to its
/// log time (`None`: it has no header, and its log time is its time already).
pub fn restamped(message: &DecodedMessage) -> Option<DecodedMessage> {
    header_of(&message.value).ok()?;
    let mut out = message.clone();
    let (sec, nanos) = ((message.log_time / 1_000_000_000) as i64, message.log_time % 1_000_000_000);
    let Value::Struct(fields) = &mut out.value else { return None };
    let (_, Value::Struct(header)) = fields.iter_mut().find(|(n, _)| n == "header")? else { return None };
    let (_, Value::Struct(stamp)) = header.iter_mut().find(|(n, _)| n == "stamp")? else { return None };
    for (name, v) in stamp.iter_mut() {
        match name.as_str() {
            // int32 in ROS 2, uint32 in ROS 1: the variant as decoded.
            "sec" | "secs" => *v = if matches!(v, Value::UInt(_)) { Value::UInt(sec as u64) } else { Value::Int(sec) },
            "nanosec" | "nsec" | "nsecs" => *v = Value::UInt(nanos),
            _ => {}
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, Imu, RosMessage, Time};

    fn imu_at(stamp: Time, log_time: u64) -> DecodedMessage {
        let imu = Imu { header: Header { stamp, frame_id: "imu".into() }, ..Default::default() };
        DecodedMessage {
            channel_id: 1,
            topic: "/imu".into(),
            schema_name: "sensor_msgs/msg/Imu".into(),
            log_time,
            publish_time: log_time,
            value: imu.to_value(),
        }
    }

    #[test]
    fn stamps_days_off_or_zero_are_said_and_the_log_time_clock_reads_the_log_time() {
        let log = 1_700_600_000_123_000_000u64;
        let six_days_before = Time::from_nanos(log - 518_400 * 1_000_000_000);
        let said = disagreement(&imu_at(six_days_before, log), Clock::Header).expect("said");
        assert!(said.starts_with("/imu: header stamps are 518400.0 s (6.00 days) before the log times"), "{said}");
        assert!(said.contains("`clock = \"log_time\"`"), "{said}");
        let zero = disagreement(&imu_at(Time::default(), log), Clock::Header).expect("said");
        assert!(zero.starts_with("/imu: header stamps are zero"), "{zero}");
        assert_eq!(disagreement(&imu_at(Time::from_nanos(log - 400_000_000), log), Clock::Header), None);

        let on_log_time = restamped(&imu_at(six_days_before, log)).expect("has a header");
        assert_eq!(Imu::from_value(&on_log_time.value).unwrap().header.stamp, Time::from_nanos(log));
        let float =
            DecodedMessage { value: Value::record([("data", Value::Float(1.0))]), ..imu_at(Time::default(), log) };
        assert!(restamped(&float).is_none(), "no header: nothing to restamp");
    }

    #[test]
    fn the_stamp_offset_is_the_median_gap_of_the_first_stamped_messages() {
        let log = 1_700_600_000_000_000_000u64;
        let mut offset = StampOffset::default();
        assert_eq!(offset.secs(), 0.0, "nothing seen");
        offset.observe(&imu_at(Time::default(), log));
        assert_eq!(offset.secs(), 0.0, "a zero stamp says nothing of the clock");
        // Six days early, with one message's stamp far off: the median holds.
        for k in 0..10u64 {
            let t = log + k * 10_000_000;
            offset.observe(&imu_at(Time::from_nanos(t - 518_400_000_000_000 - k), t));
        }
        offset.observe(&imu_at(Time::from_nanos(log), log + 5_000_000_000_000));
        assert!((offset.secs() - 518_400.0).abs() < 1e-6, "{}", offset.secs());
        for _ in 0..200 {
            offset.observe(&imu_at(Time::from_nanos(log), log));
        }
        assert!(offset.samples.len() == StampOffset::SAMPLES, "the sample stays bounded");
        assert_eq!(
            restamped(&imu_at(Time::default(), log)).map(|m| {
                let mut o = StampOffset::default();
                o.observe(&m);
                o.secs()
            }),
            Some(0.0),
            "on the log-time clock the offset is zero"
        );
    }
}
