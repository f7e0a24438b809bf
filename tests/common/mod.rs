//! What the integration tests share: the binary under test, a spec file in a temporary
//! directory, a sweep run, and the run directories of an experiment.
#![allow(dead_code)] // each test crate uses its own part

pub mod learner;
pub mod tiny;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `auvtrack` binary under test.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_auvtrack")
}

/// A temporary directory holding `tiny.toml` with `text`.
pub fn spec_file(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("tiny.toml");
    std::fs::write(&spec, text).unwrap();
    (dir, spec)
}

/// The command `auvtrack run SPEC --results RESULTS --jobs JOBS EXTRA...`.
pub fn run_command(spec: &Path, results: &Path, jobs: &str, extra: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.arg("run")
        .arg(spec)
        .arg("--results")
        .arg(results)
        .args(["--jobs", jobs])
        .args(extra);
    c
}

/// Runs a sweep to its end and returns its output.
pub fn run(spec: &Path, results: &Path, jobs: &str, extra: &[&str]) -> Output {
    run_command(spec, results, jobs, extra).output().unwrap()
}

/// [`run`], asserting success (showing stderr otherwise).
pub fn run_ok(spec: &Path, results: &Path, jobs: &str) -> Output {
    let out = run(spec, results, jobs, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    out
}

/// The run directories of the experiment directory `exp`, sorted.
pub fn run_dirs(exp: &Path) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(exp)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    dirs
}

/// A process's stderr as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// A CSV the report wrote, read back by polars' own reader (headers on the first line).
pub fn read_csv(path: &Path) -> polars::prelude::DataFrame {
    use polars::prelude::*;
    CsvReadOptions::default()
        .with_has_header(true)
        .try_into_reader_with_file_path(Some(path.to_path_buf()))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .finish()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A column of a CSV read back, as text (a missing value as "").
pub fn strings(df: &polars::prelude::DataFrame, name: &str) -> Vec<String> {
    use polars::prelude::*;
    let c = df.column(name).unwrap().cast(&DataType::String).unwrap();
    let c = c.str().unwrap();
    (0..c.len())
        .map(|i| c.get(i).unwrap_or_default().to_string())
        .collect()
}

/// A column of a CSV read back, as numbers (a missing value as NaN).
pub fn numbers(df: &polars::prelude::DataFrame, name: &str) -> Vec<f64> {
    use polars::prelude::*;
    let c = df.column(name).unwrap().cast(&DataType::Float64).unwrap();
    let c = c.f64().unwrap();
    (0..c.len()).map(|i| c.get(i).unwrap_or(f64::NAN)).collect()
}

/// P(a > b) with ties one half, over all n m pairs: the Mann-Whitney statistic, computed
/// pair by pair as the report's probability of improvement is defined.
pub fn mann_whitney(a: &[f64], b: &[f64]) -> f64 {
    let wins: f64 = a
        .iter()
        .flat_map(|x| b.iter().map(move |y| (x, y)))
        .map(|(x, y)| match x.partial_cmp(y).unwrap() {
            std::cmp::Ordering::Greater => 1.0,
            std::cmp::Ordering::Equal => 0.5,
            std::cmp::Ordering::Less => 0.0,
        })
        .sum();
    wins / (a.len() * b.len()) as f64
}
