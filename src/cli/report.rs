//! `auvtrack report`: Tables 2-4 and the figures of an experiment directory.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::experiment::Filters;
use super::UsageError;
use crate::config::{parse_setting, set_in};
use crate::report::runs::RunInfo;
use crate::report::{report, ReportConfig};

/// Arguments of `auvtrack report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The experiment directory, e.g. results/table2.
    dir: PathBuf,
    /// Override a report key, e.g. --set report.bootstrap_reps=2000 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Report only the runs whose config has KEY=VALUE, or of a variant (variant=NAME); the
    /// tables then go to DIR/subsets/<filters>/ (repeat a key for alternatives).
    #[arg(long, value_name = "KEY=VALUE")]
    only: Vec<String>,
    /// Report only the sealed runs (done or failed), as if the unfinished ones were not there:
    /// the report of what committing the records gives, while a sweep still writes beside them
    /// (one run with `--retry-failed` reruns failed runs, so they are not final there).
    #[arg(long)]
    sealed: bool,
}

/// The report settings with `report.*` overrides applied.
pub(crate) fn report_config(overrides: &[String]) -> Result<ReportConfig, UsageError> {
    let mut tree = serde_json::json!({ "report": ReportConfig::default() });
    for item in overrides {
        let (key, value) = item
            .split_once('=')
            .ok_or_else(|| UsageError(format!("--set {item}: expected KEY=VALUE")))?;
        let value = parse_setting(key.trim(), value.trim())?;
        set_in(&mut tree, key.trim(), value)
            .map_err(|e| UsageError(format!("invalid setting {e}")))?;
    }
    let cfg: ReportConfig = serde_json::from_value(tree["report"].clone())
        .map_err(|e| UsageError(format!("invalid report setting: {e}")))?;
    cfg.validate().map_err(UsageError)?;
    Ok(cfg)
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
    let filters = Filters::parse(&args.only)?;
    if !filters.is_empty() {
        let all: Vec<_> = crate::report::runs::discover(&args.dir)?
            .into_iter()
            .filter_map(|r| r.config.map(|c| (c, r.variant)))
            .collect();
        if !all.iter().any(|(c, v)| filters.admit(c, v.as_deref())) {
            let source = args.dir.display().to_string();
            return Err(UsageError(filters.why_none(&all, &source)).into());
        }
    }
    let out = if filters.is_empty() {
        args.dir.clone()
    } else {
        let name: String = args
            .only
            .join(",")
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "=.,-_".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        args.dir.join("subsets").join(name)
    };
    std::fs::create_dir_all(&out)?;
    let select = |r: &RunInfo| {
        (!args.sealed || r.state.is_sealed())
            && r.config
                .as_ref()
                .is_some_and(|c| filters.admit(c, r.variant.as_deref()))
    };
    let md = report(&args.dir, &out, &cfg, &select)?;
    println!("{md}");
    eprintln!(
        "wrote {0}/runs.csv, table2.md, table2.csv, table2.tex (and Tables 3/4 where they apply) and {0}/figures/",
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
