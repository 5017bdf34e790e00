//! The IMU's yaw offset estimated from the recording: the rotation about the
//! vertical between the IMU's own yaw reference (magnetic north, or wherever
//! its firmware started) and the pool frame the overhead camera measures in.
//!
//! The overhead camera sees the ROV's position, not its heading, so the
//! offset cannot be read off one frame. But the IMU's accelerations, turned
//! into its world frame by its own orientation and integrated twice, must
//! trace the same path as the overhead fixes, turned by the offset. Over
//! short windows (a few seconds, so the accelerometer's bias and the
//! integration's drift stay small), the fixes `p(t)` and the IMU's
//! displacement `d(t)` (both as complex numbers x + iy) satisfy
//! `p(t) = p0 + v0·t + c·d(t)` with `c = s·e^{iθ}`: p0 and v0 are the window's
//! unknown start and velocity, θ the rotation from the IMU's world to the
//! pool, and s (which should be 1) the accelerometer's scale. Removing
//! `[1, t]` from both sides in every window leaves one complex least-squares
//! problem for `c`. A constant horizontal gravity term does not arise:
//! gravity is vertical in the IMU's world frame, whatever the IMU reports.
//!
//! The offset follows [`crate::pipeline::profile::ImuParams::yaw_offset_deg`]'s
//! sign: the IMU's yaw minus the pool's, so `offset = -θ`.

use nalgebra::{Complex, UnitQuaternion, Vector3};
use serde::Serialize;

/// One IMU sample: its orientation in its own world frame and its specific force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// Header stamp, seconds.
    pub stamp_secs: f64,
    /// Orientation of the IMU's frame in its world frame.
    pub orientation: UnitQuaternion<f64>,
    /// Linear acceleration in the IMU's frame, m/s² (gravity in or out:
    /// either way it is vertical once rotated, and only the horizontal is used).
    pub linear_acceleration: Vector3<f64>,
}

/// One overhead fix: where base_link was in the pool frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionFix {
    /// Frame stamp, seconds.
    pub stamp_secs: f64,
    /// Pool x, y, metres.
    pub xy: [f64; 2],
}

/// The estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct YawOffsetEstimate {
    /// The IMU's yaw minus the pool's, degrees in (-180, 180].
    pub offset_deg: f64,
    /// Its standard deviation, degrees.
    pub std_deg: f64,
    /// The fitted accelerometer scale (1 when the IMU's units are right):
    /// far from 1 says the fit explains little.
    pub scale: f64,
    /// Windows that moved enough to count.
    pub windows: usize,
    /// Fixes used.
    pub fixes: usize,
}

/// The window over which fixes are compared with integrated accelerations, seconds.
pub const WINDOW_SECS: f64 = 4.0;
/// An IMU gap longer than this breaks the integration, seconds.
const MAX_IMU_GAP_SECS: f64 = 0.25;
/// Fewest fixes in a window.
const MIN_FIXES_PER_WINDOW: usize = 8;

/// Estimates the yaw offset; `None` when fewer than three windows have fixes,
/// IMU samples throughout and motion.
pub fn estimate_yaw_offset(imu: &[ImuSample], fixes: &[PositionFix]) -> Option<YawOffsetEstimate> {
    let displacement = ImuDisplacement::integrate(imu);
    let mut fixes: Vec<PositionFix> =
        fixes.iter().copied().filter(|f| f.stamp_secs.is_finite() && f.xy.iter().all(|v| v.is_finite())).collect();
    fixes.sort_by(|a, b| a.stamp_secs.total_cmp(&b.stamp_secs));
    let (first, last) = (fixes.first()?.stamp_secs, fixes.last()?.stamp_secs);
    let mut windows = Vec::new();
    let mut start = first;
    while start + WINDOW_SECS <= last + 1e-9 {
        let end = start + WINDOW_SECS;
        let inside = fixes.partition_point(|f| f.stamp_secs < start)..fixes.partition_point(|f| f.stamp_secs <= end);
        if let Some(w) = Window::fit(&fixes[inside], &displacement) {
            windows.push(w);
        }
        start += WINDOW_SECS / 2.0;
    }
    if windows.len() < 3 {
        return None;
    }
    // Windows are weighted by how much they moved (sum |d̃|²); a window whose
    // own rotation disagrees with the others' by far more than its noise
    // allows (a fix glitch the gates missed) is down-weighted (Huber).
    let mut weights = vec![1.0; windows.len()];
    let mut c = Complex::new(0.0, 0.0);
    for _ in 0..5 {
        let (num, den) = windows
            .iter()
            .zip(&weights)
            .fold((Complex::new(0.0, 0.0), 0.0), |(n, d), (w, k)| (n + w.dp * *k, d + w.dd * k));
        if den <= 0.0 {
            return None;
        }
        c = num / den;
        for (w, k) in windows.iter().zip(weights.iter_mut()) {
            let deviation = (w.c() / c).arg().abs() / w.angle_std(c).max(1e-6);
            *k = if deviation <= 3.0 { 1.0 } else { 3.0 / deviation };
        }
    }
    let scale = c.norm();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let dd: f64 = windows.iter().zip(&weights).map(|(w, k)| w.dd * k).sum();
    let residual: f64 = windows.iter().zip(&weights).map(|(w, k)| w.residual(c) * k).sum();
    let dof: f64 = windows.iter().zip(&weights).map(|(w, k)| (w.n as f64 - 3.0).max(0.0) * 2.0 * k).sum();
    // Per-axis residual variance, and the rotation's std from it.
    let sigma2 = residual / dof.max(1.0);
    let formal = (sigma2 / dd).sqrt() / scale;
    // Successive fixes' errors and the integration's drift are correlated
    // within a window, so the formal figure is too small; the windows' own
    // scatter about the mean says how much (each window one sample).
    let angles: Vec<(f64, f64)> = windows.iter().zip(&weights).map(|(w, k)| ((w.c() / c).arg(), w.dd * k)).collect();
    let weight_sum: f64 = angles.iter().map(|(_, w)| w).sum();
    let weight_sq: f64 = angles.iter().map(|(_, w)| w * w).sum();
    let scatter = angles.iter().map(|(a, w)| w * a * a).sum::<f64>() / weight_sum;
    let effective = (weight_sum * weight_sum / weight_sq).max(1.0);
    let empirical = (scatter / (effective - 1.0).max(1.0)).sqrt();
    let offset = -c.arg().to_degrees();
    let offset_deg = if offset <= -180.0 { offset + 360.0 } else { offset };
    Some(YawOffsetEstimate {
        offset_deg,
        std_deg: formal.max(empirical).to_degrees(),
        scale,
        windows: windows.len(),
        fixes: windows.iter().map(|w| w.n).sum(),
    })
}

/// The IMU's horizontal displacement in its world frame, integrated twice
/// from rest at the first sample of each stretch without gaps.
struct ImuDisplacement {
    /// (stamp, displacement, stretch index), sorted by stamp.
    samples: Vec<(f64, Complex<f64>, usize)>,
}

impl ImuDisplacement {
    fn integrate(imu: &[ImuSample]) -> ImuDisplacement {
        let mut usable: Vec<(f64, Complex<f64>)> = imu
            .iter()
            .filter_map(|s| {
                let a = s.orientation * s.linear_acceleration;
                let finite = s.stamp_secs.is_finite() && a.iter().all(|v| v.is_finite());
                finite.then(|| (s.stamp_secs, Complex::new(a.x, a.y)))
            })
            .collect();
        usable.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut samples = Vec::with_capacity(usable.len());
        let (mut stretch, mut velocity, mut position) = (0, Complex::new(0.0, 0.0), Complex::new(0.0, 0.0));
        for (k, &(t, a)) in usable.iter().enumerate() {
            if k > 0 {
                let (t0, a0) = usable[k - 1];
                let dt = t - t0;
                if dt > MAX_IMU_GAP_SECS {
                    stretch += 1;
                    velocity = Complex::new(0.0, 0.0);
                    position = Complex::new(0.0, 0.0);
                } else {
                    let next = velocity + (a0 + a) * (0.5 * dt);
                    position += (velocity + next) * (0.5 * dt);
                    velocity = next;
                }
            }
            samples.push((t, position, stretch));
        }
        ImuDisplacement { samples }
    }

    /// The displacement at `t` (linear between samples) and its stretch.
    fn at(&self, t: f64) -> Option<(Complex<f64>, usize)> {
        let i = self.samples.partition_point(|s| s.0 < t);
        let after = self.samples.get(i)?;
        if i == 0 {
            return (after.0 == t).then_some((after.1, after.2));
        }
        let before = &self.samples[i - 1];
        if before.2 != after.2 {
            return None;
        }
        let w = if after.0 > before.0 { (t - before.0) / (after.0 - before.0) } else { 1.0 };
        Some((before.1 + (after.1 - before.1) * w, after.2))
    }
}

/// One window's sums, after removing `[1, t]` from fixes and displacements.
struct Window {
    /// Σ conj(d̃)·p̃.
    dp: Complex<f64>,
    /// Σ |d̃|².
    dd: f64,
    /// Σ |p̃|².
    pp: f64,
    /// Fixes.
    n: usize,
}

impl Window {
    fn fit(fixes: &[PositionFix], displacement: &ImuDisplacement) -> Option<Window> {
        if fixes.len() < MIN_FIXES_PER_WINDOW {
            return None;
        }
        let mut rows = Vec::with_capacity(fixes.len());
        let mut stretch = None;
        for f in fixes {
            let (d, s) = displacement.at(f.stamp_secs)?;
            if *stretch.get_or_insert(s) != s {
                return None;
            }
            rows.push((f.stamp_secs - fixes[0].stamp_secs, Complex::new(f.xy[0], f.xy[1]), d));
        }
        // Residuals of the straight-line fit in t (orthogonal projection).
        let n = rows.len() as f64;
        let t_mean = rows.iter().map(|r| r.0).sum::<f64>() / n;
        let tt: f64 = rows.iter().map(|r| (r.0 - t_mean).powi(2)).sum();
        if tt <= 0.0 {
            return None;
        }
        let detrend = |values: Vec<Complex<f64>>| -> Vec<Complex<f64>> {
            let mean = values.iter().sum::<Complex<f64>>() / n;
            let slope = rows.iter().zip(&values).map(|(r, v)| (v - mean) * (r.0 - t_mean)).sum::<Complex<f64>>() / tt;
            rows.iter().zip(&values).map(|(r, v)| v - mean - slope * (r.0 - t_mean)).collect()
        };
        let p = detrend(rows.iter().map(|r| r.1).collect());
        let d = detrend(rows.iter().map(|r| r.2).collect());
        let dp = d.iter().zip(&p).map(|(d, p)| d.conj() * p).sum();
        let dd: f64 = d.iter().map(|d| d.norm_sqr()).sum();
        let pp: f64 = p.iter().map(|p| p.norm_sqr()).sum();
        (dd > 0.0).then_some(Window { dp, dd, pp, n: rows.len() })
    }

    /// The window's own rotation-and-scale.
    fn c(&self) -> Complex<f64> {
        self.dp / self.dd
    }

    /// Σ |p̃ - c·d̃|², from the sums.
    fn residual(&self, c: Complex<f64>) -> f64 {
        (self.pp - 2.0 * (c.conj() * self.dp).re + c.norm_sqr() * self.dd).max(0.0)
    }

    /// The std of this window's rotation about `c`, radians, from its residual.
    fn angle_std(&self, c: Complex<f64>) -> f64 {
        let sigma2 = self.residual(c) / (2.0 * (self.n as f64 - 3.0).max(1.0));
        (sigma2 / self.dd).sqrt() / c.norm().max(1e-9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body moving on a smooth curve with a changing heading; an IMU whose
    /// yaw reference is rotated by `offset_deg`, with noise and a bias.
    fn drive(offset_deg: f64) -> (Vec<ImuSample>, Vec<PositionFix>) {
        let position = |t: f64| [0.8 * (0.21 * t).sin() + 0.3 * (0.53 * t).cos(), 0.5 * (0.17 * t + 1.0).sin()];
        let heading = |t: f64| 0.9 * (0.11 * t).sin() + 0.4;
        let (mut imu, mut fixes) = (Vec::new(), Vec::new());
        let mut noise = 0.5_f64;
        let mut next = || {
            noise = (noise * 9301.0 + 0.49297).fract();
            noise - 0.5
        };
        let offset = offset_deg.to_radians();
        for k in 0..3000 {
            let t = k as f64 * 0.02;
            let h = 1e-3;
            let acc = |i: usize| (position(t + h)[i] - 2.0 * position(t)[i] + position(t - h)[i]) / (h * h);
            let body = UnitQuaternion::from_euler_angles(0.0, 0.0, heading(t));
            let world = Vector3::new(acc(0), acc(1), 9.81);
            let specific =
                body.inverse() * world + Vector3::new(0.005, -0.004, 0.0) + Vector3::new(next(), next(), 0.0) * 0.02;
            imu.push(ImuSample {
                stamp_secs: t,
                orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, heading(t) + offset),
                linear_acceleration: specific,
            });
            if k % 3 == 0 {
                let p = position(t);
                fixes.push(PositionFix { stamp_secs: t, xy: [p[0] + next() * 0.02, p[1] + next() * 0.02] });
            }
        }
        (imu, fixes)
    }

    #[test]
    fn the_offset_is_recovered_over_the_whole_circle() {
        for offset in [-179.0, -71.0, 0.0, 0.4, 138.0, 180.0] {
            let (imu, fixes) = drive(offset);
            let e = estimate_yaw_offset(&imu, &fixes).expect("an estimate");
            let error = (e.offset_deg - offset + 540.0).rem_euclid(360.0) - 180.0;
            assert!(error.abs() < 1.0, "{offset}: {e:?}");
            assert!(error.abs() < 4.0 * e.std_deg + 0.05, "{offset}: the std understates the error: {e:?}");
            assert!((e.scale - 1.0).abs() < 0.1, "{e:?}");
            assert!(e.offset_deg > -180.0 && e.offset_deg <= 180.0);
        }
    }

    #[test]
    fn a_still_rov_or_no_imu_gives_no_estimate() {
        let (imu, mut fixes) = drive(30.0);
        assert_eq!(estimate_yaw_offset(&[], &fixes), None);
        fixes.truncate(20);
        assert_eq!(estimate_yaw_offset(&imu, &fixes), None, "under three windows of fixes");
        let still: Vec<ImuSample> =
            imu.iter().map(|s| ImuSample { linear_acceleration: Vector3::new(0.0, 0.0, 9.81), ..*s }).collect();
        let fixes: Vec<PositionFix> =
            (0..600).map(|k| PositionFix { stamp_secs: k as f64 * 0.1, xy: [0.1, 0.2] }).collect();
        assert_eq!(estimate_yaw_offset(&still, &fixes), None);
    }
}
