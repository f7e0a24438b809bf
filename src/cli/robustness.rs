//! `auvtrack robustness`: score the PD and every sealed run of some experiments over the
//! perturbations of a robustness spec (issue 46).

use std::path::PathBuf;
use std::process::ExitCode;

use super::UsageError;
use crate::robustness::{run, RobustnessSpec};

/// Arguments of `auvtrack robustness`.
#[derive(Debug, clap::Args)]
pub struct RobustnessArgs {
    /// The robustness spec (TOML, e.g. experiments/robustness.toml).
    spec: PathBuf,
    /// The results directory: the controllers' experiments are under it, and the evaluations
    /// go to RESULTS/<robustness.name>/.
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// Controllers scored at once.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
}

/// Runs `auvtrack robustness`.
pub fn run_command(args: RobustnessArgs) -> anyhow::Result<ExitCode> {
    super::at_least_one("--jobs", args.jobs, "controllers scored at once")?;
    let spec = RobustnessSpec::load(&args.spec).map_err(|e| UsageError(format!("{e:#}")))?;
    let outcome = run(&spec, &args.results, args.jobs)?;
    let out = args.results.join(&spec.robustness.name);
    let cfg = crate::report::ReportConfig::default();
    let (axes, cells) = crate::report::robustness::read(&out.join("evaluations.parquet"))?;
    crate::report::robustness::write(&out, &axes, &cells, &cfg)?;
    crate::report::robustness_figures::write(&out, &axes, &cells, &cfg)?;
    println!(
        "{}: {} controllers scored, {} already there -> {} (tables: robustness.md)",
        spec.robustness.name,
        outcome.scored,
        outcome.skipped,
        args.results
            .join(&spec.robustness.name)
            .join("evaluations.parquet")
            .display()
    );
    Ok(ExitCode::SUCCESS)
}
