//! One critic's weights as the learner keeps them (parameters, target, gradients, optimiser,
//! bf16 packs), and the twin of clipped double Q-learning.

use serde::{Deserialize, Serialize};

use super::packed::{adam_step, soft_update, weights as packed, NetPacks, Which};
use super::{Batch, BatchLoss, Critic, CriticBuffers};
use crate::nn::{Adam, AlignedVec, Real};

/// One critic's parameters with their target copy, gradients and optimiser (the layers are
/// shared: [`Ddpg`] holds one [`Critic`] for every set of weights).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound(deserialize = "T: Deserialize<'de> + Copy + Default"))]
pub(super) struct CriticWeights<T> {
    /// The parameters.
    pub(super) params: Vec<T>,
    /// The target copy.
    pub(super) target: Vec<T>,
    /// The gradients of the last update.
    pub(super) grads: AlignedVec<T>,
    /// Its optimiser.
    pub(super) opt: Adam<T>,
    /// The packed bf16 weights (bf16 learners only; rebuilt when None, never stored).
    #[serde(skip)]
    pub(super) packs: Option<NetPacks>,
}

/// The second critic of clipped double Q-learning (Fujimoto et al. 2018, TD3): same shape,
/// its own initialisation, target and optimiser. The TD target takes the smaller of the two
/// target critics' values; the actor follows the first critic only.
#[derive(Debug, Clone)]
pub(super) struct TwinCritic<T> {
    /// Its weights.
    pub(super) q: CriticWeights<T>,
    /// Its copy of the TD targets, then its TD errors.
    pub(super) td: Vec<T>,
}

impl<T: Real> CriticWeights<T> {
    /// Weights `params`, their target a copy, optimised with `opt`.
    pub(super) fn new(params: Vec<T>, opt: crate::nn::AdamConfig) -> Self {
        Self {
            target: params.clone(),
            grads: AlignedVec::zeros(params.len()),
            opt: Adam::new(opt, params.len()),
            packs: None,
            params,
        }
    }

    /// Q(s, a) of these weights on `batch`, into `buf` (the pass [`descend`](Self::descend)
    /// reads).
    pub(super) fn forward(&self, critic: &Critic, buf: &mut CriticBuffers<T>, batch: &Batch<T>) {
        let q = packed(&self.params, &self.packs, Which::Online);
        critic.forward(q, &batch.states, &batch.actions, buf);
    }

    /// The forward pass, then the TD errors: `td` holds y on entry and y - Q(s, a) on return.
    pub(super) fn td_errors(
        &self,
        critic: &Critic,
        buf: &mut CriticBuffers<T>,
        batch: &Batch<T>,
        td: &mut [T],
    ) {
        self.forward(critic, buf, batch);
        td.iter_mut().zip(buf.q()).for_each(|(td, &q)| *td -= q);
    }

    /// One descent step on mean w loss(delta), from these weights' forward pass on `batch` in
    /// `buf` and its TD errors `td`; returns sum w loss(delta).
    pub(super) fn descend(
        &mut self,
        critic: &Critic,
        buf: &mut CriticBuffers<T>,
        batch: &Batch<T>,
        weights: Option<&[T]>,
        batch_loss: &BatchLoss<T>,
        td: &[T],
    ) -> f64 {
        let mut loss = 0.0;
        for (i, (dq, &delta)) in buf.q_grad_mut().iter_mut().zip(td).enumerate() {
            let w = weights.map_or(T::one(), |w| w[i]);
            let (l, grad) = batch_loss.of(delta, w);
            loss += l.as_f64();
            *dq = grad;
        }
        let q = packed(&self.params, &self.packs, Which::Online);
        critic.backward_params(q, &batch.states, &batch.actions, buf, &mut self.grads);
        adam_step(
            &mut self.opt,
            &mut self.params,
            &self.grads,
            self.packs.as_mut(),
        );
        loss
    }

    /// `target <- target + tau (params - target)`.
    pub(super) fn soft_update(&mut self, tau: f64) {
        soft_update(&mut self.target, &self.params, tau, self.packs.as_mut());
    }
}
