//! Products with one small size (the K = 7 and K = 2 input layers, their weight gradients,
//! the 256 -> 1 and 256 -> 2 heads forward and backward), computed directly: matrixmultiply
//! packs both operands and runs a 16 x 32 micro-kernel, which at these shapes spends most of
//! its time in packing, masked edge tiles and call overhead (`auvtrack bench gemm` compares).
//!
//! The arithmetic is matrixmultiply's FMA kernels' exactly, so results are unchanged bit for
//! bit: every element is a fused multiply-add chain over k in ascending order from +0, then
//! `C = C + chain` (beta 1) or `C = chain` (beta 0); a test compares the two bit for bit.

use std::cell::RefCell;

use super::operand::{product_shape, Operand, OperandMut};

/// Rows of C computed together: 8 AVX-512 registers of independent chains, enough to hide the
/// FMA latency.
const ROWS: usize = 128;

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
/// registers, 16 x 16 at a time, and a C whose columns are not contiguous is computed in a
/// scratch.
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
                Lines::Rows(unsafe { std::slice::from_raw_parts(a, len) }, rsa as usize)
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

/// [`Lines::product`] for A by rows, without vector intrinsics (the same chains).
fn product_rows_portable(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    /// Rows whose chains run side by side: one chain alone would wait on the FMA latency.
    const CHAINS: usize = 8;
    for j in 0..n {
        for i0 in (0..m).step_by(CHAINS) {
            let rows = (m - i0).min(CHAINS);
            let mut acc = [0f32; CHAINS];
            for kk in 0..k {
                let bv = b_at(kk, j);
                for (r, s) in acc[..rows].iter_mut().enumerate() {
                    *s = a[(i0 + r) * lda + kk].mul_add(bv, *s);
                }
            }
            for (y, &s) in c[j * ldc + i0..][..rows].iter_mut().zip(&acc) {
                *y = if accumulate { *y + s } else { s };
            }
        }
    }
}

/// [`Lines::product`] for A by rows on 16 rows at a time: each 16 x 16 block of A is loaded a row per
/// register and transposed in registers, so that lane r of register kk holds A[r][kk] for the
/// chains of 16 rows in one register, as in [`product_avx512`].
///
/// # Safety
/// The CPU must have AVX-512F, and the operands the extents [`Lines::product`] asserts.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn product_rows_avx512(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    use super::avx512::transpose_registers;
    use std::arch::x86_64::*;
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

/// [`Lines::product`] for A by columns, without vector intrinsics (the same chains).
fn product_portable(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    for j in 0..n {
        let c_col = &mut c[j * ldc..][..m];
        for (r0, c_rows) in (0..m).step_by(ROWS).zip(c_col.chunks_mut(ROWS)) {
            let mut acc = [0f32; ROWS];
            let acc = &mut acc[..c_rows.len()];
            for kk in 0..k {
                let bv = b_at(kk, j);
                let a_rows = &a[kk * lda + r0..][..acc.len()];
                for (s, &w) in acc.iter_mut().zip(a_rows) {
                    *s = w.mul_add(bv, *s);
                }
            }
            for (y, &s) in c_rows.iter_mut().zip(&*acc) {
                *y = if accumulate { *y + s } else { s };
            }
        }
    }
}

/// [`Lines::product`] for A by columns, with the chains of 128 rows in eight AVX-512 registers; only a last, partial
/// block of rows uses masks.
///
/// # Safety
/// The CPU must have AVX-512F, and the operands the extents [`Lines::product`] asserts.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn product_avx512(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    use std::arch::x86_64::*;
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

#[cfg(test)]
mod tests {
    use super::try_small;
    use crate::nn::gemm_testing::{layout, sgemm, values};
    use crate::nn::Strided;
    use rand::{RngExt, SeedableRng};

    /// Every product the kernel takes equals a scalar evaluation of its chains and
    /// matrixmultiply's FMA kernels bit for bit (and leaves the gaps between C's lines alone);
    /// a product it declines is left untouched.
    #[test]
    fn small_products_equal_matrixmultiply_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if !is_x86_feature_detected!("fma") {
            println!("no FMA: matrixmultiply rounds each product here, nothing to compare");
            return;
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let (mut taken, mut declined) = (0, 0);
        for case in 0..3000 {
            let m = rng.random_range(1..300);
            let k = if case % 3 == 0 {
                rng.random_range(1..300)
            } else {
                rng.random_range(1..40)
            };
            let n = if case % 2 == 0 {
                rng.random_range(1..20)
            } else {
                rng.random_range(1..90)
            };
            let (rsa, csa, la) = layout(&mut rng, m, k);
            let (rsb, csb, lb) = layout(&mut rng, k, n);
            let (rsc, csc, lc) = layout(&mut rng, m, n);
            let (a, b) = (values(&mut rng, la, false), values(&mut rng, lb, false));
            let beta = if rng.random_bool(0.5) { 1.0 } else { 0.0 };
            let c0 = values(&mut rng, lc, false);
            let (mut want, mut got) = (c0.clone(), c0.clone());
            sgemm(
                (m, k, n),
                &a,
                (rsa, csa),
                &b,
                (rsb, csb),
                beta,
                &mut want,
                (rsc, csc),
            );
            // SAFETY: the operands were allocated with these layouts.
            let took = unsafe {
                try_small(
                    1.0,
                    Strided::new(a.as_ptr(), (m, k), (rsa, csa)),
                    Strided::new(b.as_ptr(), (k, n), (rsb, csb)),
                    beta,
                    Strided::new(got.as_mut_ptr(), (m, n), (rsc, csc)),
                )
            };
            if took {
                taken += 1;
                let at = |i: usize, j: usize, rs: usize, cs: usize| i * rs + j * cs;
                let chains = |i: usize, j: usize| {
                    (0..k).fold(0f32, |s, kk| {
                        a[at(i, kk, rsa, csa)].mul_add(b[at(kk, j, rsb, csb)], s)
                    })
                };
                let mut reference = c0.clone();
                for i in 0..m {
                    for j in 0..n {
                        let y = &mut reference[at(i, j, rsc, csc)];
                        *y = if beta == 1.0 {
                            *y + chains(i, j)
                        } else {
                            chains(i, j)
                        };
                    }
                }
                let case = format!(
                    "{m}x{k}x{n}, A ({rsa},{csa}), B ({rsb},{csb}), C ({rsc},{csc}), beta {beta}"
                );
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&reference), bits(&got), "the chains, {case}");
                // matrixmultiply's AVX2 kernel computes edge tiles into a zeroed buffer,
                // fma(1, chain, +0), which turns a -0 chain (a negative product that
                // underflowed) into +0 before C is added; its AVX-512 kernel keeps the sign.
                #[cfg(target_arch = "x86_64")]
                let zero_sign_lost = !is_x86_feature_detected!("avx512f");
                #[cfg(not(target_arch = "x86_64"))]
                let zero_sign_lost = false;
                let agrees = |x: &f32, y: &f32| {
                    x.to_bits() == y.to_bits() || (zero_sign_lost && *x == 0.0 && *y == 0.0)
                };
                assert!(
                    want.iter().zip(&got).all(|(x, y)| agrees(x, y)),
                    "matrixmultiply, {case}"
                );
            } else {
                declined += 1;
                assert!(c0.iter().zip(&got).all(|(x, y)| x.to_bits() == y.to_bits()));
            }
        }
        assert!(
            taken > 500 && declined > 500,
            "taken {taken}, declined {declined}"
        );
    }

    /// The portable chains equal the AVX-512 ones bit for bit, gaps between C's columns kept,
    /// with A by columns and by rows.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn portable_products_equal_avx512_products() {
        if !is_x86_feature_detected!("avx512f") {
            println!("no AVX-512F: nothing to compare the portable product against");
            return;
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(8);
        for _ in 0..500 {
            let (m, k, n) = (
                rng.random_range(1..300),
                rng.random_range(1..70),
                rng.random_range(1..5),
            );
            let (lda, ldc) = (m + rng.random_range(0..3), m + rng.random_range(0..3));
            let a = values(&mut rng, (k - 1) * lda + m, false);
            let b = values(&mut rng, k * n, false);
            let c0 = values(&mut rng, (n - 1) * ldc + m, false);
            let accumulate = rng.random_bool(0.5);
            let (mut want, mut got) = (c0.clone(), c0);
            let b_at = |kk: usize, j: usize| b[j * k + kk];
            let dims = (m, n, ldc);
            super::product_portable(&a, lda, k, b_at, &mut want, dims, accumulate);
            // SAFETY: the CPU has AVX-512F.
            unsafe { super::product_avx512(&a, lda, k, b_at, &mut got, dims, accumulate) };
            let same = want
                .iter()
                .zip(&got)
                .all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same, "{m}x{k}x{n}");
            // The same chains with A given by rows (K up to 256 here).
            let k = rng.random_range(1..257);
            let lda = k + rng.random_range(0..3);
            let a = values(&mut rng, (m - 1) * lda + k, false);
            let b = values(&mut rng, k * n, false);
            let (mut want, mut got) = (want.clone(), want);
            let b_at = |kk: usize, j: usize| b[j * k + kk];
            super::product_rows_portable(&a, lda, k, b_at, &mut want, dims, accumulate);
            // SAFETY: the CPU has AVX-512F.
            unsafe { super::product_rows_avx512(&a, lda, k, b_at, &mut got, dims, accumulate) };
            let same = want
                .iter()
                .zip(&got)
                .all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same, "rows: {m}x{k}x{n}");
        }
    }

    /// The layers' small shapes are all taken: the K = 7 input layer forward, its weight
    /// gradient (N = 7), the 256 -> 1 head's weight and input gradients, both heads' forward
    /// (A with contiguous rows once transposed) and the 256 -> 2 head's weight gradient (a
    /// staged C).
    #[test]
    fn the_layers_small_shapes_are_taken() {
        let (a, b) = (vec![0.5f32; 256 * 64], vec![0.25f32; 256 * 64]);
        let mut c = vec![0f32; 256 * 64];
        // (m, k, n, A strides, B strides, C strides)
        let shapes = [
            (256, 7, 64, (1, 256), (1, 7), (1, 256)),
            (256, 64, 7, (1, 256), (7, 1), (1, 256)),
            (1, 64, 256, (1, 1), (256, 1), (1, 1)),
            (256, 1, 64, (1, 1), (1, 1), (1, 256)),
            (256, 2, 64, (2, 1), (1, 2), (1, 256)),
            (1, 256, 64, (1, 1), (1, 256), (1, 1)),
            (2, 256, 64, (1, 2), (1, 256), (1, 2)),
            (2, 64, 256, (1, 2), (256, 1), (1, 2)),
        ];
        for (m, k, n, sa, sb, sc) in shapes {
            // SAFETY: every operand fits in 256 x 64 elements.
            // SAFETY: the operands were allocated with these layouts.
            let took = unsafe {
                try_small(
                    1.0,
                    Strided::new(a.as_ptr(), (m, k), sa),
                    Strided::new(b.as_ptr(), (k, n), sb),
                    1.0,
                    Strided::new(c.as_mut_ptr(), (m, n), sc),
                )
            };
            assert!(took, "{m}x{k}x{n} declined");
        }
    }
}
