//! The AVX2 + FMA micro-kernel: one tile of C, [`WIDTH`] rows by up to [`NR`] columns, from a
//! panel block of A (one vector pair per k) and B read in place, one broadcast per element.
//!
//! 12 accumulators (16 rows x 6 columns in ymm registers) keep both FMA pipes of a Zen 3 core
//! busy through the FMA latency; per k the tile loads 2 vectors of A and broadcasts 6 values of
//! B, which the load ports take in fewer cycles than the 12 FMAs. B needs no packing: each
//! column is one sequential stream.
//!
//! The arithmetic is matrixmultiply's AVX2 FMA kernel's, element by element: a fused
//! multiply-add chain over the K block in ascending k from +0, then the epilogue of
//! [`Epilogue`].

use std::arch::x86_64::*;

use super::panels::WIDTH;

/// Most columns of C one tile computes.
pub(super) const NR: usize = 6;

/// How a tile's chains reach C, as matrixmultiply's AVX2 kernel and its edge tiles write them.
#[derive(Debug, Clone, Copy)]
pub(super) struct Epilogue {
    /// `C = C + t` (beta 1, or a K block after the first); otherwise `C = chain + (+0)`
    /// (matrixmultiply's `fma(1, chain, +0)`: a -0 chain becomes +0).
    pub accumulate: bool,
    /// First row (lane) of the tile inside matrixmultiply's edge tiles ([`WIDTH`] if none).
    /// There C is accumulated from a staging buffer that holds `chain + (+0)`, so `t` is that;
    /// in its full tiles `t` is the chain (`fma(1, chain, C)`).
    pub edge_row: usize,
    /// First column of the tile inside matrixmultiply's edge tiles (the tile's width if none).
    pub edge_col: usize,
}

/// C's tile: `rows` (<= [`WIDTH`]) contiguous rows of columns `c + j * ldc`, j < `COLS`, from
/// the panel block at `a` (`kc` rows of [`WIDTH`] values) and B's element (kk, j) at
/// `b + kk * rsb + j * csb`.
///
/// # Safety
/// The CPU must have AVX2 and FMA; `a` must hold `kc * WIDTH` values, B's `kc x COLS`
/// elements and C's tile must lie where the pointers and strides say, C not overlapping A or B.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn tile<const COLS: usize>(
    kc: usize,
    a: *const f32,
    (b, rsb, csb): (*const f32, isize, isize),
    (c, ldc): (*mut f32, usize),
    rows: usize,
    e: Epilogue,
) {
    let mut acc = [[_mm256_setzero_ps(); 2]; COLS];
    let offsets: [isize; COLS] = std::array::from_fn(|j| j as isize * csb);
    let (mut ap, mut bk) = (a, b);
    for _ in 0..kc {
        // SAFETY: row kk of the panel block and B's elements (kk, j), kk < kc, j < COLS.
        unsafe {
            let a0 = _mm256_loadu_ps(ap);
            let a1 = _mm256_loadu_ps(ap.add(8));
            for (s, &o) in acc.iter_mut().zip(&offsets) {
                let bv = _mm256_broadcast_ss(&*bk.offset(o));
                s[0] = _mm256_fmadd_ps(a0, bv, s[0]);
                s[1] = _mm256_fmadd_ps(a1, bv, s[1]);
            }
            ap = ap.add(WIDTH);
            bk = bk.wrapping_offset(rsb);
        }
    }
    let lanes = |from: usize, to: usize, h: usize| {
        let at = |l: usize| {
            let l = l + 8 * h;
            if from <= l && l < to {
                -1
            } else {
                0
            }
        };
        _mm256_setr_epi32(at(0), at(1), at(2), at(3), at(4), at(5), at(6), at(7))
    };
    let valid = [lanes(0, rows, 0), lanes(0, rows, 1)];
    let edge_rows = [
        _mm256_castsi256_ps(lanes(e.edge_row, WIDTH, 0)),
        _mm256_castsi256_ps(lanes(e.edge_row, WIDTH, 1)),
    ];
    let all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    let zero = _mm256_setzero_ps();
    for (j, s) in acc.iter().enumerate() {
        let column = c.wrapping_add(j * ldc);
        for h in 0..2 {
            let p = column.wrapping_add(8 * h);
            let plus_zero = _mm256_add_ps(s[h], zero);
            // SAFETY: rows below `rows` of column j lie in C; the others are masked off.
            unsafe {
                let v = if e.accumulate {
                    let edge = if j >= e.edge_col { all } else { edge_rows[h] };
                    let t = _mm256_blendv_ps(s[h], plus_zero, edge);
                    let old = if rows == WIDTH {
                        _mm256_loadu_ps(p)
                    } else {
                        _mm256_maskload_ps(p, valid[h])
                    };
                    _mm256_add_ps(old, t)
                } else {
                    plus_zero
                };
                if rows == WIDTH {
                    _mm256_storeu_ps(p, v)
                } else {
                    _mm256_maskstore_ps(p, valid[h], v)
                }
            }
        }
    }
}

/// [`tile`] for `cols` (1..=[`NR`]) columns.
///
/// # Safety
/// As [`tile`].
pub(super) unsafe fn tile_of(
    cols: usize,
    kc: usize,
    a: *const f32,
    b: (*const f32, isize, isize),
    c: (*mut f32, usize),
    rows: usize,
    e: Epilogue,
) {
    // SAFETY: forwarded from the caller.
    unsafe {
        match cols {
            6 => tile::<6>(kc, a, b, c, rows, e),
            5 => tile::<5>(kc, a, b, c, rows, e),
            4 => tile::<4>(kc, a, b, c, rows, e),
            3 => tile::<3>(kc, a, b, c, rows, e),
            2 => tile::<2>(kc, a, b, c, rows, e),
            1 => tile::<1>(kc, a, b, c, rows, e),
            _ => unreachable!("a tile has 1 to {NR} columns"),
        }
    }
}
