//! `over_reference` and `over_reference_across_p`: every setting against the reference
//! setting (`report.reference`), per p and averaged over p.

use std::path::Path;

use super::{cell_columns, readings_note_of, CellRuns};
use crate::report::cells::CellKey;
use crate::report::columns::{decisions_note, improvement_columns};
use crate::report::comparison::{decided, Decided, Improvement, Words};
use crate::report::settings::{ReportConfig, Resamples};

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

/// A row of `over_reference`: a cell against the reference's cell of the same algorithm and p.
type Row<'a> = Decided<&'a CellRuns<'a>>;

/// What a row of `over_reference_across_p` compares: a setting and algorithm against the
/// reference, averaged over the values `ps` of p at which both ran (`cell` is its first cell).
struct Across<'a> {
    cell: &'a CellRuns<'a>,
    ps: Vec<f64>,
}

type AcrossRow<'a> = Decided<Across<'a>>;

/// `over_reference.{md,csv,tex}`: per algorithm and p, the probability that a run of each
/// setting scores higher than a run of the reference setting (`report.reference`).
pub(super) fn over_reference(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut rows = Vec::new();
    for c in cells.iter().filter(|c| !c.key.setting.is(&cfg.reference)) {
        let Some(base) = reference_cell(cells, c, cfg) else {
            continue;
        };
        rows.push((c, Improvement::of(&c.scores(), &base.scores(), cfg)));
    }
    let rows = decided(rows, SETTING_WORDS, cfg);
    let columns = cell_columns(cells, true).leading(|r: &Row| (&r.of.key, r.of.p));
    let t = improvement_columns(
        columns,
        format!("P(setting > {}) [{pct} CI]", cfg.reference),
        &["poi_over_reference", "ci_low", "ci_high"],
    )
    .table(&rows);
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
         family-wise column allows for. {}{}\n\n",
        cfg.reference,
        cfg.resamples(Resamples::Table),
        decisions_note(cfg, rows.len()),
        readings_note_of(cells, cfg),
    );
    let mut md = t.write_all(
        out,
        "over_reference",
        &intro,
        "Probability of improvement over the reference",
    )?;
    md += &over_reference_across_p(out, cells, cfg)?;
    Ok(md)
}

/// `over_reference_across_p.{md,csv,tex}`: per algorithm and setting measured at two or more
/// p, the probability of improvement over the reference averaged over those p, with a
/// stratified-bootstrap interval (rliable's aggregate across tasks). With 5 seeds a cell one
/// p rarely decides; three p together are 15 runs a side, and each p weighs the same however
/// hard it is. Nothing is written for a sweep at a single p.
pub(super) fn over_reference_across_p(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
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
        rows.push((Across { cell: c, ps }, Improvement::across(&strata, cfg)));
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    let rows = decided(rows, SETTING_WORDS, cfg);
    let columns = cell_columns(cells, true)
        .without_p()
        .leading(|r: &AcrossRow| (&r.of.cell.key, r.of.cell.p))
        .column(
            "p",
            &["p_values", "runs_setting", "runs_reference"],
            |r: &AcrossRow| {
                let p_text = |sep: &str| {
                    r.of.ps
                        .iter()
                        .map(|p| p.to_string())
                        .collect::<Vec<_>>()
                        .join(sep)
                };
                let (n, m) = r.better.runs();
                (
                    p_text(", "),
                    vec![p_text(";"), n.to_string(), m.to_string()],
                )
            },
        );
    let t = improvement_columns(
        columns,
        format!("average P(setting > {}) [{pct} CI]", cfg.reference),
        &["average_poi_over_reference", "ci_low", "ci_high"],
    )
    .table(&rows);
    let intro = format!(
        "\n# Probability of improvement over {}, across p\n\nThe probability of improvement of the table above \
         (late-stage score, same algorithm and p, ties one half) averaged over the values of p at which both the setting \
         and the reference ran, each p weighing the same (rliable's average probability of improvement across tasks). \
         {pct} percentile intervals from {} stratified bootstrap resamples: every cell's runs resampled on their own. {}{}\n\n",
        cfg.reference,
        cfg.resamples(Resamples::Table),
        decisions_note(cfg, rows.len()),
        readings_note_of(cells, cfg),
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
