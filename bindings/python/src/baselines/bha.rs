//! The BHA paper's inverse equilibrium models (Eq. 3–5), its length controller (Fig. 2), the
//! compliant mode (Fig. 6), cross-validation (Table II) and the convergence and threshold helpers.

use super::{corrupt, count, real, reals, shown, GAUGE_KPA, LENGTH_M};
use crate::pickle::{from_state, py_state_of, reduce};
use crate::{errors, guard};
use numpy::ndarray::{Array2, ArrayView2};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike2};
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};
use softpneu::error::ArgumentError;
use softpneu::paper_models::bha::{self, InverseModel};
use softpneu::paper_models::bha::{PID_KI, PID_KP};
use softpneu::Error;
use std::sync::Arc;

/// A data set of `function`: lengths (m) and pressures (mbar) of shape (N, 3), the trial of
/// each row where given.
fn samples(
    function: &str,
    lengths: ArrayView2<'_, f64>,
    pressures: ArrayView2<'_, f64>,
    trials: Option<&[usize]>,
) -> softpneu::Result<Vec<bha::Sample>> {
    let (l, p) = (lengths, pressures);
    let invalid = |argument: &str, reason: String| Error::Argument(ArgumentError::invalid(function, argument, reason));
    if l.shape().get(1) != Some(&3) {
        return Err(invalid("lengths_m", format!("shape {:?}, expected (N, 3)", l.shape())));
    }
    if p.shape() != l.shape() {
        return Err(invalid("pressures_mbar", format!("shape {:?}, expected that of lengths_m {:?}", p.shape(), l.shape())));
    }
    if let Some(t) = trials.filter(|t| t.len() != l.shape()[0]) {
        return Err(invalid("trials", format!("{} trials for {} rows", t.len(), l.shape()[0])));
    }
    if l.shape()[0] < 2 {
        return Err(invalid("lengths_m", format!("{} rows: a model needs data at two lengths at least", l.shape()[0])));
    }
    // A NaN in the data would make the fit iterate without converging (holding the thread
    // beyond Ctrl-C's reach): refused here, naming the row.
    for (name, a) in [("lengths_m", l.view()), ("pressures_mbar", p.view())] {
        if let Some(((k, d), x)) = a.indexed_iter().find(|(_, x)| !x.is_finite()) {
            return Err(invalid(name, format!("row {k}, column {d} = {x} is not finite")));
        }
    }
    // A length that never varies leaves its slope undetermined.
    if let Some(d) = (0..3).find(|&d| l.column(d).iter().all(|&x| x == l[[0, d]])) {
        return Err(invalid("lengths_m", format!("column {d} holds one length throughout: the data do not determine the model")));
    }
    // Physical magnitudes only: a fit's normal equations square them (1e300 would overflow).
    for (name, a, (lo, hi), unit) in [("lengths_m", l.view(), SEGMENT_LENGTH_M, "m"), ("pressures_mbar", p.view(), SEGMENT_MBAR, "mbar")] {
        if let Some(((k, d), x)) = a.indexed_iter().find(|(_, x)| !(lo..=hi).contains(*x)) {
            return Err(invalid(name, format!("row {k}, column {d} = {x} {unit} outside {lo}..={hi} {unit}")));
        }
    }
    Ok((0..l.shape()[0])
        .map(|k| bha::Sample {
            trial: trials.map_or(0, |t| t[k]),
            length_m: [l[[k, 0]], l[[k, 1]], l[[k, 2]]],
            pressure_mbar: [p[[k, 0]], p[[k, 1]], p[[k, 2]]],
        })
        .collect())
}

/// Chamber lengths a BHA model takes, m.
const SEGMENT_LENGTH_M: (f64, f64) = (0.0, 10.0);
/// Chamber pressures a BHA model takes, mbar gauge (above vacuum, below 100 bar).
const SEGMENT_MBAR: (f64, f64) = (-1013.25, 1e5);

/// A fitted model whose predictions are not finite on its own data is refused
/// ([`bha::check_determined`]).
fn determined(function: &str, model: Fitted, data: &[bha::Sample]) -> softpneu::Result<Fitted> {
    match &model {
        Fitted::Linear(m) => bha::check_determined(function, m, data)?,
        Fitted::Celm(m) => bha::check_determined(function, m, data)?,
    }
    Ok(model)
}

/// A 2-D array argument of numbers (an array of any float or integer dtype, or nested lists),
/// copied (another Python thread could write it while the GIL is released); anything else is
/// an `InvalidArgumentError` naming the argument.
fn table(py: Python<'_>, function: &str, argument: &str, v: &Bound<'_, PyAny>) -> PyResult<Array2<f64>> {
    match v.extract::<PyArrayLike2<'_, f64, AllowTypeChange>>() {
        Ok(a) => Ok(a.as_array().to_owned()),
        Err(_) => {
            let reason = format!("{} is not a 2-D array of numbers, shape (N, 3)", shown(v));
            Err(errors::to_py(py, Error::Argument(ArgumentError::invalid(function, argument, reason))))
        }
    }
}

/// A model kind that is not one of the two.
fn unknown_kind(function: &str, kind: &str) -> Error {
    Error::Argument(ArgumentError::UnknownChoice {
        function: function.into(),
        argument: "kind".into(),
        value: kind.into(),
        allowed: "[\"linear\", \"celm\"]".into(),
    })
}

/// The CELM parameters: `CelmParams::default()` where an argument is omitted.
fn celm_params(p_max_mbar: Option<f64>, hidden: Option<usize>, ridge: Option<f64>, seed: Option<u64>) -> bha::CelmParams {
    let d = bha::CelmParams::default();
    bha::CelmParams {
        p_max: p_max_mbar.unwrap_or(d.p_max),
        hidden: hidden.unwrap_or(d.hidden),
        ridge: ridge.unwrap_or(d.ridge),
        seed: seed.unwrap_or(d.seed),
        ..d
    }
}

#[derive(Clone, PartialEq, Serialize, Deserialize)]
enum Fitted {
    Linear(bha::LinearModel),
    Celm(bha::Celm),
}

impl Fitted {
    fn shared(&self) -> Arc<dyn InverseModel + Send + Sync> {
        match self {
            Fitted::Linear(m) => Arc::new(m.clone()),
            Fitted::Celm(m) => Arc::new(m.clone()),
        }
    }
}

/// The BHA length controller of Fig. 2: feed-forward from one inverse equilibrium model per
/// segment (none: the PID alone) plus a low-gain PID on the chamber lengths; setpoints are
/// clipped to each chamber's range (kPa gauge).
#[pyclass(module = "softpneu._softpneu")]
pub struct LengthController {
    inner: bha::FeedForwardPid,
    /// The models `inner` shares, kept for pickling (the controller holds them as trait objects).
    models: Vec<Fitted>,
}

/// A controller's complete state (pickling): its models, PID (gains and memory), ranges and
/// target, and the compliant mode's threshold.
#[derive(PartialEq, Serialize, Deserialize)]
struct ControllerState {
    models: Vec<Fitted>,
    pid: bha::Pid,
    range_kpa: Vec<(f64, f64)>,
    target_m: Vec<f64>,
    threshold_mbar: Option<f64>,
}

impl ControllerState {
    fn of(c: &bha::FeedForwardPid, models: &[Fitted], threshold_mbar: Option<f64>) -> Self {
        Self { models: models.to_vec(), pid: c.pid.clone(), range_kpa: c.range_kpa.clone(), target_m: c.target_m.clone(), threshold_mbar }
    }

    /// The controller again; a state whose sizes do not fit together is a `StateError`.
    fn controller(self, what: &str) -> softpneu::Result<(bha::FeedForwardPid, Vec<Fitted>, Option<f64>)> {
        let n = self.target_m.len();
        let models_fit = self.models.is_empty() || 3 * self.models.len() == n;
        let celms_fit = self.models.iter().all(|m| !matches!(m, Fitted::Celm(c) if !c.is_consistent()));
        if self.range_kpa.len() != n || !n.is_multiple_of(3) || !models_fit || !celms_fit || !self.pid.is_consistent(n) {
            return Err(corrupt(
                what,
                format!("{} chambers, {} ranges, {} models do not fit together", n, self.range_kpa.len(), self.models.len()),
            ));
        }
        let shared = self.models.iter().map(Fitted::shared).collect();
        let c = bha::FeedForwardPid { models: shared, pid: self.pid, range_kpa: self.range_kpa, target_m: self.target_m };
        Ok((c, self.models, self.threshold_mbar))
    }
}

/// Longest control step a controller takes, s.
const MAX_DT_S: f64 = 1e3;

/// The per-chamber and gain arguments of a BHA controller as numbers (typed errors naming the
/// argument); the gains finite and ≥ 0, `kd` by default 0.
#[allow(clippy::type_complexity)]
fn controller_args(
    py: Python<'_>,
    function: &str,
    target_m: &Bound<'_, PyAny>,
    low_kpa: &Bound<'_, PyAny>,
    high_kpa: &Bound<'_, PyAny>,
    gains: (Option<&Bound<'_, PyAny>>, Option<&Bound<'_, PyAny>>, Option<&Bound<'_, PyAny>>),
) -> PyResult<(Vec<f64>, Vec<f64>, Vec<f64>, (Option<f64>, Option<f64>, f64))> {
    let target = reals(py, function, "target_m", target_m, None, LENGTH_M.0, LENGTH_M.1, "m")?;
    let low = reals(py, function, "low_kpa", low_kpa, None, GAUGE_KPA.0, GAUGE_KPA.1, "kPa")?;
    let high = reals(py, function, "high_kpa", high_kpa, None, GAUGE_KPA.0, GAUGE_KPA.1, "kPa")?;
    let gain = |name: &str, v: Option<&Bound<'_, PyAny>>| -> PyResult<Option<f64>> {
        match v {
            Some(v) if !v.is_none() => real(py, function, name, v, 0.0, f64::MAX, "").map(Some),
            _ => Ok(None),
        }
    };
    let (kp, ki, kd) = (gain("kp", gains.0)?, gain("ki", gains.1)?, gain("kd", gains.2)?.unwrap_or(0.0));
    Ok((target, low, high, (kp, ki, kd)))
}

/// Trial labels (one per row): whole numbers ≥ 0 as typed errors that name the entry.
fn trial_labels(py: Python<'_>, function: &str, trials: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    let invalid = |reason: String| errors::to_py(py, Error::Argument(ArgumentError::invalid(function, "trials", reason)));
    if trials.is_instance_of::<pyo3::types::PyString>() || trials.is_instance_of::<pyo3::types::PyBytes>() {
        return Err(invalid(format!("{} is a string, expected one trial label per row", shown(trials))));
    }
    let items = trials.try_iter().map_err(|_| invalid(format!("{} is not a sequence of trial labels", shown(trials))))?;
    let mut out = Vec::new();
    for (k, t) in items.enumerate() {
        out.push(count(py, function, &format!("trials[{k}]"), Some(&t?), 0, 0)?);
    }
    Ok(out)
}

/// The controller of `function` ([`bha::FeedForwardPid::checked`]): gains default to the
/// paper's PID (`PID_KP`, `PID_KI`, no derivative).
fn length_controller(
    function: &str,
    models: Vec<Arc<dyn InverseModel + Send + Sync>>,
    target_m: &[f64],
    low_kpa: &[f64],
    high_kpa: &[f64],
    gains: (Option<f64>, Option<f64>, f64),
) -> softpneu::Result<bha::FeedForwardPid> {
    let gains = [gains.0.unwrap_or(PID_KP), gains.1.unwrap_or(PID_KI), gains.2];
    bha::FeedForwardPid::checked(function, models, target_m, low_kpa, high_kpa, gains)
}

#[pymethods]
impl LengthController {
    /// `models`: one fitted model per segment, or None for the PID alone; `target_m`, `low_kpa`,
    /// `high_kpa`: one value per chamber; gains in mbar per m (kp), per m·s (ki), m/s (kd),
    /// kp and ki by default the paper's.
    #[new]
    #[pyo3(signature = (models, target_m, low_kpa, high_kpa, kp = None, ki = None, kd = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        models: Option<Vec<PyRef<'_, InverseEquilibriumModel>>>,
        target_m: &Bound<'_, PyAny>,
        low_kpa: &Bound<'_, PyAny>,
        high_kpa: &Bound<'_, PyAny>,
        kp: Option<&Bound<'_, PyAny>>,
        ki: Option<&Bound<'_, PyAny>>,
        kd: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (target_m, low_kpa, high_kpa, (kp, ki, kd)) =
            controller_args(py, "LengthController", target_m, low_kpa, high_kpa, (kp, ki, kd))?;
        let fitted: Vec<Fitted> = models.unwrap_or_default().iter().map(|m| m.inner.clone()).collect();
        let models: Vec<_> = fitted.iter().map(Fitted::shared).collect();
        let inner = guard::run(py, "LengthController", |_| {
            length_controller("LengthController", models, &target_m, &low_kpa, &high_kpa, (kp, ki, kd))
        })?;
        Ok(Self { inner, models: fitted })
    }

    /// Setpoints (kPa gauge, one per chamber) for measured lengths (m) over a step of `dt` s.
    fn act<'py>(&mut self, py: Python<'py>, lengths_m: &Bound<'py, PyAny>, dt: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let lengths_m = reals(py, "LengthController.act", "lengths_m", lengths_m, None, SEGMENT_LENGTH_M.0, SEGMENT_LENGTH_M.1, "m")?;
        let dt = real(py, "LengthController.act", "dt", dt, f64::MIN_POSITIVE, MAX_DT_S, "s")?;
        let inner = &mut self.inner;
        let out = guard::run(py, "LengthController.act", |_| {
            let n = inner.target_m.len();
            bha::check_per_chamber("LengthController.act", "lengths_m", &lengths_m, n)?;
            let mut out = vec![0.0; n];
            inner.act(&lengths_m, dt, &mut out);
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// The desired chamber lengths, m.
    #[getter]
    fn target_m(&self) -> Vec<f64> {
        self.inner.target_m.clone()
    }

    #[setter]
    fn set_target_m(&mut self, py: Python<'_>, target: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.inner.target_m.len();
        let target = reals(py, "LengthController", "target_m", target, Some(n), LENGTH_M.0, LENGTH_M.1, "m")?;
        guard::run(py, "LengthController.target_m", |_| bha::check_per_chamber("LengthController", "target_m", &target, n))?;
        self.inner.target_m = target;
        Ok(())
    }

    /// Clears the PID's integral and derivative memory.
    fn reset(&mut self) {
        self.inner.pid.reset();
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let me = slf.borrow();
        let state = py_state_of(slf.py(), "LengthController", &ControllerState::of(&me.inner, &me.models, None))?;
        reduce(slf, state)
    }

    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &str) -> PyResult<Self> {
        let (inner, models, _) = guard::run(py, "unpickle LengthController", |_| {
            from_state::<ControllerState>("LengthController", state)?.controller("LengthController")
        })?;
        Ok(Self { inner, models })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| {
            let o = o.borrow();
            ControllerState::of(&o.inner, &o.models, None) == ControllerState::of(&self.inner, &self.models, None)
        })
    }
}

/// The active compliant mode of Fig. 6 around a [`LengthController`]: where a segment's
/// measured pressures depart from its model's equilibrium pressures for the measured lengths
/// by more than `threshold_mbar` (the mean absolute deviation, Eq. 6's per-sample term), the
/// desired lengths become the measured ones.
#[pyclass(module = "softpneu._softpneu")]
pub struct CompliantController {
    inner: bha::Compliant,
    /// The models `inner` shares, kept for pickling.
    models: Vec<Fitted>,
}

#[pymethods]
impl CompliantController {
    /// As [`LengthController`], with one model per segment (required) and the threshold T, mbar.
    #[new]
    #[pyo3(signature = (models, target_m, low_kpa, high_kpa, threshold_mbar, kp = None, ki = None, kd = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        models: Vec<PyRef<'_, InverseEquilibriumModel>>,
        target_m: &Bound<'_, PyAny>,
        low_kpa: &Bound<'_, PyAny>,
        high_kpa: &Bound<'_, PyAny>,
        threshold_mbar: &Bound<'_, PyAny>,
        kp: Option<&Bound<'_, PyAny>>,
        ki: Option<&Bound<'_, PyAny>>,
        kd: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        const F: &str = "CompliantController";
        let (target_m, low_kpa, high_kpa, (kp, ki, kd)) = controller_args(py, F, target_m, low_kpa, high_kpa, (kp, ki, kd))?;
        let threshold_mbar = real(py, F, "threshold_mbar", threshold_mbar, f64::MIN_POSITIVE, f64::MAX, "mbar")?;
        let fitted: Vec<Fitted> = models.iter().map(|m| m.inner.clone()).collect();
        let models: Vec<_> = fitted.iter().map(Fitted::shared).collect();
        let control = guard::run(py, F, |_| {
            if models.is_empty() {
                return Err(Error::Argument(ArgumentError::invalid(F, "models", "no models: the compliant mode needs one per segment")));
            }
            if threshold_mbar.is_nan() || threshold_mbar <= 0.0 {
                return Err(Error::Argument(ArgumentError::out_of_range(
                    F,
                    "threshold_mbar",
                    threshold_mbar,
                    f64::MIN_POSITIVE,
                    f64::INFINITY,
                    "mbar",
                )));
            }
            length_controller(F, models, &target_m, &low_kpa, &high_kpa, (kp, ki, kd))
        })?;
        Ok(Self { inner: bha::Compliant { control, threshold_mbar }, models: fitted })
    }

    /// (setpoints kPa, adapted) for measured lengths (m) and pressures (kPa gauge) over `dt` s;
    /// `adapted` says whether a segment took its measured lengths as the new target.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        lengths_m: &Bound<'py, PyAny>,
        pressures_kpa: &Bound<'py, PyAny>,
        dt: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, bool)> {
        const F: &str = "CompliantController.act";
        let lengths_m = reals(py, F, "lengths_m", lengths_m, None, SEGMENT_LENGTH_M.0, SEGMENT_LENGTH_M.1, "m")?;
        let pressures_kpa = reals(py, F, "pressures_kpa", pressures_kpa, None, GAUGE_KPA.0, GAUGE_KPA.1, "kPa")?;
        let dt = real(py, F, "dt", dt, f64::MIN_POSITIVE, MAX_DT_S, "s")?;
        let inner = &mut self.inner;
        let (out, adapted) = guard::run(py, F, |_| {
            let n = inner.control.target_m.len();
            bha::check_per_chamber(F, "lengths_m", &lengths_m, n)?;
            bha::check_per_chamber(F, "pressures_kpa", &pressures_kpa, n)?;
            let mut out = vec![0.0; n];
            let adapted = inner.act(&lengths_m, &pressures_kpa, dt, &mut out);
            Ok((out, adapted))
        })?;
        Ok((out.into_pyarray(py), adapted))
    }

    /// The desired chamber lengths, m (moved by the compliant mode).
    #[getter]
    fn target_m(&self) -> Vec<f64> {
        self.inner.control.target_m.clone()
    }

    /// The threshold T, mbar.
    #[getter]
    fn threshold_mbar(&self) -> f64 {
        self.inner.threshold_mbar
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let me = slf.borrow();
        let state = ControllerState::of(&me.inner.control, &me.models, Some(me.inner.threshold_mbar));
        let state = py_state_of(slf.py(), "CompliantController", &state)?;
        reduce(slf, state)
    }

    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &str) -> PyResult<Self> {
        const F: &str = "CompliantController";
        let (control, models, threshold) =
            guard::run(py, "unpickle CompliantController", |_| from_state::<ControllerState>(F, state)?.controller(F))?;
        let threshold_mbar = threshold.unwrap_or(f64::NAN);
        if models.is_empty() || threshold_mbar.is_nan() || threshold_mbar <= 0.0 {
            return Err(errors::to_py(py, corrupt(F, format!("{} models, threshold {threshold_mbar} mbar", models.len()))));
        }
        Ok(Self { inner: bha::Compliant { control, threshold_mbar }, models })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| {
            let o = o.borrow();
            let state = |c: &Self| ControllerState::of(&c.inner.control, &c.models, Some(c.inner.threshold_mbar));
            state(&o) == state(self)
        })
    }
}

/// A fitted inverse equilibrium model of one BHA segment (lengths m → pressures mbar).
#[pyclass(module = "softpneu._softpneu")]
pub struct InverseEquilibriumModel {
    inner: Fitted,
}

#[pymethods]
impl InverseEquilibriumModel {
    /// Fits Eq. 5 ("linear") or the constrained ELM of Eq. 3–4 ("celm"; omitted parameters
    /// from `CelmParams::default()`).
    #[staticmethod]
    #[pyo3(signature = (kind, lengths_m, pressures_mbar, p_max_mbar = None, hidden = None, ridge = None, seed = None))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        py: Python<'_>,
        kind: &str,
        lengths_m: &Bound<'_, PyAny>,
        pressures_mbar: &Bound<'_, PyAny>,
        p_max_mbar: Option<f64>,
        hidden: Option<&Bound<'_, PyAny>>,
        ridge: Option<f64>,
        seed: Option<u64>,
    ) -> PyResult<Self> {
        const F: &str = "InverseEquilibriumModel.fit";
        let hidden = match hidden {
            Some(h) if !h.is_none() => Some(count(py, F, "hidden", Some(h), 0, 0)?),
            _ => None,
        };
        let (l, p) = (table(py, F, "lengths_m", lengths_m)?, table(py, F, "pressures_mbar", pressures_mbar)?);
        let inner = guard::run(py, F, |_| {
            // The kind first: it is the first argument, and its error does not depend on the data.
            if !matches!(kind, "linear" | "celm") {
                return Err(unknown_kind(F, kind));
            }
            let data = samples(F, l.view(), p.view(), None)?;
            let model = match kind {
                "linear" => Fitted::Linear(bha::LinearModel::fit(&data)?),
                "celm" => Fitted::Celm(bha::Celm::fit(&data, &celm_params(p_max_mbar, hidden, ridge, seed))?),
                other => return Err(unknown_kind(F, other)),
            };
            determined(F, model, &data)
        })?;
        Ok(Self { inner })
    }

    /// Pressures (mbar) for lengths (m), shape (N, 3) → (N, 3).
    fn predict<'py>(&self, py: Python<'py>, lengths_m: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let l = table(py, "InverseEquilibriumModel.predict", "lengths_m", lengths_m)?;
        if l.shape()[1] != 3 {
            let e =
                ArgumentError::invalid("InverseEquilibriumModel.predict", "lengths_m", format!("shape {:?}, expected (N, 3)", l.shape()));
            return Err(errors::to_py(py, Error::Argument(e)));
        }
        if let Some(((k, d), x)) = l.indexed_iter().find(|(_, x)| !x.is_finite()) {
            let e =
                ArgumentError::invalid("InverseEquilibriumModel.predict", "lengths_m", format!("row {k}, column {d} = {x} is not finite"));
            return Err(errors::to_py(py, Error::Argument(e)));
        }
        let (lo, hi) = SEGMENT_LENGTH_M;
        if let Some(((k, d), x)) = l.indexed_iter().find(|(_, x)| !(lo..=hi).contains(*x)) {
            let e = ArgumentError::invalid(
                "InverseEquilibriumModel.predict",
                "lengths_m",
                format!("row {k}, column {d} = {x} m is not a chamber length in {lo}..={hi} m"),
            );
            return Err(errors::to_py(py, Error::Argument(e)));
        }
        let n = l.shape()[0];
        Ok(Array2::from_shape_fn((n, 3), |(k, d)| {
            let x = [l[[k, 0]], l[[k, 1]], l[[k, 2]]];
            match &self.inner {
                Fitted::Linear(m) => m.predict(&x)[d],
                Fitted::Celm(m) => m.predict(&x)[d],
            }
        })
        .into_pyarray(py))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let state = py_state_of(slf.py(), "InverseEquilibriumModel", &slf.borrow().inner)?;
        reduce(slf, state)
    }

    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &str) -> PyResult<Self> {
        const F: &str = "InverseEquilibriumModel";
        let inner = guard::run(py, "unpickle InverseEquilibriumModel", |_| {
            let m: Fitted = from_state(F, state)?;
            if let Fitted::Celm(c) = &m {
                if !c.is_consistent() {
                    return Err(corrupt(F, "its layers' sizes do not fit together".into()));
                }
            }
            Ok(m)
        })?;
        Ok(Self { inner })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| o.borrow().inner == self.inner)
    }
}

/// Eq. 6 cross-validated by trial: (train mean, train std, test mean, test std), mbar; the CELM
/// with `CelmParams::default()` but for `p_max_mbar`.
#[pyfunction]
#[pyo3(signature = (kind, lengths_m, pressures_mbar, trials, p_max_mbar = None))]
pub fn cross_validate(
    py: Python<'_>,
    kind: &str,
    lengths_m: &Bound<'_, PyAny>,
    pressures_mbar: &Bound<'_, PyAny>,
    trials: &Bound<'_, PyAny>,
    p_max_mbar: Option<f64>,
) -> PyResult<(f64, f64, f64, f64)> {
    const F: &str = "cross_validate";
    let trials = trial_labels(py, F, trials)?;
    let (l, p) = (table(py, F, "lengths_m", lengths_m)?, table(py, F, "pressures_mbar", pressures_mbar)?);
    guard::run(py, F, |_| {
        if !matches!(kind, "linear" | "celm") {
            return Err(unknown_kind(F, kind));
        }
        let data = samples(F, l.view(), p.view(), Some(&trials))?;
        match kind {
            "linear" => bha::cross_validate(&data, bha::LinearModel::fit),
            "celm" => {
                let params = celm_params(p_max_mbar, None, None, None);
                bha::cross_validate(&data, |d| bha::Celm::fit(d, &params))
            }
            other => Err(unknown_kind(F, other)),
        }
    })
}

/// Fig. 4: the time after which every length stays within ε of its target, or None. An
/// `InvalidArgumentError` for times and lengths of different counts, a row of another length
/// than `target`, a non-finite value or ε ≤ 0.
#[pyfunction]
pub fn convergence_time(py: Python<'_>, times: Vec<f64>, lengths: Vec<Vec<f64>>, target: Vec<f64>, eps: f64) -> PyResult<Option<f64>> {
    const F: &str = "convergence_time";
    let bad = |argument: &str, reason: String| Err(errors::to_py(py, Error::Argument(ArgumentError::invalid(F, argument, reason))));
    if lengths.len() != times.len() {
        return bad("lengths", format!("{} rows for {} times", lengths.len(), times.len()));
    }
    if let Some((k, row)) = lengths.iter().enumerate().find(|(_, r)| r.len() != target.len()) {
        return bad("lengths", format!("row {k} has {} values for {} targets", row.len(), target.len()));
    }
    for (name, values) in [("times", &times), ("target", &target)] {
        if let Some((k, x)) = values.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return bad(name, format!("entry {k} = {x} is not finite"));
        }
    }
    if let Some((k, x)) = lengths.iter().enumerate().find_map(|(k, r)| r.iter().find(|x| !x.is_finite()).map(|x| (k, x))) {
        return bad("lengths", format!("row {k} holds {x}, not finite"));
    }
    if !(eps.is_finite() && eps > 0.0) {
        return bad("eps", format!("{eps}, expected a positive tube width"));
    }
    if let Some(k) = (1..times.len()).find(|&k| times[k] <= times[k - 1]) {
        return bad("times", format!("entry {k} = {} after {}: times must increase", times[k], times[k - 1]));
    }
    Ok(bha::convergence_time(&times, &lengths, &target, eps))
}

/// T = mean + 2σ of resting model errors (mbar). An `InvalidArgumentError` for fewer than two
/// errors (σ needs two) or a non-finite or negative one.
#[pyfunction]
pub fn threshold_from_resting_errors(py: Python<'_>, errors: &Bound<'_, PyAny>) -> PyResult<f64> {
    const F: &str = "threshold_from_resting_errors";
    let errors = reals(py, F, "errors", errors, None, f64::NAN, f64::NAN, "mbar")?;
    let bad = |reason: String| Err(errors::to_py(py, Error::Argument(ArgumentError::invalid(F, "errors", reason))));
    if errors.len() < 2 {
        return bad(format!("{} resting errors, need at least two (T = mean + 2σ)", errors.len()));
    }
    // At most 1e100 mbar, so that the errors' sum of squares stays finite.
    if let Some((k, x)) = errors.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x >= 0.0 && **x <= 1e100)) {
        return bad(format!("entry {k} = {x}, expected a finite error in 0..=1e100 mbar"));
    }
    Ok(bha::threshold_from_resting_errors(&errors))
}
