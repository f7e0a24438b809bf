//! Aggregating an experiment's runs into the paper's tables and figures (polars).

pub mod cells;
pub mod claims;
pub mod comparison;
pub mod controllers;
pub mod decide;
pub mod distance;
pub mod figures;
pub mod metrics;
pub mod pairing;
pub mod paper;
pub mod run_table;
pub mod runs;
pub mod stats;
pub mod survival;
pub mod table;
pub mod table2;
pub mod tables34;
mod trajectories;

use crate::experiment::run_dir as run_file;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::experiment::RunState;
use cells::cells;
use metrics::{per_run, row, MetricSettings, RunMetrics};
use runs::{discover, scan_episodes_in, RunInfo};

/// Report settings; every field is a `--set report.KEY=VALUE` key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportConfig {
    /// Bootstrap resamples per interval of a table (fewer for some: [`stats::Resamples`]).
    pub bootstrap_reps: usize,
    /// Seed of the bootstrap: with the values an interval resamples, it keys that interval's
    /// resampling stream ([`stats::bootstrap`]).
    pub bootstrap_seed: u64,
    /// Confidence of the intervals.
    pub confidence: f64,
    /// The return to reach.
    pub threshold: f64,
    /// Episodes of the trailing mean (and of the smoothing in the figure).
    pub window: usize,
    /// Where the late stage (average reward, variance, late-stage score) starts, as a fraction
    /// of each run's own length.
    pub late_from: f64,
    /// Where it ends (exclusive), as a fraction of each run's length.
    pub late_to: f64,
    /// A run that reached the threshold and whose trailing mean of R_f then falls below this
    /// in the late stage is a late collapse.
    pub collapse_below: f64,
    /// The setting every other is compared with (probability of improvement of the late-stage
    /// score, per algorithm and p): `KEY=VALUE` of a grid axis (`agent.precision=f32`,
    /// `replay.offset_b=1e-6`) or `variant=NAME`; empty: no such comparison.
    pub reference: String,
    /// Also write `distance.{md,csv,tex}`: each cell trained at p = 0 against seven of the
    /// paper's AERDPG numbers (issue 44's distance to the paper).
    pub distance: bool,
}

impl Default for ReportConfig {
    fn default() -> Self {
        // The per-run metrics' defaults are theirs, defined once.
        let m = MetricSettings::default();
        Self {
            bootstrap_reps: stats::TABLE_RESAMPLES,
            bootstrap_seed: 0,
            confidence: 0.95,
            threshold: m.threshold,
            window: m.window,
            late_from: m.late_from,
            late_to: m.late_to,
            collapse_below: m.collapse_below,
            reference: String::new(),
            distance: false,
        }
    }
}

impl ReportConfig {
    /// Resamples of an interval of this kind.
    pub fn resamples(&self, what: stats::Resamples) -> usize {
        what.count(self.bootstrap_reps)
    }

    /// The per-run metric settings of this report.
    pub fn metrics(&self) -> MetricSettings {
        MetricSettings {
            threshold: self.threshold,
            window: self.window,
            late_from: self.late_from,
            late_to: self.late_to,
            collapse_below: self.collapse_below,
        }
    }

    /// Checks the ranges, naming the key.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |c: bool, key: &str, allowed: &str| {
            if c {
                Ok(())
            } else {
                Err(format!("report.{key}: allowed: {allowed}"))
            }
        };
        ok(self.window >= 1, "window", "at least 1")?;
        ok(
            (0.0..1.0).contains(&self.confidence) && self.confidence > 0.0,
            "confidence",
            "(0, 1)",
        )?;
        ok(
            0.0 <= self.late_from && self.late_from < self.late_to && self.late_to <= 1.0,
            "late_from",
            "0 <= late_from < late_to <= 1",
        )
    }

    /// "episodes 1000..1999 of 2000" for the run lengths present.
    pub fn late_stage_text(&self, lengths: &[usize]) -> String {
        let mut lengths = lengths.to_vec();
        lengths.sort_unstable();
        lengths.dedup();
        let parts: Vec<String> = lengths
            .iter()
            .map(|&n| {
                let (a, b) = self.metrics().late_window(n);
                format!("episodes {a}..{} of {n}", b.saturating_sub(1))
            })
            .collect();
        if parts.is_empty() {
            "no runs".into()
        } else {
            parts.join(", ")
        }
    }
}

/// Per-run metrics of every finished run and of every failed one that recorded its episodes
/// (a diverged run: its curve up to the divergence), by id.
pub fn run_metrics(
    runs: &[RunInfo],
    s: MetricSettings,
) -> anyhow::Result<Vec<(String, RunMetrics)>> {
    run_metrics_in(runs, s, runs::Units::Own)
}

/// [`run_metrics`] with the training returns read in `units`.
pub fn run_metrics_in(
    runs: &[RunInfo],
    s: MetricSettings,
    units: runs::Units,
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
    let df = per_run(scan_episodes_in(&done, s, units)?, s)?;
    (0..df.height()).map(|i| Ok(row(&df, i)?)).collect()
}

/// Which runs a report covers (by config, variant or state); runs without a readable config
/// are never covered.
pub type RunSelection<'a> = &'a dyn Fn(&RunInfo) -> bool;

/// `cfg` as it can be used for the `selected` runs: an error if `report.reference` names no
/// setting of any run started in `dirs` (`reference_started` false: a typo); without the
/// reference, and a warning, if its runs have not finished yet (a sweep in progress), so that
/// the rest of the report is still written.
fn with_reference_checked(
    cfg: &ReportConfig,
    reference_started: bool,
    selected: &[RunInfo],
    dirs: &[&Path],
) -> anyhow::Result<ReportConfig> {
    let mut cfg = cfg.clone();
    if cfg.reference.is_empty() {
        return Ok(cfg);
    }
    let is_reference = |r: &&RunInfo| cells::Setting::of(r).is(&cfg.reference);
    anyhow::ensure!(
        reference_started,
        "report.reference = {:?} names no setting of the runs in {} (a grid axis KEY=VALUE or variant=NAME)",
        cfg.reference,
        dirs.iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !selected
        .iter()
        .filter(is_reference)
        .any(|r| r.state.is_sealed())
    {
        eprintln!(
            "warning: report.reference = {:?}: none of its runs has finished yet, so there is no comparison with it (over_reference*)",
            cfg.reference
        );
        cfg.reference.clear();
    }
    Ok(cfg)
}

/// Warns on stderr of each run whose record no longer matches its DONE, naming the file, and
/// returns one Markdown line per such run. They are left out of every table (not finished).
fn damaged_runs(runs: &[RunInfo]) -> Vec<String> {
    let damaged: Vec<String> = runs
        .iter()
        .filter_map(|r| match &r.state {
            RunState::Damaged(why) => {
                eprintln!(
                    "warning: run {} is damaged: {why}; it is left out (`auvtrack run` runs it again)",
                    r.dir.display()
                );
                Some(format!("- {}: {why}", r.id))
            }
            _ => None,
        })
        .collect();
    if !damaged.is_empty() {
        eprintln!("warning: {} damaged run(s) left out", damaged.len());
    }
    damaged
}

/// The runs of every directory of `dirs`, each run once and in the order of their ids (so
/// that a cell's samples, and so its bootstrap draws, do not depend on the order of the
/// directories): a run id found again in a later directory (a copied record) is the same
/// config and seed, so one copy is kept, the first sealed one (else the first), and the other
/// named on stderr.
fn discover_all(dirs: &[&Path]) -> anyhow::Result<Vec<RunInfo>> {
    let mut runs: Vec<RunInfo> = Vec::new();
    for dir in dirs {
        for r in discover(dir)? {
            let Some(kept) = runs.iter_mut().find(|k| k.id == r.id) else {
                runs.push(r);
                continue;
            };
            let keep_new = !kept.state.is_sealed() && r.state.is_sealed();
            let (used, left) = if keep_new { (&r, &*kept) } else { (&*kept, &r) };
            eprintln!(
                "warning: run {} is in two directories: {} is reported, {} left out",
                r.id,
                used.dir.display(),
                left.dir.display()
            );
            if keep_new {
                *kept = r;
            }
        }
    }
    runs.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(runs)
}

/// Reads the runs of the experiment directories `dirs` (the first names the report; the others
/// add their runs beside its own, e.g. Table 2's cells beside a study of another learner) that
/// `select` admits and writes `runs.{csv,parquet}` (every run's metrics), `table2.{md,csv,tex}`,
/// Tables 3 and 4 and the figures into `out`; returns the Markdown. A pure function of the run
/// records.
pub fn report(
    dirs: &[&Path],
    out: &Path,
    cfg: &ReportConfig,
    select: RunSelection,
) -> anyhow::Result<String> {
    cfg.validate().map_err(anyhow::Error::msg)?;
    let (experiment_dir, others) = dirs
        .split_first()
        .context("a report needs an experiment directory")?;
    let mut runs = discover_all(dirs)?;
    // Named whatever the selection (`--sealed` would hide them) and whether config.json reads.
    let damaged = damaged_runs(&runs);
    runs.retain(|r| r.config.is_some());
    let reference_started = runs
        .iter()
        .any(|r| cells::Setting::of(r).is(&cfg.reference));
    runs.retain(|r| select(r));
    let cfg = &with_reference_checked(cfg, reference_started, &runs, dirs)?;
    for (cell, keys) in cells::mixed_cells(&cells(&runs)) {
        eprintln!(
            "warning: the runs of cell {cell} differ in more than their seed ({}): an edited spec rerun into the same directory? They are pooled.",
            keys.join(", ")
        );
    }
    let metrics = run_metrics(&runs, cfg.metrics())?;
    run_table::write(out, &runs, &metrics, cfg.metrics())?;
    let cells = table2::table2_cells(&runs, &metrics, cfg);
    let mut name = runs::experiment_name(experiment_dir).to_string();
    if !others.is_empty() {
        let others: Vec<&str> = others.iter().map(|d| runs::experiment_name(d)).collect();
        name = format!("{name} with {}", others.join(", "));
    }
    let name = name.as_str();
    let lengths: Vec<usize> = runs
        .iter()
        .filter(|r| r.state == RunState::Done)
        .filter_map(|r| r.config.as_ref().map(|c| c.train.episodes))
        .collect();
    let note = cells::readings_note(&runs);
    let mut md = table2::write(out, name, &cells, &lengths, &damaged, &note, cfg)?;
    let statistics = claims::write(out, &runs, &metrics, cfg).context("statistics")?;
    md += "\n";
    md += &statistics;
    figures::learning_curves(out, &runs, cfg).context("learning-curve figure")?;
    let controllers = tables34::report(out, &runs, cfg).context("Tables 3 and 4")?;
    md = md + "\n" + &controllers;
    if cfg.distance {
        md += "\n";
        md += &distance::write(out, &runs, cfg).context("the distance to the paper")?;
    }
    Ok(md)
}
