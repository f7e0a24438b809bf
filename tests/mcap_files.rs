//! The MCAP files of a smoke-sized sweep, read back by the official Python reader (`mcap`
//! from PyPI) and validated with `jsonschema` (tests/validate_mcap.py).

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
fn smoke_mcap_files_validate_with_the_official_reader() {
    let dir = tempfile::tempdir().unwrap();
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/smoke.toml");
    let status = common::run(&spec, dir.path(), "2", &[]).status;
    assert!(status.success());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/validate_mcap.py");
    let out = Command::new(python())
        .arg(script)
        .arg(dir.path().join("smoke"))
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "validation failed:\n{text}");
    assert!(text.contains("in 9 MCAP files"), "{text}");
}
