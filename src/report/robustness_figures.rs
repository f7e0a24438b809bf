//! The robustness study's figures (issue 46): per axis and metric, one panel per study, each
//! of its families' median over its seeds at every point with a percentile band, the PD as a
//! black line.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::style::RGBColor;

use super::figures::{palette, save, save_svg, Axes, Band, Panel};
use super::robustness_cells::{median, Cells, Metric, METRICS, PD};
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap, percentile_interval};

/// The study of a family (`table2: aerdpg p=0` -> `table2`).
fn study(family: &str) -> &str {
    family.split(": ").next().unwrap_or(family)
}

/// The range a metric's figures show: returns down to -250, settling times over the episode,
/// steady-state errors up to half a metre.
fn y_limits(metric: &Metric) -> (f64, f64) {
    match (metric.censored, metric.scale) {
        (true, _) => (0.0, 21.0),
        (false, s) if s > 1.0 => (0.0, 500.0),
        _ => (-250.0, 0.0),
    }
}

/// The median over seeds at each point, with its percentile interval.
fn band(values: &[&[f64]], cfg: &ReportConfig) -> Vec<(f64, f64, f64)> {
    let reps = cfg.resamples(Resamples::Band);
    values
        .iter()
        .map(|v| {
            let m = median(v);
            let finite = v.iter().filter(|x| !x.is_nan()).count();
            if finite < 2 {
                return (m, m, m);
            }
            let stats = bootstrap(&[*v], reps, cfg.bootstrap_seed, |s| median(&s[0]));
            let (lo, hi) = percentile_interval(&stats, cfg.confidence);
            (m, lo, hi)
        })
        .collect()
}

/// `figures/robustness_axis_<k>.{png,svg}` (the SPEC-reward return) and
/// `figures/robustness_axis_<k>_<metric column>.svg` (each other metric) in `dir`.
pub fn write(dir: &Path, axes: &[String], cells: &Cells, cfg: &ReportConfig) -> anyhow::Result<()> {
    for (k, axis) in axes.iter().enumerate() {
        let mut studies: BTreeMap<&str, Vec<&String>> = BTreeMap::new();
        for (_, family) in cells.keys().filter(|(a, f)| *a == k && f != PD) {
            studies.entry(study(family)).or_default().push(family);
        }
        let pd = cells.get(&(k, PD.to_string()));
        let ticks: Vec<String> = cells
            .iter()
            .find(|((a, _), _)| *a == k)
            .map_or(vec![], |(_, p)| {
                p.iter().map(|s| format!("{}", s.x)).collect()
            });
        for (m, metric) in METRICS.iter().enumerate() {
            let pd_line = pd.map(|points| Band {
                label: PD.to_string(),
                color: RGBColor(0, 0, 0),
                points: band(
                    &points.iter().map(|s| &s.values[m][..]).collect::<Vec<_>>(),
                    cfg,
                ),
            });
            let panels: Vec<Panel> = studies
                .iter()
                .map(|(name, families)| {
                    let bands = families.iter().enumerate().map(|(i, family)| {
                        let points = &cells[&(k, (*family).clone())];
                        let seeds = points.first().map_or(0, |p| p.values[m].len());
                        let cell = family.strip_prefix(&format!("{name}: ")).unwrap_or(family);
                        Band {
                            label: format!("{cell} ({seeds})"),
                            color: palette(i),
                            points: band(
                                &points.iter().map(|s| &s.values[m][..]).collect::<Vec<_>>(),
                                cfg,
                            ),
                        }
                    });
                    Panel {
                        title: name.to_string(),
                        bands: bands.chain(pd_line.clone()).collect(),
                    }
                })
                .collect();
            let y_label = format!("{}, median over seeds", metric.label);
            let figure_axes = Axes {
                x_label: axis,
                x_step: 1.0,
                x_origin: 0.0,
                x_ticks: &ticks,
                y_label: &y_label,
                reference: (m == 0).then_some(super::robustness_cells::FAILS_BELOW),
                y_limits: y_limits(metric),
            };
            let figures = dir.join("figures");
            match m {
                0 => save(
                    &figures,
                    &format!("robustness_axis_{k}"),
                    &panels,
                    &figure_axes,
                )?,
                _ => {
                    let stem = format!("robustness_axis_{k}_{}", metric.column);
                    save_svg(&figures, &stem, &panels, &figure_axes)?
                }
            }
        }
    }
    Ok(())
}
