//! Camera geometry: the pinhole camera with the lens distortion models of ROS
//! CameraInfo ([`distortion`]: `plumb_bob`, `rational_polynomial`, `equidistant`),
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

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Unit, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Refractive index of water used by [`FlatInterface::default`] (fresh water,
/// visible light, room temperature).
pub const WATER_REFRACTIVE_INDEX: f64 = 1.333;

/// Iterations OpenCV's `cv::undistortPoints` runs with its default termination
/// criteria (`TermCriteria(COUNT, 5, 0.01)`; the 0.01 is never used because the
/// criteria lack `EPS`, so exactly 5 iterations run and convergence is not checked).
pub const OPENCV_DEFAULT_UNDISTORT_ITERATIONS: usize = 5;

/// How far `undistort(distort(x))` may land from `x` for [`PinholeCamera::project`]
/// to accept `x` as lying in the invertible part of the distortion model.
const FOLD_TOLERANCE: f64 = 1e-9;
/// Horizontal tolerance of the refraction root find in [`plane_to_pixel`], metres.
const SURFACE_POINT_TOLERANCE: f64 = 1e-12;

pub mod calibration_file;
pub mod distortion;

pub use calibration_file::{is_rectified_image_topic, Calibration, CalibrationFile};
pub use distortion::{Distortion, Equidistant, RadialTangential, OPENCV_FISHEYE_UNDISTORT_ITERATIONS};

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
    /// The distortion model is none of `plumb_bob`, `rational_polynomial`,
    /// `equidistant` (or `fisheye`), or empty.
    #[error(
        "camera_info: distortion model `{model}` is not supported (expected plumb_bob, rational_polynomial \
         or equidistant)"
    )]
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
    /// `D` has a nonzero entry beyond the model's coefficients.
    #[error(
        "camera_info: D[{index}] = {value} is nonzero, but {model} has only {count} coefficients \
         ({names})"
    )]
    ExtraDistortionCoefficient {
        /// The distortion model.
        model: &'static str,
        /// How many coefficients it has.
        count: usize,
        /// Their names, in `D` order.
        names: &'static str,
        /// Index into `D`.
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

/// A pinhole camera with lens distortion ([`Distortion`]), as calibrated by
/// OpenCV or ROS `camera_calibration` and published in `sensor_msgs/CameraInfo`.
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
    pub distortion: Distortion,
}

impl PinholeCamera {
    /// The same lens at another resolution (a calibration at 1920x1080 used on
    /// frames scaled to 640x360, say): focal lengths scale with the size, and
    /// the principal point as `c' = (c + 0.5)·s - 0.5` (pixel centres at
    /// integers). Distortion is unchanged.
    pub fn scaled_to(&self, width: u32, height: u32) -> PinholeCamera {
        if (width, height) == (self.width, self.height) || self.width == 0 || self.height == 0 {
            return self.clone();
        }
        let (sx, sy) = (width as f64 / self.width as f64, height as f64 / self.height as f64);
        PinholeCamera {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            distortion: self.distortion,
        }
    }
    /// Reads a calibration file ([`CalibrationFile::parse`]: ROS
    /// `camera_calibration_parsers` YAML, OpenCV FileStorage YAML, or flat
    /// lists) and keeps the camera.
    pub fn from_calibration_yaml(text: &str) -> Result<Self, String> {
        CalibrationFile::parse(text).map(|file| file.calibration.camera)
    }

    /// Builds a camera from the fields of a `sensor_msgs/CameraInfo`.
    ///
    /// * `k` is `K`, the row-major 3×3 intrinsic matrix; it must be
    ///   `[fx 0 cx; 0 fy cy; 0 0 1]` with finite entries and `fx, fy > 0`.
    /// * `distortion_model` is `"plumb_bob"` (`d` = k1 k2 p1 p2 k3),
    ///   `"rational_polynomial"` (k1 k2 p1 p2 k3 k4 k5 k6), `"equidistant"` or
    ///   OpenCV's `"fisheye"` (k1 k2 k3 k4), or `""` for no distortion (then
    ///   every entry of `d` must be zero). Missing trailing entries are zero,
    ///   and entries beyond the model's are accepted only if zero.
    ///
    /// # Errors
    ///
    /// A [`CameraError`] naming the offending field if any of these does not
    /// hold, or if the image size is zero.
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
        let k: &[f64; 9] = k.try_into().map_err(|_| CameraError::KLength { len: k.len() })?;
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
                return Err(CameraError::NotPinholeK { index, value: k[index], expected });
            }
        }
        if let Some((index, &value)) = d.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CameraError::NonFiniteDistortion { index, value });
        }
        let extra = |model: &'static str, names: &'static str| {
            let count = names.split(' ').count();
            match d.iter().enumerate().skip(count).find(|(_, &v)| v != 0.0) {
                Some((index, &value)) => {
                    Err(CameraError::ExtraDistortionCoefficient { model, count, names, index, value })
                }
                None => Ok(()),
            }
        };
        let c = |i: usize| d.get(i).copied().unwrap_or(0.0);
        let distortion: Distortion = match distortion_model {
            "plumb_bob" => {
                extra("plumb_bob", "k1 k2 p1 p2 k3")?;
                RadialTangential::plumb_bob(c(0), c(1), c(2), c(3), c(4)).into()
            }
            "rational_polynomial" => {
                extra("rational_polynomial", "k1 k2 p1 p2 k3 k4 k5 k6")?;
                RadialTangential { k1: c(0), k2: c(1), p1: c(2), p2: c(3), k3: c(4), k4: c(5), k5: c(6), k6: c(7) }
                    .into()
            }
            "equidistant" | "fisheye" => {
                extra("equidistant", "k1 k2 k3 k4")?;
                Equidistant { k1: c(0), k2: c(1), k3: c(2), k4: c(3) }.into()
            }
            "" => {
                if let Some((index, &value)) = d.iter().enumerate().find(|(_, &v)| v != 0.0) {
                    return Err(CameraError::DistortionWithoutModel { index, value });
                }
                Distortion::default()
            }
            other => return Err(CameraError::UnsupportedDistortionModel { model: other.to_string() }),
        };
        Ok(Self { width, height, fx: k[0], fy: k[4], cx: k[2], cy: k[5], distortion })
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
        Point2::new(distorted.x * self.fx + self.cx, distorted.y * self.fy + self.cy)
    }

    /// Undistorted → distorted normalized coordinates (OpenCV's model; see
    /// [`Distortion`]).
    pub fn distort(&self, normalized: Vector2<f64>) -> Vector2<f64> {
        self.distortion.distort(normalized)
    }

    /// Distorted → undistorted normalized coordinates: the exact inverse of
    /// [`distort`](Self::distort) ([`Distortion::undistort`]), converged until
    /// `distort(result)` matches `distorted` to ~1e-14 (relative to the size of
    /// the model's terms).
    ///
    /// Returns `None` for non-finite input, if the iteration does not converge
    /// (the pixel has no preimage: it lies beyond the fold of the distortion
    /// polynomial, far outside any sensible image), or if the solution lies where
    /// the distortion map is folded over, which is not a physical ray.
    pub fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        self.distortion.undistort(distorted)
    }

    /// Exactly OpenCV's `cv::undistortPoints(src, K, D)` (plumb_bob,
    /// rational_polynomial) or `cv::fisheye::undistortPoints(src, K, D)`
    /// (equidistant) for one pixel, returning normalized coordinates as
    /// OpenCV does when no `P` is given; see [`Distortion::undistort_opencv`].
    ///
    /// OpenCV's default criteria run exactly
    /// [`OPENCV_DEFAULT_UNDISTORT_ITERATIONS`] fixed-point steps without
    /// checking convergence (fisheye: up to
    /// [`OPENCV_FISHEYE_UNDISTORT_ITERATIONS`] Newton steps): enough for mild
    /// distortion, but far from converged in the corners of a strongly
    /// distorted image. Use [`undistort`](Self::undistort) for the exact
    /// inverse; this exists to reproduce OpenCV-based tools.
    pub fn undistort_points_opencv(&self, pixel: Point2<f64>, iterations: usize) -> Vector2<f64> {
        // OpenCV multiplies by the reciprocal focal lengths (its order, to the bit).
        let (ifx, ify) = (1.0 / self.fx, 1.0 / self.fy);
        let distorted = Vector2::new((pixel.x - self.cx) * ifx, (pixel.y - self.cy) * ify);
        self.distortion.undistort_opencv(distorted, iterations)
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
        if !(self.is_valid() && pixel.x.is_finite() && pixel.y.is_finite()) {
            return None;
        }
        let normalized = self.undistort(self.normalized_from_pixel(pixel))?;
        unit(Vector3::new(normalized.x, normalized.y, 1.0))
    }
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
pub fn intersect_horizontal_plane(origin: Point3<f64>, direction: Vector3<f64>, plane_z: f64) -> Option<Point3<f64>> {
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
        Self { surface_z: 0.0, refractive_index: WATER_REFRACTIVE_INDEX }
    }
}

impl FlatInterface {
    fn is_valid(&self) -> bool {
        self.surface_z.is_finite() && self.refractive_index.is_finite() && self.refractive_index > 0.0
    }
}

/// Refracts the unit `direction` of a ray crossing a surface with unit `normal`
/// from a medium of index `n1` into one of index `n2` (Snell's law in vector
/// form).
///
/// The normal may face either side; it is flipped to face the incoming ray.
/// With `η = n1/n2`, `cos θi = −n·d` and `sin²θt = η²·sin²θi`, the refracted
/// direction is `t = η·d + (η·cos θi − cos θt)·n`: its component along the
/// surface is η times the incident one, which is `n1·sin θi = n2·sin θt`, and it
/// stays in the plane of `d` and `n`.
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
    let eta = n1 / n2;
    // The part of d along the surface, |tangential| = sin θi. Taking it from the
    // vector rather than as √(1 − cos²θi) avoids cancellation near normal incidence.
    let tangential = d + n * cos_i;
    let sin2_t = eta * eta * tangential.norm_squared();
    if sin2_t > 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    // t = η·d + (η·cos θi − cos θt)·n = η·tangential − cos θt·n
    unit(tangential * eta - n * cos_t)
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
    if interface.is_some_and(|surface| !surface.is_valid()) {
        return None;
    }
    let ray_camera = camera.unproject(pixel)?;
    let direction = unit(world_from_camera.rotation * ray_camera.into_inner())?;
    let origin = Point3::from(world_from_camera.translation.vector);
    match interface {
        Some(surface) if refracts(surface, origin.z, plane_z) => {
            let at_surface = intersect_horizontal_plane(origin, direction.into_inner(), surface.surface_z)?;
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
    if !is_finite3(&point_world.coords) || interface.is_some_and(|surface| !surface.is_valid()) {
        return None;
    }
    let origin = Point3::from(world_from_camera.translation.vector);
    let target = match interface {
        Some(surface) if refracts(surface, origin.z, point_world.z) => {
            if !is_finite3(&origin.coords) {
                return None;
            }
            let h1 = origin.z - surface.surface_z;
            let h2 = surface.surface_z - point_world.z;
            let horizontal = Vector2::new(point_world.x - origin.x, point_world.y - origin.y);
            let distance = horizontal.norm();
            let r = surface_crossing_distance(h1, h2, distance, surface.refractive_index)?;
            let offset = if distance > 0.0 { horizontal * (r / distance) } else { Vector2::zeros() };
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
        if (newton - r).abs() <= tolerance && newton >= lo && newton <= hi {
            // Newton's correction is below the tolerance: with quadratic
            // convergence the corrected value is at the rounding floor.
            return Some(newton);
        }
        // Safeguard: fall back to bisection when Newton leaves the bracket.
        r = if newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if hi - lo <= tolerance {
            return Some(r);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, UnitQuaternion};
    use serde::Deserialize;

    const WIDTH: u32 = 1920;
    const HEIGHT: u32 = 1080;

    /// The lab's overhead GoPro (strong tangential distortion).
    fn overhead_gopro() -> PinholeCamera {
        PinholeCamera {
            width: WIDTH,
            height: HEIGHT,
            fx: 927.091270,
            fy: 919.995427,
            cx: 957.570804,
            cy: 533.540912,
            distortion: RadialTangential::plumb_bob(0.05, 0.07, -0.11, 0.05, 0.0).into(),
        }
    }

    /// The lab's ROV camera.
    fn rov_camera() -> PinholeCamera {
        PinholeCamera {
            width: WIDTH,
            height: HEIGHT,
            fx: 1075.166267,
            fy: 1070.497776,
            cx: 948.291239,
            cy: 547.863205,
            distortion: RadialTangential::plumb_bob(0.041068, -0.005382, 0.002886, -0.006773, 0.0).into(),
        }
    }

    fn calibrations() -> [(&'static str, PinholeCamera); 2] {
        [("overhead_gopro", overhead_gopro()), ("rov_camera", rov_camera())]
    }

    /// Every `step` px plus the last column and row.
    fn pixel_grid(camera: &PinholeCamera, step: usize) -> Vec<Point2<f64>> {
        let axis = |n: u32| {
            let mut v: Vec<f64> = (0..n).step_by(step).map(f64::from).collect();
            if v.last() != Some(&f64::from(n - 1)) {
                v.push(f64::from(n - 1));
            }
            v
        };
        let (us, vs) = (axis(camera.width), axis(camera.height));
        vs.iter().flat_map(|&v| us.iter().map(move |&u| Point2::new(u, v))).collect()
    }

    /// Camera at (0, 0, 1.2) looking straight down: optical z → world −z,
    /// optical x → world x (east), optical y → world −y.
    fn looking_down() -> Isometry3<f64> {
        let r = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            1.0, 0.0, 0.0, //
            0.0, -1.0, 0.0, //
            0.0, 0.0, -1.0,
        ));
        Isometry3::from_parts(Vector3::new(0.0, 0.0, 1.2).into(), UnitQuaternion::from_rotation_matrix(&r))
    }

    #[test]
    fn project_unproject_roundtrip_whole_image() {
        for (name, camera) in calibrations() {
            let mut worst = 0.0_f64;
            let mut count = 0;
            // Also half a pixel beyond the image edge (the outer pixel boundary).
            let mut pixels = pixel_grid(&camera, 40);
            pixels.extend([
                Point2::new(-0.5, -0.5),
                Point2::new(1919.5, -0.5),
                Point2::new(-0.5, 1079.5),
                Point2::new(1919.5, 1079.5),
            ]);
            for pixel in pixels {
                let ray = camera.unproject(pixel).unwrap_or_else(|| panic!("{name}: unproject({pixel}) failed"));
                assert!(ray.z > 0.0);
                let back = camera
                    .project(Point3::from(ray.into_inner() * 3.7))
                    .unwrap_or_else(|| panic!("{name}: project failed for {pixel}"));
                let err = (back - pixel).norm();
                worst = worst.max(err);
                count += 1;
                assert!(err < 1e-6, "{name}: {pixel} -> {back}, error {err} px");
            }
            println!("{name}: project(unproject(p)) max error {worst:.3e} px over {count} pixels");
        }
    }

    /// Checks the overhead camera's strong tangential distortion stays
    /// invertible over the image: the Jacobian determinant of the distortion map
    /// is positive at the undistorted position of every pixel of a dense grid.
    #[test]
    fn distortion_is_invertible_over_the_image() {
        for (name, camera) in calibrations() {
            let mut min_det = f64::INFINITY;
            for pixel in pixel_grid(&camera, 8) {
                let x = camera
                    .undistort(camera.normalized_from_pixel(pixel))
                    .unwrap_or_else(|| panic!("{name}: undistort failed at {pixel}"));
                min_det = min_det.min(camera.distortion.jacobian_determinant(x));
            }
            println!("{name}: min det(d distort / dx) over the image {min_det:.4}");
            assert!(min_det > 0.1, "{name}: {min_det}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for (_, camera) in calibrations() {
            for x in [Vector2::new(0.3, -0.2), Vector2::new(-1.0, 0.6), Vector2::new(0.9, 0.55)] {
                let Distortion::RadialTangential(d) = camera.distortion else { unreachable!() };
                let j = d.eval(x).jacobian;
                let h = 1e-6;
                for (col, e) in [Vector2::x(), Vector2::y()].into_iter().enumerate() {
                    let fd = (camera.distort(x + e * h) - camera.distort(x - e * h)) / (2.0 * h);
                    assert!((j.column(col) - fd).norm() < 1e-8, "{j} vs {fd}");
                }
            }
        }
    }

    #[derive(Deserialize)]
    struct Fixture {
        opencv_version: String,
        pixels: Vec<[f64; 2]>,
        cameras: Vec<FixtureCamera>,
    }

    #[derive(Deserialize)]
    struct FixtureCamera {
        name: String,
        width: u32,
        height: u32,
        k: Vec<f64>,
        d: Vec<f64>,
        undistort_default: Vec<[f64; 2]>,
        undistort_converged: Vec<[f64; 2]>,
        project_points_camera: Vec<[f64; 3]>,
        projected: Vec<[f64; 2]>,
    }

    /// Difference in pixels of two normalized points.
    fn pixel_diff(camera: &PinholeCamera, a: Vector2<f64>, b: [f64; 2]) -> f64 {
        Vector2::new((a.x - b[0]) * camera.fx, (a.y - b[1]) * camera.fy).norm()
    }

    #[test]
    fn matches_opencv() {
        let fixture: Fixture =
            serde_json::from_str(include_str!("../../../../../fixtures/opencv/undistort_points.json"))
                .expect("fixture parses");
        assert_eq!(fixture.cameras.len(), 2);
        for reference in &fixture.cameras {
            let camera = PinholeCamera::from_camera_info(
                reference.width,
                reference.height,
                &reference.k,
                "plumb_bob",
                &reference.d,
            )
            .expect("fixture calibration is valid");
            let expected = calibrations()
                .into_iter()
                .find(|(name, _)| *name == reference.name)
                .map(|(_, c)| c)
                .expect("fixture camera is one of the lab calibrations");
            assert_eq!(camera, expected, "fixture and test calibrations differ");

            assert_eq!(reference.undistort_default.len(), fixture.pixels.len());
            assert_eq!(reference.undistort_converged.len(), fixture.pixels.len());
            let (mut worst_default, mut worst_converged, mut worst_default_vs_exact) = (0.0_f64, 0.0_f64, 0.0_f64);
            for ((p, default), converged) in
                fixture.pixels.iter().zip(&reference.undistort_default).zip(&reference.undistort_converged)
            {
                let pixel = Point2::new(p[0], p[1]);
                let ours_default = camera.undistort_points_opencv(pixel, OPENCV_DEFAULT_UNDISTORT_ITERATIONS);
                let d = pixel_diff(&camera, ours_default, *default);
                worst_default = worst_default.max(d);
                assert!(d < 0.01, "{}: {pixel}: 5-iteration {ours_default} vs {default:?}: {d} px", reference.name);

                let exact = camera.undistort(camera.normalized_from_pixel(pixel)).expect("undistort converges");
                let d = pixel_diff(&camera, exact, *converged);
                worst_converged = worst_converged.max(d);
                assert!(d < 0.01, "{}: {pixel}: exact {exact} vs converged {converged:?}: {d} px", reference.name);
                worst_default_vs_exact = worst_default_vs_exact.max(pixel_diff(&camera, exact, *default));
            }

            assert_eq!(reference.project_points_camera.len(), reference.projected.len());
            let mut worst_project = 0.0_f64;
            for (p, q) in reference.project_points_camera.iter().zip(&reference.projected) {
                let pixel = camera.project(Point3::new(p[0], p[1], p[2])).expect("in-view point projects");
                let d = (pixel - Point2::new(q[0], q[1])).norm();
                worst_project = worst_project.max(d);
                assert!(d < 1e-6, "{}: project {p:?} = {pixel} vs {q:?}", reference.name);
            }
            println!(
                "{} (OpenCV {}): max diff undistort_points_opencv(5) vs undistortPoints default \
                 {worst_default:.3e} px; undistort vs converged undistortPoints \
                 {worst_converged:.3e} px; project vs projectPoints {worst_project:.3e} px; \
                 (OpenCV default vs exact: {worst_default_vs_exact:.3} px)",
                reference.name, fixture.opencv_version
            );
            // Beyond the 0.01 px requirement: both are the same arithmetic as
            // OpenCV's (same operation order; converged to the rounding floor),
            // so they agree far more closely. A regression in either shows here.
            assert!(worst_default < 1e-9, "{worst_default}");
            assert!(worst_converged < 1e-9, "{worst_converged}");
        }
    }

    #[derive(Deserialize)]
    struct ModelsFixture {
        opencv_version: String,
        pixels: Vec<[f64; 2]>,
        cameras: Vec<ModelCamera>,
    }

    #[derive(Deserialize)]
    struct ModelCamera {
        model: String,
        #[serde(flatten)]
        reference: FixtureCamera,
    }

    /// rational_polynomial against `cv2.undistortPoints` / `projectPoints`,
    /// equidistant against `cv2.fisheye.undistortPoints` / `projectPoints`
    /// (tools/opencv_camera_models_reference.py): OpenCV's own iteration to
    /// the last bits, the exact inverse to OpenCV run to convergence, and
    /// the forward model.
    #[test]
    fn other_distortion_models_match_opencv() {
        let fixture: ModelsFixture =
            serde_json::from_str(include_str!("../../../../../fixtures/opencv/camera_models.json")).expect("parses");
        let models: Vec<&str> = fixture.cameras.iter().map(|c| c.model.as_str()).collect();
        assert_eq!(models, ["rational_polynomial", "equidistant"]);
        for ModelCamera { model, reference } in &fixture.cameras {
            let name = &reference.name;
            let camera =
                PinholeCamera::from_camera_info(reference.width, reference.height, &reference.k, model, &reference.d)
                    .expect("valid");
            assert_eq!(camera.distortion.model_name(), model);
            let iterations = if model == "equidistant" {
                OPENCV_FISHEYE_UNDISTORT_ITERATIONS
            } else {
                OPENCV_DEFAULT_UNDISTORT_ITERATIONS
            };
            let (mut worst_default, mut worst_exact, mut worst_project) = (0.0_f64, 0.0_f64, 0.0_f64);
            for ((p, default), converged) in
                fixture.pixels.iter().zip(&reference.undistort_default).zip(&reference.undistort_converged)
            {
                let pixel = Point2::new(p[0], p[1]);
                let ours = camera.undistort_points_opencv(pixel, iterations);
                let d = pixel_diff(&camera, ours, *default);
                worst_default = worst_default.max(d);
                let exact = camera.undistort(camera.normalized_from_pixel(pixel)).expect("undistorts");
                let e = pixel_diff(&camera, exact, *converged);
                worst_exact = worst_exact.max(e);
                assert!(e < 1e-6, "{name}: {pixel}: exact {exact} vs OpenCV converged {converged:?}: {e} px");
                // And it is the inverse: distorting it gives the pixel back.
                let back = camera.pixel_from_normalized(camera.distort(exact));
                assert!((back - pixel).norm() < 1e-8, "{name}: {pixel} -> {back}");
            }
            for (p, q) in reference.project_points_camera.iter().zip(&reference.projected) {
                let pixel = camera.project(Point3::new(p[0], p[1], p[2])).expect("in-view point projects");
                let d = (pixel - Point2::new(q[0], q[1])).norm();
                worst_project = worst_project.max(d);
                assert!(d < 1e-6, "{name}: project {p:?} = {pixel} vs {q:?}");
            }
            println!(
                "{name} ({model}, OpenCV {}): OpenCV's iteration {worst_default:.2e} px, exact vs converged \
                 {worst_exact:.2e} px, project {worst_project:.2e} px",
                fixture.opencv_version
            );
            assert!(worst_default < 1e-9, "{name}: {worst_default}");
        }
    }

    /// A fisheye calibration sees rays a pinhole model cannot: 80° off axis
    /// projects and comes back.
    #[test]
    fn equidistant_handles_wide_angles() {
        let camera = PinholeCamera::from_camera_info(
            1920,
            1080,
            &[600.0, 0.0, 960.0, 0.0, 600.0, 540.0, 0.0, 0.0, 1.0],
            "equidistant",
            &[0.041, -0.0105, 0.0031, -0.00052],
        )
        .expect("valid");
        let angle = 80f64.to_radians();
        let point = Point3::new(angle.sin(), 0.0, angle.cos());
        let pixel = camera.project(point).expect("projects");
        let ray = camera.unproject(pixel).expect("unprojects");
        assert!((ray.into_inner() - point.coords).norm() < 1e-9, "{ray:?}");
        // Beyond 90° nothing projects.
        assert_eq!(camera.project(Point3::new(1.0, 0.0, -0.1)), None);
        assert_eq!(camera.undistort(Vector2::new(5.0, 0.0)), None, "θd past the model's range");
    }

    /// Calibration files as labs have them: the same camera from ROS YAML,
    /// OpenCV FileStorage, a Kalibr camchain and flat lists.
    #[test]
    fn calibration_files_of_every_common_shape_read_the_same_camera() {
        let ros = "image_width: 1920\nimage_height: 1080\ncamera_name: gopro\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [880.0, 0.0, 958.0, 0.0, 878.5, 539.0, 0.0, 0.0, 1.0]\ndistortion_model: equidistant\ndistortion_coefficients:\n  rows: 1\n  cols: 4\n  data: [0.041, -0.0105, 0.0031, -0.00052]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [700.0, 0, 960.0, 0, 0, 700.0, 540.0, 0, 0, 0, 1, 0]\n";
        let opencv = "%YAML:1.0\n---\nimage_width: 1920\nimage_height: 1080\ndistortion_model: fisheye\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 8.8e+02, 0., 9.58e+02, 0.,\n       8.785e+02, 5.39e+02, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 4\n   cols: 1\n   dt: d\n   data: [ 4.1e-02, -1.05e-02, 3.1e-03, -5.2e-04 ]\n";
        let kalibr = "cam0:\n  camera_model: pinhole\n  intrinsics: [880.0, 878.5, 958.0, 539.0]\n  distortion_model: equidistant\n  distortion_coeffs: [0.041, -0.0105, 0.0031, -0.00052]\n  resolution: [1920, 1080]\n  rostopic: /overhead/image_raw\ncam1:\n  camera_model: pinhole\n  intrinsics: [1, 1, 1, 1]\n  distortion_model: radtan\n  distortion_coeffs: [0, 0, 0, 0]\n  resolution: [10, 10]\n";
        let flat = "image_size: [1920, 1080]\nK: [[880.0, 0, 958.0], [0, 878.5, 539.0], [0, 0, 1]]\nD: [0.041, -0.0105, 0.0031, -0.00052]\ndistortion_model: equidistant\n";
        let files: Vec<CalibrationFile> =
            [ros, opencv, kalibr, flat].iter().map(|t| CalibrationFile::parse(t).expect("reads")).collect();
        for f in &files {
            assert_eq!(f.calibration.camera, files[0].calibration.camera, "{}", f.format);
            assert_eq!(f.calibration.camera.distortion.model_name(), "equidistant");
        }
        assert_eq!(files[1].format, "OpenCV FileStorage YAML");
        assert_eq!(files[2].format, "Kalibr camchain YAML");
        assert!(files[2].notes[0].contains("`cam0` is used"), "{:?}", files[2].notes);
        // R and P: raw topics use K and D, rectified ones P without distortion.
        let c = &files[0].calibration;
        assert!(files[0].notes.iter().any(|n| n.contains("P is used for rectified")), "{:?}", files[0].notes);
        assert_eq!(c.camera_for_image_topic("/overhead/image_raw").unwrap(), c.camera);
        let rect = c.camera_for_image_topic("/overhead/image_rect_color/compressed").unwrap();
        assert_eq!((rect.fx, rect.fy, rect.cx, rect.cy), (700.0, 700.0, 960.0, 540.0));
        assert!(rect.distortion.is_zero());
        // A stereo pair's right camera: R rotates, P has a baseline.
        let right = ros
            .replace("data: [1, 0, 0, 0, 1, 0, 0, 0, 1]", "data: [0.9998, 0.02, 0, -0.02, 0.9998, 0, 0, 0, 1]")
            .replace("data: [700.0, 0, 960.0, 0,", "data: [700.0, 0, 960.0, -84.0,");
        let right = CalibrationFile::parse(&right).expect("reads");
        assert!(right.notes.iter().any(|n| n.contains("stereo pair")), "{:?}", right.notes);
        assert!(right.notes.iter().any(|n| n.contains("Tx = -84")), "{:?}", right.notes);
        let refused = right.calibration.camera_for_image_topic("/right/image_rect").unwrap_err();
        assert!(refused.contains("R is not the identity"), "{refused}");
        assert_eq!(right.calibration.camera_for_image_topic("/right/image_raw").unwrap(), right.calibration.camera);

        // Coefficient counts without a model: 5 and 8 are OpenCV's; 4 is ambiguous.
        let counted = |d: &str| {
            CalibrationFile::parse(&format!(
                "image_width: 640\nimage_height: 480\ncamera_matrix: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_coefficients: {d}\n"
            ))
        };
        let five = counted("[0.1, -0.01, 0.001, 0.002, 0.0]").unwrap();
        assert_eq!(five.calibration.camera.distortion.model_name(), "plumb_bob");
        assert!(five.notes[0].contains("5 coefficients read as plumb_bob"), "{:?}", five.notes);
        let eight = counted("[0.1, -0.01, 0.001, 0.002, 0.0, 0.05, 0.0, 0.0]").unwrap();
        assert_eq!(eight.calibration.camera.distortion.model_name(), "rational_polynomial");
        let four = counted("[0.1, -0.01, 0.001, 0.002]").unwrap_err();
        assert!(four.contains("distortion_model: equidistant"), "{four}");
        let fourteen = counted("[0.1, -0.01, 0.001, 0.002, 0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0]");
        assert!(fourteen.unwrap_err().contains("D[11] = 0.001"), "thin prism terms refused");
        assert!(CalibrationFile::parse("image_width: 3").unwrap_err().contains("image size"));
        assert!(CalibrationFile::parse("image_width: 640\nimage_height: 480\n").unwrap_err().contains("camera matrix"));
        let wrong = "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 2]\n";
        assert!(CalibrationFile::parse(wrong).unwrap_err().contains("rows x cols"));
    }

    /// Profiles written before the distortion models (a table of plumb_bob
    /// coefficients) still read, and every model survives a round trip.
    #[test]
    fn distortion_serializes_with_its_model() {
        let old: Distortion = serde_json::from_str(r#"{"k1":0.05,"k2":0.07,"p1":-0.11,"p2":0.05,"k3":0.0}"#).unwrap();
        assert_eq!(old, RadialTangential::plumb_bob(0.05, 0.07, -0.11, 0.05, 0.0).into());
        for d in [
            old,
            RadialTangential { k1: 0.1, k4: 0.2, ..Default::default() }.into(),
            Equidistant { k1: 0.04, k2: -0.01, k3: 0.003, k4: -0.0005 }.into(),
        ] {
            let json = serde_json::to_string(&d).unwrap();
            assert_eq!(serde_json::from_str::<Distortion>(&json).unwrap(), d, "{json}");
        }
        let e = serde_json::from_str::<Distortion>(r#"{"model":"equidistant","k1":0.1,"p1":0.2}"#).unwrap_err();
        assert!(e.to_string().contains("only k1, k2, k3, k4"), "{e}");
    }

    /// A tilted, yawed camera above the water: every pixel that sees the floor
    /// maps back to itself, with and without refraction; pixels above the
    /// horizon give `None`.
    #[test]
    fn pixel_plane_roundtrip_tilted_camera() {
        // Looking down, then pitched 70° towards the horizon and yawed 30°.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 70f64.to_radians())
            * looking_down().rotation;
        let pose = Isometry3::from_parts(Vector3::new(0.3, -0.2, 1.5).into(), tilt);
        let water = FlatInterface { surface_z: 0.1, refractive_index: 1.34 };
        for (name, camera) in calibrations() {
            for interface in [None, Some(&water)] {
                let (mut hits, mut misses, mut worst) = (0, 0, 0.0_f64);
                for pixel in pixel_grid(&camera, 40) {
                    let Some(world) = pixel_to_plane(&camera, &pose, pixel, -1.0, interface) else {
                        misses += 1;
                        continue;
                    };
                    hits += 1;
                    let back = plane_to_pixel(&camera, &pose, world, interface).expect("projects");
                    worst = worst.max((back - pixel).norm());
                }
                assert!(worst < 1e-6, "{name} {interface:?}: {worst}");
                assert!(hits > 100 && misses > 100, "{name}: {hits} hits, {misses} misses");
            }
        }
    }

    #[test]
    fn opencv_five_iterations_is_not_converged_for_the_gopro() {
        // The corner of the overhead image: 5 fixed-point iterations are tens of
        // pixels away from the exact inverse; the exact one round-trips.
        let camera = overhead_gopro();
        let corner = Point2::new(0.0, 0.0);
        let five = camera.undistort_points_opencv(corner, 5);
        let exact = camera.undistort(camera.normalized_from_pixel(corner)).expect("inverts");
        let back = camera.pixel_from_normalized(camera.distort(exact));
        assert!((back - corner).norm() < 1e-9);
        let off = Vector2::new((five.x - exact.x) * camera.fx, (five.y - exact.y) * camera.fy).norm();
        assert!(off > 1.0, "{off}");
    }

    #[test]
    fn undistort_converges_to_machine_precision() {
        for (_, camera) in calibrations() {
            for pixel in pixel_grid(&camera, 120) {
                let distorted = camera.normalized_from_pixel(pixel);
                let x = camera.undistort(distorted).expect("inverts");
                assert!((camera.distort(x) - distorted).norm() < 1e-14 * 4.0);
            }
        }
    }

    #[test]
    fn project_rejects_points_beyond_the_distortion_fold() {
        // Far outside the ROV camera's field of view (≈ 77° off axis) the
        // polynomial folds back: the naive formula lands near the image centre.
        let camera = rov_camera();
        let far = Vector2::new(-3.0, -3.0);
        let naive = camera.pixel_from_normalized(camera.distort(far));
        assert!(camera.contains_pixel(naive), "naive pixel {naive}");
        assert_eq!(camera.project(Point3::new(far.x, far.y, 1.0)), None);
        // ...while a point just outside the image still projects (outside it).
        let pixel = camera.project(Point3::new(1.2, 0.0, 1.0)).expect("projects");
        assert!(!camera.contains_pixel(pixel));
    }

    #[test]
    fn project_rejects_points_behind_or_invalid() {
        let camera = rov_camera();
        assert_eq!(camera.project(Point3::new(0.0, 0.0, 0.0)), None);
        assert_eq!(camera.project(Point3::new(0.1, 0.1, -1.0)), None);
        assert_eq!(camera.project(Point3::new(f64::NAN, 0.0, 1.0)), None);
        assert_eq!(camera.project(Point3::new(0.0, f64::INFINITY, 1.0)), None);
        assert_eq!(camera.project(Point3::new(1.0, 0.0, 1e-320)), None);
        let centre = camera.project(Point3::new(0.0, 0.0, 2.0)).expect("on axis");
        assert_eq!(centre, Point2::new(camera.cx, camera.cy));
    }

    #[test]
    fn plane_intersection_is_exact() {
        let origin = Point3::new(1.0, 2.0, 3.0);
        // t = 4: (1 + 2, 2 − 1, 3 − 4)
        assert_eq!(
            intersect_horizontal_plane(origin, Vector3::new(0.5, -0.25, -1.0), -1.0),
            Some(Point3::new(3.0, 1.0, -1.0))
        );
        // Length of the direction does not matter.
        assert_eq!(
            intersect_horizontal_plane(origin, Vector3::new(2.0, -1.0, -4.0), -1.0),
            Some(Point3::new(3.0, 1.0, -1.0))
        );
        // Upwards to a plane above.
        assert_eq!(
            intersect_horizontal_plane(origin, Vector3::new(-1.0, 0.0, 0.5), 4.0),
            Some(Point3::new(-1.0, 2.0, 4.0))
        );
        // Parallel.
        assert_eq!(intersect_horizontal_plane(origin, Vector3::new(1.0, 1.0, 0.0), -1.0), None);
        // Pointing away.
        assert_eq!(intersect_horizontal_plane(origin, Vector3::new(0.5, -0.25, 1.0), -1.0), None);
        // Starting on the plane (t = 0).
        assert_eq!(intersect_horizontal_plane(origin, Vector3::new(0.0, 0.0, -1.0), 3.0), None);
        // Non-finite.
        assert_eq!(intersect_horizontal_plane(origin, Vector3::new(f64::NAN, 0.0, -1.0), -1.0), None);
        assert_eq!(intersect_horizontal_plane(origin, Vector3::new(0.0, 0.0, -1.0), f64::NAN), None);
        // Nearly parallel: a valid but distant point, until it overflows.
        let far =
            intersect_horizontal_plane(origin, Vector3::new(1.0, 0.0, -1e-300), -1.0).expect("distant but finite");
        assert!((far.x / 4e300 - 1.0).abs() < 1e-15 && far.y == 2.0 && far.z == -1.0);
        assert_eq!(intersect_horizontal_plane(origin, Vector3::new(1e300, 0.0, -1e-300), -1.0), None);
    }

    #[test]
    fn refract_obeys_snell() {
        let normal = Vector3::z_axis();
        // Normal incidence: unchanged.
        let down = -Vector3::z_axis();
        let t = refract(down, normal, 1.0, 1.333).expect("refracts");
        assert!((t.into_inner() - down.into_inner()).norm() < 1e-15);
        // Oblique: sin θi = n sin θt, in the plane of incidence, either normal sign.
        let d = Unit::new_normalize(Vector3::new(0.6, 0.3, -1.0));
        for nrm in [normal, -normal] {
            let t = refract(d, nrm, 1.0, 1.333).expect("refracts");
            let sin_i = d.xy().norm();
            let sin_t = t.xy().norm();
            assert!((sin_i - 1.333 * sin_t).abs() < 1e-15);
            assert!(t.z < 0.0);
            assert!((d.x * t.y - d.y * t.x).abs() < 1e-15, "left the plane of incidence");
        }
        // Total internal reflection: water → air beyond the critical angle (48.6°).
        let steep = Unit::new_normalize(Vector3::new(60f64.to_radians().sin(), 0.0, 60f64.to_radians().cos()));
        assert_eq!(refract(steep, normal, 1.333, 1.0), None);
        let shallow = Unit::new_normalize(Vector3::new(40f64.to_radians().sin(), 0.0, 40f64.to_radians().cos()));
        let out = refract(shallow, normal, 1.333, 1.0).expect("below the critical angle");
        assert!((out.x - 1.333 * 40f64.to_radians().sin()).abs() < 1e-15);
        // Bad indices.
        assert_eq!(refract(d, normal, 0.0, 1.333), None);
        assert_eq!(refract(d, normal, 1.0, f64::NAN), None);
    }

    /// Pixel grid → plane → pixel, and world grid → pixel → plane, for the
    /// camera 1.2 m above the surface looking down at the plane z = −1.
    #[test]
    fn pixel_plane_roundtrip_with_and_without_refraction() {
        let pose = looking_down();
        let water = FlatInterface::default();
        for (name, camera) in calibrations() {
            for interface in [None, Some(&water)] {
                let mut worst_px = 0.0_f64;
                for pixel in pixel_grid(&camera, 40) {
                    let world = pixel_to_plane(&camera, &pose, pixel, -1.0, interface)
                        .unwrap_or_else(|| panic!("{name}: {pixel} misses the plane"));
                    assert_eq!(world.z, -1.0);
                    let back = plane_to_pixel(&camera, &pose, world, interface)
                        .unwrap_or_else(|| panic!("{name}: {world} does not project"));
                    let err = (back - pixel).norm();
                    worst_px = worst_px.max(err);
                    assert!(err < 1e-6, "{name} {interface:?}: {pixel} -> {world} -> {back}");
                }
                let mut worst_m = 0.0_f64;
                let mut count = 0;
                for i in -20..=20 {
                    for j in -12..=12 {
                        let world = Point3::new(f64::from(i) * 0.1, f64::from(j) * 0.1, -1.0);
                        let Some(pixel) = plane_to_pixel(&camera, &pose, world, interface) else {
                            continue;
                        };
                        if !camera.contains_pixel(pixel) {
                            continue;
                        }
                        let back = pixel_to_plane(&camera, &pose, pixel, -1.0, interface).expect("back to the plane");
                        let err = (back - world).norm();
                        worst_m = worst_m.max(err);
                        count += 1;
                        assert!(err < 1e-9, "{name} {interface:?}: {world} -> {pixel} -> {back}");
                    }
                }
                assert!(count > 200, "{count}");
                println!(
                    "{name}, refraction {}: pixel roundtrip {worst_px:.3e} px, world roundtrip \
                     {worst_m:.3e} m over {count} points",
                    interface.is_some()
                );
            }
        }
    }

    #[test]
    fn refracted_path_obeys_snell_at_the_surface() {
        let pose = looking_down();
        let water = FlatInterface::default();
        let origin = Point3::from(pose.translation.vector);
        for (_, camera) in calibrations() {
            for pixel in [Point2::new(0.0, 0.0), Point2::new(1500.0, 300.0), Point2::new(1919.0, 1079.0)] {
                let air = pose.rotation * camera.unproject(pixel).expect("ray").into_inner();
                let surface = intersect_horizontal_plane(origin, air, 0.0).expect("surface");
                let floor = pixel_to_plane(&camera, &pose, pixel, -1.0, Some(&water)).expect("floor");
                let underwater = floor - surface;
                let sin_air = air.xy().norm() / air.norm();
                let sin_water = underwater.xy().norm() / underwater.norm();
                assert!((sin_air - 1.333 * sin_water).abs() < 1e-12, "{sin_air} vs {sin_water}");
                // Same vertical plane: horizontal directions are parallel.
                assert!((air.x * underwater.y - air.y * underwater.x).abs() < 1e-12);
                assert!(air.xy().dot(&underwater.xy()) > 0.0);
                // plane_to_pixel finds that same surface point: its pixel is ours.
                let back = plane_to_pixel(&camera, &pose, floor, Some(&water)).expect("projects");
                assert!((back - pixel).norm() < 1e-6);
            }
        }
    }

    /// Physics: looking down into water, rays bend towards the vertical, so a
    /// given pixel sees the floor closer to the nadir than without water, and a
    /// given floor point appears *farther* from the image centre (underwater
    /// things look closer and bigger), not closer to it.
    #[test]
    fn refraction_pushes_submerged_points_away_from_the_image_centre() {
        let pose = looking_down();
        let water = FlatInterface::default();
        let nadir = Point2::new(0.0, 0.0);
        for (_, camera) in calibrations() {
            for world in [Point3::new(0.8, 0.3, -1.0), Point3::new(-1.1, -0.5, -1.0), Point3::new(0.0, 0.4, -1.0)] {
                let dry = plane_to_pixel(&camera, &pose, world, None).expect("projects");
                let wet = plane_to_pixel(&camera, &pose, world, Some(&water)).expect("projects");
                // Angle off the optical axis of the rays through each pixel.
                let off_axis = |p: Point2<f64>| camera.unproject(p).expect("ray").z.acos();
                assert!(off_axis(wet) > off_axis(dry), "{world}: wet {wet} dry {dry}");
            }
            for pixel in [Point2::new(100.0, 100.0), Point2::new(1700.0, 900.0), Point2::new(960.0, 1000.0)] {
                let dry = pixel_to_plane(&camera, &pose, pixel, -1.0, None).expect("hits");
                let wet = pixel_to_plane(&camera, &pose, pixel, -1.0, Some(&water)).expect("hits");
                assert!((wet.xy() - nadir).norm() < (dry.xy() - nadir).norm());
            }
        }
        // Exactly on the optical axis nothing changes.
        let camera = PinholeCamera { distortion: Distortion::default(), ..rov_camera() };
        let centre = Point2::new(camera.cx, camera.cy);
        let p = pixel_to_plane(&camera, &pose, centre, -1.0, Some(&water)).expect("hits");
        assert!((p - Point3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
    }

    #[test]
    fn no_refraction_for_an_underwater_camera_or_a_plane_above_the_surface() {
        let camera = rov_camera();
        let water = FlatInterface::default();
        let pixel = Point2::new(300.0, 200.0);
        // ROV camera 0.5 m below the surface, looking down.
        let mut rov = looking_down();
        rov.translation.vector.z = -0.5;
        assert_eq!(
            pixel_to_plane(&camera, &rov, pixel, -2.0, Some(&water)),
            pixel_to_plane(&camera, &rov, pixel, -2.0, None)
        );
        let world = Point3::new(0.3, 0.2, -2.0);
        assert_eq!(plane_to_pixel(&camera, &rov, world, Some(&water)), plane_to_pixel(&camera, &rov, world, None));
        // Camera above, target plane above the surface too (a dock at z = 0.2).
        let pose = looking_down();
        assert_eq!(
            pixel_to_plane(&camera, &pose, pixel, 0.2, Some(&water)),
            pixel_to_plane(&camera, &pose, pixel, 0.2, None)
        );
    }

    #[test]
    fn surface_crossing_handles_extremes() {
        // Directly below: crosses straight above the point.
        assert_eq!(surface_crossing_distance(1.2, 1.0, 0.0, 1.333), Some(0.0));
        // Far away and grazing, big and tiny heights: still a valid Snell path.
        for (h1, h2, d) in [(1.2, 1.0, 1e4), (1e-6, 1.0, 3.0), (1.2, 1e-9, 3.0), (100.0, 0.01, 0.5)] {
            let r = surface_crossing_distance(h1, h2, d, 1.333).expect("root");
            assert!((0.0..=d).contains(&r));
            // sin θair − n·sin θwater changes sign within the tolerance of r, so
            // r is within it of the exact crossing.
            let snell = |r: f64| r / r.hypot(h1) - 1.333 * (d - r) / (d - r).hypot(h2);
            let delta = 2.0 * SURFACE_POINT_TOLERANCE.max(4.0 * f64::EPSILON * d);
            assert!(snell(r - delta) < 0.0 && snell(r + delta) > 0.0, "{h1} {h2} {d}: {r}");
        }
        assert_eq!(surface_crossing_distance(f64::NAN, 1.0, 1.0, 1.333), None);
        assert_eq!(surface_crossing_distance(1.0, 1.0, 1.0, f64::INFINITY), None);
    }

    #[test]
    fn from_camera_info_accepts_ros_messages() {
        let k = [927.09127, 0.0, 957.570804, 0.0, 919.995427, 533.540912, 0.0, 0.0, 1.0];
        let camera = PinholeCamera::from_camera_info(1920, 1080, &k, "plumb_bob", &[0.05, 0.07, -0.11, 0.05, 0.0])
            .expect("valid");
        assert_eq!(camera, overhead_gopro());
        assert_eq!(camera.camera_matrix()[(0, 2)], 957.570804);
        // Short and empty D mean zeros; extra zero entries are fine.
        let short = PinholeCamera::from_camera_info(1920, 1080, &k, "plumb_bob", &[0.05, 0.07]).expect("valid");
        assert_eq!(short.distortion, RadialTangential { k1: 0.05, k2: 0.07, ..Default::default() }.into());
        let none = PinholeCamera::from_camera_info(1920, 1080, &k, "", &[]).expect("valid");
        assert!(none.distortion.is_zero());
        let padded = PinholeCamera::from_camera_info(
            1920,
            1080,
            &k,
            "plumb_bob",
            &[0.05, 0.07, -0.11, 0.05, 0.0, 0.0, 0.0, 0.0],
        )
        .expect("valid");
        assert_eq!(padded, camera);
        assert!(PinholeCamera::from_camera_info(1920, 1080, &k, "", &[0.0; 5]).is_ok());
        // Serde round trip.
        let json = serde_json::to_string(&camera).expect("serializes");
        let back: PinholeCamera = serde_json::from_str(&json).expect("deserializes");
        assert_eq!(back, camera);
    }

    #[test]
    fn from_camera_info_rejects_bad_input() {
        let k = |fx: f64, fy: f64| [fx, 0.0, 960.0, 0.0, fy, 540.0, 0.0, 0.0, 1.0];
        let d = [0.0; 5];
        let err = |k: &[f64], model: &str, d: &[f64]| {
            PinholeCamera::from_camera_info(1920, 1080, k, model, d).expect_err("must be rejected")
        };
        assert_eq!(
            err(&k(0.0, 900.0), "plumb_bob", &d),
            CameraError::NonPositiveFocalLength { name: "fx", value: 0.0 }
        );
        assert_eq!(
            err(&k(900.0, -1.0), "plumb_bob", &d),
            CameraError::NonPositiveFocalLength { name: "fy", value: -1.0 }
        );
        assert!(matches!(err(&k(f64::NAN, 900.0), "plumb_bob", &d), CameraError::NonFiniteK { index: 0, .. }));
        assert!(matches!(err(&k(900.0, f64::INFINITY), "plumb_bob", &d), CameraError::NonFiniteK { index: 4, .. }));
        assert_eq!(err(&[0.0; 9], "plumb_bob", &d), CameraError::NonPositiveFocalLength { name: "fx", value: 0.0 });
        assert_eq!(err(&k(900.0, 900.0)[..8], "plumb_bob", &d), CameraError::KLength { len: 8 });
        let mut skewed = k(900.0, 900.0);
        skewed[1] = 0.5;
        assert_eq!(err(&skewed, "plumb_bob", &d), CameraError::NotPinholeK { index: 1, value: 0.5, expected: 0.0 });

        let e = err(&k(900.0, 900.0), "kannala_brandt", &d);
        assert_eq!(e, CameraError::UnsupportedDistortionModel { model: "kannala_brandt".into() });
        assert_eq!(
            e.to_string(),
            "camera_info: distortion model `kannala_brandt` is not supported (expected plumb_bob, \
             rational_polynomial or equidistant)"
        );
        let e = err(&k(900.0, 900.0), "plumb_bob", &[0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02, 0.0]);
        assert_eq!(
            e.to_string(),
            "camera_info: D[6] = 0.02 is nonzero, but plumb_bob has only 5 coefficients (k1 k2 p1 p2 k3)"
        );
        assert!(matches!(
            err(&k(900.0, 900.0), "equidistant", &[0.1, 0.0, 0.0, 0.0, 0.3]),
            CameraError::ExtraDistortionCoefficient { model: "equidistant", index: 4, .. }
        ));
        assert_eq!(err(&k(900.0, 900.0), "", &[0.1]), CameraError::DistortionWithoutModel { index: 0, value: 0.1 });
        assert!(matches!(
            err(&k(900.0, 900.0), "plumb_bob", &[0.0, f64::NAN]),
            CameraError::NonFiniteDistortion { index: 1, .. }
        ));
        assert_eq!(
            PinholeCamera::from_camera_info(0, 1080, &k(900.0, 900.0), "plumb_bob", &d),
            Err(CameraError::ZeroImageSize { width: 0, height: 1080 })
        );
        let msg = err(&k(0.0, 900.0), "plumb_bob", &d).to_string();
        assert_eq!(msg, "camera_info: focal length fx = 0 must be positive");
    }

    #[test]
    fn never_panics_on_garbage() {
        let weird = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e308, -1e308, 1e-308, 5e3, -5e3];
        let bad_camera = PinholeCamera { fx: 0.0, fy: f64::NAN, ..rov_camera() };
        let pose = looking_down();
        let bad_surface = FlatInterface { surface_z: 0.0, refractive_index: f64::NAN };
        for camera in [overhead_gopro(), rov_camera(), bad_camera] {
            for &a in &weird {
                for &b in &weird {
                    let pixel = Point2::new(a, b);
                    let _ = camera.unproject(pixel);
                    let _ = camera.undistort(Vector2::new(a, b));
                    let _ = camera.undistort_points_opencv(pixel, 5);
                    let _ = camera.project(Point3::new(a, b, 1.0));
                    let _ = camera.project(Point3::new(1.0, a, b));
                    for surface in [Some(&FlatInterface::default()), Some(&bad_surface), None] {
                        let _ = pixel_to_plane(&camera, &pose, pixel, b, surface);
                        let _ = plane_to_pixel(&camera, &pose, Point3::new(a, 0.3, b), surface);
                    }
                }
            }
        }
        assert_eq!(rov_camera().unproject(Point2::new(f64::NAN, 500.0)), None);
        assert_eq!(bad_camera_unproject(), None);
    }

    fn bad_camera_unproject() -> Option<Unit<Vector3<f64>>> {
        PinholeCamera { fx: 0.0, ..rov_camera() }.unproject(Point2::new(100.0, 100.0))
    }

    /// The calibration file `cameracalibrator` writes (ROS camera_calibration
    /// tutorial's layout): read, and a bad one named.
    #[test]
    fn ros_calibration_yaml_is_read_and_checked() {
        let yaml = "image_width: 1920\nimage_height: 1080\ncamera_name: overhead\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [1000.5, 0, 959.5, 0, 1001.5, 539.5, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.1, 0.01, 0.001, -0.002, 0]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n";
        let camera = PinholeCamera::from_calibration_yaml(yaml).expect("reads");
        assert_eq!((camera.width, camera.height), (1920, 1080));
        assert_eq!((camera.fx, camera.fy, camera.cx, camera.cy), (1000.5, 1001.5, 959.5, 539.5));
        assert_eq!(camera.distortion.coefficients(), [-0.1, 0.01, 0.001, -0.002, 0.0]);
        let bad = yaml.replace("data: [1000.5, 0, 959.5", "data: [-5, 0, 959.5");
        assert!(PinholeCamera::from_calibration_yaml(&bad).is_err());
        assert!(PinholeCamera::from_calibration_yaml("image_width: 3").unwrap_err().contains("no image size"));
        assert!(PinholeCamera::from_calibration_yaml("[1, 2").unwrap_err().contains("not a camera calibration"));
    }
}
