//! `auvtrack eval`: a controller's returns and Tables 3/4 metrics.

use std::process::ExitCode;

use clap::Args;

use super::{config_with, UsageError};
use crate::env::{Policy, RandomPolicy, Start, ZeroPolicy};

/// `--start`: the spellings of [`Start`], listed by clap.
fn start_parser() -> impl clap::builder::TypedValueParser<Value = Start> {
    use clap::builder::{PossibleValuesParser, TypedValueParser};
    use strum::VariantNames;
    PossibleValuesParser::new(Start::VARIANTS).map(|s| {
        s.parse::<Start>()
            .expect("clap admits only Start's spellings")
    })
}
use crate::train::{evaluate, ControllerReport, EvalOptions};

/// Arguments of `auvtrack eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// pd, zero, random, or run:RESULTS_DIR/RUN_ID for a trained actor.
    #[arg(long, default_value = "pd")]
    controller: String,
    /// Target-motion probability.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    p: f64,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    episodes: usize,
    /// Seed of the evaluation streams.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    seed: u64,
    /// Episode start: the fixed test start or random training starts.
    #[arg(long, default_value = "test", value_parser = start_parser())]
    start: Start,
    /// Override a config key, e.g. --set env.sigma_obs=0 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// The config of a trained run (`RESULTS_DIR/RUN_ID`) from its config.json.
pub(super) fn run_config(dir: &std::path::Path) -> Result<crate::config::Config, UsageError> {
    crate::experiment::runner::read_recorded(dir)
        .map(|r| r.run.config)
        .map_err(|e| {
            UsageError(format!(
                "{}: {e:#} (is this a run directory?)",
                dir.display()
            ))
        })
}

fn controller(name: &str, cfg: &crate::config::Config) -> Result<Box<dyn Policy>, UsageError> {
    if let Some(dir) = name.strip_prefix("run:") {
        let dir = std::path::Path::new(dir);
        let actor = crate::record::load_actor(dir, &cfg.agent.actor_hidden)
            .map_err(|e| UsageError(format!("--controller {name}: {e} (is the run finished?)")))?;
        return Ok(Box::new(actor));
    }
    match name {
        "pd" => Ok(Box::new(cfg.pd())),
        "zero" => Ok(Box::new(ZeroPolicy)),
        "random" => Ok(Box::new(RandomPolicy)),
        other => Err(UsageError(format!(
            "--controller {other}: unknown controller; allowed: pd, zero, random, run:RESULTS_DIR/RUN_ID"
        ))),
    }
}

/// Runs `auvtrack eval`.
pub fn run(args: EvalArgs) -> anyhow::Result<ExitCode> {
    super::at_least_one("--episodes", args.episodes, "evaluation episodes")?;
    let mut overrides = vec![format!("env.p={}", args.p)];
    overrides.extend(args.overrides.iter().cloned());
    // A trained run is evaluated in the environment it was trained in (its own constants).
    let cfg = match args.controller.strip_prefix("run:") {
        Some(dir) => {
            let mut cfg = run_config(std::path::Path::new(dir))?;
            cfg.apply_overrides(&overrides)?;
            cfg
        }
        None => config_with(&overrides)?,
    };
    let mut policy = controller(&args.controller, &cfg)?;
    let start = args.start;
    let opts = EvalOptions {
        p: cfg.env.p,
        episodes: args.episodes,
        start,
        seed: args.seed,
    };
    let (_, report) = evaluate(policy.as_mut(), &cfg.env, &cfg.eval, opts, None)?;
    if args.json {
        let mut v = serde_json::to_value(&report)?;
        v["controller"] = args.controller.clone().into();
        v["start"] = format!("{:?}", args.start).to_lowercase().into();
        v["seed"] = args.seed.into();
        println!("{}", serde_json::to_string(&v)?);
    } else {
        print!("{}", render(&args.controller, &report));
    }
    Ok(ExitCode::SUCCESS)
}

fn render(name: &str, r: &ControllerReport) -> String {
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.4}"));
    let range = |v: [Option<f64>; 2]| format!("[{}, {}]", f(v[0]), f(v[1]));
    let mut s = format!(
        "controller {name}, p = {}, {} episodes (returns at kappa_final)\n",
        r.p, r.episodes
    );
    s += &format!(
        "return      mean {:.4}  std {:.4}  min {:.4}  max {:.4}\n",
        r.return_mean, r.return_std, r.return_min, r.return_max
    );
    s += "Table 3              sway (y)    heave (z)\n";
    s += &format!(
        "settling time (s)    {:<11} {}\n",
        f(r.settling_time_y),
        f(r.settling_time_z)
    );
    s += &format!(
        "settled share        {:<11.2} {:.2}\n",
        r.settled_fraction_y, r.settled_fraction_z
    );
    s += &format!(
        "overshoot (m)        {:<11} {}\n",
        f(r.overshoot_y),
        f(r.overshoot_z)
    );
    s += &format!(
        "steady-state err (m) {:<11} {}\n",
        f(r.steady_state_error_y),
        f(r.steady_state_error_z)
    );
    s += "Table 4 (samples window; mean over episodes [p10, p90])\n";
    s += &format!(
        "mean |y| (m)         {} {}\n",
        f(r.mean_abs_y),
        range(r.mean_abs_y_p10_p90)
    );
    s += &format!(
        "mean |z| (m)         {} {}\n",
        f(r.mean_abs_z),
        range(r.mean_abs_z_p10_p90)
    );
    s += &format!(
        "msd y (m^2)          {} {}\n",
        f(r.msd_y),
        range(r.msd_y_p10_p90)
    );
    s += &format!(
        "msd z (m^2)          {} {}\n",
        f(r.msd_z),
        range(r.msd_z_p10_p90)
    );
    s
}
