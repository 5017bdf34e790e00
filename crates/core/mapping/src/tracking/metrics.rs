//! CLEAR MOT identity evaluation of tracker output against ground truth.
//!
//! After Bernardin and Stiefelhagen, "Evaluating Multiple Object Tracking
//! Performance: The CLEAR MOT Metrics" (EURASIP JIVP 2008), with IoU as the
//! similarity. Per frame, in order:
//!
//! 1. **Keep correspondences.** Every (object, track) pair matched in the
//!    previous frame is kept if both are present again and their IoU is still
//!    at least the threshold (0.5), even when another pairing would now
//!    overlap more. This is what stops a momentary better overlap from
//!    counting as an identity switch.
//! 2. **Match the rest** optimally: the remaining objects and tracks are
//!    assigned on `1 - IoU`, pairs with IoU below the threshold forbidden
//!    (most matches, then least total; [`crate::assignment`]).
//! 3. **Count.** Each matched object whose track differs from the last track
//!    it was matched to (in any earlier frame, not only the previous one) is
//!    an *identity switch*. Unmatched objects are *misses*, unmatched tracks
//!    *false positives*. An object that was matched before, then missed while
//!    present, and is matched again counts one *fragmentation* (frames where
//!    it is absent from the ground truth do not interrupt it), as in
//!    py-motmetrics.
//!
//! `MOTA = 1 - (misses + false positives + identity switches) / ground-truth
//! boxes`. The caller passes only the tracks it would show (for
//! [`super::Tracker`], typically the confirmed ones).
//!
//! Ids need not be contiguous or sorted. Boxes follow [`super`]'s convention.
//! Within one frame each object id and each track id should appear at most
//! once; a repeated id is evaluated as a separate box.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::iou;
use crate::assignment::linear_sum_assignment;

/// CLEAR MOT's usual IoU gate for a ground-truth/track match.
pub const MATCH_IOU_THRESHOLD: f64 = 0.5;

/// One ground-truth object in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthBox {
    /// The object's identity, stable across frames.
    pub object_id: u64,
    /// `[x_min, y_min, x_max, y_max]`, pixels.
    pub bbox: [f64; 4],
}

/// One tracker output in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackBox {
    /// The tracker's id for it.
    pub track_id: u64,
    /// `[x_min, y_min, x_max, y_max]`, pixels.
    pub bbox: [f64; 4],
}

/// Ground truth and tracker output of one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// The objects present in the frame.
    pub ground_truth: Vec<TruthBox>,
    /// The tracks reported for the frame.
    pub tracks: Vec<TrackBox>,
}

/// Identity results for one ground-truth object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectIdentity {
    /// The object's id.
    pub object_id: u64,
    /// Frames in which the object is in the ground truth.
    pub frames_present: usize,
    /// Frames in which it was matched to a track.
    pub frames_matched: usize,
    /// Identity switches of this object.
    pub identity_switches: usize,
    /// Fragmentations of this object.
    pub fragmentations: usize,
    /// Every track id the object was matched to, ascending.
    pub track_ids: Vec<u64>,
}

/// CLEAR MOT counts over a sequence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdentityReport {
    /// Frames evaluated.
    pub frames: usize,
    /// Ground-truth boxes over all frames.
    pub ground_truth: usize,
    /// Object/track matches over all frames.
    pub matches: usize,
    /// Ground-truth boxes left unmatched.
    pub misses: usize,
    /// Track boxes left unmatched.
    pub false_positives: usize,
    /// Objects matched to a different track than last time.
    pub identity_switches: usize,
    /// Tracked-missed-tracked interruptions of objects.
    pub fragmentations: usize,
    /// `1 - (misses + false_positives + identity_switches) / ground_truth`.
    /// Without ground truth: 1 when there are no false positives, else
    /// negative infinity (the limit).
    pub mota: f64,
    /// Mean IoU of the matches (MOTP with IoU as similarity); 0 without
    /// matches.
    pub mean_match_iou: f64,
    /// Per object, ascending `object_id`.
    pub objects: Vec<ObjectIdentity>,
}

/// Evaluates identities with CLEAR MOT at IoU ≥ [`MATCH_IOU_THRESHOLD`].
pub fn evaluate_identities(frames: &[FrameTruth]) -> IdentityReport {
    evaluate_identities_at(frames, MATCH_IOU_THRESHOLD)
}

/// Per-object running state.
#[derive(Default)]
struct ObjectState {
    frames_present: usize,
    frames_matched: usize,
    identity_switches: usize,
    fragmentations: usize,
    track_ids: Vec<u64>,
    /// The track of the object's most recent match.
    last_track: Option<u64>,
    /// Matched before, then missed while present, not matched since.
    interrupted: bool,
}

/// [`evaluate_identities`] with another IoU gate: a pair matches when
/// `IoU >= iou_threshold` and the IoU is positive.
pub fn evaluate_identities_at(frames: &[FrameTruth], iou_threshold: f64) -> IdentityReport {
    let matches_at = |overlap: f64| overlap > 0.0 && overlap >= iou_threshold;
    let mut objects: BTreeMap<u64, ObjectState> = BTreeMap::new();
    // Correspondences of the previous frame: object id -> track id.
    let mut previous: BTreeMap<u64, u64> = BTreeMap::new();
    let (mut ground_truth, mut matches, mut misses, mut false_positives) = (0, 0, 0, 0);
    let mut iou_sum = 0.0;

    for frame in frames {
        let truths = &frame.ground_truth;
        let tracks = &frame.tracks;
        ground_truth += truths.len();
        let mut track_of_truth: Vec<Option<usize>> = vec![None; truths.len()];
        let mut track_taken = vec![false; tracks.len()];
        let mut overlaps = vec![0.0; truths.len()];

        // 1. Keep last frame's correspondences that are still valid.
        for (g, truth) in truths.iter().enumerate() {
            let Some(&track_id) = previous.get(&truth.object_id) else {
                continue;
            };
            let kept = (0..tracks.len()).find(|&t| {
                !track_taken[t] && tracks[t].track_id == track_id && matches_at(iou(&truth.bbox, &tracks[t].bbox))
            });
            if let Some(t) = kept {
                track_of_truth[g] = Some(t);
                track_taken[t] = true;
                overlaps[g] = iou(&truth.bbox, &tracks[t].bbox);
            }
        }

        // 2. Optimal assignment of the rest.
        let free_truths: Vec<usize> = (0..truths.len()).filter(|&g| track_of_truth[g].is_none()).collect();
        let free_tracks: Vec<usize> = (0..tracks.len()).filter(|&t| !track_taken[t]).collect();
        let cost: Vec<f64> = free_truths
            .iter()
            .flat_map(|&g| {
                free_tracks.iter().map(move |&t| {
                    let overlap = iou(&truths[g].bbox, &tracks[t].bbox);
                    if matches_at(overlap) {
                        1.0 - overlap
                    } else {
                        f64::INFINITY
                    }
                })
            })
            .collect();
        for (a, b) in linear_sum_assignment(&cost, free_truths.len(), free_tracks.len()) {
            let (g, t) = (free_truths[a], free_tracks[b]);
            track_of_truth[g] = Some(t);
            track_taken[t] = true;
            overlaps[g] = iou(&truths[g].bbox, &tracks[t].bbox);
        }

        // 3. Count.
        let mut current = BTreeMap::new();
        for (g, truth) in truths.iter().enumerate() {
            let state = objects.entry(truth.object_id).or_default();
            state.frames_present += 1;
            let Some(t) = track_of_truth[g] else {
                misses += 1;
                state.interrupted |= state.last_track.is_some();
                continue;
            };
            let track_id = tracks[t].track_id;
            matches += 1;
            iou_sum += overlaps[g];
            state.frames_matched += 1;
            if state.last_track.is_some_and(|last| last != track_id) {
                state.identity_switches += 1;
            }
            if state.interrupted {
                state.fragmentations += 1;
                state.interrupted = false;
            }
            state.last_track = Some(track_id);
            if let Err(at) = state.track_ids.binary_search(&track_id) {
                state.track_ids.insert(at, track_id);
            }
            current.insert(truth.object_id, track_id);
        }
        false_positives += track_taken.iter().filter(|&&taken| !taken).count();
        previous = current;
    }

    let identity_switches = objects.values().map(|o| o.identity_switches).sum();
    let fragmentations = objects.values().map(|o| o.fragmentations).sum();
    let errors = misses + false_positives + identity_switches;
    let mota = if ground_truth > 0 {
        1.0 - errors as f64 / ground_truth as f64
    } else if errors == 0 {
        1.0
    } else {
        f64::NEG_INFINITY
    };
    IdentityReport {
        frames: frames.len(),
        ground_truth,
        matches,
        misses,
        false_positives,
        identity_switches,
        fragmentations,
        mota,
        mean_match_iou: if matches > 0 { iou_sum / matches as f64 } else { 0.0 },
        objects: objects
            .into_iter()
            .map(|(object_id, o)| ObjectIdentity {
                object_id,
                frames_present: o.frames_present,
                frames_matched: o.frames_matched,
                identity_switches: o.identity_switches,
                fragmentations: o.fragmentations,
                track_ids: o.track_ids,
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f64, y: f64) -> [f64; 4] {
        [x, y, x + 10.0, y + 10.0]
    }

    fn frame(truth: &[(u64, [f64; 4])], tracks: &[(u64, [f64; 4])]) -> FrameTruth {
        FrameTruth {
            ground_truth: truth.iter().map(|&(object_id, bbox)| TruthBox { object_id, bbox }).collect(),
            tracks: tracks.iter().map(|&(track_id, bbox)| TrackBox { track_id, bbox }).collect(),
        }
    }

    #[test]
    fn perfect_tracking_scores_one() {
        let frames: Vec<FrameTruth> = (0..10)
            .map(|t| {
                let t = t as f64;
                frame(&[(1, square(t, 0.0)), (2, square(50.0, t))], &[(7, square(t, 0.0)), (9, square(50.0, t))])
            })
            .collect();
        let report = evaluate_identities(&frames);
        assert_eq!((report.matches, report.misses, report.false_positives), (20, 0, 0));
        assert_eq!((report.identity_switches, report.fragmentations), (0, 0));
        assert_eq!(report.mota, 1.0);
        assert!((report.mean_match_iou - 1.0).abs() < 1e-12);
        assert_eq!(report.objects[0].track_ids, vec![7]);
        assert_eq!(report.objects[1].track_ids, vec![9]);
    }

    /// (f) An injected switch counts once (not again on later frames), a miss
    /// counts as a miss, a spurious track as a false positive.
    #[test]
    fn injected_switch_counted_once_and_miss_as_miss() {
        let mut frames = Vec::new();
        for t in 0..12 {
            let x = t as f64 * 2.0;
            let track = if t < 6 { 10 } else { 11 };
            let mut tracks = vec![(track, square(x, 0.0))];
            if t == 8 {
                tracks.push((99, square(200.0, 200.0)));
            }
            frames.push(frame(&[(1, square(x, 0.0))], &tracks));
        }
        // Frame 3: the object is not tracked at all.
        frames[3].tracks.clear();
        let report = evaluate_identities(&frames);
        assert_eq!(report.identity_switches, 1);
        assert_eq!(report.misses, 1);
        assert_eq!(report.false_positives, 1);
        assert_eq!(report.matches, 11);
        assert_eq!(report.fragmentations, 1, "tracked, missed at frame 3, tracked again");
        assert!((report.mota - (1.0 - 3.0 / 12.0)).abs() < 1e-12);
        assert_eq!(report.objects[0].track_ids, vec![10, 11]);
        assert_eq!(report.objects[0].identity_switches, 1);
        assert_eq!(report.objects[0].frames_matched, 11);
    }

    /// A switch across a gap (object matched to 10, missed, then matched to
    /// 11) is still a switch: it compares with the last match, not the last
    /// frame.
    #[test]
    fn switch_across_gap() {
        let frames = vec![
            frame(&[(1, square(0.0, 0.0))], &[(10, square(0.0, 0.0))]),
            frame(&[(1, square(0.0, 0.0))], &[]),
            frame(&[], &[]),
            frame(&[(1, square(0.0, 0.0))], &[(11, square(0.0, 0.0))]),
            frame(&[(1, square(0.0, 0.0))], &[(11, square(0.0, 0.0))]),
        ];
        let report = evaluate_identities(&frames);
        assert_eq!((report.identity_switches, report.misses, report.fragmentations), (1, 1, 1));
    }

    /// CLEAR MOT keeps last frame's correspondence while it stays above the
    /// gate, even when another track now overlaps better.
    #[test]
    fn previous_correspondence_is_kept() {
        let object = square(0.0, 0.0);
        let frames = vec![
            frame(&[(1, object)], &[(10, object)]),
            // Track 10 drifts to IoU 0.6 (> 0.5); track 11 sits exactly on it.
            frame(&[(1, object)], &[(10, [2.5, 0.0, 12.5, 10.0]), (11, object)]),
            // Track 10 now below the gate: 11 takes over, one switch.
            frame(&[(1, object)], &[(10, [5.0, 0.0, 15.0, 10.0]), (11, object)]),
        ];
        assert!((iou(&object, &[2.5, 0.0, 12.5, 10.0]) - 0.6).abs() < 1e-12);
        let report = evaluate_identities(&frames);
        assert_eq!(report.identity_switches, 1);
        assert_eq!(report.false_positives, 2);
        assert_eq!(report.objects[0].track_ids, vec![10, 11]);
    }

    /// A pair below the gate is a miss plus a false positive.
    #[test]
    fn below_gate_is_not_a_match() {
        let frames = vec![frame(&[(1, square(0.0, 0.0))], &[(10, square(5.0, 0.0))])];
        // IoU = 50 / 150 = 1/3 < 0.5.
        let report = evaluate_identities(&frames);
        assert_eq!((report.matches, report.misses, report.false_positives), (0, 1, 1));
        assert_eq!(report.mota, -1.0);
        let loose = evaluate_identities_at(&frames, 0.3);
        assert_eq!(loose.matches, 1);
    }

    /// Two objects swapping tracks at once count two switches.
    #[test]
    fn swapped_pair_counts_two_switches() {
        let a = square(0.0, 0.0);
        let b = square(100.0, 0.0);
        let frames = vec![frame(&[(1, a), (2, b)], &[(10, a), (11, b)]), frame(&[(1, a), (2, b)], &[(10, b), (11, a)])];
        let report = evaluate_identities(&frames);
        assert_eq!(report.identity_switches, 2);
        assert_eq!(report.mota, 0.5);
    }

    #[test]
    fn empty_input() {
        let report = evaluate_identities(&[]);
        assert_eq!(report.mota, 1.0);
        assert_eq!(report.frames, 0);
        let only_false_positives = evaluate_identities(&[frame(&[], &[(1, square(0.0, 0.0))])]);
        assert_eq!(only_false_positives.false_positives, 1);
        assert_eq!(only_false_positives.mota, f64::NEG_INFINITY);
    }
}
