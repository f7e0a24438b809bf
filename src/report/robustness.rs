//! The robustness study's tables (issue 46): from `evaluations.parquet` (`auvtrack
//! robustness`), each family's median SPEC return at every point of every axis with an
//! interval over its seeds, and where each family breaks.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;

use anyhow::Context;
use polars::prelude::*;

use super::format::{pretty, raw};
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap, percentile_interval};
use super::table::Table;

/// The return below which a controller fails the task (the paper's threshold, as Table 2's).
const FAILS_BELOW: f64 = -40.0;

/// One family's seeds at one point.
#[derive(Debug, Default, Clone)]
pub struct Seeds {
    /// Where the point lies on its axis.
    pub x: f64,
    /// Each seed's SPEC-reward return there.
    pub returns: Vec<f64>,
    /// Seeds whose actor settles on both axes in at least one episode.
    pub settling: usize,
}

/// Every (axis, family) -> its points in axis order.
pub type Cells = BTreeMap<(usize, String), Vec<Seeds>>;

/// The median of `v` (NaN if empty).
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// Reads the evaluations: the axes in order, and each family's seeds at each point.
pub fn read(path: &Path) -> anyhow::Result<(Vec<String>, Cells)> {
    let file = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let text = |name: &str| -> anyhow::Result<Vec<String>> {
        let c = df.column(name)?.str()?;
        Ok((0..c.len())
            .map(|i| c.get(i).unwrap_or_default().to_string())
            .collect())
    };
    let num = |name: &str| -> anyhow::Result<Vec<f64>> {
        let c = df.column(name)?.f64()?;
        Ok((0..c.len()).map(|i| c.get(i).unwrap_or(f64::NAN)).collect())
    };
    let (family, axis) = (text("family")?, text("axis")?);
    let point = df.column("point")?.u64()?;
    let point: Vec<u64> = (0..point.len())
        .map(|i| point.get(i).unwrap_or(0))
        .collect();
    let (x, ret) = (num("x")?, num("return_spec")?);
    let (fy, fz) = (num("settled_fraction_y")?, num("settled_fraction_z")?);
    let mut axes: Vec<String> = Vec::new();
    let mut cells = Cells::new();
    for i in 0..df.height() {
        let a = match axes.iter().position(|n| *n == axis[i]) {
            Some(a) => a,
            None => {
                axes.push(axis[i].clone());
                axes.len() - 1
            }
        };
        let points = cells.entry((a, family[i].clone())).or_default();
        let k = point[i] as usize;
        if points.len() <= k {
            points.resize(k + 1, Seeds::default());
        }
        let s = &mut points[k];
        s.x = x[i];
        s.returns.push(ret[i]);
        s.settling += usize::from(fy[i] > 0.0 && fz[i] > 0.0);
    }
    Ok((axes, cells))
}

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
        let seeds = points.first().map_or(0, |p| p.returns.len());
        let mut pretty_row = vec![(*family).clone(), seeds.to_string()];
        let mut raw_row = vec![(*family).clone(), seeds.to_string()];
        for p in points.iter() {
            let m = median(&p.returns);
            let i = interval(&p.returns, cfg);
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

/// The breaking points: per family and axis, the points where its median SPEC return is below
/// -40, and those where none of its seeds settles on both axes.
fn breaking_table(axes: &[String], cells: &Cells, families: &[String]) -> Table {
    let list = |xs: Vec<f64>| {
        if xs.is_empty() {
            "none".to_string()
        } else {
            xs.iter()
                .map(|x| format!("{x}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let mut t = Table {
        headers: std::iter::once("family".to_string())
            .chain(
                axes.iter()
                    .map(|a| format!("{a}: return < -40 / none settles")),
            )
            .collect(),
        csv_headers: std::iter::once("family".to_string())
            .chain(
                axes.iter()
                    .enumerate()
                    .flat_map(|(k, _)| [format!("axis_{k}_fails"), format!("axis_{k}_unsettled")]),
            )
            .collect(),
        ..Table::default()
    };
    for family in families {
        let mut pretty_row = vec![family.clone()];
        let mut raw_row = vec![family.clone()];
        for a in 0..axes.len() {
            let points = cells.get(&(a, family.clone())).map_or(&[][..], |p| &p[..]);
            let fails = list(
                points
                    .iter()
                    .filter(|p| median(&p.returns) < FAILS_BELOW)
                    .map(|p| p.x)
                    .collect(),
            );
            let unsettled = list(
                points
                    .iter()
                    .filter(|p| p.settling == 0)
                    .map(|p| p.x)
                    .collect(),
            );
            pretty_row.push(format!("{fails} / {unsettled}"));
            raw_row.extend([fails, unsettled]);
        }
        t.pretty.push(pretty_row);
        t.raw.push(raw_row);
    }
    t
}

/// Writes `robustness.{md,csv,tex}` (the breaking points) and `robustness_axis_<k>.{md,csv,tex}`
/// (each axis's medians) into `dir`, from the evaluations [`read`] gives; returns the Markdown.
pub fn write(
    dir: &Path,
    axes: &[String],
    cells: &Cells,
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let mut families: Vec<String> = cells.keys().map(|(_, f)| f.clone()).collect();
    families.sort();
    families.dedup();
    let pct = format!("{:.0} %", 100.0 * cfg.confidence);
    let mut md = String::new();
    let intro = format!(
        "# Where each controller family breaks\n\nEvery family (a study's cell; the PD) scored at every point of every axis on the same \
         episodes (`evaluations.parquet`, `auvtrack robustness`). Per axis: the points where the family's median SPEC-reward return \
         over its seeds falls below {FAILS_BELOW}, and, after the slash, those where none of its seeds settles on both axes in any \
         episode. Each axis's medians with {pct} intervals over seeds: `robustness_axis_<k>.md`.\n\n"
    );
    md += &breaking_table(axes, cells, &families).write_all(
        dir,
        "robustness",
        &intro,
        "Where each controller family breaks",
    )?;
    for (k, axis) in axes.iter().enumerate() {
        let rows: Vec<(&String, &Vec<Seeds>)> = (families.iter())
            .filter_map(|f| cells.get(&(k, f.clone())).map(|p| (f, p)))
            .collect();
        let intro = format!(
            "# {axis}\n\nEach family's median SPEC-reward return over its seeds at each point [{pct} percentile interval over resampled \
             seeds, {} resamples].\n\n",
            cfg.resamples(Resamples::Table)
        );
        let stem = format!("robustness_axis_{k}");
        md += &axis_table(axis, &rows, cfg).write_all(dir, &stem, &intro, axis)?;
    }
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_odd_and_even_samples() {
        assert_eq!(median(&[3.0, -1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
    }
}
