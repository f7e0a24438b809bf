//! The precision of a network's large matrix products. In `bf16`, f32 GEMMs whose three sizes
//! are all large take bf16 inputs and accumulate in f32 ([`super::bf16gemm`], AMX or its
//! bit-exact fallback); everything else (the small layers, master weights, gradients'
//! accumulation, Adam, the soft updates, the TD target and the loss) stays in f32.
//!
//! The precision is a property of a network's buffers ([`super::MlpBuffers`] carry a
//! [`Products`]): whoever builds the buffers chooses it, and nothing else needs to know.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::bf16gemm::{gemm_bf16, PackedA, PackedB};
use super::operand::{product_shape, Operand, OperandMut};
use super::{layout_clock, WeightPacks};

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

/// How one set of buffers computes its products: at its precision, reusing the packed bf16
/// operands of each product shape (M, K, N) from one update to the next (the layers' shapes
/// repeat every update; a pack is always refilled before use, so reuse only saves allocation).
#[derive(Clone, Default)]
pub struct Products {
    precision: Precision,
    scratch: HashMap<(usize, usize, usize), (PackedA, PackedB)>,
    packs_used: u64,
}

impl std::fmt::Debug for Products {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Products")
            .field("precision", &self.precision)
            .field("shapes", &self.scratch.len())
            .field("packs_used", &self.packs_used)
            .finish()
    }
}

impl Products {
    /// Products at `precision`.
    pub fn new(precision: Precision) -> Self {
        Self {
            precision,
            ..Self::default()
        }
    }

    /// The precision of the large products.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// How many bf16 products used a network's packed weights instead of packing them.
    pub fn packs_used(&self) -> u64 {
        self.packs_used
    }

    /// `C = A B + beta C` in bf16 when this precision asks for it and the shape is large, with
    /// alpha 1 and beta 0 or 1 (what the layers use), the B operand taken from `packs` when it
    /// is one of the weights packed there (`packs` holds the packs and the parameter vector
    /// they were packed from, unchanged since); returns false when the caller must use f32.
    ///
    /// # Safety
    /// As [`super::Real::gemm_raw`].
    pub(crate) unsafe fn try_bf16(
        &mut self,
        alpha: f32,
        a: Operand<f32>,
        b: Operand<f32>,
        beta: f32,
        c: OperandMut<f32>,
        packs: Option<(&WeightPacks, &[f32])>,
    ) -> bool {
        if self.precision != Precision::Bf16 {
            return false;
        }
        // The kernel writes row-major C fastest; the layers' matrices are column-major, so a
        // column-major C is computed as its transpose, C^T = B^T A^T (the same sums in the same
        // order per element: each is one row of A times one column of B either way).
        if c.rs == 1 && c.cs != 1 {
            // SAFETY: the same operands, viewed transposed.
            return unsafe { self.try_bf16(alpha, b.t(), a.t(), beta, c.t(), packs) };
        }
        let (m, k, n) = product_shape(&a, &b, &c);
        let strides_ok = [a.rs, a.cs, b.rs, b.cs, c.rs, c.cs].iter().all(|&s| s >= 0);
        if m < MIN_MN
            || n < MIN_MN
            || k < MIN_K
            || alpha != 1.0
            || !(beta == 0.0 || beta == 1.0)
            || !strides_ok
        {
            return false;
        }
        let ((a, rsa, csa), (b, rsb, csb), (c, rsc, csc)) = (a.parts(), b.parts(), c.parts());
        let (rsa, csa, rsb, csb) = (rsa as usize, csa as usize, rsb as usize, csb as usize);
        // SAFETY: the caller's operands (see gemm_raw's contract).
        let (sa, sb) = unsafe { (span(a, m, k, rsa, csa), span(b, k, n, rsb, csb)) };
        let c_len = (m - 1) * rsc as usize + (n - 1) * csc as usize + 1;
        // SAFETY: C does not overlap A or B and spans these elements.
        let sc = unsafe { std::slice::from_raw_parts_mut(c, c_len) };
        let (pa, pb) = self.scratch.entry((m, k, n)).or_insert_with(|| {
            (
                PackedA::pack(m, k, sa, rsa, csa),
                PackedB::pack(k, n, sb, rsb, csb),
            )
        });
        layout_clock::timed(|| pa.repack(sa, rsa, csa));
        let accumulate = beta == 1.0;
        let (rsc, csc) = (rsc as usize, csc as usize);
        let packed = packs.and_then(|(packs, params)| packs.find_bf16(params, b, (k, n, rsb, csb)));
        match packed {
            Some(packed) => {
                self.packs_used += 1;
                layout_clock::count_prepacked();
                gemm_bf16(pa, packed, sc, rsc, csc, accumulate);
            }
            None => {
                layout_clock::timed(|| pb.repack(sb, rsb, csb));
                gemm_bf16(pa, pb, sc, rsc, csc, accumulate);
            }
        }
        true
    }
}

/// The slice a strided `rows x cols` operand at `p` spans.
///
/// # Safety
/// `p` must address such a matrix.
unsafe fn span<'a>(p: *const f32, rows: usize, cols: usize, rs: usize, cs: usize) -> &'a [f32] {
    let len = (rows - 1) * rs + (cols - 1) * cs + 1;
    // SAFETY: the caller's matrix lies within these elements.
    unsafe { std::slice::from_raw_parts(p, len) }
}
