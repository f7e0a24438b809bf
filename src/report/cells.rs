//! Cells of an experiment's plan: a variant and the grid values a run was made at, read
//! from what the runner records in each run's `config.json`. Seeds aggregate within a cell.

use std::cmp::Ordering;

use serde_json::Value;

use super::runs::{RunInfo, Units};
use crate::agent::Learner;
use crate::replay::Algorithm;

/// The name of Table 3's column of each actor's return under the SPEC reward (issue 34),
/// which [`readings_note`] points to.
pub const SPEC_RETURN_COLUMN: &str = "return under the SPEC reward";

/// A sentence for the tables that set runs of different reward readings (`env.reward`) side
/// by side, with a leading space to follow a sentence; "" where all runs share one reading. In
/// the runs' own `units` a return is in its own run's reward, so levels, the threshold and
/// comparisons of scores do not carry across readings; under the SPEC reward every run's
/// returns are in one reward, which the sentence says where a run reads it otherwise.
pub fn readings_note<'a>(runs: impl IntoIterator<Item = &'a RunInfo>, units: Units) -> String {
    let readings: Vec<_> = runs
        .into_iter()
        .filter_map(|r| r.config.as_ref().map(|c| c.env.reward))
        .collect();
    if units == Units::Spec {
        if readings.iter().all(|r| r.is_spec()) {
            String::new()
        } else {
            " Every return here is under the SPEC reward (`report.units = \"spec\"`): a run of another reading \
             (`env.reward`) is read in the SPEC-reward returns it records (`train.spec_return`)."
                .to_string()
        }
    } else if readings.iter().all(|r| Some(r) == readings.first()) {
        String::new()
    } else {
        format!(
            " The runs differ in their reward reading (`env.reward`): each return, score and threshold here is in \
             its own run's reward, so cells of different readings do not compare by them; where there is a Table 3, \
             its \"{}\" scores every actor under one reward.",
            SPEC_RETURN_COLUMN
        )
    }
}

/// One grid value, ordered numerically when it is a number.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisValue {
    /// A number (`env.p`, `replay.offset_b`, ...).
    Number(f64),
    /// Anything else, as recorded.
    Text(String),
}

impl AxisValue {
    fn of(v: &Value) -> Self {
        match v.as_f64() {
            Some(x) => AxisValue::Number(x),
            None => AxisValue::Text(v.as_str().map_or_else(|| v.to_string(), str::to_string)),
        }
    }
}

impl std::fmt::Display for AxisValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisValue::Number(x) => write!(f, "{x}"),
            AxisValue::Text(s) => f.write_str(s),
        }
    }
}

impl Eq for AxisValue {}

impl Ord for AxisValue {
    fn cmp(&self, other: &Self) -> Ordering {
        match (self, other) {
            (AxisValue::Number(a), AxisValue::Number(b)) => a.total_cmp(b),
            (AxisValue::Number(_), AxisValue::Text(_)) => Ordering::Less,
            (AxisValue::Text(_), AxisValue::Number(_)) => Ordering::Greater,
            (AxisValue::Text(a), AxisValue::Text(b)) => a.cmp(b),
        }
    }
}

impl PartialOrd for AxisValue {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Where a run sits in the plan besides its algorithm and p (the paper's two axes, which
/// every table and figure shows anyway): its variant and its other grid values.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Default)]
pub struct Setting {
    /// The variant's name, if the spec has variants.
    pub variant: Option<String>,
    /// The other grid axes, by key, in the spec's order.
    pub axes: Vec<(String, AxisValue)>,
}

impl Setting {
    /// The setting of run `r`.
    pub fn of(r: &RunInfo) -> Self {
        Self {
            variant: r.variant.clone(),
            axes: r
                .cell
                .iter()
                .filter(|(k, _)| k != "algorithm" && k != "env.p")
                .map(|(k, v)| (k.clone(), AxisValue::of(v)))
                .collect(),
        }
    }

    /// Whether this setting is the one `KEY=VALUE` names (`variant=NAME` or a grid axis; a
    /// number matches numerically).
    pub fn is(&self, reference: &str) -> bool {
        let Some((key, value)) = reference.split_once('=') else {
            return false;
        };
        let (key, value) = (key.trim(), value.trim().trim_matches('"'));
        if key == "variant" {
            return self.variant.as_deref() == Some(value);
        }
        self.axes.iter().any(|(k, v)| {
            k == key
                && match (v, value.parse::<f64>()) {
                    (AxisValue::Number(x), Ok(y)) => *x == y,
                    (AxisValue::Text(t), _) => t == value,
                    _ => false,
                }
        })
    }

    /// Whether the two settings agree on everything but the key `reference` names (`variant`
    /// or a grid axis): a comparison with the reference changes that alone.
    pub fn same_apart_from(&self, other: &Setting, reference: &str) -> bool {
        let key = reference.split_once('=').map_or("", |(k, _)| k.trim());
        let rest = |s: &Setting| {
            s.axes
                .iter()
                .filter(|(k, _)| k != key)
                .cloned()
                .collect::<Vec<_>>()
        };
        (key == "variant" || self.variant == other.variant) && rest(self) == rest(other)
    }

    /// `offset_b=0.000001 [variant]`, or empty for the plain paper cell.
    pub fn label(&self) -> String {
        let mut parts: Vec<String> = self
            .axes
            .iter()
            .map(|(k, v)| format!("{}={v}", k.rsplit('.').next().unwrap_or(k)))
            .collect();
        if let Some(v) = &self.variant {
            parts.push(format!("[{v}]"));
        }
        parts.join(" ")
    }
}

/// A cell: a setting, an algorithm and a p.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct CellKey {
    /// Variant and other grid values.
    pub setting: Setting,
    /// Index in [`Algorithm::ALL`] (the paper's order).
    algorithm: usize,
    /// p, ordered.
    pub p: AxisValue,
    /// The cell's runs learn with TD3's mechanics (`agent.learner = "td3"`): the algorithm
    /// names only their sampler.
    td3: bool,
}

impl CellKey {
    /// The cell of run `r` (None without a readable config).
    pub fn of(r: &RunInfo) -> Option<Self> {
        let c = r.config.as_ref()?;
        Some(Self {
            setting: Setting::of(r),
            algorithm: Algorithm::ALL.iter().position(|a| *a == c.algorithm)?,
            p: AxisValue::Number(c.env.p),
            td3: Learner::is_td3(&c.agent),
        })
    }

    /// Whether the cell's runs learn with TD3's mechanics (else with the paper's learner).
    pub fn learns_with_td3(&self) -> bool {
        self.td3
    }

    /// The learner's name in a CSV: `td3`, or `ddpg` for the paper's.
    pub fn learner_name(&self) -> &'static str {
        if self.td3 {
            Learner::Td3.name()
        } else {
            Learner::Ddpg.name()
        }
    }

    /// Whether the two cells' runs learn with the same learner (the paper's or TD3).
    pub fn same_learner(&self, other: &CellKey) -> bool {
        self.td3 == other.td3
    }

    /// The algorithm's name in tables: the paper's (`PER DDPG`), or for a TD3 cell the
    /// learner and the sampler (`TD3 + PER`).
    pub fn algorithm_label(&self) -> String {
        if self.td3 {
            format!("TD3 + {}", self.algorithm().sampler_label())
        } else {
            self.algorithm().label().to_string()
        }
    }

    /// The algorithm.
    pub fn algorithm(&self) -> Algorithm {
        Algorithm::ALL[self.algorithm]
    }

    /// `AERDPG offset_b=0.000001 [variant]`.
    pub fn label(&self) -> String {
        let setting = self.setting.label();
        if setting.is_empty() {
            self.algorithm_label()
        } else {
            format!("{} {setting}", self.algorithm_label())
        }
    }
}

/// Every cell of `runs`, in order (setting, algorithm, p), with its members.
pub fn cells(runs: &[RunInfo]) -> Vec<(CellKey, Vec<&RunInfo>)> {
    let mut out: Vec<(CellKey, Vec<&RunInfo>)> = Vec::new();
    for r in runs {
        let Some(key) = CellKey::of(r) else { continue };
        match out.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(r),
            None => out.push((key, vec![r])),
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Cells whose runs differ in more than their seed (an edited spec rerun into the same
/// directory): each with the config keys that differ, for a warning.
pub fn mixed_cells(cells: &[(CellKey, Vec<&RunInfo>)]) -> Vec<(String, Vec<String>)> {
    fn flat(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
        match v {
            Value::Object(m) => m.iter().for_each(|(k, c)| {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flat(&key, c, out)
            }),
            other => out.push((prefix.to_string(), other.clone())),
        }
    }
    let mut out = Vec::new();
    for (key, members) in cells {
        let configs: Vec<Vec<(String, Value)>> = members
            .iter()
            .filter_map(|r| r.config.as_ref())
            .map(|c| {
                let mut v = Vec::new();
                flat("", &c.recorded(), &mut v);
                v.retain(|(k, _)| k != "seed");
                v
            })
            .collect();
        let Some(first) = configs.first() else {
            continue;
        };
        let mut differing: Vec<String> = configs
            .iter()
            .flat_map(|c| {
                c.iter()
                    .filter(|kv| !first.contains(kv))
                    .map(|(k, _)| k.clone())
                    .collect::<Vec<_>>()
            })
            .collect();
        differing.sort();
        differing.dedup();
        if !differing.is_empty() {
            out.push((format!("{} p={}", key.label(), key.p), differing));
        }
    }
    out
}

/// The grid axes (besides algorithm and p) whose value differs between cells, and whether
/// the cells have variants: the columns a table needs.
pub fn varying_axes(keys: &[&CellKey]) -> (Vec<String>, bool) {
    let mut names: Vec<String> = Vec::new();
    for k in keys {
        for (name, _) in &k.setting.axes {
            if !names.contains(name) {
                names.push(name.clone());
            }
        }
    }
    let value = |k: &CellKey, name: &str| {
        k.setting
            .axes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.clone())
    };
    names.retain(|name| {
        let first = keys.first().and_then(|k| value(k, name));
        keys.iter().any(|k| value(k, name) != first)
    });
    let variants = keys.iter().any(|k| k.setting.variant.is_some());
    (names, variants)
}

/// The value of grid axis `name` in cell `key`, for a table column.
pub fn axis_value(key: &CellKey, name: &str) -> String {
    key.setting
        .axes
        .iter()
        .find(|(n, _)| n == name)
        .map_or("-".into(), |(_, v)| v.to_string())
}

/// The cell of `algorithm` at `p` with the paper's setting (no variant, no other grid value),
/// as its runs give it.
#[cfg(test)]
pub(crate) fn paper_cell(algorithm: Algorithm, p: f64) -> CellKey {
    let config = crate::config::Config {
        algorithm,
        env: crate::env::EnvConfig {
            p,
            ..Default::default()
        },
        ..Default::default()
    };
    let run = RunInfo {
        id: String::new(),
        dir: Default::default(),
        state: crate::experiment::RunState::Done,
        config: Some(config),
        variant: None,
        cell: Vec::new(),
    };
    CellKey::of(&run).expect("a config")
}
