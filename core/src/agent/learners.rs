//! Named learners: the `agent.` keys that together make the paper's DDPG, the concat-critic
//! DDPG or TD3, chosen by one setting, `agent.learner = "td3"`.
//!
//! A name stands for its keys and is not itself recorded: a run's config (and so its id)
//! holds the keys, as if they had been written out. A run of `agent.learner =
//! "concat-critic-ddpg"` is therefore the very run that the three critic keys give.

use serde_json::{json, Value};

use super::{AgentConfig, TwinTdError};

/// The setting that names a learner.
pub const LEARNER_KEY: &str = "agent.learner";

/// The keys a learner sets (every learner sets all of them, so that naming one undoes
/// another set earlier, as in a spec that extends another).
const LEARNER_FIELDS: [&str; 8] = [
    "critic_state_hidden",
    "critic_action_hidden",
    "critic_joint_hidden",
    "twin_critics",
    "target_noise",
    "target_noise_clip",
    "policy_delay",
    "twin_td_error",
];

/// A named learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, strum::IntoStaticStr, strum::EnumString)]
#[strum(serialize_all = "kebab-case")]
pub enum Learner {
    /// The paper's DDPG (SPEC §2): a critic whose state and action branches (256 each) meet
    /// in one joint layer of 256; one critic, no target smoothing, the actor on every update.
    Ddpg,
    /// DDPG with the critic of SB3, CleanRL and TD3, concat(s, a) -> 256 -> 256 -> 1
    /// (`results/ddpg-collapse/`: it does not collapse where the paper's critic does).
    ConcatCriticDdpg,
    /// TD3 (Fujimoto, van Hoof and Meger 2018, as in sfujim/TD3 and LAP-PAL): twin concat
    /// critics with TD targets from the smaller target value, target policy smoothing
    /// (noise std 0.2 clipped to +-0.5 on the normalised target action), the actor and the
    /// targets updated on every second critic update, and per sample the larger of the two
    /// critics' |delta| for the replay's priorities. Every other constant stays the SPEC's
    /// (learning rates, batch, tau, gamma, exploration, learning start, reward scale).
    Td3,
}

impl Learner {
    /// Every named learner.
    pub const ALL: [Learner; 3] = [Learner::Ddpg, Learner::ConcatCriticDdpg, Learner::Td3];

    /// The spec spelling.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// Whether `agent` learns with TD3's mechanics (twin critics, target smoothing and a
    /// policy delay), whatever its critics' widths.
    pub fn is_td3(agent: &AgentConfig) -> bool {
        agent.twin_critics && agent.target_noise > 0.0 && agent.policy_delay > 1
    }

    /// The learner of spec spelling `name`.
    pub fn parse(name: &str) -> Option<Self> {
        name.parse().ok()
    }

    /// This learner's value of each of [`LEARNER_FIELDS`], as they appear in an agent
    /// config's tree: the SPEC's where the learner does not change it.
    fn fields(self) -> Vec<(&'static str, Value)> {
        let spec =
            serde_json::to_value(AgentConfig::default()).expect("an agent config serialises");
        let concat = [
            ("critic_state_hidden", json!([])),
            ("critic_action_hidden", json!([])),
            ("critic_joint_hidden", json!([256, 256])),
        ];
        let td3 = [
            ("twin_critics", json!(true)),
            ("target_noise", json!(0.2)),
            ("target_noise_clip", json!(0.5)),
            ("policy_delay", json!(2)),
            ("twin_td_error", json!(TwinTdError::Larger)),
        ];
        let changed: Vec<(&str, Value)> = match self {
            Learner::Ddpg => vec![],
            Learner::ConcatCriticDdpg => concat.to_vec(),
            Learner::Td3 => concat.into_iter().chain(td3).collect(),
        };
        LEARNER_FIELDS
            .iter()
            .map(|&f| {
                let value = changed.iter().find(|(k, _)| *k == f).map(|(_, v)| v);
                (f, value.unwrap_or(&spec[f]).clone())
            })
            .collect()
    }

    /// Sets this learner's keys in `agent`, leaving every other key as it is.
    pub fn apply(self, agent: &mut AgentConfig) {
        let mut tree = serde_json::to_value(&*agent).expect("an agent config serialises");
        for (field, value) in self.fields() {
            tree[field] = value;
        }
        *agent = serde_json::from_value(tree).expect("a learner's fields fit an agent config");
    }

    /// This learner's keys as dotted settings (`agent.policy_delay` = 2, ...).
    pub fn settings(self) -> Vec<(String, Value)> {
        (self.fields().into_iter())
            .map(|(f, v)| (format!("agent.{f}"), v))
            .collect()
    }

    /// The learner that `value` (a spec or `--set` value of [`LEARNER_KEY`]) names, or what
    /// is allowed.
    pub fn from_setting(value: &Value) -> Result<Self, String> {
        let allowed = Self::ALL.map(Self::name).join(", ");
        match value {
            Value::String(name) => Self::parse(name)
                .ok_or_else(|| format!("unknown learner `{name}`; allowed: {allowed}")),
            other => Err(format!(
                "expected a learner's name ({allowed}), got {other}"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_learner_sets_every_learner_field_and_nothing_else() {
        let defaults = serde_json::to_value(AgentConfig::default()).unwrap();
        for learner in Learner::ALL {
            let keys: Vec<String> = learner.settings().into_iter().map(|(k, _)| k).collect();
            let want: Vec<String> = LEARNER_FIELDS
                .iter()
                .map(|f| format!("agent.{f}"))
                .collect();
            assert_eq!(keys, want);
            let mut agent = AgentConfig {
                actor_hidden: vec![7],
                ..AgentConfig::default()
            };
            learner.apply(&mut agent);
            let tree = serde_json::to_value(&agent).unwrap();
            for (k, v) in tree.as_object().unwrap() {
                if !LEARNER_FIELDS.contains(&k.as_str()) && k != "actor_hidden" {
                    assert_eq!(v, &defaults[k], "{} changed {k}", learner.name());
                }
            }
            assert_eq!(agent.actor_hidden, vec![7], "{}", learner.name());
        }
    }

    #[test]
    fn ddpg_is_the_spec_learner_and_td3_its_three_changes_on_a_concat_critic() {
        let mut a = AgentConfig {
            twin_critics: true,
            policy_delay: 3,
            ..AgentConfig::default()
        };
        Learner::Ddpg.apply(&mut a);
        assert_eq!(a, AgentConfig::default());
        Learner::Td3.apply(&mut a);
        assert!(a.twin_critics && a.policy_delay == 2);
        assert_eq!((a.target_noise, a.target_noise_clip), (0.2, 0.5));
        assert!(a.critic_state_hidden.is_empty() && a.critic_action_hidden.is_empty());
        assert_eq!(a.critic_joint_hidden, vec![256, 256]);
        assert_eq!(a.twin_td_error, TwinTdError::Larger);
        assert!(Learner::from_setting(&Value::from("sac"))
            .unwrap_err()
            .contains("ddpg, concat-critic-ddpg, td3"));
    }
}
