//! Fitting the thigh waveform to real recordings: CSV parsing and the least-squares Fourier fit behind
//! the constants in [`crate::waveform`].
//!
//! Pure functions on text and slices (no file access): `examples/fit_harmonics.rs` and the waveform test
//! read the files and call these, so the committed constants can always be re-derived and checked.
//!
//! Stride phase comes from gait events, not from the thigh signal itself: between two consecutive events
//! of the same leg the phase runs linearly from 0 to 1. That keeps the fit independent of the signal it
//! describes (the events are the foot gyroscope's mid-swing peaks, see `shared/data/README.md`).

use crate::error::SimError;
use std::f64::consts::TAU;

/// The shared data folder as seen from this crate's manifest (the workspace sits beside `shared/`).
/// Only a path: nothing here reads it.
pub fn default_data_dir() -> &'static str {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data")
}

/// The thigh recordings the waveform is fitted to: (walk, side).
pub const TUM_THIGH_RECORDINGS: [(&str, &str); 4] = [
    ("walk_4", "left"),
    ("walk_4", "right"),
    ("walk_6", "left"),
    ("walk_6", "right"),
];

/// The event that defines stride phase 0 in the TUM events files.
pub const TUM_STRIDE_EVENT: &str = "foot_midswing_peak";

/// Paths, relative to the data folder, of the thigh IMU file and the events file of one recording.
pub fn tum_thigh_files(walk: &str, side: &str) -> (String, String) {
    (
        format!("tum_thigh_shank_foot/{walk}_{side}_thigh_imu_100hz.csv"),
        format!("tum_thigh_shank_foot/{walk}_{side}_derived_events.csv"),
    )
}

/// Stride frequency from one leg's events: (events − 1) / (last − first), as the data README defines it.
pub fn stride_hz_from_events(events: &[f64]) -> f64 {
    if events.len() < 2 {
        return f64::NAN;
    }
    (events.len() - 1) as f64 / (events[events.len() - 1] - events[0])
}

/// The fit of one TUM recording exactly as the committed constants were made: `gyr_x` of the thigh,
/// phase from the same leg's `foot_midswing_peak` events, `harmonics` terms.
pub fn fit_thigh_gyr_x(
    imu_csv: &str,
    events_csv: &str,
    side: &str,
    harmonics: usize,
) -> Result<FourierFit, SimError> {
    let imu = parse_imu_csv(imu_csv)?;
    let events = parse_events_csv(events_csv, side, TUM_STRIDE_EVENT)?;
    fit_fourier(
        &imu.t_s,
        &imu.projected([1.0, 0.0, 0.0]),
        &events,
        harmonics,
    )
}

/// One IMU file: `t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z` (gyro in deg/s).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImuRecording {
    /// Sample times (s).
    pub t_s: Vec<f64>,
    /// Gyroscope (x, y, z) in deg/s, one row per sample.
    pub gyr_deg_s: Vec<[f64; 3]>,
}

impl ImuRecording {
    /// The gyroscope projected on a sensor-frame axis (e.g. `[1, 0, 0]` for `gyr_x`, or a principal
    /// component from `ground_truth.json`).
    pub fn projected(&self, axis: [f64; 3]) -> Vec<f64> {
        self.gyr_deg_s
            .iter()
            .map(|g| g[0] * axis[0] + g[1] * axis[1] + g[2] * axis[2])
            .collect()
    }
}

fn parse_f64(field: Option<&str>, line: usize) -> Result<f64, SimError> {
    let s = field.ok_or_else(|| SimError::Parse {
        line,
        why: "missing column".into(),
    })?;
    s.trim().parse::<f64>().map_err(|e| SimError::Parse {
        line,
        why: format!("`{s}` is not a number ({e})"),
    })
}

/// Parse an IMU CSV with the header `t_s,gyr_x,gyr_y,gyr_z,...`.
pub fn parse_imu_csv(text: &str) -> Result<ImuRecording, SimError> {
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or(SimError::Parse {
        line: 1,
        why: "empty file".into(),
    })?;
    if !header.starts_with("t_s,gyr_x,gyr_y,gyr_z") {
        return Err(SimError::Parse {
            line: 1,
            why: format!("unexpected header `{header}`"),
        });
    }
    let mut rec = ImuRecording::default();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let mut f = line.split(',');
        let t = parse_f64(f.next(), i + 1)?;
        let gx = parse_f64(f.next(), i + 1)?;
        let gy = parse_f64(f.next(), i + 1)?;
        let gz = parse_f64(f.next(), i + 1)?;
        rec.t_s.push(t);
        rec.gyr_deg_s.push([gx, gy, gz]);
    }
    Ok(rec)
}

/// Parse a `side,event,t_s` events CSV, keeping the rows of `side` (e.g. `left`) and `event`
/// (e.g. `foot_midswing_peak`). The files list both legs and a cross-check event, so both filters are
/// needed. Returned times are sorted.
pub fn parse_events_csv(text: &str, side: &str, event: &str) -> Result<Vec<f64>, SimError> {
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or(SimError::Parse {
        line: 1,
        why: "empty file".into(),
    })?;
    if header.trim() != "side,event,t_s" {
        return Err(SimError::Parse {
            line: 1,
            why: format!("unexpected header `{header}`"),
        });
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let mut f = line.split(',');
        let s = f.next().unwrap_or("").trim();
        let e = f.next().unwrap_or("").trim();
        if s == side && e == event {
            out.push(parse_f64(f.next(), i + 1)?);
        }
    }
    out.sort_by(f64::total_cmp);
    Ok(out)
}

/// Stride phase (fraction of a stride in `[0, 1)`) at `t_s`, linear between the surrounding events;
/// `None` outside `[events[0], events[last])`.
pub fn stride_phase(t_s: f64, events: &[f64]) -> Option<f64> {
    if events.len() < 2 || t_s < events[0] || t_s >= events[events.len() - 1] {
        return None;
    }
    // Index of the last event at or before t.
    let i = events.partition_point(|&e| e <= t_s) - 1;
    let (a, b) = (events[i], events[i + 1]);
    if b <= a {
        return None;
    }
    Some((t_s - a) / (b - a))
}

/// A Fourier series of the stride phase φ (rad): y(φ) = a₀ + Σₘ aₘ sin(mφ) + bₘ cos(mφ).
#[derive(Debug, Clone, PartialEq)]
pub struct FourierFit {
    /// Constant term a₀ (signal units).
    pub offset: f64,
    /// `sin[m]` = aₘ for m = 0..=M (`sin[0]` is always 0).
    pub sin: Vec<f64>,
    /// `cos[m]` = bₘ for m = 0..=M (`cos[0]` is always 0; the constant is `offset`).
    pub cos: Vec<f64>,
    /// Samples used.
    pub n_samples: usize,
    /// Root-mean-square residual (signal units).
    pub rms_residual: f64,
    /// Fraction of the variance explained.
    pub r_squared: f64,
}

impl FourierFit {
    /// Number of harmonics M.
    pub fn harmonics(&self) -> usize {
        self.sin.len() - 1
    }

    /// Amplitude √(aₘ² + bₘ²) of harmonic m ≥ 1.
    pub fn amplitude(&self, m: usize) -> f64 {
        self.sin[m].hypot(self.cos[m])
    }

    /// The series at phase `phase_rad`.
    pub fn eval(&self, phase_rad: f64) -> f64 {
        let mut y = self.offset;
        for m in 1..self.sin.len() {
            let (s, c) = (m as f64 * phase_rad).sin_cos();
            y += self.sin[m] * s + self.cos[m] * c;
        }
        y
    }

    /// The same series divided by the fundamental's amplitude (so harmonic 1 has amplitude 1).
    pub fn normalised(&self) -> FourierFit {
        let a1 = self.amplitude(1);
        FourierFit {
            offset: self.offset / a1,
            sin: self.sin.iter().map(|v| v / a1).collect(),
            cos: self.cos.iter().map(|v| v / a1).collect(),
            n_samples: self.n_samples,
            rms_residual: self.rms_residual / a1,
            r_squared: self.r_squared,
        }
    }
}

/// Least-squares fit of an `harmonics`-term Fourier series of the event-defined stride phase to `y`.
///
/// Only samples inside `[events[0], events[last])` are used. The normal equations (2M+1 unknowns) are
/// solved by Gaussian elimination with partial pivoting; with phases covering many strides they are
/// well conditioned (the basis is nearly orthogonal).
pub fn fit_fourier(
    t_s: &[f64],
    y: &[f64],
    events: &[f64],
    harmonics: usize,
) -> Result<FourierFit, SimError> {
    if t_s.len() != y.len() {
        return Err(SimError::Fit("t_s and y differ in length"));
    }
    if events.len() < 2 {
        return Err(SimError::Fit("need at least two events (one stride)"));
    }
    if harmonics == 0 {
        return Err(SimError::Fit("need at least one harmonic"));
    }
    let p = 2 * harmonics + 1;
    let mut ata = vec![0.0; p * p];
    let mut aty = vec![0.0; p];
    let mut row = vec![0.0; p];
    let mut n = 0usize;
    let (mut sum_y, mut sum_yy) = (0.0, 0.0);
    for (&t, &v) in t_s.iter().zip(y) {
        let Some(ph) = stride_phase(t, events) else {
            continue;
        };
        if !v.is_finite() {
            continue;
        }
        basis(ph * TAU, harmonics, &mut row);
        for i in 0..p {
            aty[i] += row[i] * v;
            for j in 0..p {
                ata[i * p + j] += row[i] * row[j];
            }
        }
        sum_y += v;
        sum_yy += v * v;
        n += 1;
    }
    if n < 2 * p {
        return Err(SimError::Fit("too few samples inside the events"));
    }
    let coef = solve(&mut ata, &mut aty, p).ok_or(SimError::Fit("singular normal equations"))?;
    let mut sin = vec![0.0; harmonics + 1];
    let mut cos = vec![0.0; harmonics + 1];
    for m in 1..=harmonics {
        sin[m] = coef[2 * m - 1];
        cos[m] = coef[2 * m];
    }
    let mut fit = FourierFit {
        offset: coef[0],
        sin,
        cos,
        n_samples: n,
        rms_residual: 0.0,
        r_squared: 0.0,
    };
    let mut sse = 0.0;
    for (&t, &v) in t_s.iter().zip(y) {
        if let Some(ph) = stride_phase(t, events) {
            if v.is_finite() {
                let r = v - fit.eval(ph * TAU);
                sse += r * r;
            }
        }
    }
    let nf = n as f64;
    let var = sum_yy / nf - (sum_y / nf).powi(2);
    fit.rms_residual = (sse / nf).sqrt();
    fit.r_squared = 1.0 - (sse / nf) / var;
    Ok(fit)
}

/// Average of fits normalised to their fundamental, renormalised so the mean fundamental has amplitude
/// exactly 1. Coefficients are averaged as complex numbers (sin and cos parts separately), so harmonics
/// whose phase differs between recordings shrink: the result is the mean waveform, not the mean spectrum.
pub fn average_normalised(fits: &[FourierFit]) -> Result<FourierFit, SimError> {
    let first = fits.first().ok_or(SimError::Fit("no fits to average"))?;
    let m_max = first.harmonics();
    if fits.iter().any(|f| f.harmonics() != m_max) {
        return Err(SimError::Fit("fits have different numbers of harmonics"));
    }
    let k = fits.len() as f64;
    let mut mean = FourierFit {
        offset: 0.0,
        sin: vec![0.0; m_max + 1],
        cos: vec![0.0; m_max + 1],
        n_samples: 0,
        rms_residual: 0.0,
        r_squared: 0.0,
    };
    for f in fits {
        let nf = f.normalised();
        mean.offset += nf.offset / k;
        for m in 1..=m_max {
            mean.sin[m] += nf.sin[m] / k;
            mean.cos[m] += nf.cos[m] / k;
        }
        mean.n_samples += f.n_samples;
        mean.rms_residual += nf.rms_residual / k;
        mean.r_squared += f.r_squared / k;
    }
    let a1 = mean.amplitude(1);
    mean.offset /= a1;
    for m in 1..=m_max {
        mean.sin[m] /= a1;
        mean.cos[m] /= a1;
    }
    Ok(mean)
}

/// Basis row [1, sin φ, cos φ, sin 2φ, cos 2φ, ...].
fn basis(phi: f64, harmonics: usize, row: &mut [f64]) {
    row[0] = 1.0;
    for m in 1..=harmonics {
        let (s, c) = (m as f64 * phi).sin_cos();
        row[2 * m - 1] = s;
        row[2 * m] = c;
    }
}

/// Solve the p×p system `a x = b` in place (Gaussian elimination, partial pivoting).
fn solve(a: &mut [f64], b: &mut [f64], p: usize) -> Option<Vec<f64>> {
    for col in 0..p {
        let piv =
            (col..p).max_by(|&i, &j| a[i * p + col].abs().total_cmp(&a[j * p + col].abs()))?;
        if a[piv * p + col].abs() < 1e-12 {
            return None;
        }
        if piv != col {
            for j in 0..p {
                a.swap(piv * p + j, col * p + j);
            }
            b.swap(piv, col);
        }
        for i in col + 1..p {
            let f = a[i * p + col] / a[col * p + col];
            if f != 0.0 {
                for j in col..p {
                    a[i * p + j] -= f * a[col * p + j];
                }
                b[i] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; p];
    for i in (0..p).rev() {
        let mut s = b[i];
        for j in i + 1..p {
            s -= a[i * p + j] * x[j];
        }
        x[i] = s / a[i * p + i];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_series() {
        // Strides of uneven length; the phase is linear between events, as in the real data.
        let events: Vec<f64> = (0..=30)
            .scan(0.0, |t, i| {
                let out = *t;
                *t += 1.0 + 0.05 * ((i as f64) * 1.7).sin();
                Some(out)
            })
            .collect();
        let truth = FourierFit {
            offset: 2.0,
            sin: vec![0.0, 50.0, -10.0, 3.0],
            cos: vec![0.0, -20.0, 15.0, 0.0],
            n_samples: 0,
            rms_residual: 0.0,
            r_squared: 0.0,
        };
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * 0.01).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&ti| stride_phase(ti, &events).map_or(0.0, |p| truth.eval(p * TAU)))
            .collect();
        let fit = fit_fourier(&t, &y, &events, 3).unwrap();
        assert!((fit.offset - 2.0).abs() < 1e-9);
        for m in 1..=3 {
            assert!((fit.sin[m] - truth.sin[m]).abs() < 1e-8, "sin {m}");
            assert!((fit.cos[m] - truth.cos[m]).abs() < 1e-8, "cos {m}");
        }
        assert!(fit.rms_residual < 1e-8);
        let n = fit.normalised();
        assert!((n.amplitude(1) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn parses_and_filters_events() {
        let text = "side,event,t_s\nleft,foot_midswing_peak,2.0\nright,foot_midswing_peak,1.5\n\
                    left,shank_midswing_peak_crosscheck,1.9\nleft,foot_midswing_peak,0.9\n";
        let ev = parse_events_csv(text, "left", "foot_midswing_peak").unwrap();
        assert_eq!(ev, vec![0.9, 2.0]);
        assert!(parse_events_csv("a,b\n", "left", "x").is_err());
    }

    #[test]
    fn parses_imu_and_rejects_garbage() {
        let text = "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n0.0,1,2,3,0,0,0\n0.01,4,5,6,0,0,0\n";
        let rec = parse_imu_csv(text).unwrap();
        assert_eq!(rec.t_s, vec![0.0, 0.01]);
        assert_eq!(rec.projected([0.0, 1.0, 0.0]), vec![2.0, 5.0]);
        let bad = "t_s,gyr_x,gyr_y,gyr_z\n0.0,x,2,3\n";
        assert!(matches!(
            parse_imu_csv(bad),
            Err(SimError::Parse { line: 2, .. })
        ));
    }

    #[test]
    fn phase_is_linear_between_events() {
        let ev = [1.0, 2.0, 4.0];
        assert_eq!(stride_phase(0.5, &ev), None);
        assert!((stride_phase(1.5, &ev).unwrap() - 0.5).abs() < 1e-12);
        assert!((stride_phase(3.0, &ev).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(stride_phase(4.0, &ev), None);
    }
}
