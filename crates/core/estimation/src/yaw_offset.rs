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
//! The offset follows `rovmap_core::pipeline::profile::ImuParams::yaw_offset_deg`'s
//! sign: the IMU's yaw minus the pool's, so `offset = -θ`.

use nalgebra::Complex;

use crate::imu_track::ImuDisplacement;
pub use crate::imu_track::ImuSample;
use serde::Serialize;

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

/// The window over which fixes are compared with integrated accelerations,
/// seconds: on the committed scenarios 4 s and 8 s both came within 0.5° of
/// the truth; 8 s has the smaller scatter.
pub const WINDOW_SECS: f64 = 8.0;
/// The window's unknown start and velocity are projected out: polynomials
/// in t up to this degree. The accelerometer's bias is fitted jointly (a
/// constant in the IMU's frame, turned by its heading), not projected out.
const NUISANCE_DEGREE: usize = 1;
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
    // Windows are weighted by what they say (their sums); a window whose own
    // rotation disagrees with the others' by far more than its noise allows
    // (a fix glitch the gates missed) is down-weighted (Huber).
    let mut weights = vec![1.0; windows.len()];
    let mut fit = Fit::solve(&windows, &weights)?;
    for _ in 0..5 {
        for (w, k) in windows.iter().zip(weights.iter_mut()) {
            let deviation = (w.rotation(&fit) / fit.c).arg().abs() / w.angle_std(&fit).max(1e-6);
            *k = if deviation <= 3.0 { 1.0 } else { 3.0 / deviation };
        }
        fit = Fit::solve(&windows, &weights)?;
    }
    let scale = fit.c.norm();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let residual: f64 = windows.iter().zip(&weights).map(|(w, k)| w.residual(&fit) * k).sum();
    let dof: f64 = windows.iter().zip(&weights).map(|(w, k)| w.dof() * k).sum::<f64>() - 4.0;
    // Per-axis residual variance, and the rotation's std from it.
    let sigma2 = residual / (2.0 * dof.max(1.0));
    let formal = (sigma2 * fit.c_variance_factor).sqrt() / scale;
    // Successive fixes' errors and the integration's drift are correlated
    // within a window, so the formal figure is too small; the windows' own
    // scatter about the fit says how much (each window one sample).
    let angles: Vec<(f64, f64)> =
        windows.iter().zip(&weights).map(|(w, k)| ((w.rotation(&fit) / fit.c).arg(), w.dd * k)).collect();
    let weight_sum: f64 = angles.iter().map(|(_, w)| w).sum();
    let weight_sq: f64 = angles.iter().map(|(_, w)| w * w).sum();
    let scatter = angles.iter().map(|(a, w)| w * a * a).sum::<f64>() / weight_sum;
    let effective = (weight_sum * weight_sum / weight_sq).max(1.0);
    let empirical = (scatter / (effective - 1.0).max(1.0)).sqrt();
    let offset = -fit.c.arg().to_degrees();
    let offset_deg = if offset <= -180.0 { offset + 360.0 } else { offset };
    Some(YawOffsetEstimate {
        offset_deg,
        std_deg: formal.max(empirical).to_degrees(),
        scale,
        windows: windows.len(),
        fixes: windows.iter().map(|w| w.n).sum(),
    })
}

/// The joint least-squares fit over all windows: `c` (rotation and scale)
/// and `g` (`c` times the accelerometer's horizontal bias, as a complex
/// number in the IMU's frame).
struct Fit {
    c: Complex<f64>,
    g: Complex<f64>,
    /// The (c, c) element of the normal matrix's inverse.
    c_variance_factor: f64,
}

impl Fit {
    fn solve(windows: &[Window], weights: &[f64]) -> Option<Fit> {
        let zero = Complex::new(0.0, 0.0);
        let (mut dd, mut ee, mut de, mut dp, mut ep) = (0.0, 0.0, zero, zero, zero);
        for (w, k) in windows.iter().zip(weights) {
            dd += w.dd * k;
            ee += w.ee * k;
            de += w.de * *k;
            dp += w.dp * *k;
            ep += w.ep * *k;
        }
        // [dd de; conj(de) ee] [c; g] = [dp; ep] (Hermitian), by Cramer's rule.
        let determinant = dd * ee - de.norm_sqr();
        if !(determinant > 1e-12 * dd * ee && dd > 0.0) {
            return None;
        }
        let c = (dp * ee - de * ep) / determinant;
        let g = (ep * dd - de.conj() * dp) / determinant;
        Some(Fit { c, g, c_variance_factor: ee / determinant })
    }
}

/// One window's sums, after removing the nuisance polynomials from the
/// fixes `p`, the displacement `d` and the heading's double integral `e`.
struct Window {
    /// Σ conj(d̃)·p̃, Σ conj(ẽ)·p̃, Σ conj(d̃)·ẽ.
    dp: Complex<f64>,
    ep: Complex<f64>,
    de: Complex<f64>,
    /// Σ |d̃|², Σ |ẽ|², Σ |p̃|².
    dd: f64,
    ee: f64,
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
            let ([d, e], s) = displacement.at(f.stamp_secs)?;
            if *stretch.get_or_insert(s) != s {
                return None;
            }
            rows.push((f.stamp_secs - fixes[0].stamp_secs, Complex::new(f.xy[0], f.xy[1]), d, e));
        }
        // Residuals after projecting out the nuisance polynomials in t
        // (orthonormalised over the window's stamps by Gram-Schmidt).
        let mut basis: Vec<Vec<f64>> = Vec::new();
        for degree in 0..=NUISANCE_DEGREE {
            let mut v: Vec<f64> = rows.iter().map(|r| (r.0 / WINDOW_SECS).powi(degree as i32)).collect();
            for b in &basis {
                let dot: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
                v.iter_mut().zip(b).for_each(|(x, y)| *x -= dot * y);
            }
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm < 1e-9 {
                return None;
            }
            v.iter_mut().for_each(|x| *x /= norm);
            basis.push(v);
        }
        let detrend = |mut values: Vec<Complex<f64>>| -> Vec<Complex<f64>> {
            for b in &basis {
                let dot: Complex<f64> = values.iter().zip(b).map(|(v, y)| v * *y).sum();
                values.iter_mut().zip(b).for_each(|(v, y)| *v -= dot * *y);
            }
            values
        };
        let p = detrend(rows.iter().map(|r| r.1).collect());
        let d = detrend(rows.iter().map(|r| r.2).collect());
        let e = detrend(rows.iter().map(|r| r.3).collect());
        let dot = |a: &[Complex<f64>], b: &[Complex<f64>]| a.iter().zip(b).map(|(a, b)| a.conj() * b).sum();
        let norm = |a: &[Complex<f64>]| a.iter().map(|a| a.norm_sqr()).sum::<f64>();
        let window = Window {
            dp: dot(&d, &p),
            ep: dot(&e, &p),
            de: dot(&d, &e),
            dd: norm(&d),
            ee: norm(&e),
            pp: norm(&p),
            n: rows.len(),
        };
        (window.dd > 0.0).then_some(window)
    }

    /// Real degrees of freedom of the window's residual per axis.
    fn dof(&self) -> f64 {
        (self.n as f64 - NUISANCE_DEGREE as f64 - 1.0).max(0.0)
    }

    /// The window's own rotation-and-scale, with the fit's bias term.
    fn rotation(&self, fit: &Fit) -> Complex<f64> {
        (self.dp - self.de * fit.g) / self.dd
    }

    /// Σ |p̃ - c·d̃ - g·ẽ|², from the sums.
    fn residual(&self, fit: &Fit) -> f64 {
        let (c, g) = (fit.c, fit.g);
        (self.pp - 2.0 * (c.conj() * self.dp + g.conj() * self.ep).re
            + c.norm_sqr() * self.dd
            + g.norm_sqr() * self.ee
            + 2.0 * (c.conj() * g * self.de).re)
            .max(0.0)
    }

    /// The std of this window's rotation about the fit's, radians, from its residual.
    fn angle_std(&self, fit: &Fit) -> f64 {
        let sigma2 = self.residual(fit) / (2.0 * self.dof().max(1.0));
        (sigma2 / self.dd).sqrt() / fit.c.norm().max(1e-9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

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
                position_in_base: Vector3::zeros(),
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
