//! Evaluation episodes of any policy and the controller metrics over them (SPEC §3).

use serde::Serialize;

use super::record::{Recorder, TrajectorySource};
use super::training::step_record;
use super::EvalConfig;
use crate::env::{EnvConfig, Policy, Start, TrackingEnv};
use crate::metrics::{
    mean, overshoot, quantile, settling_time, steady_state_error, windowed_abs, Summary,
};
use crate::rng::{stream, Stream};

/// What to evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalOptions {
    /// Target-motion probability.
    pub p: f64,
    /// Number of episodes.
    pub episodes: usize,
    /// Where episodes start.
    pub start: Start,
    /// Seed of the evaluation streams (the same seed gives every controller the same target
    /// motion and sensor noise).
    pub seed: u64,
}

/// One evaluation episode: its return at kappa_final and its per-axis metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalEpisode {
    /// Target-motion probability.
    pub p: f64,
    /// 0-based episode.
    pub episode: usize,
    /// Return at kappa_final.
    #[serde(rename = "return")]
    pub return_: f64,
    /// Return at kappa_final under the SPEC reward, for an environment of another reward
    /// reading (None under the SPEC reading, where it is `return_`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub return_spec: Option<f64>,
    /// Settling time of y (s; NaN if it never settles).
    pub settling_time_y: f64,
    /// Settling time of z (s).
    pub settling_time_z: f64,
    /// Overshoot of y (m).
    pub overshoot_y: f64,
    /// Overshoot of z (m).
    pub overshoot_z: f64,
    /// Mean |y| over the last samples (m).
    pub steady_state_error_y: f64,
    /// Mean |z| over the last samples (m).
    pub steady_state_error_z: f64,
    /// Mean |y| over the Table 4 window (m).
    pub mean_abs_y: f64,
    /// Mean |z| over the Table 4 window (m).
    pub mean_abs_z: f64,
    /// Population variance of |y| over the window (m^2).
    pub msd_y: f64,
    /// Population variance of |z| over the window (m^2).
    pub msd_z: f64,
    /// The true relative position y_k, k = 0..=T.
    #[serde(skip)]
    pub y: Vec<f64>,
    /// The true relative position z_k, k = 0..=T.
    #[serde(skip)]
    pub z: Vec<f64>,
}

/// Tables 3 and 4 metrics and return statistics over evaluation episodes.
/// None (JSON null) where a metric is undefined, e.g. a settling time no episode reached.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerReport {
    /// Episodes evaluated.
    pub episodes: usize,
    /// Target-motion probability.
    pub p: f64,
    /// Mean return at kappa_final.
    pub return_mean: f64,
    /// Population std of the returns.
    pub return_std: f64,
    /// Worst return.
    pub return_min: f64,
    /// Best return.
    pub return_max: f64,
    /// Mean return under the SPEC reward, where the episodes ran another reward reading.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub return_spec_mean: Option<f64>,
    /// Mean settling time of y over the episodes that settled (s).
    pub settling_time_y: Option<f64>,
    /// Mean settling time of z over the episodes that settled (s).
    pub settling_time_z: Option<f64>,
    /// Share of episodes whose y settled.
    pub settled_fraction_y: f64,
    /// Share of episodes whose z settled.
    pub settled_fraction_z: f64,
    /// Mean overshoot of y (m).
    pub overshoot_y: Option<f64>,
    /// Mean overshoot of z (m).
    pub overshoot_z: Option<f64>,
    /// Mean steady-state error of y (m).
    pub steady_state_error_y: Option<f64>,
    /// Mean steady-state error of z (m).
    pub steady_state_error_z: Option<f64>,
    /// Mean over episodes of the windowed mean |y| (m).
    pub mean_abs_y: Option<f64>,
    /// Mean over episodes of the windowed mean |z| (m).
    pub mean_abs_z: Option<f64>,
    /// Mean over episodes of the windowed variance of |y| (m^2).
    pub msd_y: Option<f64>,
    /// Mean over episodes of the windowed variance of |z| (m^2).
    pub msd_z: Option<f64>,
    /// 10th and 90th percentiles over episodes of the windowed mean |y|.
    pub mean_abs_y_p10_p90: [Option<f64>; 2],
    /// 10th and 90th percentiles over episodes of the windowed mean |z|.
    pub mean_abs_z_p10_p90: [Option<f64>; 2],
    /// 10th and 90th percentiles over episodes of the windowed variance of |y|.
    pub msd_y_p10_p90: [Option<f64>; 2],
    /// 10th and 90th percentiles over episodes of the windowed variance of |z|.
    pub msd_z_p10_p90: [Option<f64>; 2],
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl ControllerReport {
    /// Aggregates evaluation episodes.
    pub fn of(episodes: &[EvalEpisode], p: f64) -> Self {
        let col = |f: fn(&EvalEpisode) -> f64| episodes.iter().map(f).collect::<Vec<f64>>();
        let settled = |v: &[f64]| {
            v.iter()
                .copied()
                .filter(|x| x.is_finite())
                .collect::<Vec<f64>>()
        };
        let share = |v: &[f64], all: usize| {
            if all == 0 {
                0.0
            } else {
                v.len() as f64 / all as f64
            }
        };
        let avg = |v: &[f64]| finite(mean(v.iter().copied()));
        let range = |v: &[f64]| [finite(quantile(v, 0.1)), finite(quantile(v, 0.9))];
        let returns = Summary::of(&col(|e| e.return_));
        let (st_y, st_z) = (
            settled(&col(|e| e.settling_time_y)),
            settled(&col(|e| e.settling_time_z)),
        );
        let (ma_y, ma_z, msd_y, msd_z) = (
            col(|e| e.mean_abs_y),
            col(|e| e.mean_abs_z),
            col(|e| e.msd_y),
            col(|e| e.msd_z),
        );
        Self {
            episodes: episodes.len(),
            p,
            return_mean: returns.mean,
            return_std: returns.std,
            return_min: returns.min,
            return_max: returns.max,
            return_spec_mean: episodes
                .iter()
                .map(|e| e.return_spec)
                .collect::<Option<Vec<f64>>>()
                .filter(|v| !v.is_empty())
                .map(|v| mean(v.iter().copied())),
            settling_time_y: avg(&st_y),
            settling_time_z: avg(&st_z),
            settled_fraction_y: share(&st_y, episodes.len()),
            settled_fraction_z: share(&st_z, episodes.len()),
            overshoot_y: avg(&col(|e| e.overshoot_y)),
            overshoot_z: avg(&col(|e| e.overshoot_z)),
            steady_state_error_y: avg(&col(|e| e.steady_state_error_y)),
            steady_state_error_z: avg(&col(|e| e.steady_state_error_z)),
            mean_abs_y: avg(&ma_y),
            mean_abs_z: avg(&ma_z),
            msd_y: avg(&msd_y),
            msd_z: avg(&msd_z),
            mean_abs_y_p10_p90: range(&ma_y),
            mean_abs_z_p10_p90: range(&ma_z),
            msd_y_p10_p90: range(&msd_y),
            msd_z_p10_p90: range(&msd_z),
        }
    }
}

/// Runs `opts.episodes` episodes of `policy` at kappa_final and measures each. Sends every
/// episode's trajectory to `recorder` when one is given.
pub fn evaluate(
    policy: &mut dyn Policy,
    env_cfg: &EnvConfig,
    eval_cfg: &EvalConfig,
    opts: EvalOptions,
    mut recorder: Option<&mut dyn Recorder>,
) -> anyhow::Result<(Vec<EvalEpisode>, ControllerReport)> {
    let mut cfg = env_cfg.clone();
    cfg.p = opts.p;
    let mut env = TrackingEnv::new(cfg.clone());
    let mut env_rng = stream(opts.seed, Stream::Evaluation);
    let mut policy_rng = stream(opts.seed, Stream::Exploration);
    let steps = cfg.steps_per_episode;
    let mut out = Vec::with_capacity(opts.episodes);
    let mut trajectory = Vec::with_capacity(steps);
    for episode in 0..opts.episodes {
        env.key_current(opts.seed, episode as u64);
        let mut state = env.reset(opts.start, cfg.kappa_final, &mut env_rng);
        let start: [f64; 2] = env.eta().into();
        let (mut y, mut z) = (vec![start[0]], vec![start[1]]);
        trajectory.clear();
        while env.steps() < steps {
            let action = policy.act(&state, &mut policy_rng);
            let step = env.step(action, &mut env_rng);
            y.push(env.eta().x);
            z.push(env.eta().y);
            if recorder.is_some() {
                trajectory.push(step_record(&env, action, step.reward));
            }
            state = step.state;
        }
        if let Some(r) = recorder.as_deref_mut() {
            r.trajectory(
                TrajectorySource::Evaluation { p: opts.p, episode },
                &trajectory,
            )?;
        }
        let (from, to) = (eval_cfg.window_from, eval_cfg.window_to);
        let ((mean_abs_y, msd_y), (mean_abs_z, msd_z)) =
            (windowed_abs(&y, from, to), windowed_abs(&z, from, to));
        let (band, tail, dt) = (
            eval_cfg.settling_band,
            eval_cfg.steady_state_samples,
            cfg.dt,
        );
        let sums = env.sums();
        out.push(EvalEpisode {
            p: opts.p,
            episode,
            return_: cfg.episode_return(&sums, cfg.kappa_final),
            return_spec: (!cfg.reward.is_spec())
                .then(|| cfg.episode_return(&env.spec_sums(), cfg.kappa_final)),
            settling_time_y: settling_time(&y, dt, band),
            settling_time_z: settling_time(&z, dt, band),
            overshoot_y: overshoot(&y),
            overshoot_z: overshoot(&z),
            steady_state_error_y: steady_state_error(&y, tail),
            steady_state_error_z: steady_state_error(&z, tail),
            mean_abs_y,
            mean_abs_z,
            msd_y,
            msd_z,
            y,
            z,
        });
        if let Some(r) = recorder.as_deref_mut() {
            r.evaluation(out.last().expect("just pushed"))?;
        }
    }
    let report = ControllerReport::of(&out, opts.p);
    Ok((out, report))
}
