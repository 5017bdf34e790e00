//! The litter map: floor projections of detections turned into objects.
//!
//! Two builders, fed the same observations:
//! * [`NearestRuleMap`], the paper's rule: every detection's projection adds
//!   an object unless a mapped object lies within a radius (30 cm).
//! * [`TrackFusionMap`], the default: all projections of one track are fused
//!   (a robust, covariance-weighted mean), classes are voted, tracks that are
//!   one physical object are merged, and tracks seen too few times are
//!   dropped as false positives.

use std::collections::BTreeMap;

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// One detection projected to the floor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FloorObservation {
    /// Frame stamp, seconds.
    pub stamp_secs: f64,
    /// The tracker's id (`None`: no tracker).
    pub track_id: Option<u64>,
    /// Detected class.
    pub class_id: usize,
    /// Detection score.
    pub score: f32,
    /// World x, y, metres.
    pub xy: [f64; 2],
    /// Covariance of `xy` (row-major 2x2), m².
    pub covariance: [f64; 4],
}

impl FloorObservation {
    fn position(&self) -> Vector2<f64> {
        Vector2::new(self.xy[0], self.xy[1])
    }

    fn covariance(&self) -> Matrix2<f64> {
        Matrix2::new(self.covariance[0], self.covariance[1], self.covariance[2], self.covariance[3])
    }
}

/// What a map says of one object at an instant, without the history it was
/// built from (its tracks' ids, its summed class scores): the form a map is
/// kept in after every ROV frame of a replay (thousands of maps, whose
/// objects' track lists grow with the recording).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapItem {
    /// The object's id ([`MapObject::id`]).
    pub id: u64,
    /// Its class.
    pub class_id: usize,
    /// World x, y, metres.
    pub xy: [f64; 2],
    /// Covariance of `xy` (row-major 2x2), m².
    pub covariance: [f64; 4],
    /// Observations fused into it.
    pub observations: usize,
}

impl From<&MapObject> for MapItem {
    fn from(o: &MapObject) -> MapItem {
        MapItem { id: o.id, class_id: o.class_id, xy: o.xy, covariance: o.covariance, observations: o.observations }
    }
}

impl From<&MapItem> for MapItem {
    fn from(item: &MapItem) -> MapItem {
        *item
    }
}

/// A mapped litter object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapObject {
    /// Stable id: the first observation's track id (fusion), or the order of
    /// creation (nearest rule).
    pub id: u64,
    /// Class (vote of the observations' scores).
    pub class_id: usize,
    /// World x, y, metres.
    pub xy: [f64; 2],
    /// Covariance of `xy` (row-major 2x2), m².
    pub covariance: [f64; 4],
    /// Observations fused into it.
    pub observations: usize,
    /// Tracks merged into it.
    pub track_ids: Vec<u64>,
    /// Summed detection score per class id.
    pub class_scores: Vec<f64>,
    /// First and last observation stamps, seconds.
    pub seen_secs: [f64; 2],
}

/// Parameters of [`TrackFusionMap`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FusionParams {
    /// A track becomes an object only with at least this many observations
    /// (5: a second of the lab's 5 Hz ROV camera; fewer lets the detector's
    /// brief false positives on bright tiles into the map).
    pub min_observations: usize,
    /// Tracks whose fused positions are closer than this are one object, metres.
    pub merge_radius_m: f64,
    /// Huber threshold of the robust mean, in Mahalanobis distance.
    pub huber_k: f64,
}

impl Default for FusionParams {
    fn default() -> Self {
        FusionParams { min_observations: 5, merge_radius_m: 0.25, huber_k: 2.0 }
    }
}

/// The paper's map: a projection adds an object unless one lies within
/// `radius_m` (of any class); the object keeps its first position.
#[derive(Clone, Debug, Default)]
pub struct NearestRuleMap {
    radius_m: f64,
    objects: Vec<MapObject>,
}

impl NearestRuleMap {
    /// An empty map with the paper's radius (30 cm in the paper).
    pub fn new(radius_m: f64) -> NearestRuleMap {
        NearestRuleMap { radius_m, objects: Vec::new() }
    }

    /// Adds an observation; returns the id of the object it created, if any.
    pub fn add(&mut self, observation: &FloorObservation) -> Option<u64> {
        let p = observation.position();
        let near = self.objects.iter_mut().find(|o| (Vector2::new(o.xy[0], o.xy[1]) - p).norm() < self.radius_m);
        if let Some(object) = near {
            object.observations += 1;
            vote(&mut object.class_scores, observation);
            object.class_id = argmax(&object.class_scores);
            object.seen_secs[1] = observation.stamp_secs;
            return None;
        }
        let id = self.objects.len() as u64 + 1;
        let mut class_scores = Vec::new();
        vote(&mut class_scores, observation);
        self.objects.push(MapObject {
            id,
            class_id: observation.class_id,
            xy: observation.xy,
            covariance: observation.covariance,
            observations: 1,
            track_ids: observation.track_id.into_iter().collect(),
            class_scores,
            seen_secs: [observation.stamp_secs; 2],
        });
        Some(id)
    }

    /// The objects, in order of creation.
    pub fn objects(&self) -> &[MapObject] {
        &self.objects
    }
}

/// The fused map: observations grouped by track, fused, merged.
#[derive(Clone, Debug, Default)]
pub struct TrackFusionMap {
    params: FusionParams,
    tracks: BTreeMap<u64, Vec<FloorObservation>>,
}

impl TrackFusionMap {
    /// An empty map.
    pub fn new(params: FusionParams) -> TrackFusionMap {
        TrackFusionMap { params, tracks: BTreeMap::new() }
    }

    /// Adds an observation of a confirmed track (observations without a track
    /// id are one-observation tracks of their own and never reach
    /// `min_observations` > 1).
    pub fn add(&mut self, observation: FloorObservation) {
        let id = observation.track_id.unwrap_or(u64::MAX - self.tracks.len() as u64);
        self.tracks.entry(id).or_default().push(observation);
    }

    /// Observations so far.
    pub fn observation_count(&self) -> usize {
        self.tracks.values().map(Vec::len).sum()
    }

    /// The map now: each track fused, tracks of one object merged (greedily,
    /// most-observed first), objects with too few observations left out.
    /// Sorted by id.
    pub fn objects(&self) -> Vec<MapObject> {
        let fused: Vec<(u64, &Vec<FloorObservation>, Vector2<f64>)> = self
            .tracks
            .iter()
            .filter_map(|(id, obs)| robust_mean(obs.iter(), self.params.huber_k).map(|(m, _)| (*id, obs, m)))
            .collect();
        let mut order: Vec<usize> = (0..fused.len()).collect();
        order.sort_by(|&a, &b| fused[b].1.len().cmp(&fused[a].1.len()).then(fused[a].0.cmp(&fused[b].0)));
        // Clusters: (representative position, member indices).
        let mut clusters: Vec<(Vector2<f64>, Vec<usize>)> = Vec::new();
        for i in order {
            let position = fused[i].2;
            let nearest = clusters
                .iter_mut()
                .map(|c| ((c.0 - position).norm(), c))
                .filter(|(d, _)| *d < self.params.merge_radius_m)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match nearest {
                Some((_, cluster)) => cluster.1.push(i),
                None => clusters.push((position, vec![i])),
            }
        }
        let mut objects: Vec<MapObject> = clusters
            .into_iter()
            .filter_map(|(_, members)| {
                let observations: Vec<&FloorObservation> = members.iter().flat_map(|&i| fused[i].1.iter()).collect();
                if observations.len() < self.params.min_observations.max(1) {
                    return None;
                }
                let (xy, covariance) = robust_mean(observations.iter().copied(), self.params.huber_k)?;
                let mut class_scores = Vec::new();
                for o in &observations {
                    vote(&mut class_scores, o);
                }
                let mut track_ids: Vec<u64> =
                    members.iter().map(|&i| fused[i].0).filter(|&id| id < u64::MAX / 2).collect();
                track_ids.sort_unstable();
                let first = observations.iter().map(|o| o.stamp_secs).fold(f64::INFINITY, f64::min);
                let last = observations.iter().map(|o| o.stamp_secs).fold(f64::NEG_INFINITY, f64::max);
                Some(MapObject {
                    id: members.iter().map(|&i| fused[i].0).min().unwrap_or(0),
                    class_id: argmax(&class_scores),
                    xy: [xy.x, xy.y],
                    covariance: [covariance[(0, 0)], covariance[(0, 1)], covariance[(1, 0)], covariance[(1, 1)]],
                    observations: observations.len(),
                    track_ids,
                    class_scores,
                    seen_secs: [first, last],
                })
            })
            .collect();
        objects.sort_by_key(|o| o.id);
        objects
    }
}

fn vote(scores: &mut Vec<f64>, observation: &FloorObservation) {
    if scores.len() <= observation.class_id {
        scores.resize(observation.class_id + 1, 0.0);
    }
    scores[observation.class_id] += f64::from(observation.score);
}

fn argmax(scores: &[f64]) -> usize {
    scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0))).map_or(0, |(i, _)| i)
}

/// The Huber-weighted, covariance-weighted mean of the observations
/// (iteratively reweighted from the coordinate-wise median), and its
/// covariance: the information-weighted one, inflated by the residuals'
/// spread when they scatter more than their covariances say (the pose errors
/// of successive frames are correlated, so they do).
fn robust_mean<'a>(
    observations: impl Iterator<Item = &'a FloorObservation>,
    huber_k: f64,
) -> Option<(Vector2<f64>, Matrix2<f64>)> {
    let obs: Vec<(Vector2<f64>, Matrix2<f64>)> = observations
        .filter_map(|o| {
            let c = o.covariance() + Matrix2::identity() * 1e-8;
            let information = c.try_inverse()?;
            let p = o.position();
            (p.iter().all(|v| v.is_finite()) && information.iter().all(|v| v.is_finite())).then_some((p, information))
        })
        .collect();
    if obs.is_empty() {
        return None;
    }
    let median = |k: usize| {
        let mut v: Vec<f64> = obs.iter().map(|(p, _)| p[k]).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut mean = Vector2::new(median(0), median(1));
    let mut information_sum = Matrix2::zeros();
    for _ in 0..10 {
        information_sum = Matrix2::zeros();
        let mut weighted = Vector2::zeros();
        for (p, information) in &obs {
            let r = p - mean;
            let d = (r.transpose() * information * r)[0].max(0.0).sqrt();
            let w = if d <= huber_k { 1.0 } else { huber_k / d };
            information_sum += information * w;
            weighted += information * p * w;
        }
        let next = information_sum.try_inverse()? * weighted;
        let converged = (next - mean).norm() < 1e-7;
        mean = next;
        if converged {
            break;
        }
    }
    let mut covariance = information_sum.try_inverse()?;
    if obs.len() > 1 {
        let chi2: f64 = obs.iter().map(|(p, information)| ((p - mean).transpose() * information * (p - mean))[0]).sum();
        let dof = 2.0 * (obs.len() as f64 - 1.0);
        covariance *= (chi2 / dof).max(1.0);
    }
    Some((mean, covariance))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(track: u64, x: f64, y: f64, class_id: usize) -> FloorObservation {
        FloorObservation {
            stamp_secs: 0.0,
            track_id: Some(track),
            class_id,
            score: 0.8,
            xy: [x, y],
            covariance: [1e-4, 0.0, 0.0, 1e-4],
        }
    }

    #[test]
    fn the_paper_rule_adds_an_object_unless_one_is_within_the_radius() {
        let mut map = NearestRuleMap::new(0.3);
        assert_eq!(map.add(&obs(1, 0.0, 0.0, 0)), Some(1));
        assert_eq!(map.add(&obs(1, 0.29, 0.0, 0)), None);
        assert_eq!(map.add(&obs(1, 0.31, 0.0, 0)), Some(2));
        assert_eq!(map.add(&obs(2, 0.0, 0.5, 1)), Some(3));
        assert_eq!(map.objects().len(), 3);
        assert_eq!(map.objects()[0].xy, [0.0, 0.0], "the first position is kept");
        assert_eq!(map.objects()[0].observations, 2);
    }

    #[test]
    fn fusion_rejects_outliers_votes_classes_and_merges_split_tracks() {
        let mut map = TrackFusionMap::new(FusionParams::default());
        for k in 0..20 {
            let e = if k % 2 == 0 { 0.01 } else { -0.01 };
            map.add(obs(1, 1.0 + e, 0.5 - e, if k < 15 { 2 } else { 3 }));
        }
        map.add(obs(1, 1.8, 0.5, 2)); // a wild projection (a pose glitch)
        for _ in 0..5 {
            map.add(obs(7, 1.05, 0.52, 2)); // the same object after a lost track
        }
        map.add(obs(9, -1.0, -1.0, 0)); // a one-off false positive
        let objects = map.objects();
        assert_eq!(objects.len(), 1, "{objects:?}");
        let o = &objects[0];
        assert_eq!((o.id, o.class_id, o.observations, o.track_ids.clone()), (1, 2, 26, vec![1, 7]));
        assert!((o.xy[0] - 1.0).abs() < 0.02 && (o.xy[1] - 0.5).abs() < 0.01, "{:?}", o.xy);
        assert!(o.covariance[0] > 0.0 && o.covariance[0] < 1e-3);
    }

    #[test]
    fn the_robust_mean_weighs_by_covariance() {
        let mut precise = obs(1, 0.0, 0.0, 0);
        precise.covariance = [1e-6, 0.0, 0.0, 1e-6];
        let mut vague = obs(1, 0.1, 0.1, 0);
        vague.covariance = [1e-2, 0.0, 0.0, 1e-2];
        let (m, _) = robust_mean([&precise, &vague].into_iter(), 10.0).unwrap();
        assert!(m.norm() < 1e-3, "{m}");
    }
}
