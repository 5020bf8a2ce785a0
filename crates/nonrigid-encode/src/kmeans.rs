//! k-means codebooks: k-means++ seeding (Arthur & Vassilvitskii 2007), Lloyd iterations (Lloyd
//! 1982) with empty-cluster repair and restarts, and the mini-batch variant (Sculley 2010,
//! "Web-scale k-means clustering", Alg. 1) for more than 10^6 points.
//!
//! Hand-written rather than linfa-clustering: linfa pulls in ndarray and its own BLAS stack, and
//! its assignment step computes every point-centre distance directly, which misses the speed target
//! (K = 1000, 250,000 x 64, 20 iterations in < 30 s on 2 cores). Here the assignment uses
//! `||x - c||^2 = ||x||^2 - 2 x.c + ||c||^2` with the cross term as a blocked f32 faer matrix
//! product; the few centres whose approximate distance lies within a rigorous f32 rounding bound of
//! the minimum are then re-scored exactly in f64, so labels and inertia are those of an exact f64
//! computation. k-means++ prunes distance updates with the triangle inequality: a new centre c
//! cannot be closer to x than x's current centre a when `||c - a||^2 >= 4 D(x)` (Elkan 2003,
//! lemma 1), so most points are skipped without being read. Lloyd iterations after the first skip
//! the points whose Hamerly bounds (Hamerly 2010, "Making k-means even faster", Alg. 2) prove
//! their centre unchanged, and the rest are re-scanned against only the centres near their old
//! one; the result is bit-identical to a full assignment every iteration. The lower bound is
//! loosened by the largest movement among the centres near the point's own, with the farther ones
//! bounded through the triangle inequality, so a few fast-moving centres (common in late
//! iterations) no longer force every point to be re-checked. Restarts run in parallel.
//! The scans after the product run in AVX2 code where the CPU has it (same bits either way).
//!
//! Determinism: rows are processed in fixed blocks, reductions run in block order, and every random
//! draw comes from a ChaCha8 stream seeded by [`KMeansParams::seed`]; results do not depend on the
//! number of threads.

use crate::error::{EncodeError, Result};
use crate::features::{check_fit_input, Features};
use crate::linalg::{
    approx_dist_min, indices_at_most, matmul_abt, sq_dist_f64, sq_norm_f32, with_avx2, BLOCK, LANES,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of [`KMeans::fit`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KMeansParams {
    /// Number of clusters.
    pub k: usize,
    /// Maximum Lloyd iterations per restart.
    pub iterations: usize,
    /// Independent k-means++ restarts; the lowest inertia wins.
    pub restarts: usize,
    /// Seed of the random stream.
    pub seed: u64,
    /// Stop when the summed squared centre shift is at most `tolerance` times the mean per-column
    /// variance of the data (scikit-learn's convention); 0 stops only when labels stop changing.
    pub tolerance: f64,
}

impl Default for KMeansParams {
    fn default() -> Self {
        Self {
            k: 8,
            iterations: 100,
            restarts: 1,
            seed: 0,
            tolerance: 1e-4,
        }
    }
}

/// A fitted k-means codebook.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KMeans {
    /// The `k x dim` centres.
    pub centroids: Features,
    /// Sum of squared distances of the training points to their centres.
    pub inertia: f64,
    /// Lloyd iterations run by the winning restart.
    pub iterations_run: usize,
}

impl KMeans {
    /// Fit by k-means++ seeding and Lloyd iterations, keeping the best of `restarts` runs.
    pub fn fit(x: &Features, p: &KMeansParams) -> Result<KMeans> {
        Ok(Self::fit_with_labels(x, p)?.0)
    }

    /// [`KMeans::fit`] plus the final labels of the training rows (saves a full assignment pass).
    pub(crate) fn fit_with_labels(x: &Features, p: &KMeansParams) -> Result<(KMeans, Vec<u32>)> {
        if p.k == 0 {
            return Err(crate::error::invalid("k", "must be positive"));
        }
        if p.restarts == 0 {
            return Err(crate::error::invalid("restarts", "must be positive"));
        }
        if p.tolerance.is_nan() || p.tolerance < 0.0 {
            return Err(crate::error::invalid("tolerance", "must be >= 0"));
        }
        check_fit_input(x, "k-means training data", p.k)?;
        let tol_abs = p.tolerance * mean_column_variance(x);
        // Restarts are independent (one random stream each), so they run in parallel: a single
        // run's parallel passes are short and leave cores idle at every iteration's barrier.
        // The winner is picked in restart order afterwards, as a serial loop would.
        let runs: Vec<(KMeans, Vec<u32>)> = (0..p.restarts)
            .into_par_iter()
            .map(|r| {
                let mut rng = restart_rng(p.seed, r as u64);
                let init = plus_plus(x, p.k, &mut rng);
                lloyd_with_labels(x, init, p.iterations, tol_abs)
            })
            .collect();
        let mut best: Option<(KMeans, Vec<u32>)> = None;
        for run in runs {
            if best.as_ref().is_none_or(|b| run.0.inertia < b.0.inertia) {
                best = Some(run);
            }
        }
        Ok(best.expect("restarts >= 1"))
    }

    /// Fit by mini-batch k-means (Sculley 2010) for very large samples.
    pub fn fit_minibatch(x: &Features, p: &MiniBatchParams) -> Result<KMeans> {
        minibatch(x, p)
    }

    /// Number of centres.
    pub fn k(&self) -> usize {
        self.centroids.rows()
    }

    /// Index of the nearest centre of every row of `x`.
    pub fn assign(&self, x: &Features) -> Result<Vec<u32>> {
        Ok(self.assign_with_distances(x)?.0)
    }

    /// Nearest centre and exact squared distance to it, for every row of `x`.
    pub fn assign_with_distances(&self, x: &Features) -> Result<(Vec<u32>, Vec<f64>)> {
        x.check_dim("k-means input", self.centroids.dim)?;
        x.check_finite("k-means input")?;
        Ok(nearest(x, &self.centroids))
    }
}

/// Parameters of [`KMeans::fit_minibatch`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MiniBatchParams {
    /// Number of clusters.
    pub k: usize,
    /// Points per mini-batch (drawn uniformly with replacement).
    pub batch_size: usize,
    /// Number of mini-batches.
    pub iterations: usize,
    /// Rows drawn (without replacement) for the k-means++ seeding.
    pub init_size: usize,
    /// Seed of the random stream.
    pub seed: u64,
}

impl Default for MiniBatchParams {
    fn default() -> Self {
        Self {
            k: 8,
            batch_size: 4096,
            iterations: 200,
            init_size: 30_000,
            seed: 0,
        }
    }
}

fn restart_rng(seed: u64, restart: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(restart);
    rng
}

fn mean_column_variance(x: &Features) -> f64 {
    let m = x.mean();
    let mut v = 0.0;
    for r in x.iter_rows() {
        for (a, &b) in r.iter().zip(&m) {
            let d = *a as f64 - b;
            v += d * d;
        }
    }
    v / (x.rows() as f64 * x.dim as f64)
}

/// Exact nearest centre (lowest index on ties) and squared distance of every row of `x`.
///
/// Blocked f32 product for the cross term, on coordinates shifted by the centres' mean to keep the
/// norms (and so the rounding bound) small, then exact f64 re-scoring of the candidates.
pub fn nearest(x: &Features, c: &Features) -> (Vec<u32>, Vec<f64>) {
    let (labels, dists, _) = assign_rows(x, None, c, false);
    (labels, dists)
}

/// [`nearest`] for the rows `rows` of `x` (all rows when `None`); with `second`, also a rigorous
/// lower bound of the distance (not squared) from each row to its second-nearest centre, for the
/// Hamerly bounds of [`lloyd_with_labels`] (0 when `second` is false).
fn assign_rows(
    x: &Features,
    rows: Option<&[u32]>,
    c: &Features,
    second: bool,
) -> (Vec<u32>, Vec<f64>, Vec<f64>) {
    let n = rows.map_or(x.rows(), |r| r.len());
    let d = x.dim;
    let k = c.rows();
    let shift: Vec<f32> = c.mean().iter().map(|&v| v as f32).collect();
    let mut cs = c.data.clone();
    for row in cs.chunks_exact_mut(d) {
        row.iter_mut().zip(&shift).for_each(|(v, s)| *v -= s);
    }
    let cn: Vec<f32> = cs.chunks_exact(d).map(sq_norm_f32).collect();
    let cmax = cn.iter().cloned().fold(0.0f32, f32::max);
    // Largest unshifted centre norm: bounds the rounding of the shift itself (second bound only).
    let craw = c
        .iter_rows()
        .map(|r| sq_norm_f32(r).sqrt())
        .fold(0.0f32, f32::max) as f64;
    // Rounding bound of a length-d f32 dot product plus the two norms, doubled for safety.
    let unit = 4.0 * (d as f32 + 2.0) * f32::EPSILON;
    let mut labels = vec![0u32; n];
    let mut dists = vec![0.0f64; n];
    let mut seconds = vec![0.0f64; if second { n } else { 0 }];
    let mut sec_chunks: Vec<&mut [f64]> = if second {
        seconds.chunks_mut(BLOCK).collect()
    } else {
        (0..n.div_ceil(BLOCK)).map(|_| &mut [][..]).collect()
    };
    let row_of = |i: usize| rows.map_or(i, |r| r[i] as usize);
    labels
        .par_chunks_mut(BLOCK)
        .zip(dists.par_chunks_mut(BLOCK))
        .zip(sec_chunks.par_iter_mut())
        .enumerate()
        .for_each_init(
            // Scratch reused across blocks: a fresh 4 MB score block per call costs page faults.
            || (Vec::new(), Vec::new(), Vec::new()),
            |(xs, scores, cand): &mut (Vec<f32>, Vec<f32>, Vec<u32>), (b, ((lab, dis), sec))| {
                with_avx2(
                    #[inline(always)]
                    || {
                        let start = b * BLOCK;
                        let m = lab.len();
                        xs.clear();
                        for i in start..start + m {
                            xs.extend_from_slice(x.row(row_of(i)));
                        }
                        for row in xs.chunks_exact_mut(d) {
                            row.iter_mut().zip(&shift).for_each(|(v, s)| *v -= s);
                        }
                        scores.resize(m * k, 0.0);
                        matmul_abt(xs, m, d, &cs, k, &mut scores[..m * k]);
                        for r in 0..m {
                            let s = &mut scores[r * k..(r + 1) * k];
                            let xn = sq_norm_f32(&xs[r * d..(r + 1) * d]);
                            let amin = approx_dist_min(&cn, s);
                            let err = 2.0 * unit * (xn + cmax) + f32::MIN_POSITIVE;
                            let thr = amin + err;
                            let xr = x.row(row_of(start + r));
                            cand.clear();
                            indices_at_most(s, thr, cand);
                            let mut best = (u32::MAX, f64::INFINITY);
                            for &j in cand.iter() {
                                let e = sq_dist_f64(xr, c.row(j as usize));
                                if e < best.1 {
                                    best = (j, e);
                                }
                            }
                            if best.0 == u32::MAX {
                                // Only reachable with overflowing f32 scores: fall back to a full scan.
                                for j in 0..k {
                                    let e = sq_dist_f64(xr, c.row(j));
                                    if e < best.1 || best.0 == u32::MAX {
                                        best = (j as u32, e);
                                    }
                                }
                            }
                            lab[r] = best.0;
                            dis[r] = best.1;
                            if second {
                                // min over j != label of the approximate scores, less their error.
                                s[best.0 as usize] = f32::INFINITY;
                                let a2 = min_f32(s) as f64;
                                let d2 = a2 + xn as f64 - err as f64;
                                let xraw = sq_norm_f32(xr).sqrt() as f64;
                                // The f32 shift rounds each coordinate by <= eps |v|: distance error
                                // <= eps (||x|| + ||c||); four times that, plus a relative margin.
                                let slack = 4.0 * f32::EPSILON as f64 * (xraw + craw);
                                let l = d2.max(0.0).sqrt() * (1.0 - 1e-6) - slack;
                                sec[r] = if l.is_finite() { l.max(0.0) } else { 0.0 };
                            }
                        }
                    },
                )
            },
        );
    (labels, dists, seconds)
}

/// Minimum of a slice, lane-wise (see [`approx_dist_min`]).
#[inline(always)]
fn min_f32(s: &[f32]) -> f32 {
    let mut lanes = [f32::INFINITY; LANES];
    let mut ch = s.chunks_exact(LANES);
    for v in ch.by_ref() {
        for l in 0..LANES {
            lanes[l] = if v[l] < lanes[l] { v[l] } else { lanes[l] };
        }
    }
    let m = lanes.iter().cloned().fold(f32::INFINITY, f32::min);
    ch.remainder().iter().cloned().fold(m, f32::min)
}

/// k-means++ seeding: `k` rows of `x` drawn with probability proportional to the squared distance
/// to the nearest centre chosen so far. Requires `1 <= k <= x.rows()`.
pub fn plus_plus(x: &Features, k: usize, rng: &mut ChaCha8Rng) -> Features {
    let n = x.rows();
    let d = x.dim;
    let first = rng.random_range(0..n);
    let mut centres: Vec<usize> = vec![first];
    let mut dist: Vec<f64> = (0..n)
        .map(|i| sq_dist_f64(x.row(i), x.row(first)))
        .collect();
    let mut owner = vec![0u32; n];
    let nb = n.div_ceil(BLOCK);
    let mut bsum: Vec<f64> = dist.chunks(BLOCK).map(|c| c.iter().sum()).collect();
    let mut cc = Vec::with_capacity(k);
    for j in 1..k {
        let total: f64 = bsum.iter().sum();
        let idx = if total > 0.0 {
            let mut r = rng.random::<f64>() * total;
            let mut b = 0;
            while b + 1 < nb && r >= bsum[b] {
                r -= bsum[b];
                b += 1;
            }
            let lo = b * BLOCK;
            let hi = (lo + BLOCK).min(n);
            let mut pick = None;
            for (i, &di) in dist.iter().enumerate().take(hi).skip(lo) {
                if di > 0.0 {
                    pick = Some(i);
                    if r < di {
                        break;
                    }
                    r -= di;
                }
            }
            // A block with positive sum always has a positive entry; fall back to any point.
            pick.unwrap_or(lo)
        } else {
            // Every point coincides with a centre: duplicates are repaired by Lloyd.
            rng.random_range(0..n)
        };
        centres.push(idx);
        let cnew = x.row(idx);
        cc.clear();
        cc.extend(centres[..j].iter().map(|&m| sq_dist_f64(cnew, x.row(m))));
        let cc = &cc;
        dist.par_chunks_mut(BLOCK)
            .zip(owner.par_chunks_mut(BLOCK))
            .zip(bsum.par_iter_mut())
            .enumerate()
            .for_each(|(b, ((dc, oc), bs))| {
                with_avx2(
                    #[inline(always)]
                    || {
                        let lo = b * BLOCK;
                        let mut changed = false;
                        for (t, (di, oi)) in dc.iter_mut().zip(oc.iter_mut()).enumerate() {
                            if cc[*oi as usize] >= 4.0 * *di {
                                continue;
                            }
                            let nd = sq_dist_f64(&x.data[(lo + t) * d..(lo + t + 1) * d], cnew);
                            if nd < *di {
                                *di = nd;
                                *oi = j as u32;
                                changed = true;
                            }
                        }
                        if changed {
                            *bs = dc.iter().sum();
                        }
                    },
                )
            });
    }
    x.select(&centres)
}

/// Lloyd iterations from `init`; a final assignment makes labels and inertia match the returned
/// centres.
///
/// Assignments after the first use Hamerly's bounds (Hamerly 2010, "Making k-means even faster",
/// Alg. 2): an upper bound `u_i` on the distance to the assigned centre and a lower bound `l_i` on
/// the distance to every other centre, loosened by the centre movements; a point whose
/// `u_i < max(l_i, s(a_i))` (`s` = half the distance to the nearest other centre) provably keeps
/// its centre and is skipped. The tests carry a relative slack far above f64 rounding, so every
/// label is the one [`nearest`] would return, and distances come from the same f64 function:
/// results are bit-identical to plain Lloyd, only faster once few points move.
fn lloyd_with_labels(
    x: &Features,
    init: Features,
    iterations: usize,
    tol_abs: f64,
) -> (KMeans, Vec<u32>) {
    let k = init.rows();
    let mut c = init;
    let (mut labels, d2, mut lower) = assign_rows(x, None, &c, true);
    let mut upper: Vec<f64> = d2.iter().map(|v| v.sqrt() * (1.0 + 1e-12)).collect();
    // Whether `labels` belong to the current `c`; false after an update until reassigned.
    let mut fresh = true;
    let mut old: Option<Features> = None;
    let mut prev: Option<Vec<u32>> = None;
    let mut run = 0;
    for _ in 0..iterations {
        if !fresh {
            hamerly_step(
                x,
                old.as_ref().expect("set on update"),
                &c,
                &mut labels,
                &mut upper,
                &mut lower,
            );
            fresh = true;
        }
        if prev.as_ref() == Some(&labels) {
            break;
        }
        run += 1;
        let newc = update_centroids(x, &labels, &c, k);
        let shift: f64 = (0..k).map(|j| sq_dist_f64(newc.row(j), c.row(j))).sum();
        old = Some(std::mem::replace(&mut c, newc));
        fresh = false;
        prev = Some(labels.clone());
        if shift <= tol_abs && tol_abs > 0.0 {
            break;
        }
    }
    if !fresh {
        hamerly_step(
            x,
            old.as_ref().expect("set on update"),
            &c,
            &mut labels,
            &mut upper,
            &mut lower,
        );
    }
    let inertia = exact_dists(x, &labels, &c).iter().sum();
    let km = KMeans {
        centroids: c,
        inertia,
        iterations_run: run,
    };
    (km, labels)
}

/// Exact f64 squared distance of every row to its labelled centre (as [`nearest`] computes it).
fn exact_dists(x: &Features, labels: &[u32], c: &Features) -> Vec<f64> {
    let mut out = vec![0.0f64; labels.len()];
    out.par_chunks_mut(BLOCK)
        .zip(labels.par_chunks(BLOCK))
        .enumerate()
        .for_each(|(b, (o, l))| {
            for (t, (ov, &lv)) in o.iter_mut().zip(l).enumerate() {
                *ov = sq_dist_f64(x.row(b * BLOCK + t), c.row(lv as usize));
            }
        });
    out
}

/// Neighbours kept per centre for the local re-scan of [`hamerly_step`].
const NEIGHBOURS: usize = 48;

/// Neighbour-list prefix lengths `L` tried by [`Nb::lower`].
const STEPS: [usize; 7] = [1, 2, 4, 8, 16, 32, NEIGHBOURS];
// `Nb::lower` reduces the `STEPS.len() + 1` steps in pairs.
const _: () = assert!(STEPS.len() % 2 == 1);

/// What [`hamerly_step`] knows about one centre `a` after a move.
struct Nb {
    /// Half the distance to the nearest other centre, rounded down.
    half: f64,
    /// The nearest `NEIGHBOURS` other centres as (distance, index), ascending.
    list: Vec<(f64, u32)>,
    /// Distance of the nearest centre not in `list` (infinite when all are).
    beyond: f64,
    /// Per prefix length `L` of [`STEPS`]: the largest movement among the first `L` neighbours
    /// and the distance of neighbour `L` (rounded down); last, the largest movement of all others
    /// with an infinite distance (Hamerly's own update).
    steps: [(f64, f64); STEPS.len() + 1],
}

impl Nb {
    /// Lower bound on the distance from a point to every centre but `a` after the move, from the
    /// bound `l` it had before and an upper bound `u` on its distance to the moved `a`. A centre
    /// among the first `L` neighbours is at least `l - M_L` away (it moved at most `M_L`); one
    /// beyond them is at least `D_L - u` away (triangle inequality through `a`). Hamerly's update
    /// `l - max movement` is the case `L = K - 1`; a few fast-moving centres no longer loosen the
    /// bounds of the points far from them.
    #[inline(always)]
    fn lower(&self, l: f64, u: f64) -> f64 {
        // Plain comparisons, not f64::max / min: no NaN can occur, and they compile to single
        // instructions; two accumulators halve the dependency chain.
        let step = |&(m, d): &(f64, f64)| {
            let (a, b) = (l - m, d - u);
            if a < b {
                a
            } else {
                b
            }
        };
        let pick = |a: f64, b: f64| if a > b { a } else { b };
        let s = &self.steps;
        let mut x = step(&s[0]);
        let mut y = step(&s[1]);
        for p in s[2..].chunks_exact(2) {
            x = pick(x, step(&p[0]));
            y = pick(y, step(&p[1]));
        }
        pick(x, y)
    }
}

/// Reassign after the centres moved from `old` to `c`, skipping points whose bounds prove their
/// label unchanged (see [`lloyd_with_labels`]); updates `labels` and both bounds in place.
///
/// A point that fails the test is first re-scanned locally: a centre j can only beat the assigned
/// centre a when `||c_a - c_j|| < 2 ||x - c_a||` (Elkan 2003, lemma 1), and with K centres spread
/// over many clusters that leaves a handful, taken from a's sorted neighbour list. Only points
/// whose radius runs past the stored list go through the blocked product of [`assign_rows`].
fn hamerly_step(
    x: &Features,
    old: &Features,
    c: &Features,
    labels: &mut [u32],
    upper: &mut [f64],
    lower: &mut [f64],
) {
    let k = c.rows();
    // Centre movements, rounded up.
    let mv: Vec<f64> = (0..k)
        .map(|j| sq_dist_f64(c.row(j), old.row(j)).sqrt() * (1.0 + 1e-12))
        .collect();
    let (mut m1, mut m2, mut arg) = (0.0f64, 0.0f64, usize::MAX);
    for (j, &v) in mv.iter().enumerate() {
        if v > m1 {
            m2 = m1;
            m1 = v;
            arg = j;
        } else if v > m2 {
            m2 = v;
        }
    }
    // Per centre: half the distance to the nearest other centre (rounded down), the nearest
    // `NEIGHBOURS` others sorted by (distance, index), the next distance beyond the list, and the
    // (movement, distance) steps of the lower-bound update (see `Nb::lower`).
    // Centre-centre distances, each computed once (the squared distance is symmetric bit for
    // bit: only the sign of each difference changes).
    let mut cd = vec![0.0f64; k * k];
    for j in 0..k {
        for t in j + 1..k {
            let v = sq_dist_f64(c.row(j), c.row(t)).sqrt();
            cd[j * k + t] = v;
            cd[t * k + j] = v;
        }
    }
    let cd = &cd;
    let nbs: Vec<Nb> = (0..k)
        .into_par_iter()
        .map(|j| {
            with_avx2(
                #[inline(always)]
                || {
                    // Non-negative f64s order as their bit patterns: sort packed integer keys.
                    let mut keys: Vec<u128> = (0..k)
                        .filter(|&t| t != j)
                        .map(|t| ((cd[j * k + t].to_bits() as u128) << 32) | t as u128)
                        .collect();
                    let beyond = if keys.len() > NEIGHBOURS {
                        keys.select_nth_unstable(NEIGHBOURS);
                        let b = f64::from_bits((keys[NEIGHBOURS] >> 32) as u64);
                        keys.truncate(NEIGHBOURS);
                        b
                    } else {
                        f64::INFINITY
                    };
                    keys.sort_unstable();
                    let all: Vec<(f64, u32)> = keys
                        .iter()
                        .map(|&v| (f64::from_bits((v >> 32) as u64), v as u32))
                        .collect();
                    let half = all
                        .first()
                        .map_or(f64::INFINITY, |v| 0.5 * v.0 * (1.0 - 1e-12));
                    let m_all = if j == arg { m2 } else { m1 };
                    let mut steps = [(m_all, f64::INFINITY); STEPS.len() + 1];
                    let mut pm = 0.0f64;
                    let mut next = 0;
                    for (s, &len) in STEPS.iter().enumerate() {
                        let len = len.min(all.len());
                        while next < len {
                            pm = pm.max(mv[all[next].1 as usize]);
                            next += 1;
                        }
                        let dl = all.get(len).map_or(beyond, |v| v.0);
                        steps[s] = (pm, dl * (1.0 - 1e-12));
                    }
                    Nb {
                        half,
                        list: all,
                        beyond,
                        steps,
                    }
                },
            )
        })
        .collect();
    let flagged: Vec<Vec<u32>> = labels
        .par_chunks_mut(BLOCK)
        .zip(upper.par_chunks_mut(BLOCK))
        .zip(lower.par_chunks_mut(BLOCK))
        .enumerate()
        .map(|(b, ((lab, up), lo))| {
            let blk = Block {
                x,
                c,
                mv: &mv,
                nbs: &nbs,
                start: b * BLOCK,
            };
            with_avx2(
                #[inline(always)]
                || match x.dim {
                    1 => blk.scan::<1>(lab, up, lo),
                    2 => blk.scan::<2>(lab, up, lo),
                    3 => blk.scan::<3>(lab, up, lo),
                    4 => blk.scan::<4>(lab, up, lo),
                    5 => blk.scan::<5>(lab, up, lo),
                    6 => blk.scan::<6>(lab, up, lo),
                    7 => blk.scan::<7>(lab, up, lo),
                    8 => blk.scan::<8>(lab, up, lo),
                    _ => blk.scan::<0>(lab, up, lo),
                },
            )
        })
        .collect();
    let rows: Vec<u32> = flagged.into_iter().flatten().collect();
    if rows.is_empty() {
        return;
    }
    let (lab, d2, sec) = assign_rows(x, Some(&rows), c, true);
    for (t, &i) in rows.iter().enumerate() {
        let i = i as usize;
        labels[i] = lab[t];
        upper[i] = d2[t].sqrt() * (1.0 + 1e-12);
        lower[i] = sec[t];
    }
}

/// The shared inputs of one row block of [`hamerly_step`]'s per-point pass.
struct Block<'a> {
    x: &'a Features,
    c: &'a Features,
    /// Centre movements, rounded up.
    mv: &'a [f64],
    nbs: &'a [Nb],
    /// First row of the block.
    start: usize,
}

impl Block<'_> {
    /// Update the labels and bounds of the block's rows (see [`hamerly_step`]); returns the rows
    /// left for the blocked product. `D` is the row width when known at compile time (0: the
    /// runtime width), so that the 5-D distances of the SG vocabulary unroll.
    #[inline(always)]
    fn scan<const D: usize>(&self, lab: &mut [u32], up: &mut [f64], lo: &mut [f64]) -> Vec<u32> {
        let (x, c, mv, nbs) = (self.x, self.c, self.mv, self.nbs);
        let d = if D > 0 { D } else { x.dim };
        // Skip test with a relative slack ~1e6 times f64 rounding (see `lloyd_with_labels`).
        let proven = |u: f64, z: f64| u + 1e-9 * (u + z.abs()) < z;
        let mut f = Vec::new();
        for (t, ((la, u), l)) in lab
            .iter_mut()
            .zip(up.iter_mut())
            .zip(lo.iter_mut())
            .enumerate()
        {
            let a = *la as usize;
            let nb = &nbs[a];
            *u += mv[a];
            let lold = *l;
            *l = nb.lower(lold, *u);
            let (half, list, beyond) = (nb.half, &nb.list, nb.beyond);
            let z = half.max(*l);
            if proven(*u, z) {
                continue;
            }
            let i = self.start + t;
            let xr = &x.data[i * d..i * d + d];
            let ea = sq_dist_f64(xr, &c.data[a * d..a * d + d]);
            let ua = ea.sqrt() * (1.0 + 1e-12);
            *u = ua;
            // A tighter upper bound also tightens the distance steps of the bound.
            *l = nb.lower(lold, ua);
            let z = half.max(*l);
            if proven(ua, z) {
                continue;
            }
            // Centres farther than `lim` from c_a are provably farther from x than
            // c_a by a relative margin well above rounding.
            let lim = 2.0 * ua * (1.0 + 1e-9);
            let mut next = beyond;
            let mut best = (ea, a as u32);
            let mut second = f64::INFINITY;
            for &(dj, j) in list.iter() {
                if dj >= lim {
                    next = dj;
                    break;
                }
                let e = sq_dist_f64(xr, &c.data[j as usize * d..j as usize * d + d]);
                // Lowest index on exact ties, as in `nearest`.
                if e < best.0 || (e == best.0 && j < best.1) {
                    second = best.0;
                    best = (e, j);
                } else if e < second {
                    second = e;
                }
            }
            if next < lim {
                // The radius runs past the stored neighbours: full product.
                f.push(i as u32);
                continue;
            }
            *la = best.1;
            *u = best.0.sqrt() * (1.0 + 1e-12);
            let lb = second.sqrt().min(next - ua) * (1.0 - 1e-9);
            *l = if lb.is_finite() { lb.max(0.0) } else { 0.0 };
        }
        f
    }
}

/// Per-cluster sums (f64, in row order) and counts of the rows of `x`; `D` is the row width when
/// known at compile time (0: runtime), which unrolls the inner loop for low-dimensional data.
#[inline(always)]
fn accumulate<const D: usize>(
    x: &Features,
    labels: &[u32],
    sums: &mut [f64],
    counts: &mut [usize],
) {
    let d = if D > 0 { D } else { x.dim };
    for (r, &l) in x.data.chunks_exact(d).zip(labels) {
        let l = l as usize;
        counts[l] += 1;
        for (s, &v) in sums[l * d..l * d + d].iter_mut().zip(&r[..d]) {
            *s += v as f64;
        }
    }
}

/// Means of the assigned points in f64; an empty cluster takes the point farthest from its centre
/// (the point leaves its old cluster, as in scikit-learn's relocation).
fn update_centroids(x: &Features, labels: &[u32], cur: &Features, k: usize) -> Features {
    let d = x.dim;
    let mut sums = vec![0.0f64; k * d];
    let mut counts = vec![0usize; k];
    match d {
        1 => accumulate::<1>(x, labels, &mut sums, &mut counts),
        2 => accumulate::<2>(x, labels, &mut sums, &mut counts),
        3 => accumulate::<3>(x, labels, &mut sums, &mut counts),
        4 => accumulate::<4>(x, labels, &mut sums, &mut counts),
        5 => accumulate::<5>(x, labels, &mut sums, &mut counts),
        6 => accumulate::<6>(x, labels, &mut sums, &mut counts),
        7 => accumulate::<7>(x, labels, &mut sums, &mut counts),
        8 => accumulate::<8>(x, labels, &mut sums, &mut counts),
        _ => accumulate::<0>(x, labels, &mut sums, &mut counts),
    }
    let empty: Vec<usize> = (0..k).filter(|&j| counts[j] == 0).collect();
    if !empty.is_empty() {
        // Distances to the current centres, computed only when a repair needs them.
        let dists = exact_dists(x, labels, cur);
        let mut order: Vec<usize> = (0..x.rows()).collect();
        // Farthest first; index order breaks ties so the repair is deterministic.
        order.sort_by(|&a, &b| dists[b].total_cmp(&dists[a]).then(a.cmp(&b)));
        let mut it = order.into_iter();
        for &j in &empty {
            // Take the farthest point whose cluster keeps at least one member.
            for i in it.by_ref() {
                let old = labels[i] as usize;
                if counts[old] > 1 {
                    counts[old] -= 1;
                    for (s, &v) in sums[old * d..(old + 1) * d].iter_mut().zip(x.row(i)) {
                        *s -= v as f64;
                    }
                    counts[j] = 1;
                    for (s, &v) in sums[j * d..(j + 1) * d].iter_mut().zip(x.row(i)) {
                        *s = v as f64;
                    }
                    break;
                }
            }
        }
    }
    let mut out = Features::zeros(k, d);
    for j in 0..k {
        let n = counts[j].max(1) as f64;
        for (o, s) in out.row_mut(j).iter_mut().zip(&sums[j * d..(j + 1) * d]) {
            *o = (s / n) as f32;
        }
    }
    out
}

fn minibatch(x: &Features, p: &MiniBatchParams) -> Result<KMeans> {
    if p.k == 0 || p.batch_size == 0 {
        return Err(crate::error::invalid("k, batch_size", "must be positive"));
    }
    check_fit_input(x, "mini-batch k-means training data", p.k)?;
    let n = x.rows();
    let d = x.dim;
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let init_size = p.init_size.clamp(p.k, n);
    let init_idx = rand::seq::index::sample(&mut rng, n, init_size).into_vec();
    let sample = x.select(&init_idx);
    let init = plus_plus(&sample, p.k, &mut rng);
    let mut c: Vec<f64> = init.data.iter().map(|&v| v as f64).collect();
    let mut cf = init;
    let mut counts = vec![0u64; p.k];
    for _ in 0..p.iterations {
        let idx: Vec<usize> = (0..p.batch_size).map(|_| rng.random_range(0..n)).collect();
        let batch = x.select(&idx);
        let (labels, _) = nearest(&batch, &cf);
        // Per-centre learning rate 1 / (points seen), applied point by point (Sculley, Alg. 1).
        for (r, &l) in batch.iter_rows().zip(&labels) {
            let l = l as usize;
            counts[l] += 1;
            let eta = 1.0 / counts[l] as f64;
            for (cv, &v) in c[l * d..(l + 1) * d].iter_mut().zip(r) {
                *cv += eta * (v as f64 - *cv);
            }
        }
        for (o, &v) in cf.data.iter_mut().zip(&c) {
            *o = v as f32;
        }
    }
    let (_, dists) = nearest(x, &cf);
    Ok(KMeans {
        centroids: cf,
        inertia: dists.iter().sum(),
        iterations_run: p.iterations,
    })
}

/// Draw `k` distinct rows of `x` uniformly as a random-word codebook (EDBCF's view-based stage).
pub fn random_codebook(x: &Features, k: usize, seed: u64) -> Result<Features> {
    if k == 0 {
        return Err(crate::error::invalid("k", "must be positive"));
    }
    if x.rows() < k {
        return Err(EncodeError::TooFewRows {
            what: "random codebook",
            needed: k,
            got: x.rows(),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut idx = rand::seq::index::sample(&mut rng, x.rows(), k).into_vec();
    idx.sort_unstable();
    Ok(x.select(&idx))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    /// `k` tight blobs at distance ~10 apart in `d` dimensions, `m` points each.
    pub(crate) fn blobs(k: usize, m: usize, d: usize, sd: f64, seed: u64) -> (Features, Features) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut centres = Features::zeros(k, d);
        for j in 0..k {
            for (t, v) in centres.row_mut(j).iter_mut().enumerate() {
                *v = if t == j % d {
                    10.0 * (1 + j / d) as f32
                } else {
                    0.0
                };
            }
        }
        let noise = Normal::new(0.0, sd).unwrap();
        let mut data = Vec::with_capacity(k * m * d);
        for i in 0..k * m {
            for &c in centres.row(i % k) {
                data.push(c + noise.sample(&mut rng) as f32);
            }
        }
        (Features::new(data, d).unwrap(), centres)
    }

    #[test]
    fn recovers_separated_clusters() {
        let (x, truth) = blobs(5, 60, 3, 0.3, 1);
        let p = KMeansParams {
            k: 5,
            restarts: 3,
            seed: 7,
            ..Default::default()
        };
        let km = KMeans::fit(&x, &p).unwrap();
        // Every true centre has a fitted centre within 0.2 (the mean of 60 points of sd 0.3).
        for t in truth.iter_rows() {
            let best = km
                .centroids
                .iter_rows()
                .map(|c| sq_dist_f64(c, t).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(best < 0.2, "centre {t:?} missed by {best}");
        }
        // Points generated from the same blob share a label.
        let labels = km.assign(&x).unwrap();
        for i in 5..x.rows() {
            assert_eq!(labels[i], labels[i % 5]);
        }
    }

    #[test]
    fn deterministic_per_seed() {
        let (x, _) = blobs(4, 50, 4, 2.0, 3);
        let p = KMeansParams {
            k: 6,
            seed: 11,
            ..Default::default()
        };
        let a = KMeans::fit(&x, &p).unwrap();
        let b = KMeans::fit(&x, &p).unwrap();
        assert_eq!(
            bincode::serialize(&a).unwrap(),
            bincode::serialize(&b).unwrap()
        );
        let c = KMeans::fit(&x, &KMeansParams { seed: 12, ..p }).unwrap();
        assert_ne!(a.centroids, c.centroids);
    }

    #[test]
    fn nearest_matches_brute_force() {
        let (x, _) = blobs(3, 40, 5, 3.0, 5);
        let (c, _) = blobs(7, 1, 5, 4.0, 6);
        let (lab, dis) = nearest(&x, &c);
        for i in 0..x.rows() {
            let (bj, bd) = (0..c.rows())
                .map(|j| (j, sq_dist_f64(x.row(i), c.row(j))))
                .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            assert_eq!(lab[i] as usize, bj);
            assert_eq!(dis[i], bd);
        }
    }

    #[test]
    fn inertia_never_increases_and_no_empty_clusters() {
        let (x, _) = blobs(3, 30, 2, 1.0, 9);
        // Five duplicated points force empty clusters for k = 8 after seeding duplicates.
        let mut data = x.data.clone();
        for _ in 0..5 {
            data.extend_from_slice(&[100.0, 100.0]);
        }
        let x = Features::new(data, 2).unwrap();
        let mut last = f64::INFINITY;
        for it in 1..6 {
            let p = KMeansParams {
                k: 8,
                iterations: it,
                tolerance: 0.0,
                seed: 2,
                ..Default::default()
            };
            let km = KMeans::fit(&x, &p).unwrap();
            assert!(km.inertia <= last + 1e-9);
            last = km.inertia;
            let labels = km.assign(&x).unwrap();
            let used: std::collections::BTreeSet<u32> = labels.into_iter().collect();
            assert!(used.len() >= 4);
        }
    }

    /// Plain Lloyd (full assignment every iteration), the reference for the Hamerly path.
    fn lloyd_plain(x: &Features, init: Features, iterations: usize) -> KMeans {
        let k = init.rows();
        let mut c = init;
        let mut prev: Option<Vec<u32>> = None;
        let mut run = 0;
        for _ in 0..iterations {
            let (labels, _) = nearest(x, &c);
            if prev.as_ref() == Some(&labels) {
                break;
            }
            run += 1;
            c = update_centroids(x, &labels, &c, k);
            prev = Some(labels);
        }
        let (_, dists) = nearest(x, &c);
        KMeans {
            centroids: c,
            inertia: dists.iter().sum(),
            iterations_run: run,
        }
    }

    #[test]
    fn hamerly_bounds_match_plain_lloyd_bit_for_bit() {
        // Overlapping blobs: many points change centre over many iterations.
        let (x, _) = blobs(6, 150, 5, 3.0, 21);
        // k = 80 exceeds NEIGHBOURS, so both the local re-scan and the product fallback run.
        for (k, seed) in [(9, 1u64), (17, 2), (3, 3), (80, 4)] {
            let mut rng = restart_rng(seed, 0);
            let init = plus_plus(&x, k, &mut rng);
            let (fast, labels) = lloyd_with_labels(&x, init.clone(), 40, 0.0);
            let slow = lloyd_plain(&x, init, 40);
            assert!(fast.iterations_run > 3, "k = {k}: too easy a case");
            assert_eq!(labels, nearest(&x, &fast.centroids).0, "k = {k}");
            assert_eq!(fast, slow, "k = {k}");
        }
    }

    #[test]
    fn parallel_restarts_keep_the_first_lowest_inertia() {
        let (x, _) = blobs(5, 80, 5, 2.5, 13);
        let p = KMeansParams {
            k: 12,
            restarts: 4,
            seed: 5,
            ..Default::default()
        };
        let tol_abs = p.tolerance * mean_column_variance(&x);
        // The serial reference: restarts in order, a later one wins only when strictly better.
        let mut best: Option<KMeans> = None;
        let mut inertias = Vec::new();
        for r in 0..p.restarts {
            let init = plus_plus(&x, p.k, &mut restart_rng(p.seed, r as u64));
            let run = lloyd_with_labels(&x, init, p.iterations, tol_abs).0;
            inertias.push(run.inertia);
            if best.as_ref().is_none_or(|b| run.inertia < b.inertia) {
                best = Some(run);
            }
        }
        assert!(inertias.windows(2).any(|w| w[0] != w[1]), "restarts agree");
        assert_eq!(KMeans::fit(&x, &p).unwrap(), best.unwrap());
    }

    #[test]
    fn second_nearest_lower_bound_holds() {
        let (x, _) = blobs(4, 50, 6, 2.0, 8);
        let (c, _) = blobs(11, 1, 6, 3.0, 9);
        let rows: Vec<u32> = (0..x.rows() as u32).step_by(3).collect();
        let (lab, dis, sec) = assign_rows(&x, Some(&rows), &c, true);
        for (t, &i) in rows.iter().enumerate() {
            let xr = x.row(i as usize);
            let mut d: Vec<(f64, usize)> = (0..c.rows())
                .map(|j| (sq_dist_f64(xr, c.row(j)), j))
                .collect();
            d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            assert_eq!(lab[t] as usize, d[0].1);
            assert_eq!(dis[t], d[0].0);
            assert!(
                sec[t] <= d[1].0.sqrt() && sec[t] > 0.9 * d[1].0.sqrt(),
                "{t}"
            );
        }
    }

    #[test]
    fn minibatch_finds_blobs() {
        let (x, truth) = blobs(4, 500, 3, 0.2, 4);
        let p = MiniBatchParams {
            k: 4,
            batch_size: 256,
            iterations: 50,
            init_size: 1000,
            seed: 1,
        };
        let km = KMeans::fit_minibatch(&x, &p).unwrap();
        for t in truth.iter_rows() {
            let best = km
                .centroids
                .iter_rows()
                .map(|c| sq_dist_f64(c, t).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(best < 0.3, "{best}");
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let x = Features::new(vec![0.0, 1.0, f32::NAN, 2.0], 2).unwrap();
        let p = KMeansParams {
            k: 1,
            ..Default::default()
        };
        assert!(matches!(
            KMeans::fit(&x, &p),
            Err(EncodeError::NonFinite { row: 1, col: 0, .. })
        ));
        let y = Features::new(vec![0.0, 1.0], 2).unwrap();
        assert!(matches!(
            KMeans::fit(&y, &KMeansParams { k: 3, ..p }),
            Err(EncodeError::TooFewRows { .. })
        ));
    }
}
