//! The study protocol of the paper (SPEC §6): a control walk that fixes the baseline cadence, then the six
//! conditions {fixed, proportional, adaptive} × {UP, DOWN} in a per-participant random order.

use crate::controller::WindowReport;
use crate::session::TrialPlan;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Direction of the cadence change asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Up,
    Down,
}

impl Direction {
    /// Target as a multiple of the baseline (the paper: ×1.2 up, ×0.8 down).
    pub fn target_factor(self) -> f64 {
        match self {
            Direction::Up => 1.2,
            Direction::Down => 0.8,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Up => "up",
            Direction::Down => "down",
        }
    }
}

impl std::str::FromStr for Direction {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "up" => Ok(Direction::Up),
            "down" => Ok(Direction::Down),
            _ => Err(format!("unknown direction `{s}` (expected up or down)")),
        }
    }
}

/// Strategy names of the protocol's conditions.
pub const STRATEGIES: [&str; 3] = ["fixed", "proportional", "adaptive"];

/// One cued condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Condition {
    /// `fixed`, `proportional` or `adaptive`.
    pub strategy: &'static str,
    pub direction: Direction,
}

impl Condition {
    /// Name such as `adaptive-up`.
    pub fn name(&self) -> String {
        format!("{}-{}", self.strategy, self.direction.as_str())
    }
}

/// The six conditions in the paper's listing order.
pub fn all_conditions() -> [Condition; 6] {
    let mut out = [Condition {
        strategy: "fixed",
        direction: Direction::Up,
    }; 6];
    let mut i = 0;
    for d in [Direction::Up, Direction::Down] {
        for s in STRATEGIES {
            out[i] = Condition {
                strategy: s,
                direction: d,
            };
            i += 1;
        }
    }
    out
}

/// The six conditions in a random order drawn from `seed` (one per participant).
pub fn condition_order(seed: u64) -> [Condition; 6] {
    let mut c = all_conditions();
    c.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    c
}

/// Protocol timings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// Control walk without cues (s).
    pub control_s: f64,
    /// Each cued trial.
    pub trial: TrialPlan,
    /// Control windows before this trial time are left out of the baseline (estimator settling) (s).
    pub baseline_settle_s: f64,
    /// Rest between trials (s).
    pub rest_s: f64,
}

impl Default for Protocol {
    fn default() -> Self {
        Protocol {
            control_s: 420.0,
            trial: TrialPlan::PAPER,
            baseline_settle_s: 30.0,
            rest_s: 120.0,
        }
    }
}

/// Baseline cadence: the median window cadence of the control walk after `settle_s` (good windows only).
/// `t0_s` is the control walk's first sample time. `None` without any such window.
pub fn baseline_hz(windows: &[WindowReport], t0_s: f64, settle_s: f64) -> Option<f64> {
    let mut v: Vec<f64> = windows
        .iter()
        .filter(|w| w.window.is_good() && w.window.t_s - t0_s >= settle_s)
        .map(|w| w.window.stride_hz)
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_distinct_conditions_in_a_seeded_order() {
        let a = condition_order(1);
        let b = condition_order(1);
        assert_eq!(a, b);
        let mut names: Vec<String> = a.iter().map(|c| c.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 6);
        assert!((0..20).any(|s| condition_order(s) != a));
    }
}
