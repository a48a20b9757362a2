//! Plants stepped together as the lanes of a pack ([`crate::physics::pneumatics::pack`]).
//!
//! Up to [`PACK`] states advance one control period each, as [`super::advance`] advances them
//! one by one and with the same bits: the gas of the plants that share one pneumatic chain (the
//! batch's nominal plant, or an episode's that drew only a schedule) runs as lanes of one pack,
//! each lane on its own clock, through the same kernels a single plant runs. Each plant's own
//! logic runs plant by plant between the packed kernels and enters them as lanes: the
//! controller's ticks and the PWM windows, the sensors with their random streams, the checks,
//! and (for now) the arm's mechanics step and its sensors. A state whose plant shares nothing
//! with the others, or whose body the pack does not cover (the explicit Heun mechanics),
//! steps alone. A lane that fails stops where the single plant would have stopped, with the
//! same error and the same state; the others go on.

use super::integrate::{begin_step, check_predictor, check_substep, prepare, sample_arm, step_plant};
use super::plant::{Body, Plant};
use super::{Action, Model, State};
use crate::error::Result;
use crate::lanes::F64s;
use crate::lanes::Real;
use crate::physics::mechanics::implicit::{hermite, GasSpring, ImplicitStep, StepScratch};
use crate::physics::mechanics::inertia::Coords;
use crate::physics::mechanics::kinematics::V3;
use crate::physics::mechanics::{ArmState, Integrator, StateLanes, MAX_Q, MAX_SECTIONS};
use crate::physics::pneumatics::pack::{Pack, PackLines, SubstepInputs};
use crate::physics::pneumatics::tube::{TubeModel, NF, NT};
use crate::physics::pneumatics::valve::{open_time_lanes, OpenWindow, WINDOW_SPANS};
use crate::physics::pneumatics::{Drive, GasStages, GasState, LineSteps, PneumaticModel, MAX_CHAMBERS};
use std::sync::Arc;

pub use crate::physics::pneumatics::pack::PACK;

/// A pack's reusable scratch: its lines, its valves' open fractions and its mechanics step's
/// matrices, sized at first use.
#[derive(Debug, Default, Clone)]
pub struct PackScratch {
    p: Vec<Pack>,
    q: Vec<Pack>,
    y: Vec<Pack>,
    th: Vec<Pack>,
    open: Vec<[Pack; 2]>,
    mech: Option<Box<StepScratch<Pack>>>,
}

/// One lane of a pack stepping: its state, while it is alive.
type Lanes<'s> = [Option<&'s mut State>; PACK];

/// Advances each state of `lanes` (a lane may be empty) one control period under its action,
/// as [`super::advance`] would, bit for bit; `results[l]` receives lane l's outcome. Returns how
/// many lanes stepped as a pack (the others stepped alone).
pub fn advance_pack(
    model: &Model,
    lanes: &mut [Option<(&mut State, Action<'_>)>; PACK],
    results: &mut [Result<()>; PACK],
    scratch: &mut PackScratch,
) -> usize {
    // Each lane's episode plant (None: the nominal one).
    let mut episode: [Option<Arc<Plant>>; PACK] = Default::default();
    for l in 0..PACK {
        if let Some((state, _)) = &mut lanes[l] {
            if !state.derived.ready {
                if let Err(e) = model.restore(state) {
                    results[l] = Err(e);
                    lanes[l] = None;
                    continue;
                }
            }
            episode[l] = state.derived.plant.get().cloned();
        }
    }
    let plant_of = |l: usize| episode[l].as_deref().unwrap_or(&model.plant);
    let Some(lead) = (0..PACK).find(|&l| lanes[l].is_some()).map(plant_of) else { return 0 };
    let packs = match &lead.body {
        Body::Bench(_) => true,
        Body::Arm(a) => a.integrator == Integrator::Rosenbrock,
    };
    let fits = |p: &Plant| {
        Arc::ptr_eq(&p.pneu, &lead.pneu)
            && p.substep_s == lead.substep_s
            && p.substeps_per_control == lead.substeps_per_control
            && match (&p.body, &lead.body) {
                (Body::Bench(_), Body::Bench(_)) => true,
                (Body::Arm(a), Body::Arm(b)) => a.mech_substeps == b.mech_substeps && a.integrator == b.integrator,
                _ => false,
            }
    };
    let together = packs && (0..PACK).filter(|&l| lanes[l].is_some() && fits(plant_of(l))).count() >= 2;
    let mut states: Lanes<'_> = Default::default();
    for (l, lane) in lanes.iter_mut().enumerate() {
        let Some((state, action)) = lane.take() else { continue };
        let plant = plant_of(l);
        if !(together && fits(plant)) {
            results[l] = step_plant(plant, state, &action);
            continue;
        }
        match prepare(plant, state, &action) {
            Ok(()) => states[l] = Some(state),
            Err(e) => results[l] = Err(e),
        }
    }
    let packed = states.iter().flatten().count();
    if packed == 0 {
        return 0;
    }
    let mut pack = Packed::gather(lead, &states, scratch);
    match &lead.body {
        Body::Bench(_) => pack.step_bench(&plant_of, &mut states, results),
        Body::Arm(_) => pack.step_arm_detected(&plant_of, &mut states, results),
    }
    pack.scatter(&mut states);
    packed
}

/// The packed part of a pack's state while it steps.
struct Packed<'w> {
    pm: &'w PneumaticModel,
    h: f64,
    substeps: u32,
    gas: GasState<Pack>,
    p: &'w mut [Pack],
    q: &'w mut [Pack],
    y: &'w mut [Pack],
    th: &'w mut [Pack],
    open: &'w mut [[Pack; 2]],
    mech: &'w mut StepScratch<Pack>,
    segments: usize,
    ws: GasStages<Pack>,
}

impl<'w> Packed<'w> {
    /// The pack of the live lanes of `states` (an empty lane repeats the first live one, so that
    /// its arithmetic stays finite; nothing is read back from it).
    fn gather(lead: &'w Plant, states: &Lanes<'_>, scratch: &'w mut PackScratch) -> Self {
        let pm = &*lead.pneu;
        let first = states.iter().flatten().next().expect("a live lane");
        let segmented = pm.tube_model == TubeModel::Segmented;
        let segments = if segmented { pm.line.n } else { 0 };
        let cells = pm.n * segments;
        let (ny, nt) = if pm.line.has_modes() { (cells * NF, cells * NT) } else { (0, 0) };
        scratch.p.resize(cells, Pack::splat(0.0));
        scratch.q.resize(cells, Pack::splat(0.0));
        scratch.y.resize(ny, Pack::splat(0.0));
        scratch.th.resize(nt, Pack::splat(0.0));
        scratch.open.resize(pm.n * pm.line_substeps.max(1), [Pack::splat(0.0); 2]);
        let mut gas = GasState::<Pack>::zero();
        for l in 0..PACK {
            let st = states[l].as_deref().unwrap_or(first);
            gas.set_lane(l, &st.pneu.gas);
            for i in 0..pm.n.min(st.pneu.lines.len()) {
                let line = &st.pneu.lines[i];
                for j in 0..segments {
                    scratch.p[i * segments + j].0[l] = line.p[j];
                    scratch.q[i * segments + j].0[l] = line.q[j];
                }
                for (k, &x) in line.y.iter().enumerate() {
                    scratch.y[i * segments * NF + k].0[l] = x;
                }
                for (k, &x) in line.th.iter().enumerate() {
                    scratch.th[i * segments * NT + k].0[l] = x;
                }
            }
        }
        Packed {
            h: lead.substep_s,
            substeps: lead.substeps_per_control,
            pm,
            gas,
            p: &mut scratch.p[..cells],
            q: &mut scratch.q[..cells],
            y: &mut scratch.y[..ny],
            th: &mut scratch.th[..nt],
            open: &mut scratch.open[..],
            mech: scratch.mech.get_or_insert_with(|| Box::new(StepScratch::zero())),
            segments,
            ws: GasStages::zero(),
        }
    }

    /// Writes lane l's gas (`gas`) and lines back into its state.
    fn write_lane(&self, l: usize, gas: &GasState, st: &mut State) {
        st.pneu.gas = *gas;
        for (i, line) in st.pneu.lines.iter_mut().enumerate() {
            for j in 0..self.segments {
                line.p[j] = self.p[i * self.segments + j].0[l];
                line.q[j] = self.q[i * self.segments + j].0[l];
            }
            let (ny, nt) = (line.y.len(), line.th.len());
            for (k, x) in line.y.iter_mut().enumerate() {
                *x = self.y[i * ny + k].0[l];
            }
            for (k, x) in line.th.iter_mut().enumerate() {
                *x = self.th[i * nt + k].0[l];
            }
        }
    }

    /// Writes the live lanes back into their states.
    fn scatter(&self, states: &mut Lanes<'_>) {
        for (l, st) in states.iter_mut().enumerate() {
            if let Some(st) = st {
                self.write_lane(l, &self.gas.lane(l), st);
            }
        }
    }

    /// Stops lane l with `e`, its state as the single plant would have left it with gas `gas`.
    fn fail(&self, l: usize, gas: &GasState, states: &mut Lanes<'_>, results: &mut [Result<()>; PACK], e: crate::error::Error) {
        if let Some(st) = states[l].take() {
            self.write_lane(l, gas, st);
        }
        results[l] = Err(e);
    }

    /// One substep of the pack's gas, the chambers' volumes and rates given lane by lane at the
    /// substep's start and end: the [`super::integrate`] `gas_substep` of each lane, the
    /// per-plant parts plant by plant and the numeric kernels packed.
    #[inline(always)]
    fn gas_substep(&mut self, states: &mut Lanes<'_>, results: &mut [Result<()>; PACK], at0: &PackVolumes, at1: &PackVolumes) {
        let pm = self.pm;
        let (n, h) = (pm.n, self.h);
        let k = pm.line_substeps.max(1);
        let mut drive = Drive::<Pack>::shut();
        let (mut t0, mut t1) = (Pack::splat(0.0), Pack::splat(h));
        let ((mut v0, mut dv0), (mut v1, mut dv1)) = (*at0, *at1);
        let lead = states.iter().position(Option::is_some).expect("a live lane");
        let lines_open = self.segments > 0 && pm.kind == crate::physics::pneumatics::ValveKind::OnOff;
        let mut spans = [[[(Pack::splat(0.0), Pack::splat(0.0)); WINDOW_SPANS]; 2]; MAX_CHAMBERS];
        let (mut most, mut overflow) = (0, [false; PACK]);
        for l in 0..PACK {
            let Some(st) = states[l].as_deref_mut() else {
                // An empty lane repeats the lead's inputs.
                for i in 0..n {
                    (v0[i].0[l], dv0[i].0[l], v1[i].0[l], dv1[i].0[l]) = (v0[i].0[lead], dv0[i].0[lead], v1[i].0[lead], dv1[i].0[lead]);
                }
                continue;
            };
            let (a, b) = (st.substep as f64 * h, (st.substep + 1) as f64 * h);
            (t0.0[l], t1.0[l]) = (a, b);
            pm.events(&mut st.pneu, a, b);
            let mut d = Drive::shut();
            let windows = pm.valve_drive(&mut st.pneu, a, b, &mut d);
            for i in 0..n {
                drive.open_in[i].0[l] = d.open_in[i];
                drive.open_out[i].0[l] = d.open_out[i];
                drive.p_reg[i].0[l] = d.p_reg[i];
            }
            if lines_open {
                for i in 0..n {
                    for (k2, w) in windows[i].iter().enumerate() {
                        match w.spans() {
                            Some(sp) => {
                                for (x, &(a0, a1)) in spans[i][k2].iter_mut().zip(sp) {
                                    (x.0 .0[l], x.1 .0[l]) = (a0, a1);
                                }
                                most = most.max(sp.len());
                            }
                            None => overflow[l] = true,
                        }
                    }
                }
            }
        }
        if lines_open {
            // The line steps' times as the kernel computes them, and each valve's open fraction
            // over each, lane by lane in one pack.
            let steps = LineSteps::new(t0, t1, k);
            for j in 0..k {
                let (ta, tb) = steps.at(j);
                for i in 0..n {
                    let o = &mut self.open[i * k + j];
                    o[0] = open_time_lanes(&spans[i][0], most, ta, tb) / (tb - ta);
                    o[1] = open_time_lanes(&spans[i][1], most, ta, tb) / (tb - ta);
                }
            }
            // A window with more intervals than it keeps: that lane from the valve's history.
            for l in (0..PACK).filter(|&l| overflow[l]) {
                let Some(st) = states[l].as_deref() else { continue };
                let (a, b) = (t0.0[l], t1.0[l]);
                let windows: [[OpenWindow; 2]; MAX_CHAMBERS] = std::array::from_fn(|i| {
                    std::array::from_fn(|v| if i < n { pm.timing.window(&st.pneu.valves[2 * i + v], a, b) } else { OpenWindow::SHUT })
                });
                let steps = LineSteps::new(a, b, k);
                for i in 0..n {
                    for j in 0..k {
                        let (ta, tb) = steps.at(j);
                        let o = &mut self.open[i * k + j];
                        o[0].0[l] = pm.open_time(&st.pneu.valves, &windows, i, 0, ta, tb) / (tb - ta);
                        o[1].0[l] = pm.open_time(&st.pneu.valves, &windows, i, 1, ta, tb) / (tb - ta);
                    }
                }
            }
        }
        if states.iter().any(|s| s.is_none()) {
            for l in (0..PACK).filter(|&l| states[l].is_none()) {
                for i in 0..n {
                    drive.open_in[i].0[l] = drive.open_in[i].0[lead];
                    drive.open_out[i].0[l] = drive.open_out[i].0[lead];
                    drive.p_reg[i].0[l] = drive.p_reg[i].0[lead];
                }
            }
        }
        let mut lines = PackLines { p: self.p, q: self.q, y: self.y, th: self.th, segments: self.segments };
        let inputs = SubstepInputs { t: (t0, t1), open: self.open, at0: (&v0, &dv0), at1: (&v1, &dv1), h };
        pm.pack_substep(&mut lines, &self.gas, &inputs, &mut drive, &mut self.ws);
        let (pred_ok, next_ok) = (self.ws.predicted.sound(n), self.ws.next.sound(n));
        let manifold = pm.senses_manifold();
        for l in 0..PACK {
            let Some(st) = states[l].as_deref_mut() else { continue };
            if !pred_ok.0[l] {
                if let Err(e) = check_predictor(&self.ws.predicted.lane(l), &[], n, st.substep + 1, h) {
                    let gas = self.gas.lane(l);
                    self.fail(l, &gas, states, results, e);
                    continue;
                }
            }
            if !next_ok.0[l] {
                if let Err(e) = check_substep(&self.ws.next.lane(l), None, n, st.substep + 1, h) {
                    let gas = self.ws.next.lane(l);
                    self.fail(l, &gas, states, results, e);
                    continue;
                }
            }
            st.substep += 1;
            let mut p = [0.0; MAX_CHAMBERS];
            for i in 0..n {
                p[i] = if manifold { self.p[i * self.segments].0[l] } else { self.ws.next.p[i].0[l] };
            }
            pm.sense_at(&mut st.pneu, st.substep as f64 * h, &p, &mut st.rng);
        }
        self.gas = self.ws.next;
    }

    /// [`super::integrate`]'s `step_bench`, packed.
    fn step_bench<'p>(&mut self, plant_of: &impl Fn(usize) -> &'p Plant, states: &mut Lanes<'_>, results: &mut [Result<()>; PACK]) {
        let n = self.pm.n;
        let h = self.h;
        let (mut at0, mut at1) = (PACK_VOLUMES_ZERO, PACK_VOLUMES_ZERO);
        for _ in 0..self.substeps {
            for l in 0..PACK {
                let Some(st) = states[l].as_deref() else { continue };
                let Body::Bench(b) = &plant_of(l).body else { unreachable!("a pack holds one body kind") };
                let (mut v, mut dv) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
                b.volumes(st.substep as f64 * h, n, &mut v, &mut dv);
                set_lane(&mut at0, l, &v, &dv);
                b.volumes((st.substep + 1) as f64 * h, n, &mut v, &mut dv);
                set_lane(&mut at1, l, &v, &dv);
            }
            self.gas_substep(states, results, &at0, &at1);
            if states.iter().all(Option::is_none) {
                return;
            }
        }
    }

    /// [`Packed::step_arm`] compiled for the instruction set [`crate::isa::detected`] returns
    /// (its lane arithmetic packed on it; the same bits on each).
    fn step_arm_detected<'p>(&mut self, plant_of: &impl Fn(usize) -> &'p Plant, states: &mut Lanes<'_>, results: &mut [Result<()>; PACK]) {
        match crate::isa::detected() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX-512F, AVX2 and FMA (detected).
            crate::isa::Isa::Avx512 => unsafe { self.step_arm_avx512(plant_of, states, results) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX2 and FMA (detected).
            crate::isa::Isa::Avx2 => unsafe { self.step_arm_avx2(plant_of, states, results) },
            _ => self.step_arm(plant_of, states, results),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_arm_avx2<'p>(&mut self, plant_of: &impl Fn(usize) -> &'p Plant, states: &mut Lanes<'_>, results: &mut [Result<()>; PACK]) {
        self.step_arm(plant_of, states, results)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    fn step_arm_avx512<'p>(&mut self, plant_of: &impl Fn(usize) -> &'p Plant, states: &mut Lanes<'_>, results: &mut [Result<()>; PACK]) {
        self.step_arm(plant_of, states, results)
    }

    /// [`super::integrate`]'s `step_arm_implicit`, packed: each lane's mechanics step, then
    /// the pack's gas substeps along each lane's dense output (interpolated in lanes when the
    /// arms share one body, lane by lane otherwise).
    #[inline(always)]
    fn step_arm<'p>(&mut self, plant_of: &impl Fn(usize) -> &'p Plant, states: &mut Lanes<'_>, results: &mut [Result<()>; PACK]) {
        let pm = self.pm;
        let n = pm.n;
        let h = self.h;
        let arm_of = |l: usize| match &plant_of(l).body {
            Body::Arm(a) => &**a,
            Body::Bench(_) => unreachable!("a pack holds one body kind"),
        };
        let lead = states.iter().position(Option::is_some).expect("a live lane");
        let m = arm_of(lead).mech_substeps;
        let one_body = (0..PACK).filter(|&l| states[l].is_some()).all(|l| Arc::ptr_eq(&arm_of(l).arm.body, &arm_of(lead).arm.body));
        let hm = h * m as f64;
        let (mut at0, mut at1) = (PACK_VOLUMES_ZERO, PACK_VOLUMES_ZERO);
        let rest = Coords { q: [0.0; MAX_Q], qd: [0.0; MAX_Q], th: [0.0; 2], thd: [0.0; 2] };
        let mut imp = [ImplicitStep { end: rest, mount: [[0.0; 3]; 2] }; PACK];
        let mut start = [rest; PACK];
        let mut qs = [[0.0; MAX_Q]; PACK];
        let mut rate = [[0.0; MAX_CHAMBERS]; PACK];
        for _ in 0..self.substeps / m {
            // Each lane's schedule, and its gas spring at the step's start.
            let mut springs = [GasSpring::zero(); PACK];
            let mut t0 = [0.0; PACK];
            for l in 0..PACK {
                let Some(st) = states[l].as_deref_mut() else { continue };
                let arm = &arm_of(l).arm;
                t0[l] = st.substep as f64 * h;
                let ast = st.arm.as_mut().expect("checked by prepare");
                begin_step(arm, ast, t0[l]);
                let (mut v, mut dv) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
                arm.volumes(&ast.q, &ast.qd, &mut v, &mut dv);
                set_lane(&mut at0, l, &v, &dv);
                let gas = self.gas.lane(l);
                let (mut pg, mut stiff) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
                for i in 0..n {
                    pg[i] = gas.p[i] - pm.p_atm;
                    stiff[i] = pm.gas_spring(gas.p[i], v[i]);
                }
                springs[l] = GasSpring::of(n, &pg, &ast.chamber_rate_pa_s, &stiff, &v);
            }
            arm_steps(plant_of, states, &springs, &t0, hm, self.mech, &mut imp);
            for l in 0..PACK {
                let Some(st) = states[l].as_deref_mut() else { continue };
                let arm = &arm_of(l).arm;
                let ast = st.arm.as_ref().expect("checked by prepare");
                start[l] = Coords::of(ast);
                let gas = self.gas.lane(l);
                let e = imp[l].end;
                let at = st.substep + m as u64;
                let checked = check_predictor(&gas, &e.q[..arm.nq], n, at, h)
                    .and_then(|_| check_predictor(&gas, &e.qd[..arm.nq], n, at, h))
                    .and_then(|_| check_predictor(&gas, &[e.th[0], e.th[1], e.thd[0], e.thd[1]], n, at, h));
                if let Err(e) = checked {
                    self.fail(l, &gas, states, results, e);
                }
            }
            // The dense output's ends in lanes (an empty lane repeats the lead's).
            let src = |l: usize| if states[l].is_some() { l } else { lead };
            let (z0, z1) = if one_body {
                (
                    Coords::<Pack>::gather(&std::array::from_fn(|l| &start[src(l)])),
                    Coords::<Pack>::gather(&std::array::from_fn(|l| &imp[src(l)].end)),
                )
            } else {
                (Coords::splat(0.0), Coords::splat(0.0))
            };
            for j in 0..m {
                let x = (j + 1) as f64 / m as f64;
                if one_body {
                    let (mut qp, mut vp) = ([Pack::splat(0.0); MAX_Q], [Pack::splat(0.0); MAX_Q]);
                    hermite(&z0.q, &z0.qd, &z1.q, &z1.qd, hm, x, &mut qp, &mut vp);
                    arm_of(lead).arm.volumes(&qp, &vp, &mut at1.0, &mut at1.1);
                    for l in (0..PACK).filter(|&l| states[l].is_some()) {
                        qs[l] = qp.map(|v| v.0[l]);
                    }
                } else {
                    for l in (0..PACK).filter(|&l| states[l].is_some()) {
                        let (e, s) = (&imp[l].end, &start[l]);
                        let mut vs = [0.0; MAX_Q];
                        hermite(&s.q, &s.qd, &e.q, &e.qd, hm, x, &mut qs[l], &mut vs);
                        let (mut v, mut dv) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
                        arm_of(l).arm.volumes(&qs[l], &vs, &mut v, &mut dv);
                        set_lane(&mut at1, l, &v, &dv);
                    }
                }
                self.gas_substep(states, results, &at0, &at1);
                // The flows' share of the rate at tb: the second stage's less its volume term.
                let mut r = [Pack::splat(0.0); MAX_CHAMBERS];
                for i in 0..n {
                    r[i] = self.ws.k[1].p[i] + pm.gas_spring(self.ws.predicted.p[i], at1.0[i]) * at1.1[i];
                }
                for l in 0..PACK {
                    let Some(st) = states[l].as_deref_mut() else { continue };
                    for i in 0..n {
                        rate[l][i] = r[i].0[l];
                    }
                    let mount = mount_at(&imp[l], (j as f64 + 0.5) / m as f64);
                    sample_arm(arm_of(l), n, &mut st.arm_sensors, &mut st.rng, st.substep as f64 * h, &qs[l], &mount);
                }
                at0 = at1;
                if states.iter().all(Option::is_none) {
                    return;
                }
            }
            for l in 0..PACK {
                let Some(st) = states[l].as_deref_mut() else { continue };
                let ap = arm_of(l);
                let ast = st.arm.as_mut().expect("checked by prepare");
                let e = imp[l].end;
                let q0 = ast.q;
                ast.q = e.q;
                ast.qd = e.qd;
                ast.load.th = e.th;
                ast.load.thd = e.thd;
                ast.load.mount = mount_at(&imp[l], (m as f64 - 0.5) / m as f64);
                ast.chamber_rate_pa_s[..n].copy_from_slice(&rate[l][..n]);
                ap.arm.rechart(ast);
                ap.arm.update_internal(ast, &q0, hm, &ap.creep_decay);
                let gas = self.gas.lane(l);
                if let Err(e) = check_substep(&gas, Some(ast), n, st.substep, h) {
                    self.fail(l, &gas, states, results, e);
                }
            }
        }
    }
}

/// Each live lane's mechanics step from its state, its gas spring `springs[l]` and its clock
/// `t0[l]`: in lanes for the lanes whose arms share one body and hang the same structure (a
/// body with its swing in one chart, or none), two or more at a time, the other lanes of the
/// pack repeating one of them; a lane with no such partner steps as the single arm does.
#[inline(always)]
fn arm_steps<'p>(
    plant_of: &impl Fn(usize) -> &'p Plant,
    states: &Lanes<'_>,
    springs: &[GasSpring; PACK],
    t0: &[f64; PACK],
    hm: f64,
    scratch: &mut StepScratch<Pack>,
    imp: &mut [ImplicitStep; PACK],
) {
    let arm_of = |l: usize| match &plant_of(l).body {
        Body::Arm(ap) => &**ap,
        Body::Bench(_) => unreachable!("a pack holds one body kind"),
    };
    let state = |l: usize| states[l].as_deref().and_then(|s| s.arm.as_ref());
    let structure = |s: &ArmState| (s.load.body_kg > 0.0, s.load.chart);
    let mut done: [bool; PACK] = std::array::from_fn(|l| state(l).is_none());
    for l in 0..PACK {
        let Some(st) = state(l).filter(|_| !done[l]) else { continue };
        let ap = arm_of(l);
        let members: [bool; PACK] = std::array::from_fn(|k| {
            k >= l
                && !done[k]
                && state(k).is_some_and(|s| structure(s) == structure(st))
                && Arc::ptr_eq(&arm_of(k).arm.body, &ap.arm.body)
                && arm_of(k).creep_decay == ap.creep_decay
        });
        if members.iter().filter(|&&m| m).count() < 2 {
            ap.arm.implicit_step(st, &springs[l], t0[l], hm, &ap.creep_decay, &mut imp[l]);
            done[l] = true;
            continue;
        }
        let src = |k: usize| if members[k] { k } else { l };
        let arms: [&ArmState; PACK] = std::array::from_fn(|k| state(src(k)).expect("a live lane"));
        let coords: [Coords; PACK] = std::array::from_fn(|k| Coords::of(arms[k]));
        let z0 = Coords::<Pack>::gather(&std::array::from_fn(|k| &coords[k]));
        let lanes = StateLanes::gather(&ap.arm, &arms);
        let gas = GasSpring::<Pack>::gather(&std::array::from_fn(|k| &springs[src(k)]));
        let t = Pack::from_fn(|k| t0[src(k)]);
        // The pulses and the hand act lane by lane, each on its own schedule.
        let forced = (0..PACK).any(|k| members[k] && (!arm_of(k).arm.pulses.is_empty() || !arm_of(k).arm.hand.is_empty()));
        let ext = |t: Pack, z: &Coords<Pack>| {
            let mut f = [[Pack::splat(0.0); 3]; MAX_SECTIONS];
            if forced {
                for k in (0..PACK).filter(|&k| members[k]) {
                    let zk = z.lane(k);
                    let fk = arm_of(k).arm.external_forces(t.0[k], &zk.q, &zk.qd, &arms[k].hand);
                    for (e, fe) in fk.iter().enumerate() {
                        for d in 0..3 {
                            f[e][d].0[k] = fe[d];
                        }
                    }
                }
            }
            f
        };
        let mut out = ImplicitStep { end: Coords::splat(0.0), mount: [[Pack::splat(0.0); 3]; 2] };
        ap.arm.implicit_step_pack(&z0, &lanes, &gas, t, hm, &ap.creep_decay, &ext, scratch, &mut out);
        for k in (0..PACK).filter(|&k| members[k]) {
            imp[k] = out.lane(k);
            done[k] = true;
        }
    }
}

/// The chambers' volumes and their rates, each a pack of lanes.
type PackVolumes = ([Pack; MAX_CHAMBERS], [Pack; MAX_CHAMBERS]);

const PACK_VOLUMES_ZERO: PackVolumes = ([F64s([0.0; PACK]); MAX_CHAMBERS], [F64s([0.0; PACK]); MAX_CHAMBERS]);

/// Writes lane l of `at`.
#[inline]
fn set_lane(at: &mut PackVolumes, l: usize, v: &[f64; MAX_CHAMBERS], dv: &[f64; MAX_CHAMBERS]) {
    for i in 0..MAX_CHAMBERS {
        at.0[i].0[l] = v[i];
        at.1[i].0[l] = dv[i];
    }
}

/// The hook force of a mechanics step at the fraction `x` of it, linear between its ends.
#[inline]
fn mount_at(imp: &ImplicitStep, x: f64) -> V3 {
    [0, 1, 2].map(|d| imp.mount[0][d] + x * (imp.mount[1][d] - imp.mount[0][d]))
}
