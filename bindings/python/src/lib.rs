//! Python bindings of softpneu (`softpneu._softpneu`): the native single env, batched env,
//! evaluation harness and baselines over the Rust core. Every call into the core goes through
//! `guard::run` (GIL released, Ctrl-C honoured, no panic crossing over) and every Rust error
//! becomes its own `softpneu.exceptions` class (`errors`).

mod baselines;
mod env;
mod errors;
mod evaluate;
mod fit;
mod guard;
mod info;
mod pickle;
mod registry;
mod vector;

use pyo3::prelude::*;

#[pymodule]
fn _softpneu(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::add_to(m)?;
    m.add_function(wrap_pyfunction!(registry::env_specs, m)?)?;
    m.add_function(wrap_pyfunction!(registry::retired_envs, m)?)?;
    m.add_function(wrap_pyfunction!(registry::normalized_score, m)?)?;
    m.add_function(wrap_pyfunction!(registry::env_source, m)?)?;
    m.add_function(wrap_pyfunction!(registry::action_modes, m)?)?;
    m.add_function(wrap_pyfunction!(registry::builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(registry::builtin_scenario, m)?)?;
    m.add_class::<env::NativeEnv>()?;
    m.add_class::<vector::NativeBatch>()?;
    m.add_class::<evaluate::NativeEvaluation>()?;
    m.add_class::<evaluate::NativeResult>()?;
    m.add_function(wrap_pyfunction!(fit::fit_json, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::baseline_names, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::compare_plan, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluation_limits, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::max_threads, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluation_settings, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::comparison_markdown, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::comparison_csv, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::comparison_episodes_csv, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::comparison_figures, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::sweep_points, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::sweep_markdown, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::sweep_csv, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::sweep_figures, m)?)?;
    m.add_class::<baselines::PaperModel>()?;
    m.add_class::<baselines::LoadEstimator>()?;
    m.add_class::<baselines::InverseEquilibriumModel>()?;
    m.add_class::<baselines::LengthController>()?;
    m.add_class::<baselines::CompliantController>()?;
    m.add_function(wrap_pyfunction!(baselines::cross_validate, m)?)?;
    m.add_function(wrap_pyfunction!(baselines::convergence_time, m)?)?;
    m.add_function(wrap_pyfunction!(baselines::threshold_from_resting_errors, m)?)?;
    Ok(())
}
