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
//! * Call [`choose_amx`] once from the main thread before starting worker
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

#[cfg(target_arch = "x86_64")]
mod amx;
mod model;
mod pack;
mod packed;
mod portable;
#[cfg(all(test, target_arch = "x86_64"))]
mod tests;

use pack::*;
pub use packed::{PackedA, PackedB};

/// Round f32 to bf16 (round-to-nearest-even; NaN stays NaN), as the bits of a bf16.
///
/// NaNs keep their sign and upper payload bits and are made quiet (a NaN whose
/// payload lies only in the dropped bits would otherwise become infinity).
/// Finite values too large for bf16 round to infinity.
/// (The `half` crate's rounding; `tests/bf16_rounding.rs` checks it against an independent
/// reference.)
#[inline]
pub fn bf16_from_f32(x: f32) -> u16 {
    half::bf16::from_f32(x).to_bits()
}

/// Widen bf16 bits to the f32 of the same value (exact, signalling NaNs included: `half`
/// quiets them when widening, while the hardware reads an operand's bits as they are).
#[inline]
pub fn f32_from_bf16(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// The environment variable that, set to `1`, keeps the bf16 products off AMX (the
/// binary and the binding read it at start and pass what it says to [`choose_amx`]).
pub const NO_AMX_VAR: &str = "AUVTRACK_NO_AMX";

/// Whether a value of [`NO_AMX_VAR`] (None: unset) allows AMX.
pub fn amx_allowed_by(no_amx: Option<&std::ffi::OsStr>) -> bool {
    no_amx.is_none_or(|v| v != "1")
}

static AMX: OnceLock<bool> = OnceLock::new();

/// Decides once per process whether the bf16 products run on AMX: with `allow`, when AMX-BF16
/// can run here (CPUID leaf 7 sub-leaf 0 EDX bits 22 AMX-BF16 and 24 AMX-TILE, OSXSAVE + XCR0
/// bits 17 and 18 XTILECFG and XTILEDATA, and the Linux permission request succeeded); never
/// without. Linux grants the tile state per process, so call it from the main thread before
/// worker threads start. The first call decides; later calls return its answer.
pub fn choose_amx(allow: bool) -> bool {
    *AMX.get_or_init(|| allow && amx::detect_and_enable())
}

/// Whether the bf16 products run on AMX in this process: as [`choose_amx`] decided, or, if
/// nothing chose before, whenever this CPU and Linux allow it.
pub fn amx_available() -> bool {
    choose_amx(true)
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
