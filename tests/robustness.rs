//! The robustness evaluation (issue 46): common random numbers, a factor of 1 as the nominal
//! model, the same bytes whatever the worker count and after a resume, and bad specs refused.

mod common;

use auvtrack::env::{Pd, Policy, State, ZeroPolicy};
use auvtrack::robustness::{score, RobustnessSpec};
use auvtrack::train::{EpisodeRecord, Level, Recorder, StepRecord, TrajectorySource};
use polars::prelude::{ParquetReader, SerReader};
use rand::Rng;

fn spec(text: &str) -> (tempfile::TempDir, RobustnessSpec) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robustness.toml");
    std::fs::write(&path, text).unwrap();
    let spec = RobustnessSpec::load(&path).unwrap();
    (dir, spec)
}

const MOVING: &str = r#"
[robustness]
name = "r"
controllers = ["pd"]
episodes = 3
p = 0.25
seed = 5
[[axis]]
name = "current"
keys = ["env.current"]
values = [[0.2, 0.1]]
[[axis]]
name = "drag"
keys = ["env.z_ww", "env.mass"]
scale = [1.0, 1.3]
"#;

/// Every target position and the observation noise each step's state carries.
#[derive(Default)]
struct Seen {
    targets: Vec<[f64; 2]>,
    etas: Vec<[f64; 2]>,
    observed: Vec<[f64; 2]>,
}

impl Recorder for Seen {
    fn episode(&mut self, _: &EpisodeRecord) -> anyhow::Result<()> {
        Ok(())
    }
    fn trajectory(&mut self, _: TrajectorySource, steps: &[StepRecord]) -> anyhow::Result<()> {
        self.targets.extend(steps.iter().map(|s| s.target_position));
        self.etas.extend(steps.iter().map(|s| s.eta));
        Ok(())
    }
    fn log(&mut self, _: Level, _: &str) -> anyhow::Result<()> {
        Ok(())
    }
}

/// A policy that notes the observation of every state it is given.
struct Noting<'a, P> {
    inner: P,
    seen: &'a mut Vec<[f64; 2]>,
}

impl<P: Policy> Policy for Noting<'_, P> {
    fn act(&mut self, s: &State, rng: &mut dyn Rng) -> [f64; 2] {
        self.seen.push([s[2], s[3]]);
        self.inner.act(s, rng)
    }
}

/// The targets and the sensor noise (observation less eta) a controller met at `point`.
fn met(policy: impl Policy, spec: &RobustnessSpec, point: usize) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let points = spec.points().unwrap();
    let (mut seen, mut observed) = (Seen::default(), Vec::new());
    let mut p = Noting {
        inner: policy,
        seen: &mut observed,
    };
    score(&mut p, spec, &points[point], Some(&mut seen)).unwrap();
    seen.observed = observed;
    // The state at step t + 1 observes the eta the trajectory logs after step t; every
    // episode's first state is its start's.
    let steps = points[point].env.steps_per_episode;
    let noise = (0..seen.etas.len())
        .filter(|i| (i + 1) % steps != 0)
        .map(|i| {
            let (o, e) = (seen.observed[i + 1], seen.etas[i]);
            [o[0] - e[0], o[1] - e[1]]
        })
        .collect();
    (seen.targets, noise)
}

#[test]
fn two_controllers_at_one_point_meet_the_same_targets_and_noise() {
    let (_dir, spec) = spec(MOVING);
    for point in 0..3 {
        let (pd_targets, pd_noise) = met(Pd::default(), &spec, point);
        let (zero_targets, zero_noise) = met(ZeroPolicy, &spec, point);
        assert_eq!(pd_targets, zero_targets, "point {point}: targets");
        assert!(
            pd_targets.windows(2).any(|w| w[0] != w[1]),
            "the target moves"
        );
        // The same draws, each to within the rounding of obs - eta.
        assert_eq!(pd_noise.len(), zero_noise.len());
        for (a, b) in pd_noise.iter().zip(&zero_noise) {
            assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        }
        assert!(pd_noise.iter().any(|n| n[0].abs() > 1e-4), "noise is there");
    }
}

#[test]
fn a_factor_of_one_is_the_nominal_model_bit_for_bit() {
    let (_dir, spec) = spec(MOVING);
    let points = spec.points().unwrap();
    let one = points
        .iter()
        .find(|p| p.axis == "drag" && p.x == 1.0)
        .unwrap();
    assert_eq!(one.env, spec.nominal());
    let nominal = auvtrack::robustness::Point {
        env: spec.nominal(),
        ..one.clone()
    };
    let a = score(&mut Pd::default(), &spec, one, None).unwrap();
    let b = score(&mut Pd::default(), &spec, &nominal, None).unwrap();
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    let scaled = points
        .iter()
        .find(|p| p.axis == "drag" && p.x == 1.3)
        .unwrap();
    assert_eq!(scaled.env.z_ww, spec.nominal().z_ww * 1.3);
    assert_eq!(scaled.env.mass, spec.nominal().mass * 1.3);
}

#[test]
fn the_evaluations_are_the_same_bytes_with_any_workers_and_after_a_resume() {
    // Two tiny trained runs beside the PD.
    let train = common::tiny::Tiny {
        name: "trained",
        seeds: 2,
        algorithms: &["ddpg"],
        steps: 50,
        width: 16,
        batch: 16,
        capacity: 100,
        episodes: 3,
        learning_starts: Some(100),
        trajectory_every: Some(0),
        eval_episodes: 1,
        eval_p: &[0.0],
        ..Default::default()
    };
    let (dir, train_spec) = common::spec_file(&train.toml());
    let results = dir.path().join("results");
    assert!(common::run(&train_spec, &results, "2", &[])
        .status
        .success());
    let text = MOVING.replace("[\"pd\"]", "[\"pd\", \"trained\"]");
    let path = dir.path().join("robustness.toml");
    std::fs::write(&path, &text).unwrap();
    let robustness = |jobs: &str| {
        let out = std::process::Command::new(common::bin())
            .args([
                "robustness",
                path.to_str().unwrap(),
                "--jobs",
                jobs,
                "--results",
            ])
            .arg(&results)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", common::stderr(&out));
        let tables = std::fs::read(results.join("r/robustness.md")).unwrap();
        (
            std::fs::read(results.join("r/evaluations.parquet")).unwrap(),
            tables,
        )
    };
    let one = robustness("1");
    std::fs::remove_dir_all(results.join("r")).unwrap();
    let two = robustness("2");
    assert!(one == two, "the worker count changed the bytes");
    // A resume: one controller's file gone, the rest kept.
    let controllers = results.join("r/controllers");
    let first = std::fs::read_dir(&controllers)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::remove_file(first).unwrap();
    assert!(robustness("2") == one, "a resumed evaluation differs");
    // The tables: a row per family (the PD and the trained cell), an axis per column.
    let md = String::from_utf8(one.1.clone()).unwrap();
    assert!(
        md.contains("| PD |") && md.contains("trained: ddpg"),
        "{md}"
    );
    let one = one.0;
    // Three controllers, three points each.
    let file = std::fs::File::open(results.join("r/evaluations.parquet")).unwrap();
    let df = ParquetReader::new(file).finish().unwrap();
    assert_eq!(df.height(), 9);

    // Another spec's points over the same evaluations are refused, and nothing is lost.
    std::fs::write(&path, text.replace("1.3]", "1.4]")).unwrap();
    let out = std::process::Command::new(common::bin())
        .args(["robustness", path.to_str().unwrap(), "--results"])
        .arg(&results)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        common::stderr(&out).contains("points.json"),
        "{}",
        common::stderr(&out)
    );
    assert!(std::fs::read(results.join("r/evaluations.parquet")).unwrap() == one);
}

#[test]
fn bad_specs_are_refused_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            MOVING.replace("episodes = 3", "episodes = 0"),
            "robustness.episodes",
        ),
        (
            MOVING.replace("keys = [\"env.current\"]", "keys = [\"agent.tau\"]"),
            "not an environment key",
        ),
        (
            MOVING.replace("scale = [1.0, 1.3]", "scale = [1.0]\nvalues = [1.0]"),
            "exactly one of values and scale",
        ),
        (MOVING.replace("seed = 5", "seed = 5\nsede = 1"), "sede"),
        (
            MOVING.replace("values = [[0.2, 0.1]]", "values = [[0.2, 0.1, 0.3]]"),
            "env.current",
        ),
    ];
    for (i, (text, words)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let e = format!("{:#}", RobustnessSpec::load(&path).unwrap_err());
        assert!(
            e.contains(&format!("bad{i}.toml")) && e.contains(words),
            "{e}"
        );
    }
}
