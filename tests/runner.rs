//! The runner: byte-identical results whatever the worker count, and a kill -9 mid-sweep
//! followed by a rerun ends with the same files as an uninterrupted sweep.

mod common;

use common::tiny::Tiny;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn tiny() -> String {
    Tiny {
        seeds: 2,
        algorithms: &["ddpg", "per-ddpg", "aerdpg"],
        p: &[0.0, 0.5],
        width: 16,
        batch: 16,
        capacity: 2000,
        episodes: 15,
        learning_starts: Some(100),
        trajectory_every: Some(5),
        eval_episodes: 2,
        ..Tiny::default()
    }
    .toml()
}

/// Every file of a sealed run: each depends only on the config (and the code).
const DETERMINISTIC: [&str; 7] = [
    "config.json",
    "episodes.parquet",
    "eval.parquet",
    "actor.f32",
    "critic.f32",
    "episodes.mcap",
    "DONE",
];

use common::{bin, spec_file as tiny_spec};

/// Runs `auvtrack COMMAND SPEC --results RESULTS ARGS...` and returns its output.
fn auvtrack(command: &str, spec: &Path, results: &Path, args: &[&str]) -> std::process::Output {
    Command::new(bin())
        .args([
            command,
            spec.to_str().unwrap(),
            "--results",
            results.to_str().unwrap(),
        ])
        .args(args)
        .output()
        .unwrap()
}

/// Starts `auvtrack run SPEC --results RESULTS --jobs JOBS` in the background.
fn spawn_sweep(spec: &Path, results: &Path, jobs: &str, stderr: Stdio) -> std::process::Child {
    common::run_command(spec, results, jobs, &[])
        .stderr(stderr)
        .spawn()
        .unwrap()
}

fn sweep(spec: &Path, results: &Path, jobs: usize) {
    common::run_ok(spec, results, &jobs.to_string());
}

fn run_dirs(results: &Path) -> Vec<PathBuf> {
    common::run_dirs(&results.join("tiny"))
}

fn assert_same_results(a: &Path, b: &Path) {
    let (da, db) = (run_dirs(a), run_dirs(b));
    assert_eq!(da.len(), 12);
    assert_eq!(
        da.iter()
            .map(|d| d.file_name().unwrap().to_owned())
            .collect::<Vec<_>>(),
        db.iter()
            .map(|d| d.file_name().unwrap().to_owned())
            .collect::<Vec<_>>()
    );
    for (x, y) in da.iter().zip(&db) {
        assert!(x.join("DONE").exists() && y.join("DONE").exists());
        for f in DETERMINISTIC {
            let (bx, by) = (
                std::fs::read(x.join(f)).unwrap(),
                std::fs::read(y.join(f)).unwrap(),
            );
            assert!(
                bx == by,
                "{} differs between {} and {}",
                f,
                x.display(),
                y.display()
            );
        }
    }
}

#[test]
fn results_are_byte_identical_with_one_or_two_workers() {
    let (dir, spec) = tiny_spec(&tiny());
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    sweep(&spec, &one, 1);
    sweep(&spec, &two, 2);
    assert_same_results(&one, &two);
    // A second call finds everything done and runs nothing.
    let out = auvtrack("run", &spec, &two, &[]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("0 sealed in this call, 12 done"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn kill_9_mid_sweep_then_rerun_equals_an_uninterrupted_sweep() {
    let (dir, spec) = tiny_spec(&tiny());
    let (clean, killed) = (dir.path().join("clean"), dir.path().join("killed"));
    sweep(&spec, &clean, 2);

    let mut child = spawn_sweep(&spec, &killed, "2", Stdio::null());
    // Wait until some runs are sealed, then kill at a pseudo-random moment after that.
    let t0 = Instant::now();
    let done = |d: &Path| -> usize {
        std::fs::read_dir(d.join("tiny")).map_or(0, |it| {
            it.filter(|e| e.as_ref().unwrap().path().join("DONE").exists())
                .count()
        })
    };
    while done(&killed) < 2 && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let jitter = (t0.elapsed().as_nanos() % 150) as u64;
    std::thread::sleep(Duration::from_millis(jitter));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();

    let sealed: Vec<(PathBuf, std::time::SystemTime)> = run_dirs(&killed)
        .into_iter()
        .filter(|d| d.join("DONE").exists())
        .map(|d| {
            (
                d.clone(),
                std::fs::metadata(d.join("DONE"))
                    .unwrap()
                    .modified()
                    .unwrap(),
            )
        })
        .collect();
    assert!(
        sealed.len() >= 2 && sealed.len() < 12,
        "the kill should land mid-sweep ({} sealed)",
        sealed.len()
    );

    sweep(&spec, &killed, 2);
    for (d, mtime) in &sealed {
        assert_eq!(
            std::fs::metadata(d.join("DONE"))
                .unwrap()
                .modified()
                .unwrap(),
            *mtime,
            "{} was redone",
            d.display()
        );
    }
    assert_same_results(&clean, &killed);
}

#[test]
fn a_diverging_run_is_marked_failed_and_the_others_go_on() {
    // A huge critic learning rate makes one cell's losses overflow to inf/NaN.
    let diverging = tiny().replace("seeds = 2", "seeds = 1")
        + "\n[[variant]]\nname = \"sane\"\n[[variant]]\nname = \"wild\"\n\"agent.critic_optimizer.lr\" = 1e30\n";
    let (dir, spec) = tiny_spec(&diverging);
    let results = dir.path().join("r");
    let out = auvtrack("run", &spec, &results, &["--jobs", "2"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("6 sealed in this call, 6 done, 6 failed (6 in this call, new: "),
        "{stderr}"
    );
    let dirs = run_dirs(&results);
    let failed: Vec<_> = dirs.iter().filter(|d| d.join("FAILED").exists()).collect();
    assert_eq!(failed.len(), 6);
    for d in &failed {
        assert!(!d.join("DONE").exists());
        assert!(std::fs::read_to_string(d.join("FAILED"))
            .unwrap()
            .contains("diverged"));
    }
    // A recorded failure is a result: the next call skips it and exits 0 ...
    let failed_at = std::fs::metadata(failed[0].join("FAILED"))
        .unwrap()
        .modified()
        .unwrap();
    let again = auvtrack("run", &spec, &results, &["--jobs", "2"]);
    let text = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(0), "{text}");
    assert!(
        text.contains("0 sealed in this call, 6 done, 6 failed (0 in this call)"),
        "{text}"
    );
    let modified = std::fs::metadata(failed[0].join("FAILED"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(modified, failed_at, "a failed run was redone");
    // ... unless asked to retry, which fails again, as new failures of this call.
    let retry = auvtrack("run", &spec, &results, &["--jobs", "2", "--retry-failed"]);
    let text = String::from_utf8_lossy(&retry.stderr);
    assert_eq!(retry.status.code(), Some(1), "{text}");
    assert!(text.contains("6 failed (6 in this call, new: "), "{text}");
    // The report counts them per cell and lists each with its reason.
    let report = Command::new(bin())
        .arg("report")
        .arg(results.join("tiny"))
        .output()
        .unwrap();
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    let md = std::fs::read_to_string(results.join("tiny").join("table2.md")).unwrap();
    assert_eq!(md.matches("1/0/0").count(), 6, "{md}");
    assert_eq!(md.matches("0/1/0 (!)").count(), 6, "{md}");
    assert!(md.contains("Failed runs (results, not retried)"), "{md}");
    assert_eq!(md.matches(": diverged in episode").count(), 6, "{md}");
    // The plan says so, with the reason.
    let plan = auvtrack("plan", &spec, &results, &[]);
    let text = String::from_utf8_lossy(&plan.stdout);
    assert!(
        text.contains("6 done") && text.contains("6 failed") && text.contains("diverged"),
        "{text}"
    );
}

#[test]
fn two_processes_on_one_results_directory_run_every_run_exactly_once() {
    let (dir, spec) = tiny_spec(&tiny());
    let results = dir.path().join("shared");
    let (a, b) = (
        spawn_sweep(&spec, &results, "1", Stdio::piped()),
        spawn_sweep(&spec, &results, "1", Stdio::piped()),
    );
    let ran = |child: std::process::Child| -> usize {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stderr).to_string();
        let summary = text
            .lines()
            .find(|l| l.starts_with("summary:"))
            .unwrap_or_else(|| panic!("{text}"));
        summary.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    let total = ran(a) + ran(b);
    assert_eq!(
        total, 12,
        "the two processes together ran {total} runs of 12"
    );
    let clean = dir.path().join("clean");
    sweep(&spec, &clean, 2);
    assert_same_results(&clean, &results);
}
