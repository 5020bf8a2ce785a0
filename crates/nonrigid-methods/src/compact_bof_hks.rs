//! CompactBoFHKS-{4D,5D,10D,19D} (ElNaghy; SHREC'15 paper, section 5.2): a bag of features of
//! compact, L2-normalised heat kernel signatures, after Bronstein, Bronstein, Guibas and
//! Ovsjanikov 2011 ("Shape Google", \[BBGO09\]).
//!
//! Recipe (paper 5.2, eqs. 1-3, with `shared/methods/cards.md` card 8):
//! 1. HKS (eq. 1) from the shared `k = 300` eigenpairs, `m = 100` log-spaced times in
//!    `[4 ln10 / lambda_300, 4 ln10 / lambda_2]` ([`crate::spectral_common`]).
//! 2. Feature points. At each time `t_j`, a vertex is a candidate when its HKS is strictly above
//!    that of every other vertex of its 2-ring (Sun, Ovsjanikov and Guibas 2009's detector).
//!    Filtering rule (ours; the paper only says "repeated or insignificant" points are dropped):
//!    a vertex found at several scales is one point, scored by the number of scales `c` at which
//!    it is a maximum; points with `c < min_scales` (default 5 of 100) are unstable and dropped;
//!    the rest are taken by decreasing `c` (ties by vertex index) and a point is dropped when an
//!    already kept point lies in its 2-ring, which merges a maximum that drifts by a vertex or two
//!    across scales. If nothing survives, the most persistent candidate is kept.
//! 3. Descriptor `h(x) = K_t(x, x) / ||K_t(x, x)||_2` (eq. 2) and its compact subset `p(x)`:
//!    the `d` time indices `round(i (m - 1) / (d - 1))`, `i = 0..d-1`, i.e. evenly spaced in
//!    `log t` from the first to the last time ([`compact_indices`]). Why: neighbouring HKS times
//!    are strongly correlated, so an even subsample of the log-time axis keeps the whole range of
//!    scales (local curvature to global shape) with the least redundancy; no other selection
//!    criterion is given by the paper.
//! 4. Vocabulary: k-means with `v = 64` words ([`nonrigid_encode::kmeans`]) on the `p(x)` of the
//!    feature points of the whole database (unsupervised; capped at the number of feature points).
//! 5. Every vertex's `p(x)` is hard-quantised to its nearest word (eq. 3) and the histogram is
//!    L1-normalised ([`nonrigid_encode::bof::hard`]), so meshes of different sizes compare.
//! 6. Distance: L1.
//!
//! Hand-written: the 2-ring neighbourhoods and the detector (a breadth-first search and a
//! comparison; `nonrigid-mesh` has no vertex k-ring yet).

use crate::family::{
    check_wanted, decode_state, ordered_runs, Context, Description, Dissimilarity, Family,
    MethodError, Model, ModelState, ShapeSet,
};
use crate::spectral_common::{shared_signatures, SIG_COUNT, SPECTRAL_K};
use nonrigid_encode::bof::{hard, Norm};
use nonrigid_encode::kmeans::{KMeans, KMeansParams};
use nonrigid_encode::{Distance, Features};
use nonrigid_mesh::TriMesh;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The runs this family produces.
pub const RUNS: [&str; 4] = [
    "CompactBoFHKS-4D",
    "CompactBoFHKS-5D",
    "CompactBoFHKS-10D",
    "CompactBoFHKS-19D",
];

/// The compact dimension `d` of each run, in [`RUNS`] order.
pub const DIMS: [usize; 4] = [4, 5, 10, 19];

/// Parameters of the CompactBoFHKS runs.
#[derive(Debug, Clone, PartialEq)]
pub struct CompactParams {
    /// Eigenpairs (300; capped on small meshes).
    pub k: usize,
    /// Vocabulary size `v` (64).
    pub vocabulary: usize,
    /// Neighbourhood ring of the maximum test (2).
    pub ring: usize,
    /// A feature point must be a maximum at at least this many of the `m` scales.
    pub min_scales: usize,
    /// k-means restarts.
    pub restarts: usize,
}

impl Default for CompactParams {
    fn default() -> Self {
        CompactParams {
            k: SPECTRAL_K,
            vocabulary: 64,
            ring: 2,
            min_scales: 5,
            restarts: 3,
        }
    }
}

/// A detected feature point: its vertex and the number of scales at which it is a maximum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeaturePoint {
    /// The vertex.
    pub vertex: u32,
    /// Scales (of `m`) at which it is a strict 2-ring maximum.
    pub scales: u32,
}

/// The 1-ring of every vertex (sorted, without the vertex itself).
pub fn one_rings(mesh: &TriMesh) -> Vec<Vec<u32>> {
    let mut adj = vec![Vec::new(); mesh.num_vertices()];
    for t in &mesh.triangles {
        for a in 0..3 {
            for b in 0..3 {
                if a != b {
                    adj[t[a] as usize].push(t[b]);
                }
            }
        }
    }
    for a in &mut adj {
        a.sort_unstable();
        a.dedup();
    }
    adj
}

/// The vertices within `ring` edges of `v`, without `v` (sorted).
#[inline]
pub fn k_ring(adj: &[Vec<u32>], v: usize, ring: usize) -> Vec<u32> {
    let mut seen = vec![v as u32];
    let mut frontier = vec![v as u32];
    for _ in 0..ring {
        let mut next = Vec::new();
        for &u in &frontier {
            for &w in &adj[u as usize] {
                if !seen.contains(&w) {
                    seen.push(w);
                    next.push(w);
                }
            }
        }
        frontier = next;
    }
    seen.remove(0);
    seen.sort_unstable();
    seen
}

/// Feature points of an `n x m` row-major HKS (see the module doc for the rule).
pub fn feature_points(
    mesh: &TriMesh,
    hks: &[f64],
    m: usize,
    p: &CompactParams,
) -> Vec<FeaturePoint> {
    // Comparison loops after faer's AVX-512 kernels (see `nonrigid_mesh::simd`).
    nonrigid_mesh::simd::with_avx2(
        #[inline(always)]
        || feature_points_impl(mesh, hks, m, p),
    )
}

#[inline(always)]
fn feature_points_impl(
    mesh: &TriMesh,
    hks: &[f64],
    m: usize,
    p: &CompactParams,
) -> Vec<FeaturePoint> {
    let n = mesh.num_vertices();
    let adj = one_rings(mesh);
    let rings: Vec<Vec<u32>> = (0..n).map(|v| k_ring(&adj, v, p.ring)).collect();
    let mut count = vec![0u32; n];
    // Vertex-major: each ring vertex's whole row is compared at once (contiguous, vectorised)
    // instead of one scale at a time with a strided gather per neighbour.
    let mut is_max = vec![true; m];
    for v in 0..n {
        if rings[v].is_empty() {
            continue;
        }
        let hv = &hks[v * m..(v + 1) * m];
        is_max.iter_mut().for_each(|b| *b = true);
        for &u in &rings[v] {
            let hu = &hks[u as usize * m..(u as usize + 1) * m];
            for ((b, &a), &h) in is_max.iter_mut().zip(hu).zip(hv) {
                *b &= a < h;
            }
        }
        count[v] = is_max.iter().filter(|&&b| b).count() as u32;
    }
    let mut cand: Vec<usize> = (0..n).filter(|&v| count[v] > 0).collect();
    // Most persistent first; ties by index keep the order deterministic.
    cand.sort_by(|&a, &b| count[b].cmp(&count[a]).then(a.cmp(&b)));
    let mut kept: Vec<FeaturePoint> = Vec::new();
    let mut taken = vec![false; n];
    for &v in &cand {
        if (count[v] as usize) < p.min_scales {
            break;
        }
        if rings[v].iter().any(|&u| taken[u as usize]) {
            continue;
        }
        taken[v] = true;
        kept.push(FeaturePoint {
            vertex: v as u32,
            scales: count[v],
        });
    }
    if kept.is_empty() {
        if let Some(&v) = cand.first() {
            kept.push(FeaturePoint {
                vertex: v as u32,
                scales: count[v],
            });
        }
    }
    kept
}

/// `h / ||h||_2` (eq. 2); the zero vector stays zero.
pub fn normalised(h: &[f64]) -> Vec<f64> {
    let s = h.iter().map(|x| x * x).sum::<f64>().sqrt();
    if s > 0.0 {
        h.iter().map(|x| x / s).collect()
    } else {
        h.to_vec()
    }
}

/// The `d` time indices of the compact descriptor: `round(i (m - 1) / (d - 1))`, evenly spaced in
/// `log t` (see the module doc); `[0]` for `d = 1`, all indices when `d >= m`.
pub fn compact_indices(d: usize, m: usize) -> Vec<usize> {
    if d >= m {
        return (0..m).collect();
    }
    if d <= 1 {
        return vec![0];
    }
    (0..d)
        .map(|i| ((i * (m - 1)) as f64 / (d - 1) as f64).round() as usize)
        .collect()
}

/// The compact descriptor `p(x)` of vertex `v` of an `n x m` HKS.
pub fn compact_descriptor(hks: &[f64], m: usize, v: usize, idx: &[usize]) -> Vec<f64> {
    let h = normalised(&hks[v * m..(v + 1) * m]);
    idx.iter().map(|&j| h[j]).collect()
}

/// The L2 norm of every `m`-wide row of an f32 HKS, summed in f64 as [`normalised`] sums.
pub fn row_norms(hks: &[f32], m: usize) -> Vec<f64> {
    hks.chunks_exact(m)
        .map(|r| r.iter().map(|&x| x as f64 * x as f64).sum::<f64>().sqrt())
        .collect()
}

/// [`compact_descriptor`] of every row of an f32 HKS as f32, bit for bit, without a per-vertex
/// allocation or an f64 copy of the whole signature (`norms` from [`row_norms`]).
pub fn compact_rows(hks: &[f32], m: usize, norms: &[f64], idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(norms.len() * idx.len());
    for (r, &nr) in hks.chunks_exact(m).zip(norms) {
        out.extend(idx.iter().map(|&j| {
            let x = r[j] as f64;
            (if nr > 0.0 { x / nr } else { x }) as f32
        }));
    }
    out
}

/// The CompactBoFHKS family: all four runs share HKS, feature points and quantisation passes.
#[derive(Debug, Clone, Default)]
pub struct CompactBofHks {
    /// Parameters.
    pub params: CompactParams,
}

/// The family.
pub fn family() -> Option<Box<dyn Family>> {
    Some(Box::new(CompactBofHks::default()))
}

fn to_f64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

impl Family for CompactBofHks {
    fn id(&self) -> &'static str {
        "compact_bof_hks"
    }

    fn runs(&self) -> &'static [&'static str] {
        &RUNS
    }

    /// The intrinsic Delaunay operator: its HKS raised FT by up to 0.09 at 250 vertices and on
    /// most decimated meshes, equal or better on clean ones (`docs/benchmarks.md`).
    fn default_operator(&self) -> crate::family::OperatorChoice {
        crate::family::OperatorChoice::IntrinsicDelaunay
    }

    fn params(&self) -> String {
        let p = &self.params;
        format!(
            "k = {} eigenpairs, HKS m = {SIG_COUNT}; feature points: strict {}-ring maxima at >= {} \
             scales, merged within the {}-ring; h/||h||_2 at time indices round(i(m-1)/(d-1)); \
             k-means v = {} ({} restarts) on the database's feature points; every vertex hard VQ, \
             L1-normalised BoF; L1",
            p.k, p.ring, p.min_scales, p.ring, p.vocabulary, p.restarts
        )
    }

    fn fit(&self, shapes: &ShapeSet, wanted: &[&str], ctx: &Context) -> Result<Model, MethodError> {
        check_wanted(self, wanted)?;
        let p = &self.params;
        let dims = run_dims(&ordered_runs(self, wanted));
        let m = SIG_COUNT;
        let idx: Vec<Vec<usize>> = dims.iter().map(|&d| compact_indices(d, m)).collect();
        // Feature points (cached) and their compact descriptors.
        let fp_descs = ctx.per_shape("CompactBoFHKS feature points", shapes, |i, mesh, hash| {
            let s = shared_signatures(ctx, mesh, hash, p.k).map_err(|e| e.at(i))?;
            let h = to_f64(&s.hks);
            let key = format!(
                "compact-bof-fp-v1;mesh={hash};k={};m={m};ring={};min={}{}",
                p.k,
                p.ring,
                p.min_scales,
                crate::spectral_common::operator_key(ctx)
            );
            let fps: Vec<FeaturePoint> = ctx.cached("compact-bof-fp", &key, || {
                Ok(feature_points(mesh, &h, m, p))
            })?;
            Ok(idx
                .iter()
                .map(|ix| {
                    fps.iter()
                        .flat_map(|f| compact_descriptor(&h, m, f.vertex as usize, ix))
                        .map(|x| x as f32)
                        .collect::<Vec<f32>>()
                })
                .collect::<Vec<_>>())
        })?;
        let mut notes = Vec::new();
        let mut codebooks = Vec::new();
        for (w, &d) in dims.iter().enumerate() {
            let data: Vec<f32> = fp_descs.iter().flat_map(|f| f[w].iter().copied()).collect();
            let x = Features::new(data, d).map_err(|e| MethodError::Failed(e.to_string()))?;
            let v = p.vocabulary.min(x.rows());
            if v < p.vocabulary {
                notes.push(format!(
                    "only {} feature points in the database: vocabulary capped at {v}",
                    x.rows()
                ));
            }
            let km = ctx
                .one_step(&format!("CompactBoFHKS {d}D vocabulary"), || {
                    KMeans::fit(
                        &x,
                        &KMeansParams {
                            k: v,
                            restarts: p.restarts,
                            seed: ctx.seed,
                            ..KMeansParams::default()
                        },
                    )
                })
                .map_err(|e| MethodError::Failed(format!("CompactBoFHKS {d}D k-means: {e}")))?;
            codebooks.push(km.centroids);
        }
        let total_fp = fp_descs
            .iter()
            .map(|f| f.first().map_or(0, |v| v.len() / dims[0].max(1)))
            .sum::<usize>();
        notes.push(format!(
            "{total_fp} feature points over {} meshes",
            shapes.len()
        ));
        notes.extend(crate::spectral_common::operator_note(ctx));
        Ok(Model::new(
            self,
            wanted,
            ctx,
            shapes.hashes.clone(),
            notes,
            CompactModel { codebooks },
        ))
    }

    fn describe_stage(&self) -> String {
        "CompactBoFHKS quantisation".into()
    }

    /// Every vertex's compact HKS quantised against each run's vocabulary.
    fn describe(
        &self,
        model: &Model,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Description, MethodError> {
        let state: &CompactModel = model.state()?;
        let m = SIG_COUNT;
        let s = shared_signatures(ctx, mesh, hash, self.params.k)?;
        // Each row's norm once for all the runs.
        let norms = row_norms(&s.hks, m);
        run_dims(model.runs())
            .iter()
            .zip(&state.codebooks)
            .map(|(&d, book)| {
                let ix = compact_indices(d, m);
                let data = compact_rows(&s.hks, m, &norms, &ix);
                let x = Features::new(data, ix.len())
                    .map_err(|e| MethodError::Failed(e.to_string()))?;
                hard(book, &x, Norm::L1).map_err(|e| MethodError::Failed(e.to_string()))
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
        decode_state::<CompactModel>(bytes)
    }
}

/// The fitted part of CompactBoFHKS: one k-means vocabulary per run (in the model's run order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompactModel {
    /// The `v x d` word centroids of each run.
    pub codebooks: Vec<Features>,
}

/// The compact dimension of each run name (names checked by [`check_wanted`]).
fn run_dims(runs: &[String]) -> Vec<usize> {
    runs.iter()
        .filter_map(|w| RUNS.iter().position(|r| r == w).map(|i| DIMS[i]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x w` grid of vertices, two triangles per cell, with a pseudo-random HKS.
    fn grid(w: usize, m: usize) -> (TriMesh, Vec<f64>) {
        let mut pos = Vec::new();
        for y in 0..w {
            for x in 0..w {
                pos.push([x as f64, y as f64, 0.0]);
            }
        }
        let mut tris = Vec::new();
        for y in 0..w - 1 {
            for x in 0..w - 1 {
                let v = (y * w + x) as u32;
                let w32 = w as u32;
                tris.push([v, v + 1, v + w32]);
                tris.push([v + 1, v + w32 + 1, v + w32]);
            }
        }
        let mut state = 12345u64;
        let hks = (0..w * w * m)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                // Few distinct values, so that ties (which are not maxima) occur.
                ((state >> 33) % 7) as f64
            })
            .collect();
        (TriMesh::new(pos, tris).unwrap(), hks)
    }

    #[test]
    fn maxima_counts_match_the_scale_major_definition() {
        let m = 9;
        let (mesh, hks) = grid(9, m);
        let p = CompactParams {
            min_scales: 2,
            ..CompactParams::default()
        };
        // Reference: at each scale, a strict maximum over the 2-ring.
        let adj = one_rings(&mesh);
        let n = mesh.num_vertices();
        let mut count = vec![0u32; n];
        for j in 0..m {
            for (v, c) in count.iter_mut().enumerate() {
                let ring = k_ring(&adj, v, 2);
                if ring
                    .iter()
                    .all(|&u| hks[u as usize * m + j] < hks[v * m + j])
                {
                    *c += 1;
                }
            }
        }
        let fps = feature_points(&mesh, &hks, m, &p);
        assert!(fps.len() > 1, "too easy a case");
        for f in &fps {
            assert_eq!(f.scales, count[f.vertex as usize]);
            assert!(f.scales >= 2);
        }
    }

    #[test]
    fn compact_rows_equal_compact_descriptor_bit_for_bit() {
        let m = 100;
        let (_, h) = grid(5, m);
        let mut hks: Vec<f32> = h.iter().map(|&v| (0.1 + v * 0.37) as f32).collect();
        hks[3 * m..4 * m].iter_mut().for_each(|v| *v = 0.0);
        let h64 = to_f64(&hks);
        let norms = row_norms(&hks, m);
        for d in DIMS {
            let ix = compact_indices(d, m);
            let rows = compact_rows(&hks, m, &norms, &ix);
            let want: Vec<f32> = (0..25)
                .flat_map(|v| compact_descriptor(&h64, m, v, &ix))
                .map(|x| x as f32)
                .collect();
            assert_eq!(
                rows.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }
}
