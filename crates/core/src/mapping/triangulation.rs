//! Litter positions without the flat-floor assumption: every confirmed track
//! is seen along many rays (one per frame, from the ROV camera at that
//! frame's pose), and the point nearest to all of them, weighted by how far
//! each ray may be off, is where the item is, height included. The heights
//! of all items give the floor's.

use nalgebra::{Matrix3, Point3, Unit, Vector3};
use serde::Serialize;

/// One observation's ray in the world frame, with its uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// The camera's centre, metres.
    pub origin: Point3<f64>,
    /// Unit direction through the box centre.
    pub direction: Unit<Vector3<f64>>,
    /// Angular std of the direction (pixel error and orientation), radians.
    pub angle_std_rad: f64,
    /// Std of the origin across the ray (position error), metres.
    pub origin_std_m: f64,
}

impl Ray {
    /// The ray's lateral std at `range_m` from its origin, metres.
    fn lateral_std_m(&self, range_m: f64) -> f64 {
        ((range_m * self.angle_std_rad).powi(2) + self.origin_std_m.powi(2)).sqrt().max(1e-6)
    }
}

/// A triangulated point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Triangulated {
    /// World x, y, z, metres.
    pub point: [f64; 3],
    /// Its covariance (row-major 3x3), m², inflated by the rays' scatter when
    /// they miss each other by more than their uncertainty says.
    pub covariance: [f64; 9],
    /// Rays used.
    pub rays: usize,
    /// RMS distance of the point from the rays, metres.
    pub rms_miss_m: f64,
}

impl Triangulated {
    /// Std of the height, metres.
    pub fn z_std_m(&self) -> f64 {
        self.covariance[8].max(0.0).sqrt()
    }
}

/// Huber threshold on a ray's miss, in its own standard deviations.
const HUBER_K: f64 = 2.0;

/// The point nearest to the rays: minimises Σ wᵢ·|(I - dᵢdᵢᵀ)(X - oᵢ)|², each
/// ray weighted by its lateral variance at the point's range (re-estimated
/// as the point moves) and by a Huber weight on its miss. `height_prior`
/// (z, std) adds a soft constraint on z: for rays nearly parallel (a short
/// baseline) it holds the height where the floor is; for rays that cross
/// well it yields. `start` is the first guess (a planar projection), used
/// for the first ranges. `None` with fewer than two rays and no prior, or
/// when the rays do not fix a point.
pub fn triangulate(rays: &[Ray], height_prior: Option<(f64, f64)>, start: Point3<f64>) -> Option<Triangulated> {
    if rays.len() < 2 && height_prior.is_none() || rays.is_empty() {
        return None;
    }
    let mut point = start;
    let mut huber = vec![1.0; rays.len()];
    let mut information = Matrix3::zeros();
    for _ in 0..8 {
        information = Matrix3::zeros();
        let mut weighted = Vector3::zeros();
        for (ray, h) in rays.iter().zip(&huber) {
            let range = (point - ray.origin).dot(&ray.direction).max(0.05);
            let w = h / ray.lateral_std_m(range).powi(2);
            let across = Matrix3::identity() - ray.direction.as_ref() * ray.direction.transpose();
            information += across * w;
            weighted += across * ray.origin.coords * w;
        }
        if let Some((z, std)) = height_prior {
            let w = 1.0 / std.max(1e-6).powi(2);
            information[(2, 2)] += w;
            weighted.z += z * w;
        }
        let next = Point3::from(information.try_inverse()? * weighted);
        if !next.iter().all(|v| v.is_finite()) {
            return None;
        }
        let moved = (next - point).norm();
        point = next;
        for (ray, h) in rays.iter().zip(huber.iter_mut()) {
            let d = miss(ray, &point) / ray.lateral_std_m((point - ray.origin).norm());
            *h = if d <= HUBER_K { 1.0 } else { HUBER_K / d };
        }
        if moved < 1e-6 {
            break;
        }
    }
    let mut covariance = information.try_inverse()?;
    let chi2: f64 = rays.iter().map(|r| (miss(r, &point) / r.lateral_std_m((point - r.origin).norm())).powi(2)).sum();
    let dof = 2.0 * rays.len() as f64 - 3.0 + f64::from(u8::from(height_prior.is_some()));
    if dof > 0.0 {
        covariance *= (chi2 / dof).max(1.0);
    }
    let rms_miss_m = (rays.iter().map(|r| miss(r, &point).powi(2)).sum::<f64>() / rays.len() as f64).sqrt();
    let covariance = (covariance + covariance.transpose()) * 0.5;
    Some(Triangulated {
        point: [point.x, point.y, point.z],
        covariance: covariance.transpose().as_slice().try_into().ok()?,
        rays: rays.len(),
        rms_miss_m,
    })
}

/// How far the ray passes from `point`, metres.
fn miss(ray: &Ray, point: &Point3<f64>) -> f64 {
    let v = point - ray.origin;
    (v - ray.direction.as_ref() * v.dot(&ray.direction)).norm()
}

/// The floor's height as the items' triangulated heights say it is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FloorEstimate {
    /// The floor's z in the world frame, metres: the measurement combined
    /// with the profile's value as a prior.
    pub z_m: f64,
    /// Its std, metres.
    pub std_m: f64,
    /// The items' heights alone (without the prior), metres.
    pub measured_z_m: Option<f64>,
    /// Their std, metres.
    pub measured_std_m: Option<f64>,
    /// How far the items' heights scatter about the floor beyond their own
    /// uncertainty (a slope, steps, items of different heights), metres: 0
    /// for a flat floor measured well.
    pub unevenness_std_m: f64,
    /// Items whose heights were used.
    pub items: usize,
    /// The profile's floor height (the prior), metres.
    pub prior_z_m: f64,
    /// The prior's std, metres.
    pub prior_std_m: f64,
}

/// Combines item heights `(z, std)` (already lowered by the items' own
/// height, so each is a floor height) robustly (Huber-weighted mean, its std
/// inflated by the scatter when the items disagree: a sloped or uneven floor)
/// and then with the prior.
pub fn estimate_floor(heights: &[(f64, f64)], prior_z_m: f64, prior_std_m: f64) -> FloorEstimate {
    let usable: Vec<(f64, f64)> =
        heights.iter().copied().filter(|(z, s)| z.is_finite() && s.is_finite() && *s > 0.0).collect();
    let measured = (!usable.is_empty()).then(|| {
        let mut sorted: Vec<f64> = usable.iter().map(|h| h.0).collect();
        sorted.sort_by(f64::total_cmp);
        let mut mean = sorted[sorted.len() / 2];
        let mut information = 0.0;
        for _ in 0..20 {
            let (mut sum, mut info) = (0.0, 0.0);
            for (z, s) in &usable {
                let d = ((z - mean) / s).abs();
                let w = if d <= HUBER_K { 1.0 } else { HUBER_K / d } / (s * s);
                sum += w * z;
                info += w;
            }
            let next = sum / info;
            information = info;
            let converged = (next - mean).abs() < 1e-9;
            mean = next;
            if converged {
                break;
            }
        }
        // The scatter by the normalised residuals' median absolute value (an
        // item on a box or a missed outlier does not widen it).
        let mut residuals: Vec<f64> = usable.iter().map(|(z, s)| ((z - mean) / s).abs()).collect();
        residuals.sort_by(f64::total_cmp);
        let mad = 1.4826 * residuals[residuals.len() / 2];
        let inflation = if usable.len() > 2 { (mad * mad).max(1.0) } else { 1.0 };
        // The scatter the items' own stds do not explain, robustly.
        let mut deviations: Vec<f64> = usable.iter().map(|(z, _)| (z - mean).abs()).collect();
        deviations.sort_by(f64::total_cmp);
        let mut variances: Vec<f64> = usable.iter().map(|(_, s)| s * s).collect();
        variances.sort_by(f64::total_cmp);
        let spread = 1.4826 * deviations[deviations.len() / 2];
        let unevenness =
            if usable.len() > 2 { (spread * spread - variances[variances.len() / 2]).max(0.0).sqrt() } else { 0.0 };
        (mean, (inflation / information).sqrt(), unevenness)
    });
    let prior_std = prior_std_m.max(1e-6);
    let (z_m, std_m) = match measured {
        Some((z, s, _)) => {
            let (wm, wp) = (1.0 / (s * s), 1.0 / (prior_std * prior_std));
            ((wm * z + wp * prior_z_m) / (wm + wp), (1.0 / (wm + wp)).sqrt())
        }
        None => (prior_z_m, prior_std),
    };
    FloorEstimate {
        z_m,
        std_m,
        measured_z_m: measured.map(|m| m.0),
        measured_std_m: measured.map(|m| m.1),
        unevenness_std_m: measured.map_or(0.0, |m| m.2),
        items: usable.len(),
        prior_z_m,
        prior_std_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray_to(origin: [f64; 3], target: Point3<f64>, error_rad: f64) -> Ray {
        let origin = Point3::new(origin[0], origin[1], origin[2]);
        let d = (target - origin).normalize();
        // Turned by the error about a horizontal axis across the ray.
        let axis = Unit::new_normalize(d.cross(&Vector3::z()));
        let d = nalgebra::UnitQuaternion::from_axis_angle(&axis, error_rad) * d;
        Ray { origin, direction: Unit::new_normalize(d), angle_std_rad: 0.003, origin_std_m: 0.01 }
    }

    #[test]
    fn rays_from_a_moving_camera_fix_the_point_and_its_height() {
        let item = Point3::new(1.0, 0.5, -1.4);
        let rays: Vec<Ray> = (0..12)
            .map(|k| ray_to([0.2 + 0.08 * k as f64, 0.4, -0.5], item, if k % 2 == 0 { 0.002 } else { -0.002 }))
            .collect();
        let t = triangulate(&rays, None, Point3::new(1.0, 0.5, -1.0)).expect("a point");
        let p = Point3::from(t.point);
        assert!((p - item).norm() < 0.01, "{t:?}");
        assert!(t.z_std_m() < 0.05 && t.z_std_m() > 0.0, "{t:?}");
        // A wrong prior with a loose std yields to the rays; a tight one holds.
        let loose = triangulate(&rays, Some((-1.0, 0.3)), Point3::new(1.0, 0.5, -1.0)).unwrap();
        assert!((loose.point[2] - item.z).abs() < 0.02, "{loose:?}");
        let tight = triangulate(&rays, Some((-1.0, 1e-4)), Point3::new(1.0, 0.5, -1.0)).unwrap();
        assert!((tight.point[2] + 1.0).abs() < 1e-3, "{tight:?}");
    }

    #[test]
    fn one_ray_needs_the_prior_and_a_wild_ray_is_down_weighted() {
        let item = Point3::new(0.0, 0.0, -1.2);
        let one = [ray_to([0.0, -1.0, -0.4], item, 0.0)];
        assert!(triangulate(&one, None, item).is_none());
        let held = triangulate(&one, Some((-1.2, 0.01)), Point3::origin()).unwrap();
        assert!((Point3::from(held.point) - item).norm() < 0.01, "{held:?}");
        let mut rays: Vec<Ray> = (0..10).map(|k| ray_to([-0.5 + 0.1 * k as f64, -1.0, -0.4], item, 0.0)).collect();
        rays.push(ray_to([0.0, -1.0, -0.4], item, 0.2));
        let t = triangulate(&rays, None, Point3::new(0.0, 0.0, -1.0)).unwrap();
        assert!((Point3::from(t.point) - item).norm() < 0.02, "{t:?}");
    }

    #[test]
    fn the_floor_is_the_items_heights_combined_with_the_prior() {
        let heights = [(-1.49, 0.01), (-1.51, 0.01), (-1.50, 0.02), (-0.2, 0.01)];
        let f = estimate_floor(&heights, -1.0, 0.5);
        assert!((f.z_m + 1.5).abs() < 0.02, "{f:?}");
        assert_eq!(f.items, 4);
        let flat: Vec<(f64, f64)> =
            (0..9).map(|k| (-1.5 + if k % 2 == 0 { 0.004 } else { -0.004 }, 0.005)).chain([(-0.2, 0.01)]).collect();
        let f = estimate_floor(&flat, -1.0, 0.5);
        assert!(f.unevenness_std_m < 0.01, "a flat floor with one outlier: {f:?}");
        let sloped: Vec<(f64, f64)> = (0..10).map(|k| (-1.0 - 0.03 * k as f64, 0.005)).collect();
        let f = estimate_floor(&sloped, -1.0, 0.5);
        assert!(f.unevenness_std_m > 0.05 && f.unevenness_std_m < 0.2, "a slope: {f:?}");
        let none = estimate_floor(&[], -1.0, 0.5);
        assert_eq!((none.z_m, none.std_m, none.measured_z_m), (-1.0, 0.5, None));
    }
}
