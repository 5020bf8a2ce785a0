//! Search: the `k` shapes least dissimilar to a query descriptor.
//!
//! **Exact** ([`exact_top_k`]) evaluates the run's own dissimilarity against every row, in
//! parallel blocks, keeping each block's best `k` in a bounded heap; it works for every run,
//! whatever its dissimilarity. Ties are broken by shape id, so results are deterministic.
//!
//! **Approximate** ([`Ann`]) is a hierarchical navigable small world graph ([`crate::hnsw`]) for
//! runs compared by L1, L2 or cosine, built in parallel yet deterministically with the index's
//! seed, so the same descriptors and seed give the same graph bytes; the returned
//! dissimilarities are the run's own, recomputed for the found rows.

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

/// An approximate nearest-neighbour graph over one run's descriptors (the graph holds links
/// only; the descriptors are passed to [`Ann::search`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ann {
    /// The metric the run is compared by.
    pub distance: Distance,
    /// The parameters it was built with.
    pub params: AnnParams,
    graph: Hnsw,
}

/// Format tag at the start of a graph file.
const ANN_MAGIC: &[u8; 8] = b"NRHNSW01";

impl Ann {
    /// Whether runs compared by `d` can have a graph.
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
            distance,
            params,
            graph,
        })
    }

    /// Checks that the graph is whole and was built over `rows` (their count and length).
    pub fn check(&self, rows: &Descriptors) -> Result<(), String> {
        let r = Ann::rows(rows).ok_or("the descriptors have different lengths")?;
        self.graph.check(r)
    }

    /// The approximate `k` nearest rows to `query`, with the exact dissimilarity of each; an
    /// exact scan when the graph does not fit `rows` (see [`Ann::check`]).
    pub fn search(&self, rows: &Descriptors, query: &[f32], k: usize) -> Vec<Hit> {
        let dis = |a: &[f32], b: &[f32]| self.distance.eval(a, b);
        let r = match Ann::rows(rows) {
            Some(r) if r.len() == self.graph.len() && r.dim == query.len() => r,
            _ => return exact_top_k(rows, query, &dis, k),
        };
        let found = self.graph.search(r, query, k, self.params.ef_search);
        best_k(
            found.into_iter().map(|(i, _)| Hit {
                shape: i as usize,
                dissimilarity: dis(query, rows.row(i as usize)),
            }),
            k,
        )
    }

    /// The graph as bytes: a format tag, then bincode.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let mut out = ANN_MAGIC.to_vec();
        out.extend(bincode::serialize(self).map_err(|e| e.to_string())?);
        Ok(out)
    }

    /// A graph from [`Ann::to_bytes`] (check it against its descriptors with [`Ann::check`]).
    pub fn from_bytes(bytes: &[u8]) -> Result<Ann, String> {
        let body = bytes
            .strip_prefix(ANN_MAGIC.as_slice())
            .ok_or("not a nonrigid graph file (format tag missing)")?;
        use bincode::Options;
        bincode::DefaultOptions::new()
            .with_fixint_encoding()
            .allow_trailing_bytes()
            .with_limit(body.len() as u64)
            .deserialize(body)
            .map_err(|e| e.to_string())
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
}
