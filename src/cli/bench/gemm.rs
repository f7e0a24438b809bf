//! The matrix-product rates of `auvtrack bench gemm`: the bf16 kernels (AMX and portable)
//! and the small f32 kernels against matrixmultiply.

use std::time::Instant;

use rand::RngExt;

use crate::rng::{stream, Stream};

use super::measure::median_secs;

/// Seconds per call of `f`: the median over `reps` samples of enough calls to last ~20 ms.
fn per_call(reps: usize, mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    f();
    let calls = (0.02 / t.elapsed().as_secs_f64().max(1e-7)).max(1.0) as usize;
    median_secs(reps, || (0..calls).for_each(|_| f())).0 / calls as f64
}

/// One shape's GFLOP/s: (M, K, N), AMX, portable bf16, f32 sgemm.
pub type GemmRate = ((usize, usize, usize), f64, f64, f64);

/// The rates for the update's shapes, and the microseconds of packing a 256 x 256 operand.
pub fn gemm_rates(reps: usize) -> (Vec<GemmRate>, f64) {
    use crate::nn::bf16gemm::{amx_available, gemm_bf16_amx, gemm_bf16_portable, PackedA, PackedB};
    use crate::nn::{Products, Real, Strided};
    let amx = amx_available();
    let data = |n: usize, seed: u64| -> Vec<f32> {
        let mut rng = stream(seed, Stream::Init);
        (0..n).map(|_| rng.random_range(-0.5..0.5)).collect()
    };
    let shapes = [
        (64, 256, 256),
        (256, 64, 256),
        (256, 256, 64),
        (64, 512, 256),
        (512, 64, 256),
        (256, 64, 512),
    ];
    let rows = shapes
        .into_iter()
        .map(|(m, k, n)| {
            let (x, y) = (data(m * k, 1), data(k * n, 2));
            let (a, b) = (PackedA::pack(m, k, &x, k, 1), PackedB::pack(k, n, &y, n, 1));
            // Aligned as the learner's outputs are (see nn::AlignedVec).
            let mut c = crate::nn::AlignedVec::<f32>::zeros(m * n);
            let flop = 2.0 * (m * k * n) as f64;
            let gflops = |secs: f64| flop / secs / 1e9;
            let amx_rate = if amx {
                gflops(per_call(reps, || {
                    gemm_bf16_amx(&a, &b, &mut c, n, 1, false)
                }))
            } else {
                f64::NAN
            };
            let portable = gflops(per_call(reps, || {
                gemm_bf16_portable(&a, &b, &mut c, n, 1, false)
            }));
            // SAFETY: row-major m x k, k x n and m x n buffers of exactly these sizes.
            let sgemm = gflops(per_call(reps, || unsafe {
                f32::gemm_raw(
                    &mut Products::default(),
                    None,
                    1.0,
                    Strided::new(x.as_ptr(), (m, k), (k, 1)),
                    Strided::new(y.as_ptr(), (k, n), (n, 1)),
                    0.0,
                    Strided::new(c.as_mut_ptr(), (m, n), (n, 1)),
                )
            }));
            ((m, k, n), amx_rate, portable, sgemm)
        })
        .collect();
    let src = data(256 * 256, 3);
    let mut packed = PackedB::pack(256, 256, &src, 256, 1);
    let pack_us = per_call(reps, || packed.repack(&src, 256, 1)) * 1e6;
    (rows, pack_us)
}

/// One small product's shape (M, K, N) and layout (A, B, C strides), as a layer calls it,
/// with a name.
type SmallShape = (&'static str, (usize, usize, usize), [(usize, usize); 3]);

/// One small product's rates: name, (M, K, N), GFLOP/s of the direct kernel and of
/// matrixmultiply.
pub type SmallRate = (&'static str, (usize, usize, usize), f64, f64);

/// The layers' small f32 products: GFLOP/s of `Real::gemm_raw` (the direct kernel) and of
/// matrixmultiply on the same operands.
pub fn small_rates(reps: usize) -> Vec<SmallRate> {
    use crate::nn::{AlignedVec, Products, Real, Strided};
    let shapes: [SmallShape; 5] = [
        (
            "input layer forward",
            (256, 7, 64),
            [(1, 256), (1, 7), (1, 256)],
        ),
        (
            "input layer weight gradient",
            (256, 64, 7),
            [(1, 256), (7, 1), (1, 256)],
        ),
        (
            "action branch forward",
            (256, 2, 64),
            [(1, 256), (1, 2), (1, 256)],
        ),
        (
            "critic head forward",
            (1, 256, 64),
            [(1, 1), (1, 256), (1, 1)],
        ),
        (
            "actor head weight gradient",
            (2, 64, 256),
            [(1, 2), (256, 1), (1, 2)],
        ),
    ];
    let mut rng = stream(4, Stream::Init);
    shapes
        .into_iter()
        .map(|(name, (m, k, n), [sa, sb, sc])| {
            let mut data = |len: usize| -> AlignedVec<f32> {
                let v: Vec<f32> = (0..len).map(|_| rng.random_range(-0.5..0.5)).collect();
                AlignedVec::from_slice(&v)
            };
            let extent = |(rows, cols): (usize, usize), (rs, cs): (usize, usize)| {
                (rows - 1) * rs + (cols - 1) * cs + 1
            };
            let (a, b) = (data(extent((m, k), sa)), data(extent((k, n), sb)));
            let mut c = data(extent((m, n), sc));
            let flop = 2.0 * (m * k * n) as f64;
            // SAFETY (both): the operands were allocated with these shapes and strides.
            let direct = per_call(reps, || unsafe {
                f32::gemm_raw(
                    &mut Products::default(),
                    None,
                    1.0,
                    Strided::new(a.as_ptr(), (m, k), sa),
                    Strided::new(b.as_ptr(), (k, n), sb),
                    1.0,
                    Strided::new(c.as_mut_ptr(), (m, n), sc),
                )
            });
            let stride = |s: usize| s as isize;
            let mm = per_call(reps, || unsafe {
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    stride(sa.0),
                    stride(sa.1),
                    b.as_ptr(),
                    stride(sb.0),
                    stride(sb.1),
                    1.0,
                    c.as_mut_ptr(),
                    stride(sc.0),
                    stride(sc.1),
                )
            });
            (name, (m, k, n), flop / direct / 1e9, flop / mm / 1e9)
        })
        .collect()
}
