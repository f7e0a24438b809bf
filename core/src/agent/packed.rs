//! A network's packed bf16 weights and its target's, kept equal to the f32 weights by the
//! optimiser step that writes them (see [`crate::nn::WeightPacks`]).

use crate::nn::{Adam, Dense, PackScope, Precision, Real, WeightPacks};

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
    /// Packs of `layers`' weights in `params` and `target` when this thread's products run in
    /// bf16 and the learner in f32; None otherwise (nothing to pack for).
    pub(super) fn when_bf16<'a, T: Real>(
        layers: impl IntoIterator<Item = &'a Dense> + Clone,
        params: &[T],
        target: &[T],
    ) -> Option<Self> {
        if Precision::current() != Precision::Bf16 {
            return None;
        }
        Some(Self {
            online: WeightPacks::new(layers.clone(), T::f32_slice(params)?, true),
            target: WeightPacks::new(layers, T::f32_slice(target)?, false),
        })
    }
}

/// Makes the packs of `which` (packed from `weights`, unchanged since) stand in for them in the
/// bf16 products while the scope lives.
pub(super) fn enter<'a, T: Real>(
    packs: &'a Option<NetPacks>,
    which: Which,
    weights: &'a [T],
) -> Option<PackScope<'a>> {
    let packs = packs.as_ref()?;
    let weights = T::f32_slice(weights)?;
    Some(match which {
        Which::Online => packs.online.enter(weights),
        Which::Target => packs.target.enter(weights),
    })
}

/// One Adam step with the soft update of `target` (as [`Adam::step`]), re-packing `packs`
/// from each part of the weights as soon as it is written.
pub(super) fn adam_step<T: Real>(
    opt: &mut Adam<T>,
    (params, grads): (&mut [T], &[T]),
    (target, tau): (&mut [T], f64),
    packs: Option<&mut NetPacks>,
) {
    let Some(packs) = packs else {
        return opt.step(params, grads, Some((target, tau)));
    };
    let segments = packs.online.segments(params.len());
    let refresh = |part: Option<(usize, std::ops::Range<usize>)>, p: &[T], t: Option<&[T]>| {
        if let Some((block, columns)) = part {
            let (p, t) = (T::f32_slice(p), t.and_then(T::f32_slice));
            let (p, t) = (p.expect("packs exist for f32"), t.expect("a target"));
            packs.online.refresh(block, columns.clone(), p);
            packs.target.refresh(block, columns, t);
        }
    };
    opt.step_segments(params, grads, Some((target, tau)), &segments, refresh);
}
