//! The GP response model (SPEC §3) against an independent numpy/scipy reference.
//!
//! `tests/fixtures/gp/make_reference.py` writes `inputs.json` (the data sets) and `reference.json`
//! (log-likelihoods, GLS β, gradients, predictions and the maximum-likelihood optimum); see the README there.
//! Run with `--nocapture` to see the measured agreement.

use gaitcue_core::gp::{GpConfig, Hyper, ResponseModel};
use serde::Deserialize;
use std::path::PathBuf;

// ---- tolerances -------------------------------------------------------------------------------------
/// Log-likelihood: relative to max(1, |LL|).
const TOL_LL: f64 = 1e-8;
/// β: relative to max(1, |β|).
const TOL_BETA: f64 = 1e-8;
/// Gradient in log-hyperparameters: relative to max(1, |g|).
const TOL_GRAD: f64 = 1e-6;
/// Predictive mean (Hz, ≈1): absolute.
const TOL_MEAN: f64 = 1e-8;
/// Predictive SD: relative, plus a tiny absolute part.
const TOL_SD_REL: f64 = 1e-8;
const TOL_SD_ABS: f64 = 1e-12;
/// Fitted optimum: our LL may be at most this much below the reference optimum …
const TOL_OPT_BELOW: f64 = 1e-6;
/// … and at most this much above it (more would mean the reference missed the optimum).
const TOL_OPT_ABOVE: f64 = 1e-3;
/// Fitted hyperparameters, where the reference marks the optimum well defined: relative.
const TOL_OPT_HYPER: f64 = 1e-3;
/// Predictions at our optimum vs the reference's, corrected to first order for the difference in
/// hyperparameters (the residual is second order in that difference): absolute.
const TOL_OPT_PRED: f64 = 1e-7;
/// Gradient of our evaluation at the reference optimum (free coordinates): absolute.
const TOL_STATIONARY: f64 = 1e-6;

// ---- fixture files ----------------------------------------------------------------------------------
#[derive(Debug, Deserialize)]
struct Inputs {
    generator: String,
    datasets: Vec<InputSet>,
}

#[derive(Debug, Deserialize)]
struct InputSet {
    name: String,
    description: String,
    x: Vec<[f64; 2]>,
    y: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct Reference {
    generator: String,
    python: String,
    numpy: String,
    scipy: String,
    datasets: Vec<RefSet>,
}

#[derive(Debug, Deserialize, Clone, Copy)]
struct RefHyper {
    sigma_f: f64,
    length_scale: f64,
    sigma_n: f64,
}

impl RefHyper {
    fn hyper(self) -> Hyper {
        Hyper {
            sigma_f: self.sigma_f,
            length_scale: self.length_scale,
            sigma_n: self.sigma_n,
        }
    }
}

#[derive(Debug, Deserialize, Clone, Copy)]
struct Prediction {
    mean: f64,
    sd: f64,
}

#[derive(Debug, Deserialize)]
struct PredictionJacobian {
    mean: [f64; 3],
    sd: [f64; 3],
}

#[derive(Debug, Deserialize)]
struct RefEvaluation {
    label: String,
    hyper: RefHyper,
    log_likelihood: f64,
    beta: f64,
    gradient_log: [f64; 3],
    gradient_fd: [f64; 3],
    condition_number: f64,
    predictions: Vec<Prediction>,
}

#[derive(Debug, Deserialize)]
struct RestartEnd {
    log_likelihood: f64,
    hyper: RefHyper,
    starts: Vec<String>,
}

#[derive(Debug, Deserialize)]
struct RefOptimum {
    hyper: RefHyper,
    log_likelihood: f64,
    beta: f64,
    gradient_log: [f64; 3],
    active_bounds: Vec<String>,
    max_free_gradient: f64,
    hessian_eigenvalues: Vec<f64>,
    well_defined: bool,
    restarts: usize,
    restart_end_points: Vec<RestartEnd>,
    predictions: Vec<Prediction>,
    prediction_jacobian: Vec<PredictionJacobian>,
}

#[derive(Debug, Deserialize)]
struct RefSet {
    name: String,
    n: usize,
    floor: f64,
    start: RefHyper,
    x_sum: f64,
    y_sum: f64,
    test_points: Vec<[f64; 2]>,
    evaluations: Vec<RefEvaluation>,
    optimum: RefOptimum,
}

fn fixture(name: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "tests", "fixtures", "gp", name]
        .iter()
        .collect();
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

fn load() -> (Inputs, Reference) {
    let inputs: Inputs = serde_json::from_str(&fixture("inputs.json")).expect("inputs.json");
    let reference: Reference =
        serde_json::from_str(&fixture("reference.json")).expect("reference.json");
    (inputs, reference)
}

/// Pairs of (input set, reference set), checked to line up by name.
fn pairs(inputs: &Inputs, reference: &Reference) -> Vec<(usize, usize)> {
    assert_eq!(inputs.datasets.len(), reference.datasets.len());
    (0..inputs.datasets.len())
        .map(|i| {
            assert_eq!(inputs.datasets[i].name, reference.datasets[i].name);
            (i, i)
        })
        .collect()
}

fn model(set: &InputSet, cfg: GpConfig) -> ResponseModel {
    ResponseModel::with_points(cfg, &set.x, &set.y).expect("valid model")
}

fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

fn sample_std(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt()
}

const EXPECTED_SETS: [(&str, usize); 4] = [
    ("cueing_30", 30),
    ("duplicates_26", 26),
    ("small_5", 5),
    ("session_100", 100),
];
const EXPECTED_LABELS: [&str; 3] = ["fitrgp_start", "moderate", "long_at_floor"];

// ---- the fixture is what make_reference.py describes -------------------------------------------------
#[test]
fn reference_fixture_is_what_the_script_describes() {
    let (inputs, reference) = load();
    assert_eq!(inputs.generator, "make_reference.py");
    assert_eq!(reference.generator, "make_reference.py");
    for v in [&reference.python, &reference.numpy, &reference.scipy] {
        assert!(!v.is_empty(), "versions recorded");
    }
    assert_eq!(inputs.datasets.len(), EXPECTED_SETS.len());
    for ((inp, rs), (name, n)) in inputs
        .datasets
        .iter()
        .zip(&reference.datasets)
        .zip(EXPECTED_SETS)
    {
        assert_eq!(inp.name, name);
        assert_eq!(rs.name, name);
        assert!(!inp.description.is_empty());
        assert_eq!(inp.x.len(), n, "{name}: inputs");
        assert_eq!(inp.y.len(), n, "{name}: outputs");
        assert_eq!(rs.n, n, "{name}: reference n");

        // The reference was made from exactly these inputs.
        let xs: f64 = inp.x.iter().map(|x| x[0] + x[1]).sum();
        let ys: f64 = inp.y.iter().sum();
        assert!((xs - rs.x_sum).abs() < 1e-9, "{name}: x checksum");
        assert!((ys - rs.y_sum).abs() < 1e-9, "{name}: y checksum");

        // Realistic ranges: stride 0.8–1.2 Hz (the duplicate set's sites lie in 0.9–1.1),
        // cue 0 (uncued) or 0.6–1.4 Hz.
        for (x, y) in inp.x.iter().zip(&inp.y) {
            assert!((0.8..=1.2).contains(&x[0]), "{name}: stride {x:?}");
            assert!(
                x[1] == 0.0 || (0.6..=1.4).contains(&x[1]),
                "{name}: cue {x:?}"
            );
            assert!((0.7..=1.3).contains(y), "{name}: output {y}");
        }
        // Consecutive windows chain: X_k's stride is Y_{k-1} (not for the duplicate set).
        if name != "duplicates_26" {
            for k in 1..n {
                assert_eq!(inp.x[k][0], inp.y[k - 1], "{name}: window chain at {k}");
            }
            assert!(
                inp.x.iter().any(|x| x[1] == 0.0),
                "{name}: has uncued windows"
            );
        }

        // σ_n floor and fitrgp starting values, from the inputs (SPEC §3).
        let floor = (0.01 * sample_std(&inp.y)).max(1e-4);
        assert!(rel_err(rs.floor, floor) < 1e-12, "{name}: floor");
        let s = sample_std(&inp.y) / std::f64::consts::SQRT_2;
        let x0: Vec<f64> = inp.x.iter().map(|x| x[0]).collect();
        let x1: Vec<f64> = inp.x.iter().map(|x| x[1]).collect();
        let ell = 0.5 * (sample_std(&x0) + sample_std(&x1));
        assert!(rel_err(rs.start.sigma_f, s) < 1e-12);
        assert!(rel_err(rs.start.length_scale, ell) < 1e-12);
        assert!(rel_err(rs.start.sigma_n, s.max(1.01 * floor)) < 1e-12);

        // Shapes: three hyperparameter triples, each with one prediction per test point.
        assert!(rs.test_points.len() >= 5, "{name}: test points");
        assert_eq!(rs.evaluations.len(), EXPECTED_LABELS.len());
        for (ev, label) in rs.evaluations.iter().zip(EXPECTED_LABELS) {
            assert_eq!(ev.label, label);
            assert_eq!(ev.predictions.len(), rs.test_points.len());
            assert!(ev.log_likelihood.is_finite() && ev.beta.is_finite());
            assert!(ev.condition_number >= 1.0);
            // The script's own numerical check of its analytic gradient.
            for j in 0..3 {
                let g = ev.gradient_log[j];
                let d = (g - ev.gradient_fd[j]).abs() / g.abs().max(1.0);
                assert!(d < 1e-4, "{name}/{label}: analytic vs numeric gradient {j}");
            }
            for p in &ev.predictions {
                assert!(p.mean.is_finite() && p.sd > 0.0);
            }
        }
        assert_eq!(rs.evaluations[0].hyper.sigma_f, rs.start.sigma_f);
        assert_eq!(rs.evaluations[2].hyper.sigma_n, rs.floor);

        let opt = &rs.optimum;
        assert!(
            opt.hyper.sigma_n >= rs.floor,
            "{name}: optimum respects the floor"
        );
        assert_eq!(opt.predictions.len(), rs.test_points.len());
        assert_eq!(opt.prediction_jacobian.len(), rs.test_points.len());
        assert!(opt.restarts >= 10, "{name}: several restarts");
        assert!(!opt.restart_end_points.is_empty());
        for w in opt.restart_end_points.windows(2) {
            assert!(
                w[0].log_likelihood > w[1].log_likelihood,
                "{name}: end points sorted"
            );
        }
        for e in &opt.restart_end_points {
            assert!(e.hyper.sigma_f > 0.0 && e.hyper.length_scale > 0.0);
            assert!(e.hyper.sigma_n >= rs.floor * (1.0 - 1e-12));
        }
        let best = &opt.restart_end_points[0];
        assert!((best.log_likelihood - opt.log_likelihood).abs() < 1e-6);
        // The best optimum is reachable from fitrgp's starting values (where our fit starts).
        assert!(best.starts.iter().any(|s| s == "fitrgp_start"), "{name}");
        assert!(
            opt.max_free_gradient < 1e-8,
            "{name}: reference optimum is stationary"
        );
        assert!(opt
            .active_bounds
            .iter()
            .all(|b| b == "sigma_n:lower" || !opt.well_defined));
        let eig_min = opt
            .hessian_eigenvalues
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        assert!(!opt.well_defined || eig_min > 0.1);
    }
    // The duplicate set really has exact duplicate inputs, and exact duplicate (x, y) pairs.
    let dup = &inputs.datasets[1];
    let mut dup_x = 0;
    let mut dup_xy = 0;
    for i in 0..dup.x.len() {
        for j in 0..i {
            if dup.x[i] == dup.x[j] {
                dup_x += 1;
                if dup.y[i] == dup.y[j] {
                    dup_xy += 1;
                }
            }
        }
    }
    assert!(
        dup_x >= 20 && dup_xy >= 2,
        "{dup_x} duplicate inputs, {dup_xy} pairs"
    );
}

// ---- evaluation at fixed hyperparameters ----------------------------------------------------------
#[test]
fn log_likelihood_beta_and_gradient_match_the_reference() {
    let (inputs, reference) = load();
    let (mut max_ll, mut max_beta, mut max_grad) = (0.0f64, 0.0f64, 0.0f64);
    let (mut max_ll_abs, mut max_beta_abs, mut max_grad_abs) = (0.0f64, 0.0f64, 0.0f64);
    for (i, r) in pairs(&inputs, &reference) {
        let set = &inputs.datasets[i];
        let rs = &reference.datasets[r];
        let m = model(set, GpConfig::default());
        for ev in &rs.evaluations {
            let e = m
                .evaluate(ev.hyper.hyper())
                .unwrap_or_else(|| panic!("{}/{}: evaluate failed", rs.name, ev.label));
            let d_ll = rel_err(e.log_likelihood, ev.log_likelihood);
            let d_beta = rel_err(e.beta, ev.beta);
            let d_grad = (0..3)
                .map(|j| rel_err(e.gradient_log[j], ev.gradient_log[j]))
                .fold(0.0, f64::max);
            println!(
                "{:>14}/{:<13} cond {:9.2e}  LL {:+.3e} (rel {:.1e})  beta {:+.3e}  grad rel {:.1e}",
                rs.name,
                ev.label,
                ev.condition_number,
                e.log_likelihood - ev.log_likelihood,
                d_ll,
                e.beta - ev.beta,
                d_grad
            );
            max_ll = max_ll.max(d_ll);
            max_beta = max_beta.max(d_beta);
            max_grad = max_grad.max(d_grad);
            max_ll_abs = max_ll_abs.max((e.log_likelihood - ev.log_likelihood).abs());
            max_beta_abs = max_beta_abs.max((e.beta - ev.beta).abs());
            for j in 0..3 {
                max_grad_abs = max_grad_abs.max((e.gradient_log[j] - ev.gradient_log[j]).abs());
            }
            assert!(
                d_ll <= TOL_LL,
                "{}/{}: LL {} vs reference {}",
                rs.name,
                ev.label,
                e.log_likelihood,
                ev.log_likelihood
            );
            assert!(
                d_beta <= TOL_BETA,
                "{}/{}: beta {} vs reference {}",
                rs.name,
                ev.label,
                e.beta,
                ev.beta
            );
            assert!(
                d_grad <= TOL_GRAD,
                "{}/{}: gradient {:?} vs reference {:?}",
                rs.name,
                ev.label,
                e.gradient_log,
                ev.gradient_log
            );
        }

        // At the reference optimum: same LL and β, and our gradient vanishes in the free coordinates.
        let opt = &rs.optimum;
        let e = m.evaluate(opt.hyper.hyper()).expect("evaluate at optimum");
        assert!(rel_err(e.log_likelihood, opt.log_likelihood) <= TOL_LL);
        assert!(rel_err(e.beta, opt.beta) <= TOL_BETA);
        let names = ["sigma_f", "length_scale", "sigma_n"];
        for (j, name) in names.iter().enumerate() {
            if opt.active_bounds.iter().any(|b| b.starts_with(name)) {
                // On the σ_n floor the gradient pushes against the bound.
                assert!(rel_err(e.gradient_log[j], opt.gradient_log[j]) <= TOL_GRAD);
                assert!(e.gradient_log[j] < 0.0, "{}: floor is binding", rs.name);
            } else {
                assert!(
                    e.gradient_log[j].abs() <= TOL_STATIONARY,
                    "{}: gradient {:?} at the reference optimum",
                    rs.name,
                    e.gradient_log
                );
            }
        }
    }
    println!(
        "max errors: LL rel {max_ll:.2e} (abs {max_ll_abs:.2e}), beta rel {max_beta:.2e} \
         (abs {max_beta_abs:.2e}), gradient rel {max_grad:.2e} (abs {max_grad_abs:.2e})"
    );
}

// ---- predictions -----------------------------------------------------------------------------------
/// A model "fitted" with an unreachable gradient tolerance stops at fitrgp's starting values, so its
/// predictions can be compared with the reference's at exactly those hyperparameters.
#[test]
fn predictions_at_the_fitrgp_start_match_the_reference() {
    let (inputs, reference) = load();
    let cfg = GpConfig {
        gradient_tolerance: f64::MAX,
        ..GpConfig::default()
    };
    let (mut max_mean, mut max_sd) = (0.0f64, 0.0f64);
    for (i, r) in pairs(&inputs, &reference) {
        let set = &inputs.datasets[i];
        let rs = &reference.datasets[r];
        let ev = &rs.evaluations[0];
        assert_eq!(ev.label, "fitrgp_start");
        let m = model(set, cfg);
        let h = m.hyper().expect("fitted");
        assert!(rel_err(h.sigma_f, rs.start.sigma_f) < 1e-12, "{h:?}");
        assert!(
            rel_err(h.length_scale, rs.start.length_scale) < 1e-12,
            "{h:?}"
        );
        assert!(rel_err(h.sigma_n, rs.start.sigma_n) < 1e-12, "{h:?}");
        assert!(rel_err(m.log_likelihood().unwrap(), ev.log_likelihood) <= TOL_LL);
        assert!(rel_err(m.beta().unwrap(), ev.beta) <= TOL_BETA);
        for (x, p) in rs.test_points.iter().zip(&ev.predictions) {
            let (mean, sd) = m.predict(*x).expect("predict");
            max_mean = max_mean.max((mean - p.mean).abs());
            max_sd = max_sd.max((sd - p.sd).abs());
            assert!(
                (mean - p.mean).abs() <= TOL_MEAN,
                "{} at {x:?}: mean {mean} vs reference {}",
                rs.name,
                p.mean
            );
            assert!(
                (sd - p.sd).abs() <= TOL_SD_ABS + TOL_SD_REL * p.sd,
                "{} at {x:?}: sd {sd} vs reference {}",
                rs.name,
                p.sd
            );
        }
    }
    println!("max errors at the fitrgp start: mean {max_mean:.2e}, sd {max_sd:.2e}");
}

// ---- maximum likelihood ----------------------------------------------------------------------------
/// Data sets whose reference optimum has σ_n on its floor (the bound is active).
fn on_floor(rs: &RefSet) -> bool {
    rs.optimum
        .active_bounds
        .iter()
        .any(|b| b == "sigma_n:lower")
}

/// The maximum-likelihood optimum is interior (no bound active): cueing_30, duplicates_26, session_100.
#[test]
fn fitted_interior_optimum_matches_the_reference() {
    check_optimum(|rs| !on_floor(rs), 3);
}

/// The maximum-likelihood optimum has σ_n on its floor (small_5): same tolerances as the interior case.
#[test]
fn fitted_optimum_on_the_noise_floor_matches_the_reference() {
    check_optimum(on_floor, 1);
}

fn check_optimum(select: impl Fn(&RefSet) -> bool, expected_sets: usize) {
    let (inputs, reference) = load();
    let mut failures = Vec::new();
    let (mut max_mean, mut max_sd, mut max_mean_raw) = (0.0f64, 0.0f64, 0.0f64);
    let mut checked = 0;
    for (i, r) in pairs(&inputs, &reference) {
        let set = &inputs.datasets[i];
        let rs = &reference.datasets[r];
        if !select(rs) {
            continue;
        }
        checked += 1;
        let opt = &rs.optimum;
        let m = model(set, GpConfig::default());
        let h = m.hyper().expect("fitted");
        let ll = m.log_likelihood().unwrap();
        let beta = m.beta().unwrap();
        let d_ll = ll - opt.log_likelihood;
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        let d_h = [
            rel(h.sigma_f, opt.hyper.sigma_f),
            rel(h.length_scale, opt.hyper.length_scale),
            rel(h.sigma_n, opt.hyper.sigma_n),
        ];
        println!(
            "{:>14}: LL {ll:.12} vs {:.12} (ours - ref = {d_ll:+.2e}); hyper rel diff {:.1e} {:.1e} {:.1e}; \
             ours {h:?}; reference well defined: {}, active bounds {:?}",
            rs.name, opt.log_likelihood, d_h[0], d_h[1], d_h[2], opt.well_defined, opt.active_bounds
        );
        if d_ll < -TOL_OPT_BELOW {
            failures.push(format!(
                "{}: our optimum LL {ll} is {:.3e} below the reference {} (ours {h:?}, reference {:?})",
                rs.name, -d_ll, opt.log_likelihood, opt.hyper
            ));
        }
        if d_ll > TOL_OPT_ABOVE {
            failures.push(format!(
                "{}: our optimum LL {ll} is {d_ll:.3e} above the reference {}: the reference missed it",
                rs.name, opt.log_likelihood
            ));
        }
        assert!(h.sigma_n >= rs.floor, "{}: floor respected", rs.name);
        if opt.well_defined {
            for (j, d) in d_h.iter().enumerate() {
                if *d > TOL_OPT_HYPER {
                    failures.push(format!(
                        "{}: hyperparameter {j} differs by {d:.3e} relative (ours {h:?}, reference {:?})",
                        rs.name, opt.hyper
                    ));
                }
            }
        } else {
            println!(
                "{:>14}: optimum not well defined (Hessian eigenvalues {:?}); hyperparameters not compared",
                rs.name, opt.hessian_eigenvalues
            );
        }
        // β at our optimum vs the reference's β evaluated at our hyperparameters (independent of how
        // close the optimisers got).
        let e = m.evaluate(h).unwrap();
        assert!(rel_err(beta, e.beta) <= TOL_BETA);
        assert!(rel_err(ll, e.log_likelihood) <= TOL_LL);

        // Predictions, corrected to first order for the difference in log-hyperparameters.
        let dt = [
            (h.sigma_f / opt.hyper.sigma_f).ln(),
            (h.length_scale / opt.hyper.length_scale).ln(),
            (h.sigma_n / opt.hyper.sigma_n).ln(),
        ];
        for ((x, p), jac) in rs
            .test_points
            .iter()
            .zip(&opt.predictions)
            .zip(&opt.prediction_jacobian)
        {
            let (mean, sd) = m.predict(*x).expect("predict");
            let dot = |g: &[f64; 3]| g[0] * dt[0] + g[1] * dt[1] + g[2] * dt[2];
            let mean_ref = p.mean + dot(&jac.mean);
            let sd_ref = p.sd + dot(&jac.sd);
            max_mean_raw = max_mean_raw.max((mean - p.mean).abs());
            max_mean = max_mean.max((mean - mean_ref).abs());
            max_sd = max_sd.max((sd - sd_ref).abs());
            if (mean - mean_ref).abs() > TOL_OPT_PRED || (sd - sd_ref).abs() > TOL_OPT_PRED {
                failures.push(format!(
                    "{} at {x:?}: prediction ({mean}, {sd}) vs reference ({mean_ref}, {sd_ref}) \
                     [uncorrected ({}, {})]",
                    rs.name, p.mean, p.sd
                ));
            }
        }
    }
    println!(
        "max prediction errors at the optimum (first-order corrected): mean {max_mean:.2e}, sd {max_sd:.2e}; \
         uncorrected mean {max_mean_raw:.2e}"
    );
    assert_eq!(checked, expected_sets, "data sets in this class");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
