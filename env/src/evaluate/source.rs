//! Which scenario an evaluation runs: env ids resolved through the registry, built-in names
//! and TOML files, and the check that a file given for an env is that env's robot and task.

use crate::envs::registry::{EnvSpec, ENVS};
use crate::error::{ArgumentError, Error, Result, ScenarioError};
use crate::Scenario;
use std::path::Path;

/// The scenario source of an env label: the built-in scenario of a registered id, else the
/// label itself if it names a built-in scenario or an existing TOML file; otherwise an
/// [`ArgumentError::UnknownChoice`] on `env_id` listing the registered ids ([`ENVS`]).
pub fn env_source(label: &str) -> Result<String> {
    if let Some(spec) = EnvSpec::find(label) {
        return Ok(spec.scenario.to_string());
    }
    if crate::scenario::builtin(label).is_some() || Path::new(label).is_file() {
        return Ok(label.to_string());
    }
    if crate::envs::registry::Retired::find(label).is_some() {
        // The error names the retired id's successor.
        return EnvSpec::get(label).map(|s| s.scenario.to_string());
    }
    Err(Error::Argument(ArgumentError::UnknownChoice {
        function: "evaluate".into(),
        argument: "env_id".into(),
        value: label.into(),
        allowed: format!("{:?} (or a built-in scenario name, or a TOML file)", ENVS.iter().map(|s| s.id).collect::<Vec<_>>()),
    }))
}

/// Loads a scenario source: a TOML file if one exists at that path, else a built-in name
/// ([`Scenario::from_source`]).
pub fn load_scenario(source: &str, overrides: &[(String, toml::Value)]) -> Result<Scenario> {
    Scenario::from_source(source, overrides)
}

/// Checks that `scenario` (loaded from `file`, given as the scenario of env `label`, with any
/// overrides) is the same robot and task as the env's own scenario `expected`: a scenario file or
/// an override (`scenario.robot`, `task.kind`) that made an env another robot or task would put
/// that env's name on another task's numbers.
pub fn check_same_task(label: &str, expected: &Scenario, scenario: &Scenario, file: &str) -> Result<()> {
    let (e, g) = (&expected.params, &scenario.params);
    if (e.scenario.robot, e.task.kind) == (g.scenario.robot, g.task.kind) {
        return Ok(());
    }
    Err(Error::Scenario(ScenarioError::Inconsistent {
        file: file.into(),
        fields: vec!["scenario.robot".into(), "task.kind".into()],
        message: format!(
            "{label} is robot {}, task {}, but its scenario with these overrides is robot {}, task {}; an env's robot and task \
             are its id's: give a scenario (or overrides) of the same robot and task, or load the other scenario by its own name",
            e.scenario.robot.as_str(),
            e.task.kind.as_str(),
            g.scenario.robot.as_str(),
            g.task.kind.as_str()
        ),
    }))
}

/// Loads the scenario of an env label ([`env_source`]) with `overrides`, checked to be the
/// label's own robot and task ([`check_same_task`]).
pub fn load_env(label: &str, overrides: &[(String, toml::Value)]) -> Result<Scenario> {
    let source = env_source(label)?;
    let scenario = load_scenario(&source, overrides)?;
    if !overrides.is_empty() {
        let name = EnvSpec::find(label).map_or(label, |s| s.id);
        check_same_task(name, &load_scenario(&source, &[])?, &scenario, &source)?;
    }
    Ok(scenario)
}
