//! Dotted keys (`env.sigma_obs`, `agent.learner`): parsing a setting's text, and setting it
//! in a config's JSON tree, refusing unknown keys and values of another kind.

use serde::Deserialize;
use serde_json::Value;

use super::ConfigError;
use crate::agent::{Learner, LEARNER_KEY};

/// The kind of a JSON value, as an error message names it.
fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "a boolean (true or false)",
        Value::Number(n) if n.is_f64() => "a number",
        Value::Number(_) => "an integer",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "a table",
    }
}

/// `text` as the TOML value it spells, if it spells one.
fn toml_value(text: &str) -> Option<toml::Value> {
    #[derive(Deserialize)]
    struct Holder {
        v: toml::Value,
    }
    toml::from_str::<Holder>(&format!("v = {text}"))
        .ok()
        .map(|h| h.v)
}

/// Parses an override's text as a TOML value (`0.5`, `true`, `[1, 2]`, `"x"`); a bare word
/// that is no TOML value is taken as a string (`--set algorithm=aerdpg`).
pub fn parse_value(text: &str) -> Value {
    as_json(text, toml_value(text))
}

/// The JSON of `parsed` (what `text` spells as TOML), or `text` as a string.
fn as_json(text: &str, parsed: Option<toml::Value>) -> Value {
    parsed
        .and_then(|v| serde_json::to_value(v).ok())
        .unwrap_or_else(|| Value::String(text.to_string()))
}

/// [`parse_value`] for the setting `key`, refusing what JSON cannot hold (`inf`, `nan`, also
/// inside a list) instead of passing it on as nothing.
pub fn parse_setting(key: &str, text: &str) -> Result<Value, ConfigError> {
    fn finite(v: &toml::Value) -> bool {
        match v {
            toml::Value::Float(x) => x.is_finite(),
            toml::Value::Array(items) => items.iter().all(finite),
            toml::Value::Table(t) => t.values().all(finite),
            _ => true,
        }
    }
    match toml_value(text) {
        Some(v) if !finite(&v) => Err(ConfigError::new(
            key,
            format!("got {text}; allowed: finite numbers only (no inf or nan)"),
        )),
        parsed => Ok(as_json(text, parsed)),
    }
}

/// `items` (settings, by `key_of`) with those naming a learner first, the rest in their order:
/// a learner's keys are a base that the other settings beside it refine, whatever the order
/// they were written in.
pub fn learners_first<T>(items: &[T], key_of: impl Fn(&T) -> &str) -> Vec<&T> {
    let (mut first, rest): (Vec<&T>, Vec<&T>) =
        items.iter().partition(|s| key_of(s) == LEARNER_KEY);
    first.extend(rest);
    first
}

/// Sets `key` in the JSON tree, refusing unknown keys and values of another kind. The key
/// [`LEARNER_KEY`] sets every key of the named [`Learner`].
pub fn set_in(tree: &mut Value, key: &str, value: Value) -> Result<(), ConfigError> {
    if key == LEARNER_KEY {
        let learner = Learner::from_setting(&value).map_err(|m| ConfigError::new(key, m))?;
        for (k, v) in learner.settings() {
            set_in(tree, &k, v)?;
        }
        return Ok(());
    }
    let mut node = tree;
    let parts: Vec<&str> = key.split('.').collect();
    for (depth, part) in parts.iter().enumerate() {
        let here = parts[..depth].join(".");
        let Value::Object(map) = node else {
            return Err(ConfigError::new(
                key,
                format!("{here} is a value, not a table"),
            ));
        };
        if !map.contains_key(*part) {
            let allowed: Vec<&str> = map.keys().map(String::as_str).collect();
            let within = if here.is_empty() {
                "the top level".to_string()
            } else {
                format!("[{here}]")
            };
            return Err(ConfigError::new(
                key,
                format!(
                    "unknown key `{part}`; allowed keys in {within}: {}",
                    allowed.join(", ")
                ),
            ));
        }
        node = map.get_mut(*part).expect("checked above");
    }
    let compatible = match (&*node, &value) {
        (Value::Number(old), Value::Number(new)) => old.is_f64() || !new.is_f64(),
        (Value::Bool(_), Value::Bool(_)) | (Value::String(_), Value::String(_)) => true,
        (Value::Array(_), Value::Array(_)) => true,
        (Value::Null, _) | (_, Value::Null) => true,
        _ => false,
    };
    if let Value::Object(map) = &*node {
        let keys: Vec<&str> = map.keys().map(String::as_str).collect();
        return Err(ConfigError::new(
            key,
            format!("is a table; set one of its keys: {}", keys.join(", ")),
        ));
    }
    if !compatible {
        return Err(ConfigError::new(
            key,
            format!("expected {}, got {} ({value})", kind(node), kind(&value)),
        ));
    }
    *node = value;
    Ok(())
}
