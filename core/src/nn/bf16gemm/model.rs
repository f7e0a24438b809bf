//! The exact scalar model of one TDPBF16PS output (see the module docs).

/// The NaN produced by an invalid operation without NaN operands.
pub const DEFAULT_NAN: f32 = f32::from_bits(0xffc0_0000);

/// Signed zero for results below the normal range (FTZ).
#[inline(always)]
pub fn flush(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE {
        f32::from_bits(x.to_bits() & 0x8000_0000)
    } else {
        x
    }
}

/// The old C as the hardware reads it: subnormal -> signed zero, NaN quiet.
#[inline(always)]
pub fn load_c(x: f32) -> f32 {
    // On the bits, so that loading a row of C vectorises.
    let bits = x.to_bits();
    let magnitude = bits & 0x7fff_ffff;
    f32::from_bits(if magnitude > 0x7f80_0000 {
        bits | 0x0040_0000 // NaN
    } else if magnitude < 0x0080_0000 {
        bits & 0x8000_0000 // zero or subnormal
    } else {
        bits
    })
}

/// `x + y` with FTZ and the NaN priority x, y. Both operands are quiet
/// (packed data, `load_c` and earlier results are), so NaNs pass unchanged.
#[inline(always)]
pub fn add(x: f32, y: f32) -> f32 {
    let s = x + y;
    let s = if x.is_nan() {
        x
    } else if y.is_nan() {
        y
    } else if s.is_nan() {
        DEFAULT_NAN
    } else {
        s
    };
    flush(s)
}

/// `acc + a*b` fused, with FTZ (tininess after rounding) and the NaN
/// priority a, b, acc. Operands are normal, zero, inf or quiet NaN.
#[inline]
pub fn fma(a: f32, b: f32, acc: f32) -> f32 {
    if a.is_nan() {
        return a;
    }
    if b.is_nan() {
        return b;
    }
    if acc.is_nan() {
        return acc;
    }
    let r = a.mul_add(b, acc);
    if r.is_nan() {
        return DEFAULT_NAN;
    }
    if r.abs() == f32::MIN_POSITIVE && !rounds_to_normal(a, b, acc) {
        return f32::from_bits(r.to_bits() & 0x8000_0000);
    }
    flush(r)
}

/// Given that `fma(a, b, acc)` rounded (with gradual underflow) to
/// ±2^-126: whether the exact value also rounds to ±2^-126 with an
/// unbounded exponent, i.e. |v| >= 2^-126 - 2^-151 (the tie goes up to the
/// even 2^-126). Gradual rounding also maps [2^-126 - 2^-150, that bound)
/// to 2^-126; the hardware flushes those.
fn rounds_to_normal(a: f32, b: f32, acc: f32) -> bool {
    // a*b is exact in f64 (16 significant bits), and so is the TwoSum error.
    let p = a as f64 * b as f64;
    let c = acc as f64;
    let s = p + c;
    let bb = s - p;
    let err = (p - (s - bb)) + (c - bb);
    let bound = f64::from(f32::MIN_POSITIVE) - 2f64.powi(-151);
    s.abs() > bound || (s.abs() == bound && err * s.signum() >= 0.0)
}

/// t = e + o for row `r` of an A tile and column `col` of a B tile.
pub fn chunk_element(at: &super::Tile, r: usize, bt: &super::Tile, col: usize) -> f32 {
    let (mut e, mut o) = (0f32, 0f32);
    for p in 0..16 {
        let ((ae, ao), (be, bo)) = (super::unpair(at.0[r][p]), super::unpair(bt.0[p][col]));
        e = fma(ae, be, e);
        o = fma(ao, bo, o);
    }
    add(e, o)
}
