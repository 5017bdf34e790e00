//! JPEG frames decode to libjpeg-turbo's pixels (what OpenCV, cv_bridge and
//! PIL give the user's own ROS tools): every 10th frame of both cameras of
//! the demo recording, full size, from the simulator's encoder (not
//! libjpeg's), against the SHA-256 of OpenCV's decode
//! (tools/jpeg_reference.py). The per-kind files (4:2:0, 4:2:2, 4:4:4,
//! progressive, restart markers, grayscale) are checked sample by sample in
//! `crates/core/recording/src/jpeg`.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)] // reads fixtures, times itself (crates/core/clippy.toml)

use rovmap_core::msgs::{CompressedImage, RosMessage};
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::{MemorySource, MessageFilter, Recording};
use sha2::{Digest, Sha256};

#[derive(serde::Deserialize)]
struct Reference {
    opencv_version: String,
    frames: Vec<Frame>,
}

#[derive(serde::Deserialize)]
struct Frame {
    topic: String,
    log_time: u64,
    width: u32,
    height: u32,
    sha256: String,
}

#[test]
fn demo_frames_decode_to_opencvs_pixels() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let reference: Reference =
        serde_json::from_str(&std::fs::read_to_string(root.join("fixtures/jpeg/demo_frames.json")).expect("digests"))
            .expect("parses");
    let bytes = std::fs::read(root.join("fixtures/demo.mcap")).expect("demo");
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let mut decoders = ChannelDecoders::new(&recording);
    let topics: Vec<String> = reference.frames.iter().map(|f| f.topic.clone()).collect();
    let mut warnings = Vec::new();
    let mut checked = 0;
    let wanted: std::collections::HashMap<(String, u64), &Frame> =
        reference.frames.iter().map(|f| ((f.topic.clone(), f.log_time), f)).collect();
    for m in decoders.read(&recording, &mut MemorySource(&bytes), MessageFilter::topics(topics), &mut warnings) {
        let Some(frame) = wanted.get(&(m.topic.to_string(), m.log_time)) else { continue };
        let image = CompressedImage::from_value(&m.value).expect("a CompressedImage").to_rgb().expect("decodes");
        assert_eq!((image.width, image.height), (frame.width, frame.height));
        let digest: String = Sha256::digest(&image.data).iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            digest, frame.sha256,
            "{} at {}: pixels differ from OpenCV {}'s",
            frame.topic, frame.log_time, reference.opencv_version
        );
        checked += 1;
    }
    assert_eq!(checked, reference.frames.len(), "every reference frame was found");
    assert!(warnings.is_empty(), "{warnings:?}");
    println!("{checked} demo frames equal OpenCV {}'s decode", reference.opencv_version);
}
