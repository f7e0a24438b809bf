//! AERDPG's sampler (paper §4.3): `P(i) = mu (|delta_i|^alpha / sum |delta|^alpha + b)`,
//! `mu = 1 / (1 + L b)` -- a draw goes by priority with probability mu, uniformly otherwise --
//! with alpha rising over training.

use rand::{Rng, RngExt};

use super::prioritized::importance_weights;
use super::{
    spread_and_entropy, AlphaSchedule, ReplayConfig, Sampler, SamplerState, SumTree, TdMeter,
};

/// The adaptive sampler: raw `|delta| + eps` per slot, the tree holding their alpha-th powers.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Adaptive {
    tree: SumTree,
    raw: Vec<f64>,
    len: usize,
    alpha: f64,
    schedule: AlphaSchedule,
    offset_b: f64,
    eps: f64,
    max_raw: f64,
    importance_sampling: bool,
    cfg: ReplayConfig,
    episodes: usize,
    beta: f64,
    td: TdMeter,
}

impl Adaptive {
    /// A sampler for a storage of `cfg.capacity` and a run of `episodes` episodes.
    pub fn new(cfg: &ReplayConfig, episodes: usize) -> Self {
        let alpha = cfg.alpha.at(0);
        Self {
            tree: SumTree::new(cfg.capacity),
            raw: vec![0.0; cfg.capacity],
            len: 0,
            alpha,
            schedule: cfg.alpha,
            offset_b: cfg.offset_b,
            eps: cfg.eps,
            max_raw: 1.0,
            importance_sampling: cfg.importance_sampling,
            cfg: cfg.clone(),
            episodes,
            beta: cfg.beta_start,
            td: TdMeter::default(),
        }
    }

    fn power(&self, raw: f64) -> f64 {
        if self.alpha == 0.0 {
            1.0
        } else if self.alpha == 1.0 {
            raw
        } else {
            raw.powf(self.alpha)
        }
    }

    /// mu = 1 / (1 + L b): the probability that a draw goes by priority.
    pub fn priority_share(&self, len: usize) -> f64 {
        1.0 / (1.0 + len as f64 * self.offset_b)
    }

    /// The exact probability of drawing slot `i` from a storage of `len`.
    pub fn probability(&self, i: usize, len: usize) -> f64 {
        let mu = self.priority_share(len);
        mu * self.tree.get(i) / self.tree.total() + (1.0 - mu) / len as f64
    }

    /// Sets alpha and re-derives every leaf from the stored raw priorities (O(L)).
    pub fn set_alpha(&mut self, alpha: f64) {
        self.alpha = alpha;
        let powered: Vec<f64> = self.raw[..self.len]
            .iter()
            .map(|&r| self.power(r))
            .collect();
        self.tree.rebuild(powered);
    }

    /// The alpha in force.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
}

impl Sampler for Adaptive {
    fn on_insert(&mut self, slot: usize, len: usize) {
        self.len = len;
        self.raw[slot] = self.max_raw;
        self.tree.set(slot, self.power(self.max_raw));
    }

    fn sample(
        &mut self,
        len: usize,
        rng: &mut dyn Rng,
        indices: &mut [usize],
        weights: &mut [f32],
    ) -> bool {
        let mu = self.priority_share(len);
        let total = self.tree.total();
        let segment = total / indices.len() as f64;
        for (k, i) in indices.iter_mut().enumerate() {
            // Stratum k of the priority draw keeps the marginal exact: each slot of the batch
            // is by priority with probability mu, else uniform.
            *i = if total > 0.0 && rng.random::<f64>() < mu {
                self.tree.find((k as f64 + rng.random::<f64>()) * segment)
            } else {
                rng.random_range(0..len)
            };
        }
        if self.importance_sampling {
            importance_weights(
                indices.iter().map(|&i| self.probability(i, len)),
                len,
                self.beta,
                weights,
            );
        }
        self.importance_sampling
    }

    fn update(&mut self, indices: &[usize], td_errors: &[f32]) {
        self.td.add(td_errors);
        for (&i, &d) in indices.iter().zip(td_errors) {
            let r = d.abs() as f64 + self.eps;
            self.max_raw = self.max_raw.max(r);
            self.raw[i] = r;
            self.tree.set(i, self.power(r));
        }
    }

    fn begin_episode(&mut self, episode: usize) {
        let alpha = self.schedule.at(episode);
        if alpha != self.alpha {
            self.set_alpha(alpha);
        }
        self.beta = self.cfg.beta(episode, self.episodes);
        self.td.reset();
    }

    fn state(&self, len: usize) -> SamplerState {
        let mu = self.priority_share(len);
        let (spread, entropy) = spread_and_entropy(self.tree.leaves(len), mu);
        SamplerState {
            alpha: Some(self.alpha),
            beta: self.importance_sampling.then_some(self.beta),
            offset_b: Some(self.offset_b),
            priority_share: Some(mu),
            mean_abs_td: self.td.mean(),
            priority_spread: Some(spread),
            priority_entropy: Some(entropy),
        }
    }
}
