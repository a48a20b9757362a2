//! Helpers shared by the integration tests.
#![allow(dead_code)]

use softpneu::{Model, Scenario};
use std::path::{Path, PathBuf};

/// The repository's root: the manifest's folder for the command-line crate's tests, its
/// parent for the core crate's (env/).
pub fn repo_dir() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    if here.join("scenarios").is_dir() {
        here.to_path_buf()
    } else {
        here.join("..")
    }
}

/// The repository's scenarios directory.
pub fn scenarios_dir() -> PathBuf {
    repo_dir().join("scenarios")
}

/// A scenario from TOML text (includes resolve against `scenarios/`).
pub fn scenario(text: &str) -> softpneu::Result<Scenario> {
    Scenario::from_toml_str(text, "<test>", &scenarios_dir(), &[])
}

/// A model from TOML text; panics with the error on failure.
pub fn model(text: &str) -> Model {
    Model::new(scenario(text).unwrap_or_else(|e| panic!("{e}"))).unwrap_or_else(|e| panic!("{e}"))
}

/// The fidelity pneumatic chain: the tube as a segmented line and the chamber gas with heat
/// transfer to the wall (docs/pneumatics.md).
pub const FIDELITY: &[&str] = &["tube.model=segmented", "chamber.thermal_model=heat_transfer"];

/// A model from TOML text with dotted overrides; panics with the error on failure.
pub fn model_with(text: &str, overrides: &[&str]) -> Model {
    let ov: Vec<_> = overrides.iter().map(|o| softpneu::scenario::parse_override(o).unwrap()).collect();
    let s = Scenario::from_toml_str(text, "<test>", &scenarios_dir(), &ov).unwrap_or_else(|e| panic!("{e}"));
    Model::new(s).unwrap_or_else(|e| panic!("{e}"))
}
