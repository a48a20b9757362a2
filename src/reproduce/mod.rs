//! `softpneu reproduce`: reruns the papers' experiments on the default scenarios, prints a
//! "paper vs softpneu" table per experiment and writes figures, traces and `summary.json`.
//!
//! Every number comes from a simulation run in this invocation (`softpneu::experiments`); the
//! paper's figures are constants here, quoted from the papers for the side-by-side tables.
//!
//! [`EXPERIMENTS`] has one row per experiment: its `--only` name, its robot, the sections it
//! writes with their figures, its seed, the control periods it simulates and the function that
//! runs it and writes its tables. The ExtenSA experiments run on the paper model identified on
//! the twin first ([`extensa::identification`]); the experiments run in parallel and their
//! sections are kept in the table's order, so the results do not depend on which ends first.
//!
//! - [`report`]: sections, labels (calibrated-on or held-out), checks, and their writers;
//! - [`extensa`] and [`bha`]: each paper's experiments;
//! - [`sensitivity`]: the ExtenSA numbers against the values still chosen to resemble a figure.

mod bha;
mod extensa;
mod report;
mod sensitivity;

use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use report::{Check, Section};
use softpneu::experiments::bha::ConvergenceSpec;
use softpneu::experiments::deadzone::DeadzoneSpec;
use softpneu::experiments::extensa::StaticLoadSpec;
use softpneu::experiments::identify::IdentifySpec;
use softpneu::experiments::Trace;
use softpneu::scenario::Rig;
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// One experiment of the reproduction.
pub struct Experiment {
    /// The name `--only` takes.
    pub name: &'static str,
    /// Its robot (`summary.json`'s top-level key): the rig it runs on.
    pub robot: &'static str,
    /// The sections it writes (`summary[robot][section]`), each with the figures under its table.
    pub sections: &'static [(&'static str, &'static [&'static str])],
    /// Its seed, as an offset from `--seed`.
    pub seed: u64,
    /// The control periods it simulates at 10 ms (its share of the progress bar).
    steps: fn(&Plan) -> u64,
    /// Runs it and writes its sections (tables, traces, figures) and checks.
    run: fn(&Ctx<'_>) -> Outcome,
}

/// The experiments, in the order of their sections in the tables and `summary.json`.
pub const EXPERIMENTS: &[Experiment] = &[
    Experiment {
        name: "tracking",
        robot: "extensa",
        sections: &[("tracking", &["fig_extensa_tracking.png"])],
        seed: 0,
        steps: |p| periods(p.tracking_s),
        run: extensa::tracking,
    },
    Experiment {
        name: "sinusoid",
        robot: "extensa",
        sections: &[("sinusoid", &["fig_extensa_sinusoid.png"])],
        seed: 1,
        steps: |p| 2 * periods(2.0 * p.sinusoid_period_s) * p.spread_seeds,
        run: extensa::sinusoid,
    },
    Experiment {
        name: "static-load",
        robot: "extensa",
        sections: &[("static_load", &["fig_extensa_static_load.png", "fig_extensa_estimator_errors.png"])],
        seed: 3,
        steps: |p| periods(p.static_load.end_s) * p.spread_seeds,
        run: extensa::static_load,
    },
    Experiment {
        name: "deadzone-sweep",
        robot: "extensa",
        sections: &[("deadzone_sweep", &["fig_extensa_deadzone_sweep.png"])],
        seed: 100,
        steps: |p| periods(p.sweep_load.end_s) * p.sweep_seeds * p.deadzones_kpa.len() as u64,
        run: extensa::deadzone_sweep,
    },
    Experiment {
        name: "payload-sweep",
        robot: "extensa",
        sections: &[("payload_sweep", &["fig_extensa_payload_sweep.png"])],
        seed: 100,
        steps: |p| periods(p.sweep_load.end_s) * p.sweep_seeds * p.payloads_kg.len() as u64,
        run: extensa::payload_sweep,
    },
    Experiment {
        name: "deadzone-tradeoff",
        robot: "extensa",
        sections: &[("deadzone_tradeoff", &["fig_extensa_deadzone_tradeoff.png"])],
        seed: 200,
        steps: |p| {
            let t = &p.tradeoff;
            periods(t.settle_s + t.window_s) * (t.deadzones_kpa.len() * extensa::TRADEOFF_LAWS.len()) as u64
        },
        run: extensa::tradeoff,
    },
    Experiment {
        name: "bha",
        robot: "bha",
        sections: &[
            ("collection", &[]),
            ("table2", &["fig_bha_table2.png"]),
            ("convergence", &["fig_bha_convergence.png"]),
            ("threshold", &["fig_bha_resting_errors.png"]),
            ("interaction", &["fig_bha_interaction.png"]),
        ],
        seed: 0,
        steps: |p| {
            let (points, trials, wait) = if p.collect.is_empty() { (5u64, 5u64, 20.0) } else { (3, 2, 6.0) };
            let c = &p.convergence;
            trials * points.pow(3) * periods(wait)
                + 3 * (c.postures * c.repetitions) as u64 * periods(c.t_end_s)
                + p.resting_postures as u64 * periods(p.resting_settle_s)
                + 2 * periods(60.0)
        },
        run: bha::run,
    },
];

/// The seed of the paper model's identification on the twin (an offset from `--seed`), which
/// every ExtenSA experiment runs on; its section and figure.
pub const IDENTIFICATION_SEED: u64 = 4;
const IDENTIFICATION_SECTION: (&str, &[&str]) = ("identification", &["fig_extensa_identification.png"]);

/// The figures of the section `name` (of any experiment, or the identification's).
fn figures_of(name: &str) -> &'static [&'static str] {
    let mut all = EXPERIMENTS.iter().flat_map(|e| e.sections.iter()).chain(std::iter::once(&IDENTIFICATION_SECTION));
    all.find(|(n, _)| *n == name).map_or(&[], |(_, files)| files)
}

/// The seed offset of the experiment `name`, one of the table's.
fn seed_of(name: &str) -> u64 {
    EXPERIMENTS.iter().find(|e| e.name == name).map(|e| e.seed).expect("an experiment of the table")
}

/// What an experiment's run gets: the options (the ExtenSA's with the identified paper model),
/// the plan, the progress bar and its own seed.
struct Ctx<'a> {
    opts: &'a Options,
    plan: &'a Plan,
    bar: &'a Bar,
    seed: u64,
}

/// Control periods of `t` seconds at 10 ms.
fn periods(t: f64) -> u64 {
    (t / 0.01).round() as u64
}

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
    let rows = EXPERIMENTS.iter().filter(|e| wanted(opts, e.name));
    let identification = if EXPERIMENTS.iter().any(|e| e.robot == "extensa" && wanted(opts, e.name)) {
        (plan.identify.holds().len() as f64 * plan.identify.hold_s / 0.01).round() as u64
    } else {
        0
    };
    identification + rows.map(|e| (e.steps)(plan)).sum::<u64>()
}

/// The wanted experiments of `robot`, run in parallel (the ExtenSA's after the identification
/// they run on), their sections and checks in the table's order.
fn robot_outcome(opts: &Options, plan: &Plan, bar: &Bar, robot: &str) -> Outcome {
    let rows: Vec<&Experiment> = EXPERIMENTS.iter().filter(|e| e.robot == robot && wanted(opts, e.name)).collect();
    if rows.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let (opts, mut sections) = if robot == "extensa" {
        let (identified, section) = extensa::identification(opts, plan, bar)?;
        (identified, vec![section])
    } else {
        (opts.clone(), Vec::new())
    };
    let outcomes: Vec<Outcome> = rows.par_iter().map(|e| (e.run)(&Ctx { opts: &opts, plan, bar, seed: opts.seed + e.seed })).collect();
    let mut checks = Vec::new();
    for outcome in outcomes {
        let (s, c) = outcome?;
        sections.extend(s);
        checks.extend(c);
    }
    Ok((sections, checks))
}

/// Runs the reproduction.
pub fn run(opts: &Options) -> Result<()> {
    for o in &opts.only {
        if !EXPERIMENTS.iter().any(|e| e.name == o) {
            let known: Vec<&str> = EXPERIMENTS.iter().map(|e| e.name).collect();
            bail!("--only {o:?}: unknown experiment; known: {}", known.join(", "));
        }
    }
    if let Some(doc) = &opts.doc {
        report::doc_markers(doc)?; // a page without blocks fails before the run, not after it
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
    let _lock = softpneu_output::files::lock_dir(&opts.out)?;
    let started = Instant::now();
    let bar = Bar::new(opts, &plan);
    let (extensa, bha) = rayon::join(|| robot_outcome(opts, &plan, &bar, "extensa"), || robot_outcome(opts, &plan, &bar, "bha"));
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
    report::print_tables(&mut out, &sections, &checks)?;
    let summary = report::summary_json(opts, &sections, &checks, elapsed);
    let summary_path = opts.out.join("summary.json");
    softpneu_output::files::write(&summary_path, (serde_json::to_string_pretty(&summary)? + "\n").as_bytes())?;
    softpneu_output::files::write(&opts.out.join("report.md"), report::report_markdown(opts, &sections, &checks, elapsed).as_bytes())?;
    writeln!(out, "\n{:.0} s. Results in {}/ (summary.json, report.md, figures fig_*.png, traces *.csv)", elapsed, opts.out.display())?;
    if let Some(doc) = &opts.doc {
        let sens = if report::doc_wants_sensitivity(doc)? {
            let t0 = Instant::now();
            let rows = sensitivity::sensitivity(opts, &plan)?;
            writeln!(out, "Sensitivity of the ExtenSA numbers to the still-fitted values: {:.0} s", t0.elapsed().as_secs_f64())?;
            Some(sensitivity::sensitivity_markdown(&rows))
        } else {
            None
        };
        report::update_doc(doc, opts, &sections, &checks, sens.as_deref())?;
        writeln!(out, "Regenerated the numbers of {} and its figures/.", doc.display())?;
    }
    Ok(())
}

type Outcome = Result<(Vec<Section>, Vec<Check>)>;

fn col(trace: &Trace, name: &str) -> Vec<f64> {
    trace.column(name).unwrap_or_default()
}

fn pct(x: f64) -> f64 {
    100.0 * x
}

// ---------------------------------------------------------------- ExtenSA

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
