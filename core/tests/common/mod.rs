//! Shared helpers: a small PRNG, operand layouts, value generators and an
//! independent scalar implementation of the TDPBF16PS model.
#![allow(dead_code)] // each test file uses a different subset

use auvtrack_core::nn::bf16gemm::{bf16_from_f32, f32_from_bf16};

/// splitmix64.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + self.below((hi - lo + 1) as u64) as usize
    }
    /// Uniform in [-1, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }
}

/// A logical rows x cols matrix stored with strides (rs, cs).
pub struct Strided {
    pub data: Vec<f32>,
    pub rs: usize,
    pub cs: usize,
    pub rows: usize,
    pub cols: usize,
}

impl Strided {
    /// Row-major with padded rows, column-major (a transposed view), or both
    /// strides larger than the extent, chosen at random.
    pub fn new(
        rng: &mut Rng,
        rows: usize,
        cols: usize,
        mut value: impl FnMut(&mut Rng) -> f32,
    ) -> Strided {
        let (rs, cs) = match rng.below(3) {
            0 => (cols + rng.range(0, 3), 1),
            1 => (1, rows + rng.range(0, 3)),
            _ => ((cols + 1) * 2, 2),
        };
        let len = if rows == 0 || cols == 0 {
            0
        } else {
            (rows - 1) * rs + (cols - 1) * cs + 1
        };
        let mut data = vec![f32::from_bits(0x7fc0_dead); len]; // gaps hold a NaN nobody may read
        for i in 0..rows {
            for j in 0..cols {
                data[i * rs + j * cs] = value(rng);
            }
        }
        Strided {
            data,
            rs,
            cs,
            rows,
            cols,
        }
    }
    pub fn at(&self, i: usize, j: usize) -> f32 {
        self.data[i * self.rs + j * self.cs]
    }
}

/// Value generators, by name, for the adversarial tests.
pub const KINDS: [&str; 9] = [
    "normal",
    "wide",
    "specials",
    "tiny",
    "huge",
    "cancel",
    "underflow",
    "underflow_few_bits",
    "sparse",
];

/// A random f32 of the given kind (most are exact bf16 values, so the test
/// controls the bits the kernels see).
pub fn value(rng: &mut Rng, kind: &str) -> f32 {
    let sign = (rng.below(2) as u16) << 15;
    let mant = rng.below(128) as u16;
    let bf = |e: u16, m: u16| f32_from_bf16(sign | (e << 7) | m);
    match kind {
        "normal" => rng.unit(),
        "wide" => bf(100 + rng.below(56) as u16, mant),
        "specials" => match rng.below(100) {
            0..=4 => f32_from_bf16(sign),
            5..=9 => f32_from_bf16(sign | mant.max(1)), // subnormal
            10..=11 => f32_from_bf16(sign | 0x7f80),    // infinity
            12 => f32_from_bf16(sign | 0x7f80 | mant.max(1)), // NaN with payload
            13 => f32::from_bits(0x7f80_0001 | ((sign as u32) << 16)), // NaN only in dropped bits
            14 => f32::MAX,
            _ => bf((rng.below(255) as u16).max(1), mant),
        },
        "tiny" => bf(1 + rng.below(40) as u16, mant),
        "huge" => bf(210 + rng.below(44) as u16, mant),
        "cancel" => bf(126 + rng.below(3) as u16, mant),
        // products near 2^-126 mixed with much smaller ones: exercises FTZ and
        // the tininess-after-rounding corner
        "underflow" => match rng.below(100) {
            0..=49 => bf(64 + rng.below(2) as u16, mant),
            50..=89 => bf(37 + rng.below(25) as u16, mant),
            _ => f32_from_bf16(sign),
        },
        "underflow_few_bits" => match rng.below(100) {
            0..=59 => bf(64 + rng.below(2) as u16, (rng.below(4) as u16) << 5),
            60..=94 => bf(39 + rng.below(20) as u16, (rng.below(4) as u16) << 5),
            _ => f32_from_bf16(sign),
        },
        "sparse" => {
            if rng.below(3) == 0 {
                rng.unit()
            } else {
                0.0
            }
        }
        _ => unreachable!(),
    }
}

/// A random old C value: zeros of both signs, subnormals, NaNs, infinities,
/// arbitrary bit patterns and ordinary values.
pub fn c_value(rng: &mut Rng, kind: &str) -> f32 {
    match rng.below(8) {
        0 => 0.0,
        1 => -0.0,
        2 => f32::from_bits(rng.next() as u32),
        3 => f32::from_bits((rng.next() as u32) & 0x807f_ffff), // subnormal
        _ => value(rng, kind) * 1.37,
    }
}

// ---- independent reference model of TDPBF16PS (validated on hardware) ----

const DEFAULT_NAN: u32 = 0xffc0_0000;

fn quiet(x: f32) -> f32 {
    f32::from_bits(x.to_bits() | 0x0040_0000)
}

fn ftz(x: f32) -> f32 {
    if x.is_subnormal() {
        f32::from_bits(x.to_bits() & 0x8000_0000)
    } else {
        x
    }
}

/// Operand as packed and read by the hardware: f32 subnormals are signed
/// zeros, everything else is rounded to bf16.
pub fn operand(x: f32) -> f32 {
    f32_from_bf16(bf16_from_f32(ftz(x)))
}

fn ref_fma(a: f32, b: f32, acc: f32) -> f32 {
    if a.is_nan() {
        return quiet(a);
    }
    if b.is_nan() {
        return quiet(b);
    }
    if acc.is_nan() {
        return quiet(acc);
    }
    let r = a.mul_add(b, acc);
    if r.is_nan() {
        return f32::from_bits(DEFAULT_NAN);
    }
    if r.abs() == f32::MIN_POSITIVE {
        // exact a*b + acc, as an unevaluated f64 sum (TwoSum)
        let (p, c) = (a as f64 * b as f64, acc as f64);
        let s = p + c;
        let bb = s - p;
        let err = (p - (s - bb)) + (c - bb);
        let bound = f32::MIN_POSITIVE as f64 - 2f64.powi(-151);
        let keep = s.abs() > bound || (s.abs() == bound && err * s.signum() >= 0.0);
        if !keep {
            return f32::from_bits(r.to_bits() & 0x8000_0000);
        }
    }
    ftz(r)
}

fn ref_add(x: f32, y: f32) -> f32 {
    if x.is_nan() {
        return quiet(x);
    }
    if y.is_nan() {
        return quiet(y);
    }
    let r = x + y;
    if r.is_nan() {
        return f32::from_bits(DEFAULT_NAN);
    }
    ftz(r)
}

/// C as the model computes it (element (i, j) of an m x n row-major result).
/// `c_old` is given when accumulating.
pub fn ref_gemm(a: &Strided, b: &Strided, c_old: Option<&[f32]>) -> Vec<f32> {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    let chunks = k.div_ceil(32);
    let mut out = vec![0f32; m * n];
    for i in 0..m {
        for j in 0..n {
            let mut acc = match c_old {
                Some(c) if chunks > 0 => ftz(if c[i * n + j].is_nan() {
                    quiet(c[i * n + j])
                } else {
                    c[i * n + j]
                }),
                Some(c) => c[i * n + j],
                None => 0.0,
            };
            for q in 0..chunks {
                let (mut e, mut o) = (0f32, 0f32);
                for p in 0..16 {
                    let get = |kk: usize| {
                        if kk < k {
                            (operand(a.at(i, kk)), operand(b.at(kk, j)))
                        } else {
                            (0.0, 0.0)
                        }
                    };
                    let (ae, be) = get(q * 32 + 2 * p);
                    let (ao, bo) = get(q * 32 + 2 * p + 1);
                    e = ref_fma(ae, be, e);
                    o = ref_fma(ao, bo, o);
                }
                acc = ref_add(acc, ref_add(e, o));
            }
            out[i * n + j] = acc;
        }
    }
    out
}
