//! Spec parsing, validation with locations, expansion and run identity.

use std::path::{Path, PathBuf};

use auvtrack::experiment::plan::{canonical_json, run_id};
use auvtrack::experiment::{expand, Spec, SpecError};
use auvtrack::replay::Algorithm;
use sha2::Digest;

mod common;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn err(text: &str) -> SpecError {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "bad.toml", text);
    match Spec::load(&p).and_then(|s| expand(&s).map(|_| s)) {
        Ok(_) => panic!("spec should be rejected:\n{text}"),
        Err(e) => e,
    }
}

fn repo_spec(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments")
        .join(name)
}

#[test]
fn every_committed_spec_loads_and_expands() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            // A robustness spec is not a sweep (`auvtrack robustness`): it loads as one.
            let text = std::fs::read_to_string(&path).unwrap();
            if text.lines().any(|l| l.trim() == "[robustness]") {
                auvtrack::robustness::RobustnessSpec::load(&path)
                    .unwrap_or_else(|e| panic!("{e:#}"));
                let e = Spec::load(&path).unwrap_err().to_string();
                assert!(e.contains("auvtrack robustness"), "{e}");
                continue;
            }
            let spec = Spec::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let runs = expand(&spec).unwrap_or_else(|e| panic!("{e}"));
            assert!(!runs.is_empty(), "{}", path.display());
            seen += 1;
        }
    }
    assert!(seen >= 10, "only {seen} specs under {}", dir.display());
}

/// Stage 2 of the fidelity study reuses stage 1's chosen cell by id: its 10 TD3 x |eta| runs at
/// AER and p = 0 are among stage 2's 90 (the paper's grid of samplers x p), and so are found
/// done, and those are its only runs stage 1 has.
#[test]
fn fidelity_stage_2_holds_stage_1s_chosen_runs_by_id() {
    let ids = |name: &str, variant: Option<&str>| -> Vec<String> {
        let runs = expand(&Spec::load(&repo_spec(name)).unwrap()).unwrap();
        let mut ids: Vec<String> = runs
            .into_iter()
            .filter(|r| variant.is_none() || r.variant.as_deref() == variant)
            .map(|r| r.id)
            .collect();
        ids.sort();
        ids
    };
    let (stage1_all, chosen) = (
        ids("fidelity-p0.toml", None),
        ids("fidelity-p0.toml", Some("td3-norm")),
    );
    let stage2 = ids("fidelity-table2.toml", None);
    assert_eq!((stage1_all.len(), chosen.len(), stage2.len()), (50, 10, 90));
    let shared: Vec<&String> = stage2.iter().filter(|id| stage1_all.contains(id)).collect();
    assert_eq!(shared, chosen.iter().collect::<Vec<_>>());
}

#[test]
fn table2_and_smoke_expand_to_the_paper_grid() {
    let spec = Spec::load(&repo_spec("table2.toml")).unwrap();
    let runs = expand(&spec).unwrap();
    assert_eq!(runs.len(), 3 * 3 * 10);
    for algo in Algorithm::PAPER {
        for p in [0.0, 0.25, 0.5] {
            let cell: Vec<_> = runs
                .iter()
                .filter(|r| r.config.algorithm == algo && r.config.env.p == p)
                .collect();
            assert_eq!(cell.len(), 10);
            let mut seeds: Vec<u64> = cell.iter().map(|r| r.config.seed).collect();
            seeds.sort();
            assert_eq!(seeds, (0..10).collect::<Vec<_>>());
        }
    }
    assert!(runs
        .iter()
        .all(|r| r.config.train.episodes == 2000 && r.config.env.steps_per_episode == 200));
    let smoke = expand(&Spec::load(&repo_spec("smoke.toml")).unwrap()).unwrap();
    assert_eq!(smoke.len(), 9);
    assert_eq!(Spec::load(&repo_spec("smoke.toml")).unwrap().name, "smoke");
}

#[test]
fn grid_variants_and_extends_multiply() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "base.toml",
        r#"
[experiment]
name = "base"
seeds = [3, 5]
[grid]
algorithm = ["ddpg", "aerdpg"]
"env.p" = [0.0, 0.5]
[train]
episodes = 7
"#,
    );
    let child = write(
        dir.path(),
        "child.toml",
        r#"
extends = "base.toml"
[experiment]
name = "child"
[grid]
"env.p" = [0.25]
"replay.offset_b" = [0.0, 1e-6, 1e-5]
[[variant]]
name = "short"
"train.episodes" = 3
[[variant]]
name = "ramp"
replay.alpha = { shape = "step", end_episode = 2 }
"#,
    );
    let spec = Spec::load(&child).unwrap();
    assert_eq!(spec.name, "child");
    let runs = expand(&spec).unwrap();
    // 2 variants x (2 algorithms x 1 p x 3 b) x 2 seeds.
    assert_eq!(runs.len(), 2 * 2 * 3 * 2);
    assert!(runs.iter().all(|r| r.config.env.p == 0.25));
    let short: Vec<_> = runs
        .iter()
        .filter(|r| r.variant.as_deref() == Some("short"))
        .collect();
    assert_eq!(short.len(), 12);
    assert!(short.iter().all(|r| r.config.train.episodes == 3));
    let ramp: Vec<_> = runs
        .iter()
        .filter(|r| r.variant.as_deref() == Some("ramp"))
        .collect();
    assert!(ramp
        .iter()
        .all(|r| r.config.train.episodes == 7 && r.config.replay.alpha.end_episode == 2));
    let bs: std::collections::BTreeSet<String> = runs
        .iter()
        .map(|r| r.config.replay.offset_b.to_string())
        .collect();
    assert_eq!(bs.len(), 3);
    let seeds: std::collections::BTreeSet<u64> = runs.iter().map(|r| r.config.seed).collect();
    assert_eq!(seeds, [3, 5].into_iter().collect());
    // A spec without [[variant]] keeps the variants of the spec it extends.
    let grandchild = write(
        dir.path(),
        "grandchild.toml",
        "extends = \"child.toml\"\n[experiment]\nname = \"g\"\nseeds = 1\n",
    );
    let g = expand(&Spec::load(&grandchild).unwrap()).unwrap();
    assert_eq!(g.len(), 2 * 2 * 3);
    assert_eq!(
        g.iter()
            .filter(|r| r.variant.as_deref() == Some("ramp"))
            .count(),
        6
    );
}

#[test]
fn a_named_learner_is_its_keys_and_the_keys_beside_it_refine_it() {
    let dir = tempfile::tempdir().unwrap();
    let id = |name: &str, text: &str| {
        let spec = format!("[experiment]\nname = \"{name}\"\n{text}");
        let runs = expand(&Spec::load(&write(dir.path(), &format!("{name}.toml"), &spec)).unwrap());
        runs.unwrap().remove(0)
    };
    // The concat-critic DDPG is the three critic keys of results/ddpg-collapse: the same run.
    let named = id("named", "[agent]\nlearner = \"concat-critic-ddpg\"\n");
    let keys = id(
        "keys",
        "[agent]\ncritic_state_hidden = []\ncritic_action_hidden = []\ncritic_joint_hidden = [256, 256]\n",
    );
    assert_eq!(named.id, keys.id);
    // A key beside the learner refines it, written before or after it.
    for text in [
        "[agent]\nlearner = \"td3\"\ncritic_joint_hidden = [64]\n",
        "[agent]\ncritic_joint_hidden = [64]\nlearner = \"td3\"\n",
    ] {
        let a = id("refined", text).config.agent;
        assert_eq!(a.critic_joint_hidden, vec![64], "{text}");
        assert!(a.twin_critics && a.policy_delay == 2 && a.target_noise == 0.2);
    }
    // A variant naming `ddpg` undoes the spec's TD3: the plain SPEC run.
    let undone = id(
        "undone",
        "[agent]\nlearner = \"td3\"\n[[variant]]\nname = \"paper\"\nagent.learner = \"ddpg\"\n",
    );
    let plain = id("plain", "");
    assert_eq!(undone.id, plain.id);
    let td3 = id("td3", "[agent]\nlearner = \"td3\"\n");
    assert_ne!(td3.id, plain.id);
}

#[test]
fn ids_are_equal_for_equal_configs_and_differ_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let a = write(
        dir.path(),
        "a.toml",
        "[experiment]\nname = \"a\"\n[env]\np = 0.25\n",
    );
    // Same resolved config spelled differently (dotted key, int vs float, default restated).
    let b = write(
        dir.path(),
        "b.toml",
        "[experiment]\nname = \"b\"\n[grid]\n\"env.p\" = [0.25]\n[agent]\nbatch_size = 64\n",
    );
    let c = write(
        dir.path(),
        "c.toml",
        "[experiment]\nname = \"c\"\n[env]\np = 0.5\n",
    );
    let ra = expand(&Spec::load(&a).unwrap()).unwrap();
    let rb = expand(&Spec::load(&b).unwrap()).unwrap();
    let rc = expand(&Spec::load(&c).unwrap()).unwrap();
    assert_eq!(ra[0].id, rb[0].id);
    assert_ne!(ra[0].id, rc[0].id);
    assert_eq!(ra[0].id, run_id(&ra[0].config));
    assert_eq!(ra[0].id.len(), 12);
    let mut other_seed = ra[0].config.clone();
    other_seed.seed = 1;
    assert_ne!(run_id(&other_seed), ra[0].id);

    // An option added later leaves the id of a config that does not use it as it was before
    // the option existed: the hash of the config without that key.
    let cfg = &ra[0].config;
    assert!(!cfg.agent.twin_critics && !cfg.train.relabel_kappa);
    let mut before = cfg.to_value();
    for (table, key) in [
        ("agent", "twin_critics"),
        ("train", "relabel_kappa"),
        ("train", "spec_return"),
        ("train", "checkpoint_every"),
        ("agent", "precision"),
        ("env", "reward"),
        ("agent", "target_noise"),
        ("agent", "target_noise_clip"),
        ("agent", "policy_delay"),
        ("agent", "twin_td_error"),
        ("replay", "lap_alpha"),
        ("replay", "lap_min_priority"),
        ("agent", "critic_loss"),
        ("env", "current"),
        ("env", "current_sigma"),
        ("env", "current_time_constant"),
    ] {
        before[table].as_object_mut().unwrap().remove(key);
    }
    let digest = sha2::Sha256::digest(canonical_json(&before).as_bytes());
    let hex: String = digest.iter().take(6).map(|b| format!("{b:02x}")).collect();
    assert_eq!(run_id(cfg), hex);
    let mut twin = cfg.clone();
    twin.agent.twin_critics = true;
    assert_ne!(run_id(&twin), run_id(cfg));
    let mut relabel = cfg.clone();
    relabel.train.relabel_kappa = true;
    assert_ne!(run_id(&relabel), run_id(cfg));
    let mut bf16 = cfg.clone();
    bf16.agent.precision = auvtrack::nn::Precision::Bf16;
    assert_ne!(run_id(&bf16), run_id(cfg));
    let mut reading = cfg.clone();
    reading.env.reward.speed = auvtrack::env::TermForm::Squared;
    assert_ne!(run_id(&reading), run_id(cfg));
    let mut delayed = cfg.clone();
    delayed.agent.policy_delay = 2;
    assert_ne!(run_id(&delayed), run_id(cfg));
    let mut smoothed = cfg.clone();
    smoothed.agent.target_noise = 0.2;
    assert_ne!(run_id(&smoothed), run_id(cfg));
    // How often a run checkpoints changes how it is kept, not what it computes.
    let mut checkpoints = cfg.clone();
    checkpoints.train.checkpoint_every = 7;
    assert_eq!(run_id(&checkpoints), run_id(cfg));
}

fn assert_error(e: &SpecError, line: usize, key: &str, allowed: &str) {
    let text = e.to_string();
    assert!(text.contains("bad.toml"), "{text}");
    assert_eq!(e.position.map(|p| p.0), Some(line), "{text}");
    assert_eq!(e.key, key, "{text}");
    assert!(text.contains(allowed), "{text} should say {allowed}");
}

#[test]
fn every_validation_error_names_file_line_column_key_and_what_is_allowed() {
    let head = "[experiment]\nname = \"x\"\n";
    assert_error(
        &err(&format!("{head}[agent]\nlearner = \"sac\"\n")),
        4,
        "agent.learner",
        "allowed: ddpg, concat-critic-ddpg, td3",
    );
    assert_error(
        &err(&format!("{head}[agent]\npolicy_delay = 0\n")),
        4,
        "agent.policy_delay",
        "at least 1",
    );
    assert_error(
        &err(&format!("{head}[replay]\nlap_min_priority = 0.0\n")),
        4,
        "replay.lap_min_priority",
        "must be > 0",
    );
    assert_error(
        &err(&format!("{head}[env]\nsigma = 1\n")),
        4,
        "env.sigma",
        "sigma_obs",
    );
    assert_error(
        &err(&format!("{head}[env]\ninclude_heave_uw = 3\n")),
        4,
        "env.include_heave_uw",
        "boolean",
    );
    assert_error(
        &err(&format!("{head}[grid]\n\"env.p\" = [0.0, 1.5]\n")),
        4,
        "env.p",
        "[0, 1]",
    );
    assert_error(
        &err(&format!("{head}[env]\np = -0.1\n")),
        4,
        "env.p",
        "[0, 1]",
    );
    assert_error(
        &err(&format!("{head}[train]\nepisodes = -5\n")),
        4,
        "train.episodes",
        "invalid value",
    );
    assert_error(
        &err(&format!("{head}[grid]\nalgorithm = []\n")),
        4,
        "algorithm",
        "at least one value",
    );
    assert_error(
        &err(&format!("{head}[grid]\nalgorithm = [\"ddpg\", \"sac\"]\n")),
        4,
        "algorithm",
        "per-ddpg",
    );
    assert_error(
        &err("[experiment]\nname = \"x\"\nseeds = -2\n"),
        3,
        "experiment.seeds",
        "positive",
    );
    assert_error(
        &err("[experiment]\nname = \"x\"\nseeds = 0\n"),
        3,
        "experiment.seeds",
        "positive",
    );
    assert_error(
        &err(&format!("{head}[trian]\nepisodes = 5\n")),
        3,
        "trian",
        "allowed: extends",
    );
    assert_error(
        &err(&format!(
            "{head}[[variant]]\nname = \"v\"\n\"agent.batch_size\" = \"big\"\n"
        )),
        5,
        "agent.batch_size",
        "expected an integer",
    );
    // Column: the value 1.5 sits at column 17 of `"env.p" = [0.0, 1.5]`.
    assert_eq!(
        err(&format!("{head}[grid]\n\"env.p\" = [0.0, 1.5]\n")).position,
        Some((4, 17))
    );
    // A TOML syntax error has a position too.
    let e = err(&format!("{head}[env\n"));
    assert!(e.position.is_some(), "{e}");
}

#[test]
fn a_rejected_spec_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(
        dir.path(),
        "bad.toml",
        "[experiment]\nname = \"bad\"\n[env]\np = 2\n",
    );
    let results = dir.path().join("results");
    let out = common::run(&spec, &results, "1", &[]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = common::stderr(&out);
    assert!(
        stderr.contains("bad.toml:4:1") && stderr.contains("env.p"),
        "{stderr}"
    );
    assert!(!results.exists());
}
