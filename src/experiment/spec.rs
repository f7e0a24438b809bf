//! Experiment spec files: parsing with source locations, `extends`, and validation.
//!
//! ```toml
//! extends = "table2.toml"          # optional, relative to this file
//! [experiment]
//! name = "ablation-alpha"
//! seeds = 3                        # a count (0..n) or a list [0, 4, 7]
//! [grid]                           # axes: any config key, cartesian product
//! algorithm = ["aerdpg"]
//! "env.p" = [0.25]
//! [train]                          # [env] [agent] [replay] [train] [eval]: override defaults
//! episodes = 2000
//! [[variant]]                      # named override sets, multiplying the grid
//! name = "ramp-250"
//! "replay.alpha.end_episode" = 250
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use serde_json::Value;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

use crate::config::{set_in, Config};

/// Where something was written in a spec file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The spec file.
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.column)
    }
}

/// A spec that cannot run, with where and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct SpecError {
    /// The file (and position, where known).
    pub file: PathBuf,
    /// Line and column, where known.
    pub position: Option<(usize, usize)>,
    /// The key concerned.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((line, column)) = self.position {
            write!(f, ":{line}:{column}")?;
        }
        if self.key.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": `{}`: {}", self.key, self.message)
        }
    }
}

impl SpecError {
    fn at(loc: &Location, key: &str, message: impl Into<String>) -> Self {
        Self {
            file: loc.file.clone(),
            position: Some((loc.line, loc.column)),
            key: key.into(),
            message: message.into(),
        }
    }

    fn in_file(file: &Path, key: &str, message: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            position: None,
            key: key.into(),
            message: message.into(),
        }
    }
}

/// A config value as written, with its location.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// Dotted config key.
    pub key: String,
    /// The value.
    pub value: Value,
    /// Where the value was written.
    pub at: Location,
}

/// A named set of overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Its name.
    pub name: String,
    /// Its settings.
    pub settings: Vec<Setting>,
}

/// One grid axis: a config key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted config key.
    pub key: String,
    /// The values, in order.
    pub values: Vec<Setting>,
}

/// A parsed, validated experiment spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// Experiment name (the results subdirectory).
    pub name: String,
    /// The file this spec was loaded from.
    pub file: PathBuf,
    /// Seeds, one run per seed per cell.
    pub seeds: Vec<u64>,
    /// Overrides of the defaults, base files first.
    pub settings: Vec<Setting>,
    /// Grid axes.
    pub grid: Vec<Axis>,
    /// Variants (empty: one unnamed).
    pub variants: Vec<Variant>,
}

const SECTIONS: [&str; 5] = ["env", "agent", "replay", "train", "eval"];

struct Source<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Source<'_> {
    fn loc(&self, offset: usize) -> Location {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        Location {
            file: self.file.to_path_buf(),
            line,
            column,
        }
    }

    fn json(&self, v: &Spanned<DeValue<'_>>, key: &str) -> Result<Value, SpecError> {
        let bad = |m: &str| SpecError::at(&self.loc(v.span().start), key, m);
        Ok(match v.get_ref() {
            DeValue::String(s) => Value::String(s.to_string()),
            DeValue::Boolean(b) => Value::Bool(*b),
            DeValue::Integer(i) => {
                let n = i64::from_str_radix(i.as_str(), i.radix())
                    .map_err(|_| bad("integer out of range"))?;
                Value::from(n)
            }
            DeValue::Float(f) => {
                let x: f64 = f.as_str().parse().map_err(|_| bad("not a number"))?;
                serde_json::Number::from_f64(x)
                    .map(Value::Number)
                    .ok_or_else(|| bad("must be a finite number"))?
            }
            DeValue::Datetime(_) => return Err(bad("dates are not config values")),
            DeValue::Array(items) => Value::Array(
                items
                    .iter()
                    .map(|x| self.json(x, key))
                    .collect::<Result<_, _>>()?,
            ),
            DeValue::Table(t) => {
                let mut map = serde_json::Map::new();
                for (k, x) in t.iter() {
                    map.insert(k.get_ref().to_string(), self.json(x, key)?);
                }
                Value::Object(map)
            }
        })
    }

    /// Flattens a table into dotted settings under `prefix`.
    fn flatten(
        &self,
        table: &DeTable<'_>,
        prefix: &str,
        out: &mut Vec<Setting>,
    ) -> Result<(), SpecError> {
        for (k, v) in table.iter() {
            let key = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            match v.get_ref() {
                DeValue::Table(t) => self.flatten(t, &key, out)?,
                _ => out.push(Setting {
                    value: self.json(v, &key)?,
                    key,
                    at: self.loc(k.span().start),
                }),
            }
        }
        Ok(())
    }
}

/// Checks that `setting` names a config key and has a value of the right type.
fn check_setting(s: &Setting) -> Result<(), SpecError> {
    if s.key == "seed" {
        return Err(SpecError::at(
            &s.at,
            &s.key,
            "seeds are set by `seeds` in [experiment]",
        ));
    }
    let mut tree = Config::default().to_value();
    set_in(&mut tree, &s.key, s.value.clone())
        .map_err(|e| SpecError::at(&s.at, &s.key, e.message))?;
    serde_json::from_value::<Config>(tree)
        .map_err(|e| SpecError::at(&s.at, &s.key, e.to_string()))?;
    Ok(())
}

fn table<'a, 'i>(
    v: &'a Spanned<DeValue<'i>>,
    src: &Source<'_>,
    key: &str,
) -> Result<&'a DeTable<'i>, SpecError> {
    match v.get_ref() {
        DeValue::Table(t) => Ok(t),
        _ => Err(SpecError::at(
            &src.loc(v.span().start),
            key,
            "must be a table",
        )),
    }
}

impl Spec {
    /// Reads, resolves `extends` and validates the spec at `path`. Nothing is written.
    pub fn load(path: &Path) -> Result<Spec, SpecError> {
        Self::load_chain(path, &mut Vec::new())
    }

    fn load_chain(path: &Path, seen: &mut Vec<PathBuf>) -> Result<Spec, SpecError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SpecError::in_file(path, "", format!("cannot read the spec: {e}")))?;
        let canonical = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        if seen.contains(&canonical) {
            return Err(SpecError::in_file(path, "extends", "extends forms a cycle"));
        }
        seen.push(canonical);
        Self::parse(path, &text, seen)
    }

    /// Parses spec text as if read from `file` (`extends` resolves against its directory).
    pub fn parse_str(file: &Path, text: &str) -> Result<Spec, SpecError> {
        Self::parse(file, text, &mut vec![file.to_path_buf()])
    }

    fn parse(file: &Path, text: &str, seen: &mut Vec<PathBuf>) -> Result<Spec, SpecError> {
        let src = Source { file, text };
        let root = DeTable::parse(text).map_err(|e| {
            let position = e
                .span()
                .map(|s| src.loc(s.start))
                .map(|l| (l.line, l.column));
            SpecError {
                file: file.to_path_buf(),
                position,
                key: String::new(),
                message: e.message().to_string(),
            }
        })?;
        let root = root.get_ref();

        let mut spec = match root.get("extends") {
            Some(v) => {
                let DeValue::String(base) = v.get_ref() else {
                    return Err(SpecError::at(
                        &src.loc(v.span().start),
                        "extends",
                        "must be a file name string",
                    ));
                };
                let base_path = file.parent().unwrap_or(Path::new(".")).join(base.as_ref());
                if !base_path.exists() {
                    return Err(SpecError::at(
                        &src.loc(v.span().start),
                        "extends",
                        format!("{} does not exist", base_path.display()),
                    ));
                }
                Self::load_chain(&base_path, seen)?
            }
            None => Spec {
                name: String::new(),
                file: file.to_path_buf(),
                seeds: vec![0],
                settings: vec![],
                grid: vec![],
                variants: vec![],
            },
        };
        spec.file = file.to_path_buf();

        for (k, v) in root.iter() {
            let key = k.get_ref().as_ref();
            let at = src.loc(k.span().start);
            match key {
                "extends" => {}
                "experiment" => {
                    for (ek, ev) in table(v, &src, key)?.iter() {
                        let ekey = format!("experiment.{}", ek.get_ref());
                        let eat = src.loc(ev.span().start);
                        match (ek.get_ref().as_ref(), src.json(ev, &ekey)?) {
                            ("name", Value::String(n)) if valid_name(&n) => {
                                spec.name = n;
                            }
                            ("name", _) => {
                                return Err(SpecError::at(&eat, &ekey, "must be a non-empty name of letters, digits, '-', '_' or '.'"))
                            }
                            ("seeds", Value::Number(n)) => match n.as_u64() {
                                Some(c) if c > 0 => spec.seeds = (0..c).collect(),
                                _ => return Err(SpecError::at(&eat, &ekey, "a seed count must be a positive integer")),
                            },
                            ("seeds", Value::Array(list)) => {
                                let seeds: Option<Vec<u64>> = list.iter().map(Value::as_u64).collect();
                                match seeds {
                                    Some(s) if !s.is_empty() => spec.seeds = s,
                                    _ => return Err(SpecError::at(&eat, &ekey, "a seed list must be non-empty non-negative integers")),
                                }
                            }
                            ("seeds", _) => return Err(SpecError::at(&eat, &ekey, "a positive count or a list of non-negative integers")),
                            ("description", Value::String(_)) => {}
                            _ => {
                                return Err(SpecError::at(&src.loc(ek.span().start), &ekey, "unknown key; allowed in [experiment]: name, seeds, description"))
                            }
                        }
                    }
                }
                "grid" => {
                    for (gk, gv) in table(v, &src, key)?.iter() {
                        let gkey = gk.get_ref().to_string();
                        let gat = src.loc(gk.span().start);
                        let DeValue::Array(items) = gv.get_ref() else {
                            return Err(SpecError::at(&gat, &gkey, "a grid axis is a list of values"));
                        };
                        if items.is_empty() {
                            return Err(SpecError::at(&gat, &gkey, "a grid axis needs at least one value"));
                        }
                        let values = items
                            .iter()
                            .map(|x| Ok(Setting { key: gkey.clone(), value: src.json(x, &gkey)?, at: src.loc(x.span().start) }))
                            .collect::<Result<Vec<_>, SpecError>>()?;
                        values.iter().try_for_each(check_setting)?;
                        match spec.grid.iter_mut().find(|a| a.key == gkey) {
                            Some(axis) => axis.values = values,
                            None => spec.grid.push(Axis { key: gkey, values }),
                        }
                    }
                }
                "variant" => {
                    let DeValue::Array(items) = v.get_ref() else {
                        return Err(SpecError::at(&at, key, "variants are [[variant]] tables"));
                    };
                    // A spec's own variants replace those of the spec it extends.
                    spec.variants.clear();
                    for item in items.iter() {
                        let t = table(item, &src, key)?;
                        let Some(Value::String(name)) = t.get("name").map(|n| src.json(n, "variant.name")).transpose()? else {
                            return Err(SpecError::at(&src.loc(item.span().start), "variant.name", "every [[variant]] needs a name string"));
                        };
                        if spec.variants.iter().any(|x| x.name == name) {
                            return Err(SpecError::at(&src.loc(item.span().start), "variant.name", format!("variant `{name}` is defined twice")));
                        }
                        let mut settings = Vec::new();
                        for (vk, vv) in t.iter().filter(|(k, _)| k.get_ref() != "name") {
                            match vv.get_ref() {
                                DeValue::Table(sub) => src.flatten(sub, vk.get_ref(), &mut settings)?,
                                _ => settings.push(Setting { key: vk.get_ref().to_string(), value: src.json(vv, vk.get_ref())?, at: src.loc(vk.span().start) }),
                            }
                        }
                        settings.iter().try_for_each(check_setting)?;
                        spec.variants.push(Variant { name, settings });
                    }
                }
                "algorithm" => {
                    let s = Setting { key: key.into(), value: src.json(v, key)?, at };
                    check_setting(&s)?;
                    spec.settings.push(s);
                }
                section if SECTIONS.contains(&section) => {
                    let mut settings = Vec::new();
                    src.flatten(table(v, &src, key)?, section, &mut settings)?;
                    settings.iter().try_for_each(check_setting)?;
                    spec.settings.extend(settings);
                }
                "robustness" | "axis" => {
                    return Err(SpecError::at(
                        &at,
                        key,
                        "this is a robustness spec, not a sweep: run it with `auvtrack robustness`",
                    ))
                }
                _ => {
                    return Err(SpecError::at(
                        &at,
                        key,
                        "unknown top-level key; allowed: extends, experiment, grid, variant, algorithm, env, agent, replay, train, eval",
                    ))
                }
            }
        }
        if spec.name.is_empty() {
            return Err(SpecError::in_file(
                file,
                "experiment.name",
                "the spec needs [experiment] name = \"...\"",
            ));
        }
        Ok(spec)
    }

    /// Where the setting responsible for `key` was written: the last of `chosen` that sets the
    /// key, a table containing it, or a key inside it.
    pub fn location_of(&self, key: &str, chosen: &[&Setting]) -> Option<Location> {
        chosen
            .iter()
            .rev()
            .find(|s| {
                s.key == key
                    || key.starts_with(&format!("{}.", s.key))
                    || s.key.starts_with(&format!("{key}."))
            })
            .map(|s| s.at.clone())
    }

    /// An error about `key` at `at` (or in the file).
    pub fn error(&self, at: Option<Location>, key: &str, message: impl Into<String>) -> SpecError {
        match at {
            Some(loc) => SpecError::at(&loc, key, message),
            None => SpecError::in_file(&self.file, key, message),
        }
    }
}

fn valid_name(n: &str) -> bool {
    !n.is_empty()
        && n.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        && !n.starts_with('.')
}
