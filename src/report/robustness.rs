//! The robustness study's tables (issue 46): from `evaluations.parquet` (`auvtrack
//! robustness`), each family's median SPEC return at every point of every axis with an
//! interval over its seeds, and where each family breaks.

use std::path::Path;

use super::format::{pretty, raw};
use std::collections::BTreeMap;

use super::robustness_cells::{self, families, FAILS_BELOW, STEADY_STATE_ERROR_Y};
pub use super::robustness_cells::{median, read, Cells, Seeds};
use super::robustness_compare::{
    hardest_point, over_pd_note, over_pd_table, pairs_note, pairs_table,
};
use super::robustness_gains;
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap, percentile_interval};
use super::table::Table;

/// The median's percentile interval over resampled seeds (None with fewer than two).
fn interval(returns: &[f64], cfg: &ReportConfig) -> Option<(f64, f64)> {
    if returns.len() < 2 {
        return None;
    }
    let reps = cfg.resamples(Resamples::Table);
    let stats = bootstrap(&[returns], reps, cfg.bootstrap_seed, |s| median(&s[0]));
    Some(percentile_interval(&stats, cfg.confidence))
}

/// One axis's table: a row per family, a column per point, the median SPEC return [interval].
fn axis_table(axis: &str, families: &[(&String, &Vec<Seeds>)], cfg: &ReportConfig) -> Table {
    let xs: Vec<f64> = families
        .first()
        .map_or(vec![], |(_, p)| p.iter().map(|s| s.x).collect());
    let mut t = Table {
        headers: std::iter::once(format!("family ({axis})"))
            .chain(std::iter::once("seeds".to_string()))
            .chain(xs.iter().map(|x| format!("{x}")))
            .collect(),
        csv_headers: ["family", "seeds"]
            .into_iter()
            .map(String::from)
            .chain(
                xs.iter()
                    .enumerate()
                    .flat_map(|(k, _)| ["median", "lo", "hi"].map(|w| format!("point_{k}_{w}"))),
            )
            .collect(),
        ..Table::default()
    };
    for (family, points) in families {
        let seeds = points.first().map_or(0, |p| p.returns().len());
        let mut pretty_row = vec![(*family).clone(), seeds.to_string()];
        let mut raw_row = vec![(*family).clone(), seeds.to_string()];
        for p in points.iter() {
            let m = median(p.returns());
            let i = interval(p.returns(), cfg);
            pretty_row.push(match i {
                Some((lo, hi)) => format!("{} [{lo:.1}, {hi:.1}]", pretty(Some(m), 1)),
                None => pretty(Some(m), 1),
            });
            raw_row.extend([raw(Some(m)), raw(i.map(|i| i.0)), raw(i.map(|i| i.1))]);
        }
        t.pretty.push(pretty_row);
        t.raw.push(raw_row);
    }
    t
}

/// Points of `points` as a list ("none" for no point).
fn list(xs: impl Iterator<Item = String>) -> String {
    let xs: Vec<String> = xs.collect();
    if xs.is_empty() {
        "none".to_string()
    } else {
        xs.join(", ")
    }
}

/// The breaking points: per family and axis, the points where its median SPEC return is below
/// -40 (marked `?` where the median's interval reaches -40, so that the seeds at hand do not
/// decide it), and those where none of its seeds settles on both axes.
fn breaking_table(
    axes: &[String],
    cells: &Cells,
    families: &[String],
    cfg: &ReportConfig,
) -> Table {
    let mut t = Table {
        headers: std::iter::once("family".to_string())
            .chain(
                axes.iter()
                    .map(|a| format!("{a}: return < {FAILS_BELOW} / none settles")),
            )
            .collect(),
        csv_headers: std::iter::once("family".to_string())
            .chain((0..axes.len()).flat_map(|k| {
                [
                    format!("axis_{k}_fails"),
                    format!("axis_{k}_may_fail"),
                    format!("axis_{k}_unsettled"),
                ]
            }))
            .collect(),
        ..Table::default()
    };
    for family in families {
        let mut pretty_row = vec![family.clone()];
        let mut raw_row = vec![family.clone()];
        for a in 0..axes.len() {
            let points = cells.get(&(a, family.clone())).map_or(&[][..], |p| &p[..]);
            // Below -40 with the whole interval (decided), or with the median only.
            let reading: Vec<(f64, bool, bool)> = points
                .iter()
                .map(|p| {
                    let m = median(p.returns());
                    let i = interval(p.returns(), cfg);
                    let decided = i.is_none_or(|(_, hi)| hi < FAILS_BELOW);
                    let reaches = i.is_some_and(|(lo, _)| lo < FAILS_BELOW);
                    (
                        p.x,
                        m < FAILS_BELOW && decided,
                        (m < FAILS_BELOW && !decided) || (m >= FAILS_BELOW && reaches),
                    )
                })
                .collect();
            let fails = list(reading.iter().filter(|r| r.1).map(|r| format!("{}", r.0)));
            let may_fail = list(reading.iter().filter(|r| r.2).map(|r| format!("{}", r.0)));
            let shown = list(
                reading
                    .iter()
                    .filter(|r| r.1 || r.2)
                    .map(|r| format!("{}{}", r.0, if r.2 { "?" } else { "" })),
            );
            let unsettled = list(
                points
                    .iter()
                    .filter(|p| p.settling == 0)
                    .map(|p| format!("{}", p.x)),
            );
            pretty_row.push(format!("{shown} / {unsettled}"));
            raw_row.extend([fails, may_fail, unsettled]);
        }
        t.pretty.push(pretty_row);
        t.raw.push(raw_row);
    }
    t
}

/// Writes `robustness_gains.{md,csv,tex}`: why each family holds what it holds, from its
/// controllers' own responses (the experiments of their runs under `dir`'s parent), beside
/// the offsets the evaluation measured in the same currents.
fn gains(
    dir: &Path,
    axes: &[String],
    cells: &Cells,
    families: &[String],
) -> anyhow::Result<String> {
    let results = dir.parent().unwrap_or(Path::new("."));
    let controllers = robustness_cells::controllers(&dir.join("evaluations.parquet"))?;
    let responses = robustness_gains::responses(results, &controllers)?;
    let mut measured: BTreeMap<String, [f64; 2]> = BTreeMap::new();
    for (i, c) in robustness_gains::CURRENTS.iter().enumerate() {
        let Some((axis, point)) = robustness_cells::point_with_current(dir, [*c, 0.0])? else {
            continue;
        };
        let Some(a) = axes.iter().position(|n| *n == axis) else {
            continue;
        };
        for f in families {
            if let Some(s) = cells.get(&(a, f.clone())).and_then(|p| p.get(point)) {
                // The evaluations hold it in millimetres.
                let sse = median(&s.values[STEADY_STATE_ERROR_Y]) / 1000.0;
                measured.entry(f.clone()).or_insert([f64::NAN; 2])[i] = sse;
            }
        }
    }
    let intro = "# Why each family holds what it holds\n\nRead off each controller's own policy with the AUV at rest \
        (the state of `auvtrack policy`), in the nominal model, medians over each family's controllers. Stiffness: the \
        sway force per metre of sway offset about the target (the PD's is Y_M Kp = 200 N/m). Offset at a current: where \
        the controller's sway force balances the current's drag (SPEC §5's station-keeping force), against the steady-state \
        error the evaluation measured in that current (`robustness_axis_<k>.md`); a force that never balances it within \
        0.6 m shows no number. Thrust jitter: the RMS change of the sway force from the noiseless action, AUV at rest on \
        the target, when both observations carry the sensor noise (the state built as the environment builds it, its \
        direction and speed from their difference).\n\n";
    Ok(
        robustness_gains::table(&responses, &measured, families).write_all(
            dir,
            "robustness_gains",
            intro,
            "Why each family holds what it holds",
        )?,
    )
}

/// Writes `table`'s CSV and LaTeX as `stem.{csv,tex}` in `dir` and returns its Markdown (for a
/// document of several tables).
fn write_parts(dir: &Path, stem: &str, table: &Table, caption: &str) -> std::io::Result<String> {
    crate::fsutil::write_atomic(&dir.join(format!("{stem}.csv")), table.csv().as_bytes())?;
    crate::fsutil::write_atomic(
        &dir.join(format!("{stem}.tex")),
        table.latex(caption).as_bytes(),
    )?;
    Ok(format!("{}{}", table.markdown(), table.notes))
}

/// Writes `robustness.{md,csv,tex}` (the breaking points) and, per axis k,
/// `robustness_axis_<k>.md` with three tables: the medians (`robustness_axis_<k>.{csv,tex}`),
/// the families against the PD (`robustness_axis_<k>_vs_pd.*`) and against each other
/// (`robustness_axis_<k>_pairs.*`), into `dir`, from the evaluations [`read`] gives; returns
/// the Markdown.
pub fn write(
    dir: &Path,
    axes: &[String],
    cells: &Cells,
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let families = families(cells);
    let pct = format!("{:.0} %", 100.0 * cfg.confidence);
    let mut md = String::new();
    let intro = format!(
        "# Where each controller family breaks\n\nEvery family (a study's cell; the PD) scored at every point of every axis on the same \
         episodes (`evaluations.parquet`, `auvtrack robustness`). Per axis: the points where the family's median SPEC-reward return \
         over its seeds falls below {FAILS_BELOW} (`?`: its {pct} interval over resampled seeds reaches {FAILS_BELOW}, so that \
         the seeds at hand do not decide the point; a median above {FAILS_BELOW} whose interval reaches below is marked too), \
         and, after the slash, those where none of its seeds settles on both axes in any episode. Each axis's medians, the \
         families against the PD and against each other: `robustness_axis_<k>.md`.\n\n"
    );
    md += &breaking_table(axes, cells, &families, cfg).write_all(
        dir,
        "robustness",
        &intro,
        "Where each controller family breaks",
    )?;
    md += &gains(dir, axes, cells, &families)?;
    for (k, axis) in axes.iter().enumerate() {
        let rows: Vec<(&String, &Vec<Seeds>)> = (families.iter())
            .filter_map(|f| cells.get(&(k, f.clone())).map(|p| (f, p)))
            .collect();
        let stem = format!("robustness_axis_{k}");
        let hardest = hardest_point(cells, k)
            .and_then(|i| {
                cells
                    .get(&(k, super::robustness_cells::PD.to_string()))?
                    .get(i)
            })
            .map_or("none".to_string(), |s| format!("{}", s.x));
        let doc = format!(
            "# {axis}\n\n## Medians\n\nEach family's median SPEC-reward return over its seeds at each point [{pct} percentile \
             interval over resampled seeds, {} resamples].\n\n{}\n## Against the PD\n\n{}{}\n## Against each other, at {hardest} \
             (the PD's lowest return)\n\n{}{}",
            cfg.resamples(Resamples::Table),
            write_parts(dir, &stem, &axis_table(axis, &rows, cfg), axis)?,
            over_pd_note(cfg),
            write_parts(
                dir,
                &format!("{stem}_vs_pd"),
                &over_pd_table(cells, k, &families, cfg),
                &format!("{axis}: against the PD")
            )?,
            pairs_note(cfg),
            write_parts(
                dir,
                &format!("{stem}_pairs"),
                &pairs_table(cells, k, &families, cfg),
                &format!("{axis}: families against each other")
            )?,
        );
        crate::fsutil::write_atomic(&dir.join(format!("{stem}.md")), doc.as_bytes())?;
        md += &doc;
    }
    Ok(md)
}
