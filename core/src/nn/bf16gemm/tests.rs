//! The run-time selected variants (portable vs AVX-512 packing, generic vs
//! AVX2 vs AVX-512 portable kernels) give identical bits.

use super::*;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Arbitrary bit patterns (NaN, inf, subnormals), values near the
    /// underflow threshold, exact zeros and ordinary values.
    fn value(&mut self) -> f32 {
        let v = self.next();
        match v % 6 {
            0 => f32::from_bits((v >> 32) as u32),
            1 => f32::from_bits(
                ((v >> 32) as u32 & 0x807f_ffff) | ((30 + (v >> 8) % 40) as u32) << 23,
            ),
            2 => 0.0,
            _ => ((v >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 8.0,
        }
    }

    fn matrix(&mut self, len: usize) -> Vec<f32> {
        (0..len).map(|_| self.value()).collect()
    }
}

fn same_tiles(x: &[Tile], y: &[Tile]) -> bool {
    x.iter().zip(y).all(|(s, t)| s.0 == t.0)
}

/// Re-packing some K chunks or some column blocks of B from changed values gives the
/// tiles and grain that packing the changed matrix whole gives.
#[test]
fn partial_repacks_equal_whole_packs() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for case in 0..80 {
        let (k, n) = (1 + rng.next() as usize % 100, 1 + rng.next() as usize % 100);
        let (rs, cs) = if case % 2 == 0 { (n, 1) } else { (1, k) };
        let mut b = PackedB::pack(k, n, &rng.matrix(k * n), rs, cs);
        b.with_grain = true;
        let mut new = rng.matrix(k * n);
        b.repack(&new, rs, cs);
        if case % 4 < 2 {
            let q = rng.next() as usize % k.div_ceil(32);
            let rows = 32 * q..(32 * q + 32).min(k);
            for kk in rows.clone() {
                (0..n).for_each(|j| new[kk * rs + j * cs] = rng.value());
            }
            b.repack_rows(&new, rs, cs, rows);
        } else {
            let block = rng.next() as usize % n.div_ceil(16);
            let columns = 16 * block..(16 * block + 16).min(n);
            for kk in 0..k {
                columns
                    .clone()
                    .for_each(|j| new[kk * rs + j * cs] = rng.value());
            }
            b.repack_columns(&new, rs, cs, columns);
        }
        let mut whole = PackedB::pack(k, n, &new, rs, cs);
        whole.with_grain = true;
        whole.repack(&new, rs, cs);
        assert!(same_tiles(&b.tiles, &whole.tiles), "tiles, case {case}");
        assert!(
            b.grain == whole.grain && b.tile_grain == whole.tile_grain,
            "grain, case {case}"
        );
    }
}

#[test]
fn pack_variants_agree() {
    if !(is_x86_feature_detected!("avx512f")
        && is_x86_feature_detected!("avx512bw")
        && is_x86_feature_detected!("avx512bf16"))
    {
        eprintln!("skipped: no AVX-512 BF16, packing is portable only");
        return;
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for case in 0..60 {
        let (rows, cols) = (1 + rng.next() as usize % 70, 1 + rng.next() as usize % 90);
        let src = rng.matrix(rows * cols * 2);
        let (rs, cs) = [(cols, 1), (1, rows), (2 * cols, 2)][case % 3];
        // `pack` takes the AVX-512 path here; redo with the portable one.
        let (mut a, mut b) = (
            PackedA::pack(rows, cols, &src, rs, cs),
            PackedB::pack(rows, cols, &src, rs, cs),
        );
        // With the grain, which packing skips where AMX runs.
        (a.with_grain, b.with_grain) = (true, true);
        a.repack(&src, rs, cs);
        b.repack(&src, rs, cs);
        let (a_fast, b_fast) = (
            (a.tiles.clone(), a.grain.clone()),
            (b.tiles.clone(), b.grain.clone()),
        );
        let part_a = Part {
            lines: 0..a.mt,
            chunks: 0..a.kt,
        };
        let part_b = Part {
            lines: 0..b.nt,
            chunks: 0..b.kt,
        };
        // SAFETY: the portable packing needs no CPU feature.
        unsafe {
            a.fill::<PortablePack>(&src, rs, cs, part_a);
            b.fill::<PortablePack>(&src, rs, cs, part_b);
        }
        assert!(
            same_tiles(&a_fast.0, &a.tiles) && a_fast.1 == a.grain,
            "A, case {case}"
        );
        assert!(
            same_tiles(&b_fast.0, &b.tiles) && b_fast.1 == b.grain,
            "B, case {case}"
        );
    }
}

#[test]
fn grain_filled_in_later_equals_grain_packed() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for case in 0..40 {
        let (rows, cols) = (1 + rng.next() as usize % 70, 1 + rng.next() as usize % 90);
        let src = rng.matrix(rows * cols);
        let (mut a, mut b) = (
            PackedA::pack(rows, cols, &src, cols, 1),
            PackedB::pack(rows, cols, &src, cols, 1),
        );
        (a.with_grain, b.with_grain) = (false, false);
        a.repack(&src, cols, 1);
        b.repack(&src, cols, 1);
        let (la, lb) = (a.grained().into_owned(), b.grained().into_owned());
        (a.with_grain, b.with_grain) = (true, true);
        a.repack(&src, cols, 1);
        b.repack(&src, cols, 1);
        assert!(
            la.grain == a.grain && la.tile_grain == a.tile_grain,
            "A, case {case}"
        );
        assert!(
            lb.grain == b.grain && lb.tile_grain == b.tile_grain,
            "B, case {case}"
        );
    }
}

#[test]
fn portable_kernel_variants_agree() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for case in 0..60 {
        let (m, k, n) = (
            1 + rng.next() as usize % 40,
            1 + rng.next() as usize % 100,
            1 + rng.next() as usize % 40,
        );
        let a = PackedA::pack(m, k, &rng.matrix(m * k), k, 1);
        let b = PackedB::pack(k, n, &rng.matrix(k * n), n, 1);
        // The kernels below read the grain, which gemm_bf16_portable fills in first.
        let (a, b) = (a.grained().into_owned(), b.grained().into_owned());
        let old = rng.matrix(m * n);
        let accumulate = case % 2 == 0;
        let run = |f: &dyn Fn(&mut [f32])| {
            let mut c = old.clone();
            f(&mut c);
            c.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        };
        let generic = run(&|c| portable::gemm_generic(&a, &b, c, n, 1, accumulate));
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            assert_eq!(
                generic,
                // SAFETY: the CPU has AVX2 and FMA.
                run(&|c| unsafe { portable::gemm_avx2(&a, &b, c, n, 1, accumulate) }),
                "case {case}"
            );
        }
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq") {
            assert_eq!(
                generic,
                // SAFETY: the CPU has AVX-512F and DQ.
                run(&|c| unsafe { portable::gemm_avx512(&a, &b, c, n, 1, accumulate) }),
                "case {case}"
            );
        }
    }
}
