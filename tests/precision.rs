//! `agent.precision`: the f32 path computes what it computed before bf16 existed, and a bf16
//! run gives the same bytes whatever the worker count and whether AMX or the portable
//! fallback ran.

use std::path::{Path, PathBuf};
use std::process::Command;

const SPEC: &str = r#"
[experiment]
name = "tiny"
seeds = 1
[grid]
algorithm = ["aerdpg"]
"env.p" = [0.25]
[env]
steps_per_episode = 100
[agent]
actor_hidden = [64, 64]
critic_state_hidden = [64]
critic_action_hidden = [64]
critic_joint_hidden = [64]
batch_size = 32
[replay]
capacity = 1000
[train]
episodes = 30
trajectory_every = 10
[eval]
episodes = 3
p = [0.0, 0.5]
"#;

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
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_auvtrack"));
    cmd.args(["run", file.to_str().unwrap(), "--results"])
        .arg(results)
        .args(["--jobs", jobs]);
    if no_amx {
        cmd.env("AUVTRACK_NO_AMX", "1");
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    results.join("tiny")
}

fn runs(exp: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(exp)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("DONE").exists())
        .collect();
    v.sort();
    v
}

#[test]
fn the_f32_path_computes_what_it_computed_before_bf16() {
    if !std::arch::is_x86_feature_detected!("avx512f") {
        eprintln!("skipped: the stored bytes were made with matrixmultiply's AVX-512 kernel");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run = runs(&sweep(SPEC, dir.path(), "1", false)).remove(0);
    for (file, want) in F32_BEFORE {
        let got = auvtrack::experiment::run_dir::file_sha256(&run.join(file)).unwrap();
        assert_eq!(got, want, "{file} differs from the pre-bf16 code's");
    }
}

#[test]
fn a_bf16_run_is_the_same_bytes_on_amx_and_the_fallback_and_for_any_worker_count() {
    let spec = SPEC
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
    let f32 = runs(&sweep(SPEC, &dir.path().join("f32"), "1", false)).remove(0);
    assert!(
        std::fs::read(f32.join("actor.f32")).unwrap()
            != std::fs::read(a[0].join("actor.f32")).unwrap()
    );
}
