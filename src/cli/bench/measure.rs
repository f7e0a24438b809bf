//! The measurements of `auvtrack bench` that run the harness's own code: environment
//! steps, learner updates, replay sampling, recording and checkpointing.

use crate::experiment::run_dir as run_file;
use std::hint::black_box;
use std::time::Instant;

use rand::RngExt;

use crate::agent::{Batch, Ddpg};
use crate::config::Config;
use crate::env::{Policy, Start, TrackingEnv};
use crate::fpmode::FlushDenormals;
use crate::replay::{Adaptive, Algorithm, Sampler};
use crate::rng::{stream, Stream};

/// Median of `reps` timings of `f`, in seconds.
pub(super) fn median_secs(reps: usize, mut f: impl FnMut()) -> (f64, Vec<f64>) {
    let mut times: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    let all = times.clone();
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], all)
}

/// Environment steps per second (PD controller, one thread).
pub fn env_steps_per_sec(cfg: &Config, reps: usize) -> (f64, Vec<f64>) {
    const STEPS: usize = 2_000_000;
    let mut env = TrackingEnv::new(cfg.env.clone());
    let mut rng = stream(0, Stream::Environment);
    let mut pd = cfg.pd();
    let (secs, all) = median_secs(reps, || {
        let mut s = env.reset(Start::Train, 0.5, &mut rng);
        let mut acc = 0.0;
        for _ in 0..STEPS {
            if env.steps() == cfg.env.steps_per_episode {
                s = env.reset(Start::Train, 0.5, &mut rng);
            }
            let step = env.step(pd.act(&s, &mut rng), &mut rng);
            acc += step.reward;
            s = step.state;
        }
        black_box(acc);
    });
    (
        STEPS as f64 / secs,
        all.iter().map(|t| STEPS as f64 / t).collect(),
    )
}

/// A learner and a random batch at `cfg`'s sizes.
fn learner(cfg: &Config) -> (Ddpg<f32>, Batch<f32>) {
    let mut rng = stream(0, Stream::Init);
    let agent = Ddpg::<f32>::new(cfg.agent.clone(), &mut rng);
    let mut batch = Batch::zeros(cfg.agent.batch_size);
    for v in batch.states.iter_mut().chain(batch.next_states.iter_mut()) {
        *v = rng.random_range(-1.0..1.0);
    }
    for v in batch.actions.iter_mut() {
        *v = rng.random_range(-1.0..1.0);
    }
    for v in batch.rewards.iter_mut() {
        *v = rng.random_range(-0.05..0.0);
    }
    (agent, batch)
}

/// Updates per second (median of `reps` blocks of `updates`) and FLOPs per update.
pub fn updates_per_sec(cfg: &Config, reps: usize, updates: usize) -> (f64, f64, Vec<f64>) {
    let r = update_rates(cfg, reps, updates);
    (r.median, r.flops, r.reps)
}

/// What `bench update` measures.
#[derive(Debug, Clone)]
pub struct UpdateRates {
    /// Updates per second, the median of the blocks.
    pub median: f64,
    /// Floating-point operations per update.
    pub flops: f64,
    /// Updates per second of each block.
    pub reps: Vec<f64>,
    /// The share of the timed blocks spent laying out operands for the products (packing, and
    /// refreshing packed weights); None where matrixmultiply does it inside its sgemm.
    pub layout_share: Option<f64>,
    /// Products per update that read a packed weight instead of laying it out.
    pub prepacked_per_update: f64,
}

/// [`updates_per_sec`] with the share of the time spent laying out operands.
pub fn update_rates(cfg: &Config, reps: usize, updates: usize) -> UpdateRates {
    use crate::nn::{f32gemm, layout_clock, Precision};
    let _fp = FlushDenormals::enable();
    let (mut agent, batch) = learner(cfg);
    let loss = cfg.critic_loss();
    let mut noise = stream(cfg.seed, Stream::TargetNoise);
    for _ in 0..500 {
        black_box(agent.update(&batch, None, loss, &mut noise).critic_loss);
    }
    layout_clock::start();
    let (secs, all) = median_secs(reps, || {
        for _ in 0..updates {
            black_box(agent.update(&batch, None, loss, &mut noise).critic_loss);
        }
    });
    let (layout, prepacked) = layout_clock::stop();
    let timed: f64 = all.iter().sum();
    let measured = cfg.agent.precision == Precision::Bf16 || f32gemm::available();
    UpdateRates {
        median: updates as f64 / secs,
        flops: agent.update_flops(),
        reps: all.iter().map(|t| updates as f64 / t).collect(),
        layout_share: measured.then(|| layout.as_secs_f64() / timed),
        prepacked_per_update: prepacked as f64 / (all.len() * updates) as f64,
    }
}

/// Microseconds per sample-and-update of one batch from a full buffer, per sampler, and of one
/// alpha re-derivation.
pub fn replay_costs(cfg: &Config, reps: usize) -> (Vec<(Algorithm, f64)>, f64) {
    const CALLS: usize = 20_000;
    let cap = cfg.replay.capacity;
    let b = cfg.agent.batch_size;
    let mut rng = stream(0, Stream::Replay);
    let mut out = Vec::new();
    let fill = |sampler: &mut dyn Sampler, rng: &mut crate::rng::RunRng| {
        let mut idx = vec![0; b];
        let mut td = vec![0f32; b];
        for slot in 0..cap {
            sampler.on_insert(slot, slot + 1);
        }
        for start in (0..cap).step_by(b) {
            for (k, i) in idx.iter_mut().enumerate() {
                *i = (start + k) % cap;
            }
            td.iter_mut().for_each(|d| *d = rng.random_range(0.0..2.0));
            sampler.update_priorities(&idx, &td);
        }
    };
    let mut replay = cfg.replay.clone();
    replay.alpha.begin_episode = 0;
    for algo in Algorithm::ALL {
        let mut sampler = algo.sampler(&replay, cfg.train.episodes);
        sampler.begin_episode(500);
        fill(&mut sampler, &mut rng);
        let mut idx = vec![0; b];
        let mut w = vec![1f32; b];
        let td: Vec<f32> = (0..b).map(|_| rng.random_range(0.0..2.0)).collect();
        let (secs, _) = median_secs(reps, || {
            for _ in 0..CALLS {
                sampler.sample(cap, &mut rng, &mut idx);
                if sampler.weighted() {
                    sampler.importance_weights(cap, &idx, &mut w);
                }
                sampler.update_priorities(&idx, &td);
            }
        });
        out.push((algo, secs / CALLS as f64 * 1e6));
    }
    let mut adaptive = Adaptive::new(&replay, cfg.train.episodes);
    fill(&mut adaptive, &mut rng);
    let mut alpha = 0.5;
    let (secs, _) = median_secs(reps, || {
        alpha = if alpha == 0.5 { 0.501 } else { 0.5 };
        adaptive.set_alpha(alpha);
    });
    (out, secs * 1e6)
}

/// `bench update` over the in-run speed: environment steps, acting, replay, recording and
/// evaluation add about 30 % to the learner updates (measured: a paper-scale run trains at
/// ~570 updates/s where `bench update` gives ~730), and two workers share the caches and the
/// memory bus.
pub const IN_RUN_OVERHEAD: f64 = 1.3;

/// One PD-controlled training episode's trajectory.
fn pd_trajectory(cfg: &Config) -> Vec<crate::train::StepRecord> {
    let mut env = TrackingEnv::new(cfg.env.clone());
    let mut rng = stream(0, Stream::Environment);
    let mut pd = cfg.pd();
    let mut s = env.reset(Start::Train, 0.5, &mut rng);
    let mut steps = Vec::new();
    while env.steps() < cfg.env.steps_per_episode {
        let a = pd.act(&s, &mut rng);
        let step = env.step(a, &mut rng);
        steps.push(crate::train::StepRecord {
            t: env.steps() - 1,
            time: env.steps() as f64 * cfg.env.dt,
            eta: env.eta().into(),
            auv_position: env.auv_position().into(),
            auv_velocity: env.auv_velocity().into(),
            target_position: env.target_position().into(),
            target_velocity: env.target_velocity().into(),
            action: a,
            reward: step.reward,
        });
        s = step.state;
    }
    steps
}

/// Sends a whole training run's messages to `rec` (one real trajectory, recorded once,
/// replayed for every recorded episode); returns the message count.
fn feed_training(cfg: &Config, rec: &mut crate::record::McapRecorder) -> anyhow::Result<usize> {
    use crate::train::{EpisodeRecord, Recorder, TrajectorySource};
    let steps = pd_trajectory(cfg);
    let (episodes, every) = (cfg.train.episodes, cfg.train.trajectory_every);
    let mut messages = 0;
    for e in 0..episodes {
        let r = EpisodeRecord {
            episode: e,
            return_: -30.0,
            return_final: -30.0,
            kappa: 0.5,
            ..Default::default()
        };
        rec.episode(&r)?;
        messages += 1;
        if every > 0 && (e % every == 0 || e + 1 == episodes) {
            rec.trajectory(TrajectorySource::Training { episode: e }, &steps)?;
            messages += 3 * steps.len();
        }
    }
    Ok(messages)
}

/// Writes a paper-scale run's MCAP file (trajectories at `cfg`'s cadence, every evaluation
/// episode); returns (seconds, bytes, messages).
pub fn record_cost(cfg: &Config) -> anyhow::Result<(f64, u64, usize)> {
    use crate::record::McapRecorder;
    use crate::train::{Recorder, TrajectorySource};
    let dir = std::env::temp_dir().join(format!("auvtrack-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(run_file::MCAP);
    let steps = pd_trajectory(cfg);
    let t = Instant::now();
    let mut rec = McapRecorder::create(&path, cfg)?;
    let mut messages = feed_training(cfg, &mut rec)?;
    for &p in &cfg.eval.p {
        for e in 0..cfg.eval.episodes {
            rec.trajectory(TrajectorySource::Evaluation { p, episode: e }, &steps)?;
            messages += 3 * steps.len();
        }
    }
    rec.finish()?;
    let secs = t.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&path)?.len();
    std::fs::remove_dir_all(&dir)?;
    Ok((secs, bytes, messages))
}

/// Writes the largest checkpoint of a run of `cfg` (after its last episode: full-size
/// learner, replay storage and sampler, every episode record, the whole training MCAP
/// stream) `reps` times; returns the seconds of each write and the file's bytes.
pub fn checkpoint_cost(cfg: &Config, reps: usize) -> anyhow::Result<(Vec<f64>, u64)> {
    use crate::experiment::checkpoint::{write, CheckpointRef};
    use crate::record::McapRecorder;
    use crate::train::{EpisodeRecord, TrainingState};
    let mut state = TrainingState::new(cfg);
    state.next_episode = cfg.train.episodes;
    let mut rec = McapRecorder::new(cfg);
    feed_training(cfg, &mut rec)?;
    let mcap = rec.position().expect("still in memory");
    let episodes = vec![EpisodeRecord::default(); cfg.train.episodes];
    let path =
        std::env::temp_dir().join(format!("auvtrack-bench-{}.checkpoint", std::process::id()));
    let maker = crate::experiment::runner::checkpoint_maker();
    let c = CheckpointRef {
        run_id: "bench",
        maker: &maker,
        training: &state,
        episodes: &episodes,
        mcap: &mcap,
    };
    let secs = (0..reps)
        .map(|_| {
            let t = Instant::now();
            write(&path, &c)?;
            Ok(t.elapsed().as_secs_f64())
        })
        .collect::<anyhow::Result<Vec<f64>>>()?;
    let bytes = std::fs::metadata(&path)?.len();
    std::fs::remove_file(&path)?;
    Ok((secs, bytes))
}
