//! The statistics a reviewer asks of Table 2 (rliable, Agarwal et al. 2021, as the reference):
//! per cell the mean and IQM of the late-stage score with stratified-bootstrap intervals,
//! episodes to the threshold as Kaplan-Meier with censoring (its median and interval), the
//! share of late collapses; per p and setting the probability that AERDPG improves on DDPG
//! and on PER-DDPG; the Kaplan-Meier and performance-profile figures.

use std::path::Path;

use super::cells::{cells, CellColumns, CellKey};
use super::comparison::{
    decision_csv_headers, decision_headers, decisions_note, Decisions, Improvement, Words,
};
use super::figures::{color, palette, save, Axes, Band, Panel};
use super::metrics::RunMetrics;
use super::pairing::SeedScores;
use super::runs::RunInfo;
use super::stats::{bootstrap_ci, iqm, mean, performance_profile};
use super::survival::{kaplan_meier, km_median, reached_by, Time};
use super::table::{pretty, raw, Table};
use super::ReportConfig;
use crate::experiment::RunState;
use crate::replay::Algorithm;
use crate::rng::RunRng;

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

/// The KM median's bootstrap interval (resampling the cell's runs); `None` bounds mean "not
/// reached by half the runs within their length".
fn km_median_ci(
    times: &[Time],
    cfg: &ReportConfig,
    rng: &mut RunRng,
) -> (Option<usize>, Option<usize>) {
    use rand::RngExt;
    let reps = cfg.bootstrap_reps.min(2000);
    if times.is_empty() || reps == 0 {
        return (None, None);
    }
    let mut medians: Vec<f64> = (0..reps)
        .map(|_| {
            let sample: Vec<Time> = (0..times.len())
                .map(|_| times[rng.random_range(0..times.len())])
                .collect();
            km_median(&sample).map_or(f64::INFINITY, |e| e as f64)
        })
        .collect();
    medians.sort_by(f64::total_cmp);
    let tail = (1.0 - cfg.confidence) / 2.0;
    let q = |f: f64| {
        let v = medians[((f * (reps - 1) as f64).round() as usize).min(reps - 1)];
        v.is_finite().then_some(v as usize)
    };
    (q(tail), q(1.0 - tail))
}

fn episodes_text(e: Option<usize>) -> String {
    e.map_or("not reached".into(), |e| e.to_string())
}

/// Writes `statistics`, `improvement`, `verdicts` and, with `report.reference` set,
/// `over_reference` and `over_reference_across_p` (each as `.md`, `.csv` and `.tex`), and the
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
    let mut rng: RunRng = rand::SeedableRng::seed_from_u64(cfg.bootstrap_seed);
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let keys: Vec<&CellKey> = cells.iter().map(|c| &c.key).collect();
    let columns = CellColumns::of(&keys, true);

    // Per cell.
    let mut t = Table {
        headers: columns.headers(),
        csv_headers: columns.csv_headers(),
        ..Table::default()
    };
    t.headers.extend([
        "runs".to_string(),
        format!("late-stage score, mean [{pct} CI]"),
        format!("IQM [{pct} CI]"),
        format!(
            "episodes to {} (Kaplan-Meier median [{pct} CI])",
            cfg.threshold
        ),
        "reached".into(),
        "late collapses".into(),
    ]);
    t.csv_headers.extend(
        [
            "runs",
            "score_mean",
            "score_mean_ci_low",
            "score_mean_ci_high",
            "score_iqm",
            "score_iqm_ci_low",
            "score_iqm_ci_high",
            "km_median_episodes",
            "km_median_ci_low",
            "km_median_ci_high",
            "reached",
            "late_collapses",
        ]
        .map(String::from),
    );
    for c in &cells {
        let scores = c.finished_scores();
        let (mlo, mhi) = bootstrap_ci(&scores, mean, cfg.bootstrap_reps, cfg.confidence, &mut rng);
        let (ilo, ihi) = bootstrap_ci(&scores, iqm, cfg.bootstrap_reps, cfg.confidence, &mut rng);
        let times = c.times();
        let median = km_median(&times);
        let (klo, khi) = km_median_ci(&times, cfg, &mut rng);
        let reached = c
            .runs
            .iter()
            .filter(|(_, m)| m.episodes_to_threshold.is_some())
            .count();
        let collapses = c.collapses(s);
        let n = c.runs.len();
        let mut row = columns.pretty(&c.key, c.p);
        row.extend([
            n.to_string(),
            format!(
                "{} [{}, {}]",
                pretty(Some(mean(&scores)), 2),
                pretty(Some(mlo), 2),
                pretty(Some(mhi), 2)
            ),
            format!(
                "{} [{}, {}]",
                pretty(Some(iqm(&scores)), 2),
                pretty(Some(ilo), 2),
                pretty(Some(ihi), 2)
            ),
            format!(
                "{} [{}, {}]",
                episodes_text(median),
                episodes_text(klo),
                episodes_text(khi)
            ),
            format!("{reached}/{n}"),
            format!("{collapses}/{n}"),
        ]);
        t.pretty.push(row);
        let opt = |e: Option<usize>| e.map_or(String::new(), |e| e.to_string());
        let mut r = columns.raw(&c.key, c.p);
        r.extend([
            n.to_string(),
            raw(Some(mean(&scores))),
            raw(Some(mlo)),
            raw(Some(mhi)),
            raw(Some(iqm(&scores))),
            raw(Some(ilo)),
            raw(Some(ihi)),
            opt(median),
            opt(klo),
            opt(khi),
            reached.to_string(),
            collapses.to_string(),
        ]);
        t.raw.push(r);
    }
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
         of improvement and the performance profile.\n\n",
        cfg.late_stage_text(&lengths),
        cfg.bootstrap_reps,
        cfg.threshold,
        cfg.window,
        cfg.bootstrap_reps.min(2000),
        cfg.threshold,
        cfg.collapse_below,
    );
    let mut md = t.write_all(out, "statistics", &intro, "Statistics of the runs")?;

    // AERDPG against the others, per setting and p.
    md += &improvement(out, &cells, cfg, &mut rng)?;
    md += &verdicts(out, &cells, cfg, &mut rng)?;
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
    md += &super::pairing::write(out, &seeds)?;
    // Tables this report does not write are removed, lest an earlier report's be read as its.
    remove_tables(out, &["over_reference", "over_reference_across_p"])?;
    if !cfg.reference.is_empty() {
        md += &over_reference(out, &cells, cfg, &mut rng)?;
    }
    figures(out, &cells, cfg, &mut rng)?;
    Ok(md)
}

/// The comparisons of the improvement table, (first, other): the paper's (AERDPG against
/// DDPG and PER-DDPG), then LAP's against both and against AERDPG, where a plan has LAP.
const COMPARISONS: [(Algorithm, Algorithm); 5] = [
    (Algorithm::Aerdpg, Algorithm::Ddpg),
    (Algorithm::Aerdpg, Algorithm::PerDdpg),
    (Algorithm::Aerdpg, Algorithm::Lap),
    (Algorithm::Lap, Algorithm::Ddpg),
    (Algorithm::Lap, Algorithm::PerDdpg),
];

/// `improvement.{md,csv,tex}`: per setting and p, the probability that a run of one algorithm
/// has a higher late-stage score than a run of another ([`COMPARISONS`]), and what it decides.
fn improvement(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
    rng: &mut RunRng,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut rows = Vec::new();
    for c in cells {
        for (_, other) in COMPARISONS.iter().filter(|(f, _)| *f == c.key.algorithm()) {
            let Some(o) = same_cell(cells, c, *other) else {
                continue;
            };
            rows.push((c, o, Improvement::of(&c.scores(), &o.scores(), cfg, rng)));
        }
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    // The paper's comparisons alone keep the paper's words (AERDPG against the other).
    let only_aerdpg = rows
        .iter()
        .all(|(c, ..)| c.key.algorithm() == Algorithm::Aerdpg);
    let first = if only_aerdpg { "AERDPG" } else { "the first" };
    let (settings, mut t) = cell_table(cells, false);
    if !only_aerdpg {
        t.headers.push("first".to_string());
        t.csv_headers.push("first".to_string());
    }
    t.headers.extend([
        format!("{} against", if only_aerdpg { "AERDPG" } else { "first" }),
        format!("P({first} > the other) [{pct} CI]"),
    ]);
    t.headers.extend(decision_headers());
    t.csv_headers
        .extend(["other", "p_better", "p_better_ci_low", "p_better_ci_high"].map(String::from));
    t.csv_headers.extend(decision_csv_headers());
    let family: Vec<&Improvement> = rows.iter().map(|(.., i)| i).collect();
    let words = Words {
        better: if only_aerdpg {
            "AERDPG better"
        } else {
            "the first better"
        },
        worse: "the other better",
    };
    let decisions = Decisions::of(&family, words, cfg);
    for ((c, o, i), (dp, dr)) in rows
        .iter()
        .zip(decisions.pretty.into_iter().zip(decisions.raw))
    {
        let mut row = settings.pretty(&c.key, c.p);
        let mut r = settings.raw(&c.key, c.p);
        if !only_aerdpg {
            row.push(c.key.algorithm_label());
            r.push(c.key.algorithm().name().to_string());
        }
        row.extend([o.key.algorithm_label(), i.cell.clone()]);
        row.extend(dp);
        t.pretty.push(row);
        r.push(o.key.algorithm().name().to_string());
        r.extend(i.raw());
        r.extend(dr);
        t.raw.push(r);
    }
    let (x, run_of) = if only_aerdpg {
        ("P(AERDPG > X)", "a run of AERDPG")
    } else {
        ("P(A > X)", "a run of the first algorithm A")
    };
    let intro = format!(
        "# Probability of improvement\n\n{x}: the probability that {run_of} has a higher late-stage score \
         (median R_f over the late stage) than a run of X in the same cell of the plan, ties counting one half (the \
         Mann-Whitney U statistic over n m). 0.5: no difference. {pct} percentile intervals from {} bootstrap resamples, \
         each algorithm's runs resampled on their own. {}\n\n",
        cfg.bootstrap_reps,
        decisions_note(cfg, rows.len()),
    );
    let md = t.write_all(out, "improvement", &intro, "Probability of improvement")?;
    Ok(format!("\n{md}"))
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

/// An empty table whose first columns name the cells' settings and p (and the algorithm, when
/// `algorithm`).
fn cell_table(cells: &[CellRuns], algorithm: bool) -> (CellColumns, Table) {
    let keys: Vec<&CellKey> = cells.iter().map(|c| &c.key).collect();
    table_with(CellColumns::of(&keys, algorithm))
}

/// An empty table whose first columns are `columns`.
fn table_with(columns: CellColumns) -> (CellColumns, Table) {
    let t = Table {
        headers: columns.headers(),
        csv_headers: columns.csv_headers(),
        ..Table::default()
    };
    (columns, t)
}

/// One of the paper's Table 2 claims for AERDPG against another algorithm.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Claim {
    /// Reaches the threshold in fewer episodes.
    Sooner,
    /// Has a higher average reward over the late stage.
    HigherReward,
    /// Has a lower reward variance over the late stage.
    LowerVariance,
}

impl Claim {
    const ALL: [Claim; 3] = [Claim::Sooner, Claim::HigherReward, Claim::LowerVariance];

    fn text(self, threshold: f64) -> String {
        match self {
            Claim::Sooner => format!("reaches {threshold} sooner"),
            Claim::HigherReward => "higher average reward".into(),
            Claim::LowerVariance => "lower reward variance".into(),
        }
    }

    /// A run's value for the claim, higher meaning better for it (so that one probability of
    /// improvement decides every claim): minus the episodes to the threshold, a run that never
    /// reached it (censored) behind every run that did and tied with the others (a run that
    /// diverged counts as reached if it reached the threshold first); the average reward; minus
    /// the variance. A failed run, or a value that is not a number, is worst.
    fn value(self, failed: bool, m: &RunMetrics) -> f64 {
        if failed && self != Claim::Sooner {
            return f64::NEG_INFINITY;
        }
        let v = match self {
            Claim::Sooner => m
                .episodes_to_threshold
                .map_or(f64::NEG_INFINITY, |e| -(e as f64)),
            Claim::HigherReward => m.average_reward,
            Claim::LowerVariance => -m.reward_variance,
        };
        if v.is_nan() {
            f64::NEG_INFINITY
        } else {
            v
        }
    }

    /// Whether the paper's own Table 2 puts AERDPG ahead: (AERDPG, other) as the paper gives
    /// them (average reward, variance, episodes).
    fn paper(self, aerdpg: (f64, f64, f64), other: (f64, f64, f64)) -> (f64, f64, bool) {
        match self {
            Claim::Sooner => (aerdpg.2, other.2, aerdpg.2 < other.2),
            Claim::HigherReward => (aerdpg.0, other.0, aerdpg.0 > other.0),
            Claim::LowerVariance => (aerdpg.1, other.1, aerdpg.1 < other.1),
        }
    }
}

/// `verdicts.{md,csv,tex}`: each of the paper's Table 2 claims for AERDPG (per setting, p and
/// other algorithm), the paper's own two numbers, the probability that an AERDPG run is better
/// by the claim's measure than a run of the other with its interval, and the verdict it gives.
fn verdicts(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
    rng: &mut RunRng,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let (settings, mut t) = cell_table(cells, false);
    t.headers.extend([
        "AERDPG ...".to_string(),
        "than".into(),
        "paper: AERDPG vs the other".into(),
        format!("P(an AERDPG run is better) [{pct} CI]"),
    ]);
    t.headers.extend(decision_headers());
    t.csv_headers.extend(
        [
            "claim",
            "other",
            "paper_aerdpg",
            "paper_other",
            "paper_aerdpg_ahead",
            "p_better",
            "p_better_ci_low",
            "p_better_ci_high",
            "runs_aerdpg",
            "runs_other",
        ]
        .map(String::from),
    );
    t.csv_headers.extend(decision_csv_headers());
    let mut rows = Vec::new();
    for a in cells
        .iter()
        .filter(|c| c.key.algorithm() == Algorithm::Aerdpg)
    {
        for other in [Algorithm::Ddpg, Algorithm::PerDdpg] {
            let Some(o) = same_cell(cells, a, other) else {
                continue;
            };
            for claim in Claim::ALL {
                let values = |c: &CellRuns| -> Vec<f64> {
                    c.runs
                        .iter()
                        .map(|(r, m)| claim.value(failed(r), m))
                        .collect()
                };
                let better = Improvement::of(&values(a), &values(o), cfg, rng);
                rows.push((a, o, claim, better));
            }
        }
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    let family: Vec<&Improvement> = rows.iter().map(|(.., i)| i).collect();
    let words = Words {
        better: "holds",
        worse: "does not hold (the other is better)",
    };
    let decisions = Decisions::of(&family, words, cfg);
    for ((a, o, claim, better), (dp, dr)) in rows
        .iter()
        .zip(decisions.pretty.into_iter().zip(decisions.raw))
    {
        let other = o.key.algorithm();
        let paper = super::paper::table2(Algorithm::Aerdpg, a.p)
            .zip(super::paper::table2(other, a.p))
            .map(|(pa, po)| claim.paper(pa, po));
        let digits = if *claim == Claim::Sooner { 0 } else { 2 };
        let paper_text = paper.map_or("n/a".to_string(), |(pa, po, ahead)| {
            let ahead = if ahead {
                "AERDPG ahead"
            } else {
                "the other ahead"
            };
            let (pa, po) = (pretty(Some(pa), digits), pretty(Some(po), digits));
            format!("{pa} vs {po} ({ahead})")
        });
        let mut row = settings.pretty(&a.key, a.p);
        row.extend([
            claim.text(cfg.threshold),
            o.key.algorithm_label(),
            paper_text,
            better.cell.clone(),
        ]);
        row.extend(dp);
        t.pretty.push(row);
        let mut r = settings.raw(&a.key, a.p);
        let (pa, po, ahead) = paper.map_or((None, None, String::new()), |(pa, po, ahead)| {
            (Some(pa), Some(po), ahead.to_string())
        });
        r.extend([
            format!("{claim:?}"),
            other.name().to_string(),
            raw(pa),
            raw(po),
            ahead,
        ]);
        r.extend(better.raw());
        let (n, m) = better.runs();
        r.extend([n.to_string(), m.to_string()]);
        r.extend(dr);
        t.raw.push(r);
    }
    let intro = format!(
        "\n# The paper's Table 2 claims, decided\n\nEach claim of the paper's Table 2 for AERDPG against DDPG and \
         PER-DDPG, with the paper's own two numbers, and from our runs the probability that an AERDPG run is better by the \
         claim's measure than a run of the other (the Mann-Whitney statistic over all pairs of runs, ties one half): \
         fewer episodes to {} (a run that never reaches it is behind every run that does: censored, not dropped), a higher \
         average reward, a lower reward variance (both over the late stage, as in Table 2); a failed run is worst on \
         reward and variance. {pct} percentile intervals from {} bootstrap resamples, each algorithm's runs resampled on \
         their own. The claim holds when the interval lies above 0.5 and does not hold when it lies below. {}\n\n",
        cfg.threshold,
        cfg.bootstrap_reps,
        decisions_note(cfg, rows.len()),
    );
    Ok(t.write_all(
        out,
        "verdicts",
        &intro,
        "The paper's Table 2 claims, decided",
    )?)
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

/// The cell of the reference setting (`report.reference`) that `c` is compared with: same
/// algorithm, same p, same everything but the reference's key.
fn reference_cell<'a>(
    cells: &'a [CellRuns<'a>],
    c: &CellRuns,
    cfg: &ReportConfig,
) -> Option<&'a CellRuns<'a>> {
    cells.iter().find(|b| {
        b.key.setting.is(&cfg.reference)
            && b.key
                .setting
                .same_apart_from(&c.key.setting, &cfg.reference)
            && b.p == c.p
            && b.key.algorithm() == c.key.algorithm()
            && b.key.same_learner(&c.key)
    })
}

/// `over_reference.{md,csv,tex}`: per algorithm and p, the probability that a run of each
/// setting scores higher than a run of the reference setting (`report.reference`).
fn over_reference(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
    rng: &mut RunRng,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let (columns, mut t) = cell_table(cells, true);
    t.headers
        .push(format!("P(setting > {}) [{pct} CI]", cfg.reference));
    t.headers.extend(decision_headers());
    t.csv_headers
        .extend(["poi_over_reference", "ci_low", "ci_high"].map(String::from));
    t.csv_headers.extend(decision_csv_headers());
    let mut rows = Vec::new();
    for c in cells.iter().filter(|c| !c.key.setting.is(&cfg.reference)) {
        let Some(base) = reference_cell(cells, c, cfg) else {
            continue;
        };
        rows.push((c, Improvement::of(&c.scores(), &base.scores(), cfg, rng)));
    }
    let family: Vec<&Improvement> = rows.iter().map(|(_, i)| i).collect();
    let decisions = Decisions::of(&family, SETTING_WORDS, cfg);
    for ((c, i), (dp, dr)) in rows
        .iter()
        .zip(decisions.pretty.into_iter().zip(decisions.raw))
    {
        let mut row = columns.pretty(&c.key, c.p);
        row.push(i.cell.clone());
        row.extend(dp);
        t.pretty.push(row);
        let mut r = columns.raw(&c.key, c.p);
        r.extend(i.raw());
        r.extend(dr);
        t.raw.push(r);
    }
    // A reference that names nothing was refused before (`with_reference_checked`); here only
    // the other settings may have no finished run yet.
    if t.pretty.is_empty() {
        return Ok(String::new());
    }
    let intro = format!(
        "\n# Probability of improvement over {}\n\nP(setting > reference): the probability that a run of the \
         setting has a higher late-stage score than a run of the reference setting, same algorithm and p (ties one half); \
         {pct} percentile intervals from {} bootstrap resamples, each setting's runs resampled on their own. Every \
         comparison here shares the reference's runs: a lucky or unlucky reference moves them all together, which the \
         family-wise column allows for. {}\n\n",
        cfg.reference,
        cfg.bootstrap_reps,
        decisions_note(cfg, rows.len()),
    );
    let mut md = t.write_all(
        out,
        "over_reference",
        &intro,
        "Probability of improvement over the reference",
    )?;
    md += &over_reference_across_p(out, cells, cfg, rng)?;
    Ok(md)
}

/// `over_reference_across_p.{md,csv,tex}`: per algorithm and setting measured at two or more
/// p, the probability of improvement over the reference averaged over those p, with a
/// stratified-bootstrap interval (rliable's aggregate across tasks). With 5 seeds a cell one
/// p rarely decides; three p together are 15 runs a side, and each p weighs the same however
/// hard it is. Nothing is written for a sweep at a single p.
fn over_reference_across_p(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
    rng: &mut RunRng,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let keys: Vec<&CellKey> = cells.iter().map(|c| &c.key).collect();
    let (columns, mut t) = table_with(CellColumns::of(&keys, true).without_p());
    t.headers.extend([
        "p".to_string(),
        format!("average P(setting > {}) [{pct} CI]", cfg.reference),
    ]);
    t.headers.extend(decision_headers());
    t.csv_headers.extend(
        [
            "p_values",
            "runs_setting",
            "runs_reference",
            "average_poi_over_reference",
            "ci_low",
            "ci_high",
        ]
        .map(String::from),
    );
    t.csv_headers.extend(decision_csv_headers());
    let mut done: Vec<&CellKey> = Vec::new();
    let mut rows = Vec::new();
    for c in cells.iter().filter(|c| !c.key.setting.is(&cfg.reference)) {
        // One row per setting, algorithm and learner, over its p.
        let same_group = |k: &CellKey| {
            k.setting == c.key.setting
                && k.algorithm() == c.key.algorithm()
                && k.same_learner(&c.key)
        };
        if done.iter().any(|k| same_group(k)) {
            continue;
        }
        done.push(&c.key);
        let mut ps: Vec<f64> = Vec::new();
        let mut strata: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for s in cells.iter().filter(|s| same_group(&s.key)) {
            let Some(base) = reference_cell(cells, s, cfg) else {
                continue;
            };
            ps.push(s.p);
            strata.push((s.scores(), base.scores()));
        }
        if strata.len() < 2 {
            continue;
        }
        rows.push((c, ps, Improvement::across(&strata, cfg, rng)));
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    let family: Vec<&Improvement> = rows.iter().map(|(.., i)| i).collect();
    let decisions = Decisions::of(&family, SETTING_WORDS, cfg);
    for ((c, ps, i), (dp, dr)) in rows
        .iter()
        .zip(decisions.pretty.into_iter().zip(decisions.raw))
    {
        let p_text = |sep: &str| {
            ps.iter()
                .map(|p| p.to_string())
                .collect::<Vec<_>>()
                .join(sep)
        };
        let mut row = columns.setting_pretty(&c.key);
        row.extend([p_text(", "), i.cell.clone()]);
        row.extend(dp);
        t.pretty.push(row);
        let (n, m) = i.runs();
        let mut r = columns.setting_raw(&c.key);
        r.extend([p_text(";"), n.to_string(), m.to_string()]);
        r.extend(i.raw());
        r.extend(dr);
        t.raw.push(r);
    }
    let intro = format!(
        "\n# Probability of improvement over {}, across p\n\nThe probability of improvement of the table above \
         (late-stage score, same algorithm and p, ties one half) averaged over the values of p at which both the setting \
         and the reference ran, each p weighing the same (rliable's average probability of improvement across tasks). \
         {pct} percentile intervals from {} stratified bootstrap resamples: every cell's runs resampled on their own. {}\n\n",
        cfg.reference,
        cfg.bootstrap_reps,
        decisions_note(cfg, rows.len()),
    );
    Ok(t.write_all(
        out,
        "over_reference_across_p",
        &intro,
        "Probability of improvement over the reference, across p",
    )?)
}

/// How the comparisons with the reference word their verdicts.
const SETTING_WORDS: Words = Words {
    better: "better than the reference",
    worse: "behind the reference",
};

/// Kaplan-Meier curves (share of runs that have reached the threshold by each episode) and
/// performance profiles (share of runs whose late-stage score exceeds tau), one panel per p.
fn figures(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
    rng: &mut RunRng,
) -> anyhow::Result<()> {
    use rand::RngExt;
    let mut ps: Vec<f64> = cells.iter().map(|c| c.p).collect();
    ps.sort_by(f64::total_cmp);
    ps.dedup();
    let one_setting = cells.iter().all(|c| c.key.setting == cells[0].key.setting);
    let colour = |i: usize, c: &CellRuns| {
        if one_setting {
            color(c.key.algorithm())
        } else {
            palette(i)
        }
    };
    let longest = cells
        .iter()
        .flat_map(|c| c.times().into_iter().map(|t| t.length))
        .max()
        .unwrap_or(1);
    let (lo_tau, hi_tau) = (-200.0, 0.0);
    let taus: Vec<f64> = (0..=((hi_tau - lo_tau) as usize))
        .map(|i| lo_tau + i as f64)
        .collect();
    let reps = cfg.bootstrap_reps.min(1000);
    let (mut km_panels, mut profile_panels) = (Vec::new(), Vec::new());
    for &p in &ps {
        let (mut km_bands, mut profile_bands) = (Vec::new(), Vec::new());
        for (i, c) in cells.iter().filter(|c| c.p == p).enumerate() {
            let label = format!("{} (n={})", c.key.label(), c.runs.len());
            let steps = kaplan_meier(&c.times());
            km_bands.push(Band {
                label: label.clone(),
                color: colour(i, c),
                points: (0..=longest)
                    .map(|e| {
                        let v = reached_by(&steps, e);
                        (v, v, v)
                    })
                    .collect(),
            });
            let scores = c.scores();
            let profile = performance_profile(&scores, &taus);
            let boots: Vec<Vec<f64>> = (0..reps)
                .map(|_| {
                    let sample: Vec<f64> = (0..scores.len())
                        .map(|_| scores[rng.random_range(0..scores.len())])
                        .collect();
                    performance_profile(&sample, &taus)
                })
                .collect();
            let tail = (1.0 - cfg.confidence) / 2.0;
            let points = (0..taus.len())
                .map(|k| {
                    let mut at: Vec<f64> = boots.iter().map(|b| b[k]).collect();
                    at.sort_by(f64::total_cmp);
                    (
                        profile[k],
                        crate::metrics::quantile(&at, tail),
                        crate::metrics::quantile(&at, 1.0 - tail),
                    )
                })
                .collect();
            profile_bands.push(Band {
                label,
                color: colour(i, c),
                points,
            });
        }
        km_panels.push(Panel {
            title: format!("p = {p}"),
            bands: km_bands,
        });
        profile_panels.push(Panel {
            title: format!("p = {p}"),
            bands: profile_bands,
        });
    }
    let km_label = format!("runs that reached {} (Kaplan-Meier)", cfg.threshold);
    save(
        &out.join("figures"),
        "episodes_to_threshold",
        &km_panels,
        &Axes {
            x_label: "episode",
            x_step: 1.0,
            x_origin: 0.0,
            y_label: &km_label,
            reference: Some(0.5),
            y_limits: (0.0, 1.0),
        },
    )?;
    save(
        &out.join("figures"),
        "performance_profile",
        &profile_panels,
        &Axes {
            x_label: "tau (late-stage median R_f)",
            x_step: 1.0,
            x_origin: lo_tau,
            y_label: "share of runs with score > tau",
            reference: None,
            y_limits: (0.0, 1.0),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::Claim;
    use crate::report::metrics::RunMetrics;
    use crate::report::stats::probability_of_improvement;

    fn run(episodes: Option<usize>, average_reward: f64, reward_variance: f64) -> RunMetrics {
        RunMetrics {
            average_reward,
            reward_variance,
            late_median: average_reward,
            late_trailing_min: f64::NAN,
            episodes_to_threshold: episodes,
            episodes: 2000,
            episodes_to_threshold_raw: episodes,
        }
    }

    /// Censored runs (never at the threshold) rank behind every run that reached it, whenever
    /// it did, and tie with each other; failed runs are worst on reward and variance.
    #[test]
    fn claim_values_rank_censored_and_failed_runs_as_a_reviewer_would() {
        let sooner = |e: Option<usize>| Claim::Sooner.value(false, &run(e, 0.0, 0.0));
        let (early, late, never) = (sooner(Some(500)), sooner(Some(1999)), sooner(None));
        assert!(early > late && late > never);
        assert_eq!(probability_of_improvement(&[late; 5], &[never; 5]), 1.0);
        assert_eq!(probability_of_improvement(&[never; 3], &[never; 4]), 0.5);
        assert_eq!(
            probability_of_improvement(&[early, never], &[late, never]),
            0.625
        );
        let good = run(Some(600), -20.0, 30.0);
        let not_a_number = run(Some(600), f64::NAN, f64::NAN);
        for claim in [Claim::HigherReward, Claim::LowerVariance] {
            assert_eq!(claim.value(false, &not_a_number), f64::NEG_INFINITY);
        }
        for claim in [Claim::HigherReward, Claim::LowerVariance] {
            assert!(claim.value(true, &good) < claim.value(false, &run(None, -1e9, 1e12)));
        }
        assert!(
            Claim::HigherReward.value(false, &good)
                > Claim::HigherReward.value(false, &run(None, -30.0, 1.0))
        );
        assert!(
            Claim::LowerVariance.value(false, &good)
                < Claim::LowerVariance.value(false, &run(None, -30.0, 1.0))
        );
        // The paper's own comparison: (average reward, variance, episodes).
        let (aerdpg, ddpg) = ((-16.2, 30.9, 647.0), (-18.4, 41.4, 732.0));
        assert!(Claim::ALL.iter().all(|c| c.paper(aerdpg, ddpg).2));
        assert!(Claim::ALL.iter().all(|c| !c.paper(ddpg, aerdpg).2));
    }
}
