//! Bad input as a new user gives it: every case exits 2 with one line that names the flag or
//! key and what is allowed, and leaves the disk as it was. A table per kind of input.

mod common;

use std::path::Path;
use std::process::Command;

use common::tiny::Tiny;
use common::{bin, spec_file};

/// A tiny spec: 2 runs of 3 short episodes (the learner starts at once).
fn tiny() -> String {
    Tiny {
        algorithms: &["ddpg", "aerdpg"],
        p: &[],
        steps: 20,
        width: 8,
        batch: 8,
        capacity: 100,
        episodes: 3,
        learning_starts: Some(20),
        trajectory_every: None,
        eval_episodes: 1,
        eval_p: &[0.0],
        ..Tiny::default()
    }
    .toml()
}

fn auvtrack(args: &[&str], cwd: &Path) -> (Option<i32>, String, String) {
    let out = Command::new(bin())
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Every path under `dir` with its bytes, to show that a refused command wrote nothing.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.push((p.display().to_string(), Vec::new()));
                stack.push(p);
            } else {
                out.push((p.display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Runs each case (arguments, the words its message must hold) in `cwd` and checks exit 2,
/// one line on stderr holding every word, nothing on stdout, and no change on disk.
fn refused(cases: &[(&[&str], &[&str])], cwd: &Path) {
    for (args, words) in cases {
        let before = snapshot(cwd);
        let (code, out, err) = auvtrack(args, cwd);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{args:?}: not one line: {err}"
        );
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        for w in *words {
            assert!(err.contains(w), "{args:?}: {err} lacks {w:?}");
        }
        assert_eq!(out, "", "{args:?}");
        assert!(snapshot(cwd) == before, "{args:?} changed the disk");
    }
}

#[test]
fn the_issues_cases_1_to_5_and_7_exit_2_with_one_line() {
    let (dir, spec) = spec_file(&tiny());
    let spec = spec.to_str().unwrap();
    refused(
        &[
            // 1: the replay buffer checked against this machine's memory before allocating.
            (
                &[
                    "train",
                    "--episodes",
                    "2",
                    "--set",
                    "replay.capacity=100000000000",
                ],
                &["replay.capacity", "memory", "at most", "transitions"],
            ),
            // 2: a filter that selects nothing.
            (
                &["run", spec, "--only", "variant=nosuch"],
                &[
                    "--only variant=nosuch",
                    "selects none of the 2 runs",
                    "allowed",
                ],
            ),
            (
                &["run", spec, "--only", "algorithm=per-ddpg"],
                &[
                    "--only algorithm=per-ddpg",
                    "allowed values of algorithm there: \"aerdpg\", \"ddpg\"",
                ],
            ),
            // 3
            (&["run", spec, "--jobs", "0"], &["--jobs 0", "at least 1"]),
            // 4
            (
                &["eval", "--controller", "pd", "--p", "0", "--episodes", "0"],
                &["--episodes 0", "at least 1"],
            ),
            // 5
            (
                &["eval", "--set", "env.sigma_obs=inf"],
                &["env.sigma_obs", "finite"],
            ),
            (
                &["eval", "--set", "env.sigma_obs=nan"],
                &["env.sigma_obs", "finite"],
            ),
            (
                &["eval", "--set", "eval.p=[0.5, -inf]"],
                &["eval.p", "finite"],
            ),
            // 7
            (&["train", "--p", "-1"], &["env.p", "[0, 1]"]),
            (&["eval", "--p", "-0.5"], &["env.p", "[0, 1]"]),
        ],
        dir.path(),
    );
}

#[test]
fn every_flag_refuses_a_bad_value_in_one_line() {
    let (dir, spec) = spec_file(&tiny());
    let spec = spec.to_str().unwrap();
    let no_run = dir.path().join("nothing");
    let no_run = no_run.to_str().unwrap();
    refused(
        &[
            (&["plan", spec, "--jobs", "0"], &["--jobs 0"]),
            (
                &["plan", spec, "--only", "seed=7"],
                &["--only seed=7", "allowed values of seed there: 0"],
            ),
            (
                &["plan", spec, "--only", "nokey=1"],
                &["--only nokey=1", "unknown key"],
            ),
            (
                &["plan", spec, "--only", "algorithm"],
                &["--only algorithm", "KEY=VALUE"],
            ),
            (
                &["plan", spec, "--shard", "2/2"],
                &["--shard 2/2", "0 <= I < N"],
            ),
            (
                &["run", spec, "--deadline", "soon"],
                &["--deadline", "duration"],
            ),
            (
                &["run", spec, "--progress-interval", "0"],
                &["--progress-interval 0"],
            ),
            (&["run", spec, "--jobs", "-2"], &["--jobs"]),
            (&["run", spec, "--jobs", "many"], &["--jobs", "many"]),
            (&["run", spec, "--nosuch"], &["--nosuch"]),
            (&["run"], &["<SPEC>"]),
            (&["run", "missing.toml"], &["missing.toml"]),
            (&["train", "--algo", "sac"], &["sac", "per-ddpg"]),
            (
                &["train", "--episodes", "0"],
                &["train.episodes", "at least 1"],
            ),
            (&["train", "--p", "abc"], &["--p", "abc"]),
            (&["train", "--seed", "-1"], &["--seed"]),
            (
                &["eval", "--controller", "bogus"],
                &["--controller bogus", "allowed"],
            ),
            (
                &["eval", "--controller", &format!("run:{no_run}")],
                &[no_run],
            ),
            (&["eval", "--start", "middle"], &["--start", "middle"]),
            (&["eval", "--set", "env.p"], &["env.p", "KEY=VALUE"]),
            (&["bench", "env", "--reps", "0"], &["--reps 0"]),
            (&["verify", no_run, "--jobs", "0"], &["--jobs 0"]),
            (&["verify", no_run], &[no_run, "config.json"]),
            (
                &["report", no_run],
                &[no_run, "not an experiment directory"],
            ),
            (
                &["report", ".", "--set", "report.bootstrap_reps=inf"],
                &["report.bootstrap_reps", "finite"],
            ),
            (
                &["report", ".", "--set", "report.nosuch=1"],
                &["report.nosuch", "unknown key"],
            ),
            (&["inspect", no_run], &[no_run]),
            (&["policy", no_run, "--points", "4"], &["--points 4", "odd"]),
            (
                &["policy", no_run, "--extent", "nan"],
                &["--extent", "positive"],
            ),
            (
                &["submit", spec, "--cpus-per-task", "0", "--dry-run"],
                &["--cpus-per-task 0"],
            ),
            (
                &["submit", spec, "--tasks", "0", "--dry-run"],
                &["--tasks 0"],
            ),
            (&["nosuch"], &["nosuch"]),
        ],
        dir.path(),
    );
}

#[test]
fn set_values_of_the_wrong_type_or_range_name_the_key() {
    let (dir, _) = spec_file(&tiny());
    let cases: &[(&str, &[&str])] = &[
        (
            "env.include_heave_uw=maybe",
            &["env.include_heave_uw", "boolean"],
        ),
        ("agent.batch_size=1.5", &["agent.batch_size", "integer"]),
        ("agent.batch_size=-3", &["agent.batch_size"]),
        ("agent.batch_size=0", &["agent.batch_size"]),
        (
            "replay.alpha.shape=cubic",
            &["replay.alpha.shape", "linear"],
        ),
        (
            "agent.actor_hidden=[0]",
            &["agent.actor_hidden", "positive"],
        ),
        ("agent.actor_hidden=8", &["agent.actor_hidden", "list"]),
        ("agent.precision=f64", &["agent.precision", "bf16"]),
        ("algorithm=sac", &["algorithm", "per-ddpg"]),
        ("env=1", &["env", "is a table"]),
        ("env.sigma_obs=-1", &["env.sigma_obs"]),
        ("env.sigma_obs=\"x\"", &["env.sigma_obs", "number"]),
        (
            "train.learning_starts=-inf",
            &["train.learning_starts", "finite"],
        ),
        ("seed=-1", &["seed"]),
        ("replay.capacity=8", &["replay.capacity", "batch"]),
    ];
    for (setting, words) in cases {
        let (code, _, err) = auvtrack(&["eval", "--episodes", "1", "--set", setting], dir.path());
        assert_eq!(code, Some(2), "{setting}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{setting}: {err}");
        for w in *words {
            assert!(err.contains(w), "{setting}: {err} lacks {w:?}");
        }
    }
}

#[test]
fn a_damaged_record_is_named_by_report_and_run_reruns_it_saying_why() {
    let (dir, spec) = spec_file(&tiny());
    let results = dir.path().join("results");
    let r = results.to_str().unwrap();
    let s = spec.to_str().unwrap();
    let (code, _, err) = auvtrack(&["run", s, "--results", r, "--jobs", "1"], dir.path());
    assert_eq!(code, Some(0), "{err}");
    let exp = results.join("tiny");
    let report = |cwd: &Path| auvtrack(&["report", exp.to_str().unwrap()], cwd);
    let (code, out, err) = report(dir.path());
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("2 finished runs"), "{out}");
    assert!(!err.contains("damaged"), "{err}");
    let mut runs: Vec<_> = common::run_dirs(&exp);
    runs.retain(|p| p.join("DONE").exists());
    assert_eq!(runs.len(), 2);

    // Each record file DONE lists, truncated in turn: named, counted as damaged, left out.
    let done: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs[0].join("DONE")).unwrap()).unwrap();
    let files: Vec<String> = done["record"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    assert!(files.contains(&"episodes.parquet".to_string()), "{files:?}");
    for name in &files {
        let path = runs[0].join(name);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let (code, out, err) = report(dir.path());
        assert_eq!(code, Some(0), "{name}: {err}");
        let id = runs[0].file_name().unwrap().to_str().unwrap();
        let warning = err
            .lines()
            .find(|l| l.contains(id) && l.contains("damaged"))
            .unwrap_or_else(|| panic!("{name}: no warning naming the run: {err}"));
        assert!(
            warning.contains(&format!("{name} differs from the hash in DONE")),
            "{warning}"
        );
        assert!(err.contains("1 damaged run(s)"), "{err}");
        assert!(out.contains("1 finished runs"), "{name}: {out}");
        assert!(
            out.contains("Damaged runs") && out.contains(id),
            "{name}: {out}"
        );
        std::fs::write(&path, &bytes).unwrap();
    }
    // A missing file and an unreadable DONE are named too.
    let parquet = runs[1].join("episodes.parquet");
    let kept = std::fs::read(&parquet).unwrap();
    std::fs::remove_file(&parquet).unwrap();
    let (_, _, err) = report(dir.path());
    assert!(
        err.contains("episodes.parquet, listed in DONE, cannot be read"),
        "{err}"
    );
    let done_file = runs[0].join("DONE");
    let seal = std::fs::read(&done_file).unwrap();
    std::fs::write(&done_file, b"{ not json").unwrap();
    let (_, _, err) = report(dir.path());
    assert!(err.contains("DONE is not a readable seal"), "{err}");
    assert!(err.contains("2 damaged run(s)"), "{err}");

    // `run` says which runs it redoes and why, and seals them again byte for byte.
    std::fs::write(&done_file, &seal).unwrap();
    let bytes = kept.clone();
    std::fs::write(&parquet, &bytes[..10]).unwrap();
    let (code, _, err) = auvtrack(&["run", s, "--results", r, "--jobs", "1"], dir.path());
    assert_eq!(code, Some(0), "{err}");
    let id = runs[1].file_name().unwrap().to_str().unwrap();
    assert!(
        err.contains(&format!("run {id}: its record is damaged (episodes.parquet differs from the hash in DONE); running it again")),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&parquet).unwrap(),
        kept,
        "the rerun gives the sealed bytes"
    );
    let (_, out, err) = report(dir.path());
    assert!(
        out.contains("2 finished runs") && !err.contains("damaged"),
        "{err}"
    );
}

#[test]
fn report_names_an_unreadable_config_and_leaves_the_run_out() {
    let (dir, spec) = spec_file(&tiny());
    let results = dir.path().join("results");
    let (code, _, err) = auvtrack(
        &[
            "run",
            spec.to_str().unwrap(),
            "--results",
            results.to_str().unwrap(),
            "--only",
            "algorithm=ddpg",
        ],
        dir.path(),
    );
    assert_eq!(code, Some(0), "{err}");
    let exp = results.join("tiny");
    let fake = exp.join("fake-run");
    std::fs::create_dir_all(&fake).unwrap();
    std::fs::write(
        fake.join("config.json"),
        b"{\"config\": {\"env\": {\"nosuch\": 1}}}",
    )
    .unwrap();
    let (code, out, err) = auvtrack(&["report", exp.to_str().unwrap()], dir.path());
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("fake-run/config.json: its `config` is not a run's config")
            && err.contains("left out"),
        "{err}"
    );
    assert!(out.contains("1 finished runs"), "{out}");
    // The report's own --only is checked against the runs on disk before anything is written.
    let before = snapshot(&exp);
    let (code, _, err) = auvtrack(
        &["report", exp.to_str().unwrap(), "--only", "env.p=0.5"],
        dir.path(),
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--only env.p=0.5") && err.contains("allowed values of env.p there: 0.0"),
        "{err}"
    );
    assert!(snapshot(&exp) == before);
}
