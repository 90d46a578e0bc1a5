//! The synthetic thigh gyroscope waveform: a Fourier series of the stride phase fitted to real thigh
//! recordings, an amplitude that grows with cadence, and a band-limited "motion noise" for what the
//! series leaves out.
//!
//! # How the constants were fitted
//! `cargo run -p gaitcue-sim --example fit_harmonics` (source `examples/fit_harmonics.rs`; the
//! `fitted_constants_match_the_data` test below repeats it) on `shared/data/tum_thigh_shank_foot`:
//! walk_4 and walk_6 (one person on a treadmill, probably 4 and 6 km/h), left and right **thigh**,
//! axis `gyr_x` in deg/s (the sagittal axis; it has the same sign on both legs, whereas the
//! `sagittal_pc1` vectors in `ground_truth.json` point opposite ways on the two legs). Stride phase runs
//! linearly from 0 to 1 between consecutive `foot_midswing_peak` events of the same leg
//! (`*_derived_events.csv` filtered by `side` and `event`), so phase 0 is the mid-swing of the
//! instrumented leg. Each recording is fitted by least squares with M = 7 harmonics (all 100 Hz samples
//! between the first and the last event: 55–57 strides each, R² 0.93–0.96), divided by its fundamental's
//! amplitude, and the four normalised series are averaged coefficient by coefficient (sin and cos parts),
//! then renormalised so the mean fundamental has amplitude exactly 1.
//!
//! Per recording (A_m / A1):
//! ```text
//! recording      f (Hz) A1 deg/s     R²     rms  A2..A7 / A1
//! walk_4_left    0.8546     90.0  0.958    17.7  0.701 0.462 0.079 0.143 0.178 0.050
//! walk_4_right   0.8545    100.6  0.958    18.6  0.594 0.432 0.093 0.124 0.067 0.044
//! walk_6_left    1.0092    138.9  0.932    31.8  0.532 0.322 0.180 0.110 0.070 0.054
//! walk_6_right   1.0094    148.1  0.955    26.1  0.416 0.304 0.135 0.103 0.094 0.037
//! ```
//! Mean normalised waveform y(φ) = a₀ + Σ aₘ sin(mφ) + bₘ cos(mφ):
//! ```text
//!  m     sin_m     cos_m    A_m/A1  phase deg (of aₘ sin + bₘ cos = A sin(mφ + phase))
//!  0   (a₀ = -0.0111)
//!  1   +0.8122   -0.5834    1.0000      -35.7
//!  2   +0.2425   +0.5051    0.5603      +64.4
//!  3   -0.0377   +0.3760    0.3779      +95.7
//!  4   +0.1211   -0.0033    0.1212       -1.6
//!  5   +0.1075   -0.0280    0.1111      -14.6
//!  6   +0.0800   +0.0588    0.0993      +36.3
//!  7   +0.0040   +0.0057    0.0070      +55.0
//! ```
//! Harmonics 5–7 have phases that differ between recordings, so their averages shrink (harmonic 7
//! almost cancels): this is the mean waveform, not the mean spectrum.
//!
//! # Amplitude law
//! The fundamental grows from 95.1 deg/s at 0.8545 Hz (walk_4) to 143.4 deg/s at 1.0093 Hz (walk_6),
//! geometric means of the two legs: A1 = A_ref·(f/f_ref)^γ with f_ref = 0.9287 Hz, A_ref = 116.81 deg/s,
//! γ = 2.467. That γ mixes a faster cadence with longer strides (the treadmill sped up by 50 %). Walking
//! to a metronome changes cadence first; at an unchanged thigh excursion the angular velocity would only
//! grow as f¹. Each simulated person therefore gets an exponent between 1 and 2.47
//! ([`crate::ParticipantTraits::amplitude_cadence_exponent`]) and an amplitude scale for body size and
//! sensor placement ([`crate::ParticipantTraits::gyro_amplitude_scale`]).
//!
//! # What the series leaves out
//! Per-stride M = 7 fits show the shape varying from stride to stride (SD of a coefficient ≈ 0.03·A1,
//! fundamental amplitude CV 2.3–3.6 %) and a residual beyond harmonic 7 of 15–21 % of A1 (RMS), whose
//! autocorrelation is a damped cosine with centre 9.55 Hz and bandwidth 2.9 Hz (heel-strike and
//! swing-phase content). The simulator reproduces both: per-stride coefficient jitter
//! ([`crate::ParticipantTraits::stride_shape_jitter_frac`]) and an AR(2) resonance ([`MotionNoise`],
//! [`crate::ParticipantTraits::motion_noise_frac`]), on top of white sensor noise.

use std::f64::consts::{PI, TAU};

/// Sampling rate of the simulated IMU (Hz): the paper's Cometa WaveTrack rate.
pub const SAMPLE_RATE_HZ: f64 = 285.0;

/// Number of harmonics of the fitted waveform (M).
pub const HARMONICS: usize = 7;

/// Constant term a₀ of the normalised thigh waveform (units of the fundamental's amplitude).
pub const THIGH_OFFSET: f64 = -0.0111;

/// sin coefficients aₘ, m = 0..=7, of the normalised thigh waveform (see the module doc).
pub const THIGH_SIN: [f64; HARMONICS + 1] = [
    0.0000, 0.8122, 0.2425, -0.0377, 0.1211, 0.1075, 0.0800, 0.0040,
];

/// cos coefficients bₘ, m = 0..=7, of the normalised thigh waveform (see the module doc).
pub const THIGH_COS: [f64; HARMONICS + 1] = [
    0.0000, -0.5834, 0.5051, 0.3760, -0.0033, -0.0280, 0.0588, 0.0057,
];

/// Reference stride frequency of the amplitude law (Hz): geometric mean of walk_4 and walk_6.
pub const REFERENCE_STRIDE_HZ: f64 = 0.9287;

/// Fundamental amplitude at [`REFERENCE_STRIDE_HZ`] (deg/s), geometric mean of the four recordings.
pub const REFERENCE_FUNDAMENTAL_DEG_S: f64 = 116.81;

/// Exponent γ of A1 ∝ f^γ between walk_4 and walk_6 (speed change: cadence and stride length).
pub const FITTED_AMPLITUDE_EXPONENT: f64 = 2.467;

/// Centre frequency of the motion-noise resonance (Hz), from the residual beyond harmonic 7.
pub const MOTION_NOISE_CENTRE_HZ: f64 = 9.55;

/// Bandwidth of the motion-noise resonance (Hz), from the same residual.
pub const MOTION_NOISE_BANDWIDTH_HZ: f64 = 2.9;

/// The mean normalised thigh waveform at stride phase `phase_frac` (0 = mid-swing, 1 = next mid-swing).
pub fn thigh_shape(phase_frac: f64) -> f64 {
    series(&THIGH_SIN, &THIGH_COS, THIGH_OFFSET, phase_frac * TAU)
}

/// Amplitude of the fundamental (deg/s) for a person walking at `stride_hz`:
/// `amplitude_scale · A_ref · (stride_hz / f_ref)^exponent`.
pub fn fundamental_amplitude_deg_s(stride_hz: f64, amplitude_scale: f64, exponent: f64) -> f64 {
    amplitude_scale
        * REFERENCE_FUNDAMENTAL_DEG_S
        * (stride_hz.max(0.0) / REFERENCE_STRIDE_HZ).powf(exponent)
}

/// y = offset + Σ sin[m]·sin(mφ) + cos[m]·cos(mφ), with one `sin_cos` and the angle-addition recurrence.
#[inline]
pub(crate) fn series(
    sin: &[f64; HARMONICS + 1],
    cos: &[f64; HARMONICS + 1],
    offset: f64,
    phi: f64,
) -> f64 {
    let (s1, c1) = phi.sin_cos();
    let (mut s, mut c) = (s1, c1);
    let mut y = offset + sin[1] * s + cos[1] * c;
    for m in 2..=HARMONICS {
        let s_next = s * c1 + c * s1;
        c = c * c1 - s * s1;
        s = s_next;
        y += sin[m] * s + cos[m] * c;
    }
    y
}

/// Band-limited noise with unit variance: an AR(2) resonance x ← 2r·cosθ·x₁ − r²·x₂ + g·e,
/// r = exp(−π·bandwidth/fs), θ = 2π·centre/fs, g chosen for unit stationary variance.
/// Stands in for the thigh signal's content beyond harmonic 7 (see the module doc).
#[derive(Debug, Clone, Copy)]
pub struct MotionNoise {
    a1: f64,
    a2: f64,
    gain: f64,
    x1: f64,
    x2: f64,
}

impl MotionNoise {
    /// A resonance at `centre_hz` with `bandwidth_hz`, sampled at `sample_rate_hz`.
    pub fn new(sample_rate_hz: f64, centre_hz: f64, bandwidth_hz: f64) -> Self {
        let r = (-PI * bandwidth_hz / sample_rate_hz).exp();
        let theta = TAU * centre_hz / sample_rate_hz;
        let a1 = 2.0 * r * theta.cos();
        let a2 = -r * r;
        // Stationary variance of x = a1 x₁ + a2 x₂ + e with unit-variance e.
        let var = (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2).powi(2) - a1 * a1));
        MotionNoise {
            a1,
            a2,
            gain: 1.0 / var.sqrt(),
            x1: 0.0,
            x2: 0.0,
        }
    }

    /// The fitted resonance at the simulator's rate.
    pub fn fitted() -> Self {
        Self::new(
            SAMPLE_RATE_HZ,
            MOTION_NOISE_CENTRE_HZ,
            MOTION_NOISE_BANDWIDTH_HZ,
        )
    }

    /// Start the process in its stationary state from two independent standard normals `z1`, `z2`
    /// (approximately: the lag-1 correlation is imposed, higher lags follow).
    pub fn start(&mut self, z1: f64, z2: f64) {
        let rho1 = self.a1 / (1.0 - self.a2);
        self.x1 = z1;
        self.x2 = rho1 * z1 + (1.0 - rho1 * rho1).max(0.0).sqrt() * z2;
    }

    /// Next value, driven by a standard normal `white`.
    #[inline]
    pub fn step(&mut self, white: f64) -> f64 {
        let x = self.a1 * self.x1 + self.a2 * self.x2 + self.gain * white;
        self.x2 = self.x1;
        self.x1 = x;
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn committed_waveform_has_unit_fundamental() {
        assert!((THIGH_SIN[1].hypot(THIGH_COS[1]) - 1.0).abs() < 1e-4);
        assert_eq!(THIGH_SIN[0], 0.0);
        assert_eq!(THIGH_COS[0], 0.0);
    }

    #[test]
    fn series_matches_direct_evaluation() {
        for i in 0..50 {
            let p = i as f64 / 50.0;
            let direct: f64 = THIGH_OFFSET
                + (1..=HARMONICS)
                    .map(|m| {
                        let (s, c) = (m as f64 * p * TAU).sin_cos();
                        THIGH_SIN[m] * s + THIGH_COS[m] * c
                    })
                    .sum::<f64>();
            assert!((thigh_shape(p) - direct).abs() < 1e-12);
        }
    }

    #[test]
    fn amplitude_law_passes_through_the_reference() {
        let a = fundamental_amplitude_deg_s(REFERENCE_STRIDE_HZ, 1.0, 2.0);
        assert!((a - REFERENCE_FUNDAMENTAL_DEG_S).abs() < 1e-9);
        let faster = fundamental_amplitude_deg_s(1.1 * REFERENCE_STRIDE_HZ, 1.0, 1.0);
        assert!((faster / REFERENCE_FUNDAMENTAL_DEG_S - 1.1).abs() < 1e-12);
    }

    #[test]
    fn motion_noise_has_unit_variance_and_rings_near_its_centre() {
        let mut n = MotionNoise::fitted();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        n.start(
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        );
        let xs: Vec<f64> = (0..400_000)
            .map(|_| n.step(StandardNormal.sample(&mut rng)))
            .collect();
        let var = xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64;
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
        // Half a period of 9.55 Hz at 285 Hz is ~15 samples: strongly negative correlation there.
        let lag = (SAMPLE_RATE_HZ / MOTION_NOISE_CENTRE_HZ / 2.0).round() as usize;
        let c: f64 = xs.iter().zip(&xs[lag..]).map(|(a, b)| a * b).sum::<f64>()
            / (xs.len() - lag) as f64
            / var;
        assert!(c < -0.5, "lag-{lag} correlation {c}");
    }

    /// Re-fit the waveform from the real recordings exactly as `examples/fit_harmonics.rs` does and check
    /// the committed constants. Set `GAITCUE_SKIP_DATA_TESTS=1` where `shared/data` is not available.
    #[test]
    fn fitted_constants_match_the_data() {
        let dir = std::path::Path::new(fit::default_data_dir());
        if std::env::var_os("GAITCUE_SKIP_DATA_TESTS").is_some() {
            eprintln!("skipped: GAITCUE_SKIP_DATA_TESTS is set");
            return;
        }
        assert!(
            dir.is_dir(),
            "{} not found (set GAITCUE_SKIP_DATA_TESTS=1 to skip)",
            dir.display()
        );
        let mut fits = Vec::new();
        let mut a1 = Vec::new();
        let mut hz = Vec::new();
        for (walk, side) in fit::TUM_THIGH_RECORDINGS {
            let (imu, ev) = fit::tum_thigh_files(walk, side);
            let imu = std::fs::read_to_string(dir.join(imu)).unwrap();
            let ev = std::fs::read_to_string(dir.join(ev)).unwrap();
            let f = fit::fit_thigh_gyr_x(&imu, &ev, side, HARMONICS).unwrap();
            assert!(f.r_squared > 0.9, "{walk}_{side}: R² {}", f.r_squared);
            a1.push(f.amplitude(1));
            let events = fit::parse_events_csv(&ev, side, fit::TUM_STRIDE_EVENT).unwrap();
            hz.push(fit::stride_hz_from_events(&events));
            fits.push(f);
        }
        let mean = fit::average_normalised(&fits).unwrap();
        let tol = 1e-3;
        assert!(
            (mean.offset - THIGH_OFFSET).abs() < tol,
            "offset {}",
            mean.offset
        );
        for m in 1..=HARMONICS {
            assert!(
                (mean.sin[m] - THIGH_SIN[m]).abs() < tol,
                "sin {m}: fitted {} committed {}",
                mean.sin[m],
                THIGH_SIN[m]
            );
            assert!(
                (mean.cos[m] - THIGH_COS[m]).abs() < tol,
                "cos {m}: fitted {} committed {}",
                mean.cos[m],
                THIGH_COS[m]
            );
        }
        let g = |v: &[f64]| (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp();
        let (a4, a6, f4, f6) = (g(&a1[0..2]), g(&a1[2..4]), g(&hz[0..2]), g(&hz[2..4]));
        let gamma = (a6 / a4).ln() / (f6 / f4).ln();
        assert!(
            (gamma - FITTED_AMPLITUDE_EXPONENT).abs() < 2e-3,
            "γ {gamma}"
        );
        assert!(((f4 * f6).sqrt() - REFERENCE_STRIDE_HZ).abs() < 1e-4);
        assert!(((a4 * a6).sqrt() - REFERENCE_FUNDAMENTAL_DEG_S).abs() < 0.01);
    }
}
