//! The scalar types the networks run in: f32 for training, f64 for gradient checks.

use nalgebra::RealField;

use super::operand::{product_shape, Operand, OperandMut};
use super::{Products, WeightPacks};

/// A floating-point scalar usable by the networks.
pub trait Real: RealField + Copy + Default + Send + Sync + 'static {
    /// Converts from f64 (rounding for f32).
    fn of_f64(v: f64) -> Self;
    /// Converts to f64.
    fn as_f64(self) -> f64;
    /// The slice as f32 values if `Self` is f32 (the bf16 products' packed weights are f32's).
    fn f32_slice(x: &[Self]) -> Option<&[f32]>;
    /// `C = alpha A B + beta C` with matrixmultiply's kernels (any strides); for f32, large
    /// products in bf16 when the precision of `products` asks for it (their weight operand
    /// taken from `packs`, the packs and the parameters they were made from, when packed
    /// there), small ones on a direct kernel of matrixmultiply's arithmetic (the same bits), and
    /// on AVX2 + FMA without AVX-512 the other large ones on [`super::f32gemm`] (the same bits,
    /// the weight operand from `packs` when packed there).
    ///
    /// # Safety
    /// The operands' pointers must address matrices of their shapes and strides, and the span
    /// of `c` (from its first to its last element, gaps included) must not overlap the spans
    /// of `a` or `b`.
    unsafe fn gemm_raw(
        products: &mut Products,
        packs: Option<(&WeightPacks, &[f32])>,
        alpha: Self,
        a: Operand<Self>,
        b: Operand<Self>,
        beta: Self,
        c: OperandMut<Self>,
    );
}

impl Real for f32 {
    fn of_f64(v: f64) -> Self {
        v as f32
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
    fn f32_slice(x: &[Self]) -> Option<&[f32]> {
        Some(x)
    }
    unsafe fn gemm_raw(
        products: &mut Products,
        packs: Option<(&WeightPacks, &[f32])>,
        alpha: Self,
        a: Operand<Self>,
        b: Operand<Self>,
        beta: Self,
        c: OperandMut<Self>,
    ) {
        // SAFETY: forwarded from the caller.
        unsafe {
            let taken = products.try_bf16(alpha, a, b, beta, c, packs)
                || super::small_gemm::try_small(alpha, a, b, beta, c)
                || super::f32gemm::try_gemm(alpha, a, b, beta, c, packs);
            if !taken {
                let (m, k, n) = product_shape(&a, &b, &c);
                matrixmultiply::sgemm(
                    m, k, n, alpha, a.ptr, a.rs, a.cs, b.ptr, b.rs, b.cs, beta, c.ptr, c.rs, c.cs,
                )
            }
        }
    }
}

impl Real for f64 {
    fn of_f64(v: f64) -> Self {
        v
    }
    fn as_f64(self) -> f64 {
        self
    }
    fn f32_slice(_: &[Self]) -> Option<&[f32]> {
        None
    }
    unsafe fn gemm_raw(
        products: &mut Products,
        packs: Option<(&WeightPacks, &[f32])>,
        alpha: Self,
        a: Operand<Self>,
        b: Operand<Self>,
        beta: Self,
        c: OperandMut<Self>,
    ) {
        let _ = (products, packs);
        let (m, k, n) = product_shape(&a, &b, &c);
        // SAFETY: forwarded from the caller.
        unsafe {
            matrixmultiply::dgemm(
                m, k, n, alpha, a.ptr, a.rs, a.cs, b.ptr, b.rs, b.cs, beta, c.ptr, c.rs, c.cs,
            )
        }
    }
}
