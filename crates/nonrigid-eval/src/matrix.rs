//! N x N dissimilarity matrices (rows are queries) in the three formats retrieval tracks use:
//! SHREC text (N lines of N numbers), PSB binary (N*N little-endian `float32`, row major, as
//! psbTable reads) and NumPy `.npy` (`f32` or `f64`, C or Fortran order, via `npyz`).
//!
//! Every entry must be finite: a NaN or an infinity has no rank, so it is rejected with its row
//! and column rather than sorted somewhere arbitrary.

use crate::error::{write_atomic, EvalError, Result};
use std::path::Path;

/// A dense N x N dissimilarity matrix, row major: entry (i, j) is `data[i * n + j]`.
#[derive(Clone, Debug, PartialEq)]
pub struct DistMatrix {
    /// Number of rows (= columns).
    pub n: usize,
    /// Entries, row major.
    pub data: Vec<f64>,
}

/// File formats of a matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MatrixFormat {
    /// Decide from the contents: `.npy` magic, else text if the bytes are printable ASCII, else
    /// PSB binary.
    #[default]
    Auto,
    /// SHREC text: one row per line, entries separated by whitespace.
    Text,
    /// PSB binary: N*N little-endian `float32`, row major.
    PsbBinary,
    /// NumPy `.npy`, 2-D, `f32` or `f64`.
    Npy,
}

fn merr(path: &Path, reason: impl Into<String>) -> EvalError {
    EvalError::Matrix {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

impl DistMatrix {
    /// A matrix from row-major entries; errors if `data` is not `n * n` long or has a
    /// non-finite entry.
    pub fn new(n: usize, data: Vec<f64>) -> Result<DistMatrix> {
        let m = DistMatrix { n, data };
        m.validate(Path::new("<memory>"))?;
        Ok(m)
    }

    /// A matrix from a function of (row, column).
    pub fn from_fn(n: usize, f: impl Fn(usize, usize) -> f64) -> DistMatrix {
        let data = (0..n * n).map(|k| f(k / n, k % n)).collect();
        DistMatrix { n, data }
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.n + j]
    }

    /// Row i.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.n..(i + 1) * self.n]
    }

    /// Checks the shape and that every entry is finite; `path` names the source in errors.
    pub fn validate(&self, path: &Path) -> Result<()> {
        if self.data.len() != self.n * self.n {
            return Err(merr(
                path,
                format!(
                    "{} entries, expected {} x {} = {}",
                    self.data.len(),
                    self.n,
                    self.n,
                    self.n * self.n
                ),
            ));
        }
        if let Some(k) = self.data.iter().position(|v| !v.is_finite()) {
            return Err(merr(
                path,
                format!(
                    "entry at row {}, column {} (0-based) is {}; every entry must be finite",
                    k / self.n,
                    k % self.n,
                    self.data[k]
                ),
            ));
        }
        Ok(())
    }

    /// Errors unless the matrix is `n x n` (the `.cla`'s model count).
    pub fn expect_size(&self, n: usize, path: &Path) -> Result<()> {
        if self.n != n {
            return Err(merr(
                path,
                format!(
                    "matrix is {} x {}, but the classification has {} models",
                    self.n, self.n, n
                ),
            ));
        }
        Ok(())
    }

    /// The matrix with rows and columns reordered: entry (i, j) of the result is entry
    /// `(perm[i], perm[j])` of `self`.
    pub fn permuted(&self, perm: &[usize]) -> DistMatrix {
        DistMatrix::from_fn(perm.len(), |i, j| self.get(perm[i], perm[j]))
    }

    /// Reads a matrix, guessing the format from the contents.
    pub fn read(path: &Path) -> Result<DistMatrix> {
        DistMatrix::read_as(path, MatrixFormat::Auto)
    }

    /// Reads a matrix in the given format.
    pub fn read_as(path: &Path, format: MatrixFormat) -> Result<DistMatrix> {
        let bytes = std::fs::read(path).map_err(|e| EvalError::io(path, e))?;
        DistMatrix::from_bytes(&bytes, format, path)
    }

    /// Parses file contents; `path` names the source in errors.
    pub fn from_bytes(bytes: &[u8], format: MatrixFormat, path: &Path) -> Result<DistMatrix> {
        // Some editors start text with a UTF-8 byte-order mark; it is not part of the numbers.
        let bytes = match format {
            MatrixFormat::Auto | MatrixFormat::Text => {
                bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
            }
            _ => bytes,
        };
        let format = match format {
            MatrixFormat::Auto => {
                if bytes.starts_with(b"\x93NUMPY") {
                    MatrixFormat::Npy
                } else if bytes
                    .iter()
                    .all(|&b| b.is_ascii_graphic() || b.is_ascii_whitespace())
                {
                    MatrixFormat::Text
                } else {
                    MatrixFormat::PsbBinary
                }
            }
            f => f,
        };
        let m = match format {
            MatrixFormat::Text => parse_text(bytes, path)?,
            MatrixFormat::PsbBinary => parse_psb(bytes, path)?,
            MatrixFormat::Npy => parse_npy(bytes, path)?,
            MatrixFormat::Auto => unreachable!("resolved above"),
        };
        m.validate(path)?;
        Ok(m)
    }

    /// The SHREC text form: one row per line, entries separated by spaces, each written with
    /// the fewest digits that read back to the same `f64`.
    pub fn to_shrec_string(&self) -> String {
        let mut s = String::with_capacity(self.n * self.n * 8);
        for i in 0..self.n {
            for (j, v) in self.row(i).iter().enumerate() {
                if j > 0 {
                    s.push(' ');
                }
                s.push_str(&format!("{v}"));
            }
            s.push('\n');
        }
        s
    }

    /// Writes the SHREC text form atomically.
    pub fn write_shrec(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_shrec_string().as_bytes())
    }

    /// Writes the PSB binary form (entries rounded to `f32`) atomically.
    pub fn write_psb(&self, path: &Path) -> Result<()> {
        let bytes: Vec<u8> = self
            .data
            .iter()
            .flat_map(|&v| (v as f32).to_le_bytes())
            .collect();
        write_atomic(path, &bytes)
    }
}

fn parse_text(bytes: &[u8], path: &Path) -> Result<DistMatrix> {
    let text =
        std::str::from_utf8(bytes).map_err(|e| merr(path, format!("not UTF-8 text: {e}")))?;
    let mut rows: Vec<(usize, Vec<f64>)> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let toks: Vec<&str> = line.split_whitespace().collect();
        if toks.is_empty() {
            continue;
        }
        let mut row = Vec::with_capacity(toks.len());
        for (j, t) in toks.iter().enumerate() {
            let v: f64 = t.parse().map_err(|_| {
                merr(
                    path,
                    format!("line {}, column {}: '{t}' is not a number", ln + 1, j + 1),
                )
            })?;
            row.push(v);
        }
        rows.push((ln + 1, row));
    }
    let n = rows.len();
    let mut data = Vec::with_capacity(n * n);
    for (k, (ln, row)) in rows.iter().enumerate() {
        if row.len() != n {
            return Err(merr(
                path,
                format!(
                    "not square: {n} rows, but row {k} (line {ln}) has {} entries",
                    row.len()
                ),
            ));
        }
        data.extend_from_slice(row);
    }
    Ok(DistMatrix { n, data })
}

fn parse_psb(bytes: &[u8], path: &Path) -> Result<DistMatrix> {
    if !bytes.len().is_multiple_of(4) {
        return Err(merr(
            path,
            format!(
                "PSB binary matrix of {} bytes is not a whole number of float32 entries",
                bytes.len()
            ),
        ));
    }
    let count = bytes.len() / 4;
    let n = (count as f64).sqrt().round() as usize;
    if n * n != count {
        return Err(merr(
            path,
            format!("PSB binary matrix has {count} float32 entries, not a square number"),
        ));
    }
    let data = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
        .collect();
    Ok(DistMatrix { n, data })
}

fn parse_npy(bytes: &[u8], path: &Path) -> Result<DistMatrix> {
    let npy = npyz::NpyFile::new(bytes).map_err(|e| merr(path, format!("bad .npy: {e}")))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 || shape[0] != shape[1] {
        return Err(merr(
            path,
            format!("a .npy matrix must be 2-D and square, this one has shape {shape:?}"),
        ));
    }
    let n = shape[0] as usize;
    let order = npy.order();
    let dtype = match npy.dtype() {
        npyz::DType::Plain(ts) => ts.to_string(),
        other => format!("{other:?}"),
    };
    let mut data: Vec<f64> = match dtype.get(1..).unwrap_or("") {
        "f4" => npy
            .into_vec::<f32>()
            .map_err(|e| merr(path, format!("bad .npy data: {e}")))?
            .into_iter()
            .map(f64::from)
            .collect(),
        "f8" => npy
            .into_vec::<f64>()
            .map_err(|e| merr(path, format!("bad .npy data: {e}")))?,
        _ => {
            return Err(merr(
                path,
                format!(".npy dtype {dtype} is not supported (use float32 or float64)"),
            ))
        }
    };
    if data.len() != n * n {
        return Err(merr(
            path,
            format!(".npy has {} entries, expected {}", data.len(), n * n),
        ));
    }
    if order == npyz::Order::Fortran {
        // Column-major on disk: transpose into our row-major layout.
        let t = data.clone();
        for i in 0..n {
            for j in 0..n {
                data[i * n + j] = t[j * n + i];
            }
        }
    }
    Ok(DistMatrix { n, data })
}
