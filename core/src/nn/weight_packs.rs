//! bf16 copies of a network's large weight matrices, packed for the bf16 products and
//! refreshed by the optimiser in the pass that writes the weights.
//!
//! Without them every large product packs its weight operand from f32 first: twelve 256 x 256
//! packs an update, each reading its weights back from memory (the learner's 4 MB of state does
//! not fit in L2). With them, [`super::Adam::step_segments`] updates 32 input columns of a weight
//! matrix at a time and the packing reads them while they are still in L1. A pack holds exactly
//! what packing the weights then would give, so results do not change by a bit.
//!
//! A product finds a pack through [`WeightPacks::enter`]: while the returned scope lives, the
//! weights it was given cannot change (it borrows them) and a bf16 product whose B operand is one
//! of the packed matrices, in the layout packed, uses the pack instead of packing.

use std::cell::RefCell;
use std::ops::Range;

use super::bf16gemm::PackedB;
use super::Dense;

/// One large weight matrix: column-major `outputs x inputs` at `offset`.
#[derive(Clone)]
struct Block {
    offset: usize,
    outputs: usize,
    inputs: usize,
    /// W^T (K = inputs, N = outputs), the B operand of the forward product.
    forward: PackedB,
    /// W (K = outputs, N = inputs), the B operand of the input gradient, when packed.
    backward: Option<PackedB>,
}

/// The packed weights of one parameter vector.
#[derive(Clone)]
pub struct WeightPacks {
    blocks: Vec<Block>,
}

impl std::fmt::Debug for WeightPacks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "WeightPacks({} blocks)", self.blocks.len())
    }
}

/// A pack's address as a bf16 product sees its B operand: (data, K, N, row stride, column
/// stride).
type Key = (usize, usize, usize, usize, usize);

thread_local! {
    /// The packs of the live scopes.
    static IN_SCOPE: RefCell<Vec<(Key, *const PackedB)>> = const { RefCell::new(Vec::new()) };
    /// Products that used a pack.
    static USED: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// How many bf16 products of this thread have used a pack instead of packing their weights.
pub fn products_using_packs() -> u64 {
    USED.with(std::cell::Cell::get)
}

/// A range of a parameter vector for an optimiser step, with the (block, input columns) of a
/// packed matrix it holds, if it does.
pub type Segment = (Range<usize>, Option<(usize, Range<usize>)>);

/// Input columns a step of the optimiser updates before they are packed (one K chunk of W^T,
/// two column blocks of W).
const COLUMNS: usize = 32;

/// The smallest sizes of a matrix worth packing: products below them stay in f32.
const MIN_SIZE: usize = 32;

impl WeightPacks {
    /// Packs of the weight blocks of `layers` large enough for the bf16 products, from
    /// `params`; `backward` also packs W for the input gradients (not needed for a target).
    pub fn new<'a>(
        layers: impl IntoIterator<Item = &'a Dense>,
        params: &[f32],
        backward: bool,
    ) -> Self {
        let mut blocks = Vec::new();
        for layer in layers {
            let mut offset = layer.offset;
            for &inputs in &layer.input_blocks {
                let outputs = layer.outputs;
                if outputs >= MIN_SIZE && inputs >= MIN_SIZE {
                    let w = &params[offset..offset + outputs * inputs];
                    blocks.push(Block {
                        offset,
                        outputs,
                        inputs,
                        forward: PackedB::pack(inputs, outputs, w, outputs, 1),
                        backward: backward.then(|| PackedB::pack(outputs, inputs, w, 1, outputs)),
                    });
                }
                offset += outputs * inputs;
            }
        }
        blocks.sort_by_key(|b| b.offset);
        Self { blocks }
    }

    /// The ranges of a parameter vector of `len` in the order an optimiser step takes them:
    /// `COLUMNS` input columns of a packed matrix at a time, each with its (block, columns),
    /// and the ranges between with None.
    pub fn segments(&self, len: usize) -> Vec<Segment> {
        let mut out = Vec::new();
        let mut at = 0;
        for (b, block) in self.blocks.iter().enumerate() {
            if block.offset > at {
                out.push((at..block.offset, None));
            }
            for c0 in (0..block.inputs).step_by(COLUMNS) {
                let c1 = (c0 + COLUMNS).min(block.inputs);
                let start = block.offset + block.outputs * c0;
                out.push((start..start + block.outputs * (c1 - c0), Some((b, c0..c1))));
            }
            at = block.offset + block.outputs * block.inputs;
        }
        if at < len {
            out.push((at..len, None));
        }
        out
    }

    /// Re-packs columns `columns` of block `block` from `params` (their new values).
    pub fn refresh(&mut self, block: usize, columns: Range<usize>, params: &[f32]) {
        let b = &mut self.blocks[block];
        let (out, w) = (
            b.outputs,
            &params[b.offset..b.offset + b.outputs * b.inputs],
        );
        b.forward.repack_rows(w, out, 1, columns.clone());
        if let Some(backward) = &mut b.backward {
            backward.repack_columns(w, 1, out, columns);
        }
    }

    /// Makes the packs findable by the bf16 products while the scope lives; `params` must be
    /// the vector they were packed from, unchanged since (the scope then keeps it so).
    pub fn enter<'a>(&'a self, params: &'a [f32]) -> PackScope<'a> {
        let base = params.as_ptr();
        IN_SCOPE.with(|s| {
            let mut s = s.borrow_mut();
            let restore = s.len();
            for b in &self.blocks {
                assert!(b.offset + b.outputs * b.inputs <= params.len());
                let data = base.wrapping_add(b.offset) as usize;
                s.push(((data, b.inputs, b.outputs, b.outputs, 1), &b.forward));
                if let Some(backward) = &b.backward {
                    s.push(((data, b.outputs, b.inputs, 1, b.outputs), backward));
                }
            }
            PackScope {
                restore,
                _packs: std::marker::PhantomData,
            }
        })
    }
}

/// While alive, the packs given to [`WeightPacks::enter`] stand in for their weights.
#[derive(Debug)]
pub struct PackScope<'a> {
    restore: usize,
    _packs: std::marker::PhantomData<(&'a WeightPacks, &'a [f32])>,
}

impl Drop for PackScope<'_> {
    fn drop(&mut self) {
        IN_SCOPE.with(|s| s.borrow_mut().truncate(self.restore));
    }
}

/// Calls `f` with the pack standing in for the B operand at `data` (K x N, strides `rs`,
/// `cs`) if a live scope has one.
pub(crate) fn with_pack<R>(
    data: *const f32,
    (k, n, rs, cs): (usize, usize, usize, usize),
    f: impl FnOnce(&PackedB) -> R,
) -> Option<R> {
    let key = (data as usize, k, n, rs, cs);
    let pack = IN_SCOPE.with(|s| s.borrow().iter().find(|(k, _)| *k == key).map(|e| e.1))?;
    USED.with(|u| u.set(u.get() + 1));
    // SAFETY: a live scope borrows the pack, so it outlives this call.
    Some(f(unsafe { &*pack }))
}
