//! PER-DDPG's sampler: proportional prioritized replay (Schaul et al. 2016).

use rand::{Rng, RngExt};

use super::{spread_and_entropy, ReplayConfig, Sampler, SamplerState, SumTree, TdMeter};

/// Draws one slot from each of `indices.len()` equal segments of the tree's total
/// (stratified sampling); uniform over `0..len` if every weight is zero.
pub(crate) fn stratified(tree: &SumTree, len: usize, rng: &mut dyn Rng, indices: &mut [usize]) {
    let total = tree.total();
    if total <= 0.0 {
        indices
            .iter_mut()
            .for_each(|i| *i = rng.random_range(0..len));
        return;
    }
    let segment = total / indices.len() as f64;
    for (k, i) in indices.iter_mut().enumerate() {
        *i = tree.find((k as f64 + rng.random::<f64>()) * segment);
    }
}

/// `w_i = (L P(i))^-beta`, normalised by the batch's largest weight.
pub(crate) fn importance_weights(
    probs: impl Iterator<Item = f64>,
    len: usize,
    beta: f64,
    weights: &mut [f32],
) {
    let raw: Vec<f64> = probs.map(|p| (len as f64 * p).powf(-beta)).collect();
    let max = raw.iter().copied().fold(0.0, f64::max);
    for (w, r) in weights.iter_mut().zip(raw) {
        *w = (r / max) as f32;
    }
}

/// `P(i) = p_i^alpha / sum_j p_j^alpha`, `p_i = |delta_i| + eps`, new slots at the running
/// max priority, importance weights with beta annealed over training.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Prioritized {
    tree: SumTree,
    alpha: f64,
    eps: f64,
    max_priority: f64,
    cfg: ReplayConfig,
    episodes: usize,
    beta: f64,
    td: TdMeter,
}

impl Prioritized {
    /// A sampler for a storage of `cfg.capacity` and a run of `episodes` episodes.
    pub fn new(cfg: &ReplayConfig, episodes: usize) -> Self {
        Self {
            tree: SumTree::new(cfg.capacity),
            alpha: cfg.per_alpha,
            eps: cfg.eps,
            max_priority: 1.0,
            cfg: cfg.clone(),
            episodes,
            beta: cfg.beta_start,
            td: TdMeter::default(),
        }
    }

    /// P(i) of slot `i`.
    pub fn probability(&self, i: usize) -> f64 {
        self.tree.get(i) / self.tree.total()
    }
}

impl Sampler for Prioritized {
    fn on_insert(&mut self, slot: usize, _len: usize) {
        self.tree.set(slot, self.max_priority.powf(self.alpha));
    }

    fn sample(
        &mut self,
        len: usize,
        rng: &mut dyn Rng,
        indices: &mut [usize],
        weights: &mut [f32],
    ) -> bool {
        stratified(&self.tree, len, rng, indices);
        importance_weights(
            indices.iter().map(|&i| self.probability(i)),
            len,
            self.beta,
            weights,
        );
        true
    }

    fn update(&mut self, indices: &[usize], td_errors: &[f32]) {
        self.td.add(td_errors);
        for (&i, &d) in indices.iter().zip(td_errors) {
            let p = d.abs() as f64 + self.eps;
            self.max_priority = self.max_priority.max(p);
            self.tree.set(i, p.powf(self.alpha));
        }
    }

    fn begin_episode(&mut self, episode: usize) {
        self.beta = self.cfg.beta(episode, self.episodes);
        self.td.reset();
    }

    fn state(&self, len: usize) -> SamplerState {
        let (spread, entropy) = spread_and_entropy(self.tree.leaves(len), 1.0);
        SamplerState {
            alpha: Some(self.alpha),
            beta: Some(self.beta),
            mean_abs_td: self.td.mean(),
            priority_spread: Some(spread),
            priority_entropy: Some(entropy),
            ..Default::default()
        }
    }
}
