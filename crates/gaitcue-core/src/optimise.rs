//! The paper's cue optimiser: bounded nonlinear least squares on one variable, in the manner of MATLAB's
//! `lsqnonlin` with the trust-region-reflective algorithm (SPEC §4).
//!
//! It minimises J(x) = r(x)² on [lb, ub] from a given start with Gauss–Newton steps inside a trust region,
//! reflecting steps that leave the box. It stops as soon as the scaled first-order optimality
//! |v·∇J| (v: distance to the bound the gradient points to, as in Coleman–Li) is below the optimality
//! tolerance. Far from the model's data the GP mean is flat, so the gradient is below tolerance at the
//! random start and the optimiser returns it unchanged: the paper's exploration phase.

use crate::error::{positive, ConfigError};
use serde::{Deserialize, Serialize};

/// Stopping rules; defaults are MATLAB's `lsqnonlin` defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimiserConfig {
    pub optimality_tolerance: f64,
    pub step_tolerance: f64,
    pub function_tolerance: f64,
    pub max_iterations: u32,
    /// Initial trust-region radius as a fraction of the bound range.
    pub initial_radius_fraction: f64,
}

impl Default for OptimiserConfig {
    fn default() -> Self {
        OptimiserConfig {
            optimality_tolerance: 1e-6,
            step_tolerance: 1e-6,
            function_tolerance: 1e-6,
            max_iterations: 400,
            initial_radius_fraction: 0.25,
        }
    }
}

impl OptimiserConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("optimiser.optimality_tolerance", self.optimality_tolerance)?;
        positive("optimiser.step_tolerance", self.step_tolerance)?;
        positive("optimiser.function_tolerance", self.function_tolerance)?;
        positive(
            "optimiser.initial_radius_fraction",
            self.initial_radius_fraction,
        )?;
        if self.max_iterations == 0 {
            return Err(ConfigError::invalid(
                "optimiser.max_iterations",
                self.max_iterations,
                "must be >= 1",
            ));
        }
        Ok(())
    }
}

/// Why the optimiser stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    Optimality,
    StepTolerance,
    FunctionTolerance,
    MaxIterations,
}

/// Result of one minimisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Minimum {
    pub x: f64,
    /// J(x) = r(x)².
    pub objective: f64,
    /// Accepted steps taken; 0 means the start was returned.
    pub iterations: u32,
    pub first_order_optimality: f64,
    pub stop: StopReason,
}

/// Scaled first-order optimality |v·g| for gradient `g` at `x` in [lb, ub].
#[inline]
pub fn scaled_optimality(x: f64, g: f64, lb: f64, ub: f64) -> f64 {
    let v = if g < 0.0 { ub - x } else { x - lb };
    (v.abs() * g).abs()
}

/// Minimise r(x)² on [lb, ub] from `x0`. `residual(x)` returns (r(x), r'(x)).
pub fn minimise_squared_residual<F>(
    mut residual: F,
    x0: f64,
    lb: f64,
    ub: f64,
    cfg: &OptimiserConfig,
) -> Minimum
where
    F: FnMut(f64) -> (f64, f64),
{
    let mut x = x0.clamp(lb, ub);
    let (mut r, mut dr) = residual(x);
    let mut j = r * r;
    let mut g = 2.0 * r * dr;
    let mut radius = cfg.initial_radius_fraction * (ub - lb);
    let mut iterations = 0u32;
    let mut steps = 0u32;
    loop {
        let opt = scaled_optimality(x, g, lb, ub);
        if opt < cfg.optimality_tolerance || !opt.is_finite() {
            return Minimum {
                x,
                objective: j,
                iterations,
                first_order_optimality: opt,
                stop: StopReason::Optimality,
            };
        }
        if steps >= cfg.max_iterations {
            return Minimum {
                x,
                objective: j,
                iterations,
                first_order_optimality: opt,
                stop: StopReason::MaxIterations,
            };
        }
        steps += 1;
        // Gauss–Newton step for the single residual, limited by the trust region.
        let gn = if dr != 0.0 {
            -r / dr
        } else {
            -g.signum() * radius
        };
        let s = gn.clamp(-radius, radius);
        let mut xn = x + s;
        // Reflect at the bounds, then keep inside.
        if xn > ub {
            xn = ub - (xn - ub);
        } else if xn < lb {
            xn = lb + (lb - xn);
        }
        xn = xn.clamp(lb, ub);
        let se = xn - x;
        let (rn, drn) = residual(xn);
        let jn = rn * rn;
        let model = r + dr * se;
        let predicted = j - model * model;
        let actual = j - jn;
        let ratio = if predicted > 0.0 {
            actual / predicted
        } else {
            -1.0
        };
        if ratio > 0.1 && actual > 0.0 {
            iterations += 1;
            let j_old = j;
            x = xn;
            r = rn;
            dr = drn;
            j = jn;
            g = 2.0 * r * dr;
            if ratio > 0.75 && se.abs() > 0.9 * radius {
                radius *= 2.0;
            }
            if se.abs() < cfg.step_tolerance * (1.0 + x.abs()) {
                let opt = scaled_optimality(x, g, lb, ub);
                return Minimum {
                    x,
                    objective: j,
                    iterations,
                    first_order_optimality: opt,
                    stop: StopReason::StepTolerance,
                };
            }
            if actual < cfg.function_tolerance * j_old {
                let opt = scaled_optimality(x, g, lb, ub);
                return Minimum {
                    x,
                    objective: j,
                    iterations,
                    first_order_optimality: opt,
                    stop: StopReason::FunctionTolerance,
                };
            }
        } else {
            radius = 0.25 * se.abs().max(radius * 0.25);
            if radius < cfg.step_tolerance * (1.0 + x.abs()) {
                let opt = scaled_optimality(x, g, lb, ub);
                return Minimum {
                    x,
                    objective: j,
                    iterations,
                    first_order_optimality: opt,
                    stop: StopReason::StepTolerance,
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_root_of_a_linear_residual() {
        // r(x) = 1.1 − (0.5 + 0.5x) → root at x = 1.2.
        let m = minimise_squared_residual(
            |x| (1.1 - (0.5 + 0.5 * x), -0.5),
            0.7,
            0.6,
            1.4,
            &OptimiserConfig::default(),
        );
        assert!((m.x - 1.2).abs() < 1e-6, "{m:?}");
        assert!(m.iterations >= 1);
    }

    #[test]
    fn stays_at_the_start_where_the_objective_is_flat() {
        let m = minimise_squared_residual(
            |x| (0.3 + 1e-9 * x, 1e-9),
            0.9,
            0.6,
            1.4,
            &OptimiserConfig::default(),
        );
        assert_eq!(m.iterations, 0);
        assert_eq!(m.x, 0.9);
        assert_eq!(m.stop, StopReason::Optimality);
    }

    #[test]
    fn stops_at_the_bound_when_the_root_is_outside() {
        // Root at x = 2, outside [0.6, 1.4]: best is the upper bound.
        let m = minimise_squared_residual(
            |x| (2.0 - x, -1.0),
            0.8,
            0.6,
            1.4,
            &OptimiserConfig::default(),
        );
        assert!((m.x - 1.4).abs() < 1e-6, "{m:?}");
    }

    #[test]
    fn finds_a_local_minimum_of_an_unreachable_target() {
        // r = 1 − exp(−(x−1)²): the best it can do is x = 1 with r = 0... shift so no root exists:
        // r = 2 − exp(−(x−1)²) has its minimum |r| at x = 1.
        let m = minimise_squared_residual(
            |x| {
                let e = (-(x - 1.0) * (x - 1.0)).exp();
                (2.0 - e, 2.0 * (x - 1.0) * e)
            },
            0.8,
            0.6,
            1.4,
            &OptimiserConfig::default(),
        );
        assert!((m.x - 1.0).abs() < 1e-3, "{m:?}");
    }
}
