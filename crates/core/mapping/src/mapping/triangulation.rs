//! Litter positions without the flat-floor assumption: every confirmed track
//! is seen along many rays (one per frame, from the ROV camera at that
//! frame's pose), and the point nearest to all of them, weighted by how far
//! each ray may be off, is where the item is, height included. The heights
//! of all items give the floor's.

use nalgebra::{Matrix3, Point3, Unit, Vector2, Vector3};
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

/// The floor as the items' triangulated heights say it is: a plane
/// `z = z_m + slope[0]·x + slope[1]·y` (a pool's floor is flat or slopes
/// towards a deep end).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FloorEstimate {
    /// The floor's z at the world origin, metres: the profile's value while
    /// the items' heights agree with it (within three stds), else the items'
    /// heights combined with it as a prior.
    pub z_m: f64,
    /// Its std, metres.
    pub std_m: f64,
    /// The floor's rise per metre along x and y.
    pub slope: [f64; 2],
    /// Covariance of (z_m, slope x, slope y), row-major.
    pub covariance: [f64; 9],
    /// The items' heights alone (without the height prior), at the origin, metres.
    pub measured_z_m: Option<f64>,
    /// Their std, metres.
    pub measured_std_m: Option<f64>,
    /// How far the items' heights scatter about the plane beyond their own
    /// uncertainty (steps, items of different heights), metres: 0 for a
    /// plane floor measured well.
    pub unevenness_std_m: f64,
    /// Items whose heights were used.
    pub items: usize,
    /// The profile's floor height (the prior), metres.
    pub prior_z_m: f64,
    /// The prior's std, metres.
    pub prior_std_m: f64,
}

impl FloorEstimate {
    /// The floor's height at (x, y) and its std, metres.
    pub fn height_at(&self, x: f64, y: f64) -> (f64, f64) {
        let j = Vector3::new(1.0, x, y);
        let c = Matrix3::from_row_slice(&self.covariance);
        (self.z_m + self.slope[0] * x + self.slope[1] * y, (j.transpose() * c * j)[0].max(0.0).sqrt())
    }
}

/// A floor slope's prior std (per metre): pools slope by up to about 1 in 10
/// towards a deep end; flat floors are the usual case.
pub const SLOPE_PRIOR_STD: f64 = 0.1;

/// χ² (two degrees of freedom) the fitted slope must exceed for the floor
/// to be taken as sloped: 95%.
pub const SLOPE_SIGNIFICANCE_CHI2: f64 = 5.99;
/// The items' measured floor height confirms the profile's while within
/// this many of its stds.
const PROFILE_AGREEMENT_SIGMAS: f64 = 3.0;
/// The slope prior's std of a floor taken as flat (in effect: none).
const FLAT_SLOPE_STD: f64 = 1e-6;

/// One item's floor height, from its triangulation (already lowered by the
/// item's own height): where it lies and the floor's z there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorSample {
    /// World x, y, metres.
    pub xy: [f64; 2],
    /// The floor's z there, metres.
    pub z_m: f64,
    /// Its std, metres.
    pub std_m: f64,
}

/// Fits the floor's plane to the items' heights robustly (Huber-weighted
/// least squares; the slopes with a prior of [`SLOPE_PRIOR_STD`], and kept
/// only when significant), its
/// covariance inflated by the residuals' scatter when they disagree more
/// than their stds say, and with the profile's height as a prior.
pub fn estimate_floor(samples: &[FloorSample], prior_z_m: f64, prior_std_m: f64) -> FloorEstimate {
    let usable: Vec<FloorSample> = samples
        .iter()
        .copied()
        .filter(|s| s.z_m.is_finite() && s.std_m.is_finite() && s.std_m > 0.0 && s.xy.iter().all(|v| v.is_finite()))
        .collect();
    let prior_std = prior_std_m.max(1e-6);
    // (plane, covariance, residuals normalised) with or without the height prior.
    let fit = |height_prior: bool, slope_std: f64| -> Option<(Vector3<f64>, Matrix3<f64>, f64)> {
        if usable.is_empty() {
            return None;
        }
        let mut huber = vec![1.0; usable.len()];
        let mut plane = Vector3::new(prior_z_m, 0.0, 0.0);
        let mut information = Matrix3::zeros();
        for _ in 0..20 {
            information = Matrix3::from_diagonal(&Vector3::new(
                if height_prior { 1.0 / (prior_std * prior_std) } else { 0.0 },
                1.0 / (slope_std * slope_std),
                1.0 / (slope_std * slope_std),
            ));
            let mut weighted =
                Vector3::new(if height_prior { prior_z_m / (prior_std * prior_std) } else { 0.0 }, 0.0, 0.0);
            for (s, h) in usable.iter().zip(&huber) {
                let j = Vector3::new(1.0, s.xy[0], s.xy[1]);
                let w = h / (s.std_m * s.std_m);
                information += j * j.transpose() * w;
                weighted += j * (s.z_m * w);
            }
            let next = information.try_inverse()? * weighted;
            let moved = (next - plane).norm();
            plane = next;
            for (s, h) in usable.iter().zip(huber.iter_mut()) {
                let d = ((s.z_m - plane_at(&plane, s.xy)) / s.std_m).abs();
                *h = if d <= HUBER_K { 1.0 } else { HUBER_K / d };
            }
            if moved < 1e-9 {
                break;
            }
        }
        // The scatter by the normalised residuals' median absolute value
        // (an item on a box or a missed outlier does not widen it).
        let mut residuals: Vec<f64> =
            usable.iter().map(|s| ((s.z_m - plane_at(&plane, s.xy)) / s.std_m).abs()).collect();
        residuals.sort_by(f64::total_cmp);
        let mad = 1.4826 * residuals[residuals.len() / 2];
        let inflation = if usable.len() > 3 { (mad * mad).max(1.0) } else { 1.0 };
        Some((plane, information.try_inverse()? * inflation, mad))
    };
    // A plane only when the items say the floor slopes: its slope must
    // differ from zero by more than chance (χ² of two degrees of freedom at
    // 95%); otherwise the floor is flat, and its height is measured from
    // every item without a slope's extra variance.
    let sloped = fit(false, SLOPE_PRIOR_STD).and_then(|(plane, covariance, _)| {
        let slope = Vector2::new(plane[1], plane[2]);
        let c = covariance.fixed_view::<2, 2>(1, 1).into_owned().try_inverse()?;
        ((slope.transpose() * c * slope)[0] > SLOPE_SIGNIFICANCE_CHI2).then_some(())
    });
    let slope_std = if sloped.is_some() { SLOPE_PRIOR_STD } else { FLAT_SLOPE_STD };
    let measured = fit(false, slope_std);
    let unevenness = measured.as_ref().map_or(0.0, |(plane, _, _)| {
        // The scatter the items' own stds do not explain, robustly.
        if usable.len() <= 3 {
            return 0.0;
        }
        let mut deviations: Vec<f64> = usable.iter().map(|s| (s.z_m - plane_at(plane, s.xy)).abs()).collect();
        deviations.sort_by(f64::total_cmp);
        let mut variances: Vec<f64> = usable.iter().map(|s| s.std_m * s.std_m).collect();
        variances.sort_by(f64::total_cmp);
        let spread = 1.4826 * deviations[deviations.len() / 2];
        (spread * spread - variances[variances.len() / 2]).max(0.0).sqrt()
    });
    let (plane, covariance) = match fit(true, slope_std) {
        Some((plane, covariance, _)) => (plane, covariance),
        None => {
            let slope_variance = FLAT_SLOPE_STD * FLAT_SLOPE_STD;
            (
                Vector3::new(prior_z_m, 0.0, 0.0),
                Matrix3::from_diagonal(&Vector3::new(prior_std * prior_std, slope_variance, slope_variance)),
            )
        }
    };
    let mut covariance = (covariance + covariance.transpose()) * 0.5;
    let mut plane = plane;
    // The profile's height stands while the items agree with it (within
    // three of their stds): triangulated heights carry a small bias of their
    // own (the box centre of an item seen from different sides is not one
    // point), which a floor the user measured does not.
    let agrees = match &measured {
        Some((m, c, _)) if sloped.is_none() => {
            (m[0] - prior_z_m).abs() <= PROFILE_AGREEMENT_SIGMAS * c[(0, 0)].max(0.0).sqrt()
        }
        _ => false,
    };
    if agrees {
        plane = Vector3::new(prior_z_m, 0.0, 0.0);
        covariance = measured.as_ref().map_or(covariance, |(_, c, _)| *c);
    }
    if sloped.is_none() {
        // Flat: the slopes are zero, not merely tiny.
        plane[1] = 0.0;
        plane[2] = 0.0;
        for k in 1..3 {
            for j in 0..3 {
                covariance[(k, j)] = 0.0;
                covariance[(j, k)] = 0.0;
            }
        }
    }
    FloorEstimate {
        z_m: plane[0],
        std_m: covariance[(0, 0)].max(0.0).sqrt(),
        slope: [plane[1], plane[2]],
        covariance: covariance.transpose().as_slice().try_into().unwrap_or([0.0; 9]),
        measured_z_m: measured.as_ref().map(|m| m.0[0]),
        measured_std_m: measured.as_ref().map(|m| m.1[(0, 0)].max(0.0).sqrt()),
        unevenness_std_m: unevenness,
        items: usable.len(),
        prior_z_m,
        prior_std_m,
    }
}

fn plane_at(plane: &Vector3<f64>, xy: [f64; 2]) -> f64 {
    plane[0] + plane[1] * xy[0] + plane[2] * xy[1]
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

    fn samples(points: &[(f64, f64, f64, f64)]) -> Vec<FloorSample> {
        points.iter().map(|&(x, y, z, std_m)| FloorSample { xy: [x, y], z_m: z, std_m }).collect()
    }

    #[test]
    fn the_floor_is_the_items_heights_combined_with_the_prior() {
        let flat: Vec<(f64, f64, f64, f64)> = (0..9)
            .map(|k| {
                (
                    k as f64 * 0.3 - 1.2,
                    (k % 3) as f64 * 0.4 - 0.4,
                    -1.5 + if k % 2 == 0 { 0.004 } else { -0.004 },
                    0.005,
                )
            })
            .chain([(0.3, 0.2, -0.2, 0.01)])
            .collect();
        let f = estimate_floor(&samples(&flat), -1.0, 0.5);
        assert!((f.z_m + 1.5).abs() < 0.01 && f.slope[0].abs() < 0.01 && f.slope[1].abs() < 0.01, "{f:?}");
        assert_eq!(f.items, 10);
        assert!(f.unevenness_std_m < 0.01, "a flat floor with one outlier: {f:?}");
        // A deep end: the plane's slope is measured, and the items fit it.
        let sloped: Vec<(f64, f64, f64, f64)> = (0..12)
            .map(|k| (k as f64 * 0.25 - 1.4, (k % 4) as f64 * 0.3 - 0.45, 0.0, 0.02))
            .map(|(x, y, _, s)| (x, y, -1.2 + 0.06 * x, s))
            .collect();
        let f = estimate_floor(&samples(&sloped), -1.0, 0.5);
        assert!((f.z_m + 1.2).abs() < 0.01 && (f.slope[0] - 0.06).abs() < 0.01, "{f:?}");
        assert!(f.unevenness_std_m < 0.01, "{f:?}");
        let (z, std) = f.height_at(1.0, 0.0);
        assert!((z + 1.14).abs() < 0.01 && std > 0.0 && std < 0.02, "{z} {std}");
        let none = estimate_floor(&[], -1.0, 0.5);
        assert_eq!((none.z_m, none.std_m, none.measured_z_m, none.slope), (-1.0, 0.5, None, [0.0, 0.0]));
    }
}
