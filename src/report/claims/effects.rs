//! `decomposition_units`: the sampling x loss square of [`super::decomposition`] on the measured
//! scale. Each effect is a contrast of the four cells' means (the loss's effect under each
//! sampling and averaged over it, the sampling's likewise, the interaction as a difference of
//! differences), with a percentile interval over resamples of the cells. The P scale of the
//! decomposition table saturates: when Huber beats MSE in every pair under both samplings, both
//! P are 1 and their difference is 0 whatever the sizes, so only this scale can show an
//! interaction there.

use std::path::Path;

use super::decomposition::Measure;
use super::CellRuns;
use crate::report::format::{interval, raw};
use crate::report::settings::{ReportConfig, Resamples};
use crate::report::stats::{bootstrap, mean, percentile_interval};
use crate::report::table::Columns;

/// A linear contrast of cell means: its name and one weight per cell.
pub(super) struct Contrast {
    /// What it estimates.
    pub what: String,
    /// The weight of each cell's mean.
    pub weights: Vec<f64>,
}

impl Contrast {
    /// Whether it is one cell's mean (a single weight, 1), which an interval reads no verdict of.
    fn is_cell_mean(&self) -> bool {
        let nonzero: Vec<f64> = self.weights.iter().copied().filter(|w| *w != 0.0).collect();
        nonzero == [1.0]
    }

    fn of(&self, cells: &[Vec<f64>]) -> f64 {
        self.weights
            .iter()
            .zip(cells)
            .filter(|(w, _)| **w != 0.0)
            .map(|(w, c)| w * mean(c))
            .sum()
    }
}

/// The square's contrasts over cells ordered (uniform + MSE, uniform + Huber, LAP + MSE, LAP +
/// Huber), then, with a fifth cell PAL under uniform, PAL minus LAP + Huber.
pub(super) fn square_contrasts(names: &[String], with_pal: bool) -> Vec<Contrast> {
    let c = |what: &str, w: [f64; 4]| Contrast {
        what: what.into(),
        weights: w.iter().copied().chain(with_pal.then_some(0.0)).collect(),
    };
    let mut all: Vec<Contrast> = (0..4)
        .map(|i| {
            let mut w = [0.0; 4];
            w[i] = 1.0;
            c(&format!("mean of {}", names[i]), w)
        })
        .collect();
    all.extend([
        c("loss: Huber - MSE, uniform sampling", [-1.0, 1.0, 0.0, 0.0]),
        c("loss: Huber - MSE, LAP sampling", [0.0, 0.0, -1.0, 1.0]),
        c(
            "loss: Huber - MSE, averaged over sampling",
            [-0.5, 0.5, -0.5, 0.5],
        ),
        c("sampling: LAP - uniform, MSE", [-1.0, 0.0, 1.0, 0.0]),
        c("sampling: LAP - uniform, Huber", [0.0, -1.0, 0.0, 1.0]),
        c(
            "sampling: LAP - uniform, averaged over loss",
            [-0.5, -0.5, 0.5, 0.5],
        ),
        c(
            "interaction: the loss's effect under LAP - under uniform",
            [1.0, -1.0, -1.0, 1.0],
        ),
    ]);
    if with_pal {
        all.push(Contrast {
            what: format!("mean of {}", names[4]),
            weights: vec![0.0, 0.0, 0.0, 0.0, 1.0],
        });
        all.push(Contrast {
            what: "PAL under uniform - LAP + Huber".into(),
            weights: vec![0.0, 0.0, 0.0, -1.0, 1.0],
        });
    }
    all
}

/// One row: a contrast's estimate and interval on a scale at p.
pub(super) struct Effect {
    p: f64,
    measure: Measure,
    what: String,
    cell_mean: bool,
    estimate: f64,
    interval: (f64, f64),
}

/// Every contrast's estimate with its percentile interval over resamples of the cells (each
/// resampled on its own, the same resamples for every contrast).
pub(super) fn effects(
    p: f64,
    measure: Measure,
    cells: &[&CellRuns],
    contrasts: &[Contrast],
    cfg: &ReportConfig,
) -> Vec<Effect> {
    let values = measure.measured(cells);
    let samples: Vec<&[f64]> = values.iter().map(|v| &v[..]).collect();
    let reps = cfg.resamples(Resamples::Table);
    let replicates = bootstrap(&samples, reps, cfg.bootstrap_seed, |s| {
        contrasts.iter().map(|c| c.of(s)).collect::<Vec<f64>>()
    });
    contrasts
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let of_contrast: Vec<f64> = replicates.iter().map(|r| r[i]).collect();
            Effect {
                p,
                measure,
                what: c.what.clone(),
                cell_mean: c.is_cell_mean(),
                estimate: c.of(&values),
                interval: percentile_interval(&of_contrast, cfg.confidence),
            }
        })
        .collect()
}

/// What an effect's interval says (a cell mean has no verdict).
fn reading(e: &Effect) -> &'static str {
    let (lo, hi) = e.interval;
    if e.cell_mean || !(lo.is_finite() && hi.is_finite()) {
        ""
    } else if lo > 0.0 {
        "above 0"
    } else if hi < 0.0 {
        "below 0"
    } else {
        "0 inside: not shown"
    }
}

/// Writes `decomposition_units.{md,csv,tex}`; returns the Markdown.
pub(super) fn write(out: &Path, rows: &[Effect], cfg: &ReportConfig) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let t = Columns::new()
        .column("p", &["p"], |e: &Effect| {
            (e.p.to_string(), vec![e.p.to_string()])
        })
        .column("measure", &["measure"], |e: &Effect| {
            (
                e.measure.measured_name().into(),
                vec![e.measure.code().into()],
            )
        })
        .column("quantity", &["quantity"], |e: &Effect| {
            (e.what.clone(), vec![e.what.clone()])
        })
        .column(
            format!("estimate [{pct} CI]"),
            &["estimate", "ci_low", "ci_high"],
            |e: &Effect| {
                let digits = if e.measure == Measure::Score { 2 } else { 0 };
                let (lo, hi) = e.interval;
                (
                    interval(Some(e.estimate), lo, hi, digits),
                    vec![raw(Some(e.estimate)), raw(Some(lo)), raw(Some(hi))],
                )
            },
        )
        .column("interval", &["interval"], |e: &Effect| {
            (reading(e).into(), vec![reading(e).into()])
        })
        .table(rows);
    let intro = format!(
        "# LAP taken apart: sampling x loss on the measured scale\n\nThe 2 x 2 of `decomposition.md` as contrasts of \
         the four cells' means: the late-stage score in reward units (higher is better), and the episodes to {} as a \
         restricted mean (a run that never reaches it counts the longest run's length; fewer is sooner). The interaction \
         is the loss's effect under LAP sampling minus under uniform; 0 inside its interval: no interaction shown. \
         Unlike the P scale, which saturates at 1 when one loss wins every pair, this scale shows how large each effect \
         is. {pct} percentile intervals from {} bootstrap resamples of the cells, each on its own; per quantity, not \
         family-wise (the family-wise reading is the P table's).\n\n",
        cfg.threshold,
        cfg.resamples(Resamples::Table),
    );
    Ok(t.write_all(
        out,
        "decomposition_units",
        &intro,
        "LAP taken apart, measured scale",
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The contrasts of cell means (1, 3, 2, 8), worked by hand: the loss moves the mean by 2
    /// under uniform and by 6 under LAP (4 averaged), the sampling by 1 under MSE and 5 under
    /// Huber (3 averaged), and the interaction is 6 - 2 = 4.
    #[test]
    fn the_square_contrasts_are_its_differences_of_means() {
        let names: Vec<String> = ["a", "b", "c", "d", "e"].map(String::from).to_vec();
        let cells = vec![
            vec![0.0, 2.0],
            vec![3.0],
            vec![1.0, 2.0, 3.0],
            vec![8.0, 8.0],
            vec![5.0, 6.0],
        ];
        let got: Vec<f64> = square_contrasts(&names, true)
            .iter()
            .map(|c| c.of(&cells))
            .collect();
        assert_eq!(
            got,
            [1.0, 3.0, 2.0, 8.0, 2.0, 6.0, 4.0, 1.0, 5.0, 3.0, 4.0, 5.5, -2.5]
        );
        assert_eq!(square_contrasts(&names, false).len(), 11);
        let means: Vec<bool> = square_contrasts(&names, true)
            .iter()
            .map(Contrast::is_cell_mean)
            .collect();
        let want = [
            true, true, true, true, false, false, false, false, false, false, false,
        ];
        assert_eq!(means, [&want[..], &[true, false]].concat());
    }

    /// A contrast ignores a cell of weight 0, so an undefined mean elsewhere does not leak in.
    #[test]
    fn a_contrast_reads_only_its_cells() {
        let c = Contrast {
            what: "x".into(),
            weights: vec![1.0, 0.0],
        };
        assert_eq!(c.of(&[vec![2.0], vec![f64::NEG_INFINITY]]), 2.0);
    }
}
