//! The distance to the paper (issue 44): how near the actors and training curves of a cell
//! trained at p = 0 come to AERDPG's own numbers, as the mean |ln(ours / paper)| over seven of
//! them (`distance.{md,csv,tex}`, with `report.distance`).

use std::path::Path;

use super::controllers::{evaluated, Group};
use super::metrics::RunMetrics;
use super::paper;
use super::runs::{RunInfo, Units};
use super::stats::mean;
use super::table::{pretty, raw, Columns, Table};
use super::{run_metrics_in, ReportConfig};
use crate::replay::Algorithm;
use crate::train::ControllerReport;

/// The seven numbers, in order: Table 3's four, then Table 2's three at p = 0.
pub const NAMES: [&str; 7] = [
    "sway settling time (s)",
    "sway steady-state error (m)",
    "heave settling time (s)",
    "heave steady-state error (m)",
    "average reward",
    "reward variance",
    "episodes to the threshold",
];

/// How many of [`NAMES`] come from Table 3.
const TABLE3_NUMBERS: usize = 4;

/// AERDPG's seven numbers at p = 0 in the paper (Tables 3 and 2).
pub fn paper_numbers() -> [f64; 7] {
    let t3 = paper::table3(Algorithm::Aerdpg).expect("the paper runs AERDPG");
    let (reward, variance, episodes) =
        paper::table2(Algorithm::Aerdpg, 0.0).expect("the paper has AERDPG at p = 0");
    [t3[0], t3[1], t3[3], t3[4], reward, variance, episodes]
}

/// The mean |ln(ours_i / paper_i)| over the numbers, or None if one is missing or its ratio is
/// not positive (a reward of the other sign: no distance on this scale).
pub fn distance(ours: &[Option<f64>], paper: &[f64]) -> Option<f64> {
    let logs: Option<Vec<f64>> = ours
        .iter()
        .zip(paper)
        .map(|(o, p)| {
            let ratio = (*o)? / p;
            (ratio > 0.0 && ratio.is_finite()).then(|| ratio.ln().abs())
        })
        .collect();
    logs.map(|l: Vec<f64>| mean(&l))
}

/// Table 3's four numbers of a cell's seeds: the mean over seeds of each, a seed that never
/// settles on an axis counting `never_settled` seconds there.
fn table3_numbers(reports: &[&ControllerReport], never_settled: f64) -> [Option<f64>; 4] {
    let over = |f: &dyn Fn(&ControllerReport) -> Option<f64>| {
        let v: Vec<f64> = reports.iter().filter_map(|r| f(r)).collect();
        (!v.is_empty()).then(|| mean(&v))
    };
    [
        over(&|r| Some(r.settling_time_y.unwrap_or(never_settled))),
        over(&|r| r.steady_state_error_y),
        over(&|r| Some(r.settling_time_z.unwrap_or(never_settled))),
        over(&|r| r.steady_state_error_z),
    ]
}

/// Table 2's three numbers of a cell's runs: the mean over seeds of the average reward, of the
/// reward variance and of the episodes to the threshold, a run that never reached it counting
/// its length (as a seed that never settles counts the episode's).
fn table2_numbers(metrics: &[&RunMetrics]) -> [Option<f64>; 3] {
    let over = |f: &dyn Fn(&RunMetrics) -> f64| {
        let v: Vec<f64> = metrics.iter().map(|m| f(m)).collect();
        (!v.is_empty()).then(|| mean(&v))
    };
    [
        over(&|m| m.average_reward),
        over(&|m| m.reward_variance),
        over(&|m| m.episodes_to_threshold.unwrap_or(m.episodes) as f64),
    ]
}

/// One row: a cell's actors (or the PD, or the paper's AERDPG) and its numbers.
struct Row {
    label: String,
    seeds: usize,
    /// Seeds whose actor settles on both axes (in at least one evaluation episode).
    settle: usize,
    table3: [Option<f64>; 4],
    /// Table 2's numbers in the run's own reward and under the SPEC reward (None: not
    /// trained, or not recorded).
    own: [Option<f64>; 3],
    spec: [Option<f64>; 3],
    /// Whether the cell's own reward is the SPEC reward.
    spec_reading: bool,
}

impl Row {
    fn numbers(&self, table2: &[Option<f64>; 3]) -> Vec<Option<f64>> {
        self.table3.iter().chain(table2).copied().collect()
    }

    /// The distances over Table 3's numbers, over all seven in the own reward, and over all
    /// seven under the SPEC reward.
    fn distances(&self) -> [Option<f64>; 3] {
        let paper = paper_numbers();
        [
            distance(&self.table3, &paper[..TABLE3_NUMBERS]),
            distance(&self.numbers(&self.own), &paper),
            distance(&self.numbers(&self.spec), &paper),
        ]
    }

    /// The distance taken: in the cell's own reward. Under another reading, the paper's
    /// rewards, had it used that reading, are that reading's returns.
    fn taken(&self) -> Option<f64> {
        self.distances()[1]
    }
}

/// The row of a group of evaluated actors, with the training metrics of their runs.
fn group_row(
    g: &Group,
    own: &[(String, RunMetrics)],
    spec: &[(String, RunMetrics)],
    never_settled: f64,
) -> Row {
    let reports: Vec<&ControllerReport> = g.seeds.iter().map(|e| &e.report).collect();
    let of = |metrics: &[(String, RunMetrics)]| -> [Option<f64>; 3] {
        let m: Vec<&RunMetrics> = g
            .seeds
            .iter()
            .filter_map(|e| e.run.as_ref())
            .filter_map(|r| metrics.iter().find(|(id, _)| *id == r.id).map(|(_, m)| m))
            .collect();
        table2_numbers(&m)
    };
    let spec_reading = g
        .seeds
        .iter()
        .filter_map(|e| e.run.as_ref())
        .all(|r| r.config.as_ref().is_some_and(|c| c.env.reward.is_spec()));
    Row {
        label: g.label.clone(),
        seeds: g.seeds.len(),
        settle: reports
            .iter()
            .filter(|r| r.settling_time_y.is_some() && r.settling_time_z.is_some())
            .count(),
        table3: table3_numbers(&reports, never_settled),
        own: of(own),
        spec: of(spec),
        spec_reading,
    }
}

/// The table of the rows.
fn table(rows: &[Row]) -> Table {
    let num = |v: Option<f64>, digits: usize| (pretty(v, digits), vec![raw(v)]);
    let mut columns = Columns::new()
        .column("controller", &["controller"], |r: &Row| {
            (r.label.clone(), vec![r.label.clone()])
        })
        .column(
            "seeds (settling on both axes)",
            &["seeds", "settle"],
            |r: &Row| {
                let text = if r.seeds == 0 {
                    String::new()
                } else {
                    format!("{} ({})", r.seeds, r.settle)
                };
                (text, vec![r.seeds.to_string(), r.settle.to_string()])
            },
        );
    let digits = [3, 4, 3, 4];
    for (i, name) in NAMES[..TABLE3_NUMBERS].iter().enumerate() {
        let csv = format!("number_{}", i + 1);
        columns = columns.column(*name, &[csv.as_str()], move |r: &Row| {
            num(r.table3[i], digits[i])
        });
    }
    for (units, csv_units) in [("own reward", "own"), ("SPEC reward", "spec")] {
        for (i, name) in NAMES[TABLE3_NUMBERS..].iter().enumerate() {
            let header = format!("{name}, {units}");
            let csv = format!("number_{}_{csv_units}", TABLE3_NUMBERS + i + 1);
            columns = columns.column(header, &[csv.as_str()], move |r: &Row| {
                let v = if csv_units == "own" { r.own } else { r.spec };
                num(v[i], [3, 1, 0][i])
            });
        }
    }
    let headers = [
        ("distance, Table 3", "distance_table3"),
        ("distance, own reward", "distance_own"),
        ("distance, SPEC reward", "distance_spec"),
    ];
    for (i, (header, csv)) in headers.into_iter().enumerate() {
        columns = columns.column(header, &[csv], move |r: &Row| num(r.distances()[i], 3));
    }
    columns.table(rows)
}

/// Writes `distance.{md,csv,tex}` for the cells trained at p = 0 that have controller tests,
/// beside the PD and the paper's AERDPG; returns the Markdown (empty without such cells).
pub fn write(out: &Path, runs: &[RunInfo], cfg: &ReportConfig) -> anyhow::Result<String> {
    let mut groups = evaluated(runs, 0.0, 0.0)?;
    let Some(base) = groups
        .iter()
        .flat_map(|g| &g.seeds)
        .find_map(|e| e.run.as_ref().and_then(|r| r.config.clone()))
    else {
        return Ok(String::new());
    };
    let trained: Vec<RunInfo> = groups
        .iter()
        .flat_map(|g| g.seeds.iter().filter_map(|e| e.run.clone()))
        .collect();
    let own = run_metrics_in(&trained, cfg.metrics(), Units::Own)?;
    // Only the runs that have a return under the SPEC reward: a run of another reading made
    // without `train.spec_return` has no such numbers.
    let with_spec: Vec<RunInfo> = trained
        .iter()
        .filter(|r| {
            r.config
                .as_ref()
                .is_some_and(|c| c.env.reward.is_spec() || c.train.spec_return)
        })
        .cloned()
        .collect();
    let spec = run_metrics_in(&with_spec, cfg.metrics(), Units::Spec)?;
    let never_settled = base.env.steps_per_episode as f64 * base.env.dt;
    groups.push(super::controllers::pd_group(&base, 0.0, &groups)?);
    let mut rows: Vec<Row> = groups
        .iter()
        .map(|g| group_row(g, &own, &spec, never_settled))
        .collect();
    let paper = paper_numbers();
    let paper_table2 = [Some(paper[4]), Some(paper[5]), Some(paper[6])];
    rows.push(Row {
        label: "AERDPG (paper)".into(),
        seeds: 0,
        settle: 0,
        table3: [paper[0], paper[1], paper[2], paper[3]].map(Some),
        own: paper_table2,
        spec: paper_table2,
        spec_reading: true,
    });
    let chosen = rows[..rows.len() - 1]
        .iter()
        .filter_map(|r| r.taken().map(|d| (d, r)))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let intro = format!(
        "# The distance to the paper\n\n\
         Each cell trained at p = 0 beside the PD and the paper's AERDPG: seven of AERDPG's numbers and the mean |ln(ours / paper)| \
         over them (0: the paper's numbers; ln 2 = 0.693: every number off by a factor of two). Table 3: the mean over seeds of the \
         sway and heave settling time (a seed that never settles on an axis counts the episode's {never_settled} s) and steady-state \
         error, {} evaluation episodes per seed. Table 2: the mean over seeds of the average reward and reward variance ({}) and of \
         the episodes to a trailing mean of {} (a run that never reaches it counts its length), in the run's own reward and under \
         the SPEC reward.\n\n",
        base.eval.episodes,
        cfg.late_stage_text(&[base.train.episodes]),
        cfg.threshold,
    );
    let mut t = table(&rows);
    t.notes = match chosen {
        Some((d, r)) => {
            let other = if r.spec_reading {
                String::new()
            } else {
                format!(" (under the SPEC reward: {})", pretty(r.distances()[2], 3))
            };
            format!(
                "\nThe distance taken is in each cell's own reward: had the paper used another reading of the reward, its Table 2 \
                 would give that reading's returns. Smallest: **{}**, {}{other}.\n",
                r.label,
                pretty(Some(d), 3)
            )
        }
        None => "\nNo cell has all seven numbers yet.\n".into(),
    };
    Ok(t.write_all(out, "distance", &intro, "The distance to the paper")?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A worked example: ours = paper * (2, 1/2, 1, 1, e, 1, 1) gives (ln 2 + ln 2 + 1) / 7.
    #[test]
    fn distance_is_the_mean_absolute_log_ratio() {
        let paper = paper_numbers();
        let factors = [2.0, 0.5, 1.0, 1.0, std::f64::consts::E, 1.0, 1.0];
        let ours: Vec<Option<f64>> = paper
            .iter()
            .zip(factors)
            .map(|(p, f)| Some(p * f))
            .collect();
        let want = (2.0 * 2f64.ln() + 1.0) / 7.0;
        assert!((distance(&ours, &paper).unwrap() - want).abs() < 1e-12);
        // Worked by hand on AERDPG's own figures: a sway settling time of 5.4946 s (twice
        // 2.7473) and the rest the paper's: ln 2 / 7 = 0.099021.
        let mut ours: Vec<Option<f64>> = paper.iter().copied().map(Some).collect();
        ours[0] = Some(5.4946);
        assert!((distance(&ours, &paper).unwrap() - 0.099_021).abs() < 1e-6);
        // A reward of the other sign, or a number missing, has no distance.
        ours[4] = Some(16.2437);
        assert_eq!(distance(&ours, &paper), None);
        ours[4] = None;
        assert_eq!(distance(&ours, &paper), None);
    }

    /// Never-settled seeds count the episode's length; a run that never reached the threshold
    /// counts its own.
    #[test]
    fn censored_seeds_count_the_length() {
        let report = |sty, stz, ssy, ssz| ControllerReport {
            episodes: 10,
            p: 0.0,
            return_mean: -20.0,
            return_std: 1.0,
            return_min: -22.0,
            return_max: -18.0,
            return_spec_mean: None,
            settling_time_y: sty,
            settling_time_z: stz,
            settled_fraction_y: f64::from(u8::from(sty.is_some())),
            settled_fraction_z: f64::from(u8::from(stz.is_some())),
            overshoot_y: None,
            overshoot_z: None,
            steady_state_error_y: ssy,
            steady_state_error_z: ssz,
            mean_abs_y: None,
            mean_abs_z: None,
            msd_y: None,
            msd_z: None,
            mean_abs_y_p10_p90: [None; 2],
            mean_abs_z_p10_p90: [None; 2],
            msd_y_p10_p90: [None; 2],
            msd_z_p10_p90: [None; 2],
        };
        let settled = report(Some(3.0), Some(2.0), Some(0.01), Some(0.02));
        let never = report(None, Some(4.0), Some(0.03), None);
        let t3 = table3_numbers(&[&settled, &never], 20.0);
        assert_eq!(t3, [Some(11.5), Some(0.02), Some(3.0), Some(0.02)]);
        let m = |episodes_to_threshold, reward| RunMetrics {
            average_reward: reward,
            reward_variance: 40.0,
            late_median: f64::NAN,
            late_trailing_min: f64::NAN,
            episodes_to_threshold,
            episodes: 2000,
            episodes_to_threshold_raw: None,
        };
        let (a, b) = (m(Some(600), -20.0), m(None, -30.0));
        assert_eq!(
            table2_numbers(&[&a, &b]),
            [Some(-25.0), Some(40.0), Some(1300.0)]
        );
    }
}
