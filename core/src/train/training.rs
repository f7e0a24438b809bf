//! The training loop, written to be read beside the paper's Algorithm 1.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use super::record::{EpisodeRecord, Level, Recorder, StepRecord, TrajectorySource};
use crate::agent::{Batch, Ddpg};
use crate::config::Config;
use crate::env::{EpisodeSums, Policy, RandomPolicy, Start, TrackingEnv};
use crate::fpmode::FlushDenormals;
use crate::replay::ReplayBuffer;
use crate::rng::{stream, RunRng, Stream};

/// Why training stopped early.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A loss or a weight became NaN or infinite.
    #[error("diverged in episode {episode}: {what}")]
    Diverged {
        /// 0-based episode.
        episode: usize,
        /// What went non-finite.
        what: String,
    },
    /// The stop flag was raised (Ctrl-C).
    #[error("interrupted in episode {episode}")]
    Interrupted {
        /// 0-based episode.
        episode: usize,
    },
    /// The recorder failed.
    #[error(transparent)]
    Record(#[from] anyhow::Error),
}

/// The result of a finished training run.
pub struct Trained {
    /// The learner after the last episode.
    pub agent: Ddpg<f32>,
    /// Total gradient updates.
    pub updates: usize,
}

/// Sums of one episode's updates.
#[derive(Default)]
struct UpdateStats {
    critic_loss: f64,
    actor_q: f64,
    count: usize,
    actor_count: usize,
}

impl UpdateStats {
    fn mean(sum: f64, n: usize) -> f64 {
        if n == 0 {
            f64::NAN
        } else {
            sum / n as f64
        }
    }
}

/// Everything a run carries from one episode to the next, between episodes: the learner,
/// the replay storage and its sampler, every random stream and the counters. A checkpoint
/// is this value; training resumed from it continues exactly as if it had never stopped.
#[derive(Serialize, Deserialize)]
pub struct TrainingState {
    /// The next episode to train (0-based).
    pub next_episode: usize,
    /// Environment steps taken.
    pub env_steps: usize,
    /// Gradient updates made.
    pub updates: usize,
    agent: Ddpg<f32>,
    replay: ReplayBuffer,
    explore_rng: RunRng,
    replay_rng: RunRng,
    env_rng: RunRng,
    target_noise_rng: RunRng,
    /// The reward terms of every buffer slot, for `train.relabel_kappa`.
    slot_terms: Vec<EpisodeSums>,
}

impl TrainingState {
    /// The state before episode 0 (Algorithm 1, line 1: initialise Q, mu, their targets and
    /// the replay buffer).
    pub fn new(cfg: &Config) -> Self {
        let relabel = if cfg.train.relabel_kappa {
            cfg.replay.capacity
        } else {
            0
        };
        Self {
            next_episode: 0,
            env_steps: 0,
            updates: 0,
            agent: Ddpg::new(cfg.agent.clone(), &mut stream(cfg.seed, Stream::Init)),
            replay: ReplayBuffer::new(
                cfg.replay.capacity,
                cfg.agent.batch_size,
                cfg.algorithm.sampler(&cfg.replay, cfg.train.episodes),
            ),
            explore_rng: stream(cfg.seed, Stream::Exploration),
            replay_rng: stream(cfg.seed, Stream::Replay),
            env_rng: stream(cfg.seed, Stream::Environment),
            target_noise_rng: stream(cfg.seed, Stream::TargetNoise),
            slot_terms: vec![EpisodeSums::default(); relabel],
        }
    }
}

/// Trains one run of `cfg` (sampler by `cfg.algorithm`, learner by `cfg.agent`) from `state` (a
/// fresh [`TrainingState::new`] or a checkpoint), sending every episode to `recorder` and a
/// checkpoint every `train.checkpoint_every` episodes and when stopped. Returns early with an
/// error if `stop` is raised or the learner diverges. The same config gives bit-identical
/// results on any thread, resumed or not.
pub fn train(
    cfg: &Config,
    mut state: TrainingState,
    recorder: &mut dyn Recorder,
    stop: &AtomicBool,
) -> Result<Trained, TrainError> {
    let _fp = FlushDenormals::enable();
    let (a, t) = (&cfg.agent, &cfg.train);
    let learning_starts = cfg.learning_starts();
    let s = &mut state;
    let mut env = TrackingEnv::new(cfg.env.clone());
    let mut batch = Batch::zeros(a.batch_size);
    let mut trajectory = Vec::new();
    let loss = cfg.critic_loss();

    // 2: for each episode
    for episode in s.next_episode..t.episodes {
        if stop.load(Ordering::Relaxed) {
            recorder.checkpoint(s)?;
            return Err(TrainError::Interrupted { episode });
        }
        let kappa = cfg.env.kappa(episode);
        s.replay.begin_episode(episode);
        let record_steps = records_trajectory(episode, t.episodes, t.trajectory_every);
        trajectory.clear();
        let mut stats = UpdateStats::default();

        // 3: reset the initial state s_0 (and key the water's Gauss-Markov part, if any)
        env.key_current(cfg.seed, episode as u64);
        let mut obs = env.reset(Start::Train, kappa, &mut s.env_rng);
        // 4: for each step
        while env.steps() < cfg.env.steps_per_episode {
            // 6: a_t = mu(s_t) + exploration noise (uniform random before learning starts)
            let learning = s.env_steps >= learning_starts;
            let action = if learning {
                s.agent.act(&obs, true, &mut s.explore_rng)
            } else {
                RandomPolicy.act(&obs, &mut s.explore_rng)
            };
            // 7: observe r_t and s_{t+1}
            let step = env.step(action, &mut s.env_rng);
            // 8: store (s_t, a_t, r_t, s_{t+1}); the learner sees the scaled reward
            let slot = s
                .replay
                .push(&obs, action, a.reward_scale * step.reward, &step.state);
            if t.relabel_kappa {
                s.slot_terms[slot] = step.terms;
            }
            // 11-15: sample by P(j), update the critic, then (every policy_delay-th update)
            // the actor and the soft targets
            if learning {
                for _ in 0..t.updates_per_step {
                    let sample = s.replay.sample(&mut s.replay_rng, &mut batch);
                    if t.relabel_kappa {
                        // r_j priced at this episode's kappa, as if collected now.
                        for (r, &j) in batch.rewards.iter_mut().zip(sample.indices) {
                            let reward = cfg.env.episode_return(&s.slot_terms[j], kappa);
                            *r = (a.reward_scale * reward) as f32;
                        }
                    }
                    let out = s
                        .agent
                        .update(&batch, sample.weights, loss, &mut s.target_noise_rng);
                    if !out.critic_loss.is_finite() {
                        let what =
                            format!("critic loss {} at update {}", out.critic_loss, s.updates);
                        return Err(TrainError::Diverged { episode, what });
                    }
                    stats.critic_loss += out.critic_loss;
                    stats.count += 1;
                    if let Some(q) = out.actor_q {
                        stats.actor_q += q;
                        stats.actor_count += 1;
                    }
                    s.replay.update_priorities(out.td_errors);
                    s.updates += 1;
                }
            }
            if record_steps {
                trajectory.push(step_record(&env, action, step.reward));
            }
            obs = step.state;
            s.env_steps += 1;
        }

        if !s.agent.is_finite() {
            return Err(TrainError::Diverged {
                episode,
                what: "a network weight is not finite".into(),
            });
        }
        let sums = env.sums();
        let spec = t.spec_return.then(|| env.spec_sums());
        let record = EpisodeRecord {
            episode,
            return_: cfg.env.episode_return(&sums, kappa),
            return_final: cfg.env.episode_return(&sums, cfg.env.kappa_final),
            return_spec: spec.map(|s| cfg.env.episode_return(&s, kappa)),
            return_spec_final: spec.map(|s| cfg.env.episode_return(&s, cfg.env.kappa_final)),
            s_pos: sums.position,
            s_v: sums.speed,
            s_a: sums.action,
            kappa,
            final_distance: env.eta().norm(),
            critic_loss: UpdateStats::mean(stats.critic_loss, stats.count),
            actor_q: UpdateStats::mean(stats.actor_q, stats.actor_count),
            updates: stats.count,
            env_steps: s.env_steps,
            sampler: s.replay.state(),
        };
        recorder.episode(&record)?;
        if record_steps {
            recorder.trajectory(TrajectorySource::Training { episode }, &trajectory)?;
        }
        s.next_episode = episode + 1;
        if checkpoint_due(s.next_episode, t.episodes, t.checkpoint_every) {
            recorder.checkpoint(s)?;
        }
    }
    recorder.log(
        Level::Info,
        &format!(
            "training finished: {} episodes, {} updates",
            t.episodes, s.updates
        ),
    )?;
    Ok(Trained {
        updates: state.updates,
        agent: state.agent,
    })
}

/// A checkpoint after every `every`-th episode and after the last (so that a run killed
/// while it evaluates or seals redoes only that); 0: only after the last.
fn checkpoint_due(episodes_done: usize, episodes: usize, every: usize) -> bool {
    episodes_done == episodes || (every > 0 && episodes_done.is_multiple_of(every))
}

/// Every `every`-th episode and the last one carry a step trajectory.
fn records_trajectory(episode: usize, episodes: usize, every: usize) -> bool {
    every > 0 && (episode.is_multiple_of(every) || episode + 1 == episodes)
}

/// The step just taken, as recorded in a trajectory.
pub(crate) fn step_record(env: &TrackingEnv, action: [f64; 2], reward: f64) -> StepRecord {
    let t = env.steps() - 1;
    StepRecord {
        t,
        time: env.steps() as f64 * env.config().dt,
        eta: env.eta().into(),
        auv_position: env.auv_position().into(),
        auv_velocity: env.auv_velocity().into(),
        target_position: env.target_position().into(),
        target_velocity: env.target_velocity().into(),
        action: [action[0].clamp(-1.0, 1.0), action[1].clamp(-1.0, 1.0)],
        reward,
    }
}
