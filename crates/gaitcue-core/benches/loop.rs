//! Hot paths of the loop: samples through estimator + controller, and one window's model refit + cue
//! decision at several model sizes. Run with `cargo bench -p gaitcue-core`.

use divan::counter::ItemsCount;
use divan::Bencher;
use gaitcue_core::gp::GpConfig;
use gaitcue_core::optimise::OptimiserConfig;
use gaitcue_core::strategy::{AdaptiveStrategy, CueContext, CueStrategy};
use gaitcue_core::{Controller, ControllerConfig, StrategyKind};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

fn main() {
    divan::main();
}

/// One minute of a thigh-like gyro signal at 285 Hz, walking at 0.95 Hz.
fn signal() -> Vec<(f64, f64)> {
    let fs = 285.0;
    (0..(60.0 * fs) as usize)
        .map(|i| {
            let t = i as f64 / fs;
            let th = TAU * 0.95 * t;
            (
                t,
                150.0 * th.sin() + 45.0 * (2.0 * th + 1.0).sin() + 15.0 * (3.0 * th).cos(),
            )
        })
        .collect()
}

#[divan::bench(args = ["fixed", "adaptive"])]
fn samples_through_controller(bencher: Bencher, strategy: &str) {
    let sig = signal();
    let kind = StrategyKind::from_name(strategy, 1).unwrap();
    bencher
        .counter(ItemsCount::new(sig.len()))
        .with_inputs(|| Controller::new(ControllerConfig::paper(kind, 1.14, 0.95)).unwrap())
        .bench_local_values(|mut c| {
            let mut beats = 0u32;
            for &(t, y) in &sig {
                let s = c.push_sample(t, y);
                beats += s.train.map(|tr| tr.n_beats).unwrap_or(0);
            }
            divan::black_box(beats)
        });
}

/// An adaptive strategy that has learnt `n` windows of a partial follower (model capped at `n`), and the
/// follower's next transition (f_k, c_k, f_k+1) for the window to be benchmarked.
fn trained(n: usize) -> (AdaptiveStrategy, f64, f64, f64) {
    let gp = GpConfig {
        max_points: n,
        ..Default::default()
    };
    let mut s = AdaptiveStrategy::new(gp, OptimiserConfig::default(), 1).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut f, mut c) = (0.95, 0.0);
    let mut person = move |f: f64, c: f64| {
        let noise = rng.gen_range(-0.01..0.01);
        noise
            + if c > 0.0 {
                f + 0.5 * (0.95 + 0.7 * (c - 0.95) - f)
            } else {
                f + 0.3 * (0.95 - f)
            }
    };
    let mut cues = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..n + 1 {
        let f_next = person(f, c);
        s.observe(f, c, f_next);
        f = f_next;
        c = if cues.gen_bool(0.7) {
            cues.gen_range(0.62..1.28)
        } else {
            0.0
        };
    }
    let f_next = person(f, c);
    (s, f, c, f_next)
}

#[divan::bench(args = [25, 50, 100, 200])]
fn refit_and_decide(bencher: Bencher, n: usize) {
    let (s, f, c, f_next) = trained(n);
    let ctx = CueContext {
        stride_hz: f_next,
        target_hz: 1.14,
        min_cue_hz: 0.6175,
        max_cue_hz: 1.2825,
    };
    bencher
        .with_inputs(|| s.clone())
        .bench_local_values(|mut s| {
            let r = s.observe(f, c, f_next);
            let choice = s.choose(&ctx);
            divan::black_box((r, choice))
        });
}

/// One exact log-likelihood + gradient evaluation (Cholesky, K⁻¹, traces): the unit of a refit.
#[divan::bench(args = [100])]
fn one_gradient_evaluation(bencher: Bencher, n: usize) {
    let (s, _, _, _) = trained(n);
    let m = s.model().unwrap();
    let h = m.hyper().unwrap();
    bencher.bench_local(|| divan::black_box(m.evaluate(h)));
}
