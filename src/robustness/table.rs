//! The evaluations as Parquet: one row per controller and point, Tables 3/4's metrics and the
//! SPEC return of its episodes.

use std::fs::File;
use std::path::Path;

use anyhow::Context;
use polars::prelude::*;

use crate::record::{column, write_frame};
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
        column("controller", s(|r| r.controller.clone())),
        column("family", s(|r| r.family.clone())),
        column("seed", rows.iter().map(|r| r.seed).collect::<Vec<u64>>()),
        column("axis", s(|r| r.axis.clone())),
        column(
            "point",
            rows.iter().map(|r| r.point as u64).collect::<Vec<u64>>(),
        ),
        column("x", rows.iter().map(|r| r.x).collect::<Vec<f64>>()),
        column("setting", s(|r| r.setting.clone())),
        column(
            "episodes",
            rows.iter()
                .map(|r| r.report.episodes as u64)
                .collect::<Vec<u64>>(),
        ),
        column("return_spec", f(|r| r.return_mean)),
        column("return_std", f(|r| r.return_std)),
        column("settling_time_y", o(|r| r.settling_time_y)),
        column("settling_time_z", o(|r| r.settling_time_z)),
        column("settled_fraction_y", f(|r| r.settled_fraction_y)),
        column("settled_fraction_z", f(|r| r.settled_fraction_z)),
        column("steady_state_error_y", o(|r| r.steady_state_error_y)),
        column("steady_state_error_z", o(|r| r.steady_state_error_z)),
        column("overshoot_y", o(|r| r.overshoot_y)),
        column("overshoot_z", o(|r| r.overshoot_z)),
        column("mean_abs_y", o(|r| r.mean_abs_y)),
        column("mean_abs_z", o(|r| r.mean_abs_z)),
        column("msd_y", o(|r| r.msd_y)),
        column("msd_z", o(|r| r.msd_z)),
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
