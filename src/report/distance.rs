//! The distance to the paper (issue 44): how near the actors and training curves of a cell
//! trained at p = 0 come to AERDPG's own numbers, as the mean |ln(ours / paper)| over seven of
//! them (`distance.{md,csv,tex}`, with `report.distance`).

use std::path::Path;

use sha2::{Digest, Sha256};

use super::controllers::{evaluated, Group};
use super::metrics::RunMetrics;
use super::paper;
use super::runs::{has_spec_returns, run_metrics, RunInfo, Units};
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap, mean, percentile_interval, Resampled};
use super::table::{pretty, raw, Columns, Table};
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

/// The fewest seeds a cell needs for an interval: a percentile bootstrap over fewer draws from
/// a handful of distinct resamples and says nothing.
const MIN_SEEDS: usize = 5;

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

/// One seed's numbers: Table 3's four, a seed that never settles on an axis counting the
/// episode's length there (its steady-state error is then none); Table 2's three in the run's
/// own reward and under the SPEC reward, a run that never reached the threshold counting its
/// length (none: not trained, or not recorded).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SeedNumbers {
    table3: [Option<f64>; 4],
    own: [Option<f64>; 3],
    spec: [Option<f64>; 3],
}

impl Resampled for SeedNumbers {
    fn feed(&self, hasher: &mut Sha256) {
        for v in self.table3.iter().chain(&self.own).chain(&self.spec) {
            hasher.update([u8::from(v.is_some())]);
            hasher.update(v.unwrap_or(0.0).to_bits().to_le_bytes());
        }
    }
}

/// Table 3's four numbers of one seed's actor.
fn table3_of(r: &ControllerReport, never_settled: f64) -> [Option<f64>; 4] {
    [
        Some(r.settling_time_y.unwrap_or(never_settled)),
        r.steady_state_error_y,
        Some(r.settling_time_z.unwrap_or(never_settled)),
        r.steady_state_error_z,
    ]
}

/// Table 2's three numbers of one run.
fn table2_of(m: &RunMetrics) -> [Option<f64>; 3] {
    let episodes = m.episodes_to_threshold.unwrap_or(m.episodes);
    [
        Some(m.average_reward),
        Some(m.reward_variance),
        Some(episodes as f64),
    ]
}

/// Each number's mean over the seeds that have it.
fn mean_of<const N: usize>(
    seeds: &[SeedNumbers],
    f: fn(&SeedNumbers) -> [Option<f64>; N],
) -> [Option<f64>; N] {
    std::array::from_fn(|i| {
        let v: Vec<f64> = seeds.iter().filter_map(|s| f(s)[i]).collect();
        (!v.is_empty()).then(|| mean(&v))
    })
}

/// The distances of a cell's seeds: over Table 3's numbers, over all seven in the own
/// reward, and over all seven under the SPEC reward.
fn distances(seeds: &[SeedNumbers]) -> [Option<f64>; 3] {
    let paper = paper_numbers();
    let table3 = mean_of(seeds, |s| s.table3);
    let seven = |table2: [Option<f64>; 3]| -> Vec<Option<f64>> {
        table3.iter().chain(&table2).copied().collect()
    };
    [
        distance(&table3, &paper[..TABLE3_NUMBERS]),
        distance(&seven(mean_of(seeds, |s| s.own)), &paper),
        distance(&seven(mean_of(seeds, |s| s.spec)), &paper),
    ]
}

/// The distance taken, in the cell's own reward: under another reading, the paper's rewards,
/// had it used that reading, are that reading's returns.
fn taken(seeds: &[SeedNumbers]) -> Option<f64> {
    distances(seeds)[1]
}

/// One row: a cell's actors (or the PD, or the paper's AERDPG) and its numbers.
struct Row {
    label: String,
    seeds: Vec<SeedNumbers>,
    /// Seeds whose actor settles on both axes (in at least one evaluation episode).
    settle: usize,
    /// The paper's row (one pseudo-seed holding its numbers).
    paper: bool,
    /// Whether the cell's own reward is the SPEC reward.
    spec_reading: bool,
    /// The taken distance's interval over seeds, and its difference from the chosen cell's
    /// (this one's less the chosen's), where they apply.
    interval: Option<(f64, f64)>,
    over_chosen: Option<(f64, f64)>,
}

/// The row of a group of evaluated actors, with the training metrics of their runs.
fn group_row(
    g: &Group,
    own: &[(String, RunMetrics)],
    spec: &[(String, RunMetrics)],
    never_settled: f64,
) -> Row {
    let of = |metrics: &[(String, RunMetrics)], run: Option<&RunInfo>| -> [Option<f64>; 3] {
        let m = run.and_then(|r| metrics.iter().find(|(id, _)| *id == r.id));
        m.map_or([None; 3], |(_, m)| table2_of(m))
    };
    let seeds = (g.seeds.iter())
        .map(|e| SeedNumbers {
            table3: table3_of(&e.report, never_settled),
            own: of(own, e.run.as_ref()),
            spec: of(spec, e.run.as_ref()),
        })
        .collect();
    let spec_reading = g
        .seeds
        .iter()
        .filter_map(|e| e.run.as_ref())
        .all(|r| r.config.as_ref().is_some_and(|c| c.env.reward.is_spec()));
    Row {
        label: g.label.clone(),
        seeds,
        settle: (g.seeds.iter())
            .filter(|e| e.report.settling_time_y.is_some() && e.report.settling_time_z.is_some())
            .count(),
        paper: false,
        spec_reading,
        interval: None,
        over_chosen: None,
    }
}

/// The row of the paper's AERDPG.
fn paper_row() -> Row {
    let p = paper_numbers().map(Some);
    Row {
        label: "AERDPG (paper)".into(),
        seeds: vec![SeedNumbers {
            table3: [p[0], p[1], p[2], p[3]],
            own: [p[4], p[5], p[6]],
            spec: [p[4], p[5], p[6]],
        }],
        settle: 0,
        paper: true,
        spec_reading: true,
        interval: None,
        over_chosen: None,
    }
}

/// The percentile interval of `statistic` over `reps` resamples of the seeds of `cells`
/// (each cell's on its own), or None where it has no value.
fn interval(
    cells: &[&[SeedNumbers]],
    cfg: &ReportConfig,
    statistic: impl Fn(&[Vec<SeedNumbers>]) -> Option<f64>,
) -> Option<(f64, f64)> {
    let reps = cfg.resamples(Resamples::Table);
    let stats = bootstrap(cells, reps, cfg.bootstrap_seed, |s| {
        statistic(s).unwrap_or(f64::NAN)
    });
    let (lo, hi) = percentile_interval(&stats, cfg.confidence);
    (lo.is_finite() && hi.is_finite()).then_some((lo, hi))
}

/// The table of the rows.
fn table(rows: &[Row], confidence: f64) -> Table {
    let num = |v: Option<f64>, digits: usize| (pretty(v, digits), vec![raw(v)]);
    let mut columns = Columns::new()
        .column("controller", &["controller"], |r: &Row| {
            (r.label.clone(), vec![r.label.clone()])
        })
        .column(
            "seeds (settling on both axes)",
            &["seeds", "settle"],
            |r: &Row| {
                let text = if r.paper {
                    String::new()
                } else {
                    format!("{} ({})", r.seeds.len(), r.settle)
                };
                let seeds = if r.paper { 0 } else { r.seeds.len() };
                (text, vec![seeds.to_string(), r.settle.to_string()])
            },
        );
    let digits = [3, 4, 3, 4];
    for (i, name) in NAMES[..TABLE3_NUMBERS].iter().enumerate() {
        let csv = format!("number_{}", i + 1);
        columns = columns.column(*name, &[csv.as_str()], move |r: &Row| {
            num(mean_of(&r.seeds, |s| s.table3)[i], digits[i])
        });
    }
    for (units, csv_units) in [("own reward", "own"), ("SPEC reward", "spec")] {
        for (i, name) in NAMES[TABLE3_NUMBERS..].iter().enumerate() {
            let header = format!("{name}, {units}");
            let csv = format!("number_{}_{csv_units}", TABLE3_NUMBERS + i + 1);
            columns = columns.column(header, &[csv.as_str()], move |r: &Row| {
                let of: fn(&SeedNumbers) -> [Option<f64>; 3] = if csv_units == "own" {
                    |s| s.own
                } else {
                    |s| s.spec
                };
                num(mean_of(&r.seeds, of)[i], [3, 1, 0][i])
            });
        }
    }
    columns = columns.column("distance, Table 3", &["distance_table3"], |r: &Row| {
        num(distances(&r.seeds)[0], 3)
    });
    let pct = format!("{:.0} %", 100.0 * confidence);
    let with_interval = |v: Option<f64>, i: Option<(f64, f64)>| {
        let text = match i {
            Some((lo, hi)) => format!("{} [{lo:.3}, {hi:.3}]", pretty(v, 3)),
            None => pretty(v, 3),
        };
        let (lo, hi) = (i.map(|i| i.0), i.map(|i| i.1));
        (text, vec![raw(v), raw(lo), raw(hi)])
    };
    columns = columns.column(
        format!("distance, own reward [{pct} CI]"),
        &["distance_own", "distance_own_lo", "distance_own_hi"],
        move |r: &Row| with_interval(distances(&r.seeds)[1], r.interval),
    );
    columns = columns.column("distance, SPEC reward", &["distance_spec"], |r: &Row| {
        num(distances(&r.seeds)[2], 3)
    });
    columns = columns.column(
        format!("less the chosen's [{pct} CI]"),
        &["over_chosen_lo", "over_chosen_hi"],
        |r: &Row| match r.over_chosen {
            Some((lo, hi)) => (
                format!("[{lo:.3}, {hi:.3}]"),
                vec![raw(Some(lo)), raw(Some(hi))],
            ),
            None => (String::new(), vec![String::new(), String::new()]),
        },
    );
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
    let own = run_metrics(&trained, cfg.metrics(), Units::Own)?;
    // Only the runs that have a return under the SPEC reward: a run of another reading made
    // without `train.spec_return` has no such numbers.
    let with_spec: Vec<RunInfo> = trained
        .iter()
        .filter(|r| has_spec_returns(r))
        .cloned()
        .collect();
    let spec = run_metrics(&with_spec, cfg.metrics(), Units::Spec)?;
    let never_settled = base.env.steps_per_episode as f64 * base.env.dt;
    groups.push(super::controllers::pd_group(&base, 0.0, &groups)?);
    let mut rows: Vec<Row> = groups
        .iter()
        .map(|g| group_row(g, &own, &spec, never_settled))
        .collect();
    let chosen = (0..rows.len())
        .filter_map(|i| taken(&rows[i].seeds).map(|d| (d, i)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, i)| i);
    let chosen_seeds = chosen.map(|i| rows[i].seeds.clone());
    for (i, row) in rows.iter_mut().enumerate() {
        if row.seeds.len() < MIN_SEEDS || taken(&row.seeds).is_none() {
            continue;
        }
        row.interval = interval(&[&row.seeds], cfg, |s| taken(&s[0]));
        if let Some(best) = chosen_seeds
            .as_ref()
            .filter(|best| Some(i) != chosen && best.len() >= MIN_SEEDS)
        {
            row.over_chosen = interval(&[&row.seeds, best], cfg, |s| {
                Some(taken(&s[0])? - taken(&s[1])?)
            });
        }
    }
    rows.push(paper_row());
    let intro = format!(
        "# The distance to the paper\n\n\
         Each cell trained at p = 0 beside the PD and the paper's AERDPG: seven of AERDPG's numbers and the mean |ln(ours / paper)| \
         over them (0: the paper's numbers; ln 2 = 0.693: every number off by a factor of two). Table 3: the mean over seeds of the \
         sway and heave settling time (a seed that never settles on an axis counts the episode's {never_settled} s) and steady-state \
         error (of the seeds that settle), {} evaluation episodes per seed. Table 2: the mean over seeds of the average reward and \
         reward variance ({}) and of the episodes to a trailing mean of {} (a run that never reaches it counts its length), in the \
         run's own reward and under the SPEC reward. The intervals resample each cell's seeds ({} resamples; a cell of {MIN_SEEDS} seeds \
         or more): the distance's, and that of its difference from the chosen cell's (above 0: the choice is decided against this cell).\n\n",
        base.eval.episodes,
        cfg.late_stage_text(&[base.train.episodes]),
        cfg.threshold,
        cfg.resamples(Resamples::Table),
    );
    let mut t = table(&rows, cfg.confidence);
    t.notes = match chosen {
        Some(i) => {
            let r = &rows[i];
            let d = distances(&r.seeds);
            let other = if r.spec_reading {
                String::new()
            } else {
                format!(" (under the SPEC reward: {})", pretty(d[2], 3))
            };
            let undecided: Vec<&str> = (rows.iter())
                .filter(|o| o.over_chosen.is_some_and(|(lo, _)| lo <= 0.0))
                .map(|o| o.label.as_str())
                .collect();
            let compared = rows.iter().any(|o| o.over_chosen.is_some());
            let decided = if !compared {
                format!(
                    "no difference from it has an interval yet (both cells need {MIN_SEEDS} seeds)"
                )
            } else if undecided.is_empty() {
                "decided against every other cell (each difference's interval lies above 0)"
                    .to_string()
            } else {
                format!("not decided against {}", undecided.join(", "))
            };
            format!(
                "\nThe distance taken is in each cell's own reward: had the paper used another reading of the reward, its Table 2 \
                 would give that reading's returns. Smallest: **{}**, {}{other}; {decided}.\n",
                r.label,
                pretty(d[1], 3)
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
        let seeds = [
            SeedNumbers {
                table3: table3_of(&settled, 20.0),
                own: table2_of(&a),
                spec: [None; 3],
            },
            SeedNumbers {
                table3: table3_of(&never, 20.0),
                own: table2_of(&b),
                spec: [None; 3],
            },
        ];
        assert_eq!(
            mean_of(&seeds, |s| s.table3),
            [Some(11.5), Some(0.02), Some(3.0), Some(0.02)]
        );
        assert_eq!(
            mean_of(&seeds, |s| s.own),
            [Some(-25.0), Some(40.0), Some(1300.0)]
        );
        // No SPEC-reward numbers: a distance in the own reward only.
        let d = distances(&seeds);
        assert!(d[0].is_some() && d[1].is_some() && d[2].is_none());
    }

    /// The interval over seeds holds the distance of every resample, so it spans the seeds'
    /// own distances when they differ and collapses when they agree.
    #[test]
    fn the_interval_resamples_the_seeds() {
        let p = paper_numbers();
        let seed = |f: f64| SeedNumbers {
            table3: [p[0] * f, p[1], p[2], p[3]].map(Some),
            own: [p[4], p[5], p[6]].map(Some),
            spec: [None; 3],
        };
        let cfg = ReportConfig {
            bootstrap_reps: 2000,
            ..ReportConfig::default()
        };
        let same = [seed(2.0), seed(2.0), seed(2.0)];
        let (lo, hi) = interval(&[&same], &cfg, |s| taken(&s[0])).unwrap();
        assert!((lo - 2f64.ln() / 7.0).abs() < 1e-12 && (hi - lo).abs() < 1e-12);
        let mixed = [seed(1.0), seed(4.0), seed(1.0), seed(4.0)];
        let (lo, hi) = interval(&[&mixed], &cfg, |s| taken(&s[0])).unwrap();
        // All-1 and all-4 resamples bound it: 0 and ln 4 / 7; the mean of the two is 2.5.
        assert!(
            lo >= 0.0 && hi <= 4f64.ln() / 7.0 + 1e-12 && lo < hi,
            "{lo} {hi}"
        );
        assert!((taken(&mixed).unwrap() - 2.5f64.ln() / 7.0).abs() < 1e-12);
    }
}
