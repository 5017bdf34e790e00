//! What a replay can work out because it has the whole recording, which the
//! filter running live could not: the IMU's yaw offset from the recording
//! itself, the trajectory smoothed with the measurements after each instant
//! (the engine's [`Replay::smoothed`]), and the final litter map from that
//! trajectory, every item triangulated from all its views and the floor's
//! height measured, not assumed.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use nalgebra::{Complex, Matrix6, Point3, Vector6};

use super::channels::ChannelDecoders;
use super::engine::{FixStatus, FrameCaches, FrameDetections, ReplayEngine, ReplayWork};
use super::error::PipelineError;
use super::litter::{at_border, box_centre, ObservationStatus};
use super::profile::Profile;
use super::profile::TrajectoryChoice;
use super::replay::{FinalMap, ItemHeight, Replay, YawOffsetReport, YawOffsetSource};
use super::setup::Setup;
use crate::detect::Detector;
use crate::ekf::filter::{index::*, wrap_angle};
use crate::ekf::node::FilteredState;
use crate::imu_track::ImuDisplacement;
use crate::mapping::triangulation::{estimate_floor, triangulate, FloorSample, Ray};
use crate::mapping::{project_to_plane, FloorObservation, TrackFusionMap, UncertainPose};
use crate::recording::{ByteSource, Recording};
use crate::yaw_offset::{estimate_yaw_offset, PositionFix, YawOffsetEstimate};

/// An estimate looser than this is not applied (the profile's value, or 0,
/// stays), degrees.
pub const MAX_APPLIED_YAW_STD_DEG: f64 = 2.0;

/// The least spread of items' heights about the floor's, metres: items of
/// one class differ by about this much in the height their box centre shows.
pub const MIN_ITEM_HEIGHT_STD_M: f64 = 0.005;

/// The overhead fixes the replay handed to the filter.
fn used_fixes(replay: &Replay) -> Vec<PositionFix> {
    replay
        .fixes
        .iter()
        .filter(|f| f.status == FixStatus::Used)
        .filter_map(|f| f.position_m.map(|(x, y)| PositionFix { stamp_secs: f.stamp_secs, xy: [x, y] }))
        .collect()
}

/// The IMU's yaw offset estimated from a replay's used overhead fixes and its IMU samples.
pub fn estimate_from_replay(replay: &Replay) -> Option<YawOffsetEstimate> {
    estimate_yaw_offset(&replay.imu, &used_fixes(replay))
}

/// Stretches without overhead fixes at least this long are bridged, seconds.
pub const MIN_BRIDGED_GAP_SECS: f64 = 1.0;
/// The smoothed track on each side of a gap that anchors the bridge, seconds.
const BRIDGE_ANCHOR_SECS: f64 = 1.0;

/// Bridges the stretches without overhead fixes (the ROV out of the
/// camera's view) with the IMU's integrated track: returns the gaps bridged
/// (start, end stamps).
///
/// The lab's filter does not fuse the accelerometer, so inside a gap its
/// estimate (and the smoother's, which knows only where the ROV left and
/// came back) follows the constant-acceleration model: it cannot see an
/// excursion out and back. The IMU's track `d(t)`, turned into the pool
/// frame by the applied yaw offset, does, but drifts. So the horizontal
/// position in the gap becomes `d(t) + r(t)`, where `r = smoothed - d` is
/// known on both sides (where the fixes hold the smoothed track) and varies
/// slowly (the start position, velocity and the accelerometer bias'
/// drift): `r` is fitted by a line over a second on each side and joined
/// across the gap by a cubic Hermite with those values and slopes. Gaps
/// without IMU samples throughout keep the smoother's estimate.
pub fn bridge_gaps(
    smoothed: &mut [FilteredState],
    fixes: &[PositionFix],
    imu: &[crate::imu_track::ImuSample],
    yaw_offset_deg: f64,
) -> Vec<(f64, f64)> {
    let mut stamps: Vec<f64> = fixes.iter().map(|f| f.stamp_secs).filter(|t| t.is_finite()).collect();
    stamps.sort_by(f64::total_cmp);
    let gaps: Vec<(f64, f64)> =
        stamps.windows(2).filter(|w| w[1] - w[0] >= MIN_BRIDGED_GAP_SECS).map(|w| (w[0], w[1])).collect();
    if gaps.is_empty() {
        return gaps;
    }
    let track = ImuDisplacement::integrate(imu);
    // Pool = IMU world turned by -offset (the offset is the IMU's yaw minus the pool's).
    let pool_from_imu = Complex::from_polar(1.0, -yaw_offset_deg.to_radians());
    let mut bridged = Vec::new();
    for (start, end) in gaps {
        let Some((_, stretch)) = track.at(start) else { continue };
        let residual = |s: &FilteredState| -> Option<(f64, Complex<f64>)> {
            let ([d, _], k) = track.at(s.stamp_secs)?;
            (k == stretch).then(|| (s.stamp_secs, Complex::new(s.state[X], s.state[Y]) - pool_from_imu * d))
        };
        let side = |from: f64, to: f64| -> Vec<(f64, Complex<f64>)> {
            smoothed.iter().filter(|s| s.stamp_secs >= from && s.stamp_secs <= to).filter_map(residual).collect()
        };
        let (before, after) = (side(start - BRIDGE_ANCHOR_SECS, start), side(end, end + BRIDGE_ANCHOR_SECS));
        let (Some(a), Some(b)) = (line_at(&before, start), line_at(&after, end)) else { continue };
        let inside: Vec<usize> =
            (0..smoothed.len()).filter(|&k| smoothed[k].stamp_secs > start && smoothed[k].stamp_secs < end).collect();
        let mut updates = Vec::with_capacity(inside.len());
        for &k in &inside {
            let Some(([d, _], s)) = track.at(smoothed[k].stamp_secs) else { break };
            if s != stretch {
                break;
            }
            let span = end - start;
            let u = (smoothed[k].stamp_secs - start) / span;
            let (h00, h10, h01, h11) = (
                2.0 * u.powi(3) - 3.0 * u * u + 1.0,
                u.powi(3) - 2.0 * u * u + u,
                -2.0 * u.powi(3) + 3.0 * u * u,
                u.powi(3) - u * u,
            );
            let r = a.0 * h00 + a.1 * (h10 * span) + b.0 * h01 + b.1 * (h11 * span);
            updates.push((k, pool_from_imu * d + r));
        }
        if updates.len() != inside.len() {
            continue; // the IMU does not cover the whole gap
        }
        for (k, p) in updates {
            smoothed[k].state[X] = p.re;
            smoothed[k].state[Y] = p.im;
        }
        bridged.push((start, end));
    }
    bridged
}

/// The least-squares line through `(t, value)` samples: its value and slope at `at`.
fn line_at(samples: &[(f64, Complex<f64>)], at: f64) -> Option<(Complex<f64>, Complex<f64>)> {
    if samples.len() < 3 {
        return None;
    }
    let n = samples.len() as f64;
    let t_mean = samples.iter().map(|s| s.0).sum::<f64>() / n;
    let v_mean = samples.iter().map(|s| s.1).sum::<Complex<f64>>() / n;
    let tt: f64 = samples.iter().map(|s| (s.0 - t_mean).powi(2)).sum();
    if tt <= 0.0 {
        return None;
    }
    let slope = samples.iter().map(|s| (s.1 - v_mean) * (s.0 - t_mean)).sum::<Complex<f64>>() / tt;
    Some((v_mean + slope * (at - t_mean), slope))
}

/// The whole replay: with the profile's yaw offset unset, a pose-only pass
/// first estimates it from the recording and the replay applies it (a
/// profile value is applied as given and checked against the recording);
/// then the replay with the detector, smoothing and the final map. What
/// `reuse` holds is not computed again, and the replay decodes and segments
/// each overhead frame once: the survey's segmentations are the replay's.
/// `progress(done, total)` in log-time nanoseconds over both passes.
pub fn replay_whole(
    recording: &Recording,
    source: &mut dyn ByteSource,
    decoders: &ChannelDecoders,
    setup: Arc<Setup>,
    detector: Option<Arc<Detector>>,
    reuse: FrameCaches,
    progress: &mut dyn FnMut(u64, u64),
) -> Replay {
    let FrameCaches { detections, mut segmentations } = reuse;
    let mut survey_work = ReplayWork::default();
    let span = recording.end_nanos.saturating_sub(recording.start_nanos).max(1);
    let given = setup.profile.imu.yaw_offset_deg;
    let survey = given.is_none() && setup.roles.imu.is_some() && setup.roles.overhead_image.is_some();
    let mut setup = setup;
    let mut report = YawOffsetReport::applied(&setup);
    let mut notes = Vec::new();
    if survey {
        // The survey: the pose stages alone, a third of the bar.
        let mut pose_engine = ReplayEngine::with_decoders(recording, setup.clone(), decoders.clone());
        pose_engine.reuse_segmentations(std::mem::take(&mut segmentations));
        let mut pose_only = pose_engine.replay_all(source, &mut |done, _| progress(done / 3, span));
        segmentations = std::mem::take(&mut pose_only.segmentation_cache);
        survey_work = pose_only.work;
        report.estimate = estimate_from_replay(&pose_only);
        match report.estimate {
            Some(e) if e.std_deg <= MAX_APPLIED_YAW_STD_DEG => {
                setup = Arc::new(setup.with_imu_yaw_offset(e.offset_deg));
                report.applied_deg = e.offset_deg;
                report.source = YawOffsetSource::Estimated;
            }
            estimate => notes.push(format!(
                "imu.yaw_offset_deg is unset and the recording does not determine it ({}): 0° applied; \
                 set it in the profile",
                match estimate {
                    Some(e) => format!("{:.1}° ± {:.1}° from {} windows of fixes", e.offset_deg, e.std_deg, e.windows),
                    None => "too few overhead fixes with IMU samples while the ROV accelerated".into(),
                }
            )),
        }
    }
    let mut engine = ReplayEngine::with_decoders(recording, setup.clone(), decoders.clone());
    engine.reuse_segmentations(segmentations);
    if let Some(detector) = detector {
        engine.set_detector(detector);
        engine.reuse_detections(detections);
    }
    let offset = if survey { span / 3 } else { 0 };
    let scale = |done: u64| offset + (u128::from(done) * u128::from(span - offset) / u128::from(span)) as u64;
    let mut replay = engine.replay_all(source, &mut |done, _| progress(scale(done), span));
    if let Some(given) = given {
        report.estimate = estimate_from_replay(&replay);
        if let Some(e) = report.estimate {
            let difference = wrap_angle((given - e.offset_deg).to_radians()).to_degrees();
            if difference.abs() > (3.0 * e.std_deg).max(2.0) {
                notes.push(format!(
                    "imu.yaw_offset_deg = {given}° disagrees with the recording, which says {:.1}° ± {:.1}° \
                     (overhead fixes against the IMU's accelerations, {} windows): unset it to apply the estimate",
                    e.offset_deg, e.std_deg, e.windows
                ));
            }
        }
    }
    replay.warnings.extend(notes);
    replay.work += survey_work;
    let fixes = used_fixes(&replay);
    replay.bridged_gaps = bridge_gaps(&mut replay.smoothed, &fixes, &replay.imu, report.applied_deg);
    replay.yaw_offset = report;
    replay.final_map = final_map(&replay, &setup);
    replay
}

/// One usable observation of a confirmed track, with its pose.
struct TrackView {
    stamp_secs: f64,
    frame: usize,
    detection: usize,
    pose: UncertainPose,
    ray: Ray,
}

/// Builds the final map from the replay's frames and the profile's chosen
/// trajectory. Each detection of a confirmed track that the live map used,
/// held, or refused for the filter's pose uncertainty, is looked at again
/// with the chosen trajectory's pose (and refused if that too is uncertain,
/// at the border or beyond range). Every track is triangulated from its
/// rays; the tracks' heights give the floor's; each track's observations
/// are projected to its height (triangulated with the floor as a prior) and
/// fused as the live map fuses them.
pub fn final_map(replay: &Replay, setup: &Setup) -> FinalMap {
    let params = &setup.profile.mapping;
    let trajectory = match params.trajectory {
        TrajectoryChoice::Smoothed if replay.smoothed.len() == replay.trajectory.len() => &replay.smoothed,
        _ => &replay.trajectory,
    };
    let confirmed: BTreeSet<u64> = replay
        .frames
        .iter()
        .flat_map(|f| &f.observations)
        .filter(|o| o.status == ObservationStatus::Mapped)
        .map(|o| o.track_id)
        .collect();
    let prior_plane = params.floor_z_m + params.object_height_m;
    let mut tracks: BTreeMap<u64, Vec<TrackView>> = BTreeMap::new();
    for (index, frame) in replay.frames.iter().enumerate() {
        for o in &frame.observations {
            let reconsidered = matches!(
                o.status,
                ObservationStatus::Mapped | ObservationStatus::AwaitingConfirmation | ObservationStatus::PoseUncertain
            );
            if !(reconsidered && confirmed.contains(&o.track_id)) {
                continue;
            }
            let Some(pose) = pose_at(trajectory, frame.stamp_secs) else { continue };
            if pose.horizontal_std_m() > params.max_position_std_m
                || pose.yaw_std_rad() > params.max_yaw_std_deg.to_radians()
                || at_border(&frame.detections[o.detection].bbox, &frame.camera, params)
            {
                continue;
            }
            let centre = box_centre(&frame.detections[o.detection].bbox);
            let world_from_camera = pose.isometry() * frame.base_from_optical;
            let Some(direction) = frame.camera.unproject(centre) else { continue };
            let origin = Point3::from(world_from_camera.translation.vector);
            let ray = Ray {
                origin,
                direction: world_from_camera.rotation * direction,
                angle_std_rad: ((params.pixel_std_px / frame.camera.fx).powi(2)
                    + pose.covariance[(3, 3)].max(pose.covariance[(4, 4)]).max(pose.covariance[(5, 5)]))
                .sqrt(),
                origin_std_m: pose.horizontal_std_m(),
            };
            // The range check at the profile's floor, as the live map makes it.
            let range = (prior_plane - origin.z) / ray.direction.z;
            if !(range.is_finite() && range > 0.0 && range <= params.max_range_m) {
                continue;
            }
            tracks.entry(o.track_id).or_default().push(TrackView {
                stamp_secs: frame.stamp_secs,
                frame: index,
                detection: o.detection,
                pose,
                ray,
            });
        }
    }
    let start = |views: &[TrackView]| {
        let v = &views[views.len() / 2];
        let range = (prior_plane - v.ray.origin.z) / v.ray.direction.z;
        v.ray.origin + v.ray.direction.as_ref() * range
    };
    let min_rays = params.fusion.min_observations.max(2);
    let items: Vec<ItemHeight> = tracks
        .iter()
        .filter(|(_, views)| views.len() >= min_rays)
        .filter_map(|(id, views)| {
            let rays: Vec<Ray> = views.iter().map(|v| v.ray).collect();
            let t = triangulate(&rays, None, start(views))?;
            Some(ItemHeight {
                track_id: *id,
                xy: [t.point[0], t.point[1]],
                z_m: t.point[2],
                z_std_m: t.z_std_m(),
                rays: t.rays,
            })
        })
        .collect();
    let heights: Vec<FloorSample> =
        items.iter().map(|i| FloorSample { xy: i.xy, z_m: i.z_m - params.object_height_m, std_m: i.z_std_m }).collect();
    let floor = estimate_floor(&heights, params.floor_z_m, params.floor_prior_std_m);
    // Items sit within the floor's unevenness of its plane (a floor
    // measured from all items is far better known than any one item's).
    let unevenness = params.item_height_std_m.unwrap_or(floor.unevenness_std_m.max(MIN_ITEM_HEIGHT_STD_M));
    let item_prior = |xy: Point3<f64>| {
        let (z, std) = floor.height_at(xy.x, xy.y);
        (z + params.object_height_m, (unevenness.powi(2) + std.powi(2)).sqrt())
    };
    let mut fused = TrackFusionMap::new(params.fusion.clone());
    for (id, views) in &tracks {
        let rays: Vec<Ray> = views.iter().map(|v| v.ray).collect();
        // Where the item is, for the floor's height under it: its own
        // triangulation, else the planar projection.
        let at = items
            .iter()
            .find(|i| i.track_id == *id)
            .map_or_else(|| start(views), |i| Point3::new(i.xy[0], i.xy[1], i.z_m));
        let prior = item_prior(at);
        let height = triangulate(&rays, Some(prior), start(views)).map_or(prior.0, |t| t.point[2]);
        for v in views {
            let frame = &replay.frames[v.frame];
            let detection = &frame.detections[v.detection];
            let centre = box_centre(&detection.bbox);
            let Some(point) =
                project_to_plane(&frame.camera, &frame.base_from_optical, &v.pose, centre, params.pixel_std_px, height)
            else {
                continue;
            };
            let c = point.covariance;
            fused.add(FloorObservation {
                stamp_secs: v.stamp_secs,
                track_id: Some(*id),
                class_id: detection.class_id,
                score: detection.score,
                xy: [point.xy.x, point.xy.y],
                covariance: [c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]],
            });
        }
    }
    FinalMap { trajectory: Some(params.trajectory), objects: fused.objects(), floor: Some(floor), items }
}

/// The trajectory's pose at `stamp_secs`: interpolated between the states
/// around it (angles the short way), with the nearer state's covariance;
/// `None` farther than half a second outside it.
pub fn pose_at(trajectory: &[FilteredState], stamp_secs: f64) -> Option<UncertainPose> {
    let i = trajectory.partition_point(|s| s.stamp_secs < stamp_secs);
    let (before, after) = match (i.checked_sub(1).and_then(|k| trajectory.get(k)), trajectory.get(i)) {
        (Some(b), Some(a)) => (b, a),
        (Some(only), None) | (None, Some(only)) => {
            if (only.stamp_secs - stamp_secs).abs() > 0.5 {
                return None;
            }
            (only, only)
        }
        (None, None) => return None,
    };
    let span = after.stamp_secs - before.stamp_secs;
    let w = if span > 0.0 { ((stamp_secs - before.stamp_secs) / span).clamp(0.0, 1.0) } else { 0.0 };
    let mut mean = Vector6::zeros();
    for (k, member) in [X, Y, Z, ROLL, PITCH, YAW].into_iter().enumerate() {
        let (a, b) = (before.state[member], after.state[member]);
        mean[k] = if k >= 3 { wrap_angle(a + w * wrap_angle(b - a)) } else { a + w * (b - a) };
    }
    let nearer = if w < 0.5 { before } else { after };
    let covariance: Matrix6<f64> = nearer.covariance.block::<6>(X);
    mean.iter().all(|v| v.is_finite()).then_some(UncertainPose { mean, covariance })
}

/// Replays the whole recording through the pose pipeline. `progress` gets
/// `(log time done, log time total)` in nanoseconds.
pub fn replay_pose(
    recording: &Recording,
    source: &mut dyn ByteSource,
    profile: Profile,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Replay, PipelineError> {
    replay(recording, source, profile, None, progress)
}

/// Replays the whole recording through the whole pipeline: the pose, and
/// with a `detector` the litter detections, tracks and maps.
pub fn replay(
    recording: &Recording,
    source: &mut dyn ByteSource,
    profile: Profile,
    detector: Option<Arc<Detector>>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Replay, PipelineError> {
    replay_reusing(recording, source, profile, detector, BTreeMap::new(), progress)
}

/// [`replay`], reusing the detections of an earlier replay with the same
/// detector and detection thresholds (its [`Replay::detection_cache`]).
pub fn replay_reusing(
    recording: &Recording,
    source: &mut dyn ByteSource,
    profile: Profile,
    detector: Option<Arc<Detector>>,
    detections: BTreeMap<u64, Arc<FrameDetections>>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Replay, PipelineError> {
    let setup = Arc::new(Setup::read(recording, source, profile)?);
    let decoders = ChannelDecoders::new(recording);
    let reuse = FrameCaches { detections, ..FrameCaches::default() };
    Ok(replay_whole(recording, source, &decoders, setup, detector, reuse, progress))
}
