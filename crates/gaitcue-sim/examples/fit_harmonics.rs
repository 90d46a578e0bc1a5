//! Fit the thigh gyroscope waveform used by the simulator to the real TUM recordings, and print the
//! tables that `src/waveform.rs` commits as constants.
//!
//! ```text
//! cargo run -p gaitcue-sim --example fit_harmonics [-- <shared/data dir>]
//! ```
//!
//! For each of walk_4 and walk_6 (treadmill, probably 4 and 6 km/h), left and right thigh: the stride
//! phase runs linearly from 0 to 1 between consecutive `foot_midswing_peak` events of the same leg
//! (`*_derived_events.csv`, filtered by `side` and `event`); `gyr_x` (deg/s) is fitted by least squares
//! with an M = 7 Fourier series of that phase; the coefficients are divided by the fundamental's
//! amplitude; the four normalised series are averaged coefficient by coefficient and renormalised to a
//! unit fundamental. It also prints the amplitude-vs-cadence law, the stride-to-stride shape jitter and
//! the residual beyond harmonic 7 (the "motion noise" of the simulator).

use gaitcue_sim::fit::{self, FourierFit};
use std::f64::consts::TAU;
use std::path::PathBuf;

const M: usize = 7;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir: PathBuf = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(fit::default_data_dir()));
    let mut fits = Vec::new();
    let mut a1_by_walk = [Vec::new(), Vec::new()];
    let mut hz_by_walk = [Vec::new(), Vec::new()];
    let mut jitter = Vec::new();
    let mut a1_cv = Vec::new();
    let mut resid_frac = Vec::new();
    let mut acf_sum = [0.0f64; 8];

    println!("Per recording (gyr_x, M = {M}; amplitudes relative to the fundamental):");
    println!(
        "{:<13} {:>7} {:>8} {:>6} {:>7}  A2..A7 / A1",
        "recording", "f (Hz)", "A1 deg/s", "R²", "rms"
    );
    for (wi, (walk, side)) in fit::TUM_THIGH_RECORDINGS.iter().enumerate() {
        let (imu_rel, ev_rel) = fit::tum_thigh_files(walk, side);
        let imu = fit::parse_imu_csv(&std::fs::read_to_string(dir.join(&imu_rel))?)?;
        let events = fit::parse_events_csv(
            &std::fs::read_to_string(dir.join(&ev_rel))?,
            side,
            fit::TUM_STRIDE_EVENT,
        )?;
        let y = imu.projected([1.0, 0.0, 0.0]);
        let f = fit::fit_fourier(&imu.t_s, &y, &events, M)?;
        let hz = fit::stride_hz_from_events(&events);
        let rel: Vec<String> = (2..=M)
            .map(|m| format!("{:.3}", f.amplitude(m) / f.amplitude(1)))
            .collect();
        println!(
            "{:<13} {:>7.4} {:>8.1} {:>6.3} {:>7.1}  {}",
            format!("{walk}_{side}"),
            hz,
            f.amplitude(1),
            f.r_squared,
            f.rms_residual,
            rel.join(" ")
        );
        a1_by_walk[wi / 2].push(f.amplitude(1));
        fits.push(f.clone());
        hz_by_walk[wi / 2].push(hz);

        // Stride by stride: how much the shape varies, and what is left beyond harmonic 7.
        let mut stride_a1 = Vec::new();
        let mut stride_coefs: Vec<Vec<f64>> = Vec::new();
        let mut resid = Vec::new();
        for w in events.windows(2) {
            let Ok(sf) = fit::fit_fourier(&imu.t_s, &y, w, M) else {
                continue;
            };
            stride_a1.push(sf.amplitude(1));
            let mut c = Vec::new();
            for m in 1..=M {
                c.push(sf.sin[m] / f.amplitude(1));
                c.push(sf.cos[m] / f.amplitude(1));
            }
            stride_coefs.push(c);
            for (&t, &v) in imu.t_s.iter().zip(&y) {
                if let Some(ph) = fit::stride_phase(t, w) {
                    resid.push(v - sf.eval(ph * TAU));
                }
            }
        }
        let (mean_a1, sd_a1) = mean_sd(&stride_a1);
        a1_cv.push(sd_a1 / mean_a1);
        let ncoef = stride_coefs[0].len();
        let sds: Vec<f64> = (0..ncoef)
            .map(|j| mean_sd(&stride_coefs.iter().map(|c| c[j]).collect::<Vec<_>>()).1)
            .collect();
        jitter.push(sds.iter().sum::<f64>() / ncoef as f64);
        let (rm, rsd) = mean_sd(&resid);
        resid_frac.push(rsd / f.amplitude(1));
        let var: f64 = resid.iter().map(|r| (r - rm).powi(2)).sum();
        for (k, a) in acf_sum.iter_mut().enumerate() {
            let c: f64 = resid
                .iter()
                .zip(resid.iter().skip(k))
                .map(|(a, b)| (a - rm) * (b - rm))
                .sum();
            *a += c / var / 4.0;
        }
    }

    let mean = fit::average_normalised(&fits)?;
    println!("\nMean normalised waveform (phase 0 = foot mid-swing peak of the same leg):");
    print_table(&mean);

    // Amplitude law A1 ∝ f^γ through the two speeds.
    let a4 = geo_mean(&a1_by_walk[0]);
    let a6 = geo_mean(&a1_by_walk[1]);
    let f4 = geo_mean(&hz_by_walk[0]);
    let f6 = geo_mean(&hz_by_walk[1]);
    let gamma = (a6 / a4).ln() / (f6 / f4).ln();
    println!(
        "\nAmplitude of the fundamental vs stride frequency (geometric means of left and right):"
    );
    println!(
        "  walk_4: f = {f4:.4} Hz, A1 = {a4:.2} deg/s; walk_6: f = {f6:.4} Hz, A1 = {a6:.2} deg/s"
    );
    println!(
        "  A1 = A_ref·(f/f_ref)^γ with f_ref = {:.4} Hz, A_ref = {:.2} deg/s, γ = {gamma:.3}",
        (f4 * f6).sqrt(),
        (a4 * a6).sqrt()
    );

    println!("\nStride to stride (per-stride M = {M} fits):");
    println!(
        "  fundamental amplitude CV: {}",
        a1_cv
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "  mean SD of a coefficient / A1 (shape jitter): {}",
        jitter
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "  residual beyond harmonic {M}, RMS / A1: {}",
        resid_frac
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "  residual autocorrelation at lags 0..7 (10 ms): {}",
        acf_sum
            .iter()
            .map(|v| format!("{v:.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    // A damped cosine ρ_k ≈ r^k·cos(kθ) (the autocorrelation of a narrow-band AR(2) resonance), fitted
    // to lags 1..7 by grid search: centre f0 = θ·fs/2π, bandwidth = −ln(r)·fs/π.
    let fs = 100.0;
    let mut best = (f64::INFINITY, 0.0, 0.0);
    for i in 0..=320 {
        let f0 = 4.0 + 0.05 * i as f64;
        for j in 0..=290 {
            let bw = 0.5 + 0.05 * j as f64;
            let r = (-std::f64::consts::PI * bw / fs).exp();
            let th = TAU * f0 / fs;
            let e: f64 = (1..8)
                .map(|k| (acf_sum[k] - r.powi(k as i32) * (k as f64 * th).cos()).powi(2))
                .sum();
            if e < best.0 {
                best = (e, f0, bw);
            }
        }
    }
    println!(
        "  damped-cosine fit of that autocorrelation: centre {:.2} Hz, bandwidth {:.2} Hz",
        best.1, best.2
    );
    Ok(())
}

fn print_table(f: &FourierFit) {
    println!("  offset a0/A1 = {:+.4}", f.offset);
    println!(
        "  {:>2} {:>9} {:>9} {:>9} {:>10}",
        "m", "sin_m", "cos_m", "A_m/A1", "phase deg"
    );
    for m in 1..=f.harmonics() {
        println!(
            "  {:>2} {:>+9.4} {:>+9.4} {:>9.4} {:>+10.1}",
            m,
            f.sin[m],
            f.cos[m],
            f.amplitude(m),
            f.cos[m].atan2(f.sin[m]).to_degrees()
        );
    }
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("\n  pub const THIGH_OFFSET: f64 = {:.4};", f.offset);
    println!(
        "  pub const THIGH_SIN: [f64; {}] = [{}];",
        f.sin.len(),
        fmt(&f.sin)
    );
    println!(
        "  pub const THIGH_COS: [f64; {}] = [{}];",
        f.cos.len(),
        fmt(&f.cos)
    );
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

fn geo_mean(v: &[f64]) -> f64 {
    (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp()
}
