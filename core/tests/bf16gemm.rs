mod common;

use auvtrack_core::nn::bf16gemm::{
    amx_available, gemm_bf16, gemm_bf16_amx, gemm_bf16_portable, PackedA, PackedB,
};
use common::{c_value, operand, ref_gemm, value, Rng, Strided, KINDS};

type Kernel = fn(&PackedA, &PackedB, &mut [f32], usize, usize, bool);

/// Kernels to test: dispatch and portable always, AMX where it can run.
fn kernels() -> Vec<(&'static str, Kernel)> {
    let mut k: Vec<(&'static str, Kernel)> =
        vec![("dispatch", gemm_bf16), ("portable", gemm_bf16_portable)];
    if amx_available() {
        k.push(("amx", gemm_bf16_amx));
    } else {
        static NOTE: std::sync::Once = std::sync::Once::new();
        NOTE.call_once(|| {
            println!(
                "AMX not available: testing the portable kernel only (AMX comparisons skipped)"
            )
        });
    }
    k
}

/// Runs `kernel` on C (m x n, row-major `c_old`) stored in a random layout
/// with NaN-filled gaps; checks the gaps are untouched; returns C row-major.
fn run(
    rng: &mut Rng,
    kernel: Kernel,
    a: &PackedA,
    b: &PackedB,
    c_old: &[f32],
    accumulate: bool,
) -> Vec<f32> {
    let (m, n) = (a.m(), b.n());
    let c = Strided::new(rng, m, n, |_| 0.0);
    let (rs, cs) = (c.rs, c.cs);
    let gap = 0x7fc0_beefu32;
    let mut buf = vec![f32::from_bits(gap); c.data.len() + 3];
    for i in 0..m {
        for j in 0..n {
            buf[i * rs + j * cs] = c_old[i * n + j];
        }
    }
    kernel(a, b, &mut buf, rs, cs, accumulate);
    let mut out = vec![0f32; m * n];
    for i in 0..m {
        for j in 0..n {
            out[i * n + j] = buf[i * rs + j * cs];
            buf[i * rs + j * cs] = f32::from_bits(gap);
        }
    }
    assert!(
        buf.iter().all(|x| x.to_bits() == gap),
        "kernel wrote outside C"
    );
    out
}

/// A shape dimension in 1..=max, biased towards tile boundaries.
fn dim(rng: &mut Rng, max: usize, tile: usize) -> usize {
    match rng.below(3) {
        0 => rng.range(1, max),
        _ => {
            let t = rng.range(1, (max / tile).max(1)) * tile;
            (t + rng.range(0, 2)).saturating_sub(1).clamp(1, max)
        }
    }
}

/// Against an f64 reference computed from the same bf16-rounded inputs (and
/// all kernels bit-identical to each other on these larger shapes).
///
/// Error bound: every product of two bf16 is exact in f32, so rounding errors
/// come only from the additions. A product reaches C through at most 16 FMAs
/// of its chain, the e + o sum and one C += t per remaining K chunk, so at most
/// L = 17 + ceil(K/32) roundings of relative size u = 2^-24. The classical
/// recursive-summation bound gives |C - C_exact| <= gamma_L * (|C_old| + sum |a_i b_i|),
/// gamma_L = L*u / (1 - L*u) <= 1.01 * L * u for the shapes here.
#[test]
fn matches_f64_reference_on_random_shapes() {
    let mut rng = Rng(1);
    let kernels = kernels();
    let cases = if cfg!(debug_assertions) { 12 } else { 60 };
    for case in 0..cases {
        let (m, k, n) = (
            dim(&mut rng, 300, 16),
            dim(&mut rng, 300, 32),
            dim(&mut rng, 300, 16),
        );
        let a = Strided::new(&mut rng, m, k, |r| r.unit());
        let b = Strided::new(&mut rng, k, n, |r| r.unit());
        let accumulate = rng.below(2) == 0;
        let c_old: Vec<f32> = (0..m * n)
            .map(|_| if accumulate { rng.unit() * 4.0 } else { 0.0 })
            .collect();
        let pa = PackedA::pack(m, k, &a.data, a.rs, a.cs);
        let pb = PackedB::pack(k, n, &b.data, b.rs, b.cs);
        let roundings = 17 + k.div_ceil(32);
        let gamma = 1.01 * roundings as f64 * 2f64.powi(-24);
        let mut exact = vec![0f64; m * n];
        let mut mag = vec![0f64; m * n];
        for i in 0..m {
            for kk in 0..k {
                let x = operand(a.at(i, kk)) as f64;
                for j in 0..n {
                    let p = x * operand(b.at(kk, j)) as f64;
                    exact[i * n + j] += p;
                    mag[i * n + j] += p.abs();
                }
            }
        }
        let mut first: Option<Vec<f32>> = None;
        for &(name, kernel) in &kernels {
            let got = run(&mut rng, kernel, &pa, &pb, &c_old, accumulate);
            let first = first.get_or_insert_with(|| got.clone());
            assert!(
                first
                    .iter()
                    .zip(&got)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "case {case}: {name} differs"
            );
            for idx in 0..m * n {
                let old = if accumulate { c_old[idx] as f64 } else { 0.0 };
                let err = (got[idx] as f64 - (exact[idx] + old)).abs();
                let bound = gamma * (mag[idx] + old.abs());
                assert!(
                    err <= bound,
                    "case {case} {name} {m}x{k}x{n} acc={accumulate} at {idx}: err {err:e} > {bound:e}"
                );
            }
        }
    }
}

/// The AMX kernel, the portable kernel and the scalar reference model agree on
/// every bit (NaN payloads included) for random and adversarial inputs.
#[test]
fn amx_portable_and_model_agree_bit_for_bit() {
    let mut rng = Rng(2);
    let kernels = kernels();
    let per_kind = if cfg!(debug_assertions) { 30 } else { 300 };
    let mut outputs = 0usize;
    let mut cases = 0usize;
    for kind in KINDS {
        for _ in 0..per_kind {
            // up to 3 row pairs: strips of several 2x2 blocks plus edges
            let (m, k, n) = (rng.range(1, 100), rng.range(1, 100), rng.range(1, 50));
            let a = Strided::new(&mut rng, m, k, |r| value(r, kind));
            let b = Strided::new(&mut rng, k, n, |r| value(r, kind));
            let accumulate = rng.below(2) == 0;
            let c_old: Vec<f32> = (0..m * n).map(|_| c_value(&mut rng, kind)).collect();
            let pa = PackedA::pack(m, k, &a.data, a.rs, a.cs);
            let pb = PackedB::pack(k, n, &b.data, b.rs, b.cs);
            let want = ref_gemm(&a, &b, accumulate.then_some(&c_old[..]));
            for &(name, kernel) in &kernels {
                let got = run(&mut rng, kernel, &pa, &pb, &c_old, accumulate);
                for idx in 0..m * n {
                    assert_eq!(
                        got[idx].to_bits(),
                        want[idx].to_bits(),
                        "{name}, kind {kind}, {m}x{k}x{n} acc={accumulate}, element {idx}: {:e} vs model {:e}",
                        got[idx],
                        want[idx]
                    );
                }
            }
            cases += 1;
            outputs += m * n;
        }
    }
    let names: Vec<&str> = kernels.iter().map(|k| k.0).collect();
    println!(
        "{cases} cases, {outputs} outputs per kernel, all bit-identical to the model: {names:?}"
    );
}

/// Corner cases with the bits TDPBF16PS produced when the model was being
/// established (the last two are derived from the model; on an AMX machine
/// this test checks them on the hardware too). Each: A row, B column (exact
/// bf16 values), old C (None = overwrite), expected bits.
#[test]
fn hardware_observed_corner_cases() {
    let p = |e: i32| 2f32.powi(e);
    let nan = |bits: u32| f32::from_bits(bits);
    let inf = f32::INFINITY;
    type Case = (Vec<f32>, Vec<f32>, Option<f32>, u32);
    let mut cases: Vec<Case> = vec![
        // exact value 2^-126 - 2^-151 rounds to 2^-126 with unbounded exponent: kept
        (
            vec![p(-63), 0.0, -p(-75)],
            vec![p(-63), 0.0, p(-76)],
            None,
            0x0080_0000,
        ),
        // 2^-126 - 2^-150 - 2^-180: tiny after rounding, flushed (gradual underflow would give 2^-126)
        (
            vec![p(-63), 0.0, -p(-75), 0.0, -p(-90)],
            vec![p(-63), 0.0, p(-75), 0.0, p(-90)],
            None,
            0,
        ),
        // subnormal old C is read as zero
        (
            vec![p(-63)],
            vec![p(-63)],
            Some(f32::from_bits(0x0040_0000)),
            0x0080_0000,
        ),
        (
            vec![p(-63)],
            vec![-p(-63)],
            Some(f32::from_bits(0x0040_0000)),
            0x8080_0000,
        ),
        // FTZ keeps the sign: c + t = -2^-127 -> -0
        (
            vec![p(-63)],
            vec![-1.5 * p(-63)],
            Some(p(-126)),
            0x8000_0000,
        ),
        // overflowing products cancel to NaN, fused: inf - inf
        (
            vec![p(100), -p(100)],
            vec![p(100), p(100)],
            None,
            0xffc0_0000,
        ),
        // NaN priority: A over B; even chain over odd; old C over t
        (
            vec![nan(0x7fc1_0000)],
            vec![nan(0x7fc2_0000)],
            None,
            0x7fc1_0000,
        ),
        (
            vec![1.0, nan(0x7fc1_0000)],
            vec![nan(0x7fc2_0000), 1.0],
            None,
            0x7fc2_0000,
        ),
        (
            vec![nan(0x7fc1_0000)],
            vec![1.0],
            Some(nan(0x7fc0_0123)),
            0x7fc0_0123,
        ),
        // a later NaN product wins over a NaN accumulator
        (
            vec![nan(0x7fc3_0000), 0.0, nan(0x7fc1_0000)],
            vec![1.0, 0.0, 1.0],
            None,
            0x7fc1_0000,
        ),
        // signalling NaN in C comes out quiet
        (vec![1.0], vec![1.0], Some(nan(0xff80_0123)), 0xffc0_0123),
        (vec![0.0], vec![inf], None, 0xffc0_0000),
        (vec![inf], vec![-1.0], Some(inf), 0xffc0_0000),
    ];
    // Grains -64 (A) and -63 (B): one below the fast-path bound. The even chain
    // cancels to 2^-127, flushed to +0, before adding 2^-113.
    let q = |e: i32, m: f32| p(e) * (1.0 + m);
    cases.push((
        vec![q(-57, p(-7)), 0.0, -q(-57, p(-6)), 0.0, p(-57)],
        vec![q(-56, p(-7)), 0.0, p(-56), 0.0, p(-56)],
        None,
        0x0700_0000,
    ));
    let mut full_minus_zero = (
        vec![-0.0f32; 32],
        vec![1.0f32; 32],
        Some(-0.0f32),
        0x8000_0000u32,
    );
    // both chains: 1.5*2^-126 - 2^-125 = -2^-127 -> -0, then only -0 products
    for (idx, x) in [
        (0, 1.5 * p(-63)),
        (1, 1.5 * p(-63)),
        (2, -p(-62)),
        (3, -p(-62)),
    ] {
        full_minus_zero.0[idx] = x;
        full_minus_zero.1[idx] = p(-63);
    }
    cases.push(full_minus_zero);
    let mut rng = Rng(3);
    for &(name, kernel) in &kernels() {
        for (idx, (arow, bcol, c_old, want)) in cases.iter().enumerate() {
            let k = arow.len().max(bcol.len());
            let (mut av, mut bv) = (arow.clone(), bcol.clone());
            av.resize(k, 0.0);
            bv.resize(k, 0.0);
            let pa = PackedA::pack(1, k, &av, k, 1);
            let pb = PackedB::pack(k, 1, &bv, 1, 1);
            let got = run(
                &mut rng,
                kernel,
                &pa,
                &pb,
                &[c_old.unwrap_or(0.0)],
                c_old.is_some(),
            );
            assert_eq!(
                got[0].to_bits(),
                *want,
                "{name}, case {idx}: {:08x}",
                got[0].to_bits()
            );
        }
    }
}

/// accumulate=true adds the old C inside the first K chunk and then each chunk
/// sum in turn, as the model says (not old C + the finished product).
#[test]
fn accumulate_adds_chunk_by_chunk() {
    let two24 = 16_777_216f32;
    // K = 64: two chunks, each summing to exactly 1.
    let mut av = vec![0f32; 64];
    av[0] = 1.0;
    av[32] = 1.0;
    let bv = vec![1f32; 64];
    let pa = PackedA::pack(1, 64, &av, 64, 1);
    let pb = PackedB::pack(64, 1, &bv, 1, 1);
    let mut rng = Rng(4);
    for &(name, kernel) in &kernels() {
        // (2^24 + 1) + 1 rounds to even twice; 2^24 + (1 + 1) would be 2^24 + 2.
        assert_eq!(
            run(&mut rng, kernel, &pa, &pb, &[two24], true)[0],
            two24,
            "{name}"
        );
        assert_eq!(
            run(&mut rng, kernel, &pa, &pb, &[two24], false)[0],
            2.0,
            "{name}"
        );
    }
    // Random cases against the model, accumulating into existing C.
    let mut rng = Rng(5);
    for _ in 0..50 {
        let (m, k, n) = (rng.range(1, 50), rng.range(1, 200), rng.range(1, 50));
        let a = Strided::new(&mut rng, m, k, |r| r.unit());
        let b = Strided::new(&mut rng, k, n, |r| r.unit());
        let c_old: Vec<f32> = (0..m * n).map(|_| c_value(&mut rng, "normal")).collect();
        let pa = PackedA::pack(m, k, &a.data, a.rs, a.cs);
        let pb = PackedB::pack(k, n, &b.data, b.rs, b.cs);
        let want = ref_gemm(&a, &b, Some(&c_old));
        for &(name, kernel) in &kernels() {
            let got = run(&mut rng, kernel, &pa, &pb, &c_old, true);
            assert!(
                got.iter()
                    .zip(&want)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{name}"
            );
        }
    }
}

/// K = 0: overwrite writes +0, accumulate leaves C exactly as it was.
#[test]
fn empty_inner_dimension() {
    let pa = PackedA::pack(3, 0, &[], 0, 0);
    let pb = PackedB::pack(0, 2, &[], 0, 0);
    let old = [
        f32::from_bits(1),
        -0.0,
        f32::from_bits(0x7f80_0001),
        1.0,
        -2.0,
        f32::NAN,
    ];
    let mut rng = Rng(6);
    for &(name, kernel) in &kernels() {
        let kept = run(&mut rng, kernel, &pa, &pb, &old, true);
        assert!(
            kept.iter()
                .zip(&old)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{name}"
        );
        let zeroed = run(&mut rng, kernel, &pa, &pb, &old, false);
        assert!(zeroed.iter().all(|x| x.to_bits() == 0), "{name}");
    }
    // M = 0 or N = 0: nothing to do, any slice is fine.
    gemm_bf16(
        &PackedA::pack(0, 5, &[], 0, 0),
        &PackedB::pack(5, 4, &[0.0; 20], 4, 1),
        &mut [],
        0,
        0,
        false,
    );
}

/// `repack` gives the same operands as a fresh `pack`, including from another layout.
#[test]
fn repack_equals_pack() {
    let mut rng = Rng(7);
    let (m, k, n) = (37, 70, 45);
    let a1 = Strided::new(&mut rng, m, k, |r| r.unit());
    let a2 = Strided::new(&mut rng, m, k, |r| value(r, "specials"));
    let b1 = Strided::new(&mut rng, k, n, |r| r.unit());
    let b2 = Strided::new(&mut rng, k, n, |r| value(r, "underflow"));
    let mut pa = PackedA::pack(m, k, &a1.data, a1.rs, a1.cs);
    let mut pb = PackedB::pack(k, n, &b1.data, b1.rs, b1.cs);
    pa.repack(&a2.data, a2.rs, a2.cs);
    pb.repack(&b2.data, b2.rs, b2.cs);
    let fa = PackedA::pack(m, k, &a2.data, a2.rs, a2.cs);
    let fb = PackedB::pack(k, n, &b2.data, b2.rs, b2.cs);
    let c_old = vec![0f32; m * n];
    for &(name, kernel) in &kernels() {
        let x = run(&mut rng, kernel, &pa, &pb, &c_old, false);
        let y = run(&mut rng, kernel, &fa, &fb, &c_old, false);
        assert!(
            x.iter().zip(&y).all(|(p, q)| p.to_bits() == q.to_bits()),
            "{name}"
        );
    }
}

#[test]
#[should_panic(expected = "inner dimensions differ")]
fn mismatched_k_panics() {
    let pa = PackedA::pack(2, 3, &[0.0; 6], 3, 1);
    let pb = PackedB::pack(4, 2, &[0.0; 8], 2, 1);
    gemm_bf16(&pa, &pb, &mut [0.0; 4], 2, 1, false);
}

#[test]
#[should_panic(expected = "does not fit")]
fn short_c_panics() {
    let pa = PackedA::pack(2, 3, &[0.0; 6], 3, 1);
    let pb = PackedB::pack(3, 2, &[0.0; 6], 2, 1);
    gemm_bf16(&pa, &pb, &mut [0.0; 3], 2, 1, false);
}

#[test]
#[should_panic(expected = "overlap")]
fn overlapping_c_panics() {
    let pa = PackedA::pack(2, 3, &[0.0; 6], 3, 1);
    let pb = PackedB::pack(3, 2, &[0.0; 6], 2, 1);
    gemm_bf16(&pa, &pb, &mut [0.0; 4], 1, 1, false);
}
