//! The MCAP files of a small sweep (every algorithm, two values of p), read back by the
//! official Python reader (`mcap` from PyPI) and validated with `jsonschema`
//! (tests/validate_mcap.py).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

fn python() -> PathBuf {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    match std::env::var_os("AUVTRACK_PYTHON") {
        Some(p) => PathBuf::from(p),
        None if venv.exists() => venv,
        None => panic!("the MCAP validation needs Python with mcap and jsonschema: run `make pyenv` (or set AUVTRACK_PYTHON)"),
    }
}

#[test]
fn sweep_mcap_files_validate_with_the_official_reader() {
    let spec = common::tiny::Tiny {
        name: "mcap",
        algorithms: &["ddpg", "per-ddpg", "aerdpg", "lap"],
        p: &[0.0, 0.5],
        episodes: 12,
        trajectory_every: Some(5),
        ..Default::default()
    };
    let (dir, spec) = common::spec_file(&spec.toml());
    let results = dir.path().join("results");
    let out = common::run(&spec, &results, "2", &[]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/validate_mcap.py");
    let out = Command::new(python())
        .arg(script)
        .arg(results.join("mcap"))
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "validation failed:\n{text}");
    assert!(text.contains("in 8 MCAP files"), "{text}");
}
