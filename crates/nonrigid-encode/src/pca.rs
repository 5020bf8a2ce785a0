//! Principal component analysis (Pearson 1901; Hotelling 1933) and kernel PCA (Schoelkopf, Smola &
//! Mueller 1998, "Nonlinear component analysis as a kernel eigenvalue problem", eqs. 11-14 and the
//! centring of appendix A). SV-LSF uses PCA 625 -> 64 (card 1, step 4) and linear-kernel KPCA-50 on
//! its super vectors (card 1, step 9).
//!
//! * PCA: mean-centred covariance `C = Xc^T Xc / (n - 1)` accumulated in f64 by blocked faer
//!   products, then faer's self-adjoint eigendecomposition; optional whitening divides each score
//!   by `sqrt(lambda)`.
//! * Kernel PCA: Gram matrix (linear `x.y`, or RBF `exp(-gamma ||x - y||^2)`), centred as `HKH`,
//!   top eigenpairs `(lambda_m, a_m)` scaled so that `lambda_m ||a_m||^2 = 1`; a new point
//!   projects as `y_m = sum_i a_mi k~(x_i, x)` with its kernel vector centred consistently. With
//!   the linear kernel the scores equal PCA scores up to sign.
//!
//! Signs are fixed so that each component's largest-magnitude coefficient is positive, which makes
//! results reproducible across runs and platforms.

use crate::error::{EncodeError, Result};
use crate::features::{check_fit_input, Features};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par, Side};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Columns per block of the f64 Gram/covariance accumulation.
const COLS: usize = 2048;

/// A fitted PCA projection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pca {
    /// Training mean.
    pub mean: Vec<f64>,
    /// Principal axes, row-major `q x dim`, by decreasing variance.
    pub components: Vec<f64>,
    /// Variance along each axis (covariance eigenvalues).
    pub variances: Vec<f64>,
    /// Divide scores by the axis standard deviation.
    pub whiten: bool,
    /// Input dimension.
    pub dim: usize,
}

/// The eigenvalues (ascending) and eigenvectors of the symmetric `m`, checked.
///
/// faer's dense solver has been seen, rarely and only under heavy concurrent load on this
/// project's 2-core machines, to return non-finite values or a wrong but finite
/// decomposition (residuals of `1e-2` where exact solves give `1e-13`, never when re-run). A
/// result is therefore accepted only when it is finite and `|m u - lambda u| <= 1e-8 |m|_F`
/// for every pair (one extra matrix product); otherwise it is solved again, up to four
/// times, then once more on one thread.
pub fn sym_eigen(m: &Mat<f64>, what: &'static str) -> Result<(Vec<f64>, Mat<f64>)> {
    let solve = || -> Result<(Vec<f64>, Mat<f64>)> {
        let e = m
            .self_adjoint_eigen(Side::Lower)
            .map_err(|err| EncodeError::Eigen {
                what,
                reason: format!("{err:?}"),
            })?;
        let s = e.S().column_vector();
        let vals: Vec<f64> = (0..m.nrows()).map(|i| s[i]).collect();
        Ok((vals, e.U().to_owned()))
    };
    let scale = m.norm_l2();
    let finite = |(vals, vecs): &(Vec<f64>, Mat<f64>)| {
        let all_finite = vals.iter().all(|v| v.is_finite())
            && (0..vecs.ncols()).all(|j| (0..vecs.nrows()).all(|i| vecs[(i, j)].is_finite()));
        if !all_finite {
            return false;
        }
        let mut mu = Mat::<f64>::zeros(m.nrows(), vecs.ncols());
        matmul(&mut mu, Accum::Replace, m, vecs, 1.0, Par::Seq);
        (0..vecs.ncols()).all(|j| {
            let r2: f64 = (0..vecs.nrows())
                .map(|i| (mu[(i, j)] - vals[j] * vecs[(i, j)]).powi(2))
                .sum();
            r2.sqrt() <= 1e-8 * scale.max(f64::MIN_POSITIVE)
        })
    };
    let mut first = solve();
    for _ in 1..4 {
        match &first {
            Ok(r) if finite(r) => break,
            Err(_) => break,
            _ => first = solve(),
        }
    }
    match first {
        Ok(r) if finite(&r) => Ok(r),
        first => {
            let again = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .map(|pool| pool.install(solve));
            match again {
                Ok(Ok(r)) if finite(&r) => Ok(r),
                _ => match first {
                    Err(e) => Err(e),
                    Ok(_) => Err(EncodeError::Eigen {
                        what,
                        reason: "the decomposition failed its residual check five times".into(),
                    }),
                },
            }
        }
    }
}

/// Flip `v` so that its largest-magnitude entry is positive.
fn fix_sign(v: &mut [f64]) {
    let mut best = 0.0f64;
    for &x in v.iter() {
        if x.abs() > best.abs() {
            best = x;
        }
    }
    if best < 0.0 {
        v.iter_mut().for_each(|x| *x = -*x);
    }
}

impl Pca {
    /// Fit `q` components on the rows of `x`.
    pub fn fit(x: &Features, q: usize, whiten: bool) -> Result<Pca> {
        check_fit_input(x, "PCA training data", 2)?;
        let d = x.dim;
        if q == 0 || q > d {
            return Err(crate::error::invalid(
                "components",
                format!("need 1..={d}, got {q}"),
            ));
        }
        let n = x.rows();
        let mean = x.mean();
        // Xc^T Xc by row blocks: each parallel task owns a fixed range, reduced in order.
        const ROWS: usize = 4096;
        let parts: Vec<Mat<f64>> = (0..n.div_ceil(ROWS))
            .into_par_iter()
            .map(|b| {
                let lo = b * ROWS;
                let hi = (lo + ROWS).min(n);
                let xc = Mat::<f64>::from_fn(hi - lo, d, |i, j| x.row(lo + i)[j] as f64 - mean[j]);
                let mut c = Mat::<f64>::zeros(d, d);
                matmul(&mut c, Accum::Replace, xc.transpose(), &xc, 1.0, Par::Seq);
                c
            })
            .collect();
        let mut cov = Mat::<f64>::zeros(d, d);
        for p in parts {
            cov += p;
        }
        let cov = cov * faer::Scale(1.0 / (n as f64 - 1.0));
        let (vals, vecs) = sym_eigen(&cov, "PCA covariance")?;
        let mut components = Vec::with_capacity(q * d);
        let mut variances = Vec::with_capacity(q);
        for m in 0..q {
            let col = d - 1 - m;
            let mut v: Vec<f64> = (0..d).map(|i| vecs[(i, col)]).collect();
            fix_sign(&mut v);
            components.extend(v);
            variances.push(vals[col].max(0.0));
        }
        Ok(Pca {
            mean,
            components,
            variances,
            whiten,
            dim: d,
        })
    }

    /// Number of components.
    pub fn n_components(&self) -> usize {
        self.variances.len()
    }

    /// Scores of one row.
    pub fn transform_row(&self, x: &[f32]) -> Vec<f32> {
        let d = self.dim;
        (0..self.n_components())
            .map(|m| {
                let axis = &self.components[m * d..(m + 1) * d];
                let mut s: f64 = axis
                    .iter()
                    .zip(x)
                    .zip(&self.mean)
                    .map(|((a, &v), mu)| a * (v as f64 - mu))
                    .sum();
                if self.whiten {
                    let sd = self.variances[m].sqrt();
                    s = if sd > 0.0 { s / sd } else { 0.0 };
                }
                s as f32
            })
            .collect()
    }

    /// Scores of every row of `x` (`n x q`).
    pub fn transform(&self, x: &Features) -> Result<Features> {
        x.check_dim("PCA input", self.dim)?;
        x.check_finite("PCA input")?;
        let q = self.n_components();
        let mut out = Features::zeros(x.rows(), q);
        out.data
            .par_chunks_mut(q)
            .enumerate()
            .for_each(|(i, o)| o.copy_from_slice(&self.transform_row(x.row(i))));
        Ok(out)
    }
}

/// A kernel for [`KernelPca`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Kernel {
    /// `k(x, y) = x.y`.
    Linear,
    /// `k(x, y) = exp(-gamma ||x - y||^2)`.
    Rbf {
        /// Inverse squared bandwidth.
        gamma: f64,
    },
}

/// Cross Gram `a b^T` (row-major `na x nb`) in f64, by column blocks converted from f32.
fn dot_gram(a: &Features, b: &Features) -> Vec<f64> {
    let (na, nb, d) = (a.rows(), b.rows(), a.dim);
    let mut g = Mat::<f64>::zeros(na, nb);
    let par = Par::rayon(rayon::current_num_threads());
    for c0 in (0..d).step_by(COLS) {
        let c1 = (c0 + COLS).min(d);
        let ab = Mat::<f64>::from_fn(na, c1 - c0, |i, j| a.row(i)[c0 + j] as f64);
        let bb = Mat::<f64>::from_fn(nb, c1 - c0, |i, j| b.row(i)[c0 + j] as f64);
        matmul(&mut g, Accum::Add, &ab, bb.transpose(), 1.0, par);
    }
    let mut out = vec![0.0; na * nb];
    for i in 0..na {
        for j in 0..nb {
            out[i * nb + j] = g[(i, j)];
        }
    }
    out
}

fn sq_norms(a: &Features) -> Vec<f64> {
    a.iter_rows()
        .map(|r| r.iter().map(|&v| (v as f64).powi(2)).sum())
        .collect()
}

impl Kernel {
    /// Kernel matrix between the rows of `a` and `b`, row-major.
    pub fn matrix(&self, a: &Features, b: &Features) -> Vec<f64> {
        let mut g = dot_gram(a, b);
        if let Kernel::Rbf { gamma } = *self {
            let (na, nb) = (sq_norms(a), sq_norms(b));
            for (i, ni) in na.iter().enumerate() {
                for (j, nj) in nb.iter().enumerate() {
                    let d2 = (ni + nj - 2.0 * g[i * nb.len() + j]).max(0.0);
                    g[i * nb.len() + j] = (-gamma * d2).exp();
                }
            }
        }
        g
    }
}

/// A fitted kernel PCA with what out-of-sample projection needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KernelPca {
    /// The kernel.
    pub kernel: Kernel,
    /// Training rows.
    pub train: Features,
    /// Expansion coefficients, row-major `q x n`, scaled so that `lambda_m ||a_m||^2 = 1`.
    pub alphas: Vec<f64>,
    /// Eigenvalues of the centred Gram matrix, decreasing.
    pub eigenvalues: Vec<f64>,
    /// Column means of the uncentred training Gram matrix.
    pub gram_col_means: Vec<f64>,
    /// Grand mean of the uncentred training Gram matrix.
    pub gram_mean: f64,
}

impl KernelPca {
    /// Fit `q` components on the rows of `x`. Components with a non-positive eigenvalue (below
    /// `1e-12` of the largest) get zero coefficients and project to 0.
    pub fn fit(x: &Features, q: usize, kernel: Kernel) -> Result<KernelPca> {
        check_fit_input(x, "kernel PCA training data", 2)?;
        let n = x.rows();
        if q == 0 || q > n {
            return Err(crate::error::invalid(
                "components",
                format!("need 1..={n}, got {q}"),
            ));
        }
        if let Kernel::Rbf { gamma } = kernel {
            if gamma.is_nan() || gamma <= 0.0 {
                return Err(crate::error::invalid("gamma", "must be > 0"));
            }
        }
        let k = kernel.matrix(x, x);
        let col: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| k[i * n + j]).sum::<f64>() / n as f64)
            .collect();
        let all = col.iter().sum::<f64>() / n as f64;
        let kc = Mat::<f64>::from_fn(n, n, |i, j| k[i * n + j] - col[i] - col[j] + all);
        let (vals, vecs) = sym_eigen(&kc, "centred Gram matrix")?;
        let top = vals[n - 1].max(0.0);
        let mut alphas = Vec::with_capacity(q * n);
        let mut eigenvalues = Vec::with_capacity(q);
        for m in 0..q {
            let c = n - 1 - m;
            let lam = vals[c];
            let mut v: Vec<f64> = (0..n).map(|i| vecs[(i, c)]).collect();
            fix_sign(&mut v);
            // Unit eigenvector u: a = u / sqrt(lambda) gives lambda ||a||^2 = 1.
            let s = if lam > 1e-12 * top && lam > 0.0 {
                1.0 / lam.sqrt()
            } else {
                0.0
            };
            alphas.extend(v.iter().map(|x| x * s));
            eigenvalues.push(lam);
        }
        Ok(KernelPca {
            kernel,
            train: x.clone(),
            alphas,
            eigenvalues,
            gram_col_means: col,
            gram_mean: all,
        })
    }

    /// Number of components.
    pub fn n_components(&self) -> usize {
        self.eigenvalues.len()
    }

    /// Project the rows of `x` (`rows x q`).
    pub fn transform(&self, x: &Features) -> Result<Features> {
        x.check_dim("kernel PCA input", self.train.dim)?;
        x.check_finite("kernel PCA input")?;
        let n = self.train.rows();
        let q = self.n_components();
        let kx = self.kernel.matrix(x, &self.train);
        let mut out = Features::zeros(x.rows(), q);
        for r in 0..x.rows() {
            let kr = &kx[r * n..(r + 1) * n];
            let mean_r = kr.iter().sum::<f64>() / n as f64;
            let kt: Vec<f64> = kr
                .iter()
                .zip(&self.gram_col_means)
                .map(|(k, c)| k - mean_r - c + self.gram_mean)
                .collect();
            for m in 0..q {
                let a = &self.alphas[m * n..(m + 1) * n];
                out.row_mut(r)[m] = a.iter().zip(&kt).map(|(a, k)| a * k).sum::<f64>() as f32;
            }
        }
        Ok(out)
    }
}

/// A linear-kernel [`KernelPca`] folded into an explicit affine map `y = W x + b`, for
/// out-of-sample projection without the training rows.
///
/// With `k(x, y) = x.y` the projection of [`KernelPca::transform`] is
/// `y_m = sum_i a_mi (x.x_i - x.xbar - c_i + g)` (`c_i` the Gram column means, `g` their mean,
/// `xbar` the training mean), which is `w_m.x + b_m` with `w_m = sum_i a_mi (x_i - xbar)` and
/// `b_m = g sum_i a_mi - sum_i a_mi c_i`: the same values in exact arithmetic, in `q x d` numbers
/// instead of the `n x d` training rows (13 MB instead of 312 MB for SV-LSF's 50 x 65,000 on
/// 1,200 shapes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearProjection {
    /// Input dimension `d`.
    pub dim: usize,
    /// `W`, row-major `q x d`.
    pub weights: Vec<f64>,
    /// `b`, `q` values.
    pub offset: Vec<f64>,
}

impl LinearProjection {
    /// Number of output components `q`.
    pub fn n_components(&self) -> usize {
        self.offset.len()
    }

    /// `W x + b` for one row, as f32.
    pub fn transform_row(&self, x: &[f32]) -> Result<Vec<f32>> {
        if x.len() != self.dim {
            return Err(crate::error::invalid(
                "projection input",
                format!("{} values, the projection takes {}", x.len(), self.dim),
            ));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(crate::error::invalid(
                "projection input",
                format!("value {i} is not finite"),
            ));
        }
        Ok(self
            .weights
            .chunks_exact(self.dim.max(1))
            .zip(&self.offset)
            .map(|(w, b)| {
                let s: f64 = w.iter().zip(x).map(|(w, &v)| w * v as f64).sum();
                (s + b) as f32
            })
            .collect())
    }
}

impl KernelPca {
    /// The explicit affine map of a linear-kernel PCA ([`LinearProjection`]); an error for
    /// other kernels, which have no finite-dimensional map.
    pub fn linear_projection(&self) -> Result<LinearProjection> {
        if self.kernel != Kernel::Linear {
            return Err(crate::error::invalid(
                "kernel",
                "only a linear-kernel PCA folds into a linear projection",
            ));
        }
        let (n, d, q) = (self.train.rows(), self.train.dim, self.n_components());
        let mean = self.train.mean();
        let mut weights = vec![0.0; q * d];
        let mut offset = vec![0.0; q];
        weights
            .par_chunks_mut(d.max(1))
            .zip(offset.par_iter_mut())
            .enumerate()
            .for_each(|(m, (w, b))| {
                let a = &self.alphas[m * n..(m + 1) * n];
                for (ai, row) in a.iter().zip(self.train.iter_rows()) {
                    for ((wj, &xj), mj) in w.iter_mut().zip(row).zip(&mean) {
                        *wj += ai * (xj as f64 - mj);
                    }
                }
                let s: f64 = a.iter().sum();
                let ac: f64 = a.iter().zip(&self.gram_col_means).map(|(a, c)| a * c).sum();
                *b = self.gram_mean * s - ac;
            });
        Ok(LinearProjection {
            dim: d,
            weights,
            offset,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Anisotropic data: column j scaled by (j + 1).
    fn data(n: usize, d: usize, seed: u64) -> Features {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut v = Vec::with_capacity(n * d);
        for _ in 0..n {
            for j in 0..d {
                v.push((rng.random::<f32>() - 0.5) * (j + 1) as f32 + 3.0);
            }
        }
        Features::new(v, d).unwrap()
    }

    #[test]
    fn pca_of_axis_aligned_data() {
        let x = data(2000, 3, 1);
        let p = Pca::fit(&x, 3, false).unwrap();
        // Largest variance along axis 2 (scale 3): uniform variance 9/12.
        assert!(p.components[2].abs() > 0.99);
        assert!((p.variances[0] - 9.0 / 12.0).abs() < 0.06);
        let w = Pca::fit(&x, 2, true).unwrap().transform(&x).unwrap();
        for m in 0..2 {
            let var: f64 = w.iter_rows().map(|r| (r[m] as f64).powi(2)).sum::<f64>() / 1999.0;
            assert!((var - 1.0).abs() < 1e-4, "{var}");
        }
    }

    #[test]
    fn linear_kernel_pca_equals_pca_scores() {
        let x = data(60, 5, 2);
        let p = Pca::fit(&x, 3, false).unwrap();
        let kp = KernelPca::fit(&x, 3, Kernel::Linear).unwrap();
        let a = p.transform(&x).unwrap();
        let b = kp.transform(&x).unwrap();
        // Also out of sample.
        let y = data(7, 5, 3);
        let (c, e) = (p.transform(&y).unwrap(), kp.transform(&y).unwrap());
        for m in 0..3 {
            let sign = if a.row(0)[m] * b.row(0)[m] >= 0.0 {
                1.0
            } else {
                -1.0
            };
            for (u, v) in [(&a, &b), (&c, &e)] {
                for i in 0..u.rows() {
                    assert!((u.row(i)[m] - sign * v.row(i)[m]).abs() < 1e-3, "{m} {i}");
                }
            }
        }
        // Eigenvalues of the centred Gram are (n - 1) times the covariance eigenvalues.
        for m in 0..3 {
            assert!((kp.eigenvalues[m] - 59.0 * p.variances[m]).abs() < 1e-6 * kp.eigenvalues[m]);
        }
    }

    #[test]
    fn folded_linear_projection_equals_kernel_projection() {
        let x = data(50, 7, 5);
        let kp = KernelPca::fit(&x, 4, Kernel::Linear).unwrap();
        let lp = kp.linear_projection().unwrap();
        assert_eq!((lp.dim, lp.n_components()), (7, 4));
        let y = data(9, 7, 6);
        for set in [&x, &y] {
            let want = kp.transform(set).unwrap();
            for i in 0..set.rows() {
                let got = lp.transform_row(set.row(i)).unwrap();
                for (a, b) in got.iter().zip(want.row(i)) {
                    assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{a} vs {b}");
                }
            }
        }
        assert!(lp.transform_row(&[1.0; 3]).is_err());
        assert!(lp.transform_row(&[f32::NAN; 7]).is_err());
        let rbf = KernelPca::fit(&x, 2, Kernel::Rbf { gamma: 0.1 }).unwrap();
        assert!(rbf.linear_projection().is_err());
    }

    #[test]
    fn rbf_kernel_pca_training_scores() {
        let x = data(40, 3, 4);
        let kp = KernelPca::fit(&x, 4, Kernel::Rbf { gamma: 0.3 }).unwrap();
        let s = kp.transform(&x).unwrap();
        // Training scores of component m have squared norm lambda_m (= lambda^2 ||a||^2) and
        // zero mean (the Gram matrix is centred).
        for m in 0..4 {
            let ss: f64 = s.iter_rows().map(|r| (r[m] as f64).powi(2)).sum();
            assert!((ss - kp.eigenvalues[m]).abs() < 1e-4 * kp.eigenvalues[m]);
            let mean: f64 = s.iter_rows().map(|r| r[m] as f64).sum::<f64>() / 40.0;
            assert!(mean.abs() < 1e-5);
        }
        assert!(KernelPca::fit(&x, 2, Kernel::Rbf { gamma: 0.0 }).is_err());
    }
}
