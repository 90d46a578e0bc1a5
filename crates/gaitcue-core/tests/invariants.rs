//! Property tests of invariants: no cue outside the safety bounds, whatever the strategy, target and
//! signal; beats never closer than the shorter of two intervals; determinism.

use gaitcue_core::beats::{BeatConfig, BeatScheduler};
use gaitcue_core::{Controller, ControllerConfig, StrategyKind};
use proptest::prelude::*;
use std::f64::consts::TAU;

fn strategy(i: u8, seed: u64) -> StrategyKind {
    match i % 3 {
        0 => StrategyKind::Fixed,
        1 => StrategyKind::Proportional {
            p_gain: 0.5 + (seed % 7) as f64,
        },
        _ => StrategyKind::adaptive(seed),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Walk at a pace that jumps around; the controller may propose anything, but every train it starts
    /// is within [0.65, 1.35]·baseline.
    #[test]
    fn no_cue_outside_the_safety_bounds(
        kind in 0u8..3,
        seed in 0u64..1000,
        baseline in 0.5f64..1.4,
        target_factor in 0.3f64..2.5,
        paces in proptest::collection::vec(0.4f64..2.0, 3..8),
        noise in 0.0f64..40.0,
    ) {
        let cfg = ControllerConfig::paper(strategy(kind, seed), baseline * target_factor, baseline);
        let (lo, hi) = (cfg.min_cue_hz(), cfg.max_cue_hz());
        let mut c = Controller::new(cfg).unwrap();
        let fs = 100.0;
        let (mut t, mut th) = (0.0f64, 0.0f64);
        let mut trains = 0;
        for (i, f) in paces.iter().enumerate() {
            for k in 0..(12.0 * fs) as usize {
                let jitter = noise * ((k as f64 * 12.9898 + i as f64).sin() * 43758.5453).fract();
                let y = 150.0 * th.sin() + 40.0 * (2.0 * th).cos() + jitter;
                if let Some(tr) = c.push_sample(t, y).train {
                    trains += 1;
                    prop_assert!(tr.cue_hz >= lo - 1e-12 && tr.cue_hz <= hi + 1e-12,
                        "cue {} outside [{lo}, {hi}]", tr.cue_hz);
                    prop_assert!(tr.interval_s > 0.0 && tr.interval_s.is_finite());
                }
                th += TAU * f / fs;
                t += 1.0 / fs;
            }
        }
        prop_assert!(trains < 1000);
    }

    /// Trains started at arbitrary times: the sounded beats are never closer than the shorter interval.
    #[test]
    fn beats_never_crowd(
        starts in proptest::collection::vec((0.0f64..3.0, 0.5f64..1.5), 1..12),
        latency in 0.0f64..0.2,
    ) {
        let mut s = BeatScheduler::new(BeatConfig { output_latency_s: latency, ..Default::default() }).unwrap();
        let mut now = 0.0;
        let mut trains = vec![];
        for (dt, cue) in starts {
            now += dt;
            trains.push(s.start_train(now, cue));
        }
        // Sounded beats: those before the next train's cancellation time.
        let mut beats: Vec<(f64, f64)> = vec![];
        for (i, tr) in trains.iter().enumerate() {
            let stop = trains.get(i + 1).map(|n| n.cancels_from_t_s).unwrap_or(f64::INFINITY);
            for b in 0..tr.n_beats {
                let t = tr.beat_t_s(b);
                if t < stop {
                    beats.push((t, tr.interval_s));
                }
            }
        }
        for w in beats.windows(2) {
            let gap = w[1].0 - w[0].0;
            prop_assert!(gap >= w[0].1.min(w[1].1) - 1e-9, "beats {:?} too close", w);
        }
    }
}

#[test]
fn same_inputs_same_decisions() {
    let run = || {
        let mut c = Controller::new(ControllerConfig::paper(
            StrategyKind::adaptive(9),
            1.1,
            0.92,
        ))
        .unwrap();
        let mut out = vec![];
        let mut th: f64 = 0.0;
        for k in 0..(120.0 * 285.0) as usize {
            let t = k as f64 / 285.0;
            let f = if t < 60.0 { 0.92 } else { 1.0 };
            if let Some(w) = c
                .push_sample(t, 150.0 * th.sin() + 50.0 * (2.0 * th).sin())
                .window
            {
                out.push((w.window.stride_hz.to_bits(), w.decision.cue_hz().to_bits()));
            }
            th += TAU * f / 285.0;
        }
        out
    };
    let a = run();
    assert!(a.len() > 20);
    assert_eq!(a, run());
}
