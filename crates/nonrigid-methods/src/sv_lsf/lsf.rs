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
//! Hand-written: no crate computes surflet-pair features. The SOI queries use a uniform grid
//! (`Grid`, same members as kiddo's k-d tree, which remains for the nearest-k fallback), the
//! pairs go four at a time through an AVX2 kernel when the CPU has it (the same IEEE
//! operations in the same order, so the bins are bit-identical to the scalar [`pair_bin`];
//! detected at run time, scalar otherwise), and the pair indices come from a buffered ChaCha
//! stream that reproduces `random_range` exactly. These made the per-shape LSF pass about four
//! times as fast without changing one count (`docs/benchmarks.md`).

use kiddo::{immutable::float::kdtree::ImmutableKdTree, SquaredEuclidean};
use rand::{Rng, RngCore, SeedableRng};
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
///
/// Written for speed without changing a single result: the two normals' projections on d are
/// computed once and reused for gamma (negating d negates the dot product exactly), u.n2 does
/// not depend on which point is the origin, the quantisation truncates instead of calling
/// `floor` (equal once clamped to the bins) and the alpha tier is chosen without branches.
#[inline]
pub fn pair_bin(p1: V3, n1: V3, p2: V3, n2: V3, d_max: f64) -> Option<usize> {
    let d = sub(p2, p1);
    let dist2 = dot(d, d);
    if dist2 <= 1e-24 {
        return None;
    }
    let a1 = dot(n1, d);
    let a2 = dot(n2, d);
    // Wahl's rule: the origin is the point whose normal makes the larger angle with d. The
    // swap is a bit-mask select (the sign of the pair is unpredictable, so a branch misses
    // half the time).
    let keep = mask(a1.abs() <= a2.abs());
    let ns = [
        select(keep, n1[0], n2[0]),
        select(keep, n1[1], n2[1]),
        select(keep, n1[2], n2[2]),
    ];
    let nt = [
        select(keep, n2[0], n1[0]),
        select(keep, n2[1], n1[1]),
        select(keep, n2[2], n1[2]),
    ];
    let d = [
        select(keep, d[0], -d[0]),
        select(keep, d[1], -d[1]),
        select(keep, d[2], -d[2]),
    ];
    let v = cross(d, ns);
    let vv = dot(v, v);
    if vv <= 1e-24 * dist2 {
        return None;
    }
    let dist = dist2.sqrt();
    let inv_v = 1.0 / vv.sqrt();
    let beta = dot(v, nt) * inv_v;
    let gamma = select(keep, a1, -a2) / dist;
    // alpha = atan2(y, x) with x = u.n2 and y = w.n2 (w = u x v / |v|).
    let x = dot(n1, n2);
    let y = dot(cross(ns, v), nt) * inv_v;
    let r2 = x * x + y * y;
    let (c1, c3) = (ALPHA_COS[0], ALPHA_COS[1]);
    // |alpha| < pi/5  <=>  x > c1 r;  |alpha| < 3pi/5  <=>  x > c3 r (c3 < 0). Non-short-circuit
    // operators keep the tier free of branches.
    let tier0 = (r2 <= 1e-24) | ((x > 0.0) & (x * x > c1 * c1 * r2));
    let tier1 = (x >= 0.0) | (x * x < c3 * c3 * r2);
    let tier = (!tier0) as i64 * (1 + (!tier1) as i64);
    // floor((alpha + pi) / (2 pi) * 5): alpha = 0 is bin 2, positive angles bins 3 and 4.
    let sign = 2 * ((y >= 0.0) as i64) - 1;
    let ia = (2 + sign * tier) as usize;
    let ib = quantise((beta + 1.0) * 0.5);
    let ig = quantise((gamma + 1.0) * 0.5);
    let id = quantise(dist / d_max);
    Some(((ia * BINS + ib) * BINS + ig) * BINS + id)
}

/// All ones when `b`, else zero: the mask of [`select`].
#[inline]
fn mask(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

/// `a` where `m` is all ones, `b` where it is zero, bit for bit.
#[inline]
fn select(m: u64, a: f64, b: f64) -> f64 {
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// The bin of t in [0, 1] among five, as [`bin`]: truncation equals `floor` for t >= 0 and
/// both clamp to bin 0 below (NaN too).
#[inline]
fn quantise(t: f64) -> usize {
    ((t * BINS as f64) as i64).clamp(0, BINS as i64 - 1) as usize
}

/// Bin code of a degenerate pair in [`pair_bins`] (one past the last bin).
pub const DEGENERATE: u16 = LSF_DIM as u16;

/// Oriented points as six coordinate arrays, for the vector kernel's gathers.
#[derive(Debug, Default, Clone)]
struct Soa {
    c: [Vec<f64>; 6],
}

impl Soa {
    fn clear(&mut self) {
        self.c.iter_mut().for_each(Vec::clear);
    }

    #[inline]
    fn push(&mut self, p: V3, n: V3) {
        for k in 0..3 {
            self.c[k].push(p[k]);
            self.c[k + 3].push(n[k]);
        }
    }

    #[inline]
    fn get(&self, i: usize) -> (V3, V3) {
        let c = &self.c;
        ([c[0][i], c[1][i], c[2][i]], [c[3][i], c[4][i], c[5][i]])
    }
}

/// The bins of the pairs (`a[k]`, `b[k]`) of a point set, as [`pair_bin`] gives them
/// ([`DEGENERATE`] where it gives `None`). With AVX2 four pairs go at a time through the same
/// IEEE operations in the same order (no fused multiply-add), so the codes are bit-identical.
pub fn pair_bins(points: &[V3], normals: &[V3], a: &[u32], b: &[u32], d_max: f64) -> Vec<u16> {
    let mut soa = Soa::default();
    for (&p, &n) in points.iter().zip(normals) {
        soa.push(p, n);
    }
    let mut out = Vec::new();
    bins_soa(&soa, a, b, d_max, has_avx2(), &mut out);
    out
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The pair codes into `out` (cleared first); indices must lie below the point count.
fn bins_soa(s: &Soa, a: &[u32], b: &[u32], d_max: f64, avx2: bool, out: &mut Vec<u16>) {
    let n = a.len().min(b.len());
    let len = s.c[0].len();
    assert!(
        a[..n].iter().chain(&b[..n]).all(|&i| (i as usize) < len),
        "pair index out of range"
    );
    out.clear();
    out.resize(n, DEGENERATE);
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: AVX2 is present and every index was checked against the arrays above.
        done = unsafe { bins_avx2(s, &a[..n], &b[..n], d_max, out) };
    }
    let _ = avx2;
    for k in done..n {
        let (p1, n1) = s.get(a[k] as usize);
        let (p2, n2) = s.get(b[k] as usize);
        out[k] = pair_bin(p1, n1, p2, n2, d_max).map_or(DEGENERATE, |c| c as u16);
    }
}

/// [`pair_bin`] on four pairs at a time; returns how many pairs it did (a multiple of 4).
///
/// # Safety
/// AVX2 must be available and every index of `a` and `b` below the length of `s`'s arrays.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn bins_avx2(s: &Soa, a: &[u32], b: &[u32], d_max: f64, out: &mut [u16]) -> usize {
    use std::arch::x86_64::*;
    let n4 = a.len() / 4 * 4;
    let set = |x: f64| _mm256_set1_pd(x);
    let (zero, one, half, five) = (set(0.0), set(1.0), set(0.5), set(BINS as f64));
    let (eps, neg) = (set(1e-24), set(-0.0));
    let c1sq = set(ALPHA_COS[0] * ALPHA_COS[0]);
    let c3sq = set(ALPHA_COS[1] * ALPHA_COS[1]);
    let (levels, bad_code) = (
        [set(1.0), set(2.0), set(3.0), set(4.0)],
        set(DEGENERATE as f64),
    );
    let dmax = set(d_max);
    let add = |x, y| _mm256_add_pd(x, y);
    let subv = |x, y| _mm256_sub_pd(x, y);
    let mul = |x, y| _mm256_mul_pd(x, y);
    let dot3 = |x: [__m256d; 3], y: [__m256d; 3]| {
        add(add(mul(x[0], y[0]), mul(x[1], y[1])), mul(x[2], y[2]))
    };
    let cross3 = |x: [__m256d; 3], y: [__m256d; 3]| {
        [
            subv(mul(x[1], y[2]), mul(x[2], y[1])),
            subv(mul(x[2], y[0]), mul(x[0], y[2])),
            subv(mul(x[0], y[1]), mul(x[1], y[0])),
        ]
    };
    // (t >= 1) + (t >= 2) + (t >= 3) + (t >= 4): floor(t) clamped to 0..=4, NaN to 0.
    let quant = |t: __m256d| {
        let mut q = zero;
        for l in levels {
            q = add(q, _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(t, l), one));
        }
        q
    };
    let mut k = 0;
    while k < n4 {
        let ia = _mm_loadu_si128(a.as_ptr().add(k) as *const __m128i);
        let ib = _mm_loadu_si128(b.as_ptr().add(k) as *const __m128i);
        let g = |c: usize, i: __m128i| _mm256_i32gather_pd::<8>(s.c[c].as_ptr(), i);
        let p1 = [g(0, ia), g(1, ia), g(2, ia)];
        let n1 = [g(3, ia), g(4, ia), g(5, ia)];
        let p2 = [g(0, ib), g(1, ib), g(2, ib)];
        let n2 = [g(3, ib), g(4, ib), g(5, ib)];
        let d = [subv(p2[0], p1[0]), subv(p2[1], p1[1]), subv(p2[2], p1[2])];
        let dist2 = dot3(d, d);
        let a1 = dot3(n1, d);
        let a2 = dot3(n2, d);
        let keep =
            _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_andnot_pd(neg, a1), _mm256_andnot_pd(neg, a2));
        // blendv(x, y, m) takes y where m is set.
        let sel = |m, y, x| _mm256_blendv_pd(x, y, m);
        let ns = [
            sel(keep, n1[0], n2[0]),
            sel(keep, n1[1], n2[1]),
            sel(keep, n1[2], n2[2]),
        ];
        let nt = [
            sel(keep, n2[0], n1[0]),
            sel(keep, n2[1], n1[1]),
            sel(keep, n2[2], n1[2]),
        ];
        let flip = |x| _mm256_xor_pd(x, neg);
        let d = [
            sel(keep, d[0], flip(d[0])),
            sel(keep, d[1], flip(d[1])),
            sel(keep, d[2], flip(d[2])),
        ];
        let v = cross3(d, ns);
        let vv = dot3(v, v);
        let bad = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_LE_OQ>(dist2, eps),
            _mm256_cmp_pd::<_CMP_LE_OQ>(vv, mul(eps, dist2)),
        );
        let dist = _mm256_sqrt_pd(dist2);
        let inv_v = _mm256_div_pd(one, _mm256_sqrt_pd(vv));
        let beta = mul(dot3(v, nt), inv_v);
        let gamma = _mm256_div_pd(sel(keep, a1, flip(a2)), dist);
        let x = dot3(n1, n2);
        let y = mul(dot3(cross3(ns, v), nt), inv_v);
        let xx = mul(x, x);
        let r2 = add(xx, mul(y, y));
        let tier0 = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_LE_OQ>(r2, eps),
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(x, zero),
                _mm256_cmp_pd::<_CMP_GT_OQ>(xx, mul(c1sq, r2)),
            ),
        );
        let tier1 = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_GE_OQ>(x, zero),
            _mm256_cmp_pd::<_CMP_LT_OQ>(xx, mul(c3sq, r2)),
        );
        let ypos = _mm256_cmp_pd::<_CMP_GE_OQ>(y, zero);
        let outer = sel(ypos, set(4.0), zero);
        let inner = sel(ypos, set(3.0), one);
        let ia_f = sel(tier0, set(2.0), sel(tier1, inner, outer));
        let ib_f = quant(mul(mul(add(beta, one), half), five));
        let ig_f = quant(mul(mul(add(gamma, one), half), five));
        let id_f = quant(mul(_mm256_div_pd(dist, dmax), five));
        let code = add(
            mul(add(mul(add(mul(ia_f, five), ib_f), five), ig_f), five),
            id_f,
        );
        let code = sel(bad, bad_code, code);
        let mut lanes = [0i32; 4];
        _mm_storeu_si128(
            lanes.as_mut_ptr() as *mut __m128i,
            _mm256_cvttpd_epi32(code),
        );
        for (o, &l) in out[k..k + 4].iter_mut().zip(&lanes) {
            *o = l as u16;
        }
        k += 4;
    }
    n4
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

/// Reusable per-thread buffers of [`LsfExtractor::counts_with`].
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    members: Vec<u32>,
    soa: Soa,
    rand: Vec<u32>,
    ia: Vec<u32>,
    ib: Vec<u32>,
    codes: Vec<u16>,
}

/// Uniform integers drawn exactly as `rng.random_range(0..n)` with `n` < 2^32 (rand 0.9's
/// widening-multiply method with one extra word when the first is biased) from the same ChaCha
/// stream, but read from a buffer filled in one call: the per-call overhead was a sixth of the
/// LSF time. Filling `[u32]` consumes the stream word by word, like `next_u32`.
struct Draws<'a> {
    rng: &'a mut ChaCha8Rng,
    buf: &'a mut Vec<u32>,
    pos: usize,
}

impl<'a> Draws<'a> {
    fn new(rng: &'a mut ChaCha8Rng, buf: &'a mut Vec<u32>, expected: usize) -> Self {
        buf.clear();
        buf.resize(expected, 0);
        rng.fill(&mut buf[..]);
        Draws { rng, buf, pos: 0 }
    }

    #[inline]
    fn word(&mut self) -> u32 {
        match self.buf.get(self.pos) {
            Some(&w) => {
                self.pos += 1;
                w
            }
            // Past the buffer (only after a biased draw asked for its extra word): the words
            // that follow in the stream.
            None => self.rng.next_u32(),
        }
    }

    /// A uniform integer in 0..n (n >= 1).
    #[inline]
    fn below(&mut self, n: u32) -> u32 {
        let m = self.word() as u64 * n as u64;
        let (mut result, lo) = ((m >> 32) as u32, m as u32);
        if lo > n.wrapping_neg() {
            let hi = ((self.word() as u64 * n as u64) >> 32) as u32;
            result += lo.checked_add(hi).is_none() as u32;
        }
        result
    }
}

/// A uniform grid over the points for the fixed-radius SOI queries: cells of a third of the
/// largest radius, x fastest, so that a query reads one contiguous run of points per (y, z)
/// row of cells. It returns exactly the points with squared distance <= r^2, computed as
/// kiddo's `SquaredEuclidean` does, so the members equal the k-d tree's; it was four times as
/// fast as kiddo's `within_unsorted` for these radii (the tree remains for the nearest-k
/// fallback).
struct Grid {
    lo: V3,
    inv_h: f64,
    dims: [usize; 3],
    /// Start of each cell's run in `order` (one more entry than cells).
    start: Vec<u32>,
    /// Point indices by cell, increasing within a cell.
    order: Vec<u32>,
    /// Their positions, in the same order (the scan reads them sequentially).
    pos: Vec<V3>,
}

impl Grid {
    fn new(points: &[V3], r_max: f64) -> Grid {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if points.is_empty() || lo.iter().chain(&hi).any(|x| !x.is_finite()) {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
        // At most ~64 cells a side, whatever the radius.
        let h = (r_max / 3.0).max(extent / 64.0).max(1e-9);
        let inv_h = 1.0 / h;
        let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) * inv_h) as usize + 1);
        let cell = |p: &V3| {
            let c = [0, 1, 2].map(|k| (((p[k] - lo[k]) * inv_h) as usize).min(dims[k] - 1));
            (c[2] * dims[1] + c[1]) * dims[0] + c[0]
        };
        let n_cells = dims[0] * dims[1] * dims[2];
        let mut start = vec![0u32; n_cells + 1];
        for p in points {
            start[cell(p) + 1] += 1;
        }
        for i in 0..n_cells {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; points.len()];
        for (i, p) in points.iter().enumerate() {
            let c = cell(p);
            order[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        let pos = order.iter().map(|&i| points[i as usize]).collect();
        Grid {
            lo,
            inv_h,
            dims,
            start,
            order,
            pos,
        }
    }

    /// Appends the indices of the points within distance `r` of `p` (inclusive), unordered.
    fn within(&self, p: V3, r: f64, out: &mut Vec<u32>) {
        let r2 = r * r;
        // The cell range is widened by a hair so that rounding cannot drop a boundary point.
        let span = |k: usize, x: f64| {
            let t = (x - self.lo[k]) * self.inv_h;
            if t <= 0.0 {
                0
            } else {
                (t as usize).min(self.dims[k] - 1)
            }
        };
        let pad = r * (1.0 + 1e-9) + 1e-12;
        let a = [0, 1, 2].map(|k| span(k, p[k] - pad));
        let b = [0, 1, 2].map(|k| span(k, p[k] + pad));
        for z in a[2]..=b[2] {
            for y in a[1]..=b[1] {
                let row = (z * self.dims[1] + y) * self.dims[0];
                let (s, e) = (
                    self.start[row + a[0]] as usize,
                    self.start[row + b[0] + 1] as usize,
                );
                for (q, &i) in self.pos[s..e].iter().zip(&self.order[s..e]) {
                    let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                    if 0.0 + d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= r2 {
                        out.push(i);
                    }
                }
            }
        }
    }
}

/// Computes LSFs of an oriented point set on demand: a k-d tree over the points plus each SOI's
/// radius.
pub struct LsfExtractor<'a> {
    pts: &'a OrientedPoints,
    tree: ImmutableKdTree<f64, u32, 3, 32>,
    radii: Vec<f64>,
    params: LsfParams,
    seed: u64,
    avx2: bool,
    grid: Grid,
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
            avx2: has_avx2(),
            grid: Grid::new(&pts.points, params.r_max.max(params.r_min)),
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

    /// The points inside SOI `c` (centre included) into `members`, sorted by index so that the
    /// pair sampling does not depend on the tree's traversal order; returns the radius used.
    fn soi_members(&self, c: usize, members: &mut Vec<u32>) -> f64 {
        let p = self.pts.points[c];
        let r = self.radii[c];
        members.clear();
        self.grid.within(p, r, members);
        let mut r_used = r;
        let want = (self.params.min_neighbours + 1).min(self.len());
        if members.len() < want {
            if let Some(k) = NonZero::new(want) {
                let nn = self.tree.nearest_n::<SquaredEuclidean>(&p, k);
                r_used = nn.iter().map(|x| x.distance.sqrt()).fold(r, f64::max);
                members.clear();
                members.extend(nn.into_iter().map(|x| x.item));
            }
        }
        members.sort_unstable();
        members.dedup();
        r_used
    }

    /// The LSF of SOI `c`, written into `out` (length [`LSF_DIM`]); sums to 1. An SOI without a
    /// single non-degenerate pair (all points coincident) gets the uniform histogram.
    pub fn lsf_into(&self, c: usize, out: &mut [f32]) {
        self.lsf_into_with(c, out, &mut Scratch::default());
    }

    /// [`Self::lsf_into`] with the caller's reusable buffers.
    pub fn lsf_into_with(&self, c: usize, out: &mut [f32], scratch: &mut Scratch) {
        debug_assert_eq!(out.len(), LSF_DIM);
        let (counts, total) = self.counts_with(c, scratch);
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
        self.counts_with(c, &mut Scratch::default())
    }

    /// [`Self::counts`] with the caller's reusable buffers (no allocation once they have grown).
    pub fn counts_with(&self, c: usize, scratch: &mut Scratch) -> ([u32; LSF_DIM], u32) {
        let r = self.soi_members(c, &mut scratch.members);
        let members = &scratch.members;
        // The SOI's points gathered in member order: the sampled pairs then read a few KB
        // instead of jumping over the whole shape's arrays.
        scratch.soa.clear();
        for &j in members {
            scratch
                .soa
                .push(self.pts.points[j as usize], self.pts.normals[j as usize]);
        }
        // One past the last bin counts the degenerate pairs.
        let mut counts = [0u32; LSF_DIM + 1];
        // One stream per SOI: the sampled pairs do not depend on the order SOIs are computed.
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(c as u64 + 1);
        let m = members.len();
        let cap = self.params.max_pairs.max(1);
        match self.params.pair_rule {
            PairRule::AllPairs => {
                let d_max = 2.0 * r;
                let n_pairs = m * m.saturating_sub(1) / 2;
                let (ia, ib) = (&mut scratch.ia, &mut scratch.ib);
                ia.clear();
                ib.clear();
                if n_pairs <= cap {
                    for a in 0..m as u32 {
                        for b in a + 1..m as u32 {
                            ia.push(a);
                            ib.push(b);
                        }
                    }
                } else {
                    let mut draw = Draws::new(&mut rng, &mut scratch.rand, 2 * cap);
                    let (ma, mb) = (m as u32, m as u32 - 1);
                    for _ in 0..cap {
                        let a = draw.below(ma);
                        let mut b = draw.below(mb);
                        if b >= a {
                            b += 1;
                        }
                        ia.push(a);
                        ib.push(b);
                    }
                }
                bins_soa(&scratch.soa, ia, ib, d_max, self.avx2, &mut scratch.codes);
                for &k in &scratch.codes {
                    counts[k as usize] += 1;
                }
            }
            PairRule::CentreNeighbour => {
                let centre = members.binary_search(&(c as u32)).ok();
                let mut others: Vec<usize> = (0..m).filter(|&k| Some(k) != centre).collect();
                if others.len() > cap {
                    // Partial Fisher-Yates: a seeded sample without replacement.
                    for k in 0..cap {
                        let t = rng.random_range(k..others.len());
                        others.swap(k, t);
                    }
                    others.truncate(cap);
                }
                let p = self.pts.points[c];
                let n = self.pts.normals[c];
                for &k in &others {
                    let (q, nq) = scratch.soa.get(k);
                    counts[pair_bin(p, n, q, nq, r).unwrap_or(LSF_DIM)] += 1;
                }
            }
        }
        let total = counts[..LSF_DIM].iter().sum();
        let mut out = [0u32; LSF_DIM];
        out.copy_from_slice(&counts[..LSF_DIM]);
        (out, total)
    }

    /// The LSF of SOI `c`.
    pub fn lsf(&self, c: usize) -> Vec<f32> {
        let mut v = vec![0.0; LSF_DIM];
        self.lsf_into(c, &mut v);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_and_scalar_kernels_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut soa = Soa::default();
        for _ in 0..200 {
            let p: V3 = std::array::from_fn(|_| rng.random_range(-0.2..0.2));
            let n: V3 = std::array::from_fn(|_| rng.random_range(-1.0..1.0f64));
            let l = dot(n, n).sqrt();
            soa.push(p, n.map(|x| x / l));
        }
        let a: Vec<u32> = (0..1001).map(|_| rng.random_range(0..200)).collect();
        let b: Vec<u32> = (0..1001).map(|_| rng.random_range(0..200)).collect();
        let (mut fast, mut slow) = (Vec::new(), Vec::new());
        bins_soa(&soa, &a, &b, 0.4, has_avx2(), &mut fast);
        bins_soa(&soa, &a, &b, 0.4, false, &mut slow);
        assert_eq!(fast, slow);
        assert_eq!(fast.len(), 1001);
        assert!(fast.contains(&DEGENERATE), "self pairs drawn");
    }

    #[test]
    fn grid_finds_exactly_the_tree_neighbours() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Clustered and duplicated points, some exactly a radius apart on a lattice.
        let mut pts: Vec<V3> = (0..3000)
            .map(|_| std::array::from_fn(|_| rng.random_range(-0.5..0.5f64).powi(3) * 4.0))
            .collect();
        pts.extend((0..200).map(|i| [0.05 * (i % 10) as f64, 0.05 * (i / 10 % 10) as f64, 0.0]));
        pts.push(pts[0]);
        let tree: ImmutableKdTree<f64, u32, 3, 32> = ImmutableKdTree::new_from_slice(&pts);
        let grid = Grid::new(&pts, 0.15);
        let mut got = Vec::new();
        for (c, &r) in [0.01, 0.05, 0.1, 0.15, 0.2]
            .iter()
            .cycle()
            .take(pts.len())
            .enumerate()
        {
            let p = pts[c];
            let mut want: Vec<u32> = tree
                .within_unsorted::<SquaredEuclidean>(&p, r * r)
                .into_iter()
                .map(|nn| nn.item)
                .collect();
            want.sort_unstable();
            got.clear();
            grid.within(p, r, &mut got);
            got.sort_unstable();
            assert_eq!(got, want, "query {c} radius {r}");
        }
    }

    #[test]
    fn buffered_draws_equal_random_range() {
        // Large ranges make the biased first word (and so the extra word, and reads past the
        // buffer) frequent.
        for &n in &[1u32, 2, 7, 1000, 3_000_000_000, u32::MAX] {
            let mut a = ChaCha8Rng::seed_from_u64(9);
            let mut b = a.clone();
            let mut buf = Vec::new();
            let mut draw = Draws::new(&mut a, &mut buf, 50);
            for k in 0..200 {
                assert_eq!(
                    draw.below(n) as usize,
                    b.random_range(0..n as usize),
                    "n {n} draw {k}"
                );
            }
        }
    }
}
