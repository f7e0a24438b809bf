//! One FIFO transition storage and the samplers layered on it: the paper's three, uniform
//! (DDPG), prioritized (PER-DDPG) and adaptive (AERDPG), and LAP. A sampler overrides only
//! how slots are drawn, how they are weighted and how priorities follow the TD errors (the
//! critic's loss is the learner's, `agent.critic_loss`); a new one is one file implementing [`Sampler`].

mod adaptive;
mod buffer;
mod config;
mod lap;
mod priorities;
mod prioritized;
mod storage;
mod sum_tree;
mod uniform;

pub use adaptive::Adaptive;
pub use buffer::{ReplayBuffer, Sample};
pub use config::{AlphaSchedule, ReplayConfig, ScheduleShape};
pub use lap::Lap;
pub use priorities::{Priorities, RawPriority};
pub use prioritized::Prioritized;
pub use storage::Storage;
pub use sum_tree::SumTree;
pub use uniform::Uniform;

use rand::Rng;
use serde::{Deserialize, Serialize};

/// The three algorithms of the paper, one learner and three ways to sample its replay, and
/// LAP, a fourth way (not in the paper). Named after the paper's DDPG learner; with another
/// learner (`agent.learner`) the name stands for the sampler.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Serialize,
    Deserialize,
    strum::IntoStaticStr,
    strum::EnumString,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Algorithm {
    /// DDPG: uniform replay.
    Ddpg,
    /// PER-DDPG: proportional prioritized replay (Schaul et al. 2016).
    PerDdpg,
    /// AERDPG: the paper's adaptive replay.
    Aerdpg,
    /// LAP: loss-adjusted prioritized replay (Fujimoto, Meger and Precup 2020).
    Lap,
}

impl Algorithm {
    /// The paper's algorithms, in its column order.
    pub const PAPER: [Algorithm; 3] = [Algorithm::Ddpg, Algorithm::PerDdpg, Algorithm::Aerdpg];

    /// Every algorithm: the paper's, in its column order, then LAP.
    pub const ALL: [Algorithm; 4] = [
        Algorithm::Ddpg,
        Algorithm::PerDdpg,
        Algorithm::Aerdpg,
        Algorithm::Lap,
    ];

    /// The spec spelling (`ddpg`, `per-ddpg`, `aerdpg`, `lap`).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The algorithm of spec spelling `name`, or what is allowed.
    pub fn parse(name: &str) -> Result<Self, String> {
        name.parse()
            .map_err(|_| format!("unknown algorithm `{name}`; allowed: {}", Self::allowed()))
    }

    /// The paper's spelling (`DDPG`, `PER DDPG`, `AERDPG`; `LAP`).
    pub fn label(self) -> &'static str {
        match self {
            Algorithm::Ddpg => "DDPG",
            Algorithm::PerDdpg => "PER DDPG",
            Algorithm::Aerdpg => "AERDPG",
            Algorithm::Lap => "LAP",
        }
    }

    /// The sampler alone (`uniform`, `PER`, `AER`, `LAP`), for another learner than the
    /// paper's.
    pub fn sampler_label(self) -> &'static str {
        match self {
            Algorithm::Ddpg => "uniform",
            Algorithm::PerDdpg => "PER",
            Algorithm::Aerdpg => "AER",
            Algorithm::Lap => "LAP",
        }
    }

    /// The spec spellings, for error messages.
    pub fn allowed() -> String {
        Self::ALL.map(Self::name).join(", ")
    }

    /// The sampler of this algorithm for a run of `episodes` episodes.
    pub fn sampler(self, cfg: &ReplayConfig, episodes: usize) -> AnySampler {
        match self {
            Algorithm::Ddpg => AnySampler::Uniform(Uniform::new()),
            Algorithm::PerDdpg => AnySampler::Prioritized(Prioritized::new(cfg, episodes)),
            Algorithm::Aerdpg => AnySampler::Adaptive(Adaptive::new(cfg, episodes)),
            Algorithm::Lap => AnySampler::Lap(Lap::new(cfg)),
        }
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The sampler's state at the end of an episode, for the training record.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SamplerState {
    /// Priority exponent in force (None for uniform).
    pub alpha: Option<f64>,
    /// Importance-sampling exponent (None where no weights are used).
    pub beta: Option<f64>,
    /// AERDPG's offset b.
    pub offset_b: Option<f64>,
    /// Probability mu that a draw goes by priority (AERDPG), at the current buffer size.
    pub priority_share: Option<f64>,
    /// Mean |delta| of the sampled batches since the episode began (NaN before learning).
    pub mean_abs_td: f64,
    /// max P(i) / min P(i) over the filled slots (None for uniform).
    pub priority_spread: Option<f64>,
    /// Entropy of P divided by ln L: 1 is uniform (None for uniform).
    pub priority_entropy: Option<f64>,
}

/// How a batch of slots is drawn from the filled part of the storage.
pub trait Sampler {
    /// A transition was written into `slot`; the storage now holds `len`.
    fn on_insert(&mut self, slot: usize, len: usize);
    /// Draws `indices.len()` slots out of `0..len`.
    fn sample(&mut self, len: usize, rng: &mut dyn Rng, indices: &mut [usize]);
    /// Whether the learner weighs the samples (importance sampling).
    fn weighted(&self) -> bool {
        false
    }
    /// The importance weights of the slots `indices` just drawn from `0..len`, the largest
    /// one (called only when [`weighted`](Self::weighted)).
    fn importance_weights(&self, _len: usize, _indices: &[usize], _weights: &mut [f32]) {}
    /// The learner's new TD errors for the slots just sampled.
    fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]);
    /// Called before 0-based training episode `episode`.
    fn begin_episode(&mut self, episode: usize);
    /// The state to record for the episode that just ended.
    fn state(&self, len: usize) -> SamplerState;
}

/// One of the samplers, as a value: a checkpoint stores it whole (priorities, alpha,
/// beta, the running max priority).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum AnySampler {
    /// DDPG's.
    Uniform(Uniform),
    /// PER-DDPG's.
    Prioritized(Prioritized),
    /// AERDPG's.
    Adaptive(Adaptive),
    /// LAP's.
    Lap(Lap),
}

impl AnySampler {
    fn inner(&self) -> &dyn Sampler {
        match self {
            AnySampler::Uniform(s) => s,
            AnySampler::Prioritized(s) => s,
            AnySampler::Adaptive(s) => s,
            AnySampler::Lap(s) => s,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn Sampler {
        match self {
            AnySampler::Uniform(s) => s,
            AnySampler::Prioritized(s) => s,
            AnySampler::Adaptive(s) => s,
            AnySampler::Lap(s) => s,
        }
    }
}

impl Sampler for AnySampler {
    fn on_insert(&mut self, slot: usize, len: usize) {
        self.inner_mut().on_insert(slot, len)
    }
    fn sample(&mut self, len: usize, rng: &mut dyn Rng, indices: &mut [usize]) {
        self.inner_mut().sample(len, rng, indices)
    }
    fn weighted(&self) -> bool {
        self.inner().weighted()
    }
    fn importance_weights(&self, len: usize, indices: &[usize], weights: &mut [f32]) {
        self.inner().importance_weights(len, indices, weights)
    }
    fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        self.inner_mut().update_priorities(indices, td_errors)
    }
    fn begin_episode(&mut self, episode: usize) {
        self.inner_mut().begin_episode(episode)
    }
    fn state(&self, len: usize) -> SamplerState {
        self.inner().state(len)
    }
}

/// Running mean of |delta| over the batches of one episode.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub(crate) struct TdMeter {
    sum: f64,
    count: usize,
}

impl TdMeter {
    pub(crate) fn add(&mut self, td: &[f32]) {
        self.sum += td.iter().map(|d| d.abs() as f64).sum::<f64>();
        self.count += td.len();
    }

    pub(crate) fn mean(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.sum / self.count as f64
        }
    }

    pub(crate) fn reset(&mut self) {
        *self = Self::default();
    }
}

/// Spread (max/min) and normalised entropy of the distribution proportional to `values`,
/// mixed with a uniform share: `P(i) = share * v_i / sum v + (1 - share) / L`.
pub(crate) fn spread_and_entropy(
    values: impl Iterator<Item = f64> + Clone,
    share: f64,
) -> (f64, f64) {
    let (total, n) = values
        .clone()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n < 2 || total <= 0.0 {
        return (1.0, 1.0);
    }
    let uniform = (1.0 - share) / n as f64;
    let (mut lo, mut hi, mut h) = (f64::INFINITY, 0.0f64, 0.0);
    for v in values {
        let p = share * v / total + uniform;
        lo = lo.min(p);
        hi = hi.max(p);
        if p > 0.0 {
            h -= p * p.ln();
        }
    }
    (hi / lo, h / (n as f64).ln())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_algorithm_is_spelled_in_specs_as_its_name_says() {
        for a in Algorithm::ALL {
            assert_eq!(serde_json::to_value(a).unwrap(), a.name());
            let back: Algorithm = serde_json::from_value(a.name().into()).unwrap();
            assert_eq!(back, a);
            assert_eq!(Algorithm::parse(a.name()), Ok(a));
        }
        assert_eq!(Algorithm::allowed(), "ddpg, per-ddpg, aerdpg, lap");
        assert!(Algorithm::parse("per_ddpg")
            .unwrap_err()
            .contains("allowed: ddpg, per-ddpg"));
    }
}
