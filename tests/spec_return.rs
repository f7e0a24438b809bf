//! The SPEC-reward return of a run of another reward reading (`train.spec_return`, issue 44),
//! checked against a recomputation from the episode's own logged trajectory in the MCAP, read
//! back by the official reader (Foxglove's `mcap` crate), not from the code that produced it.

use std::collections::BTreeMap;

use polars::prelude::*;
use serde_json::Value;

mod common;

/// SPEC §1's reward constants (ρ1, ρ2, ρ3, κ_final) and step (dt).
const RHO: [f64; 3] = [2.0, 1.0, 1.0];
const KAPPA_FINAL: f64 = 0.5;
const DT: f64 = 0.1;

fn vec2(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

/// The SPEC return of one episode's logged steps, at weight `kappa`: -(1-κ) ρ1 Σ|η|² - κ (ρ2
/// Σ|Δη|/dt + ρ3 Σ|a|²). The AUV starts at rest at the origin (SPEC §1), so the first step's
/// η_0 is the target's start, its logged position less one step of its logged velocity.
fn spec_return(steps: &[Value], kappa: f64) -> f64 {
    let first = &steps[0];
    let (p, v) = (
        vec2(&first["target_position"]),
        vec2(&first["target_velocity"]),
    );
    let mut eta_prev = [p[0] - DT * v[0], p[1] - DT * v[1]];
    let (mut pos, mut speed, mut action) = (0.0, 0.0, 0.0);
    for s in steps {
        let eta = vec2(&s["eta"]);
        let a = vec2(&s["action"]);
        pos += eta[0] * eta[0] + eta[1] * eta[1];
        speed += norm([eta[0] - eta_prev[0], eta[1] - eta_prev[1]]) / DT;
        action += a[0] * a[0] + a[1] * a[1];
        eta_prev = eta;
    }
    -(1.0 - kappa) * RHO[0] * pos - kappa * (RHO[1] * speed + RHO[2] * action)
}

/// The messages of `topic` in the run's MCAP, as JSON.
fn messages(mcap: &[u8], topic: &str) -> Vec<Value> {
    mcap::MessageStream::new(mcap)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

fn column(df: &DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap_or_else(|_| panic!("episodes.parquet has no column {name}"))
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

#[test]
fn the_spec_return_of_an_eta_norm_run_is_that_of_its_logged_trajectories() {
    let spec = common::tiny::Tiny {
        name: "spec-return",
        episodes: 14,
        trajectory_every: Some(1),
        train: "spec_return = true\n",
        tail: "[env.reward]\nposition = \"norm\"\n",
        ..Default::default()
    };
    let (dir, spec) = common::spec_file(&spec.toml());
    let results = dir.path().join("results");
    let out = common::run(&spec, &results, "1", &[]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let run = common::run_dirs(&results.join("spec-return")).remove(0);

    let mcap = std::fs::read(run.join("episodes.mcap")).unwrap();
    let mut steps: BTreeMap<u64, Vec<Value>> = BTreeMap::new();
    for m in messages(&mcap, "/trajectory") {
        if m["source"] == "training" {
            steps
                .entry(m["episode"].as_u64().unwrap())
                .or_default()
                .push(m);
        }
    }
    let episodes = messages(&mcap, "/episode");
    assert_eq!((steps.len(), episodes.len()), (14, 14));

    let file = std::fs::File::open(run.join("episodes.parquet")).unwrap();
    let df = ParquetReader::new(file).finish().unwrap();
    let (spec, spec_final, own) = (
        column(&df, "return_spec"),
        column(&df, "return_spec_final"),
        column(&df, "return"),
    );
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    for (e, m) in episodes.iter().enumerate() {
        let traj = &steps[&(e as u64)];
        assert_eq!(traj.len(), 100, "episode {e}: every step logged");
        let kappa = m["kappa"].as_f64().unwrap();
        let (want, want_final) = (spec_return(traj, kappa), spec_return(traj, KAPPA_FINAL));
        assert!(
            close(spec[e], want),
            "episode {e}: return_spec {} against {want} from its trajectory",
            spec[e]
        );
        assert!(close(spec_final[e], want_final), "episode {e}: final");
        // The same number in both files (serde_json's default parser may round the last bit).
        let ulp = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
        assert!(
            ulp(m["return_spec"].as_f64().unwrap(), spec[e]),
            "MCAP = parquet"
        );
        assert!(ulp(m["return_spec_final"].as_f64().unwrap(), spec_final[e]));
        // The run's own return is in |eta| units: another number (the SPEC return charges
        // |eta|^2, which is smaller below 1 m, so the own return is the more negative one here).
        assert!(!close(own[e], want), "episode {e}: own return = SPEC's");
    }
}

#[test]
fn a_spec_reading_run_has_no_spec_return_columns_and_rejects_the_key() {
    let spec = common::tiny::Tiny {
        name: "spec-reading",
        episodes: 2,
        trajectory_every: Some(0),
        ..Default::default()
    };
    let (dir, spec) = common::spec_file(&spec.toml());
    let results = dir.path().join("results");
    let out = common::run(&spec, &results, "1", &[]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let run = common::run_dirs(&results.join("spec-reading")).remove(0);
    let file = std::fs::File::open(run.join("episodes.parquet")).unwrap();
    let df = ParquetReader::new(file).finish().unwrap();
    assert!(df.column("return_spec").is_err() && df.column("return_spec_final").is_err());
    let mcap = std::fs::read(run.join("episodes.mcap")).unwrap();
    assert!(messages(&mcap, "/episode")
        .iter()
        .all(|m| m.get("return_spec").is_none()));

    let mut cfg = auvtrack::config::Config::default();
    let e = cfg
        .apply_overrides(&["train.spec_return=true".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("train.spec_return") && e.contains("env.reward"),
        "{e}"
    );
}
