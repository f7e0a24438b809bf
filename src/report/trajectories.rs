//! Figures 7 and 8 analogues: relative position against time of each cell's median-seed actor
//! and the PD (`figures/figure7_static.*`, `figures/figure8_dynamic.*`).

use std::path::Path;

use super::controllers::{median_seed, Group};
use super::figures::{color, palette, save, Axes, Band, Panel};
use crate::config::Config;
use crate::env::{Policy, Start};
use crate::record::load_actor;
use crate::replay::Algorithm;
use crate::train::{evaluate, EvalEpisode, EvalOptions};

/// Relative position y and z against time, one evaluation episode (episode 0 of the median
/// seed's evaluation, replayed exactly) for each cell's median-seed actor, and the PD on the
/// same target trajectory.
pub(super) fn trajectories(
    dir: &Path,
    groups: &[Group],
    base: &Config,
    p: f64,
    stem: &str,
) -> anyhow::Result<()> {
    let mut lines: Vec<(String, plotters::style::RGBColor, Vec<f64>, Vec<f64>)> = Vec::new();
    let one = |policy: &mut dyn Policy, cfg: &Config, seed: u64| -> anyhow::Result<EvalEpisode> {
        let opts = EvalOptions {
            p,
            episodes: 1,
            start: Start::Test,
            seed,
        };
        Ok(evaluate(policy, &cfg.env, &cfg.eval, opts, None)?
            .0
            .remove(0))
    };
    let actors: Vec<&Group> = groups.iter().filter(|g| g.algorithm.is_some()).collect();
    let one_per_algorithm = actors.len() <= Algorithm::ALL.len()
        && actors
            .iter()
            .enumerate()
            .all(|(i, g)| actors[..i].iter().all(|h| h.algorithm != g.algorithm));
    let mut pd_seed = None;
    for (i, g) in actors.iter().enumerate() {
        let med = median_seed(&g.seeds);
        let Some(run) = &med.run else { continue };
        let Some(cfg) = &run.config else { continue };
        let mut actor = load_actor(&run.dir, &cfg.agent.actor_hidden)?;
        let e = one(&mut actor, cfg, cfg.seed)?;
        pd_seed.get_or_insert(cfg.seed);
        let colour = match g.algorithm {
            Some(a) if one_per_algorithm => color(a),
            _ => palette(i),
        };
        lines.push((format!("{} (seed {})", g.label, cfg.seed), colour, e.y, e.z));
    }
    // The PD on the first actor's trajectory (with one cell per algorithm the median seeds may
    // differ; the PD line then pairs with the first).
    let seed = pd_seed.unwrap_or(0);
    let mut pd = base.pd();
    let e = one(&mut pd, base, seed)?;
    lines.push((
        format!("PD (seed {seed})"),
        plotters::style::RGBColor(90, 90, 90),
        e.y,
        e.z,
    ));
    let panel = |title: String, axis: usize| Panel {
        title,
        bands: lines
            .iter()
            .map(|(label, color, y, z)| Band {
                label: label.clone(),
                color: *color,
                points: [y, z][axis].iter().map(|&v| (v, v, v)).collect(),
            })
            .collect(),
    };
    let panels = [
        panel(format!("sway y, p = {p}"), 0),
        panel(format!("heave z, p = {p}"), 1),
    ];
    let axes = Axes {
        x_label: "time (s)",
        x_step: base.env.dt,
        x_origin: 0.0,
        x_ticks: &[],
        y_label: "relative position (m)",
        reference: Some(0.0),
        y_limits: (-2.0, 2.0),
    };
    save(&dir.join("figures"), stem, &panels, &axes)
}
