//! `auvtrack bench`: environment steps/s, learner updates/s and GFLOP/s, replay costs.

mod gemm;
mod measure;

use gemm::{gemm_rates, small_rates};
pub use measure::*;

use std::process::ExitCode;

use clap::{Args, ValueEnum};

use super::config_with;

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
            let r = update_rates(&cfg, reps, 2000);
            let (median, flops, all) = (r.median, r.flops, &r.reps);
            let gflops = median * flops / 1e9;
            let a = &cfg.agent;
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "updates_per_sec": median, "gflops": gflops, "mflop_per_update": flops / 1e6,
                        "layout_share": r.layout_share, "prepacked_products_per_update": r.prepacked_per_update,
                        "reps": all, "batch_size": a.batch_size, "actor_hidden": a.actor_hidden })
                );
            } else {
                println!(
                    "update: {median:.0} updates/s, {gflops:.1} GFLOP/s ({:.1} MFLOP/update; batch {}, actor {:?}, critic {:?}+{:?}->{:?}; median of {reps} x 2000)",
                    flops / 1e6, a.batch_size, a.actor_hidden, a.critic_state_hidden, a.critic_action_hidden, a.critic_joint_hidden
                );
                match r.layout_share {
                    Some(share) => println!(
                        "  laying out operands: {:.1} % of the time; {:.0} products an update read packed weights",
                        100.0 * share, r.prepacked_per_update
                    ),
                    None => println!("  laying out operands: inside matrixmultiply's sgemm here (not measured)"),
                }
                println!("  reps: {}", fmt_list(all, 1.0, ""));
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
