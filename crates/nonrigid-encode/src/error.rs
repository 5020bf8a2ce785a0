//! Error values of the encoding layer.

/// Why an encoding step refused its input.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// A matrix or vector has the wrong width.
    #[error("{what}: expected dimension {expected}, found {found}")]
    DimMismatch {
        /// Which input.
        what: &'static str,
        /// The dimension required.
        expected: usize,
        /// The dimension given.
        found: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what}: non-finite value at row {row}, column {col}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row of the bad element.
        row: usize,
        /// Column of the bad element.
        col: usize,
    },
    /// Too few rows to fit the model.
    #[error("{what}: needs at least {needed} rows, got {got}")]
    TooFewRows {
        /// Which model or input.
        what: &'static str,
        /// Rows required.
        needed: usize,
        /// Rows given.
        got: usize,
    },
    /// A parameter is out of its domain.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParam {
        /// Parameter name.
        name: &'static str,
        /// Why it is refused.
        reason: String,
    },
    /// A dense eigendecomposition failed to converge.
    #[error("eigendecomposition of {what} failed: {reason}")]
    Eigen {
        /// Which matrix.
        what: &'static str,
        /// The solver's reason.
        reason: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, EncodeError>;

/// Build an [`EncodeError::InvalidParam`].
pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> EncodeError {
    EncodeError::InvalidParam {
        name,
        reason: reason.into(),
    }
}
