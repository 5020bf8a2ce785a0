//! SPH_SparseCoding_256, SPH_SparseCoding_1024, SPH_SPEM_VLAD_32 and SPH_SPEM_VLAD_64 (Guler,
//! Tari and Unal; SHREC'15 paper, section 5.5; screened Poisson hyperfields of Guler, Tari and
//! Unal 2014, SIAM J. Imaging Sciences 7(4), cited \[GTU14\]), following card 4 of
//! `shared/methods/cards.md`.
//!
//! **What is computed.**
//! 1. *Lattice* \[seed: "a fixed volume of 250,000 voxels"\]: the interior of the mesh as a
//!    6-connected lattice of about [`SphParams::interior_cells`] = 250,000 cells
//!    ([`nonrigid_volume::interior_lattice`]: the voxel side `cbrt(V / 250,000)`, corrected until
//!    the count is within 2%). We read the figure as the card does, the interior scaled to that
//!    many voxels rather than a fixed total grid: then every shape gets the same resolution
//!    whatever its pose or bounding box, and `rho` in voxels means the same on every shape
//!    (scale invariance). Inside/outside by the winding number, so a mesh with small holes is
//!    still described (with a warning).
//! 2. *Field* \[seed eq. 7\]: `Delta v - v / rho^2 = 0` inside, `v = 1` on the boundary, for
//!    [`SphParams::rho_count`] = 32 radii log-spaced from 1 to 64 voxels \[guess: the card's
//!    32 to 64 values from about a voxel to the largest inscribed radius; the ball of 250,000
//!    voxels has radius 39, and a fixed set (rather than one per shape) keeps the `rho`-curves
//!    comparable between shapes, which the sparse-coding branch needs\]. Solved by conjugate
//!    gradients in `f32` with Galerkin warm starts from the previous radii
//!    ([`nonrigid_volume::poisson`], which also says why not multigrid), to a relative residual
//!    of 1e-4 (an RMS error below 1e-4 in `v`).
//! 3. `Y` \[seed eq. 8\]: `cells x 32`, row `x` the `rho`-curve of cell `x`, values in `[0, 1]`.
//! 4. *SPEM* \[seed 5.5.1\]: the 6 leading eigenvectors `Phi` of `Y^T Y` (uncentred, as the
//!    formula is written), per shape; the maps `P = Y Phi` (`cells x 6`). Sign rule \[guess,
//!    refined\]: in the field each `Phi_j` is first signed so that its inner product with the
//!    Legendre polynomial `L_{j-1}` over the radii (`t` from -1 at the smallest to 1 at the
//!    largest) is positive: for `j = 1` that is the card's `sum Phi_1 >= 0` (`Phi_1` is positive
//!    anyway, by Perron-Frobenius, as `Y >= 0`), and the first eigenvectors of smooth curves
//!    look like orthogonal polynomials with `j - 1` sign changes, where a plain sum is near zero
//!    for `j >= 2` and flips at random. That rule is clear for the first four axes but not the
//!    last ones (margins measured 0.94, 0.91, 0.83, 0.53, 0.23, 0.01 on a torus), so the fit
//!    adds a database reference: for each `j` the normalised sum of every shape's `Phi_j`, signs
//!    aligned to it (four refinements from the Legendre-signed sum; its own sign by the
//!    Legendre rule). Describing any mesh negates map `j` when `Phi_j . R_j < 0`; a mesh whose
//!    smallest `|Phi_j . R_j|` is under 0.3 gets a warning.
//! 5. *VLAD* \[seed eq. 9\]: k-means codebooks of k = 32 and 64 centres in R^6 fitted on 200,000
//!    SPEM vectors sampled evenly over the database's shapes \[guess\]. Each map is first
//!    divided by its standard deviation over that sample (kept in the model,
//!    [`SphModel::spem_scales`]) \[guess\]: the maps' spreads fall by two orders of magnitude
//!    from the first three to the sixth, so unscaled, k-means and the L1 distance see little but
//!    the first three, and VLAD_64's DCG on the 50 x 24 benchmark is 0.975 against 0.990 scaled
//!    (`docs/benchmarks.md`). Every cell hard-assigned;
//!    residual sums concatenated (192-D, 384-D); L2-normalised, then signed square root (the
//!    paper's order as written; [`nonrigid_encode::vlad`]).
//! 6. *Sparse coding* \[seed eq. 10\]: dictionaries of 256 and 1024 unit atoms in R^32 learned
//!    (Mairal et al.'s online algorithm, [`nonrigid_encode::sparse`]) on 100,000 `rho`-curves
//!    sampled evenly over the shapes; elastic net with `lambda1 = 1.0`, `lambda2 = 0.01`, codes
//!    unconstrained in sign \[guess; the paper gives neither weight\]. The card's guess
//!    `lambda1 = 0.15` codes each curve with many weak atoms; SC_256's DCG on the 50 x 24
//!    benchmark rose with `lambda1` from 0.05 to 1.0 and stayed level to 2.5
//!    (`docs/benchmarks.md`). On these non-negative curves the codes come out non-negative
//!    anyway (a `positive_codes` constraint changes nothing), so the pooled code is the
//!    histogram the paper describes. Solved exactly (semismooth Newton on the
//!    dual, [`nonrigid_encode::sparse::solve_dual`]: cyclic coordinate descent stops at its
//!    sweep cap on so coherent a dictionary). Each shape codes
//!    [`SphParams::coded_cells`] = 4,096 of its cells, mean-pooled, signed square root. The
//!    paper pools every voxel; coding all 250,000 cells against 1024 atoms costs about a minute
//!    per shape, so the 4,096 stand in for all of them as a stratified sample
//!    ([`stratified_cells`]: spread evenly over the plane of the first two SPEM maps, offset
//!    seeded by the mesh's content hash). Drawn independently instead, the sample's noise is
//!    what separates many shapes: halving an independent sample costs SC_256 about 0.012 DCG
//!    on the 50 x 24 benchmark, halving a stratified one nothing measurable
//!    (`docs/benchmarks.md`).
//! 7. L1 distance \[seed\].
//!
//! **Caching.** One cached field per mesh (kind `sph-field`; keyed by content hash, the field's
//! parameters and the seed of the cell sample) holds what all four runs need: the SPEM maps of
//! every cell (`cells x 6` f32, 6 MB at 250,000 cells), the 4,096 sampled `rho`-curves and the
//! solver's report. The codebooks and dictionaries are the fitted model (each also cached under
//! a digest of the database, so a killed fit resumes), and each shape's pooled sparse code is
//! cached per dictionary. The four runs never compute a field twice.

use crate::family::{
    check_wanted, decode_state, Context, Description, Dissimilarity, Family, MethodError, Model,
    ModelState, ShapeSet,
};
use crate::sv_lsf::{pick, shape_seed};
use nonrigid_encode::distance::Distance;
use nonrigid_encode::kmeans::{KMeans, KMeansParams};
use nonrigid_encode::normalize::power;
use nonrigid_encode::sparse::{pool_mean, DictParams, Dictionary, SparseParams};
use nonrigid_encode::vlad::{self, VladParams};
use nonrigid_encode::Features;
use nonrigid_mesh::topology::Topology;
use nonrigid_mesh::TriMesh;
use nonrigid_volume::poisson::log_spaced;
use nonrigid_volume::{hyperfield, interior_lattice, CgParams, WarmStart};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// SPH_SparseCoding_256.
pub const RUN_SC_256: &str = "SPH_SparseCoding_256";
/// SPH_SparseCoding_1024.
pub const RUN_SC_1024: &str = "SPH_SparseCoding_1024";
/// SPH_SPEM_VLAD_32.
pub const RUN_VLAD_32: &str = "SPH_SPEM_VLAD_32";
/// SPH_SPEM_VLAD_64.
pub const RUN_VLAD_64: &str = "SPH_SPEM_VLAD_64";
/// The runs, in descriptor order.
pub const RUNS: [&str; 4] = [RUN_SC_256, RUN_SC_1024, RUN_VLAD_32, RUN_VLAD_64];

/// Every parameter of the four runs; [`Default`] is the module doc's setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SphParams {
    /// Interior cells the lattice aims at (250,000).
    pub interior_cells: usize,
    /// Relative miss of that count accepted (0.02).
    pub cell_tolerance: f64,
    /// Number of screening radii (32).
    pub rho_count: usize,
    /// Smallest radius, in voxels (1).
    pub rho_min: f64,
    /// Largest radius, in voxels (64).
    pub rho_max: f64,
    /// Relative residual at which conjugate gradients stop (1e-4).
    pub cg_tolerance: f64,
    /// Iteration cap per radius.
    pub cg_max_iterations: usize,
    /// SPEM maps kept (6).
    pub spem_maps: usize,
    /// Centres of the two VLAD runs (32, 64).
    pub vlad_k: [usize; 2],
    /// SPEM vectors the k-means codebooks are fitted on, over the whole database (200,000).
    pub vlad_samples: usize,
    /// Lloyd iterations of the codebooks.
    pub kmeans_iterations: usize,
    /// Atoms of the two sparse-coding runs (256, 1024).
    pub atoms: [usize; 2],
    /// `rho`-curves the dictionaries are learned on, over the whole database (100,000).
    pub dict_samples: usize,
    /// Mini-batches of the dictionary learning.
    pub dict_iterations: usize,
    /// Curves per mini-batch.
    pub dict_batch: usize,
    /// `lambda1` of the elastic net (1.0).
    pub lambda1: f64,
    /// `lambda2` of the elastic net (0.01).
    pub lambda2: f64,
    /// Codes constrained to be non-negative, in learning and coding (false).
    pub positive_codes: bool,
    /// Cells of each shape whose curves are sparse-coded and pooled (4,096).
    pub coded_cells: usize,
    /// Coordinate-descent sweeps per code, at most (200).
    pub coding_sweeps: usize,
    /// A code stops when no coefficient moves by more than this in a sweep (1e-6; the
    /// descriptor is a mean of thousands of codes, so finer codes change nothing visible).
    pub coding_tolerance: f64,
}

impl Default for SphParams {
    fn default() -> Self {
        SphParams {
            interior_cells: 250_000,
            cell_tolerance: 0.02,
            rho_count: 32,
            rho_min: 1.0,
            rho_max: 64.0,
            cg_tolerance: 1e-4,
            cg_max_iterations: 5000,
            spem_maps: 6,
            vlad_k: [32, 64],
            vlad_samples: 200_000,
            kmeans_iterations: 100,
            atoms: [256, 1024],
            dict_samples: 100_000,
            dict_iterations: 300,
            dict_batch: 512,
            lambda1: 1.0,
            lambda2: 0.01,
            positive_codes: false,
            coded_cells: 4096,
            coding_sweeps: 200,
            coding_tolerance: 1e-6,
        }
    }
}

impl SphParams {
    /// Small lattices and codebooks (4,000 cells, 12 radii, 4 / 8 centres, 8 / 16 atoms), for tests
    /// whose properties do not depend on the size.
    pub fn small() -> SphParams {
        SphParams {
            interior_cells: 4000,
            rho_count: 12,
            rho_min: 0.7,
            rho_max: 16.0,
            vlad_k: [4, 8],
            vlad_samples: 3000,
            kmeans_iterations: 30,
            atoms: [8, 16],
            dict_samples: 1500,
            dict_iterations: 20,
            dict_batch: 64,
            coded_cells: 300,
            ..SphParams::default()
        }
    }

    /// The screening radii, in voxels, ascending.
    pub fn rhos(&self) -> Vec<f64> {
        log_spaced(self.rho_min, self.rho_max, self.rho_count)
    }

    fn check(&self) -> Result<(), MethodError> {
        let bad = |what: &str| Err(MethodError::Failed(format!("SPH parameters: {what}")));
        if self.interior_cells == 0 {
            return bad("interior_cells must be positive");
        }
        if self.rho_count == 0 || !(self.rho_min > 0.0 && self.rho_max >= self.rho_min) {
            return bad("need rho_count >= 1 and 0 < rho_min <= rho_max");
        }
        if self.spem_maps == 0 || self.spem_maps > self.rho_count {
            return bad("spem_maps must be between 1 and rho_count");
        }
        if self.coded_cells == 0 {
            return bad("coded_cells must be positive");
        }
        Ok(())
    }

    /// The elastic-net problem of coding and learning.
    pub fn coding(&self) -> SparseParams {
        SparseParams {
            lambda1: self.lambda1,
            lambda2: self.lambda2,
            positive: self.positive_codes,
            max_sweeps: self.coding_sweeps,
            tol: self.coding_tolerance,
        }
    }
}

/// What one mesh's field gives the four runs (cached per mesh).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SphField {
    /// Interior cells of the lattice.
    pub cells: usize,
    /// Voxel side of the lattice (mesh units).
    pub side: f64,
    /// Interior cell counts of the voxelisations tried.
    pub attempts: Vec<usize>,
    /// The leading eigenvalues of `Y^T Y`, descending.
    pub eigenvalues: Vec<f64>,
    /// The SPEM axes `Phi`, `maps` columns of `rho_count` values each (axis `j` at
    /// `j * rho_count`), signs fixed by the Legendre rule.
    pub axes: Vec<f64>,
    /// `|Phi_j . L_{j-1}| / |L_{j-1}|` for each axis (how clear its sign was).
    pub sign_margins: Vec<f64>,
    /// The SPEM maps `P = Y Phi`, row-major `cells x maps`.
    pub spem: Vec<f32>,
    /// The sampled `rho`-curves, row-major `coded_cells x rho_count` (fewer rows when the
    /// lattice has fewer cells).
    pub curves: Vec<f32>,
    /// Conjugate-gradient iterations per radius.
    pub cg_iterations: Vec<usize>,
    /// Radii whose solve stopped short of the tolerance.
    pub unconverged: usize,
    /// Boundary edges of the mesh (0 when closed).
    pub boundary_edges: usize,
}

/// Legendre polynomials `L_0..L_{count-1}` at `m` points `t` evenly spread over `[-1, 1]`.
fn legendre(count: usize, m: usize) -> Vec<Vec<f64>> {
    let t: Vec<f64> = (0..m)
        .map(|i| {
            if m == 1 {
                0.0
            } else {
                -1.0 + 2.0 * i as f64 / (m - 1) as f64
            }
        })
        .collect();
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(count);
    for j in 0..count {
        let row = match j {
            0 => vec![1.0; m],
            1 => t.clone(),
            _ => {
                let (a, b) = (&out[j - 1], &out[j - 2]);
                let n = (j - 1) as f64;
                (0..m)
                    .map(|i| ((2.0 * n + 1.0) * t[i] * a[i] - n * b[i]) / (n + 1.0))
                    .collect()
            }
        };
        out.push(row);
    }
    out
}

/// SPEM's result: the eigenvalues, the axes (one row of `m` per map) and the sign margins.
pub type SpemAxes = (Vec<f64>, Vec<f64>, Vec<f64>);

/// The SPEM axes of `y` (`rows x m`, row-major): the `maps` leading eigenvectors of `Y^T Y`
/// with their eigenvalues and sign margins (module doc, step 4).
#[allow(clippy::needless_range_loop)] // `j` indexes the map, its Legendre reference and its column
pub fn spem_axes(y: &[f32], m: usize, maps: usize) -> Result<SpemAxes, MethodError> {
    if m == 0 || maps == 0 || maps > m || !y.len().is_multiple_of(m) {
        return Err(MethodError::Failed(format!(
            "SPEM of {} values in rows of {m} with {maps} maps",
            y.len()
        )));
    }
    let mut c = vec![0.0f64; m * m];
    for row in y.chunks_exact(m) {
        for a in 0..m {
            let ra = row[a] as f64;
            if ra == 0.0 {
                continue;
            }
            for b in a..m {
                c[a * m + b] += ra * row[b] as f64;
            }
        }
    }
    let cm = faer::Mat::<f64>::from_fn(
        m,
        m,
        |i, j| if i <= j { c[i * m + j] } else { c[j * m + i] },
    );
    // Checked by its residuals (faer's dense solver can return a wrong decomposition under
    // concurrent load; see `nonrigid_encode::pca::sym_eigen`).
    let (s, u) = nonrigid_encode::pca::sym_eigen(&cm, "SPEM")
        .map_err(|e| MethodError::Failed(format!("SPEM eigendecomposition: {e}")))?;
    let legendre = legendre(maps, m);
    let mut values = Vec::with_capacity(maps);
    let mut axes = Vec::with_capacity(maps * m);
    let mut margins = Vec::with_capacity(maps);
    for j in 0..maps {
        // Ascending order: the leading ones are last.
        let col = m - 1 - j;
        let mut phi: Vec<f64> = (0..m).map(|i| u[(i, col)]).collect();
        let l = &legendre[j];
        let l_norm = l.iter().map(|v| v * v).sum::<f64>().sqrt();
        let proj: f64 = phi.iter().zip(l).map(|(a, b)| a * b).sum::<f64>() / l_norm;
        if proj < 0.0 {
            phi.iter_mut().for_each(|v| *v = -*v);
        }
        if !(s[col].is_finite() && phi.iter().all(|v| v.is_finite())) {
            return Err(MethodError::Failed(
                "SPEM eigendecomposition is not finite".into(),
            ));
        }
        values.push(s[col]);
        margins.push(proj.abs());
        axes.extend(phi);
    }
    Ok((values, axes, margins))
}

/// The field of `mesh` and what the four runs keep of it (module doc, steps 1 to 4), with the
/// cell sample drawn by `seed`.
pub fn sph_field(mesh: &TriMesh, p: &SphParams, seed: u64) -> Result<SphField, MethodError> {
    p.check()?;
    if let Some(v) = mesh
        .positions
        .iter()
        .position(|q| q.iter().any(|c| !c.is_finite()))
    {
        return Err(MethodError::Failed(format!(
            "vertex {v} has a non-finite coordinate"
        )));
    }
    let failed = |e: nonrigid_volume::VolumeError| MethodError::Failed(e.to_string());
    let (lattice, report) =
        interior_lattice(mesh, p.interior_cells, p.cell_tolerance).map_err(failed)?;
    let rhos = p.rhos();
    let m = rhos.len();
    let field = hyperfield(
        &lattice,
        &rhos,
        &CgParams {
            tolerance: p.cg_tolerance,
            max_iterations: p.cg_max_iterations,
        },
        WarmStart::Projected,
    )
    .map_err(failed)?;
    let (eigenvalues, axes, sign_margins) = spem_axes(&field.values, m, p.spem_maps)?;
    let maps = p.spem_maps;
    let mut spem = vec![0.0f32; lattice.len() * maps];
    for (row, out) in field
        .values
        .chunks_exact(m)
        .zip(spem.chunks_exact_mut(maps))
    {
        for (j, o) in out.iter_mut().enumerate() {
            let phi = &axes[j * m..(j + 1) * m];
            *o = row
                .iter()
                .zip(phi)
                .map(|(&y, &f)| y as f64 * f)
                .sum::<f64>() as f32;
        }
    }
    let mut curves = Vec::with_capacity(p.coded_cells.min(lattice.len()) * m);
    for c in stratified_cells(&spem, maps, p.coded_cells, seed ^ 0x5e3d) {
        curves.extend_from_slice(field.row(c));
    }
    Ok(SphField {
        cells: lattice.len(),
        side: lattice.side,
        attempts: report.attempts,
        eigenvalues,
        axes,
        sign_margins,
        spem,
        curves,
        cg_iterations: field.reports.iter().map(|r| r.iterations).collect(),
        unconverged: field.reports.iter().filter(|r| !r.converged).count(),
        boundary_edges: Topology::new(mesh).boundary_edges().len(),
    })
}

/// `count` of the cells whose SPEM maps are `spem` (rows of `maps`), spread evenly over the
/// cells' distribution in the plane of the first two maps (all cells when `count` covers them),
/// ascending: the cells ordered by a boustrophedon over that plane (sorted by the first map into
/// bands of `ceil(sqrt(cells))`, each band by the second map, alternating direction; ties by
/// index), then every `cells / count`-th of that order from an offset drawn by `seed`
/// (systematic sampling). The codes' mean over such a sample has far less sampling noise than over
/// cells drawn independently, because neighbours in that order have nearly the same curve.
pub fn stratified_cells(spem: &[f32], maps: usize, count: usize, seed: u64) -> Vec<usize> {
    let n = spem.len().checked_div(maps).unwrap_or(0);
    if count >= n {
        return (0..n).collect();
    }
    let coord = |c: usize, j: usize| spem[c * maps + j.min(maps - 1)];
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| coord(a, 0).total_cmp(&coord(b, 0)).then(a.cmp(&b)));
    let band = ((n as f64).sqrt().ceil() as usize).max(1);
    for (i, chunk) in order.chunks_mut(band).enumerate() {
        chunk.sort_by(|&a, &b| coord(a, 1).total_cmp(&coord(b, 1)).then(a.cmp(&b)));
        if i % 2 == 1 {
            chunk.reverse();
        }
    }
    let offset: f64 =
        rand::Rng::random(&mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed));
    let step = n as f64 / count as f64;
    let mut picked: Vec<usize> = (0..count)
        .map(|i| order[(((i as f64 + offset) * step) as usize).min(n - 1)])
        .collect();
    picked.sort_unstable();
    picked
}

/// The fitted part: one k-means codebook per VLAD run, one dictionary per sparse-coding run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SphModel {
    /// Key of the fits in the cache (parameters, seed, database digest); also keys each
    /// shape's cached sparse codes.
    pub fit_key: String,
    /// `(k, centres)` of the fitted VLAD runs.
    pub codebooks: Vec<(usize, Features)>,
    /// `(atoms, dictionary)` of the fitted sparse-coding runs.
    pub dictionaries: Vec<(usize, Dictionary)>,
    /// The database's reference SPEM axes (`maps x rho_count`, unit rows): a shape's map `j`
    /// is negated when its axis points away from reference `j` (module doc, step 4).
    pub reference_axes: Vec<f64>,
    /// The standard deviation of each SPEM map over the codebooks' sample: every map is divided
    /// by it before k-means and VLAD (module doc, step 5); empty when no VLAD run was fitted.
    pub spem_scales: Vec<f64>,
}

/// The standard deviation of each of the `maps` columns of `x` (rows of `maps`), at least
/// `1e-12` so a constant map divides safely.
pub fn column_scales(x: &[f32], maps: usize) -> Vec<f64> {
    let rows = x.len().checked_div(maps).unwrap_or(0);
    (0..maps)
        .map(|j| {
            let col = || x.iter().skip(j).step_by(maps).take(rows).map(|&v| v as f64);
            let mean = col().sum::<f64>() / rows.max(1) as f64;
            let var = col().map(|v| (v - mean).powi(2)).sum::<f64>() / rows.max(1) as f64;
            var.sqrt().max(1e-12)
        })
        .collect()
}

/// Divides map `j` of every row of `x` (rows of `scales.len()`) by `scales[j]`.
pub fn scale_maps(x: &mut [f32], scales: &[f64]) {
    if scales.is_empty() {
        return;
    }
    for row in x.chunks_exact_mut(scales.len()) {
        row.iter_mut()
            .zip(scales)
            .for_each(|(v, s)| *v = (*v as f64 / s) as f32);
    }
}

/// The SPEM maps of `field` as VLAD sees them: map `j` negated when its axis points away from
/// reference axis `j` ([`align_signs`]; rows of `m` radii), then divided by `scales[j]` (left
/// unscaled when `scales` is empty), in one pass.
pub fn aligned_maps(field: &SphField, reference: &[f64], scales: &[f64], m: usize) -> Vec<f32> {
    let (signs, _) = align_signs(&field.axes, reference, m);
    let mut maps = field.spem.clone();
    for row in maps.chunks_exact_mut(signs.len().max(1)) {
        for (j, (v, s)) in row.iter_mut().zip(&signs).enumerate() {
            *v *= s;
            if let Some(&scale) = scales.get(j) {
                *v = (*v as f64 / scale) as f32;
            }
        }
    }
    maps
}

/// The signs (+1 or -1) that turn `axes` (`maps x m`) towards `reference`, and the smallest
/// `|axis . reference|` (how clear the signs were).
pub fn align_signs(axes: &[f64], reference: &[f64], m: usize) -> (Vec<f32>, f64) {
    let mut margin = f64::INFINITY;
    let signs = axes
        .chunks_exact(m)
        .zip(reference.chunks_exact(m))
        .map(|(a, r)| {
            let d: f64 = a.iter().zip(r).map(|(x, y)| x * y).sum();
            margin = margin.min(d.abs());
            if d < 0.0 {
                -1.0
            } else {
                1.0
            }
        })
        .collect();
    (signs, margin)
}

/// The reference axes of a database from every shape's axes (`maps x m` each): for each map,
/// the normalised sum of the shapes' axes with signs aligned to it, refined a few times from the
/// Legendre-signed mean; its own sign then follows the Legendre rule.
pub fn reference_axes(all: &[Vec<f64>], m: usize, maps: usize) -> Vec<f64> {
    let legendre = legendre(maps, m);
    let mut out = Vec::with_capacity(maps * m);
    for j in 0..maps {
        let axis = |s: &Vec<f64>| s[j * m..(j + 1) * m].to_vec();
        let mut r = vec![0.0f64; m];
        for s in all {
            r.iter_mut().zip(axis(s)).for_each(|(a, b)| *a += b);
        }
        for _ in 0..4 {
            let mut next = vec![0.0f64; m];
            for s in all {
                let a = axis(s);
                let d: f64 = a.iter().zip(&r).map(|(x, y)| x * y).sum();
                let sign = if d < 0.0 { -1.0 } else { 1.0 };
                next.iter_mut().zip(&a).for_each(|(n, v)| *n += sign * v);
            }
            r = next;
        }
        let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > 0.0 {
            r.iter_mut().for_each(|v| *v /= norm);
        }
        let proj: f64 = r.iter().zip(&legendre[j]).map(|(a, b)| a * b).sum();
        if proj < 0.0 {
            r.iter_mut().for_each(|v| *v = -*v);
        }
        out.extend(r);
    }
    out
}

/// The SPH family: one field per mesh, four encodings.
#[derive(Debug, Clone, Default)]
pub struct Sph {
    /// The parameters.
    pub params: SphParams,
}

fn encode_failed(stage: &'static str) -> impl Fn(nonrigid_encode::EncodeError) -> MethodError {
    move |e| MethodError::Failed(format!("SPH {stage}: {e}"))
}

/// What a run encodes with: a VLAD codebook of `k` or a dictionary of `atoms`.
enum Encoding {
    Vlad(usize),
    Sparse(usize),
}

impl Sph {
    fn encoding(&self, run: &str) -> Result<Encoding, MethodError> {
        let p = &self.params;
        match run {
            RUN_SC_256 => Ok(Encoding::Sparse(p.atoms[0])),
            RUN_SC_1024 => Ok(Encoding::Sparse(p.atoms[1])),
            RUN_VLAD_32 => Ok(Encoding::Vlad(p.vlad_k[0])),
            RUN_VLAD_64 => Ok(Encoding::Vlad(p.vlad_k[1])),
            _ => Err(MethodError::Failed(format!(
                "family sph does not make run {run}"
            ))),
        }
    }

    /// The cached field of one mesh.
    pub fn field(
        &self,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<SphField, MethodError> {
        let p = &self.params;
        let key = format!(
            "sph-field-v2;mesh={hash};cells={};tol={};rhos={}x[{},{}];cg={};maps={};coded={};seed={}",
            p.interior_cells,
            p.cell_tolerance,
            p.rho_count,
            p.rho_min,
            p.rho_max,
            p.cg_tolerance,
            p.spem_maps,
            p.coded_cells,
            ctx.seed
        );
        ctx.cached("sph-field", &key, || {
            sph_field(mesh, p, shape_seed(ctx.seed, hash))
        })
    }

    /// The descriptor of `run` from a field.
    fn encode(
        &self,
        model: &SphModel,
        run: &str,
        field: &SphField,
        hash: &str,
        ctx: &Context,
    ) -> Result<Vec<f32>, MethodError> {
        let p = &self.params;
        match self.encoding(run)? {
            Encoding::Vlad(k) => {
                let centres = model
                    .codebooks
                    .iter()
                    .find(|(kk, _)| *kk == k)
                    .map(|(_, c)| c)
                    .ok_or_else(|| {
                        MethodError::Failed(format!("the SPH model has no {k}-centre codebook"))
                    })?;
                if model.spem_scales.len() != p.spem_maps {
                    return Err(MethodError::Failed(format!(
                        "the SPH model has {} map scales for {} maps",
                        model.spem_scales.len(),
                        p.spem_maps
                    )));
                }
                let maps = aligned_maps(
                    field,
                    &model.reference_axes,
                    &model.spem_scales,
                    p.rho_count,
                );
                let x = Features::new(maps, p.spem_maps).map_err(encode_failed("SPEM maps"))?;
                vlad::encode(
                    centres,
                    &x,
                    &VladParams {
                        power: Some(0.5),
                        l2: true,
                        l2_first: true,
                    },
                )
                .map_err(encode_failed("VLAD"))
            }
            Encoding::Sparse(atoms) => {
                let dict = model
                    .dictionaries
                    .iter()
                    .find(|(a, _)| *a == atoms)
                    .map(|(_, d)| d)
                    .ok_or_else(|| {
                        MethodError::Failed(format!("the SPH model has no {atoms}-atom dictionary"))
                    })?;
                let key = format!("{hash};{};atoms={atoms}", model.fit_key);
                ctx.cached("sph-code", &key, || {
                    let x = Features::new(field.curves.clone(), p.rho_count)
                        .map_err(encode_failed("curves"))?;
                    let codes = dict
                        .encode(&x, &p.coding())
                        .map_err(encode_failed("sparse codes"))?;
                    let mut pooled = pool_mean(&codes);
                    power(&mut pooled, 0.5);
                    Ok(pooled)
                })
            }
        }
    }
}

impl Family for Sph {
    fn id(&self) -> &'static str {
        "sph"
    }

    fn runs(&self) -> &'static [&'static str] {
        &RUNS
    }

    /// 2 since the SPEM maps are scaled by their spreads (`SphModel::spem_scales`).
    fn model_version(&self) -> u32 {
        2
    }

    fn params(&self) -> String {
        let p = &self.params;
        format!(
            "{} interior cells (within {}), {} rho log-spaced {}..{} voxels, CG to {:e} with \
             Galerkin warm starts; SPEM {} maps (Legendre + database-reference signs); VLAD k = {:?} on {} SPEM \
             vectors, each map scaled by its spread, L2 then signed sqrt; dictionaries {:?} atoms on {} curves ({} batches of \
             {}), lambda1 = {}, lambda2 = {}, {} coded cells per shape (stratified), mean-pooled, signed sqrt; L1",
            p.interior_cells,
            p.cell_tolerance,
            p.rho_count,
            p.rho_min,
            p.rho_max,
            p.cg_tolerance,
            p.spem_maps,
            p.vlad_k,
            p.vlad_samples,
            p.atoms,
            p.dict_samples,
            p.dict_iterations,
            p.dict_batch,
            p.lambda1,
            p.lambda2,
            p.coded_cells
        )
    }

    fn fit(&self, shapes: &ShapeSet, wanted: &[&str], ctx: &Context) -> Result<Model, MethodError> {
        check_wanted(self, wanted)?;
        let p = &self.params;
        p.check()?;
        let n = shapes.len();
        if n == 0 {
            return Err(MethodError::Failed("SPH: empty database".into()));
        }
        let mut vlad_ks = Vec::new();
        let mut dict_atoms = Vec::new();
        for run in crate::family::ordered_runs(self, wanted) {
            match self.encoding(&run)? {
                Encoding::Vlad(k) => vlad_ks.push(k),
                Encoding::Sparse(a) => dict_atoms.push(a),
            }
        }
        let fit_key = format!(
            "sph-fit-v4;{p:?};seed={};db={}",
            ctx.seed,
            blake3::hash(shapes.hashes.join(",").as_bytes()).to_hex()
        );
        let codebooks_cached = vlad_ks.iter().all(|k| {
            ctx.cache
                .contains("sph-kmeans", &format!("{fit_key};k={k};scaled"))
        }) && ctx
            .cache
            .contains("sph-kmeans", &format!("{fit_key};scales"));
        let dicts_cached = dict_atoms.iter().all(|a| {
            ctx.cache
                .contains("sph-dict", &format!("{fit_key};atoms={a}"))
        });
        let need_vlad = !vlad_ks.is_empty() && !codebooks_cached;
        let need_dict = !dict_atoms.is_empty() && !dicts_cached;
        let vlad_per = p.vlad_samples.div_ceil(n).max(1);
        let dict_per = p.dict_samples.div_ceil(n).max(1);
        let m = p.rho_count;
        let maps = p.spem_maps;
        // Every shape's field (cached for describing), keeping only the fit's samples.
        let samples = ctx.per_shape("SPH fields", shapes, |i, mesh, hash| {
            let f = self.field(mesh, hash, ctx).map_err(|e| e.at(i))?;
            let seed = shape_seed(ctx.seed, hash);
            let mut spem = Vec::new();
            if need_vlad {
                for c in pick(f.cells, vlad_per, seed ^ 0x71ad) {
                    spem.extend_from_slice(&f.spem[c * maps..(c + 1) * maps]);
                }
            }
            let mut curves = Vec::new();
            if need_dict {
                let rows = f.curves.len() / m;
                for c in pick(rows, dict_per, seed ^ 0xd1c7) {
                    curves.extend_from_slice(&f.curves[c * m..(c + 1) * m]);
                }
            }
            Ok((f.axes, spem, curves))
        })?;
        let all_axes: Vec<Vec<f64>> = samples.iter().map(|s| s.0.clone()).collect();
        let reference = reference_axes(&all_axes, m, maps);
        let mut spem_sample = Vec::new();
        let mut curve_parts = Vec::with_capacity(n);
        for (axes, mut spem, curves) in samples {
            let (signs, _) = align_signs(&axes, &reference, m);
            for row in spem.chunks_exact_mut(maps) {
                row.iter_mut().zip(&signs).for_each(|(v, s)| *v *= s);
            }
            spem_sample.extend(spem);
            curve_parts.push(curves);
        }
        let curve_sample = curve_parts.concat();
        // The maps' spreads differ by two orders of magnitude (on synth-50x24 from 0.59 for the
        // second to 0.003 for the sixth), so unscaled k-means and L1 see only the first three.
        let spem_scales: Vec<f64> = if vlad_ks.is_empty() {
            Vec::new()
        } else if need_vlad {
            column_scales(&spem_sample, maps)
        } else {
            ctx.cache
                .get::<Vec<f64>>("sph-kmeans", &format!("{fit_key};scales"))
                .ok_or_else(|| {
                    MethodError::Failed("SPH: cached codebooks without their map scales".into())
                })?
        };
        if need_vlad {
            scale_maps(&mut spem_sample, &spem_scales);
            ctx.cache
                .put("sph-kmeans", &format!("{fit_key};scales"), &spem_scales)
                .map_err(|e| MethodError::Failed(format!("SPH: caching the map scales: {e}")))?;
        }
        let mut codebooks = Vec::new();
        for &k in &vlad_ks {
            let key = format!("{fit_key};k={k};scaled");
            let centres: Features = ctx.cached("sph-kmeans", &key, || {
                let x = Features::new(spem_sample.clone(), maps)
                    .map_err(encode_failed("SPEM sample"))?;
                ctx.one_step(&format!("SPH: k-means k = {k}"), || {
                    KMeans::fit(
                        &x,
                        &KMeansParams {
                            k,
                            iterations: p.kmeans_iterations,
                            restarts: 1,
                            seed: ctx.seed ^ k as u64,
                            tolerance: 1e-4,
                        },
                    )
                })
                .map(|km| km.centroids)
                .map_err(encode_failed("k-means"))
            })?;
            codebooks.push((k, centres));
        }
        let mut dictionaries = Vec::new();
        for &atoms in &dict_atoms {
            let key = format!("{fit_key};atoms={atoms}");
            let dict: Dictionary = ctx.cached("sph-dict", &key, || {
                let x = Features::new(curve_sample.clone(), m)
                    .map_err(encode_failed("curve sample"))?;
                ctx.one_step(&format!("SPH: dictionary of {atoms} atoms"), || {
                    Dictionary::learn(
                        &x,
                        &DictParams {
                            atoms,
                            iterations: p.dict_iterations,
                            batch_size: p.dict_batch,
                            coding: p.coding(),
                            seed: ctx.seed ^ (atoms as u64).rotate_left(17),
                        },
                    )
                })
                .map_err(encode_failed("dictionary"))
            })?;
            dictionaries.push((atoms, dict));
        }
        let notes = vec![format!(
            "codebooks on {} SPEM vectors, dictionaries on {} curves ({} per shape)",
            if need_vlad {
                spem_sample.len() / maps
            } else {
                0
            },
            if need_dict { curve_sample.len() / m } else { 0 },
            dict_per
        )];
        let notes = if need_vlad || need_dict {
            notes
        } else {
            vec!["codebooks and dictionaries read from the cache".into()]
        };
        let state = SphModel {
            fit_key,
            codebooks,
            dictionaries,
            reference_axes: reference,
            spem_scales,
        };
        Ok(Model::new(
            self,
            wanted,
            ctx,
            shapes.hashes.clone(),
            notes,
            state,
        ))
    }

    fn describe_stage(&self) -> String {
        "SPH descriptors".into()
    }

    fn describe(
        &self,
        model: &Model,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Description, MethodError> {
        let state: &SphModel = model.state()?;
        let field = self.field(mesh, hash, ctx)?;
        let descriptors = model
            .runs()
            .iter()
            .map(|run| self.encode(state, run, &field, hash, ctx))
            .collect::<Result<Vec<_>, _>>()?;
        let mut warnings = Vec::new();
        if field.boundary_edges > 0 {
            warnings.push(
                "not watertight (boundary edges); inside/outside by the winding number".to_string(),
            );
        }
        if field.unconverged > 0 {
            warnings.push(format!(
                "conjugate gradients stopped short of the tolerance at {} radii",
                field.unconverged
            ));
        }
        let (_, margin) = align_signs(&field.axes, &state.reference_axes, self.params.rho_count);
        if margin < 0.3 {
            warnings.push(
                "an SPEM axis is nearly orthogonal to the database's reference (sign unclear)"
                    .into(),
            );
        }
        Ok(Description {
            descriptors,
            warnings,
        })
    }

    fn dissimilarity(&self, model: &Model, run: &str) -> Result<Dissimilarity, MethodError> {
        model.run_index(run)?;
        Ok(Arc::new(|a, b| Distance::L1.eval(a, b)))
    }

    fn standard_distance(&self, _: &Model, run: &str) -> Option<Distance> {
        RUNS.contains(&run).then_some(Distance::L1)
    }

    fn decode_state(&self, bytes: &[u8]) -> Result<Arc<dyn ModelState>, MethodError> {
        decode_state::<SphModel>(bytes)
    }
}

/// The SPH family with the module doc's parameters.
pub fn family() -> Option<Box<dyn Family>> {
    Some(Box::new(Sph::default()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::primitives::{icosphere, torus};
    use nonrigid_mesh::trimesh::{cross, dot};

    /// Columns (1, 3) and (10, 30) have means 2 and 20 and standard deviations 1 and 10, so the
    /// scaled rows are (1, 1) and (3, 3); a constant column divides by the floor, not by zero.
    #[test]
    fn map_scales_are_the_column_standard_deviations() {
        let mut x = vec![1.0f32, 10.0, 5.0, 3.0, 30.0, 5.0];
        let s = column_scales(&x, 3);
        assert!(
            (s[0] - 1.0).abs() < 1e-12 && (s[1] - 10.0).abs() < 1e-12,
            "{s:?}"
        );
        assert_eq!(s[2], 1e-12);
        scale_maps(&mut x[..4], &s[..2]);
        assert_eq!(&x[..4], &[1.0, 1.0, 5.0, 0.3]);
        let mut y = vec![1.0f32, 10.0, 3.0, 30.0];
        scale_maps(&mut y, &s[..2]);
        assert_eq!(y, vec![1.0, 1.0, 3.0, 3.0]);
        assert!(column_scales(&[], 2).iter().all(|&v| v == 1e-12));
    }

    /// 10,000 cells whose first map is uniform on [0, 1): with bands of 100 and 100 picks, the
    /// systematic sample takes exactly one cell per band, so its mean of the first map is within
    /// one band's width (0.01) of the population's, far below an independent sample's standard
    /// error (0.029); the picks are distinct, ascending, seeded and in range.
    #[test]
    fn stratified_cells_take_one_cell_per_stratum() {
        use rand::{Rng, SeedableRng};
        let n = 10_000;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let spem: Vec<f32> = (0..2 * n).map(|_| rng.random::<f32>()).collect();
        let full = (0..n).map(|c| spem[2 * c] as f64).sum::<f64>() / n as f64;
        let mut bands = std::collections::BTreeSet::new();
        let mut sorted: Vec<f32> = (0..n).map(|c| spem[2 * c]).collect();
        sorted.sort_by(f32::total_cmp);
        for seed in [0u64, 1, 2] {
            let picked = stratified_cells(&spem, 2, 100, seed);
            assert_eq!(picked.len(), 100);
            assert!(picked.windows(2).all(|w| w[0] < w[1]) && picked[99] < n);
            assert_eq!(picked, stratified_cells(&spem, 2, 100, seed));
            let mean = picked.iter().map(|&c| spem[2 * c] as f64).sum::<f64>() / 100.0;
            assert!(
                (mean - full).abs() < 0.0101,
                "seed {seed}: {mean} vs {full}"
            );
            bands.clear();
            for &c in &picked {
                let rank = sorted.partition_point(|&v| v < spem[2 * c]);
                bands.insert(rank / 100);
            }
            assert_eq!(bands.len(), 100, "one pick per band of the first map");
        }
        assert_ne!(
            stratified_cells(&spem, 2, 100, 0),
            stratified_cells(&spem, 2, 100, 1)
        );
        assert_eq!(
            stratified_cells(&spem, 2, n + 5, 0),
            (0..n).collect::<Vec<_>>()
        );
        assert!(stratified_cells(&[], 2, 10, 0).is_empty());
    }

    /// A generic rotation (axis (2, -3, 6)/7), then a shift.
    fn moved(mesh: &TriMesh, angle: f64, shift: [f64; 3]) -> TriMesh {
        let axis = [2.0 / 7.0, -3.0 / 7.0, 6.0 / 7.0];
        let (sin, cos) = angle.sin_cos();
        let mut m = mesh.clone();
        for p in &mut m.positions {
            let kxp = cross(axis, *p);
            let kp = dot(axis, *p);
            *p = [0, 1, 2]
                .map(|k| p[k] * cos + kxp[k] * sin + axis[k] * kp * (1.0 - cos) + shift[k]);
        }
        m
    }

    /// An asymmetric solid: a torus stretched along x.
    fn stretched_torus() -> TriMesh {
        let mut m = torus(1.0, 0.35, 48, 24);
        for p in &mut m.positions {
            p[0] *= 1.6;
        }
        m
    }

    #[test]
    fn legendre_polynomials_are_the_textbook_ones() {
        let l = legendre(4, 3);
        // t = -1, 0, 1.
        assert_eq!(l[0], vec![1.0, 1.0, 1.0]);
        assert_eq!(l[1], vec![-1.0, 0.0, 1.0]);
        assert_eq!(l[2], vec![1.0, -0.5, 1.0]);
        assert_eq!(l[3], vec![-1.0, 0.0, 1.0]);
    }

    #[test]
    fn spem_axes_are_orthonormal_eigenvectors_with_fixed_signs() {
        let p = SphParams::small();
        let f = sph_field(&stretched_torus(), &p, 3).unwrap();
        let m = p.rho_count;
        assert_eq!(f.axes.len(), 6 * m);
        assert!(f.eigenvalues.windows(2).all(|w| w[0] >= w[1]));
        for a in 0..6 {
            for b in 0..6 {
                let d: f64 = (0..m).map(|i| f.axes[a * m + i] * f.axes[b * m + i]).sum();
                assert!((d - if a == b { 1.0 } else { 0.0 }).abs() < 1e-9);
            }
        }
        // The leading axis is positive (Perron-Frobenius).
        assert!(f.axes[..m].iter().all(|&v| v > 0.0));
        // The Legendre rule is clear for the first axes; the reference rule settles the rest.
        assert!(
            f.sign_margins[..4].iter().all(|&s| s > 0.3),
            "{:?}",
            f.sign_margins
        );
        assert_eq!(f.spem.len(), f.cells * 6);
        assert_eq!(f.curves.len(), p.coded_cells * m);
        assert!(f.curves.iter().all(|&v| (0.0..=1.0).contains(&v)));
    }

    #[test]
    fn spem_signs_survive_a_rigid_motion() {
        let p = SphParams::small();
        let base = stretched_torus();
        let f0 = sph_field(&base, &p, 3).unwrap();
        let f1 = sph_field(&moved(&base, 0.9, [3.0, -1.0, 2.0]), &p, 3).unwrap();
        let m = p.rho_count;
        for j in 0..6 {
            let d: f64 = (0..m)
                .map(|i| f0.axes[j * m + i] * f1.axes[j * m + i])
                .sum();
            // Same sign, and the axes themselves barely move (the lattice is re-drawn).
            assert!(d > 0.9, "axis {j}: {d}");
        }
        // The database reference settles every axis: built from the two poses, it keeps both
        // poses' signs, and an axis an eigensolver returned negated is turned back.
        let reference = reference_axes(&[f0.axes.clone(), f1.axes.clone()], m, 6);
        for f in [&f0, &f1] {
            let (signs, margin) = align_signs(&f.axes, &reference, m);
            assert_eq!(signs, vec![1.0; 6]);
            assert!(margin > 0.9, "{margin}");
        }
        for j in 0..6 {
            let mut negated = f1.axes.clone();
            negated[j * m..(j + 1) * m]
                .iter_mut()
                .for_each(|v| *v = -*v);
            let (signs, _) = align_signs(&negated, &reference, m);
            for (i, &s) in signs.iter().enumerate() {
                assert_eq!(s, if i == j { -1.0 } else { 1.0 });
            }
        }
    }

    #[test]
    fn the_four_runs_share_one_field_per_mesh_and_resume_from_the_cache() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        struct Count(AtomicUsize);
        impl crate::Progress for Count {
            fn start_stage(&self, _: &str, _: usize) {}
            fn tick(&self) {}
            fn finish_stage(&self) {}
            fn cache_event(&self, hit: bool) {
                if !hit {
                    self.0.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let cache = nonrigid_mesh::cache::DiskCache::new(dir.path());
        let misses = Count(AtomicUsize::new(0));
        let ctx = Context {
            cache: &cache,
            seed: 5,
            progress: &misses,
            reference: None,
            operator: Default::default(),
        };
        let family = Sph {
            params: SphParams::small(),
        };
        let shapes = ShapeSet::new(vec![
            icosphere(2),
            torus(1.0, 0.4, 32, 16),
            stretched_torus(),
        ]);
        let results = family.compute(&shapes, &RUNS, &ctx).unwrap();
        assert_eq!(results.len(), 4);
        let lens: Vec<usize> = results.iter().map(|r| r.descriptors[0].len()).collect();
        assert_eq!(lens, vec![8, 16, 4 * 6, 8 * 6]);
        let fields = std::fs::read_dir(dir.path().join("sph-field"))
            .unwrap()
            .count();
        assert_eq!(fields, 3, "one field per mesh for the four runs");
        // VLAD vectors: L2-normalised, then signed square roots: the fourth powers of the
        // entries are the squares of a unit vector, so they sum to 1.
        for r in &results[2..] {
            for d in &r.descriptors {
                let sq: f64 = d.iter().map(|&v| (v as f64).powi(2)).sum();
                let l2: f64 = d.iter().map(|&v| (v as f64).powi(4)).sum::<f64>().sqrt();
                assert!(sq > 0.0 && (l2 - 1.0).abs() < 1e-5, "{sq} {l2}");
            }
        }
        // A second run reads everything from the cache: no miss.
        let before = misses.0.load(Ordering::Relaxed);
        let again = family.compute(&shapes, &RUNS, &ctx).unwrap();
        assert_eq!(misses.0.load(Ordering::Relaxed), before);
        for (a, b) in results.iter().zip(&again) {
            assert_eq!(a.descriptors, b.descriptors);
        }
        // A query described alone gets its database descriptors; L1 is symmetric, zero on
        // equal descriptors and tells shapes apart.
        let model = family.fit(&shapes, &RUNS, &ctx).unwrap();
        let d = family
            .describe(&model, &shapes.meshes[2], &shapes.hashes[2], &ctx)
            .unwrap();
        for (j, r) in results.iter().enumerate() {
            assert_eq!(d.descriptors[j], r.descriptors[2]);
            let dis = family.dissimilarity(&model, &r.name).unwrap();
            let (x, y) = (&r.descriptors[0], &r.descriptors[1]);
            assert_eq!(dis(x, x), 0.0);
            assert_eq!(dis(x, y), dis(y, x));
            assert!(dis(x, y) > 0.0);
        }
        // The model survives its bytes.
        let bytes = model.to_bytes().unwrap();
        let back = Model::from_bytes(&family, &bytes).unwrap();
        assert_eq!(
            back.state::<SphModel>().unwrap(),
            model.state::<SphModel>().unwrap()
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let p = SphParams::small();
        let sheet = nonrigid_mesh::primitives::grid(4, 4, 1.0, 1.0);
        let e = sph_field(&sheet, &p, 0).unwrap_err();
        assert!(e.to_string().contains("no volume"), "{e}");
        let mut nan = icosphere(1);
        nan.positions[2][1] = f64::NAN;
        assert!(sph_field(&nan, &p, 0)
            .unwrap_err()
            .to_string()
            .contains("vertex 2"));
        assert!(sph_field(&TriMesh::default(), &p, 0).is_err());
        let bad = SphParams {
            spem_maps: 20,
            ..SphParams::small()
        };
        assert!(sph_field(&icosphere(2), &bad, 0).is_err());
        let dir = tempfile::tempdir().unwrap();
        let cache = nonrigid_mesh::cache::DiskCache::new(dir.path());
        let ctx = Context::plain(&cache, 0);
        let family = Sph {
            params: SphParams::small(),
        };
        assert!(family.fit(&ShapeSet::default(), &RUNS, &ctx).is_err());
        assert!(family
            .fit(&ShapeSet::new(vec![icosphere(2)]), &["HAPT_run1"], &ctx)
            .is_err());
        // A database with a flat sheet names it.
        let shapes = ShapeSet::new(vec![icosphere(2), sheet]);
        match family.fit(&shapes, &[RUN_VLAD_32], &ctx) {
            Err(MethodError::BadMesh { index, .. }) => assert_eq!(index, 1),
            other => panic!("expected a bad mesh, got {other:?}"),
        }
        let model = family
            .fit(
                &ShapeSet::new(vec![icosphere(2), torus(1.0, 0.4, 32, 16)]),
                &[RUN_VLAD_32],
                &ctx,
            )
            .unwrap();
        assert!(family.dissimilarity(&model, RUN_SC_256).is_err());
    }
}
