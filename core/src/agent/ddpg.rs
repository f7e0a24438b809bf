//! Deep deterministic policy gradient (Lillicrap et al. 2016) on preallocated buffers.

use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::critic_weights::{CriticWeights, TwinCritic};
use super::packed::{adam_step, soft_update, weights, NetPacks, Which};
use super::{actor_net, Actor, AgentConfig, Critic, CriticBuffers, CriticLoss, TwinTdError};
use crate::env::{State, ACTION_DIM, STATE_DIM};
use crate::nn::{Adam, AlignedVec, Mlp, MlpBuffers, Real};

/// A minibatch of transitions, column-major (`STATE_DIM x n` etc.), rewards already scaled.
#[derive(Debug, Clone)]
pub struct Batch<T = f32> {
    /// s_t, one column per sample.
    pub states: Vec<T>,
    /// a_t.
    pub actions: Vec<T>,
    /// Scaled r_t.
    pub rewards: Vec<T>,
    /// s_{t+1}.
    pub next_states: Vec<T>,
}

impl<T: Real> Batch<T> {
    /// A zeroed batch of `n` samples.
    pub fn zeros(n: usize) -> Self {
        Self {
            states: vec![T::zero(); STATE_DIM * n],
            actions: vec![T::zero(); ACTION_DIM * n],
            rewards: vec![T::zero(); n],
            next_states: vec![T::zero(); STATE_DIM * n],
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// True for a batch of no samples.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// What one update reports.
#[derive(Debug)]
pub struct UpdateOutcome<'a, T> {
    /// delta_i = y_i - Q(s_i, a_i) before the update, per sample (scaled reward units); with
    /// twin critics the one `agent.twin_td_error` names.
    pub td_errors: &'a [T],
    /// The (weighted) mean loss of the first critic's TD errors that it descended.
    pub critic_loss: f64,
    /// Mean Q(s, mu(s)) the actor ascended; None on an update that left the actor alone
    /// (`agent.policy_delay`).
    pub actor_q: Option<f64>,
}

/// Actor, critic, their targets and optimisers, and every buffer an update needs.
#[derive(Debug, Clone)]
pub struct Ddpg<T: Real = f32> {
    cfg: AgentConfig,
    actor: Actor<T>,
    actor_target: Vec<T>,
    actor_grads: AlignedVec<T>,
    actor_opt: Adam<T>,
    /// The actor's packed bf16 weights (bf16 learners only; rebuilt when None).
    actor_packs: Option<NetPacks>,
    critic: Critic,
    q: CriticWeights<T>,
    twin: Option<TwinCritic<T>>,
    actor_buf: MlpBuffers<T>,
    critic_buf: CriticBuffers<T>,
    td: Vec<T>,
    dq_da: AlignedVec<T>,
    /// a' of the TD target: mu'(s'), smoothed with clipped noise by `agent.target_noise`.
    next_actions: Vec<T>,
    /// Critic updates made, for `agent.policy_delay`.
    critic_updates: u64,
}

/// What of a learner outlives an update (everything but its scratch buffers): a checkpoint
/// stores a [`Ddpg`] as this.
#[derive(Serialize, Deserialize)]
#[serde(bound(deserialize = "T: Deserialize<'de> + Copy + Default"))]
struct LearnerState<T> {
    cfg: AgentConfig,
    actor: Vec<T>,
    actor_target: Vec<T>,
    actor_grads: AlignedVec<T>,
    actor_opt: Adam<T>,
    q: CriticWeights<T>,
    twin: Option<CriticWeights<T>>,
    critic_updates: u64,
}

impl<T: Real + Serialize> Serialize for Ddpg<T> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        LearnerState {
            cfg: self.cfg.clone(),
            actor: self.actor.params.clone(),
            actor_target: self.actor_target.clone(),
            actor_grads: self.actor_grads.clone(),
            actor_opt: self.actor_opt.clone(),
            q: self.q.clone(),
            twin: self.twin.as_ref().map(|t| t.q.clone()),
            critic_updates: self.critic_updates,
        }
        .serialize(serializer)
    }
}

impl<'de, T: Real + Deserialize<'de>> Deserialize<'de> for Ddpg<T> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let s = LearnerState::<T>::deserialize(deserializer)?;
        let net = actor_net(&s.cfg.actor_hidden);
        let critic = Critic::new(
            &s.cfg.critic_state_hidden,
            &s.cfg.critic_action_hidden,
            &s.cfg.critic_joint_hidden,
        );
        let (na, nq) = (net.num_params(), critic.num_params());
        let fits = |q: &CriticWeights<T>| {
            q.params.len() == nq && q.target.len() == nq && q.grads.len() == nq
        };
        if s.actor.len() != na
            || s.actor_target.len() != na
            || s.actor_grads.len() != na
            || !fits(&s.q)
            || !s.twin.as_ref().is_none_or(fits)
            || s.twin.is_some() != s.cfg.twin_critics
        {
            return Err(serde::de::Error::custom(
                "the stored learner does not fit its own configuration",
            ));
        }
        let b = s.cfg.batch_size;
        let mut agent = Self::from_params(s.cfg, net, s.actor, critic, s.q.params.clone());
        agent.actor_target = s.actor_target;
        agent.actor_grads = s.actor_grads;
        agent.actor_opt = s.actor_opt;
        agent.q = s.q;
        agent.critic_updates = s.critic_updates;
        agent.twin = s.twin.map(|q| TwinCritic {
            q,
            td: vec![T::zero(); b],
        });
        Ok(agent)
    }
}

impl<T: Real> Ddpg<T> {
    /// A learner initialised from `rng` (SPEC §2: PyTorch-style fan-in bounds, small output layers).
    pub fn new(cfg: AgentConfig, rng: &mut dyn Rng) -> Self {
        let net = actor_net(&cfg.actor_hidden);
        let critic = Critic::new(
            &cfg.critic_state_hidden,
            &cfg.critic_action_hidden,
            &cfg.critic_joint_hidden,
        );
        let init = |layers: Vec<&crate::nn::Dense>, n: usize, rng: &mut dyn Rng| {
            let mut p = vec![T::zero(); n];
            let last = layers.len() - 1;
            for (i, layer) in layers.into_iter().enumerate() {
                layer.init(&mut p, (i == last).then_some(cfg.output_init_limit), rng);
            }
            p
        };
        let actor_params = init(net.layers.iter().collect(), net.num_params(), rng);
        let critic_params = init(critic.layers().collect(), critic.num_params(), rng);
        // Drawn last, so that a learner without the twin draws exactly what it always drew.
        let twin = cfg.twin_critics.then(|| TwinCritic {
            q: CriticWeights::new(
                init(critic.layers().collect(), critic.num_params(), rng),
                cfg.critic_optimizer,
            ),
            td: vec![T::zero(); cfg.batch_size],
        });
        let mut agent = Self::from_params(cfg, net, actor_params, critic, critic_params);
        agent.twin = twin;
        agent
    }

    fn from_params(
        cfg: AgentConfig,
        net: Mlp,
        actor_params: Vec<T>,
        critic: Critic,
        critic_params: Vec<T>,
    ) -> Self {
        let b = cfg.batch_size;
        let na = actor_params.len();
        Self {
            actor_buf: net.buffers_at(b, cfg.precision),
            critic_buf: critic.buffers_at(b, cfg.precision),
            actor_target: actor_params.clone(),
            actor_grads: AlignedVec::zeros(na),
            actor_opt: Adam::new(cfg.actor_optimizer, na),
            actor_packs: None,
            actor: Actor::new(net, actor_params),
            q: CriticWeights::new(critic_params, cfg.critic_optimizer),
            critic,
            twin: None,
            td: vec![T::zero(); b],
            dq_da: AlignedVec::zeros(ACTION_DIM * b),
            next_actions: vec![T::zero(); ACTION_DIM * b],
            critic_updates: 0,
            cfg,
        }
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }

    /// The action for `state`: mu(s), plus N(0, exploration_std^2) noise and clipping if `explore`.
    pub fn act(&mut self, state: &State, explore: bool, rng: &mut dyn Rng) -> [f64; 2] {
        let mut a = self.actor.action(state);
        if explore {
            for ai in &mut a {
                let n: f64 = rng.sample(StandardNormal);
                *ai = (*ai + self.cfg.exploration_std * n).clamp(-1.0, 1.0);
            }
        }
        a
    }

    /// One update on `batch` (of `batch_size` samples), the paper's Algorithm 1 lines 12-15
    /// (with TD3's three changes where `agent` asks for them). `weights` scale each sample's
    /// loss (importance sampling; None: all ones), `loss` is the critic's (`agent.critic_loss`,
    /// resolved by `Config::critic_loss`), `rng` draws the target-action noise. The TD target always bootstraps:
    /// episodes end by a time limit, never in a terminal state.
    pub fn update(
        &mut self,
        batch: &Batch<T>,
        weights: Option<&[T]>,
        loss: CriticLoss,
        rng: &mut dyn Rng,
    ) -> UpdateOutcome<'_, T> {
        let n = self.cfg.batch_size;
        assert_eq!(batch.len(), n, "batch size differs from agent.batch_size");
        self.pack_weights();
        // 12: y_i = r_i + gamma Q'(s_{i+1}, mu'(s_{i+1}) [+ clipped noise]) [min over twins]
        self.td_target(batch, rng);
        // 13: update the critic(s) by minimising mean w_i loss(y_i - Q(s_i, a_i))
        let critic_loss = self.critic_step(batch, weights, loss);
        self.critic_updates += 1;
        // 14-15 on every policy_delay-th critic update only (1 for DDPG, 2 for TD3)
        let (mut actor_q, delay) = (None, self.cfg.policy_delay as u64);
        if self.critic_updates.is_multiple_of(delay) {
            // 14: update the actor by the sampled policy gradient
            actor_q = Some(self.actor_step(batch));
            // 15: soft-update the target networks
            self.soft_update_targets();
        }
        UpdateOutcome {
            td_errors: &self.td,
            critic_loss: critic_loss / n as f64,
            actor_q,
        }
    }

    /// y = r + gamma Q'(s', a') into the TD buffer, a' = mu'(s') smoothed by
    /// [`Self::smooth_target_actions`] (with twin critics the smaller of the two target
    /// critics' values, see [`Self::clip_by_twin`]).
    fn td_target(&mut self, batch: &Batch<T>, rng: &mut dyn Rng) {
        let gamma = T::of_f64(self.cfg.gamma);
        let actor_target = weights(&self.actor_target, &self.actor_packs, Which::Target);
        let next_states = [&batch.next_states[..]];
        (self.actor.net).forward(actor_target, &next_states, &mut self.actor_buf);
        self.next_actions.copy_from_slice(self.actor_buf.output());
        self.smooth_target_actions(rng);
        self.critic.forward(
            weights(&self.q.target, &self.q.packs, Which::Target),
            &batch.next_states,
            &self.next_actions,
            &mut self.critic_buf,
        );
        for (td, (&r, &q_next)) in self
            .td
            .iter_mut()
            .zip(batch.rewards.iter().zip(self.critic_buf.q()))
        {
            *td = r + gamma * q_next;
        }
        self.clip_by_twin(batch);
    }

    /// TD3's target policy smoothing: a' <- clip(a' + clip(eps, -c, c), -1, 1) with eps ~
    /// N(0, target_noise^2) per action component. Draws nothing when target_noise is 0.
    fn smooth_target_actions(&mut self, rng: &mut dyn Rng) {
        let (std, clip) = (self.cfg.target_noise, self.cfg.target_noise_clip);
        if std == 0.0 {
            return;
        }
        for a in &mut self.next_actions {
            let eps: f64 = rng.sample(StandardNormal);
            let noise = (std * eps).clamp(-clip, clip);
            *a = T::of_f64((a.as_f64() + noise).clamp(-1.0, 1.0));
        }
    }

    /// Clipped double Q-learning (Fujimoto et al. 2018): y = r + gamma min(Q'_1, Q'_2)(s',
    /// mu'(s')), the twin keeping its copy of y for its own step. Nothing without a twin.
    fn clip_by_twin(&mut self, batch: &Batch<T>) {
        let Some(twin) = &mut self.twin else {
            return;
        };
        let gamma = T::of_f64(self.cfg.gamma);
        self.critic.forward(
            weights(&twin.q.target, &twin.q.packs, Which::Target),
            &batch.next_states,
            &self.next_actions,
            &mut self.critic_buf,
        );
        for ((y, y_twin), (&r, &q_next)) in self
            .td
            .iter_mut()
            .zip(twin.td.iter_mut())
            .zip(batch.rewards.iter().zip(self.critic_buf.q()))
        {
            let candidate = r + gamma * q_next;
            if candidate < *y {
                *y = candidate;
            }
            *y_twin = *y;
        }
    }

    /// One descent step of every critic towards y; returns the first critic's sum w loss
    /// and leaves in the TD buffer the TD errors `agent.twin_td_error` names.
    fn critic_step(&mut self, batch: &Batch<T>, weights: Option<&[T]>, loss: CriticLoss) -> f64 {
        let (critic, buf, n) = (&self.critic, &mut self.critic_buf, self.td.len());
        // PAL's lambda reads both critics' TD errors before either descends, so the twin's
        // forward pass comes first, and again before its own step (the two share `buf`).
        let twin_first = loss.needs_td_errors() && self.twin.is_some();
        if let Some(twin) = self.twin.as_mut().filter(|_| twin_first) {
            twin.q.td_errors(critic, buf, batch, &mut twin.td);
        }
        self.q.td_errors(critic, buf, batch, &mut self.td);
        let twin_td: &[T] = match &self.twin {
            Some(twin) if twin_first => &twin.td,
            _ => &[],
        };
        let batch_loss = loss.for_batch(n, &[&self.td, twin_td]);
        let first = (self.q).descend(critic, buf, batch, weights, &batch_loss, &self.td);
        if let Some(twin) = &mut self.twin {
            if twin_first {
                twin.q.forward(critic, buf, batch);
            } else {
                twin.q.td_errors(critic, buf, batch, &mut twin.td);
            }
            (twin.q).descend(critic, buf, batch, weights, &batch_loss, &twin.td);
            if self.cfg.twin_td_error == TwinTdError::Larger {
                for (d, &d_twin) in self.td.iter_mut().zip(&twin.td) {
                    if d_twin.abs() > d.abs() {
                        *d = d_twin;
                    }
                }
            }
        }
        first
    }

    /// One ascent step of the actor on mean Q(s, mu(s)) through dQ/da (the first critic);
    /// returns that mean.
    fn actor_step(&mut self, batch: &Batch<T>) -> f64 {
        let n = self.cfg.batch_size;
        let inv_n = T::of_f64(1.0 / n as f64);
        let net = &self.actor.net;
        let actor = weights(&self.actor.params, &self.actor_packs, Which::Online);
        let q = weights(&self.q.params, &self.q.packs, Which::Online);
        let states = [&batch.states[..]];
        net.forward(actor, &states, &mut self.actor_buf);
        let pi = self.actor_buf.output();
        self.critic
            .forward(q, &batch.states, pi, &mut self.critic_buf);
        let actor_q = self.critic_buf.q().iter().map(|q| q.as_f64()).sum::<f64>() / n as f64;
        self.critic_buf
            .q_grad_mut()
            .iter_mut()
            .for_each(|g| *g = -inv_n);
        let critic_buf = &mut self.critic_buf;
        (self.critic).backward_action(q, &batch.states, pi, critic_buf, &mut self.dq_da);
        self.actor_buf
            .output_grad_mut()
            .copy_from_slice(&self.dq_da);
        let grads = Some(&mut self.actor_grads[..]);
        net.backward(actor, &states, &mut self.actor_buf, grads, &mut [None]);
        adam_step(
            &mut self.actor_opt,
            &mut self.actor.params,
            &self.actor_grads,
            self.actor_packs.as_mut(),
        );
        actor_q
    }

    /// theta' <- theta' + tau (theta - theta') for the actor and every critic.
    fn soft_update_targets(&mut self) {
        let tau = self.cfg.tau;
        self.q.soft_update(tau);
        if let Some(twin) = &mut self.twin {
            twin.q.soft_update(tau);
        }
        soft_update(
            &mut self.actor_target,
            &self.actor.params,
            tau,
            self.actor_packs.as_mut(),
        );
    }

    /// Packs the large weights for the products that read packs (bf16, or f32 on
    /// [`crate::nn::f32gemm`]) if they are not packed yet (the first update, or after
    /// [`params_mut`](Self::params_mut)).
    fn pack_weights(&mut self) {
        let precision = self.cfg.precision;
        if self.actor_packs.is_none() {
            let (layers, params) = (&self.actor.net.layers, &self.actor.params);
            self.actor_packs = NetPacks::new(precision, layers, params, &self.actor_target);
        }
        let layers = self.critic.layers().collect::<Vec<_>>();
        for q in std::iter::once(&mut self.q).chain(self.twin.iter_mut().map(|t| &mut t.q)) {
            if q.packs.is_none() {
                q.packs = NetPacks::new(precision, layers.clone(), &q.params, &q.target);
            }
        }
    }

    /// How many bf16 products of this learner's passes used its packed weights instead of
    /// packing them (0 in f32).
    pub fn packs_used(&self) -> u64 {
        self.actor_buf.products().packs_used() + self.critic_buf.packs_used()
    }

    /// Floating-point operations of one [`update`](Self::update): see [`update_flops`].
    pub fn update_flops(&self) -> f64 {
        update_flops(&self.cfg)
    }

    /// The actor (for evaluation and saving).
    pub fn actor(&self) -> &Actor<T> {
        &self.actor
    }

    /// The critic's layers and parameters.
    pub fn critic(&self) -> (&Critic, &[T]) {
        (&self.critic, &self.q.params)
    }

    /// The target networks' parameters: (actor, critic).
    pub fn targets(&self) -> (&[T], &[T]) {
        (&self.actor_target, &self.q.target)
    }

    /// The second critic's parameters and target, with `agent.twin_critics`.
    pub fn twin_critic(&self) -> Option<(&[T], &[T])> {
        self.twin
            .as_ref()
            .map(|t| (&t.q.params[..], &t.q.target[..]))
    }

    /// The second critic's gradients of the last update, with `agent.twin_critics`.
    pub fn twin_gradients(&self) -> Option<&[T]> {
        self.twin.as_ref().map(|t| &t.q.grads[..])
    }

    /// The gradients of the last update: (actor, critic).
    pub fn gradients(&self) -> (&[T], &[T]) {
        (&self.actor_grads, &self.q.grads)
    }

    /// Mutable access to both parameter vectors, for gradient checks: (actor, critic).
    pub fn params_mut(&mut self) -> (&mut [T], &mut [T]) {
        // The packed copies would no longer match.
        self.actor_packs = None;
        self.q.packs = None;
        if let Some(twin) = &mut self.twin {
            twin.q.packs = None;
        }
        (&mut self.actor.params, &mut self.q.params)
    }

    /// True if every parameter of both networks is finite.
    pub fn is_finite(&self) -> bool {
        self.actor
            .params
            .iter()
            .chain(&self.q.params)
            .chain(self.twin.iter().flat_map(|t| &t.q.params))
            .all(|v| v.is_finite())
    }
}

/// Floating-point operations of one learner update at `cfg`'s sizes, on average over the
/// policy delay, counted from the layer shapes (2 per multiply-accumulate of the matrix
/// products; element-wise work excluded).
pub fn update_flops(cfg: &AgentConfig) -> f64 {
    let net = actor_net(&cfg.actor_hidden);
    let critic = Critic::new(
        &cfg.critic_state_hidden,
        &cfg.critic_action_hidden,
        &cfg.critic_joint_hidden,
    );
    let actor = net.macs();
    let actor_inner = actor - net.layers[0].macs();
    let (critic_fwd, critic_params_bwd, critic_action_bwd) = critic.macs_per_sample();
    // Critic step: target actor and critic forward, critic forward, backward to every parameter.
    let critics = 1 + usize::from(cfg.twin_critics);
    let critic_step = actor + critics * (2 * critic_fwd + critic_params_bwd);
    // Actor step: actor forward, critic forward, backward to the action, actor backward.
    let actor_step = actor + critic_fwd + critic_action_bwd + actor + actor_inner;
    // The actor learns on every policy_delay-th update only.
    let per_update = critic_step as f64 + actor_step as f64 / cfg.policy_delay as f64;
    2.0 * per_update * cfg.batch_size as f64
}
