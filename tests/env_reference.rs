//! The environment against SPEC §1: reference values, analytic limits, determinism.

use auvtrack::env::{EnvConfig, Pd, Policy, Start, TrackingEnv, ZeroPolicy};
use auvtrack::rng::{stream, Stream};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn noiseless() -> EnvConfig {
    EnvConfig {
        sigma_obs: 0.0,
        ..EnvConfig::default()
    }
}

fn pd_episode(cfg: &EnvConfig, kappa: f64) -> (f64, Vec<[f64; 7]>, Vec<f64>) {
    let mut env = TrackingEnv::new(cfg.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut s = env.reset(Start::Test, kappa, &mut rng);
    let mut pd = Pd::default();
    let (mut total, mut states, mut rewards) = (0.0, vec![], vec![]);
    for _ in 0..cfg.steps_per_episode {
        let a = pd.act(&s, &mut rng);
        let step = env.step(a, &mut rng);
        total += step.reward;
        states.push(step.state);
        rewards.push(step.reward);
        s = step.state;
    }
    (total, states, rewards)
}

#[test]
fn first_step_matches_the_spec_reference() {
    let (_, states, rewards) = pd_episode(&noiseless(), 0.5);
    // SPEC §1's printed reference values (8 digits), not a derived constant.
    #[allow(clippy::approx_constant)]
    let expected = [
        -0.70710678,
        -0.70710678,
        -0.69195756,
        -0.69195756,
        0.70710678,
        0.70710678,
        0.21424232,
    ];
    for (got, want) in states[0].iter().zip(expected) {
        assert!(
            (got - want).abs() < 1e-6,
            "state {:?} vs {expected:?}",
            states[0]
        );
    }
    assert!(
        (rewards[0] - -2.0647316941).abs() < 1e-6,
        "reward {}",
        rewards[0]
    );
}

#[test]
fn episode_returns_match_the_spec_reference() {
    let (r_half, _, _) = pd_episode(&noiseless(), 0.5);
    let (r_zero, _, _) = pd_episode(&noiseless(), 0.0);
    assert!(
        (r_half - -15.6384036923).abs() < 1e-6,
        "kappa 0.5: {r_half}"
    );
    assert!((r_zero - -12.2595882571).abs() < 1e-6, "kappa 0: {r_zero}");
}

#[test]
fn sums_recompute_the_return_at_any_kappa() {
    let cfg = noiseless();
    let mut env = TrackingEnv::new(cfg.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut s = env.reset(Start::Train, 0.3, &mut rng);
    let mut total = 0.0;
    for _ in 0..cfg.steps_per_episode {
        let step = env.step(Pd::default().act(&s, &mut rng), &mut rng);
        total += step.reward;
        s = step.state;
    }
    assert!((cfg.episode_return(&env.sums(), 0.3) - total).abs() < 1e-9);
    let (r_zero, _, _) = pd_episode(&cfg, 0.0);
    let mut env0 = TrackingEnv::new(cfg.clone());
    let mut rng0 = ChaCha8Rng::seed_from_u64(0);
    let mut s0 = env0.reset(Start::Test, 0.5, &mut rng0);
    for _ in 0..200 {
        let step = env0.step(Pd::default().act(&s0, &mut rng0), &mut rng0);
        s0 = step.state;
    }
    assert!((cfg.episode_return(&env0.sums(), 0.0) - r_zero).abs() < 1e-9);
}

/// Positive root of Z_ww v|v| + Z_uw u v + F = 0 for v > 0: -Z_ww v^2 - Z_uw u v = F.
fn terminal_speed(cfg: &EnvConfig) -> f64 {
    let (a, b, c) = (-cfg.z_ww, -cfg.z_uw * cfg.surge_speed, -cfg.force_max_y);
    (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
}

#[test]
fn saturated_force_reaches_the_terminal_speed() {
    let cfg = EnvConfig {
        steps_per_episode: 1000,
        ..noiseless()
    };
    let v_inf = terminal_speed(&cfg);
    assert!(
        (v_inf - 0.725).abs() < 1e-3,
        "analytic terminal speed {v_inf}"
    );
    let mut env = TrackingEnv::new(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    env.reset(Start::Test, 0.5, &mut rng);
    for _ in 0..1000 {
        env.step([1.0, 1.0], &mut rng);
    }
    let v = env.auv_velocity();
    assert!(
        (v.x - v_inf).abs() < 1e-9 && (v.y - v_inf).abs() < 1e-9,
        "{v:?} vs {v_inf}"
    );
    // Actions beyond the bounds are clipped: the same speed.
    env.step([7.0, 3.0], &mut rng);
    assert!((env.auv_velocity().x - v_inf).abs() < 1e-9);
}

#[test]
fn without_heave_lift_the_heave_axis_is_slower() {
    let cfg = EnvConfig {
        include_heave_uw: false,
        steps_per_episode: 1000,
        ..noiseless()
    };
    let mut env = TrackingEnv::new(cfg.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    env.reset(Start::Test, 0.5, &mut rng);
    for _ in 0..1000 {
        env.step([1.0, 1.0], &mut rng);
    }
    // Heave then solves -Z_ww w^2 = F: w = sqrt(100/131).
    let w = (cfg.force_max_z / -cfg.z_ww).sqrt();
    assert!(
        (env.auv_velocity().y - w).abs() < 1e-9,
        "{} vs {w}",
        env.auv_velocity().y
    );
    assert!((env.auv_velocity().x - terminal_speed(&cfg)).abs() < 1e-9);
}

#[test]
fn with_no_force_the_velocity_decays_monotonically() {
    let cfg = noiseless();
    let mut env = TrackingEnv::new(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    env.reset(Start::Test, 0.5, &mut rng);
    for _ in 0..20 {
        env.step([1.0, -1.0], &mut rng);
    }
    let mut speed = env.auv_velocity().norm();
    for _ in 0..150 {
        env.step([0.0, 0.0], &mut rng);
        let now = env.auv_velocity().norm();
        assert!(now < speed && now >= 0.0);
        speed = now;
    }
    assert!(speed < 1e-3, "{speed}");
}

#[test]
fn a_static_target_never_moves_and_a_moving_one_stays_in_bounds() {
    let cfg = EnvConfig {
        p: 0.0,
        ..EnvConfig::default()
    };
    let mut env = TrackingEnv::new(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..5 {
        let s = env.reset(Start::Train, 0.5, &mut rng);
        let p0 = env.target_position();
        for _ in 0..200 {
            env.step(ZeroPolicy.act(&s, &mut rng), &mut rng);
            assert_eq!(env.target_position(), p0);
        }
    }
    let cfg = EnvConfig {
        p: 0.5,
        ..EnvConfig::default()
    };
    let vmax = cfg.target_speed_max;
    let mut env = TrackingEnv::new(cfg);
    let mut moved = false;
    for _ in 0..50 {
        env.reset(Start::Train, 0.5, &mut rng);
        for _ in 0..200 {
            env.step([0.0, 0.0], &mut rng);
            let (v, d) = env.target_motion();
            assert!((0.0..=vmax).contains(&v), "speed {v}");
            assert!((0.0..std::f64::consts::TAU).contains(&d), "heading {d}");
            assert!((env.target_velocity().norm() - v).abs() < 1e-12);
            moved |= v > 0.0;
        }
    }
    assert!(moved);
}

#[test]
fn training_starts_lie_on_the_annulus() {
    let cfg = EnvConfig::default();
    let mut env = TrackingEnv::new(cfg.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..1000 {
        env.reset(Start::Train, 0.0, &mut rng);
        let r = env.eta().norm();
        assert!(r >= cfg.start_radius_min - 1e-12 && r <= cfg.start_radius_max + 1e-12);
    }
}

fn rollout(seed: u64) -> Vec<f64> {
    let cfg = EnvConfig {
        p: 0.25,
        ..EnvConfig::default()
    };
    let mut env = TrackingEnv::new(cfg);
    let mut rng = stream(seed, Stream::Environment);
    let mut out = vec![];
    for _ in 0..3 {
        let mut s = env.reset(Start::Train, 0.5, &mut rng);
        for _ in 0..200 {
            let step = env.step(Pd::default().act(&s, &mut rng), &mut rng);
            out.push(step.reward);
            out.extend(step.state);
            s = step.state;
        }
    }
    out
}

#[test]
fn same_seed_same_episodes_bit_for_bit() {
    let (a, b, c) = (rollout(11), rollout(11), rollout(12));
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(a.iter().zip(&c).any(|(x, y)| x != y));
}

#[test]
fn kappa_ramps_over_episodes() {
    let cfg = EnvConfig::default();
    assert_eq!(cfg.kappa(0), 0.0);
    assert_eq!(cfg.kappa(100), 0.25);
    assert_eq!(cfg.kappa(200), 0.5);
    assert_eq!(cfg.kappa(5000), 0.5);
}

/// Discounted return (gamma 0.99, the learner's) of one noiseless episode at kappa 0.5 from a
/// static offset `d` on the sway axis.
fn discounted_from_offset(d: f64, policy: &mut dyn Policy) -> f64 {
    let cfg = EnvConfig {
        eval_start: [d, 0.0],
        ..noiseless()
    };
    let mut env = TrackingEnv::new(cfg.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut s = env.reset(Start::Test, 0.5, &mut rng);
    let (mut total, mut discount) = (0.0, 1.0);
    for _ in 0..cfg.steps_per_episode {
        let step = env.step(policy.act(&s, &mut rng), &mut rng);
        total += discount * step.reward;
        discount *= 0.99;
        s = step.state;
    }
    total
}

/// The SPEC reward charges movement by distance (rho2 |d eta| / dt, not squared) and position by
/// its square, so closing a small offset costs more than holding it: the learner's objective
/// itself leaves a steady-state error of a few centimetres (why Table 3's learned actors do not
/// settle into the 2 % band). Checked against PD controllers of every stiffness from a tenth of
/// the SPEC gains to the SPEC gains.
#[test]
fn holding_a_small_offset_beats_closing_it_under_the_spec_reward() {
    let best_close = |d: f64| {
        [0.1, 0.2, 0.3, 0.5, 0.7, 1.0]
            .iter()
            .map(|&g| {
                let mut pd = Pd {
                    kp: 2.0 * g,
                    kd: 1.25 * g.sqrt(),
                    ..Pd::default()
                };
                discounted_from_offset(d, &mut pd)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    };
    for d in [0.01, 0.02, 0.03] {
        let (hold, close) = (discounted_from_offset(d, &mut ZeroPolicy), best_close(d));
        assert!(
            hold > close,
            "offset {d} m: holding {hold:.4} should beat closing {close:.4}"
        );
    }
    for d in [0.1, 0.2] {
        let (hold, close) = (discounted_from_offset(d, &mut ZeroPolicy), best_close(d));
        assert!(
            close > hold,
            "offset {d} m: closing {close:.4} should beat holding {hold:.4}"
        );
    }
}

#[test]
fn each_steps_terms_price_its_reward_at_its_kappa() {
    let cfg = EnvConfig::default();
    let mut env = TrackingEnv::new(cfg.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut s = env.reset(Start::Train, 0.3, &mut rng);
    let mut pd = Pd::default();
    for _ in 0..cfg.steps_per_episode {
        let step = env.step(pd.act(&s, &mut rng), &mut rng);
        assert_eq!(
            cfg.episode_return(&step.terms, 0.3).to_bits(),
            step.reward.to_bits()
        );
        let t = step.terms;
        let at_half =
            -(0.5 * cfg.rho1 * t.position) - 0.5 * (cfg.rho2 * t.speed + cfg.rho3 * t.action);
        assert!((cfg.episode_return(&t, 0.5) - at_half).abs() < 1e-12);
        s = step.state;
    }
}
