//! `NativeEnv`: one environment over the Rust core (the gymnasium classes in `softpneu.envs`
//! wrap it).

use crate::info::{self, Bounds, InfoWriter};
use crate::{errors, guard, registry};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use softpneu::envs::{Env, EnvSnapshot};
use softpneu::error::StateError;
use softpneu::scenario::Robot;
use softpneu::task::{ActionUnits, Info, ResetOptions};
use softpneu::Error;

/// One environment.
#[pyclass(module = "softpneu._softpneu")]
pub struct NativeEnv {
    env: Env,
    robot: Robot,
    /// The observation being written (reused: no allocation per step; copied out to NumPy).
    obs: Vec<f32>,
    space: softpneu::task::BoxSpace,
    /// The action of the step being taken, as given (reused: no allocation per step).
    action: Vec<f64>,
    /// [`NativeEnv::physical_action`]'s result.
    physical: Vec<f64>,
    info: Info,
    writer: InfoWriter,
    /// The `info` of the last reset or step (what `render` draws the target from).
    last_info: Option<Py<PyDict>>,
}

/// A serialisation failure of a state as the state error it is.
fn corrupt(e: serde_json::Error) -> Error {
    Error::State(StateError::Corrupt { reason: e.to_string() })
}

#[pymethods]
impl NativeEnv {
    /// `source`: a TOML file or a built-in scenario name; `overrides`: `field.path=value` strings;
    /// `env`: the (id, built-in scenario) of the env class, whose robot and task the result keeps.
    #[new]
    #[pyo3(signature = (source, overrides = Vec::new(), env = None))]
    fn new(py: Python<'_>, source: &str, overrides: Vec<String>, env: Option<(String, String)>) -> PyResult<Self> {
        let env = guard::run(py, "NativeEnv", |_| Env::new(registry::load_model(source, &overrides, env.as_ref())?, 0))?;
        Ok(Self::of(py, env))
    }

    /// Whether [`NativeEnv::step`] takes actions in [−1, 1] (mapped onto the action space) or in
    /// physical units (the default).
    #[getter]
    fn normalize(&self) -> bool {
        self.env.action_units() == ActionUnits::Normalized
    }

    #[setter]
    fn set_normalize(&mut self, normalize: bool) {
        self.env.set_action_units(ActionUnits::normalized_if(normalize));
    }

    /// The `info` of the last reset or step; None before the first reset.
    #[getter]
    fn last_info<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyDict>> {
        self.last_info.as_ref().map(|d| d.bind(py).clone())
    }

    /// (low, high, names, units) of the action space.
    fn action_space(&self) -> Bounds {
        info::bounds(self.env.action_space())
    }

    /// (low, high, names, units) of the observation space.
    fn observation_space(&self) -> Bounds {
        info::bounds(self.env.observation_space())
    }

    /// The observation's blocks in order, each (name, start, stop): the core's
    /// [`softpneu::task::ObsLayout`] ("pose", "pressures", "target_pose"; "lengths",
    /// "pressures", "target_lengths"; the bench's "pressures").
    fn obs_layout(&self) -> Vec<(&'static str, usize, usize)> {
        self.env.layout().named_ranges().into_iter().map(|(name, r)| (name, r.start, r.end)).collect()
    }

    /// The robot: "extensa", "bha" or "bench".
    #[getter]
    fn robot(&self) -> &'static str {
        self.robot.as_str()
    }

    /// The task kind.
    #[getter]
    fn task(&self) -> &'static str {
        self.env.task().kind.as_str()
    }

    /// Control period, s.
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.env.model().control_period_s()
    }

    /// Steps per episode.
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.env.episode_steps()
    }

    /// The names of the privileged entries (`Env::privileged_names`).
    fn privileged_names(&self) -> Vec<String> {
        self.env.privileged_names()
    }

    /// The privileged information of the current state: the episode's randomised values and
    /// the true plant state (`Env::privileged_into`), float64.
    fn privileged<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut out = Vec::new();
        self.env.privileged_into(&mut out).map_err(|e| errors::to_py(py, e))?;
        Ok(out.into_pyarray(py))
    }

    /// Resets; `target` is (α, β, L) in rad, rad, m (ExtenSA), `target_lengths` one length per
    /// chamber in m (BHA), `payload_kg` the payload at reset.
    #[pyo3(signature = (seed = None, target = None, target_lengths = None, payload_kg = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        target: Option<(f64, f64, f64)>,
        target_lengths: Option<Vec<f64>>,
        payload_kg: Option<f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let options = ResetOptions { target, target_lengths, payload_kg };
        let (env, obs, info) = (&mut self.env, &mut self.obs, &mut self.info);
        guard::run(py, "reset", |_| env.reset_with(seed, &options, obs, info))?;
        let d = self.writer.write(py, &self.info)?;
        self.last_info = Some(d.clone().unbind());
        Ok((PyArray1::from_slice(py, &self.obs), d))
    }

    /// Steps; (observation, reward, terminated, truncated, info). `action`: a 1-D float32 or
    /// float64 array (any strides), in [−1, 1] when [`NativeEnv::normalize`] is set, else in
    /// physical units. Wrong length, NaN/inf and out-of-range values raise the `ActionError`
    /// naming the entry and change nothing. Returns None, without stepping, for any other
    /// action (a list, another dtype or rank): the caller converts it (the gymnasium env does
    /// so with its checks) and calls again.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Option<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>)>> {
        if !self.take_action(action) {
            return Ok(None);
        }
        let (env, a, obs, info) = (&mut self.env, &self.action, &mut self.obs, &mut self.info);
        let (r, term, trunc) = guard::run(py, "step", |_| env.step_into(a, obs, info))?;
        let d = self.writer.write(py, &self.info)?;
        self.last_info = Some(d.clone().unbind());
        Ok(Some((PyArray1::from_slice(py, &self.obs), r, term, trunc, d)))
    }

    /// The physical action `step` would apply for `action` (checked and, when
    /// [`NativeEnv::normalize`] is set, mapped from [−1, 1]), without stepping; None for a
    /// form `step` hands back.
    fn physical_action<'py>(&mut self, py: Python<'py>, action: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        if !self.take_action(action) {
            return Ok(None);
        }
        self.physical.resize(self.space.len(), 0.0);
        let units = self.env.action_units();
        self.space.to_physical(&self.action, units, &mut self.physical).map_err(|e| crate::errors::to_py(py, e.into()))?;
        Ok(Some(PyArray1::from_slice(py, &self.physical)))
    }

    /// An env over a scenario given as [`NativeEnv::resolved_scenario`] text (unpickling: no
    /// file is read).
    #[staticmethod]
    fn from_resolved(py: Python<'_>, text: &str) -> PyResult<Self> {
        let env = guard::run(py, "NativeEnv.from_resolved", |_| Env::new(registry::load_resolved(text)?, 0))?;
        Ok(Self::of(py, env))
    }

    /// The scenario fully resolved (includes, overrides, defaults; randomised fields as their
    /// distributions) as TOML, for pickling.
    fn resolved_scenario(&self) -> String {
        self.env.model().scenario.to_resolved_toml()
    }

    /// The complete state (physics and task) as JSON, for pickling.
    fn get_state(&self, py: Python<'_>) -> PyResult<String> {
        let snap = &self.env.snap;
        guard::run(py, "get_state", |_| serde_json::to_string(snap).map_err(corrupt))
    }

    /// Restores a state from [`NativeEnv::get_state`].
    fn set_state(&mut self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let text = crate::pickle::state_text(py, "set_state", state)?;
        let state = text.as_str();
        let env = &mut self.env;
        guard::run(py, "set_state", |_| {
            let snap: EnvSnapshot = serde_json::from_str(state).map_err(corrupt)?;
            env.restore(snap)
        })
    }

    /// Geometry for drawing: centreline points, bellows lines with their chamber, chamber
    /// pressures (kPa gauge), the hung payload's mass and position and its hook. Empty for the bench.
    fn render_geometry<'py>(&self, py: Python<'py>, per_section: usize) -> PyResult<Bound<'py, PyDict>> {
        let env = &self.env;
        let g = guard::run(py, "render_geometry", |_| Ok(Geometry::of(env, per_section.max(1))))?;
        let to2 = |pts: &[[f64; 3]]| Array2::from_shape_fn((pts.len(), 3), |(i, k)| pts[i][k]).into_pyarray(py);
        let d = PyDict::new(py);
        d.set_item("pressure_kpa", g.pressure_kpa.into_pyarray(py))?;
        d.set_item("pressure_range_kpa", g.pressure_range_kpa)?;
        if let Some(arm) = g.arm {
            d.set_item("centreline", to2(&arm.centre))?;
            let lines = PyList::empty(py);
            for b in &arm.bellows {
                lines.append(to2(b))?;
            }
            d.set_item("bellows", lines)?;
            d.set_item("bellows_chamber", arm.bellows_chamber)?;
            d.set_item("payload_kg", arm.payload_kg)?;
            d.set_item("payload_m", arm.payload_m.to_vec())?;
            d.set_item("hook_m", arm.hook_m.to_vec())?;
            d.set_item("hanging", arm.hanging)?;
        }
        Ok(d)
    }
}

impl NativeEnv {
    /// Copies a 1-D float64 or float32 `action` into `self.action` as given (the env checks and
    /// maps it); false (nothing copied) for any other form, which Python converts first.
    fn take_action(&mut self, action: &Bound<'_, PyAny>) -> bool {
        self.action.clear();
        if let Ok(a) = action.downcast::<PyArray1<f64>>() {
            self.action.extend(a.readonly().as_array().iter().copied());
        } else if let Ok(a) = action.downcast::<PyArray1<f32>>() {
            self.action.extend(a.readonly().as_array().iter().map(|&x| x as f64));
        } else {
            return false;
        }
        true
    }

    fn of(py: Python<'_>, env: Env) -> Self {
        let robot = env.model().scenario.params.scenario.robot;
        let obs = vec![0.0; env.observation_space().len()];
        let writer = InfoWriter::new(py, robot, env.model().chambers());
        let space = env.action_space();
        let (action, physical) = (Vec::with_capacity(space.len()), Vec::with_capacity(space.len()));
        Self { env, robot, obs, space, action, physical, info: Info::default(), writer, last_info: None }
    }
}

/// What [`NativeEnv::render_geometry`] draws, computed in Rust without the GIL.
struct Geometry {
    pressure_kpa: Vec<f64>,
    pressure_range_kpa: (f64, f64),
    arm: Option<ArmGeometry>,
}

/// The arm's lines (m) and payload; none for the bench.
struct ArmGeometry {
    centre: Vec<[f64; 3]>,
    bellows: Vec<Vec<[f64; 3]>>,
    bellows_chamber: Vec<usize>,
    payload_kg: f64,
    payload_m: [f64; 3],
    hook_m: [f64; 3],
    hanging: bool,
}

impl Geometry {
    fn of(env: &Env, per_section: usize) -> Self {
        let model = env.model();
        let plant = model.plant_of(&env.snap.sim);
        let out = model.observe(&env.snap.sim);
        let arm = match (plant.arm(), env.snap.sim.arm.as_ref()) {
            (Some(ap), Some(ast)) => {
                let (centre, bellows) = ap.arm.render_lines(&ast.q, per_section);
                let bellows_chamber = (0..bellows.len()).map(|k| ap.arm.render_line_chamber(k)).collect();
                let pose = ap.arm.pose(ast);
                Some(ArmGeometry {
                    centre,
                    bellows,
                    bellows_chamber,
                    payload_kg: ast.load.body_kg,
                    payload_m: pose.payload,
                    hook_m: pose.hook,
                    hanging: ap.arm.g > 0.0,
                })
            }
            _ => None,
        };
        Self { pressure_kpa: out.pressure_kpa[..out.n].to_vec(), pressure_range_kpa: model.scenario.params.setpoint_range_kpa(), arm }
    }
}
