//! Errors of the signal crate: each names the parameter or sample at fault and why.

/// Something wrong with a filter-bank parameter or an input signal.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SignalError {
    /// A parameter is out of its range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// The signal does not have the length the transform was built for.
    #[error("signal has {got} samples but the transform was built for {expected}")]
    WrongLength {
        /// Length the transform was built for.
        expected: usize,
        /// Length of the signal given.
        got: usize,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} is not finite ({value})")]
    NonFinite {
        /// Index of the sample.
        index: usize,
        /// Its value.
        value: f64,
    },
}
