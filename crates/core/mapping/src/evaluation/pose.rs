//! How good a pose estimate is: RMSE against ground truth.

use crate::ekf::filter::{index::*, wrap_angle};
use crate::ekf::node::FilteredState;

/// A pose sample (ground truth, or a check point).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseSample {
    /// Stamp, seconds.
    pub stamp_secs: f64,
    /// Position, metres.
    pub position: [f64; 3],
    /// Roll, pitch, yaw, radians.
    pub rpy: [f64; 3],
}

/// Root-mean-square errors of an estimated trajectory.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PoseRmse {
    /// Ground-truth samples compared.
    pub samples: usize,
    /// RMSE in x, metres.
    pub x_m: f64,
    /// RMSE in y, metres.
    pub y_m: f64,
    /// RMSE in z, metres.
    pub z_m: f64,
    /// RMSE of yaw, radians.
    pub yaw_rad: f64,
    /// Largest horizontal error, metres.
    pub max_horizontal_m: f64,
}

/// The estimate at `stamp`, interpolated linearly between the filter outputs
/// around it (yaw the short way round); `None` outside the trajectory.
pub fn interpolate(trajectory: &[FilteredState], stamp_secs: f64) -> Option<[f64; 4]> {
    let i = trajectory.partition_point(|s| s.stamp_secs < stamp_secs);
    let after = trajectory.get(i)?;
    if i == 0 {
        return (after.stamp_secs == stamp_secs)
            .then(|| [after.state[X], after.state[Y], after.state[Z], after.state[YAW]]);
    }
    let before = &trajectory[i - 1];
    let span = after.stamp_secs - before.stamp_secs;
    let w = if span > 0.0 { (stamp_secs - before.stamp_secs) / span } else { 1.0 };
    let lerp = |k: usize| before.state[k] + w * (after.state[k] - before.state[k]);
    let yaw = wrap_angle(before.state[YAW] + w * wrap_angle(after.state[YAW] - before.state[YAW]));
    Some([lerp(X), lerp(Y), lerp(Z), yaw])
}

/// The estimate minus the ground truth at each ground-truth sample the
/// trajectory covers (the estimate interpolated there, [`interpolate`]):
/// `[stamp, x, y, z, yaw]` (metres, radians; yaw wrapped to (-π, π]). What
/// [`pose_rmse`] averages, and what a viewer plots as residuals.
pub fn pose_residuals(trajectory: &[FilteredState], truth: &[PoseSample]) -> Vec<[f64; 5]> {
    truth
        .iter()
        .filter_map(|t| {
            let est = interpolate(trajectory, t.stamp_secs)?;
            Some([
                t.stamp_secs,
                est[0] - t.position[0],
                est[1] - t.position[1],
                est[2] - t.position[2],
                wrap_angle(est[3] - t.rpy[2]),
            ])
        })
        .collect()
}

/// RMSE of `trajectory` against every ground-truth sample it covers, skipping
/// the first `settle_secs` of the trajectory (the filter converging).
pub fn pose_rmse(trajectory: &[FilteredState], truth: &[PoseSample], settle_secs: f64) -> PoseRmse {
    let Some(first) = trajectory.first() else { return PoseRmse::default() };
    let mut sums = [0.0; 4];
    let mut n = 0usize;
    let mut max_horizontal: f64 = 0.0;
    for [t, e @ ..] in pose_residuals(trajectory, truth) {
        if t < first.stamp_secs + settle_secs {
            continue;
        }
        for k in 0..4 {
            sums[k] += e[k] * e[k];
        }
        max_horizontal = max_horizontal.max(e[0].hypot(e[1]));
        n += 1;
    }
    if n == 0 {
        return PoseRmse::default();
    }
    let rms = |s: f64| (s / n as f64).sqrt();
    PoseRmse {
        samples: n,
        x_m: rms(sums[0]),
        y_m: rms(sums[1]),
        z_m: rms(sums[2]),
        yaw_rad: rms(sums[3]),
        max_horizontal_m: max_horizontal,
    }
}

/// The largest stamp difference `evo_ape` pairs poses across by default, seconds.
pub const EVO_MAX_DIFF_SECS: f64 = 0.01;

/// Absolute position error as `evo_ape tum REF EST` computes it with its
/// defaults: poses paired by nearest stamp within [`EVO_MAX_DIFF_SECS`], no
/// alignment, no settling skip, the 3D translation error.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct NearestStampApe {
    /// Pairs compared.
    pub pairs: usize,
    /// RMSE of the 3D position error, metres.
    pub rmse_m: f64,
    /// Mean of the 3D position error, metres.
    pub mean_m: f64,
    /// Largest 3D position error, metres.
    pub max_m: f64,
}

/// A stamp as the TUM file states it (nine decimals), so that pairing here
/// decides each borderline pair as `evo` does reading the file.
pub fn tum_stamp(stamp_secs: f64) -> f64 {
    format!("{stamp_secs:.9}").parse().unwrap_or(stamp_secs)
}

/// evo's association (`evo.core.sync.matching_time_indices`): every stamp of
/// the trajectory with fewer poses (the estimate on a tie) takes the nearest
/// stamp of the other if it is within `max_diff_secs`, the earlier one on an
/// exact tie. Both lists sorted; returns index pairs `(short, long)`.
fn nearest_stamp_pairs(short: &[f64], long: &[f64], max_diff_secs: f64) -> Vec<(usize, usize)> {
    let (Some(&first), Some(&last)) = (long.first(), long.last()) else { return Vec::new() };
    let mut pairs = Vec::new();
    for (i, &t) in short.iter().enumerate() {
        if t < first - max_diff_secs || t > last + max_diff_secs {
            continue;
        }
        let upper = long.partition_point(|&s| s <= t).min(long.len() - 1);
        let diff_upper = long[upper] - t;
        let diff_lower = if upper > 0 { t - long[upper - 1] } else { f64::INFINITY };
        if diff_upper <= max_diff_secs && diff_upper < diff_lower {
            pairs.push((i, upper));
        } else if diff_lower <= max_diff_secs && diff_lower <= diff_upper {
            pairs.push((i, upper - 1));
        }
    }
    pairs
}

/// [`NearestStampApe`] of `trajectory` against `truth`, on the stamps their
/// TUM files state.
pub fn ape_nearest_stamp(trajectory: &[FilteredState], truth: &[PoseSample], max_diff_secs: f64) -> NearestStampApe {
    let estimate: Vec<f64> = trajectory.iter().map(|s| tum_stamp(s.stamp_secs)).collect();
    let reference: Vec<f64> = truth.iter().map(|s| tum_stamp(s.stamp_secs)).collect();
    let estimate_is_short = reference.len() >= estimate.len();
    let pairs = if estimate_is_short {
        nearest_stamp_pairs(&estimate, &reference, max_diff_secs)
    } else {
        nearest_stamp_pairs(&reference, &estimate, max_diff_secs).into_iter().map(|(r, e)| (e, r)).collect()
    };
    let errors: Vec<f64> = pairs
        .iter()
        .map(|&(e, r)| {
            let (s, t) = (&trajectory[e].state, &truth[r].position);
            ((s[X] - t[0]).powi(2) + (s[Y] - t[1]).powi(2) + (s[Z] - t[2]).powi(2)).sqrt()
        })
        .collect();
    if errors.is_empty() {
        return NearestStampApe::default();
    }
    let n = errors.len() as f64;
    NearestStampApe {
        pairs: errors.len(),
        rmse_m: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        mean_m: errors.iter().sum::<f64>() / n,
        max_m: errors.iter().copied().fold(0.0, f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::filter::StateVector;
    use crate::ekf::packed_covariance::PackedCovariance;

    fn state(t: f64, x: f64, yaw: f64) -> FilteredState {
        let mut s = StateVector::zeros();
        s[X] = x;
        s[YAW] = yaw;
        FilteredState { stamp_secs: t, state: s, covariance: PackedCovariance::identity() }
    }

    #[test]
    fn interpolation_is_linear_and_takes_yaw_the_short_way() {
        let traj = [state(0.0, 0.0, 3.0), state(1.0, 2.0, -3.0)];
        let mid = interpolate(&traj, 0.5).expect("inside");
        assert!((mid[0] - 1.0).abs() < 1e-12);
        // 3.0 -> -3.0 the short way passes through pi.
        assert!((mid[3].abs() - std::f64::consts::PI).abs() < 1e-9, "{}", mid[3]);
        assert!(interpolate(&traj, 1.5).is_none() && interpolate(&traj, -0.1).is_none());
    }

    #[test]
    fn rmse_of_a_constant_offset_is_the_offset() {
        let traj: Vec<_> = (0..100).map(|i| state(i as f64 * 0.1, i as f64 * 0.01 + 0.03, 0.0)).collect();
        let truth: Vec<_> = (0..50)
            .map(|i| PoseSample { stamp_secs: i as f64 * 0.17, position: [i as f64 * 0.017, 0.0, 0.0], rpy: [0.0; 3] })
            .collect();
        let rmse = pose_rmse(&traj, &truth, 0.0);
        assert!((rmse.x_m - 0.03).abs() < 1e-9, "{rmse:?}");
        assert!(rmse.y_m == 0.0 && rmse.samples > 40);
    }

    #[test]
    fn evo_pairs_nearest_stamps_within_the_gap_and_prefers_the_earlier_on_a_tie() {
        let long = [0.0, 0.02, 0.04, 0.06];
        // 0.01 ties between 0.0 and 0.02 exactly: the earlier; 0.1 is too far; -0.005 takes 0.0.
        let pairs = nearest_stamp_pairs(&[-0.005, 0.01, 0.031, 0.05, 0.1], &long, 0.01);
        assert_eq!(pairs, [(0, 0), (1, 0), (2, 2), (3, 3)]);
        assert!(nearest_stamp_pairs(&[0.5], &long, 0.01).is_empty());
    }

    #[test]
    fn evo_ape_of_a_constant_offset() {
        let traj: Vec<_> = (0..10).map(|i| state(i as f64 * 0.1, 0.05, 0.0)).collect();
        let truth: Vec<_> = (0..50)
            .map(|i| PoseSample { stamp_secs: i as f64 * 0.02 + 0.003, position: [0.0, 0.0, 0.0], rpy: [0.0; 3] })
            .collect();
        let ape = ape_nearest_stamp(&traj, &truth, EVO_MAX_DIFF_SECS);
        assert_eq!(ape.pairs, 10);
        assert!((ape.rmse_m - 0.05).abs() < 1e-12 && (ape.max_m - 0.05).abs() < 1e-12);
    }
}

/// Where the user says the ROV's base_link was at an instant (the paper's
/// tank-corner check points; the page's "ROV position" labels).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// Instant, seconds (the trajectory's clock: header stamps).
    pub stamp_secs: f64,
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
}

/// The trajectory against check points.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct CheckpointRmse {
    /// Check points inside the trajectory's time span, compared.
    pub points: usize,
    /// RMSE in x, metres (NaN without points).
    pub x_m: f64,
    /// RMSE in y, metres.
    pub y_m: f64,
    /// Per point: stamp, estimate x, estimate y, dx, dy (estimate - truth), metres.
    pub errors: Vec<[f64; 5]>,
    /// Check points outside the trajectory's time span (not compared).
    pub outside: usize,
}

/// Compares the interpolated trajectory with each check point.
pub fn checkpoint_rmse(trajectory: &[FilteredState], points: &[Checkpoint]) -> CheckpointRmse {
    let mut out = CheckpointRmse::default();
    let mut sums = [0.0; 2];
    for p in points {
        match interpolate(trajectory, p.stamp_secs) {
            Some(e) => {
                let (dx, dy) = (e[0] - p.x, e[1] - p.y);
                sums[0] += dx * dx;
                sums[1] += dy * dy;
                out.errors.push([p.stamp_secs, e[0], e[1], dx, dy]);
            }
            None => out.outside += 1,
        }
    }
    out.points = out.errors.len();
    let n = out.points as f64;
    (out.x_m, out.y_m) = ((sums[0] / n).sqrt(), (sums[1] / n).sqrt());
    out
}

#[cfg(test)]
mod checkpoint_tests {
    use super::*;
    use crate::ekf::filter::StateVector;
    use crate::ekf::packed_covariance::PackedCovariance;

    #[test]
    fn checkpoints_are_compared_with_the_interpolated_trajectory() {
        let state = |t: f64, x: f64| {
            let mut s = StateVector::zeros();
            s[X] = x;
            s[Y] = 2.0 * x;
            FilteredState { stamp_secs: t, state: s, covariance: PackedCovariance::identity() }
        };
        let trajectory = [state(0.0, 0.0), state(1.0, 1.0), state(2.0, 1.0)];
        let points = [
            Checkpoint { stamp_secs: 0.5, x: 0.6, y: 1.0 }, // estimate (0.5, 1.0): dx -0.1, dy 0
            Checkpoint { stamp_secs: 1.5, x: 1.0, y: 2.3 }, // estimate (1.0, 2.0): dx 0, dy -0.3
            Checkpoint { stamp_secs: 9.0, x: 0.0, y: 0.0 }, // outside
        ];
        let r = checkpoint_rmse(&trajectory, &points);
        assert_eq!((r.points, r.outside), (2, 1));
        assert!((r.x_m - (0.01f64 / 2.0).sqrt()).abs() < 1e-12, "{}", r.x_m);
        assert!((r.y_m - (0.09f64 / 2.0).sqrt()).abs() < 1e-12, "{}", r.y_m);
        assert!((r.errors[1][4] + 0.3).abs() < 1e-12);
    }
}
