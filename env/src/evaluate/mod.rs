//! The evaluation harness: task metrics from the ground truth, summaries with 95 % confidence
//! intervals, runs of policies on the same episodes, and comparison tables and figures.
//!
//! One place defines every metric ([`metrics_for`], computed by [`Accumulator`] from the
//! [`Info`](crate::task::Info) of each step); the command line (`softpneu compare`) and the
//! Python harness (`softpneu.evaluate`, `softpneu.compare`) both run through [`Evaluation`], so
//! their numbers are the same numbers. The policies it runs by name are in [`crate::policy`].
//!
//! Episode conditions are fixed by the episode's index alone: episode k of an evaluation with
//! seed s is reset with seed s + k (gymnasium's convention for env i of a vector env), whatever
//! `num_envs`, so every policy meets the same targets, payloads and pushes, and the records are
//! bit-identical across runs and across `num_envs`. Episodes run in waves of `num_envs` envs that
//! start and end together (the tasks never terminate early and truncate at a fixed length).
//!
//! - [`source`]: env ids, built-in names and files → scenarios;
//! - [`metrics`]: the metric definitions and the per-episode accumulator;
//! - [`mod@plan`]: which policy runs on which env of a comparison, in table order;
//! - [`stats`]: t intervals and Wilson intervals;
//! - [`runner`]: the spec, the waves of episodes, the baselines by name;
//! - [`mod@reference`]: the registered ids' reference episodes and the score anchors they give;
//! - [`sweep`]: grids of scenario overrides and a sweep's rows;
//! - [`results`]: what an evaluation returns (records, summaries, their concatenation); its
//!   Markdown, CSV and figures are the `softpneu-output` crate's.

pub mod metrics;
pub mod plan;
pub mod reference;
pub mod results;
pub mod runner;
pub mod source;
pub mod stats;
pub mod sweep;

pub use metrics::{metric_named, metrics_for, Accumulator, Better, Conditions, EpisodeRecord, EvalParams, MetricDef, Stat};
pub use plan::{plan, Planned};
pub use results::Evaluated;
pub use runner::{evaluate_baseline, EvalSpec, Evaluation, MAX_EPISODES, MAX_NUM_ENVS};
pub use source::{check_same_task, env_source, load_env, load_scenario};
pub use stats::{summarise, t975, wilson95, Summary};

use crate::error::{ArgumentError, Error};

/// An [`ArgumentError::OutOfRange`] of `evaluate` on the setting `path`.
fn out_of_range(path: &str, value: f64, min: f64, max: f64, unit: &str) -> Error {
    Error::Argument(ArgumentError::out_of_range("evaluate", path, value, min, max, unit))
}
