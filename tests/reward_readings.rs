//! The readings of the reward's terms (`env.reward.*`, issue 34) against hand-computed values,
//! and the hold-or-close probe against its analytic limits.

use auvtrack::config::Config;
use auvtrack::env::{EnvConfig, Pd, RewardReading, Start, TermForm, TrackingEnv};
use auvtrack::probe::{probe, ProbeSetup};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One step from rest at eta_0 = (0.6, 0.8) (|eta_0| = 1 m) with the action a = (0.3, 0.4)
/// (|a| = 0.5, along eta_0), no noise, p = 0. From rest there is no drag or lift, so
/// acc = 100 a / 66.01, vel = acc dt, and the AUV moves acc dt^2 = (30, 40) / 6601 m towards
/// the target: |d eta| = 50 / 6601 m, |eta_1| = 6551 / 6601 m, |d eta| / dt = 500 / 6601 m/s.
fn one_step(reading: RewardReading, kappa: f64) -> (f64, TrackingEnv) {
    let cfg = EnvConfig {
        sigma_obs: 0.0,
        eval_start: [0.6, 0.8],
        reward: reading,
        ..EnvConfig::default()
    };
    let mut env = TrackingEnv::new(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    env.reset(Start::Test, kappa, &mut rng);
    let step = env.step([0.3, 0.4], &mut rng);
    (step.reward, env)
}

#[test]
fn each_reading_prices_one_step_as_computed_by_hand() {
    use TermForm::{Norm, Squared};
    let distance = 6551.0 / 6601.0;
    let speed = 500.0 / 6601.0;
    let action = 0.5;
    for reading in RewardReading::all() {
        let pick = |f: TermForm, x: f64| if f == Norm { x } else { x * x };
        let (p, v, a) = (
            pick(reading.position, distance),
            pick(reading.speed, speed),
            pick(reading.action, action),
        );
        for kappa in [0.0, 0.5, 1.0] {
            // r = -(1-kappa) rho1 P - kappa (rho2 V + rho3 A), rho = (2, 1, 1).
            let want = -(1.0 - kappa) * 2.0 * p - kappa * (v + a);
            let (got, env) = one_step(reading, kappa);
            assert!(
                (got - want).abs() < 1e-12,
                "{} at kappa {kappa}: reward {got}, by hand {want}",
                reading.label()
            );
            let sums = env.sums();
            assert!((sums.position - p).abs() < 1e-12, "{}", reading.label());
            assert!((sums.speed - v).abs() < 1e-12, "{}", reading.label());
            assert!((sums.action - a).abs() < 1e-12, "{}", reading.label());
            // The SPEC terms are kept whatever the reading.
            let spec = env.spec_sums();
            assert!((spec.position - distance * distance).abs() < 1e-12);
            assert!((spec.speed - speed).abs() < 1e-12);
            assert!((spec.action - 0.25).abs() < 1e-12);
        }
    }
    // The eight readings are distinct and the SPEC's is first and the default.
    let all = RewardReading::all();
    assert_eq!(all.len(), 8);
    assert!(all.iter().enumerate().all(|(i, r)| !all[..i].contains(r)));
    assert_eq!(all[0], RewardReading::default());
    assert_eq!(
        (all[0].position, all[0].speed, all[0].action),
        (Squared, Norm, Squared)
    );
}

#[test]
fn the_readings_are_config_keys_whose_default_leaves_the_recorded_config_as_it_was() {
    let mut c = Config::default();
    assert!(c.recorded()["env"].get("reward").is_none());
    c.apply_overrides(&[
        "env.reward.position=norm".into(),
        "env.reward.speed=squared".into(),
    ])
    .unwrap();
    assert_eq!(c.env.reward.position, TermForm::Norm);
    assert_eq!(c.env.reward.speed, TermForm::Squared);
    assert_eq!(c.env.reward.action, TermForm::Squared);
    let recorded = c.recorded();
    assert_eq!(recorded["env"]["reward"]["position"], "norm");
    let back: Config = serde_json::from_value(recorded).unwrap();
    assert_eq!(back, c);
    let e = Config::default()
        .apply_overrides(&["env.reward.position=abs".into()])
        .unwrap_err();
    assert_eq!(e.key, "env.reward.position", "{e}");
    assert!(
        e.message.contains("norm") && e.message.contains("squared"),
        "{e}"
    );
}

fn setup(gamma: f64) -> ProbeSetup {
    ProbeSetup {
        env: EnvConfig::default(),
        steps: 170,
        gamma,
        kappa: 0.5,
        pd: Pd::default(),
    }
}

#[test]
fn holding_scores_its_position_cost_alone() {
    // At rest and unforced the AUV stays put: every step costs (1-kappa) rho1 f(d).
    let discounted: f64 = (0..170).map(|t| 0.99f64.powi(t)).sum();
    for (reading, f) in [
        (RewardReading::SPEC, 0.02f64 * 0.02),
        (
            RewardReading {
                position: TermForm::Norm,
                ..RewardReading::SPEC
            },
            0.02,
        ),
    ] {
        let row = probe(&setup(0.99), reading, 0.02);
        assert!((row.hold.value + f * discounted).abs() < 1e-12, "{row:?}");
        assert!((row.hold.final_offset - 0.02).abs() < 1e-15);
    }
}

#[test]
fn under_the_spec_reward_holding_beats_closing_below_the_analytic_threshold() {
    // Closing by x costs at least kappa rho2 x / dt = 5 x (the speed term charges distance)
    // and saves at most 2 (1-kappa) rho1 d x per remaining step: with 170 undiscounted steps
    // holding wins below d* = 5 / 340 = 1.47 cm; at gamma = 0.99 (81.9 effective steps)
    // below 3.05 cm.
    for (gamma, hold_up_to, closes_from) in [(1.0, 0.014, 0.02), (0.99, 0.03, 0.04)] {
        let s = setup(gamma);
        let row = probe(&s, RewardReading::SPEC, hold_up_to);
        assert!(!row.closing_pays(), "gamma {gamma}: {row:?}");
        let row = probe(&s, RewardReading::SPEC, closes_from);
        assert!(row.closing_pays(), "gamma {gamma}: {row:?}");
        // It closes only part of the way: the optimum still keeps centimetres.
        assert!(row.best_close().final_offset > 0.01, "{row:?}");
    }
    // Charging the distance itself instead of its square makes closing pay from 1 cm, to
    // within a millimetre.
    let norm = RewardReading {
        position: TermForm::Norm,
        ..RewardReading::SPEC
    };
    let row = probe(&setup(0.99), norm, 0.01);
    assert!(row.closing_pays(), "{row:?}");
    assert!(row.best_close().final_offset < 1e-3, "{row:?}");
}
