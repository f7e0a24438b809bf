//! The paper's numbers beside ours (`reproduction.csv`, issue 44's stage 2): a tiny sweep of
//! TD3 under the |eta| reading with the SPEC-reward return recorded; each of the paper's
//! numbers is the paper's (typed here from its Tables 2-4), our Table 2 means are the means
//! over seeds of the late-stage returns read here from each run's `episodes.parquet` (own and
//! SPEC reward), the Tables 3 and 4 means those of each seed's evaluation episodes read here
//! from its `eval.parquet`, and the ratio and the interval's verdict follow from them. And a
//! whole report under the SPEC reward (`report.units = "spec"`), read against the same returns.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::tiny::Tiny;
use common::{numbers, read_csv, strings};
use polars::prelude::*;

/// The paper's Table 2 (average reward, reward variance, episodes to -40) of DDPG and AERDPG at
/// p = 0 and 0.25, and Table 3's sway settling time of AERDPG, as printed.
const PAPER_TABLE2: [(&str, f64, [f64; 3]); 4] = [
    ("ddpg", 0.0, [-18.4416, 41.3573, 732.0]),
    ("ddpg", 0.25, [-36.6492, 63.3247, 1021.0]),
    ("aerdpg", 0.0, [-16.2437, 30.8670, 647.0]),
    ("aerdpg", 0.25, [-34.7070, 53.2815, 894.0]),
];
const PAPER_AERDPG_SWAY_SETTLING: f64 = 2.7473;

fn report(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["report".to_string(), dir.display().to_string()];
    for s in extra {
        args.extend(["--set".to_string(), s.to_string()]);
    }
    std::process::Command::new(common::bin())
        .args(&args)
        .output()
        .unwrap()
}

/// A parquet file read back by polars' own reader.
fn parquet(path: &Path) -> DataFrame {
    let file = std::fs::File::open(path).unwrap();
    ParquetReader::new(file).finish().unwrap()
}

/// The sealed runs of `exp` trained with `algorithm` at `p` (two: the sweep's seeds).
fn trained(exp: &Path, algorithm: &str, p: f64) -> Vec<PathBuf> {
    // The report's figures share the directory with the runs.
    let runs: Vec<PathBuf> = common::run_dirs(exp)
        .into_iter()
        .filter(|d| d.join("DONE").exists())
        .filter(|d| {
            let text = std::fs::read_to_string(d.join("config.json")).unwrap();
            let config: serde_json::Value = serde_json::from_str(&text).unwrap();
            let c = &config["config"];
            c["algorithm"] == algorithm && c["env"]["p"].as_f64() == Some(p)
        })
        .collect();
    assert_eq!(runs.len(), 2, "{algorithm} p = {p}");
    runs
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The late-stage mean of `column` (episodes 8..16 of 16: the report's default late half) of
/// each run trained with `algorithm` at `p`, averaged over those runs.
fn late_mean(exp: &Path, algorithm: &str, p: f64, column: &str) -> f64 {
    let per_run: Vec<f64> = trained(exp, algorithm, p)
        .iter()
        .map(|dir| {
            let returns = numbers(&parquet(&dir.join("episodes.parquet")), column);
            assert_eq!(returns.len(), 16);
            mean(&returns[8..])
        })
        .collect();
    mean(&per_run)
}

/// Each run's mean of `column` over its evaluation episodes at `p` (`eval.parquet`), for the
/// runs trained with `algorithm` at `p`, averaged over those runs.
fn eval_mean(exp: &Path, algorithm: &str, p: f64, column: &str) -> f64 {
    let per_run: Vec<f64> = trained(exp, algorithm, p)
        .iter()
        .map(|dir| {
            let df = parquet(&dir.join("eval.parquet"));
            let (ps, values) = (numbers(&df, "p"), numbers(&df, column));
            let at: Vec<f64> = (0..df.height())
                .filter(|&i| ps[i] == p)
                .map(|i| values[i])
                .collect();
            assert!(!at.is_empty());
            mean(&at)
        })
        .collect();
    mean(&per_run)
}

/// A tiny sweep of TD3 under the |eta| reading, `train.spec_return` as given, at p = 0 and
/// 0.25 under uniform and AER replay, 2 seeds: its experiment directory.
fn sweep(dir: &Path, spec_return: bool) -> PathBuf {
    let spec = Tiny {
        name: "candidate",
        seeds: 2,
        algorithms: &["ddpg", "aerdpg"],
        p: &[0.0, 0.25],
        agent: "learner = \"td3\"\n",
        train: if spec_return {
            "spec_return = true\n"
        } else {
            ""
        },
        eval_p: &[0.0, 0.25],
        tail: "[env.reward]\nposition = \"norm\"\n",
        ..Tiny::report_sized()
    };
    let spec_path = dir.join("candidate.toml");
    std::fs::write(&spec_path, spec.toml()).unwrap();
    let results = dir.join("results");
    common::run_ok(&spec_path, &results, "2");
    results.join("candidate")
}

#[test]
fn the_papers_numbers_stand_beside_ours_in_own_and_spec_reward() {
    let dir = tempfile::tempdir().unwrap();
    let exp = sweep(dir.path(), true);

    // TD3's cells stand for none of the paper's unless the report says so.
    let out = report(&exp, &["report.reproduction=true"]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    assert!(!exp.join("reproduction.csv").exists());

    let out = report(
        &exp,
        &["report.reproduction=true", "report.td3_as_paper=true"],
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    let df = read_csv(&exp.join("reproduction.csv"));
    let (tables, algorithms, ps, quantities) = (
        numbers(&df, "table"),
        strings(&df, "algorithm"),
        numbers(&df, "p"),
        strings(&df, "quantity"),
    );
    let (paper, ours, spec_mean) = (
        numbers(&df, "paper"),
        numbers(&df, "ours_mean"),
        numbers(&df, "spec_mean"),
    );
    let row = |table: f64, algorithm: &str, p: f64, quantity: &str| {
        (0..df.height())
            .find(|&i| {
                tables[i] == table
                    && algorithms[i] == algorithm
                    && ps[i] == p
                    && quantities[i] == quantity
            })
            .unwrap_or_else(|| panic!("no row {table} {algorithm} {p} {quantity}: {df}"))
    };
    // Table 2: 3 numbers of each of the 4 cells; Table 3: 6 of each of the 2 algorithms at
    // p = 0; Table 4: 4 of each at p = 0.25.
    assert_eq!(df.height(), 12 + 12 + 8, "{df}");
    for (algorithm, p, numbers) in PAPER_TABLE2 {
        let i = row(2.0, algorithm, p, "average reward");
        assert_eq!(paper[i], numbers[0]);
        let own = late_mean(&exp, algorithm, p, "return");
        let under_spec = late_mean(&exp, algorithm, p, "return_spec");
        assert!((ours[i] - own).abs() < 1e-9, "{} vs {own}", ours[i]);
        assert!((spec_mean[i] - under_spec).abs() < 1e-9, "{}", spec_mean[i]);
        assert!(own != under_spec, "the readings differ");
        assert_eq!(paper[row(2.0, algorithm, p, "reward variance")], numbers[1]);
        assert_eq!(paper[row(2.0, algorithm, p, "episodes to -40")], numbers[2]);
    }
    // Tables 3 and 4: each seed's mean over its evaluation episodes at the table's p,
    // averaged over the seeds.
    let i = row(3.0, "aerdpg", 0.0, "sway settling time (s)");
    assert_eq!(paper[i], PAPER_AERDPG_SWAY_SETTLING);
    for (table, p, quantity, column) in [
        (
            3.0,
            0.0,
            "heave steady-state error (m)",
            "steady_state_error_z",
        ),
        (3.0, 0.0, "sway overshoot (m)", "overshoot_y"),
        (4.0, 0.25, "mean |y| (m)", "mean_abs_y"),
    ] {
        let expected = eval_mean(&exp, "aerdpg", p, column);
        let got = ours[row(table, "aerdpg", p, quantity)];
        assert!(
            (got - expected).abs() < 1e-12,
            "{quantity}: {got} vs {expected}"
        );
    }
    // Table 2's average reward is over both runs of its cell, in either reward.
    let i = row(2.0, "ddpg", 0.25, "average reward");
    for prefix in ["ours", "spec"] {
        assert_eq!(numbers(&df, &format!("{prefix}_seeds"))[i], 2.0);
        assert_eq!(numbers(&df, &format!("{prefix}_seeds_of"))[i], 2.0);
    }
    // Each ratio is ours / paper, and the interval holds the paper's number or not.
    let (ratio, lo, hi, holds) = (
        numbers(&df, "ours_ratio"),
        numbers(&df, "ours_ci_low"),
        numbers(&df, "ours_ci_high"),
        strings(&df, "ours_holds"),
    );
    let seeds = numbers(&df, "ours_seeds");
    for i in 0..df.height() {
        if ours[i].is_nan() || seeds[i] < 2.0 {
            assert_eq!(holds[i], "");
            continue;
        }
        assert!((ratio[i] - ours[i] / paper[i]).abs() < 1e-12);
        let inside = lo[i] <= paper[i] && paper[i] <= hi[i];
        assert_eq!(holds[i], if inside { "yes" } else { "no" });
    }
}

/// `report.units = "spec"`: every run's Table 2 metrics are its late-stage SPEC-reward
/// returns (read back here from `episodes.parquet`), in a subset of its own beside the runs'
/// own, whose reproduction table is the own report's SPEC column; runs made without
/// `train.spec_return` are refused, naming the key.
#[test]
fn a_report_under_the_spec_reward_reads_every_run_in_it() {
    let dir = tempfile::tempdir().unwrap();
    let exp = sweep(dir.path(), true);
    let beside = ["report.reproduction=true", "report.td3_as_paper=true"];
    assert!(report(&exp, &beside).status.success());
    let out = report(&exp, &[beside[0], beside[1], "report.units=spec"]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let spec_dir = exp.join("subsets").join("units=spec");
    for (dir, column) in [(&exp, "return"), (&spec_dir, "return_spec")] {
        let runs = read_csv(&dir.join("runs.csv"));
        let (algorithms, ps, rewards) = (
            strings(&runs, "algorithm"),
            numbers(&runs, "p"),
            numbers(&runs, "average_reward"),
        );
        for (algorithm, p, _) in PAPER_TABLE2 {
            let of: Vec<f64> = (0..runs.height())
                .filter(|&i| algorithms[i] == algorithm && ps[i] == p)
                .map(|i| rewards[i])
                .collect();
            let expected = late_mean(&exp, algorithm, p, column);
            assert!(
                (mean(&of) - expected).abs() < 1e-9,
                "{column}: {of:?} vs {expected}"
            );
        }
    }
    let table2 = std::fs::read_to_string(spec_dir.join("table2.md")).unwrap();
    assert!(
        table2.contains("Every return here is under the SPEC reward"),
        "{table2}"
    );
    let (own, spec) = (
        read_csv(&exp.join("reproduction.csv")),
        read_csv(&spec_dir.join("reproduction.csv")),
    );
    assert_eq!(own.height(), spec.height());
    let (a, b, tables) = (
        numbers(&own, "spec_mean"),
        numbers(&spec, "ours_mean"),
        numbers(&own, "table"),
    );
    for i in (0..own.height()).filter(|&i| tables[i] == 2.0) {
        assert!(
            a[i] == b[i] || (a[i].is_nan() && b[i].is_nan()),
            "{own}\n{spec}"
        );
    }
    assert!(
        spec.column("spec_mean").is_err(),
        "no SPEC column beside SPEC"
    );

    let other = tempfile::tempdir().unwrap();
    let exp = sweep(other.path(), false);
    let out = report(&exp, &["report.units=spec"]);
    assert!(!out.status.success());
    let err = common::stderr(&out);
    assert!(
        err.contains("has no return under the SPEC reward") && err.contains("train.spec_return"),
        "{err}"
    );
}
