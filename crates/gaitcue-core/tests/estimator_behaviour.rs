//! Estimator behaviour on synthetic signals: pace steps, standing still, bad timestamps and samples.

use gaitcue_core::{EstimatorConfig, GaitEstimator, SampleFault, WindowQuality};
use std::f64::consts::TAU;

/// A thigh-like waveform at phase θ (deg/s).
fn thigh(theta: f64) -> f64 {
    150.0 * theta.sin() + 45.0 * (2.0 * theta + 1.0).sin() + 15.0 * (3.0 * theta).cos()
}

/// Drives an estimator with a signal whose stride frequency is `f_of_t(t)`.
struct Walker {
    est: GaitEstimator,
    t: f64,
    theta: f64,
    dt: f64,
}

impl Walker {
    fn new(fs: f64) -> Self {
        Walker {
            est: GaitEstimator::new(EstimatorConfig::default()).unwrap(),
            t: 0.0,
            theta: 0.0,
            dt: 1.0 / fs,
        }
    }
    /// Walk for `seconds` at `f_hz`; `amp` scales the waveform. Returns the strides as (t, f̂).
    fn walk(&mut self, seconds: f64, f_hz: f64, amp: f64) -> Vec<(f64, f64)> {
        let mut strides = vec![];
        let end = self.t + seconds;
        while self.t < end {
            let s = self.est.push(self.t, amp * thigh(self.theta));
            if let Some(st) = s.stride {
                strides.push((st.t_s, st.stride_hz));
            }
            self.theta += TAU * f_hz * self.dt;
            self.t += self.dt;
        }
        strides
    }
}

/// Strides after a step until the estimate is within 1 % of the new pace and stays there.
fn strides_to_converge(strides: &[(f64, f64)], f_new: f64) -> usize {
    let ok: Vec<bool> = strides
        .iter()
        .map(|(_, f)| ((f - f_new) / f_new).abs() < 0.01)
        .collect();
    (0..ok.len())
        .find(|&i| ok[i..].iter().all(|&b| b))
        .map(|i| i + 1)
        .unwrap_or(usize::MAX)
}

#[test]
fn a_twenty_percent_pace_step_reconverges_within_five_strides() {
    for (fs, f0, f1) in [(285.0, 0.9, 1.08), (285.0, 1.0, 0.8), (100.0, 0.85, 1.02)] {
        let mut w = Walker::new(fs);
        w.walk(60.0, f0, 1.0);
        let before = w.est.stride_hz();
        assert!(
            ((before - f0) / f0).abs() < 0.01,
            "not locked before the step: {before}"
        );
        let after = w.walk(30.0, f1, 1.0);
        let n = strides_to_converge(&after, f1);
        println!("{fs} Hz sampling, {f0} → {f1} Hz: within 1 % after {n} strides");
        assert!(n <= 5, "{f0} → {f1}: {n} strides to re-converge");
    }
}

#[test]
fn a_still_sensor_gives_no_strides_and_walking_resumes() {
    let mut w = Walker::new(285.0);
    let walking = w.walk(40.0, 0.95, 1.0);
    assert!(walking.len() > 30);
    // Standing: tiny noise-like signal for 30 s.
    let mut strides = 0;
    let mut windows = 0;
    let dt = 1.0 / 285.0;
    for i in 0..(30.0 * 285.0) as usize {
        let y = 2.0 * ((i as f64) * 0.37).sin();
        let s = w.est.push(w.t, y);
        w.t += dt;
        strides += s.stride.is_some() as usize;
        windows += s.window.is_some() as usize;
    }
    // The guard needs about a second to notice the stop; no stride after that.
    assert!(strides <= 2, "{strides} strides while standing");
    assert_eq!(windows, 0, "windows while standing");
    assert!(!w.est.is_walking());
    // Walking again at another pace: strides resume and re-converge quickly.
    let again = w.walk(30.0, 0.85, 1.0);
    assert!(again.len() > 20);
    let n = strides_to_converge(&again, 0.85);
    println!("re-converged {n} strides after walking resumed");
    assert!(n <= 9, "{n} strides to re-converge after standing");
}

#[test]
fn first_windows_after_resuming_are_flagged_settling() {
    let mut est = GaitEstimator::new(EstimatorConfig::default()).unwrap();
    let dt = 1.0 / 100.0;
    let mut qualities = vec![];
    let mut theta: f64 = 0.0;
    for i in 0..(60.0 / dt) as usize {
        if let Some(w) = est.push(i as f64 * dt, thigh(theta)).window {
            qualities.push(w.quality);
        }
        theta += TAU * 0.9 * dt;
    }
    assert_eq!(qualities[0], WindowQuality::Settling);
    assert_eq!(qualities[1], WindowQuality::Settling);
    assert!(
        qualities[2..].iter().all(|q| *q == WindowQuality::Good),
        "{qualities:?}"
    );
}

#[test]
fn bad_timestamps_and_samples_are_reported_and_skipped() {
    let mut est = GaitEstimator::new(EstimatorConfig::default()).unwrap();
    assert_eq!(est.push(0.0, 10.0).fault, None);
    assert_eq!(est.push(0.01, 10.0).fault, None);
    assert_eq!(
        est.push(0.01, 10.0).fault,
        Some(SampleFault::RepeatedTimestamp { t_s: 0.01 })
    );
    assert!(matches!(
        est.push(0.005, 10.0).fault,
        Some(SampleFault::BackwardsTimestamp { .. })
    ));
    assert_eq!(
        est.push(f64::NAN, 10.0).fault,
        Some(SampleFault::NonFiniteTimestamp)
    );
    assert!(matches!(
        est.push(0.02, f64::NAN).fault,
        Some(SampleFault::NonFiniteSample { .. })
    ));
    assert!(matches!(
        est.push(0.03, 5000.0).fault,
        Some(SampleFault::Saturated { .. })
    ));
    assert!(matches!(
        est.push(5.0, 10.0).fault,
        Some(SampleFault::Gap { .. })
    ));
    // After all that the estimator is still usable.
    assert!(est.stride_hz().is_finite());
}

#[test]
fn a_gap_discards_the_window_in_progress_and_keeps_the_lock() {
    let mut w = Walker::new(100.0);
    w.walk(40.0, 0.9, 1.0);
    let windows_before = w.est.windows();
    // 2 s without samples while the person keeps walking.
    w.theta += TAU * 0.9 * 2.0;
    w.t += 2.0;
    let mut first_after = None;
    let end = w.t + 30.0;
    while w.t < end {
        let s = w.est.push(w.t, thigh(w.theta));
        if let Some(win) = s.window {
            first_after.get_or_insert(win);
        }
        w.theta += TAU * 0.9 * w.dt;
        w.t += w.dt;
    }
    let win = first_after.expect("windows after the gap");
    assert!(
        !win.contiguous,
        "the first window after a gap is not contiguous"
    );
    assert!(w.est.windows() > windows_before);
    assert!(((w.est.stride_hz() - 0.9) / 0.9).abs() < 0.01);
}

#[test]
fn half_amplitude_or_double_amplitude_walking_still_locks() {
    for amp in [0.3, 2.0] {
        let mut w = Walker::new(285.0);
        w.walk(60.0, 1.0, amp);
        assert!(
            ((w.est.stride_hz() - 1.0) / 1.0).abs() < 0.01,
            "amp {amp}: {}",
            w.est.stride_hz()
        );
    }
}
