//! `auvtrack report`: Tables 2-4 and the figures of an experiment directory.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::UsageError;
use crate::config::{parse_value, set_in};
use crate::report::{report, ReportConfig};

/// Arguments of `auvtrack report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The experiment directory, e.g. results/table2.
    dir: PathBuf,
    /// Override a report key, e.g. --set report.bootstrap_reps=2000 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

/// The report settings with `report.*` overrides applied.
pub(crate) fn report_config(overrides: &[String]) -> Result<ReportConfig, UsageError> {
    let mut tree = serde_json::json!({ "report": ReportConfig::default() });
    for item in overrides {
        let (key, value) = item
            .split_once('=')
            .ok_or_else(|| UsageError(format!("--set {item}: expected KEY=VALUE")))?;
        set_in(&mut tree, key.trim(), parse_value(value.trim()))
            .map_err(|e| UsageError(format!("invalid setting {e}")))?;
    }
    serde_json::from_value(tree["report"].clone())
        .map_err(|e| UsageError(format!("invalid report setting: {e}")))
}

/// Runs `auvtrack report`.
pub fn run(args: ReportArgs) -> anyhow::Result<ExitCode> {
    let cfg = report_config(&args.overrides)?;
    if !args.dir.is_dir() {
        return Err(UsageError(format!(
            "{}: not an experiment directory (run `auvtrack run SPEC` first)",
            args.dir.display()
        ))
        .into());
    }
    let md = report(&args.dir, &cfg)?;
    println!("{md}");
    eprintln!(
        "wrote {0}/table2.md, table2.csv, table2.tex and {0}/figures/",
        args.dir.display()
    );
    Ok(ExitCode::SUCCESS)
}
