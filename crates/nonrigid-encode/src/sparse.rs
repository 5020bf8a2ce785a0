//! Sparse coding with an elastic-net penalty in SPAMS conventions (Mairal, Bach, Ponce & Sapiro
//! 2010, "Online learning for matrix factorization and sparse coding", JMLR 11, eq. 2 and Alg. 1-2),
//! as SPH-SparseCoding uses it (card 4, step 6):
//!
//! `min_a 1/2 ||y - D a||^2 + lambda1 ||a||_1 + lambda2/2 ||a||^2`, atoms (columns of D) in the
//! unit ball (`||d_j|| <= 1`, Mairal's constraint; the projection makes them unit-norm in practice).
//!
//! Codes: cyclic coordinate descent on the Gram matrix `G = D^T D` (Friedman, Hastie & Tibshirani
//! 2010, "covariance updates"), hand-written: no maintained Rust crate offers an elastic-net
//! solver over a fixed dictionary. Dictionary: Mairal's online algorithm with mini-batches, block
//! coordinate descent on the atoms (Alg. 2) and re-seeding of unused atoms from random samples.

use crate::error::{EncodeError, Result};
use crate::features::{check_fit_input, Features};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of the elastic-net coding problem and its solver.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SparseParams {
    /// L1 weight `lambda1`.
    pub lambda1: f64,
    /// L2 weight `lambda2` (SPAMS writes `lambda2/2 ||a||^2`).
    pub lambda2: f64,
    /// Constrain codes to be non-negative.
    pub positive: bool,
    /// Maximum coordinate-descent sweeps.
    pub max_sweeps: usize,
    /// Stop when no coordinate moves by more than this in a sweep.
    pub tol: f64,
}

impl Default for SparseParams {
    fn default() -> Self {
        Self {
            lambda1: 0.15,
            lambda2: 0.01,
            positive: false,
            max_sweeps: 1000,
            tol: 1e-10,
        }
    }
}

/// A dictionary of `atoms` (one atom per row, so `D^T` row-major).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dictionary {
    /// Atoms, `p x dim`.
    pub atoms: Features,
}

/// Parameters of [`Dictionary::learn`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DictParams {
    /// Number of atoms.
    pub atoms: usize,
    /// Mini-batches drawn.
    pub iterations: usize,
    /// Samples per mini-batch.
    pub batch_size: usize,
    /// Coding problem used during learning.
    pub coding: SparseParams,
    /// Seed of the sampling.
    pub seed: u64,
}

impl Default for DictParams {
    fn default() -> Self {
        Self {
            atoms: 256,
            iterations: 200,
            batch_size: 256,
            coding: SparseParams::default(),
            seed: 0,
        }
    }
}

fn soft_threshold(z: f64, l: f64, positive: bool) -> f64 {
    if z > l {
        z - l
    } else if z < -l && !positive {
        z + l
    } else {
        0.0
    }
}

impl Dictionary {
    /// Wrap atoms given as rows, rescaling each into the unit ball; fails on a zero atom.
    pub fn new(mut atoms: Features) -> Result<Self> {
        atoms.check_finite("dictionary atoms")?;
        for j in 0..atoms.rows() {
            let n = atoms
                .row(j)
                .iter()
                .map(|&v| (v as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            if n == 0.0 {
                return Err(crate::error::invalid("atoms", format!("atom {j} is zero")));
            }
            if n > 1.0 {
                atoms
                    .row_mut(j)
                    .iter_mut()
                    .for_each(|v| *v = (*v as f64 / n) as f32);
            }
        }
        Ok(Self { atoms })
    }

    /// Number of atoms.
    pub fn len(&self) -> usize {
        self.atoms.rows()
    }

    /// True when there are no atoms.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Gram matrix `D^T D`, row-major `p x p`, f64.
    pub fn gram(&self) -> Vec<f64> {
        let p = self.len();
        let mut g = vec![0.0; p * p];
        for i in 0..p {
            for j in i..p {
                let v: f64 = self
                    .atoms
                    .row(i)
                    .iter()
                    .zip(self.atoms.row(j))
                    .map(|(&a, &b)| a as f64 * b as f64)
                    .sum();
                g[i * p + j] = v;
                g[j * p + i] = v;
            }
        }
        g
    }

    /// `D^T y` in f64.
    fn correlations(&self, y: &[f32]) -> Vec<f64> {
        self.atoms
            .iter_rows()
            .map(|a| a.iter().zip(y).map(|(&u, &v)| u as f64 * v as f64).sum())
            .collect()
    }

    /// Elastic-net codes of every row of `x` (`n x p`), rows in parallel.
    pub fn encode(&self, x: &Features, p: &SparseParams) -> Result<Features> {
        x.check_dim("sparse-coding input", self.atoms.dim)?;
        x.check_finite("sparse-coding input")?;
        check_sparse_params(p)?;
        let g = self.gram();
        let k = self.len();
        let mut out = Features::zeros(x.rows(), k);
        out.data.par_chunks_mut(k).enumerate().for_each(|(i, o)| {
            let a = solve(&g, &self.correlations(x.row(i)), p, None);
            o.iter_mut().zip(a).for_each(|(o, v)| *o = v as f32);
        });
        Ok(out)
    }

    /// Learn a dictionary from the rows of `x` by Mairal et al.'s online algorithm.
    pub fn learn(x: &Features, p: &DictParams) -> Result<Self> {
        if p.atoms == 0 || p.batch_size == 0 {
            return Err(crate::error::invalid(
                "atoms, batch_size",
                "must be positive",
            ));
        }
        check_sparse_params(&p.coding)?;
        check_fit_input(x, "dictionary training data", p.atoms)?;
        let (n, m, k) = (x.rows(), x.dim, p.atoms);
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        // Initial atoms: distinct random non-zero samples, normalised.
        let mut init = Features::zeros(k, m);
        let order = rand::seq::index::sample(&mut rng, n, n.min(k.max(4 * k))).into_vec();
        let mut filled = 0;
        for &i in &order {
            if filled == k {
                break;
            }
            if set_unit(init.row_mut(filled), x.row(i)) {
                filled += 1;
            }
        }
        if filled < k {
            return Err(EncodeError::TooFewRows {
                what: "dictionary training data (non-zero rows)",
                needed: k,
                got: filled,
            });
        }
        let mut dict = Dictionary { atoms: init };
        let mut a_mat = vec![0.0f64; k * k];
        let mut b_mat = vec![0.0f64; k * m];
        let mut d64: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        for t in 0..p.iterations {
            let idx: Vec<usize> = (0..p.batch_size).map(|_| rng.random_range(0..n)).collect();
            let batch = x.select(&idx);
            let codes = dict.encode(&batch, &p.coding)?;
            // Mairal sec. 3.4.3: down-weight the past so early, poor codes are forgotten.
            let beta = if t == 0 {
                0.0
            } else {
                (1.0 - 1.0 / (t as f64 + 1.0)).powi(1)
            };
            a_mat.iter_mut().for_each(|v| *v *= beta);
            b_mat.iter_mut().for_each(|v| *v *= beta);
            let w = 1.0 / p.batch_size as f64;
            for (y, a) in batch.iter_rows().zip(codes.iter_rows()) {
                let nz: Vec<(usize, f64)> = a
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v != 0.0)
                    .map(|(j, &v)| (j, v as f64))
                    .collect();
                for &(i, ai) in &nz {
                    for &(j, aj) in &nz {
                        a_mat[i * k + j] += w * ai * aj;
                    }
                    for (b, &yv) in b_mat[i * m..(i + 1) * m].iter_mut().zip(y) {
                        *b += w * ai * yv as f64;
                    }
                }
            }
            // Alg. 2: one pass of block coordinate descent over the atoms.
            for j in 0..k {
                let ajj = a_mat[j * k + j];
                if ajj < 1e-12 {
                    // Unused atom: re-seed from a random sample.
                    let i = rng.random_range(0..n);
                    let mut tmp = vec![0.0f32; m];
                    if set_unit(&mut tmp, x.row(i)) {
                        d64[j * m..(j + 1) * m]
                            .iter_mut()
                            .zip(&tmp)
                            .for_each(|(d, &v)| *d = v as f64);
                    }
                    continue;
                }
                let mut u: Vec<f64> = (0..m)
                    .map(|r| {
                        let da: f64 = (0..k).map(|l| d64[l * m + r] * a_mat[l * k + j]).sum();
                        (b_mat[j * m + r] - da) / ajj + d64[j * m + r]
                    })
                    .collect();
                let nu = u.iter().map(|v| v * v).sum::<f64>().sqrt();
                if nu > 1.0 {
                    u.iter_mut().for_each(|v| *v /= nu);
                }
                d64[j * m..(j + 1) * m].copy_from_slice(&u);
            }
            for (o, &v) in dict.atoms.data.iter_mut().zip(&d64) {
                *o = v as f32;
            }
        }
        Ok(dict)
    }
}

fn set_unit(dst: &mut [f32], src: &[f32]) -> bool {
    let n = src.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt();
    if n == 0.0 {
        return false;
    }
    dst.iter_mut()
        .zip(src)
        .for_each(|(d, &s)| *d = (s as f64 / n) as f32);
    true
}

fn check_sparse_params(p: &SparseParams) -> Result<()> {
    if p.lambda1.is_nan() || p.lambda2.is_nan() || p.lambda1 < 0.0 || p.lambda2 < 0.0 {
        return Err(crate::error::invalid("lambda1, lambda2", "must be >= 0"));
    }
    if p.lambda2 == 0.0 && p.lambda1 == 0.0 {
        return Err(crate::error::invalid(
            "lambda1, lambda2",
            "need one positive (else ill-posed)",
        ));
    }
    Ok(())
}

/// Coordinate descent for `min 1/2 a^T G a - c^T a + lambda1 |a|_1 + lambda2/2 |a|^2`
/// (the coding problem with `G = D^T D`, `c = D^T y`), optionally warm-started.
pub fn solve(g: &[f64], c: &[f64], p: &SparseParams, warm: Option<&[f64]>) -> Vec<f64> {
    let k = c.len();
    let mut a = warm.map(|w| w.to_vec()).unwrap_or_else(|| vec![0.0; k]);
    // grad = c - G a, kept up to date ("covariance updates").
    let mut grad = c.to_vec();
    for j in 0..k {
        if a[j] != 0.0 {
            for (gr, &gv) in grad.iter_mut().zip(&g[j * k..(j + 1) * k]) {
                *gr -= gv * a[j];
            }
        }
    }
    for _ in 0..p.max_sweeps {
        let mut moved = 0.0f64;
        for j in 0..k {
            let gjj = g[j * k + j];
            let denom = gjj + p.lambda2;
            if denom <= 0.0 {
                continue;
            }
            let z = grad[j] + gjj * a[j];
            let new = soft_threshold(z, p.lambda1, p.positive) / denom;
            let delta = new - a[j];
            if delta != 0.0 {
                for (gr, &gv) in grad.iter_mut().zip(&g[j * k..(j + 1) * k]) {
                    *gr -= gv * delta;
                }
                a[j] = new;
                moved = moved.max(delta.abs());
            }
        }
        if moved <= p.tol {
            break;
        }
    }
    a
}

/// Mean of the code rows (the sum-pooling of card 4, divided by the count).
pub fn pool_mean(codes: &Features) -> Vec<f32> {
    let mut acc = vec![0.0f64; codes.dim];
    for r in codes.iter_rows() {
        acc.iter_mut().zip(r).for_each(|(a, &v)| *a += v as f64);
    }
    let n = codes.rows().max(1) as f64;
    acc.into_iter().map(|v| (v / n) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random(n: usize, d: usize, seed: u64) -> Features {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Features::new(
            (0..n * d)
                .map(|_| rng.random::<f32>() * 2.0 - 1.0)
                .collect(),
            d,
        )
        .unwrap()
    }

    /// Elastic-net KKT: r_j = d_j^T (y - D a) - lambda2 a_j equals lambda1 sign(a_j) on the
    /// support and lies in [-lambda1, lambda1] off it.
    fn check_kkt(dict: &Dictionary, y: &[f32], a: &[f32], p: &SparseParams, tol: f64) {
        let mut res: Vec<f64> = y.iter().map(|&v| v as f64).collect();
        for (j, &aj) in a.iter().enumerate() {
            for (r, &dv) in res.iter_mut().zip(dict.atoms.row(j)) {
                *r -= aj as f64 * dv as f64;
            }
        }
        for (j, &aj) in a.iter().enumerate() {
            let r: f64 = dict
                .atoms
                .row(j)
                .iter()
                .zip(&res)
                .map(|(&d, &e)| d as f64 * e)
                .sum::<f64>()
                - p.lambda2 * aj as f64;
            if aj > 0.0 {
                assert!((r - p.lambda1).abs() < tol, "atom {j}: {r}");
            } else if aj < 0.0 {
                assert!((r + p.lambda1).abs() < tol, "atom {j}: {r}");
            } else if p.positive {
                assert!(r <= p.lambda1 + tol, "atom {j}: {r}");
            } else {
                assert!(r.abs() <= p.lambda1 + tol, "atom {j}: {r}");
            }
        }
    }

    #[test]
    fn codes_satisfy_kkt() {
        let dict = Dictionary::new(random(30, 10, 1)).unwrap();
        // Normalise so that atoms are exactly unit (SPAMS convention).
        let mut atoms = dict.atoms.clone();
        for j in 0..atoms.rows() {
            let r = atoms.row(j).to_vec();
            set_unit(atoms.row_mut(j), &r);
        }
        let dict = Dictionary { atoms };
        let x = random(20, 10, 2);
        for positive in [false, true] {
            let p = SparseParams {
                positive,
                ..Default::default()
            };
            let codes = dict.encode(&x, &p).unwrap();
            let mut nnz = 0;
            for i in 0..x.rows() {
                check_kkt(&dict, x.row(i), codes.row(i), &p, 1e-5);
                nnz += codes.row(i).iter().filter(|v| **v != 0.0).count();
                if positive {
                    assert!(codes.row(i).iter().all(|v| *v >= 0.0));
                }
            }
            // Sparse but not trivially zero.
            assert!(nnz > 0 && nnz < 20 * 30 / 2, "{nnz}");
        }
    }

    #[test]
    fn orthonormal_dictionary_gives_soft_threshold() {
        let atoms = Features::from_rows(&[vec![1.0f32, 0.0], vec![0.0, 1.0]]).unwrap();
        let dict = Dictionary::new(atoms).unwrap();
        let x = Features::from_rows(&[vec![0.5f32, -0.1]]).unwrap();
        let p = SparseParams {
            lambda1: 0.2,
            lambda2: 0.5,
            ..Default::default()
        };
        let a = dict.encode(&x, &p).unwrap();
        // (0.5 - 0.2) / 1.5 = 0.2 and |-0.1| < 0.2 -> 0.
        assert!((a.row(0)[0] - 0.2).abs() < 1e-7 && a.row(0)[1] == 0.0);
    }

    #[test]
    fn learning_reduces_objective_and_keeps_atoms_in_ball() {
        let x = random(400, 8, 3);
        let p = DictParams {
            atoms: 12,
            iterations: 30,
            batch_size: 64,
            coding: SparseParams::default(),
            seed: 5,
        };
        let obj = |d: &Dictionary| -> f64 {
            let c = d.encode(&x, &p.coding).unwrap();
            let mut s = 0.0;
            for i in 0..x.rows() {
                let a = c.row(i);
                for t in 0..8 {
                    let rec: f64 = (0..12)
                        .map(|j| a[j] as f64 * d.atoms.row(j)[t] as f64)
                        .sum();
                    s += 0.5 * (x.row(i)[t] as f64 - rec).powi(2);
                }
                s += a
                    .iter()
                    .map(|v| {
                        p.coding.lambda1 * (*v as f64).abs()
                            + 0.5 * p.coding.lambda2 * (*v as f64).powi(2)
                    })
                    .sum::<f64>();
            }
            s
        };
        let d0 = Dictionary::learn(&x, &DictParams { iterations: 0, ..p }).unwrap();
        let d1 = Dictionary::learn(&x, &p).unwrap();
        assert!(obj(&d1) < obj(&d0));
        for a in d1.atoms.iter_rows() {
            let n: f64 = a.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt();
            assert!(n <= 1.0 + 1e-6);
        }
        let d2 = Dictionary::learn(&x, &p).unwrap();
        assert_eq!(d1, d2);
    }
}
