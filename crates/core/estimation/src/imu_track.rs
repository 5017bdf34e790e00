//! The IMU's accelerations integrated into a horizontal track.
//!
//! Turned into the IMU's world frame by its own orientation and integrated
//! twice, the specific force gives the ROV's displacement up to a start
//! position and velocity, drifting with the accelerometer's bias (quadratic
//! in time). Over seconds that is centimetres: enough to estimate the IMU's
//! yaw offset against the overhead fixes ([`crate::yaw_offset`]) and to
//! bridge a short exit from the overhead camera's view.

use nalgebra::{Complex, UnitQuaternion, Vector3};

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
    /// The IMU's origin in base_link, metres (from /tf_static; zero when
    /// unknown). The accelerations are the IMU's, the fixes base_link's: as
    /// the ROV turns, the IMU swings round base_link by this lever arm.
    pub position_in_base: Vector3<f64>,
}

/// An IMU gap longer than this breaks the integration, seconds.
const MAX_IMU_GAP_SECS: f64 = 0.25;

/// base_link's horizontal displacement in the IMU's world frame, integrated
/// twice from rest at the first sample of each stretch without gaps (the
/// IMU's swing about base_link taken out), with the double integral of the
/// IMU's heading (what a constant accelerometer bias adds).
pub struct ImuDisplacement {
    /// (stamp, [displacement, double integral of the IMU's x axis], stretch
    /// index), sorted by stamp.
    samples: Vec<(f64, [Complex<f64>; 2], usize)>,
}

impl ImuDisplacement {
    /// Integrates the samples (any order; non-finite ones are skipped).
    pub fn integrate(imu: &[ImuSample]) -> ImuDisplacement {
        // (stamp, [horizontal specific force, horizontal of the IMU's x
        // axis], horizontal lever arm), in the IMU's world frame.
        let mut usable: Vec<(f64, [Complex<f64>; 2], Complex<f64>)> = imu
            .iter()
            .filter_map(|s| {
                let a = s.orientation * s.linear_acceleration;
                let x = s.orientation * Vector3::x();
                let finite = s.stamp_secs.is_finite() && a.iter().chain(x.iter()).all(|v| v.is_finite());
                let lever = s.orientation * s.position_in_base;
                let finite = finite && lever.iter().all(|v| v.is_finite());
                finite.then(|| {
                    (s.stamp_secs, [Complex::new(a.x, a.y), Complex::new(x.x, x.y)], Complex::new(lever.x, lever.y))
                })
            })
            .collect();
        usable.sort_by(|a, b| a.0.total_cmp(&b.0));
        let zero = [Complex::new(0.0, 0.0); 2];
        let mut samples = Vec::with_capacity(usable.len());
        let (mut stretch, mut velocity, mut position) = (0, zero, zero);
        for (k, &(t, a, _)) in usable.iter().enumerate() {
            if k > 0 {
                let (t0, a0, _) = usable[k - 1];
                let dt = t - t0;
                if dt > MAX_IMU_GAP_SECS {
                    stretch += 1;
                    (velocity, position) = (zero, zero);
                } else {
                    for i in 0..2 {
                        let next = velocity[i] + (a0[i] + a[i]) * (0.5 * dt);
                        position[i] += (velocity[i] + next) * (0.5 * dt);
                        velocity[i] = next;
                    }
                }
            }
            // The IMU's displacement less its swing about base_link: base_link's.
            let swing = usable[k].2;
            samples.push((t, [position[0] - swing, position[1]], stretch));
        }
        ImuDisplacement { samples }
    }

    /// The integrals at `t` (linear between samples) and their stretch.
    pub fn at(&self, t: f64) -> Option<([Complex<f64>; 2], usize)> {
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
        let lerp = |i: usize| before.1[i] + (after.1[i] - before.1[i]) * w;
        Some(([lerp(0), lerp(1)], after.2))
    }
}
