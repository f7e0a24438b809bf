//! Mid-run checkpoints: everything a run needs to continue, in one file beside its directory
//! (`results/<experiment>/<run-id>.checkpoint`), written atomically and checked on reading.
//!
//! The file is a header (magic, the next episode, the SHA-256 of the body) and a postcard
//! body: the run id, the training state (learner, optimisers, replay storage, sampler, every
//! random stream), the episode records so far and the MCAP recorder's position.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::fsutil::write_atomic;
use crate::record::McapPosition;
use crate::train::{EpisodeRecord, TrainingState};

const MAGIC: &[u8; 8] = b"AUVCKPT1";
const HEADER: usize = 8 + 8 + 32;

/// A run's checkpoint, as read back.
#[derive(Deserialize)]
pub struct Checkpoint {
    /// The run it belongs to.
    pub run_id: String,
    /// The code and CPU that wrote it (`runner::code_version`): only they continue it, so
    /// that a resumed run is what one uninterrupted run of one code on one CPU gives.
    pub maker: String,
    /// Where training stands.
    pub training: TrainingState,
    /// The episode records so far (`episodes.parquet` is written from them at the end).
    pub episodes: Vec<EpisodeRecord>,
    /// The MCAP stream so far.
    pub mcap: McapPosition,
}

/// A checkpoint to write, borrowing what it stores (the same layout as [`Checkpoint`]).
#[derive(Serialize)]
pub struct CheckpointRef<'a> {
    /// The run it belongs to.
    pub run_id: &'a str,
    /// The code and CPU writing it.
    pub maker: &'a str,
    /// Where training stands.
    pub training: &'a TrainingState,
    /// The episode records so far.
    pub episodes: &'a [EpisodeRecord],
    /// The MCAP stream so far.
    pub mcap: &'a McapPosition,
}

/// `results/<experiment>/<run-id>.checkpoint`.
pub fn checkpoint_path(experiment_dir: &Path, id: &str) -> PathBuf {
    experiment_dir.join(format!("{id}.checkpoint"))
}

/// Writes `checkpoint` to `path` atomically: a reader (or a run killed meanwhile) sees the
/// previous checkpoint or this one, whole.
pub fn write(path: &Path, checkpoint: &CheckpointRef) -> anyhow::Result<()> {
    let body = postcard::to_stdvec(checkpoint)?;
    let mut bytes = Vec::with_capacity(HEADER + body.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(checkpoint.training.next_episode as u64).to_le_bytes());
    bytes.extend_from_slice(&Sha256::digest(&body));
    bytes.extend_from_slice(&body);
    write_atomic(path, &bytes)?;
    Ok(())
}

/// The episode a checkpoint at `path` resumes from, from its header alone (None if there is
/// no checkpoint or it is no checkpoint file).
pub fn next_episode(path: &Path) -> Option<usize> {
    use std::io::Read;
    let mut header = [0u8; 16];
    fs::File::open(path).ok()?.read_exact(&mut header).ok()?;
    (&header[..8] == MAGIC).then(|| u64::from_le_bytes(header[8..16].try_into().unwrap()) as usize)
}

/// Why a checkpoint was not used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read.
    #[error("cannot read {0}: {1}")]
    Io(PathBuf, io::Error),
    /// Truncated, corrupted, of another format or of another run.
    #[error("{0}: {1}")]
    Invalid(PathBuf, String),
}

/// Reads the checkpoint of run `run_id` at `path`, if it was written by `maker`: None if there
/// is none.
pub fn read(path: &Path, run_id: &str, maker: &str) -> Result<Option<Checkpoint>, CheckpointError> {
    let bytes = match fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(CheckpointError::Io(path.to_path_buf(), e)),
    };
    let invalid = |why: &str| CheckpointError::Invalid(path.to_path_buf(), why.to_string());
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err(invalid("not a checkpoint of this format"));
    }
    let body = &bytes[HEADER..];
    if Sha256::digest(body)[..] != bytes[16..HEADER] {
        return Err(invalid(
            "its contents do not match their hash (truncated or corrupted)",
        ));
    }
    // Whose it is comes first in the body: read that alone, so that another code's checkpoint,
    // whose training state may be laid out otherwise, is named as such, not as undecodable.
    let ((owner, writer), _) = postcard::take_from_bytes::<(String, String)>(body)
        .map_err(|e| invalid(&format!("cannot decode it: {e}")))?;
    if owner != run_id {
        return Err(invalid(&format!("it belongs to run {owner}, not {run_id}")));
    }
    if writer != maker {
        return Err(invalid(&format!(
            "it was written by other code or on another CPU ({writer}; this is {maker})"
        )));
    }
    let checkpoint: Checkpoint =
        postcard::from_bytes(body).map_err(|e| invalid(&format!("cannot decode it: {e}")))?;
    Ok(Some(checkpoint))
}

/// Removes the checkpoint at `path`, if any.
pub fn remove(path: &Path) -> io::Result<()> {
    crate::fsutil::remove_if_exists(path)
}

/// Removes what a process killed while writing the checkpoint at `path` left behind (the
/// temporary files of [`write_atomic`]); call it while holding the run's claim.
pub fn remove_partial_writes(path: &Path) -> io::Result<()> {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name().and_then(|n| n.to_str())) else {
        return Ok(());
    };
    let prefix = format!(".{name}.tmp");
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        if entry
            .file_name()
            .to_str()
            .is_some_and(|n| n.starts_with(&prefix))
        {
            remove(&entry.path())?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn a_checkpoint_is_used_only_by_its_run_its_code_and_whole() {
        let mut cfg = Config::default();
        cfg.apply_overrides(&["replay.capacity=64".into(), "agent.batch_size=8".into()])
            .unwrap();
        let state = TrainingState::new(&cfg);
        let dir = tempfile::tempdir().unwrap();
        let path = checkpoint_path(dir.path(), "run1");
        let mcap = McapPosition::default();
        let c = CheckpointRef {
            run_id: "run1",
            maker: "code A",
            training: &state,
            episodes: &[],
            mcap: &mcap,
        };
        write(&path, &c).unwrap();
        assert_eq!(next_episode(&path), Some(0));
        assert!(read(&path, "run1", "code A").unwrap().is_some());
        let invalid = |r: Result<Option<Checkpoint>, CheckpointError>| {
            matches!(r, Err(CheckpointError::Invalid(..)))
        };
        assert!(
            invalid(read(&path, "run1", "code B")),
            "another code's checkpoint"
        );
        assert!(
            invalid(read(&path, "run2", "code A")),
            "another run's checkpoint"
        );
        let mut bytes = fs::read(&path).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        fs::write(&path, &bytes).unwrap();
        assert!(
            invalid(read(&path, "run1", "code A")),
            "a corrupted checkpoint"
        );
        fs::write(&path, &bytes[..100]).unwrap();
        assert!(
            invalid(read(&path, "run1", "code A")),
            "a truncated checkpoint"
        );
        // Another code's checkpoint whose state no longer decodes is named by its maker.
        let body = postcard::to_stdvec(&("run1", "code C", [7u8; 5])).unwrap();
        let mut other = MAGIC.to_vec();
        other.extend_from_slice(&0u64.to_le_bytes());
        other.extend_from_slice(&Sha256::digest(&body));
        other.extend_from_slice(&body);
        fs::write(&path, &other).unwrap();
        let e = read(&path, "run1", "code A").err().unwrap().to_string();
        assert!(
            e.contains("written by other code") && e.contains("code C"),
            "{e}"
        );
        assert!(
            read(&path, "run1", "code C").is_err(),
            "its state is no training state"
        );
        remove(&path).unwrap();
        assert!(read(&path, "run1", "code A").unwrap().is_none());
    }
}
