//! `auvtrack verify`: re-runs sealed runs from their `config.json` and byte-compares every
//! record file; regenerates the heavy files on the way (`--keep` puts them in place).

use crate::experiment::run_dir as run_file;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use rayon::prelude::*;

use super::UsageError;
use crate::experiment::run_dir::{file_sha256, DoneMarker};
use crate::experiment::runner::{code_version, read_recorded, run_into, HEAVY_FILES};
use crate::experiment::RunDir;

/// Arguments of `auvtrack verify`.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// Sealed run directories (results/<experiment>/<run-id>).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Keep the regenerated heavy files (episodes.mcap, critic.f32) in each run directory
    /// whose record matched, e.g. to open the MCAP in Foxglove.
    #[arg(long)]
    keep: bool,
    /// Runs re-run at once.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    jobs: usize,
}

/// One file's verdict.
struct FileCheck {
    name: String,
    verdict: &'static str,
}

/// What re-running one run showed.
struct RunCheck {
    dir: PathBuf,
    made_by: serde_json::Value,
    files: Vec<FileCheck>,
    kept: bool,
}

impl RunCheck {
    fn record_ok(&self) -> bool {
        self.files
            .iter()
            .filter(|f| !HEAVY_FILES.contains(&f.name.as_str()))
            .all(|f| f.verdict == "ok")
    }
}

/// The DONE marker of a run directory, or a usage error saying why there is no record.
fn marker(dir: &Path) -> Result<DoneMarker, UsageError> {
    if !dir.join(run_file::CONFIG).exists() {
        return Err(UsageError(format!(
            "{}: no run record here (no config.json; expected results/<experiment>/<run-id>)",
            dir.display()
        )));
    }
    RunDir {
        path: dir.to_path_buf(),
    }
    .done_marker()
    .ok_or_else(|| {
        UsageError(format!(
            "{}: not a sealed run (DONE is missing or unreadable)",
            dir.display()
        ))
    })
}

fn check(dir: &Path, done: DoneMarker, keep: bool) -> anyhow::Result<RunCheck> {
    let recorded = read_recorded(dir)?;
    let id = &recorded.run.id;
    let parent = dir.parent().unwrap_or(Path::new("."));
    let scratch = RunDir {
        path: parent.join(format!(".{id}.verify")),
    };
    // Two verifications of one run would write the same scratch directory.
    let Some(_claim) = scratch.try_claim()? else {
        anyhow::bail!(
            "{}: another process is verifying this run now (it holds {}); wait for it to end",
            dir.display(),
            scratch.path.with_extension("claim").display()
        );
    };
    run_into(&recorded, &scratch).with_context(|| format!("{}: re-running it", dir.display()))?;
    let compare = |name: &str, expected: Option<&String>| -> anyhow::Result<&'static str> {
        let fresh = scratch.file(name);
        let original = dir.join(name);
        Ok(match expected {
            // Record files are compared byte for byte with the committed file.
            None => match std::fs::read(&original) {
                Ok(bytes) if bytes == std::fs::read(&fresh)? => "ok",
                Ok(_) => "differs",
                Err(_) => "missing",
            },
            // Heavy files are compared with the hash DONE recorded when the run was sealed.
            Some(hash) if *hash == file_sha256(&fresh)? => "ok",
            Some(_) => "differs",
        })
    };
    let mut files = Vec::new();
    for name in done.record.keys() {
        files.push(FileCheck {
            name: name.clone(),
            verdict: compare(name, None)?,
        });
    }
    for (name, hash) in &done.heavy {
        files.push(FileCheck {
            name: name.clone(),
            verdict: compare(name, Some(hash))?,
        });
    }
    let mut result = RunCheck {
        dir: dir.to_path_buf(),
        made_by: done.code,
        files,
        kept: false,
    };
    if keep && result.record_ok() {
        for name in HEAVY_FILES {
            std::fs::rename(scratch.file(name), dir.join(name))?;
        }
        result.kept = true;
    }
    std::fs::remove_dir_all(&scratch.path)?;
    Ok(result)
}

/// Runs `auvtrack verify`.
pub fn run(args: VerifyArgs) -> anyhow::Result<ExitCode> {
    super::at_least_one("--jobs", args.jobs, "runs re-run at once")?;
    let markers: Vec<DoneMarker> = args
        .runs
        .iter()
        .map(|d| marker(d))
        .collect::<Result<_, _>>()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.max(1))
        .build()?;
    let checks: Vec<anyhow::Result<RunCheck>> = pool.install(|| {
        args.runs
            .par_iter()
            .zip(markers)
            .with_max_len(1)
            .map(|(dir, done)| check(dir, done, args.keep))
            .collect()
    });
    let this_code = code_version();
    let mut all_ok = true;
    for check in checks {
        let c = check?;
        println!("{}", c.dir.display());
        println!("  made by   {}", c.made_by);
        if c.made_by != this_code {
            println!("  checked by {this_code}");
        }
        for f in &c.files {
            let kind = if HEAVY_FILES.contains(&f.name.as_str()) {
                "heavy "
            } else {
                "record"
            };
            println!("  {kind} {:<18} {}", f.name, f.verdict);
        }
        if c.kept {
            println!("  kept the regenerated heavy files in the run directory");
        }
        all_ok &= c.files.iter().all(|f| f.verdict == "ok");
    }
    Ok(if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
