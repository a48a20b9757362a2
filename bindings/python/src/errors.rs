//! The Python exception classes of softpneu: one per Rust error variant, each subclassing its
//! kind (`ScenarioError`, `ActionError`, …) under `SoftpneuError`, created once when the module
//! is imported, and the conversion of a Rust [`Error`] into its class with its fields as attributes.

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use pyo3::IntoPyObjectExt;
use softpneu::error::{ActionError, ArgumentError, LogError, NumericalError, OutputError, ScenarioError, StateError};
use softpneu::Error;

/// The module every class says it lives in: the documented one, which re-exports them (so that
/// pickled exceptions and `repr`s name the public path, not the extension).
const MODULE: &str = "softpneu.exceptions";

/// One exception class: its name, its bases (softpneu classes declared before it, else Python
/// builtins) and its docstring.
struct ClassDef {
    name: &'static str,
    bases: &'static [&'static str],
    doc: &'static str,
}

/// Declares the classes once: the [`Class`] enum (what the Rust side raises) and the table the
/// classes are created from, in the same order.
macro_rules! exceptions {
    ($( $(#[doc = $doc:literal])+ $name:ident($($base:ident),+); )+) => {
        /// A softpneu exception class.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        // The Python class names end in `Error`; some classes are raised only by the Python
        // side (`PolicyError`) and never constructed here.
        #[allow(clippy::enum_variant_names, dead_code)]
        pub enum Class { $($name),+ }

        /// Every class, a base before its subclasses; `Class as usize` indexes it.
        const CLASSES: &[ClassDef] =
            &[$(ClassDef { name: stringify!($name), bases: &[$(stringify!($base)),+], doc: concat!($($doc, "\n"),+) }),+];
    };
}

exceptions! {
    /// Base class of every softpneu error.
    SoftpneuError(Exception);
    /// A scenario (file, dict of overrides or built-in) that cannot be used (``file``).
    ScenarioError(SoftpneuError, ValueError);
    /// A scenario file that cannot be read, or an unknown built-in name (``file``, ``reason``).
    ScenarioFileError(ScenarioError, OSError);
    /// A scenario that is not valid TOML (``file``).
    ScenarioSyntaxError(ScenarioError);
    /// A field the schema does not know (``file``, ``path``).
    UnknownFieldError(ScenarioError, KeyError);
    /// A field of the wrong type, a string where a number belongs, ... (``file``, ``path``, ``expected``, ``found``).
    WrongTypeError(ScenarioError);
    /// A numeric field outside its documented range (``file``, ``path``, ``value``, ``min``, ``max``, ``unit``).
    OutOfRangeError(ScenarioError);
    /// A string field that is not one of its allowed choices (``file``, ``path``, ``value``, ``allowed``).
    UnknownChoiceError(ScenarioError);
    /// Fields that are each valid but contradict each other (``file``, ``fields``).
    InconsistentError(ScenarioError);
    /// A malformed domain-randomisation distribution (``file``, ``path``).
    BadDistributionError(ScenarioError);
    /// An ``include`` that is missing, unreadable or circular (``file``, ``include``).
    IncludeError(ScenarioError);
    /// An action that cannot be applied; the env is unchanged.
    ActionError(SoftpneuError, ValueError);
    /// An action of the wrong shape (``expected``, ``got``: numbers of values).
    ActionShapeError(ActionError);
    /// An action containing NaN or infinity (``index``, ``name``, ``value``).
    ActionNotFiniteError(ActionError);
    /// An action outside the action space (``index``, ``name``, ``value``, ``min``, ``max``, ``unit``).
    ActionOutOfRangeError(ActionError);
    /// A state that does not fit the call (step before reset, a foreign pickled state, ...).
    StateError(SoftpneuError, RuntimeError);
    /// A state made for another model: another robot, chamber count or sensor layout (``reason``).
    StateMismatchError(StateError);
    /// A step before the first reset.
    NotResetError(StateError);
    /// A serialised state that is not a softpneu state of this version (``reason``).
    CorruptStateError(StateError);
    /// The integration produced a non-finite value (``time_s``, ``what``, ``value``); reset the env.
    NumericalError(SoftpneuError, ArithmeticError);
    /// A function argument outside what the function accepts (``function``, ``argument``).
    ArgumentError(SoftpneuError, ValueError);
    /// A numeric argument outside its range (``function``, ``argument``, ``value``, ``min``, ``max``, ``unit``).
    ArgumentOutOfRangeError(ArgumentError);
    /// A name that is not one of the known choices (``function``, ``argument``, ``value``, ``allowed``).
    UnknownArgumentChoiceError(ArgumentError);
    /// Any other invalid argument: a type, a shape, an empty data set, a call out of order
    /// (``function``, ``argument``, ``reason``).
    InvalidArgumentError(ArgumentError);
    /// An output (a table, a figure) that cannot be written (``file``, ``reason``).
    OutputError(SoftpneuError, OSError);
    /// A recorded log that `softpneu.fit` cannot replay (a missing or misnamed column, a NaN,
    /// a time that does not advance by the control period). Attributes: `file`, `column` and
    /// `row` (from 1 after the header; None where they do not apply), `reason`.
    LogError(SoftpneuError, ValueError);
    /// A resource the call needs could not be had: a thread pool, memory (``resource``, ``reason``).
    ResourceError(SoftpneuError, RuntimeError);
    /// A bug in softpneu (a Rust panic caught at the boundary; ``message``). Please report it.
    InternalError(SoftpneuError, RuntimeError);
    /// A policy under evaluation raised, or returned NaN/inf, an out-of-range or wrongly shaped
    /// action (``policy``, ``env_id``, ``episode``, ``seed``, ``step``); the cause is chained.
    PolicyError(SoftpneuError, RuntimeError);
}

/// The classes, created on first use (the module's import) and kept for the process.
static TYPES: PyOnceLock<Vec<Py<PyType>>> = PyOnceLock::new();

/// Creates every class with `type(name, bases, dict)`: pyo3's `create_exception!` takes one
/// base, and the kinds also subclass the builtin they are (`ValueError`, `OSError`, …) so that
/// `except ValueError` keeps working.
fn create(py: Python<'_>) -> PyResult<Vec<Py<PyType>>> {
    let builtins = py.import("builtins")?;
    let mut made: Vec<Py<PyType>> = Vec::with_capacity(CLASSES.len());
    for def in CLASSES {
        let mut bases = Vec::with_capacity(def.bases.len());
        for base in def.bases {
            match CLASSES.iter().position(|c| c.name == *base) {
                Some(i) => bases.push(
                    made.get(i)
                        .ok_or_else(|| internal(py, format!("{} is declared before its base {base}", def.name)))?
                        .bind(py)
                        .clone()
                        .into_any(),
                ),
                None => bases.push(builtins.getattr(*base)?),
            }
        }
        let dict = PyDict::new(py);
        dict.set_item("__module__", MODULE)?;
        // One line per `///` line, without the space each starts with.
        dict.set_item("__doc__", def.doc.lines().map(str::trim).collect::<Vec<_>>().join("\n").trim())?;
        if def.bases.contains(&"KeyError") {
            // KeyError's own __str__ quotes the message (it expects a key); ours is a sentence.
            dict.set_item("__str__", builtins.getattr("BaseException")?.getattr("__str__")?)?;
        }
        let cls = py.get_type::<PyType>().call1((def.name, PyTuple::new(py, bases)?, dict))?;
        made.push(cls.cast_into::<PyType>()?.unbind());
    }
    Ok(made)
}

/// The class object of `class`.
pub fn class<'py>(py: Python<'py>, class: Class) -> PyResult<Bound<'py, PyType>> {
    let types = TYPES.get_or_try_init(py, || create(py))?;
    Ok(types[class as usize].bind(py).clone())
}

/// Adds every class to the extension module (`softpneu.exceptions` re-exports them).
pub fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let types = TYPES.get_or_try_init(m.py(), || create(m.py()))?;
    for (def, cls) in CLASSES.iter().zip(types) {
        m.add(def.name, cls.bind(m.py()))?;
    }
    Ok(())
}

/// The structured fields of an error, set as attributes of the exception.
struct Fields<'py> {
    py: Python<'py>,
    items: Vec<(&'static str, Bound<'py, PyAny>)>,
    failed: Option<PyErr>,
}

impl<'py> Fields<'py> {
    fn new(py: Python<'py>) -> Self {
        Self { py, items: Vec::new(), failed: None }
    }

    fn put<T: IntoPyObject<'py>>(&mut self, key: &'static str, value: T) -> &mut Self {
        match value.into_bound_py_any(self.py) {
            Ok(v) => self.items.push((key, v)),
            Err(e) => self.failed = self.failed.take().or(Some(e)),
        }
        self
    }
}

/// An instance of `class` with message `msg` and `fields` as attributes, as a `PyErr`; if even
/// that fails (it should not), the failure itself is returned so that nothing is swallowed.
fn raise(py: Python<'_>, cls: Class, msg: &str, fields: Fields<'_>) -> PyErr {
    let build = || -> PyResult<PyErr> {
        if let Some(e) = fields.failed {
            return Err(e);
        }
        let exc = class(py, cls)?.call1((msg,))?;
        for (k, v) in fields.items {
            exc.setattr(k, v)?;
        }
        Ok(PyErr::from_value(exc))
    };
    build().unwrap_or_else(|e| e)
}

/// An instance of `class` with message `msg` and no fields (for errors the Python side finds).
pub fn new_err(py: Python<'_>, cls: Class, msg: &str) -> PyErr {
    raise(py, cls, msg, Fields::new(py))
}

/// An `InternalError` (a bug) with `message`.
pub fn internal(py: Python<'_>, message: impl Into<String>) -> PyErr {
    to_py(py, Error::Internal { message: message.into() })
}

/// A batch's action error as the error of its env: the env as the `env` field (None outside a
/// batch), the error itself for the class and the other fields.
fn in_env(a: ActionError, f: &mut Fields<'_>) -> ActionError {
    let (env, a) = a.into_innermost();
    f.put("env", env);
    a
}

/// The Python exception of a Rust error: its variant's class, its message, its fields as
/// attributes. [`Error::Interrupted`] is a `KeyboardInterrupt`: that is what stopped it.
pub fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let msg = e.to_string();
    let mut f = Fields::new(py);
    let cls = match e {
        Error::Scenario(s) => match s {
            ScenarioError::File { file, reason } => {
                f.put("file", file).put("reason", reason);
                Class::ScenarioFileError
            }
            ScenarioError::Syntax { file, .. } => {
                f.put("file", file);
                Class::ScenarioSyntaxError
            }
            ScenarioError::UnknownField { file, path, .. } => {
                f.put("file", file).put("path", path);
                Class::UnknownFieldError
            }
            ScenarioError::WrongType { file, path, expected, found } => {
                f.put("file", file).put("path", path).put("expected", expected).put("found", found);
                Class::WrongTypeError
            }
            ScenarioError::OutOfRange { file, path, value, min, max, unit } => {
                f.put("file", file).put("path", path).put("value", value).put("min", min).put("max", max).put("unit", unit);
                Class::OutOfRangeError
            }
            ScenarioError::UnknownVariant { file, path, value, allowed } => {
                f.put("file", file).put("path", path).put("value", value).put("allowed", allowed);
                Class::UnknownChoiceError
            }
            ScenarioError::Inconsistent { file, fields, .. } => {
                f.put("file", file).put("fields", fields);
                Class::InconsistentError
            }
            ScenarioError::BadDistribution { file, path, .. } => {
                f.put("file", file).put("path", path);
                Class::BadDistributionError
            }
            ScenarioError::Include { file, include, .. } => {
                f.put("file", file).put("include", include);
                Class::IncludeError
            }
            _ => Class::ScenarioError,
        },
        Error::Action(a) => match in_env(a, &mut f) {
            ActionError::Shape { expected, got, .. } => {
                f.put("expected", expected).put("got", got);
                Class::ActionShapeError
            }
            ActionError::NotFinite { index, name, value } => {
                f.put("index", index).put("name", name).put("value", value);
                Class::ActionNotFiniteError
            }
            ActionError::OutOfRange { index, name, value, min, max, unit } => {
                f.put("index", index).put("name", name).put("value", value).put("min", min).put("max", max).put("unit", unit);
                Class::ActionOutOfRangeError
            }
            _ => Class::ActionError,
        },
        Error::State(s) => match s {
            StateError::Mismatch { reason } => {
                f.put("reason", reason);
                Class::StateMismatchError
            }
            StateError::NotReset => Class::NotResetError,
            StateError::Corrupt { reason } => {
                f.put("reason", reason);
                Class::CorruptStateError
            }
            _ => Class::StateError,
        },
        Error::Numerical(n) => {
            if let NumericalError::NonFinite { time_s, what, value } | NumericalError::Unphysical { time_s, what, value } = n {
                f.put("time_s", time_s).put("what", what).put("value", value);
            }
            Class::NumericalError
        }
        Error::Argument(a) => match a {
            ArgumentError::OutOfRange { function, argument, value, min, max, unit } => {
                f.put("function", function).put("argument", argument).put("value", value).put("min", min).put("max", max).put("unit", unit);
                Class::ArgumentOutOfRangeError
            }
            ArgumentError::UnknownChoice { function, argument, value, allowed } => {
                f.put("function", function).put("argument", argument).put("value", value).put("allowed", allowed);
                Class::UnknownArgumentChoiceError
            }
            ArgumentError::Invalid { function, argument, reason } => {
                f.put("function", function).put("argument", argument).put("reason", reason);
                Class::InvalidArgumentError
            }
            _ => Class::ArgumentError,
        },
        Error::Output(o) => {
            if let OutputError::Write { file, reason } = o {
                f.put("file", file).put("reason", reason);
            }
            Class::OutputError
        }
        Error::Log(l) => {
            let (file, column, row, reason) = match l {
                LogError::Read { file, reason } => (file, None, None, reason),
                LogError::MissingColumn { file, column, reason, .. } => (file, Some(column), None, reason),
                LogError::BadValue { file, column, row, reason } => (file, Some(column), Some(row), reason),
                LogError::Time { file, row, reason } => (file, Some("time_s".to_string()), Some(row), reason),
                _ => return new_err(py, Class::LogError, &msg),
            };
            f.put("file", file).put("column", column).put("row", row).put("reason", reason);
            Class::LogError
        }
        Error::Interrupted { .. } => return PyKeyboardInterrupt::new_err(msg),
        Error::Resource { resource, reason } => {
            f.put("resource", resource).put("reason", reason);
            Class::ResourceError
        }
        Error::Internal { message } => {
            f.put("message", message);
            Class::InternalError
        }
        _ => Class::SoftpneuError,
    };
    raise(py, cls, &msg, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_base_is_a_builtin_or_declared_before_its_subclass() {
        for (i, def) in CLASSES.iter().enumerate() {
            for base in def.bases {
                if let Some(j) = CLASSES.iter().position(|c| c.name == *base) {
                    assert!(j < i, "{} before its base {base}", def.name);
                }
            }
        }
        assert_eq!(CLASSES[Class::PolicyError as usize].name, "PolicyError");
        assert_eq!(CLASSES.len(), Class::PolicyError as usize + 1);
    }
}
