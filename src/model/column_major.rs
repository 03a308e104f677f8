//! [`ColumnMajor`]: the owned matrix type of the model's bases D and E_e.
//!
//! A plain `Vec` in column-major order, viewed as a faer [`MatRef`] for the linear algebra.
//! The fit writes its large stacked coefficient matrices straight into uninitialised
//! capacity (faer's `Mat::zeros` would first write every entry: 30 MB of memory traffic on
//! the benchmark case) and turns them into the bases in place.

use std::ops::{Index, IndexMut};

use faer::MatRef;

/// An owned column-major `f64` matrix: entry (i, j) at `data[j * nrows + i]`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ColumnMajor {
    data: Vec<f64>,
    nrows: usize,
    ncols: usize,
}

impl ColumnMajor {
    /// A matrix over `data` (column after column); None if the length is not
    /// `nrows * ncols`.
    pub fn new(data: Vec<f64>, nrows: usize, ncols: usize) -> Option<Self> {
        (nrows.checked_mul(ncols) == Some(data.len())).then_some(ColumnMajor { data, nrows, ncols })
    }

    /// The entries, column after column (the allocation is handed over, not copied).
    pub fn into_vec(self) -> Vec<f64> {
        self.data
    }

    /// A copy of any faer matrix view.
    pub fn from_mat(m: MatRef<'_, f64>) -> Self {
        let (nrows, ncols) = (m.nrows(), m.ncols());
        let mut data = Vec::with_capacity(nrows * ncols);
        for j in 0..ncols {
            let col = m.col(j);
            data.extend((0..nrows).map(|i| col[i]));
        }
        ColumnMajor { data, nrows, ncols }
    }

    /// The faer view, for linear algebra.
    pub fn as_ref(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.data, self.nrows, self.ncols)
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.nrows
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.ncols
    }

    /// Column `j`.
    ///
    /// # Panics
    /// If `j >= ncols()`.
    pub fn col(&self, j: usize) -> &[f64] {
        assert!(j < self.ncols, "column {j} of {}", self.ncols);
        &self.data[j * self.nrows..(j + 1) * self.nrows]
    }

    /// Column `j`, mutable.
    ///
    /// # Panics
    /// If `j >= ncols()`.
    pub fn col_mut(&mut self, j: usize) -> &mut [f64] {
        assert!(j < self.ncols, "column {j} of {}", self.ncols);
        &mut self.data[j * self.nrows..(j + 1) * self.nrows]
    }

    /// Every entry, column after column.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// Every entry, column after column, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// Keeps the first `ncols` columns (no-op if there are fewer).
    pub fn truncate_cols(&mut self, ncols: usize) {
        if ncols < self.ncols {
            self.data.truncate(ncols * self.nrows);
            self.ncols = ncols;
        }
    }
}

impl Index<(usize, usize)> for ColumnMajor {
    type Output = f64;

    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        assert!(i < self.nrows, "row {i} of {}", self.nrows);
        &self.col(j)[i]
    }
}

impl IndexMut<(usize, usize)> for ColumnMajor {
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        assert!(i < self.nrows, "row {i} of {}", self.nrows);
        &mut self.col_mut(j)[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_and_views_agree() {
        let m = faer::Mat::from_fn(3, 2, |i, j| (10 * j + i) as f64);
        let mut c = ColumnMajor::from_mat(m.as_ref());
        assert_eq!(c.as_slice(), &[0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        assert_eq!(c[(2, 1)], 12.0);
        assert_eq!(c.as_ref()[(1, 1)], 11.0);
        c[(0, 1)] = -1.0;
        assert_eq!(c.col(1), &[-1.0, 11.0, 12.0]);
        c.truncate_cols(1);
        assert_eq!((c.nrows(), c.ncols(), c.as_slice().len()), (3, 1, 3));
        assert!(ColumnMajor::new(vec![0.0; 5], 2, 3).is_none());
        assert!(ColumnMajor::new(vec![0.0; 6], 2, 3).is_some());
    }
}
