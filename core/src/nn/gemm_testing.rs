//! What the GEMM tests share: random operand layouts and values, and matrixmultiply's product
//! as the reference the own kernels are held to bit for bit.

use rand::{Rng, RngExt};

/// A `rows x cols` operand at a random layout: column-major or row-major, with padding
/// between lines; returns (rs, cs, len).
pub(crate) fn layout(rng: &mut impl Rng, rows: usize, cols: usize) -> (usize, usize, usize) {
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
