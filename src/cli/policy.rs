//! `auvtrack policy`: a trained run's policy field (action, Q and dQ/da at rest offsets).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::eval::run_config;
use super::UsageError;
use crate::agent::{policy_field, summarise, FieldPoint, FieldSummary};
use crate::record::{load_actor, load_critic};

/// Arguments of `auvtrack policy`.
#[derive(Debug, Args)]
pub struct PolicyArgs {
    /// A finished run directory (results/<experiment>/<run-id>).
    run: PathBuf,
    /// The grid spans offsets -EXTENT..EXTENT metres on both axes.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    extent: f64,
    /// Grid points per axis (odd, so that 0 is on the grid).
    #[arg(long, default_value_t = 9, allow_negative_numbers = true)]
    points: usize,
    /// Print one JSON object (summary and every point) instead of tables.
    #[arg(long)]
    json: bool,
}

/// Runs `auvtrack policy`.
pub fn run(args: PolicyArgs) -> anyhow::Result<ExitCode> {
    if args.points < 3 || args.points.is_multiple_of(2) || args.points > 101 {
        return Err(UsageError(format!(
            "--points {}: must be odd, between 3 and 101",
            args.points
        ))
        .into());
    }
    if !(args.extent.is_finite() && args.extent > 0.0) {
        return Err(UsageError(format!(
            "--extent {}: must be a positive number of metres",
            args.extent
        ))
        .into());
    }
    let cfg = run_config(&args.run)?;
    let unfinished = |e: crate::record::WeightsError| {
        UsageError(format!(
            "{}: {e} (is the run finished? A committed record has no critic: `auvtrack verify --keep RUN` regenerates it)",
            args.run.display()
        ))
    };
    let mut actor = load_actor(&args.run, &cfg.agent.actor_hidden).map_err(unfinished)?;
    let (critic, params) = load_critic(&args.run, &cfg.agent).map_err(unfinished)?;
    let half = (args.points / 2) as f64;
    let offsets: Vec<f64> = (0..args.points)
        .map(|i| args.extent * (i as f64 - half) / half)
        .collect();
    let points = policy_field(&mut actor, &critic, &params, &offsets);
    let summary = summarise(&points);
    if args.json {
        let v = serde_json::json!({ "run": args.run, "summary": summary, "points": points });
        println!("{}", serde_json::to_string(&v)?);
    } else {
        print!("{}", render(&offsets, &points, &summary));
    }
    Ok(ExitCode::SUCCESS)
}

fn render(offsets: &[f64], points: &[FieldPoint], s: &FieldSummary) -> String {
    let n = offsets.len();
    let mut out = String::from(
        "AUV at rest, static target at eta = (y, z); rows z, columns y (m)\n\naction (a_y, a_z)\n",
    );
    let grid = |out: &mut String, cell: &dyn Fn(&FieldPoint) -> String| {
        *out += &format!("{:>7}", "z \\ y");
        for y in offsets {
            *out += &format!(" {y:>13.2}");
        }
        out.push('\n');
        for (zi, z) in offsets.iter().enumerate().rev() {
            *out += &format!("{z:>7.2}");
            for yi in 0..n {
                *out += &format!(" {:>13}", cell(&points[yi * n + zi]));
            }
            out.push('\n');
        }
    };
    grid(&mut out, &|p| {
        format!("{:+.2},{:+.2}", p.action[0], p.action[1])
    });
    out += "\nQ(s, mu(s)) (scaled reward units; every true value is <= 0)\n";
    grid(&mut out, &|p| format!("{:+.4}", p.q));
    out += "\ndQ/da at mu(s) (where the critic pushes the actor)\n";
    grid(&mut out, &|p| {
        format!("{:+.3},{:+.3}", p.dq_da[0], p.dq_da[1])
    });
    out += &format!(
        "\nsaturated |a| >= 0.99: {:.0} % of components; towards the target (offsets >= 0.1 m): {:.0} % of axes\n",
        100.0 * s.saturated,
        100.0 * s.towards_target
    );
    out += &format!(
        "action spread (std over the grid): y {:.3}, z {:.3}; Q in [{:.4}, {:.4}], Q > 0 at {:.0} % of points\n",
        s.action_spread[0],
        s.action_spread[1],
        s.q_range[0],
        s.q_range[1],
        100.0 * s.positive_q
    );
    out
}
