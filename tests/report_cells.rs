//! The report follows the plan: one row per cell (variant x every grid axis), seeds counted
//! within it, numbers equal to an independent computation from the runs' episodes.parquet;
//! and `auvtrack train`'s summary uses the same definitions as the report.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::bin;
use common::read_csv;
use common::tiny::Tiny;
use polars::prelude::*;

/// Two values of an extra grid axis (agent.tau) x two variants x 2 seeds: 4 cells of 2 runs.
fn cells() -> String {
    Tiny {
        name: "cells",
        seeds: 2,
        algorithms: &["ddpg"],
        p: &[0.0],
        grid: "\"agent.tau\" = [0.01, 0.05]\n",
        tail: "[[variant]]\nname = \"plain\"\n[[variant]]\nname = \"noisy\"\n\"agent.exploration_std\" = 0.3\n",
        ..Tiny::report_sized()
    }.toml()
}

fn sweep(dir: &Path) -> PathBuf {
    let exp = run_spec(dir, &cells(), "cells");
    let out = report(&exp, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exp
}

/// Runs the spec `text` (named `name`) with 2 workers into `dir/r`; its experiment directory.
fn run_spec(dir: &Path, text: &str, name: &str) -> PathBuf {
    let spec = dir.join(format!("{name}.toml"));
    std::fs::write(&spec, text).unwrap();
    let results = dir.join("r");
    let out = Command::new(bin())
        .args(["run", spec.to_str().unwrap(), "--results"])
        .arg(&results)
        .args(["--jobs", "2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    results.join(name)
}

/// `auvtrack report EXP ARGS...`.
fn report(exp: &Path, args: &[&str]) -> std::process::Output {
    Command::new(bin())
        .arg("report")
        .arg(exp)
        .args(args)
        .output()
        .unwrap()
}

/// Mean of the raw return over episodes n/2..n of one run, read straight from its Parquet.
fn late_mean(run: &Path) -> f64 {
    let df = ParquetReader::new(std::fs::File::open(run.join("episodes.parquet")).unwrap())
        .finish()
        .unwrap();
    let r: Vec<f64> = df
        .column("return")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let late = &r[r.len() / 2..];
    late.iter().sum::<f64>() / late.len() as f64
}

#[test]
fn table2_has_one_row_per_cell_of_the_plan_with_numbers_from_the_runs() {
    let dir = tempfile::tempdir().unwrap();
    let exp = sweep(dir.path());
    let table = read_csv(&exp.join("table2.csv"));
    assert_eq!(table.height(), 4, "{table}");
    let tau = table
        .column("agent.tau")
        .unwrap()
        .cast(&DataType::Float64)
        .unwrap();
    let tau = tau.f64().unwrap();
    let variant = table.column("variant").unwrap().str().unwrap().clone();
    let done = table.column("seeds_done").unwrap().i64().unwrap().clone();
    let mean = table
        .column("average_reward_mean")
        .unwrap()
        .f64()
        .unwrap()
        .clone();

    // The same numbers from the run directories themselves.
    for i in 0..table.height() {
        let (t, v) = (tau.get(i).unwrap(), variant.get(i).unwrap());
        assert_eq!(done.get(i), Some(2), "tau {t} {v}: seeds");
        let members: Vec<PathBuf> = std::fs::read_dir(&exp)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.join("DONE").exists())
            .filter(|p| {
                let meta: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(p.join("config.json")).unwrap())
                        .unwrap();
                meta["variant"] == v && meta["config"]["agent"]["tau"].as_f64() == Some(t)
            })
            .collect();
        assert_eq!(members.len(), 2, "tau {t} {v}");
        let want = members.iter().map(|p| late_mean(p)).sum::<f64>() / 2.0;
        let got = mean.get(i).unwrap();
        assert!(
            (got - want).abs() < 1e-9 * want.abs().max(1.0),
            "tau {t} {v}: {got} vs {want}"
        );
    }

    // The per-run table names every run with its cell, and the caption the window used.
    let runs = read_csv(&exp.join("runs.csv"));
    assert_eq!(runs.height(), 8);
    for col in [
        "variant",
        "agent.tau",
        "seed",
        "late_median",
        "episodes_to_threshold",
    ] {
        assert!(runs.column(col).is_ok(), "runs.csv lacks {col}");
    }
    let md = std::fs::read_to_string(exp.join("table2.md")).unwrap();
    assert!(md.contains("episodes 8..15 of 16"), "{md}");
    // Every cell has its line in the learning-curve figure.
    let svg = std::fs::read_to_string(exp.join("figures/learning_curves.svg")).unwrap();
    for label in [
        "tau=0.01 [plain]",
        "tau=0.05 [plain]",
        "tau=0.01 [noisy]",
        "tau=0.05 [noisy]",
    ] {
        assert!(svg.contains(label), "the figure lacks {label}");
    }
}

#[test]
fn only_variant_selects_by_variant_name_in_plan_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let exp = sweep(dir.path());
    let plan = Command::new(bin())
        .args([
            "plan",
            dir.path().join("cells.toml").to_str().unwrap(),
            "--results",
        ])
        .arg(dir.path().join("r"))
        .args(["--only", "variant=noisy"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&plan.stdout);
    assert!(text.contains(": 4 runs"), "{text}");
    assert!(text.contains("states: 4 done"), "{text}");
    let out = Command::new(bin())
        .arg("report")
        .arg(&exp)
        .args(["--only", "variant=noisy"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = read_csv(&exp.join("subsets/variant=noisy/table2.csv"));
    assert_eq!(table.height(), 2);
    // The full report's tables are untouched.
    assert_eq!(read_csv(&exp.join("table2.csv")).height(), 4);
}

#[test]
fn each_setting_is_compared_with_the_reference_setting() {
    let dir = tempfile::tempdir().unwrap();
    let exp = sweep(dir.path());
    let out = Command::new(bin())
        .arg("report")
        .arg(&exp)
        .args(["--set", "report.reference=variant=plain"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Two settings (tau) of the other variant, each against plain at the same tau: but the
    // reference is a variant, so every noisy cell is compared with the plain cell of its tau.
    let t = read_csv(&exp.join("over_reference.csv"));
    assert_eq!(t.height(), 2, "{t}");
    let poi = t.column("poi_over_reference").unwrap().f64().unwrap();
    assert!(poi.into_no_null_iter().all(|v| (0.0..=1.0).contains(&v)));
    // A reference that names nothing is an error, not an empty table.
    let out = Command::new(bin())
        .arg("report")
        .arg(&exp)
        .args(["--set", "report.reference=variant=nonesuch"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("names no setting"));
    // A reference whose runs have not finished (a sweep in progress: here their DONE removed,
    // as while they run) is a warning; the rest of the report is written, and the comparison
    // tables of the earlier report are gone rather than left stale.
    for e in std::fs::read_dir(&exp).unwrap() {
        let run = e.unwrap().path();
        if run.join("DONE").exists() {
            let meta = std::fs::read_to_string(run.join("config.json")).unwrap();
            if meta.contains("\"variant\": \"plain\"") {
                std::fs::remove_file(run.join("DONE")).unwrap();
            }
        }
    }
    let out = report(
        &exp,
        &["--sealed", "--set", "report.reference=variant=plain"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("none of its runs has finished yet"), "{err}");
    assert_eq!(read_csv(&exp.join("table2.csv")).height(), 2);
    assert!(!exp.join("over_reference.csv").exists());
}

/// The comparison with the reference averaged over p: one row per setting, whose value is the
/// mean of that setting's per-p probabilities in `over_reference.csv`, inside its interval.
#[test]
fn the_comparison_with_the_reference_is_also_averaged_over_p() {
    let dir = tempfile::tempdir().unwrap();
    let two_p = cells()
        .replace("name = \"cells\"", "name = \"two-p\"")
        .replace("\"agent.tau\" = [0.01, 0.05]\n", "")
        .replace("\"env.p\" = [0.0]", "\"env.p\" = [0.0, 0.5]");
    let exp = run_spec(dir.path(), &two_p, "two-p");
    let out = report(&exp, &["--set", "report.reference=variant=plain"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let per_p = read_csv(&exp.join("over_reference.csv"));
    assert_eq!(per_p.height(), 2, "{per_p}");
    let per_p_mean = per_p
        .column("poi_over_reference")
        .unwrap()
        .f64()
        .unwrap()
        .mean()
        .unwrap();
    let t = read_csv(&exp.join("over_reference_across_p.csv"));
    assert_eq!(t.height(), 1, "{t}");
    let cell = |name: &str| t.column(name).unwrap().get(0).unwrap().to_string();
    assert_eq!(cell("variant"), "\"noisy\"");
    assert_eq!(cell("p_values"), "\"0;0.5\"");
    assert_eq!(
        (cell("runs_setting"), cell("runs_reference")),
        ("4".into(), "4".into())
    );
    // A bound of exactly 0 or 1 is written as an integer.
    let f = |name: &str| {
        let c = t.column(name).unwrap().cast(&DataType::Float64).unwrap();
        c.f64().unwrap().get(0).unwrap()
    };
    let average = f("average_poi_over_reference");
    assert!(
        (average - per_p_mean).abs() < 1e-12,
        "{average} vs {per_p_mean}"
    );
    assert!(f("ci_low") <= average && average <= f("ci_high"), "{t}");
    // The sweep at one p of the other tests has no such table.
    let one_p = sweep(dir.path());
    let out = report(&one_p, &["--set", "report.reference=variant=plain"]);
    assert!(out.status.success());
    assert!(!one_p.join("over_reference_across_p.csv").exists());
}

#[test]
fn runs_of_one_cell_that_differ_beyond_their_seed_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let exp = sweep(dir.path());
    // An edited spec rerun into the same directory: one run of a cell with another gamma.
    let run = std::fs::read_dir(&exp)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("DONE").exists())
        .unwrap();
    let path = run.join("config.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    meta["config"]["agent"]["gamma"] = serde_json::json!(0.9);
    std::fs::write(&path, serde_json::to_string_pretty(&meta).unwrap()).unwrap();
    let out = Command::new(bin())
        .arg("report")
        .arg(&exp)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("differ in more than their seed (agent.gamma)"),
        "{err}"
    );
}

#[test]
fn train_summary_and_report_agree_on_every_run() {
    let dir = tempfile::tempdir().unwrap();
    let exp = sweep(dir.path());
    let runs = read_csv(&exp.join("runs.csv"));
    for i in 0..runs.height() {
        let id = runs.column("run").unwrap().str().unwrap().get(i).unwrap();
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(exp.join(id).join("config.json")).unwrap(),
        )
        .unwrap();
        let c = &meta["config"];
        let out = Command::new(bin())
            .args(["train", "--algo", "ddpg", "--p", "0", "--episodes", "16"])
            .args(["--seed", &c["seed"].to_string()])
            .args(["--set", &format!("agent.tau={}", c["agent"]["tau"])])
            .args([
                "--set",
                &format!("agent.exploration_std={}", c["agent"]["exploration_std"]),
            ])
            .args([
                "--set",
                "env.steps_per_episode=50",
                "--set",
                "replay.capacity=500",
            ])
            .args([
                "--set",
                "agent.actor_hidden=[16, 16]",
                "--set",
                "agent.critic_state_hidden=[16]",
            ])
            .args([
                "--set",
                "agent.critic_action_hidden=[16]",
                "--set",
                "agent.critic_joint_hidden=[16]",
            ])
            .args([
                "--set",
                "agent.batch_size=16",
                "--set",
                "train.trajectory_every=0",
            ])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary = text.lines().find(|l| l.starts_with("# summary")).unwrap();
        let median = runs
            .column("late_median")
            .unwrap()
            .f64()
            .unwrap()
            .get(i)
            .unwrap();
        assert!(
            summary.contains(&format!("median R_f {median:.3}")),
            "{id}: report says late median {median:.3}; train says {summary}"
        );
        let to = runs
            .column("episodes_to_threshold")
            .unwrap()
            .cast(&DataType::Int64)
            .unwrap()
            .i64()
            .unwrap()
            .get(i)
            .map_or("never".to_string(), |e| e.to_string());
        assert!(
            summary.contains(&format!("(trailing 10 R_f) {to};")),
            "{id}: report says {to}; train says {summary}"
        );
    }
}

#[test]
fn runs_of_different_reward_readings_are_flagged_where_their_returns_meet() {
    let dir = tempfile::tempdir().unwrap();
    let text = Tiny {
        name: "readings",
        seeds: 2,
        algorithms: &["ddpg", "aerdpg"],
        p: &[0.0, 0.25],
        tail: "[[variant]]\nname = \"spec\"\n[[variant]]\nname = \"norm\"\nenv.reward.position = \"norm\"\n",
        ..Tiny::report_sized()
    }
    .toml();
    let note = "differ in their reward reading";
    let read = |exp: &Path, table: &str| {
        std::fs::read_to_string(exp.join(table)).unwrap_or_else(|e| panic!("{table}: {e}"))
    };
    let exp = run_spec(dir.path(), &text, "readings");
    let out = report(&exp, &["--set", "report.reference=variant=spec"]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    for table in [
        "table2.md",
        "statistics.md",
        "over_reference.md",
        "over_reference_across_p.md",
        "improvement.md",
        "verdicts.md",
    ] {
        let md = read(&exp, table);
        assert!(md.contains(note), "{table}: {md}");
    }
    // Settings that differ in other keys, all of one reading: no note.
    let exp = sweep(dir.path());
    let out = report(&exp, &["--set", "report.reference=variant=plain"]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    for table in ["table2.md", "statistics.md", "over_reference.md"] {
        let md = read(&exp, table);
        assert!(!md.contains(note), "{table}: {md}");
    }
}
