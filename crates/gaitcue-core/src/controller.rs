//! The controller: one call per sample returns what happened (SPEC §1). It owns the estimator, the
//! strategy and the beat scheduler; at every window it records the cadence, updates the strategy's model,
//! checks the target band and, out of band, has the strategy choose a cue and schedules its beat train.

use crate::beats::{BeatConfig, BeatScheduler, CueTrain};
use crate::error::{positive, ConfigError};
use crate::estimator::{
    EstimatorConfig, GaitEstimator, SampleFault, StrideEvent, WindowEvent, WindowQuality,
};
use crate::gp::ModelReport;
use crate::strategy::{AdaptivePhase, CueContext, CueStrategy, StrategyKind};
use serde::{Deserialize, Serialize};

/// Everything a controller needs. Serialisable, so every run can record the configuration it used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    pub estimator: EstimatorConfig,
    pub strategy: StrategyKind,
    /// Target cadence (stride Hz).
    pub target_hz: f64,
    /// Baseline cadence from the control walk (stride Hz); sets the safety bounds.
    pub baseline_hz: f64,
    /// Acceptance band half-width as a fraction of the target (the paper: 0.01).
    pub band_fraction: f64,
    /// Cues are kept within (1 ± safety_fraction)·baseline (the paper: 0.35).
    pub safety_fraction: f64,
    pub beats: BeatConfig,
}

impl ControllerConfig {
    /// The paper's settings for a target and baseline.
    pub fn paper(strategy: StrategyKind, target_hz: f64, baseline_hz: f64) -> Self {
        ControllerConfig {
            estimator: EstimatorConfig::default(),
            strategy,
            target_hz,
            baseline_hz,
            band_fraction: 0.01,
            safety_fraction: 0.35,
            beats: BeatConfig::default(),
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.estimator.validate()?;
        self.beats.validate()?;
        positive("target_hz", self.target_hz)?;
        positive("baseline_hz", self.baseline_hz)?;
        positive("band_fraction", self.band_fraction)?;
        if !(self.safety_fraction.is_finite()
            && self.safety_fraction > 0.0
            && self.safety_fraction < 1.0)
        {
            return Err(ConfigError::invalid(
                "safety_fraction",
                self.safety_fraction,
                "must be in (0, 1)",
            ));
        }
        Ok(())
    }

    /// Lowest cue allowed (stride Hz).
    pub fn min_cue_hz(&self) -> f64 {
        self.baseline_hz * (1.0 - self.safety_fraction)
    }

    /// Highest cue allowed (stride Hz).
    pub fn max_cue_hz(&self) -> f64 {
        self.baseline_hz * (1.0 + self.safety_fraction)
    }

    /// Acceptance band (stride Hz).
    pub fn band_hz(&self) -> (f64, f64) {
        let w = self.band_fraction * self.target_hz;
        (self.target_hz - w, self.target_hz + w)
    }
}

/// Why a window got no cue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoCueReason {
    InBand,
    CueingOff,
    /// The window could not be trusted (settling, implausible, suspect lock).
    Untrusted(WindowQuality),
    /// Out of band, but the strategy judged a cue not worth playing (adaptive-plus).
    Declined,
}

impl NoCueReason {
    /// Name as stored and exported.
    pub fn as_str(&self) -> &'static str {
        match self {
            NoCueReason::InBand => "in_band",
            NoCueReason::CueingOff => "cueing_off",
            NoCueReason::Untrusted(WindowQuality::Good) => "untrusted_good",
            NoCueReason::Untrusted(WindowQuality::Settling) => "untrusted_settling",
            NoCueReason::Untrusted(WindowQuality::Implausible) => "untrusted_implausible",
            NoCueReason::Untrusted(WindowQuality::SuspectLock) => "untrusted_suspect_lock",
            NoCueReason::Declined => "declined",
        }
    }
}

/// The decision taken at a window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum CueDecision {
    NoCue {
        reason: NoCueReason,
    },
    Cue {
        /// Cue played (stride Hz), within the safety bounds.
        cue_hz: f64,
        /// The strategy's proposal before the safety clamp.
        proposed_hz: f64,
        phase: Option<AdaptivePhase>,
        start_hz: Option<f64>,
        optimiser_iterations: u32,
    },
}

impl CueDecision {
    /// Cue frequency, 0 when no cue was played (the paper's c = 0).
    pub fn cue_hz(&self) -> f64 {
        match self {
            CueDecision::Cue { cue_hz, .. } => *cue_hz,
            CueDecision::NoCue { .. } => 0.0,
        }
    }

    pub fn is_cue(&self) -> bool {
        matches!(self, CueDecision::Cue { .. })
    }
}

/// What happened at a window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowReport {
    pub window: WindowEvent,
    pub target_hz: f64,
    pub in_band: bool,
    pub decision: CueDecision,
    /// The model update made at this window (adaptive strategies only).
    pub model: Option<ModelReport>,
}

/// What one sample produced. Small and `Copy`: nothing is allocated per sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    pub stride: Option<StrideEvent>,
    pub window: Option<WindowReport>,
    pub train: Option<CueTrain>,
    pub fault: Option<SampleFault>,
    pub walking_changed: Option<bool>,
}

/// The cueing controller.
pub struct Controller {
    cfg: ControllerConfig,
    estimator: GaitEstimator,
    strategy: Box<dyn CueStrategy>,
    scheduler: BeatScheduler,
    /// Previous window's cadence and cue, if it was good.
    prev: Option<(f64, f64)>,
    cueing: bool,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("cfg", &self.cfg)
            .field("strategy", &self.strategy.name())
            .field("cueing", &self.cueing)
            .finish()
    }
}

impl Controller {
    pub fn new(cfg: ControllerConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Controller {
            estimator: GaitEstimator::new(cfg.estimator)?,
            strategy: cfg.strategy.build()?,
            scheduler: BeatScheduler::new(cfg.beats)?,
            cfg,
            prev: None,
            cueing: true,
        })
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    pub fn estimator(&self) -> &GaitEstimator {
        &self.estimator
    }

    pub fn strategy(&self) -> &dyn CueStrategy {
        self.strategy.as_ref()
    }

    pub fn scheduler(&self) -> &BeatScheduler {
        &self.scheduler
    }

    /// Allow or stop cueing (the silent last minute of a trial; a stream fault). The model still learns.
    pub fn set_cueing(&mut self, on: bool) {
        self.cueing = on;
    }

    pub fn cueing(&self) -> bool {
        self.cueing
    }

    /// Feed one sample: sensor time `t_s` (s) and sagittal gyro `gyro_deg_s` (deg/s).
    #[inline]
    pub fn push_sample(&mut self, t_s: f64, gyro_deg_s: f64) -> Step {
        let e = self.estimator.push(t_s, gyro_deg_s);
        let mut step = Step {
            stride: e.stride,
            window: None,
            train: None,
            fault: e.fault,
            walking_changed: e.walking_changed,
        };
        if e.walking_changed.is_some() {
            self.prev = None;
        }
        if let Some(w) = e.window {
            let (report, train) = self.on_window(w);
            step.window = Some(report);
            step.train = train;
        }
        step
    }

    fn on_window(&mut self, w: WindowEvent) -> (WindowReport, Option<CueTrain>) {
        let target = self.cfg.target_hz;
        let (lo, hi) = self.cfg.band_hz();
        let f = w.stride_hz;
        let in_band = f >= lo && f <= hi;
        if !w.is_good() {
            self.prev = None;
            return (
                WindowReport {
                    window: w,
                    target_hz: target,
                    in_band,
                    decision: CueDecision::NoCue {
                        reason: NoCueReason::Untrusted(w.quality),
                    },
                    model: None,
                },
                None,
            );
        }
        let model = match self.prev {
            Some((f_prev, c_prev)) if w.contiguous => self.strategy.observe(f_prev, c_prev, f),
            _ => None,
        };
        let (decision, train) = if !self.cueing {
            (
                CueDecision::NoCue {
                    reason: NoCueReason::CueingOff,
                },
                None,
            )
        } else if in_band {
            (
                CueDecision::NoCue {
                    reason: NoCueReason::InBand,
                },
                None,
            )
        } else {
            let ctx = CueContext {
                stride_hz: f,
                target_hz: target,
                min_cue_hz: self.cfg.min_cue_hz(),
                max_cue_hz: self.cfg.max_cue_hz(),
            };
            let choice = self.strategy.choose(&ctx);
            if choice.decline {
                let decision = CueDecision::NoCue {
                    reason: NoCueReason::Declined,
                };
                self.prev = Some((f, 0.0));
                return (
                    WindowReport {
                        window: w,
                        target_hz: target,
                        in_band,
                        decision,
                        model,
                    },
                    None,
                );
            }
            let proposed = if choice.cue_hz.is_finite() {
                choice.cue_hz
            } else {
                target
            };
            let cue = proposed.clamp(ctx.min_cue_hz, ctx.max_cue_hz);
            let train = self.scheduler.start_train(w.t_s, cue);
            (
                CueDecision::Cue {
                    cue_hz: cue,
                    proposed_hz: choice.cue_hz,
                    phase: choice.phase,
                    start_hz: choice.start_hz,
                    optimiser_iterations: choice.optimiser_iterations,
                },
                Some(train),
            )
        };
        self.prev = Some((f, decision.cue_hz()));
        (
            WindowReport {
                window: w,
                target_hz: target,
                in_band,
                decision,
                model,
            },
            train,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// Feed `seconds` of a thigh-like signal at `f_hz` (or stillness when `f_hz` is 0); collect windows.
    fn walk(
        c: &mut Controller,
        t: &mut f64,
        th: &mut f64,
        seconds: f64,
        f_hz: f64,
    ) -> Vec<WindowReport> {
        let fs = 200.0;
        let mut out = vec![];
        for _ in 0..(seconds * fs) as usize {
            let y = if f_hz > 0.0 {
                150.0 * th.sin() + 45.0 * (2.0 * *th + 1.0).sin()
            } else {
                1.5 * (*t * 7.0).sin()
            };
            if let Some(w) = c.push_sample(*t, y).window {
                out.push(w);
            }
            *th += TAU * f_hz / fs;
            *t += 1.0 / fs;
        }
        out
    }

    #[test]
    fn cues_only_outside_the_band_and_records_zero_otherwise() {
        // Target 1 % above a person who walks at 1.0 Hz: in band at 1.005 (within ±0.0101).
        let cfg = ControllerConfig::paper(StrategyKind::Fixed, 1.005, 1.0);
        let mut c = Controller::new(cfg).unwrap();
        let (mut t, mut th) = (0.0, 0.0);
        let ws = walk(&mut c, &mut t, &mut th, 60.0, 1.0);
        let good: Vec<_> = ws.iter().filter(|w| w.window.is_good()).collect();
        assert!(good.len() > 8);
        for w in &good {
            assert!(w.in_band, "{:?}", w.window);
            assert_eq!(
                w.decision,
                CueDecision::NoCue {
                    reason: NoCueReason::InBand
                }
            );
            assert_eq!(w.decision.cue_hz(), 0.0);
        }
        // A target 5 % above: out of band, fixed cues the target.
        let cfg = ControllerConfig::paper(StrategyKind::Fixed, 1.05, 1.0);
        let mut c = Controller::new(cfg).unwrap();
        let (mut t, mut th) = (0.0, 0.0);
        let ws = walk(&mut c, &mut t, &mut th, 60.0, 1.0);
        let cued: Vec<_> = ws.iter().filter(|w| w.decision.is_cue()).collect();
        assert!(cued.len() > 8);
        assert!(cued
            .iter()
            .all(|w| (w.decision.cue_hz() - 1.05).abs() < 1e-12));
    }

    #[test]
    fn settling_windows_and_cueing_off_give_no_cue() {
        let cfg = ControllerConfig::paper(StrategyKind::Fixed, 1.2, 1.0);
        let mut c = Controller::new(cfg).unwrap();
        let (mut t, mut th) = (0.0, 0.0);
        let ws = walk(&mut c, &mut t, &mut th, 30.0, 1.0);
        assert!(matches!(
            ws[0].decision,
            CueDecision::NoCue {
                reason: NoCueReason::Untrusted(WindowQuality::Settling)
            }
        ));
        c.set_cueing(false);
        let ws = walk(&mut c, &mut t, &mut th, 30.0, 1.0);
        assert!(!ws.is_empty());
        for w in ws {
            assert_eq!(
                w.decision,
                CueDecision::NoCue {
                    reason: NoCueReason::CueingOff
                }
            );
        }
    }

    #[test]
    fn standing_still_gives_no_windows_cues_or_model_updates() {
        let cfg = ControllerConfig::paper(StrategyKind::adaptive(3), 1.2, 1.0);
        let mut c = Controller::new(cfg).unwrap();
        let (mut t, mut th) = (0.0, 0.0);
        walk(&mut c, &mut t, &mut th, 60.0, 1.0);
        let n_model = c.strategy().model().unwrap().len();
        assert!(n_model > 5);
        let still = walk(&mut c, &mut t, &mut th, 60.0, 0.0);
        assert!(still.is_empty(), "{} windows while standing", still.len());
        assert_eq!(c.strategy().model().unwrap().len(), n_model);
        // Walking again: windows come back, first ones settling, then the model grows again.
        let again = walk(&mut c, &mut t, &mut th, 60.0, 1.0);
        assert!(again.len() > 8);
        assert_eq!(again[0].window.quality, WindowQuality::Settling);
        assert!(c.strategy().model().unwrap().len() > n_model);
    }

    #[test]
    fn invalid_configuration_is_rejected_when_built() {
        let mut cfg = ControllerConfig::paper(StrategyKind::Fixed, 1.2, 1.0);
        cfg.safety_fraction = 1.5;
        assert!(Controller::new(cfg).is_err());
        let cfg = ControllerConfig::paper(StrategyKind::Fixed, f64::NAN, 1.0);
        let e = Controller::new(cfg).unwrap_err();
        assert!(e.to_string().contains("target_hz"), "{e}");
        let cfg = ControllerConfig::paper(StrategyKind::Proportional { p_gain: -1.0 }, 1.2, 1.0);
        assert!(Controller::new(cfg).is_err());
    }
}
