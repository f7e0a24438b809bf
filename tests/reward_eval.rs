//! An actor trained under another reward reading is also scored under the SPEC reward
//! (issue 34): the runner's evaluation records it, the report reads it back and shows it.

mod common;

use common::tiny::Tiny;

use auvtrack::config::Config;
use auvtrack::env::{EnvConfig, Pd, RewardReading, Start, TermForm};
use auvtrack::record::load_actor;
use auvtrack::report::controllers::eval_episodes;
use auvtrack::report::runs::discover;
use auvtrack::train::{evaluate, EvalOptions};

fn tiny() -> String {
    Tiny {
        p: &[0.0],
        steps: 50,
        width: 16,
        batch: 16,
        capacity: 200,
        episodes: 6,
        trajectory_every: Some(0),
        eval_p: &[0.0],
        tail: "[[variant]]\nname = \"spec\"\n[[variant]]\nname = \"speed-squared\"\nenv.reward.speed = \"squared\"\n",
        ..Tiny::default()
    }.toml()
}

#[test]
fn the_evaluation_evaluates_the_actor_under_the_spec_reward_too() {
    let (dir, spec) = common::spec_file(&tiny());
    let results = dir.path().join("results");
    common::run_ok(&spec, &results, "1");
    let runs = discover(&results.join("tiny")).unwrap();
    assert_eq!(runs.len(), 2);
    for run in &runs {
        let cfg: &Config = run.config.as_ref().unwrap();
        let episodes = eval_episodes(run, 0.0).unwrap();
        assert_eq!(episodes.len(), 3);
        // The same actor evaluated again with the SPEC reward: the reward never feeds back into
        // the dynamics or the random streams, so the episodes are the very same.
        let mut actor = load_actor(&run.dir, &cfg.agent.actor_hidden).unwrap();
        let spec_env = EnvConfig {
            reward: RewardReading::SPEC,
            ..cfg.env.clone()
        };
        let opts = EvalOptions {
            p: 0.0,
            episodes: 3,
            start: Start::Test,
            seed: cfg.seed,
        };
        let (again, _) = evaluate(&mut actor, &spec_env, &cfg.eval, opts, None).unwrap();
        if run.variant.as_deref() == Some("spec") {
            assert!(cfg.env.reward.is_spec());
            assert!(episodes.iter().all(|e| e.return_spec.is_none()));
            for (e, a) in episodes.iter().zip(&again) {
                assert_eq!(e.return_, a.return_);
            }
        } else {
            assert_eq!(cfg.env.reward.speed, TermForm::Squared);
            for (e, a) in episodes.iter().zip(&again) {
                assert_eq!(e.return_spec, Some(a.return_));
                assert_ne!(e.return_, a.return_, "the reading's own return differs");
                assert_eq!(e.steady_state_error_y, a.steady_state_error_y);
            }
        }
    }
    // The report's Table 3 gains a column of SPEC-reward returns only here, where readings mix.
    let out = std::process::Command::new(common::bin())
        .args(["report"])
        .arg(results.join("tiny"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", common::stderr(&out));
    let table3 = std::fs::read_to_string(results.join("tiny").join("table3.md")).unwrap();
    assert!(table3.contains("return under the SPEC reward"), "{table3}");
}

#[test]
fn the_pd_under_another_reading_keeps_the_spec_return_of_the_spec_reading() {
    // Independent of any training: the PD's SPEC-reward return is the same whatever reading
    // its episodes were priced in, and each reading's own return is its own.
    let cfg = Config::default();
    let opts = EvalOptions {
        p: 0.0,
        episodes: 2,
        start: Start::Test,
        seed: 3,
    };
    let run = |reward: RewardReading| {
        let env = EnvConfig {
            reward,
            ..cfg.env.clone()
        };
        let mut pd = Pd::default();
        evaluate(&mut pd, &env, &cfg.eval, opts, None).unwrap()
    };
    let (spec, spec_report) = run(RewardReading::SPEC);
    assert!(spec_report.return_spec_mean.is_none());
    for reading in RewardReading::all().into_iter().skip(1) {
        let (eps, report) = run(reading);
        for (e, s) in eps.iter().zip(&spec) {
            assert_eq!(e.return_spec, Some(s.return_), "{}", reading.label());
            assert_ne!(e.return_, s.return_, "{}", reading.label());
        }
        assert_eq!(report.return_spec_mean, Some(spec_report.return_mean));
    }
}
