//! Errors of the mesh crate: every one names where it happened and why.

use std::path::PathBuf;

/// Something wrong with a mesh or a mesh file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file's content is malformed: `path:line: reason` (line 0 when not line-based).
    #[error("{}:{line}: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line (or 0 for binary formats / unknown).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The mesh itself is invalid (index out of range, non-finite coordinate, ...).
    #[error("invalid mesh: {0}")]
    Invalid(String),
    /// An I/O failure reading or writing a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

impl MeshError {
    /// True when the error is the input's fault (malformed file or invalid mesh), not the system's.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, MeshError::Io { .. })
            || matches!(self, MeshError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
    }
}
