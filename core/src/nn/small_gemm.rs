//! Products with one small size (the K = 7 and K = 2 input layers, their weight gradients,
//! the 256 -> 1 head's gradients), computed directly: matrixmultiply packs both operands and
//! runs a 16 x 32 micro-kernel, which at these shapes spends most of its time in packing,
//! masked edge tiles and call overhead.
//!
//! The arithmetic is matrixmultiply's FMA kernels' exactly, so results are unchanged bit for
//! bit: every element is a fused multiply-add chain over k in ascending order from +0, then
//! `C = C + chain` (beta 1) or `C = chain` (beta 0); a test compares the two bit for bit.

use std::cell::RefCell;

/// Rows of C computed together: 8 AVX-512 registers of independent chains, enough to hide the
/// FMA latency.
const ROWS: usize = 128;

/// Largest K taken: matrixmultiply splits K into blocks of 256 and rounds C between them.
const MAX_K: usize = 256;

/// Largest K for which a strided A is first copied to a contiguous scratch.
const MAX_COPIED_K: usize = 8;

thread_local! {
    /// A copied or transposed A, and a staged C.
    static SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// `C = A B + beta C` for products with a small size, with alpha 1 and beta 0 or 1; returns
/// false (touching nothing) when the caller must use a general GEMM. A product is taken when,
/// in one of its two orientations (C or C^T = B^T A^T), C has at least 16 rows, either K < 32
/// or N < 16, and A's columns or rows are contiguous (or K <= 8). A with contiguous rows (the
/// heads' forward: 64 samples of 256 features times one or two weight rows) is transposed into
/// a scratch first, and a C whose columns are not contiguous is computed in a scratch.
///
/// # Safety
/// As [`super::Real::gemm_raw`].
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn try_small(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    (rsa, csa): (isize, isize),
    b: *const f32,
    (rsb, csb): (isize, isize),
    beta: f32,
    c: *mut f32,
    (rsc, csc): (isize, isize),
) -> bool {
    // SAFETY: forwarded from the caller; the second call views the same operands transposed,
    // C^T = B^T A^T (the same chains: one row of A times one column of B each), and runs only
    // when the first declined without touching anything.
    unsafe {
        try_small_oriented(
            m,
            k,
            n,
            alpha,
            a,
            (rsa, csa),
            b,
            (rsb, csb),
            beta,
            c,
            (rsc, csc),
        ) || try_small_oriented(
            n,
            k,
            m,
            alpha,
            b,
            (csb, rsb),
            a,
            (csa, rsa),
            beta,
            c,
            (csc, rsc),
        )
    }
}

/// How a product's A reaches the kernel, whose columns must be contiguous.
#[derive(Clone, Copy, PartialEq)]
enum ALayout {
    /// Contiguous columns, read in place.
    Columns,
    /// Contiguous rows, transposed into a scratch.
    Rows,
    /// Any other layout with K <= `MAX_COPIED_K`, copied element by element.
    Copied,
}

/// [`try_small`] in the given orientation only.
///
/// # Safety
/// As [`super::Real::gemm_raw`].
#[allow(clippy::too_many_arguments)]
unsafe fn try_small_oriented(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    (rsa, csa): (isize, isize),
    b: *const f32,
    (rsb, csb): (isize, isize),
    beta: f32,
    c: *mut f32,
    (rsc, csc): (isize, isize),
) -> bool {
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
        let (a_cols, lda): (&[f32], usize) = match a_layout {
            Some(ALayout::Columns) => {
                let len = (k - 1) * csa as usize + m;
                // SAFETY: A's k columns of m contiguous elements lie in these elements.
                (unsafe { std::slice::from_raw_parts(a, len) }, csa as usize)
            }
            Some(ALayout::Rows) => {
                let len = (m - 1) * rsa as usize + k;
                // SAFETY: A's m rows of k contiguous elements lie in these elements.
                let rows = unsafe { std::slice::from_raw_parts(a, len) };
                transpose_rows(rows, rsa as usize, m, k, scratch_a);
                (&scratch_a[..], m)
            }
            _ => {
                scratch_a.clear();
                for kk in 0..k {
                    for i in 0..m {
                        // SAFETY: element (i, kk) of the caller's A.
                        scratch_a.push(unsafe { *a.offset(i as isize * rsa + kk as isize * csa) });
                    }
                }
                (&scratch_a[..], m)
            }
        };
        // SAFETY: element (kk, j) of the caller's B.
        let b_at = |kk: usize, j: usize| unsafe { *b.offset(kk as isize * rsb + j as isize * csb) };
        if c_in_place {
            let c_len = (n - 1) * csc as usize + m;
            // SAFETY: C's n columns of m contiguous elements, not overlapping A or B.
            let c = unsafe { std::slice::from_raw_parts_mut(c, c_len) };
            product(a_cols, lda, k, b_at, c, (m, n, csc as usize), accumulate);
        } else {
            // SAFETY (both closures): element (i, j) of the caller's C, which nothing else
            // accesses meanwhile.
            let at = |i: usize, j: usize| unsafe { c.offset(i as isize * rsc + j as isize * csc) };
            scratch_c.clear();
            scratch_c.resize(m * n, 0.0);
            if accumulate {
                for (idx, v) in scratch_c.iter_mut().enumerate() {
                    *v = unsafe { *at(idx % m, idx / m) };
                }
            }
            product(a_cols, lda, k, b_at, scratch_c, (m, n, m), accumulate);
            for (idx, &v) in scratch_c.iter().enumerate() {
                unsafe { *at(idx % m, idx / m) = v };
            }
        }
    });
    true
}

/// Writes the `m x k` matrix whose row i is `rows[i * stride..][..k]` into `out` column-major
/// (column kk at `out[kk * m..]`).
fn transpose_rows(rows: &[f32], stride: usize, m: usize, k: usize, out: &mut Vec<f32>) {
    out.clear();
    out.resize(m * k, 0.0);
    let (mut i0, mut k0) = (0, 0);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F.
        unsafe { transpose_blocks_avx512(rows, stride, m, k, out) };
        (i0, k0) = (m / 16 * 16, k / 16 * 16);
    }
    // What the 16 x 16 blocks left: the last rows (every column) and the last columns.
    for i in 0..m {
        let from = if i < i0 { k0 } else { 0 };
        for kk in from..k {
            out[kk * m + i] = rows[i * stride + kk];
        }
    }
}

/// The whole 16 x 16 blocks of [`transpose_rows`].
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn transpose_blocks_avx512(
    rows: &[f32],
    stride: usize,
    m: usize,
    k: usize,
    out: &mut [f32],
) {
    use super::bf16gemm::{avx512_pack, Pairs};
    let (mut block, mut t): (Pairs, Pairs) = ([[0; 16]; 16], [[0; 16]; 16]);
    for i0 in (0..m / 16 * 16).step_by(16) {
        for k0 in (0..k / 16 * 16).step_by(16) {
            for (r, line) in block.iter_mut().enumerate() {
                let src = &rows[(i0 + r) * stride + k0..][..16];
                line.iter_mut().zip(src).for_each(|(d, s)| *d = s.to_bits());
            }
            // SAFETY: the CPU has AVX-512F.
            unsafe { avx512_pack::transpose(&block, &mut t) };
            for (kk, line) in t.iter().enumerate() {
                let dst = &mut out[(k0 + kk) * m + i0..][..16];
                dst.iter_mut()
                    .zip(line)
                    .for_each(|(d, &s)| *d = f32::from_bits(s));
            }
        }
    }
}

/// `C = A B (+ C)`: C is `m x n` with column j at `c[j * ldc..]`, A's column kk at
/// `a[kk * lda..]`, `b_at(kk, j)` the elements of B.
fn product(
    a: &[f32],
    lda: usize,
    k: usize,
    b_at: impl Fn(usize, usize) -> f32,
    c: &mut [f32],
    (m, n, ldc): (usize, usize, usize),
    accumulate: bool,
) {
    assert!((k - 1) * lda + m <= a.len() && (n - 1) * ldc + m <= c.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F; the operands' extents were asserted.
        return unsafe { product_avx512(a, lda, k, b_at, c, (m, n, ldc), accumulate) };
    }
    product_portable(a, lda, k, b_at, c, (m, n, ldc), accumulate)
}

/// [`product`] without vector intrinsics (the same chains).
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

/// [`product`] with the chains of 128 rows in eight AVX-512 registers; only a last, partial
/// block of rows uses masks.
///
/// # Safety
/// The CPU must have AVX-512F, and the operands the extents [`product`] asserts.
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
        // SAFETY (whole body): lanes outside the operands are masked off (MASKED) or absent.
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
    use rand::{Rng, RngExt, SeedableRng};

    /// A `rows x cols` operand at a random layout: column-major, row-major or transposed,
    /// with padding between lines.
    fn layout(rng: &mut impl Rng, rows: usize, cols: usize) -> (usize, usize, usize) {
        let pad = rng.random_range(0..3);
        if rng.random_bool(0.5) {
            (1, rows + pad, (rows + pad) * cols)
        } else {
            (cols + pad, 1, (cols + pad) * rows)
        }
    }

    fn values(rng: &mut impl Rng, len: usize) -> Vec<f32> {
        (0..len)
            .map(|_| match rng.random_range(0..10) {
                0 => 0.0,
                1 => -0.0,
                2 => rng.random_range(-1e-30..1e-30),
                _ => rng.random_range(-2.0..2.0),
            })
            .collect()
    }

    /// Every product the kernel takes equals matrixmultiply's FMA kernels bit for bit (and
    /// leaves the gaps between C's lines alone); a product it declines is left untouched.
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
            let (a, b) = (values(&mut rng, la), values(&mut rng, lb));
            let beta = if rng.random_bool(0.5) { 1.0 } else { 0.0 };
            let c0 = values(&mut rng, lc);
            let (mut want, mut got) = (c0.clone(), c0.clone());
            // SAFETY: the operands were allocated with these layouts.
            let took = unsafe {
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    rsa as isize,
                    csa as isize,
                    b.as_ptr(),
                    rsb as isize,
                    csb as isize,
                    beta,
                    want.as_mut_ptr(),
                    rsc as isize,
                    csc as isize,
                );
                try_small(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    (rsa as isize, csa as isize),
                    b.as_ptr(),
                    (rsb as isize, csb as isize),
                    beta,
                    got.as_mut_ptr(),
                    (rsc as isize, csc as isize),
                )
            };
            if took {
                taken += 1;
                let same = want
                    .iter()
                    .zip(&got)
                    .all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(
                    same,
                    "{m}x{k}x{n}, A ({rsa},{csa}), B ({rsb},{csb}), C ({rsc},{csc}), beta {beta}"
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

    /// The portable chains equal the AVX-512 ones bit for bit, gaps between C's columns kept.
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
            let a = values(&mut rng, (k - 1) * lda + m);
            let b = values(&mut rng, k * n);
            let c0 = values(&mut rng, (n - 1) * ldc + m);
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
            let took = unsafe {
                try_small(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    sa,
                    b.as_ptr(),
                    sb,
                    1.0,
                    c.as_mut_ptr(),
                    sc,
                )
            };
            assert!(took, "{m}x{k}x{n} declined");
        }
    }
}
