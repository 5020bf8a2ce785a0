//! FVF-HKS, FVF-SIHKS, FVF-WKS (Limberger and Wilson; SHREC'15 paper, section 5.8): Fisher
//! vectors of per-vertex spectral signatures against a dictionary of per-layer GMMs.
//!
//! Recipe (paper 5.8 with `shared/methods/cards.md` card 8):
//! 1. Local descriptors from the shared `k = 300` eigenpairs ([`crate::spectral_common`]): HKS
//!    (100 log-spaced times in `[4 ln10 / lambda_300, 4 ln10 / lambda_2]`, Sun, Ovsjanikov and
//!    Guibas 2009), SI-HKS on the same grid, 6 lowest frequencies including DC (Bronstein and
//!    Kokkinos 2010), and WKS (100 energies, Aubry, Schlickewei and Cremers 2011, their public
//!    `compute_WKS.m`, the "original codes" the paper says were used).
//! 2. Each descriptor dimension is a "layer" [seed]; the dictionary is one 1-D GMM with K = 38
//!    components per layer (diagonal GMM of [`nonrigid_encode::gmm`], fitted by EM), fitted only
//!    on the vertices of the **first 29 models of the database by row order** [seed].
//! 3. Per shape and layer, the Fisher vector of eqs. 15-18 ([`nonrigid_encode::fisher::encode`],
//!    no power or L2 normalisation [seed]), `2K` values; layers concatenated (`2KD` in all:
//!    7600 for HKS/WKS, 456 for SI-HKS).
//! 4. Distance: L1 (eq. 19).
//!
//! Deviation: each layer's GMM is fitted on at most [`FvfParams::max_training_points`] vertices
//! drawn (seeded) evenly from the 29 dictionary models instead of all of their vertices (about
//! 290,000 on SHREC'15), to bound EM time; EM is capped at [`FvfParams::gmm_max_iter`] iterations.
//! Nothing here is hand-written beyond the glue: GMM, Fisher vector and distance come from
//! `nonrigid-encode`.

use crate::family::{Context, Family, MethodError, RunResult, ShapeSet};
use crate::spectral_common::{shared_signatures, SpectralSignatures, SPECTRAL_K};
use nonrigid_encode::fisher::{encode, FisherParams};
use nonrigid_encode::gmm::{Gmm, GmmParams};
use nonrigid_encode::{Distance, Features};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Arc;

/// The runs this family produces.
pub const RUNS: [&str; 3] = ["FVF-HKS", "FVF-SIHKS", "FVF-WKS"];

/// Which local descriptor a run encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signature {
    /// Heat kernel signature, 100-D.
    Hks,
    /// Scale-invariant HKS, 6-D.
    Sihks,
    /// Wave kernel signature, 100-D.
    Wks,
}

impl Signature {
    /// The signature of run `name`, if it is an FVF run.
    pub fn of_run(name: &str) -> Option<Signature> {
        match name {
            "FVF-HKS" => Some(Signature::Hks),
            "FVF-SIHKS" => Some(Signature::Sihks),
            "FVF-WKS" => Some(Signature::Wks),
            _ => None,
        }
    }

    /// The per-vertex values (`n x dim` row-major) and `dim` of this signature.
    pub fn values(self, s: &SpectralSignatures) -> (&[f32], usize) {
        let v = match self {
            Signature::Hks => &s.hks,
            Signature::Sihks => &s.sihks,
            Signature::Wks => &s.wks,
        };
        (v, v.len() / s.n.max(1))
    }

    fn tag(self) -> &'static str {
        match self {
            Signature::Hks => "hks",
            Signature::Sihks => "sihks",
            Signature::Wks => "wks",
        }
    }
}

/// Parameters of the FVF runs.
#[derive(Debug, Clone, PartialEq)]
pub struct FvfParams {
    /// Eigenpairs (300; capped on small meshes).
    pub k: usize,
    /// GMM components per layer (38).
    pub components: usize,
    /// The dictionary is fitted on the first this-many models of the database (29).
    pub dictionary_models: usize,
    /// At most this many dictionary vertices per layer fit.
    pub max_training_points: usize,
    /// EM iteration cap.
    pub gmm_max_iter: usize,
}

impl Default for FvfParams {
    fn default() -> Self {
        FvfParams {
            k: SPECTRAL_K,
            components: 38,
            dictionary_models: 29,
            max_training_points: 20_000,
            gmm_max_iter: 50,
        }
    }
}

/// The database rows whose vertices train the dictionary: the first `dictionary_models` rows.
pub fn dictionary_rows(num_shapes: usize, p: &FvfParams) -> Vec<usize> {
    (0..num_shapes.min(p.dictionary_models)).collect()
}

/// Per-layer GMMs fitted on `samples` (rows of `dim` values, already drawn from the dictionary
/// models); layers are fitted in parallel, each seeded from `seed` and its layer index.
pub fn fit_layers(
    samples: &[f32],
    dim: usize,
    p: &FvfParams,
    seed: u64,
) -> Result<Vec<Gmm>, MethodError> {
    let rows = samples.len() / dim.max(1);
    (0..dim)
        .into_par_iter()
        .map(|j| {
            let col: Vec<f32> = (0..rows).map(|r| samples[r * dim + j]).collect();
            let x = Features::new(col, 1).map_err(|e| fail(j, e))?;
            Gmm::fit(
                &x,
                &GmmParams {
                    k: p.components,
                    max_iter: p.gmm_max_iter,
                    seed: seed ^ (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    ..GmmParams::default()
                },
            )
            .map_err(|e| fail(j, e))
        })
        .collect()
}

fn fail(layer: usize, e: impl std::fmt::Display) -> MethodError {
    MethodError::Failed(format!("FVF layer {layer}: {e}"))
}

/// The FVF descriptor of one shape: for each layer `j`, the Fisher vector (eqs. 16-17) of its
/// `n` values under layer `j`'s GMM, `[u_j1..u_jK, v_j1..v_jK]`, concatenated over layers.
pub fn encode_layers(gmms: &[Gmm], values: &[f32], dim: usize) -> Result<Vec<f32>, MethodError> {
    if dim != gmms.len() {
        return Err(MethodError::Failed(format!(
            "FVF: {dim} layers but {} GMMs",
            gmms.len()
        )));
    }
    let n = values.len() / dim.max(1);
    let mut out = Vec::new();
    for (j, g) in gmms.iter().enumerate() {
        let col: Vec<f32> = (0..n).map(|r| values[r * dim + j]).collect();
        let x = Features::new(col, 1).map_err(|e| fail(j, e))?;
        out.extend(encode(g, &x, &FisherParams::default()).map_err(|e| fail(j, e))?);
    }
    Ok(out)
}

/// The FVF family: the three runs share the eigenpairs and the signature record of each mesh.
#[derive(Debug, Clone, Default)]
pub struct Fvf {
    /// Parameters.
    pub params: FvfParams,
}

/// The family.
pub fn family() -> Option<Box<dyn Family>> {
    Some(Box::new(Fvf::default()))
}

impl Family for Fvf {
    fn id(&self) -> &'static str {
        "fvf"
    }

    fn runs(&self) -> &'static [&'static str] {
        &RUNS
    }

    fn params(&self) -> String {
        let p = &self.params;
        format!(
            "k = {} eigenpairs; HKS 100 times, SI-HKS 6 frequencies, WKS 100 energies; one 1-D GMM \
             of {} components per layer on the first {} models (at most {} vertices, {} EM \
             iterations); Fisher vectors eqs. 16-18 unnormalised; L1",
            p.k, p.components, p.dictionary_models, p.max_training_points, p.gmm_max_iter
        )
    }

    fn compute(
        &self,
        shapes: &ShapeSet,
        wanted: &[&str],
        ctx: &Context,
    ) -> Result<Vec<RunResult>, MethodError> {
        let p = &self.params;
        let sigs: Vec<Signature> = wanted
            .iter()
            .map(|w| {
                Signature::of_run(w)
                    .ok_or_else(|| MethodError::Failed(format!("family fvf does not make run {w}")))
            })
            .collect::<Result<_, _>>()?;
        let dict = dictionary_rows(shapes.len(), p);
        if dict.is_empty() {
            return Err(MethodError::Failed("FVF: empty database".into()));
        }
        let quota = p.max_training_points.div_ceil(dict.len()).max(1);
        // Pass 1: signatures of every mesh (cached); dictionary rows return a seeded vertex sample.
        let picks = ctx.per_shape("FVF signatures", shapes, |i, mesh, hash| {
            let s = shared_signatures(ctx, i, mesh, hash, p.k)?;
            if i >= dict.len() {
                return Ok(None);
            }
            let mut idx: Vec<usize> = (0..s.n).collect();
            idx.shuffle(&mut ChaCha8Rng::seed_from_u64(ctx.seed ^ (i as u64 + 1)));
            idx.truncate(quota);
            idx.sort_unstable();
            let take = |sig: Signature| {
                let (v, d) = sig.values(&s);
                idx.iter()
                    .flat_map(|&r| v[r * d..(r + 1) * d].iter().copied())
                    .collect::<Vec<f32>>()
            };
            Ok(Some(
                sigs.iter()
                    .map(|&g| (take(g), g.values(&s).1))
                    .collect::<Vec<_>>(),
            ))
        })?;
        let dict_hashes: Vec<&str> = dict.iter().map(|&i| shapes.hashes[i].as_str()).collect();
        let mut models = Vec::new();
        let mut trained = Vec::new();
        for (w, &sig) in sigs.iter().enumerate() {
            let mut samples = Vec::new();
            let mut dim = 0;
            for pk in picks.iter().take(dict.len()).flatten() {
                samples.extend_from_slice(&pk[w].0);
                dim = pk[w].1;
            }
            let key = format!(
                "fvf-gmm-v1;sig={};dict={};K={};max={};iter={};k={};seed={}",
                sig.tag(),
                dict_hashes.join(","),
                p.components,
                p.max_training_points,
                p.gmm_max_iter,
                p.k,
                ctx.seed
            );
            let gmms: Vec<Gmm> = ctx.one_step(&format!("FVF {} dictionary", sig.tag()), || {
                ctx.cached("fvf-gmm", &key, || fit_layers(&samples, dim, p, ctx.seed))
            })?;
            models.push(gmms);
            trained.push(samples.len() / dim.max(1));
        }
        drop(picks);
        // Pass 2: Fisher vectors, reading each mesh's signatures back from the cache.
        let fvs = ctx.per_shape("FVF Fisher vectors", shapes, |i, mesh, hash| {
            let s = shared_signatures(ctx, i, mesh, hash, p.k)?;
            sigs.iter()
                .zip(&models)
                .map(|(&g, gm)| {
                    let (v, d) = g.values(&s);
                    encode_layers(gm, v, d).map_err(|e| MethodError::BadMesh {
                        index: i,
                        reason: e.to_string(),
                    })
                })
                .collect::<Result<Vec<_>, _>>()
        })?;
        let mut out = Vec::new();
        for (w, name) in wanted.iter().enumerate() {
            out.push(RunResult {
                name: name.to_string(),
                descriptors: fvs.iter().map(|f| f[w].clone()).collect(),
                dissimilarity: Arc::new(|a: &[f32], b: &[f32]| Distance::L1.eval(a, b)),
                notes: vec![format!(
                    "dictionary: rows 0..{} of the database, {} sampled vertices per layer",
                    dict.len(),
                    trained[w]
                )],
            });
        }
        Ok(out)
    }
}
