//! Descriptors of one run for every shape, held flat, and their `.npy` files.
//!
//! Rows of equal length are one `N x d` float32 array, which `numpy.load` returns as a matrix;
//! rows of varying length (a run whose descriptor is a set of features) are one flat float32
//! array plus an int64 array of `N + 1` row starts, as CSR stores rows.

use crate::IndexError;
use npyz::WriterBuilder;
use std::path::Path;

/// Every shape's descriptor for one run, rows in shape-id order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Descriptors {
    /// All values, row after row.
    pub data: Vec<f32>,
    /// `offsets[i]..offsets[i + 1]` is row `i`; `len() + 1` entries.
    pub offsets: Vec<usize>,
}

impl Descriptors {
    /// From one vector per shape.
    pub fn from_rows(rows: &[Vec<f32>]) -> Self {
        let mut d = Descriptors {
            data: Vec::with_capacity(rows.iter().map(Vec::len).sum()),
            offsets: Vec::with_capacity(rows.len() + 1),
        };
        d.offsets.push(0);
        for r in rows {
            d.push(r);
        }
        d
    }

    /// Appends one row.
    pub fn push(&mut self, row: &[f32]) {
        if self.offsets.is_empty() {
            self.offsets.push(0);
        }
        self.data.extend_from_slice(row);
        self.offsets.push(self.data.len());
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when there is no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The common row length, when every row has the same one (and there is a row).
    pub fn dim(&self) -> Option<usize> {
        let first = self.offsets.get(1)?;
        self.offsets
            .windows(2)
            .all(|w| w[1] - w[0] == *first)
            .then_some(*first)
    }

    /// Writes the rows (an `N x d` array, or a flat array and `offsets_path`).
    pub fn write(&self, path: &Path, offsets_path: &Path) -> Result<(), IndexError> {
        match self.dim() {
            Some(d) => write_npy(path, &[self.len() as u64, d as u64], &self.data)?,
            None => {
                write_npy(path, &[self.data.len() as u64], &self.data)?;
                let off: Vec<i64> = self.offsets.iter().map(|&o| o as i64).collect();
                write_npy(offsets_path, &[off.len() as u64], &off)?;
            }
        }
        Ok(())
    }

    /// Reads rows written by [`Descriptors::write`] (`offsets_path` for varying lengths).
    pub fn read(path: &Path, offsets_path: Option<&Path>) -> Result<Self, IndexError> {
        let (shape, data) = read_npy::<f32>(path)?;
        let offsets = match offsets_path {
            Some(op) => {
                let (_, off) = read_npy::<i64>(op)?;
                let off: Vec<usize> = off.into_iter().map(|o| o.max(0) as usize).collect();
                let ok = off.first() == Some(&0)
                    && off.last() == Some(&data.len())
                    && off.windows(2).all(|w| w[0] <= w[1]);
                if !ok {
                    return Err(IndexError::Format(format!(
                        "{}: row starts do not fit {} values",
                        op.display(),
                        data.len()
                    )));
                }
                off
            }
            None => {
                let (n, d) = match shape.as_slice() {
                    [n, d] => (*n as usize, *d as usize),
                    other => {
                        return Err(IndexError::Format(format!(
                            "{}: expected a 2-D array, found shape {other:?}",
                            path.display()
                        )))
                    }
                };
                (0..=n).map(|i| i * d).collect()
            }
        };
        Ok(Descriptors { data, offsets })
    }
}

/// Writes a C-order `.npy` atomically.
pub fn write_npy<T: npyz::Serialize + npyz::AutoSerialize + Copy>(
    path: &Path,
    shape: &[u64],
    data: &[T],
) -> Result<(), IndexError> {
    let mut bytes = Vec::with_capacity(128 + std::mem::size_of_val(data));
    let io = |e: std::io::Error| IndexError::io(path, e);
    {
        let mut w = npyz::WriteOptions::<T>::new()
            .default_dtype()
            .shape(shape)
            .writer(&mut bytes)
            .begin_nd()
            .map_err(io)?;
        w.extend(data.iter().copied()).map_err(io)?;
        w.finish().map_err(io)?;
    }
    nonrigid_mesh::cache::write_atomic(path, &bytes).map_err(io)
}

/// Reads a `.npy` of element type `T`: its shape and values (C order).
pub fn read_npy<T: npyz::Deserialize>(path: &Path) -> Result<(Vec<u64>, Vec<T>), IndexError> {
    let bytes = std::fs::read(path).map_err(|e| IndexError::io(path, e))?;
    let bad = |e: std::io::Error| IndexError::Format(format!("{}: {e}", path.display()));
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(bad)?;
    if npy.order() != npyz::Order::C {
        return Err(IndexError::Format(format!(
            "{}: Fortran order is not supported",
            path.display()
        )));
    }
    let shape = npy.shape().to_vec();
    let data = npy.into_vec::<T>().map_err(bad)?;
    Ok((shape, data))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_and_varying_rows_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let (p, o) = (dir.path().join("a.npy"), dir.path().join("a.offsets.npy"));
        let fixed = Descriptors::from_rows(&[vec![1.0, 2.0], vec![3.0, 4.5]]);
        assert_eq!(fixed.dim(), Some(2));
        fixed.write(&p, &o).unwrap();
        assert!(!o.exists());
        assert_eq!(Descriptors::read(&p, None).unwrap(), fixed);
        let (shape, _) = read_npy::<f32>(&p).unwrap();
        assert_eq!(shape, vec![2, 2]);

        let ragged = Descriptors::from_rows(&[vec![1.0], vec![], vec![2.0, 3.0, 4.0]]);
        assert_eq!(ragged.dim(), None);
        assert_eq!(ragged.row(2), &[2.0, 3.0, 4.0]);
        ragged.write(&p, &o).unwrap();
        let back = Descriptors::read(&p, Some(&o)).unwrap();
        assert_eq!(back, ragged);
        assert_eq!(back.row(1), &[] as &[f32]);
    }

    #[test]
    fn a_truncated_file_is_a_format_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        Descriptors::from_rows(&[vec![1.0, 2.0]])
            .write(&p, &dir.path().join("x"))
            .unwrap();
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
        assert!(matches!(
            Descriptors::read(&p, None),
            Err(IndexError::Format(_))
        ));
    }
}
