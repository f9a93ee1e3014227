//! Configuration errors: every one names the file, the key (as `[section] KEY`) and the reason.

use std::fmt;

/// Why a configuration or mission file was rejected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The file (or `<embedded default>`; empty when no file is involved, e.g. a parameter
    /// set by name).
    pub file: String,
    /// Where in the file: `[section] KEY`, `item 3 field `lat``, or empty for the whole file.
    pub location: String,
    /// What is wrong.
    pub reason: String,
}

impl ConfigError {
    /// An error at `location` in `file`.
    pub fn new(file: &str, location: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            file: file.to_owned(),
            location: location.into(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.file.is_empty() {
            write!(f, "{}: ", self.file)?;
        }
        if self.location.is_empty() {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "{} {}", self.location, self.reason)
        }
    }
}

impl std::error::Error for ConfigError {}
