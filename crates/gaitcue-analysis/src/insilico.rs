//! In-silico studies: simulated participants walk the paper's whole protocol (SPEC §6) through the same
//! controller code as real people: a control walk that fixes the baseline, then the six conditions in a
//! per-participant random order, each trial with a fresh controller (so a fresh response model for every
//! adaptive trial), a rest between trials. Participants run in parallel on all cores; every random choice
//! comes from seeds derived from the study seed and the participant's index, so a study is reproducible
//! whatever the thread count and finishing order.

use crate::record::{Strategy, TrialKind, TrialRecord, WindowRecord};
use gaitcue_core::protocol::{baseline_hz, condition_order, Condition, Protocol};
use gaitcue_core::{
    ControllerConfig, Sample, SampleFault, StrategyKind, StrideEvent, TrialLog, TrialPlan,
};
use gaitcue_sim::protocol::simulate_trial_observed;
use gaitcue_sim::{CohortDistribution, Demographics, ParticipantTraits, SimulatedParticipant};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// What to simulate.
#[derive(Debug, Clone)]
pub struct InSilicoConfig {
    pub participants: usize,
    pub seed: u64,
    pub protocol: Protocol,
    pub cohort: CohortDistribution,
    /// Keep every raw sample (21 M for 25 participants; off by default).
    pub store_samples: bool,
    /// Worker threads (0: all cores).
    pub threads: usize,
}

impl InSilicoConfig {
    /// The paper's protocol for `participants` drawn from the healthy-young cohort.
    pub fn paper(participants: usize, seed: u64) -> Self {
        InSilicoConfig {
            participants,
            seed,
            protocol: Protocol::default(),
            cohort: CohortDistribution::healthy_young(),
            store_samples: false,
            threads: 0,
        }
    }
}

/// One trial of a simulated participant.
#[derive(Debug, Clone)]
pub struct SimulatedTrial {
    pub record: TrialRecord,
    pub config: ControllerConfig,
    /// The core's log (full window reports and trains).
    pub log: TrialLog,
    /// Raw samples, if asked for.
    pub samples: Vec<Sample>,
    /// Every stride the estimator counted.
    pub strides: Vec<StrideEvent>,
    /// Sample faults with the index of their sample in the trial.
    pub faults: Vec<(u64, SampleFault)>,
    /// Sensor time at which the rest before this trial started (s); equals `t0_s` for the control walk.
    pub rest_from_s: f64,
}

/// One simulated participant's whole protocol.
#[derive(Debug, Clone)]
pub struct SimulatedRun {
    pub index: usize,
    /// `sim-001`, …
    pub id: String,
    /// The participant's seed (derived from the study seed and index).
    pub seed: u64,
    pub traits: ParticipantTraits,
    pub demographics: Demographics,
    pub baseline_hz: f64,
    pub order: [Condition; 6],
    /// Control first, then the six conditions in `order`.
    pub trials: Vec<SimulatedTrial>,
}

/// SplitMix64: a well-mixed 64-bit hash for deriving seeds.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Seed of participant `index` in a study seeded `seed`.
pub fn participant_seed(seed: u64, index: usize) -> u64 {
    splitmix64(splitmix64(seed) ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03))
}

/// Identifier of simulated participant `index` (0-based).
pub fn participant_id(index: usize) -> String {
    format!("sim-{:03}", index + 1)
}

fn record_of(
    participant: &str,
    position: u32,
    kind: TrialKind,
    cfg: &ControllerConfig,
    plan: TrialPlan,
    log: &TrialLog,
) -> TrialRecord {
    TrialRecord {
        participant: participant.to_string(),
        position,
        kind,
        target_hz: cfg.target_hz,
        baseline_hz: cfg.baseline_hz,
        band_fraction: cfg.band_fraction,
        plan,
        t0_s: log.t0_s,
        windows: log.windows.iter().map(WindowRecord::from).collect(),
        trains: log.trains.clone(),
        tlx: None,
    }
}

/// What one trial run gives besides the core's log.
#[derive(Default)]
struct Extra {
    samples: Vec<Sample>,
    strides: Vec<StrideEvent>,
    faults: Vec<(u64, SampleFault)>,
}

fn run_one(
    person: &RefCell<SimulatedParticipant>,
    cfg: ControllerConfig,
    plan: TrialPlan,
    store_samples: bool,
) -> Result<(TrialLog, Extra), String> {
    let mut x = Extra::default();
    if store_samples {
        x.samples.reserve((plan.duration_s * 285.0) as usize + 16);
    }
    let mut seq = 0u64;
    let trial = simulate_trial_observed(person, cfg, plan, |s, step| {
        if store_samples {
            x.samples.push(*s);
        }
        if let Some(st) = step.stride {
            x.strides.push(st);
        }
        if let Some(f) = step.fault {
            x.faults.push((seq, f));
        }
        seq += 1;
    })
    .map_err(|e| e.to_string())?;
    Ok((trial.log, x))
}

/// Simulate participant `index` of the study. `on_trial` is told after each trial (for progress).
pub fn simulate_participant(
    cfg: &InSilicoConfig,
    index: usize,
    on_trial: &dyn Fn(),
) -> Result<SimulatedRun, String> {
    let pseed = participant_seed(cfg.seed, index);
    let id = participant_id(index);
    let mut rng = ChaCha8Rng::seed_from_u64(pseed);
    let traits = cfg.cohort.draw(&mut rng);
    let demographics = cfg.cohort.draw_demographics(&mut rng);
    let person = SimulatedParticipant::new(traits, splitmix64(pseed ^ 1))
        .map_err(|e| format!("{id}: {e}"))?;
    let person = RefCell::new(person);
    let order = condition_order(splitmix64(pseed ^ 2));
    let p = &cfg.protocol;

    // Control walk: no cues. The controller needs a target and baseline; with cueing off they only set
    // bounds that are never used.
    let guess = cfg.cohort.typical().preferred_stride_hz;
    let control_cfg = ControllerConfig::paper(StrategyKind::Fixed, guess, guess);
    let control_plan = TrialPlan::silent(p.control_s);
    let t_rest0 = person.borrow().time_s();
    let (log, x) = run_one(&person, control_cfg, control_plan, cfg.store_samples)?;
    let baseline = baseline_hz(&log.windows, log.t0_s, p.baseline_settle_s)
        .ok_or_else(|| format!("{id}: the control walk gave no good window"))?;
    let mut control = record_of(&id, 0, TrialKind::Control, &control_cfg, control_plan, &log);
    control.target_hz = baseline;
    control.baseline_hz = baseline;
    let mut trials = vec![SimulatedTrial {
        record: control,
        config: ControllerConfig {
            target_hz: baseline,
            baseline_hz: baseline,
            ..control_cfg
        },
        log,
        samples: x.samples,
        strides: x.strides,
        faults: x.faults,
        rest_from_s: t_rest0,
    }];
    on_trial();

    for (i, cond) in order.iter().enumerate() {
        let position = i as u32 + 1;
        let rest_from_s = person.borrow().time_s();
        person
            .borrow_mut()
            .rest(p.rest_s)
            .map_err(|e| format!("{id}: {e}"))?;
        let strategy = Strategy::parse(cond.strategy)
            .ok_or_else(|| format!("unknown strategy {}", cond.strategy))?;
        let kind =
            StrategyKind::from_name(cond.strategy, splitmix64(pseed ^ (16 + position as u64)))
                .map_err(|e| e.to_string())?;
        let target = baseline * cond.direction.target_factor();
        let tcfg = ControllerConfig::paper(kind, target, baseline);
        let (log, x) = run_one(&person, tcfg, p.trial, cfg.store_samples)?;
        let record = record_of(
            &id,
            position,
            TrialKind::Cued {
                strategy,
                direction: cond.direction,
            },
            &tcfg,
            p.trial,
            &log,
        );
        trials.push(SimulatedTrial {
            record,
            config: tcfg,
            log,
            samples: x.samples,
            strides: x.strides,
            faults: x.faults,
            rest_from_s,
        });
        on_trial();
    }
    Ok(SimulatedRun {
        index,
        id,
        seed: pseed,
        traits,
        demographics,
        baseline_hz: baseline,
        order,
        trials,
    })
}

/// Simulate the whole study on `cfg.threads` threads. `on_trial` is called (from any thread) after each
/// trial; `on_participant` is called on the calling thread with each participant **in index order** as
/// soon as it and all before it are done (so a database gets the same insert order every time). Stops
/// at the first error (from a participant or from `on_participant`).
pub fn simulate_study<E: From<String>>(
    cfg: &InSilicoConfig,
    on_trial: &(dyn Fn() + Sync),
    mut on_participant: impl FnMut(SimulatedRun) -> Result<(), E>,
) -> Result<(), E> {
    let n = cfg.participants;
    let threads = if cfg.threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        cfg.threads
    }
    .clamp(1, n.max(1));
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<(usize, Result<SimulatedRun, String>)>();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            let tx = tx.clone();
            let (next, stop) = (&next, &stop);
            scope.spawn(move || loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n {
                    break;
                }
                let r = simulate_participant(cfg, i, on_trial);
                if tx.send((i, r)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        let mut pending: Vec<Option<SimulatedRun>> = (0..n).map(|_| None).collect();
        let mut done = 0usize;
        let mut result = Ok(());
        for (i, r) in rx.iter() {
            match r {
                Ok(run) => pending[i] = Some(run),
                Err(e) => {
                    stop.store(true, Ordering::Relaxed);
                    result = Err(E::from(e));
                    break;
                }
            }
            while done < n {
                let Some(run) = pending[done].take() else {
                    break;
                };
                done += 1;
                if let Err(e) = on_participant(run) {
                    stop.store(true, Ordering::Relaxed);
                    result = Err(e);
                    break;
                }
            }
            if result.is_err() {
                break;
            }
        }
        // Drain so workers blocked on nothing finish; the scope joins them.
        stop.store(true, Ordering::Relaxed);
        result
    })
}

/// Simulate the whole study and keep every participant in memory.
pub fn simulate_all(cfg: &InSilicoConfig) -> Result<Vec<SimulatedRun>, String> {
    let mut out = Vec::with_capacity(cfg.participants);
    simulate_study(cfg, &|| {}, |r| {
        out.push(r);
        Ok::<(), String>(())
    })?;
    Ok(out)
}

/// A protocol shortened for tests and demos: control and trials of `trial_s` seconds, cues in the first
/// `trial_s · 6/7`, rest and settling scaled down alike.
pub fn short_protocol(trial_s: f64) -> Protocol {
    let full = Protocol::default();
    let f = trial_s / full.trial.duration_s;
    Protocol {
        control_s: full.control_s * f,
        trial: TrialPlan {
            duration_s: trial_s,
            cue_until_s: full.trial.cue_until_s * f,
        },
        baseline_settle_s: (full.baseline_settle_s * f).max(10.0).min(trial_s * 0.5),
        rest_s: full.rest_s * f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn participant_seeds_differ_and_repeat() {
        assert_eq!(participant_seed(1, 3), participant_seed(1, 3));
        assert_ne!(participant_seed(1, 3), participant_seed(1, 4));
        assert_ne!(participant_seed(1, 3), participant_seed(2, 3));
        assert_eq!(participant_id(0), "sim-001");
    }

    #[test]
    fn a_short_study_is_the_same_whatever_the_threads() {
        let mut cfg = InSilicoConfig::paper(2, 7);
        cfg.protocol = short_protocol(60.0);
        cfg.threads = 1;
        let a = simulate_all(&cfg).unwrap();
        cfg.threads = 2;
        let b = simulate_all(&cfg).unwrap();
        assert_eq!(a.len(), 2);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.id, y.id);
            assert_eq!(x.trials.len(), 7);
            for (tx, ty) in x.trials.iter().zip(&y.trials) {
                // Debug text, as NaN fields (no prediction yet) are never `==`.
                assert!(format!("{:?}", tx.record) == format!("{:?}", ty.record));
            }
        }
        let t = &a[0].trials[1].record;
        assert!(t.windows.len() > 5, "{}", t.windows.len());
        assert!(a[0].trials[0].record.trains.is_empty());
    }
}
