//! # gaitcue-analysis
//!
//! Outcomes, statistics, figures and reports for gaitcue studies (SPEC §6–§7).
//!
//! - [`record`]: plain in-memory trial records (windows, beat trains, TLX).
//! - [`outcomes`]: per-trial outcomes (target and intermediate MAE, decay rate, percent-on,
//!   |cue − cadence|, model error, TLX).
//! - [`lme`]: the random-intercept linear mixed model, fitted by maximum likelihood, with the
//!   likelihood-ratio test of the cueing method (checked against statsmodels' `MixedLM`).
//! - [`models`]: the paper's models per outcome and direction on top of [`lme`].
//! - [`paper`]: the paper's reported results, for comparison.
//! - [`insilico`]: simulated participants walking the whole protocol, in parallel and reproducibly.
//! - [`figures`] and [`report`]: SVG/PNG figures and the self-contained HTML report.

pub mod figures;
pub mod insilico;
pub mod lme;
pub mod models;
pub mod outcomes;
pub mod paper;
pub mod record;
pub mod report;
pub mod studydb;

pub use lme::{
    fit_intercept_only, fit_random_intercept, fit_random_intercept_with_levels,
    likelihood_ratio_test, likelihood_ratio_test_with_levels, FixedEffect, LmeData, LmeError,
    LmeFit, LrTest,
};
pub use outcomes::{Method, Outcome, OutcomeRow, Phase};
pub use record::{Strategy, Tlx, TrialKind, TrialRecord, WindowRecord};
