//! A constant water current (`env.current`, SPEC §5, issue 46) against the facts SPEC §5
//! derives: the AUV drifts at the current without thrust, holds still with the
//! station-keeping force, and a PD (no integral term) holds an offset of F / (Y_M Kp).

use auvtrack::env::{EnvConfig, Pd, Policy, Start, TrackingEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn in_current(current: [f64; 2]) -> EnvConfig {
    EnvConfig {
        current,
        sigma_obs: 0.0,
        ..EnvConfig::default()
    }
}

#[test]
fn without_thrust_the_auv_drifts_at_the_current() {
    let current = [0.2, -0.35];
    let mut env = TrackingEnv::new(in_current(current));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    env.reset(Start::Test, 0.5, &mut rng);
    // The relative velocity decays with time constant M / |Z_uw u| ~ 1.5 s at the start:
    // 30 s leave nothing a double can show beyond 1e-9.
    for _ in 0..300 {
        env.step([0.0, 0.0], &mut rng);
    }
    let v = env.auv_velocity();
    assert!(
        (v.x - current[0]).abs() < 1e-9 && (v.y - current[1]).abs() < 1e-9,
        "{v}"
    );
}

#[test]
fn the_station_keeping_force_is_specs_and_holds_the_auv_still() {
    // SPEC §5: 13.8 N at 0.2 m/s, 54 N at 0.5 m/s, against the current.
    let f = in_current([0.2, -0.5]).station_keeping_force();
    assert!(
        (f[0] + 13.8).abs() < 0.05 && (f[1] - 54.0).abs() < 0.5,
        "{f:?}"
    );
    // By hand: Z_ww c^2 + Z_uw u c = 131 * 0.04 + 28.6 * 1.5 * 0.2 = 13.82 N.
    assert!((f[0] + 13.82).abs() < 1e-12);

    let cfg = in_current([0.2, -0.5]);
    let action = [f[0] / cfg.force_max_y, f[1] / cfg.force_max_z];
    let mut env = TrackingEnv::new(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    env.reset(Start::Test, 0.5, &mut rng);
    for _ in 0..200 {
        env.step(action, &mut rng);
    }
    let (v, p) = (env.auv_velocity(), env.auv_position());
    assert!(v.norm() < 1e-12 && p.norm() < 1e-10, "v {v}, p {p}");
}

#[test]
fn a_pd_holds_the_offset_f_over_y_m_kp_in_a_current() {
    // With the sensor's 1 mm of noise: the offset is read as a mean over the last 20 s.
    let cfg = EnvConfig {
        current: [0.2, 0.0],
        ..EnvConfig::default()
    };
    let pd = Pd::default();
    let want = -cfg.station_keeping_force()[0] / (cfg.force_max_y * pd.kp);
    assert!(
        (want.abs() - 0.069).abs() < 1e-3,
        "SPEC: 6.9 cm, got {want}"
    );
    let mut env = TrackingEnv::new(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut s = env.reset(Start::Test, 0.5, &mut rng);
    let (mut pd, mut sum, mut n) = (pd, [0.0; 2], 0);
    for t in 0..600 {
        let a = pd.act(&s, &mut rng);
        s = env.step(a, &mut rng).state;
        if t >= 400 {
            let eta = env.eta();
            sum[0] += eta.x;
            sum[1] += eta.y;
            n += 1;
        }
    }
    let mean = sum.map(|v| v / n as f64);
    // The current pushes the AUV past the static target in +y: eta_y = p_target - p_auv < 0.
    assert!(
        (mean[0] + want.abs()).abs() < 1e-3,
        "sway offset {}",
        mean[0]
    );
    assert!(mean[1].abs() < 1e-3, "heave offset {}", mean[1]);
}

#[test]
fn a_zero_current_is_the_nominal_model_bit_for_bit() {
    let run = |cfg: EnvConfig| {
        let mut env = TrackingEnv::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut s = env.reset(Start::Train, 0.3, &mut rng);
        let mut pd = Pd::default();
        let mut out = Vec::new();
        for _ in 0..200 {
            let step = env.step(pd.act(&s, &mut rng), &mut rng);
            out.push((step.reward.to_bits(), env.auv_velocity().x.to_bits()));
            s = step.state;
        }
        out
    };
    let explicit = EnvConfig {
        current: [0.0, -0.0],
        ..EnvConfig::default()
    };
    assert_eq!(run(explicit), run(EnvConfig::default()));
    let moving = EnvConfig {
        current: [0.05, 0.0],
        ..EnvConfig::default()
    };
    assert_ne!(run(moving), run(EnvConfig::default()));
}

fn gusty(sigma: f64, tau: f64) -> EnvConfig {
    EnvConfig {
        current: [0.1, 0.0],
        current_sigma: sigma,
        current_time_constant: tau,
        sigma_obs: 0.0,
        ..EnvConfig::default()
    }
}

/// The water's velocity over `steps` steps of one episode keyed (seed, episode), with the
/// target positions the episode's own stream gives.
fn water(cfg: EnvConfig, key: (u64, u64), steps: usize) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut env = TrackingEnv::new(EnvConfig { p: 0.5, ..cfg });
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    env.key_current(key.0, key.1);
    env.reset(Start::Train, 0.5, &mut rng);
    let (mut c, mut targets) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        c.push(env.current().into());
        env.step([0.3, -0.2], &mut rng);
        targets.push(env.target_position().into());
    }
    (c, targets)
}

#[test]
fn the_gauss_markov_part_has_its_stationary_spread_and_a_stream_of_its_own() {
    // g_{t+1} = (1 - dt/tau) g_t + sigma sqrt(dt) xi: stationary variance sigma^2 dt / (1 -
    // (1 - dt/tau)^2), about sigma^2 tau / 2. tau = 2 s: stationary after ~10 s; 40 000 steps
    // hold ~400 independent stretches, so the variance is read to a few per cent.
    let (sigma, tau, dt) = (0.05, 2.0, 0.1);
    let (c, _) = water(gusty(sigma, tau), (3, 0), 40_000);
    let g: Vec<f64> = c[200..].iter().map(|c| c[0] - 0.1).collect();
    let var = g.iter().map(|g| g * g).sum::<f64>() / g.len() as f64;
    let a: f64 = 1.0 - dt / tau;
    let want = sigma * sigma * dt / (1.0 - a * a);
    assert!(
        (var / want - 1.0).abs() < 0.15,
        "variance {var}, want {want}"
    );
    // The heave part too, and its mean is the constant's.
    let mean_z = c[200..].iter().map(|c| c[1]).sum::<f64>() / g.len() as f64;
    assert!(mean_z.abs() < 0.01, "{mean_z}");

    // Its own stream: the target moves as without it; an episode's water depends only on
    // its key.
    let (with, targets) = water(gusty(sigma, tau), (3, 7), 200);
    let (_, still_targets) = water(gusty(0.0, tau), (3, 7), 200);
    assert_eq!(targets, still_targets);
    assert_eq!(water(gusty(sigma, tau), (3, 7), 200).0, with);
    assert_ne!(water(gusty(sigma, tau), (3, 8), 200).0, with);
    assert!(with[0] == [0.1, 0.0], "g_0 = 0");
}
