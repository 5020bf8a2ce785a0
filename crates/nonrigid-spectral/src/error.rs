//! Errors of the spectral crate: each names the element or parameter at fault and why.

/// Something that went wrong building an operator, solving for eigenpairs or a signature.
#[derive(Debug, thiserror::Error)]
pub enum SpectralError {
    /// The mesh itself is unusable (non-finite coordinate, no faces, ...).
    #[error("invalid mesh for the Laplace-Beltrami operator: {0}")]
    InvalidMesh(String),
    /// A vertex belongs to no triangle: the operator would have an empty row.
    #[error(
        "vertex {vertex} is not referenced by any triangle (remove unreferenced vertices first)"
    )]
    UnreferencedVertex {
        /// The vertex index.
        vertex: usize,
    },
    /// A parameter is out of its range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// The sparse Cholesky factorisation of `L - sigma M` failed.
    #[error("sparse Cholesky of L - sigma*M failed (sigma = {sigma}): {reason}")]
    Factorization {
        /// The shift used.
        sigma: f64,
        /// faer's message.
        reason: String,
    },
    /// A dense eigendecomposition failed to converge.
    #[error("dense self-adjoint eigendecomposition failed: {0}")]
    DenseEigen(String),
    /// The iteration did not reach the residual tolerance.
    #[error("eigensolver did not converge: {converged} of {wanted} pairs within tol {tol:e} after {restarts} restarts (largest residual {max_residual:e})")]
    NotConverged {
        /// Pairs that met the tolerance.
        converged: usize,
        /// Pairs asked for.
        wanted: usize,
        /// The tolerance.
        tol: f64,
        /// Restarts done.
        restarts: usize,
        /// Largest relative residual among the wanted pairs.
        max_residual: f64,
    },
    /// A signature needs more eigenpairs than were supplied.
    #[error("not enough eigenpairs: {0}")]
    TooFewPairs(String),
    /// Reading or writing the cache failed.
    #[error("eigenpair cache: {0}")]
    Io(#[from] std::io::Error),
}
