//! The decode bombs among the fuzzer's seeds, alone in this test binary so
//! that the allocation guard counts nothing but them.

use rovmap_fuzz::guard;
use rovmap_fuzz::observe;
use rovmap_fuzz::seeds::{bombs, BOMB_ELEMENTS};

/// Each decode bomb among the seeds opens, is refused by name (the decode
/// limit, the image pixel limit, the skipped metadata record), and costs a
/// small multiple of the bytes it really holds, not what it claims: the
/// struct bomb inflates to 30 MB (its message is read whole, and copied
/// once) but claims 960 MB decoded; the images claim 432 MB each in 67 bytes.
#[test]
fn every_bomb_is_refused_by_name_within_bounded_memory() {
    let expected = [
        ("bomb-empty-structs-zstd", "decoding would take at least", 3 * BOMB_ELEMENTS as usize),
        ("bomb-images", "pixels", 16 << 20),
        ("bomb-metadata-name", "skipped", 16 << 20),
    ];
    let bombs = bombs();
    assert_eq!(bombs.len(), expected.len());
    for (seed, (name, refusal, bound)) in bombs.iter().zip(expected) {
        assert_eq!(seed.name, name);
        let base = guard::arm();
        let seen = observe(&seed.data);
        let usage = guard::disarm(base);
        eprintln!("{name}: peak {} MiB, {:?}", usage.peak >> 20, seen.problems);
        assert!(seen.opened, "{name}: {seen:?}");
        assert!(seen.problems.iter().any(|p| p.contains(refusal)), "{name}: no `{refusal}` in {:?}", seen.problems);
        assert!(usage.peak < bound, "{name}: peak {} MiB, over {} MiB", usage.peak >> 20, bound >> 20);
    }
}
