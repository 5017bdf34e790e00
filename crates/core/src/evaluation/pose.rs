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

/// RMSE of `trajectory` against every ground-truth sample it covers, skipping
/// the first `settle_secs` of the trajectory (the filter converging).
pub fn pose_rmse(trajectory: &[FilteredState], truth: &[PoseSample], settle_secs: f64) -> PoseRmse {
    let Some(first) = trajectory.first() else { return PoseRmse::default() };
    let mut sums = [0.0; 4];
    let mut n = 0usize;
    let mut max_horizontal: f64 = 0.0;
    for t in truth.iter().filter(|t| t.stamp_secs >= first.stamp_secs + settle_secs) {
        let Some(est) = interpolate(trajectory, t.stamp_secs) else { continue };
        let e = [est[0] - t.position[0], est[1] - t.position[1], est[2] - t.position[2], wrap_angle(est[3] - t.rpy[2])];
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::filter::{StateMatrix, StateVector};

    fn state(t: f64, x: f64, yaw: f64) -> FilteredState {
        let mut s = StateVector::zeros();
        s[X] = x;
        s[YAW] = yaw;
        FilteredState { stamp_secs: t, state: s, covariance: StateMatrix::identity() }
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
    use crate::ekf::filter::{StateMatrix, StateVector};

    #[test]
    fn checkpoints_are_compared_with_the_interpolated_trajectory() {
        let state = |t: f64, x: f64| {
            let mut s = StateVector::zeros();
            s[X] = x;
            s[Y] = 2.0 * x;
            FilteredState { stamp_secs: t, state: s, covariance: StateMatrix::identity() }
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
