//! A network's packed weights and its target's (bf16 for the bf16 products, f32 panels for the
//! f32 ones where [`crate::nn::f32gemm`] computes them), kept equal to the f32 weights by the
//! optimiser step and the soft update that write them (see [`crate::nn::WeightPacks`]).

use crate::nn::{
    f32gemm, soft_update_segments, Adam, Dense, PackKind, Precision, Real, WeightPacks, Weights,
};

/// The packs of one network (W^T and W) and of its target (W^T only: it only runs forward).
#[derive(Debug, Clone)]
pub(super) struct NetPacks {
    online: WeightPacks,
    target: WeightPacks,
}

/// Which of a network's parameter vectors a product reads.
#[derive(Debug, Clone, Copy)]
pub(super) enum Which {
    Online,
    Target,
}

impl NetPacks {
    /// Packs of `layers`' weights in `params` and `target` in the layout of the products at
    /// `precision`, when the learner runs in f32 and those products read packs (bf16, or f32
    /// where [`f32gemm::available`]); None otherwise (nothing to pack for).
    pub(super) fn new<'a, T: Real>(
        precision: Precision,
        layers: impl IntoIterator<Item = &'a Dense> + Clone,
        params: &[T],
        target: &[T],
    ) -> Option<Self> {
        let kind = match precision {
            Precision::Bf16 => PackKind::Bf16,
            Precision::F32 if f32gemm::available() => PackKind::F32,
            Precision::F32 => return None,
        };
        Some(Self {
            online: WeightPacks::new(layers.clone(), T::f32_slice(params)?, true, kind),
            target: WeightPacks::new(layers, T::f32_slice(target)?, false, kind),
        })
    }
}

/// `params` (the online or the target vector, as `which` says) with the packs made from
/// them, for a network's passes.
pub(super) fn weights<'a, T>(
    params: &'a [T],
    packs: &'a Option<NetPacks>,
    which: Which,
) -> Weights<'a, T> {
    let packs = packs.as_ref().map(|p| match which {
        Which::Online => &p.online,
        Which::Target => &p.target,
    });
    Weights { params, packs }
}

/// One Adam step on `params`, re-packing the online packs from each part of the weights as
/// soon as it is written.
pub(super) fn adam_step<T: Real>(
    opt: &mut Adam<T>,
    params: &mut [T],
    grads: &[T],
    packs: Option<&mut NetPacks>,
) {
    let Some(packs) = packs else {
        return opt.step(params, grads);
    };
    let segments = packs.online.segments(params.len());
    let refresh = |part: Option<(usize, std::ops::Range<usize>)>, p: &[T]| {
        if let Some((block, columns)) = part {
            let p = T::f32_slice(p).expect("packs exist for f32");
            packs.online.refresh(block, columns, p);
        }
    };
    opt.step_segments(params, grads, &segments, refresh);
}

/// The soft update of `target` towards `online`, re-packing the target packs as each part is
/// written.
pub(super) fn soft_update<T: Real>(
    target: &mut [T],
    online: &[T],
    tau: f64,
    packs: Option<&mut NetPacks>,
) {
    let Some(packs) = packs else {
        return crate::nn::soft_update(target, online, tau);
    };
    let segments = packs.target.segments(target.len());
    let refresh = |part: Option<(usize, std::ops::Range<usize>)>, t: &[T]| {
        if let Some((block, columns)) = part {
            let t = T::f32_slice(t).expect("packs exist for f32");
            packs.target.refresh(block, columns, t);
        }
    };
    soft_update_segments(target, online, tau, &segments, refresh);
}
