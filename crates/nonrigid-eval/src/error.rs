//! The crate's one error type. Every variant names the file (and line, row or column where there
//! is one) and the reason, so the CLI can print it as is.

use std::path::PathBuf;

/// Everything that can go wrong while reading inputs or writing outputs.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A malformed `.cla` classification file.
    #[error("{}:{line}: {reason}", path.display())]
    Cla {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when the problem concerns the whole file).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A malformed or inconsistent dissimilarity matrix.
    #[error("{}: {reason}", path.display())]
    Matrix {
        /// The file.
        path: PathBuf,
        /// What is wrong (with the row and column where one entry is at fault).
        reason: String,
    },
    /// A database folder that does not match its classification.
    #[error("{}: {reason}", path.display())]
    Dataset {
        /// The folder or file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Arguments that do not fit together (lengths that disagree, an empty run list).
    #[error("{0}")]
    Input(String),
    /// A chart could not be drawn.
    #[error("plot {}: {reason}", path.display())]
    Plot {
        /// The output file (or `<svg>` for an in-memory chart).
        path: PathBuf,
        /// The drawing backend's message.
        reason: String,
    },
}

impl EvalError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EvalError::Io {
            path: path.into(),
            source,
        }
    }

    /// True when the error is the user's input being wrong (exit code 2 in the CLI) rather than
    /// the machine failing (a write error, a plot backend error).
    pub fn is_bad_input(&self) -> bool {
        match self {
            EvalError::Io { source, .. } => matches!(
                source.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::InvalidData
            ),
            EvalError::Plot { .. } => false,
            _ => true,
        }
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, EvalError>;

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename, so a
/// reader never sees half a file.
pub(crate) fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(&dir).map_err(|e| EvalError::io(&dir, e))?;
    tmp.write_all(bytes).map_err(|e| EvalError::io(path, e))?;
    tmp.persist(path)
        .map_err(|e| EvalError::io(path, e.error))?;
    readable(path)
}

/// Gives a file written through a temporary file the usual `rw-r--r--` mode (temporary files
/// are created owner-only).
pub(crate) fn readable(path: &std::path::Path) -> Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o644))
            .map_err(|e| EvalError::io(path, e))?;
    }
    Ok(())
}
