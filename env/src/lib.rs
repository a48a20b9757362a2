//! softpneu: a simulator of pneumatic soft robot arms with the actuation effects real rigs have.
//!
//! The crate is organised as MuJoCo is: an immutable [`Model`] built and validated once from a
//! [`Scenario`], a plain-data [`State`] (Clone + serde, complete for a bit-identical replay) and
//! one physics entry point, [`step`], which allocates nothing (its temporaries live on the
//! stack). The plant is a chain of components, each a module with tests against its physical
//! law: [`physics::pneumatics`] (sources, valves, tubes, chambers, embedded controller),
//! [`physics::mechanics`] (constant-curvature section chains driven by bellows: the ExtenSA and
//! the BHA) and [`physics::sensor`]; [`sim`] integrates them, one plant or a pack of plants in
//! SIMD lanes ([`lanes`], [`sim::pack`]). On top: [`task`] (spaces, references, rewards),
//! [`envs`] (the gymnasium-style env, the batched env, the registry of ids), [`protocol`]
//! (scripted runs and the BHA data collection), [`paper_models`] and [`policy`] (the papers'
//! models, controllers and estimators, and the baselines built from them), [`experiments`] and
//! [`evaluate`] (the papers' experiments, the evaluation harness), [`fit`] (system
//! identification) and [`scenario`] (TOML files with includes, overrides and domain
//! randomisation). docs/architecture.md draws the layers. Figures, archives and tables are the
//! `softpneu-output` crate's, which the command line and the Python bindings use.
//!
//! ```
//! use softpneu::{Action, Model, Scenario};
//! let model = Model::new(Scenario::load(None, &[])?)?;
//! let mut state = model.reset(42, 0)?;
//! let out = softpneu::step(&model, &mut state, &Action::Pressure(&[50.0; 6]))?;
//! assert!(out.time_s > 0.0);
//! # Ok::<(), softpneu::Error>(())
//! ```

// Numeric kernels index several parallel per-chamber arrays by chamber number.
#![allow(clippy::needless_range_loop)]

pub mod consts;
pub mod envs;
pub mod error;
pub mod evaluate;
pub mod experiments;
pub mod fit;
pub mod isa;
pub mod lanes;
pub mod paper_models;
pub mod params;
pub mod physics;
pub mod policy;
pub mod protocol;
pub mod resources;
pub mod scenario;
pub mod sim;
pub mod task;

pub use error::{Error, Result};

pub use scenario::Scenario;
pub use sim::{env_rng, step, Action, Model, State, StepOutput};

/// The README's examples, compiled and run as doc tests so that the README cannot go stale.
#[doc = include_str!("../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
