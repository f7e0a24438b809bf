//! A binary sum tree in f64: O(log n) updates and prefix-sum search.

use serde::{Deserialize, Serialize};

/// Leaves hold non-negative weights; every inner node is the sum of its two children.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SumTree {
    leaves: usize,
    nodes: Vec<f64>,
}

impl SumTree {
    /// A tree of at least `capacity` zero leaves.
    pub fn new(capacity: usize) -> Self {
        let leaves = capacity.max(1).next_power_of_two();
        Self {
            leaves,
            nodes: vec![0.0; 2 * leaves],
        }
    }

    /// Sum of all leaves.
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    /// The weight of leaf `i`.
    pub fn get(&self, i: usize) -> f64 {
        self.nodes[self.leaves + i]
    }

    /// Sets leaf `i` to `value` (>= 0) and recomputes its ancestors from their children,
    /// so that every node stays exactly the sum of its children.
    pub fn set(&mut self, i: usize, value: f64) {
        debug_assert!(
            value >= 0.0 && value.is_finite(),
            "priority {value} is not a finite non-negative number"
        );
        let mut node = self.leaves + i;
        self.nodes[node] = value;
        while node > 1 {
            node /= 2;
            self.nodes[node] = self.nodes[2 * node] + self.nodes[2 * node + 1];
        }
    }

    /// Replaces every leaf (`values` for the first ones, zero after) and rebuilds in O(n).
    pub fn rebuild(&mut self, values: impl IntoIterator<Item = f64>) {
        let leaves = &mut self.nodes[self.leaves..];
        leaves.fill(0.0);
        for (leaf, v) in leaves.iter_mut().zip(values) {
            *leaf = v;
        }
        for node in (1..self.leaves).rev() {
            self.nodes[node] = self.nodes[2 * node] + self.nodes[2 * node + 1];
        }
    }

    /// The leaf where the running sum of weights passes `x` (0 <= x < total). Never returns a
    /// zero-weight leaf while the total is positive: at each node it only descends into a
    /// child whose sum is positive, which also absorbs rounding at the right edge.
    pub fn find(&self, mut x: f64) -> usize {
        let mut node = 1;
        while node < self.leaves {
            let left = 2 * node;
            let (l, r) = (self.nodes[left], self.nodes[left + 1]);
            if (x < l && l > 0.0) || r <= 0.0 {
                node = left;
            } else {
                x -= l;
                node = left + 1;
            }
        }
        node - self.leaves
    }

    /// Iterator over the first `n` leaves.
    pub fn leaves(&self, n: usize) -> impl Iterator<Item = f64> + Clone + '_ {
        self.nodes[self.leaves..self.leaves + n].iter().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn root_equals_sum_of_leaves_after_a_million_updates() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 1000;
        let mut tree = SumTree::new(n);
        for _ in 0..1_000_000 {
            let i = rng.random_range(0..n);
            let v: f64 = rng.random::<f64>() * 10f64.powi(rng.random_range(-6..3));
            tree.set(i, v);
        }
        let naive: f64 = tree.leaves(n).sum();
        assert!(
            ((tree.total() - naive) / naive).abs() < 1e-9,
            "{} vs {naive}",
            tree.total()
        );
    }

    #[test]
    fn find_walks_the_prefix_sums_and_skips_zero_leaves() {
        let mut tree = SumTree::new(5);
        for (i, v) in [1.0, 0.0, 2.0, 0.0, 3.0].into_iter().enumerate() {
            tree.set(i, v);
        }
        assert_eq!(tree.total(), 6.0);
        assert_eq!(tree.find(0.0), 0);
        assert_eq!(tree.find(0.999), 0);
        assert_eq!(tree.find(1.0), 2);
        assert_eq!(tree.find(2.999), 2);
        assert_eq!(tree.find(3.0), 4);
        // Past the total (rounding): still a positive leaf, never the empty slots 5..8.
        assert_eq!(tree.find(6.5), 4);
        tree.rebuild([0.0, 0.0, 0.0, 5.0]);
        assert_eq!(tree.total(), 5.0);
        assert_eq!(tree.find(0.0), 3);
    }
}
