//! Per-episode tables as Parquet (polars), written through a temporary file and a rename.

use std::fs::File;
use std::path::Path;

use anyhow::Context;
use polars::prelude::*;

use crate::train::{EpisodeRecord, EvalEpisode};

/// Writes `df` to `path` through a temporary file and a rename, off the rayon pool.
///
/// Polars parallelises with rayon. Called from a rayon worker (the runner runs one run per
/// rayon task), its blocking waits would let that worker steal and train other runs before
/// this write returns, so a finished run would wait for others to be sealed. A plain thread
/// keeps the write on polars' own pool.
pub fn write_frame(path: &Path, df: DataFrame) -> anyhow::Result<()> {
    std::thread::scope(|s| {
        s.spawn(|| write_here(path, df))
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p))
    })
}

fn write_here(path: &Path, mut df: DataFrame) -> anyhow::Result<()> {
    let tmp = path.with_extension("parquet.tmp");
    {
        let file =
            File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        ParquetWriter::new(file)
            .with_compression(ParquetCompression::Zstd(None))
            .finish(&mut df)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", tmp.display()))?;
        File::open(&tmp)?.sync_all()?;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} into place", tmp.display()))
}

/// A named column of `values`.
pub fn column<T>(name: &str, values: Vec<T>) -> Column
where
    Series: NamedFrom<Vec<T>, [T]>,
{
    Series::new(name.into(), values).into()
}

/// Writes the training curve: one row per episode, the SPEC §3 columns, and last the returns
/// under the SPEC reward (`return_spec`, `return_spec_final`) where the run recorded them
/// (`train.spec_return`), so that every other run's file is what it always was.
pub fn write_episodes(path: &Path, episodes: &[EpisodeRecord]) -> anyhow::Result<()> {
    let f = |g: fn(&EpisodeRecord) -> f64| episodes.iter().map(g).collect::<Vec<f64>>();
    let o =
        |g: fn(&EpisodeRecord) -> Option<f64>| episodes.iter().map(g).collect::<Vec<Option<f64>>>();
    let u =
        |g: fn(&EpisodeRecord) -> usize| episodes.iter().map(|e| g(e) as u64).collect::<Vec<u64>>();
    let mut columns = vec![
        column("episode", u(|e| e.episode)),
        column("return", f(|e| e.return_)),
        column("return_final", f(|e| e.return_final)),
        column("s_pos", f(|e| e.s_pos)),
        column("s_v", f(|e| e.s_v)),
        column("s_a", f(|e| e.s_a)),
        column("kappa", f(|e| e.kappa)),
        column("final_distance", f(|e| e.final_distance)),
        column("critic_loss", f(|e| e.critic_loss)),
        column("actor_q", f(|e| e.actor_q)),
        column("mean_abs_td", f(|e| e.sampler.mean_abs_td)),
        column("alpha", o(|e| e.sampler.alpha)),
        column("beta", o(|e| e.sampler.beta)),
        column("offset_b", o(|e| e.sampler.offset_b)),
        column("priority_share", o(|e| e.sampler.priority_share)),
        column("priority_spread", o(|e| e.sampler.priority_spread)),
        column("priority_entropy", o(|e| e.sampler.priority_entropy)),
        column("updates", u(|e| e.updates)),
        column("env_steps", u(|e| e.env_steps)),
    ];
    if episodes.iter().any(|e| e.return_spec.is_some()) {
        columns.push(column("return_spec", o(|e| e.return_spec)));
        columns.push(column("return_spec_final", o(|e| e.return_spec_final)));
    }
    write_frame(path, DataFrame::new_infer_height(columns)?)
}

/// Writes evaluation episodes: one row per (p, episode) with the Tables 3/4 metrics, and a last
/// column `return_spec` (the return under the SPEC reward) only where the episodes ran another
/// reward reading, so that a SPEC-reading run's file is what it always was.
pub fn write_eval(path: &Path, episodes: &[EvalEpisode]) -> anyhow::Result<()> {
    let f = |g: fn(&EvalEpisode) -> f64| episodes.iter().map(g).collect::<Vec<f64>>();
    let mut columns = vec![
        column("p", f(|e| e.p)),
        column(
            "episode",
            episodes
                .iter()
                .map(|e| e.episode as u64)
                .collect::<Vec<u64>>(),
        ),
        column("return", f(|e| e.return_)),
        column("settling_time_y", f(|e| e.settling_time_y)),
        column("settling_time_z", f(|e| e.settling_time_z)),
        column("overshoot_y", f(|e| e.overshoot_y)),
        column("overshoot_z", f(|e| e.overshoot_z)),
        column("steady_state_error_y", f(|e| e.steady_state_error_y)),
        column("steady_state_error_z", f(|e| e.steady_state_error_z)),
        column("mean_abs_y", f(|e| e.mean_abs_y)),
        column("mean_abs_z", f(|e| e.mean_abs_z)),
        column("msd_y", f(|e| e.msd_y)),
        column("msd_z", f(|e| e.msd_z)),
    ];
    if episodes.iter().any(|e| e.return_spec.is_some()) {
        let spec = episodes.iter().map(|e| e.return_spec).collect::<Vec<_>>();
        columns.push(column("return_spec", spec));
    }
    write_frame(path, DataFrame::new_infer_height(columns)?)
}
