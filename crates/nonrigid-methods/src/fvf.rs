//! FVF-HKS, FVF-SIHKS, FVF-WKS (Limberger and Wilson; SHREC'15 paper, section 5.8): Fisher
//! vectors of per-vertex spectral signatures against a dictionary of per-layer GMMs.
//!
//! Recipe (paper 5.8 with `shared/methods/cards.md` card 8):
//! 1. Local descriptors from the shared `k = 300` eigenpairs ([`crate::spectral_common`]): HKS
//!    (100 log-spaced times in `[4 ln10 / lambda_300, 4 ln10 / lambda_2]`, Sun, Ovsjanikov and
//!    Guibas 2009), SI-HKS on the same grid, 6 lowest frequencies including DC (Bronstein and
//!    Kokkinos 2010), and WKS (100 energies, Aubry, Schlickewei and Cremers 2011, their public
//!    `compute_WKS.m`, the "original codes" the paper says were used).
//! 2. Each descriptor dimension is a "layer" \[seed\]; the dictionary is one 1-D GMM with K = 38
//!    components per layer (diagonal GMM of [`nonrigid_encode::gmm`], fitted by EM), fitted only
//!    on the vertices of the **first 29 models of the database by row order** \[seed\].
//! 3. Per shape and layer, the Fisher vector of eqs. 15-18 ([`nonrigid_encode::fisher::encode`],
//!    no power or L2 normalisation \[seed\]), `2K` values; layers concatenated (`2KD` in all:
//!    7600 for HKS/WKS, 456 for SI-HKS).
//! 4. Distance: L1 (eq. 19).
//!
//! HKS scale \[guess\]: the HKS is multiplied by the mesh's surface area `A` ([`layer_values`]).
//! With the per-mesh time grid above, `A h(x, t)` is exactly the HKS of the mesh scaled to unit
//! area (scaling areas by `c` divides the eigenvalues by `c`, multiplies the times by `c` and
//! divides `phi^2` by `c`), the reading `crate::lai` takes too. The raw HKS scales as `1 / A` and
//! at the largest times is nearly the constant `1 / A` over a mesh, so without this step those
//! layers encode only the model's size and dominate the L1 distance when sizes vary within a
//! class (as on our synthetic benchmarks; the measurement is in `docs/methods.md`). SI-HKS (a log
//! and a difference remove the factor) and WKS (area-normalised in `compute_WKS.m`) need no such
//! step.
//!
//! Per-layer standardisation (no change in exact arithmetic): before its GMM is fitted, each layer
//! is mapped by `x -> (x - m) / s` with the mean `m` and standard deviation `s` of its dictionary
//! sample, and every shape's values of that layer go through the same map ([`Layer`]). EM from a
//! k-means start is equivariant under an affine map and the posteriors and normalised deviations
//! `(x - mu) / sigma` of eqs. 15-17 are invariant, so the Fisher vector is unchanged; what changes
//! is only what is not scale-free: the GMM's absolute variance floor `1e-12` (which binds for a
//! layer whose spread is below about `3e-5`, close to the area-scaled HKS layers at the largest
//! times) and the f32 rounding of values with a large offset. A constant layer is only shifted.
//!
//! Deviation: each layer's GMM is fitted on at most [`FvfParams::max_training_points`] vertices
//! drawn (seeded) evenly from the 29 dictionary models instead of all of their vertices (about
//! 290,000 on SHREC'15), to bound EM time; EM is capped at [`FvfParams::gmm_max_iter`] iterations.
//! Nothing here is hand-written beyond the glue: GMM, Fisher vector and distance come from
//! `nonrigid-encode`.

use crate::family::{
    check_wanted, decode_state, ordered_runs, Context, Description, Dissimilarity, Family,
    MethodError, Model, ModelState, ShapeSet,
};
use crate::spectral_common::{shared_signatures, SpectralSignatures, SPECTRAL_K};
use nonrigid_encode::fisher::Fisher1d;
use nonrigid_encode::gmm::{Gmm, GmmParams};
use nonrigid_encode::{Distance, Features};
use nonrigid_mesh::TriMesh;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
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

    /// The per-vertex values (`n x dim` row-major) and `dim` of this signature, as stored.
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

/// The per-vertex values FVF encodes (`n x dim` row-major) and `dim`: the stored signature, with
/// the HKS multiplied by the surface area (the HKS of the unit-area mesh; see the module doc).
pub fn layer_values(
    sig: Signature,
    s: &SpectralSignatures,
) -> Result<(Cow<'_, [f32]>, usize), MethodError> {
    let (v, d) = sig.values(s);
    if sig != Signature::Hks {
        return Ok((Cow::Borrowed(v), d));
    }
    if !(s.area.is_finite() && s.area > 0.0) {
        return Err(MethodError::Failed(format!(
            "FVF-HKS: surface area {} is not positive",
            s.area
        )));
    }
    let a = s.area;
    Ok((
        Cow::Owned(v.iter().map(|&x| (x as f64 * a) as f32).collect()),
        d,
    ))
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

/// One layer of the dictionary: the affine map `x -> (x - shift) / scale` that standardises the
/// layer over the dictionary sample, and the GMM fitted on the mapped sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    /// Mean of the layer's dictionary sample.
    pub shift: f64,
    /// Standard deviation of the layer's dictionary sample (1 for a constant layer).
    pub scale: f64,
    /// The 1-D GMM of the standardised layer.
    pub gmm: Gmm,
}

fn standardised(values: &[f32], dim: usize, j: usize, shift: f64, scale: f64) -> Vec<f32> {
    let n = values.len() / dim.max(1);
    (0..n)
        .map(|r| ((values[r * dim + j] as f64 - shift) / scale) as f32)
        .collect()
}

/// Per-layer dictionary fitted on `samples` (rows of `dim` values, already drawn from the
/// dictionary models): each layer standardised, then its 1-D GMM fitted; layers run in parallel,
/// each seeded from `seed` and its layer index.
pub fn fit_layers(
    samples: &[f32],
    dim: usize,
    p: &FvfParams,
    seed: u64,
) -> Result<Vec<Layer>, MethodError> {
    let rows = samples.len() / dim.max(1);
    if rows == 0 {
        return Err(MethodError::Failed("FVF: empty dictionary sample".into()));
    }
    (0..dim)
        .into_par_iter()
        .map(|j| {
            let col = || (0..rows).map(|r| samples[r * dim + j] as f64);
            let shift = col().sum::<f64>() / rows as f64;
            let sd = (col().map(|x| (x - shift) * (x - shift)).sum::<f64>() / rows as f64).sqrt();
            // A constant layer is only shifted (its GMM then takes the absolute variance floor).
            let scale = if sd > 0.0 && sd.is_finite() { sd } else { 1.0 };
            let x = Features::new(standardised(samples, dim, j, shift, scale), 1)
                .map_err(|e| fail(j, e))?;
            let gmm = Gmm::fit(
                &x,
                &GmmParams {
                    k: p.components,
                    max_iter: p.gmm_max_iter,
                    seed: seed ^ (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    ..GmmParams::default()
                },
            )
            .map_err(|e| fail(j, e))?;
            Ok(Layer { shift, scale, gmm })
        })
        .collect()
}

fn fail(layer: usize, e: impl std::fmt::Display) -> MethodError {
    MethodError::Failed(format!("FVF layer {layer}: {e}"))
}

/// The FVF descriptor of one shape: for each layer `j`, the Fisher vector (eqs. 16-17) of its
/// `n` standardised values under layer `j`'s GMM, `[u_j1..u_jK, v_j1..v_jK]`, concatenated over
/// layers.
pub fn encode_layers(
    layers: &[Layer],
    values: &[f32],
    dim: usize,
) -> Result<Vec<f32>, MethodError> {
    let prepared = prepare_layers(layers)?;
    encode_prepared(layers, &prepared, values, dim)
}

/// Each layer's GMM prepared once for [`encode_prepared`] (all shapes share it).
pub fn prepare_layers(layers: &[Layer]) -> Result<Vec<Fisher1d>, MethodError> {
    layers
        .iter()
        .enumerate()
        .map(|(j, l)| Fisher1d::new(&l.gmm).map_err(|e| fail(j, e)))
        .collect()
}

/// [`encode_layers`] with the layers prepared by [`prepare_layers`]: one sequential pass per layer
/// (shapes run in parallel above this), reusing one column buffer.
pub fn encode_prepared(
    layers: &[Layer],
    prepared: &[Fisher1d],
    values: &[f32],
    dim: usize,
) -> Result<Vec<f32>, MethodError> {
    if dim != layers.len() || prepared.len() != layers.len() {
        return Err(MethodError::Failed(format!(
            "FVF: {dim} layers but {} GMMs",
            layers.len()
        )));
    }
    let n = values.len() / dim.max(1);
    let mut col = vec![0.0f32; n];
    let mut out = Vec::with_capacity(prepared.iter().map(|p| 2 * p.k()).sum());
    for (j, (l, p)) in layers.iter().zip(prepared).enumerate() {
        for (c, row) in col.iter_mut().zip(values.chunks_exact(dim)) {
            *c = ((row[j] as f64 - l.shift) / l.scale) as f32;
        }
        let at = out.len();
        out.resize(at + 2 * p.k(), 0.0);
        p.encode_into(&col, &mut out[at..])
            .map_err(|e| fail(j, e))?;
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

    /// The intrinsic Delaunay operator: summed over clean, remeshed, decimated and 250-vertex
    /// meshes it raised FVF-SIHKS's FT by 0.10 and FVF-WKS's by 0.04, FVF-HKS's within 0.01
    /// (`docs/benchmarks.md`).
    fn default_operator(&self) -> crate::family::OperatorChoice {
        crate::family::OperatorChoice::IntrinsicDelaunay
    }

    fn params(&self) -> String {
        let p = &self.params;
        format!(
            "k = {} eigenpairs; HKS 100 times (times the surface area), SI-HKS 6 frequencies, WKS \
             100 energies; each layer standardised, one 1-D GMM of {} components per layer on the \
             first {} models (at most {} vertices, {} EM iterations); Fisher vectors eqs. 16-18 \
             unnormalised; L1",
            p.k, p.components, p.dictionary_models, p.max_training_points, p.gmm_max_iter
        )
    }

    fn fit(&self, shapes: &ShapeSet, wanted: &[&str], ctx: &Context) -> Result<Model, MethodError> {
        check_wanted(self, wanted)?;
        let p = &self.params;
        let sigs: Vec<Signature> = ordered_runs(self, wanted)
            .iter()
            .filter_map(|w| Signature::of_run(w))
            .collect();
        let dict = dictionary_rows(shapes.len(), p);
        if dict.is_empty() {
            return Err(MethodError::Failed("FVF: empty database".into()));
        }
        let quota = p.max_training_points.div_ceil(dict.len()).max(1);
        // Signatures of every mesh (cached, read again by describe); dictionary rows return a
        // seeded vertex sample.
        let picks = ctx.per_shape("FVF signatures", shapes, |i, mesh, hash| {
            let s = shared_signatures(ctx, mesh, hash, p.k).map_err(|e| e.at(i))?;
            if i >= dict.len() {
                return Ok(None);
            }
            let mut idx: Vec<usize> = (0..s.n).collect();
            idx.shuffle(&mut ChaCha8Rng::seed_from_u64(ctx.seed ^ (i as u64 + 1)));
            idx.truncate(quota);
            idx.sort_unstable();
            let take = |sig: Signature| {
                let (v, d) = layer_values(sig, &s).map_err(|e| e.at(i))?;
                let rows = idx
                    .iter()
                    .flat_map(|&r| v[r * d..(r + 1) * d].iter().copied())
                    .collect::<Vec<f32>>();
                Ok((rows, d))
            };
            sigs.iter()
                .map(|&g| take(g))
                .collect::<Result<Vec<_>, MethodError>>()
                .map(Some)
        })?;
        let dict_hashes: Vec<String> = dict.iter().map(|&i| shapes.hashes[i].clone()).collect();
        let mut layers = Vec::new();
        let mut trained = Vec::new();
        for (w, &sig) in sigs.iter().enumerate() {
            let mut samples = Vec::new();
            let mut dim = 0;
            for pk in picks.iter().take(dict.len()).flatten() {
                samples.extend_from_slice(&pk[w].0);
                dim = pk[w].1;
            }
            let key = format!(
                "fvf-gmm-v3;sig={};dict={};K={};max={};iter={};k={};seed={}{}",
                sig.tag(),
                dict_hashes.join(","),
                p.components,
                p.max_training_points,
                p.gmm_max_iter,
                p.k,
                ctx.seed,
                crate::spectral_common::operator_key(ctx)
            );
            let gmms: Vec<Layer> = ctx
                .one_step(&format!("FVF {} dictionary", sig.tag()), || {
                    ctx.cached("fvf-gmm", &key, || fit_layers(&samples, dim, p, ctx.seed))
                })?;
            layers.push(gmms);
            trained.push(samples.len() / dim.max(1));
        }
        let mut model = Model::new(
            self,
            wanted,
            ctx,
            dict_hashes,
            crate::spectral_common::operator_note(ctx)
                .into_iter()
                .collect(),
            FvfModel {
                layers,
                prepared: Default::default(),
            },
        );
        for (w, name) in ordered_runs(self, wanted).iter().enumerate() {
            model.note_run(
                name,
                format!(
                    "dictionary: rows 0..{} of the database, {} sampled vertices per layer",
                    dict.len(),
                    trained[w]
                ),
            );
        }
        Ok(model)
    }

    fn describe_stage(&self) -> String {
        "FVF Fisher vectors".into()
    }

    /// The Fisher vectors of the mesh's signatures against each run's dictionary.
    fn describe(
        &self,
        model: &Model,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Description, MethodError> {
        let state: &FvfModel = model.state()?;
        let prepared = state.prepared()?;
        let s = shared_signatures(ctx, mesh, hash, self.params.k)?;
        model
            .runs()
            .iter()
            .filter_map(|w| Signature::of_run(w))
            .zip(state.layers.iter().zip(prepared))
            .map(|(g, (gm, pm))| {
                let (v, d) = layer_values(g, &s)?;
                encode_prepared(gm, pm, &v, d)
            })
            .collect::<Result<Vec<_>, _>>()
            .map(|descriptors| Description {
                descriptors,
                warnings: s.warnings.clone(),
            })
    }

    fn dissimilarity(&self, model: &Model, run: &str) -> Result<Dissimilarity, MethodError> {
        model.run_index(run)?;
        Ok(Arc::new(|a: &[f32], b: &[f32]| Distance::L1.eval(a, b)))
    }

    fn standard_distance(&self, _: &Model, _: &str) -> Option<Distance> {
        Some(Distance::L1)
    }

    fn decode_state(&self, bytes: &[u8]) -> Result<Arc<dyn ModelState>, MethodError> {
        decode_state::<FvfModel>(bytes)
    }
}

/// The fitted part of FVF: each run's per-layer dictionary (in the model's run order).
#[derive(Serialize, Deserialize)]
pub struct FvfModel {
    /// One [`Layer`] per signature dimension, for each run.
    pub layers: Vec<Vec<Layer>>,
    /// The layers prepared for encoding, derived once on first use.
    #[serde(skip)]
    prepared: std::sync::OnceLock<Vec<Vec<Fisher1d>>>,
}

impl FvfModel {
    /// Each run's layers prepared by [`prepare_layers`] (computed on first use).
    fn prepared(&self) -> Result<&Vec<Vec<Fisher1d>>, MethodError> {
        if let Some(p) = self.prepared.get() {
            return Ok(p);
        }
        let p = self
            .layers
            .iter()
            .map(|l| prepare_layers(l))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(self.prepared.get_or_init(|| p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::cache::DiskCache;
    use nonrigid_mesh::primitives::icosphere;
    use nonrigid_mesh::TriMesh;
    use rand::Rng;

    fn small() -> FvfParams {
        FvfParams {
            k: 40,
            components: 6,
            max_training_points: 3000,
            gmm_max_iter: 20,
            ..FvfParams::default()
        }
    }

    fn l1(a: &[f32], b: &[f32]) -> f64 {
        Distance::L1.eval(a, b)
    }

    /// A record with only `hks` filled (`n x dim`) and the given area.
    fn record(hks: Vec<f32>, dim: usize, area: f64) -> SpectralSignatures {
        SpectralSignatures {
            n: hks.len() / dim,
            hks,
            sihks: Vec::new(),
            wks: Vec::new(),
            area,
            pairs: 0,
            warnings: Vec::new(),
        }
    }

    #[test]
    fn hks_layers_are_the_unit_area_hks() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let h: Vec<f32> = (0..300).map(|_| rng.random_range(0.01f32..2.0)).collect();
        let a = record(h.clone(), 3, 1.5);
        // Scaling a mesh's areas by c divides its HKS (on its own time grid) by c.
        let c = 6.0;
        let b = record(
            h.iter().map(|&x| (x as f64 / c) as f32).collect(),
            3,
            1.5 * c,
        );
        let (va, da) = layer_values(Signature::Hks, &a).unwrap();
        let (vb, db) = layer_values(Signature::Hks, &b).unwrap();
        assert_eq!((da, db), (3, 3));
        for ((&x, &y), &raw) in va.iter().zip(vb.iter()).zip(&h) {
            assert!((x - y).abs() <= 1e-6 * x.abs(), "{x} vs {y}");
            assert!((x as f64 - 1.5 * raw as f64).abs() <= 1e-6 * x.abs() as f64);
        }
        // The scale-invariant signatures pass through as stored.
        let mut s = a.clone();
        s.sihks = vec![0.5; 600];
        let (v, d) = layer_values(Signature::Sihks, &s).unwrap();
        assert!(matches!(v, Cow::Borrowed(_)));
        assert_eq!((v.as_ref(), d), (&s.sihks[..], 6));
        assert!(layer_values(Signature::Hks, &record(h, 3, 0.0)).is_err());
    }

    #[test]
    fn a_tiny_layer_encodes_like_the_same_layer_at_unit_scale() {
        // A bimodal layer of size 1, and the same layer times 1e-6: the latter's column variance
        // (about 4e-12) is near the GMM's absolute floor (1e-12) unless it is standardised first.
        // Both dictionaries (same seed, same layer index) must give the same Fisher vector.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut draw = |n: usize| -> Vec<f64> {
            (0..n)
                .map(|_| {
                    let m = if rng.random::<bool>() { 3.0 } else { -1.0 };
                    m + rng.random_range(-0.5..0.5)
                })
                .collect()
        };
        let (train, shape) = (draw(2000), draw(500));
        let at = |v: &[f64], s: f64| v.iter().map(|&x| (x * s) as f32).collect::<Vec<f32>>();
        let fv = |s: f64| {
            let layers = fit_layers(&at(&train, s), 1, &small(), 5).unwrap();
            encode_layers(&layers, &at(&shape, s), 1).unwrap()
        };
        let (big, tiny) = (fv(1.0), fv(1e-6));
        assert_eq!(big.len(), 2 * small().components);
        let size = big.iter().map(|v| v.abs() as f64).sum::<f64>();
        assert!(size > 0.0);
        assert!(l1(&big, &tiny) < 1e-3 * size, "{big:?} vs {tiny:?}");
    }

    /// A sphere stretched along x by `1 + stretch`, with seeded radial noise.
    fn blob(stretch: f64, seed: u64) -> TriMesh {
        let mut m = icosphere(3);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for p in &mut m.positions {
            let r = 1.0 + 0.05 * rng.random::<f64>();
            *p = [p[0] * r * (1.0 + stretch), p[1] * r, p[2] * r];
        }
        m
    }

    fn scaled(m: &TriMesh, s: f64) -> TriMesh {
        let mut m = m.clone();
        for p in &mut m.positions {
            *p = p.map(|x| x * s);
        }
        m
    }

    #[test]
    fn fvf_hks_ignores_the_size_of_a_mesh() {
        // Two kinds of blob, three each, then copies of the first of each at another size (areas
        // x2.6 and x0.4): a copy must be far closer to its original than any other mesh is.
        let mut meshes: Vec<TriMesh> = (0..6)
            .map(|i| blob(if i < 3 { 0.0 } else { 1.5 }, 20 + i as u64))
            .collect();
        meshes.push(scaled(&meshes[0], 1.6));
        meshes.push(scaled(&meshes[3], 0.63));
        let dir = tempfile::tempdir().unwrap();
        let cache = DiskCache::new(dir.path());
        let ctx = Context::plain(&cache, 1);
        let fam = Fvf { params: small() };
        let runs = fam.compute(&ShapeSet::new(meshes), &RUNS, &ctx).unwrap();
        for r in &runs {
            let d = &r.descriptors;
            for (orig, copy) in [(0, 6), (3, 7)] {
                let own = l1(&d[orig], &d[copy]);
                let nearest_other = (0..6)
                    .filter(|&j| j != orig)
                    .map(|j| l1(&d[orig], &d[j]))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    own < 0.1 * nearest_other,
                    "{}: row {orig} is {own} from its scaled copy, {nearest_other} from the next",
                    r.name
                );
            }
        }
    }
}
