//! The fully resolved configuration of one run, and `KEY=VALUE` overrides on it.
//!
//! Every constant of SPEC §1-§2 is a field here; the defaults are the SPEC table. A dotted
//! key (`env.sigma_obs`, `replay.alpha.shape`) addresses one field.

mod error;
mod keys;

use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use crate::train::{EvalConfig, TrainConfig};
pub(crate) use error::check;
pub use error::ConfigError;
pub use keys::{learners_first, parse_setting, parse_value, set_in};

use crate::agent::{AgentConfig, CriticLoss, LossKind};
use crate::env::{EnvConfig, Pd};
use crate::replay::{Algorithm, ReplayConfig};

/// Keys added after run ids were first made, with the default that reproduces what every run
/// did before they existed. At that default a key is left out of the recorded config (and so
/// of the run id): an old run keeps its id and its `config.json` bytes, and a sweep resumes
/// over it.
const KEYS_ADDED_LATER: &[(&str, &str, OldDefault)] = &[
    ("agent", "twin_critics", || Value::Bool(false)),
    ("train", "relabel_kappa", || Value::Bool(false)),
    ("train", "spec_return", || Value::Bool(false)),
    ("agent", "precision", || Value::from("f32")),
    ("agent", "target_noise", || Value::from(0.0)),
    ("agent", "target_noise_clip", || Value::from(0.5)),
    ("agent", "policy_delay", || Value::from(1)),
    ("agent", "twin_td_error", || Value::from("first")),
    ("replay", "lap_alpha", || Value::from(0.4)),
    ("replay", "lap_min_priority", || Value::from(0.01)),
    ("agent", "critic_loss", || Value::Null),
    ("env", "current", || serde_json::json!([0.0, 0.0])),
    ("env", "current_sigma", || Value::from(0.0)),
    ("env", "current_time_constant", || Value::from(30.0)),
    (
        "env",
        "reward",
        || serde_json::json!({"position": "squared", "speed": "norm", "action": "squared"}),
    ),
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

/// Fields every run's config records (so they are part of its id) that are not settings:
/// the PD's step is always the environment's.
const RECORDED_NOT_SET: [&str; 1] = ["eval.pd.dt"];

impl Config {
    /// The PD controller of the evaluations, differentiating at this environment's step.
    pub fn pd(&self) -> Pd {
        Pd {
            dt: self.env.dt,
            ..self.eval.pd
        }
    }

    /// The critic's loss the spec names, or the algorithm's own: MSE for DDPG, PER-DDPG and
    /// AERDPG, Huber for LAP (whose sampling and loss Fujimoto et al. 2020 pair).
    pub fn critic_loss_kind(&self) -> LossKind {
        let own = match self.algorithm {
            Algorithm::Lap => LossKind::Huber,
            Algorithm::Ddpg | Algorithm::PerDdpg | Algorithm::Aerdpg => LossKind::Mse,
        };
        self.agent.critic_loss.unwrap_or(own)
    }

    /// The critic's loss with its constants: Huber's threshold and PAL's m are
    /// `replay.lap_min_priority`, PAL's alpha `replay.lap_alpha` (SPEC §4).
    pub fn critic_loss(&self) -> CriticLoss {
        let threshold = self.replay.lap_min_priority;
        match self.critic_loss_kind() {
            LossKind::Mse => CriticLoss::Squared,
            LossKind::Huber => CriticLoss::Huber { threshold },
            LossKind::Pal => CriticLoss::Pal {
                threshold,
                alpha: self.replay.lap_alpha,
            },
        }
    }

    /// Environment steps before the first update: `train.learning_starts`, or the replay
    /// capacity when it is unset.
    pub fn learning_starts(&self) -> usize {
        self.train.learning_starts.unwrap_or(self.replay.capacity)
    }

    /// Learner updates a whole run makes.
    pub fn total_updates(&self) -> usize {
        self.updates_before(self.train.episodes)
    }

    /// Learner updates made before 0-based training episode `episode` starts.
    pub fn updates_before(&self, episode: usize) -> usize {
        (episode * self.env.steps_per_episode).saturating_sub(self.learning_starts())
            * self.train.updates_per_step
    }

    /// The config as a JSON tree (keys in declaration order).
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("a config always serialises")
    }

    /// The config as a run records it (`config.json`, the MCAP metadata) and as its id
    /// hashes it: every key but those added later that are at their old default and the
    /// bookkeeping keys. Reading it back gives a config that computes the same run.
    pub fn recorded(&self) -> Value {
        let mut canonical = self.clone();
        // A loss named as the algorithm's own is the run that leaves it unset.
        canonical.agent.critic_loss = self.agent.critic_loss.filter(|_| {
            let mut own = self.clone();
            own.agent.critic_loss = None;
            own.critic_loss_kind() != self.critic_loss_kind()
        });
        let mut tree = canonical.to_value();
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
        out.retain(|k| !RECORDED_NOT_SET.contains(&k.as_str()));
        out
    }

    /// Sets the field at dotted `key` to `value`, then validates the whole config.
    pub fn set(&mut self, key: &str, value: Value) -> Result<(), ConfigError> {
        self.set_all(&[(key.to_string(), value)])
    }

    /// Sets every (key, value), in any order, then validates the resolved config once: a
    /// failed call leaves the config as it was.
    pub fn set_all(&mut self, settings: &[(String, Value)]) -> Result<(), ConfigError> {
        let mut tree = self.to_value();
        for (key, value) in learners_first(settings, |(k, _)| k) {
            if RECORDED_NOT_SET.contains(&key.as_str()) {
                return Err(ConfigError::new(
                    key,
                    "is recorded with every run, not a setting: the PD differentiates over one \
                     environment step (set env.dt)",
                ));
            }
            set_in(&mut tree, key, value.clone())?;
        }
        let cfg: Config = serde_json::from_value(tree).map_err(|e| {
            // Name the setting that no config accepts (`algorithm=sac`).
            let culprit = settings.iter().find(|(key, value)| {
                let mut one = self.to_value();
                set_in(&mut one, key, value.clone()).is_ok()
                    && serde_json::from_value::<Config>(one).is_err()
            });
            match culprit {
                Some((key, value)) => {
                    let mut one = self.to_value();
                    let _ = set_in(&mut one, key, value.clone());
                    let why = serde_json::from_value::<Config>(one)
                        .err()
                        .map(|e| e.to_string());
                    ConfigError::new(key, why.unwrap_or_default())
                }
                None => ConfigError::new("", e.to_string()),
            }
        })?;
        cfg.validate()?;
        *self = cfg;
        Ok(())
    }

    /// Applies `KEY=VALUE` overrides (their order does not matter), then validates once.
    pub fn apply_overrides(&mut self, overrides: &[String]) -> Result<(), ConfigError> {
        let settings = overrides
            .iter()
            .map(|item| {
                let (key, value) = item.split_once('=').ok_or_else(|| {
                    ConfigError::new(
                        item,
                        "an override is KEY=VALUE, for example env.sigma_obs=0",
                    )
                })?;
                let key = key.trim();
                Ok((key.to_string(), parse_setting(key, value.trim())?))
            })
            .collect::<Result<Vec<_>, ConfigError>>()?;
        self.set_all(&settings)
    }

    /// Range checks that types alone do not express: each part checks its own fields, then
    /// what ties parts together.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.env.validate()?;
        self.agent.validate()?;
        self.replay.validate()?;
        self.train.validate()?;
        self.eval.validate()?;
        check(
            self.replay.capacity >= self.agent.batch_size,
            "replay.capacity",
            &format!(
                "is {}, must hold at least one batch (agent.batch_size = {})",
                self.replay.capacity, self.agent.batch_size
            ),
        )?;
        check(
            !(self.train.spec_return && self.env.reward.is_spec()),
            "train.spec_return",
            "is true under SPEC §1's reward (env.reward at its default), whose return already is \
             the SPEC return; allowed: true only with another env.reward reading",
        )?;
        let pd_dt = self.eval.pd.dt;
        check(
            pd_dt == Pd::default().dt || pd_dt == self.env.dt,
            "eval.pd.dt",
            "the PD differentiates over one environment step: set env.dt instead",
        )
    }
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

    /// Values of the kind of `v` other than `v`, for the round-trip test.
    fn others(v: &Value) -> Vec<Value> {
        match v {
            Value::Bool(b) => vec![Value::Bool(!b)],
            Value::Number(n) if n.is_u64() => {
                let n = n.as_u64().unwrap();
                vec![Value::from(n + 1), Value::from(n.saturating_sub(1))]
            }
            Value::Number(n) => {
                let x = n.as_f64().unwrap();
                [x * 0.5, x * 1.5, x + 0.25, x - 0.25, 0.5]
                    .into_iter()
                    .filter(|y| *y != x)
                    .map(Value::from)
                    .collect()
            }
            Value::String(s) => [
                "ddpg",
                "aerdpg",
                "step",
                "linear",
                "exponential",
                "train",
                "test",
                "bf16",
                "norm",
                "squared",
                "larger",
            ]
            .into_iter()
            .filter(|o| o != s)
            .map(Value::from)
            .collect(),
            Value::Array(items) if items.iter().all(Value::is_u64) => {
                vec![Value::from(vec![128usize]), Value::from(vec![64usize, 32])]
            }
            Value::Array(_) => vec![Value::from(vec![0.5]), Value::from(vec![0.0, 1.0])],
            // (a count, or a loss name for `agent.critic_loss`)
            Value::Null => vec![Value::from(1000), Value::from("huber")],
            Value::Object(_) => vec![],
        }
    }

    fn value_at(c: &Config, key: &str) -> Value {
        key.split('.').fold(c.to_value(), |v, part| v[part].clone())
    }

    #[test]
    fn every_key_can_be_set_to_another_value_and_reads_back() {
        let keys = Config::keys();
        assert!(keys.contains(&"replay.alpha.time_constant".to_string()));
        assert!(keys.contains(&"env.eval_start".to_string()));
        assert!(
            !keys.contains(&"eval.pd.dt".to_string()),
            "a recorded constant"
        );
        // Keys valid only beside another's value: that value first.
        let needs = |k: &str| match k {
            "train.spec_return" => Some(("env.reward.position", Value::from("norm"))),
            _ => None,
        };
        for k in keys {
            let mut base = Config::default();
            if let Some((key, value)) = needs(&k) {
                base.set(key, value).unwrap();
            }
            let mut c = base.clone();
            let old = value_at(&c, &k);
            // The first other value the config accepts (some keys have narrow ranges).
            let new = others(&old)
                .into_iter()
                .find(|v| c.clone().set(&k, v.clone()).is_ok())
                .unwrap_or_else(|| panic!("{k}: no other value of {old} is accepted"));
            c.set(&k, new.clone()).unwrap();
            let got = value_at(&c, &k);
            let same = match (got.as_f64(), new.as_f64()) {
                (Some(a), Some(b)) => a == b,
                _ => got == new,
            };
            assert!(same, "{k}: set {new}, read back {got}");
            assert_ne!(c, base, "{k}: setting {new} changed nothing");
            c.set(&k, old).unwrap();
            assert_eq!(c, base, "{k}: setting it back");
        }
    }

    #[test]
    fn every_key_added_later_is_left_out_at_todays_default() {
        // A recorded config without such a key reads back with today's default, so that must
        // be the value that reproduces what runs did before the key existed.
        let tree = Config::default().to_value();
        for &(table, key, old) in KEYS_ADDED_LATER {
            assert_eq!(tree[table][key], old(), "{table}.{key}");
            assert!(
                Config::default().recorded()[table].get(key).is_none(),
                "{table}.{key}"
            );
        }
        let back: Config = serde_json::from_value(Config::default().recorded()).unwrap();
        assert_eq!(back, Config::default());
    }

    #[test]
    fn the_order_of_overrides_does_not_matter() {
        // Each alone is invalid against the other's default (capacity 32 < batch 64); together,
        // in either order, they are valid.
        let a = "replay.capacity=32".to_string();
        let b = "agent.batch_size=16".to_string();
        let mut x = Config::default();
        x.apply_overrides(&[a.clone(), b.clone()]).unwrap();
        let mut y = Config::default();
        y.apply_overrides(&[b, a.clone()]).unwrap();
        assert_eq!(x, y);
        assert_eq!((x.replay.capacity, x.agent.batch_size), (32, 16));
        let e = Config::default().apply_overrides(&[a]).unwrap_err();
        assert_eq!(e.key, "replay.capacity", "{e}");
    }

    #[test]
    fn the_pd_step_is_the_environment_step() {
        let mut c = Config::default();
        c.set("env.dt", Value::from(0.05)).unwrap();
        assert_eq!(c.pd().dt, 0.05);
        let e = c.set("eval.pd.dt", Value::from(0.2)).unwrap_err();
        assert_eq!(e.key, "eval.pd.dt", "{e}");
        assert!(e.message.contains("env.dt"), "{e}");
    }
}
