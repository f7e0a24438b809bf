//! The command line as a user runs it: eval of the reference controllers, bad settings.

use std::process::Command;

mod common;

fn auvtrack(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(common::bin()).args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn eval_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["eval", "--json"];
    all.extend_from_slice(args);
    let (code, out, err) = auvtrack(&all);
    assert_eq!(code, Some(0), "{err}");
    serde_json::from_str(&out).unwrap()
}

#[test]
fn pd_is_a_good_tracker_and_zero_and_random_are_the_floor() {
    let train = ["--p", "0.25", "--episodes", "200", "--start", "train"];
    let pd = eval_json(&[&["--controller", "pd"][..], &train[..]].concat());
    let r = pd["return_mean"].as_f64().unwrap();
    assert!(
        (-31.0..=-23.0).contains(&r),
        "PD at p = 0.25 scores {r}, SPEC says about -27"
    );
    for key in [
        "return_std",
        "return_min",
        "return_max",
        "settling_time_y",
        "settling_time_z",
        "overshoot_y",
        "overshoot_z",
        "steady_state_error_y",
        "steady_state_error_z",
        "mean_abs_y",
        "mean_abs_z",
        "msd_y",
        "msd_z",
    ] {
        assert!(pd.get(key).is_some(), "missing {key}");
    }
    for c in ["zero", "random"] {
        let v = eval_json(&[&["--controller", c][..], &train[..]].concat());
        assert!(
            v["return_mean"].as_f64().unwrap() < -100.0,
            "{c}: {}",
            v["return_mean"]
        );
    }
}

#[test]
fn pd_row_has_its_spec_scale_on_the_static_test() {
    // Table 3 of the PD: settling about 2.8 s on both axes, overshoot under 0.01 m.
    let v = eval_json(&[
        "--controller",
        "pd",
        "--p",
        "0",
        "--episodes",
        "20",
        "--start",
        "test",
    ]);
    for axis in ["y", "z"] {
        let st = v[format!("settling_time_{axis}")].as_f64().unwrap();
        assert!((2.6..=3.0).contains(&st), "settling {axis} {st}");
        assert!(v[format!("overshoot_{axis}")].as_f64().unwrap() < 0.01);
        assert_eq!(v[format!("settled_fraction_{axis}")].as_f64().unwrap(), 1.0);
    }
    // Noise off: the deterministic reference return of SPEC §1.
    let v = eval_json(&[
        "--controller",
        "pd",
        "--p",
        "0",
        "--episodes",
        "1",
        "--set",
        "env.sigma_obs=0",
    ]);
    assert!((v["return_mean"].as_f64().unwrap() - -15.6384036923).abs() < 1e-6);
}

#[test]
fn evaluations_are_deterministic_per_seed() {
    let with_seed = |seed: &str| {
        eval_json(&[
            "--controller",
            "random",
            "--p",
            "0.5",
            "--episodes",
            "5",
            "--seed",
            seed,
        ])
    };
    let (a, b, c) = (with_seed("3"), with_seed("3"), with_seed("4"));
    assert_eq!(a, b);
    assert_ne!(a["return_mean"], c["return_mean"]);
}

#[test]
fn bad_settings_exit_2_and_name_the_key() {
    let (code, _, err) = auvtrack(&["eval", "--set", "env.sigma=0"]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("env.sigma") && err.contains("sigma_obs"),
        "{err}"
    );
    let (code, _, err) = auvtrack(&["eval", "--set", "env.include_heave_uw=maybe"]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("env.include_heave_uw") && err.contains("boolean"),
        "{err}"
    );
    let (code, _, err) = auvtrack(&["eval", "--p", "1.5"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("env.p") && err.contains("[0, 1]"), "{err}");
    let (code, _, err) = auvtrack(&["train", "--algo", "sac"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("aerdpg"), "{err}");
    let (code, _, _) = auvtrack(&[
        "eval",
        "--set",
        "env.include_heave_uw=false",
        "--episodes",
        "1",
    ]);
    assert_eq!(code, Some(0));
}

/// One tiny trained run (16-unit nets, 6 episodes of 50 steps) in a temporary results tree.
fn tiny_trained_run() -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("one.toml");
    std::fs::write(
        &spec,
        r#"
[experiment]
name = "one"
seeds = 1
[grid]
algorithm = ["ddpg"]
[env]
steps_per_episode = 50
[agent]
actor_hidden = [16, 16]
critic_state_hidden = [16]
critic_action_hidden = [16]
critic_joint_hidden = [16]
batch_size = 16
[replay]
capacity = 1000
[train]
episodes = 6
learning_starts = 100
[eval]
episodes = 1
p = [0.0]
"#,
    )
    .unwrap();
    let results = dir.path().join("results");
    let (code, _, err) = auvtrack(&[
        "run",
        spec.to_str().unwrap(),
        "--results",
        results.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let run = std::fs::read_dir(results.join("one"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("DONE").exists())
        .expect("a sealed run");
    (dir, run)
}

#[test]
fn policy_field_of_a_trained_run() {
    let (_dir, run) = tiny_trained_run();
    let (code, out, err) = auvtrack(&["policy", run.to_str().unwrap(), "--points", "5", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 25);
    let offsets: Vec<f64> = points
        .iter()
        .map(|p| p["eta"][0].as_f64().unwrap())
        .collect();
    assert_eq!(offsets[0], -1.0);
    assert_eq!(offsets[24], 1.0);
    assert_eq!(points[12]["eta"], serde_json::json!([0.0, 0.0]));
    for p in points {
        for a in p["action"].as_array().unwrap() {
            assert!(a.as_f64().unwrap().abs() <= 1.0);
        }
    }
    let s = &v["summary"];
    assert_eq!(s["points"], 25);
    for key in ["saturated", "towards_target", "positive_q"] {
        let f = s[key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&f), "{key} = {f}");
    }
    // The trained actor evaluates too, in the environment it was trained in.
    let ctrl = format!("run:{}", run.display());
    let report = eval_json(&["--controller", &ctrl, "--episodes", "2"]);
    assert_eq!(report["episodes"], 2);

    let (code, _, err) = auvtrack(&["policy", run.to_str().unwrap(), "--points", "4"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--points 4"), "{err}");
    std::fs::remove_file(run.join("critic.f32")).unwrap();
    let (code, _, err) = auvtrack(&["policy", run.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("critic.f32"), "{err}");
}

#[test]
fn report_summary_is_a_short_screen_pointing_at_the_files() {
    let (_dir, run) = tiny_trained_run();
    let exp = run.parent().unwrap();
    let (code, full, err) = auvtrack(&["report", exp.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let written = std::fs::read(exp.join("table2.md")).unwrap();
    let (code, out, err) = auvtrack(&["report", exp.to_str().unwrap(), "--summary"]);
    assert_eq!(code, Some(0), "{err}");
    // The same files, a far shorter screen.
    assert_eq!(std::fs::read(exp.join("table2.md")).unwrap(), written);
    assert!(
        out.lines().count() < 20 && out.len() * 2 < full.len(),
        "{out}"
    );
    assert!(
        out.starts_with(&format!(
            "Report of {}: 1 finished runs in 1 cells.",
            exp.display()
        )),
        "{out}"
    );
    let table2 = String::from_utf8(written).unwrap();
    let row = table2.lines().find(|l| l.starts_with("| DDPG")).unwrap();
    assert!(out.contains(row), "{out}");
    assert!(
        out.contains(&format!("Figures: {}/", exp.join("figures").display())),
        "{out}"
    );
    assert!(
        out.contains("learning_curves.png") && out.contains("table2.tex"),
        "{out}"
    );
    let mcap = run.join("episodes.mcap");
    assert!(
        out.contains(&format!("Open local file -> {}", mcap.display())),
        "{out}"
    );
    assert!(out.contains("foxglove/auvtrack-layout.json"), "{out}");
}
