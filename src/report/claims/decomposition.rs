//! `decomposition`: LAP taken apart (issue 47), where a report holds TD3 under uniform and LAP
//! sampling with both MSE and Huber losses at one p. Sampling x loss read as a 2 x 2 (each
//! factor's effect under each level of the other and averaged over it, and their
//! interaction), PAL under uniform sampling against LAP + Huber (the equivalence in
//! expectation of Fujimoto, Meger and Precup 2020, read as an interval on P), and the paper's
//! learner with LAP against it with the paper's samplers; on the late-stage score and on the
//! episodes to the threshold, one family of comparisons.

use std::path::Path;

use super::effects::{self, square_contrasts};
use super::figures::curves_of;
use super::{sooner, CellRuns};
use crate::agent::LossKind;
use crate::replay::Algorithm;
use crate::report::columns::{decisions_note, improvement_columns};
use crate::report::comparison::{decided, Decided, Improvement, Words};
use crate::report::format::pretty;
use crate::report::settings::{ReportConfig, Resamples};
use crate::report::stats::{bootstrap, percentile_interval, probability_of_improvement};

/// What a run is scored by in a comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Measure {
    /// Its late-stage score, median R_f over the late stage (a failed run scores worst).
    Score,
    /// How soon it reached the threshold ([`sooner`]).
    Sooner,
}

impl Measure {
    fn name(self) -> &'static str {
        match self {
            Measure::Score => "late-stage score",
            Measure::Sooner => "reaches the threshold sooner",
        }
    }

    pub(super) fn code(self) -> &'static str {
        match self {
            Measure::Score => "score",
            Measure::Sooner => "sooner",
        }
    }

    fn values(self, c: &CellRuns) -> Vec<f64> {
        match self {
            Measure::Score => c.scores(),
            Measure::Sooner => c.runs.iter().map(|(_, m)| sooner(m)).collect(),
        }
    }

    /// Its name on the measured scale.
    pub(super) fn measured_name(self) -> &'static str {
        match self {
            Measure::Score => "late-stage score",
            Measure::Sooner => "episodes to the threshold (restricted mean)",
        }
    }

    /// Every run's value in `cells` on the measured scale, in the cells' order: the late-stage
    /// score (a failed run leaves its cell's mean undefined), or the episodes to the threshold
    /// with a run that never reaches it counted at the longest run's length. Where every run
    /// has that length, the mean is the restricted mean (the area under the Kaplan-Meier curve
    /// up to it); a failed run, which stopped early, counts as one that never reaches.
    pub(super) fn measured(self, cells: &[&CellRuns]) -> Vec<Vec<f64>> {
        let length = cells
            .iter()
            .flat_map(|c| c.runs.iter().map(|(_, m)| m.episodes))
            .max()
            .unwrap_or(0) as f64;
        cells
            .iter()
            .map(|c| match self {
                Measure::Score => c.scores(),
                Measure::Sooner => c
                    .runs
                    .iter()
                    .map(|(_, m)| m.episodes_to_threshold.map_or(length, |e| e as f64))
                    .collect(),
            })
            .collect()
    }
}

/// The effective loss of a cell's runs (None if they differ or have no config).
fn loss(c: &CellRuns) -> Option<LossKind> {
    let mut kinds = c
        .runs
        .iter()
        .map(|(r, _)| r.config.as_ref().map(|k| k.critic_loss_kind()));
    let first = kinds.next()??;
    kinds.all(|k| k == Some(first)).then_some(first)
}

/// The one cell at `p` of the learner (`td3`), sampler and loss, if there is exactly one.
fn cell<'a>(
    cells: &'a [CellRuns<'a>],
    p: f64,
    td3: bool,
    sampler: Algorithm,
    loss_kind: Option<LossKind>,
) -> Option<&'a CellRuns<'a>> {
    let mut found = cells.iter().filter(|c| {
        c.p == p
            && c.key.learns_with_td3() == td3
            && c.key.algorithm() == sampler
            && loss_kind.is_none_or(|l| loss(c) == Some(l))
    });
    let one = found.next()?;
    found.next().is_none().then_some(one)
}

/// A cell's name in the table: learner, sampler and loss.
fn name(c: &CellRuns) -> String {
    let l = match loss(c) {
        Some(LossKind::Mse) => "MSE",
        Some(LossKind::Huber) => "Huber",
        Some(LossKind::Pal) => "PAL",
        None => "mixed losses",
    };
    format!("{} + {l}", c.key.algorithm_label())
}

/// One row: what is compared, on which measure.
struct Compared {
    measure: Measure,
    what: &'static str,
    first: String,
    second: String,
}

type Row = Decided<Compared>;

const WORDS: Words = Words {
    better: "first better",
    worse: "second better",
};

/// The 2 x 2's four TD3 cells at p: (uniform, MSE), (uniform, Huber), (LAP, MSE), (LAP, Huber).
type Square<'a> = [&'a CellRuns<'a>; 4];

fn square<'a>(cells: &'a [CellRuns<'a>], p: f64) -> Option<Square<'a>> {
    let at = |s, l| cell(cells, p, true, s, Some(l));
    Some([
        at(Algorithm::Ddpg, LossKind::Mse)?,
        at(Algorithm::Ddpg, LossKind::Huber)?,
        at(Algorithm::Lap, LossKind::Mse)?,
        at(Algorithm::Lap, LossKind::Huber)?,
    ])
}

/// The interaction on `measure`: P(LAP + Huber > LAP + MSE) - P(uniform + Huber > uniform +
/// MSE), the loss's effect under LAP minus under uniform, with its percentile interval over
/// resamples of the four cells.
fn interaction(sq: &Square, measure: Measure, cfg: &ReportConfig) -> (f64, f64, f64) {
    let v: Vec<Vec<f64>> = sq.iter().map(|c| measure.values(c)).collect();
    let of = |v: &[Vec<f64>]| {
        probability_of_improvement(&v[3], &v[2]) - probability_of_improvement(&v[1], &v[0])
    };
    let samples: Vec<&[f64]> = v.iter().map(|s| &s[..]).collect();
    let reps = cfg.resamples(Resamples::Table);
    let stats = bootstrap(&samples, reps, cfg.bootstrap_seed, |s| of(s));
    let (lo, hi) = percentile_interval(&stats, cfg.confidence);
    (of(&v), lo, hi)
}

/// `decomposition.{md,csv,tex}` for every p with the 2 x 2's four TD3 cells; nothing where no
/// p has them.
pub(super) fn decomposition(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let mut ps: Vec<f64> = cells.iter().map(|c| c.p).collect();
    ps.sort_by(f64::total_cmp);
    ps.dedup();
    let mut compared: Vec<(Compared, Improvement)> = Vec::new();
    let mut interactions = String::new();
    let mut units = Vec::new();
    let mut panels = Vec::new();
    for &p in &ps {
        let Some(sq) = square(cells, p) else { continue };
        let [uni_mse, uni_huber, lap_mse, lap_huber] = sq;
        let pal = cell(cells, p, true, Algorithm::Ddpg, Some(LossKind::Pal));
        let paper_lap = cell(cells, p, false, Algorithm::Lap, None);
        // The paper's learner under each of the paper's samplers, with their own loss.
        let paper_samplers: Vec<&CellRuns> =
            [Algorithm::Ddpg, Algorithm::PerDdpg, Algorithm::Aerdpg]
                .into_iter()
                .filter_map(|s| cell(cells, p, false, s, Some(LossKind::Mse)))
                .collect();
        let with_pal: Vec<&CellRuns> = sq.iter().copied().chain(pal).collect();
        let names: Vec<String> = with_pal.iter().map(|c| name(c)).collect();
        let contrasts = square_contrasts(&names, pal.is_some());
        for measure in [Measure::Score, Measure::Sooner] {
            units.extend(effects::effects(p, measure, &with_pal, &contrasts, cfg));
        }
        panels.push((
            format!("TD3, p = {p}: sampling x loss"),
            with_pal.iter().map(|c| (name(c), *c)).collect(),
        ));
        if let Some(paper_lap) = paper_lap {
            panels.push((
                format!("the paper's learner, p = {p}"),
                std::iter::once(paper_lap)
                    .chain(paper_samplers.iter().copied())
                    .map(|c| (name(c), c))
                    .collect(),
            ));
        }
        for measure in [Measure::Score, Measure::Sooner] {
            let v = |c: &CellRuns| measure.values(c);
            let pair = |what, first: &CellRuns, second: &CellRuns| {
                let row = Compared {
                    measure,
                    what,
                    first: name(first),
                    second: name(second),
                };
                (row, Improvement::of(&v(first), &v(second), cfg))
            };
            // A factor's effect averaged over the other's two levels (two strata).
            let averaged =
                |what, first: &str, second: &str, strata: [(&CellRuns, &CellRuns); 2]| {
                    let strata: Vec<(Vec<f64>, Vec<f64>)> =
                        strata.iter().map(|(a, b)| (v(a), v(b))).collect();
                    let row = Compared {
                        measure,
                        what,
                        first: first.into(),
                        second: second.into(),
                    };
                    (row, Improvement::across(&strata, cfg))
                };
            compared.extend([
                pair("loss: Huber over MSE, uniform sampling", uni_huber, uni_mse),
                pair("loss: Huber over MSE, LAP sampling", lap_huber, lap_mse),
                averaged(
                    "loss: Huber over MSE, averaged over sampling",
                    "Huber",
                    "MSE",
                    [(uni_huber, uni_mse), (lap_huber, lap_mse)],
                ),
                pair("sampling: LAP over uniform, MSE", lap_mse, uni_mse),
                pair("sampling: LAP over uniform, Huber", lap_huber, uni_huber),
                averaged(
                    "sampling: LAP over uniform, averaged over loss",
                    "LAP",
                    "uniform",
                    [(lap_mse, uni_mse), (lap_huber, uni_huber)],
                ),
            ]);
            if let Some(pal) = pal {
                compared.push(pair(
                    "PAL under uniform against LAP + Huber",
                    pal,
                    lap_huber,
                ));
            }
            if let Some(paper_lap) = paper_lap {
                for other in &paper_samplers {
                    let what = "the paper's learner: LAP against its sampler";
                    compared.push(pair(what, paper_lap, other));
                }
            }
            let (d, lo, hi) = interaction(&sq, measure, cfg);
            interactions += &format!(
                "- p = {p}, {}: {} [{}, {}]\n",
                measure.name(),
                pretty(Some(d), 2),
                pretty(Some(lo), 2),
                pretty(Some(hi), 2)
            );
        }
    }
    if compared.is_empty() {
        return Ok(String::new());
    }
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let rows: Vec<Row> = decided(compared, WORDS, cfg);
    let columns = crate::report::table::Columns::new()
        .column("measure", &["measure"], |r: &Row| {
            (r.of.measure.name().into(), vec![r.of.measure.code().into()])
        })
        .column("comparison", &["comparison"], |r: &Row| {
            (r.of.what.into(), vec![r.of.what.into()])
        })
        .column("first", &["first"], |r: &Row| {
            (r.of.first.clone(), vec![r.of.first.clone()])
        })
        .column("second", &["second"], |r: &Row| {
            (r.of.second.clone(), vec![r.of.second.clone()])
        });
    let t = improvement_columns(
        columns,
        format!("P(first > second) [{pct} CI]"),
        &["p_better", "p_better_ci_low", "p_better_ci_high"],
    )
    .table(&rows);
    let intro = format!(
        "# LAP taken apart: sampling x loss\n\nTD3 under uniform and LAP sampling, each with the MSE and the Huber loss, read \
         as a 2 x 2: each factor's effect under each level of the other, and averaged over it (P averaged over the two \
         strata, a stratified bootstrap); PAL under uniform sampling against LAP + Huber, whose expected gradients are equal \
         (read the large-effect column: \"ruled out both ways\" is the equivalence within P in (0.25, 0.75)); and the paper's \
         learner with LAP against it with each of the paper's samplers. Two measures: the late-stage score (median R_f over \
         the late stage; a failed run scores worst) and reaching {} sooner (the first episode whose trailing mean reaches it; \
         a run that never does ties with any other that never does). {pct} percentile intervals from {} bootstrap resamples. \
         {}\n\nThe interaction, the loss's effect under LAP minus under uniform (P(LAP + Huber > LAP + MSE) - P(uniform + \
         Huber > uniform + MSE), an interval over resamples of the four cells; 0 inside: no interaction shown on this scale, which \
         saturates when one loss wins every pair under both samplings: `decomposition_units.md` gives each effect's \
         size):\n\n\
         {interactions}\n",
        cfg.threshold,
        cfg.resamples(Resamples::Table),
        decisions_note(cfg, rows.len()),
    );
    let md = t.write_all(out, "decomposition", &intro, "LAP taken apart")?;
    let units_md = effects::write(out, &units, cfg)?;
    curves_of(out, "decomposition", &panels, cfg)?;
    Ok(format!("\n{md}\n{units_md}"))
}
