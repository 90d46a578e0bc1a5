//! Cue strategies (SPEC §4) behind one trait. The controller does the band check and the safety clamp;
//! a strategy only proposes a cue frequency for a window that is out of band.

use crate::error::{positive, ConfigError};
use crate::gp::{GpConfig, ModelReport, ResponseModel};
use crate::optimise::{minimise_squared_residual, OptimiserConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// What a strategy knows when it chooses a cue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueContext {
    /// This window's cadence f_k (stride Hz).
    pub stride_hz: f64,
    pub target_hz: f64,
    /// Safety bounds on the cue (stride Hz): [0.65, 1.35]·f_baseline by default.
    pub min_cue_hz: f64,
    pub max_cue_hz: f64,
}

/// How the adaptive strategy arrived at its cue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdaptivePhase {
    /// Fewer than 2 model points: a uniformly random cue.
    Random,
    /// The optimiser stopped at its random start (flat model there): exploration.
    Exploration,
    /// The optimiser moved from its start along the model's gradient: converged.
    Converged,
}

impl AdaptivePhase {
    pub fn as_str(&self) -> &'static str {
        match self {
            AdaptivePhase::Random => "random",
            AdaptivePhase::Exploration => "exploration",
            AdaptivePhase::Converged => "converged",
        }
    }
}

/// A strategy's proposal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueChoice {
    /// Proposed cue (stride Hz), before the controller's safety clamp.
    pub cue_hz: f64,
    pub phase: Option<AdaptivePhase>,
    /// Optimiser start (adaptive only).
    pub start_hz: Option<f64>,
    pub optimiser_iterations: u32,
}

/// A cue strategy.
pub trait CueStrategy: Send {
    /// Name as used on the command line.
    fn name(&self) -> &'static str;

    /// Learn from one transition: cadence `prev_stride_hz` under cue `prev_cue_hz` (0: none) was followed
    /// by `stride_hz`. Called for every good, contiguous window, cued or not. Model-free strategies ignore it.
    fn observe(
        &mut self,
        _prev_stride_hz: f64,
        _prev_cue_hz: f64,
        _stride_hz: f64,
    ) -> Option<ModelReport> {
        None
    }

    /// Propose a cue for an out-of-band window.
    fn choose(&mut self, ctx: &CueContext) -> CueChoice;

    /// The response model, for strategies that have one.
    fn model(&self) -> Option<&ResponseModel> {
        None
    }
}

/// Which strategy to build, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "snake_case")]
pub enum StrategyKind {
    /// c = f_target (the usual metronome).
    Fixed,
    /// c = f_k + p_gain·(f_target − f_k).
    Proportional { p_gain: f64 },
    /// The paper's GP model and bounded optimiser from a random start.
    Adaptive {
        gp: GpConfig,
        optimiser: OptimiserConfig,
        seed: u64,
    },
}

impl StrategyKind {
    /// The paper's proportional strategy (p_gain 0.5).
    pub fn proportional() -> Self {
        StrategyKind::Proportional { p_gain: 0.5 }
    }

    /// The paper's adaptive strategy with a seed for its random starts.
    pub fn adaptive(seed: u64) -> Self {
        StrategyKind::Adaptive {
            gp: GpConfig::default(),
            optimiser: OptimiserConfig::default(),
            seed,
        }
    }

    /// Parse `fixed`, `proportional` or `adaptive` with paper defaults.
    pub fn from_name(name: &str, seed: u64) -> Result<Self, ConfigError> {
        match name {
            "fixed" => Ok(StrategyKind::Fixed),
            "proportional" => Ok(Self::proportional()),
            "adaptive" => Ok(Self::adaptive(seed)),
            _ => Err(ConfigError::invalid(
                "strategy",
                name,
                "expected fixed, proportional or adaptive",
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            StrategyKind::Fixed => "fixed",
            StrategyKind::Proportional { .. } => "proportional",
            StrategyKind::Adaptive { .. } => "adaptive",
        }
    }

    /// Build the strategy, validating its parameters.
    pub fn build(&self) -> Result<Box<dyn CueStrategy>, ConfigError> {
        Ok(match *self {
            StrategyKind::Fixed => Box::new(FixedStrategy),
            StrategyKind::Proportional { p_gain } => {
                positive("strategy.p_gain", p_gain)?;
                Box::new(ProportionalStrategy { p_gain })
            }
            StrategyKind::Adaptive {
                gp,
                optimiser,
                seed,
            } => Box::new(AdaptiveStrategy::new(gp, optimiser, seed)?),
        })
    }
}

/// c = f_target.
#[derive(Debug, Clone, Copy, Default)]
pub struct FixedStrategy;

impl CueStrategy for FixedStrategy {
    fn name(&self) -> &'static str {
        "fixed"
    }
    fn choose(&mut self, ctx: &CueContext) -> CueChoice {
        CueChoice {
            cue_hz: ctx.target_hz,
            phase: None,
            start_hz: None,
            optimiser_iterations: 0,
        }
    }
}

/// c = f_k + p_gain·(f_target − f_k).
#[derive(Debug, Clone, Copy)]
pub struct ProportionalStrategy {
    pub p_gain: f64,
}

impl CueStrategy for ProportionalStrategy {
    fn name(&self) -> &'static str {
        "proportional"
    }
    fn choose(&mut self, ctx: &CueContext) -> CueChoice {
        CueChoice {
            cue_hz: ctx.stride_hz + self.p_gain * (ctx.target_hz - ctx.stride_hz),
            phase: None,
            start_hz: None,
            optimiser_iterations: 0,
        }
    }
}

/// c_k = argmin_c (f_target − μ_GP(f_k, c))² on the safety bounds, from a uniformly random start.
#[derive(Debug, Clone)]
pub struct AdaptiveStrategy {
    model: ResponseModel,
    optimiser: OptimiserConfig,
    rng: ChaCha8Rng,
}

impl AdaptiveStrategy {
    pub fn new(gp: GpConfig, optimiser: OptimiserConfig, seed: u64) -> Result<Self, ConfigError> {
        optimiser.validate()?;
        Ok(AdaptiveStrategy {
            model: ResponseModel::new(gp)?,
            optimiser,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }
}

impl CueStrategy for AdaptiveStrategy {
    fn name(&self) -> &'static str {
        "adaptive"
    }

    fn observe(
        &mut self,
        prev_stride_hz: f64,
        prev_cue_hz: f64,
        stride_hz: f64,
    ) -> Option<ModelReport> {
        Some(
            self.model
                .add_point([prev_stride_hz, prev_cue_hz], stride_hz),
        )
    }

    fn choose(&mut self, ctx: &CueContext) -> CueChoice {
        let start = self.rng.gen_range(ctx.min_cue_hz..=ctx.max_cue_hz);
        if self.model.len() < 2 || !self.model.is_fitted() {
            return CueChoice {
                cue_hz: start,
                phase: Some(AdaptivePhase::Random),
                start_hz: Some(start),
                optimiser_iterations: 0,
            };
        }
        let model = &self.model;
        let f_k = ctx.stride_hz;
        let target = ctx.target_hz;
        let m = minimise_squared_residual(
            |c| {
                let (mu, dmu) = model.mean_and_dcue(f_k, c).unwrap_or((0.0, 0.0));
                (target - mu, -dmu)
            },
            start,
            ctx.min_cue_hz,
            ctx.max_cue_hz,
            &self.optimiser,
        );
        CueChoice {
            cue_hz: m.x,
            phase: Some(if m.iterations == 0 {
                AdaptivePhase::Exploration
            } else {
                AdaptivePhase::Converged
            }),
            start_hz: Some(start),
            optimiser_iterations: m.iterations,
        }
    }

    fn model(&self) -> Option<&ResponseModel> {
        Some(&self.model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx(f: f64) -> CueContext {
        CueContext {
            stride_hz: f,
            target_hz: 1.2,
            min_cue_hz: 0.65,
            max_cue_hz: 1.35,
        }
    }

    #[test]
    fn fixed_cues_the_target() {
        assert_eq!(FixedStrategy.choose(&ctx(1.0)).cue_hz, 1.2);
    }

    #[test]
    fn proportional_moves_half_way() {
        let mut s = ProportionalStrategy { p_gain: 0.5 };
        assert!((s.choose(&ctx(1.0)).cue_hz - 1.1).abs() < 1e-12);
        assert!((s.choose(&ctx(1.3)).cue_hz - 1.25).abs() < 1e-12);
    }

    #[test]
    fn adaptive_is_random_without_data_and_converges_with_it() {
        let mut s =
            AdaptiveStrategy::new(GpConfig::default(), OptimiserConfig::default(), 7).unwrap();
        let c0 = s.choose(&ctx(1.0));
        assert_eq!(c0.phase, Some(AdaptivePhase::Random));
        assert!((0.65..=1.35).contains(&c0.cue_hz));
        // A person who goes half-way to the cue each window: f' = f + 0.5 (c − f).
        let mut f = 1.0;
        let mut c = 0.0;
        let mut converged = 0;
        for _ in 0..60 {
            let f_next = if c > 0.0 { f + 0.5 * (c - f) } else { f };
            s.observe(f, c, f_next);
            f = f_next;
            let ch = s.choose(&ctx(f));
            if ch.phase == Some(AdaptivePhase::Converged) {
                converged += 1;
            }
            c = ch.cue_hz;
        }
        assert!(converged > 10, "{converged}");
        // The model-optimal cue from f = 1.0 to reach 1.2 is 1.4 (clamped to 1.35), from 1.2 it is 1.2.
        assert!((f - 1.2).abs() < 0.05, "{f}");
    }

    #[test]
    fn same_seed_same_cues() {
        let run = |seed| {
            let mut s =
                AdaptiveStrategy::new(GpConfig::default(), OptimiserConfig::default(), seed)
                    .unwrap();
            (0..5)
                .map(|_| s.choose(&ctx(1.0)).cue_hz)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
