//! The precision of the networks' large matrix products, a per-thread arithmetic mode like
//! flush-to-zero: in `bf16`, f32 GEMMs whose three sizes are all large take bf16 inputs and
//! accumulate in f32 ([`super::bf16gemm`], AMX or its bit-exact fallback); everything else
//! (the small layers, master weights, gradients' accumulation, Adam, the soft updates, the
//! TD target and the loss) stays in f32.

use std::cell::{Cell, RefCell};
use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::bf16gemm::{gemm_bf16, PackedA, PackedB};
use super::operand::{product_shape, Operand, OperandMut};
use super::weight_packs::with_pack;

/// How the large matrix products are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Everything in f32 (the reference).
    #[default]
    F32,
    /// Large products with bf16 inputs and f32 accumulation.
    Bf16,
}

/// A product is large when it has at least this many rows and columns...
const MIN_MN: usize = 16;
/// ...and at least this inner size (one AMX chunk): the K = 7 input layers, the K = 2 action
/// branch and the 256 -> 1 and 256 -> 2 heads stay in f32 (their rounding would cost accuracy
/// where they take a negligible share of the time).
const MIN_K: usize = 32;

/// Packed operands by product shape (M, K, N), reused: the layers' shapes repeat every update.
type Scratch = HashMap<(usize, usize, usize), (PackedA, PackedB)>;

thread_local! {
    static MODE: Cell<Precision> = const { Cell::new(Precision::F32) };
    static SCRATCH: RefCell<Scratch> = RefCell::new(HashMap::new());
}

/// While alive, this thread's large f32 products run at `precision`; dropping it restores the
/// previous mode.
#[derive(Debug)]
pub struct PrecisionGuard {
    saved: Precision,
}

impl Precision {
    /// Sets this thread's mode until the guard drops.
    pub fn enable(self) -> PrecisionGuard {
        PrecisionGuard {
            saved: MODE.with(|m| m.replace(self)),
        }
    }

    /// This thread's mode.
    pub fn current() -> Self {
        MODE.with(Cell::get)
    }
}

impl Drop for PrecisionGuard {
    fn drop(&mut self) {
        MODE.with(|m| m.set(self.saved));
    }
}

/// The slice a strided `rows x cols` operand at `p` spans.
///
/// # Safety
/// `p` must address such a matrix with non-negative strides.
unsafe fn span<'a>(p: *const f32, rows: usize, cols: usize, rs: isize, cs: isize) -> &'a [f32] {
    let len = (rows - 1) * rs as usize + (cols - 1) * cs as usize + 1;
    // SAFETY: the caller's matrix lies within these elements.
    unsafe { std::slice::from_raw_parts(p, len) }
}

/// `C = A B + beta C` in bf16 when this thread's mode asks for it and the shape is large, with
/// alpha 1 and beta 0 or 1 (what the layers use); returns false when the caller must use f32.
///
/// # Safety
/// As [`super::Real::gemm_raw`].
pub(crate) unsafe fn try_bf16(
    alpha: f32,
    a: Operand<f32>,
    b: Operand<f32>,
    beta: f32,
    c: OperandMut<f32>,
) -> bool {
    // The kernel writes row-major C fastest; the layers' matrices are column-major, so a
    // column-major C is computed as its transpose, C^T = B^T A^T (the same sums in the same
    // order per element: each is one row of A times one column of B either way).
    if c.rs == 1 && c.cs != 1 {
        // SAFETY: the same operands, viewed transposed.
        return unsafe { try_bf16(alpha, b.t(), a.t(), beta, c.t()) };
    }
    let (m, k, n) = product_shape(&a, &b, &c);
    let strides_ok = [a.rs, a.cs, b.rs, b.cs, c.rs, c.cs].iter().all(|&s| s >= 0);
    let ((a, rsa, csa), (b, rsb, csb), (c, rsc, csc)) = (a.parts(), b.parts(), c.parts());
    if Precision::current() != Precision::Bf16
        || m < MIN_MN
        || n < MIN_MN
        || k < MIN_K
        || alpha != 1.0
        || !(beta == 0.0 || beta == 1.0)
        || !strides_ok
    {
        return false;
    }
    // SAFETY: the caller's operands (see gemm_raw's contract).
    let (sa, sb) = unsafe { (span(a, m, k, rsa, csa), span(b, k, n, rsb, csb)) };
    let c_len = (m - 1) * rsc as usize + (n - 1) * csc as usize + 1;
    // SAFETY: C does not overlap A or B and spans these elements.
    let sc = unsafe { std::slice::from_raw_parts_mut(c, c_len) };
    SCRATCH.with(|s| {
        let mut cache = s.borrow_mut();
        let (pa, pb) = cache.entry((m, k, n)).or_insert_with(|| {
            (
                PackedA::pack(m, k, sa, rsa as usize, csa as usize),
                PackedB::pack(k, n, sb, rsb as usize, csb as usize),
            )
        });
        pa.repack(sa, rsa as usize, csa as usize);
        let accumulate = beta == 1.0;
        let (rsc, csc) = (rsc as usize, csc as usize);
        let b_layout = (k, n, rsb as usize, csb as usize);
        let prepacked = with_pack(b, b_layout, |pb| {
            gemm_bf16(pa, pb, sc, rsc, csc, accumulate)
        });
        if prepacked.is_none() {
            pb.repack(sb, rsb as usize, csb as usize);
            gemm_bf16(pa, pb, sc, rsc, csc, accumulate);
        }
    });
    true
}
