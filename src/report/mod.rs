//! Aggregating an experiment's runs into the paper's tables and figures (polars).

pub mod cells;
pub mod claims;
pub mod comparison;
pub mod controllers;
pub mod decide;
pub mod figures;
pub mod metrics;
pub mod pairing;
pub mod paper;
pub mod run_table;
pub mod runs;
pub mod stats;
pub mod survival;
pub mod table;

use crate::experiment::run_dir as run_file;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::experiment::RunState;
use crate::replay::Algorithm;
use crate::rng::RunRng;
use cells::{cells, CellColumns, CellKey};
use metrics::{per_run, row, MetricSettings, RunMetrics};
use runs::{discover, scan_episodes, RunInfo};
use table::{pretty, raw, Table};

/// Report settings; every field is a `--set report.KEY=VALUE` key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportConfig {
    /// Bootstrap resamples per interval of a table (fewer for some: [`stats::Resamples`]).
    pub bootstrap_reps: usize,
    /// Seed of the bootstrap.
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

/// Mean, bootstrap interval and IQM of one metric across a cell's seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aggregate {
    /// Values aggregated.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Lower bound of the interval of the mean.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Interquartile mean.
    pub iqm: f64,
}

impl Aggregate {
    fn of(values: &[f64], cfg: &ReportConfig, rng: &mut RunRng) -> Self {
        let reps = cfg.resamples(stats::Resamples::Table);
        let (lo, hi) = stats::bootstrap_ci(values, stats::mean, reps, cfg.confidence, rng);
        Self {
            n: values.len(),
            mean: stats::mean(values),
            lo,
            hi,
            iqm: stats::iqm(values),
        }
    }

    fn pretty(&self, digits: usize) -> String {
        if self.n == 0 {
            return "n/a".into();
        }
        format!(
            "{} [{}, {}]",
            pretty(Some(self.mean), digits),
            pretty(Some(self.lo), digits),
            pretty(Some(self.hi), digits)
        )
    }
}

/// One cell of Table 2: a point of the plan (setting, algorithm, p) with its seeds.
#[derive(Debug, Clone)]
pub struct Cell {
    /// The plan's point.
    pub key: CellKey,
    /// Algorithm.
    pub algorithm: Algorithm,
    /// Target-motion probability.
    pub p: f64,
    /// Finished runs.
    pub done: usize,
    /// Failed runs, with their seeds and reasons.
    pub failed: Vec<(u64, String)>,
    /// Started but unfinished runs, and damaged ones (a record file no longer matches DONE).
    pub partial: usize,
    /// Average reward.
    pub average_reward: Aggregate,
    /// Reward variance.
    pub reward_variance: Aggregate,
    /// Episodes to the threshold (over the runs that reached it).
    pub episodes: Aggregate,
    /// Episodes to the threshold, single raw episode (over the runs that reached it).
    pub episodes_raw: Aggregate,
}

/// Per-run metrics of every finished run and of every failed one that recorded its episodes
/// (a diverged run: its curve up to the divergence), by id.
pub fn run_metrics(
    runs: &[RunInfo],
    s: MetricSettings,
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
    let df = per_run(scan_episodes(&done, s)?, s)?;
    (0..df.height()).map(|i| Ok(row(&df, i)?)).collect()
}

/// Table 2 cells of the experiment's runs.
pub fn table2_cells(
    runs: &[RunInfo],
    metrics: &[(String, RunMetrics)],
    cfg: &ReportConfig,
) -> Vec<Cell> {
    let mut rng: RunRng = rand::SeedableRng::seed_from_u64(cfg.bootstrap_seed);
    let mut out = Vec::new();
    for (key, members) in cells(runs) {
        // Table 2 is over the finished runs; failed ones are counted and listed beside.
        let m: Vec<&RunMetrics> = members
            .iter()
            .filter(|r| r.state == RunState::Done)
            .filter_map(|r| metrics.iter().find(|(id, _)| *id == r.id).map(|(_, m)| m))
            .collect();
        let col =
            |f: fn(&RunMetrics) -> Option<f64>| m.iter().filter_map(|x| f(x)).collect::<Vec<f64>>();
        let count = |pred: fn(&RunState) -> bool| members.iter().filter(|r| pred(&r.state)).count();
        let config = members[0].config.as_ref().expect("keyed runs have configs");
        let failed = members
            .iter()
            .filter_map(|r| match &r.state {
                RunState::Failed(why) => {
                    Some((r.config.as_ref().map_or(0, |c| c.seed), why.clone()))
                }
                _ => None,
            })
            .collect();
        out.push(Cell {
            algorithm: config.algorithm,
            p: config.env.p,
            done: count(|s| *s == RunState::Done),
            failed,
            partial: count(|s| {
                matches!(
                    s,
                    RunState::Partial | RunState::Damaged(_) | RunState::Pending
                )
            }),
            average_reward: Aggregate::of(&col(|x| Some(x.average_reward)), cfg, &mut rng),
            reward_variance: Aggregate::of(&col(|x| Some(x.reward_variance)), cfg, &mut rng),
            episodes: Aggregate::of(
                &col(|x| x.episodes_to_threshold.map(|e| e as f64)),
                cfg,
                &mut rng,
            ),
            episodes_raw: Aggregate::of(
                &col(|x| x.episodes_to_threshold_raw.map(|e| e as f64)),
                cfg,
                &mut rng,
            ),
            key,
        });
    }
    out
}

/// Table 2 as a [`Table`].
pub fn table2(cells: &[Cell], cfg: &ReportConfig) -> Table {
    let keys: Vec<&CellKey> = cells.iter().map(|c| &c.key).collect();
    let columns = CellColumns::of(&keys, true);
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut t = Table {
        headers: columns.headers(),
        csv_headers: columns.csv_headers(),
        ..Table::default()
    };
    t.headers.extend([
        "seeds (done/failed/unfinished)".to_string(),
        format!("average reward, mean [{pct} CI]"),
        "IQM".into(),
        "paper".into(),
        format!("reward variance, mean [{pct} CI]"),
        "paper".into(),
        format!(
            "episodes to {} (trailing {} R_f), mean [{pct} CI]",
            cfg.threshold, cfg.window
        ),
        "reached".into(),
        "paper".into(),
        format!("episodes to {} (single raw R)", cfg.threshold),
    ]);
    t.csv_headers.extend(
        [
            "seeds_done",
            "seeds_failed",
            "seeds_unfinished",
            "average_reward_mean",
            "average_reward_ci_low",
            "average_reward_ci_high",
            "average_reward_iqm",
            "paper_average_reward",
            "reward_variance_mean",
            "reward_variance_ci_low",
            "reward_variance_ci_high",
            "reward_variance_iqm",
            "paper_reward_variance",
            "episodes_mean",
            "episodes_ci_low",
            "episodes_ci_high",
            "episodes_iqm",
            "episodes_reached",
            "paper_episodes",
            "episodes_raw_mean",
            "episodes_raw_ci_low",
            "episodes_raw_ci_high",
            "episodes_raw_reached",
        ]
        .map(String::from),
    );
    for c in cells {
        let paper = paper::table2(c.algorithm, c.p);
        let flag = if c.failed.len() + c.partial > 0 {
            " (!)"
        } else {
            ""
        };
        let mut row = columns.pretty(&c.key, c.p);
        row.extend([
            format!("{}/{}/{}{flag}", c.done, c.failed.len(), c.partial),
            c.average_reward.pretty(2),
            pretty(Some(c.average_reward.iqm), 2),
            pretty(paper.map(|p| p.0), 2),
            c.reward_variance.pretty(1),
            pretty(paper.map(|p| p.1), 1),
            c.episodes.pretty(0),
            format!("{}/{}", c.episodes.n, c.done),
            pretty(paper.map(|p| p.2), 0),
            if c.episodes_raw.n == 0 {
                "n/a".into()
            } else {
                format!(
                    "{} ({}/{})",
                    pretty(Some(c.episodes_raw.mean), 0),
                    c.episodes_raw.n,
                    c.done
                )
            },
        ]);
        t.pretty.push(row);
        let a = |x: &Aggregate| {
            [
                raw(Some(x.mean)),
                raw(Some(x.lo)),
                raw(Some(x.hi)),
                raw(Some(x.iqm)),
            ]
        };
        let mut r = columns.raw(&c.key, c.p);
        r.extend([c.done, c.failed.len(), c.partial].map(|v| v.to_string()));
        r.extend(a(&c.average_reward));
        r.push(raw(paper.map(|p| p.0)));
        r.extend(a(&c.reward_variance));
        r.push(raw(paper.map(|p| p.1)));
        r.extend(a(&c.episodes));
        r.push(c.episodes.n.to_string());
        r.push(raw(paper.map(|p| p.2)));
        r.extend(a(&c.episodes_raw).into_iter().take(3));
        r.push(c.episodes_raw.n.to_string());
        t.raw.push(r);
    }
    t
}

/// Which runs a report covers (by config, variant or state); runs without a readable config
/// are never covered.
pub type RunSelection<'a> = &'a dyn Fn(&RunInfo) -> bool;

/// `cfg` as it can be used for the `selected` runs: an error if `report.reference` names no
/// setting of any run started in `dir` (`reference_started` false: a typo); without the
/// reference, and a warning, if its runs have not finished yet (a sweep in progress), so that
/// the rest of the report is still written.
fn with_reference_checked(
    cfg: &ReportConfig,
    reference_started: bool,
    selected: &[RunInfo],
    dir: &Path,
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
        dir.display()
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

/// Reads the runs of `experiment_dir` that `select` admits and writes `runs.{csv,parquet}`
/// (every run's metrics), `table2.{md,csv,tex}`, Tables 3 and 4 and the figures into `out`;
/// returns the Markdown. A pure function of the run records.
pub fn report(
    experiment_dir: &Path,
    out: &Path,
    cfg: &ReportConfig,
    select: RunSelection,
) -> anyhow::Result<String> {
    cfg.validate().map_err(anyhow::Error::msg)?;
    let mut runs = discover(experiment_dir)?;
    // Named whatever the selection (`--sealed` would hide them) and whether config.json reads.
    let damaged = damaged_runs(&runs);
    runs.retain(|r| r.config.is_some());
    let reference_started = runs
        .iter()
        .any(|r| cells::Setting::of(r).is(&cfg.reference));
    runs.retain(|r| select(r));
    let cfg = &with_reference_checked(cfg, reference_started, &runs, experiment_dir)?;
    for (cell, keys) in cells::mixed_cells(&cells(&runs)) {
        eprintln!(
            "warning: the runs of cell {cell} differ in more than their seed ({}): an edited spec rerun into the same directory? They are pooled.",
            keys.join(", ")
        );
    }
    let metrics = run_metrics(&runs, cfg.metrics())?;
    run_table::write(out, &runs, &metrics, cfg.metrics())?;
    let cells = table2_cells(&runs, &metrics, cfg);
    let mut t = table2(&cells, cfg);
    let name = experiment_dir
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("experiment");
    let total: usize = cells.iter().map(|c| c.done).sum();
    let lengths: Vec<usize> = runs
        .iter()
        .filter(|r| r.state == RunState::Done)
        .filter_map(|r| r.config.as_ref().map(|c| c.train.episodes))
        .collect();
    let intro = format!(
        "# Table 2: {name}\n\n{} finished runs in {} cells. Average reward and variance of the raw return over the late stage \
         ({}; 0-based); episodes to {} from the trailing {}-episode mean of R_f (fewer episodes at the start of a run), and from a single raw \
         episode (1-based, over the runs that reached it). Across seeds: mean with a {:.0} % percentile-bootstrap interval ({} resamples) \
         and the IQM. (!) marks cells with failed or unfinished runs.\n\n",
        total,
        cells.len(),
        cfg.late_stage_text(&lengths),
        cfg.threshold,
        cfg.window,
        cfg.confidence * 100.0,
        cfg.resamples(stats::Resamples::Table)
    );
    let failures: Vec<String> = cells
        .iter()
        .flat_map(|c| {
            c.failed
                .iter()
                .map(move |(seed, why)| format!("- {} p={} seed {seed}: {why}", c.key.label(), c.p))
        })
        .collect();
    if !failures.is_empty() {
        t.notes = format!(
            "\nFailed runs (results, not retried):\n\n{}\n",
            failures.join("\n")
        );
    }
    if !damaged.is_empty() {
        t.notes += &format!(
            "\nDamaged runs (left out: a record file differs from its DONE; `auvtrack run` runs them again):\n\n{}\n",
            damaged.join("\n")
        );
    }
    let mut md = t.write_all(out, "table2", &intro, &format!("Table 2 ({name})"))?;
    let statistics = claims::write(out, &runs, &metrics, cfg).context("statistics")?;
    md += "\n";
    md += &statistics;
    figures::learning_curves(out, &runs, cfg).context("learning-curve figure")?;
    let controllers = controllers::report(out, &runs, cfg).context("Tables 3 and 4")?;
    Ok(md + "\n" + &controllers)
}
