//! From a pixel of the ROV camera to a point on the pool floor, with the
//! uncertainty of the ROV's pose carried through.
//!
//! Frames (REP 103/105): the world is ENU (`map`), the body FLU
//! (`base_link`). The camera's chain is
//! `base_link -> rov_camera_link -> (tilt about the link's y axis) ->
//! rov_camera_optical`, as the BlueROV2's tilt servo turns the camera about
//! its left-pointing axis (positive tilt looks down).

use nalgebra::{Isometry3, Matrix2, Matrix2x6, Matrix6, Point2, UnitQuaternion, Vector2, Vector3, Vector6};

use crate::camera::{pixel_to_plane, PinholeCamera};

/// Where the ROV camera sits on the ROV and how it tilts.
#[derive(Clone, Debug, PartialEq)]
pub struct RovCameraMount {
    /// `base_link -> rov_camera_link` (the tilt servo's frame).
    pub base_from_link: Isometry3<f64>,
    /// `rov_camera_link -> rov_camera_optical` at tilt 0 (the standard optical
    /// rotation: z forward, x right, y down).
    pub link_from_optical: Isometry3<f64>,
}

impl RovCameraMount {
    /// The lab's mount: the camera 17 mm ahead of and 3 mm left of base_link,
    /// with the standard optical rotation.
    pub fn lab() -> RovCameraMount {
        RovCameraMount {
            base_from_link: Isometry3::translation(0.017, 0.003, 0.0),
            link_from_optical: Isometry3::from_parts(nalgebra::Translation3::identity(), optical_rotation()),
        }
    }

    /// `base_link -> rov_camera_optical` at a tilt (degrees, positive looking down).
    pub fn base_from_optical(&self, tilt_deg: f64) -> Isometry3<f64> {
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt_deg.to_radians());
        self.base_from_link * Isometry3::from_parts(nalgebra::Translation3::identity(), tilt) * self.link_from_optical
    }
}

/// REP 103's optical rotation: `link_from_optical` with optical z along the
/// link's x, optical x along the link's -y, optical y along the link's -z.
pub fn optical_rotation() -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.5, -0.5, 0.5, -0.5))
}

/// The ROV's pose with its 6x6 covariance (x, y, z, roll, pitch, yaw), as the
/// EKF gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UncertainPose {
    /// x, y, z (metres, world), roll, pitch, yaw (radians, R = Rz Ry Rx).
    pub mean: Vector6<f64>,
    /// Its covariance, in the same order.
    pub covariance: Matrix6<f64>,
}

impl UncertainPose {
    /// `world_from_base`.
    pub fn isometry(&self) -> Isometry3<f64> {
        isometry(&self.mean)
    }

    /// Standard deviation of the horizontal position (largest axis), metres.
    pub fn horizontal_std_m(&self) -> f64 {
        let c = self.covariance.fixed_view::<2, 2>(0, 0).into_owned();
        c.symmetric_eigenvalues().max().max(0.0).sqrt()
    }

    /// Standard deviation of the yaw, radians.
    pub fn yaw_std_rad(&self) -> f64 {
        self.covariance[(5, 5)].max(0.0).sqrt()
    }
}

fn isometry(pose: &Vector6<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::new(pose[0], pose[1], pose[2]),
        UnitQuaternion::from_euler_angles(pose[3], pose[4], pose[5]),
    )
}

/// A projected point on a horizontal plane, with its covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanePoint {
    /// World x, y, metres.
    pub xy: Vector2<f64>,
    /// Covariance of `xy`, m².
    pub covariance: Matrix2<f64>,
    /// Distance from the camera to the point, metres.
    pub range_m: f64,
}

/// Projects `pixel` of `camera` (mounted at `base_from_optical`) from the pose
/// `pose` to the world plane `z = plane_z`, and propagates the pose's
/// covariance and an isotropic pixel error of `pixel_std_px` through the
/// projection (first order; the Jacobian by central differences).
///
/// Returns `None` when the ray misses the plane (above the horizon).
pub fn project_to_plane(
    camera: &PinholeCamera,
    base_from_optical: &Isometry3<f64>,
    pose: &UncertainPose,
    pixel: Point2<f64>,
    pixel_std_px: f64,
    plane_z: f64,
) -> Option<PlanePoint> {
    let hit = |p: &Vector6<f64>, px: Point2<f64>| -> Option<Vector2<f64>> {
        let world_from_camera = isometry(p) * base_from_optical;
        pixel_to_plane(camera, &world_from_camera, px, plane_z, None).map(|h| Vector2::new(h.x, h.y))
    };
    let xy = hit(&pose.mean, pixel)?;
    // Steps small against the pose's scale, large against rounding.
    const STEPS: [f64; 6] = [1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5];
    let mut pose_jacobian = Matrix2x6::zeros();
    for (k, step) in STEPS.iter().enumerate() {
        let mut plus = pose.mean;
        let mut minus = pose.mean;
        plus[k] += step;
        minus[k] -= step;
        let d = (hit(&plus, pixel)? - hit(&minus, pixel)?) / (2.0 * step);
        pose_jacobian.set_column(k, &d);
    }
    let mut pixel_jacobian = Matrix2::zeros();
    for k in 0..2 {
        let mut plus = pixel;
        let mut minus = pixel;
        plus[k] += 0.5;
        minus[k] -= 0.5;
        pixel_jacobian.set_column(k, &(hit(&pose.mean, plus)? - hit(&pose.mean, minus)?));
    }
    let covariance = pose_jacobian * pose.covariance * pose_jacobian.transpose()
        + pixel_jacobian * pixel_jacobian.transpose() * (pixel_std_px * pixel_std_px);
    let camera_position = (isometry(&pose.mean) * base_from_optical).translation.vector;
    let range_m = (Vector3::new(xy.x, xy.y, plane_z) - camera_position).norm();
    Some(PlanePoint { xy, covariance: (covariance + covariance.transpose()) * 0.5, range_m })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::RadialTangential;
    use nalgebra::Point3;

    fn rov_camera() -> PinholeCamera {
        PinholeCamera {
            width: 640,
            height: 360,
            fx: 358.4,
            fy: 356.8,
            cx: 315.9,
            cy: 182.3,
            distortion: RadialTangential::plumb_bob(0.041068, -0.005382, 0.002886, -0.006773, 0.0).into(),
        }
    }

    fn pose(x: f64, y: f64, z: f64, yaw_deg: f64) -> UncertainPose {
        UncertainPose {
            mean: Vector6::new(x, y, z, 0.01, -0.02, yaw_deg.to_radians()),
            covariance: Matrix6::from_diagonal(&Vector6::new(1e-4, 4e-4, 1e-5, 1e-6, 1e-6, 1e-4)),
        }
    }

    #[test]
    fn the_optical_frame_looks_forward_and_tilt_looks_down() {
        let mount = RovCameraMount::lab();
        let level = mount.base_from_optical(0.0);
        let forward = level.rotation * Vector3::z();
        assert!((forward - Vector3::x()).norm() < 1e-12, "{forward}");
        let image_right = level.rotation * Vector3::x();
        assert!((image_right + Vector3::y()).norm() < 1e-12, "{image_right}");
        let down = mount.base_from_optical(90.0).rotation * Vector3::z();
        assert!((down + Vector3::z()).norm() < 1e-12, "{down}");
        let tilted = mount.base_from_optical(35.0).rotation * Vector3::z();
        assert!((tilted.z + 35f64.to_radians().sin()).abs() < 1e-12);
    }

    #[test]
    fn a_floor_point_seen_by_the_camera_projects_back_onto_itself() {
        let camera = rov_camera();
        let mount = RovCameraMount::lab();
        let mut checked = 0;
        for (tilt, yaw, target) in [(35.0, 0.0, (0.9, 0.1)), (45.0, 120.0, (-0.4, 0.7)), (20.0, -60.0, (0.8, -1.3))] {
            let p = pose(0.1, -0.2, -0.45, yaw);
            let base_from_optical = mount.base_from_optical(tilt);
            let world_from_camera = p.isometry() * base_from_optical;
            let floor = Point3::new(target.0, target.1, -1.0);
            let Some(pixel) = camera.project(world_from_camera.inverse_transform_point(&floor)) else {
                continue;
            };
            if pixel.x < 0.0 || pixel.y < 0.0 || pixel.x > 640.0 || pixel.y > 360.0 {
                continue;
            }
            let hit = project_to_plane(&camera, &base_from_optical, &p, pixel, 2.0, -1.0).expect("hits the floor");
            assert!((hit.xy - Vector2::new(floor.x, floor.y)).norm() < 1e-9, "{} vs {floor}", hit.xy);
            assert!(hit.range_m > 0.3 && hit.range_m < 3.0);
            checked += 1;
        }
        assert!(checked >= 2, "only {checked} targets in view");
    }

    #[test]
    fn the_propagated_covariance_matches_monte_carlo() {
        let camera = rov_camera();
        let base_from_optical = RovCameraMount::lab().base_from_optical(35.0);
        let p = pose(0.3, 0.2, -0.5, 30.0);
        let pixel = Point2::new(350.0, 220.0);
        let hit = project_to_plane(&camera, &base_from_optical, &p, pixel, 0.0, -1.0).unwrap();
        // Sample poses from the covariance (diagonal here) with a fixed LCG.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut normal = || {
            let mut u = || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let n = 20_000;
        let mut samples = Vec::with_capacity(n);
        for _ in 0..n {
            let mut s = p;
            for k in 0..6 {
                s.mean[k] += normal() * p.covariance[(k, k)].sqrt();
            }
            let h = project_to_plane(&camera, &base_from_optical, &s, pixel, 0.0, -1.0).unwrap();
            samples.push(h.xy);
        }
        let mean = samples.iter().sum::<Vector2<f64>>() / n as f64;
        let cov = samples.iter().map(|s| (s - mean) * (s - mean).transpose()).sum::<Matrix2<f64>>() / (n - 1) as f64;
        for k in 0..2 {
            let ratio = cov[(k, k)] / hit.covariance[(k, k)];
            assert!(
                (0.93..1.07).contains(&ratio),
                "axis {k}: sampled {} vs propagated {}",
                cov[(k, k)],
                hit.covariance[(k, k)]
            );
        }
    }

    #[test]
    fn a_ray_above_the_horizon_misses_the_floor() {
        let camera = rov_camera();
        let base_from_optical = RovCameraMount::lab().base_from_optical(-30.0);
        assert!(project_to_plane(
            &camera,
            &base_from_optical,
            &pose(0.0, 0.0, -0.5, 0.0),
            Point2::new(320.0, 20.0),
            1.0,
            -1.0
        )
        .is_none());
    }
}
