//! What the training loop and evaluations emit, and the sink they emit it to.

use serde::{Deserialize, Serialize};

use crate::replay::SamplerState;

/// Summary of one training episode (SPEC §3 columns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// 0-based training episode.
    pub episode: usize,
    /// Raw return R at this episode's kappa.
    #[serde(rename = "return")]
    pub return_: f64,
    /// The stationary score R_f (at kappa_final).
    pub return_final: f64,
    /// R under SPEC §1's reward at this episode's kappa, for a run of another reading with
    /// `train.spec_return` (None otherwise: under the SPEC reading it is `return_`).
    pub return_spec: Option<f64>,
    /// R_f under SPEC §1's reward (at kappa_final), where `return_spec` is recorded.
    pub return_spec_final: Option<f64>,
    /// S_pos = sum of the position term (SPEC: |eta|^2).
    pub s_pos: f64,
    /// S_v = sum of the speed term (SPEC: |eta_{t+1} - eta_t| / dt).
    pub s_v: f64,
    /// S_a = sum of the action term (SPEC: |a|^2).
    pub s_a: f64,
    /// The reward weight of this episode.
    pub kappa: f64,
    /// |eta| after the last step (m).
    pub final_distance: f64,
    /// Mean critic loss over the episode's updates (NaN before learning starts).
    pub critic_loss: f64,
    /// Mean Q(s, mu(s)) over the episode's updates (scaled reward units).
    pub actor_q: f64,
    /// Gradient updates in this episode.
    pub updates: usize,
    /// Environment steps since training began, at the end of this episode.
    pub env_steps: usize,
    /// The replay sampler's state.
    pub sampler: SamplerState,
}

/// One environment step of a recorded trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepRecord {
    /// Step index t (the state after the step is t + 1).
    pub t: usize,
    /// Simulation time after the step (s).
    pub time: f64,
    /// Relative position eta = target - AUV after the step (m).
    pub eta: [f64; 2],
    /// AUV position (m).
    pub auv_position: [f64; 2],
    /// AUV velocity (m/s).
    pub auv_velocity: [f64; 2],
    /// Target position (m).
    pub target_position: [f64; 2],
    /// Target velocity (m/s).
    pub target_velocity: [f64; 2],
    /// Normalised action applied.
    pub action: [f64; 2],
    /// Unscaled reward.
    pub reward: f64,
}

/// Which episode a trajectory belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum TrajectorySource {
    /// A training episode.
    Training {
        /// 0-based training episode.
        episode: usize,
    },
    /// An evaluation episode.
    Evaluation {
        /// Target-motion probability of the evaluation.
        p: f64,
        /// 0-based evaluation episode.
        episode: usize,
    },
}

/// Severity of a log line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Level {
    /// Progress.
    Info,
    /// Something worth a look (a diverging loss).
    Warning,
    /// A failure.
    Error,
}

/// Where training and evaluation send what they produce; it alone does I/O.
pub trait Recorder {
    /// A training episode ended.
    fn episode(&mut self, record: &EpisodeRecord) -> anyhow::Result<()>;
    /// An evaluation episode ended (its trajectory was sent just before).
    fn evaluation(&mut self, _episode: &super::EvalEpisode) -> anyhow::Result<()> {
        Ok(())
    }
    /// A recorded trajectory (training or evaluation).
    fn trajectory(&mut self, source: TrajectorySource, steps: &[StepRecord]) -> anyhow::Result<()>;
    /// A log line.
    fn log(&mut self, level: Level, message: &str) -> anyhow::Result<()>;
    /// Training can be resumed from `state` (between episodes): keep it if you want that.
    fn checkpoint(&mut self, _state: &super::TrainingState) -> anyhow::Result<()> {
        Ok(())
    }
}

/// A recorder that keeps episode records in memory and ignores the rest.
#[derive(Debug, Default)]
pub struct MemoryRecorder {
    /// The episodes, in order.
    pub episodes: Vec<EpisodeRecord>,
    /// Trajectories received.
    pub trajectories: usize,
}

impl Recorder for MemoryRecorder {
    fn episode(&mut self, record: &EpisodeRecord) -> anyhow::Result<()> {
        self.episodes.push(*record);
        Ok(())
    }
    fn trajectory(&mut self, _: TrajectorySource, _: &[StepRecord]) -> anyhow::Result<()> {
        self.trajectories += 1;
        Ok(())
    }
    fn log(&mut self, _: Level, _: &str) -> anyhow::Result<()> {
        Ok(())
    }
}
