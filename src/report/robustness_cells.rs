//! The robustness study's evaluations grouped (issue 46): from `evaluations.parquet` (`auvtrack
//! robustness`), each controller family's seeds at every point of every axis, with the
//! metrics the tables and figures read.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;

use anyhow::Context;
use polars::prelude::*;

/// The family of the PD, the fixed controller every learned family is compared with.
pub const PD: &str = "PD";

/// The return below which a controller fails the task (the paper's threshold, as Table 2's).
pub const FAILS_BELOW: f64 = -40.0;

/// A metric of one controller at one point, as the evaluations hold it.
#[derive(Debug, Clone, Copy)]
pub struct Metric {
    /// Its column of `evaluations.parquet`.
    pub column: &'static str,
    /// How a figure's axis names it.
    pub label: &'static str,
    /// The factor from the column's unit to the label's (metres to millimetres: 1000).
    pub scale: f64,
    /// A settling time: a controller that never settled on the axis in any episode counts the
    /// episode's length (as the distance to the paper counts it).
    pub censored: bool,
}

/// The metrics read, the SPEC-reward return first: Table 3's settling time and steady-state
/// error on each axis.
pub const METRICS: [Metric; 5] = [
    Metric {
        column: "return_spec",
        label: "SPEC-reward return",
        scale: 1.0,
        censored: false,
    },
    Metric {
        column: "settling_time_y",
        label: "settling time, sway (s)",
        scale: 1.0,
        censored: true,
    },
    Metric {
        column: "settling_time_z",
        label: "settling time, heave (s)",
        scale: 1.0,
        censored: true,
    },
    Metric {
        column: "steady_state_error_y",
        label: "steady-state error, sway (mm)",
        scale: 1000.0,
        censored: false,
    },
    Metric {
        column: "steady_state_error_z",
        label: "steady-state error, heave (mm)",
        scale: 1000.0,
        censored: false,
    },
];

/// The index in [`METRICS`] of the sway steady-state error.
pub const STEADY_STATE_ERROR_Y: usize = 3;

/// One family's seeds at one point.
#[derive(Debug, Default, Clone)]
pub struct Seeds {
    /// Where the point lies on its axis.
    pub x: f64,
    /// Each seed's value of each of [`METRICS`], in seed order (NaN where a seed has none).
    pub values: [Vec<f64>; METRICS.len()],
    /// Seeds whose actor settles on both axes in at least one episode.
    pub settling: usize,
}

impl Seeds {
    /// Each seed's SPEC-reward return.
    pub fn returns(&self) -> &[f64] {
        &self.values[0]
    }
}

/// Every (axis, family) -> its points in axis order.
pub type Cells = BTreeMap<(usize, String), Vec<Seeds>>;

/// The median of `v` without its NaNs (NaN if none is left).
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// The episode's length in seconds, from the `points.json` beside the evaluations.
fn episode_seconds(dir: &Path) -> anyhow::Result<f64> {
    let path = dir.join("points.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let env = &json["points"][0]["env"];
    match (env["steps_per_episode"].as_f64(), env["dt"].as_f64()) {
        (Some(steps), Some(dt)) => Ok(steps * dt),
        _ => anyhow::bail!(
            "{}: points[0].env has no steps_per_episode and dt",
            path.display()
        ),
    }
}

/// Each controller of the evaluations at `path` with its family, `(family, controller)`,
/// sorted, once each.
pub fn controllers(path: &Path) -> anyhow::Result<Vec<(String, String)>> {
    let file = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let (family, controller) = (df.column("family")?.str()?, df.column("controller")?.str()?);
    let mut out: Vec<(String, String)> = (0..df.height())
        .map(|i| {
            let text = |c: &StringChunked| c.get(i).unwrap_or_default().to_string();
            (text(family), text(controller))
        })
        .collect();
    out.sort();
    out.dedup();
    Ok(out)
}

/// The first point, as (axis name, point), of the `points.json` in `dir` whose environment
/// has the steady current `current` and no gusts, if the study has one.
pub fn point_with_current(
    dir: &Path,
    current: [f64; 2],
) -> anyhow::Result<Option<(String, usize)>> {
    let path = dir.join("points.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let points = json["points"].as_array().map_or(&[][..], |p| &p[..]);
    Ok(points.iter().find_map(|p| {
        let env = &p["env"];
        let c: Vec<f64> = env["current"]
            .as_array()?
            .iter()
            .filter_map(|v| v.as_f64())
            .collect();
        let calm = env["current_sigma"].as_f64() == Some(0.0);
        (c == current && calm).then(|| {
            Some((
                p["axis"].as_str()?.to_string(),
                p["point"].as_u64()? as usize,
            ))
        })?
    }))
}

/// Reads the evaluations at `path`: the axes in order, and each family's seeds at each point.
pub fn read(path: &Path) -> anyhow::Result<(Vec<String>, Cells)> {
    let never_settled = episode_seconds(path.parent().unwrap_or(Path::new(".")))?;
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
    let num = |name: &str| -> anyhow::Result<Vec<Option<f64>>> {
        let c = df.column(name)?.f64()?;
        Ok((0..c.len()).map(|i| c.get(i)).collect())
    };
    let (family, axis) = (text("family")?, text("axis")?);
    let point = df.column("point")?.u64()?;
    let point: Vec<u64> = (0..point.len())
        .map(|i| point.get(i).unwrap_or(0))
        .collect();
    let x = num("x")?;
    let metrics: Vec<Vec<Option<f64>>> = METRICS
        .iter()
        .map(|m| num(m.column))
        .collect::<anyhow::Result<_>>()?;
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
        s.x = x[i].unwrap_or(f64::NAN);
        for (m, (metric, column)) in METRICS.iter().zip(&metrics).enumerate() {
            let v = match column[i] {
                Some(v) => v * metric.scale,
                None if metric.censored => never_settled,
                None => f64::NAN,
            };
            s.values[m].push(v);
        }
        let settled = |f: &[Option<f64>]| f[i].unwrap_or(0.0) > 0.0;
        s.settling += usize::from(settled(&fy) && settled(&fz));
    }
    Ok((axes, cells))
}

/// The families of `cells`, sorted, the PD first.
pub fn families(cells: &Cells) -> Vec<String> {
    let mut families: Vec<String> = cells.keys().map(|(_, f)| f.clone()).collect();
    families.sort_by_key(|f| (f != PD, f.clone()));
    families.dedup();
    families
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_odd_and_even_samples_without_nan() {
        assert_eq!(median(&[3.0, -1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[4.0, f64::NAN, 2.0]), 3.0);
        assert!(median(&[]).is_nan());
        assert!(median(&[f64::NAN]).is_nan());
    }

    #[test]
    fn the_pd_leads_the_families() {
        let mut cells = Cells::new();
        for f in ["table2: ddpg p=0", "PD", "fidelity: aerdpg p=0"] {
            cells.insert((0, f.to_string()), vec![]);
        }
        assert_eq!(
            families(&cells),
            ["PD", "fidelity: aerdpg p=0", "table2: ddpg p=0"]
        );
    }
}
