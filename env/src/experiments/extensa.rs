//! The ExtenSA paper's experiments: open-loop tracking under the model-based feed-forward
//! controller (§4.1, Fig. 6C), the state-change load estimation on a sinusoid (§4.2, Fig. 7) and
//! the static loads with the direct, ΔA and ΔE estimators (§4.3, Fig. 8–9).

use super::{builtin, report, report_rest, rms, Rig, Trace};
use crate::error::ArgumentError;
use crate::error::{Error, Progress, Result};
use crate::paper_models::extensa::{FeedForward, LoadEstimator};
use crate::scenario::{Robot, TaskKind};
use crate::sim::{step, Action, Model, StepOutput};
use std::f64::consts::TAU;

/// Trace rows are recorded every this many control periods (0.1 s at the default 10 ms).
const RECORD_EVERY: usize = 10;

/// Estimates and their relative errors for one applied payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateResult {
    /// The payload hanging when the estimate was read, kg.
    pub mass_kg: f64,
    /// The payload that hung in the free state, kg (0 in the papers' protocols): the
    /// state-change estimators (ΔA, ΔE) estimate `mass_kg − free_kg`, the direct one `mass_kg`.
    pub free_kg: f64,
    /// When the estimate was read (the end of its averaging window), s.
    pub t_s: f64,
    /// Eq. 11, kg.
    pub direct_kg: f64,
    /// Eq. 16 with ΔA, kg.
    pub delta_a_kg: f64,
    /// Eq. 16 with ΔE, kg.
    pub delta_e_kg: f64,
    /// Mean measured α in the free state, deg.
    pub alpha_free_deg: f64,
    /// Mean measured α when the estimate is read, deg.
    pub alpha_loaded_deg: f64,
    /// Mean modelled α (Eq. 5 from measured pressures) in the free state, deg.
    pub model_free_deg: f64,
    /// Mean modelled α when the estimate is read, deg.
    pub model_loaded_deg: f64,
}

impl EstimateResult {
    /// The mass hung since the free state, kg: what ΔA and ΔE estimate.
    pub fn change_kg(&self) -> f64 {
        self.mass_kg - self.free_kg
    }
    /// |m̂ − Δm| / |Δm| for ΔA (NaN when Δm = 0).
    pub fn delta_a_error(&self) -> f64 {
        relative_error(self.delta_a_kg, self.change_kg())
    }
    /// |m̂ − Δm| / |Δm| for ΔE (NaN when Δm = 0).
    pub fn delta_e_error(&self) -> f64 {
        relative_error(self.delta_e_kg, self.change_kg())
    }
    /// |m̂ − m| / m for the direct estimator (NaN when m = 0).
    pub fn direct_error(&self) -> f64 {
        relative_error(self.direct_kg, self.mass_kg)
    }
}

/// |estimate − truth| / |truth|, NaN for a truth of 0 (a relative error it does not have).
fn relative_error(estimate: f64, truth: f64) -> f64 {
    if truth == 0.0 {
        f64::NAN
    } else {
        (estimate - truth).abs() / truth.abs()
    }
}

/// An estimation run: one result per load (static) or at the end (sinusoid), and the trace.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadRun {
    /// The estimates, in the order they were read.
    pub results: Vec<EstimateResult>,
    /// Every 0.1 s: time, payload, measured and modelled α, the window means and the three
    /// running estimates (NaN before the free state is marked).
    pub trace: Trace,
}

/// The measured gauge pressures of the first `n` chambers, Pa (the paper model's unit).
fn measured_pa(out: &StepOutput, n: usize) -> [f64; crate::physics::pneumatics::MAX_CHAMBERS] {
    let mut p = [0.0; crate::physics::pneumatics::MAX_CHAMBERS];
    for (pi, m) in p.iter_mut().zip(&out.pressure_meas_kpa[..n]) {
        *pi = m * 1e3;
    }
    p
}

/// Feeds one step's readings (IMU α, wire L, measured pressures) to the estimator.
fn push(est: &mut LoadEstimator, out: &StepOutput, n: usize) -> Result<()> {
    let a = out.arm.ok_or_else(|| {
        Error::Argument(ArgumentError::invalid("experiments::extensa", "scenario", "the ExtenSA experiments need an arm"))
    })?;
    let p = measured_pa(out, n);
    est.push(a.imu_alpha_rad, a.wire_length_m, &p[..n]);
    Ok(())
}

/// The result from the estimator's current window against the free state `free` (α, α_model).
fn result(mass_kg: f64, free_kg: f64, t_s: f64, est: &LoadEstimator, free: [f64; 2]) -> EstimateResult {
    let e = est.estimates().unwrap_or_default();
    let mean = est.mean();
    EstimateResult {
        mass_kg,
        free_kg,
        t_s,
        direct_kg: e.direct_kg,
        delta_a_kg: e.delta_a_kg,
        delta_e_kg: e.delta_e_kg,
        alpha_free_deg: free[0].to_degrees(),
        alpha_loaded_deg: mean[0].to_degrees(),
        model_free_deg: free[1].to_degrees(),
        model_loaded_deg: mean[1].to_degrees(),
    }
}

/// The averaging window of the static-load protocol (§4.3), s: the 2 s before each reading.
pub const STATIC_WINDOW_S: f64 = 2.0;

/// The papers' reading of the three load estimators over a run (§4.2–4.3), fed each control
/// period's output in turn: the window that ends as the payload first changes is the free
/// state; the window that ends as it changes again, and the one at the run's end, are each read
/// against it, with the payload that hung in that window.
pub struct LoadReadout {
    est: LoadEstimator,
    chambers: usize,
    /// The payload of the last output pushed, kg.
    hanging: Option<f64>,
    /// The free state: its payload, kg, and its (α, α_model) means, rad.
    free: Option<(f64, [f64; 2])>,
    /// How many samples the free state's window averaged.
    free_samples: usize,
    last_t: f64,
    results: Vec<EstimateResult>,
}

impl LoadReadout {
    /// A readout over a moving window of `window_s` (at least one control period) on the
    /// ExtenSA `model`, with its scenario's paper model and gravity.
    pub fn new(model: &Model, window_s: f64) -> Result<Self> {
        let dt = model.control_period_s();
        if !(window_s.is_finite() && window_s >= dt) {
            return Err(Error::Argument(ArgumentError::OutOfRange {
                function: "experiments::extensa::LoadReadout".into(),
                argument: "window_s".into(),
                value: window_s,
                min: dt,
                max: f64::INFINITY,
                unit: "s (at least one control period)".into(),
            }));
        }
        if model.scenario.params.scenario.robot != Robot::Extensa {
            return Err(Error::Argument(ArgumentError::invalid(
                "experiments::extensa::LoadReadout",
                "model",
                "the load estimators are the ExtenSA's",
            )));
        }
        let ff = FeedForward::for_scenario(&model.scenario.params);
        let window = (window_s / dt).round().max(1.0) as usize;
        let est = LoadEstimator::checked("experiments::extensa::LoadReadout", ff.model, model.scenario.params.arm.gravity_m_s2, window)?;
        Ok(Self { est, chambers: model.chambers(), hanging: None, free: None, free_samples: 0, last_t: 0.0, results: Vec::new() })
    }

    /// Takes one control period's output (reading the window before it when its payload differs
    /// from the last one's).
    pub fn push(&mut self, out: &StepOutput) -> Result<()> {
        let payload = out.arm.map_or(f64::NAN, |a| a.payload_kg);
        if let Some(prev) = self.hanging {
            if payload != prev {
                self.read(prev);
            }
        }
        push(&mut self.est, out, self.chambers)?;
        self.hanging = Some(payload);
        self.last_t = out.time_s;
        Ok(())
    }

    fn read(&mut self, hanging_kg: f64) {
        match self.free {
            None => {
                self.est.mark_free();
                let mean = self.est.mean();
                self.free = Some((hanging_kg, [mean[0], mean[1]]));
                self.free_samples = self.est.measurements();
            }
            Some((free_kg, f)) => self.results.push(result(hanging_kg, free_kg, self.last_t, &self.est, f)),
        }
    }

    /// The estimator, with its current window.
    pub fn estimator(&self) -> &LoadEstimator {
        &self.est
    }

    /// How many samples the free state averaged (0 before the payload first changed); fewer than
    /// the window's when the first change came within one window of the start.
    pub fn free_samples(&self) -> usize {
        self.free_samples
    }

    /// The readings: one per payload change after the first, and one at the end (none when the
    /// payload never changed).
    pub fn finish(mut self) -> Vec<EstimateResult> {
        if let (Some(h), Some(_)) = (self.hanging, self.free) {
            self.read(h);
        }
        self.results
    }
}

/// The averaging window of the load readout a scripted run of `model` (`softpneu run`)
/// reports, as the papers' load experiments read it: the ExtenSA held or tracking under the
/// feed-forward controller (the protocol's
/// [`Driver::FeedForward`](crate::protocol::Driver::FeedForward)) while its payload changes.
/// One reference period for a track task (§4.2's moving means over a period), else
/// [`STATIC_WINDOW_S`] (§4.3). None for any other run.
pub fn load_experiment_window_s(model: &Model) -> Option<f64> {
    let p = &model.scenario.params;
    let applies = p.scenario.robot == Robot::Extensa
        && crate::protocol::driver_for(model) == crate::protocol::Driver::FeedForward
        && matches!(p.task.kind, TaskKind::Hold | TaskKind::Track)
        && !p.payload.events.is_empty();
    applies.then_some(if p.task.kind == TaskKind::Track { p.task.track_period_s } else { STATIC_WINDOW_S })
}

fn estimation_trace() -> Trace {
    let columns = [
        "time_s",
        "payload_kg",
        "alpha_cmd_deg",
        "alpha_meas_deg",
        "alpha_model_deg",
        "alpha_meas_mean_deg",
        "alpha_model_mean_deg",
        "length_meas_m",
        "direct_kg",
        "delta_a_kg",
        "delta_e_kg",
    ];
    Trace { columns: columns.iter().map(|c| c.to_string()).collect(), rows: Vec::new(), valves: None }
}

fn record(
    trace: &mut Trace,
    out: &StepOutput,
    alpha_cmd: f64,
    est: &LoadEstimator,
    n: usize,
    model: &crate::paper_models::extensa::PaperModel,
) {
    let a = out.arm.expect("checked by push");
    let p = measured_pa(out, n);
    let (alpha_model, _, _) = model.configuration(&p[..n]);
    let mean = est.mean();
    let e = est.estimates();
    let nan = f64::NAN;
    trace.rows.push(vec![
        out.time_s,
        a.payload_kg,
        alpha_cmd.to_degrees(),
        a.imu_alpha_rad.to_degrees(),
        alpha_model.to_degrees(),
        mean[0].to_degrees(),
        mean[1].to_degrees(),
        a.wire_length_m,
        e.map_or(nan, |e| e.direct_kg),
        e.map_or(nan, |e| e.delta_a_kg),
        e.map_or(nan, |e| e.delta_e_kg),
    ]);
}

/// The static-load protocol: hold a configuration under the feed-forward controller, hang
/// payloads at given times, read the estimates just before the next load and at the end.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticLoadSpec {
    /// (time, total payload from then on): times increasing, masses > 0, kg.
    pub loads: Vec<(f64, f64)>,
    /// End of the run, s (after the last load).
    pub end_s: f64,
    /// Averaging window before each reading (and before the first load, the free state), s.
    pub window_s: f64,
    /// Commanded bending angle, deg.
    pub alpha_deg: f64,
    /// Commanded bending direction, deg.
    pub beta_deg: f64,
    /// Commanded length, m.
    pub length_m: f64,
}

impl StaticLoadSpec {
    /// §4.3: α = 57°, β = 0, L = 0.35 m; 0.92 kg at 68 s and another 0.92 kg at 103 s; 2 s windows.
    pub fn paper() -> Self {
        Self {
            loads: vec![(68.0, 0.92), (103.0, 1.84)],
            end_s: 140.0,
            window_s: STATIC_WINDOW_S,
            alpha_deg: 57.0,
            beta_deg: 0.0,
            length_m: 0.35,
        }
    }

    /// One payload hung after `settle_s`, read `settle_s` later, the paper's configuration.
    pub fn single(mass_kg: f64, settle_s: f64, window_s: f64) -> Self {
        Self { loads: vec![(settle_s, mass_kg)], end_s: 2.0 * settle_s, window_s, ..Self::paper() }
    }

    fn validate(&self, dt: f64, initial_kg: f64) -> Result<()> {
        let bad = |message: String| {
            Error::Argument(ArgumentError::Invalid {
                function: "experiments::extensa::static_load".into(),
                argument: "loads, end_s".into(),
                reason: message,
            })
        };
        if self.loads.is_empty() {
            return Err(bad("at least one load is needed".into()));
        }
        let (mut last, mut hanging) = (self.window_s, initial_kg);
        for &(t, m) in &self.loads {
            if !(t.is_finite() && m.is_finite() && m > 0.0 && t >= last + dt) {
                return Err(bad(format!("load ({t} s, {m} kg): times must increase, leave one window before each, and masses be > 0")));
            }
            if m == hanging {
                return Err(bad(format!("load ({t} s, {m} kg) leaves the payload as it was ({hanging} kg): nothing changes to read")));
            }
            (last, hanging) = (t + self.window_s, m);
        }
        if !(self.end_s >= last && self.window_s > 0.0) {
            return Err(bad(format!("end_s = {} must leave a window of {} s after the last load", self.end_s, self.window_s)));
        }
        Ok(())
    }
}

/// §4.3: runs `spec` on the built-in `extensa` scenario on `rig` (e.g. with
/// `controller.deadzone_kpa=0`); the free state is the window before the first load.
pub fn static_load(spec: &StaticLoadSpec, seed: u64, rig: &Rig, progress: Progress) -> Result<LoadRun> {
    let events: Vec<String> = spec.loads.iter().map(|(t, m)| format!("{{t_s = {t}, mass_kg = {m}}}")).collect();
    let m = builtin("extensa", &rig.with([format!("payload.events = [{}]", events.join(", "))]))?;
    let dt = m.control_period_s();
    spec.validate(dt, m.scenario.params.payload.mass_kg)?;
    let n = m.chambers();
    let ff = FeedForward::for_scenario(&m.scenario.params);
    let alpha = spec.alpha_deg.to_radians();
    let mut sp = [0.0; crate::physics::pneumatics::MAX_CHAMBERS];
    ff.setpoints(alpha, spec.beta_deg.to_radians(), spec.length_m, &mut sp[..n]);
    let mut readout = LoadReadout::new(&m, spec.window_s)?;
    let mut st = m.reset(seed, 0)?;
    let steps = (spec.end_s / dt).round() as usize;
    let mut trace = estimation_trace();
    for k in 1..=steps {
        let out = step(&m, &mut st, &Action::Pressure(&sp[..n]))?;
        readout.push(&out)?;
        if k % RECORD_EVERY == 0 {
            record(&mut trace, &out, alpha, readout.estimator(), n, &ff.model);
        }
        report(k, progress)?;
    }
    report_rest(steps, progress)?;
    let results = readout.finish();
    if results.len() != spec.loads.len() {
        return Err(Error::Argument(ArgumentError::invalid(
            "experiments::extensa::static_load",
            "loads",
            format!("{} loads gave {} readings: a load changed nothing the run could read", spec.loads.len(), results.len()),
        )));
    }
    Ok(LoadRun { results, trace })
}

/// §4.2: α follows 45° + 15° sin(2πt/T) at β = 0, L = 0.35 m under the feed-forward controller;
/// the first period is the free state, then `mass_kg` is hung; quantities are moving means over
/// one period, and the estimate is read after `periods` loaded periods.
pub fn sinusoid(mass_kg: f64, period_s: f64, periods: usize, seed: u64, rig: &Rig, progress: Progress) -> Result<LoadRun> {
    if !(period_s.is_finite() && period_s > 0.0 && periods >= 1 && mass_kg > 0.0) {
        return Err(Error::Argument(ArgumentError::Invalid {
            function: "experiments::extensa::sinusoid".into(),
            argument: "period_s, periods, mass_kg".into(),
            reason: format!("need a period > 0 s ({period_s}), ≥ 1 loaded period ({periods}) and a mass > 0 kg ({mass_kg})"),
        }));
    }
    let m = builtin("extensa", &rig.with([format!("payload.events = [{{t_s = {period_s}, mass_kg = {mass_kg}}}]")]))?;
    if m.scenario.params.payload.mass_kg == mass_kg {
        return Err(Error::Argument(ArgumentError::invalid(
            "experiments::extensa::sinusoid",
            "mass_kg",
            format!("{mass_kg} kg is the payload the rig starts with: hanging it changes nothing to read"),
        )));
    }
    let n = m.chambers();
    let ff = FeedForward::for_scenario(&m.scenario.params);
    let dt = m.control_period_s();
    let window = (period_s / dt).round().max(1.0) as usize;
    let mut readout = LoadReadout::new(&m, window as f64 * dt)?;
    let mut st = m.reset(seed, 0)?;
    let mut sp = [0.0; crate::physics::pneumatics::MAX_CHAMBERS];
    let mut trace = estimation_trace();
    let steps = window * (periods + 1);
    for k in 1..=steps {
        let t = k as f64 * dt;
        let alpha = (45.0 + 15.0 * (TAU * t / period_s).sin()).to_radians();
        ff.setpoints(alpha, 0.0, 0.35, &mut sp[..n]);
        let out = step(&m, &mut st, &Action::Pressure(&sp[..n]))?;
        readout.push(&out)?;
        if k % RECORD_EVERY == 0 {
            record(&mut trace, &out, alpha, readout.estimator(), n, &ff.model);
        }
        report(k, progress)?;
    }
    report_rest(steps, progress)?;
    let results = readout.finish();
    if results.len() != 1 {
        return Err(Error::Argument(ArgumentError::invalid(
            "experiments::extensa::sinusoid",
            "mass_kg",
            format!("the run gave {} readings, not one: the payload did not change once", results.len()),
        )));
    }
    Ok(LoadRun { results, trace })
}

/// The Fig. 6 command: keyframes (fraction of the run, α deg, β deg, L m) as a joystick user
/// would give them — elongate, shorten, bend, rotate the bending direction a full turn, then
/// bend and stretch together and return — joined by minimum-jerk blends.
pub const JOYSTICK: [(f64, f64, f64, f64); 11] = [
    (0.00, 0.0, 0.0, 0.35),
    (0.06, 0.0, 0.0, 0.35),
    (0.16, 0.0, 0.0, 0.45),
    (0.26, 0.0, 0.0, 0.30),
    (0.34, 0.0, 0.0, 0.38),
    (0.44, 45.0, 0.0, 0.38),
    (0.58, 45.0, 180.0, 0.38),
    (0.72, 45.0, 360.0, 0.38),
    (0.82, 30.0, 360.0, 0.45),
    (0.92, 60.0, 360.0, 0.33),
    (1.00, 0.0, 360.0, 0.35),
];

/// The command (α rad, β rad, L m) at time `t` of a run of `duration_s` following [`JOYSTICK`].
pub fn joystick_command(t: f64, duration_s: f64) -> (f64, f64, f64) {
    let f = (t / duration_s).clamp(0.0, 1.0);
    let k = JOYSTICK.iter().rposition(|kf| kf.0 <= f).unwrap_or(0).min(JOYSTICK.len() - 2);
    let (a, b) = (JOYSTICK[k], JOYSTICK[k + 1]);
    let u = ((f - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
    let s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u); // minimum-jerk blend
    let lerp = |x: f64, y: f64| x + (y - x) * s;
    (lerp(a.1, b.1).to_radians(), lerp(a.2, b.2).to_radians(), lerp(a.3, b.3))
}

/// The result of the open-loop tracking run.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingResult {
    /// RMS of measured (IMU) − commanded α, deg.
    pub rmse_alpha_deg: f64,
    /// RMS of measured − commanded β (wrapped), deg, while the commanded α ≥ 15° (β is
    /// undefined for a straight arm).
    pub rmse_beta_deg: f64,
    /// RMS of measured (wire) − commanded L, mm.
    pub rmse_length_mm: f64,
    /// Fraction of the run in which Eq. 8 asked for pressures outside the limits.
    pub saturated_fraction: f64,
    /// Every 0.1 s: commands, measurements, ground truth and the setpoints of Eq. 8.
    pub trace: Trace,
}

/// §4.1, Fig. 6C: the arm follows [`JOYSTICK`] over `duration_s` by Eq. 8 alone (open loop).
pub fn tracking(duration_s: f64, seed: u64, rig: &Rig, progress: Progress) -> Result<TrackingResult> {
    let m = builtin("extensa", rig)?;
    let n = m.chambers();
    let ff = FeedForward::for_scenario(&m.scenario.params);
    let dt = m.control_period_s();
    let steps = (duration_s / dt).round() as usize;
    let mut st = m.reset(seed, 0)?;
    let mut sp = [0.0; crate::physics::pneumatics::MAX_CHAMBERS];
    let mut columns: Vec<String> = [
        "time_s",
        "alpha_cmd_deg",
        "beta_cmd_deg",
        "length_cmd_m",
        "alpha_meas_deg",
        "beta_meas_deg",
        "length_meas_m",
        "alpha_deg",
        "beta_deg",
        "length_m",
    ]
    .iter()
    .map(|c| c.to_string())
    .collect();
    columns.extend((0..n).map(|i| format!("setpoint_{i}_kpa")));
    let mut trace = Trace { columns, rows: Vec::with_capacity(steps / RECORD_EVERY + 1), valves: None };
    let (mut ea, mut eb, mut el) = (Vec::with_capacity(steps), Vec::with_capacity(steps), Vec::with_capacity(steps));
    let mut saturated = 0usize;
    let wrap = |d: f64| (d + 180.0).rem_euclid(360.0) - 180.0;
    for k in 1..=steps {
        let (ac, bc, lc) = joystick_command(k as f64 * dt, duration_s);
        saturated += ff.setpoints(ac, bc, lc, &mut sp[..n]) as usize;
        let out = step(&m, &mut st, &Action::Pressure(&sp[..n]))?;
        let a = out.arm.ok_or_else(|| {
            Error::Argument(ArgumentError::invalid("experiments::extensa::tracking", "scenario", "tracking needs an arm"))
        })?;
        let (am, bm) = (a.imu_alpha_rad.to_degrees(), a.imu_beta_rad.to_degrees());
        ea.push(am - ac.to_degrees());
        if ac.to_degrees() >= 15.0 {
            eb.push(wrap(bm - bc.to_degrees()));
        }
        el.push((a.wire_length_m - lc) * 1e3);
        if k % RECORD_EVERY == 0 {
            let mut row = vec![
                out.time_s,
                ac.to_degrees(),
                wrap(bc.to_degrees()),
                lc,
                am,
                bm,
                a.wire_length_m,
                a.alpha_rad.to_degrees(),
                a.beta_rad.to_degrees(),
                a.length_m,
            ];
            row.extend_from_slice(&sp[..n]);
            trace.rows.push(row);
        }
        report(k, progress)?;
    }
    report_rest(steps, progress)?;
    Ok(TrackingResult {
        rmse_alpha_deg: rms(ea.into_iter()),
        rmse_beta_deg: rms(eb.into_iter()),
        rmse_length_mm: rms(el.into_iter()),
        saturated_fraction: saturated as f64 / steps.max(1) as f64,
        trace,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joystick_command_hits_its_keyframes_and_is_continuous() {
        for kf in JOYSTICK {
            let (a, b, l) = joystick_command(kf.0 * 100.0, 100.0);
            assert!((a.to_degrees() - kf.1).abs() < 1e-9 && (b.to_degrees() - kf.2).abs() < 1e-9 && (l - kf.3).abs() < 1e-12);
        }
        let mut last = joystick_command(0.0, 100.0);
        for k in 1..=10_000 {
            let c = joystick_command(k as f64 * 0.01, 100.0);
            assert!((c.0 - last.0).abs() < 0.01 && (c.1 - last.1).abs() < 0.01 && (c.2 - last.2).abs() < 1e-3);
            last = c;
        }
    }

    #[test]
    fn static_load_spec_is_validated() {
        let bad = StaticLoadSpec { loads: vec![(10.0, 0.5), (5.0, 1.0)], ..StaticLoadSpec::paper() };
        let e = static_load(&bad, 0, &Rig::default(), &crate::error::no_progress).unwrap_err();
        assert!(
            matches!(e, Error::Scenario(crate::error::ScenarioError::Inconsistent { .. }) | Error::Argument(ArgumentError::Invalid { .. })),
            "{e}"
        );
        assert!(static_load(&StaticLoadSpec::single(-1.0, 10.0, 1.0), 0, &Rig::default(), &crate::error::no_progress).is_err());
        assert!(sinusoid(0.5, 0.0, 1, 0, &Rig::default(), &crate::error::no_progress).is_err());
        // A load that leaves the payload as it was has nothing to read.
        let hung = Rig::shipped(&["payload.mass_kg=0.5".to_string()]);
        assert!(static_load(&StaticLoadSpec::single(0.5, 10.0, 1.0), 0, &hung, &crate::error::no_progress).is_err());
        assert!(sinusoid(0.5, 10.0, 1, 0, &hung, &crate::error::no_progress).is_err());
    }
}
