//! Tables 3 and 4: the controller tests of the trained actors beside the PD and the paper
//! (`table3.{md,csv,tex}`, `table4.{md,csv,tex}`), written with figures 7 and 8 (drawn by the
//! figures layer's [`Trajectories`], which the caller passes in).

use std::path::Path;

use super::cells::SPEC_RETURN_COLUMN;
use super::controllers::{evaluated, median_seed, paper_algorithms, pd_group, spec_return, Group};
use super::paper::{self, Beside, Interval, Measured};
use super::runs::RunInfo;
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap_ci, mean};
use super::table::{interval, pretty, raw, Columns, Table};
use crate::config::Config;
use crate::experiment::RunState;
use crate::replay::Algorithm;
use crate::train::ControllerReport;

/// A metric of a controller test: one column of Table 3 or 4 (CSV: `csv`, `csv_ci_low`,
/// `csv_ci_high`).
struct Metric {
    header: &'static str,
    csv: &'static str,
    digits: usize,
    value: fn(&ControllerReport) -> Option<f64>,
}

/// The mean of a metric over the `over` of a group's `seeds` seeds that have a value (a
/// settling time exists only for seeds that settle), with its bootstrap interval.
struct SeedMean {
    mean: Option<f64>,
    lo: f64,
    hi: f64,
    over: usize,
    seeds: usize,
}

impl SeedMean {
    /// `m`'s mean over the seeds of `g`.
    fn of(g: &Group, m: &Metric, cfg: &ReportConfig) -> Self {
        let v: Vec<f64> = g
            .seeds
            .iter()
            .filter_map(|e| (m.value)(&e.report))
            .collect();
        let reps = cfg.resamples(Resamples::Table);
        let (lo, hi) = bootstrap_ci(&v, mean, reps, cfg.confidence, cfg.bootstrap_seed);
        Self {
            mean: if v.is_empty() { None } else { Some(mean(&v)) },
            lo,
            hi,
            over: v.len(),
            seeds: g.seeds.len(),
        }
    }
}

/// One metric's value in a row.
enum Value {
    /// The median seed's.
    Seed(Option<f64>),
    /// The mean over seeds.
    Mean(SeedMean),
    /// The paper's (None: it states none).
    Paper(Option<f64>),
}

impl Value {
    /// The Markdown cell (rounded to `digits`) and the CSV cells (value, interval bounds).
    fn cells(&self, digits: usize) -> (String, Vec<String>) {
        let none = String::new;
        match *self {
            Value::Seed(v) => (pretty(v, digits), vec![raw(v), none(), none()]),
            Value::Mean(SeedMean {
                mean,
                lo,
                hi,
                over,
                seeds,
            }) => {
                let of = if over < seeds {
                    format!(" ({over} of {seeds} seeds)")
                } else {
                    String::new()
                };
                let text = if over == 0 {
                    format!("n/a{of}")
                } else {
                    format!("{}{of}", interval(mean, lo, hi, digits))
                };
                (text, vec![raw(mean), raw(Some(lo)), raw(Some(hi))])
            }
            // The paper states its numbers to 4 decimals, whatever the column's rounding.
            Value::Paper(Some(x)) => (pretty(Some(x), 4), vec![raw(Some(x)), none(), none()]),
            Value::Paper(None) => (none(), vec![none(), none(), none()]),
        }
    }
}

/// Whose numbers a row shows.
enum Controller {
    /// The median seed's (its seed).
    MedianSeed(u64),
    /// The mean over this many seeds.
    MeanOf(usize),
    /// The paper's.
    Paper,
}

/// A row of Table 3 or 4: a controller (a cell's actors, the PD or the paper's), where it was
/// trained and tested, and one value per metric.
struct Row {
    label: String,
    controller: Controller,
    train_p: f64,
    eval_p: f64,
    values: Vec<Value>,
}

impl Row {
    /// The controller's name in the Markdown (`pct`: the confidence) and in the CSV.
    fn names(&self, pct: &str) -> (String, String) {
        let label = &self.label;
        match self.controller {
            Controller::MedianSeed(seed) => {
                let name = format!("{label} (median seed {seed})");
                (name.clone(), name)
            }
            Controller::MeanOf(n) => (
                format!("{label} (mean of {n} seeds [{pct} CI])"),
                format!("{label} (mean of {n} seeds)"),
            ),
            Controller::Paper => {
                let name = format!("{label} (paper)");
                (name.clone(), name)
            }
        }
    }
}

/// The median-seed row and (with two seeds or more) the mean-over-seeds row of each group,
/// trained at `train_p` and tested at `eval_p`.
fn group_rows(
    groups: &[Group],
    metrics: &[Metric],
    (train_p, eval_p): (f64, f64),
    cfg: &ReportConfig,
) -> Vec<Row> {
    let mut rows = Vec::new();
    for g in groups {
        let med = median_seed(&g.seeds);
        rows.push(Row {
            label: g.label.clone(),
            controller: Controller::MedianSeed(med.seed),
            train_p,
            eval_p,
            values: metrics
                .iter()
                .map(|m| Value::Seed((m.value)(&med.report)))
                .collect(),
        });
        if g.seeds.len() < 2 {
            continue;
        }
        let values = metrics
            .iter()
            .map(|m| Value::Mean(SeedMean::of(g, m, cfg)))
            .collect();
        rows.push(Row {
            label: g.label.clone(),
            controller: Controller::MeanOf(g.seeds.len()),
            train_p,
            eval_p,
            values,
        });
    }
    rows
}

/// The paper's row of each of its algorithms among `groups` ([`paper_algorithms`]): `values`
/// of the algorithm, then `blank` metrics it states nothing of.
fn paper_rows(
    groups: &[Group],
    values: impl Fn(Algorithm) -> Vec<f64>,
    blank: usize,
    (train_p, eval_p): (f64, f64),
    cfg: &ReportConfig,
) -> Vec<Row> {
    paper_algorithms(groups, cfg.td3_as_paper)
        .into_iter()
        .map(|a| Row {
            label: a.label().to_string(),
            controller: Controller::Paper,
            train_p,
            eval_p,
            values: values(a)
                .into_iter()
                .map(|x| Value::Paper(Some(x)))
                .chain((0..blank).map(|_| Value::Paper(None)))
                .collect(),
        })
        .collect()
}

/// The columns of Table 3 (`with_p` false) or Table 4 (`with_p`: where the controller was
/// trained and tested): the controller, then `metrics`.
fn table(rows: &[Row], metrics: &[Metric], with_p: bool, cfg: &ReportConfig) -> Table {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut columns = Columns::new().column("controller", &["controller"], move |r: &Row| {
        let (md, csv) = r.names(&pct);
        (md, vec![csv])
    });
    if with_p {
        columns = columns
            .column("trained at p", &["train_p"], |r: &Row| {
                (r.train_p.to_string(), vec![r.train_p.to_string()])
            })
            .column("tested at p", &["eval_p"], |r: &Row| {
                (r.eval_p.to_string(), vec![r.eval_p.to_string()])
            });
    }
    for (i, m) in metrics.iter().enumerate() {
        let (low, high) = (format!("{}_ci_low", m.csv), format!("{}_ci_high", m.csv));
        let digits = m.digits;
        columns = columns.column(
            m.header,
            &[m.csv, low.as_str(), high.as_str()],
            move |r: &Row| r.values[i].cells(digits),
        );
    }
    columns.table(rows)
}

/// A metric named `header` in the Markdown and `csv` in the CSV, rounded to `digits`.
const fn metric(
    header: &'static str,
    csv: &'static str,
    digits: usize,
    value: fn(&ControllerReport) -> Option<f64>,
) -> Metric {
    Metric {
        header,
        csv,
        digits,
        value,
    }
}

/// Table 3's metrics: settling time, steady-state error and overshoot, in sway then heave.
const TABLE3: [Metric; 6] = [
    metric("sway settling time (s)", "settling_time_y", 3, |r| {
        r.settling_time_y
    }),
    metric(
        "sway steady-state error (m)",
        "steady_state_error_y",
        4,
        |r| r.steady_state_error_y,
    ),
    metric("sway overshoot (m)", "overshoot_y", 4, |r| r.overshoot_y),
    metric("heave settling time (s)", "settling_time_z", 3, |r| {
        r.settling_time_z
    }),
    metric(
        "heave steady-state error (m)",
        "steady_state_error_z",
        4,
        |r| r.steady_state_error_z,
    ),
    metric("heave overshoot (m)", "overshoot_z", 4, |r| r.overshoot_z),
];

/// Table 3's column of the return under the SPEC reward, for actors trained under other
/// reward readings (issue 34).
const SPEC_RETURN: Metric = metric(SPEC_RETURN_COLUMN, "return_spec", 3, |r| {
    Some(spec_return(r))
});

/// Table 4's metrics: mean |y| and |z| and their mean square deviations.
const TABLE4: [Metric; 4] = [
    metric("mean |y| (m)", "mean_abs_y", 4, |r| r.mean_abs_y),
    metric("msd y (m^2)", "msd_y", 5, |r| r.msd_y),
    metric("mean |z| (m)", "mean_abs_z", 4, |r| r.mean_abs_z),
    metric("msd z (m^2)", "msd_z", 5, |r| r.msd_z),
];

/// The paper's numbers of Tables 3 and 4 beside the cells that stand for them (the paper's
/// learner's, or TD3's with [`ReportConfig::td3_as_paper`]), for `reproduction.md`: Table 3 of
/// the actors trained and tested at p = 0, Table 4 of those trained at p = 0.25 (else at 0,
/// as Table 4 takes them) and tested at 0.25.
pub(super) fn paper_beside(runs: &[RunInfo], cfg: &ReportConfig) -> anyhow::Result<Vec<Beside>> {
    let static_groups = evaluated(runs, 0.0, 0.0)?;
    let mut out = beside(&static_groups, (3, 0.0, 0.0), &TABLE3, cfg, |a| {
        paper::table3(a).map(Vec::from)
    });
    let (dynamic_groups, train_p) = dynamic(runs, 0.25)?;
    out.extend(beside(
        &dynamic_groups,
        (4, train_p, 0.25),
        &TABLE4,
        cfg,
        |a| paper::table4(a).map(Vec::from),
    ));
    Ok(out)
}

/// Table 4's actors tested at `eval_p`, and where they were trained: at `eval_p` where there
/// are any, else at p = 0.
fn dynamic(runs: &[RunInfo], eval_p: f64) -> anyhow::Result<(Vec<Group>, f64)> {
    let groups = evaluated(runs, eval_p, eval_p)?;
    if groups.is_empty() {
        Ok((evaluated(runs, 0.0, eval_p)?, 0.0))
    } else {
        Ok((groups, eval_p))
    }
}

/// The paper's numbers `of` its algorithm in `(table, train_p, eval_p)` beside the `metrics`
/// of each group that stands for one ([`paper_beside`]); a group trained at another p than
/// it is tested at says so in its label.
fn beside(
    groups: &[Group],
    (table, train_p, eval_p): (u8, f64, f64),
    metrics: &[Metric],
    cfg: &ReportConfig,
    of: impl Fn(Algorithm) -> Option<Vec<f64>>,
) -> Vec<Beside> {
    let mut out = Vec::new();
    for g in groups.iter().filter(|g| g.td3 == cfg.td3_as_paper) {
        let Some((algorithm, numbers)) = g.algorithm.and_then(|a| Some((a, of(a)?))) else {
            continue;
        };
        let cell = if train_p == eval_p {
            g.label.clone()
        } else {
            format!("{} (trained at p = {train_p})", g.label)
        };
        for (m, paper) in metrics.iter().zip(numbers) {
            let s = SeedMean::of(g, m, cfg);
            out.push(Beside {
                table,
                algorithm,
                p: eval_p,
                cell: cell.clone(),
                quantity: m.header.to_string(),
                digits: m.digits,
                paper,
                ours: Measured {
                    interval: s.mean.map(|mean| Interval {
                        mean,
                        lo: s.lo,
                        hi: s.hi,
                    }),
                    seeds: (s.over, s.seeds),
                },
                spec: None,
            });
        }
    }
    out
}

/// Draws the trajectories figure of a table's groups, `(dir, groups, base config, p, stem)`:
/// the figures layer's, passed to [`report`] by the document, so that the tables need not
/// import the figures.
pub(super) type Trajectories<'a> =
    &'a dyn Fn(&Path, &[Group], &Config, f64, &str) -> anyhow::Result<()>;

/// Writes `table3.{md,csv,tex}`, `table4.{md,csv,tex}` and, with `trajectories`, figures 7
/// and 8; returns the Markdown.
pub(super) fn report(
    experiment_dir: &Path,
    runs: &[RunInfo],
    cfg: &ReportConfig,
    trajectories: Trajectories,
) -> anyhow::Result<String> {
    let Some(base) = runs
        .iter()
        .find(|r| r.state == RunState::Done)
        .and_then(|r| r.config.clone())
    else {
        return Ok(String::new());
    };
    let mut md = String::new();

    // Table 3: static target, actors trained at p = 0.
    let mut static_groups = evaluated(runs, 0.0, 0.0)?;
    if !static_groups.is_empty() {
        let pd = pd_group(&base, 0.0, &static_groups)?;
        static_groups.push(pd);
        // Actors trained under other reward readings are scored under the SPEC reward too; a
        // table of SPEC-reading runs alone keeps its columns.
        let readings = static_groups
            .iter()
            .any(|g| g.seeds.iter().any(|e| e.report.return_spec_mean.is_some()));
        let metrics: Vec<Metric> = TABLE3
            .into_iter()
            .chain(readings.then_some(SPEC_RETURN))
            .collect();
        let at = (0.0, 0.0);
        let mut rows = group_rows(&static_groups, &metrics, at, cfg);
        rows.extend(paper_rows(
            &static_groups,
            |a| paper::table3(a).expect("a paper algorithm").to_vec(),
            usize::from(readings),
            at,
            cfg,
        ));
        let intro = format!(
            "# Table 3: static target (p = 0)\n\nActors trained at p = 0, deterministic policy from the evaluation start (1 m at 45 degrees, upper left), \
             sensor noise on, {} episodes per controller; settling time = first time after which |x| stays within 2 % of |x_0| \
             (mean over the episodes that settle; a mean over seeds names how many seeds have a value), overshoot past zero, steady-state error = mean |x| over the last 50 samples.\n\n",
            base.eval.episodes
        );
        let t = table(&rows, &metrics, false, cfg);
        md += &t.write_all(experiment_dir, "table3", &intro, "Table 3")?;
        trajectories(experiment_dir, &static_groups, &base, 0.0, "figure7_static")?;
    }

    // Table 4: dynamic target.
    let mut rows = Vec::new();
    for eval_p in [0.25, 0.5] {
        let (mut groups, train_p) = dynamic(runs, eval_p)?;
        if groups.is_empty() {
            continue;
        }
        let pd = pd_group(&base, eval_p, &groups)?;
        groups.push(pd);
        rows.extend(group_rows(&groups, &TABLE4, (train_p, eval_p), cfg));
        if eval_p == 0.25 {
            // The paper's Table 4 is at p = 0.25 alone.
            rows.extend(paper_rows(
                &groups,
                |a| paper::table4(a).expect("a paper algorithm").to_vec(),
                0,
                (0.25, 0.25),
                cfg,
            ));
            trajectories(experiment_dir, &groups, &base, eval_p, "figure8_dynamic")?;
        }
    }
    if !rows.is_empty() {
        let intro = format!(
            "# Table 4: dynamic target\n\nDeterministic policy from the evaluation start, {} episodes per controller; mean |y|, |z| and their \
             population variance (\"mean square deviation\") over samples 50..200 of each episode, averaged over the episodes.\n\n",
            base.eval.episodes
        );
        md += "\n";
        md += &table(&rows, &TABLE4, true, cfg).write_all(
            experiment_dir,
            "table4",
            &intro,
            "Table 4",
        )?;
    }
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The headers of Tables 3 and 4 are those of the committed tables of the paper's protocol.
    #[test]
    fn headers_are_the_committed_tables() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/table2");
        let first = |file: &str, line: usize| {
            let text = std::fs::read_to_string(dir.join(file)).unwrap();
            text.lines().nth(line).unwrap().to_string()
        };
        let cfg = ReportConfig::default();
        let (t3, t4) = (
            table(&[], &TABLE3, false, &cfg),
            table(&[], &TABLE4, true, &cfg),
        );
        let md_header = |t: &Table| t.markdown().lines().next().unwrap().to_string();
        // Line 4 of the Markdown: after the title, a blank line, the intro and a blank line.
        assert_eq!(md_header(&t3), first("table3.md", 4));
        assert_eq!(md_header(&t4), first("table4.md", 4));
        assert_eq!(t3.csv().trim_end(), first("table3.csv", 0));
        assert_eq!(t4.csv().trim_end(), first("table4.csv", 0));
    }

    /// A median-seed row, a mean over seeds of which some have no value, and a paper row
    /// that states no return: their Markdown and CSV cells.
    #[test]
    fn rows_render_seeds_means_and_the_paper() {
        let metrics: Vec<Metric> = TABLE3.into_iter().take(1).chain([SPEC_RETURN]).collect();
        let row = |label: &str, controller, values| Row {
            label: label.into(),
            controller,
            train_p: 0.0,
            eval_p: 0.0,
            values,
        };
        let rows = [
            row(
                "DDPG",
                Controller::MedianSeed(5),
                vec![Value::Seed(None), Value::Seed(Some(-12.3456))],
            ),
            row(
                "PD (Kp 2, Kd 1.25)",
                Controller::MeanOf(3),
                vec![
                    Value::Mean(SeedMean {
                        mean: Some(2.5),
                        lo: 2.0,
                        hi: 3.0,
                        over: 2,
                        seeds: 3,
                    }),
                    Value::Mean(SeedMean {
                        mean: None,
                        lo: f64::NAN,
                        hi: f64::NAN,
                        over: 0,
                        seeds: 3,
                    }),
                ],
            ),
            row(
                "DDPG",
                Controller::Paper,
                vec![Value::Paper(Some(2.984)), Value::Paper(None)],
            ),
        ];
        let t = table(&rows, &metrics, false, &ReportConfig::default());
        assert_eq!(
            t.markdown(),
            "| controller | sway settling time (s) | return under the SPEC reward |\n|---|---|---|\n\
             | DDPG (median seed 5) | n/a | -12.346 |\n\
             | PD (Kp 2, Kd 1.25) (mean of 3 seeds [95 % CI]) | 2.500 [2.000, 3.000] (2 of 3 seeds) | n/a (0 of 3 seeds) |\n\
             | DDPG (paper) | 2.9840 |  |\n"
        );
        assert_eq!(
            t.csv(),
            "controller,settling_time_y,settling_time_y_ci_low,settling_time_y_ci_high,return_spec,return_spec_ci_low,return_spec_ci_high\n\
             DDPG (median seed 5),,,,-12.3456,,\n\
             \"PD (Kp 2, Kd 1.25) (mean of 3 seeds)\",2.5,2,3,,,\n\
             DDPG (paper),2.984,,,,,\n"
        );
    }
}
