//! Typed errors of the I/O edges.

use std::path::PathBuf;

/// Errors of sources, outputs and the study database.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// A specification string (`--input`, `--audio`, `--axis`, ...) could not be understood.
    #[error("invalid {what} `{spec}`: {reason}")]
    Spec {
        what: &'static str,
        spec: String,
        reason: String,
    },
    /// A file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    File {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Bad content in an input, with where it was found.
    #[error("{origin}, line {line}, field `{field}`: {reason}")]
    Parse {
        origin: String,
        line: u64,
        field: String,
        reason: String,
    },
    /// A network or device error.
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    /// The study database failed.
    #[error("study database {}: {source}", path.display())]
    Db {
        path: PathBuf,
        #[source]
        source: rusqlite::Error,
    },
    /// Something the database holds is not what was asked for.
    #[error("study database: {0}")]
    DbContent(String),
    /// An audio output could not be opened or failed.
    #[error("audio output: {0}")]
    Audio(String),
    /// A WAV file could not be written.
    #[error("WAV {}: {source}", path.display())]
    Wav {
        path: PathBuf,
        #[source]
        source: hound::Error,
    },
    /// A feature this build was compiled without.
    #[error("{what} needs gaitcue built with the cargo feature `{feature}`")]
    FeatureMissing {
        what: &'static str,
        feature: &'static str,
    },
}

impl IoError {
    pub(crate) fn spec(what: &'static str, spec: &str, reason: impl Into<String>) -> Self {
        IoError::Spec {
            what,
            spec: spec.to_string(),
            reason: reason.into(),
        }
    }

    pub(crate) fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        IoError::Io {
            what: what.into(),
            source,
        }
    }

    pub(crate) fn file(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        IoError::File {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T, E = IoError> = std::result::Result<T, E>;
