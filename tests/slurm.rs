//! A sweep as a Slurm job array on a single-node Slurm started here (scripts/local-slurm.sh):
//! the Parquet files equal a local run's, and a cancelled task is finished by resubmitting.
//! Needs root and Debian's Slurm packages, so it is ignored by default; .ci/run runs it with
//! `cargo test --release --test slurm -- --ignored`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod common;

struct LocalSlurm {
    dir: PathBuf,
    conf: String,
}

impl LocalSlurm {
    fn start(dir: &Path) -> Self {
        let out = Command::new(script())
            .arg("start")
            .arg(dir)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            out.status.success(),
            "local Slurm did not start: {text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let conf = text
            .lines()
            .find_map(|l| l.strip_prefix("SLURM_CONF="))
            .unwrap()
            .to_string();
        Self {
            dir: dir.to_path_buf(),
            conf,
        }
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn queue(&self, job: &str) -> Vec<String> {
        let out = self
            .cmd("squeue")
            .args(["-h", "-j", job, "-o", "%i %T"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(str::to_string)
            .collect()
    }

    fn wait_gone(&self, job: &str) {
        let t0 = Instant::now();
        while !self.queue(job).is_empty() {
            assert!(
                t0.elapsed() < Duration::from_secs(900),
                "job {job} still queued: {:?}",
                self.queue(job)
            );
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// `auvtrack submit`, returning (array job, report job).
    fn submit(&self, results: &Path) -> (String, String) {
        let out = self
            .cmd(common::bin())
            .args([
                "submit",
                spec().to_str().unwrap(),
                "--results",
                results.to_str().unwrap(),
            ])
            .args([
                "--tasks",
                "3",
                "--array-parallelism",
                "2",
                "--time",
                "00:20:00",
            ])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            out.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        // "submitted array job A (3 tasks, 9 runs) and report job R"
        let words: Vec<&str> = text.split_whitespace().collect();
        let ids: Vec<String> = words
            .windows(2)
            .filter(|w| w[0] == "job")
            .map(|w| w[1].to_string())
            .collect();
        (ids[0].clone(), ids[ids.len() - 1].clone())
    }
}

impl Drop for LocalSlurm {
    fn drop(&mut self) {
        let _ = Command::new(script()).arg("stop").arg(&self.dir).status();
    }
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/local-slurm.sh")
}

fn spec() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/smoke.toml")
}

fn runs(results: &Path) -> Vec<PathBuf> {
    let mut d: Vec<PathBuf> = std::fs::read_dir(results.join("smoke"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("config.json").exists())
        .collect();
    d.sort();
    d
}

fn done(results: &Path) -> usize {
    runs(results)
        .iter()
        .filter(|d| d.join("DONE").exists())
        .count()
}

fn assert_same(local: &Path, slurm: &Path) {
    let (a, b) = (runs(local), runs(slurm));
    assert_eq!(a.len(), 9);
    assert_eq!(
        a.iter().map(|p| p.file_name()).collect::<Vec<_>>(),
        b.iter().map(|p| p.file_name()).collect::<Vec<_>>()
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(y.join("DONE").exists(), "{} not done", y.display());
        for f in ["episodes.parquet", "eval.parquet"] {
            assert!(
                std::fs::read(x.join(f)).unwrap() == std::fs::read(y.join(f)).unwrap(),
                "{f} differs in {}",
                y.display()
            );
        }
    }
}

#[test]
#[ignore = "needs root and a local Slurm (scripts/local-slurm.sh); .ci/run runs it"]
fn smoke_sweep_as_a_slurm_array_equals_a_local_run_and_resumes_after_scancel() {
    let tmp = tempfile::tempdir().unwrap();
    let slurm = LocalSlurm::start(&tmp.path().join("slurm"));

    let local = tmp.path().join("local");
    let out = common::run(&spec(), &local, "2", &[]);
    assert!(out.status.success(), "{}", common::stderr(&out));

    // A 3-task array and the report job after it.
    let a = tmp.path().join("a");
    let (array, report) = slurm.submit(&a);
    slurm.wait_gone(&array);
    slurm.wait_gone(&report);
    assert_same(&local, &a);
    assert!(
        a.join("smoke/table2.md").exists(),
        "the report job did not run"
    );
    assert!(
        a.join("smoke/slurm/array.sbatch").exists() && a.join("smoke/slurm/submit.sh").exists()
    );

    // A second submission: cancel one task while it runs, then resubmit the same array.
    let b = tmp.path().join("b");
    let (array, report) = slurm.submit(&b);
    let t0 = Instant::now();
    loop {
        let running = slurm
            .queue(&format!("{array}_1"))
            .iter()
            .any(|l| l.ends_with("RUNNING"));
        if running {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "task 1 never started"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    std::thread::sleep(Duration::from_millis(1500));
    let st = slurm
        .cmd("scancel")
        .arg(format!("{array}_1"))
        .status()
        .unwrap();
    assert!(st.success());
    slurm.wait_gone(&array);
    // The report runs once every task has ended (afterany), a cancelled one included.
    slurm.wait_gone(&report);
    let finished = done(&b);
    assert!(
        finished < 9,
        "the cancelled task should leave runs unfinished ({finished} done)"
    );
    let sealed: Vec<(PathBuf, std::time::SystemTime)> = runs(&b)
        .into_iter()
        .filter(|d| d.join("DONE").exists())
        .map(|d| {
            (
                d.clone(),
                d.join("DONE").metadata().unwrap().modified().unwrap(),
            )
        })
        .collect();

    let (array, report) = slurm.submit(&b);
    slurm.wait_gone(&array);
    slurm.wait_gone(&report);
    for (d, t) in &sealed {
        assert_eq!(
            d.join("DONE").metadata().unwrap().modified().unwrap(),
            *t,
            "{} was redone",
            d.display()
        );
    }
    assert_same(&local, &b);
}
