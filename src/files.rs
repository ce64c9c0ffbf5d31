//! Reading config and scenario files: the core (`quadsim-core`) parses text and never opens a
//! file, so the reading lives here. `use quadsim::files::FromFile;` and then
//! `Config::from_file(path)` / `Scenario::from_file(path)` read, parse and validate as before.

use std::path::Path;

use crate::config::{Config, ConfigError};
use crate::scenario::{Scenario, ScenarioError};

/// Reads, parses and validates a file of this type; an unreadable file is the type's own
/// `Read` error, naming the path.
pub trait FromFile: Sized {
    type Error;
    fn from_file(path: &Path) -> Result<Self, Self::Error>;
}

impl FromFile for Config {
    type Error = ConfigError;

    /// Reads, parses and validates a params file.
    fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|err| ConfigError::Read {
            path: path.display().to_string(),
            err,
        })?;
        Config::from_yaml(&text)
    }
}

impl FromFile for Scenario {
    type Error = ScenarioError;

    /// Reads, parses and validates a scenario file.
    fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|err| ScenarioError::Read {
            path: path.display().to_string(),
            err,
        })?;
        Scenario::from_yaml(&text)
    }
}
