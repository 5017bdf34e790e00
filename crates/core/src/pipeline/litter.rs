//! The engine's ROV-camera stage: litter detections in each frame, tracked
//! across frames, projected to the pool floor from the filtered pose, and
//! gathered into two maps (the fused default and the paper's 30 cm rule).

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::{Isometry3, Matrix6, Point2, Point3, Vector6};
use serde::{Deserialize, Serialize};

use super::profile::{MappingParams, Profile};
use crate::camera::PinholeCamera;
use crate::detect::Detection;
use crate::ekf::filter::{index::*, transition, Filter};
use crate::mapping::{
    project_to_plane, FloorObservation, MapItem, MapObject, NearestRuleMap, TrackFusionMap, UncertainPose,
};
use crate::tracking::{BoxObservation, TrackUpdate, Tracker};

/// One ROV camera frame through detection, tracking and mapping.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DetectionEvent {
    /// Frame stamp, seconds.
    pub stamp_secs: f64,
    /// Frame size, pixels.
    pub width: u32,
    /// Frame size, pixels.
    pub height: u32,
    /// Camera tilt at the frame, degrees.
    pub tilt_deg: f64,
    /// The detector's output (boxes in the frame's pixels).
    pub detections: Arc<Vec<Detection>>,
    /// Every live track after this frame.
    pub tracks: Vec<TrackUpdate>,
    /// What became of each matched detection.
    pub observations: Vec<ObservationEvent>,
    /// The calibration used, scaled to the frame.
    pub camera: PinholeCamera,
    /// `base_link -> rov_camera_optical` at the frame's tilt.
    #[serde(skip)]
    pub base_from_optical: Isometry3<f64>,
    /// `world_from_camera` used (from the filtered pose), when there was one.
    #[serde(skip)]
    pub world_from_camera: Option<Isometry3<f64>>,
}

/// What became of one detection.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObservationEvent {
    /// Index into [`DetectionEvent::detections`].
    pub detection: usize,
    /// Its track.
    pub track_id: u64,
    /// Where its box centre meets the floor, metres (when computed).
    pub xy: Option<[f64; 2]>,
    /// What happened.
    pub status: ObservationStatus,
}

/// Why a detection was or was not mapped (fused map).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservationStatus {
    /// Added to its track's object.
    Mapped,
    /// Held until the track is confirmed (then mapped).
    AwaitingConfirmation,
    /// The pose was too uncertain (yaw or position).
    PoseUncertain,
    /// The box touches the image border.
    AtBorder,
    /// The floor point is too far from the camera.
    BeyondRange,
    /// The box centre's ray does not meet the floor.
    NoFloor,
    /// The filter has no pose yet.
    NoPose,
}

/// The maps after a frame as a replay keeps them ([`MapEvent`]'s items
/// without their history).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapsAt {
    /// The fused map.
    pub fused: Vec<MapItem>,
    /// The paper's rule.
    pub nearest_rule: Vec<MapItem>,
}

impl From<&MapEvent> for MapsAt {
    fn from(m: &MapEvent) -> MapsAt {
        MapsAt {
            fused: m.fused.iter().map(MapItem::from).collect(),
            nearest_rule: m.nearest_rule.iter().map(MapItem::from).collect(),
        }
    }
}

/// The maps after a frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapEvent {
    /// The fused map (rovmap's default).
    pub fused: Vec<MapObject>,
    /// The paper's rule.
    pub nearest_rule: Vec<MapObject>,
}

impl MapEvent {
    /// The map a mapping mode selects.
    pub fn chosen(&self, mode: super::profile::MappingMode) -> &[MapObject] {
        match mode {
            super::profile::MappingMode::Fused => &self.fused,
            super::profile::MappingMode::NearestRule => &self.nearest_rule,
        }
    }
}

/// Counts of the litter stage.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LitterCounts {
    /// ROV frames processed.
    pub frames: u64,
    /// ROV frames that could not be decoded.
    pub undecodable: u64,
    /// Detections.
    pub detections: u64,
    /// Detections mapped (fused map, incl. those held until confirmation).
    pub mapped: u64,
    /// Detections not mapped because of the pose's uncertainty.
    pub pose_uncertain: u64,
    /// Detections at the border, beyond range or without a floor point.
    pub unusable: u64,
}

/// The stage's state (snapshotted for seeking).
#[derive(Clone, Debug)]
pub(crate) struct LitterState {
    tracker: Tracker,
    fused: TrackFusionMap,
    nearest: NearestRuleMap,
    /// Observations of tracks not yet confirmed.
    pending: BTreeMap<u64, Vec<FloorObservation>>,
    /// Where each live track was last seen on the floor (world x, y, z), for
    /// camera-motion compensation.
    last_floor_point: BTreeMap<u64, Point3<f64>>,
    /// `world_from_camera` at the previous frame.
    last_camera: Option<Isometry3<f64>>,
    /// Last tilt from the tilt topic, degrees.
    pub tilt_deg: Option<f64>,
    pub counts: LitterCounts,
}

impl LitterState {
    pub fn new(profile: &Profile) -> LitterState {
        LitterState {
            tracker: Tracker::new(profile.tracking),
            fused: TrackFusionMap::new(profile.mapping.fusion.clone()),
            nearest: NearestRuleMap::new(profile.mapping.nearest_radius_m),
            pending: BTreeMap::new(),
            last_floor_point: BTreeMap::new(),
            last_camera: None,
            tilt_deg: None,
            counts: LitterCounts::default(),
        }
    }

    /// The maps now.
    pub fn maps(&self) -> MapEvent {
        MapEvent { fused: self.fused.objects(), nearest_rule: self.nearest.objects().to_vec() }
    }

    /// Tracks, projects and maps one frame's detections. `camera` is scaled to
    /// the frame; `base_from_optical` includes the tilt.
    #[allow(clippy::too_many_arguments)]
    pub fn frame(
        &mut self,
        params: &MappingParams,
        filter: &Filter,
        camera: &PinholeCamera,
        base_from_optical: &Isometry3<f64>,
        stamp_secs: f64,
        tilt_deg: f64,
        detections: Arc<Vec<Detection>>,
    ) -> DetectionEvent {
        self.counts.frames += 1;
        self.counts.detections += detections.len() as u64;
        let boxes: Vec<BoxObservation> =
            detections.iter().map(|d| BoxObservation { bbox: d.bbox, score: d.score, class_id: d.class_id }).collect();
        let pose = pose_at(filter, stamp_secs);
        let world_from_camera = pose.as_ref().map(|p| p.isometry() * base_from_optical);
        // At 5 Hz a turning ROV moves items across the image by more than
        // their width between frames, and IoU association (SORT assumes a
        // still camera) breaks. Each track's last floor point, seen from the
        // previous and from this camera pose, gives the image shift the
        // camera's motion explains; the tracks are moved by it first.
        if let (Some(before), Some(now)) = (self.last_camera, world_from_camera) {
            let floor_points = &self.last_floor_point;
            self.tracker.compensate(|id, _| {
                let point = floor_points.get(&id)?;
                let old = camera.project(before.inverse_transform_point(point))?;
                let new = camera.project(now.inverse_transform_point(point))?;
                Some([new.x - old.x, new.y - old.y])
            });
        }
        self.last_camera = world_from_camera;
        let tracks = self.tracker.update(&boxes);
        let mut observations = Vec::new();
        for track in &tracks {
            let Some(index) = track.observation else { continue };
            let detection = &detections[index];
            let floor = pose.as_ref().map(|pose| {
                let centre = box_centre(&detection.bbox);
                project_to_plane(
                    camera,
                    base_from_optical,
                    pose,
                    centre,
                    params.pixel_std_px,
                    params.floor_z_m + params.object_height_m,
                )
            });
            let at_border = at_border(&detection.bbox, camera, params);
            let (status, point) = match (&pose, floor.flatten()) {
                (None, _) => (ObservationStatus::NoPose, None),
                (Some(_), None) => (ObservationStatus::NoFloor, None),
                (Some(pose), Some(point)) => {
                    let status = if pose.horizontal_std_m() > params.max_position_std_m
                        || pose.yaw_std_rad() > params.max_yaw_std_deg.to_radians()
                    {
                        ObservationStatus::PoseUncertain
                    } else if at_border {
                        ObservationStatus::AtBorder
                    } else if point.range_m > params.max_range_m {
                        ObservationStatus::BeyondRange
                    } else if track.confirmed {
                        ObservationStatus::Mapped
                    } else {
                        ObservationStatus::AwaitingConfirmation
                    };
                    (status, Some(point))
                }
            };
            if let Some(point) = &point {
                self.last_floor_point.insert(
                    track.track_id,
                    Point3::new(point.xy.x, point.xy.y, params.floor_z_m + params.object_height_m),
                );
                let observation = FloorObservation {
                    stamp_secs,
                    track_id: Some(track.track_id),
                    class_id: detection.class_id,
                    score: detection.score,
                    xy: [point.xy.x, point.xy.y],
                    covariance: [
                        point.covariance[(0, 0)],
                        point.covariance[(0, 1)],
                        point.covariance[(1, 0)],
                        point.covariance[(1, 1)],
                    ],
                };
                // The paper's map takes every projection as it comes.
                self.nearest.add(&observation);
                match status {
                    ObservationStatus::Mapped => {
                        for held in self.pending.remove(&track.track_id).unwrap_or_default() {
                            self.fused.add(held);
                        }
                        self.fused.add(observation);
                    }
                    ObservationStatus::AwaitingConfirmation => {
                        self.pending.entry(track.track_id).or_default().push(observation)
                    }
                    _ => {}
                }
            }
            match status {
                ObservationStatus::Mapped | ObservationStatus::AwaitingConfirmation => self.counts.mapped += 1,
                ObservationStatus::PoseUncertain => self.counts.pose_uncertain += 1,
                _ => self.counts.unusable += 1,
            }
            observations.push(ObservationEvent {
                detection: index,
                track_id: track.track_id,
                xy: point.map(|p| [p.xy.x, p.xy.y]),
                status,
            });
        }
        // Tracks that died unconfirmed take their held observations with them.
        self.pending.retain(|id, _| tracks.iter().any(|t| t.track_id == *id));
        self.last_floor_point.retain(|id, _| tracks.iter().any(|t| t.track_id == *id));
        DetectionEvent {
            stamp_secs,
            width: camera.width,
            height: camera.height,
            tilt_deg,
            detections,
            tracks,
            observations,
            camera: camera.clone(),
            base_from_optical: *base_from_optical,
            world_from_camera: pose.map(|p| p.isometry() * base_from_optical),
        }
    }
}

/// A box's centre in pixel-centre coordinates (box edges are pixel edges).
pub(crate) fn box_centre(bbox: &[f64; 4]) -> Point2<f64> {
    let [x0, y0, x1, y1] = *bbox;
    Point2::new((x0 + x1) / 2.0 - 0.5, (y0 + y1) / 2.0 - 0.5)
}

/// Whether the box is within the profile's margin of the image border (a
/// cut box's centre is not the object's).
pub(crate) fn at_border(bbox: &[f64; 4], camera: &PinholeCamera, params: &MappingParams) -> bool {
    let m = params.border_margin_px;
    let [x0, y0, x1, y1] = *bbox;
    x0 < m || y0 < m || x1 > camera.width as f64 - m || y1 > camera.height as f64 - m
}

/// The filter's pose at `stamp_secs`: its state moved there by the motion
/// model (at most half a second), with the covariance of its last cycle.
fn pose_at(filter: &Filter, stamp_secs: f64) -> Option<UncertainPose> {
    if !filter.is_initialized() {
        return None;
    }
    let dt = filter.last_measurement_secs().map_or(0.0, |t| (stamp_secs - t).clamp(-0.5, 0.5));
    let state = transition(filter.state(), dt);
    let mean = Vector6::new(state[X], state[Y], state[Z], state[ROLL], state[PITCH], state[YAW]);
    let covariance: Matrix6<f64> = filter.covariance().fixed_view::<6, 6>(0, 0).into_owned();
    mean.iter().all(|v| v.is_finite()).then_some(UncertainPose { mean, covariance })
}
