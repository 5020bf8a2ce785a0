//! The `k` smallest eigenpairs of the generalized problem `L phi = lambda M phi` (cotangent
//! stiffness `L`, lumped mass `M`): block shift-invert Lanczos in the `M` inner product with thick
//! restart, plus a dense solver for small meshes.
//!
//! # Algorithm
//! Shift-invert (Ericsson and Ruhe 1980): with `sigma < 0`, `K = L - sigma M` is symmetric positive
//! definite, and the operator `A = K^-1 M` is self-adjoint in the `M` inner product with eigenvalues
//! `theta = 1 / (lambda - sigma)`, so the smallest `lambda` are the largest, best separated `theta`.
//! `K` is factored once by faer's sparse Cholesky (supernodal; ordered by minimum degree or by
//! the nested dissection of `crate::ordering`, whichever leaves fewer entries); each Lanczos step
//! solves for a whole block of right-hand sides in one sweep of the factor's columns
//! (`crate::interleaved_llt`).
//!
//! The Krylov basis is built by block Lanczos (Golub and Underwood 1977) with full
//! reorthogonalisation: each new block is projected on the three-term window (or the whole kept
//! basis after a restart), then once on the whole basis, a second time only when that pass removed
//! more than `1 - 1/sqrt 2` of a column ("twice is enough", Giraud, Langou and Rozloznik 2005), and
//! again per vector when a column loses more than three digits (DGKS, Daniel, Gragg, Kaufman and
//! Stewart 1976). A vanishing column (an exhausted Krylov space) is replaced by a random vector.
//! The pass on the whole basis only removes round-off (coefficients of `1e-13` to `1e-9` of the
//! column): its coefficients are computed in `f64`, but the product `V c` is taken from an `f32`
//! copy of the basis, whose relative error of about `1e-7` leaves at most `1e-13` of the
//! column, at half the memory traffic. The block itself is orthonormalised by Cholesky QR twice
//! (rows in parallel), and by Gram-Schmidt, with the DGKS correction, whenever a column keeps
//! less than `1e-3` of its norm or the Gram matrix is not numerically positive definite.
//! Every projection coefficient is kept, so `H = V^T M A V` is exact and the restart is the
//! Krylov-Schur form of thick restart (Wu and Simon 2000; Stewart 2001): the wanted Ritz vectors
//! plus the residual block, `H` = diag(theta) bordered by the coupling row. At a restart the
//! leading Ritz pairs (largest `theta`) whose true residuals are within the tolerance are
//! *locked* (hard locking, Stewart 2001, section 3): their couplings to the residual block, of the
//! size of their residuals, are dropped, so they stay exact Ritz vectors of the basis and every
//! later Rayleigh-Ritz step decomposes only the active rest of `H`; new blocks are still
//! orthogonalised against them. Rayleigh-Ritz uses faer's dense self-adjoint eigensolver.
//!
//! Locking is what keeps a clustered spectrum cheap. On a coiled tube (`tests/hard_meshes`: 3,842
//! vertices, 12 turns) the 240 longitudinal modes are well separated and converge in the first
//! basis, while pairs 241-300 open the first circumferential band, about 480 eigenvalues in
//! pairs at relative spacings of `1e-5` to `1e-3`, and need one restart; with the 240 converged
//! pairs locked, the second Rayleigh-Ritz step is a 526- instead of a 766-dimensional
//! eigenproblem (a third of the cost) and the Ritz vectors are computed from 526 columns, so the
//! tube costs what a smooth mesh of its size does.
//!
//! **Polynomials of the operator.** Lanczos does not run on `A` itself but on a polynomial of it
//! with the same eigenvectors that widens the relative gaps at the slowly converging top of the
//! wanted set, so fewer basis vectors are needed (polynomial preconditioning, Embree, Loe and
//! Morgan, SIAM J. Sci. Comput. 43, 2021; polynomial filtering, Saad, "Numerical Methods for
//! Large Eigenvalue Problems", 2nd ed., ch. 8). The basis, whose orthogonalisation grows with its
//! square, is what costs; each degree costs one more solve per block.
//!
//! *The default, a Chebyshev filter* (`power = 0`; `auto_filter`): `T_d((A - s) / s)`, the
//! Chebyshev polynomial of degree `d` (`d` solves per step, by the three-term recurrence), with
//! `2 s` the value of `A` at the cut `c lambda_W`, `lambda_W` Weyl's estimate `4 pi k / area`
//! of `lambda_k`, `c` = [`AUTO_FILTER_CUT`]. The unwanted values (`lambda` above the cut) are
//! held in `[-1, 1]` while the wanted ones grow like `T_d`, so the relative gap at the top of the
//! wanted set grows by about `d^2 / 2` where squaring gives 2; the basis is `3k/2 + 5 b` instead
//! of `5k/2 + b`. The degree is the highest up to [`AUTO_FILTER_DEGREE`] whose value at `lambda =
//! 0`, `T_d(2 (c lambda_W - sigma) / -sigma - 1)`, stays within `1e9`: the wanted values near the
//! cut are about 1, and degree 5 at the default shift (`1e10`) stalled on tori where 4 (`8e7`)
//! did not. The cut must lie above `lambda_k`; a restart whose `k`-th Ritz value is still inside
//! `[-1, 1]` says it does not (a surface whose `lambda_k` exceeds Weyl's estimate by 40%), and
//! the solve is repeated by plain shift-invert. Measured on tori, synthetic and hard meshes of
//! 3K-50K vertices for `k` from 20 to 300 (`docs/benchmarks.md`).
//!
//! *The squared operator* (`power = 2`, the default before the filter): `A^2`, two solves per
//! step. Squaring squares the spread of the wanted values, so the default shift is `-lambda_k /
//! 20` ([`default_shift`]), keeping `theta_1 / theta_k` near 21. *Plain shift-invert* (`power =
//! 1`, the reference path) is used when a caller's shift is too close to zero for either, and
//! when a polynomial stalls (two restarts that converge nothing new).
//!
//! A restart that leaves at most one block of pairs above the tolerance, by less than 100x, grows
//! the basis by one more block instead (`EXTENSION_BLOCKS`); the last block of wanted pairs, the
//! slowest to converge, is checked first, so a growing basis skips the other Ritz vectors; Rayleigh-Ritz checkpoints between
//! restarts are taken only when the convergence rate predicts all `k` pairs.
//!
//! **Convergence** is declared on the *true* residual of each wanted pair,
//! `||L x - lambda M x|| / (||L x|| + |lambda| ||M x|| + 1e-6 ||L||_1 ||x||)` at most `tol`
//! (default 1e-8); the last term is a floor for the null vectors. The Lanczos estimate
//! `||B y|| / theta` only decides when to compute true residuals. Plain shift-invert gives up after
//! 20 restarts without progress; pairs far below `|sigma|` that stall at a true-residual floor (the
//! shift-invert residual is amplified by about `(lambda - sigma) / lambda`) are then solved again
//! on their own slice with a shift scaled to them (`resolve_low_end`).
//!
//! **Output.** Eigenvalues ascending, eigenvectors `M`-orthonormal, each with its entry of largest
//! magnitude positive. The start block is drawn from ChaCha8 with the given seed, so equal input,
//! seed and thread count give equal bytes. Meshes with at most [`EigenOptions::dense_below`]
//! vertices, or where `k` is a large fraction of `n`, use the dense solver on `M^-1/2 L M^-1/2`;
//! `k > n` gives all `n` pairs with a warning in [`EigenPairs::warnings`].
//!
//! **Robustness.** [`robust_eigenpairs`] (and [`robust_eigenpairs_cached`], [`eigenpairs_cached`])
//! solve on the operator of [`laplacian::robust_operator`]: the cotangent one, bit for bit, on
//! clean meshes, the mollified intrinsic Delaunay one when a face makes it indefinite or its
//! Cholesky fails. When the iteration runs out of restarts the best Ritz pairs are returned with
//! their true residuals and a warning starting "not converged" ([`EigenPairs::num_converged`]), so
//! one hard mesh does not stop a run.
//!
//! **Operator policy.** [`EigenOptions::operator`] ([`OperatorChoice`]) says which operator those
//! entry points solve on. `Auto` (the default) is the choice above: the cotangent stiffness of
//! [`laplacian::cotangent`] (Pinkall and Polthier 1993) with the lumped mass, replaced by the
//! mollified intrinsic Delaunay operator only where a face would make it indefinite or its
//! factorisation fails. `IntrinsicDelaunay` solves on [`laplacian::robust_intrinsic_delaunay`]
//! (Sharp and Crane 2020: every edge length lengthened by the mollification `epsilon`, then
//! intrinsic edge flips to the Delaunay triangulation, so every manifold edge weight is
//! non-negative) on every mesh. The two agree on a Delaunay mesh with good triangles and differ
//! where a remesher or decimator leaves long thin triangles: the cotangent weights of a
//! non-Delaunay edge are negative, which perturbs the low spectrum, while the intrinsic
//! Delaunay operator converges to the same smooth-surface spectrum with positive weights
//! (Bobenko and Springborn 2007). `Auto` stays the default because it is exactly the operator
//! every run used before the choice existed: its results, and its cache keys, do not change.
//! The `IntrinsicDelaunay` key appends the choice, so neither reads the other's entries.
//!
//! **Solvers.** [`EigenOptions::solver`] selects the iterative method: [`Solver::Lanczos`] (the
//! default and the reference path, everything above) or [`Solver::Subspace`], the hierarchical
//! subspace iteration of [`crate::subspace`], which hands meshes too small to coarsen to Lanczos
//! and falls back to it, with a warning, wherever it misses the tolerance.
//!
//! Hand-written because no Rust crate solves the generalized shift-invert problem over a sparse
//! factorisation. Block 16 (8 below 100 pairs), the filter's degree, cut and basis are measured defaults; the
//! measurements, the clustered spectrum of a coiled tube, and what was tried and dropped (other
//! blocks and bases, LOBPCG, spectrum slicing, delayed reorthogonalisation, hierarchical subspace
//! iteration) are in `docs/benchmarks.md`.

use crate::interleaved_llt::InterleavedLlt;
use crate::laplacian::{self, OperatorChoice, OperatorKind};
use crate::{LaplaceBeltrami, SpectralError};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::TriMesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Which iterative method [`smallest_eigenpairs`] uses above [`EigenOptions::dense_below`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Solver {
    /// Block shift-invert Lanczos with thick restart (the module doc): the reference path.
    #[default]
    Lanczos,
    /// Hierarchical subspace iteration ([`crate::subspace`]), falling back to Lanczos on
    /// meshes too small to coarsen and wherever it misses the tolerance.
    Subspace,
}

/// Parameters of [`smallest_eigenpairs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EigenOptions {
    /// Number of eigenpairs wanted (capped at the number of vertices, with a warning).
    pub k: usize,
    /// The shift; `None` picks [`default_shift`] (a twentieth of Weyl's estimate of `lambda_k`,
    /// negated), which is scale-invariant. Must be negative so `L - sigma M` is definite.
    pub sigma: Option<f64>,
    /// Lanczos runs on `(K^-1 M)^power`; 1 is plain shift-invert, the reference path. 0 (the
    /// default) lets the solver choose: the Chebyshev filter of [`EigenOptions::chebyshev`] with
    /// the degree and cut of [`AUTO_FILTER_DEGREE`] and [`AUTO_FILTER_CUT`] where the shift
    /// allows it (always for the default shift), else 2 where the shift allows that, else 1 (see
    /// the module doc).
    pub power: usize,
    /// Relative true-residual tolerance (default 1e-8).
    pub tol: f64,
    /// Lanczos block size; 0 picks 16, or 8 below [`SMALL_BLOCK_BELOW_K`] pairs.
    pub block_size: usize,
    /// Largest Krylov basis before a restart; 0 picks `3k/2 + 5 block` on the Chebyshev filter,
    /// `5k/2 + block` on a power of the operator.
    pub max_basis: usize,
    /// Restarts before giving up.
    pub max_restarts: usize,
    /// Seed of the random start block.
    pub seed: u64,
    /// Meshes with at most this many vertices use the dense solver.
    pub dense_below: usize,
    /// The iterative method (default [`Solver::Lanczos`]).
    #[serde(default)]
    pub solver: Solver,
    /// Lock converged leading pairs at Lanczos restarts (default true; see the module doc).
    /// Solves that never restart give the same bytes either way.
    #[serde(default = "locking_default")]
    pub locking: bool,
    /// Which operator [`robust_eigenpairs`] and [`robust_eigenpairs_cached`] solve on (default
    /// [`OperatorChoice::Auto`]; see the module doc). [`smallest_eigenpairs`] solves the operator
    /// it is given and ignores it.
    #[serde(default)]
    pub operator: OperatorChoice,
    /// `Some((d, c))`: Lanczos runs on the Chebyshev filter `T_d((S - s) / s)` of
    /// `S = (K^-1 M)` instead of a power of it, `2 s` the value of `S` at `c` times Weyl's
    /// estimate of `lambda_k` (see the module doc); `None` (the default) leaves the choice to
    /// [`EigenOptions::power`].
    #[serde(default)]
    pub chebyshev: Option<(usize, f64)>,
}

/// The default of [`EigenOptions::locking`].
fn locking_default() -> bool {
    true
}

impl Default for EigenOptions {
    fn default() -> Self {
        EigenOptions {
            k: 300,
            sigma: None,
            power: 0,
            tol: 1e-8,
            block_size: 0,
            max_basis: 0,
            max_restarts: 100,
            seed: 0,
            dense_below: 1000,
            solver: Solver::Lanczos,
            locking: true,
            operator: OperatorChoice::Auto,
            chebyshev: None,
        }
    }
}

impl EigenOptions {
    /// The defaults with `k` pairs.
    pub fn with_k(k: usize) -> Self {
        EigenOptions {
            k,
            ..Default::default()
        }
    }

    /// A stable string naming these options, for cache keys. The `vecs-f32` prefix names the
    /// stored form of [`EigenPairs`] (vectors as f32), so entries written as f64 are never read.
    /// Without locking and with [`Solver::Lanczos`] it is the key of the options before either
    /// was selectable (their `Debug` form); locking (which changes the pairs of solves that
    /// restart, within the tolerance), another solver and an operator other than
    /// [`OperatorChoice::Auto`] are appended. So is the default Chebyshev filter that
    /// `power = 0` selects ([`AUTO_FILTER_DEGREE`], [`AUTO_FILTER_CUT`]): its pairs differ from
    /// those of the squared operator within the tolerance, so entries solved before it became
    /// the default are not read as its own.
    pub fn cache_key(&self) -> String {
        let EigenOptions {
            k,
            sigma,
            power,
            tol,
            block_size,
            max_basis,
            max_restarts,
            seed,
            dense_below,
            solver,
            locking,
            operator,
            chebyshev,
        } = self;
        let key = format!(
            "vecs-f32|EigenOptions {{ k: {k:?}, sigma: {sigma:?}, power: {power:?}, tol: {tol:?}, \
             block_size: {block_size:?}, max_basis: {max_basis:?}, max_restarts: {max_restarts:?}, \
             seed: {seed:?}, dense_below: {dense_below:?} }}"
        );
        let key = if *locking {
            format!("{key}|locking")
        } else {
            key
        };
        let key = match solver {
            Solver::Lanczos => key,
            other => format!("{key}|solver: {other:?}"),
        };
        let key = match operator {
            OperatorChoice::Auto => key,
            other => format!("{key}|operator: {other}"),
        };
        match chebyshev {
            None if *power == 0 => {
                format!("{key}|filter: auto {AUTO_FILTER_DEGREE} {AUTO_FILTER_CUT:?}")
            }
            None => key,
            Some((d, c)) => format!("{key}|chebyshev: {d:?} {c:?}"),
        }
    }
}

/// Eigenpairs of `L phi = lambda M phi`, ascending.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EigenPairs {
    /// Eigenvalues, ascending (one zero per connected component).
    pub values: Vec<f64>,
    /// Eigenvectors, `n x k` column-major (`vectors[i * n + v]` is vertex `v` of vector `i`),
    /// `M`-orthonormal. Serialized as f32 (see [`f32_vectors`]): it halves the cache, and the
    /// signatures built on the vectors do not need more than seven digits.
    #[serde(with = "f32_vectors")]
    pub vectors: Vec<f64>,
    /// Number of vertices.
    pub n: usize,
    /// The lumped masses used (the diagonal of `M`).
    pub mass: Vec<f64>,
    /// Relative true residual of each pair.
    pub residuals: Vec<f64>,
    /// The largest of `residuals`.
    pub max_residual: f64,
    /// The shift used.
    pub sigma: f64,
    /// Thick restarts done (0 for the dense solver; subspace steps on the finest level for the
    /// subspace solver).
    pub restarts: usize,
    /// "lanczos", "subspace" or "dense".
    pub method: String,
    /// Non-fatal issues (e.g. `k` capped at `n`).
    pub warnings: Vec<String>,
}

/// Serde adapter storing a `Vec<f64>` as a sequence of f32 (round to nearest) and reading it
/// back widened to f64.
pub mod f32_vectors {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes `v` as f32 values.
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&x| x as f32))
    }

    /// Reads f32 values as f64.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<f32>::deserialize(d)?
            .into_iter()
            .map(f64::from)
            .collect())
    }
}

impl EigenPairs {
    /// Rounds the vectors to f32 precision in place, i.e. to exactly what a cache read returns,
    /// so a freshly computed value and a cached one give the same downstream bytes.
    pub fn round_vectors_to_f32(&mut self) {
        self.vectors
            .iter_mut()
            .for_each(|x| *x = f64::from(*x as f32));
    }

    /// How many pairs have a true residual within `tol` (all of them unless the solver gave
    /// up; see the "not converged" entry of [`EigenPairs::warnings`]).
    pub fn num_converged(&self, tol: f64) -> usize {
        self.residuals.iter().filter(|&&r| r <= tol).count()
    }

    /// Number of pairs.
    pub fn k(&self) -> usize {
        self.values.len()
    }

    /// Eigenvector `i` (length `n`).
    pub fn vector(&self, i: usize) -> &[f64] {
        &self.vectors[i * self.n..(i + 1) * self.n]
    }

    /// Total area (sum of the masses).
    pub fn total_area(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// How many leading eigenvalues are zero (one per connected component): those below
    /// `1e-6 * max(lambda_last, 1/area)`.
    pub fn num_zero(&self) -> usize {
        let last = self.values.last().copied().unwrap_or(0.0);
        let thr = 1e-6 * last.max(1.0 / self.total_area());
        self.values.iter().take_while(|&&l| l <= thr).count()
    }

    /// Keeps only the first `k` pairs (no-op when there are fewer).
    pub fn truncate(&mut self, k: usize) {
        if k < self.k() {
            self.values.truncate(k);
            self.vectors.truncate(k * self.n);
            self.residuals.truncate(k);
            self.max_residual = self.residuals.iter().fold(0.0, |a: f64, &b| a.max(b));
        }
    }
}

/// The `k` smallest eigenpairs of the operator (see the module doc for the method).
pub fn smallest_eigenpairs(
    lb: &LaplaceBeltrami,
    opts: &EigenOptions,
) -> Result<EigenPairs, SpectralError> {
    if rayon::current_thread_index().is_none() {
        // Called from outside the thread pool: the whole solve moves onto a pool thread, so each
        // of its hundreds of parallel loops starts there instead of handing work across threads
        // and blocking the caller (a context switch per loop).
        return rayon::scope(|_| smallest_eigenpairs_in_pool(lb, opts));
    }
    smallest_eigenpairs_in_pool(lb, opts)
}

/// [`smallest_eigenpairs`] on a thread of the pool.
fn smallest_eigenpairs_in_pool(
    lb: &LaplaceBeltrami,
    opts: &EigenOptions,
) -> Result<EigenPairs, SpectralError> {
    let n = lb.n();
    if n == 0 {
        return Err(SpectralError::InvalidParameter("empty operator".into()));
    }
    if opts.k == 0 {
        return Err(SpectralError::InvalidParameter(
            "k must be at least 1".into(),
        ));
    }
    if !(opts.tol > 0.0 && opts.tol < 1.0) {
        return Err(SpectralError::InvalidParameter(format!(
            "tol = {} must lie in (0, 1)",
            opts.tol
        )));
    }
    let sigma = opts
        .sigma
        .unwrap_or_else(|| default_shift(opts.k.min(n), lb.total_area()));
    if !(sigma < 0.0 && sigma.is_finite()) {
        return Err(SpectralError::InvalidParameter(format!(
            "sigma = {sigma} must be negative and finite"
        )));
    }
    let mut warnings = Vec::new();
    let mut k = opts.k;
    if k > n {
        warnings.push(format!(
            "asked for {k} eigenpairs but the mesh has {n} vertices: returning {n}"
        ));
        k = n;
    }
    let b = block_size(opts, k);
    let chebyshev = opts
        .chebyshev
        .or_else(|| auto_filter(opts, k, sigma, lb.total_area()));
    let m_max = basis_size(opts, k, b, chebyshev.is_some());
    if n <= opts.dense_below || m_max + 2 * b > n {
        let mut p = dense(lb, k)?;
        p.sigma = sigma;
        p.warnings.extend(warnings);
        return Ok(p);
    }
    let resolved = EigenOptions {
        power: resolve_power(opts.power, sigma, k, lb.total_area()),
        chebyshev,
        ..opts.clone()
    };
    // Whether the first solve is already the reference path (plain shift-invert), and that
    // path's basis for when the filter or the squared operator falls back to it.
    let reference = resolved.power <= 1 && resolved.chebyshev.is_none();
    let m_plain = basis_size(opts, k, b, false);
    if opts.solver == Solver::Subspace {
        match crate::subspace::hierarchical(lb, k, sigma, operator_power(&resolved), &resolved) {
            Ok(Some(mut p)) => {
                p.warnings.extend(warnings);
                return Ok(p);
            }
            Ok(None) => {}
            Err(e @ SpectralError::Factorization { .. }) => return Err(e),
            Err(e) => warnings.push(format!(
                "subspace iteration failed ({e}); solved by block Lanczos instead"
            )),
        }
    }
    // A solve that ends with no converged pair or a non-finite residual has met a fault, not the
    // operator's spectrum (the same mesh converges when solved again: see the dense path's
    // residual check for the faer fault it guards against); it is solved again, up to
    // [`SPARSE_RETRIES`] times, with a warning. A fault-free first solve is returned as is.
    let attempt = |warnings: Vec<String>| -> Result<EigenPairs, SpectralError> {
        let first = match lanczos(lb, k, sigma, b, m_max, &resolved) {
            Err(SpectralError::NotConverged { .. } | SpectralError::DenseEigen(_))
                if !reference =>
            {
                None
            }
            other => Some(other?),
        };
        let p = match first {
            Some(p) if p.num_converged(opts.tol) >= k || reference => p,
            first => {
                // The filter or the squared operator stalled (their Ritz vectors can stop short of
                // a tight tolerance on some meshes) or the filter's cut lay below lambda_k: plain
                // shift-invert, which does neither; the better of the two is kept.
                let plain = EigenOptions {
                    power: 1,
                    chebyshev: None,
                    ..resolved.clone()
                };
                let second = match lanczos(lb, k, sigma, b, m_plain, &plain) {
                    Ok(q) => q,
                    Err(
                        e @ (SpectralError::NotConverged { .. } | SpectralError::DenseEigen(_)),
                    ) => {
                        return match first {
                            Some(first) => finish_smallest(lb, first, opts, k, warnings),
                            None => Err(e),
                        };
                    }
                    Err(e) => return Err(e),
                };
                match first {
                    Some(first)
                        if (first.num_converged(opts.tol), -first.max_residual)
                            > (second.num_converged(opts.tol), -second.max_residual) =>
                    {
                        first
                    }
                    _ => second,
                }
            }
        };
        finish_smallest(lb, p, opts, k, warnings)
    };
    let mut result = attempt(warnings.clone());
    for retry in 1..=SPARSE_RETRIES {
        let faulty = match &result {
            Err(SpectralError::NotConverged { .. }) => true,
            Ok(p) => !p.max_residual.is_finite() || p.num_converged(opts.tol) == 0,
            Err(_) => false,
        };
        if !faulty {
            break;
        }
        let why = match &result {
            Err(e) => e.to_string(),
            Ok(p) => format!("largest residual {:e}", p.max_residual),
        };
        let mut w = warnings.clone();
        w.push(format!(
            "block Lanczos solved again (attempt {}) after a faulty solve: {why}",
            retry + 1
        ));
        result = attempt(w);
    }
    result
}

/// The last steps of [`smallest_eigenpairs`]: the low-end slice when low pairs stalled
/// ([`resolve_low_end`]), the "not converged" warning, the earlier warnings.
fn finish_smallest(
    lb: &LaplaceBeltrami,
    mut p: EigenPairs,
    opts: &EigenOptions,
    k: usize,
    warnings: Vec<String>,
) -> Result<EigenPairs, SpectralError> {
    if p.num_converged(opts.tol) < k {
        if let Some(q) = resolve_low_end(lb, &p, opts)? {
            p = q;
        }
    }
    let converged = p.num_converged(opts.tol);
    if converged < k {
        p.warnings.push(format!(
            "not converged: {converged} of {k} pairs within tol {:e} after {} restarts (largest residual {:e}); the best pairs found are returned",
            opts.tol, p.restarts, p.max_residual
        ));
    }
    p.warnings.extend(warnings);
    Ok(p)
}

/// Low pairs that missed the tolerance, solved again on their own slice of the spectrum.
///
/// One shift cannot serve both ends of a spectrum that spans many decades: on a long thin tube
/// `lambda_2 ~ (pi / length)^2` can be `1e-5` of `lambda_k`, and with the shift at `-lambda_k / 20`
/// (or any shift far below the small values) their Ritz vectors reach a floor of true residual
/// above the tolerance (the shift-invert residual is amplified by about `(lambda - sigma) /
/// lambda` in the true residual of a small `lambda`). On a coiled tube with the shift at -1000
/// pairs 2-5 stayed between 3e-8 and 7e-8 for 100 restarts while every other pair had converged.
/// This solves the first `k2` pairs again with the shift `-lambda_k2 / 20` scaled to *them*
/// (`k2` at least twice past the last bad low pair, moved up to the next relative gap of
/// `1e-3` so the slice does not cut a cluster), and takes them when all converge to the same
/// values; `None` when there is no bad pair below `lambda_k / 100`, the slice would be the whole
/// problem, or it did not help.
fn resolve_low_end(
    lb: &LaplaceBeltrami,
    p: &EigenPairs,
    opts: &EigenOptions,
) -> Result<Option<EigenPairs>, SpectralError> {
    let (k, n, tol) = (p.k(), p.n, opts.tol);
    let top = p.values[k - 1];
    let Some(last_bad) = (0..k)
        .filter(|&i| !(p.residuals[i] <= tol) && p.values[i] < 0.01 * top)
        .max()
    else {
        return Ok(None);
    };
    let mut k2 = (2 * (last_bad + 1)).max(last_bad + 9);
    while k2 < k && !(p.values[k2] - p.values[k2 - 1] > 1e-3 * p.values[k2].abs()) {
        k2 += 1;
    }
    let lambda = p.values[k2.min(k) - 1];
    if k2 >= k || !(lambda > 0.0 && lambda.is_finite()) {
        return Ok(None);
    }
    let sigma = -lambda / 20.0;
    let slice_opts = EigenOptions {
        k: k2,
        sigma: Some(sigma),
        power: 2,
        ..opts.clone()
    };
    // A failed slice leaves the pairs as they were (the slice is only a repair).
    let Ok(q) = smallest_eigenpairs(lb, &slice_opts) else {
        return Ok(None);
    };
    let same = q
        .values
        .iter()
        .zip(&p.values)
        .all(|(a, b)| (a - b).abs() <= 1e-6 * top);
    if q.k() != k2 || q.num_converged(tol) < k2 || !same {
        return Ok(None);
    }
    let mut merged = p.clone();
    merged.values[..k2].copy_from_slice(&q.values);
    merged.vectors[..k2 * n].copy_from_slice(&q.vectors);
    merged.residuals[..k2].copy_from_slice(&q.residuals);
    merged.max_residual = merged.residuals.iter().fold(0.0, |a: f64, &b| a.max(b));
    merged.restarts += q.restarts;
    merged.warnings.push(format!(
        "the first {k2} pairs were solved again with shift {sigma:e} (their residuals had stalled at shift {:e})",
        p.sigma
    ));
    Ok(Some(merged))
}

/// Eigenpairs from the cache, or computed and stored, on the operator [`robust_eigenpairs`]
/// chooses: see [`robust_eigenpairs_cached`] (this drops the kind, which the pairs' warnings
/// still name when it is not the cotangent one).
pub fn eigenpairs_cached(
    mesh: &TriMesh,
    opts: &EigenOptions,
    cache: &DiskCache,
) -> Result<EigenPairs, SpectralError> {
    Ok(robust_eigenpairs_cached(mesh, opts, cache)?.0)
}

/// The warning [`robust_eigenpairs`] adds when it did not use the cotangent operator.
fn robust_warning(reason: &str) -> String {
    format!(
        "operator: {} instead of cotangent ({reason})",
        OperatorKind::RobustIntrinsicDelaunay
    )
}

/// The `k` smallest eigenpairs of `mesh` on a positive semi-definite operator, never stopped by
/// a bad triangle. With [`OperatorChoice::Auto`] (the default of [`EigenOptions::operator`]):
/// the cotangent operator when [`laplacian::cotangent_hazard`] finds nothing (then exactly
/// [`smallest_eigenpairs`] of [`laplacian::cotangent`]), else, or when the Cholesky
/// factorisation of the cotangent `L - sigma M` fails anyway, the mollified intrinsic Delaunay
/// operator [`laplacian::robust_intrinsic_delaunay`], and [`EigenPairs::warnings`] starts with a
/// line saying why. With [`OperatorChoice::IntrinsicDelaunay`]: that operator on every mesh,
/// with no such line (it was asked for). Returns the kind used.
pub fn robust_eigenpairs(
    mesh: &TriMesh,
    opts: &EigenOptions,
) -> Result<(EigenPairs, OperatorKind), SpectralError> {
    if opts.operator == OperatorChoice::IntrinsicDelaunay {
        let lb = laplacian::robust_intrinsic_delaunay(mesh, laplacian::MOLLIFY_FACTOR)?;
        return Ok((
            smallest_eigenpairs(&lb, opts)?,
            OperatorKind::RobustIntrinsicDelaunay,
        ));
    }
    let reason = match laplacian::cotangent_hazard(mesh)? {
        None => match smallest_eigenpairs(&laplacian::cotangent(mesh)?, opts) {
            Ok(p) => return Ok((p, OperatorKind::Cotangent)),
            Err(SpectralError::Factorization { sigma, reason }) => {
                format!("Cholesky of the cotangent L - sigma M failed at sigma = {sigma}: {reason}")
            }
            Err(e) => return Err(e),
        },
        Some(reason) => reason,
    };
    let lb = laplacian::robust_intrinsic_delaunay(mesh, laplacian::MOLLIFY_FACTOR)?;
    let mut p = smallest_eigenpairs(&lb, opts)?;
    p.warnings.insert(0, robust_warning(&reason));
    Ok((p, OperatorKind::RobustIntrinsicDelaunay))
}

/// [`robust_eigenpairs`] through the cache. A mesh that passes the cotangent test is stored under
/// the same key as before this choice existed (content hash, `cotangent`, the options), so
/// earlier entries stay valid; a robust result is stored under a key naming
/// [`OperatorKind::RobustIntrinsicDelaunay`] and [`laplacian::MOLLIFY_FACTOR`]. With
/// [`OperatorChoice::IntrinsicDelaunay`] the pairs are stored under that robust key with the
/// options' own key, which names the choice, so they never share an entry with an automatic
/// fallback (whose warnings differ). The vectors come back at f32 precision either way (see
/// [`EigenPairs::round_vectors_to_f32`]), so a cold and a warm run agree.
pub fn robust_eigenpairs_cached(
    mesh: &TriMesh,
    opts: &EigenOptions,
    cache: &DiskCache,
) -> Result<(EigenPairs, OperatorKind), SpectralError> {
    let hash = mesh.content_hash();
    let robust_key = cache_key_for(&hash, OperatorKind::RobustIntrinsicDelaunay, opts);
    let robust = |reason: String| -> Result<(EigenPairs, OperatorKind), SpectralError> {
        let p = cache.get_or_compute("eigen", &robust_key, || {
            let lb = laplacian::robust_intrinsic_delaunay(mesh, laplacian::MOLLIFY_FACTOR)?;
            let mut p = smallest_eigenpairs(&lb, opts)?;
            p.warnings.insert(0, robust_warning(&reason));
            p.round_vectors_to_f32();
            Ok::<_, SpectralError>(p)
        })?;
        Ok((p, OperatorKind::RobustIntrinsicDelaunay))
    };
    if opts.operator == OperatorChoice::IntrinsicDelaunay {
        let p = cache.get_or_compute("eigen", &robust_key, || {
            let mut p = robust_eigenpairs(mesh, opts)?.0;
            p.round_vectors_to_f32();
            Ok::<_, SpectralError>(p)
        })?;
        return Ok((p, OperatorKind::RobustIntrinsicDelaunay));
    }
    if let Some(reason) = laplacian::cotangent_hazard(mesh)? {
        return robust(reason);
    }
    let key = cache_key_for(&hash, OperatorKind::Cotangent, opts);
    if let Some(p) = cache.get::<EigenPairs>("eigen", &key) {
        return Ok((p, OperatorKind::Cotangent));
    }
    match smallest_eigenpairs(&laplacian::cotangent(mesh)?, opts) {
        Ok(mut p) => {
            p.round_vectors_to_f32();
            cache.put("eigen", &key, &p)?;
            Ok((p, OperatorKind::Cotangent))
        }
        Err(SpectralError::Factorization { sigma, reason }) => robust(format!(
            "Cholesky of the cotangent L - sigma M failed at sigma = {sigma}: {reason}"
        )),
        Err(e) => Err(e),
    }
}

/// The key under which [`robust_eigenpairs_cached`] stores the pairs of the mesh with content
/// hash `hash` solved on `kind` with `opts`: `hash|cotangent|options` or
/// `hash|robust-intrinsic-delaunay-1e-5|options` ([`laplacian::MOLLIFY_FACTOR`]).
pub fn cache_key_for(hash: &str, kind: OperatorKind, opts: &EigenOptions) -> String {
    match kind {
        OperatorKind::Cotangent => format!("{hash}|cotangent|{}", opts.cache_key()),
        OperatorKind::RobustIntrinsicDelaunay => format!(
            "{hash}|{kind}-{:e}|{}",
            laplacian::MOLLIFY_FACTOR,
            opts.cache_key()
        ),
    }
}

/// The key [`robust_eigenpairs_cached`] uses for a mesh with no unsafe face: the cotangent one
/// under [`OperatorChoice::Auto`], the intrinsic Delaunay one under
/// [`OperatorChoice::IntrinsicDelaunay`] (see [`cache_key_for`]).
pub fn primary_cache_key(hash: &str, opts: &EigenOptions) -> String {
    let kind = match opts.operator {
        OperatorChoice::Auto => OperatorKind::Cotangent,
        OperatorChoice::IntrinsicDelaunay => OperatorKind::RobustIntrinsicDelaunay,
    };
    cache_key_for(hash, kind, opts)
}

/// The default shift for `k` pairs on a surface of area `area`: `-lambda_k / 20` with Weyl's
/// law `lambda_k ~ 4 pi k / area` for the estimate. Far enough below zero that the
/// transformed spectrum spans only a factor of about 21 over the wanted pairs (so its square,
/// which `power = 2` uses, keeps the small wanted values well above round-off, and the default
/// filter can take degree 4), close enough that the wanted top of the spectrum stays separated.
pub fn default_shift(k: usize, area: f64) -> f64 {
    -weyl_lambda(k, area) / 20.0
}

/// Weyl's estimate `4 pi k / area` of the `k`-th eigenvalue of a closed surface.
fn weyl_lambda(k: usize, area: f64) -> f64 {
    4.0 * std::f64::consts::PI * k.max(1) as f64 / area
}

/// The operator power for shift `sigma`, `k` pairs and area `area` when `requested` is 0: 2 if
/// the transformed spectrum over the wanted pairs, `(lambda_k - sigma) / -sigma` with Weyl's
/// estimate of `lambda_k`, spans at most a factor of 100 (its square then stays within four
/// digits of the largest value, far above round-off), else 1. The default shift spans about 21.
fn resolve_power(requested: usize, sigma: f64, k: usize, area: f64) -> usize {
    if requested > 0 {
        return requested;
    }
    if (weyl_lambda(k, area) - sigma) / -sigma <= 100.0 {
        2
    } else {
        1
    }
}

/// The operator power in resolved options (see [`resolve_power`]).
fn operator_power(opts: &EigenOptions) -> usize {
    opts.power.max(1)
}

/// The spectral transformation Lanczos runs on.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Transform {
    /// `S^p`, `S = (K^-1 M)`.
    Power(usize),
    /// `T_degree((S - centre) / centre)`: the values of `S` in `[0, 2 centre]` (the unwanted
    /// eigenvalues, `lambda` above the cut) are held within `[-1, 1]`, the wanted ones above 1.
    Chebyshev { degree: usize, centre: f64 },
}

impl Transform {
    /// The eigenvalue `lambda` of the pencil from a Ritz value `t` of the transformed operator.
    fn lambda(self, t: f64, sigma: f64) -> f64 {
        match self {
            Transform::Power(p) => lambda_of(t, sigma, p),
            Transform::Chebyshev { degree, centre } => {
                let d = degree as f64;
                let x = if t > 1.0 {
                    (t.acosh() / d).cosh()
                } else {
                    (t.max(-1.0).acos() / d).cos()
                };
                sigma + 1.0 / (centre * (x + 1.0))
            }
        }
    }

    /// Whether a Ritz value lies where the transformation is one-to-one on the wanted pairs.
    fn amplified(self, t: f64) -> bool {
        match self {
            Transform::Power(_) => t > 0.0,
            Transform::Chebyshev { .. } => t > 1.0,
        }
    }
}

/// The transformation of resolved options for `k` pairs at shift `sigma` on area `area`.
fn transform(opts: &EigenOptions, k: usize, sigma: f64, area: f64) -> Transform {
    match opts.chebyshev {
        Some((degree, cut)) if degree >= 1 && cut > 0.0 => {
            let lambda_cut = cut * weyl_lambda(k, area);
            Transform::Chebyshev {
                degree,
                centre: 0.5 / (lambda_cut - sigma),
            }
        }
        _ => Transform::Power(operator_power(opts)),
    }
}

/// The eigenvalues of the first `k` Ritz values (see [`Transform::lambda`]).
fn ritz_lambdas(theta: &[f64], k: usize, sigma: f64, tr: Transform) -> Vec<f64> {
    theta[..k].iter().map(|&t| tr.lambda(t, sigma)).collect()
}

/// The eigenvalue `lambda` of the pencil from a Ritz value `t = theta^power` of
/// `(K^-1 M)^power`, `theta = 1 / (lambda - sigma)`.
fn lambda_of(t: f64, sigma: f64, power: usize) -> f64 {
    let theta = match power {
        1 => t,
        2 => t.sqrt(),
        p => t.powf(1.0 / p as f64),
    };
    sigma + 1.0 / theta
}

/// The Lanczos block: [`EigenOptions::block_size`], or 16, or 8 below [`SMALL_BLOCK_BELOW_K`]
/// pairs, where a basis of `3k/2 + 5 b` columns leaves a block of 16 too few steps (measured:
/// `docs/benchmarks.md`).
fn block_size(opts: &EigenOptions, k: usize) -> usize {
    let b = if opts.block_size > 0 {
        opts.block_size
    } else if k < SMALL_BLOCK_BELOW_K {
        8
    } else {
        16
    };
    b.min(k.max(2))
}

/// Below this many pairs the default block ([`EigenOptions::block_size`] 0) is 8 instead of 16.
pub const SMALL_BLOCK_BELOW_K: usize = 100;

/// The largest basis before a restart: [`EigenOptions::max_basis`], or `3k/2 + 5 b` on the
/// Chebyshev filter and `5k/2 + b` on a power of the operator (measured defaults, see
/// `docs/benchmarks.md`); at least `k + 2 b`.
fn basis_size(opts: &EigenOptions, k: usize, b: usize, filtered: bool) -> usize {
    let m = if opts.max_basis > 0 {
        opts.max_basis
    } else if filtered {
        (3 * k) / 2 + 5 * b
    } else {
        (5 * k) / 2 + b
    };
    m.max(k + 2 * b)
}

/// The degree of the default Chebyshev filter (the highest it uses; see `auto_filter`).
pub const AUTO_FILTER_DEGREE: usize = 4;
/// The cut of the default Chebyshev filter, in units of Weyl's estimate of `lambda_k`.
pub const AUTO_FILTER_CUT: f64 = 1.4;
/// The largest value the default filter may reach on the spectrum, `T_d(x_0)` at `lambda = 0`:
/// wanted values near the cut are about 1, so this bounds their relative round-off by
/// `1e9 * eps`, about `2e-7` (degree 5 at the default shift, `T_5(57) = 1e10`, stalled on tori
/// in `docs/benchmarks.md`, and degree 6, about `1e12`, stalled in every setting).
const AUTO_FILTER_SPAN: f64 = 1e9;

/// The filter `(degree, cut)` that `power = 0` with no explicit [`EigenOptions::chebyshev`]
/// selects for block Lanczos (the subspace solver ignores it, and its fallback to Lanczos uses
/// it): cut [`AUTO_FILTER_CUT`] and the highest degree up to [`AUTO_FILTER_DEGREE`] whose value
/// at `lambda = 0` stays within [`AUTO_FILTER_SPAN`]; `None` (a power of the operator instead)
/// for an explicit power or a shift so close to zero that no degree of at least 2 fits.
fn auto_filter(opts: &EigenOptions, k: usize, sigma: f64, area: f64) -> Option<(usize, f64)> {
    if opts.power != 0 {
        return None;
    }
    let lambda_cut = AUTO_FILTER_CUT * weyl_lambda(k, area);
    // x at lambda = 0 of the filter's argument (S - s) / s, 2 s = 1 / (lambda_cut - sigma).
    let x0 = 2.0 * (lambda_cut - sigma) / -sigma - 1.0;
    let degree = (2..=AUTO_FILTER_DEGREE)
        .rev()
        .find(|&d| (d as f64 * x0.acosh()).cosh() <= AUTO_FILTER_SPAN)?;
    Some((degree, AUTO_FILTER_CUT))
}

/// Maximum absolute column sum of `L`.
pub(crate) fn norm1(lb: &LaplaceBeltrami) -> f64 {
    let l = lb.stiffness.as_ref();
    let cp = l.symbolic().col_ptr();
    let vals = l.val();
    (0..lb.n())
        .map(|j| vals[cp[j]..cp[j + 1]].iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// True relative residuals of the columns of `x` (n x k) with eigenvalues `lambda`: groups of
/// [`RESIDUAL_GROUP`] columns in parallel, each group's `L x` gathered row by row from the
/// stored columns of the symmetric `L` in one pass over `L` (so `L` is read once per group, not
/// once per column, and no `n x k` product is allocated), each column's sums in row order
/// whatever the thread count or grouping.
fn true_residuals(lb: &LaplaceBeltrami, x: MatRef<'_, f64>, lambda: &[f64], l1: f64) -> Vec<f64> {
    use rayon::prelude::*;
    let k = x.ncols();
    let starts: Vec<usize> = (0..k).step_by(RESIDUAL_GROUP).collect();
    let per_group: Vec<Vec<f64>> = starts
        .into_par_iter()
        .map(|c0| {
            let g = RESIDUAL_GROUP.min(k - c0);
            nonrigid_mesh::simd::with_wide_simd(
                #[inline(always)]
                || group_residuals(lb, x.subcols(c0, g), &lambda[c0..c0 + g], l1),
            )
        })
        .collect();
    per_group.concat()
}

/// Columns per pass over `L` in [`true_residuals`] (one 64-byte row of them per stored entry).
const RESIDUAL_GROUP: usize = 8;

/// The relative residuals ([`residual_ratio`]'s formula) of at most [`RESIDUAL_GROUP`] columns:
/// the group copied vertex-major, then per row `(L x)_i` for every column from row `i`'s stored
/// entries, and the four sums of each column accumulated in row order.
#[inline(always)]
fn group_residuals(lb: &LaplaceBeltrami, x: MatRef<'_, f64>, lambda: &[f64], l1: f64) -> Vec<f64> {
    const G: usize = RESIDUAL_GROUP;
    let l = lb.stiffness.as_ref();
    let (cp, ri, vals) = (l.symbolic().col_ptr(), l.symbolic().row_idx(), l.val());
    let (n, g) = (x.nrows(), x.ncols());
    debug_assert!(g <= G);
    // Unused lanes hold zeros and are dropped at the end.
    let mut xt = vec![0.0f64; n * G];
    for c in 0..g {
        for (i, &v) in x.col(c).iter().enumerate() {
            xt[i * G + c] = v;
        }
    }
    let mut lam = [0.0f64; G];
    lam[..g].copy_from_slice(lambda);
    let (mut r2, mut lx2, mut mx2, mut x2) = ([0.0f64; G], [0.0f64; G], [0.0f64; G], [0.0f64; G]);
    for i in 0..n {
        // As `Iterator::sum` of the products in stored order, per column.
        let mut li = [-0.0f64; G];
        for (&r, &v) in ri[cp[i]..cp[i + 1]].iter().zip(&vals[cp[i]..cp[i + 1]]) {
            let xr: &[f64; G] = xt[r * G..r * G + G].try_into().expect("a row of G");
            for c in 0..G {
                li[c] += v * xr[c];
            }
        }
        let mi = lb.mass[i];
        let xi: &[f64; G] = xt[i * G..i * G + G].try_into().expect("a row of G");
        for c in 0..G {
            let mxi = mi * xi[c];
            let res = li[c] - lam[c] * mxi;
            r2[c] += res * res;
            lx2[c] += li[c] * li[c];
            mx2[c] += mxi * mxi;
            x2[c] += xi[c] * xi[c];
        }
    }
    (0..g)
        .map(|c| residual_from_sums(r2[c], lx2[c], mx2[c], x2[c], lam[c], l1))
        .collect()
}

/// The relative residual ([`residual_ratio`]) of one column, `L x` gathered row by row: the
/// reference that [`group_residuals`] must reproduce bit for bit.
#[cfg(test)]
fn column_residual(lb: &LaplaceBeltrami, x: faer::ColRef<'_, f64>, lambda: f64, l1: f64) -> f64 {
    let l = lb.stiffness.as_ref();
    let (cp, ri, vals) = (l.symbolic().col_ptr(), l.symbolic().row_idx(), l.val());
    let x: Vec<f64> = x.iter().copied().collect();
    let lx = (0..x.len()).map(|i| {
        ri[cp[i]..cp[i + 1]]
            .iter()
            .zip(&vals[cp[i]..cp[i + 1]])
            .map(|(&r, &v)| v * x[r])
            .sum()
    });
    residual_ratio(lx.zip(x.iter().copied()).zip(&lb.mass), lambda, l1)
}

/// `|L x - lambda M x| / (|L x| + |lambda| |M x| + 1e-6 |L|_1 |x|)` from the rows
/// `((L x)_i, x_i), m_i`, summed in row order.
#[inline(always)]
fn residual_ratio<'m>(
    rows: impl Iterator<Item = ((f64, f64), &'m f64)>,
    lambda: f64,
    l1: f64,
) -> f64 {
    let (mut r2, mut lx2, mut mx2, mut x2) = (0.0, 0.0, 0.0, 0.0);
    for ((li, xi), &mi) in rows {
        let mxi = mi * xi;
        let r = li - lambda * mxi;
        r2 += r * r;
        lx2 += li * li;
        mx2 += mxi * mxi;
        x2 += xi * xi;
    }
    residual_from_sums(r2, lx2, mx2, x2, lambda, l1)
}

/// [`residual_ratio`] from its four sums of squares: `|L x - lambda M x|^2`, `|L x|^2`,
/// `|M x|^2` and `|x|^2`.
#[inline(always)]
fn residual_from_sums(r2: f64, lx2: f64, mx2: f64, x2: f64, lambda: f64, l1: f64) -> f64 {
    r2.sqrt() / (lx2.sqrt() + lambda.abs() * mx2.sqrt() + 1e-6 * l1 * x2.sqrt())
}

/// The relative true residuals of [`true_residuals`] from `lx = L x` already computed.
#[inline(always)]
pub(crate) fn relative_residuals(
    lx: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
    lambda: &[f64],
    mass: &[f64],
    l1: f64,
) -> Vec<f64> {
    (0..x.ncols())
        .map(|c| {
            let rows = lx.col(c).iter().copied().zip(x.col(c).iter().copied());
            residual_ratio(rows.zip(mass), lambda[c], l1)
        })
        .collect()
}

/// Flips each column so its largest-magnitude entry is positive.
pub(crate) fn fix_signs(vectors: &mut [f64], n: usize) {
    for v in vectors.chunks_mut(n) {
        let mut best = 0.0f64;
        let mut sign = 1.0;
        for &x in v.iter() {
            if x.abs() > best * (1.0 + 1e-12) {
                best = x.abs();
                sign = x.signum();
            }
        }
        if sign < 0.0 {
            v.iter_mut().for_each(|x| *x = -*x);
        }
    }
}

/// Dense solver: eigen of `M^-1/2 L M^-1/2`, checked by its true residuals.
///
/// A dense decomposition is exact to round-off (residuals near `1e-10` relative), so a pair
/// whose true residual exceeds [`DENSE_RESIDUAL_LIMIT`] means the decomposition itself came
/// back wrong: on this project's 2-core machines faer's dense eigensolver, called from two
/// threads at once under heavy load, returned such results a few times in a hundred
/// (residuals `1e-4` to `5e-2`, eigenvalues off in the fifth digit), never when re-run. The
/// decomposition is therefore repeated, up to [`DENSE_ATTEMPTS`] times, until it passes; a
/// result that never passes is returned with a warning naming its residual.
fn dense(lb: &LaplaceBeltrami, k: usize) -> Result<EigenPairs, SpectralError> {
    let mut last = None;
    for attempt in 1..=DENSE_ATTEMPTS {
        let p = dense_once(lb, k)?;
        if p.max_residual <= DENSE_RESIDUAL_LIMIT {
            if attempt > 1 {
                DENSE_RETRIES.fetch_add(attempt - 1, std::sync::atomic::Ordering::Relaxed);
            }
            return Ok(p);
        }
        last = Some(p);
    }
    let mut p = last.expect("at least one attempt");
    p.warnings.push(format!(
        "the dense eigensolver's result failed its residual check {DENSE_ATTEMPTS} times \
         (largest true residual {:.1e}, limit {DENSE_RESIDUAL_LIMIT:.0e})",
        p.max_residual
    ));
    Ok(p)
}

/// The largest true residual a dense solve may have (exact solves give about `1e-10`).
pub const DENSE_RESIDUAL_LIMIT: f64 = 1e-7;

/// How many times a dense solve is tried before its result is returned with a warning.
const DENSE_ATTEMPTS: usize = 4;

/// Dense solves repeated because a result failed its residual check (a diagnostic).
pub static DENSE_RETRIES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// One dense decomposition (see [`dense`]).
fn dense_once(lb: &LaplaceBeltrami, k: usize) -> Result<EigenPairs, SpectralError> {
    let n = lb.n();
    let isq: Vec<f64> = lb.mass.iter().map(|m| 1.0 / m.sqrt()).collect();
    let mut s = Mat::<f64>::zeros(n, n);
    let l = lb.stiffness.as_ref();
    let cp = l.symbolic().col_ptr();
    let ri = l.symbolic().row_idx();
    let vals = l.val();
    for j in 0..n {
        for p in cp[j]..cp[j + 1] {
            let i = ri[p];
            s[(i, j)] += vals[p] * isq[i] * isq[j];
        }
    }
    let evd = s
        .as_ref()
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| SpectralError::DenseEigen(format!("{e:?}")))?;
    let u = evd.U();
    let sv = evd.S();
    let values: Vec<f64> = (0..k).map(|i| sv[i]).collect();
    let mut x = Mat::<f64>::zeros(n, k);
    for c in 0..k {
        for i in 0..n {
            x[(i, c)] = u[(i, c)] * isq[i];
        }
    }
    let residuals = true_residuals(lb, x.as_ref(), &values, norm1(lb));
    let mut vectors = Vec::with_capacity(n * k);
    for c in 0..k {
        vectors.extend_from_slice(x.col_as_slice(c));
    }
    fix_signs(&mut vectors, n);
    let max_residual = residuals.iter().fold(0.0, |a: f64, &b| a.max(b));
    Ok(EigenPairs {
        values,
        vectors,
        n,
        mass: lb.mass.clone(),
        residuals,
        max_residual,
        sigma: 0.0,
        restarts: 0,
        method: "dense".into(),
        warnings: Vec::new(),
    })
}

/// Number of per-vector DGKS passes so far (a diagnostic for benchmarks).
pub static DGKS_COUNT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Number of second full reorthogonalisation passes so far (a diagnostic for benchmarks).
pub static SECOND_PASS_COUNT: std::sync::atomic::AtomicUsize =
    std::sync::atomic::AtomicUsize::new(0);

/// `M`-inner product of two vectors, summed in eight interleaved lanes (then the lanes in order,
/// then the tail): a single running sum is one dependent add per entry, which made the
/// in-block Gram-Schmidt latency-bound.
#[inline]
fn mdot(m: &[f64], a: &[f64], b: &[f64]) -> f64 {
    const LANES: usize = 8;
    let len = m.len().min(a.len()).min(b.len());
    let (m, a, b) = (&m[..len], &a[..len], &b[..len]);
    let mut acc = [0.0f64; LANES];
    let (mc, ac, bc) = (
        m.chunks_exact(LANES),
        a.chunks_exact(LANES),
        b.chunks_exact(LANES),
    );
    let tail = len - len % LANES;
    for ((m, a), b) in mc.zip(ac).zip(bc) {
        for l in 0..LANES {
            acc[l] += m[l] * a[l] * b[l];
        }
    }
    let mut s = acc.iter().sum::<f64>();
    for i in tail..len {
        s += m[i] * a[i] * b[i];
    }
    s
}

/// `M`-norms of the columns of `w`, the columns in parallel.
fn m_norms(mass: &[f64], w: MatRef<'_, f64>) -> Vec<f64> {
    use rayon::prelude::*;
    (0..w.ncols())
        .into_par_iter()
        .map(|c| {
            let x = w.col(c).try_as_col_major().unwrap().as_slice();
            nonrigid_mesh::simd::with_avx2(
                #[inline(always)]
                || mdot(mass, x, x).sqrt(),
            )
        })
        .collect()
}

/// Rows per task of the row-parallel block passes ([`cholqr_pass`], `Basis::set_cols`): small
/// enough that a 10K-vertex block splits into tasks that balance on two threads.
const BLOCK_ROW_CHUNK: usize = 1024;

/// One pass of Cholesky QR in the `M` inner product (Stathopoulos and Wu, SIAM J. Sci. Comput.
/// 23, 2002; twice, "CholQR2", Fukaya et al. 2014): `G = W^T M W = R^T R`, then `W <- W R^-1`,
/// rows in parallel; returns `R`. Two passes orthonormalise to round-off when `W` is far from
/// rank-deficient, which the first pass ensures: it declines (`None`, `W` untouched) when the
/// Cholesky factor fails or, with `orig` given, when a column keeps less than `1e-3` of its norm
/// before the projection (the case where Gram-Schmidt's DGKS correction projects once more).
fn cholqr_pass(mass: &[f64], w: &mut Mat<f64>, orig: Option<&[f64]>) -> Option<Mat<f64>> {
    use rayon::prelude::*;
    let (n, b) = (w.nrows(), w.ncols());
    let mut mw_buf = crate::scratch::take(n * b);
    let mut mw = MatMut::from_column_major_slice_mut(&mut mw_buf, n, b);
    weigh_columns(mass, w.as_ref(), mw.rb_mut());
    let mut g = Mat::<f64>::zeros(b, b);
    gemm_tn(w.as_ref(), mw.rb(), g.as_mut());
    crate::scratch::put(mw_buf);
    // R upper triangular with R^T R = G (the upper triangle of G read).
    let mut r = Mat::<f64>::zeros(b, b);
    for c in 0..b {
        let mut d = g[(c, c)];
        for q in 0..c {
            d -= r[(q, c)] * r[(q, c)];
        }
        let floor = orig.map_or(0.0, |o| 1e-3 * o[c]);
        if !(d > 0.0) || !d.is_finite() || d.sqrt() <= floor || d.sqrt() <= 1e-150 {
            return None;
        }
        let rc = d.sqrt();
        r[(c, c)] = rc;
        for e in c + 1..b {
            let mut x = g[(c, e)];
            for q in 0..c {
                x -= r[(q, c)] * r[(q, e)];
            }
            r[(c, e)] = x / rc;
        }
    }
    // W <- W R^-1, row chunks in parallel: column c = (w_c - sum_{q<c} r_qc q_q) / r_cc.
    let chunks = row_chunks_mut(w.as_mut(), BLOCK_ROW_CHUNK);
    chunks.into_par_iter().for_each(|(_, mut chunk)| {
        nonrigid_mesh::simd::with_avx2(
            #[inline(always)]
            || {
                for c in 0..b {
                    let (done, mut cur) = chunk.rb_mut().split_at_col_mut(c);
                    let col = cur
                        .rb_mut()
                        .col_mut(0)
                        .try_as_col_major_mut()
                        .unwrap()
                        .as_slice_mut();
                    for q in 0..c {
                        let qv = done.rb().col(q).try_as_col_major().unwrap().as_slice();
                        axpy(col, r[(q, c)], qv);
                    }
                    let inv = 1.0 / r[(c, c)];
                    col.iter_mut().for_each(|x| *x *= inv);
                }
            },
        )
    });
    Some(r)
}

/// `mw = M w`, the columns in parallel.
fn weigh_columns(mass: &[f64], w: MatRef<'_, f64>, mw: MatMut<'_, f64>) {
    use rayon::prelude::*;
    columns_mut(mw)
        .into_par_iter()
        .enumerate()
        .for_each(|(c, dst)| {
            let src = w.col(c).try_as_col_major().unwrap().as_slice();
            nonrigid_mesh::simd::with_avx2(
                #[inline(always)]
                || {
                    for ((d, &x), &m) in dst.iter_mut().zip(src).zip(mass) {
                        *d = m * x;
                    }
                },
            )
        });
}

/// `a -= r * b`.
#[inline(always)]
fn axpy(a: &mut [f64], r: f64, b: &[f64]) {
    a.iter_mut().zip(b).for_each(|(a, b)| *a -= r * b);
}

/// `m` cut into consecutive row blocks of at most `rows` rows, each with its first row: the
/// units of the row-parallel block passes (fixed by the row count, never by the thread count).
pub(crate) fn row_chunks_mut<T>(m: MatMut<'_, T>, rows: usize) -> Vec<(usize, MatMut<'_, T>)> {
    let mut out = Vec::new();
    let mut rest = m;
    let mut start = 0;
    while rest.nrows() > 0 {
        let len = rows.min(rest.nrows());
        let (top, bottom) = rest.split_at_row_mut(len);
        out.push((start, top));
        start += len;
        rest = bottom;
    }
    out
}

/// The columns of the column-major `w` as slices.
pub(crate) fn column_slices(w: MatRef<'_, f64>) -> Vec<&[f64]> {
    (0..w.ncols())
        .map(|r| w.col(r).try_as_col_major().unwrap().as_slice())
        .collect()
}

/// The columns of the column-major `m` as mutable slices, for passes over them in parallel.
pub(crate) fn columns_mut(m: MatMut<'_, f64>) -> Vec<&mut [f64]> {
    let mut out = Vec::with_capacity(m.ncols());
    let mut rest = m;
    while rest.ncols() > 0 {
        let (a, r) = rest.split_at_col_mut(1);
        out.push(a.col_mut(0).try_as_col_major_mut().unwrap().as_slice_mut());
        rest = r;
    }
    out
}

/// `w_chunk -= p` with `p^T` stored column-major in `pt` (`b x len`, `pt[i * b + r]` is row `i`,
/// column `r`): the last step of the row-chunked `w -= v c` products.
#[inline(always)]
fn subtract_transposed<T: Copy + Into<f64>>(wc: MatMut<'_, f64>, pt: &[T]) {
    let b = wc.ncols();
    for (r, col) in columns_mut(wc).into_iter().enumerate() {
        for (i, x) in col.iter_mut().enumerate() {
            *x -= pt[i * b + r].into();
        }
    }
}

/// Matrices with fewer rows than this are ordered by approximate minimum degree alone: on the
/// articulated 3K-vertex meshes of the default benchmark it left 20-45% fewer factor entries
/// than nested dissection, and the search would be wasted.
const DISSECTION_MIN_ROWS: usize = 5000;

/// Nested dissection is abandoned when minimum degree's factor (relaxed supernodes included)
/// has fewer than this many entries per row per `log2 n`: this ordering reaches about 4.2 on
/// surfaces of two-dimensional extent (irregular tori of 10K and 50K vertices, where minimum
/// degree has 4.6-4.8), while on articulated meshes minimum degree has 2.3-3.3 and wins.
const DISSECTION_ENTRIES_PER_LOG_ROW: f64 = 4.0;

/// The symbolic Cholesky analysis of the pattern `k` under whichever fill-reducing ordering
/// leaves fewer factor entries: faer's approximate minimum degree or, from
/// [`DISSECTION_MIN_ROWS`] rows, the nested dissection of [`crate::ordering`]. Minimum degree
/// wins on meshes made of thin parts (limbs are tubes, whose best order is banded), nested
/// dissection on large surfaces of two-dimensional extent (a sixth fewer entries on 10K- and
/// 50K-vertex tori); the comparison costs one more symbolic analysis, a few percent of a
/// factorisation.
fn fill_reducing_symbolic(
    k: faer::sparse::SymbolicSparseColMatRef<'_, usize>,
    supernodal: SupernodalThreshold,
) -> Result<SymbolicCholesky<usize>, String> {
    use faer::sparse::linalg::cholesky::SymmetricOrdering;
    let params = CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: supernodal,
        ..Default::default()
    };
    let analyse = |ordering: SymmetricOrdering<'_, usize>| {
        factorize_symbolic_cholesky(k, Side::Lower, ordering, params).map_err(|e| format!("{e:?}"))
    };
    let n = k.nrows();
    if n < DISSECTION_MIN_ROWS {
        return analyse(SymmetricOrdering::Amd);
    }
    // The two analyses are independent: one per thread. Minimum degree's is usually done
    // first, and when it already leaves fewer entries than nested dissection reaches on
    // surfaces, the dissection is abandoned.
    let abandon = std::sync::atomic::AtomicBool::new(false);
    let started = std::time::Instant::now();
    let (minimum_degree, dissection) = rayon::join(
        || {
            let analysed = analyse(SymmetricOrdering::Amd);
            if let Ok(s) = &analysed {
                if (s.len_val() as f64)
                    < DISSECTION_ENTRIES_PER_LOG_ROW * n as f64 * (n as f64).log2()
                {
                    abandon.store(true, std::sync::atomic::Ordering::Relaxed);
                }
            }
            (analysed, started.elapsed().as_secs_f64())
        },
        || {
            let order = crate::ordering::nested_dissection(n, k.col_ptr(), k.row_idx(), &abandon)?;
            let ordered = started.elapsed().as_secs_f64();
            let mut inverse = vec![0usize; n];
            for (p, &v) in order.iter().enumerate() {
                inverse[v] = p;
            }
            let perm = faer::perm::PermRef::new_checked(&order, &inverse, n);
            let analysed = analyse(SymmetricOrdering::Custom(perm));
            Some((analysed, ordered, started.elapsed().as_secs_f64()))
        },
    );
    let (minimum_degree, t_amd) = minimum_degree;
    let minimum_degree = minimum_degree?;
    let trace = std::env::var_os("NONRIGID_EIGEN_TRACE").is_some();
    let Some((dissection, t_order, t_nd)) = dissection else {
        if trace {
            eprintln!(
                "eigen: factor entries (with relaxed supernodes) {} by minimum degree (by \
                 {t_amd:.4} s), nested dissection abandoned",
                minimum_degree.len_val()
            );
        }
        return Ok(minimum_degree);
    };
    let dissection = dissection?;
    if trace {
        eprintln!(
            "eigen: factor entries (with relaxed supernodes) {} by nested dissection (ordered in \
             {t_order:.4} s, analysed by {t_nd:.4} s), {} by minimum degree (by {t_amd:.4} s)",
            dissection.len_val(),
            minimum_degree.len_val()
        );
    }
    Ok(if dissection.len_val() < minimum_degree.len_val() {
        dissection
    } else {
        minimum_degree
    })
}

/// The symbolic and numeric sparse Cholesky (LLT; supernodal or simplicial by `supernodal`,
/// faer's threshold, whose default lets faer choose) of the symmetric positive definite `k`,
/// shared by the eigensolver's interleaved solves (forced supernodal) and the heat geodesics;
/// errors are faer's, as text. The ordering is [`fill_reducing_symbolic`]'s.
pub(crate) fn llt_factor(
    k: faer::sparse::SparseColMatRef<'_, usize, f64>,
    par: Par,
    supernodal: SupernodalThreshold,
) -> Result<(SymbolicCholesky<usize>, Vec<f64>), String> {
    let symbolic = fill_reducing_symbolic(k.symbolic(), supernodal)?;
    let mut values = vec![0.0f64; symbolic.len_val()];
    let mut buf =
        MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
            .map_err(|e| format!("{e:?}"))?;
    symbolic
        .factorize_numeric_llt::<f64>(
            &mut values,
            k,
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut buf),
            Default::default(),
        )
        .map_err(|e| format!("{e:?}"))?;
    Ok((symbolic, values))
}

/// Further attempts of a sparse solve that ended with no converged pair or a non-finite residual.
const SPARSE_RETRIES: usize = 2;

/// Rows per chunk of the tall-skinny products (a chunk of `V` stays in the last-level cache
/// for moderate basis sizes, and chunks are the unit of parallel work).
const ROW_CHUNK: usize = 1024;

/// Row groups of [`gemm_tn`]: a fixed number, so that the order of its sums depends on the row
/// count only, never on the number of threads or on work stealing.
const TN_GROUPS: usize = 4;

/// `c = v^T w` for tall `v` (n x j) and `w` (n x b): [`TN_GROUPS`] groups of row chunks in
/// parallel, each summed in chunk order, then the groups added in order.
/// Hand-rolled around faer's sequential kernel because faer's own parallel split of this
/// inner-dimension-n shape was several times slower on two cores.
fn gemm_tn(v: MatRef<'_, f64>, w: MatRef<'_, f64>, mut c: MatMut<'_, f64>) {
    use rayon::prelude::*;
    let n = v.nrows();
    let (j, b) = (v.ncols(), w.ncols());
    let chunks: Vec<usize> = (0..n).step_by(ROW_CHUNK).collect();
    let per_group = chunks.len().div_ceil(TN_GROUPS).max(1);
    // Computed as `c^T = w^T v` (b x j): then the packed left operand is the small `w^T`
    // chunk, not the large `v^T`, and `v` is streamed once from memory.
    let partials: Vec<Mat<f64>> = chunks
        .par_chunks(per_group)
        .map(|group| {
            let mut acc = Mat::<f64>::zeros(b, j);
            for &start in group {
                let len = ROW_CHUNK.min(n - start);
                matmul(
                    acc.as_mut(),
                    Accum::Add,
                    w.subrows(start, len).transpose(),
                    v.subrows(start, len),
                    1.0,
                    Par::Seq,
                );
            }
            acc
        })
        .collect();
    let mut sum = Mat::<f64>::zeros(b, j);
    for p in &partials {
        sum += p;
    }
    c.copy_from(sum.transpose());
}

/// `w -= v c` by row chunks in parallel, with `vt = v^T` stored densely (`j x n`).
///
/// Reading `V` column-major here made faer pack each `V` chunk on every call (about 12 GFLOP/s
/// against 30 for `gemm_tn` on this shape); with the transposed copy the product is computed as
/// `w_chunk^T -= c^T V_chunk^T`, whose large operand needs no packing (about 27 GFLOP/s).
fn gemm_nn_sub(vt: MatRef<'_, f64>, c: MatRef<'_, f64>, w: MatMut<'_, f64>) {
    // The block temporaries come from the thread's pool (`crate::scratch`).
    gemm_nn_sub_in(vt, c, w, crate::scratch::take, crate::scratch::put);
}

/// `w -= v c` like [`gemm_nn_sub`], with `v^T` and `c` rounded to `f32` and the product
/// accumulated in `f32`: for coefficients of the size of round-off, whose product needs only a
/// few correct digits, at twice the vector width and half the memory traffic.
fn gemm_nn_sub_f32(vt: MatRef<'_, f32>, c: MatRef<'_, f64>, w: MatMut<'_, f64>) {
    let c32 = Mat::<f32>::from_fn(c.nrows(), c.ncols(), |i, k| c[(i, k)] as f32);
    gemm_nn_sub_in(
        vt,
        c32.as_ref(),
        w,
        crate::scratch::take_f32,
        crate::scratch::put_f32,
    );
}

/// The row-chunked `w -= v c` of [`gemm_nn_sub`] and [`gemm_nn_sub_f32`] in the scalar `T` of
/// `vt` and `c`: each chunk's `p^T = c^T V_chunk^T` goes into a buffer from `take` (returned
/// to `put`), then `w_chunk -= p` in one pass (the same bits as accumulating into a transposed
/// copy of `w_chunk`, without the two copies).
fn gemm_nn_sub_in<T>(
    vt: MatRef<'_, T>,
    c: MatRef<'_, T>,
    w: MatMut<'_, f64>,
    take: impl Fn(usize) -> Vec<T> + Sync,
    put: impl Fn(Vec<T>) + Sync,
) where
    T: faer::traits::RealField + Copy + Into<f64>,
{
    use rayon::prelude::*;
    let b = w.ncols();
    row_chunks_mut(w, NN_ROW_CHUNK)
        .into_par_iter()
        .for_each(|(start, wc)| {
            let len = wc.nrows();
            let mut buf = take(b * len);
            let pt = MatMut::from_column_major_slice_mut(&mut buf, b, len);
            matmul(
                pt,
                Accum::Replace,
                c.transpose(),
                vt.subcols(start, len),
                T::one_impl(),
                Par::Seq,
            );
            nonrigid_mesh::simd::with_avx2(
                #[inline(always)]
                || subtract_transposed(wc, &buf),
            );
            put(buf);
        });
}

/// The largest coefficient, relative to its column's norm, that the round-off pass removes in
/// `f32` ([`gemm_nn_sub_f32`]).
const F32_PASS_LIMIT: f64 = 1e-6;

/// Rows per chunk of [`gemm_nn_sub`] (512 measured best of 512 / 1024 / 2048).
const NN_ROW_CHUNK: usize = 512;

/// The basis workspace: `V` with room for `cap` columns of length `n`, stored vertex-major (as
/// `V^T`, `cap x n` column-major: one vertex's coefficients side by side), which the row-chunked
/// products read contiguously ([`gemm_nn_sub`]) and faer reads as a strided `V` elsewhere. One
/// copy instead of `V` plus its transpose: the same speed and `n x cap` doubles less (a quarter
/// of the peak memory at 50K vertices, k = 300). The buffer comes from [`crate::scratch`] and
/// goes back there on drop: a column is always written by [`Basis::set_cols`] before it is read,
/// so it is not cleared.
struct Basis<'a> {
    vt_buf: Vec<f64>,
    /// The same values rounded to `f32`, for the round-off pass ([`gemm_nn_sub_f32`]).
    vt32: Vec<f32>,
    n: usize,
    cap: usize,
    mass: &'a [f64],
}

impl Drop for Basis<'_> {
    fn drop(&mut self) {
        crate::scratch::put(std::mem::take(&mut self.vt_buf));
        crate::scratch::put_f32(std::mem::take(&mut self.vt32));
    }
}

impl<'a> Basis<'a> {
    /// Room for `cap` columns of length `mass.len()`.
    fn new(mass: &'a [f64], cap: usize) -> Self {
        let n = mass.len();
        Basis {
            vt_buf: crate::scratch::take(n * cap),
            vt32: crate::scratch::take_f32(n * cap),
            n,
            cap,
            mass,
        }
    }

    /// `V` (n x cap), a view of the vertex-major storage.
    fn v(&self) -> MatRef<'_, f64> {
        self.vt().transpose()
    }

    /// `V^T` (cap x n).
    fn vt(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.vt_buf, self.cap, self.n)
    }

    /// Column `q` of `V`, copied out of the vertex-major storage.
    fn col(&self, q: usize) -> Vec<f64> {
        self.v().col(q).iter().copied().collect()
    }

    /// Writes `src` into columns `start..start + src.ncols()` of `V` (and rows of `vt`).
    fn set_cols(&mut self, start: usize, src: MatRef<'_, f64>) {
        let (n, cap, b) = (self.n, self.cap, src.ncols());
        assert!(start + b <= cap && src.nrows() == n);
        let cols = column_slices(src);
        // A vertex's `b` values are contiguous in the vertex-major buffer. Each task copies
        // its rows column by column: the reads are sequential and the strided writes land in
        // lines its chunk keeps in cache (measured against row-by-row and faer's transposed
        // copy in `docs/benchmarks.md`).
        use rayon::prelude::*;
        self.vt_buf
            .par_chunks_mut(cap * BLOCK_ROW_CHUNK)
            .zip(self.vt32.par_chunks_mut(cap * BLOCK_ROW_CHUNK))
            .enumerate()
            .for_each(|(t, (dst, d32))| {
                let i0 = t * BLOCK_ROW_CHUNK;
                nonrigid_mesh::simd::with_avx2(
                    #[inline(always)]
                    || {
                        let rows = dst.len() / cap;
                        for (c, col) in cols.iter().enumerate() {
                            for (i, &x) in col[i0..i0 + rows].iter().enumerate() {
                                dst[i * cap + start + c] = x;
                                d32[i * cap + start + c] = x as f32;
                            }
                        }
                    },
                )
            });
    }

    /// `V^T` rounded to `f32` (cap x n).
    fn vt32(&self) -> MatRef<'_, f32> {
        MatRef::from_column_major_slice(&self.vt32, self.cap, self.n)
    }

    /// Projects `w` (n x b) against `V[:, 0..j]`; returns the summed coefficients (j x b).
    ///
    /// In exact arithmetic `w = A v` is orthogonal to everything but the window `V[:, lo..j]`
    /// (the previous and current blocks, or the whole kept basis right after a restart), so the
    /// window is projected first: that removes the large components while reading only a few
    /// columns. One full pass over `V[:, 0..j]` then removes the round-off ones, and a second
    /// full pass is done only when the first removed more than `1 - 1/sqrt 2` of a column's norm
    /// (the DGKS test of ARPACK), i.e. when `w` still leaned on old vectors. This reads `V` about
    /// twice per block instead of four times for two unconditional passes.
    fn project_block(&self, lo: usize, j: usize, w: MatMut<'_, f64>) -> Mat<f64> {
        // Its loops run after faer's AVX-512 kernels (see `nonrigid_mesh::simd`).
        nonrigid_mesh::simd::with_avx2(
            #[inline(always)]
            || self.project_block_impl(lo, j, w),
        )
    }

    #[inline(always)]
    fn project_block_impl(&self, lo: usize, j: usize, w: MatMut<'_, f64>) -> Mat<f64> {
        let b = w.ncols();
        let n = w.nrows();
        let mut w = w;
        let mut coef = Mat::<f64>::zeros(j, b);
        if j == 0 {
            return coef;
        }
        let mut mw_buf = crate::scratch::take(n * b);
        let mut mw = MatMut::from_column_major_slice_mut(&mut mw_buf, n, b);
        let mut c = Mat::<f64>::zeros(j, b);
        let mass = self.mass;
        let mut pass =
            |lo: usize, w: &mut MatMut<'_, f64>, coef: &mut Mat<f64>, norms: Option<&[f64]>| {
                let vw = self.v().subcols(lo, j - lo);
                let vtw = self.vt().subrows(lo, j - lo);
                let mut cw = c.as_mut().subrows_mut(0, j - lo);
                weigh_columns(mass, w.as_ref(), mw.rb_mut());
                gemm_tn(vw, mw.as_ref(), cw.rb_mut());
                // Round-off coefficients (at most F32_PASS_LIMIT of their column's norm) are removed
                // with the f32 copy: the product's relative error, about 1e-7, then leaves at most
                // 1e-13 of the column.
                let small = norms.is_some_and(|nr| {
                    (0..b).all(|col| {
                        let lim = F32_PASS_LIMIT * nr[col];
                        cw.as_ref().col(col).iter().all(|x| x.abs() <= lim)
                    })
                });
                if small {
                    gemm_nn_sub_f32(self.vt32().subrows(lo, j - lo), cw.as_ref(), w.rb_mut());
                } else {
                    gemm_nn_sub(vtw, cw.as_ref(), w.rb_mut());
                }
                let mut dst = coef.as_mut().subrows_mut(lo, j - lo);
                dst += cw.as_ref();
            };
        if lo > 0 {
            pass(lo, &mut w, &mut coef, None);
        }
        let before = m_norms(mass, w.as_ref());
        pass(0, &mut w, &mut coef, Some(&before));
        let after = m_norms(mass, w.as_ref());
        if lo == 0
            || before
                .iter()
                .zip(&after)
                .any(|(&bf, &af)| !(af > std::f64::consts::FRAC_1_SQRT_2 * bf))
        {
            SECOND_PASS_COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            // `after` is the norms of `w` as it now stands.
            pass(0, &mut w, &mut coef, Some(&after));
        }
        crate::scratch::put(mw_buf);
        coef
    }

    /// Orthonormalises the block `w` (already projected against `V[:, 0..j]`, with coefficients
    /// `coef`) in place; returns the triangular factor `R` (b x b). Columns that lose more than
    /// three digits get one more projection; vanished columns become random vectors.
    fn orthonormalize_block(
        &self,
        j: usize,
        w: &mut Mat<f64>,
        coef: &mut Mat<f64>,
        orig: &[f64],
        rng: &mut ChaCha8Rng,
    ) -> Mat<f64> {
        // Vector loops right after faer's AVX-512 kernels (see `nonrigid_mesh::simd`).
        nonrigid_mesh::simd::with_avx2(
            #[inline(always)]
            || self.orthonormalize_block_impl(j, w, coef, orig, rng),
        )
    }

    #[inline(always)]
    fn orthonormalize_block_impl(
        &self,
        j: usize,
        w: &mut Mat<f64>,
        coef: &mut Mat<f64>,
        orig: &[f64],
        rng: &mut ChaCha8Rng,
    ) -> Mat<f64> {
        let Some(r1) = cholqr_pass(self.mass, w, Some(orig)) else {
            return self.gram_schmidt(j, w, coef, orig, rng);
        };
        let r2 = match cholqr_pass(self.mass, w, None) {
            Some(r2) => r2,
            None => {
                let ones = vec![1.0; w.ncols()];
                self.gram_schmidt(j, w, coef, &ones, rng)
            }
        };
        &r2 * &r1
    }

    /// Modified Gram-Schmidt in the `M` inner product, each column twice, with the DGKS
    /// correction and random replacement of vanished columns: the in-block step for blocks that
    /// Cholesky QR cannot take ([`cholqr_pass`]).
    #[inline(always)]
    fn gram_schmidt(
        &self,
        j: usize,
        w: &mut Mat<f64>,
        coef: &mut Mat<f64>,
        orig: &[f64],
        rng: &mut ChaCha8Rng,
    ) -> Mat<f64> {
        let b = w.ncols();
        let m = self.mass;
        let mut r = Mat::<f64>::zeros(b, b);
        for c in 0..b {
            let (done, mut rest) = w.as_mut().split_at_col_mut(c);
            let done = done.rb();
            let wc = rest
                .rb_mut()
                .col_mut(0)
                .try_as_col_major_mut()
                .unwrap()
                .as_slice_mut();
            for _ in 0..2 {
                for q in 0..c {
                    let qv = done.col(q).try_as_col_major().unwrap().as_slice();
                    let rr = mdot(m, qv, wc);
                    axpy(wc, rr, qv);
                    r[(q, c)] += rr;
                }
            }
            let mut nrm = mdot(m, wc, wc).sqrt();
            let reference = orig[c];
            if nrm < 1e-3 * reference && nrm > 1e-13 * reference {
                // DGKS: heavy cancellation, so once more against everything, vector by vector.
                DGKS_COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                for q in 0..j {
                    let qv = self.col(q);
                    let rr = mdot(m, &qv, wc);
                    axpy(wc, rr, &qv);
                    coef[(q, c)] += rr;
                }
                for q in 0..c {
                    let qv = done.col(q).try_as_col_major().unwrap().as_slice();
                    let rr = mdot(m, qv, wc);
                    axpy(wc, rr, qv);
                    r[(q, c)] += rr;
                }
                nrm = mdot(m, wc, wc).sqrt();
            }
            if !(nrm > 1e-12 * reference) || !nrm.is_finite() {
                // The Krylov space is exhausted in this direction: continue with a random vector
                // orthogonal to everything so far (its coupling coefficient is zero).
                for x in wc.iter_mut() {
                    *x = rng.random::<f64>() - 0.5;
                }
                for _ in 0..2 {
                    for q in 0..j {
                        let qv = self.col(q);
                        let rr = mdot(m, &qv, wc);
                        axpy(wc, rr, &qv);
                    }
                    for q in 0..c {
                        let qv = done.col(q).try_as_col_major().unwrap().as_slice();
                        let rr = mdot(m, qv, wc);
                        axpy(wc, rr, qv);
                    }
                }
                let s = 1.0 / mdot(m, wc, wc).sqrt();
                wc.iter_mut().for_each(|x| *x *= s);
                r[(c, c)] = 0.0;
            } else {
                let s = 1.0 / nrm;
                wc.iter_mut().for_each(|x| *x *= s);
                r[(c, c)] = nrm;
            }
        }
        r
    }
}

/// The interleaved Cholesky factor of `K = L - sigma M` (the diagonal of `L` is always stored:
/// every vertex has a triangle).
pub(crate) fn shifted_factor(
    lb: &LaplaceBeltrami,
    sigma: f64,
) -> Result<InterleavedLlt, SpectralError> {
    let n = lb.n();
    let mass = &lb.mass[..];
    let mut kmat = lb.stiffness.clone();
    {
        let cp = kmat.symbolic().col_ptr().to_vec();
        let ri = kmat.symbolic().row_idx().to_vec();
        let vals = kmat.val_mut();
        for j in 0..n {
            for p in cp[j]..cp[j + 1] {
                if ri[p] == j {
                    vals[p] -= sigma * mass[j];
                }
            }
        }
    }
    let t_factor = std::time::Instant::now();
    let llt = InterleavedLlt::new(kmat.as_ref(), mass)
        .map_err(|reason| SpectralError::Factorization { sigma, reason })?;
    if std::env::var_os("NONRIGID_EIGEN_TRACE").is_some() {
        eprintln!(
            "eigen: factor {:.3} s, {} entries, {} of {} columns in swept pairs",
            t_factor.elapsed().as_secs_f64(),
            llt.nnz(),
            2 * llt.pairs(),
            lb.n()
        );
    }
    Ok(llt)
}

/// Block shift-invert Lanczos with thick (Krylov-Schur) restart.
fn lanczos(
    lb: &LaplaceBeltrami,
    k: usize,
    sigma: f64,
    b: usize,
    m_max: usize,
    opts: &EigenOptions,
) -> Result<EigenPairs, SpectralError> {
    let n = lb.n();
    let mass = &lb.mass[..];
    let llt = shifted_factor(lb, sigma)?;
    let l1 = norm1(lb);
    let tr = transform(opts, k, sigma, lb.total_area());
    // Diagnostic timings on stderr for the benchmark (off unless the variable is set).
    let trace = std::env::var_os("NONRIGID_EIGEN_TRACE").is_some();
    let t_start = std::time::Instant::now();
    let (mut t_solve, mut t_orth, mut t_gs) = (0.0f64, 0.0f64, 0.0f64);

    // Room for EXTENSION_BLOCKS more blocks past `m_max` (never more than the dense-solver
    // test in `smallest_eigenpairs` allows).
    let m_ext = (m_max + EXTENSION_BLOCKS * b)
        .min(n.saturating_sub(2 * b))
        .max(m_max);
    let cap = m_ext + b;
    let mut m_limit = m_max;
    let mut basis = Basis::new(mass, cap);
    let mut h = Mat::<f64>::zeros(cap, cap);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);

    // Start block: uniform random, M-orthonormalised.
    let mut w = Mat::<f64>::from_fn(n, b, |_, _| rng.random::<f64>() - 0.5);
    {
        let mut coef = Mat::<f64>::zeros(0, b);
        let orig = m_norms(mass, w.as_ref());
        basis.orthonormalize_block(0, &mut w, &mut coef, &orig, &mut rng);
        basis.set_cols(0, w.as_ref());
    }
    // Whether `w` holds the active block `V[:, known..known + b]`.
    let mut w_is_active = true;
    let mut known = 0usize;
    // Columns `0..kept` are the Ritz vectors of the last restart (none at the start).
    let mut kept = 0usize;
    let mut restarts = 0usize;
    // Leading columns locked at the last restart (see `restart`).
    let mut locked = 0usize;
    let (mut best_conv, mut stalls) = (0usize, 0usize);
    // Rayleigh-Ritz checkpoints between restarts: every `check_every` new columns once the basis
    // holds k + b. Not in the first basis of the default filter, which is sized to converge where
    // it is full: its checkpoint at k + b found about a third of the pairs on every mesh measured
    // (tori, articulated models, 10K-50K vertices, k = 100 and 300) and cost 1.5-2% of the solve.
    let check_every = (k / 2).max(b);
    let sized_filter = matches!(tr, Transform::Chebyshev { .. }) && opts.max_basis == 0;
    let mut next_check = if sized_filter { m_max } else { k + b };
    // Columns generated so far, and (columns, pairs converged by estimate) at the last two
    // Rayleigh-Ritz steps: a checkpoint is skipped unless the recent convergence rate says all
    // `k` may be there, since one costs a dense eigensolve of the basis size (on a 3,000-vertex
    // mesh at k = 300 the early ones found 61, 117 and 180 pairs and cost a fifth of the time).
    let mut generated = 0usize;
    let mut history: Vec<(usize, usize)> = Vec::new();
    let promising = |history: &[(usize, usize)], generated: usize| -> bool {
        let Some(&(g1, c1)) = history.last() else {
            return true;
        };
        let rate = match history.len() {
            1 => c1 as f64 / g1.max(1) as f64,
            len => {
                let (g0, c0) = history[len - 2];
                (c1 as f64 - c0 as f64).max(0.0) / (g1 - g0).max(1) as f64
            }
        };
        // A block of margin: a skipped success only costs the columns up to the restart, whose
        // Rayleigh-Ritz step then replaces the checkpoint's.
        c1 as f64 + rate * (generated - g1) as f64 >= (k + b) as f64
    };

    loop {
        // Expand the active block V[:, known..known+b].
        while known + b <= m_limit {
            // w = (K^-1 M)^power v for the active block (already in `w` when it is the block
            // just orthonormalised).
            if !w_is_active {
                w.copy_from(basis.v().subcols(known, b));
            }
            let t0 = std::time::Instant::now();
            match tr {
                Transform::Power(p) => llt.apply(w.as_mut(), p),
                Transform::Chebyshev { degree, centre } => {
                    llt.apply_chebyshev(w.as_mut(), degree, centre)
                }
            }
            t_solve += t0.elapsed().as_secs_f64();
            let t0 = std::time::Instant::now();
            let orig = m_norms(mass, w.as_ref());
            // The three-term window: the previous and the active block, or everything kept
            // when the active block is the residual block of a restart (arrowhead coupling).
            let lo = if known == kept { 0 } else { known - b };
            let mut coef = basis.project_block(lo, known + b, w.as_mut());
            let t_gs0 = std::time::Instant::now();
            let r = basis.orthonormalize_block(known + b, &mut w, &mut coef, &orig, &mut rng);
            t_gs += t_gs0.elapsed().as_secs_f64();
            h.as_mut()
                .submatrix_mut(0, known, known + b, b)
                .copy_from(&coef);
            h.as_mut()
                .submatrix_mut(known + b, known, b, b)
                .copy_from(&r);
            basis.set_cols(known + b, w.as_ref());
            w_is_active = true;
            known += b;
            generated += b;
            t_orth += t0.elapsed().as_secs_f64();
            if known >= next_check && known + b <= m_limit && promising(&history, generated) {
                next_check = known + check_every;
                let t0 = std::time::Instant::now();
                let (r, conv) =
                    try_finish(lb, &basis, &h, known, b, k, sigma, l1, opts, tr, locked)?;
                history.push((generated, conv));
                if trace {
                    eprintln!(
                        "eigen: check at {known} took {:.3} s (total {:.3}, solve {t_solve:.3}, orth {t_orth:.3}), {conv} of {k} by estimate, done {}",
                        t0.elapsed().as_secs_f64(),
                        t_start.elapsed().as_secs_f64(),
                        r.is_some()
                    );
                }
                if let Some(done) = r {
                    return Ok(finish(done, lb, sigma, restarts));
                }
            }
        }
        // Basis full: Rayleigh-Ritz, check, thick restart.
        if trace {
            eprintln!(
                "eigen: restart {restarts} at {:.3} s (solve {t_solve:.3}, orth {t_orth:.3} of which in-block {t_gs:.3}, dgks {}, second passes {})",
                t_start.elapsed().as_secs_f64(),
                DGKS_COUNT.load(std::sync::atomic::Ordering::Relaxed),
                SECOND_PASS_COUNT.load(std::sync::atomic::Ordering::Relaxed)
            );
        }
        let keep = (k + (known - k) / 2).min(known - b).max(k);
        let may_extend = m_limit + b <= m_ext;
        let (r, conv, now_locked) = restart(
            lb, &mut basis, &mut h, known, b, k, keep, sigma, l1, opts, tr, may_extend, locked,
        )?;
        if trace {
            eprintln!("eigen: restart {restarts}: {conv} of {k} converged by estimate");
        }
        history.push((generated, conv));
        match r {
            Outcome::Done(done) => return Ok(finish(done, lb, sigma, restarts)),
            Outcome::Extend => {
                m_limit += b;
                w_is_active = false;
            }
            Outcome::Restarted => {
                m_limit = m_max;
                restarts += 1;
                // With a polynomial of the operator, two restarts that converge nothing new mean
                // a precision floor, not slow convergence: give up early (the caller falls back
                // to power 1).
                if conv > best_conv {
                    best_conv = conv;
                    stalls = 0;
                } else {
                    stalls += 1;
                }
                // With plain shift-invert, twenty such restarts: a floor of the true residuals
                // (e.g. small eigenvalues far above a distant shift), which more restarts do
                // not lift; the caller then solves the stalled low pairs on their own slice.
                let polynomial = operator_power(opts) > 1 || opts.chebyshev.is_some();
                let stalled = stalls >= if polynomial { 2 } else { 20 };
                if restarts > opts.max_restarts || stalled {
                    return best_unconverged(
                        lb, &basis, &h, known, b, k, sigma, l1, opts, tr, restarts, locked,
                    );
                }
                known = keep;
                kept = keep;
                w_is_active = false;
                locked = now_locked;
                next_check = known + check_every;
            }
        }
    }
}

/// The best pairs of the basis when the iteration gives up: Rayleigh-Ritz on `V[:, 0..known]`,
/// the first `k` Ritz pairs with their true residuals, packaged like a converged result (the
/// caller sees the shortfall through [`EigenPairs::num_converged`] and adds the warning). An
/// error only when the Ritz values themselves are unusable (a non-positive `theta`).
#[allow(clippy::too_many_arguments)]
fn best_unconverged(
    lb: &LaplaceBeltrami,
    basis: &Basis<'_>,
    h: &Mat<f64>,
    known: usize,
    b: usize,
    k: usize,
    sigma: f64,
    l1: f64,
    opts: &EigenOptions,
    tr: Transform,
    restarts: usize,
    locked: usize,
) -> Result<EigenPairs, SpectralError> {
    let (theta, y, _, _) = ritz(basis, h, known, b, k, sigma, lb, l1, None, locked);
    let usable = theta.len() >= k && theta[..k].iter().all(|&t| tr.amplified(t) && t.is_finite());
    if !usable {
        return Err(SpectralError::NotConverged {
            converged: 0,
            wanted: k,
            tol: opts.tol,
            restarts,
            max_residual: f64::INFINITY,
        });
    }
    let x = ritz_vectors(basis, &y, known, k, locked);
    let values = ritz_lambdas(&theta, k, sigma, tr);
    let residuals = true_residuals(lb, col_major(&x, basis.n), &values, l1);
    Ok(finish(
        Done {
            values,
            x,
            residuals,
        },
        lb,
        sigma,
        restarts,
    ))
}

/// Blocks the basis may grow past `m_max` when a restart finds only a few pairs just short of
/// the tolerance: a few more Lanczos blocks then finish them at a fraction of a restart's cost
/// (a restart recomputes about twice as many Ritz vectors and rebuilds a fifth of the basis).
const EXTENSION_BLOCKS: usize = 1;

/// "Just short": the basis grows only when every missing pair's residual is within this factor
/// of the tolerance.
const EXTENSION_RESIDUAL_FACTOR: f64 = 100.0;

/// What [`restart`] did.
enum Outcome {
    /// All `k` pairs converged.
    Done(Done),
    /// Nearly converged: the basis is left as it is, to grow by one more block.
    Extend,
    /// The basis was thick-restarted.
    Restarted,
}

/// Converged result before packaging: eigenvalues, vectors (n x k), residuals.
struct Done {
    values: Vec<f64>,
    /// The vectors, column-major (`n x k`).
    x: Vec<f64>,
    residuals: Vec<f64>,
}

/// Eigenvalues (ascending) and eigenvectors of the symmetric `sym`, `None` when faer's dense
/// eigensolver fails twice.
///
/// faer's dense eigensolver can fail to converge on a projected matrix whose Ritz values
/// agree to many digits (a thick-restarted basis full of converged, nearly equal values):
/// then it is retried on `(H - c I) / s`, centred and scaled to unit spread, whose
/// eigenvectors are the same, and the values are mapped back.
fn projected_eigen(sym: &Mat<f64>) -> Option<(Vec<f64>, Mat<f64>)> {
    let m = sym.nrows();
    let (evd, rescaled) = match sym.as_ref().self_adjoint_eigen(Side::Lower) {
        Ok(e) => (e, None),
        Err(_) => {
            let (shift, scale) = {
                let d: Vec<f64> = (0..m).map(|i| sym[(i, i)]).collect();
                let c = d.iter().sum::<f64>() / m.max(1) as f64;
                let spread = (0..m)
                    .flat_map(|j| (0..m).map(move |i| (i, j)))
                    .map(|(i, j)| (sym[(i, j)] - if i == j { c } else { 0.0 }).abs())
                    .fold(0.0f64, f64::max);
                (c, if spread > 0.0 { spread } else { 1.0 })
            };
            let centred = Mat::<f64>::from_fn(m, m, |i, j| {
                (sym[(i, j)] - if i == j { shift } else { 0.0 }) / scale
            });
            match centred.as_ref().self_adjoint_eigen(Side::Lower) {
                Ok(e) => (e, Some((shift, scale))),
                Err(_) => return None,
            }
        }
    };
    let s = evd.S();
    let values = (0..m)
        .map(|i| match rescaled {
            Some((shift, scale)) => s[i] * scale + shift,
            None => s[i],
        })
        .collect();
    Some((values, evd.U().to_owned()))
}

/// Rayleigh-Ritz on `V[:, 0..known]`: returns (theta descending, Y (known x known, columns in the
/// same order), estimates for the first k, true residuals of the first k when `with_true` gives
/// the operator power).
///
/// The first `locked` columns of `V` are converged Ritz vectors whose couplings to the rest of
/// the basis were dropped at the last restart (hard locking, see [`restart`]): they are their
/// own Ritz vectors with the values on the diagonal of `H`, and only the active block
/// `H[locked.., locked..]` is decomposed.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn ritz(
    basis: &Basis<'_>,
    h: &Mat<f64>,
    known: usize,
    b: usize,
    k: usize,
    sigma: f64,
    lb: &LaplaceBeltrami,
    l1: f64,
    with_true: Option<Transform>,
    locked: usize,
) -> (Vec<f64>, Mat<f64>, Vec<f64>, Option<Vec<f64>>) {
    let locked = locked.min(known);
    let active = known - locked;
    let hk = h.as_ref().submatrix(locked, locked, active, active);
    let sym = Mat::<f64>::from_fn(active, active, |i, j| 0.5 * (hk[(i, j)] + hk[(j, i)]));
    let Some((values, u)) = projected_eigen(&sym) else {
        return (vec![], Mat::zeros(known, 0), vec![f64::INFINITY; k], None);
    };
    // Descending theta.
    let (theta, y) = if locked == 0 {
        let theta: Vec<f64> = values.iter().rev().copied().collect();
        let y = Mat::<f64>::from_fn(known, known, |i, j| u[(i, known - 1 - j)]);
        (theta, y)
    } else {
        // Locked values and active Ritz values merged, descending (a locked one first on a tie).
        let mut order: Vec<(f64, usize)> = (0..locked)
            .map(|i| (h[(i, i)], i))
            .chain((0..active).rev().map(|j| (values[j], locked + j)))
            .collect();
        order.sort_by(|a, b| {
            b.0.total_cmp(&a.0)
                .then((a.1 >= locked).cmp(&(b.1 >= locked)))
        });
        let mut y = Mat::<f64>::zeros(known, known);
        for (col, &(_, src)) in order.iter().enumerate() {
            if src < locked {
                y[(src, col)] = 1.0;
            } else {
                for r in 0..active {
                    y[(locked + r, col)] = u[(r, src - locked)];
                }
            }
        }
        (order.iter().map(|&(t, _)| t).collect(), y)
    };
    let bmat = h.as_ref().submatrix(known, 0, b, known);
    let mut by = Mat::<f64>::zeros(b, k);
    matmul(
        by.as_mut(),
        Accum::Replace,
        bmat,
        y.as_ref().subcols(0, k),
        1.0,
        Par::Seq,
    );
    let est: Vec<f64> = (0..k)
        .map(|c| {
            let nrm = (0..b).map(|i| by[(i, c)].powi(2)).sum::<f64>().sqrt();
            nrm / theta[c].abs()
        })
        .collect();
    let res = with_true.map(|tr| {
        let x = ritz_vectors(basis, &y, known, k, locked);
        let lam = ritz_lambdas(&theta, k, sigma, tr);
        true_residuals(lb, col_major(&x, basis.n), &lam, l1)
    });
    (theta, y, est, res)
}

/// The first `p` Ritz vectors `V Y[:, 0..p]` (with `locked` leading columns, see [`ritz`]).
fn ritz_vectors(
    basis: &Basis<'_>,
    y: &Mat<f64>,
    known: usize,
    p: usize,
    locked: usize,
) -> Vec<f64> {
    let mut x = vec![0.0; basis.n * p];
    ritz_vectors_into(
        basis,
        y,
        known,
        0,
        MatMut::from_column_major_slice_mut(&mut x, basis.n, p),
        locked,
    );
    x
}

/// A column-major `n x k` buffer as a matrix.
fn col_major(x: &[f64], n: usize) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(x, n, x.len() / n.max(1))
}

/// Ritz vectors `first..first + dst.ncols()` into `dst`. A locked column's Ritz vector is its
/// basis vector, copied; the others combine only the active columns `locked..known`.
fn ritz_vectors_into(
    basis: &Basis<'_>,
    y: &Mat<f64>,
    known: usize,
    first: usize,
    mut dst: MatMut<'_, f64>,
    locked: usize,
) {
    use rayon::prelude::*;
    let p = dst.ncols();
    let locked = locked.min(known);
    // By row chunks, one product each, in parallel: every chunk of the vertex-major basis is
    // read once (faer's own parallel split of this product read it several times and scaled
    // to 1.25x on two threads), and the result does not depend on the thread count.
    let v = basis.v().subcols(locked, known - locked);
    let yk = y.as_ref().subrows(locked, known - locked).subcols(first, p);
    let chunks = row_chunks_mut(dst.rb_mut(), RITZ_ROW_CHUNK);
    chunks.into_par_iter().for_each(|(start, chunk)| {
        let len = chunk.nrows();
        matmul(
            chunk,
            Accum::Replace,
            v.subrows(start, len),
            yk,
            1.0,
            Par::Seq,
        );
    });
    for c in 0..p {
        if let Some(i) = (0..locked).find(|&i| y[(i, first + c)] != 0.0) {
            dst.rb_mut().col_mut(c).copy_from(basis.v().col(i));
        }
    }
}

/// Rows per task of the Ritz-vector product ([`ritz_vectors_into`]).
const RITZ_ROW_CHUNK: usize = 512;

/// A checkpoint between restarts: when the estimates say so, compute true residuals.
#[allow(clippy::too_many_arguments)]
fn try_finish(
    lb: &LaplaceBeltrami,
    basis: &Basis<'_>,
    h: &Mat<f64>,
    known: usize,
    b: usize,
    k: usize,
    sigma: f64,
    l1: f64,
    opts: &EigenOptions,
    tr: Transform,
    locked: usize,
) -> Result<(Option<Done>, usize), SpectralError> {
    let (theta, y, est, _) = ritz(basis, h, known, b, k, sigma, lb, l1, None, locked);
    let conv = est.iter().filter(|&&e| e <= opts.tol).count();
    if theta.len() < k || theta[..k].iter().any(|&t| !(t > 0.0)) {
        return Ok((None, conv));
    }
    if conv < k {
        return Ok((None, conv));
    }
    if !theta[..k].iter().all(|&t| tr.amplified(t)) {
        return Ok((None, conv));
    }
    let x = ritz_vectors(basis, &y, known, k, locked);
    let lam = ritz_lambdas(&theta, k, sigma, tr);
    let res = true_residuals(lb, col_major(&x, basis.n), &lam, l1);
    if res.iter().all(|&r| r <= opts.tol) {
        return Ok((
            Some(Done {
                values: lam,
                x,
                residuals: res,
            }),
            conv,
        ));
    }
    Ok((None, conv))
}

/// Rayleigh-Ritz on the full basis, convergence check, and the thick restart keeping `keep`
/// Ritz vectors plus the residual block; or, with `may_extend`, no restart when at most a
/// block of pairs misses the tolerance and by less than 100x.
#[allow(clippy::too_many_arguments)]
fn restart(
    lb: &LaplaceBeltrami,
    basis: &mut Basis<'_>,
    h: &mut Mat<f64>,
    known: usize,
    b: usize,
    k: usize,
    keep: usize,
    sigma: f64,
    l1: f64,
    opts: &EigenOptions,
    tr: Transform,
    may_extend: bool,
    locked: usize,
) -> Result<(Outcome, usize, usize), SpectralError> {
    let t0 = std::time::Instant::now();
    let (theta, y, est, _) = ritz(basis, h, known, b, k, sigma, lb, l1, None, locked);
    let t_rr = t0.elapsed().as_secs_f64();
    let conv = est.iter().filter(|&&e| e <= opts.tol).count();
    if theta.len() < known {
        return Err(SpectralError::DenseEigen(
            "Rayleigh-Ritz eigendecomposition failed".into(),
        ));
    }
    let amplified = theta[..k].iter().filter(|&&t| tr.amplified(t)).count();
    if amplified < k && matches!(tr, Transform::Chebyshev { .. }) {
        // Ritz values approach the largest ones from below, so with a full basis the k-th still
        // under 1 says fewer than k eigenvalues lie below the filter's cut: the caller solves
        // again without the filter.
        return Err(SpectralError::NotConverged {
            converged: amplified,
            wanted: k,
            tol: opts.tol,
            restarts: 0,
            max_residual: f64::INFINITY,
        });
    }
    // The wanted eigenvalues, when every wanted Ritz value is amplified (true residuals are
    // only checked then).
    let lam = (amplified == k).then(|| ritz_lambdas(&theta, k, sigma, tr));
    let n = basis.n;
    // The wanted k Ritz vectors first: when they have converged, the other `keep - k`
    // (about as many again) are never needed. When the basis may still grow, the last block of
    // wanted pairs, the slowest to converge, is computed and checked first: if it alone misses
    // the tolerance by less than 100x, the basis grows without the other `k - b` vectors.
    let t0 = std::time::Instant::now();
    let mut x_wanted = vec![0.0; n * k];
    let slowest = k.saturating_sub(b);
    let mut slowest_res = None;
    if let Some(lam) = lam.as_ref().filter(|_| may_extend && slowest > 0) {
        let tail =
            MatMut::from_column_major_slice_mut(&mut x_wanted[slowest * n..], n, k - slowest);
        ritz_vectors_into(basis, &y, known, slowest, tail, locked);
        let res = true_residuals(
            lb,
            col_major(&x_wanted[slowest * n..], n),
            &lam[slowest..],
            l1,
        );
        let missing = res.iter().any(|&r| !(r <= opts.tol));
        if missing
            && res
                .iter()
                .all(|&r| r <= EXTENSION_RESIDUAL_FACTOR * opts.tol)
        {
            if std::env::var_os("NONRIGID_EIGEN_TRACE").is_some() {
                eprintln!(
                    "eigen: restart: Rayleigh-Ritz {t_rr:.3} s, the slowest {} Ritz vectors and residuals {:.3} s; {} of them within tol, largest {:.2e}: extending",
                    k - slowest,
                    t0.elapsed().as_secs_f64(),
                    res.iter().filter(|&&r| r <= opts.tol).count(),
                    res.iter().cloned().fold(0.0, f64::max),
                );
            }
            return Ok((Outcome::Extend, conv, locked));
        }
        slowest_res = Some(res);
    }
    let computed = if slowest_res.is_some() { slowest } else { k };
    ritz_vectors_into(
        basis,
        &y,
        known,
        0,
        MatMut::from_column_major_slice_mut(&mut x_wanted[..computed * n], n, computed),
        locked,
    );
    let t_x = t0.elapsed().as_secs_f64();
    // The leading pairs (descending theta) within the tolerance, to be locked.
    let mut new_locked = 0;
    if let Some(lam) = lam {
        let t0 = std::time::Instant::now();
        let res = match slowest_res {
            Some(tail) => {
                let mut res = true_residuals(
                    lb,
                    col_major(&x_wanted[..slowest * n], n),
                    &lam[..slowest],
                    l1,
                );
                res.extend(tail);
                res
            }
            None => true_residuals(lb, col_major(&x_wanted, n), &lam, l1),
        };
        if std::env::var_os("NONRIGID_EIGEN_TRACE").is_some() {
            eprintln!(
                "eigen: restart: Rayleigh-Ritz {t_rr:.3} s, Ritz vectors {t_x:.3} s, residuals {:.3} s; {} of {k} within tol, largest {:.2e} (pair {})",
                t0.elapsed().as_secs_f64(),
                res.iter().filter(|&&r| r <= opts.tol).count(),
                res.iter().cloned().fold(0.0, f64::max),
                res.iter().enumerate().fold((0, 0.0), |a, (i, &r)| if r > a.1 { (i, r) } else { a }).0
            );
        }
        if res.iter().all(|&r| r <= opts.tol) {
            return Ok((
                Outcome::Done(Done {
                    values: lam,
                    x: x_wanted,
                    residuals: res,
                }),
                conv,
                locked,
            ));
        }
        let missing = res.iter().filter(|&&r| !(r <= opts.tol)).count();
        let just_short = res
            .iter()
            .all(|&r| r <= EXTENSION_RESIDUAL_FACTOR * opts.tol);
        if may_extend && missing <= b && just_short {
            return Ok((Outcome::Extend, conv, locked));
        }
        if opts.locking {
            new_locked = res.iter().take_while(|&&r| r <= opts.tol).count();
        }
    }
    let mut xk = Mat::<f64>::zeros(basis.n, keep);
    xk.as_mut()
        .subcols_mut(0, k)
        .copy_from(col_major(&x_wanted, basis.n));
    drop(x_wanted);
    ritz_vectors_into(
        basis,
        &y,
        known,
        k,
        xk.as_mut().subcols_mut(k, keep - k),
        locked,
    );
    // Coupling of the residual block to the kept Ritz vectors.
    let bmat = h.as_ref().submatrix(known, 0, b, known).to_owned();
    let mut by = Mat::<f64>::zeros(b, keep);
    matmul(
        by.as_mut(),
        Accum::Replace,
        bmat.as_ref(),
        y.as_ref().subcols(0, keep),
        1.0,
        Par::Seq,
    );
    // Hard locking: the converged leading Ritz vectors lose their (tolerance-sized) coupling to
    // the residual block, so later Rayleigh-Ritz steps decompose only the active rest of `H`.
    by.as_mut().subcols_mut(0, new_locked).fill(0.0);
    let resid = basis.v().subcols(known, b).to_owned();
    basis.set_cols(0, xk.as_ref());
    basis.set_cols(keep, resid.as_ref());
    h.fill(0.0);
    for i in 0..keep {
        h[(i, i)] = theta[i];
    }
    h.as_mut().submatrix_mut(keep, 0, b, keep).copy_from(&by);
    h.as_mut()
        .submatrix_mut(0, keep, keep, b)
        .copy_from(by.transpose());
    Ok((Outcome::Restarted, conv, new_locked))
}

fn finish(done: Done, lb: &LaplaceBeltrami, sigma: f64, restarts: usize) -> EigenPairs {
    let n = lb.n();
    let k = done.values.len();
    // Ascending lambda = descending theta already; sort defensively (stable).
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| done.values[a].total_cmp(&done.values[b]));
    let values: Vec<f64> = order.iter().map(|&i| done.values[i]).collect();
    let residuals: Vec<f64> = order.iter().map(|&i| done.residuals[i]).collect();
    let mut vectors = if order.iter().enumerate().all(|(a, &b)| a == b) {
        done.x
    } else {
        let mut v = Vec::with_capacity(n * k);
        for &i in &order {
            v.extend_from_slice(&done.x[i * n..(i + 1) * n]);
        }
        v
    };
    fix_signs(&mut vectors, n);
    let max_residual = residuals.iter().fold(0.0, |a: f64, &b| a.max(b));
    EigenPairs {
        values,
        vectors,
        n,
        mass: lb.mass.clone(),
        residuals,
        max_residual,
        sigma,
        restarts,
        method: "lanczos".into(),
        warnings: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cotangent operator of a 60 x 30 torus stretched unevenly along x (1,800 vertices,
    /// no repeated eigenvalues).
    fn wobbled_torus() -> LaplaceBeltrami {
        let mut mesh = nonrigid_mesh::primitives::torus(1.0, 0.4, 60, 30);
        for (i, p) in mesh.positions.iter_mut().enumerate() {
            p[0] *= 1.1 + 0.01 * ((i * 7919) % 13) as f64 / 13.0;
        }
        crate::laplacian::cotangent(&mesh).unwrap()
    }

    fn lanczos_pairs() -> EigenPairs {
        let mesh = nonrigid_mesh::primitives::icosphere(3);
        let lb = crate::laplacian::cotangent(&mesh).unwrap();
        let opts = EigenOptions {
            dense_below: 0,
            ..EigenOptions::with_k(20)
        };
        let p = smallest_eigenpairs(&lb, &opts).unwrap();
        assert_eq!(p.method, "lanczos");
        p
    }

    /// The default options (`power = 0`) solve on the filter of degree 4 at the default shift,
    /// to the pairs of plain shift-invert and of the squared operator within the tolerance;
    /// a shift near zero, where `T_4` would span more than `1e9`, gets a lower degree, and one
    /// where no degree fits gets no filter; an explicit power gets none, and its own cache key.
    #[test]
    fn default_options_choose_a_safe_filter_with_the_same_pairs() {
        let (k, area) = (300, 1.0);
        let sigma = default_shift(k, area);
        let auto = EigenOptions::with_k(k);
        assert_eq!(
            auto_filter(&auto, k, sigma, area),
            Some((AUTO_FILTER_DEGREE, AUTO_FILTER_CUT))
        );
        // x0 = 2 (lambda_cut - sigma) / -sigma - 1, T_d(x0) = cosh(d acosh x0).
        let span = |d: usize, sigma: f64| {
            let x0 = 2.0 * (AUTO_FILTER_CUT * weyl_lambda(k, area) - sigma) / -sigma - 1.0;
            (d as f64 * x0.acosh()).cosh()
        };
        assert!(span(4, sigma) <= AUTO_FILTER_SPAN && span(5, sigma) > AUTO_FILTER_SPAN);
        let near = sigma / 20.0;
        let (d, _) = auto_filter(&auto, k, near, area).unwrap();
        assert!(d < AUTO_FILTER_DEGREE && span(d, near) <= AUTO_FILTER_SPAN);
        assert!(span(d + 1, near) > AUTO_FILTER_SPAN);
        assert_eq!(auto_filter(&auto, k, -1e-6, area), None);
        let explicit = EigenOptions {
            power: 2,
            ..auto.clone()
        };
        assert_eq!(auto_filter(&explicit, k, sigma, area), None);
        assert_ne!(explicit.cache_key(), auto.cache_key());

        let lb = wobbled_torus();
        let k = 80;
        let filtered = smallest_eigenpairs(&lb, &EigenOptions::with_k(k)).unwrap();
        assert_eq!(filtered.num_converged(1e-8), k);
        assert!(filtered.warnings.is_empty(), "{:?}", filtered.warnings);
        for power in [1, 2] {
            let p = smallest_eigenpairs(
                &lb,
                &EigenOptions {
                    power,
                    ..EigenOptions::with_k(k)
                },
            )
            .unwrap();
            for (a, b) in filtered.values.iter().zip(&p.values) {
                assert!(
                    (a - b).abs() <= 1e-7 * b.abs().max(1e-3),
                    "power {power}: {a} vs {b}"
                );
            }
        }
    }

    /// Bases just short of convergence grow by a block (the slowest block of wanted pairs is
    /// checked first, alone): with `max_basis` from 100 to 124 columns for 60 pairs (block 8),
    /// the first full basis leaves a few pairs above the tolerance in some of them (`extending`
    /// in the `NONRIGID_EIGEN_TRACE` output), and every solve ends with the dense solver's pairs.
    #[test]
    fn a_basis_just_short_grows_and_still_gives_the_dense_pairs() {
        let lb = wobbled_torus();
        let k = 60;
        let dense = smallest_eigenpairs(
            &lb,
            &EigenOptions {
                dense_below: usize::MAX,
                ..EigenOptions::with_k(k)
            },
        )
        .unwrap();
        for max_basis in [100, 104, 108, 112, 116, 120, 124] {
            let p = smallest_eigenpairs(
                &lb,
                &EigenOptions {
                    max_basis,
                    ..EigenOptions::with_k(k)
                },
            )
            .unwrap();
            assert_eq!(p.num_converged(1e-8), k, "basis {max_basis}");
            for (a, b) in p.values.iter().zip(&dense.values) {
                assert!(
                    (a - b).abs() <= 1e-8 * b.abs().max(1.0),
                    "basis {max_basis}: {a} vs {b}"
                );
            }
        }
    }

    /// An explicit Chebyshev filter finds the pairs of plain shift-invert, within the tolerance,
    /// and a cut below `lambda_k` (half the wanted pairs damped) is caught and solved again
    /// without the filter, to the same pairs.
    #[test]
    fn chebyshev_filter_gives_the_same_pairs_and_a_low_cut_falls_back() {
        let lb = wobbled_torus();
        let reference = EigenOptions {
            power: 1,
            ..EigenOptions::with_k(60)
        };
        let base = smallest_eigenpairs(&lb, &reference).unwrap();
        for (cut, what) in [(1.2, "cut above lambda_k"), (0.5, "cut below lambda_k")] {
            let opts = EigenOptions {
                chebyshev: Some((3, cut)),
                ..EigenOptions::with_k(60)
            };
            let p = smallest_eigenpairs(&lb, &opts).unwrap();
            assert_eq!(p.num_converged(1e-8), 60, "{what}");
            for (a, b) in p.values.iter().zip(&base.values) {
                assert!(
                    (a - b).abs() <= 1e-7 * b.abs().max(1e-3),
                    "{what}: {a} vs {b}"
                );
            }
        }
        assert_ne!(
            EigenOptions {
                chebyshev: Some((3, 1.2)),
                ..EigenOptions::with_k(60)
            }
            .cache_key(),
            reference.cache_key()
        );
        // The inverse of the transformation on the amplified side.
        let tr = Transform::Chebyshev {
            degree: 3,
            centre: 0.01,
        };
        let (sigma, lambda) = (-2.0, 30.0);
        let x = 1.0 / (lambda - sigma) / 0.01 - 1.0;
        let t = 4.0 * x * x * x - 3.0 * x;
        assert!(x > 1.0 && (tr.lambda(t, sigma) - lambda).abs() < 1e-9);
    }

    #[test]
    fn default_shift_follows_weyl_and_picks_the_squared_operator() {
        // Weyl: lambda_k ~ 4 pi k / area; the shift is minus a twentieth of it.
        let s = default_shift(300, 2.0);
        assert!((s + 4.0 * std::f64::consts::PI * 300.0 / 2.0 / 20.0).abs() < 1e-12);
        assert!(
            (default_shift(300, 8.0) - s / 4.0).abs() < 1e-12,
            "scale invariance"
        );
        assert_eq!(resolve_power(0, s, 300, 2.0), 2);
        // scipy's customary -0.01 on unit area spans ~4e5: plain shift-invert.
        assert_eq!(resolve_power(0, -0.01, 300, 1.0), 1);
        assert_eq!(
            resolve_power(3, -0.01, 300, 1.0),
            3,
            "an explicit power is kept"
        );
        // lambda_of inverts theta = 1 / (lambda - sigma) through the power.
        for p in 1..=3 {
            let (lambda, sigma) = (123.5f64, -7.25f64);
            let t = (1.0 / (lambda - sigma)).powi(p as i32);
            assert!((lambda_of(t, sigma, p) - lambda).abs() < 1e-9);
        }
    }

    #[test]
    fn bincode_round_trip_stores_vectors_as_f32_and_values_exactly() {
        let p = lanczos_pairs();
        let bytes = bincode::serialize(&p).unwrap();
        // Vectors at 4 bytes each; the other fields are f64 (plus small headers).
        let others = 8 * (p.mass.len() + p.values.len() + p.residuals.len());
        assert!(bytes.len() <= 4 * p.vectors.len() + others + 1024);
        let q: EigenPairs = bincode::deserialize(&bytes).unwrap();
        assert_eq!(q.values, p.values);
        assert_eq!(q.mass, p.mass);
        assert_eq!(q.residuals, p.residuals);
        assert_eq!((q.n, q.sigma, q.restarts), (p.n, p.sigma, p.restarts));
        assert_eq!(q.vectors.len(), p.vectors.len());
        let mut changed = 0;
        for (&a, &b) in p.vectors.iter().zip(&q.vectors) {
            // Round to nearest f32: relative error at most 2^-24 (plus the subnormal spacing).
            assert!(
                (a - b).abs() <= a.abs() * 2f64.powi(-24) + 1e-45,
                "{a} vs {b}"
            );
            changed += usize::from(a != b);
        }
        assert!(changed > 0, "vectors were not rounded");
        // Rounding in memory gives exactly what a cache read returns.
        let mut r = p.clone();
        r.round_vectors_to_f32();
        assert_eq!(r, q);
    }

    #[test]
    fn cached_pairs_are_identical_cold_and_warm() {
        let dir = std::env::temp_dir().join(format!("nonrigid-eigen-cache-{}", std::process::id()));
        let cache = DiskCache::new(dir.clone());
        let mesh = nonrigid_mesh::primitives::icosphere(2);
        let opts = EigenOptions::with_k(8);
        let cold = eigenpairs_cached(&mesh, &opts, &cache).unwrap();
        let warm = eigenpairs_cached(&mesh, &opts, &cache).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(cold, warm);
        assert!(cold.vectors.iter().all(|&x| f64::from(x as f32) == x));
    }

    #[test]
    fn restarts_with_locked_pairs_reach_the_dense_spectrum() {
        // A basis of k + 2 blocks forces several thick restarts, each locking the converged
        // leading pairs; the result must still be the dense solver's, M-orthonormal, within tol.
        let mesh = nonrigid_mesh::primitives::icosphere(3);
        let lb = crate::laplacian::cotangent(&mesh).unwrap();
        let k = 24;
        let opts = EigenOptions {
            dense_below: 0,
            block_size: 4,
            max_basis: k + 8,
            ..EigenOptions::with_k(k)
        };
        let p = smallest_eigenpairs(&lb, &opts).unwrap();
        assert_eq!(p.method, "lanczos");
        assert!(p.restarts >= 2, "only {} restarts", p.restarts);
        assert_eq!(p.num_converged(1e-8), k, "{:?}", p.warnings);
        let d = dense(&lb, k).unwrap();
        for (a, b) in p.values.iter().zip(&d.values) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
        }
        let n = p.n;
        for a in 0..k {
            for b in 0..=a {
                let dot: f64 = (0..n)
                    .map(|v| p.mass[v] * p.vector(a)[v] * p.vector(b)[v])
                    .sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-9, "pairs {a}, {b}: {dot}");
            }
        }
    }

    #[test]
    fn locking_changes_nothing_in_a_solve_without_restarts_and_agrees_within_tol_with_them() {
        let lb = crate::laplacian::cotangent(&nonrigid_mesh::primitives::icosphere(3)).unwrap();
        let solve = |max_basis: usize, locking: bool| {
            let opts = EigenOptions {
                dense_below: 0,
                block_size: 4,
                max_basis,
                locking,
                ..EigenOptions::with_k(24)
            };
            smallest_eigenpairs(&lb, &opts).unwrap()
        };
        let (a, b) = (solve(200, true), solve(200, false));
        assert_eq!(a.restarts, 0);
        assert_eq!(a, b);
        let (a, b) = (solve(32, true), solve(32, false));
        assert!(a.restarts >= 2 && b.restarts >= 2);
        for (x, y) in a.values.iter().zip(&b.values) {
            assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{x} vs {y}");
        }
    }

    #[test]
    fn a_solve_from_outside_the_pool_gives_the_bytes_of_one_inside_it() {
        let lb = wobbled_torus();
        let opts = EigenOptions {
            dense_below: 0,
            ..EigenOptions::with_k(24)
        };
        // The test thread is not a pool thread, so this solve moves onto one.
        assert!(rayon::current_thread_index().is_none());
        let outside = smallest_eigenpairs(&lb, &opts).unwrap();
        let inside = rayon::join(
            || {
                assert!(rayon::current_thread_index().is_some());
                smallest_eigenpairs(&lb, &opts).unwrap()
            },
            || (),
        )
        .0;
        assert_eq!(outside.method, "lanczos");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&outside.values), bits(&inside.values));
        assert_eq!(bits(&outside.vectors), bits(&inside.vectors));
    }

    #[test]
    fn grouped_residuals_equal_single_column_residuals_bit_for_bit() {
        let lb = wobbled_torus();
        let n = lb.n();
        let l1 = norm1(&lb);
        // 19 columns: two full groups and a partial one; smooth-ish and rough columns, with
        // eigenvalue guesses of different sizes.
        let x = Mat::<f64>::from_fn(n, 19, |i, c| {
            ((i * (c + 3)) as f64 * 0.013).sin()
                + if c % 3 == 0 {
                    1e-3 * (i % 7) as f64
                } else {
                    0.0
                }
        });
        let lambda: Vec<f64> = (0..19).map(|c| 0.5 * c as f64).collect();
        let grouped = true_residuals(&lb, x.as_ref(), &lambda, l1);
        assert_eq!(grouped.len(), 19);
        for c in 0..19 {
            let single = column_residual(&lb, x.col(c), lambda[c], l1);
            assert_eq!(grouped[c].to_bits(), single.to_bits(), "column {c}");
            assert!(single > 0.0 && single.is_finite());
        }
        // An exact eigenpair is far inside the tolerance: the constant vector, lambda = 0 (its
        // residual is round-off in `L 1` over the null-vector floor of the denominator).
        let ones = Mat::<f64>::from_fn(n, 1, |_, _| 1.0);
        let r = true_residuals(&lb, ones.as_ref(), &[0.0], l1)[0];
        assert!(r < 1e-9, "{r}");
    }

    #[test]
    fn cache_key_names_the_f32_format() {
        assert!(EigenOptions::default().cache_key().starts_with("vecs-f32|"));
    }
}
