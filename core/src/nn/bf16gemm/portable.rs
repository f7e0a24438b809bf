//! The portable kernel: per 16x16 block of C and K chunk, a vectorised plain
//! FMA evaluation of the chunk sums, exact-model recomputation of the elements
//! whose grains allow FTZ/NaN effects, then the f32 accumulation into C.

use super::{model, unpair, PackedA, PackedB, Tile, GRAIN_FAST_MIN};
use std::cell::Cell;

type Block = [[f32; 16]; 16];

/// A tile's values as f32: its even-k values (`.0[0]`) and its odd-k values
/// (`.0[1]`), each laid out as the tile's pairs are.
#[repr(C, align(64))]
#[derive(Clone, Copy)]
struct Wide([Block; 2]);

impl Wide {
    const ZERO: Wide = Wide([[[0.0; 16]; 16]; 2]);

    /// Widening is a shift (even k) or a mask (odd k), exact; it vectorises.
    #[inline(always)]
    fn fill(&mut self, tile: &Tile) {
        for r in 0..16 {
            for x in 0..16 {
                (self.0[0][r][x], self.0[1][r][x]) = unpair(tile.0[r][x]);
            }
        }
    }
}

thread_local! {
    /// The widened tiles of the product being computed, kept between products
    /// so that none allocates.
    static WIDE: Cell<Vec<Wide>> = const { Cell::new(Vec::new()) };
}

/// Chunk sums t[r][c] = e + o of one A tile and one B tile (widened), by plain
/// fused FMAs in the model's order; exact for inputs without FTZ/NaN effects.
trait Chunk {
    /// # Safety
    /// The implementation's CPU features must be present.
    unsafe fn sums(a: &Wide, b: &Wide, t: &mut Block);

    /// acc = acc + t elementwise, as `model::add`.
    ///
    /// # Safety
    /// The implementation's CPU features must be present.
    #[inline(always)]
    unsafe fn add(acc: &mut Block, t: &Block) {
        for (ar, tr) in acc.iter_mut().zip(t) {
            for (x, &y) in ar.iter_mut().zip(tr) {
                *x = model::add(*x, y);
            }
        }
    }
}

struct Generic;

impl Chunk for Generic {
    #[inline(always)]
    unsafe fn sums(a: &Wide, b: &Wide, t: &mut Block) {
        let ([ae, ao], [be, bo]) = (&a.0, &b.0);
        for (r, tr) in t.iter_mut().enumerate() {
            let mut e = [0f32; 16];
            let mut o = [0f32; 16];
            for p in 0..16 {
                for c in 0..16 {
                    e[c] = ae[r][p].mul_add(be[p][c], e[c]);
                    o[c] = ao[r][p].mul_add(bo[p][c], o[c]);
                }
            }
            for c in 0..16 {
                let s = e[c] + o[c];
                // Only inf - inf gives NaN here; use Intel's default NaN on any target.
                tr[c] = if s.is_nan() { model::DEFAULT_NAN } else { s };
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
struct Avx512;

#[cfg(target_arch = "x86_64")]
impl Chunk for Avx512 {
    #[inline(always)]
    unsafe fn sums(a: &Wide, b: &Wide, t: &mut Block) {
        sums_avx512(a, b, t)
    }

    #[inline(always)]
    unsafe fn add(acc: &mut Block, t: &Block) {
        add_avx512(acc, t)
    }
}

/// AVX-512 version of `model::add` over a block. Operands are quiet, and
/// x86 already gives the default NaN for inf - inf.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn add_avx512(acc: &mut Block, t: &Block) {
    use std::arch::x86_64::*;
    let sign = _mm512_set1_ps(-0.0);
    for (ar, tr) in acc.iter_mut().zip(t) {
        let (x, y) = (_mm512_loadu_ps(ar.as_ptr()), _mm512_loadu_ps(tr.as_ptr()));
        let s = _mm512_add_ps(x, y);
        let s = _mm512_mask_mov_ps(s, _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(y, y), y);
        let s = _mm512_mask_mov_ps(s, _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(x, x), x);
        // FTZ: subnormal results (fpclass 0x20) keep only their sign
        let s = _mm512_mask_and_ps(s, _mm512_fpclass_ps_mask::<0x20>(s), s, sign);
        _mm512_storeu_ps(ar.as_mut_ptr(), s);
    }
}

/// AVX-512 version of [`Generic::sums`]: 16 columns per register, 8 rows
/// (16 independent FMA chains) at a time to cover the FMA latency.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn sums_avx512(a: &Wide, b: &Wide, t: &mut Block) {
    use std::arch::x86_64::*;
    let ([ae, ao], [be, bo]) = (&a.0, &b.0);
    let mut b_even = [_mm512_setzero_ps(); 16];
    let mut b_odd = [_mm512_setzero_ps(); 16];
    for p in 0..16 {
        b_even[p] = _mm512_loadu_ps(be[p].as_ptr());
        b_odd[p] = _mm512_loadu_ps(bo[p].as_ptr());
    }
    for g in 0..2 {
        let mut e = [_mm512_setzero_ps(); 8];
        let mut o = [_mm512_setzero_ps(); 8];
        for p in 0..16 {
            for r in 0..8 {
                e[r] = _mm512_fmadd_ps(_mm512_set1_ps(ae[g * 8 + r][p]), b_even[p], e[r]);
                o[r] = _mm512_fmadd_ps(_mm512_set1_ps(ao[g * 8 + r][p]), b_odd[p], o[r]);
            }
        }
        for r in 0..8 {
            // x86 gives the default NaN 0xFFC00000 for inf - inf already.
            _mm512_storeu_ps(t[g * 8 + r].as_mut_ptr(), _mm512_add_ps(e[r], o[r]));
        }
    }
}

#[cfg(target_arch = "x86_64")]
struct Avx2;

#[cfg(target_arch = "x86_64")]
impl Chunk for Avx2 {
    #[inline(always)]
    unsafe fn sums(a: &Wide, b: &Wide, t: &mut Block) {
        sums_avx2(a, b, t)
    }

    #[inline(always)]
    unsafe fn add(acc: &mut Block, t: &Block) {
        add_avx2(acc, t)
    }
}

/// AVX2 version of `model::add` over a block (see [`add_avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn add_avx2(acc: &mut Block, t: &Block) {
    use std::arch::x86_64::*;
    let sign = _mm256_set1_ps(-0.0);
    let min_normal = _mm256_set1_ps(f32::MIN_POSITIVE);
    for (ar, tr) in acc.iter_mut().zip(t) {
        for h in [0, 8] {
            let x = _mm256_loadu_ps(ar.as_ptr().add(h));
            let y = _mm256_loadu_ps(tr.as_ptr().add(h));
            let s = _mm256_add_ps(x, y);
            let s = _mm256_blendv_ps(s, y, _mm256_cmp_ps::<_CMP_UNORD_Q>(y, y));
            let s = _mm256_blendv_ps(s, x, _mm256_cmp_ps::<_CMP_UNORD_Q>(x, x));
            // FTZ: |s| < 2^-126 keeps only its sign (zeros are unchanged)
            let tiny = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_andnot_ps(sign, s), min_normal);
            let s = _mm256_blendv_ps(s, _mm256_and_ps(s, sign), tiny);
            _mm256_storeu_ps(ar.as_mut_ptr().add(h), s);
        }
    }
}

/// AVX2 version of [`Generic::sums`]: 16 columns in two registers, two rows
/// (eight independent FMA chains) at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn sums_avx2(a: &Wide, b: &Wide, t: &mut Block) {
    use std::arch::x86_64::*;
    let ([ae, ao], [be, bo]) = (&a.0, &b.0);
    for r in (0..16).step_by(2) {
        // [row][half] accumulators of the even and of the odd chain
        let mut e = [[_mm256_setzero_ps(); 2]; 2];
        let mut o = [[_mm256_setzero_ps(); 2]; 2];
        for p in 0..16 {
            let b_even = [
                _mm256_loadu_ps(be[p].as_ptr()),
                _mm256_loadu_ps(be[p].as_ptr().add(8)),
            ];
            let b_odd = [
                _mm256_loadu_ps(bo[p].as_ptr()),
                _mm256_loadu_ps(bo[p].as_ptr().add(8)),
            ];
            for d in 0..2 {
                let a_even = _mm256_set1_ps(ae[r + d][p]);
                let a_odd = _mm256_set1_ps(ao[r + d][p]);
                for h in 0..2 {
                    e[d][h] = _mm256_fmadd_ps(a_even, b_even[h], e[d][h]);
                    o[d][h] = _mm256_fmadd_ps(a_odd, b_odd[h], o[d][h]);
                }
            }
        }
        for d in 0..2 {
            for h in 0..2 {
                // x86 gives the default NaN 0xFFC00000 for inf - inf already.
                let s = _mm256_add_ps(e[d][h], o[d][h]);
                _mm256_storeu_ps(t[r + d].as_mut_ptr().add(8 * h), s);
            }
        }
    }
}

#[inline(always)]
unsafe fn gemm_body<K: Chunk>(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) {
    let kt = a.kt;
    // Every tile is widened once per product: all of A first (at most a few
    // hundred KiB for the learner's shapes), then B one column block at a time.
    // Widening per chunk product instead cost a fifth of the kernel's time.
    let mut wide = WIDE.take();
    let need = a.tiles.len() + kt;
    if wide.len() < need {
        wide.resize(need, Wide::ZERO);
    }
    let (wide_a, wide_b) = wide.split_at_mut(a.tiles.len());
    for (w, tile) in wide_a.iter_mut().zip(&a.tiles) {
        w.fill(tile);
    }
    for j in 0..b.nt {
        let cols = (b.n - j * 16).min(16);
        for (w, tile) in wide_b.iter_mut().zip(&b.tiles[j * kt..(j + 1) * kt]) {
            w.fill(tile);
        }
        for i in 0..a.mt {
            let rows = (a.m - i * 16).min(16);
            let c0 = i * 16 * rsc + j * 16 * csc;
            let mut acc: Block = [[0.0; 16]; 16];
            if accumulate {
                for (r, ar) in acc.iter_mut().enumerate().take(rows) {
                    let src = c0 + r * rsc;
                    if csc == 1 {
                        // contiguous: vectorises
                        for (x, &y) in ar[..cols].iter_mut().zip(&c[src..src + cols]) {
                            *x = model::load_c(y);
                        }
                    } else {
                        for (col, x) in ar[..cols].iter_mut().enumerate() {
                            *x = model::load_c(c[src + col * csc]);
                        }
                    }
                }
            }
            let mut t: Block = [[0.0; 16]; 16];
            for q in 0..kt {
                K::sums(&wide_a[i * kt + q], &wide_b[q], &mut t);
                if a.tile_grain[i * kt + q] + b.tile_grain[j * kt + q] < GRAIN_FAST_MIN {
                    let (at, bt) = (&a.tiles[i * kt + q], &b.tiles[j * kt + q]);
                    for (r, tr) in t.iter_mut().enumerate().take(rows) {
                        let ga = a.grain[(i * 16 + r) * kt + q];
                        for (col, x) in tr.iter_mut().enumerate().take(cols) {
                            if ga + b.grain[(j * 16 + col) * kt + q] < GRAIN_FAST_MIN {
                                *x = model::chunk_element(at, r, bt, col);
                            }
                        }
                    }
                }
                K::add(&mut acc, &t);
            }
            for (r, ar) in acc.iter().enumerate().take(rows) {
                let dst = c0 + r * rsc;
                if csc == 1 {
                    c[dst..dst + cols].copy_from_slice(&ar[..cols]);
                } else {
                    for (col, &x) in ar[..cols].iter().enumerate() {
                        c[dst + col * csc] = x;
                    }
                }
            }
        }
    }
    WIDE.set(wide);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
pub unsafe fn gemm_avx512(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) {
    gemm_body::<Avx512>(a, b, c, rsc, csc, accumulate)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn gemm_avx2(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) {
    gemm_body::<Avx2>(a, b, c, rsc, csc, accumulate)
}

pub fn gemm_generic(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) {
    // SAFETY: `Generic` needs no CPU feature.
    unsafe { gemm_body::<Generic>(a, b, c, rsc, csc, accumulate) }
}
