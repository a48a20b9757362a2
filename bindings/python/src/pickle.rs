//! Pickling of the native classes: each is reduced to `(its class's `_from_state`, (state,))`
//! with its complete state as JSON text, read back without any file (a worker process, a Ray
//! task, `copy.deepcopy`), and compared by that state (`==` after a round trip).

use pyo3::prelude::*;
use pyo3::PyClass;
use serde::de::DeserializeOwned;
use serde::Serialize;
use softpneu::error::StateError;
use softpneu::Error;

/// The state of `x` as JSON (floats exactly: `float_roundtrip`).
pub fn state_of<T: Serialize>(what: &str, x: &T) -> softpneu::Result<String> {
    serde_json::to_string(x).map_err(|e| Error::State(StateError::Corrupt { reason: format!("{what}: {e}") }))
}

/// Reads a [`state_of`]; text that is not one is a `StateError` naming `what`.
pub fn from_state<T: DeserializeOwned>(what: &str, text: &str) -> softpneu::Result<T> {
    serde_json::from_str(text).map_err(|e| Error::State(StateError::Corrupt { reason: format!("a pickled {what}: {e}") }))
}

/// [`state_of`] with its error raised as Python's.
pub fn py_state_of<T: Serialize>(py: Python<'_>, what: &str, x: &T) -> PyResult<String> {
    state_of(what, x).map_err(|e| crate::errors::to_py(py, e))
}

/// `__reduce__`'s answer: the class's `_from_state` and the state.
pub fn reduce<'py, T: PyClass>(slf: &Bound<'py, T>, state: String) -> PyResult<(Bound<'py, PyAny>, (String,))> {
    Ok((slf.as_any().get_type().getattr("_from_state")?.into_any(), (state,)))
}

/// The text of a state argument of `function`: a `str` of valid Unicode, or an
/// `InvalidArgumentError` naming `state` (pyo3's conversion raises an untyped `TypeError` for a
/// number or bytes and a `UnicodeEncodeError` for a lone surrogate).
pub fn state_text(py: Python<'_>, function: &str, state: &Bound<'_, PyAny>) -> PyResult<String> {
    let invalid = |reason: String| {
        crate::errors::to_py(py, softpneu::Error::Argument(softpneu::error::ArgumentError::invalid(function, "state", reason)))
    };
    let s = state.cast::<pyo3::types::PyString>().map_err(|_| {
        invalid(format!(
            "a {}, expected the str that get_state returned",
            state.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    s.extract::<String>().map_err(|_| invalid("the text is not valid Unicode (a lone surrogate)".into()))
}
