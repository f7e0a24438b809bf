//! Small f64 learners and batches for the finite-difference and update tests.

use auvtrack::agent::{AgentConfig, Batch};
use auvtrack::nn::AdamConfig;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The step of the central differences.
pub const H: f64 = 1e-6;

/// A learner of small layers with frozen optimisers (lr 0: an update leaves the weights).
pub fn small_config(state: Vec<usize>, action: Vec<usize>, joint: Vec<usize>) -> AgentConfig {
    let frozen = AdamConfig {
        lr: 0.0,
        ..AdamConfig::default()
    };
    AgentConfig {
        actor_hidden: vec![6, 5],
        critic_state_hidden: state,
        critic_action_hidden: action,
        critic_joint_hidden: joint,
        actor_optimizer: frozen,
        critic_optimizer: frozen,
        batch_size: 5,
        // Larger output layers than the SPEC's 3e-3 so that every gradient is well above rounding.
        output_init_limit: 0.5,
        ..AgentConfig::default()
    }
}

/// `n` transitions of states, actions in [-1, 1] and rewards in [-1, 0).
pub fn random_batch(n: usize, rng: &mut ChaCha8Rng) -> Batch<f64> {
    let mut b = Batch::zeros(n);
    for v in b
        .states
        .iter_mut()
        .chain(b.next_states.iter_mut())
        .chain(b.actions.iter_mut())
    {
        *v = rng.random_range(-1.0..1.0);
    }
    for v in b.rewards.iter_mut() {
        *v = rng.random_range(-1.0..0.0);
    }
    b
}

/// `analytic` within 1e-6 (relative, plus 1e-6 absolute) of `numeric`.
pub fn assert_close(what: &str, i: usize, analytic: f64, numeric: f64) {
    let tol = 1e-6 * (1.0 + analytic.abs().max(numeric.abs()));
    assert!(
        (analytic - numeric).abs() <= tol,
        "{what}[{i}]: analytic {analytic:e} vs finite difference {numeric:e}"
    );
}

/// An RNG for updates that draw no target noise.
pub fn no_noise() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(0)
}
