//! `softpneu.baselines`: the papers' models, the controllers' building blocks and the load
//! estimators, per robot ([`extensa`]: the paper model and the load estimators; [`bha`]: the
//! inverse equilibrium models, the length and compliant controllers, cross-validation). Omitted
//! arguments take the Rust defaults (`PaperModelParams`, `CelmParams`, the BHA PID gains,
//! standard gravity), never a copy of them. The models' own checks are their checked
//! constructors in `softpneu::paper_models`; this module turns Python values into numbers.

mod bha;
mod extensa;

pub use bha::{
    convergence_time, cross_validate, threshold_from_resting_errors, CompliantController, InverseEquilibriumModel, LengthController,
};
pub use extensa::{LoadEstimator, PaperModel};

use crate::errors;
use pyo3::prelude::*;
use softpneu::error::ArgumentError;
use softpneu::Error;

/// A count argument of `function` from any Python value (None: `default`): a whole number (an
/// `int` or anything with `__index__`, such as NumPy's integers, but not a `bool`) of at least
/// `min`, as a typed `ArgumentError` that names the argument otherwise (pyo3's own conversion
/// raises an untyped `TypeError` or `OverflowError`). Large counts pass: the callee's memory
/// estimate refuses what would not fit.
pub(super) fn count(
    py: Python<'_>,
    function: &str,
    argument: &str,
    value: Option<&Bound<'_, PyAny>>,
    default: usize,
    min: usize,
) -> PyResult<usize> {
    let Some(v) = value else { return Ok(default) };
    let shown = || shown(v);
    let invalid = |reason: String| errors::to_py(py, Error::Argument(ArgumentError::invalid(function, argument, reason)));
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(invalid(format!("{} is a bool, not a count", shown())));
    }
    match v.extract::<i128>() {
        Ok(n) if n >= min as i128 && n <= usize::MAX as i128 => Ok(n as usize),
        Ok(n) => Err(errors::to_py(
            py,
            Error::Argument(ArgumentError::out_of_range(function, argument, n as f64, min as f64, usize::MAX as f64, "")),
        )),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(py) => Err(invalid(format!("{} is out of range", shown()))),
        Err(_) => {
            Err(invalid(format!("{} ({}) is not a whole number", shown(), v.get_type().name().map(|n| n.to_string()).unwrap_or_default())))
        }
    }
}

/// `repr(v)`, cut to 80 characters (a message never echoes a huge value whole).
pub(super) fn shown(v: &Bound<'_, PyAny>) -> String {
    let r = v.repr().map(|r| r.to_string()).unwrap_or_else(|_| "the value".into());
    match r.char_indices().nth(80) {
        Some((i, _)) => format!("{}…", &r[..i]),
        None => r,
    }
}

/// A number argument of `function` from any Python value: an `int`, a `float` or a NumPy
/// scalar (not a `bool`, a string or a sequence), as a typed `ArgumentError` that names the
/// argument otherwise (pyo3's own conversion raises an untyped `TypeError`, and takes `True`
/// for 1.0).
pub(super) fn number(py: Python<'_>, function: &str, argument: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    let invalid = |reason: String| errors::to_py(py, Error::Argument(ArgumentError::invalid(function, argument, reason)));
    let type_name = || v.get_type().name().map(|n| n.to_string()).unwrap_or_default();
    if v.is_instance_of::<pyo3::types::PyBool>()
        || v.is_instance_of::<pyo3::types::PyString>()
        || v.is_instance_of::<pyo3::types::PyBytes>()
        || v.getattr("dtype").is_ok_and(|d| d.getattr("kind").is_ok_and(|k| k.to_string() == "b"))
    {
        return Err(invalid(format!("{} is a {}, expected a number", shown(v), type_name())));
    }
    v.extract::<f64>().map_err(|_| invalid(format!("{} ({}) is not a number a float holds", shown(v), type_name())))
}

/// [`number`], finite and within [lo, hi] (`unit`): an `ArgumentOutOfRangeError` otherwise
/// (NaN included).
pub(super) fn real(py: Python<'_>, function: &str, argument: &str, v: &Bound<'_, PyAny>, lo: f64, hi: f64, unit: &str) -> PyResult<f64> {
    let x = number(py, function, argument, v)?;
    if !(x.is_finite() && (lo..=hi).contains(&x)) {
        return Err(errors::to_py(py, Error::Argument(ArgumentError::out_of_range(function, argument, x, lo, hi, unit))));
    }
    Ok(x)
}

/// [`real`] of an optional argument (None: `default`).
#[allow(clippy::too_many_arguments)]
pub(super) fn real_or(
    py: Python<'_>,
    function: &str,
    argument: &str,
    v: Option<&Bound<'_, PyAny>>,
    default: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> PyResult<f64> {
    match v {
        Some(v) if !v.is_none() => real(py, function, argument, v, lo, hi, unit),
        _ => Ok(default),
    }
}

/// A 1-D sequence argument of numbers (a list, a tuple, a 1-D array), each as [`real`] (named
/// `argument[k]`; as [`number`] when `lo` is NaN, for a caller that checks the values itself),
/// of `len` entries where given.
#[allow(clippy::too_many_arguments)]
pub(super) fn reals(
    py: Python<'_>,
    function: &str,
    argument: &str,
    v: &Bound<'_, PyAny>,
    len: Option<usize>,
    lo: f64,
    hi: f64,
    unit: &str,
) -> PyResult<Vec<f64>> {
    let invalid = |reason: String| errors::to_py(py, Error::Argument(ArgumentError::invalid(function, argument, reason)));
    if v.is_instance_of::<pyo3::types::PyString>() || v.is_instance_of::<pyo3::types::PyBytes>() {
        return Err(invalid(format!("{} is a string, expected a sequence of numbers", shown(v))));
    }
    let items = v.try_iter().map_err(|_| invalid(format!("{} is not a sequence of numbers", shown(v))))?;
    let mut out = Vec::new();
    for (k, item) in items.enumerate() {
        let (item, name) = (item?, format!("{argument}[{k}]"));
        out.push(if lo.is_nan() { number(py, function, &name, &item)? } else { real(py, function, &name, &item, lo, hi, unit)? });
    }
    if let Some(n) = len.filter(|&n| n != out.len()) {
        return Err(invalid(format!("{} values, expected {n}", out.len())));
    }
    Ok(out)
}

/// Gauge pressures (kPa) a model takes: above vacuum, below 10 MPa.
pub(super) const GAUGE_KPA: (f64, f64) = (-101.325, 1e4);
/// Bending angles (rad) of the ExtenSA's models: 0 (straight) to π.
pub(super) const ALPHA_RAD: (f64, f64) = (0.0, std::f64::consts::PI);
/// Bending directions (rad).
pub(super) const BETA_RAD: (f64, f64) = (-2.0 * std::f64::consts::PI, 2.0 * std::f64::consts::PI);
/// Lengths (m): positive, at most 10 m.
pub(super) const LENGTH_M: (f64, f64) = (1e-6, 10.0);
/// Gravity (m/s²).
pub(super) const GRAVITY: (f64, f64) = (1e-6, 100.0);

/// A pickled `what` that does not fit together.
pub(super) fn corrupt(what: &str, reason: String) -> Error {
    Error::State(softpneu::error::StateError::Corrupt { reason: format!("a pickled {what}: {reason}") })
}
