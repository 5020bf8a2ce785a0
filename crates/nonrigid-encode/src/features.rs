//! Row-major f32 feature matrices: one local feature per row.

use crate::error::{EncodeError, Result};
use serde::{Deserialize, Serialize};

/// A row-major `rows x dim` matrix of f32 features (one feature vector per row).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// Row-major values, `rows() * dim` of them.
    pub data: Vec<f32>,
    /// Width of a row.
    pub dim: usize,
}

impl Features {
    /// Wrap row-major `data` of width `dim`; fails when the length is not a multiple of `dim`.
    pub fn new(data: Vec<f32>, dim: usize) -> Result<Self> {
        if dim == 0 {
            return Err(crate::error::invalid("dim", "must be positive"));
        }
        if !data.len().is_multiple_of(dim) {
            return Err(crate::error::invalid(
                "data",
                format!("length {} is not a multiple of dim {dim}", data.len()),
            ));
        }
        Ok(Self { data, dim })
    }

    /// A `rows x dim` matrix of zeros.
    pub fn zeros(rows: usize, dim: usize) -> Self {
        Self {
            data: vec![0.0; rows * dim],
            dim,
        }
    }

    /// Stack equal-length rows; fails on an empty list or a ragged row (naming it).
    pub fn from_rows<R: AsRef<[f32]>>(rows: &[R]) -> Result<Self> {
        let first = rows.first().ok_or(EncodeError::TooFewRows {
            what: "Features::from_rows",
            needed: 1,
            got: 0,
        })?;
        let dim = first.as_ref().len();
        if dim == 0 {
            return Err(crate::error::invalid("rows", "row 0 is empty"));
        }
        let mut data = Vec::with_capacity(rows.len() * dim);
        for r in rows {
            let r = r.as_ref();
            if r.len() != dim {
                return Err(EncodeError::DimMismatch {
                    what: "Features::from_rows row",
                    expected: dim,
                    found: r.len(),
                });
            }
            data.extend_from_slice(r);
        }
        Ok(Self { data, dim })
    }

    /// Stack f64 rows, rounding to f32.
    pub fn from_rows_f64<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self> {
        let conv: Vec<Vec<f32>> = rows
            .iter()
            .map(|r| r.as_ref().iter().map(|&v| v as f32).collect())
            .collect();
        Self::from_rows(&conv)
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.data.len().checked_div(self.dim).unwrap_or(0)
    }

    /// Row `i` (panics when out of range, like slice indexing).
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Mutable row `i`.
    pub fn row_mut(&mut self, i: usize) -> &mut [f32] {
        &mut self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Iterate over the rows.
    pub fn iter_rows(&self) -> std::slice::ChunksExact<'_, f32> {
        self.data.chunks_exact(self.dim.max(1))
    }

    /// The rows at `indices`, in that order.
    pub fn select(&self, indices: &[usize]) -> Features {
        let mut data = Vec::with_capacity(indices.len() * self.dim);
        for &i in indices {
            data.extend_from_slice(self.row(i));
        }
        Features {
            data,
            dim: self.dim,
        }
    }

    /// Fail with the first non-finite element's position.
    pub fn check_finite(&self, what: &'static str) -> Result<()> {
        match self.data.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(p) => Err(EncodeError::NonFinite {
                what,
                row: p / self.dim,
                col: p % self.dim,
            }),
        }
    }

    /// Fail unless the width is `dim`.
    pub fn check_dim(&self, what: &'static str, dim: usize) -> Result<()> {
        if self.dim != dim {
            return Err(EncodeError::DimMismatch {
                what,
                expected: dim,
                found: self.dim,
            });
        }
        Ok(())
    }

    /// Column means in f64.
    pub fn mean(&self) -> Vec<f64> {
        let mut m = vec![0.0f64; self.dim];
        for r in self.iter_rows() {
            for (a, &v) in m.iter_mut().zip(r) {
                *a += v as f64;
            }
        }
        let n = self.rows().max(1) as f64;
        m.iter_mut().for_each(|v| *v /= n);
        m
    }
}

/// Validate a model-fitting input: finite, at least `needed` rows.
pub(crate) fn check_fit_input(x: &Features, what: &'static str, needed: usize) -> Result<()> {
    if x.dim == 0 || x.rows() < needed {
        return Err(EncodeError::TooFewRows {
            what,
            needed,
            got: x.rows(),
        });
    }
    x.check_finite(what)
}
