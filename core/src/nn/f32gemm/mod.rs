//! The large f32 products on AVX2 + FMA without AVX-512, with each operand laid out once:
//! a weight matrix is kept in the kernel's panel layout ([`Panels`], refreshed by the pass
//! that writes it: see [`crate::nn::WeightPacks`]), B (the activations and deltas) is read in
//! place by the kernel's broadcasts, and only an A that is not a packed weight (a layer's
//! deltas in its weight gradient) is packed, once per product.
//!
//! # Arithmetic
//! The results are matrixmultiply's (`sgemm`, which takes its AVX2 FMA kernel on such a CPU)
//! bit for bit, NaN payloads aside. For every element of C, in each block of `S_KC = 256`
//! values of k (C rounded between blocks):
//!
//! ```text
//! chain = +0; for kk in block (ascending) { chain = fma(a[i][kk], b[kk][j], chain) }
//! first block, beta 0:   C = chain + (+0)
//! otherwise:             C = C + chain            in matrixmultiply's full 8 x 8 tiles
//!                        C = C + (chain + (+0))   in its edge tiles (row >= 8 floor(m / 8)
//!                                                 or column >= 8 floor(n / 8))
//! ```
//!
//! (`+ (+0)` only turns a -0 chain into +0; it is matrixmultiply's `fma(1, chain, +0)` into C
//! or into the staging buffer of an edge tile.) Its AVX-512 kernel keeps the -0 (`1 * chain`),
//! its non-FMA kernels round each product: on those CPUs the products stay with matrixmultiply
//! ([`available`]), whose results this path would not reproduce there.

#[cfg(target_arch = "x86_64")]
mod kernel;
mod panels;
#[cfg(test)]
mod tests;

use std::cell::RefCell;

pub use panels::{Panels, WIDTH};

use super::layout_clock;
use super::operand::{product_shape, Operand, OperandMut};
use super::WeightPacks;

/// matrixmultiply's K block (`S_KC`): C is rounded after each.
const KC: usize = 256;

/// matrixmultiply's tile (its AVX2 kernel's MR = NR = 8), which decides its edge tiles.
const MM_TILE: usize = 8;

thread_local! {
    /// The panels of an A that is not a packed weight.
    static SCRATCH: RefCell<Panels> = RefCell::new(Panels::pack(0, 0, &[], 1, 1));
}

/// Whether this path computes the large f32 products here: x86-64 with AVX2 and FMA and
/// without AVX-512F (where matrixmultiply takes its AVX2 FMA kernel).
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static AVAILABLE: OnceLock<bool> = OnceLock::new();
        *AVAILABLE.get_or_init(|| {
            is_x86_feature_detected!("avx2")
                && is_x86_feature_detected!("fma")
                && !is_x86_feature_detected!("avx512f")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// `C = A B + beta C` on this path, with alpha 1 and beta 0 or 1 and non-negative strides,
/// C with contiguous columns or rows; A taken from `packs` (the packs and the parameters they
/// were made from, unchanged since) when it is a weight packed there. Returns false, touching
/// nothing, when the caller must use matrixmultiply.
///
/// # Safety
/// As [`super::Real::gemm_raw`].
pub(crate) unsafe fn try_gemm(
    alpha: f32,
    a: Operand<f32>,
    b: Operand<f32>,
    beta: f32,
    c: OperandMut<f32>,
    packs: Option<(&WeightPacks, &[f32])>,
) -> bool {
    if !available() {
        return false;
    }
    if c.rs != 1 && c.cs == 1 {
        // C^T = B^T A^T: the same chains (one row of A times one column of B each), and
        // matrixmultiply's edge tiles are square, so the same elements are edges.
        // SAFETY: the same operands, viewed transposed (now with contiguous columns).
        return unsafe { try_gemm(alpha, b.t(), a.t(), beta, c.t(), packs) };
    }
    let (m, k, n) = product_shape(&a, &b, &c);
    let non_negative = [a.rs, a.cs, b.rs, b.cs, c.cs].iter().all(|&s| s >= 0);
    if alpha != 1.0
        || !(beta == 0.0 || beta == 1.0)
        || m == 0
        || k == 0
        || n == 0
        || c.rs != 1
        || !non_negative
        || (n > 1 && (c.cs as usize) < m)
    {
        return false;
    }
    let (rsa, csa) = (a.rs as usize, a.cs as usize);
    // A^T (K x M) is what a pack holds: a weight W (A = W) packed forward, or W^T backward.
    let packed = packs.and_then(|(packs, params)| packs.find_f32(params, a.ptr, (k, m, csa, rsa)));
    // SAFETY: the caller's operands (see gemm_raw's contract).
    unsafe {
        match packed {
            Some(panels) => {
                layout_clock::count_prepacked();
                run(panels, b, beta, c, (m, k, n))
            }
            None => SCRATCH.with(|scratch| {
                let scratch = &mut *scratch.borrow_mut();
                let len = (k - 1) * csa + (m - 1) * rsa + 1;
                // SAFETY: A's elements lie in these.
                let src = std::slice::from_raw_parts(a.ptr, len);
                layout_clock::timed(|| scratch.pack_into(k, m, src, csa, rsa));
                run(scratch, b, beta, c, (m, k, n))
            }),
        }
    }
    true
}

/// Never called: [`available`] is false off x86-64.
///
/// # Safety
/// None needed.
#[cfg(not(target_arch = "x86_64"))]
unsafe fn run(_: &Panels, _: Operand<f32>, _: f32, _: OperandMut<f32>, _: (usize, usize, usize)) {
    unreachable!("the f32 panel path runs on x86-64 only")
}

/// The product from A^T's panels: K blocks, then panels of A's rows, then tiles of C's columns.
///
/// # Safety
/// B and C as [`try_gemm`] checked them, `panels` A^T of the product's shape.
#[cfg(target_arch = "x86_64")]
unsafe fn run(
    panels: &Panels,
    b: Operand<f32>,
    beta: f32,
    c: OperandMut<f32>,
    (m, k, n): (usize, usize, usize),
) {
    assert_eq!((panels.k(), panels.n()), (k, m));
    let (m_full, n_full) = (m / MM_TILE * MM_TILE, n / MM_TILE * MM_TILE);
    let ldc = c.cs as usize;
    for k0 in (0..k).step_by(KC) {
        let kc = KC.min(k - k0);
        let accumulate = k0 > 0 || beta == 1.0;
        for p in 0..m.div_ceil(WIDTH) {
            let r0 = p * WIDTH;
            let rows = WIDTH.min(m - r0);
            let a = panels.panel(p)[k0 * WIDTH..].as_ptr();
            for j0 in (0..n).step_by(kernel::NR) {
                let cols = kernel::NR.min(n - j0);
                let e = kernel::Epilogue {
                    accumulate,
                    edge_row: m_full.saturating_sub(r0).min(WIDTH),
                    edge_col: n_full.saturating_sub(j0).min(cols),
                };
                let bp = b
                    .ptr
                    .wrapping_offset(k0 as isize * b.rs + j0 as isize * b.cs);
                let cp = c.ptr.wrapping_add(r0 + j0 * ldc);
                // SAFETY: the CPU has AVX2 and FMA (`available`); the tile's rows, columns and
                // K block lie inside the operands.
                unsafe { kernel::tile_of(cols, kc, a, (bp, b.rs, b.cs), (cp, ldc), rows, e) }
            }
        }
    }
}
