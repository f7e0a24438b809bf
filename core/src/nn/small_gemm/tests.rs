//! The small products against matrixmultiply and the scalar chains, and the kernels against each other.

use super::try_small;
use crate::nn::gemm_testing::{values, RandomProduct};
use crate::nn::Strided;
use rand::{RngExt, SeedableRng};

/// Every product the kernel takes equals a scalar evaluation of its chains and
/// matrixmultiply's FMA kernels bit for bit (and leaves the gaps between C's lines alone);
/// a product it declines is left untouched.
#[test]
fn small_products_equal_matrixmultiply_bit_for_bit() {
    #[cfg(target_arch = "x86_64")]
    if !is_x86_feature_detected!("fma") {
        println!("no FMA: matrixmultiply rounds each product here, nothing to compare");
        return;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let (mut taken, mut declined) = (0, 0);
    for case in 0..3000 {
        let m = rng.random_range(1..300);
        let k = if case % 3 == 0 {
            rng.random_range(1..300)
        } else {
            rng.random_range(1..40)
        };
        let n = if case % 2 == 0 {
            rng.random_range(1..20)
        } else {
            rng.random_range(1..90)
        };
        let product = RandomProduct::new(&mut rng, (m, k, n), false);
        let want = product.by_matrixmultiply();
        // SAFETY: the operands were allocated with these layouts.
        let (took, got) =
            product.by(|alpha, a, b, beta, c| unsafe { try_small(alpha, a, b, beta, c) });
        let case = product.to_string();
        if took {
            taken += 1;
            let ((a, (rsa, csa)), (b, (rsb, csb))) = (&product.a, &product.b);
            let (c0, (rsc, csc)) = &product.c0;
            let at = |i: usize, j: usize, rs: usize, cs: usize| i * rs + j * cs;
            let chains = |i: usize, j: usize| {
                (0..k).fold(0f32, |s, kk| {
                    a[at(i, kk, *rsa, *csa)].mul_add(b[at(kk, j, *rsb, *csb)], s)
                })
            };
            let mut reference = c0.clone();
            for i in 0..m {
                for j in 0..n {
                    let y = &mut reference[at(i, j, *rsc, *csc)];
                    *y = if product.beta == 1.0 {
                        *y + chains(i, j)
                    } else {
                        chains(i, j)
                    };
                }
            }
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&reference), bits(&got), "the chains, {case}");
            // matrixmultiply's AVX2 kernel computes edge tiles into a zeroed buffer,
            // fma(1, chain, +0), which turns a -0 chain (a negative product that
            // underflowed) into +0 before C is added; its AVX-512 kernel keeps the sign.
            #[cfg(target_arch = "x86_64")]
            let zero_sign_lost = !is_x86_feature_detected!("avx512f");
            #[cfg(not(target_arch = "x86_64"))]
            let zero_sign_lost = false;
            let agrees = |x: &f32, y: &f32| {
                x.to_bits() == y.to_bits() || (zero_sign_lost && *x == 0.0 && *y == 0.0)
            };
            assert!(
                want.iter().zip(&got).all(|(x, y)| agrees(x, y)),
                "matrixmultiply, {case}"
            );
        } else {
            declined += 1;
            let c0 = &product.c0.0;
            assert!(c0.iter().zip(&got).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
    }
    assert!(
        taken > 500 && declined > 500,
        "taken {taken}, declined {declined}"
    );
}

/// The portable chains equal the AVX2 and AVX-512 ones (each where the CPU has it) bit for
/// bit, gaps between C's columns kept: with A by columns, and for AVX-512 by rows (AVX2 takes
/// A by rows transposed to columns, which the first test covers).
#[cfg(target_arch = "x86_64")]
#[test]
fn portable_products_equal_vector_products() {
    let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
    let avx512 = is_x86_feature_detected!("avx512f");
    if !avx2 && !avx512 {
        println!(
            "neither AVX2 + FMA nor AVX-512F: nothing to compare the portable product against"
        );
        return;
    }
    let same = |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(x, y)| x.to_bits() == y.to_bits());
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    for _ in 0..500 {
        let (m, k, n) = (
            rng.random_range(1..300),
            rng.random_range(1..70),
            rng.random_range(1..5),
        );
        let (lda, ldc) = (m + rng.random_range(0..3), m + rng.random_range(0..3));
        let a = values(&mut rng, (k - 1) * lda + m, false);
        let b = values(&mut rng, k * n, false);
        let c0 = values(&mut rng, (n - 1) * ldc + m, false);
        let accumulate = rng.random_bool(0.5);
        let mut want = c0.clone();
        let b_at = |kk: usize, j: usize| b[j * k + kk];
        let dims = (m, n, ldc);
        super::product_portable(&a, lda, k, b_at, &mut want, dims, accumulate);
        if avx2 {
            let mut got = c0.clone();
            // SAFETY: the CPU has AVX2 and FMA.
            unsafe { super::avx2::product_avx2(&a, lda, k, b_at, &mut got, dims, accumulate) };
            assert!(same(&want, &got), "AVX2: {m}x{k}x{n}");
        }
        if !avx512 {
            continue;
        }
        let mut got = c0.clone();
        // SAFETY: the CPU has AVX-512F.
        unsafe { super::product_avx512(&a, lda, k, b_at, &mut got, dims, accumulate) };
        assert!(same(&want, &got), "AVX-512: {m}x{k}x{n}");
        // The same chains with A given by rows (K up to 256 here).
        let k = rng.random_range(1..257);
        let lda = k + rng.random_range(0..3);
        let a = values(&mut rng, (m - 1) * lda + k, false);
        let b = values(&mut rng, k * n, false);
        let (mut want, mut got) = (want.clone(), want);
        let b_at = |kk: usize, j: usize| b[j * k + kk];
        super::product_rows_portable(&a, lda, k, b_at, &mut want, dims, accumulate);
        // SAFETY: the CPU has AVX-512F.
        unsafe { super::product_rows_avx512(&a, lda, k, b_at, &mut got, dims, accumulate) };
        assert!(same(&want, &got), "AVX-512 rows: {m}x{k}x{n}");
    }
}

/// The layers' small shapes are all taken: the K = 7 input layer forward, its weight
/// gradient (N = 7), the 256 -> 1 head's weight and input gradients, both heads' forward
/// (A with contiguous rows once transposed) and the 256 -> 2 head's weight gradient (a
/// staged C).
#[test]
fn the_layers_small_shapes_are_taken() {
    let (a, b) = (vec![0.5f32; 256 * 64], vec![0.25f32; 256 * 64]);
    let mut c = vec![0f32; 256 * 64];
    // (m, k, n, A strides, B strides, C strides)
    let shapes = [
        (256, 7, 64, (1, 256), (1, 7), (1, 256)),
        (256, 64, 7, (1, 256), (7, 1), (1, 256)),
        (1, 64, 256, (1, 1), (256, 1), (1, 1)),
        (256, 1, 64, (1, 1), (1, 1), (1, 256)),
        (256, 2, 64, (2, 1), (1, 2), (1, 256)),
        (1, 256, 64, (1, 1), (1, 256), (1, 1)),
        (2, 256, 64, (1, 2), (1, 256), (1, 2)),
        (2, 64, 256, (1, 2), (256, 1), (1, 2)),
    ];
    for (m, k, n, sa, sb, sc) in shapes {
        // SAFETY: every operand fits in 256 x 64 elements.
        // SAFETY: the operands were allocated with these layouts.
        let took = unsafe {
            try_small(
                1.0,
                Strided::new(a.as_ptr(), (m, k), sa),
                Strided::new(b.as_ptr(), (k, n), sb),
                1.0,
                Strided::new(c.as_mut_ptr(), (m, n), sc),
            )
        };
        assert!(took, "{m}x{k}x{n} declined");
    }
}
