//! LAP, loss-adjusted prioritized replay (Fujimoto, Meger and Precup 2020): `P(i) =
//! p_i^alpha / sum_j p_j^alpha` with `p_i = max(|delta_i|, m)`, no importance weights, and (by
//! default, `agent.critic_loss`, a step of the learner) the critic's loss Huber with threshold m. Where |delta| <= m every slot weighs the same and the
//! loss is half the squared error: uniform replay of the mean squared error. Above m a slot
//! is drawn by |delta|^alpha while its gradient is capped at m, the paper's pairing of
//! sampling and loss that removes PER's bias without importance weights.
//!
//! m is in the learner's units, i.e. in rewards times `agent.reward_scale`. The paper's
//! m = 1 is one unit of its tasks' rewards; `replay.lap_min_priority` defaults to 1 unit of
//! this task's reward seen by the learner, 0.01 (SPEC's scale 0.01). With m above every
//! |delta| LAP reduces to uniform sampling of half the squared error (which Adam, invariant
//! to a gradient's scale, follows almost as it follows the whole one): TD3 with uniform replay.

use rand::{Rng, RngExt};

use super::priorities::{Priorities, RawPriority};
use super::{spread_and_entropy, ReplayConfig, Sampler, SamplerState, TdMeter};

/// The LAP sampler: the shared priorities floored at m, drawn independently per slot.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Lap {
    priorities: Priorities,
    td: TdMeter,
}

impl Lap {
    /// A sampler for a storage of `cfg.capacity`.
    pub fn new(cfg: &ReplayConfig) -> Self {
        let rule = RawPriority::Floor {
            min: cfg.lap_min_priority,
        };
        Self {
            priorities: Priorities::new(cfg.capacity, cfg.lap_alpha, rule),
            td: TdMeter::default(),
        }
    }

    /// P(i) of slot `i`.
    pub fn probability(&self, i: usize) -> f64 {
        self.priorities.share(i)
    }
}

impl Sampler for Lap {
    fn on_insert(&mut self, slot: usize, len: usize) {
        self.priorities.insert(slot, len);
    }

    fn sample(&mut self, len: usize, rng: &mut dyn Rng, indices: &mut [usize]) {
        // Independent draws, as LAP-PAL's buffer makes them (PER's are stratified).
        let by_priority = self.priorities.total() > 0.0;
        for i in indices.iter_mut() {
            *i = if by_priority {
                self.priorities.draw(rng)
            } else {
                rng.random_range(0..len)
            };
        }
    }

    fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        self.td.add(td_errors);
        self.priorities.update(indices, td_errors);
    }

    fn begin_episode(&mut self, _episode: usize) {
        self.td.reset();
    }

    fn state(&self, len: usize) -> SamplerState {
        let (spread, entropy) = spread_and_entropy(self.priorities.leaves(len), 1.0);
        SamplerState {
            alpha: Some(self.priorities.alpha()),
            mean_abs_td: self.td.mean(),
            priority_spread: Some(spread),
            priority_entropy: Some(entropy),
            ..Default::default()
        }
    }
}
