//! Shards of a plan (`--shard I/N`, one Slurm array task each): disjoint, covering the plan,
//! balanced by each run's estimated cost.

use std::str::FromStr;

use super::PlannedRun;
use crate::agent::update_flops;

/// Shard `index` of `count` (0 <= index < count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which shard, 0-based.
    pub index: usize,
    /// How many.
    pub count: usize,
}

/// Parses `--shard I/N`; the error says what is allowed.
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    s.parse()
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s}: expected I/N with 0 <= I < N, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// Estimated cost of a run in FLOPs of learner updates.
pub fn run_cost(run: &PlannedRun) -> f64 {
    let c = &run.config;
    c.total_updates() as f64 * update_flops(&c.agent) + 1.0
}

impl Shard {
    /// This shard's runs of `runs`: longest-processing-time-first assignment (ties by id).
    pub fn of(self, runs: Vec<PlannedRun>) -> Vec<PlannedRun> {
        let mut order: Vec<(f64, usize)> = runs
            .iter()
            .enumerate()
            .map(|(i, r)| (run_cost(r), i))
            .collect();
        order.sort_by(|a, b| {
            b.0.total_cmp(&a.0)
                .then_with(|| runs[a.1].id.cmp(&runs[b.1].id))
        });
        let mut load = vec![0.0f64; self.count];
        let mut owner = vec![0usize; runs.len()];
        for (cost, i) in order {
            let least = (0..self.count)
                .min_by(|&a, &b| load[a].total_cmp(&load[b]).then(a.cmp(&b)))
                .expect("count > 0");
            load[least] += cost;
            owner[i] = least;
        }
        runs.into_iter()
            .enumerate()
            .filter(|(i, _)| owner[*i] == self.index)
            .map(|(_, r)| r)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::{expand, Spec};

    #[test]
    fn shards_are_disjoint_cover_the_plan_and_balance_its_cost() {
        let spec = Spec::parse_str(
            std::path::Path::new("s.toml"),
            "[experiment]\nname = \"s\"\nseeds = 5\n[grid]\n\"train.episodes\" = [600, 900, 1500]\n",
        )
        .unwrap();
        let runs = expand(&spec).unwrap();
        let count = 4;
        let shards: Vec<Vec<PlannedRun>> = (0..count)
            .map(|index| Shard { index, count }.of(runs.clone()))
            .collect();
        let mut ids: Vec<&str> = shards.iter().flatten().map(|r| r.id.as_str()).collect();
        ids.sort();
        let mut all: Vec<&str> = runs.iter().map(|r| r.id.as_str()).collect();
        all.sort();
        assert_eq!(ids, all, "every run in exactly one shard");
        let loads: Vec<f64> = shards
            .iter()
            .map(|s| s.iter().map(run_cost).sum())
            .collect();
        let largest = runs.iter().map(run_cost).fold(0.0, f64::max);
        let (lo, hi) = loads
            .iter()
            .fold((f64::MAX, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(hi - lo <= largest, "loads {loads:?}");
        assert_eq!(
            "1/4".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 4 }
        );
        for bad in ["4/4", "0/0", "1", "a/b"] {
            assert!(
                parse_shard(bad).unwrap_err().contains("0 <= I < N"),
                "{bad}"
            );
        }
    }
}
