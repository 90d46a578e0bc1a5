//! The random-intercept LMM against statsmodels' `MixedLM.fit(reml=False)` and an independent numpy
//! profile-likelihood solution, on the data sets in `tests/fixtures/lme/reference.json`
//! (regenerate with `tests/fixtures/lme/make_reference.py`, see the README there).
//!
//! Run with `--nocapture` to see the measured deviations.

use gaitcue_analysis::lme::{likelihood_ratio_test_with_levels, LmeData, LrTest, Z_975};
use serde_json::Value;
use std::collections::BTreeMap;

/// Required agreement with statsmodels (absolute).
const TOL_STATSMODELS: f64 = 1e-4;
/// Required agreement with the exact profile solution computed in numpy (absolute).
const TOL_PROFILE: f64 = 1e-8;

fn reference() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/lme/reference.json"
    );
    let text = std::fs::read_to_string(path).expect("reference.json (run make_reference.py)");
    serde_json::from_str(&text).expect("valid JSON")
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_owned())
        .collect()
}

fn data_of(ds: &Value) -> LmeData {
    let d = &ds["data"];
    LmeData {
        y: d["y"].as_array().unwrap().iter().map(f).collect(),
        group: strings(&d["participant"]),
        level: strings(&d["method"]),
    }
}

/// Records the largest deviation per quantity and fails on any above its tolerance.
#[derive(Default)]
struct Deviations {
    max: BTreeMap<String, f64>,
    failures: Vec<String>,
}

impl Deviations {
    fn check(&mut self, dataset: &str, what: &str, ours: f64, theirs: f64, tol: f64) {
        let dev = (ours - theirs).abs();
        let slot = self.max.entry(what.to_owned()).or_insert(0.0);
        *slot = slot.max(dev);
        if dev.is_nan() || dev > tol {
            self.failures
                .push(format!("{dataset}: {what}: ours {ours:.12e}, reference {theirs:.12e}, |diff| {dev:.3e} > {tol:.0e}"));
        }
    }

    fn finish(self, title: &str) {
        eprintln!("max |ours - {title}|:");
        for (k, v) in &self.max {
            eprintln!("  {k:28} {v:.3e}");
        }
        assert!(self.failures.is_empty(), "{}", self.failures.join("\n"));
    }
}

fn fit(ds: &Value) -> LrTest {
    let levels = strings(&ds["levels"]);
    assert_eq!(levels[0], ds["reference_level"].as_str().unwrap());
    let data = data_of(ds);
    assert_eq!(data.len() as u64, ds["n_obs"].as_u64().unwrap());
    likelihood_ratio_test_with_levels(&data, &levels).expect("fit")
}

#[test]
fn matches_statsmodels() {
    let reference = reference();
    let datasets = reference["datasets"].as_array().unwrap();
    assert!(datasets.len() >= 4);
    let mut dev = Deviations::default();
    for ds in datasets {
        let name = ds["name"].as_str().unwrap();
        let t = fit(ds);
        let sm = &ds["statsmodels"];
        let (full, null) = (&sm["full"], &sm["null"]);
        for e in &t.full.fixed {
            let n = e.name.as_str();
            let (lo, hi) = (f(&full["ci"][n][0]), f(&full["ci"][n][1]));
            dev.check(
                name,
                "estimate",
                e.estimate,
                f(&full["params"][n]),
                TOL_STATSMODELS,
            );
            // statsmodels inverts the observed information in (b, lambda): like for like ...
            let se_obs = e
                .se_observed
                .expect("observed information positive definite");
            dev.check(
                name,
                "se_observed",
                se_obs,
                f(&full["bse"][n]),
                TOL_STATSMODELS,
            );
            dev.check(
                name,
                "ci_low (se_observed)",
                e.estimate - Z_975 * se_obs,
                lo,
                TOL_STATSMODELS,
            );
            dev.check(
                name,
                "ci_high (se_observed)",
                e.estimate + Z_975 * se_obs,
                hi,
                TOL_STATSMODELS,
            );
            // ... while `se` is s_e^2 (X'V^-1 X)^-1: equal for balanced data, ~5e-5 apart on the
            // unbalanced fixture (a formula difference, not an error; see README).
            dev.check(
                name,
                "se (model-based)",
                e.se,
                f(&full["bse"][n]),
                TOL_STATSMODELS,
            );
            dev.check(name, "ci_low (model-based)", e.ci_low, lo, TOL_STATSMODELS);
            dev.check(
                name,
                "ci_high (model-based)",
                e.ci_high,
                hi,
                TOL_STATSMODELS,
            );
        }
        dev.check(
            name,
            "llf full",
            t.full.log_likelihood,
            f(&full["llf"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "llf null",
            t.null.log_likelihood,
            f(&null["llf"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "ranef_sd full",
            t.ranef_sd,
            f(&full["ranef_sd"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "ranef_sd null",
            t.null.ranef_sd,
            f(&null["ranef_sd"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "resid_sd full",
            t.resid_sd,
            f(&full["resid_sd"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "resid_sd null",
            t.null.resid_sd,
            f(&null["resid_sd"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "null intercept",
            t.null.fixed[0].estimate,
            f(&null["params"]["Intercept"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "lr_stat",
            t.lr_stat,
            f(&sm["lr_stat"]),
            TOL_STATSMODELS,
        );
        dev.check(
            name,
            "p_value",
            t.p_value,
            f(&sm["p_value"]),
            TOL_STATSMODELS,
        );
        let p_ref = f(&sm["p_value"]);
        dev.check(
            name,
            "p_value (relative)",
            t.p_value / p_ref,
            1.0,
            TOL_STATSMODELS,
        );
        assert_eq!(t.df as u64, sm["df"].as_u64().unwrap(), "{name}");
        assert!((Z_975 - f(&reference["generator"]["z975"])).abs() < 1e-15);
    }
    dev.finish("statsmodels");
}

#[test]
fn matches_exact_profile_solution() {
    let reference = reference();
    let mut dev = Deviations::default();
    for ds in reference["datasets"].as_array().unwrap() {
        let name = ds["name"].as_str().unwrap();
        let t = fit(ds);
        let pr = &ds["profile"];
        let (full, null) = (&pr["full"], &pr["null"]);
        for e in &t.full.fixed {
            let n = e.name.as_str();
            dev.check(
                name,
                "estimate",
                e.estimate,
                f(&full["params"][n]),
                TOL_PROFILE,
            );
            dev.check(name, "se", e.se, f(&full["bse_model"][n]), TOL_PROFILE);
            dev.check(
                name,
                "se_observed",
                e.se_observed.unwrap(),
                f(&full["bse_observed"][n]),
                TOL_PROFILE,
            );
        }
        dev.check(
            name,
            "llf full",
            t.full.log_likelihood,
            f(&full["llf"]),
            TOL_PROFILE,
        );
        dev.check(
            name,
            "llf null",
            t.null.log_likelihood,
            f(&null["llf"]),
            TOL_PROFILE,
        );
        dev.check(
            name,
            "lambda full",
            t.full.variance_ratio,
            f(&full["lam"]),
            TOL_PROFILE,
        );
        dev.check(
            name,
            "lambda null",
            t.null.variance_ratio,
            f(&null["lam"]),
            TOL_PROFILE,
        );
        dev.check(
            name,
            "ranef_sd full",
            t.ranef_sd,
            f(&full["ranef_sd"]),
            TOL_PROFILE,
        );
        dev.check(
            name,
            "ranef_sd null",
            t.null.ranef_sd,
            f(&null["ranef_sd"]),
            TOL_PROFILE,
        );
        dev.check(
            name,
            "resid_sd full",
            t.resid_sd,
            f(&full["resid_sd"]),
            TOL_PROFILE,
        );
        dev.check(name, "lr_stat", t.lr_stat, f(&pr["lr_stat"]), TOL_PROFILE);
        dev.check(name, "p_value", t.p_value, f(&pr["p_value"]), TOL_PROFILE);
        assert_eq!(t.full.on_boundary, f(&full["lam"]) == 0.0, "{name}");
    }
    dev.finish("numpy profile");
}

#[test]
fn boundary_data_set_is_on_the_boundary() {
    let reference = reference();
    let ds = reference["datasets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["name"].as_str().unwrap().contains("boundary"))
        .expect("a boundary data set");
    let t = fit(ds);
    assert!(t.full.on_boundary);
    assert_eq!(t.ranef_sd, 0.0);
    assert!(f(&ds["profile"]["full"]["score_at_0"]) < 0.0);
}

#[test]
fn three_level_data_set_has_two_df() {
    let reference = reference();
    let ds = reference["datasets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["levels"].as_array().unwrap().len() == 3)
        .expect("a three-level data set");
    let t = fit(ds);
    assert_eq!(t.df, 2);
    assert_eq!(t.effects.len(), 2);
}
