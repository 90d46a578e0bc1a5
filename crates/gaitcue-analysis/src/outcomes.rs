//! Per-trial outcomes (SPEC §7), computed from [`TrialRecord`]s.
//!
//! Every cued trial gives one row for its whole cue period (phase `all`); an adaptive trial also gives
//! one row for its exploration phase (`exp`, the first [`EXPLORATION_S`] s, as the paper) and one for
//! the rest of the cue period (`cvg`). Definitions, all over *good* windows (trusted by the estimator)
//! whose closing time lies in the phase:
//!
//! (A protocol shortened for tests scales the 70 s with its cue period: [`exploration_s`].)
//!
//! - **target MAE** (Hz): mean |f_k − f_target| of the window cadences.
//! - **intermediate MAE** (Hz): the same over the *silent* windows only: windows during none of which a
//!   beat train was playing (SPEC §5's cue-on spans), within the first 6 min.
//! - **percent-on** (fraction 0–1): cue-on time within the phase / the phase's length (360 s for `all`).
//!   The paper's estimates (e.g. +0.25 on the square-root scale) only make sense for a fraction, so we keep
//!   a fraction, as the paper's analysis did.
//! - **|cue − cadence|** (Hz): mean over the phase's cues of |c_k − f_k| (the per-cue values are also kept
//!   for the figure).
//! - **model error / variance**: mean |one-step GP prediction − f_k| (Hz) and mean predictive variance
//!   (Hz²) over the phase's windows that had a prediction (adaptive trials).
//! - **decay rate** (1/s, trial-level, `all` rows only): f(t) = f_∞ + (f_0 − f_∞)·e^(−k t) fitted by
//!   least squares to the good windows after the end of the trial's last cue-on span (t from there), with
//!   R² and RMSE of the fit. k is searched on [`DECAY_K_MIN`, `DECAY_K_MAX`]; a cadence that does not
//!   settle within the silent tail pins k at the lower bound (reported, not dropped).
//! - **TLX** (trial-level, `all` rows only): the sum of the six raw subscales (0–600), as the paper.

use crate::record::{cue_on_intervals, overlap_s, Strategy, TrialKind, TrialRecord};
use gaitcue_core::protocol::Direction;
use serde::Serialize;

/// Length of the adaptive strategy's exploration phase from the start of the trial (s), as the paper.
pub const EXPLORATION_S: f64 = 70.0;

/// The paper's cue period (s), against which a shortened protocol scales the exploration phase.
pub const PAPER_CUE_PERIOD_S: f64 = 360.0;

/// Exploration phase of a trial with this plan: the paper's 70 s, scaled down in proportion for a
/// protocol whose cue period is shorter than the paper's 360 s (tests and demos).
pub fn exploration_s(plan: &gaitcue_core::TrialPlan) -> f64 {
    EXPLORATION_S * (plan.cue_until_s / PAPER_CUE_PERIOD_S).min(1.0)
}

/// Bounds of the decay-rate search (1/s).
pub const DECAY_K_MIN: f64 = 1e-3;
pub const DECAY_K_MAX: f64 = 5.0;

/// Fewest windows after the last cue for a decay fit.
pub const DECAY_MIN_WINDOWS: usize = 4;

/// The part of a trial a row covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The whole cue period.
    All,
    /// Adaptive exploration: the first 70 s.
    Exp,
    /// Adaptive converged: 70 s to the end of the cue period.
    Cvg,
}

impl Phase {
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::All => "all",
            Phase::Exp => "exp",
            Phase::Cvg => "cvg",
        }
    }
}

/// The analysis' method levels: the strategies, with the adaptive split by phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Method {
    Fixed,
    Proportional,
    /// The adaptive trial as a whole (for the trial-level outcomes: decay rate, TLX).
    Adaptive,
    AdaptiveExp,
    AdaptiveCvg,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Fixed => "fixed",
            Method::Proportional => "proportional",
            Method::Adaptive => "adaptive",
            Method::AdaptiveExp => "adaptive-exp",
            Method::AdaptiveCvg => "adaptive-cvg",
        }
    }

    /// Method of a strategy's row in `phase`.
    pub fn of(strategy: Strategy, phase: Phase) -> Method {
        match (strategy, phase) {
            (Strategy::Fixed, _) => Method::Fixed,
            (Strategy::Proportional, _) => Method::Proportional,
            (Strategy::Adaptive, Phase::All) => Method::Adaptive,
            (Strategy::Adaptive, Phase::Exp) => Method::AdaptiveExp,
            (Strategy::Adaptive, Phase::Cvg) => Method::AdaptiveCvg,
        }
    }
}

/// An exponential fit of the cadence after the last cue.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DecayFit {
    /// Rate k (1/s).
    pub k_per_s: f64,
    /// Fitted cadence at the last cue's end (Hz).
    pub f0_hz: f64,
    /// Fitted steady state (Hz).
    pub f_inf_hz: f64,
    pub r_squared: f64,
    pub rmse_hz: f64,
    /// Windows fitted.
    pub n: usize,
    /// Start of the fit: end of the last cue-on span (sensor time, s).
    pub from_t_s: f64,
    /// k ended on a search bound.
    pub at_bound: bool,
}

impl DecayFit {
    /// The fitted cadence `t` seconds after [`Self::from_t_s`].
    pub fn eval(&self, t: f64) -> f64 {
        self.f_inf_hz + (self.f0_hz - self.f_inf_hz) * (-self.k_per_s * t).exp()
    }
}

/// One row of `outcomes.csv`: one participant × condition × phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutcomeRow {
    pub participant: String,
    pub condition: String,
    pub strategy: Strategy,
    pub direction: Direction,
    pub phase: Phase,
    pub method: Method,
    /// Position of the trial in the participant's protocol (1–6).
    pub position: u32,
    /// Phase bounds in trial time (s).
    pub from_s: f64,
    pub to_s: f64,
    pub baseline_hz: f64,
    pub target_hz: f64,
    /// Good windows in the phase.
    pub n_windows: usize,
    pub target_mae_hz: Option<f64>,
    pub n_silent_windows: usize,
    pub intermediate_mae_hz: Option<f64>,
    pub cue_on_s: f64,
    pub percent_on: f64,
    pub n_cues: usize,
    pub cue_minus_cadence_hz: Option<f64>,
    pub model_error_hz: Option<f64>,
    pub model_var_hz2: Option<f64>,
    pub decay: Option<DecayFit>,
    pub tlx_sum: Option<f64>,
    pub tlx: Option<crate::record::Tlx>,
}

/// The outcomes analysed by mixed models, with how each is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Outcome {
    TargetMae,
    IntermediateMae,
    DecayRate,
    PercentOn,
    Tlx,
}

impl Outcome {
    pub const ALL: [Outcome; 5] = [
        Outcome::TargetMae,
        Outcome::IntermediateMae,
        Outcome::DecayRate,
        Outcome::PercentOn,
        Outcome::Tlx,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::TargetMae => "target_mae",
            Outcome::IntermediateMae => "intermediate_mae",
            Outcome::DecayRate => "decay_rate",
            Outcome::PercentOn => "percent_on",
            Outcome::Tlx => "tlx",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Outcome::TargetMae => "Target MAE (Hz)",
            Outcome::IntermediateMae => "Intermediate MAE (Hz)",
            Outcome::DecayRate => "Decay rate (1/s)",
            Outcome::PercentOn => "Percent on (fraction of time)",
            Outcome::Tlx => "Raw TLX (sum of 6 subscales)",
        }
    }

    /// Whether the model is fitted to the square root (all but TLX, as the paper).
    pub fn sqrt_transformed(self) -> bool {
        !matches!(self, Outcome::Tlx)
    }

    /// Trial-level outcomes have one value per trial (three methods); the others are split by the
    /// adaptive phase (four methods).
    pub fn trial_level(self) -> bool {
        matches!(self, Outcome::DecayRate | Outcome::Tlx)
    }

    /// Method levels, reference first.
    pub fn methods(self) -> &'static [Method] {
        if self.trial_level() {
            &[Method::Fixed, Method::Proportional, Method::Adaptive]
        } else {
            &[
                Method::Fixed,
                Method::Proportional,
                Method::AdaptiveExp,
                Method::AdaptiveCvg,
            ]
        }
    }

    /// This outcome's value in `row`, if the row carries it.
    pub fn value(self, row: &OutcomeRow) -> Option<f64> {
        let phase_ok = if self.trial_level() {
            row.phase == Phase::All
        } else {
            row.phase != Phase::All || row.strategy != Strategy::Adaptive
        };
        if !phase_ok {
            return None;
        }
        match self {
            Outcome::TargetMae => row.target_mae_hz,
            Outcome::IntermediateMae => row.intermediate_mae_hz,
            Outcome::DecayRate => row.decay.map(|d| d.k_per_s),
            Outcome::PercentOn => Some(row.percent_on),
            Outcome::Tlx => row.tlx_sum,
        }
    }
}

fn mean(v: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x;
        n += 1;
    }
    (n > 0).then(|| s / n as f64)
}

/// Outcome rows of one trial (none for the control walk).
pub fn trial_outcomes(trial: &TrialRecord) -> Vec<OutcomeRow> {
    let TrialKind::Cued {
        strategy,
        direction,
    } = trial.kind
    else {
        return Vec::new();
    };
    let cue_until = trial.plan.cue_until_s;
    let exp_s = exploration_s(&trial.plan).min(cue_until);
    let phases: Vec<(Phase, f64, f64)> = if strategy == Strategy::Adaptive {
        vec![
            (Phase::All, 0.0, cue_until),
            (Phase::Exp, 0.0, exp_s),
            (Phase::Cvg, exp_s, cue_until),
        ]
    } else {
        vec![(Phase::All, 0.0, cue_until)]
    };
    let on = cue_on_intervals(&trial.trains, trial.cue_end_s());
    let decay = decay_after_last_cue(trial);
    phases
        .into_iter()
        .map(|(phase, from, to)| {
            let (a, b) = (trial.t0_s + from, trial.t0_s + to);
            let wins: Vec<_> = trial
                .windows
                .iter()
                .filter(|w| w.good && w.t_s >= a && w.t_s < b)
                .collect();
            let silent: Vec<_> = wins
                .iter()
                .filter(|w| overlap_s(&on, w.t_s - w.duration_s, w.t_s) <= 0.0)
                .collect();
            let cues: Vec<f64> = wins
                .iter()
                .filter_map(|w| w.cue_hz.map(|c| (c - w.stride_hz).abs()))
                .collect();
            let model: Vec<(f64, f64)> = wins
                .iter()
                .filter_map(|w| w.model)
                .filter(|m| m.pred_hz.is_finite() && m.pred_sd.is_finite())
                .map(|m| (m.pred_hz, m.pred_sd))
                .collect();
            let model_err = wins
                .iter()
                .filter_map(|w| w.model.map(|m| (m.pred_hz - w.stride_hz).abs()))
                .filter(|e| e.is_finite());
            let cue_on_s = overlap_s(&on, a, b);
            let span = to - from;
            let trial_level = phase == Phase::All;
            OutcomeRow {
                participant: trial.participant.clone(),
                condition: trial.kind.name(),
                strategy,
                direction,
                phase,
                method: Method::of(strategy, phase),
                position: trial.position,
                from_s: from,
                to_s: to,
                baseline_hz: trial.baseline_hz,
                target_hz: trial.target_hz,
                n_windows: wins.len(),
                target_mae_hz: mean(wins.iter().map(|w| (w.stride_hz - trial.target_hz).abs())),
                n_silent_windows: silent.len(),
                intermediate_mae_hz: mean(
                    silent.iter().map(|w| (w.stride_hz - trial.target_hz).abs()),
                ),
                cue_on_s,
                percent_on: if span > 0.0 { cue_on_s / span } else { 0.0 },
                n_cues: cues.len(),
                cue_minus_cadence_hz: mean(cues.iter().copied()),
                model_error_hz: mean(model_err),
                model_var_hz2: mean(model.iter().map(|(_, sd)| sd * sd)),
                decay: if trial_level { decay } else { None },
                tlx_sum: if trial_level {
                    trial.tlx.map(|t| t.sum())
                } else {
                    None
                },
                tlx: if trial_level { trial.tlx } else { None },
            }
        })
        .collect()
}

/// Outcome rows of every trial, in the order given.
pub fn outcomes(trials: &[TrialRecord]) -> Vec<OutcomeRow> {
    trials.iter().flat_map(trial_outcomes).collect()
}

/// Per-cue |cue − cadence| values (Hz) of a trial with the method each belongs to.
pub fn cue_minus_cadence(trial: &TrialRecord) -> Vec<(Method, f64)> {
    let Some(strategy) = trial.kind.strategy() else {
        return Vec::new();
    };
    trial
        .windows
        .iter()
        .filter(|w| w.good && w.t_s < trial.cue_end_s())
        .filter_map(|w| {
            let c = w.cue_hz?;
            let phase = if strategy != Strategy::Adaptive {
                Phase::All
            } else if w.t_s - trial.t0_s < exploration_s(&trial.plan) {
                Phase::Exp
            } else {
                Phase::Cvg
            };
            Some((Method::of(strategy, phase), (c - w.stride_hz).abs()))
        })
        .collect()
}

/// The exponential decay of the cadence after a trial's last cue, fitted to its good windows.
pub fn decay_after_last_cue(trial: &TrialRecord) -> Option<DecayFit> {
    let on = cue_on_intervals(&trial.trains, trial.cue_end_s());
    let from = on.last()?.1;
    let pts: Vec<(f64, f64)> = trial
        .windows
        .iter()
        .filter(|w| w.good && w.t_s > from && w.t_s <= trial.end_s())
        .map(|w| (w.t_s - from, w.stride_hz))
        .collect();
    fit_exponential_decay(&pts).map(|mut d| {
        d.from_t_s = from;
        d
    })
}

/// Least-squares fit of f(t) = f_∞ + (f_0 − f_∞)·e^(−k t) to `(t, f)` points, k in
/// [[`DECAY_K_MIN`], [`DECAY_K_MAX`]]. For a given k the model is linear in (f_∞, f_0 − f_∞), so k is
/// found by a log-spaced scan of the profile sum of squares refined by golden-section search.
/// `None` with fewer than [`DECAY_MIN_WINDOWS`] points or no spread in t.
pub fn fit_exponential_decay(pts: &[(f64, f64)]) -> Option<DecayFit> {
    let n = pts.len();
    if n < DECAY_MIN_WINDOWS {
        return None;
    }
    let t_min = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let t_max = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    if t_max - t_min <= 1e-9
        || t_max.is_nan()
        || pts.iter().any(|p| !p.0.is_finite() || !p.1.is_finite())
    {
        return None;
    }
    // Linear least squares of f on (1, e^{−kt}) for one k: (a, b, sse).
    let solve = |k: f64| -> (f64, f64, f64) {
        let (mut s1, mut sx, mut sxx, mut sy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(t, f) in pts {
            let x = (-k * t).exp();
            s1 += 1.0;
            sx += x;
            sxx += x * x;
            sy += f;
            sxy += x * f;
        }
        let det = s1 * sxx - sx * sx;
        let (a, b) = if det.abs() < 1e-14 * (s1 * sxx).max(1e-300) {
            (sy / s1, 0.0)
        } else {
            ((sxx * sy - sx * sxy) / det, (s1 * sxy - sx * sy) / det)
        };
        let sse = pts
            .iter()
            .map(|&(t, f)| {
                let r = f - (a + b * (-k * t).exp());
                r * r
            })
            .sum();
        (a, b, sse)
    };
    let (lmin, lmax) = (DECAY_K_MIN.ln(), DECAY_K_MAX.ln());
    let grid = 80;
    let mut best = (0usize, f64::INFINITY);
    for i in 0..=grid {
        let lk = lmin + (lmax - lmin) * i as f64 / grid as f64;
        let sse = solve(lk.exp()).2;
        if sse < best.1 {
            best = (i, sse);
        }
    }
    let step = (lmax - lmin) / grid as f64;
    let (mut lo, mut hi) = (
        (lmin + step * (best.0 as f64 - 1.0)).max(lmin),
        (lmin + step * (best.0 as f64 + 1.0)).min(lmax),
    );
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (solve(x1.exp()).2, solve(x2.exp()).2);
    for _ in 0..60 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = solve(x1.exp()).2;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = solve(x2.exp()).2;
        }
    }
    let mut lk = 0.5 * (lo + hi);
    // Keep the grid point if the bracket search did not beat it (flat profiles).
    let grid_lk = lmin + step * best.0 as f64;
    if solve(lk.exp()).2 > best.1 {
        lk = grid_lk;
    }
    let k = lk.exp();
    let (a, b, sse) = solve(k);
    let mean_f = pts.iter().map(|p| p.1).sum::<f64>() / n as f64;
    let sst: f64 = pts.iter().map(|p| (p.1 - mean_f).powi(2)).sum();
    let at_bound =
        (lk - lmin).abs() < 1e-6 * (lmax - lmin) || (lmax - lk).abs() < 1e-6 * (lmax - lmin);
    Some(DecayFit {
        k_per_s: k,
        f0_hz: a + b,
        f_inf_hz: a,
        r_squared: if sst > 0.0 { 1.0 - sse / sst } else { 1.0 },
        rmse_hz: (sse / n as f64).sqrt(),
        n,
        from_t_s: 0.0,
        at_bound,
    })
}

/// Per-window model error and variance of an adaptive trial: (window position in the trial from 0,
/// trial time of the window (s), |prediction − cadence| (Hz), predictive variance (Hz²)).
pub fn model_by_window(trial: &TrialRecord) -> Vec<(usize, f64, f64, f64)> {
    trial
        .windows
        .iter()
        .filter(|w| w.good && w.t_s < trial.cue_end_s())
        .filter_map(|w| {
            let m = w.model?;
            let e = (m.pred_hz - w.stride_hz).abs();
            (e.is_finite() && m.pred_sd.is_finite()).then_some((
                w.t_s - trial.t0_s,
                e,
                m.pred_sd * m.pred_sd,
            ))
        })
        .enumerate()
        .map(|(i, (t, e, v))| (i, t, e, v))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Tlx, WindowRecord};
    use gaitcue_core::beats::{BeatConfig, BeatScheduler};
    use gaitcue_core::TrialPlan;

    fn window(index: u64, t_s: f64, f: f64, cue: Option<f64>) -> WindowRecord {
        WindowRecord {
            index,
            t_s,
            duration_s: 4.0,
            stride_hz: f,
            good: true,
            in_band: false,
            cue_hz: cue,
            phase: None,
            model: None,
        }
    }

    #[test]
    fn decay_fit_recovers_a_known_exponential() {
        let pts: Vec<(f64, f64)> = (0..15)
            .map(|i| {
                let t = 4.0 * i as f64;
                (t, 0.95 + (1.14 - 0.95) * (-0.08 * t).exp())
            })
            .collect();
        let d = fit_exponential_decay(&pts).unwrap();
        assert!((d.k_per_s - 0.08).abs() < 1e-5, "{d:?}");
        assert!((d.f_inf_hz - 0.95).abs() < 1e-6);
        assert!((d.f0_hz - 1.14).abs() < 1e-6);
        assert!(d.r_squared > 0.999_999 && d.rmse_hz < 1e-6);
        assert!(!d.at_bound);
        assert!((d.eval(10.0) - (0.95 + 0.19 * (-0.8f64).exp())).abs() < 1e-6);
    }

    #[test]
    fn decay_fit_of_a_flat_cadence_sits_on_a_bound() {
        let pts: Vec<(f64, f64)> = (0..10).map(|i| (4.0 * i as f64, 1.0)).collect();
        let d = fit_exponential_decay(&pts).unwrap();
        assert!(d.rmse_hz < 1e-9);
        assert!(fit_exponential_decay(&pts[..3]).is_none());
    }

    #[test]
    fn adaptive_trial_rows_split_into_phases() {
        let mut s = BeatScheduler::new(BeatConfig::default()).unwrap();
        let t0 = 1000.0;
        // Cadence 1.0 Hz, target 1.2; cues at windows 0..20 (every 4 s), none later.
        let mut windows = Vec::new();
        let mut trains = Vec::new();
        for i in 0..105u64 {
            let t = t0 + 4.0 * (i + 1) as f64;
            let cue = (i < 20).then_some(1.3);
            if cue.is_some() {
                trains.push(s.start_train(t, 1.3));
            }
            windows.push(window(i, t, 1.0, cue));
        }
        let trial = TrialRecord {
            participant: "p1".into(),
            position: 3,
            kind: TrialKind::Cued {
                strategy: Strategy::Adaptive,
                direction: Direction::Up,
            },
            target_hz: 1.2,
            baseline_hz: 1.0,
            band_fraction: 0.01,
            plan: TrialPlan::PAPER,
            t0_s: t0,
            windows,
            trains,
            tlx: Some(Tlx::from_array([10.0; 6]).unwrap()),
        };
        let rows = trial_outcomes(&trial);
        assert_eq!(rows.len(), 3);
        let (all, exp, cvg) = (&rows[0], &rows[1], &rows[2]);
        assert_eq!(
            (all.method, exp.method, cvg.method),
            (Method::Adaptive, Method::AdaptiveExp, Method::AdaptiveCvg)
        );
        assert!((all.target_mae_hz.unwrap() - 0.2).abs() < 1e-12);
        // Windows close at 4, 8, ..., so 17 in [0, 70) and 89 − 17 = 72 in [70, 360).
        assert_eq!(exp.n_windows, 17);
        assert_eq!(cvg.n_windows, 89 - 17);
        // 20 trains of 8 beats at 1.3 Hz (interval 1/2.6 s): each on for 8 intervals, every 4 s.
        let on = 20.0 * 8.0 / 2.6;
        assert!((all.cue_on_s - on).abs() < 1e-9);
        assert!((all.percent_on - on / 360.0).abs() < 1e-12);
        assert!((exp.cue_on_s + cvg.cue_on_s - on).abs() < 1e-9);
        assert_eq!(all.n_cues, 20);
        assert!((all.cue_minus_cadence_hz.unwrap() - 0.3).abs() < 1e-12);
        // Silent: the first window (no beat before it) and those after the last train has ended.
        assert!(cvg.n_silent_windows == 68 && exp.n_silent_windows == 1);
        assert!(all.tlx_sum == Some(60.0) && exp.tlx_sum.is_none());
        assert!(all.decay.is_some() && exp.decay.is_none());
        assert_eq!(Outcome::TargetMae.value(all), None);
        assert_eq!(Outcome::TargetMae.value(exp), exp.target_mae_hz);
        assert_eq!(Outcome::Tlx.value(all), Some(60.0));
        assert_eq!(Outcome::Tlx.value(cvg), None);
    }
}
