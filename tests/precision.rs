//! `agent.precision`: the f32 path computes what it computed before bf16 existed, and a bf16
//! run gives the same bytes whatever the worker count and whether AMX or the portable
//! fallback ran.

mod common;

use common::tiny::Tiny;

use std::path::{Path, PathBuf};

fn tiny() -> String {
    Tiny::default().toml()
}

/// SHA-256 of this spec's f32 run files, made by the code before `agent.precision` existed
/// (commit 7a2f4a06f2ee) on this machine kind (AVX-512: matrixmultiply picks its kernel by
/// the CPU, and another kernel sums in another order).
const F32_BEFORE: [(&str, &str); 6] = [
    (
        "config.json",
        "20831669ffefef8ce441e3f7075b16f5463499f5042b68909cb01271c62e8aaa",
    ),
    (
        "episodes.parquet",
        "d86dc26248cd99ec4fd3153174849eb1ef5dd7638a83144d1e64f89707ea0b90",
    ),
    (
        "eval.parquet",
        "bb03954794c0b683162aa980a38e88ab1d9b4e1bae981d11f9f6b53caaee0d18",
    ),
    (
        "actor.f32",
        "9cf92eada6d0a5228f15f615dbb85a651c1428a177455d7f9719dea264d1cec2",
    ),
    (
        "critic.f32",
        "c243c7496d32367d1a8a72f918b152e6d2a88f09453b7b5607098a7d581ef279",
    ),
    (
        "episodes.mcap",
        "48ae78fef421c7f491b0a6c1e9058c41a45024856c79807f8a25e6512228c621",
    ),
];

/// SHA-256 of this spec's run files in bf16, made by the code that ran the precision study
/// (commit 86f0b14): later speed work must keep what a bf16 run computes, or the study's
/// verdict and its records stop describing the code.
const BF16_STUDY: [(&str, &str); 6] = [
    (
        "config.json",
        "308e102d5f1353724dbe4fef810619336b3e9164f45ee281021f1c9fa0ea707d",
    ),
    (
        "episodes.parquet",
        "6240e74024109e6b13c3d86233c20f213ade69738d533efe1395c8d844a3b720",
    ),
    (
        "eval.parquet",
        "73cd3bc9408da61bebda34692ae4b6537cebeb5229428dd0f9b6646a089bf995",
    ),
    (
        "actor.f32",
        "e347975f855c285a8d6fd53526b8a2146a1868e26c6020de8ae561605face38f",
    ),
    (
        "critic.f32",
        "c7fd2b3b652635ea3ce927f0b01690331caeea72f64f5d14a7c188d635ecea31",
    ),
    (
        "episodes.mcap",
        "0f4cd407592b3bb9de60d70bb4d9fa4e9d69cdb6d96cede8f5d09f52b83ff42b",
    ),
];

const FILES: [&str; 6] = [
    "config.json",
    "episodes.parquet",
    "eval.parquet",
    "actor.f32",
    "critic.f32",
    "episodes.mcap",
];

fn sweep(spec: &str, results: &Path, jobs: &str, no_amx: bool) -> PathBuf {
    let dir = results.join("spec");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("tiny.toml");
    std::fs::write(&file, spec).unwrap();
    let mut cmd = common::run_command(&file, results, jobs, &[]);
    if no_amx {
        cmd.env("AUVTRACK_NO_AMX", "1");
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", common::stderr(&out));
    results.join("tiny")
}

fn runs(exp: &Path) -> Vec<PathBuf> {
    let done = |p: &PathBuf| p.join("DONE").exists();
    common::run_dirs(exp).into_iter().filter(done).collect()
}

/// Runs `spec` (one seed) and compares its files with `want`, saying `what` made those.
fn assert_run_files(spec: &str, want: &[(&str, &str)], what: &str) {
    let dir = tempfile::tempdir().unwrap();
    let run = runs(&sweep(spec, dir.path(), "1", false)).remove(0);
    for (file, want) in want {
        let got = auvtrack::experiment::run_dir::file_sha256(&run.join(file)).unwrap();
        assert_eq!(&got, want, "{file} differs from {what}'s");
    }
}

#[test]
fn the_f32_path_computes_what_it_computed_before_bf16() {
    if !std::arch::is_x86_feature_detected!("fma") {
        eprintln!(
            "skipped: without FMA matrixmultiply rounds every product; the stored bytes are fused"
        );
        return;
    }
    assert_run_files(&tiny(), &F32_BEFORE, "the pre-bf16 code");
}

#[test]
fn the_bf16_path_computes_what_it_computed_for_the_precision_study() {
    if !std::arch::is_x86_feature_detected!("fma") {
        eprintln!(
            "skipped: without FMA matrixmultiply rounds every product; the stored bytes are fused"
        );
        return;
    }
    let spec = tiny().replace("batch_size = 32", "batch_size = 32\nprecision = \"bf16\"");
    assert_run_files(&spec, &BF16_STUDY, "the precision study's code");
}

#[test]
fn a_bf16_run_is_the_same_bytes_on_amx_and_the_fallback_and_for_any_worker_count() {
    let spec = tiny()
        .replace("batch_size = 32", "batch_size = 32\nprecision = \"bf16\"")
        .replace("seeds = 1", "seeds = 2");
    let dir = tempfile::tempdir().unwrap();
    let amx = sweep(&spec, &dir.path().join("amx"), "1", false);
    let portable = sweep(&spec, &dir.path().join("portable"), "2", true);
    let (a, b) = (runs(&amx), runs(&portable));
    assert_eq!(a.len(), 2);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.file_name(), y.file_name());
        for f in FILES {
            assert!(
                std::fs::read(x.join(f)).unwrap() == std::fs::read(y.join(f)).unwrap(),
                "{f} of {} differs",
                x.display()
            );
        }
        let done = std::fs::read_to_string(y.join("DONE")).unwrap();
        assert!(done.contains("\"bf16_gemm\": \"portable\""), "{done}");
    }
    // And bf16 is not f32: the rounding changes the trajectory.
    let f32 = runs(&sweep(&tiny(), &dir.path().join("f32"), "1", false)).remove(0);
    assert!(
        std::fs::read(f32.join("actor.f32")).unwrap()
            != std::fs::read(a[0].join("actor.f32")).unwrap()
    );
}
