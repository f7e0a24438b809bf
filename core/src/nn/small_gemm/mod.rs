//! Products with one small size (the K = 7 and K = 2 input layers, their weight gradients,
//! the 256 -> 1 and 256 -> 2 heads forward and backward), computed directly: matrixmultiply
//! packs both operands and runs a 16 x 32 micro-kernel, which at these shapes spends most of
//! its time in packing, masked edge tiles and call overhead (`auvtrack bench gemm` compares).
//!
//! The arithmetic is matrixmultiply's FMA kernels' exactly, so results are unchanged bit for
//! bit: every element is a fused multiply-add chain over k in ascending order from +0, then
//! `C = C + chain` (beta 1) or `C = chain` (beta 0); a test compares the two bit for bit.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod portable;

use std::cell::RefCell;

use super::layout_clock;
use super::operand::{product_shape, Operand, OperandMut};
use super::transpose::columns_into_rows;
#[cfg(target_arch = "x86_64")]
use avx512::{product_avx512, product_rows_avx512};
use portable::{product_portable, product_rows_portable};

/// Largest K taken: matrixmultiply splits K into blocks of 256 and rounds C between them.
const MAX_K: usize = 256;

/// Largest K for which a strided A is first copied to a contiguous scratch.
const MAX_COPIED_K: usize = 8;

thread_local! {
    /// A copied A, and a staged C.
    static SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// `C = A B + beta C` for products with a small size, with alpha 1 and beta 0 or 1; returns
/// false (touching nothing) when the caller must use a general GEMM. A product is taken when,
/// in one of its two orientations (C or C^T = B^T A^T), C has at least 16 rows, either K < 32
/// or N < 16, and A's columns or rows are contiguous (or K <= 8). A with contiguous rows (the
/// heads' forward: 64 samples of 256 features times one or two weight rows) is transposed in
/// registers, 16 x 16 at a time, on AVX-512 and into a scratch by columns on AVX2, and a C
/// whose columns are not contiguous is computed in a scratch.
///
/// # Safety
/// As [`super::Real::gemm_raw`].
pub(crate) unsafe fn try_small(
    alpha: f32,
    a: Operand<f32>,
    b: Operand<f32>,
    beta: f32,
    c: OperandMut<f32>,
) -> bool {
    // SAFETY: forwarded from the caller; the second call views the same operands transposed,
    // C^T = B^T A^T (the same chains: one row of A times one column of B each), and runs only
    // when the first declined without touching anything.
    unsafe {
        try_small_oriented(alpha, a, b, beta, c)
            || try_small_oriented(alpha, b.t(), a.t(), beta, c.t())
    }
}

/// How a product's A reaches the kernel, whose columns must be contiguous.
#[derive(Clone, Copy, PartialEq)]
enum ALayout {
    /// Contiguous columns, read in place.
    Columns,
    /// Contiguous rows, transposed 16 x 16 in registers by the kernel.
    Rows,
    /// Any other layout with K <= `MAX_COPIED_K`, copied element by element.
    Copied,
}

/// A as the kernels read it: slices of its columns or of its rows, with their stride.
enum Lines<'a> {
    /// Column kk at `[kk * stride..]`.
    Columns(&'a [f32], usize),
    /// Row i at `[i * stride..]`.
    Rows(&'a [f32], usize),
}

impl Lines<'_> {
    /// `C = A B (+ C)`: C is `m x n` with column j at `c[j * ldc..]`, `b_at(kk, j)` the
    /// elements of B; every element a fused multiply-add chain over k from +0, then added to C
    /// or written.
    fn product(
        &self,
        k: usize,
        b_at: impl Fn(usize, usize) -> f32,
        c: &mut [f32],
        (m, n, ldc): (usize, usize, usize),
        accumulate: bool,
    ) {
        let dims = (m, n, ldc);
        assert!((n - 1) * ldc + m <= c.len());
        match *self {
            Lines::Columns(a, lda) => assert!((k - 1) * lda + m <= a.len()),
            Lines::Rows(a, lda) => assert!((m - 1) * lda + k <= a.len()),
        }
        #[cfg(target_arch = "x86_64")]
        if let (Lines::Columns(a, lda), true) = (self, avx2::available()) {
            // SAFETY: the CPU has AVX2 and FMA; the operands' extents were asserted.
            return unsafe { avx2::product_avx2(a, *lda, k, b_at, c, dims, accumulate) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F; the operands' extents were asserted.
            return unsafe {
                match *self {
                    Lines::Columns(a, lda) => product_avx512(a, lda, k, b_at, c, dims, accumulate),
                    Lines::Rows(a, lda) => {
                        product_rows_avx512(a, lda, k, b_at, c, dims, accumulate)
                    }
                }
            };
        }
        match *self {
            Lines::Columns(a, lda) => product_portable(a, lda, k, b_at, c, dims, accumulate),
            Lines::Rows(a, lda) => product_rows_portable(a, lda, k, b_at, c, dims, accumulate),
        }
    }
}

/// Whether an A by rows is transposed to columns before the product: where the AVX2 kernel
/// runs (one transposition in memory costs less than transposing 8 x 8 blocks in its
/// registers for every column of B).
fn rows_as_columns() -> bool {
    #[cfg(target_arch = "x86_64")]
    return avx2::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// [`try_small`] in the given orientation only.
///
/// # Safety
/// As [`super::Real::gemm_raw`].
unsafe fn try_small_oriented(
    alpha: f32,
    a: Operand<f32>,
    b: Operand<f32>,
    beta: f32,
    c: OperandMut<f32>,
) -> bool {
    let (m, k, n) = product_shape(&a, &b, &c);
    let ((a, rsa, csa), (b, rsb, csb), (c, rsc, csc)) = (a.parts(), b.parts(), c.parts());
    let small = k < 32 || n < 16;
    let a_layout = if rsa == 1 && (k == 1 || csa >= m as isize) {
        Some(ALayout::Columns)
    } else if csa == 1 && rsa >= k as isize {
        Some(ALayout::Rows)
    } else if k <= MAX_COPIED_K {
        Some(ALayout::Copied)
    } else {
        None
    };
    let c_in_place = rsc == 1 && (n == 1 || csc >= m as isize);
    // A staged C is copied in and out: worth it only for few columns.
    let c_staged = !c_in_place && n < 16 && rsc > 0 && (n == 1 || csc > 0);
    if alpha != 1.0
        || !(beta == 0.0 || beta == 1.0)
        || !(c_in_place || c_staged)
        || m < 16
        || k == 0
        || n == 0
        || k > MAX_K
        || !small
        || a_layout.is_none()
        || [rsa, csa, rsb, csb].iter().any(|&s| s < 0)
    {
        return false;
    }
    let accumulate = beta == 1.0;
    SCRATCH.with(|scratch| {
        let (scratch_a, scratch_c) = &mut *scratch.borrow_mut();
        let a_lines = match a_layout {
            Some(ALayout::Columns) => {
                let len = (k - 1) * csa as usize + m;
                // SAFETY: A's k columns of m contiguous elements lie in these elements.
                Lines::Columns(unsafe { std::slice::from_raw_parts(a, len) }, csa as usize)
            }
            Some(ALayout::Rows) => {
                let len = (m - 1) * rsa as usize + k;
                // SAFETY: A's m rows of k contiguous elements lie in these elements.
                let rows = unsafe { std::slice::from_raw_parts(a, len) };
                if rows_as_columns() {
                    scratch_a.resize(k * m, 0.0);
                    let part = (0..k, m);
                    layout_clock::timed(|| {
                        columns_into_rows(scratch_a, m, rows, rsa as usize, part)
                    });
                    Lines::Columns(&scratch_a[..], m)
                } else {
                    Lines::Rows(rows, rsa as usize)
                }
            }
            _ => {
                scratch_a.clear();
                for kk in 0..k {
                    for i in 0..m {
                        // SAFETY: element (i, kk) of the caller's A.
                        scratch_a.push(unsafe { *a.offset(i as isize * rsa + kk as isize * csa) });
                    }
                }
                Lines::Columns(&scratch_a[..], m)
            }
        };
        // SAFETY: element (kk, j) of the caller's B.
        let b_at = |kk: usize, j: usize| unsafe { *b.offset(kk as isize * rsb + j as isize * csb) };
        if c_in_place {
            let c_len = (n - 1) * csc as usize + m;
            // SAFETY: C's n columns of m contiguous elements, not overlapping A or B.
            let c = unsafe { std::slice::from_raw_parts_mut(c, c_len) };
            a_lines.product(k, b_at, c, (m, n, csc as usize), accumulate);
        } else {
            // A staged C has positive strides (a column stride only matters for n > 1).
            let (rsc, csc) = (rsc as usize, csc.max(0) as usize);
            let c_len = (m - 1) * rsc + (n - 1) * csc + 1;
            // SAFETY: C's elements lie in these, which nothing else accesses meanwhile.
            let c = unsafe { std::slice::from_raw_parts_mut(c, c_len) };
            let at = |idx: usize| (idx % m) * rsc + (idx / m) * csc;
            scratch_c.clear();
            scratch_c.resize(m * n, 0.0);
            if accumulate {
                for (idx, v) in scratch_c.iter_mut().enumerate() {
                    *v = c[at(idx)];
                }
            }
            a_lines.product(k, b_at, scratch_c, (m, n, m), accumulate);
            for (idx, &v) in scratch_c.iter().enumerate() {
                c[at(idx)] = v;
            }
        }
    });
    true
}

#[cfg(test)]
mod tests;
