//! `auvtrack train`: one run in the foreground, one line per episode.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use clap::Args;

use super::config_with;
use crate::replay::Algorithm;
use crate::report::metrics::of_curve;
use crate::report::ReportConfig;
use crate::train::{
    train, EpisodeRecord, Level, Recorder, StepRecord, TrainingState, TrajectorySource,
};

/// Arguments of `auvtrack train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// The sampler: ddpg (uniform), per-ddpg, aerdpg or lap (with `--set agent.learner=td3`, TD3 under it).
    #[arg(long, value_parser = parse_algorithm, default_value = "ddpg")]
    algo: Algorithm,
    /// Target-motion probability.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    p: f64,
    /// Training episodes.
    #[arg(long, default_value_t = 2000, allow_negative_numbers = true)]
    episodes: usize,
    /// Run seed.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    seed: u64,
    /// Override a config key, e.g. --set agent.batch_size=128 (repeatable). Learning starts
    /// when the replay buffer is full (SPEC §2: replay.capacity steps, which it follows) unless
    /// train.learning_starts is set.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

pub(crate) fn parse_algorithm(s: &str) -> Result<Algorithm, String> {
    Algorithm::parse(s)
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
    fn trajectory(&mut self, _: TrajectorySource, _: &[StepRecord]) -> anyhow::Result<()> {
        Ok(())
    }
    fn log(&mut self, level: Level, message: &str) -> anyhow::Result<()> {
        eprintln!("{level:?}: {message}");
        Ok(())
    }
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
    super::fits_in_memory(&cfg, 1)?;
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
    let r: Vec<f64> = printer.curve.iter().map(|r| r.return_).collect();
    let rf: Vec<f64> = printer.curve.iter().map(|r| r.return_final).collect();
    // The report's definitions, at the report's defaults.
    let s = ReportConfig::default().metrics();
    let m = of_curve(&r, &rf, s)?;
    let (a, b) = s.late_window(rf.len());
    println!(
        "# summary: episodes to {} (trailing {} R_f) {}; late-stage (episodes {a}..{}) median R_f {:.3}, average reward {:.3}; best R_f {:.3}; {} updates in {:.1} s ({:.0} updates/s)",
        s.threshold,
        s.window,
        m.episodes_to_threshold.map_or("never".into(), |e| e.to_string()),
        b.saturating_sub(1),
        m.late_median,
        m.average_reward,
        rf.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        trained.updates,
        secs,
        trained.updates as f64 / secs
    );
    Ok(ExitCode::SUCCESS)
}
