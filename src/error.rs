//! The crate's error type. Every variant maps to exit status 2 at the command line (bad
//! input); numeric failure inside a run is not an error but a flagged result.

use std::path::PathBuf;

/// Everything that can go wrong before or around a run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The MJCF model could not be loaded or does not have the expected shape.
    #[error("model {source_name}: {message}")]
    Model {
        /// File path, or `built-in` for the embedded model.
        source_name: String,
        /// What is wrong with it.
        message: String,
    },
    /// A scenario value is unknown, of the wrong type, or out of range.
    #[error("scenario key `{key}`: {message}")]
    Scenario {
        /// Dotted path of the offending key (e.g. `plant.m2`).
        key: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder concerned.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// A command-line argument is invalid in a way clap cannot see.
    #[error("{0}")]
    Usage(String),
}

impl Error {
    /// Shorthand for a [`Error::Scenario`].
    pub fn scenario(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Scenario { key: key.into(), message: message.into() }
    }

    /// Shorthand for an [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
}

/// `s` on one line: every run of whitespace (newlines included) becomes one space.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
