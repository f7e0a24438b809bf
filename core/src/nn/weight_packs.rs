//! Copies of a network's large weight matrices in the layout their products' kernels read,
//! refreshed by the optimiser in the pass that writes the weights: bf16 packs for the bf16
//! products, f32 panels for the f32 ones ([`super::f32gemm`]).
//!
//! Without them every large product lays out its weight operand first: twelve 256 x 256
//! packs an update, each reading its weights back from memory (the learner's 4 MB of state does
//! not fit in L2). With them, [`super::Adam::step_segments`] updates 32 input columns of a weight
//! matrix at a time and the packing reads them while they are still in L1. A pack holds exactly
//! what packing the weights then would give, so results do not change by a bit.
//!
//! A network's passes take its parameters and their packs together ([`Weights`]); a product
//! whose weight operand is one of the packed matrices, in the layout packed, uses the pack
//! instead of packing.

use std::ops::Range;

use super::bf16gemm::PackedB;
use super::f32gemm::Panels;
use super::{layout_clock, Dense, Real};

/// The layout the packs are in: the kernels of one precision's products.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PackKind {
    /// bf16, for the bf16 products' B operand.
    Bf16,
    /// f32 panels, for the f32 products' A operand (seen as A^T: the same matrices).
    F32,
}

/// One packed matrix (`K x N`, as [`PackedB::pack`] and [`Panels::pack`] take it).
#[derive(Clone)]
enum Pack {
    Bf16(PackedB),
    F32(Panels),
}

impl Pack {
    fn new(kind: PackKind, (k, n): (usize, usize), src: &[f32], (rs, cs): (usize, usize)) -> Self {
        match kind {
            PackKind::Bf16 => Pack::Bf16(PackedB::pack(k, n, src, rs, cs)),
            PackKind::F32 => Pack::F32(Panels::pack(k, n, src, rs, cs)),
        }
    }

    fn repack_rows(&mut self, src: &[f32], rs: usize, cs: usize, rows: Range<usize>) {
        match self {
            Pack::Bf16(p) => p.repack_rows(src, rs, cs, rows),
            Pack::F32(p) => p.repack_rows(src, rs, cs, rows),
        }
    }

    fn repack_columns(&mut self, src: &[f32], rs: usize, cs: usize, cols: Range<usize>) {
        match self {
            Pack::Bf16(p) => p.repack_columns(src, rs, cs, cols),
            Pack::F32(p) => p.repack_columns(src, rs, cs, cols),
        }
    }
}

/// One large weight matrix: column-major `outputs x inputs` at `offset`.
#[derive(Clone)]
struct Block {
    offset: usize,
    outputs: usize,
    inputs: usize,
    /// W^T (K = inputs, N = outputs): the forward product's B (bf16, computing C^T) or A^T
    /// (f32).
    forward: Pack,
    /// W (K = outputs, N = inputs), the same for the input gradient, when packed.
    backward: Option<Pack>,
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
    /// Packs in `kind`'s layout of the weight blocks of `layers` large enough for the packed
    /// products, from `params`; `backward` also packs W for the input gradients (not needed for
    /// a target).
    pub fn new<'a>(
        layers: impl IntoIterator<Item = &'a Dense>,
        params: &[f32],
        backward: bool,
        kind: PackKind,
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
                        forward: Pack::new(kind, (inputs, outputs), w, (outputs, 1)),
                        backward: backward
                            .then(|| Pack::new(kind, (outputs, inputs), w, (1, outputs))),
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
        layout_clock::timed(|| {
            b.forward.repack_rows(w, out, 1, columns.clone());
            if let Some(backward) = &mut b.backward {
                backward.repack_columns(w, 1, out, columns);
            }
        })
    }

    /// The bf16 pack standing in for the B operand at `data` (K x N, strides `rs`, `cs`) of a
    /// product, if that operand is one of the matrices packed from `params` in the layout
    /// packed (`params` must be the vector the packs were made from, unchanged since).
    pub(crate) fn find_bf16(
        &self,
        params: &[f32],
        data: *const f32,
        shape: (usize, usize, usize, usize),
    ) -> Option<&PackedB> {
        match self.find(params, data, shape)? {
            Pack::Bf16(p) => Some(p),
            Pack::F32(_) => None,
        }
    }

    /// The f32 panels of the matrix at `data` (K x N, strides `rs`, `cs`: a product's A^T), as
    /// [`find_bf16`](Self::find_bf16).
    pub(crate) fn find_f32(
        &self,
        params: &[f32],
        data: *const f32,
        shape: (usize, usize, usize, usize),
    ) -> Option<&Panels> {
        match self.find(params, data, shape)? {
            Pack::F32(p) => Some(p),
            Pack::Bf16(_) => None,
        }
    }

    /// The pack of the matrix at `data` (K x N, strides `rs`, `cs`), either kind.
    fn find(
        &self,
        params: &[f32],
        data: *const f32,
        (k, n, rs, cs): (usize, usize, usize, usize),
    ) -> Option<&Pack> {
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

/// A network's parameters as its passes read them: the f32 vector and, where its products read
/// them, the packs of its large weight matrices made from it (unchanged since: the borrow keeps
/// it so).
#[derive(Debug, Clone, Copy)]
pub struct Weights<'a, T> {
    /// The parameters, in the layers' layout.
    pub params: &'a [T],
    /// Their packs, if any.
    pub packs: Option<&'a WeightPacks>,
}

impl<'a, T: Real> Weights<'a, T> {
    /// The packs with the f32 parameters they were made from, for the products.
    pub(crate) fn packed(self) -> Option<(&'a WeightPacks, &'a [f32])> {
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
