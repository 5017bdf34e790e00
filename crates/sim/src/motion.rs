//! The ROV's scripted motion: a reference point moves along the path, and the
//! vehicle tracks it at 200 Hz with a critically damped second-order law
//! (smoothed acceleration, speed and acceleration limits), depth varying
//! slowly between the scenario's limits, yaw following the direction of
//! travel with a rate limit, and small roll/pitch oscillations.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};

use crate::rng::{Rng, Stream};
use crate::scenario::{PathKind, Scenario};

/// Integration step, s (200 Hz).
pub const STEP_S: f64 = 0.005;
/// Time constant of the acceleration smoothing, s.
const ACCEL_LAG_S: f64 = 0.25;
/// Time constant of the yaw-rate response, s.
const YAW_RATE_LAG_S: f64 = 0.4;
/// Proportional gain of the yaw controller, 1/s.
const YAW_GAIN: f64 = 1.2;
/// Below this speed the yaw is held, m/s.
const YAW_HOLD_SPEED_M_S: f64 = 0.04;
/// Vertical speed limit, m/s.
const MAX_VERTICAL_SPEED_M_S: f64 = 0.15;
/// Vertical acceleration limit, m/s².
const MAX_VERTICAL_ACCEL_M_S2: f64 = 0.1;
/// Natural frequency of the depth tracking, rad/s.
const DEPTH_BANDWIDTH_RAD_S: f64 = 0.8;
/// Margin kept between the reference and the pool walls (x, y), m.
const WALL_MARGIN_M: [f64; 2] = [0.28, 0.22];

/// The true state of `base_link` at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthState {
    /// Time since the start, s.
    pub time_s: f64,
    /// Position in the world, m.
    pub position: Vector3<f64>,
    /// Velocity in the world, m/s.
    pub velocity: Vector3<f64>,
    /// Acceleration in the world, m/s².
    pub acceleration: Vector3<f64>,
    /// Roll, pitch, yaw (ZYX Euler angles of world_from_base), rad; yaw unwrapped.
    pub euler: Vector3<f64>,
    /// Time derivatives of `euler`, rad/s.
    pub euler_rates: Vector3<f64>,
    /// Camera tilt, deg (0 forward, positive down).
    pub tilt_deg: f64,
}

impl TruthState {
    /// `world_from_base`.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.position), self.rotation())
    }

    /// The rotation of `world_from_base`.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(self.euler.x, self.euler.y, self.euler.z)
    }

    /// Angular velocity in the body frame, rad/s.
    pub fn angular_velocity_body(&self) -> Vector3<f64> {
        let (roll, pitch) = (self.euler.x, self.euler.y);
        let (droll, dpitch, dyaw) = (self.euler_rates.x, self.euler_rates.y, self.euler_rates.z);
        Vector3::new(
            droll - dyaw * pitch.sin(),
            dpitch * roll.cos() + dyaw * pitch.cos() * roll.sin(),
            -dpitch * roll.sin() + dyaw * pitch.cos() * roll.cos(),
        )
    }

    fn lerp(&self, other: &TruthState, f: f64) -> TruthState {
        let mix = |a: f64, b: f64| a + (b - a) * f;
        TruthState {
            time_s: mix(self.time_s, other.time_s),
            position: self.position.lerp(&other.position, f),
            velocity: self.velocity.lerp(&other.velocity, f),
            acceleration: self.acceleration.lerp(&other.acceleration, f),
            euler: self.euler.lerp(&other.euler, f),
            euler_rates: self.euler_rates.lerp(&other.euler_rates, f),
            tilt_deg: mix(self.tilt_deg, other.tilt_deg),
        }
    }
}

/// The whole run, sampled at 200 Hz.
#[derive(Clone, Debug)]
pub struct Trajectory {
    states: Vec<TruthState>,
}

impl Trajectory {
    /// The state at `time_s` (linear interpolation; clamped to the run).
    pub fn at(&self, time_s: f64) -> TruthState {
        let last = self.states.len().saturating_sub(1);
        let x = (time_s / STEP_S).max(0.0);
        let k = (x.floor() as usize).min(last);
        let f = (x - k as f64).clamp(0.0, 1.0);
        match (self.states.get(k), self.states.get(k + 1)) {
            (Some(a), Some(b)) => a.lerp(b, f),
            (Some(a), None) => *a,
            _ => TruthState {
                time_s,
                position: Vector3::zeros(),
                velocity: Vector3::zeros(),
                acceleration: Vector3::zeros(),
                euler: Vector3::zeros(),
                euler_rates: Vector3::zeros(),
                tilt_deg: 0.0,
            },
        }
    }

    /// Angular acceleration in the body frame at `time_s`, rad/s² (central difference).
    pub fn angular_acceleration_body(&self, time_s: f64) -> Vector3<f64> {
        let h = STEP_S;
        let a = self.at((time_s - h).max(0.0)).angular_velocity_body();
        let b = self.at(time_s + h).angular_velocity_body();
        (b - a) / (2.0 * h)
    }

    /// The samples.
    pub fn states(&self) -> &[TruthState] {
        &self.states
    }
}

/// Where the reference point is at a given path time.
enum Reference {
    /// A closed polyline driven at constant speed, pausing at vertices.
    Polyline { points: Vec<Vector2<f64>>, pause_s: f64, speed: f64 },
    /// Sums of sinusoids per axis: (amplitude, angular frequency, phase).
    Sinusoids { centre: Vector2<f64>, half: Vector2<f64>, x: Vec<[f64; 3]>, y: Vec<[f64; 3]> },
}

impl Reference {
    fn at(&self, tau: f64) -> Vector2<f64> {
        match self {
            Reference::Polyline { points, pause_s, speed } => polyline_at(points, *pause_s, *speed, tau),
            Reference::Sinusoids { centre, half, x, y } => {
                let eval = |c: &[[f64; 3]]| {
                    let norm: f64 = c.iter().map(|k| k[0]).sum();
                    c.iter().map(|k| k[0] * (k[1] * tau + k[2]).sin()).sum::<f64>() / norm.max(1e-12)
                };
                Vector2::new(centre.x + half.x * eval(x), centre.y + half.y * eval(y))
            }
        }
    }
}

/// Position along a closed polyline after `tau` seconds of travel.
fn polyline_at(points: &[Vector2<f64>], pause_s: f64, speed: f64, tau: f64) -> Vector2<f64> {
    let n = points.len();
    if n == 0 {
        return Vector2::zeros();
    }
    if n == 1 {
        return points[0];
    }
    let legs: Vec<f64> = (0..n).map(|i| (points[(i + 1) % n] - points[i]).norm() / speed + pause_s).collect();
    let period: f64 = legs.iter().sum();
    if period.is_nan() || period <= 0.0 {
        return points[0];
    }
    let mut t = tau.rem_euclid(period);
    for (i, leg) in legs.iter().enumerate() {
        if t <= *leg {
            let a = points[i];
            let b = points[(i + 1) % n];
            let travel = (leg - pause_s).max(0.0);
            let f = if travel > 0.0 { (t / travel).min(1.0) } else { 1.0 };
            return a + (b - a) * f;
        }
        t -= leg;
    }
    points[0]
}

fn build_reference(scenario: &Scenario, rng: &mut Rng) -> Reference {
    let path = &scenario.path;
    let [x0, x1, y0, y1] = path.area_m;
    let speed = path.cruise_speed_m_s;
    match path.kind {
        PathKind::Lawnmower => {
            let lanes = (((y1 - y0) / path.lane_spacing_m).floor() as usize).clamp(0, 10_000) + 1;
            let mut forward = Vec::with_capacity(2 * lanes);
            for i in 0..lanes {
                let y = (y0 + i as f64 * path.lane_spacing_m).min(y1);
                let (a, b) = if i % 2 == 0 { (x0, x1) } else { (x1, x0) };
                forward.push(Vector2::new(a, y));
                forward.push(Vector2::new(b, y));
            }
            // Then back along the same lanes, ending where it started.
            let mut points = forward.clone();
            points.extend(forward.iter().rev().skip(1).take(forward.len().saturating_sub(2)));
            Reference::Polyline { points, pause_s: 0.0, speed }
        }
        PathKind::Square => Reference::Polyline {
            points: vec![Vector2::new(x0, y0), Vector2::new(x1, y0), Vector2::new(x1, y1), Vector2::new(x0, y1)],
            pause_s: path.corner_pause_s,
            speed,
        },
        PathKind::Manual if !path.waypoints_m.is_empty() => Reference::Polyline {
            points: path.waypoints_m.iter().map(|p| Vector2::new(p[0], p[1])).collect(),
            pause_s: 0.0,
            speed,
        },
        PathKind::Manual => {
            let comps = |rng: &mut Rng| -> Vec<[f64; 3]> {
                [(1.0, 1.0), (0.55, 1.9), (0.3, 3.1)]
                    .iter()
                    .map(|&(a, f)| {
                        [a * rng.range(0.8, 1.2), f * rng.range(0.85, 1.15), rng.range(0.0, std::f64::consts::TAU)]
                    })
                    .collect()
            };
            let x = comps(rng);
            let y = comps(rng);
            let centre = Vector2::new((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            let half = Vector2::new((x1 - x0) / 2.0, (y1 - y0) / 2.0);
            let mut reference = Reference::Sinusoids { centre, half, x, y };
            // Scale the frequencies so the reference's mean speed is the cruise speed.
            let (samples, window) = (4000, 2000.0);
            let mut length = 0.0;
            let mut last = reference.at(0.0);
            for i in 1..=samples {
                let p = reference.at(window * i as f64 / samples as f64);
                length += (p - last).norm();
                last = p;
            }
            let mean_speed = length / window;
            if let Reference::Sinusoids { x, y, .. } = &mut reference {
                let scale = if mean_speed > 0.0 { speed / mean_speed } else { 1.0 };
                for k in x.iter_mut().chain(y.iter_mut()) {
                    k[1] *= scale;
                }
            }
            reference
        }
    }
}

fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Tilt command at `time_s` from the schedule (latest entry at or before it).
fn tilt_command(scenario: &Scenario, time_s: f64) -> f64 {
    let rc = &scenario.rov_camera;
    let mut cmd = rc.tilt_deg;
    let mut best = f64::NEG_INFINITY;
    for [t, deg] in &rc.tilt_schedule {
        if *t <= time_s && *t >= best {
            best = *t;
            cmd = *deg;
        }
    }
    cmd.clamp(rc.tilt_limits_deg[0], rc.tilt_limits_deg[1])
}

/// Simulates the whole run.
pub fn simulate_motion(scenario: &Scenario) -> Trajectory {
    let mut rng = Rng::new(scenario.seed, Stream::Motion);
    let reference = build_reference(scenario, &mut rng);
    let path = &scenario.path;
    let pool = &scenario.pool;
    let limit = Vector2::new(
        (pool.length_m / 2.0 - WALL_MARGIN_M[0]).max(0.0),
        (pool.width_m / 2.0 - WALL_MARGIN_M[1]).max(0.0),
    );
    let clamp_to_pool = |p: Vector2<f64>| Vector2::new(p.x.clamp(-limit.x, limit.x), p.y.clamp(-limit.y, limit.y));
    let hold = path.start_hold_s;
    let path_ref = |t: f64| clamp_to_pool(reference.at((t - hold).max(0.0)));
    let leave = &scenario.events;
    let leave_sides: Vec<f64> =
        leave.leave_view_s.iter().map(|w| if path_ref(w[0]).x < 0.0 { -1.0 } else { 1.0 }).collect();
    let xy_ref = |t: f64| -> Vector2<f64> {
        for (w, side) in leave.leave_view_s.iter().zip(&leave_sides) {
            if t >= w[0] && t < w[1] {
                let at_start = path_ref(w[0]);
                return clamp_to_pool(Vector2::new(side * leave.leave_view_x_m, at_start.y));
            }
        }
        path_ref(t)
    };
    let [z_lo, z_hi] = path.depth_range_m;
    let z_mid = (z_lo + z_hi) / 2.0;
    let z_half = (z_hi - z_lo) / 2.0 * 0.92;
    let (zp1, zp2) = (rng.range(0.0, std::f64::consts::TAU), rng.range(0.0, std::f64::consts::TAU));
    let w_depth = std::f64::consts::TAU / path.depth_period_s;
    let z_ref = |t: f64| {
        let s = (t - hold).max(0.0);
        z_mid + z_half * (0.75 * (w_depth * s + zp1).sin() + 0.25 * (2.3 * w_depth * s + zp2).sin())
    };
    // Roll and pitch: two sinusoids each, amplitude at most the configured one.
    let amp = path.roll_pitch_amplitude_deg.to_radians();
    let osc: Vec<[f64; 3]> = [(0.6, 0.23), (0.4, 0.61), (0.6, 0.17), (0.4, 0.47)]
        .iter()
        .map(|&(a, f)| {
            [a * amp, std::f64::consts::TAU * f * rng.range(0.8, 1.25), rng.range(0.0, std::f64::consts::TAU)]
        })
        .collect();
    let osc_at = |c: &[[f64; 3]], t: f64| -> (f64, f64) {
        c.iter().fold((0.0, 0.0), |(v, d), k| {
            (v + k[0] * (k[1] * t + k[2]).sin(), d + k[0] * k[1] * (k[1] * t + k[2]).cos())
        })
    };

    let n = (scenario.duration_s / STEP_S).ceil() as usize + 3;
    let mut states = Vec::with_capacity(n);
    let omega = path.tracking_bandwidth_rad_s;
    let mut p = xy_ref(0.0);
    let mut v = Vector2::zeros();
    let mut a = Vector2::zeros();
    let (mut z, mut vz, mut az) = (z_ref(0.0), 0.0, 0.0);
    let first_heading = {
        let ahead = path_ref(hold + 1.0) - path_ref(hold);
        if ahead.norm() > 1e-6 {
            ahead.y.atan2(ahead.x)
        } else {
            0.0
        }
    };
    let (mut yaw, mut yaw_rate) = (first_heading, 0.0);
    let mut tilt = tilt_command(scenario, 0.0);
    let yaw_rate_max = path.yaw_rate_max_deg_s.to_radians();
    let a_lag = (STEP_S / ACCEL_LAG_S).min(1.0);
    for k in 0..n {
        let t = k as f64 * STEP_S;
        let (roll, droll) = osc_at(&osc[0..2], t);
        let (pitch, dpitch) = osc_at(&osc[2..4], t);

        // Horizontal: critically damped tracking, smoothed and limited. The
        // acceleration chosen now is the one applied until the next step.
        let r = xy_ref(t);
        let mut a_cmd = (r - p) * (omega * omega) - v * (2.0 * omega);
        let a_norm = a_cmd.norm();
        if a_norm > path.max_accel_m_s2 {
            a_cmd *= path.max_accel_m_s2 / a_norm;
        }
        a += (a_cmd - a) * a_lag;
        let mut v_next = v + a * STEP_S;
        let speed = v_next.norm();
        if speed > path.max_speed_m_s {
            v_next *= path.max_speed_m_s / speed;
            a = (v_next - v) / STEP_S;
        }

        // Vertical.
        let w = DEPTH_BANDWIDTH_RAD_S;
        let az_cmd = (w * w * (z_ref(t) - z) - 2.0 * w * vz).clamp(-MAX_VERTICAL_ACCEL_M_S2, MAX_VERTICAL_ACCEL_M_S2);
        az += (az_cmd - az) * a_lag;
        let vz_next = (vz + az * STEP_S).clamp(-MAX_VERTICAL_SPEED_M_S, MAX_VERTICAL_SPEED_M_S);
        az = (vz_next - vz) / STEP_S;

        states.push(TruthState {
            time_s: t,
            position: Vector3::new(p.x, p.y, z),
            velocity: Vector3::new(v.x, v.y, vz),
            acceleration: Vector3::new(a.x, a.y, az),
            euler: Vector3::new(roll, pitch, yaw),
            euler_rates: Vector3::new(droll, dpitch, yaw_rate),
            tilt_deg: tilt,
        });

        v = v_next;
        p += v * STEP_S;
        vz = vz_next;
        z += vz * STEP_S;

        // Yaw follows the direction of travel.
        let rate_cmd = if v.norm() > YAW_HOLD_SPEED_M_S {
            (YAW_GAIN * wrap_angle(v.y.atan2(v.x) - yaw)).clamp(-yaw_rate_max, yaw_rate_max)
        } else {
            0.0
        };
        yaw_rate += (rate_cmd - yaw_rate) * (STEP_S / YAW_RATE_LAG_S).min(1.0);
        yaw += yaw_rate * STEP_S;

        // Tilt servo: constant speed towards the command.
        let cmd = tilt_command(scenario, t);
        let step = scenario.rov_camera.tilt_speed_deg_s * STEP_S;
        tilt += (cmd - tilt).clamp(-step, step);
    }
    Trajectory { states }
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;

    fn run(kind: PathKind) -> (Scenario, Trajectory) {
        let mut s = Scenario::default();
        s.path.kind = kind;
        s.duration_s = 120.0;
        let t = simulate_motion(&s);
        (s, t)
    }

    #[test]
    fn motion_respects_limits() {
        for kind in [PathKind::Lawnmower, PathKind::Square, PathKind::Manual] {
            let (s, traj) = run(kind);
            let mut travelled = 0.0;
            for w in traj.states().windows(2) {
                let st = &w[0];
                let speed = st.velocity.xy().norm();
                assert!(speed <= s.path.max_speed_m_s + 1e-9, "{kind:?} speed {speed}");
                let [lo, hi] = s.path.depth_range_m;
                assert!(st.position.z >= lo - 0.02 && st.position.z <= hi + 0.02, "{kind:?} z {}", st.position.z);
                assert!(st.euler.x.abs() <= 2.0f64.to_radians() + 1e-9);
                assert!(st.euler_rates.z.abs() <= s.path.yaw_rate_max_deg_s.to_radians() + 1e-9);
                assert!(st.position.x.abs() < 2.75 && st.position.y.abs() < 1.35);
                travelled += (w[1].position - w[0].position).norm();
            }
            assert!(travelled > 10.0, "{kind:?} travelled only {travelled} m");
        }
    }

    #[test]
    fn acceleration_integrates_to_the_trajectory() {
        let (_, traj) = run(PathKind::Manual);
        let states = traj.states();
        for w in states.windows(2).step_by(97) {
            let dv = (w[1].velocity - w[0].velocity) / STEP_S;
            assert!((dv - w[0].acceleration).norm() < 1e-9);
            let dp = (w[1].position - w[0].position) / STEP_S;
            assert!((dp - w[1].velocity).norm() < 1e-9);
        }
    }

    #[test]
    fn leave_view_drives_out_and_back() {
        let mut s = Scenario::default();
        s.duration_s = 60.0;
        s.events.leave_view_s = vec![[10.0, 30.0]];
        let traj = simulate_motion(&s);
        assert!(traj.at(29.0).position.x.abs() > 2.0);
        assert!(traj.at(55.0).position.x.abs() < 1.5);
    }
}
