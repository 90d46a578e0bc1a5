//! `gaitcue simulate`: one simulated participant through a control walk and one cued trial.

use anyhow::{Context, Result};
use clap::Args;
use gaitcue_core::beat_fates;
use gaitcue_core::beats::cue_on_time_s;
use gaitcue_core::protocol::{baseline_hz, Direction, Protocol};
use gaitcue_core::{
    CadenceMode, ControllerConfig, CueDecision, EstimatorConfig, StrategyKind, TrialPlan,
};
use gaitcue_io::audio::BeatRecord;
use gaitcue_io::db::{SessionEnd, SessionKind, SessionMeta, StudyDb, WriterOptions};
use gaitcue_sim::protocol::{simulate_trial, simulate_trial_observed, SimulatedTrial};
use gaitcue_sim::{CohortDistribution, SimulatedParticipant};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct SimulateArgs {
    /// Cue strategy of the trial.
    #[arg(long, default_value = "adaptive", value_parser = ["fixed", "proportional", "adaptive", "adaptive-plus"])]
    pub strategy: String,
    /// Target: baseline ×1.2 (`up`) or ×0.8 (`down`).
    #[arg(long, default_value = "up")]
    pub direction: Direction,
    /// Seed of the participant, their noise and the strategy's random starts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "gaitcue-out")]
    pub out: PathBuf,
    /// Window cadence: `instant` (the paper) or `window-mean`.
    #[arg(long, default_value = "instant")]
    pub cadence: CadenceMode,
    /// Length of the control walk (s).
    #[arg(long, default_value_t = 420.0)]
    pub control_s: f64,
    /// Length of the trial (s).
    #[arg(long, default_value_t = 420.0)]
    pub trial_s: f64,
    /// Cues are allowed in the first this many seconds of the trial.
    #[arg(long, default_value_t = 360.0)]
    pub cue_s: f64,
    /// Also store both sessions (windows, decisions, strides, trains, beats, faults, configuration) in
    /// this study database, as live sessions are. Raw samples are not stored: they follow from the seed.
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Participant id in the database (default `sim-seed-N`).
    #[arg(long)]
    pub participant: Option<String>,
}

/// Seeds derived from the run's seed, one per random element.
struct Seeds {
    traits: u64,
    person: u64,
    strategy: u64,
}

impl Seeds {
    fn from(seed: u64) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        Seeds {
            traits: r.next_u64(),
            person: r.next_u64(),
            strategy: r.next_u64(),
        }
    }
}

pub fn run(args: SimulateArgs) -> Result<()> {
    let seeds = Seeds::from(args.seed);
    let cohort = CohortDistribution::default();
    let traits = cohort.draw(&mut ChaCha8Rng::seed_from_u64(seeds.traits));
    let person = RefCell::new(SimulatedParticipant::new(traits, seeds.person)?);
    let protocol = Protocol {
        control_s: args.control_s,
        trial: TrialPlan {
            duration_s: args.trial_s,
            cue_until_s: args.cue_s,
        },
        ..Protocol::default()
    };
    let estimator = EstimatorConfig {
        cadence: args.cadence,
        ..Default::default()
    };
    let strategy = StrategyKind::from_name(&args.strategy, seeds.strategy)?;
    let template = ControllerConfig {
        estimator,
        ..ControllerConfig::paper(strategy, 1.0, 1.0)
    };
    eprintln!(
        "gaitcue simulate: control walk {:.0} s (participant seed {})…",
        args.control_s, args.seed
    );
    let db = match &args.db {
        Some(p) => Some(StudyDb::open(p).with_context(|| format!("opening {}", p.display()))?),
        None => None,
    };
    let participant = args
        .participant
        .clone()
        .unwrap_or_else(|| format!("sim-seed-{}", args.seed));
    let session_meta = |kind: SessionKind, cfg: &ControllerConfig, plan: TrialPlan| SessionMeta {
        participant_id: Some(participant.clone()),
        condition: (kind == SessionKind::Trial)
            .then(|| format!("{}-{}", args.strategy, args.direction.as_str())),
        strategy: (kind == SessionKind::Trial).then(|| args.strategy.clone()),
        direction: (kind == SessionKind::Trial).then(|| args.direction.as_str().to_string()),
        target_hz: (kind == SessionKind::Trial).then_some(cfg.target_hz),
        baseline_hz: (kind == SessionKind::Trial).then_some(cfg.baseline_hz),
        seed: Some(args.seed),
        input: Some(format!("sim:{}", args.seed)),
        audio: Some("none".into()),
        ..SessionMeta::new(
            kind,
            serde_json::json!({ "command": "simulate", "controller": cfg, "plan": plan, "participant": traits }),
        )
    };
    let control_plan = TrialPlan::silent(protocol.control_s);
    let control = stored_trial(
        &person,
        template,
        control_plan,
        db.as_ref().map(|d| {
            (
                d,
                session_meta(SessionKind::Control, &template, control_plan),
            )
        }),
    )?;
    let baseline = baseline_hz(
        &control.log.windows,
        control.log.t0_s,
        protocol.baseline_settle_s,
    )
    .context("the control walk gave no settled window, so there is no baseline")?;
    person.borrow_mut().rest(protocol.rest_s)?;
    let target = baseline * args.direction.target_factor();
    let cfg = ControllerConfig {
        target_hz: target,
        baseline_hz: baseline,
        ..template
    };
    eprintln!(
        "gaitcue simulate: baseline {baseline:.4} Hz ({:.1} steps/min), target {target:.4} Hz; {} trial {:.0} s…",
        gaitcue_core::steps_per_min(baseline),
        args.strategy,
        args.trial_s
    );
    let trial = stored_trial(
        &person,
        cfg,
        protocol.trial,
        db.as_ref()
            .map(|d| (d, session_meta(SessionKind::Trial, &cfg, protocol.trial))),
    )?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    write_windows(&args.out.join("windows.csv"), &trial)?;
    write_beats(&args.out.join("beats.csv"), &trial)?;
    let summary = summarise(&args, &trial, baseline, &traits);
    let path = args.out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    if let Some(d) = &db {
        eprintln!(
            "gaitcue simulate: stored participant {participant} in {} (export with `gaitcue export --db {} --session N`)",
            d.path().display(),
            d.path().display()
        );
    }
    eprintln!(
        "gaitcue simulate: {} windows, {} cues, target MAE {:.4} Hz, {:.1} % cue-on; wrote {}",
        trial.log.windows.len(),
        summary["n_cues"],
        summary["target_mae_hz"].as_f64().unwrap_or(f64::NAN),
        summary["percent_on"].as_f64().unwrap_or(f64::NAN),
        args.out.display()
    );
    Ok(())
}

/// Simulate one trial; with a database, store it as a session through the live session writer.
fn stored_trial(
    person: &RefCell<SimulatedParticipant>,
    cfg: ControllerConfig,
    plan: TrialPlan,
    db: Option<(&StudyDb, SessionMeta)>,
) -> Result<SimulatedTrial> {
    let Some((db, meta)) = db else {
        return Ok(simulate_trial(person, cfg, plan)?);
    };
    let session = db.start_session(&meta)?;
    let writer = db.writer(session, WriterOptions::default())?;
    let log = writer.log();
    let trial = simulate_trial_observed(person, cfg, plan, |_, step| log.record_events(step))?;
    let end_t = trial.log.t0_s + plan.duration_s;
    for f in beat_fates(&trial.log.trains, end_t) {
        log.record_beat(&BeatRecord::from_fate(&f));
    }
    drop(log);
    let stats = writer.finish(SessionEnd {
        reason: "duration".into(),
        t0_s: Some(trial.log.t0_s),
        end_t_s: Some(end_t),
        summary: serde_json::json!({
            "samples_simulated": trial.log.samples,
            "samples_stored": false,
            "strides": trial.log.strides,
            "windows": trial.log.windows.len(),
            "trains": trial.log.trains.len(),
        }),
    })?;
    anyhow::ensure!(
        stats.dropped == 0,
        "the database writer dropped {} records of session {session}",
        stats.dropped
    );
    Ok(trial)
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6}")
    } else {
        String::new()
    }
}

fn write_windows(path: &Path, trial: &SimulatedTrial) -> Result<()> {
    let t0 = trial.log.t0_s;
    let mut s = String::from(
        "window,t_s,stride_hz,target_hz,cue_hz,cued,gp_n,gp_beta,gp_sigma_f,gp_length_scale,gp_sigma_n,\
gp_log_likelihood,gp_pred_hz,gp_pred_sd,quality,in_band,phase,optimiser_start_hz,optimiser_iterations,\
instant_hz,mean_hz,true_stride_hz\n",
    );
    for (w, truth) in trial.log.windows.iter().zip(&trial.true_stride_hz) {
        let (phase, start, iters) = match w.decision {
            CueDecision::Cue {
                phase,
                start_hz,
                optimiser_iterations,
                ..
            } => (
                phase.map(|p| p.as_str()).unwrap_or(""),
                start_hz.map(num).unwrap_or_default(),
                if phase.is_some() {
                    optimiser_iterations.to_string()
                } else {
                    String::new()
                },
            ),
            CueDecision::NoCue { .. } => ("", String::new(), String::new()),
        };
        let gp = match &w.model {
            Some(m) => format!(
                "{},{},{},{},{},{},{},{}",
                m.n,
                num(m.beta),
                num(m.sigma_f),
                num(m.length_scale),
                num(m.sigma_n),
                num(m.log_likelihood),
                num(m.pred_hz),
                num(m.pred_sd)
            ),
            None => ",,,,,,,".to_string(),
        };
        let _ = writeln!(
            s,
            "{},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            w.window.index,
            w.window.t_s - t0,
            num(w.window.stride_hz),
            num(w.target_hz),
            num(w.decision.cue_hz()),
            u8::from(w.decision.is_cue()),
            gp,
            w.window.quality.as_str(),
            u8::from(w.in_band),
            phase,
            start,
            iters,
            num(w.window.instant_hz),
            num(w.window.mean_hz),
            num(*truth)
        );
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

fn write_beats(path: &Path, trial: &SimulatedTrial) -> Result<()> {
    let mut s = String::from("t_s,cue_hz,train,beat\n");
    let end = trial.log.t0_s + trial.plan.duration_s;
    for f in beat_fates(&trial.log.trains, end).filter(|f| f.sounded) {
        let _ = writeln!(
            s,
            "{:.6},{},{},{}",
            f.t_s - trial.log.t0_s,
            num(f.cue_hz),
            f.train,
            f.beat
        );
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

fn mean_abs_error(trial: &SimulatedTrial, from_s: f64, to_s: f64) -> (f64, usize) {
    let t0 = trial.log.t0_s;
    let errs: Vec<f64> = trial
        .log
        .windows
        .iter()
        .filter(|w| w.window.is_good())
        .filter(|w| {
            let t = w.window.t_s - t0;
            t >= from_s && t < to_s
        })
        .map(|w| (w.window.stride_hz - w.target_hz).abs())
        .collect();
    if errs.is_empty() {
        (f64::NAN, 0)
    } else {
        (errs.iter().sum::<f64>() / errs.len() as f64, errs.len())
    }
}

fn summarise(
    args: &SimulateArgs,
    trial: &SimulatedTrial,
    baseline: f64,
    traits: &gaitcue_sim::ParticipantTraits,
) -> serde_json::Value {
    let cue_s = trial.plan.cue_until_s;
    let (mae, n) = mean_abs_error(trial, 0.0, cue_s);
    let (mae_exp, n_exp) = mean_abs_error(trial, 0.0, 70.0_f64.min(cue_s));
    let (mae_cvg, n_cvg) = mean_abs_error(trial, 70.0, cue_s);
    let cue_end = trial.log.t0_s + cue_s;
    let on_s = cue_on_time_s(&trial.log.trains, cue_end);
    let n_cues = trial
        .log
        .windows
        .iter()
        .filter(|w| w.decision.is_cue())
        .count();
    let (band_lo, band_hi) = trial.config.band_hz();
    serde_json::json!({
        "baseline_hz": baseline,
        "baseline_steps_per_min": gaitcue_core::steps_per_min(baseline),
        "target_hz": trial.config.target_hz,
        "target_steps_per_min": gaitcue_core::steps_per_min(trial.config.target_hz),
        "band_hz": [band_lo, band_hi],
        "safety_bounds_hz": [trial.config.min_cue_hz(), trial.config.max_cue_hz()],
        "target_mae_hz": mae,
        "target_mae_exploration_hz": mae_exp,
        "target_mae_converged_hz": mae_cvg,
        "windows_in_mae": { "all": n, "exploration": n_exp, "converged": n_cvg },
        "percent_on": 100.0 * on_s / cue_s,
        "cue_on_s": on_s,
        "n_cues": n_cues,
        "n_windows": trial.log.windows.len(),
        "n_strides": trial.log.strides,
        "n_samples": trial.log.samples,
        "n_faults": trial.log.faults,
        "strategy": args.strategy,
        "direction": args.direction.as_str(),
        "seed": args.seed,
        "version": gaitcue_core::VERSION,
        "units": { "frequencies": "stride Hz (steps/min = 120 x Hz)", "percent_on": "% of the cue period", "t_s": "s from trial start" },
        "plan": trial.plan,
        "config": trial.config,
        "participant": traits,
    })
}
