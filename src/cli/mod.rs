//! Command-line interface: one module per subcommand.

mod bench;
mod eval;
mod experiment;
mod inspect;
mod policy;
mod report;
mod reward_probe;
mod robustness;
mod submit;
mod train;
mod verify;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::config::{Config, ConfigError};

/// Deep RL for AUV target tracking (Shi et al. 2022): DDPG, PER-DDPG and AERDPG.
#[derive(Debug, Parser)]
#[command(name = "auvtrack", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Evaluate a controller (pd, zero, random, or a trained run) and print Tables 3/4 metrics.
    Eval(eval::EvalArgs),
    /// Train one run and print one line per episode.
    Train(train::TrainArgs),
    /// Measure speed: environment steps, learner updates, replay sampling, MCAP recording.
    Bench(bench::BenchArgs),
    /// List an experiment's runs, their state and the estimated time.
    Plan(experiment::PlanArgs),
    /// Run an experiment's runs in parallel, skipping those already done.
    Run(experiment::RunArgs),
    /// Aggregate an experiment directory into Tables 2-4 (md, csv, tex) and the figures.
    Report(report::ReportArgs),
    /// Print a run's MCAP channels, message counts and time span.
    Inspect(inspect::InspectArgs),
    /// Show a trained run's policy field: action, Q and dQ/da with the AUV at rest at offsets.
    Policy(policy::PolicyArgs),
    /// Submit a sweep to Slurm as a job array (one shard per task) plus a report job.
    Submit(submit::SubmitArgs),
    /// Re-run sealed runs from their config.json and byte-compare every record file.
    Verify(verify::VerifyArgs),
    /// Under each reading of the reward's terms: does closing a small offset pay against holding it?
    RewardProbe(reward_probe::RewardProbeArgs),
    /// Score the PD and every sealed run of some experiments over perturbations of the
    /// environment (currents and gusts, coefficients, speed, thrust, noise) on common episodes.
    Robustness(robustness::RobustnessArgs),
}

/// A usage error: a bad flag value or config key (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

impl From<ConfigError> for UsageError {
    fn from(e: ConfigError) -> Self {
        UsageError(format!("invalid setting {e}"))
    }
}

/// Exit code for an error: 2 for usage and configuration errors, 1 otherwise.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    if err
        .chain()
        .any(|c| c.is::<UsageError>() || c.is::<ConfigError>())
    {
        2
    } else {
        1
    }
}

/// `Ok` if a count flag is at least 1, else a usage error naming it (`--jobs 0`).
pub(crate) fn at_least_one(flag: &str, value: usize, what: &str) -> Result<(), UsageError> {
    if value == 0 {
        return Err(UsageError(format!("{flag} 0: must be at least 1 ({what})")));
    }
    Ok(())
}

/// This machine's memory in bytes (`MemTotal` of /proc/meminfo); None where unknown.
fn machine_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// `Ok` if `at_once` runs of `cfg` fit in this machine's memory (the estimate of
/// [`crate::memory::parts`]), else a usage error naming the setting that takes the most and
/// what fits: checked before anything is allocated, so a setting that cannot fit fails at once
/// instead of aborting in the allocator.
pub(crate) fn fits_in_memory(cfg: &Config, at_once: usize) -> Result<(), UsageError> {
    let Some(have) = machine_memory() else {
        return Ok(());
    };
    let parts = crate::memory::parts(cfg);
    let need = crate::memory::run_bytes(cfg).saturating_mul(at_once.max(1) as u128);
    if need <= have {
        return Ok(());
    }
    let top = parts.iter().max_by_key(|p| p.bytes).expect("four parts");
    let runs = if at_once > 1 {
        format!("{at_once} runs at once (--jobs) need")
    } else {
        "a run needs".to_string()
    };
    let mut allowed = "smaller settings, whose runs fit in memory".to_string();
    if top.key == "replay.capacity" {
        // The largest capacity that fits, by bisection (the estimate grows with it).
        let fits = |c: usize| {
            let mut probe = cfg.clone();
            probe.replay.capacity = c;
            crate::memory::run_bytes(&probe).saturating_mul(at_once.max(1) as u128) <= have
        };
        let (mut lo, mut hi) = (0usize, cfg.replay.capacity);
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if fits(mid) {
                lo = mid
            } else {
                hi = mid
            }
        }
        if lo > 0 {
            allowed = format!("at most {lo} transitions here");
        }
    }
    Err(UsageError(format!(
        "{}: {runs} about {} ({} of it for this setting), more than this machine's {} of memory; allowed: {allowed}",
        top.key,
        crate::memory::human(need),
        crate::memory::human(top.bytes.saturating_mul(at_once.max(1) as u128)),
        crate::memory::human(have)
    )))
}

/// The default config with `--set` overrides applied.
pub(crate) fn config_with(overrides: &[String]) -> Result<Config, UsageError> {
    let mut cfg = Config::default();
    cfg.apply_overrides(overrides)?;
    Ok(cfg)
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    // Linux grants AMX's tile state per process; ask before any worker thread exists.
    use crate::nn::bf16gemm::{amx_allowed_by, choose_amx, NO_AMX_VAR};
    choose_amx(amx_allowed_by(std::env::var_os(NO_AMX_VAR).as_deref()));
    match cli.command {
        Command::Eval(args) => eval::run(args),
        Command::Train(args) => train::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Plan(args) => experiment::plan(args),
        Command::Run(args) => experiment::run(args),
        Command::Report(args) => report::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Policy(args) => policy::run(args),
        Command::Submit(args) => submit::run(args),
        Command::Verify(args) => verify::run(args),
        Command::RewardProbe(args) => reward_probe::run(args),
        Command::Robustness(args) => robustness::run_command(args),
    }
}
