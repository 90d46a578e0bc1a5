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
    /// Fewer than 2 model points: a uniformly random cue (paper) or a first guess (adaptive-plus).
    Random,
    /// adaptive-plus: the cue that minimises an optimistic bound on the error (uncertainty-driven).
    Explore,
    /// adaptive-plus: the cue that minimises the expected squared error where the model is confident.
    Exploit,
    /// The optimiser stopped at its random start (flat model there): exploration.
    Exploration,
    /// The optimiser moved from its start along the model's gradient: converged.
    Converged,
}

impl AdaptivePhase {
    const ALL: [AdaptivePhase; 5] = [
        AdaptivePhase::Random,
        AdaptivePhase::Exploration,
        AdaptivePhase::Converged,
        AdaptivePhase::Explore,
        AdaptivePhase::Exploit,
    ];

    /// The phase named `name` (as written by [`AdaptivePhase::as_str`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.as_str() == name)
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            AdaptivePhase::Random => "random",
            AdaptivePhase::Exploration => "exploration",
            AdaptivePhase::Converged => "converged",
            AdaptivePhase::Explore => "explore",
            AdaptivePhase::Exploit => "exploit",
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
    /// The strategy judged that no cue is worth playing now (the model predicts the person returns to
    /// the band on their own); the controller then plays nothing.
    pub decline: bool,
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
    /// [beyond] Global search of the model's objective with deliberate, uncertainty-driven exploration,
    /// a cue-use penalty and forgetting of old data (SPEC §4).
    AdaptivePlus(AdaptivePlusConfig),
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
            "adaptive-plus" => Ok(StrategyKind::AdaptivePlus(AdaptivePlusConfig::default())),
            _ => Err(ConfigError::invalid(
                "strategy",
                name,
                "expected fixed, proportional, adaptive or adaptive-plus",
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            StrategyKind::Fixed => "fixed",
            StrategyKind::Proportional { .. } => "proportional",
            StrategyKind::Adaptive { .. } => "adaptive",
            StrategyKind::AdaptivePlus(_) => "adaptive-plus",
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
            StrategyKind::AdaptivePlus(cfg) => Box::new(AdaptivePlusStrategy::new(cfg)?),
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
            decline: false,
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
            decline: false,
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
                .add_transition(prev_stride_hz, prev_cue_hz, stride_hz),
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
                decline: false,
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
            decline: false,
        }
    }

    fn model(&self) -> Option<&ResponseModel> {
        Some(&self.model)
    }
}

/// Parameters of the [beyond] adaptive strategy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptivePlusConfig {
    /// The response model; its `max_points` is the forgetting horizon (windows), so a response that
    /// drifts (fatigue, medication) is followed. Default 100 windows ≈ 6 min of walking.
    pub gp: GpConfig,
    /// Candidate cues evaluated across the safety bounds before a local golden-section refinement.
    pub grid_points: u32,
    /// Optimism in standard deviations: the cue minimises (max(0, |target − μ| − κσ))² + penalty, so
    /// an uncertain region is tried once instead of being found by a lucky random start.
    pub exploration_sd: f64,
    /// The optimism fades as the model grows: κ_n = exploration_sd · exploration_points / (exploration_points + n),
    /// so the choice ends on the model's mean (exploitation) once data are plentiful.
    pub exploration_points: f64,
    /// Decline to cue when the model predicts the uncued person within the band (SPEC §4, "penalises
    /// cue use to fight habituation").
    pub decline_when_uncued_in_band: bool,
    /// Penalty per cue (Hz²) added to the expected error of cueing when deciding whether to cue at all.
    pub cue_penalty_hz2: f64,
    /// Acceptance band half-width as a fraction of the target (must match the controller's).
    pub band_fraction: f64,
    /// First cue, before the model has 2 points: f + first_gain·(target − f) (a partial follower needs
    /// more than the target).
    pub first_gain: f64,
}

impl Default for AdaptivePlusConfig {
    fn default() -> Self {
        AdaptivePlusConfig {
            gp: GpConfig {
                max_points: 100,
                ..GpConfig::default()
            },
            grid_points: 41,
            exploration_sd: 1.0,
            exploration_points: 5.0,
            decline_when_uncued_in_band: true,
            cue_penalty_hz2: 0.0,
            band_fraction: 0.01,
            first_gain: 1.5,
        }
    }
}

/// The [beyond] adaptive strategy: same model as the paper's, a global, uncertainty-aware choice.
#[derive(Debug, Clone)]
pub struct AdaptivePlusStrategy {
    cfg: AdaptivePlusConfig,
    model: ResponseModel,
}

impl AdaptivePlusStrategy {
    pub fn new(cfg: AdaptivePlusConfig) -> Result<Self, ConfigError> {
        if cfg.grid_points < 3 {
            return Err(ConfigError::invalid(
                "adaptive_plus.grid_points",
                cfg.grid_points,
                "must be >= 3",
            ));
        }
        if !(cfg.exploration_sd.is_finite() && cfg.exploration_sd >= 0.0) {
            return Err(ConfigError::invalid(
                "adaptive_plus.exploration_sd",
                cfg.exploration_sd,
                "must be finite and >= 0",
            ));
        }
        if !(cfg.cue_penalty_hz2.is_finite() && cfg.cue_penalty_hz2 >= 0.0) {
            return Err(ConfigError::invalid(
                "adaptive_plus.cue_penalty_hz2",
                cfg.cue_penalty_hz2,
                "must be finite and >= 0",
            ));
        }
        positive("adaptive_plus.band_fraction", cfg.band_fraction)?;
        positive("adaptive_plus.exploration_points", cfg.exploration_points)?;
        positive("adaptive_plus.first_gain", cfg.first_gain)?;
        Ok(AdaptivePlusStrategy {
            model: ResponseModel::new(cfg.gp)?,
            cfg,
        })
    }

    /// Optimistic objective at cue `c` from cadence `f`, with the model's latent uncertainty.
    fn objective(&self, f: f64, c: f64, target: f64) -> (f64, f64, f64) {
        let (mu, sd) = self
            .model
            .predict_latent([f, c])
            .unwrap_or((f, f64::INFINITY));
        let n = self.model.len() as f64;
        let kappa = self.cfg.exploration_sd * self.cfg.exploration_points
            / (self.cfg.exploration_points + n);
        let gap = ((target - mu).abs() - kappa * sd).max(0.0);
        (gap * gap, mu, sd)
    }
}

impl CueStrategy for AdaptivePlusStrategy {
    fn name(&self) -> &'static str {
        "adaptive-plus"
    }

    fn observe(
        &mut self,
        prev_stride_hz: f64,
        prev_cue_hz: f64,
        stride_hz: f64,
    ) -> Option<ModelReport> {
        Some(
            self.model
                .add_transition(prev_stride_hz, prev_cue_hz, stride_hz),
        )
    }

    fn choose(&mut self, ctx: &CueContext) -> CueChoice {
        let (lo, hi, f, target) = (ctx.min_cue_hz, ctx.max_cue_hz, ctx.stride_hz, ctx.target_hz);
        if self.model.len() < 2 || !self.model.is_fitted() {
            return CueChoice {
                cue_hz: (f + self.cfg.first_gain * (target - f)).clamp(lo, hi),
                phase: Some(AdaptivePhase::Random),
                start_hz: None,
                optimiser_iterations: 0,
                decline: false,
            };
        }
        // Would the person come back into the band without a cue? Then save the cue.
        if self.cfg.decline_when_uncued_in_band {
            if let Some((mu0, sd0)) = self.model.predict([f, 0.0]) {
                let band = self.cfg.band_fraction * target;
                let cue_err = self.objective(f, target, target).0;
                if (mu0 - target).abs() + sd0 <= band
                    && (mu0 - target).powi(2) <= cue_err + self.cfg.cue_penalty_hz2
                {
                    return CueChoice {
                        cue_hz: 0.0,
                        phase: Some(AdaptivePhase::Exploit),
                        start_hz: None,
                        optimiser_iterations: 0,
                        decline: true,
                    };
                }
            }
        }
        // Only cues that ask for a change towards the target are candidates: exploring the wrong way
        // would push a patient away from where they should go.
        let (lo, hi) = if target >= f {
            (f.clamp(lo, hi), hi)
        } else {
            (lo, f.clamp(lo, hi))
        };
        // Global grid search of the 1-D objective, then golden-section refinement around the best cell.
        let n = self.cfg.grid_points as usize;
        let step = (hi - lo) / (n - 1) as f64;
        let mut best = (f64::INFINITY, lo);
        for i in 0..n {
            let c = lo + i as f64 * step;
            let (j, _, _) = self.objective(f, c, target);
            if j < best.0 {
                best = (j, c);
            }
        }
        let (mut a, mut b) = ((best.1 - step).max(lo), (best.1 + step).min(hi));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let mut iters = 0;
        while b - a > 1e-5 && iters < 40 {
            let c1 = b - g * (b - a);
            let c2 = a + g * (b - a);
            if self.objective(f, c1, target).0 <= self.objective(f, c2, target).0 {
                b = c2;
            } else {
                a = c1;
            }
            iters += 1;
        }
        let c = 0.5 * (a + b);
        let (_, mu, sd) = self.objective(f, c, target);
        // Exploring where the optimism (not the mean) brought the bound down.
        let n_pts = self.model.len() as f64;
        let kappa = self.cfg.exploration_sd * self.cfg.exploration_points
            / (self.cfg.exploration_points + n_pts);
        let exploring = kappa * sd > (target - mu).abs().max(1e-12) * 0.5;
        CueChoice {
            cue_hz: c,
            phase: Some(if exploring {
                AdaptivePhase::Explore
            } else {
                AdaptivePhase::Exploit
            }),
            start_hz: None,
            optimiser_iterations: iters,
            decline: false,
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
    fn phase_names_round_trip() {
        for p in AdaptivePhase::ALL {
            assert_eq!(AdaptivePhase::from_name(p.as_str()), Some(p));
        }
        assert_eq!(AdaptivePhase::from_name("nonsense"), None);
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
    fn adaptive_plus_learns_to_overshoot_for_a_partial_follower() {
        let mut s = AdaptivePlusStrategy::new(AdaptivePlusConfig::default()).unwrap();
        // Settles at 1.0 + 0.7 (c − 1.0) under cue c; drifts back half-way in silence.
        let person = |f: f64, c: f64| {
            if c > 0.0 {
                f + 0.6 * (1.0 + 0.7 * (c - 1.0) - f)
            } else {
                f + 0.5 * (1.0 - f)
            }
        };
        let (mut f, mut c) = (1.0, 0.0);
        let mut late = vec![];
        for k in 0..80 {
            let f_next = person(f, c);
            s.observe(f, c, f_next);
            f = f_next;
            let ch = s.choose(&ctx(f));
            c = if ch.decline { 0.0 } else { ch.cue_hz };
            if k >= 60 {
                late.push(f);
            }
        }
        let mae = late.iter().map(|x| (x - 1.2).abs()).sum::<f64>() / late.len() as f64;
        // A fixed cue at 1.2 would leave them at 1.14; the learned cue gets them into the band mostly.
        assert!(mae < 0.02, "late MAE {mae}");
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
