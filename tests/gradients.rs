//! Finite-difference checks (f64) of every gradient the DDPG update computes.

mod common;

use auvtrack::agent::{AgentConfig, Batch, CriticLoss, Ddpg};
use common::learner::{assert_close, no_noise, random_batch, small_config, H};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Critic loss mean w (y - Q(s, a))^2 with y from the (fixed) target networks.
fn critic_loss(agent: &Ddpg<f64>, target: &Ddpg<f64>, b: &Batch<f64>, w: &[f64]) -> f64 {
    loss_at(agent, agent.critic().1, &td_targets(target, b), b, w)
}

/// Actor objective -mean Q(s, mu(s)).
fn actor_loss(agent: &Ddpg<f64>, b: &Batch<f64>) -> f64 {
    let (critic, p) = agent.critic();
    let actor = agent.actor();
    let n = b.len();
    let mut ab = actor.net.buffers::<f64>(n);
    actor.net.forward(&actor.params, &[&b.states], &mut ab);
    let mut cb = critic.buffers::<f64>(n);
    critic.forward(p, &b.states, ab.output(), &mut cb);
    -cb.q().iter().sum::<f64>() / n as f64
}

fn check_update_gradients(cfg: AgentConfig, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut agent = Ddpg::<f64>::new(cfg.clone(), &mut rng);
    let batch = random_batch(cfg.batch_size, &mut rng);
    let weights: Vec<f64> = (0..cfg.batch_size)
        .map(|_| rng.random_range(0.2..1.0))
        .collect();
    let reference = agent.clone();
    // lr = 0: the update leaves the parameters (and, with targets equal to them, the targets) as they were.
    agent.update(&batch, Some(&weights), CriticLoss::Squared, &mut no_noise());
    let (actor_grads, critic_grads) = {
        let (a, c) = agent.gradients();
        (a.to_vec(), c.to_vec())
    };
    let mut probe = reference.clone();
    for (i, &g) in critic_grads.iter().enumerate() {
        let orig = probe.params_mut().1[i];
        probe.params_mut().1[i] = orig + H;
        let up = critic_loss(&probe, &reference, &batch, &weights);
        probe.params_mut().1[i] = orig - H;
        let down = critic_loss(&probe, &reference, &batch, &weights);
        probe.params_mut().1[i] = orig;
        assert_close("critic", i, g, (up - down) / (2.0 * H));
    }
    for (i, &g) in actor_grads.iter().enumerate() {
        let orig = probe.params_mut().0[i];
        probe.params_mut().0[i] = orig + H;
        let up = actor_loss(&probe, &batch);
        probe.params_mut().0[i] = orig - H;
        let down = actor_loss(&probe, &batch);
        probe.params_mut().0[i] = orig;
        assert_close("actor", i, g, (up - down) / (2.0 * H));
    }
    assert!(
        critic_grads.iter().any(|g| g.abs() > 1e-4) && actor_grads.iter().any(|g| g.abs() > 1e-4)
    );
}

#[test]
fn paper_shaped_critic_gradients_match_finite_differences() {
    check_update_gradients(small_config(vec![4], vec![3], vec![6]), 1);
}

#[test]
fn deeper_branches_gradients_match_finite_differences() {
    check_update_gradients(small_config(vec![4, 3], vec![3, 2], vec![5, 4]), 2);
}

#[test]
fn cleanrl_shaped_critic_gradients_match_finite_differences() {
    // concat(s, a) -> joint layers -> 1: both branches empty.
    check_update_gradients(small_config(vec![], vec![], vec![6, 5]), 3);
}

#[test]
fn dq_da_matches_finite_differences() {
    for (state, action) in [(vec![4], vec![3]), (vec![], vec![]), (vec![4], vec![])] {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let cfg = small_config(state, action, vec![5]);
        let agent = Ddpg::<f64>::new(cfg, &mut rng);
        let (critic, p) = agent.critic();
        let n = 4;
        let b = random_batch(n, &mut rng);
        let mut cb = critic.buffers::<f64>(n);
        let q_sum = |a: &[f64], cb: &mut auvtrack::agent::CriticBuffers<f64>| {
            critic.forward(p, &b.states, a, cb);
            cb.q().iter().sum::<f64>()
        };
        q_sum(&b.actions, &mut cb);
        cb.q_grad_mut().iter_mut().for_each(|g| *g = 1.0);
        let mut da = vec![0.0; 2 * n];
        critic.backward_action(p, &b.states, &b.actions, &mut cb, &mut da);
        for i in 0..2 * n {
            let mut a = b.actions.clone();
            a[i] += H;
            let up = q_sum(&a, &mut cb);
            a[i] -= 2.0 * H;
            let down = q_sum(&a, &mut cb);
            assert_close("dQ/da", i, da[i], (up - down) / (2.0 * H));
        }
    }
}

/// r + gamma Q'_p(s', mu'(s')) for target-critic parameters `p`, mu' being `target`'s.
fn bootstrapped(target: &Ddpg<f64>, p: &[f64], b: &Batch<f64>) -> Vec<f64> {
    let (critic, _) = target.critic();
    let actor_t = target.actor();
    let n = b.len();
    let mut ab = actor_t.net.buffers::<f64>(n);
    actor_t
        .net
        .forward(&actor_t.params, &[&b.next_states], &mut ab);
    let mut cb = critic.buffers::<f64>(n);
    critic.forward(p, &b.next_states, ab.output(), &mut cb);
    (0..n)
        .map(|i| b.rewards[i] + target.config().gamma * cb.q()[i])
        .collect()
}

/// y: the smallest [`bootstrapped`] value over the target critics (one critic, or two with
/// `agent.twin_critics`).
fn td_targets(target: &Ddpg<f64>, b: &Batch<f64>) -> Vec<f64> {
    let mut y = bootstrapped(target, target.critic().1, b);
    if let Some((_, twin_target)) = target.twin_critic() {
        for (y, y2) in y.iter_mut().zip(bootstrapped(target, twin_target, b)) {
            *y = y.min(y2);
        }
    }
    y
}

/// mean w (y - Q_p(s, a))^2 for critic parameters `p`.
fn loss_at(agent: &Ddpg<f64>, p: &[f64], y: &[f64], b: &Batch<f64>, w: &[f64]) -> f64 {
    let (critic, _) = agent.critic();
    let mut cb = critic.buffers::<f64>(b.len());
    critic.forward(p, &b.states, &b.actions, &mut cb);
    (0..b.len())
        .map(|i| w[i] * (y[i] - cb.q()[i]).powi(2))
        .sum::<f64>()
        / b.len() as f64
}

#[test]
fn twin_critics_learn_from_the_smaller_target_with_exact_gradients() {
    let cfg = AgentConfig {
        twin_critics: true,
        ..small_config(vec![4], vec![3], vec![6])
    };
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut agent = Ddpg::<f64>::new(cfg.clone(), &mut rng);
    let batch = random_batch(cfg.batch_size, &mut rng);
    let weights: Vec<f64> = (0..cfg.batch_size)
        .map(|_| rng.random_range(0.2..1.0))
        .collect();
    let reference = agent.clone();
    let y = td_targets(&reference, &batch);
    // The first target critic's values alone.
    let single = bootstrapped(&reference, reference.critic().1, &batch);
    assert!(y.iter().zip(&single).all(|(a, b)| a <= b));
    assert!(
        y.iter().zip(&single).any(|(a, b)| a < b),
        "the twin never lowered a target; the test would not see it"
    );

    let td: Vec<f64> = agent
        .update(&batch, Some(&weights), CriticLoss::Squared, &mut no_noise())
        .td_errors
        .to_vec();
    let (critic, p) = reference.critic();
    let mut cb = critic.buffers::<f64>(batch.len());
    critic.forward(p, &batch.states, &batch.actions, &mut cb);
    for i in 0..batch.len() {
        assert_close("td", i, td[i], y[i] - cb.q()[i]);
    }

    let (twin_params, _) = reference.twin_critic().unwrap();
    let checks = [
        ("critic", p.to_vec(), agent.gradients().1.to_vec()),
        (
            "twin",
            twin_params.to_vec(),
            agent.twin_gradients().unwrap().to_vec(),
        ),
    ];
    for (what, params, grads) in checks {
        assert!(grads.iter().any(|g| g.abs() > 1e-4));
        let mut probe = params.clone();
        for (i, &g) in grads.iter().enumerate() {
            probe[i] = params[i] + H;
            let up = loss_at(&reference, &probe, &y, &batch, &weights);
            probe[i] = params[i] - H;
            let down = loss_at(&reference, &probe, &y, &batch, &weights);
            probe[i] = params[i];
            assert_close(what, i, g, (up - down) / (2.0 * H));
        }
    }
}

#[test]
fn without_twin_critics_the_learner_draws_what_it_always_drew() {
    let cfg = small_config(vec![4], vec![3], vec![6]);
    let one = Ddpg::<f64>::new(cfg.clone(), &mut ChaCha8Rng::seed_from_u64(5));
    let two = Ddpg::<f64>::new(
        AgentConfig {
            twin_critics: true,
            ..cfg
        },
        &mut ChaCha8Rng::seed_from_u64(5),
    );
    assert_eq!(one.actor().params, two.actor().params);
    assert_eq!(one.critic().1, two.critic().1);
    assert!(one.twin_critic().is_none());
    assert_ne!(two.twin_critic().unwrap().0, two.critic().1);
}
