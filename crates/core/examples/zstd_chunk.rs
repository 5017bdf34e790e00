//! ruzstd on one zstd frame, two ways: the streaming reader the chunk reader
//! uses, and `FrameDecoder::decode_all` into a buffer sized beforehand.
//!   cargo run --release -p rovmap-core --example zstd_chunk -- FRAME.zst UNCOMPRESSED_BYTES
use std::io::Read;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let compressed = std::fs::read(&args[1]).expect("frame");
    let size: usize = args[2].parse().expect("size");
    let median = |f: &mut dyn FnMut()| {
        let mut ms: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        ms[3]
    };
    let streaming = median(&mut || {
        let mut out = Vec::with_capacity(size);
        ruzstd::decoding::StreamingDecoder::new(&compressed[..]).unwrap().read_to_end(&mut out).unwrap();
        assert_eq!(out.len(), size);
    });
    let all = median(&mut || {
        let mut out = vec![0u8; size];
        let n = ruzstd::decoding::FrameDecoder::new().decode_all(&compressed, &mut out).unwrap();
        assert_eq!(n, size);
    });
    let mbps = |ms: f64| size as f64 / ms / 1e3;
    println!(
        "streaming {streaming:.1} ms ({:.0} MB/s); decode_all {all:.1} ms ({:.0} MB/s)",
        mbps(streaming),
        mbps(all)
    );
}
