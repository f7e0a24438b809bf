//! bf16 x bf16 -> f32 matrix multiply on Intel AMX, with a portable fallback
//! that reproduces the AMX results bit for bit.
//!
//! # Numerical model
//!
//! Both kernels compute exactly what `TDPBF16PS` computes. The model below was
//! established on this machine's AMX (Sapphire Rapids class) with a one-tile
//! harness: 819 200 outputs of random and adversarial inputs (cancellation,
//! mixed magnitudes, overflow, underflow, subnormals, signed zeros, NaN
//! payloads) matched it bit for bit, and the SDM's plain description (gradual
//! underflow before the flush) did not. K is processed in chunks of 32, one
//! instruction each. For an output element and chunk `q`, with `a[j]`, `b[j]`
//! (j < 32) the elements of its A row and B column in that chunk (zero beyond K):
//!
//! ```text
//! e = +0; o = +0
//! for p in 0..16 { e = fma(a[2p], b[2p], e); o = fma(a[2p+1], b[2p+1], o) }
//! t_q = e + o
//! C = C + t_q          (C starts at +0, or at the old C when accumulating)
//! ```
//!
//! * `fma` is fused (the product is not rounded), every operation rounds to
//!   nearest-even in f32.
//! * Subnormal inputs (operands and the old C) are read as zero of the same
//!   sign (DAZ); subnormal results of every step are flushed to zero of the same
//!   sign (FTZ), where "subnormal" is decided after rounding with an unbounded
//!   exponent: a result that rounds to `2^-126` that way is kept, one that
//!   rounds below is flushed even where gradual underflow would give `2^-126`.
//! * NaN results: in `fma(a, b, acc)` a NaN `a` wins over a NaN `b`, which wins
//!   over a NaN `acc`; in `x + y` a NaN `x` wins over `y` (so `e` over `o`, the
//!   accumulator `C` over `t_q`); NaNs come out quiet; an invalid operation
//!   (`inf - inf`, `0 * inf`) without NaN operand gives `0xFFC0_0000`.
//! * Accumulating therefore adds the old C inside the first chunk, not after
//!   the whole dot product: `C_new = (((C_old + t_0) + t_1) + ...)`.
//!
//! # Integration notes
//!
//! * Call [`amx_available`] once from the main thread before starting worker
//!   threads: it asks Linux for the AMX permission (process wide).
//! * Every thread that runs the AMX kernel loads its own tile configuration on
//!   first use (thread local) and releases the tiles when the thread exits; no
//!   other code in such a thread may change the tile configuration.
//! * Packing turns f32 subnormals into signed zeros (the hardware would read
//!   them as zeros) and rounds everything else to bf16. Pack B once and reuse
//!   it; `repack` refreshes the values of a packed operand without allocating.
//! * For small K the AMX kernel is bound by writing C: give C 64-byte aligned
//!   rows (`rsc` a multiple of 16, `csc == 1`); misaligned rows make the tile
//!   stores about twice as slow, and `csc != 1` or partial edge tiles go
//!   through a staging copy.
//! * The portable kernel evaluates chunks with plain vector FMAs when the
//!   exponents of the operands rule out subnormal intermediates (tracked per
//!   row of A / column of B and K chunk at packing); elements whose chunk mixes
//!   very small values (products below ~2^-112), infinities or NaNs are
//!   recomputed with the exact scalar model, which is much slower.

use std::sync::OnceLock;

/// Round f32 to bf16 (round-to-nearest-even; NaN stays NaN), as the bits of a bf16.
///
/// NaNs keep their sign and upper payload bits and are made quiet (a NaN whose
/// payload lies only in the dropped bits would otherwise become infinity).
/// Finite values too large for bf16 round to infinity.
#[inline]
pub fn bf16_from_f32(x: f32) -> u16 {
    let bits = x.to_bits();
    if bits & 0x7fff_ffff > 0x7f80_0000 {
        return ((bits >> 16) as u16) | 0x0040;
    }
    let round = 0x7fff + ((bits >> 16) & 1);
    ((bits + round) >> 16) as u16
}

/// Widen bf16 bits to the f32 of the same value (exact).
#[inline]
pub fn f32_from_bf16(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// Whether AMX-BF16 can run in this process: CPUID leaf 7 sub-leaf 0 EDX bit 22
/// (AMX-BF16) and bit 24 (AMX-TILE), OSXSAVE + XCR0 bits 17 and 18 (XTILECFG,
/// XTILEDATA), and the Linux permission request succeeded. The permission is
/// requested once per process (std::sync::OnceLock), before worker threads
/// start being the caller's job; calling `amx_available()` from the main thread
/// does it. `AUVTRACK_NO_AMX=1` in the environment forces false (read once).
pub fn amx_available() -> bool {
    static AVAILABLE: OnceLock<bool> = OnceLock::new();
    *AVAILABLE.get_or_init(|| {
        std::env::var_os("AUVTRACK_NO_AMX").is_none_or(|v| v != "1") && amx::detect_and_enable()
    })
}

/// One AMX tile, 16 rows of 64 bytes, 64-byte aligned. Every dword is a bf16
/// pair of consecutive k (the even k in the low half): row r, dword p of an A
/// tile holds A[r][2p], A[r][2p+1]; row p, dword c of a B tile holds
/// B[2p][c], B[2p+1][c] (the VNNI layout).
#[repr(C, align(64))]
#[derive(Clone, Copy)]
struct Tile([[u32; 16]; 16]);

const ZERO_TILE: Tile = Tile([[0; 16]; 16]);

/// The f32 values of the even-k and odd-k halves of a pair.
#[inline(always)]
fn unpair(w: u32) -> (f32, f32) {
    (f32::from_bits(w << 16), f32::from_bits(w & 0xffff_0000))
}

// Exponent bookkeeping for the fast portable path. For every packed row of A
// (resp. column of B) and K chunk we keep `grain`: every nonzero value of that
// run is an integer multiple of 2^grain (biased exponent - 134, i.e. the weight
// of the lowest significand bit of its smallest nonzero value). If
// grain_a + grain_b >= -126, every product and every partial sum of the chunk
// is a multiple of 2^-126, so it is zero or normal: DAZ/FTZ can never trigger
// and a plain fused-FMA evaluation is bit-exact. Otherwise that output element
// is recomputed with the exact scalar model.
/// Grain of a run without nonzero values (products are all zero).
const GRAIN_ZERO: i16 = 1000;
/// Grain of a run holding an infinity or NaN (always takes the exact path).
const GRAIN_NONFINITE: i16 = -10_000;
/// Smallest grain sum for which the fast path is exact (2^-126 = MIN_POSITIVE).
const GRAIN_FAST_MIN: i16 = -126;

/// bf16 bits as stored in a packed operand: f32 zeros and subnormals become
/// signed zeros (the hardware reads subnormal operands as zero anyway, and a
/// normal f32 never rounds to a bf16 subnormal), everything else as
/// [`bf16_from_f32`]. This is exactly VCVTNE2PS2BF16, which the AVX-512
/// packing path uses. Branch-free so that the portable path vectorises.
#[inline(always)]
fn pack_value(x: f32) -> u32 {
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
fn pair(even: f32, odd: f32) -> u32 {
    pack_value(even) | pack_value(odd) << 16
}

/// Per-value key whose minimum over a run determines its grain:
/// zero -> 0x1ff (ignored), inf/NaN -> 0, otherwise the biased exponent.
#[inline(always)]
fn grain_key(h: u32) -> u32 {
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
fn pair_key(w: u32) -> u32 {
    grain_key(w & 0xffff).min(grain_key(w >> 16))
}

fn grain_of_key(key: u32) -> i16 {
    match key {
        0x1ff => GRAIN_ZERO,
        0 => GRAIN_NONFINITE,
        e => e as i16 - 134,
    }
}

/// Calls `f` with `len` <= L elements of `src` from `start` with stride
/// `step`, zero-padded to L; a full contiguous run is passed in place.
#[inline(always)]
fn with_run<const L: usize, R>(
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
trait PackOps {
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

struct PortablePack;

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
struct Avx512Pack;

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512_pack {
    use super::Pairs;
    use std::arch::x86_64::*;

    #[inline(always)]
    pub unsafe fn load(p: &[u32; 16]) -> __m512i {
        _mm512_loadu_si512(p.as_ptr() as *const __m512i)
    }

    #[inline(always)]
    pub unsafe fn store(p: &mut [u32; 16], v: __m512i) {
        _mm512_storeu_si512(p.as_mut_ptr() as *mut __m512i, v)
    }

    /// bf16 of `lo` in lanes 0..16 and of `hi` in lanes 16..32.
    #[inline(always)]
    pub unsafe fn cvt(lo: &[f32; 16], hi: &[f32; 16]) -> __m512i {
        let v = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(hi.as_ptr()), _mm512_loadu_ps(lo.as_ptr()));
        std::mem::transmute::<__m512bh, __m512i>(v)
    }

    /// 16x16 dword transpose in memory (see [`transpose_registers`]).
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[inline(always)]
    pub(crate) unsafe fn transpose(t: &Pairs, out: &mut Pairs) {
        let r = transpose_registers(std::array::from_fn(|i| load(&t[i])));
        for (o, v) in out.iter_mut().zip(r) {
            store(o, v);
        }
    }

    /// 16x16 dword transpose of 16 registers (lane j of output i is lane i of input j):
    /// 32-, 64-bit unpacks, then two 128-bit lane shuffles.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[inline(always)]
    pub(crate) unsafe fn transpose_registers(r: [__m512i; 16]) -> [__m512i; 16] {
        let mut a = [_mm512_setzero_si512(); 16];
        for i in 0..8 {
            a[2 * i] = _mm512_unpacklo_epi32(r[2 * i], r[2 * i + 1]);
            a[2 * i + 1] = _mm512_unpackhi_epi32(r[2 * i], r[2 * i + 1]);
        }
        let mut b = [_mm512_setzero_si512(); 16];
        for i in 0..4 {
            b[4 * i] = _mm512_unpacklo_epi64(a[4 * i], a[4 * i + 2]);
            b[4 * i + 1] = _mm512_unpackhi_epi64(a[4 * i], a[4 * i + 2]);
            b[4 * i + 2] = _mm512_unpacklo_epi64(a[4 * i + 1], a[4 * i + 3]);
            b[4 * i + 3] = _mm512_unpackhi_epi64(a[4 * i + 1], a[4 * i + 3]);
        }
        let mut c = [_mm512_setzero_si512(); 16];
        for i in 0..4 {
            for h in 0..2 {
                let (x, y) = (b[8 * h + i], b[8 * h + i + 4]);
                c[8 * h + i] = _mm512_shuffle_i32x4::<0x88>(x, y);
                c[8 * h + i + 4] = _mm512_shuffle_i32x4::<0xdd>(x, y);
            }
        }
        let mut out = [_mm512_setzero_si512(); 16];
        for i in 0..8 {
            out[i] = _mm512_shuffle_i32x4::<0x88>(c[i], c[i + 8]);
            out[i + 8] = _mm512_shuffle_i32x4::<0xdd>(c[i], c[i + 8]);
        }
        out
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
trait Packable: Clone {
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
struct GrainSlots<'a> {
    lines: &'a mut [i16],
    stride: usize,
    tile: &'a mut i16,
}

/// Which tiles to (re)pack: blocks of 16 lines (rows of A, columns of B) and K chunks of 32.
#[derive(Debug, Clone)]
struct Part {
    lines: std::ops::Range<usize>,
    chunks: std::ops::Range<usize>,
}

/// `fill` with the AVX-512 primitives where the CPU has them, else portable.
fn fill_dispatch<T: Packable>(p: &mut T, src: &[f32], rs: usize, cs: usize, part: Part) {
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
fn check_operand(rows: usize, cols: usize, len: usize, rs: usize, cs: usize) {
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

/// A packed A operand (M x K, rows padded to 16, K padded to 32, bf16, 64-byte
/// aligned): tiles of 16 rows x 32 k, ordered by row block then K chunk;
/// padding is zero.
#[derive(Clone)]
pub struct PackedA {
    m: usize,
    k: usize,
    mt: usize,
    kt: usize,
    /// Tile (row block i, chunk q) at index i * kt + q.
    tiles: Vec<Tile>,
    /// Grain of (row r, chunk q) at r * kt + q, r over the padded rows.
    grain: Vec<i16>,
    /// Minimum of `grain` over the 16 rows of each tile (same index as `tiles`).
    tile_grain: Vec<i16>,
    /// Whether `grain` is filled in: only the portable kernel reads it, so packing skips it
    /// (a third of its cost) where AMX runs, and the portable kernel fills it in a copy.
    with_grain: bool,
}

impl PackedA {
    /// Packs A given as f32 with arbitrary strides (element (i, k) at a[i*rs + k*cs]),
    /// rounding each element to bf16 (f32 subnormals become signed zeros).
    pub fn pack(m: usize, k: usize, a: &[f32], rs: usize, cs: usize) -> PackedA {
        let (mt, kt) = (m.div_ceil(16), k.div_ceil(32));
        let mut p = PackedA {
            m,
            k,
            mt,
            kt,
            tiles: vec![ZERO_TILE; mt * kt],
            grain: vec![0; mt * 16 * kt],
            tile_grain: vec![0; mt * kt],
            with_grain: !amx_available(),
        };
        p.repack(a, rs, cs);
        p
    }

    /// Re-packs in place from new values (same shape), without allocating.
    pub fn repack(&mut self, a: &[f32], rs: usize, cs: usize) {
        check_operand(self.m, self.k, a.len(), rs, cs);
        let part = Part {
            lines: 0..self.mt,
            chunks: 0..self.kt,
        };
        fill_dispatch(self, a, rs, cs, part)
    }

    /// Number of rows M.
    pub fn m(&self) -> usize {
        self.m
    }

    /// Inner dimension K.
    pub fn k(&self) -> usize {
        self.k
    }
}

impl Packable for PackedA {
    #[inline(always)]
    unsafe fn tile_keys<P: PackOps>(&mut self, t: usize) -> ([u32; 16], GrainSlots<'_>) {
        // SAFETY: forwarded from the caller.
        let keys = unsafe { P::row_keys(&self.tiles[t].0) };
        let (i, q) = (t / self.kt, t % self.kt);
        let start = i * 16 * self.kt + q;
        let slots = GrainSlots {
            lines: &mut self.grain[start..],
            stride: self.kt,
            tile: &mut self.tile_grain[t],
        };
        (keys, slots)
    }

    fn has_grain(&self) -> bool {
        self.with_grain
    }

    fn mark_grain(&mut self) {
        self.with_grain = true;
    }

    fn tile_count(&self) -> usize {
        self.tiles.len()
    }

    #[inline(always)]
    unsafe fn fill<P: PackOps>(&mut self, a: &[f32], rs: usize, cs: usize, part: Part) {
        let kt = self.kt;
        for i in part.lines {
            let rows = (self.m - i * 16).min(16);
            for q in part.chunks.clone() {
                let ks = (self.k - q * 32).min(32);
                let base = i * 16 * rs + q * 32 * cs;
                let tile = &mut self.tiles[i * kt + q].0;
                // Read the source along its most contiguous direction.
                if cs <= rs {
                    for (r, row) in tile.iter_mut().enumerate() {
                        if r < rows {
                            with_run(a, base + r * rs, ks, cs, |x| P::along(x, row));
                        } else {
                            *row = [0; 16];
                        }
                    }
                } else {
                    let mut by_k = [[0u32; 16]; 16];
                    for (p, row) in by_k.iter_mut().enumerate() {
                        // k beyond K reads an empty run: zeros
                        let (k0, k1) = (2 * p, 2 * p + 1);
                        with_run(a, base + k0 * cs, if k0 < ks { rows } else { 0 }, rs, |e| {
                            with_run(a, base + k1 * cs, if k1 < ks { rows } else { 0 }, rs, |o| {
                                P::across(e, o, row)
                            })
                        });
                    }
                    P::transpose(&by_k, tile);
                }
                if self.with_grain {
                    self.set_grain::<P>(i * kt + q);
                }
            }
        }
    }
}

/// A B operand packed once for many products: K x N (logical), stored in the
/// VNNI layout (pairs of consecutive k interleaved per column: for each pair
/// (k, k+1) and column n, two bf16 adjacent), padded with zeros to whole tiles
/// (K to a multiple of 32, N to a multiple of 16), 64-byte aligned. Tiles are
/// 16 k-pairs x 16 columns, ordered by column block then K chunk.
#[derive(Clone)]
pub struct PackedB {
    k: usize,
    n: usize,
    nt: usize,
    kt: usize,
    /// Tile (column block j, chunk q) at index j * kt + q.
    tiles: Vec<Tile>,
    /// Grain of (column c, chunk q) at c * kt + q, c over the padded columns.
    grain: Vec<i16>,
    /// Minimum of `grain` over the 16 columns of each tile.
    tile_grain: Vec<i16>,
    /// Whether `grain` is filled in (see [`PackedA`]).
    with_grain: bool,
}

impl PackedB {
    /// Packs B given as f32 with arbitrary strides (element (k, n) at b[k*rs + n*cs]),
    /// rounding each element to bf16 (f32 subnormals become signed zeros).
    pub fn pack(k: usize, n: usize, b: &[f32], rs: usize, cs: usize) -> PackedB {
        let (nt, kt) = (n.div_ceil(16), k.div_ceil(32));
        let mut p = PackedB {
            k,
            n,
            nt,
            kt,
            tiles: vec![ZERO_TILE; nt * kt],
            grain: vec![0; nt * 16 * kt],
            tile_grain: vec![0; nt * kt],
            with_grain: !amx_available(),
        };
        p.repack(b, rs, cs);
        p
    }

    /// Re-packs in place from new values (same shape), without allocating.
    pub fn repack(&mut self, b: &[f32], rs: usize, cs: usize) {
        let part = Part {
            lines: 0..self.nt,
            chunks: 0..self.kt,
        };
        self.repack_part(b, rs, cs, part)
    }

    /// Re-packs the tiles of `part` from `b` (checked to hold the whole operand).
    fn repack_part(&mut self, b: &[f32], rs: usize, cs: usize, part: Part) {
        check_operand(self.k, self.n, b.len(), rs, cs);
        fill_dispatch(self, b, rs, cs, part)
    }

    /// Re-packs only the tiles of rows `k` of B (whole K chunks: `k.start` a multiple of
    /// 32, `k.end` one too or K), from new values in the same layout as before.
    pub fn repack_rows(&mut self, b: &[f32], rs: usize, cs: usize, k: std::ops::Range<usize>) {
        let whole = |i: usize| i.is_multiple_of(32) || i == self.k;
        assert!(k.start.is_multiple_of(32) && whole(k.end) && k.end <= self.k);
        let part = Part {
            lines: 0..self.nt,
            chunks: k.start / 32..k.end.div_ceil(32),
        };
        self.repack_part(b, rs, cs, part)
    }

    /// Re-packs only the tiles of columns `n` of B (whole blocks of 16: `n.start` a multiple
    /// of 16, `n.end` one too or N), from new values in the same layout as before.
    pub fn repack_columns(&mut self, b: &[f32], rs: usize, cs: usize, n: std::ops::Range<usize>) {
        let whole = |j: usize| j.is_multiple_of(16) || j == self.n;
        assert!(n.start.is_multiple_of(16) && whole(n.end) && n.end <= self.n);
        let part = Part {
            lines: n.start / 16..n.end.div_ceil(16),
            chunks: 0..self.kt,
        };
        self.repack_part(b, rs, cs, part)
    }

    /// Inner dimension K.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Number of columns N.
    pub fn n(&self) -> usize {
        self.n
    }
}

impl Packable for PackedB {
    #[inline(always)]
    unsafe fn tile_keys<P: PackOps>(&mut self, t: usize) -> ([u32; 16], GrainSlots<'_>) {
        // SAFETY: forwarded from the caller.
        let keys = unsafe { P::col_keys(&self.tiles[t].0) };
        let (j, q) = (t / self.kt, t % self.kt);
        let start = j * 16 * self.kt + q;
        let slots = GrainSlots {
            lines: &mut self.grain[start..],
            stride: self.kt,
            tile: &mut self.tile_grain[t],
        };
        (keys, slots)
    }

    fn has_grain(&self) -> bool {
        self.with_grain
    }

    fn mark_grain(&mut self) {
        self.with_grain = true;
    }

    fn tile_count(&self) -> usize {
        self.tiles.len()
    }

    #[inline(always)]
    unsafe fn fill<P: PackOps>(&mut self, b: &[f32], rs: usize, cs: usize, part: Part) {
        let kt = self.kt;
        for q in part.chunks {
            let ks = (self.k - q * 32).min(32);
            let mut lines = part.lines.clone();
            // Rows of B contiguous and whole tiles: read two rows (k, k + 1) straight along
            // for every tile of the chunk at once (the forward packs of W^T, refreshed a chunk
            // at a time by the optimiser): one stream per row instead of 16 lines per tile.
            if cs == 1 && ks == 32 {
                let full = lines.start..lines.end.min(self.n / 16);
                for p in 0..16 {
                    let even = &b[(q * 32 + 2 * p) * rs..];
                    let odd = &b[(q * 32 + 2 * p + 1) * rs..];
                    for j in full.clone() {
                        let (e, o) = (&even[j * 16..][..16], &odd[j * 16..][..16]);
                        let row = &mut self.tiles[j * kt + q].0[p];
                        // SAFETY: forwarded from the caller.
                        unsafe { P::across(e.try_into().unwrap(), o.try_into().unwrap(), row) };
                    }
                }
                if self.with_grain {
                    for j in full.clone() {
                        self.set_grain::<P>(j * kt + q);
                    }
                }
                lines.start = full.end.max(lines.start);
            }
            for j in lines {
                let cols = (self.n - j * 16).min(16);
                let base = q * 32 * rs + j * 16 * cs;
                let tile = &mut self.tiles[j * kt + q].0;
                // Read the source along its most contiguous direction.
                if cs <= rs {
                    for (p, row) in tile.iter_mut().enumerate() {
                        // k beyond K reads an empty run: zeros
                        let (k0, k1) = (2 * p, 2 * p + 1);
                        with_run(b, base + k0 * rs, if k0 < ks { cols } else { 0 }, cs, |e| {
                            with_run(b, base + k1 * rs, if k1 < ks { cols } else { 0 }, cs, |o| {
                                P::across(e, o, row)
                            })
                        });
                    }
                } else {
                    let mut by_col = [[0u32; 16]; 16];
                    for (c, row) in by_col.iter_mut().enumerate().take(cols) {
                        with_run(b, base + c * cs, ks, rs, |x| P::along(x, row));
                    }
                    P::transpose(&by_col, tile);
                }
                if self.with_grain {
                    self.set_grain::<P>(j * kt + q);
                }
            }
        }
    }
}

/// C (M x N, f32, element (i, j) at c[i*rsc + j*csc]) = A*B (overwrite) or
/// C += A*B (`accumulate`), f32 accumulation following the module's model.
/// Runs on AMX when [`amx_available`], else on [`gemm_bf16_portable`]; both give
/// the same bits. Panics if K differs, if C does not fit in `c`, or if elements of
/// C overlap (C must have `rsc >= N*csc` or `csc >= M*rsc`, nonzero strides).
pub fn gemm_bf16(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) {
    if amx_available() {
        gemm_bf16_amx(a, b, c, rsc, csc, accumulate)
    } else {
        gemm_bf16_portable(a, b, c, rsc, csc, accumulate)
    }
}

/// Shape checks shared by both kernels; returns false when there is nothing to
/// multiply (M, N or K zero), after giving C its value for that case.
fn prepare(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) -> bool {
    assert_eq!(
        a.k, b.k,
        "inner dimensions differ: A is {}x{}, B is {}x{}",
        a.m, a.k, b.k, b.n
    );
    let (m, n) = (a.m, b.n);
    check_operand(m, n, c.len(), rsc, csc);
    if m == 0 || n == 0 {
        return false;
    }
    let distinct = (m == 1 || rsc > 0) && (n == 1 || csc > 0);
    assert!(
        distinct && (m == 1 || n == 1 || rsc >= n * csc || csc >= m * rsc),
        "elements of C overlap (M={m}, N={n}, rsc={rsc}, csc={csc})"
    );
    if a.kt == 0 {
        // No instruction runs: overwrite gives +0, accumulate leaves C untouched.
        if !accumulate {
            for i in 0..m {
                for j in 0..n {
                    c[i * rsc + j * csc] = 0.0;
                }
            }
        }
        return false;
    }
    true
}

/// The AMX kernel. Panics when `amx_available()` is false.
pub fn gemm_bf16_amx(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) {
    assert!(
        amx_available(),
        "gemm_bf16_amx called but AMX-BF16 is not available"
    );
    if prepare(a, b, c, rsc, csc, accumulate) {
        amx::gemm(a, b, c, rsc, csc, accumulate);
    }
}

/// The portable kernel (AVX-512F/DQ, AVX2+FMA or scalar, chosen at run time),
/// bit-identical to [`gemm_bf16_amx`].
pub fn gemm_bf16_portable(
    a: &PackedA,
    b: &PackedB,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
    accumulate: bool,
) {
    if !prepare(a, b, c, rsc, csc, accumulate) {
        return;
    }
    let (a, b) = (&*a.grained(), &*b.grained());
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq") {
            // SAFETY: the CPU supports AVX-512F and DQ.
            return unsafe { portable::gemm_avx512(a, b, c, rsc, csc, accumulate) };
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports AVX2 and FMA.
            return unsafe { portable::gemm_avx2(a, b, c, rsc, csc, accumulate) };
        }
    }
    portable::gemm_generic(a, b, c, rsc, csc, accumulate)
}

/// The exact scalar model of one TDPBF16PS output (see the module docs).
mod model {
    /// The NaN produced by an invalid operation without NaN operands.
    pub const DEFAULT_NAN: f32 = f32::from_bits(0xffc0_0000);

    /// Signed zero for results below the normal range (FTZ).
    #[inline(always)]
    pub fn flush(x: f32) -> f32 {
        if x.abs() < f32::MIN_POSITIVE {
            f32::from_bits(x.to_bits() & 0x8000_0000)
        } else {
            x
        }
    }

    /// The old C as the hardware reads it: subnormal -> signed zero, NaN quiet.
    #[inline(always)]
    pub fn load_c(x: f32) -> f32 {
        // On the bits, so that loading a row of C vectorises.
        let bits = x.to_bits();
        let magnitude = bits & 0x7fff_ffff;
        f32::from_bits(if magnitude > 0x7f80_0000 {
            bits | 0x0040_0000 // NaN
        } else if magnitude < 0x0080_0000 {
            bits & 0x8000_0000 // zero or subnormal
        } else {
            bits
        })
    }

    /// `x + y` with FTZ and the NaN priority x, y. Both operands are quiet
    /// (packed data, `load_c` and earlier results are), so NaNs pass unchanged.
    #[inline(always)]
    pub fn add(x: f32, y: f32) -> f32 {
        let s = x + y;
        let s = if x.is_nan() {
            x
        } else if y.is_nan() {
            y
        } else if s.is_nan() {
            DEFAULT_NAN
        } else {
            s
        };
        flush(s)
    }

    /// `acc + a*b` fused, with FTZ (tininess after rounding) and the NaN
    /// priority a, b, acc. Operands are normal, zero, inf or quiet NaN.
    #[inline]
    pub fn fma(a: f32, b: f32, acc: f32) -> f32 {
        if a.is_nan() {
            return a;
        }
        if b.is_nan() {
            return b;
        }
        if acc.is_nan() {
            return acc;
        }
        let r = a.mul_add(b, acc);
        if r.is_nan() {
            return DEFAULT_NAN;
        }
        if r.abs() == f32::MIN_POSITIVE && !rounds_to_normal(a, b, acc) {
            return f32::from_bits(r.to_bits() & 0x8000_0000);
        }
        flush(r)
    }

    /// Given that `fma(a, b, acc)` rounded (with gradual underflow) to
    /// ±2^-126: whether the exact value also rounds to ±2^-126 with an
    /// unbounded exponent, i.e. |v| >= 2^-126 - 2^-151 (the tie goes up to the
    /// even 2^-126). Gradual rounding also maps [2^-126 - 2^-150, that bound)
    /// to 2^-126; the hardware flushes those.
    fn rounds_to_normal(a: f32, b: f32, acc: f32) -> bool {
        // a*b is exact in f64 (16 significant bits), and so is the TwoSum error.
        let p = a as f64 * b as f64;
        let c = acc as f64;
        let s = p + c;
        let bb = s - p;
        let err = (p - (s - bb)) + (c - bb);
        let bound = f64::from(f32::MIN_POSITIVE) - 2f64.powi(-151);
        s.abs() > bound || (s.abs() == bound && err * s.signum() >= 0.0)
    }

    /// t = e + o for row `r` of an A tile and column `col` of a B tile.
    pub fn chunk_element(at: &super::Tile, r: usize, bt: &super::Tile, col: usize) -> f32 {
        let (mut e, mut o) = (0f32, 0f32);
        for p in 0..16 {
            let ((ae, ao), (be, bo)) = (super::unpair(at.0[r][p]), super::unpair(bt.0[p][col]));
            e = fma(ae, be, e);
            o = fma(ao, bo, o);
        }
        add(e, o)
    }
}

/// The portable kernel: per 16x16 block of C and K chunk, a vectorised plain
/// FMA evaluation of the chunk sums, exact-model recomputation of the elements
/// whose grains allow FTZ/NaN effects, then the f32 accumulation into C.
mod portable {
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
}

#[cfg(target_arch = "x86_64")]
mod amx {
    use super::{PackedA, PackedB, Tile};
    use std::arch::asm;
    use std::arch::x86_64::__cpuid_count;

    const ARCH_REQ_XCOMP_PERM: u64 = 0x1023;
    const XFEATURE_XTILEDATA: u64 = 18;
    const SYS_ARCH_PRCTL: u64 = 158;

    /// CPUID/XCR0 checks, then the Linux request for the tile data permission.
    pub fn detect_and_enable() -> bool {
        #[allow(unused_unsafe)] // __cpuid_count is unsafe on older toolchains
        let (max_leaf, ecx1, edx7) = unsafe {
            (
                __cpuid_count(0, 0).eax,
                __cpuid_count(1, 0).ecx,
                __cpuid_count(7, 0).edx,
            )
        };
        let osxsave = ecx1 & (1 << 27) != 0;
        if max_leaf < 7 || edx7 & (1 << 22) == 0 || edx7 & (1 << 24) == 0 || !osxsave {
            return false;
        }
        let lo: u32;
        // SAFETY: OSXSAVE is set, so XGETBV is enabled; XCR0 is register 0.
        unsafe {
            asm!(
                "xgetbv",
                in("ecx") 0u32,
                out("eax") lo,
                out("edx") _,
                options(nomem, nostack, preserves_flags)
            )
        };
        if lo & (3 << 17) != 3 << 17 {
            return false;
        }
        let ret: i64;
        // SAFETY: arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA) only
        // changes the process' permission; `syscall` clobbers rcx and r11.
        unsafe {
            asm!(
                "syscall",
                inlateout("rax") SYS_ARCH_PRCTL as i64 => ret,
                in("rdi") ARCH_REQ_XCOMP_PERM,
                in("rsi") XFEATURE_XTILEDATA,
                lateout("rcx") _,
                lateout("r11") _,
                options(nostack)
            );
        }
        ret == 0
    }

    /// Marks a thread whose tiles are configured; releases them at thread exit.
    struct TileConfig;

    impl TileConfig {
        /// Palette 1, all eight tiles 16 rows x 64 bytes.
        fn load() -> TileConfig {
            #[repr(C, align(64))]
            struct Config([u8; 64]);
            let mut cfg = Config([0; 64]);
            cfg.0[0] = 1; // palette
            for t in 0..8 {
                cfg.0[16 + 2 * t] = 64; // colsb (u16, little endian)
                cfg.0[48 + t] = 16; // rows
            }
            // SAFETY: AMX is available (checked by the caller) and the config is valid.
            unsafe { asm!("ldtilecfg [{}]", in(reg) cfg.0.as_ptr(), options(nostack, readonly)) };
            TileConfig
        }
    }

    impl Drop for TileConfig {
        fn drop(&mut self) {
            // SAFETY: tiles were configured by `load` in this thread.
            unsafe { asm!("tilerelease", options(nostack, nomem)) };
        }
    }

    thread_local! {
        static TILES: TileConfig = TileConfig::load();
    }

    /// Where one C tile is read and written: a base pointer and a row stride in bytes.
    #[repr(C)]
    #[derive(Clone, Copy)]
    struct CTile {
        ptr: *mut f32,
        stride: usize,
    }

    /// An f32 16x16 tile staged in memory (edge tiles, C not row-contiguous).
    /// Rows and columns beyond the valid block hold stale values; they only
    /// meet zero rows of A / columns of B and are never copied out.
    #[repr(C, align(64))]
    struct Stage([f32; 256]);

    impl Stage {
        /// Copies the rows x cols block of C at `corner` in.
        ///
        /// # Safety
        /// The block (rows x cols, strides rsc, csc) from `corner` is valid.
        unsafe fn load(
            &mut self,
            corner: *const f32,
            rsc: usize,
            csc: usize,
            rows: usize,
            cols: usize,
        ) {
            for (r, dst) in self.0.chunks_exact_mut(16).take(rows).enumerate() {
                for (col, d) in dst[..cols].iter_mut().enumerate() {
                    *d = *corner.add(r * rsc + col * csc);
                }
            }
        }

        /// Copies the rows x cols block out to C at `corner`.
        ///
        /// # Safety
        /// As for `load`, and nothing else accesses the block.
        unsafe fn store(&self, corner: *mut f32, rsc: usize, csc: usize, rows: usize, cols: usize) {
            for (r, src) in self.0.chunks_exact(16).take(rows).enumerate() {
                if csc == 1 {
                    std::ptr::copy_nonoverlapping(src.as_ptr(), corner.add(r * rsc), cols);
                } else {
                    for (col, &x) in src[..cols].iter().enumerate() {
                        *corner.add(r * rsc + col * csc) = x;
                    }
                }
            }
        }
    }

    // One kernel per register block: C tiles `t` (tmm0..3, index 2*row + col of
    // the block) are loaded from `ct[t]` or zeroed, then for each K chunk A
    // tiles go to tmm4/5 and B tiles to tmm6/7, and C is stored back to `ct[t]`.
    macro_rules! kernel {
        ($name:ident, [$($t:literal),+], [$($body:literal),+]) => {
            /// # Safety
            /// Tiles configured, `kt` >= 1, every pointer valid for `kt` tiles
            /// (A/B) or 16 rows of `stride` (C).
            unsafe fn $name(
                ct: &[CTile; 4],
                a0: *const Tile,
                a1: *const Tile,
                b0: *const Tile,
                b1: *const Tile,
                kt: usize,
                accumulate: bool,
            ) {
                asm!(
                    "test {acc:e}, {acc:e}",
                    "jz 2f",
                    $(
                        concat!("mov {p}, [{ct} + 16*", stringify!($t), "]"),
                        concat!("mov {s}, [{ct} + 16*", stringify!($t), " + 8]"),
                        concat!("tileloadd tmm", stringify!($t), ", [{p} + {s}*1]"),
                    )+
                    "jmp 3f",
                    "2:",
                    $(concat!("tilezero tmm", stringify!($t)),)+
                    "3:",
                    $($body,)+
                    "add {a0}, 1024",
                    "add {a1}, 1024",
                    "add {b0}, 1024",
                    "add {b1}, 1024",
                    "dec {kt}",
                    "jnz 3b",
                    $(
                        concat!("mov {p}, [{ct} + 16*", stringify!($t), "]"),
                        concat!("mov {s}, [{ct} + 16*", stringify!($t), " + 8]"),
                        concat!("tilestored [{p} + {s}*1], tmm", stringify!($t)),
                    )+
                    ct = in(reg) ct.as_ptr(),
                    acc = in(reg) accumulate as u32,
                    a0 = inout(reg) a0 => _,
                    a1 = inout(reg) a1 => _,
                    b0 = inout(reg) b0 => _,
                    b1 = inout(reg) b1 => _,
                    kt = inout(reg) kt => _,
                    s64 = in(reg) 64usize,
                    p = out(reg) _,
                    s = out(reg) _,
                    out("tmm0") _, out("tmm1") _, out("tmm2") _, out("tmm3") _,
                    out("tmm4") _, out("tmm5") _, out("tmm6") _, out("tmm7") _,
                    options(nostack),
                );
            }
        };
    }

    kernel!(
        kernel_2x2,
        [0, 1, 2, 3],
        [
            "tileloadd tmm4, [{a0} + {s64}*1]",
            "tileloadd tmm6, [{b0} + {s64}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6",
            "tileloadd tmm7, [{b1} + {s64}*1]",
            "tdpbf16ps tmm1, tmm4, tmm7",
            "tileloadd tmm5, [{a1} + {s64}*1]",
            "tdpbf16ps tmm2, tmm5, tmm6",
            "tdpbf16ps tmm3, tmm5, tmm7"
        ]
    );
    kernel!(
        kernel_2x1,
        [0, 2],
        [
            "tileloadd tmm4, [{a0} + {s64}*1]",
            "tileloadd tmm6, [{b0} + {s64}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6",
            "tileloadd tmm5, [{a1} + {s64}*1]",
            "tdpbf16ps tmm2, tmm5, tmm6"
        ]
    );
    kernel!(
        kernel_1x2,
        [0, 1],
        [
            "tileloadd tmm4, [{a0} + {s64}*1]",
            "tileloadd tmm6, [{b0} + {s64}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6",
            "tileloadd tmm7, [{b1} + {s64}*1]",
            "tdpbf16ps tmm1, tmm4, tmm7"
        ]
    );
    kernel!(
        kernel_1x1,
        [0],
        [
            "tileloadd tmm4, [{a0} + {s64}*1]",
            "tileloadd tmm6, [{b0} + {s64}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6"
        ]
    );

    /// `blocks` full 2x2 blocks straight down a column pair, all in one asm
    /// block: no stores between the blocks, so the tile stores of one block
    /// drain while the next block loads and multiplies (per-block calls, whose
    /// Rust code stores descriptors, made K = 64 about 1.5x slower; strips
    /// along rows instead were no faster for small M). Block `r` covers the 32
    /// rows of C from `c + 32*r*stride` (stride in bytes), A row tiles
    /// `2r, 2r+1` from `a`, the B panel `b` (column tile j, then j+1).
    ///
    /// # Safety
    /// Tiles configured, `kt` >= 1, `blocks` >= 1, A holds `2*blocks*kt` tiles
    /// from `a`, B `2*kt` from `b`, C the 32*blocks rows x 32 columns.
    unsafe fn strip_2x2(
        c: *mut f32,
        stride: usize,
        a: *const Tile,
        b: *const Tile,
        kt: usize,
        blocks: usize,
        accumulate: bool,
    ) {
        asm!(
            "4:",
            "mov {bp}, {b0}",
            "mov {kk}, {kt}",
            "test {acc:e}, {acc:e}",
            "jz 2f",
            "tileloadd tmm0, [{c} + {cs}*1]",
            "lea {p}, [{c} + 64]",
            "tileloadd tmm1, [{p} + {cs}*1]",
            "lea {p}, [{c} + {cs}*8]",
            "lea {p}, [{p} + {cs}*8]",
            "tileloadd tmm2, [{p} + {cs}*1]",
            "add {p}, 64",
            "tileloadd tmm3, [{p} + {cs}*1]",
            "jmp 3f",
            "2:",
            "tilezero tmm0",
            "tilezero tmm1",
            "tilezero tmm2",
            "tilezero tmm3",
            "3:",
            "tileloadd tmm4, [{ap} + {s64}*1]",
            "tileloadd tmm6, [{bp} + {s64}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6",
            "lea {p}, [{bp} + {akt}]",
            "tileloadd tmm7, [{p} + {s64}*1]",
            "tdpbf16ps tmm1, tmm4, tmm7",
            "lea {p}, [{ap} + {akt}]",
            "tileloadd tmm5, [{p} + {s64}*1]",
            "tdpbf16ps tmm2, tmm5, tmm6",
            "tdpbf16ps tmm3, tmm5, tmm7",
            "add {ap}, 1024",
            "add {bp}, 1024",
            "dec {kk}",
            "jnz 3b",
            "tilestored [{c} + {cs}*1], tmm0",
            "lea {p}, [{c} + 64]",
            "tilestored [{p} + {cs}*1], tmm1",
            "lea {p}, [{c} + {cs}*8]",
            "lea {p}, [{p} + {cs}*8]",
            "tilestored [{p} + {cs}*1], tmm2",
            "add {p}, 64",
            "tilestored [{p} + {cs}*1], tmm3",
            // next block: C 32 rows down, A past the second row tile
            "lea {c}, [{p} + {cs}*8 - 64]",
            "lea {c}, [{c} + {cs}*8]",
            "add {ap}, {akt}",
            "dec {nb}",
            "jnz 4b",
            c = inout(reg) c => _,
            cs = in(reg) stride,
            ap = inout(reg) a => _,
            b0 = in(reg) b,
            bp = out(reg) _,
            p = out(reg) _,
            akt = in(reg) kt * 1024,
            s64 = in(reg) 64usize,
            kk = out(reg) _,
            kt = in(reg) kt,
            nb = inout(reg) blocks => _,
            acc = in(reg) accumulate as u32,
            out("tmm0") _, out("tmm1") _, out("tmm2") _, out("tmm3") _,
            out("tmm4") _, out("tmm5") _, out("tmm6") _, out("tmm7") _,
            options(nostack),
        );
    }

    /// Caller guarantees AMX is available and `prepare` accepted the shapes.
    pub fn gemm(a: &PackedA, b: &PackedB, c: &mut [f32], rsc: usize, csc: usize, accumulate: bool) {
        TILES.with(|_| ());
        let (m, n, kt) = (a.m, b.n, a.kt);
        // All accesses to C below go through this one pointer.
        let cp = c.as_mut_ptr();
        let mut stage = [
            Stage([0.0; 256]),
            Stage([0.0; 256]),
            Stage([0.0; 256]),
            Stage([0.0; 256]),
        ];
        // B panels (two column tiles, all of K) stay in L1 while A streams.
        for j in (0..b.nt).step_by(2) {
            let nr = (b.nt - j).min(2);
            // Full 2x2 blocks of a row-contiguous C run as one strip.
            let strip_blocks = if csc == 1 && (j + 2) * 16 <= n {
                m / 32
            } else {
                0
            };
            if strip_blocks > 0 {
                // SAFETY: tiles configured; the strip's A rows, B panel and C
                // block (32*strip_blocks rows from (0, 16j)) are in bounds.
                unsafe {
                    strip_2x2(
                        cp.add(j * 16),
                        rsc * 4,
                        a.tiles.as_ptr(),
                        b.tiles[j * kt..].as_ptr(),
                        kt,
                        strip_blocks,
                        accumulate,
                    )
                };
            }
            for i in (2 * strip_blocks..a.mt).step_by(2) {
                let mr = (a.mt - i).min(2);
                let mut ct = [CTile {
                    ptr: std::ptr::null_mut(),
                    stride: 64,
                }; 4];
                let mut staged = [false; 4];
                for ti in 0..mr {
                    for tj in 0..nr {
                        let t = ti * 2 + tj;
                        let (r0, c0) = ((i + ti) * 16, (j + tj) * 16);
                        let (rows, cols) = ((m - r0).min(16), (n - c0).min(16));
                        // SAFETY (here and for the stage copies): the rows x cols
                        // block at `corner` lies in C (checked by `prepare`), which
                        // only `cp` accesses.
                        let corner = unsafe { cp.add(r0 * rsc + c0 * csc) };
                        // Full row-contiguous tiles go straight to C. (Rows that
                        // straddle cache lines make tile stores ~2x slower, but
                        // staging and copying is slower still.)
                        if csc == 1 && rows == 16 && cols == 16 {
                            ct[t] = CTile {
                                ptr: corner,
                                stride: rsc * 4,
                            };
                        } else {
                            staged[t] = true;
                            if accumulate {
                                unsafe { stage[t].load(corner, rsc, csc, rows, cols) };
                            }
                            ct[t] = CTile {
                                ptr: stage[t].0.as_mut_ptr(),
                                stride: 64,
                            };
                        }
                    }
                }
                let at = |ti: usize| a.tiles[((i + ti).min(a.mt - 1)) * kt..].as_ptr();
                let bt = |tj: usize| b.tiles[((j + tj).min(b.nt - 1)) * kt..].as_ptr();
                // SAFETY: tiles configured for this thread; each A/B pointer
                // starts `kt` tiles of its operand; C tiles are 16 full rows
                // inside C or a stage buffer.
                unsafe {
                    let f = match (mr, nr) {
                        (2, 2) => kernel_2x2,
                        (2, 1) => kernel_2x1,
                        (1, 2) => kernel_1x2,
                        _ => kernel_1x1,
                    };
                    f(&ct, at(0), at(1), bt(0), bt(1), kt, accumulate);
                }
                for t in (0..4).filter(|&t| staged[t]) {
                    let (r0, c0) = ((i + t / 2) * 16, (j + t % 2) * 16);
                    let (rows, cols) = ((m - r0).min(16), (n - c0).min(16));
                    unsafe { stage[t].store(cp.add(r0 * rsc + c0 * csc), rsc, csc, rows, cols) };
                }
            }
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod amx {
    use super::{PackedA, PackedB};

    pub fn detect_and_enable() -> bool {
        false
    }

    pub fn gemm(_: &PackedA, _: &PackedB, _: &mut [f32], _: usize, _: usize, _: bool) {
        unreachable!("AMX is never available off x86_64")
    }
}

/// The run-time selected variants (portable vs AVX-512 packing, generic vs
/// AVX2 vs AVX-512 portable kernels) give identical bits.
#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }

        /// Arbitrary bit patterns (NaN, inf, subnormals), values near the
        /// underflow threshold, exact zeros and ordinary values.
        fn value(&mut self) -> f32 {
            let v = self.next();
            match v % 6 {
                0 => f32::from_bits((v >> 32) as u32),
                1 => f32::from_bits(
                    ((v >> 32) as u32 & 0x807f_ffff) | ((30 + (v >> 8) % 40) as u32) << 23,
                ),
                2 => 0.0,
                _ => ((v >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 8.0,
            }
        }

        fn matrix(&mut self, len: usize) -> Vec<f32> {
            (0..len).map(|_| self.value()).collect()
        }
    }

    fn same_tiles(x: &[Tile], y: &[Tile]) -> bool {
        x.iter().zip(y).all(|(s, t)| s.0 == t.0)
    }

    /// Re-packing some K chunks or some column blocks of B from changed values gives the
    /// tiles and grain that packing the changed matrix whole gives.
    #[test]
    fn partial_repacks_equal_whole_packs() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        for case in 0..80 {
            let (k, n) = (1 + rng.next() as usize % 100, 1 + rng.next() as usize % 100);
            let (rs, cs) = if case % 2 == 0 { (n, 1) } else { (1, k) };
            let mut b = PackedB::pack(k, n, &rng.matrix(k * n), rs, cs);
            b.with_grain = true;
            let mut new = rng.matrix(k * n);
            b.repack(&new, rs, cs);
            if case % 4 < 2 {
                let q = rng.next() as usize % k.div_ceil(32);
                let rows = 32 * q..(32 * q + 32).min(k);
                for kk in rows.clone() {
                    (0..n).for_each(|j| new[kk * rs + j * cs] = rng.value());
                }
                b.repack_rows(&new, rs, cs, rows);
            } else {
                let block = rng.next() as usize % n.div_ceil(16);
                let columns = 16 * block..(16 * block + 16).min(n);
                for kk in 0..k {
                    columns
                        .clone()
                        .for_each(|j| new[kk * rs + j * cs] = rng.value());
                }
                b.repack_columns(&new, rs, cs, columns);
            }
            let mut whole = PackedB::pack(k, n, &new, rs, cs);
            whole.with_grain = true;
            whole.repack(&new, rs, cs);
            assert!(same_tiles(&b.tiles, &whole.tiles), "tiles, case {case}");
            assert!(
                b.grain == whole.grain && b.tile_grain == whole.tile_grain,
                "grain, case {case}"
            );
        }
    }

    #[test]
    fn pack_variants_agree() {
        if !(is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512bw")
            && is_x86_feature_detected!("avx512bf16"))
        {
            eprintln!("skipped: no AVX-512 BF16, packing is portable only");
            return;
        }
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for case in 0..60 {
            let (rows, cols) = (1 + rng.next() as usize % 70, 1 + rng.next() as usize % 90);
            let src = rng.matrix(rows * cols * 2);
            let (rs, cs) = [(cols, 1), (1, rows), (2 * cols, 2)][case % 3];
            // `pack` takes the AVX-512 path here; redo with the portable one.
            let (mut a, mut b) = (
                PackedA::pack(rows, cols, &src, rs, cs),
                PackedB::pack(rows, cols, &src, rs, cs),
            );
            // With the grain, which packing skips where AMX runs.
            (a.with_grain, b.with_grain) = (true, true);
            a.repack(&src, rs, cs);
            b.repack(&src, rs, cs);
            let (a_fast, b_fast) = (
                (a.tiles.clone(), a.grain.clone()),
                (b.tiles.clone(), b.grain.clone()),
            );
            let part_a = Part {
                lines: 0..a.mt,
                chunks: 0..a.kt,
            };
            let part_b = Part {
                lines: 0..b.nt,
                chunks: 0..b.kt,
            };
            unsafe {
                a.fill::<PortablePack>(&src, rs, cs, part_a);
                b.fill::<PortablePack>(&src, rs, cs, part_b);
            }
            assert!(
                same_tiles(&a_fast.0, &a.tiles) && a_fast.1 == a.grain,
                "A, case {case}"
            );
            assert!(
                same_tiles(&b_fast.0, &b.tiles) && b_fast.1 == b.grain,
                "B, case {case}"
            );
        }
    }

    #[test]
    fn grain_filled_in_later_equals_grain_packed() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for case in 0..40 {
            let (rows, cols) = (1 + rng.next() as usize % 70, 1 + rng.next() as usize % 90);
            let src = rng.matrix(rows * cols);
            let (mut a, mut b) = (
                PackedA::pack(rows, cols, &src, cols, 1),
                PackedB::pack(rows, cols, &src, cols, 1),
            );
            (a.with_grain, b.with_grain) = (false, false);
            a.repack(&src, cols, 1);
            b.repack(&src, cols, 1);
            let (la, lb) = (a.grained().into_owned(), b.grained().into_owned());
            (a.with_grain, b.with_grain) = (true, true);
            a.repack(&src, cols, 1);
            b.repack(&src, cols, 1);
            assert!(
                la.grain == a.grain && la.tile_grain == a.tile_grain,
                "A, case {case}"
            );
            assert!(
                lb.grain == b.grain && lb.tile_grain == b.tile_grain,
                "B, case {case}"
            );
        }
    }

    #[test]
    fn portable_kernel_variants_agree() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        for case in 0..60 {
            let (m, k, n) = (
                1 + rng.next() as usize % 40,
                1 + rng.next() as usize % 100,
                1 + rng.next() as usize % 40,
            );
            let a = PackedA::pack(m, k, &rng.matrix(m * k), k, 1);
            let b = PackedB::pack(k, n, &rng.matrix(k * n), n, 1);
            // The kernels below read the grain, which gemm_bf16_portable fills in first.
            let (a, b) = (a.grained().into_owned(), b.grained().into_owned());
            let old = rng.matrix(m * n);
            let accumulate = case % 2 == 0;
            let run = |f: &dyn Fn(&mut [f32])| {
                let mut c = old.clone();
                f(&mut c);
                c.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            };
            let generic = run(&|c| portable::gemm_generic(&a, &b, c, n, 1, accumulate));
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                assert_eq!(
                    generic,
                    run(&|c| unsafe { portable::gemm_avx2(&a, &b, c, n, 1, accumulate) }),
                    "case {case}"
                );
            }
            if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq") {
                assert_eq!(
                    generic,
                    run(&|c| unsafe { portable::gemm_avx512(&a, &b, c, n, 1, accumulate) }),
                    "case {case}"
                );
            }
        }
    }
}
