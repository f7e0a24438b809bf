mod common;

use auvtrack_core::nn::bf16gemm::{bf16_from_f32, f32_from_bf16};
use common::Rng;

/// Independent reference: the nearer of the two bf16 neighbours, ties to the
/// even one, finite values beyond the largest bf16's rounding range -> inf.
fn reference(x: f32) -> u16 {
    if x.is_nan() {
        return ((x.to_bits() >> 16) as u16) | 0x40;
    }
    let lo = (x.to_bits() >> 16) as u16; // truncation, towards zero
    let hi = lo + 1; // next bf16 away from zero (inf after the largest finite)
                     // rounding treats infinity as the next step, 2^128, of the bf16 grid
    let value = |h: u16| {
        if h & 0x7fff == 0x7f80 {
            2f64.powi(128).copysign(x as f64)
        } else {
            f32_from_bf16(h) as f64
        }
    };
    let (dlo, dhi) = ((x as f64 - value(lo)).abs(), (value(hi) - x as f64).abs());
    if x.to_bits() & 0xffff == 0 || dlo < dhi || (dlo == dhi && lo.is_multiple_of(2)) {
        lo
    } else {
        hi
    }
}

#[test]
fn rounding_ties_go_to_even() {
    let b = |x: f32| bf16_from_f32(x);
    let ulp = 2f32.powi(-7); // bf16 spacing in [1, 2)
    assert_eq!(b(1.0 + ulp / 2.0), 0x3f80); // tie, 1.0 is even
    assert_eq!(b(1.0 + 3.0 * ulp / 2.0), 0x3f82); // tie, 1 + 2 ulp is even
    assert_eq!(b(f32::from_bits(0x3f80_8001)), 0x3f81); // just above the tie
    assert_eq!(b(f32::from_bits(0x3f80_7fff)), 0x3f80); // just below
    assert_eq!(b(-1.0 - ulp / 2.0), 0xbf80);
    assert_eq!(b(f32::from_bits(0xbf81_8000)), 0xbf82);
    // subnormals round like everything else (packing flushes them, not this)
    assert_eq!(b(f32::from_bits(0x0000_8000)), 0x0000);
    assert_eq!(b(f32::from_bits(0x0001_8000)), 0x0002);
    assert_eq!(b(f32::from_bits(0x007f_ffff)), 0x0080); // up to the smallest normal
    assert_eq!(b(0.0), 0);
    assert_eq!(b(-0.0), 0x8000);
}

#[test]
fn rounding_extremes_inf_and_nan() {
    let b = |x: f32| bf16_from_f32(x);
    assert_eq!(b(f32::INFINITY), 0x7f80);
    assert_eq!(b(f32::NEG_INFINITY), 0xff80);
    assert_eq!(b(f32::MAX), 0x7f80); // above the largest bf16 + half an ulp
    assert_eq!(b(f32::from_bits(0x7f7f_7fff)), 0x7f7f); // largest bf16 from below the tie
    assert_eq!(b(f32::from_bits(0x7f7f_8000)), 0x7f80); // tie: 0x7f7f is odd -> inf
    assert_eq!(b(f32::from_bits(0xff7f_7fff)), 0xff7f);
    assert_eq!(b(f32::MIN), 0xff80);
    assert_eq!(f32_from_bf16(0x7f7f), 3.389_531_4e38);
    for bits in [
        0x7fc0_0000u32,
        0x7f80_0001,
        0xff80_0001,
        0x7fff_ffff,
        0xffc1_2345,
        0x7f81_0000,
    ] {
        let h = b(f32::from_bits(bits));
        assert!(f32_from_bf16(h).is_nan(), "{bits:08x} -> {h:04x}");
        assert_eq!(
            h & 0x8000,
            (bits >> 16) as u16 & 0x8000,
            "sign of {bits:08x}"
        );
        assert_eq!(h & 0x40, 0x40, "quiet");
    }
    assert_eq!(b(f32::from_bits(0x7fc1_2345)), 0x7fc1); // payload's upper bits kept
}

#[test]
fn every_bf16_round_trips() {
    for h in 0..=u16::MAX {
        let x = f32_from_bf16(h);
        assert_eq!(x.to_bits(), (h as u32) << 16);
        let back = bf16_from_f32(x);
        if x.is_nan() {
            assert_eq!(back, h | 0x40);
        } else {
            assert_eq!(back, h);
        }
    }
}

#[test]
fn random_patterns_match_reference() {
    let mut rng = Rng(11);
    let n = if cfg!(debug_assertions) {
        2_000_000
    } else {
        20_000_000
    };
    for _ in 0..n {
        let x = f32::from_bits(rng.next() as u32);
        assert_eq!(bf16_from_f32(x), reference(x), "{:08x}", x.to_bits());
    }
    // every tie and its neighbours for a sweep of exponents
    for hi in (0..0x7f80u32).step_by(97) {
        for low in [0x7fffu32, 0x8000, 0x8001] {
            for sign in [0, 0x8000_0000] {
                let x = f32::from_bits(sign | (hi << 16) | low);
                assert_eq!(bf16_from_f32(x), reference(x), "{:08x}", x.to_bits());
            }
        }
    }
}
