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
