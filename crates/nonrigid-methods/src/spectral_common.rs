//! Eigenpair and signature settings shared by every spectral run (CompactBoFHKS, FVF, Lai et al.,
//! SG), so that all of them read each mesh's eigenpairs from one cache entry.
//!
//! Convention (`shared/methods/cards.md`, preamble): cotangent stiffness plus lumped mass,
//! `k = 300` pairs (capped at the vertex count by the solver), default solver options. The cache
//! key is the one [`nonrigid_spectral::eigen::eigenpairs_cached`] uses, so the `spectral` CLI
//! command and the runs share entries too. The operator of every solve is the context's
//! [`Context::operator`]; a choice other than `Auto` is part of every key below (through
//! [`EigenOptions::cache_key`]) and noted on the model ([`operator_note`]).
//!
//! [`shared_signatures`] caches the HKS (100 times), SI-HKS (6 frequencies on the HKS grid) and
//! WKS (100 energies) of a mesh as f32, the inputs of CompactBoFHKS, FVF and Lai et al., so a
//! family's second pass over the database reads them instead of reloading eigenpairs.

use crate::family::{check_wanted, Context, Family, MethodError, Model};
use nonrigid_mesh::TriMesh;
use nonrigid_spectral::signatures::{hks, sihks_from_hks, sihks_pairs, wks, HksParams, WksParams};
use nonrigid_spectral::{EigenOptions, EigenPairs, OperatorChoice};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// The number of eigenpairs every SHREC'15 spectral run uses (paper 5.2, 5.6, 5.8).
pub const SPECTRAL_K: usize = 300;

/// The eigensolver options shared by all spectral runs, with `k` pairs on `operator`.
pub fn spectral_options(k: usize, operator: OperatorChoice) -> EigenOptions {
    EigenOptions {
        operator,
        ..EigenOptions::with_k(k)
    }
}

/// The suffix of a cache key of a value derived from spectral results in `ctx`: empty for
/// [`OperatorChoice::Auto`] (the keys from before the choice existed), else `;operator=NAME`.
pub fn operator_key(ctx: &Context) -> String {
    match ctx.operator {
        OperatorChoice::Auto => String::new(),
        other => format!(";operator={other}"),
    }
}

/// The fit note of a spectral family in `ctx`: `None` for [`OperatorChoice::Auto`] (the
/// eigensolver's own warnings name any mesh that fell back to another operator), else a line
/// naming the operator every mesh was solved on.
pub fn operator_note(ctx: &Context) -> Option<String> {
    match ctx.operator {
        OperatorChoice::Auto => None,
        OperatorChoice::IntrinsicDelaunay => Some(format!(
            "operator: {} on every mesh, not the cotangent one (`--operator auto` for that)",
            nonrigid_spectral::OperatorKind::RobustIntrinsicDelaunay,
        )),
    }
}

/// The fitted model of a spectral family with nothing to fit: the runs `wanted`, with the
/// [`operator_note`] of `ctx`.
pub fn stateless_spectral_model<F: Family + ?Sized>(
    family: &F,
    wanted: &[&str],
    ctx: &Context,
) -> Result<Model, MethodError> {
    check_wanted(family, wanted)?;
    let mut model = Model::stateless(family, wanted, ctx);
    model.header.notes.extend(operator_note(ctx));
    Ok(model)
}

/// Eigenpairs of `mesh` (content hash `hash`) from the shared cache, computed once.
pub fn shared_eigenpairs(
    ctx: &Context,
    mesh: &TriMesh,
    hash: &str,
    k: usize,
) -> Result<EigenPairs, MethodError> {
    let opts = spectral_options(k, ctx.operator);
    // The key `eigenpairs_cached` and the spectral CLI command use for a clean mesh; under `Auto`
    // a mesh whose cotangent operator is unsafe gets the robust operator, stored under its own key.
    let key = nonrigid_spectral::eigen::primary_cache_key(hash, &opts);
    ctx.progress.cache_event(ctx.cache.contains("eigen", &key));
    let (pairs, _) = nonrigid_spectral::eigen::robust_eigenpairs_cached(mesh, &opts, ctx.cache)
        .map_err(failed)?;
    Ok(pairs)
}

fn failed(e: impl std::fmt::Display) -> MethodError {
    MethodError::Failed(e.to_string())
}

/// Per-vertex spectral signatures of one mesh, `n x dim` row-major, stored as f32.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpectralSignatures {
    /// Number of vertices.
    pub n: usize,
    /// HKS, 100 log-spaced times in `[4 ln10 / lambda_k, 4 ln10 / lambda_2]` (`n x 100`).
    pub hks: Vec<f32>,
    /// SI-HKS on the same time grid, 6 lowest frequencies including DC (`n x 6`), from at most
    /// `n / 4` pairs ([`nonrigid_spectral::signatures::sihks_pair_count`]).
    pub sihks: Vec<f32>,
    /// WKS, 100 energies of Aubry et al.'s `compute_WKS.m` (`n x 100`).
    pub wks: Vec<f32>,
    /// Total surface area (sum of lumped masses).
    pub area: f64,
    /// Number of eigenpairs actually used (below `k` on small meshes).
    pub pairs: usize,
    /// What the eigensolver had to say about this mesh (the robust operator chosen, pairs that
    /// missed the tolerance), for the run's notes.
    pub warnings: Vec<String>,
}

/// Number of HKS times and WKS energies.
pub const SIG_COUNT: usize = 100;
/// Number of SI-HKS frequencies.
pub const SIHKS_FREQS: usize = 6;
// `sihks_from_hks` needs fewer frequencies than HKS times.
const _: () = assert!(SIHKS_FREQS < SIG_COUNT);

impl SpectralSignatures {
    /// The signatures of these eigenpairs (HKS, SI-HKS and WKS with the SHREC'15 settings).
    pub fn from_pairs(pairs: &EigenPairs) -> Result<Self, nonrigid_spectral::SpectralError> {
        let h = hks(pairs, &HksParams::default())?;
        // SI-HKS on the same default grid of SIG_COUNT times: reuse the HKS instead of
        // recomputing it, unless the mesh is so coarse that SI-HKS keeps fewer pairs.
        let s = match sihks_pairs(pairs) {
            Cow::Borrowed(_) => sihks_from_hks(&h, SIG_COUNT, SIHKS_FREQS),
            Cow::Owned(cut) => {
                sihks_from_hks(&hks(&cut, &HksParams::default())?, SIG_COUNT, SIHKS_FREQS)
            }
        };
        let w = wks(pairs, &WksParams::default())?;
        let f = |v: Vec<f64>| v.into_iter().map(|x| x as f32).collect::<Vec<f32>>();
        Ok(SpectralSignatures {
            n: pairs.n,
            hks: f(h),
            sihks: f(s),
            wks: f(w),
            area: pairs.total_area(),
            pairs: pairs.k(),
            warnings: pairs.warnings.clone(),
        })
    }
}

/// The signatures of `mesh` from the shared cache (eigenpairs from [`shared_eigenpairs`]).
pub fn shared_signatures(
    ctx: &Context,
    mesh: &TriMesh,
    hash: &str,
    k: usize,
) -> Result<SpectralSignatures, MethodError> {
    let key = format!(
        "spectral-sigs-v3;mesh={hash};{};hks={SIG_COUNT};sihks={SIHKS_FREQS};wks={SIG_COUNT}",
        spectral_options(k, ctx.operator).cache_key()
    );
    ctx.cached("spectral-sigs", &key, || {
        let pairs = shared_eigenpairs(ctx, mesh, hash, k)?;
        SpectralSignatures::from_pairs(&pairs).map_err(failed)
    })
}
