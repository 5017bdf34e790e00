//! SORT-style multi-object tracking of bounding boxes across frames.
//!
//! After Bewley, Ge, Ott, Ramos and Upcroft, "Simple Online and Realtime
//! Tracking" (ICIP 2016): every track carries a constant-velocity Kalman
//! filter on its box ([`kalman`]); each frame the filters predict, the
//! predictions are associated with the frame's detections by optimal
//! assignment on `1 - IoU` gated at an IoU threshold
//! ([`crate::assignment`]), matched filters are corrected, unmatched
//! detections start tracks and tracks unmatched for too long end.
//! [`metrics`] scores a tracker's identities against ground truth
//! (CLEAR MOT).
//!
//! # Conventions
//!
//! * **Boxes** are `[x_min, y_min, x_max, y_max]` in pixels, continuous
//!   coordinates: width `x_max - x_min`, area `width * height` (no "+1").
//!   Observations whose box is not finite or has a non-positive width or
//!   height are ignored: never matched, never the start of a track.
//! * **Frames**: [`Tracker::update`] is called once per frame, in order,
//!   including frames without observations (then every track coasts). The
//!   filter's time step is one call; velocities are per frame.
//! * **Association**: an observation can match a track when
//!   `IoU(predicted box, observation) >= iou_threshold` and the IoU is
//!   positive (boxes that do not overlap never match, even at threshold 0);
//!   with [`TrackerConfig::class_aware`], also only when the classes agree.
//!   Among the allowed pairs the assignment has the most matches and, among
//!   those, the least total `1 - IoU` (see [`crate::assignment`]). SORT's
//!   reference code instead solves the ungated problem and then drops pairs
//!   below the threshold, which can lose a match that the gated problem keeps.
//! * **Track ids** start at 1 and increase by one per new track, in the order
//!   of the observations that start them; they are never reused.
//! * **Hits** count the observations matched to a track, including the one
//!   that started it. A track is *confirmed* from the frame where
//!   `hits >= min_hits` on, and stays confirmed while it lives.
//! * **Age**: `time_since_update` is the number of consecutive frames without
//!   a match (0 on a frame with one). A track is dropped at the end of the
//!   frame where `time_since_update` exceeds `max_age`, so gaps of up to
//!   `max_age` frames are bridged.
//!
//! # The first frames of a track
//!
//! SORT reports every matched track during the first `min_hits` frames of
//! the *sequence*, confirmed or not, and afterwards only tracks whose current
//! streak of hits reaches `min_hits`. Here nothing depends on the sequence's
//! frame count: every live track is reported every frame, with `confirmed`
//! false until it has `min_hits` hits. On the frame a track turns confirmed
//! its earlier `hits - 1` matched observations were all reported under the
//! same `track_id` (with `confirmed == false`), so a caller that keeps
//! only confirmed tracks can include them retroactively.
//!
//! # Differences from SORT's reference code
//!
//! * Confirmation counts all hits and latches (SORT counts the current
//!   streak, so a confirmed track that misses one frame is hidden again for
//!   `min_hits` frames).
//! * Coasting tracks are reported too (SORT reports only matched ones), with
//!   `observation: None` and the predicted box.
//! * Gated assignment as described above.
//! * SORT drops tracks whose prediction turns NaN; degenerate boxes are
//!   rejected on input here, so finite boxes keep predictions finite.

pub mod kalman;
pub mod metrics;

use serde::{Deserialize, Serialize};

use crate::assignment::linear_sum_assignment;
use kalman::{BoxKalmanFilter, MotionNoise};

/// One detection in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxObservation {
    /// `[x_min, y_min, x_max, y_max]`, pixels.
    pub bbox: [f64; 4],
    /// Detector confidence; only used to break ties in the class vote.
    pub score: f32,
    /// Detector class.
    pub class_id: usize,
}

/// Tracker parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Minimum IoU between a track's predicted box and an observation for
    /// them to match (SORT: 0.3).
    pub iou_threshold: f64,
    /// Hits after which a track is confirmed (SORT: 3). 0 and 1 both confirm
    /// a track on the frame it starts.
    pub min_hits: u32,
    /// Frames a track survives without a match: gaps of up to `max_age`
    /// missed frames are bridged (5 here, for short occlusions; SORT: 1).
    pub max_age: u32,
    /// When true an observation only matches tracks of its own class. When
    /// false classes may change along a track, which reports the class most
    /// of its observations had.
    pub class_aware: bool,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self { iou_threshold: 0.3, min_hits: 3, max_age: 5, class_aware: false }
    }
}

/// The state of one live track after a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackUpdate {
    /// The track's id, from 1, never reused.
    pub track_id: u64,
    /// The filter's box after this frame: the corrected estimate when matched,
    /// the prediction when coasting.
    pub bbox: [f64; 4],
    /// Index into this frame's observations when one matched the track.
    pub observation: Option<usize>,
    /// `hits >= min_hits` (latched: stays true while the track lives).
    pub confirmed: bool,
    /// Observations matched to the track so far, including the first.
    pub hits: u32,
    /// Consecutive frames without a match (0 when matched this frame).
    pub time_since_update: u32,
    /// Majority class over the track's matched observations; ties go to the
    /// class with the highest summed score, then to the lowest class id.
    pub class_id: usize,
}

/// Votes for one class along a track.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct ClassVote {
    class_id: usize,
    count: u32,
    score_sum: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Track {
    id: u64,
    filter: BoxKalmanFilter,
    hits: u32,
    time_since_update: u32,
    confirmed: bool,
    /// Sorted by class id; a handful of entries at most.
    votes: Vec<ClassVote>,
}

impl Track {
    fn vote(&mut self, observation: &BoxObservation) {
        match self.votes.binary_search_by_key(&observation.class_id, |v| v.class_id) {
            Ok(at) => {
                let vote = &mut self.votes[at];
                vote.count = vote.count.saturating_add(1);
                vote.score_sum += f64::from(observation.score);
            }
            Err(at) => self.votes.insert(
                at,
                ClassVote { class_id: observation.class_id, count: 1, score_sum: f64::from(observation.score) },
            ),
        }
    }

    fn class_id(&self) -> usize {
        // Highest count, then highest score sum; `max_by` keeps the last of
        // equal elements, so iterate in reverse for the lowest id to win.
        self.votes
            .iter()
            .rev()
            .max_by(|a, b| a.count.cmp(&b.count).then(a.score_sum.total_cmp(&b.score_sum)))
            .map_or(0, |v| v.class_id)
    }
}

/// A SORT tracker: call [`Tracker::update`] once per frame.
///
/// `Clone` copies the whole state (it is plain data), so a clone taken
/// between frames resumes exactly like the original; it also serialises.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tracker {
    config: TrackerConfig,
    noise: MotionNoise,
    /// Live tracks in increasing id order.
    tracks: Vec<Track>,
    next_track_id: u64,
    frames: u64,
}

impl Tracker {
    /// Camera-motion compensation before [`update`](Self::update): each live
    /// track's box is moved by the shift `shift(track_id, bbox)` returns
    /// (pixels; `None`: unknown, left in place). The caller knows how the
    /// camera moved (for the ROV camera: the EKF pose and the floor point each
    /// track was last seen at); SORT alone assumes a still camera.
    pub fn compensate(&mut self, mut shift: impl FnMut(u64, [f64; 4]) -> Option<[f64; 2]>) {
        for track in &mut self.tracks {
            if let Some([du, dv]) = shift(track.id, track.filter.bbox()).filter(|d| d.iter().all(|v| v.is_finite())) {
                track.filter.translate(du, dv);
            }
        }
    }

    /// A tracker with SORT's motion noise ([`MotionNoise::default`]).
    pub fn new(config: TrackerConfig) -> Self {
        Self::with_noise(config, MotionNoise::default())
    }

    /// A tracker with its own motion noise.
    pub fn with_noise(config: TrackerConfig, noise: MotionNoise) -> Self {
        Self { config, noise, tracks: Vec::new(), next_track_id: 1, frames: 0 }
    }

    /// The tracker's parameters.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Frames processed so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The id the next new track will get.
    pub fn next_track_id(&self) -> u64 {
        self.next_track_id
    }

    /// Processes one frame's observations and returns one update per live
    /// track (matched, coasting or new), in increasing `track_id`.
    ///
    /// Steps: predict every track; associate predictions and valid
    /// observations by gated optimal assignment on `1 - IoU`; correct the
    /// matched tracks; start a track for each unmatched valid observation;
    /// drop tracks unmatched for more than `max_age` frames.
    pub fn update(&mut self, observations: &[BoxObservation]) -> Vec<TrackUpdate> {
        self.frames += 1;
        for track in &mut self.tracks {
            track.filter.predict(&self.noise);
            track.time_since_update = track.time_since_update.saturating_add(1);
        }

        let valid: Vec<usize> = (0..observations.len()).filter(|&k| is_valid_box(&observations[k].bbox)).collect();
        let predicted: Vec<[f64; 4]> = self.tracks.iter().map(|t| t.filter.bbox()).collect();
        let config = self.config;
        let cost: Vec<f64> = self
            .tracks
            .iter()
            .zip(&predicted)
            .flat_map(|(track, prediction)| {
                valid.iter().map(move |&k| {
                    let observation = &observations[k];
                    if config.class_aware && track.class_id() != observation.class_id {
                        return f64::INFINITY;
                    }
                    let overlap = iou(prediction, &observation.bbox);
                    if overlap > 0.0 && overlap >= config.iou_threshold {
                        1.0 - overlap
                    } else {
                        f64::INFINITY
                    }
                })
            })
            .collect();
        let pairs = linear_sum_assignment(&cost, self.tracks.len(), valid.len());

        let mut observation_for_track = vec![None; self.tracks.len()];
        let mut matched = vec![false; valid.len()];
        for &(t, v) in &pairs {
            let k = valid[v];
            let track = &mut self.tracks[t];
            track.filter.update(&observations[k].bbox, &self.noise);
            track.hits = track.hits.saturating_add(1);
            track.time_since_update = 0;
            track.vote(&observations[k]);
            observation_for_track[t] = Some(k);
            matched[v] = true;
        }

        for (v, &k) in valid.iter().enumerate() {
            if matched[v] {
                continue;
            }
            let mut track = Track {
                id: self.next_track_id,
                filter: BoxKalmanFilter::new(&observations[k].bbox, &self.noise),
                hits: 1,
                time_since_update: 0,
                confirmed: false,
                votes: Vec::new(),
            };
            track.vote(&observations[k]);
            self.next_track_id += 1;
            self.tracks.push(track);
            observation_for_track.push(Some(k));
        }

        let max_age = self.config.max_age;
        let min_hits = self.config.min_hits;
        let mut updates = Vec::with_capacity(self.tracks.len());
        for (track, observation) in self.tracks.iter_mut().zip(observation_for_track) {
            if track.time_since_update > max_age {
                continue;
            }
            track.confirmed |= track.hits >= min_hits;
            updates.push(TrackUpdate {
                track_id: track.id,
                bbox: track.filter.bbox(),
                observation,
                confirmed: track.confirmed,
                hits: track.hits,
                time_since_update: track.time_since_update,
                class_id: track.class_id(),
            });
        }
        self.tracks.retain(|track| track.time_since_update <= max_age);
        updates
    }
}

/// Whether a box is usable: finite, positive width and height.
fn is_valid_box(bbox: &[f64; 4]) -> bool {
    bbox.iter().all(|c| c.is_finite()) && bbox[2] > bbox[0] && bbox[3] > bbox[1]
}

/// Intersection over union of two `[x_min, y_min, x_max, y_max]` boxes, in
/// `[0, 1]`; 0 when either box is empty or they do not overlap.
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let width = a[2].min(b[2]) - a[0].max(b[0]);
    let height = a[3].min(b[3]) - a[1].max(b[1]);
    if !(width > 0.0 && height > 0.0) {
        return 0.0;
    }
    let intersection = width * height;
    let area = |r: &[f64; 4]| (r[2] - r[0]) * (r[3] - r[1]);
    let union = area(a) + area(b) - intersection;
    if union > 0.0 {
        (intersection / union).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests;
