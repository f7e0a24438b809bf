//! A strided matrix operand, as the GEMM entry points pass it: matrixmultiply's raw interface
//! (a pointer and two strides) with the shape beside it, so that a transposed view is one call.

/// The `rows x cols` matrix whose element (i, j) is at `ptr + i * rs + j * cs` (strides in
/// elements).
#[derive(Debug, Clone, Copy)]
pub struct Strided<P> {
    /// Element (0, 0).
    pub ptr: P,
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Row stride.
    pub rs: isize,
    /// Column stride.
    pub cs: isize,
}

/// A matrix a product reads.
pub type Operand<T> = Strided<*const T>;

/// The matrix a product writes.
pub type OperandMut<T> = Strided<*mut T>;

impl<P: Copy> Strided<P> {
    /// The `(rows, cols)` matrix at `ptr` with non-negative strides `(rs, cs)`.
    pub fn new(ptr: P, (rows, cols): (usize, usize), (rs, cs): (usize, usize)) -> Self {
        let stride = |s: usize| isize::try_from(s).expect("a stride fits in isize");
        Self {
            ptr,
            rows,
            cols,
            rs: stride(rs),
            cs: stride(cs),
        }
    }

    /// The pointer and the row and column strides.
    pub fn parts(self) -> (P, isize, isize) {
        (self.ptr, self.rs, self.cs)
    }

    /// The transpose: the same elements, rows and columns swapped.
    pub fn t(self) -> Self {
        Self {
            ptr: self.ptr,
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
        }
    }
}

/// (M, K, N) of `C = A B`; panics unless the three shapes agree.
pub fn product_shape<T>(
    a: &Operand<T>,
    b: &Operand<T>,
    c: &OperandMut<T>,
) -> (usize, usize, usize) {
    assert!(
        a.cols == b.rows && (c.rows, c.cols) == (a.rows, b.cols),
        "gemm: {}x{} times {}x{} into {}x{}",
        a.rows,
        a.cols,
        b.rows,
        b.cols,
        c.rows,
        c.cols
    );
    (a.rows, a.cols, b.cols)
}
