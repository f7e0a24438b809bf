//! The priorities that PER-DDPG, AERDPG and LAP share: a raw priority per slot from its TD
//! error (`|delta_i| + eps`, or LAP's `max(|delta_i|, m)`), their alpha-th powers in a sum
//! tree, new slots at the running maximum.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use super::SumTree;

/// How a TD error becomes a raw priority.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RawPriority {
    /// `|delta| + eps` (Schaul et al. 2016); the running maximum starts at 1.
    Offset {
        /// Keeps every priority above zero.
        eps: f64,
    },
    /// `max(|delta|, min)` (LAP, Fujimoto et al. 2020); the running maximum starts at `min`.
    Floor {
        /// The minimum priority m.
        min: f64,
    },
}

impl RawPriority {
    fn of(self, td_error: f32) -> f64 {
        match self {
            RawPriority::Offset { eps } => td_error.abs() as f64 + eps,
            RawPriority::Floor { min } => (td_error.abs() as f64).max(min),
        }
    }

    fn initial_max(self) -> f64 {
        match self {
            RawPriority::Offset { .. } => 1.0,
            RawPriority::Floor { min } => min,
        }
    }
}

/// Raw priorities and the tree of their alpha-th powers over the filled slots.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Priorities {
    tree: SumTree,
    raw: Vec<f64>,
    len: usize,
    alpha: f64,
    rule: RawPriority,
    max_raw: f64,
}

impl Priorities {
    /// Empty priorities for `capacity` slots, exponent `alpha`, raw priorities by `rule`.
    pub fn new(capacity: usize, alpha: f64, rule: RawPriority) -> Self {
        Self {
            tree: SumTree::new(capacity),
            raw: vec![0.0; capacity],
            len: 0,
            alpha,
            rule,
            max_raw: rule.initial_max(),
        }
    }

    // Exact at alpha 0 and 1 without a pow call (AERDPG's ramp passes through both).
    fn power(&self, raw: f64) -> f64 {
        if self.alpha == 0.0 {
            1.0
        } else if self.alpha == 1.0 {
            raw
        } else {
            raw.powf(self.alpha)
        }
    }

    /// A transition was written into `slot` (the storage now holds `len`): it gets the
    /// running maximum priority, so that it is replayed soon.
    pub fn insert(&mut self, slot: usize, len: usize) {
        self.len = len;
        self.raw[slot] = self.max_raw;
        self.tree.set(slot, self.power(self.max_raw));
    }

    /// The learner's new TD errors for `indices`.
    pub fn update(&mut self, indices: &[usize], td_errors: &[f32]) {
        for (&i, &d) in indices.iter().zip(td_errors) {
            let r = self.rule.of(d);
            self.max_raw = self.max_raw.max(r);
            self.raw[i] = r;
            self.tree.set(i, self.power(r));
        }
    }

    /// Sets alpha and re-derives every leaf from the raw priorities (O(L)).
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

    /// Sum of `p_i^alpha` over the filled slots.
    pub fn total(&self) -> f64 {
        self.tree.total()
    }

    /// `p_i^alpha / sum_j p_j^alpha`: the probability of slot `i` in a draw by priority.
    pub fn share(&self, i: usize) -> f64 {
        self.tree.get(i) / self.tree.total()
    }

    /// The slot of stratum `k` of a stratified draw whose strata are `segment` wide: uniform
    /// within `[k segment, (k + 1) segment)` of the running sum.
    pub fn stratum(&self, k: usize, segment: f64, rng: &mut dyn Rng) -> usize {
        self.tree.find((k as f64 + rng.random::<f64>()) * segment)
    }

    /// One slot drawn with probability [`share`](Self::share) (an independent draw).
    pub fn draw(&self, rng: &mut dyn Rng) -> usize {
        self.tree.find(rng.random::<f64>() * self.tree.total())
    }

    /// `p_i^alpha` of the first `n` slots.
    pub fn leaves(&self, n: usize) -> impl Iterator<Item = f64> + Clone + '_ {
        self.tree.leaves(n)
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
