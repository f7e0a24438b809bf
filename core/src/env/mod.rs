//! The REMUS target-tracking MDP of SPEC §1: dynamics, target motion, state, reward.

mod config;
mod controller;
mod reward;
mod tracking;

pub use config::{EnvConfig, EpisodeSums};
pub use controller::{Pd, Policy, RandomPolicy, ZeroPolicy};
pub use reward::{RewardReading, TermForm};
pub use tracking::{Start, State, Step, TrackingEnv, STATE_DIM};

/// Dimension of the normalised action (sway, heave).
pub const ACTION_DIM: usize = 2;
