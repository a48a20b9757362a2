//! `NativeBatch`: N environments over one shared model, stepped together in Rust (rayon) with
//! the GIL released (`softpneu.vector` wraps it).

use crate::info::{self, Bounds};
use crate::{errors, guard, registry};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softpneu::envs::{BatchEnv, BatchSnapshot, Env};
use softpneu::error::ActionError;
use softpneu::scenario::Robot;
use softpneu::task::{ActionUnits, Info};
use softpneu::Error;

/// N environments stepped together.
#[pyclass(module = "softpneu._softpneu")]
pub struct NativeBatch {
    batch: BatchEnv,
    robot: Robot,
    obs: Vec<f32>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    infos: Vec<Info>,
    /// One env of the same model, for the spaces and the control period (also with no envs).
    single: Env,
}

impl NativeBatch {
    fn of(py: Python<'_>, model: std::sync::Arc<softpneu::Model>, num_envs: usize, num_threads: Option<usize>) -> PyResult<Self> {
        let (batch, single) =
            guard::run(py, "NativeBatch", |_| Ok((BatchEnv::new(model.clone(), num_envs, num_threads)?, Env::new(model, 0)?)))?;
        let ol = batch.obs_len();
        Ok(Self {
            robot: single.model().scenario.params.scenario.robot,
            obs: vec![0.0; num_envs * ol],
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            infos: vec![Info::default(); num_envs],
            batch,
            single,
        })
    }
}

/// The batch's observations, rewards and flags as arrays and its infos as a dict of arrays.
type StepArrays<'py> =
    (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyDict>);

#[pymethods]
impl NativeBatch {
    /// `num_envs` envs of `source` with `overrides`; `num_threads` None: rayon's global pool,
    /// 1: the caller's thread, k: a pool of k threads of its own; `env`: the (id, built-in
    /// scenario) of the env class, whose robot and task the result keeps.
    #[new]
    #[pyo3(signature = (source, num_envs, overrides = Vec::new(), num_threads = None, env = None))]
    fn new(
        py: Python<'_>,
        source: &str,
        num_envs: usize,
        overrides: Vec<String>,
        num_threads: Option<usize>,
        env: Option<(String, String)>,
    ) -> PyResult<Self> {
        let model = guard::run(py, "NativeBatch", |_| registry::load_model(source, &overrides, env.as_ref()))?;
        Self::of(py, model, num_envs, num_threads)
    }

    /// A batch over a scenario given as [`NativeBatch::resolved_scenario`] text (unpickling: no
    /// file is read).
    #[staticmethod]
    #[pyo3(signature = (text, num_envs, num_threads = None))]
    fn from_resolved(py: Python<'_>, text: &str, num_envs: usize, num_threads: Option<usize>) -> PyResult<Self> {
        let model = guard::run(py, "NativeBatch.from_resolved", |_| registry::load_resolved(text))?;
        Self::of(py, model, num_envs, num_threads)
    }

    /// The scenario fully resolved (includes, overrides, defaults) as TOML, for pickling.
    fn resolved_scenario(&self) -> String {
        self.single.model().scenario.to_resolved_toml()
    }

    /// Every env's complete state and the pending autoresets as JSON, for pickling.
    fn get_state(&self, py: Python<'_>) -> PyResult<String> {
        let batch = &self.batch;
        guard::run(py, "NativeBatch.get_state", |_| crate::pickle::state_of("vector env", &batch.snapshot()))
    }

    /// Restores a state from [`NativeBatch::get_state`] (of as many envs).
    fn set_state(&mut self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let text = crate::pickle::state_text(py, "NativeBatch.set_state", state)?;
        let state = text.as_str();
        let batch = &mut self.batch;
        guard::run(py, "NativeBatch.set_state", |_| {
            let snap: BatchSnapshot = crate::pickle::from_state("vector env", state)?;
            batch.restore(snap)
        })
    }

    /// The threads it steps on (all cores for rayon's global pool).
    #[getter]
    fn num_threads(&self) -> usize {
        self.batch.threads().count()
    }

    /// The robot: "extensa", "bha" or "bench".
    #[getter]
    fn robot(&self) -> &'static str {
        self.robot.as_str()
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    /// Whether [`NativeBatch::step`] takes actions in [−1, 1] (mapped onto the action space) or
    /// in physical units (the default).
    #[getter]
    fn normalize(&self) -> bool {
        self.batch.action_units() == ActionUnits::Normalized
    }

    #[setter]
    fn set_normalize(&mut self, normalize: bool) {
        self.batch.set_action_units(ActionUnits::normalized_if(normalize));
    }

    /// One env's observation blocks, each (name, start, stop) (see `NativeEnv.obs_layout`).
    fn obs_layout(&self) -> Vec<(&'static str, usize, usize)> {
        self.single.layout().named_ranges().into_iter().map(|(name, r)| (name, r.start, r.end)).collect()
    }

    /// (low, high, names, units) of one env's action space.
    fn action_space(&self) -> Bounds {
        info::bounds(self.single.action_space())
    }

    /// (low, high, names, units) of one env's observation space.
    fn observation_space(&self) -> Bounds {
        info::bounds(self.single.observation_space())
    }

    /// Control period, s.
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.single.model().control_period_s()
    }

    /// Steps per episode (the scenario's `task.episode_s` over the control period).
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.single.episode_steps()
    }

    /// The names of each env's privileged entries (`Env::privileged_names`).
    fn privileged_names(&self) -> Vec<String> {
        self.batch.privileged_names()
    }

    /// Every env's privileged information, (num_envs, entries) float64.
    fn privileged<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let mut out = Vec::new();
        self.batch.privileged_into(&mut out).map_err(|e| errors::to_py(py, e))?;
        let cols = if self.batch.is_empty() { 0 } else { out.len() / self.batch.len() };
        info::matrix(py, self.batch.len(), cols, out)
    }

    /// Resets env i with `seed + i` or `seeds[i]` (only where `mask` is true, if given), each
    /// with the same options (target, target lengths, payload) when given.
    #[pyo3(signature = (seed = None, seeds = None, mask = None, target = None, target_lengths = None, payload_kg = None))]
    #[allow(clippy::too_many_arguments)]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        seeds: Option<Vec<u64>>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
        target: Option<(f64, f64, f64)>,
        target_lengths: Option<Vec<f64>>,
        payload_kg: Option<f64>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        let mask: Option<Vec<bool>> = mask.map(|m| m.as_array().to_vec());
        let options = softpneu::task::ResetOptions { target, target_lengths, payload_kg };
        let (batch, obs, infos) = (&mut self.batch, &mut self.obs, &mut self.infos);
        guard::run(py, "reset", |_| match &seeds {
            Some(list) => batch.reset_seeds_with(list, mask.as_deref(), &options, obs, infos),
            None => batch.reset_with(seed, mask.as_deref(), &options, obs, infos),
        })?;
        let (n, ol) = (self.batch.len(), self.batch.obs_len());
        Ok((info::matrix(py, n, ol, self.obs.clone())?, info::batch_info(py, self.robot, &self.infos)?))
    }

    /// Steps every env with actions of shape (num_envs, act_len), in [−1, 1] when
    /// [`NativeBatch::normalize`] is set, else in physical units; (observations, rewards,
    /// terminated, truncated, infos), gymnasium's next-step autoreset. A bad action raises the
    /// `ActionError` naming its env (`env`) and entry, and steps no env.
    fn step<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray2<'py, f64>) -> PyResult<StepArrays<'py>> {
        let (n, al) = (self.batch.len(), self.batch.act_len());
        let a = crate::vector::action_rows(py, &actions, n, al)?;
        let (batch, obs, r, te, tr, infos) =
            (&mut self.batch, &mut self.obs, &mut self.rewards, &mut self.terminated, &mut self.truncated, &mut self.infos);
        guard::run(py, "step", |progress| batch.step_with(&a, obs, r, te, tr, infos, Some(progress)))?;
        Ok((
            info::matrix(py, n, self.batch.obs_len(), self.obs.clone())?,
            self.rewards.clone().into_pyarray(py),
            self.terminated.clone().into_pyarray(py),
            self.truncated.clone().into_pyarray(py),
            info::batch_info(py, self.robot, &self.infos)?,
        ))
    }
}

/// The actions of `n` envs as one row each of `al` values (a copy the GIL-free step can own), or
/// an `ActionShapeError` naming the expected shape.
pub(crate) fn action_rows(py: Python<'_>, actions: &PyReadonlyArray2<'_, f64>, n: usize, al: usize) -> PyResult<Vec<f64>> {
    if actions.shape() != [n, al] {
        return Err(errors::to_py(
            py,
            Error::Action(ActionError::Shape {
                expected: n * al,
                got: actions.len(),
                layout: format!("actions of shape ({n}, {al}), got {:?}", actions.shape()),
            }),
        ));
    }
    Ok(actions.as_array().iter().copied().collect())
}
