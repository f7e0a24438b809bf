//! Expanding a spec into runs: variants x grid x seeds, each with a content-derived id.

use serde_json::Value;
use sha2::{Digest, Sha256};

use super::spec::{Setting, Spec, SpecError};
use crate::config::{learners_first, set_in, Config};

/// One run of an experiment: its resolved config and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// Short hash of the canonical JSON of `config`: the run's directory name.
    pub id: String,
    /// The fully resolved config (seed included).
    pub config: Config,
    /// The variant's name, if the spec has variants.
    pub variant: Option<String>,
    /// The grid values of this run's cell, `key=value`.
    pub cell: Vec<(String, Value)>,
}

impl PlannedRun {
    /// A short human-readable label: `aerdpg p=0.25 seed=3 [variant]`.
    pub fn label(&self) -> String {
        let mut s = format!(
            "{} p={} seed={}",
            self.config.algorithm, self.config.env.p, self.config.seed
        );
        for (k, v) in &self.cell {
            if k != "algorithm" && k != "env.p" {
                s += &format!(" {}={v}", k.rsplit('.').next().unwrap_or(k));
            }
        }
        if let Some(v) = &self.variant {
            s += &format!(" [{v}]");
        }
        s
    }
}

/// JSON with every object's keys sorted, compact: the same config always gives the same text.
pub fn canonical_json(v: &Value) -> String {
    fn sorted(v: &Value) -> Value {
        match v {
            Value::Object(map) => {
                let mut keys: Vec<&String> = map.keys().collect();
                keys.sort();
                Value::Object(
                    keys.into_iter()
                        .map(|k| (k.clone(), sorted(&map[k])))
                        .collect(),
                )
            }
            Value::Array(items) => Value::Array(items.iter().map(sorted).collect()),
            other => other.clone(),
        }
    }
    serde_json::to_string(&sorted(v)).expect("JSON values serialise")
}

/// The run id of a config: the first 12 hex digits of SHA-256 of the canonical JSON of its
/// [`Config::recorded`] tree.
pub fn run_id(config: &Config) -> String {
    let digest = Sha256::digest(canonical_json(&config.recorded()).as_bytes());
    digest.iter().take(6).map(|b| format!("{b:02x}")).collect()
}

/// Every run of `spec`, in order (variants, then the grid with its first axis outermost,
/// then seeds). Runs whose resolved configs coincide appear once. Each run's config is
/// range-checked; an error points at the setting responsible.
pub fn expand(spec: &Spec) -> Result<Vec<PlannedRun>, SpecError> {
    let unnamed = [None];
    let variants: Vec<Option<&super::spec::Variant>> = if spec.variants.is_empty() {
        unnamed.to_vec()
    } else {
        spec.variants.iter().map(Some).collect()
    };
    let mut cells: Vec<Vec<&Setting>> = vec![vec![]];
    for axis in &spec.grid {
        cells = cells
            .into_iter()
            .flat_map(|prefix| {
                axis.values
                    .iter()
                    .map(move |v| [prefix.clone(), vec![v]].concat())
            })
            .collect();
    }
    let mut runs: Vec<PlannedRun> = Vec::new();
    for variant in &variants {
        for cell in &cells {
            // Each file's settings, then the variant's, then the cell's; within each, a named
            // learner first (its keys are the base the others refine).
            let cell: Vec<Setting> = cell.iter().map(|&s| s.clone()).collect();
            let levels = spec
                .settings
                .chunk_by(|a, b| a.at.file == b.at.file)
                .chain(variant.map(|v| &v.settings[..]))
                .chain(std::iter::once(&cell[..]));
            let chosen: Vec<&Setting> = levels
                .flat_map(|l| learners_first(l, |s: &Setting| &s.key))
                .collect();
            let mut tree = Config::default().to_value();
            for s in &chosen {
                set_in(&mut tree, &s.key, s.value.clone())
                    .map_err(|e| spec.error(Some(s.at.clone()), &s.key, e.message))?;
            }
            for &seed in &spec.seeds {
                tree["seed"] = Value::from(seed);
                let config: Config = serde_json::from_value(tree.clone())
                    .map_err(|e| spec.error(None, "", e.to_string()))?;
                config.validate().map_err(|e| {
                    spec.error(spec.location_of(&e.key, &chosen), &e.key, e.message)
                })?;
                let id = run_id(&config);
                if runs.iter().any(|r| r.id == id) {
                    continue;
                }
                runs.push(PlannedRun {
                    id,
                    config,
                    variant: variant.map(|v| v.name.clone()),
                    cell: cell
                        .iter()
                        .map(|s| (s.key.clone(), s.value.clone()))
                        .collect(),
                });
            }
        }
    }
    Ok(runs)
}
