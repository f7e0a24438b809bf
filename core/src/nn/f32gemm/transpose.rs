//! Packing a matrix whose columns are contiguous (a weight W, for its W^T panels) into panel
//! rows: 8 x 8 blocks transposed in AVX2 registers, the rest element by element.

use std::ops::Range;

use super::panels::WIDTH;

/// Writes `line_r[lane0 + l] = src[r + (c0 + l) * cs]` into `panel` (row r at
/// `[r * WIDTH..]`) for r in `rows`, l < `lanes`.
pub(super) fn columns_into_lines(
    panel: &mut [f32],
    src: &[f32],
    cs: usize,
    (rows, c0, lanes, lane0): (Range<usize>, usize, usize, usize),
) {
    assert!(lane0 + lanes <= WIDTH && rows.end * WIDTH <= panel.len());
    assert!(lanes == 0 || rows.is_empty() || (c0 + lanes - 1) * cs + rows.end <= src.len());
    let mut r = rows.start;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        let blocks = (rows.end - r) / 8;
        for l in (0..lanes / 8 * 8).step_by(8) {
            for b in 0..blocks {
                let r0 = r + 8 * b;
                // SAFETY: the CPU has AVX2; the block's 8 columns of 8 rows lie in `src`, its
                // 8 lines of 8 lanes in `panel` (both asserted above).
                unsafe {
                    block_avx2(
                        src.as_ptr().add((c0 + l) * cs + r0),
                        cs,
                        panel.as_mut_ptr().add(r0 * WIDTH + lane0 + l),
                    )
                }
            }
        }
        // Lanes left over go below; rows left over too.
        let done = lanes / 8 * 8;
        for rr in r..r + 8 * blocks {
            for l in done..lanes {
                panel[rr * WIDTH + lane0 + l] = src[(c0 + l) * cs + rr];
            }
        }
        r += 8 * blocks;
    }
    for rr in r..rows.end {
        for l in 0..lanes {
            panel[rr * WIDTH + lane0 + l] = src[(c0 + l) * cs + rr];
        }
    }
}

/// One 8 x 8 block: 8 contiguous values of each of 8 columns (`cs` apart) at `src` into 8
/// lines (`WIDTH` apart) of 8 values at `dst`.
///
/// # Safety
/// The CPU must have AVX2; the block must lie in the buffers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn block_avx2(src: *const f32, cs: usize, dst: *mut f32) {
    use std::arch::x86_64::*;
    // SAFETY: (the whole body) the 8 x 8 block lies in the buffers (the caller's contract).
    unsafe {
        let c: [__m256; 8] = std::array::from_fn(|j| _mm256_loadu_ps(src.add(j * cs)));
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
            _mm256_storeu_ps(dst.add(i * WIDTH), v);
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn columns_become_lines() {
        let (k, n, cs) = (29, 21, 31);
        let src: Vec<f32> = (0..n * cs).map(|v| v as f32).collect();
        for (lane0, lanes, c0) in [(0, 16, 0), (3, 13, 5), (0, 8, 13), (2, 9, 1)] {
            let mut panel = vec![-1f32; k * super::WIDTH];
            super::columns_into_lines(&mut panel, &src, cs, (2..k, c0, lanes, lane0));
            for r in 0..k {
                for l in 0..super::WIDTH {
                    let want = if r >= 2 && (lane0..lane0 + lanes).contains(&l) {
                        src[(c0 + l - lane0) * cs + r]
                    } else {
                        -1.0
                    };
                    assert_eq!(panel[r * super::WIDTH + l], want, "({r}, {l})");
                }
            }
        }
    }
}
