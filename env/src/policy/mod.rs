//! The papers' baselines as named policies: the [`Policy`] trait the evaluation runs, the table
//! of built-in baselines ([`BASELINES`]: name, where each runs, what it is, how it is built) and
//! the constructor by name ([`baseline`]).
//!
//! A policy sees observations only (never the ground truth) and reads them through the env's
//! [`ObsLayout`](crate::task::ObsLayout). The controllers themselves live in [`crate::paper_models`];
//! this layer wires them to a model's observation layout, setpoint ranges and fitted models:
//! [`extensa`] (the model-based feed-forward and the load estimators) and [`bha`] (the
//! feed-forward + PID length controller, its compliant mode and the fitted-model cache).

pub mod bha;
pub mod extensa;

use crate::error::{ArgumentError, Error, Result};
use crate::scenario::Robot;
use crate::sim::Model;
use crate::task::TaskKind;

/// A policy acting on observations only (never on the ground truth): the built-in baselines.
pub trait Policy: Send {
    /// Starts an episode with its first observation.
    fn reset(&mut self, obs: &[f32]);
    /// The physical action (setpoints in kPa gauge, a mass estimate in kg) for an observation.
    fn act(&mut self, obs: &[f32], action: &mut [f64]);
    /// The episode's seed, given before [`Policy::reset`] (episode k of an evaluation with seed
    /// s gets s + k): where a policy draws (`random`), it draws from this alone.
    fn seed(&mut self, _seed: u64) {}
}

/// One built-in baseline: its name, where it runs, what it is and how it is built. The one
/// definition each baseline has: the CLI's help, Python's `softpneu.BASELINES`, the comparison
/// plan and the reference tables all read [`BASELINES`].
pub struct Baseline {
    /// The name a user gives (`--policy NAME`, `softpneu.evaluate("NAME", ...)`).
    pub name: &'static str,
    /// The envs it runs on, in words.
    pub runs_on: &'static str,
    /// What it is.
    pub doc: &'static str,
    applies: fn(Robot, TaskKind) -> bool,
    build: fn(&Model) -> Result<Box<dyn Policy>>,
}

impl Baseline {
    /// Whether it is defined for `model`'s env.
    pub fn applies_to(&self, model: &Model) -> bool {
        let p = &model.scenario.params;
        (self.applies)(p.scenario.robot, p.task.kind)
    }
}

impl std::fmt::Debug for Baseline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Baseline").field("name", &self.name).field("runs_on", &self.runs_on).finish_non_exhaustive()
    }
}

fn everywhere(_: Robot, _: TaskKind) -> bool {
    true
}
fn on_extensa(robot: Robot, _: TaskKind) -> bool {
    robot == Robot::Extensa
}
fn on_extensa_estimate(robot: Robot, kind: TaskKind) -> bool {
    robot == Robot::Extensa && kind == TaskKind::Estimate
}
fn on_bha(robot: Robot, _: TaskKind) -> bool {
    robot == Robot::Bha
}

/// The built-in baselines.
pub const BASELINES: &[Baseline] = &[
    Baseline {
        name: "zero",
        runs_on: "every env",
        doc: "the zero action: every setpoint 0 kPa gauge (the chambers held at atmosphere; the BHA's lowest setpoint), a mass estimate of 0 kg",
        applies: everywhere,
        build: |_| Ok(Box::new(Zero)),
    },
    Baseline {
        name: "random",
        runs_on: "every env",
        doc: "actions drawn uniformly in the physical action space at every step (ChaCha8 seeded with the episode's seed)",
        applies: everywhere,
        build: |m| Ok(Box::new(Random::new(m)?)),
    },
    Baseline {
        name: "model-ff",
        runs_on: "ExtenSA",
        doc: "the ExtenSA paper's model-based feed-forward (Eq. 8) on the observed reference, clipped to the setpoint range",
        applies: on_extensa,
        build: |m| Ok(Box::new(extensa::ModelFf::new(m, None)?)),
    },
    Baseline {
        name: "ff+delta-a",
        runs_on: "ExtenSA Estimate",
        doc: "model-ff plus the state-change load estimator with Δα = ΔA (Eq. 16), free state marked at 10 s, 1 s window",
        applies: on_extensa_estimate,
        build: |m| Ok(Box::new(extensa::ModelFf::new(m, Some(extensa::Delta::A))?)),
    },
    Baseline {
        name: "ff+delta-e",
        runs_on: "ExtenSA Estimate",
        doc: "model-ff plus the improved estimator with Δα = ΔE (§3.3.3), free state marked at 10 s, 1 s window",
        applies: on_extensa_estimate,
        build: |m| Ok(Box::new(extensa::ModelFf::new(m, Some(extensa::Delta::E))?)),
    },
    Baseline {
        name: "pid",
        runs_on: "BHA",
        doc: "the BHA paper's low-gain PID on the chamber lengths alone (kp = 3000 mbar/m, ki = 1500 mbar/(m·s))",
        applies: on_bha,
        build: |m| Ok(Box::new(bha::BhaPolicy::plain(Vec::new(), m)?)),
    },
    Baseline {
        name: "ff+pid-lm",
        runs_on: "BHA",
        doc: "feed-forward from the linear inverse equilibrium model (Eq. 5) plus the low-gain PID (Fig. 2)",
        applies: on_bha,
        build: |m| Ok(Box::new(bha::BhaPolicy::plain(bha::bha_models(bha::ModelKind::Linear)?, m)?)),
    },
    Baseline {
        name: "ff+pid-celm",
        runs_on: "BHA",
        doc: "feed-forward from the constrained ELM (Eq. 3–4) plus the low-gain PID (Fig. 2)",
        applies: on_bha,
        build: |m| Ok(Box::new(bha::BhaPolicy::plain(bha::bha_models(bha::ModelKind::Celm)?, m)?)),
    },
    Baseline {
        name: "compliant-celm",
        runs_on: "BHA",
        doc: "the active compliant mode (Fig. 6) over ff+pid-celm, its threshold T identified on the twin by the paper's procedure (mean + 2σ of the resting errors)",
        applies: on_bha,
        build: |m| Ok(Box::new(bha::BhaPolicy::compliant(bha::bha_models(bha::ModelKind::Celm)?, m, bha::twin_threshold_mbar()?)?)),
    },
];

/// The built-in baseline `name`; an `UnknownChoice` error listing the names for any other.
pub fn find_baseline(name: &str) -> Result<&'static Baseline> {
    BASELINES.iter().find(|b| b.name == name).ok_or_else(|| {
        Error::Argument(ArgumentError::UnknownChoice {
            function: "evaluate".into(),
            argument: "policy".into(),
            value: name.into(),
            allowed: format!("{:?}", baseline_names().collect::<Vec<_>>()),
        })
    })
}

/// The built-in baselines' names, in [`BASELINES`] order.
pub fn baseline_names() -> impl Iterator<Item = &'static str> {
    BASELINES.iter().map(|b| b.name)
}

/// Whether the baseline `name` is defined for `model`'s env; an error for an unknown name.
pub fn baseline_applies(name: &str, model: &Model) -> Result<bool> {
    Ok(find_baseline(name)?.applies_to(model))
}

/// A fresh instance of the built-in baseline `name` for `model`'s env.
pub fn baseline(name: &str, model: &Model) -> Result<Box<dyn Policy>> {
    let b = find_baseline(name)?;
    if !b.applies_to(model) {
        let p = &model.scenario.params;
        return Err(Error::Argument(ArgumentError::Invalid {
            function: "evaluate".into(),
            argument: "policy".into(),
            reason: format!(
                "baseline \"{name}\" is not defined for the {} {} task (it runs on: {})",
                p.scenario.robot.as_str(),
                p.task.kind.as_str(),
                b.runs_on
            ),
        }));
    }
    let policy = (b.build)(model)?;
    if model.scenario.params.task.observation == crate::scenario::ObsScale::Raw {
        return Ok(policy);
    }
    let layout = crate::task::ObsLayout::of(model);
    let affine = crate::task::observation_affine(model, &model.scenario.params.task, layout.family);
    Ok(Box::new(PhysicalView { inner: policy, raw: vec![0.0; affine.len()], affine }))
}

/// A baseline on an env that returns normalised observations (`task.observation =
/// "normalized"`): the baselines read physical units, so each observation is mapped back,
/// x = c + h·y, before the baseline sees it (equal to the raw observation within float32
/// rounding; `env/tests/tasks.rs` compares the returns).
struct PhysicalView {
    inner: Box<dyn Policy>,
    affine: Vec<(f64, f64)>,
    raw: Vec<f32>,
}

impl PhysicalView {
    fn map_back(&mut self, obs: &[f32]) {
        for ((r, &y), &(c, h)) in self.raw.iter_mut().zip(obs).zip(&self.affine) {
            *r = (c + h * y as f64) as f32;
        }
    }
}

impl Policy for PhysicalView {
    fn reset(&mut self, obs: &[f32]) {
        self.map_back(obs);
        self.inner.reset(&self.raw);
    }
    fn act(&mut self, obs: &[f32], action: &mut [f64]) {
        self.map_back(obs);
        self.inner.act(&self.raw, action);
    }
    fn seed(&mut self, seed: u64) {
        self.inner.seed(seed);
    }
}

/// `zero`: every action entry 0 (setpoints of 0 kPa gauge, a mass estimate of 0 kg; in valve
/// mode every valve shut): the anchor 0 of `normalized_score`.
struct Zero;

impl Policy for Zero {
    fn reset(&mut self, _obs: &[f32]) {}
    fn act(&mut self, _obs: &[f32], action: &mut [f64]) {
        action.fill(0.0);
    }
}

/// `random`: each entry uniform in [low, high] of the physical action space, every step.
struct Random {
    low: Vec<f64>,
    high: Vec<f64>,
    rng: rand_chacha::ChaCha8Rng,
}

impl Random {
    fn new(model: &Model) -> Result<Self> {
        let space = crate::task::Task::new(model)?.action_space(model);
        Ok(Self { low: space.low, high: space.high, rng: rand::SeedableRng::seed_from_u64(0) })
    }
}

impl Policy for Random {
    fn seed(&mut self, seed: u64) {
        self.rng = rand::SeedableRng::seed_from_u64(seed);
    }
    fn reset(&mut self, _obs: &[f32]) {}
    fn act(&mut self, _obs: &[f32], action: &mut [f64]) {
        use rand::Rng;
        for ((a, &lo), &hi) in action.iter_mut().zip(&self.low).zip(&self.high) {
            *a = lo + (hi - lo) * self.rng.random::<f64>();
        }
    }
}
