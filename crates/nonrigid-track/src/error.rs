//! Errors of the track runner: every one names the file, run or mesh and the reason.

use std::path::PathBuf;

/// Something that stops a track.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// A mesh of the database cannot be read or used (found by the validation pass).
    #[error("{}: {reason} (use --skip-bad to leave such meshes out)", path.display())]
    BadMesh {
        /// The mesh file.
        path: PathBuf,
        /// Why it cannot be used.
        reason: String,
    },
    /// A run name that is neither a Table 1 run nor a baseline.
    #[error("unknown run {0:?} (`nonrigid runs` lists them)")]
    UnknownRun(String),
    /// A run that is registered but not implemented yet.
    #[error("run {0} is not implemented yet (`nonrigid runs` lists the implemented ones)")]
    NotImplemented(String),
    /// Nothing to compute (no implemented run selected, or an empty database).
    #[error("{0}")]
    Nothing(String),
    /// The database folder or its classification is wrong.
    #[error(transparent)]
    Eval(#[from] nonrigid_eval::EvalError),
    /// A method failed.
    #[error("run family {family}: {source}")]
    Method {
        /// The family's id.
        family: String,
        /// What failed.
        source: nonrigid_methods::MethodError,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Generating the default benchmark failed.
    #[error("generating the default benchmark in {}: {reason}", path.display())]
    Synth {
        /// Where it was being written.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// Building or using an index failed.
    #[error(transparent)]
    Index(#[from] nonrigid_index::IndexError),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    Pool(String),
}

impl TrackError {
    /// True when the user's input (database, arguments) is at fault: the CLI exits with 2.
    pub fn is_bad_input(&self) -> bool {
        match self {
            TrackError::BadMesh { .. }
            | TrackError::UnknownRun(_)
            | TrackError::NotImplemented(_)
            | TrackError::Nothing(_) => true,
            TrackError::Eval(e) => e.is_bad_input(),
            TrackError::Index(e) => e.is_bad_input(),
            TrackError::Method { source, .. } => {
                matches!(source, nonrigid_methods::MethodError::BadMesh { .. })
            }
            _ => false,
        }
    }

    /// Wraps an I/O error with its path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        TrackError::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result with [`TrackError`].
pub type Result<T> = std::result::Result<T, TrackError>;
