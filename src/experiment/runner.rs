//! Running planned runs in parallel: one run per rayon task, each single-threaded, with
//! progress, resume (DONE runs are skipped, partial ones redone) and failure isolation.

pub use super::provenance::{checkpoint_maker, code_version};
pub use super::recorded::{read_recorded, RecordedRun};
use super::run_dir as run_file;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;

use super::checkpoint::{self, checkpoint_path, CheckpointError, CheckpointRef};
use super::plan::PlannedRun;
use super::run_dir::{RunDir, RunState};
use crate::config::Config;
use crate::env::Start;
use crate::fsutil::write_atomic;
use crate::record::{save_weights, write_episodes, write_eval, McapRecorder};
use crate::train::{
    evaluate, train, EpisodeRecord, EvalOptions, Level, Recorder, StepRecord, TrainError,
    TrainingState, TrajectorySource,
};

/// The record of a finished run: the small files that the report, `policy`-free analyses,
/// `eval --controller run:` and the notebooks read, committed to version control. DONE lists
/// their hashes; a run is done when they are whole.
pub const RECORD_FILES: [&str; 4] = [
    run_file::CONFIG,
    run_file::EPISODES,
    run_file::EVAL,
    run_file::ACTOR,
];

/// The heavy files of a finished run: regenerable from the record (`auvtrack verify --keep`),
/// never committed. DONE lists their hashes too, but a run without them is still done.
pub const HEAVY_FILES: [&str; 2] = [run_file::CRITIC, run_file::MCAP];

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
    /// Stop by then: no run starts that cannot reach its next checkpoint before it, and the
    /// runs in flight checkpoint and stop when it comes.
    pub deadline: Option<Instant>,
    /// Learner updates per second of one worker, until the sweep has measured its own.
    pub updates_per_sec: f64,
    /// Run again the runs that failed before (else a recorded failure is a result).
    pub retry_failed: bool,
}

/// What a sweep did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Summary {
    /// Runs trained to the end and sealed in this call.
    pub ran: usize,
    /// Runs already DONE.
    pub skipped: usize,
    /// Runs that failed in this call (panic, divergence, I/O), with their labels.
    pub failed: Vec<String>,
    /// Runs that had failed before and were not retried.
    pub failed_before: usize,
    /// At the end: runs with a checkpoint to continue from, and runs not started at all.
    pub left: (usize, usize),
    /// Runs another process was running (or finished meanwhile).
    pub elsewhere: usize,
    /// Learner updates still to do in the runs not done (checkpoints counted).
    pub updates_left: u64,
    /// Learner updates made in this call.
    pub updates_done: u64,
}

/// Learner updates of `cfg`'s training episodes `from..to`.
pub fn updates_between(cfg: &Config, from: usize, to: usize) -> u64 {
    (cfg.updates_before(to) - cfg.updates_before(from)) as u64
}

/// Progress units of `cfg`'s training episodes `from..to`: their learner updates and one per
/// episode (what the sweep's progress bar advances by after each episode).
fn progress_between(cfg: &Config, from: usize, to: usize) -> u64 {
    updates_between(cfg, from, to) + to.saturating_sub(from) as u64
}

/// The episode a run continues from: its checkpoint's, or 0.
pub fn resume_episode(experiment_dir: &Path, id: &str) -> usize {
    checkpoint::next_episode(&checkpoint_path(experiment_dir, id)).unwrap_or(0)
}

/// The first episode count after `from` at which `cfg`'s run writes a checkpoint.
fn next_checkpoint(cfg: &Config, from: usize) -> usize {
    let (every, episodes) = (cfg.train.checkpoint_every, cfg.train.episodes);
    from.checked_div(every)
        .map_or(episodes, |k| ((k + 1) * every).min(episodes))
}

/// Seconds of work a worker needs per training episode besides its updates (environment,
/// acting, recording), measured: well under 1 % of an episode with 200 updates.
const EPISODE_OVERHEAD_SECS: f64 = 0.004;

/// Forwards to the MCAP writer, collects the curve, writes checkpoints and reports progress.
struct RunRecorder<'a> {
    run_id: &'a str,
    mcap: McapRecorder,
    episodes: Vec<EpisodeRecord>,
    checkpoint: PathBuf,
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
    fn trajectory(&mut self, s: TrajectorySource, steps: &[StepRecord]) -> anyhow::Result<()> {
        self.mcap.trajectory(s, steps)
    }
    fn log(&mut self, level: Level, message: &str) -> anyhow::Result<()> {
        self.mcap.log(level, message)
    }
    fn checkpoint(&mut self, state: &TrainingState) -> anyhow::Result<()> {
        let mcap = self
            .mcap
            .position()
            .context("a checkpoint after the MCAP file was opened")?;
        let maker = checkpoint_maker();
        let c = CheckpointRef {
            run_id: self.run_id,
            maker: &maker,
            training: state,
            episodes: &self.episodes,
            mcap: &mcap,
        };
        checkpoint::write(&self.checkpoint, &c)
            .with_context(|| format!("cannot write {}", self.checkpoint.display()))
    }
}

/// How a single run ended.
enum Outcome {
    Done,
    Failed(String),
    /// Stopped with a checkpoint, to be continued.
    Stopped,
}

/// Trains, evaluates and seals one run in `dir` (emptied first), from its checkpoint if it
/// has a valid one. Every file it writes is a pure function of the config: a run resumed from
/// a checkpoint ends byte-identical to one that never stopped.
fn execute(
    run: &PlannedRun,
    experiment: &str,
    dir: &RunDir,
    checkpoint_file: &Path,
    stop: &AtomicBool,
    on_episode: &(dyn Fn(&EpisodeRecord) + Sync),
) -> anyhow::Result<Outcome> {
    let cfg: &Config = &run.config;
    checkpoint::remove_partial_writes(checkpoint_file)?;
    let resumed = match checkpoint::read(checkpoint_file, &run.id, &checkpoint_maker()) {
        Ok(c) => c,
        Err(e @ CheckpointError::Invalid(..)) => {
            eprintln!("run {}: checkpoint not used, starting over: {e}", run.id);
            checkpoint::remove(checkpoint_file)?;
            None
        }
        // A checkpoint that cannot be read now (permissions, I/O) may be fine later: keep it.
        Err(e) => return Err(e.into()),
    };
    dir.reset()
        .with_context(|| format!("cannot prepare {}", dir.path.display()))?;
    let meta = json!({
        "id": run.id,
        "experiment": experiment,
        "variant": run.variant,
        "cell": run.cell.iter().map(|(k, v)| (k.clone(), v.clone())).collect::<serde_json::Map<_, _>>(),
        "config": cfg.recorded(),
    });
    write_atomic(
        &dir.file(run_file::CONFIG),
        serde_json::to_string_pretty(&meta)?.as_bytes(),
    )?;
    let (state, mut rec) = match resumed {
        Some(c) => (
            c.training,
            RunRecorder {
                run_id: &run.id,
                mcap: McapRecorder::resume(cfg, c.mcap),
                episodes: c.episodes,
                checkpoint: checkpoint_file.to_path_buf(),
                on_episode,
            },
        ),
        None => {
            let mut rec = RunRecorder {
                run_id: &run.id,
                mcap: McapRecorder::new(cfg),
                episodes: Vec::with_capacity(cfg.train.episodes),
                checkpoint: checkpoint_file.to_path_buf(),
                on_episode,
            };
            rec.log(
                Level::Info,
                &format!("run {} started: {}", run.id, run.label()),
            )?;
            (TrainingState::new(cfg), rec)
        }
    };
    let trained = match train(cfg, state, &mut rec, stop) {
        Ok(t) => t,
        Err(TrainError::Interrupted { .. }) => return Ok(Outcome::Stopped),
        Err(e @ TrainError::Diverged { .. }) => {
            let reason = e.to_string();
            rec.log(Level::Error, &reason)?;
            rec.mcap.open(&dir.file(run_file::MCAP))?;
            rec.mcap.finish()?;
            write_episodes(&dir.file(run_file::EPISODES), &rec.episodes)?;
            return Ok(Outcome::Failed(reason));
        }
        Err(TrainError::Record(e)) => return Err(e),
    };
    rec.mcap.open(&dir.file(run_file::MCAP))?;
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
    write_episodes(&dir.file(run_file::EPISODES), &rec.episodes)?;
    write_eval(&dir.file(run_file::EVAL), &evals)?;
    save_weights(&dir.path, &trained.agent)?;
    rec.mcap.finish()?;
    dir.mark_done(&RECORD_FILES, &HEAVY_FILES, code_version())?;
    checkpoint::remove(checkpoint_file)?;
    Ok(Outcome::Done)
}

/// Lines on a non-terminal: at most one every `interval`.
struct PlainProgress {
    last: Mutex<Instant>,
    interval: Duration,
}

/// Updates and busy seconds measured across the workers, for the deadline's estimates.
struct Throughput {
    updates: AtomicU64,
    micros: AtomicU64,
    fallback: f64,
}

impl Throughput {
    fn rate(&self) -> f64 {
        let (u, us) = (
            self.updates.load(Ordering::Relaxed),
            self.micros.load(Ordering::Relaxed),
        );
        // Trust a measurement once it covers a few thousand updates.
        if u >= 5000 && us > 0 {
            u as f64 / (us as f64 / 1e6)
        } else {
            self.fallback
        }
    }
}

/// Runs every planned run that is not DONE (nor FAILED, unless `retry_failed`), `opts.jobs`
/// at a time, each from its checkpoint if it has one. Raise `stop` (or reach the deadline)
/// to end early: runs in flight write a checkpoint at their next episode and stop.
pub fn run_all(
    runs: &[PlannedRun],
    experiment: &str,
    opts: &RunOptions,
    stop: &AtomicBool,
) -> anyhow::Result<Summary> {
    let exp_dir = &opts.experiment_dir;
    std::fs::create_dir_all(exp_dir)
        .with_context(|| format!("cannot create {}", exp_dir.display()))?;
    let mut summary = Summary::default();
    let mut todo: Vec<&PlannedRun> = Vec::new();
    for r in runs {
        match RunDir::new(exp_dir, &r.id).state() {
            RunState::Done => {
                summary.skipped += 1;
                // A run killed between sealing and removing its checkpoint.
                checkpoint::remove(&checkpoint_path(exp_dir, &r.id))?;
            }
            RunState::Failed(_) if !opts.retry_failed => summary.failed_before += 1,
            RunState::Damaged(why) => {
                eprintln!(
                    "run {}: its record is damaged ({why}); running it again from the start",
                    r.id
                );
                todo.push(r);
            }
            _ => todo.push(r),
        }
    }
    todo.sort_by_key(|r| r.config.seed);
    let total_work: u64 = todo
        .iter()
        .map(|r| {
            let from = resume_episode(exp_dir, &r.id).min(r.config.train.episodes);
            progress_between(&r.config, from, r.config.train.episodes)
        })
        .sum();

    let multi = MultiProgress::with_draw_target(if opts.progress {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let overall = multi.add(ProgressBar::new(total_work));
    overall.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {percent:>3}% of the updates, {msg} ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    overall.set_prefix(format!(
        "{experiment}: {} runs to do, {} done",
        todo.len(),
        summary.skipped
    ));
    let done_runs = AtomicUsize::new(0);
    let failed = Mutex::new(Vec::new());
    let elsewhere = AtomicUsize::new(0);
    let plain = PlainProgress {
        last: Mutex::new(Instant::now()),
        interval: opts.interval,
    };
    let throughput = Throughput {
        updates: AtomicU64::new(0),
        micros: AtomicU64::new(0),
        fallback: opts.updates_per_sec,
    };
    let started = Instant::now();
    let finished = AtomicBool::new(false);

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()?;
    /// Tells the deadline's watchdog that the workers are done, even if one panics.
    struct Finished<'a>(&'a AtomicBool);
    impl Drop for Finished<'_> {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Relaxed);
        }
    }
    std::thread::scope(|scope| {
        let _finished = Finished(&finished);
        if let Some(deadline) = opts.deadline {
            // The deadline raises the same flag as a signal.
            let finished = &finished;
            scope.spawn(move || {
                while !finished.load(Ordering::Relaxed) && !stop.load(Ordering::Relaxed) {
                    if Instant::now() >= deadline {
                        stop.store(true, Ordering::SeqCst);
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
            });
        }
        pool.install(|| {
            // One queue, taken in order by every worker: seeds outermost, so that a sweep
            // stopped part-way has covered every cell with its first seeds.
            let next = AtomicUsize::new(0);
            let take = || todo.get(next.fetch_add(1, Ordering::Relaxed)).copied();
            rayon::broadcast(|_| std::iter::from_fn(take).for_each(|run| {
                let cfg = &run.config;
                let from = resume_episode(exp_dir, &run.id);
                let fits_before_deadline = opts.deadline.is_none_or(|deadline| {
                    let to = next_checkpoint(cfg, from);
                    let secs = updates_between(cfg, from, to) as f64 / throughput.rate().max(1e-3)
                        + (to - from) as f64 * EPISODE_OVERHEAD_SECS;
                    Instant::now() + Duration::from_secs_f64(secs.min(1e9)) <= deadline
                });
                if stop.load(Ordering::Relaxed) || !fits_before_deadline {
                    return;
                }
                let dir = RunDir::new(exp_dir, &run.id);
                // Several processes may share the results directory: one claim per run, and a
                // run that another process finished while this one waited is not redone.
                let _claim = match dir.try_claim() {
                    Ok(Some(claim)) if dir.state() != RunState::Done => claim,
                    Ok(_) => {
                        elsewhere.fetch_add(1, Ordering::Relaxed);
                        return;
                    }
                    Err(e) => {
                        failed.lock().expect("lock").push(run.label());
                        multi.suspend(|| eprintln!("run {}: cannot claim it: {e}", run.id));
                        return;
                    }
                };
                let bar = multi.add(ProgressBar::new(cfg.train.episodes as u64));
                bar.set_style(
                    ProgressStyle::with_template("  {prefix:<32} ep {pos:>5}/{len} {msg}")
                        .expect("valid template"),
                );
                bar.set_prefix(run.label());
                bar.set_position(from as u64);
                let run_started = Mutex::new(Instant::now());
                let first_episode_seen = AtomicBool::new(false);
                let on_episode = |r: &EpisodeRecord| {
                    if !first_episode_seen.swap(true, Ordering::Relaxed) && r.episode < from {
                        // The checkpoint counted in the total was not used: that work is redone.
                        overall.inc_length(progress_between(cfg, r.episode, from));
                    }
                    bar.set_position(r.episode as u64 + 1);
                    bar.set_message(format!("R {:>9.2}  R_f {:>9.2}", r.return_, r.return_final));
                    overall.inc(r.updates as u64 + 1);
                    if r.updates > 0 {
                        let mut since = run_started.lock().expect("lock");
                        throughput.updates.fetch_add(r.updates as u64, Ordering::Relaxed);
                        throughput
                            .micros
                            .fetch_add(since.elapsed().as_micros() as u64, Ordering::Relaxed);
                        *since = Instant::now();
                    } else {
                        *run_started.lock().expect("lock") = Instant::now();
                    }
                    if !opts.progress {
                        let mut last = plain.last.lock().expect("progress lock");
                        if last.elapsed() >= plain.interval {
                            *last = Instant::now();
                            let pct =
                                100.0 * overall.position() as f64
                                    / overall.length().unwrap_or(total_work).max(1) as f64;
                            let eta = overall.eta().as_secs();
                            eprintln!(
                                "[{:>6.0} s] {pct:5.1}% of the updates, ETA {}m{:02}s; {} ep {}/{} R_f {:.2}",
                                started.elapsed().as_secs_f64(),
                                eta / 60,
                                eta % 60,
                                run.label(),
                                r.episode + 1,
                                cfg.train.episodes,
                                r.return_final
                            );
                        }
                    }
                };
                let checkpoint_file = checkpoint_path(exp_dir, &run.id);
                let result = catch_unwind(AssertUnwindSafe(|| {
                    execute(run, experiment, &dir, &checkpoint_file, stop, &on_episode)
                }));
                let outcome = match result {
                    Ok(Ok(o)) => o,
                    // I/O and the like: not a result of the run's config, so no FAILED
                    // marker; the run stays unfinished (its checkpoint kept) for the next call.
                    Ok(Err(e)) => {
                        failed.lock().expect("lock").push(run.label());
                        multi.suspend(|| {
                            eprintln!("run {} ({}) stopped by an error: {e:#}", run.id, run.label())
                        });
                        bar.finish_and_clear();
                        return;
                    }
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
                    // Counted at the end, from the checkpoint on disk.
                    Outcome::Stopped => {}
                    Outcome::Failed(reason) => {
                        failed.lock().expect("lock").push(run.label());
                        let _ = std::fs::create_dir_all(&dir.path);
                        // The marker first, then the checkpoint goes: a kill between the two
                        // leaves a failed run, not one to redo from scratch.
                        if dir.mark_failed(&reason).is_ok() {
                            let _ = checkpoint::remove(&checkpoint_file);
                        }
                        multi.suspend(|| {
                            eprintln!("run {} ({}) failed: {reason}", run.id, run.label())
                        });
                    }
                }
                overall.set_message(format!(
                    "{} finished, {} failed",
                    done_runs.load(Ordering::Relaxed),
                    failed.lock().expect("lock").len()
                ));
                bar.finish_and_clear();
            }))
        });
    });
    overall.finish_and_clear();
    summary.ran = done_runs.into_inner();
    summary.failed = failed.into_inner().expect("lock");
    summary.elsewhere = elsewhere.into_inner();
    summary.updates_done = throughput.updates.into_inner();
    // What is left, from disk (each run's state hashes its record once).
    for r in runs {
        let state = RunDir::new(exp_dir, &r.id).state();
        let from = resume_episode(exp_dir, &r.id);
        let unfinished = !matches!(state, RunState::Done | RunState::Failed(_));
        if unfinished && from > 0 {
            summary.left.0 += 1;
        } else if unfinished {
            summary.left.1 += 1;
        }
        if unfinished || (matches!(state, RunState::Failed(_)) && opts.retry_failed) {
            summary.updates_left += updates_between(&r.config, from, r.config.train.episodes);
        }
    }
    Ok(summary)
}

/// `results/<experiment>` under `results`.
pub fn experiment_dir(results: &Path, experiment: &str) -> PathBuf {
    results.join(experiment)
}

/// Runs `recorded` from scratch into `dir`, exactly as a sweep would (no checkpoint kept).
pub fn run_into(recorded: &RecordedRun, dir: &RunDir) -> anyhow::Result<()> {
    let checkpoint_file = dir.path.with_extension("checkpoint");
    // From scratch: never from what an earlier, interrupted call left.
    checkpoint::remove(&checkpoint_file)?;
    let never = AtomicBool::new(false);
    let quiet = |_: &EpisodeRecord| {};
    match execute(
        &recorded.run,
        &recorded.experiment,
        dir,
        &checkpoint_file,
        &never,
        &quiet,
    )? {
        Outcome::Done => Ok(()),
        Outcome::Failed(reason) => anyhow::bail!("the run failed: {reason}"),
        Outcome::Stopped => anyhow::bail!("the run stopped"),
    }
}
