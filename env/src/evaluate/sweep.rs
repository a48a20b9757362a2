//! Sweeps: a grid of scenario overrides (each swept field with its values, as `--set` takes
//! them) × policies × envs, every grid point evaluated on the same episodes. The grid's
//! expansion and the results' rows live here; their tables and figures in
//! `softpneu_output::sweep`. The CLI (`softpneu sweep`) and Python (`softpneu.sweep`, also on
//! Ray) both expand grids and assemble rows through this module, so their tables agree.

use super::results::Evaluated;
use crate::error::{ArgumentError, Error, Result};
use crate::scenario::parse_overrides;

/// The most grid points one sweep runs (each point runs every policy on every env).
pub const MAX_POINTS: usize = 10_000;

/// One swept field: a scenario field path and the values it takes, each a TOML literal (`0.5`,
/// `"pwm"`, `[1, 2]`) or bare text, as in `--set field=value`.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The field path (`task.payload_kg`).
    pub field: String,
    /// Its values, in order.
    pub values: Vec<String>,
}

/// A grid: every combination of its axes' values, the first axis varying slowest.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Grid {
    /// The swept fields.
    pub axes: Vec<Axis>,
}

/// One grid point: (field, value) per axis, in axis order.
pub type Point = Vec<(String, String)>;

fn invalid(function: &str, reason: String) -> Error {
    Error::Argument(ArgumentError::invalid(function, "grid", reason))
}

/// Splits `v1,v2,…` at the commas outside brackets, braces and quotes (`[1, 2],[3, 4]` is two
/// values).
fn split_values(s: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None::<char>);
    for c in s.chars() {
        match (quote, c) {
            (Some(q), _) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(std::mem::take(&mut cur).trim().to_string());
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out
}

/// A grid value as the TOML value an override would give it (None: a bare word, a string).
fn toml_value(v: &str) -> Option<toml::Value> {
    toml::from_str::<toml::Table>(&format!("v = {v}")).ok().filter(|t| t.len() == 1).and_then(|mut t| t.remove("v"))
}

impl Grid {
    /// A grid of `axes`, checked: at least one axis, each field once and well formed, each with
    /// at least one value, at most [`MAX_POINTS`] points. An [`ArgumentError::Invalid`] on
    /// `grid` of `function` says what is wrong; whether the fields exist and the values are in
    /// range is the scenario's to say ([`Grid::check`]).
    pub fn new(function: &str, axes: Vec<Axis>) -> Result<Self> {
        if axes.is_empty() {
            return Err(invalid(function, "no swept fields: give at least one field and its values".into()));
        }
        let mut points: usize = 1;
        for (k, a) in axes.iter().enumerate() {
            let ok = !a.field.is_empty() && a.field.split('.').all(|p| !p.is_empty() && !p.contains(['=', ' ']));
            if !ok {
                return Err(invalid(function, format!("`{}` is not a field path (like task.payload_kg)", a.field)));
            }
            if axes[..k].iter().any(|b| b.field == a.field) {
                return Err(invalid(function, format!("field `{}` is swept twice: give each field once", a.field)));
            }
            if a.values.is_empty() || a.values.iter().any(|v| v.trim().is_empty()) {
                return Err(invalid(function, format!("field `{}` has an empty value list or an empty value", a.field)));
            }
            // Equal values, however spelled (`1`, `1.0`; `-0.0`, `0.0`), would be one grid point twice.
            let same = |x: &str, y: &str| match (toml_value(x), toml_value(y)) {
                (Some(a), Some(b)) => {
                    match (a.as_float().or(a.as_integer().map(|i| i as f64)), b.as_float().or(b.as_integer().map(|i| i as f64))) {
                        (Some(p), Some(q)) => p == q,
                        _ => a == b,
                    }
                }
                _ => x.trim() == y.trim(),
            };
            if let Some(v) = a.values.iter().enumerate().find(|(j, v)| a.values[..*j].iter().any(|w| same(w, v))).map(|(_, v)| v) {
                return Err(invalid(function, format!("field `{}` has the value {v} twice: give each value once", a.field)));
            }
            points = points.saturating_mul(a.values.len());
        }
        if points > MAX_POINTS {
            return Err(Error::Argument(ArgumentError::out_of_range(function, "grid", points as f64, 1.0, MAX_POINTS as f64, "points")));
        }
        Ok(Self { axes })
    }

    /// A grid from the command line's `field=v1,v2,…` strings (one per swept field).
    pub fn parse(function: &str, specs: &[String]) -> Result<Self> {
        let axes = specs
            .iter()
            .map(|s| {
                let (field, values) =
                    s.split_once('=').ok_or_else(|| invalid(function, format!("`{s}` is not of the form field.path=v1,v2,…")))?;
                Ok(Axis { field: field.trim().to_string(), values: split_values(values) })
            })
            .collect::<Result<Vec<_>>>()?;
        Self::new(function, axes)
    }

    /// Every point, the first axis varying slowest.
    pub fn points(&self) -> Vec<Point> {
        let mut out: Vec<Point> = vec![Vec::new()];
        for a in &self.axes {
            out = out.iter().flat_map(|p| a.values.iter().map(move |v| [p.clone(), vec![(a.field.clone(), v.clone())]].concat())).collect();
        }
        out
    }

    /// A point as `field=value` overrides (applied after the sweep's own `--set`s).
    pub fn overrides(point: &Point) -> Vec<String> {
        point.iter().map(|(f, v)| format!("{f}={v}")).collect()
    }

    /// Checks every point against a scenario: `load` builds the scenario (or model) from the
    /// point's parsed overrides, and its error (an unknown field, a value out of range, named
    /// by the scenario) is returned for the first point that fails.
    pub fn check(&self, mut load: impl FnMut(&[(String, toml::Value)]) -> Result<()>) -> Result<()> {
        for p in self.points() {
            let ov = parse_overrides(&Self::overrides(&p))?;
            load(&ov)?;
        }
        Ok(())
    }
}

/// One row of a sweep: a grid point and one policy's evaluation on one env there.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// The point.
    pub point: Point,
    /// The evaluation.
    pub result: Evaluated,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(field: &str, values: &[&str]) -> Axis {
        Axis { field: field.into(), values: values.iter().map(|s| s.to_string()).collect() }
    }

    #[test]
    fn points_are_the_product_with_the_first_axis_slowest() {
        let g = Grid::new("sweep", vec![axis("a.x", &["1", "2"]), axis("b.y", &["p", "q", "r"])]).unwrap();
        let p = g.points();
        assert_eq!(p.len(), 6);
        assert_eq!(p[0], vec![("a.x".into(), "1".into()), ("b.y".into(), "p".into())]);
        assert_eq!(p[1][1].1, "q");
        assert_eq!(p[3], vec![("a.x".into(), "2".into()), ("b.y".into(), "p".into())]);
        assert_eq!(Grid::overrides(&p[5]), vec!["a.x=2".to_string(), "b.y=r".to_string()]);
    }

    #[test]
    fn the_command_line_form_splits_at_top_level_commas() {
        let g = Grid::parse("sweep", &["task.x=[1, 2],[3, 4]".into(), "m.mode=\"a,b\",c".into()]).unwrap();
        assert_eq!(g.axes[0].values, vec!["[1, 2]", "[3, 4]"]);
        assert_eq!(g.axes[1].values, vec!["\"a,b\"", "c"]);
    }

    #[test]
    fn bad_grids_are_typed_errors_naming_the_grid() {
        let reason = |r: Result<Grid>| match r {
            Err(Error::Argument(ArgumentError::Invalid { argument, reason, .. })) => {
                assert_eq!(argument, "grid");
                reason
            }
            Err(Error::Argument(ArgumentError::OutOfRange { argument, .. })) => argument,
            other => panic!("{other:?}"),
        };
        assert!(reason(Grid::new("sweep", vec![])).contains("no swept fields"));
        assert!(reason(Grid::new("sweep", vec![axis("a.x", &["1"]), axis("a.x", &["2"])])).contains("twice"));
        assert!(reason(Grid::new("sweep", vec![axis("a.x", &[])])).contains("empty"));
        assert!(reason(Grid::new("sweep", vec![axis("a.x", &["1", "2", "1"])])).contains("twice"));
        assert!(reason(Grid::new("sweep", vec![axis("a..x", &["1"])])).contains("not a field path"));
        assert!(reason(Grid::parse("sweep", &["novalue".into()])).contains("not of the form"));
        let many: Vec<String> = (0..101).map(|k| k.to_string()).collect();
        let big: Vec<&str> = many.iter().map(String::as_str).collect();
        assert_eq!(reason(Grid::new("sweep", vec![axis("a.x", &big), axis("a.y", &big)])), "grid");
    }
}
