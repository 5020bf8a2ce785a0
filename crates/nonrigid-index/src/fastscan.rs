//! A 4-bit quantised scan: approximate top-`k` search whose recall does not depend on the data
//! having low-dimensional structure.
//!
//! **What it computes.** At build, each coordinate `j` of the rows is cut into `L` cells (16
//! with 4 bits per coordinate, 4 with 2 bits) at the quantiles `1/L .. (L-1)/L` of its values
//! (over an evenly strided sample of at most [`QUANTILE_SAMPLE`] rows), each cell is
//! represented by the mean of the sampled values in it (the first Lloyd-Max step of a 1-D
//! quantiser), and every row is stored as 4-bit codes: one coordinate's cell per code with 4
//! bits (`d / 2` bytes per row), two coordinates' cells per code with 2 bits (`d / 4` bytes). A
//! query builds, per code, the table of its 16 terms, the sum over the code's coordinates of
//! `|q_j - c_jk|` for L1 or `(q_j - c_jk)^2` for L2 (and for cosine, on unit vectors: the
//! squared distance of unit vectors is `2 - 2 cos`), subtracts each table's smallest term, and
//! rounds the tables to bytes on one scale. The scan then sums one table byte per code per row,
//! 32 rows at a time with in-register table lookups (`pshufb` on AVX2; the same integer sums
//! in portable code elsewhere), keeps the best [`ScanParams::rerank`] rows by that sum, and
//! rescores them with the run's own dissimilarity.
//!
//! This is the 4-bit product-quantiser "fast scan" of André, Kermarrec and Le Scouarnec
//! ("Cache locality is not enough", VLDB 2015; FAISS's `IndexPQFastScan`), with one coordinate
//! per sub-quantiser and per-coordinate quantile cells instead of trained 2-D codebooks.
//!
//! **Why it is here beside the graph.** On descriptors without low-dimensional structure
//! (i.i.d. uniform 50-D rows, where distances concentrate) a navigable graph must visit a large
//! part of the collection for recall 0.95; the scan's cost is fixed (`d / 2` bytes and a few
//! instructions per row) and its recall depends only on the quantisation error against the gap
//! between the `k`-th and the `rerank`-th distance, so it holds on any data, and it builds in
//! one pass. Two bits per coordinate halve the bytes read per query (a million 50-D rows: 12.5
//! MB, which stays in a 16 MB last-level cache between queries) for a coarser first pass that a
//! deeper rescoring makes up. Integer sums make the candidate set the same on every CPU and thread count; ties
//! are broken by row id. No maintained crate offers a 4-bit table-lookup scan, so it is written
//! here.

use crate::search::Hit;
use nonrigid_encode::Distance;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BinaryHeap;

/// Rows per block of the code layout (one AVX2 lookup covers 16 rows of two coordinates).
const BLOCK_ROWS: usize = 32;
/// At most this many rows (evenly strided) set the quantile cells.
pub const QUANTILE_SAMPLE: usize = 65_536;
/// At least this many blocks per parallel chunk of the scan (32,768 rows).
const MIN_CHUNK_BLOCKS: usize = 1024;
/// Coordinate pairs summed in `u16` before a flush (each accumulator element gains at most 255
/// per pair: `64 * 255 < 2^16`).
const PAIRS_PER_PASS: usize = 64;

/// Parameters of the scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ScanParams {
    /// Bits per coordinate, 4 (16 cells; one coordinate per 4-bit code) or 2 (4 cells; two
    /// coordinates per code, so half the bytes per row); set at build.
    pub bits: u8,
    /// Rows rescored exactly (at least `k`); set at search.
    pub rerank: usize,
}

impl Default for ScanParams {
    fn default() -> Self {
        ScanParams {
            bits: 2,
            rerank: 256,
        }
    }
}

/// The scan's quantiser and codes over one run's rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantizedScan {
    /// The metric the run is compared by.
    pub distance: Distance,
    /// Search-time parameters.
    pub params: ScanParams,
    dim: usize,
    rows: usize,
    /// `dim x levels` cell representatives, coordinate after coordinate.
    centres: Vec<f32>,
    /// `dim x (levels - 1)` cell boundaries, coordinate after coordinate.
    bounds: Vec<f32>,
    /// The codes in blocks of 32 rows (see [`QuantizedScan::code`]).
    codes: Vec<u8>,
}

/// A candidate ordered by (score, row).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Candidate(u32, u32);

impl QuantizedScan {
    /// Whether runs compared by `d` can have a scan.
    pub fn supports(d: Distance) -> bool {
        matches!(d, Distance::L1 | Distance::L2 | Distance::Cosine)
    }

    /// Cells per coordinate.
    fn levels(&self) -> usize {
        1 << self.params.bits
    }

    /// Coordinates per 4-bit code.
    fn per_code(&self) -> usize {
        4 / self.params.bits as usize
    }

    /// The number of 4-bit codes per row.
    fn codes_per_row(&self) -> usize {
        self.dim.div_ceil(self.per_code())
    }

    /// Code pairs per row (one 32-byte group of a block each).
    fn pairs(&self) -> usize {
        self.codes_per_row().div_ceil(2)
    }

    fn blocks(&self) -> usize {
        self.rows.div_ceil(BLOCK_ROWS)
    }

    /// The vector a row is quantised as: the row itself, or the unit row for cosine.
    fn prepared(distance: Distance, row: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(row);
        if distance == Distance::Cosine {
            let n = row.iter().map(|v| v * v).sum::<f32>().sqrt();
            if n > 0.0 {
                out.iter_mut().for_each(|v| *v /= n);
            }
        }
    }

    /// Builds the scan of `n` rows of length `dim` given row after row in `data`; `None` for
    /// an unsupported metric, `dim == 0`, a length that does not divide or bits other than 2
    /// and 4.
    pub fn build(
        data: &[f32],
        dim: usize,
        distance: Distance,
        params: ScanParams,
    ) -> Option<QuantizedScan> {
        if !Self::supports(distance)
            || dim == 0
            || !data.len().is_multiple_of(dim)
            || !matches!(params.bits, 2 | 4)
        {
            return None;
        }
        let levels = 1usize << params.bits;
        let n = data.len() / dim;
        let stride = n.div_ceil(QUANTILE_SAMPLE).max(1);
        let mut buf = Vec::with_capacity(dim);
        let sample: Vec<Vec<f32>> = (0..n)
            .step_by(stride)
            .map(|i| {
                Self::prepared(distance, &data[i * dim..(i + 1) * dim], &mut buf);
                buf.clone()
            })
            .collect();
        let mut centres = vec![0.0f32; dim * levels];
        let mut bounds = vec![0.0f32; dim * (levels - 1)];
        let mut col: Vec<f32> = Vec::with_capacity(sample.len());
        for j in 0..dim {
            col.clear();
            // Non-finite values sort last and fall in the top cell.
            col.extend(sample.iter().map(|r| r[j]));
            col.sort_by(|a, b| a.total_cmp(b));
            let m = col.len();
            let nb = levels - 1;
            for c in 0..nb {
                bounds[j * nb + c] = if m == 0 {
                    0.0
                } else {
                    col[(c + 1) * m / levels]
                };
            }
            for c in 0..levels {
                let (lo, hi) = (c * m / levels, ((c + 1) * m / levels).max(c * m / levels));
                let cell = &col[lo..hi];
                let finite: Vec<f64> = cell
                    .iter()
                    .filter(|v| v.is_finite())
                    .map(|&v| v as f64)
                    .collect();
                centres[j * levels + c] = if finite.is_empty() {
                    // An empty cell (fewer rows than cells, or all equal): the nearest boundary.
                    bounds[j * nb + c.min(nb - 1)]
                } else {
                    (finite.iter().sum::<f64>() / finite.len() as f64) as f32
                };
            }
        }
        let mut scan = QuantizedScan {
            distance,
            params,
            dim,
            rows: n,
            centres,
            bounds,
            codes: Vec::new(),
        };
        let pairs = scan.pairs();
        let block_bytes = pairs * BLOCK_ROWS;
        let mut codes = vec![0u8; scan.blocks() * block_bytes];
        codes
            .par_chunks_mut(block_bytes)
            .enumerate()
            .for_each(|(b, block)| {
                let mut buf = Vec::with_capacity(dim);
                for r in 0..BLOCK_ROWS {
                    let i = b * BLOCK_ROWS + r;
                    if i >= n {
                        break;
                    }
                    Self::prepared(distance, &data[i * dim..(i + 1) * dim], &mut buf);
                    let per = scan.per_code();
                    for m in 0..scan.codes_per_row() {
                        let mut code = 0u8;
                        for t in 0..per {
                            if let Some(&v) = buf.get(m * per + t) {
                                code |=
                                    scan.cell(m * per + t, v) << (scan.params.bits as usize * t);
                            }
                        }
                        let at = (m / 2) * BLOCK_ROWS + (m % 2) * 16 + r % 16;
                        block[at] |= if r < 16 { code } else { code << 4 };
                    }
                }
            });
        scan.codes = codes;
        Some(scan)
    }

    /// The cell of value `v` in coordinate `j`: the number of boundaries below or at it.
    fn cell(&self, j: usize, v: f32) -> u8 {
        let nb = self.levels() - 1;
        let b = &self.bounds[j * nb..(j + 1) * nb];
        if v.is_nan() {
            return nb as u8;
        }
        b.partition_point(|&x| x <= v) as u8
    }

    /// The 4-bit code `m` of row `i` (with 4 bits, the cell of coordinate `m`; with 2, the
    /// cells of coordinates `2m` and `2m + 1` in its low and high two bits). Layout: block
    /// `i / 32`, code pair `m / 2`: 16 bytes for the even code then 16 for the odd one; byte
    /// `i % 16` holds row `i % 32` in its low nibble when below 16, else in its high nibble.
    pub fn code(&self, i: usize, m: usize) -> u8 {
        let block = &self.codes[(i / BLOCK_ROWS) * self.pairs() * BLOCK_ROWS..];
        let byte = block[(m / 2) * BLOCK_ROWS + (m % 2) * 16 + i % 16];
        if i % BLOCK_ROWS < 16 {
            byte & 15
        } else {
            byte >> 4
        }
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// The row length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Checks that the codes are whole and were built over `n` rows of length `dim`.
    pub fn check(&self, n: usize, dim: usize) -> Result<(), String> {
        if self.rows != n || self.dim != dim {
            return Err(format!(
                "the scan was built over {} rows of length {}, the descriptors have {n} of {dim}",
                self.rows, self.dim
            ));
        }
        if !Self::supports(self.distance) {
            return Err(format!("no scan for {:?} runs", self.distance));
        }
        if !matches!(self.params.bits, 2 | 4) {
            return Err(format!(
                "{} bits per coordinate (2 or 4 expected)",
                self.params.bits
            ));
        }
        let levels = self.levels();
        if Some(self.centres.len()) != dim.checked_mul(levels)
            || Some(self.bounds.len()) != dim.checked_mul(levels - 1)
        {
            return Err("the quantiser's tables have the wrong length".into());
        }
        let want = self
            .pairs()
            .checked_mul(BLOCK_ROWS)
            .and_then(|b| b.checked_mul(self.blocks()));
        if want != Some(self.codes.len()) {
            return Err(format!(
                "{} code bytes where {n} rows of length {dim} need {}",
                self.codes.len(),
                want.map_or("more".into(), |w| w.to_string())
            ));
        }
        Ok(())
    }

    /// The query's byte tables, 32 bytes per coordinate pair (see [`QuantizedScan::code`]).
    fn tables(&self, query: &[f32]) -> Vec<u8> {
        let mut q = Vec::with_capacity(self.dim);
        Self::prepared(self.distance, query, &mut q);
        let mut terms = vec![0.0f64; self.pairs() * 32];
        let mut top = 0.0f64;
        let (levels, per, bits) = (self.levels(), self.per_code(), self.params.bits as usize);
        for m in 0..self.codes_per_row() {
            let t = &mut terms[(m / 2) * 32 + (m % 2) * 16..][..16];
            for (c, slot) in t.iter_mut().enumerate() {
                *slot = 0.0;
                for k in 0..per {
                    let Some(&qj) = q.get(m * per + k) else {
                        continue;
                    };
                    let cell = (c >> (bits * k)) & (levels - 1);
                    let diff = qj as f64 - self.centres[(m * per + k) * levels + cell] as f64;
                    *slot += match self.distance {
                        Distance::L1 => diff.abs(),
                        _ => diff * diff,
                    };
                }
            }
            let least = t.iter().copied().fold(f64::INFINITY, f64::min);
            t.iter_mut().for_each(|v| *v -= least);
            top = t
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(top, f64::max);
        }
        let scale = if top > 0.0 { 255.0 / top } else { 0.0 };
        terms
            .iter()
            .map(|&v| {
                if v.is_finite() {
                    (v * scale).round().clamp(0.0, 255.0) as u8
                } else {
                    255
                }
            })
            .collect()
    }

    /// The approximate `k` nearest rows to `query` (of length [`QuantizedScan::dim`]), with
    /// `dissimilarity(query, row)` of each; `row(i)` gives row `i`. Empty unless
    /// [`QuantizedScan::check`] passes for the scan's own row count and length.
    pub fn search<'r>(
        &self,
        query: &[f32],
        k: usize,
        row: &(dyn Fn(usize) -> &'r [f32] + Sync),
        dissimilarity: &(dyn Fn(&[f32], &[f32]) -> f64 + Sync),
    ) -> Vec<Hit> {
        if k == 0
            || self.rows == 0
            || query.len() != self.dim
            || self.check(self.rows, self.dim).is_err()
        {
            return Vec::new();
        }
        // A rescoring depth read from a file may be anything: never more than the rows.
        let keep = self.params.rerank.max(k).min(self.rows);
        let candidates = self.candidates(query, keep);
        let mut hits: Vec<Hit> = candidates
            .into_iter()
            .map(|Candidate(_, i)| Hit {
                shape: i as usize,
                dissimilarity: dissimilarity(query, row(i as usize)),
            })
            .collect();
        hits.sort_by(|a, b| {
            let key = |h: &Hit| {
                if h.dissimilarity.is_nan() {
                    f64::INFINITY
                } else {
                    h.dissimilarity
                }
            };
            key(a).total_cmp(&key(b)).then(a.shape.cmp(&b.shape))
        });
        hits.truncate(k);
        hits
    }

    /// The best `keep` rows by the byte-table sum, ascending by (sum, row).
    fn candidates(&self, query: &[f32], keep: usize) -> Vec<Candidate> {
        let tables = self.tables(query);
        let blocks = self.blocks();
        // Few, large chunks: each chunk's heap fills and tightens once (the result does not
        // depend on the split).
        let per_chunk = blocks
            .div_ceil(2 * rayon::current_num_threads())
            .max(MIN_CHUNK_BLOCKS);
        let chunks: Vec<Vec<Candidate>> = (0..blocks.div_ceil(per_chunk))
            .into_par_iter()
            .map(|c| {
                let lo = c * per_chunk;
                let hi = ((c + 1) * per_chunk).min(blocks);
                self.scan_blocks(&tables, lo..hi, keep)
            })
            .collect();
        let mut all: Vec<Candidate> = chunks.into_iter().flatten().collect();
        all.sort_unstable();
        all.truncate(keep);
        all
    }

    /// The best `keep` rows of blocks `range`.
    fn scan_blocks(
        &self,
        tables: &[u8],
        range: std::ops::Range<usize>,
        keep: usize,
    ) -> Vec<Candidate> {
        let mut best = Best::new(keep);
        #[cfg(target_arch = "x86_64")]
        {
            if self.pairs() <= PAIRS_PER_PASS && std::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 is present (checked above).
                unsafe { self.scan_blocks_avx2(tables, range, &mut best) };
                return best.heap.into_vec();
            }
        }
        self.scan_blocks_portable(tables, range, best)
    }

    /// [`QuantizedScan::scan_blocks`] through [`block_sums`], for any row length.
    fn scan_blocks_portable(
        &self,
        tables: &[u8],
        range: std::ops::Range<usize>,
        mut best: Best,
    ) -> Vec<Candidate> {
        let pairs = self.pairs();
        let block_bytes = pairs * BLOCK_ROWS;
        let mut sums = [0u32; BLOCK_ROWS];
        for b in range {
            let block = &self.codes[b * block_bytes..(b + 1) * block_bytes];
            block_sums(block, tables, pairs, &mut sums);
            let base = b * BLOCK_ROWS;
            let valid = (self.rows - base).min(BLOCK_ROWS);
            for (r, &s) in sums[..valid].iter().enumerate() {
                best.offer(s, (base + r) as u32);
            }
        }
        best.heap.into_vec()
    }

    /// [`QuantizedScan::scan_blocks`] for rows of at most `2 * PAIRS_PER_PASS` coordinates:
    /// each block's 32 sums stay in two `u16` registers, and a block none of whose rows beats
    /// the current `keep`-th best is skipped after one comparison.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn scan_blocks_avx2(
        &self,
        tables: &[u8],
        range: std::ops::Range<usize>,
        best: &mut Best,
    ) {
        use std::arch::x86_64::*;
        let pairs = self.pairs();
        let block_bytes = pairs * BLOCK_ROWS;
        debug_assert!(pairs <= PAIRS_PER_PASS && tables.len() >= block_bytes);
        debug_assert!(self.codes.len() >= range.end * block_bytes);
        // Register element e holds row ROW_OF[e] of its half (see `block_sums_avx2`).
        const ROW_OF: [usize; 16] = [0, 2, 4, 6, 8, 10, 12, 14, 1, 3, 5, 7, 9, 11, 13, 15];
        for b in range {
            let block = self.codes.as_ptr().add(b * block_bytes);
            let [lo_even, lo_odd, hi_even, hi_odd] =
                accumulate_lookups(block, tables.as_ptr(), 0..pairs);
            // Sum the two coordinates' lanes: [even rows | odd rows] of each half.
            let sum_lo = _mm256_add_epi16(
                _mm256_permute2x128_si256(lo_even, lo_odd, 0x20),
                _mm256_permute2x128_si256(lo_even, lo_odd, 0x31),
            );
            let sum_hi = _mm256_add_epi16(
                _mm256_permute2x128_si256(hi_even, hi_odd, 0x20),
                _mm256_permute2x128_si256(hi_even, hi_odd, 0x31),
            );
            // Rows with sum <= threshold - 1, i.e. below the current keep-th best.
            let limit = best.threshold().saturating_sub(1).min(u16::MAX as u32) as u16;
            let lim = _mm256_set1_epi16(limit as i16);
            let pass_lo = _mm256_cmpeq_epi16(_mm256_min_epu16(sum_lo, lim), sum_lo);
            let pass_hi = _mm256_cmpeq_epi16(_mm256_min_epu16(sum_hi, lim), sum_hi);
            let mask_lo = _mm256_movemask_epi8(pass_lo) as u32;
            let mask_hi = _mm256_movemask_epi8(pass_hi) as u32;
            if (mask_lo | mask_hi) == 0 {
                continue;
            }
            let mut out = [[0u16; 16]; 2];
            _mm256_storeu_si256(out[0].as_mut_ptr() as *mut __m256i, sum_lo);
            _mm256_storeu_si256(out[1].as_mut_ptr() as *mut __m256i, sum_hi);
            let base = b * BLOCK_ROWS;
            let valid = (self.rows - base).min(BLOCK_ROWS);
            // In row order, so that ties keep the lower row.
            let mut row_sums = [0u32; BLOCK_ROWS];
            for e in 0..16 {
                row_sums[ROW_OF[e]] = out[0][e] as u32;
                row_sums[16 + ROW_OF[e]] = out[1][e] as u32;
            }
            for (r, &s) in row_sums[..valid].iter().enumerate() {
                best.offer(s, (base + r) as u32);
            }
        }
    }
}

/// The best `keep` candidates seen so far, by (score, row).
struct Best {
    heap: BinaryHeap<Candidate>,
    keep: usize,
    /// Scores at or above this cannot enter (`u32::MAX` until the heap is full).
    limit: u32,
}

impl Best {
    fn new(keep: usize) -> Best {
        Best {
            heap: BinaryHeap::with_capacity(keep + 1),
            keep,
            limit: u32::MAX,
        }
    }

    /// Scores below this may enter (rows arrive in increasing order, so an equal score loses
    /// to the kept row of the same score).
    fn threshold(&self) -> u32 {
        self.limit
    }

    fn offer(&mut self, score: u32, row: u32) {
        if self.keep == 0 || score >= self.limit {
            return;
        }
        self.heap.push(Candidate(score, row));
        if self.heap.len() > self.keep {
            self.heap.pop();
        }
        if self.heap.len() == self.keep {
            self.limit = self.heap.peek().map_or(u32::MAX, |c| c.0);
        }
    }
}

/// The table sums of the 32 rows of one block: `sums[r]` is the sum over coordinates `j` of
/// `tables[j][code(r, j)]`.
fn block_sums(block: &[u8], tables: &[u8], pairs: usize, sums: &mut [u32; BLOCK_ROWS]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present (checked above); the slices hold `pairs * 32` bytes.
            unsafe { block_sums_avx2(block, tables, pairs, sums) };
            return;
        }
    }
    block_sums_portable(block, tables, pairs, sums);
}

/// [`block_sums`] in portable code.
fn block_sums_portable(block: &[u8], tables: &[u8], pairs: usize, sums: &mut [u32; BLOCK_ROWS]) {
    *sums = [0; BLOCK_ROWS];
    for p in 0..pairs {
        let codes = &block[p * 32..(p + 1) * 32];
        let t = &tables[p * 32..(p + 1) * 32];
        for half in 0..2 {
            let (bytes, table) = (&codes[half * 16..][..16], &t[half * 16..][..16]);
            for (i, &byte) in bytes.iter().enumerate() {
                sums[i] += table[(byte & 15) as usize] as u32;
                sums[i + 16] += table[(byte >> 4) as usize] as u32;
            }
        }
    }
}

/// The table lookups of code pairs `pairs` of one block (codes at `block`, tables at `tables`,
/// 32 bytes per pair each), summed into four `u16` accumulators: rows 0-15 (low nibbles) even
/// and odd bytes, then rows 16-31 (high nibbles) even and odd bytes. The caller keeps
/// `pairs.len() <= PAIRS_PER_PASS` so no lane overflows, and both pointers valid that far.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn accumulate_lookups(
    block: *const u8,
    tables: *const u8,
    pairs: std::ops::Range<usize>,
) -> [std::arch::x86_64::__m256i; 4] {
    use std::arch::x86_64::*;
    let nibble = _mm256_set1_epi8(15);
    let low_bytes = _mm256_set1_epi16(0x00ff);
    let (mut lo_even, mut lo_odd) = (_mm256_setzero_si256(), _mm256_setzero_si256());
    let (mut hi_even, mut hi_odd) = (_mm256_setzero_si256(), _mm256_setzero_si256());
    for q in pairs {
        let v = _mm256_loadu_si256(block.add(q * 32) as *const __m256i);
        let t = _mm256_loadu_si256(tables.add(q * 32) as *const __m256i);
        let lo = _mm256_and_si256(v, nibble);
        let hi = _mm256_and_si256(_mm256_srli_epi16(v, 4), nibble);
        let rl = _mm256_shuffle_epi8(t, lo);
        let rh = _mm256_shuffle_epi8(t, hi);
        lo_even = _mm256_add_epi16(lo_even, _mm256_and_si256(rl, low_bytes));
        lo_odd = _mm256_add_epi16(lo_odd, _mm256_srli_epi16(rl, 8));
        hi_even = _mm256_add_epi16(hi_even, _mm256_and_si256(rh, low_bytes));
        hi_odd = _mm256_add_epi16(hi_odd, _mm256_srli_epi16(rh, 8));
    }
    [lo_even, lo_odd, hi_even, hi_odd]
}

/// [`block_sums`] with AVX2 byte shuffles: the even and odd bytes of each lookup are summed in
/// separate `u16` accumulators, flushed to `u32` every [`PAIRS_PER_PASS`] pairs.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn block_sums_avx2(block: &[u8], tables: &[u8], pairs: usize, sums: &mut [u32; BLOCK_ROWS]) {
    use std::arch::x86_64::*;
    debug_assert!(block.len() >= pairs * 32 && tables.len() >= pairs * 32);
    *sums = [0; BLOCK_ROWS];
    let mut p = 0;
    while p < pairs {
        let end = (p + PAIRS_PER_PASS).min(pairs);
        let accs = accumulate_lookups(block.as_ptr(), tables.as_ptr(), p..end);
        let mut out = [[0u16; 16]; 4];
        for (slot, acc) in out.iter_mut().zip(accs) {
            _mm256_storeu_si256(slot.as_mut_ptr() as *mut __m256i, acc);
        }
        // Element e < 8 of an accumulator is byte pair e of the even coordinate's lane (rows
        // 2e and 2e + 1); element 8 + e is the same rows for the odd coordinate.
        for e in 0..8 {
            sums[2 * e] += out[0][e] as u32 + out[0][e + 8] as u32;
            sums[2 * e + 1] += out[1][e] as u32 + out[1][e + 8] as u32;
            sums[16 + 2 * e] += out[2][e] as u32 + out[2][e + 8] as u32;
            sums[16 + 2 * e + 1] += out[3][e] as u32 + out[3][e + 8] as u32;
        }
        p = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random(n: usize, d: usize, seed: u64) -> Vec<f32> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n * d).map(|_| rng.random::<f32>()).collect()
    }

    fn exact(data: &[f32], d: usize, q: &[f32], k: usize, dist: Distance) -> Vec<usize> {
        let mut all: Vec<(f64, usize)> = data
            .chunks(d)
            .enumerate()
            .map(|(i, r)| (dist.eval(q, r), i))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all[..k].iter().map(|x| x.1).collect()
    }

    #[test]
    fn codes_are_the_quantile_cells_and_round_trip_through_the_layout() {
        // 1,000 rows of 5 coordinates; coordinate values i / 1000 make the cells exact.
        let d = 5;
        let data: Vec<f32> = (0..1000)
            .flat_map(|i| (0..d).map(move |j| ((i * (j + 1)) % 1000) as f32 / 1000.0))
            .collect();
        let p = ScanParams {
            bits: 4,
            ..ScanParams::default()
        };
        let s = QuantizedScan::build(&data, d, Distance::L2, p).unwrap();
        for i in [0, 1, 15, 16, 31, 32, 500, 999] {
            for j in 0..d {
                let v = data[i * d + j];
                // 16 cells of 62 or 63 of the 1,000 equally spaced values each.
                let want = ((v * 1000.0) as usize * 16 / 1000) as u8;
                let got = s.code(i, j);
                assert!(
                    got.abs_diff(want) <= 1,
                    "row {i} coord {j}: {got} vs {want}"
                );
                // The representative lies in its cell.
                let c = s.centres[j * 16 + got as usize];
                let (lo, hi) = (
                    if got == 0 {
                        f32::MIN
                    } else {
                        s.bounds[j * 15 + got as usize - 1]
                    },
                    if got == 15 {
                        f32::MAX
                    } else {
                        s.bounds[j * 15 + got as usize]
                    },
                );
                assert!(lo <= c && c <= hi, "centre {c} outside [{lo}, {hi}]");
            }
        }
        assert!(s.check(1000, d).is_ok());
        assert!(s.check(999, d).is_err());
        assert!(s.check(1000, d + 1).is_err());
    }

    #[test]
    fn two_bit_codes_hold_two_coordinates_and_find_the_neighbours() {
        let (n, d) = (20_000, 50);
        let data = random(n, d, 11);
        let p = ScanParams {
            bits: 2,
            rerank: 400,
        };
        let s = QuantizedScan::build(&data, d, Distance::L2, p).unwrap();
        assert_eq!(
            s.codes.len(),
            n.div_ceil(32) * 13 * 32,
            "13 code pairs of 25 codes"
        );
        for i in [0, 17, 19_999] {
            for m in 0..25 {
                let want = s.cell(2 * m, data[i * d + 2 * m])
                    | s.cell(2 * m + 1, data[i * d + 2 * m + 1]) << 2;
                assert_eq!(s.code(i, m), want, "row {i} code {m}");
            }
        }
        // Quartile cells of uniform values: boundaries near 1/4, 1/2, 3/4.
        for (c, want) in [0.25, 0.5, 0.75].into_iter().enumerate() {
            assert!((s.bounds[c] - want).abs() < 0.02, "{:?}", &s.bounds[..3]);
        }
        let row = |i: usize| &data[i * d..(i + 1) * d];
        let dis = |a: &[f32], b: &[f32]| Distance::L2.eval(a, b);
        let queries = random(20, d, 12);
        let mut found = 0;
        for q in queries.chunks(d) {
            let want = exact(&data, d, q, 10, Distance::L2);
            let got = s.search(q, 10, &row, &dis);
            found += got.iter().filter(|h| want.contains(&h.shape)).count();
        }
        assert!(
            found as f64 / 200.0 >= 0.95,
            "recall@10 {}",
            found as f64 / 200.0
        );
        // Odd length: the last code holds one coordinate.
        let s3 = QuantizedScan::build(&data[..300], 3, Distance::L1, p).unwrap();
        assert_eq!(s3.code(5, 1), s3.cell(2, data[17]));
        assert!(
            QuantizedScan::build(&data, d, Distance::L2, ScanParams { bits: 3, rerank: 9 })
                .is_none()
        );
    }

    #[test]
    fn the_simd_sums_equal_the_portable_sums() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for pairs in [1, 3, 25, 64, 65, 200] {
            let block: Vec<u8> = (0..pairs * 32).map(|_| rng.random()).collect();
            let tables: Vec<u8> = (0..pairs * 32).map(|_| rng.random()).collect();
            let mut a = [0u32; 32];
            let mut b = [0u32; 32];
            block_sums(&block, &tables, pairs, &mut a);
            block_sums_portable(&block, &tables, pairs, &mut b);
            assert_eq!(a, b, "{pairs} pairs");
            // Row 17, by the layout's definition.
            let want: u32 = (0..pairs * 2)
                .map(|j| {
                    let byte = block[(j / 2) * 32 + (j % 2) * 16 + 1];
                    tables[(j / 2) * 32 + (j % 2) * 16 + (byte >> 4) as usize] as u32
                })
                .sum();
            assert_eq!(b[17], want);
        }
    }

    #[test]
    fn the_scan_finds_the_exact_neighbours_of_uniform_rows() {
        // Uniform 50-D rows: the case a graph finds hardest.
        let (n, d) = (20_000, 50);
        let data = random(n, d, 1);
        let queries = random(20, d, 2);
        for dist in [Distance::L2, Distance::L1, Distance::Cosine] {
            let s = QuantizedScan::build(
                &data,
                d,
                dist,
                ScanParams {
                    bits: 4,
                    rerank: 100,
                },
            )
            .unwrap();
            let row = |i: usize| &data[i * d..(i + 1) * d];
            let dis = |a: &[f32], b: &[f32]| dist.eval(a, b);
            let mut found = 0;
            for q in queries.chunks(d) {
                let want = exact(&data, d, q, 10, dist);
                let got = s.search(q, 10, &row, &dis);
                assert_eq!(got.len(), 10);
                assert!(got
                    .windows(2)
                    .all(|w| w[0].dissimilarity <= w[1].dissimilarity));
                found += got.iter().filter(|h| want.contains(&h.shape)).count();
            }
            let recall = found as f64 / 200.0;
            assert!(recall >= 0.97, "{dist:?}: recall@10 {recall}");
            // A member finds itself first, at distance 0.
            let hit = s.search(row(1234), 1, &row, &dis);
            assert_eq!(hit[0].shape, 1234, "{dist:?}");
            assert!(hit[0].dissimilarity.abs() < 1e-9);
        }
    }

    #[test]
    fn the_register_scan_keeps_the_same_candidates_as_the_portable_scan() {
        for (n, d, keep, bits) in [
            (5_000, 50, 100, 4),
            (4_001, 7, 33, 4),
            (3_000, 128, 1, 4),
            (64, 3, 64, 4),
            (5_000, 50, 100, 2),
            (3_000, 255, 20, 2),
        ] {
            let data = random(n, d, 8);
            let p = ScanParams { bits, rerank: 1 };
            let s = QuantizedScan::build(&data, d, Distance::L2, p).unwrap();
            let t = s.tables(&random(1, d, 9));
            let blocks = s.blocks();
            let mut a = s.scan_blocks(&t, 0..blocks, keep);
            let mut b = s.scan_blocks_portable(&t, 0..blocks, Best::new(keep));
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b, "{n} x {d}, keep {keep}, {bits} bits");
            assert_eq!(a.len(), keep.min(n));
        }
    }

    #[test]
    fn the_result_does_not_depend_on_the_thread_count() {
        let (n, d) = (70_000, 9);
        let data = random(n, d, 3);
        let s = QuantizedScan::build(
            &data,
            d,
            Distance::L2,
            ScanParams {
                bits: 4,
                rerank: 40,
            },
        )
        .unwrap();
        let q = random(1, d, 5);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| s.candidates(&q, 40));
        let b = three.install(|| s.candidates(&q, 40));
        assert_eq!(a, b);
        let s1 = one.install(|| QuantizedScan::build(&data, d, Distance::L2, s.params).unwrap());
        assert_eq!(s1, s);
    }

    #[test]
    fn odd_lengths_few_rows_constant_and_non_finite_values_are_handled() {
        // 3 rows (fewer than a block), odd length, a constant coordinate, a NaN and an infinity.
        let data = vec![
            0.0,
            1.0,
            5.0, //
            1.0,
            1.0,
            f32::NAN, //
            2.0,
            1.0,
            f32::INFINITY,
        ];
        let s = QuantizedScan::build(&data, 3, Distance::L1, ScanParams::default()).unwrap();
        let row = |i: usize| &data[i * 3..(i + 1) * 3];
        let dis = |a: &[f32], b: &[f32]| Distance::L1.eval(a, b);
        let hits = s.search(&[0.1, 1.0, 5.0], 3, &row, &dis);
        assert_eq!(hits.len(), 3);
        assert_eq!(hits[0].shape, 0);
        assert!(
            s.search(&[0.0, 0.0], 3, &row, &dis).is_empty(),
            "wrong query length"
        );
        assert!(s.search(&[0.0; 3], 0, &row, &dis).is_empty());
        assert!(QuantizedScan::build(&data, 2, Distance::L1, ScanParams::default()).is_none());
        assert!(
            QuantizedScan::build(&data, 3, Distance::ChiSquare, ScanParams::default()).is_none()
        );
        let empty = QuantizedScan::build(&[], 4, Distance::L2, ScanParams::default()).unwrap();
        assert!(empty.is_empty());
        assert!(empty.search(&[0.0; 4], 5, &row, &dis).is_empty());
    }
}
