//! `auvtrack plan` and `auvtrack run`: a spec's runs, their state, and running them.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde_json::Value;

use super::bench::IN_RUN_OVERHEAD;
use super::UsageError;
use crate::config::parse_value;
use crate::experiment::runner::{
    experiment_dir, resume_episode, run_all, updates_between, RunOptions,
};
use crate::experiment::shard::{parse_shard, Shard};
use crate::experiment::stop::stop_flag;
use crate::experiment::{expand, parse_deadline, Deadline, PlannedRun, RunDir, RunState, Spec};

/// Which runs of a spec: filters and a shard.
#[derive(Debug, Args)]
pub struct Selection {
    /// The experiment spec (TOML).
    spec: PathBuf,
    /// Results root; runs go to RESULTS/<experiment>/<run-id>/.
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// Only runs whose config has KEY=VALUE, e.g. --only algorithm=aerdpg --only env.p=0.25,
    /// or of a variant: --only variant=NAME (repeat a key for alternatives: --only seed=0
    /// --only seed=1).
    #[arg(long, value_name = "KEY=VALUE")]
    only: Vec<String>,
    /// Only shard I of N (0-based), balanced by estimated cost, e.g. --shard 0/4.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<Shard>,
}

/// Arguments of `auvtrack plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    #[command(flatten)]
    sel: Selection,
    /// Workers assumed for the time estimate.
    #[arg(long, default_value_t = default_jobs(), allow_negative_numbers = true)]
    jobs: usize,
}

/// Arguments of `auvtrack run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    sel: Selection,
    /// Worker threads, one run each (default: one per core).
    #[arg(long, default_value_t = default_jobs(), allow_negative_numbers = true)]
    jobs: usize,
    /// Seconds between progress lines when stderr is not a terminal.
    #[arg(long, default_value_t = 30, allow_negative_numbers = true)]
    progress_interval: u64,
    /// Stop by then: a duration from now (2h30m, 90m, 45s) or a local time (17:30,
    /// 2026-12-15T17:30). No run starts that cannot reach its next checkpoint by then; runs in
    /// flight checkpoint and stop when it comes, and the call exits 0. SIGTERM, SIGINT and
    /// SIGUSR1 do the same at once.
    #[arg(long, value_parser = parse_deadline)]
    deadline: Option<Deadline>,
    /// Run again the runs that failed before (a recorded failure is otherwise a result).
    #[arg(long)]
    retry_failed: bool,
}

fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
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

/// `--only KEY=VALUE` filters: a config key (`algorithm=aerdpg`, `env.p=0.25`) or
/// `variant=NAME`. Filters on the same key are alternatives; on different keys all must hold.
#[derive(Debug, Default)]
pub(crate) struct Filters(Vec<(String, Vec<Value>)>);

impl Filters {
    /// Parses the `--only` arguments.
    pub(crate) fn parse(only: &[String]) -> Result<Self, UsageError> {
        let mut filters: Vec<(String, Vec<Value>)> = Vec::new();
        for filter in only {
            let (key, value) = filter.split_once('=').ok_or_else(|| {
                UsageError(format!(
                    "--only {filter}: expected KEY=VALUE, e.g. algorithm=aerdpg or variant=NAME"
                ))
            })?;
            let key = key.trim().to_string();
            let want = if key == "variant" {
                Value::String(value.trim().to_string())
            } else {
                parse_value(value.trim())
            };
            if key != "variant"
                && value_at(&crate::config::Config::default().to_value(), &key).is_none()
            {
                return Err(UsageError(format!(
                    "--only {filter}: unknown key `{key}` (a config key, or variant)"
                )));
            }
            match filters.iter_mut().find(|(k, _)| *k == key) {
                Some((_, alternatives)) => alternatives.push(want),
                None => filters.push((key, vec![want])),
            }
        }
        Ok(Self(filters))
    }

    /// Whether a run of `config` in `variant` passes.
    pub(crate) fn admit(&self, config: &crate::config::Config, variant: Option<&str>) -> bool {
        let v = config.to_value();
        self.0.iter().all(|(key, alternatives)| {
            let have = if key == "variant" {
                variant.map(|n| Value::String(n.to_string()))
            } else {
                value_at(&v, key)
            };
            have.is_some_and(|have| alternatives.iter().any(|want| same(&have, want)))
        })
    }

    /// True when there is no filter.
    pub(crate) fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Why no run of `runs` (config and variant, the runs of `source`) passes: the first
    /// filter that admits none of them, with the values its key takes there, or else that the
    /// filters together admit none.
    pub(crate) fn why_none(
        &self,
        runs: &[(crate::config::Config, Option<String>)],
        source: &str,
    ) -> String {
        for (key, alternatives) in &self.0 {
            let one = Filters(vec![(key.clone(), alternatives.clone())]);
            if runs.iter().any(|(c, v)| one.admit(c, v.as_deref())) {
                continue;
            }
            let mut values: Vec<String> = runs
                .iter()
                .filter_map(|(c, v)| {
                    if key == "variant" {
                        v.clone()
                    } else {
                        value_at(&c.to_value(), key).map(|v| v.to_string())
                    }
                })
                .collect();
            values.sort();
            values.dedup();
            let wanted: Vec<String> = alternatives
                .iter()
                .map(|v| v.as_str().map_or(v.to_string(), str::to_string))
                .collect();
            let have = if values.is_empty() {
                "none (the runs have no variant)".to_string()
            } else {
                values.join(", ")
            };
            return format!(
                "--only {key}={}: selects none of the {} runs of {source}; allowed values of {key} there: {have}",
                wanted.join("|"),
                runs.len()
            );
        }
        format!(
            "--only: no run of {source} passes every filter together ({} runs, each filter alone selects some)",
            runs.len()
        )
    }
}

/// The spec, its selected runs, and the experiment directory.
pub(crate) fn select(sel: &Selection) -> anyhow::Result<(Spec, Vec<PlannedRun>, PathBuf)> {
    let spec = Spec::load(&sel.spec).map_err(|e| UsageError(e.to_string()))?;
    let mut runs = expand(&spec).map_err(|e| UsageError(e.to_string()))?;
    let filters = Filters::parse(&sel.only)?;
    let all: Vec<_> = runs
        .iter()
        .map(|r| (r.config.clone(), r.variant.clone()))
        .collect();
    runs.retain(|r| filters.admit(&r.config, r.variant.as_deref()));
    if runs.is_empty() && !filters.is_empty() {
        return Err(UsageError(filters.why_none(&all, &spec.file.display().to_string())).into());
    }
    if let Some(s) = sel.shard {
        runs = s.of(runs);
    }
    let dir = experiment_dir(&sel.results, &spec.name);
    Ok((spec, runs, dir))
}

fn fmt_duration(secs: f64) -> String {
    let s = secs.round() as u64;
    format!("{}h{:02}m{:02}s", s / 3600, s % 3600 / 60, s % 60)
}

/// Runs `auvtrack plan`.
pub fn plan(args: PlanArgs) -> anyhow::Result<ExitCode> {
    super::at_least_one("--jobs", args.jobs, "workers assumed for the estimate")?;
    let (spec, runs, dir) = select(&args.sel)?;
    println!(
        "experiment {} ({}): {} runs -> {}",
        spec.name,
        spec.file.display(),
        runs.len(),
        dir.display()
    );
    println!(
        "{:<12} {:<9} {:>5} {:>5}  {:<18} {:<20} cell",
        "id", "algorithm", "p", "seed", "state", "variant"
    );
    let mut updates_left = 0u64;
    let mut by_learner: Vec<(crate::agent::AgentConfig, u64)> = Vec::new();
    let mut counts = std::collections::BTreeMap::new();
    for r in &runs {
        let state = RunDir::new(&dir, &r.id).state();
        let from = resume_episode(&dir, &r.id);
        let word = match &state {
            RunState::Done | RunState::Failed(_) => state.word().to_string(),
            _ if from > 0 => format!("checkpoint {from}/{}", r.config.train.episodes),
            _ => state.word().to_string(),
        };
        *counts
            .entry(if from > 0 && state != RunState::Done {
                "checkpointed"
            } else {
                state.word()
            })
            .or_insert(0) += 1;
        if !matches!(state, RunState::Done | RunState::Failed(_)) {
            let left = updates_between(&r.config, from, r.config.train.episodes);
            updates_left += left;
            // Learners of another shape or precision run at another speed: bench each once.
            match by_learner.iter_mut().find(|(a, _)| *a == r.config.agent) {
                Some((_, n)) => *n += left,
                None => by_learner.push((r.config.agent.clone(), left)),
            }
        }
        let cell: Vec<String> = r
            .cell
            .iter()
            .filter(|(k, _)| k != "algorithm" && k != "env.p")
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        println!(
            "{:<12} {:<9} {:>5} {:>5}  {:<18} {:<20} {}",
            r.id,
            r.config.algorithm.name(),
            r.config.env.p,
            r.config.seed,
            word,
            r.variant.as_deref().unwrap_or("-"),
            cell.join(" ")
        );
        if let RunState::Failed(reason) = &state {
            println!("             failed: {reason}");
        }
    }
    let summary: Vec<String> = counts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    println!("states: {}", summary.join(", "));
    let mut secs = 0.0;
    let mut rates = Vec::new();
    for (agent, left) in &by_learner {
        let cfg = crate::config::Config {
            agent: agent.clone(),
            ..Default::default()
        };
        let (rate, flops, _) = super::bench::updates_per_sec(&cfg, 3, 300);
        secs += IN_RUN_OVERHEAD * *left as f64 / rate / args.jobs.max(1) as f64;
        rates.push(format!(
            "{rate:.0} updates/s at {:.1} MFLOP/update, {:?}",
            flops / 1e6,
            agent.precision
        ));
    }
    println!(
        "estimate: {} for the {updates_left} learner updates left with {} worker(s) (bench update here: {})",
        fmt_duration(secs),
        args.jobs,
        if rates.is_empty() { "nothing left".to_string() } else { rates.join("; ") }
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs `auvtrack run`.
pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    super::at_least_one("--jobs", args.jobs, "worker threads, one run each")?;
    super::at_least_one(
        "--progress-interval",
        args.progress_interval as usize,
        "seconds",
    )?;
    let (spec, runs, dir) = select(&args.sel)?;
    // The largest runs, as many at once as there are workers.
    if let Some(big) = runs
        .iter()
        .max_by_key(|r| crate::memory::run_bytes(&r.config))
    {
        super::fits_in_memory(&big.config, args.jobs.min(runs.len()))?;
    }
    let stop = stop_flag();
    let deadline = args.deadline.map(Deadline::instant);
    // The deadline's first estimates, until the sweep has measured its own speed.
    let updates_per_sec = match (deadline, runs.first()) {
        (Some(_), Some(r)) => super::bench::updates_per_sec(&r.config, 3, 300).0 / IN_RUN_OVERHEAD,
        _ => 1.0,
    };
    let opts = RunOptions {
        jobs: args.jobs,
        experiment_dir: dir.clone(),
        progress: std::io::stderr().is_terminal(),
        interval: Duration::from_secs(args.progress_interval),
        deadline,
        updates_per_sec,
        retry_failed: args.retry_failed,
    };
    eprintln!(
        "experiment {}: {} runs -> {} ({} workers)",
        spec.name,
        runs.len(),
        dir.display(),
        args.jobs
    );
    let started = Instant::now();
    let s = run_all(&runs, &spec.name, &opts, stop).context("the sweep stopped")?;
    let rate = if s.updates_done >= 5000 {
        // What this call managed, over all its workers.
        s.updates_done as f64 / started.elapsed().as_secs_f64()
    } else {
        updates_per_sec * args.jobs as f64
    };
    let done = s.skipped + s.ran;
    let (checkpointed, pending) = s.left;
    let failed_now = if s.failed.is_empty() {
        String::new()
    } else {
        format!(", new: {}", s.failed.join("; "))
    };
    let elsewhere = if s.elsewhere > 0 {
        format!(" ({} run by another process)", s.elsewhere)
    } else {
        String::new()
    };
    eprintln!(
        "summary: {} sealed in this call, {done} done, {} failed ({} in this call{failed_now}), {} checkpointed, {pending} pending{elsewhere}; {} updates left, about {} with {} worker(s)",
        s.ran,
        s.failed.len() + s.failed_before,
        s.failed.len(),
        checkpointed,
        s.updates_left,
        fmt_duration(s.updates_left as f64 / rate),
        args.jobs,
    );
    Ok(if s.failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
