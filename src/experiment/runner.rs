//! Running planned runs in parallel: one run per rayon task, each single-threaded, with
//! progress, resume (DONE runs are skipped, partial ones redone) and failure isolation.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde_json::json;

use super::plan::PlannedRun;
use super::run_dir::{RunDir, RunState};
use crate::agent::save_weights;
use crate::config::Config;
use crate::env::Start;
use crate::fsutil::write_atomic;
use crate::record::{write_episodes, write_eval, McapRecorder};
use crate::train::{
    evaluate, train, EpisodeRecord, EvalOptions, Level, Recorder, StepRecord, TrainError,
    TrajectorySource,
};

/// Files of a finished run, in the order they are written; DONE lists their hashes.
pub const RUN_FILES: [&str; 6] = [
    "config.json",
    "episodes.parquet",
    "eval.parquet",
    "actor.f32",
    "critic.f32",
    "episodes.mcap",
];

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads (runs at once).
    pub jobs: usize,
    /// `results/<experiment>/`.
    pub experiment_dir: PathBuf,
    /// Draw progress bars (else plain lines every `interval`).
    pub progress: bool,
    /// Plain-line progress interval.
    pub interval: Duration,
}

/// What a sweep did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Summary {
    /// Runs trained to the end in this call.
    pub ran: usize,
    /// Runs already DONE.
    pub skipped: usize,
    /// Runs that failed (panic, divergence, I/O).
    pub failed: usize,
    /// Runs stopped by Ctrl-C (left partial, redone next time).
    pub interrupted: usize,
    /// Runs another process was running (or finished meanwhile).
    pub elsewhere: usize,
}

/// The code that produced a run: crate version, git commit and the build's CPU features.
pub fn code_version() -> serde_json::Value {
    let features: Vec<&str> = [
        ("avx2", cfg!(target_feature = "avx2")),
        ("fma", cfg!(target_feature = "fma")),
        ("avx512f", cfg!(target_feature = "avx512f")),
    ]
    .into_iter()
    .filter_map(|(n, on)| on.then_some(n))
    .collect();
    json!({
        "crate": env!("CARGO_PKG_VERSION"),
        "git": option_env!("AUVTRACK_GIT").unwrap_or("unknown"),
        "target_features": features,
        "flush_denormals": true,
    })
}

/// Forwards to the MCAP writer, collects the curve, and reports progress.
struct RunRecorder<'a> {
    mcap: McapRecorder,
    episodes: Vec<EpisodeRecord>,
    on_episode: &'a (dyn Fn(&EpisodeRecord) + Sync),
}

impl Recorder for RunRecorder<'_> {
    fn episode(&mut self, r: &EpisodeRecord) -> anyhow::Result<()> {
        (self.on_episode)(r);
        self.episodes.push(*r);
        self.mcap.episode(r)
    }
    fn evaluation(&mut self, e: &crate::train::EvalEpisode) -> anyhow::Result<()> {
        self.mcap.evaluation(e)
    }
    fn trajectory(
        &mut self,
        s: TrajectorySource,
        start: [f64; 2],
        steps: &[StepRecord],
    ) -> anyhow::Result<()> {
        self.mcap.trajectory(s, start, steps)
    }
    fn log(&mut self, level: Level, message: &str) -> anyhow::Result<()> {
        self.mcap.log(level, message)
    }
}

/// How a single run ended.
enum Outcome {
    Done,
    Failed(String),
    Interrupted,
}

/// Trains, evaluates and seals one run in `dir` (emptied first).
fn execute(
    run: &PlannedRun,
    experiment: &str,
    dir: &RunDir,
    stop: &AtomicBool,
    on_episode: &(dyn Fn(&EpisodeRecord) + Sync),
) -> anyhow::Result<Outcome> {
    dir.reset()
        .with_context(|| format!("cannot prepare {}", dir.path.display()))?;
    let cfg: &Config = &run.config;
    let meta = json!({
        "id": run.id,
        "experiment": experiment,
        "variant": run.variant,
        "cell": run.cell.iter().map(|(k, v)| (k.clone(), v.clone())).collect::<serde_json::Map<_, _>>(),
        "code": code_version(),
        "config": cfg.to_value(),
    });
    write_atomic(
        &dir.file("config.json"),
        serde_json::to_string_pretty(&meta)?.as_bytes(),
    )?;
    let mcap = McapRecorder::create(&dir.file("episodes.mcap"), cfg)?;
    let mut rec = RunRecorder {
        mcap,
        episodes: Vec::with_capacity(cfg.train.episodes),
        on_episode,
    };
    rec.log(
        Level::Info,
        &format!("run {} started: {}", run.id, run.label()),
    )?;
    let trained = match train(cfg, &mut rec, stop) {
        Ok(t) => t,
        Err(TrainError::Interrupted { episode }) => {
            rec.log(Level::Warning, &format!("interrupted in episode {episode}"))?;
            rec.mcap.finish()?;
            return Ok(Outcome::Interrupted);
        }
        Err(e @ TrainError::Diverged { .. }) => {
            let reason = e.to_string();
            rec.log(Level::Error, &reason)?;
            rec.mcap.finish()?;
            write_episodes(&dir.file("episodes.parquet"), &rec.episodes)?;
            return Ok(Outcome::Failed(reason));
        }
        Err(TrainError::Record(e)) => return Err(e),
    };
    let mut actor = trained.agent.actor().clone();
    let mut evals = Vec::new();
    for &p in &cfg.eval.p {
        let opts = EvalOptions {
            p,
            episodes: cfg.eval.episodes,
            start: Start::Test,
            seed: cfg.seed,
        };
        let (episodes, report) = evaluate(&mut actor, &cfg.env, &cfg.eval, opts, Some(&mut rec))?;
        rec.log(
            Level::Info,
            &format!("evaluation p={p}: mean return {:.3}", report.return_mean),
        )?;
        evals.extend(episodes);
    }
    rec.log(Level::Info, &format!("run {} finished", run.id))?;
    write_episodes(&dir.file("episodes.parquet"), &rec.episodes)?;
    write_eval(&dir.file("eval.parquet"), &evals)?;
    save_weights(&dir.path, &trained.agent)?;
    rec.mcap.finish()?;
    dir.mark_done(&RUN_FILES)?;
    Ok(Outcome::Done)
}

/// Lines on a non-terminal: at most one every `interval`.
struct PlainProgress {
    last: Mutex<Instant>,
    interval: Duration,
}

/// Runs every planned run that is not DONE, `opts.jobs` at a time. Raise `stop` to end early:
/// runs in flight stop at their next episode and stay partial.
pub fn run_all(
    runs: &[PlannedRun],
    experiment: &str,
    opts: &RunOptions,
    stop: &AtomicBool,
) -> anyhow::Result<Summary> {
    std::fs::create_dir_all(&opts.experiment_dir)
        .with_context(|| format!("cannot create {}", opts.experiment_dir.display()))?;
    let todo: Vec<&PlannedRun> = runs
        .iter()
        .filter(|r| RunDir::new(&opts.experiment_dir, &r.id).state() != RunState::Done)
        .collect();
    let skipped = runs.len() - todo.len();
    let total_episodes: u64 = todo.iter().map(|r| r.config.train.episodes as u64).sum();

    let multi = MultiProgress::with_draw_target(if opts.progress {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let overall = multi.add(ProgressBar::new(total_episodes));
    overall.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {percent:>3}% episodes, {msg} ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    overall.set_prefix(format!(
        "{experiment}: {} runs to do, {skipped} done",
        todo.len()
    ));
    let done_runs = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let interrupted = AtomicUsize::new(0);
    let elsewhere = AtomicUsize::new(0);
    let plain = PlainProgress {
        last: Mutex::new(Instant::now()),
        interval: opts.interval,
    };
    let started = Instant::now();

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()?;
    pool.install(|| {
        todo.par_iter().with_max_len(1).for_each(|run| {
            if stop.load(Ordering::Relaxed) {
                interrupted.fetch_add(1, Ordering::Relaxed);
                return;
            }
            let dir = RunDir::new(&opts.experiment_dir, &run.id);
            // Several processes may share the results directory: one claim per run, and a
            // run that another process finished while this one waited is not redone.
            let _claim = match dir.try_claim() {
                Ok(Some(claim)) if dir.state() != RunState::Done => claim,
                Ok(_) => {
                    elsewhere.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                Err(e) => {
                    failed.fetch_add(1, Ordering::Relaxed);
                    multi.suspend(|| eprintln!("run {}: cannot claim it: {e}", run.id));
                    return;
                }
            };
            let bar = multi.add(ProgressBar::new(run.config.train.episodes as u64));
            bar.set_style(
                ProgressStyle::with_template("  {prefix:<32} ep {pos:>5}/{len} {msg}")
                    .expect("valid template"),
            );
            bar.set_prefix(run.label());
            let on_episode = |r: &EpisodeRecord| {
                bar.set_position(r.episode as u64 + 1);
                bar.set_message(format!("R {:>9.2}  R_f {:>9.2}", r.return_, r.return_final));
                overall.inc(1);
                if !opts.progress {
                    let mut last = plain.last.lock().expect("progress lock");
                    if last.elapsed() >= plain.interval {
                        *last = Instant::now();
                        let pct = 100.0 * overall.position() as f64 / total_episodes.max(1) as f64;
                        let eta = overall.eta().as_secs();
                        eprintln!(
                            "[{:>6.0} s] {pct:5.1}% episodes, ETA {}m{:02}s; {} ep {}/{} R_f {:.2}",
                            started.elapsed().as_secs_f64(),
                            eta / 60,
                            eta % 60,
                            run.label(),
                            r.episode + 1,
                            run.config.train.episodes,
                            r.return_final
                        );
                    }
                }
            };
            let result = catch_unwind(AssertUnwindSafe(|| {
                execute(run, experiment, &dir, stop, &on_episode)
            }));
            let outcome = match result {
                Ok(Ok(o)) => o,
                Ok(Err(e)) => Outcome::Failed(format!("{e:#}")),
                Err(panic) => {
                    let what = panic
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()));
                    Outcome::Failed(format!(
                        "panicked: {}",
                        what.unwrap_or_else(|| "unknown panic".into())
                    ))
                }
            };
            match outcome {
                Outcome::Done => {
                    done_runs.fetch_add(1, Ordering::Relaxed);
                }
                Outcome::Interrupted => {
                    interrupted.fetch_add(1, Ordering::Relaxed);
                }
                Outcome::Failed(reason) => {
                    failed.fetch_add(1, Ordering::Relaxed);
                    let _ = std::fs::create_dir_all(&dir.path);
                    let _ = dir.mark_failed(&reason);
                    multi
                        .suspend(|| eprintln!("run {} ({}) failed: {reason}", run.id, run.label()));
                }
            }
            overall.set_message(format!(
                "{} finished, {} failed",
                done_runs.load(Ordering::Relaxed),
                failed.load(Ordering::Relaxed)
            ));
            bar.finish_and_clear();
        })
    });
    overall.finish_and_clear();
    Ok(Summary {
        ran: done_runs.into_inner(),
        skipped,
        failed: failed.into_inner(),
        interrupted: interrupted.into_inner(),
        elsewhere: elsewhere.into_inner(),
    })
}

/// `results/<experiment>` under `results`.
pub fn experiment_dir(results: &Path, experiment: &str) -> PathBuf {
    results.join(experiment)
}
