//! `auvtrack report`: Tables 2-4 and the figures of an experiment directory.

use crate::experiment::run_dir as run_file;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;

use super::experiment::Filters;
use super::UsageError;
use crate::config::{parse_setting, set_in};
use crate::report::runs::{experiment_name, RunInfo, Units};
use crate::report::{report, ReportConfig};

/// Arguments of `auvtrack report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The experiment directory, e.g. results/table2.
    dir: PathBuf,
    /// Report the runs of another experiment directory beside this one's (repeatable), e.g.
    /// `--with results/table2 --only env.p=0.25` to set a study's cells beside Table 2's: the
    /// tables then go to DIR/subsets/with=<name>,<filters>/ (`...,units=spec/` with `--set
    /// report.units=spec`) and compare the learners cell by cell (`learners`).
    #[arg(long = "with", value_name = "DIR")]
    with: Vec<PathBuf>,
    /// Set this report's verdicts on the paper's Table 2 claims beside those of another
    /// report (that directory's `verdicts.csv`, e.g. `--beside results/table2`), claim by
    /// claim: `verdicts_beside.{md,csv,tex}`.
    #[arg(long, value_name = "DIR")]
    beside: Option<PathBuf>,
    /// Override a report key, e.g. --set report.bootstrap_reps=2000 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Report only the runs whose config has KEY=VALUE, or of a variant (variant=NAME); the
    /// tables then go to DIR/subsets/<filters>/ (repeat a key for alternatives). With `--set
    /// report.units=spec` a report goes to DIR/subsets/<filters>,units=spec/, or to
    /// DIR/subsets/units=spec/ without filters.
    #[arg(long, value_name = "KEY=VALUE")]
    only: Vec<String>,
    /// Report only the sealed runs (done or failed), as if the unfinished ones were not there:
    /// the report of what committing the records gives, while a sweep still writes beside them
    /// (one run with `--retry-failed` reruns failed runs, so they are not final there).
    #[arg(long)]
    sealed: bool,
    /// Print a short summary for a first look (what was reported, the head of Table 2, where
    /// the tables and figures are, how to open a run in Foxglove) instead of every table; the
    /// files written are the same.
    #[arg(long)]
    summary: bool,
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
    let dirs: Vec<&Path> = std::iter::once(&args.dir)
        .chain(&args.with)
        .map(PathBuf::as_path)
        .collect();
    for dir in &dirs {
        if !dir.is_dir() {
            return Err(UsageError(format!(
                "{}: not an experiment directory (run `auvtrack run SPEC` first)",
                dir.display()
            ))
            .into());
        }
    }
    let filters = Filters::parse(&args.only)?;
    if !filters.is_empty() {
        for dir in &dirs {
            let all: Vec<_> = crate::report::runs::discover(dir)?
                .into_iter()
                .filter_map(|r| r.config.map(|c| (c, r.variant)))
                .collect();
            if !all.iter().any(|(c, v)| filters.admit(c, v.as_deref())) {
                let source = dir.display().to_string();
                return Err(UsageError(filters.why_none(&all, &source)).into());
            }
        }
    }
    let with = (args.with.iter()).map(|d| format!("with={}", experiment_name(d)));
    // A reading under the SPEC reward is a report of its own, beside the runs' own.
    let units = (cfg.units == Units::Spec).then(|| "units=spec".to_string());
    let subset: Vec<String> = with.chain(args.only.iter().cloned()).chain(units).collect();
    let out = if subset.is_empty() {
        args.dir.clone()
    } else {
        let name: String = subset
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
    let mut md = report(&dirs, &out, &cfg, &select)?;
    if let Some(other) = &args.beside {
        md += &crate::report::beside::write(&out, other)?;
    }
    if args.summary {
        print!("{}", summary(&args.dir, &out, &md));
        return Ok(ExitCode::SUCCESS);
    }
    println!("{md}");
    eprintln!(
        "wrote {0}/runs.csv, table2.md, table2.csv, table2.tex (and Tables 3/4 where they apply) and {0}/figures/",
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The short screen of `--summary`: the report's first sentence, Table 2's first rows, the
/// files written, and how to open one of the runs in Foxglove.
fn summary(dir: &Path, out: &Path, md: &str) -> String {
    const ROWS: usize = 9;
    let mut s = String::new();
    let intro = md
        .lines()
        .find(|l| l.contains("finished runs in"))
        .and_then(|l| l.split(". ").next())
        .unwrap_or("no finished runs");
    s += &format!("Report of {}: {intro}.\n\n", dir.display());
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .collect();
    let shown = table.len().min(ROWS + 2);
    s += &format!(
        "Table 2 ({} of {} rows; all of it in {}):\n",
        shown.saturating_sub(2),
        table.len().saturating_sub(2),
        out.join("table2.md").display()
    );
    for line in &table[..shown] {
        s += line;
        s += "\n";
    }
    let listing = |d: &Path| -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(d)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.path().is_file())
            .filter_map(|e| e.file_name().to_str().map(str::to_string))
            .filter(|n| !n.starts_with('.') && !n.ends_with(".claim"))
            .collect();
        names.sort();
        names
    };
    s += &format!(
        "\nTables: {}/ ({})\nFigures: {}/ ({})\n",
        out.display(),
        listing(out).join(", "),
        out.join("figures").display(),
        listing(&out.join("figures")).join(", ")
    );
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join(run_file::MCAP).is_file())
        .collect();
    runs.sort();
    match runs.first() {
        Some(run) => {
            s += &format!(
                "\nEach run is a directory {}/<run-id>/ (config.json, episodes.parquet, eval.parquet, DONE).\n\
                 To watch one in Foxglove (https://app.foxglove.dev or the desktop app): Open local file -> \
                 {}, then Layouts -> Import from file -> foxglove/auvtrack-layout.json.\n\
                 `auvtrack inspect {}` lists what the file holds; `auvtrack report {}` prints every table.\n",
                dir.display(),
                run.join(run_file::MCAP).display(),
                run.display(),
                dir.display()
            );
        }
        None => {
            s += &format!(
                "\nNo run of {} has its episodes.mcap here (committed records leave it out: `auvtrack verify --keep RUN` regenerates it).\n",
                dir.display()
            );
        }
    }
    s
}
