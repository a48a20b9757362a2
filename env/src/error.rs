//! The error taxonomy of softpneu: one enum per kind of failure, every variant with the fields a
//! caller needs to act on it (the file, the dotted field path, the value, the allowed range).
//!
//! [`Error`] nests the kinds as polars does: a caller matches on the kind
//! (`Error::Scenario(_)`) or on the exact case (`Error::Scenario(ScenarioError::OutOfRange { .. })`),
//! and the Python bindings map each variant to its own exception class, subclassing its kind.

/// Everything that can go wrong in softpneu, by kind.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A scenario (file, overrides, built-in name) that cannot be used.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An action that cannot be applied; the state is left untouched.
    #[error(transparent)]
    Action(#[from] ActionError),
    /// A state that does not fit the model or the call (foreign, tampered, not reset).
    #[error(transparent)]
    State(#[from] StateError),
    /// The integration produced a non-finite value.
    #[error(transparent)]
    Numerical(#[from] NumericalError),
    /// A function argument outside what the function accepts.
    #[error(transparent)]
    Argument(#[from] ArgumentError),
    /// An output (a trace, a table, a figure) that could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A recorded log (a rig's or a trace) that cannot be replayed: it names the file, the
    /// column and the row (`softpneu fit`, docs/fitting.md).
    #[error(transparent)]
    Log(#[from] LogError),
    /// A long call stopped on request (Ctrl-C); whatever it was stepping stays usable.
    #[error("interrupted during {during}")]
    Interrupted {
        /// What was running (`"evaluation"`, `"collection"`, …).
        during: String,
    },
    /// A resource the call needs could not be had (a thread pool, memory).
    #[error("{resource}: {reason}")]
    Resource {
        /// The resource (`"thread pool"`, …).
        resource: String,
        /// Why it failed.
        reason: String,
    },
    /// A bug: a panic caught at a boundary. Please report it.
    #[error("internal error (please report): {message}")]
    Internal {
        /// The panic message.
        message: String,
    },
}

/// A scenario that cannot be read or validated. `file` is the file that set the field (or
/// `<overrides>` for dotted overrides, `builtin:NAME` for shipped scenarios).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// A scenario file that could not be read, or an unknown built-in name.
    #[error("{file}: {reason}")]
    File {
        /// The file that could not be read (an include too), or the built-in name asked for.
        file: String,
        /// Why.
        reason: String,
    },
    /// A scenario file that is not valid TOML.
    #[error("{file}: TOML syntax error: {message}")]
    Syntax {
        /// The file with the error (an include too; `<overrides>` for a malformed dotted override).
        file: String,
        /// The TOML parser's message.
        message: String,
    },
    /// A field that the schema does not know.
    #[error("{file}: unknown field `{}`; {hint}", Clip(.path))]
    UnknownField {
        /// The file that set the field (`<overrides>` for a dotted override, `builtin:NAME` for a shipped scenario).
        file: String,
        /// The field's dotted path.
        path: String,
        /// A suggestion: the nearest known field, or the fields known here.
        hint: String,
    },
    /// A field whose TOML type is wrong (a string where a number belongs, …).
    #[error("{file}: field `{}` is {found}, expected {expected}", Clip(.path))]
    WrongType {
        /// The file that set the field (`<overrides>` for a dotted override, `builtin:NAME` for a shipped scenario).
        file: String,
        /// The field's dotted path.
        path: String,
        /// What the field takes (a TOML type, one of a list, an array index, …).
        expected: String,
        /// What was given (its TOML type, with its value where it is short).
        found: String,
    },
    /// A numeric field outside its documented range.
    #[error("{file}: field `{}` = {} outside {}..={} {unit}", Clip(.path), Num(*.value), Num(*.min), Num(*.max))]
    OutOfRange {
        /// The file that set the field (`<overrides>` for a dotted override, `builtin:NAME` for a shipped scenario).
        file: String,
        /// The field's dotted path.
        path: String,
        /// The value given.
        value: f64,
        /// The smallest allowed value.
        min: f64,
        /// The largest allowed value.
        max: f64,
        /// The unit of the value and the range (empty if none).
        unit: String,
    },
    /// A string field whose value is not one of the allowed choices.
    #[error("{file}: field `{}` = \"{}\" is not one of {allowed}", Clip(.path), Clip(.value))]
    UnknownVariant {
        /// The file that set the field (`<overrides>` for a dotted override, `builtin:NAME` for a shipped scenario).
        file: String,
        /// The field's dotted path.
        path: String,
        /// The value given.
        value: String,
        /// The allowed choices.
        allowed: String,
    },
    /// Values that are each in range but contradict each other (vacuum above supply, …).
    #[error("{file}: inconsistent fields {fields:?}: {message}")]
    Inconsistent {
        /// The file that set the first field (else the scenario's own) (`<overrides>` for a dotted override, `builtin:NAME` for a shipped scenario).
        file: String,
        /// Every field involved, the one to change first.
        fields: Vec<String>,
        /// Why, with the values.
        message: String,
    },
    /// A domain-randomisation distribution that is malformed or leaves the field's range.
    #[error("{file}: field `{}`: bad distribution: {message}", Clip(.path))]
    BadDistribution {
        /// The file that set the field (`<overrides>` for a dotted override, `builtin:NAME` for a shipped scenario).
        file: String,
        /// The field's dotted path.
        path: String,
        /// Why, with the values.
        message: String,
    },
    /// An `include` that is missing, unreadable, circular, not a regular file, or too deep.
    #[error("{file}: include \"{include}\": {reason}")]
    Include {
        /// The file that holds the `include` (itself an include, or `builtin:NAME`).
        file: String,
        /// The include as written.
        include: String,
        /// Why.
        reason: String,
    },
    /// A scenario beyond what the loader reads: too many or too large files (a limit on the
    /// input, not on the physics; see docs/reliability.md).
    #[error("{file}: {what} exceeds the limit of {limit}")]
    TooLarge {
        /// The file whose reading passed the limit (often an include).
        file: String,
        /// What exceeds the limit (files, bytes, …).
        what: String,
        /// The limit.
        limit: u64,
    },
    /// Several mistakes found in one reading, each reported (a single mistake is reported as
    /// itself, never wrapped).
    #[error("{} mistakes:\n  {}", .errors.len(), list(.errors))]
    Many {
        /// Each mistake, in the order found.
        errors: Vec<ScenarioError>,
    },
}

fn list(errors: &[ScenarioError]) -> String {
    errors.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n  ")
}

/// An action that does not fit the action space.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ActionError {
    /// An action with the wrong number of values (or for the other action interface).
    #[error("action has {got} values, expected {expected} ({layout})")]
    Shape {
        /// The number of values expected (the action's, or a batch buffer's).
        expected: usize,
        /// The number of values given.
        got: usize,
        /// The action's entries, or the buffer's name.
        layout: String,
    },
    /// An action value that is NaN or infinite.
    #[error("action[{index}] ({name}) = {value} is not finite")]
    NotFinite {
        /// The entry's position in the action, from 0.
        index: usize,
        /// The entry's name (`pressure_setpoint_2`, …).
        name: String,
        /// The value given.
        value: f64,
    },
    /// An action value outside the action space.
    #[error("action[{index}] ({name}) = {} outside {}..={} {unit}", Num(*.value), Num(*.min), Num(*.max))]
    OutOfRange {
        /// The entry's position in the action, from 0.
        index: usize,
        /// The entry's name (`pressure_setpoint_2`, …).
        name: String,
        /// The value given.
        value: f64,
        /// The smallest allowed value.
        min: f64,
        /// The largest allowed value.
        max: f64,
        /// The unit of the value and the range (empty if none).
        unit: String,
    },
    /// One env's bad action in a batch of envs (env `env`, counted from 0).
    #[error("env {env}: {error}")]
    InEnv {
        /// The env's index in the batch, from 0.
        env: usize,
        /// The env's own error.
        error: Box<ActionError>,
    },
}

impl ActionError {
    /// The error itself, outside the batch that reported it, and the env it was in.
    pub fn into_innermost(self) -> (Option<usize>, ActionError) {
        match self {
            ActionError::InEnv { env, error } => (Some(env), error.into_innermost().1),
            e => (None, e),
        }
    }
}

/// A state that cannot be used with this model or this call.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StateError {
    /// A state made for another model (another robot, chamber count, sensor layout).
    #[error("state does not match model: {reason}")]
    Mismatch {
        /// Why.
        reason: String,
    },
    /// A step before the first reset.
    #[error("step before reset: call reset first")]
    NotReset,
    /// A serialised state that is not a softpneu state of this version.
    #[error("not a softpneu state: {reason}")]
    Corrupt {
        /// Why.
        reason: String,
    },
}

/// A divergence of the integration, caught at the substep where it happened (before a NaN can
/// reach any later computation). The state it leaves is not usable: reset (or restore a saved
/// state) before stepping again; an env refuses further steps until then.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NumericalError {
    /// A quantity became NaN or infinite (or too large for the float32 observation).
    #[error("numerical failure at t = {time_s} s: {what} = {value}")]
    NonFinite {
        /// The simulated time, s.
        time_s: f64,
        /// The quantity (a chamber's pressure, a coordinate, …).
        what: String,
        /// Its value.
        value: f64,
    },
    /// A quantity left what is physically possible (an absolute pressure at or below zero).
    #[error("numerical failure at t = {time_s} s: {what} = {value} is not physically possible")]
    Unphysical {
        /// The simulated time, s.
        time_s: f64,
        /// The quantity (a chamber's pressure, a coordinate, …).
        what: String,
        /// Its value.
        value: f64,
    },
}

/// An argument of a public function outside what it accepts. `function` names the function
/// (`"evaluate"`, `"InverseModel::fit"`), `argument` the argument.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ArgumentError {
    /// A number outside its range.
    #[error("{function}: `{argument}` = {} outside {}..={} {unit}", Num(*.value), Num(*.min), Num(*.max))]
    OutOfRange {
        /// The function (`"evaluate"`, `"InverseModel::fit"`, …).
        function: String,
        /// The argument.
        argument: String,
        /// The value given.
        value: f64,
        /// The smallest allowed value.
        min: f64,
        /// The largest allowed value.
        max: f64,
        /// The unit of the value and the range (empty if none).
        unit: String,
    },
    /// A name that is not one of the known choices.
    #[error("{function}: `{argument}` = \"{value}\" is not one of {allowed}")]
    UnknownChoice {
        /// The function (`"evaluate"`, `"InverseModel::fit"`, …).
        function: String,
        /// The argument.
        argument: String,
        /// The value given.
        value: String,
        /// The allowed choices.
        allowed: String,
    },
    /// Any other invalid argument (a shape, an empty data set, a call out of order).
    #[error("{function}: `{argument}`: {reason}")]
    Invalid {
        /// The function (`"evaluate"`, `"InverseModel::fit"`, …).
        function: String,
        /// The argument.
        argument: String,
        /// Why.
        reason: String,
    },
}

/// An output that could not be written; earlier results are left as they were.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// Creating, writing or renaming a file failed.
    #[error("{file}: {reason}")]
    Write {
        /// The file being written.
        file: String,
        /// Why.
        reason: String,
    },
}

/// A log that `fit` cannot replay. `row` counts data rows from 1 (the header is line 1, so
/// row `r` is line `r + 1` of a CSV file); row 0 is the whole column (an NPZ array of the
/// wrong type, shape or length).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// A file that could not be read, or is not a log at all (no header, not UTF-8, empty).
    #[error("{file}: {reason}")]
    Read {
        /// The log file.
        file: String,
        /// Why.
        reason: String,
    },
    /// A column the replay needs is not in the header (a missing or misnamed column).
    #[error("{file}: no column `{column}` ({reason}); the header has: {found}")]
    MissingColumn {
        /// The log file.
        file: String,
        /// The column.
        column: String,
        /// Why.
        reason: String,
        /// The header's columns.
        found: String,
    },
    /// A cell that is not a number, is NaN or infinite, or a row with the wrong cell count.
    #[error("{file}: column `{column}`, row {row}: {reason}")]
    BadValue {
        /// The log file.
        file: String,
        /// The column.
        column: String,
        /// The data row, from 1 (0: the whole column).
        row: usize,
        /// Why.
        reason: String,
    },
    /// A time column that does not advance by the scenario's control period (non-monotonic,
    /// a gap, another rate, or a first row that is not one period after the start).
    #[error("{file}: column `time_s`, row {row}: {reason}")]
    Time {
        /// The log file.
        file: String,
        /// The data row, from 1 (0: the whole column).
        row: usize,
        /// Why.
        reason: String,
    },
}

impl ArgumentError {
    /// An [`ArgumentError::Invalid`].
    pub fn invalid(function: &str, argument: &str, reason: impl Into<String>) -> Self {
        Self::Invalid { function: function.into(), argument: argument.into(), reason: reason.into() }
    }

    /// An [`ArgumentError::OutOfRange`].
    pub fn out_of_range(function: &str, argument: &str, value: f64, min: f64, max: f64, unit: &str) -> Self {
        Self::OutOfRange { function: function.into(), argument: argument.into(), value, min, max, unit: unit.into() }
    }
}

impl OutputError {
    /// An [`OutputError::Write`] for `file`.
    pub fn write(file: impl std::fmt::Display, reason: impl std::fmt::Display) -> Self {
        Self::Write { file: file.to_string(), reason: reason.to_string() }
    }
}

/// Result alias used across the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// A long call's way of reporting progress and of being stopped: called now and then with the
/// units of work done since the last call; an `Err` (typically [`Error::Interrupted`]) stops the
/// work at that point and is returned by the call.
pub type Progress<'a> = &'a (dyn Fn(u64) -> Result<()> + Sync);

/// A [`Progress`] that reports nowhere and never stops.
pub fn no_progress(_: u64) -> Result<()> {
    Ok(())
}

/// User text quoted in a message, cut to [`Clip::CHARS`] characters with an ellipsis (the
/// error's field keeps it whole): a 600 KB field name is not echoed.
pub(crate) struct Clip<'a>(pub(crate) &'a str);

impl Clip<'_> {
    /// Most characters quoted.
    pub(crate) const CHARS: usize = 80;
}

impl std::fmt::Display for Clip<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0.char_indices().nth(Self::CHARS) {
            Some((i, _)) => write!(f, "{}…", &self.0[..i]),
            None => f.write_str(self.0),
        }
    }
}

/// A number in an error message: as `{}` writes it, but in exponent form where that would be a
/// long run of zeros (|x| < 10⁻⁴, or ≥ 10¹⁶), so a bound of 1e-300 reads `1e-300`.
struct Num(f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (1e-4..1e16).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bound of 1e-300 printed 300 zeros; ordinary numbers print as before.
    #[test]
    fn tiny_and_huge_bounds_print_in_exponent_form() {
        let e = ArgumentError::out_of_range("LoadEstimator", "g", f64::NAN, 1e-300, 1e300, "m/s²");
        assert_eq!(e.to_string(), "LoadEstimator: `g` = NaN outside 1e-300..=1e300 m/s²");
        let e = ArgumentError::out_of_range("f", "x", -3.0, 0.0, 50.0, "kPa");
        assert_eq!(e.to_string(), "f: `x` = -3 outside 0..=50 kPa");
        assert_eq!(Num(0.0035).to_string(), "0.0035");
        assert_eq!(Num(1e-5).to_string(), "1e-5");
    }
}
