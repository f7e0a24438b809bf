//! `auvtrack submit`: a sweep as a Slurm job array (one shard per task) and a report job
//! that runs after the whole array succeeded. Slurm distributes; auvtrack only splits the plan
//! (`--shard I/N`) and keeps the shared results directory consistent (per-run claims).

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::Context;
use clap::Args;

use super::UsageError;
use crate::experiment::runner::experiment_dir;
use crate::experiment::{expand, Spec};

/// Arguments of `auvtrack submit`.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The experiment spec (TOML).
    spec: PathBuf,
    /// Results root shared by every task (a cluster file system).
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// Array tasks (shards); default: one per run.
    #[arg(long, allow_negative_numbers = true)]
    tasks: Option<usize>,
    /// At most K tasks at once (`--array=...%K`).
    #[arg(long, allow_negative_numbers = true)]
    array_parallelism: Option<usize>,
    /// Slurm partition.
    #[arg(long)]
    partition: Option<String>,
    /// Time limit per task, e.g. 02:00:00.
    #[arg(long)]
    time: Option<String>,
    /// CPUs per task (worker threads of its `auvtrack run`).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    cpus_per_task: usize,
    /// Memory per task, e.g. 2G.
    #[arg(long)]
    mem: Option<String>,
    /// Print the scripts instead of calling sbatch.
    #[arg(long)]
    dry_run: bool,
}

fn abs(p: &Path) -> anyhow::Result<PathBuf> {
    Ok(if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()?.join(p)
    })
}

/// Quotes a path for a POSIX shell.
fn sh(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// The two batch scripts: (array script, report script).
pub fn scripts(args: &SubmitArgs, spec: &Spec, tasks: usize) -> anyhow::Result<(String, String)> {
    let bin = std::env::current_exe().context("cannot locate the auvtrack binary")?;
    let (spec_path, results) = (abs(&args.spec)?, abs(&args.results)?);
    let exp = experiment_dir(&results, &spec.name);
    let logs = exp.join("slurm");
    let mut header = format!("#!/bin/bash\n#SBATCH --job-name=auvtrack-{}\n", spec.name);
    if let Some(p) = &args.partition {
        header += &format!("#SBATCH --partition={p}\n");
    }
    let parallel = args
        .array_parallelism
        .map_or(String::new(), |k| format!("%{k}"));
    let mut array = header.clone();
    array += &format!(
        "#SBATCH --array=0-{}{parallel}\n#SBATCH --cpus-per-task={}\n",
        tasks - 1,
        args.cpus_per_task
    );
    if let Some(t) = &args.time {
        array += &format!("#SBATCH --time={t}\n");
    }
    if let Some(m) = &args.mem {
        array += &format!("#SBATCH --mem={m}\n");
    }
    array += &format!("#SBATCH --output={}/task-%A_%a.out\n", logs.display());
    // Two minutes before the time limit Slurm sends SIGUSR1 to the batch shell, which `exec`
    // made auvtrack itself: the runs in flight checkpoint and the task ends inside its limit.
    array += "#SBATCH --signal=B:USR1@120\n";
    array += &format!(
        "# Task I runs shard I/{tasks} of the plan (disjoint, balanced by estimated cost). Runs that are\n\
         # DONE are skipped and a run another task holds is left to it, so resubmitting this same\n\
         # array after a failure, a scancel or a time limit finishes only what is missing, each\n\
         # checkpointed run from its checkpoint.\n\
         set -euo pipefail\ncd {}\nexec {} run {} --results {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{tasks}\" --jobs {} --progress-interval 60\n",
        sh(&std::env::current_dir()?),
        sh(&bin),
        sh(&spec_path),
        sh(&results),
        args.cpus_per_task
    );
    let mut report = header.replace(
        &format!("auvtrack-{}\n", spec.name),
        &format!("auvtrack-{}-report\n", spec.name),
    );
    report += &format!(
        "#SBATCH --cpus-per-task=1\n#SBATCH --output={}/report-%j.out\n",
        logs.display()
    );
    report += &format!("set -euo pipefail\nexec {} report {}\n", sh(&bin), sh(&exp));
    Ok((array, report))
}

fn sbatch(args: &[&str]) -> anyhow::Result<String> {
    let out = Command::new("sbatch")
        .args(args)
        .output()
        .context("cannot run sbatch (is this a Slurm login node?)")?;
    anyhow::ensure!(
        out.status.success(),
        "sbatch {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    );
    let text = String::from_utf8_lossy(&out.stdout);
    Ok(text
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string())
}

/// Runs `auvtrack submit`.
pub fn run(args: SubmitArgs) -> anyhow::Result<ExitCode> {
    let spec = Spec::load(&args.spec).map_err(|e| UsageError(e.to_string()))?;
    let runs = expand(&spec).map_err(|e| UsageError(e.to_string()))?;
    super::at_least_one(
        "--cpus-per-task",
        args.cpus_per_task,
        "worker threads a task",
    )?;
    if let Some(n) = args.tasks {
        super::at_least_one("--tasks", n, "array tasks")?;
    }
    if let Some(n) = args.array_parallelism {
        super::at_least_one("--array-parallelism", n, "tasks at once")?;
    }
    let tasks = args.tasks.unwrap_or(runs.len()).clamp(1, runs.len().max(1));
    let (array, report) = scripts(&args, &spec, tasks)?;
    if args.dry_run {
        println!("# array.sbatch ({} runs in {tasks} tasks)\n{array}\n# report.sbatch (once every task has ended, whatever its state: --dependency=afterany:<array job>)\n{report}", runs.len());
        return Ok(ExitCode::SUCCESS);
    }
    let dir = experiment_dir(&abs(&args.results)?, &spec.name).join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (array_path, report_path) = (dir.join("array.sbatch"), dir.join("report.sbatch"));
    crate::fsutil::write_atomic(&array_path, array.as_bytes())?;
    crate::fsutil::write_atomic(&report_path, report.as_bytes())?;
    let resubmit = format!(
        "#!/bin/bash\n# Submits (or resubmits) the array and the report that waits for it.\nset -euo pipefail\n\
         job=$(sbatch --parsable {})\nsbatch --parsable --dependency=afterany:${{job%%;*}} {}\necho \"array ${{job%%;*}}\"\n",
        sh(&array_path),
        sh(&report_path)
    );
    crate::fsutil::write_atomic(&dir.join("submit.sh"), resubmit.as_bytes())?;
    let job = sbatch(&["--parsable", array_path.to_str().context("non-UTF-8 path")?])?;
    let report_job = sbatch(&[
        "--parsable",
        &format!("--dependency=afterany:{job}"),
        report_path.to_str().context("non-UTF-8 path")?,
    ])?;
    println!(
        "submitted array job {job} ({tasks} tasks, {} runs) and report job {report_job}",
        runs.len()
    );
    println!(
        "scripts: {} (resubmit with: bash {})",
        dir.display(),
        dir.join("submit.sh").display()
    );
    Ok(ExitCode::SUCCESS)
}
