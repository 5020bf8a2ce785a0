//! EDBCF_AV and EDBCF_NW (D. Pickup, X. Sun, P. L. Rosin and R. R. Martin; Lian et al. 2015,
//! SHREC'15 non-rigid track, section 5.11; card 7 of `shared/methods/cards.md`): every shape is
//! bent into a canonical form ([`canonical`]) and the canonical forms are compared by CM-BOF
//! (Z. Lian, A. Godil, X. Sun and J. Xiao, Machine Vision and Applications 2013), following
//! Pickup's public `view-based-3d-shape-retrieval` code (card 7b):
//!
//! 1. **Pose** (Pickup's `poseNormalisationPCAplusRECT.m`): the canonical form is centred on its
//!    vertex centroid and scaled to radius 1, then two candidate frames are computed, the
//!    area-weighted PCA (`nonrigid_render::principal_frame`) and the frame of maximal
//!    rectilinearity of Lian, Rosin and Sun (`nonrigid_render::rectilinear_frame`), both centred on
//!    the area centroid and rescaled into the unit ball. Each candidate is rendered along the
//!    three axes at the views' resolution, and the one with fewer foreground pixels in the three
//!    images together is kept (PCA on a tie): the more compact pose. Both frames are fixed up to
//!    their 24-fold ambiguity by the same moment rule, so a rigid motion of a shape gives the
//!    same posed shape; clock matching would absorb the ambiguity anyway.
//! 2. 66 orthographic 256 x 256 depth views from the twice-subdivided octahedron
//!    (`nonrigid_render::views`; near plane 0, far 1, background 1).
//! 3. SIFT with `vl_sift`'s defaults on each float depth image (`nonrigid_render::sift`).
//! 4. The fitted model: a codebook of 1,500 SIFT descriptors drawn at random from the database's
//!    (no k-means: CM-BOF's "clustering is not necessary"), one per run.
//! 5. Per view a raw histogram of nearest words (squared L2 on the `u8` descriptors).
//! 6. View dissimilarity `DMaxHist(h1, h2) = 1 - sum min(h1, h2) / max(|h1|, |h2|)` (0 when both
//!    are empty, 1 when one is), and model distance by clock matching: the minimum over the 24
//!    rotations of the octahedron of the sum of view dissimilarities under the induced view
//!    permutation. The sum is accumulated in fixed point (2^-40), so the distance is exactly
//!    symmetric whatever the order of the terms.
//!
//! **Descriptor layout** (variable length, f32): `[views, words]`, then per view
//! `[total count, non-empty bins, (bin, count) x non-empty bins]`.
//!
//! **Caching.** Each shape's canonical form (with its stress trace) and its per-view SIFT
//! descriptors are cached, keyed by content hash, variant and every parameter; the codebook is
//! keyed by the parameters, seed and the database's content hashes.

pub mod canonical;

pub use canonical::{canonical_form, CanonicalForm, CanonicalParams, Variant};

use crate::family::{
    check_wanted, decode_state, Context, Description, Dissimilarity, Family, MethodError, Model,
    ModelState, ShapeSet,
};
use crate::sv_lsf::shape_seed;
use nonrigid_mesh::TriMesh;
use nonrigid_render::{
    depth_views, principal_frame, rectilinear_frame, sift, view_permutations, SiftParams,
};
use rand::seq::index::sample as sample_indices;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The run of padded feature points.
pub const RUN_AV: &str = "EDBCF_AV";
/// The run of normalised weights (eq. 22).
pub const RUN_NW: &str = "EDBCF_NW";
const RUNS: [&str; 2] = [RUN_AV, RUN_NW];
/// SIFT descriptor length.
const DIM: usize = 128;

/// Every parameter of the two runs; [`Default`] is the paper's (and Pickup's code's) setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EdbcfParams {
    /// The canonical form.
    pub canonical: CanonicalParams,
    /// Depth image side in pixels (256).
    pub image_side: u32,
    /// Subdivisions of the octahedron giving the views (2: 66 views).
    pub view_levels: u32,
    /// Codebook size (1,500).
    pub words: usize,
}

impl Default for EdbcfParams {
    fn default() -> Self {
        EdbcfParams {
            canonical: CanonicalParams::default(),
            image_side: 256,
            view_levels: 2,
            words: 1500,
        }
    }
}

/// The fitted model: one random codebook per run, `words x 128` bytes, row-major.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EdbcfModel {
    /// `(run, codebook)` in model run order.
    pub codebooks: Vec<(String, Vec<u8>)>,
}

/// Per-view SIFT descriptors of one shape: `views[v]` is `count x 128` bytes.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ViewFeatures {
    /// Descriptors of each view, concatenated rows.
    pub views: Vec<Vec<u8>>,
    /// Stress trace of the canonical form (initial first).
    pub stress: Vec<f64>,
    /// Whether SMACOF converged within the iteration limit.
    pub converged: bool,
    /// Local maxima of the conformal factor among the feature points (and how many were used).
    pub feature_points: (usize, usize),
    /// The pose candidate the views were rendered in.
    pub pose: PoseCandidate,
}

/// CM-BOF's two pose candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PoseCandidate {
    /// The area-weighted principal frame.
    Pca,
    /// The frame of maximal rectilinearity.
    Rectilinear,
}

/// A mesh posed for CM-BOF's views: the posed mesh (in the unit ball), the candidate kept, and
/// the foreground pixels of each candidate's three axis views (PCA, rectilinear).
#[derive(Debug, Clone)]
pub struct CmbofPose {
    /// The posed mesh, centred and inside the unit ball.
    pub mesh: TriMesh,
    /// The candidate kept.
    pub kept: PoseCandidate,
    /// Foreground pixels of the three axis views of the PCA and the rectilinear candidate.
    pub foreground: [usize; 2],
}

/// The family.
#[derive(Debug, Clone, Default)]
pub struct Edbcf {
    /// Parameters.
    pub params: EdbcfParams,
}

fn variant_of(run: &str) -> Result<Variant, MethodError> {
    match run {
        RUN_AV => Ok(Variant::Av),
        RUN_NW => Ok(Variant::Nw),
        other => Err(MethodError::Failed(format!("EDBCF has no run {other}"))),
    }
}

impl Edbcf {
    /// The CM-BOF views' SIFT descriptors of the canonical form of `mesh` (cached).
    pub fn view_features(
        &self,
        mesh: &TriMesh,
        hash: &str,
        variant: Variant,
        ctx: &Context,
    ) -> Result<ViewFeatures, MethodError> {
        let key = format!(
            "edbcf-v2;{hash};{variant:?};{:?};seed={}",
            self.params, ctx.seed
        );
        ctx.cached("edbcf-views", &key, || {
            let form = canonical_form(
                mesh,
                variant,
                &self.params.canonical,
                shape_seed(ctx.seed, hash),
            )
            .map_err(MethodError::Failed)?;
            let posed = self.cmbof_pose(&TriMesh {
                positions: form.positions.clone(),
                triangles: mesh.triangles.clone(),
            })?;
            Ok(ViewFeatures {
                views: self.posed_features(&posed.mesh)?,
                stress: form.stress,
                converged: form.converged,
                feature_points: (form.local_maxima, form.feature_points.len()),
                pose: posed.kept,
            })
        })
    }

    /// CM-BOF's pose normalisation of a mesh (module doc, step 1).
    pub fn cmbof_pose(&self, mesh: &TriMesh) -> Result<CmbofPose, MethodError> {
        let fail = |e: nonrigid_render::RenderError| MethodError::Failed(e.to_string());
        let scaled = canonical::normalise_scale(mesh).map_err(MethodError::Failed)?;
        let candidates = [
            principal_frame(&scaled).map_err(fail)?,
            rectilinear_frame(&scaled).map_err(fail)?,
        ];
        let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut posed = Vec::with_capacity(2);
        let mut foreground = [0usize; 2];
        for (frame, count) in candidates.iter().zip(&mut foreground) {
            let mut m = frame.apply(&scaled);
            // The frames are centred on the area centroid: rescale into the unit ball again.
            let r = m
                .positions
                .iter()
                .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
                .fold(0.0, f64::max);
            if r > 0.0 {
                m.positions.iter_mut().for_each(|p| *p = p.map(|c| c / r));
            }
            *count = depth_views(&m, &axes, self.params.image_side)
                .map_err(fail)?
                .iter()
                .map(|img| img.iter().filter(|&&z| z < 1.0).count())
                .sum();
            posed.push(m);
        }
        let kept = if foreground[1] < foreground[0] {
            PoseCandidate::Rectilinear
        } else {
            PoseCandidate::Pca
        };
        let mesh = match kept {
            PoseCandidate::Pca => posed.swap_remove(0),
            PoseCandidate::Rectilinear => posed.swap_remove(1),
        };
        Ok(CmbofPose {
            mesh,
            kept,
            foreground,
        })
    }

    /// SIFT descriptors of the 66 depth views of a mesh after CM-BOF's pose normalisation.
    pub fn cmbof_features(&self, mesh: &TriMesh) -> Result<Vec<Vec<u8>>, MethodError> {
        self.posed_features(&self.cmbof_pose(mesh)?.mesh)
    }

    /// SIFT descriptors of the depth views of a mesh already posed and inside the unit ball
    /// (module doc, steps 2 and 3).
    pub fn posed_features(&self, posed: &TriMesh) -> Result<Vec<Vec<u8>>, MethodError> {
        let dirs = nonrigid_render::geodesic_sphere(self.params.view_levels);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if rayon::current_num_threads() > 1 || cores == 1 {
            use rayon::prelude::*;
            return dirs
                .par_chunks(1)
                .map(|d| self.direction_features(posed, d))
                .collect::<Result<Vec<_>, _>>()
                .map(|v| v.into_iter().flatten().collect());
        }
        // A shape described inside its one-thread pool (a query, or fewer shapes than
        // threads): its views are independent, so they are spread over the machine's cores in
        // contiguous runs and joined in order; the bytes do not depend on the split.
        let per = dirs.len().div_ceil(cores.min(8));
        let parts: Vec<Result<Vec<Vec<u8>>, MethodError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = dirs
                .chunks(per.max(1))
                .map(|d| scope.spawn(move || self.direction_features(posed, d)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(MethodError::Failed("a view thread panicked".into()))
                    })
                })
                .collect()
        });
        let mut out = Vec::with_capacity(dirs.len());
        for p in parts {
            out.extend(p?);
        }
        Ok(out)
    }

    /// SIFT descriptors of the depth views of `posed` from `dirs`, in order.
    fn direction_features(
        &self,
        posed: &TriMesh,
        dirs: &[[f64; 3]],
    ) -> Result<Vec<Vec<u8>>, MethodError> {
        let fail = |e: nonrigid_render::RenderError| MethodError::Failed(e.to_string());
        let side = self.params.image_side;
        let images = depth_views(posed, dirs, side).map_err(fail)?;
        images
            .iter()
            .map(|img| {
                let f = sift(img, side as usize, side as usize, &SiftParams::default())
                    .map_err(fail)?;
                let mut out = Vec::with_capacity(f.len() * DIM);
                for x in f {
                    out.extend_from_slice(&x.descriptor);
                }
                Ok(out)
            })
            .collect()
    }

    /// Histogram of nearest codebook words of each view, in the descriptor layout of the
    /// module doc.
    pub fn encode(&self, views: &[Vec<u8>], codebook: &[u8]) -> Vec<f32> {
        let words = codebook.len() / DIM;
        let mut out = vec![views.len() as f32, words as f32];
        for view in views {
            let mut counts: Vec<u32> = vec![0; words];
            for d in view.chunks_exact(DIM) {
                let mut best = (u32::MAX, 0usize);
                for (w, c) in codebook.chunks_exact(DIM).enumerate() {
                    let mut s = 0u32;
                    for k in 0..DIM {
                        let e = d[k] as i32 - c[k] as i32;
                        s += (e * e) as u32;
                    }
                    if s < best.0 {
                        best = (s, w);
                    }
                }
                counts[best.1] += 1;
            }
            let nz: Vec<(usize, u32)> = counts
                .iter()
                .enumerate()
                .filter(|(_, &c)| c > 0)
                .map(|(b, &c)| (b, c))
                .collect();
            out.push((view.len() / DIM) as f32);
            out.push(nz.len() as f32);
            for (b, c) in nz {
                out.push(b as f32);
                out.push(c as f32);
            }
        }
        out
    }
}

/// One view of a descriptor: its total count and its `(bin, count)` entries, flattened.
type View<'a> = (u32, &'a [f32]);

/// The views of a descriptor (module doc layout), borrowed; `None` when it is malformed.
fn decode(d: &[f32]) -> Option<Vec<View<'_>>> {
    let views = *d.first()? as usize;
    let mut at = 2;
    let mut out = Vec::with_capacity(views);
    for _ in 0..views {
        let total = *d.get(at)? as u32;
        let nz = *d.get(at + 1)? as usize;
        out.push((total, d.get(at + 2..at + 2 + 2 * nz)?));
        at += 2 + 2 * nz;
    }
    Some(out)
}

/// The `(bin, count)` entries of a flattened view.
fn entries(flat: &[f32]) -> impl Iterator<Item = (u32, u32)> + '_ {
    flat.chunks_exact(2).map(|e| (e[0] as u32, e[1] as u32))
}

/// DMaxHist of two histograms given by their totals and `(bin, count)` entries sorted by bin.
fn dmaxhist_sorted(
    total_a: u32,
    a: impl Iterator<Item = (u32, u32)>,
    total_b: u32,
    b: impl Iterator<Item = (u32, u32)>,
) -> f64 {
    let m = total_a.max(total_b);
    if m == 0 {
        return 0.0;
    }
    let (mut a, mut b) = (a.peekable(), b.peekable());
    let mut inter = 0u64;
    while let (Some(&(bin_a, count_a)), Some(&(bin_b, count_b))) = (a.peek(), b.peek()) {
        match bin_a.cmp(&bin_b) {
            std::cmp::Ordering::Less => {
                a.next();
            }
            std::cmp::Ordering::Greater => {
                b.next();
            }
            std::cmp::Ordering::Equal => {
                inter += count_a.min(count_b) as u64;
                a.next();
                b.next();
            }
        }
    }
    1.0 - inter as f64 / m as f64
}

/// DMaxHist of two sparse histograms `(total, (bin, count) entries)`, bins sorted ascending.
pub fn dmaxhist(a: &(u32, Vec<(u32, u32)>), b: &(u32, Vec<(u32, u32)>)) -> f64 {
    dmaxhist_sorted(a.0, a.1.iter().copied(), b.0, b.1.iter().copied())
}

/// Clock matching: the minimum over `perms` of the sum of DMaxHist between view `i` of `a` and
/// view `p[i]` of `b`, summed in fixed point so that the result is exactly symmetric; infinite
/// for malformed descriptors or permutations of another size.
pub fn clock_distance(a: &[f32], b: &[f32], perms: &[Vec<usize>]) -> f64 {
    let (Some(ha), Some(hb)) = (decode(a), decode(b)) else {
        return f64::INFINITY;
    };
    if ha.len() != hb.len() {
        return f64::INFINITY;
    }
    const SCALE: f64 = (1u64 << 40) as f64;
    let n = ha.len();
    // b's views as dense histograms, so that an intersection costs one lookup per non-empty bin
    // of a's view (the histograms are sparse: tens of keypoints over 1,500 words).
    let words = b.get(1).map_or(0, |&w| w as usize);
    let mut dense = vec![0u32; n * words];
    for (j, (_, flat)) in hb.iter().enumerate() {
        for (bin, count) in entries(flat) {
            match dense.get_mut(j * words + bin as usize) {
                Some(slot) if (bin as usize) < words => *slot = count,
                _ => return f64::INFINITY,
            }
        }
    }
    let view_distance = |i: usize, j: usize| {
        let ((ta, ea), tb) = (ha[i], hb[j].0);
        let m = ta.max(tb);
        if m == 0 {
            return 0.0;
        }
        let row = &dense[j * words..(j + 1) * words];
        let inter: u64 = entries(ea)
            .map(|(bin, count)| row.get(bin as usize).map_or(0, |&c| count.min(c)) as u64)
            .sum();
        1.0 - inter as f64 / m as f64
    };
    // Each view pair once (a view meets at most 24 views of b): a dense table, u64::MAX unset.
    let mut table = vec![u64::MAX; n * n];
    let mut best = u64::MAX;
    for p in perms {
        if p.len() != n {
            return f64::INFINITY;
        }
        let mut s = 0u64;
        for (i, &j) in p.iter().enumerate() {
            if j >= n {
                return f64::INFINITY;
            }
            let slot = &mut table[i * n + j];
            if *slot == u64::MAX {
                *slot = (view_distance(i, j) * SCALE).round() as u64;
            }
            s += *slot;
        }
        best = best.min(s);
    }
    best as f64 / SCALE
}

impl Family for Edbcf {
    fn id(&self) -> &'static str {
        "edbcf"
    }

    fn runs(&self) -> &'static [&'static str] {
        &RUNS
    }

    fn model_version(&self) -> u32 {
        // 2: the views are rendered in the PCA or the rectilinear pose (1: PCA only).
        2
    }

    fn params(&self) -> String {
        let p = &self.params;
        format!(
            "alpha={} beta_AV={} beta_NW={} SMACOF<= {} its tol {}; {} views {}x{} depth, \
             VLFeat SIFT defaults, random codebook {} words, DMaxHist, clock matching (24)",
            p.canonical.alpha,
            p.canonical.beta_av,
            p.canonical.beta_nw,
            p.canonical.max_iterations,
            p.canonical.tolerance,
            nonrigid_render::geodesic_sphere(p.view_levels).len(),
            p.image_side,
            p.image_side,
            p.words
        )
    }

    fn fit(&self, shapes: &ShapeSet, wanted: &[&str], ctx: &Context) -> Result<Model, MethodError> {
        check_wanted(self, wanted)?;
        let mut codebooks = Vec::new();
        // Notes on one run's fit, attached to that run only.
        let mut run_notes: Vec<(&str, String)> = Vec::new();
        for run in RUNS.iter().filter(|r| wanted.contains(r)) {
            let variant = variant_of(run)?;
            let feats = ctx.per_shape(
                &format!("edbcf: {run} canonical forms + SIFT"),
                shapes,
                |i, mesh, hash| {
                    self.view_features(mesh, hash, variant, ctx)
                        .map_err(|e| e.at(i))
                },
            )?;
            let rectilinear = feats
                .iter()
                .filter(|f| f.pose == PoseCandidate::Rectilinear)
                .count();
            run_notes.push((
                run,
                format!(
                    "CM-BOF pose by rectilinearity for {rectilinear} of {} shapes, PCA for the rest",
                    feats.len()
                ),
            ));
            // All descriptors of the database, in shape and view order; draw `words` of them.
            let mut all: Vec<&[u8]> = Vec::new();
            for f in &feats {
                for v in &f.views {
                    all.extend(v.chunks_exact(DIM));
                }
            }
            if all.is_empty() {
                return Err(MethodError::Failed(format!(
                    "{run}: no SIFT keypoint in any view of the database"
                )));
            }
            let k = self.params.words.min(all.len());
            if k < self.params.words {
                run_notes.push((
                    run,
                    format!("codebook of {k} words (the database has only {k} descriptors)"),
                ));
            }
            let mut rng = ChaCha8Rng::seed_from_u64(ctx.seed ^ 0xedbc_f000 ^ variant as u64);
            let mut pick: Vec<usize> = sample_indices(&mut rng, all.len(), k).into_vec();
            pick.sort_unstable();
            let mut book = Vec::with_capacity(k * DIM);
            for i in pick {
                book.extend_from_slice(all[i]);
            }
            codebooks.push((run.to_string(), book));
        }
        let mut model = Model::new(
            self,
            wanted,
            ctx,
            shapes.hashes.clone(),
            Vec::new(),
            EdbcfModel { codebooks },
        );
        for (run, note) in run_notes {
            model.note_run(run, note);
        }
        Ok(model)
    }

    fn describe(
        &self,
        model: &Model,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Description, MethodError> {
        let state: &EdbcfModel = model.state()?;
        let mut out = Description::default();
        for run in model.runs() {
            let variant = variant_of(run)?;
            let book = &state
                .codebooks
                .iter()
                .find(|(r, _)| r == run)
                .ok_or_else(|| {
                    MethodError::Failed(format!("the EDBCF model has no codebook for {run}"))
                })?
                .1;
            let f = self.view_features(mesh, hash, variant, ctx)?;
            if !f.converged {
                out.warnings.push(format!(
                    "{run}: canonical form did not converge within {} SMACOF iterations (used as is)",
                    self.params.canonical.max_iterations
                ));
            }
            out.descriptors.push(self.encode(&f.views, book));
        }
        Ok(out)
    }

    fn dissimilarity(&self, model: &Model, run: &str) -> Result<Dissimilarity, MethodError> {
        model.run_index(run)?;
        let views = nonrigid_render::geodesic_sphere(self.params.view_levels);
        let perms = view_permutations(&views).map_err(|e| MethodError::Failed(e.to_string()))?;
        Ok(Arc::new(move |a, b| clock_distance(a, b, &perms)))
    }

    fn decode_state(&self, bytes: &[u8]) -> Result<Arc<dyn ModelState>, MethodError> {
        decode_state::<EdbcfModel>(bytes)
    }
}

/// The stress trace and convergence of `run`'s canonical form of one mesh (for
/// `nonrigid describe --verbose`); computed or read from the cache.
pub fn stress_trace(
    mesh: &TriMesh,
    hash: &str,
    run: &str,
    ctx: &Context,
) -> Result<(Vec<f64>, bool), MethodError> {
    let f = Edbcf::default().view_features(mesh, hash, variant_of(run)?, ctx)?;
    Ok((f.stress, f.converged))
}

/// The family with the paper's parameters.
pub fn family() -> Option<Box<dyn Family>> {
    Some(Box::new(Edbcf::default()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hist(total: u32, bins: &[(u32, u32)]) -> Vec<f32> {
        let mut v = vec![total as f32, bins.len() as f32];
        for &(b, c) in bins {
            v.push(b as f32);
            v.push(c as f32);
        }
        v
    }

    /// A descriptor of 66 views with made-up histograms.
    fn descriptor(seed: u32) -> Vec<Vec<f32>> {
        (0..66u32)
            .map(|v| {
                let a = (v * 7 + seed) % 13;
                let b = a + 1 + (v + seed) % 5;
                hist(a % 4 + 1 + (b % 3), &[(a, a % 4 + 1), (b, b % 3)])
                    .into_iter()
                    .collect()
            })
            .collect()
    }

    fn flatten(views: &[Vec<f32>]) -> Vec<f32> {
        let mut out = vec![views.len() as f32, 20.0];
        for v in views {
            out.extend_from_slice(v);
        }
        out
    }

    /// A synthetic starfish of about 1,100 vertices in a random pose.
    fn starfish(member: usize) -> TriMesh {
        let mut rng = ChaCha8Rng::seed_from_u64(nonrigid_synth::model_seed(3, member));
        nonrigid_synth::generate_model(9, member, false, 1100, &mut rng)
            .unwrap()
            .mesh
    }

    /// `mesh` rotated, scaled by 1.7 and translated.
    fn rigidly_moved(mesh: &TriMesh) -> TriMesh {
        let (s, c) = 0.9f64.sin_cos();
        let (s2, c2) = (-2.1f64).sin_cos();
        // A rotation about z, then one about x.
        let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let rx = [[1.0, 0.0, 0.0], [0.0, c2, -s2], [0.0, s2, c2]];
        let mut m = mesh.clone();
        for p in &mut m.positions {
            let q = nonrigid_render::views::rotate(&rx, nonrigid_render::views::rotate(&rz, *p));
            *p = [1.7 * q[0] + 0.3, 1.7 * q[1] - 2.0, 1.7 * q[2] + 0.5];
        }
        m
    }

    #[test]
    fn views_split_over_threads_give_the_same_features_as_one_pool() {
        let family = Edbcf {
            params: EdbcfParams {
                image_side: 96,
                view_levels: 1,
                ..EdbcfParams::default()
            },
        };
        let posed = family.cmbof_pose(&starfish(3)).unwrap().mesh;
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let split = one.install(|| family.posed_features(&posed).unwrap());
        let pooled = three.install(|| family.posed_features(&posed).unwrap());
        assert_eq!(split.len(), nonrigid_render::geodesic_sphere(1).len());
        assert_eq!(split, pooled);
        let serial = family
            .direction_features(&posed, &nonrigid_render::geodesic_sphere(1))
            .unwrap();
        assert_eq!(split, serial);
    }

    #[test]
    fn a_rigid_motion_leaves_the_pose_and_the_descriptor_unchanged() {
        // 18 views of 128 x 128 keep the test fast; the pipeline is the same.
        let family = Edbcf {
            params: EdbcfParams {
                image_side: 128,
                view_levels: 1,
                ..EdbcfParams::default()
            },
        };
        let mesh = starfish(1);
        let moved = rigidly_moved(&mesh);
        let (a, b) = (
            family.cmbof_pose(&mesh).unwrap(),
            family.cmbof_pose(&moved).unwrap(),
        );
        assert_eq!(
            a.kept, b.kept,
            "foreground {:?} vs {:?}",
            a.foreground, b.foreground
        );
        let worst = a
            .mesh
            .positions
            .iter()
            .zip(&b.mesh.positions)
            .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{:?} poses differ by {worst}", a.kept);
        // Both candidates were rendered, and the kept one shows fewer foreground pixels.
        let kept = a.foreground[usize::from(a.kept == PoseCandidate::Rectilinear)];
        assert_eq!(kept, a.foreground[0].min(a.foreground[1]));

        let other = starfish(2);
        let views = [&mesh, &moved, &other].map(|m| family.cmbof_features(m).unwrap());
        // A codebook drawn from the first shape's descriptors (every 3rd), as the fit would.
        let book: Vec<u8> = views[0]
            .iter()
            .flat_map(|v| v.chunks_exact(DIM))
            .step_by(3)
            .take(300)
            .flatten()
            .copied()
            .collect();
        let d = views.map(|v| family.encode(&v, &book));
        let perms = view_permutations(&geodesic_sphere_of(&family)).unwrap();
        let same = clock_distance(&d[0], &d[1], &perms);
        let different = clock_distance(&d[0], &d[2], &perms);
        assert!(
            same <= 0.05 * different,
            "moved copy {same}, another pose {different}"
        );
    }

    fn geodesic_sphere_of(family: &Edbcf) -> Vec<[f64; 3]> {
        nonrigid_render::geodesic_sphere(family.params.view_levels)
    }

    #[test]
    fn dmaxhist_by_hand() {
        let a = (5, vec![(1, 3), (4, 2)]);
        let b = (4, vec![(1, 1), (2, 1), (4, 2)]);
        // min-sum 1 + 2 = 3, max total 5.
        assert!((dmaxhist(&a, &b) - 0.4).abs() < 1e-12);
        assert_eq!(dmaxhist(&(0, vec![]), &(0, vec![])), 0.0);
        assert_eq!(dmaxhist(&(0, vec![]), &b), 1.0);
    }

    #[test]
    fn clock_matching_a_rotated_copy_gives_zero() {
        let views = nonrigid_render::cmbof_views();
        let perms = view_permutations(&views).unwrap();
        let a = descriptor(3);
        for p in perms.iter().skip(1).step_by(5) {
            // The rotated copy sees in view p[i] what the model sees in view i.
            let mut b = vec![Vec::new(); 66];
            for (i, &j) in p.iter().enumerate() {
                b[j] = a[i].clone();
            }
            let (fa, fb) = (flatten(&a), flatten(&b));
            assert_eq!(clock_distance(&fa, &fb, &perms), 0.0);
            assert_eq!(clock_distance(&fb, &fa, &perms), 0.0);
            // Without the rotations the copy is far.
            assert!(clock_distance(&fa, &fb, &perms[..1]) > 1.0);
        }
        let c = flatten(&descriptor(8));
        let (fa, d) = (flatten(&a), clock_distance(&flatten(&a), &c, &perms));
        assert!(d > 0.0);
        assert_eq!(d, clock_distance(&c, &fa, &perms), "exactly symmetric");
        assert_eq!(clock_distance(&fa, &[1.0], &perms), f64::INFINITY);
    }
}
