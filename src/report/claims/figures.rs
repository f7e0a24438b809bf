//! The figures of the claims: Kaplan-Meier curves of episodes to the threshold and
//! performance profiles of the late-stage score, one panel per p; learning curves of chosen
//! cells, one panel per question (the LAP decomposition's).

use std::path::Path;

use super::CellRuns;
use crate::report::figures::{
    band, color, colour_by_algorithm, palette, save, save_learning_curves, smooth, Axes, Band,
    Panel,
};
use crate::report::runs::{curves, RunInfo};
use crate::report::settings::{ReportConfig, Resamples};
use crate::report::stats::{bootstrap, percentile_interval, performance_profile};
use crate::report::survival::{kaplan_meier, reached_by};

/// Kaplan-Meier curves (share of runs that have reached the threshold by each episode) and
/// performance profiles (share of runs whose late-stage score exceeds tau), one panel per p.
pub(super) fn figures(out: &Path, cells: &[CellRuns], cfg: &ReportConfig) -> anyhow::Result<()> {
    let mut ps: Vec<f64> = cells.iter().map(|c| c.p).collect();
    ps.sort_by(f64::total_cmp);
    ps.dedup();
    let by_algorithm = colour_by_algorithm(cells.iter().map(|c| &c.key));
    let colour = |i: usize, c: &CellRuns| {
        if by_algorithm {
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
    let reps = cfg.resamples(Resamples::Band);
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
            let boots = bootstrap(&[&scores[..]], reps, cfg.bootstrap_seed, |s| {
                performance_profile(&s[0], &taus)
            });
            let points = (0..taus.len())
                .map(|k| {
                    let at: Vec<f64> = boots.iter().map(|b| b[k]).collect();
                    let (lo, hi) = percentile_interval(&at, cfg.confidence);
                    (profile[k], lo, hi)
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
            x_ticks: &[],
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
            x_ticks: &[],
            y_label: "share of runs with score > tau",
            reference: None,
            y_limits: (0.0, 1.0),
        },
    )
}

/// `figures/{stem}.{png,svg}`: learning curves, a panel per `(title, cells)`, each cell a band
/// under its given name (the trailing mean of the return, IQM of seeds with its interval, as
/// `learning_curves`), the threshold drawn.
pub(super) fn curves_of(
    out: &Path,
    stem: &str,
    panels: &[(String, Vec<(String, &CellRuns)>)],
    cfg: &ReportConfig,
) -> anyhow::Result<()> {
    let runs: Vec<&RunInfo> = panels
        .iter()
        .flat_map(|(_, cells)| {
            cells
                .iter()
                .flat_map(|(_, c)| c.runs.iter().map(|(r, _)| *r))
        })
        .collect();
    let all = curves(&runs, "return", cfg.units)?;
    let drawn = panels
        .iter()
        .map(|(title, cells)| Panel {
            title: title.clone(),
            bands: cells
                .iter()
                .enumerate()
                .map(|(i, (name, c))| {
                    let seeds: Vec<Vec<f64>> = all
                        .iter()
                        .filter(|(id, _)| c.runs.iter().any(|(r, _)| r.id == *id))
                        .map(|(_, v)| smooth(v, cfg.window))
                        .collect();
                    Band {
                        label: format!("{name} (n={})", seeds.len()),
                        color: palette(i),
                        points: band(&seeds, cfg),
                    }
                })
                .collect(),
        })
        .collect::<Vec<_>>();
    save_learning_curves(&out.join("figures"), stem, &drawn, cfg)
}
