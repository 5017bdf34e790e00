//! The filter's estimates after each of its steps (a measurement fused, or a
//! prediction to a cycle time), kept for the smoother in a tenth of their
//! size: not the estimates themselves (a state and a 15x15 covariance, 1.9 kB
//! each, 90 a second with the lab's sensors: 1.2 GB for a two-hour recording)
//! but what made them: each measurement's selected members (a few hundred
//! bytes), each prediction's time, and a copy of the filter every
//! [`CHECKPOINT_STEPS`] steps. The smoother asks for the steps a stretch at a
//! time, last first, and each stretch is recomputed from its copy by the same
//! filter code on the same inputs: the same bits as the estimates the filter
//! made.

use super::filter::FilterStep;
use super::filter::{Filter, Measurement, Outcome, STATE_SIZE};

/// Steps between two copies of the filter: a copy is about 6 kB (its
/// parameters included), a stretch recomputed holds this many steps.
pub const CHECKPOINT_STEPS: usize = 512;

/// The filter's steps as the operations that made them, with copies of the
/// filter to recompute them from. A log is recorded in segments (the node
/// hands one on after each message, [`StepRecorder::take`]) and
/// [`append`](Self::append)ed into one; only a log whose first segment was
/// the first recorded can give its steps back.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepLog {
    /// Copies of the filter before some operations.
    checkpoints: Vec<Checkpoint>,
    /// What moved the filter, in order.
    ops: Vec<FilterOp>,
    /// The processed measurements' selected values, then their covariance
    /// block (row-major), per operation.
    values: Vec<f64>,
    /// The index of this log's first step among every step recorded.
    first_step: usize,
    /// Steps recorded in this log (operations with `step` set).
    steps: usize,
    /// For each state the node output, the step it copies (an index among
    /// every step recorded), if any.
    outputs: Vec<Option<usize>>,
}

#[derive(Clone, Debug, PartialEq)]
struct Checkpoint {
    /// Index of the operation the copy was made before (in this log).
    op: usize,
    filter: Box<Filter>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct FilterOp {
    kind: OpKind,
    /// Whether the node recorded a step after it.
    step: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum OpKind {
    /// [`Filter::predict_to`].
    PredictTo(f64),
    /// [`Filter::process`] of a measurement: its stamp, threshold, selected
    /// members (bit i: member i), and where its values start in `values`.
    Process { stamp_secs: f64, mahalanobis_threshold: f64, update: u16, values: usize },
}

impl StepLog {
    /// Steps in this log.
    pub fn len(&self) -> usize {
        self.steps
    }

    /// Whether it holds no step.
    pub fn is_empty(&self) -> bool {
        self.steps == 0
    }

    /// For each state the node output while this log was recorded, in order,
    /// the index of the step it copies (among every step recorded).
    pub fn outputs(&self) -> &[Option<usize>] {
        &self.outputs
    }

    /// Bytes the log holds (its vectors' lengths; the copies of the filter
    /// counted at their size).
    pub fn bytes(&self) -> usize {
        self.checkpoints.len() * (std::mem::size_of::<Checkpoint>() + std::mem::size_of::<Filter>())
            + self.ops.len() * std::mem::size_of::<FilterOp>()
            + self.values.len() * std::mem::size_of::<f64>()
            + self.outputs.len() * std::mem::size_of::<Option<usize>>()
    }

    /// Adds the segment recorded after this log's last one.
    ///
    /// # Panics
    /// If `later` does not start where this log ends (a segment lost or
    /// repeated): the steps could not be recomputed.
    pub fn append(&mut self, later: StepLog) {
        if later.ops.is_empty() && later.outputs.is_empty() {
            return;
        }
        if self.ops.is_empty() && self.outputs.is_empty() {
            *self = later;
            return;
        }
        assert_eq!(later.first_step, self.first_step + self.steps, "a segment of the filter's steps is missing");
        let (ops, values) = (self.ops.len(), self.values.len());
        self.checkpoints.extend(later.checkpoints.into_iter().map(|c| Checkpoint { op: c.op + ops, ..c }));
        self.ops.extend(later.ops.into_iter().map(|op| match op.kind {
            OpKind::Process { stamp_secs, mahalanobis_threshold, update, values: start } => FilterOp {
                kind: OpKind::Process { stamp_secs, mahalanobis_threshold, update, values: start + values },
                ..op
            },
            OpKind::PredictTo(_) => op,
        }));
        self.values.extend(later.values);
        self.steps += later.steps;
        self.outputs.extend(later.outputs);
    }

    /// Every step, recomputed stretch by stretch from the last (each stretch
    /// from its copy of the filter), last first.
    ///
    /// # Panics
    /// If the log does not start with a copy of the filter (it is not the
    /// whole recording's: [`append`](Self::append)).
    pub fn steps_last_first(&self) -> impl Iterator<Item = FilterStep> + '_ {
        assert!(
            self.ops.is_empty() || self.checkpoints.first().is_some_and(|c| c.op == 0),
            "the log of the filter's steps does not start at the filter's start"
        );
        (0..self.checkpoints.len()).rev().flat_map(move |c| {
            let end = self.checkpoints.get(c + 1).map_or(self.ops.len(), |next| next.op);
            let mut stretch = self.stretch(c, end);
            stretch.reverse();
            stretch
        })
    }

    /// The steps of operations `checkpoints[c].op..end`, recomputed.
    fn stretch(&self, c: usize, end: usize) -> Vec<FilterStep> {
        let checkpoint = &self.checkpoints[c];
        let mut filter = (*checkpoint.filter).clone();
        let mut steps = Vec::new();
        for op in &self.ops[checkpoint.op..end] {
            match op.kind {
                OpKind::PredictTo(stamp_secs) => filter.predict_to(stamp_secs),
                OpKind::Process { .. } => {
                    filter.process(&self.measurement(op));
                }
            }
            if op.step {
                steps.push(FilterStep {
                    stamp_secs: filter.last_measurement_secs().unwrap_or(f64::NAN),
                    state: *filter.state(),
                    covariance: *filter.covariance(),
                });
            }
        }
        steps
    }

    /// The measurement a `Process` operation processed: its selected members
    /// as they were, the rest zero (the filter reads only selected ones).
    fn measurement(&self, op: &FilterOp) -> Measurement {
        let OpKind::Process { stamp_secs, mahalanobis_threshold, update, values } = op.kind else {
            unreachable!("not a measurement")
        };
        let mut m = Measurement::new(stamp_secs);
        m.mahalanobis_threshold = mahalanobis_threshold;
        let selected: Vec<usize> = (0..STATE_SIZE).filter(|i| update & (1 << i) != 0).collect();
        let k = selected.len();
        let (value, covariance) = self.values[values..values + k + k * k].split_at(k);
        for (a, &i) in selected.iter().enumerate() {
            m.update[i] = true;
            m.values[i] = value[a];
            for (b, &j) in selected.iter().enumerate() {
                m.covariance[(i, j)] = covariance[a * k + b];
            }
        }
        m
    }
}

/// Records a [`StepLog`] as the filter node runs its filter: each operation
/// before it is applied, a copy of the filter every [`CHECKPOINT_STEPS`]
/// steps, the steps the node keeps and what each output copies.
#[derive(Clone, Debug, Default)]
pub struct StepRecorder {
    log: StepLog,
    /// Steps recorded since the last copy of the filter (`None`: none made yet).
    since_checkpoint: Option<usize>,
    /// Steps recorded in every segment so far.
    total_steps: usize,
}

impl StepRecorder {
    /// Applies `m` to `filter` (as [`Filter::process`]), recording it.
    pub fn process(&mut self, filter: &mut Filter, m: &Measurement) -> Outcome {
        self.checkpoint_if_due(filter);
        let mut update = 0u16;
        let selected: Vec<usize> = (0..STATE_SIZE).filter(|&i| m.update[i]).collect();
        let values = self.log.values.len();
        for &i in &selected {
            update |= 1 << i;
            self.log.values.push(m.values[i]);
        }
        for &i in &selected {
            for &j in &selected {
                self.log.values.push(m.covariance[(i, j)]);
            }
        }
        let kind = OpKind::Process {
            stamp_secs: m.stamp_secs,
            mahalanobis_threshold: m.mahalanobis_threshold,
            update,
            values,
        };
        self.log.ops.push(FilterOp { kind, step: false });
        filter.process(m)
    }

    /// Predicts `filter` to `stamp_secs` (as [`Filter::predict_to`]), recording it.
    pub fn predict_to(&mut self, filter: &mut Filter, stamp_secs: f64) {
        self.checkpoint_if_due(filter);
        self.log.ops.push(FilterOp { kind: OpKind::PredictTo(stamp_secs), step: false });
        filter.predict_to(stamp_secs);
    }

    /// The filter's estimate after the last operation is a step (the
    /// smoother's input).
    pub fn step(&mut self) {
        if let Some(op) = self.log.ops.last_mut() {
            if !op.step {
                op.step = true;
                self.log.steps += 1;
                self.total_steps += 1;
                self.since_checkpoint = self.since_checkpoint.map(|n| n + 1);
            }
        }
    }

    /// The node output the filter's current estimate: a copy of the last step.
    pub fn output(&mut self) {
        self.log.outputs.push(self.total_steps.checked_sub(1));
    }

    /// What was recorded since the last call, to [`StepLog::append`] to the
    /// earlier segments.
    pub fn take(&mut self) -> StepLog {
        let first_step = self.total_steps;
        let log = std::mem::take(&mut self.log);
        self.log.first_step = first_step;
        log
    }

    fn checkpoint_if_due(&mut self, filter: &Filter) {
        if self.since_checkpoint.is_none_or(|n| n >= CHECKPOINT_STEPS) {
            self.log.checkpoints.push(Checkpoint { op: self.log.ops.len(), filter: Box::new(filter.clone()) });
            self.since_checkpoint = Some(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::filter::{index::*, FilterParams};
    use crate::ekf::smoother::{smooth, smooth_log};

    /// A filter fed noisy x, y positions and yaw with correlated noise,
    /// predictions between, in segments of a few operations: every step the
    /// filter made, and the log of them.
    fn run(kind_unscented: bool) -> (Filter, Vec<FilterStep>, StepLog) {
        let mut params = FilterParams::default();
        if kind_unscented {
            params.kind = crate::ekf::filter::FilterKind::Unscented(Default::default());
        }
        let mut filter = Filter::new(params);
        let mut recorder = StepRecorder::default();
        let (mut steps, mut log) = (Vec::new(), StepLog::default());
        let mut noise = 0.37_f64;
        for k in 0..3000 {
            let t = k as f64 * 0.02;
            if k % 7 == 3 {
                recorder.predict_to(&mut filter, t + 0.01);
            } else {
                noise = (noise * 997.0 + 0.131).fract();
                let mut m = Measurement::new(t);
                m.select(X, 0.2 * t + (noise - 0.5) * 0.02, 1e-4);
                m.select(Y, (0.3 * t).sin(), 2e-4);
                m.select(YAW, 0.1 * t, 1e-3);
                m.covariance[(X, Y)] = 3e-5;
                m.covariance[(Y, X)] = 3e-5;
                m.mahalanobis_threshold = if k % 11 == 0 { 0.5 } else { f64::MAX };
                recorder.process(&mut filter, &m);
            }
            if filter.is_initialized() {
                recorder.step();
                steps.push(FilterStep {
                    stamp_secs: filter.last_measurement_secs().unwrap(),
                    state: *filter.state(),
                    covariance: *filter.covariance(),
                });
            }
            if k % 5 == 0 {
                recorder.output();
            }
            if k % 13 == 0 {
                log.append(recorder.take());
            }
        }
        log.append(recorder.take());
        (filter, steps, log)
    }

    #[test]
    fn the_log_gives_back_every_step_bit_for_bit_and_smooths_as_the_steps_do() {
        for unscented in [false, true] {
            let (filter, steps, log) = run(unscented);
            assert_eq!(log.len(), steps.len());
            let mut again: Vec<FilterStep> = log.steps_last_first().collect();
            again.reverse();
            assert!(again == steps, "recomputed steps differ (unscented: {unscented})");
            let mut from_log = vec![None; steps.len()];
            smooth_log(&filter, &log, &mut |k, s| from_log[k] = Some(s.clone()));
            let from_steps: Vec<Option<FilterStep>> = smooth(&filter, &steps).into_iter().map(Some).collect();
            assert!(from_log == from_steps, "the log smooths differently (unscented: {unscented})");
            // A tenth of the steps' size.
            let full = steps.len() * std::mem::size_of::<FilterStep>();
            assert!(log.bytes() * 5 < full, "{} bytes against {full}", log.bytes());
            // Each output copies the last step recorded before it.
            assert_eq!(log.outputs().len(), 600);
            assert_eq!(log.outputs()[1], Some(5));
        }
    }

    #[test]
    #[should_panic(expected = "missing")]
    fn a_lost_segment_is_refused() {
        let mut filter = Filter::new(FilterParams::default());
        let mut recorder = StepRecorder::default();
        let mut log = StepLog::default();
        for k in 0..3 {
            let mut m = Measurement::new(k as f64);
            m.select(X, 0.0, 1.0);
            recorder.process(&mut filter, &m);
            recorder.step();
            let segment = recorder.take();
            if k != 1 {
                log.append(segment);
            }
        }
    }
}
