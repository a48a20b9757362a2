//! `softpneu reproduce`: reruns the papers' experiments on the default scenarios, prints a
//! "paper vs softpneu" table per experiment and writes figures, traces and `summary.json`.
//!
//! Every number comes from a simulation run in this invocation (`softpneu::experiments`); the
//! paper's figures are constants here, quoted from the papers for the side-by-side tables.

use crate::{parallel, write_csv};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{json, Map, Value};
use softpneu::experiments::bha::{self as bx, ConvergenceSpec, ModelKind, CONTROLLERS};
use softpneu::experiments::deadzone::{self as dzx, DeadzonePoint, DeadzoneSpec};
use softpneu::experiments::extensa::{self as ex, LoadRun, StaticLoadSpec};
use softpneu::experiments::identify::{self, Identification, IdentifySpec};
use softpneu::experiments::{mean_std, Trace};
use softpneu::output::plot::{self, BarGroup, Mark, Panel, Series};
use softpneu::protocol::Sample;
use softpneu::scenario::Rig;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The experiments, by the names `--only` takes.
pub const EXPERIMENTS: [&str; 7] = ["tracking", "sinusoid", "static-load", "deadzone-sweep", "payload-sweep", "deadzone-tradeoff", "bha"];

/// Command-line options of `softpneu reproduce`.
#[derive(Clone)]
pub struct Options {
    /// Output directory.
    pub out: PathBuf,
    /// The reduced run (for tests and a first look).
    pub quick: bool,
    /// Base seed; each experiment derives its own from it.
    pub seed: u64,
    /// The ExtenSA rig every ExtenSA experiment runs on: the shipped one or a user's rig file
    /// (`--extensa-rig`), with overrides (`--extensa-set`).
    pub extensa: Rig,
    /// The BHA rig of the BHA experiments (`--bha-rig`, `--bha-set`).
    pub bha: Rig,
    /// Only these experiments (empty: all).
    pub only: Vec<String>,
    /// No progress bar.
    pub quiet: bool,
    /// The Markdown page whose generated block to rewrite (and beside which to copy the figures).
    pub doc: Option<PathBuf>,
}

/// The sizes of a run: the paper's protocol, or the reduced `--quick` one.
struct Plan {
    identify: IdentifySpec,
    tracking_s: f64,
    sinusoid_period_s: f64,
    static_load: StaticLoadSpec,
    sweep_load: StaticLoadSpec,
    sweep_seeds: u64,
    /// Seeds of the static-load and sinusoid estimates' spread (the first is the run's own).
    spread_seeds: u64,
    deadzones_kpa: Vec<f64>,
    payloads_kg: Vec<f64>,
    tradeoff: DeadzoneSpec,
    collect: Vec<String>,
    convergence: ConvergenceSpec,
    resting_postures: usize,
    resting_settle_s: f64,
}

impl Plan {
    fn new(quick: bool) -> Self {
        if quick {
            Self {
                identify: IdentifySpec::quick(),
                tracking_s: 30.0,
                sinusoid_period_s: 20.0,
                static_load: StaticLoadSpec { loads: vec![(15.0, 0.92), (25.0, 1.84)], end_s: 35.0, ..StaticLoadSpec::paper() },
                sweep_load: StaticLoadSpec { loads: vec![(15.0, 0.92)], end_s: 25.0, ..StaticLoadSpec::paper() },
                sweep_seeds: 1,
                spread_seeds: 2,
                deadzones_kpa: vec![0.0, 2.0, 4.0],
                payloads_kg: vec![0.2, 1.0, 2.0],
                // The trade-off is cheap (≈ 1 s of CPU for the full spec): the quick run keeps its protocol.
                tradeoff: DeadzoneSpec::default(),
                collect: vec!["collect.points_per_axis=3".into(), "collect.trials=2".into(), "collect.wait_s=6".into()],
                convergence: ConvergenceSpec { postures: 2, repetitions: 1, eps_m: vec![0.0035, 0.01, 0.02], ..ConvergenceSpec::default() },
                resting_postures: 4,
                resting_settle_s: 15.0,
            }
        } else {
            Self {
                identify: IdentifySpec::standard(),
                tracking_s: 120.0,
                sinusoid_period_s: 100.0,
                static_load: StaticLoadSpec::paper(),
                // The first load of the paper's protocol: hung at 68 s, read before 103 s.
                sweep_load: StaticLoadSpec { loads: vec![(68.0, 0.92)], end_s: 103.0, ..StaticLoadSpec::paper() },
                sweep_seeds: 3,
                spread_seeds: 5,
                deadzones_kpa: (0..=8).map(|k| 0.5 * k as f64).collect(),
                payloads_kg: (1..=10).map(|k| 0.2 * k as f64).collect(),
                tradeoff: DeadzoneSpec::default(),
                collect: Vec::new(),
                convergence: ConvergenceSpec::default(),
                resting_postures: 25,
                resting_settle_s: 30.0,
            }
        }
    }
}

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
fn glob(pattern: &str, key: &str) -> bool {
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
fn label(sec: &Section, key: &str) -> &'static str {
    section_basis(sec, key).map_or("unlabelled", Basis::as_str)
}

/// The label of a section's key ([`basis`], or [`Basis::ModifiedRig`] on a modified rig).
fn section_basis(sec: &Section, key: &str) -> Option<Basis> {
    basis(&format!("{}.{}.{key}", sec.robot, sec.name)).map(|b| if sec.modified { Basis::ModifiedRig } else { b })
}

/// One line of a "paper vs softpneu" table and one key of `summary.json`.
struct Row {
    key: String,
    what: String,
    unit: &'static str,
    paper: Option<f64>,
    ours: f64,
}

fn row(key: &str, what: &str, unit: &'static str, paper: Option<f64>, ours: f64) -> Row {
    Row { key: key.into(), what: what.into(), unit, paper, ours }
}

/// One experiment's table: its rows become `summary[robot][experiment][key]`.
struct Section {
    robot: &'static str,
    name: &'static str,
    title: String,
    rows: Vec<Row>,
    /// Array-valued results (sweeps, per-posture values), stored beside the rows.
    arrays: Vec<(String, Vec<f64>)>,
    note: String,
    /// Whether the run overrode this robot's scenarios (its keys are labelled `modified-rig`).
    modified: bool,
}

impl Section {
    fn new(robot: &'static str, name: &'static str, title: impl Into<String>) -> Self {
        Self { robot, name, title: title.into(), rows: Vec::new(), arrays: Vec::new(), note: String::new(), modified: false }
    }
}

fn fmt_num(x: f64) -> String {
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

/// The figures each section writes (files in the output directory), shown under its table in
/// `report.md`.
const FIGURES: &[(&str, &[&str])] = &[
    ("identification", &["fig_extensa_identification.png"]),
    ("tracking", &["fig_extensa_tracking.png"]),
    ("sinusoid", &["fig_extensa_sinusoid.png"]),
    ("static_load", &["fig_extensa_static_load.png", "fig_extensa_estimator_errors.png"]),
    ("deadzone_sweep", &["fig_extensa_deadzone_sweep.png"]),
    ("payload_sweep", &["fig_extensa_payload_sweep.png"]),
    ("deadzone_tradeoff", &["fig_extensa_deadzone_tradeoff.png"]),
    ("table2", &["fig_bha_table2.png"]),
    ("convergence", &["fig_bha_convergence.png"]),
    ("threshold", &["fig_bha_resting_errors.png"]),
    ("interaction", &["fig_bha_interaction.png"]),
];

impl Section {
    /// The section's figures, from [`FIGURES`].
    fn figures(&self) -> &'static [&'static str] {
        FIGURES.iter().find(|(name, _)| *name == self.name).map_or(&[], |(_, files)| files)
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
struct Check {
    key: &'static str,
    claim: &'static str,
    holds: bool,
}

/// Shared progress: one bar over all simulated control periods.
struct Bar(ProgressBar);

impl Bar {
    /// One bar over the plan's control periods (hidden with `--quiet`).
    fn new(opts: &Options, plan: &Plan) -> Self {
        let bar = if opts.quiet { ProgressBar::hidden() } else { ProgressBar::new(planned_steps(plan, opts)) };
        bar.set_style(
            ProgressStyle::with_template("{spinner} reproduce [{bar:40}] {percent:>3}% of simulated time, {elapsed} elapsed, ~{eta} left")
                .expect("valid template"),
        );
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
        Self(bar)
    }

    /// The experiments' progress callback: advances the bar, never stops the run.
    fn sink(&self) -> impl Fn(u64) -> softpneu::Result<()> + Sync + '_ {
        move |n| {
            self.0.inc(n);
            Ok(())
        }
    }
    fn done(&self, what: &str, started: Instant) {
        self.0.println(format!("  done: {what} ({:.1} s)", started.elapsed().as_secs_f64()));
    }
}

fn wanted(opts: &Options, name: &str) -> bool {
    opts.only.is_empty() || opts.only.iter().any(|o| o == name)
}

/// Control periods the plan simulates (for the progress bar), at the default 10 ms.
fn planned_steps(plan: &Plan, opts: &Options) -> u64 {
    let s = |t: f64| (t / 0.01).round() as u64;
    let mut total = 0;
    if EXTENSA_EXPERIMENTS.iter().any(|e| wanted(opts, e)) {
        total += (plan.identify.holds().len() as f64 * plan.identify.hold_s / 0.01).round() as u64;
    }
    if wanted(opts, "tracking") {
        total += s(plan.tracking_s);
    }
    if wanted(opts, "sinusoid") {
        total += 2 * s(2.0 * plan.sinusoid_period_s);
    }
    if wanted(opts, "static-load") {
        total += s(plan.static_load.end_s);
    }
    let sweep = s(plan.sweep_load.end_s) * plan.sweep_seeds;
    if wanted(opts, "deadzone-sweep") {
        total += sweep * plan.deadzones_kpa.len() as u64;
    }
    if wanted(opts, "payload-sweep") {
        total += sweep * plan.payloads_kg.len() as u64;
    }
    if wanted(opts, "deadzone-tradeoff") {
        let t = &plan.tradeoff;
        total += s(t.settle_s + t.window_s) * (t.deadzones_kpa.len() * TRADEOFF_LAWS.len()) as u64;
    }
    if wanted(opts, "bha") {
        let (points, trials, wait) = if plan.collect.is_empty() { (5u64, 5u64, 20.0) } else { (3, 2, 6.0) };
        total += trials * points.pow(3) * s(wait);
        let c = &plan.convergence;
        total += 3 * (c.postures * c.repetitions) as u64 * s(c.t_end_s);
        total += plan.resting_postures as u64 * s(plan.resting_settle_s);
        total += 2 * s(60.0);
    }
    total
}

/// Runs the reproduction.
pub fn run(opts: &Options) -> Result<()> {
    for o in &opts.only {
        if !EXPERIMENTS.contains(&o.as_str()) {
            bail!("--only {o:?}: unknown experiment; known: {}", EXPERIMENTS.join(", "));
        }
    }
    if let Some(doc) = &opts.doc {
        doc_markers(doc)?; // a page without blocks fails before the run, not after it
    }
    // Each experiment runs the robot and the protocol of its paper (its task, what hangs and
    // pushes): an override of either would be ignored or would mix with it, so it is refused
    // rather than recorded as applied; a rig file is held to the same (`Scenario::builtin_on_rig`).
    for (flag, rig) in [("--extensa-set", &opts.extensa), ("--bha-set", &opts.bha)] {
        for o in rig.overrides.iter() {
            let (path, _) = softpneu::scenario::parse_override(o)?;
            if ["scenario.robot", "scenario"].contains(&path.as_str()) || softpneu::scenario::is_protocol(&path) {
                bail!(
                    "{flag} {o}: each experiment runs its own robot and protocol ({}); `{path}` cannot be overridden",
                    softpneu::scenario::PROTOCOL_TABLES.join(", ")
                );
            }
        }
    }
    // A rig file that cannot stand in for its robot fails before any experiment runs.
    for (rig, shipped) in [(&opts.extensa, "extensa"), (&opts.bha, "bha")] {
        if rig.file.is_some() {
            rig.scenario(shipped)?;
        }
    }
    let plan = Plan::new(opts.quick);
    // Held until the result set is written: a second run into the same folder waits.
    let _lock = softpneu::output::files::lock_dir(&opts.out)?;
    let started = Instant::now();
    let bar = Bar::new(opts, &plan);
    let (extensa, bha) = rayon::join(|| extensa_experiments(opts, &plan, &bar), || bha_experiments(opts, &plan, &bar));
    bar.0.finish_and_clear();
    let (mut sections, mut checks) = extensa?;
    let (bs, bc) = bha?;
    sections.extend(bs);
    checks.extend(bc);
    // A robot run with overrides is a modified rig: its numbers are neither calibrated-on nor
    // held-out evidence about the shipped twin.
    for sec in &mut sections {
        sec.modified = match sec.robot {
            "extensa" => opts.extensa.is_modified(),
            _ => opts.bha.is_modified(),
        };
    }
    let elapsed = started.elapsed().as_secs_f64();

    let mut out = std::io::stdout().lock();
    print_tables(&mut out, &sections, &checks)?;
    let summary = summary_json(opts, &sections, &checks, elapsed);
    let summary_path = opts.out.join("summary.json");
    softpneu::output::files::write(&summary_path, (serde_json::to_string_pretty(&summary)? + "\n").as_bytes())?;
    softpneu::output::files::write(&opts.out.join("report.md"), report_markdown(opts, &sections, &checks, elapsed).as_bytes())?;
    writeln!(out, "\n{:.0} s. Results in {}/ (summary.json, report.md, figures fig_*.png, traces *.csv)", elapsed, opts.out.display())?;
    if let Some(doc) = &opts.doc {
        let sens = if doc_wants_sensitivity(doc)? {
            let t0 = Instant::now();
            let rows = sensitivity(opts, &plan)?;
            writeln!(out, "Sensitivity of the ExtenSA numbers to the still-fitted values: {:.0} s", t0.elapsed().as_secs_f64())?;
            Some(sensitivity_markdown(&rows))
        } else {
            None
        };
        update_doc(doc, opts, &sections, &checks, sens.as_deref())?;
        writeln!(out, "Regenerated the numbers of {} and its figures/.", doc.display())?;
    }
    Ok(())
}

/// The twin's values that are still chosen to resemble a paper figure (not from a datasheet):
/// (what, the fields scaled together, the figure they were fitted to).
pub const STILL_FITTED: [(&str, &[&str], &str); 4] = [
    (
        "slip force, small element",
        &["arm.slip_force_small_n"],
        "Fig. 9B (ΔA ≈ 60 %, ΔE ≈ 20 % at 0.92 kg) and Fig. 7D (ΔA ≈ 8 % at 0.5 kg)",
    ),
    ("slip force, large element", &["arm.slip_force_large_n"], "the same"),
    ("payload offset below the end plate", &["payload.offset_m"], "Fig. 8A (α ≈ 60° → 56° under 0.92 kg)"),
    ("bellows stiffness in compression", &["arm.stiffness_compression_n_m"], "Fig. 8A (the plant's first calibration; no cited datasheet)"),
];

/// One run of the sensitivity study: the identification, the static loads and the sinusoids
/// of the plan on the rig with `extra` overrides.
struct SensitivityRow {
    what: String,
    factor: f64,
    value: f64,
    k_n_m: f64,
    free_model_error_deg: f64,
    static_a_pct: f64,
    static_e_pct: f64,
    static_a2_pct: f64,
    static_e2_pct: f64,
    sinusoid_a_pct: [f64; 2],
}

/// The ExtenSA numbers at ×0.5 and ×1.5 of each [`STILL_FITTED`] value (and at the defaults),
/// each with its own identification of the paper model (what an experimenter would redo on a
/// changed rig). Runs in parallel: the identifications, then every variant's static-load run
/// and sinusoids as units of their own.
fn sensitivity(opts: &Options, plan: &Plan) -> Result<Vec<SensitivityRow>> {
    let base = opts.extensa.scenario("extensa")?.params;
    let value_of = |field: &str| -> f64 {
        match field {
            "arm.slip_force_small_n" => base.arm.slip_force_small_n,
            "arm.slip_force_large_n" => base.arm.slip_force_large_n,
            "payload.offset_m" => base.payload.offset_m,
            "arm.stiffness_compression_n_m" => base.arm.stiffness_compression_n_m,
            _ => f64::NAN,
        }
    };
    let mut variants = vec![("defaults".to_string(), 1.0, f64::NAN, Vec::new())];
    for (what, fields, _) in STILL_FITTED {
        for f in [0.5, 1.5] {
            let ov: Vec<String> = fields.iter().map(|fld| format!("{fld}={}", f * value_of(fld))).collect();
            variants.push((what.to_string(), f, f * value_of(fields[0]), ov));
        }
    }
    let no = &softpneu::error::no_progress;
    let rigs: Vec<Rig> = variants.iter().map(|v| opts.extensa.with(v.3.iter().cloned())).collect();
    let ids = parallel::units(rigs.len(), |v| Ok(identify::paper_stiffness(&plan.identify, opts.seed + 4, &rigs[v], no)?))?;
    let rigs: Vec<Rig> = ids.iter().zip(rigs).map(|(id, rig)| identified(&rig, id)).collect();
    // Per variant: the static loads, the 0.5 kg sinusoid, the 0.9 kg sinusoid.
    let runs = parallel::grid(rigs.len(), 3, |v, k| {
        let ov = &rigs[v];
        Ok(match k {
            0 => ex::static_load(&plan.static_load, opts.seed + 3, ov, no)?,
            1 => ex::sinusoid(0.5, plan.sinusoid_period_s, 1, opts.seed + 1, ov, no)?,
            _ => ex::sinusoid(0.9, plan.sinusoid_period_s, 1, opts.seed + 2, ov, no)?,
        })
    })?;
    let rows = variants.into_iter().zip(ids).zip(runs).map(|(((what, factor, value, _), id), runs)| {
        let st = &runs[0];
        let sin = |k: usize| pct(runs[k].results[0].delta_a_error());
        let (r0, r1) = (st.results[0], st.results.get(1).copied().unwrap_or(st.results[0]));
        SensitivityRow {
            what,
            factor,
            value,
            k_n_m: id.stiffness_n_m,
            free_model_error_deg: r0.alpha_free_deg - r0.model_free_deg,
            static_a_pct: pct(r0.delta_a_error()),
            static_e_pct: pct(r0.delta_e_error()),
            static_a2_pct: pct(r1.delta_a_error()),
            static_e2_pct: pct(r1.delta_e_error()),
            sinusoid_a_pct: [sin(1), sin(2)],
        }
    });
    Ok(rows.collect())
}

/// The sensitivity study as a Markdown table.
fn sensitivity_markdown(rows: &[SensitivityRow]) -> String {
    let mut s = String::from("Each value at ×0.5 and ×1.5 of its default, the paper model re-identified on each changed rig. Fitted to: ");
    s += &STILL_FITTED
        .iter()
        .map(|(what, fields, fig)| format!("{what} (`{}`) to {fig}", fields.join("`, `")))
        .collect::<Vec<_>>()
        .join("; ");
    s += ".\n\n| value | × | set to | identified k (N/m) | free-state model error (°) | ΔA / ΔE error, 0.92 kg (calibrated-on, %) | \
          ΔA / ΔE error, 1.84 kg (held-out, %) | sinusoid ΔA error, 0.5 kg (calibrated-on) / 0.9 kg (held-out), % |\n|---|---:|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {:.0} | {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} / {:.1} |\n",
            r.what,
            r.factor,
            if r.value.is_finite() { fmt_num(r.value) } else { "—".into() },
            r.k_n_m,
            r.free_model_error_deg,
            r.static_a_pct,
            r.static_e_pct,
            r.static_a2_pct,
            r.static_e2_pct,
            r.sinusoid_a_pct[0],
            r.sinusoid_a_pct[1]
        );
    }
    s
}

/// A generated block of a page `--doc` rewrites starts with `<!-- begin generated: NAME -->`
/// (NAME: a section, `extensa.static_load`, or `sensitivity`) and ends with [`DOC_END`].
pub const DOC_BEGIN: &str = "<!-- begin generated: ";
/// See [`DOC_BEGIN`].
pub const DOC_END: &str = "<!-- end generated -->";

/// One section's rows with their labels, as a Markdown table.
fn doc_table(sec: &Section) -> String {
    let mut s = String::from("| quantity | paper | softpneu | unit | basis | key |\n|---|---:|---:|---|---|---|\n");
    for r in &sec.rows {
        let paper = r.paper.map_or("—".to_string(), fmt_num);
        let basis = label(sec, &r.key);
        s += &format!("| {} | {} | {} | {} | {basis} | `{}.{}.{}` |\n", r.what, paper, fmt_num(r.ours), r.unit, sec.robot, sec.name, r.key);
    }
    s
}

/// A generated block of a page: where its content starts and ends and its name.
struct DocBlock {
    name: String,
    start: usize,
    end: usize,
}

/// The page's text and its generated blocks, in order (an error names the page and the marker).
fn doc_markers(doc: &Path) -> Result<(String, Vec<DocBlock>)> {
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
fn doc_wants_sensitivity(doc: &Path) -> Result<bool> {
    Ok(doc_markers(doc)?.1.iter().any(|b| b.name == "sensitivity"))
}

/// The checked claims as a Markdown table (key, claim), in the run's order.
fn checks_table(checks: &[Check]) -> String {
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
fn update_doc(doc: &Path, opts: &Options, sections: &[Section], checks: &[Check], sensitivity: Option<&str>) -> Result<()> {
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
    softpneu::output::files::write(doc, new.as_bytes())?;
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
fn print_tables(out: &mut impl std::io::Write, sections: &[Section], checks: &[Check]) -> Result<()> {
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
fn report_markdown(opts: &Options, sections: &[Section], checks: &[Check], elapsed: f64) -> String {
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

fn summary_json(opts: &Options, sections: &[Section], checks: &[Check], elapsed: f64) -> Value {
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

type Outcome = Result<(Vec<Section>, Vec<Check>)>;

fn col(trace: &Trace, name: &str) -> Vec<f64> {
    trace.column(name).unwrap_or_default()
}

fn pct(x: f64) -> f64 {
    100.0 * x
}

// ---------------------------------------------------------------- ExtenSA

/// `rig` with the identified paper model first among its overrides (so that an explicit
/// `--extensa-set paper_model.stiffness_n_m=…` comes after it, and wins).
fn identified(rig: &Rig, id: &Identification) -> Rig {
    Rig { file: rig.file.clone(), overrides: std::iter::once(id.override_string()).chain(rig.overrides.iter().cloned()).collect() }
}

/// The ExtenSA experiments: the runs in parallel, then each one's table, files and checks in
/// a fixed order (so the summary does not depend on which run ends first).
fn extensa_experiments(opts: &Options, plan: &Plan, bar: &Bar) -> Outcome {
    let Some(id) = run_identification(opts, plan, bar)? else {
        return Ok((Vec::new(), Vec::new()));
    };
    // Every experiment's controller and estimators believe in the identified paper model (an
    // explicit `--extensa-set paper_model.stiffness_n_m=…` comes after, and wins).
    let mut rig = opts.clone();
    rig.extensa = identified(&opts.extensa, &id);
    let opts = &rig;
    let (((tracking, sinusoids), tradeoff), (static_run, (dz, pl))) = rayon::join(
        || {
            rayon::join(
                || rayon::join(|| run_tracking(opts, plan, bar), || run_sinusoids(opts, plan, bar)),
                || run_tradeoff(opts, plan, bar),
            )
        },
        || {
            rayon::join(
                || run_static_load(opts, plan, bar),
                || {
                    rayon::join(
                        || {
                            run_sweep(opts, plan, bar, &DEADZONE_SWEEP, &plan.deadzones_kpa, &|d| {
                                (vec![format!("controller.deadzone_kpa={d}")], 0.92)
                            })
                        },
                        || run_sweep(opts, plan, bar, &PAYLOAD_SWEEP, &plan.payloads_kg, &|m| (vec![], m)),
                    )
                },
            )
        },
    );
    let dir = &opts.out;
    let (mut sections, mut checks) = (vec![identification_section(&id, dir)?], Vec::new());
    if let Some(t) = tracking? {
        sections.push(tracking_section(&t, dir)?);
    }
    if let Some(runs) = sinusoids? {
        sections.push(sinusoid_section(&runs, plan, dir)?);
    }
    if let Some(runs) = static_run? {
        sections.push(static_load_section(&runs, dir, &mut checks)?);
    }
    if let Some(res) = dz? {
        sections.push(deadzone_section(&res, plan, dir, &mut checks)?);
    }
    if let Some(res) = pl? {
        sections.push(payload_section(&res, plan, dir, &mut checks)?);
    }
    if let Some(points) = tradeoff? {
        sections.push(tradeoff_section(&points, &plan.tradeoff, dir, &mut checks)?);
    }
    Ok((sections, checks))
}

/// The ExtenSA experiments `--only` can name.
const EXTENSA_EXPERIMENTS: [&str; 6] = ["tracking", "sinusoid", "static-load", "deadzone-sweep", "payload-sweep", "deadzone-tradeoff"];

/// The identification of the paper model on the twin, run before (and for) every ExtenSA
/// experiment (None where `--only` leaves all of them out).
fn run_identification(opts: &Options, plan: &Plan, bar: &Bar) -> Result<Option<Identification>> {
    if !EXTENSA_EXPERIMENTS.iter().any(|e| wanted(opts, e)) {
        return Ok(None);
    }
    let t0 = Instant::now();
    let r = identify::paper_stiffness(&plan.identify, opts.seed + 4, &opts.extensa, &bar.sink());
    bar.done("ExtenSA identification of the paper model (Eq. 5 on a pressure loop)", t0);
    Ok(Some(r?))
}

/// The identification's table, its holds as CSV and the fit's figure.
fn identification_section(id: &Identification, dir: &Path) -> Result<Section> {
    let mut s = Section::new("extensa", "identification", "ExtenSA: the paper model identified on the twin (Eq. 5, pressure loop)");
    s.rows.push(row("paper_stiffness_n_m", "k of Eq. 5, least squares on the loop", "N/m", None, id.stiffness_n_m));
    s.rows.push(row("paper_stiffness_ci95_low_n_m", "k, 95 % confidence interval, low", "N/m", None, id.stiffness_ci95_n_m[0]));
    s.rows.push(row("paper_stiffness_ci95_high_n_m", "k, 95 % confidence interval, high", "N/m", None, id.stiffness_ci95_n_m[1]));
    s.rows.push(row("residual_rms_deg", "RMS residual of α", "deg", None, id.residual_rms_deg));
    s.rows.push(row("hysteresis_band_deg", "loop band: unloading − loading model error", "deg", None, id.hysteresis_band_deg));
    s.rows.push(row("friction_equivalent_n", "Coulomb force per bellows opening that band", "N", None, id.friction_equivalent_n));
    s.rows.push(row("holds", "holds recorded (loading and unloading branches)", "", None, id.holds.len() as f64));
    s.note = "Every ExtenSA experiment below runs Eq. 5/8 with this k (softpneu::experiments::identify); A, R and l0 \
              are the rig's geometry. The paper gives no k."
        .into();
    let columns = ["direction_index", "amplitude_index", "unloading", "alpha_meas_deg", "length_meas_m", "phi_kpa", "alpha_model_deg"];
    let model = id.model;
    let rows: Vec<Vec<f64>> = id
        .holds
        .iter()
        .map(|h| {
            vec![
                h.direction as f64,
                h.amplitude as f64,
                h.unloading as u8 as f64,
                h.alpha_rad.to_degrees(),
                h.length_m,
                h.phi_pa / 1e3,
                (h.phi_pa / model.c1()).to_degrees(),
            ]
        })
        .collect();
    let trace = Trace { columns: columns.iter().map(|c| c.to_string()).collect(), rows, valves: None };
    write_csv(&dir.join("extensa_identification.csv"), &trace)?;
    let branch = |unloading: bool| -> (Vec<f64>, Vec<f64>) {
        id.holds.iter().filter(|h| h.unloading == unloading).map(|h| (h.phi_pa / 1e3, h.alpha_rad.to_degrees())).unzip()
    };
    let ((xu, yu), (xd, yd)) = (branch(false), branch(true));
    let top = id.holds.iter().map(|h| h.phi_pa).fold(0.0, f64::max);
    plot::lines(
        &dir.join("fig_extensa_identification.png"),
        &[Panel {
            y2_label: String::new(),
            title: format!("Eq. 5 fitted to the loop: k = {:.0} N/m", id.stiffness_n_m),
            x_label: "√(Φc² + Φs²) of the measured pressures (kPa)".into(),
            y_label: "α (deg)".into(),
            series: vec![
                Series::new("loading", xu, yu, Mark::Points),
                Series::new("unloading", xd, yd, Mark::Points),
                Series::new("Eq. 5, identified k", vec![0.0, top / 1e3], vec![0.0, (top / model.c1()).to_degrees()], Mark::Dashed),
            ],
        }],
    )?;
    Ok(s)
}

/// §4.1: the open-loop tracking run (None where `--only` leaves it out).
fn run_tracking(opts: &Options, plan: &Plan, bar: &Bar) -> Result<Option<ex::TrackingResult>> {
    if !wanted(opts, "tracking") {
        return Ok(None);
    }
    let t0 = Instant::now();
    let r = ex::tracking(plan.tracking_s, opts.seed, &opts.extensa, &bar.sink());
    bar.done("ExtenSA open-loop tracking (Fig. 6C)", t0);
    Ok(Some(r?))
}

/// §4.2: the sinusoid runs with 0.5 kg and 0.9 kg.
/// Per payload, the runs over [`Plan::spread_seeds`] seeds (the run's own seed first).
fn run_sinusoids(opts: &Options, plan: &Plan, bar: &Bar) -> Result<Option<Vec<Vec<LoadRun>>>> {
    if !wanted(opts, "sinusoid") {
        return Ok(None);
    }
    let (seed, ov, sink) = (opts.seed, &opts.extensa, bar.sink());
    let t0 = Instant::now();
    let runs = [0.5, 0.9].map(|m| (m, seed + if m < 0.7 { 1 } else { 2 }));
    let r = parallel::grid(runs.len(), plan.spread_seeds as usize, |k, j| {
        Ok(ex::sinusoid(runs[k].0, plan.sinusoid_period_s, 1, spread_seed(runs[k].1, j), ov, &sink)?)
    });
    bar.done("ExtenSA sinusoid estimation (Fig. 7)", t0);
    Ok(Some(r?))
}

/// The `j`-th seed of an experiment's spread over seeds: its own seed first, then seeds far from
/// every other experiment's.
fn spread_seed(seed: u64, j: usize) -> u64 {
    seed.wrapping_add(1000 * j as u64)
}

/// Standard deviation over a run's seeds of one number of its results (NaN for one seed).
fn spread(runs: &[LoadRun], f: impl Fn(&LoadRun) -> f64) -> f64 {
    let xs: Vec<f64> = runs.iter().map(f).collect();
    if xs.len() < 2 {
        return f64::NAN;
    }
    mean_std(&xs).1
}

/// §4.3: the static-load run.
/// Over [`Plan::spread_seeds`] seeds, the run's own seed first.
fn run_static_load(opts: &Options, plan: &Plan, bar: &Bar) -> Result<Option<Vec<LoadRun>>> {
    if !wanted(opts, "static-load") {
        return Ok(None);
    }
    let t0 = Instant::now();
    let sink = bar.sink();
    let r = parallel::units(plan.spread_seeds as usize, |j| {
        Ok(ex::static_load(&plan.static_load, spread_seed(opts.seed + 3, j), &opts.extensa, &sink)?)
    });
    bar.done("ExtenSA static loads (Fig. 8–9)", t0);
    Ok(Some(r?))
}

/// The runs of the trade-off, with the key prefix of each: the rig as shipped (segmented line,
/// heat transfer, 1 kPa quantum, on-off law), the same rig under the saturated proportional duty
/// law, and under the earlier chain (delay line, polytropic gas, 0.1 kPa quantum) with its on-off law.
const TRADEOFF_LAWS: [(&str, &[&str]); 3] = [("", &[]), ("proportional_", dzx::PROPORTIONAL_LAW), ("earlier_chain_", dzx::EARLIER_CHAIN)];

/// §3.3.1's trade-off: the pressure loop holding 80 kPa at each deadzone width, under each of
/// [`TRADEOFF_LAWS`] (every law × width in parallel); one list of points per law.
fn run_tradeoff(opts: &Options, plan: &Plan, bar: &Bar) -> Result<Option<Vec<Vec<DeadzonePoint>>>> {
    if !wanted(opts, "deadzone-tradeoff") {
        return Ok(None);
    }
    let (seed, sink) = (opts.seed + 200, bar.sink());
    // The experiment reports every 1 ms control period; the bar counts 10 ms ones.
    let tenth = |n: u64| sink(n / 10);
    let t0 = Instant::now();
    let widths = &plan.tradeoff.deadzones_kpa;
    let r = parallel::grid(TRADEOFF_LAWS.len(), widths.len(), |l, w| {
        let (_, law) = TRADEOFF_LAWS[l];
        let ov = opts.extensa.with(law.iter().map(|s| s.to_string()));
        let spec = DeadzoneSpec { deadzones_kpa: vec![widths[w]], ..plan.tradeoff.clone() };
        Ok(dzx::tradeoff(&spec, seed, &ov, &tenth)?[0])
    })?;
    bar.done("ExtenSA deadzone trade-off (§3.3.1)", t0);
    Ok(Some(r))
}

/// A sweep of the static-load protocol over one parameter: what it is called and where it goes.
struct SweepSpec {
    /// The `--only` name.
    only: &'static str,
    /// The section's name in `summary.json`.
    name: &'static str,
    title: &'static str,
    /// The swept quantity's key in `summary.json` and the CSV.
    xkey: &'static str,
    xunit: &'static str,
    /// The CSV and figure file stem.
    file: &'static str,
}

const DEADZONE_SWEEP: SweepSpec = SweepSpec {
    only: "deadzone-sweep",
    name: "deadzone_sweep",
    title: "ExtenSA: estimation error against the deadzone width (0.92 kg)",
    xkey: "deadzone_kpa",
    xunit: "kPa",
    file: "extensa_deadzone_sweep",
};

const PAYLOAD_SWEEP: SweepSpec = SweepSpec {
    only: "payload-sweep",
    name: "payload_sweep",
    title: "ExtenSA: estimation error against the payload (2 kPa deadzone)",
    xkey: "payload_kg",
    xunit: "kg",
    file: "extensa_payload_sweep",
};

/// The sweep's runs: for each value, `point` gives the extra overrides and the payload; each
/// point runs `plan.sweep_seeds` seeds (every point × seed in parallel).
fn run_sweep(
    opts: &Options,
    plan: &Plan,
    bar: &Bar,
    sweep: &SweepSpec,
    values: &[f64],
    point: &(dyn Fn(f64) -> (Vec<String>, f64) + Sync),
) -> Result<Option<Vec<Vec<ex::EstimateResult>>>> {
    if !wanted(opts, sweep.only) {
        return Ok(None);
    }
    let (seed, ov, sink) = (opts.seed, &opts.extensa, bar.sink());
    let t0 = Instant::now();
    let r = parallel::grid(values.len(), plan.sweep_seeds as usize, |p, s| {
        let (extra, mass) = point(values[p]);
        let o = ov.with(extra);
        let spec = StaticLoadSpec { loads: vec![(plan.sweep_load.loads[0].0, mass)], ..plan.sweep_load.clone() };
        Ok(ex::static_load(&spec, seed + 100 + s as u64, &o, &sink)?.results[0])
    })?;
    bar.done(&format!("ExtenSA {}", sweep.only), t0);
    Ok(Some(r))
}

/// §4.1's table and trace.
fn tracking_section(t: &ex::TrackingResult, dir: &Path) -> Result<Section> {
    let mut s = Section::new("extensa", "tracking", "ExtenSA: open-loop tracking by Eq. 8 (§4.1, Fig. 6C)");
    s.rows.push(row("rmse_alpha_deg", "RMS error of α (IMU)", "deg", None, t.rmse_alpha_deg));
    s.rows.push(row("rmse_beta_deg", "RMS error of β (IMU, while α* ≥ 15°)", "deg", None, t.rmse_beta_deg));
    s.rows.push(row("rmse_length_mm", "RMS error of L (wire sensor)", "mm", None, t.rmse_length_mm));
    s.rows.push(row("saturated_pct", "time Eq. 8 needed pressures beyond the limits", "%", None, pct(t.saturated_fraction)));
    s.note = "The paper reports \"a moderate tracking performance\" without numbers; the command here is a scripted \
              joystick-like sequence (softpneu::experiments::extensa::JOYSTICK)."
        .into();
    write_csv(&dir.join("extensa_tracking.csv"), &t.trace)?;
    tracking_figure(t, dir)?;
    Ok(s)
}

/// Fig. 6C: command and measurement of α, β and L.
fn tracking_figure(t: &ex::TrackingResult, dir: &Path) -> Result<()> {
    let time = col(&t.trace, "time_s");
    let pair = |cmd: &str, meas: &str, label: &str, unit: &str| Panel {
        y2_label: String::new(),
        title: format!("{label}: command and measurement"),
        x_label: "time (s)".into(),
        y_label: format!("{label} ({unit})"),
        series: vec![
            Series::new("command", time.clone(), col(&t.trace, cmd), Mark::Dashed),
            Series::new("measured", time.clone(), col(&t.trace, meas), Mark::Line),
        ],
    };
    plot::lines(
        &dir.join("fig_extensa_tracking.png"),
        &[
            pair("alpha_cmd_deg", "alpha_meas_deg", "α", "deg"),
            {
                let mut p = pair("beta_cmd_deg", "beta_meas_deg", "β", "deg");
                // β is undefined for a straight arm: shown (and scored) where α* ≥ 15°.
                let a_cmd = col(&t.trace, "alpha_cmd_deg");
                p.title = "β: command and measurement (where α* ≥ 15°)".into();
                for s in p.series.iter_mut() {
                    for (y, a) in s.y.iter_mut().zip(&a_cmd) {
                        if *a < 15.0 {
                            *y = f64::NAN;
                        }
                    }
                    break_wraps(&mut s.y);
                }
                p
            },
            pair("length_cmd_m", "length_meas_m", "L", "m"),
        ],
    )?;
    Ok(())
}

/// §4.2, Fig. 7D: the ΔA error after one loaded period, %, by payload (kg).
const PAPER_SINUSOID_DELTA_A_ERROR_PCT: [(f64, f64); 2] = [(0.5, 8.0), (0.9, 37.0)];

/// §4.3, Fig. 8A, the paper's "around" values, deg: measured α free and with 0.92 kg, and the
/// modelled (Eq. 5) α free and with 0.92 kg.
const PAPER_STATIC_ALPHA_DEG: StaticAngles =
    StaticAngles { measured_free: 60.0, model_free: 52.0, measured_loaded: 56.0, model_loaded: 55.0 };

/// §4.3, Fig. 9B: the ΔA and ΔE errors at 0.92 kg, % ("around 60 %" and "around 20 %").
const PAPER_STATIC_ERROR_PCT: [f64; 2] = [60.0, 20.0];

/// Measured and modelled bending angles, free and loaded, deg.
struct StaticAngles {
    measured_free: f64,
    model_free: f64,
    measured_loaded: f64,
    model_loaded: f64,
}

impl StaticAngles {
    /// ΔA = α_L − α_0 and ΔE = (α_L − α_model,L) − (α_0 − α_model,0), deg (§4.3).
    fn deltas(&self) -> (f64, f64) {
        (self.measured_loaded - self.measured_free, (self.measured_loaded - self.model_loaded) - (self.measured_free - self.model_free))
    }
}

/// §4.2's table and traces.
fn sinusoid_section(seeded: &[Vec<LoadRun>], plan: &Plan, dir: &Path) -> Result<Section> {
    let runs: Vec<LoadRun> = seeded.iter().map(|r| r[0].clone()).collect();
    let mut s = Section::new(
        "extensa",
        "sinusoid",
        format!("ExtenSA: state-change estimation on a sinusoid, period {} s (§4.2, Fig. 7)", plan.sinusoid_period_s),
    );
    let seeds = seeded.first().map_or(0, Vec::len);
    for ((run, over), (tag, (_, paper))) in runs.iter().zip(seeded).zip(["05kg", "09kg"].into_iter().zip(PAPER_SINUSOID_DELTA_A_ERROR_PCT))
    {
        let r = run.results[0];
        let m = r.mass_kg;
        s.rows.push(row(&format!("delta_a_kg_{tag}"), &format!("ΔA estimate, {m} kg, after one loaded period"), "kg", None, r.delta_a_kg));
        s.rows.push(row(&format!("delta_a_error_pct_{tag}"), &format!("ΔA error, {m} kg"), "%", Some(paper), pct(r.delta_a_error())));
        s.rows.push(row(&format!("delta_e_error_pct_{tag}"), &format!("ΔE error, {m} kg"), "%", None, pct(r.delta_e_error())));
        // ΔA and ΔE, as the static loads' spreads (the direct estimator is not read here).
        for (key, what, f) in estimator_errors().into_iter().take(2) {
            let sd = spread(over, |x| pct(f(&x.results[0])));
            s.rows.push(row(&format!("{key}_error_pct_sd_{tag}"), &format!("{what} error, {m} kg: std over {seeds} seeds"), "%", None, sd));
        }
        write_csv(&dir.join(format!("extensa_sinusoid_{tag}.csv")), &run.trace)?;
    }
    s.note = format!("The spreads are over {seeds} seeds of the sensors' noise (the run's own first), on the same identified paper model.");
    sinusoid_figure(&runs, dir)?;
    Ok(s)
}

/// Fig. 7: α and its moving mean, the ΔA estimates and their errors.
fn sinusoid_figure(runs: &[LoadRun], dir: &Path) -> Result<()> {
    let t0 = col(&runs[0].trace, "time_s");
    let mut est = vec![];
    let mut err = vec![];
    for run in runs {
        let t = col(&run.trace, "time_s");
        let m = run.results[0].mass_kg;
        let a = col(&run.trace, "delta_a_kg");
        est.push(Series::new(format!("ΔA estimate, {m} kg hung"), t.clone(), a.clone(), Mark::Line));
        est.push(Series::new(format!("true {m} kg"), t.clone(), col(&run.trace, "payload_kg"), Mark::Dashed));
        err.push(Series::new(format!("ΔA estimate, {m} kg hung"), t, a.iter().map(|x| 100.0 * (x - m).abs() / m).collect(), Mark::Line));
        if let Some(&(_, paper)) = PAPER_SINUSOID_DELTA_A_ERROR_PCT.iter().find(|(pm, _)| (pm - m).abs() < 1e-9) {
            err.push(Series::new(format!("paper, {m} kg (Fig. 7D)"), vec![run.results[0].t_s], vec![paper], Mark::Points));
        }
    }
    plot::lines(
        &dir.join("fig_extensa_sinusoid.png"),
        &[
            Panel {
                y2_label: String::new(),
                title: "α and its moving mean over one period (0.5 kg run)".into(),
                x_label: "time (s)".into(),
                y_label: "α (deg)".into(),
                series: vec![
                    Series::new("command", t0.clone(), col(&runs[0].trace, "alpha_cmd_deg"), Mark::Dashed),
                    Series::new("measured", t0.clone(), col(&runs[0].trace, "alpha_meas_deg"), Mark::Line),
                    Series::new("moving mean", t0, col(&runs[0].trace, "alpha_meas_mean_deg"), Mark::Line),
                ],
            },
            Panel {
                y2_label: String::new(),
                title: "load estimate (ΔA, Eq. 16)".into(),
                x_label: "time (s)".into(),
                y_label: "mass (kg)".into(),
                series: est,
            },
            Panel {
                y2_label: String::new(),
                title: "estimation error".into(),
                x_label: "time (s)".into(),
                y_label: "error (%)".into(),
                series: err,
            },
        ],
    )?;
    Ok(())
}

/// §4.3's table, trace and checks.
fn static_load_section(seeded: &[LoadRun], dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let mut s = Section::new("extensa", "static_load", "ExtenSA: static loads at α = 57°, L = 0.35 m, 2 kPa deadzone (§4.3, Fig. 8–9)");
    let run = &seeded[0];
    let seeds = seeded.len();
    let r0 = run.results[0];
    let paper = PAPER_STATIC_ALPHA_DEG;
    s.rows.push(row("alpha_free_deg", "measured α, free", "deg", Some(paper.measured_free), r0.alpha_free_deg));
    s.rows.push(row("model_alpha_free_deg", "modelled α (Eq. 5), free", "deg", Some(paper.model_free), r0.model_free_deg));
    s.rows.push(row(
        "alpha_loaded_deg",
        &format!("measured α with {} kg", r0.mass_kg),
        "deg",
        Some(paper.measured_loaded),
        r0.alpha_loaded_deg,
    ));
    s.rows.push(row(
        "model_alpha_loaded_deg",
        &format!("modelled α with {} kg", r0.mass_kg),
        "deg",
        Some(paper.model_loaded),
        r0.model_loaded_deg,
    ));
    for (k, r) in run.results.iter().enumerate() {
        let tag = if k == 0 { String::new() } else { format!("_load{}", k + 1) };
        let (pa, pe) = if k == 0 { (Some(PAPER_STATIC_ERROR_PCT[0]), Some(PAPER_STATIC_ERROR_PCT[1])) } else { (None, None) };
        let m = r.mass_kg;
        s.rows.push(row(&format!("delta_a_error_pct{tag}"), &format!("ΔA error, {m} kg"), "%", pa, pct(r.delta_a_error())));
        s.rows.push(row(&format!("delta_e_error_pct{tag}"), &format!("ΔE error, {m} kg"), "%", pe, pct(r.delta_e_error())));
        s.rows.push(row(&format!("direct_error_pct{tag}"), &format!("direct (Eq. 11) error, {m} kg"), "%", None, pct(r.direct_error())));
        s.rows.push(row(&format!("delta_a_kg{tag}"), &format!("ΔA estimate, {m} kg"), "kg", None, r.delta_a_kg));
        s.rows.push(row(&format!("delta_e_kg{tag}"), &format!("ΔE estimate, {m} kg"), "kg", None, r.delta_e_kg));
        s.rows.push(row(&format!("direct_kg{tag}"), &format!("direct estimate, {m} kg"), "kg", None, r.direct_kg));
        for (key, what, f) in estimator_errors() {
            let sd = spread(seeded, |x| pct(f(&x.results[k])));
            s.rows.push(row(&format!("{key}_error_pct_sd{tag}"), &format!("{what} error, {m} kg: std over {seeds} seeds"), "%", None, sd));
        }
    }
    s.note = format!("The spreads are over {seeds} seeds of the sensors' noise (the run's own first), on the same identified paper model.");
    checks.push(Check {
        key: "delta_e_beats_delta_a",
        claim: "ExtenSA: ΔE estimates the load better than ΔA under the 2 kPa deadzone (static loads)",
        holds: run.results.iter().all(|r| r.delta_e_error() < r.delta_a_error()),
    });
    checks.push(Check {
        key: "estimates_positive_under_load",
        claim: "ExtenSA: the ΔA and ΔE estimates are never negative under load (static loads)",
        holds: run.results.iter().all(|r| r.delta_a_kg > 0.0 && r.delta_e_kg > 0.0),
    });
    write_csv(&dir.join("extensa_static_load.csv"), &run.trace)?;
    static_load_figures(seeded, dir)?;
    Ok(s)
}

/// An estimator's relative error of one reading.
type EstimatorError = fn(&ex::EstimateResult) -> f64;

/// The three estimators' relative errors: key stem, name, error.
fn estimator_errors() -> [(&'static str, &'static str, EstimatorError); 3] {
    [
        ("delta_a", "ΔA", ex::EstimateResult::delta_a_error),
        ("delta_e", "ΔE", ex::EstimateResult::delta_e_error),
        ("direct", "direct", ex::EstimateResult::direct_error),
    ]
}

/// Fig. 8–9: the angles, ΔA and ΔE, the estimates over time and the errors by estimator.
fn static_load_figures(seeded: &[LoadRun], dir: &Path) -> Result<()> {
    let run = &seeded[0];
    let r0 = run.results[0];
    let tr = &run.trace;
    let t = col(tr, "time_s");
    let (am, mm) = (col(tr, "alpha_meas_mean_deg"), col(tr, "alpha_model_mean_deg"));
    let free_ok: Vec<bool> = col(tr, "delta_a_kg").iter().map(|x| x.is_finite()).collect();
    let (af, mf) = (r0.alpha_free_deg, r0.model_free_deg);
    let da: Vec<f64> = am.iter().zip(&free_ok).map(|(a, ok)| if *ok { a - af } else { f64::NAN }).collect();
    let de: Vec<f64> = am.iter().zip(&mm).zip(&free_ok).map(|((a, m), ok)| if *ok { (a - m) - (af - mf) } else { f64::NAN }).collect();
    // The paper's "around" values (§4.3), drawn in the last second of the free state and of the
    // first load's window.
    let hung = t.iter().zip(col(tr, "payload_kg")).find(|(_, m)| *m > 0.0).map_or(f64::NAN, |(t, _)| *t);
    let at = vec![hung - 1.0, r0.t_s - 1.0];
    let paper = PAPER_STATIC_ALPHA_DEG;
    let (paper_da, paper_de) = paper.deltas();
    plot::lines(
        &dir.join("fig_extensa_static_load.png"),
        &[
            Panel {
                y2_label: String::new(),
                title: "bending angle: command, measured, modelled (Eq. 5) — Fig. 8A".into(),
                x_label: "time (s)".into(),
                y_label: "α (deg)".into(),
                series: vec![
                    Series::new("command", t.clone(), col(tr, "alpha_cmd_deg"), Mark::Dashed),
                    Series::new("measured", t.clone(), col(tr, "alpha_meas_deg"), Mark::Line),
                    Series::new("modelled", t.clone(), col(tr, "alpha_model_deg"), Mark::Line),
                    Series::new("paper, measured (≈)", at.clone(), vec![paper.measured_free, paper.measured_loaded], Mark::Points),
                    Series::new("paper, modelled (≈)", at.clone(), vec![paper.model_free, paper.model_loaded], Mark::Points),
                ],
            },
            Panel {
                y2_label: String::new(),
                title: "change of angle ΔA and change of model error ΔE — Fig. 8B".into(),
                x_label: "time (s)".into(),
                y_label: "Δα (deg)".into(),
                series: vec![
                    Series::new("ΔA", t.clone(), da, Mark::Line),
                    Series::new("ΔE", t.clone(), de, Mark::Line),
                    Series::new("paper ΔA (≈), 0.92 kg", vec![at[1]], vec![paper_da], Mark::Points),
                    Series::new("paper ΔE (≈), 0.92 kg", vec![at[1]], vec![paper_de], Mark::Points),
                ],
            },
            Panel {
                y2_label: String::new(),
                title: "load estimates — Fig. 9A".into(),
                x_label: "time (s)".into(),
                y_label: "mass (kg)".into(),
                series: vec![
                    Series::new("true payload", t.clone(), col(tr, "payload_kg"), Mark::Dashed),
                    Series::new("ΔA", t.clone(), col(tr, "delta_a_kg"), Mark::Line),
                    Series::new("ΔE", t.clone(), col(tr, "delta_e_kg"), Mark::Line),
                    Series::new("direct (Eq. 11)", t, col(tr, "direct_kg"), Mark::Line),
                ],
            },
        ],
    )?;
    let cats: Vec<String> = ["ΔA", "ΔE", "direct"].iter().map(|c| c.to_string()).collect();
    let groups: Vec<BarGroup> = run
        .results
        .iter()
        .enumerate()
        .map(|(k, r)| BarGroup {
            errors: Some(estimator_errors().iter().map(|(_, _, f)| spread(seeded, |x| pct(f(&x.results[k])))).collect()),
            label: format!("softpneu, {} kg", r.mass_kg),
            values: estimator_errors().iter().map(|(_, _, f)| pct(f(r))).collect(),
        })
        .collect();
    plot::bars(
        &dir.join("fig_extensa_estimator_errors.png"),
        &format!("load-estimation error by estimator — Fig. 9B (bars: ± 1 std over {} seeds)", seeded.len()),
        "error (%)",
        &cats,
        &groups,
        Some(("paper, 0.92 kg", &[PAPER_STATIC_ERROR_PCT[0], PAPER_STATIC_ERROR_PCT[1], f64::NAN])),
    )?;
    Ok(())
}

/// A sweep's table (mean errors over the seeds at each value), CSV and figure.
fn sweep_section(sweep: &SweepSpec, xs: &[f64], res: &[Vec<ex::EstimateResult>], plan: &Plan, dir: &Path) -> Result<Section> {
    let SweepSpec { name, title, xkey, xunit, file, .. } = *sweep;
    let mut s = Section::new("extensa", name, title);
    let stat = |f: &dyn Fn(&ex::EstimateResult) -> f64| -> Vec<f64> {
        res.iter().map(|rs| mean_std(&rs.iter().map(f).collect::<Vec<_>>()).0).collect()
    };
    let a = stat(&|r| pct(r.delta_a_error()));
    let e = stat(&|r| pct(r.delta_e_error()));
    // The spread over the seeds of each point: mean ± 1 std, drawn as error bars.
    let spread = |f: &dyn Fn(&ex::EstimateResult) -> f64| -> (Vec<f64>, Vec<f64>) {
        res.iter()
            .map(|rs| {
                let (m, sd) = mean_std(&rs.iter().map(f).collect::<Vec<_>>());
                (m - sd, m + sd)
            })
            .unzip()
    };
    let (a_lo, a_hi) = spread(&|r| pct(r.delta_a_error()));
    let (e_lo, e_hi) = spread(&|r| pct(r.delta_e_error()));
    let akg = stat(&|r| r.delta_a_kg);
    let ekg = stat(&|r| r.delta_e_kg);
    for (k, x) in xs.iter().enumerate() {
        s.rows.push(row(&format!("delta_a_error_pct_at_{}", fmt_key(*x)), &format!("ΔA error at {} {xunit}", short(*x)), "%", None, a[k]));
        s.rows.push(row(&format!("delta_e_error_pct_at_{}", fmt_key(*x)), &format!("ΔE error at {} {xunit}", short(*x)), "%", None, e[k]));
    }
    s.arrays = vec![
        (xkey.to_string(), xs.to_vec()),
        ("delta_a_error_pct".into(), a.clone()),
        ("delta_e_error_pct".into(), e.clone()),
        ("delta_a_kg".into(), akg.clone()),
        ("delta_e_kg".into(), ekg.clone()),
    ];
    s.note = format!("Not in the papers. Mean over {} seed(s) per point.", plan.sweep_seeds);
    let trace = Trace {
        columns: vec![xkey.into(), "delta_a_error_pct".into(), "delta_e_error_pct".into(), "delta_a_kg".into(), "delta_e_kg".into()],
        rows: (0..xs.len()).map(|k| vec![xs[k], a[k], e[k], akg[k], ekg[k]]).collect(),
        valves: None,
    };
    write_csv(&dir.join(format!("{file}.csv")), &trace)?;
    plot::lines(
        &dir.join(format!("fig_{file}.png")),
        &[Panel {
            y2_label: String::new(),
            title: title.into(),
            x_label: format!("{} ({xunit})", xkey.split('_').next().unwrap_or(xkey)),
            y_label: format!("estimation error (%), mean ± 1 std of {} seeds", plan.sweep_seeds),
            series: vec![
                Series::new("ΔA", xs.to_vec(), a.clone(), Mark::Line),
                Series::new("ΔA", xs.to_vec(), a, Mark::Points).with_band(a_lo, a_hi),
                Series::new("ΔE", xs.to_vec(), e.clone(), Mark::Line),
                Series::new("ΔE", xs.to_vec(), e, Mark::Points).with_band(e_lo, e_hi),
            ],
        }],
    )?;
    Ok(s)
}

/// The deadzone sweep's section and its checks (ΔA and ΔE agree without a deadzone).
fn deadzone_section(res: &[Vec<ex::EstimateResult>], plan: &Plan, dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let s = sweep_section(&DEADZONE_SWEEP, &plan.deadzones_kpa, res, plan, dir)?;
    let gap = |k: usize| {
        let (a, e) = (
            mean_std(&res[k].iter().map(|r| r.delta_a_kg).collect::<Vec<_>>()).0,
            mean_std(&res[k].iter().map(|r| r.delta_e_kg).collect::<Vec<_>>()).0,
        );
        (e - a).abs() / e.abs().max(1e-9)
    };
    let at = |v: f64| plan.deadzones_kpa.iter().position(|d| (*d - v).abs() < 1e-9);
    if let (Some(z), Some(two)) = (at(0.0), at(2.0)) {
        checks.push(Check {
            key: "estimators_agree_without_deadzone",
            claim: "ExtenSA: ΔA and ΔE come together as the deadzone goes to 0 (their gap at 0 kPa is under half that at 2 kPa)",
            holds: gap(z) < 0.5 * gap(two),
        });
    }
    checks.push(Check {
        key: "estimates_positive_deadzone_sweep",
        claim: "ExtenSA: ΔA and ΔE are never negative under load (deadzone sweep)",
        holds: res.iter().flatten().all(|r| r.delta_a_kg > 0.0 && r.delta_e_kg > 0.0),
    });
    Ok(s)
}

/// The payload sweep's section and its check.
fn payload_section(res: &[Vec<ex::EstimateResult>], plan: &Plan, dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let s = sweep_section(&PAYLOAD_SWEEP, &plan.payloads_kg, res, plan, dir)?;
    checks.push(Check {
        key: "estimates_positive_payload_sweep",
        claim: "ExtenSA: ΔA and ΔE are never negative under load (payload sweep)",
        holds: res.iter().flatten().all(|r| r.delta_a_kg > 0.0 && r.delta_e_kg > 0.0),
    });
    Ok(s)
}

/// The sensor precision the ExtenSA paper gives (§3.3.1: "around 1 KPa"), kPa.
const PAPER_SENSOR_PRECISION_KPA: f64 = 1.0;

/// One duty law's trade-off columns over the deadzone widths.
struct LawColumns {
    /// Key prefix ("" for the default law).
    prefix: &'static str,
    /// True p-p, kPa.
    osc: Vec<f64>,
    /// Openings per second per chamber.
    opn: Vec<f64>,
    /// Mean |p − setpoint|, kPa.
    err: Vec<f64>,
    /// Mean pressure, kPa.
    mean: Vec<f64>,
}

impl LawColumns {
    fn new(prefix: &'static str, pts: &[DeadzonePoint]) -> Self {
        let f = |g: fn(&DeadzonePoint) -> f64| pts.iter().map(g).collect();
        Self {
            prefix,
            osc: f(|p| p.oscillation_kpa),
            opn: f(|p| p.openings_per_s),
            err: f(|p| p.steady_error_kpa),
            mean: f(|p| p.mean_pressure_kpa),
        }
    }
}

/// §3.3.1's trade-off: table, CSV, figure and the claims that can be checked on it (on the rig as
/// shipped, `laws[0]`; the other runs of [`TRADEOFF_LAWS`] are reported beside it).
fn tradeoff_section(laws: &[Vec<DeadzonePoint>], spec: &DeadzoneSpec, dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let mut s = Section::new(
        "extensa",
        "deadzone_tradeoff",
        format!("ExtenSA: the pressure loop holding {} kPa against the deadzone width (§3.3.1)", short(spec.setpoint_kpa)),
    );
    let xs: Vec<f64> = laws[0].iter().map(|p| p.deadzone_kpa).collect();
    let cols: Vec<LawColumns> = TRADEOFF_LAWS.iter().zip(laws).map(|((prefix, ..), pts)| LawColumns::new(prefix, pts)).collect();
    s.arrays.push(("deadzone_kpa".into(), xs.clone()));
    for LawColumns { prefix, osc, opn, err, mean } in &cols {
        let law = match *prefix {
            "" => "",
            "proportional_" => "proportional law, ",
            _ => "earlier chain, ",
        };
        for (k, x) in xs.iter().enumerate() {
            let (key, at) = (fmt_key(*x), short(*x));
            s.rows.push(row(&format!("{prefix}oscillation_kpa_at_{key}"), &format!("{law}true p-p at {at} kPa"), "kPa", None, osc[k]));
            s.rows.push(row(
                &format!("{prefix}openings_per_s_at_{key}"),
                &format!("{law}valve openings/s/chamber at {at} kPa"),
                "1/s",
                None,
                opn[k],
            ));
            s.rows.push(row(
                &format!("{prefix}steady_error_kpa_at_{key}"),
                &format!("{law}steady error (mean abs.) at {at} kPa"),
                "kPa",
                None,
                err[k],
            ));
        }
        s.arrays.push((format!("{prefix}oscillation_kpa"), osc.clone()));
        s.arrays.push((format!("{prefix}openings_per_s"), opn.clone()));
        s.arrays.push((format!("{prefix}steady_error_kpa"), err.clone()));
        s.arrays.push((format!("{prefix}mean_pressure_kpa"), mean.clone()));
    }
    let at = |v: f64| xs.iter().position(|d| (*d - v).abs() < 1e-9);
    let precision = PAPER_SENSOR_PRECISION_KPA;
    let LawColumns { osc, opn, err, .. } = &cols[0];
    let LawColumns { osc: p_osc, .. } = &cols[1];
    s.note = format!(
        "The rig as shipped (segmented line, heat transfer, 1 kPa sensor quantum, the on-off law), {} s to settle, then {} \
         s of steady window sampled every 1 ms; the deadzone in the scenario's width convention (half-width by default). \
         The paper gives no numbers, only the trade-off. `proportional_` keys: the same rig under the saturated \
         proportional duty law ({}), the reading of \"on-off PWM\" that the rig does not ship; {}. `earlier_chain_` keys: \
         the earlier delay line and polytropic gas ({}) with the on-off law. The law, not the chain, decides whether the \
         oscillation emerges (docs/pneumatics.md, \"The deadzone trade-off\").",
        short(spec.settle_s),
        short(spec.window_s),
        dzx::PROPORTIONAL_LAW.join(", "),
        match at(0.0) {
            Some(z) if p_osc[z] <= precision =>
                format!("under it the oscillation at 0 kPa stays below the sensor's precision ({:.2} kPa p-p)", p_osc[z]),
            Some(z) => format!("under it the true p-p at 0 kPa is {:.2} kPa", p_osc[z]),
            None => "no run at 0 kPa".to_string(),
        },
        dzx::EARLIER_CHAIN.join(", "),
    );
    if let (Some(z), Some(two)) = (at(0.0), at(2.0)) {
        checks.push(Check {
            key: "limit_cycle_without_deadzone",
            claim: "ExtenSA: without a deadzone the true pressure oscillates by over twice the sensor's 1 kPa precision (§3.3.1)",
            holds: osc[z] > 2.0 * precision,
        });
        checks.push(Check {
            key: "steady_at_2kpa_deadzone",
            claim: "ExtenSA: at the paper's 2 kPa deadzone the true pressure holds within the sensor's precision (§3.3.1)",
            holds: osc[two] < precision,
        });
        checks.push(Check {
            key: "valves_quiet_at_2kpa_deadzone",
            claim: "ExtenSA: at 2 kPa the valves open under a tenth as often as without a deadzone (§3.3.1)",
            holds: opn[two] < opn[z] / 10.0,
        });
        checks.push(Check {
            key: "steady_error_grows_with_deadzone",
            claim: "ExtenSA: the steady error grows with the deadzone (over 1 kPa more at 2 kPa than at 0; §3.3.1)",
            holds: err[two] > err[z] + 1.0,
        });
    }
    let mut columns = vec!["deadzone_kpa".to_string()];
    for LawColumns { prefix, .. } in &cols {
        for c in ["oscillation_kpa", "openings_per_s", "steady_error_kpa", "mean_pressure_kpa"] {
            columns.push(format!("{prefix}{c}"));
        }
    }
    let rows = (0..xs.len())
        .map(|k| {
            let mut r = vec![xs[k]];
            for LawColumns { osc, opn, err, mean, .. } in &cols {
                r.extend([osc[k], opn[k], err[k], mean[k]]);
            }
            r
        })
        .collect();
    write_csv(&dir.join("extensa_deadzone_tradeoff.csv"), &Trace { columns, rows, valves: None })?;
    let x_label = "deadzone (kPa)".to_string();
    let mut kpa = Vec::new();
    let mut activity = Vec::new();
    for LawColumns { prefix, osc, opn, err, .. } in &cols {
        let law = match *prefix {
            "" => "rig as shipped (on-off law)",
            "proportional_" => "proportional law",
            _ => "earlier chain, on-off law",
        };
        kpa.push(Series::new(format!("p-p, {law}"), xs.clone(), osc.clone(), Mark::Line));
        kpa.push(Series::new(format!("p-p, {law}"), xs.clone(), osc.clone(), Mark::Points));
        kpa.push(Series::new(format!("steady error, {law}"), xs.clone(), err.clone(), Mark::Line));
        kpa.push(Series::new(format!("steady error, {law}"), xs.clone(), err.clone(), Mark::Points));
        activity.push(Series::new(law, xs.clone(), opn.clone(), Mark::Line));
        activity.push(Series::new(law, xs.clone(), opn.clone(), Mark::Points));
    }
    kpa.push(Series::new("sensor precision (paper)", xs.clone(), vec![precision; xs.len()], Mark::Dashed));
    plot::lines(
        &dir.join("fig_extensa_deadzone_tradeoff.png"),
        &[
            Panel {
                title: "true chamber pressure: oscillation (p-p) and steady error".into(),
                x_label: x_label.clone(),
                y_label: "kPa".into(),
                y2_label: String::new(),
                series: kpa,
            },
            Panel {
                title: "valve activity (inlet + outlet)".into(),
                x_label,
                y_label: "openings per second per chamber".into(),
                y2_label: String::new(),
                series: activity,
            },
        ],
    )?;
    Ok(s)
}

/// Breaks a wrapped angle's line where it jumps by more than 180° (a NaN gap instead of a
/// vertical stroke across the panel).
fn break_wraps(y: &mut [f64]) {
    for k in (1..y.len()).rev() {
        if (y[k] - y[k - 1]).abs() > 180.0 {
            y[k] = f64::NAN;
        }
    }
}

/// A number rounded to 3 decimals, without trailing zeros: 0.6000000000000001 → "0.6".
fn short(x: f64) -> String {
    format!("{}", (x * 1000.0).round() / 1000.0)
}

/// A number as a JSON-key fragment: 0.5 → "0_5", 2 → "2".
fn fmt_key(x: f64) -> String {
    short(x).replace('.', "_")
}

// ---------------------------------------------------------------- BHA

/// Table II's columns per segment (LM, then CELM), in the order of `CvRow::{lm, celm}`.
const TABLE2_COLUMNS: [&str; 8] = [
    "lm_train_mbar",
    "lm_train_sd_mbar",
    "lm_test_mbar",
    "lm_test_sd_mbar",
    "celm_train_mbar",
    "celm_train_sd_mbar",
    "celm_test_mbar",
    "celm_test_sd_mbar",
];

/// Table II as the paper gives it, per segment in the order of [`TABLE2_COLUMNS`], mbar.
const TABLE2_PAPER: [[f64; 8]; 3] = [
    [48.9, 0.8, 52.7, 4.8, 27.8, 1.7, 36.5, 7.6],
    [74.9, 3.1, 83.0, 13.9, 46.0, 2.9, 61.7, 11.0],
    [74.7, 0.6, 78.4, 5.2, 41.4, 1.6, 54.6, 5.3],
];

/// The BHA experiments, in sequence (each needs the one before): the collection, the model fits
/// and Table II, the convergence and the resting postures, the interaction.
fn bha_experiments(opts: &Options, plan: &Plan, bar: &Bar) -> Outcome {
    if !wanted(opts, "bha") {
        return Ok((Vec::new(), Vec::new()));
    }
    let ov = &opts.bha;
    let seed = opts.seed;
    let sink = bar.sink();
    let dir = &opts.out;
    let (mut sections, mut checks) = (Vec::new(), Vec::new());

    // Data collection (§V-A).
    let t0 = Instant::now();
    let cov = ov.with(plan.collect.iter().cloned());
    let samples = bx::collection(seed, &cov, &sink)?;
    bar.done(&format!("BHA data collection ({} samples)", samples.len()), t0);
    write_csv(&dir.join("bha_collection.csv"), &softpneu::protocol::samples_trace(&samples))?;
    let reference = softpneu::Model::new(ov.scenario("bha")?)?;
    sections.push(collection_section(&samples, &reference));

    // Table II.
    let t0 = Instant::now();
    let (cv, fitted) = rayon::join(
        || bx::table2(&samples, &reference),
        || rayon::join(|| bx::fit(&samples, &reference, ModelKind::Linear), || bx::fit(&samples, &reference, ModelKind::Celm)),
    );
    let cv = cv?;
    let (lm, celm) = (fitted.0?, fitted.1?);
    bar.done("BHA cross-validation (Table II) and model fits", t0);
    sections.push(table2_section(&cv, &samples, dir, &mut checks)?);

    // Fig. 5, and the resting errors (threshold T), in parallel.
    let t0 = Instant::now();
    let (conv, rest) = rayon::join(
        || bx::convergence(&plan.convergence, &lm, &celm, seed + 10, ov, &sink),
        || bx::resting_errors(&celm, plan.resting_postures, plan.resting_settle_s, seed + 20, ov, &sink),
    );
    let (conv, rest) = (conv?, rest?);
    bar.done("BHA convergence (Fig. 5) and resting postures (§VI-A)", t0);
    sections.push(convergence_section(&conv, plan, dir, &mut checks)?);
    sections.push(threshold_section(&rest, plan, dir)?);

    // Fig. 8: interaction, compliant (threshold T from the resting errors) and plain.
    let t0 = Instant::now();
    // From a posture held at 30 % of each chamber's range, and from the paper's relaxed,
    // deflated start (module docs of `interaction_section`).
    let ((comp, plain), comp0) = rayon::join(
        || {
            rayon::join(
                || bx::interaction(&celm, rest.threshold_mbar, INTERACTION_HOLD, seed + 30, ov, &sink),
                || bx::interaction(&celm, f64::INFINITY, INTERACTION_HOLD, seed + 30, ov, &sink),
            )
        },
        || bx::interaction(&celm, rest.threshold_mbar, 0.0, seed + 30, ov, &sink),
    );
    let runs = Interaction { comp: comp?, plain: plain?, comp_deflated: comp0? };
    bar.done("BHA interaction (Fig. 8)", t0);
    sections.push(interaction_section(&runs, dir, &mut checks)?);
    Ok((sections, checks))
}

/// §V-A and Table I: the lengths the collection covered.
fn collection_section(samples: &[Sample], reference: &softpneu::Model) -> Section {
    let segments = reference.chambers() / 3;
    let mut s = Section::new("bha", "collection", "BHA: data collection (§V-A, Table I)");
    let table1 = [(0.17, 0.32), (0.16, 0.33), (0.16, 0.32)];
    for seg in 0..segments {
        let ls: Vec<f64> = samples.iter().filter(|x| x.segment == seg).flat_map(|x| x.length_m).collect();
        let lo = ls.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = ls.iter().cloned().fold(0.0, f64::max);
        let p = table1.get(seg).copied();
        s.rows.push(row(
            &format!("segment{}_length_min_m", seg + 1),
            &format!("segment {} shortest chamber length", seg + 1),
            "m",
            p.map(|p| p.0),
            lo,
        ));
        s.rows.push(row(
            &format!("segment{}_length_max_m", seg + 1),
            &format!("segment {} longest chamber length", seg + 1),
            "m",
            p.map(|p| p.1),
            hi,
        ));
    }
    s.rows.push(row("samples", "equilibrium samples (all segments)", "", Some(1875.0), samples.len() as f64));
    s
}

/// Table II: the cross-validated errors, their CSV and the check that CELM beats LM.
fn table2_section(cv: &[bx::CvRow], samples: &[Sample], dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let mut s = Section::new("bha", "table2", "BHA: 5-fold cross-validated inverse-equilibrium errors, Eq. 6 (Table II)");
    let mut t2 =
        Trace { columns: std::iter::once("segment").chain(TABLE2_COLUMNS).map(String::from).collect(), rows: vec![], valves: None };
    for r in cv {
        let p = TABLE2_PAPER.get(r.segment - 1);
        let g = r.segment;
        let vals = [r.lm, r.celm].concat();
        for (k, name) in TABLE2_COLUMNS.iter().enumerate() {
            let what = format!(
                "segment {g}: {} {} error{}",
                if k < 4 { "LM" } else { "CELM" },
                if k % 4 < 2 { "train" } else { "test" },
                if k % 2 == 1 { " (std over folds)" } else { "" }
            );
            s.rows.push(row(&format!("segment{g}_{name}"), &what, "mbar", p.map(|p| p[k]), vals[k]));
        }
        let mut line = vec![g as f64];
        line.extend_from_slice(&vals);
        t2.rows.push(line);
    }
    s.note = format!("Folds: one per collection trial ({}).", samples.iter().map(|s| s.trial).max().map_or(0, |t| t + 1));
    write_csv(&dir.join("bha_table2.csv"), &t2)?;
    checks.push(Check {
        key: "celm_beats_lm_every_segment",
        claim: "BHA: the constrained ELM has a lower cross-validated test error than the linear model on every segment",
        holds: cv.iter().all(|r| r.celm[2] < r.lm[2]),
    });
    table2_figure(cv, dir)?;
    Ok(s)
}

/// Table II as bars: the test errors, softpneu beside the paper.
fn table2_figure(cv: &[bx::CvRow], dir: &Path) -> Result<()> {
    let cats: Vec<String> = cv.iter().map(|r| format!("segment {}", r.segment)).collect();
    let paper = |k: usize| -> Vec<f64> { cv.iter().map(|r| TABLE2_PAPER.get(r.segment - 1).map_or(f64::NAN, |p| p[k])).collect() };
    plot::bars(
        &dir.join("fig_bha_table2.png"),
        "cross-validated test error (Eq. 6) — Table II",
        "test error (mbar), mean ± 1 std over the folds",
        &cats,
        &[
            BarGroup {
                errors: Some(cv.iter().map(|r| r.lm[3]).collect()),
                label: "LM, softpneu".into(),
                values: cv.iter().map(|r| r.lm[2]).collect(),
            },
            BarGroup { errors: Some(paper(3)), label: "LM, paper".into(), values: paper(2) },
            BarGroup {
                errors: Some(cv.iter().map(|r| r.celm[3]).collect()),
                label: "CELM, softpneu".into(),
                values: cv.iter().map(|r| r.celm[2]).collect(),
            },
            BarGroup { errors: Some(paper(7)), label: "CELM, paper".into(), values: paper(6) },
        ],
        None,
    )?;
    Ok(())
}

/// §V-C: CELM converges faster than LM in 68.25 % of the sample postures over all tube sizes,
/// and in 82.22 % at ε = 0.35 cm (the paper gives Fig. 5 itself as a plot).
const PAPER_CELM_FASTER_PCT: f64 = 68.25;
const PAPER_CELM_FASTER_PCT_AT_0_35CM: f64 = 82.22;

/// Fig. 5: the convergence times per controller and tube, their CSVs and the check that the
/// feed-forward helps.
fn convergence_section(conv: &bx::ConvergenceResult, plan: &Plan, dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let c = &plan.convergence;
    let mut s = Section::new(
        "bha",
        "convergence",
        format!(
            "BHA: convergence time of the length controller, {} postures × {} runs, t_end {} s (Fig. 5)",
            c.postures, c.repetitions, c.t_end_s
        ),
    );
    for (e, eps) in conv.eps_m.iter().enumerate() {
        let cm = (eps * 1e5).round() / 1e3;
        for (k, name) in CONTROLLERS.iter().enumerate() {
            let label = ["PID alone", "LM + PID", "CELM + PID"][k];
            s.rows.push(row(
                &format!("{name}_mean_s_at_{}cm", fmt_key(cm)),
                &format!("{label}, ε = {cm} cm: mean time"),
                "s",
                None,
                conv.mean_s(k, e),
            ));
            s.rows.push(row(
                &format!("{name}_converged_at_{}cm", fmt_key(cm)),
                &format!("{label}, ε = {cm} cm: runs converged"),
                "",
                None,
                conv.converged[k][e] as f64,
            ));
        }
        let paper = if (cm - 0.35).abs() < 1e-9 { Some(PAPER_CELM_FASTER_PCT_AT_0_35CM) } else { None };
        s.rows.push(row(
            &format!("celm_faster_pct_at_{}cm", fmt_key(cm)),
            &format!("CELM faster than LM, ε = {cm} cm"),
            "% of runs",
            paper,
            conv.celm_faster_pct[e],
        ));
    }
    let overall = mean_std(&conv.celm_faster_pct).0;
    s.rows.push(row("celm_faster_pct", "CELM faster than LM, all tube sizes", "% of runs", Some(PAPER_CELM_FASTER_PCT), overall));
    s.arrays = vec![("eps_m".into(), conv.eps_m.clone())];
    for (k, name) in CONTROLLERS.iter().enumerate() {
        s.arrays.push((format!("{name}_mean_s"), (0..conv.eps_m.len()).map(|e| conv.mean_s(k, e)).collect()));
    }
    s.note = format!(
        "t_end is the paper's {} s. Runs that never settle count as t_end (censored: the mean is then a lower bound, and \
         the figure marks it); a run in which neither LM nor CELM settles is not one in which CELM was faster. The paper \
         gives Fig. 5 as a plot; its percentages are quoted.",
        c.t_end_s
    );
    let mut runs = Trace { columns: vec!["controller".into(), "eps_m".into(), "run".into(), "time_s".into()], rows: vec![], valves: None };
    for k in 0..3 {
        for (e, eps) in conv.eps_m.iter().enumerate() {
            for (r, t) in conv.times_s[k][e].iter().enumerate() {
                runs.rows.push(vec![k as f64, *eps, r as f64, *t]);
            }
        }
    }
    write_csv(&dir.join("bha_convergence_runs.csv"), &runs)?;
    write_csv(&dir.join("bha_convergence_trace.csv"), &conv.trace)?;
    let over_tubes = |k: usize| mean_std(&(0..conv.eps_m.len()).map(|e| conv.mean_s(k, e)).collect::<Vec<_>>()).0;
    let faster = over_tubes(1) < over_tubes(0) && over_tubes(2) < over_tubes(0);
    checks.push(Check {
        key: "ff_pid_faster_than_pid",
        claim: "BHA: feed-forward + PID (LM and CELM) converges faster than the PID alone (mean over the tube sizes)",
        holds: faster,
    });
    convergence_figure(conv, c.t_end_s, dir)?;
    Ok(s)
}

/// Fig. 5: mean convergence time against the tube size, and the first posture's error. A run
/// that never settles counts as t_end (censored): a mean over such runs is a lower bound, drawn
/// as a dot, the bands are cut at t_end, and the legend says how many runs settled.
fn convergence_figure(conv: &bx::ConvergenceResult, t_end_s: f64, dir: &Path) -> Result<()> {
    let eps_cm: Vec<f64> = conv.eps_m.iter().map(|e| e * 100.0).collect();
    let ct = &conv.trace;
    let tt = col(ct, "time_s");
    let runs = conv.times_s.first().and_then(|c| c.first()).map_or(0, Vec::len);
    let mut series = Vec::new();
    let settled: Vec<usize> = (0..3).map(|k| conv.converged[k].iter().sum()).collect();
    for (k, l) in ["PID alone", "LM + PID", "CELM + PID"].iter().enumerate() {
        let label = l.to_string();
        let (lo, hi): (Vec<f64>, Vec<f64>) = (0..eps_cm.len())
            .map(|e| {
                let (m, sd) = mean_std(&conv.times_s[k][e]);
                ((m - sd).max(0.0), (m + sd).min(t_end_s))
            })
            .unzip();
        series
            .push(Series::new(label, eps_cm.clone(), (0..eps_cm.len()).map(|e| conv.mean_s(k, e)).collect(), Mark::Line).with_band(lo, hi));
    }
    let (cx, cy): (Vec<f64>, Vec<f64>) = (0..3)
        .flat_map(|k| (0..eps_cm.len()).map(move |e| (k, e)))
        .filter(|&(k, e)| conv.converged[k][e] < runs)
        .map(|(k, e)| (eps_cm[e], conv.mean_s(k, e)))
        .unzip();
    series.push(Series::new("censored (mean ≥)", cx, cy, Mark::Points));
    series.push(Series::new(
        format!("t_end = {t_end_s} s"),
        vec![eps_cm.first().copied().unwrap_or(0.0), eps_cm.last().copied().unwrap_or(1.0)],
        vec![t_end_s; 2],
        Mark::Dashed,
    ));
    plot::lines(
        &dir.join("fig_bha_convergence.png"),
        &[
            Panel {
                y2_label: String::new(),
                title: format!(
                    "Fig. 5: convergence time against tube size; settled PID {}, LM {}, CELM {} of {}; CELM faster {:.0} % (paper {PAPER_CELM_FASTER_PCT} %)",
                    settled[0],
                    settled[1],
                    settled[2],
                    runs * eps_cm.len(),
                    mean_std(&conv.celm_faster_pct).0
                ),
                x_label: "tube size ε (cm)".into(),
                y_label: "time (s), mean ± 1 std of the runs".into(),
                series,
            },
            Panel {
                y2_label: String::new(),
                title: "largest chamber-length error, first posture".into(),
                x_label: "time (s)".into(),
                y_label: "error (m)".into(),
                series: vec![
                    Series::new("PID alone", tt.clone(), col(ct, "error_none_m"), Mark::Line),
                    Series::new("LM + PID", tt.clone(), col(ct, "error_lm_m"), Mark::Line),
                    Series::new("CELM + PID", tt.clone(), col(ct, "error_celm_m"), Mark::Line),
                    Series::new(
                        "ε = 0.35 cm",
                        vec![tt.first().copied().unwrap_or(0.0), tt.last().copied().unwrap_or(1.0)],
                        vec![0.0035; 2],
                        Mark::Dashed,
                    ),
                ],
            },
        ],
    )?;
    Ok(())
}

/// §VI-A: the resting errors and the threshold T derived from them.
fn threshold_section(rest: &bx::RestingResult, plan: &Plan, dir: &Path) -> Result<Section> {
    let mut s = Section::new(
        "bha",
        "threshold",
        format!("BHA: resting model error of {} postures and the threshold T (§VI-A)", plan.resting_postures),
    );
    let [mean, sd, min, max] = rest.stats;
    s.rows.push(row("resting_error_mean_mbar", "resting error |p − p̂(l)| (Eq. 6 term), mean", "mbar", Some(44.4), mean));
    s.rows.push(row("resting_error_sd_mbar", "resting error, standard deviation", "mbar", Some(8.9), sd));
    s.rows.push(row("resting_error_min_mbar", "resting error, minimum", "mbar", Some(29.1), min));
    s.rows.push(row("resting_error_max_mbar", "resting error, maximum", "mbar", Some(58.7), max));
    s.rows.push(row("threshold_mbar", "threshold T = mean + 2σ", "mbar", Some(60.0), rest.threshold_mbar));
    s.arrays = vec![("resting_errors_mbar".into(), rest.errors_mbar.clone())];
    s.note = "Per posture: the largest segment's error (what the compliant mode compares with T), CELM + PID, \
              averaged over the last 2 s of the hold."
        .into();
    write_csv(
        &dir.join("bha_resting_errors.csv"),
        &Trace {
            columns: vec!["posture".into(), "error_mbar".into()],
            rows: rest.errors_mbar.iter().enumerate().map(|(k, e)| vec![k as f64, *e]).collect(),
            valves: None,
        },
    )?;
    resting_figure(rest, dir)?;
    Ok(s)
}

/// §VI-A: the resting error per posture against T.
fn resting_figure(rest: &bx::RestingResult, dir: &Path) -> Result<()> {
    let idx: Vec<f64> = (0..rest.errors_mbar.len()).map(|k| (k + 1) as f64).collect();
    let ends = vec![1.0, idx.len().max(1) as f64];
    plot::lines(
        &dir.join("fig_bha_resting_errors.png"),
        &[Panel {
            y2_label: String::new(),
            title: "resting model error per posture and the threshold T".into(),
            x_label: "posture".into(),
            y_label: "error (mbar)".into(),
            series: vec![
                Series::new("resting error", idx, rest.errors_mbar.clone(), Mark::Points),
                Series::new(
                    format!("T = {:.1} mbar (mean + 2σ)", rest.threshold_mbar),
                    ends.clone(),
                    vec![rest.threshold_mbar; 2],
                    Mark::Dashed,
                ),
                Series::new("paper's T = 60 mbar", ends, vec![60.0; 2], Mark::Dashed),
            ],
        }],
    )?;
    Ok(())
}

/// The held posture of the interaction experiment, a fraction of each chamber's pressure range.
const INTERACTION_HOLD: f64 = 0.3;

/// The interaction runs: compliant and plain from the held posture, and the compliant mode from
/// the paper's relaxed, deflated start (where it never adapts, it is the plain controller).
struct Interaction {
    comp: bx::InteractionRun,
    plain: bx::InteractionRun,
    comp_deflated: bx::InteractionRun,
}

/// Fig. 8: what each push did in the compliant and the plain run, from the held posture (the
/// check) and from the paper's deflated start (reported beside it), their traces and the check
/// that the compliant mode yields and holds.
fn interaction_section(runs: &Interaction, dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let mut s =
        Section::new("bha", "interaction", "BHA: a hand moves the tip twice, active compliant mode vs plain length control (Fig. 8)");
    let (comp, plain) = (&runs.comp, &runs.plain);
    for (tag, start, run) in
        [("compliant", "", comp), ("plain", "", plain), ("deflated_compliant", ", deflated start", &runs.comp_deflated)]
    {
        let name = tag.trim_start_matches("deflated_");
        for (k, p) in run.pushes.iter().enumerate() {
            let j = k + 1;
            s.rows.push(row(&format!("{tag}_push{j}_moved_cm"), &format!("{name}{start}: move {j} moved the tip"), "cm", None, p.moved_cm));
            s.rows.push(row(
                &format!("{tag}_push{j}_kept_pct"),
                &format!("{name}{start}: move {j}'s displacement kept until the next move/end"),
                "%",
                None,
                p.kept_pct,
            ));
            s.rows.push(row(
                &format!("{tag}_push{j}_drift_after_mm"),
                &format!("{name}{start}: drift from 3 s after move {j} on"),
                "mm",
                None,
                p.drift_after_mm,
            ));
        }
        s.rows.push(row(
            &format!("{tag}_adapting_s"),
            &format!("{name}{start}: time with the set-point adapting"),
            "s",
            None,
            run.adapting_s,
        ));
        s.rows.push(row(
            &format!("{tag}_max_error_mbar"),
            &format!("{name}{start}: largest model error seen (T = {:.1} mbar)", comp.threshold_mbar),
            "mbar",
            None,
            run.max_error_mbar,
        ));
    }
    s.note = format!(
        "The arm starts at rest, settled, and is held from t = 0; the hand grips the tip at ≈ 11 s and ≈ 45 s as in Fig. 8. \
         The check is on the start held at {:.0} % of each chamber's range. From the paper's relaxed, deflated start the \
         largest error the compliant mode sees is {:.1} mbar against T = {:.1} mbar{}. The paper shows Fig. 8 as a plot.",
        100.0 * INTERACTION_HOLD,
        runs.comp_deflated.max_error_mbar,
        comp.threshold_mbar,
        if runs.comp_deflated.adapting_s == 0.0 {
            ": the twin's T, from its wider resting errors, is above what the hand's moves cause there, so the compliant \
             mode never adapts and is the plain controller"
        } else {
            ""
        }
    );
    write_csv(&dir.join("bha_interaction_compliant.csv"), &comp.trace)?;
    write_csv(&dir.join("bha_interaction_plain.csv"), &plain.trace)?;
    write_csv(&dir.join("bha_interaction_deflated_compliant.csv"), &runs.comp_deflated.trace)?;
    // The hand carries the tip under both controllers (the BHA is soft; the hand follows its
    // path). Holds: in the compliant mode at least 75 % of the displacement is still there at
    // the next move (or the end); the plain controller pulls the arm back (under 50 % kept).
    let holds = !comp.pushes.is_empty()
        && comp.pushes.len() == plain.pushes.len()
        && comp.pushes.iter().zip(&plain.pushes).all(|(c, p)| c.kept_pct >= 75.0 && p.kept_pct < 50.0);
    checks.push(Check {
        key: "compliant_mode_holds_pushed_posture",
        claim: "BHA: after a hand moves the tip, the compliant mode holds the posture it left (≥ 75 % of the displacement kept) while the plain controller pulls the arm back (< 50 % kept), from a posture held at 30 % of the chambers' range",
        holds,
    });
    interaction_figure(runs, dir)?;
    Ok(s)
}

/// Fig. 8: the tip's displacement as the hand moves it (the hand's force on its own axis), and the
/// model error at every control period against T; the periods in which the compliant mode
/// moved its set-point are dots on its curves. A third panel: the same from the deflated start.
fn interaction_figure(runs: &Interaction, dir: &Path) -> Result<()> {
    let disp = |tr: &Trace| -> Vec<f64> {
        let (x, y, z) = (col(tr, "tip_x_m"), col(tr, "tip_y_m"), col(tr, "tip_z_m"));
        (0..x.len()).map(|k| 100.0 * ((x[k] - x[0]).powi(2) + (y[k] - y[0]).powi(2) + (z[k] - z[0]).powi(2)).sqrt()).collect()
    };
    // The periods that adapted, as dots on `ys`.
    let adapted = |tr: &Trace, ys: &[f64], label: &str| -> Series {
        let (t, a) = (col(tr, "time_s"), col(tr, "adapting"));
        let (xs, ys): (Vec<f64>, Vec<f64>) = (0..t.len()).filter(|&k| a[k] > 0.5).map(|k| (t[k], ys[k])).unzip();
        Series::new(label, xs, ys, Mark::Points)
    };
    let (comp, plain, defl) = (&runs.comp.trace, &runs.plain.trace, &runs.comp_deflated.trace);
    let ti = col(comp, "time_s");
    let (d_comp, e_comp) = (disp(comp), col(comp, "model_error_mbar"));
    let (td, e_defl) = (col(defl, "time_s"), col(defl, "model_error_mbar"));
    let count = |tr: &Trace| col(tr, "adapting").iter().filter(|a| **a > 0.5).count();
    let label = format!("adapts (error > T): {}", count(comp));
    let label_defl = format!("adapts, deflated: {}", count(defl));
    plot::lines(
        &dir.join("fig_bha_interaction.png"),
        &[
            Panel {
                title: format!(
                    "a hand moves the tip twice (Fig. 8): displacement from the posture held at {:.0} %",
                    100.0 * INTERACTION_HOLD
                ),
                x_label: "time (s)".into(),
                y_label: "displacement (cm)".into(),
                y2_label: "hand force (N)".into(),
                series: vec![
                    Series::new("compliant mode", ti.clone(), d_comp.clone(), Mark::Line),
                    Series::new("plain length control", col(plain, "time_s"), disp(plain), Mark::Line),
                    adapted(comp, &d_comp, &label),
                    Series::new("hand force (right axis)", ti.clone(), col(comp, "push_force_n"), Mark::Dashed).on_right(),
                ],
            },
            Panel {
                title: "model error ‖p − p̂(l)‖ of the compliant run and T".into(),
                x_label: "time (s)".into(),
                y_label: "error (mbar)".into(),
                y2_label: String::new(),
                series: vec![
                    Series::new("largest segment error", ti.clone(), e_comp.clone(), Mark::Line),
                    Series::new("threshold T", ti.clone(), col(comp, "threshold_mbar"), Mark::Dashed),
                    adapted(comp, &e_comp, &label),
                ],
            },
            Panel {
                title: match col(defl, "adapting").iter().filter(|a| **a > 0.5).count() {
                    0 => format!(
                        "the paper's deflated start: the error stays under T (at most {:.0} mbar)",
                        runs.comp_deflated.max_error_mbar
                    ),
                    k => format!("the paper's deflated start: the set-point adapts in {k} periods"),
                },
                x_label: "time (s)".into(),
                y_label: "error (mbar)".into(),
                y2_label: "displacement (cm)".into(),
                series: vec![
                    Series::new("largest segment error", td.clone(), e_defl.clone(), Mark::Line),
                    Series::new("threshold T", td.clone(), col(defl, "threshold_mbar"), Mark::Dashed),
                    adapted(defl, &e_defl, &label_defl),
                    Series::new("displacement (right axis)", td, disp(defl), Mark::Line).on_right(),
                ],
            },
        ],
    )?;
    Ok(())
}
