//! The training loop, written to be read beside the paper's Algorithm 1.

use std::sync::atomic::{AtomicBool, Ordering};

use super::record::{EpisodeRecord, Level, Recorder, StepRecord, TrajectorySource};
use crate::agent::{Batch, Ddpg};
use crate::config::Config;
use crate::env::{EpisodeSums, Policy, RandomPolicy, Start, TrackingEnv};
use crate::fpmode::FlushDenormals;
use crate::replay::ReplayBuffer;
use crate::rng::{stream, Stream};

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

/// Trains one run of `cfg` (AERDPG, PER-DDPG or DDPG by `cfg.algorithm`), sending every
/// episode to `recorder`. Returns early with an error if `stop` is raised or the learner
/// diverges. The same config gives bit-identical results on any thread.
pub fn train(
    cfg: &Config,
    recorder: &mut dyn Recorder,
    stop: &AtomicBool,
) -> Result<Trained, TrainError> {
    let _fp = FlushDenormals::enable();
    let (a, t) = (&cfg.agent, &cfg.train);
    let mut explore_rng = stream(cfg.seed, Stream::Exploration);
    let mut replay_rng = stream(cfg.seed, Stream::Replay);
    let mut env_rng = stream(cfg.seed, Stream::Environment);

    // 1: initialise the critic Q and the actor mu (and their targets), and the replay buffer.
    let mut agent = Ddpg::<f32>::new(a.clone(), &mut stream(cfg.seed, Stream::Init));
    let mut buffer = ReplayBuffer::new(cfg.replay.capacity);
    let mut sampler = cfg.algorithm.sampler(&cfg.replay, t.episodes);
    let mut env = TrackingEnv::new(cfg.env.clone());
    let mut batch = Batch::zeros(a.batch_size);
    let mut indices = vec![0usize; a.batch_size];
    let mut weights = vec![1.0f32; a.batch_size];
    let mut env_steps = 0usize;
    let mut updates = 0usize;
    let mut trajectory = Vec::new();
    // The reward terms of every buffer slot, for `train.relabel_kappa`.
    let mut slot_terms = vec![
        EpisodeSums::default();
        if t.relabel_kappa {
            cfg.replay.capacity
        } else {
            0
        }
    ];

    // 2: for each episode
    for episode in 0..t.episodes {
        if stop.load(Ordering::Relaxed) {
            return Err(TrainError::Interrupted { episode });
        }
        let kappa = cfg.env.kappa(episode);
        sampler.begin_episode(episode);
        let record_steps = records_trajectory(episode, t.episodes, t.trajectory_every);
        trajectory.clear();
        let mut stats = UpdateStats::default();

        // 3: reset the initial state s_0
        let mut state = env.reset(Start::Train, kappa, &mut env_rng);
        let start = env.eta().into();
        // 4: for each step
        while env.steps() < cfg.env.steps_per_episode {
            // 6: a_t = mu(s_t) + exploration noise (uniform random before learning starts)
            let learning = env_steps >= t.learning_starts;
            let action = if learning {
                agent.act(&state, true, &mut explore_rng)
            } else {
                RandomPolicy.act(&state, &mut explore_rng)
            };
            // 7: observe r_t and s_{t+1}
            let step = env.step(action, &mut env_rng);
            // 8: store (s_t, a_t, r_t, s_{t+1}); the learner sees the scaled reward
            let slot = buffer.push(&state, action, a.reward_scale * step.reward, &step.state);
            if t.relabel_kappa {
                slot_terms[slot] = step.terms;
            }
            sampler.on_insert(slot, buffer.len());
            // 11-15: sample by P(j), update critic and actor, soft-update both targets
            if learning {
                for _ in 0..t.updates_per_step {
                    let weighted =
                        sampler.sample(buffer.len(), &mut replay_rng, &mut indices, &mut weights);
                    buffer.gather(&indices, &mut batch);
                    if t.relabel_kappa {
                        // r_j priced at this episode's kappa, as if collected now.
                        for (r, &j) in batch.rewards.iter_mut().zip(&indices) {
                            let reward = cfg.env.episode_return(&slot_terms[j], kappa);
                            *r = (a.reward_scale * reward) as f32;
                        }
                    }
                    let out = agent.update(&batch, weighted.then_some(&weights[..]));
                    if !out.critic_loss.is_finite() {
                        let what = format!("critic loss {} at update {updates}", out.critic_loss);
                        return Err(TrainError::Diverged { episode, what });
                    }
                    stats.critic_loss += out.critic_loss;
                    stats.actor_q += out.actor_q;
                    stats.count += 1;
                    sampler.update(&indices, out.td_errors);
                    updates += 1;
                }
            }
            if record_steps {
                trajectory.push(step_record(&env, action, step.reward));
            }
            state = step.state;
            env_steps += 1;
        }

        if !agent.is_finite() {
            return Err(TrainError::Diverged {
                episode,
                what: "a network weight is not finite".into(),
            });
        }
        let sums = env.sums();
        let record = EpisodeRecord {
            episode,
            return_: cfg.env.episode_return(&sums, kappa),
            return_final: cfg.env.episode_return(&sums, cfg.env.kappa_final),
            s_pos: sums.position,
            s_v: sums.speed,
            s_a: sums.action,
            kappa,
            final_distance: env.eta().norm(),
            critic_loss: UpdateStats::mean(stats.critic_loss, stats.count),
            actor_q: UpdateStats::mean(stats.actor_q, stats.count),
            updates: stats.count,
            env_steps,
            sampler: sampler.state(buffer.len()),
        };
        recorder.episode(&record)?;
        if record_steps {
            recorder.trajectory(TrajectorySource::Training { episode }, start, &trajectory)?;
        }
    }
    recorder.log(
        Level::Info,
        &format!(
            "training finished: {} episodes, {updates} updates",
            t.episodes
        ),
    )?;
    Ok(Trained { agent, updates })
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
