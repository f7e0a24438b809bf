//! Records the git commit the binary is built from (`AUVTRACK_GIT`, `-dirty` when the sources
//! differ from it), for each run's DONE, and the git tree of the sources a run executes
//! (`AUVTRACK_SOURCES`, as built, committed or not), which names the code a checkpoint needs:
//! a commit that changes only results, documents or the report leaves it, and checkpoints,
//! valid.

use std::process::Command;

/// The sources a run executes, as git pathspecs: all of the code but the report, which no run
/// calls (`auvtrack run` trains, evaluates and writes records; `auvtrack report` reads them).
const RUN_SOURCES: [&str; 7] = [
    "src",
    "core",
    "Cargo.toml",
    "Cargo.lock",
    "build.rs",
    ":(exclude)src/report",
    ":(exclude)src/cli/report.rs",
];

fn main() {
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    if let Some(commit) = git(&["rev-parse", "--short=12", "HEAD"]) {
        // Built from uncommitted changes: the commit alone does not name the code.
        let dirty = git(&[
            "status",
            "--porcelain",
            "--untracked-files=no",
            "--",
            "src",
            "core",
            "Cargo.toml",
            "Cargo.lock",
            "build.rs",
        ])
        .is_some_and(|s| !s.is_empty());
        let suffix = if dirty { "-dirty" } else { "" };
        println!("cargo:rustc-env=AUVTRACK_GIT={commit}{suffix}");
    }
    // The tree the sources would have if committed now, through a scratch index (the real
    // index and the work tree are left alone).
    let index = std::path::Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"))
        .join("sources.index");
    let _ = std::fs::remove_file(&index);
    let in_scratch = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .env("GIT_INDEX_FILE", &index)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let added = in_scratch(&[&["add", "--"][..], &RUN_SOURCES[..]].concat());
    if let Some(tree) = added.and_then(|_| in_scratch(&["write-tree"])) {
        println!(
            "cargo:rustc-env=AUVTRACK_SOURCES={}",
            &tree[..12.min(tree.len())]
        );
    }
    // For the test that the recorded tree is these sources' (one list, not two).
    println!(
        "cargo:rustc-env=AUVTRACK_RUN_SOURCES={}",
        RUN_SOURCES.join(" ")
    );
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
        println!("cargo:rerun-if-changed={dir}/refs/heads");
    }
    // The core crate is compiled into the binary too: its sources name the code as much.
    for path in ["build.rs", "src", "core", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={path}");
    }
}
