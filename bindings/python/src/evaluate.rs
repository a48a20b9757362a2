//! The evaluation harness: the Rust [`Evaluation`] stepped from Python (the policy is called
//! between steps) or run entirely in Rust for the built-in baselines, and its reports.

use crate::{errors, guard, registry};
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use softpneu::envs::Env;
use softpneu::evaluate::{self, EvalParams, EvalSpec, Evaluated, Evaluation, Planned};
use std::path::Path;

/// A metric as Python sees it: (name, unit, "lower"/"higher", definition).
type MetricRow = (&'static str, &'static str, &'static str, &'static str);

fn metric_rows(defs: &[evaluate::MetricDef]) -> Vec<MetricRow> {
    defs.iter().map(|d| (d.name, d.unit, if d.better == evaluate::Better::Lower { "lower" } else { "higher" }, d.doc)).collect()
}

/// An evaluation in progress (waves of episodes on the batched env).
#[pyclass(module = "softpneu._softpneu")]
pub struct NativeEvaluation {
    ev: Evaluation,
    act_len: usize,
    /// Set when a run stopped midway (Ctrl-C, an error): the wave it was in is lost, so the
    /// evaluation refuses to go on rather than silently skip those episodes.
    stopped: bool,
}

impl NativeEvaluation {
    fn check_going(&self, py: Python<'_>) -> PyResult<()> {
        if self.stopped {
            return Err(errors::new_err(
                py,
                errors::Class::StateError,
                "this evaluation stopped in the middle of a wave (interrupted or failed); start a new one",
            ));
        }
        Ok(())
    }
}

#[pymethods]
impl NativeEvaluation {
    /// `source`, `overrides`: the scenario; the metric settings default to Rust's
    /// `EvalParams::default()`. `env`: (label, the env's own scenario source); where `source`
    /// differs (a scenario file given for the env), it must be the same robot and task.
    /// `resolved`: the scenario as resolved TOML text instead (a worker process: no file is
    /// read; `source` and `overrides` are then unused). `num_threads`: None rayon's global
    /// pool, else a pool of that many threads; `first_episode`: the chunk starts there.
    #[new]
    #[pyo3(signature = (
        source, overrides, episodes, seed, num_envs,
        tube_angle_deg = None, tube_length_mm = None, steady_fraction = None, estimate_settle_s = None,
        env = None, num_threads = None, first_episode = 0, resolved = None,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        source: &str,
        overrides: Vec<String>,
        episodes: usize,
        seed: u64,
        num_envs: usize,
        tube_angle_deg: Option<f64>,
        tube_length_mm: Option<f64>,
        steady_fraction: Option<f64>,
        estimate_settle_s: Option<f64>,
        env: Option<(String, String)>,
        num_threads: Option<usize>,
        first_episode: usize,
        resolved: Option<String>,
    ) -> PyResult<Self> {
        let d = EvalParams::default();
        let params = EvalParams {
            tube_angle_deg: tube_angle_deg.unwrap_or(d.tube_angle_deg),
            tube_length_mm: tube_length_mm.unwrap_or(d.tube_length_mm),
            steady_fraction: steady_fraction.unwrap_or(d.steady_fraction),
            estimate_settle_s: estimate_settle_s.unwrap_or(d.estimate_settle_s),
        };
        let spec = EvalSpec { episodes, seed, num_envs, params, num_threads, first_episode };
        let (ev, act_len) = guard::run(py, "NativeEvaluation", |_| {
            spec.validate()?;
            let model = match &resolved {
                Some(text) => registry::load_resolved(text)?,
                None => registry::load_model(source, &overrides, env.as_ref())?,
            };
            let act_len = Env::new(model.clone(), 0)?.action_space().len();
            Ok((Evaluation::new(model, spec)?, act_len))
        })?;
        Ok(Self { ev, act_len, stopped: false })
    }

    /// The metrics: (name, unit, "lower"/"higher", definition).
    fn metrics(&self) -> Vec<MetricRow> {
        metric_rows(self.ev.metrics())
    }

    /// The scenario fully resolved as TOML (what a worker builds the same evaluation from).
    fn resolved_scenario(&self) -> String {
        self.ev.model().scenario.to_resolved_toml()
    }

    /// Steps per episode.
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.ev.episode_steps()
    }

    /// The threads stepping the envs (all cores for rayon's global pool).
    #[getter]
    fn num_threads(&self) -> usize {
        self.ev.threads().count()
    }

    /// The first episode of the current wave.
    #[getter]
    fn wave_first(&self) -> usize {
        self.ev.wave_first()
    }

    /// Envs in the current wave.
    #[getter]
    fn wave_len(&self) -> usize {
        self.ev.wave_len()
    }

    /// Steps taken in the current wave.
    #[getter]
    fn step_index(&self) -> u64 {
        self.ev.step_index()
    }

    /// The reset seed of episode k.
    fn seed_of(&self, k: usize) -> u64 {
        self.ev.seed_of(k)
    }

    /// Resets the envs for the next wave; False when every episode has run.
    fn next_wave(&mut self, py: Python<'_>) -> PyResult<bool> {
        self.check_going(py)?;
        let ev = &mut self.ev;
        guard::run(py, "next_wave", |_| ev.next_wave())
    }

    /// The wave's observations, shape (wave_len, obs_len), float32.
    fn obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.ev.wave_len().max(1);
        crate::info::matrix(py, n, self.ev.obs().len() / n, self.ev.obs().to_vec())
    }

    /// Steps the wave with actions of shape (wave_len, act_len), in [−1, 1] when `normalize`,
    /// else in physical units; returns (observations, whether the wave's episodes have ended).
    /// A bad action raises the `ActionError` naming its row (`env`) and entry, and steps
    /// nothing. Python code calls it once per step, so Ctrl-C is raised between steps.
    #[pyo3(signature = (actions, normalize = false))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
        normalize: bool,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, bool)> {
        self.check_going(py)?;
        let (n, al) = (self.ev.wave_len(), self.act_len);
        let a = crate::vector::action_rows(py, &actions, n, al)?;
        let ev = &mut self.ev;
        let units = softpneu::task::ActionUnits::normalized_if(normalize);
        let done = guard::run(py, "evaluation step", |_| ev.step(&a, units))?;
        Ok((self.obs(py)?, done))
    }

    /// Runs every remaining episode with the built-in baseline `name`, in Rust, without the GIL;
    /// Ctrl-C stops it within a fraction of a second (KeyboardInterrupt).
    fn run_baseline(&mut self, py: Python<'_>, name: &str) -> PyResult<()> {
        self.check_going(py)?;
        let model = self.ev.model().clone();
        // An unknown name or a baseline for another robot fails here, before anything runs.
        guard::run(py, "evaluation", |_| softpneu::policy::baseline(name, &model).map(drop))?;
        let ev = &mut self.ev;
        let out = guard::run(py, "evaluation", |progress| ev.run(&mut || softpneu::policy::baseline(name, &model), progress));
        self.stopped = out.is_err();
        out
    }

    /// The finished episodes as a result labelled with the env and the policy.
    fn result(&self, py: Python<'_>, env: String, policy: String) -> PyResult<NativeResult> {
        self.check_going(py)?;
        Ok(NativeResult { inner: Evaluated { env, policy, metrics: self.ev.metrics().to_vec(), records: self.ev.records().to_vec() } })
    }
}

/// One policy's evaluation on one env.
#[pyclass(module = "softpneu._softpneu")]
pub struct NativeResult {
    inner: Evaluated,
}

#[pymethods]
impl NativeResult {
    /// The chunks of one evaluation (consecutive `first_episode`s) as the one result; an
    /// `InvalidArgumentError` on `parts` where they do not fit together.
    #[staticmethod]
    fn concat(py: Python<'_>, parts: Vec<PyRef<'_, NativeResult>>) -> PyResult<Self> {
        let parts = collect(&parts);
        Ok(Self { inner: guard::run(py, "NativeResult.concat", |_| Evaluated::concat(parts))? })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let state = slf.borrow().inner.to_json();
        crate::pickle::reduce(slf, state)
    }

    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &str) -> PyResult<Self> {
        Ok(Self { inner: guard::run(py, "unpickle NativeResult", |_| Evaluated::from_json(state))? })
    }

    /// Equal: the same env, policy, metrics and records, bit for bit (NaN equal to NaN).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| o.borrow().inner.same_bits(&self.inner))
    }

    /// The env's label.
    #[getter]
    fn env(&self) -> &str {
        &self.inner.env
    }

    /// The policy's name.
    #[getter]
    fn policy(&self) -> &str {
        &self.inner.policy
    }

    /// The metrics: (name, unit, "lower"/"higher", definition).
    fn metrics(&self) -> Vec<MetricRow> {
        metric_rows(&self.inner.metrics)
    }

    /// One dict per episode: episode, seed, target, payload_kg, payload_events,
    /// push_events and every metric.
    fn records<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for r in &self.inner.records {
            let d = PyDict::new(py);
            d.set_item("episode", r.episode)?;
            d.set_item("seed", r.seed)?;
            d.set_item("target", r.conditions.target.clone())?;
            d.set_item("payload_kg", r.conditions.payload_kg)?;
            d.set_item("payload_events", r.conditions.payload_events.clone())?;
            d.set_item("push_events", r.conditions.push_events.clone())?;
            for (def, v) in self.inner.metrics.iter().zip(&r.metrics) {
                d.set_item(def.name, *v)?;
            }
            out.append(d)?;
        }
        Ok(out)
    }

    /// {metric: {"mean", "std", "n", "ci95_low", "ci95_high", "unit"}}.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for s in self.inner.summary() {
            let d = PyDict::new(py);
            d.set_item("mean", s.mean)?;
            d.set_item("std", s.std)?;
            d.set_item("n", s.n)?;
            d.set_item("ci95_low", s.ci95_low)?;
            d.set_item("ci95_high", s.ci95_high)?;
            d.set_item("unit", s.def.unit)?;
            if let Some(k) = s.censored {
                d.set_item("censored", k)?;
            }
            out.set_item(s.def.name, d)?;
        }
        Ok(out)
    }
}

fn collect(results: &[PyRef<'_, NativeResult>]) -> Vec<Evaluated> {
    results.iter().map(|r| r.inner.clone()).collect()
}

/// What a comparison's env is: (label, source, overrides, the env's own source).
type PlanEnv = (String, String, Vec<String>, String);

/// The (env, policy) index pairs of a comparison in table order (`softpneu::evaluate::plan`).
/// `policies`: (name, per env ("baseline", name) | ("own", "") | ("absent", "")).
#[pyfunction]
pub fn compare_plan(
    py: Python<'_>,
    function: &str,
    envs: Vec<PlanEnv>,
    policies: Vec<(String, Vec<(String, String)>)>,
) -> PyResult<Vec<(usize, usize)>> {
    guard::run(py, "compare_plan", |_| {
        let labels: Vec<String> = envs.iter().map(|e| e.0.clone()).collect();
        let mut models = Vec::with_capacity(envs.len());
        for (label, source, overrides, own) in &envs {
            models.push(registry::load_model(source, overrides, Some(&(label.clone(), own.clone())))?);
        }
        let planned: Vec<(String, Vec<Planned<'_>>)> = policies
            .iter()
            .map(|(name, per_env)| {
                let entries = per_env
                    .iter()
                    .map(|(kind, b)| match kind.as_str() {
                        "baseline" => Planned::Baseline(b),
                        "own" => Planned::Own,
                        _ => Planned::Absent,
                    })
                    .collect();
                (name.clone(), entries)
            })
            .collect();
        evaluate::plan(function, &labels, &models.iter().map(|m| &**m).collect::<Vec<_>>(), &planned)
    })
}

/// The built-in baselines: (name, envs it runs on, description).
#[pyfunction]
pub fn baseline_names() -> Vec<(&'static str, &'static str, &'static str)> {
    softpneu::policy::BASELINES.iter().map(|b| (b.name, b.runs_on, b.doc)).collect()
}

/// The metric settings: (name, default, min, max, unit) from `EvalParams::default()` and
/// `EvalParams::RANGES` (both ends included).
#[pyfunction]
pub fn evaluation_settings() -> Vec<(&'static str, f64, f64, f64, &'static str)> {
    let d = EvalParams::default();
    let defaults = [d.tube_angle_deg, d.tube_length_mm, d.steady_fraction, d.estimate_settle_s];
    EvalParams::RANGES.iter().zip(defaults).map(|((name, min, max, unit), v)| (*name, v, *min, *max, *unit)).collect()
}

/// The most threads of one vector env or evaluation (`num_threads`).
#[pyfunction]
pub fn max_threads() -> usize {
    softpneu::envs::MAX_THREADS
}

/// (the most episodes, the most num_envs) of one evaluation.
#[pyfunction]
pub fn evaluation_limits() -> (usize, usize) {
    (evaluate::MAX_EPISODES, evaluate::MAX_NUM_ENVS)
}

/// The comparison as Markdown (one table per env, one row per policy).
#[pyfunction]
pub fn comparison_markdown(results: Vec<PyRef<'_, NativeResult>>) -> String {
    softpneu_output::tables::markdown(&collect(&results))
}

/// The comparison as CSV (one row per policy and env).
#[pyfunction]
pub fn comparison_csv(results: Vec<PyRef<'_, NativeResult>>) -> String {
    softpneu_output::tables::csv(&collect(&results))
}

/// Every episode's conditions and metrics as CSV (long format).
#[pyfunction]
pub fn comparison_episodes_csv(results: Vec<PyRef<'_, NativeResult>>) -> String {
    softpneu_output::tables::episodes_csv(&collect(&results))
}

/// Box-and-strip PNGs of every metric per env into `directory`; their paths (an
/// `OutputError` for a file that cannot be written).
#[pyfunction]
pub fn comparison_figures(py: Python<'_>, results: Vec<PyRef<'_, NativeResult>>, directory: &str) -> PyResult<Vec<String>> {
    let r = collect(&results);
    let paths = guard::run(py, "comparison_figures", |_| softpneu_output::tables::figures(&r, Path::new(directory)))?;
    Ok(paths.iter().map(|p| p.display().to_string()).collect())
}

/// A sweep's axes as Python gives them: (field, values as TOML literals) per swept field.
type Axes = Vec<(String, Vec<String>)>;
/// A grid point: (field, value) per axis.
type PyPoint = Vec<(String, String)>;

fn grid(axes: Axes) -> softpneu::Result<evaluate::sweep::Grid> {
    evaluate::sweep::Grid::new("sweep", axes.into_iter().map(|(field, values)| evaluate::sweep::Axis { field, values }).collect())
}

fn sweep_rows(rows: &[(PyPoint, PyRef<'_, NativeResult>)]) -> Vec<evaluate::sweep::SweepRow> {
    rows.iter().map(|(point, r)| evaluate::sweep::SweepRow { point: point.clone(), result: r.inner.clone() }).collect()
}

/// The grid's points, the first axis varying slowest (an `ArgumentError` on `grid` for an
/// empty grid, a field given twice, an empty value list, too many points).
#[pyfunction]
pub fn sweep_points(py: Python<'_>, axes: Axes) -> PyResult<Vec<PyPoint>> {
    guard::run(py, "sweep", |_| Ok(grid(axes)?.points()))
}

/// The sweep as Markdown (one table per env, a row per grid point and policy).
#[pyfunction]
pub fn sweep_markdown(py: Python<'_>, axes: Axes, rows: Vec<(PyPoint, PyRef<'_, NativeResult>)>) -> PyResult<String> {
    let g = guard::run(py, "sweep", |_| grid(axes))?;
    Ok(softpneu_output::sweep::markdown(&g.axes, &sweep_rows(&rows)))
}

/// The sweep as CSV (a row per grid point, policy and env).
#[pyfunction]
pub fn sweep_csv(py: Python<'_>, axes: Axes, rows: Vec<(PyPoint, PyRef<'_, NativeResult>)>) -> PyResult<String> {
    let g = guard::run(py, "sweep", |_| grid(axes))?;
    Ok(softpneu_output::sweep::csv(&g.axes, &sweep_rows(&rows)))
}

/// A PNG per env, metric and swept field into `directory`; their paths.
#[pyfunction]
pub fn sweep_figures(py: Python<'_>, axes: Axes, rows: Vec<(PyPoint, PyRef<'_, NativeResult>)>, directory: &str) -> PyResult<Vec<String>> {
    let r = sweep_rows(&rows);
    let paths = guard::run(py, "sweep_figures", |_| softpneu_output::sweep::figures(&grid(axes)?.axes, &r, Path::new(directory)))?;
    Ok(paths.iter().map(|p| p.display().to_string()).collect())
}
