//! The error of a bad setting, and the range check every section's `validate` uses: a leaf
//! module, so that the sections' configs import it without importing [`super::Config`].

/// A bad key or value, with what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct ConfigError {
    /// The dotted key.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl ConfigError {
    pub(crate) fn new(key: &str, message: impl Into<String>) -> Self {
        Self {
            key: key.to_string(),
            message: message.into(),
        }
    }
}

/// `Ok` if `ok`, else an error naming `key` and what is allowed.
pub(crate) fn check(ok: bool, key: &str, allowed: &str) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::new(key, allowed))
    }
}
