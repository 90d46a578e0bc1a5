//! The estimator on real thigh recordings (shared/data, TUM adaptive-oscillators data, MIT licence).
//! Reference: one foot mid-swing event per stride of the same leg, independent of the thigh signal.

use gaitcue_core::{CadenceMode, EstimatorConfig, GaitEstimator};
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/tum_thigh_shank_foot"
    ))
}

/// (t_s, gyr_x, gyr_y, gyr_z) rows of a recording.
fn read_imu(name: &str) -> Vec<[f64; 4]> {
    let text = std::fs::read_to_string(data_dir().join(name)).expect("shared/data present");
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect()
}

fn read_events(walk: &str, side: &str) -> Vec<f64> {
    let text =
        std::fs::read_to_string(data_dir().join(format!("{walk}_{side}_derived_events.csv")))
            .unwrap();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0] == side && f[1] == "foot_midswing_peak").then(|| f[2].parse().unwrap())
        })
        .collect()
}

/// Reference stride frequency averaged over [a, b]: piecewise constant 1/(e_{i+1} − e_i).
fn reference_hz(events: &[f64], a: f64, b: f64) -> Option<f64> {
    let mut integral = 0.0;
    let mut covered = 0.0;
    for w in events.windows(2) {
        let (lo, hi) = (w[0].max(a), w[1].min(b));
        if hi > lo {
            integral += (hi - lo) / (w[1] - w[0]);
            covered += hi - lo;
        }
    }
    (covered > 0.99 * (b - a)).then(|| integral / covered)
}

struct Outcome {
    mean_hz: f64,
    reference_hz: f64,
    window_mae_pct: f64,
    n_windows: usize,
}

fn run(walk: &str, side: &str, mode: CadenceMode, timestamps: Option<&str>) -> Outcome {
    // Either the 100 Hz resampled file or the original file with its jittery timestamps.
    let rows = match timestamps {
        None => read_imu(&format!("{walk}_{side}_thigh_imu_100hz.csv")),
        Some(f) => read_imu(&format!("raw_timestamps/{f}")),
    };
    let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let events = read_events(walk, side);
    let mut est = GaitEstimator::new(EstimatorConfig {
        cadence: mode,
        ..Default::default()
    })
    .unwrap();
    let t0 = times[0];
    // Mean stride frequency: ω̂/2π averaged over the time spanned by the windows after 15 s.
    let (mut integral, mut span, mut n, mut err) = (0.0, 0.0, 0usize, 0.0);
    for (r, &t) in rows.iter().zip(&times) {
        if let Some(w) = est.push(t, r[1]).window {
            if w.t_s - t0 < 15.0 || !w.is_good() {
                continue;
            }
            integral += w.mean_hz * w.duration_s;
            span += w.duration_s;
            if let Some(rf) = reference_hz(&events, w.t_s - w.duration_s, w.t_s) {
                err += (w.stride_hz - rf).abs() / rf;
                n += 1;
            }
        }
    }
    let mean = integral / span;
    let first = events.iter().position(|&e| e >= t0 + 15.0).unwrap();
    let ev = &events[first..];
    let reference = (ev.len() - 1) as f64 / (ev[ev.len() - 1] - ev[0]);
    Outcome {
        mean_hz: mean,
        reference_hz: reference,
        window_mae_pct: 100.0 * err / n as f64,
        n_windows: n,
    }
}

#[test]
fn mean_stride_frequency_within_half_a_percent_on_real_thigh_data() {
    println!("recording        mode         windows  mean_hz  ref_hz   mean_err_%  window_mae_%");
    for walk in ["walk_4", "walk_6"] {
        for side in ["left", "right"] {
            for (mode, name) in [
                (CadenceMode::Instant, "instant"),
                (CadenceMode::WindowMean, "window-mean"),
            ] {
                let o = run(walk, side, mode, None);
                let rel = 100.0 * (o.mean_hz - o.reference_hz) / o.reference_hz;
                println!(
                    "{walk}_{side:<6} {name:<12} {:>7}  {:.4}   {:.4}   {:+.3}       {:.2}",
                    o.n_windows, o.mean_hz, o.reference_hz, rel, o.window_mae_pct
                );
                assert!(
                    o.n_windows >= 8,
                    "{walk} {side}: only {} windows",
                    o.n_windows
                );
                assert!(
                    rel.abs() < 0.5,
                    "{walk} {side} {name}: mean off by {rel:.3} %"
                );
                if mode == CadenceMode::WindowMean {
                    // SPEC §2.3: the window mean is well inside the ±1 % band on real data.
                    assert!(
                        o.window_mae_pct < 1.0,
                        "{walk} {side}: window MAE {:.2} %",
                        o.window_mae_pct
                    );
                }
            }
        }
    }
}

#[test]
fn jittery_original_timestamps_give_the_same_cadence() {
    for (walk, side) in [("walk_4", "left"), ("walk_6", "right")] {
        let f = format!("{walk}_{side}_thigh_imu_rawtime.csv");
        let o = run(walk, side, CadenceMode::WindowMean, Some(&f));
        let rel = 100.0 * (o.mean_hz - o.reference_hz) / o.reference_hz;
        println!("{walk}_{side} raw timestamps: mean {:.4} Hz ref {:.4} Hz ({rel:+.3} %), window MAE {:.2} %",
            o.mean_hz, o.reference_hz, o.window_mae_pct);
        assert!(rel.abs() < 1.0, "{walk} {side}: {rel:.3} %");
    }
}
