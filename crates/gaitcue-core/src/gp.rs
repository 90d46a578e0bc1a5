//! The response model (SPEC §3): a Gaussian process with an explicit constant basis,
//! y = β + f(x) + ε, f ~ GP(0, σ_f² exp(−|x − x'|² / 2ℓ²)), ε ~ N(0, σ_n²),
//! on inputs x = (f_{k−1}, c_{k−1}) (stride Hz, cue Hz; c = 0 when no cue played) and output y = f_k.
//!
//! Every window β is re-estimated by generalised least squares and σ_f, ℓ, σ_n by maximising the exact log
//! marginal likelihood with analytic gradients (BFGS, warm-started from the previous window's optimum and
//! curvature), like MATLAB's `fitrgp` with `'BasisFunction','constant'` and its default exact fit.
//! σ_n is kept above a floor (fitrgp's `SigmaLowerBound`), which also keeps duplicate inputs well-posed.

use crate::error::{positive, ConfigError};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Response-model parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpConfig {
    /// Most points kept; the oldest is dropped when a new one arrives (bounded memory and refit time).
    pub max_points: usize,
    /// σ_n floor as a fraction of std(Y) (fitrgp's default `SigmaLowerBound` is 1e-2·std(Y)).
    pub sigma_n_floor_fraction: f64,
    /// Absolute σ_n floor (Hz), used when std(Y) is tiny.
    pub sigma_n_floor_hz: f64,
    /// Iteration cap of one hyperparameter fit.
    pub max_fit_iterations: usize,
    /// Fit stops when every component of the log-likelihood gradient (w.r.t. log σ_f, log ℓ and the
    /// noise parameter) is below this.
    pub gradient_tolerance: f64,
    /// Start each fit from the previous window's optimum (otherwise from fitrgp's starting values).
    pub warm_start: bool,
    /// Also fit from fitrgp's starting values, keeping the better optimum, while the model has at most this
    /// many points, and whenever the warm optimum is degenerate (ℓ collapsed: all noise). Small data sets
    /// have a spurious "everything is noise" optimum that a warm start would otherwise never leave.
    pub cold_restart_max_points: usize,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            max_points: 200,
            sigma_n_floor_fraction: 1e-2,
            sigma_n_floor_hz: 1e-4,
            max_fit_iterations: 200,
            gradient_tolerance: 1e-3,
            warm_start: true,
            cold_restart_max_points: 30,
        }
    }
}

impl GpConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.max_points < 2 {
            return Err(ConfigError::invalid(
                "gp.max_points",
                self.max_points,
                "must be >= 2",
            ));
        }
        if !(self.sigma_n_floor_fraction.is_finite() && self.sigma_n_floor_fraction >= 0.0) {
            return Err(ConfigError::invalid(
                "gp.sigma_n_floor_fraction",
                self.sigma_n_floor_fraction,
                "must be finite and >= 0",
            ));
        }
        positive("gp.sigma_n_floor_hz", self.sigma_n_floor_hz)?;
        if self.max_fit_iterations == 0 {
            return Err(ConfigError::invalid(
                "gp.max_fit_iterations",
                self.max_fit_iterations,
                "must be >= 1",
            ));
        }
        positive("gp.gradient_tolerance", self.gradient_tolerance)
    }
}

/// Hyperparameters of a fitted model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hyper {
    pub sigma_f: f64,
    pub length_scale: f64,
    pub sigma_n: f64,
}

/// What the model reports for one window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelReport {
    /// Points in the model after this window's point was added.
    pub n: usize,
    pub beta: f64,
    pub sigma_f: f64,
    pub length_scale: f64,
    pub sigma_n: f64,
    /// Log marginal likelihood at the fitted hyperparameters (nats).
    pub log_likelihood: f64,
    /// One-step prediction of this window's cadence, made before its point was added (Hz; NaN if none).
    pub pred_hz: f64,
    /// Predictive standard deviation of that prediction, observation noise included (Hz; NaN if none).
    pub pred_sd: f64,
    /// BFGS iterations of this window's fit.
    pub fit_iterations: u32,
}

/// Log marginal likelihood and its gradient at one set of hyperparameters.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub log_likelihood: f64,
    /// β by generalised least squares.
    pub beta: f64,
    /// Gradient w.r.t. (ln σ_f, ln ℓ, ln σ_n) — with σ_n free (no floor).
    pub gradient_log: [f64; 3],
}

/// Fitted state used for predictions.
#[derive(Debug, Clone)]
struct Fit {
    hyper: Hyper,
    beta: f64,
    log_likelihood: f64,
    /// K⁻¹ (y − β).
    alpha: Vec<f64>,
    /// Cholesky factor L of K (row-major, lower triangle used).
    chol_l: Vec<f64>,
}

/// The GP response model. Grows by one point per window up to `max_points`.
#[derive(Debug, Clone)]
pub struct ResponseModel {
    cfg: GpConfig,
    xs: Vec<[f64; 2]>,
    ys: Vec<f64>,
    fit: Option<Fit>,
    /// Warm start: unconstrained parameters and BFGS inverse-Hessian of the previous fit.
    warm: Option<(Vector3<f64>, Matrix3<f64>)>,
}

/// Squared distance between two inputs.
#[inline]
fn dist2(a: &[f64; 2], b: &[f64; 2]) -> f64 {
    let d0 = a[0] - b[0];
    let d1 = a[1] - b[1];
    d0 * d0 + d1 * d1
}

fn mean_std(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = v.clone().count() as f64;
    if n == 0.0 {
        return (0.0, 0.0);
    }
    let mean = v.clone().sum::<f64>() / n;
    if n < 2.0 {
        return (mean, 0.0);
    }
    let var = v.map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Dense kernels on row-major n×n buffers. The model is small (n ≤ a few hundred) and refitted every
/// window, so these are written for it: contiguous inner loops that vectorise, lower triangles only,
/// about n³/2 multiply-adds for a likelihood gradient instead of the ~n³ of a general inverse.
mod dense {
    /// Run a kernel compiled for AVX2 where the processor has it (wider vectors, same arithmetic: Rust
    /// never fuses or reorders float operations, so results are bit-identical either way).
    macro_rules! dispatch {
        ($generic:ident, $avx:ident, ($($arg:ident: $ty:ty),*) -> $ret:ty) => {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            unsafe fn $avx($($arg: $ty),*) -> $ret {
                $generic($($arg),*)
            }
            pub fn dispatched($($arg: $ty),*) -> $ret {
                #[cfg(target_arch = "x86_64")]
                {
                    if std::is_x86_feature_detected!("avx2") {
                        // SAFETY: the processor supports AVX2, checked just above.
                        return unsafe { $avx($($arg),*) };
                    }
                }
                $generic($($arg),*)
            }
        };
    }

    pub mod chol {
        use super::cholesky_generic;
        dispatch!(cholesky_generic, cholesky_avx2, (a: &mut [f64], n: usize) -> bool);
    }
    pub mod inv {
        use super::inverse_generic;
        dispatch!(inverse_generic, inverse_avx2, (l: &[f64], n: usize, w: &mut [f64], out: &mut [f64]) -> ());
    }
    pub use chol::dispatched as cholesky;
    pub use inv::dispatched as inverse_from_cholesky;

    /// In-place Cholesky of the lower triangle of `a` (row-major n×n): a = L Lᵀ. `false` if not SPD.
    #[inline(always)]
    fn cholesky_generic(a: &mut [f64], n: usize) -> bool {
        for i in 0..n {
            let (done, rest) = a.split_at_mut(i * n);
            let ri = &mut rest[..n];
            for j in 0..i {
                let rj = &done[j * n..j * n + j + 1];
                let s = dot(&ri[..j], &rj[..j]);
                ri[j] = (ri[j] - s) / rj[j];
            }
            let d = ri[i] - dot(&ri[..i], &ri[..i]);
            if d.is_nan() || d <= 0.0 || !d.is_finite() {
                return false;
            }
            ri[i] = d.sqrt();
        }
        true
    }

    /// Dot product with four accumulators, so it vectorises.
    #[inline(always)]
    pub fn dot(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len().min(b.len());
        let (a, b) = (&a[..n], &b[..n]);
        let mut acc = [0.0f64; 4];
        let chunks = n / 4;
        for c in 0..chunks {
            let k = 4 * c;
            acc[0] += a[k] * b[k];
            acc[1] += a[k + 1] * b[k + 1];
            acc[2] += a[k + 2] * b[k + 2];
            acc[3] += a[k + 3] * b[k + 3];
        }
        let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        for k in 4 * chunks..n {
            s += a[k] * b[k];
        }
        s
    }

    /// Solve L z = b in place (forward substitution).
    pub fn forward(l: &[f64], n: usize, b: &mut [f64]) {
        for i in 0..n {
            let s = dot(&l[i * n..i * n + i], &b[..i]);
            b[i] = (b[i] - s) / l[i * n + i];
        }
    }

    /// Solve Lᵀ x = z in place (back substitution).
    pub fn backward(l: &[f64], n: usize, z: &mut [f64]) {
        for i in (0..n).rev() {
            z[i] /= l[i * n + i];
            let zi = z[i];
            let row = &l[i * n..i * n + i];
            for (zk, lik) in z[..i].iter_mut().zip(row) {
                *zk -= lik * zi;
            }
        }
    }

    /// K⁻¹ b from the Cholesky factor.
    pub fn solve(l: &[f64], n: usize, b: &mut [f64]) {
        forward(l, n, b);
        backward(l, n, b);
    }

    /// Lower triangle of K⁻¹ = L⁻ᵀ L⁻¹ into `out` (row-major n×n); `w` is scratch for L⁻¹.
    #[inline(always)]
    fn inverse_generic(l: &[f64], n: usize, w: &mut [f64], out: &mut [f64]) {
        w.iter_mut().for_each(|x| *x = 0.0);
        // Rows of W = L⁻¹: W_i = (e_i − Σ_{k<i} L_ik W_k) / L_ii.
        for i in 0..n {
            let lii = l[i * n + i];
            let (done, rest) = w.split_at_mut(i * n);
            let wi = &mut rest[..n];
            wi[i] = 1.0;
            for k in 0..i {
                let lik = l[i * n + k];
                if lik != 0.0 {
                    let wk = &done[k * n..k * n + k + 1];
                    for (a, b) in wi[..=k].iter_mut().zip(wk) {
                        *a -= lik * b;
                    }
                }
            }
            for a in wi[..=i].iter_mut() {
                *a /= lii;
            }
        }
        // K⁻¹_ij = Σ_{k ≥ max(i,j)} W_ki W_kj: rank-one updates row by row of W.
        out.iter_mut().for_each(|x| *x = 0.0);
        for k in 0..n {
            let wk = &w[k * n..k * n + k + 1];
            for i in 0..=k {
                let wki = wk[i];
                if wki != 0.0 {
                    let oi = &mut out[i * n..i * n + i + 1];
                    for (o, wkj) in oi.iter_mut().zip(&wk[..=i]) {
                        *o += wki * wkj;
                    }
                }
            }
        }
    }
}

/// Cholesky of `k` (row-major n×n, overwritten with L), adding diagonal jitter (from 1e-12 of the mean
/// diagonal, growing ×10) if it fails. `false` if even that fails.
fn robust_cholesky(k: &mut [f64], n: usize) -> bool {
    let original = k.to_vec();
    let mean_diag = (0..n).map(|i| original[i * n + i]).sum::<f64>() / n.max(1) as f64;
    let mut jitter = 0.0;
    for attempt in 0..8 {
        if attempt > 0 {
            jitter = if jitter == 0.0 {
                1e-12 * mean_diag.max(1e-300)
            } else {
                jitter * 10.0
            };
            k.copy_from_slice(&original);
            for i in 0..n {
                k[i * n + i] += jitter;
            }
        }
        if dense::cholesky(k, n) {
            return true;
        }
    }
    false
}

impl ResponseModel {
    pub fn new(cfg: GpConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(ResponseModel {
            cfg,
            xs: Vec::with_capacity(cfg.max_points),
            ys: Vec::with_capacity(cfg.max_points),
            fit: None,
            warm: None,
        })
    }

    /// A model holding `xs` → `ys` (the last `max_points` of them), fitted from fitrgp's starting values.
    pub fn with_points(cfg: GpConfig, xs: &[[f64; 2]], ys: &[f64]) -> Result<Self, ConfigError> {
        if xs.len() != ys.len() {
            return Err(ConfigError::invalid(
                "gp.points",
                format!("{} inputs, {} outputs", xs.len(), ys.len()),
                "inputs and outputs must pair up",
            ));
        }
        let mut m = ResponseModel::new(cfg)?;
        let skip = xs.len().saturating_sub(cfg.max_points);
        m.xs.extend_from_slice(&xs[skip..]);
        m.ys.extend_from_slice(&ys[skip..]);
        m.refit();
        Ok(m)
    }

    pub fn config(&self) -> &GpConfig {
        &self.cfg
    }

    /// Number of points in the model.
    pub fn len(&self) -> usize {
        self.ys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ys.is_empty()
    }

    pub fn inputs(&self) -> &[[f64; 2]] {
        &self.xs
    }

    pub fn outputs(&self) -> &[f64] {
        &self.ys
    }

    /// Hyperparameters of the current fit.
    pub fn hyper(&self) -> Option<Hyper> {
        self.fit.as_ref().map(|f| f.hyper)
    }

    pub fn beta(&self) -> Option<f64> {
        self.fit.as_ref().map(|f| f.beta)
    }

    pub fn log_likelihood(&self) -> Option<f64> {
        self.fit.as_ref().map(|f| f.log_likelihood)
    }

    /// Whether the model has a fit to predict with (at least 2 points).
    pub fn is_fitted(&self) -> bool {
        self.fit.is_some()
    }

    /// σ_n floor for the current data (Hz).
    pub fn sigma_n_floor(&self) -> f64 {
        let (_, sy) = mean_std(self.ys.iter().copied());
        (self.cfg.sigma_n_floor_fraction * sy).max(self.cfg.sigma_n_floor_hz)
    }

    /// Predictive mean (Hz) and standard deviation including observation noise (Hz) at `x`.
    pub fn predict(&self, x: [f64; 2]) -> Option<(f64, f64)> {
        let (mean, latent_sd) = self.predict_latent(x)?;
        let sn = self.fit.as_ref()?.hyper.sigma_n;
        Some((mean, (latent_sd * latent_sd + sn * sn).sqrt()))
    }

    /// Predictive mean (Hz) and standard deviation of the latent response, without observation noise
    /// (Hz): the model's own uncertainty, which shrinks where data accumulate.
    pub fn predict_latent(&self, x: [f64; 2]) -> Option<(f64, f64)> {
        let fit = self.fit.as_ref()?;
        let h = fit.hyper;
        let n = self.xs.len();
        let inv2l2 = 0.5 / (h.length_scale * h.length_scale);
        let sf2 = h.sigma_f * h.sigma_f;
        let mut v: Vec<f64> = self
            .xs
            .iter()
            .map(|xi| sf2 * (-dist2(xi, &x) * inv2l2).exp())
            .collect();
        let mean = fit.beta + v.iter().zip(&fit.alpha).map(|(k, a)| k * a).sum::<f64>();
        dense::forward(&fit.chol_l, n, &mut v);
        let v2: f64 = v.iter().map(|x| x * x).sum();
        let var = (sf2 - v2).max(0.0);
        Some((mean, var.sqrt()))
    }

    /// Predictive mean at (stride_hz, cue_hz) and its derivative with respect to the cue. O(n), no allocation.
    #[inline]
    pub fn mean_and_dcue(&self, stride_hz: f64, cue_hz: f64) -> Option<(f64, f64)> {
        let fit = self.fit.as_ref()?;
        let h = fit.hyper;
        let l2 = h.length_scale * h.length_scale;
        let inv2l2 = 0.5 / l2;
        let sf2 = h.sigma_f * h.sigma_f;
        let x = [stride_hz, cue_hz];
        let mut mean = fit.beta;
        let mut d = 0.0;
        for (xi, ai) in self.xs.iter().zip(fit.alpha.iter()) {
            let k = sf2 * (-dist2(xi, &x) * inv2l2).exp() * ai;
            mean += k;
            d -= k * (cue_hz - xi[1]) / l2;
        }
        Some((mean, d))
    }

    /// Log marginal likelihood with β by GLS, and its gradient in log-hyperparameters, for the model's
    /// data at `hyper`. Exposed for tests against an independent implementation.
    pub fn evaluate(&self, hyper: Hyper) -> Option<Evaluation> {
        let d2 = self.distance_matrix();
        let (eval, _) = self.evaluate_with(&d2, hyper, true)?;
        Some(eval)
    }

    /// Squared distances between inputs, row-major n×n.
    fn distance_matrix(&self) -> Vec<f64> {
        let n = self.xs.len();
        let mut d = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                d[i * n + j] = dist2(&self.xs[i], &self.xs[j]);
            }
        }
        d
    }

    /// Core evaluation: returns the evaluation and the fit state.
    fn evaluate_with(
        &self,
        d2: &[f64],
        h: Hyper,
        want_gradient: bool,
    ) -> Option<(Evaluation, Fit)> {
        let n = self.ys.len();
        let sf2 = h.sigma_f * h.sigma_f;
        let sn2 = h.sigma_n * h.sigma_n;
        let inv2l2 = 0.5 / (h.length_scale * h.length_scale);
        // Correlation R (lower triangle) and K = σ_f² R + σ_n² I.
        let mut r = vec![0.0; n * n];
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let rij = (-d2[i * n + j] * inv2l2).exp();
                r[i * n + j] = rij;
                l[i * n + j] = sf2 * rij;
            }
            l[i * n + i] += sn2;
        }
        if !robust_cholesky(&mut l, n) {
            return None;
        }
        let mut v1 = vec![1.0; n];
        dense::solve(&l, n, &mut v1);
        let mut vy = self.ys.clone();
        dense::solve(&l, n, &mut vy);
        let beta = vy.iter().sum::<f64>() / v1.iter().sum::<f64>();
        let alpha: Vec<f64> = vy.iter().zip(&v1).map(|(a, b)| a - beta * b).collect();
        let quad: f64 = self
            .ys
            .iter()
            .zip(&alpha)
            .map(|(y, a)| (y - beta) * a)
            .sum();
        let logdet: f64 = 2.0 * (0..n).map(|i| l[i * n + i].ln()).sum::<f64>();
        let ll = -0.5 * quad - 0.5 * logdet - 0.5 * n as f64 * LN_2PI;
        if !ll.is_finite() {
            return None;
        }
        let mut grad = [0.0; 3];
        if want_gradient {
            let mut w = vec![0.0; n * n];
            let mut kinv = vec![0.0; n * n];
            dense::inverse_from_cholesky(&l, n, &mut w, &mut kinv);
            // g_θ = ½ Σ_ij (α_i α_j − K⁻¹_ij) ∂K_ij/∂θ over the symmetric matrix (off-diagonal twice).
            let (mut ga, mut gb, mut gn) = (0.0, 0.0, 0.0);
            let inv_l2 = 2.0 * inv2l2;
            for i in 0..n {
                let ai = alpha[i];
                let row = i * n;
                for j in 0..i {
                    let q = ai * alpha[j] - kinv[row + j];
                    let kf = sf2 * r[row + j];
                    ga += 2.0 * q * 2.0 * kf;
                    gb += 2.0 * q * kf * d2[row + j] * inv_l2;
                }
                let q = ai * ai - kinv[row + i];
                ga += q * 2.0 * sf2 * r[row + i];
                gn += q * 2.0 * sn2;
            }
            grad = [0.5 * ga, 0.5 * gb, 0.5 * gn];
        }
        let fit = Fit {
            hyper: h,
            beta,
            log_likelihood: ll,
            alpha,
            chol_l: l,
        };
        Some((
            Evaluation {
                log_likelihood: ll,
                beta,
                gradient_log: grad,
            },
            fit,
        ))
    }

    /// fitrgp's starting values: ℓ = mean of the input standard deviations, σ_f = σ_n = std(Y)/√2.
    pub fn initial_hyper(&self) -> Hyper {
        let (_, s0) = mean_std(self.xs.iter().map(|x| x[0]));
        let (_, s1) = mean_std(self.xs.iter().map(|x| x[1]));
        let (_, sy) = mean_std(self.ys.iter().copied());
        let mut ell = 0.5 * (s0 + s1);
        if ell.is_nan() || ell <= 1e-6 {
            ell = 1.0;
        }
        let mut s = sy / std::f64::consts::SQRT_2;
        if s.is_nan() || s <= 1e-6 {
            s = 1e-3;
        }
        Hyper {
            sigma_f: s,
            length_scale: ell,
            sigma_n: s.max(self.sigma_n_floor() * 1.01),
        }
    }

    /// Append the paper's data point for one window transition, X = (f_{k−1}, c_{k−1}) → Y = f_k (c = 0
    /// when no cue was played), and refit.
    pub fn add_transition(
        &mut self,
        prev_stride_hz: f64,
        prev_cue_hz: f64,
        stride_hz: f64,
    ) -> ModelReport {
        self.add_point([prev_stride_hz, prev_cue_hz], stride_hz)
    }

    /// Append one point and refit. Returns the model report; `pred_*` is the prediction at `x` made
    /// before the point was added.
    pub fn add_point(&mut self, x: [f64; 2], y: f64) -> ModelReport {
        let (pred_hz, pred_sd) = self.predict(x).unwrap_or((f64::NAN, f64::NAN));
        if self.xs.len() == self.cfg.max_points {
            self.xs.remove(0);
            self.ys.remove(0);
        }
        self.xs.push(x);
        self.ys.push(y);
        let iterations = self.refit();
        let fit = self.fit.as_ref();
        ModelReport {
            n: self.ys.len(),
            beta: fit.map(|f| f.beta).unwrap_or(f64::NAN),
            sigma_f: fit.map(|f| f.hyper.sigma_f).unwrap_or(f64::NAN),
            length_scale: fit.map(|f| f.hyper.length_scale).unwrap_or(f64::NAN),
            sigma_n: fit.map(|f| f.hyper.sigma_n).unwrap_or(f64::NAN),
            log_likelihood: fit.map(|f| f.log_likelihood).unwrap_or(f64::NAN),
            pred_hz,
            pred_sd,
            fit_iterations: iterations,
        }
    }

    /// Unconstrained parameters θ = (ln σ_f, ln ℓ, ln(σ_n − floor)) → hyperparameters.
    fn to_hyper(theta: &Vector3<f64>, floor: f64) -> Hyper {
        Hyper {
            sigma_f: theta[0].exp(),
            length_scale: theta[1].exp(),
            sigma_n: floor + theta[2].exp(),
        }
    }

    fn to_theta(h: Hyper, floor: f64) -> Vector3<f64> {
        Vector3::new(
            h.sigma_f.ln(),
            h.length_scale.ln(),
            (h.sigma_n - floor).max(floor * 1e-3).max(1e-12).ln(),
        )
    }

    /// Negative log-likelihood and its gradient in θ.
    fn objective(
        &self,
        d2: &[f64],
        theta: &Vector3<f64>,
        floor: f64,
        want_gradient: bool,
    ) -> Option<(f64, Vector3<f64>, Fit)> {
        let h = Self::to_hyper(theta, floor);
        let (e, fit) = self.evaluate_with(d2, h, want_gradient)?;
        // Chain rule for σ_n = floor + e^u: ∂/∂u = ∂/∂ln σ_n · e^u / σ_n.
        let gn = e.gradient_log[2] * theta[2].exp() / h.sigma_n;
        Some((
            -e.log_likelihood,
            Vector3::new(-e.gradient_log[0], -e.gradient_log[1], -gn),
            fit,
        ))
    }

    /// Refit the hyperparameters. Returns the number of BFGS iterations.
    pub fn refit(&mut self) -> u32 {
        if self.ys.len() < 2 {
            self.fit = None;
            return 0;
        }
        let floor = self.sigma_n_floor();
        let d2 = self.distance_matrix();
        let init = self.initial_hyper();
        let cold = (Self::to_theta(init, floor), Matrix3::identity());
        let mut best: Option<(Vector3<f64>, Matrix3<f64>, Fit, u32)> = None;
        let mut total_iters = 0;
        let warm = if self.cfg.warm_start { self.warm } else { None };
        if let Some((theta0, h0)) = warm {
            if let Some(r) = self.bfgs(&d2, theta0, h0, floor) {
                total_iters += r.3;
                best = Some(r);
            }
        }
        let degenerate = |f: &Fit| f.hyper.length_scale < 1e-2 * init.length_scale;
        let need_cold = match &best {
            None => true,
            Some(b) => self.ys.len() <= self.cfg.cold_restart_max_points || degenerate(&b.2),
        };
        if need_cold {
            if let Some(r) = self.bfgs(&d2, cold.0, cold.1, floor) {
                total_iters += r.3;
                let better = match &best {
                    None => true,
                    Some(b) => r.2.log_likelihood > b.2.log_likelihood,
                };
                if better {
                    best = Some(r);
                }
            }
        }
        // The optimiser works in u = ln(σ_n − floor), whose gradient vanishes as σ_n reaches the floor, so
        // an optimum on the floor is approached but not reached: try the floor itself.
        if let Some(b) = best.as_mut() {
            if b.2.hyper.sigma_n < 1.5 * floor {
                let on_floor = Hyper {
                    sigma_n: floor,
                    ..b.2.hyper
                };
                if let Some((_, fit)) = self.evaluate_with(&d2, on_floor, false) {
                    if fit.log_likelihood > b.2.log_likelihood {
                        b.2 = fit;
                    }
                }
            }
        }
        match best {
            Some((theta, hinv, fit, _)) => {
                self.fit = Some(fit);
                self.warm = Some((theta, hinv));
                total_iters
            }
            None => {
                // Could not fit at all (non-finite data): keep no fit.
                self.fit = None;
                self.warm = None;
                0
            }
        }
    }

    /// BFGS with backtracking (Armijo) line search on the negative log-likelihood.
    fn bfgs(
        &self,
        d2: &[f64],
        theta0: Vector3<f64>,
        hinv0: Matrix3<f64>,
        floor: f64,
    ) -> Option<(Vector3<f64>, Matrix3<f64>, Fit, u32)> {
        let clamp = |t: Vector3<f64>| {
            Vector3::new(
                t[0].clamp(-14.0, 5.0),
                t[1].clamp(-10.0, 5.0),
                t[2].clamp(-40.0, 3.0),
            )
        };
        let mut theta = clamp(theta0);
        let (mut f, mut g, mut fit) = self.objective(d2, &theta, floor, true)?;
        let mut hinv = hinv0;
        let tol = self.cfg.gradient_tolerance;
        let mut iters = 0u32;
        while iters < self.cfg.max_fit_iterations as u32 {
            if g.amax() < tol {
                break;
            }
            iters += 1;
            let mut p = -(hinv * g);
            if p.dot(&g) >= 0.0 {
                // Not a descent direction: reset the curvature.
                hinv = Matrix3::identity();
                p = -g;
            }
            // Limit a step to 3 log-units per component.
            let pmax = p.amax();
            if pmax > 3.0 {
                p *= 3.0 / pmax;
            }
            let slope = p.dot(&g);
            // The full step is nearly always accepted near a warm start: evaluate it with its gradient
            // at once; backtrack with cheap likelihood-only evaluations only if it is not.
            let mut step = 1.0;
            let mut accepted = None;
            let full = clamp(theta + p);
            if let Some((fc, gc, fitc)) = self.objective(d2, &full, floor, true) {
                if fc <= f + 1e-4 * slope {
                    accepted = Some((full, Some((fc, gc, fitc))));
                }
            }
            if accepted.is_none() {
                for _ in 0..30 {
                    step *= 0.5;
                    let cand = clamp(theta + p * step);
                    if let Some((fc, _, _)) = self.objective(d2, &cand, floor, false) {
                        if fc <= f + 1e-4 * step * slope {
                            accepted = Some((cand, None));
                            break;
                        }
                    }
                }
            }
            let Some((cand, evaluated)) = accepted else {
                break;
            };
            let (fc, gc, fitc) = match evaluated {
                Some(e) => e,
                None => self.objective(d2, &cand, floor, true)?,
            };
            let s = cand - theta;
            let yv = gc - g;
            let sy = s.dot(&yv);
            if sy > 1e-12 {
                let rho = 1.0 / sy;
                let i = Matrix3::identity();
                hinv = (i - s * yv.transpose() * rho) * hinv * (i - yv * s.transpose() * rho)
                    + s * s.transpose() * rho;
            }
            let df = f - fc;
            theta = cand;
            f = fc;
            g = gc;
            fit = fitc;
            if df.abs() < 1e-12 * (1.0 + f.abs()) && s.amax() < 1e-9 {
                break;
            }
        }
        Some((theta, hinv, fit, iters))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy_model(n: usize) -> ResponseModel {
        let mut m = ResponseModel::new(GpConfig::default()).unwrap();
        for i in 0..n {
            let f = 0.9 + 0.01 * ((i * 7) % 11) as f64;
            let c = if i % 3 == 0 {
                0.0
            } else {
                1.0 + 0.02 * (i % 5) as f64
            };
            let y = if c > 0.0 {
                f + 0.5 * (c - f)
            } else {
                f - 0.3 * (f - 0.9)
            };
            m.xs.push([f, c]);
            m.ys.push(y + 0.002 * ((i * 13) % 7) as f64);
        }
        m
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let m = toy_model(15);
        let h = Hyper {
            sigma_f: 0.07,
            length_scale: 0.3,
            sigma_n: 0.01,
        };
        let e = m.evaluate(h).unwrap();
        let eps: f64 = 1e-6;
        let ln = |h: Hyper| m.evaluate(h).unwrap().log_likelihood;
        let fd = [
            (ln(Hyper {
                sigma_f: h.sigma_f * eps.exp(),
                ..h
            }) - ln(Hyper {
                sigma_f: h.sigma_f * (-eps).exp(),
                ..h
            })) / (2.0 * eps),
            (ln(Hyper {
                length_scale: h.length_scale * eps.exp(),
                ..h
            }) - ln(Hyper {
                length_scale: h.length_scale * (-eps).exp(),
                ..h
            })) / (2.0 * eps),
            (ln(Hyper {
                sigma_n: h.sigma_n * eps.exp(),
                ..h
            }) - ln(Hyper {
                sigma_n: h.sigma_n * (-eps).exp(),
                ..h
            })) / (2.0 * eps),
        ];
        for j in 0..3 {
            let tol = 1e-5 * (1.0 + fd[j].abs());
            assert!(
                (e.gradient_log[j] - fd[j]).abs() < tol,
                "{j}: {:?} vs {:?}",
                e.gradient_log,
                fd
            );
        }
    }

    #[test]
    fn fit_reaches_a_stationary_point_and_predicts() {
        let mut m = toy_model(20);
        m.refit();
        let h = m.hyper().unwrap();
        let e = m.evaluate(h).unwrap();
        // Stationary in ln σ_f and ln ℓ (σ_n may sit at its floor).
        assert!(e.gradient_log[0].abs() < 1e-3, "{:?}", e.gradient_log);
        assert!(e.gradient_log[1].abs() < 1e-3, "{:?}", e.gradient_log);
        let (mu, sd) = m.predict([0.95, 1.05]).unwrap();
        assert!((mu - 1.0).abs() < 0.05, "{mu}");
        assert!(sd > 0.0 && sd < 0.1, "{sd}");
    }

    #[test]
    fn duplicate_inputs_do_not_break_the_fit() {
        let mut m = ResponseModel::new(GpConfig::default()).unwrap();
        for _ in 0..30 {
            m.add_point([1.0, 0.0], 1.0);
        }
        let r = m.add_point([1.0, 0.0], 1.0);
        assert!(r.log_likelihood.is_finite(), "{r:?}");
        assert!(r.pred_hz.is_finite());
        let (mu, _) = m.predict([1.0, 0.0]).unwrap();
        assert!((mu - 1.0).abs() < 1e-6);
    }

    #[test]
    fn the_model_is_capped() {
        let cfg = GpConfig {
            max_points: 10,
            ..Default::default()
        };
        let mut m = ResponseModel::new(cfg).unwrap();
        for i in 0..25 {
            let f = 0.9 + 0.001 * i as f64;
            m.add_point([f, 1.0], f + 0.01);
        }
        assert_eq!(m.len(), 10);
        assert!((m.inputs()[0][0] - 0.915).abs() < 1e-12);
    }

    #[test]
    fn mean_derivative_matches_finite_differences() {
        let mut m = toy_model(12);
        m.refit();
        let (_, d) = m.mean_and_dcue(0.95, 1.02).unwrap();
        let h = 1e-6;
        let fd = (m.mean_and_dcue(0.95, 1.02 + h).unwrap().0
            - m.mean_and_dcue(0.95, 1.02 - h).unwrap().0)
            / (2.0 * h);
        assert!((d - fd).abs() < 1e-6 * (1.0 + fd.abs()), "{d} {fd}");
        let (mu, _) = m.predict([0.95, 1.02]).unwrap();
        assert!((mu - m.mean_and_dcue(0.95, 1.02).unwrap().0).abs() < 1e-12);
    }
}
