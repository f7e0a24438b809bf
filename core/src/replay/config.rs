//! Replay hyper-parameters (SPEC §2); every field is a spec key under `replay.`.

use serde::{Deserialize, Serialize};

/// Shapes of the AERDPG alpha schedule over training episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScheduleShape {
    /// `end` throughout.
    Constant,
    /// `start` until `begin_episode`, a straight line to `end` at `end_episode`, then `end`.
    Linear,
    /// `start` before `end_episode`, `end` from it on.
    Step,
    /// `end - (end - start) exp(-(e - begin_episode) / time_constant)` after `begin_episode`.
    Exponential,
}

/// alpha(e) for 0-based training episode e.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlphaSchedule {
    /// The schedule's shape.
    pub shape: ScheduleShape,
    /// Value at the beginning.
    pub start: f64,
    /// Value at the end (the constant value for `constant`).
    pub end: f64,
    /// Episode where a linear ramp or exponential approach begins.
    pub begin_episode: usize,
    /// Episode where a linear ramp ends, or where a step happens.
    pub end_episode: usize,
    /// Episodes per e-fold of an exponential approach.
    pub time_constant: f64,
}

impl Default for AlphaSchedule {
    fn default() -> Self {
        Self {
            shape: ScheduleShape::Linear,
            start: 0.0,
            end: 1.0,
            begin_episode: 0,
            end_episode: 1000,
            time_constant: 250.0,
        }
    }
}

impl AlphaSchedule {
    /// alpha at 0-based episode `e`.
    pub fn at(&self, e: usize) -> f64 {
        let e = e as f64;
        let (b, f) = (self.begin_episode as f64, self.end_episode as f64);
        match self.shape {
            ScheduleShape::Constant => self.end,
            ScheduleShape::Linear if e <= b => self.start,
            ScheduleShape::Linear if e >= f => self.end,
            ScheduleShape::Linear => self.start + (self.end - self.start) * (e - b) / (f - b),
            ScheduleShape::Step if e < f => self.start,
            ScheduleShape::Step => self.end,
            ScheduleShape::Exponential => {
                let x = ((e - b).max(0.0)) / self.time_constant;
                self.end - (self.end - self.start) * (-x).exp()
            }
        }
    }
}

/// Storage size and the parameters of the prioritized and adaptive samplers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayConfig {
    /// FIFO capacity in transitions.
    pub capacity: usize,
    /// PER's priority exponent.
    pub per_alpha: f64,
    /// Added to |delta| so that no priority is zero.
    pub eps: f64,
    /// Importance-sampling exponent at the first episode (annealed linearly to `beta_end`).
    pub beta_start: f64,
    /// Importance-sampling exponent at the last episode.
    pub beta_end: f64,
    /// AERDPG's alpha(e).
    pub alpha: AlphaSchedule,
    /// AERDPG's offset b (uniform share of draws 1 - 1/(1 + L b)).
    pub offset_b: f64,
    /// AERDPG with importance weights from the exact mixture probability (the paper has none).
    pub importance_sampling: bool,
    /// LAP's priority exponent (Fujimoto et al. 2020: 0.4).
    pub lap_alpha: f64,
    /// LAP's minimum priority m, also its Huber loss's threshold, in the learner's units
    /// (rewards times `agent.reward_scale`): 0.01 is one unit of this task's reward, as the
    /// paper's m = 1 is one unit of its tasks' (see `replay::Lap`).
    pub lap_min_priority: f64,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        Self {
            capacity: 100_000,
            per_alpha: 0.6,
            eps: 1e-6,
            beta_start: 0.4,
            beta_end: 1.0,
            alpha: AlphaSchedule::default(),
            offset_b: 1e-6,
            importance_sampling: false,
            lap_alpha: 0.4,
            lap_min_priority: 0.01,
        }
    }
}

impl ReplayConfig {
    /// Range checks of `replay.*`.
    pub fn validate(&self) -> Result<(), crate::config::ConfigError> {
        use crate::config::check;
        check(self.capacity > 0, "replay.capacity", "must be at least 1")?;
        check(self.per_alpha >= 0.0, "replay.per_alpha", "must be >= 0")?;
        check(self.eps >= 0.0, "replay.eps", "must be >= 0")?;
        check(self.lap_alpha >= 0.0, "replay.lap_alpha", "must be >= 0")?;
        check(
            self.lap_min_priority > 0.0,
            "replay.lap_min_priority",
            &format!(
                "is {}, must be > 0 (it is also the Huber loss's threshold: at 0 the critic would get no gradient)",
                self.lap_min_priority
            ),
        )?;
        check(
            self.offset_b >= 0.0,
            "replay.offset_b",
            &format!("is {}, allowed: b >= 0", self.offset_b),
        )?;
        check(
            self.alpha.start >= 0.0 && self.alpha.end >= 0.0,
            "replay.alpha",
            "alpha must stay >= 0",
        )?;
        check(
            self.alpha.time_constant > 0.0,
            "replay.alpha.time_constant",
            "must be positive",
        )?;
        check(
            self.alpha.begin_episode <= self.alpha.end_episode,
            "replay.alpha.begin_episode",
            "allowed: begin_episode <= end_episode",
        )
    }

    /// beta at 0-based episode `e` of `episodes`.
    pub fn beta(&self, e: usize, episodes: usize) -> f64 {
        let frac = if episodes <= 1 {
            1.0
        } else {
            (e as f64 / (episodes - 1) as f64).min(1.0)
        };
        self.beta_start + (self.beta_end - self.beta_start) * frac
    }
}
