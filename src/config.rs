//! The fully resolved configuration of one run, and `KEY=VALUE` overrides on it.
//!
//! Every constant of SPEC §1-§2 is a field here; the defaults are the SPEC table. A dotted
//! key (`env.sigma_obs`, `replay.alpha.shape`) addresses one field.

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::agent::AgentConfig;
use crate::env::{EnvConfig, Pd};
use crate::replay::{Algorithm, ReplayConfig};

/// Training-loop settings (SPEC §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Training episodes.
    pub episodes: usize,
    /// Environment steps with uniform random actions before the first update. Unset: when the
    /// replay buffer is full (`replay.capacity` steps; SPEC §2, the paper's Algorithm 1 line 5).
    pub learning_starts: Option<usize>,
    /// Gradient updates per environment step once learning has started.
    pub updates_per_step: usize,
    /// Record the step trajectory of every N-th training episode (and of the last); 0: none.
    pub trajectory_every: usize,
    /// Price every sampled transition's reward at the current episode's kappa, from the reward
    /// terms stored with it, instead of keeping the reward of the kappa it was collected at.
    /// Not in the paper; off by default.
    pub relabel_kappa: bool,
    /// Write a checkpoint every N training episodes (and after the last), from which a
    /// stopped or killed run resumes bit-identically; 0: only after the last.
    pub checkpoint_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            episodes: 2000,
            learning_starts: None,
            updates_per_step: 1,
            trajectory_every: 100,
            relabel_kappa: false,
            checkpoint_every: 100,
        }
    }
}

/// Evaluation settings (SPEC §3, Tables 3 and 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Evaluation episodes of a trained actor (and of the PD row).
    pub episodes: usize,
    /// Target-motion probabilities of the evaluations after training.
    pub p: Vec<f64>,
    /// Settling band as a fraction of the initial offset.
    pub settling_band: f64,
    /// Samples at the end over which the steady-state error is averaged.
    pub steady_state_samples: usize,
    /// First sample of the Table 4 window.
    pub window_from: usize,
    /// Last sample (inclusive) of the Table 4 window.
    pub window_to: usize,
    /// The PD controller's gains.
    pub pd: Pd,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            episodes: 100,
            p: vec![0.0, 0.25, 0.5],
            settling_band: 0.02,
            steady_state_samples: 50,
            window_from: 50,
            window_to: 200,
            pd: Pd::default(),
        }
    }
}

/// Keys added after run ids were first made, with the default that reproduces what every run
/// did before they existed. At that default a key is left out of the recorded config (and so
/// of the run id): an old run keeps its id and its `config.json` bytes, and a sweep resumes
/// over it.
const KEYS_ADDED_LATER: &[(&str, &str, OldDefault)] = &[
    ("agent", "twin_critics", || Value::Bool(false)),
    ("train", "relabel_kappa", || Value::Bool(false)),
];

/// The value of a key added later that reproduces what runs did before it existed.
type OldDefault = fn() -> Value;

/// Keys that change how a run is kept, never what it computes: left out of the recorded
/// config and the run id whatever their value, so that changing them resumes the same run.
const KEYS_OF_BOOKKEEPING: &[(&str, &str)] = &[("train", "checkpoint_every")];

/// One run: algorithm, seed and every constant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Which replay sampler the learner uses.
    pub algorithm: Algorithm,
    /// The run's seed; every random stream derives from it.
    pub seed: u64,
    /// The environment.
    pub env: EnvConfig,
    /// The learner.
    pub agent: AgentConfig,
    /// The replay storage and samplers.
    pub replay: ReplayConfig,
    /// The training loop.
    pub train: TrainConfig,
    /// Evaluation after training.
    pub eval: EvalConfig,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::Ddpg,
            seed: 0,
            env: EnvConfig::default(),
            agent: AgentConfig::default(),
            replay: ReplayConfig::default(),
            train: TrainConfig::default(),
            eval: EvalConfig::default(),
        }
    }
}

/// A bad key or value, with what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct ConfigError {
    /// The dotted key.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl ConfigError {
    fn new(key: &str, message: impl Into<String>) -> Self {
        Self {
            key: key.to_string(),
            message: message.into(),
        }
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "a boolean (true or false)",
        Value::Number(n) if n.is_f64() => "a number",
        Value::Number(_) => "an integer",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "a table",
    }
}

/// Parses an override's text as a TOML value (`0.5`, `true`, `[1, 2]`, `"x"`); a bare word
/// that is no TOML value is taken as a string (`--set algorithm=aerdpg`).
pub fn parse_value(text: &str) -> Value {
    #[derive(Deserialize)]
    struct Holder {
        v: toml::Value,
    }
    match toml::from_str::<Holder>(&format!("v = {text}")) {
        Ok(h) => serde_json::to_value(h.v).unwrap_or(Value::String(text.to_string())),
        Err(_) => Value::String(text.to_string()),
    }
}

impl Config {
    /// The PD controller of the evaluations, differentiating at this environment's step.
    pub fn pd(&self) -> Pd {
        Pd {
            dt: self.env.dt,
            ..self.eval.pd
        }
    }

    /// Environment steps before the first update: `train.learning_starts`, or the replay
    /// capacity when it is unset.
    pub fn learning_starts(&self) -> usize {
        self.train.learning_starts.unwrap_or(self.replay.capacity)
    }

    /// Learner updates a whole run makes.
    pub fn total_updates(&self) -> usize {
        (self.train.episodes * self.env.steps_per_episode).saturating_sub(self.learning_starts())
            * self.train.updates_per_step
    }

    /// The config as a JSON tree (keys in declaration order).
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("a config always serialises")
    }

    /// The config as a run records it (`config.json`, the MCAP metadata) and as its id
    /// hashes it: every key but those added later that are at their old default. Reading it
    /// back gives the same config.
    pub fn recorded(&self) -> Value {
        let mut tree = self.to_value();
        for &(table, key, default) in KEYS_ADDED_LATER {
            if let Some(Value::Object(section)) = tree.get_mut(table) {
                if section.get(key) == Some(&default()) {
                    section.remove(key);
                }
            }
        }
        for &(table, key) in KEYS_OF_BOOKKEEPING {
            if let Some(Value::Object(section)) = tree.get_mut(table) {
                section.remove(key);
            }
        }
        tree
    }

    /// Every dotted key that [`set`](Self::set) accepts.
    pub fn keys() -> Vec<String> {
        fn walk(prefix: &str, v: &Value, out: &mut Vec<String>) {
            match v {
                Value::Object(map) => {
                    for (k, child) in map {
                        let key = if prefix.is_empty() {
                            k.clone()
                        } else {
                            format!("{prefix}.{k}")
                        };
                        walk(&key, child, out);
                    }
                }
                _ => out.push(prefix.to_string()),
            }
        }
        let mut out = Vec::new();
        walk("", &Config::default().to_value(), &mut out);
        out
    }

    /// Sets the field at dotted `key` to `value`, then re-validates the whole config.
    pub fn set(&mut self, key: &str, value: Value) -> Result<(), ConfigError> {
        let mut tree = self.to_value();
        set_in(&mut tree, key, value)?;
        let cfg: Config =
            serde_json::from_value(tree).map_err(|e| ConfigError::new(key, e.to_string()))?;
        cfg.validate()?;
        *self = cfg;
        Ok(())
    }

    /// Applies `KEY=VALUE` overrides in order.
    pub fn apply_overrides(&mut self, overrides: &[String]) -> Result<(), ConfigError> {
        for item in overrides {
            let (key, value) = item.split_once('=').ok_or_else(|| {
                ConfigError::new(
                    item,
                    "an override is KEY=VALUE, for example env.sigma_obs=0",
                )
            })?;
            self.set(key.trim(), parse_value(value.trim()))?;
        }
        Ok(())
    }

    /// Range checks that types alone do not express.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |ok: bool, key: &str, allowed: &str| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::new(key, allowed))
            }
        };
        let e = &self.env;
        check(
            (0.0..=1.0).contains(&e.p),
            "env.p",
            &format!("is {}, allowed: a probability in [0, 1]", e.p),
        )?;
        check(e.dt > 0.0, "env.dt", "must be positive")?;
        check(
            e.steps_per_episode > 0,
            "env.steps_per_episode",
            "must be at least 1",
        )?;
        check(
            e.effective_mass() > 0.0,
            "env.mass",
            "mass - z_wdot must be positive",
        )?;
        check(e.sigma_obs >= 0.0, "env.sigma_obs", "must be >= 0")?;
        check(
            e.target_speed_max >= 0.0,
            "env.target_speed_max",
            "must be >= 0",
        )?;
        check(
            e.start_radius_min >= 0.0 && e.start_radius_min <= e.start_radius_max,
            "env.start_radius_min",
            "allowed: 0 <= start_radius_min <= start_radius_max",
        )?;
        check(
            (0.0..=1.0).contains(&e.kappa_final),
            "env.kappa_final",
            "allowed: [0, 1]",
        )?;
        let a = &self.agent;
        check(a.batch_size > 0, "agent.batch_size", "must be at least 1")?;
        check(
            !a.actor_hidden.is_empty(),
            "agent.actor_hidden",
            "needs at least one hidden layer",
        )?;
        check(
            a.actor_hidden.iter().all(|&w| w > 0),
            "agent.actor_hidden",
            "widths must be positive",
        )?;
        for (k, v) in [
            ("agent.critic_state_hidden", &a.critic_state_hidden),
            ("agent.critic_action_hidden", &a.critic_action_hidden),
            ("agent.critic_joint_hidden", &a.critic_joint_hidden),
        ] {
            check(v.iter().all(|&w| w > 0), k, "widths must be positive")?;
        }
        check(
            (0.0..=1.0).contains(&a.gamma),
            "agent.gamma",
            "allowed: [0, 1]",
        )?;
        check((0.0..=1.0).contains(&a.tau), "agent.tau", "allowed: [0, 1]")?;
        check(
            a.exploration_std >= 0.0,
            "agent.exploration_std",
            "must be >= 0",
        )?;
        for (k, o) in [
            ("agent.actor_optimizer", &a.actor_optimizer),
            ("agent.critic_optimizer", &a.critic_optimizer),
        ] {
            check(o.lr >= 0.0, &format!("{k}.lr"), "must be >= 0")?;
            check(
                (0.0..1.0).contains(&o.beta1),
                &format!("{k}.beta1"),
                "allowed: [0, 1)",
            )?;
            check(
                (0.0..1.0).contains(&o.beta2),
                &format!("{k}.beta2"),
                "allowed: [0, 1)",
            )?;
        }
        let r = &self.replay;
        check(
            r.capacity >= a.batch_size,
            "replay.capacity",
            "must hold at least one batch (agent.batch_size)",
        )?;
        check(r.per_alpha >= 0.0, "replay.per_alpha", "must be >= 0")?;
        check(r.eps >= 0.0, "replay.eps", "must be >= 0")?;
        check(
            r.offset_b >= 0.0,
            "replay.offset_b",
            &format!("is {}, allowed: b >= 0", r.offset_b),
        )?;
        check(
            r.alpha.start >= 0.0 && r.alpha.end >= 0.0,
            "replay.alpha",
            "alpha must stay >= 0",
        )?;
        check(
            r.alpha.time_constant > 0.0,
            "replay.alpha.time_constant",
            "must be positive",
        )?;
        check(
            r.alpha.begin_episode <= r.alpha.end_episode,
            "replay.alpha.begin_episode",
            "allowed: begin_episode <= end_episode",
        )?;
        let t = &self.train;
        check(t.episodes > 0, "train.episodes", "must be at least 1")?;
        let v = &self.eval;
        check(
            v.p.iter().all(|p| (0.0..=1.0).contains(p)),
            "eval.p",
            "probabilities in [0, 1]",
        )?;
        check(
            v.window_from <= v.window_to,
            "eval.window_from",
            "allowed: window_from <= window_to",
        )?;
        Ok(())
    }
}

/// Sets `key` in the JSON tree, refusing unknown keys and values of another kind.
pub fn set_in(tree: &mut Value, key: &str, value: Value) -> Result<(), ConfigError> {
    let mut node = tree;
    let parts: Vec<&str> = key.split('.').collect();
    for (depth, part) in parts.iter().enumerate() {
        let here = parts[..depth].join(".");
        let Value::Object(map) = node else {
            return Err(ConfigError::new(
                key,
                format!("{here} is a value, not a table"),
            ));
        };
        if !map.contains_key(*part) {
            let allowed: Vec<&str> = map.keys().map(String::as_str).collect();
            let within = if here.is_empty() {
                "the top level".to_string()
            } else {
                format!("[{here}]")
            };
            return Err(ConfigError::new(
                key,
                format!(
                    "unknown key `{part}`; allowed keys in {within}: {}",
                    allowed.join(", ")
                ),
            ));
        }
        node = map.get_mut(*part).expect("checked above");
    }
    let compatible = match (&*node, &value) {
        (Value::Number(old), Value::Number(new)) => old.is_f64() || !new.is_f64(),
        (Value::Bool(_), Value::Bool(_)) | (Value::String(_), Value::String(_)) => true,
        (Value::Array(_), Value::Array(_)) => true,
        (Value::Null, _) | (_, Value::Null) => true,
        _ => false,
    };
    if let Value::Object(map) = &*node {
        let keys: Vec<&str> = map.keys().map(String::as_str).collect();
        return Err(ConfigError::new(
            key,
            format!("is a table; set one of its keys: {}", keys.join(", ")),
        ));
    }
    if !compatible {
        return Err(ConfigError::new(
            key,
            format!("expected {}, got {} ({value})", kind(node), kind(&value)),
        ));
    }
    *node = value;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_set_nested_keys_and_reject_bad_ones() {
        let mut c = Config::default();
        c.apply_overrides(&[
            "env.sigma_obs=0".into(),
            "env.include_heave_uw=false".into(),
        ])
        .unwrap();
        assert_eq!(c.env.sigma_obs, 0.0);
        assert!(!c.env.include_heave_uw);
        c.apply_overrides(&["algorithm=aerdpg".into(), "replay.alpha.shape=step".into()])
            .unwrap();
        assert_eq!(c.algorithm, Algorithm::Aerdpg);

        let e = c.apply_overrides(&["env.sigma=1".into()]).unwrap_err();
        assert_eq!(e.key, "env.sigma");
        assert!(e.message.contains("sigma_obs"), "{e}");
        let e = c.apply_overrides(&["env.p=1.5".into()]).unwrap_err();
        assert!(e.message.contains("[0, 1]"), "{e}");
        let e = c
            .apply_overrides(&["env.include_heave_uw=3".into()])
            .unwrap_err();
        assert!(e.message.contains("boolean"), "{e}");
        let e = c.apply_overrides(&["algorithm=sac".into()]).unwrap_err();
        assert!(e.message.contains("per-ddpg"), "{e}");
        let e = c
            .apply_overrides(&["agent.batch_size=1.5".into()])
            .unwrap_err();
        assert!(e.message.contains("integer"), "{e}");
        // A failed override leaves the config as it was.
        assert_eq!(c.env.p, 0.0);
    }

    #[test]
    fn learning_starts_when_the_buffer_is_full_unless_set() {
        // SPEC §2: learning starts once the 100 000-transition buffer is full.
        let mut c = Config::default();
        assert_eq!(c.learning_starts(), 100_000);
        assert_eq!(c.total_updates(), 2000 * 200 - 100_000);
        c.set("replay.capacity", Value::from(5000)).unwrap();
        assert_eq!(
            c.learning_starts(),
            5000,
            "follows the capacity while unset"
        );
        c.set("train.learning_starts", Value::from(1000)).unwrap();
        assert_eq!(c.learning_starts(), 1000);
        assert_eq!(c.to_value()["train"]["learning_starts"], Value::from(1000));
    }

    #[test]
    fn every_key_round_trips() {
        let keys = Config::keys();
        assert!(keys.contains(&"replay.alpha.time_constant".to_string()));
        assert!(keys.contains(&"env.eval_start".to_string()));
        let mut c = Config::default();
        for k in keys {
            let mut v = c.to_value();
            for part in k.split('.') {
                v = v[part].clone();
            }
            c.set(&k, v).unwrap_or_else(|e| panic!("{k}: {e}"));
        }
        assert_eq!(c, Config::default());
    }
}
