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
    /// Std of the Gaussian noise added to the target action in the TD target (TD3's target
    /// policy smoothing), normalised units; 0: none (DDPG).
    pub target_noise: f64,
    /// The target-action noise is clipped to +-this before it is added.
    pub target_noise_clip: f64,
    /// The actor and every target network are updated on every N-th critic update (TD3's
    /// delayed policy updates: 2); 1: on every update (DDPG).
    pub policy_delay: usize,
    /// Which TD error a twin-critic learner gives the replay for its priorities and its
    /// mean |delta|: the first critic's, or per sample the larger in magnitude of the two
    /// (the PER and LAP learners of Fujimoto et al. 2020).
    pub twin_td_error: TwinTdError,
    /// The large matrix products in f32 (the reference) or with bf16 inputs and f32
    /// accumulation (AMX where the CPU has it, else a bit-exact fallback).
    pub precision: crate::nn::Precision,
    /// The critic's loss (`mse`, `huber` or `pal`, with LAP's m and alpha); unset: the
    /// algorithm's own, MSE for DDPG, PER-DDPG and AERDPG and Huber for LAP
    /// (`Config::critic_loss`).
    pub critic_loss: Option<super::LossKind>,
}

/// Which critic's TD error a learner with twin critics reports, per sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TwinTdError {
    /// The first critic's delta (the one the actor follows).
    First,
    /// delta of the critic with the larger |delta|.
    Larger,
}

impl AgentConfig {
    /// Range checks of `agent.*`.
    pub fn validate(&self) -> Result<(), crate::config::ConfigError> {
        use crate::config::check;
        check(
            self.batch_size > 0,
            "agent.batch_size",
            "must be at least 1",
        )?;
        check(
            !self.actor_hidden.is_empty(),
            "agent.actor_hidden",
            "needs at least one hidden layer",
        )?;
        check(
            self.actor_hidden.iter().all(|&w| w > 0),
            "agent.actor_hidden",
            "widths must be positive",
        )?;
        for (k, v) in [
            ("agent.critic_state_hidden", &self.critic_state_hidden),
            ("agent.critic_action_hidden", &self.critic_action_hidden),
            ("agent.critic_joint_hidden", &self.critic_joint_hidden),
        ] {
            check(v.iter().all(|&w| w > 0), k, "widths must be positive")?;
        }
        check(
            (0.0..=1.0).contains(&self.gamma),
            "agent.gamma",
            "allowed: [0, 1]",
        )?;
        check(
            (0.0..=1.0).contains(&self.tau),
            "agent.tau",
            "allowed: [0, 1]",
        )?;
        check(
            self.target_noise >= 0.0,
            "agent.target_noise",
            "must be >= 0 (0: no target policy smoothing)",
        )?;
        check(
            self.target_noise_clip >= 0.0,
            "agent.target_noise_clip",
            "must be >= 0",
        )?;
        check(
            self.policy_delay >= 1,
            "agent.policy_delay",
            "must be at least 1 (1: the actor learns on every update)",
        )?;
        check(
            self.exploration_std >= 0.0,
            "agent.exploration_std",
            "must be >= 0",
        )?;
        for (k, o) in [
            ("agent.actor_optimizer", &self.actor_optimizer),
            ("agent.critic_optimizer", &self.critic_optimizer),
        ] {
            check(o.lr >= 0.0, &format!("{k}.lr"), "must be >= 0")?;
            check(
                (0.0..1.0).contains(&o.beta1),
                &format!("{k}.beta1"),
                "allowed: [0, 1)",
            )?;
            check(
                (0.0..1.0).contains(&o.beta2),
                &format!("{k}.beta2"),
                "allowed: [0, 1)",
            )?;
        }
        Ok(())
    }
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
            target_noise: 0.0,
            target_noise_clip: 0.5,
            policy_delay: 1,
            twin_td_error: TwinTdError::First,
            precision: crate::nn::Precision::F32,
            critic_loss: None,
        }
    }
}
