//! Search: the `k` shapes least dissimilar to a query descriptor.
//!
//! **Exact** ([`exact_top_k`]) evaluates the run's own dissimilarity against every row, in
//! parallel blocks, keeping each block's best `k` in a bounded heap; it works for every run,
//! whatever its dissimilarity. Ties are broken by shape id, so results are deterministic.
//!
//! **Approximate** ([`Ann`]), for runs compared by L1, L2 or cosine, is either a 4-bit quantised
//! scan ([`crate::fastscan`], the default: its recall does not depend on the data's structure)
//! or a hierarchical navigable small world graph ([`crate::hnsw`], built in parallel yet
//! deterministically with the index's seed); both give the same bytes for the same descriptors
//! and seed, and the returned dissimilarities are the run's own, recomputed for the rows found.

use crate::fastscan::{QuantizedScan, ScanParams};
use crate::hnsw::{Hnsw, HnswParams, Metric, Rows};
use crate::store::Descriptors;
use nonrigid_encode::Distance;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// One result: a shape id and its dissimilarity to the query.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hit {
    /// The shape's id (its row).
    pub shape: usize,
    /// The run's dissimilarity between the query and the shape.
    pub dissimilarity: f64,
}

/// A heap entry ordered by (dissimilarity, id), NaN last.
#[derive(Debug, Clone, Copy)]
struct Ranked(Hit);

impl Ranked {
    fn key(&self) -> (f64, usize) {
        let d = self.0.dissimilarity;
        (if d.is_nan() { f64::INFINITY } else { d }, self.0.shape)
    }
}

impl PartialEq for Ranked {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Ranked {}
impl PartialOrd for Ranked {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ranked {
    fn cmp(&self, other: &Self) -> Ordering {
        let (a, b) = (self.key(), other.key());
        a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
    }
}

/// The best `k` of `hits` by (dissimilarity, id), ascending.
fn best_k(hits: impl Iterator<Item = Hit>, k: usize) -> Vec<Hit> {
    let mut heap: BinaryHeap<Ranked> = BinaryHeap::with_capacity(k + 1);
    for h in hits {
        let r = Ranked(h);
        if heap.len() < k {
            heap.push(r);
        } else if let Some(top) = heap.peek() {
            if r < *top {
                heap.pop();
                heap.push(r);
            }
        }
    }
    let mut v: Vec<Ranked> = heap.into_vec();
    v.sort();
    v.into_iter().map(|r| r.0).collect()
}

/// Rows per parallel block of the exact scan.
const BLOCK: usize = 4096;

/// The `k` rows of `rows` least dissimilar to `query` under `dissimilarity`, ascending (ties by
/// id), evaluated exactly on every row.
pub fn exact_top_k(
    rows: &Descriptors,
    query: &[f32],
    dissimilarity: &(dyn Fn(&[f32], &[f32]) -> f64 + Sync),
    k: usize,
) -> Vec<Hit> {
    let n = rows.len();
    if k == 0 || n == 0 {
        return Vec::new();
    }
    let blocks: Vec<Vec<Hit>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let (lo, hi) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
            best_k(
                (lo..hi).map(|i| Hit {
                    shape: i,
                    dissimilarity: dissimilarity(query, rows.row(i)),
                }),
                k,
            )
        })
        .collect();
    best_k(blocks.into_iter().flatten(), k)
}

/// The f32 score [`prefiltered_top_k`] ranks by: increasing in the distance `d` (up to f32
/// rounding), eight independent sums so that the compiler vectorises the loop.
fn prescore(d: Distance, q: &[f32], x: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let mut xx = [0.0f32; 8];
    let (qc, xc) = (q.chunks_exact(8), x.chunks_exact(8));
    let (qr, xr) = (qc.remainder(), xc.remainder());
    match d {
        Distance::L1 => {
            for (a, b) in qc.zip(xc) {
                for l in 0..8 {
                    acc[l] += (a[l] - b[l]).abs();
                }
            }
            acc[0] += qr.iter().zip(xr).map(|(a, b)| (a - b).abs()).sum::<f32>();
            acc.iter().sum()
        }
        Distance::L2 => {
            for (a, b) in qc.zip(xc) {
                for l in 0..8 {
                    let t = a[l] - b[l];
                    acc[l] += t * t;
                }
            }
            acc[0] += qr
                .iter()
                .zip(xr)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f32>();
            acc.iter().sum()
        }
        _ => {
            // Cosine: -q.x / |x| ranks as 1 - cos (|q| is the same for every row).
            for (a, b) in qc.zip(xc) {
                for l in 0..8 {
                    acc[l] += a[l] * b[l];
                    xx[l] += b[l] * b[l];
                }
            }
            acc[0] += qr.iter().zip(xr).map(|(a, b)| a * b).sum::<f32>();
            xx[0] += xr.iter().map(|b| b * b).sum::<f32>();
            let (dot, n2): (f32, f32) = (acc.iter().sum(), xx.iter().sum());
            if n2 > 0.0 {
                -dot / n2.sqrt()
            } else {
                f32::INFINITY
            }
        }
    }
}

/// [`exact_top_k`] for a run compared by L1, L2 or cosine with rows of one length: every row is
/// scored by an f32 sum that increases with the distance, the best `k + 32` go on, and those
/// are rescored with the run's own dissimilarity. The result equals [`exact_top_k`] unless f32 rounding (about `1e-6`
/// relative) reorders a row from beyond the 32 spare candidates into the top `k`.
pub fn prefiltered_top_k(
    rows: &Descriptors,
    query: &[f32],
    distance: Distance,
    dissimilarity: &(dyn Fn(&[f32], &[f32]) -> f64 + Sync),
    k: usize,
) -> Vec<Hit> {
    let n = rows.len();
    let fits = matches!(distance, Distance::L1 | Distance::L2 | Distance::Cosine)
        && rows.dim() == Some(query.len());
    if !fits {
        return exact_top_k(rows, query, dissimilarity, k);
    }
    if k == 0 || n == 0 {
        return Vec::new();
    }
    let m = k + 32;
    let blocks: Vec<Vec<Hit>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let (lo, hi) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
            best_k(
                (lo..hi).map(|i| Hit {
                    shape: i,
                    dissimilarity: prescore(distance, query, rows.row(i)) as f64,
                }),
                m,
            )
        })
        .collect();
    let candidates = best_k(blocks.into_iter().flatten(), m);
    best_k(
        candidates.into_iter().map(|h| Hit {
            shape: h.shape,
            dissimilarity: dissimilarity(query, rows.row(h.shape)),
        }),
        k,
    )
}

/// Parameters of the approximate graph.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnnParams {
    /// Links per node on the upper layers (twice as many on layer 0).
    pub m: usize,
    /// Candidate list size while building (efConstruction).
    pub ef_construction: usize,
    /// Candidate list size while searching (ef); raised to `k` when smaller.
    pub ef_search: usize,
    /// Seed of the layer assignment.
    pub seed: u64,
}

impl Default for AnnParams {
    fn default() -> Self {
        AnnParams {
            m: 16,
            ef_construction: 100,
            ef_search: 96,
            seed: 0,
        }
    }
}

/// Which approximate structure an index keeps for a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum AnnKind {
    /// The 4-bit quantised scan ([`crate::fastscan`]): builds in one pass, recall independent
    /// of the data's structure, cost linear in the rows (about 1 ms per million 50-D rows).
    #[default]
    Scan,
    /// The navigable small-world graph ([`crate::hnsw`]): sublinear search on structured data,
    /// slow to build, low recall on data without low-dimensional structure.
    Hnsw,
}

impl AnnKind {
    /// The file extension of this kind's files in the index's `ann/` folder.
    pub fn extension(self) -> &'static str {
        match self {
            AnnKind::Scan => "q4",
            AnnKind::Hnsw => "hnsw",
        }
    }

    /// The kind whose files carry extension `ext`.
    pub fn from_extension(ext: &str) -> Option<AnnKind> {
        [AnnKind::Scan, AnnKind::Hnsw]
            .into_iter()
            .find(|k| k.extension() == ext)
    }
}

/// The graph variant of [`Ann`] (its bincode layout is the graph file's body).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct GraphAnn {
    distance: Distance,
    params: AnnParams,
    graph: Hnsw,
}

#[derive(Debug, Clone, PartialEq)]
enum AnnStructure {
    Graph(GraphAnn),
    Scan(QuantizedScan),
}

/// An approximate nearest-neighbour structure over one run's descriptors: a graph (links only)
/// or a quantised scan (codes only); the descriptors are passed to [`Ann::search`], which
/// returns the run's own dissimilarities for the rows found.
#[derive(Debug, Clone, PartialEq)]
pub struct Ann {
    inner: AnnStructure,
}

/// Format tag at the start of a graph file.
const ANN_MAGIC: &[u8; 8] = b"NRHNSW01";
/// Format tag at the start of a quantised-scan file.
const SCAN_MAGIC: &[u8; 8] = b"NRQSCN01";

impl Ann {
    /// Whether runs compared by `d` can have an approximate structure.
    pub fn supports(d: Distance) -> bool {
        matches!(d, Distance::L1 | Distance::L2 | Distance::Cosine)
    }

    fn metric(d: Distance) -> Option<Metric> {
        match d {
            Distance::L1 => Some(Metric::L1),
            Distance::L2 => Some(Metric::SquaredL2),
            Distance::Cosine => Some(Metric::Cosine),
            _ => None,
        }
    }

    fn rows(rows: &Descriptors) -> Option<Rows<'_>> {
        let dim = rows.dim()?;
        let start = *rows.offsets.first()?;
        Some(Rows {
            data: &rows.data[start..start + dim * rows.len()],
            dim,
        })
    }

    /// `rows` as one array of rows of length `dim`, when their values fill exactly that many,
    /// without [`Descriptors::dim`]'s pass over every row start (a structure is checked against
    /// its rows once, by [`Ann::check`], when an index reads it; searches then stay O(1) here).
    fn rows_of(rows: &Descriptors, dim: usize) -> Option<Rows<'_>> {
        let (start, end) = (*rows.offsets.first()?, *rows.offsets.last()?);
        let data = rows.data.get(start..end)?;
        (dim > 0 && data.len() == dim * rows.len()).then_some(Rows { data, dim })
    }

    /// Builds the structure of `kind` over `rows` (ids are row numbers); `None` for an
    /// unsupported metric or rows of different lengths. `params` sets the graph.
    pub fn build_kind(
        rows: &Descriptors,
        distance: Distance,
        kind: AnnKind,
        params: AnnParams,
    ) -> Option<Ann> {
        match kind {
            AnnKind::Hnsw => Ann::build(rows, distance, params),
            AnnKind::Scan => Ann::build_scan(rows, distance, ScanParams::default()),
        }
    }

    /// Builds the quantised scan of `rows` with `params`; `None` for an unsupported metric,
    /// rows of different lengths or unsupported bits.
    pub fn build_scan(rows: &Descriptors, distance: Distance, params: ScanParams) -> Option<Ann> {
        let r = Ann::rows(rows)?;
        let scan = QuantizedScan::build(r.data, r.dim, distance, params)?;
        Some(Ann {
            inner: AnnStructure::Scan(scan),
        })
    }

    /// Builds the graph of `rows` (ids are row numbers); `None` for an unsupported metric or
    /// rows of different lengths.
    pub fn build(rows: &Descriptors, distance: Distance, params: AnnParams) -> Option<Ann> {
        let metric = Ann::metric(distance)?;
        let r = Ann::rows(rows)?;
        let graph = Hnsw::build(
            r,
            metric,
            HnswParams {
                m: params.m,
                ef_construction: params.ef_construction,
                seed: params.seed,
            },
        );
        Some(Ann {
            inner: AnnStructure::Graph(GraphAnn {
                distance,
                params,
                graph,
            }),
        })
    }

    /// The kind of structure.
    pub fn kind(&self) -> AnnKind {
        match self.inner {
            AnnStructure::Graph(_) => AnnKind::Hnsw,
            AnnStructure::Scan(_) => AnnKind::Scan,
        }
    }

    /// The metric the run is compared by.
    pub fn distance(&self) -> Distance {
        match &self.inner {
            AnnStructure::Graph(g) => g.distance,
            AnnStructure::Scan(s) => s.distance,
        }
    }

    /// The graph's parameters (`None` for a scan).
    pub fn graph_params(&self) -> Option<AnnParams> {
        match &self.inner {
            AnnStructure::Graph(g) => Some(g.params),
            AnnStructure::Scan(_) => None,
        }
    }

    /// Sets the search effort: the graph's candidate list (`ef`) or the scan's rescored rows.
    pub fn set_effort(&mut self, effort: usize) {
        match &mut self.inner {
            AnnStructure::Graph(g) => g.params.ef_search = effort,
            AnnStructure::Scan(s) => s.params.rerank = effort,
        }
    }

    /// Checks that the structure is whole and was built over `rows` (their count and length).
    pub fn check(&self, rows: &Descriptors) -> Result<(), String> {
        let r = Ann::rows(rows).ok_or("the descriptors have different lengths")?;
        match &self.inner {
            AnnStructure::Graph(g) => g.graph.check(r),
            AnnStructure::Scan(s) => s.check(r.len(), r.dim),
        }
    }

    /// Whether the structure was built over as many rows of this length as `r` has (the cheap
    /// part of [`Ann::check`]).
    fn fits(&self, r: &Rows) -> bool {
        match &self.inner {
            AnnStructure::Graph(g) => g.graph.len() == r.len(),
            // The scan's full check is O(1) (lengths only), and its unsafe kernel relies on it.
            AnnStructure::Scan(s) => s.check(r.len(), r.dim).is_ok(),
        }
    }

    /// The approximate `k` nearest rows to `query`, with the exact dissimilarity of each; an
    /// exact scan when the structure does not fit `rows` (their count and length; the full
    /// check is [`Ann::check`], which [`crate::Index`] runs when it reads the structure).
    pub fn search(&self, rows: &Descriptors, query: &[f32], k: usize) -> Vec<Hit> {
        let distance = self.distance();
        let dis = |a: &[f32], b: &[f32]| distance.eval(a, b);
        let r = match Ann::rows_of(rows, query.len()) {
            Some(r) if self.fits(&r) => r,
            _ => return exact_top_k(rows, query, &dis, k),
        };
        match &self.inner {
            AnnStructure::Graph(g) => {
                let found = g.graph.search(r, query, k, g.params.ef_search);
                best_k(
                    found.into_iter().map(|(i, _)| Hit {
                        shape: i as usize,
                        dissimilarity: dis(query, rows.row(i as usize)),
                    }),
                    k,
                )
            }
            AnnStructure::Scan(s) => s.search(query, k, &|i| rows.row(i), &dis),
        }
    }

    /// The structure as bytes: a format tag, then bincode.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let (magic, body) = match &self.inner {
            AnnStructure::Graph(g) => (ANN_MAGIC, bincode::serialize(g)),
            AnnStructure::Scan(s) => (SCAN_MAGIC, bincode::serialize(s)),
        };
        let mut out = magic.to_vec();
        out.extend(body.map_err(|e| e.to_string())?);
        Ok(out)
    }

    /// A structure from [`Ann::to_bytes`] (check it against its descriptors with
    /// [`Ann::check`]).
    pub fn from_bytes(bytes: &[u8]) -> Result<Ann, String> {
        use bincode::Options;
        let options = |body: &[u8]| {
            bincode::DefaultOptions::new()
                .with_fixint_encoding()
                .allow_trailing_bytes()
                .with_limit(body.len() as u64)
        };
        if let Some(body) = bytes.strip_prefix(ANN_MAGIC.as_slice()) {
            let g: GraphAnn = options(body).deserialize(body).map_err(|e| e.to_string())?;
            return Ok(Ann {
                inner: AnnStructure::Graph(g),
            });
        }
        if let Some(body) = bytes.strip_prefix(SCAN_MAGIC.as_slice()) {
            let s: QuantizedScan = options(body).deserialize(body).map_err(|e| e.to_string())?;
            return Ok(Ann {
                inner: AnnStructure::Scan(s),
            });
        }
        Err("not a nonrigid approximate-search file (format tag missing)".into())
    }
}

/// The fraction of `exact`'s shapes that `approx` also found (recall@k).
pub fn recall(exact: &[Hit], approx: &[Hit]) -> f64 {
    if exact.is_empty() {
        return 1.0;
    }
    let found = exact
        .iter()
        .filter(|e| approx.iter().any(|a| a.shape == e.shape))
        .count();
    found as f64 / exact.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random(n: usize, d: usize, seed: u64) -> Descriptors {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let rows: Vec<Vec<f32>> = (0..n)
            .map(|_| (0..d).map(|_| rng.random::<f32>()).collect())
            .collect();
        Descriptors::from_rows(&rows)
    }

    #[test]
    fn exact_top_k_equals_a_full_sort_with_ties_by_id() {
        let rows = random(10_000, 8, 1);
        let q = rows.row(17).to_vec();
        let l2 = |a: &[f32], b: &[f32]| Distance::L2.eval(a, b);
        let got = exact_top_k(&rows, &q, &l2, 10);
        let mut all: Vec<(f64, usize)> =
            (0..rows.len()).map(|i| (l2(&q, rows.row(i)), i)).collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let want: Vec<usize> = all[..10].iter().map(|x| x.1).collect();
        assert_eq!(got.iter().map(|h| h.shape).collect::<Vec<_>>(), want);
        assert_eq!(
            got[0],
            Hit {
                shape: 17,
                dissimilarity: 0.0
            }
        );
        // Equal rows tie: the lower id comes first.
        let tied = Descriptors::from_rows(&[vec![1.0], vec![0.0], vec![0.0], vec![2.0]]);
        let h = exact_top_k(&tied, &[0.0], &l2, 3);
        assert_eq!(h.iter().map(|h| h.shape).collect::<Vec<_>>(), vec![1, 2, 0]);
        assert!(exact_top_k(&tied, &[0.0], &l2, 0).is_empty());
        assert_eq!(exact_top_k(&tied, &[0.0], &l2, 99).len(), 4);
    }

    #[test]
    fn the_prefilter_gives_the_exact_result() {
        let rows = random(20_000, 13, 9);
        for d in [Distance::L1, Distance::L2, Distance::Cosine] {
            let dis = |a: &[f32], b: &[f32]| d.eval(a, b);
            for qi in [0, 77, 19_999] {
                let q = rows.row(qi).to_vec();
                let want = exact_top_k(&rows, &q, &dis, 10);
                let got = prefiltered_top_k(&rows, &q, d, &dis, 10);
                assert_eq!(got, want, "{d:?} query {qi}");
            }
        }
        // Other distances and ragged rows fall back to the plain scan.
        let q = rows.row(3).to_vec();
        let chi = |a: &[f32], b: &[f32]| Distance::ChiSquare.eval(a, b);
        assert_eq!(
            prefiltered_top_k(&rows, &q, Distance::ChiSquare, &chi, 5),
            exact_top_k(&rows, &q, &chi, 5)
        );
    }

    #[test]
    fn the_graph_finds_the_exact_neighbours_and_is_deterministic() {
        let rows = random(1000, 10, 2);
        for d in [Distance::L2, Distance::L1, Distance::Cosine] {
            let p = AnnParams {
                seed: 5,
                ..AnnParams::default()
            };
            let ann = Ann::build(&rows, d, p).unwrap();
            let again = Ann::build(&rows, d, p).unwrap();
            assert_eq!(ann.to_bytes().unwrap(), again.to_bytes().unwrap());
            let back = Ann::from_bytes(&ann.to_bytes().unwrap()).unwrap();
            let mut total = 0.0;
            for qi in (0..1000).step_by(50) {
                let q = rows.row(qi).to_vec();
                let exact = exact_top_k(&rows, &q, &|a, b| d.eval(a, b), 10);
                let approx = back.search(&rows, &q, 10);
                assert_eq!(approx[0].shape, qi, "{d:?}: a member finds itself first");
                total += recall(&exact, &approx);
            }
            let mean = total / 20.0;
            assert!(mean >= 0.9, "{d:?}: recall@10 {mean}");
        }
        assert!(Ann::build(&rows, Distance::Correlation, AnnParams::default()).is_none());
    }

    #[test]
    fn the_scan_round_trips_finds_members_and_refuses_other_rows() {
        let rows = random(3000, 12, 6);
        for d in [Distance::L2, Distance::L1, Distance::Cosine] {
            let ann = Ann::build_kind(&rows, d, AnnKind::Scan, AnnParams::default()).unwrap();
            assert_eq!(ann.kind(), AnnKind::Scan);
            assert_eq!(ann.distance(), d);
            let bytes = ann.to_bytes().unwrap();
            assert_eq!(&bytes[..8], SCAN_MAGIC);
            let back = Ann::from_bytes(&bytes).unwrap();
            assert_eq!(back, ann);
            assert!(back.check(&rows).is_ok());
            let mut total = 0.0;
            for qi in (0..3000).step_by(150) {
                let q = rows.row(qi).to_vec();
                let exact = exact_top_k(&rows, &q, &|a, b| d.eval(a, b), 10);
                let approx = back.search(&rows, &q, 10);
                assert_eq!(approx[0].shape, qi, "{d:?}: a member finds itself first");
                // The dissimilarities are the run's own.
                assert_eq!(
                    approx[1].dissimilarity,
                    d.eval(&q, rows.row(approx[1].shape))
                );
                total += recall(&exact, &approx);
            }
            assert!(total / 20.0 >= 0.97, "{d:?}: recall@10 {}", total / 20.0);
            // Any rescoring depth (a file may hold anything) stays within the rows: all of
            // them rescored is the exact result.
            let mut deep = back.clone();
            deep.set_effort(usize::MAX);
            let q = rows.row(7).to_vec();
            assert_eq!(
                deep.search(&rows, &q, 10),
                exact_top_k(&rows, &q, &|a, b| d.eval(a, b), 10)
            );
            // Built over other rows: refused by the check, and search falls back to exact.
            let other = random(2999, 12, 6);
            assert!(back.check(&other).is_err());
            let q = other.row(5).to_vec();
            assert_eq!(
                back.search(&other, &q, 3),
                exact_top_k(&other, &q, &|a, b| d.eval(a, b), 3)
            );
        }
        // A graph file is still read as a graph; a file of neither kind is refused.
        let g = Ann::build(&rows, Distance::L2, AnnParams::default()).unwrap();
        let back = Ann::from_bytes(&g.to_bytes().unwrap()).unwrap();
        assert_eq!(back.kind(), AnnKind::Hnsw);
        assert!(Ann::from_bytes(b"NRQSCN01").is_err());
        assert!(Ann::from_bytes(b"something else").is_err());
        assert_eq!(AnnKind::from_extension("q4"), Some(AnnKind::Scan));
        assert_eq!(AnnKind::from_extension("hnsw"), Some(AnnKind::Hnsw));
    }
}
