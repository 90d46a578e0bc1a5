//! Run the paper's protocol against simulated participants and print per-trial outcomes: a quick look at
//! how a simulated cohort responds to the three strategies.
//!
//! ```text
//! cargo run -p gaitcue-sim --example simulate_trials [-- <participants> <seed> [healthy|slower] [trace]]
//! ```
//!
//! Per person: a 7-minute control walk (baseline = mean window cadence after the first minute), then
//! fixed, proportional and adaptive × UP (1.2·baseline) and DOWN (0.8·baseline), 7 minutes each with cues
//! only in the first 6, and a 2-minute rest before each trial. Outcomes per trial: mean window cadence
//! and target MAE (as % of the target) over the whole trial, fraction of windows in band, percent-on.

use gaitcue_core::beats::cue_on_time_s;
use gaitcue_core::{session, Controller, ControllerConfig, CueTrain, Sample, Step, StrategyKind};
use gaitcue_sim::{CohortDistribution, Shared, SimulatedParticipant};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;

const TRIAL_S: f64 = 420.0;
const CUE_S: f64 = 360.0;
const REST_S: f64 = 120.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let people: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3);
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let cohort = match args.next().as_deref() {
        Some("slower") => CohortDistribution::slower_variable(),
        _ => CohortDistribution::default(),
    };
    let trace = args.next().as_deref() == Some("trace");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    println!("cohort {}", cohort.name);
    println!(
        "{:>3} {:>12} {:>4} {:>8} {:>8} {:>8} {:>7} {:>8} {:>6}",
        "id", "strategy", "dir", "base Hz", "target", "mean f", "MAE %", "in band", "on %"
    );
    for id in 0..people {
        let traits = cohort.draw(&mut rng);
        let person = RefCell::new(SimulatedParticipant::new(traits, seed * 1000 + id)?);
        let baseline = control(&person)?;
        for strategy in [
            StrategyKind::Fixed,
            StrategyKind::proportional(),
            StrategyKind::adaptive(seed * 1000 + id),
        ] {
            for (dir, factor) in [("UP", 1.2), ("DOWN", 0.8)] {
                person.borrow_mut().rest(REST_S)?;
                let target = factor * baseline;
                let out = trial(&person, strategy, target, baseline, trace)?;
                println!(
                    "{:>3} {:>12} {:>4} {:>8.3} {:>8.3} {:>8.3} {:>7.2} {:>8.2} {:>6.1}",
                    id,
                    strategy.name(),
                    dir,
                    baseline,
                    target,
                    out.mean_hz,
                    100.0 * out.mae_frac,
                    out.in_band,
                    100.0 * out.on_s / CUE_S
                );
            }
        }
        let p = person.borrow();
        println!(
            "    preferred {:.3} Hz, follow {:.2}, drift tau {:.1} s, habituation at the end {:.3}",
            traits.preferred_stride_hz,
            traits.follow_fraction,
            traits.drift_tau_s,
            p.habituation_factor()
        );
    }
    Ok(())
}

/// The control walk: baseline = mean window cadence after the first minute.
fn control(person: &RefCell<SimulatedParticipant>) -> Result<f64, Box<dyn std::error::Error>> {
    let t0 = person.borrow().time_s();
    let mut c = Controller::new(ControllerConfig::paper(StrategyKind::Fixed, 1.0, 1.0))?;
    c.set_cueing(false);
    let (mut sum, mut n) = (0.0, 0u32);
    session::run(
        &mut c,
        &mut Shared::new(person),
        &mut Shared::new(person),
        t0 + TRIAL_S,
        |s, step| {
            if let Some(w) = &step.window {
                if s.t_s > t0 + 60.0 && w.window.is_good() {
                    sum += w.window.stride_hz;
                    n += 1;
                }
            }
        },
    );
    Ok(sum / f64::from(n.max(1)))
}

struct Outcome {
    mean_hz: f64,
    mae_frac: f64,
    in_band: f64,
    on_s: f64,
}

fn trial(
    person: &RefCell<SimulatedParticipant>,
    strategy: StrategyKind,
    target: f64,
    baseline: f64,
    trace: bool,
) -> Result<Outcome, Box<dyn std::error::Error>> {
    let t0 = person.borrow().time_s();
    let mut c = Controller::new(ControllerConfig::paper(strategy, target, baseline))?;
    let mut trains: Vec<CueTrain> = Vec::new();
    let (mut sum, mut abs, mut inb, mut n) = (0.0, 0.0, 0.0, 0u32);
    let mut observe = |_: &Sample, step: &Step| {
        if let Some(t) = step.train {
            trains.push(t);
        }
        if let Some(w) = &step.window {
            if trace {
                let p = person.borrow();
                println!(
                    "      t {:7.1}  est {:.3}  true {:.3}  goal-state {:.3}  cue {:.3}  h {:.3}",
                    w.window.t_s - t0,
                    w.window.stride_hz,
                    p.true_stride_hz(),
                    p.cadence_hz(),
                    w.decision.cue_hz(),
                    p.habituation_factor()
                );
            }
            if w.window.is_good() {
                sum += w.window.stride_hz;
                abs += (w.window.stride_hz - target).abs() / target;
                inb += if w.in_band { 1.0 } else { 0.0 };
                n += 1;
            }
        }
    };
    let (mut src, mut out) = (Shared::new(person), Shared::new(person));
    session::run(&mut c, &mut src, &mut out, t0 + CUE_S, &mut observe);
    c.set_cueing(false);
    session::run(&mut c, &mut src, &mut out, t0 + TRIAL_S, &mut observe);
    let n = f64::from(n.max(1));
    Ok(Outcome {
        mean_hz: sum / n,
        mae_frac: abs / n,
        in_band: inb / n,
        on_s: cue_on_time_s(&trains, t0 + CUE_S),
    })
}
