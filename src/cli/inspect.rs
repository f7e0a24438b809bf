//! `auvtrack inspect`: what a run's MCAP file holds.

use crate::experiment::run_dir as run_file;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use super::UsageError;

/// Arguments of `auvtrack inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// A run directory (results/<experiment>/<run-id>) or an .mcap file.
    run: PathBuf,
}

/// Runs `auvtrack inspect`.
pub fn run(args: InspectArgs) -> anyhow::Result<ExitCode> {
    let path = if args.run.is_dir() {
        args.run.join(run_file::MCAP)
    } else {
        args.run.clone()
    };
    if !path.exists() {
        return Err(UsageError(format!(
            "{}: no episodes.mcap here (is this a run directory? A committed record has no MCAP: `auvtrack verify --keep RUN` regenerates it)",
            path.display()
        ))
        .into());
    }
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let summary = mcap::Summary::read(&bytes)
        .with_context(|| format!("{} is not a readable MCAP file", path.display()))?
        .with_context(|| {
            format!(
                "{} has no summary (the writer did not finish; rerun the run)",
                path.display()
            )
        })?;
    let stats = summary
        .stats
        .context("the summary has no statistics record")?;
    let secs = |ns: u64| ns as f64 / 1e9;
    println!(
        "{}  ({:.1} MB, {} chunks)",
        path.display(),
        bytes.len() as f64 / 1e6,
        stats.chunk_count
    );
    println!(
        "time span {:.1} s .. {:.1} s of simulation clock ({:.1} s), {} messages, {} metadata record(s)",
        secs(stats.message_start_time),
        secs(stats.message_end_time),
        secs(stats.message_end_time - stats.message_start_time),
        stats.message_count,
        stats.metadata_count
    );
    let mut channels: Vec<_> = summary.channels.values().collect();
    channels.sort_by_key(|c| c.id);
    println!("{:<14} {:<24} {:>10}", "topic", "schema", "messages");
    for c in channels {
        let schema = c
            .schema
            .as_ref()
            .map_or("-".to_string(), |s| s.name.clone());
        let n = stats
            .channel_message_counts
            .get(&c.id)
            .copied()
            .unwrap_or(0);
        println!("{:<14} {:<24} {:>10}", c.topic, schema, n);
    }
    Ok(ExitCode::SUCCESS)
}
