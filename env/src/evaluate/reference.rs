//! The reference episodes of a registered id: the `zero` baseline and every applicable paper
//! baseline on [`REFERENCE_EPISODES`] episodes from [`REFERENCE_SEED`], and the [`Anchors`]
//! they give (the normalised score's 0 and 1, gymnasium's `reward_threshold`).

use super::metrics::{RETURN, SUCCESS};
use super::runner::{evaluate_baseline, EvalSpec};
use super::stats::{summarise, Summary};
use crate::envs::registry::{Anchors, EnvSpec, REFERENCE_EPISODES, REFERENCE_SEED};
use crate::error::{Error, Progress, Result, ScenarioError};
use crate::policy::BASELINES;
use crate::scenario::Scenario;
use crate::sim::Model;
use std::sync::Arc;

/// The baselines that are not a paper's controller (they anchor the scale or bound it below).
pub const REFERENCE_ONLY: &[&str] = &["zero", "random"];

/// One baseline's returns on an id's reference episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRow {
    /// The baseline.
    pub policy: &'static str,
    /// Each reference episode's return, in episode order.
    pub returns: Vec<f64>,
    /// Each episode's success (`info["is_success"]` at its last step).
    pub successes: Vec<bool>,
    /// The returns' mean with its 95 % t interval.
    pub summary: Summary,
    /// The success rate with its 95 % Wilson interval.
    pub success_rate: Summary,
}

/// Every built-in baseline that runs on `spec` (`zero` and `random` included) on the reference
/// episodes, in [`BASELINES`] order.
pub fn reference_rows(spec: &EnvSpec, progress: Progress) -> Result<Vec<ReferenceRow>> {
    let model = Arc::new(Model::new(Scenario::builtin(spec.scenario, &[])?)?);
    let eval = EvalSpec { episodes: REFERENCE_EPISODES, seed: REFERENCE_SEED, ..EvalSpec::default() };
    let defs = super::metrics_for(&model);
    let col = |name: &str| defs.iter().position(|d| d.name == name);
    let (ret, success) = (col("return"), col("success"));
    let mut rows = Vec::new();
    for b in BASELINES.iter().filter(|b| b.applies_to(&model)) {
        let name = b.name;
        let records = evaluate_baseline(&model, name, &eval, progress)?;
        let returns: Vec<f64> = records.iter().map(|r| ret.map_or(f64::NAN, |i| r.metrics[i])).collect();
        let successes: Vec<bool> = records.iter().map(|r| success.is_some_and(|i| r.metrics[i] > 0.5)).collect();
        let rate: Vec<f64> = successes.iter().map(|&s| f64::from(u8::from(s))).collect();
        rows.push(ReferenceRow {
            policy: name,
            summary: summarise(RETURN, &returns),
            success_rate: summarise(SUCCESS, &rate),
            returns,
            successes,
        });
    }
    Ok(rows)
}

/// The anchors the reference rows give: `zero`'s mean return and the best paper baseline's;
/// an error when no paper baseline beats `zero` (the score would not be defined).
pub fn anchors_of(spec: &EnvSpec, rows: &[ReferenceRow]) -> Result<Anchors> {
    let mean = |name: &str| rows.iter().find(|r| r.policy == name).map(|r| r.summary.mean);
    let zero = mean("zero").unwrap_or(f64::NAN);
    let best = rows
        .iter()
        .filter(|r| !REFERENCE_ONLY.contains(&r.policy))
        .max_by(|a, b| a.summary.mean.total_cmp(&b.summary.mean))
        .filter(|r| r.summary.mean > zero);
    match best {
        Some(r) => Ok(Anchors { zero, best: r.policy, best_return: r.summary.mean }),
        None => Err(Error::Scenario(ScenarioError::Inconsistent {
            file: spec.scenario.into(),
            fields: vec!["task".into()],
            message: format!("no paper baseline beats the zero action on {} (zero: {zero})", spec.id),
        })),
    }
}
