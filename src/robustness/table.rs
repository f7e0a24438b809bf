//! The evaluations as Parquet: one row per controller and point, Tables 3/4's metrics and the
//! SPEC return of its episodes.

use std::fs::File;
use std::path::Path;

use anyhow::Context;
use polars::prelude::*;

use crate::train::ControllerReport;

/// One controller scored at one point.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustnessRow {
    /// `pd` or `experiment/run-id`.
    pub controller: String,
    /// The controller's family: its experiment and cell (`PD` for the PD).
    pub family: String,
    /// The run's seed (0 for the PD).
    pub seed: u64,
    /// The perturbation axis.
    pub axis: String,
    /// The point's position on its axis.
    pub point: usize,
    /// Where the point lies on its axis (the factor, the value or a vector's norm).
    pub x: f64,
    /// The value or factor as the spec writes it.
    pub setting: String,
    /// The Tables 3/4 metrics and the return (under the SPEC reward) of its episodes.
    pub report: ControllerReport,
}

fn series<T>(name: &str, values: Vec<T>) -> Column
where
    Series: NamedFrom<Vec<T>, [T]>,
{
    Series::new(name.into(), values).into()
}

/// Writes `rows` to `path` through a temporary file and a rename.
pub fn write_rows(path: &Path, rows: &[RobustnessRow]) -> anyhow::Result<()> {
    let s = |g: fn(&RobustnessRow) -> String| rows.iter().map(g).collect::<Vec<String>>();
    let f =
        |g: fn(&ControllerReport) -> f64| rows.iter().map(|r| g(&r.report)).collect::<Vec<f64>>();
    let o = |g: fn(&ControllerReport) -> Option<f64>| {
        rows.iter()
            .map(|r| g(&r.report))
            .collect::<Vec<Option<f64>>>()
    };
    let df = DataFrame::new_infer_height(vec![
        series("controller", s(|r| r.controller.clone())),
        series("family", s(|r| r.family.clone())),
        series("seed", rows.iter().map(|r| r.seed).collect::<Vec<u64>>()),
        series("axis", s(|r| r.axis.clone())),
        series(
            "point",
            rows.iter().map(|r| r.point as u64).collect::<Vec<u64>>(),
        ),
        series("x", rows.iter().map(|r| r.x).collect::<Vec<f64>>()),
        series("setting", s(|r| r.setting.clone())),
        series(
            "episodes",
            rows.iter()
                .map(|r| r.report.episodes as u64)
                .collect::<Vec<u64>>(),
        ),
        series("return_spec", f(|r| r.return_mean)),
        series("return_std", f(|r| r.return_std)),
        series("settling_time_y", o(|r| r.settling_time_y)),
        series("settling_time_z", o(|r| r.settling_time_z)),
        series("settled_fraction_y", f(|r| r.settled_fraction_y)),
        series("settled_fraction_z", f(|r| r.settled_fraction_z)),
        series("steady_state_error_y", o(|r| r.steady_state_error_y)),
        series("steady_state_error_z", o(|r| r.steady_state_error_z)),
        series("overshoot_y", o(|r| r.overshoot_y)),
        series("overshoot_z", o(|r| r.overshoot_z)),
        series("mean_abs_y", o(|r| r.mean_abs_y)),
        series("mean_abs_z", o(|r| r.mean_abs_z)),
        series("msd_y", o(|r| r.msd_y)),
        series("msd_z", o(|r| r.msd_z)),
    ])?;
    write_frame(path, df)
}

/// Writes the rows of `files`, in order, as one file at `path`.
pub fn gather(files: &[std::path::PathBuf], path: &Path) -> anyhow::Result<()> {
    let mut all: Option<DataFrame> = None;
    for file in files {
        let f = File::open(file).with_context(|| format!("cannot open {}", file.display()))?;
        let df = ParquetReader::new(f)
            .finish()
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", file.display()))?;
        all = Some(match all {
            None => df,
            Some(mut acc) => {
                acc.vstack_mut(&df)?;
                acc
            }
        });
    }
    let mut df = all.context("no controller was scored")?;
    df.rechunk_mut();
    write_frame(path, df)
}

fn write_frame(path: &Path, mut df: DataFrame) -> anyhow::Result<()> {
    let tmp = path.with_extension("parquet.tmp");
    {
        let file =
            File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        ParquetWriter::new(file)
            .with_compression(ParquetCompression::Zstd(None))
            .finish(&mut df)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", tmp.display()))?;
        File::open(&tmp)?.sync_all()?;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} into place", tmp.display()))
}
