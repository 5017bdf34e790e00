//! Tracker tests on synthetic scenes built in memory.

use std::collections::{BTreeMap, BTreeSet};

use super::metrics::{evaluate_identities, FrameTruth, TrackBox, TruthBox};
use super::*;
use rovmap_test_support::SplitMix64;

/// A ground-truth object moving at constant velocity while it exists.
#[derive(Clone, Copy, Debug)]
struct Mover {
    id: u64,
    /// Top-left corner at frame 0, px.
    origin: [f64; 2],
    velocity_px_per_frame: [f64; 2],
    size: [f64; 2],
    /// Present in frames `first..=last`.
    first: usize,
    last: usize,
}

impl Mover {
    fn bbox(&self, frame: usize) -> Option<[f64; 4]> {
        (self.first..=self.last).contains(&frame).then(|| {
            let t = frame as f64;
            let x = self.origin[0] + self.velocity_px_per_frame[0] * t;
            let y = self.origin[1] + self.velocity_px_per_frame[1] * t;
            [x, y, x + self.size[0], y + self.size[1]]
        })
    }
}

/// One frame of a synthetic scene.
#[derive(Clone, Debug, Default)]
struct SceneFrame {
    truth: Vec<TruthBox>,
    observations: Vec<BoxObservation>,
    /// The object behind each observation; `None` for a false positive.
    source: Vec<Option<u64>>,
}

/// How detections are made from the movers.
#[derive(Clone, Copy)]
struct Detector {
    /// Standard deviation of each corner coordinate, px.
    noise_px: f64,
    /// Probability that a present object is not detected in a frame.
    miss_probability: f64,
    /// Probability of one spurious box per frame.
    false_positive_probability: f64,
}

fn render(movers: &[Mover], frames: usize, detector: Detector, rng: &mut SplitMix64) -> Vec<SceneFrame> {
    (0..frames)
        .map(|f| {
            let mut frame = SceneFrame::default();
            let mut detections = Vec::new();
            for mover in movers {
                let Some(bbox) = mover.bbox(f) else { continue };
                frame.truth.push(TruthBox { object_id: mover.id, bbox });
                if rng.unit() < detector.miss_probability {
                    continue;
                }
                let noisy = bbox.map(|c| c + detector.noise_px * rng.normal());
                detections.push((noisy, Some(mover.id)));
            }
            if rng.unit() < detector.false_positive_probability {
                let (x, y) = (rng.range(0.0, 1200.0), rng.range(0.0, 700.0));
                let (w, h) = (rng.range(20.0, 80.0), rng.range(20.0, 80.0));
                detections.push(([x, y, x + w, y + h], None));
            }
            // Shuffle, so that observation order says nothing about identity.
            for k in (1..detections.len()).rev() {
                detections.swap(k, rng.below(k + 1));
            }
            for (bbox, source) in detections {
                frame.observations.push(BoxObservation { bbox, score: 0.9, class_id: 0 });
                frame.source.push(source);
            }
            frame
        })
        .collect()
}

/// 5-10 movers with random positions, sizes and velocities, present for the
/// whole sequence.
fn random_movers(rng: &mut SplitMix64, frames: usize) -> Vec<Mover> {
    random_movers_in(rng, frames, [1100.0, 600.0])
}

/// [`random_movers`] starting in `[100, far[0]] x [100, far[1]]`.
fn random_movers_in(rng: &mut SplitMix64, frames: usize, far: [f64; 2]) -> Vec<Mover> {
    let count = 5 + rng.below(6);
    (0..count)
        .map(|k| Mover {
            id: 100 + k as u64,
            origin: [rng.range(100.0, far[0]), rng.range(100.0, far[1])],
            velocity_px_per_frame: [rng.range(-4.0, 4.0), rng.range(-4.0, 4.0)],
            size: [rng.range(30.0, 90.0), rng.range(30.0, 90.0)],
            first: 0,
            last: frames - 1,
        })
        .collect()
}

fn run(tracker: &mut Tracker, scene: &[SceneFrame]) -> Vec<Vec<TrackUpdate>> {
    scene.iter().map(|frame| tracker.update(&frame.observations)).collect()
}

/// Object ids behind the observations matched to each track id.
fn sources_per_track(scene: &[SceneFrame], outputs: &[Vec<TrackUpdate>]) -> BTreeMap<u64, BTreeSet<Option<u64>>> {
    let mut sources: BTreeMap<u64, BTreeSet<Option<u64>>> = BTreeMap::new();
    for (frame, updates) in scene.iter().zip(outputs) {
        for update in updates {
            if let Some(k) = update.observation {
                sources.entry(update.track_id).or_default().insert(frame.source[k]);
            }
        }
    }
    sources
}

/// CLEAR MOT evaluation of the confirmed tracks.
fn evaluate(scene: &[SceneFrame], outputs: &[Vec<TrackUpdate>]) -> metrics::IdentityReport {
    let frames: Vec<FrameTruth> = scene
        .iter()
        .zip(outputs)
        .map(|(frame, updates)| FrameTruth {
            ground_truth: frame.truth.clone(),
            tracks: updates
                .iter()
                .filter(|u| u.confirmed)
                .map(|u| TrackBox { track_id: u.track_id, bbox: u.bbox })
                .collect(),
        })
        .collect();
    evaluate_identities(&frames)
}

fn exact() -> Detector {
    Detector { noise_px: 0.0, miss_probability: 0.0, false_positive_probability: 0.0 }
}

/// (a) Two boxes whose paths cross keep their ids, with exact and noisy
/// detections, and when the far one is hidden while they overlap.
#[test]
fn crossing_boxes_keep_ids() {
    let movers = [
        Mover {
            id: 1,
            origin: [100.0, 100.0],
            velocity_px_per_frame: [4.0, 0.5],
            size: [40.0, 40.0],
            first: 0,
            last: 79,
        },
        Mover {
            id: 2,
            origin: [400.0, 130.0],
            velocity_px_per_frame: [-4.0, -0.3],
            size: [44.0, 38.0],
            first: 0,
            last: 79,
        },
    ];
    // They overlap fully around frame 37.
    let noisy = Detector { noise_px: 1.0, ..exact() };
    for (name, detector, hide_far_one) in
        [("exact", exact(), false), ("noisy", noisy, false), ("occluded", noisy, true)]
    {
        let mut rng = SplitMix64(11);
        let mut scene = render(&movers, 80, detector, &mut rng);
        if hide_far_one {
            // Object 2 is behind object 1 for max_age (5) frames, 35..=39.
            for frame in &mut scene[35..=39] {
                let keep: Vec<bool> = frame.source.iter().map(|&s| s != Some(2)).collect();
                let mut k = 0;
                frame.observations.retain(|_| {
                    k += 1;
                    keep[k - 1]
                });
                frame.source.retain(|&s| s != Some(2));
            }
        }
        let outputs = run(&mut Tracker::new(TrackerConfig::default()), &scene);
        let sources = sources_per_track(&scene, &outputs);
        // Two tracks, each fed by one object only (which id goes to which
        // object depends on the shuffled order of the first frame).
        let fed: Vec<&BTreeSet<Option<u64>>> = sources.values().collect();
        assert_eq!(sources.len(), 2, "{name}: tracks {sources:?}");
        assert_eq!(fed[0].len(), 1, "{name}: {sources:?}");
        assert_eq!(fed[1].len(), 1, "{name}: {sources:?}");
        assert_ne!(fed[0], fed[1], "{name}: {sources:?}");
        let report = evaluate(&scene, &outputs);
        assert_eq!(report.identity_switches, 0, "{name}");
    }
}

fn single_mover_with_gap(gap_start: usize, gap_frames: usize) -> Vec<SceneFrame> {
    let mover = Mover {
        id: 1,
        origin: [100.0, 200.0],
        velocity_px_per_frame: [3.0, -1.0],
        size: [40.0, 50.0],
        first: 0,
        last: 39,
    };
    let mut rng = SplitMix64(3);
    let mut scene = render(&[mover], 40, exact(), &mut rng);
    for frame in &mut scene[gap_start..gap_start + gap_frames] {
        frame.observations.clear();
        frame.source.clear();
    }
    scene
}

/// (b) A box missing for up to `max_age` frames that comes back on its
/// predicted path keeps its id (coasting meanwhile); one frame longer and it
/// gets a new id.
#[test]
fn gap_up_to_max_age_keeps_id() {
    let config = TrackerConfig::default();
    let max_age = config.max_age as usize;
    for gap in [1, max_age - 1, max_age, max_age + 1, max_age + 4] {
        let scene = single_mover_with_gap(15, gap);
        let outputs = run(&mut Tracker::new(config), &scene);
        // Coasting during the gap, reported with increasing age.
        for (k, updates) in outputs[15..15 + gap].iter().enumerate() {
            if k < max_age {
                assert_eq!(updates.len(), 1, "gap {gap}, frame {k}");
                assert_eq!(updates[0].observation, None);
                assert_eq!(updates[0].time_since_update as usize, k + 1);
                assert!(updates[0].confirmed);
            } else {
                assert!(updates.is_empty(), "gap {gap}: track dropped after max_age");
            }
        }
        let after: BTreeSet<u64> = outputs[15 + gap..].iter().flatten().map(|u| u.track_id).collect();
        if gap <= max_age {
            assert_eq!(after, BTreeSet::from([1]), "gap {gap}");
            let back = &outputs[15 + gap][0];
            assert_eq!((back.observation, back.time_since_update, back.hits), (Some(0), 0, 16));
        } else {
            assert_eq!(after, BTreeSet::from([2]), "gap {gap}");
        }
    }
}

/// (d) A track is confirmed exactly when it has `min_hits` hits: never
/// earlier, and it stays confirmed while coasting.
#[test]
fn confirmation_needs_min_hits() {
    for min_hits in [0, 1, 2, 3, 5] {
        let mut rng = SplitMix64(40 + u64::from(min_hits));
        let movers = random_movers(&mut rng, 60);
        let detector = Detector { noise_px: 1.0, miss_probability: 0.15, false_positive_probability: 0.5 };
        let scene = render(&movers, 60, detector, &mut rng);
        let config = TrackerConfig { min_hits, ..TrackerConfig::default() };
        let outputs = run(&mut Tracker::new(config), &scene);
        let mut coasting_confirmed = 0;
        for updates in &outputs {
            for u in updates {
                assert_eq!(u.confirmed, u.hits >= min_hits, "min_hits {min_hits}: {u:?}");
                coasting_confirmed += usize::from(u.confirmed && u.observation.is_none());
            }
        }
        assert!(coasting_confirmed > 0, "the scene has confirmed tracks coasting");
        if min_hits >= 2 {
            let early = min_hits as usize - 1;
            assert!(outputs[..early].iter().flatten().all(|u| !u.confirmed));
        }
        assert!(outputs[0].iter().all(|u| u.hits == 1 && u.confirmed == (min_hits <= 1)));
    }
}

/// (e) Ids start at 1, new ones are consecutive, and an id that has ended
/// never comes back, on scenes where objects come and go.
#[test]
fn ids_are_never_reused() {
    let mut rng = SplitMix64(99);
    let frames = 150;
    let movers: Vec<Mover> = (0..30)
        .map(|k| {
            let first = rng.below(120);
            Mover {
                id: k,
                origin: [rng.range(100.0, 1100.0), rng.range(100.0, 600.0)],
                velocity_px_per_frame: [rng.range(-3.0, 3.0), rng.range(-3.0, 3.0)],
                size: [rng.range(30.0, 70.0), rng.range(30.0, 70.0)],
                first,
                last: (first + 5 + rng.below(40)).min(frames - 1),
            }
        })
        .collect();
    let detector = Detector { noise_px: 1.5, miss_probability: 0.2, false_positive_probability: 0.6 };
    let scene = render(&movers, frames, detector, &mut rng);
    let mut tracker = Tracker::new(TrackerConfig::default());
    let mut seen: BTreeSet<u64> = BTreeSet::new();
    let mut ended: BTreeSet<u64> = BTreeSet::new();
    let mut previous: BTreeSet<u64> = BTreeSet::new();
    for frame in &scene {
        let updates = tracker.update(&frame.observations);
        let ids: Vec<u64> = updates.iter().map(|u| u.track_id).collect();
        assert!(ids.windows(2).all(|w| w[0] < w[1]), "ascending ids {ids:?}");
        let current: BTreeSet<u64> = ids.iter().copied().collect();
        for &id in &current {
            assert!(!ended.contains(&id), "id {id} reused");
            if seen.insert(id) {
                assert_eq!(id, seen.len() as u64, "new ids are consecutive from 1");
            }
        }
        ended.extend(previous.difference(&current));
        previous = current;
    }
    assert_eq!(tracker.next_track_id(), seen.len() as u64 + 1);
    assert!(ended.len() > 30, "the scene ends many tracks ({})", ended.len());
}

/// (g) Random scenes of 5-10 boxes with noise, missed detections and false
/// positives: no identity switches and MOTA >= 0.9 on every scene.
#[test]
fn random_scenes_track_cleanly() {
    let detector = Detector { noise_px: 1.0, miss_probability: 0.05, false_positive_probability: 0.3 };
    let mut switches = 0;
    let mut worst_mota = f64::INFINITY;
    // Frames x pairs of objects whose boxes overlap: the scenes do cross.
    let mut overlapping_pair_frames = 0;
    for seed in 0..25 {
        let mut rng = SplitMix64(1000 + seed);
        // Every other scene crowded into a quarter of the area: more crossings.
        let far = if seed % 2 == 0 { [1100.0, 600.0] } else { [500.0, 350.0] };
        let movers = random_movers_in(&mut rng, 120, far);
        let scene = render(&movers, 120, detector, &mut rng);
        let outputs = run(&mut Tracker::new(TrackerConfig::default()), &scene);
        let report = evaluate(&scene, &outputs);
        switches += report.identity_switches;
        worst_mota = worst_mota.min(report.mota);
        overlapping_pair_frames += scene
            .iter()
            .map(|frame| {
                let boxes = &frame.truth;
                (0..boxes.len())
                    .flat_map(|a| (a + 1..boxes.len()).map(move |b| (a, b)))
                    .filter(|&(a, b)| iou(&boxes[a].bbox, &boxes[b].bbox) > 0.0)
                    .count()
            })
            .sum::<usize>();
        assert!(report.mota >= 0.9, "seed {seed}: {report:?}");
        // Each object is followed by a single track.
        for object in &report.objects {
            assert_eq!(object.track_ids.len(), 1, "seed {seed}: {object:?}");
        }
    }
    assert!(overlapping_pair_frames > 1000, "{overlapping_pair_frames} overlapping pair-frames");
    assert_eq!(switches, 0, "identity switches over 25 scenes (worst MOTA {worst_mota})");
}

/// (h) Same input, same output; a clone (or a serde round trip) taken
/// mid-sequence resumes exactly like the original.
#[test]
fn deterministic_and_clone_resumes_identically() {
    let mut rng = SplitMix64(5);
    let movers = random_movers(&mut rng, 100);
    let detector = Detector { noise_px: 2.0, miss_probability: 0.1, false_positive_probability: 0.5 };
    let scene = render(&movers, 100, detector, &mut rng);

    let mut first = Tracker::new(TrackerConfig::default());
    let reference = run(&mut first, &scene);
    assert_eq!(run(&mut Tracker::new(TrackerConfig::default()), &scene), reference);

    let mut original = Tracker::new(TrackerConfig::default());
    let head = run(&mut original, &scene[..47]);
    assert_eq!(head, reference[..47]);
    let mut clone = original.clone();
    let json = serde_json::to_string(&original).expect("tracker serialises");
    let mut restored: Tracker = serde_json::from_str(&json).expect("tracker deserialises");
    assert_eq!(restored, original);
    let tail = run(&mut original, &scene[47..]);
    assert_eq!(tail, reference[47..]);
    assert_eq!(run(&mut clone, &scene[47..]), tail);
    assert_eq!(run(&mut restored, &scene[47..]), tail);
    assert_eq!(clone, original);
}

#[test]
fn empty_frames_coast_and_age_out() {
    let config = TrackerConfig::default();
    let mut tracker = Tracker::new(config);
    assert!(tracker.update(&[]).is_empty());
    let observation = BoxObservation { bbox: [10.0, 10.0, 30.0, 40.0], score: 0.8, class_id: 2 };
    let updates = tracker.update(&[observation]);
    assert_eq!(updates.len(), 1);
    assert_eq!(updates[0].track_id, 1);
    assert_eq!(updates[0].observation, Some(0));
    assert_eq!(updates[0].bbox, observation.bbox);
    for age in 1..=config.max_age {
        let updates = tracker.update(&[]);
        assert_eq!(updates.len(), 1);
        assert_eq!(updates[0].time_since_update, age);
        // Zero velocity: the prediction stays put.
        assert!(iou(&updates[0].bbox, &observation.bbox) > 0.999);
    }
    assert!(tracker.update(&[]).is_empty());
    assert_eq!(tracker.frames(), u64::from(config.max_age) + 3);
}

#[test]
fn invalid_boxes_are_ignored() {
    let mut tracker = Tracker::new(TrackerConfig::default());
    let good = BoxObservation { bbox: [0.0, 0.0, 10.0, 10.0], score: 1.0, class_id: 0 };
    let bad = [
        BoxObservation { bbox: [5.0, 5.0, 5.0, 9.0], ..good },
        BoxObservation { bbox: [5.0, 5.0, 4.0, 9.0], ..good },
        BoxObservation { bbox: [f64::NAN, 0.0, 10.0, 10.0], ..good },
        BoxObservation { bbox: [0.0, 0.0, f64::INFINITY, 10.0], ..good },
    ];
    let mut observations = bad.to_vec();
    observations.push(good);
    let updates = tracker.update(&observations);
    assert_eq!(updates.len(), 1);
    assert_eq!(updates[0].observation, Some(4));
    let updates = tracker.update(&observations);
    assert_eq!((updates.len(), updates[0].hits, updates[0].observation), (1, 2, Some(4)));
}

#[test]
fn class_vote_majority_then_score() {
    let mut tracker = Tracker::new(TrackerConfig::default());
    let at = |class_id, score| BoxObservation { bbox: [0.0, 0.0, 20.0, 20.0], score, class_id };
    let classes: Vec<usize> = [at(3, 0.5), at(1, 0.9), at(3, 0.6), at(1, 0.1), at(1, 0.3)]
        .iter()
        .map(|o| tracker.update(std::slice::from_ref(o))[0].class_id)
        .collect();
    // 3; tie 1:1, score 0.9 > 0.5 -> 1; 3 leads 2:1; tie 2:2, score 1.1 > 1.0
    // -> 3; 1 leads 3:2.
    assert_eq!(classes, vec![3, 1, 3, 3, 1]);
}

#[test]
fn class_aware_tracks_split_by_class() {
    let bbox = [0.0, 0.0, 20.0, 20.0];
    let observations =
        [BoxObservation { bbox, score: 0.9, class_id: 0 }, BoxObservation { bbox, score: 0.9, class_id: 1 }];
    let config = TrackerConfig { class_aware: true, ..TrackerConfig::default() };
    let mut aware = Tracker::new(config);
    aware.update(&observations[..1]);
    let updates = aware.update(&observations[1..]);
    // The class-1 box does not match the class-0 track.
    assert_eq!(
        updates.iter().map(|u| (u.track_id, u.class_id, u.observation)).collect::<Vec<_>>(),
        vec![(1, 0, None), (2, 1, Some(0))]
    );
    let mut agnostic = Tracker::new(TrackerConfig::default());
    agnostic.update(&observations[..1]);
    let updates = agnostic.update(&observations[1..]);
    assert_eq!(updates.len(), 1);
    assert_eq!((updates[0].track_id, updates[0].hits), (1, 2));
}

#[test]
fn iou_values() {
    let a = [0.0, 0.0, 10.0, 10.0];
    assert_eq!(iou(&a, &a), 1.0);
    assert_eq!(iou(&a, &[10.0, 0.0, 20.0, 10.0]), 0.0, "touching edges");
    assert!((iou(&a, &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-15);
    assert_eq!(iou(&a, &[5.0, 5.0, 5.0, 5.0]), 0.0, "empty box");
    assert_eq!(iou(&a, &[f64::NAN, 0.0, 10.0, 10.0]), 0.0);
}

/// A camera panning 60 px a frame moves a 40 px box by more than its width:
/// SORT alone starts a new track every frame; told the camera's shift, one
/// track follows it.
#[test]
fn camera_motion_compensation_keeps_a_fast_sweeping_box() {
    let boxes: Vec<[f64; 4]> = (0..8)
        .map(|k| {
            let x = 20.0 + 60.0 * k as f64;
            [x, 100.0, x + 40.0, 140.0]
        })
        .collect();
    let observe = |b: &[f64; 4]| vec![BoxObservation { bbox: *b, score: 0.9, class_id: 0 }];
    let mut plain = Tracker::new(TrackerConfig::default());
    let plain_ids: BTreeSet<u64> = boxes
        .iter()
        .flat_map(|b| plain.update(&observe(b)))
        .filter(|t| t.observation.is_some())
        .map(|t| t.track_id)
        .collect();
    assert_eq!(plain_ids.len(), boxes.len(), "without compensation every frame starts a track");
    let mut compensated = Tracker::new(TrackerConfig::default());
    let mut ids = BTreeSet::new();
    for (k, b) in boxes.iter().enumerate() {
        if k > 0 {
            compensated.compensate(|_, _| Some([60.0, 0.0]));
        }
        ids.extend(compensated.update(&observe(b)).into_iter().filter(|t| t.observation.is_some()).map(|t| t.track_id));
    }
    assert_eq!(ids.len(), 1, "{ids:?}");
    // A shift the caller does not know (None) or cannot compute (NaN) leaves
    // the track where it was.
    let mut t = Tracker::new(TrackerConfig::default());
    let first = t.update(&observe(&boxes[0]))[0].track_id;
    t.compensate(|_, _| Some([f64::NAN, 0.0]));
    t.compensate(|_, _| None);
    assert_eq!(t.update(&observe(&boxes[0]))[0].track_id, first);
}
