//! `runs.{csv,parquet}`: one row per run of the experiment with its cell, state and every
//! per-run metric, computed once here and read by the notebooks and analysis scripts.

use std::path::Path;

use polars::prelude::*;

use super::cells::{CellKey, Setting};
use super::metrics::{MetricSettings, RunMetrics};
use super::runs::RunInfo;
use crate::experiment::RunState;

/// Writes `runs.csv` and `runs.parquet` into `experiment_dir`.
pub fn write(
    experiment_dir: &Path,
    runs: &[RunInfo],
    metrics: &[(String, RunMetrics)],
    s: MetricSettings,
) -> anyhow::Result<()> {
    let mut df = frame(runs, metrics, s)?;
    let tmp = experiment_dir.join(".runs.csv.tmp");
    CsvWriter::new(std::fs::File::create(&tmp)?).finish(&mut df)?;
    std::fs::rename(&tmp, experiment_dir.join("runs.csv"))?;
    let tmp = experiment_dir.join(".runs.parquet.tmp");
    ParquetWriter::new(std::fs::File::create(&tmp)?).finish(&mut df)?;
    std::fs::rename(&tmp, experiment_dir.join("runs.parquet"))?;
    Ok(())
}

/// The table: `run, variant, <grid axes>, [learner, where both], algorithm, p, seed, episodes, state, reason,
/// average_reward, reward_variance, late_median, late_trailing_min, late_collapse,
/// episodes_to_threshold, episodes_to_threshold_raw`.
pub fn frame(
    runs: &[RunInfo],
    metrics: &[(String, RunMetrics)],
    s: MetricSettings,
) -> PolarsResult<DataFrame> {
    let runs: Vec<&RunInfo> = runs.iter().filter(|r| r.config.is_some()).collect();
    let m = |r: &RunInfo| metrics.iter().find(|(id, _)| *id == r.id).map(|(_, m)| *m);
    let text =
        |f: &dyn Fn(&RunInfo) -> Option<String>| runs.iter().map(|r| f(r)).collect::<Vec<_>>();
    let num = |f: &dyn Fn(&RunInfo) -> Option<f64>| runs.iter().map(|r| f(r)).collect::<Vec<_>>();
    let int = |f: &dyn Fn(&RunInfo) -> Option<u64>| runs.iter().map(|r| f(r)).collect::<Vec<_>>();
    let cfg = |r: &RunInfo| r.config.clone().expect("filtered");
    let mut columns: Vec<Column> = vec![
        Column::new("run".into(), text(&|r| Some(r.id.clone()))),
        Column::new("variant".into(), text(&|r| r.variant.clone())),
    ];
    let mut axes: Vec<String> = Vec::new();
    for r in &runs {
        for (k, _) in &Setting::of(r).axes {
            if !axes.contains(k) {
                axes.push(k.clone());
            }
        }
    }
    for axis in &axes {
        columns.push(Column::new(
            axis.as_str().into(),
            text(&|r| {
                Setting::of(r)
                    .axes
                    .iter()
                    .find(|(k, _)| k == axis)
                    .map(|(_, v)| v.to_string())
            }),
        ));
    }
    // Where the runs learn with both learners (a report `--with` another directory), which.
    let learner = |r: &RunInfo| CellKey::of(r).map(|k| k.learner_name());
    if runs.iter().any(|r| learner(r) != learner(runs[0])) {
        columns.push(Column::new(
            "learner".into(),
            text(&|r| learner(r).map(str::to_string)),
        ));
    }
    columns.extend([
        Column::new(
            "algorithm".into(),
            text(&|r| Some(cfg(r).algorithm.name().to_string())),
        ),
        Column::new("p".into(), num(&|r| Some(cfg(r).env.p))),
        Column::new("seed".into(), int(&|r| Some(cfg(r).seed))),
        Column::new(
            "episodes".into(),
            int(&|r| Some(cfg(r).train.episodes as u64)),
        ),
        Column::new("state".into(), text(&|r| Some(r.state.word().to_string()))),
        Column::new(
            "reason".into(),
            text(&|r| match &r.state {
                RunState::Failed(why) => Some(why.clone()),
                _ => None,
            }),
        ),
        Column::new(
            "average_reward".into(),
            num(&|r| m(r).map(|m| m.average_reward)),
        ),
        Column::new(
            "reward_variance".into(),
            num(&|r| m(r).map(|m| m.reward_variance)),
        ),
        Column::new("late_median".into(), num(&|r| m(r).map(|m| m.late_median))),
        Column::new(
            "late_trailing_min".into(),
            num(&|r| m(r).map(|m| m.late_trailing_min)),
        ),
        Column::new(
            "late_collapse".into(),
            runs.iter()
                .map(|r| m(r).map(|m| m.collapsed(s)))
                .collect::<Vec<Option<bool>>>(),
        ),
        Column::new(
            "episodes_to_threshold".into(),
            int(&|r| m(r).and_then(|m| m.episodes_to_threshold.map(|e| e as u64))),
        ),
        Column::new(
            "episodes_to_threshold_raw".into(),
            int(&|r| m(r).and_then(|m| m.episodes_to_threshold_raw.map(|e| e as u64))),
        ),
    ]);
    DataFrame::new_infer_height(columns)
}
