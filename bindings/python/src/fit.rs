//! `softpneu.fit`: system identification (the core's `fit` layer, docs/fitting.md), the same
//! call and the same numbers as `softpneu fit`, returned as the JSON of `fit.json`.

use crate::guard;
use pyo3::prelude::*;
use softpneu::fit::{self, FitOptions, Log, Loss, ParamSpec};
use softpneu::scenario::parse_overrides;
use softpneu::{Model, Scenario};
use std::path::Path;

/// Fits `params` (`FIELD` or `FIELD=LO..HI`) of the scenario (a TOML file, or a built-in name)
/// to the CSV `logs`; the result as `fit.json`'s text, with `fitted_toml` added.
#[pyfunction]
#[pyo3(signature = (scenario, logs, params, overrides, starts, seed, loss, weights, signals, noise_samples, refits, bootstrap))]
#[allow(clippy::too_many_arguments)]
pub fn fit_json(
    py: Python<'_>,
    scenario: String,
    logs: Vec<String>,
    params: Vec<String>,
    overrides: Vec<String>,
    starts: Option<usize>,
    seed: u64,
    loss: String,
    weights: Vec<(String, f64)>,
    signals: Option<Vec<String>>,
    noise_samples: Option<usize>,
    refits: Option<usize>,
    bootstrap: usize,
) -> PyResult<String> {
    guard::run(py, "fit", move |progress| {
        let ov = parse_overrides(&overrides)?;
        let s = Scenario::from_source(&scenario, &ov)?;
        let model = Model::new(s.clone())?;
        let specs = params.iter().map(|p| ParamSpec::parse(p)).collect::<softpneu::Result<Vec<_>>>()?;
        let logs = logs.iter().map(|l| Log::read(Path::new(l), &model, signals.as_deref())).collect::<softpneu::Result<Vec<_>>>()?;
        let opts = FitOptions {
            starts: starts.unwrap_or(1),
            auto_starts: starts.is_none(),
            seed,
            loss: Loss::parse(&loss)?,
            weights,
            noise_samples,
            refits,
            bootstrap,
            ..Default::default()
        };
        let r = fit::fit_with(&s, &ov, &logs, &specs, &opts, progress)?;
        let mut json = softpneu_output::fit::json(&r);
        json["fitted_toml"] = serde_json::Value::String(softpneu_output::fit::toml(&r, &format!("softpneu.fit {scenario}")));
        Ok(json.to_string())
    })
}
