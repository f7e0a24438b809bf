//! Table 2: per cell, the average reward, the reward variance and the episodes to the
//! threshold across its seeds, beside the paper's numbers (`table2.{md,csv,tex}`).

use std::path::Path;

use super::cells::{cells, CellKey};
use super::columns::CellColumns;
use super::metrics::RunMetrics;
use super::paper::{self, Beside, Interval, Measured};
use super::runs::RunInfo;
use super::settings::{ReportConfig, Resamples};
use super::stats;
use super::table::{interval, pretty, raw, Columns, Table};
use crate::experiment::RunState;
use crate::replay::Algorithm;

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
    fn of(values: &[f64], cfg: &ReportConfig) -> Self {
        let reps = cfg.resamples(Resamples::Table);
        let (lo, hi) = stats::bootstrap_ci(
            values,
            stats::mean,
            reps,
            cfg.confidence,
            cfg.bootstrap_seed,
        );
        Self {
            n: values.len(),
            mean: stats::mean(values),
            lo,
            hi,
            iqm: stats::iqm(values),
        }
    }

    /// The mean and its interval, or None over no values.
    fn interval(&self) -> Option<Interval> {
        (self.n > 0).then_some(Interval {
            mean: self.mean,
            lo: self.lo,
            hi: self.hi,
        })
    }

    /// "mean [lo, hi]" rounded to `digits`, or "n/a" over no values.
    fn pretty(&self, digits: usize) -> String {
        if self.n == 0 {
            return "n/a".into();
        }
        interval(Some(self.mean), self.lo, self.hi, digits)
    }

    /// The mean and the interval's bounds, for the CSV.
    fn raw(&self) -> Vec<String> {
        [self.mean, self.lo, self.hi].map(|v| raw(Some(v))).to_vec()
    }
}

/// One cell of Table 2 (one row): a point of the plan (setting, algorithm, p) with its seeds.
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
    /// The paper's (average reward, reward variance, episodes) of this cell, if it has one
    /// ([`paper::table2_of`]).
    pub paper: Option<(f64, f64, f64)>,
}

/// Table 2 cells of the experiment's runs.
pub fn table2_cells(
    runs: &[RunInfo],
    metrics: &[(String, RunMetrics)],
    cfg: &ReportConfig,
) -> Vec<Cell> {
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
            paper: paper::table2_of(&key, config.env.p, cfg.td3_as_paper),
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
            average_reward: Aggregate::of(&col(|x| Some(x.average_reward)), cfg),
            reward_variance: Aggregate::of(&col(|x| Some(x.reward_variance)), cfg),
            episodes: Aggregate::of(&col(|x| x.episodes_to_threshold.map(|e| e as f64)), cfg),
            episodes_raw: Aggregate::of(
                &col(|x| x.episodes_to_threshold_raw.map(|e| e as f64)),
                cfg,
            ),
            key,
        });
    }
    out
}

/// The paper's Table 2 numbers beside the cells that stand for them ([`Cell::paper`]), for
/// `reproduction.md`; `spec`: the same cells under the SPEC reward (none where every run is of
/// the SPEC reading).
pub fn paper_beside(cells: &[Cell], spec: &[Cell], cfg: &ReportConfig) -> Vec<Beside> {
    type Of = fn(&Cell) -> &Aggregate;
    type PaperOf = fn((f64, f64, f64)) -> f64;
    let quantities: [(String, usize, Of, PaperOf); 3] = [
        ("average reward".into(), 2, |c| &c.average_reward, |p| p.0),
        ("reward variance".into(), 1, |c| &c.reward_variance, |p| p.1),
        (
            format!("episodes to {}", cfg.threshold),
            0,
            |c| &c.episodes,
            |p| p.2,
        ),
    ];
    let mut out = Vec::new();
    for c in cells {
        let Some(paper) = c.paper else { continue };
        let under_spec = spec.iter().find(|s| s.key == c.key && s.p == c.p);
        let measured = |c: &Cell, of: &Of| Measured {
            interval: of(c).interval(),
            seeds: (of(c).n, c.done),
        };
        for (quantity, digits, of, paper_of) in &quantities {
            out.push(Beside {
                table: 2,
                algorithm: c.algorithm,
                p: c.p,
                cell: c.key.label(),
                quantity: quantity.clone(),
                digits: *digits,
                paper: paper_of(paper),
                ours: measured(c, of),
                spec: under_spec.map(|s| measured(s, of)),
            });
        }
    }
    out
}

/// The columns of one metric: its mean with the interval (Markdown header `header`, CSV
/// `PREFIX_mean`, `PREFIX_ci_low`, `PREFIX_ci_high`, rounded to `digits`), then its IQM
/// (shown under "IQM" when `iqm_shown`, else in the CSV alone) and the paper's value.
fn metric<'a>(
    columns: Columns<'a, Cell>,
    header: String,
    prefix: &str,
    digits: usize,
    iqm_shown: bool,
    of: fn(&Cell) -> &Aggregate,
) -> Columns<'a, Cell> {
    let csv = ["mean", "ci_low", "ci_high"].map(|s| format!("{prefix}_{s}"));
    let iqm = format!("{prefix}_iqm");
    let columns = columns.column(header, &csv.each_ref().map(String::as_str), move |c| {
        (of(c).pretty(digits), of(c).raw())
    });
    let iqm_cells = move |c: &Cell| raw(Some(of(c).iqm));
    if iqm_shown {
        columns.column("IQM", &[&iqm], move |c| {
            (pretty(Some(of(c).iqm), digits), vec![iqm_cells(c)])
        })
    } else {
        columns.group(Vec::new(), vec![iqm], move |c| {
            (Vec::new(), vec![iqm_cells(c)])
        })
    }
}

/// The paper's value of the cell (`which` of its three), rounded to `digits`.
fn paper_column<'a>(
    columns: Columns<'a, Cell>,
    csv: &str,
    digits: usize,
    which: fn((f64, f64, f64)) -> f64,
) -> Columns<'a, Cell> {
    columns.column("paper", &[csv], move |c| {
        let v = c.paper.map(which);
        (pretty(v, digits), vec![raw(v)])
    })
}

/// Table 2 as a [`Table`]: one row per cell.
pub fn table2(cells: &[Cell], cfg: &ReportConfig) -> Table {
    let keys: Vec<&CellKey> = cells.iter().map(|c| &c.key).collect();
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let columns = CellColumns::of(&keys, true)
        .leading(|c: &Cell| (&c.key, c.p))
        .column(
            "seeds (done/failed/unfinished)",
            &["seeds_done", "seeds_failed", "seeds_unfinished"],
            |c| {
                let flag = if c.failed.len() + c.partial > 0 {
                    " (!)"
                } else {
                    ""
                };
                (
                    format!("{}/{}/{}{flag}", c.done, c.failed.len(), c.partial),
                    [c.done, c.failed.len(), c.partial]
                        .map(|v| v.to_string())
                        .to_vec(),
                )
            },
        );
    let columns = metric(
        columns,
        format!("average reward, mean [{pct} CI]"),
        "average_reward",
        2,
        true,
        |c| &c.average_reward,
    );
    let columns = paper_column(columns, "paper_average_reward", 2, |p| p.0);
    let columns = metric(
        columns,
        format!("reward variance, mean [{pct} CI]"),
        "reward_variance",
        1,
        false,
        |c| &c.reward_variance,
    );
    let columns = paper_column(columns, "paper_reward_variance", 1, |p| p.1);
    let columns = metric(
        columns,
        format!(
            "episodes to {} (trailing {} R_f), mean [{pct} CI]",
            cfg.threshold, cfg.window
        ),
        "episodes",
        0,
        false,
        |c| &c.episodes,
    )
    .column("reached", &["episodes_reached"], |c| {
        (
            format!("{}/{}", c.episodes.n, c.done),
            vec![c.episodes.n.to_string()],
        )
    });
    paper_column(columns, "paper_episodes", 0, |p| p.2)
        .column(
            format!("episodes to {} (single raw R)", cfg.threshold),
            &[
                "episodes_raw_mean",
                "episodes_raw_ci_low",
                "episodes_raw_ci_high",
                "episodes_raw_reached",
            ],
            |c| {
                let e = &c.episodes_raw;
                let text = if e.n == 0 {
                    "n/a".into()
                } else {
                    format!("{} ({}/{})", pretty(Some(e.mean), 0), e.n, c.done)
                };
                let mut csv = e.raw();
                csv.push(e.n.to_string());
                (text, csv)
            },
        )
        .table(cells)
}

/// Writes `table2.{md,csv,tex}` of `cells` into `out`, `note` ending the introduction (see
/// [`super::cells::readings_note`]), listing the failed runs and the `damaged` ones (one
/// Markdown line each) below the table; returns the Markdown.
pub fn write(
    out: &Path,
    name: &str,
    cells: &[Cell],
    lengths: &[usize],
    damaged: &[String],
    note: &str,
    cfg: &ReportConfig,
) -> std::io::Result<String> {
    let mut t = table2(cells, cfg);
    let total: usize = cells.iter().map(|c| c.done).sum();
    let intro = format!(
        "# Table 2: {name}\n\n{} finished runs in {} cells. Average reward and variance of the raw return over the late stage \
         ({}; 0-based); episodes to {} from the trailing {}-episode mean of R_f (fewer episodes at the start of a run), and from a single raw \
         episode (1-based, over the runs that reached it). Across seeds: mean with a {:.0} % percentile-bootstrap interval ({} resamples) \
         and the IQM. (!) marks cells with failed or unfinished runs.{note}\n\n",
        total,
        cells.len(),
        cfg.late_stage_text(lengths),
        cfg.threshold,
        cfg.window,
        cfg.confidence * 100.0,
        cfg.resamples(Resamples::Table)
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
    t.write_all(out, "table2", &intro, &format!("Table 2 ({name})"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::cells::paper_cell;

    /// The cells of a Table 2 CSV, read back from its full-precision values (failed runs
    /// without their reasons).
    fn cells_of(csv: &str) -> Vec<Cell> {
        let mut lines = csv.lines().map(|l| l.split(',').collect::<Vec<_>>());
        let headers = lines.next().unwrap();
        lines
            .map(|row| {
                let at = |name: &str| headers.iter().position(|h| *h == name);
                let text = |name: &str| row[at(name).unwrap()];
                // Empty (NaN) or absent (the single raw episode's IQM): NaN.
                let num =
                    |name: &str| at(name).map_or(f64::NAN, |i| row[i].parse().unwrap_or(f64::NAN));
                let count = |name: &str| text(name).parse::<usize>().unwrap();
                let aggregate = |prefix: &str, n: usize| Aggregate {
                    n,
                    mean: num(&format!("{prefix}_mean")),
                    lo: num(&format!("{prefix}_ci_low")),
                    hi: num(&format!("{prefix}_ci_high")),
                    iqm: num(&format!("{prefix}_iqm")),
                };
                let (algorithm, p) = (Algorithm::parse(text("algorithm")).unwrap(), num("p"));
                let done = count("seeds_done");
                Cell {
                    key: paper_cell(algorithm, p),
                    algorithm,
                    p,
                    done,
                    failed: vec![(0, String::new()); count("seeds_failed")],
                    partial: count("seeds_unfinished"),
                    average_reward: aggregate("average_reward", done),
                    reward_variance: aggregate("reward_variance", done),
                    episodes: aggregate("episodes", count("episodes_reached")),
                    episodes_raw: aggregate("episodes_raw", count("episodes_raw_reached")),
                    paper: paper::table2(algorithm, p),
                }
            })
            .collect()
    }

    /// The committed Table 2 of the paper's protocol, rendered again from the cells its CSV
    /// holds: the same md, csv and tex, byte for byte.
    #[test]
    fn committed_table2_renders_again_from_its_cells() {
        let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/table2");
        let read = |dir: &Path, ext: &str| {
            std::fs::read_to_string(dir.join(format!("table2.{ext}"))).unwrap()
        };
        let cells = cells_of(&read(&committed, "csv"));
        assert_eq!(cells.len(), 9);
        let out = tempfile::tempdir().unwrap();
        let md = write(
            out.path(),
            "table2",
            &cells,
            &[2000],
            &[],
            "",
            &ReportConfig::default(),
        )
        .unwrap();
        for ext in ["md", "csv", "tex"] {
            assert_eq!(read(out.path(), ext), read(&committed, ext), "table2.{ext}");
        }
        assert_eq!(md, read(&committed, "md"));
    }

    /// A cell with a failed run and one that never reached the threshold: flagged, counted,
    /// listed below the table, and "n/a" where no run has a value (an empty CSV cell).
    #[test]
    fn failed_runs_are_flagged_and_listed() {
        let none = Aggregate {
            n: 0,
            mean: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
            iqm: f64::NAN,
        };
        let reward = Aggregate {
            n: 2,
            mean: -50.0,
            lo: -60.0,
            hi: -40.0,
            iqm: -50.0,
        };
        let cell = Cell {
            key: paper_cell(Algorithm::Lap, 0.0),
            algorithm: Algorithm::Lap,
            p: 0.0,
            done: 2,
            failed: vec![(7, "diverged at episode 12".into())],
            partial: 0,
            average_reward: reward,
            reward_variance: reward,
            episodes: none,
            episodes_raw: none,
            paper: None,
        };
        let out = tempfile::tempdir().unwrap();
        let md = write(
            out.path(),
            "x",
            &[cell],
            &[100],
            &[],
            "",
            &ReportConfig::default(),
        )
        .unwrap();
        let row = "| LAP | 0 | 2/1/0 (!) | -50.00 [-60.00, -40.00] | -50.00 | n/a | -50.0 [-60.0, -40.0] | n/a | n/a | 0/2 | n/a | n/a |\n";
        assert!(md.contains(row), "{md}");
        assert!(md.ends_with("\nFailed runs (results, not retried):\n\n- LAP p=0 seed 7: diverged at episode 12\n"), "{md}");
        let csv = std::fs::read_to_string(out.path().join("table2.csv")).unwrap();
        assert_eq!(
            csv.lines().nth(1),
            Some("lap,0,,2,1,0,-50,-60,-40,-50,,-50,-60,-40,-50,,,,,,0,,,,,0")
        );
    }
}
