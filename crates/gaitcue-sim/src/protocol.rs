//! The paper's protocol run against a simulated participant: the control walk that fixes the baseline,
//! and cued trials, through the core's own trial loop (`gaitcue_core::run_trial`), with the
//! participant's true cadence recorded beside every window for analysis.

use crate::error::SimError;
use crate::participant::SimulatedParticipant;
use crate::shared::Shared;
use gaitcue_core::protocol::{baseline_hz, Protocol};
use gaitcue_core::{run_trial, Controller, ControllerConfig, Sample, Step, TrialLog, TrialPlan};
use std::cell::RefCell;
use std::collections::VecDeque;

/// One simulated trial: the core's log plus what only a simulation knows.
#[derive(Debug, Clone)]
pub struct SimulatedTrial {
    /// Windows, trains and counts, exactly as a live session would log them.
    pub log: TrialLog,
    pub plan: TrialPlan,
    pub config: ControllerConfig,
    /// For each window of `log.windows` (same order): the participant's true stride frequency over
    /// that window (Hz): strides completed within the window's span, count / total duration; the
    /// current stride's frequency if none completed.
    pub true_stride_hz: Vec<f64>,
    /// Habituation factor at the end of the trial.
    pub habituation_end: f64,
}

/// Run one trial of `plan` with a controller built from `config`, the participant as both sensor and
/// ears. The trial starts at the participant's current time; call [`SimulatedParticipant::rest`]
/// between trials.
pub fn simulate_trial(
    person: &RefCell<SimulatedParticipant>,
    config: ControllerConfig,
    plan: TrialPlan,
) -> Result<SimulatedTrial, SimError> {
    simulate_trial_observed(person, config, plan, |_, _| {})
}

/// [`simulate_trial`], also handing every sample and step to `observe` (to store raw samples, strides,
/// faults).
pub fn simulate_trial_observed(
    person: &RefCell<SimulatedParticipant>,
    config: ControllerConfig,
    plan: TrialPlan,
    mut observe: impl FnMut(&Sample, &Step),
) -> Result<SimulatedTrial, SimError> {
    let mut controller = Controller::new(config)?;
    // Completed strides (end time, duration): enough for any 4-stride window.
    let mut recent: VecDeque<(f64, f64)> = VecDeque::with_capacity(32);
    let mut strides_seen = person.borrow().strides();
    let mut last_duration = person.borrow().stride_duration_s();
    let mut true_hz = Vec::new();
    let log = run_trial(
        &mut controller,
        &mut Shared::new(person),
        &mut Shared::new(person),
        plan,
        |sample, step| {
            observe(sample, step);
            let p = person.borrow();
            if p.strides() != strides_seen {
                if recent.len() == recent.capacity() {
                    recent.pop_front();
                }
                recent.push_back((sample.t_s, last_duration));
                strides_seen = p.strides();
            }
            last_duration = p.stride_duration_s();
            if let Some(w) = &step.window {
                let from = w.window.t_s - w.window.duration_s;
                let (n, total) = recent
                    .iter()
                    .filter(|(t, _)| *t > from && *t <= w.window.t_s)
                    .fold((0u32, 0.0), |(n, s), (_, d)| (n + 1, s + d));
                true_hz.push(if n > 0 {
                    f64::from(n) / total
                } else {
                    p.true_stride_hz()
                });
            }
        },
    );
    Ok(SimulatedTrial {
        log,
        plan,
        config,
        true_stride_hz: true_hz,
        habituation_end: person.borrow().habituation_factor(),
    })
}

/// The control walk: `protocol.control_s` without cues, with a controller built from `template` (its
/// target and baseline are irrelevant, cueing is off). Returns the walk and the baseline cadence: the
/// median good-window cadence after `protocol.baseline_settle_s` (`gaitcue_core::protocol::baseline_hz`).
pub fn control_walk(
    person: &RefCell<SimulatedParticipant>,
    protocol: &Protocol,
    template: ControllerConfig,
) -> Result<(SimulatedTrial, f64), SimError> {
    let walk = simulate_trial(person, template, TrialPlan::silent(protocol.control_s))?;
    let baseline = baseline_hz(&walk.log.windows, walk.log.t0_s, protocol.baseline_settle_s)
        .ok_or(SimError::NoBaseline)?;
    Ok((walk, baseline))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CohortDistribution;
    use gaitcue_core::StrategyKind;

    #[test]
    fn control_walk_finds_the_preferred_cadence_and_a_trial_cues_only_when_allowed() {
        let traits = CohortDistribution::default().typical();
        let f = traits.preferred_stride_hz;
        let person = RefCell::new(SimulatedParticipant::new(traits, 31).unwrap());
        let protocol = Protocol::default();
        let template = ControllerConfig::paper(StrategyKind::Fixed, 1.0, 1.0);
        let (walk, baseline) = control_walk(&person, &protocol, template).unwrap();
        assert!(walk.log.trains.is_empty());
        assert_eq!(walk.true_stride_hz.len(), walk.log.windows.len());
        let settled: Vec<(f64, f64)> = walk
            .log
            .windows
            .iter()
            .zip(&walk.true_stride_hz)
            .filter(|(w, _)| w.window.t_s - walk.log.t0_s >= 30.0)
            .map(|(w, t)| (w.window.stride_hz, *t))
            .collect();
        // The paper's instantaneous window values scatter by a few percent; their median over the
        // 7-minute walk still lands within 1 % of the true cadence.
        let truth = settled.iter().map(|s| s.1).sum::<f64>() / settled.len() as f64;
        assert!((truth - f).abs() < 0.01 * f, "true {truth} vs {f}");
        assert!(
            (baseline - truth).abs() < 0.01 * truth,
            "baseline {baseline} vs {truth}"
        );

        person.borrow_mut().rest(protocol.rest_s).unwrap();
        let cfg = ControllerConfig::paper(StrategyKind::Fixed, 1.2 * baseline, baseline);
        let plan = TrialPlan {
            duration_s: 120.0,
            cue_until_s: 90.0,
        };
        let trial = simulate_trial(&person, cfg, plan).unwrap();
        let t0 = trial.log.t0_s;
        assert!(
            (t0 - (protocol.control_s + protocol.rest_s)).abs() < 0.01,
            "t0 {t0}"
        );
        assert!(trial.log.trains.len() > 5);
        assert!(trial
            .log
            .trains
            .iter()
            .all(|tr| tr.first_beat_t_s < t0 + 90.0 + 1.0));
        assert_eq!(trial.true_stride_hz.len(), trial.log.windows.len());
        // The true cadence went up under the cues, and the windows' estimates agree with it.
        let cued: Vec<(f64, f64)> = trial
            .log
            .windows
            .iter()
            .zip(&trial.true_stride_hz)
            .filter(|(w, _)| w.window.t_s - t0 > 30.0 && w.window.t_s - t0 < 90.0)
            .map(|(w, t)| (w.window.stride_hz, *t))
            .collect();
        let n = cued.len() as f64;
        let est = cued.iter().map(|c| c.0).sum::<f64>() / n;
        let truth = cued.iter().map(|c| c.1).sum::<f64>() / n;
        assert!(truth > 1.1 * f, "{truth}");
        assert!((est - truth).abs() < 0.01 * truth, "{est} vs {truth}");
        assert!(trial.habituation_end < 1.0);
    }
}
