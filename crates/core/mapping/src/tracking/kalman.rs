//! SORT's constant-velocity Kalman filter on one bounding box.
//!
//! # State
//!
//! Seven components, as in Bewley et al. (2016), section 3.2:
//!
//! | index | symbol | meaning | unit |
//! |---|---|---|---|
//! | 0 | `u` | box centre, x | px |
//! | 1 | `v` | box centre, y | px |
//! | 2 | `s` | area, width x height | px² |
//! | 3 | `r` | aspect ratio, width / height | – |
//! | 4 | `u'` | centre x velocity | px / frame |
//! | 5 | `v'` | centre y velocity | px / frame |
//! | 6 | `s'` | area rate | px² / frame |
//!
//! The aspect ratio is modelled as constant (no rate). A measurement is
//! `[u, v, s, r]` computed from an observed box. Time advances one *frame*
//! per [`BoxKalmanFilter::predict`]; velocities are per frame, not per second.
//!
//! # Noise
//!
//! [`MotionNoise::default`] holds the values of SORT's reference
//! implementation, which the paper leaves unstated beyond "the velocity
//! components are initialised with a large covariance": all covariances are
//! diagonal, in the state's units squared:
//!
//! * initial state variance: 10 for `u, v, s, r`, 10⁴ for the velocities;
//! * process noise: 1 for `u, v, s, r`, 0.01 for `u', v'`, 10⁻⁴ for `s'`;
//! * measurement noise: 1 for `u, v`, 10 for `s, r`.
//!
//! # Negative areas
//!
//! A shrinking box extrapolated far enough would reach a negative area. Like
//! SORT, [`BoxKalmanFilter::predict`] zeroes the area rate first whenever
//! `s + s'` would not be positive, so the predicted area stays the current
//! one. [`BoxKalmanFilter::bbox`] additionally maps any non-positive area or
//! aspect ratio to an empty box at the centre.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

type StateVector = SVector<f64, 7>;
type StateMatrix = SMatrix<f64, 7, 7>;
type MeasurementVector = SVector<f64, 4>;
type MeasurementMatrix = SMatrix<f64, 4, 7>;

/// Diagonal noise model of [`BoxKalmanFilter`], variances in the state's
/// units squared (see the [module docs](self) for the order and units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionNoise {
    /// Variance of the initial state, `[u, v, s, r, u', v', s']`.
    pub initial_variance: [f64; 7],
    /// Process noise added per frame, `[u, v, s, r, u', v', s']`.
    pub process_variance: [f64; 7],
    /// Measurement noise, `[u, v, s, r]`.
    pub measurement_variance: [f64; 4],
}

impl Default for MotionNoise {
    /// SORT's values (module docs).
    fn default() -> Self {
        Self {
            initial_variance: [10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4],
            process_variance: [1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4],
            measurement_variance: [1.0, 1.0, 10.0, 10.0],
        }
    }
}

/// A constant-velocity Kalman filter on `[u, v, s, r, u', v', s']` (centre,
/// area, aspect ratio and the rates of the first three), one per track.
///
/// Plain arrays inside, so that the filter (and a tracker holding filters)
/// is `Clone`, comparable and serialisable; the arithmetic goes through
/// nalgebra's fixed-size matrices.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxKalmanFilter {
    /// State `[u, v, s, r, u', v', s']`.
    state: [f64; 7],
    /// State covariance, row-major (`covariance[row][col]`).
    covariance: [[f64; 7]; 7],
}

impl BoxKalmanFilter {
    /// A filter at the measured box with zero velocity and
    /// [`MotionNoise::initial_variance`].
    ///
    /// `bbox` is `[x_min, y_min, x_max, y_max]` with positive width and height
    /// (the tracker only passes such boxes).
    pub fn new(bbox: &[f64; 4], noise: &MotionNoise) -> Self {
        let z = measurement_from_bbox(bbox);
        let mut state = [0.0; 7];
        state[..4].copy_from_slice(&z);
        let mut covariance = [[0.0; 7]; 7];
        for (k, row) in covariance.iter_mut().enumerate() {
            row[k] = noise.initial_variance[k];
        }
        Self { state, covariance }
    }

    /// The state `[u, v, s, r, u', v', s']`.
    pub fn state(&self) -> [f64; 7] {
        self.state
    }

    /// The state covariance, row-major.
    pub fn covariance(&self) -> [[f64; 7]; 7] {
        self.covariance
    }

    /// Moves the box centre by (`du`, `dv`) pixels, velocities and
    /// covariance unchanged: camera-motion compensation, where the shift is
    /// the image motion the camera's own motion explains.
    pub fn translate(&mut self, du: f64, dv: f64) {
        self.state[0] += du;
        self.state[1] += dv;
    }

    /// The current estimate as `[x_min, y_min, x_max, y_max]`.
    pub fn bbox(&self) -> [f64; 4] {
        bbox_from_state(&self.state)
    }

    /// Advances one frame: `x <- F x`, `P <- F P Fᵀ + Q`, with the area rate
    /// zeroed first if it would drive the area to zero or below.
    pub fn predict(&mut self, noise: &MotionNoise) {
        if self.state[2] + self.state[6] <= 0.0 {
            self.state[6] = 0.0;
        }
        let f = transition();
        let x = f * self.state_vector();
        let q = StateMatrix::from_diagonal(&StateVector::from(noise.process_variance));
        let p = f * self.covariance_matrix() * f.transpose() + q;
        self.store(&x, &p);
    }

    /// Corrects the estimate with an observed box (`[x_min, y_min, x_max,
    /// y_max]`, positive width and height).
    ///
    /// The covariance update uses the Joseph form
    /// `P <- (I - K H) P (I - K H)ᵀ + K R Kᵀ`, which keeps it symmetric and
    /// positive semi-definite. If the innovation covariance cannot be
    /// inverted (never with positive measurement noise) the filter is left
    /// unchanged.
    pub fn update(&mut self, bbox: &[f64; 4], noise: &MotionNoise) {
        let z = MeasurementVector::from(measurement_from_bbox(bbox));
        let h = observation();
        let r = SMatrix::<f64, 4, 4>::from_diagonal(&MeasurementVector::from(noise.measurement_variance));
        let x = self.state_vector();
        let p = self.covariance_matrix();
        let innovation = z - h * x;
        let innovation_covariance = h * p * h.transpose() + r;
        let Some(s_inverse) =
            innovation_covariance.cholesky().map(|c| c.inverse()).or_else(|| innovation_covariance.try_inverse())
        else {
            return;
        };
        let gain = p * h.transpose() * s_inverse;
        let x = x + gain * innovation;
        let i_kh = StateMatrix::identity() - gain * h;
        let p = i_kh * p * i_kh.transpose() + gain * r * gain.transpose();
        self.store(&x, &p);
    }

    fn state_vector(&self) -> StateVector {
        StateVector::from(self.state)
    }

    fn covariance_matrix(&self) -> StateMatrix {
        StateMatrix::from_fn(|i, j| self.covariance[i][j])
    }

    fn store(&mut self, x: &StateVector, p: &StateMatrix) {
        for k in 0..7 {
            self.state[k] = x[k];
            for j in 0..7 {
                self.covariance[k][j] = p[(k, j)];
            }
        }
    }
}

/// `F`: constant velocity for `u`, `v`, `s` over one frame.
fn transition() -> StateMatrix {
    let mut f = StateMatrix::identity();
    f[(0, 4)] = 1.0;
    f[(1, 5)] = 1.0;
    f[(2, 6)] = 1.0;
    f
}

/// `H`: the first four state components are measured.
fn observation() -> MeasurementMatrix {
    MeasurementMatrix::from_fn(|i, j| if i == j { 1.0 } else { 0.0 })
}

/// `[x_min, y_min, x_max, y_max]` -> `[u, v, s, r]`.
pub fn measurement_from_bbox(bbox: &[f64; 4]) -> [f64; 4] {
    let width = bbox[2] - bbox[0];
    let height = bbox[3] - bbox[1];
    [bbox[0] + width / 2.0, bbox[1] + height / 2.0, width * height, width / height]
}

/// `[u, v, s, r, ...]` -> `[x_min, y_min, x_max, y_max]`: width `sqrt(s r)`,
/// height `s / width`. A non-positive (or NaN) area or aspect ratio gives an
/// empty box at the centre.
pub fn bbox_from_state(state: &[f64; 7]) -> [f64; 4] {
    let (u, v, s, r) = (state[0], state[1], state[2], state[3]);
    let (width, height) = if s > 0.0 && r > 0.0 {
        let width = (s * r).sqrt();
        (width, s / width)
    } else {
        (0.0, 0.0)
    };
    [u - width / 2.0, v - height / 2.0, u + width / 2.0, v + height / 2.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_abs_diff(a: &[f64; 4], b: &[f64; 4]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn box_state_round_trip() {
        let bbox = [10.0, 20.0, 50.0, 100.0];
        let z = measurement_from_bbox(&bbox);
        assert_eq!(z, [30.0, 60.0, 3200.0, 0.5]);
        let state = [z[0], z[1], z[2], z[3], 0.0, 0.0, 0.0];
        assert!(max_abs_diff(&bbox_from_state(&state), &bbox) < 1e-12);
        // Degenerate states give an empty box, not NaN.
        let empty = bbox_from_state(&[5.0, 6.0, -1.0, 2.0, 0.0, 0.0, 0.0]);
        assert_eq!(empty, [5.0, 6.0, 5.0, 6.0]);
    }

    /// (c) With exact boxes moving at constant velocity the one-frame
    /// prediction converges to the true next box.
    #[test]
    fn prediction_converges_on_constant_velocity() {
        let noise = MotionNoise::default();
        // Centre moves (3.5, -1.25) px/frame, width and height fixed...
        let moving = |t: f64| [100.0 + 3.5 * t, 200.0 - 1.25 * t, 140.0 + 3.5 * t, 260.0 - 1.25 * t];
        // ... and a box whose area grows linearly at a fixed aspect ratio,
        // the other motion the model describes exactly.
        let growing =
            |t: f64| bbox_from_state(&[300.0 + 2.0 * t, 200.0 + 1.5 * t, 2000.0 + 60.0 * t, 0.8, 0.0, 0.0, 0.0]);
        for (name, truth) in [("moving", &moving as &dyn Fn(f64) -> [f64; 4]), ("growing", &growing)] {
            let mut filter = BoxKalmanFilter::new(&truth(0.0), &noise);
            let mut errors = Vec::new();
            for t in 1..=80 {
                filter.predict(&noise);
                errors.push(max_abs_diff(&filter.bbox(), &truth(t as f64)));
                filter.update(&truth(t as f64), &noise);
            }
            let first = errors[0];
            let last = *errors.last().expect("80 frames");
            assert!(first > 1.0, "{name}: early prediction error {first} (velocity unknown)");
            assert!(last < 1e-4, "{name}: prediction error after 80 frames {last} px");
            // Monotone improvement over the last frames.
            assert!(errors[79] <= errors[40] && errors[40] <= errors[10], "{name}: {errors:?}");
        }
    }

    #[test]
    fn predicted_area_never_negative() {
        let noise = MotionNoise::default();
        // A box shrinking fast: area 400 -> 100 -> 25.
        let mut filter = BoxKalmanFilter::new(&[0.0, 0.0, 20.0, 20.0], &noise);
        filter.predict(&noise);
        filter.update(&[5.0, 5.0, 15.0, 15.0], &noise);
        filter.predict(&noise);
        filter.update(&[7.5, 7.5, 12.5, 12.5], &noise);
        for _ in 0..50 {
            filter.predict(&noise);
            assert!(filter.state()[2] > 0.0, "area {}", filter.state()[2]);
            let bbox = filter.bbox();
            assert!(bbox.iter().all(|c| c.is_finite()) && bbox[2] >= bbox[0] && bbox[3] >= bbox[1]);
        }
    }

    #[test]
    fn covariance_stays_symmetric() {
        let noise = MotionNoise::default();
        let mut filter = BoxKalmanFilter::new(&[0.0, 0.0, 10.0, 30.0], &noise);
        for t in 0..30 {
            filter.predict(&noise);
            if t % 3 != 0 {
                let x = t as f64 * 2.0;
                filter.update(&[x, 0.0, x + 10.0, 30.0], &noise);
            }
        }
        let p = filter.covariance();
        for (i, row) in p.iter().enumerate() {
            assert!(row[i] > 0.0);
            for (j, &value) in row.iter().enumerate() {
                assert!((value - p[j][i]).abs() <= 1e-9 * (1.0 + value.abs()));
            }
        }
    }
}
