//! Message bytes per topic of a recording: `topic_sizes REC.mcap`.

use std::collections::BTreeMap;

use rovmap_core::recording::{MemorySource, MessageFilter, Recording};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: topic_sizes REC.mcap")?;
    let bytes = std::fs::read(&path)?;
    let mut source = MemorySource(&bytes[..]);
    let recording = Recording::open(&mut source, &mut |_, _| {})?;
    let mut sizes: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for m in recording.messages(&mut source, MessageFilter::default()) {
        let m = m?;
        let topic = recording.channels.get(&m.channel_id).map_or("?".to_string(), |c| c.topic.clone());
        let e = sizes.entry(topic).or_default();
        e.0 += 1;
        e.1 += m.data.len() as u64;
    }
    println!("{path}: {:.2} MB", bytes.len() as f64 / 1e6);
    for (topic, (n, b)) in sizes {
        println!("{topic:40} {n:6} msgs {:9.2} MB  {:7.1} KB/msg", b as f64 / 1e6, b as f64 / n as f64 / 1e3);
    }
    Ok(())
}
