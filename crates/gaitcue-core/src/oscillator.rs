//! The paper's adaptive oscillator (canonical dynamical system of Petrič et al., SPEC §2.1).
//!
//! It learns a Fourier model of the periodic gyroscope signal and, with it, the signal's phase and
//! frequency, one sample at a time. One thigh cycle is one stride, so `omega / 2π` is the stride frequency.

use crate::error::{non_negative, positive, ConfigError};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Largest number of harmonics supported; the paper uses 7.
pub const MAX_HARMONICS: usize = 31;

/// Parameters of the oscillator. [`Default`] gives the paper's values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OscillatorParams {
    /// Number of harmonics M (the series runs m = 0..=M).
    pub harmonics: usize,
    /// Frequency/phase coupling rate μ (tuned for input in deg/s).
    pub mu: f64,
    /// Fourier-coefficient learning rate η (tuned for input in deg/s).
    pub eta: f64,
    /// Initial phase φ0 (rad).
    pub phi0_rad: f64,
    /// Initial frequency ω0 (rad/s); the paper's 2π·0.8 is a typical healthy stride frequency.
    pub omega0_rad_s: f64,
}

impl Default for OscillatorParams {
    fn default() -> Self {
        OscillatorParams {
            harmonics: 7,
            mu: 0.1,
            eta: 1.0,
            phi0_rad: 0.0,
            omega0_rad_s: TAU * 0.8,
        }
    }
}

impl OscillatorParams {
    /// Check every field; called by [`AdaptiveOscillator::new`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.harmonics == 0 || self.harmonics > MAX_HARMONICS {
            return Err(ConfigError::invalid(
                "oscillator.harmonics",
                self.harmonics,
                "must be in 1..=31",
            ));
        }
        non_negative("oscillator.mu", self.mu)?;
        non_negative("oscillator.eta", self.eta)?;
        if !self.phi0_rad.is_finite() {
            return Err(ConfigError::invalid(
                "oscillator.phi0_rad",
                self.phi0_rad,
                "must be finite",
            ));
        }
        positive("oscillator.omega0_rad_s", self.omega0_rad_s)
    }
}

/// Result of one oscillator step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscillatorStep {
    /// The phase passed 2π during this step: one stride completed.
    pub wrapped: bool,
    /// Prediction error e_t = y_t − ŷ_t of the signal before the update (input units).
    pub error: f64,
}

/// State of the oscillator. Fixed-size arrays: stepping never allocates.
#[derive(Debug, Clone)]
pub struct AdaptiveOscillator {
    params: OscillatorParams,
    phi: f64,
    omega: f64,
    alpha: [f64; MAX_HARMONICS + 1],
    beta: [f64; MAX_HARMONICS + 1],
}

impl AdaptiveOscillator {
    pub fn new(params: OscillatorParams) -> Result<Self, ConfigError> {
        params.validate()?;
        Ok(AdaptiveOscillator {
            params,
            phi: params.phi0_rad.rem_euclid(TAU),
            omega: params.omega0_rad_s,
            alpha: [0.0; MAX_HARMONICS + 1],
            beta: [0.0; MAX_HARMONICS + 1],
        })
    }

    pub fn params(&self) -> &OscillatorParams {
        &self.params
    }

    /// Phase φ in [0, 2π).
    pub fn phase_rad(&self) -> f64 {
        self.phi
    }

    /// Estimated angular frequency ω̂ (rad/s).
    pub fn omega_rad_s(&self) -> f64 {
        self.omega
    }

    /// Estimated stride frequency (Hz) = ω̂ / 2π.
    pub fn stride_hz(&self) -> f64 {
        self.omega / TAU
    }

    /// Amplitude of harmonic m of the learned signal model (input units).
    pub fn harmonic_amplitude(&self, m: usize) -> f64 {
        if m > self.params.harmonics {
            return 0.0;
        }
        self.alpha[m].hypot(self.beta[m])
    }

    /// Learned Fourier coefficients (α_m, β_m) for m = 0..=M.
    pub fn coefficients(&self) -> (&[f64], &[f64]) {
        let n = self.params.harmonics + 1;
        (&self.alpha[..n], &self.beta[..n])
    }

    /// Advance the phase by `dt_s` at the current frequency without learning (used across a data gap,
    /// so the phase stays roughly in step when the person kept walking). Returns whether it wrapped.
    pub fn coast(&mut self, dt_s: f64) -> bool {
        let next = self.phi + dt_s * self.omega;
        self.phi = next.rem_euclid(TAU);
        next >= TAU
    }

    /// One update with input `y` (deg/s) over the sampling period `dt_s` (s).
    ///
    /// The coefficient updates use the gradient form α += Tηe·sin(mφ), β += Tηe·cos(mφ). The paper prints
    /// sin and cos swapped; that literal form is not a descent direction for ŷ = Σ α sin + β cos and makes
    /// ω̂ collapse towards 0 (SPEC §2.1), so it is deliberately not reproduced.
    #[inline]
    pub fn step(&mut self, y: f64, dt_s: f64) -> OscillatorStep {
        let m_max = self.params.harmonics;
        let (s1, c1) = self.phi.sin_cos();
        // sin(mφ), cos(mφ) by the angle-addition recurrence: one sin_cos per sample.
        let mut sm = [0.0f64; MAX_HARMONICS + 1];
        let mut cm = [0.0f64; MAX_HARMONICS + 1];
        cm[0] = 1.0;
        let mut y_hat = self.beta[0];
        let (mut s, mut c) = (0.0f64, 1.0f64);
        for m in 1..=m_max {
            let s_next = s * c1 + c * s1;
            let c_next = c * c1 - s * s1;
            s = s_next;
            c = c_next;
            sm[m] = s;
            cm[m] = c;
            y_hat += self.alpha[m] * s + self.beta[m] * c;
        }
        let e = y - y_hat;
        let coupling = self.params.mu * e * s1;
        let next_phi = self.phi + dt_s * (self.omega - coupling);
        self.omega = (self.omega - dt_s * coupling).abs();
        let gain = dt_s * self.params.eta * e;
        for m in 0..=m_max {
            self.alpha[m] += gain * sm[m];
            self.beta[m] += gain * cm[m];
        }
        let wrapped = next_phi >= TAU;
        self.phi = next_phi.rem_euclid(TAU);
        OscillatorStep { wrapped, error: e }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine_run(f_hz: f64, fs: f64, seconds: f64, osc: &mut AdaptiveOscillator) -> usize {
        let dt = 1.0 / fs;
        let mut wraps = 0;
        let n = (seconds * fs) as usize;
        for i in 0..n {
            let t = i as f64 * dt;
            let y = 150.0 * (TAU * f_hz * t).sin() + 40.0 * (2.0 * TAU * f_hz * t).cos();
            if osc.step(y, dt).wrapped {
                wraps += 1;
            }
        }
        wraps
    }

    #[test]
    fn locks_onto_a_periodic_signal_in_deg_s() {
        let mut osc = AdaptiveOscillator::new(OscillatorParams::default()).unwrap();
        sine_run(1.0, 285.0, 40.0, &mut osc);
        assert!((osc.stride_hz() - 1.0).abs() < 0.01, "{}", osc.stride_hz());
        // The learned model carries the fundamental's amplitude.
        assert!((osc.harmonic_amplitude(1) - 150.0).abs() < 15.0);
    }

    #[test]
    fn literal_paper_form_would_not_be_what_we_run() {
        // Guard the sign convention: the error shrinks as the model learns.
        let mut osc = AdaptiveOscillator::new(OscillatorParams::default()).unwrap();
        let dt = 1.0 / 100.0;
        let mut early = 0.0;
        let mut late = 0.0;
        for i in 0..6000 {
            let t = i as f64 * dt;
            let e = osc.step(100.0 * (TAU * 0.9 * t).sin(), dt).error.abs();
            if i < 500 {
                early += e;
            } else if i >= 5500 {
                late += e;
            }
        }
        assert!(late < 0.2 * early, "early {early} late {late}");
    }

    #[test]
    fn rejects_bad_parameters() {
        let p = OscillatorParams {
            harmonics: 0,
            ..Default::default()
        };
        assert!(AdaptiveOscillator::new(p).is_err());
        let p = OscillatorParams {
            omega0_rad_s: f64::NAN,
            ..Default::default()
        };
        assert!(AdaptiveOscillator::new(p).is_err());
    }
}
