//! A dense, row-major `f64` matrix: the one plain data type every stage after
//! `features` passes along (feature rows in, predictions out).
//!
//! Owns: storage, shape, row access, row selection, the finiteness check that
//! models run on their input, and the exact power-of-two scaling ([`pow2_above`],
//! [`mul_pow2`]) that the scaler, the metrics and k-NN fall back on when a plain
//! f64 sum overflows. Must not: know what the columns mean (that is `dataset`'s
//! job) or do any I/O.

use std::sync::Arc;

/// Row-major matrix of `rows × cols` values. The storage is shared: `clone` is
/// O(1) (a model that keeps its training rows, as k-NN does, costs no copy), and
/// the mutating accessors copy first if the storage is shared (copy-on-write).
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Arc<Vec<f64>>,
}

/// Where a non-finite value sits in a matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFinite {
    pub row: usize,
    pub col: usize,
    pub value: f64,
}

impl Matrix {
    /// A matrix from row-major data. Panics if `data.len() != rows * cols`: a shape
    /// mismatch here is a programming error, never an input error.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<f64>) -> Self {
        assert_eq!(data.len(), rows * cols, "Matrix::from_vec: {rows}x{cols} needs {} values, got {}", rows * cols, data.len());
        Self { rows, cols, data: Arc::new(data) }
    }

    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self { rows, cols, data: Arc::new(vec![0.0; rows * cols]) }
    }

    /// A matrix from equal-length rows. Panics on ragged input (programming error).
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R]) -> Self {
        let cols = rows.first().map_or(0, |r| r.as_ref().len());
        let mut data = Vec::with_capacity(rows.len() * cols);
        for r in rows {
            assert_eq!(r.as_ref().len(), cols, "Matrix::from_rows: ragged rows");
            data.extend_from_slice(r.as_ref());
        }
        Self { rows: rows.len(), cols, data: Arc::new(data) }
    }

    #[inline]
    pub fn rows(&self) -> usize {
        self.rows
    }

    #[inline]
    pub fn cols(&self) -> usize {
        self.cols
    }

    #[inline]
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    #[inline]
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        let c = self.cols;
        &mut Arc::make_mut(&mut self.data)[i * c..(i + 1) * c]
    }

    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    #[inline]
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        let c = self.cols;
        Arc::make_mut(&mut self.data)[i * c + j] = v;
    }

    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        Arc::make_mut(&mut self.data).as_mut_slice()
    }

    pub fn into_vec(self) -> Vec<f64> {
        Arc::unwrap_or_clone(self.data)
    }

    pub fn iter_rows(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        // `chunks_exact(0)` panics; a matrix with no columns has rows of length 0.
        (0..self.rows).map(move |i| self.row(i))
    }

    /// The rows at `idx`, in that order (duplicates allowed).
    pub fn select_rows(&self, idx: &[usize]) -> Matrix {
        let mut data = Vec::with_capacity(idx.len() * self.cols);
        for &i in idx {
            data.extend_from_slice(self.row(i));
        }
        Matrix { rows: idx.len(), cols: self.cols, data: Arc::new(data) }
    }

    /// Column `j` copied out.
    pub fn column(&self, j: usize) -> Vec<f64> {
        (0..self.rows).map(|i| self.get(i, j)).collect()
    }

    /// Column-major copy of the data (what column-oriented libraries take).
    pub fn to_column_major(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.data.len()];
        for i in 0..self.rows {
            for j in 0..self.cols {
                out[j * self.rows + i] = self.data[i * self.cols + j];
            }
        }
        out
    }

    /// The first NaN or infinite value, scanning row by row.
    pub fn first_non_finite(&self) -> Option<NonFinite> {
        let pos = self.data.iter().position(|v| !v.is_finite())?;
        Some(NonFinite { row: pos / self.cols.max(1), col: pos % self.cols.max(1), value: self.data[pos] })
    }
}

/// The `e` with `2^(e-1) <= |v| < 2^e` for a normal `v` (for a subnormal one,
/// −1021; for 0, −1074 so that scaling by `2^-e` stays exact): multiplying
/// values whose magnitude is at most `|v|` by `2^-e` brings them below 1.
pub fn pow2_above(v: f64) -> i32 {
    if v == 0.0 {
        return -1074;
    }
    ((v.abs().to_bits() >> 52) & 0x7ff).max(1) as i32 - 1022
}

/// `v · 2^k` for |k| ≤ 2044, in two steps whose factors are normal f64 powers
/// of two, so it is exact unless the result over- or underflows.
pub fn mul_pow2(v: f64, k: i32) -> f64 {
    let pow2 = |k: i32| f64::from_bits(((k + 1023) as u64) << 52);
    let h = k / 2;
    v * pow2(h) * pow2(k - h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_rows_and_selection() {
        let m = Matrix::from_rows(&[[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]);
        assert_eq!((m.rows(), m.cols()), (3, 2));
        assert_eq!(m.row(1), &[3.0, 4.0]);
        assert_eq!(m.get(2, 1), 6.0);
        let s = m.select_rows(&[2, 0, 2]);
        assert_eq!(s.as_slice(), &[5.0, 6.0, 1.0, 2.0, 5.0, 6.0]);
        assert_eq!(m.column(0), vec![1.0, 3.0, 5.0]);
        assert_eq!(m.to_column_major(), vec![1.0, 3.0, 5.0, 2.0, 4.0, 6.0]);
        assert_eq!(m.iter_rows().count(), 3);
    }

    #[test]
    fn finds_non_finite() {
        let mut m = Matrix::zeros(2, 3);
        assert!(m.first_non_finite().is_none());
        m.set(1, 2, f64::NAN);
        let nf = m.first_non_finite().unwrap();
        assert_eq!((nf.row, nf.col), (1, 2));
        m.set(0, 1, f64::INFINITY);
        assert_eq!(m.first_non_finite().unwrap().col, 1);
    }

    #[test]
    fn power_of_two_scaling_is_exact() {
        assert_eq!(pow2_above(1.0), 1);
        assert_eq!(pow2_above(0.75), 0);
        assert_eq!(pow2_above(-1e308), 1024);
        assert_eq!(pow2_above(f64::MAX), 1024);
        assert_eq!(pow2_above(f64::MIN_POSITIVE / 8.0), -1021);
        for v in [1e308, -f64::MAX, 3.0, 1e-300, f64::MIN_POSITIVE] {
            let e = pow2_above(v);
            let down = mul_pow2(v, -e);
            assert!((0.5..1.0).contains(&down.abs()), "{v}: {down}");
            assert_eq!(mul_pow2(down, e), v, "{v} round-trips exactly");
        }
        assert_eq!(mul_pow2(3.0, -1024), 3.0 * f64::MIN_POSITIVE / 4.0);
        assert_eq!(mul_pow2(1.5, 1023), 1.5 * 2f64.powi(1023));
    }

    #[test]
    #[should_panic]
    fn wrong_length_panics() {
        let _ = Matrix::from_vec(2, 2, vec![1.0]);
    }
}
