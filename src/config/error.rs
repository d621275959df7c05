//! Errors of loading a config file (a scene, a trajectory): each names the
//! file, the line and column, and
//! the key path, and says what is allowed.

use std::fmt;
use std::path::PathBuf;

/// Where in a config file something is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file as the user named it (or `<embedded default>`).
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub col: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.col)
    }
}

/// The error of [`super::load`] and [`super::parse`].
#[derive(Debug)]
pub enum ConfigError {
    /// The file could not be read.
    Read {
        file: PathBuf,
        source: std::io::Error,
    },
    /// The text is not valid RON, a key is unknown, a key is missing, or a
    /// value has the wrong type.
    Parse {
        at: Location,
        /// Dotted key path, e.g. `volume.shapes[2]`; empty at the top level.
        path: String,
        message: String,
    },
    /// A value has the right type but is not allowed, or the file it names
    /// cannot be used.
    Invalid {
        at: Location,
        /// Dotted key path of the offending value.
        path: String,
        message: String,
    },
}

impl ConfigError {
    /// The key path the error is about (empty for read errors and top-level
    /// syntax errors).
    pub fn path(&self) -> &str {
        match self {
            ConfigError::Read { .. } => "",
            ConfigError::Parse { path, .. } | ConfigError::Invalid { path, .. } => path,
        }
    }

    /// Where the error is, if it is inside the file.
    pub fn location(&self) -> Option<&Location> {
        match self {
            ConfigError::Read { .. } => None,
            ConfigError::Parse { at, .. } | ConfigError::Invalid { at, .. } => Some(at),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Read { file, source } => {
                write!(f, "{}: cannot read: {source}", file.display())
            }
            ConfigError::Parse { at, path, message }
            | ConfigError::Invalid { at, path, message } => {
                if path.is_empty() {
                    write!(f, "{at}: {message}")
                } else {
                    write!(f, "{at}: `{path}`: {message}")
                }
            }
        }
    }
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ConfigError::Read { source, .. } => Some(source),
            _ => None,
        }
    }
}
