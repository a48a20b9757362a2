//! The reproduction's results as tables: what each number is evidence of (its [`Basis`]), one
//! experiment's [`Section`] of rows, the papers' claims checked on the run ([`Check`]), and how
//! they are written: the terminal tables, `report.md`, `summary.json` and the generated blocks
//! of a documentation page.

use super::{figures_of, Options};
use anyhow::{bail, Context, Result};
use serde_json::{json, Map, Value};
use std::path::Path;

/// What a reproduced number is evidence of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Basis {
    /// A value the still-chosen parameters were set to match (the twin's slip forces, payload
    /// offset and bellows stiffness against Fig. 8A/9B and the sinusoid's 0.5 kg ΔA in Fig. 7D;
    /// the controller's on-off law against §3.3.1's deadzone behaviour), or an output of the
    /// identification itself: agreement with the paper here is by construction, not a prediction.
    CalibratedOn,
    /// Nothing was chosen to match it and its protocol differs from the calibration's: the
    /// twin's prediction.
    HeldOut,
    /// A run with `--extensa-set` / `--bha-set` overrides (of the rig or of the paper model):
    /// the numbers are of a modified rig, evidence of neither kind about the shipped twin.
    ModifiedRig,
}

impl Basis {
    /// The label written to `summary.json` and the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Basis::CalibratedOn => "calibrated-on",
            Basis::HeldOut => "held-out",
            Basis::ModifiedRig => "modified-rig",
        }
    }
}

/// The label of every reproduced key, `robot.experiment.key` patterns (`*`: any run of
/// characters), the first match wins. See docs/reproduction.md, "Calibrated-on or held-out".
pub const LABELS: &[(&str, Basis)] = &[
    // The identification's outputs are the calibration.
    ("extensa.identification.*", Basis::CalibratedOn),
    // The second static load (1.84 kg) was not looked at when the slip forces were set.
    ("extensa.static_load.*_load2", Basis::HeldOut),
    // The slip forces (0.7/2.0 N) and the payload offset (0.08 m) were set by hand so that this
    // experiment's first load lands near Fig. 8A (α) and Fig. 9B (ΔA 60 %, ΔE 20 %).
    ("extensa.static_load.*", Basis::CalibratedOn),
    // The sweep's 2 kPa point is that same protocol and load; at 2.5 to 4 kPa the estimates are
    // the 2 kPa point's (docs/reproduction.md), so those points repeat it.
    ("extensa.deadzone_sweep.*_at_2", Basis::CalibratedOn),
    ("extensa.deadzone_sweep.*_at_2_5", Basis::CalibratedOn),
    ("extensa.deadzone_sweep.*_at_3", Basis::CalibratedOn),
    ("extensa.deadzone_sweep.*_at_3_5", Basis::CalibratedOn),
    ("extensa.deadzone_sweep.*_at_4", Basis::CalibratedOn),
    // The payload sweep's points within one step (0.2 kg) of the calibration's 0.92 kg are its
    // protocol at nearly its load.
    ("extensa.payload_sweep.*_at_0_8", Basis::CalibratedOn),
    ("extensa.payload_sweep.*_at_1", Basis::CalibratedOn),
    // The slip forces were also set with the sinusoid's 0.5 kg ΔA error (8 % in Fig. 7D) in view.
    ("extensa.sinusoid.*_05kg", Basis::CalibratedOn),
    ("extensa.tracking.*", Basis::HeldOut),
    ("extensa.sinusoid.*", Basis::HeldOut),
    ("extensa.deadzone_sweep.*", Basis::HeldOut),
    ("extensa.payload_sweep.*", Basis::HeldOut),
    // The controller's law is a model structure chosen on §3.3.1's description of the rig's loop
    // (on-off, regulating to the band's edge, oscillating at a small deadzone): the parameter-free
    // on-off law was picked over the proportional one, whose defaults have no source either, and
    // it is the one under which this behaviour appears. No number in the chain was set for it.
    ("extensa.deadzone_tradeoff.*", Basis::CalibratedOn),
    // No BHA parameter was set to match a number of the BHA paper.
    ("bha.collection.*", Basis::HeldOut),
    ("bha.table2.*", Basis::HeldOut),
    ("bha.convergence.*", Basis::HeldOut),
    ("bha.threshold.*", Basis::HeldOut),
    ("bha.interaction.*", Basis::HeldOut),
];

/// Whether `pattern` (with `*` wildcards) matches the whole of `key`.
pub(super) fn glob(pattern: &str, key: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == key,
        Some((head, rest)) => key.strip_prefix(head).is_some_and(|k| (0..=k.len()).any(|i| k.is_char_boundary(i) && glob(rest, &k[i..]))),
    }
}

/// The label of `robot.experiment.key` (None: no rule covers it, a bug the tests catch).
pub fn basis(full_key: &str) -> Option<Basis> {
    LABELS.iter().find(|(p, _)| glob(p, full_key)).map(|(_, b)| *b)
}

/// The label's text of a section's key, `unlabelled` where no rule covers it; every key of a
/// modified rig's section is `modified-rig`.
pub(super) fn label(sec: &Section, key: &str) -> &'static str {
    section_basis(sec, key).map_or("unlabelled", Basis::as_str)
}

/// The label of a section's key ([`basis`], or [`Basis::ModifiedRig`] on a modified rig).
pub(super) fn section_basis(sec: &Section, key: &str) -> Option<Basis> {
    basis(&format!("{}.{}.{key}", sec.robot, sec.name)).map(|b| if sec.modified { Basis::ModifiedRig } else { b })
}

/// One line of a "paper vs softpneu" table and one key of `summary.json`.
pub(super) struct Row {
    pub(super) key: String,
    pub(super) what: String,
    pub(super) unit: &'static str,
    pub(super) paper: Option<f64>,
    pub(super) ours: f64,
}

pub(super) fn row(key: &str, what: &str, unit: &'static str, paper: Option<f64>, ours: f64) -> Row {
    Row { key: key.into(), what: what.into(), unit, paper, ours }
}

/// One experiment's table: its rows become `summary[robot][experiment][key]`.
pub(super) struct Section {
    pub(super) robot: &'static str,
    pub(super) name: &'static str,
    pub(super) title: String,
    pub(super) rows: Vec<Row>,
    /// Array-valued results (sweeps, per-posture values), stored beside the rows.
    pub(super) arrays: Vec<(String, Vec<f64>)>,
    pub(super) note: String,
    /// Whether the run overrode this robot's scenarios (its keys are labelled `modified-rig`).
    pub(super) modified: bool,
}

impl Section {
    pub(super) fn new(robot: &'static str, name: &'static str, title: impl Into<String>) -> Self {
        Self { robot, name, title: title.into(), rows: Vec::new(), arrays: Vec::new(), note: String::new(), modified: false }
    }
}

pub(super) fn fmt_num(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if a >= 100.0 {
        format!("{x:.1}")
    } else if a >= 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.3}")
    }
}

impl Section {
    /// The section's figures, from the experiment table ([`super::EXPERIMENTS`]).
    fn figures(&self) -> &'static [&'static str] {
        figures_of(self.name)
    }

    /// The table as Markdown (also printed to the terminal), then the section's figures.
    fn markdown(&self) -> String {
        let mut s = format!("### {}\n\n| quantity | paper | softpneu | unit | basis | key |\n|---|---:|---:|---|---|---|\n", self.title);
        for r in &self.rows {
            let paper = r.paper.map_or("—".to_string(), fmt_num);
            let basis = label(self, &r.key);
            s += &format!(
                "| {} | {} | {} | {} | {basis} | `{}.{}.{}` |\n",
                r.what,
                paper,
                fmt_num(r.ours),
                r.unit,
                self.robot,
                self.name,
                r.key
            );
        }
        if !self.note.is_empty() {
            s += &format!("\n{}\n", self.note);
        }
        for file in self.figures() {
            s += &format!("\n![{}]({file})\n", file.trim_start_matches("fig_").trim_end_matches(".png").replace('_', " "));
        }
        s
    }

    fn print(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        writeln!(out, "\n== {} ==", self.title)?;
        writeln!(out, "{:<52} {:>10} {:>10}  {:<6} basis", "quantity", "paper", "softpneu", "unit")?;
        for r in &self.rows {
            let (paper, basis) = (r.paper.map_or("—".to_string(), fmt_num), label(self, &r.key));
            writeln!(out, "{:<52} {:>10} {:>10}  {:<6} {basis}", r.what, paper, fmt_num(r.ours), r.unit)?;
        }
        if !self.note.is_empty() {
            writeln!(out, "{}", self.note)?;
        }
        Ok(())
    }
}

/// A claim of the papers, checked on this run's numbers.
pub(super) struct Check {
    pub(super) key: &'static str,
    pub(super) claim: &'static str,
    pub(super) holds: bool,
}

/// A generated block of a page `--doc` rewrites starts with `<!-- begin generated: NAME -->`
/// (NAME: a section, `extensa.static_load`, or `sensitivity`) and ends with [`DOC_END`].
pub const DOC_BEGIN: &str = "<!-- begin generated: ";
/// See [`DOC_BEGIN`].
pub const DOC_END: &str = "<!-- end generated -->";

/// One section's rows with their labels, as a Markdown table.
pub(super) fn doc_table(sec: &Section) -> String {
    let mut s = String::from("| quantity | paper | softpneu | unit | basis | key |\n|---|---:|---:|---|---|---|\n");
    for r in &sec.rows {
        let paper = r.paper.map_or("—".to_string(), fmt_num);
        let basis = label(sec, &r.key);
        s += &format!("| {} | {} | {} | {} | {basis} | `{}.{}.{}` |\n", r.what, paper, fmt_num(r.ours), r.unit, sec.robot, sec.name, r.key);
    }
    s
}

/// A generated block of a page: where its content starts and ends and its name.
pub(super) struct DocBlock {
    pub(super) name: String,
    pub(super) start: usize,
    pub(super) end: usize,
}

/// The page's text and its generated blocks, in order (an error names the page and the marker).
pub(super) fn doc_markers(doc: &Path) -> Result<(String, Vec<DocBlock>)> {
    let text = std::fs::read_to_string(doc).with_context(|| format!("--doc {}: reading it", doc.display()))?;
    let mut blocks = Vec::new();
    let mut at = 0;
    while let Some(b) = text[at..].find(DOC_BEGIN).map(|b| b + at) {
        let line_end =
            text[b..].find("-->").map(|e| b + e + 3).with_context(|| format!("--doc {}: unclosed marker at byte {b}", doc.display()))?;
        let name = text[b + DOC_BEGIN.len()..line_end - 3].split_whitespace().next().unwrap_or_default().to_string();
        let end = text[line_end..]
            .find(DOC_END)
            .map(|e| e + line_end)
            .with_context(|| format!("--doc {}: the generated block {name:?} has no {DOC_END:?} after it", doc.display()))?;
        if text[line_end..end].contains(DOC_BEGIN) {
            bail!("--doc {}: the generated block {name:?} has no {DOC_END:?} before the next block", doc.display());
        }
        let known = name == "sensitivity" || name == "checks" || LABELS.iter().any(|(p, _)| p.strip_suffix(".*") == Some(name.as_str()));
        if !known {
            bail!(
                "--doc {}: unknown generated block {name:?} (a section such as extensa.static_load, sensitivity or checks)",
                doc.display()
            );
        }
        blocks.push(DocBlock { name, start: line_end, end });
        at = end + DOC_END.len();
    }
    if blocks.is_empty() {
        bail!("--doc {}: no generated block (a line \"{DOC_BEGIN}NAME -->\" followed by a line {DOC_END:?})", doc.display());
    }
    Ok((text, blocks))
}

/// Whether the page asks for the sensitivity study.
pub(super) fn doc_wants_sensitivity(doc: &Path) -> Result<bool> {
    Ok(doc_markers(doc)?.1.iter().any(|b| b.name == "sensitivity"))
}

/// The checked claims as a Markdown table (key, claim), in the run's order.
pub(super) fn checks_table(checks: &[Check]) -> String {
    let mut s = String::from("| key | claim |\n|---|---|\n");
    for c in checks {
        s += &format!("| `{}` | {} |\n", c.key, c.claim);
    }
    s
}

/// Rewrites each generated block of `doc` from this run (a section's table; `sensitivity`: the
/// study's table; `checks`: the claims the run checks) and copies the run's figures into the
/// `figures/` folder beside it. A block of a section this run left out (`--only`) keeps its
/// content, as does `checks` after a partial run; an unknown name is an error.
pub(super) fn update_doc(doc: &Path, opts: &Options, sections: &[Section], checks: &[Check], sensitivity: Option<&str>) -> Result<()> {
    let (text, blocks) = doc_markers(doc)?;
    let mut new = String::with_capacity(text.len());
    let mut at = 0;
    for b in &blocks {
        let content = if b.name == "sensitivity" {
            sensitivity.map(str::to_string)
        } else if b.name == "checks" {
            opts.only.is_empty().then(|| checks_table(checks))
        } else {
            sections.iter().find(|s| format!("{}.{}", s.robot, s.name) == b.name).map(doc_table)
        };
        new += &text[at..b.start];
        match content {
            Some(c) => new += &format!("\n{c}"),
            None => new += &text[b.start..b.end],
        }
        at = b.end;
    }
    new += &text[at..];
    softpneu_output::files::write(doc, new.as_bytes())?;
    let figures = doc.parent().unwrap_or(Path::new(".")).join("figures");
    std::fs::create_dir_all(&figures).with_context(|| format!("creating {}", figures.display()))?;
    for entry in std::fs::read_dir(&opts.out)? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        if name.starts_with("fig_") && name.ends_with(".png") {
            std::fs::copy(&path, figures.join(name)).with_context(|| format!("copying {} to {}", path.display(), figures.display()))?;
        }
    }
    Ok(())
}

/// The tables and the checked claims, as printed to the terminal.
pub(super) fn print_tables(out: &mut impl std::io::Write, sections: &[Section], checks: &[Check]) -> Result<()> {
    for s in sections {
        s.print(out)?;
    }
    writeln!(out, "\n== The papers' claims on this run ==")?;
    for c in checks {
        writeln!(out, "  [{}] {}", if c.holds { "ok" } else { "NO" }, c.claim)?;
    }
    Ok(())
}

/// `report.md`: the tables and the checked claims in Markdown.
pub(super) fn report_markdown(opts: &Options, sections: &[Section], checks: &[Check], elapsed: f64) -> String {
    let mut report = format!(
        "# softpneu reproduce{}\n\nseed {}, {:.0} s wall time. Keys are the paths in `summary.json`.\n\n",
        if opts.quick { " --quick" } else { "" },
        opts.seed,
        elapsed
    );
    for s in sections {
        report += &s.markdown();
        report += "\n";
    }
    report += "### The papers' claims on this run\n\n";
    for c in checks {
        report += &format!("- [{}] {} (`checks.{}`)\n", if c.holds { "x" } else { " " }, c.claim, c.key);
    }
    report
}

pub(super) fn summary_json(opts: &Options, sections: &[Section], checks: &[Check], elapsed: f64) -> Value {
    let mut root = Map::new();
    root.insert("softpneu_version".into(), json!(env!("CARGO_PKG_VERSION")));
    root.insert("quick".into(), json!(opts.quick));
    root.insert("seed".into(), json!(opts.seed));
    root.insert("extensa_rig".into(), json!(opts.extensa.file.as_ref().map(|f| f.display().to_string())));
    root.insert("extensa_overrides".into(), json!(opts.extensa.overrides));
    root.insert("bha_rig".into(), json!(opts.bha.file.as_ref().map(|f| f.display().to_string())));
    root.insert("bha_overrides".into(), json!(opts.bha.overrides));
    root.insert("wall_s".into(), json!(elapsed));
    let mut paper = Map::new();
    let mut labels = Map::new();
    let num = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
    for s in sections {
        let mut obj = Map::new();
        let mut pobj = Map::new();
        let mut lobj = Map::new();
        for r in &s.rows {
            obj.insert(r.key.clone(), num(r.ours));
            if let Some(p) = r.paper {
                pobj.insert(r.key.clone(), json!(p));
            }
        }
        for (k, v) in &s.arrays {
            obj.insert(k.clone(), Value::Array(v.iter().map(|x| num(*x)).collect()));
        }
        for k in obj.keys() {
            if let Some(b) = section_basis(s, k) {
                lobj.insert(k.clone(), json!(b.as_str()));
            }
        }
        let lr = labels.entry(s.robot).or_insert_with(|| Value::Object(Map::new()));
        lr.as_object_mut().expect("object").insert(s.name.into(), Value::Object(lobj));
        let robot = root.entry(s.robot).or_insert_with(|| Value::Object(Map::new()));
        robot.as_object_mut().expect("object").insert(s.name.into(), Value::Object(obj));
        if !pobj.is_empty() {
            let pr = paper.entry(s.robot).or_insert_with(|| Value::Object(Map::new()));
            pr.as_object_mut().expect("object").insert(s.name.into(), Value::Object(pobj));
        }
    }
    root.insert("paper".into(), Value::Object(paper));
    root.insert("labels".into(), Value::Object(labels));
    root.insert("checks".into(), Value::Object(checks.iter().map(|c| (c.key.to_string(), json!(c.holds))).collect()));
    Value::Object(root)
}
