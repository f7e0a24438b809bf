//! Learner hyper-parameters (SPEC §2); every field is a spec key under `agent.`.

use serde::{Deserialize, Serialize};

use crate::nn::AdamConfig;

/// Network shapes, optimisers and the DDPG constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Hidden widths of the actor (ReLU); its output is tanh.
    pub actor_hidden: Vec<usize>,
    /// Hidden widths of the critic's state branch (empty: the state goes straight to the joint layers).
    pub critic_state_hidden: Vec<usize>,
    /// Hidden widths of the critic's action branch (empty: the action goes straight to the joint layers).
    pub critic_action_hidden: Vec<usize>,
    /// Hidden widths after the concatenation; a linear output of width 1 follows.
    pub critic_joint_hidden: Vec<usize>,
    /// Actor optimiser.
    pub actor_optimizer: AdamConfig,
    /// Critic optimiser.
    pub critic_optimizer: AdamConfig,
    /// Discount factor.
    pub gamma: f64,
    /// Soft target update rate (after every update).
    pub tau: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Std of the Gaussian exploration noise on the normalised action.
    pub exploration_std: f64,
    /// Factor applied to rewards before they are stored and learned from.
    pub reward_scale: f64,
    /// Output layers start in U(-limit, limit).
    pub output_init_limit: f64,
    /// Clipped double Q-learning (TD3's twin critics): a second critic, and TD targets from
    /// the smaller target value. Not the paper's learner; off by default.
    pub twin_critics: bool,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            actor_hidden: vec![256, 256],
            critic_state_hidden: vec![256],
            critic_action_hidden: vec![256],
            critic_joint_hidden: vec![256],
            actor_optimizer: AdamConfig::default(),
            critic_optimizer: AdamConfig::default(),
            gamma: 0.99,
            tau: 0.01,
            batch_size: 64,
            exploration_std: 0.1,
            reward_scale: 0.01,
            output_init_limit: 3e-3,
            twin_critics: false,
        }
    }
}
