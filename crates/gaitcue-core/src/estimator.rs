//! The gait estimator: the adaptive oscillator fed from timestamped samples, with stride counting,
//! 4-stride windows (SPEC §2.2), a window cadence that is either the paper's instant value or the window
//! mean (SPEC §2.3), a walking guard, and defined behaviour for bad timestamps and samples (SPEC §8).

use crate::error::{positive, ConfigError};
use crate::oscillator::{AdaptiveOscillator, OscillatorParams};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Which value of the oscillator's frequency stands for a window's cadence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CadenceMode {
    /// ω̂ at the instant the window's last stride completes: the paper's Eq. 2.
    #[default]
    Instant,
    /// Time-weighted mean of ω̂ over the window: 3–5× less error on real thigh data.
    WindowMean,
}

impl std::str::FromStr for CadenceMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "instant" => Ok(CadenceMode::Instant),
            "window-mean" => Ok(CadenceMode::WindowMean),
            _ => Err(format!(
                "unknown cadence mode `{s}` (expected instant or window-mean)"
            )),
        }
    }
}

/// Estimator parameters. [`Default`] is the paper's oscillator with our guards switched on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatorConfig {
    pub oscillator: OscillatorParams,
    /// Strides per window (the paper: 4).
    pub strides_per_window: u32,
    pub cadence: CadenceMode,
    /// A step between timestamps longer than this is a gap (s): the oscillator coasts over it and the
    /// window in progress is discarded.
    pub max_dt_s: f64,
    /// |sample| at or above this is reported as saturated (deg/s) and clipped to it.
    pub saturation_deg_s: f64,
    /// Walking guard: RMS of the gyro over about `guard_tau_s` above which the person walks (deg/s).
    pub walking_rms_on_deg_s: f64,
    /// Walking guard: RMS below which the person has stopped (deg/s); hysteresis below `_on`.
    pub walking_rms_off_deg_s: f64,
    /// Time constant of the walking guard's RMS (s).
    pub guard_tau_s: f64,
    /// Windows that open within this many strides of a (re)start are flagged [`WindowQuality::Settling`]:
    /// the oscillator needs a few strides to lock (about 4 after a 20 % pace step, up to ~9 after
    /// standing still, when its phase has to re-synchronise).
    pub settle_strides: u32,
    /// Plausible stride frequencies (Hz); outside them a window is flagged and not acted on.
    pub min_stride_hz: f64,
    pub max_stride_hz: f64,
    /// Lock check: if the learned 2nd harmonic is larger than this times the fundamental, the oscillator
    /// has probably locked at half the stride frequency.
    pub half_lock_ratio: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            oscillator: OscillatorParams::default(),
            strides_per_window: 4,
            cadence: CadenceMode::Instant,
            max_dt_s: 0.25,
            saturation_deg_s: 2000.0,
            walking_rms_on_deg_s: 20.0,
            walking_rms_off_deg_s: 12.0,
            guard_tau_s: 1.0,
            settle_strides: 8,
            min_stride_hz: 0.25,
            max_stride_hz: 2.5,
            half_lock_ratio: 1.5,
        }
    }
}

impl EstimatorConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.oscillator.validate()?;
        if self.strides_per_window == 0 {
            return Err(ConfigError::invalid(
                "estimator.strides_per_window",
                self.strides_per_window,
                "must be >= 1",
            ));
        }
        positive("estimator.max_dt_s", self.max_dt_s)?;
        positive("estimator.saturation_deg_s", self.saturation_deg_s)?;
        positive("estimator.walking_rms_on_deg_s", self.walking_rms_on_deg_s)?;
        positive(
            "estimator.walking_rms_off_deg_s",
            self.walking_rms_off_deg_s,
        )?;
        if self.walking_rms_off_deg_s > self.walking_rms_on_deg_s {
            return Err(ConfigError::invalid(
                "estimator.walking_rms_off_deg_s",
                self.walking_rms_off_deg_s,
                "must not exceed walking_rms_on_deg_s",
            ));
        }
        positive("estimator.guard_tau_s", self.guard_tau_s)?;
        positive("estimator.min_stride_hz", self.min_stride_hz)?;
        positive("estimator.max_stride_hz", self.max_stride_hz)?;
        if self.min_stride_hz >= self.max_stride_hz {
            return Err(ConfigError::invalid(
                "estimator.min_stride_hz",
                self.min_stride_hz,
                "must be below max_stride_hz",
            ));
        }
        positive("estimator.half_lock_ratio", self.half_lock_ratio)
    }
}

/// A problem with one sample, reported and handled without failing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SampleFault {
    /// Timestamp is NaN or infinite: the sample is skipped.
    NonFiniteTimestamp,
    /// Same timestamp as the previous sample: skipped.
    RepeatedTimestamp { t_s: f64 },
    /// Timestamp earlier than the previous sample: skipped.
    BackwardsTimestamp { t_s: f64, previous_t_s: f64 },
    /// Gap longer than `max_dt_s`: the oscillator coasts, the window in progress is discarded.
    Gap { t_s: f64, gap_s: f64 },
    /// Gyro value is NaN or infinite: skipped (the next step integrates over its period).
    NonFiniteSample { t_s: f64 },
    /// Gyro value at or beyond the saturation limit: clipped and used.
    Saturated { t_s: f64, gyro_deg_s: f64 },
}

/// A completed stride.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StrideEvent {
    /// Stride count since the estimator started, from 0.
    pub index: u64,
    pub t_s: f64,
    /// ω̂/2π at the instant the stride completed (Hz).
    pub stride_hz: f64,
}

/// How far a window can be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WindowQuality {
    Good,
    /// Within `settle_strides` of the start or of walking resuming.
    Settling,
    /// Cadence outside the plausible stride range.
    Implausible,
    /// The learned waveform looks like a half-frequency lock.
    SuspectLock,
}

/// A window of `strides_per_window` strides closed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowEvent {
    /// Window index k, from 0.
    pub index: u64,
    pub t_s: f64,
    /// Cadence for this window in the configured mode (stride Hz).
    pub stride_hz: f64,
    /// ω̂/2π at the closing instant (Hz).
    pub instant_hz: f64,
    /// Time-weighted mean of ω̂/2π over the window (Hz).
    pub mean_hz: f64,
    pub duration_s: f64,
    pub quality: WindowQuality,
    /// The window directly follows the previous one (no gap, stop or discarded window between).
    pub contiguous: bool,
}

impl WindowQuality {
    /// Name as stored and exported.
    pub fn as_str(&self) -> &'static str {
        match self {
            WindowQuality::Good => "good",
            WindowQuality::Settling => "settling",
            WindowQuality::Implausible => "implausible",
            WindowQuality::SuspectLock => "suspect_lock",
        }
    }
}

impl WindowEvent {
    pub fn is_good(&self) -> bool {
        self.quality == WindowQuality::Good
    }
}

/// What one sample produced.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorStep {
    pub stride: Option<StrideEvent>,
    pub window: Option<WindowEvent>,
    pub fault: Option<SampleFault>,
    /// The walking guard's state after this sample changed.
    pub walking_changed: Option<bool>,
}

/// The estimator's state.
#[derive(Debug, Clone)]
pub struct GaitEstimator {
    cfg: EstimatorConfig,
    osc: AdaptiveOscillator,
    last_t_s: Option<f64>,
    power: f64,
    walking: bool,
    strides: u64,
    strides_since_start: u32,
    strides_in_window: u32,
    window_start_t_s: Option<f64>,
    /// `strides_since_start` when the window in progress opened.
    window_open_stride: u32,
    window_integral: f64,
    window_time: f64,
    windows: u64,
    contiguous: bool,
}

impl GaitEstimator {
    pub fn new(cfg: EstimatorConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(GaitEstimator {
            osc: AdaptiveOscillator::new(cfg.oscillator)?,
            cfg,
            last_t_s: None,
            power: 0.0,
            walking: false,
            strides: 0,
            strides_since_start: 0,
            strides_in_window: 0,
            window_start_t_s: None,
            window_open_stride: 0,
            window_integral: 0.0,
            window_time: 0.0,
            windows: 0,
            contiguous: false,
        })
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    pub fn oscillator(&self) -> &AdaptiveOscillator {
        &self.osc
    }

    /// Current estimate of stride frequency (Hz).
    pub fn stride_hz(&self) -> f64 {
        self.osc.stride_hz()
    }

    /// Whether the walking guard thinks the person walks.
    pub fn is_walking(&self) -> bool {
        self.walking
    }

    pub fn strides(&self) -> u64 {
        self.strides
    }

    pub fn windows(&self) -> u64 {
        self.windows
    }

    fn discard_window(&mut self) {
        self.strides_in_window = 0;
        self.window_start_t_s = None;
        self.window_integral = 0.0;
        self.window_time = 0.0;
        self.contiguous = false;
    }

    /// Feed one sample: sensor timestamp `t_s` (s) and sagittal gyro `gyro_deg_s` (deg/s).
    #[inline]
    pub fn push(&mut self, t_s: f64, gyro_deg_s: f64) -> EstimatorStep {
        let mut out = EstimatorStep::default();
        if !t_s.is_finite() {
            out.fault = Some(SampleFault::NonFiniteTimestamp);
            return out;
        }
        let Some(prev) = self.last_t_s else {
            // First sample: it only fixes the clock.
            self.last_t_s = Some(t_s);
            return out;
        };
        let dt = t_s - prev;
        if dt == 0.0 {
            out.fault = Some(SampleFault::RepeatedTimestamp { t_s });
            return out;
        }
        if dt < 0.0 {
            out.fault = Some(SampleFault::BackwardsTimestamp {
                t_s,
                previous_t_s: prev,
            });
            return out;
        }
        if !gyro_deg_s.is_finite() {
            out.fault = Some(SampleFault::NonFiniteSample { t_s });
            return out;
        }
        self.last_t_s = Some(t_s);
        if dt > self.cfg.max_dt_s {
            out.fault = Some(SampleFault::Gap { t_s, gap_s: dt });
            if self.walking {
                self.osc.coast(dt);
            }
            self.discard_window();
            return out;
        }
        let mut y = gyro_deg_s;
        let sat = self.cfg.saturation_deg_s;
        if y.abs() >= sat {
            out.fault = Some(SampleFault::Saturated { t_s, gyro_deg_s });
            y = y.clamp(-sat, sat);
        }

        // Walking guard: exponentially weighted mean square of the signal.
        let a = (dt / self.cfg.guard_tau_s).min(1.0);
        self.power += a * (y * y - self.power);
        let rms = self.power.sqrt();
        let was_walking = self.walking;
        if self.walking && rms < self.cfg.walking_rms_off_deg_s {
            self.walking = false;
        } else if !self.walking && rms > self.cfg.walking_rms_on_deg_s {
            self.walking = true;
        }
        if self.walking != was_walking {
            out.walking_changed = Some(self.walking);
            self.discard_window();
            self.strides_since_start = 0;
        }
        if !self.walking {
            // Standing still: the oscillator is frozen so it resumes from the gait it learned.
            return out;
        }

        let f_before = self.osc.stride_hz();
        let step = self.osc.step(y, dt);
        if self.window_start_t_s.is_some() {
            self.window_integral += f_before * dt;
            self.window_time += dt;
        }
        if step.wrapped {
            let f = self.osc.stride_hz();
            out.stride = Some(StrideEvent {
                index: self.strides,
                t_s,
                stride_hz: f,
            });
            self.strides += 1;
            self.strides_since_start = self.strides_since_start.saturating_add(1);
            match self.window_start_t_s {
                None => {
                    // The first stride boundary after a (re)start opens a window.
                    self.window_start_t_s = Some(t_s);
                    self.window_open_stride = self.strides_since_start;
                    self.window_integral = 0.0;
                    self.window_time = 0.0;
                    self.strides_in_window = 0;
                }
                Some(start) => {
                    self.strides_in_window += 1;
                    if self.strides_in_window == self.cfg.strides_per_window {
                        let mean = if self.window_time > 0.0 {
                            self.window_integral / self.window_time
                        } else {
                            f
                        };
                        let cadence = match self.cfg.cadence {
                            CadenceMode::Instant => f,
                            CadenceMode::WindowMean => mean,
                        };
                        let quality = if self.window_open_stride <= self.cfg.settle_strides {
                            WindowQuality::Settling
                        } else if cadence < self.cfg.min_stride_hz
                            || cadence > self.cfg.max_stride_hz
                        {
                            WindowQuality::Implausible
                        } else if self.osc.harmonic_amplitude(2)
                            > self.cfg.half_lock_ratio * self.osc.harmonic_amplitude(1)
                        {
                            WindowQuality::SuspectLock
                        } else {
                            WindowQuality::Good
                        };
                        out.window = Some(WindowEvent {
                            index: self.windows,
                            t_s,
                            stride_hz: cadence,
                            instant_hz: f,
                            mean_hz: mean,
                            duration_s: t_s - start,
                            quality,
                            contiguous: self.contiguous,
                        });
                        self.windows += 1;
                        self.contiguous = true;
                        self.window_start_t_s = Some(t_s);
                        self.window_open_stride = self.strides_since_start;
                        self.window_integral = 0.0;
                        self.window_time = 0.0;
                        self.strides_in_window = 0;
                    }
                }
            }
        }
        out
    }
}

/// Stride frequency of `omega` (rad/s) in Hz.
pub fn omega_to_hz(omega_rad_s: f64) -> f64 {
    omega_rad_s / TAU
}
