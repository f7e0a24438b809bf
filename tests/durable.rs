//! Durable sweeps: a run killed at any moment and resumed ends byte-identical to one that
//! never stopped; SIGTERM and `--deadline` stop with checkpoints and exit 0; `verify`
//! re-derives a record; the ignore rules keep records in and heavy files out; a records-only
//! copy of a sweep reports the same tables.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// One run, a few seconds long, checkpointing every 3 of its 45 episodes.
fn one_run() -> String {
    Tiny {
        width: 32,
        episodes: 45,
        trajectory_every: Some(5),
        train: "checkpoint_every = 3\n",
        ..Tiny::default()
    }
    .toml()
}

use common::tiny::Tiny;
use common::{bin, spec_file, stderr};

fn command(args: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.args(args);
    c
}

fn sweep(spec: &Path, results: &Path, extra: &[&str]) -> Output {
    common::run(spec, results, "1", extra)
}

/// Every file under `dir` (relative path, bytes), sorted.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else if path.extension().is_none_or(|e| e != "claim") {
                let rel = path.strip_prefix(root).unwrap().to_path_buf();
                out.push((rel, std::fs::read(&path).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn assert_same_tree(a: &Path, b: &Path) {
    let (ta, tb) = (tree(a), tree(b));
    let names = |t: &[(PathBuf, Vec<u8>)]| t.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&ta), names(&tb), "the two results hold other files");
    for ((name, x), (_, y)) in ta.iter().zip(&tb) {
        assert!(x == y, "{} differs", name.display());
    }
}

fn run_dirs(results: &Path) -> Vec<PathBuf> {
    common::run_dirs(&results.join("tiny"))
}

/// A small deterministic generator for the kill moments.
struct Lcg(u64);
impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn sigkill_at_20_moments_then_resume_equals_an_uninterrupted_run_file_for_file() {
    let (dir, spec) = spec_file(&one_run());
    let (clean, killed) = (dir.path().join("clean"), dir.path().join("killed"));
    let t0 = Instant::now();
    assert!(sweep(&spec, &clean, &[]).status.success());
    let whole = t0.elapsed();

    // Each attempt resumes from the last checkpoint and is killed a pseudo-random moment
    // later: early ones land in updates and checkpoint writes, late ones in evaluation and
    // sealing once the run nears its end.
    let mut rng = Lcg(20);
    let mut kills = 0;
    for _ in 0..20 {
        let mut child = common::run_command(&spec, &killed, "1", &[])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(whole.mul_f64(0.02 + 0.12 * rng.unit()));
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        child.wait().unwrap();
    }
    assert!(
        kills >= 15,
        "only {kills} of 20 kills landed while the run ran"
    );
    assert!(sweep(&spec, &killed, &[]).status.success());
    assert_same_tree(&clean.join("tiny"), &killed.join("tiny"));
}

/// Stops a sweep with `signal` after its first checkpoint, then resumes it.
fn stop_with_then_resume(signal: i32) {
    stop_then_resume(&one_run(), signal);
}

/// Runs `spec` (one run) whole, and again stopped by `signal` at its first checkpoint and
/// resumed: the two trees are identical.
fn stop_then_resume(spec: &str, signal: i32) {
    let (dir, spec) = spec_file(spec);
    let (clean, stopped) = (dir.path().join("clean"), dir.path().join("stopped"));
    assert!(sweep(&spec, &clean, &[]).status.success());

    let child = common::run_command(&spec, &stopped, "1", &[])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the first checkpoint, then stop the sweep as Slurm or a user would.
    let t0 = Instant::now();
    let has_checkpoint = || {
        std::fs::read_dir(stopped.join("tiny")).is_ok_and(|mut it| {
            it.any(|e| {
                e.unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "checkpoint")
            })
        })
    };
    while !has_checkpoint() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(2));
    }
    // SAFETY: sends a signal to our own child.
    unsafe { libc::kill(child.id() as i32, signal) };
    let out = child.wait_with_output().unwrap();
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("1 checkpointed"), "{text}");
    assert!(!run_dirs(&stopped)[0].join("DONE").exists());

    let out = sweep(&spec, &stopped, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("1 sealed in this call"));
    assert_same_tree(&clean.join("tiny"), &stopped.join("tiny"));
}

#[test]
fn sigterm_checkpoints_exits_0_and_the_resumed_run_is_identical() {
    stop_with_then_resume(libc::SIGTERM);
}

#[test]
fn sigusr1_as_slurm_sends_it_does_the_same() {
    stop_with_then_resume(libc::SIGUSR1);
}

#[test]
fn a_run_in_a_gusty_current_resumes_identically() {
    // The current's Gauss-Markov part draws from its own stream, keyed per episode.
    let spec = one_run()
        + "[[variant]]\nname = \"gusty\"\nenv.current = [0.1, -0.05]\nenv.current_sigma = 0.05\n";
    stop_then_resume(&spec, libc::SIGTERM);
}

#[test]
fn a_deadline_stops_a_sweep_in_time_and_the_next_call_finishes_it_identically() {
    // Six runs of about a second each with one worker cannot finish in 2 s.
    let six = one_run().replace("seeds = 1", "seeds = 3").replace(
        "algorithm = [\"aerdpg\"]",
        "algorithm = [\"ddpg\", \"aerdpg\"]",
    );
    let (dir, spec) = spec_file(&six);
    let (clean, timed) = (dir.path().join("clean"), dir.path().join("timed"));
    let t0 = Instant::now();
    assert!(sweep(&spec, &clean, &[]).status.success());
    let whole = t0.elapsed();
    let one_checkpoint_interval = whole.div_f64(6.0 * 15.0);

    let deadline = (whole.as_secs_f64() / 3.0).ceil().max(1.0) as u64;
    let t0 = Instant::now();
    let out = sweep(&spec, &timed, &["--deadline", &format!("{deadline}s")]);
    let took = t0.elapsed();
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        took <= Duration::from_secs(deadline) + one_checkpoint_interval + Duration::from_secs(1),
        "stopped after {took:?}, deadline {deadline} s: {text}"
    );
    let summary = text.lines().find(|l| l.starts_with("summary:")).unwrap();
    assert!(
        summary.contains("pending") && summary.contains("updates left"),
        "{summary}"
    );
    let sealed = run_dirs(&timed)
        .iter()
        .filter(|d| d.join("DONE").exists())
        .count();
    assert!(
        sealed < 6,
        "the deadline should stop the sweep part-way: {summary}"
    );

    let out = sweep(&spec, &timed, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_same_tree(&clean.join("tiny"), &timed.join("tiny"));
}

#[test]
fn verify_reproduces_a_record_and_names_what_differs() {
    let (dir, spec) = spec_file(&one_run());
    let results = dir.path().join("r");
    assert!(sweep(&spec, &results, &[]).status.success());
    let run = run_dirs(&results).remove(0);

    let out = command(&["verify", run.to_str().unwrap(), "--jobs", "2"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(0), "{text}{}", stderr(&out));
    for f in [
        "config.json",
        "episodes.parquet",
        "eval.parquet",
        "actor.f32",
    ] {
        assert!(
            text.lines().any(|l| l.contains(f) && l.ends_with(" ok")),
            "{f}: {text}"
        );
    }
    assert!(text.contains("made by"), "{text}");

    // A record without its heavy files is still done, and verify --keep brings them back.
    std::fs::remove_file(run.join("episodes.mcap")).unwrap();
    std::fs::remove_file(run.join("critic.f32")).unwrap();
    let plan = command(&[
        "plan",
        spec.to_str().unwrap(),
        "--results",
        results.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    assert!(String::from_utf8_lossy(&plan.stdout).contains("1 done"));
    let out = command(&["verify", "--keep", run.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(run.join("episodes.mcap").exists() && run.join("critic.f32").exists());
    let again = dir.path().join("again");
    assert!(sweep(&spec, &again, &[]).status.success());
    assert_same_tree(&results.join("tiny"), &again.join("tiny"));

    // One flipped byte is found and named.
    let parquet = run.join("episodes.parquet");
    let mut bytes = std::fs::read(&parquet).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x01;
    std::fs::write(&parquet, bytes).unwrap();
    let out = command(&["verify", run.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.lines()
            .any(|l| l.contains("episodes.parquet") && l.ends_with("differs")),
        "{text}"
    );

    // While another process verifies the run (it holds the scratch's claim), verify says so
    // and leaves the record alone.
    let id = run.file_name().unwrap().to_str().unwrap();
    let claim = std::fs::File::create(run.with_file_name(format!(".{id}.claim"))).unwrap();
    claim.try_lock().unwrap();
    let before = tree(&run);
    let out = command(&["verify", run.to_str().unwrap()])
        .output()
        .unwrap();
    assert_ne!(out.status.code(), Some(0));
    assert!(
        stderr(&out).contains("another process is verifying this run"),
        "{}",
        stderr(&out)
    );
    assert!(before == tree(&run), "the record was touched");
    drop(claim);

    // A directory that holds no record is a usage error.
    let out = command(&["verify", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("no run record"), "{}", stderr(&out));
}

#[test]
fn the_ignore_rules_keep_records_in_and_heavy_files_out() {
    let repo = env!("CARGO_MANIFEST_DIR");
    let ignored = |path: &str| {
        Command::new("git")
            .args(["check-ignore", "-q", "--no-index", path])
            .current_dir(repo)
            .status()
            .unwrap()
            .success()
    };
    for record in [
        "config.json",
        "episodes.parquet",
        "eval.parquet",
        "actor.f32",
        "DONE",
        "FAILED",
    ] {
        let path = format!("results/someexp/0123456789ab/{record}");
        assert!(!ignored(&path), "{path} is part of the record");
    }
    for heavy in [
        "results/someexp/0123456789ab/episodes.mcap",
        "results/someexp/0123456789ab/critic.f32",
        "results/someexp/0123456789ab/.eval.parquet.tmp123",
        "results/someexp/0123456789ab/episodes.parquet.tmp",
        "results/someexp/0123456789ab.claim",
        "results/someexp/0123456789ab.checkpoint",
        "results/someexp/.0123456789ab.checkpoint.tmp77",
        "results/someexp/.0123456789ab.verify/actor.f32",
    ] {
        assert!(ignored(heavy), "{heavy} must stay out of git");
    }
}

#[test]
fn a_records_only_copy_of_a_sweep_reports_the_same_tables_and_so_does_sealed_beside_a_started_run()
{
    let two = one_run()
        .replace(
            "algorithm = [\"aerdpg\"]",
            "algorithm = [\"ddpg\", \"aerdpg\"]",
        )
        .replace("\"env.p\" = [0.25]", "\"env.p\" = [0.0]");
    let (dir, spec) = spec_file(&two);
    let full = dir.path().join("full");
    assert!(sweep(&spec, &full, &[]).status.success());
    // What a fresh clone holds: the record files of each run, nothing heavy.
    let records = dir.path().join("records");
    for run in run_dirs(&full) {
        let to = records.join("tiny").join(run.file_name().unwrap());
        std::fs::create_dir_all(&to).unwrap();
        for f in [
            "config.json",
            "episodes.parquet",
            "eval.parquet",
            "actor.f32",
            "DONE",
        ] {
            std::fs::copy(run.join(f), to.join(f)).unwrap();
        }
    }
    // Beside the sweep's sealed runs, one it has only started (config.json, as a sweep's run
    // has until its first files): `--sealed` reports as if it were not there.
    let started = full.join("tiny").join("0000000000ff");
    std::fs::create_dir_all(&started).unwrap();
    let first = run_dirs(&full).into_iter().find(|r| r != &started).unwrap();
    std::fs::copy(first.join("config.json"), started.join("config.json")).unwrap();
    // Without it, the started run shows.
    let unsealed = command(&["report", full.join("tiny").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&unsealed.stdout).contains("(!)"));
    for (results, extra) in [(&full, Some("--sealed")), (&records, None)] {
        let dir = results.join("tiny");
        let args: Vec<&str> = ["report", dir.to_str().unwrap()]
            .into_iter()
            .chain(extra)
            .collect();
        let out = command(&args).output().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    }
    // Every table and figure, byte for byte: the report reads nothing but the records.
    let outputs = |results: &Path| {
        let runs = run_dirs(results);
        tree(&results.join("tiny"))
            .into_iter()
            .filter(|(name, _)| {
                !runs
                    .iter()
                    .any(|r| name.starts_with(r.file_name().unwrap()))
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (outputs(&full), outputs(&records));
    let names: Vec<_> = a.iter().map(|f| f.0.display().to_string()).collect();
    for table in ["table2.csv", "table3.csv", "table4.csv", "table2.md"] {
        assert!(
            names.contains(&table.to_string()),
            "no {table} in {names:?}"
        );
    }
    assert_eq!(a.len(), b.len(), "{names:?}");
    for ((name, x), (other, y)) in a.iter().zip(&b) {
        assert_eq!(name, other);
        assert!(
            x == y,
            "{} differs between the full and the records-only sweep",
            name.display()
        );
    }
}

#[test]
fn slurm_tasks_checkpoint_before_their_time_limit_and_the_report_runs_whatever_their_state() {
    let (dir, spec) = spec_file(&one_run());
    let out = command(&[
        "submit",
        spec.to_str().unwrap(),
        "--results",
        dir.path().join("r").to_str().unwrap(),
        "--tasks",
        "1",
        "--dry-run",
    ])
    .output()
    .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", stderr(&out));
    assert!(text.contains("#SBATCH --signal=B:USR1@120"), "{text}");
    assert!(
        text.contains("exec "),
        "auvtrack must be the batch shell itself: {text}"
    );
    assert!(text.contains("--dependency=afterany:"), "{text}");
    assert!(!text.contains("afterok"), "{text}");
}
