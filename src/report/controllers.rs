//! Tables 3 and 4 (controller tests of the trained actors, with the PD row) and the
//! Figures 7 and 8 analogues (relative position against time), from the runs' `eval.parquet`.

use crate::experiment::run_dir as run_file;
use std::path::Path;

use polars::prelude::*;

use super::cells::cells;
use super::figures::{color, palette, save, Axes, Band, Panel};
use super::paper;
use super::runs::RunInfo;
use super::stats::{bootstrap_ci, mean, Resamples};
use super::table::{pretty, raw, Table};
use super::ReportConfig;
use crate::config::Config;
use crate::env::{Policy, Start};
use crate::experiment::RunState;
use crate::record::load_actor;
use crate::replay::Algorithm;
use crate::rng::RunRng;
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
struct Evaluated {
    seed: u64,
    report: ControllerReport,
    run: Option<RunInfo>,
}

/// One line of a table: a cell's actors (or the PD), one evaluation per seed.
struct Group {
    label: String,
    algorithm: Option<Algorithm>,
    seeds: Vec<Evaluated>,
}

/// Per-seed reports of the actors of every cell trained at `train_p`, evaluated at `eval_p`
/// (every setting: variants and other grid values are cells of their own).
fn evaluated(runs: &[RunInfo], train_p: f64, eval_p: f64) -> anyhow::Result<Vec<Group>> {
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
                seeds,
            });
        }
    }
    Ok(out)
}

/// An evaluation's mean return under the SPEC reward: the return itself, unless the actor ran
/// another reward reading, whose returns are in that reading's units.
fn spec_return(r: &ControllerReport) -> f64 {
    r.return_spec_mean.unwrap_or(r.return_mean)
}

/// The seed whose evaluation return under the SPEC reward is the median (the lower one for an
/// even count).
fn median_seed(seeds: &[Evaluated]) -> &Evaluated {
    let mut order: Vec<&Evaluated> = seeds.iter().collect();
    order.sort_by(|a, b| spec_return(&a.report).total_cmp(&spec_return(&b.report)));
    order[(order.len() - 1) / 2]
}

/// The PD controller on the very target trajectories the actors saw: one evaluation per
/// seed of the runs in `groups` (the evaluation streams derive from the seed alone).
fn pd_group(cfg: &Config, p: f64, groups: &[Group]) -> anyhow::Result<Group> {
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
        seeds: evals,
    })
}

type Metric = fn(&ControllerReport) -> Option<f64>;

/// The median-seed row and the mean-over-seeds row of each group.
fn rows(
    table: &mut Table,
    groups: &[Group],
    metrics: &[(Metric, usize)],
    cfg: &ReportConfig,
    rng: &mut RunRng,
    extra: &[String],
) {
    for g in groups {
        let med = median_seed(&g.seeds);
        let name = format!("{} (median seed {})", g.label, med.seed);
        let mut row = vec![name.clone()];
        row.extend(extra.iter().cloned());
        row.extend(metrics.iter().map(|(m, d)| pretty(m(&med.report), *d)));
        table.pretty.push(row);
        let mut r = vec![name];
        r.extend(extra.iter().cloned());
        r.extend(
            metrics
                .iter()
                .flat_map(|(m, _)| [raw(m(&med.report)), String::new(), String::new()]),
        );
        table.raw.push(r);
        if g.seeds.len() < 2 {
            continue;
        }
        let mut row = vec![format!(
            "{} (mean of {} seeds [{:.0} % CI])",
            g.label,
            g.seeds.len(),
            cfg.confidence * 100.0
        )];
        row.extend(extra.iter().cloned());
        let mut r = vec![format!("{} (mean of {} seeds)", g.label, g.seeds.len())];
        r.extend(extra.iter().cloned());
        for (m, d) in metrics {
            let v: Vec<f64> = g.seeds.iter().filter_map(|e| m(&e.report)).collect();
            let reps = cfg.resamples(Resamples::Table);
            let (lo, hi) = bootstrap_ci(&v, mean, reps, cfg.confidence, rng);
            let mu = if v.is_empty() { None } else { Some(mean(&v)) };
            // A settling time exists only for seeds that settle: say over how many.
            let over = if v.len() < g.seeds.len() {
                format!(" ({} of {} seeds)", v.len(), g.seeds.len())
            } else {
                String::new()
            };
            row.push(if v.is_empty() {
                format!("n/a{over}")
            } else {
                format!(
                    "{} [{}, {}]{over}",
                    pretty(mu, *d),
                    pretty(Some(lo), *d),
                    pretty(Some(hi), *d)
                )
            });
            r.extend([raw(mu), raw(Some(lo)), raw(Some(hi))]);
        }
        table.pretty.push(row);
        table.raw.push(r);
    }
}

/// The algorithms of `groups` that the paper ran, once each, for its rows.
fn paper_algorithms(groups: &[Group]) -> Vec<Algorithm> {
    Algorithm::PAPER
        .into_iter()
        .filter(|a| groups.iter().any(|g| g.algorithm == Some(*a)))
        .collect()
}

/// Writes `table3.{md,csv,tex}`, `table4.{md,csv,tex}` and figures 7 and 8; returns the Markdown.
pub fn report(
    experiment_dir: &Path,
    runs: &[RunInfo],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let Some(base) = runs
        .iter()
        .find(|r| r.state == RunState::Done)
        .and_then(|r| r.config.clone())
    else {
        return Ok(String::new());
    };
    let mut rng: RunRng = rand::SeedableRng::seed_from_u64(cfg.bootstrap_seed);
    let mut md = String::new();

    // Table 3: static target, actors trained at p = 0.
    let mut static_groups = evaluated(runs, 0.0, 0.0)?;
    if !static_groups.is_empty() {
        let pd = pd_group(&base, 0.0, &static_groups)?;
        static_groups.push(pd);
        let mut metrics: Vec<(Metric, usize)> = vec![
            (|r| r.settling_time_y, 3),
            (|r| r.steady_state_error_y, 4),
            (|r| r.overshoot_y, 4),
            (|r| r.settling_time_z, 3),
            (|r| r.steady_state_error_z, 4),
            (|r| r.overshoot_z, 4),
        ];
        let mut names = vec![
            "sway settling time (s)",
            "sway steady-state error (m)",
            "sway overshoot (m)",
            "heave settling time (s)",
            "heave steady-state error (m)",
            "heave overshoot (m)",
        ];
        let mut csv_names = vec![
            "settling_time_y",
            "steady_state_error_y",
            "overshoot_y",
            "settling_time_z",
            "steady_state_error_z",
            "overshoot_z",
        ];
        // Actors trained under other reward readings are scored under the SPEC reward too
        // (issue 34); a table of SPEC-reading runs alone keeps its columns.
        let readings = static_groups
            .iter()
            .any(|g| g.seeds.iter().any(|e| e.report.return_spec_mean.is_some()));
        if readings {
            metrics.push((|r| Some(spec_return(r)), 3));
            names.push("return under the SPEC reward");
            csv_names.push("return_spec");
        }
        let mut t = Table {
            headers: std::iter::once("controller")
                .chain(names)
                .map(String::from)
                .collect(),
            ..Table::default()
        };
        t.csv_headers = vec!["controller".into()];
        for n in csv_names {
            t.csv_headers
                .extend([n.to_string(), format!("{n}_ci_low"), format!("{n}_ci_high")]);
        }
        rows(&mut t, &static_groups, &metrics, cfg, &mut rng, &[]);
        for algo in paper_algorithms(&static_groups) {
            let v = paper::table3(algo).expect("a paper algorithm");
            let mut pretty: Vec<String> = std::iter::once(format!("{} (paper)", algo.label()))
                .chain(v.iter().map(|x| format!("{x:.4}")))
                .collect();
            let mut raw: Vec<String> = std::iter::once(format!("{} (paper)", algo.label()))
                .chain(
                    v.iter()
                        .flat_map(|x| [x.to_string(), String::new(), String::new()]),
                )
                .collect();
            if readings {
                // The paper states no return of its controller tests.
                pretty.push(String::new());
                raw.extend([String::new(), String::new(), String::new()]);
            }
            t.pretty.push(pretty);
            t.raw.push(raw);
        }
        let intro = format!(
            "# Table 3: static target (p = 0)\n\nActors trained at p = 0, deterministic policy from the evaluation start (1 m at 45 degrees, upper left), \
             sensor noise on, {} episodes per controller; settling time = first time after which |x| stays within 2 % of |x_0| \
             (mean over the episodes that settle; a mean over seeds names how many seeds have a value), overshoot past zero, steady-state error = mean |x| over the last 50 samples.\n\n",
            base.eval.episodes
        );
        md += &t.write_all(experiment_dir, "table3", &intro, "Table 3")?;
        trajectories(experiment_dir, &static_groups, &base, 0.0, "figure7_static")?;
    }

    // Table 4: dynamic target; actors trained at the same p where there are any, else at p = 0.
    let mut t = Table::default();
    let names = ["mean |y| (m)", "msd y (m^2)", "mean |z| (m)", "msd z (m^2)"];
    t.headers = ["controller", "trained at p", "tested at p"]
        .into_iter()
        .chain(names)
        .map(String::from)
        .collect();
    t.csv_headers = ["controller", "train_p", "eval_p"]
        .map(String::from)
        .to_vec();
    for n in ["mean_abs_y", "msd_y", "mean_abs_z", "msd_z"] {
        t.csv_headers
            .extend([n.to_string(), format!("{n}_ci_low"), format!("{n}_ci_high")]);
    }
    let metrics: [(Metric, usize); 4] = [
        (|r| r.mean_abs_y, 4),
        (|r| r.msd_y, 5),
        (|r| r.mean_abs_z, 4),
        (|r| r.msd_z, 5),
    ];
    let mut any = false;
    for eval_p in [0.25, 0.5] {
        let mut groups = evaluated(runs, eval_p, eval_p)?;
        let mut train_p = eval_p;
        if groups.is_empty() {
            groups = evaluated(runs, 0.0, eval_p)?;
            train_p = 0.0;
        }
        if groups.is_empty() {
            continue;
        }
        any = true;
        let pd = pd_group(&base, eval_p, &groups)?;
        groups.push(pd);
        rows(
            &mut t,
            &groups,
            &metrics,
            cfg,
            &mut rng,
            &[train_p.to_string(), eval_p.to_string()],
        );
        if eval_p == 0.25 {
            for algo in paper_algorithms(&groups) {
                let v = paper::table4(algo).expect("a paper algorithm");
                let name = format!("{} (paper)", algo.label());
                t.pretty.push(
                    [name.clone(), "0.25".into(), "0.25".into()]
                        .into_iter()
                        .chain(v.iter().map(|x| format!("{x:.4}")))
                        .collect(),
                );
                t.raw.push(
                    [name, "0.25".into(), "0.25".into()]
                        .into_iter()
                        .chain(
                            v.iter()
                                .flat_map(|x| [x.to_string(), String::new(), String::new()]),
                        )
                        .collect(),
                );
            }
            trajectories(experiment_dir, &groups, &base, eval_p, "figure8_dynamic")?;
        }
    }
    if any {
        let intro = format!(
            "# Table 4: dynamic target\n\nDeterministic policy from the evaluation start, {} episodes per controller; mean |y|, |z| and their \
             population variance (\"mean square deviation\") over samples 50..200 of each episode, averaged over the episodes.\n\n",
            base.eval.episodes
        );
        md += "\n";
        md += &t.write_all(experiment_dir, "table4", &intro, "Table 4")?;
    }
    Ok(md)
}

/// Relative position y and z against time, one evaluation episode (episode 0 of the median
/// seed's evaluation, replayed exactly) for each cell's median-seed actor, and the PD on the
/// same target trajectory.
fn trajectories(
    dir: &Path,
    groups: &[Group],
    base: &Config,
    p: f64,
    stem: &str,
) -> anyhow::Result<()> {
    let mut lines: Vec<(String, plotters::style::RGBColor, Vec<f64>, Vec<f64>)> = Vec::new();
    let one = |policy: &mut dyn Policy, cfg: &Config, seed: u64| -> anyhow::Result<EvalEpisode> {
        let opts = EvalOptions {
            p,
            episodes: 1,
            start: Start::Test,
            seed,
        };
        Ok(evaluate(policy, &cfg.env, &cfg.eval, opts, None)?
            .0
            .remove(0))
    };
    let actors: Vec<&Group> = groups.iter().filter(|g| g.algorithm.is_some()).collect();
    let one_per_algorithm = actors.len() <= Algorithm::ALL.len()
        && actors
            .iter()
            .enumerate()
            .all(|(i, g)| actors[..i].iter().all(|h| h.algorithm != g.algorithm));
    let mut pd_seed = None;
    for (i, g) in actors.iter().enumerate() {
        let med = median_seed(&g.seeds);
        let Some(run) = &med.run else { continue };
        let Some(cfg) = &run.config else { continue };
        let mut actor = load_actor(&run.dir, &cfg.agent.actor_hidden)?;
        let e = one(&mut actor, cfg, cfg.seed)?;
        pd_seed.get_or_insert(cfg.seed);
        let colour = match g.algorithm {
            Some(a) if one_per_algorithm => color(a),
            _ => palette(i),
        };
        lines.push((format!("{} (seed {})", g.label, cfg.seed), colour, e.y, e.z));
    }
    // The PD on the first actor's trajectory (with one cell per algorithm the median seeds may
    // differ; the PD line then pairs with the first).
    let seed = pd_seed.unwrap_or(0);
    let mut pd = base.pd();
    let e = one(&mut pd, base, seed)?;
    lines.push((
        format!("PD (seed {seed})"),
        plotters::style::RGBColor(90, 90, 90),
        e.y,
        e.z,
    ));
    let panel = |title: String, axis: usize| Panel {
        title,
        bands: lines
            .iter()
            .map(|(label, color, y, z)| Band {
                label: label.clone(),
                color: *color,
                points: [y, z][axis].iter().map(|&v| (v, v, v)).collect(),
            })
            .collect(),
    };
    let panels = [
        panel(format!("sway y, p = {p}"), 0),
        panel(format!("heave z, p = {p}"), 1),
    ];
    let axes = Axes {
        x_label: "time (s)",
        x_step: base.env.dt,
        x_origin: 0.0,
        y_label: "relative position (m)",
        reference: Some(0.0),
        y_limits: (-2.0, 2.0),
    };
    save(&dir.join("figures"), stem, &panels, &axes)
}
