//! Typed errors of the library. Binaries add context with `anyhow`.
//!
//! One error type for the core and the suite built on it: the suite's
//! recording, figure and table failures arrive as their message
//! ([`DiscoError::Recording`], [`DiscoError::Plot`], [`DiscoError::Table`]),
//! so the core names none of those libraries.

use std::path::PathBuf;

/// Everything the library can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum DiscoError {
    /// A configuration value outside its valid range.
    #[error("invalid value for `{name}`: {value} ({why})")]
    InvalidParameter {
        /// The parameter's name, as on the command line.
        name: &'static str,
        /// The offending value, printed.
        value: String,
        /// What the value must be.
        why: String,
    },
    /// A file or folder that could not be read or written.
    #[error("cannot {action} `{path}`: {source}")]
    Io {
        /// What we tried to do ("write", "read", "create folder").
        action: &'static str,
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file whose content is not what it should be.
    #[error("malformed `{path}`: {why}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
    },
    /// A result on disk from a different configuration than the one asked for.
    #[error(
        "`{path}` holds a result from an incompatible config ({why}); nothing was overwritten: \
         pass --overwrite to replace such runs, or choose another --out-dir"
    )]
    Incompatible {
        /// The result file.
        path: PathBuf,
        /// How its config differs.
        why: String,
    },
    /// The Rerun SDK refused something.
    #[error("recording error: {0}")]
    Recording(String),
    /// Drawing or encoding a figure failed.
    #[error("figure error: {0}")]
    Plot(String),
    /// A polars computation failed.
    #[error("table error: {0}")]
    Table(String),
}

/// The library's result type.
pub type Result<T> = std::result::Result<T, DiscoError>;

impl DiscoError {
    /// Shorthand for an [`DiscoError::InvalidParameter`].
    pub fn invalid(name: &'static str, value: impl ToString, why: impl Into<String>) -> Self {
        DiscoError::InvalidParameter {
            name,
            value: value.to_string(),
            why: why.into(),
        }
    }

    /// Shorthand for an [`DiscoError::Io`].
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DiscoError::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
