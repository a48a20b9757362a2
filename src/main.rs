//! `softpneu`: run scenarios from the command line.

mod reproduce;

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use softpneu::envs::Env;
use softpneu::physics::pneumatics::controller::ActionMode;
use softpneu::physics::pneumatics::valve::ValveKind;
use softpneu::protocol::{self, Trace};
use softpneu::scenario::{parse_overrides, Robot};
use softpneu::task::TaskKind;
use softpneu::{Model, Scenario};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

mod compare;
mod fit;
mod parallel;
mod sweep;

#[derive(Parser)]
#[command(name = "softpneu", version, about = "Pneumatic soft robot arm simulator")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Rerun the papers' experiments on the default scenarios: print "paper vs softpneu" tables
    /// and write figures (PNG), traces (CSV), report.md and summary.json to the output directory.
    Reproduce {
        /// Output directory (created if missing).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// A reduced run (shorter experiments, fewer postures and sweep points) for tests.
        #[arg(long)]
        quick: bool,
        /// Base seed; each experiment derives its own from it.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Run the ExtenSA experiments on this rig file in place of the shipped
        /// scenarios/extensa.toml (a copy with your rig's values; it may set no experiment
        /// protocol: task, program, payload.events, payload.mass_kg, hand, tip_force, collect).
        #[arg(long = "extensa-rig", value_name = "FILE")]
        extensa_rig: Option<PathBuf>,
        /// Run the BHA experiments on this rig file in place of the shipped scenarios/bha.toml.
        #[arg(long = "bha-rig", value_name = "FILE")]
        bha_rig: Option<PathBuf>,
        /// Override a field of every ExtenSA scenario, e.g. controller.deadzone_kpa=1 (repeatable).
        #[arg(long = "extensa-set", value_name = "FIELD=VALUE")]
        extensa_set: Vec<String>,
        /// Override a field of every BHA scenario (repeatable).
        #[arg(long = "bha-set", value_name = "FIELD=VALUE")]
        bha_set: Vec<String>,
        /// Run only these experiments (repeatable): tracking, sinusoid, static-load,
        /// deadzone-sweep, payload-sweep, deadzone-tradeoff, bha.
        #[arg(long)]
        only: Vec<String>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Regenerate this Markdown page's generated blocks (each between a `<!-- begin
        /// generated: NAME -->` and an `<!-- end generated -->` line; NAME a section such as
        /// extensa.static_load, or sensitivity: the ±50 % study of the still-chosen values) from
        /// the run, and copy the figures into the `figures/` folder beside it:
        /// `softpneu reproduce --doc docs/reproduction.md`.
        #[arg(long, value_name = "FILE")]
        doc: Option<PathBuf>,
        /// Threads running the experiments' independent runs, 1 to 1024 (default: all cores;
        /// changes no number).
        #[arg(long)]
        num_threads: Option<usize>,
    },
    /// Simulate a scenario; print a summary and write a CSV trace and a JSON summary.
    ///
    /// What drives the run: the scenario's `[program]` steps if it has any; else, for a task
    /// scenario, one episode (`task.episode_s`) under the task's baseline: the ExtenSA's
    /// model-based feed-forward (Eq. 8) on the task's reference, the BHA's feed-forward + PID
    /// with the constrained ELM (`ff+pid-celm`, Reach) or its active compliant mode
    /// (`compliant-celm`, Compliant), the models fitted on the evaluation's reduced collection;
    /// `--policy` picks another baseline. A data-collection scenario runs its protocol.
    Run {
        /// Scenario TOML file.
        scenario: PathBuf,
        /// Output directory (created if missing).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Seed (default: the scenario's sim.seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Override a field, e.g. --set controller.deadzone_kpa=0 (repeatable).
        #[arg(long = "set", value_name = "FIELD=VALUE")]
        overrides: Vec<String>,
        /// Drive a task scenario's episode with this baseline (see `softpneu compare --help`)
        /// instead of the task's default.
        #[arg(long)]
        policy: Option<String>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Validate a scenario and print it fully resolved (includes, overrides and defaults applied).
    Check {
        /// Scenario TOML file.
        scenario: PathBuf,
        /// Override a field (repeatable).
        #[arg(long = "set", value_name = "FIELD=VALUE")]
        overrides: Vec<String>,
    },
    /// Print the parameter reference (every field, default, unit, range) as a Markdown table;
    /// with --scenario, a rig's values beside the defaults.
    Params {
        /// Only fields under these dotted prefixes (e.g. `arm` `task`).
        prefixes: Vec<String>,
        /// A scenario file whose resolved values (includes and overrides applied) to show beside
        /// the defaults: the shipped rigs differ from the generic defaults.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Override a field of --scenario (repeatable).
        #[arg(long = "set", value_name = "FIELD=VALUE", requires = "scenario")]
        overrides: Vec<String>,
    },
    /// Run built-in baselines on the same episodes of one or more tasks; write a Markdown and a
    /// CSV table, every episode's record and PNG figures of the metric distributions.
    Compare(compare::Args),
    /// Run built-in baselines over a grid of scenario overrides (--grid field=v1,v2,...) on the
    /// same episodes; write a Markdown and a CSV table (a row per grid point, policy and env) and
    /// a PNG per metric against each swept field.
    Sweep(sweep::Args),
    /// Identify a scenario's parameters from recorded logs (a rig's, or `softpneu run`'s traces):
    /// replay each log's commanded inputs through the twin and fit the listed fields by
    /// box-constrained Levenberg–Marquardt; write fit.json (values, 95 % CIs, correlations,
    /// residuals before and after, warnings), fitted.toml, report.md and PNG overlays.
    Fit(fit::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reproduce { out, quick, seed, extensa_rig, bha_rig, extensa_set, bha_set, only, quiet, doc, num_threads } => {
            let extensa = softpneu::scenario::Rig { file: extensa_rig, overrides: extensa_set };
            let bha = softpneu::scenario::Rig { file: bha_rig, overrides: bha_set };
            let opts = reproduce::Options { out, quick, seed, extensa, bha, only, quiet, doc };
            parallel::with_threads(num_threads, || reproduce::run(&opts)).and_then(|r| r)
        }
        Command::Run { scenario, out, seed, overrides, policy, quiet } => run(&scenario, &out, seed, &overrides, policy.as_deref(), quiet),
        Command::Check { scenario, overrides } => check(&scenario, &overrides),
        Command::Params { prefixes, scenario, overrides } => check_prefixes(&prefixes).and_then(|()| {
            scenario.map(|p| load(&p, &overrides)).transpose().map(|s| print!("{}", params_markdown(&prefixes, s.as_ref())))
        }),
        Command::Compare(args) => compare::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Fit(args) => fit::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

fn load(path: &Path, overrides: &[String]) -> Result<Scenario> {
    let ov = parse_overrides(overrides)?;
    Ok(Scenario::load(Some(path), &ov)?)
}

fn check(path: &Path, overrides: &[String]) -> Result<()> {
    let s = load(path, overrides)?;
    Model::new(s.clone())?;
    println!("# {} is valid; resolved:\n{}", path.display(), s.to_toml_string());
    for r in &s.randomized {
        println!("# randomised per episode: {} ~ {:?}", r.path, r.dist);
    }
    Ok(())
}

/// Each of `params`' prefixes names a table or a field (an empty table would say nothing).
fn check_prefixes(prefixes: &[String]) -> Result<()> {
    let paths: Vec<String> = Scenario::reference().into_iter().map(|r| r.path).collect();
    for p in prefixes {
        let under = |path: &String| path == p || path.starts_with(&format!("{p}.")) || path.starts_with(&format!("{p}[]"));
        if !paths.iter().any(under) {
            let mut tables: Vec<&str> = paths.iter().map(|path| path.split(['.', '[']).next().unwrap_or(path)).collect();
            tables.dedup();
            let shown: String = p.chars().take(80).collect::<String>() + if p.chars().count() > 80 { "…" } else { "" };
            let reason = format!("no field is `{shown}` or under it; the tables are {}", tables.join(", "));
            return Err(softpneu::Error::Argument(softpneu::error::ArgumentError::invalid("params", "prefixes", reason)).into());
        }
    }
    Ok(())
}

/// The parameter reference as a Markdown table: every field under `prefixes` (all when empty)
/// with its default, unit, range and meaning, and with a scenario its resolved value beside the
/// default and, for a randomised field, its distribution (an array of tables: its entries on
/// the array's row; its elements' fields show only the element defaults).
fn params_markdown(prefixes: &[String], scenario: Option<&Scenario>) -> String {
    let wanted = |path: &str| {
        prefixes.is_empty()
            || prefixes.iter().any(|p| path == p || path.starts_with(&format!("{p}.")) || path.starts_with(&format!("{p}[]")))
    };
    let values: std::collections::HashMap<String, String> =
        scenario.map(|s| s.values_reference().into_iter().map(|r| (r.path, r.default)).collect()).unwrap_or_default();
    let mut s = match scenario {
        Some(_) => String::from("| field | value | default | unit | range | meaning |\n|---|---|---|---|---|---|\n"),
        None => String::from("| field | default | unit | range | meaning |\n|---|---|---|---|---|\n"),
    };
    for r in Scenario::reference().into_iter().filter(|r| wanted(&r.path)) {
        // A `|` inside a cell (Σ|dλ|) would end the cell: escape it.
        let doc = r.doc.replace('|', "\\|");
        let cell = |v: &str| v.replace('|', "\\|");
        match scenario {
            Some(sc) => {
                // An element's fields have no one value (the array's row lists the entries).
                let value = match values.get(&r.path) {
                    Some(v) if !r.path.contains("[]") => format!("`{}`", cell(v)),
                    _ => String::new(),
                };
                // Drawn per episode: the field itself, or (on an array's row) its entries' fields.
                let drawn: String = sc
                    .randomized
                    .iter()
                    .filter_map(|d| match d.path.strip_prefix(&r.path) {
                        Some("") => Some(format!(" ~ {:?}", d.dist)),
                        Some(rest) if rest.starts_with('.') && !r.path.contains("[]") => Some(format!("; `{}` ~ {:?}", d.path, d.dist)),
                        _ => None,
                    })
                    .collect();
                let value = value + &drawn;
                let _ = writeln!(s, "| `{}` | {value} | `{}` | {} | {} | {doc} |", r.path, cell(&r.default), r.unit, r.range);
            }
            None => {
                let _ = writeln!(s, "| `{}` | `{}` | {} | {} | {doc} |", r.path, cell(&r.default), r.unit, r.range);
            }
        }
    }
    s
}

/// The baseline that drives a task scenario without `[program]` steps under `softpneu run` when
/// the protocol's feed-forward driver (ExtenSA, pressure mode) does not apply: the BHA paper's
/// controllers. `None`: no baseline runs this task, and `run` refuses it.
fn default_task_policy(model: &Model) -> Option<&'static str> {
    let p = &model.scenario.params;
    match (p.scenario.robot, p.task.kind) {
        (Robot::Bha, TaskKind::Compliant) => Some("compliant-celm"),
        (Robot::Bha, TaskKind::Reach) => Some("ff+pid-celm"),
        _ => None,
    }
}

/// The baseline a run is driven by, `None` for the protocol's drivers (program, feed-forward,
/// collection); an error where `--policy` does not apply or a task has nothing to drive it.
fn policy_for(model: &Model, path: &Path, requested: Option<&str>) -> Result<Option<String>> {
    let p = &model.scenario.params;
    let driver = protocol::driver_for(model);
    if let Some(name) = requested {
        if driver == protocol::Driver::Collect || p.task.kind == TaskKind::None {
            bail!("--policy {name}: {} has no task (`[task] kind`), so no episode for a policy to drive", path.display());
        }
        if !p.program.steps.is_empty() {
            bail!("--policy {name}: {} has `[program]` steps, which drive the run", path.display());
        }
        return Ok(Some(name.to_string()));
    }
    if driver != protocol::Driver::Program || p.task.kind == TaskKind::None || !p.program.steps.is_empty() {
        return Ok(None);
    }
    match default_task_policy(model) {
        Some(name) => Ok(Some(name.to_string())),
        None => bail!(
            "{}: the {} {} task has no `[program]` steps, and no baseline drives it under `run` \
             (the feed-forward needs the ExtenSA in pressure mode): give `[program]` steps or --policy NAME",
            path.display(),
            p.scenario.robot.as_str(),
            p.task.kind.as_str()
        ),
    }
}

fn run(path: &Path, out_dir: &Path, seed: Option<u64>, overrides: &[String], policy: Option<&str>, quiet: bool) -> Result<()> {
    let scenario = load(path, overrides)?;
    let seed = seed.unwrap_or(scenario.params.sim.seed);
    let model = Arc::new(Model::new(scenario)?);
    let policy = policy_for(&model, path, policy)?;
    // A paper's load experiment runs under the scenario's own driver (the feed-forward), not
    // under a baseline given by --policy.
    let loads = policy.is_none() && softpneu::experiments::extensa::load_experiment_window_s(&model).is_some();
    let (model, identified) = if loads { identified_for_loads(path, overrides, model, seed, quiet)? } else { (model, None) };
    let name = model.scenario.params.scenario.name.clone();
    // The scenario's name comes from a file that may come from anyone: the output files take a
    // plain file name made from it, always inside `out_dir`.
    let file_stem = softpneu_output::files::file_name(&name);
    let steps = match &policy {
        Some(_) => Env::new(model.clone(), 0)?.episode_steps(),
        None => (protocol::duration_s(&model) / model.control_period_s()).round() as u64,
    };
    let bar = if quiet || steps < 500 { ProgressBar::hidden() } else { ProgressBar::new(steps) };
    bar.set_style(ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} steps ({eta})").expect("valid template"));
    bar.set_message(name.clone());
    // A baseline is built (its models identified on the twin: the BHA's data collection and
    // fit) before the run is timed, and that time reported on its own.
    let prepared = Instant::now();
    let mut built = match &policy {
        Some(name) => Some(softpneu::policy::baseline(name, &model)?),
        None => None,
    };
    let prepare_s = prepared.elapsed().as_secs_f64();
    let started = Instant::now();
    if protocol::driver_for(&model) == protocol::Driver::Collect {
        bar.set_length(protocol::collection_steps(&model));
        let samples = protocol::collect(model.clone(), seed, &|k| {
            bar.inc(k);
            Ok(())
        })?;
        bar.finish_and_clear();
        return write_collection(&model, &samples, out_dir, &name, &file_stem, seed, started.elapsed().as_secs_f64());
    }
    // A paper's load experiment (a held or tracking ExtenSA whose payload changes) reads its
    // estimators as the run goes.
    let window = softpneu::experiments::extensa::load_experiment_window_s(&model).filter(|_| loads);
    let mut readout = window.map(|w| softpneu::experiments::extensa::LoadReadout::new(&model, w)).transpose()?;
    let mut moves = Vec::new();
    let trace = match built.take() {
        Some(policy) => {
            let (trace, m) = run_policy(model.clone(), policy, seed, &|k| bar.inc(k))?;
            moves = m;
            trace
        }
        None => protocol::run_observed(
            model.clone(),
            seed,
            &|k| {
                bar.inc(k);
                Ok(())
            },
            &mut |out| readout.as_mut().map_or(Ok(()), |r| r.push(out)),
        )?,
    };
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();

    // Held until the result set is written: a second run into the same folder waits.
    let _lock = softpneu_output::files::lock_dir(out_dir)?;
    let csv_path = out_dir.join(format!("{file_stem}.csv"));
    write_csv(&csv_path, &trace)?;
    let valves_path = match &trace.valves {
        Some(v) => {
            let path = softpneu::protocol::ValveLog::path_beside(&csv_path);
            write_valve_log(&path, v, model.chambers())?;
            Some(path)
        }
        None => None,
    };
    let mut summary = summarise(&model, &trace, policy.as_deref(), seed, wall);
    summary.policy_build_s = policy.is_some().then_some(prepare_s);
    summary.load_estimates = readout.map(|r| LoadSummary::new(&model, r, identified));
    summary.hand_moves = moves
        .iter()
        .map(|m| HandMove {
            grip_s: m.t_s[0],
            let_go_s: m.t_s[1],
            moved_cm: m.moved_cm,
            kept_pct: m.kept_pct,
            drift_after_mm: m.drift_after_mm,
        })
        .collect();
    let json_path = out_dir.join(format!("{file_stem}.summary.json"));
    softpneu_output::files::write(&json_path, (serde_json::to_string_pretty(&summary)? + "\n").as_bytes())?;
    print_summary(&model, &summary);
    println!("trace:   {}", csv_path.display());
    if let Some(p) = valves_path {
        println!("valves:  {} (the controller's latched valve commands)", p.display());
    }
    println!("summary: {}", json_path.display());
    Ok(())
}

/// A paper's load experiment (§4.2–4.3) runs its controller and estimators on a paper model
/// identified on the rig beforehand, as the paper's were and as `softpneu reproduce` does (§4.1's
/// pressure loop; `softpneu::experiments::identify`), unless the scenario or `--set` gives the
/// model's stiffness itself. Returns the model on the identified stiffness, and the
/// identification with its wall time; the model as it was where the stiffness is given.
fn identified_for_loads(
    path: &Path,
    overrides: &[String],
    model: Arc<Model>,
    seed: u64,
    quiet: bool,
) -> Result<(Arc<Model>, Option<Identified>)> {
    const STIFFNESS: &str = "paper_model.stiffness_n_m";
    if !model.scenario.set_under(&[STIFFNESS]).is_empty() {
        return Ok((model, None));
    }
    if !quiet {
        eprintln!("identifying the paper model's k on the twin first (Eq. 5 on a pressure loop, as `softpneu reproduce` does; --set {STIFFNESS}=K skips it)…");
    }
    let t0 = Instant::now();
    // The rig without the scenario's protocol: a payload, pulses or a hand would disturb the holds.
    let protocol = ["payload.mass_kg = 0", "payload.events = []", "tip_force.pulses = []", "hand.moves = []"];
    let bare: Vec<String> = overrides.iter().cloned().chain(protocol.map(String::from)).collect();
    let rig = Model::new(load(path, &bare)?)?;
    let spec = softpneu::experiments::identify::IdentifySpec::standard();
    let id = softpneu::experiments::identify::paper_stiffness_of(&rig, &spec, seed, &softpneu::error::no_progress)?;
    let with_k: Vec<String> = std::iter::once(id.override_string()).chain(overrides.iter().cloned()).collect();
    let model = Arc::new(Model::new(load(path, &with_k)?)?);
    let identified = Identified { stiffness_n_m: id.stiffness_n_m, ci95_n_m: id.stiffness_ci95_n_m, seconds: t0.elapsed().as_secs_f64() };
    Ok((model, Some(identified)))
}

/// The paper model's k identified before a load experiment.
#[derive(serde::Serialize, Clone, Copy)]
struct Identified {
    stiffness_n_m: f64,
    ci95_n_m: [f64; 2],
    /// Wall time of the identification, s (not in the run's `wall_s`).
    seconds: f64,
}

/// One episode of a task scenario under the baseline `name`, recorded as a trace: the
/// commanded, true and measured pressures, the true and target chamber lengths (BHA), the push,
/// reward and convergence, valve openings and air, one row per control period.
/// Also returns what each of the hand's moves did to the tip (Fig. 8's measure; none without a
/// hand).
fn run_policy(
    model: Arc<Model>,
    mut policy: Box<dyn softpneu::policy::Policy>,
    seed: u64,
    progress: &dyn Fn(u64),
) -> Result<(Trace, Vec<softpneu::experiments::bha::PushOutcome>)> {
    let mut env = Env::new(model.clone(), 0)?;
    let n = model.chambers();
    let bha = model.scenario.params.scenario.robot == Robot::Bha;
    let mut columns = vec!["time_s".to_string()];
    columns.extend(env.action_space().names.iter().zip(&env.action_space().units).map(|(name, unit)| {
        if unit.is_empty() {
            name.clone()
        } else {
            format!("{name}_{}", unit.to_lowercase())
        }
    }));
    for i in 0..n {
        columns.push(format!("pressure_{i}_kpa"));
        columns.push(format!("pressure_meas_{i}_kpa"));
    }
    if bha {
        columns.extend((0..n).map(|i| format!("chamber_length_{i}_m")));
        columns.extend((0..n).map(|i| format!("target_chamber_length_{i}_m")));
    } else {
        columns.extend(["alpha_deg", "beta_deg", "length_m", "target_alpha_deg", "target_beta_deg", "target_length_m"].map(String::from));
    }
    columns.extend(["payload_kg", "push_force_n", "reward", "converged", "valve_switches", "supplied_g", "exhausted_g"].map(String::from));
    let steps = env.episode_steps();
    let mut trace = Trace { columns, rows: Vec::with_capacity(steps as usize), valves: None };
    let (mut obs, mut info) = env.reset(Some(seed))?;
    policy.seed(seed);
    policy.reset(&obs);
    let mut action = vec![0.0; env.action_space().len()];
    let pressures = env.layout().pressures();
    let norm = |f: [f64; 3]| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    let mut tip = Vec::with_capacity(steps as usize);
    for k in 0..steps {
        policy.act(&obs, &mut action);
        let (reward, terminated, truncated) = env.step_into(&action, &mut obs, &mut info)?;
        let out = model.observe(&env.snap.sim);
        if let Some(a) = out.arm {
            tip.push((out.time_s, a.tip_m, norm(a.push_force_n)));
        }
        let mut row = vec![info.time_s];
        row.extend_from_slice(&action);
        for i in 0..n {
            row.push(info.pressure_kpa[i]);
            row.push(obs[pressures + i] as f64);
        }
        if bha {
            row.extend_from_slice(&info.chamber_length_m[..n]);
            row.extend_from_slice(&info.target_chamber_length_m[..n]);
        } else {
            row.extend_from_slice(&[
                info.alpha_deg,
                info.beta_deg,
                info.length_m,
                info.target_alpha_deg,
                info.target_beta_deg,
                info.target_length_m,
            ]);
        }
        row.extend_from_slice(&[
            info.payload_kg,
            info.push_force_n,
            reward,
            f64::from(u8::from(info.converged)),
            info.valve_switches as f64,
            out.supplied_kg * 1e3,
            out.exhausted_kg * 1e3,
        ]);
        trace.rows.push(row);
        if (k + 1) % protocol::REPORT_EVERY as u64 == 0 {
            progress(protocol::REPORT_EVERY as u64);
        }
        if terminated || truncated {
            break;
        }
    }
    let moves = softpneu::experiments::bha::move_outcomes(&tip, &softpneu::experiments::bha::hand_moves(&model, &env.snap.sim));
    Ok((trace, moves))
}

/// Writes a data collection as `<name>_data.csv` and `<name>_data.npz`, and summarises it.
#[allow(clippy::too_many_arguments)]
fn write_collection(
    model: &Model,
    samples: &[protocol::Sample],
    out_dir: &Path,
    name: &str,
    file_stem: &str,
    seed: u64,
    wall: f64,
) -> Result<()> {
    // Held until the result set is written: a second run into the same folder waits.
    let _lock = softpneu_output::files::lock_dir(out_dir)?;
    let csv_path = out_dir.join(format!("{file_stem}_data.csv"));
    write_csv(&csv_path, &protocol::samples_trace(samples))?;
    let col = |g: &dyn Fn(&protocol::Sample) -> f64| samples.iter().map(g).collect::<Vec<f64>>();
    let trial = col(&|s| s.trial as f64);
    let order = col(&|s| s.order as f64);
    let segment = col(&|s| (s.segment + 1) as f64);
    let flat = |g: &dyn Fn(&protocol::Sample) -> [f64; 3]| samples.iter().flat_map(g).collect::<Vec<f64>>();
    let pressure = flat(&|s| s.pressure_mbar);
    let pressure_meas = flat(&|s| s.pressure_meas_mbar);
    let length = flat(&|s| s.length_m);
    let npz_path = out_dir.join(format!("{file_stem}_data.npz"));
    let n = samples.len();
    softpneu_output::npz::write_npz(
        &npz_path,
        &[
            softpneu_output::npz::Array { name: "trial", shape: vec![n], data: &trial },
            softpneu_output::npz::Array { name: "order", shape: vec![n], data: &order },
            softpneu_output::npz::Array { name: "segment", shape: vec![n], data: &segment },
            softpneu_output::npz::Array { name: "pressure_mbar", shape: vec![n, 3], data: &pressure },
            softpneu_output::npz::Array { name: "pressure_meas_mbar", shape: vec![n, 3], data: &pressure_meas },
            softpneu_output::npz::Array { name: "length_m", shape: vec![n, 3], data: &length },
        ],
    )?;
    let segments = model.chambers() / 3;
    let mut out = std::io::stdout().lock();
    let simulated = protocol::duration_s(model);
    writeln!(
        out,
        "{name} (Collect): {n} samples, {simulated:.0} s simulated in {wall:.1} s ({:.0}× real time), seed {seed}",
        simulated / wall
    )?;
    writeln!(out, "{:>8} {:>8} {:>10} {:>10} {:>18}", "segment", "samples", "l_min m", "l_max m", "trial spread mm")?;
    for s in 0..segments {
        let seg: Vec<&protocol::Sample> = samples.iter().filter(|x| x.segment == s).collect();
        let ls: Vec<f64> = seg.iter().flat_map(|x| x.length_m).collect();
        let (lo, hi) = (ls.iter().cloned().fold(f64::INFINITY, f64::min), ls.iter().cloned().fold(0.0, f64::max));
        // Spread across trials at the same commanded pressures: mean |l − mean over trials|.
        let mut groups: std::collections::BTreeMap<[i64; 3], Vec<[f64; 3]>> = Default::default();
        for x in &seg {
            groups.entry(x.pressure_mbar.map(|p| p.round() as i64)).or_default().push(x.length_m);
        }
        let mut dev = (0.0, 0usize);
        for g in groups.values() {
            for d in 0..3 {
                let mean = g.iter().map(|l| l[d]).sum::<f64>() / g.len() as f64;
                for l in g {
                    dev.0 += (l[d] - mean).abs();
                    dev.1 += 1;
                }
            }
        }
        writeln!(out, "{:>8} {:>8} {:>10.3} {:>10.3} {:>18.2}", s + 1, seg.len(), lo, hi, dev.0 / dev.1.max(1) as f64 * 1e3)?;
    }
    writeln!(out, "data:    {}\n         {}", csv_path.display(), npz_path.display())?;
    Ok(())
}

/// Writes a trace as CSV: a header of column names (with units), integers without decimals,
/// other values with 6 decimals, `NaN` where a value is undefined.
/// Written atomically (a temporary file renamed into place): a failed write leaves an earlier
/// trace intact.
pub(crate) fn write_csv(path: &Path, trace: &Trace) -> Result<()> {
    softpneu_output::files::write_with(path, |f| {
        writeln!(f, "{}", trace.columns.join(","))?;
        let mut line = String::new();
        for row in &trace.rows {
            line.clear();
            for (k, x) in row.iter().enumerate() {
                if k > 0 {
                    line.push(',');
                }
                if x.fract() == 0.0 && x.abs() < 1e15 {
                    let _ = write!(line, "{x:.0}");
                } else {
                    let _ = write!(line, "{x:.6}");
                }
            }
            writeln!(f, "{line}")?;
        }
        Ok(())
    })?;
    Ok(())
}

/// A run's valve log (`<name>.valves.csv`, docs/fitting.md): one row per PWM period, its
/// index and start time, then every valve's on-time in seconds, written exactly (the shortest
/// decimal that reads back as the same number), so a replay latches what the run latched.
fn write_valve_log(path: &Path, log: &softpneu::protocol::ValveLog, chambers: usize) -> Result<()> {
    softpneu_output::files::write_with(path, |f| {
        writeln!(f, "{}", softpneu::protocol::ValveLog::columns(chambers).join(","))?;
        let mut line = String::new();
        for (j, row) in log.on_times.chunks(log.valves.max(1)).enumerate() {
            line.clear();
            let _ = write!(line, "{j},{}", j as f64 * log.period_s);
            for x in row {
                let _ = write!(line, ",{x}");
            }
            writeln!(f, "{line}")?;
        }
        Ok(())
    })?;
    Ok(())
}

/// Headline numbers of a run, written as `<name>.summary.json`.
#[derive(serde::Serialize)]
struct Summary {
    scenario: String,
    driver: String,
    seed: u64,
    simulated_s: f64,
    wall_s: f64,
    realtime_factor: f64,
    final_pressure_kpa: Vec<f64>,
    final_setpoint_error_kpa: Vec<f64>,
    settle_time_s: Vec<Option<f64>>,
    mean_valve_openings_per_s: f64,
    air_supplied_l_anr: f64,
    air_exhausted_l_anr: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    arm: Option<ArmSummary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    chambers: Option<ChamberSummary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    episode: Option<EpisodeSummary>,
    /// Wall time building the baseline before the run (identifying its models), s; not in
    /// `wall_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    policy_build_s: Option<f64>,
    /// The load estimators' readings of a payload experiment (§4.2–4.3).
    #[serde(skip_serializing_if = "Option::is_none")]
    load_estimates: Option<LoadSummary>,
    /// What each of the hand's moves did to the tip (the BHA paper's Fig. 8), in a run under a
    /// baseline.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    hand_moves: Vec<HandMove>,
}

/// One move of the hand, measured as `softpneu reproduce`'s interaction experiment measures it
/// (`experiments::bha::move_outcomes`).
#[derive(serde::Serialize)]
struct HandMove {
    /// The hand grips, s.
    grip_s: f64,
    /// The hand lets go (the end of its release), s.
    let_go_s: f64,
    /// How far the move carried the tip, cm.
    moved_cm: f64,
    /// The share of that displacement still there when the next move starts or the run ends,
    /// %: 100 holds the new posture, 0 returns to the old one.
    kept_pct: f64,
    /// How far the tip moved from 3 s after the let-go to the next move or the end, mm.
    drift_after_mm: f64,
}

/// The three load estimators read as the ExtenSA paper reads them (§4.2–4.3): the moving
/// window before the payload's first change is the free state; the window before each later
/// change, and the one at the end, is read against it.
#[derive(serde::Serialize)]
struct LoadSummary {
    /// The paper model's k the estimators and the feed-forward used, identified on the twin
    /// before the run (null when the scenario or `--set` gave it).
    identified_paper_model: Option<Identified>,
    /// The averaging window, s.
    window_s: f64,
    /// How long the free state's window actually averaged, s (less than `window_s` when the
    /// first change came within one window of the start; 0 when the payload never changed).
    free_window_s: f64,
    readings: Vec<LoadReading>,
}

#[derive(serde::Serialize)]
struct LoadReading {
    /// When the reading was taken (the end of its window), s.
    t_s: f64,
    /// The payload hanging in the window, kg (what Eq. 11, the direct estimator, estimates).
    payload_kg: f64,
    /// The mass hung since the free state, kg (what the state-change estimators estimate).
    hung_kg: f64,
    direct_kg: f64,
    delta_a_kg: f64,
    delta_e_kg: f64,
    /// |m̂ − m| / m, %, each against what it estimates (null when that is 0 kg).
    direct_error_pct: Option<f64>,
    delta_a_error_pct: Option<f64>,
    delta_e_error_pct: Option<f64>,
}

impl LoadSummary {
    fn new(model: &Model, readout: softpneu::experiments::extensa::LoadReadout, identified: Option<Identified>) -> Self {
        let window_s = readout.estimator().window() as f64 * model.control_period_s();
        let free_window_s = readout.free_samples() as f64 * model.control_period_s();
        // The estimators' own relative errors; none where the truth is 0 kg.
        let pct = |e: f64| e.is_finite().then_some(100.0 * e);
        let readings = readout
            .finish()
            .iter()
            .map(|r| LoadReading {
                t_s: r.t_s,
                payload_kg: r.mass_kg,
                hung_kg: r.change_kg(),
                direct_kg: r.direct_kg,
                delta_a_kg: r.delta_a_kg,
                delta_e_kg: r.delta_e_kg,
                direct_error_pct: pct(r.direct_error()),
                delta_a_error_pct: pct(r.delta_a_error()),
                delta_e_error_pct: pct(r.delta_e_error()),
            })
            .collect();
        Self { identified_paper_model: identified, window_s, free_window_s, readings }
    }
}

/// BHA headline numbers: the chamber lengths the cable potentiometers measure.
#[derive(serde::Serialize)]
struct ChamberSummary {
    final_length_m: Vec<f64>,
    final_target_length_m: Vec<f64>,
    rmse_length_mm: Option<f64>,
    /// First time every chamber was within the tube ε of its target (Reach).
    converged_at_s: Option<f64>,
    max_push_force_n: f64,
}

/// A task episode driven by a baseline.
#[derive(serde::Serialize)]
struct EpisodeSummary {
    policy: String,
    episode_return: f64,
}

/// Arm headline numbers.
#[derive(serde::Serialize)]
struct ArmSummary {
    final_alpha_deg: f64,
    final_beta_deg: f64,
    final_length_m: f64,
    final_model_alpha_deg: f64,
    final_payload_kg: f64,
    rmse_alpha_deg: Option<f64>,
    rmse_length_mm: Option<f64>,
}

fn summarise(model: &Model, trace: &Trace, policy: Option<&str>, seed: u64, wall: f64) -> Summary {
    let n = model.chambers();
    let col = |name: &str| trace.column(name).unwrap_or_default();
    let last = |name: &str| col(name).last().copied().unwrap_or(f64::NAN);
    let t_end = last("time_s");
    let pressure_mode = model.action_mode() == ActionMode::Pressure;
    let p = &model.scenario.params;
    let band = p.controller.deadzone_kpa + 3.0 * p.pressure_sensor.noise_std_kpa + 0.5;
    let mut settle = vec![None; n];
    let mut final_err = vec![];
    if pressure_mode {
        for (i, s) in settle.iter_mut().enumerate() {
            let sp = col(&format!("pressure_setpoint_{i}_kpa"));
            let pr = col(&format!("pressure_{i}_kpa"));
            let t = col("time_s");
            let Some(&sp_last) = sp.last() else { continue };
            final_err.push(pr.last().copied().unwrap_or(f64::NAN) - sp_last);
            // Settling: first time after the last setpoint change that |p − p_ref| stays within band.
            let start = sp.iter().rposition(|x| (*x - sp_last).abs() > 1e-9).map_or(0, |c| c + 1);
            let t0 = if start == 0 { 0.0 } else { t[start - 1] };
            let mut first_in = None;
            for k in start..pr.len() {
                match ((pr[k] - sp[k]).abs() <= band, first_in) {
                    (true, None) => first_in = Some(t[k]),
                    (false, _) => first_in = None,
                    _ => {}
                }
            }
            // Under a policy the setpoints move every period: no last change to settle after.
            *s = if policy.is_some() { None } else { first_in.map(|x| x - t0) };
        }
    }
    let period = model.control_period_s();
    let switches = col("valve_switches");
    // Openings per second of the busiest valve is bounded by the PWM rate; here: all valves'
    // openings per second per valve over 1 s windows.
    let window = ((1.0 / period).round() as usize).clamp(1, switches.len().saturating_sub(1).max(1));
    let valves = model.action_space().len().max(1) as f64 * if pressure_mode { 2.0 } else { 1.0 };
    let mut max_hz: f64 = 0.0;
    for w in switches.windows(window + 1) {
        max_hz = max_hz.max((w[window] - w[0]) / (window as f64 * period) / valves);
    }
    let arm = (p.scenario.robot == Robot::Extensa && model.plant.arm().is_some() && trace.columns.iter().any(|c| c == "model_alpha_deg"))
        .then(|| {
            let (a, ta, l, tl) = (col("alpha_deg"), col("target_alpha_deg"), col("length_m"), col("target_length_m"));
            let rmse = |x: &[f64], y: &[f64], scale: f64| {
                let pairs: Vec<f64> = x.iter().zip(y).filter(|(_, r)| r.is_finite()).map(|(a, b)| (a - b).powi(2)).collect();
                (!pairs.is_empty()).then(|| (pairs.iter().sum::<f64>() / pairs.len() as f64).sqrt() * scale)
            };
            ArmSummary {
                final_alpha_deg: last("alpha_deg"),
                final_beta_deg: last("beta_deg"),
                final_length_m: last("length_m"),
                final_model_alpha_deg: last("model_alpha_deg"),
                final_payload_kg: last("payload_kg"),
                rmse_alpha_deg: rmse(&a, &ta, 1.0),
                rmse_length_mm: rmse(&l, &tl, 1e3),
            }
        });
    let chambers = trace.columns.iter().any(|c| c == "chamber_length_0_m").then(|| {
        let (mut sq, mut count) = (0.0, 0usize);
        let (mut lengths, mut targets) = (vec![], vec![]);
        for i in 0..n {
            let (l, tl) = (col(&format!("chamber_length_{i}_m")), col(&format!("target_chamber_length_{i}_m")));
            for (a, b) in l.iter().zip(&tl) {
                sq += (a - b).powi(2);
                count += 1;
            }
            lengths.push(l.last().copied().unwrap_or(f64::NAN));
            targets.push(tl.last().copied().unwrap_or(f64::NAN));
        }
        let t = col("time_s");
        ChamberSummary {
            final_length_m: lengths,
            final_target_length_m: targets,
            rmse_length_mm: (count > 0).then(|| (sq / count as f64).sqrt() * 1e3),
            // Convergence into the tube is the Reach task's metric; elsewhere it means nothing.
            converged_at_s: if p.task.kind == TaskKind::Reach {
                col("converged").iter().position(|c| *c > 0.5).map(|k| t[k])
            } else {
                None
            },
            max_push_force_n: col("push_force_n").iter().cloned().fold(0.0, f64::max),
        }
    });
    let episode = policy.map(|name| EpisodeSummary { policy: name.to_string(), episode_return: col("reward").iter().sum() });
    Summary {
        scenario: p.scenario.name.clone(),
        driver: policy.map_or_else(|| format!("{:?}", protocol::driver_for(model)), |name| format!("Policy {name}")),
        seed,
        simulated_s: t_end,
        wall_s: wall,
        realtime_factor: if wall > 0.0 { t_end / wall } else { f64::INFINITY },
        final_pressure_kpa: (0..n).map(|i| last(&format!("pressure_{i}_kpa"))).collect(),
        final_setpoint_error_kpa: final_err,
        settle_time_s: settle,
        mean_valve_openings_per_s: max_hz,
        air_supplied_l_anr: last("supplied_g") * 1e-3 / softpneu::consts::RHO0_ANR * 1e3,
        air_exhausted_l_anr: last("exhausted_g") * 1e-3 / softpneu::consts::RHO0_ANR * 1e3,
        arm,
        chambers,
        episode,
        policy_build_s: None,
        load_estimates: None,
        hand_moves: Vec::new(),
    }
}

fn print_summary(model: &Model, s: &Summary) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(
        out,
        "{} ({}): {:.1} s simulated in {:.2} s ({:.0}× real time), seed {}",
        s.scenario, s.driver, s.simulated_s, s.wall_s, s.realtime_factor, s.seed
    );
    if let Some(b) = s.policy_build_s {
        let _ = writeln!(out, "  before it, {b:.2} s building the baseline (identifying its models on the twin; once per process)");
    }
    let _ = write!(out, "{:>8} {:>12} {:>12} {:>10}", "chamber", "final kPa", "error kPa", "settle s");
    let _ = writeln!(out, "{}", if s.chambers.is_some() { format!(" {:>10} {:>10}", "L mm", "target mm") } else { String::new() });
    for i in 0..model.chambers() {
        let err = s.final_setpoint_error_kpa.get(i).map_or("-".into(), |e| format!("{e:+.2}"));
        let settle = s.settle_time_s.get(i).copied().flatten().map_or("-".into(), |t| format!("{t:.3}"));
        let _ = write!(out, "{:>8} {:>12.2} {:>12} {:>10}", i, s.final_pressure_kpa[i], err, settle);
        let lengths = s
            .chambers
            .as_ref()
            .map_or(String::new(), |c| format!(" {:>10.1} {:>10.1}", c.final_length_m[i] * 1e3, c.final_target_length_m[i] * 1e3));
        let _ = writeln!(out, "{lengths}");
    }
    if let Some(c) = &s.chambers {
        let rmse = c.rmse_length_mm.map_or("-".into(), |x| format!("{x:.1} mm"));
        let converged = match (model.scenario.params.task.kind, c.converged_at_s) {
            (TaskKind::Reach, Some(t)) => format!("; within the tube ε at {t:.2} s"),
            (TaskKind::Reach, None) => "; never within the tube ε".into(),
            _ => String::new(),
        };
        let _ = writeln!(out, "chamber lengths: RMSE to target {rmse}{converged}; largest push {:.1} N", c.max_push_force_n);
    }
    if let Some(e) = &s.episode {
        let _ = writeln!(out, "episode under {}: return {:.2}", e.policy, e.episode_return);
    }
    if let Some(a) = &s.arm {
        let _ = writeln!(
            out,
            "arm: α {:.2}° (Eq. 5 from measured pressures: {:.2}°), β {:.2}°, L {:.4} m, payload {:.2} kg",
            a.final_alpha_deg, a.final_model_alpha_deg, a.final_beta_deg, a.final_length_m, a.final_payload_kg
        );
        if let (Some(ra), Some(rl)) = (a.rmse_alpha_deg, a.rmse_length_mm) {
            let _ = writeln!(out, "tracking RMSE: α {ra:.2}°, L {rl:.1} mm");
        }
    }
    let air = format!("air: {:.2} L ANR supplied, {:.2} L ANR exhausted", s.air_supplied_l_anr, s.air_exhausted_l_anr);
    let _ = match model.scenario.params.valve_kind {
        ValveKind::OnOff => writeln!(
            out,
            "valves: {:.0} openings/s per valve in the busiest second (PWM limit {} Hz); {air}",
            s.mean_valve_openings_per_s, model.scenario.params.valve.max_switching_hz
        ),
        ValveKind::Proportional => writeln!(out, "valves: proportional pressure regulators; {air}"),
    };
    if let Some(l) = &s.load_estimates {
        print_loads(&mut out, l);
    }
    for (k, m) in s.hand_moves.iter().enumerate() {
        let _ = writeln!(
            out,
            "hand move {} ({:.2}–{:.2} s): moved the tip {:.1} cm; {:.0} % of it kept until {}; drift {:.1} mm from 3 s after the let-go",
            k + 1,
            m.grip_s,
            m.let_go_s,
            m.moved_cm,
            m.kept_pct,
            if k + 1 < s.hand_moves.len() { "the next move" } else { "the end" },
            m.drift_after_mm
        );
    }
}

/// The load estimators' readings, as the ExtenSA paper's Fig. 8–9 reads them.
fn print_loads(out: &mut impl std::io::Write, l: &LoadSummary) {
    if l.readings.is_empty() {
        let _ =
            writeln!(out, "load estimates: none (the payload did not change during the run, so there is no free state to read against)");
        return;
    }
    let _ = writeln!(
        out,
        "load estimates (ExtenSA paper §4.2–4.3: means over {:.1} s against the free state's {:.1} s before the first change):",
        l.window_s, l.free_window_s
    );
    if let Some(id) = &l.identified_paper_model {
        let _ = writeln!(
            out,
            "  on the paper model identified first: k = {:.1} N/m [{:.1}, {:.1}] (Eq. 5 on a pressure loop, {:.1} s)",
            id.stiffness_n_m, id.ci95_n_m[0], id.ci95_n_m[1], id.seconds
        );
    }
    if l.free_window_s < l.window_s {
        let _ =
            writeln!(out, "  the first change came within one window of the start: the free state averages only {:.2} s", l.free_window_s);
    }
    let _ = writeln!(
        out,
        "{:>9} {:>11} {:>9} {:>17} {:>17} {:>17}",
        "read s", "payload kg", "hung kg", "direct kg (err)", "ΔA kg (err)", "ΔE kg (err)"
    );
    let cell = |kg: f64, err: Option<f64>| format!("{kg:.3} ({})", err.map_or("-".into(), |e| format!("{e:.1} %")));
    for r in &l.readings {
        let _ = writeln!(
            out,
            "{:>9.2} {:>11.3} {:>9.3} {:>17} {:>17} {:>17}",
            r.t_s,
            r.payload_kg,
            r.hung_kg,
            cell(r.direct_kg, r.direct_error_pct),
            cell(r.delta_a_kg, r.delta_a_error_pct),
            cell(r.delta_e_kg, r.delta_e_error_pct)
        );
    }
}
