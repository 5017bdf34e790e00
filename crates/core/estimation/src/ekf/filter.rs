//! The 15-state Kalman filters of robot_localization: `Ekf` (extended) and
//! `Ukf` (unscented) over `FilterBase`, as one [`Filter`] whose
//! [`FilterKind`] picks the prediction and correction.
//!
//! The state is laid out exactly as robot_localization lays it out (see [`index`]):
//! world-frame position and roll/pitch/yaw, body-frame linear velocity, body
//! angular rates and body linear acceleration.
//!
//! # Driving the filter
//!
//! [`Filter::process`] is robot_localization's `FilterBase::processMeasurement`:
//! the first measurement that selects anything initializes the filter, later ones
//! predict from the last measurement time to the measurement's stamp and then
//! correct. Measurements must be fed in stamp order (robot_localization sorts
//! them in a priority queue); an older measurement is still applied as a
//! correction, without a prediction and without moving the reference time back.
//! [`Filter::predict_to`] is the sensor-timeout path (predict only, then move the
//! reference time forward).
//!
//! # Deliberate differences from robot_localization
//!
//! * A selected value, or a selected entry of the measurement covariance, that is
//!   NaN or infinite rejects the whole measurement ([`Outcome::RejectedNonFinite`])
//!   and leaves the filter untouched. robot_localization instead drops just the
//!   offending member from the update (and does not check the covariance).
//! * A singular innovation covariance, or an update whose result is not finite,
//!   is rejected ([`Outcome::RejectedSingular`]) instead of poisoning the state.
//! * When the filter is initialized from a measurement, the covariance diagonal
//!   of the selected members is floored the same way a correction floors it
//!   (absolute value, at least 1e-9); robot_localization copies it verbatim.
//! * In `two_d_mode` the pseudo-measurement's variances are decoupled from the
//!   other members (see [`Measurement::force_two_d`]).
//! * [`Filter::predict`] and [`Filter::predict_to`] never predict backwards or over a
//!   non-finite interval.

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector, Vector3};
use std::f64::consts::PI;

/// Number of members of the state vector.
pub const STATE_SIZE: usize = 15;

/// Positions of the members in the state vector (robot_localization's `StateMembers`).
pub mod index {
    /// World-frame x position.
    pub const X: usize = 0;
    /// World-frame y position.
    pub const Y: usize = 1;
    /// World-frame z position.
    pub const Z: usize = 2;
    /// Roll (rotation about the body x axis).
    pub const ROLL: usize = 3;
    /// Pitch (rotation about the body y axis).
    pub const PITCH: usize = 4;
    /// Yaw (rotation about the world z axis).
    pub const YAW: usize = 5;
    /// Body-frame forward velocity.
    pub const VX: usize = 6;
    /// Body-frame lateral velocity.
    pub const VY: usize = 7;
    /// Body-frame vertical velocity.
    pub const VZ: usize = 8;
    /// Body roll rate.
    pub const VROLL: usize = 9;
    /// Body pitch rate.
    pub const VPITCH: usize = 10;
    /// Body yaw rate.
    pub const VYAW: usize = 11;
    /// Body-frame forward acceleration.
    pub const AX: usize = 12;
    /// Body-frame lateral acceleration.
    pub const AY: usize = 13;
    /// Body-frame vertical acceleration.
    pub const AZ: usize = 14;

    /// Names of the members, in state order (as robot_localization names them in
    /// its diagnostics).
    pub const NAMES: [&str; super::STATE_SIZE] =
        ["x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "vroll", "vpitch", "vyaw", "ax", "ay", "az"];
}

use index::*;

/// The state vector.
pub type StateVector = SVector<f64, STATE_SIZE>;
/// A state-sized square matrix (covariances, Jacobians).
pub type StateMatrix = SMatrix<f64, STATE_SIZE, STATE_SIZE>;

/// The filter's estimate after one measurement or prediction.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterStep {
    /// The filter's reference time after the step, seconds.
    pub stamp_secs: f64,
    /// The posterior state.
    pub state: StateVector,
    /// Its covariance.
    pub covariance: StateMatrix,
}

/// The members that are angles: their innovations and values are wrapped.
pub const ANGLE_MEMBERS: [usize; 3] = [ROLL, PITCH, YAW];

/// The members `two_d_mode` pins to zero: z, roll, pitch, vz, vroll, vpitch, az.
pub const TWO_D_MEMBERS: [usize; 7] = [Z, ROLL, PITCH, VZ, VROLL, VPITCH, AZ];

/// Variance of the `two_d_mode` pseudo-measurement (robot_localization's `forceTwoD`).
pub const TWO_D_VARIANCE: f64 = 1e-6;

/// Smallest measurement variance a correction uses (robot_localization's floor).
pub const MIN_MEASUREMENT_VARIANCE: f64 = 1e-9;

/// The smallest |cos(pitch)| the Euler-rate transform divides by, so that a
/// pitch of exactly ±90° gives huge but finite rates instead of NaN.
const MIN_COS_PITCH: f64 = 1e-9;

/// robot_localization's default `process_noise_covariance`: a diagonal of
/// (0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02,
/// 0.01, 0.01, 0.015).
pub fn default_process_noise_covariance() -> StateMatrix {
    StateMatrix::from_diagonal(&StateVector::from([
        0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015,
    ]))
}

/// robot_localization's default `initial_estimate_covariance`: 1e-9 on the diagonal.
pub fn default_initial_estimate_covariance() -> StateMatrix {
    StateMatrix::identity() * 1e-9
}

/// Wraps an angle to [-π, π).
///
/// Angles already in range are returned unchanged. A non-finite input gives NaN.
/// (ROS's `angles::normalize_angle`, which robot_localization uses, returns
/// (-π, π]; the two differ only at exactly ±π.)
pub fn wrap_angle(a: f64) -> f64 {
    if (-PI..PI).contains(&a) {
        return a;
    }
    if !a.is_finite() {
        return f64::NAN;
    }
    let tau = 2.0 * PI;
    let mut r = (a + PI).rem_euclid(tau) - PI;
    // rem_euclid may round up to exactly tau for inputs just below a multiple.
    if r >= PI {
        r -= tau;
    }
    if r < -PI {
        r = -PI;
    }
    r
}

/// One measurement, already expressed in the filter's frames: a full state-sized
/// value vector and covariance of which only the members flagged in `update` are
/// used.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Time of the measurement, in seconds (any epoch, the same for all measurements).
    pub stamp_secs: f64,
    /// Measured values; only the members selected by `update` are read.
    pub values: StateVector,
    /// Measurement covariance; only the rows/columns selected by `update` are read.
    pub covariance: StateMatrix,
    /// Which members this measurement measures.
    pub update: [bool; STATE_SIZE],
    /// Mahalanobis rejection threshold in standard deviations; the measurement is
    /// rejected when the squared distance is at least its square. `f64::MAX` (the
    /// default, as robot_localization's) never rejects a finite distance.
    pub mahalanobis_threshold: f64,
}

impl Measurement {
    /// An empty measurement at `stamp_secs`: zero values and covariance, nothing
    /// selected, no Mahalanobis threshold.
    pub fn new(stamp_secs: f64) -> Self {
        Measurement {
            stamp_secs,
            values: StateVector::zeros(),
            covariance: StateMatrix::zeros(),
            update: [false; STATE_SIZE],
            mahalanobis_threshold: f64::MAX,
        }
    }

    /// Selects `member` with the given value and variance (no cross-covariance is
    /// set). A `member` outside the state is ignored.
    pub fn select(&mut self, member: usize, value: f64, variance: f64) {
        if member < STATE_SIZE {
            self.values[member] = value;
            self.covariance[(member, member)] = variance;
            self.update[member] = true;
        }
    }

    /// The selected members, in state order.
    pub fn selected(&self) -> Vec<usize> {
        (0..STATE_SIZE).filter(|&i| self.update[i]).collect()
    }

    /// Applies robot_localization's `forceTwoD` (ros_filter.cpp): the
    /// [`TWO_D_MEMBERS`] are selected and measured as 0 with variance
    /// [`TWO_D_VARIANCE`].
    ///
    /// Unlike robot_localization, the cross-covariances between those members and
    /// every other member are zeroed too, so that a sensor's reported
    /// cross-terms cannot make the pseudo-measurement's covariance indefinite.
    pub fn force_two_d(&mut self) {
        for &i in &TWO_D_MEMBERS {
            self.values[i] = 0.0;
            for j in 0..STATE_SIZE {
                self.covariance[(i, j)] = 0.0;
                self.covariance[(j, i)] = 0.0;
            }
            self.covariance[(i, i)] = TWO_D_VARIANCE;
            self.update[i] = true;
        }
    }
}

/// What [`Filter::correct`] or [`Filter::process`] did with a measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// The filter was not initialized; its selected members were set from the
    /// measurement.
    Initialized,
    /// The correction was applied.
    Applied {
        /// The squared Mahalanobis distance of the innovation.
        squared_mahalanobis: f64,
    },
    /// The innovation's squared Mahalanobis distance was at least the square of
    /// the measurement's threshold; the filter was not corrected.
    RejectedMahalanobis {
        /// The squared Mahalanobis distance of the innovation.
        squared_mahalanobis: f64,
        /// The measurement's threshold, in standard deviations (not squared).
        threshold: f64,
    },
    /// A selected value or selected covariance entry was NaN or infinite (the
    /// first such member's index); the filter is untouched.
    RejectedNonFinite {
        /// State index of the first offending member.
        index: usize,
    },
    /// The measurement's stamp was NaN or infinite; the filter is untouched.
    RejectedNonFiniteStamp,
    /// The innovation covariance could not be inverted, or the update would
    /// have produced a non-finite state or covariance; the filter was not corrected.
    RejectedSingular,
    /// The measurement selected no member; nothing was done.
    Ignored,
}

impl Outcome {
    /// Whether the measurement changed the estimate (initialized or applied).
    pub fn is_accepted(&self) -> bool {
        matches!(self, Outcome::Initialized | Outcome::Applied { .. })
    }
}

/// How many measurements ended in each [`Outcome`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// [`Outcome::Initialized`].
    pub initialized: u64,
    /// [`Outcome::Applied`].
    pub applied: u64,
    /// [`Outcome::RejectedMahalanobis`].
    pub rejected_mahalanobis: u64,
    /// [`Outcome::RejectedNonFinite`] and [`Outcome::RejectedNonFiniteStamp`].
    pub rejected_non_finite: u64,
    /// [`Outcome::RejectedSingular`].
    pub rejected_singular: u64,
    /// [`Outcome::Ignored`].
    pub ignored: u64,
}

impl Counters {
    fn record(&mut self, outcome: Outcome) {
        match outcome {
            Outcome::Initialized => self.initialized += 1,
            Outcome::Applied { .. } => self.applied += 1,
            Outcome::RejectedMahalanobis { .. } => self.rejected_mahalanobis += 1,
            Outcome::RejectedNonFinite { .. } | Outcome::RejectedNonFiniteStamp => self.rejected_non_finite += 1,
            Outcome::RejectedSingular => self.rejected_singular += 1,
            Outcome::Ignored => self.ignored += 1,
        }
    }
}

/// The filter's fixed parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterParams {
    /// Process noise covariance Q, per second (the prediction adds `Q * dt`).
    pub process_noise_covariance: StateMatrix,
    /// Covariance before the first measurement.
    pub initial_estimate_covariance: StateMatrix,
    /// State before the first measurement (zero if `None`).
    pub initial_state: Option<StateVector>,
    /// Pin z, roll, pitch and their rates (and az) to zero, as robot_localization's
    /// `two_d_mode` does: every measurement gets the pseudo-measurement of
    /// [`Measurement::force_two_d`].
    pub two_d_mode: bool,
    /// Which filter: robot_localization's `ekf_node` or `ukf_node`.
    pub kind: FilterKind,
    /// robot_localization's `dynamic_process_noise_covariance`: the pose block
    /// of Q (x, y, z, roll, pitch, yaw) is scaled by the squared norm of the
    /// state's body velocity (linear and angular) at each prediction, so a
    /// robot at rest stops accumulating pose uncertainty.
    pub dynamic_process_noise_covariance: bool,
}

/// The two filters of robot_localization.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FilterKind {
    /// `ekf_node`: the extended filter, linearized with the analytic Jacobian.
    Extended,
    /// `ukf_node`: the unscented filter, with its sigma-point constants.
    Unscented(UnscentedParams),
}

impl std::fmt::Display for FilterKind {
    /// Which robot_localization node this filter is, and its constants.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FilterKind::Extended => write!(f, "EKF (ekf_node)"),
            FilterKind::Unscented(u) => {
                write!(f, "UKF (ukf_node: alpha {}, kappa {}, beta {})", u.alpha, u.kappa, u.beta)
            }
        }
    }
}

/// `ukf_node`'s sigma-point constants (its parameters `alpha`, `kappa`,
/// `beta`; defaults 0.001, 0, 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnscentedParams {
    /// Spread of the sigma points around the mean.
    pub alpha: f64,
    /// Secondary scaling (usually 0).
    pub kappa: f64,
    /// Prior knowledge of the distribution (2 is optimal for a Gaussian).
    pub beta: f64,
}

impl Default for UnscentedParams {
    fn default() -> Self {
        UnscentedParams { alpha: 0.001, kappa: 0.0, beta: 2.0 }
    }
}

impl UnscentedParams {
    /// λ = α²(n + κ) − n.
    fn lambda(&self) -> f64 {
        let n = STATE_SIZE as f64;
        self.alpha * self.alpha * (n + self.kappa) - n
    }

    /// The weights of the 2n + 1 sigma points: (for the mean, for the
    /// covariance) of the central point, then the weight every other point
    /// has in both.
    fn weights(&self) -> (f64, f64, f64) {
        let n = STATE_SIZE as f64;
        let lambda = self.lambda();
        let mean0 = lambda / (n + lambda);
        let covariance0 = mean0 + (1.0 - self.alpha * self.alpha + self.beta);
        (mean0, covariance0, 1.0 / (2.0 * (n + lambda)))
    }
}

impl Default for FilterParams {
    /// robot_localization's defaults: its default Q, P0 = 1e-9·I, zero initial
    /// state, 3D, the extended filter, fixed Q.
    fn default() -> Self {
        FilterParams {
            process_noise_covariance: default_process_noise_covariance(),
            initial_estimate_covariance: default_initial_estimate_covariance(),
            initial_state: None,
            two_d_mode: false,
            kind: FilterKind::Extended,
            dynamic_process_noise_covariance: false,
        }
    }
}

/// Rotation from body to world: Rz(yaw)·Ry(pitch)·Rx(roll), and its partial
/// derivatives with respect to roll, pitch and yaw.
struct Rotation {
    r: Matrix3<f64>,
    d_roll: Matrix3<f64>,
    d_pitch: Matrix3<f64>,
    d_yaw: Matrix3<f64>,
}

fn rotation(roll: f64, pitch: f64, yaw: f64) -> Rotation {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    #[rustfmt::skip]
    let rx = Matrix3::new(
        1.0, 0.0, 0.0,
        0.0, cr, -sr,
        0.0, sr, cr,
    );
    #[rustfmt::skip]
    let drx = Matrix3::new(
        0.0, 0.0, 0.0,
        0.0, -sr, -cr,
        0.0, cr, -sr,
    );
    #[rustfmt::skip]
    let ry = Matrix3::new(
        cp, 0.0, sp,
        0.0, 1.0, 0.0,
        -sp, 0.0, cp,
    );
    #[rustfmt::skip]
    let dry = Matrix3::new(
        -sp, 0.0, cp,
        0.0, 0.0, 0.0,
        -cp, 0.0, -sp,
    );
    #[rustfmt::skip]
    let rz = Matrix3::new(
        cy, -sy, 0.0,
        sy, cy, 0.0,
        0.0, 0.0, 1.0,
    );
    #[rustfmt::skip]
    let drz = Matrix3::new(
        -sy, -cy, 0.0,
        cy, -sy, 0.0,
        0.0, 0.0, 0.0,
    );
    Rotation { r: rz * ry * rx, d_roll: rz * ry * drx, d_pitch: rz * dry * rx, d_yaw: drz * ry * rx }
}

/// The Euler-rate transform T(roll, pitch) (body rates → roll/pitch/yaw rates)
/// and its partial derivatives with respect to roll and pitch.
struct EulerRates {
    t: Matrix3<f64>,
    d_roll: Matrix3<f64>,
    d_pitch: Matrix3<f64>,
}

fn euler_rates(roll: f64, pitch: f64) -> EulerRates {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp_raw) = pitch.sin_cos();
    let cp = if cp_raw.abs() < MIN_COS_PITCH {
        if cp_raw < 0.0 {
            -MIN_COS_PITCH
        } else {
            MIN_COS_PITCH
        }
    } else {
        cp_raw
    };
    let tp = sp / cp;
    let sec = 1.0 / cp;
    let sec2 = sec * sec;
    #[rustfmt::skip]
    let t = Matrix3::new(
        1.0, sr * tp, cr * tp,
        0.0, cr, -sr,
        0.0, sr * sec, cr * sec,
    );
    #[rustfmt::skip]
    let d_roll = Matrix3::new(
        0.0, cr * tp, -sr * tp,
        0.0, -sr, -cr,
        0.0, cr * sec, -sr * sec,
    );
    // d(tan p)/dp = sec²p, d(sec p)/dp = sec p · tan p
    #[rustfmt::skip]
    let d_pitch = Matrix3::new(
        0.0, sr * sec2, cr * sec2,
        0.0, 0.0, 0.0,
        0.0, sr * sec * tp, cr * sec * tp,
    );
    EulerRates { t, d_roll, d_pitch }
}

fn vec3(x: &StateVector, first: usize) -> Vector3<f64> {
    Vector3::new(x[first], x[first + 1], x[first + 2])
}

pub(crate) fn wrap_state_angles(x: &mut StateVector) {
    for &i in &ANGLE_MEMBERS {
        x[i] = wrap_angle(x[i]);
    }
}

pub(crate) fn symmetrize(p: &mut StateMatrix) {
    for i in 0..STATE_SIZE {
        for j in (i + 1)..STATE_SIZE {
            let m = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = m;
            p[(j, i)] = m;
        }
    }
}

/// A·B, skipping A's zero entries (the Jacobian and I − KH are sparse). Plain
/// loops rather than nalgebra's generic product, which is slow in debug builds.
fn mul_sparse_left(a: &StateMatrix, b: &StateMatrix) -> StateMatrix {
    let mut out = StateMatrix::zeros();
    let (a, bs) = (a.as_slice(), b.as_slice());
    let o = out.as_mut_slice();
    // Column-major: element (r, c) is at c * STATE_SIZE + r.
    for k in 0..STATE_SIZE {
        for r in 0..STATE_SIZE {
            let ark = a[k * STATE_SIZE + r];
            if ark != 0.0 {
                for c in 0..STATE_SIZE {
                    o[c * STATE_SIZE + r] += ark * bs[c * STATE_SIZE + k];
                }
            }
        }
    }
    out
}

/// A·Bᵀ, skipping B's zero entries.
fn mul_transpose_sparse_right(a: &StateMatrix, b: &StateMatrix) -> StateMatrix {
    let mut out = StateMatrix::zeros();
    let (as_, bs) = (a.as_slice(), b.as_slice());
    let o = out.as_mut_slice();
    // out[:, c] += a[:, k] · b[c, k]
    for k in 0..STATE_SIZE {
        for c in 0..STATE_SIZE {
            let bck = bs[k * STATE_SIZE + c];
            if bck != 0.0 {
                let a_col = &as_[k * STATE_SIZE..(k + 1) * STATE_SIZE];
                let o_col = &mut o[c * STATE_SIZE..(c + 1) * STATE_SIZE];
                for (o_rc, a_rk) in o_col.iter_mut().zip(a_col) {
                    *o_rc += a_rk * bck;
                }
            }
        }
    }
    out
}

/// A·P·Aᵀ for a sparse A.
fn sandwich(a: &StateMatrix, p: &StateMatrix) -> StateMatrix {
    mul_transpose_sparse_right(&mul_sparse_left(a, p), a)
}

fn all_finite<I: IntoIterator<Item = f64>>(values: I) -> bool {
    values.into_iter().all(f64::is_finite)
}

/// The transition function f(x, dt): robot_localization's 3D omnidirectional
/// kinematic model.
///
/// position += R(roll, pitch, yaw)·(v·dt + ½·a·dt²); roll/pitch/yaw += T(roll,
/// pitch)·ω·dt; v += a·dt; rates and accelerations are constant; angles are
/// wrapped afterwards.
pub fn transition(x: &StateVector, dt: f64) -> StateVector {
    let rot = rotation(x[ROLL], x[PITCH], x[YAW]);
    let rates = euler_rates(x[ROLL], x[PITCH]);
    let v = vec3(x, VX);
    let w = vec3(x, VROLL);
    let a = vec3(x, AX);
    let dp = rot.r * (v * dt + a * (0.5 * dt * dt));
    let de = rates.t * w * dt;
    let mut out = *x;
    for k in 0..3 {
        out[X + k] += dp[k];
        out[ROLL + k] += de[k];
        out[VX + k] += a[k] * dt;
    }
    wrap_state_angles(&mut out);
    out
}

/// The Jacobian ∂f/∂x of [`transition`] at `x` over `dt`, derived analytically.
pub fn transition_jacobian(x: &StateVector, dt: f64) -> StateMatrix {
    let rot = rotation(x[ROLL], x[PITCH], x[YAW]);
    let rates = euler_rates(x[ROLL], x[PITCH]);
    let v = vec3(x, VX);
    let w = vec3(x, VROLL);
    let a = vec3(x, AX);
    let u = v * dt + a * (0.5 * dt * dt);

    let mut j = StateMatrix::identity();
    // Position with respect to the angles: (∂R/∂θ)·u.
    let dp_droll = rot.d_roll * u;
    let dp_dpitch = rot.d_pitch * u;
    let dp_dyaw = rot.d_yaw * u;
    // Orientation with respect to the angles: I + (∂T/∂θ)·ω·dt (T is independent of yaw).
    let de_droll = rates.d_roll * w * dt;
    let de_dpitch = rates.d_pitch * w * dt;
    for i in 0..3 {
        j[(X + i, ROLL)] = dp_droll[i];
        j[(X + i, PITCH)] = dp_dpitch[i];
        j[(X + i, YAW)] = dp_dyaw[i];
        j[(ROLL + i, ROLL)] += de_droll[i];
        j[(ROLL + i, PITCH)] += de_dpitch[i];
        for k in 0..3 {
            // Position with respect to velocity and acceleration.
            j[(X + i, VX + k)] = rot.r[(i, k)] * dt;
            j[(X + i, AX + k)] = rot.r[(i, k)] * 0.5 * dt * dt;
            // Orientation with respect to the body rates.
            j[(ROLL + i, VROLL + k)] = rates.t[(i, k)] * dt;
        }
        // Velocity with respect to acceleration.
        j[(VX + i, AX + i)] = dt;
    }
    j
}

/// robot_localization's filter, extended or unscented ([`FilterParams::kind`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Filter {
    params: FilterParams,
    state: StateVector,
    covariance: StateMatrix,
    initialized: bool,
    last_measurement_secs: Option<f64>,
    counters: Counters,
    /// The unscented filter's sigma points as the last prediction propagated
    /// them; cleared by a correction (robot_localization's `uncorrected_`).
    propagated_sigma_points: Option<Vec<StateVector>>,
}

impl Filter {
    /// A filter that has seen no measurement: state `initial_state` (or zero),
    /// covariance `initial_estimate_covariance`.
    pub fn new(params: FilterParams) -> Self {
        let mut state = params.initial_state.unwrap_or_else(StateVector::zeros);
        wrap_state_angles(&mut state);
        let covariance = params.initial_estimate_covariance;
        Filter {
            params,
            state,
            covariance,
            initialized: false,
            last_measurement_secs: None,
            counters: Counters::default(),
            propagated_sigma_points: None,
        }
    }

    /// Back to the state [`Filter::new`] gave (counters are cleared too).
    pub fn reset(&mut self) {
        *self = Filter::new(self.params.clone());
    }

    /// The parameters the filter was built with.
    pub fn params(&self) -> &FilterParams {
        &self.params
    }

    /// Whether a measurement has initialized the filter.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// The current state estimate.
    pub fn state(&self) -> &StateVector {
        &self.state
    }

    /// The current estimate error covariance.
    pub fn covariance(&self) -> &StateMatrix {
        &self.covariance
    }

    /// The filter's reference time: the stamp of the last measurement processed
    /// in order (or the last [`Filter::predict_to`] target); `None` before the first
    /// measurement.
    pub fn last_measurement_secs(&self) -> Option<f64> {
        self.last_measurement_secs
    }

    /// How many measurements ended in each outcome, over [`Filter::correct`] and
    /// [`Filter::process`].
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Predicts state and covariance forward by `dt_secs`; does not touch the
    /// reference time.
    ///
    /// The extended filter: x = f(x, dt), P = J·P·Jᵀ + Q·dt (J the Jacobian at
    /// the prior state). The unscented filter: the 2n + 1 sigma points of (x,
    /// P) pass through f, their weighted mean (angles averaged on the circle)
    /// and spread are the new x and P, plus Q·dt. Either way P is then
    /// symmetrized. With `dynamic_process_noise_covariance`, Q is scaled at the
    /// prior state (extended) or the predicted one (unscented), as
    /// robot_localization scales it.
    ///
    /// A `dt_secs` that is not finite and positive does nothing; so does a step
    /// whose result would not be finite.
    pub fn predict(&mut self, dt_secs: f64) {
        if !(dt_secs.is_finite() && dt_secs > 0.0) {
            return;
        }
        let (state, mut covariance, sigma_points) = match self.params.kind {
            FilterKind::Unscented(constants) => match self.unscented_prediction(&constants, dt_secs) {
                Some(predicted) => predicted,
                None => self.extended_prediction(dt_secs),
            },
            FilterKind::Extended => self.extended_prediction(dt_secs),
        };
        let q = self.process_noise(match self.params.kind {
            FilterKind::Extended => &self.state,
            FilterKind::Unscented(_) => &state,
        });
        for (c, q) in covariance.as_mut_slice().iter_mut().zip(q.as_slice()) {
            *c += q * dt_secs;
        }
        symmetrize(&mut covariance);
        if all_finite(state.iter().copied()) && all_finite(covariance.iter().copied()) {
            self.state = state;
            self.covariance = covariance;
            self.propagated_sigma_points = sigma_points;
        }
    }

    /// The extended prediction of any `(state, covariance)` over `dt_secs`
    /// with this filter's process noise: f(x), J·P·Jᵀ + Q·dt (symmetrized) and
    /// J, the Jacobian at `state`. What a smoother needs to retrace the
    /// filter's time updates; the filter itself is left untouched.
    pub fn extended_prediction_of(
        &self,
        state: &StateVector,
        covariance: &StateMatrix,
        dt_secs: f64,
    ) -> (StateVector, StateMatrix, StateMatrix) {
        let j = transition_jacobian(state, dt_secs);
        let mut predicted = sandwich(&j, covariance) + self.process_noise(state) * dt_secs;
        symmetrize(&mut predicted);
        (transition(state, dt_secs), predicted, j)
    }

    /// f(x) and J·P·Jᵀ (no process noise yet).
    fn extended_prediction(&self, dt_secs: f64) -> (StateVector, StateMatrix, Option<Vec<StateVector>>) {
        let j = transition_jacobian(&self.state, dt_secs);
        (transition(&self.state, dt_secs), sandwich(&j, &self.covariance), None)
    }

    /// The unscented transform of (x, P) through f: mean, spread and the
    /// propagated sigma points, which the next correction reuses as
    /// robot_localization does. `None` when P has no Cholesky factor (the
    /// extended step is used for that prediction instead; robot_localization
    /// would go on with Eigen's partial factor).
    fn unscented_prediction(
        &self,
        constants: &UnscentedParams,
        dt_secs: f64,
    ) -> Option<(StateVector, StateMatrix, Option<Vec<StateVector>>)> {
        let mut points = sigma_points(&self.state, &self.covariance, constants)?;
        for point in &mut points {
            *point = transition(point, dt_secs);
        }
        let (mean0, covariance0, weight) = constants.weights();
        let weight_of = |k: usize| if k == 0 { mean0 } else { weight };
        let mut mean = StateVector::zeros();
        for (k, point) in points.iter().enumerate() {
            mean += point * weight_of(k);
        }
        for &i in &ANGLE_MEMBERS {
            mean[i] = circular_mean(points.iter().enumerate().map(|(k, p)| (weight_of(k), p[i])));
        }
        let mut covariance = StateMatrix::zeros();
        for (k, point) in points.iter().enumerate() {
            let mut d = point - mean;
            wrap_state_angles(&mut d);
            covariance += (d * d.transpose()) * if k == 0 { covariance0 } else { weight };
        }
        wrap_state_angles(&mut mean);
        Some((mean, covariance, Some(points)))
    }

    /// Q, or with `dynamic_process_noise_covariance` Q with its pose block
    /// scaled by |body velocity|² at `state` (robot_localization's
    /// `computeDynamicProcessNoiseCovariance`).
    fn process_noise(&self, state: &StateVector) -> StateMatrix {
        let mut q = self.params.process_noise_covariance;
        if self.params.dynamic_process_noise_covariance {
            let speed_squared = state.fixed_rows::<6>(VX).norm_squared();
            for i in X..=YAW {
                for j in X..=YAW {
                    q[(i, j)] *= speed_squared;
                }
            }
        }
        q
    }

    /// The sensor-timeout path: if the filter is initialized and `stamp_secs` is
    /// after the reference time, predicts up to it and makes it the new reference
    /// time. Otherwise does nothing.
    pub fn predict_to(&mut self, stamp_secs: f64) {
        if !self.initialized || !stamp_secs.is_finite() {
            return;
        }
        if let Some(last) = self.last_measurement_secs {
            let dt = stamp_secs - last;
            if dt > 0.0 {
                self.predict(dt);
                self.last_measurement_secs = Some(stamp_secs);
            }
        }
    }

    /// The correction alone (robot_localization's `Ekf::correct` / `Ukf::correct`), at the
    /// current state, whatever the measurement's stamp; it does not initialize the
    /// filter nor move the reference time. In `two_d_mode` the measurement gets
    /// the pseudo-measurement first.
    pub fn correct(&mut self, m: &Measurement) -> Outcome {
        let outcome = match self.prepare(m) {
            Ok(prepared) => self.update(&prepared),
            Err(outcome) => outcome,
        };
        self.counters.record(outcome);
        outcome
    }

    /// robot_localization's `FilterBase::processMeasurement`.
    ///
    /// Not yet initialized: the selected members of state and covariance are
    /// taken from the measurement (the rest stay at `initial_state` /
    /// `initial_estimate_covariance`), the stamp becomes the reference time, and
    /// the outcome is [`Outcome::Initialized`]. Otherwise: predict by
    /// `stamp - reference` if that is positive, then correct; the reference time
    /// moves to the stamp unless the stamp is older. Measurements that select
    /// nothing, have a non-finite stamp or a non-finite selected value or
    /// covariance entry leave the filter untouched (no prediction either).
    pub fn process(&mut self, m: &Measurement) -> Outcome {
        let outcome = self.process_inner(m);
        self.counters.record(outcome);
        outcome
    }

    fn process_inner(&mut self, m: &Measurement) -> Outcome {
        if !m.stamp_secs.is_finite() {
            return Outcome::RejectedNonFiniteStamp;
        }
        let prepared = match self.prepare(m) {
            Ok(prepared) => prepared,
            Err(outcome) => return outcome,
        };
        let stamp = m.stamp_secs;
        let last = match (self.initialized, self.last_measurement_secs) {
            (true, Some(last)) => last,
            _ => {
                self.initialize_from(&prepared);
                self.last_measurement_secs = Some(stamp);
                return Outcome::Initialized;
            }
        };
        let delta = stamp - last;
        if delta > 0.0 {
            self.predict(delta);
        }
        let outcome = self.update(&prepared);
        if delta >= 0.0 {
            self.last_measurement_secs = Some(stamp);
        }
        outcome
    }

    /// Validates a measurement and applies `two_d_mode`; `Err` is the outcome
    /// when it cannot be used.
    fn prepare(&self, m: &Measurement) -> Result<Measurement, Outcome> {
        if !m.update.iter().any(|&u| u) {
            return Err(Outcome::Ignored);
        }
        let mut prepared = m.clone();
        if self.params.two_d_mode {
            prepared.force_two_d();
        }
        let selected = prepared.selected();
        for &i in &selected {
            let finite =
                prepared.values[i].is_finite() && selected.iter().all(|&j| prepared.covariance[(i, j)].is_finite());
            if !finite {
                return Err(Outcome::RejectedNonFinite { index: i });
            }
        }
        Ok(prepared)
    }

    fn initialize_from(&mut self, m: &Measurement) {
        let selected = m.selected();
        for &i in &selected {
            self.state[i] = m.values[i];
            for &j in &selected {
                self.covariance[(i, j)] = m.covariance[(i, j)];
            }
            self.covariance[(i, i)] = floor_variance(m.covariance[(i, i)]);
        }
        wrap_state_angles(&mut self.state);
        self.initialized = true;
        self.propagated_sigma_points = None;
    }

    /// The Kalman update for a prepared (validated) measurement.
    ///
    /// Both filters gate and apply the gain the same way; they differ in the
    /// predicted measurement and its covariances (a sub-block of P for the
    /// extended filter, the sigma points' spread for the unscented one) and in
    /// the covariance update (Joseph form; robot_localization's UKF takes
    /// P − K·P_zz·Kᵀ).
    fn update(&mut self, m: &Measurement) -> Outcome {
        let idx = m.selected();
        let n = idx.len();
        let mut r = DMatrix::from_fn(n, n, |a, b| m.covariance[(idx[a], idx[b])]);
        for a in 0..n {
            r[(a, a)] = floor_variance(r[(a, a)]);
        }
        let predicted = match self.params.kind {
            FilterKind::Extended => Some(self.linear_predicted_measurement(&idx)),
            FilterKind::Unscented(constants) => self.unscented_predicted_measurement(&idx, &constants),
        };
        let Some(PredictedMeasurement { value, covariance: pzz, cross_covariance: pxz }) = predicted else {
            return Outcome::RejectedSingular;
        };
        let innovation = DVector::from_fn(n, |a, _| {
            let d = m.values[idx[a]] - value[a];
            if ANGLE_MEMBERS.contains(&idx[a]) {
                wrap_angle(d)
            } else {
                d
            }
        });
        let s = &pzz + &r;
        let s_inv = match s.try_inverse() {
            Some(inv) if all_finite(inv.iter().copied()) => inv,
            _ => return Outcome::RejectedSingular,
        };
        let squared_mahalanobis = innovation.dot(&(&s_inv * &innovation));
        if squared_mahalanobis.is_nan() {
            return Outcome::RejectedSingular;
        }
        let threshold = m.mahalanobis_threshold;
        if squared_mahalanobis >= threshold * threshold {
            return Outcome::RejectedMahalanobis { squared_mahalanobis, threshold };
        }

        let gain = &pxz * &s_inv; // STATE_SIZE × n
        let correction = &gain * &innovation;
        let mut state = self.state;
        for i in 0..STATE_SIZE {
            state[i] += correction[i];
        }
        let mut covariance = match self.params.kind {
            FilterKind::Extended => {
                // Joseph form: P = (I − KH)·P·(I − KH)ᵀ + K·R·Kᵀ.
                let mut ikh = StateMatrix::identity();
                for (a, &k) in idx.iter().enumerate() {
                    for i in 0..STATE_SIZE {
                        ikh[(i, k)] -= gain[(i, a)];
                    }
                }
                let mut covariance = sandwich(&ikh, &self.covariance);
                add_dynamic(&mut covariance, &(&gain * &r * gain.transpose()), 1.0);
                covariance
            }
            FilterKind::Unscented(_) => {
                let mut covariance = self.covariance;
                add_dynamic(&mut covariance, &(&gain * &pzz * gain.transpose()), -1.0);
                covariance
            }
        };
        symmetrize(&mut covariance);
        wrap_state_angles(&mut state);

        if !(all_finite(state.iter().copied()) && all_finite(covariance.iter().copied())) {
            return Outcome::RejectedSingular;
        }
        self.state = state;
        self.covariance = covariance;
        // The next correction regenerates sigma points from the corrected estimate.
        self.propagated_sigma_points = None;
        Outcome::Applied { squared_mahalanobis }
    }

    /// H·x, H·P·Hᵀ and P·Hᵀ: H selects the measured members, so these are
    /// sub-blocks.
    fn linear_predicted_measurement(&self, idx: &[usize]) -> PredictedMeasurement {
        let (n, p) = (idx.len(), &self.covariance);
        PredictedMeasurement {
            value: DVector::from_fn(n, |a, _| self.state[idx[a]]),
            covariance: DMatrix::from_fn(n, n, |a, b| p[(idx[a], idx[b])]),
            cross_covariance: DMatrix::from_fn(STATE_SIZE, n, |row, a| p[(row, idx[a])]),
        }
    }

    /// The measured members' weighted mean over the sigma points (angles on
    /// the circle), their spread P_zz and the state cross-covariance P_xz.
    /// The sigma points are the ones the last prediction propagated, as long as
    /// no correction has been applied since; otherwise they are drawn anew
    /// from the current estimate. `None` when P has no Cholesky factor.
    fn unscented_predicted_measurement(
        &self,
        idx: &[usize],
        constants: &UnscentedParams,
    ) -> Option<PredictedMeasurement> {
        let drawn;
        let points: &[StateVector] = match &self.propagated_sigma_points {
            Some(points) => points,
            None => {
                drawn = sigma_points(&self.state, &self.covariance, constants)?;
                &drawn
            }
        };
        let (mean0, covariance0, weight) = constants.weights();
        let n = idx.len();
        let value = DVector::from_fn(n, |a, _| {
            let weighted = points.iter().enumerate().map(|(k, p)| (if k == 0 { mean0 } else { weight }, p[idx[a]]));
            if ANGLE_MEMBERS.contains(&idx[a]) {
                circular_mean(weighted)
            } else {
                weighted.map(|(w, v)| w * v).sum()
            }
        });
        let mut covariance = DMatrix::zeros(n, n);
        let mut cross_covariance = DMatrix::zeros(STATE_SIZE, n);
        for (k, point) in points.iter().enumerate() {
            let w = if k == 0 { covariance0 } else { weight };
            let dz = DVector::from_fn(n, |a, _| {
                let d = point[idx[a]] - value[a];
                if ANGLE_MEMBERS.contains(&idx[a]) {
                    wrap_angle(d)
                } else {
                    d
                }
            });
            // robot_localization wraps this difference at the measurement's
            // positions instead of the state's angle members (an indexing slip
            // that only matters when a sigma point is a turn away from the mean).
            let mut dx = point - self.state;
            wrap_state_angles(&mut dx);
            covariance += &dz * dz.transpose() * w;
            cross_covariance += DMatrix::from_fn(STATE_SIZE, n, |i, a| dx[i] * dz[a] * w);
        }
        Some(PredictedMeasurement { value, covariance, cross_covariance })
    }
}

/// What a filter expects a measurement of the selected members to be.
struct PredictedMeasurement {
    /// The expected value, one entry per selected member.
    value: DVector<f64>,
    /// Its covariance P_zz (without the measurement noise).
    covariance: DMatrix<f64>,
    /// State-measurement cross-covariance P_xz (STATE_SIZE × selected).
    cross_covariance: DMatrix<f64>,
}

/// `p += sign · m` for a state-sized dynamic matrix.
fn add_dynamic(p: &mut StateMatrix, m: &DMatrix<f64>, sign: f64) {
    for i in 0..STATE_SIZE {
        for j in 0..STATE_SIZE {
            p[(i, j)] += sign * m[(i, j)];
        }
    }
}

/// The 2n + 1 sigma points of (x, P): x, then x ± the columns of the lower
/// Cholesky factor of (n + λ)·P. `None` when that matrix is not positive
/// definite.
fn sigma_points(x: &StateVector, p: &StateMatrix, constants: &UnscentedParams) -> Option<Vec<StateVector>> {
    let scaled = p * (STATE_SIZE as f64 + constants.lambda());
    let l = nalgebra::Cholesky::new(scaled)?.l();
    let mut points = Vec::with_capacity(2 * STATE_SIZE + 1);
    points.push(*x);
    points.extend((0..STATE_SIZE).map(|c| x + l.column(c)));
    points.extend((0..STATE_SIZE).map(|c| x - l.column(c)));
    Some(points)
}

/// The weighted mean of angles, as atan2(Σ w·sin θ, Σ w·cos θ).
fn circular_mean(weighted: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (sin, cos) = weighted.fold((0.0, 0.0), |(s, c), (w, a)| (s + w * a.sin(), c + w * a.cos()));
    sin.atan2(cos)
}

/// robot_localization's measurement-variance floor: negative → absolute value,
/// below [`MIN_MEASUREMENT_VARIANCE`] → that minimum.
fn floor_variance(v: f64) -> f64 {
    let v = v.abs();
    if v < MIN_MEASUREMENT_VARIANCE {
        MIN_MEASUREMENT_VARIANCE
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rovmap_test_support::SplitMix64 as Rng;

    fn random_state(rng: &mut Rng) -> StateVector {
        let mut x = StateVector::zeros();
        for i in 0..3 {
            x[X + i] = rng.range(-50.0, 50.0);
            x[VX + i] = rng.range(-3.0, 3.0);
            x[VROLL + i] = rng.range(-2.0, 2.0);
            x[AX + i] = rng.range(-2.0, 2.0);
        }
        x[ROLL] = rng.range(-3.0, 3.0);
        x[PITCH] = rng.range(-1.3, 1.3);
        x[YAW] = rng.range(-3.0, 3.0);
        x
    }

    fn zero_params() -> FilterParams {
        FilterParams {
            process_noise_covariance: StateMatrix::zeros(),
            initial_estimate_covariance: StateMatrix::zeros(),
            initial_state: None,
            two_d_mode: false,
            kind: FilterKind::Extended,
            dynamic_process_noise_covariance: false,
        }
    }

    fn approx(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// A filter with the given diagonal covariance and state, already initialized
    /// at t = 0.
    fn filter_with(state: StateVector, var: f64) -> Filter {
        let mut ekf = Filter::new(FilterParams {
            initial_state: Some(state),
            initial_estimate_covariance: StateMatrix::identity() * var,
            ..FilterParams::default()
        });
        ekf.initialized = true;
        ekf.last_measurement_secs = Some(0.0);
        ekf
    }

    fn unscented(alpha: f64) -> FilterKind {
        FilterKind::Unscented(UnscentedParams { alpha, ..UnscentedParams::default() })
    }

    /// A filter of `kind` at `state` with covariance `p`, initialized at t = 0.
    fn filter_of(kind: FilterKind, state: StateVector, p: StateMatrix) -> Filter {
        let mut f = Filter::new(FilterParams {
            initial_state: Some(state),
            initial_estimate_covariance: p,
            kind,
            ..FilterParams::default()
        });
        f.initialized = true;
        f.last_measurement_secs = Some(0.0);
        f
    }

    /// Where the motion model is linear (no rotation, no angular rates), the
    /// unscented transform is exact: both filters predict the same mean and
    /// covariance.
    #[test]
    fn unscented_prediction_equals_the_extended_one_where_the_model_is_linear() {
        let mut rng = Rng(11);
        for alpha in [1.0, 0.3, 0.001] {
            let mut x = StateVector::zeros();
            for i in [X, Y, Z, VX, VY, VZ, AX, AY, AZ] {
                x[i] = rng.range(-2.0, 2.0);
            }
            let mut a = StateMatrix::zeros();
            for i in [X, Y, Z, VX, VY, VZ, AX, AY, AZ] {
                for j in [X, Y, Z, VX, VY, VZ, AX, AY, AZ] {
                    a[(i, j)] = rng.range(-0.3, 0.3);
                }
            }
            // Positive definite, with the angles nearly certain.
            let p = a * a.transpose() + StateMatrix::identity() * 1e-12;
            let mut ekf = filter_of(FilterKind::Extended, x, p);
            let mut ukf = filter_of(unscented(alpha), x, p);
            ekf.predict(0.1);
            ukf.predict(0.1);
            // alpha = 0.001 weighs the central point by -1e6: cancellation
            // costs about six digits.
            let tol = if alpha < 0.01 { 1e-6 } else { 1e-11 };
            assert!((ekf.state() - ukf.state()).abs().max() < tol, "alpha {alpha}");
            assert!((ekf.covariance() - ukf.covariance()).abs().max() < tol, "alpha {alpha}");
        }
    }

    /// Driving forward at 1 m/s with an uncertain yaw σ²: the true mean of x
    /// after 1 s is E[cos ψ] ≈ 1 − σ²/2; the unscented filter sees that
    /// (second-order accurate), the extended one predicts 1.
    #[test]
    fn unscented_prediction_sees_the_curvature_the_extended_one_misses() {
        let variance = 0.1;
        let mut x = StateVector::zeros();
        x[VX] = 1.0;
        let mut p = StateMatrix::identity() * 1e-9;
        p[(YAW, YAW)] = variance;
        let mut ekf = filter_of(FilterKind::Extended, x, p);
        let mut ukf = filter_of(FilterKind::Unscented(UnscentedParams::default()), x, p);
        ekf.predict(1.0);
        ukf.predict(1.0);
        assert!(approx(ekf.state()[X], 1.0, 1e-12));
        assert!(approx(ukf.state()[X], 1.0 - variance / 2.0, 1e-4), "{}", ukf.state()[X]);
        // Both spread y by the yaw uncertainty (≈ σ² · 1 m²).
        assert!(approx(ekf.covariance()[(Y, Y)], ukf.covariance()[(Y, Y)], 0.01 * variance));
    }

    /// The unscented correction with the sigma points of the current estimate
    /// gives the Kalman state update; its covariance is robot_localization's
    /// P − K·P_zz·Kᵀ.
    #[test]
    fn unscented_correction_is_the_kalman_update_with_robot_localizations_covariance() {
        let mut p = StateMatrix::identity() * 0.5;
        p[(X, VX)] = 0.2;
        p[(VX, X)] = 0.2;
        let x = StateVector::zeros();
        let mut ekf = filter_of(FilterKind::Extended, x, p);
        let mut ukf = filter_of(unscented(0.5), x, p);
        let mut m = Measurement::new(0.0);
        m.select(X, 1.0, 0.5);
        m.select(YAW, 0.3, 0.1);
        assert!(ekf.correct(&m).is_accepted() && ukf.correct(&m).is_accepted());
        assert!((ekf.state() - ukf.state()).abs().max() < 1e-12, "{} vs {}", ekf.state(), ukf.state());
        // K = P Hᵀ (H P Hᵀ + R)⁻¹; the x row: 0.5 / 1.0.
        let k_x = 0.5;
        assert!(approx(ukf.covariance()[(X, X)], 0.5 - k_x * 0.5 * k_x, 1e-12), "{}", ukf.covariance()[(X, X)]);
        assert!(approx(ekf.covariance()[(X, X)], 0.25, 1e-12));
        // The correlated velocity moved too: K_vx = 0.2.
        assert!(approx(ukf.state()[VX], 0.2, 1e-12));
    }

    /// After a prediction the unscented filter corrects with the propagated
    /// sigma points (whose spread lacks Q·dt), as robot_localization does; a
    /// second correction draws them anew.
    #[test]
    fn unscented_correction_reuses_the_predicted_sigma_points_once() {
        let mut p = StateMatrix::identity() * 1e-9;
        p[(X, X)] = 0.5;
        let mut ukf = filter_of(unscented(0.5), StateVector::zeros(), p);
        ukf.predict(1.0);
        let q_x = default_process_noise_covariance()[(X, X)];
        let prior = ukf.covariance()[(X, X)];
        assert!(approx(prior, 0.5 + q_x, 1e-8), "{prior}");
        let mut m = Measurement::new(1.0);
        m.select(X, 1.0, 0.5);
        assert!(ukf.correct(&m).is_accepted());
        // P_zz = 0.5 (without Q), so K = 0.5 / (0.5 + 0.5).
        assert!(approx(ukf.state()[X], 0.5, 1e-9), "{}", ukf.state()[X]);
        let after_first = ukf.covariance()[(X, X)];
        assert!(approx(after_first, prior - 0.25 * 0.5, 1e-9));
        assert!(ukf.correct(&m).is_accepted());
        let k = after_first / (after_first + 0.5);
        assert!(approx(ukf.state()[X], 0.5 + k * 0.5, 1e-9), "{}", ukf.state()[X]);
    }

    #[test]
    fn unscented_filter_rejects_outliers_and_non_finite_values_like_the_extended_one() {
        let mut ukf = filter_of(unscented(0.001), StateVector::zeros(), StateMatrix::identity());
        let mut m = Measurement::new(0.0);
        m.select(X, 100.0, 1.0);
        m.mahalanobis_threshold = 3.0;
        assert!(matches!(ukf.correct(&m), Outcome::RejectedMahalanobis { .. }));
        m.values[X] = f64::NAN;
        assert!(matches!(ukf.correct(&m), Outcome::RejectedNonFinite { index: X }));
        assert_eq!(ukf.state(), &StateVector::zeros());
        // An indefinite covariance has no sigma points: the correction is refused.
        let mut broken = filter_of(unscented(0.001), StateVector::zeros(), -StateMatrix::identity());
        m.values[X] = 1.0;
        assert_eq!(broken.correct(&m), Outcome::RejectedSingular);
    }

    #[test]
    fn dynamic_process_noise_scales_the_pose_block_by_the_squared_speed() {
        for kind in [FilterKind::Extended, unscented(0.5)] {
            let params = |dynamic| FilterParams {
                initial_estimate_covariance: StateMatrix::identity() * 1e-9,
                dynamic_process_noise_covariance: dynamic,
                kind,
                ..FilterParams::default()
            };
            let q = default_process_noise_covariance();
            // At rest the pose stops accumulating uncertainty; the twist does not.
            let mut at_rest = Filter::new(params(true));
            at_rest.predict(1.0);
            assert!(at_rest.covariance()[(X, X)] < 1e-8, "{kind:?}");
            assert!(approx(at_rest.covariance()[(VX, VX)], q[(VX, VX)] + 1e-9, 1e-9));
            // At |v| = 2 (vx 1.2, vyaw 1.6), pose noise is 4 Q.
            let mut x = StateVector::zeros();
            x[VX] = 1.2;
            x[VYAW] = 1.6;
            let mut moving = Filter::new(FilterParams { initial_state: Some(x), ..params(true) });
            let mut fixed = Filter::new(FilterParams { initial_state: Some(x), ..params(false) });
            moving.predict(0.01);
            fixed.predict(0.01);
            let extra = moving.covariance() - fixed.covariance();
            assert!(approx(extra[(Y, Y)], 3.0 * q[(Y, Y)] * 0.01, 1e-9), "{kind:?}: {}", extra[(Y, Y)]);
            assert!(approx(extra[(VX, VX)], 0.0, 1e-12));
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let mut rng = Rng(7);
        for _ in 0..200 {
            let x = random_state(&mut rng);
            let dt = rng.range(0.001, 0.5);
            let j = transition_jacobian(&x, dt);
            let h = 1e-6;
            for c in 0..STATE_SIZE {
                let mut xp = x;
                let mut xm = x;
                xp[c] += h;
                xm[c] -= h;
                let fp = transition(&xp, dt);
                let fm = transition(&xm, dt);
                for r in 0..STATE_SIZE {
                    let mut diff = fp[r] - fm[r];
                    if ANGLE_MEMBERS.contains(&r) {
                        diff = wrap_angle(diff);
                    }
                    let fd = diff / (2.0 * h);
                    let an = j[(r, c)];
                    assert!(
                        (fd - an).abs() <= 1e-6 * an.abs().max(1.0),
                        "J[{r},{c}] analytic {an} vs finite difference {fd} at {x:?}, dt {dt}"
                    );
                }
            }
        }
    }

    #[test]
    fn jacobian_is_identity_plus_kinematics_at_rest() {
        let j = transition_jacobian(&StateVector::zeros(), 0.1);
        let mut expected = StateMatrix::identity();
        for i in 0..3 {
            expected[(X + i, VX + i)] = 0.1;
            expected[(X + i, AX + i)] = 0.005;
            expected[(ROLL + i, VROLL + i)] = 0.1;
            expected[(VX + i, AX + i)] = 0.1;
        }
        assert!((j - expected).abs().max() < 1e-15);
    }

    #[test]
    fn sparse_products_match_dense_ones() {
        let mut rng = Rng(11);
        for _ in 0..20 {
            let a = StateMatrix::from_fn(|_, _| if rng.coin(0.6) { 0.0 } else { rng.range(-2.0, 2.0) });
            let p = StateMatrix::from_fn(|_, _| rng.range(-1.0, 1.0));
            assert!((mul_sparse_left(&a, &p) - a * p).abs().max() < 1e-12);
            assert!((mul_transpose_sparse_right(&p, &a) - p * a.transpose()).abs().max() < 1e-12);
            assert!((sandwich(&a, &p) - a * p * a.transpose()).abs().max() < 1e-12);
        }
    }

    #[test]
    fn body_velocity_with_yaw_90_moves_along_world_y() {
        let mut x = StateVector::zeros();
        x[YAW] = PI / 2.0;
        x[VX] = 2.0;
        let f = transition(&x, 0.5);
        assert!(approx(f[X], 0.0, 1e-12), "{f:?}");
        assert!(approx(f[Y], 1.0, 1e-12), "{f:?}");
        assert!(approx(f[Z], 0.0, 1e-12));
        assert!(approx(f[YAW], PI / 2.0, 1e-12));
        assert_eq!(f[VX], 2.0);
    }

    #[test]
    fn rolled_and_pitched_bodies_move_as_expected() {
        // Positive pitch points the nose down (ROS convention): forward motion descends.
        let mut x = StateVector::zeros();
        x[PITCH] = PI / 6.0;
        x[VX] = 1.0;
        let f = transition(&x, 1.0);
        assert!(approx(f[X], (PI / 6.0).cos(), 1e-12), "{f:?}");
        assert!(approx(f[Z], -0.5, 1e-12), "{f:?}");
        // Rolled 90° about x: the body's +y axis points up.
        let mut x = StateVector::zeros();
        x[ROLL] = PI / 2.0;
        x[VY] = 1.0;
        let f = transition(&x, 1.0);
        assert!(approx(f[Y], 0.0, 1e-12) && approx(f[Z], 1.0, 1e-12), "{f:?}");
        // Rolled 90° then yawed 90°: body +z ends up along world +x.
        let mut x = StateVector::zeros();
        x[ROLL] = PI / 2.0;
        x[YAW] = PI / 2.0;
        x[VZ] = 1.0;
        let f = transition(&x, 1.0);
        // Rx(90)·z = -y; Rz(90)·(-y) = +x.
        assert!(approx(f[X], 1.0, 1e-12) && approx(f[Y], 0.0, 1e-12), "{f:?}");
    }

    #[test]
    fn acceleration_and_euler_rates_integrate() {
        let mut x = StateVector::zeros();
        x[AX] = 2.0;
        x[VYAW] = 0.5;
        let f = transition(&x, 2.0);
        assert!(approx(f[X], 4.0, 1e-12)); // ½·a·t²
        assert!(approx(f[VX], 4.0, 1e-12));
        assert!(approx(f[YAW], 1.0, 1e-12));
        // Rolled 90°, a body yaw rate turns into a (negative) pitch rate.
        let mut x = StateVector::zeros();
        x[ROLL] = PI / 2.0;
        x[VYAW] = 0.1;
        let f = transition(&x, 1.0);
        assert!(approx(f[PITCH], -0.1, 1e-12), "{f:?}");
        assert!(approx(f[YAW], 0.0, 1e-12), "{f:?}");
        // Angles wrap.
        let mut x = StateVector::zeros();
        x[YAW] = 3.1;
        x[VYAW] = 1.0;
        let f = transition(&x, 0.1);
        assert!(approx(f[YAW], 3.2 - 2.0 * PI, 1e-12), "{f:?}");
    }

    #[test]
    fn covariance_grows_by_q_dt_at_rest() {
        let q = default_process_noise_covariance();
        // From zero covariance: P = Q·dt exactly.
        let mut ekf =
            Filter::new(FilterParams { initial_estimate_covariance: StateMatrix::zeros(), ..FilterParams::default() });
        ekf.predict(0.1);
        assert!((ekf.covariance() - q * 0.1).abs().max() < 1e-15);
        assert_eq!(ekf.state(), &StateVector::zeros());
        // With uncertainty only in the pose, J acts as the identity on it.
        let mut p0 = StateMatrix::zeros();
        for i in 0..6 {
            p0[(i, i)] = 0.5 + i as f64;
        }
        let mut ekf = Filter::new(FilterParams { initial_estimate_covariance: p0, ..FilterParams::default() });
        ekf.predict(0.2);
        assert!((ekf.covariance() - (p0 + q * 0.2)).abs().max() < 1e-12);
    }

    #[test]
    fn predict_ignores_bad_intervals() {
        let mut ekf = Filter::new(FilterParams::default());
        let mut x = StateVector::zeros();
        x[VX] = 1.0;
        ekf.state = x;
        let before = ekf.clone();
        for dt in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            ekf.predict(dt);
            assert_eq!(ekf.state(), before.state());
            assert_eq!(ekf.covariance(), before.covariance());
        }
        // Overflowing steps are dropped, not stored.
        ekf.state[VX] = 1e300;
        ekf.predict(1e300);
        assert!(ekf.state().iter().all(|v| v.is_finite()));
        // Pitch at exactly 90°: finite.
        ekf.state = StateVector::zeros();
        ekf.state[PITCH] = PI / 2.0;
        ekf.state[VYAW] = 1e-3;
        ekf.predict(0.1);
        assert!(ekf.state().iter().all(|v| v.is_finite()));
        assert!(ekf.covariance().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn scalar_correction_matches_textbook() {
        // P = 4, R = 1, x = 0, z = 10: K = 0.8, x = 8, P = 0.8.
        let mut ekf = filter_with(StateVector::zeros(), 4.0);
        let mut m = Measurement::new(0.0);
        m.select(X, 10.0, 1.0);
        let outcome = ekf.correct(&m);
        assert_eq!(outcome, Outcome::Applied { squared_mahalanobis: 100.0 / 5.0 });
        assert!(approx(ekf.state()[X], 8.0, 1e-12));
        assert!(approx(ekf.covariance()[(X, X)], 0.8, 1e-12));
        // Nothing else moved.
        for i in 1..STATE_SIZE {
            assert_eq!(ekf.state()[i], 0.0);
            assert_eq!(ekf.covariance()[(i, i)], 4.0);
            assert_eq!(ekf.covariance()[(X, i)], 0.0);
        }
    }

    #[test]
    fn correlated_correction_moves_unmeasured_member() {
        // P = [[2, 1], [1, 2]] over (x, vx); measuring x = 3 with R = 1:
        // K = [2/3, 1/3], x = 2, vx = 1, Pxx = 2/3, Pvv = 2 - 1/3, Pxv = 1/3.
        let mut ekf = filter_with(StateVector::zeros(), 2.0);
        ekf.covariance[(X, VX)] = 1.0;
        ekf.covariance[(VX, X)] = 1.0;
        let mut m = Measurement::new(0.0);
        m.select(X, 3.0, 1.0);
        assert!(ekf.correct(&m).is_accepted());
        assert!(approx(ekf.state()[X], 2.0, 1e-12));
        assert!(approx(ekf.state()[VX], 1.0, 1e-12));
        assert!(approx(ekf.covariance()[(X, X)], 2.0 / 3.0, 1e-12));
        assert!(approx(ekf.covariance()[(VX, VX)], 2.0 - 1.0 / 3.0, 1e-12));
        assert!(approx(ekf.covariance()[(X, VX)], 1.0 / 3.0, 1e-12));
    }

    #[test]
    fn joseph_form_keeps_covariance_symmetric_positive_definite() {
        let mut rng = Rng(42);
        let mut ekf = Filter::new(FilterParams::default());
        let mut first = Measurement::new(0.0);
        for i in 0..STATE_SIZE {
            first.select(i, 0.0, 1.0);
        }
        assert_eq!(ekf.process(&first), Outcome::Initialized);
        let mut t = 0.0;
        for step in 0..10_000 {
            t += rng.range(0.0, 0.05);
            let mut m = Measurement::new(t);
            let mut any = false;
            for i in 0..STATE_SIZE {
                if rng.coin(0.3) {
                    let spread = if i >= VX { 0.5 } else { 2.0 };
                    let v = ekf.state()[i] + rng.range(-spread, spread);
                    m.select(i, v, rng.range(1e-4, 2.0));
                    any = true;
                }
            }
            if !any {
                m.select(VX, 0.0, 0.1);
            }
            // Random correlated measurement covariance: R = D + ε·L·Lᵀ over the selection.
            let sel = m.selected();
            for &i in &sel {
                for &j in &sel {
                    if i < j {
                        let c = rng.range(-0.3, 0.3) * (m.covariance[(i, i)] * m.covariance[(j, j)]).sqrt();
                        m.covariance[(i, j)] = c * 0.5;
                        m.covariance[(j, i)] = c * 0.5;
                    }
                }
            }
            // Keep R diagonally dominant, hence positive definite.
            for &i in &sel {
                let off: f64 = sel.iter().filter(|&&j| j != i).map(|&j| m.covariance[(i, j)].abs()).sum();
                m.covariance[(i, i)] += off;
            }
            let outcome = ekf.process(&m);
            assert!(outcome.is_accepted(), "step {step}: {outcome:?}");
            // Keep velocities modest so the state does not run away.
            for i in VX..STATE_SIZE {
                ekf.state[i] = ekf.state[i].clamp(-5.0, 5.0);
            }
            let p = ekf.covariance();
            assert_eq!(p, &p.transpose(), "step {step}: asymmetric");
            assert!(p.cholesky().is_some(), "step {step}: not positive definite: {p}");
        }
        assert_eq!(ekf.counters().applied, 10_000);
    }

    #[test]
    fn yaw_innovation_takes_the_short_way() {
        let mut x = StateVector::zeros();
        x[YAW] = -3.1;
        let mut ekf = filter_with(x, 1.0);
        let mut m = Measurement::new(0.0);
        m.select(YAW, 3.1, 1.0);
        assert!(ekf.correct(&m).is_accepted());
        // Innovation wrap(3.1 − (−3.1)) = 6.2 − 2π ≈ −0.0832; K = ½.
        let moved = wrap_angle(ekf.state()[YAW] - (-3.1));
        assert!(approx(moved, (6.2 - 2.0 * PI) / 2.0, 1e-12), "moved {moved}");
        assert!(moved.abs() < 0.05);
        assert!((-PI..PI).contains(&ekf.state()[YAW]));
        // With a near-perfect measurement the state lands on +3.1 (through −π).
        let mut ekf = filter_with(x, 1.0);
        m.covariance[(YAW, YAW)] = 1e-12;
        assert!(ekf.correct(&m).is_accepted());
        assert!(approx(ekf.state()[YAW], 3.1, 1e-6), "{}", ekf.state()[YAW]);
    }

    #[test]
    fn mahalanobis_gate_rejects_outliers_and_applies_inliers() {
        let mut ekf = filter_with(StateVector::zeros(), 1.0);
        let before = ekf.clone();
        let mut m = Measurement::new(0.0);
        m.select(X, 10.0, 1.0);
        m.mahalanobis_threshold = 3.0;
        // S = 2, d² = 100 / 2 = 50 ≥ 9.
        assert_eq!(ekf.correct(&m), Outcome::RejectedMahalanobis { squared_mahalanobis: 50.0, threshold: 3.0 });
        assert_eq!(ekf.state(), before.state());
        assert_eq!(ekf.covariance(), before.covariance());
        assert_eq!(ekf.counters().rejected_mahalanobis, 1);
        // d² = 1 / 2 < 9.
        m.values[X] = 1.0;
        assert_eq!(ekf.correct(&m), Outcome::Applied { squared_mahalanobis: 0.5 });
        assert_eq!(ekf.counters().applied, 1);
        // Exactly on the threshold is rejected (d² ≥ threshold²): S = 1, y = 2.
        let mut ekf = filter_with(StateVector::zeros(), 0.5);
        let mut m = Measurement::new(0.0);
        m.select(X, 2.0, 0.5);
        m.mahalanobis_threshold = 2.0;
        assert!(matches!(
            ekf.correct(&m),
            Outcome::RejectedMahalanobis { squared_mahalanobis, .. } if squared_mahalanobis == 4.0
        ));
        // The default threshold (f64::MAX) accepts a wild value.
        let mut m = Measurement::new(0.0);
        m.select(X, 1e150, 1.0);
        assert!(ekf.correct(&m).is_accepted());
    }

    #[test]
    fn non_finite_selected_value_rejects_and_leaves_filter_unchanged() {
        let mut ekf = Filter::new(FilterParams::default());
        let mut m = Measurement::new(1.0);
        m.select(X, 1.0, 0.1);
        ekf.process(&m);
        let before = ekf.clone();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut m = Measurement::new(2.0);
            m.select(X, 1.0, 0.1);
            m.select(YAW, bad, 0.1);
            assert_eq!(ekf.process(&m), Outcome::RejectedNonFinite { index: YAW });
            assert_eq!(ekf.correct(&m), Outcome::RejectedNonFinite { index: YAW });
            assert_eq!(ekf.state(), before.state());
            assert_eq!(ekf.covariance(), before.covariance());
            assert_eq!(ekf.last_measurement_secs(), Some(1.0));
            // A non-finite selected variance or cross-covariance too.
            let mut m = Measurement::new(2.0);
            m.select(X, 1.0, bad);
            assert_eq!(ekf.process(&m), Outcome::RejectedNonFinite { index: X });
            let mut m = Measurement::new(2.0);
            m.select(X, 1.0, 1.0);
            m.select(Y, 1.0, 1.0);
            m.covariance[(X, Y)] = bad;
            assert_eq!(ekf.process(&m), Outcome::RejectedNonFinite { index: X });
            assert_eq!(ekf.state(), before.state());
            assert_eq!(ekf.covariance(), before.covariance());
        }
        // Non-finite stamps.
        let mut m = Measurement::new(f64::NAN);
        m.select(X, 1.0, 0.1);
        assert_eq!(ekf.process(&m), Outcome::RejectedNonFiniteStamp);
        assert_eq!(ekf.counters().rejected_non_finite, 13);
        // The first measurement can't initialize with NaN either.
        let mut fresh = Filter::new(FilterParams::default());
        let mut m = Measurement::new(0.0);
        m.select(X, f64::NAN, 0.1);
        assert_eq!(fresh.process(&m), Outcome::RejectedNonFinite { index: X });
        assert!(!fresh.is_initialized());
    }

    #[test]
    fn non_finite_unselected_member_is_fine() {
        let mut ekf = filter_with(StateVector::zeros(), 1.0);
        let mut m = Measurement::new(0.0);
        m.select(X, 1.0, 1.0);
        m.values[Y] = f64::NAN;
        m.covariance[(Y, Y)] = f64::NAN;
        m.covariance[(X, Y)] = f64::INFINITY;
        m.covariance[(Y, X)] = f64::INFINITY;
        assert!(ekf.correct(&m).is_accepted());
        assert!(approx(ekf.state()[X], 0.5, 1e-12));
        assert!(ekf.state().iter().all(|v| v.is_finite()));
        assert!(ekf.covariance().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn zero_and_negative_covariance_are_floored() {
        let mut ekf = Filter::new(zero_params());
        ekf.initialized = true;
        ekf.last_measurement_secs = Some(0.0);
        let mut m = Measurement::new(0.0);
        m.select(X, 1.0, 0.0);
        // P = 0 and R = 0 → R floored to 1e-9, S = 1e-9, K = 0: accepted, nothing moves.
        let outcome = ekf.correct(&m);
        assert!(outcome.is_accepted(), "{outcome:?}");
        assert_eq!(ekf.state()[X], 0.0);
        assert!(ekf.covariance().iter().all(|v| v.is_finite()));
        // P = 1 and R = 0 → R floored to 1e-9: the state (almost) jumps to the measurement.
        let mut ekf = filter_with(StateVector::zeros(), 1.0);
        assert!(ekf.correct(&m).is_accepted());
        assert!(approx(ekf.state()[X], 1.0, 1e-8));
        assert!(approx(ekf.covariance()[(X, X)], 1e-9, 1e-12));
        // A negative variance is used by absolute value: P = 1, R = |−1| → K = ½.
        let mut ekf = filter_with(StateVector::zeros(), 1.0);
        let mut m = Measurement::new(0.0);
        m.select(X, 1.0, -1.0);
        assert!(ekf.correct(&m).is_accepted());
        assert!(approx(ekf.state()[X], 0.5, 1e-12));
        assert!(approx(ekf.covariance()[(X, X)], 0.5, 1e-12));
    }

    #[test]
    fn singular_innovation_covariance_is_rejected() {
        let mut ekf = Filter::new(zero_params());
        ekf.initialized = true;
        let before = ekf.clone();
        let mut m = Measurement::new(0.0);
        m.select(X, 1.0, 1.0);
        m.select(Y, 2.0, 1.0);
        m.covariance[(X, Y)] = 1.0;
        m.covariance[(Y, X)] = 1.0;
        assert_eq!(ekf.correct(&m), Outcome::RejectedSingular);
        assert_eq!(ekf.state(), before.state());
        assert_eq!(ekf.counters().rejected_singular, 1);
        // Huge values: no panic, never a non-finite estimate.
        let mut ekf = filter_with(StateVector::zeros(), 1e300);
        let mut m = Measurement::new(0.0);
        m.select(X, 1e300, 1e300);
        m.select(Y, -1e300, 1e300);
        ekf.correct(&m);
        assert!(ekf.state().iter().all(|v| v.is_finite()));
        assert!(ekf.covariance().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn measurement_selecting_nothing_is_ignored() {
        let mut ekf = Filter::new(FilterParams::default());
        let m = Measurement::new(5.0);
        assert_eq!(ekf.process(&m), Outcome::Ignored);
        assert!(!ekf.is_initialized());
        assert_eq!(ekf.last_measurement_secs(), None);
        assert_eq!(ekf.correct(&m), Outcome::Ignored);
        assert_eq!(ekf.counters().ignored, 2);
        // Out-of-range select is a no-op, not a panic.
        let mut m = Measurement::new(0.0);
        m.select(STATE_SIZE, 1.0, 1.0);
        assert!(m.selected().is_empty());
    }

    #[test]
    fn first_measurement_initializes_only_selected_members() {
        let mut initial = StateVector::zeros();
        for i in 0..STATE_SIZE {
            initial[i] = 0.01 * (i as f64 + 1.0);
        }
        let mut p0 = StateMatrix::identity() * 7.0;
        p0[(X, Y)] = 0.5;
        p0[(Y, X)] = 0.5;
        let mut ekf = Filter::new(FilterParams {
            initial_state: Some(initial),
            initial_estimate_covariance: p0,
            ..FilterParams::default()
        });
        assert_eq!(ekf.state(), &initial);
        let mut m = Measurement::new(100.0);
        m.select(VX, 1.5, 0.2);
        m.select(YAW, 4.0, 0.3); // wrapped on initialization
        m.covariance[(VX, YAW)] = 0.05;
        m.covariance[(YAW, VX)] = 0.05;
        m.values[X] = 99.0; // not selected
        m.covariance[(X, VX)] = 9.0; // not both selected
        assert_eq!(ekf.process(&m), Outcome::Initialized);
        assert!(ekf.is_initialized());
        assert_eq!(ekf.last_measurement_secs(), Some(100.0));
        for i in 0..STATE_SIZE {
            let expected = match i {
                VX => 1.5,
                YAW => 4.0 - 2.0 * PI,
                _ => initial[i],
            };
            assert!(approx(ekf.state()[i], expected, 1e-12), "member {i}");
        }
        let p = ekf.covariance();
        assert_eq!(p[(VX, VX)], 0.2);
        assert_eq!(p[(YAW, YAW)], 0.3);
        assert_eq!(p[(VX, YAW)], 0.05);
        assert_eq!(p[(X, VX)], 0.0);
        assert_eq!(p[(X, Y)], 0.5);
        assert_eq!(p[(X, X)], 7.0);
        assert_eq!(ekf.counters().initialized, 1);
    }

    #[test]
    fn process_predicts_then_corrects_and_tracks_time() {
        let mut ekf = Filter::new(FilterParams::default());
        let mut m = Measurement::new(10.0);
        m.select(VX, 1.0, 1e-6);
        assert_eq!(ekf.process(&m), Outcome::Initialized);
        // One second later: x has moved by ≈ vx·dt before the correction.
        let mut m = Measurement::new(11.0);
        m.select(VX, 1.0, 1e-6);
        assert!(ekf.process(&m).is_accepted());
        assert!(approx(ekf.state()[X], 1.0, 1e-3), "{}", ekf.state()[X]);
        assert_eq!(ekf.last_measurement_secs(), Some(11.0));
        // An older measurement is applied without prediction and without moving time back.
        let x_before = ekf.state()[X];
        let mut m = Measurement::new(10.5);
        m.select(VX, 1.0, 1e-6);
        assert!(ekf.process(&m).is_accepted());
        assert_eq!(ekf.last_measurement_secs(), Some(11.0));
        assert!(approx(ekf.state()[X], x_before, 1e-6));
        // Same stamp: correct only, time stays.
        let mut m = Measurement::new(11.0);
        m.select(Y, 0.0, 1.0);
        assert!(ekf.process(&m).is_accepted());
        assert_eq!(ekf.last_measurement_secs(), Some(11.0));
        assert!(approx(ekf.state()[X], x_before, 1e-6));
    }

    #[test]
    fn predict_to_moves_the_reference_time_forward_only() {
        let mut ekf = Filter::new(FilterParams::default());
        ekf.predict_to(5.0); // not initialized: nothing
        assert_eq!(ekf.last_measurement_secs(), None);
        let mut m = Measurement::new(1.0);
        m.select(VX, 2.0, 1e-6);
        ekf.process(&m);
        ekf.predict_to(1.5);
        assert_eq!(ekf.last_measurement_secs(), Some(1.5));
        assert!(approx(ekf.state()[X], 1.0, 1e-12));
        let p_after = *ekf.covariance();
        assert!(p_after[(X, X)] > 1e-9);
        ekf.predict_to(1.2); // earlier: nothing
        ekf.predict_to(f64::NAN);
        assert_eq!(ekf.last_measurement_secs(), Some(1.5));
        assert_eq!(ekf.covariance(), &p_after);
    }

    #[test]
    fn two_d_mode_pins_out_of_plane_members() {
        let mut initial = StateVector::zeros();
        initial[Z] = 3.0;
        initial[ROLL] = 0.4;
        let mut ekf =
            Filter::new(FilterParams { initial_state: Some(initial), two_d_mode: true, ..FilterParams::default() });
        let mut m = Measurement::new(0.0);
        m.select(X, 1.0, 0.1);
        m.select(YAW, 0.5, 0.1);
        m.select(Z, 5.0, 0.1); // overridden by the pseudo-measurement
        m.values[ROLL] = f64::NAN; // overridden too, so not an error
        assert_eq!(ekf.process(&m), Outcome::Initialized);
        for &i in &TWO_D_MEMBERS {
            assert_eq!(ekf.state()[i], 0.0, "member {i}");
            assert_eq!(ekf.covariance()[(i, i)], TWO_D_VARIANCE);
        }
        // Later measurements keep them pinned even when they claim otherwise.
        let mut rng = Rng(3);
        for k in 1..200 {
            let mut m = Measurement::new(k as f64 * 0.05);
            m.select(VX, 1.0, 0.01);
            m.select(VYAW, 0.2, 0.01);
            m.select(VZ, rng.range(-1.0, 1.0), 0.01);
            m.select(PITCH, rng.range(-1.0, 1.0), 0.01);
            assert!(ekf.process(&m).is_accepted());
        }
        for &i in &TWO_D_MEMBERS {
            assert!(ekf.state()[i].abs() < 1e-3, "member {i}: {}", ekf.state()[i]);
            assert!(ekf.covariance()[(i, i)] < 1e-5, "member {i}");
        }
        // The planar motion is unaffected: ~10 m travelled on a circle of radius 5.
        let travelled = (ekf.state()[X] - 1.0).hypot(ekf.state()[Y]);
        assert!(travelled > 5.0, "{travelled}");
    }

    #[test]
    fn wrap_angle_range() {
        assert_eq!(wrap_angle(0.0), 0.0);
        assert_eq!(wrap_angle(1.0), 1.0);
        assert_eq!(wrap_angle(-PI), -PI);
        assert!(approx(wrap_angle(PI), -PI, 1e-15));
        assert!(approx(wrap_angle(1.5 * PI), -0.5 * PI, 1e-12));
        assert!(approx(wrap_angle(-1.5 * PI), 0.5 * PI, 1e-12));
        assert!(approx(wrap_angle(7.0 * PI + 0.25), -PI + 0.25, 1e-12));
        assert!(approx(wrap_angle(-20.0), -20.0 + 6.0 * PI, 1e-12));
        assert!(wrap_angle(f64::NAN).is_nan());
        assert!(wrap_angle(f64::INFINITY).is_nan());
        let mut rng = Rng(9);
        for _ in 0..10_000 {
            let a = rng.range(-1e4, 1e4);
            let w = wrap_angle(a);
            assert!((-PI..PI).contains(&w), "{a} → {w}");
            assert!(approx((a - w) / (2.0 * PI), ((a - w) / (2.0 * PI)).round(), 1e-9));
        }
        // Just below −π by one ulp.
        let w = wrap_angle(-PI - 1e-16 * PI);
        assert!((-PI..PI).contains(&w));
    }
}
