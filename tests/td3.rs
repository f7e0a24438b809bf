//! TD3's additions to the learner and LAP's loss: target policy smoothing (clipped noise on
//! the target action only), the actor and the targets updated on every second critic update
//! (counted), the Huber loss's gradient by finite differences on both sides of its threshold,
//! and with smoothing and delay off, the bytes today's twin-critic runs were made with.

mod common;

use auvtrack::agent::{AgentConfig, Batch, CriticLoss, Ddpg, TwinTdError};
use auvtrack::nn::AdamConfig;
use common::learner::{assert_close, no_noise, random_batch, small_config, H};
use common::tiny::Tiny;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// TD3's mechanics on small concat critics (frozen optimisers).
fn td3(std: f64, clip: f64, delay: usize) -> AgentConfig {
    AgentConfig {
        twin_critics: true,
        target_noise: std,
        target_noise_clip: clip,
        policy_delay: delay,
        ..small_config(vec![], vec![], vec![6, 5])
    }
}

/// Q_p(s, a) of `agent`'s critic layers for parameters `p`.
fn q(agent: &Ddpg<f64>, p: &[f64], s: &[f64], a: &[f64]) -> Vec<f64> {
    let (critic, _) = agent.critic();
    let mut cb = critic.buffers::<f64>(s.len() / auvtrack::env::STATE_DIM);
    critic.forward(p, s, a, &mut cb);
    cb.q().to_vec()
}

/// mu'(s') of `agent`'s target actor.
fn target_actions(agent: &Ddpg<f64>, b: &Batch<f64>) -> Vec<f64> {
    let net = &agent.actor().net;
    let mut ab = net.buffers::<f64>(b.len());
    net.forward(agent.targets().0, &[&b.next_states], &mut ab);
    ab.output().to_vec()
}

/// y = r + gamma min(Q'_1, Q'_2)(s', a'), a' = clip(mu'(s') + clip(std eps, -c, c), -1, 1),
/// eps ~ N(0, 1) drawn from `noise` one per action component in storage order.
fn smoothed_y(
    agent: &Ddpg<f64>,
    b: &Batch<f64>,
    noise: &mut dyn Rng,
    std: f64,
    clip: f64,
) -> Vec<f64> {
    let a: Vec<f64> = target_actions(agent, b)
        .into_iter()
        .map(|a| {
            let eps: f64 = noise.sample(StandardNormal);
            (a + (std * eps).clamp(-clip, clip)).clamp(-1.0, 1.0)
        })
        .collect();
    let q1 = q(agent, agent.targets().1, &b.next_states, &a);
    let q2 = q(agent, agent.twin_critic().unwrap().1, &b.next_states, &a);
    let gamma = agent.config().gamma;
    (0..b.len())
        .map(|i| b.rewards[i] + gamma * q1[i].min(q2[i]))
        .collect()
}

#[test]
fn target_smoothing_noise_is_clipped_and_reaches_the_target_action_only() {
    let (std, clip) = (1.0, 0.3);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut agent = Ddpg::<f64>::new(td3(std, clip, 1), &mut rng);
    let b = random_batch(agent.config().batch_size, &mut rng);
    let reference = agent.clone();
    let mut noise = ChaCha8Rng::seed_from_u64(22);
    let mut same_noise = noise.clone();
    let td = agent
        .update(&b, None, CriticLoss::Squared, &mut noise)
        .td_errors
        .to_vec();

    // delta = y - Q(s, a) with the batch's own actions: no noise on the online critic's input.
    let y = smoothed_y(&reference, &b, &mut same_noise, std, clip);
    let q_sa = q(&reference, reference.critic().1, &b.states, &b.actions);
    for i in 0..b.len() {
        assert_close("delta", i, td[i], y[i] - q_sa[i]);
    }
    // The update drew exactly one normal per target-action component.
    assert_eq!(noise, same_noise);
    // The clip and the noise both mattered here, so the check above saw them.
    let unclipped = smoothed_y(&reference, &b, &mut ChaCha8Rng::seed_from_u64(22), std, 1e9);
    let noiseless = smoothed_y(
        &reference,
        &b,
        &mut ChaCha8Rng::seed_from_u64(22),
        0.0,
        clip,
    );
    let differs = |u: &[f64]| u.iter().zip(&y).any(|(u, y)| (u - y).abs() > 1e-6);
    assert!(differs(&unclipped) && differs(&noiseless));

    // The actor ascends mean Q(s, mu(s)) on noiseless actions: its gradient by finite differences.
    let actor_objective = |params: &[f64]| {
        let net = &reference.actor().net;
        let mut ab = net.buffers::<f64>(b.len());
        net.forward(params, &[&b.states], &mut ab);
        -q(&reference, reference.critic().1, &b.states, ab.output())
            .iter()
            .sum::<f64>()
            / b.len() as f64
    };
    let grads = agent.gradients().0.to_vec();
    let mut p = reference.actor().params.clone();
    for (i, &g) in grads.iter().enumerate() {
        let orig = p[i];
        p[i] = orig + H;
        let up = actor_objective(&p);
        p[i] = orig - H;
        let down = actor_objective(&p);
        p[i] = orig;
        assert_close("actor", i, g, (up - down) / (2.0 * H));
    }
}

#[test]
fn without_target_noise_the_learner_draws_nothing() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let mut agent = Ddpg::<f64>::new(td3(0.0, 0.5, 1), &mut rng);
    let b = random_batch(agent.config().batch_size, &mut rng);
    let mut noise = no_noise();
    agent.update(&b, None, CriticLoss::Squared, &mut noise);
    assert_eq!(noise, no_noise());
}

#[test]
fn the_actor_and_every_target_learn_on_every_second_critic_update() {
    let learning = AdamConfig {
        lr: 1e-3,
        ..AdamConfig::default()
    };
    let cfg = AgentConfig {
        actor_optimizer: learning,
        critic_optimizer: learning,
        ..td3(0.2, 0.5, 2)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(24);
    let mut agent = Ddpg::<f64>::new(cfg, &mut rng);
    let b = random_batch(agent.config().batch_size, &mut rng);
    let mut noise = ChaCha8Rng::seed_from_u64(25);
    let snapshot = |a: &Ddpg<f64>| {
        let (actor_t, critic_t) = a.targets();
        let (twin, twin_t) = a.twin_critic().unwrap();
        [
            a.actor().params.clone(),
            actor_t.to_vec(),
            critic_t.to_vec(),
            twin_t.to_vec(),
            a.critic().1.to_vec(),
            twin.to_vec(),
        ]
    };
    let mut actor_updates = 0;
    for update in 1..=8 {
        let before = snapshot(&agent);
        let actor_q = agent
            .update(&b, None, CriticLoss::Squared, &mut noise)
            .actor_q;
        let after = snapshot(&agent);
        let changed: Vec<bool> = before.iter().zip(&after).map(|(x, y)| x != y).collect();
        let delayed = update % 2 == 0;
        assert_eq!(
            changed,
            [delayed, delayed, delayed, delayed, true, true],
            "update {update}: actor, its target, both critic targets, both critics"
        );
        assert_eq!(actor_q.is_some(), delayed, "update {update}");
        actor_updates += usize::from(actor_q.is_some());
    }
    assert_eq!(actor_updates, 4);
}

/// mean huber_k(y - Q_p(s, a)).
fn huber_loss(agent: &Ddpg<f64>, p: &[f64], y: &[f64], b: &Batch<f64>, k: f64) -> f64 {
    let q = q(agent, p, &b.states, &b.actions);
    let huber = |d: f64| {
        if d.abs() <= k {
            0.5 * d * d
        } else {
            k * (d.abs() - 0.5 * k)
        }
    };
    (0..b.len()).map(|i| huber(y[i] - q[i])).sum::<f64>() / b.len() as f64
}

#[test]
fn the_huber_loss_gradient_matches_finite_differences_below_and_above_its_threshold() {
    let cfg = AgentConfig {
        batch_size: 12,
        ..small_config(vec![4], vec![3], vec![6])
    };
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    let mut agent = Ddpg::<f64>::new(cfg, &mut rng);
    let b = random_batch(12, &mut rng);
    let reference = agent.clone();
    // Frozen optimisers and targets equal to the weights: an update changes nothing, so the
    // first gives the TD errors and fixes the threshold between them.
    let delta = agent
        .update(&b, None, CriticLoss::Squared, &mut no_noise())
        .td_errors
        .to_vec();
    let mut sizes: Vec<f64> = delta.iter().map(|d| d.abs()).collect();
    sizes.sort_by(f64::total_cmp);
    let k = 0.5 * (sizes[5] + sizes[6]);
    let below = delta.iter().filter(|d| d.abs() < k).count();
    assert_eq!((below, delta.len() - below), (6, 6));

    let out = agent.update(
        &b,
        None,
        CriticLoss::Huber { threshold: k },
        &mut no_noise(),
    );
    let y: Vec<f64> = {
        let q_sa = q(&reference, reference.critic().1, &b.states, &b.actions);
        delta.iter().zip(&q_sa).map(|(d, q)| d + q).collect()
    };
    let p = reference.critic().1.to_vec();
    assert_close(
        "loss",
        0,
        out.critic_loss,
        huber_loss(&reference, &p, &y, &b, k),
    );
    let grads = agent.gradients().1.to_vec();
    assert!(grads.iter().any(|g| g.abs() > 1e-4));
    let mut probe = p.clone();
    for (i, &g) in grads.iter().enumerate() {
        probe[i] = p[i] + H;
        let up = huber_loss(&reference, &probe, &y, &b, k);
        probe[i] = p[i] - H;
        let down = huber_loss(&reference, &probe, &y, &b, k);
        probe[i] = p[i];
        assert_close("critic", i, g, (up - down) / (2.0 * H));
    }
}

/// With m above every |delta|, PAL is Huber below its threshold (lambda = m^alpha cancels
/// m^alpha delta): both critics of a twin learner get the same gradients either way, which
/// they do only if each critic's step reads its own forward pass (PAL's twin goes first).
#[test]
fn pal_far_above_every_td_error_gives_both_critics_hubers_gradients() {
    let reference = Ddpg::<f64>::new(td3(0.2, 0.5, 2), &mut ChaCha8Rng::seed_from_u64(7));
    let b = random_batch(
        reference.config().batch_size,
        &mut ChaCha8Rng::seed_from_u64(8),
    );
    let step = |loss| {
        let mut a = reference.clone();
        a.update(&b, None, loss, &mut ChaCha8Rng::seed_from_u64(9));
        (
            a.gradients().1.to_vec(),
            a.twin_gradients().unwrap().to_vec(),
        )
    };
    let m = 1e3;
    let (huber, pal) = (
        step(CriticLoss::Huber { threshold: m }),
        step(CriticLoss::Pal {
            threshold: m,
            alpha: 0.4,
        }),
    );
    for (which, (h, p)) in [("first", (&huber.0, &pal.0)), ("twin", (&huber.1, &pal.1))] {
        assert!(h.iter().any(|g| g.abs() > 1e-6), "{which}: no gradient");
        for (i, (g, want)) in p.iter().zip(h.iter()).enumerate() {
            assert!(
                (g - want).abs() <= 1e-12 * want.abs().max(1e-9),
                "{which} critic, parameter {i}: {g} against {want}"
            );
        }
    }
}

#[test]
fn a_twin_learner_reports_the_larger_td_error_when_asked() {
    let base = td3(0.0, 0.5, 1);
    let larger_cfg = AgentConfig {
        twin_td_error: TwinTdError::Larger,
        ..base.clone()
    };
    let (mut took_twin, mut took_first) = (0, 0);
    for seed in 0..8 {
        let reference = Ddpg::<f64>::new(base.clone(), &mut ChaCha8Rng::seed_from_u64(seed));
        let mut first = reference.clone();
        // The same weights under the other rule (initialisation does not read it).
        let mut larger = Ddpg::<f64>::new(larger_cfg.clone(), &mut ChaCha8Rng::seed_from_u64(seed));
        assert_eq!(larger.critic().1, reference.critic().1);
        let b = random_batch(base.batch_size, &mut ChaCha8Rng::seed_from_u64(100 + seed));
        let update = |a: &mut Ddpg<f64>| {
            a.update(&b, None, CriticLoss::Squared, &mut no_noise())
                .td_errors
                .to_vec()
        };
        let (d1, d) = (update(&mut first), update(&mut larger));
        // The twin's own errors on the same targets y = d1 + Q_1(s, a).
        let q1 = q(&reference, reference.critic().1, &b.states, &b.actions);
        let q2 = q(
            &reference,
            reference.twin_critic().unwrap().0,
            &b.states,
            &b.actions,
        );
        for i in 0..b.len() {
            let d2 = d1[i] + q1[i] - q2[i];
            let twin_larger = d2.abs() > d1[i].abs();
            assert_close("delta", i, d[i], if twin_larger { d2 } else { d1[i] });
            took_twin += usize::from(twin_larger);
            took_first += usize::from(!twin_larger);
        }
    }
    assert!(
        took_twin > 0 && took_first > 0,
        "twin {took_twin}, first {took_first}"
    );
}

/// The tiny spec of `tests/precision.rs` in bf16 with twin critics and TD3's other two changes
/// written out at "off", under uniform and adaptive replay.
fn twin_spec() -> Tiny {
    Tiny {
        algorithms: &["ddpg", "aerdpg"],
        agent: "precision = \"bf16\"\ntwin_critics = true\ntarget_noise = 0.0\npolicy_delay = 1\n",
        ..Tiny::default()
    }
}

/// SHA-256 of `twin_spec()`'s run files (without the two "off" keys) made by the code before
/// target smoothing and the policy delay existed (commit 933a2dc; bf16 runs give the same
/// bytes on every x86-64 with FMA).
const TWIN_BEFORE: [(&str, [(&str, &str); 6]); 2] = [
    (
        "67b238ffe172",
        [
            (
                "config.json",
                "d0b476ce75254b5e3b7c860c46cd339cdee85770b4123e2b088ef7b2de63f41a",
            ),
            (
                "episodes.parquet",
                "425638fe74fa447db0b39b83da729e6198ffae0b2e9fb9962668a1e959dc090c",
            ),
            (
                "eval.parquet",
                "b74de505996331e6cc1a7057a6b168b119a6b805c3441a78c735f95a9752ebf4",
            ),
            (
                "actor.f32",
                "2806400230b04848a6f5f7d21f7ba3db7ff9c8b9f209c4e1a7182b87694f39c8",
            ),
            (
                "critic.f32",
                "8facb6edd77fac5dea1ed535f3aa49d2306027a55d16254056507f28b55ad076",
            ),
            (
                "episodes.mcap",
                "113e9fa4939eb0f060492c5b442242b7ea3702d485b666f92649231a6faece99",
            ),
        ],
    ),
    (
        "e94d6b4cde06",
        [
            (
                "config.json",
                "d3bc885406b2a3f5c3321fda2451c58963587f4976341a9b5e5ee8d1a22f64e3",
            ),
            (
                "episodes.parquet",
                "e420ae2d5c91af49b8ba836e5b816d3ed2d35bdf136d9803582acc573c6c5243",
            ),
            (
                "eval.parquet",
                "f341f08f659d39c77818811b0f1ac59e088e76cd1366f2f53544fbbc0022f7f6",
            ),
            (
                "actor.f32",
                "f31200dcb5c13056440b32cb427a6d920b9f4bd1f0d2b5ce9eadb18169f0b362",
            ),
            (
                "critic.f32",
                "9dd97c20479662f1603eb775466a587ceb69e33646660ab38ff110e219eb1e5f",
            ),
            (
                "episodes.mcap",
                "5faab414bca0675c82410907b7b7974cf721927eb6cdc38662b2e60d09a168f6",
            ),
        ],
    ),
];

#[test]
fn with_smoothing_and_delay_off_twin_critic_runs_give_the_bytes_they_always_gave() {
    if !std::arch::is_x86_feature_detected!("fma") {
        eprintln!("skipped: without FMA the stored (fused) bytes cannot be made");
        return;
    }
    let (dir, spec) = common::spec_file(&twin_spec().toml());
    let results = dir.path().join("results");
    common::run_ok(&spec, &results, "2");
    for (id, files) in TWIN_BEFORE {
        let run = results.join("tiny").join(id);
        for (file, want) in files {
            let got = auvtrack::experiment::run_dir::file_sha256(&run.join(file)).unwrap();
            assert_eq!(got, want, "{id}/{file} differs from the pre-TD3 code's");
        }
    }
}

#[test]
fn td3_under_uniform_and_lap_replay_trains_records_its_keys_and_is_named_so() {
    let spec = Tiny {
        algorithms: &["ddpg", "lap"],
        // The learner below the critic keys, which refine it all the same.
        agent: "learner = \"td3\"\n",
        ..Tiny::default()
    }
    .toml();
    let (dir, spec) = common::spec_file(&spec);
    let results = dir.path().join("results");
    common::run_ok(&spec, &results, "2");
    let exp = results.join("tiny");
    let runs = common::run_dirs(&exp);
    assert_eq!(runs.len(), 2);
    assert!(runs.iter().all(|r| r.join("DONE").exists()));
    let read = |r: &std::path::PathBuf| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(r.join("config.json")).unwrap()).unwrap()
    };
    let cfg = runs
        .iter()
        .map(read)
        .find(|c| c["config"]["algorithm"] == "lap")
        .unwrap();
    let agent = &cfg["config"]["agent"];
    // The learner's keys are written out, not its name; the spec's own critic keys, though
    // written above the learner, refine it.
    assert_eq!(agent["twin_critics"], true);
    assert_eq!(agent["target_noise"], 0.2);
    assert_eq!(agent["policy_delay"], 2);
    assert_eq!(agent["twin_td_error"], "larger");
    assert_eq!(agent["critic_joint_hidden"], serde_json::json!([64]));
    assert!(agent.get("learner").is_none());

    // The report names each cell by its learner and sampler; the CSV keeps the spec's names.
    let out = std::process::Command::new(common::bin())
        .arg("report")
        .arg(&exp)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", common::stderr(&out));
    let table = std::fs::read_to_string(exp.join("table2.md")).unwrap();
    assert!(table.contains("| TD3 + uniform |"), "{table}");
    assert!(table.contains("| TD3 + LAP |"), "{table}");
    assert!(!table.contains("| DDPG |"), "{table}");
    let csv = std::fs::read_to_string(exp.join("table2.csv")).unwrap();
    assert!(csv.contains("\nlap,") && csv.contains("\nddpg,"), "{csv}");
    // LAP is compared with uniform replay in the improvement table.
    let improvement = std::fs::read_to_string(exp.join("improvement.md")).unwrap();
    assert!(improvement.contains("P(A > X)"), "{improvement}");
    assert!(
        improvement.contains("| TD3 + LAP | TD3 + uniform |"),
        "{improvement}"
    );
    let csv = std::fs::read_to_string(exp.join("improvement.csv")).unwrap();
    assert!(
        csv.starts_with("p,first,other,") || csv.contains(",first,other,"),
        "{csv}"
    );
    assert!(csv.contains("lap,ddpg,"), "{csv}");
}
