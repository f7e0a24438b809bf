//! `auvtrack._core`: the REMUS tracking task of auvtrack-core for Python. The gymnasium
//! classes around it are in `auvtrack/__init__.py`; this module holds the state and steps it.

use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use auvtrack_core::config::Config;
use auvtrack_core::env::{Policy, Start, State, TrackingEnv, STATE_DIM};
use auvtrack_core::rng::{stream, RunRng, Stream};

/// The config of `overrides` (a JSON object of dotted keys, as `--set` takes them), validated
/// once; a bad key or value is a ValueError naming it and what is allowed.
fn config(overrides: &str) -> PyResult<Config> {
    let map: serde_json::Map<String, serde_json::Value> = serde_json::from_str(overrides)
        .map_err(|e| PyValueError::new_err(format!("overrides: {e}")))?;
    let settings: Vec<(String, serde_json::Value)> = map.into_iter().collect();
    let mut cfg = Config::default();
    cfg.set_all(&settings)
        .map_err(|e| PyValueError::new_err(format!("invalid setting {e}")))?;
    Ok(cfg)
}

fn start(name: &str) -> PyResult<Start> {
    match name {
        "train" => Ok(Start::Train),
        "test" => Ok(Start::Test),
        other => Err(PyValueError::new_err(format!(
            "start: {other:?}; allowed: \"train\" (the training annulus) or \"test\" (the SPEC evaluation start)"
        ))),
    }
}

/// `kappa` if it is a reward weight (in [0, 1], as `env.kappa_final`), else a ValueError.
fn kappa_checked(kappa: f64) -> PyResult<f64> {
    if (0.0..=1.0).contains(&kappa) {
        Ok(kappa)
    } else {
        Err(PyValueError::new_err(format!(
            "kappa: {kappa}; allowed: a reward weight in [0, 1]"
        )))
    }
}

/// `[a0, a1]` if both are finite (the environment clips them to [-1, 1]), else a ValueError:
/// a NaN would make the reward and the state NaN for the rest of the episode.
fn action_checked(what: &str, a0: f64, a1: f64) -> PyResult<[f64; 2]> {
    if a0.is_finite() && a1.is_finite() {
        Ok([a0, a1])
    } else {
        Err(PyValueError::new_err(format!(
            "{what}: [{a0}, {a1}]; allowed: finite numbers (clipped to [-1, 1])"
        )))
    }
}

/// What `Env.step` returns: observation, reward, truncated, info.
type StepResult<'py> = (Bound<'py, PyArray1<f64>>, f64, bool, Bound<'py, PyDict>);

/// What `VecEnv.step` returns: observations, rewards, terminations, truncations.
type VecStepResult<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
);

/// What `rollout` returns: the T + 1 observations and the T rewards.
type RolloutResult<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

/// One environment and its random stream (the run's Environment stream of `seed`).
struct Episode {
    env: TrackingEnv,
    rng: RunRng,
    kappa: f64,
    start: Start,
    obs: State,
}

impl Episode {
    fn new(cfg: &Config, seed: u64) -> Self {
        Self {
            env: TrackingEnv::new(cfg.env.clone()),
            rng: stream(seed, Stream::Environment),
            kappa: cfg.env.kappa_final,
            start: Start::Train,
            obs: [0.0; STATE_DIM],
        }
    }

    fn reset(&mut self) -> State {
        self.obs = self.env.reset(self.start, self.kappa, &mut self.rng);
        self.obs
    }
}

/// The task of one environment: reset and step, SPEC §1.
#[pyclass(module = "auvtrack._core")]
pub struct Env {
    cfg: Config,
    episode: Episode,
}

#[pymethods]
impl Env {
    /// An environment of the default config with `overrides` (JSON) applied.
    #[new]
    fn new(overrides: &str) -> PyResult<Self> {
        let cfg = config(overrides)?;
        let episode = Episode::new(&cfg, 0);
        Ok(Self { cfg, episode })
    }

    /// Starts an episode: reseeds when `seed` is given (else the stream goes on), at reward
    /// weight `kappa`, from `start` ("train" or "test"); returns the observation.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        kappa: f64,
        start_from: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let from = start(start_from)?;
        let kappa = kappa_checked(kappa)?;
        if let Some(s) = seed {
            self.episode.rng = stream(s, Stream::Environment);
        }
        self.episode.kappa = kappa;
        self.episode.start = from;
        Ok(PyArray1::from_slice(py, &self.episode.reset()))
    }

    /// One step with `action` (clipped to [-1, 1]^2): (observation, reward, truncated, info).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<f64>,
    ) -> PyResult<StepResult<'py>> {
        let a = action.as_slice()?;
        if a.len() != 2 {
            return Err(PyValueError::new_err(format!(
                "action: {} values; the action is 2 values in [-1, 1]",
                a.len()
            )));
        }
        let action = action_checked("action", a[0], a[1])?;
        let e = &mut self.episode;
        let step = e.env.step(action, &mut e.rng);
        e.obs = step.state;
        let info = PyDict::new(py);
        let v = |x: nalgebra::Vector2<f64>| [x[0], x[1]];
        info.set_item("eta", v(e.env.eta()))?;
        info.set_item("position_term", step.terms.position)?;
        info.set_item("speed_term", step.terms.speed)?;
        info.set_item("action_term", step.terms.action)?;
        info.set_item("auv_position", v(e.env.auv_position()))?;
        info.set_item("target_position", v(e.env.target_position()))?;
        info.set_item("auv_velocity", v(e.env.auv_velocity()))?;
        info.set_item("target_velocity", v(e.env.target_velocity()))?;
        let truncated = e.env.steps() >= self.cfg.env.steps_per_episode;
        Ok((
            PyArray1::from_slice(py, &step.state),
            step.reward,
            truncated,
            info,
        ))
    }

    /// The resolved config, as JSON.
    fn config_json(&self) -> String {
        self.cfg.to_value().to_string()
    }

    /// The return of an episode whose reward terms summed to (position, speed, action),
    /// priced at `kappa` (SPEC §1; R_f is this at kappa_final).
    fn episode_return(&self, position: f64, speed: f64, action: f64, kappa: f64) -> f64 {
        let sums = auvtrack_core::env::EpisodeSums {
            position,
            speed,
            action,
        };
        self.cfg.env.episode_return(&sums, kappa)
    }

    /// The reward weight of training episode `episode` (the SPEC's kappa ramp).
    fn kappa_at(&self, episode: usize) -> f64 {
        self.cfg.env.kappa(episode)
    }
}

/// `num_envs` environments stepped together in one call, with gymnasium's next-step
/// autoreset: the step after an episode's last returns the new episode's first observation
/// with reward 0.
#[pyclass(module = "auvtrack._core")]
pub struct VecEnv {
    cfg: Config,
    episodes: Vec<Episode>,
    needs_reset: Vec<bool>,
}

#[pymethods]
impl VecEnv {
    /// `num_envs` environments of the default config with `overrides` (JSON) applied.
    #[new]
    fn new(num_envs: usize, overrides: &str) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs: at least 1"));
        }
        let cfg = config(overrides)?;
        let episodes = (0..num_envs).map(|_| Episode::new(&cfg, 0)).collect();
        Ok(Self {
            cfg,
            episodes,
            needs_reset: vec![false; num_envs],
        })
    }

    /// Resets every environment; environment i is reseeded with `seeds[i]` where given.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<Option<u64>>,
        kappa: f64,
        start_from: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let from = start(start_from)?;
        let kappa = kappa_checked(kappa)?;
        let mut obs = Vec::with_capacity(self.episodes.len());
        for (i, e) in self.episodes.iter_mut().enumerate() {
            if let Some(Some(s)) = seeds.get(i) {
                e.rng = stream(*s, Stream::Environment);
            }
            e.kappa = kappa;
            e.start = from;
            obs.push(e.reset().to_vec());
        }
        self.needs_reset.fill(false);
        Ok(PyArray2::from_vec2(py, &obs)?)
    }

    /// Steps every environment with its row of `actions` (num_envs x 2): observations,
    /// rewards, terminations (always false: a time limit ends episodes) and truncations.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<f64>,
    ) -> PyResult<VecStepResult<'py>> {
        let a = actions.as_array();
        let n = self.episodes.len();
        if a.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!(
                "actions: shape {:?}; expected ({n}, 2)",
                a.shape()
            )));
        }
        // Every row is checked before any environment steps: a bad row changes nothing.
        let rows = (0..n)
            .map(|i| action_checked(&format!("actions[{i}]"), a[[i, 0]], a[[i, 1]]))
            .collect::<PyResult<Vec<_>>>()?;
        let steps = self.cfg.env.steps_per_episode;
        let mut obs = vec![0.0; n * STATE_DIM];
        let (mut rewards, mut truncated) = (vec![0.0; n], vec![false; n]);
        for (i, e) in self.episodes.iter_mut().enumerate() {
            let row = &mut obs[i * STATE_DIM..(i + 1) * STATE_DIM];
            if self.needs_reset[i] {
                row.copy_from_slice(&e.reset());
                self.needs_reset[i] = false;
                continue;
            }
            let step = e.env.step(rows[i], &mut e.rng);
            e.obs = step.state;
            row.copy_from_slice(&step.state);
            rewards[i] = step.reward;
            truncated[i] = e.env.steps() >= steps;
            self.needs_reset[i] = truncated[i];
        }
        let obs = numpy::ndarray::Array2::from_shape_vec((n, STATE_DIM), obs)
            .expect("n x STATE_DIM values");
        Ok((
            PyArray2::from_owned_array(py, obs),
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, vec![false; n]),
            PyArray1::from_vec(py, truncated),
        ))
    }
}

/// The SPEC PD controller's action for a 7-value observation (it holds the previous sensor
/// reading too, which the derivative uses), with the default gains at `dt`.
#[pyfunction]
#[pyo3(signature = (obs, dt = 0.1))]
fn pd_action<'py>(
    py: Python<'py>,
    obs: PyReadonlyArray1<f64>,
    dt: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let o = obs.as_slice()?;
    let state: State = o.try_into().map_err(|_| {
        PyValueError::new_err(format!(
            "obs: {} values; an observation is {STATE_DIM}",
            o.len()
        ))
    })?;
    let mut pd = auvtrack_core::env::Pd {
        dt,
        ..Default::default()
    };
    let mut unused = stream(0, Stream::Evaluation);
    Ok(PyArray1::from_slice(py, &pd.act(&state, &mut unused)))
}

/// A test hook: one episode of the crate's environment driven from Rust, without the
/// classes above: reset from `start` with `seed` at `kappa`, then `actions` (T x 2).
/// Returns the T + 1 observations and the T rewards.
#[pyfunction]
fn rollout<'py>(
    py: Python<'py>,
    overrides: &str,
    seed: u64,
    start_from: &str,
    kappa: f64,
    actions: PyReadonlyArray2<f64>,
) -> PyResult<RolloutResult<'py>> {
    let cfg = config(overrides)?;
    let kappa = kappa_checked(kappa)?;
    let mut env = TrackingEnv::new(cfg.env.clone());
    let mut rng = stream(seed, Stream::Environment);
    let mut obs = vec![env.reset(start(start_from)?, kappa, &mut rng).to_vec()];
    let mut rewards = Vec::new();
    if actions.as_array().shape()[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "actions: shape {:?}; expected (T, 2)",
            actions.as_array().shape()
        )));
    }
    for a in actions.as_array().rows() {
        let step = env.step(action_checked("actions", a[0], a[1])?, &mut rng);
        obs.push(step.state.to_vec());
        rewards.push(step.reward);
    }
    Ok((
        PyArray2::from_vec2(py, &obs)?,
        PyArray1::from_vec(py, rewards),
    ))
}

/// Every dotted config key an override may set.
#[pyfunction]
fn config_keys() -> Vec<String> {
    Config::keys()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The process's bf16 kernel, chosen once at import (see auvtrack_core::nn::bf16gemm).
    use auvtrack_core::nn::bf16gemm::{amx_allowed_by, choose_amx, NO_AMX_VAR};
    choose_amx(amx_allowed_by(std::env::var_os(NO_AMX_VAR).as_deref()));
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_function(wrap_pyfunction!(pd_action, m)?)?;
    m.add_function(wrap_pyfunction!(config_keys, m)?)?;
    m.add_function(wrap_pyfunction!(rollout, m)?)?;
    Ok(())
}
