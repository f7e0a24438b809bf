//! DDPG learns to track a static target, and a run is reproducible bit for bit.
//!
//! Budget (fits CI, ~20 s per run on one core here): the SPEC learner with 64-unit layers
//! instead of 256 (actor 7-64-64-2, critic state 64 / action 64 / joint 64), p = 0,
//! 600 episodes of 200 steps, learning from step 1 000 instead of a full buffer (119 000
//! updates), seed 0; every other constant is the SPEC default.

use std::sync::atomic::AtomicBool;

use auvtrack::config::Config;
use auvtrack::train::{train, MemoryRecorder, TrainingState};

fn small_config() -> Config {
    let mut cfg = Config::default();
    cfg.apply_overrides(&[
        "env.p=0".into(),
        "seed=0".into(),
        "train.episodes=600".into(),
        "train.learning_starts=1000".into(),
        "agent.actor_hidden=[64, 64]".into(),
        "agent.critic_state_hidden=[64]".into(),
        "agent.critic_action_hidden=[64]".into(),
        "agent.critic_joint_hidden=[64]".into(),
    ])
    .unwrap();
    cfg
}

fn curve(cfg: &Config) -> Vec<f64> {
    let mut rec = MemoryRecorder::default();
    train(
        cfg,
        TrainingState::new(cfg),
        &mut rec,
        &AtomicBool::new(false),
    )
    .unwrap();
    rec.episodes.iter().map(|e| e.return_final).collect()
}

#[test]
fn ddpg_learns_to_track_a_static_target_reproducibly() {
    let cfg = small_config();
    let first = curve(&cfg);
    let last10 = first[first.len() - 10..].iter().sum::<f64>() / 10.0;
    let start10 = first[..10].iter().sum::<f64>() / 10.0;
    assert!(
        start10 < -100.0,
        "the untrained policy should be poor (first 10 episodes: {start10:.1})"
    );
    assert!(
        last10 > -40.0,
        "mean R_f over the last 10 episodes is {last10:.1}, not above -40"
    );
    let second = curve(&cfg);
    assert!(
        first
            .iter()
            .zip(&second)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "same seed, different returns"
    );
}

fn tiny(overrides: &[&str]) -> Config {
    let mut cfg = Config::default();
    let mut all: Vec<String> = [
        "env.steps_per_episode=50",
        "train.episodes=8",
        "train.learning_starts=100",
        "agent.actor_hidden=[16, 16]",
        "agent.critic_state_hidden=[16]",
        "agent.critic_action_hidden=[16]",
        "agent.critic_joint_hidden=[16]",
        "agent.batch_size=16",
        "replay.capacity=1000",
    ]
    .map(String::from)
    .to_vec();
    all.extend(overrides.iter().map(|s| s.to_string()));
    cfg.apply_overrides(&all).unwrap();
    cfg
}

#[test]
fn actions_are_uniform_random_and_nothing_is_learned_until_the_buffer_is_full() {
    // SPEC §2: learning starts when the replay buffer is full. Unset, `learning_starts`
    // follows `replay.capacity` (1 000 here: 20 episodes of 50 steps).
    let mut cfg = tiny(&[]);
    cfg.train.learning_starts = None;
    cfg.train.episodes = 24;
    let mut rec = MemoryRecorder::default();
    train(
        &cfg,
        TrainingState::new(&cfg),
        &mut rec,
        &AtomicBool::new(false),
    )
    .unwrap();
    let updates: Vec<usize> = rec.episodes.iter().map(|e| e.updates).collect();
    assert_eq!(
        updates[..20],
        [0; 20],
        "no update before the buffer is full"
    );
    assert_eq!(updates[20..], [50; 4], "one update per step once it is");
    // Before learning the actions are uniform on [-1, 1]^2: E|a|^2 = 2/3 per step.
    let s_a: f64 = rec.episodes[..20].iter().map(|e| e.s_a).sum::<f64>() / (20.0 * 50.0);
    assert!((s_a - 2.0 / 3.0).abs() < 0.03, "mean |a|^2 {s_a}");
}

#[test]
fn relabelling_at_the_current_kappa_changes_nothing_when_kappa_is_constant() {
    // kappa 0.5 from the first episode: the priced reward equals the stored one bit for bit,
    // so a slot mix-up would show as a different curve.
    let constant = ["env.kappa_ramp_episodes=0"];
    let plain = curve(&tiny(&constant));
    let relabelled = curve(&tiny(&[constant[0], "train.relabel_kappa=true"]));
    assert!(plain
        .iter()
        .zip(&relabelled)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    // With a ramp over the run, older transitions are repriced and the run changes.
    let ramp = ["env.kappa_ramp_episodes=8"];
    let plain = curve(&tiny(&ramp));
    let relabelled = curve(&tiny(&[ramp[0], "train.relabel_kappa=true"]));
    assert_ne!(plain, relabelled);
}
