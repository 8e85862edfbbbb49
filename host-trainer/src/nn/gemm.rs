//! Strided matrix views and the one matrix product every layer uses.
//!
//! The product is the `gemm` crate's: it picks AVX-512 / AVX2 / SSE kernels at run time and
//! reads any row and column strides, so transposes are views and never copies. Splitting a
//! product over threads partitions the output (never the inner dimension), so a fixed thread
//! count gives bit-identical results run after run.

/// A read-only strided view of an `f32` matrix.
#[derive(Debug, Clone, Copy)]
pub struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

/// A writable row-major view of an `f32` matrix.
#[derive(Debug)]
pub struct MatMut<'a> {
    data: &'a mut [f32],
    rows: usize,
    cols: usize,
}

fn check_extent(len: usize, rows: usize, cols: usize, row_stride: usize, col_stride: usize) {
    if rows > 0 && cols > 0 {
        let last = (rows - 1) * row_stride + (cols - 1) * col_stride;
        assert!(
            last < len,
            "matrix view {rows}x{cols} (strides {row_stride},{col_stride}) exceeds {len} elements"
        );
    }
}

impl<'a> MatRef<'a> {
    /// `rows x cols`, row-major, densely packed at the start of `data`.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        check_extent(data.len(), rows, cols, cols, 1);
        Self {
            data,
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// The transpose, as a view.
    pub fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
            ..self
        }
    }

    /// Columns `start..start + count`, as a view.
    pub fn cols(self, start: usize, count: usize) -> Self {
        assert!(start + count <= self.cols, "column range out of bounds");
        let offset = if count == 0 || self.rows == 0 {
            0
        } else {
            start * self.col_stride
        };
        Self {
            data: &self.data[offset..],
            cols: count,
            ..self
        }
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.cols
    }
}

impl<'a> MatMut<'a> {
    /// `rows x cols`, row-major, densely packed at the start of `data`.
    pub fn row_major(data: &'a mut [f32], rows: usize, cols: usize) -> Self {
        check_extent(data.len(), rows, cols, cols, 1);
        Self { data, rows, cols }
    }
}

/// How matrix products may use threads. `threads <= 1` keeps everything on the caller's thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Compute {
    threads: usize,
}

/// Below this many multiply-adds a product runs on one thread even when more are allowed:
/// handing work to the pool costs more than it saves.
const PARALLEL_MIN_MACS: usize = 1 << 18;

impl Default for Compute {
    fn default() -> Self {
        Self::single()
    }
}

impl Compute {
    /// Everything on the calling thread.
    pub fn single() -> Self {
        Self { threads: 1 }
    }

    /// Products large enough to gain are split over `threads` tasks of the current rayon pool.
    pub fn with_threads(threads: usize) -> Self {
        Self {
            threads: threads.max(1),
        }
    }

    /// The thread count products may use.
    pub fn threads(&self) -> usize {
        self.threads
    }

    fn parallelism(&self, macs: usize) -> gemm::Parallelism {
        if self.threads > 1 && macs >= PARALLEL_MIN_MACS {
            gemm::Parallelism::Rayon(self.threads)
        } else {
            gemm::Parallelism::None
        }
    }

    /// `c = a * b`, or `c += a * b` when `accumulate`.
    pub fn matmul(&self, c: MatMut<'_>, a: MatRef<'_>, b: MatRef<'_>, accumulate: bool) {
        assert_eq!(a.cols, b.rows, "inner dimensions differ");
        assert_eq!((c.rows, c.cols), (a.rows, b.cols), "output shape differs");
        let (m, k, n) = (a.rows, a.cols, b.cols);
        if m == 0 || n == 0 {
            return;
        }
        if k == 0 {
            if !accumulate {
                c.data[..m * n].fill(0.0);
            }
            return;
        }
        // SAFETY: every view was bounds-checked against its slice on construction (`check_extent`
        // covers the last element each one addresses), `c` is a unique borrow, and `a`, `b`
        // are shared borrows, so the kernel reads and writes only memory the views own.
        unsafe {
            gemm::gemm(
                m,
                n,
                k,
                c.data.as_mut_ptr(),
                1,
                c.cols as isize,
                accumulate,
                a.data.as_ptr(),
                a.col_stride as isize,
                a.row_stride as isize,
                b.data.as_ptr(),
                b.col_stride as isize,
                b.row_stride as isize,
                1.0,
                1.0,
                false,
                false,
                false,
                self.parallelism(m * n * k),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: MatRef<'_>, b: MatRef<'_>) -> Vec<f32> {
        let mut out = vec![0.0; a.rows * b.cols];
        for i in 0..a.rows {
            for j in 0..b.cols {
                let mut acc = 0.0f64;
                for p in 0..a.cols {
                    let x = a.data[i * a.row_stride + p * a.col_stride];
                    let y = b.data[p * b.row_stride + j * b.col_stride];
                    acc += x as f64 * y as f64;
                }
                out[i * b.cols + j] = acc as f32;
            }
        }
        out
    }

    fn ramp(n: usize, scale: f32) -> Vec<f32> {
        (0..n)
            .map(|i| ((i * 7919 % 23) as f32 - 11.0) * scale)
            .collect()
    }

    #[test]
    fn products_with_transposed_and_sliced_views_match_naive() {
        let a_data = ramp(7 * 5, 0.1);
        let b_data = ramp(5 * 9, 0.05);
        let bt_data = ramp(9 * 5, 0.07);
        let compute = Compute::single();
        let cases = [
            (
                MatRef::row_major(&a_data, 7, 5),
                MatRef::row_major(&b_data, 5, 9),
            ),
            (
                MatRef::row_major(&a_data, 7, 5),
                MatRef::row_major(&bt_data, 9, 5).t(),
            ),
            (
                MatRef::row_major(&a_data, 5, 7).t(),
                MatRef::row_major(&b_data, 5, 9).cols(2, 4),
            ),
        ];
        for (a, b) in cases {
            let mut c = vec![1.0; a.nrows() * b.ncols()];
            compute.matmul(MatMut::row_major(&mut c, a.nrows(), b.ncols()), a, b, false);
            for (x, y) in c.iter().zip(naive(a, b)) {
                assert!((x - y).abs() < 1e-5, "{x} vs {y}");
            }
            let mut acc = vec![1.0; c.len()];
            compute.matmul(
                MatMut::row_major(&mut acc, a.nrows(), b.ncols()),
                a,
                b,
                true,
            );
            for (x, y) in acc.iter().zip(&c) {
                assert!((x - (y + 1.0)).abs() < 1e-5);
            }
        }
    }

    #[test]
    #[should_panic(expected = "exceeds")]
    fn views_past_the_slice_are_rejected() {
        let data = [0.0; 5];
        let _ = MatRef::row_major(&data, 2, 3);
    }
}
