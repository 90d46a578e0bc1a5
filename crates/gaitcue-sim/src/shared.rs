//! Use one participant as both ends of a session.
//!
//! `gaitcue_core::run_trial` takes the sample source and the cue output as two separate `&mut`
//! borrows, but a simulated person is both: the gyroscope *and* the ears. [`Shared`] lends one
//! `RefCell` to both roles, borrowing it only for the duration of each `next_sample` or `play` call, so
//! the one session loop of the core drives simulations unchanged (SPEC §1: one code path).
//!
//! ```
//! use std::cell::RefCell;
//! use gaitcue_core::{run_trial, Controller, ControllerConfig, StrategyKind, TrialPlan};
//! use gaitcue_sim::{CohortDistribution, Shared, SimulatedParticipant};
//!
//! let traits = CohortDistribution::default().typical();
//! let person = RefCell::new(SimulatedParticipant::new(traits, 7).unwrap());
//! let f = traits.preferred_stride_hz;
//! let mut c = Controller::new(ControllerConfig::paper(StrategyKind::Fixed, 1.2 * f, f)).unwrap();
//! let plan = TrialPlan { duration_s: 30.0, cue_until_s: 30.0 };
//! let log = run_trial(&mut c, &mut Shared::new(&person), &mut Shared::new(&person), plan, |_, _| {});
//! assert_eq!(log.samples, 30 * 285);
//! person.borrow_mut().rest(120.0).unwrap();
//! ```

use gaitcue_core::{CueOutput, CueTrain, Sample, SampleSource};
use std::cell::RefCell;

/// A handle on a shared participant (or any source/output) that implements whichever of
/// [`SampleSource`] and [`CueOutput`] the inner value implements. Make two handles on the same cell and
/// pass one as the source and one as the output. Borrows are per call, so reading the participant from
/// the session's `observe` callback (`cell.borrow()`) is fine.
#[derive(Debug, Clone, Copy)]
pub struct Shared<'a, T>(&'a RefCell<T>);

impl<'a, T> Shared<'a, T> {
    /// A handle on `cell`.
    pub fn new(cell: &'a RefCell<T>) -> Self {
        Shared(cell)
    }
}

impl<T: SampleSource> SampleSource for Shared<'_, T> {
    fn next_sample(&mut self) -> Option<Sample> {
        self.0.borrow_mut().next_sample()
    }
}

impl<T: CueOutput> CueOutput for Shared<'_, T> {
    fn play(&mut self, train: &CueTrain) {
        self.0.borrow_mut().play(train)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CohortDistribution, SimulatedParticipant};
    use gaitcue_core::{run_trial, Controller, ControllerConfig, StrategyKind, TrialPlan};

    #[test]
    fn a_fixed_cue_session_reaches_the_participant_through_the_core_loop() {
        let traits = CohortDistribution::default().typical();
        let f = traits.preferred_stride_hz;
        let person = RefCell::new(SimulatedParticipant::new(traits, 21).unwrap());
        let cfg = ControllerConfig::paper(StrategyKind::Fixed, 1.2 * f, f);
        let mut c = Controller::new(cfg).unwrap();
        let mut trains = 0;
        let mut late_hz = Vec::new();
        let plan = TrialPlan {
            duration_s: 90.0,
            cue_until_s: 90.0,
        };
        run_trial(
            &mut c,
            &mut Shared::new(&person),
            &mut Shared::new(&person),
            plan,
            |s, step| {
                trains += usize::from(step.train.is_some());
                if s.t_s > 60.0 {
                    late_hz.push(person.borrow().cadence_hz());
                }
            },
        );
        let p = person.borrow();
        assert!(trains > 5, "{trains} trains");
        assert!(p.beats_heard() > 8 * 5);
        let late = late_hz.iter().sum::<f64>() / late_hz.len() as f64;
        // Moved most of the way to the target, but (partial following) not all of it.
        assert!(late > 1.1 * f && late < 1.19 * f, "{late} for f_pref {f}");
    }
}
