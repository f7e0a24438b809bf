//! AVX-512 helpers shared by the bf16 packing and the small f32 kernels: 16-dword loads and
//! stores, and 16 x 16 dword transposes (in memory and in registers).

use std::arch::x86_64::*;

/// The 16 dwords at `p` in one register.
///
/// # Safety
/// The CPU must have AVX-512F.
#[inline(always)]
pub(crate) unsafe fn load(p: &[u32; 16]) -> __m512i {
    _mm512_loadu_si512(p.as_ptr() as *const __m512i)
}

/// The register `v` into the 16 dwords at `p`.
///
/// # Safety
/// The CPU must have AVX-512F.
#[inline(always)]
pub(crate) unsafe fn store(p: &mut [u32; 16], v: __m512i) {
    _mm512_storeu_si512(p.as_mut_ptr() as *mut __m512i, v)
}

/// 16x16 dword transpose in memory (see [`transpose_registers`]).
///
/// # Safety
/// The CPU must have AVX-512F.
#[inline(always)]
pub(crate) unsafe fn transpose(t: &[[u32; 16]; 16], out: &mut [[u32; 16]; 16]) {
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
