//! What a viewer needs besides the replay: a topic's image at a log time,
//! decoded, and the overhead camera's pixel <-> pool-floor mapping used to
//! label ground truth by clicking.

use nalgebra::{Point2, Point3};

use super::channels::{ChannelDecoders, DecodedMessage};
use super::engine::decode_frame;
use super::error::PipelineError;
use super::setup::Setup;
use crate::camera::{pixel_to_plane, plane_to_pixel};
use crate::msgs::{CompressedImage, RgbFrame, RosMessage};
use crate::recording::{ByteSource, ChunkCache, MessageFilter, Recording};

/// An image message decoded to RGB.
#[derive(Clone, Debug)]
pub struct ViewerFrame {
    /// Log time of the message, nanoseconds.
    pub log_time: u64,
    /// Header stamp, seconds.
    pub stamp_secs: f64,
    /// The pixels.
    pub frame: RgbFrame,
}

/// How far back [`MessageLookup::frame`] looks for a frame when none follows `log_time`.
const LOOK_BACK_NANOS: u64 = 10_000_000_000;

/// A recording opened for a viewer's lookups by log time: what reads its
/// messages, and the chunk cache a viewer keeps between lookups (`None`:
/// none).
pub struct MessageLookup<'a> {
    /// The recording.
    pub recording: &'a Recording,
    /// Its bytes.
    pub source: &'a mut dyn ByteSource,
    /// Its channels' decoders.
    pub decoders: &'a mut ChannelDecoders,
    /// Chunks kept between lookups.
    pub cache: Option<&'a mut ChunkCache>,
}

impl MessageLookup<'_> {
    /// The frame a viewer shows at `log_time` on `topic`: the last image
    /// logged at or before it (the first one, before the topic starts).
    pub fn frame(&mut self, topic: &str, log_time: u64) -> Result<ViewerFrame, PipelineError> {
        let message = self.message(topic, log_time)?;
        let (header, frame) = decode_frame(&message)
            .map_err(|e| PipelineError::Profile(format!("{topic}: frame at {} ns: {e}", message.log_time)))?;
        Ok(ViewerFrame { log_time: message.log_time, stamp_secs: header.stamp.to_secs(), frame })
    }

    /// The compressed image (JPEG or PNG bytes, undecoded) [`frame`](Self::frame)
    /// would show: for timing decoders on a recording's own frames.
    pub fn compressed_image(&mut self, topic: &str, log_time: u64) -> Result<CompressedImage, PipelineError> {
        let message = self.message(topic, log_time)?;
        CompressedImage::from_value(&message.value).map_err(|e| {
            PipelineError::Profile(format!("{topic}: message at {} ns is not a CompressedImage: {e}", message.log_time))
        })
    }

    /// The last message at or before `log_time` on `topic` (the first one,
    /// before the topic starts), decoded.
    fn message(&mut self, topic: &str, log_time: u64) -> Result<DecodedMessage, PipelineError> {
        let recording = self.recording;
        let Some(channel) = recording.channel_by_topic(topic) else {
            return Err(PipelineError::Profile(format!("topic `{topic}` is not in the recording")));
        };
        let mut warnings = Vec::new();
        let topics = Some([topic.to_string()].into());
        // Windows growing backwards, so a camera at a few Hz costs one or two
        // chunks, not the whole look-back.
        let mut message = None;
        let mut window = LOOK_BACK_NANOS / 64;
        while message.is_none() {
            let before = MessageFilter {
                topics: topics.clone(),
                start_nanos: Some(log_time.saturating_sub(window)),
                end_nanos: Some(log_time.saturating_add(1)),
            };
            message = self
                .decoders
                .read_with(recording, self.source, before, self.cache.as_deref_mut(), &mut warnings)
                .last();
            if window >= LOOK_BACK_NANOS || log_time.saturating_sub(window) <= recording.start_nanos {
                break;
            }
            window *= 4;
        }
        if message.is_none() {
            let after = MessageFilter { topics, start_nanos: Some(log_time), end_nanos: None };
            message =
                self.decoders.read_with(recording, self.source, after, self.cache.as_deref_mut(), &mut warnings).next();
        }
        message.ok_or_else(|| {
            let why = warnings.first().map(|w| format!(": {w}")).unwrap_or_default();
            PipelineError::Profile(format!(
                "no readable image on `{topic}` ({}) near {log_time} ns{why}",
                channel.schema_name
            ))
        })
    }
}

impl Setup {
    /// Where the overhead frame's pixel (`u`, `v`, in a `width` x `height`
    /// frame; the calibration is scaled to it) meets the horizontal plane
    /// `z = plane_z` in the world frame, with refraction at the water surface
    /// when the profile asks for it. `None` without a calibration or when the
    /// ray misses the plane.
    pub fn floor_from_overhead_pixel(&self, u: f64, v: f64, width: u32, height: u32, plane_z: f64) -> Option<[f64; 2]> {
        let camera = self.overhead_camera.as_ref()?;
        let (sx, sy) = (camera.width as f64 / width as f64, camera.height as f64 / height as f64);
        // Pixel centres: (u + 0.5) scales, as the engine scales the patch centroid.
        let pixel = Point2::new((u + 0.5) * sx - 0.5, (v + 0.5) * sy - 0.5);
        let hit = pixel_to_plane(camera, &self.world_from_overhead, pixel, plane_z, self.interface.as_ref())?;
        Some([hit.x, hit.y])
    }

    /// The floor the overhead camera sees: where its image's corner pixels
    /// meet the labelling plane, `[x, y]` in image order (top left, top
    /// right, bottom right, bottom left), the corners whose rays miss it left
    /// out; empty without a calibration.
    pub fn overhead_footprint(&self) -> Vec<[f64; 2]> {
        let Some(camera) = &self.overhead_camera else { return Vec::new() };
        let (w, h) = (camera.width, camera.height);
        let (right, bottom) = (f64::from(w - 1), f64::from(h - 1));
        [(0.0, 0.0), (right, 0.0), (right, bottom), (0.0, bottom)]
            .into_iter()
            .filter_map(|(u, v)| self.floor_from_overhead_pixel(u, v, w, h, self.label_plane_z()))
            .collect()
    }

    /// The inverse of [`floor_from_overhead_pixel`](Self::floor_from_overhead_pixel):
    /// where the world point (`x`, `y`, `z`) appears in a `width` x `height`
    /// overhead frame.
    pub fn overhead_pixel_from_floor(&self, x: f64, y: f64, z: f64, width: u32, height: u32) -> Option<[f64; 2]> {
        let camera = self.overhead_camera.as_ref()?;
        let pixel = plane_to_pixel(camera, &self.world_from_overhead, Point3::new(x, y, z), self.interface.as_ref())?;
        let (sx, sy) = (width as f64 / camera.width as f64, height as f64 / camera.height as f64);
        Some([(pixel.x + 0.5) * sx - 0.5, (pixel.y + 0.5) * sy - 0.5])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::profile::Profile;
    use crate::recording::MemorySource;

    #[test]
    fn overhead_pixel_and_floor_point_invert_each_other_with_and_without_refraction() {
        let bytes = std::fs::read(rovmap_test_support::fixture("demo.mcap")).expect("demo");
        let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
        for refraction in [false, true] {
            let mut profile = Profile::default();
            profile.overhead_camera.refraction = refraction;
            let floor = profile.mapping.floor_z_m;
            let setup = &Setup::read(&recording, &mut MemorySource(&bytes), profile).expect("set-up");
            for (x, y) in [(0.0, 0.0), (1.2, -0.7), (-1.3, 0.8)] {
                let [u, v] = setup.overhead_pixel_from_floor(x, y, floor, 960, 540).expect("in view");
                let [bx, by] = setup.floor_from_overhead_pixel(u, v, 960, 540, floor).expect("hits the floor");
                assert!(
                    (bx - x).abs() < 1e-9 && (by - y).abs() < 1e-9,
                    "refraction {refraction}: ({x}, {y}) -> ({u}, {v}) -> ({bx}, {by})"
                );
            }
        }
    }

    #[test]
    fn the_footprint_is_the_image_corners_on_the_labelling_plane() {
        let bytes = std::fs::read(rovmap_test_support::fixture("demo.mcap")).expect("demo");
        let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
        let setup = Setup::read(&recording, &mut MemorySource(&bytes), super::super::profile::Profile::default())
            .expect("set up");
        let camera = setup.overhead_camera.clone().expect("a calibration");
        let corners = setup.overhead_footprint();
        assert_eq!(corners.len(), 4);
        let (w, h) = (camera.width, camera.height);
        let back = setup.overhead_pixel_from_floor(corners[2][0], corners[2][1], setup.label_plane_z(), w, h);
        let [u, v] = back.expect("the corner projects back");
        assert!((u - f64::from(w - 1)).abs() < 1e-6 && (v - f64::from(h - 1)).abs() < 1e-6, "{u} {v}");
        // A convex quadrilateral around the image centre's floor point, in image order.
        let centre =
            setup.floor_from_overhead_pixel(f64::from(w) / 2.0, f64::from(h) / 2.0, w, h, setup.label_plane_z());
        let [cx, cy] = centre.expect("the centre's floor point");
        let sides: Vec<f64> = (0..4)
            .map(|i| {
                let ([ax, ay], [bx, by]) = (corners[i], corners[(i + 1) % 4]);
                (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            })
            .collect();
        assert!(sides.iter().all(|s| *s > 0.0) || sides.iter().all(|s| *s < 0.0), "{corners:?} around ({cx}, {cy})");
    }

    #[test]
    fn frame_at_returns_the_last_frame_at_or_before_the_time() {
        let bytes = std::fs::read(rovmap_test_support::fixture("demo.mcap")).expect("demo");
        let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
        let topic = "/overhead/image_raw/compressed";
        let at = recording.start_nanos + 5_050_000_000;
        let (decoders, source) = (&mut ChannelDecoders::new(&recording), &mut MemorySource(&bytes));
        let mut lookup = MessageLookup { recording: &recording, source, decoders, cache: None };
        let frame = lookup.frame(topic, at).expect("frame");
        // 10 Hz: the frame logged at 5.0 s.
        assert!(frame.log_time <= at && at - frame.log_time < 100_000_000, "{} vs {at}", frame.log_time);
        assert_eq!(frame.frame.data.len(), (frame.frame.width * frame.frame.height * 3) as usize);
        let first = lookup.frame(topic, 0).expect("before the start");
        assert!(first.log_time >= recording.start_nanos);
        assert!(lookup.frame("/nope", at).unwrap_err().to_string().contains("/nope"));
    }
}
