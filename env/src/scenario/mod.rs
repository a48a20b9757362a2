//! Scenario files: TOML with includes, dotted overrides, validation and domain randomisation.
//!
//! A scenario is read in four stages: the file and everything it `include`s are parsed and
//! deep-merged (the including file wins; arrays are replaced whole), dotted overrides are applied
//! on top, the merged tree is read into the typed [`ScenarioParams`] (unknown fields, wrong
//! types and out-of-range values fail here, naming the file that set the field), and finally
//! cross-field consistency is checked.

mod quantities;
mod schema;
pub use quantities::{field_path, physics_error};
pub use schema::*;

use crate::error::{Error, Result, ScenarioError};
use crate::params::{Ctx, DocRow, FieldMeta, Randomized, TomlField};
use rand::Rng;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use toml::Value;

/// The scenario files shipped in `scenarios/`, compiled in so that bindings and installed
/// programs can load them by name (and resolve their `include`s) without the source tree.
pub const BUILTIN: &[(&str, &str)] = &[
    ("bha.toml", include_str!("../../../scenarios/bha.toml")),
    ("bha_collect.toml", include_str!("../../../scenarios/bha_collect.toml")),
    ("bha_compliant.toml", include_str!("../../../scenarios/bha_compliant.toml")),
    ("bha_compliant_100ms.toml", include_str!("../../../scenarios/bha_compliant_100ms.toml")),
    ("bha_reach.toml", include_str!("../../../scenarios/bha_reach.toml")),
    ("bha_reach_100ms.toml", include_str!("../../../scenarios/bha_reach_100ms.toml")),
    ("extensa.toml", include_str!("../../../scenarios/extensa.toml")),
    ("extensa_estimate.toml", include_str!("../../../scenarios/extensa_estimate.toml")),
    ("extensa_estimate_100ms.toml", include_str!("../../../scenarios/extensa_estimate_100ms.toml")),
    ("extensa_hold.toml", include_str!("../../../scenarios/extensa_hold.toml")),
    ("extensa_hold_100ms.toml", include_str!("../../../scenarios/extensa_hold_100ms.toml")),
    ("extensa_reach.toml", include_str!("../../../scenarios/extensa_reach.toml")),
    ("extensa_reach_100ms.toml", include_str!("../../../scenarios/extensa_reach_100ms.toml")),
    ("extensa_sinusoid_05kg.toml", include_str!("../../../scenarios/extensa_sinusoid_05kg.toml")),
    ("extensa_sinusoid_09kg.toml", include_str!("../../../scenarios/extensa_sinusoid_09kg.toml")),
    ("extensa_static_load.toml", include_str!("../../../scenarios/extensa_static_load.toml")),
    ("extensa_track.toml", include_str!("../../../scenarios/extensa_track.toml")),
    ("extensa_track_100ms.toml", include_str!("../../../scenarios/extensa_track_100ms.toml")),
    ("pneumatic_bench.toml", include_str!("../../../scenarios/pneumatic_bench.toml")),
    ("pneumatic_demo.toml", include_str!("../../../scenarios/pneumatic_demo.toml")),
];

/// A shipped scenario's text by file name (`"extensa_reach.toml"`; the `.toml` may be omitted).
pub fn builtin(name: &str) -> Option<&'static str> {
    let name = name.strip_prefix("builtin:").unwrap_or(name);
    BUILTIN.iter().find(|(n, _)| *n == name || n.strip_suffix(".toml") == Some(name)).map(|(_, t)| *t)
}

/// The tables and fields that make a scenario an experiment rather than a rig: what drives it,
/// disturbs it and hangs on it. A rig file given in place of a shipped rig may set none of them
/// ([`Scenario::builtin_on_rig`]), nor may `softpneu reproduce`'s overrides ([`is_protocol`]).
pub const PROTOCOL_TABLES: &[&str] = &["task", "program", "collect", "hand", "tip_force", "payload.events", "payload.mass_kg"];

/// Whether a dotted path is, or lies under, one of [`PROTOCOL_TABLES`].
pub fn is_protocol(path: &str) -> bool {
    PROTOCOL_TABLES.iter().any(|t| path == *t || path.starts_with(&format!("{t}.")) || path.starts_with(&format!("{t}[")))
}

/// The rig an experiment runs on: the shipped robot (`extensa.toml`, `bha.toml`) or a user's
/// rig file in its place, with dotted overrides (`controller.deadzone_kpa=0`) applied after the
/// rig and the experiment's own settings (`crate::experiments`, `softpneu reproduce`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Rig {
    /// A rig file standing in for the shipped one ([`Scenario::builtin_on_rig`]); None: the
    /// shipped rig.
    pub file: Option<PathBuf>,
    /// `field=value` overrides.
    pub overrides: Vec<String>,
}

impl Rig {
    /// The shipped rig with `overrides`.
    pub fn shipped(overrides: &[String]) -> Self {
        Self { file: None, overrides: overrides.to_vec() }
    }

    /// This rig with `more` overrides after its own.
    pub fn with(&self, more: impl IntoIterator<Item = String>) -> Self {
        Self { file: self.file.clone(), overrides: self.overrides.iter().cloned().chain(more).collect() }
    }

    /// Whether this is anything but the shipped rig as it is.
    pub fn is_modified(&self) -> bool {
        self.file.is_some() || !self.overrides.is_empty()
    }

    /// The shipped scenario `name` on this rig.
    pub fn scenario(&self, name: &str) -> Result<Scenario> {
        let ov = parse_overrides(&self.overrides)?;
        match &self.file {
            None => Scenario::builtin(name, &ov),
            Some(file) => Scenario::builtin_on_rig(name, file, &ov),
        }
    }
}

/// File name used in errors for values given as overrides rather than in a file.
pub const OVERRIDES: &str = "<overrides>";

/// How deep `include`s may nest (the shipped scenarios use 2); deeper chains are refused
/// before they can exhaust the stack.
pub const MAX_INCLUDE_DEPTH: usize = 16;
/// How many files one scenario may read in all, counting a file each time it is included (a
/// "diamond" that includes the same file twice per level would otherwise grow as 2^depth).
pub const MAX_INCLUDED_FILES: u64 = 256;
/// How many bytes one scenario may read in all, over the file and its includes.
pub const MAX_SCENARIO_BYTES: u64 = 4 << 20;

/// What one reading has loaded so far, against the limits above.
#[derive(Default)]
struct Budget {
    files: u64,
    bytes: u64,
}

impl Budget {
    /// Counts one more file of `len` bytes, refusing it when a limit would be passed.
    fn take(&mut self, label: &str, len: u64) -> Result<()> {
        self.files += 1;
        if self.files > MAX_INCLUDED_FILES {
            return Err(Error::Scenario(ScenarioError::TooLarge {
                file: label.into(),
                what: "the number of files read (includes counted each time)".into(),
                limit: MAX_INCLUDED_FILES,
            }));
        }
        self.bytes += len;
        if self.bytes > MAX_SCENARIO_BYTES {
            return Err(Error::Scenario(ScenarioError::TooLarge {
                file: label.into(),
                what: "the bytes read over the scenario and its includes".into(),
                limit: MAX_SCENARIO_BYTES,
            }));
        }
        Ok(())
    }
}

const ROOT_META: FieldMeta = FieldMeta { name: "", doc: "", unit: "", min: None, max: None };

/// A validated scenario: typed parameters, the randomised fields, and where each value came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Parameters at their nominal values (randomised fields at their distribution's nominal).
    pub params: ScenarioParams,
    /// Fields sampled per episode at reset.
    pub randomized: Vec<Randomized>,
    /// The top-level file (or a label for in-memory scenarios).
    pub file: String,
    provenance: HashMap<String, String>,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        Self::load(Some(path.as_ref()), &[])
    }

    /// Reads a scenario file (or starts from the defaults when `path` is None), applies dotted
    /// overrides such as `("controller.deadzone_kpa", 0.0.into())`, and validates the result.
    pub fn load(path: Option<&Path>, overrides: &[(String, Value)]) -> Result<Self> {
        let mut prov = HashMap::new();
        let (tree, file) = match path {
            Some(p) => (load_tree(p, &mut Vec::new(), &mut prov, &mut Budget::default())?, p.display().to_string()),
            None => (toml::Table::new(), "<defaults>".to_string()),
        };
        Self::finish(tree, file, prov, overrides)
    }

    /// A scenario source with dotted overrides: a TOML file if one exists at that path, else a
    /// shipped scenario by name. The one reading of "a file or a built-in name": the
    /// evaluation's env labels (CLI and Python), the Python envs and `softpneu.fit` read
    /// sources so (the CLI's `run`, `check` and `fit` take files).
    pub fn from_source(source: &str, overrides: &[(String, Value)]) -> Result<Self> {
        let path = std::path::Path::new(source);
        if path.is_file() {
            Self::load(Some(path), overrides)
        } else {
            Self::builtin(source, overrides)
        }
    }

    /// A shipped scenario by name (see [`BUILTIN`]), with dotted overrides.
    pub fn builtin(name: &str, overrides: &[(String, Value)]) -> Result<Self> {
        let text = builtin(name).ok_or_else(|| {
            Error::Scenario(ScenarioError::File {
                file: name.to_string(),
                reason: format!("no such built-in scenario; known: {}", BUILTIN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")),
            })
        })?;
        let label = format!("builtin:{}", if name.ends_with(".toml") { name.to_string() } else { format!("{name}.toml") });
        Self::from_toml_str(text, &label, Path::new("builtin:"), overrides)
    }

    /// A shipped scenario on a user's rig file: `rig` takes the place of the shipped rig the
    /// scenario includes (`extensa.toml`, `bha.toml`), or of the whole scenario when it is that
    /// rig; the scenario's own tables (its task, collection, hand) and then `overrides` apply on
    /// top. The rig file must be of the same robot and describe only the robot: a field it sets
    /// under a table of [`PROTOCOL_TABLES`] is refused, since the shipped scenario's protocol
    /// would silently combine with it.
    pub fn builtin_on_rig(name: &str, rig: &Path, overrides: &[(String, Value)]) -> Result<Self> {
        let shipped = Self::builtin(name, &[])?;
        let own = Self::from_file(rig)?;
        let rig_label = rig.display().to_string();
        if own.params.scenario.robot != shipped.params.scenario.robot {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: own.file_of("scenario.robot"),
                fields: vec!["scenario.robot".into()],
                message: format!(
                    "the rig file describes the {}, and `{name}` runs on the {}",
                    own.params.scenario.robot.as_str(),
                    shipped.params.scenario.robot.as_str()
                ),
            }));
        }
        if let Some(path) = own.set_under(PROTOCOL_TABLES).into_iter().next() {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: own.file_of(&path),
                fields: vec![path.clone()],
                message: format!(
                    "`{path}` belongs to an experiment's protocol ({}), which `{name}` sets itself: a rig file describes \
                     only the robot (run a scenario of your own with `softpneu run`)",
                    PROTOCOL_TABLES.join(", ")
                ),
            }));
        }
        let text = builtin(name).unwrap_or_default();
        let mut table = parse_toml(text, name)?;
        let rig_file = format!("{}.toml", shipped.params.scenario.robot.as_str());
        match table.get("include") {
            None => return Self::load(Some(rig), overrides),
            Some(Value::String(inc)) if *inc == rig_file => {}
            Some(other) => {
                return Err(Error::Scenario(ScenarioError::Include {
                    file: format!("builtin:{name}"),
                    include: other.to_string(),
                    reason: format!("a rig file stands in only for the shipped rig ({rig_file}), which `{name}` does not include itself"),
                }))
            }
        }
        let absolute = std::path::absolute(rig)
            .map_err(|e| Error::Scenario(ScenarioError::File { file: rig_label.clone(), reason: e.to_string() }))?;
        table.insert("include".into(), Value::String(absolute.display().to_string()));
        let label = format!("builtin:{} on {rig_label}", name.trim_end_matches(".toml"));
        let text =
            toml::to_string(&table).map_err(|e| Error::Scenario(ScenarioError::File { file: label.clone(), reason: e.to_string() }))?;
        Self::from_toml_str(&text, &label, absolute.parent().unwrap_or(Path::new(".")), overrides)
    }

    /// The dotted fields that a file or an override set under any of `tables`, sorted; a table
    /// is named only where no field below it is.
    pub fn set_under(&self, tables: &[&str]) -> Vec<String> {
        let under = |p: &str, t: &str| p == t || p.starts_with(&format!("{t}.")) || p.starts_with(&format!("{t}["));
        let set: Vec<&String> = self.provenance.keys().filter(|p| tables.iter().any(|t| under(p, t))).collect();
        let mut paths: Vec<String> =
            set.iter().filter(|p| !set.iter().any(|q| q.len() > p.len() && under(q, p))).map(|p| p.to_string()).collect();
        paths.sort();
        paths
    }

    /// Parses a scenario from TOML text; `include`s resolve relative to `base_dir`, then
    /// among the built-in scenarios.
    pub fn from_toml_str(text: &str, label: &str, base_dir: &Path, overrides: &[(String, Value)]) -> Result<Self> {
        let mut prov = HashMap::new();
        let mut budget = Budget::default();
        budget.take(label, text.len() as u64)?;
        let own = parse_toml(text, label)?;
        let tree = merge_with_includes(own, label, base_dir, &mut vec![PathBuf::from(label)], &mut prov, &mut budget)?;
        Self::finish(tree, label.to_string(), prov, overrides)
    }

    fn finish(mut tree: toml::Table, file: String, mut prov: HashMap<String, String>, overrides: &[(String, Value)]) -> Result<Self> {
        for (path, value) in overrides {
            set_dotted(&mut tree, path, value.clone(), &mut prov)?;
        }
        let mut ctx = Ctx { provenance: prov, default_file: file.clone(), ..Ctx::default() };
        let mut params = ScenarioParams::default();
        params.read(&Value::Table(tree), &ROOT_META, &mut ctx, "")?;
        ctx.take_errors()?;
        let s = Scenario { params, randomized: ctx.randomized, file, provenance: ctx.provenance };
        s.params.check(&|p: &str| s.file_of(p))?;
        s.check_unread(overrides)?;
        s.check_support()?;
        Ok(s)
    }

    /// Refuses randomised fields whose draws could make the scenario inconsistent (a supply
    /// drawn below atmosphere, a vacuum above the supply): every corner of the distributions'
    /// supports, jointly for up to [`MAX_JOINT_CORNERS`] fields and one field at a time beyond,
    /// goes through the checks a reset's draw does. A support is [lo, hi] for the uniform laws
    /// and mean ± 6σ within the field's range for a normal (a draw beyond has odds of 2·10⁻⁹;
    /// such a reset fails with its typed error and leaves the env as it was).
    fn check_support(&self) -> Result<()> {
        let bounds: Vec<(f64, f64)> = self
            .randomized
            .iter()
            .map(|r| match r.dist {
                crate::params::Distribution::Uniform { lo, hi } | crate::params::Distribution::LogUniform { lo, hi } => (lo, hi),
                crate::params::Distribution::Normal { mean, std } => ((mean - 6.0 * std).max(r.min), (mean + 6.0 * std).min(r.max)),
            })
            .collect();
        let nominal: Vec<f64> = self.randomized.iter().map(|r| r.dist.nominal()).collect();
        let k = bounds.len();
        if k == 0 {
            return Ok(());
        }
        let corners: Vec<Vec<f64>> = if k <= MAX_JOINT_CORNERS {
            (0..1usize << k).map(|c| (0..k).map(|i| if c >> i & 1 == 0 { bounds[i].0 } else { bounds[i].1 }).collect()).collect()
        } else {
            (0..2 * k)
                .map(|c| {
                    let mut v = nominal.clone();
                    v[c / 2] = if c % 2 == 0 { bounds[c / 2].0 } else { bounds[c / 2].1 };
                    v
                })
                .collect()
        };
        for values in corners {
            if let Err(Error::Scenario(e)) = self.apply(&values) {
                // The randomised fields the refusal names (all of them if it names none).
                let named: Vec<String> = match &e {
                    ScenarioError::Inconsistent { fields, .. } => fields.clone(),
                    ScenarioError::OutOfRange { path, .. } => vec![path.clone()],
                    _ => Vec::new(),
                };
                let drawn: Vec<(&str, f64)> = self.randomized.iter().zip(&values).map(|(r, &x)| (r.path.as_str(), x)).collect();
                let culprits: Vec<(&str, f64)> = drawn.iter().copied().filter(|(p, _)| named.iter().any(|n| n == p)).collect();
                let shown = if culprits.is_empty() { drawn } else { culprits };
                let at: Vec<String> = shown.iter().map(|(p, x)| format!("{p} = {x}")).collect();
                return Err(Error::Scenario(ScenarioError::BadDistribution {
                    file: self.file_of(shown[0].0),
                    path: shown.iter().map(|(p, _)| *p).collect::<Vec<_>>().join(", "),
                    message: format!("a reset could draw {}, which the scenario refuses: {e}", at.join(", ")),
                }));
            }
        }
        Ok(())
    }

    /// Whether this rig reads the field at `path` (an override of one it does not read is
    /// refused: the fields of valves, a deadzone or sensors the rig does not have).
    pub fn reads(&self, path: &str) -> bool {
        self.unread(path).is_none()
    }

    /// Why this rig does not read the field at `path`, if it does not: the field whose value
    /// makes it unread and the reason. The on-off valves' fields and the deadzone are unread with
    /// proportional valves, the proportional valves' fields with on-off ones, the cable sensors'
    /// on an ExtenSA (its chambers have none).
    fn unread(&self, path: &str) -> Option<(&'static str, String)> {
        use crate::physics::pneumatics::valve::ValveKind;
        let p = &self.params;
        let unused: &[&str] = match p.valve_kind {
            ValveKind::Proportional => &["valve.", "controller.deadzone_kpa"],
            ValveKind::OnOff => &["proportional_valve."],
        };
        let cables: &[&str] = if p.scenario.robot == schema::Robot::Extensa { &["cable_sensor."] } else { &[] };
        let hit = |prefix: &&str| path.starts_with(*prefix) || path == prefix.trim_end_matches('.');
        if unused.iter().any(hit) {
            Some(("valve_kind", format!("valve_kind = \"{}\" does not read it", p.valve_kind.as_str())))
        } else if cables.iter().any(hit) {
            Some(("scenario.robot", "the ExtenSA has no cable sensors".to_string()))
        } else {
            None
        }
    }

    /// Refuses randomising a field this rig does not read (one robot's domain-randomisation
    /// preset on the other), and overriding one ([`Scenario::unread`]): its draws or value would
    /// change nothing yet be reported as the episode's randomised values or the run's settings.
    fn check_unread(&self, overrides: &[(String, Value)]) -> Result<()> {
        for r in &self.randomized {
            if let Some((other, why)) = self.unread(&r.path) {
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: self.file_of(&r.path),
                    fields: vec![r.path.clone(), other.into()],
                    message: format!("`{}` is randomised but {why}: its draws would change nothing", r.path),
                }));
            }
        }
        for (path, _) in overrides {
            if let Some((other, why)) = self.unread(path) {
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: OVERRIDES.into(),
                    fields: vec![path.clone(), other.into()],
                    message: format!("`{path}` is overridden but {why}: the override would change nothing"),
                }));
            }
        }
        Ok(())
    }

    /// The file that set a dotted field (for errors raised after loading).
    pub fn file_of(&self, path: &str) -> String {
        crate::params::provenance_of(&self.provenance, &self.file, path)
    }

    /// The fully resolved scenario as TOML (randomised fields at their nominal value).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(&self.params.write()).unwrap_or_default()
    }

    /// The fully resolved scenario as TOML that reads back to an equal scenario: like
    /// [`Scenario::to_toml_string`], but every randomised field written as its distribution.
    /// A copy (a pickle) carries this text, so it never depends on the files it came from.
    pub fn to_resolved_toml(&self) -> String {
        let mut tree = self.params.write();
        for r in &self.randomized {
            let (kind, a, b) = match r.dist {
                crate::params::Distribution::Uniform { lo, hi } => ("uniform", lo, hi),
                crate::params::Distribution::LogUniform { lo, hi } => ("log_uniform", lo, hi),
                crate::params::Distribution::Normal { mean, std } => ("normal", mean, std),
            };
            let mut dist = toml::Table::new();
            dist.insert(kind.into(), Value::Array(vec![Value::Float(a), Value::Float(b)]));
            let segs: Vec<&str> = r.path.split('.').collect();
            // Every randomised path was read from a tree of this shape: always found.
            if let Some(slot) = value_at(&mut tree, &segs) {
                *slot = Value::Table(dist);
            }
        }
        toml::to_string_pretty(&tree).unwrap_or_default()
    }

    /// Draws one episode's values of the randomised fields from `rng`, in the order of
    /// [`Scenario::randomized`].
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        self.randomized.iter().map(|r| r.dist.sample(rng, r.min, r.max)).collect()
    }

    /// The parameters of an episode that drew `values` for the randomised fields; the
    /// cross-field checks run again (a draw that contradicts another field is an error).
    pub fn apply(&self, values: &[f64]) -> Result<ScenarioParams> {
        let mut p = self.params.clone();
        for (r, &x) in self.randomized.iter().zip(values) {
            if !(x >= r.min && x <= r.max) {
                return Err(Error::Scenario(ScenarioError::OutOfRange {
                    file: self.file_of(&r.path),
                    path: r.path.clone(),
                    value: x,
                    min: r.min,
                    max: r.max,
                    unit: String::new(),
                }));
            }
            let segs: Vec<&str> = r.path.split('.').collect();
            let slot = p.f64_at(&segs).ok_or_else(|| {
                Error::Scenario(ScenarioError::BadDistribution {
                    file: self.file_of(&r.path),
                    path: r.path.clone(),
                    message: "field cannot be randomised".into(),
                })
            })?;
            *slot = x;
        }
        p.check(&|path: &str| self.file_of(path))?;
        Ok(p)
    }

    /// Draws one episode's parameters ([`Scenario::draw`] then [`Scenario::apply`]).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<ScenarioParams> {
        let values = self.draw(rng);
        self.apply(&values)
    }

    /// The parameter reference: every field with its default, unit, range and doc.
    pub fn reference() -> Vec<DocRow> {
        let mut rows = Vec::new();
        ScenarioParams::default().doc_rows(&ROOT_META, "", &mut rows);
        rows
    }

    /// [`Scenario::reference`] with this scenario's resolved values in place of the defaults
    /// (`DocRow::default` holds the value).
    pub fn values_reference(&self) -> Vec<DocRow> {
        let mut rows = Vec::new();
        self.params.doc_rows(&ROOT_META, "", &mut rows);
        rows
    }
}

/// The value at a dotted path (numeric segments index arrays of tables).
fn value_at<'a>(v: &'a mut Value, segs: &[&str]) -> Option<&'a mut Value> {
    let Some((first, rest)) = segs.split_first() else { return Some(v) };
    let next = match v {
        Value::Table(t) => t.get_mut(*first)?,
        Value::Array(a) => a.get_mut(first.parse::<usize>().ok()?)?,
        _ => return None,
    };
    value_at(next, rest)
}

/// Most randomised fields whose supports' corners a scenario's build checks jointly
/// (2^8 = 256 corners); beyond, one field at a time.
pub const MAX_JOINT_CORNERS: usize = 8;

/// Every `field.path=value` string of `overrides` parsed ([`parse_override`]); the first bad
/// one's error.
pub fn parse_overrides<S: AsRef<str>>(overrides: &[S]) -> Result<Vec<(String, Value)>> {
    overrides.iter().map(|o| parse_override(o.as_ref())).collect()
}

/// Parses an override of the form `path=value` (the value in TOML syntax; bare words are strings).
pub fn parse_override(s: &str) -> Result<(String, Value)> {
    let (path, raw) = s.split_once('=').ok_or_else(|| {
        Error::Scenario(ScenarioError::Syntax {
            file: OVERRIDES.into(),
            message: format!("override `{}` is not of the form field.path=value", crate::error::Clip(s)),
        })
    })?;
    let raw = raw.trim();
    // One value on one line: `1\nsim.seed=3` would parse as a value and a second assignment
    // that is then dropped without a word.
    if raw.contains(['\n', '\r']) {
        return Err(Error::Scenario(ScenarioError::Syntax {
            file: OVERRIDES.into(),
            message: format!("override `{}`: the value spans several lines; give one TOML value", crate::error::Clip(s)),
        }));
    }
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .filter(|t| t.len() == 1)
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(raw.to_string()));
    Ok((path.trim().to_string(), value))
}

fn parse_toml(text: &str, file: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>()
        .map_err(|e| Error::Scenario(ScenarioError::Syntax { file: file.to_string(), message: syntax_message(text, &e) }))
}

/// Most characters of a source line an error message quotes on each side of the fault.
const EXCERPT_CHARS: usize = 40;

/// A TOML syntax error as one line: where (line, column), what, and an excerpt of the line
/// around the fault (at most 2 × [`EXCERPT_CHARS`] characters, so a 600 KB line is not echoed).
fn syntax_message(text: &str, e: &toml::de::Error) -> String {
    let what = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else { return what };
    let at = span.start.min(text.len());
    let at = (0..=at).rev().find(|i| text.is_char_boundary(*i)).unwrap_or(0);
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[at..].find('\n').map_or(text.len(), |i| at + i);
    let line_no = text[..line_start].matches('\n').count() + 1;
    let before: Vec<char> = text[line_start..at].chars().collect();
    let after: Vec<char> = text[at..line_end].chars().collect();
    let column = before.len() + 1;
    let head: String = before[before.len().saturating_sub(EXCERPT_CHARS)..].iter().collect();
    let tail: String = after[..after.len().min(EXCERPT_CHARS)].iter().collect();
    let (l, r) = (if before.len() > EXCERPT_CHARS { "…" } else { "" }, if after.len() > EXCERPT_CHARS { "…" } else { "" });
    format!("line {line_no}, column {column}: {what} (at `{l}{}{r}`)", (head + &tail).trim_end_matches('\r'))
}

/// Reads a scenario file's text within the budget: only regular files (a FIFO would block, a
/// device such as /dev/zero never ends), and never more bytes than the budget has left.
fn read_text(path: &Path, label: &str, budget: &mut Budget) -> Result<String> {
    use std::io::Read;
    let file_err = |reason: String| Error::Scenario(ScenarioError::File { file: label.to_string(), reason });
    // Checked before opening: opening a FIFO for reading blocks until a writer appears.
    let meta = std::fs::metadata(path).map_err(|e| file_err(format!("cannot read scenario: {e}")))?;
    if !meta.is_file() {
        return Err(file_err("not a regular file (a scenario is a TOML file)".into()));
    }
    let left = MAX_SCENARIO_BYTES.saturating_sub(budget.bytes);
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(left + 1).read_to_end(&mut bytes))
        .map_err(|e| file_err(format!("cannot read scenario: {e}")))?;
    budget.take(label, bytes.len() as u64)?;
    String::from_utf8(bytes).map_err(|_| file_err("cannot read scenario: not UTF-8 text".into()))
}

fn load_tree(path: &Path, stack: &mut Vec<PathBuf>, prov: &mut HashMap<String, String>, budget: &mut Budget) -> Result<toml::Table> {
    let label = path.display().to_string();
    let text = read_text(path, &label, budget)?;
    let own = parse_toml(&text, &label)?;
    let canon = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    stack.push(canon);
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let out = merge_with_includes(own, &label, &dir, stack, prov, budget);
    stack.pop();
    out
}

fn merge_with_includes(
    mut own: toml::Table,
    label: &str,
    dir: &Path,
    stack: &mut Vec<PathBuf>,
    prov: &mut HashMap<String, String>,
    budget: &mut Budget,
) -> Result<toml::Table> {
    let includes: Vec<String> = match own.remove("include") {
        None => Vec::new(),
        Some(Value::String(s)) => vec![s],
        Some(Value::Array(a)) => a
            .into_iter()
            .map(|v| match v {
                Value::String(s) => Ok(s),
                other => Err(Error::Scenario(ScenarioError::WrongType {
                    file: label.into(),
                    path: "include".into(),
                    expected: "a file name".into(),
                    found: other.type_str().into(),
                })),
            })
            .collect::<Result<_>>()?,
        Some(other) => {
            return Err(Error::Scenario(ScenarioError::WrongType {
                file: label.into(),
                path: "include".into(),
                expected: "a file name or a list of them".into(),
                found: other.type_str().into(),
            }))
        }
    };
    if !includes.is_empty() && stack.len() >= MAX_INCLUDE_DEPTH {
        return Err(Error::Scenario(ScenarioError::Include {
            file: label.into(),
            include: includes[0].clone(),
            reason: format!("includes nested deeper than {MAX_INCLUDE_DEPTH} files"),
        }));
    }
    let mut tree = toml::Table::new();
    for inc in includes {
        let p = dir.join(&inc);
        if !p.exists() {
            if let Some(text) = builtin(&inc) {
                let sub_label = format!("builtin:{inc}");
                let key = PathBuf::from(&sub_label);
                if stack.contains(&key) {
                    return Err(Error::Scenario(ScenarioError::Include {
                        file: label.into(),
                        include: inc,
                        reason: "circular include".into(),
                    }));
                }
                budget.take(&sub_label, text.len() as u64)?;
                stack.push(key);
                let sub = merge_with_includes(parse_toml(text, &sub_label)?, &sub_label, dir, stack, prov, budget);
                stack.pop();
                merge(&mut tree, sub?, "", None, prov);
                continue;
            }
        }
        let canon = p
            .canonicalize()
            .map_err(|e| Error::Scenario(ScenarioError::Include { file: label.into(), include: inc.clone(), reason: e.to_string() }))?;
        if stack.contains(&canon) {
            return Err(Error::Scenario(ScenarioError::Include { file: label.into(), include: inc, reason: "circular include".into() }));
        }
        let sub = load_tree(&p, stack, prov, budget)?;
        merge(&mut tree, sub, "", None, prov);
    }
    merge(&mut tree, own, "", Some(label), prov);
    Ok(tree)
}

/// Deep-merges `top` into `base`; leaves (and arrays) of `top` win. With `label`, records that
/// file as the provenance of every leaf of `top`.
fn merge(base: &mut toml::Table, top: toml::Table, path: &str, label: Option<&str>, prov: &mut HashMap<String, String>) {
    for (k, v) in top {
        let sub = crate::params::join(path, &k);
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(t)) => merge(b, t, &sub, label, prov),
            (old, v) => {
                if let Some(l) = label {
                    let replaces_table = matches!(old, Some(Value::Table(_)));
                    record(&sub, &v, l, prov, replaces_table);
                }
                base.insert(k, v);
            }
        }
    }
}

/// Records `label` as the provenance of `path` and every leaf below it. Entries below `path`
/// can only exist when `v` replaces a table (`replaces_table`); only then is the map scanned,
/// so that a file with many keys reads in linear time.
fn record(path: &str, v: &Value, label: &str, prov: &mut HashMap<String, String>, replaces_table: bool) {
    if replaces_table {
        let prefix = format!("{path}.");
        prov.retain(|k, _| !k.starts_with(&prefix));
    }
    prov.insert(path.to_string(), label.to_string());
    if let Value::Table(t) = v {
        for (k, v) in t {
            record(&crate::params::join(path, k), v, label, prov, false);
        }
    }
}

fn set_dotted(tree: &mut toml::Table, path: &str, value: Value, prov: &mut HashMap<String, String>) -> Result<()> {
    let segs: Vec<&str> = path.split('.').collect();
    if segs.iter().any(|s| s.is_empty()) {
        return Err(Error::Scenario(ScenarioError::UnknownField {
            file: OVERRIDES.into(),
            path: path.into(),
            hint: "empty path segment".into(),
        }));
    }
    let mut t = tree;
    for (i, seg) in segs[..segs.len() - 1].iter().enumerate() {
        if !t.contains_key(*seg) {
            // A table the override creates is the override's: a misspelt table name in
            // `--set arn.damping=1` is blamed on the override, not on the scenario file.
            prov.insert(segs[..=i].join("."), OVERRIDES.to_string());
        }
        let entry = t.entry(seg.to_string()).or_insert_with(|| Value::Table(toml::Table::new()));
        t = match entry {
            Value::Table(sub) => sub,
            Value::Array(arr) => {
                // Numeric segment into an array of tables: `program.steps.0.t_s`.
                let idx: usize = segs[i + 1].parse().map_err(|_| {
                    Error::Scenario(ScenarioError::WrongType {
                        file: OVERRIDES.into(),
                        path: segs[..=i + 1].join("."),
                        expected: "an array index".into(),
                        found: segs[i + 1].into(),
                    })
                })?;
                let len = arr.len();
                let Some(Value::Table(sub)) = arr.get_mut(idx) else {
                    return Err(Error::Scenario(ScenarioError::UnknownField {
                        file: OVERRIDES.into(),
                        path: path.into(),
                        hint: format!("index {idx} beyond the {len} elements"),
                    }));
                };
                let rest = segs[i + 2..].join(".");
                if rest.is_empty() {
                    return Err(Error::Scenario(ScenarioError::UnknownField {
                        file: OVERRIDES.into(),
                        path: path.into(),
                        hint: "cannot replace a whole array element".into(),
                    }));
                }
                record(path, &value, OVERRIDES, prov, true);
                return set_dotted(sub, &rest, value, &mut HashMap::new());
            }
            other => {
                return Err(Error::Scenario(ScenarioError::WrongType {
                    file: OVERRIDES.into(),
                    path: segs[..=i].join("."),
                    expected: "a table".into(),
                    found: other.type_str().into(),
                }))
            }
        };
    }
    let last = segs[segs.len() - 1];
    record(path, &value, OVERRIDES, prov, matches!(t.get(last), Some(Value::Table(_))));
    t.insert(last.to_string(), value);
    Ok(())
}
