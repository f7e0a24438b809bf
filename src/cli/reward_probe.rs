//! `auvtrack reward-probe`: under each reading of the reward's terms, does closing a small
//! offset from rest pay against holding it (issue 34)? Prints one Markdown table.

use std::process::ExitCode;

use clap::Args;

use super::{config_with, UsageError};
use crate::env::RewardReading;
use crate::probe::{probe, ProbeRow, ProbeSetup};

/// Arguments of `auvtrack reward-probe`.
#[derive(Debug, Args)]
pub struct RewardProbeArgs {
    /// Start offsets from the target (m, on the sway axis), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.01,0.02,0.03,0.04,0.05"
    )]
    offsets: Vec<f64>,
    /// Steps that remain in the episode (170: what is left after the paper's ~3 s settling).
    #[arg(long, default_value_t = 170)]
    steps: usize,
    /// Discount of the score: 0.99 is the learner's objective, 1 the plain sum (a return).
    #[arg(long, default_value_t = 0.99)]
    gamma: f64,
    /// Only the SPEC reading and the readings given by env.reward.* overrides, instead of all 8.
    #[arg(long)]
    only_configured: bool,
    /// Override a config key (repeatable), e.g. --set env.kappa_final=0.3.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

fn cm(x: f64) -> String {
    format!("{:.1}", x * 100.0)
}

fn mm(x: f64) -> String {
    format!("{:.1}", x * 1000.0)
}

fn row(r: &ProbeRow) -> String {
    let best = r.best_close();
    let (kp, kd, pd) = r.best_pd;
    let (ol, ols) = r.best_open_loop;
    format!(
        "| {} | {} | {:.4} | {:.4} ({} mm) | {:.4} ({} mm; kp {:.2}, kd {:.2}) | {:.4} ({} mm; {:+.3} x{}, {:+.3} x{}) | {} | {} |",
        r.reading.label().replace('|', "\\|"),
        cm(r.offset),
        r.hold.value,
        r.pd.value,
        mm(r.pd.final_offset),
        pd.value,
        mm(pd.final_offset),
        kp,
        kd,
        ols.value,
        mm(ols.final_offset),
        ol.push,
        ol.push_steps,
        ol.brake,
        ol.brake_steps,
        if r.closing_pays() { "close" } else { "hold" },
        mm(if r.closing_pays() {
            best.final_offset
        } else {
            r.hold.final_offset
        }),
    )
}

/// Runs `auvtrack reward-probe`.
pub fn run(args: RewardProbeArgs) -> anyhow::Result<ExitCode> {
    if !(args.gamma > 0.0 && args.gamma <= 1.0) {
        return Err(UsageError(format!("--gamma {}: allowed: (0, 1]", args.gamma)).into());
    }
    let cfg = config_with(&args.overrides)?;
    if args.steps == 0 || args.steps > cfg.env.steps_per_episode {
        return Err(UsageError(format!(
            "--steps {}: allowed: 1..={} (env.steps_per_episode)",
            args.steps, cfg.env.steps_per_episode
        ))
        .into());
    }
    if let Some(bad) = args
        .offsets
        .iter()
        .find(|d| !(d.is_finite() && **d != 0.0 && d.abs() <= 1.0))
    {
        return Err(UsageError(format!(
            "--offsets: {bad} is not allowed: each offset is a nonzero number of metres in [-1, 1]"
        ))
        .into());
    }
    let readings = if args.only_configured {
        let mut v = vec![RewardReading::SPEC];
        if !cfg.env.reward.is_spec() {
            v.push(cfg.env.reward);
        }
        v
    } else {
        RewardReading::all()
    };
    let setup = ProbeSetup {
        env: cfg.env.clone(),
        steps: args.steps,
        gamma: args.gamma,
        kappa: cfg.env.kappa_final,
        pd: cfg.eval.pd,
    };
    println!(
        "AUV at rest, static target at the offset on the sway axis, no sensor noise; {} steps at kappa = {}, \
         score = sum of gamma^t r_t with gamma = {} (higher is better). In brackets: |eta| at the end (mm). \
         Best PD: a log grid of (kp, kd); best open loop: push x steps, brake x steps, then coast, grid then refined.\n",
        args.steps, setup.kappa, args.gamma
    );
    println!("| reading (position, speed, action) | offset (cm) | hold | SPEC PD | best PD | best open loop | optimum | residual (mm) |");
    println!("|---|---|---|---|---|---|---|---|");
    for reading in readings {
        for &d in &args.offsets {
            println!("{}", row(&probe(&setup, reading, d)));
        }
    }
    Ok(ExitCode::SUCCESS)
}
