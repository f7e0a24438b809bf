//! The controller tests behind Tables 3 and 4 and figures 7 and 8: the trained actors'
//! evaluations read from the runs' `eval.parquet`, grouped by cell, and the PD controller's on
//! the same target trajectories.

use crate::experiment::run_dir as run_file;

use polars::prelude::*;

use super::cells::cells;
use super::runs::RunInfo;
use crate::config::Config;
use crate::env::Start;
use crate::experiment::RunState;
use crate::replay::Algorithm;
use crate::train::{evaluate, ControllerReport, EvalEpisode, EvalOptions};

/// Reads a run's evaluation episodes at target-motion probability `p`.
pub fn eval_episodes(run: &RunInfo, p: f64) -> anyhow::Result<Vec<EvalEpisode>> {
    if !run.dir.join(run_file::EVAL).exists() {
        // A run recorded without controller tests (a peer's learner): no Table 3/4 row.
        return Ok(Vec::new());
    }
    let path = PlRefPath::try_from_path(&run.dir.join(run_file::EVAL))?;
    let df = LazyFrame::scan_parquet(path, ScanArgsParquet::default())?
        .filter(col("p").eq(lit(p)))
        .collect()?;
    let f = |name: &str| -> anyhow::Result<Vec<f64>> {
        let c = df.column(name)?.f64()?;
        Ok((0..c.len()).map(|i| c.get(i).unwrap_or(f64::NAN)).collect())
    };
    let (ret, sty, stz, osy, osz) = (
        f("return")?,
        f("settling_time_y")?,
        f("settling_time_z")?,
        f("overshoot_y")?,
        f("overshoot_z")?,
    );
    // Only runs of a reward reading other than the SPEC's have the SPEC-reward return.
    let spec: Option<Vec<f64>> = if df.schema().contains("return_spec") {
        Some(f("return_spec")?)
    } else {
        None
    };
    let (ssy, ssz, may, maz, msy, msz) = (
        f("steady_state_error_y")?,
        f("steady_state_error_z")?,
        f("mean_abs_y")?,
        f("mean_abs_z")?,
        f("msd_y")?,
        f("msd_z")?,
    );
    Ok((0..df.height())
        .map(|i| EvalEpisode {
            p,
            episode: i,
            return_: ret[i],
            return_spec: spec.as_ref().map(|v| v[i]),
            settling_time_y: sty[i],
            settling_time_z: stz[i],
            overshoot_y: osy[i],
            overshoot_z: osz[i],
            steady_state_error_y: ssy[i],
            steady_state_error_z: ssz[i],
            mean_abs_y: may[i],
            mean_abs_z: maz[i],
            msd_y: msy[i],
            msd_z: msz[i],
            y: vec![],
            z: vec![],
        })
        .collect())
}

/// One controller's evaluation with one seed.
pub(super) struct Evaluated {
    /// The run's seed (the PD's: the seed of the actors' runs it pairs with).
    pub(super) seed: u64,
    /// The evaluation's summary.
    pub(super) report: ControllerReport,
    /// The actor's run (None for the PD).
    pub(super) run: Option<RunInfo>,
}

/// One line of a table: a cell's actors (or the PD), one evaluation per seed.
pub(super) struct Group {
    /// The cell's label, or the PD's with its gains.
    pub(super) label: String,
    /// The cell's algorithm (None for the PD).
    pub(super) algorithm: Option<Algorithm>,
    /// The cell's runs learn with TD3 (the paper's figures are not theirs).
    pub(super) td3: bool,
    /// One evaluation per seed.
    pub(super) seeds: Vec<Evaluated>,
}

/// Per-seed reports of the actors of every cell trained at `train_p`, evaluated at `eval_p`
/// (every setting: variants and other grid values are cells of their own).
pub(super) fn evaluated(runs: &[RunInfo], train_p: f64, eval_p: f64) -> anyhow::Result<Vec<Group>> {
    let done: Vec<RunInfo> = runs
        .iter()
        .filter(|r| r.state == RunState::Done)
        .cloned()
        .collect();
    let mut out = Vec::new();
    for (key, members) in cells(&done) {
        if members[0]
            .config
            .as_ref()
            .is_none_or(|c| c.env.p != train_p)
        {
            continue;
        }
        let mut seeds = Vec::new();
        for r in members {
            let eps = eval_episodes(r, eval_p)?;
            if !eps.is_empty() {
                seeds.push(Evaluated {
                    seed: r.config.as_ref().map_or(0, |c| c.seed),
                    report: ControllerReport::of(&eps, eval_p),
                    run: Some(r.clone()),
                });
            }
        }
        if !seeds.is_empty() {
            out.push(Group {
                label: key.label(),
                algorithm: Some(key.algorithm()),
                td3: key.learns_with_td3(),
                seeds,
            });
        }
    }
    Ok(out)
}

/// An evaluation's mean return under the SPEC reward: the return itself, unless the actor ran
/// another reward reading, whose returns are in that reading's units.
pub(super) fn spec_return(r: &ControllerReport) -> f64 {
    r.return_spec_mean.unwrap_or(r.return_mean)
}

/// The seed whose evaluation return under the SPEC reward is the median (the lower one for an
/// even count).
pub(super) fn median_seed(seeds: &[Evaluated]) -> &Evaluated {
    let mut order: Vec<&Evaluated> = seeds.iter().collect();
    order.sort_by(|a, b| spec_return(&a.report).total_cmp(&spec_return(&b.report)));
    order[(order.len() - 1) / 2]
}

/// The PD controller on the very target trajectories the actors saw: one evaluation per
/// seed of the runs in `groups` (the evaluation streams derive from the seed alone).
pub(super) fn pd_group(cfg: &Config, p: f64, groups: &[Group]) -> anyhow::Result<Group> {
    let mut seeds: Vec<u64> = groups
        .iter()
        .flat_map(|g| g.seeds.iter().map(|e| e.seed))
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    let evals = seeds
        .into_iter()
        .map(|seed| {
            let mut pd = cfg.pd();
            let opts = EvalOptions {
                p,
                episodes: cfg.eval.episodes,
                start: Start::Test,
                seed,
            };
            Ok(Evaluated {
                seed,
                report: evaluate(&mut pd, &cfg.env, &cfg.eval, opts, None)?.1,
                run: None,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(Group {
        label: format!("PD (Kp {}, Kd {})", cfg.eval.pd.kp, cfg.eval.pd.kd),
        algorithm: None,
        td3: false,
        seeds: evals,
    })
}

/// The algorithms that the paper ran of the groups of its own learner, once each, for its
/// rows (none for TD3's: the paper's figures are its learner's), or of TD3's groups alone
/// where `td3_as_paper` ([`crate::report::settings::ReportConfig::td3_as_paper`]).
pub(super) fn paper_algorithms(groups: &[Group], td3_as_paper: bool) -> Vec<Algorithm> {
    Algorithm::PAPER
        .into_iter()
        .filter(|a| {
            groups
                .iter()
                .any(|g| g.algorithm == Some(*a) && g.td3 == td3_as_paper)
        })
        .collect()
}
