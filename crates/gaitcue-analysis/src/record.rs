//! Plain in-memory records of a study: what the outcomes are computed from, whether the trials were run
//! live, replayed, simulated, or loaded back from the study database.

use gaitcue_core::protocol::Direction;
use gaitcue_core::strategy::AdaptivePhase;
use gaitcue_core::{CueTrain, ModelReport, TrialPlan, WindowReport};
use serde::{Deserialize, Serialize};

/// Raw NASA-TLX answers, as stored in the study database.
pub use gaitcue_io::db::Tlx;

/// One closed window as the outcomes need it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowRecord {
    /// Window index k within the trial's controller, from 0.
    pub index: u64,
    /// Closing time on the sensor clock (s).
    pub t_s: f64,
    /// Window duration (s).
    pub duration_s: f64,
    /// Window cadence (stride Hz).
    pub stride_hz: f64,
    /// The window was trusted (not settling, plausible, no suspect lock).
    pub good: bool,
    pub in_band: bool,
    /// Cue played at this window (stride Hz), if any.
    pub cue_hz: Option<f64>,
    /// How the adaptive strategy chose the cue, if it did.
    pub phase: Option<AdaptivePhase>,
    /// The response-model update at this window (adaptive trials).
    pub model: Option<ModelReport>,
}

impl From<&WindowReport> for WindowRecord {
    fn from(w: &WindowReport) -> Self {
        let (cue_hz, phase) = match w.decision {
            gaitcue_core::CueDecision::Cue { cue_hz, phase, .. } => (Some(cue_hz), phase),
            gaitcue_core::CueDecision::NoCue { .. } => (None, None),
        };
        WindowRecord {
            index: w.window.index,
            t_s: w.window.t_s,
            duration_s: w.window.duration_s,
            stride_hz: w.window.stride_hz,
            good: w.window.is_good(),
            in_band: w.in_band,
            cue_hz,
            phase,
            model: w.model,
        }
    }
}

/// Which trial of the protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TrialKind {
    /// The control walk without cues.
    Control,
    /// A cued condition: `fixed`, `proportional` or `adaptive`, UP or DOWN.
    Cued {
        strategy: Strategy,
        direction: Direction,
    },
}

/// The paper's three strategies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    Fixed,
    Proportional,
    Adaptive,
}

impl Strategy {
    pub const ALL: [Strategy; 3] = [Strategy::Fixed, Strategy::Proportional, Strategy::Adaptive];

    pub fn as_str(self) -> &'static str {
        match self {
            Strategy::Fixed => "fixed",
            Strategy::Proportional => "proportional",
            Strategy::Adaptive => "adaptive",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "fixed" => Some(Strategy::Fixed),
            "proportional" => Some(Strategy::Proportional),
            "adaptive" => Some(Strategy::Adaptive),
            _ => None,
        }
    }
}

impl TrialKind {
    /// `control` or a condition name such as `adaptive-up`.
    pub fn name(&self) -> String {
        match self {
            TrialKind::Control => "control".into(),
            TrialKind::Cued {
                strategy,
                direction,
            } => format!("{}-{}", strategy.as_str(), direction.as_str()),
        }
    }

    /// Parse [`Self::name`].
    pub fn parse(s: &str) -> Option<Self> {
        if s == "control" {
            return Some(TrialKind::Control);
        }
        let (st, dir) = s.rsplit_once('-')?;
        Some(TrialKind::Cued {
            strategy: Strategy::parse(st)?,
            direction: dir.parse().ok()?,
        })
    }

    pub fn strategy(&self) -> Option<Strategy> {
        match self {
            TrialKind::Control => None,
            TrialKind::Cued { strategy, .. } => Some(*strategy),
        }
    }

    pub fn direction(&self) -> Option<Direction> {
        match self {
            TrialKind::Control => None,
            TrialKind::Cued { direction, .. } => Some(*direction),
        }
    }
}

/// One trial: what was asked for and what happened, on the sensor clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub participant: String,
    /// Position in the participant's protocol (0 = control).
    pub position: u32,
    pub kind: TrialKind,
    /// Target cadence (stride Hz); the baseline for the control walk.
    pub target_hz: f64,
    /// Baseline cadence from the control walk (stride Hz); NaN before it is known.
    pub baseline_hz: f64,
    /// Acceptance band half-width as a fraction of the target.
    pub band_fraction: f64,
    pub plan: TrialPlan,
    /// First sample time of the trial (s): trial time is `t − t0_s`.
    pub t0_s: f64,
    pub windows: Vec<WindowRecord>,
    /// Beat trains in order, as scheduled (later trains cancel unsounded beats of earlier ones).
    pub trains: Vec<CueTrain>,
    pub tlx: Option<Tlx>,
}

impl TrialRecord {
    /// The trial's end on the sensor clock (s).
    pub fn end_s(&self) -> f64 {
        self.t0_s + self.plan.duration_s
    }

    /// The end of the cue period on the sensor clock (s).
    pub fn cue_end_s(&self) -> f64 {
        self.t0_s + self.plan.cue_until_s
    }
}

/// Intervals (sensor time, s) during which beats were playing: each train from its first beat to one
/// interval after its last sounded beat (SPEC §5), a train's sounded beats being those before the next
/// train's `cancels_from_t_s` and before `end_t_s`. Consistent with [`gaitcue_core::beats::cue_on_time_s`].
pub fn cue_on_intervals(trains: &[CueTrain], end_t_s: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(trains.len());
    for (i, tr) in trains.iter().enumerate() {
        let stop = trains
            .get(i + 1)
            .map(|n| n.cancels_from_t_s)
            .unwrap_or(f64::INFINITY)
            .min(end_t_s);
        let sounded = sounded_beats(tr, stop);
        if sounded > 0 {
            let a = tr.first_beat_t_s;
            let b = (tr.beat_t_s(sounded - 1) + tr.interval_s).min(end_t_s);
            if b > a {
                out.push((a, b));
            }
        }
    }
    out
}

/// Number of beats of `tr` scheduled strictly before `stop_t_s`.
pub fn sounded_beats(tr: &CueTrain, stop_t_s: f64) -> u32 {
    (0..tr.n_beats)
        .take_while(|&b| tr.beat_t_s(b) < stop_t_s)
        .count() as u32
}

/// Every beat that sounded (sensor time, s), with its train's cue frequency, before `end_t_s`.
pub fn sounded_beat_times(trains: &[CueTrain], end_t_s: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for (i, tr) in trains.iter().enumerate() {
        let stop = trains
            .get(i + 1)
            .map(|n| n.cancels_from_t_s)
            .unwrap_or(f64::INFINITY)
            .min(end_t_s);
        for b in 0..sounded_beats(tr, stop) {
            out.push((tr.beat_t_s(b), tr.cue_hz));
        }
    }
    out
}

/// Total length of the parts of `intervals` inside `[from, to)`.
pub fn overlap_s(intervals: &[(f64, f64)], from: f64, to: f64) -> f64 {
    intervals
        .iter()
        .map(|&(a, b)| (b.min(to) - a.max(from)).max(0.0))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitcue_core::beats::{cue_on_time_s, BeatConfig, BeatScheduler};

    #[test]
    fn trial_kinds_round_trip_their_names() {
        for k in [
            TrialKind::Control,
            TrialKind::Cued {
                strategy: Strategy::Adaptive,
                direction: Direction::Up,
            },
            TrialKind::Cued {
                strategy: Strategy::Proportional,
                direction: Direction::Down,
            },
        ] {
            assert_eq!(TrialKind::parse(&k.name()), Some(k));
        }
        assert_eq!(TrialKind::parse("nonsense-up"), None);
    }

    #[test]
    fn cue_on_intervals_add_up_to_core_cue_on_time() {
        let mut s = BeatScheduler::new(BeatConfig::default()).unwrap();
        let trains = vec![
            s.start_train(0.0, 1.0),
            s.start_train(1.2, 1.25),
            s.start_train(10.0, 0.8),
            s.start_train(58.5, 1.1),
        ];
        for end in [2.0, 5.0, 12.0, 60.0, 100.0] {
            let iv = cue_on_intervals(&trains, end);
            let total: f64 = iv.iter().map(|(a, b)| b - a).sum();
            assert!(
                (total - cue_on_time_s(&trains, end)).abs() < 1e-9,
                "end {end}"
            );
            let split = overlap_s(&iv, 0.0, 7.0) + overlap_s(&iv, 7.0, end);
            assert!((split - total).abs() < 1e-9);
        }
    }

    #[test]
    fn tlx_checks_its_range_and_sums() {
        assert!(Tlx::from_array([0.0, 10.0, 20.0, 30.0, 40.0, 101.0]).is_err());
        let t = Tlx::from_array([0.0, 10.0, 20.0, 30.0, 40.0, 50.0]).unwrap();
        assert_eq!(t.sum(), 150.0);
    }
}
