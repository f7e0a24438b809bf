//! The small products on AVX-512F: the chains of 16 rows in one register.

use std::arch::x86_64::*;

/// Rows of C computed together: 8 AVX-512 registers of independent chains, enough to hide the
/// FMA latency.
const ROWS: usize = 128;

/// [`super::Lines::product`] for A by columns, with the chains of 128 rows in eight AVX-512 registers; only a last, partial
/// block of rows uses masks.
///
/// # Safety
/// The CPU must have AVX-512F, and the operands the extents [`Lines::product`] asserts.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn product_avx512(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    const GROUPS: usize = ROWS / 16;

    /// One block of rows of one column; `MASKED` only for the last, partial block.
    #[inline(always)]
    unsafe fn block<const MASKED: bool>(
        a: *const f32,
        lda: usize,
        k: usize,
        b: impl Fn(usize) -> f32,
        c: *mut f32,
        masks: &[__mmask16; GROUPS],
        accumulate: bool,
    ) {
        // SAFETY: (the whole body) lanes outside the operands are masked off (MASKED) or
        // absent.
        unsafe {
            let load = |p: *const f32, g: usize| {
                if MASKED {
                    _mm512_maskz_loadu_ps(masks[g], p)
                } else {
                    _mm512_loadu_ps(p)
                }
            };
            let mut acc = [_mm512_setzero_ps(); GROUPS];
            for kk in 0..k {
                let bv = _mm512_set1_ps(b(kk));
                let col = a.wrapping_add(kk * lda);
                for (g, s) in acc.iter_mut().enumerate() {
                    *s = _mm512_fmadd_ps(load(col.wrapping_add(16 * g), g), bv, *s);
                }
            }
            for (g, &s) in acc.iter().enumerate() {
                let p = c.wrapping_add(16 * g);
                let v = if accumulate {
                    _mm512_add_ps(load(p, g), s)
                } else {
                    s
                };
                if MASKED {
                    _mm512_mask_storeu_ps(p, masks[g], v)
                } else {
                    _mm512_storeu_ps(p, v)
                }
            }
        }
    }

    for r0 in (0..m).step_by(ROWS) {
        let rows = (m - r0).min(ROWS);
        let masks: [__mmask16; GROUPS] = std::array::from_fn(|g| {
            let left = rows.saturating_sub(16 * g).min(16);
            ((1u32 << left) - 1) as __mmask16
        });
        for j in 0..n {
            let (a0, c0) = (a[r0..].as_ptr(), c[j * ldc + r0..].as_mut_ptr());
            let b = |kk: usize| b_at(kk, j);
            // SAFETY: rows r0..r0 + rows of every column lie in the operands (asserted by the
            // caller); a full block reads and writes exactly those.
            unsafe {
                if rows == ROWS {
                    block::<false>(a0, lda, k, b, c0, &masks, accumulate)
                } else {
                    block::<true>(a0, lda, k, b, c0, &masks, accumulate)
                }
            }
        }
    }
}

/// [`super::Lines::product`] for A by rows on 16 rows at a time: each 16 x 16 block of A is loaded a row per
/// register and transposed in registers, so that lane r of register kk holds A[r][kk] for the
/// chains of 16 rows in one register, as in [`product_avx512`].
///
/// # Safety
/// The CPU must have AVX-512F, and the operands the extents [`Lines::product`] asserts.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn product_rows_avx512(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    use crate::nn::avx512::transpose_registers;
    /// Columns of C whose chains share one pass over A.
    const COLS: usize = 4;
    let lanes = |count: usize| ((1u32 << count) - 1) as __mmask16;
    for i0 in (0..m).step_by(16) {
        let (rows, row_mask) = ((m - i0).min(16), lanes((m - i0).min(16)));
        for j0 in (0..n).step_by(COLS) {
            let cols = (n - j0).min(COLS);
            let mut acc = [_mm512_setzero_ps(); COLS];
            for k0 in (0..k).step_by(16) {
                let ks = (k - k0).min(16);
                let block = std::array::from_fn(|r| {
                    if r < rows {
                        let p = a.as_ptr().wrapping_add((i0 + r) * lda + k0) as *const i32;
                        // SAFETY: lanes kk < ks of row i0 + r < m lie in A; the others are
                        // masked off.
                        unsafe { _mm512_maskz_loadu_epi32(lanes(ks), p) }
                    } else {
                        _mm512_setzero_si512()
                    }
                });
                // SAFETY: the CPU has AVX-512F.
                let columns = unsafe { transpose_registers(block) };
                for (jj, s) in acc.iter_mut().enumerate().take(cols) {
                    for (kk, &v) in columns.iter().enumerate().take(ks) {
                        let bv = _mm512_set1_ps(b_at(k0 + kk, j0 + jj));
                        *s = _mm512_fmadd_ps(_mm512_castsi512_ps(v), bv, *s);
                    }
                }
            }
            for (jj, &s) in acc.iter().enumerate().take(cols) {
                let p = c.as_mut_ptr().wrapping_add((j0 + jj) * ldc + i0);
                // SAFETY: rows i0..i0 + rows of column j0 + jj lie in C (masked to them).
                unsafe {
                    let v = if accumulate {
                        _mm512_add_ps(_mm512_maskz_loadu_ps(row_mask, p), s)
                    } else {
                        s
                    };
                    _mm512_mask_storeu_ps(p, row_mask, v)
                }
            }
        }
    }
}
