//! Who a simulated person is: [`ParticipantTraits`] (one person, every number documented with its unit)
//! and [`CohortDistribution`] (how a cohort's traits are spread, with seeded draws).
//!
//! The README of this crate lists every default distribution with its source or reason.

use crate::error::{in_range, SimError};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// One simulated person. Build a [`crate::SimulatedParticipant`] from it; [`ParticipantTraits::validate`]
/// gives each field's allowed range.
///
/// Cadence response (see [`crate::SimulatedParticipant`] for the equations): while beats at tempo c
/// (stride Hz) are heard, the cadence relaxes with `entrain_tau_s` towards
/// `f_goal = f_pref + h · D · f_pref · tanh(follow_fraction · (c − f_pref) / (D · f_pref))`,
/// D = `max_speedup_frac` above f_pref or `max_slowdown_frac` below, h the habituation factor; in silence
/// it relaxes with `drift_tau_s` back to f_pref.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParticipantTraits {
    /// Preferred (natural, uncued) stride frequency f_pref (Hz; one stride = two steps).
    pub preferred_stride_hz: f64,
    /// SD of the preferred cadence from one walking bout to the next, as a fraction of
    /// `preferred_stride_hz`: after each [`crate::SimulatedParticipant::rest`] the person sets off at
    /// f_pref·(1 + N(0, this)), and drifts back to that value in silence.
    pub rest_cadence_sd_frac: f64,
    /// Small-signal following ρ: for a small cue offset Δ = c − f_pref the person settles at
    /// f_pref + ρΔ. Below 1 means beats at the target leave the person short of it.
    pub follow_fraction: f64,
    /// Largest reachable increase of cadence, as a fraction of f_pref (the tanh saturation level).
    pub max_speedup_frac: f64,
    /// Largest reachable decrease of cadence, as a fraction of f_pref.
    pub max_slowdown_frac: f64,
    /// Time constant (s) of the approach to the heard tempo's goal cadence while beats are heard
    /// (entrainment speed).
    pub entrain_tau_s: f64,
    /// Time constant (s) of the drift back to the preferred cadence once beats stop (memory of the pace:
    /// small forgets at once, large holds the pace).
    pub drift_tau_s: f64,
    /// Cumulative cued time (s) over which the effect of the beats (above its floor) falls by a factor e:
    /// h = floor + (1 − floor)·exp(−exposure / this).
    pub habituation_exposure_s: f64,
    /// Fraction of the beats' effect that never habituates away (h ≥ this > 0).
    pub habituation_floor: f64,
    /// Time constant (s) with which accumulated exposure decays in silence and at rest (recovery from
    /// habituation).
    pub habituation_recovery_tau_s: f64,
    /// Coefficient of variation of the stride duration around the current cadence (stationary SD of an
    /// AR(1) fractional noise on each stride's duration).
    pub stride_cv: f64,
    /// Lag-one autocorrelation of that stride-duration noise (persistence of fast and slow strides).
    pub stride_ar1: f64,
    /// Scale of the thigh angular velocity relative to the fitted reference (body size, sensor
    /// placement).
    pub gyro_amplitude_scale: f64,
    /// Exponent γ of fundamental amplitude ∝ stride_hz^γ (see [`crate::waveform`]).
    pub amplitude_cadence_exponent: f64,
    /// SD of each Fourier coefficient, stride to stride, as a fraction of the fundamental amplitude.
    pub stride_shape_jitter_frac: f64,
    /// RMS of the band-limited motion content beyond harmonic 7, as a fraction of the fundamental
    /// amplitude.
    pub motion_noise_frac: f64,
    /// SD of the white sensor noise (deg/s).
    pub sensor_noise_deg_s: f64,
    /// Constant gyroscope bias (deg/s).
    pub gyro_bias_deg_s: f64,
}

impl ParticipantTraits {
    /// Check every field against the range in which the model means something.
    pub fn validate(&self) -> Result<(), SimError> {
        in_range("preferred_stride_hz", self.preferred_stride_hz, 0.3, 2.0)?;
        in_range("rest_cadence_sd_frac", self.rest_cadence_sd_frac, 0.0, 0.1)?;
        in_range("follow_fraction", self.follow_fraction, 0.01, 1.0)?;
        in_range("max_speedup_frac", self.max_speedup_frac, 0.01, 0.8)?;
        in_range("max_slowdown_frac", self.max_slowdown_frac, 0.01, 0.6)?;
        in_range("entrain_tau_s", self.entrain_tau_s, 0.05, 60.0)?;
        in_range("drift_tau_s", self.drift_tau_s, 0.05, 1e5)?;
        in_range(
            "habituation_exposure_s",
            self.habituation_exposure_s,
            1.0,
            1e7,
        )?;
        in_range("habituation_floor", self.habituation_floor, 0.01, 1.0)?;
        in_range(
            "habituation_recovery_tau_s",
            self.habituation_recovery_tau_s,
            1.0,
            1e8,
        )?;
        in_range("stride_cv", self.stride_cv, 0.0, 0.2)?;
        in_range("stride_ar1", self.stride_ar1, 0.0, 0.99)?;
        in_range(
            "gyro_amplitude_scale",
            self.gyro_amplitude_scale,
            0.05,
            20.0,
        )?;
        in_range(
            "amplitude_cadence_exponent",
            self.amplitude_cadence_exponent,
            0.0,
            4.0,
        )?;
        in_range(
            "stride_shape_jitter_frac",
            self.stride_shape_jitter_frac,
            0.0,
            0.5,
        )?;
        in_range("motion_noise_frac", self.motion_noise_frac, 0.0, 1.0)?;
        in_range("sensor_noise_deg_s", self.sensor_noise_deg_s, 0.0, 100.0)?;
        in_range("gyro_bias_deg_s", self.gyro_bias_deg_s, -100.0, 100.0)?;
        Ok(())
    }

    /// Where the person settles (stride Hz) when beats at `cue_hz` play continuously, at habituation
    /// factor `habituation` (1 = fresh) and preferred cadence `pref_hz`.
    pub fn steady_state_hz(&self, pref_hz: f64, cue_hz: f64, habituation: f64) -> f64 {
        let delta = cue_hz - pref_hz;
        let d_max = pref_hz
            * if delta >= 0.0 {
                self.max_speedup_frac
            } else {
                self.max_slowdown_frac
            };
        pref_hz + habituation * d_max * (self.follow_fraction * delta / d_max).tanh()
    }

    /// The continuous cue (stride Hz) that would settle the person at `target_hz` (inverse of
    /// [`Self::steady_state_hz`]); `None` if the target is beyond the person's saturation.
    pub fn cue_for_steady_state_hz(
        &self,
        pref_hz: f64,
        target_hz: f64,
        habituation: f64,
    ) -> Option<f64> {
        let want = target_hz - pref_hz;
        let d_max = pref_hz
            * if want >= 0.0 {
                self.max_speedup_frac
            } else {
                self.max_slowdown_frac
            };
        let u = want / (habituation * d_max);
        if u.abs() >= 1.0 || !u.is_finite() {
            return None;
        }
        Some(pref_hz + d_max * u.atanh() / self.follow_fraction)
    }
}

/// A one-dimensional distribution of a trait. Bounded variants are truncated by rejection (redrawn until
/// inside `[min, max]`, clamped after 1000 tries), so no point masses appear at the bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Dist {
    /// Always `value`.
    Fixed { value: f64 },
    /// Normal(mean, sd) truncated to `[min, max]`.
    Normal {
        mean: f64,
        sd: f64,
        min: f64,
        max: f64,
    },
    /// Log-normal with the given median and log-SD `sigma`, truncated to `[min, max]`.
    LogNormal {
        median: f64,
        sigma: f64,
        min: f64,
        max: f64,
    },
    /// Uniform on `[min, max]`.
    Uniform { min: f64, max: f64 },
}

impl Dist {
    /// Draw one value.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match *self {
            Dist::Fixed { value } => value,
            Dist::Uniform { min, max } => {
                if max > min {
                    rng.gen_range(min..=max)
                } else {
                    min
                }
            }
            Dist::Normal { mean, sd, min, max } => truncated(rng, min, max, |z| mean + sd * z),
            Dist::LogNormal {
                median,
                sigma,
                min,
                max,
            } => truncated(rng, min, max, |z| median * (sigma * z).exp()),
        }
    }

    /// The central value: the mean, median, midpoint or fixed value (clamped to the bounds).
    pub fn centre(&self) -> f64 {
        match *self {
            Dist::Fixed { value } => value,
            Dist::Uniform { min, max } => 0.5 * (min + max),
            Dist::Normal { mean, min, max, .. } => mean.clamp(min, max),
            Dist::LogNormal {
                median, min, max, ..
            } => median.clamp(min, max),
        }
    }

    /// Check that the parameters can be sampled.
    pub fn validate(&self, field: &'static str) -> Result<(), SimError> {
        let bad = |why| Err(SimError::InvalidDistribution { field, why });
        match *self {
            Dist::Fixed { value } if !value.is_finite() => bad("value must be finite"),
            Dist::Uniform { min, max }
            | Dist::Normal { min, max, .. }
            | Dist::LogNormal { min, max, .. }
                if !(min.is_finite() && max.is_finite() && min <= max) =>
            {
                bad("min and max must be finite with min <= max")
            }
            Dist::Normal { mean, sd, .. } if !(mean.is_finite() && sd.is_finite() && sd >= 0.0) => {
                bad("mean must be finite and sd finite and >= 0")
            }
            Dist::LogNormal { median, sigma, .. }
                if !(median.is_finite() && median > 0.0 && sigma.is_finite() && sigma >= 0.0) =>
            {
                bad("median must be > 0 and sigma finite and >= 0")
            }
            _ => Ok(()),
        }
    }
}

fn truncated<R: Rng + ?Sized>(rng: &mut R, min: f64, max: f64, f: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..1000 {
        let z: f64 = StandardNormal.sample(rng);
        let v = f(z);
        if v >= min && v <= max {
            return v;
        }
    }
    f(0.0).clamp(min, max)
}

/// Sex recorded in the demographic survey.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sex {
    Female,
    Male,
}

/// Leg that carries the sensor (the dominant one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DominantLeg {
    Left,
    Right,
}

/// A simulated person's demographic record (the paper's survey: age, sex, height, mass, dominant leg).
/// Drawn independently of the gait traits: the model has no link between body size and cadence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Demographics {
    pub age_years: f64,
    pub sex: Sex,
    pub height_cm: f64,
    pub mass_kg: f64,
    pub dominant_leg: DominantLeg,
}

/// How the demographic record is spread in a cohort.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemographicsDistribution {
    pub age_years: Dist,
    /// Probability that a person is female.
    pub female_fraction: f64,
    pub height_cm: Dist,
    pub mass_kg: Dist,
    /// Probability that the left leg is dominant.
    pub left_dominant_fraction: f64,
}

/// How traits are spread in a cohort. [`Default`] is [`CohortDistribution::healthy_young`], a cohort like
/// the paper's 25 healthy participants; [`CohortDistribution::slower_variable`] is a slower, more
/// variable and less responsive cohort. Each trait is drawn independently.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CohortDistribution {
    /// Name recorded with simulated studies.
    pub name: String,
    pub preferred_stride_hz: Dist,
    pub rest_cadence_sd_frac: Dist,
    pub follow_fraction: Dist,
    pub max_speedup_frac: Dist,
    pub max_slowdown_frac: Dist,
    pub entrain_tau_s: Dist,
    pub drift_tau_s: Dist,
    pub habituation_exposure_s: Dist,
    pub habituation_floor: Dist,
    pub habituation_recovery_tau_s: Dist,
    pub stride_cv: Dist,
    pub stride_ar1: Dist,
    pub gyro_amplitude_scale: Dist,
    pub amplitude_cadence_exponent: Dist,
    pub stride_shape_jitter_frac: Dist,
    pub motion_noise_frac: Dist,
    pub sensor_noise_deg_s: Dist,
    pub gyro_bias_deg_s: Dist,
    pub demographics: DemographicsDistribution,
}

impl Default for CohortDistribution {
    fn default() -> Self {
        Self::healthy_young()
    }
}

const fn normal(mean: f64, sd: f64, min: f64, max: f64) -> Dist {
    Dist::Normal { mean, sd, min, max }
}

const fn lognormal(median: f64, sigma: f64, min: f64, max: f64) -> Dist {
    Dist::LogNormal {
        median,
        sigma,
        min,
        max,
    }
}

const fn uniform(min: f64, max: f64) -> Dist {
    Dist::Uniform { min, max }
}

impl CohortDistribution {
    /// Healthy young adults like the paper's participants (age 26 ± 3.6 years). Sources and reasons for
    /// each number are in the crate README.
    pub fn healthy_young() -> Self {
        CohortDistribution {
            name: "healthy_young".into(),
            preferred_stride_hz: normal(0.95, 0.05, 0.82, 1.08),
            rest_cadence_sd_frac: normal(0.01, 0.003, 0.0, 0.03),
            follow_fraction: normal(0.90, 0.06, 0.65, 1.0),
            max_speedup_frac: normal(0.45, 0.07, 0.28, 0.65),
            max_slowdown_frac: normal(0.45, 0.07, 0.28, 0.6),
            entrain_tau_s: lognormal(1.5, 0.35, 0.4, 6.0),
            drift_tau_s: lognormal(10.0, 1.0, 1.0, 300.0),
            habituation_exposure_s: lognormal(1800.0, 0.5, 300.0, 15_000.0),
            habituation_floor: normal(0.65, 0.1, 0.3, 0.95),
            habituation_recovery_tau_s: lognormal(600.0, 0.5, 60.0, 6000.0),
            stride_cv: normal(0.02, 0.004, 0.01, 0.035),
            stride_ar1: uniform(0.3, 0.7),
            gyro_amplitude_scale: lognormal(1.0, 0.15, 0.6, 1.6),
            amplitude_cadence_exponent: uniform(1.0, crate::waveform::FITTED_AMPLITUDE_EXPONENT),
            stride_shape_jitter_frac: normal(0.03, 0.006, 0.0, 0.08),
            motion_noise_frac: normal(0.17, 0.03, 0.05, 0.3),
            sensor_noise_deg_s: uniform(2.0, 5.0),
            gyro_bias_deg_s: normal(0.0, 1.5, -5.0, 5.0),
            demographics: DemographicsDistribution {
                age_years: normal(26.08, 3.58, 18.0, 40.0),
                female_fraction: 5.0 / 25.0,
                height_cm: normal(174.52, 8.65, 150.0, 200.0),
                mass_kg: normal(70.88, 12.84, 45.0, 120.0),
                left_dominant_fraction: 0.12,
            },
        }
    }

    /// A slower, more variable, less responsive cohort (older adults or mild gait impairment): lower
    /// preferred cadence, higher stride variability, weaker and slower following, faster forgetting and
    /// stronger habituation. Illustrative, not fitted to data: use it to test strategies where the
    /// healthy cohort is too easy (some targets become unreachable within the ±35 % cue bounds).
    pub fn slower_variable() -> Self {
        CohortDistribution {
            name: "slower_variable".into(),
            preferred_stride_hz: normal(0.85, 0.07, 0.65, 1.0),
            rest_cadence_sd_frac: normal(0.02, 0.005, 0.0, 0.05),
            follow_fraction: normal(0.75, 0.10, 0.4, 0.95),
            max_speedup_frac: normal(0.30, 0.06, 0.15, 0.45),
            max_slowdown_frac: normal(0.33, 0.06, 0.15, 0.5),
            entrain_tau_s: lognormal(2.5, 0.4, 0.6, 10.0),
            drift_tau_s: lognormal(6.0, 1.0, 0.5, 200.0),
            habituation_exposure_s: lognormal(500.0, 0.5, 100.0, 5000.0),
            habituation_floor: normal(0.45, 0.1, 0.2, 0.8),
            habituation_recovery_tau_s: lognormal(900.0, 0.5, 60.0, 10_000.0),
            stride_cv: normal(0.035, 0.008, 0.015, 0.07),
            stride_ar1: uniform(0.3, 0.8),
            gyro_amplitude_scale: lognormal(0.8, 0.2, 0.4, 1.5),
            amplitude_cadence_exponent: uniform(1.0, crate::waveform::FITTED_AMPLITUDE_EXPONENT),
            stride_shape_jitter_frac: normal(0.05, 0.01, 0.0, 0.12),
            motion_noise_frac: normal(0.2, 0.04, 0.05, 0.4),
            sensor_noise_deg_s: uniform(2.0, 5.0),
            gyro_bias_deg_s: normal(0.0, 1.5, -5.0, 5.0),
            demographics: DemographicsDistribution {
                age_years: normal(68.0, 7.0, 50.0, 90.0),
                female_fraction: 0.4,
                height_cm: normal(168.0, 9.0, 145.0, 195.0),
                mass_kg: normal(75.0, 13.0, 45.0, 120.0),
                left_dominant_fraction: 0.12,
            },
        }
    }

    fn fields(&self) -> [(&'static str, &Dist); 18] {
        [
            ("preferred_stride_hz", &self.preferred_stride_hz),
            ("rest_cadence_sd_frac", &self.rest_cadence_sd_frac),
            ("follow_fraction", &self.follow_fraction),
            ("max_speedup_frac", &self.max_speedup_frac),
            ("max_slowdown_frac", &self.max_slowdown_frac),
            ("entrain_tau_s", &self.entrain_tau_s),
            ("drift_tau_s", &self.drift_tau_s),
            ("habituation_exposure_s", &self.habituation_exposure_s),
            ("habituation_floor", &self.habituation_floor),
            (
                "habituation_recovery_tau_s",
                &self.habituation_recovery_tau_s,
            ),
            ("stride_cv", &self.stride_cv),
            ("stride_ar1", &self.stride_ar1),
            ("gyro_amplitude_scale", &self.gyro_amplitude_scale),
            (
                "amplitude_cadence_exponent",
                &self.amplitude_cadence_exponent,
            ),
            ("stride_shape_jitter_frac", &self.stride_shape_jitter_frac),
            ("motion_noise_frac", &self.motion_noise_frac),
            ("sensor_noise_deg_s", &self.sensor_noise_deg_s),
            ("gyro_bias_deg_s", &self.gyro_bias_deg_s),
        ]
    }

    /// Check every distribution can be sampled and that its central value is a valid trait.
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, d) in self.fields() {
            d.validate(name)?;
        }
        let d = &self.demographics;
        d.age_years.validate("demographics.age_years")?;
        d.height_cm.validate("demographics.height_cm")?;
        d.mass_kg.validate("demographics.mass_kg")?;
        in_range("demographics.female_fraction", d.female_fraction, 0.0, 1.0)?;
        in_range(
            "demographics.left_dominant_fraction",
            d.left_dominant_fraction,
            0.0,
            1.0,
        )?;
        self.typical().validate()
    }

    /// Draw one person's traits. Fields are drawn in declaration order, so a seeded `rng` gives the same
    /// person every time. A valid cohort whose bounds lie inside the trait ranges always yields valid
    /// traits; [`crate::SimulatedParticipant::new`] checks them anyway.
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> ParticipantTraits {
        ParticipantTraits {
            preferred_stride_hz: self.preferred_stride_hz.sample(rng),
            rest_cadence_sd_frac: self.rest_cadence_sd_frac.sample(rng),
            follow_fraction: self.follow_fraction.sample(rng),
            max_speedup_frac: self.max_speedup_frac.sample(rng),
            max_slowdown_frac: self.max_slowdown_frac.sample(rng),
            entrain_tau_s: self.entrain_tau_s.sample(rng),
            drift_tau_s: self.drift_tau_s.sample(rng),
            habituation_exposure_s: self.habituation_exposure_s.sample(rng),
            habituation_floor: self.habituation_floor.sample(rng),
            habituation_recovery_tau_s: self.habituation_recovery_tau_s.sample(rng),
            stride_cv: self.stride_cv.sample(rng),
            stride_ar1: self.stride_ar1.sample(rng),
            gyro_amplitude_scale: self.gyro_amplitude_scale.sample(rng),
            amplitude_cadence_exponent: self.amplitude_cadence_exponent.sample(rng),
            stride_shape_jitter_frac: self.stride_shape_jitter_frac.sample(rng),
            motion_noise_frac: self.motion_noise_frac.sample(rng),
            sensor_noise_deg_s: self.sensor_noise_deg_s.sample(rng),
            gyro_bias_deg_s: self.gyro_bias_deg_s.sample(rng),
        }
    }

    /// The cohort's typical person: every trait at its distribution's centre (mean, median or midpoint).
    pub fn typical(&self) -> ParticipantTraits {
        ParticipantTraits {
            preferred_stride_hz: self.preferred_stride_hz.centre(),
            rest_cadence_sd_frac: self.rest_cadence_sd_frac.centre(),
            follow_fraction: self.follow_fraction.centre(),
            max_speedup_frac: self.max_speedup_frac.centre(),
            max_slowdown_frac: self.max_slowdown_frac.centre(),
            entrain_tau_s: self.entrain_tau_s.centre(),
            drift_tau_s: self.drift_tau_s.centre(),
            habituation_exposure_s: self.habituation_exposure_s.centre(),
            habituation_floor: self.habituation_floor.centre(),
            habituation_recovery_tau_s: self.habituation_recovery_tau_s.centre(),
            stride_cv: self.stride_cv.centre(),
            stride_ar1: self.stride_ar1.centre(),
            gyro_amplitude_scale: self.gyro_amplitude_scale.centre(),
            amplitude_cadence_exponent: self.amplitude_cadence_exponent.centre(),
            stride_shape_jitter_frac: self.stride_shape_jitter_frac.centre(),
            motion_noise_frac: self.motion_noise_frac.centre(),
            sensor_noise_deg_s: self.sensor_noise_deg_s.centre(),
            gyro_bias_deg_s: self.gyro_bias_deg_s.centre(),
        }
    }

    /// Draw one demographic record (independent of the gait traits).
    pub fn draw_demographics<R: Rng + ?Sized>(&self, rng: &mut R) -> Demographics {
        let d = &self.demographics;
        Demographics {
            age_years: d.age_years.sample(rng),
            sex: if rng.gen_bool(d.female_fraction.clamp(0.0, 1.0)) {
                Sex::Female
            } else {
                Sex::Male
            },
            height_cm: d.height_cm.sample(rng),
            mass_kg: d.mass_kg.sample(rng),
            dominant_leg: if rng.gen_bool(d.left_dominant_fraction.clamp(0.0, 1.0)) {
                DominantLeg::Left
            } else {
                DominantLeg::Right
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn presets_are_valid() {
        for c in [
            CohortDistribution::default(),
            CohortDistribution::slower_variable(),
        ] {
            c.validate().unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            for _ in 0..500 {
                c.draw(&mut rng).validate().unwrap();
            }
        }
        assert_eq!(CohortDistribution::default().name, "healthy_young");
    }

    #[test]
    fn draws_are_seeded() {
        let c = CohortDistribution::default();
        let a = c.draw(&mut ChaCha8Rng::seed_from_u64(9));
        let b = c.draw(&mut ChaCha8Rng::seed_from_u64(9));
        let d = c.draw(&mut ChaCha8Rng::seed_from_u64(10));
        assert_eq!(a, b);
        assert_ne!(a, d);
    }

    #[test]
    fn preferred_cadence_is_that_of_healthy_adults() {
        let c = CohortDistribution::default();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let f: Vec<f64> = (0..4000)
            .map(|_| c.draw(&mut rng).preferred_stride_hz)
            .collect();
        let inside = f.iter().filter(|&&x| (0.85..=1.05).contains(&x)).count() as f64;
        assert!(inside / 4000.0 > 0.93, "{}", inside / 4000.0);
        let mean = f.iter().sum::<f64>() / 4000.0;
        assert!((mean - 0.95).abs() < 0.005, "{mean}");
    }

    /// The property the adaptive strategy relies on (crate README): with continuous beats at the target,
    /// nearly everyone settles outside the ±1 % band; a cue within ±35 % of their cadence brings most
    /// of them in.
    #[test]
    fn targets_are_missed_at_the_target_and_reachable_beyond_it() {
        let c = CohortDistribution::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 5000;
        let (mut short, mut feasible, mut feasible_habituated) = ([0; 2], [0; 2], [0; 2]);
        for _ in 0..n {
            let t = c.draw(&mut rng);
            let f = t.preferred_stride_hz;
            for (i, factor) in [1.2, 0.8].into_iter().enumerate() {
                let target = factor * f;
                let settled = t.steady_state_hz(f, target, 1.0);
                if (settled - target).abs() > 0.01 * target {
                    short[i] += 1;
                }
                let bound = if factor > 1.0 { 1.35 * f } else { 0.65 * f };
                let best = t.steady_state_hz(f, bound, 1.0);
                if (best - target).abs() <= 0.01 * target || (best - target) * (factor - 1.0) > 0.0
                {
                    feasible[i] += 1;
                }
                let best_h = t.steady_state_hz(f, bound, 0.9);
                if (best_h - target).abs() <= 0.01 * target
                    || (best_h - target) * (factor - 1.0) > 0.0
                {
                    feasible_habituated[i] += 1;
                }
            }
        }
        for i in 0..2 {
            let frac = |k: i32| k as f64 / n as f64;
            assert!(frac(short[i]) > 0.95, "short {i}: {}", frac(short[i]));
            assert!(
                frac(feasible[i]) > 0.97,
                "feasible {i}: {}",
                frac(feasible[i])
            );
            assert!(
                frac(feasible_habituated[i]) > 0.9,
                "feasible at h = 0.9 {i}: {}",
                frac(feasible_habituated[i])
            );
        }
    }

    #[test]
    fn steady_state_and_its_inverse_agree() {
        let t = CohortDistribution::default().typical();
        let f = t.preferred_stride_hz;
        for target in [0.8 * f, 0.9 * f, f, 1.1 * f, 1.2 * f] {
            let cue = t.cue_for_steady_state_hz(f, target, 0.95).unwrap();
            assert!((t.steady_state_hz(f, cue, 0.95) - target).abs() < 1e-9);
        }
        assert!((t.steady_state_hz(f, f, 0.5) - f).abs() < 1e-12);
    }

    #[test]
    fn distributions_sample_as_documented_and_bad_ones_are_rejected() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let n = 20_000;
        let d = Dist::Normal {
            mean: 1.0,
            sd: 0.1,
            min: 0.9,
            max: 2.0,
        };
        let xs: Vec<f64> = (0..n).map(|_| d.sample(&mut rng)).collect();
        assert!(xs.iter().all(|&x| (0.9..=2.0).contains(&x)));
        // Normal truncated at −1 SD: mean = 1 + 0.1·φ(−1)/(1 − Φ(−1)) = 1.0288.
        let m = xs.iter().sum::<f64>() / n as f64;
        assert!((m - 1.0288).abs() < 0.003, "{m}");
        let ln = Dist::LogNormal {
            median: 10.0,
            sigma: 1.0,
            min: 0.0,
            max: 1e9,
        };
        let mut ys: Vec<f64> = (0..n).map(|_| ln.sample(&mut rng)).collect();
        ys.sort_by(f64::total_cmp);
        assert!((ys[n / 2] - 10.0).abs() < 0.4, "median {}", ys[n / 2]);
        assert_eq!(Dist::Fixed { value: 3.0 }.sample(&mut rng), 3.0);

        for bad in [
            Dist::Normal {
                mean: 1.0,
                sd: -0.1,
                min: 0.0,
                max: 2.0,
            },
            Dist::Uniform { min: 2.0, max: 1.0 },
            Dist::LogNormal {
                median: 0.0,
                sigma: 1.0,
                min: 0.0,
                max: 1.0,
            },
            Dist::Fixed { value: f64::NAN },
        ] {
            assert!(bad.validate("x").is_err(), "{bad:?}");
        }
        let c = CohortDistribution {
            follow_fraction: Dist::Fixed { value: 1.5 },
            ..Default::default()
        };
        assert!(matches!(
            c.validate(),
            Err(SimError::InvalidTrait {
                field: "follow_fraction",
                ..
            })
        ));
    }

    #[test]
    fn demographics_look_like_the_papers_cohort() {
        let c = CohortDistribution::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 4000;
        let d: Vec<Demographics> = (0..n).map(|_| c.draw_demographics(&mut rng)).collect();
        let mean = |f: &dyn Fn(&Demographics) -> f64| d.iter().map(f).sum::<f64>() / n as f64;
        assert!((mean(&|x| x.age_years) - 26.1).abs() < 0.5);
        assert!((mean(&|x| x.height_cm) - 174.5).abs() < 0.8);
        assert!((mean(&|x| x.mass_kg) - 70.9).abs() < 1.2);
        let female = d.iter().filter(|x| x.sex == Sex::Female).count() as f64 / n as f64;
        assert!((female - 0.2).abs() < 0.03);
    }

    #[test]
    fn traits_and_cohorts_round_trip_through_json() {
        let c = CohortDistribution::slower_variable();
        let t = c.draw(&mut ChaCha8Rng::seed_from_u64(6));
        // serde_json's default float parsing may be off by one ulp: compare to 1e-12 relative.
        fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
            use serde_json::Value as V;
            match (a, b) {
                (V::Number(x), V::Number(y)) => {
                    let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                    (x - y).abs() <= 1e-12 * x.abs().max(y.abs())
                }
                (V::Object(x), V::Object(y)) => {
                    x.len() == y.len()
                        && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
                }
                _ => a == b,
            }
        }
        let tv = serde_json::to_value(t).unwrap();
        let back: ParticipantTraits = serde_json::from_str(&tv.to_string()).unwrap();
        assert!(close(&tv, &serde_json::to_value(back).unwrap()));
        let cv = serde_json::to_value(&c).unwrap();
        let back: CohortDistribution = serde_json::from_str(&cv.to_string()).unwrap();
        assert!(close(&cv, &serde_json::to_value(&back).unwrap()));
        assert_eq!(back.name, c.name);
    }
}
