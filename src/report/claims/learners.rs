//! `learners`: where a report holds cells of both learners (a TD3 study reported `--with`
//! Table 2), the probability that a run of TD3 with a sampler scores higher than a run of the
//! paper's learner with the same sampler, setting and p, and what the runs can decide of it.

use std::path::Path;

use super::{cell_columns, readings_note_of, CellRuns};
use crate::report::columns::{decisions_note, improvement_columns};
use crate::report::comparison::{decided, Decided, Improvement, Words};
use crate::report::settings::{ReportConfig, Resamples};

/// What a row of the learners table compares: a TD3 cell and the paper's learner's cell.
struct Pair<'a> {
    td3: &'a CellRuns<'a>,
    paper: &'a CellRuns<'a>,
}

type Row<'a> = Decided<Pair<'a>>;

const WORDS: Words = Words {
    better: "TD3 better",
    worse: "the paper's learner better",
};

/// `learners.{md,csv,tex}`: per TD3 cell with a counterpart of the paper's learner (same
/// sampler, setting and p), P(TD3 > the paper's learner) and its decision; nothing where the
/// report holds only one learner.
pub(super) fn learners(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut rows = Vec::new();
    for c in cells.iter().filter(|c| c.key.learns_with_td3()) {
        let paper = cells.iter().find(|o| {
            !o.key.learns_with_td3()
                && o.key.setting == c.key.setting
                && o.key.algorithm() == c.key.algorithm()
                && o.p == c.p
        });
        if let Some(paper) = paper {
            let better = Improvement::of(&c.scores(), &paper.scores(), cfg);
            rows.push((Pair { td3: c, paper }, better));
        }
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    let rows = decided(rows, WORDS, cfg);
    let columns = cell_columns(cells, false)
        .leading(|r: &Row| (&r.of.td3.key, r.of.td3.p))
        .column("cells", &["sampler"], |r: &Row| {
            let text = format!(
                "{} against {}",
                r.of.td3.key.algorithm_label(),
                r.of.paper.key.algorithm_label()
            );
            (text, vec![r.of.td3.key.algorithm().name().to_string()])
        })
        .column(
            "runs (TD3, paper's)",
            &["runs_td3", "runs_paper"],
            |r: &Row| {
                let (td3, paper) = r.better.runs();
                (
                    format!("{td3}, {paper}"),
                    vec![td3.to_string(), paper.to_string()],
                )
            },
        );
    let t = improvement_columns(
        columns,
        format!("P(TD3 > the paper's learner) [{pct} CI]"),
        &["p_better", "p_better_ci_low", "p_better_ci_high"],
    )
    .table(&rows);
    let intro = format!(
        "# TD3 against the paper's learner\n\nP(TD3 > the paper's learner): the probability that a run of TD3 with a \
         sampler has a higher late-stage score (median R_f over the late stage) than a run of the paper's learner (its \
         joint-layer critic, one critic, the actor on every update) with the same sampler, setting and p, ties counting \
         one half. The same sampler on both sides, so this is the learner's share of a difference, not the sampler's. \
         {pct} percentile intervals from {} bootstrap resamples, each learner's runs resampled on their own. {}{}\n\n",
        cfg.resamples(Resamples::Table),
        decisions_note(cfg, rows.len()),
        readings_note_of(cells, cfg),
    );
    let md = t.write_all(out, "learners", &intro, "TD3 against the paper's learner")?;
    Ok(format!("\n{md}"))
}
