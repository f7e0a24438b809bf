//! bf16 copies of a network's large weight matrices, packed for the bf16 products and
//! refreshed by the optimiser in the pass that writes the weights.
//!
//! Without them every large product packs its weight operand from f32 first: twelve 256 x 256
//! packs an update, each reading its weights back from memory (the learner's 4 MB of state does
//! not fit in L2). With them, [`super::Adam::step_segments`] updates 32 input columns of a weight
//! matrix at a time and the packing reads them while they are still in L1. A pack holds exactly
//! what packing the weights then would give, so results do not change by a bit.
//!
//! A network's passes take its parameters and their packs together ([`Weights`]); a bf16
//! product whose B operand is one of the packed matrices, in the layout packed, uses the pack
//! instead of packing.

use std::ops::Range;

use super::bf16gemm::PackedB;
use super::{Dense, Real};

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

    /// The pack standing in for the B operand at `data` (K x N, strides `rs`, `cs`) of a
    /// product, if that operand is one of the matrices packed from `params` in the layout
    /// packed (`params` must be the vector the packs were made from, unchanged since).
    pub(crate) fn find(
        &self,
        params: &[f32],
        data: *const f32,
        (k, n, rs, cs): (usize, usize, usize, usize),
    ) -> Option<&PackedB> {
        let bytes = (data as usize).checked_sub(params.as_ptr() as usize)?;
        if bytes % std::mem::size_of::<f32>() != 0 {
            return None;
        }
        let at = bytes / std::mem::size_of::<f32>();
        let b = self.blocks.iter().find(|b| b.offset == at)?;
        assert!(b.offset + b.outputs * b.inputs <= params.len());
        if (k, n, rs, cs) == (b.inputs, b.outputs, b.outputs, 1) {
            Some(&b.forward)
        } else if (k, n, rs, cs) == (b.outputs, b.inputs, 1, b.outputs) {
            b.backward.as_ref()
        } else {
            None
        }
    }
}

/// A network's parameters as its passes read them: the f32 vector and, for a bf16 network,
/// the packs of its large weight matrices made from it (unchanged since: the borrow keeps it so).
#[derive(Debug, Clone, Copy)]
pub struct Weights<'a, T> {
    /// The parameters, in the layers' layout.
    pub params: &'a [T],
    /// Their bf16 packs, if any.
    pub packs: Option<&'a WeightPacks>,
}

impl<'a, T: Real> Weights<'a, T> {
    /// The packs with the f32 parameters they were made from, for the bf16 products.
    pub(crate) fn for_bf16(self) -> Option<(&'a WeightPacks, &'a [f32])> {
        self.packs.zip(T::f32_slice(self.params))
    }
}

impl<'a, T> From<&'a [T]> for Weights<'a, T> {
    fn from(params: &'a [T]) -> Self {
        Self {
            params,
            packs: None,
        }
    }
}

impl<'a, T> From<&'a Vec<T>> for Weights<'a, T> {
    fn from(params: &'a Vec<T>) -> Self {
        Self::from(&params[..])
    }
}
