//! What a run's allocations add up to, from its config alone, so that a setting no machine
//! can hold (`replay.capacity=1e11`) is refused before anything is allocated.
//!
//! An estimate from above of the large buffers (the replay ring and its priorities, the
//! networks with their targets, gradients and Adam moments, one minibatch's activations, one
//! episode's trajectory) plus the checkpoint, which holds a second copy of the training state
//! while it is written. Everything is in u128, so no setting overflows it.

use crate::config::Config;
use crate::env::{ACTION_DIM, STATE_DIM};
use crate::replay::Algorithm;

/// Bytes of f32 values, parameters and activations alike.
const F32: u128 = 4;
/// Copies of each network parameter: online, target, gradient, Adam's two moments, and bf16
/// packs and scratch (rounded up).
const COPIES_PER_PARAMETER: u128 = 8;
/// Per unit of a layer and row of the minibatch: forward activations and backward deltas of
/// the actor and critic passes of one update (rounded up).
const ACTIVATIONS_PER_UNIT: u128 = 8;
/// A recorded trajectory step (`StepRecord`: 14 f64 and an index, rounded up).
const STEP_RECORD_BYTES: u128 = 128;

/// One part of a run's memory and the setting that scales it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Part {
    /// The config key that scales this part (the one to change).
    pub key: &'static str,
    /// Bytes.
    pub bytes: u128,
}

/// Parameters of a chain of dense layers `widths[0] -> widths[1] -> ...`.
fn dense_params(widths: &[u128]) -> u128 {
    widths
        .windows(2)
        .map(|w| w[0].saturating_mul(w[1]).saturating_add(w[1]))
        .fold(0, u128::saturating_add)
}

fn widths(input: usize, hidden: &[usize], output: Option<usize>) -> Vec<u128> {
    std::iter::once(input)
        .chain(hidden.iter().copied())
        .chain(output)
        .map(|w| w as u128)
        .collect()
}

/// The large allocations of a run of `cfg`, one part per scaling setting.
pub fn parts(cfg: &Config) -> [Part; 4] {
    let cap = cfg.replay.capacity as u128;
    let a = &cfg.agent;
    // The ring: s, a, r, s' in f32; the reward terms of every slot with relabelling.
    let mut replay = cap * F32 * (2 * STATE_DIM + ACTION_DIM + 1) as u128;
    if cfg.train.relabel_kappa {
        replay += cap * 3 * 8;
    }
    // The sum tree (2 x the next power of two of f64) and the raw priorities (f64 each),
    // with AERDPG's powers of them when alpha changes.
    let priorities = 2 * cap.max(1).next_power_of_two() * 8 + cap * 8;
    replay += match cfg.algorithm {
        Algorithm::Ddpg => 0,
        Algorithm::PerDdpg | Algorithm::Lap => priorities,
        Algorithm::Aerdpg => priorities + cap * 8,
    };
    // The checkpoint serialises the whole training state once more.
    let replay = 2 * replay;

    let actor = widths(STATE_DIM, &a.actor_hidden, Some(ACTION_DIM));
    let state = widths(STATE_DIM, &a.critic_state_hidden, None);
    let action = widths(ACTION_DIM, &a.critic_action_hidden, None);
    let joint_in = state.last().copied().unwrap_or(0) + action.last().copied().unwrap_or(0);
    let joint: Vec<u128> = std::iter::once(joint_in)
        .chain(a.critic_joint_hidden.iter().map(|&w| w as u128))
        .chain([1])
        .collect();
    let critics = if a.twin_critics { 2 } else { 1 };
    let critic = dense_params(&state)
        .saturating_add(dense_params(&action))
        .saturating_add(dense_params(&joint));
    let params = dense_params(&actor).saturating_add(critics * critic);
    // And the checkpoint's copy.
    let networks = params.saturating_mul(2 * F32 * COPIES_PER_PARAMETER);

    let units: u128 = [&actor, &state, &action, &joint]
        .iter()
        .flat_map(|w| w.iter())
        .fold(0, |acc, &w| acc.saturating_add(w));
    let batch = (a.batch_size as u128)
        .saturating_mul(units)
        .saturating_mul(critics * F32 * ACTIVATIONS_PER_UNIT);

    let trajectory = cfg.env.steps_per_episode as u128 * STEP_RECORD_BYTES;
    [
        ("replay.capacity", replay),
        ("agent.actor_hidden / agent.critic_*_hidden", networks),
        ("agent.batch_size", batch),
        ("env.steps_per_episode", trajectory),
    ]
    .map(|(key, bytes)| Part { key, bytes })
}

/// The total of [`parts`].
pub fn run_bytes(cfg: &Config) -> u128 {
    parts(cfg)
        .iter()
        .fold(0, |acc, p| acc.saturating_add(p.bytes))
}

/// `bytes` for people: `1.2 GB`, `13.6 TB` (decimal units).
pub fn human(bytes: u128) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut x = bytes as f64;
    let mut u = 0;
    while x >= 1000.0 && u + 1 < units.len() {
        x /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{x:.1} {}", units[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_replay_part_is_the_rings_bytes_and_its_priorities_twice() {
        let mut c = Config::default();
        c.replay.capacity = 1000;
        // DDPG: 17 f32 a transition (s, a, r, s'), and the checkpoint's copy.
        assert_eq!(parts(&c)[0].bytes, 2 * 1000 * 68);
        // AERDPG: + a sum tree of 2 x 1024 f64 leaves and nodes, + 2 f64 a transition.
        c.algorithm = Algorithm::Aerdpg;
        assert_eq!(parts(&c)[0].bytes, 2 * (68_000 + 2 * 1024 * 8 + 16_000));
    }

    #[test]
    fn the_network_part_counts_each_layers_parameters() {
        // A small shape counted by hand.
        let mut c = Config::default();
        c.agent.actor_hidden = vec![3];
        c.agent.critic_state_hidden = vec![4];
        c.agent.critic_action_hidden = vec![];
        c.agent.critic_joint_hidden = vec![5];
        // actor 7*3+3 + 3*2+2 = 32; state 7*4+4 = 32; joint (4+2)*5+5 + 5*1+1 = 41.
        let params: u128 = 32 + 32 + 41;
        assert_eq!(parts(&c)[1].bytes, 2 * params * 4 * 8);
        // Units: actor 7+3+2, state 7+4, action 2, joint 6+5+1 = 37, per batch row.
        assert_eq!(parts(&c)[2].bytes, 64 * 37 * 4 * 8);
    }

    #[test]
    fn no_setting_overflows_the_sum() {
        let mut c = Config::default();
        c.replay.capacity = usize::MAX;
        c.algorithm = Algorithm::Aerdpg;
        c.agent.batch_size = usize::MAX;
        c.agent.actor_hidden = vec![usize::MAX; 3];
        assert!(run_bytes(&c) > u64::MAX as u128);
        assert_eq!(human(1_500), "1.5 kB");
        assert_eq!(human(13_600_000_000_000), "13.6 TB");
        assert_eq!(human(999), "999 B");
    }
}
