//! `improvement`: the probability that a run of one algorithm has a higher late-stage score
//! than a run of another in the same cell of the plan, and what the runs can decide of it.

use std::path::Path;

use super::{cell_columns, readings_note_of, same_cell, CellRuns};
use crate::replay::Algorithm;
use crate::report::columns::{decisions_note, improvement_columns};
use crate::report::comparison::{decided, Decided, Improvement, Words};
use crate::report::settings::{ReportConfig, Resamples};

/// The comparisons of the improvement table, (first, other): the paper's (AERDPG against
/// DDPG and PER-DDPG), then LAP's against both and against AERDPG, where a plan has LAP.
const COMPARISONS: [(Algorithm, Algorithm); 5] = [
    (Algorithm::Aerdpg, Algorithm::Ddpg),
    (Algorithm::Aerdpg, Algorithm::PerDdpg),
    (Algorithm::Aerdpg, Algorithm::Lap),
    (Algorithm::Lap, Algorithm::Ddpg),
    (Algorithm::Lap, Algorithm::PerDdpg),
];

/// What a row of the improvement table compares: a run of `first` against a run of `other`
/// (same setting and p).
struct Pair<'a> {
    first: &'a CellRuns<'a>,
    other: &'a CellRuns<'a>,
}

type Row<'a> = Decided<Pair<'a>>;

/// `improvement.{md,csv,tex}`: per setting and p, the probability that a run of one algorithm
/// has a higher late-stage score than a run of another ([`COMPARISONS`]), and what it decides.
pub(super) fn improvement(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut rows = Vec::new();
    for c in cells {
        for (_, other) in COMPARISONS.iter().filter(|(f, _)| *f == c.key.algorithm()) {
            let Some(o) = same_cell(cells, c, *other) else {
                continue;
            };
            let better = Improvement::of(&c.scores(), &o.scores(), cfg);
            rows.push((Pair { first: c, other: o }, better));
        }
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    // The paper's comparisons alone keep the paper's words (AERDPG against the other).
    let only_aerdpg = rows
        .iter()
        .all(|(pair, _)| pair.first.key.algorithm() == Algorithm::Aerdpg);
    let first = if only_aerdpg { "AERDPG" } else { "the first" };
    let words = Words {
        better: if only_aerdpg {
            "AERDPG better"
        } else {
            "the first better"
        },
        worse: "the other better",
    };
    let rows = decided(rows, words, cfg);
    let mut columns = cell_columns(cells, false).leading(|r: &Row| (&r.of.first.key, r.of.first.p));
    if !only_aerdpg {
        columns = columns.column("first", &["first"], |r: &Row| {
            let a = &r.of.first.key;
            (a.algorithm_label(), vec![a.algorithm().name().to_string()])
        });
    }
    let columns = columns.column(
        format!("{} against", if only_aerdpg { "AERDPG" } else { "first" }),
        &["other"],
        |r: &Row| {
            let o = &r.of.other.key;
            (o.algorithm_label(), vec![o.algorithm().name().to_string()])
        },
    );
    let t = improvement_columns(
        columns,
        format!("P({first} > the other) [{pct} CI]"),
        &["p_better", "p_better_ci_low", "p_better_ci_high"],
    )
    .table(&rows);
    let (x, run_of) = if only_aerdpg {
        ("P(AERDPG > X)", "a run of AERDPG")
    } else {
        ("P(A > X)", "a run of the first algorithm A")
    };
    let intro = format!(
        "# Probability of improvement\n\n{x}: the probability that {run_of} has a higher late-stage score \
         (median R_f over the late stage) than a run of X in the same cell of the plan, ties counting one half (the \
         Mann-Whitney U statistic over n m). 0.5: no difference. {pct} percentile intervals from {} bootstrap resamples, \
         each algorithm's runs resampled on their own. {}{}\n\n",
        cfg.resamples(Resamples::Table),
        decisions_note(cfg, rows.len()),
        readings_note_of(cells, cfg),
    );
    let md = t.write_all(out, "improvement", &intro, "Probability of improvement")?;
    Ok(format!("\n{md}"))
}
