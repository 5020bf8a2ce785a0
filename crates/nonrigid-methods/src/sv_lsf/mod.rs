//! SV-LSF and SV-LSF_kpca50 (T. Furuya and R. Ohbuchi; Lian et al. 2015, SHREC'15 non-rigid
//! track, section 5.3): super vectors of localized statistical features.
//!
//! Pipeline (card 1 of `shared/methods/cards.md`):
//! 1. 5,000 area-uniform oriented points (Osada et al. 2002), each with its triangle's normal,
//!    scaled into a sphere of diameter 1 (centre and radius of the mesh's minimum bounding
//!    sphere).
//! 2. At every point a sphere of interest (SOI) with its own radius drawn from U[0.01, 0.15]
//!    (per point, not per shape: the paper's "radius of each SOI is randomly selected"); its
//!    625-D LSF, the surflet-pair histogram of Wahl et al. 2003 ([`lsf`]). An SOI with fewer than
//!    `min_neighbours` = 8 other points grows to its 8 nearest (our choice: at r = 0.01 most SOIs
//!    would otherwise hold only their centre).
//! 3. PCA 625 -> 64 fitted on 50,000 LSF rows sampled evenly over the shapes (not whitened);
//!    the projection uses the histograms' sparse pair counts ([`SparseProjector`]).
//! 4. A diagonal GMM ([`nonrigid_encode::gmm`], k-means initialised) of 1,000 components on
//!    250,000 LSF-64 rows sampled evenly over the database's shapes. On a small database the
//!    sample is all rows there are and K is capped at rows / 20 (noted in the run's notes).
//! 5. Soft super-vector coding (Zhou et al. 2010; [`nonrigid_encode::supervector`], s = 1):
//!    (64 + 1) x 1000 = 65,000 values; power normalisation z <- sign(z)|z|^0.3 (paper eq. 4),
//!    then L2.
//! 6. SV-LSF: cosine distance 1 - c; SV-LSF_kpca50: dot-kernel PCA to 50 dimensions (capped at
//!    N - 1) fitted on the database's super vectors, then cosine distance. The paper's
//!    -(c+1)/2 ranks exactly as 1 - c.
//!
//! **Pair rule.** The LSF's pair set is the largest unknown (card 1, step 3): all pairs inside
//! the SOI (sampled down to `max_pairs` = 2,000, delta / 2r; [`PairRule::AllPairs`], the default)
//! or centre-to-neighbour pairs (delta / r). All pairs scored higher on every measure of a small
//! synthetic benchmark (example `sv_lsf_bench`) at about 2.5 times the cost; the table, the
//! `max_pairs` experiment and the LSF pass's speed history are in `docs/benchmarks.md`, the
//! choices in `docs/methods.md`.
//!
//! **Caching.** A shape's LSF-625 is 5,000 x 625 f32 (12.5 MB, 15 GB for 1,200 shapes), too
//! much for a per-mesh cache, so the PCA sample is recomputed for the few SOIs it needs (a
//! seeded subset; an SOI's LSF depends only on the shape seed, so they are exactly the rows of
//! the full pass). What is cached, so that a killed run resumes: the PCA and the GMM (keyed by
//! the parameters, the seed and a digest of the database's content hashes), each shape's
//! LSF-64 (5,000 x 64 f32, 1.3 MB) and each shape's super vector (260 KB). A rerun with every
//! super vector cached reads only those. Otherwise the LSF-64 of all shapes are held in memory
//! (1.5 GB at 1,200 shapes) until each shape is encoded.
//!
//! **Seeds.** Each shape's sampling, radii and pair sampling use [`shape_seed`] (the run seed
//! and the mesh's content hash), each SOI its own ChaCha stream, so results do not depend on
//! thread scheduling or database order; the PCA/GMM row samples use the shape seeds and the
//! GMM's k-means initialisation the run seed.

pub mod lsf;

pub use lsf::{LsfExtractor, LsfParams, OrientedPoints, PairRule, Scratch, LSF_DIM};

use crate::family::{
    check_wanted, decode_state, Context, Description, Dissimilarity, Family, MethodError, Model,
    ModelState, ShapeSet,
};
use nonrigid_encode::gmm::{Gmm, GmmParams};
use nonrigid_encode::pca::{Kernel, KernelPca, LinearProjection, Pca};
use nonrigid_encode::supervector::{self, SuperVectorParams};
use nonrigid_encode::{Distance, Features};
use nonrigid_mesh::{normalize::bounding_sphere, sample::sample_surface, TriMesh};
use rand::seq::index::sample as sample_indices;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The run of the 65,000-D super vectors.
pub const RUN_SV: &str = "SV-LSF";
/// The run of their 50-D dot-kernel PCA projections.
pub const RUN_KPCA: &str = "SV-LSF_kpca50";
const RUNS: [&str; 2] = [RUN_SV, RUN_KPCA];

/// Every parameter of the two runs; [`Default`] is the paper's setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvLsfParams {
    /// Oriented points and LSFs.
    pub lsf: LsfParams,
    /// PCA output dimension (paper: 64).
    pub pca_dim: usize,
    /// LSF-625 rows, sampled evenly over the shapes, on which the PCA is fitted (our choice:
    /// the paper says only "PCA").
    pub pca_samples: usize,
    /// GMM components (paper: 1,000); capped at `gmm_samples / min_rows_per_component` on
    /// databases too small to support them.
    pub gmm_k: usize,
    /// LSF-64 rows drawn from the database for the GMM (paper: 250,000); capped at all there are.
    pub gmm_samples: usize,
    /// Fewest training rows per GMM component before K is reduced.
    pub min_rows_per_component: usize,
    /// EM iterations (the k-means initialisation runs `kmeans_iterations`).
    pub gmm_iterations: usize,
    /// Lloyd iterations of the GMM's k-means initialisation.
    pub kmeans_iterations: usize,
    /// Power-normalisation exponent (paper eq. 4: p = 0.3).
    pub power: f64,
    /// Kernel PCA output dimension (paper: 50); capped at N - 1.
    pub kpca_dim: usize,
}

impl Default for SvLsfParams {
    fn default() -> Self {
        SvLsfParams {
            lsf: LsfParams::default(),
            pca_dim: 64,
            pca_samples: 50_000,
            gmm_k: 1000,
            gmm_samples: 250_000,
            min_rows_per_component: 20,
            gmm_iterations: 20,
            kmeans_iterations: 10,
            power: 0.3,
            kpca_dim: 50,
        }
    }
}

impl SvLsfParams {
    /// A small setting for tests and quick looks: 1,000 points, 32 components.
    pub fn small() -> Self {
        SvLsfParams {
            lsf: LsfParams {
                n_points: 1000,
                ..LsfParams::default()
            },
            pca_samples: 5_000,
            gmm_k: 32,
            gmm_samples: 20_000,
            gmm_iterations: 10,
            ..SvLsfParams::default()
        }
    }
}

/// The 5,000 (or `n`) oriented points of `mesh`, scaled into a sphere of diameter 1: sampled
/// area-uniformly with their faces' normals, then mapped by p' = (p - c) / (2 R) with (c, R)
/// the minimum bounding sphere of the vertices (it encloses the surface).
pub fn oriented_points(mesh: &TriMesh, n: usize, seed: u64) -> Result<OrientedPoints, String> {
    let s = sample_surface(mesh, n, seed);
    if s.points.len() != n {
        return Err("the mesh has no positive finite area to sample".into());
    }
    let (c, r) = bounding_sphere(mesh);
    if !(r > 0.0 && r.is_finite()) {
        return Err(format!("bounding sphere radius {r} is not positive"));
    }
    let k = 1.0 / (2.0 * r);
    let points = s
        .points
        .iter()
        .map(|p| [(p[0] - c[0]) * k, (p[1] - c[1]) * k, (p[2] - c[2]) * k])
        .collect();
    Ok(OrientedPoints {
        points,
        normals: s.normals,
    })
}

/// The seed of one shape: the run's seed mixed with the mesh's content hash (FNV-1a), so that
/// a mesh gets the same sampling in any database and at any position in it.
pub fn shape_seed(seed: u64, content_hash: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    for b in content_hash.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The LSF-625 of the SOIs `which` of one point set, one row each (SOIs in parallel).
pub fn lsf_rows(ex: &LsfExtractor, which: &[usize]) -> Features {
    let mut f = Features::zeros(which.len(), LSF_DIM);
    f.data
        .par_chunks_mut(LSF_DIM)
        .zip(which.par_iter())
        .for_each_init(Scratch::default, |scratch, (row, &c)| {
            ex.lsf_into_with(c, row, scratch)
        });
    f
}

/// The LSF-625 of every SOI of `mesh` (`n_points` rows), with the shape seed of
/// [`shape_seed`].
pub fn shape_lsf(mesh: &TriMesh, p: &LsfParams, seed: u64) -> Result<Features, String> {
    let pts = oriented_points(mesh, p.n_points, seed)?;
    let ex = LsfExtractor::new(&pts, p, seed);
    let all: Vec<usize> = (0..ex.len()).collect();
    Ok(lsf_rows(&ex, &all))
}

/// PCA scores of LSFs computed from their sparse pair counts: a histogram of at most
/// `max_pairs` pairs has few non-zero bins, so `C (h - mean)` costs a few hundred multiply-adds
/// instead of 625 x 64 (the dense projection was a third of the per-shape time).
pub struct SparseProjector {
    q: usize,
    /// Components transposed, `LSF_DIM x q`.
    ct: Vec<f64>,
    /// `-C mean`.
    offset: Vec<f64>,
}

impl SparseProjector {
    /// From a fitted, non-whitened PCA of LSF-625 rows.
    pub fn new(pca: &Pca) -> Result<Self, MethodError> {
        if pca.whiten || pca.dim != LSF_DIM {
            return Err(MethodError::Failed(format!(
                "sv-lsf: the LSF projection needs a non-whitened PCA of {LSF_DIM}-D rows, got {}-D (whiten {})",
                pca.dim, pca.whiten
            )));
        }
        let q = pca.n_components();
        let mut ct = vec![0.0; LSF_DIM * q];
        let mut offset = vec![0.0; q];
        for m in 0..q {
            let axis = &pca.components[m * LSF_DIM..(m + 1) * LSF_DIM];
            for (j, &a) in axis.iter().enumerate() {
                ct[j * q + m] = a;
                offset[m] -= a * pca.mean[j];
            }
        }
        Ok(SparseProjector { q, ct, offset })
    }

    /// Output dimension.
    pub fn dim(&self) -> usize {
        self.q
    }

    /// The scores of the LSF `counts / total` (uniform when `total` is 0, as
    /// [`LsfExtractor::lsf_into`]) into `out` (length [`Self::dim`]).
    pub fn project(&self, counts: &[u32; LSF_DIM], total: u32, out: &mut [f32]) {
        let q = self.q;
        let mut acc = self.offset.clone();
        let (inv, uniform) = if total == 0 {
            (1.0 / LSF_DIM as f64, true)
        } else {
            (1.0 / total as f64, false)
        };
        for (j, &k) in counts.iter().enumerate() {
            if k == 0 && !uniform {
                continue;
            }
            let w = if uniform { inv } else { k as f64 * inv };
            for (a, &c) in acc.iter_mut().zip(&self.ct[j * q..(j + 1) * q]) {
                *a += w * c;
            }
        }
        for (o, a) in out.iter_mut().zip(acc) {
            *o = a as f32;
        }
    }
}

/// The PCA-projected LSF of every SOI of `mesh` (`n_points x dim` rows).
pub fn shape_lsf_projected(
    mesh: &TriMesh,
    p: &LsfParams,
    seed: u64,
    proj: &SparseProjector,
) -> Result<Features, String> {
    let pts = oriented_points(mesh, p.n_points, seed)?;
    let ex = LsfExtractor::new(&pts, p, seed);
    let q = proj.dim();
    let mut f = Features::zeros(ex.len(), q);
    f.data
        .par_chunks_mut(q)
        .enumerate()
        .for_each_init(Scratch::default, |scratch, (c, row)| {
            let (counts, total) = ex.counts_with(c, scratch);
            proj.project(&counts, total, row);
        });
    Ok(f)
}

fn failed(stage: &str) -> impl Fn(nonrigid_encode::EncodeError) -> MethodError + '_ {
    move |e| MethodError::Failed(format!("sv-lsf {stage}: {e}"))
}

/// `n` row indices out of `0..total` (all when `n >= total`), seeded, in increasing order.
pub(crate) fn pick(total: usize, n: usize, seed: u64) -> Vec<usize> {
    if n >= total {
        return (0..total).collect();
    }
    let mut v = sample_indices(&mut ChaCha8Rng::seed_from_u64(seed), total, n).into_vec();
    v.sort_unstable();
    v
}

/// SV-LSF and SV-LSF_kpca50 (paper 5.3).
#[derive(Debug, Clone, Default)]
pub struct SvLsf {
    /// The parameters.
    pub params: SvLsfParams,
}

/// What the database-level fits turned out to be (for the report's notes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    /// LSF-625 rows the PCA was fitted on.
    pub pca_rows: usize,
    /// LSF-64 rows the GMM was fitted on.
    pub gmm_rows: usize,
    /// Components actually used.
    pub gmm_k: usize,
    /// Mean log-likelihood per EM iteration.
    pub log_likelihood: Vec<f64>,
}

/// The fitted part of SV-LSF: the LSF PCA, the GMM of the super vectors and, for
/// SV-LSF_kpca50, the dot-kernel PCA folded into a linear map.
#[derive(Serialize, Deserialize)]
pub struct SvLsfModel {
    /// The key of the database-level fits in the cache (parameters, seed, database digest);
    /// also keys each shape's cached LSF-64 and super vector.
    pub fit_key: String,
    /// PCA 625 -> 64 of the LSFs (not whitened).
    pub pca: Pca,
    /// The diagonal GMM of the LSF-64.
    pub gmm: Gmm,
    /// The kernel PCA of the super vectors as `y = W x + b`, when SV-LSF_kpca50 was fitted.
    pub kpca: Option<LinearProjection>,
    /// What the fits used.
    pub summary: FitSummary,
    /// The in-sample kernel PCA scores of the fitted shapes (transductive; only in the model
    /// that made them, not stored).
    #[serde(skip)]
    in_sample: Option<Vec<Vec<f32>>>,
}

impl SvLsf {
    fn svp(&self) -> SuperVectorParams {
        SuperVectorParams {
            power: Some(self.params.power),
            l2: true,
            ..SuperVectorParams::sv_lsf()
        }
    }

    /// The power- and L2-normalised super vector of one mesh under a fitted model, `(pca_dim +
    /// 1) * K` values, cached with its LSF-64 by content hash and fit.
    pub fn super_vector(
        &self,
        model: &SvLsfModel,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Vec<f32>, MethodError> {
        let key = format!("{hash};{}", model.fit_key);
        ctx.cached("sv-lsf-sv", &key, || {
            let f = self.lsf64(&model.pca, &model.fit_key, mesh, hash, ctx)?;
            supervector::encode(&model.gmm, &f, &self.svp()).map_err(failed("super vector"))
        })
    }

    /// The PCA-projected LSF of every SOI of one mesh (cached, 1.3 MB at 5,000 points).
    fn lsf64(
        &self,
        pca: &Pca,
        fit_key: &str,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Features, MethodError> {
        let proj = SparseProjector::new(pca)?;
        let key = format!("{hash};{fit_key}");
        ctx.cached("sv-lsf-lsf64", &key, || {
            shape_lsf_projected(mesh, &self.params.lsf, shape_seed(ctx.seed, hash), &proj)
                .map_err(MethodError::Failed)
        })
    }

    /// The database-level fits (PCA, GMM) on `shapes`, cached (a cached GMM skips the LSF
    /// pass of its sample).
    fn fit_pca_gmm(&self, shapes: &ShapeSet, ctx: &Context) -> Result<SvLsfModel, MethodError> {
        let p = &self.params;
        let n = shapes.len();
        if n == 0 {
            return Err(MethodError::Failed("sv-lsf: empty database".into()));
        }
        let np = p.lsf.n_points;
        let seeds: Vec<u64> = shapes
            .hashes
            .iter()
            .map(|h| shape_seed(ctx.seed, h))
            .collect();
        let bad = |index: usize| move |reason: String| MethodError::BadMesh { index, reason };

        // Database-level fits depend on every shape and the parameters: one digest keys them.
        let fit_key = format!(
            "sv-lsf-v1;{p:?};seed={};db={}",
            ctx.seed,
            blake3::hash(shapes.hashes.join(",").as_bytes()).to_hex()
        );
        let q = p.pca_dim.min(LSF_DIM);

        // 1. PCA on a sample of SOIs: an SOI's LSF depends only on the shape seed, so the
        // sampled rows are exactly those the full pass computes when describing.
        let (pca, pca_rows): (Pca, usize) = ctx.cached("sv-lsf-pca", &fit_key, || {
            let per_shape = p.pca_samples.div_ceil(n).clamp(1, np);
            let pca_parts = ctx.per_shape("sv-lsf: PCA sample", shapes, |i, mesh, _| {
                let pts = oriented_points(mesh, np, seeds[i]).map_err(bad(i))?;
                let ex = LsfExtractor::new(&pts, &p.lsf, seeds[i]);
                Ok(lsf_rows(&ex, &pick(np, per_shape, seeds[i] ^ 0x9ca)))
            })?;
            let mut data = Vec::with_capacity(pca_parts.iter().map(|f| f.data.len()).sum());
            for f in pca_parts {
                data.extend_from_slice(&f.data);
            }
            let pca_train = Features::new(data, LSF_DIM).map_err(failed("PCA sample"))?;
            let pca = Pca::fit(&pca_train, q, false).map_err(failed("PCA fit"))?;
            Ok((pca, pca_train.rows()))
        })?;

        // 2. The GMM on LSF-64 rows sampled evenly over the shapes (each shape's LSF-64 is
        // cached for describing).
        let (gmm, gmm_rows) = match ctx.cache.get::<(Gmm, usize)>("sv-lsf-gmm", &fit_key) {
            Some(g) => g,
            None => {
                let per_shape = p.gmm_samples.div_ceil(n).clamp(1, np);
                let parts = ctx.per_shape("sv-lsf: LSF", shapes, |i, mesh, hash| {
                    let f = self
                        .lsf64(&pca, &fit_key, mesh, hash, ctx)
                        .map_err(|e| e.at(i))?;
                    let mut rows = Vec::with_capacity(per_shape * q);
                    for r in pick(f.rows(), per_shape, seeds[i] ^ 0x6e3) {
                        rows.extend_from_slice(f.row(r));
                    }
                    Ok(rows)
                })?;
                let data: Vec<f32> = parts.concat();
                drop(parts);
                let gmm_train = Features::new(data, q).map_err(failed("GMM sample"))?;
                let gmm_rows = gmm_train.rows();
                let k = p
                    .gmm_k
                    .min(gmm_rows / p.min_rows_per_component.max(1))
                    .max(1);
                let gmm = ctx
                    .one_step("sv-lsf: GMM", || {
                        Gmm::fit(
                            &gmm_train,
                            &GmmParams {
                                k,
                                max_iter: p.gmm_iterations,
                                kmeans_iterations: p.kmeans_iterations,
                                seed: ctx.seed,
                                ..GmmParams::default()
                            },
                        )
                    })
                    .map_err(failed("GMM fit"))?;
                ctx.cache.put("sv-lsf-gmm", &fit_key, &(&gmm, gmm_rows))?;
                (gmm, gmm_rows)
            }
        };
        let summary = FitSummary {
            pca_rows,
            gmm_rows,
            gmm_k: gmm.weights.len(),
            log_likelihood: gmm.log_likelihood.clone(),
        };
        Ok(SvLsfModel {
            fit_key,
            pca,
            gmm,
            kpca: None,
            summary,
            in_sample: None,
        })
    }

    /// Every shape's super vector under `model`, in parallel, cached.
    fn super_vectors(
        &self,
        model: &SvLsfModel,
        shapes: &ShapeSet,
        ctx: &Context,
    ) -> Result<Vec<Vec<f32>>, MethodError> {
        ctx.per_shape("sv-lsf: super vectors", shapes, |i, mesh, hash| {
            self.super_vector(model, mesh, hash, ctx)
                .map_err(|e| e.at(i))
        })
    }
}

fn cosine() -> Dissimilarity {
    Arc::new(|a, b| Distance::Cosine.eval(a, b))
}

impl Family for SvLsf {
    fn id(&self) -> &'static str {
        "sv_lsf"
    }

    fn runs(&self) -> &'static [&'static str] {
        &RUNS
    }

    fn params(&self) -> String {
        let p = &self.params;
        format!(
            "Np={} r=[{},{}] pairs={:?} max_pairs={} min_neighbours={} PCA 625->{} on {} rows, \
             GMM K={} on {} rows ({} EM its), p={}, KPCA {}",
            p.lsf.n_points,
            p.lsf.r_min,
            p.lsf.r_max,
            p.lsf.pair_rule,
            p.lsf.max_pairs,
            p.lsf.min_neighbours,
            p.pca_dim,
            p.pca_samples,
            p.gmm_k,
            p.gmm_samples,
            p.gmm_iterations,
            p.power,
            p.kpca_dim
        )
    }

    fn fit(&self, shapes: &ShapeSet, wanted: &[&str], ctx: &Context) -> Result<Model, MethodError> {
        check_wanted(self, wanted)?;
        let mut state = self.fit_pca_gmm(shapes, ctx)?;
        let fit = &state.summary;
        let mut notes = vec![format!(
            "PCA fitted on {} LSF rows; GMM K = {} (asked {}) on {} LSF-64 rows",
            fit.pca_rows, fit.gmm_k, self.params.gmm_k, fit.gmm_rows
        )];
        if let Some(ll) = fit.log_likelihood.last() {
            notes.push(format!(
                "GMM mean log-likelihood {ll:.3} after {} steps",
                fit.log_likelihood.len()
            ));
        }
        let mut kpca_note = None;
        if wanted.contains(&RUN_KPCA) {
            let svs = self.super_vectors(&state, shapes, ctx)?;
            let n = svs.len();
            let q = self.params.kpca_dim.min(n.saturating_sub(1));
            if q < self.params.kpca_dim {
                kpca_note = Some(format!("KPCA dimension capped at N - 1 = {q}"));
            }
            if q == 0 {
                state.kpca = Some(LinearProjection {
                    dim: svs.first().map_or(0, Vec::len),
                    weights: Vec::new(),
                    offset: Vec::new(),
                });
                state.in_sample = Some(vec![Vec::new(); n]);
            } else {
                let x = Features::from_rows(&svs).map_err(failed("KPCA input"))?;
                drop(svs);
                let (proj, y) = ctx
                    .one_step("sv-lsf: KPCA", || {
                        let k = KernelPca::fit(&x, q, Kernel::Linear)?;
                        Ok::<_, nonrigid_encode::EncodeError>((
                            k.linear_projection()?,
                            k.transform(&x)?,
                        ))
                    })
                    .map_err(failed("KPCA"))?;
                state.kpca = Some(proj);
                state.in_sample = Some(y.iter_rows().map(|r| r.to_vec()).collect());
            }
        }
        let mut model = Model::new(self, wanted, ctx, shapes.hashes.clone(), notes, state);
        if let Some(note) = kpca_note {
            model.note_run(RUN_KPCA, note);
        }
        Ok(model)
    }

    fn describe_stage(&self) -> String {
        "sv-lsf: super vectors".into()
    }

    /// The super vector, and for SV-LSF_kpca50 its out-of-sample projection by the folded
    /// kernel PCA.
    fn describe(
        &self,
        model: &Model,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Description, MethodError> {
        let state: &SvLsfModel = model.state()?;
        let sv = self.super_vector(state, mesh, hash, ctx)?;
        model
            .runs()
            .iter()
            .map(|run| {
                if run == RUN_KPCA {
                    let proj = state.kpca.as_ref().ok_or_else(|| {
                        MethodError::Failed("the SV-LSF model has no kernel PCA".into())
                    })?;
                    if proj.n_components() == 0 {
                        return Ok(Vec::new());
                    }
                    proj.transform_row(&sv).map_err(failed("KPCA projection"))
                } else {
                    Ok(sv.clone())
                }
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Description::from)
    }

    /// Transductive: SV-LSF_kpca50's descriptors of shapes the model was fitted on are their
    /// in-sample kernel PCA scores (as the participants computed them); a set with any other
    /// shape, or a model read back from disk, is projected out of sample by
    /// [`Family::describe`] (the two agree to rounding, tested).
    fn describe_all(
        &self,
        model: &Model,
        shapes: &ShapeSet,
        ctx: &Context,
    ) -> Result<Vec<Description>, MethodError> {
        let state: &SvLsfModel = model.state()?;
        // Each shape's in-sample row, looked up by content hash (a shard of the fitted set
        // gets its in-sample scores too).
        let in_sample: Option<Vec<&Vec<f32>>> = state.in_sample.as_ref().and_then(|scores| {
            let row: std::collections::HashMap<&str, &Vec<f32>> = model
                .header
                .fitted_on
                .iter()
                .map(String::as_str)
                .zip(scores)
                .collect();
            shapes
                .hashes
                .iter()
                .map(|h| row.get(h.as_str()).copied())
                .collect()
        });
        let Some(scores) = in_sample else {
            return ctx.per_shape(&self.describe_stage(), shapes, |i, mesh, hash| {
                self.describe(model, mesh, hash, ctx).map_err(|e| e.at(i))
            });
        };
        let svs = self.super_vectors(state, shapes, ctx)?;
        Ok(svs
            .into_iter()
            .zip(scores)
            .map(|(sv, score)| {
                model
                    .runs()
                    .iter()
                    .map(|run| {
                        if run == RUN_KPCA {
                            score.clone()
                        } else {
                            sv.clone()
                        }
                    })
                    .collect::<Vec<_>>()
                    .into()
            })
            .collect())
    }

    fn dissimilarity(&self, model: &Model, run: &str) -> Result<Dissimilarity, MethodError> {
        model.run_index(run)?;
        Ok(cosine())
    }

    fn standard_distance(&self, _: &Model, _: &str) -> Option<Distance> {
        Some(Distance::Cosine)
    }

    fn decode_state(&self, bytes: &[u8]) -> Result<Arc<dyn ModelState>, MethodError> {
        decode_state::<SvLsfModel>(bytes)
    }
}

/// The family with the paper's parameters.
pub fn family() -> Option<Box<dyn Family>> {
    Some(Box::new(SvLsf::default()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::primitives::torus;

    #[test]
    fn sparse_projection_equals_dense_pca() {
        let mesh = torus(1.0, 0.3, 32, 12);
        let p = LsfParams {
            n_points: 600,
            ..LsfParams::default()
        };
        let dense = shape_lsf(&mesh, &p, 4).unwrap();
        let pca = Pca::fit(&dense, 16, false).unwrap();
        let want = pca.transform(&dense).unwrap();
        let got = shape_lsf_projected(&mesh, &p, 4, &SparseProjector::new(&pca).unwrap()).unwrap();
        assert_eq!(got.rows(), 600);
        for (a, b) in want.data.iter().zip(&got.data) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        assert!(SparseProjector::new(&Pca::fit(&dense, 4, true).unwrap()).is_err());
    }
}
