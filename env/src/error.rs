//! The one error type of softpneu: every variant carries structured fields naming what was wrong.

/// Everything that can go wrong in softpneu. Each variant maps one to one to a Python exception
/// class; scenario variants name the file, the dotted field path, the value and the allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written (a scenario, an output file).
    #[error("{file}: {reason}")]
    Io { file: String, reason: String },
    /// A scenario file is not valid TOML.
    #[error("{file}: TOML syntax error: {message}")]
    Syntax { file: String, message: String },
    /// A field that the schema does not know.
    #[error("{file}: unknown field `{path}`; {hint}")]
    UnknownField { file: String, path: String, hint: String },
    /// A field whose TOML type is wrong (a string where a number belongs, …).
    #[error("{file}: field `{path}` is {found}, expected {expected}")]
    WrongType { file: String, path: String, expected: String, found: String },
    /// A numeric field outside its documented range.
    #[error("{file}: field `{path}` = {value} outside {min}..={max} {unit}")]
    OutOfRange { file: String, path: String, value: f64, min: f64, max: f64, unit: String },
    /// A string field whose value is not one of the allowed choices.
    #[error("{file}: field `{path}` = \"{value}\" is not one of {allowed}")]
    UnknownVariant { file: String, path: String, value: String, allowed: String },
    /// Values that are each in range but contradict each other (vacuum above supply, …).
    #[error("{file}: inconsistent fields {fields:?}: {message}")]
    Inconsistent { file: String, fields: Vec<String>, message: String },
    /// A domain-randomisation distribution that is malformed or leaves the field's range.
    #[error("{file}: field `{path}`: bad distribution: {message}")]
    BadDistribution { file: String, path: String, message: String },
    /// An `include` that is missing, unreadable or circular.
    #[error("{file}: include \"{include}\": {reason}")]
    Include { file: String, include: String, reason: String },
    /// An action with the wrong number of values.
    #[error("action has {got} values, expected {expected} ({layout})")]
    ActionShape { expected: usize, got: usize, layout: String },
    /// An action value that is NaN or infinite.
    #[error("action[{index}] ({name}) = {value} is not finite")]
    ActionNotFinite { index: usize, name: String, value: f64 },
    /// An action value outside the action space.
    #[error("action[{index}] ({name}) = {value} outside {min}..={max} {unit}")]
    ActionOutOfRange { index: usize, name: String, value: f64, min: f64, max: f64, unit: String },
    /// A state that does not belong to the model it is stepped with.
    #[error("state does not match model: {reason}")]
    StateMismatch { reason: String },
    /// The integration produced a non-finite value; the state is left as it was before the step.
    #[error("numerical failure at t = {time_s} s: {what} = {value}")]
    NumericalFailure { time_s: f64, what: String, value: f64 },
}

/// Result alias used across the crate.
pub type Result<T> = std::result::Result<T, Error>;
