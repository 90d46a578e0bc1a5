//! # gaitcue-core
//!
//! The cueing loop of gaitcue, pure and deterministic: no I/O, no threads, no clocks, and no allocation on
//! the per-sample path. Everything is driven by sample timestamps, so a live session, a replay and a
//! simulation that see the same samples make the same decisions.
//!
//! - [`oscillator`]: the paper's adaptive oscillator (canonical dynamical system, SPEC §2.1).
//! - [`estimator`]: timestamps, walking guard, stride counting and 4-stride windows (SPEC §2.2–2.3, §8).
//! - [`gp`]: the constant-basis Gaussian-process response model with fitted noise (SPEC §3).
//! - [`optimise`]: the paper's bounded trust-region least-squares cue optimiser (SPEC §4).
//! - [`strategy`]: the `fixed`, `proportional` and `adaptive` cue strategies behind [`strategy::CueStrategy`].
//! - [`beats`]: the beat-train scheduler (SPEC §5): when each metronome beat sounds.
//! - [`controller`]: one call per sample, returning what happened.
//! - [`session`]: the one loop that drives a controller from any sample source into any cue output.

pub mod beats;
pub mod controller;
pub mod error;
pub mod estimator;
pub mod gp;
pub mod optimise;
pub mod oscillator;
pub mod protocol;
pub mod session;
pub mod strategy;

pub use beats::{beat_fates, BeatConfig, BeatFate, BeatScheduler, CueTrain};
pub use controller::{Controller, ControllerConfig, CueDecision, NoCueReason, Step, WindowReport};
pub use error::ConfigError;
pub use estimator::{
    CadenceMode, EstimatorConfig, GaitEstimator, SampleFault, StrideEvent, WindowEvent,
    WindowQuality,
};
pub use gp::{GpConfig, ModelReport, ResponseModel};
pub use oscillator::{AdaptiveOscillator, OscillatorParams};
pub use session::{run_trial, CueOutput, Sample, SampleSource, TrialLog, TrialPlan};
pub use strategy::{AdaptivePhase, AdaptivePlusConfig, CueContext, CueStrategy, StrategyKind};

/// Steps per minute shown to people for a stride frequency in Hz (one stride is two steps).
pub fn steps_per_min(stride_hz: f64) -> f64 {
    stride_hz * 120.0
}

/// The software version recorded with every run.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
