//! SNU_1 and SNU_2 (Choi; SHREC'15 paper, section 5.1): the distribution of geodesic distances
//! between surface samples, after Smeets, Fabry, Hermans, Vandermeulen and Suetens, "Isometric
//! deformation modelling for object recognition" (CAIP 2009), whose geodesic distance matrix
//! (GDM) this run summarises by a histogram.
//!
//! Per mesh (paper 5.1, with the readings of `shared/methods/cards.md` card 9):
//! 1. `n = 1600` samples by farthest-point sampling of the vertices (all vertices when the mesh
//!    has fewer), seeded;
//! 2. all pairwise geodesic distances between them, by default by the heat method
//!    ([`GeodesicBackend::Heat`]: [`nonrigid_spectral::heat_geodesic`], Crane, Weischedel and
//!    Wardetzky 2013, `t = h^2`, the matrix symmetrised as `(D + D^T) / 2` since the heat method
//!    is not exactly symmetric), or by fast marching on the mesh
//!    ([`GeodesicBackend::FastMarching`], [`nonrigid_mesh::geodesic`]; graph Dijkstra would
//!    overestimate by up to ~10% on irregular meshes). With fast marching each pair comes from
//!    one of its two solves (the one earlier in the solver's sweep order, which lets the others
//!    stop early: [`GeodesicSolver::matrix`]) instead of the mean of both; the two differ by the
//!    scheme's asymmetry, well under its 1-2% error. Only the sample-to-sample distances are kept;
//! 3. the `n (n - 1) / 2` values `D_ij`, `i < j`, in a 200-bin histogram over `[0, max D]`,
//!    divided by the number of values so that it sums to 1. Normalising by the maximum makes the
//!    descriptor scale invariant.
//!
//! SNU_1 compares histograms by the Euclidean distance, SNU_2 by the correlation distance
//! `1 - Pearson r` (MATLAB `pdist(..., 'correlation')`), both from [`nonrigid_encode::distance`].
//!
//! Why the heat method is the default: it needs about 2.5x less CPU than fast marching, its
//! distances are within about 1% of fast marching's, both errors are well below the histogram's
//! bin width (0.5% of the maximum), and retrieval is as good (figures in `docs/benchmarks.md`).
//! `NONRIGID_SNU_GEODESIC=fmm` selects fast marching for the registry's family
//! ([`SnuParams::backend`]; the cache key and the run's parameters record which).
//!
//! Deviation: distances that are not finite (samples on different connected components, or an
//! unreferenced vertex) are left out of the histogram and counted in the run's notes, since no
//! geodesic joins them; the SHREC'15 meshes are single components, so this never happens there.
//! The fixed-range histogram is written here because the binning is part of the method's
//! definition (values at the maximum fall in the last bin).
//!
//! [`GeodesicSolver::matrix`]: nonrigid_mesh::geodesic::GeodesicSolver::matrix

use crate::family::{
    check_wanted, decode_state, Context, Description, Dissimilarity, Family, MethodError, Model,
    ModelState, ShapeSet,
};
use nonrigid_encode::distance::Distance;
use nonrigid_mesh::TriMesh;
use nonrigid_spectral::OperatorChoice;
use std::sync::Arc;

/// The runs this family produces.
pub const RUNS: [&str; 2] = ["SNU_1", "SNU_2"];

/// How SNU computes the geodesic distance matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GeodesicBackend {
    /// Fast marching ([`nonrigid_mesh::geodesic::GeodesicSolver::matrix`]), the more accurate.
    FastMarching,
    /// The heat method ([`nonrigid_spectral::heat_geodesic::HeatGeodesics`]), symmetrised; the
    /// default (2.5-2.7x less CPU at 10K vertices, retrieval as good).
    #[default]
    Heat,
}

impl GeodesicBackend {
    /// Short name used in the cache key and the run's parameters.
    pub fn name(self) -> &'static str {
        match self {
            GeodesicBackend::FastMarching => "fmm",
            GeodesicBackend::Heat => "heat",
        }
    }
}

/// Parameters of the SNU descriptor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnuParams {
    /// Farthest-point samples per mesh (all vertices when a mesh has fewer).
    pub samples: usize,
    /// Histogram bins over `[0, max distance]`.
    pub bins: usize,
    /// The geodesic solver.
    pub backend: GeodesicBackend,
}

impl Default for SnuParams {
    fn default() -> Self {
        SnuParams {
            samples: 1600,
            bins: 200,
            backend: GeodesicBackend::Heat,
        }
    }
}

/// A per-mesh SNU descriptor and how many sample pairs had no finite geodesic.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SnuDescriptor {
    /// The normalised histogram (sums to 1 unless no pair was finite).
    pub histogram: Vec<f32>,
    /// Sample pairs left out because their distance was not finite.
    pub unreachable_pairs: u64,
}

/// Counts `values` in `bins` equal bins over `[lo, hi]` (the last bin closed), skipping values
/// that are not finite or fall outside; returns the counts.
pub fn range_histogram(
    values: impl IntoIterator<Item = f64>,
    lo: f64,
    hi: f64,
    bins: usize,
) -> Vec<u64> {
    let mut h = vec![0u64; bins];
    if bins == 0 || hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        // A zero-width range: every in-range value goes into the first bin.
        for v in values {
            if v.is_finite() && bins > 0 && v >= lo && v <= hi {
                h[0] += 1;
            }
        }
        return h;
    }
    let scale = bins as f64 / (hi - lo);
    for v in values {
        if !v.is_finite() || v < lo || v > hi {
            continue;
        }
        let b = (((v - lo) * scale) as usize).min(bins - 1);
        h[b] += 1;
    }
    h
}

/// The SNU descriptor of one mesh: FPS samples, GDM by the chosen backend, normalised histogram.
///
/// Errors: fewer than 2 samples; with the heat backend, a mesh the heat operators reject
/// (an unreferenced vertex, no area).
pub fn snu_descriptor(
    mesh: &TriMesh,
    params: &SnuParams,
    seed: u64,
) -> Result<SnuDescriptor, MethodError> {
    snu_descriptor_on(mesh, params, OperatorChoice::Auto, seed)
}

/// [`snu_descriptor`] with the heat method on `operator`
/// ([`nonrigid_spectral::heat_geodesic::HeatGeodesics::with_operator`]; fast marching ignores it).
pub fn snu_descriptor_on(
    mesh: &TriMesh,
    params: &SnuParams,
    operator: OperatorChoice,
    seed: u64,
) -> Result<SnuDescriptor, MethodError> {
    let samples = nonrigid_mesh::sample::farthest_point_sampling(mesh, params.samples, seed);
    let n = samples.len();
    if n < 2 {
        return Err(MethodError::Failed(format!(
            "SNU needs at least 2 samples, the mesh gives {n}"
        )));
    }
    let d = match params.backend {
        GeodesicBackend::FastMarching => nonrigid_mesh::geodesic::geodesic_matrix(mesh, &samples),
        GeodesicBackend::Heat => {
            let pts: Vec<usize> = samples.iter().map(|&s| s as usize).collect();
            nonrigid_spectral::heat_geodesic::HeatGeodesics::with_operator(mesh, operator)
                .and_then(|h| h.symmetric_matrix(&pts))
                .map_err(|e| MethodError::Failed(format!("heat geodesics: {e}")))?
        }
    };
    Ok(histogram_of_gdm(&d, n, params.bins))
}

/// The normalised histogram of the upper triangle of the symmetrised `n x n` row-major GDM `d`.
pub fn histogram_of_gdm(d: &[f64], n: usize, bins: usize) -> SnuDescriptor {
    let pair = |i: usize, j: usize| 0.5 * (d[i * n + j] + d[j * n + i]);
    let upper = || (0..n).flat_map(move |i| (i + 1..n).map(move |j| (i, j)));
    let max = upper()
        .map(|(i, j)| pair(i, j))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let total = (n * n.saturating_sub(1) / 2) as u64;
    let counts = range_histogram(upper().map(|(i, j)| pair(i, j)), 0.0, max, bins);
    let finite: u64 = counts.iter().sum();
    let histogram = counts
        .iter()
        .map(|&c| {
            if finite > 0 {
                (c as f64 / finite as f64) as f32
            } else {
                0.0
            }
        })
        .collect();
    SnuDescriptor {
        histogram,
        unreachable_pairs: total - finite,
    }
}

/// SNU_1 and SNU_2, computed from one histogram per mesh.
#[derive(Debug, Clone, Default)]
pub struct Snu {
    /// The descriptor's parameters.
    pub params: SnuParams,
}

impl Family for Snu {
    fn id(&self) -> &'static str {
        "snu"
    }

    fn runs(&self) -> &'static [&'static str] {
        &RUNS
    }

    /// The intrinsic Delaunay operator: its heat distances raised SNU's FT by 0.06 to 0.09 on
    /// decimated and 250-vertex meshes, equal on clean ones (`docs/benchmarks.md`).
    fn default_operator(&self) -> crate::family::OperatorChoice {
        crate::family::OperatorChoice::IntrinsicDelaunay
    }

    fn params(&self) -> String {
        format!(
            "{} farthest-point samples (all vertices if fewer), {} geodesics, \
             {}-bin histogram over [0, max], sum 1; SNU_1 L2, SNU_2 1 - Pearson r",
            self.params.samples,
            match self.params.backend {
                GeodesicBackend::FastMarching => "fast-marching",
                GeodesicBackend::Heat => "heat-method",
            },
            self.params.bins
        )
    }

    fn fit(&self, _: &ShapeSet, wanted: &[&str], ctx: &Context) -> Result<Model, MethodError> {
        if self.params.backend == GeodesicBackend::Heat {
            return crate::spectral_common::stateless_spectral_model(self, wanted, ctx);
        }
        check_wanted(self, wanted)?;
        Ok(Model::stateless(self, wanted, ctx))
    }

    fn describe_stage(&self) -> String {
        "geodesic histograms".into()
    }

    fn describe(
        &self,
        model: &Model,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Description, MethodError> {
        let p = self.params;
        // Fast marching uses no Laplace-Beltrami operator: only the heat method's key names one.
        let (operator, operator_key) = match p.backend {
            GeodesicBackend::Heat => (ctx.operator, crate::spectral_common::operator_key(ctx)),
            GeodesicBackend::FastMarching => (OperatorChoice::Auto, String::new()),
        };
        let key = format!(
            "snu-v3;mesh={hash};samples={};bins={};seed={};geodesic={}{operator_key}",
            p.samples,
            p.bins,
            ctx.seed,
            p.backend.name()
        );
        let d: SnuDescriptor = ctx.cached("snu", &key, || {
            snu_descriptor_on(mesh, &p, operator, ctx.seed)
        })?;
        let mut warnings = Vec::new();
        if d.unreachable_pairs > 0 {
            warnings.push(
                "sample pairs with no finite geodesic (several components), left out of the \
                 histogram"
                    .to_string(),
            );
        }
        Ok(Description {
            descriptors: vec![d.histogram; model.runs().len()],
            warnings,
        })
    }

    fn dissimilarity(&self, model: &Model, run: &str) -> Result<Dissimilarity, MethodError> {
        model.run_index(run)?;
        let dist = self
            .standard_distance(model, run)
            .ok_or_else(|| MethodError::Failed(format!("family snu does not make run {run}")))?;
        Ok(Arc::new(move |a, b| dist.eval(a, b)))
    }

    fn standard_distance(&self, _: &Model, run: &str) -> Option<Distance> {
        match run {
            "SNU_1" => Some(Distance::L2),
            "SNU_2" => Some(Distance::Correlation),
            _ => None,
        }
    }

    fn decode_state(&self, bytes: &[u8]) -> Result<Arc<dyn ModelState>, MethodError> {
        decode_state::<()>(bytes)
    }
}

/// The SNU family; the environment variable `NONRIGID_SNU_GEODESIC=fmm` selects fast marching
/// instead of the heat method (for comparing the two on a benchmark with the `track` command; the
/// cache key and the run's parameters record the choice).
pub fn family() -> Option<Box<dyn Family>> {
    let mut params = SnuParams::default();
    if std::env::var("NONRIGID_SNU_GEODESIC").is_ok_and(|v| v == "fmm") {
        params.backend = GeodesicBackend::FastMarching;
    }
    Some(Box::new(Snu { params }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::cache::DiskCache;

    fn moved(m: &TriMesh) -> TriMesh {
        let (c, s) = (0.6f64, 0.8f64);
        let mut r = m.clone();
        for p in &mut r.positions {
            let [x, y, z] = *p;
            *p = [c * x - s * z + 2.0, y - 5.0, s * x + c * z + 1.0];
        }
        r
    }

    #[test]
    fn hand_worked_gdm_histogram() {
        // Three points with distances 1, 2, 4 (max 4) in 4 bins over [0, 4]: bins 1, 2, 3.
        let d = [0.0, 1.0, 2.0, 1.0, 0.0, 4.0, 2.0, 4.0, 0.0];
        let h = histogram_of_gdm(&d, 3, 4);
        let third = 1.0f32 / 3.0;
        assert_eq!(h.histogram, vec![0.0, third, third, third]);
        assert_eq!(h.unreachable_pairs, 0);
        // An unreachable pair is left out and counted.
        let d = [
            0.0,
            1.0,
            f64::INFINITY,
            1.0,
            0.0,
            2.0,
            f64::INFINITY,
            2.0,
            0.0,
        ];
        let h = histogram_of_gdm(&d, 3, 2);
        assert_eq!(h.histogram, vec![0.0, 1.0]);
        assert_eq!(h.unreachable_pairs, 1);
    }

    #[test]
    fn sums_to_one_and_rigid_invariant() {
        let m = nonrigid_mesh::primitives::torus(1.0, 0.35, 20, 10);
        let all = SnuParams {
            samples: 1600, // > 200 vertices: every vertex, so the samples follow the motion
            bins: 200,
            ..SnuParams::default()
        };
        let a = snu_descriptor(&m, &all, 3).unwrap();
        let b = snu_descriptor(&moved(&m), &all, 3).unwrap();
        let sum: f64 = a.histogram.iter().map(|&v| v as f64).sum();
        assert!((sum - 1.0).abs() < 1e-5, "sum {sum}");
        assert_eq!(a.histogram.len(), 200);
        // Same geodesics up to rounding: at most a few pairs cross a bin edge.
        assert!(Distance::L1.eval(&a.histogram, &b.histogram) < 1e-3);
        // With farthest-point subsampling, near-ties in the Euclidean order may pick other
        // (equally spread) samples after a rigid motion; the histograms stay much closer than
        // those of another shape.
        let fps = SnuParams {
            samples: 120,
            bins: 200,
            ..SnuParams::default()
        };
        let a = snu_descriptor(&m, &fps, 3).unwrap();
        let b = snu_descriptor(&moved(&m), &fps, 3).unwrap();
        let thin = nonrigid_mesh::primitives::torus(1.0, 0.12, 30, 8);
        let c = snu_descriptor(&thin, &fps, 3).unwrap();
        let same = Distance::L2.eval(&a.histogram, &b.histogram);
        let other = Distance::L2.eval(&a.histogram, &c.histogram);
        assert!(same < 0.25 * other, "moved {same} vs other shape {other}");
    }

    #[test]
    fn small_mesh_uses_all_vertices_and_family_makes_both_runs() {
        let m = nonrigid_mesh::primitives::icosphere(1); // 42 vertices < 1600
        let d = snu_descriptor(&m, &SnuParams::default(), 0).unwrap();
        assert_eq!(d.unreachable_pairs, 0);
        let shapes = ShapeSet::new(vec![m.clone(), moved(&m)]);
        let cache = DiskCache::disabled();
        let ctx = Context::plain(&cache, 0);
        let r = Snu::default().compute(&shapes, &RUNS, &ctx).unwrap();
        assert_eq!(r.len(), 2);
        let m1 = r[0].matrix();
        let m2 = r[1].matrix();
        assert!(m1[1] < 1e-3 && m2[1] < 1e-3, "{} {}", m1[1], m2[1]);
        assert_eq!(m1[0], 0.0);
    }

    #[test]
    fn heat_backend_close_to_fast_marching() {
        // Same samples, two solvers: the histograms differ only by the solvers' O(h) errors,
        // well under the difference to another shape (0.057 vs 0.150 in L1 when written); the
        // heat histogram sums to 1 and is rigid invariant.
        let m = nonrigid_mesh::primitives::torus(1.0, 0.35, 72, 24);
        let fmm = SnuParams {
            samples: 200,
            bins: 20, // coarse bins: 1,000 pairs a bin, so sampling noise is small
            backend: GeodesicBackend::FastMarching,
        };
        let heat = SnuParams {
            backend: GeodesicBackend::Heat,
            ..fmm
        };
        let a = snu_descriptor(&m, &fmm, 3).unwrap();
        let b = snu_descriptor(&m, &heat, 3).unwrap();
        let sum: f64 = b.histogram.iter().map(|&v| v as f64).sum();
        assert!((sum - 1.0).abs() < 1e-5, "sum {sum}");
        assert_eq!(b.unreachable_pairs, 0);
        let sphere = nonrigid_mesh::primitives::icosphere(4);
        let c = snu_descriptor(&sphere, &heat, 3).unwrap();
        let solvers = Distance::L1.eval(&a.histogram, &b.histogram);
        let shapes = Distance::L1.eval(&b.histogram, &c.histogram);
        assert!(
            solvers < 0.1 && solvers < 0.5 * shapes,
            "fmm vs heat {solvers}, other shape {shapes}"
        );
        let all = SnuParams {
            samples: 100_000,
            ..heat
        };
        let small = nonrigid_mesh::primitives::torus(1.0, 0.35, 20, 10);
        let d = snu_descriptor(&small, &all, 0).unwrap();
        let e = snu_descriptor(&moved(&small), &all, 0).unwrap();
        assert!(Distance::L1.eval(&d.histogram, &e.histogram) < 1e-3);
        // The backend shows in the parameters (and so in the report).
        let f = Snu { params: heat };
        assert!(f.params().contains("heat-method"));
    }
}
