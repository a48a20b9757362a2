//! The ExtenSA paper's model (Eq. 4–8) and its load estimators (Eq. 11, 16, §3.3.3).

use super::{corrupt, count, number, real, real_or, reals, shown, ALPHA_RAD, BETA_RAD, GAUGE_KPA, GRAVITY, LENGTH_M};
use crate::pickle::{from_state, py_state_of, reduce};
use crate::{errors, guard};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softpneu::consts::G;
use softpneu::error::ArgumentError;
use softpneu::paper_models::extensa::{LoadEstimator as RustEstimator, PaperModel as RustPaperModel, PaperModelParams};
use softpneu::{Error, Scenario};
use std::sync::OnceLock;

/// The ExtenSA's bellows count: its built-in scenario's `chamber.count` (read once).
fn extensa_bellows() -> softpneu::Result<usize> {
    static COUNT: OnceLock<softpneu::Result<usize>> = OnceLock::new();
    COUNT.get_or_init(|| Scenario::builtin("extensa", &[]).map(|s| s.params.chamber.count)).clone()
}

/// Gauge pressures kPa → Pa (the Rust models take SI units).
fn pa(kpa: &[f64]) -> Vec<f64> {
    kpa.iter().map(|x| x * 1e3).collect()
}

/// The ExtenSA paper's simplified model (Eq. 4–8) with its identified parameters.
#[pyclass(module = "softpneu._softpneu")]
#[derive(Clone)]
pub struct PaperModel {
    inner: RustPaperModel,
}

#[pymethods]
impl PaperModel {
    /// The parameters default to `PaperModelParams::default()` (the paper's identification),
    /// `bellows` to the ExtenSA's six.
    #[new]
    #[pyo3(signature = (area_cm2 = None, stiffness_n_m = None, radius_m = None, free_length_m = None, bellows = None))]
    fn new(
        py: Python<'_>,
        area_cm2: Option<&Bound<'_, PyAny>>,
        stiffness_n_m: Option<&Bound<'_, PyAny>>,
        radius_m: Option<&Bound<'_, PyAny>>,
        free_length_m: Option<&Bound<'_, PyAny>>,
        bellows: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        const F: &str = "PaperModel";
        let bellows = match bellows {
            Some(b) if !b.is_none() => Some(count(py, F, "bellows", Some(b), 0, 0)?),
            _ => None,
        };
        let d = PaperModelParams::default();
        // Numbers here; `PaperModel::checked` holds each to its range.
        let any = |name: &str, v: Option<&Bound<'_, PyAny>>, default: f64| match v {
            Some(v) if !v.is_none() => number(py, F, name, v),
            _ => Ok(default),
        };
        let p = PaperModelParams {
            area_cm2: any("area_cm2", area_cm2, d.area_cm2)?,
            stiffness_n_m: any("stiffness_n_m", stiffness_n_m, d.stiffness_n_m)?,
            radius_m: any("radius_m", radius_m, d.radius_m)?,
            free_length_m: any("free_length_m", free_length_m, d.free_length_m)?,
        };
        let inner = guard::run(py, "PaperModel", |_| {
            let n = match bellows {
                Some(n) => n,
                None => extensa_bellows()?,
            };
            RustPaperModel::checked("PaperModel", &p, n)
        })?;
        Ok(Self { inner })
    }

    /// Eq. 5: (α rad, β rad, L m) for gauge pressures in kPa, one per bellows (each above
    /// vacuum and below 10 MPa).
    fn configuration(&self, py: Python<'_>, pressures_kpa: &Bound<'_, PyAny>) -> PyResult<(f64, f64, f64)> {
        let p = reals(py, "PaperModel.configuration", "pressures_kpa", pressures_kpa, Some(self.inner.n), GAUGE_KPA.0, GAUGE_KPA.1, "kPa")?;
        Ok(self.inner.configuration(&pa(&p)))
    }

    /// Eq. 8: the minimum-norm gauge pressures (kPa) for (α rad in [0, π], β rad in [−2π, 2π],
    /// L m in (0, 10]).
    fn pressures<'py>(
        &self,
        py: Python<'py>,
        alpha: &Bound<'py, PyAny>,
        beta: &Bound<'py, PyAny>,
        length: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        const F: &str = "PaperModel.pressures";
        let alpha = real(py, F, "alpha", alpha, ALPHA_RAD.0, ALPHA_RAD.1, "rad")?;
        let beta = real(py, F, "beta", beta, BETA_RAD.0, BETA_RAD.1, "rad")?;
        let length = real(py, F, "length", length, LENGTH_M.0, LENGTH_M.1, "m")?;
        let mut out = vec![0.0; self.inner.n];
        self.inner.pressures(alpha, beta, length, &mut out);
        Ok(out.iter().map(|x| x / 1e3).collect::<Vec<f64>>().into_pyarray(py))
    }

    /// Eq. 11 (can go negative): mass from measured gauge pressures (kPa, one per bellows), α
    /// (rad, in (0, π]: the equation divides by 1 − cos α) and L (m); `g` defaults to standard
    /// gravity.
    #[pyo3(signature = (pressures_kpa, alpha, length, g = None))]
    fn direct_mass(
        &self,
        py: Python<'_>,
        pressures_kpa: &Bound<'_, PyAny>,
        alpha: &Bound<'_, PyAny>,
        length: &Bound<'_, PyAny>,
        g: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<f64> {
        const F: &str = "PaperModel.direct_mass";
        let p = reals(py, F, "pressures_kpa", pressures_kpa, Some(self.inner.n), GAUGE_KPA.0, GAUGE_KPA.1, "kPa")?;
        let alpha = real(py, F, "alpha", alpha, f64::MIN_POSITIVE, ALPHA_RAD.1, "rad")?;
        let length = real(py, F, "length", length, LENGTH_M.0, LENGTH_M.1, "m")?;
        let g = real_or(py, F, "g", g, G, GRAVITY.0, GRAVITY.1, "m/s²")?;
        Ok(self.inner.direct_mass(&pa(&p), alpha, length, g))
    }

    /// Eq. 16: mass from the free and loaded bending angles (rad; the loaded one in (0, π]: the
    /// equation divides by it) and the free length (m).
    #[pyo3(signature = (alpha0, alpha_loaded, length0, g = None))]
    fn state_change_mass(
        &self,
        py: Python<'_>,
        alpha0: &Bound<'_, PyAny>,
        alpha_loaded: &Bound<'_, PyAny>,
        length0: &Bound<'_, PyAny>,
        g: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<f64> {
        const F: &str = "PaperModel.state_change_mass";
        let alpha0 = real(py, F, "alpha0", alpha0, ALPHA_RAD.0, ALPHA_RAD.1, "rad")?;
        let alpha_loaded = real(py, F, "alpha_loaded", alpha_loaded, f64::MIN_POSITIVE, ALPHA_RAD.1, "rad")?;
        let length0 = real(py, F, "length0", length0, LENGTH_M.0, LENGTH_M.1, "m")?;
        let g = real_or(py, F, "g", g, G, GRAVITY.0, GRAVITY.1, "m/s²")?;
        Ok(self.inner.state_change_mass(alpha0, alpha_loaded, length0, g))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let state = py_state_of(slf.py(), "PaperModel", &slf.borrow().inner)?;
        reduce(slf, state)
    }

    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &str) -> PyResult<Self> {
        Ok(Self { inner: guard::run(py, "unpickle PaperModel", |_| from_state("PaperModel", state))? })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| o.borrow().inner == self.inner)
    }
}

/// The paper's load estimators on a stream of measurements (moving window; free state marked).
#[pyclass(module = "softpneu._softpneu")]
pub struct LoadEstimator {
    inner: RustEstimator,
}

#[pymethods]
impl LoadEstimator {
    /// A moving window of `window` measurements (1: none); `g` defaults to standard gravity.
    #[new]
    #[pyo3(signature = (model, window = None, g = None))]
    fn new(py: Python<'_>, model: &Bound<'_, PyAny>, window: Option<&Bound<'_, PyAny>>, g: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let model = model.cast::<PaperModel>().map_err(|_| {
            let reason = format!("{} is not a PaperModel", shown(model));
            errors::to_py(py, Error::Argument(ArgumentError::invalid("LoadEstimator", "model", reason)))
        })?;
        let window = count(py, "LoadEstimator", "window", window.filter(|w| !w.is_none()), 1, 0)?;
        let g = real_or(py, "LoadEstimator", "g", g, G, GRAVITY.0, GRAVITY.1, "m/s²")?;
        let m = model.borrow().inner;
        Ok(Self { inner: guard::run(py, "LoadEstimator", |_| RustEstimator::checked("LoadEstimator", m, g, window))? })
    }

    /// Adds a measurement: α (rad, in [0, π]), L (m), gauge pressures (kPa, one per bellows).
    fn push(
        &mut self,
        py: Python<'_>,
        alpha: &Bound<'_, PyAny>,
        length: &Bound<'_, PyAny>,
        pressures_kpa: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        const F: &str = "LoadEstimator.push";
        let alpha = real(py, F, "alpha", alpha, ALPHA_RAD.0, ALPHA_RAD.1, "rad")?;
        let length = real(py, F, "length", length, LENGTH_M.0, LENGTH_M.1, "m")?;
        let n = self.inner.model().n;
        let p = reals(py, F, "pressures_kpa", pressures_kpa, Some(n), GAUGE_KPA.0, GAUGE_KPA.1, "kPa")?;
        self.inner.push(alpha, length, &pa(&p));
        Ok(())
    }

    /// Takes the current window mean as the free state (an `InvalidArgumentError` before any
    /// measurement: the window has no mean).
    fn mark_free(&mut self, py: Python<'_>) -> PyResult<()> {
        if self.inner.measurements() == 0 {
            let e = ArgumentError::invalid("LoadEstimator.mark_free", "self", "no measurement pushed yet: push the free state first");
            return Err(errors::to_py(py, Error::Argument(e)));
        }
        self.inner.mark_free();
        Ok(())
    }

    /// {"direct_kg", "delta_a_kg", "delta_e_kg"} against the free state, or None before it.
    /// An estimate the equations leave undefined (a window of a straight arm, α = 0, which
    /// Eq. 11 and 16 divide by) is None.
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(e) = self.inner.estimates() else { return Ok(None) };
        let d = PyDict::new(py);
        let finite = |x: f64| x.is_finite().then_some(x);
        d.set_item("direct_kg", finite(e.direct_kg))?;
        d.set_item("delta_a_kg", finite(e.delta_a_kg))?;
        d.set_item("delta_e_kg", finite(e.delta_e_kg))?;
        Ok(Some(d))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let state = py_state_of(slf.py(), "LoadEstimator", &slf.borrow().inner)?;
        reduce(slf, state)
    }

    #[staticmethod]
    fn _from_state(py: Python<'_>, state: &str) -> PyResult<Self> {
        let inner = guard::run(py, "unpickle LoadEstimator", |_| {
            let e: RustEstimator = from_state("LoadEstimator", state)?;
            if !e.is_consistent() {
                return Err(corrupt("LoadEstimator", "its window does not fit together".into()));
            }
            Ok(e)
        })?;
        Ok(Self { inner })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| o.borrow().inner == self.inner)
    }
}
