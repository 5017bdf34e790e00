//! robot_localization's `ekf_node` around the filter: turning ROS messages into
//! measurements (frames, covariances, update vectors, the IMU's special cases),
//! queueing them, and running the filter on its periodic clock.
//!
//! Frames follow REP 103/105: poses are measured in `world_frame`, twists,
//! accelerations and the IMU's data in `base_link_frame`; a sensor in another
//! frame is brought there with the static transform buffer.

use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};

use super::config::{EkfConfig, SensorConfig, SensorKind};
use super::filter::{index::*, Filter, Measurement, Outcome, StateVector, STATE_SIZE};
use super::packed_covariance::PackedCovariance;
use super::step_log::{StepLog, StepRecorder};
use crate::decode::Value;
use crate::msgs::{
    Header, Imu, Odometry, PoseWithCovariance, PoseWithCovarianceStamped, RosMessage, TfMessage, TwistWithCovariance,
    TwistWithCovarianceStamped,
};
use crate::tf::TransformBuffer;

/// Which part of a sensor's message a measurement came from. robot_localization
/// splits odometry into pose and twist, and IMU data into orientation, angular
/// velocity and linear acceleration, each with its own rejection threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MeasurementPart {
    /// Position and orientation.
    Pose,
    /// Linear and angular velocity.
    Twist,
    /// IMU orientation.
    Orientation,
    /// IMU angular velocity.
    AngularVelocity,
    /// IMU linear acceleration.
    LinearAcceleration,
}

impl MeasurementPart {
    /// A lower-case label.
    pub fn label(self) -> &'static str {
        match self {
            MeasurementPart::Pose => "pose",
            MeasurementPart::Twist => "twist",
            MeasurementPart::Orientation => "orientation",
            MeasurementPart::AngularVelocity => "angular velocity",
            MeasurementPart::LinearAcceleration => "linear acceleration",
        }
    }
}

/// What happened to the measurements of one part of one sensor.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PartCounts {
    /// Fused into the estimate (including the one that initialised it).
    pub used: u64,
    /// Rejected by the Mahalanobis gate.
    pub rejected_outlier: u64,
    /// Rejected because a value, covariance or stamp was NaN or infinite.
    pub rejected_non_finite: u64,
    /// Not usable for another reason (unknown frame, singular covariance, ...).
    pub rejected_other: u64,
}

impl PartCounts {
    /// All rejections.
    pub fn rejected(&self) -> u64 {
        self.rejected_outlier + self.rejected_non_finite + self.rejected_other
    }
}

/// Per-sensor bookkeeping, reported to the user.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorReport {
    /// Parameter name, e.g. `imu0`.
    pub name: String,
    /// Topic.
    pub topic: String,
    /// Messages received.
    pub messages: u64,
    /// Messages that could not be read as the sensor's type.
    pub unreadable: u64,
    /// Counts per measured part.
    pub parts: Vec<(MeasurementPart, PartCounts)>,
    /// The most recent problem, for the user.
    pub last_problem: Option<String>,
}

impl SensorReport {
    /// Counts of one part (created on first use).
    fn part(&mut self, part: MeasurementPart) -> &mut PartCounts {
        if let Some(i) = self.parts.iter().position(|(p, _)| *p == part) {
            return &mut self.parts[i].1;
        }
        self.parts.push((part, PartCounts::default()));
        &mut self.parts.last_mut().expect("just pushed").1
    }
}

/// The filter's output at one cycle of its clock.
#[derive(Clone, Debug, PartialEq)]
pub struct FilteredState {
    /// Time the state refers to (the last fused measurement, or the predicted
    /// time after a sensor timeout), seconds.
    pub stamp_secs: f64,
    /// The 15-member state.
    pub state: StateVector,
    /// Its covariance (symmetric: kept as its upper triangle).
    pub covariance: PackedCovariance,
}

impl FilteredState {
    /// Orientation as a quaternion (from roll, pitch, yaw).
    pub fn orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(self.state[ROLL], self.state[PITCH], self.state[YAW])
    }
}

#[derive(Clone)]
struct QueuedMeasurement {
    sensor: usize,
    part: MeasurementPart,
    measurement: Measurement,
}

/// Per-sensor memory for `_relative` and `_differential`.
#[derive(Clone, Default)]
struct SensorMemory {
    /// `_relative`: the first pose, removed from all later ones.
    first_pose: Option<Isometry3<f64>>,
    /// `_differential`: the previous pose, its covariance and stamp.
    previous_pose: Option<(Isometry3<f64>, nalgebra::Matrix6<f64>, f64)>,
}

/// Idle filter cycles run one by one across a gap in the messages; beyond this
/// many the clock restarts at the next message.
const MAX_CATCH_UP_CYCLES: f64 = 1000.0;

/// A message one of the node's sensors takes, typed: what robot_localization
/// subscribes to for each input kind.
#[derive(Clone, Debug)]
// Built once per message and passed by reference: boxing would only add an allocation.
#[allow(clippy::large_enum_variant)]
pub enum SensorMessage {
    /// An `odomN` input.
    Odometry(Odometry),
    /// A `poseN` input.
    Pose(PoseWithCovarianceStamped),
    /// A `twistN` input.
    Twist(TwistWithCovarianceStamped),
    /// An `imuN` input.
    Imu(Imu),
}

impl SensorMessage {
    /// The input kind this message feeds.
    pub fn kind(&self) -> SensorKind {
        match self {
            SensorMessage::Odometry(_) => SensorKind::Odom,
            SensorMessage::Pose(_) => SensorKind::Pose,
            SensorMessage::Twist(_) => SensorKind::Twist,
            SensorMessage::Imu(_) => SensorKind::Imu,
        }
    }

    /// Reads a decoded message as the type a sensor of `kind` takes.
    pub fn from_value(kind: SensorKind, value: &Value) -> Result<SensorMessage, String> {
        let unreadable = |e: crate::decode::ViewError| format!("not a {}: {e}", kind.type_name());
        Ok(match kind {
            SensorKind::Odom => SensorMessage::Odometry(Odometry::from_value(value).map_err(unreadable)?),
            SensorKind::Pose => SensorMessage::Pose(PoseWithCovarianceStamped::from_value(value).map_err(unreadable)?),
            SensorKind::Twist => {
                SensorMessage::Twist(TwistWithCovarianceStamped::from_value(value).map_err(unreadable)?)
            }
            SensorKind::Imu => SensorMessage::Imu(Imu::from_value(value).map_err(unreadable)?),
        })
    }
}

/// The ekf_node: feed it `/tf_static` and sensor messages in log-time order.
///
/// Cloning a node snapshots everything it will compute from (the filter, its
/// queue, clock and per-sensor memory), which is what replay seeking uses.
#[derive(Clone)]
pub struct EkfNode {
    config: EkfConfig,
    filter: Filter,
    tf: TransformBuffer,
    reports: Vec<SensorReport>,
    memory: Vec<SensorMemory>,
    queue: Vec<QueuedMeasurement>,
    /// Time of the next cycle of the periodic clock, seconds.
    next_cycle_secs: Option<f64>,
    last_output_stamp: Option<f64>,
    /// The filter's steps since the last [`EkfNode::take_steps`], when
    /// recorded ([`EkfNode::record_steps`]), for smoothing.
    steps: Option<StepRecorder>,
}

/// `(roll, pitch, yaw)` of a rotation (tf2's getRPY convention: R = Rz Ry Rx).
fn rpy(q: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    q.euler_angles()
}

fn matrix6(cov: &[f64; 36]) -> nalgebra::Matrix6<f64> {
    nalgebra::Matrix6::from_row_slice(cov)
}

fn matrix3(cov: &[f64; 9]) -> Matrix3<f64> {
    Matrix3::from_row_slice(cov)
}

/// `R C Rᵀ` for a 6x6 covariance over two 3-vectors rotated by `r`.
fn rotate6(cov: &nalgebra::Matrix6<f64>, r: &Matrix3<f64>) -> nalgebra::Matrix6<f64> {
    let mut big = nalgebra::Matrix6::zeros();
    big.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    big.fixed_view_mut::<3, 3>(3, 3).copy_from(r);
    big * cov * big.transpose()
}

/// Rotates a 3-member update mask the way robot_localization does: a member of
/// the target frame is measured if any sensor member that maps onto it is.
fn rotate_mask(mask: [bool; 3], r: &Matrix3<f64>) -> [bool; 3] {
    let v = Vector3::new(mask[0] as u8 as f64, mask[1] as u8 as f64, mask[2] as u8 as f64);
    let rotated = r.abs() * v;
    [rotated.x > 1e-6, rotated.y > 1e-6, rotated.z > 1e-6]
}

fn all_finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

impl EkfNode {
    /// A node configured like robot_localization's, with no transforms yet.
    pub fn new(config: EkfConfig) -> EkfNode {
        let filter = Filter::new(config.filter_params());
        let reports = config
            .sensors
            .iter()
            .map(|s| SensorReport {
                name: s.name.clone(),
                topic: s.topic.clone(),
                messages: 0,
                unreadable: 0,
                parts: Vec::new(),
                last_problem: None,
            })
            .collect();
        let memory = config.sensors.iter().map(|_| SensorMemory::default()).collect();
        // The configuration's own static transforms (a launch file's
        // publishers) first: the recording's /tf_static, added later, wins.
        let mut tf = TransformBuffer::new();
        tf.add_static(&TfMessage { transforms: config.static_transforms.clone() });
        EkfNode {
            config,
            filter,
            tf,
            reports,
            memory,
            queue: Vec::new(),
            next_cycle_secs: None,
            last_output_stamp: None,
            steps: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &EkfConfig {
        &self.config
    }

    /// The filter.
    pub fn filter(&self) -> &Filter {
        &self.filter
    }

    /// From now on, keeps the filter's estimate after every measurement and
    /// every prediction to a cycle time, for [`take_steps`](Self::take_steps).
    pub fn record_steps(&mut self) {
        self.steps.get_or_insert_with(StepRecorder::default);
    }

    /// The steps recorded since the last call (none unless recording), and
    /// for each state output since, the step it copies: a segment to
    /// [`StepLog::append`] to the earlier ones.
    pub fn take_steps(&mut self) -> StepLog {
        self.steps.as_mut().map(StepRecorder::take).unwrap_or_default()
    }

    /// [`Filter::process`], recorded when steps are.
    fn process_measurement(&mut self, m: &Measurement) -> Outcome {
        match self.steps.as_mut() {
            Some(recorder) => recorder.process(&mut self.filter, m),
            None => self.filter.process(m),
        }
    }

    /// [`Filter::predict_to`], recorded when steps are.
    fn predict_filter_to(&mut self, stamp_secs: f64) {
        match self.steps.as_mut() {
            Some(recorder) => recorder.predict_to(&mut self.filter, stamp_secs),
            None => self.filter.predict_to(stamp_secs),
        }
    }

    /// The filter's estimate now is a step, if it has one.
    fn record_step(&mut self) {
        if let (Some(recorder), true) = (self.steps.as_mut(), self.filter.is_initialized()) {
            if self.filter.last_measurement_secs().is_some() {
                recorder.step();
            }
        }
    }

    /// Per-sensor counts.
    pub fn reports(&self) -> &[SensorReport] {
        &self.reports
    }

    /// The static transforms received so far.
    pub fn transforms(&self) -> &TransformBuffer {
        &self.tf
    }

    /// Topics the node listens to (its sensors' topics).
    pub fn sensor_topics(&self) -> impl Iterator<Item = &str> {
        self.config.sensors.iter().map(|s| s.topic.as_str())
    }

    /// Takes in the static transforms of a `/tf_static` message.
    pub fn handle_tf_static(&mut self, message: &TfMessage) -> Vec<String> {
        self.tf.add_static(message)
    }

    /// Advances the clock to `log_time_secs`, running every filter cycle due
    /// before it, and returns the states those cycles output.
    pub fn advance_to(&mut self, log_time_secs: f64) -> Vec<FilteredState> {
        let period = 1.0 / self.config.frequency.max(1e-3);
        let mut out = Vec::new();
        let mut next = *self.next_cycle_secs.get_or_insert(log_time_secs);
        if (log_time_secs - next) / period > MAX_CATCH_UP_CYCLES {
            // A gap in the recording (or a corrupt log time): run the cycle that is
            // due, then restart the clock here instead of idling through the gap.
            out.extend(self.cycle(next));
            next = log_time_secs;
        }
        while next < log_time_secs {
            out.extend(self.cycle(next));
            next += period;
        }
        self.next_cycle_secs = Some(next);
        out
    }

    /// Runs the final cycle after the last message (integrating what is queued).
    pub fn finish(&mut self) -> Vec<FilteredState> {
        let next = self.next_cycle_secs.unwrap_or(0.0);
        let last_stamp = self.queue.iter().map(|q| q.measurement.stamp_secs).fold(next, f64::max);
        self.cycle(last_stamp).into_iter().collect()
    }

    /// Handles one decoded message of the sensor listening on `topic`, logged at
    /// `log_time_secs`. Messages must come in log-time order. Returns the states
    /// output by the filter cycles that ran up to this message's arrival.
    pub fn handle_message(&mut self, topic: &str, log_time_secs: f64, value: &Value) -> Vec<FilteredState> {
        self.handle(topic, log_time_secs, |kind| SensorMessage::from_value(kind, value))
    }

    /// [`handle_message`](Self::handle_message) for a message already typed
    /// (a measurement the caller made, not one it decoded).
    pub fn handle_sensor_message(
        &mut self,
        topic: &str,
        log_time_secs: f64,
        message: &SensorMessage,
    ) -> Vec<FilteredState> {
        self.handle(topic, log_time_secs, |kind| {
            if message.kind() == kind {
                Ok(message.clone())
            } else {
                Err(format!("not a {}: a {} was given", kind.type_name(), message.kind().type_name()))
            }
        })
    }

    fn handle(
        &mut self,
        topic: &str,
        log_time_secs: f64,
        typed: impl Fn(SensorKind) -> Result<SensorMessage, String>,
    ) -> Vec<FilteredState> {
        let out = self.advance_to(log_time_secs);
        for sensor in 0..self.config.sensors.len() {
            if self.config.sensors[sensor].topic == topic {
                self.reports[sensor].messages += 1;
                match typed(self.config.sensors[sensor].kind) {
                    Ok(message) => self.prepare(sensor, &message),
                    Err(problem) => {
                        self.reports[sensor].unreadable += 1;
                        self.reports[sensor].last_problem =
                            Some(format!("{}: {problem}", self.config.sensors[sensor].name));
                    }
                }
            }
        }
        out
    }

    /// One cycle of robot_localization's periodic update at `now_secs`: fuse the
    /// queued measurements stamped up to now in stamp order; after a sensor
    /// timeout, or every cycle with `predict_to_current_time`, predict to now
    /// (the output is then stamped now, and a measurement stamped before it
    /// that is fused later corrects without a prediction, as in
    /// robot_localization).
    fn cycle(&mut self, now_secs: f64) -> Option<FilteredState> {
        self.queue.sort_by(|a, b| a.measurement.stamp_secs.total_cmp(&b.measurement.stamp_secs));
        let due = self.queue.iter().take_while(|q| q.measurement.stamp_secs <= now_secs).count();
        let due: Vec<QueuedMeasurement> = self.queue.drain(..due).collect();
        let fused_any = !due.is_empty();
        for q in due {
            let outcome = self.process_measurement(&q.measurement);
            // A rejected measurement still moved the filter by its prediction.
            if !matches!(
                outcome,
                Outcome::Ignored | Outcome::RejectedNonFinite { .. } | Outcome::RejectedNonFiniteStamp
            ) {
                self.record_step();
            }
            let report = &mut self.reports[q.sensor];
            let counts = report.part(q.part);
            match outcome {
                Outcome::Initialized | Outcome::Applied { .. } => counts.used += 1,
                Outcome::RejectedMahalanobis { squared_mahalanobis, threshold } => {
                    counts.rejected_outlier += 1;
                    report.last_problem = Some(format!(
                        "{} at {:.3} s rejected: Mahalanobis distance {:.2} >= threshold {threshold}",
                        q.part.label(),
                        q.measurement.stamp_secs,
                        squared_mahalanobis.sqrt()
                    ));
                }
                Outcome::RejectedNonFinite { .. } | Outcome::RejectedNonFiniteStamp => {
                    counts.rejected_non_finite += 1;
                    report.last_problem =
                        Some(format!("{} at {:.3} s: NaN or inf", q.part.label(), q.measurement.stamp_secs));
                }
                Outcome::RejectedSingular => counts.rejected_other += 1,
                Outcome::Ignored => {}
            }
        }
        if !self.filter.is_initialized() {
            return None;
        }
        let last = self.filter.last_measurement_secs()?;
        let timed_out = !fused_any && now_secs - last >= self.config.sensor_timeout;
        if self.config.predict_to_current_time || timed_out {
            let before = self.filter.last_measurement_secs();
            self.predict_filter_to(now_secs);
            if self.filter.last_measurement_secs() != before {
                self.record_step();
            }
        }
        let stamp = self.filter.last_measurement_secs()?;
        if self.last_output_stamp == Some(stamp) {
            return None;
        }
        self.last_output_stamp = Some(stamp);
        if let Some(recorder) = self.steps.as_mut() {
            recorder.output();
        }
        Some(FilteredState {
            stamp_secs: stamp,
            state: *self.filter.state(),
            covariance: self.filter.covariance().into(),
        })
    }

    fn enqueue(&mut self, sensor: usize, part: MeasurementPart, measurement: Measurement) {
        self.queue.push(QueuedMeasurement { sensor, part, measurement });
    }

    /// Counts a part rejected before it reached the filter.
    fn reject(&mut self, sensor: usize, part: MeasurementPart, non_finite: bool, problem: String) {
        let report = &mut self.reports[sensor];
        let counts = report.part(part);
        if non_finite {
            counts.rejected_non_finite += 1;
        } else {
            counts.rejected_other += 1;
        }
        report.last_problem = Some(problem);
    }

    /// Queues the measurements of a message of the sensor's type.
    fn prepare(&mut self, sensor: usize, message: &SensorMessage) {
        match message {
            SensorMessage::Odometry(odom) => {
                self.prepare_pose(sensor, &odom.header, &odom.pose);
                let twist_header = Header { frame_id: odom.child_frame_id.clone(), ..odom.header.clone() };
                self.prepare_twist(sensor, &twist_header, &odom.twist);
            }
            SensorMessage::Pose(pose) => self.prepare_pose(sensor, &pose.header, &pose.pose),
            SensorMessage::Twist(twist) => self.prepare_twist(sensor, &twist.header, &twist.twist),
            SensorMessage::Imu(imu) => self.prepare_imu(sensor, imu),
        }
    }

    /// The sensor's update vector for `members`. (In two_d_mode the filter
    /// itself pins the out-of-plane members on every measurement, as
    /// robot_localization's forceTwoD does.)
    fn mask(&self, sensor: &SensorConfig, members: std::ops::Range<usize>) -> Vec<bool> {
        members.map(|i| sensor.update[i]).collect()
    }

    fn new_measurement(&self, stamp: &crate::msgs::Time, threshold: f64) -> Measurement {
        let mut m = Measurement::new(stamp.to_secs());
        m.mahalanobis_threshold = threshold;
        m
    }

    /// Transform `target_from_source` from the static buffer; identity for an
    /// empty frame id or the target itself.
    fn lookup(&self, target: &str, source: &str) -> Result<Isometry3<f64>, String> {
        if source.is_empty() || source == target {
            return Ok(Isometry3::identity());
        }
        self.tf.lookup(target, source).map_err(|e| e.to_string())
    }

    fn prepare_pose(&mut self, sensor: usize, header: &Header, pose: &PoseWithCovariance) {
        let config = self.config.sensors[sensor].clone();
        let mask = self.mask(&config, X..VX);
        if !mask.iter().any(|&b| b) {
            return;
        }
        let part = MeasurementPart::Pose;
        let p = pose.pose.position;
        let q = pose.pose.orientation;
        if !all_finite(&[p.x, p.y, p.z, q.x, q.y, q.z, q.w]) || !all_finite(&pose.covariance) {
            return self.reject(
                sensor,
                part,
                true,
                format!("{}: pose at {:.3} s has NaN or inf", config.name, header.stamp.to_secs()),
            );
        }
        let Some(rotation) = q.to_na() else {
            return self.reject(sensor, part, false, format!("{}: pose orientation has zero norm", config.name));
        };
        let mut measured = Isometry3::from_parts(nalgebra::Translation3::new(p.x, p.y, p.z), rotation);
        let mut covariance = matrix6(&pose.covariance);
        if config.relative {
            let first = *self.memory[sensor].first_pose.get_or_insert(measured);
            measured = first.inverse() * measured;
        }
        let world_from_frame = match self.lookup(&self.config.world_frame, &header.frame_id) {
            Ok(t) => t,
            Err(e) => return self.reject(sensor, part, false, format!("{}: {e}", config.name)),
        };
        let r = world_from_frame.rotation.to_rotation_matrix().into_inner();
        let world_pose = world_from_frame * measured;
        covariance = rotate6(&covariance, &r);
        let position_mask = rotate_mask([mask[0], mask[1], mask[2]], &r);
        let orientation_mask = rotate_mask([mask[3], mask[4], mask[5]], &r);
        let stamp = header.stamp.to_secs();

        if config.differential {
            // robot_localization's differential mode: the change since the previous
            // pose, divided by the time between them, is fused as a body velocity.
            let previous = self.memory[sensor].previous_pose.replace((world_pose, covariance, stamp));
            let Some((previous_pose, previous_cov, previous_stamp)) = previous else {
                return;
            };
            let dt = stamp - previous_stamp;
            if dt <= 0.0 {
                return;
            }
            let delta = previous_pose.inverse() * world_pose;
            let (dr, dp, dy) = rpy(&delta.rotation);
            let t = delta.translation.vector;
            let velocity = [t.x / dt, t.y / dt, t.z / dt, dr / dt, dp / dt, dy / dt];
            let body_r = previous_pose.rotation.to_rotation_matrix().into_inner().transpose();
            let cov = rotate6(&(covariance + previous_cov), &body_r) / (dt * dt);
            let mut m = self.new_measurement(&header.stamp, config.pose_rejection_threshold);
            let selected: Vec<bool> = position_mask.iter().chain(orientation_mask.iter()).copied().collect();
            fill(&mut m, VX, &velocity, &cov, &selected);
            return self.enqueue(sensor, part, m);
        }

        let (roll, pitch, yaw) = rpy(&world_pose.rotation);
        let t = world_pose.translation.vector;
        let mut m = self.new_measurement(&header.stamp, config.pose_rejection_threshold);
        let selected: Vec<bool> = position_mask.iter().chain(orientation_mask.iter()).copied().collect();
        fill(&mut m, X, &[t.x, t.y, t.z, roll, pitch, yaw], &covariance, &selected);
        self.enqueue(sensor, part, m);
    }

    fn prepare_twist(&mut self, sensor: usize, header: &Header, twist: &TwistWithCovariance) {
        let config = self.config.sensors[sensor].clone();
        let mask = self.mask(&config, VX..AX);
        if !mask.iter().any(|&b| b) {
            return;
        }
        let part = MeasurementPart::Twist;
        let (l, a) = (twist.twist.linear, twist.twist.angular);
        if !l.is_finite() || !a.is_finite() || !all_finite(&twist.covariance) {
            return self.reject(
                sensor,
                part,
                true,
                format!("{}: twist at {:.3} s has NaN or inf", config.name, header.stamp.to_secs()),
            );
        }
        let base_from_frame = match self.lookup(&self.config.base_link_frame, &header.frame_id) {
            Ok(t) => t,
            Err(e) => return self.reject(sensor, part, false, format!("{}: {e}", config.name)),
        };
        let r = base_from_frame.rotation.to_rotation_matrix().into_inner();
        let angular = r * a.to_na();
        // A sensor away from the body origin sees the body's rotation as extra
        // linear velocity (v_sensor = v_body + ω × r); robot_localization removes
        // it with the filter's current angular velocity.
        let state = self.filter.state();
        let omega = Vector3::new(state[VROLL], state[VPITCH], state[VYAW]);
        let linear = r * l.to_na() + base_from_frame.translation.vector.cross(&omega);
        let covariance = rotate6(&matrix6(&twist.covariance), &r);
        let selected: Vec<bool> = rotate_mask([mask[0], mask[1], mask[2]], &r)
            .into_iter()
            .chain(rotate_mask([mask[3], mask[4], mask[5]], &r))
            .collect();
        let mut m = self.new_measurement(&header.stamp, config.twist_rejection_threshold);
        fill(&mut m, VX, &[linear.x, linear.y, linear.z, angular.x, angular.y, angular.z], &covariance, &selected);
        self.enqueue(sensor, part, m);
    }

    fn prepare_imu(&mut self, sensor: usize, imu: &Imu) {
        let config = self.config.sensors[sensor].clone();
        let name = config.name.clone();
        let base_from_imu = match self.lookup(&self.config.base_link_frame, &imu.header.frame_id) {
            Ok(t) => t,
            Err(e) => {
                for part in [
                    MeasurementPart::Orientation,
                    MeasurementPart::AngularVelocity,
                    MeasurementPart::LinearAcceleration,
                ] {
                    self.reject(sensor, part, false, format!("{name}: {e}"));
                }
                return;
            }
        };
        let mount = base_from_imu.rotation;
        let r = mount.to_rotation_matrix().into_inner();
        let stamp = imu.header.stamp;
        let q = imu.orientation;
        // ROS: a covariance starting with -1 means "this quantity is not provided".
        let provided = |cov: &[f64; 9]| cov[0] != -1.0;
        let orientation = all_finite(&[q.x, q.y, q.z, q.w]).then(|| q.to_na()).flatten();

        let mask = self.mask(&config, ROLL..VX);
        if mask.iter().any(|&b| b) && provided(&imu.orientation_covariance) {
            let part = MeasurementPart::Orientation;
            match orientation {
                Some(world_from_imu) if all_finite(&imu.orientation_covariance) => {
                    // The IMU reports its own orientation; the body's is that of
                    // the IMU with the mounting rotation taken off.
                    let world_from_base = world_from_imu * mount.inverse();
                    let (roll, pitch, yaw) = rpy(&world_from_base);
                    let cov3 = r * matrix3(&imu.orientation_covariance) * r.transpose();
                    let mut cov = nalgebra::Matrix6::zeros();
                    cov.fixed_view_mut::<3, 3>(3, 3).copy_from(&cov3);
                    let mut m = self.new_measurement(&stamp, config.pose_rejection_threshold);
                    let selected = [false, false, false, mask[0], mask[1], mask[2]];
                    fill(&mut m, X, &[0.0, 0.0, 0.0, roll, pitch, yaw], &cov, &selected);
                    self.enqueue(sensor, part, m);
                }
                _ => self.reject(
                    sensor,
                    part,
                    true,
                    format!("{name}: orientation at {:.3} s has NaN, inf or zero norm", stamp.to_secs()),
                ),
            }
        }

        let mask = self.mask(&config, VROLL..AX);
        if mask.iter().any(|&b| b) && provided(&imu.angular_velocity_covariance) {
            let part = MeasurementPart::AngularVelocity;
            let w = imu.angular_velocity;
            if w.is_finite() && all_finite(&imu.angular_velocity_covariance) {
                let w = r * w.to_na();
                let cov3 = r * matrix3(&imu.angular_velocity_covariance) * r.transpose();
                let mut m = self.new_measurement(&stamp, config.twist_rejection_threshold);
                fill3(&mut m, VROLL, &w, &cov3, &rotate_mask([mask[0], mask[1], mask[2]], &r));
                self.enqueue(sensor, part, m);
            } else {
                self.reject(
                    sensor,
                    part,
                    true,
                    format!("{name}: angular velocity at {:.3} s has NaN or inf", stamp.to_secs()),
                );
            }
        }

        let mask = self.mask(&config, AX..STATE_SIZE);
        if mask.iter().any(|&b| b) && provided(&imu.linear_acceleration_covariance) {
            let part = MeasurementPart::LinearAcceleration;
            let a = imu.linear_acceleration;
            if !a.is_finite() || !all_finite(&imu.linear_acceleration_covariance) {
                return self.reject(
                    sensor,
                    part,
                    true,
                    format!("{name}: linear acceleration at {:.3} s has NaN or inf", stamp.to_secs()),
                );
            }
            let mut a_imu = a.to_na();
            if config.remove_gravitational_acceleration {
                // An accelerometer at rest reads +g upwards. Gravity is taken out in
                // the IMU's own frame, with the IMU's own orientation, before the
                // mounting rotation, as robot_localization does.
                match orientation {
                    Some(world_from_imu) => {
                        let g = Vector3::new(0.0, 0.0, self.config.gravitational_acceleration);
                        a_imu -= world_from_imu.inverse() * g;
                    }
                    None => {
                        return self.reject(
                            sensor,
                            part,
                            true,
                            format!("{name}: gravity cannot be removed without a valid orientation"),
                        );
                    }
                }
            }
            let a_base = r * a_imu;
            let cov3 = r * matrix3(&imu.linear_acceleration_covariance) * r.transpose();
            let mut m = self.new_measurement(&stamp, config.linear_acceleration_rejection_threshold);
            fill3(&mut m, AX, &a_base, &cov3, &rotate_mask([mask[0], mask[1], mask[2]], &r));
            self.enqueue(sensor, part, m);
        }
    }
}

/// Writes six measured members starting at `first` with their 6x6 covariance.
fn fill(m: &mut Measurement, first: usize, values: &[f64; 6], cov: &nalgebra::Matrix6<f64>, selected: &[bool]) {
    for i in 0..6 {
        m.values[first + i] = values[i];
        m.update[first + i] = selected[i];
        for j in 0..6 {
            m.covariance[(first + i, first + j)] = cov[(i, j)];
        }
    }
}

/// Writes three measured members starting at `first` with their 3x3 covariance.
fn fill3(m: &mut Measurement, first: usize, values: &Vector3<f64>, cov: &Matrix3<f64>, selected: &[bool; 3]) {
    for i in 0..3 {
        m.values[first + i] = values[i];
        m.update[first + i] = selected[i];
        for j in 0..3 {
            m.covariance[(first + i, first + j)] = cov[(i, j)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Quaternion, Time, Transform, TransformStamped, Twist, Vector3 as V3};
    use std::f64::consts::FRAC_PI_2;

    fn node(yaml_sensors: &str) -> EkfNode {
        let yaml = format!("ekf:\n  ros__parameters:\n    frequency: 50.0\n{yaml_sensors}");
        EkfNode::new(EkfConfig::from_ros_yaml(&yaml, None).expect("config"))
    }

    fn header(frame: &str, secs: f64) -> Header {
        Header {
            stamp: Time { sec: secs.floor() as i32, nanosec: ((secs.fract()) * 1e9).round() as u32 },
            frame_id: frame.into(),
        }
    }

    fn static_tf(parent: &str, child: &str, xyz: [f64; 3], rpy: [f64; 3]) -> TfMessage {
        let q = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        TfMessage {
            transforms: vec![TransformStamped {
                header: header(parent, 0.0),
                child_frame_id: child.into(),
                transform: Transform {
                    translation: V3 { x: xyz[0], y: xyz[1], z: xyz[2] },
                    rotation: Quaternion::from_na(&q),
                },
            }],
        }
    }

    fn identity_cov(v: f64) -> [f64; 9] {
        [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v]
    }

    fn imu(frame: &str, secs: f64, world_from_imu: UnitQuaternion<f64>, accel: [f64; 3]) -> Imu {
        Imu {
            header: header(frame, secs),
            orientation: Quaternion::from_na(&world_from_imu),
            orientation_covariance: identity_cov(1e-6),
            angular_velocity: V3 { x: 0.0, y: 0.0, z: 0.0 },
            angular_velocity_covariance: identity_cov(1e-6),
            linear_acceleration: V3 { x: accel[0], y: accel[1], z: accel[2] },
            linear_acceleration_covariance: identity_cov(1e-4),
        }
    }

    fn run(node: &mut EkfNode, topic: &str, secs: f64, value: &Value) -> Vec<FilteredState> {
        node.handle_message(topic, secs, value)
    }

    const IMU_ORIENTATION_AND_ACCEL: &str = "    imu0: /imu\n    imu0_config: [false, false, false, true, true, true, false, false, false, false, false, false, true, true, true]\n    imu0_remove_gravitational_acceleration: true\n";

    #[test]
    fn a_rotated_imu_reports_the_body_orientation_and_gravity_free_acceleration() {
        let mut n = node(IMU_ORIENTATION_AND_ACCEL);
        // The IMU is mounted yawed 90° on the body; the body itself is yawed 30°.
        n.handle_tf_static(&static_tf("base_link", "imu_link", [0.1, 0.0, 0.2], [0.0, 0.0, FRAC_PI_2]));
        let world_from_base = UnitQuaternion::from_euler_angles(0.0, 0.0, 30f64.to_radians());
        let base_from_imu = UnitQuaternion::from_euler_angles(0.0, 0.0, FRAC_PI_2);
        let world_from_imu = world_from_base * base_from_imu;
        // At rest, level: the accelerometer reads +g up, plus 0.5 m/s² along the IMU's x (= body y).
        for i in 0..20 {
            let t = 100.0 + i as f64 * 0.02;
            run(&mut n, "/imu", t, &imu("imu_link", t, world_from_imu, [0.5, 0.0, 9.80665]).to_value());
        }
        let out = n.finish();
        let state = out.last().map(|s| s.state).unwrap_or(*n.filter().state());
        assert!((state[YAW] - 30f64.to_radians()).abs() < 1e-3, "yaw {}", state[YAW]);
        assert!(state[ROLL].abs() < 1e-3 && state[PITCH].abs() < 1e-3);
        assert!(state[AX].abs() < 1e-3, "ax {}", state[AX]);
        assert!((state[AY] - 0.5).abs() < 1e-3, "ay {}", state[AY]);
        assert!(state[AZ].abs() < 1e-3, "az {}", state[AZ]);
        let parts = &n.reports()[0].parts;
        assert!(parts.iter().all(|(_, c)| c.used == 20 && c.rejected() == 0), "{parts:?}");
    }

    #[test]
    fn nan_in_a_message_rejects_that_message_only_and_is_counted() {
        let mut n = node(IMU_ORIENTATION_AND_ACCEL);
        let level = UnitQuaternion::identity();
        for i in 0..10 {
            let t = 10.0 + i as f64 * 0.02;
            let mut m = imu("base_link", t, level, [0.0, 0.0, 9.80665]);
            if i == 4 {
                m.linear_acceleration.y = f64::NAN;
            }
            if i == 6 {
                m.orientation.w = f64::INFINITY;
            }
            run(&mut n, "/imu", t, &m.to_value());
        }
        n.finish();
        let report = &n.reports()[0];
        let count = |part| report.parts.iter().find(|(p, _)| *p == part).map(|(_, c)| c.clone()).expect("part");
        let accel = count(MeasurementPart::LinearAcceleration);
        let orientation = count(MeasurementPart::Orientation);
        // Message 4's acceleration and message 6's orientation (and, without a
        // valid orientation, its gravity-compensated acceleration) are rejected.
        assert_eq!((accel.used, accel.rejected_non_finite), (8, 2), "{accel:?}");
        assert_eq!((orientation.used, orientation.rejected_non_finite), (9, 1), "{orientation:?}");
        assert!(n.filter().state().iter().all(|x| x.is_finite()));
        assert!(report.last_problem.is_some());
    }

    #[test]
    fn a_twist_sensor_off_the_body_origin_is_brought_to_base_link() {
        let mut n = node("    twist0: /dvl\n    twist0_config: [false, false, false, false, false, false, true, true, true, false, false, false, false, false, false]\n");
        // A velocity sensor mounted backwards (yaw 180°).
        n.handle_tf_static(&static_tf("base_link", "dvl", [0.0, 0.0, 0.0], [0.0, 0.0, std::f64::consts::PI]));
        for i in 0..20 {
            let t = 5.0 + i as f64 * 0.05;
            let twist = TwistWithCovarianceStamped {
                header: header("dvl", t),
                twist: TwistWithCovariance {
                    twist: Twist { linear: V3 { x: -0.4, y: 0.1, z: 0.0 }, angular: V3::default() },
                    covariance: std::array::from_fn(|i| if i % 7 == 0 { 1e-4 } else { 0.0 }),
                },
            };
            run(&mut n, "/dvl", t, &twist.to_value());
        }
        n.finish();
        let s = n.filter().state();
        assert!((s[VX] - 0.4).abs() < 1e-3 && (s[VY] + 0.1).abs() < 1e-3, "v = ({}, {})", s[VX], s[VY]);
        assert!(s[X] > 0.3, "moved forward: x = {}", s[X]);
    }

    /// With `predict_to_current_time`, each 50 Hz cycle outputs the state
    /// predicted to the cycle's time, between 10 Hz velocity measurements;
    /// without it (and a sensor timeout longer than their interval), outputs
    /// are stamped at the measurements.
    #[test]
    fn predict_to_current_time_outputs_every_cycle_at_its_own_time() {
        let sensor = "    sensor_timeout: 1.0\n    twist0: /dvl\n    twist0_config: [false, false, false, false, false, false, true, false, false, false, false, false, false, false, false]\n";
        let outputs = |extra: &str| {
            let mut n = node(&format!("{sensor}{extra}"));
            let mut out = Vec::new();
            for i in 0..=10 {
                let t = 1.0 + i as f64 * 0.1;
                let twist = TwistWithCovarianceStamped {
                    header: header("base_link", t),
                    twist: TwistWithCovariance {
                        twist: Twist { linear: V3 { x: 1.0, y: 0.0, z: 0.0 }, angular: V3::default() },
                        covariance: std::array::from_fn(|i| if i % 7 == 0 { 1e-4 } else { 0.0 }),
                    },
                };
                // Each message arrives 5 ms after its stamp.
                out.extend(run(&mut n, "/dvl", t + 0.005, &twist.to_value()));
            }
            out
        };
        let at_measurements = outputs("");
        let at_cycles = outputs("    predict_to_current_time: true\n");
        // Measurement stamps are multiples of 0.1 s.
        assert!(at_measurements.iter().all(|s| ((s.stamp_secs * 10.0).round() - s.stamp_secs * 10.0).abs() < 1e-6));
        assert!(at_cycles.len() > 4 * at_measurements.len(), "{} vs {}", at_cycles.len(), at_measurements.len());
        let stamps: Vec<f64> = at_cycles.iter().map(|s| s.stamp_secs).collect();
        assert!(stamps.windows(2).all(|w| (w[1] - w[0] - 0.02).abs() < 1e-6), "{stamps:?}");
        // Moving at 1 m/s, x keeps pace with the cycle's time.
        let last = at_cycles.last().expect("outputs");
        let first_moving = at_cycles.iter().find(|s| s.state[VX] > 0.9).expect("moving");
        let travelled = last.state[X] - first_moving.state[X];
        assert!((travelled - (last.stamp_secs - first_moving.stamp_secs)).abs() < 0.05, "{travelled}");
    }

    #[test]
    fn relative_poses_start_at_zero_and_unknown_frames_are_reported() {
        let mut n = node("    pose0: /fix\n    pose0_config: [true, true, false, false, false, true, false, false, false, false, false, false, false, false, false]\n    pose0_relative: true\n");
        let pose = |t: f64, x: f64, frame: &str| {
            let mut p = PoseWithCovarianceStamped { header: header(frame, t), ..Default::default() };
            p.pose.pose.position.x = x;
            p.pose.pose.position.y = 2.0;
            p.pose.covariance = std::array::from_fn(|i| if i % 7 == 0 { 1e-4 } else { 0.0 });
            p.to_value()
        };
        run(&mut n, "/fix", 1.0, &pose(1.0, 10.0, "odom"));
        run(&mut n, "/fix", 1.1, &pose(1.1, 10.5, "odom"));
        run(&mut n, "/fix", 1.2, &pose(1.2, 11.0, "somewhere"));
        n.finish();
        let s = n.filter().state();
        assert!((s[X] - 0.5).abs() < 0.05 && s[Y].abs() < 0.05, "({}, {})", s[X], s[Y]);
        let report = &n.reports()[0];
        assert_eq!(report.parts[0].1.used, 2);
        assert_eq!(report.parts[0].1.rejected_other, 1);
        assert!(report.last_problem.as_deref().unwrap_or("").contains("`somewhere`"), "{report:?}");
    }

    #[test]
    fn a_message_of_the_wrong_type_is_counted_as_unreadable() {
        let mut n = node(IMU_ORIENTATION_AND_ACCEL);
        run(&mut n, "/imu", 1.0, &crate::msgs::Float64 { data: 1.0 }.to_value());
        assert_eq!(n.reports()[0].unreadable, 1);
        assert!(n.reports()[0].last_problem.as_deref().unwrap_or("").contains("sensor_msgs/msg/Imu"));
    }
}
