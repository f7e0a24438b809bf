//! `auvtrack bench`: environment steps/s, learner updates/s and GFLOP/s, replay costs.

use crate::experiment::run_dir as run_file;
use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, ValueEnum};
use rand::RngExt;

use super::config_with;
use crate::agent::{Batch, Ddpg};
use crate::config::Config;
use crate::env::{Policy, Start, TrackingEnv};
use crate::fpmode::FlushDenormals;
use crate::replay::{Adaptive, Algorithm, Sampler};
use crate::rng::{stream, Stream};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Target {
    /// Environment steps per second with the PD controller.
    Env,
    /// Learner updates per second and achieved GFLOP/s.
    Update,
    /// Replay sampling and priority-update cost per sampler.
    Replay,
    /// Size and cost of a paper-scale run's MCAP file (trajectories at the default cadence).
    Record,
    /// Size and cost of a paper-scale run's largest checkpoint, and its share of the run at
    /// `train.checkpoint_every`.
    Checkpoint,
    /// GFLOP/s of the bf16 GEMM (AMX and its bit-exact portable fallback) against f32 sgemm on
    /// the learner update's shapes, the cost of packing an operand, and the small f32 products'
    /// direct kernel against matrixmultiply.
    Gemm,
}

/// Arguments of `auvtrack bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(value_enum)]
    target: Target,
    /// Repetitions (the median is reported).
    #[arg(long, default_value_t = 7, allow_negative_numbers = true)]
    reps: usize,
    /// Override a config key, e.g. --set agent.batch_size=128 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Median of `reps` timings of `f`, in seconds.
fn median_secs(reps: usize, mut f: impl FnMut()) -> (f64, Vec<f64>) {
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
    let _fp = FlushDenormals::enable();
    let (mut agent, batch) = learner(cfg);
    let loss = cfg.algorithm.sampler(&cfg.replay, 1).loss();
    let mut noise = stream(cfg.seed, Stream::TargetNoise);
    for _ in 0..500 {
        black_box(agent.update(&batch, None, loss, &mut noise).critic_loss);
    }
    let (secs, all) = median_secs(reps, || {
        for _ in 0..updates {
            black_box(agent.update(&batch, None, loss, &mut noise).critic_loss);
        }
    });
    (
        updates as f64 / secs,
        agent.update_flops(),
        all.iter().map(|t| updates as f64 / t).collect(),
    )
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

/// Seconds per call of `f`: the median over `reps` samples of enough calls to last ~20 ms.
fn per_call(reps: usize, mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    f();
    let calls = (0.02 / t.elapsed().as_secs_f64().max(1e-7)).max(1.0) as usize;
    median_secs(reps, || (0..calls).for_each(|_| f())).0 / calls as f64
}

/// One shape's GFLOP/s: (M, K, N), AMX, portable bf16, f32 sgemm.
pub type GemmRate = ((usize, usize, usize), f64, f64, f64);

/// The rates for the update's shapes, and the microseconds of packing a 256 x 256 operand.
pub fn gemm_rates(reps: usize) -> (Vec<GemmRate>, f64) {
    use crate::nn::bf16gemm::{amx_available, gemm_bf16_amx, gemm_bf16_portable, PackedA, PackedB};
    use crate::nn::{Products, Real, Strided};
    let amx = amx_available();
    let data = |n: usize, seed: u64| -> Vec<f32> {
        let mut rng = stream(seed, Stream::Init);
        (0..n).map(|_| rng.random_range(-0.5..0.5)).collect()
    };
    let shapes = [
        (64, 256, 256),
        (256, 64, 256),
        (256, 256, 64),
        (64, 512, 256),
        (512, 64, 256),
        (256, 64, 512),
    ];
    let rows = shapes
        .into_iter()
        .map(|(m, k, n)| {
            let (x, y) = (data(m * k, 1), data(k * n, 2));
            let (a, b) = (PackedA::pack(m, k, &x, k, 1), PackedB::pack(k, n, &y, n, 1));
            // Aligned as the learner's outputs are (see nn::AlignedVec).
            let mut c = crate::nn::AlignedVec::<f32>::zeros(m * n);
            let flop = 2.0 * (m * k * n) as f64;
            let gflops = |secs: f64| flop / secs / 1e9;
            let amx_rate = if amx {
                gflops(per_call(reps, || {
                    gemm_bf16_amx(&a, &b, &mut c, n, 1, false)
                }))
            } else {
                f64::NAN
            };
            let portable = gflops(per_call(reps, || {
                gemm_bf16_portable(&a, &b, &mut c, n, 1, false)
            }));
            // SAFETY: row-major m x k, k x n and m x n buffers of exactly these sizes.
            let sgemm = gflops(per_call(reps, || unsafe {
                f32::gemm_raw(
                    &mut Products::default(),
                    None,
                    1.0,
                    Strided::new(x.as_ptr(), (m, k), (k, 1)),
                    Strided::new(y.as_ptr(), (k, n), (n, 1)),
                    0.0,
                    Strided::new(c.as_mut_ptr(), (m, n), (n, 1)),
                )
            }));
            ((m, k, n), amx_rate, portable, sgemm)
        })
        .collect();
    let src = data(256 * 256, 3);
    let mut packed = PackedB::pack(256, 256, &src, 256, 1);
    let pack_us = per_call(reps, || packed.repack(&src, 256, 1)) * 1e6;
    (rows, pack_us)
}

/// One small product's shape (M, K, N) and layout (A, B, C strides), as a layer calls it,
/// with a name.
type SmallShape = (&'static str, (usize, usize, usize), [(usize, usize); 3]);

/// One small product's rates: name, (M, K, N), GFLOP/s of the direct kernel and of
/// matrixmultiply.
pub type SmallRate = (&'static str, (usize, usize, usize), f64, f64);

/// The layers' small f32 products: GFLOP/s of `Real::gemm_raw` (the direct kernel) and of
/// matrixmultiply on the same operands.
pub fn small_rates(reps: usize) -> Vec<SmallRate> {
    use crate::nn::{AlignedVec, Products, Real, Strided};
    let shapes: [SmallShape; 5] = [
        (
            "input layer forward",
            (256, 7, 64),
            [(1, 256), (1, 7), (1, 256)],
        ),
        (
            "input layer weight gradient",
            (256, 64, 7),
            [(1, 256), (7, 1), (1, 256)],
        ),
        (
            "action branch forward",
            (256, 2, 64),
            [(1, 256), (1, 2), (1, 256)],
        ),
        (
            "critic head forward",
            (1, 256, 64),
            [(1, 1), (1, 256), (1, 1)],
        ),
        (
            "actor head weight gradient",
            (2, 64, 256),
            [(1, 2), (256, 1), (1, 2)],
        ),
    ];
    let mut rng = stream(4, Stream::Init);
    shapes
        .into_iter()
        .map(|(name, (m, k, n), [sa, sb, sc])| {
            let mut data = |len: usize| -> AlignedVec<f32> {
                let v: Vec<f32> = (0..len).map(|_| rng.random_range(-0.5..0.5)).collect();
                AlignedVec::from_slice(&v)
            };
            let extent = |(rows, cols): (usize, usize), (rs, cs): (usize, usize)| {
                (rows - 1) * rs + (cols - 1) * cs + 1
            };
            let (a, b) = (data(extent((m, k), sa)), data(extent((k, n), sb)));
            let mut c = data(extent((m, n), sc));
            let flop = 2.0 * (m * k * n) as f64;
            // SAFETY (both): the operands were allocated with these shapes and strides.
            let direct = per_call(reps, || unsafe {
                f32::gemm_raw(
                    &mut Products::default(),
                    None,
                    1.0,
                    Strided::new(a.as_ptr(), (m, k), sa),
                    Strided::new(b.as_ptr(), (k, n), sb),
                    1.0,
                    Strided::new(c.as_mut_ptr(), (m, n), sc),
                )
            });
            let stride = |s: usize| s as isize;
            let mm = per_call(reps, || unsafe {
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    stride(sa.0),
                    stride(sa.1),
                    b.as_ptr(),
                    stride(sb.0),
                    stride(sb.1),
                    1.0,
                    c.as_mut_ptr(),
                    stride(sc.0),
                    stride(sc.1),
                )
            });
            (name, (m, k, n), flop / direct / 1e9, flop / mm / 1e9)
        })
        .collect()
}

/// Runs `auvtrack bench`.
pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    super::at_least_one("--reps", args.reps, "timed repetitions")?;
    let cfg = config_with(&args.overrides)?;
    super::fits_in_memory(&cfg, 1)?;
    let reps = args.reps.max(5);
    match args.target {
        Target::Env => {
            let (median, all) = env_steps_per_sec(&cfg, reps);
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "steps_per_sec": median, "reps": all, "p": cfg.env.p })
                );
            } else {
                println!(
                    "env: {:.2} M steps/s (median of {reps}; p = {}; PD controller, one thread)",
                    median / 1e6,
                    cfg.env.p
                );
                println!("  reps: {}", fmt_list(&all, 1e-6, "M"));
            }
        }
        Target::Update => {
            let (median, flops, all) = updates_per_sec(&cfg, reps, 2000);
            let gflops = median * flops / 1e9;
            let a = &cfg.agent;
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "updates_per_sec": median, "gflops": gflops, "mflop_per_update": flops / 1e6,
                        "reps": all, "batch_size": a.batch_size, "actor_hidden": a.actor_hidden })
                );
            } else {
                println!(
                    "update: {median:.0} updates/s, {gflops:.1} GFLOP/s ({:.1} MFLOP/update; batch {}, actor {:?}, critic {:?}+{:?}->{:?}; median of {reps} x 2000)",
                    flops / 1e6, a.batch_size, a.actor_hidden, a.critic_state_hidden, a.critic_action_hidden, a.critic_joint_hidden
                );
                println!("  reps: {}", fmt_list(&all, 1.0, ""));
            }
        }
        Target::Replay => {
            let (per_sampler, rederive) = replay_costs(&cfg, reps);
            let (update_rate, _, _) = updates_per_sec(&cfg, 5, 500);
            let update_us = 1e6 / update_rate;
            if args.json {
                let mut v = serde_json::Map::new();
                for (algo, us) in &per_sampler {
                    v.insert(algo.name().into(), serde_json::json!({ "sample_update_us": us, "share_of_update": us / update_us }));
                }
                v.insert("alpha_rederive_us".into(), rederive.into());
                v.insert("learner_update_us".into(), update_us.into());
                println!("{}", serde_json::Value::Object(v));
            } else {
                println!(
                    "replay (buffer {}, batch {}; medians of {reps}):",
                    cfg.replay.capacity, cfg.agent.batch_size
                );
                for (algo, us) in &per_sampler {
                    println!("  {:<9} sample+update {us:>7.2} us  ({:.2} % of one {update_us:.0} us learner update)", algo.name(), 100.0 * us / update_us);
                }
                println!("  alpha re-derivation {rederive:.0} us (at most once per episode)");
            }
        }
        Target::Gemm => {
            let (rows, pack_us) = gemm_rates(reps.max(5));
            if args.json {
                let shapes: Vec<serde_json::Value> = rows
                    .iter()
                    .map(|((m, k, n), a, p, s)| serde_json::json!({ "m": m, "k": k, "n": n, "amx_gflops": a, "portable_gflops": p, "sgemm_gflops": s }))
                    .collect();
                let small: Vec<serde_json::Value> = small_rates(reps.max(5))
                    .iter()
                    .map(|(name, (m, k, n), d, mm)| serde_json::json!({ "product": name, "m": m, "k": k, "n": n, "direct_gflops": d, "matrixmultiply_gflops": mm }))
                    .collect();
                println!(
                    "{}",
                    serde_json::json!({ "shapes": shapes, "pack_256x256_us": pack_us, "small": small })
                );
            } else {
                println!(
                    "bf16 GEMM (f32 accumulation), one core, GFLOP/s, medians; AMX {}:",
                    if crate::nn::bf16gemm::amx_available() {
                        "on"
                    } else {
                        "off (AUVTRACK_NO_AMX or no AMX here)"
                    }
                );
                println!(
                    "  {:>12} {:>9} {:>17} {:>12}",
                    "M x K x N", "AMX", "portable (exact)", "f32 sgemm"
                );
                for ((m, k, n), a, p, s) in rows {
                    println!(
                        "  {:>12} {a:>9.0} {p:>17.0} {s:>12.0}",
                        format!("{m}x{k}x{n}")
                    );
                }
                println!("  packing a 256 x 256 operand: {pack_us:.1} us");
                println!("small f32 products (the same bits either way), GFLOP/s, medians:");
                println!(
                    "  {:>28} {:>12} {:>8} {:>15}",
                    "", "M x K x N", "direct", "matrixmultiply"
                );
                for (name, (m, k, n), direct, mm) in small_rates(reps.max(5)) {
                    println!(
                        "  {name:>28} {:>12} {direct:>8.1} {mm:>15.1}",
                        format!("{m}x{k}x{n}")
                    );
                }
            }
        }
        Target::Checkpoint => {
            let (mut secs, bytes) = checkpoint_cost(&cfg, reps.clamp(3, 9))?;
            secs.sort_by(f64::total_cmp);
            let median = secs[secs.len() / 2];
            let (rate, _, _) = updates_per_sec(&cfg, 5, 500);
            let run_secs = IN_RUN_OVERHEAD * cfg.total_updates() as f64 / rate;
            let every = cfg.train.checkpoint_every;
            let writes = cfg.train.episodes.checked_div(every).unwrap_or(0).max(1);
            let share = writes as f64 * median / run_secs;
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "checkpoint_bytes": bytes, "write_secs": median, "writes_per_run": writes,
                    "run_secs_estimate": run_secs, "share_of_run": share })
                );
            } else {
                println!(
                    "checkpoint: {:.1} MB, written (and synced) in {median:.3} s (median of {}, at most, the last one); every {every} episodes = {writes} writes = {:.2} % of a {run_secs:.0} s run",
                    bytes as f64 / 1e6, secs.len(), 100.0 * share
                );
            }
        }
        Target::Record => {
            let runs: Vec<(f64, u64, usize)> = (0..reps.min(5))
                .map(|_| record_cost(&cfg))
                .collect::<anyhow::Result<_>>()?;
            let mut secs: Vec<f64> = runs.iter().map(|r| r.0).collect();
            secs.sort_by(f64::total_cmp);
            let (median, bytes, messages) = (secs[secs.len() / 2], runs[0].1, runs[0].2);
            let (rate, _, _) = updates_per_sec(&cfg, 5, 500);
            let updates = cfg.total_updates();
            let train_secs = updates as f64 / rate;
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "mcap_bytes": bytes, "messages": messages, "write_secs": median,
                    "training_secs_estimate": train_secs, "share_of_run": median / train_secs })
                );
            } else {
                println!(
                    "record: {} episodes, trajectory every {} + {} evaluation episodes: {messages} messages, {:.1} MB, written in {median:.2} s (median of {}) = {:.2} % of the run's {train_secs:.0} s of updates",
                    cfg.train.episodes, cfg.train.trajectory_every, cfg.eval.episodes * cfg.eval.p.len(), bytes as f64 / 1e6, secs.len(), 100.0 * median / train_secs
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn fmt_list(v: &[f64], scale: f64, unit: &str) -> String {
    v.iter()
        .map(|x| format!("{:.2}{unit}", x * scale))
        .collect::<Vec<_>>()
        .join(" ")
}
