//! Scripted runs for `softpneu run`: the scenario's `[program]` (or, for a task scenario with no
//! program, its reference under the paper's feed-forward controller), recorded as a trace.

use super::{report, report_rest, Trace, ValveLog};
use crate::envs::Env;
use crate::error::{Progress, Result};
use crate::paper_models::extensa::{FeedForward, PaperModel};
use crate::physics::pneumatics::controller::ActionMode;
use crate::physics::pneumatics::valve::ValveScript;
use crate::scenario::ProgramParams;
use crate::scenario::TaskKind;
use crate::sim::{step, Action, Model, StepOutput};
use crate::task::Info;
use std::sync::Arc;

/// The action the program holds at time `t` (the latest step with `t_s ≤ t`), written into
/// `buf`; before the first step the chambers hold their initial pressure with valves shut.
pub fn action_at(model: &Model, program: &ProgramParams, t: f64, buf: &mut Vec<f64>) {
    let n = model.chambers();
    let mode = model.action_mode();
    let width = match mode {
        ActionMode::Pressure => n,
        ActionMode::Valve => 2 * n,
    };
    buf.clear();
    let current = program.steps.iter().rev().find(|s| s.t_s <= t + 1e-12);
    let values: &[f64] = match (current, mode) {
        (Some(s), ActionMode::Pressure) => &s.pressure_kpa,
        (Some(s), ActionMode::Valve) => &s.duty,
        (None, _) => &[],
    };
    match values.len() {
        0 => {
            let hold = match mode {
                ActionMode::Pressure => model.scenario.params.chamber.initial_pressure_kpa,
                ActionMode::Valve => 0.0,
            };
            buf.resize(width, hold);
        }
        1 => buf.resize(width, values[0]),
        _ => buf.extend_from_slice(values),
    }
}

/// What drives a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Driver {
    /// The scenario's `[program]` steps.
    Program,
    /// The task's reference through the paper's feed-forward controller (Eq. 8).
    FeedForward,
    /// The data-collection protocol (`[collect] enabled = true`).
    Collect,
}

/// Which driver `softpneu run` uses: the program if it has steps, else the feed-forward
/// controller for task scenarios of an arm in pressure mode, else the program (holding).
pub fn driver_for(model: &Model) -> Driver {
    let p = &model.scenario.params;
    if p.collect.enabled {
        Driver::Collect
    } else if p.program.steps.is_empty()
        && p.task.kind != TaskKind::None
        && p.scenario.robot == crate::scenario::Robot::Extensa
        && model.action_mode() == ActionMode::Pressure
    {
        Driver::FeedForward
    } else {
        Driver::Program
    }
}

/// The run's duration: the program's, or the task episode's under the feed-forward driver.
pub fn duration_s(model: &Model) -> f64 {
    let p = &model.scenario.params;
    match driver_for(model) {
        Driver::Program => p.program.duration_s,
        Driver::FeedForward => p.task.episode_s,
        Driver::Collect => {
            (p.collect.trials * p.collect.points_per_axis.pow(3)) as f64
                * (p.collect.wait_s / model.control_period_s()).round().max(1.0)
                * model.control_period_s()
        }
    }
}

/// Runs the scenario from a reset with `seed`, reporting the control periods done to
/// `progress` (an `Err` from it stops the run and is returned).
pub fn run(model: Arc<Model>, seed: u64, progress: Progress) -> Result<Trace> {
    run_observed(model, seed, progress, &mut |_| Ok(()))
}

/// [`run`], handing each control period's output to `observe` as it is recorded (an `Err`
/// from it stops the run and is returned): how a run measures what its experiment measures,
/// such as the load estimates of a payload's changes (`experiments::extensa::LoadReadout`).
pub fn run_observed(model: Arc<Model>, seed: u64, progress: Progress, observe: &mut dyn FnMut(&StepOutput) -> Result<()>) -> Result<Trace> {
    let dt = model.control_period_s();
    let steps = (duration_s(&model) / dt).round() as usize;
    let n = model.chambers();
    let arm = model.plant.arm().is_some();
    let bha = model.scenario.params.scenario.robot == crate::scenario::Robot::Bha;
    let mut columns = vec!["time_s".to_string()];
    columns.extend(model.action_space().column_names());
    for i in 0..n {
        columns.push(format!("pressure_{i}_kpa"));
        columns.push(format!("pressure_meas_{i}_kpa"));
    }
    if arm {
        // The pose, and each robot's own sensors (docs/fitting.md, what each signal
        // identifies): the ExtenSA's IMU, wire sensor and force sensor, and its paper model's
        // configuration from the readings; the BHA's cable potentiometers.
        columns.extend(["alpha_deg", "beta_deg", "length_m"].map(String::from));
        if !bha {
            columns.extend(["imu_alpha_deg", "imu_beta_deg", "wire_length_m"].map(String::from));
        }
        columns.extend(
            ["payload_kg", "mount_force_n", "push_force_n", "target_alpha_deg", "target_beta_deg", "target_length_m"].map(String::from),
        );
        if bha {
            columns.extend((0..n).map(|i| format!("cable_meas_{i}_m")));
        } else {
            columns.extend(["model_alpha_deg", "model_length_m"].map(String::from));
            columns.extend(crate::sim::FORCE_AXES.iter().map(|a| format!("force_meas_{a}_n")));
        }
    }
    columns.extend(["valve_switches", "supplied_g", "exhausted_g"].map(String::from));
    // A program in pressure mode on on-off valves records what the embedded controller
    // latched, period by period: the rig's own valve commands, which make a closed-loop log
    // replayable open loop (docs/fitting.md).
    let p = &model.scenario.params;
    let records = driver_for(&model) == Driver::Program
        && model.action_mode() == ActionMode::Pressure
        && p.valve_kind == crate::physics::pneumatics::valve::ValveKind::OnOff;
    let pwm_s = model.plant.pneu.timing.period_s;
    // The trace is held in memory (it is written, summarised and plotted whole): a duration
    // whose rows would not fit is refused before the run, naming the field that set it.
    let per_row =
        std::mem::size_of::<Vec<f64>>() + 8 * columns.len() + if records { 8 * 2 * n * ((dt / pwm_s).ceil() as usize + 1) } else { 0 };
    let (field, value) = match driver_for(&model) {
        Driver::Program => ("program.duration_s", p.program.duration_s),
        Driver::FeedForward => ("task.episode_s", p.task.episode_s),
        Driver::Collect => ("collect.trials", p.collect.trials as f64),
    };
    crate::resources::check_fits(field, value, "trace rows", steps as u64, per_row as u64)?;
    let mut trace = Trace { columns, rows: Vec::with_capacity(steps), valves: None };
    let paper = PaperModel::new(&model.scenario.params.paper_model, n);
    let mut buf = Vec::new();
    let mut meas = vec![0.0; n];
    let mut push_row = |st: &crate::sim::State, out: &StepOutput, action: &[f64], info: Option<&Info>| {
        let mut row = vec![out.time_s];
        row.extend_from_slice(action);
        for i in 0..n {
            row.push(out.pressure_kpa[i]);
            row.push(out.pressure_meas_kpa[i]);
            meas[i] = out.pressure_meas_kpa[i] * 1e3;
        }
        if let Some(a) = out.arm {
            let norm = |f: [f64; 3]| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            let (ma, _, ml) = paper.configuration(&meas);
            let (ta, tb, tl) = info.map_or((f64::NAN, f64::NAN, f64::NAN), |i| (i.target_alpha_deg, i.target_beta_deg, i.target_length_m));
            row.extend_from_slice(&[a.alpha_rad.to_degrees(), a.beta_rad.to_degrees(), a.length_m]);
            if !bha {
                row.extend_from_slice(&[a.imu_alpha_rad.to_degrees(), a.imu_beta_rad.to_degrees(), a.wire_length_m]);
            }
            row.extend_from_slice(&[a.payload_kg, norm(a.mount_force_n), norm(a.push_force_n), ta, tb, tl]);
            if bha {
                row.extend_from_slice(&a.cable_meas_m[..n]);
            } else {
                row.extend_from_slice(&[ma.to_degrees(), ml]);
                row.extend_from_slice(&a.force_meas_n);
            }
        }
        row.push(st.pneu.valves.iter().map(|v| v.switches).sum::<u64>() as f64);
        row.push(out.supplied_kg * 1e3);
        row.push(out.exhausted_kg * 1e3);
        row
    };
    match driver_for(&model) {
        Driver::Collect => {
            return Err(crate::Error::Argument(crate::error::ArgumentError::invalid(
                "protocol::run",
                "model",
                "a collection scenario runs through protocol::collect, not protocol::run",
            )));
        }
        Driver::Program => {
            let mut state = model.reset(seed, 0)?;
            if records {
                state.pneu.script = Some(Box::new(ValveScript::Record(Vec::new())));
            }
            for k in 0..steps {
                let t = state.substep as f64 * model.plant_of(&state).substep_s;
                action_at(&model, &model.scenario.params.program, t, &mut buf);
                let action = match model.action_mode() {
                    ActionMode::Pressure => Action::Pressure(&buf),
                    ActionMode::Valve => Action::Valve(&buf),
                };
                let out = step(&model, &mut state, &action)?;
                observe(&out)?;
                let row = push_row(&state, &out, &buf, None);
                trace.rows.push(row);
                report(k + 1, progress)?;
            }
            if let Some(ValveScript::Record(on_times)) = state.pneu.script.take().map(|b| *b) {
                trace.valves = Some(ValveLog { period_s: pwm_s, valves: 2 * n, on_times });
            }
        }
        Driver::FeedForward => {
            let p = &model.scenario.params;
            let ff = FeedForward::new(&p.paper_model, p.chamber.count, p.setpoint_range_kpa());
            let mut env = Env::new(model.clone(), 0)?;
            env.reset(Some(seed))?;
            let estimate = env.task().kind == TaskKind::Estimate;
            buf.resize(env.action_space().len(), 0.0);
            let mut obs = vec![0.0; env.observation_space().len()];
            let mut info = Info::default();
            for k in 0..steps {
                let t = env.snap.sim.substep as f64 * model.plant.substep_s;
                let (a, b, l) = env.reference(t);
                ff.setpoints(a, b, l, &mut buf[..n]);
                if estimate {
                    buf[n] = 0.0;
                }
                env.step_into(&buf, &mut obs, &mut info)?;
                let out = model.observe(&env.snap.sim);
                observe(&out)?;
                let row = push_row(&env.snap.sim, &out, &buf[..n], Some(&info));
                trace.rows.push(row);
                report(k + 1, progress)?;
            }
        }
    }
    report_rest(steps, progress)?;
    Ok(trace)
}
