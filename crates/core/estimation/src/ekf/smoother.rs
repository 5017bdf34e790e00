//! Fixed-interval Rauch-Tung-Striebel smoothing of the filter's estimates.
//!
//! The filter knows at each instant only the past; a replay knows the whole
//! recording. The smoother runs backwards over every estimate the filter made
//! (its posterior after each measurement and after each prediction to a
//! cycle time, [`FilterStep`]s) and gives the estimate given every
//! measurement: what the ROV did, where the filter gives what it knew.
//!
//! Between two steps the filter's time update is retraced with its own model
//! ([`Filter::extended_prediction_of`]: the kinematic transition, its
//! Jacobian at the earlier posterior, the process noise with
//! `dynamic_process_noise_covariance` honoured). For the unscented filter
//! this is the extended linearisation of its model (an extended smoother over
//! unscented estimates).

use nalgebra::Cholesky;

pub use super::filter::FilterStep;
use super::filter::{symmetrize, wrap_state_angles, Filter, StateMatrix};
use super::step_log::StepLog;

/// The smoothed estimate of every step, in the same order: the last equals the
/// filter's (it has seen everything); each earlier one is corrected by the
/// difference between the later smoothed estimate and what the filter
/// predicted for it.
///
/// Steps without a forward time update (the same stamp, or an out-of-order
/// measurement corrected without prediction) are linked by the identity. A
/// link whose predicted covariance cannot be factored (a singular or
/// non-finite step) cuts the chain there: the earlier step starts a new
/// backward pass from its own filtered estimate.
pub fn smooth(filter: &Filter, steps: &[FilterStep]) -> Vec<FilterStep> {
    let mut smoothed = Vec::with_capacity(steps.len());
    smooth_backward(filter, steps.len(), steps.iter().rev().cloned(), &mut |_, step| smoothed.push(step.clone()));
    smoothed.reverse();
    smoothed
}

/// [`smooth`] over every step a [`StepLog`] holds, without holding them all:
/// the log gives them back a stretch at a time, last first, and `keep(k,
/// smoothed)` gets each one's smoothed estimate, last first (`k`: the step's
/// index). The same arithmetic as [`smooth`] on the same steps, so the same
/// bits.
pub fn smooth_log(filter: &Filter, log: &StepLog, keep: &mut dyn FnMut(usize, &FilterStep)) {
    smooth_backward(filter, log.len(), log.steps_last_first(), keep);
}

/// The backward pass over steps given last first: each smoothed estimate
/// needs only its own filtered one and the later step's smoothed one.
fn smooth_backward(
    filter: &Filter,
    len: usize,
    steps_last_first: impl Iterator<Item = FilterStep>,
    keep: &mut dyn FnMut(usize, &FilterStep),
) {
    let mut later: Option<FilterStep> = None;
    for (k, now) in (0..len).rev().zip(steps_last_first) {
        let smoothed = match later.as_ref() {
            // The last step has seen everything already.
            None => now,
            Some(later) => smoothed_step(filter, now, later),
        };
        keep(k, &smoothed);
        later = Some(smoothed);
    }
}

/// One step of the backward recursion: `now`'s filtered estimate corrected
/// by the difference between the later step's smoothed estimate and what the
/// filter predicted for it from `now`.
fn smoothed_step(filter: &Filter, now: FilterStep, later: &FilterStep) -> FilterStep {
    let dt = later.stamp_secs - now.stamp_secs;
    let (predicted, predicted_covariance, jacobian) = if dt.is_finite() && dt > 0.0 {
        filter.extended_prediction_of(&now.state, &now.covariance, dt)
    } else {
        (now.state, now.covariance, StateMatrix::identity())
    };
    let Some(gain) = gain(&now.covariance, &jacobian, &predicted_covariance) else { return now };
    let mut innovation = later.state - predicted;
    wrap_state_angles(&mut innovation);
    let mut state = now.state + gain * innovation;
    wrap_state_angles(&mut state);
    let mut covariance = now.covariance + gain * (later.covariance - predicted_covariance) * gain.transpose();
    symmetrize(&mut covariance);
    let finite = state.iter().chain(covariance.iter()).all(|v| v.is_finite());
    match finite {
        true => FilterStep { stamp_secs: now.stamp_secs, state, covariance },
        false => now,
    }
}

/// The smoother gain C = P·Jᵀ·P⁻¹ of the predicted covariance P⁻, solved by
/// Cholesky (P⁻ is symmetric and positive definite for any step the filter
/// took), or `None` when it is not.
fn gain(covariance: &StateMatrix, jacobian: &StateMatrix, predicted: &StateMatrix) -> Option<StateMatrix> {
    let factor = Cholesky::new(*predicted)?;
    // C·P⁻ = P·Jᵀ  <=>  P⁻·Cᵀ = J·P (both covariances symmetric).
    let transposed = factor.solve(&(jacobian * covariance));
    Some(transposed.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ekf::filter::{index::*, FilterParams, Measurement};

    /// A filter fed noisy x positions of a body moving at 0.2 m/s, with a
    /// gap: the smoother's estimate in the gap is far better than the filter's.
    fn run(gap: (f64, f64)) -> (Filter, Vec<FilterStep>, Vec<f64>) {
        let mut filter = Filter::new(FilterParams::default());
        let mut steps = Vec::new();
        let mut truth = Vec::new();
        let mut noise = 0.37_f64;
        for k in 0..200 {
            let t = k as f64 * 0.05;
            let x = 0.2 * t + 0.1 * (0.7 * t).sin();
            if t > gap.0 && t < gap.1 {
                filter.predict_to(t);
            } else {
                noise = (noise * 997.0 + 0.131).fract();
                let mut m = Measurement::new(t);
                m.select(X, x + (noise - 0.5) * 0.02, 1e-4);
                m.select(Y, 0.0, 1e-4);
                filter.process(&m);
            }
            steps.push(FilterStep { stamp_secs: t, state: *filter.state(), covariance: *filter.covariance() });
            truth.push(x);
        }
        (filter, steps, truth)
    }

    #[test]
    fn smoothing_bridges_a_gap_and_shrinks_the_covariance() {
        let (filter, steps, truth) = run((4.0, 6.0));
        let smoothed = smooth(&filter, &steps);
        assert_eq!(smoothed.len(), steps.len());
        assert_eq!(smoothed.last(), steps.last(), "the last step has seen everything already");
        let rmse = |s: &[FilterStep], range: std::ops::Range<f64>| {
            let e: Vec<f64> = s
                .iter()
                .zip(&truth)
                .filter(|(s, _)| range.contains(&s.stamp_secs))
                .map(|(s, x)| s.state[X] - x)
                .collect();
            (e.iter().map(|e| e * e).sum::<f64>() / e.len() as f64).sqrt()
        };
        let (filtered, bridged) = (rmse(&steps, 4.0..6.0), rmse(&smoothed, 4.0..6.0));
        assert!(bridged < filtered / 3.0, "in the gap: smoothed {bridged} m, filtered {filtered} m");
        assert!(rmse(&smoothed, 1.0..4.0) <= rmse(&steps, 1.0..4.0) * 1.05);
        for (s, f) in smoothed.iter().zip(&steps) {
            assert!(s.covariance[(X, X)] <= f.covariance[(X, X)] * (1.0 + 1e-9) + 1e-15, "{}", s.stamp_secs);
        }
    }

    #[test]
    fn a_step_that_cannot_be_factored_cuts_the_chain_without_poisoning_it() {
        let (filter, mut steps, _) = run((20.0, 20.0));
        steps[100].covariance[(X, X)] = f64::NAN;
        let smoothed = smooth(&filter, &steps);
        assert!(smoothed.iter().all(|s| s.state.iter().all(|v| v.is_finite())));
        assert_eq!(smoothed[99].state, steps[99].state, "the link into the broken step is cut");
    }
}
