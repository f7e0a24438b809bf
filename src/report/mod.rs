//! Aggregating an experiment's runs into the paper's tables and figures (polars).

pub mod controllers;
pub mod figures;
pub mod metrics;
pub mod paper;
pub mod runs;
pub mod stats;
pub mod table;

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::experiment::RunState;
use crate::replay::Algorithm;
use crate::rng::RunRng;
use metrics::{per_run, row, MetricSettings, RunMetrics};
use runs::{discover, scan_episodes, RunInfo};
use table::{pretty, raw, Table};

/// Report settings; every field is a `--set report.KEY=VALUE` key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportConfig {
    /// Bootstrap resamples per interval.
    pub bootstrap_reps: usize,
    /// Seed of the bootstrap.
    pub bootstrap_seed: u64,
    /// Confidence of the intervals.
    pub confidence: f64,
    /// The return to reach.
    pub threshold: f64,
    /// Episodes of the trailing mean (and of the smoothing in the figure).
    pub window: usize,
}

impl Default for ReportConfig {
    fn default() -> Self {
        Self {
            bootstrap_reps: 10_000,
            bootstrap_seed: 0,
            confidence: 0.95,
            threshold: -40.0,
            window: 10,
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
        let (lo, hi) =
            stats::bootstrap_ci(values, stats::mean, cfg.bootstrap_reps, cfg.confidence, rng);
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

/// One (variant, algorithm, p) cell of Table 2.
#[derive(Debug, Clone)]
pub struct Cell {
    /// Variant name, if the experiment has variants.
    pub variant: Option<String>,
    /// Algorithm.
    pub algorithm: Algorithm,
    /// Target-motion probability.
    pub p: f64,
    /// Finished runs.
    pub done: usize,
    /// Failed runs.
    pub failed: usize,
    /// Started but unfinished runs.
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

/// Groups runs by cell, in a stable order.
fn cell_key(r: &RunInfo) -> Option<(Option<String>, usize, u64)> {
    let c = r.config.as_ref()?;
    let algo = Algorithm::ALL.iter().position(|a| *a == c.algorithm)?;
    Some((r.variant.clone(), algo, c.env.p.to_bits()))
}

/// Per-run metrics of every finished run, by id.
pub fn run_metrics(
    runs: &[RunInfo],
    s: MetricSettings,
) -> anyhow::Result<Vec<(String, RunMetrics)>> {
    let done: Vec<&RunInfo> = runs.iter().filter(|r| r.state == RunState::Done).collect();
    let df = per_run(scan_episodes(&done)?, s)?;
    (0..df.height()).map(|i| Ok(row(&df, i)?)).collect()
}

/// Table 2 cells of the experiment in `experiment_dir`.
pub fn table2_cells(runs: &[RunInfo], cfg: &ReportConfig) -> anyhow::Result<Vec<Cell>> {
    let s = MetricSettings {
        threshold: cfg.threshold,
        window: cfg.window,
    };
    let metrics = run_metrics(runs, s)?;
    let mut keys: Vec<_> = runs.iter().filter_map(cell_key).collect();
    keys.sort();
    keys.dedup();
    let mut rng: RunRng = rand::SeedableRng::seed_from_u64(cfg.bootstrap_seed);
    let mut cells = Vec::new();
    for key in keys {
        let members: Vec<&RunInfo> = runs
            .iter()
            .filter(|r| cell_key(r).as_ref() == Some(&key))
            .collect();
        let m: Vec<&RunMetrics> = members
            .iter()
            .filter_map(|r| metrics.iter().find(|(id, _)| *id == r.id).map(|(_, m)| m))
            .collect();
        let col =
            |f: fn(&RunMetrics) -> Option<f64>| m.iter().filter_map(|x| f(x)).collect::<Vec<f64>>();
        let count = |pred: fn(&RunState) -> bool| members.iter().filter(|r| pred(&r.state)).count();
        let config = members[0].config.as_ref().expect("keyed runs have configs");
        cells.push(Cell {
            variant: key.0.clone(),
            algorithm: config.algorithm,
            p: config.env.p,
            done: count(|s| *s == RunState::Done),
            failed: count(|s| matches!(s, RunState::Failed(_))),
            partial: count(|s| matches!(s, RunState::Partial | RunState::Pending)),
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
        });
    }
    Ok(cells)
}

/// Table 2 as a [`Table`].
pub fn table2(cells: &[Cell], cfg: &ReportConfig) -> Table {
    let has_variants = cells.iter().any(|c| c.variant.is_some());
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut t = Table {
        headers: ["algorithm", "p"].map(String::from).to_vec(),
        ..Table::default()
    };
    if has_variants {
        t.headers.push("variant".into());
    }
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
    t.csv_headers = [
        "algorithm",
        "p",
        "variant",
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
    .map(String::from)
    .to_vec();
    for c in cells {
        let paper = paper::table2(c.algorithm, c.p);
        let flag = if c.failed + c.partial > 0 { " (!)" } else { "" };
        let mut row = vec![c.algorithm.label().to_string(), format!("{}", c.p)];
        if has_variants {
            row.push(c.variant.clone().unwrap_or_default());
        }
        row.extend([
            format!("{}/{}/{}{flag}", c.done, c.failed, c.partial),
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
        let mut r = vec![
            c.algorithm.name().to_string(),
            format!("{}", c.p),
            c.variant.clone().unwrap_or_default(),
        ];
        r.extend([c.done, c.failed, c.partial].map(|v| v.to_string()));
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

/// Writes `table2.{md,csv,tex}` and the learning-curve figure into `experiment_dir`; returns
/// the Markdown.
pub fn report(experiment_dir: &Path, cfg: &ReportConfig) -> anyhow::Result<String> {
    let runs = discover(experiment_dir)?;
    let cells = table2_cells(&runs, cfg)?;
    let t = table2(&cells, cfg);
    let name = experiment_dir
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("experiment");
    let total: usize = cells.iter().map(|c| c.done).sum();
    let md = format!(
        "# Table 2: {name}\n\n{} finished runs in {} cells. Average reward and variance over the second half of each run \
         (episodes 1000..1999 of 2000); episodes to {} from the trailing {}-episode mean of R_f (1-based). \
         Across seeds: mean with a {:.0} % percentile-bootstrap interval ({} resamples) and the IQM. \
         (!) marks cells with failed or unfinished runs.\n\n",
        total, cells.len(), cfg.threshold, cfg.window, cfg.confidence * 100.0, cfg.bootstrap_reps
    );
    let md = t.write_all(experiment_dir, "table2", &md, &format!("Table 2 ({name})"))?;
    figures::learning_curves(experiment_dir, &runs, cfg).context("learning-curve figure")?;
    let controllers = controllers::report(experiment_dir, &runs, cfg).context("Tables 3 and 4")?;
    Ok(md + "\n" + &controllers)
}
