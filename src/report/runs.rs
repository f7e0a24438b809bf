//! Finding an experiment's runs on disk and reading what they hold.

use crate::experiment::run_dir as run_file;
use std::path::{Path, PathBuf};

use anyhow::Context;
use polars::prelude::*;

use super::metrics::{per_run, row, MetricSettings, RunMetrics};
use crate::config::Config;
use crate::experiment::{RunDir, RunState};

/// One run directory of an experiment.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// Run id (directory name).
    pub id: String,
    /// Its directory.
    pub dir: PathBuf,
    /// Its state.
    pub state: RunState,
    /// The resolved config (None if config.json is missing or unreadable).
    pub config: Option<Config>,
    /// The variant name, if any.
    pub variant: Option<String>,
    /// The grid values of the run's cell (`key`, value), in the spec's order.
    pub cell: Vec<(String, serde_json::Value)>,
}

/// An experiment's name as its directory gives it (`results/table2` -> `table2`).
pub fn experiment_name(dir: &Path) -> &str {
    dir.file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("experiment")
}

/// Every run directory under `experiment_dir`, sorted by id.
pub fn discover(experiment_dir: &Path) -> anyhow::Result<Vec<RunInfo>> {
    let entries = std::fs::read_dir(experiment_dir)
        .with_context(|| format!("cannot read {}", experiment_dir.display()))?;
    let mut runs = Vec::new();
    for entry in entries {
        let path = entry?.path();
        // Hidden directories are scratch (`auvtrack verify` re-runs into `.<id>.verify`).
        let hidden = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with('.'));
        if hidden || !path.is_dir() || !path.join(run_file::CONFIG).exists() {
            continue;
        }
        let id = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        let (meta, config) = match read_meta(&path.join(run_file::CONFIG)) {
            Ok((meta, config)) => (Some(meta), Some(config)),
            Err(why) => {
                eprintln!(
                    "warning: {}: {why}; the run is left out",
                    path.join(run_file::CONFIG).display()
                );
                (None, None)
            }
        };
        let variant = meta
            .as_ref()
            .and_then(|m| m["variant"].as_str().map(str::to_string));
        let cell = meta
            .as_ref()
            .and_then(|m| m["cell"].as_object())
            .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
            .unwrap_or_default();
        let state = RunDir { path: path.clone() }.state();
        runs.push(RunInfo {
            id,
            dir: path,
            state,
            config,
            variant,
            cell,
        });
    }
    runs.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(runs)
}

/// A run's `config.json` and the config in it, or why it cannot be read.
fn read_meta(file: &Path) -> Result<(serde_json::Value, Config), String> {
    let text = std::fs::read_to_string(file).map_err(|e| format!("cannot be read ({e})"))?;
    let meta: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("is not JSON ({e})"))?;
    let config = serde_json::from_value::<Config>(meta["config"].clone())
        .map_err(|e| format!("its `config` is not a run's config ({e})"))?;
    Ok((meta, config))
}

/// Which reward a run's training returns are read in (`report.units`: `own`, `spec`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// The run's own `env.reward` reading (`return`, `return_final`).
    #[default]
    Own,
    /// SPEC §1's reward: the run's own returns under the SPEC reading, else the SPEC returns it
    /// recorded beside them (`return_spec`, `return_spec_final`, `train.spec_return`).
    Spec,
}

impl Units {
    /// The reward's name in a table's text.
    pub fn reward(self) -> &'static str {
        match self {
            Units::Own => "the runs' own reward",
            Units::Spec => "the SPEC reward",
        }
    }
}

/// Whether `run` has its training returns under the SPEC reward: a run of the SPEC reading,
/// or of another that records them (`train.spec_return`).
pub fn has_spec_returns(run: &RunInfo) -> bool {
    run.config
        .as_ref()
        .is_some_and(|c| c.env.reward.is_spec() || c.train.spec_return)
}

/// The columns of `run`'s `episodes.parquet` that hold its returns in `units`, or why it has
/// none: a run of another reading made without `train.spec_return`.
fn return_columns(run: &RunInfo, units: Units) -> anyhow::Result<(&'static str, &'static str)> {
    let own = ("return", "return_final");
    let Some(c) = run.config.as_ref() else {
        return Ok(own);
    };
    match units {
        Units::Own => Ok(own),
        Units::Spec if c.env.reward.is_spec() => Ok(own),
        Units::Spec if c.train.spec_return => Ok(("return_spec", "return_spec_final")),
        Units::Spec => anyhow::bail!(
            "run {} has no return under the SPEC reward: its env.reward is another reading and \
             it was made without train.spec_return",
            run.dir.display()
        ),
    }
}

/// A lazy scan of the finished runs' `episodes.parquet`, with `run`, `late_start` and
/// `late_end` columns (the late window of each run's own length), the returns in `units` (as
/// the columns `return` and `return_final`).
pub fn scan_episodes(
    runs: &[&RunInfo],
    s: MetricSettings,
    units: Units,
) -> anyhow::Result<LazyFrame> {
    let frames = runs
        .iter()
        .map(|r| {
            let (ret, ret_final) = return_columns(r, units)?;
            let path = PlRefPath::try_from_path(&r.dir.join(run_file::EPISODES))?;
            let (a, b) = s.late_window(r.config.as_ref().map_or(0, |c| c.train.episodes));
            Ok(LazyFrame::scan_parquet(path, ScanArgsParquet::default())?
                .select([
                    col("episode"),
                    col(ret).alias("return"),
                    col(ret_final).alias("return_final"),
                ])
                .with_columns([
                    lit(r.id.as_str()).alias("run"),
                    lit(a as u64).alias("late_start"),
                    lit(b as u64).alias("late_end"),
                ]))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    anyhow::ensure!(!frames.is_empty(), "no finished runs to report");
    Ok(concat(frames, UnionArgs::default())?)
}

/// The column `column` of each run (`return`: in `units`), in episode order, keyed by run id.
pub fn curves(
    runs: &[&RunInfo],
    column: &str,
    units: Units,
) -> anyhow::Result<Vec<(String, Vec<f64>)>> {
    let df = scan_episodes(runs, MetricSettings::default(), units)?
        .select([col("run"), col("episode"), col(column)])
        .sort(["run", "episode"], SortMultipleOptions::default())
        .collect()?;
    let run = df.column("run")?.str()?;
    let values = df.column(column)?.f64()?;
    let mut out: Vec<(String, Vec<f64>)> = Vec::new();
    for i in 0..df.height() {
        let id = run.get(i).unwrap_or_default();
        if out.last().is_none_or(|(last, _)| last != id) {
            out.push((id.to_string(), Vec::new()));
        }
        out.last_mut()
            .expect("pushed")
            .1
            .push(values.get(i).unwrap_or(f64::NAN));
    }
    Ok(out)
}

/// Per-run metrics of every finished run and of every failed one that recorded its episodes
/// (a diverged run: its curve up to the divergence), by id, the training returns read in
/// `units`.
pub fn run_metrics(
    runs: &[RunInfo],
    s: MetricSettings,
    units: Units,
) -> anyhow::Result<Vec<(String, RunMetrics)>> {
    let done: Vec<&RunInfo> = runs
        .iter()
        .filter(|r| match r.state {
            RunState::Done => true,
            RunState::Failed(_) => r.dir.join(run_file::EPISODES).exists(),
            _ => false,
        })
        .collect();
    if done.is_empty() {
        return Ok(Vec::new());
    }
    let df = per_run(scan_episodes(&done, s, units)?, s)?;
    (0..df.height()).map(|i| Ok(row(&df, i)?)).collect()
}
