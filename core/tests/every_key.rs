//! Every `--set` key refuses a value of the wrong kind, a non-finite number and (for counts) a
//! negative one, with an error naming that key: a table over `Config::keys()`.

use auvtrack_core::config::{parse_setting, Config};
use serde_json::Value;

fn default_at(key: &str) -> Value {
    key.split('.')
        .fold(Config::default().to_value(), |v, part| v[part].clone())
}

/// Texts of the wrong kind for a key whose default is `v`, as `--set` would pass them.
fn wrong_kinds(v: &Value) -> Vec<&'static str> {
    match v {
        Value::Bool(_) => vec!["1", "\"yes\"", "[true]"],
        Value::Number(n) if n.is_f64() => vec!["\"fast\"", "true", "[0.5]"],
        Value::Number(_) => vec!["1.5", "\"fast\"", "true", "-1"],
        Value::String(_) => vec!["1", "true", "[\"x\"]", "nosuch"],
        Value::Array(_) => vec!["1", "\"x\"", "true"],
        Value::Null => vec!["\"x\"", "true", "-1"],
        Value::Object(_) => vec![],
    }
}

#[test]
fn every_key_refuses_the_wrong_kind_naming_it() {
    let keys = Config::keys();
    assert!(keys.len() > 40, "{}", keys.len());
    for key in &keys {
        for text in wrong_kinds(&default_at(key)) {
            let mut c = Config::default();
            let e = c
                .apply_overrides(&[format!("{key}={text}")])
                .expect_err(&format!("{key}={text} accepted"));
            assert_eq!(&e.key, key, "{key}={text}: {e}");
            assert!(!e.message.is_empty(), "{key}={text}");
            assert_eq!(c, Config::default(), "{key}={text} changed the config");
        }
    }
}

#[test]
fn every_numeric_key_refuses_inf_and_nan_naming_it() {
    for key in Config::keys() {
        let numeric = matches!(default_at(&key), Value::Number(_) | Value::Null)
            || default_at(&key)
                .as_array()
                .is_some_and(|a| a.iter().all(Value::is_number));
        if !numeric {
            continue;
        }
        for text in ["inf", "-inf", "nan", "[1.0, nan]"] {
            let e = Config::default()
                .apply_overrides(&[format!("{key}={text}")])
                .expect_err(&format!("{key}={text} accepted"));
            assert_eq!(e.key, key, "{key}={text}: {e}");
            assert!(e.message.contains("finite"), "{key}={text}: {e}");
        }
    }
    assert!(parse_setting("x", "0.5").is_ok());
    assert!(parse_setting("x", "[0.0, 1e300]").is_ok());
}
