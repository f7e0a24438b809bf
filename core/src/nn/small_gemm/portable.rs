//! The small products without vector intrinsics: the same chains as the vector kernels, for
//! CPUs that have neither AVX-512 nor AVX2 with FMA (and as the reference the tests compare
//! them against).

/// Rows of C whose chains one pass over A's columns keeps.
const ROWS: usize = 128;

/// [`super::Lines::product`] for A by columns, without vector intrinsics (the same chains).
pub(super) fn product_portable(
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

/// [`super::Lines::product`] for A by rows, without vector intrinsics (the same chains).
pub(super) fn product_rows_portable(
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
