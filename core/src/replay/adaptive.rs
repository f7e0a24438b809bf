//! AERDPG's sampler (paper §4.3): `P(i) = mu (|delta_i|^alpha / sum |delta|^alpha + b)`,
//! `mu = 1 / (1 + L b)` -- a draw goes by priority with probability mu, uniformly otherwise --
//! with alpha rising over training.

use rand::{Rng, RngExt};

use super::priorities::{importance_weights, Priorities, RawPriority};
use super::{spread_and_entropy, ReplayConfig, Sampler, SamplerState, TdMeter};

/// The adaptive sampler: the shared priorities with alpha following `replay.alpha`, mixed
/// with a uniform share set by the offset b.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Adaptive {
    priorities: Priorities,
    cfg: ReplayConfig,
    episodes: usize,
    beta: f64,
    td: TdMeter,
}

impl Adaptive {
    /// A sampler for a storage of `cfg.capacity` and a run of `episodes` episodes.
    pub fn new(cfg: &ReplayConfig, episodes: usize) -> Self {
        Self {
            priorities: Priorities::new(
                cfg.capacity,
                cfg.alpha.at(0),
                RawPriority::Offset { eps: cfg.eps },
            ),
            cfg: cfg.clone(),
            episodes,
            beta: cfg.beta_start,
            td: TdMeter::default(),
        }
    }

    /// mu = 1 / (1 + L b): the probability that a draw goes by priority.
    pub fn priority_share(&self, len: usize) -> f64 {
        1.0 / (1.0 + len as f64 * self.cfg.offset_b)
    }

    /// The exact probability of drawing slot `i` from a storage of `len`.
    pub fn probability(&self, i: usize, len: usize) -> f64 {
        let mu = self.priority_share(len);
        mu * self.priorities.share(i) + (1.0 - mu) / len as f64
    }

    /// Sets alpha and re-derives every leaf from the stored raw priorities (O(L)).
    pub fn set_alpha(&mut self, alpha: f64) {
        self.priorities.set_alpha(alpha);
    }

    /// The alpha in force.
    pub fn alpha(&self) -> f64 {
        self.priorities.alpha()
    }
}

impl Sampler for Adaptive {
    fn on_insert(&mut self, slot: usize, len: usize) {
        self.priorities.insert(slot, len);
    }

    fn sample(&mut self, len: usize, rng: &mut dyn Rng, indices: &mut [usize]) {
        let mu = self.priority_share(len);
        let total = self.priorities.total();
        let segment = total / indices.len() as f64;
        for (k, i) in indices.iter_mut().enumerate() {
            // Stratum k of the priority draw keeps the marginal exact: each slot of the batch
            // is by priority with probability mu, else uniform.
            *i = if total > 0.0 && rng.random::<f64>() < mu {
                self.priorities.stratum(k, segment, rng)
            } else {
                rng.random_range(0..len)
            };
        }
    }

    fn weighted(&self) -> bool {
        self.cfg.importance_sampling
    }

    fn importance_weights(&self, len: usize, indices: &[usize], weights: &mut [f32]) {
        let probs = indices.iter().map(|&i| self.probability(i, len));
        importance_weights(probs, len, self.beta, weights);
    }

    fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        self.td.add(td_errors);
        self.priorities.update(indices, td_errors);
    }

    fn begin_episode(&mut self, episode: usize) {
        let alpha = self.cfg.alpha.at(episode);
        if alpha != self.priorities.alpha() {
            self.set_alpha(alpha);
        }
        self.beta = self.cfg.beta(episode, self.episodes);
        self.td.reset();
    }

    fn state(&self, len: usize) -> SamplerState {
        let mu = self.priority_share(len);
        let (spread, entropy) = spread_and_entropy(self.priorities.leaves(len), mu);
        SamplerState {
            alpha: Some(self.alpha()),
            beta: self.cfg.importance_sampling.then_some(self.beta),
            offset_b: Some(self.cfg.offset_b),
            priority_share: Some(mu),
            mean_abs_td: self.td.mean(),
            priority_spread: Some(spread),
            priority_entropy: Some(entropy),
        }
    }
}
