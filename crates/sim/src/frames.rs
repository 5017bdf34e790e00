//! Frame conventions of the simulated recordings, as functions.
//!
//! * `map`: world, ENU, origin at the pool centre on the water surface, z up.
//! * `base_link`: the ROV's centre, FLU (x forward, y left, z up). Ground truth
//!   (`/ground_truth/pose`) is `map_from_base_link`.
//! * `overhead_camera_optical`: at `overhead_camera.position_m`, looking
//!   straight down: optical z = world -z, image x (optical x) = world +x,
//!   image y (optical y) = world -y. The rotation is 180° about world x, the
//!   quaternion (x, y, z, w) = (1, 0, 0, 0).
//! * `rov_camera_link`: at `rov_camera.translation_m` in `base_link`, axes
//!   parallel to `base_link` (FLU).
//! * `rov_camera_optical`: the standard optical rotation of
//!   `rov_camera_link` (z forward, x right, y down; quaternion
//!   (-0.5, 0.5, -0.5, 0.5)) **with the tilt applied between the two**:
//!   `base_from_optical(tilt) = base_from_link · Ry(tilt) · link_from_optical`,
//!   `Ry` a rotation about `rov_camera_link`'s y axis by the tilt of
//!   `/rov/camera/tilt` (degrees, 0 = forward, positive = down). `/tf_static`
//!   holds `rov_camera_link -> rov_camera_optical` for tilt 0; a consumer
//!   inserts `Ry(tilt)` itself.

use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use rovmap_core::camera::PinholeCamera;
use rovmap_core::msgs::{CameraInfo, Header, RegionOfInterest};

use crate::scenario::CalibrationConfig;

/// `map_from_overhead_camera_optical` for a camera at `position_m` looking down.
pub fn overhead_world_from_optical(position_m: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(position_m[0], position_m[1], position_m[2]),
        UnitQuaternion::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0)),
    )
}

/// `rov_camera_link_from_rov_camera_optical` at tilt 0 (the standard optical rotation).
pub fn rov_link_from_optical() -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(0.5, -0.5, 0.5, -0.5))
}

/// The tilt rotation about `rov_camera_link`'s y axis (positive = camera looks down).
pub fn tilt_rotation(tilt_deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt_deg.to_radians())
}

/// `base_link_from_rov_camera_optical` at a tilt.
pub fn base_from_rov_optical(translation_m: [f64; 3], tilt_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(translation_m[0], translation_m[1], translation_m[2]),
        tilt_rotation(tilt_deg) * rov_link_from_optical(),
    )
}

/// The camera of a calibration resized by `scale`: the size is rounded, K is
/// scaled by the actual size ratio with pixel centres kept aligned
/// (`c' = (c + 0.5)·s - 0.5`, OpenCV's resize convention), the distortion kept.
pub fn scaled_camera(calibration: &CalibrationConfig, scale: f64) -> PinholeCamera {
    let width = ((calibration.width as f64 * scale).round() as u32).max(1);
    let height = ((calibration.height as f64 * scale).round() as u32).max(1);
    calibration.camera().expect("Scenario::validate checks the calibration").scaled_to(width, height)
}

/// The `sensor_msgs/CameraInfo` describing `camera`'s images.
pub fn camera_info(camera: &PinholeCamera, header: Header) -> CameraInfo {
    let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
    CameraInfo {
        header,
        height: camera.height,
        width: camera.width,
        distortion_model: camera.distortion.model_name().into(),
        d: camera.distortion.coefficients(),
        k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    }
}

/// Rotation matrix of a unit quaternion (for tests and docs).
pub fn matrix(q: &UnitQuaternion<f64>) -> Matrix3<f64> {
    Rotation3::from(*q).into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overhead_axes() {
        let r = matrix(&overhead_world_from_optical([0.0, 0.0, 1.2]).rotation);
        assert_eq!(r * Vector3::x(), Vector3::x());
        assert_eq!(r * Vector3::y(), -Vector3::y());
        assert_eq!(r * Vector3::z(), -Vector3::z());
    }

    #[test]
    fn rov_optical_axes_and_tilt() {
        let r = matrix(&rov_link_from_optical());
        assert!((r * Vector3::z() - Vector3::x()).norm() < 1e-15);
        assert!((r * Vector3::x() + Vector3::y()).norm() < 1e-15);
        assert!((r * Vector3::y() + Vector3::z()).norm() < 1e-15);
        // Tilted 90° down, the optical axis points along base_link -z.
        let t = base_from_rov_optical([0.0; 3], 90.0);
        assert!((t.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
        let t = base_from_rov_optical([0.0; 3], 30.0);
        let axis = t.rotation * Vector3::z();
        assert!(axis.z < -0.49 && axis.x > 0.86);
    }

    #[test]
    fn scaled_intrinsics() {
        let c = scaled_camera(&CalibrationConfig::lab_overhead(), 0.5);
        assert_eq!((c.width, c.height), (960, 540));
        assert!((c.fx - 927.091270 / 2.0).abs() < 1e-12);
        assert!((c.cx - ((957.570804 + 0.5) / 2.0 - 0.5)).abs() < 1e-12);
        let r = scaled_camera(&CalibrationConfig::lab_rov(), 1.0 / 3.0);
        assert_eq!((r.width, r.height), (640, 360));
    }
}
