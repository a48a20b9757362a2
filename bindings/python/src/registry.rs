//! The registered envs and the built-in scenarios as the Python package sees them: it registers
//! every id with gymnasium from [`env_specs`] and loads scenarios through [`load_model`].

use crate::{errors, guard};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softpneu::envs::registry;
use softpneu::error::ScenarioError;
use softpneu::physics::pneumatics::controller::ActionMode;
use softpneu::scenario::parse_overrides;
use softpneu::{evaluate, Error, Model, Scenario};
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// Loads a scenario: a path to a TOML file if it exists, else a built-in name; `overrides` are
/// `field.path=value` strings (values in TOML syntax). `env`, the (id, built-in scenario) of the
/// env class it is loaded for: the result must be that env's robot and task
/// ([`evaluate::check_same_task`]).
pub fn load_model(source: &str, overrides: &[String], env: Option<&(String, String)>) -> softpneu::Result<Arc<Model>> {
    let ov = parse_overrides(overrides)?;
    let scenario = Scenario::from_source(source, &ov)?;
    if let Some((label, own)) = env {
        evaluate::check_same_task(label, &evaluate::load_scenario(own, &[])?, &scenario, source)?;
    }
    Ok(Arc::new(Model::new(scenario)?))
}

/// Label of a scenario read back from a copy (a pickle) rather than from a file.
pub const RESOLVED: &str = "<resolved scenario of a copy>";

/// Builds a model from [`Scenario::to_resolved_toml`] text (what a pickle carries).
pub fn load_resolved(text: &str) -> softpneu::Result<Arc<Model>> {
    Ok(Arc::new(Model::new(Scenario::from_toml_str(text, RESOLVED, Path::new("builtin:"), &[])?)?))
}

/// Every registered env, in documentation order: dicts of `id` (without the namespace),
/// `full_id`, `scenario` (its built-in scenario), `class` (the env class in `softpneu.envs`; the
/// vector class is `{class}Vector` in `softpneu.vector`), `max_episode_steps` and `episode_s`
/// (the scenario's `task.episode_s`), `control_period_s`, `digest` (the pinned dynamics
/// digest, `0x…`), and the score anchors `zero_return`, `best_baseline`, `best_return`
/// (gymnasium's `reward_threshold`).
#[pyfunction]
pub fn env_specs(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    // Derived by loading every scenario: once per process (the package's modules all ask).
    static LENGTHS: OnceLock<softpneu::Result<Vec<(u64, f64, f64)>>> = OnceLock::new();
    let lengths = guard::run(py, "env_specs", |_| {
        LENGTHS
            .get_or_init(|| {
                registry::ENVS
                    .iter()
                    .map(|s| {
                        let p = Scenario::builtin(s.scenario, &[])?.params;
                        Ok((s.max_episode_steps()?, p.task.episode_s, p.sim.control_period_s))
                    })
                    .collect()
            })
            .clone()
    })?;
    registry::ENVS
        .iter()
        .zip(lengths)
        .map(|(s, (steps, episode_s, period))| {
            let d = PyDict::new(py);
            d.set_item("id", s.id)?;
            d.set_item("full_id", s.full_id())?;
            d.set_item("scenario", s.scenario)?;
            d.set_item("class", s.class)?;
            d.set_item("max_episode_steps", steps)?;
            d.set_item("episode_s", episode_s)?;
            d.set_item("control_period_s", period)?;
            d.set_item("digest", format!("{:#018x}", s.digest))?;
            d.set_item("zero_return", s.anchors.zero)?;
            d.set_item("best_baseline", s.anchors.best)?;
            d.set_item("best_return", s.anchors.best_return)?;
            Ok(d)
        })
        .collect()
}

/// The ids no longer registered: dicts of `id`, `full_id`, `successor` (the full id of the same
/// task on the dynamics as shipped) and `why`.
#[pyfunction]
pub fn retired_envs(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    registry::RETIRED
        .iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("id", r.id)?;
            d.set_item("full_id", format!("{}/{}", registry::NAMESPACE, r.id))?;
            d.set_item("successor", format!("{}/{}", registry::NAMESPACE, r.successor))?;
            d.set_item("why", r.why)?;
            Ok(d)
        })
        .collect()
}

/// The normalised score of an episode return on a registered id (`softpneu.normalized_score`).
#[pyfunction]
pub fn normalized_score(py: Python<'_>, env_id: &str, episode_return: f64) -> PyResult<f64> {
    guard::run(py, "normalized_score", |_| registry::normalized_score(env_id, episode_return))
}

/// The scenario source of an env label (a registered id, a built-in scenario name or a TOML
/// file); an `UnknownArgumentChoiceError` listing the ids otherwise.
#[pyfunction]
pub fn env_source(py: Python<'_>, label: &str) -> PyResult<String> {
    guard::run(py, "env_source", |_| evaluate::env_source(label))
}

/// What `action_mode=` takes: the choices of the scenario's `controller.action_mode`.
#[pyfunction]
pub fn action_modes() -> Vec<&'static str> {
    ActionMode::CHOICES.to_vec()
}

/// The names of the built-in scenarios.
#[pyfunction]
pub fn builtin_scenarios() -> Vec<&'static str> {
    softpneu::scenario::BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// The text of a built-in scenario.
#[pyfunction]
pub fn builtin_scenario(py: Python<'_>, name: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    let name = name.cast::<pyo3::types::PyString>().map_err(|_| {
        let e = softpneu::error::ArgumentError::invalid(
            "builtin_scenario",
            "name",
            format!("a {}, expected a str (one of builtin_scenarios())", name.get_type().name().map(|n| n.to_string()).unwrap_or_default()),
        );
        errors::to_py(py, Error::Argument(e))
    })?;
    let name = name.to_string_lossy().into_owned();
    let name = name.as_str();
    softpneu::scenario::builtin(name).ok_or_else(|| {
        errors::to_py(py, Error::Scenario(ScenarioError::File { file: name.into(), reason: "no such built-in scenario".into() }))
    })
}
