//! LSF: the 625-D rotation-invariant local statistical feature of one sphere of interest (SOI),
//! reconstructed as the surflet-pair-relation histogram of Wahl, Hillenbrand and Hirzinger
//! (2003, "Surflet-pair-relation histograms: a statistical 3D-shape representation for rapid
//! classification", 3DIM), restricted to the oriented points inside the SOI, as Ohkita, Ohishi,
//! Furuya and Ohbuchi (2012) describe LSF (see `shared/methods/cards.md`, card 1).
//!
//! For a pair (p1, n1), (p2, n2) with d = p2 - p1 the origin is p1 when |n1.d| <= |n2.d| (else the
//! two swap), the frame is u = n1, v = d x u / |d x u|, w = u x v, and the four features are
//! alpha = atan2(w.n2, u.n2), beta = v.n2, gamma = u.d / |d| and delta = |d|, each quantised in
//! five equal intervals (Wahl's eq. 10 histogram, normalised to sum 1); bin index
//! ((i_alpha * 5 + i_beta) * 5 + i_gamma) * 5 + i_delta. delta is divided by the largest distance
//! the pair rule allows inside the SOI, so that SOIs of different radii are comparable.
//!
//! Hand-written: no crate computes surflet-pair features; the neighbour queries use kiddo.

use kiddo::{immutable::float::kdtree::ImmutableKdTree, SquaredEuclidean};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::num::NonZero;

/// Bins per feature dimension (Wahl et al. 2003 use five equal intervals).
pub const BINS: usize = 5;
/// Dimension of one LSF: 5^4 bins.
pub const LSF_DIM: usize = BINS * BINS * BINS * BINS;

/// Which point pairs of an SOI enter its histogram.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PairRule {
    /// Every unordered pair of points inside the SOI (sampled down to `max_pairs`); delta is
    /// normalised by the SOI diameter 2r.
    AllPairs,
    /// The SOI centre paired with each other point inside it; delta is normalised by the radius
    /// r, the largest centre-to-neighbour distance.
    CentreNeighbour,
}

/// Parameters of the per-shape stage: oriented points and one LSF per point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LsfParams {
    /// Oriented points sampled per shape (paper: Np = 5000).
    pub n_points: usize,
    /// Smallest SOI radius, in units of the diameter-1 bounding sphere (paper: 0.01).
    pub r_min: f64,
    /// Largest SOI radius (paper: 0.15).
    pub r_max: f64,
    /// Which pairs are histogrammed.
    pub pair_rule: PairRule,
    /// Most pairs per SOI; larger SOIs are sampled (seeded) down to this many.
    pub max_pairs: usize,
    /// Fewest neighbours an SOI holds besides its centre: a smaller SOI grows to its
    /// `min_neighbours` nearest points, so that an SOI of radius 0.01 on a sparse sampling is
    /// not empty (our choice; the paper does not say).
    pub min_neighbours: usize,
}

impl Default for LsfParams {
    fn default() -> Self {
        LsfParams {
            n_points: 5000,
            r_min: 0.01,
            r_max: 0.15,
            pair_rule: PairRule::AllPairs,
            max_pairs: 2000,
            min_neighbours: 8,
        }
    }
}

type V3 = [f64; 3];

#[inline]
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn bin(x: f64, lo: f64, hi: f64) -> usize {
    // Values on the upper edge fall in the last bin; rounding outside the range is clamped.
    let t = ((x - lo) / (hi - lo) * BINS as f64).floor();
    t.clamp(0.0, (BINS - 1) as f64) as usize
}

/// The four surflet-pair features (alpha, beta, gamma, delta) of Wahl et al. 2003, or `None` for
/// a degenerate pair (coincident points, or the line between them parallel to the origin's
/// normal). Normals must be unit length.
pub fn pair_features(p1: V3, n1: V3, p2: V3, n2: V3) -> Option<[f64; 4]> {
    let d = sub(p2, p1);
    let dist2 = dot(d, d);
    if dist2 <= 1e-24 {
        return None;
    }
    let dist = dist2.sqrt();
    // Wahl's rule: the origin is the point whose normal makes the larger angle with d.
    let (ns, nt, d) = if dot(n1, d).abs() <= dot(n2, d).abs() {
        (n1, n2, d)
    } else {
        (n2, n1, [-d[0], -d[1], -d[2]])
    };
    let u = ns;
    let v = cross(d, u);
    let vn = dot(v, v).sqrt();
    if vn <= 1e-12 * dist {
        return None;
    }
    let v = [v[0] / vn, v[1] / vn, v[2] / vn];
    let w = cross(u, v);
    let alpha = dot(w, nt).atan2(dot(u, nt));
    let beta = dot(v, nt);
    let gamma = dot(u, d) / dist;
    Some([alpha, beta, gamma, dist])
}

/// The histogram bin (0..625) of a pair whose distance is divided by `d_max`, or `None` for a
/// degenerate pair. Same bins as quantising [`pair_features`], but without the `atan2`: the
/// alpha bin follows from cos(alpha) against cos(pi/5) and cos(3 pi/5) and the sign of
/// sin(alpha), compared on squares (this is the inner loop of the whole method).
#[inline]
pub fn pair_bin(p1: V3, n1: V3, p2: V3, n2: V3, d_max: f64) -> Option<usize> {
    let d = sub(p2, p1);
    let dist2 = dot(d, d);
    if dist2 <= 1e-24 {
        return None;
    }
    let (ns, nt, d) = if dot(n1, d).abs() <= dot(n2, d).abs() {
        (n1, n2, d)
    } else {
        (n2, n1, [-d[0], -d[1], -d[2]])
    };
    let v = cross(d, ns);
    let vv = dot(v, v);
    if vv <= 1e-24 * dist2 {
        return None;
    }
    let dist = dist2.sqrt();
    let inv_v = 1.0 / vv.sqrt();
    let beta = dot(v, nt) * inv_v;
    let gamma = dot(ns, d) / dist;
    // alpha = atan2(y, x) with x = u.n2 and y = w.n2 (w = u x v / |v|).
    let x = dot(ns, nt);
    let y = dot(cross(ns, v), nt) * inv_v;
    let r2 = x * x + y * y;
    let (c1, c3) = (ALPHA_COS[0], ALPHA_COS[1]);
    // |alpha| < pi/5  <=>  x > c1 r;  |alpha| < 3pi/5  <=>  x > c3 r (c3 < 0).
    let tier = if r2 <= 1e-24 || (x > 0.0 && x * x > c1 * c1 * r2) {
        0
    } else if x >= 0.0 || x * x < c3 * c3 * r2 {
        1
    } else {
        2
    };
    // floor((alpha + pi) / (2 pi) * 5): alpha = 0 is bin 2, positive angles bins 3 and 4.
    let ia = match (tier, y >= 0.0) {
        (0, _) => 2,
        (1, true) => 3,
        (1, false) => 1,
        (_, true) => 4,
        (_, false) => 0,
    };
    let ib = bin(beta, -1.0, 1.0);
    let ig = bin(gamma, -1.0, 1.0);
    let id = bin(dist / d_max, 0.0, 1.0);
    Some(((ia * BINS + ib) * BINS + ig) * BINS + id)
}

/// cos(pi/5) and cos(3 pi/5): the alpha bin edges folded onto |alpha|.
const ALPHA_COS: [f64; 2] = [0.809_016_994_374_947_5, -0.309_016_994_374_947_4];

/// The bin of quantised features (alpha in [-pi, pi], beta and gamma in [-1, 1], delta / d_max
/// in [0, 1]); the reference for [`pair_bin`].
pub fn feature_bin(f: [f64; 4], d_max: f64) -> usize {
    let ia = bin(f[0], -std::f64::consts::PI, std::f64::consts::PI);
    let ib = bin(f[1], -1.0, 1.0);
    let ig = bin(f[2], -1.0, 1.0);
    let id = bin(f[3] / d_max, 0.0, 1.0);
    ((ia * BINS + ib) * BINS + ig) * BINS + id
}

/// An oriented point set: positions and unit normals, one per point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrientedPoints {
    /// Positions.
    pub points: Vec<V3>,
    /// Unit normals.
    pub normals: Vec<V3>,
}

/// The SOI radius of every point: drawn independently per point (per SOI) from
/// U[r_min, r_max], as card 1 reads the paper's "radius of each SOI is randomly selected".
pub fn soi_radii(n: usize, params: &LsfParams, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(0x5015);
    (0..n)
        .map(|_| {
            if params.r_max > params.r_min {
                rng.random_range(params.r_min..=params.r_max)
            } else {
                params.r_min
            }
        })
        .collect()
}

/// Computes LSFs of an oriented point set on demand: a k-d tree over the points plus each SOI's
/// radius.
pub struct LsfExtractor<'a> {
    pts: &'a OrientedPoints,
    tree: ImmutableKdTree<f64, u32, 3, 32>,
    radii: Vec<f64>,
    params: LsfParams,
    seed: u64,
}

impl<'a> LsfExtractor<'a> {
    /// Builds the k-d tree and draws the radii (seeded).
    pub fn new(pts: &'a OrientedPoints, params: &LsfParams, seed: u64) -> Self {
        LsfExtractor {
            pts,
            tree: ImmutableKdTree::new_from_slice(&pts.points),
            radii: soi_radii(pts.points.len(), params, seed),
            params: params.clone(),
            seed,
        }
    }

    /// Number of SOIs (one per point).
    pub fn len(&self) -> usize {
        self.pts.points.len()
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.pts.points.is_empty()
    }

    /// The points inside SOI `c` (centre included), sorted by index so that the pair sampling
    /// does not depend on the tree's traversal order, and the radius actually used.
    fn soi_members(&self, c: usize) -> (Vec<u32>, f64) {
        let p = self.pts.points[c];
        let r = self.radii[c];
        let mut members: Vec<u32> = self
            .tree
            .within_unsorted::<SquaredEuclidean>(&p, r * r)
            .into_iter()
            .map(|nn| nn.item)
            .collect();
        let mut r_used = r;
        let want = (self.params.min_neighbours + 1).min(self.len());
        if members.len() < want {
            if let Some(k) = NonZero::new(want) {
                let nn = self.tree.nearest_n::<SquaredEuclidean>(&p, k);
                r_used = nn.iter().map(|x| x.distance.sqrt()).fold(r, f64::max);
                members = nn.into_iter().map(|x| x.item).collect();
            }
        }
        members.sort_unstable();
        members.dedup();
        (members, r_used)
    }

    /// The LSF of SOI `c`, written into `out` (length [`LSF_DIM`]); sums to 1. An SOI without a
    /// single non-degenerate pair (all points coincident) gets the uniform histogram.
    pub fn lsf_into(&self, c: usize, out: &mut [f32]) {
        debug_assert_eq!(out.len(), LSF_DIM);
        let (counts, total) = self.counts(c);
        if total == 0 {
            out.fill(1.0 / LSF_DIM as f32);
        } else {
            let inv = 1.0 / total as f64;
            for (o, &k) in out.iter_mut().zip(counts.iter()) {
                *o = (k as f64 * inv) as f32;
            }
        }
    }

    /// The pair counts of SOI `c` per bin and their total (the LSF is `counts / total`).
    pub fn counts(&self, c: usize) -> ([u32; LSF_DIM], u32) {
        let (members, r) = self.soi_members(c);
        let mut counts = [0u32; LSF_DIM];
        let mut total = 0u32;
        let pts = &self.pts.points;
        let nrm = &self.pts.normals;
        let mut add = |i: usize, j: usize, d_max: f64| {
            if let Some(b) = pair_bin(pts[i], nrm[i], pts[j], nrm[j], d_max) {
                counts[b] += 1;
                total += 1;
            }
        };
        // One stream per SOI: the sampled pairs do not depend on the order SOIs are computed.
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(c as u64 + 1);
        let m = members.len();
        let cap = self.params.max_pairs.max(1);
        match self.params.pair_rule {
            PairRule::AllPairs => {
                let d_max = 2.0 * r;
                let n_pairs = m * m.saturating_sub(1) / 2;
                if n_pairs <= cap {
                    for a in 0..m {
                        for b in a + 1..m {
                            add(members[a] as usize, members[b] as usize, d_max);
                        }
                    }
                } else {
                    for _ in 0..cap {
                        let a = rng.random_range(0..m);
                        let mut b = rng.random_range(0..m - 1);
                        if b >= a {
                            b += 1;
                        }
                        add(members[a] as usize, members[b] as usize, d_max);
                    }
                }
            }
            PairRule::CentreNeighbour => {
                let mut others: Vec<u32> = members
                    .iter()
                    .copied()
                    .filter(|&j| j as usize != c)
                    .collect();
                if others.len() > cap {
                    // Partial Fisher-Yates: a seeded sample without replacement.
                    for k in 0..cap {
                        let t = rng.random_range(k..others.len());
                        others.swap(k, t);
                    }
                    others.truncate(cap);
                }
                for &j in &others {
                    add(c, j as usize, r);
                }
            }
        }
        (counts, total)
    }

    /// The LSF of SOI `c`.
    pub fn lsf(&self, c: usize) -> Vec<f32> {
        let mut v = vec![0.0; LSF_DIM];
        self.lsf_into(c, &mut v);
        v
    }
}
