//! # gaitcue-analysis
//!
//! Outcomes and statistics for gaitcue studies (SPEC §7).
//!
//! - [`lme`]: the random-intercept linear mixed model, fitted by maximum likelihood, with the
//!   likelihood-ratio test of the cueing method (checked against statsmodels' `MixedLM`).

pub mod lme;

pub use lme::{
    fit_intercept_only, fit_random_intercept, fit_random_intercept_with_levels,
    likelihood_ratio_test, likelihood_ratio_test_with_levels, FixedEffect, LmeData, LmeError,
    LmeFit, LrTest,
};
