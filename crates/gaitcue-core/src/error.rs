//! Errors raised when a component is built. The per-sample path never fails: it reports problems as events.

use thiserror::Error;

/// A parameter that cannot be used, named by its field.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    #[error("invalid parameter `{field}` = {value}: {why}")]
    Invalid {
        field: &'static str,
        value: String,
        why: &'static str,
    },
}

impl ConfigError {
    pub(crate) fn invalid(field: &'static str, value: impl ToString, why: &'static str) -> Self {
        ConfigError::Invalid {
            field,
            value: value.to_string(),
            why,
        }
    }
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(field, value, "must be finite and > 0"))
    }
}

/// Check that `value` is finite and not negative.
pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            field,
            value,
            "must be finite and >= 0",
        ))
    }
}
