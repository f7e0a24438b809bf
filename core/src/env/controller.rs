//! The policy interface and the reference controllers: PD, zero and uniform random.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use super::tracking::State;

/// Anything that maps a state to a normalised action; the trained actor implements it too.
pub trait Policy {
    /// The action for `state`; `rng` serves policies that randomise.
    fn act(&mut self, state: &State, rng: &mut dyn Rng) -> [f64; 2];
}

/// Proportional-derivative control on the observed relative position, per axis:
/// `a = clip(kp * obs_t + kd * (obs_t - obs_{t-1}) / dt, -1, 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pd {
    /// Proportional gain (1/m).
    pub kp: f64,
    /// Derivative gain (s/m).
    pub kd: f64,
    /// The environment step (s) used for the derivative.
    pub dt: f64,
}

impl Default for Pd {
    fn default() -> Self {
        Self {
            kp: 2.0,
            kd: 1.25,
            dt: 0.1,
        }
    }
}

impl Policy for Pd {
    fn act(&mut self, s: &State, _rng: &mut dyn Rng) -> [f64; 2] {
        let axis = |prev: f64, now: f64| {
            (self.kp * now + self.kd * (now - prev) / self.dt).clamp(-1.0, 1.0)
        };
        [axis(s[0], s[2]), axis(s[1], s[3])]
    }
}

/// Always zero force: the floor a learner must beat.
#[derive(Debug, Clone, Copy, Default)]
pub struct ZeroPolicy;

impl Policy for ZeroPolicy {
    fn act(&mut self, _s: &State, _rng: &mut dyn Rng) -> [f64; 2] {
        [0.0, 0.0]
    }
}

/// Uniform random actions in [-1, 1]^2 (also the learner's warm-up policy).
#[derive(Debug, Clone, Copy, Default)]
pub struct RandomPolicy;

impl Policy for RandomPolicy {
    fn act(&mut self, _s: &State, rng: &mut dyn Rng) -> [f64; 2] {
        [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)]
    }
}
