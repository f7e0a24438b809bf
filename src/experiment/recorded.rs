//! A sealed run read back from its `config.json`, with the check that the config still gives
//! the run's id (what `verify` and `eval --controller run:` start from).

use std::path::Path;

use anyhow::Context;

use super::run_dir as run_file;
use super::PlannedRun;
use crate::config::Config;

/// A sealed run as its `config.json` describes it: enough to run it again.
#[derive(Debug, Clone)]
pub struct RecordedRun {
    /// The run (id, config, variant, cell).
    pub run: PlannedRun,
    /// The experiment it belongs to.
    pub experiment: String,
}

/// Reads `config.json` of the run directory `dir`, checking that the config it holds still
/// gives the run's id.
pub fn read_recorded(dir: &Path) -> anyhow::Result<RecordedRun> {
    let path = dir.join(run_file::CONFIG);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let meta: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let config: Config = serde_json::from_value(meta["config"].clone())
        .with_context(|| format!("{}: `config` is no valid config", path.display()))?;
    let id = meta["id"].as_str().unwrap_or_default().to_string();
    let derived = super::plan::run_id(&config);
    anyhow::ensure!(
        id == derived,
        "{}: its config gives run id {derived}, not the recorded {id}",
        path.display()
    );
    let cell = meta["cell"]
        .as_object()
        .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
        .unwrap_or_default();
    Ok(RecordedRun {
        run: PlannedRun {
            id,
            config,
            variant: meta["variant"].as_str().map(str::to_string),
            cell,
        },
        experiment: meta["experiment"].as_str().unwrap_or_default().to_string(),
    })
}
