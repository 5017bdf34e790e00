//! Writes the JPEG frame of a topic nearest a time (s from the start) to a
//! file: `dump_frame REC.mcap TOPIC TIME_S OUT.jpg`.

use rovmap_core::msgs::{CompressedImage, RosMessage};
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::{MemorySource, MessageFilter, Recording};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 5 {
        return Err("usage: dump_frame REC.mcap TOPIC TIME_S OUT.jpg".into());
    }
    let bytes = std::fs::read(&args[1])?;
    let time_s: f64 = args[3].parse()?;
    let mut source = MemorySource(&bytes[..]);
    let recording = Recording::open(&mut source, &mut |_, _| {})?;
    let mut decoders = ChannelDecoders::new(&recording);
    let mut warnings = Vec::new();
    let start = recording.start_nanos;
    let best = decoders
        .read(&recording, &mut source, MessageFilter::topics([args[2].as_str()]), &mut warnings)
        .min_by_key(|m| ((m.log_time.saturating_sub(start)) as f64 * 1e-9 - time_s).abs().to_bits())
        .ok_or("no such topic")?;
    let image = CompressedImage::from_value(&best.value)?;
    std::fs::write(&args[4], &image.data)?;
    eprintln!("{}: frame at {:.3} s, {} bytes", args[4], (best.log_time - start) as f64 * 1e-9, image.data.len());
    Ok(())
}
