//! The scalar types the networks run in: f32 for training, f64 for gradient checks.

use nalgebra::RealField;

/// A floating-point scalar usable by the networks.
pub trait Real: RealField + Copy + Default + Send + Sync + 'static {
    /// Converts from f64 (rounding for f32).
    fn of_f64(v: f64) -> Self;
    /// Converts to f64.
    fn as_f64(self) -> f64;
    /// The slice as f32 values if `Self` is f32 (the bf16 products' packed weights are f32's).
    fn f32_slice(x: &[Self]) -> Option<&[f32]>;
    /// `C = alpha A B + beta C` with matrixmultiply's kernels (`A` is m x k, `B` k x n, `C`
    /// m x n; strides in elements, any layout).
    ///
    /// # Safety
    /// The pointers must address matrices of these shapes and strides, and `c` must not
    /// overlap `a` or `b`.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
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
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded from the caller.
        unsafe {
            let bf16 = super::precision::try_bf16(
                m,
                k,
                n,
                alpha,
                a,
                (rsa, csa),
                b,
                (rsb, csb),
                beta,
                c,
                (rsc, csc),
            );
            let small = || {
                super::small_gemm::try_small(
                    m,
                    k,
                    n,
                    alpha,
                    a,
                    (rsa, csa),
                    b,
                    (rsb, csb),
                    beta,
                    c,
                    (rsc, csc),
                )
            };
            if !bf16 && !small() {
                matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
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
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded from the caller.
        unsafe {
            matrixmultiply::dgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
        }
    }
}
