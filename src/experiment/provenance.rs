//! What made a run: the code and the CPU, as its `DONE` records them and as a checkpoint
//! must match to be continued.

use serde_json::json;

/// The code that produced a run: crate version, git commit, the git tree of its sources, the
/// build's target features and the CPU features that pick kernels at run time
/// (matrixmultiply's GEMM, the bf16 GEMM).
pub fn code_version() -> serde_json::Value {
    #[cfg(target_arch = "x86_64")]
    let cpu: Vec<&str> = [
        ("avx2", std::arch::is_x86_feature_detected!("avx2")),
        ("fma", std::arch::is_x86_feature_detected!("fma")),
        ("avx512f", std::arch::is_x86_feature_detected!("avx512f")),
    ]
    .into_iter()
    .filter_map(|(n, on)| on.then_some(n))
    .collect();
    #[cfg(not(target_arch = "x86_64"))]
    let cpu: Vec<&str> = Vec::new();
    let features: Vec<&str> = [
        ("avx2", cfg!(target_feature = "avx2")),
        ("fma", cfg!(target_feature = "fma")),
        ("avx512f", cfg!(target_feature = "avx512f")),
        ("avx512bw", cfg!(target_feature = "avx512bw")),
        ("avx512vl", cfg!(target_feature = "avx512vl")),
        ("avx512bf16", cfg!(target_feature = "avx512bf16")),
    ]
    .into_iter()
    .filter_map(|(n, on)| on.then_some(n))
    .collect();
    json!({
        "crate": env!("CARGO_PKG_VERSION"),
        "git": option_env!("AUVTRACK_GIT").unwrap_or("unknown"),
        "sources": option_env!("AUVTRACK_SOURCES").unwrap_or("unknown"),
        "target_features": features,
        "cpu_features": cpu,
        "flush_denormals": true,
        // Where a bf16 run's large products ran (the same numbers either way).
        "bf16_gemm": if crate::nn::bf16gemm::amx_available() { "amx" } else { "portable" },
    })
}

/// What a checkpoint must have been written by to be resumed: [`code_version`] without the
/// commit, since the same sources committed again (with new results, say) compute the same;
/// with it when the build could not name its sources (no git, a read-only repository).
pub fn checkpoint_maker() -> String {
    let mut v = code_version();
    if option_env!("AUVTRACK_SOURCES").is_some() {
        if let Some(fields) = v.as_object_mut() {
            fields.remove("git");
        }
    }
    v.to_string()
}

#[cfg(test)]
mod tests {
    use super::{checkpoint_maker, code_version};
    use std::process::Command;

    /// The sources' tree the build recorded is the one git computes for the work tree now (the
    /// test binary is built from it), of the code a run executes (the trainer and the record
    /// writers, not the report), and a checkpoint's maker names it but not the commit.
    #[test]
    fn the_recorded_sources_are_the_work_trees_git_tree() {
        let index =
            std::env::temp_dir().join(format!("auvtrack-test-{}.index", std::process::id()));
        let git = |args: &[&str]| {
            Command::new("git")
                .args(args)
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .env("GIT_INDEX_FILE", &index)
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        };
        let sources: Vec<&str> = env!("AUVTRACK_RUN_SOURCES").split(' ').collect();
        let tree =
            git(&[&["add", "--"][..], &sources[..]].concat()).and_then(|_| git(&["write-tree"]));
        let files = git(&["ls-files"]);
        let _ = std::fs::remove_file(&index);
        let (Some(tree), Some(files)) = (tree, files) else {
            println!("not a git checkout: no sources tree to compare");
            return;
        };
        let files: Vec<&str> = files.lines().collect();
        for run_code in [
            "core/src/train/training.rs",
            "core/src/nn/small_gemm/avx2.rs",
            "src/experiment/runner.rs",
            "src/record/mod.rs",
            "src/cli/experiment.rs",
            // A run with a deadline estimates its speed with the benchmarks' measurement.
            "src/cli/bench/measure.rs",
            "Cargo.lock",
        ] {
            assert!(
                files.contains(&run_code),
                "{run_code} is not in the run's sources"
            );
        }
        assert!(
            !files.iter().any(|f| f.starts_with("src/report/")),
            "the report is not a run's code: {files:?}"
        );
        assert!(!files.contains(&"src/cli/report.rs"));
        let version = code_version();
        assert_eq!(version["sources"], tree[..12]);
        let maker: serde_json::Value = serde_json::from_str(&checkpoint_maker()).unwrap();
        assert_eq!(maker["sources"], version["sources"]);
        assert!(maker.get("git").is_none() && version.get("git").is_some());
    }
}
