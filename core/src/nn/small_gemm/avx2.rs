//! The small products on AVX2 with FMA (no AVX-512): the chains of 8 rows in one register,
//! 64 rows at a time. A by rows is first transposed to columns (`super::transpose`), since
//! AVX2's 8 x 8 transposes in registers cost more than one transposition in memory.

use std::arch::x86_64::*;

/// Rows of C computed together: 8 AVX2 registers of independent chains, as many as both FMA
/// pipes need to hide the FMA latency, with registers left for A and B.
const ROWS: usize = 64;

/// Registers of chains per block of rows.
const GROUPS: usize = ROWS / 8;

/// Whether this CPU takes the AVX2 kernel: the CPUs whose large f32 products
/// [`crate::nn::f32gemm`] computes (AVX2 and FMA without AVX-512F, where the AVX-512 kernels
/// run).
pub(super) fn available() -> bool {
    crate::nn::f32gemm::available()
}

/// [`super::Lines::product`] for A by columns, with the chains of 64 rows in eight AVX2
/// registers; only a last, partial block of rows uses masks.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and the operands the extents [`super::Lines::product`]
/// asserts.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn product_avx2(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    for r0 in (0..m).step_by(ROWS) {
        let rows = (m - r0).min(ROWS);
        let masks: [__m256i; GROUPS] = std::array::from_fn(|g| {
            let left = rows.saturating_sub(8 * g).min(8) as i32;
            let lane = |l: i32| if l < left { -1 } else { 0 };
            _mm256_setr_epi32(
                lane(0),
                lane(1),
                lane(2),
                lane(3),
                lane(4),
                lane(5),
                lane(6),
                lane(7),
            )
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

/// One block of rows of one column; `MASKED` only for the last, partial block.
///
/// # Safety
/// As [`product_avx2`], for the block's rows.
#[inline(always)]
unsafe fn block<const MASKED: bool>(
    a: *const f32,
    lda: usize,
    k: usize,
    b: impl Fn(usize) -> f32,
    c: *mut f32,
    masks: &[__m256i; GROUPS],
    accumulate: bool,
) {
    // SAFETY: (the whole body) lanes outside the operands are masked off (MASKED) or absent.
    unsafe {
        let load = |p: *const f32, g: usize| {
            if MASKED {
                _mm256_maskload_ps(p, masks[g])
            } else {
                _mm256_loadu_ps(p)
            }
        };
        let mut acc = [_mm256_setzero_ps(); GROUPS];
        for kk in 0..k {
            let bv = _mm256_set1_ps(b(kk));
            let col = a.wrapping_add(kk * lda);
            for (g, s) in acc.iter_mut().enumerate() {
                *s = _mm256_fmadd_ps(load(col.wrapping_add(8 * g), g), bv, *s);
            }
        }
        for (g, &s) in acc.iter().enumerate() {
            let p = c.wrapping_add(8 * g);
            let v = if accumulate {
                _mm256_add_ps(load(p, g), s)
            } else {
                s
            };
            if MASKED {
                _mm256_maskstore_ps(p, masks[g], v)
            } else {
                _mm256_storeu_ps(p, v)
            }
        }
    }
}
