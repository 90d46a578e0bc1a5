//! Errors of the simulator. They are raised when something is built or fitted; producing samples never
//! fails.

use thiserror::Error;

/// Everything that can go wrong in `gaitcue-sim`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A participant trait (or a bound of a cohort distribution) that cannot describe a person.
    #[error("invalid trait `{field}` = {value}: must be finite and in [{min}, {max}]")]
    InvalidTrait {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    /// A cohort distribution whose parameters cannot be sampled (e.g. min > max, negative sd).
    #[error("invalid distribution for `{field}`: {why}")]
    InvalidDistribution {
        field: &'static str,
        why: &'static str,
    },
    /// An argument of a method call that cannot be used (e.g. a negative rest duration).
    #[error("invalid argument `{name}` = {value}: {why}")]
    InvalidArgument {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    /// Text that is not the expected CSV layout.
    #[error("CSV line {line}: {why}")]
    Parse { line: usize, why: String },
    /// A waveform fit that cannot be computed from the data given.
    #[error("harmonic fit failed: {0}")]
    Fit(&'static str),
    /// A controller configuration the core rejected.
    #[error(transparent)]
    Config(#[from] gaitcue_core::ConfigError),
    /// The control walk gave no usable window after the settling time, so there is no baseline.
    #[error("the control walk produced no good window after settling: no baseline cadence")]
    NoBaseline,
}

/// Check that `value` is finite and within `[min, max]`.
pub(crate) fn in_range(
    field: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<(), SimError> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(SimError::InvalidTrait {
            field,
            value,
            min,
            max,
        })
    }
}
