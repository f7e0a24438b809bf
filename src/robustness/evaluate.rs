//! Scoring every controller at every point of a robustness spec, one controller per rayon
//! task, each written to its own file as it finishes (a stopped evaluation resumes where it
//! stopped), then gathered in a fixed order: the same bytes whatever the worker count.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{bail, Context};

use super::spec::{Point, RobustnessSpec};
use super::table::{gather, write_rows, RobustnessRow};
use crate::env::{Pd, Policy};
use crate::experiment::runner::read_recorded;
use crate::record::load_actor;
use crate::train::{evaluate, ControllerReport, EvalOptions, Recorder};

/// One controller: the PD or a sealed run's trained actor, with what identifies it.
#[derive(Debug, Clone)]
pub struct Controller {
    /// `pd`, or `experiment/run-id`.
    pub key: String,
    /// The experiment (empty for the PD).
    pub experiment: String,
    /// The run's id (empty for the PD).
    pub run_id: String,
    /// The run's cell label (`algorithm p=... [variant]` without the seed; `PD` for the PD).
    pub family: String,
    /// The run's seed (0 for the PD).
    pub seed: u64,
    /// The run directory (None for the PD).
    pub dir: Option<PathBuf>,
    /// The actor's hidden widths.
    actor_hidden: Vec<usize>,
}

impl Controller {
    fn pd() -> Self {
        Self {
            key: "pd".into(),
            experiment: String::new(),
            run_id: String::new(),
            family: "PD".into(),
            seed: 0,
            dir: None,
            actor_hidden: Vec::new(),
        }
    }

    /// The policy to score.
    fn policy(&self) -> anyhow::Result<Box<dyn Policy>> {
        match &self.dir {
            None => Ok(Box::new(Pd::default())),
            Some(dir) => Ok(Box::new(
                load_actor(dir, &self.actor_hidden)
                    .with_context(|| format!("{}: no trained actor", dir.display()))?,
            )),
        }
    }
}

/// Every controller the spec names, under `results`: the PD, and each sealed run (with a
/// `DONE`) of each experiment directory, in the order of the spec and then of run id.
pub fn controllers(spec: &RobustnessSpec, results: &Path) -> anyhow::Result<Vec<Controller>> {
    let mut out = Vec::new();
    for name in &spec.robustness.controllers {
        if name == "pd" {
            out.push(Controller::pd());
            continue;
        }
        let dir = results.join(name);
        let entries = std::fs::read_dir(&dir).with_context(|| {
            format!("robustness.controllers: {} is no directory; allowed: \"pd\" and experiment directories under {}", dir.display(), results.display())
        })?;
        let mut runs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("DONE").is_file())
            .collect();
        runs.sort();
        if runs.is_empty() {
            bail!(
                "robustness.controllers: {} holds no sealed run",
                dir.display()
            );
        }
        for run in runs {
            let r = read_recorded(&run)?;
            let label = r.run.label();
            let family = match label.rsplit_once(" seed=") {
                Some((head, tail)) => {
                    let rest = tail.split_once(' ').map_or("", |(_, v)| v);
                    format!(
                        "{}: {head}{}{rest}",
                        r.experiment,
                        if rest.is_empty() { "" } else { " " }
                    )
                }
                None => format!("{}: {label}", r.experiment),
            };
            out.push(Controller {
                key: format!("{}/{}", r.experiment, r.run.id),
                experiment: r.experiment,
                run_id: r.run.id,
                family,
                seed: r.run.config.seed,
                actor_hidden: r.run.config.agent.actor_hidden.clone(),
                dir: Some(run),
            });
        }
    }
    Ok(out)
}

/// Scores `policy` at `point`: `episodes` episodes of the spec's protocol, the evaluation
/// streams keyed by the spec's seed alone, so that every controller meets the same starts,
/// target manoeuvres and sensor noise (common random numbers). Every episode's trajectory
/// goes to `recorder` when one is given.
pub fn score(
    policy: &mut dyn Policy,
    spec: &RobustnessSpec,
    point: &Point,
    recorder: Option<&mut dyn Recorder>,
) -> anyhow::Result<ControllerReport> {
    let r = &spec.robustness;
    let opts = EvalOptions {
        p: r.p,
        episodes: r.episodes,
        start: r.start,
        seed: r.seed,
    };
    let eval = crate::train::EvalConfig::default();
    Ok(evaluate(policy, &point.env, &eval, opts, recorder)?.1)
}

/// The rows of one controller, one per point.
fn rows_of(
    c: &Controller,
    spec: &RobustnessSpec,
    points: &[Point],
) -> anyhow::Result<Vec<RobustnessRow>> {
    let _fp = crate::fpmode::FlushDenormals::enable();
    let mut policy = c.policy()?;
    points
        .iter()
        .map(|point| {
            let report = score(policy.as_mut(), spec, point, None)?;
            Ok(RobustnessRow {
                controller: c.key.clone(),
                family: c.family.clone(),
                seed: c.seed,
                axis: point.axis.clone(),
                point: point.index,
                x: point.x,
                setting: point.setting.clone(),
                report,
            })
        })
        .collect()
}

/// The file of one controller's rows under `out`.
fn controller_file(out: &Path, c: &Controller) -> PathBuf {
    out.join("controllers")
        .join(format!("{}.parquet", c.key.replace('/', "+")))
}

/// What [`run`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outcome {
    /// Controllers scored now.
    pub scored: usize,
    /// Controllers whose file was already there.
    pub skipped: usize,
}

/// Scores every controller of `spec` at every point with `jobs` workers into
/// `results/<name>/`: `controllers/<key>.parquet` per controller (skipped where present),
/// then `evaluations.parquet`, every row in controller and point order. `points.json` records
/// the points; a spec whose points changed is refused, so no file of other points is mixed in.
pub fn run(spec: &RobustnessSpec, results: &Path, jobs: usize) -> anyhow::Result<Outcome> {
    let points = spec.points()?;
    let controllers = controllers(spec, results)?;
    let out = results.join(&spec.robustness.name);
    std::fs::create_dir_all(out.join("controllers"))
        .with_context(|| format!("cannot create {}", out.display()))?;
    let described = points_json(spec, &points);
    let recorded = out.join("points.json");
    match std::fs::read_to_string(&recorded) {
        Ok(text) if text != described => bail!(
            "{}: the spec's protocol or points differ from those of the evaluations there; remove {} or give the spec another robustness.name",
            recorded.display(),
            out.display()
        ),
        Ok(_) => {}
        Err(_) => crate::fsutil::write_atomic(&recorded, described.as_bytes())?,
    }
    let todo: Vec<&Controller> = (controllers.iter())
        .filter(|c| !controller_file(&out, c).is_file())
        .collect();
    let done = AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()?;
    pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter().try_for_each(|c| -> anyhow::Result<()> {
            let rows = rows_of(c, spec, &points)?;
            write_rows(&controller_file(&out, c), &rows)?;
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            eprintln!("[{n}/{}] {}", todo.len(), c.key);
            Ok(())
        })
    })?;
    let files: Vec<PathBuf> = controllers
        .iter()
        .map(|c| controller_file(&out, c))
        .collect();
    gather(&files, &out.join("evaluations.parquet"))?;
    Ok(Outcome {
        scored: todo.len(),
        skipped: controllers.len() - todo.len(),
    })
}

/// The protocol and points as `points.json` records them.
fn points_json(spec: &RobustnessSpec, points: &[Point]) -> String {
    let r = &spec.robustness;
    let points: Vec<serde_json::Value> = (points.iter())
        .map(|p| serde_json::json!({"axis": p.axis, "point": p.index, "setting": p.setting, "env": p.env}))
        .collect();
    let v = serde_json::json!({
        "episodes": r.episodes, "p": r.p, "seed": r.seed, "start": r.start, "points": points,
    });
    serde_json::to_string_pretty(&v).expect("points serialise") + "\n"
}
