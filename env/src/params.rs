//! Typed parameter tables read from TOML: each field's default, unit, range and doc in one place.
//!
//! A table is declared once with [`crate::param_table!`]; the macro generates the struct, its `Default`
//! (the single source of truth for defaults), the field metadata used for validation and for the
//! generated docs, and a reader that walks a `toml::Value` so that every error names the file,
//! the dotted field path, the value and the allowed range.

use crate::error::ScenarioError;
use crate::error::{Error, Result};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use toml::Value;

/// Metadata of one field of a parameter table.
#[derive(Debug, Clone, Copy)]
pub struct FieldMeta {
    /// Field name as written in TOML (unit-suffixed).
    pub name: &'static str,
    /// The doc comment of the field.
    pub doc: &'static str,
    /// Unit, or "" for dimensionless / non-numeric fields.
    pub unit: &'static str,
    /// Inclusive lower bound of a numeric field.
    pub min: Option<f64>,
    /// Inclusive upper bound of a numeric field.
    pub max: Option<f64>,
}

/// One row of the generated parameter reference (docs and `softpneu params`).
#[derive(Debug, Clone, PartialEq)]
pub struct DocRow {
    /// Dotted path, e.g. `controller.deadzone_kpa`.
    pub path: String,
    /// Default value rendered as TOML.
    pub default: String,
    /// Unit.
    pub unit: String,
    /// Allowed range, rendered, or "".
    pub range: String,
    /// First sentence of the doc comment.
    pub doc: String,
}

/// A domain-randomisation distribution for a numeric field, sampled per episode at reset.
///
/// TOML: `field = { uniform = [lo, hi] }`, `{ log_uniform = [lo, hi] }` or
/// `{ normal = [mean, std] }`. A normal is truncated to the field's valid range by resampling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Distribution {
    /// Uniform on [lo, hi].
    Uniform {
        /// The lower end.
        lo: f64,
        /// The upper end.
        hi: f64,
    },
    /// Log-uniform on [lo, hi] (lo > 0).
    LogUniform {
        /// The lower end.
        lo: f64,
        /// The upper end.
        hi: f64,
    },
    /// Normal, truncated to the field's range.
    Normal {
        /// The mean.
        mean: f64,
        /// The standard deviation (before truncation).
        std: f64,
    },
}

impl Distribution {
    /// The value used when no episode sample is drawn (midpoint, geometric mean, mean).
    pub fn nominal(&self) -> f64 {
        match *self {
            Distribution::Uniform { lo, hi } => 0.5 * (lo + hi),
            Distribution::LogUniform { lo, hi } => (lo * hi).sqrt(),
            Distribution::Normal { mean, .. } => mean,
        }
    }

    /// Draws one value inside [min, max].
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R, min: f64, max: f64) -> f64 {
        match *self {
            Distribution::Uniform { lo, hi } => lo + (hi - lo) * rng.random::<f64>(),
            Distribution::LogUniform { lo, hi } => (lo.ln() + (hi / lo).ln() * rng.random::<f64>()).exp(),
            Distribution::Normal { mean, std } => {
                // Truncation by resampling; the validated mean lies inside the range, so at
                // least ~16 % of draws are accepted even for an enormous std.
                for _ in 0..256 {
                    let z: f64 = StandardNormal.sample(rng);
                    let x = mean + std * z;
                    if (min..=max).contains(&x) {
                        return x;
                    }
                }
                mean
            }
        }
    }
}

/// A randomised field: its dotted path, distribution and the field's valid range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Randomized {
    /// Dotted path of the field.
    pub path: String,
    /// Distribution sampled at each reset.
    pub dist: Distribution,
    /// Field's lower bound.
    pub min: f64,
    /// Field's upper bound.
    pub max: f64,
}

/// Reading context: where each value came from, and the randomised fields found so far.
#[derive(Debug, Default)]
pub struct Ctx {
    /// Dotted leaf path → file that set it (after include merging and overrides).
    pub provenance: HashMap<String, String>,
    /// File name used where no provenance is known.
    pub default_file: String,
    /// Randomised fields collected while reading.
    pub randomized: Vec<Randomized>,
    /// Mistakes found so far: reading goes on past a bad field so that one pass reports every
    /// mistake of a file (up to [`MAX_REPORTED_ERRORS`]).
    pub errors: Vec<ScenarioError>,
}

/// The most mistakes one reading collects; a file with more stops at this many (each named).
pub const MAX_REPORTED_ERRORS: usize = 100;

/// The file that set `path` in `provenance`, or that of its nearest enclosing table, else `default`.
pub fn provenance_of(provenance: &HashMap<String, String>, default: &str, path: &str) -> String {
    let mut p = path;
    loop {
        if let Some(f) = provenance.get(p) {
            return f.clone();
        }
        match p.rfind('.') {
            Some(i) => p = &p[..i],
            None => return default.to_string(),
        }
    }
}

impl Ctx {
    /// The file that set `path` (or the nearest enclosing table).
    pub fn file(&self, path: &str) -> String {
        provenance_of(&self.provenance, &self.default_file, path)
    }

    /// Records a mistake and lets reading go on; errors that are not about the scenario's
    /// content pass through.
    fn collect(&mut self, e: Error) -> Result<()> {
        match e {
            Error::Scenario(se) => {
                if self.errors.len() < MAX_REPORTED_ERRORS {
                    self.errors.push(se);
                }
                Ok(())
            }
            other => Err(other),
        }
    }

    /// The mistakes collected, as one error: the mistake itself when there is one,
    /// [`ScenarioError::Many`] when there are several.
    pub fn take_errors(&mut self) -> Result<()> {
        match self.errors.len() {
            0 => Ok(()),
            1 => Err(Error::Scenario(self.errors.remove(0))),
            _ => Err(Error::Scenario(ScenarioError::Many { errors: std::mem::take(&mut self.errors) })),
        }
    }

    fn unknown_field(&self, path: &str, fields: &[FieldMeta]) -> Error {
        let key = path.rsplit('.').next().unwrap_or(path);
        let best = fields.iter().map(|m| (edit_distance(key, m.name), m.name)).min();
        let names: Vec<&str> = fields.iter().map(|m| m.name).collect();
        let hint = match best {
            Some((d, name)) if d <= 3 => format!("did you mean `{name}`?"),
            _ => format!("known fields here: {}", names.join(", ")),
        };
        Error::Scenario(ScenarioError::UnknownField { file: self.file(path), path: path.to_string(), hint })
    }

    fn wrong_type(&self, path: &str, expected: &str, found: &Value) -> Error {
        Error::Scenario(ScenarioError::WrongType {
            file: self.file(path),
            path: path.to_string(),
            expected: expected.to_string(),
            found: describe_value(found),
        })
    }
}

fn describe_value(v: &Value) -> String {
    let s = v.to_string();
    // Truncate on a character boundary (a value may be any Unicode text).
    let s = if s.chars().count() > 40 { format!("{}…", s.chars().take(40).collect::<String>()) } else { s };
    format!("{} {}", v.type_str(), s)
}

/// Levenshtein distance, for "did you mean" hints.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Joins a dotted path.
pub fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn check_range(v: f64, meta: &FieldMeta, ctx: &Ctx, path: &str) -> Result<()> {
    let (min, max) = (meta.min.unwrap_or(f64::NEG_INFINITY), meta.max.unwrap_or(f64::INFINITY));
    if !v.is_finite() || v < min || v > max {
        return Err(Error::Scenario(ScenarioError::OutOfRange {
            file: ctx.file(path),
            path: path.to_string(),
            value: v,
            min,
            max,
            unit: meta.unit.to_string(),
        }));
    }
    Ok(())
}

/// A value that can be read from TOML into a parameter table field.
pub trait TomlField {
    /// Reads `v` (already merged from includes and overrides) into `self`.
    fn read(&mut self, v: &Value, meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<()>;
    /// Renders `self` as TOML.
    fn write(&self) -> Value;
    /// The `f64` at a dotted sub-path, for overrides and domain randomisation.
    fn f64_at(&mut self, _rest: &[&str]) -> Option<&mut f64> {
        None
    }
    /// Appends this field's rows to the parameter reference.
    fn doc_rows(&self, meta: &FieldMeta, path: &str, out: &mut Vec<DocRow>) {
        let range = match (meta.min, meta.max) {
            (Some(a), Some(b)) => format!("{a} … {b}"),
            (Some(a), None) => format!("≥ {a}"),
            (None, Some(b)) => format!("≤ {b}"),
            (None, None) => String::new(),
        };
        out.push(DocRow {
            path: path.to_string(),
            default: self.write().to_string(),
            unit: meta.unit.to_string(),
            range,
            doc: first_sentence(meta.doc),
        });
    }
}

/// Words that end in a full stop without ending the sentence ("Eq. 1", "Fig. 4", "e.g. the").
const ABBREVIATIONS: [&str; 10] = ["Eq", "Eqs", "Fig", "Figs", "e.g", "i.e", "cf", "vs", "approx", "resp"];

/// The first sentence of a doc comment, without its full stop: up to the first ". " that follows
/// a word other than an abbreviation and precedes a capital letter, so "area A in Eq. 1" stays
/// whole; the whole comment when it is one sentence.
fn first_sentence(doc: &str) -> String {
    let doc = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut from = 0;
    while let Some(k) = doc[from..].find(". ").map(|k| from + k) {
        let word = doc[..k].rsplit([' ', '(']).next().unwrap_or("");
        let next_is_capital = doc[k + 2..].chars().next().is_some_and(char::is_uppercase);
        // A citation inside brackets ("(… et al. 2004, J. Fluids Eng. 126)") ends no sentence.
        let in_brackets = doc[..k].matches('(').count() > doc[..k].matches(')').count();
        if next_is_capital && !in_brackets && !ABBREVIATIONS.contains(&word) {
            return doc[..k].to_string();
        }
        from = k + 2;
    }
    doc.trim_end_matches('.').to_string()
}

fn parse_pair(v: &Value) -> Option<(f64, f64)> {
    let a = v.as_array()?;
    if a.len() != 2 {
        return None;
    }
    let num = |x: &Value| x.as_float().or_else(|| x.as_integer().map(|i| i as f64));
    Some((num(&a[0])?, num(&a[1])?))
}

fn read_distribution(t: &toml::Table, meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<f64> {
    let bad = |msg: String| Error::Scenario(ScenarioError::BadDistribution { file: ctx.file(path), path: path.into(), message: msg });
    if t.len() != 1 {
        return Err(bad("expected exactly one of `uniform`, `log_uniform`, `normal`".into()));
    }
    let (kind, args) = t.iter().next().expect("one entry");
    let (a, b) = parse_pair(args).ok_or_else(|| bad(format!("`{kind}` takes two numbers [a, b], got {args}")))?;
    let (min, max) = (meta.min.unwrap_or(f64::NEG_INFINITY), meta.max.unwrap_or(f64::INFINITY));
    let inside = |x: f64| x.is_finite() && x >= min && x <= max;
    let dist = match kind.as_str() {
        "uniform" | "log_uniform" => {
            if a >= b || !inside(a) || !inside(b) {
                return Err(bad(format!("bounds [{a}, {b}] must satisfy lo < hi within the field's range {min}..={max}")));
            }
            if kind == "uniform" {
                Distribution::Uniform { lo: a, hi: b }
            } else if a <= 0.0 {
                return Err(bad(format!("log_uniform needs lo > 0, got {a}")));
            } else {
                Distribution::LogUniform { lo: a, hi: b }
            }
        }
        "normal" => {
            if !(inside(a) && b > 0.0 && b.is_finite()) {
                return Err(bad(format!("normal [mean, std] needs a mean within {min}..={max} and std > 0, got [{a}, {b}]")));
            }
            Distribution::Normal { mean: a, std: b }
        }
        other => return Err(bad(format!("unknown distribution `{other}`; use uniform, log_uniform or normal"))),
    };
    ctx.randomized.retain(|r| r.path != path);
    ctx.randomized.push(Randomized { path: path.to_string(), dist, min, max });
    Ok(dist.nominal())
}

impl TomlField for f64 {
    fn read(&mut self, v: &Value, meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<()> {
        let x = match v {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            Value::Table(t) => read_distribution(t, meta, ctx, path)?,
            other => return Err(ctx.wrong_type(path, "a number (or a distribution table)", other)),
        };
        check_range(x, meta, ctx, path)?;
        if !matches!(v, Value::Table(_)) {
            // A later plain value replaces an earlier randomisation of the same field.
            ctx.randomized.retain(|r| r.path != path);
        }
        *self = x;
        Ok(())
    }
    fn write(&self) -> Value {
        Value::Float(*self)
    }
    fn f64_at(&mut self, rest: &[&str]) -> Option<&mut f64> {
        rest.is_empty().then_some(self)
    }
}

macro_rules! int_field {
    ($($t:ty),*) => {$(
        impl TomlField for $t {
            fn read(&mut self, v: &Value, meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<()> {
                let i = v.as_integer().ok_or_else(|| ctx.wrong_type(path, "an integer", v))?;
                check_range(i as f64, meta, ctx, path)?;
                *self = <$t>::try_from(i).map_err(|_| Error::Scenario(ScenarioError::OutOfRange {
                    file: ctx.file(path), path: path.into(), value: i as f64,
                    min: <$t>::MIN as f64, max: <$t>::MAX as f64, unit: meta.unit.into(),
                }))?;
                Ok(())
            }
            fn write(&self) -> Value {
                Value::Integer(*self as i64)
            }
        }
    )*};
}
int_field!(u32, u64, usize);

impl TomlField for bool {
    fn read(&mut self, v: &Value, _meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<()> {
        *self = v.as_bool().ok_or_else(|| ctx.wrong_type(path, "a boolean", v))?;
        Ok(())
    }
    fn write(&self) -> Value {
        Value::Boolean(*self)
    }
}

impl TomlField for String {
    fn read(&mut self, v: &Value, _meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<()> {
        *self = v.as_str().ok_or_else(|| ctx.wrong_type(path, "a string", v))?.to_string();
        Ok(())
    }
    fn write(&self) -> Value {
        Value::String(self.clone())
    }
}

/// A list of numbers (e.g. one value per chamber); each element obeys the field's range and may
/// itself be a distribution.
impl TomlField for Vec<f64> {
    fn read(&mut self, v: &Value, meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<()> {
        let a = v.as_array().ok_or_else(|| ctx.wrong_type(path, "an array of numbers", v))?;
        let mut out = vec![0.0; a.len()];
        for (i, (x, e)) in out.iter_mut().zip(a).enumerate() {
            x.read(e, meta, ctx, &join(path, &i.to_string()))?;
        }
        *self = out;
        Ok(())
    }
    fn write(&self) -> Value {
        Value::Array(self.iter().map(|x| Value::Float(*x)).collect())
    }
    fn f64_at(&mut self, rest: &[&str]) -> Option<&mut f64> {
        let (first, tail) = rest.split_first()?;
        self.get_mut(first.parse::<usize>().ok()?)?.f64_at(tail)
    }
}

/// A nested table type, usable inside arrays of tables.
pub trait ParamTable: TomlField + Default + Clone {
    /// Field metadata.
    fn fields() -> &'static [FieldMeta];
}

/// An array of tables (`[[demo.steps]]`); each element starts from the element type's default.
impl<T: ParamTable> TomlField for Vec<T> {
    fn read(&mut self, v: &Value, meta: &FieldMeta, ctx: &mut Ctx, path: &str) -> Result<()> {
        let a = v.as_array().ok_or_else(|| ctx.wrong_type(path, "an array of tables", v))?;
        let mut out = Vec::with_capacity(a.len());
        for (i, e) in a.iter().enumerate() {
            let mut item = T::default();
            item.read(e, meta, ctx, &join(path, &i.to_string()))?;
            out.push(item);
        }
        *self = out;
        Ok(())
    }
    fn write(&self) -> Value {
        Value::Array(self.iter().map(|x| x.write()).collect())
    }
    fn f64_at(&mut self, rest: &[&str]) -> Option<&mut f64> {
        let (first, tail) = rest.split_first()?;
        self.get_mut(first.parse::<usize>().ok()?)?.f64_at(tail)
    }
    /// The array's own row (its default, usually empty), then one row per field of an element,
    /// at `path[].field` with the element type's defaults.
    fn doc_rows(&self, meta: &FieldMeta, path: &str, out: &mut Vec<DocRow>) {
        out.push(DocRow {
            path: path.to_string(),
            default: self.write().to_string(),
            unit: meta.unit.to_string(),
            range: String::new(),
            doc: first_sentence(meta.doc),
        });
        T::default().doc_rows(meta, &format!("{path}[]"), out);
    }
}

/// Reads a table's entries, dispatching to the named fields.
#[doc(hidden)]
pub fn read_table(
    v: &Value,
    ctx: &mut Ctx,
    path: &str,
    fields: &[FieldMeta],
    mut one: impl FnMut(usize, &Value, &mut Ctx, &str) -> Result<()>,
) -> Result<()> {
    let t = v.as_table().ok_or_else(|| ctx.wrong_type(path, "a table", v))?;
    for (key, val) in t {
        let sub = join(path, key);
        let read = match fields.iter().position(|m| m.name == key) {
            Some(i) => one(i, val, ctx, &sub),
            None => Err(ctx.unknown_field(&sub, fields)),
        };
        if let Err(e) = read {
            ctx.collect(e)?;
        }
    }
    Ok(())
}

/// Declares a parameter table: a struct whose every field has a doc, a default, and optionally a
/// range and a unit. See the module docs.
#[macro_export]
macro_rules! param_table {
    (
        $(#[$smeta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr
                    $(, range = [$min:expr, $max:expr])?
                    $(, unit = $unit:literal)?
                ;
            )*
        }
    ) => {
        $(#[$smeta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        $vis struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }
        impl Default for $name {
            fn default() -> Self {
                Self { $( $field: $default, )* }
            }
        }
        impl $name {
            /// Field metadata: names, docs, units and ranges.
            pub const FIELDS: &'static [$crate::params::FieldMeta] = &[
                $( $crate::params::FieldMeta {
                    name: stringify!($field),
                    doc: concat!($($doc, " "),+),
                    unit: $crate::param_table!(@unit $($unit)?),
                    min: $crate::param_table!(@opt $($min)?),
                    max: $crate::param_table!(@opt $($max)?),
                }, )*
            ];
        }
        impl $crate::params::ParamTable for $name {
            fn fields() -> &'static [$crate::params::FieldMeta] {
                Self::FIELDS
            }
        }
        impl $crate::params::TomlField for $name {
            fn read(
                &mut self,
                v: &toml::Value,
                _meta: &$crate::params::FieldMeta,
                ctx: &mut $crate::params::Ctx,
                path: &str,
            ) -> $crate::error::Result<()> {
                $crate::params::read_table(v, ctx, path, Self::FIELDS, |i, val, ctx, sub| {
                    let meta = &Self::FIELDS[i];
                    match meta.name {
                        $( stringify!($field) => self.$field.read(val, meta, ctx, sub), )*
                        _ => unreachable!("field list and match arms come from one macro input"),
                    }
                })
            }
            fn write(&self) -> toml::Value {
                let mut t = toml::Table::new();
                $( t.insert(stringify!($field).to_string(), $crate::params::TomlField::write(&self.$field)); )*
                toml::Value::Table(t)
            }
            fn f64_at(&mut self, rest: &[&str]) -> Option<&mut f64> {
                let (first, tail) = rest.split_first()?;
                match *first {
                    $( stringify!($field) => self.$field.f64_at(tail), )*
                    _ => None,
                }
            }
            fn doc_rows(&self, _meta: &$crate::params::FieldMeta, path: &str, out: &mut Vec<$crate::params::DocRow>) {
                for meta in Self::FIELDS {
                    let sub = $crate::params::join(path, meta.name);
                    match meta.name {
                        $( stringify!($field) => self.$field.doc_rows(meta, &sub, out), )*
                        _ => unreachable!(),
                    }
                }
            }
        }
    };
    (@unit) => { "" };
    (@unit $u:literal) => { $u };
    (@opt) => { None };
    (@opt $e:expr) => { Some($e as f64) };
}

/// Declares a string-valued choice field (`mode = "pressure"`).
#[macro_export]
macro_rules! param_enum {
    (
        $(#[$emeta:meta])*
        $vis:vis enum $name:ident { $( $(#[doc = $doc:literal])* $variant:ident = $text:literal ),+ $(,)? }
    ) => {
        $(#[$emeta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        $vis enum $name { $( $(#[doc = $doc])* $variant ),+ }
        impl $name {
            /// The TOML spellings, in declaration order.
            pub const CHOICES: &'static [&'static str] = &[$($text),+];
            /// The TOML spelling of this choice.
            pub fn as_str(&self) -> &'static str {
                match self { $( $name::$variant => $text ),+ }
            }
            /// Parses a TOML spelling.
            pub fn parse(s: &str) -> Option<Self> {
                match s { $( $text => Some($name::$variant), )+ _ => None }
            }
        }
        impl $crate::params::TomlField for $name {
            fn read(&mut self, v: &toml::Value, _m: &$crate::params::FieldMeta, ctx: &mut $crate::params::Ctx, path: &str) -> $crate::error::Result<()> {
                let s = match v.as_str() {
                    Some(s) => s,
                    None => return Err($crate::error::Error::Scenario($crate::error::ScenarioError::WrongType {
                        file: ctx.file(path), path: path.into(),
                        expected: format!("one of {:?}", Self::CHOICES), found: v.type_str().into(),
                    })),
                };
                *self = Self::parse(s).ok_or_else(|| $crate::error::Error::Scenario($crate::error::ScenarioError::UnknownVariant {
                    file: ctx.file(path), path: path.into(), value: s.into(),
                    allowed: format!("{:?}", Self::CHOICES),
                }))?;
                Ok(())
            }
            fn write(&self) -> toml::Value {
                toml::Value::String(self.as_str().to_string())
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_counts_edits() {
        assert_eq!(edit_distance("deadzone_kpa", "deadzone_kpa"), 0);
        assert_eq!(edit_distance("deadzon_kpa", "deadzone_kpa"), 1);
        assert_eq!(edit_distance("abc", "xyz"), 3);
    }

    #[test]
    fn first_sentence_keeps_equation_and_figure_numbers() {
        assert_eq!(first_sentence("Bellows effective area A in Eq. 1."), "Bellows effective area A in Eq. 1");
        assert_eq!(first_sentence("Within ε (paper Fig. 4). More detail."), "Within ε (paper Fig. 4)");
        assert_eq!(first_sentence("A gain, e.g. the P term. Second."), "A gain, e.g. the P term");
        assert_eq!(first_sentence("Split over\n   two lines. Then more."), "Split over two lines");
        assert_eq!(
            first_sentence("Cooling (Kawashima et al. 2004, J. Fluids Eng. 126). More."),
            "Cooling (Kawashima et al. 2004, J. Fluids Eng. 126)"
        );
    }

    #[test]
    fn normal_is_truncated_to_range() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let d = Distribution::Normal { mean: 0.5, std: 10.0 };
        for _ in 0..1000 {
            let x = d.sample(&mut rng, 0.0, 1.0);
            assert!((0.0..=1.0).contains(&x));
        }
    }
}
