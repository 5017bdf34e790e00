//! Lens distortion models of ROS `sensor_msgs/CameraInfo` (and OpenCV):
//! `plumb_bob` and `rational_polynomial` ([`RadialTangential`], OpenCV's
//! standard model) and `equidistant` ([`Equidistant`], OpenCV's `fisheye`).
//!
//! All of them map *undistorted* normalized coordinates `(x, y) = (X/Z, Y/Z)`
//! to *distorted* ones; the pixel is then `(fx·xd + cx, fy·yd + cy)`.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// Fixed-point iterations [`Distortion::undistort`] tries before Newton.
const FIXED_POINT_ITERATIONS: usize = 8;
/// Newton iterations [`Distortion::undistort`] allows before giving up.
const NEWTON_ITERATIONS: usize = 50;
/// Convergence threshold of [`Distortion::undistort`], relative to the
/// magnitude of the terms of the distortion polynomial (≈ 45 ulp).
const UNDISTORT_TOLERANCE: f64 = 1e-14;

/// OpenCV's `fisheye::undistortPoints` default criteria: at most 10 Newton
/// steps, stopping once a step is below 1e-8 rad.
pub const OPENCV_FISHEYE_UNDISTORT_ITERATIONS: usize = 10;
const OPENCV_FISHEYE_EPSILON: f64 = 1e-8;

/// A lens distortion model.
///
/// Serialized as a table of its coefficients with a `model` key
/// (`plumb_bob`, `rational_polynomial`, `equidistant`); a table without
/// `model` is `plumb_bob` (what earlier profiles wrote).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "DistortionTable", into = "DistortionTable")]
pub enum Distortion {
    /// `plumb_bob` (`k4 = k5 = k6 = 0`) or `rational_polynomial`.
    RadialTangential(RadialTangential),
    /// `equidistant` (OpenCV `fisheye`).
    Equidistant(Equidistant),
}

impl Default for Distortion {
    /// No distortion (`plumb_bob` with zero coefficients).
    fn default() -> Self {
        Distortion::RadialTangential(RadialTangential::default())
    }
}

/// OpenCV's standard model: `plumb_bob` when `k4 = k5 = k6 = 0`, otherwise
/// `rational_polynomial`. For `r² = x² + y²`:
///
/// ```text
/// radial = (1 + k1·r² + k2·r⁴ + k3·r⁶) / (1 + k4·r² + k5·r⁴ + k6·r⁶)
/// xd = x·radial + 2·p1·x·y + p2·(r² + 2x²)
/// yd = y·radial + p1·(r² + 2y²) + 2·p2·x·y
/// ```
///
/// The default is all zeros: no distortion.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RadialTangential {
    /// Radial numerator coefficient of r².
    pub k1: f64,
    /// Radial numerator coefficient of r⁴.
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
    /// Radial numerator coefficient of r⁶.
    pub k3: f64,
    /// Radial denominator coefficient of r² (rational_polynomial only).
    pub k4: f64,
    /// Radial denominator coefficient of r⁴ (rational_polynomial only).
    pub k5: f64,
    /// Radial denominator coefficient of r⁶ (rational_polynomial only).
    pub k6: f64,
}

/// The equidistant (fisheye) model, OpenCV's `cv::fisheye`: with
/// `θ = atan(r)` the angle from the optical axis,
///
/// ```text
/// θd = θ·(1 + k1·θ² + k2·θ⁴ + k3·θ⁶ + k4·θ⁸)
/// (xd, yd) = (θd / r)·(x, y)
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Equidistant {
    /// Coefficient of θ³.
    pub k1: f64,
    /// Coefficient of θ⁵.
    pub k2: f64,
    /// Coefficient of θ⁷.
    pub k3: f64,
    /// Coefficient of θ⁹.
    pub k4: f64,
}

/// The distortion map at one point with its Jacobian.
pub(crate) struct DistortionEval {
    /// Distorted normalized coordinates.
    pub value: Vector2<f64>,
    /// ∂(xd, yd)/∂(x, y).
    pub jacobian: Matrix2<f64>,
    /// Sum of the magnitudes of the terms that make up `value`: the scale of
    /// the rounding error committed evaluating it.
    pub magnitude: f64,
}

impl Distortion {
    /// The ROS `distortion_model` name.
    pub fn model_name(&self) -> &'static str {
        match self {
            Distortion::RadialTangential(d) if d.is_rational() => "rational_polynomial",
            Distortion::RadialTangential(_) => "plumb_bob",
            Distortion::Equidistant(_) => "equidistant",
        }
    }

    /// The coefficients in CameraInfo `D` order: `k1 k2 p1 p2 k3` for
    /// plumb_bob, `k1 k2 p1 p2 k3 k4 k5 k6` for rational_polynomial, `k1 k2
    /// k3 k4` for equidistant.
    pub fn coefficients(&self) -> Vec<f64> {
        match self {
            Distortion::RadialTangential(d) => {
                let mut c = vec![d.k1, d.k2, d.p1, d.p2, d.k3];
                if d.is_rational() {
                    c.extend([d.k4, d.k5, d.k6]);
                }
                c
            }
            Distortion::Equidistant(d) => vec![d.k1, d.k2, d.k3, d.k4],
        }
    }

    /// True if every coefficient is zero (no distortion).
    pub fn is_zero(&self) -> bool {
        self.coefficients().iter().all(|&c| c == 0.0)
    }

    /// True if every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.coefficients().iter().all(|c| c.is_finite())
    }

    /// Undistorted → distorted normalized coordinates.
    pub fn distort(&self, normalized: Vector2<f64>) -> Vector2<f64> {
        match self {
            Distortion::RadialTangential(d) => d.distort(normalized),
            Distortion::Equidistant(d) => d.distort(normalized),
        }
    }

    /// Distorted → undistorted normalized coordinates, the exact inverse of
    /// [`distort`](Self::distort) (converged to ~1e-14 relative to the size of
    /// the model's terms). `None` for non-finite input, where there is no
    /// preimage, or where the map is folded over (not a physical ray).
    pub fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        if !(distorted.x.is_finite() && distorted.y.is_finite() && self.is_finite()) {
            return None;
        }
        if self.is_zero() {
            return Some(distorted);
        }
        match self {
            Distortion::RadialTangential(d) => d.undistort(distorted),
            Distortion::Equidistant(d) => d.undistort(distorted),
        }
    }

    /// OpenCV's own undistortion of distorted normalized coordinates, as
    /// `cv::undistortPoints` (`iterations` fixed-point steps, no convergence
    /// check; 5 by default) or `cv::fisheye::undistortPoints` (Newton on θ,
    /// `iterations` steps or a step below 1e-8; 10 by default) compute it.
    /// The fisheye version returns (-1e6, -1e6), as OpenCV does, where it does
    /// not converge or θ changes sign.
    pub fn undistort_opencv(&self, distorted: Vector2<f64>, iterations: usize) -> Vector2<f64> {
        match self {
            Distortion::RadialTangential(d) => d.undistort_opencv(distorted, iterations),
            Distortion::Equidistant(d) => d.undistort_opencv(distorted, iterations),
        }
    }

    /// The Jacobian of the map at `normalized` (for tests and the fold check).
    #[cfg(test)]
    pub(crate) fn jacobian_determinant(&self, normalized: Vector2<f64>) -> f64 {
        match self {
            Distortion::RadialTangential(d) => d.eval(normalized).jacobian.determinant(),
            Distortion::Equidistant(d) => {
                // d/dr of r_d(r) times r_d / r (radial map in the plane).
                let r = normalized.norm();
                if r < 1e-12 {
                    return 1.0;
                }
                let theta = r.atan();
                let rd = d.theta_d(theta);
                (d.theta_d_derivative(theta) / (1.0 + r * r)) * (rd / r)
            }
        }
    }
}

impl From<RadialTangential> for Distortion {
    fn from(d: RadialTangential) -> Self {
        Distortion::RadialTangential(d)
    }
}

impl From<Equidistant> for Distortion {
    fn from(d: Equidistant) -> Self {
        Distortion::Equidistant(d)
    }
}

impl RadialTangential {
    /// plumb_bob's five coefficients `(k1, k2, p1, p2, k3)`.
    pub fn plumb_bob(k1: f64, k2: f64, p1: f64, p2: f64, k3: f64) -> Self {
        RadialTangential { k1, k2, p1, p2, k3, ..Default::default() }
    }

    /// Whether the denominator is used (`rational_polynomial`).
    pub fn is_rational(&self) -> bool {
        self.k4 != 0.0 || self.k5 != 0.0 || self.k6 != 0.0
    }

    /// The radial factor and its derivative with respect to r².
    fn radial(&self, r2: f64) -> (f64, f64) {
        let numerator = 1.0 + ((self.k3 * r2 + self.k2) * r2 + self.k1) * r2;
        let denominator = 1.0 + ((self.k6 * r2 + self.k5) * r2 + self.k4) * r2;
        let numerator_d = self.k1 + (2.0 * self.k2 + 3.0 * self.k3 * r2) * r2;
        let denominator_d = self.k4 + (2.0 * self.k5 + 3.0 * self.k6 * r2) * r2;
        let radial = numerator / denominator;
        (radial, (numerator_d * denominator - numerator * denominator_d) / (denominator * denominator))
    }

    /// Undistorted → distorted, in the order of OpenCV's `projectPoints`.
    pub fn distort(&self, normalized: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (normalized.x, normalized.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let a1 = 2.0 * x * y;
        let a2 = r2 + 2.0 * x * x;
        let a3 = r2 + 2.0 * y * y;
        let radial =
            (1.0 + self.k1 * r2 + self.k2 * r4 + self.k3 * r6) / (1.0 + self.k4 * r2 + self.k5 * r4 + self.k6 * r6);
        Vector2::new(x * radial + self.p1 * a1 + self.p2 * a2, y * radial + self.p1 * a3 + self.p2 * a1)
    }

    /// [`distort`](Self::distort) with its Jacobian.
    pub(crate) fn eval(&self, normalized: Vector2<f64>) -> DistortionEval {
        let (x, y) = (normalized.x, normalized.y);
        let r2 = x * x + y * y;
        let (radial, radial_d) = self.radial(r2);
        // With d(r²)/dx = 2x, d(r²)/dy = 2y:
        //   ∂xd/∂x = radial + 2x²·radial' + 2·p1·y + 6·p2·x
        //   ∂xd/∂y = 2xy·radial' + 2·p1·x + 2·p2·y      (= ∂yd/∂x)
        //   ∂yd/∂y = radial + 2y²·radial' + 6·p1·y + 2·p2·x
        let dxx = radial + 2.0 * x * x * radial_d + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxy = 2.0 * x * y * radial_d + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyy = radial + 2.0 * y * y * radial_d + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let numerator_abs = 1.0 + self.k1.abs() * r2 + self.k2.abs() * r4 + self.k3.abs() * r6;
        let denominator = (1.0 + self.k4 * r2 + self.k5 * r4 + self.k6 * r6).abs();
        let tangential_abs = (self.p1.abs() + self.p2.abs()) * 3.0 * r2;
        DistortionEval {
            value: self.distort(normalized),
            jacobian: Matrix2::new(dxx, dxy, dxy, dyy),
            magnitude: 1.0 + normalized.norm() * numerator_abs / denominator.max(f64::MIN_POSITIVE) + tangential_abs,
        }
    }

    /// One step of OpenCV's undistortion fixed point `x ← (x0 − δ(x)) / radial(x)`
    /// in OpenCV's operation order; `None` where the radial factor is not
    /// positive.
    fn fixed_point_step(&self, x0: Vector2<f64>, x: Vector2<f64>) -> Option<Vector2<f64>> {
        let r2 = x.x * x.x + x.y * x.y;
        // OpenCV: icdist = (1 + ((k6 r2 + k5) r2 + k4) r2) / (1 + ((k3 r2 + k2) r2 + k1) r2).
        let icdist = (1.0 + ((self.k6 * r2 + self.k5) * r2 + self.k4) * r2)
            / (1.0 + ((self.k3 * r2 + self.k2) * r2 + self.k1) * r2);
        if icdist.is_nan() || icdist < 0.0 {
            return None;
        }
        let delta_x = 2.0 * self.p1 * x.x * x.y + self.p2 * (r2 + 2.0 * x.x * x.x);
        let delta_y = self.p1 * (r2 + 2.0 * x.y * x.y) + 2.0 * self.p2 * x.x * x.y;
        Some(Vector2::new((x0.x - delta_x) * icdist, (x0.y - delta_y) * icdist))
    }

    /// `cv::undistortPoints`: `iterations` fixed-point steps from the
    /// distorted point; if the radial factor turns negative, the distorted
    /// point itself (OpenCV's `regression_14583`).
    fn undistort_opencv(&self, distorted: Vector2<f64>, iterations: usize) -> Vector2<f64> {
        let mut x = distorted;
        for _ in 0..iterations {
            match self.fixed_point_step(distorted, x) {
                Some(next) => x = next,
                None => return distorted,
            }
        }
        x
    }

    /// The exact inverse: OpenCV's fixed point while it improves (cheap, and
    /// good near the centre), then Newton on the 2×2 Jacobian with a
    /// backtracking line search.
    fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        let residual = |x: Vector2<f64>| (self.distort(x) - distorted).norm();
        // The fixed point converges linearly for mild distortion and can
        // diverge for strong distortion: keep an iterate only while it lowers
        // the residual.
        let mut x = distorted;
        let mut best = residual(x);
        for _ in 0..FIXED_POINT_ITERATIONS {
            let Some(next) = self.fixed_point_step(distorted, x) else { break };
            let r = residual(next);
            if r.is_nan() || r >= best {
                break;
            }
            x = next;
            best = r;
        }

        // Newton on F(x) = distort(x) − distorted with J = ∂distort/∂x.
        let mut converged = false;
        for _ in 0..NEWTON_ITERATIONS {
            let eval = self.eval(x);
            let f = eval.value - distorted;
            let r = f.norm();
            if !r.is_finite() {
                return None;
            }
            let step = -eval.jacobian.try_inverse()? * f;
            if r <= UNDISTORT_TOLERANCE * eval.magnitude {
                // Converged; Newton is quadratic, so one more full step takes x
                // to the rounding floor at the cost of one evaluation.
                let polished = x + step;
                if residual(polished) <= r {
                    x = polished;
                }
                converged = true;
                break;
            }
            // The Newton direction descends |F|² wherever J is nonsingular;
            // halve it until the residual drops.
            let mut scale = 1.0;
            let mut improved = false;
            for _ in 0..40 {
                let candidate = x + step * scale;
                if residual(candidate) < r {
                    x = candidate;
                    improved = true;
                    break;
                }
                scale *= 0.5;
            }
            if !improved {
                break;
            }
        }
        if !converged {
            return None;
        }
        // Reject solutions on the folded-over part of the map.
        let det = self.eval(x).jacobian.determinant();
        (det > 0.0 && x.x.is_finite() && x.y.is_finite()).then_some(x)
    }
}

impl Equidistant {
    /// θd(θ).
    fn theta_d(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        theta * (1.0 + t2 * (self.k1 + t2 * (self.k2 + t2 * (self.k3 + t2 * self.k4))))
    }

    /// dθd/dθ.
    fn theta_d_derivative(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        1.0 + t2 * (3.0 * self.k1 + t2 * (5.0 * self.k2 + t2 * (7.0 * self.k3 + t2 * 9.0 * self.k4)))
    }

    /// Undistorted → distorted, in the order of OpenCV's `fisheye::projectPoints`.
    pub fn distort(&self, normalized: Vector2<f64>) -> Vector2<f64> {
        let r = (normalized.x * normalized.x + normalized.y * normalized.y).sqrt();
        let theta = r.atan();
        let t2 = theta * theta;
        let t4 = t2 * t2;
        let t6 = t4 * t2;
        let t8 = t4 * t4;
        let theta_d = theta * (1.0 + self.k1 * t2 + self.k2 * t4 + self.k3 * t6 + self.k4 * t8);
        let inv_r = if r > 1e-8 { 1.0 / r } else { 1.0 };
        let cdist = if r > 1e-8 { theta_d * inv_r } else { 1.0 };
        normalized * cdist
    }

    /// `cv::fisheye::undistortPoints` for one point (no R, no P).
    fn undistort_opencv(&self, distorted: Vector2<f64>, iterations: usize) -> Vector2<f64> {
        let theta_d = distorted.norm().clamp(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        let mut theta = theta_d;
        let mut converged = false;
        let mut scale = 1.0;
        if theta_d > 1e-8 {
            for _ in 0..iterations {
                let t2 = theta * theta;
                let t4 = t2 * t2;
                let t6 = t4 * t2;
                let t8 = t6 * t2;
                let (k0t2, k1t4, k2t6, k3t8) = (self.k1 * t2, self.k2 * t4, self.k3 * t6, self.k4 * t8);
                let fix = (theta * (1.0 + k0t2 + k1t4 + k2t6 + k3t8) - theta_d)
                    / (1.0 + 3.0 * k0t2 + 5.0 * k1t4 + 7.0 * k2t6 + 9.0 * k3t8);
                theta -= fix;
                if fix.abs() < OPENCV_FISHEYE_EPSILON {
                    converged = true;
                    break;
                }
            }
            scale = theta.tan() / theta_d;
        } else {
            converged = true;
        }
        let flipped = theta_d > 0.0 && theta < 0.0;
        if converged && !flipped {
            distorted * scale
        } else {
            Vector2::new(-1e6, -1e6)
        }
    }

    /// The exact inverse: Newton on θd(θ) = |xd| over [0, π/2), where the
    /// model must be increasing (beyond its first maximum the lens model
    /// folds back and is not a physical ray).
    fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        let theta_d = distorted.norm();
        if theta_d == 0.0 {
            return Some(distorted);
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        let mut theta = theta_d.min(half_pi * 0.99);
        let mut converged = false;
        for _ in 0..NEWTON_ITERATIONS {
            let f = self.theta_d(theta) - theta_d;
            let slope = self.theta_d_derivative(theta);
            if !(f.is_finite() && slope.is_finite()) || slope <= 0.0 {
                return None;
            }
            let next = theta - f / slope;
            // Keep the iterate inside (0, π/2): a ray in front of the camera.
            let next = if next <= 0.0 {
                theta * 0.5
            } else if next >= half_pi {
                (theta + half_pi) * 0.5
            } else {
                next
            };
            let done = (next - theta).abs() <= UNDISTORT_TOLERANCE * theta.max(1e-300);
            theta = next;
            if done {
                converged = true;
                break;
            }
        }
        if !converged || self.theta_d_derivative(theta) <= 0.0 || (self.theta_d(theta) - theta_d).abs() > 1e-12 {
            return None;
        }
        let scale = theta.tan() / theta_d;
        let x = distorted * scale;
        (x.x.is_finite() && x.y.is_finite()).then_some(x)
    }
}

/// The serialized form of a [`Distortion`]: the model name and its
/// coefficients, absent ones zero.
#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct DistortionTable {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    model: Option<String>,
    #[serde(default)]
    k1: f64,
    #[serde(default)]
    k2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    p1: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    p2: Option<f64>,
    #[serde(default)]
    k3: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k4: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k5: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k6: Option<f64>,
}

impl TryFrom<DistortionTable> for Distortion {
    type Error = String;

    fn try_from(t: DistortionTable) -> Result<Self, String> {
        let radial_tangential = || RadialTangential {
            k1: t.k1,
            k2: t.k2,
            p1: t.p1.unwrap_or(0.0),
            p2: t.p2.unwrap_or(0.0),
            k3: t.k3,
            k4: t.k4.unwrap_or(0.0),
            k5: t.k5.unwrap_or(0.0),
            k6: t.k6.unwrap_or(0.0),
        };
        match t.model.as_deref().unwrap_or("plumb_bob") {
            "plumb_bob" => {
                if t.k4.is_some() || t.k5.is_some() || t.k6.is_some() {
                    return Err("plumb_bob has no k4, k5, k6 (use model = \"rational_polynomial\")".into());
                }
                Ok(radial_tangential().into())
            }
            "rational_polynomial" => Ok(radial_tangential().into()),
            "equidistant" | "fisheye" => {
                if t.p1.is_some() || t.p2.is_some() || t.k5.is_some() || t.k6.is_some() {
                    return Err("equidistant has only k1, k2, k3, k4".into());
                }
                Ok(Equidistant { k1: t.k1, k2: t.k2, k3: t.k3, k4: t.k4.unwrap_or(0.0) }.into())
            }
            other => {
                Err(format!("distortion model `{other}` is not one of plumb_bob, rational_polynomial, equidistant"))
            }
        }
    }
}

impl From<Distortion> for DistortionTable {
    fn from(d: Distortion) -> Self {
        match d {
            Distortion::RadialTangential(r) if !r.is_rational() => DistortionTable {
                model: None,
                k1: r.k1,
                k2: r.k2,
                p1: Some(r.p1),
                p2: Some(r.p2),
                k3: r.k3,
                ..Default::default()
            },
            Distortion::RadialTangential(r) => DistortionTable {
                model: Some("rational_polynomial".into()),
                k1: r.k1,
                k2: r.k2,
                p1: Some(r.p1),
                p2: Some(r.p2),
                k3: r.k3,
                k4: Some(r.k4),
                k5: Some(r.k5),
                k6: Some(r.k6),
            },
            Distortion::Equidistant(e) => DistortionTable {
                model: Some("equidistant".into()),
                k1: e.k1,
                k2: e.k2,
                k3: e.k3,
                k4: Some(e.k4),
                ..Default::default()
            },
        }
    }
}
