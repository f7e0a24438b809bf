//! The robustness study's figures (issue 46): per axis, each study's median SPEC-reward
//! return over its actors at every point with an interval, the PD as a line, -40 drawn.

use std::collections::BTreeMap;
use std::path::Path;

use super::figures::{palette, save, Axes, Band, Panel};
use super::robustness::{median, Cells};
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap, percentile_interval};

/// The study of a family (`table2: aerdpg p=0` -> `table2`; `PD`).
fn study(family: &str) -> &str {
    family.split(':').next().unwrap_or(family)
}

/// `figures/robustness_axis_<k>.{png,svg}` in `dir`: one figure per axis, the x axis the
/// point's position (its value in `robustness_axis_<k>.md`).
pub fn write(dir: &Path, axes: &[String], cells: &Cells, cfg: &ReportConfig) -> anyhow::Result<()> {
    let reps = cfg.resamples(Resamples::Band);
    for (k, axis) in axes.iter().enumerate() {
        // Every study's actors pooled per point (a study's cells are its families).
        let mut studies: BTreeMap<&str, Vec<Vec<f64>>> = BTreeMap::new();
        for ((a, family), points) in cells {
            if *a != k {
                continue;
            }
            let pooled = studies.entry(study(family)).or_default();
            pooled.resize(points.len().max(pooled.len()), Vec::new());
            for (i, p) in points.iter().enumerate() {
                pooled[i].extend(&p.returns);
            }
        }
        let bands: Vec<Band> = (studies.iter().enumerate())
            .map(|(i, (name, points))| Band {
                label: format!("{name} ({})", points.first().map_or(0, Vec::len)),
                color: palette(i),
                points: points
                    .iter()
                    .map(|r| {
                        let m = median(r);
                        if r.len() < 2 {
                            return (m, m, m);
                        }
                        let stats =
                            bootstrap(&[&r[..]], reps, cfg.bootstrap_seed, |s| median(&s[0]));
                        let (lo, hi) = percentile_interval(&stats, cfg.confidence);
                        (m, lo, hi)
                    })
                    .collect(),
            })
            .collect();
        let panel = Panel {
            title: axis.clone(),
            bands,
        };
        let x_label = format!("point of the axis (values: robustness_axis_{k}.md)");
        let axes = Axes {
            x_label: &x_label,
            x_step: 1.0,
            x_origin: 0.0,
            y_label: "median SPEC-reward return over the study's actors",
            reference: Some(-40.0),
            y_limits: (-250.0, 0.0),
        };
        save(
            &dir.join("figures"),
            &format!("robustness_axis_{k}"),
            &[panel],
            &axes,
        )?;
    }
    Ok(())
}
