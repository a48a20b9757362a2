//! Box spaces, and what a valid action is: the one check of an action against its space and the
//! one map of normalised actions onto it, used by every caller (`sim::step`, the env, the batch,
//! the evaluation, the fit and the Python bindings), once per step. The task's space
//! ([`crate::task::Task::action_space`]) is the model's with a mass estimate added for Estimate
//! tasks.

use crate::error::ActionError;
use crate::physics::pneumatics::MAX_CHAMBERS;

/// The most values an action has: an inlet and an outlet duty per chamber, and a mass estimate.
pub const MAX_ACTION_LEN: usize = 2 * MAX_CHAMBERS + 1;

/// The units an action's values come in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionUnits {
    /// The action space's own units: setpoints in kPa gauge, duties in 0..=1, a mass in kg.
    #[default]
    Physical,
    /// Each entry in [−1, 1], mapped affinely onto the entry's [low, high] (gymnasium's
    /// recommended normalised action space): −1 is `low`, 1 is `high`.
    Normalized,
}

impl ActionUnits {
    /// `Normalized` when `normalized`, else `Physical`.
    pub fn normalized_if(normalized: bool) -> Self {
        if normalized {
            Self::Normalized
        } else {
            Self::Physical
        }
    }
}

/// A box space: per-entry bounds with names and units.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoxSpace {
    /// Lower bounds.
    pub low: Vec<f64>,
    /// Upper bounds.
    pub high: Vec<f64>,
    /// Entry names.
    pub names: Vec<String>,
    /// Entry units.
    pub units: Vec<String>,
}

impl BoxSpace {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.low.len()
    }
    /// Whether the space has no entries.
    pub fn is_empty(&self) -> bool {
        self.low.is_empty()
    }
    pub(crate) fn push(&mut self, name: impl Into<String>, low: f64, high: f64, unit: &str) {
        self.names.push(name.into());
        self.low.push(low);
        self.high.push(high);
        self.units.push(unit.to_string());
    }

    /// Each entry's column in a log (what `softpneu run` writes and `softpneu fit` reads): its
    /// name with its unit, `pressure_setpoint_0_kpa`, or the name alone for a unitless entry.
    pub fn column_names(&self) -> Vec<String> {
        let column =
            |(name, unit): (&String, &String)| if unit.is_empty() { name.clone() } else { format!("{name}_{}", unit.to_lowercase()) };
        self.names.iter().zip(&self.units).map(column).collect()
    }

    /// Checks `action`, given in `units`, against this space: its length, every value finite,
    /// every value inside its bounds ([−1, 1] when normalised). The error names the entry, its
    /// value and the allowed range.
    pub fn check_action(&self, action: &[f64], units: ActionUnits) -> Result<(), ActionError> {
        if action.len() != self.len() {
            return Err(ActionError::Shape { expected: self.len(), got: action.len(), layout: self.names.join(", ") });
        }
        for (i, &x) in action.iter().enumerate() {
            if !x.is_finite() {
                return Err(ActionError::NotFinite { index: i, name: self.names[i].clone(), value: x });
            }
            let (min, max, unit) = match units {
                ActionUnits::Physical => (self.low[i], self.high[i], self.units[i].as_str()),
                ActionUnits::Normalized => (-1.0, 1.0, "(normalised)"),
            };
            if x < min || x > max {
                let (index, name, value, unit) = (i, self.names[i].clone(), x, unit.to_string());
                return Err(ActionError::OutOfRange { index, name, value, min, max, unit });
            }
        }
        Ok(())
    }

    /// `action`, given in `units`, checked ([`BoxSpace::check_action`]) and written into `out`
    /// (this space's length) in physical units. A normalised value x maps to
    /// low + (x + 1)/2 · (high − low), clamped to [low, high] against float rounding only.
    pub fn to_physical(&self, action: &[f64], units: ActionUnits, out: &mut [f64]) -> Result<(), ActionError> {
        self.check_action(action, units)?;
        if out.len() != self.len() {
            return Err(ActionError::Shape { expected: self.len(), got: out.len(), layout: "buffer `out`".into() });
        }
        match units {
            ActionUnits::Physical => out.copy_from_slice(action),
            ActionUnits::Normalized => {
                for (((o, &x), &lo), &hi) in out.iter_mut().zip(action).zip(&self.low).zip(&self.high) {
                    *o = (lo + (x + 1.0) * 0.5 * (hi - lo)).max(lo).min(hi);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> BoxSpace {
        let mut s = BoxSpace { low: vec![], high: vec![], names: vec![], units: vec![] };
        s.push("p0", 0.0, 100.0, "kPa");
        s.push("p1", -40.0, 60.0, "kPa");
        s
    }

    #[test]
    fn the_bounds_map_onto_the_bounds_and_the_middle_onto_the_middle() {
        let s = space();
        let mut out = [0.0; 2];
        s.to_physical(&[-1.0, 1.0], ActionUnits::Normalized, &mut out).unwrap();
        assert_eq!(out, [0.0, 60.0]);
        s.to_physical(&[0.0, 0.0], ActionUnits::Normalized, &mut out).unwrap();
        assert_eq!(out, [50.0, 10.0]);
        s.to_physical(&[12.5, -3.0], ActionUnits::Physical, &mut out).unwrap();
        assert_eq!(out, [12.5, -3.0]);
    }

    #[test]
    fn every_bad_value_is_named_with_its_range() {
        let s = space();
        let mut out = [0.0; 2];
        let e = s.to_physical(&[0.5, f64::NAN], ActionUnits::Normalized, &mut out).unwrap_err();
        assert!(matches!(e, ActionError::NotFinite { index: 1, ref name, .. } if name == "p1"), "{e}");
        let e = s.check_action(&[0.5, 1.5], ActionUnits::Normalized).unwrap_err();
        assert!(matches!(e, ActionError::OutOfRange { index: 1, min: -1.0, max: 1.0, .. }), "{e}");
        let e = s.check_action(&[100.5, 0.0], ActionUnits::Physical).unwrap_err();
        assert!(matches!(e, ActionError::OutOfRange { index: 0, min: 0.0, max: 100.0, ref unit, .. } if unit == "kPa"), "{e}");
        assert!(s.check_action(&[1.5, 0.0], ActionUnits::Normalized).is_err());
        assert!(s.check_action(&[1.5, 0.0], ActionUnits::Physical).is_ok());
        let e = s.check_action(&[0.0], ActionUnits::Physical).unwrap_err();
        assert!(matches!(e, ActionError::Shape { expected: 2, got: 1, .. }), "{e}");
        assert_eq!(out, [0.0; 2], "a refused action writes nothing");
    }
}
