//! One control period of the coupled plant: the embedded controller's ticks and PWM latches
//! as events inside each substep, then Heun (explicit trapezoidal) on the coupled gas–arm
//! state with the chamber volumes from the mechanics and the pressures acting on it.

use super::plant::{ArmPlant, BenchPlant, Body, Plant};
use super::{Action, State};
use crate::error::{Error, NumericalError, Result, StateError};
use crate::physics::mechanics::implicit::{hermite, GasSpring, ImplicitStep};
use crate::physics::mechanics::inertia::{Accel, Coords};
use crate::physics::mechanics::kinematics::V3;
use crate::physics::mechanics::{ArmModel, ArmState, Integrator, MAX_Q};
use crate::physics::pneumatics::{Chambers, Drive, Flows, GasStages, GasState, PneumaticModel, PneumaticState, ValveKind, MAX_CHAMBERS};

fn apply_action(pm: &PneumaticModel, st: &mut PneumaticState, action: &Action, t: f64) {
    match *action {
        Action::Pressure(sp) => {
            st.p_ref_prev = st.p_ref;
            st.ref_changed_s = t;
            for i in 0..pm.n {
                st.p_ref[i] = sp[i] * 1e3;
            }
        }
        Action::Valve(d) => {
            for (v, &duty) in st.valves.iter_mut().zip(d) {
                v.duty_register = duty;
            }
        }
    }
}

/// Advances `state` one control period on `plant` (its episode's or the nominal one).
pub(crate) fn step_plant(plant: &Plant, state: &mut State, action: &Action) -> Result<()> {
    prepare(plant, state, action)?;
    match &plant.body {
        Body::Bench(b) => step_bench(plant, b, state),
        Body::Arm(a) => match a.integrator {
            Integrator::Heun => step_arm(plant, a, state),
            Integrator::Rosenbrock => step_arm_implicit(plant, a, state),
        },
    }
}

/// What a control period begins with: the state checked against the plant, the action applied.
pub(super) fn prepare(plant: &Plant, state: &mut State, action: &Action) -> Result<()> {
    let pm = &plant.pneu;
    pm.check_state(&state.pneu)?;
    apply_action(pm, &mut state.pneu, action, state.substep as f64 * plant.substep_s);
    if let Body::Arm(_) = &plant.body {
        if state.arm.is_none() || state.arm_sensors.len() != 6 + plant.pneu.n {
            return Err(Error::State(StateError::Mismatch { reason: "arm state missing or made for another arm".into() }));
        }
    }
    Ok(())
}

/// Checks the Euler predictor of a substep before the second stage evaluates at it: a
/// non-finite prediction would reach the valve models' clamps (which panic on NaN bounds).
#[inline]
pub(super) fn check_predictor(gas: &GasState, q: &[f64], n: usize, substep: u64, h: f64) -> Result<()> {
    let bad = (0..n).map(|i| gas.p[i]).chain([gas.p_supply, gas.p_vacuum]).chain(q.iter().copied()).find(|x| !x.is_finite());
    match bad {
        None => Ok(()),
        Some(value) => Err(Error::Numerical(NumericalError::NonFinite {
            time_s: substep as f64 * h,
            what: format!("predicted state of substep {substep} (a pressure or arm coordinate)"),
            value,
        })),
    }
}

/// Checks the state a substep produced, before anything else reads it: every chamber's
/// absolute pressure finite and above zero, every arm coordinate and rate finite. Checking each
/// substep (not each control period) keeps a NaN from reaching the valve and sensor models,
/// whose clamps would panic on it. Reads only; the values are those the step computed.
#[inline]
pub(crate) fn check_substep(gas: &GasState, arm: Option<&ArmState>, n: usize, substep: u64, h: f64) -> Result<()> {
    let time_s = substep as f64 * h;
    for i in 0..n {
        let p = gas.p[i];
        if !p.is_finite() || p <= 0.0 || !gas.m[i].is_finite() {
            let what = format!("chamber {i} absolute pressure (substep {substep})");
            return Err(Error::Numerical(if p.is_finite() && gas.m[i].is_finite() {
                NumericalError::Unphysical { time_s, what, value: p }
            } else {
                NumericalError::NonFinite { time_s, what, value: if p.is_finite() { gas.m[i] } else { p } }
            }));
        }
    }
    for (what, p) in [("supply reservoir", gas.p_supply), ("vacuum reservoir", gas.p_vacuum)] {
        if !p.is_finite() || p <= 0.0 {
            let what = format!("{what} absolute pressure (substep {substep})");
            return Err(Error::Numerical(if p.is_finite() {
                NumericalError::Unphysical { time_s, what, value: p }
            } else {
                NumericalError::NonFinite { time_s, what, value: p }
            }));
        }
    }
    if let Some(a) = arm {
        if let Some(k) = (0..MAX_Q).find(|&k| !a.q[k].is_finite() || !a.qd[k].is_finite()) {
            let (what, value) = if a.q[k].is_finite() { ("rate", a.qd[k]) } else { ("coordinate", a.q[k]) };
            return Err(Error::Numerical(NumericalError::NonFinite { time_s, what: format!("arm {what} {k} (substep {substep})"), value }));
        }
        let l = &a.load;
        if let Some(&value) = l.th.iter().chain(&l.thd).chain(&l.mount).find(|x| !x.is_finite()) {
            return Err(Error::Numerical(NumericalError::NonFinite {
                time_s,
                what: format!("payload swing or hook force (substep {substep})"),
                value,
            }));
        }
    }
    Ok(())
}

fn step_bench(plant: &Plant, bench: &BenchPlant, state: &mut State) -> Result<()> {
    let n = plant.pneu.n;
    let h = plant.substep_s;
    let (mut v0, mut dv0, mut v1, mut dv1) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
    let mut ws = GasStages::zero();
    for _ in 0..plant.substeps_per_control {
        let t0 = state.substep as f64 * h;
        let t1 = (state.substep + 1) as f64 * h;
        bench.volumes(t0, n, &mut v0, &mut dv0);
        bench.volumes(t1, n, &mut v1, &mut dv1);
        gas_substep(plant, state, (&v0, &dv0), (&v1, &dv1), &mut ws)?;
    }
    Ok(())
}

/// One substep of the pneumatics alone, the chambers' variable volumes and rates given at its
/// start and end (`at0`, `at1`): the controller's ticks and PWM latches in [t0, t1), the valves'
/// drive (and the lines), Heun on the gas with the checks of the predictor and of the result,
/// then the pressure sensors' samples at t1. `ws` keeps the stages (the second's rates and the
/// predictor are read after it).
#[inline]
fn gas_substep(
    plant: &Plant,
    state: &mut State,
    at0: (&Chambers, &Chambers),
    at1: (&Chambers, &Chambers),
    ws: &mut GasStages,
) -> Result<()> {
    let pm = &plant.pneu;
    let (n, h) = (pm.n, plant.substep_s);
    let t0 = state.substep as f64 * h;
    let t1 = (state.substep + 1) as f64 * h;
    pm.events(&mut state.pneu, t0, t1);
    let drive = pm.drive(&mut state.pneu, t0, t1);
    pm.stages(&state.pneu.gas, &drive, at0, at1, h, ws);
    check_predictor(&ws.predicted, &[], n, state.substep + 1, h)?;
    state.pneu.gas = ws.next;
    check_substep(&state.pneu.gas, None, n, state.substep + 1, h)?;
    state.substep += 1;
    pm.sense(&mut state.pneu, t1, &mut state.rng);
    Ok(())
}

/// One derivative evaluation of the coupled gas–arm system at (y, z) and time t: the gas
/// rates `k` and flows `f` for the chamber volumes the arm gives, and the arm's accelerations
/// `a` under the chamber pressures the gas gives.
#[allow(clippy::too_many_arguments)]
#[inline]
fn arm_stage(
    pm: &PneumaticModel,
    arm: &ArmModel,
    ast: &ArmState,
    y: &GasState,
    z: &Coords,
    t: f64,
    drive: &Drive,
    k: &mut GasState,
    f: &mut Flows,
    a: &mut Accel,
) {
    let (mut v, mut dv) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
    arm.volumes(&z.q, &z.qd, &mut v, &mut dv);
    pm.deriv(y, &v, &dv, drive, k, f);
    let mut pg = [0.0; MAX_CHAMBERS];
    for i in 0..pm.n {
        pg[i] = y.p[i] - pm.p_atm;
    }
    arm.accelerations(z, &pg[..pm.n], ast, &arm.external_forces(t, &z.q, &z.qd, &ast.hand), t, a);
}

/// What an arm's step begins with at `t0`: the payload events due by then (a hand-over begins at
/// each) and the hand's grip.
#[inline]
pub(super) fn begin_step(arm: &ArmModel, ast: &mut ArmState, t0: f64) {
    arm.advance_payload(ast, t0);
    if !arm.hand.is_empty() {
        let q = ast.q;
        arm.hand.advance(t0, || arm.section_ends(&q), &mut ast.hand);
    }
}

/// One control period of an arm: Heun on the coupled state (gas, q, q̇) with the chamber
/// volumes and their rates taken from the mechanics at each stage and the chamber pressures
/// acting on the mechanics; creep and slip variables advance after each substep.
fn step_arm(plant: &Plant, ap: &ArmPlant, state: &mut State) -> Result<()> {
    let pm = &plant.pneu;
    let arm = &ap.arm;
    let n = pm.n;
    let nq = arm.nq;
    let h = plant.substep_s;
    let ast = state.arm.as_mut().expect("checked by the caller");
    let (mut v, mut dv) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
    let (mut k1, mut k2) = (GasState::default(), GasState::default());
    let (mut f1, mut f2) = (Flows::zero(), Flows::zero());
    let (mut a1, mut a2) = (Accel::default(), Accel::default());
    for _ in 0..plant.substeps_per_control {
        let t0 = state.substep as f64 * h;
        let t1 = (state.substep + 1) as f64 * h;
        begin_step(arm, ast, t0);
        pm.events(&mut state.pneu, t0, t1);
        let drive = pm.drive(&mut state.pneu, t0, t1);
        let y = state.pneu.gas;
        let z0 = Coords::of(ast);
        let q0 = ast.q;
        arm_stage(pm, arm, ast, &y, &z0, t0, &drive, &mut k1, &mut f1, &mut a1);
        // Euler predictor, then the second stage at t1.
        let yp = y.predict(h, &k1, n);
        let zp = z0.predict(h, &a1, nq);
        check_predictor(&yp, &zp.q[..nq], n, state.substep + 1, h)?;
        check_predictor(&yp, &zp.qd[..nq], n, state.substep + 1, h)?;
        check_predictor(&yp, &[zp.th[0], zp.th[1], zp.thd[0], zp.thd[1]], n, state.substep + 1, h)?;
        arm_stage(pm, arm, ast, &yp, &zp, t1, &drive, &mut k2, &mut f2, &mut a2);
        // Trapezoidal corrector.
        state.pneu.gas = y.heun(h, &k1, &k2, n);
        z0.correct(&zp, h, &a1, &a2, nq, ast);
        arm.rechart(ast);
        arm.update_internal(ast, &q0, h, &ap.creep_decay);
        if pm.kind == ValveKind::Proportional {
            arm.volumes(&ast.q, &ast.qd, &mut v, &mut dv);
            pm.anti_vacuum(&mut state.pneu.gas, &v);
        }
        check_substep(&state.pneu.gas, Some(ast), n, state.substep + 1, h)?;
        state.substep += 1;
        pm.sense(&mut state.pneu, t1, &mut state.rng);
        sample_arm(ap, n, &mut state.arm_sensors, &mut state.rng, t1, &ast.q, &arm.mount_force(ast));
    }
    Ok(())
}

/// Takes the arm sensors' samples due at `t1` from the coordinates `q` and the payload's force
/// on the hook `mount`. Each sensor's truth is computed only when that sensor samples (the
/// 1 kHz force sensor needs only the mount force; the IMU needs the chain's rotations). A
/// sampler that is not due draws no noise, so skipping it leaves the random stream as it was.
#[inline]
pub(super) fn sample_arm(
    ap: &ArmPlant,
    n: usize,
    s: &mut [crate::physics::sensor::SamplerState],
    rng: &mut rand_chacha::ChaCha8Rng,
    t1: f64,
    q: &[f64; MAX_Q],
    mount: &V3,
) {
    let arm = &ap.arm;
    if ap.cable.due(&s[6], t1) {
        let mut lengths = [0.0; MAX_CHAMBERS];
        arm.chamber_lengths(q, &mut lengths);
        for i in 0..n {
            ap.cable.update(&mut s[6 + i], t1, lengths[i], rng);
        }
    }
    if ap.imu.due(&s[0], t1) || ap.imu.due(&s[1], t1) {
        let (alpha, beta) = arm.tip_angles(q);
        ap.imu.update(&mut s[0], t1, alpha * beta.cos(), rng);
        ap.imu.update(&mut s[1], t1, alpha * beta.sin(), rng);
    }
    if ap.wire.due(&s[2], t1) {
        ap.wire.update(&mut s[2], t1, arm.length(q), rng);
    }
    if ap.force.due(&s[3], t1) {
        for d in 0..3 {
            ap.force.update(&mut s[3 + d], t1, mount[d], rng);
        }
    }
}

/// One control period of an arm under the linearly implicit mechanics (ROS2,
/// [`crate::physics::mechanics::implicit`]): per mechanics step of `mech_substeps` substeps,
/// the mechanics first, with the chambers' pressures linearised at the step's start (the flows'
/// rate of the last substep and the gas spring, implicit with the arm); then the pneumatics at
/// their own substep (the controller's ticks and the PWM latches as events, the lines, Heun on
/// the gas) with the chamber volumes and rates from the step's cubic Hermite dense output, and
/// the sensors sampled at each substep from it (the mount force interpolated linearly between
/// the stages and averaged over the substep, as Heun's stage mean is); last the creep, loss and
/// slip variables advance over the step.
fn step_arm_implicit(plant: &Plant, ap: &ArmPlant, state: &mut State) -> Result<()> {
    let pm = &plant.pneu;
    let arm = &ap.arm;
    let n = pm.n;
    let h = plant.substep_s;
    let m = ap.mech_substeps;
    let hm = h * m as f64;
    let (mut v0, mut dv0, mut v1, mut dv1) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
    let mut ws = GasStages::zero();
    let mut imp = ImplicitStep { end: Coords::of(state.arm.as_ref().expect("checked by the caller")), mount: [[0.0; 3]; 2] };
    for _ in 0..plant.substeps_per_control / m {
        let t0 = state.substep as f64 * h;
        let ast = state.arm.as_mut().expect("checked by the caller");
        begin_step(arm, ast, t0);
        arm.volumes(&ast.q, &ast.qd, &mut v0, &mut dv0);
        let (mut pg, mut stiff) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
        for i in 0..n {
            pg[i] = state.pneu.gas.p[i] - pm.p_atm;
            stiff[i] = pm.gas_spring(state.pneu.gas.p[i], v0[i]);
        }
        let gas = GasSpring::of(n, &pg, &ast.chamber_rate_pa_s, &stiff, &v0);
        arm.implicit_step(ast, &gas, t0, hm, &ap.creep_decay, &mut imp);
        let (qa, va) = (ast.q, ast.qd);
        let e = imp.end;
        check_predictor(&state.pneu.gas, &e.q[..arm.nq], n, state.substep + m as u64, h)?;
        check_predictor(&state.pneu.gas, &e.qd[..arm.nq], n, state.substep + m as u64, h)?;
        check_predictor(&state.pneu.gas, &[e.th[0], e.th[1], e.thd[0], e.thd[1]], n, state.substep + m as u64, h)?;
        let (mut qs, mut vs) = (qa, va);
        let mut rate = [0.0; MAX_CHAMBERS];
        let mount_at = |x: f64| -> V3 { [0, 1, 2].map(|d| imp.mount[0][d] + x * (imp.mount[1][d] - imp.mount[0][d])) };
        for j in 0..m {
            let tb = (state.substep + 1) as f64 * h;
            hermite(&qa, &va, &e.q, &e.qd, hm, (j + 1) as f64 / m as f64, &mut qs, &mut vs);
            arm.volumes(&qs, &vs, &mut v1, &mut dv1);
            gas_substep(plant, state, (&v0, &dv0), (&v1, &dv1), &mut ws)?;
            // The flows' share of the rate at tb: the second stage's less its volume term.
            for i in 0..n {
                rate[i] = ws.k[1].p[i] + pm.gas_spring(ws.predicted.p[i], v1[i]) * dv1[i];
            }
            let mount = mount_at((j as f64 + 0.5) / m as f64);
            sample_arm(ap, n, &mut state.arm_sensors, &mut state.rng, tb, &qs, &mount);
            v0 = v1;
            dv0 = dv1;
        }
        let ast = state.arm.as_mut().expect("checked by the caller");
        let q0 = ast.q;
        ast.q = e.q;
        ast.qd = e.qd;
        ast.load.th = e.th;
        ast.load.thd = e.thd;
        ast.load.mount = mount_at((m as f64 - 0.5) / m as f64);
        ast.chamber_rate_pa_s[..n].copy_from_slice(&rate[..n]);
        arm.rechart(ast);
        arm.update_internal(ast, &q0, hm, &ap.creep_decay);
        check_substep(&state.pneu.gas, Some(ast), n, state.substep, h)?;
    }
    Ok(())
}
