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
    /// The ReLU's backward step: `dy` zeroed (+0) where `y <= 0`, kept elsewhere (NaN too).
    fn relu_backprop(y: &[Self], dy: &mut [Self]) {
        relu_backprop_scalar(y, dy)
    }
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
    fn relu_backprop(y: &[Self], dy: &mut [Self]) {
        // The compiler makes the loop above masked stores, which AMD cores run an order of
        // magnitude slower than a select and a whole store.
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX.
            return unsafe { relu_backprop_avx(y, dy) };
        }
        relu_backprop_scalar(y, dy)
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

/// [`Real::relu_backprop`] for f32, 8 elements a step: `dy & !(y <= 0)` (an ordered compare:
/// a NaN y keeps its gradient, as the scalar loop does).
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn relu_backprop_avx(y: &[f32], dy: &mut [f32]) {
    use std::arch::x86_64::*;
    let n = y.len().min(dy.len());
    let whole = n / 8 * 8;
    for i in (0..whole).step_by(8) {
        // SAFETY: elements i..i + 8 < n of both slices.
        unsafe {
            let v = _mm256_loadu_ps(y.as_ptr().add(i));
            let d = _mm256_loadu_ps(dy.as_ptr().add(i));
            let dead = _mm256_cmp_ps::<_CMP_LE_OQ>(v, _mm256_setzero_ps());
            _mm256_storeu_ps(dy.as_mut_ptr().add(i), _mm256_andnot_ps(dead, d));
        }
    }
    relu_backprop_scalar(&y[whole..n], &mut dy[whole..n])
}

/// [`Real::relu_backprop`] element by element.
fn relu_backprop_scalar<T: Real>(y: &[T], dy: &mut [T]) {
    for (d, &v) in dy.iter_mut().zip(y) {
        if v <= T::zero() {
            *d = T::zero();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{relu_backprop_scalar, Real};

    /// f32's ReLU step (8 lanes at a time where the CPU has AVX) zeroes exactly what the scalar
    /// step does, bit for bit: at y = +0, -0 and below, not at NaN or above, with +0 written,
    /// for every length of tail.
    #[test]
    fn the_vector_relu_step_equals_the_scalar_one() {
        let ys = [
            1.0f32,
            0.0,
            -0.0,
            -1e-40,
            1e-40,
            f32::NAN,
            -f32::NAN,
            -3.0,
            f32::INFINITY,
        ];
        for n in 0..40 {
            let y: Vec<f32> = (0..n).map(|i| ys[(i * 7 + n) % ys.len()]).collect();
            let dy0: Vec<f32> = (0..n)
                .map(|i| if i % 3 == 0 { -0.5 } else { 2.0 })
                .collect();
            let (mut want, mut got) = (dy0.clone(), dy0.clone());
            relu_backprop_scalar(&y, &mut want);
            f32::relu_backprop(&y, &mut got);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&want), bits(&got), "length {n}, y {y:?}");
            let kept = y.iter().filter(|v| v.is_nan() || **v > 0.0).count();
            let unchanged = want
                .iter()
                .zip(&dy0)
                .filter(|(w, d)| w.to_bits() == d.to_bits());
            assert_eq!(unchanged.count(), kept, "length {n}");
        }
    }
}
