//! The statistics a reviewer asks of Table 2 (rliable, Agarwal et al. 2021, as the reference):
//! per cell the mean and IQM of the late-stage score with stratified-bootstrap intervals,
//! episodes to the threshold as Kaplan-Meier with censoring (its median and interval), the
//! share of late collapses; per p and setting the probability that AERDPG improves on DDPG
//! and on PER-DDPG; the Kaplan-Meier and performance-profile figures.

mod decomposition;
mod effects;
mod figures;
mod improvement;
mod learners;
mod over_reference;
mod seed_correlation;
mod verdicts;

use std::path::Path;

use super::cells::{cells, CellKey};
use super::columns::CellColumns;
use super::metrics::RunMetrics;
use super::pairing::SeedScores;
use super::runs::RunInfo;
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap, bootstrap_ci, iqm, mean, percentile_interval};
use super::survival::{km_median, Time};
use super::table::{pretty, raw};
use crate::experiment::RunState;
use crate::replay::Algorithm;
use decomposition::decomposition;
use figures::figures;
use improvement::improvement;
use learners::learners;
use over_reference::over_reference;
use verdicts::verdicts;

/// A row of `statistics`: a cell's late-stage score (mean and IQM) and Kaplan-Meier median of
/// the episodes to the threshold, each as (estimate, interval low, interval high); the runs
/// that reached the threshold and the late collapses.
struct StatisticsRow<'a> {
    cell: &'a CellRuns<'a>,
    mean: (f64, f64, f64),
    iqm: (f64, f64, f64),
    median: (Option<f64>, Option<f64>, Option<f64>),
    reached: usize,
    collapses: usize,
}

impl StatisticsRow<'_> {
    fn runs(&self) -> usize {
        self.cell.runs.len()
    }
}

/// One cell's finished runs with their metrics.
struct CellRuns<'a> {
    key: CellKey,
    p: f64,
    runs: Vec<(&'a RunInfo, RunMetrics)>,
}

fn failed(r: &RunInfo) -> bool {
    matches!(r.state, RunState::Failed(_))
}

impl CellRuns<'_> {
    /// The late-stage score of every run; a failed (diverged) run scores worst of all.
    fn scores(&self) -> Vec<f64> {
        self.runs
            .iter()
            .map(|(r, m)| {
                if failed(r) {
                    f64::NEG_INFINITY
                } else {
                    m.late_median
                }
            })
            .collect()
    }

    /// The scores of the finished runs, for the mean and IQM.
    fn finished_scores(&self) -> Vec<f64> {
        self.scores()
            .into_iter()
            .filter(|s| s.is_finite())
            .collect()
    }

    /// Time to the threshold, a failed run censored where it stopped.
    fn times(&self) -> Vec<Time> {
        self.runs
            .iter()
            .map(|(_, m)| Time {
                event: m.episodes_to_threshold,
                length: m.episodes,
            })
            .collect()
    }

    /// Late collapses: a run that had learned and then fell, or diverged.
    fn collapses(&self, s: super::metrics::MetricSettings) -> usize {
        self.runs
            .iter()
            .filter(|(r, m)| m.collapsed(s) || (failed(r) && m.episodes_to_threshold.is_some()))
            .count()
    }
}

fn finished<'a>(runs: &'a [RunInfo], metrics: &[(String, RunMetrics)]) -> Vec<CellRuns<'a>> {
    cells(runs)
        .into_iter()
        .filter_map(|(key, members)| {
            let done: Vec<(&RunInfo, RunMetrics)> = members
                .into_iter()
                .filter(|r| r.state == RunState::Done || failed(r))
                .filter_map(|r| {
                    let m = metrics.iter().find(|(id, _)| *id == r.id)?.1;
                    Some((r, m))
                })
                .collect();
            let p = done.first()?.0.config.as_ref()?.env.p;
            Some(CellRuns { key, p, runs: done })
        })
        .collect()
}

/// The KM median's percentile interval from resamples of the cell's runs (interpolated
/// between resampled medians, so a bound may fall between two episodes); `None` bounds mean
/// "not reached by half the runs within their length" (some weight on a resample whose
/// median was never reached).
fn km_median_ci(times: &[Time], cfg: &ReportConfig) -> (Option<f64>, Option<f64>) {
    let reps = cfg.resamples(Resamples::KmMedian);
    let medians = bootstrap(&[times], reps, cfg.bootstrap_seed, |s| {
        km_median(&s[0]).map_or(f64::INFINITY, |e| e as f64)
    });
    let (lo, hi) = percentile_interval(&medians, cfg.confidence);
    let reached = |v: f64| v.is_finite().then_some(v);
    (reached(lo), reached(hi))
}

/// How soon a run reached the threshold, higher sooner, so that one probability of improvement
/// reads it: minus the episode, a run that never reached it (censored) behind every run that
/// did and tied with every other that did not (a run that diverged counts as reached if it
/// reached the threshold first).
fn sooner(m: &RunMetrics) -> f64 {
    m.episodes_to_threshold
        .map_or(f64::NEG_INFINITY, |e| -(e as f64))
}

/// An episode (or a bound between two, rounded) for a pretty cell.
fn episodes_text(e: Option<f64>) -> String {
    e.map_or("not reached".into(), |e| pretty(Some(e), 0))
}

/// Writes `statistics`, `improvement`, `verdicts`, with `report.reference` set
/// `over_reference` and `over_reference_across_p`, with cells of both learners `learners`,
/// with TD3's sampling x loss square `decomposition` (each as `.md`, `.csv` and `.tex`), and the
/// figures `episodes_to_threshold` and `performance_profile` into `out`; returns the Markdown.
pub fn write(
    out: &Path,
    runs: &[RunInfo],
    metrics: &[(String, RunMetrics)],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let cells = finished(runs, metrics);
    if cells.is_empty() {
        return Ok(String::new());
    }
    let s = cfg.metrics();
    let pct = format!("{:.0} %", cfg.confidence * 100.0);

    // Per cell.
    let reps = cfg.resamples(Resamples::Table);
    let rows: Vec<StatisticsRow> = cells
        .iter()
        .map(|c| {
            let scores = c.finished_scores();
            let mean_ci = bootstrap_ci(&scores, mean, reps, cfg.confidence, cfg.bootstrap_seed);
            let iqm_ci = bootstrap_ci(&scores, iqm, reps, cfg.confidence, cfg.bootstrap_seed);
            let times = c.times();
            let median = km_median(&times).map(|e| e as f64);
            let median_ci = km_median_ci(&times, cfg);
            StatisticsRow {
                cell: c,
                mean: (mean(&scores), mean_ci.0, mean_ci.1),
                iqm: (iqm(&scores), iqm_ci.0, iqm_ci.1),
                median: (median, median_ci.0, median_ci.1),
                reached: c
                    .runs
                    .iter()
                    .filter(|(_, m)| m.episodes_to_threshold.is_some())
                    .count(),
                collapses: c.collapses(s),
            }
        })
        .collect();
    let interval = |(v, lo, hi): (f64, f64, f64)| {
        (
            super::format::interval(Some(v), lo, hi, 2),
            vec![raw(Some(v)), raw(Some(lo)), raw(Some(hi))],
        )
    };
    let t = cell_columns(&cells, true)
        .leading(|r: &StatisticsRow| (&r.cell.key, r.cell.p))
        .column("runs", &["runs"], |r: &StatisticsRow| {
            (r.runs().to_string(), vec![r.runs().to_string()])
        })
        .column(
            format!("late-stage score, mean [{pct} CI]"),
            &["score_mean", "score_mean_ci_low", "score_mean_ci_high"],
            move |r: &StatisticsRow| interval(r.mean),
        )
        .column(
            format!("IQM [{pct} CI]"),
            &["score_iqm", "score_iqm_ci_low", "score_iqm_ci_high"],
            move |r: &StatisticsRow| interval(r.iqm),
        )
        .column(
            format!(
                "episodes to {} (Kaplan-Meier median [{pct} CI])",
                cfg.threshold
            ),
            &[
                "km_median_episodes",
                "km_median_ci_low",
                "km_median_ci_high",
            ],
            |r: &StatisticsRow| {
                let (m, lo, hi) = r.median;
                (
                    format!(
                        "{} [{}, {}]",
                        episodes_text(m),
                        episodes_text(lo),
                        episodes_text(hi)
                    ),
                    vec![raw(m), raw(lo), raw(hi)],
                )
            },
        )
        .column("reached", &["reached"], |r: &StatisticsRow| {
            (
                format!("{}/{}", r.reached, r.runs()),
                vec![r.reached.to_string()],
            )
        })
        .column(
            "late collapses",
            &["late_collapses"],
            |r: &StatisticsRow| {
                (
                    format!("{}/{}", r.collapses, r.runs()),
                    vec![r.collapses.to_string()],
                )
            },
        )
        .table(&rows);
    let lengths: Vec<usize> = cells
        .iter()
        .flat_map(|c| c.times().into_iter().map(|t| t.length))
        .collect();
    let intro = format!(
        "# Statistics of the runs\n\nLate-stage score: the median R_f of each run over the late stage ({}). Across runs: mean and \
         IQM with {pct} percentile intervals from {} bootstrap resamples of the cell's runs (rliable's stratified bootstrap, one \
         stratum per cell). Episodes to {}: Kaplan-Meier over the cell's runs, the first episode whose trailing {}-episode mean of \
         R_f reaches it, with runs that never reach it censored at their length (a diverged run where it stopped); the median is the first episode by which half the \
         runs are estimated to have reached it (\"not reached\": half never did), its interval from {} resamples. A late collapse: \
         a run that reached {} and whose trailing mean then fell below {} in the late stage, or that diverged after reaching it. \
         Runs: finished and failed; the mean and IQM are over the finished ones, and a failed run scores worst in the probabilities \
         of improvement and the performance profile.{}\n\n",
        cfg.late_stage_text(&lengths),
        cfg.resamples(Resamples::Table),
        cfg.threshold,
        cfg.window,
        cfg.resamples(Resamples::KmMedian),
        cfg.threshold,
        cfg.collapse_below,
        readings_note_of(&cells, cfg),
    );
    let mut md = t.write_all(out, "statistics", &intro, "Statistics of the runs")?;

    // AERDPG against the others, per setting and p.
    md += &improvement(out, &cells, cfg)?;
    md += &verdicts(out, &cells, cfg)?;
    let seeds: Vec<SeedScores> = cells
        .iter()
        .map(|c| SeedScores {
            key: &c.key,
            p: c.p,
            scores: c
                .runs
                .iter()
                .zip(c.scores())
                .filter_map(|((r, _), s)| Some((r.config.as_ref()?.seed, s)))
                .collect(),
        })
        .collect();
    md += &seed_correlation::write(out, &seeds)?;
    // Tables this report does not write are removed, lest an earlier report's be read as its.
    remove_tables(
        out,
        &[
            "over_reference",
            "over_reference_across_p",
            "learners",
            "decomposition",
        ],
    )?;
    if !cfg.reference.is_empty() {
        md += &over_reference(out, &cells, cfg)?;
    }
    md += &learners(out, &cells, cfg)?;
    md += &decomposition(out, &cells, cfg)?;
    figures(out, &cells, cfg)?;
    Ok(md)
}

/// [`crate::report::cells::readings_note`] of the cells' runs.
fn readings_note_of(cells: &[CellRuns], cfg: &ReportConfig) -> String {
    let runs = cells.iter().flat_map(|c| c.runs.iter().map(|(r, _)| *r));
    crate::report::cells::readings_note(runs, cfg.units)
}

/// The cell of algorithm `a` with the same setting, p and learner as `c`.
fn same_cell<'a>(
    cells: &'a [CellRuns<'a>],
    c: &CellRuns,
    a: Algorithm,
) -> Option<&'a CellRuns<'a>> {
    cells.iter().find(|o| {
        o.key.setting == c.key.setting
            && o.p == c.p
            && o.key.algorithm() == a
            && o.key.same_learner(&c.key)
    })
}

/// The leading columns that name the cells' settings and p (and the algorithm, when
/// `algorithm`).
fn cell_columns(cells: &[CellRuns], algorithm: bool) -> CellColumns {
    let keys: Vec<&CellKey> = cells.iter().map(|c| &c.key).collect();
    CellColumns::of(&keys, algorithm)
}

/// Removes the `.md`, `.csv` and `.tex` of each table `stem` from `out`, where they exist.
fn remove_tables(out: &Path, stems: &[&str]) -> std::io::Result<()> {
    for stem in stems {
        for ext in ["md", "csv", "tex"] {
            crate::fsutil::remove_if_exists(&out.join(format!("{stem}.{ext}")))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{km_median_ci, sooner, ReportConfig, RunMetrics, Time};
    use crate::report::stats::probability_of_improvement;

    #[test]
    fn reaching_sooner_ranks_reached_runs_first_and_ties_the_censored() {
        let run = |episodes_to_threshold| RunMetrics {
            average_reward: -30.0,
            reward_variance: 40.0,
            late_median: -30.0,
            late_trailing_min: f64::NAN,
            episodes_to_threshold,
            episodes: 2000,
            episodes_to_threshold_raw: episodes_to_threshold,
        };
        // Reached at 500 beats reached at 1500 beats reached at 2000 beats never.
        let v: Vec<f64> = [Some(500), Some(1500), Some(2000), None]
            .map(|e| sooner(&run(e)))
            .to_vec();
        assert!(v.windows(2).all(|w| w[0] > w[1]), "{v:?}");
        // Two runs that never reached it tie: P = 1/2.
        let never = [sooner(&run(None))];
        assert_eq!(probability_of_improvement(&never, &never), 0.5);
    }

    fn times(events: &[Option<usize>]) -> Vec<Time> {
        events
            .iter()
            .map(|&event| Time {
                event,
                length: 2000,
            })
            .collect()
    }

    #[test]
    fn km_median_interval_is_the_percentile_rule_of_resampled_medians() {
        let cfg = ReportConfig::default();
        // Every run at episode 600: every resample's median is 600.
        let same = times(&[Some(600); 6]);
        assert_eq!(km_median_ci(&same, &cfg), (Some(600.0), Some(600.0)));
        // Half the runs never reach it: many resamples have no median, so the upper bound is
        // "not reached"; the lower one is a reached episode.
        let half = times(&[Some(500), Some(700), Some(900), None, None, None]);
        let (lo, hi) = km_median_ci(&half, &cfg);
        assert_eq!(hi, None);
        assert!(lo.is_some_and(|e| (500.0..=900.0).contains(&e)), "{lo:?}");
        // No run, or no resample: no interval.
        assert_eq!(km_median_ci(&[], &cfg), (None, None));
        let none = ReportConfig {
            bootstrap_reps: 0,
            ..ReportConfig::default()
        };
        assert_eq!(km_median_ci(&half, &none), (None, None));
    }
}
