//! A robustness spec (TOML): the controllers, the evaluation protocol and the perturbation
//! axes, each axis a list of points, each point one change of the nominal environment.
//!
//! ```toml
//! [robustness]
//! name = "robustness"                  # the output directory under --results
//! controllers = ["pd", "table2"]       # "pd" and experiment directories under --results
//! episodes = 10                        # per controller and point, from the test start
//! p = 0.0                              # the target's manoeuvre probability at every point
//! seed = 0                             # the evaluation streams: common random numbers
//! [[axis]]
//! name = "current-sway"
//! keys = ["env.current"]
//! values = [[0.0, 0.0], [0.2, 0.0]]     # a point per value...
//! [[axis]]
//! name = "drag"
//! keys = ["env.z_ww"]
//! scale = [0.5, 1.0, 1.5]              # ...or per factor on the nominal value of every key
//! x = [0.5, 1.0, 1.5]                  # optional: where each point lies, for the figures
//! ```

use std::path::Path;

use anyhow::{bail, Context};
use serde::Deserialize;
use serde_json::Value;

use crate::config::Config;
use crate::env::{EnvConfig, Start};

/// The whole spec.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustnessSpec {
    /// The protocol and the controllers.
    pub robustness: Protocol,
    /// The perturbation axes.
    #[serde(default)]
    pub axis: Vec<Axis>,
}

/// Which controllers, and how each is scored at a point.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// The output directory's name under the results directory.
    pub name: String,
    /// `pd` and experiment directories (relative to the results directory): every sealed run
    /// of each is a controller, its trained actor.
    pub controllers: Vec<String>,
    /// Evaluation episodes per controller and point.
    pub episodes: usize,
    /// The target's manoeuvre probability p at every point.
    #[serde(default)]
    pub p: f64,
    /// The seed of the evaluation streams, the same for every controller at a point.
    #[serde(default)]
    pub seed: u64,
    /// Where the episodes start (`test`: SPEC's fixed start, Table 3's).
    #[serde(default = "test_start")]
    pub start: Start,
}

fn test_start() -> Start {
    Start::Test
}

/// One perturbation: its points, each a value (or a factor on the nominal value) of `keys`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The axis's name in the outputs.
    pub name: String,
    /// The `env.` keys every point sets.
    pub keys: Vec<String>,
    /// The value of every key at each point.
    #[serde(default)]
    pub values: Vec<Value>,
    /// The factor on every key's nominal value at each point.
    #[serde(default)]
    pub scale: Vec<f64>,
    /// Where each point lies on the axis, for the figures (default: the factor, the value or
    /// a vector value's norm), e.g. a current's direction in degrees.
    #[serde(default)]
    pub x: Vec<f64>,
}

/// One point of an axis: the axis, its position and the environment there.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The axis's name.
    pub axis: String,
    /// The point's position on its axis (0-based).
    pub index: usize,
    /// Where the point lies on its axis: the factor, the value, or a vector value's norm.
    pub x: f64,
    /// The value or factor as written (JSON).
    pub setting: String,
    /// The environment at the point.
    pub env: EnvConfig,
}

impl RobustnessSpec {
    /// Reads and checks the spec at `path`; every error names the file, the key and what is
    /// allowed.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let spec: Self = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end()))?;
        spec.points()
            .map_err(|e| anyhow::anyhow!("{}: {e:#}", path.display()))?;
        Ok(spec)
    }

    /// The nominal environment every point changes: SPEC's, at the spec's p.
    pub fn nominal(&self) -> EnvConfig {
        EnvConfig {
            p: self.robustness.p,
            ..EnvConfig::default()
        }
    }

    /// Every point of every axis, in the spec's order.
    pub fn points(&self) -> anyhow::Result<Vec<Point>> {
        let r = &self.robustness;
        if r.episodes == 0 {
            bail!("robustness.episodes is 0; allowed: at least 1");
        }
        if r.controllers.is_empty() {
            bail!("robustness.controllers is empty; allowed: \"pd\" and experiment directories");
        }
        if !(0.0..=1.0).contains(&r.p) {
            bail!("robustness.p is {}; allowed: a probability in [0, 1]", r.p);
        }
        let mut points = Vec::new();
        for axis in &self.axis {
            points.extend(self.axis_points(axis)?);
        }
        Ok(points)
    }

    fn axis_points(&self, axis: &Axis) -> anyhow::Result<Vec<Point>> {
        let at = format!("axis `{}`", axis.name);
        if axis.keys.is_empty() {
            bail!("{at}: keys is empty; allowed: env. keys such as \"env.z_ww\"");
        }
        if let Some(k) = axis.keys.iter().find(|k| !k.starts_with("env.")) {
            bail!("{at}: key {k} is not an environment key; allowed: env. keys");
        }
        let settings: Vec<(f64, Value, bool)> =
            match (axis.values.is_empty(), axis.scale.is_empty()) {
                (false, true) => axis
                    .values
                    .iter()
                    .map(|v| (magnitude(v), v.clone(), false))
                    .collect(),
                (true, false) => axis
                    .scale
                    .iter()
                    .map(|&f| (f, Value::from(f), true))
                    .collect(),
                _ => bail!("{at}: give exactly one of values and scale"),
            };
        let nominal = Config {
            env: self.nominal(),
            ..Config::default()
        };
        let mut points = Vec::new();
        for (index, (x, setting, is_scale)) in settings.into_iter().enumerate() {
            let mut cfg = nominal.clone();
            for key in &axis.keys {
                let value = if is_scale {
                    let base = key_value(&nominal, key)
                        .and_then(|v| v.as_f64())
                        .with_context(|| format!("{at}: {key} has no number to scale"))?;
                    Value::from(base * x)
                } else {
                    setting.clone()
                };
                cfg.set(key, value)
                    .map_err(|e| anyhow::anyhow!("{at}, point {index}: {e}"))?;
            }
            points.push(Point {
                axis: axis.name.clone(),
                index,
                x: axis.x.get(index).copied().unwrap_or(x),
                setting: setting.to_string(),
                env: cfg.env,
            });
        }
        Ok(points)
    }
}

/// A point's place on its axis: a number itself, a vector its norm.
fn magnitude(v: &Value) -> f64 {
    match v {
        Value::Array(items) => items
            .iter()
            .filter_map(Value::as_f64)
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt(),
        other => other.as_f64().unwrap_or(f64::NAN),
    }
}

/// The value of dotted `key` in `cfg`.
fn key_value(cfg: &Config, key: &str) -> Option<Value> {
    let tree = cfg.to_value();
    key.split('.')
        .try_fold(&tree, |v, part| v.get(part))
        .cloned()
}
