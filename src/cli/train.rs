//! `auvtrack train`: one run in the foreground, one line per episode.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use clap::Args;

use super::config_with;
use crate::replay::Algorithm;
use crate::train::{
    train, EpisodeRecord, Level, Recorder, StepRecord, TrainingState, TrajectorySource,
};

/// Arguments of `auvtrack train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// ddpg, per-ddpg or aerdpg.
    #[arg(long, value_parser = parse_algorithm, default_value = "ddpg")]
    algo: Algorithm,
    /// Target-motion probability.
    #[arg(long, default_value_t = 0.0)]
    p: f64,
    /// Training episodes.
    #[arg(long, default_value_t = 2000)]
    episodes: usize,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Override a config key, e.g. --set agent.batch_size=128 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

pub(crate) fn parse_algorithm(s: &str) -> Result<Algorithm, String> {
    Algorithm::ALL
        .into_iter()
        .find(|a| a.name() == s)
        .ok_or_else(|| format!("unknown algorithm `{s}`; allowed: ddpg, per-ddpg, aerdpg"))
}

/// Prints each episode and keeps the curve for the summary.
struct Printer {
    curve: Vec<EpisodeRecord>,
}

impl Recorder for Printer {
    fn episode(&mut self, r: &EpisodeRecord) -> anyhow::Result<()> {
        println!(
            "{:>5} {:>10.3} {:>10.3} {:>11.3e} {:>9.4} {:>6.3}",
            r.episode + 1,
            r.return_,
            r.return_final,
            r.critic_loss,
            r.actor_q,
            r.sampler.alpha.unwrap_or(f64::NAN)
        );
        self.curve.push(*r);
        Ok(())
    }
    fn trajectory(
        &mut self,
        _: TrajectorySource,
        _: [f64; 2],
        _: &[StepRecord],
    ) -> anyhow::Result<()> {
        Ok(())
    }
    fn log(&mut self, level: Level, message: &str) -> anyhow::Result<()> {
        eprintln!("{level:?}: {message}");
        Ok(())
    }
}

/// First 1-based episode whose trailing `window`-episode mean of `values` is >= `threshold`.
pub fn episodes_to_threshold(values: &[f64], window: usize, threshold: f64) -> Option<usize> {
    (window..=values.len()).find(|&end| {
        let w = &values[end - window..end];
        w.iter().sum::<f64>() / window as f64 >= threshold
    })
}

/// Runs `auvtrack train`.
pub fn run(args: TrainArgs) -> anyhow::Result<ExitCode> {
    let mut overrides = vec![
        format!("algorithm={}", args.algo.name()),
        format!("env.p={}", args.p),
        format!("train.episodes={}", args.episodes),
        format!("seed={}", args.seed),
    ];
    overrides.extend(args.overrides.iter().cloned());
    let cfg = config_with(&overrides)?;
    println!(
        "# {} p={} seed={} episodes={}",
        cfg.algorithm, cfg.env.p, cfg.seed, cfg.train.episodes
    );
    println!("# episode     return    R_final critic_loss    mean_Q  alpha");
    let mut printer = Printer { curve: Vec::new() };
    let started = Instant::now();
    let trained = train(
        &cfg,
        TrainingState::new(&cfg),
        &mut printer,
        &AtomicBool::new(false),
    )?;
    let secs = started.elapsed().as_secs_f64();
    let rf: Vec<f64> = printer.curve.iter().map(|r| r.return_final).collect();
    let last = &rf[rf.len().saturating_sub(10)..];
    let crossing = episodes_to_threshold(&rf, 10, -40.0);
    println!(
        "# summary: trailing-10 R_f crosses -40 at episode {}; last-10 mean R_f {:.3}; best R_f {:.3}; {} updates in {:.1} s ({:.0} updates/s)",
        crossing.map_or("never".into(), |e| e.to_string()),
        last.iter().sum::<f64>() / last.len() as f64,
        rf.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        trained.updates,
        secs,
        trained.updates as f64 / secs
    );
    Ok(ExitCode::SUCCESS)
}
