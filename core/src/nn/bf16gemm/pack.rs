//! Packing primitives and the exponent bookkeeping (grains) of the portable kernel's fast
//! path, shared by both operands.

// Exponent bookkeeping for the fast portable path. For every packed row of A
// (resp. column of B) and K chunk we keep `grain`: every nonzero value of that
// run is an integer multiple of 2^grain (biased exponent - 134, i.e. the weight
// of the lowest significand bit of its smallest nonzero value). If
// grain_a + grain_b >= -126, every product and every partial sum of the chunk
// is a multiple of 2^-126, so it is zero or normal: DAZ/FTZ can never trigger
// and a plain fused-FMA evaluation is bit-exact. Otherwise that output element
// is recomputed with the exact scalar model.
/// Grain of a run without nonzero values (products are all zero).
pub(super) const GRAIN_ZERO: i16 = 1000;
/// Grain of a run holding an infinity or NaN (always takes the exact path).
pub(super) const GRAIN_NONFINITE: i16 = -10_000;
/// Smallest grain sum for which the fast path is exact (2^-126 = MIN_POSITIVE).
pub(super) const GRAIN_FAST_MIN: i16 = -126;

/// bf16 bits as stored in a packed operand: f32 zeros and subnormals become
/// signed zeros (the hardware reads subnormal operands as zero anyway, and a
/// normal f32 never rounds to a bf16 subnormal), everything else as
/// [`bf16_from_f32`]. This is exactly VCVTNE2PS2BF16, which the AVX-512
/// packing path uses. Branch-free so that the portable path vectorises.
#[inline(always)]
pub(super) fn pack_value(x: f32) -> u32 {
    let bits = x.to_bits();
    let rounded = (bits + 0x7fff + ((bits >> 16) & 1)) >> 16;
    let h = if bits & 0x7fff_ffff > 0x7f80_0000 {
        (bits >> 16) | 0x40
    } else {
        rounded
    };
    if bits & 0x7f80_0000 == 0 {
        (bits >> 16) & 0x8000
    } else {
        h
    }
}

#[inline(always)]
pub(super) fn pair(even: f32, odd: f32) -> u32 {
    pack_value(even) | pack_value(odd) << 16
}

/// Per-value key whose minimum over a run determines its grain:
/// zero -> 0x1ff (ignored), inf/NaN -> 0, otherwise the biased exponent.
#[inline(always)]
pub(super) fn grain_key(h: u32) -> u32 {
    let e = (h >> 7) & 0xff;
    if e == 0 {
        0x1ff
    } else if e == 0xff {
        0
    } else {
        e
    }
}

#[inline(always)]
pub(super) fn pair_key(w: u32) -> u32 {
    grain_key(w & 0xffff).min(grain_key(w >> 16))
}

pub(super) fn grain_of_key(key: u32) -> i16 {
    match key {
        0x1ff => GRAIN_ZERO,
        0 => GRAIN_NONFINITE,
        e => e as i16 - 134,
    }
}

/// Calls `f` with `len` <= L elements of `src` from `start` with stride
/// `step`, zero-padded to L; a full contiguous run is passed in place.
#[inline(always)]
pub(super) fn with_run<const L: usize, R>(
    src: &[f32],
    start: usize,
    len: usize,
    step: usize,
    f: impl FnOnce(&[f32; L]) -> R,
) -> R {
    if step == 1 && len == L {
        return f(src[start..start + L].try_into().unwrap());
    }
    let mut out = [0f32; L];
    if step == 1 && len > 0 {
        out[..len].copy_from_slice(&src[start..start + len]);
    } else {
        for (t, o) in out[..len].iter_mut().enumerate() {
            *o = src[start + t * step];
        }
    }
    f(&out)
}

/// A 16 x 16 block of dwords (bf16 pairs, or f32 bits).
pub(crate) type Pairs = [[u32; 16]; 16];

/// Packing primitives, portable or AVX-512 (identical results). A source run
/// is either 32 consecutive k of one row of A / column of B, or 16 rows of A /
/// columns of B at one k. All are unsafe only because the implementation's
/// CPU features must be present.
pub(super) trait PackOps {
    /// 16 pairs from 32 consecutive k.
    unsafe fn along(x: &[f32; 32], out: &mut [u32; 16]);
    /// 16 pairs from 16 values at an even k and the 16 at the next k.
    unsafe fn across(even: &[f32; 16], odd: &[f32; 16], out: &mut [u32; 16]);
    /// out[i][j] = t[j][i].
    unsafe fn transpose(t: &Pairs, out: &mut Pairs);
    /// Minimum `pair_key` of each row.
    unsafe fn row_keys(t: &Pairs) -> [u32; 16];
    /// Minimum `pair_key` of each column.
    unsafe fn col_keys(t: &Pairs) -> [u32; 16];
}

pub(super) struct PortablePack;

impl PackOps for PortablePack {
    #[inline(always)]
    unsafe fn along(x: &[f32; 32], out: &mut [u32; 16]) {
        for (p, o) in out.iter_mut().enumerate() {
            *o = pair(x[2 * p], x[2 * p + 1]);
        }
    }

    #[inline(always)]
    unsafe fn across(even: &[f32; 16], odd: &[f32; 16], out: &mut [u32; 16]) {
        for ((o, &e), &d) in out.iter_mut().zip(even).zip(odd) {
            *o = pair(e, d);
        }
    }

    #[inline(always)]
    unsafe fn transpose(t: &Pairs, out: &mut Pairs) {
        for (i, row) in out.iter_mut().enumerate() {
            for (j, o) in row.iter_mut().enumerate() {
                *o = t[j][i];
            }
        }
    }

    #[inline(always)]
    unsafe fn row_keys(t: &Pairs) -> [u32; 16] {
        let mut keys = [0x1ff; 16];
        for (key, row) in keys.iter_mut().zip(t) {
            *key = row.iter().map(|&w| pair_key(w)).fold(0x1ff, u32::min);
        }
        keys
    }

    #[inline(always)]
    unsafe fn col_keys(t: &Pairs) -> [u32; 16] {
        let mut keys = [0x1ff; 16];
        for row in t {
            for (key, &w) in keys.iter_mut().zip(row) {
                *key = (*key).min(pair_key(w));
            }
        }
        keys
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) struct Avx512Pack;

#[cfg(target_arch = "x86_64")]
pub(super) mod avx512_pack {
    pub(crate) use crate::nn::avx512::{load, store, transpose};
    use std::arch::x86_64::*;

    /// bf16 of `lo` in lanes 0..16 and of `hi` in lanes 16..32.
    #[inline(always)]
    pub unsafe fn cvt(lo: &[f32; 16], hi: &[f32; 16]) -> __m512i {
        let v = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(hi.as_ptr()), _mm512_loadu_ps(lo.as_ptr()));
        std::mem::transmute::<__m512bh, __m512i>(v)
    }

    /// `pair_key` of each lane.
    #[inline(always)]
    pub unsafe fn pair_keys(v: __m512i) -> __m512i {
        let e = _mm512_and_si512(_mm512_srli_epi16::<7>(v), _mm512_set1_epi16(0xff));
        let key = _mm512_mask_mov_epi16(
            e,
            _mm512_cmpeq_epi16_mask(e, _mm512_setzero_si512()),
            _mm512_set1_epi16(0x1ff),
        );
        let key = _mm512_mask_mov_epi16(
            key,
            _mm512_cmpeq_epi16_mask(e, _mm512_set1_epi16(0xff)),
            _mm512_setzero_si512(),
        );
        _mm512_min_epu32(
            _mm512_and_si512(key, _mm512_set1_epi32(0xffff)),
            _mm512_srli_epi32::<16>(key),
        )
    }
}

#[cfg(target_arch = "x86_64")]
impl PackOps for Avx512Pack {
    #[inline(always)]
    unsafe fn along(x: &[f32; 32], out: &mut [u32; 16]) {
        let (lo, hi) = x.split_at(16);
        avx512_pack::store(
            out,
            avx512_pack::cvt(lo.try_into().unwrap(), hi.try_into().unwrap()),
        );
    }

    #[inline(always)]
    unsafe fn across(even: &[f32; 16], odd: &[f32; 16], out: &mut [u32; 16]) {
        use std::arch::x86_64::*;
        // lanes 0..16 even, 16..32 odd -> interleave
        let idx = _mm512_set_epi16(
            31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6, 21, 5, 20,
            4, 19, 3, 18, 2, 17, 1, 16, 0,
        );
        avx512_pack::store(
            out,
            _mm512_permutexvar_epi16(idx, avx512_pack::cvt(even, odd)),
        );
    }

    #[inline(always)]
    unsafe fn transpose(t: &Pairs, out: &mut Pairs) {
        avx512_pack::transpose(t, out)
    }

    #[inline(always)]
    unsafe fn row_keys(t: &Pairs) -> [u32; 16] {
        let mut tt = [[0; 16]; 16];
        avx512_pack::transpose(t, &mut tt);
        Self::col_keys(&tt)
    }

    #[inline(always)]
    unsafe fn col_keys(t: &Pairs) -> [u32; 16] {
        use std::arch::x86_64::*;
        let mut acc = _mm512_set1_epi32(0x1ff);
        for row in t {
            acc = _mm512_min_epu32(acc, avx512_pack::pair_keys(avx512_pack::load(row)));
        }
        let mut keys = [0; 16];
        avx512_pack::store(&mut keys, acc);
        keys
    }
}

/// The shared body of both operands' `repack`.
pub(super) trait Packable: Clone {
    /// # Safety
    /// The CPU features of `P` must be present.
    unsafe fn fill<P: PackOps>(&mut self, src: &[f32], rs: usize, cs: usize, part: Part);

    /// The minimum key of each of tile `t`'s 16 lines (rows of A, columns of B), with its
    /// per-line grain and its tile grain to store into.
    ///
    /// # Safety
    /// The CPU features of `P` must be present.
    unsafe fn tile_keys<P: PackOps>(&mut self, t: usize) -> ([u32; 16], GrainSlots<'_>);

    /// Whether the grain is filled in.
    fn has_grain(&self) -> bool;

    /// Marks the grain as filled in.
    fn mark_grain(&mut self);

    /// Number of tiles.
    fn tile_count(&self) -> usize;

    /// Fills in the grain of tile `t` from its packed values.
    ///
    /// # Safety
    /// The CPU features of `P` must be present.
    #[inline(always)]
    unsafe fn set_grain<P: PackOps>(&mut self, t: usize) {
        // SAFETY: forwarded from the caller.
        let (keys, slots) = unsafe { self.tile_keys::<P>(t) };
        let mut tile_min = GRAIN_ZERO;
        for (l, &key) in keys.iter().enumerate() {
            let g = grain_of_key(key);
            slots.lines[l * slots.stride] = g;
            tile_min = tile_min.min(g);
        }
        *slots.tile = tile_min;
    }

    /// This operand with its grain filled in (a copy if it was packed without).
    fn grained(&self) -> std::borrow::Cow<'_, Self> {
        if self.has_grain() {
            return std::borrow::Cow::Borrowed(self);
        }
        let mut p = self.clone();
        p.mark_grain();
        for t in 0..p.tile_count() {
            // SAFETY: the portable primitives need no CPU feature.
            unsafe { p.set_grain::<PortablePack>(t) };
        }
        std::borrow::Cow::Owned(p)
    }
}

/// Where one tile's grain goes: its 16 lines' entries (`stride` apart) and its minimum.
pub(super) struct GrainSlots<'a> {
    pub(super) lines: &'a mut [i16],
    pub(super) stride: usize,
    pub(super) tile: &'a mut i16,
}

/// Which tiles to (re)pack: blocks of 16 lines (rows of A, columns of B) and K chunks of 32.
#[derive(Debug, Clone)]
pub(super) struct Part {
    pub(super) lines: std::ops::Range<usize>,
    pub(super) chunks: std::ops::Range<usize>,
}

/// `fill` with the AVX-512 primitives where the CPU has them, else portable.
pub(super) fn fill_dispatch<T: Packable>(p: &mut T, src: &[f32], rs: usize, cs: usize, part: Part) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
        unsafe fn fast<T: Packable>(p: &mut T, src: &[f32], rs: usize, cs: usize, part: Part) {
            p.fill::<Avx512Pack>(src, rs, cs, part)
        }
        if is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512bw")
            && is_x86_feature_detected!("avx512bf16")
        {
            // SAFETY: the CPU has the features `fast` is compiled for.
            return unsafe { fast(p, src, rs, cs, part) };
        }
    }
    // SAFETY: the portable primitives need no CPU feature.
    unsafe { p.fill::<PortablePack>(src, rs, cs, part) }
}

/// Panics unless every element (i, j), i < rows, j < cols, at i*rs + j*cs is in `len`.
pub(super) fn check_operand(rows: usize, cols: usize, len: usize, rs: usize, cs: usize) {
    if rows == 0 || cols == 0 {
        return;
    }
    let last = (rows - 1)
        .checked_mul(rs)
        .and_then(|r| (cols - 1).checked_mul(cs).and_then(|c| r.checked_add(c)));
    assert!(
        matches!(last, Some(l) if l < len),
        "operand of {rows}x{cols} with strides ({rs}, {cs}) does not fit in a slice of {len}"
    );
}
