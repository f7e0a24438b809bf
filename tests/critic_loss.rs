//! The critic's loss as a key of its own (`agent.critic_loss`, issue 47): PAL's gradient
//! against finite differences, PAL under uniform sampling against LAP + Huber under LAP's
//! law (Fujimoto, Meger and Precup 2020, SPEC §4), the algorithms' own losses keeping their
//! run ids, and the key's validation.

mod common;

use auvtrack::agent::{CriticLoss, LossKind};
use auvtrack::config::Config;
use auvtrack::experiment::plan::run_id;
use auvtrack::replay::{Algorithm, Lap, ReplayConfig, Sampler};

/// PAL's loss term and gradient of one sample at `delta`, in a batch whose TD errors are
/// `batch` (which fix lambda).
fn pal(m: f64, alpha: f64, batch: &[f64], delta: f64) -> (f64, f64) {
    let loss = CriticLoss::Pal {
        threshold: m,
        alpha,
    };
    loss.for_batch::<f64>(batch.len(), &[batch]).of(delta, 1.0)
}

#[test]
fn pal_gradient_matches_finite_differences_below_and_above_m() {
    let (m, alpha) = (0.5, 0.4);
    let batch = [0.3, -1.7, 2.3, -0.05];
    let n = batch.len() as f64;
    for delta in [0.3, -0.2, 0.01, 1.7, -2.3, 4.0] {
        // The batch's mean loss as a function of Q, with y fixed: delta = y - Q, so d/dQ is
        // -d/d(delta); lambda is a constant of the batch.
        let h = 1e-6;
        let mean = |d: f64| pal(m, alpha, &batch, d).0 / n;
        let numeric = -(mean(delta + h) - mean(delta - h)) / (2.0 * h);
        let analytic = pal(m, alpha, &batch, delta).1;
        assert!(
            (numeric - analytic).abs() <= 1e-7 * analytic.abs().max(1e-3),
            "delta {delta}: {analytic} against {numeric}"
        );
    }
    // Below m the gradient is m^alpha delta / (n lambda), above it m |delta|^alpha sign(delta)
    // / (n lambda), lambda = mean max(|delta_j|, m)^alpha.
    let lambda = batch
        .iter()
        .map(|d: &f64| d.abs().max(m).powf(alpha))
        .sum::<f64>()
        / n;
    let below = -(m.powf(alpha) * 0.3) / (n * lambda);
    let above = -(m * 2.3f64.powf(alpha)) / (n * lambda);
    assert!((pal(m, alpha, &batch, 0.3).1 - below).abs() < 1e-15);
    assert!((pal(m, alpha, &batch, 2.3).1 - above).abs() < 1e-15);
}

/// The LAP sampler holding `deltas` as the priorities of slots 0..n.
fn lap_holding(deltas: &[f64], m: f64, alpha: f64) -> Lap {
    let cfg = ReplayConfig {
        capacity: deltas.len(),
        lap_min_priority: m,
        lap_alpha: alpha,
        ..ReplayConfig::default()
    };
    let mut lap = Lap::new(&cfg);
    for slot in 0..deltas.len() {
        lap.on_insert(slot, slot + 1);
    }
    let td: Vec<f32> = deltas.iter().map(|&d| d as f32).collect();
    lap.update_priorities(&(0..deltas.len()).collect::<Vec<_>>(), &td);
    lap
}

/// On a fixed set of TD errors: PAL's mean gradient under uniform sampling of the set, and
/// the expected gradient of LAP + Huber, a batch of n draws by LAP's law P(i) (the sampler's).
/// The errors are rounded to f32 first, as the learner hands them to the sampler.
fn pal_and_lap(deltas: &[f64], m: f64, alpha: f64) -> (f64, f64) {
    let deltas: &[f64] = &deltas.iter().map(|&d| d as f32 as f64).collect::<Vec<_>>();
    let n = deltas.len();
    let pal = CriticLoss::Pal {
        threshold: m,
        alpha,
    }
    .for_batch::<f64>(n, &[deltas]);
    let pal_grad: f64 = deltas.iter().map(|&d| pal.of(d, 1.0).1).sum();
    let lap = lap_holding(deltas, m, alpha);
    let huber = CriticLoss::Huber { threshold: m }.for_batch::<f64>(n, &[]);
    let lap_grad: f64 = (deltas.iter().enumerate())
        .map(|(i, &d)| n as f64 * lap.probability(i) * huber.of(d, 1.0).1)
        .sum();
    (pal_grad, lap_grad)
}

#[test]
fn pal_under_uniform_sampling_is_lap_with_huber_in_expectation() {
    // Exactly, in f64, where every step is exact: m = 1 and alpha = 1/2 make the priorities
    // max(|delta|, 1)^(1/2) = 1, 1, 2, 4 (sum 8, lambda 2) and every product dyadic.
    let deltas = [0.5, -0.25, 4.0, -16.0];
    let (pal, lap) = pal_and_lap(&deltas, 1.0, 0.5);
    assert_eq!(pal, lap);
    // By hand: -(1 * 0.5 + 1 * -0.25 + 2 * 1 + 4 * -1) / 8 = 1.75 / 8.
    assert_eq!(pal, 0.21875);

    // At the run's constants (m = 0.01, alpha = 0.4) on TD errors of every size, to rounding.
    let deltas = [
        0.003, -0.008, 0.012, -0.04, 0.09, -0.2, 0.5, -1.3, 0.0, 0.0099,
    ];
    let (pal, lap) = pal_and_lap(&deltas, 0.01, 0.4);
    assert!(
        (pal - lap).abs() <= 1e-12 * lap.abs(),
        "{pal} against {lap}"
    );
    // And not the mean squared error's, nor Huber's under uniform sampling.
    let n = deltas.len();
    let huber = CriticLoss::Huber { threshold: 0.01 }.for_batch::<f64>(n, &[]);
    let uniform_huber: f64 = deltas.iter().map(|&d| huber.of(d, 1.0).1).sum();
    assert!((uniform_huber - lap).abs() > 1e-3 * lap.abs());
}

#[test]
fn pal_takes_lambda_from_the_larger_of_two_critics_errors() {
    let (m, alpha) = (0.1, 0.4);
    let (first, twin) = ([0.05, -2.0, 0.3], [-0.5, 1.0, 0.01]);
    let both = CriticLoss::Pal {
        threshold: m,
        alpha,
    }
    .for_batch::<f64>(3, &[&first, &twin]);
    let larger = [-0.5, -2.0, 0.3];
    let alone = CriticLoss::Pal {
        threshold: m,
        alpha,
    }
    .for_batch::<f64>(3, &[&larger]);
    for d in first {
        assert_eq!(both.of(d, 1.0), alone.of(d, 1.0));
    }
}

fn config(algorithm: Algorithm, loss: Option<LossKind>) -> Config {
    let mut cfg = Config {
        algorithm,
        ..Config::default()
    };
    cfg.agent.critic_loss = loss;
    cfg
}

#[test]
fn each_algorithm_keeps_its_own_loss_and_its_run_id() {
    let resolved = |a, l| config(a, l).critic_loss();
    let m = ReplayConfig::default().lap_min_priority;
    for a in [Algorithm::Ddpg, Algorithm::PerDdpg, Algorithm::Aerdpg] {
        assert_eq!(resolved(a, None), CriticLoss::Squared);
        assert_eq!(
            run_id(&config(a, Some(LossKind::Mse))),
            run_id(&config(a, None))
        );
        assert_ne!(
            run_id(&config(a, Some(LossKind::Huber))),
            run_id(&config(a, None))
        );
    }
    assert_eq!(
        resolved(Algorithm::Lap, None),
        CriticLoss::Huber { threshold: m }
    );
    assert_eq!(
        resolved(Algorithm::Lap, Some(LossKind::Mse)),
        CriticLoss::Squared
    );
    let lap = |l| run_id(&config(Algorithm::Lap, l));
    assert_eq!(lap(Some(LossKind::Huber)), lap(None));
    assert_ne!(lap(Some(LossKind::Mse)), lap(None));
    assert_eq!(
        resolved(Algorithm::Ddpg, Some(LossKind::Pal)),
        CriticLoss::Pal {
            threshold: m,
            alpha: 0.4
        }
    );
    // The recorded config names a loss only where it is not the algorithm's own.
    let recorded = config(Algorithm::Lap, Some(LossKind::Huber)).recorded();
    assert!(recorded["agent"].get("critic_loss").is_none());
    let recorded = config(Algorithm::Ddpg, Some(LossKind::Pal)).recorded();
    assert_eq!(recorded["agent"]["critic_loss"], "pal");
}

#[test]
fn a_bad_loss_is_refused_naming_the_file_the_key_and_what_is_allowed() {
    let spec = common::tiny::Tiny {
        agent: "critic_loss = \"l1\"\n",
        ..Default::default()
    };
    let (dir, spec) = common::spec_file(&spec.toml());
    let results = dir.path().join("results");
    let out = common::run(&spec, &results, "1", &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = common::stderr(&out);
    let file = spec.file_name().unwrap().to_str().unwrap();
    for word in [file, "agent.critic_loss", "l1", "mse", "huber", "pal"] {
        assert!(err.contains(word), "{err} lacks {word:?}");
    }
    assert!(!results.exists(), "a refused spec wrote results");
}

#[test]
fn a_pal_run_trains_and_differs_from_the_mse_run() {
    let spec = common::tiny::Tiny {
        name: "pal",
        algorithms: &["ddpg"],
        steps: 50,
        width: 16,
        batch: 16,
        capacity: 100,
        episodes: 4,
        learning_starts: Some(100),
        trajectory_every: Some(0),
        eval_episodes: 1,
        eval_p: &[0.0],
        agent: "learner = \"td3\"\n",
        tail: "[[variant]]\nname = \"mse\"\n[[variant]]\nname = \"pal\"\nagent.critic_loss = \"pal\"\n",
        ..Default::default()
    };
    let (dir, spec) = common::spec_file(&spec.toml());
    let results = dir.path().join("results");
    let out = common::run(&spec, &results, "2", &[]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let runs = common::run_dirs(&results.join("pal"));
    assert_eq!(runs.len(), 2);
    let actors: Vec<Vec<u8>> = (runs.iter())
        .map(|r| std::fs::read(r.join("actor.f32")).unwrap())
        .collect();
    assert_ne!(actors[0], actors[1], "the loss changed nothing");
    let configs: Vec<String> = (runs.iter())
        .map(|r| std::fs::read_to_string(r.join("config.json")).unwrap())
        .collect();
    assert_eq!(
        configs
            .iter()
            .filter(|c| c.contains("\"critic_loss\""))
            .count(),
        1
    );
}
