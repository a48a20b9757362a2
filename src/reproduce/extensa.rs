//! The ExtenSA paper's experiments: the identification of the paper model every one of them
//! runs on, then open-loop tracking (§4.1), the sinusoid and static-load estimation (§4.2–4.3),
//! the sweeps of the static-load protocol over the deadzone and the payload, and §3.3.1's
//! deadzone trade-off: each runs, then writes its table, traces and figures.

use super::report::{row, Check, Section};
use super::{break_wraps, col, fmt_key, pct, short, Ctx, Options, Outcome, Plan, IDENTIFICATION_SEED};
use crate::{parallel, write_csv};
use anyhow::Result;
use softpneu::experiments::deadzone::{self as dzx, DeadzonePoint, DeadzoneSpec};
use softpneu::experiments::extensa::{self as ex, LoadRun, StaticLoadSpec};
use softpneu::experiments::identify::{self, Identification};
use softpneu::experiments::{mean_std, Trace};
use softpneu::scenario::Rig;
use softpneu_output::plot::{self, BarGroup, Mark, Panel, Series};
use std::path::Path;
use std::time::Instant;

/// `rig` with the identified paper model first among its overrides (so that an explicit
/// `--extensa-set paper_model.stiffness_n_m=…` comes after it, and wins).
pub(super) fn identified(rig: &Rig, id: &Identification) -> Rig {
    Rig { file: rig.file.clone(), overrides: std::iter::once(id.override_string()).chain(rig.overrides.iter().cloned()).collect() }
}

/// The identification of the paper model on the twin, run before (and for) every ExtenSA
/// experiment: its section, and the options every ExtenSA experiment then runs with (their
/// controller and estimators believe in the identified paper model; an explicit
/// `--extensa-set paper_model.stiffness_n_m=…` comes after it, and wins).
pub(super) fn identification(opts: &Options, plan: &Plan, bar: &super::Bar) -> Result<(Options, Section)> {
    let t0 = Instant::now();
    let r = identify::paper_stiffness(&plan.identify, opts.seed + IDENTIFICATION_SEED, &opts.extensa, &bar.sink());
    bar.done("ExtenSA identification of the paper model (Eq. 5 on a pressure loop)", t0);
    let id = r?;
    let mut identified_opts = opts.clone();
    identified_opts.extensa = identified(&opts.extensa, &id);
    Ok((identified_opts, identification_section(&id, &opts.out)?))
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

/// §4.1: the open-loop tracking run, its table and trace.
pub(super) fn tracking(ctx: &Ctx<'_>) -> Outcome {
    let t0 = Instant::now();
    let r = ex::tracking(ctx.plan.tracking_s, ctx.seed, &ctx.opts.extensa, &ctx.bar.sink());
    ctx.bar.done("ExtenSA open-loop tracking (Fig. 6C)", t0);
    Ok((vec![tracking_section(&r?, &ctx.opts.out)?], Vec::new()))
}

/// §4.2: the sinusoid runs with 0.5 kg (at the experiment's seed) and 0.9 kg (at the next),
/// each over [`Plan::spread_seeds`] seeds (its own seed first), and their table.
pub(super) fn sinusoid(ctx: &Ctx<'_>) -> Outcome {
    let (plan, ov, sink) = (ctx.plan, &ctx.opts.extensa, ctx.bar.sink());
    let t0 = Instant::now();
    let runs = [0.5, 0.9].map(|m| (m, ctx.seed + if m < 0.7 { 0 } else { 1 }));
    let r = parallel::grid(runs.len(), plan.spread_seeds as usize, |k, j| {
        Ok(ex::sinusoid(runs[k].0, plan.sinusoid_period_s, 1, spread_seed(runs[k].1, j), ov, &sink)?)
    });
    ctx.bar.done("ExtenSA sinusoid estimation (Fig. 7)", t0);
    Ok((vec![sinusoid_section(&r?, plan, &ctx.opts.out)?], Vec::new()))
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

/// §4.3: the static-load run over [`Plan::spread_seeds`] seeds (the experiment's own first),
/// its table, figures and checks.
pub(super) fn static_load(ctx: &Ctx<'_>) -> Outcome {
    let t0 = Instant::now();
    let (plan, sink) = (ctx.plan, ctx.bar.sink());
    let r = parallel::units(plan.spread_seeds as usize, |j| {
        Ok(ex::static_load(&plan.static_load, spread_seed(ctx.seed, j), &ctx.opts.extensa, &sink)?)
    });
    ctx.bar.done("ExtenSA static loads (Fig. 8–9)", t0);
    let mut checks = Vec::new();
    Ok((vec![static_load_section(&r?, &ctx.opts.out, &mut checks)?], checks))
}

/// The runs of the trade-off, with the key prefix of each: the rig as shipped (segmented line,
/// heat transfer, 1 kPa quantum, on-off law), the same rig under the saturated proportional duty
/// law, and under the earlier chain (delay line, polytropic gas, 0.1 kPa quantum) with its on-off law.
pub(super) const TRADEOFF_LAWS: [(&str, &[&str]); 3] =
    [("", &[]), ("proportional_", dzx::PROPORTIONAL_LAW), ("earlier_chain_", dzx::EARLIER_CHAIN)];

/// §3.3.1's trade-off: the pressure loop holding 80 kPa at each deadzone width, under each of
/// [`TRADEOFF_LAWS`] (every law × width in parallel; one list of points per law), its table,
/// figure and checks.
pub(super) fn tradeoff(ctx: &Ctx<'_>) -> Outcome {
    let (opts, plan, bar) = (ctx.opts, ctx.plan, ctx.bar);
    let (seed, sink) = (ctx.seed, bar.sink());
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
    let mut checks = Vec::new();
    Ok((vec![tradeoff_section(&r, &plan.tradeoff, &opts.out, &mut checks)?], checks))
}

/// A sweep of the static-load protocol over one parameter: what it is called and where it goes.
struct SweepSpec {
    /// The experiment's `--only` name.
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
/// point runs `plan.sweep_seeds` seeds from the experiment's (every point × seed in parallel).
fn run_sweep(
    ctx: &Ctx<'_>,
    sweep: &SweepSpec,
    values: &[f64],
    point: &(dyn Fn(f64) -> (Vec<String>, f64) + Sync),
) -> Result<Vec<Vec<ex::EstimateResult>>> {
    let (plan, ov, sink) = (ctx.plan, &ctx.opts.extensa, ctx.bar.sink());
    let t0 = Instant::now();
    let r = parallel::grid(values.len(), plan.sweep_seeds as usize, |p, s| {
        let (extra, mass) = point(values[p]);
        let o = ov.with(extra);
        let spec = StaticLoadSpec { loads: vec![(plan.sweep_load.loads[0].0, mass)], ..plan.sweep_load.clone() };
        Ok(ex::static_load(&spec, ctx.seed + s as u64, &o, &sink)?.results[0])
    })?;
    ctx.bar.done(&format!("ExtenSA {}", sweep.only), t0);
    Ok(r)
}

/// The static-load protocol at each deadzone width (0.92 kg), its table, figure and checks.
pub(super) fn deadzone_sweep(ctx: &Ctx<'_>) -> Outcome {
    let res = run_sweep(ctx, &DEADZONE_SWEEP, &ctx.plan.deadzones_kpa, &|d| (vec![format!("controller.deadzone_kpa={d}")], 0.92))?;
    let mut checks = Vec::new();
    Ok((vec![deadzone_section(&res, ctx.plan, &ctx.opts.out, &mut checks)?], checks))
}

/// The static-load protocol at each payload (2 kPa deadzone), its table, figure and checks.
pub(super) fn payload_sweep(ctx: &Ctx<'_>) -> Outcome {
    let res = run_sweep(ctx, &PAYLOAD_SWEEP, &ctx.plan.payloads_kg, &|m| (vec![], m))?;
    let mut checks = Vec::new();
    Ok((vec![payload_section(&res, ctx.plan, &ctx.opts.out, &mut checks)?], checks))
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
