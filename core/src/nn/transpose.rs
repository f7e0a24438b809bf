//! Transposing a matrix whose columns are contiguous into rows (a weight W into its W^T
//! panels, a small product's A by rows into columns): 8 x 8 blocks transposed in AVX2
//! registers, the rest element by element.

use std::ops::Range;

/// Writes `dst[r * ldd + c] = src[r + c * lds]` for r in `rows`, c < `cols`: row r of the
/// result is the r-th element of each of the `cols` columns of the source.
pub(crate) fn columns_into_rows(
    dst: &mut [f32],
    ldd: usize,
    src: &[f32],
    lds: usize,
    (rows, cols): (Range<usize>, usize),
) {
    if rows.is_empty() || cols == 0 {
        return;
    }
    assert!((rows.end - 1) * ldd + cols <= dst.len());
    assert!((cols - 1) * lds + rows.end <= src.len());
    let mut r = rows.start;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        let blocks = (rows.end - r) / 8;
        for c0 in (0..cols / 8 * 8).step_by(8) {
            for b in 0..blocks {
                let r0 = r + 8 * b;
                // SAFETY: the CPU has AVX2; the block's 8 columns of 8 rows lie in `src`, its
                // 8 rows of 8 values in `dst` (both asserted above).
                unsafe {
                    block_avx2(
                        src.as_ptr().add(c0 * lds + r0),
                        lds,
                        dst.as_mut_ptr().add(r0 * ldd + c0),
                        ldd,
                    )
                }
            }
        }
        // Columns left over go below; rows left over too.
        let done = cols / 8 * 8;
        for rr in r..r + 8 * blocks {
            for c in done..cols {
                dst[rr * ldd + c] = src[c * lds + rr];
            }
        }
        r += 8 * blocks;
    }
    for rr in r..rows.end {
        for c in 0..cols {
            dst[rr * ldd + c] = src[c * lds + rr];
        }
    }
}

/// One 8 x 8 block: 8 contiguous values of each of 8 columns (`lds` apart) at `src` into 8
/// rows (`ldd` apart) of 8 values at `dst`.
///
/// # Safety
/// The CPU must have AVX2; the block must lie in the buffers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn block_avx2(src: *const f32, lds: usize, dst: *mut f32, ldd: usize) {
    use std::arch::x86_64::*;
    // SAFETY: (the whole body) the 8 x 8 block lies in the buffers (the caller's contract).
    unsafe {
        let c: [__m256; 8] = std::array::from_fn(|j| _mm256_loadu_ps(src.add(j * lds)));
        let t0 = _mm256_unpacklo_ps(c[0], c[1]);
        let t1 = _mm256_unpackhi_ps(c[0], c[1]);
        let t2 = _mm256_unpacklo_ps(c[2], c[3]);
        let t3 = _mm256_unpackhi_ps(c[2], c[3]);
        let t4 = _mm256_unpacklo_ps(c[4], c[5]);
        let t5 = _mm256_unpackhi_ps(c[4], c[5]);
        let t6 = _mm256_unpacklo_ps(c[6], c[7]);
        let t7 = _mm256_unpackhi_ps(c[6], c[7]);
        let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
        let u1 = _mm256_shuffle_ps::<0xee>(t0, t2);
        let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
        let u3 = _mm256_shuffle_ps::<0xee>(t1, t3);
        let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
        let u5 = _mm256_shuffle_ps::<0xee>(t4, t6);
        let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
        let u7 = _mm256_shuffle_ps::<0xee>(t5, t7);
        let rows = [
            _mm256_permute2f128_ps::<0x20>(u0, u4),
            _mm256_permute2f128_ps::<0x20>(u1, u5),
            _mm256_permute2f128_ps::<0x20>(u2, u6),
            _mm256_permute2f128_ps::<0x20>(u3, u7),
            _mm256_permute2f128_ps::<0x31>(u0, u4),
            _mm256_permute2f128_ps::<0x31>(u1, u5),
            _mm256_permute2f128_ps::<0x31>(u2, u6),
            _mm256_permute2f128_ps::<0x31>(u3, u7),
        ];
        for (i, v) in rows.into_iter().enumerate() {
            _mm256_storeu_ps(dst.add(i * ldd), v);
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn columns_become_rows() {
        let (k, n, lds) = (29, 21, 31);
        let src: Vec<f32> = (0..n * lds).map(|v| v as f32).collect();
        for (ldd, c0, cols, first) in [(16, 0, 16, 2), (16, 5, 13, 0), (21, 13, 8, 3), (9, 1, 9, 2)]
        {
            let mut dst = vec![-1f32; k * ldd];
            let from = &src[c0 * lds..];
            super::columns_into_rows(&mut dst, ldd, from, lds, (first..k, cols));
            for r in 0..k {
                for c in 0..ldd {
                    let want = if r >= first && c < cols {
                        src[(c0 + c) * lds + r]
                    } else {
                        -1.0
                    };
                    assert_eq!(dst[r * ldd + c], want, "({r}, {c}), ldd {ldd}");
                }
            }
        }
    }
}
