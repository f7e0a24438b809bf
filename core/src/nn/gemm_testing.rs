//! What the GEMM tests share: random products (operand layouts and values), and
//! matrixmultiply's product as the reference the own kernels are held to bit for bit.

use rand::{Rng, RngExt};

use super::{Operand, OperandMut, Strided};

/// A random `C = A B + beta C` of given sizes: A, B and C at random layouts
/// ([`layout`]), with signed zeros and tiny values ([`values`]), beta 0 or 1.
pub(crate) struct RandomProduct {
    /// (m, k, n).
    pub dims: (usize, usize, usize),
    /// A and its (row, column) strides.
    pub a: (Vec<f32>, (usize, usize)),
    /// B and its strides.
    pub b: (Vec<f32>, (usize, usize)),
    /// C before the product, and its strides.
    pub c0: (Vec<f32>, (usize, usize)),
    /// 0 or 1.
    pub beta: f32,
}

impl RandomProduct {
    /// A product of `dims`, its values mostly tiny when `tiny`.
    pub(crate) fn new(rng: &mut impl Rng, (m, k, n): (usize, usize, usize), tiny: bool) -> Self {
        let (rsa, csa, la) = layout(rng, m, k);
        let (rsb, csb, lb) = layout(rng, k, n);
        let (rsc, csc, lc) = layout(rng, m, n);
        let (a, b) = (values(rng, la, tiny), values(rng, lb, tiny));
        let beta = if rng.random_bool(0.5) { 1.0 } else { 0.0 };
        let c0 = values(rng, lc, tiny);
        Self {
            dims: (m, k, n),
            a: (a, (rsa, csa)),
            b: (b, (rsb, csb)),
            c0: (c0, (rsc, csc)),
            beta,
        }
    }

    /// C after the product by matrixmultiply.
    pub(crate) fn by_matrixmultiply(&self) -> Vec<f32> {
        let mut c = self.c0.0.clone();
        let ((a, sa), (b, sb)) = (&self.a, &self.b);
        sgemm(self.dims, a, *sa, b, *sb, self.beta, &mut c, self.c0.1);
        c
    }

    /// `gemm(alpha 1, A, B, beta, C)` on a copy of C's start: whether it took the product,
    /// and C after it.
    pub(crate) fn by(
        &self,
        gemm: impl FnOnce(f32, Operand<f32>, Operand<f32>, f32, OperandMut<f32>) -> bool,
    ) -> (bool, Vec<f32>) {
        let (m, k, n) = self.dims;
        let mut c = self.c0.0.clone();
        let took = gemm(
            1.0,
            Strided::new(self.a.0.as_ptr(), (m, k), self.a.1),
            Strided::new(self.b.0.as_ptr(), (k, n), self.b.1),
            self.beta,
            Strided::new(c.as_mut_ptr(), (m, n), self.c0.1),
        );
        (took, c)
    }
}

impl std::fmt::Display for RandomProduct {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let ((m, k, n), sa, sb, sc) = (self.dims, self.a.1, self.b.1, self.c0.1);
        write!(
            f,
            "{m}x{k}x{n}, A {sa:?}, B {sb:?}, C {sc:?}, beta {}",
            self.beta
        )
    }
}

/// A `rows x cols` operand at a random layout: column-major or row-major, with padding
/// between lines; returns (rs, cs, len).
fn layout(rng: &mut impl Rng, rows: usize, cols: usize) -> (usize, usize, usize) {
    let pad = if rng.random_bool(0.5) {
        0
    } else {
        rng.random_range(1..4)
    };
    if rng.random_bool(0.5) {
        (1, rows + pad, (rows + pad) * cols)
    } else {
        (cols + pad, 1, (cols + pad) * rows)
    }
}

/// Values with signed zeros and tiny ones (whose products underflow to signed zeros), mostly
/// tiny when `tiny`.
pub(crate) fn values(rng: &mut impl Rng, len: usize, tiny: bool) -> Vec<f32> {
    (0..len)
        .map(|_| match rng.random_range(0..10) {
            0 => 0.0,
            1 => -0.0,
            2 => rng.random_range(-1e-30..1e-30),
            _ if tiny => rng.random_range(-1e-30..1e-30),
            _ => rng.random_range(-2.0..2.0),
        })
        .collect()
}

/// `C = A B + beta C` by matrixmultiply.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sgemm(
    (m, k, n): (usize, usize, usize),
    a: &[f32],
    (rsa, csa): (usize, usize),
    b: &[f32],
    (rsb, csb): (usize, usize),
    beta: f32,
    c: &mut [f32],
    (rsc, csc): (usize, usize),
) {
    // SAFETY: the operands were allocated with these layouts.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            rsc as isize,
            csc as isize,
        )
    }
}
