//! Errors of loading a scene: each names the file, the line and column, and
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
pub enum SceneError {
    /// The scene file could not be read.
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

impl SceneError {
    /// The key path the error is about (empty for read errors and top-level
    /// syntax errors).
    pub fn path(&self) -> &str {
        match self {
            SceneError::Read { .. } => "",
            SceneError::Parse { path, .. } | SceneError::Invalid { path, .. } => path,
        }
    }

    /// Where the error is, if it is inside the file.
    pub fn location(&self) -> Option<&Location> {
        match self {
            SceneError::Read { .. } => None,
            SceneError::Parse { at, .. } | SceneError::Invalid { at, .. } => Some(at),
        }
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SceneError::Read { file, source } => {
                write!(f, "{}: cannot read scene: {source}", file.display())
            }
            SceneError::Parse { at, path, message } | SceneError::Invalid { at, path, message } => {
                if path.is_empty() {
                    write!(f, "{at}: {message}")
                } else {
                    write!(f, "{at}: `{path}`: {message}")
                }
            }
        }
    }
}

impl std::error::Error for SceneError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SceneError::Read { source, .. } => Some(source),
            _ => None,
        }
    }
}
