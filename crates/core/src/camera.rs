//! Camera geometry: the pinhole camera with OpenCV/ROS `plumb_bob` distortion,
//! pixel ↔ ray conversion, ray ∩ horizontal plane, and refraction at a flat
//! air–water surface.
//!
//! # Conventions
//!
//! * **Camera frame**: the ROS optical frame (REP 103, `*_optical_frame`):
//!   x right, y down, z forward along the optical axis.
//! * **World frame**: ENU, z up. A flat water surface is the plane
//!   `z = surface_z`; the pool floor or any other target is a horizontal plane
//!   `z = plane_z`.
//! * **Poses** are [`Isometry3<f64>`] named `a_from_b`: `world_from_camera` maps
//!   camera-frame points to world-frame points, so its translation is the camera
//!   centre in the world.
//! * **Units**: metres and pixels. Pixel coordinates follow OpenCV: the centre of
//!   the top-left pixel is (0, 0), u grows right, v grows down, so an image of
//!   `width × height` pixels covers `[-0.5, width - 0.5] × [-0.5, height - 0.5]`.
//! * **Normalized coordinates** are `(x/z, y/z)` of a camera-frame point. They are
//!   *undistorted* unless named `distorted`; `pixel = (fx·xd + cx, fy·yd + cy)`
//!   with `(xd, yd)` the distorted normalized coordinates.
//!
//! # Robustness
//!
//! Nothing here panics on any input. Functions whose result can be undefined
//! (NaN input, a ray parallel to a plane, a point behind the camera, total
//! internal reflection, an invalid calibration built by hand) return `None`.

use nalgebra::{Isometry3, Matrix2, Matrix3, Point2, Point3, Unit, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Refractive index of water used by [`FlatInterface::default`] (fresh water,
/// visible light, room temperature).
pub const WATER_REFRACTIVE_INDEX: f64 = 1.333;

/// Iterations OpenCV's `cv::undistortPoints` runs with its default termination
/// criteria (`TermCriteria(COUNT, 5, 0.01)`; the 0.01 is never used because the
/// criteria lack `EPS`, so exactly 5 iterations run and convergence is not checked).
pub const OPENCV_DEFAULT_UNDISTORT_ITERATIONS: usize = 5;

/// Fixed-point iterations [`PinholeCamera::undistort`] tries before Newton.
const FIXED_POINT_ITERATIONS: usize = 8;
/// Newton iterations [`PinholeCamera::undistort`] allows before giving up.
const NEWTON_ITERATIONS: usize = 50;
/// Convergence threshold of [`PinholeCamera::undistort`], relative to the
/// magnitude of the terms of the distortion polynomial (≈ 45 ulp).
const UNDISTORT_TOLERANCE: f64 = 1e-14;
/// How far `undistort(distort(x))` may land from `x` for [`PinholeCamera::project`]
/// to accept `x` as lying in the invertible part of the distortion model.
const FOLD_TOLERANCE: f64 = 1e-9;
/// Horizontal tolerance of the refraction root find in [`plane_to_pixel`], metres.
const SURFACE_POINT_TOLERANCE: f64 = 1e-12;

/// `plumb_bob` distortion coefficients in the OpenCV / ROS order
/// `(k1, k2, p1, p2, k3)`: radial `k1, k2, k3`, tangential `p1, p2`.
///
/// For undistorted normalized coordinates `(x, y)` and `r² = x² + y²` the
/// distorted normalized coordinates are (OpenCV's model, `cv::projectPoints`):
///
/// ```text
/// radial = 1 + k1·r² + k2·r⁴ + k3·r⁶
/// xd = x·radial + 2·p1·x·y + p2·(r² + 2x²)
/// yd = y·radial + p1·(r² + 2y²) + 2·p2·x·y
/// ```
///
/// The default is all zeros: no distortion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlumbBob {
    /// Radial coefficient of r².
    pub k1: f64,
    /// Radial coefficient of r⁴.
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
    /// Radial coefficient of r⁶.
    pub k3: f64,
}

/// The distortion map at one point with its Jacobian.
struct DistortionEval {
    /// Distorted normalized coordinates.
    value: Vector2<f64>,
    /// ∂(xd, yd)/∂(x, y); symmetric for this model.
    jacobian: Matrix2<f64>,
    /// Sum of the magnitudes of the terms that make up `value`: the scale of the
    /// rounding error committed evaluating it.
    magnitude: f64,
}

impl PlumbBob {
    /// The coefficients as `[k1, k2, p1, p2, k3]` (the order of CameraInfo `D`).
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// True if every coefficient is zero (no distortion).
    pub fn is_zero(&self) -> bool {
        self.to_array().iter().all(|&c| c == 0.0)
    }

    /// True if every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|c| c.is_finite())
    }

    /// Undistorted → distorted normalized coordinates (the formula in the type's
    /// doc), evaluated in the same order as OpenCV's `cvProjectPoints2Internal`.
    pub fn distort(&self, normalized: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (normalized.x, normalized.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let a1 = 2.0 * x * y;
        let a2 = r2 + 2.0 * x * x;
        let a3 = r2 + 2.0 * y * y;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r4 + self.k3 * r6;
        Vector2::new(
            x * radial + self.p1 * a1 + self.p2 * a2,
            y * radial + self.p1 * a3 + self.p2 * a1,
        )
    }

    /// [`distort`](Self::distort) with its Jacobian.
    fn eval(&self, normalized: Vector2<f64>) -> DistortionEval {
        let (x, y) = (normalized.x, normalized.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r4 + self.k3 * r6;
        // d(radial)/d(r²)
        let radial_d = self.k1 + 2.0 * self.k2 * r2 + 3.0 * self.k3 * r4;
        // With d(r²)/dx = 2x, d(r²)/dy = 2y:
        //   ∂xd/∂x = radial + 2x²·radial' + 2·p1·y + 6·p2·x
        //   ∂xd/∂y = 2xy·radial' + 2·p1·x + 2·p2·y      (= ∂yd/∂x)
        //   ∂yd/∂y = radial + 2y²·radial' + 6·p1·y + 2·p2·x
        let dxx = radial + 2.0 * x * x * radial_d + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxy = 2.0 * x * y * radial_d + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyy = radial + 2.0 * y * y * radial_d + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        let radial_abs =
            1.0 + self.k1.abs() * r2 + self.k2.abs() * r4 + self.k3.abs() * r6;
        let tangential_abs = (self.p1.abs() + self.p2.abs()) * 3.0 * r2;
        DistortionEval {
            value: self.distort(normalized),
            jacobian: Matrix2::new(dxx, dxy, dxy, dyy),
            magnitude: 1.0 + normalized.norm() * radial_abs + tangential_abs,
        }
    }
}

/// Error building a [`PinholeCamera`] from a `sensor_msgs/CameraInfo`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// The image size is zero (an uncalibrated or blank CameraInfo).
    #[error("camera_info: image size {width}x{height} must be nonzero")]
    ZeroImageSize {
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
    },
    /// `K` does not have 9 entries.
    #[error("camera_info: K must have 9 entries (row-major 3x3), got {len}")]
    KLength {
        /// Number of entries given.
        len: usize,
    },
    /// An entry of `K` is NaN or infinite.
    #[error("camera_info: K[{index}] = {value} is not finite")]
    NonFiniteK {
        /// Row-major index into `K`.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// `fx` or `fy` is zero or negative.
    #[error("camera_info: focal length {name} = {value} must be positive")]
    NonPositiveFocalLength {
        /// `"fx"` or `"fy"`.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// `K` is not of the form `[fx 0 cx; 0 fy cy; 0 0 1]` (e.g. nonzero skew).
    #[error(
        "camera_info: K[{index}] = {value}, expected {expected} \
         (only zero-skew pinhole matrices [fx 0 cx; 0 fy cy; 0 0 1] are supported)"
    )]
    NotPinholeK {
        /// Row-major index into `K`.
        index: usize,
        /// The value found.
        value: f64,
        /// The value required.
        expected: f64,
    },
    /// The distortion model is neither `plumb_bob` nor empty.
    #[error("camera_info: distortion model `{model}` is not supported (expected plumb_bob)")]
    UnsupportedDistortionModel {
        /// The model named in the CameraInfo.
        model: String,
    },
    /// A distortion coefficient is NaN or infinite.
    #[error("camera_info: D[{index}] = {value} is not finite")]
    NonFiniteDistortion {
        /// Index into `D`.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// `D` has a nonzero entry beyond the five plumb_bob coefficients.
    #[error(
        "camera_info: D[{index}] = {value} is nonzero, but plumb_bob has only 5 coefficients \
         (k1, k2, p1, p2, k3)"
    )]
    ExtraDistortionCoefficient {
        /// Index into `D` (5 or more).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The distortion model is empty but `D` has a nonzero entry.
    #[error(
        "camera_info: D[{index}] = {value} is nonzero but the distortion model is empty \
         (set it to plumb_bob)"
    )]
    DistortionWithoutModel {
        /// Index into `D`.
        index: usize,
        /// The offending value.
        value: f64,
    },
}

/// A pinhole camera with `plumb_bob` lens distortion, as calibrated by OpenCV or
/// ROS `camera_calibration` and published in `sensor_msgs/CameraInfo`.
///
/// The fields are public; [`from_camera_info`](Self::from_camera_info)
/// validates them, and every method copes (returns `None`) with a camera built
/// by hand with invalid values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PinholeCamera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal focal length, pixels.
    pub fx: f64,
    /// Vertical focal length, pixels.
    pub fy: f64,
    /// Principal point, horizontal, pixels.
    pub cx: f64,
    /// Principal point, vertical, pixels.
    pub cy: f64,
    /// Lens distortion.
    pub distortion: PlumbBob,
}

impl PinholeCamera {
    /// Builds a camera from the fields of a `sensor_msgs/CameraInfo`.
    ///
    /// * `k` is `K`, the row-major 3×3 intrinsic matrix; it must be
    ///   `[fx 0 cx; 0 fy cy; 0 0 1]` with finite entries and `fx, fy > 0`.
    /// * `distortion_model` is `"plumb_bob"`, or `""` for no distortion (then
    ///   every entry of `d` must be zero).
    /// * `d` holds `(k1, k2, p1, p2, k3)`; missing trailing entries are zero, and
    ///   entries beyond the fifth are accepted only if zero.
    pub fn from_camera_info(
        width: u32,
        height: u32,
        k: &[f64],
        distortion_model: &str,
        d: &[f64],
    ) -> Result<Self, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::ZeroImageSize { width, height });
        }
        let k: &[f64; 9] = k
            .try_into()
            .map_err(|_| CameraError::KLength { len: k.len() })?;
        if let Some((index, &value)) = k.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CameraError::NonFiniteK { index, value });
        }
        for (name, value) in [("fx", k[0]), ("fy", k[4])] {
            if value <= 0.0 {
                return Err(CameraError::NonPositiveFocalLength { name, value });
            }
        }
        for (index, expected) in [(1, 0.0), (3, 0.0), (6, 0.0), (7, 0.0), (8, 1.0)] {
            if k[index] != expected {
                return Err(CameraError::NotPinholeK {
                    index,
                    value: k[index],
                    expected,
                });
            }
        }
        if let Some((index, &value)) = d.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CameraError::NonFiniteDistortion { index, value });
        }
        let nonzero = |from: usize| {
            d.iter()
                .enumerate()
                .skip(from)
                .find(|(_, &v)| v != 0.0)
                .map(|(index, &value)| (index, value))
        };
        match distortion_model {
            "plumb_bob" => {
                if let Some((index, value)) = nonzero(5) {
                    return Err(CameraError::ExtraDistortionCoefficient { index, value });
                }
            }
            "" => {
                if let Some((index, value)) = nonzero(0) {
                    return Err(CameraError::DistortionWithoutModel { index, value });
                }
            }
            other => {
                return Err(CameraError::UnsupportedDistortionModel {
                    model: other.to_string(),
                })
            }
        }
        let coefficient = |i: usize| d.get(i).copied().unwrap_or(0.0);
        Ok(Self {
            width,
            height,
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
            distortion: PlumbBob {
                k1: coefficient(0),
                k2: coefficient(1),
                p1: coefficient(2),
                p2: coefficient(3),
                k3: coefficient(4),
            },
        })
    }

    /// The intrinsic matrix `K = [fx 0 cx; 0 fy cy; 0 0 1]`.
    pub fn camera_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// True if the intrinsics are usable: finite, positive focal lengths, finite
    /// principal point and distortion. [`from_camera_info`](Self::from_camera_info)
    /// guarantees this; it matters only for cameras built by hand.
    pub fn is_valid(&self) -> bool {
        self.fx.is_finite()
            && self.fy.is_finite()
            && self.fx > 0.0
            && self.fy > 0.0
            && self.cx.is_finite()
            && self.cy.is_finite()
            && self.distortion.is_finite()
    }

    /// True if `pixel` lies on the image, `[-0.5, width - 0.5] × [-0.5, height - 0.5]`
    /// (pixel centres at integer coordinates, as in OpenCV).
    pub fn contains_pixel(&self, pixel: Point2<f64>) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x <= f64::from(self.width) - 0.5
            && pixel.y <= f64::from(self.height) - 0.5
    }

    /// Pixel → *distorted* normalized coordinates: `((u - cx)/fx, (v - cy)/fy)`.
    /// No distortion is removed; see [`undistort`](Self::undistort).
    pub fn normalized_from_pixel(&self, pixel: Point2<f64>) -> Vector2<f64> {
        Vector2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy)
    }

    /// *Distorted* normalized coordinates → pixel: `(fx·xd + cx, fy·yd + cy)`.
    pub fn pixel_from_normalized(&self, distorted: Vector2<f64>) -> Point2<f64> {
        Point2::new(
            distorted.x * self.fx + self.cx,
            distorted.y * self.fy + self.cy,
        )
    }

    /// Undistorted → distorted normalized coordinates (OpenCV's model; see
    /// [`PlumbBob`]).
    pub fn distort(&self, normalized: Vector2<f64>) -> Vector2<f64> {
        self.distortion.distort(normalized)
    }

    /// Distorted → undistorted normalized coordinates: the exact inverse of
    /// [`distort`](Self::distort), converged until `distort(result)` matches
    /// `distorted` to ~1e-14 (relative to the size of the polynomial's terms).
    ///
    /// It starts with OpenCV's fixed-point iteration (cheap, and good near the
    /// image centre), stopping as soon as that stops improving, then polishes
    /// with Newton's method on the 2×2 Jacobian with a backtracking line search.
    ///
    /// Returns `None` for non-finite input, if the iteration does not converge
    /// (the pixel has no preimage: it lies beyond the fold of the distortion
    /// polynomial, far outside any sensible image), or if the solution lies where
    /// the distortion map is folded over (Jacobian determinant ≤ 0), which is not
    /// a physical ray.
    pub fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        let dist = &self.distortion;
        if !(distorted.x.is_finite() && distorted.y.is_finite() && dist.is_finite()) {
            return None;
        }
        if dist.is_zero() {
            return Some(distorted);
        }
        let residual = |x: Vector2<f64>| (dist.distort(x) - distorted).norm();

        // Fixed point x ← (x0 − tangential(x)) / radial(x), as OpenCV does. It
        // converges linearly for mild distortion and can diverge for strong
        // distortion, so keep an iterate only while it lowers the residual.
        let mut x = distorted;
        let mut best = residual(x);
        for _ in 0..FIXED_POINT_ITERATIONS {
            let next = fixed_point_step(dist, distorted, x);
            let r = residual(next);
            if !(r < best) {
                break;
            }
            x = next;
            best = r;
        }

        // Newton on F(x) = distort(x) − distorted with J = ∂distort/∂x.
        let mut converged = false;
        for _ in 0..NEWTON_ITERATIONS {
            let eval = dist.eval(x);
            let f = eval.value - distorted;
            let r = f.norm();
            if !r.is_finite() {
                return None;
            }
            if r <= UNDISTORT_TOLERANCE * eval.magnitude {
                converged = true;
                break;
            }
            let step = -eval.jacobian.try_inverse()? * f;
            // Backtracking: the Newton direction is a descent direction of |F|²
            // wherever J is nonsingular; halve it until the residual drops.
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
        let det = dist.eval(x).jacobian.determinant();
        (det > 0.0 && x.x.is_finite() && x.y.is_finite()).then_some(x)
    }

    /// Exactly OpenCV's `cv::undistortPoints(src, K, D)` for one pixel (the
    /// algorithm of `undistortPointsInternal` with `TermCriteria::COUNT` only),
    /// returning normalized coordinates as OpenCV does when no `P` is given.
    ///
    /// The iteration is the fixed point `x ← (x0 − δ(x)) / radial(x)`, where `x0`
    /// are the distorted normalized coordinates, `δ` the tangential terms and
    /// `radial = 1 + k1 r² + k2 r⁴ + k3 r⁶`; the operations are in OpenCV's order
    /// so that the results agree to the last bit or so. OpenCV's default
    /// criteria run exactly 5 iterations without checking convergence
    /// ([`OPENCV_DEFAULT_UNDISTORT_ITERATIONS`]): enough for mild distortion, but
    /// far from converged in the corners of a strongly distorted image. Use
    /// [`undistort`](Self::undistort) for the exact inverse; this exists to
    /// reproduce OpenCV-based tools.
    ///
    /// Like OpenCV, if `radial` turns negative the result falls back to the
    /// distorted coordinates (OpenCV's `regression_14583`).
    pub fn undistort_points_opencv(&self, pixel: Point2<f64>, iterations: usize) -> Vector2<f64> {
        let PlumbBob { k1, k2, p1, p2, k3 } = self.distortion;
        let ifx = 1.0 / self.fx;
        let ify = 1.0 / self.fy;
        let (u, v) = (pixel.x, pixel.y);
        let x0 = (u - self.cx) * ifx;
        let y0 = (v - self.cy) * ify;
        let (mut x, mut y) = (x0, y0);
        for _ in 0..iterations {
            let r2 = x * x + y * y;
            // OpenCV: (1 + ((k8 r2 + k7) r2 + k6) r2) / (1 + ((k5 r2 + k2) r2 + k1) r2)
            // with the rational-model numerator exactly 1 for plumb_bob.
            let icdist = 1.0 / (1.0 + ((k3 * r2 + k2) * r2 + k1) * r2);
            if icdist < 0.0 {
                x = (u - self.cx) * ifx;
                y = (v - self.cy) * ify;
                break;
            }
            let delta_x = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let delta_y = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            x = (x0 - delta_x) * icdist;
            y = (y0 - delta_y) * icdist;
        }
        Vector2::new(x, y)
    }

    /// The pixel at which a camera-frame point appears.
    ///
    /// Returns `None` if the point is not finite or not in front of the camera
    /// (`z ≤ 0`), if the camera is invalid, or if the point lies outside the
    /// invertible region of the distortion polynomial. The last case matters:
    /// far outside the calibrated field of view the polynomial folds back, and
    /// OpenCV's `projectPoints` then returns a pixel *inside* the image for a
    /// point that is nowhere near it (for the lab ROV camera, the normalized
    /// point (−3, −3) lands near the image centre). Here a point is projected
    /// only if [`unproject`](Self::unproject) of the result gives it back.
    pub fn project(&self, point_camera: Point3<f64>) -> Option<Point2<f64>> {
        if !self.is_valid() || !is_finite3(&point_camera.coords) || point_camera.z <= 0.0 {
            return None;
        }
        let normalized = Vector2::new(point_camera.x / point_camera.z, point_camera.y / point_camera.z);
        if !(normalized.x.is_finite() && normalized.y.is_finite()) {
            return None;
        }
        let distorted = self.distort(normalized);
        let back = self.undistort(distorted)?;
        if (back - normalized).norm() > FOLD_TOLERANCE * (1.0 + normalized.norm()) {
            return None;
        }
        let pixel = self.pixel_from_normalized(distorted);
        (pixel.x.is_finite() && pixel.y.is_finite()).then_some(pixel)
    }

    /// The unit ray, in the camera frame, along which light reaches `pixel`
    /// (distortion removed exactly with [`undistort`](Self::undistort)). Its z
    /// component is positive.
    ///
    /// Returns `None` if the pixel is not finite, the camera is invalid or the
    /// distortion cannot be inverted there.
    pub fn unproject(&self, pixel: Point2<f64>) -> Option<Unit<Vector3<f64>>> {
        if !self.is_valid() || !(pixel.x.is_finite() && pixel.y.is_finite()) {
            return None;
        }
        let normalized = self.undistort(self.normalized_from_pixel(pixel))?;
        unit(Vector3::new(normalized.x, normalized.y, 1.0))
    }
}

/// One step of OpenCV's undistortion fixed point, in OpenCV's operation order.
/// Returns `x` unchanged where the radial factor is not positive.
fn fixed_point_step(dist: &PlumbBob, x0: Vector2<f64>, x: Vector2<f64>) -> Vector2<f64> {
    let PlumbBob { k1, k2, p1, p2, k3 } = *dist;
    let r2 = x.x * x.x + x.y * x.y;
    let icdist = 1.0 / (1.0 + ((k3 * r2 + k2) * r2 + k1) * r2);
    if !(icdist > 0.0) {
        return x;
    }
    let delta_x = 2.0 * p1 * x.x * x.y + p2 * (r2 + 2.0 * x.x * x.x);
    let delta_y = p1 * (r2 + 2.0 * x.y * x.y) + 2.0 * p2 * x.x * x.y;
    Vector2::new((x0.x - delta_x) * icdist, (x0.y - delta_y) * icdist)
}

fn is_finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// `v / |v|`, or `None` if that is not a finite unit vector.
fn unit(v: Vector3<f64>) -> Option<Unit<Vector3<f64>>> {
    let norm = v.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return None;
    }
    let u = v / norm;
    is_finite3(&u).then(|| Unit::new_unchecked(u))
}

/// The point where the ray `origin + t·direction`, `t > 0`, meets the horizontal
/// plane `z = plane_z`.
///
/// `direction` need not be a unit vector. Returns `None` if the ray is parallel
/// to the plane, points away from it (or starts on it), or any input is not
/// finite. The returned point has `z == plane_z` exactly.
pub fn intersect_horizontal_plane(
    origin: Point3<f64>,
    direction: Vector3<f64>,
    plane_z: f64,
) -> Option<Point3<f64>> {
    if !(is_finite3(&origin.coords) && is_finite3(&direction) && plane_z.is_finite()) {
        return None;
    }
    if direction.z == 0.0 {
        return None;
    }
    let t = (plane_z - origin.z) / direction.z;
    if !(t > 0.0 && t.is_finite()) {
        return None;
    }
    let x = origin.x + t * direction.x;
    let y = origin.y + t * direction.y;
    (x.is_finite() && y.is_finite()).then(|| Point3::new(x, y, plane_z))
}

/// A flat air–water surface, the horizontal plane `z = surface_z` of the world.
///
/// A camera above it looks through air (refractive index 1) into water of index
/// `refractive_index` below.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlatInterface {
    /// Height of the water surface in the world frame, metres.
    pub surface_z: f64,
    /// Refractive index of the water (air is taken as exactly 1).
    pub refractive_index: f64,
}

impl Default for FlatInterface {
    /// The surface at `z = 0` with [`WATER_REFRACTIVE_INDEX`].
    fn default() -> Self {
        Self {
            surface_z: 0.0,
            refractive_index: WATER_REFRACTIVE_INDEX,
        }
    }
}

impl FlatInterface {
    fn is_valid(&self) -> bool {
        self.surface_z.is_finite()
            && self.refractive_index.is_finite()
            && self.refractive_index > 0.0
    }
}

/// Refracts the unit `direction` of a ray crossing a surface with unit `normal`
/// from a medium of index `n1` into one of index `n2` (Snell's law in vector
/// form).
///
/// The normal may face either side; it is flipped to face the incoming ray.
/// With `η = n1/n2`, `cos θi = −n·d` and `sin²θt = η²(1 − cos²θi)`, the
/// refracted direction is `t = η·d + (η·cos θi − cos θt)·n`, which satisfies
/// `n1·sin θi = n2·sin θt` and stays in the plane of `d` and `n`.
///
/// Returns `None` on total internal reflection (`sin²θt > 1`, only possible when
/// `n1 > n2`) or for non-finite or non-positive input.
pub fn refract(
    direction: Unit<Vector3<f64>>,
    normal: Unit<Vector3<f64>>,
    n1: f64,
    n2: f64,
) -> Option<Unit<Vector3<f64>>> {
    let d = direction.into_inner();
    let mut n = normal.into_inner();
    if !(is_finite3(&d) && is_finite3(&n) && n1.is_finite() && n2.is_finite()) {
        return None;
    }
    if !(n1 > 0.0 && n2 > 0.0) {
        return None;
    }
    let mut cos_i = -n.dot(&d);
    if cos_i < 0.0 {
        n = -n;
        cos_i = -cos_i;
    }
    let cos_i = cos_i.min(1.0);
    let eta = n1 / n2;
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t > 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    unit(d * eta + n * (eta * cos_i - cos_t))
}

/// Where the ray through `pixel` meets the horizontal world plane `z = plane_z`.
///
/// With `interface` given, the camera above the surface (`camera z > surface_z`)
/// and the plane below it (`plane_z < surface_z`), the ray is intersected with
/// the surface, refracted into the water and continued to the plane. Otherwise
/// the ray is straight: in particular no refraction is modelled for a camera at
/// or below the surface (an ROV camera, whose flat port is part of its
/// underwater calibration), nor for a plane at or above the surface.
///
/// Returns `None` if the pixel cannot be unprojected, the ray does not reach the
/// plane (horizon, pointing up), or the inputs are not finite.
pub fn pixel_to_plane(
    camera: &PinholeCamera,
    world_from_camera: &Isometry3<f64>,
    pixel: Point2<f64>,
    plane_z: f64,
    interface: Option<&FlatInterface>,
) -> Option<Point3<f64>> {
    let ray_camera = camera.unproject(pixel)?;
    let direction = unit(world_from_camera.rotation * ray_camera.into_inner())?;
    let origin = Point3::from(world_from_camera.translation.vector);
    match interface {
        Some(surface) if refracts(surface, origin.z, plane_z) => {
            if !surface.is_valid() {
                return None;
            }
            let at_surface =
                intersect_horizontal_plane(origin, direction.into_inner(), surface.surface_z)?;
            let in_water = refract(direction, Vector3::z_axis(), 1.0, surface.refractive_index)?;
            intersect_horizontal_plane(at_surface, in_water.into_inner(), plane_z)
        }
        _ => intersect_horizontal_plane(origin, direction.into_inner(), plane_z),
    }
}

/// The pixel at which the world point `point_world` appears: the inverse of
/// [`pixel_to_plane`] for a point on the plane `z = point_world.z`.
///
/// With refraction (the same condition as in [`pixel_to_plane`]: camera above
/// the surface, point below it) the light path is camera → surface point S →
/// `point_world`, bent at S by Snell's law. S lies in the vertical plane through
/// the camera centre and the point; its horizontal distance `r` from the camera
/// is the root of
///
/// ```text
/// f(r) = r / √(r² + h1²) − n·(D − r) / √((D − r)² + h2²)   (sin θair − n·sin θwater)
/// ```
///
/// on `[0, D]`, with `h1` the camera's height above the surface, `h2` the
/// point's depth below it and `D` their horizontal distance. `f` is strictly
/// increasing with `f(0) ≤ 0 ≤ f(D)`, so the root is unique; it is found by
/// Newton's method safeguarded by bisection, to 1e-12 m. S is then projected.
///
/// Returns `None` if the point is behind the camera, outside the distortion
/// model's valid region (see [`PinholeCamera::project`]) or not finite.
pub fn plane_to_pixel(
    camera: &PinholeCamera,
    world_from_camera: &Isometry3<f64>,
    point_world: Point3<f64>,
    interface: Option<&FlatInterface>,
) -> Option<Point2<f64>> {
    if !is_finite3(&point_world.coords) {
        return None;
    }
    let origin = Point3::from(world_from_camera.translation.vector);
    let target = match interface {
        Some(surface) if refracts(surface, origin.z, point_world.z) => {
            if !surface.is_valid() || !is_finite3(&origin.coords) {
                return None;
            }
            let h1 = origin.z - surface.surface_z;
            let h2 = surface.surface_z - point_world.z;
            let horizontal = Vector2::new(point_world.x - origin.x, point_world.y - origin.y);
            let distance = horizontal.norm();
            let r = surface_crossing_distance(h1, h2, distance, surface.refractive_index)?;
            let offset = if distance > 0.0 {
                horizontal * (r / distance)
            } else {
                Vector2::zeros()
            };
            Point3::new(origin.x + offset.x, origin.y + offset.y, surface.surface_z)
        }
        _ => point_world,
    };
    let point_camera = world_from_camera.inverse_transform_point(&target);
    camera.project(point_camera)
}

/// Whether a path between heights `from_z` (camera) and `to_z` (target) is
/// refracted by `surface`: camera strictly above it, target strictly below.
fn refracts(surface: &FlatInterface, from_z: f64, to_z: f64) -> bool {
    from_z > surface.surface_z && to_z < surface.surface_z
}

/// Horizontal distance from the camera to where the light path to a point at
/// horizontal distance `distance` crosses the surface (see [`plane_to_pixel`]).
/// `h1`, `h2` > 0 are the camera height above and the point depth below the
/// surface, `n` the water's index (air = 1).
fn surface_crossing_distance(h1: f64, h2: f64, distance: f64, n: f64) -> Option<f64> {
    if !(h1 > 0.0 && h2 > 0.0 && distance >= 0.0 && n > 0.0)
        || !(h1.is_finite() && h2.is_finite() && distance.is_finite() && n.is_finite())
    {
        return None;
    }
    if distance == 0.0 {
        return Some(0.0);
    }
    // sin θair − n·sin θwater as a function of r, and its derivative.
    let f = |r: f64| r / r.hypot(h1) - n * (distance - r) / (distance - r).hypot(h2);
    let df = |r: f64| {
        let a = r.hypot(h1);
        let w = (distance - r).hypot(h2);
        h1 * h1 / (a * a * a) + n * h2 * h2 / (w * w * w)
    };
    let tolerance = SURFACE_POINT_TOLERANCE.max(4.0 * f64::EPSILON * distance);
    let (mut lo, mut hi) = (0.0, distance);
    // Start where the straight (unrefracted) line crosses the surface.
    let mut r = distance * h1 / (h1 + h2);
    for _ in 0..200 {
        let fr = f(r);
        if !fr.is_finite() {
            return None;
        }
        if fr == 0.0 {
            return Some(r);
        }
        if fr < 0.0 {
            lo = r;
        } else {
            hi = r;
        }
        let newton = r - fr / df(r);
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let step = (next - r).abs();
        r = next;
        if step <= tolerance || hi - lo <= tolerance {
            return Some(r);
        }
    }
    None
}
