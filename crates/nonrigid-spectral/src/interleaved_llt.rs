//! Sparse Cholesky solves for a block of right-hand sides stored *interleaved* (vertex-major:
//! the `p` values of one row side by side), for the eigensolver's shift-invert steps.
//!
//! The factor is faer's supernodal LLT (ordered by `crate::eigen::llt_factor`), copied into
//! compressed columns without the exact zeros of its relaxed supernodes; only the triangular
//! solves are hand-written.
//! faer's supernodal factorisation is several times faster than its simplicial one on mesh
//! Laplacians, but its dense-block solves and a supernodal variant of ours were slower than
//! column sweeps on these narrow supernodes. faer solves a block four columns at a time, each
//! column strided by `n`, so a block of 16 reads the factor four times and touches one value
//! per cache line; a 10K-vertex mesh spent about 30% of its eigen-solve there (perf). Here one
//! sweep over the factor updates all `p` right-hand sides of a row with contiguous vector
//! operations, and the mass weighting between the two solves of the squared operator happens in
//! the permuted, interleaved order, so the block is gathered and scattered once per step. The
//! Chebyshev filter's three-term recurrence writes the next solve's weighted right-hand side in
//! the same pass as the next term, one pass over the block per degree instead of two. Two
//! consecutive columns of a supernode are swept as a pair over the union of their rows (zeros
//! stored where only one is non-zero, while that adds at most a third): forward, each row of the
//! right-hand sides is loaded and stored once for both updates, in the same order and so with
//! the same bits as two single sweeps; backward, the two columns' sums run as two independent
//! chains, where one column alone waits on its accumulator's latency. On the 10K-vertex models
//! about 90% of the columns are paired for 3% more stored entries, and the solves take about a
//! quarter less time (`docs/benchmarks.md`). Each
//! thread sweeps the whole factor for its share of the columns: giving the threads separate
//! subtrees of the elimination tree instead was no faster, since two simultaneous sweeps read
//! the factor through the shared cache about once (`docs/benchmarks.md`). The
//! kernels are compiled for AVX-512 or AVX2 when the CPU has them
//! ([`nonrigid_mesh::simd::with_wide_simd`]; no FMA contraction, so the arithmetic is the plain
//! multiply-then-subtract of the portable path), with unchecked indexing on the invariants that
//! [`InterleavedLlt::new`] verifies.

use faer::reborrow::Reborrow;
use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use faer::sparse::linalg::SupernodalThreshold;
use faer::{MatMut, MatRef, Par};

/// `L L^T = P K P^T` with the diagonal of `L` kept as reciprocals and the strictly lower part in
/// compressed columns, for applying `K^-1 D` with a fixed diagonal `D` (the mass matrix).
pub(crate) struct InterleavedLlt {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<u32>,
    vals: Vec<f64>,
    inv_diag: Vec<f64>,
    /// `perm[i]` is the original row of permuted row `i`.
    perm: Vec<u32>,
    /// The diagonal of `D` in permuted order.
    weights: Vec<f64>,
    /// `paired[j]`: columns `j` and `j + 1` are swept together (column `j`'s rows are `j + 1`
    /// followed by exactly column `j + 1`'s rows); pairs are disjoint, formed from column 0 up.
    paired: Vec<bool>,
}

impl InterleavedLlt {
    /// Factors the symmetric positive definite `k` (lower triangle read), with `D = diag(weights)`;
    /// errors are faer's, as text.
    pub(crate) fn new(
        k: faer::sparse::SparseColMatRef<'_, usize, f64>,
        weights: &[f64],
    ) -> Result<Self, String> {
        let n = k.nrows();
        if weights.len() != n {
            return Err(format!("{} weights for {n} rows", weights.len()));
        }
        if n > u32::MAX as usize {
            return Err(format!("{n} rows exceed the 32-bit row index"));
        }
        // Supernodal (dense blocks) for speed; the solves run on its columns, compressed.
        let (symbolic, values) =
            crate::eigen::llt_factor(k, Par::Seq, SupernodalThreshold::FORCE_SUPERNODAL)?;
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(values.len().saturating_sub(n));
        let mut vals = Vec::with_capacity(values.len().saturating_sub(n));
        let mut inv_diag = Vec::with_capacity(n);
        let mut paired = Vec::with_capacity(n);
        // The shared rows of a candidate pair (block rows), reused across supernodes.
        let mut shared = Vec::new();
        col_ptr.push(0);
        let SymbolicCholeskyRaw::Supernodal(s) = symbolic.raw() else {
            return Err("faer returned a simplicial factor where supernodal was forced".into());
        };
        // Supernode `t` holds columns `begin..end` as a dense column-major block: its
        // first `end - begin` rows are those columns' diagonal block (lower triangle),
        // the others the rows `row_idx[col_ptr_for_row_idx[t]..]`, all past `end`.
        let (begin, end) = (s.supernode_begin(), s.supernode_end());
        let (rp, vp, ri) = (s.col_ptr_for_row_idx(), s.col_ptr_for_val(), s.row_idx());
        for t in 0..s.n_supernodes() {
            let (b0, b1) = (begin[t], end[t]);
            let ncols = b1 - b0;
            let block = &values[vp[t]..vp[t + 1]];
            if ncols == 0 || b1 > n || block.len() % ncols != 0 || block.len() / ncols < ncols {
                return Err(format!("supernode {t} of the factor has a malformed block"));
            }
            let nrows = block.len() / ncols;
            let pattern_rows = &ri[rp[t]..rp[t] + (nrows - ncols)];
            if pattern_rows.iter().any(|&r| r < b1 || r >= n) {
                return Err(format!("supernode {t} of the factor has rows out of order"));
            }
            let row_of = |r: usize| {
                if r < ncols {
                    b0 + r
                } else {
                    pattern_rows[r - ncols]
                }
            };
            let col = |c: usize| &block[c * nrows..(c + 1) * nrows];
            let mut c = 0;
            while c < ncols {
                let x = col(c);
                inv_diag.push(x[c].recip());
                if c + 1 < ncols && pair_rows(x, col(c + 1), c, &mut shared) {
                    // Column c: row c + 1 (even if zero), then the shared rows; column c + 1:
                    // the shared rows.
                    let y = col(c + 1);
                    row_idx.push(row_of(c + 1) as u32);
                    vals.push(x[c + 1]);
                    row_idx.extend(shared.iter().map(|&r| row_of(r) as u32));
                    vals.extend(shared.iter().map(|&r| x[r]));
                    col_ptr.push(row_idx.len());
                    inv_diag.push(y[c + 1].recip());
                    row_idx.extend(shared.iter().map(|&r| row_of(r) as u32));
                    vals.extend(shared.iter().map(|&r| y[r]));
                    col_ptr.push(row_idx.len());
                    paired.extend([true, false]);
                    c += 2;
                } else {
                    for (r, &v) in x.iter().enumerate().skip(c + 1) {
                        if v != 0.0 {
                            row_idx.push(row_of(r) as u32);
                            vals.push(v);
                        }
                    }
                    col_ptr.push(row_idx.len());
                    paired.push(false);
                    c += 1;
                }
            }
        }
        if inv_diag.len() != n {
            return Err(format!(
                "the factor's supernodes cover {} of {n} columns",
                inv_diag.len()
            ));
        }
        let perm: Vec<u32> = match symbolic.perm() {
            Some(p) => p.arrays().0.iter().map(|&i| i as u32).collect(),
            None => (0..n as u32).collect(),
        };
        let weights = perm.iter().map(|&o| weights[o as usize]).collect();
        if !pairs_are_nested(&paired, &col_ptr, &row_idx) {
            return Err("a swept pair of factor columns does not share its rows".into());
        }
        Ok(InterleavedLlt {
            n,
            col_ptr,
            row_idx,
            vals,
            inv_diag,
            perm,
            weights,
            paired,
        })
    }

    /// Entries of the factor, diagonal included.
    pub(crate) fn nnz(&self) -> usize {
        self.vals.len() + self.n
    }

    /// Column pairs swept together ([`InterleavedLlt::paired`]).
    pub(crate) fn pairs(&self) -> usize {
        self.paired.iter().filter(|&&p| p).count()
    }

    /// `w <- (K^-1 D)^power w`, column chunks in parallel (one chunk per rayon thread).
    pub(crate) fn apply(&self, w: MatMut<'_, f64>, power: usize) {
        self.in_column_parts(
            w,
            #[inline(always)]
            |part| self.apply_part(part, power),
        );
    }

    /// Runs `f` on contiguous column chunks of `w` in parallel, one chunk per rayon thread, in
    /// the wide-vector context of the solves (best an `#[inline(always)]` closure): after faer's
    /// AVX-512 kernels, baseline SSE code in the gathers, scatters and recurrences pays a state
    /// penalty (`nonrigid_mesh::simd`).
    fn in_column_parts(&self, w: MatMut<'_, f64>, f: impl Fn(MatMut<'_, f64>) + Sync) {
        use rayon::prelude::*;
        assert_eq!(w.nrows(), self.n);
        let threads = rayon::current_num_threads().max(1);
        let per = w.ncols().div_ceil(threads).max(1);
        let mut parts = Vec::new();
        let mut rest = w;
        while rest.ncols() > 0 {
            let take = per.min(rest.ncols());
            let (a, r) = rest.split_at_col_mut(take);
            parts.push(a);
            rest = r;
        }
        parts.into_par_iter().for_each(|part| {
            nonrigid_mesh::simd::with_wide_simd(
                #[inline(always)]
                || f(part),
            )
        });
    }

    /// The columns of `w` into `y` in the permuted, interleaved layout (`y[i * p + r]` is row
    /// `perm[i]` of column `r`), each row times its weight.
    #[inline(always)]
    fn gather_weighted(&self, w: MatRef<'_, f64>, y: &mut [f64]) {
        let p = w.ncols();
        let cols = crate::eigen::column_slices(w);
        for ((row, &o), &d) in y.chunks_exact_mut(p).zip(&self.perm).zip(&self.weights) {
            for (v, col) in row.iter_mut().zip(&cols) {
                *v = d * col[o as usize];
            }
        }
    }

    /// The inverse of [`InterleavedLlt::gather_weighted`] without weights: `y` back into the
    /// columns of `w`.
    #[inline(always)]
    fn scatter(&self, y: &[f64], w: MatMut<'_, f64>) {
        let p = w.ncols();
        let mut cols = crate::eigen::columns_mut(w);
        for (row, &o) in y.chunks_exact(p).zip(&self.perm) {
            for (&v, col) in row.iter().zip(cols.iter_mut()) {
                col[o as usize] = v;
            }
        }
    }

    /// `w = T_degree((S - c) / c) w` with `S = (L L^T)^-1 M` and `c = centre`, by the
    /// three-term recurrence `T_{j+1} = 2 X T_j - T_{j-1}` (one solve per degree), the
    /// columns split over the threads as in [`InterleavedLlt::apply`].
    pub(crate) fn apply_chebyshev(&self, w: MatMut<'_, f64>, degree: usize, centre: f64) {
        self.in_column_parts(
            w,
            #[inline(always)]
            |part| self.chebyshev_part(part, degree.max(1), centre),
        );
    }

    #[inline(always)]
    fn chebyshev_part(&self, w: MatMut<'_, f64>, degree: usize, centre: f64) {
        let (n, p) = (self.n, w.ncols());
        let weights = &self.weights;
        // prev = T_{j-1} x, cur = T_j x, both in the permuted, interleaved layout; s = D T_j x,
        // the next solve's right-hand side, written in the same pass as the term it weighs.
        let mut prev = crate::scratch::take(n * p);
        let mut s = crate::scratch::take(n * p);
        self.gather_weighted_pair(w.rb(), &mut prev, &mut s);
        let mut cur = crate::scratch::take(n * p);
        let inv = 1.0 / centre;
        for j in 0..degree {
            self.solve_interleaved(&mut s, p);
            let more = j + 1 < degree;
            let rows = s
                .chunks_exact_mut(p)
                .zip(cur.chunks_exact_mut(p))
                .zip(prev.chunks_exact_mut(p))
                .zip(weights);
            if j == 0 {
                // T_1 x = (S x - c x) / c.
                for (((sr, cr), pr), &d) in rows {
                    for ((sv, cv), &x) in sr.iter_mut().zip(cr.iter_mut()).zip(pr.iter()) {
                        let t = *sv * inv - x;
                        *cv = t;
                        if more {
                            *sv = d * t;
                        }
                    }
                }
            } else {
                // T_{j+1} x = 2 (S T_j x - c T_j x) / c - T_{j-1} x, written over prev.
                for (((sr, cr), pr), &d) in rows {
                    for ((sv, &c), pv) in sr.iter_mut().zip(cr.iter()).zip(pr.iter_mut()) {
                        let t = 2.0 * (*sv * inv - c) - *pv;
                        *pv = t;
                        if more {
                            *sv = d * t;
                        }
                    }
                }
                std::mem::swap(&mut prev, &mut cur);
            }
        }
        self.scatter(&cur, w);
        crate::scratch::put(prev);
        crate::scratch::put(cur);
        crate::scratch::put(s);
    }

    /// The columns of `w` into `x` in the permuted, interleaved layout of
    /// [`InterleavedLlt::gather_weighted`], and the same rows times their weights into `dx`.
    #[inline(always)]
    fn gather_weighted_pair(&self, w: MatRef<'_, f64>, x: &mut [f64], dx: &mut [f64]) {
        let p = w.ncols();
        let cols = crate::eigen::column_slices(w);
        for (((xr, dr), &o), &d) in x
            .chunks_exact_mut(p)
            .zip(dx.chunks_exact_mut(p))
            .zip(&self.perm)
            .zip(&self.weights)
        {
            for ((xv, dv), col) in xr.iter_mut().zip(dr.iter_mut()).zip(&cols) {
                let v = col[o as usize];
                *xv = v;
                *dv = d * v;
            }
        }
    }

    #[inline(always)]
    fn apply_part(&self, w: MatMut<'_, f64>, power: usize) {
        let (n, p) = (self.n, w.ncols());
        let permuted = &self.weights;
        let mut y = crate::scratch::take(n * p);
        self.gather_weighted(w.rb(), &mut y);
        for step in 0..power {
            if step > 0 {
                for (row, &d) in y.chunks_exact_mut(p).zip(permuted) {
                    row.iter_mut().for_each(|x| *x *= d);
                }
            }
            self.solve_interleaved(&mut y, p);
        }
        self.scatter(&y, w);
        crate::scratch::put(y);
    }

    /// Solves `L L^T y = y` in place for `p` interleaved right-hand sides (permuted order).
    fn solve_interleaved(&self, y: &mut [f64], p: usize) {
        nonrigid_mesh::simd::with_wide_simd(
            #[inline(always)]
            || self.solve_dispatch(y, p),
        )
    }

    #[inline(always)]
    fn solve_dispatch(&self, y: &mut [f64], p: usize) {
        match p {
            16 => self.solve_fixed::<16>(y),
            8 => self.solve_fixed::<8>(y),
            4 => self.solve_fixed::<4>(y),
            _ => self.solve_any(y, p),
        }
    }

    /// The strictly lower rows and values of column `j` of the factor.
    ///
    /// # Safety
    /// `j < n` (so `col_ptr[j + 1]` exists and bounds both slices, by construction in `new`).
    #[inline(always)]
    unsafe fn column_unchecked(&self, j: usize) -> (&[u32], &[f64]) {
        // SAFETY: the caller's j < n; col_ptr has n + 1 ascending entries ending at the
        // lengths of row_idx and vals.
        unsafe {
            let (a, b) = (
                *self.col_ptr.get_unchecked(j),
                *self.col_ptr.get_unchecked(j + 1),
            );
            (
                self.row_idx.get_unchecked(a..b),
                self.vals.get_unchecked(a..b),
            )
        }
    }

    /// Forward then backward substitution with `P` right-hand sides known at compile time.
    /// Indexing is unchecked: `new` verified that every stored row index `i` of column `j`
    /// satisfies `j < i < n`, so row `i`'s `P` values lie inside the `n * P` slice, and
    /// [`pairs_are_nested`] that a pair's rows are as described at [`InterleavedLlt::paired`].
    ///
    /// A pair of columns `(j, j + 1)` is swept in one pass over their shared rows: forward, each
    /// row is loaded and stored once for both updates (in the order of two single sweeps, so the
    /// same bits); backward, both columns' sums run side by side, two independent chains where a
    /// single column is bound by the latency of its one accumulator, and column `j`'s term of row
    /// `j + 1` comes last instead of first.
    // The lane loops index local arrays and raw row pointers in step, which an iterator over one
    // of them would not express.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn solve_fixed<const P: usize>(&self, y: &mut [f64]) {
        let n = self.n;
        assert_eq!(y.len(), n * P);
        assert_eq!(self.paired.len(), n);
        let base = y.as_mut_ptr();
        let mut j = 0;
        while j < n {
            // SAFETY: j < n (and j + 1 < n for a pair, by `pairs_are_nested`), so rows j and j + 1
            // are in bounds; the rows i > j (> j + 1 for a pair) touched below are distinct
            // from them, so the copies `yj`, `ya` and the writes do not alias.
            unsafe {
                let d = *self.inv_diag.get_unchecked(j);
                let pj = base.add(j * P);
                let mut yj = [0.0f64; P];
                for r in 0..P {
                    let v = *pj.add(r) * d;
                    *pj.add(r) = v;
                    yj[r] = v;
                }
                let (rows, lower) = self.column_unchecked(j);
                if *self.paired.get_unchecked(j) {
                    let a = j + 1;
                    let da = *self.inv_diag.get_unchecked(a);
                    let pa = base.add(a * P);
                    let l_aj = *lower.get_unchecked(0);
                    let mut ya = [0.0f64; P];
                    for r in 0..P {
                        let v = (*pa.add(r) - l_aj * yj[r]) * da;
                        *pa.add(r) = v;
                        ya[r] = v;
                    }
                    let (rows_a, lower_a) = self.column_unchecked(a);
                    let lower_j = lower.get_unchecked(1..);
                    for ((&i, &lj), &la) in rows_a.iter().zip(lower_j).zip(lower_a) {
                        let pi = base.add(i as usize * P);
                        for r in 0..P {
                            *pi.add(r) = (*pi.add(r) - lj * yj[r]) - la * ya[r];
                        }
                    }
                    j += 2;
                } else {
                    for (&i, &l) in rows.iter().zip(lower) {
                        let pi = base.add(i as usize * P);
                        for r in 0..P {
                            *pi.add(r) -= l * yj[r];
                        }
                    }
                    j += 1;
                }
            }
        }
        let mut top = n;
        while top > 0 {
            let a = top - 1;
            // SAFETY: as above; a pair ending at `a` starts at `a - 1`.
            unsafe {
                let pa = base.add(a * P);
                let mut acc_a = [0.0f64; P];
                for r in 0..P {
                    acc_a[r] = *pa.add(r);
                }
                let (rows_a, lower_a) = self.column_unchecked(a);
                let da = *self.inv_diag.get_unchecked(a);
                if a > 0 && *self.paired.get_unchecked(a - 1) {
                    let j = a - 1;
                    let pj = base.add(j * P);
                    let mut acc_j = [0.0f64; P];
                    for r in 0..P {
                        acc_j[r] = *pj.add(r);
                    }
                    let (_, lower) = self.column_unchecked(j);
                    let l_aj = *lower.get_unchecked(0);
                    let lower_j = lower.get_unchecked(1..);
                    for ((&i, &la), &lj) in rows_a.iter().zip(lower_a).zip(lower_j) {
                        let pi = base.add(i as usize * P);
                        for r in 0..P {
                            let x = *pi.add(r);
                            acc_a[r] -= la * x;
                            acc_j[r] -= lj * x;
                        }
                    }
                    let dj = *self.inv_diag.get_unchecked(j);
                    for r in 0..P {
                        let xa = acc_a[r] * da;
                        *pa.add(r) = xa;
                        *pj.add(r) = (acc_j[r] - l_aj * xa) * dj;
                    }
                    top -= 2;
                } else {
                    for (&i, &l) in rows_a.iter().zip(lower_a) {
                        let pi = base.add(i as usize * P);
                        for r in 0..P {
                            acc_a[r] -= l * *pi.add(r);
                        }
                    }
                    for r in 0..P {
                        *pa.add(r) = acc_a[r] * da;
                    }
                    top -= 1;
                }
            }
        }
    }

    /// [`Self::solve_fixed`] for any number of right-hand sides.
    #[inline(always)]
    fn solve_any(&self, y: &mut [f64], p: usize) {
        let n = self.n;
        let mut acc = vec![0.0f64; p];
        for j in 0..n {
            let (head, tail) = y.split_at_mut((j + 1) * p);
            let yj = &mut head[j * p..];
            let d = self.inv_diag[j];
            yj.iter_mut().for_each(|x| *x *= d);
            for q in self.col_ptr[j]..self.col_ptr[j + 1] {
                let at = (self.row_idx[q] as usize - j - 1) * p;
                let l = self.vals[q];
                tail[at..at + p]
                    .iter_mut()
                    .zip(yj.iter())
                    .for_each(|(yi, &x)| *yi -= l * x);
            }
        }
        // Backward, pairs as in `solve_fixed` (the same operations in the same order, so that
        // every block width gives the same bits).
        let mut acc_j = vec![0.0f64; p];
        let mut top = n;
        while top > 0 {
            let a = top - 1;
            let pair = a > 0 && self.paired[a - 1];
            let (head, tail) = y.split_at_mut((a + 1) * p);
            acc.copy_from_slice(&head[a * p..]);
            if pair {
                acc_j.copy_from_slice(&head[(a - 1) * p..a * p]);
            }
            let lower_j = if pair {
                &self.vals[self.col_ptr[a - 1] + 1..self.col_ptr[a]]
            } else {
                &[]
            };
            for (t, q) in (self.col_ptr[a]..self.col_ptr[a + 1]).enumerate() {
                let at = (self.row_idx[q] as usize - a - 1) * p;
                let l = self.vals[q];
                let x = &tail[at..at + p];
                acc.iter_mut().zip(x).for_each(|(s, &x)| *s -= l * x);
                if pair {
                    let lj = lower_j[t];
                    acc_j.iter_mut().zip(x).for_each(|(s, &x)| *s -= lj * x);
                }
            }
            let d = self.inv_diag[a];
            let ya = &mut head[a * p..];
            ya.iter_mut().zip(&acc).for_each(|(y, &s)| *y = s * d);
            if pair {
                let j = a - 1;
                let l_aj = self.vals[self.col_ptr[j]];
                let dj = self.inv_diag[j];
                let (yj, ya) = head[j * p..].split_at_mut(p);
                for ((y, &s), &xa) in yj.iter_mut().zip(&acc_j).zip(ya.iter()) {
                    *y = (s - l_aj * xa) * dj;
                }
                top -= 2;
            } else {
                top -= 1;
            }
        }
    }
}

/// The rows below `c + 1` where either of the columns `c`, `c + 1` of a supernode (`x`, `y`:
/// their dense columns, diagonal block included) is non-zero, into `shared`, and whether the
/// two are better swept as a pair over those rows (zeros stored where only one of them is
/// non-zero) than singly over their own non-zeros: a row of the pair costs one load and store
/// of the right-hand sides for two updates, and the pair is taken while the union stores at most
/// a third more entries than the two columns' non-zeros.
fn pair_rows(x: &[f64], y: &[f64], c: usize, shared: &mut Vec<usize>) -> bool {
    shared.clear();
    let mut own = 0usize;
    for (r, (&a, &b)) in x.iter().zip(y).enumerate().skip(c + 2) {
        own += usize::from(a != 0.0) + usize::from(b != 0.0);
        if a != 0.0 || b != 0.0 {
            shared.push(r);
        }
    }
    3 * 2 * shared.len() <= 4 * own
}

/// Whether every pair of [`InterleavedLlt::paired`] is laid out as the sweeps assume: column `j`
/// holds row `j + 1` first and then exactly the rows of column `j + 1`, and no column is in two
/// pairs.
fn pairs_are_nested(paired: &[bool], col_ptr: &[usize], row_idx: &[u32]) -> bool {
    let n = paired.len();
    if col_ptr.len() != n + 1 {
        return false;
    }
    let rows = |j: usize| &row_idx[col_ptr[j]..col_ptr[j + 1]];
    (0..n).filter(|&j| paired[j]).all(|j| {
        j + 1 < n
            && !paired[j + 1]
            && rows(j).first() == Some(&((j + 1) as u32))
            && rows(j)[1..] == *rows(j + 1)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::sparse::{SparseColMat, Triplet};
    use faer::Mat;

    /// The largest `f(i, r)` over the rows `i < n` and columns `r < p` of a block.
    fn max_entry(n: usize, p: usize, f: impl Fn(usize, usize) -> f64) -> f64 {
        (0..p)
            .flat_map(|r| (0..n).map(move |i| (i, r)))
            .map(|(i, r)| f(i, r))
            .fold(0.0f64, f64::max)
    }

    /// A random sparse SPD matrix: a ring with random chords, diagonally dominant.
    fn spd(n: usize) -> SparseColMat<usize, f64> {
        let mut t = Vec::new();
        let mut diag = vec![1.0f64; n];
        let add = |i: usize, j: usize, v: f64, t: &mut Vec<Triplet<usize, usize, f64>>| {
            t.push(Triplet::new(i, j, v));
            t.push(Triplet::new(j, i, v));
        };
        for i in 0..n {
            let j = (i + 1) % n;
            let c = (i * 37 + 11) % n;
            let v = -0.3 - 0.01 * (i % 7) as f64;
            add(i, j, v, &mut t);
            diag[i] -= v;
            diag[j] -= v;
            if c != i && c != j && (c + 1) % n != i {
                add(i, c, -0.1, &mut t);
                diag[i] += 0.1;
                diag[c] += 0.1;
            }
        }
        for (i, d) in diag.iter().enumerate() {
            t.push(Triplet::new(i, i, *d));
        }
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap()
    }

    #[test]
    fn interleaved_solves_match_the_operator_for_every_block_width_and_power() {
        let n = 300;
        let k = spd(n);
        let weights: Vec<f64> = (0..n).map(|i| 0.5 + (i % 5) as f64 * 0.25).collect();
        let f = InterleavedLlt::new(k.as_ref(), &weights).unwrap();
        assert!(f.nnz() >= n);
        for &p in &[1usize, 3, 4, 8, 16, 17] {
            for power in 1..=2 {
                let x0 = Mat::<f64>::from_fn(n, p, |i, r| ((i * 13 + r * 7) % 29) as f64 - 14.0);
                let mut x = x0.clone();
                f.apply(x.as_mut(), power);
                // Undo one step at a time: y = K x / D, `power` times, must give x0 back.
                let mut y = x.clone();
                for _ in 0..power {
                    let mut ky = Mat::<f64>::zeros(n, p);
                    faer::sparse::linalg::matmul::sparse_dense_matmul(
                        ky.as_mut(),
                        faer::Accum::Replace,
                        k.as_ref(),
                        y.as_ref(),
                        1.0,
                        Par::Seq,
                    );
                    y = Mat::from_fn(n, p, |i, r| ky[(i, r)] / weights[i]);
                }
                let err = max_entry(n, p, |i, r| (y[(i, r)] - x0[(i, r)]).abs());
                assert!(err < 1e-10, "p = {p}, power = {power}: error {err}");
            }
        }
    }

    #[test]
    fn chebyshev_filter_matches_its_three_term_recurrence_by_single_solves() {
        // w = T_d((S - c) / c) x with S = K^-1 D, against the recurrence written out with one
        // `apply(.., 1)` per degree: T_0 = x, T_1 = (S x - c x) / c, T_{j+1} = 2 (S T_j - c T_j) / c - T_{j-1}.
        let n = 300;
        let k = spd(n);
        let weights: Vec<f64> = (0..n).map(|i| 0.5 + (i % 5) as f64 * 0.25).collect();
        let f = InterleavedLlt::new(k.as_ref(), &weights).unwrap();
        let centre = 0.37;
        for &p in &[1usize, 8, 16] {
            for degree in 1..=4 {
                let x0 = Mat::<f64>::from_fn(n, p, |i, r| ((i * 7 + r * 5) % 17) as f64 - 8.0);
                let mut got = x0.clone();
                f.apply_chebyshev(got.as_mut(), degree, centre);
                let (mut prev, mut cur) = (x0.clone(), {
                    let mut s = x0.clone();
                    f.apply(s.as_mut(), 1);
                    Mat::from_fn(n, p, |i, r| s[(i, r)] / centre - x0[(i, r)])
                });
                for _ in 1..degree {
                    let mut s = cur.clone();
                    f.apply(s.as_mut(), 1);
                    let next = Mat::from_fn(n, p, |i, r| {
                        2.0 * (s[(i, r)] / centre - cur[(i, r)]) - prev[(i, r)]
                    });
                    prev = std::mem::replace(&mut cur, next);
                }
                let scale = max_entry(n, p, |i, r| cur[(i, r)].abs());
                let err = max_entry(n, p, |i, r| (got[(i, r)] - cur[(i, r)]).abs());
                assert!(
                    scale > 1.0,
                    "p = {p}, degree {degree}: the filter grew nothing"
                );
                assert!(
                    err <= 1e-12 * scale,
                    "p = {p}, degree {degree}: error {err} of {scale}"
                );
            }
        }
    }

    /// The 5-point Laplacian of an `m x m` grid, its opposite sides joined when `periodic` (a
    /// torus), plus `shift` times the identity: SPD, with the wide supernodes (separators) and
    /// relaxed blocks of a mesh operator.
    fn grid_laplacian(m: usize, shift: f64, periodic: bool) -> SparseColMat<usize, f64> {
        let mut t = Vec::new();
        let id = |x: usize, y: usize| x + m * y;
        for y in 0..m {
            for x in 0..m {
                let mut deg = 0.0;
                for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                    let (mut nx, mut ny) = (x as i64 + dx, y as i64 + dy);
                    if periodic {
                        (nx, ny) = (nx.rem_euclid(m as i64), ny.rem_euclid(m as i64));
                    }
                    if nx >= 0 && ny >= 0 && (nx as usize) < m && (ny as usize) < m {
                        t.push(Triplet::new(id(x, y), id(nx as usize, ny as usize), -1.0));
                        deg += 1.0;
                    }
                }
                t.push(Triplet::new(id(x, y), id(x, y), deg + shift));
            }
        }
        SparseColMat::try_new_from_triplets(m * m, m * m, &t).unwrap()
    }

    #[test]
    fn supernodal_factor_solves_a_grid_laplacian_exactly() {
        // A 40 x 40 grid (minimum degree ordering) and an 80 x 80 torus (6,400 rows, where
        // nested dissection leaves fewer entries and is chosen).
        for (m, periodic) in [(40, false), (80, true)] {
            solves_grid_exactly(m, periodic);
        }
    }

    fn solves_grid_exactly(m: usize, periodic: bool) {
        let n = m * m;
        let k = grid_laplacian(m, 0.05, periodic);
        let weights: Vec<f64> = (0..n).map(|i| 1.0 + (i % 3) as f64 * 0.5).collect();
        let f = InterleavedLlt::new(k.as_ref(), &weights).unwrap();
        // Fill-in: more entries than the matrix's lower triangle, fewer than dense.
        assert!(f.nnz() > 3 * n && f.nnz() < n * n / 4, "{}", f.nnz());
        for &p in &[8usize, 5] {
            let x0 = Mat::<f64>::from_fn(n, p, |i, r| ((i * 31 + r * 17) % 23) as f64 - 11.0);
            let mut x = x0.clone();
            f.apply(x.as_mut(), 1);
            // K x = D x0 for x = K^-1 D x0.
            let mut kx = Mat::<f64>::zeros(n, p);
            faer::sparse::linalg::matmul::sparse_dense_matmul(
                kx.as_mut(),
                faer::Accum::Replace,
                k.as_ref(),
                x.as_ref(),
                1.0,
                Par::Seq,
            );
            let err = max_entry(n, p, |i, r| (kx[(i, r)] - weights[i] * x0[(i, r)]).abs());
            assert!(err < 1e-9, "p = {p}: error {err}");
        }
    }

    #[test]
    fn paired_sweeps_agree_with_single_column_sweeps() {
        for (m, periodic) in [(40, false), (80, true)] {
            let n = m * m;
            let k = grid_laplacian(m, 0.05, periodic);
            let weights: Vec<f64> = (0..n).map(|i| 1.0 + (i % 3) as f64 * 0.5).collect();
            let f = InterleavedLlt::new(k.as_ref(), &weights).unwrap();
            // The grid's supernodes make many columns pairs (about half), so the paired sweeps
            // are exercised.
            assert!(3 * f.pairs() >= n / 2, "{} pairs of {n} columns", f.pairs());
            assert!(pairs_are_nested(&f.paired, &f.col_ptr, &f.row_idx));
            let mut single = InterleavedLlt::new(k.as_ref(), &weights).unwrap();
            single.paired.iter_mut().for_each(|p| *p = false);
            for &p in &[16usize, 8, 4] {
                for power in 1..=2 {
                    let x0 = Mat::<f64>::from_fn(n, p, |i, r| ((i * 7 + r * 11) % 19) as f64 - 9.0);
                    let (mut a, mut b) = (x0.clone(), x0.clone());
                    f.apply(a.as_mut(), power);
                    single.apply(b.as_mut(), power);
                    let scale = max_entry(n, p, |i, r| b[(i, r)].abs());
                    let err = max_entry(n, p, |i, r| (a[(i, r)] - b[(i, r)]).abs());
                    assert!(err <= 1e-13 * scale, "m = {m}, p = {p}: {err} of {scale}");
                }
            }
        }
    }

    #[test]
    fn pairs_that_do_not_nest_are_rejected() {
        // Columns 0 (rows 1, 2), 1 (row 2), 2 (none).
        let (col_ptr, row_idx) = ([0usize, 2, 3, 3], [1u32, 2, 2]);
        assert!(pairs_are_nested(&[true, false, false], &col_ptr, &row_idx));
        assert!(pairs_are_nested(&[false, true, false], &col_ptr, &row_idx));
        // Column 1 in two pairs; a pair past the last column; column 0 without row 1 first.
        assert!(!pairs_are_nested(&[true, true, false], &col_ptr, &row_idx));
        assert!(!pairs_are_nested(&[false, false, true], &col_ptr, &row_idx));
        assert!(!pairs_are_nested(
            &[true, false, false],
            &[0, 1, 2, 2],
            &[2, 2]
        ));
        // Column 0's rows below row 1 differ from column 1's.
        assert!(!pairs_are_nested(
            &[true, false, false],
            &[0, 1, 2, 2],
            &[1, 2]
        ));
    }

    #[test]
    fn an_indefinite_matrix_is_an_error_not_a_panic() {
        let t = [
            Triplet::new(0usize, 0usize, 1.0f64),
            Triplet::new(1, 1, -1.0),
            Triplet::new(0, 1, 0.5),
            Triplet::new(1, 0, 0.5),
        ];
        let k = SparseColMat::try_new_from_triplets(2, 2, &t).unwrap();
        assert!(InterleavedLlt::new(k.as_ref(), &[1.0, 1.0]).is_err());
    }
}
