//! The one place that calls candle's matrix kernel (the `gemm` crate) directly.
//!
//! candle's tensor API allocates a fresh output for every operation and asks rayon for threads on every
//! matrix product (it reads `RAYON_NUM_THREADS` each time). The training step instead calls the same
//! kernel into buffers it reuses, always with `Parallelism::None`, so a run uses exactly one thread and
//! its numbers never depend on the machine's thread count.

use crate::error::Error;

/// A read-only strided matrix view: element `(i, j)` is `data[i * row_stride + j * col_stride]`.
#[derive(Clone, Copy)]
pub(crate) struct MatRef<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub row_stride: usize,
    pub col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows x cols` matrix.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self {
            data,
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// The transpose of a row-major `rows x cols` matrix, seen as `cols x rows`.
    pub fn transposed(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self {
            data,
            rows: cols,
            cols: rows,
            row_stride: 1,
            col_stride: cols,
        }
    }

    /// True when every element lies inside `data`.
    fn in_bounds(&self) -> bool {
        if self.rows == 0 || self.cols == 0 {
            return true;
        }
        let last = (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride;
        last < self.data.len()
    }
}

/// `dst = lhs * rhs` (or `dst += lhs * rhs` when `accumulate`), `dst` row-major `lhs.rows x rhs.cols`.
pub(crate) fn matmul(
    dst: &mut [f32],
    lhs: MatRef<'_>,
    rhs: MatRef<'_>,
    accumulate: bool,
) -> Result<(), Error> {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    if rhs.rows != k {
        return Err(Error::shape("matmul inner dimension", k, rhs.rows));
    }
    if dst.len() < m * n {
        return Err(Error::shape("matmul output", m * n, dst.len()));
    }
    if !lhs.in_bounds() || !rhs.in_bounds() {
        return Err(Error::shape(
            "matmul operand",
            m * k + k * n,
            lhs.data.len() + rhs.data.len(),
        ));
    }
    if m == 0 || n == 0 {
        return Ok(());
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return Ok(());
    }
    // SAFETY: `dst` holds at least `m * n` elements written row-major (row stride `n`, column stride
    // 1); both operands were checked above to keep their largest index, `(rows - 1) * row_stride +
    // (cols - 1) * col_stride`, inside their slices; `dst` is a unique borrow, so it aliases neither
    // operand. With `Parallelism::None` the kernel runs on this thread only.
    #[expect(
        unsafe_code,
        reason = "gemm takes raw pointers; bounds are checked just above"
    )]
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.col_stride as isize,
            lhs.row_stride as isize,
            rhs.data.as_ptr(),
            rhs.col_stride as isize,
            rhs.row_stride as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matmul_plain_and_transposed_match_hand_products() {
        // A = [[1, 2, 3], [4, 5, 6]], B = [[1, 0], [0, 1], [1, 1]]: A B = [[4, 5], [10, 11]].
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let b = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let mut out = [0.0; 4];
        matmul(
            &mut out,
            MatRef::row_major(&a, 2, 3),
            MatRef::row_major(&b, 3, 2),
            false,
        )
        .unwrap();
        assert_eq!(out, [4.0, 5.0, 10.0, 11.0]);
        // Accumulating adds the product again.
        matmul(
            &mut out,
            MatRef::row_major(&a, 2, 3),
            MatRef::row_major(&b, 3, 2),
            true,
        )
        .unwrap();
        assert_eq!(out, [8.0, 10.0, 20.0, 22.0]);
        // A^T A (3 x 3): first row [17, 22, 27].
        let mut ata = [0.0; 9];
        matmul(
            &mut ata,
            MatRef::transposed(&a, 2, 3),
            MatRef::row_major(&a, 2, 3),
            false,
        )
        .unwrap();
        assert_eq!(&ata[..3], &[17.0, 22.0, 27.0]);
    }

    #[test]
    fn matmul_rejects_mismatched_shapes() {
        let a = [1.0; 6];
        let mut out = [0.0; 4];
        assert!(
            matmul(
                &mut out,
                MatRef::row_major(&a, 2, 3),
                MatRef::row_major(&a, 2, 3),
                false
            )
            .is_err()
        );
        assert!(
            matmul(
                &mut out[..3],
                MatRef::row_major(&a, 2, 3),
                MatRef::row_major(&a, 3, 2),
                false
            )
            .is_err()
        );
    }
}
