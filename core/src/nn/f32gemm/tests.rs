//! The panel path against matrixmultiply, bit for bit, and the learner's products taking it.

use rand::{RngExt, SeedableRng};

use super::{available, try_gemm, Panels, KC};
use crate::nn::gemm_testing::{sgemm, values, RandomProduct};
use crate::nn::{Activation, Dense, PackKind, Strided, WeightPacks};

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The first index where `want` and `got` differ in their bits, with both values.
fn first_difference(want: &[f32], got: &[f32]) -> Option<(usize, f32, f32)> {
    let at = want
        .iter()
        .zip(got)
        .position(|(w, g)| w.to_bits() != g.to_bits())?;
    Some((at, want[at], got[at]))
}

/// Random shapes (edge tiles in every direction, K from 1 past two K blocks), layouts, beta 0
/// and 1, signed zeros and underflowing products, with and without flushed subnormals: every
/// product is taken and equals matrixmultiply bit for bit, gaps between C's lines kept.
#[test]
fn panel_products_equal_matrixmultiply_bit_for_bit() {
    if !available() {
        println!("no AVX2 + FMA without AVX-512 here: the panel path is not taken");
        return;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(45);
    let mut edge_zeros = 0;
    for case in 0..1500 {
        let dim = |rng: &mut rand::rngs::StdRng| match rng.random_range(0..4) {
            0 => rng.random_range(1..20),
            1 => 8 * rng.random_range(1..40),
            _ => rng.random_range(1..300),
        };
        let (m, n) = (dim(&mut rng), dim(&mut rng));
        let k = match case % 4 {
            0 => rng.random_range(KC + 1..2 * KC + 100),
            1 => rng.random_range(1..4),
            _ => rng.random_range(1..KC + 1),
        };
        let product = RandomProduct::new(&mut rng, (m, k, n), case % 5 == 0);
        let _flush = (case % 2 == 0).then(crate::fpmode::FlushDenormals::enable);
        let want = product.by_matrixmultiply();
        // SAFETY: the operands were allocated with these layouts.
        let (took, got) =
            product.by(|alpha, a, b, beta, c| unsafe { try_gemm(alpha, a, b, beta, c, None) });
        let case = product.to_string();
        assert!(took, "declined: {case}");
        assert_eq!(first_difference(&want, &got), None, "{case}");
        // How often a -0 in C came out +0 (in the edge tiles, `+ (+0)` decides such signs).
        edge_zeros += usize::from(product.beta == 1.0)
            * want
                .iter()
                .zip(&product.c0.0)
                .filter(|(w, c)| **w == 0.0 && c.is_sign_negative() && w.is_sign_positive())
                .count();
    }
    assert!(
        edge_zeros > 0,
        "no case exercised the edge tiles' signed zeros"
    );
}

/// Products the path cannot take as matrixmultiply would are declined untouched.
#[test]
fn other_products_are_declined() {
    if !available() {
        return;
    }
    let (a, b) = (vec![1f32; 64], vec![1f32; 64]);
    let mut c = vec![3f32; 64];
    // (alpha, beta, C strides): alpha 2, beta 0.5, C with neither lines contiguous.
    for (alpha, beta, sc) in [(2.0, 0.0, (1, 8)), (1.0, 0.5, (1, 8)), (1.0, 1.0, (2, 16))] {
        // SAFETY: every operand fits in 64 elements.
        let took = unsafe {
            try_gemm(
                alpha,
                Strided::new(a.as_ptr(), (4, 8), (1, 4)),
                Strided::new(b.as_ptr(), (8, 4), (1, 8)),
                beta,
                Strided::new(c.as_mut_ptr(), (4, 4), sc),
                None,
            )
        };
        assert!(!took);
    }
    assert!(c.iter().all(|&v| v == 3.0));
}

/// A layer's forward and input-gradient products read its packed weights (W and W^T as A),
/// with the results of packing them then.
#[test]
fn packed_weights_stand_in_for_the_weights() {
    if !available() {
        return;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(46);
    let (outputs, inputs, batch) = (80, 300, 24);
    let layer = Dense {
        input_blocks: vec![inputs],
        outputs,
        activation: Activation::Linear,
        offset: 5,
    };
    let params = values(&mut rng, 5 + layer.num_params(), false);
    let packs = WeightPacks::new([&layer], &params, true, PackKind::F32);
    let w = &params[5..];
    let x = values(&mut rng, inputs * batch, false);
    let dz = values(&mut rng, outputs * batch, false);
    crate::nn::layout_clock::start();
    // Forward: Y = W X (W column-major outputs x inputs); input gradient: dX = W^T dZ.
    for (a, (m, k), sa, b, sb) in [
        (w, (outputs, inputs), (1, outputs), &x, (1, inputs)),
        (w, (inputs, outputs), (outputs, 1), &dz, (1, outputs)),
    ] {
        let n = batch;
        let mut want = vec![0f32; m * n];
        sgemm((m, k, n), a, sa, b, sb, 0.0, &mut want, (1, m));
        let mut got = vec![1f32; m * n];
        // SAFETY: the operands have these shapes and layouts.
        let took = unsafe {
            try_gemm(
                1.0,
                Strided::new(a.as_ptr(), (m, k), sa),
                Strided::new(b.as_ptr(), (k, n), sb),
                0.0,
                Strided::new(got.as_mut_ptr(), (m, n), (1, m)),
                Some((&packs, &params)),
            )
        };
        assert!(took);
        assert_eq!(first_difference(&want, &got), None);
    }
    let (_, prepacked) = crate::nn::layout_clock::stop();
    assert_eq!(prepacked, 2, "both products read the packs");
    // The packs are W^T's and W's panels.
    let fresh = Panels::pack(inputs, outputs, w, outputs, 1);
    let found = packs.find_f32(&params, w.as_ptr(), (inputs, outputs, outputs, 1));
    assert_eq!(bits(found.unwrap().panel(2)), bits(fresh.panel(2)));
}
