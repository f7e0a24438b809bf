//! `auvtrack plan` and `auvtrack run`: a spec's runs, their state, and running them.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use serde_json::Value;

use super::UsageError;
use crate::agent::update_flops;
use crate::config::parse_value;
use crate::experiment::runner::{experiment_dir, run_all, RunOptions};
use crate::experiment::{expand, PlannedRun, RunDir, RunState, Spec};

/// Which runs of a spec: filters and a shard.
#[derive(Debug, Args)]
pub struct Selection {
    /// The experiment spec (TOML).
    spec: PathBuf,
    /// Results root; runs go to RESULTS/<experiment>/<run-id>/.
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// Only runs whose config has KEY=VALUE, e.g. --only algorithm=aerdpg --only env.p=0.25
    /// (repeat a key for alternatives: --only seed=0 --only seed=1).
    #[arg(long, value_name = "KEY=VALUE")]
    only: Vec<String>,
    /// Only shard I of N (0-based), balanced by estimated cost, e.g. --shard 0/4.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
}

/// Arguments of `auvtrack plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    #[command(flatten)]
    sel: Selection,
    /// Workers assumed for the time estimate.
    #[arg(long, default_value_t = default_jobs())]
    jobs: usize,
}

/// Arguments of `auvtrack run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    sel: Selection,
    /// Worker threads, one run each (default: one per core).
    #[arg(long, default_value_t = default_jobs())]
    jobs: usize,
    /// Seconds between progress lines when stderr is not a terminal.
    #[arg(long, default_value_t = 30)]
    progress_interval: u64,
}

fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Estimated cost of a run in FLOPs of learner updates.
pub fn run_cost(run: &PlannedRun) -> f64 {
    let c = &run.config;
    let steps =
        (c.train.episodes * c.env.steps_per_episode).saturating_sub(c.train.learning_starts) as f64;
    steps * c.train.updates_per_step as f64 * update_flops(&c.agent) + 1.0
}

/// Shard `index` of `count`: longest-processing-time-first assignment (ties by id), so the
/// shards are disjoint, cover the plan, and have balanced estimated cost.
pub fn shard(runs: Vec<PlannedRun>, index: usize, count: usize) -> Vec<PlannedRun> {
    let mut order: Vec<(f64, usize)> = runs
        .iter()
        .enumerate()
        .map(|(i, r)| (run_cost(r), i))
        .collect();
    order.sort_by(|a, b| {
        b.0.total_cmp(&a.0)
            .then_with(|| runs[a.1].id.cmp(&runs[b.1].id))
    });
    let mut load = vec![0.0f64; count];
    let mut owner = vec![0usize; runs.len()];
    for (cost, i) in order {
        let least = (0..count)
            .min_by(|&a, &b| load[a].total_cmp(&load[b]).then(a.cmp(&b)))
            .expect("count > 0");
        load[least] += cost;
        owner[i] = least;
    }
    runs.into_iter()
        .enumerate()
        .filter(|(i, _)| owner[*i] == index)
        .map(|(_, r)| r)
        .collect()
}

fn parse_shard(s: &str) -> Result<(usize, usize), UsageError> {
    let bad = || {
        UsageError(format!(
            "--shard {s}: expected I/N with 0 <= I < N, e.g. 0/4"
        ))
    };
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

fn value_at(v: &Value, key: &str) -> Option<Value> {
    key.split('.')
        .try_fold(v.clone(), |node, part| node.get(part).cloned())
}

fn same(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// The spec, its selected runs, and the experiment directory.
pub(crate) fn select(sel: &Selection) -> anyhow::Result<(Spec, Vec<PlannedRun>, PathBuf)> {
    let spec = Spec::load(&sel.spec).map_err(|e| UsageError(e.to_string()))?;
    let mut runs = expand(&spec).map_err(|e| UsageError(e.to_string()))?;
    // Filters on the same key are alternatives; filters on different keys must all hold.
    let mut filters: Vec<(String, Vec<Value>)> = Vec::new();
    for filter in &sel.only {
        let (key, value) = filter.split_once('=').ok_or_else(|| {
            UsageError(format!(
                "--only {filter}: expected KEY=VALUE, e.g. algorithm=aerdpg"
            ))
        })?;
        let (key, want) = (key.trim().to_string(), parse_value(value.trim()));
        if value_at(&crate::config::Config::default().to_value(), &key).is_none() {
            return Err(UsageError(format!("--only {filter}: unknown key `{key}`")).into());
        }
        match filters.iter_mut().find(|(k, _)| *k == key) {
            Some((_, alternatives)) => alternatives.push(want),
            None => filters.push((key, vec![want])),
        }
    }
    runs.retain(|r| {
        let v = r.config.to_value();
        filters.iter().all(|(key, alternatives)| {
            value_at(&v, key).is_some_and(|have| alternatives.iter().any(|want| same(&have, want)))
        })
    });
    if let Some(s) = &sel.shard {
        let (i, n) = parse_shard(s)?;
        runs = shard(runs, i, n);
    }
    let dir = experiment_dir(&sel.results, &spec.name);
    Ok((spec, runs, dir))
}

fn stop_flag() -> &'static AtomicBool {
    static STOP: OnceLock<&'static AtomicBool> = OnceLock::new();
    STOP.get_or_init(|| {
        let flag: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\nstopping: runs in flight end at their next episode and stay partial (Ctrl-C again to quit at once)");
        });
        flag
    })
}

fn fmt_duration(secs: f64) -> String {
    let s = secs.round() as u64;
    format!("{}h{:02}m{:02}s", s / 3600, s % 3600 / 60, s % 60)
}

/// Runs `auvtrack plan`.
pub fn plan(args: PlanArgs) -> anyhow::Result<ExitCode> {
    let (spec, runs, dir) = select(&args.sel)?;
    println!(
        "experiment {} ({}): {} runs -> {}",
        spec.name,
        spec.file.display(),
        runs.len(),
        dir.display()
    );
    println!(
        "{:<12} {:<9} {:>5} {:>5}  {:<8} {:<20} cell",
        "id", "algorithm", "p", "seed", "state", "variant"
    );
    let mut pending_cost = 0.0;
    let mut counts = std::collections::BTreeMap::new();
    for r in &runs {
        let state = RunDir::new(&dir, &r.id).state();
        *counts.entry(state.word()).or_insert(0) += 1;
        if state != RunState::Done {
            pending_cost += run_cost(r);
        }
        let cell: Vec<String> = r
            .cell
            .iter()
            .filter(|(k, _)| k != "algorithm" && k != "env.p")
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        println!(
            "{:<12} {:<9} {:>5} {:>5}  {:<8} {:<20} {}",
            r.id,
            r.config.algorithm.name(),
            r.config.env.p,
            r.config.seed,
            state.word(),
            r.variant.as_deref().unwrap_or("-"),
            cell.join(" ")
        );
        if let RunState::Failed(reason) = &state {
            println!("             failed: {reason}");
        }
    }
    let summary: Vec<String> = counts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    println!("states: {}", summary.join(", "));
    let cfg = runs.first().map(|r| r.config.clone()).unwrap_or_default();
    let (rate, flops, _) = super::bench::updates_per_sec(&cfg, 3, 300);
    let flops_per_sec = rate * flops;
    // Environment steps, acting, replay, recording and evaluation add about 30 % to the
    // learner updates (measured: a paper-scale run trains at ~570 updates/s where `bench
    // update` gives ~730), and two workers share the caches and the memory bus.
    let secs = 1.3 * pending_cost / flops_per_sec / args.jobs.max(1) as f64;
    println!(
        "estimate: {} for the runs not done with {} worker(s) (bench update here: {rate:.0} updates/s at {:.1} MFLOP/update)",
        fmt_duration(secs), args.jobs, flops / 1e6
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs `auvtrack run`.
pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let (spec, runs, dir) = select(&args.sel)?;
    let opts = RunOptions {
        jobs: args.jobs,
        experiment_dir: dir.clone(),
        progress: std::io::stderr().is_terminal(),
        interval: Duration::from_secs(args.progress_interval),
    };
    eprintln!(
        "experiment {}: {} runs -> {} ({} workers)",
        spec.name,
        runs.len(),
        dir.display(),
        args.jobs
    );
    let summary = run_all(&runs, &spec.name, &opts, stop_flag()).context("the sweep stopped")?;
    eprintln!(
        "summary: {} run, {} skipped (already done), {} failed, {} interrupted, {} run by another process",
        summary.ran, summary.skipped, summary.failed, summary.interrupted, summary.elsewhere
    );
    Ok(if summary.failed > 0 {
        ExitCode::from(1)
    } else if summary.interrupted > 0 {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}
