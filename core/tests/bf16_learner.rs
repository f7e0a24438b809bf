//! The learner's gradients in `agent.precision = bf16` against an f64 reference.
//!
//! Tolerance: bf16 keeps 8 bits of mantissa, so each rounded operand carries a relative error
//! of at most 2^-9 (0.2 %) and each product of two at most 2^-8 (0.4 %); the f32 accumulation
//! adds ~2^-24 per step. Those errors have random signs, so over a dot product of 256 terms they
//! partly cancel, but layers compound: the actor's gradient passes through the critic's joint
//! layer and two actor layers. A norm-relative error below 2 % is what bf16 allows; f32 on the
//! same update must be far tighter (1e-4), which shows the test can tell the two apart.

use auvtrack_core::agent::{AgentConfig, Batch, CriticLoss, Ddpg};
use auvtrack_core::nn::{AdamConfig, Precision};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Paper-like widths (the products are large enough for the bf16 path), frozen optimisers.
fn config() -> AgentConfig {
    let frozen = AdamConfig {
        lr: 0.0,
        ..AdamConfig::default()
    };
    AgentConfig {
        actor_hidden: vec![128, 128],
        critic_state_hidden: vec![128],
        critic_action_hidden: vec![128],
        critic_joint_hidden: vec![128],
        actor_optimizer: frozen,
        critic_optimizer: frozen,
        batch_size: 64,
        output_init_limit: 0.5,
        ..AgentConfig::default()
    }
}

fn batch(n: usize) -> (Batch<f32>, Batch<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut b32 = Batch::<f32>::zeros(n);
    let fill = |v: &mut [f32], lo: f32, hi: f32, rng: &mut ChaCha8Rng| {
        v.iter_mut().for_each(|x| *x = rng.random_range(lo..hi))
    };
    fill(&mut b32.states, -1.0, 1.0, &mut rng);
    fill(&mut b32.next_states, -1.0, 1.0, &mut rng);
    fill(&mut b32.actions, -1.0, 1.0, &mut rng);
    fill(&mut b32.rewards, -1.0, 0.0, &mut rng);
    let up = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
    let b64 = Batch {
        states: up(&b32.states),
        actions: up(&b32.actions),
        rewards: up(&b32.rewards),
        next_states: up(&b32.next_states),
    };
    (b32, b64)
}

fn relative_error(got: &[f32], want: &[f64]) -> f64 {
    let num: f64 = got
        .iter()
        .zip(want)
        .map(|(&g, &w)| (g as f64 - w).powi(2))
        .sum();
    let den: f64 = want.iter().map(|w| w * w).sum();
    (num / den).sqrt()
}

/// (actor, critic) gradient errors of one update of an f32 learner at `precision`.
fn errors(precision: Precision) -> (f64, f64) {
    let cfg = config();
    let (b32, b64) = batch(cfg.batch_size);
    let mut reference = Ddpg::<f64>::new(cfg.clone(), &mut ChaCha8Rng::seed_from_u64(1));
    reference.update(
        &b64,
        None,
        CriticLoss::Squared,
        &mut ChaCha8Rng::seed_from_u64(0),
    );
    let cfg = AgentConfig { precision, ..cfg };
    let mut learner = Ddpg::<f32>::new(cfg, &mut ChaCha8Rng::seed_from_u64(1));
    learner.update(
        &b32,
        None,
        CriticLoss::Squared,
        &mut ChaCha8Rng::seed_from_u64(0),
    );
    let (ga, gc) = learner.gradients();
    let (ra, rc) = reference.gradients();
    (relative_error(ga, ra), relative_error(gc, rc))
}

#[test]
fn bf16_gradients_are_within_bf16s_precision_of_f64_and_f32_is_far_closer() {
    let (actor32, critic32) = errors(Precision::F32);
    assert!(
        actor32 < 1e-4 && critic32 < 1e-4,
        "f32: {actor32:e} {critic32:e}"
    );
    let (actor16, critic16) = errors(Precision::Bf16);
    eprintln!("gradient errors against f64: f32 actor {actor32:.2e} critic {critic32:.2e}; bf16 actor {actor16:.2e} critic {critic16:.2e}");
    assert!(
        actor16 < 2e-2 && critic16 < 2e-2,
        "bf16: {actor16:e} {critic16:e}"
    );
    // The bf16 path really ran: its rounding shows.
    assert!(
        actor16 > 10.0 * actor32 && critic16 > 10.0 * critic32,
        "bf16 {actor16:e} {critic16:e}, f32 {actor32:e} {critic32:e}"
    );
}

/// The packed bf16 weights the optimiser refreshes column block by column block equal packing
/// the weights afresh (bit for bit, over several learning updates, with and without the twin
/// critic), and every large product of an update uses them: 12 a paper-shaped update (the actor's
/// hidden layer 3 times, the critic's two joint blocks 9 times counting its target's), and 6 more for a twin.
#[test]
fn packed_weights_refreshed_by_adam_equal_fresh_packs_and_serve_every_large_product() {
    for twin in [false, true] {
        let cfg = AgentConfig {
            precision: Precision::Bf16,
            actor_optimizer: AdamConfig::default(),
            critic_optimizer: AdamConfig::default(),
            twin_critics: twin,
            ..config()
        };
        let (b32, _) = batch(cfg.batch_size);
        let mut kept = Ddpg::<f32>::new(cfg.clone(), &mut ChaCha8Rng::seed_from_u64(3));
        let mut fresh = Ddpg::<f32>::new(cfg, &mut ChaCha8Rng::seed_from_u64(3));
        for _ in 0..5 {
            let before = kept.packs_used();
            kept.update(
                &b32,
                None,
                CriticLoss::Squared,
                &mut ChaCha8Rng::seed_from_u64(0),
            );
            let used = kept.packs_used() - before;
            assert_eq!(used, if twin { 12 + 6 } else { 12 }, "twin {twin}");
            // params_mut drops the packs: the next update packs every matrix afresh.
            fresh.params_mut();
            fresh.update(
                &b32,
                None,
                CriticLoss::Squared,
                &mut ChaCha8Rng::seed_from_u64(0),
            );
        }
        let bits = |a: &Ddpg<f32>| {
            let (actor, critic) = (a.actor().params.clone(), a.critic().1.to_vec());
            let twin = a
                .twin_critic()
                .map(|(p, t)| [p, t].concat())
                .unwrap_or_default();
            [actor, critic, twin]
                .concat()
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&kept), bits(&fresh), "twin {twin}");
    }
}
