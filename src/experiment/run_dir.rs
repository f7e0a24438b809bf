//! One run's directory: its files, its state, and the DONE marker that seals it.

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::fsutil::write_atomic;

/// The run's resolved config, with its id, experiment, variant and cell (read first).
pub const CONFIG: &str = "config.json";
/// One row per training episode.
pub const EPISODES: &str = "episodes.parquet";
/// One row per evaluation episode of the trained actor.
pub const EVAL: &str = "eval.parquet";
/// Every episode and trajectory, for Foxglove.
pub const MCAP: &str = "episodes.mcap";
/// The trained actor's parameters (f32, little-endian).
pub const ACTOR: &str = "actor.f32";
/// The trained critic's parameters.
pub const CRITIC: &str = "critic.f32";
/// The marker written last, once every other file is complete.
pub const DONE: &str = "DONE";
/// Written when a run failed, with the reason.
pub const FAILED: &str = "FAILED";

/// What a run directory holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunState {
    /// DONE is present and every file it lists has the hash it records.
    Done,
    /// Started but not finished: to be redone.
    Partial,
    /// DONE is present but a file it lists is missing or differs (the reason names it): the
    /// record is not the one that was sealed, so the run is redone.
    Damaged(String),
    /// Failed, with the reason.
    Failed(String),
    /// Never started.
    Pending,
}

impl RunState {
    /// One word for tables.
    pub fn word(&self) -> &'static str {
        match self {
            RunState::Done => "done",
            RunState::Partial => "partial",
            RunState::Damaged(_) => "damaged",
            RunState::Failed(_) => "failed",
            RunState::Pending => "pending",
        }
    }

    /// Whether the run has ended for good (done or failed): its record files are final.
    pub fn is_sealed(&self) -> bool {
        matches!(self, RunState::Done | RunState::Failed(_))
    }
}

/// An exclusive claim on a run while one process runs it: an OS file lock on
/// `<run-id>.claim` beside the run directory (holding the owner's host, pid and start time for
/// people). The lock goes when the claim is dropped or the owner dies (a crash, `kill -9`, a
/// node lost), so a dead owner's claim is taken over by the next process that asks.
#[derive(Debug)]
pub struct Claim {
    _file: fs::File,
}

/// The contents of DONE: the code that sealed the run and each file's SHA-256.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DoneMarker {
    /// The code version and the build's CPU features (`runner::code_version`).
    pub code: serde_json::Value,
    /// The record files (must be present and whole for the run to be done).
    pub record: BTreeMap<String, String>,
    /// The heavy, regenerable files (may be absent).
    pub heavy: BTreeMap<String, String>,
}

/// `results/<experiment>/<run-id>/`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    /// The directory.
    pub path: PathBuf,
}

/// SHA-256 of a file, hex.
pub fn file_sha256(path: &Path) -> io::Result<String> {
    let mut f = fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

impl RunDir {
    /// The directory of run `id` of the experiment directory `experiment_dir`.
    pub fn new(experiment_dir: &Path, id: &str) -> Self {
        Self {
            path: experiment_dir.join(id),
        }
    }

    /// A file inside the run directory.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// The run's state, verifying DONE against the files' hashes.
    pub fn state(&self) -> RunState {
        if !self.path.exists() {
            return RunState::Pending;
        }
        if self.file(DONE).exists() {
            return match self.damage() {
                None => RunState::Done,
                Some(why) => RunState::Damaged(why),
            };
        }
        match fs::read_to_string(self.file(FAILED)) {
            Ok(reason) => RunState::Failed(reason.trim().to_string()),
            Err(_) => RunState::Partial,
        }
    }

    /// DONE's contents, if it is present and well-formed.
    pub fn done_marker(&self) -> Option<DoneMarker> {
        let text = fs::read_to_string(self.file(DONE)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// What does not match DONE, naming the file; None when every listed file has its hash.
    fn damage(&self) -> Option<String> {
        let Some(marker) = self.done_marker() else {
            return Some(format!(
                "{DONE} is not a readable seal (JSON with record hashes)"
            ));
        };
        if marker.record.is_empty() {
            return Some(format!("{DONE} lists no record file"));
        }
        marker
            .record
            .iter()
            .find_map(|(name, hash)| match file_sha256(&self.file(name)) {
                Ok(h) if &h == hash => None,
                Ok(_) => Some(format!("{name} differs from the hash in {DONE}")),
                Err(e) => Some(format!("{name}, listed in {DONE}, cannot be read ({e})")),
            })
    }

    /// Empties the directory (a partial or failed run is redone from scratch) and creates it.
    pub fn reset(&self) -> io::Result<()> {
        if self.path.exists() {
            fs::remove_dir_all(&self.path)?;
        }
        fs::create_dir_all(&self.path)
    }

    /// Seals the run: writes DONE (atomically, last) with the hashes of the `record` and
    /// `heavy` files and the code version.
    pub fn mark_done(
        &self,
        record: &[&str],
        heavy: &[&str],
        code: serde_json::Value,
    ) -> io::Result<()> {
        let hashes = |files: &[&str]| -> io::Result<BTreeMap<String, String>> {
            files
                .iter()
                .map(|name| Ok((name.to_string(), file_sha256(&self.file(name))?)))
                .collect()
        };
        let marker = DoneMarker {
            code,
            record: hashes(record)?,
            heavy: hashes(heavy)?,
        };
        let text = serde_json::to_string_pretty(&marker).expect("serialises");
        write_atomic(&self.file(DONE), text.as_bytes())
    }

    /// Claims the run for this process; None if another live process holds it.
    pub fn try_claim(&self) -> io::Result<Option<Claim>> {
        use std::io::Write;
        let path = self.path.with_extension("claim");
        let mut file = fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)?;
        match file.try_lock() {
            Ok(()) => {
                let host = fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
                let since = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs());
                file.set_len(0)?;
                writeln!(
                    file,
                    "host {} pid {} since {since}",
                    host.trim(),
                    std::process::id()
                )?;
                Ok(Some(Claim { _file: file }))
            }
            Err(fs::TryLockError::WouldBlock) => Ok(None),
            Err(fs::TryLockError::Error(e)) => Err(e),
        }
    }

    /// Records a failure and its reason.
    pub fn mark_failed(&self, reason: &str) -> io::Result<()> {
        write_atomic(&self.file(FAILED), format!("{reason}\n").as_bytes())
    }
}
