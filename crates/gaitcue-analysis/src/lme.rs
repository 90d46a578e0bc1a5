//! Linear mixed model with a random intercept per participant, fitted by maximum likelihood (SPEC §7).
//!
//! The model is
//!
//! ```text
//! y_ij = x_ij' b + u_i + e_ij,   u_i ~ N(0, s_u²),  e_ij ~ N(0, s_e²)
//! ```
//!
//! with one categorical fixed factor (the cueing method) in treatment coding: an intercept (the
//! reference level's mean) and one dummy per other level. Groups (participants) may be unbalanced and
//! cells may be missing.
//!
//! # Method
//!
//! The marginal covariance of group `i` is `s_e² V_i` with `V_i = I + λ J` (`J` all ones,
//! `λ = s_u² / s_e²`), so `V_i⁻¹ = I − λ/(1 + λ n_i) J` (Sherman–Morrison) and `|V_i| = 1 + λ n_i`.
//! For fixed `λ`, `b` is the GLS estimate and `s_e² = r'V⁻¹r / n` in closed form, which leaves the
//! profile log-likelihood
//!
//! ```text
//! ℓ(λ) = −n/2 (ln 2π + 1 + ln(r'V⁻¹r / n)) − ½ Σ_i ln(1 + λ n_i)
//! ```
//!
//! a function of one bounded variable `λ ≥ 0`. It is scanned on a log grid (plus `λ = 0`), and the best
//! grid interval is solved to machine precision from the analytic score
//!
//! ```text
//! dℓ/dλ = n/2 · Σ_i (S_i / (1 + λ n_i))² / r'V⁻¹r − ½ Σ_i n_i / (1 + λ n_i),   S_i = Σ_j r_ij
//! ```
//!
//! with Brent's root finder; the maximum is on the boundary `λ = 0` when the best grid point is 0 and
//! the score there is not positive. Only `p × p` matrices are formed (`p` = number of fixed effects);
//! every evaluation is `O(n p + m p²)`. Quadratic forms use within-group centring, so they stay accurate
//! for large `λ`.
//!
//! # Standard errors
//!
//! [`FixedEffect::se`] is the ML model-based covariance `s_e² (X'V⁻¹X)⁻¹` (what nlme and lme4 report,
//! with the ML `s_e²`). [`FixedEffect::se_observed`] inverts the observed information of the profile
//! likelihood in `(b, λ)`, which is what statsmodels' `MixedLM.fit(reml=False)` reports: the two agree
//! exactly for balanced data and differ slightly when groups are unbalanced (up to 0.3 % relative on the
//! reference fixture with 8 of 100 rows missing), because
//! the cross-derivative `∂²ℓ/∂b∂λ = −(n/Q) Σ_i s_i S_i / (1 + λ n_i)²` is then not zero. 95 % intervals
//! use `se` and the normal quantile `z_0.975`, like statsmodels' `conf_int`.

// Index loops over groups and design columns read more plainly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};
use std::collections::HashMap;
use thiserror::Error;

/// The 0.975 quantile of the standard normal distribution (`scipy.stats.norm.ppf(0.975)`).
pub const Z_975: f64 = 1.959_963_984_540_054;

/// Name of the intercept term in [`LmeFit::fixed`].
pub const INTERCEPT: &str = "Intercept";

/// Observations in long format: one row per trial.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LmeData {
    /// Response (already transformed, e.g. `sqrt(MAE)`).
    pub y: Vec<f64>,
    /// Grouping factor (participant id); one random intercept per distinct value.
    pub group: Vec<String>,
    /// Level of the fixed factor (cueing method).
    pub level: Vec<String>,
}

impl LmeData {
    /// An empty data set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends one observation.
    pub fn push(&mut self, group: impl Into<String>, level: impl Into<String>, y: f64) {
        self.group.push(group.into());
        self.level.push(level.into());
        self.y.push(y);
    }

    /// Number of observations (length of `y`).
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// True when there are no observations.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }
}

/// Why a model could not be fitted.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LmeError {
    /// `y`, `group` and `level` differ in length.
    #[error("data columns differ in length: y {y}, group {group}, level {level}")]
    LengthMismatch {
        /// Length of `y`.
        y: usize,
        /// Length of `group`.
        group: usize,
        /// Length of `level`.
        level: usize,
    },
    /// No observations at all.
    #[error("no observations")]
    Empty,
    /// A response value is NaN or infinite.
    #[error("response y[{index}] is not finite ({value})")]
    NonFiniteResponse {
        /// Row of the offending value.
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// The requested reference level does not occur in the data.
    #[error("reference level {0:?} does not occur in the data")]
    UnknownReferenceLevel(String),
    /// Only one level of the factor occurs, so there is no effect to estimate.
    #[error("the factor has only one level ({0:?}); at least two are needed")]
    OneLevel(String),
    /// A data row has a level that is not in the explicit level list.
    #[error("level {0:?} occurs in the data but not in the level list")]
    UnknownLevel(String),
    /// A level is listed twice in the explicit level list.
    #[error("level {0:?} is listed more than once")]
    DuplicateLevel(String),
    /// A listed level has no observations, so its dummy column is all zero.
    #[error("singular design: level {0:?} has no observations")]
    EmptyLevel(String),
    /// The fixed-effects design matrix is (numerically) rank deficient.
    #[error("singular design: {0}")]
    SingularDesign(String),
    /// Fewer observations than fixed effects plus one.
    #[error("too few observations: {n} for {p} fixed effects")]
    TooFewObservations {
        /// Number of observations.
        n: usize,
        /// Number of fixed effects.
        p: usize,
    },
    /// Every group has one observation, so `s_u²` and `s_e²` cannot be told apart.
    #[error("every group has a single observation: random-intercept and residual variances are not identifiable")]
    NoReplication,
    /// The fixed effects reproduce the data exactly.
    #[error("residual variance is zero: the fixed effects fit the data exactly")]
    ZeroResidualVariance,
    /// The likelihood keeps increasing as `s_u² / s_e²` grows (no within-group variation left).
    #[error("the likelihood is unbounded in the random-intercept variance (no within-group residual variation)")]
    UnboundedRandomEffect,
}

/// One fixed-effect coefficient.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FixedEffect {
    /// `"Intercept"` or the level name (its difference to the reference level).
    pub name: String,
    /// ML estimate.
    pub estimate: f64,
    /// Standard error from `s_e² (X'V⁻¹X)⁻¹`.
    pub se: f64,
    /// `estimate − z_0.975 · se`.
    pub ci_low: f64,
    /// `estimate + z_0.975 · se`.
    pub ci_high: f64,
    /// Wald statistic `estimate / se`.
    pub z: f64,
    /// Two-sided normal p-value of `z`.
    pub p_value: f64,
    /// Standard error from the observed information in `(b, λ)` (statsmodels' choice); `None` when
    /// that information is not positive definite.
    pub se_observed: Option<f64>,
}

/// A fitted random-intercept model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LmeFit {
    /// Intercept first, then one coefficient per non-reference level in [`LmeFit::levels`] order.
    pub fixed: Vec<FixedEffect>,
    /// Factor levels, reference first; empty for the intercept-only model.
    pub levels: Vec<String>,
    /// Maximised log-likelihood (full Gaussian likelihood, constants included).
    pub log_likelihood: f64,
    /// `λ = s_u² / s_e²` at the optimum.
    pub variance_ratio: f64,
    /// Random-intercept variance `s_u²`.
    pub ranef_var: f64,
    /// Random-intercept standard deviation `s_u`.
    pub ranef_sd: f64,
    /// Residual variance `s_e²` (ML, divisor `n`).
    pub resid_var: f64,
    /// Residual standard deviation `s_e`.
    pub resid_sd: f64,
    /// True when the optimum is on the boundary `s_u² = 0`.
    pub on_boundary: bool,
    /// Number of observations.
    pub n_obs: usize,
    /// Number of groups.
    pub n_groups: usize,
    /// Model-based covariance of the fixed effects, row-major, in [`LmeFit::fixed`] order.
    pub cov_fixed: Vec<Vec<f64>>,
}

impl LmeFit {
    /// The coefficient called `name` (`"Intercept"` or a level).
    pub fn effect(&self, name: &str) -> Option<&FixedEffect> {
        self.fixed.iter().find(|e| e.name == name)
    }

    /// The reference level, if the model has a factor.
    pub fn reference_level(&self) -> Option<&str> {
        self.levels.first().map(String::as_str)
    }
}

/// Likelihood-ratio test of the factor: full model against intercept + random intercept, both by ML.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LrTest {
    /// `2 (ℓ_full − ℓ_null)`.
    pub lr_stat: f64,
    /// Degrees of freedom: number of non-reference levels.
    pub df: usize,
    /// Upper tail of χ²(df) at `lr_stat`.
    pub p_value: f64,
    /// Random-intercept SD of the full model.
    pub ranef_sd: f64,
    /// Residual SD of the full model.
    pub resid_sd: f64,
    /// Each non-reference level against the reference (full model).
    pub effects: Vec<FixedEffect>,
    /// The full model.
    pub full: LmeFit,
    /// The model without the factor.
    pub null: LmeFit,
}

impl LrTest {
    /// The contrast of `level` against the reference.
    pub fn effect(&self, level: &str) -> Option<&FixedEffect> {
        self.effects.iter().find(|e| e.name == level)
    }
}

/// Fits `y ~ level + (1 | group)` by ML with `reference_level` as the reference; the other levels are
/// ordered by first appearance in the data.
pub fn fit_random_intercept(data: &LmeData, reference_level: &str) -> Result<LmeFit, LmeError> {
    let levels = levels_by_appearance(data, reference_level)?;
    fit_random_intercept_with_levels(data, &levels)
}

/// Fits `y ~ level + (1 | group)` by ML with the levels in the given order, the first being the
/// reference. Every data row must have a listed level and every listed level must occur.
pub fn fit_random_intercept_with_levels<S: AsRef<str>>(
    data: &LmeData,
    levels: &[S],
) -> Result<LmeFit, LmeError> {
    validate(data)?;
    let levels: Vec<String> = levels.iter().map(|s| s.as_ref().to_owned()).collect();
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (j, lev) in levels.iter().enumerate() {
        if index.insert(lev.as_str(), j).is_some() {
            return Err(LmeError::DuplicateLevel(lev.clone()));
        }
    }
    let Some(reference) = levels.first() else {
        return Err(LmeError::SingularDesign("no levels given".into()));
    };
    let mut counts = vec![0usize; levels.len()];
    let mut codes = Vec::with_capacity(data.len());
    for lev in &data.level {
        let j = *index
            .get(lev.as_str())
            .ok_or_else(|| LmeError::UnknownLevel(lev.clone()))?;
        counts[j] += 1;
        codes.push(j);
    }
    if counts[0] == 0 {
        return Err(LmeError::UnknownReferenceLevel(reference.clone()));
    }
    if levels.len() == 1 {
        return Err(LmeError::OneLevel(reference.clone()));
    }
    if let Some(j) = counts.iter().position(|&c| c == 0) {
        return Err(LmeError::EmptyLevel(levels[j].clone()));
    }
    let p = levels.len();
    let mut x = vec![0.0; data.len() * p];
    for (row, &j) in codes.iter().enumerate() {
        x[row * p] = 1.0;
        if j > 0 {
            x[row * p + j] = 1.0;
        }
    }
    let mut names = vec![INTERCEPT.to_owned()];
    names.extend(levels[1..].iter().cloned());
    let problem = Problem::new(&data.y, &data.group, x, p)?;
    let mut fit = problem.fit(names)?;
    fit.levels = levels;
    Ok(fit)
}

/// Fits `y ~ 1 + (1 | group)` by ML (the null model of the likelihood-ratio test).
pub fn fit_intercept_only(data: &LmeData) -> Result<LmeFit, LmeError> {
    validate(data)?;
    let problem = Problem::new(&data.y, &data.group, vec![1.0; data.len()], 1)?;
    problem.fit(vec![INTERCEPT.to_owned()])
}

/// Fits the full and null models and tests the factor by the likelihood ratio (χ², df = levels − 1).
/// Non-reference levels are ordered by first appearance.
pub fn likelihood_ratio_test(data: &LmeData, reference_level: &str) -> Result<LrTest, LmeError> {
    let levels = levels_by_appearance(data, reference_level)?;
    likelihood_ratio_test_with_levels(data, &levels)
}

/// As [`likelihood_ratio_test`] with an explicit level order (reference first).
pub fn likelihood_ratio_test_with_levels<S: AsRef<str>>(
    data: &LmeData,
    levels: &[S],
) -> Result<LrTest, LmeError> {
    let full = fit_random_intercept_with_levels(data, levels)?;
    let null = fit_intercept_only(data)?;
    let df = full.fixed.len() - 1;
    // Nested models at their global maxima: ℓ_full ≥ ℓ_null up to rounding.
    let lr_stat = (2.0 * (full.log_likelihood - null.log_likelihood)).max(0.0);
    let p_value = ChiSquared::new(df as f64)
        .expect("df ≥ 1 is a valid chi-square parameter")
        .sf(lr_stat);
    Ok(LrTest {
        lr_stat,
        df,
        p_value,
        ranef_sd: full.ranef_sd,
        resid_sd: full.resid_sd,
        effects: full.fixed[1..].to_vec(),
        full,
        null,
    })
}

fn validate(data: &LmeData) -> Result<(), LmeError> {
    let (ny, ng, nl) = (data.y.len(), data.group.len(), data.level.len());
    if ny != ng || ny != nl {
        return Err(LmeError::LengthMismatch {
            y: ny,
            group: ng,
            level: nl,
        });
    }
    if ny == 0 {
        return Err(LmeError::Empty);
    }
    if let Some((index, &value)) = data.y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(LmeError::NonFiniteResponse { index, value });
    }
    Ok(())
}

fn levels_by_appearance(data: &LmeData, reference: &str) -> Result<Vec<String>, LmeError> {
    validate(data)?;
    if !data.level.iter().any(|l| l == reference) {
        return Err(LmeError::UnknownReferenceLevel(reference.to_owned()));
    }
    let mut levels = vec![reference.to_owned()];
    for lev in &data.level {
        if !levels.contains(lev) {
            levels.push(lev.clone());
        }
    }
    Ok(levels)
}

/// The data reduced to what every likelihood evaluation needs.
struct Problem<'a> {
    y: &'a [f64],
    /// Row-major `n × p` design.
    x: Vec<f64>,
    p: usize,
    group: Vec<usize>,
    /// `n_i`.
    sizes: Vec<f64>,
    /// `s_i = X_i' 1`, row-major `m × p`.
    sx: Vec<f64>,
    /// `t_i = 1' y_i`.
    sy: Vec<f64>,
    /// Within-group cross products `Σ_i X_i'(I − J/n_i)X_i`.
    wxx: DMatrix<f64>,
    /// `Σ_i X_i'(I − J/n_i)y_i`.
    wxy: DVector<f64>,
}

/// Everything computed at one `λ`.
struct Eval {
    ll: f64,
    score: f64,
    b: DVector<f64>,
    /// `r'V⁻¹r`.
    q: f64,
    /// `X'V⁻¹X`.
    a: DMatrix<f64>,
    /// Per-group residual sums `S_i`.
    s: Vec<f64>,
}

impl<'a> Problem<'a> {
    fn new(y: &'a [f64], groups: &[String], x: Vec<f64>, p: usize) -> Result<Self, LmeError> {
        let n = y.len();
        let mut index: HashMap<&str, usize> = HashMap::new();
        let group: Vec<usize> = groups
            .iter()
            .map(|g| {
                let next = index.len();
                *index.entry(g.as_str()).or_insert(next)
            })
            .collect();
        let m = index.len();
        if n <= p {
            return Err(LmeError::TooFewObservations { n, p });
        }
        let mut sizes = vec![0.0; m];
        let mut sx = vec![0.0; m * p];
        let mut sy = vec![0.0; m];
        for (row, &g) in group.iter().enumerate() {
            sizes[g] += 1.0;
            sy[g] += y[row];
            for k in 0..p {
                sx[g * p + k] += x[row * p + k];
            }
        }
        if sizes.iter().all(|&c| c == 1.0) {
            return Err(LmeError::NoReplication);
        }
        let mut wxx = DMatrix::zeros(p, p);
        let mut wxy = DVector::zeros(p);
        let mut xc = vec![0.0; p];
        for (row, &g) in group.iter().enumerate() {
            let ni = sizes[g];
            for k in 0..p {
                xc[k] = x[row * p + k] - sx[g * p + k] / ni;
            }
            let yc = y[row] - sy[g] / ni;
            for k in 0..p {
                wxy[k] += xc[k] * yc;
                for l in 0..p {
                    wxx[(k, l)] += xc[k] * xc[l];
                }
            }
        }
        let problem = Self {
            y,
            x,
            p,
            group,
            sizes,
            sx,
            sy,
            wxx,
            wxy,
        };
        // Rank check on the ordinary least-squares cross products X'X (λ = 0).
        let mut xtx = DMatrix::<f64>::zeros(p, p);
        for row in 0..n {
            let xr = &problem.x[row * p..(row + 1) * p];
            for k in 0..p {
                for l in 0..p {
                    xtx[(k, l)] += xr[k] * xr[l];
                }
            }
        }
        let scale: Vec<f64> = (0..p).map(|k| xtx[(k, k)].sqrt()).collect();
        if scale.contains(&0.0) {
            return Err(LmeError::SingularDesign(
                "a design column is all zero".into(),
            ));
        }
        let corr = DMatrix::from_fn(p, p, |k, l| xtx[(k, l)] / (scale[k] * scale[l]));
        let eig = corr.symmetric_eigenvalues();
        let min = eig.iter().cloned().fold(f64::INFINITY, f64::min);
        if min <= 1e-10 {
            return Err(LmeError::SingularDesign(format!(
                "design columns are linearly dependent (smallest eigenvalue of the scaled X'X {min:.3e})"
            )));
        }
        let yy: f64 = y.iter().map(|v| v * v).sum();
        let q0 = problem.eval(0.0)?.q;
        if q0 <= 1e-24 * yy || q0 == 0.0 {
            return Err(LmeError::ZeroResidualVariance);
        }
        Ok(problem)
    }

    fn n(&self) -> f64 {
        self.y.len() as f64
    }

    /// GLS at variance ratio `lam`: `b`, `r'V⁻¹r`, profile log-likelihood and its score.
    fn eval(&self, lam: f64) -> Result<Eval, LmeError> {
        let p = self.p;
        let m = self.sizes.len();
        let mut a = self.wxx.clone();
        let mut rhs = self.wxy.clone();
        for g in 0..m {
            let ni = self.sizes[g];
            let wi = 1.0 / (1.0 + lam * ni);
            let si = &self.sx[g * p..(g + 1) * p];
            let f = wi / ni;
            for k in 0..p {
                rhs[k] += f * si[k] * self.sy[g];
                for l in 0..p {
                    a[(k, l)] += f * si[k] * si[l];
                }
            }
        }
        let chol = a.clone().cholesky().ok_or_else(|| {
            LmeError::SingularDesign(format!("X'V⁻¹X is not positive definite at λ = {lam:e}"))
        })?;
        let b = chol.solve(&rhs);
        // Residual sums per group, then the within-group part of r'V⁻¹r around each group mean.
        let mut s = vec![0.0; m];
        let mut resid = vec![0.0; self.y.len()];
        for (row, &g) in self.group.iter().enumerate() {
            let xr = &self.x[row * p..(row + 1) * p];
            let fitted: f64 = xr.iter().zip(b.iter()).map(|(xv, bv)| xv * bv).sum();
            resid[row] = self.y[row] - fitted;
            s[g] += resid[row];
        }
        let mut within = 0.0;
        for (row, &g) in self.group.iter().enumerate() {
            let d = resid[row] - s[g] / self.sizes[g];
            within += d * d;
        }
        let mut between = 0.0;
        let mut logdet = 0.0;
        let mut sum_nw = 0.0;
        let mut sum_sw2 = 0.0;
        for g in 0..m {
            let ni = self.sizes[g];
            let wi = 1.0 / (1.0 + lam * ni);
            between += wi * s[g] * s[g] / ni;
            logdet += (lam * ni).ln_1p();
            sum_nw += ni * wi;
            sum_sw2 += (s[g] * wi).powi(2);
        }
        let q = within + between;
        let n = self.n();
        let ll = -0.5 * n * ((2.0 * std::f64::consts::PI).ln() + 1.0 + (q / n).ln()) - 0.5 * logdet;
        let score = 0.5 * n * sum_sw2 / q - 0.5 * sum_nw;
        Ok(Eval {
            ll,
            score,
            b,
            q,
            a,
            s,
        })
    }

    fn ll(&self, lam: f64) -> Result<f64, LmeError> {
        Ok(self.eval(lam)?.ll)
    }

    fn score(&self, lam: f64) -> Result<f64, LmeError> {
        Ok(self.eval(lam)?.score)
    }

    /// The ML variance ratio `λ̂ ≥ 0`.
    fn maximise(&self) -> Result<f64, LmeError> {
        // λ = 0 and 10^-6 … 10^6 in steps of 10^(1/8).
        let mut grid: Vec<f64> = std::iter::once(0.0)
            .chain((0..=96).map(|k| 10f64.powf(-6.0 + 0.125 * k as f64)))
            .collect();
        let mut lls = grid
            .iter()
            .map(|&l| self.ll(l))
            .collect::<Result<Vec<_>, _>>()?;
        let mut best = argmax(&lls);
        // The maximum beyond the grid: extend upwards until the score turns negative.
        while best == grid.len() - 1 {
            let last = grid[best];
            if last >= 1e12 {
                return Err(LmeError::UnboundedRandomEffect);
            }
            grid.push(last * 10.0);
            lls.push(self.ll(last * 10.0)?);
            best = argmax(&lls);
        }
        if best == 0 && self.score(0.0)? <= 0.0 {
            return Ok(0.0);
        }
        let lo = grid[best.saturating_sub(1)];
        let hi = grid[best + 1];
        let (s_lo, s_hi) = (self.score(lo)?, self.score(hi)?);
        let lam = if s_lo > 0.0 && s_hi < 0.0 {
            brent_root(|l| self.score(l), lo, hi, s_lo, s_hi)?
        } else {
            golden_max(|l| self.ll(l), lo, hi)?
        };
        // Never return something worse than the best grid point.
        if self.ll(lam)? >= lls[best] {
            Ok(lam)
        } else {
            Ok(grid[best])
        }
    }

    fn fit(&self, names: Vec<String>) -> Result<LmeFit, LmeError> {
        let lam = self.maximise()?;
        let e = self.eval(lam)?;
        if e.q.is_nan() || e.q <= 0.0 {
            return Err(LmeError::ZeroResidualVariance);
        }
        let n = self.n();
        let p = self.p;
        let s2 = e.q / n;
        let a_inv =
            e.a.clone()
                .cholesky()
                .ok_or_else(|| LmeError::SingularDesign("X'V⁻¹X is not positive definite".into()))?
                .inverse();
        let cov = &a_inv * s2;
        let se_obs = self.observed_se(lam, &e);
        let normal = Normal::new(0.0, 1.0).expect("standard normal");
        let fixed = (0..p)
            .map(|k| {
                let estimate = e.b[k];
                let se = cov[(k, k)].sqrt();
                let z = estimate / se;
                FixedEffect {
                    name: names[k].clone(),
                    estimate,
                    se,
                    ci_low: estimate - Z_975 * se,
                    ci_high: estimate + Z_975 * se,
                    z,
                    p_value: 2.0 * normal.sf(z.abs()),
                    se_observed: se_obs.as_ref().map(|v| v[k]),
                }
            })
            .collect();
        let ranef_var = lam * s2;
        Ok(LmeFit {
            fixed,
            levels: Vec::new(),
            log_likelihood: e.ll,
            variance_ratio: lam,
            ranef_var,
            ranef_sd: ranef_var.sqrt(),
            resid_var: s2,
            resid_sd: s2.sqrt(),
            on_boundary: lam == 0.0,
            n_obs: self.y.len(),
            n_groups: self.sizes.len(),
            cov_fixed: (0..p)
                .map(|k| (0..p).map(|l| cov[(k, l)]).collect())
                .collect(),
        })
    }

    /// Fixed-effect SEs from the inverse observed information of the profile log-likelihood in
    /// `(b, λ)` (the fixed-effect block, via the Schur complement of the `λ` entry).
    fn observed_se(&self, lam: f64, e: &Eval) -> Option<Vec<f64>> {
        let n = self.n();
        let p = self.p;
        let q = e.q;
        let mut h = DVector::<f64>::zeros(p);
        let mut q_l = 0.0;
        let mut q_ll = 0.0;
        let mut det_ll = 0.0;
        for g in 0..self.sizes.len() {
            let ni = self.sizes[g];
            let wi = 1.0 / (1.0 + lam * ni);
            let si = &self.sx[g * p..(g + 1) * p];
            for k in 0..p {
                h[k] += wi * wi * e.s[g] * si[k];
            }
            q_l -= (wi * e.s[g]).powi(2);
            q_ll += 2.0 * ni * wi.powi(3) * e.s[g] * e.s[g];
            det_ll += (ni * wi).powi(2);
        }
        h *= n / q; // −∂²ℓ/∂b∂λ
        let d = 0.5 * n * (q_ll / q - q_l * q_l / (q * q)) - 0.5 * det_ll; // −∂²ℓ/∂λ²
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let info = &e.a * (n / q) - &h * h.transpose() / d;
        let inv = info.cholesky()?.inverse();
        Some((0..p).map(|k| inv[(k, k)].sqrt()).collect())
    }
}

fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// Brent's root finder (zeroin) on `[a, b]` with `f(a) f(b) < 0`, to machine precision.
fn brent_root<F>(f: F, mut a: f64, mut b: f64, mut fa: f64, mut fb: f64) -> Result<f64, LmeError>
where
    F: Fn(f64) -> Result<f64, LmeError>,
{
    let mut c = a;
    let mut fc = fa;
    let mut d = b - a;
    let mut e = d;
    for _ in 0..200 {
        if fb.signum() == fc.signum() {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 1e-300;
        let m = 0.5 * (c - b);
        if m.abs() <= tol || fb == 0.0 {
            return Ok(b);
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut pp, mut qq);
            if a == c {
                pp = 2.0 * m * s;
                qq = 1.0 - s;
            } else {
                let qa = fa / fc;
                let r = fb / fc;
                pp = s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0));
                qq = (qa - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if pp > 0.0 {
                qq = -qq;
            } else {
                pp = -pp;
            }
            if 2.0 * pp < (3.0 * m * qq - (tol * qq).abs()).min((e * qq).abs()) {
                e = d;
                d = pp / qq;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol { d } else { tol.copysign(m) };
        fb = f(b)?;
    }
    Ok(b)
}

/// Golden-section maximisation on `[lo, hi]` (fallback when the score does not bracket a root).
fn golden_max<F>(f: F, mut lo: f64, mut hi: f64) -> Result<f64, LmeError>
where
    F: Fn(f64) -> Result<f64, LmeError>,
{
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let mut f1 = f(x1)?;
    let mut f2 = f(x2)?;
    while hi - lo > 1e-12 * (1.0 + hi.abs()) {
        if f1 >= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = f(x1)?;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = f(x2)?;
        }
    }
    Ok(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Balanced `m × k` data, one observation per cell: `y = mu + a_i + b_j + e_ij` from a small
    /// deterministic generator.
    fn balanced(m: usize, levels: &[&str], participant_sd: f64) -> LmeData {
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut unif = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut data = LmeData::new();
        for i in 0..m {
            let a = participant_sd * (unif() - 0.5) * 3.4;
            for (j, lev) in levels.iter().enumerate() {
                let y = 1.0 + a + 0.1 * j as f64 + (unif() - 0.5);
                data.push(format!("P{i:02}"), *lev, y);
            }
        }
        data
    }

    /// Closed-form ML for the balanced two-way layout (one observation per cell):
    /// `s_e² = SSE / (m (k−1))`, `s_e² + k s_u² = SSA / m` (SSA between-participant sum of squares),
    /// unless that makes `s_u² < 0`, when `s_u² = 0` and `s_e² = (SSE + SSA) / (m k)`.
    /// Contrasts are the level-mean differences with `Var = 2 s_e² / m`; the intercept is the
    /// reference mean with `Var = (s_u² + s_e²) / m`.
    fn check_closed_form(data: &LmeData, levels: &[&str]) -> LmeFit {
        let m = data.len() / levels.len();
        let k = levels.len();
        let y = |i: usize, j: usize| data.y[i * k + j];
        let grand: f64 = data.y.iter().sum::<f64>() / (m * k) as f64;
        let row: Vec<f64> = (0..m)
            .map(|i| (0..k).map(|j| y(i, j)).sum::<f64>() / k as f64)
            .collect();
        let col: Vec<f64> = (0..k)
            .map(|j| (0..m).map(|i| y(i, j)).sum::<f64>() / m as f64)
            .collect();
        let ssa: f64 = row.iter().map(|r| k as f64 * (r - grand).powi(2)).sum();
        let mut sse = 0.0;
        for i in 0..m {
            for j in 0..k {
                sse += (y(i, j) - row[i] - col[j] + grand).powi(2);
            }
        }
        let mut se2 = sse / (m * (k - 1)) as f64;
        let mut su2 = (ssa / m as f64 - se2) / k as f64;
        if su2 < 0.0 {
            su2 = 0.0;
            se2 = (sse + ssa) / (m * k) as f64;
        }
        let fit = fit_random_intercept_with_levels(data, levels).unwrap();
        assert!(
            (fit.resid_var - se2).abs() < 1e-12,
            "{} {}",
            fit.resid_var,
            se2
        );
        assert!(
            (fit.ranef_var - su2).abs() < 1e-12,
            "{} {}",
            fit.ranef_var,
            su2
        );
        assert_eq!(fit.on_boundary, su2 == 0.0);
        let icpt = fit.effect(INTERCEPT).unwrap();
        assert!((icpt.estimate - col[0]).abs() < 1e-12);
        assert!((icpt.se - ((su2 + se2) / m as f64).sqrt()).abs() < 1e-12);
        for (j, lev) in levels.iter().enumerate().skip(1) {
            let e = fit.effect(lev).unwrap();
            assert!((e.estimate - (col[j] - col[0])).abs() < 1e-12);
            let se = (2.0 * se2 / m as f64).sqrt();
            assert!((e.se - se).abs() < 1e-12);
            // Balanced: the observed-information SE is the same.
            assert!((e.se_observed.unwrap() - se).abs() < 1e-10);
            assert!((e.ci_low - (e.estimate - Z_975 * se)).abs() < 1e-12);
            assert!((e.ci_high - (e.estimate + Z_975 * se)).abs() < 1e-12);
        }
        // Log-likelihood from the closed form.
        let n = (m * k) as f64;
        let tau = se2 + k as f64 * su2;
        let ll = -0.5
            * (n * (2.0 * std::f64::consts::PI).ln()
                + (m * (k - 1)) as f64 * se2.ln()
                + sse / se2
                + m as f64 * tau.ln()
                + ssa / tau);
        assert!(
            (fit.log_likelihood - ll).abs() < 1e-9,
            "{} {}",
            fit.log_likelihood,
            ll
        );
        fit
    }

    #[test]
    fn balanced_design_matches_closed_form() {
        let levels = ["fixed", "proportional", "adaptive-exp", "adaptive-cvg"];
        let fit = check_closed_form(&balanced(25, &levels, 0.8), &levels);
        assert!(!fit.on_boundary);
        assert!(fit.ranef_sd > 0.1);
    }

    #[test]
    fn balanced_design_on_boundary_matches_closed_form() {
        let levels = ["fixed", "proportional", "adaptive"];
        let mut found = false;
        // With no participant effect roughly half of the data sets have s_u² = 0 at the ML optimum.
        for m in 8..30 {
            let data = balanced(m, &levels, 0.0);
            let fit = check_closed_form(&data, &levels);
            found |= fit.on_boundary;
        }
        assert!(found, "no boundary case among the generated data sets");
    }

    #[test]
    fn optimum_beats_a_fine_grid() {
        let levels = ["a", "b", "c"];
        let mut data = balanced(12, &levels, 0.5);
        // Unbalance it.
        for idx in [35usize, 20, 7, 3] {
            data.y.remove(idx);
            data.group.remove(idx);
            data.level.remove(idx);
        }
        let fit = fit_random_intercept(&data, "a").unwrap();
        let mut x = vec![0.0; data.len() * 3];
        for (r, l) in data.level.iter().enumerate() {
            x[r * 3] = 1.0;
            match l.as_str() {
                "b" => x[r * 3 + 1] = 1.0,
                "c" => x[r * 3 + 2] = 1.0,
                _ => {}
            }
        }
        let prob = Problem::new(&data.y, &data.group, x, 3).unwrap();
        for k in 0..=4000 {
            let lam = if k == 0 {
                0.0
            } else {
                10f64.powf(-6.0 + k as f64 * 0.003)
            };
            assert!(prob.ll(lam).unwrap() <= fit.log_likelihood + 1e-12);
        }
        assert!(prob.score(fit.variance_ratio).unwrap().abs() < 1e-8);
    }

    #[test]
    fn likelihood_ratio_is_chi_square() {
        let levels = ["fixed", "proportional", "adaptive"];
        let data = balanced(20, &levels, 0.6);
        let t = likelihood_ratio_test(&data, "fixed").unwrap();
        assert_eq!(t.df, 2);
        let lr = 2.0 * (t.full.log_likelihood - t.null.log_likelihood);
        assert!((t.lr_stat - lr).abs() < 1e-12);
        // χ²(2) survival function is exp(−x/2).
        assert!((t.p_value - (-lr / 2.0).exp()).abs() < 1e-12);
        assert_eq!(t.effects.len(), 2);
        assert_eq!(t.effects[0].name, "proportional");
        assert_eq!(t.ranef_sd, t.full.ranef_sd);
        assert!(t.null.levels.is_empty());
        assert_eq!(t.full.reference_level(), Some("fixed"));
    }

    #[test]
    fn level_order_follows_first_appearance_or_list() {
        let mut data = LmeData::new();
        for (i, (g, l)) in [
            ("p1", "b"),
            ("p1", "a"),
            ("p1", "c"),
            ("p2", "c"),
            ("p2", "a"),
        ]
        .into_iter()
        .enumerate()
        {
            data.push(g, l, i as f64 * 0.7 + if g == "p2" { 0.3 } else { 0.0 });
        }
        data.push("p3", "b", 2.0);
        data.push("p3", "a", 1.1);
        let fit = fit_random_intercept(&data, "a").unwrap();
        assert_eq!(fit.levels, ["a", "b", "c"]);
        let fit = fit_random_intercept_with_levels(&data, &["a", "c", "b"]).unwrap();
        let names: Vec<_> = fit.fixed.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["Intercept", "c", "b"]);
    }

    #[test]
    fn row_order_does_not_matter() {
        let levels = ["fixed", "proportional", "adaptive-exp", "adaptive-cvg"];
        let mut data = balanced(10, &levels, 0.7);
        for idx in [33usize, 12, 5] {
            data.y.remove(idx);
            data.group.remove(idx);
            data.level.remove(idx);
        }
        let a = likelihood_ratio_test_with_levels(&data, &levels).unwrap();
        let n = data.len();
        let perm: Vec<usize> = (0..n).map(|i| (i * 7 + 3) % n).collect();
        let shuffled = LmeData {
            y: perm.iter().map(|&i| data.y[i]).collect(),
            group: perm.iter().map(|&i| data.group[i].clone()).collect(),
            level: perm.iter().map(|&i| data.level[i].clone()).collect(),
        };
        let b = likelihood_ratio_test_with_levels(&shuffled, &levels).unwrap();
        assert!((a.lr_stat - b.lr_stat).abs() < 1e-10);
        assert!((a.full.log_likelihood - b.full.log_likelihood).abs() < 1e-10);
        assert!((a.ranef_sd - b.ranef_sd).abs() < 1e-10);
        for (x, y) in a.effects.iter().zip(&b.effects) {
            assert_eq!(x.name, y.name);
            assert!((x.estimate - y.estimate).abs() < 1e-12);
            assert!((x.se - y.se).abs() < 1e-12);
            assert!((x.se_observed.unwrap() - y.se_observed.unwrap()).abs() < 1e-10);
        }
        // Unbalanced: the two SE flavours differ, but only slightly.
        let e = &a.effects[0];
        assert!((e.se - e.se_observed.unwrap()).abs() < 0.05 * e.se);
    }

    #[test]
    fn normal_quantile_constant() {
        let q = Normal::new(0.0, 1.0).unwrap().inverse_cdf(0.975);
        assert!((q - Z_975).abs() < 1e-9, "{q}");
    }

    #[test]
    fn errors_say_what_is_wrong() {
        let levels = ["fixed", "proportional"];
        let good = balanced(5, &levels, 0.5);

        assert_eq!(
            fit_random_intercept(&LmeData::new(), "fixed"),
            Err(LmeError::Empty)
        );
        assert_eq!(fit_intercept_only(&LmeData::new()), Err(LmeError::Empty));

        let mut d = good.clone();
        d.y[3] = f64::NAN;
        assert!(matches!(
            fit_random_intercept(&d, "fixed"),
            Err(LmeError::NonFiniteResponse { index: 3, .. })
        ));
        d.y[3] = f64::INFINITY;
        assert!(matches!(
            likelihood_ratio_test(&d, "fixed"),
            Err(LmeError::NonFiniteResponse { index: 3, .. })
        ));

        let mut d = good.clone();
        d.level.pop();
        assert!(matches!(
            fit_random_intercept(&d, "fixed"),
            Err(LmeError::LengthMismatch { .. })
        ));

        assert_eq!(
            fit_random_intercept(&good, "adaptive"),
            Err(LmeError::UnknownReferenceLevel("adaptive".into()))
        );

        let mut d = good.clone();
        d.level.iter_mut().for_each(|l| *l = "fixed".into());
        assert_eq!(
            fit_random_intercept(&d, "fixed"),
            Err(LmeError::OneLevel("fixed".into()))
        );

        assert_eq!(
            fit_random_intercept_with_levels(&good, &["fixed", "proportional", "adaptive"]),
            Err(LmeError::EmptyLevel("adaptive".into()))
        );
        assert_eq!(
            fit_random_intercept_with_levels(&good, &["fixed"]),
            Err(LmeError::UnknownLevel("proportional".into()))
        );
        assert_eq!(
            fit_random_intercept_with_levels(&good, &["fixed", "proportional", "fixed"]),
            Err(LmeError::DuplicateLevel("fixed".into()))
        );

        // One observation per participant.
        let mut d = LmeData::new();
        for i in 0..6 {
            d.push(
                format!("p{i}"),
                if i % 2 == 0 { "fixed" } else { "proportional" },
                i as f64,
            );
        }
        assert_eq!(
            fit_random_intercept(&d, "fixed"),
            Err(LmeError::NoReplication)
        );

        // Two observations for two fixed effects.
        let mut d = LmeData::new();
        d.push("p", "fixed", 1.0);
        d.push("p", "proportional", 2.0);
        assert!(matches!(
            fit_random_intercept(&d, "fixed"),
            Err(LmeError::TooFewObservations { n: 2, p: 2 })
        ));

        // The method means explain everything.
        let mut d = LmeData::new();
        for i in 0..4 {
            d.push(format!("p{i}"), "fixed", 1.0);
            d.push(format!("p{i}"), "proportional", 3.0);
        }
        assert_eq!(
            fit_random_intercept(&d, "fixed"),
            Err(LmeError::ZeroResidualVariance)
        );

        // Within-participant residuals vanish: the likelihood grows without bound in s_u².
        let mut d = LmeData::new();
        for i in 0..4 {
            let a = [0.3, -1.0, 0.8, 0.1][i];
            d.push(format!("p{i}"), "fixed", 1.0 + a);
            d.push(format!("p{i}"), "proportional", 3.0 + a);
        }
        assert_eq!(
            fit_random_intercept(&d, "fixed"),
            Err(LmeError::UnboundedRandomEffect)
        );

        let msg = LmeError::EmptyLevel("adaptive".into()).to_string();
        assert!(msg.contains("singular design") && msg.contains("adaptive"));
    }
}
