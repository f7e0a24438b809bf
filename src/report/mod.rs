//! Aggregating an experiment's runs into the paper's tables and figures (polars).
//!
//! The report reads in layers; a module uses only modules of the layers below it (and, within
//! its layer, only those listed before it):
//!
//! 0. format: how a number is written in a table cell ([`format`]).
//! 1. runs, the records: [`metrics`] (per-run metrics), [`runs`] (finding runs and reading
//!    their records) and [`settings`] (`report.*`, [`ReportConfig`]).
//! 2. cells, the runs grouped: [`cells`] (cells and settings of the plan), [`controllers`]
//!    (the controller tests grouped by cell), [`paper`] (the paper's numbers by cell),
//!    [`robustness_cells`] (the robustness study's evaluations grouped by family).
//! 3. statistics: [`stats`], [`survival`], [`pairing`], [`decide`], [`comparison`].
//! 4. tables: [`table`] (one table, three renderings), [`columns`] (the columns tables share),
//!    [`table2`], [`tables34`], [`run_table`], [`distance`], [`reproduction`], [`robustness_compare`],
//!    [`robustness_gains`] and [`robustness`] (from the robustness study's evaluations, not from runs).
//! 5. figures: [`figures`], `trajectories` (figures 7 and 8), [`robustness_figures`].
//! 6. documents: [`claims`] (the statistics, with their tables and figures), [`beside`] (one
//!    report's verdicts beside another's) and this module, [`report()`]: reading the runs and
//!    writing every table and figure.

pub mod beside;
pub mod cells;
pub mod claims;
pub mod columns;
pub mod comparison;
pub mod controllers;
pub mod decide;
pub mod distance;
pub mod figures;
pub mod format;
pub mod metrics;
pub mod pairing;
pub mod paper;
pub mod reproduction;
pub mod robustness;
pub mod robustness_cells;
pub mod robustness_compare;
pub mod robustness_figures;
pub mod robustness_gains;
pub mod run_table;
pub mod runs;
pub mod settings;
pub mod stats;
pub mod survival;
pub mod table;
pub mod table2;
pub mod tables34;
mod trajectories;

use std::path::Path;

use anyhow::Context;

use crate::experiment::RunState;
use cells::cells;
use runs::{discover, run_metrics, RunInfo};
pub use settings::ReportConfig;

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
    let metrics = run_metrics(&runs, cfg.metrics(), cfg.units)?;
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
    let note = cells::readings_note(&runs, cfg.units);
    let mut md = table2::write(out, name, &cells, &lengths, &damaged, &note, cfg)?;
    let statistics = claims::write(out, &runs, &metrics, cfg).context("statistics")?;
    md += "\n";
    md += &statistics;
    figures::learning_curves(out, &runs, cfg).context("learning-curve figure")?;
    let controllers =
        tables34::report(out, &runs, cfg, &trajectories::trajectories).context("Tables 3 and 4")?;
    md = md + "\n" + &controllers;
    if cfg.distance {
        md += "\n";
        md += &distance::write(out, &runs, cfg).context("the distance to the paper")?;
    }
    if cfg.reproduction {
        md += "\n";
        md += &reproduction::write(out, &runs, &cells, cfg).context("the paper's numbers")?;
    }
    Ok(md)
}
