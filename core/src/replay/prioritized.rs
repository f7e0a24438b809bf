//! PER-DDPG's sampler: proportional prioritized replay (Schaul et al. 2016).

use rand::{Rng, RngExt};

use super::priorities::{importance_weights, Priorities, RawPriority};
use super::{spread_and_entropy, ReplayConfig, Sampler, SamplerState, TdMeter};

/// `P(i) = p_i^alpha / sum_j p_j^alpha`, `p_i = |delta_i| + eps`, drawn one slot per equal
/// stratum of the running sum; importance weights with beta annealed over training.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Prioritized {
    priorities: Priorities,
    cfg: ReplayConfig,
    episodes: usize,
    beta: f64,
    td: TdMeter,
}

impl Prioritized {
    /// A sampler for a storage of `cfg.capacity` and a run of `episodes` episodes.
    pub fn new(cfg: &ReplayConfig, episodes: usize) -> Self {
        Self {
            priorities: Priorities::new(
                cfg.capacity,
                cfg.per_alpha,
                RawPriority::Offset { eps: cfg.eps },
            ),
            cfg: cfg.clone(),
            episodes,
            beta: cfg.beta_start,
            td: TdMeter::default(),
        }
    }

    /// P(i) of slot `i`.
    pub fn probability(&self, i: usize) -> f64 {
        self.priorities.share(i)
    }
}

impl Sampler for Prioritized {
    fn on_insert(&mut self, slot: usize, len: usize) {
        self.priorities.insert(slot, len);
    }

    fn sample(&mut self, len: usize, rng: &mut dyn Rng, indices: &mut [usize]) {
        let total = self.priorities.total();
        if total <= 0.0 {
            indices
                .iter_mut()
                .for_each(|i| *i = rng.random_range(0..len));
            return;
        }
        let segment = total / indices.len() as f64;
        for (k, i) in indices.iter_mut().enumerate() {
            *i = self.priorities.stratum(k, segment, rng);
        }
    }

    fn weighted(&self) -> bool {
        true
    }

    fn importance_weights(&self, len: usize, indices: &[usize], weights: &mut [f32]) {
        let probs = indices.iter().map(|&i| self.probability(i));
        importance_weights(probs, len, self.beta, weights);
    }

    fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        self.td.add(td_errors);
        self.priorities.update(indices, td_errors);
    }

    fn begin_episode(&mut self, episode: usize) {
        self.beta = self.cfg.beta(episode, self.episodes);
        self.td.reset();
    }

    fn state(&self, len: usize) -> SamplerState {
        let (spread, entropy) = spread_and_entropy(self.priorities.leaves(len), 1.0);
        SamplerState {
            alpha: Some(self.priorities.alpha()),
            beta: Some(self.beta),
            mean_abs_td: self.td.mean(),
            priority_spread: Some(spread),
            priority_entropy: Some(entropy),
            ..Default::default()
        }
    }
}
