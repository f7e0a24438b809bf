//! The training loop's and the evaluations' settings (SPEC §2-§3); every field is a spec key
//! under `train.` or `eval.`.

use serde::{Deserialize, Serialize};

use crate::config::{check, ConfigError};
use crate::env::Pd;

/// Training-loop settings (SPEC §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Training episodes.
    pub episodes: usize,
    /// Environment steps with uniform random actions before the first update. Unset: when the
    /// replay buffer is full (`replay.capacity` steps; SPEC §2, the paper's Algorithm 1 line 5).
    pub learning_starts: Option<usize>,
    /// Gradient updates per environment step once learning has started.
    pub updates_per_step: usize,
    /// Record the step trajectory of every N-th training episode (and of the last); 0: none.
    pub trajectory_every: usize,
    /// Price every sampled transition's reward at the current episode's kappa, from the reward
    /// terms stored with it, instead of keeping the reward of the kappa it was collected at.
    /// Not in the paper; off by default.
    pub relabel_kappa: bool,
    /// Also record each training episode's return under SPEC §1's reward (`return_spec` and
    /// `return_spec_final` in `episodes.parquet` and the MCAP), for a run of another
    /// `env.reward` reading, so that its Table 2 can be read in the paper's units (issue 44).
    /// Off by default: the records made before it existed keep their bytes.
    pub spec_return: bool,
    /// Write a checkpoint every N training episodes (and after the last), from which a
    /// stopped or killed run resumes bit-identically; 0: only after the last.
    pub checkpoint_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            episodes: 2000,
            learning_starts: None,
            updates_per_step: 1,
            trajectory_every: 100,
            relabel_kappa: false,
            spec_return: false,
            checkpoint_every: 100,
        }
    }
}

/// Evaluation settings (SPEC §3, Tables 3 and 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Evaluation episodes of a trained actor (and of the PD row).
    pub episodes: usize,
    /// Target-motion probabilities of the evaluations after training.
    pub p: Vec<f64>,
    /// Settling band as a fraction of the initial offset.
    pub settling_band: f64,
    /// Samples at the end over which the steady-state error is averaged.
    pub steady_state_samples: usize,
    /// First sample of the Table 4 window.
    pub window_from: usize,
    /// Last sample (inclusive) of the Table 4 window.
    pub window_to: usize,
    /// The PD controller's gains.
    pub pd: Pd,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            episodes: 100,
            p: vec![0.0, 0.25, 0.5],
            settling_band: 0.02,
            steady_state_samples: 50,
            window_from: 50,
            window_to: 200,
            pd: Pd::default(),
        }
    }
}

impl TrainConfig {
    /// Range checks of `train.*`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.episodes > 0, "train.episodes", "must be at least 1")?;
        check(
            self.updates_per_step > 0,
            "train.updates_per_step",
            "must be at least 1",
        )
    }
}

impl EvalConfig {
    /// Range checks of `eval.*`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.p.iter().all(|p| (0.0..=1.0).contains(p)),
            "eval.p",
            "probabilities in [0, 1]",
        )?;
        check(
            self.window_from <= self.window_to,
            "eval.window_from",
            "allowed: window_from <= window_to",
        )?;
        check(
            self.settling_band > 0.0,
            "eval.settling_band",
            "must be positive",
        )
    }
}
