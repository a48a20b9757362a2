//! The pneumatic actuation chain: sources → valves → tubes → chambers, with the embedded controller.
//!
//! [`PneumaticModel`] is the derived, SI-unit, immutable part; [`PneumaticState`] the dynamic part.
//! A plant composes one substep from four calls: [`PneumaticModel::events`] (controller ticks and
//! PWM latches inside the substep, in time order), [`PneumaticModel::drive`] (each valve's exact
//! open fraction over the substep; with the segmented line it also advances the valves and the
//! lines through the substep, sub-cycled, against the chamber pressures at its start, and returns
//! the mean flow each line delivers), Heun stages of [`PneumaticModel::deriv`] coupled with the
//! plant's own volume and dV/dt, and [`PneumaticModel::sense`] at the substep end.

pub mod chamber;
pub mod controller;
pub mod flow;
pub mod line_theory;
pub mod pack;
pub mod source;
pub mod tube;
pub mod valve;

use crate::error::StateError;
use crate::error::{Error, Result};
use crate::lanes::{clamp, when, when2, Real};
use crate::physics::sensor::PressureSensorParams;
use crate::physics::sensor::{Sampler, SamplerState, SensorLocation};
use crate::physics::{PhysicsError, Quantity};
use chamber::ChamberParams;
use chamber::{ChamberGas, LEAK_CRITICAL_RATIO};
use controller::ControllerParams;
use controller::{ActionMode, Exhaust, PressureController};
use flow::{series_conductance, Iso6358};
use rand::Rng;
use serde::{Deserialize, Serialize};
use source::{AtmosphereParams, SourceParams};
use source::{PumpKind, Source};
use tube::TubeParams;
use tube::{Line, LineState, ModeFactors, Tube, TubeModel};
pub use valve::ValveKind;
use valve::{OnOffValveParams, OpenWindow, ProportionalValve, ProportionalValveParams, PwmTiming, ValveHistory, ValveScript};

/// Most chambers one plant may have (ExtenSA 6, BHA 9); fixed-size arrays keep stepping allocation-free.
pub const MAX_CHAMBERS: usize = 12;

/// Reverse pressure beyond the crack pressure over which a lifted poppet opens fully, Pa.
pub const REVERSE_LIFT_PA: f64 = 5e3;

/// Per-chamber array.
pub type Chambers = [f64; MAX_CHAMBERS];

/// The continuous pneumatic state, integrated by Heun's method: of one plant (`R = f64`) or of
/// a pack of plants, one per lane ([`crate::lanes`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GasState<R = f64> {
    /// Chamber absolute pressures, Pa.
    pub p: [R; MAX_CHAMBERS],
    /// Chamber air masses, kg.
    pub m: [R; MAX_CHAMBERS],
    /// Supply reservoir absolute pressure, Pa (the setpoint when ideal).
    pub p_supply: R,
    /// Vacuum reservoir absolute pressure, Pa (the setpoint when ideal).
    pub p_vacuum: R,
    /// Air drawn from the supply by the valves so far, kg.
    pub supplied_kg: R,
    /// Air vented by the outlet valves so far, kg.
    pub exhausted_kg: R,
    /// Air delivered into the supply reservoir by its pump so far, kg.
    pub pumped_in_kg: R,
    /// Air removed from the vacuum reservoir by its pump so far, kg.
    pub pumped_out_kg: R,
}

impl<R: Real> GasState<R> {
    #[inline(always)]
    fn axpy(&self, a: f64, d: &GasState<R>, n: usize) -> GasState<R> {
        let a = R::splat(a);
        let mut out = *self;
        for i in 0..n {
            out.p[i] = out.p[i] + a * d.p[i];
            out.m[i] = out.m[i] + a * d.m[i];
        }
        out.p_supply = out.p_supply + a * d.p_supply;
        out.p_vacuum = out.p_vacuum + a * d.p_vacuum;
        out.supplied_kg = out.supplied_kg + a * d.supplied_kg;
        out.exhausted_kg = out.exhausted_kg + a * d.exhausted_kg;
        out.pumped_in_kg = out.pumped_in_kg + a * d.pumped_in_kg;
        out.pumped_out_kg = out.pumped_out_kg + a * d.pumped_out_kg;
        out
    }

    /// Heun's update y + h/2 (k1 + k2).
    #[inline(always)]
    pub fn heun(&self, h: f64, k1: &GasState<R>, k2: &GasState<R>, n: usize) -> GasState<R> {
        let mut s = *k1;
        s.p_supply = s.p_supply + k2.p_supply;
        s.p_vacuum = s.p_vacuum + k2.p_vacuum;
        s.supplied_kg = s.supplied_kg + k2.supplied_kg;
        s.exhausted_kg = s.exhausted_kg + k2.exhausted_kg;
        s.pumped_in_kg = s.pumped_in_kg + k2.pumped_in_kg;
        s.pumped_out_kg = s.pumped_out_kg + k2.pumped_out_kg;
        for i in 0..n {
            s.p[i] = s.p[i] + k2.p[i];
            s.m[i] = s.m[i] + k2.m[i];
        }
        self.axpy(0.5 * h, &s, n)
    }

    /// The Euler predictor y + h k.
    #[inline(always)]
    pub fn predict(&self, h: f64, k: &GasState<R>, n: usize) -> GasState<R> {
        self.axpy(h, k, n)
    }

    /// Every value 0.
    pub fn zero() -> Self {
        let z = R::splat(0.0);
        GasState {
            p: [z; MAX_CHAMBERS],
            m: [z; MAX_CHAMBERS],
            p_supply: z,
            p_vacuum: z,
            supplied_kg: z,
            exhausted_kg: z,
            pumped_in_kg: z,
            pumped_out_kg: z,
        }
    }
}

/// How the valves act during one substep: open fractions of on-off valves, or the regulated
/// setpoints of proportional valves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive<R = f64> {
    /// Inlet valve open fraction over the substep.
    pub open_in: [R; MAX_CHAMBERS],
    /// Outlet valve open fraction over the substep.
    pub open_out: [R; MAX_CHAMBERS],
    /// Proportional valve regulated setpoint, absolute Pa.
    pub p_reg: [R; MAX_CHAMBERS],
    /// Segmented line: mean mass flow from the line into the chamber over the substep, kg/s.
    pub line_to_chamber: [R; MAX_CHAMBERS],
    /// Segmented line: mean flow from the supply through the inlet valve, kg/s.
    pub valve_from_supply: [R; MAX_CHAMBERS],
    /// Segmented line: mean flow through the outlet valve to the exhaust, kg/s.
    pub valve_to_exhaust: [R; MAX_CHAMBERS],
}

impl<R: Real> Drive<R> {
    /// Valves shut, no flow.
    pub fn shut() -> Self {
        let z = [R::splat(0.0); MAX_CHAMBERS];
        Drive { open_in: z, open_out: z, p_reg: z, line_to_chamber: z, valve_from_supply: z, valve_to_exhaust: z }
    }
}

/// Per-chamber flows of one derivative evaluation, kg/s (for traces and costs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flows<R = f64> {
    /// Flow from the supply into the chamber (negative: back into the supply).
    pub from_supply: [R; MAX_CHAMBERS],
    /// Flow from the chamber to the exhaust (negative: from the exhaust into the chamber).
    pub to_exhaust: [R; MAX_CHAMBERS],
}

/// Everything the pneumatic chain is built from: the parameter tables of its components and
/// the integration timing. The scenario schema composes it (`ScenarioParams::pneumatics`); the
/// physics never sees a whole scenario.
#[derive(Debug, Clone, Copy)]
pub struct PneumaticParams<'a> {
    /// Ambient air.
    pub atmosphere: &'a AtmosphereParams,
    /// Pressure supply.
    pub supply: &'a SourceParams,
    /// Vacuum source.
    pub vacuum: &'a SourceParams,
    /// Valve type per chamber.
    pub valve_kind: ValveKind,
    /// On-off valves.
    pub valve: &'a OnOffValveParams,
    /// Proportional valves.
    pub proportional_valve: &'a ProportionalValveParams,
    /// Tubes from manifold to chambers.
    pub tube: &'a TubeParams,
    /// Chambers and gas.
    pub chamber: &'a ChamberParams,
    /// Embedded pressure controller.
    pub controller: &'a ControllerParams,
    /// Chamber pressure sensors.
    pub pressure_sensor: &'a PressureSensorParams,
    /// Physics substep, s.
    pub substep_s: f64,
    /// Control period, s.
    pub control_period_s: f64,
}

impl PneumaticParams<'_> {
    /// The gauge pressure range an action setpoint may take, kPa: [exhaust, supply].
    pub fn setpoint_range_kpa(&self) -> (f64, f64) {
        let lo = match self.controller.exhaust {
            Exhaust::Vacuum => self.vacuum.pressure_kpa,
            Exhaust::Atmosphere => 0.0,
        };
        (lo, self.supply.pressure_kpa)
    }

    /// The setpoint range of chamber i, kPa gauge: [exhaust, min(supply, its max pressure)].
    pub fn setpoint_range_of(&self, i: usize) -> (f64, f64) {
        let (lo, hi) = self.setpoint_range_kpa();
        (lo, self.chamber.max_pressure_kpa.get(i).map_or(hi, |m| m.min(hi)))
    }
}

/// The derived, immutable pneumatic model in SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PneumaticModel {
    /// Number of chambers.
    pub n: usize,
    /// R·T of the gas, J/kg.
    pub rt: f64,
    /// Ambient absolute pressure, Pa.
    pub p_atm: f64,
    /// Gas temperature, K.
    pub t_gas: f64,
    /// Supply source.
    pub supply: Source,
    /// Vacuum source.
    pub vacuum: Source,
    /// Where outlets vent.
    pub exhaust: Exhaust,
    /// Valve type.
    pub kind: ValveKind,
    /// Flow of an open inlet on-off valve (delay model: in series with its tube).
    pub flow: Iso6358,
    /// Flow of an open outlet on-off valve (delay model: in series with its tube).
    pub flow_out: Iso6358,
    /// Leak of each chamber to atmosphere (C = 0: sealed).
    pub leak: [Iso6358; MAX_CHAMBERS],
    /// How the tube is modelled.
    pub tube_model: TubeModel,
    /// The segmented line (used when `tube_model` is segmented and the tube has a length).
    pub line: Line,
    /// Line updates per substep (sub-cycling keeps the wave update within its stability limit).
    pub line_substeps: usize,
    /// Where the pressure sensor taps.
    pub sensor_location: SensorLocation,
    /// PWM timing as seen at the chamber (valve dead times plus tube delay).
    pub timing: PwmTiming,
    /// Proportional valve (valve in series with its tube).
    pub prop: ProportionalValve,
    /// The tube's delay-model properties (delay, volume, equivalent conductance).
    pub tube: Tube,
    /// Dead volume per chamber (delay model: including the tube), m³.
    pub v_dead_m3: f64,
    /// Gas law constants.
    pub gas: ChamberGas,
    /// The embedded controller.
    pub controller: PressureController,
    /// Who commands the valves.
    pub action_mode: ActionMode,
    /// Chamber pressure sensor (gauge Pa).
    pub sensor: Sampler,
    /// Initial chamber pressure, absolute Pa.
    pub p_initial: f64,
    /// Reverse pressure that lifts a shut on-off valve off its seat, Pa.
    pub reverse_crack_pa: f64,
}

/// The dynamic pneumatic state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PneumaticState {
    /// Continuous state.
    pub gas: GasState,
    /// On-off valves: inlet of chamber i at 2i, outlet at 2i + 1.
    pub valves: Box<[ValveHistory]>,
    /// Pressure references (controller or proportional valve), gauge Pa.
    pub p_ref: Chambers,
    /// Proportional valves' lagged setpoints, absolute Pa.
    pub p_reg: Chambers,
    /// References before the latest action, gauge Pa (proportional valves see them until the
    /// tube's transport delay has passed).
    pub p_ref_prev: Chambers,
    /// Time of the latest action, s.
    pub ref_changed_s: f64,
    /// Pressure sensors.
    pub sensors: Box<[SamplerState]>,
    /// Segmented lines, one per chamber (empty with the delay model).
    pub lines: Box<[LineState]>,
    /// Controller ticks done.
    pub ticks: u64,
    /// PWM periods latched.
    pub periods: i64,
    /// The valves' on-times being recorded or replayed ([`ValveScript`]); `None` in normal
    /// stepping, and not serialised.
    #[serde(skip)]
    pub script: Option<Box<ValveScript>>,
}

impl PneumaticState {
    /// Bytes this state owns on the heap (for up-front memory estimates).
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.valves)
            + self.valves.iter().map(ValveHistory::heap_bytes).sum::<usize>()
            + std::mem::size_of_val(&*self.sensors)
            + self.sensors.iter().map(SamplerState::heap_bytes).sum::<usize>()
            + std::mem::size_of_val(&*self.lines)
            + self.lines.iter().map(LineState::heap_bytes).sum::<usize>()
    }
}

impl PneumaticModel {
    /// Derives the model from its parameters. `v_min_m3` is the smallest variable volume a
    /// chamber can take (for the substep stability check).
    pub fn new(s: &PneumaticParams, v_min_m3: f64) -> std::result::Result<Self, PhysicsError> {
        let p_atm = s.atmosphere.pressure_kpa_abs * 1e3;
        let t_gas = s.atmosphere.temperature_k;
        let rt = crate::consts::R_AIR * t_gas;
        let v = &s.valve;
        let tube = Tube::new(s.tube, v.critical_ratio, t_gas);
        // With the segmented line the tube's delay, resistance and volume live in the line; the
        // delay model folds them into the valves and the chamber instead.
        let segmented = s.tube.model == TubeModel::Segmented && s.tube.length_m > 0.0;
        let folded = |c: f64, b: f64| if segmented { c } else { series_conductance(&[c, Tube::new(s.tube, b, t_gas).conductance_m3_s_pa]) };
        let c_valve = crate::consts::dm3_s_bar(v.sonic_conductance_dm3_s_bar);
        let flow = Iso6358::new(folded(c_valve, v.critical_ratio), v.critical_ratio, v.linear_ratio);
        let c_out = crate::consts::dm3_s_bar(v.outlet_sonic_conductance_dm3_s_bar);
        let flow_out = Iso6358::new(folded(c_out, v.outlet_critical_ratio), v.outlet_critical_ratio, v.linear_ratio);
        let pv = &s.proportional_valve;
        let c_prop = crate::consts::dm3_s_bar(pv.sonic_conductance_dm3_s_bar);
        let prop = ProportionalValve {
            flow: Iso6358::new(folded(c_prop, pv.critical_ratio), pv.critical_ratio, pv.linear_ratio),
            lag_s: pv.lag_s,
            full_open_error_pa: pv.full_open_error_kpa * 1e3,
        };
        let transport_delay_s = if segmented { 0.0 } else { tube.delay_s };
        let timing =
            PwmTiming::new(1.0 / v.max_switching_hz, v.min_pulse_s, v.open_delay_s, v.close_delay_s, transport_delay_s, s.substep_s);
        let line = Line::new(s.tube, t_gas);
        let line_substeps = if segmented { (s.substep_s / line.max_dt_s()).ceil().max(1.0) as usize } else { 0 };
        // The segmented line's last half-cell (frequency-dependent losses) is the chamber's gas.
        let v_dead_m3 = s.chamber.dead_volume_ml * 1e-6
            + if segmented { line.end_volume_m3() } else { tube.volume_m3 + s.tube.manifold_volume_ml * 1e-6 };
        let leak_of = |i: usize| {
            let c = s.chamber.leak_per_chamber_dm3_s_bar.get(i).copied().unwrap_or(s.chamber.leak_conductance_dm3_s_bar);
            Iso6358::new(crate::consts::dm3_s_bar(c), LEAK_CRITICAL_RATIO, v.linear_ratio)
        };
        let model = Self {
            n: s.chamber.count,
            rt,
            p_atm,
            t_gas,
            supply: Source::new(s.supply, p_atm, PumpKind::Supply),
            vacuum: Source::new(s.vacuum, p_atm, PumpKind::Vacuum),
            exhaust: s.controller.exhaust,
            kind: s.valve_kind,
            flow,
            flow_out,
            leak: std::array::from_fn(leak_of),
            tube_model: if segmented { TubeModel::Segmented } else { TubeModel::Delay },
            line,
            line_substeps,
            sensor_location: s.pressure_sensor.location,
            timing,
            prop,
            tube,
            v_dead_m3,
            gas: ChamberGas::new(s.chamber, t_gas),
            controller: PressureController::new(s.controller),
            action_mode: s.controller.action_mode,
            sensor: Sampler::pressure(s.pressure_sensor),
            p_initial: p_atm + s.chamber.initial_pressure_kpa * 1e3,
            reverse_crack_pa: v.reverse_crack_kpa * 1e3,
        };
        if !segmented && model.kind == ValveKind::Proportional && tube.delay_s > s.control_period_s {
            return Err(PhysicsError::inconsistent(
                &[Quantity::TubeLength, Quantity::ControlPeriod],
                format!("with proportional valves the tube delay ({:.4} s) must not exceed the control period", tube.delay_s),
            ));
        }
        // A manifold sensor reads node 0; without the valve block's volume that node is one
        // segment's volume, which goes to 0 as the line is refined, so what the sensor reads (and
        // the loop holds) would depend on the segment count.
        if segmented && model.sensor_location == SensorLocation::Manifold && s.tube.manifold_volume_ml <= 0.0 {
            return Err(PhysicsError::inconsistent(
                &[Quantity::SensorLocation, Quantity::ManifoldVolume, Quantity::TubeSegments],
                "a pressure sensor at the manifold reads node 0 of the segmented line, whose volume is one segment's \
                 unless the valve block has one: give the block's internal volume (with none the reading, and the \
                 pressure the loop holds, change with the line's segment count)",
            ));
        }
        let (lo, hi) = s.setpoint_range_kpa();
        if s.chamber.initial_pressure_kpa < lo || s.chamber.initial_pressure_kpa > hi {
            return Err(PhysicsError::OutOfRange {
                quantity: Quantity::InitialPressure,
                value: s.chamber.initial_pressure_kpa,
                min: lo,
                max: hi,
                unit: "kPa",
            });
        }
        // Heun's amplification factor 1 − z + z²/2 is positive for every z = λh, so the update
        // never overshoots a source pressure; it is stable for z < 2. Demand z ≤ 1 for margin.
        let lambda = model.fastest_rate(v_min_m3);
        let z = lambda * s.substep_s;
        if z > 1.0 {
            return Err(PhysicsError::inconsistent(
                &[Quantity::Substep, Quantity::DeadVolume, Quantity::ValveConductance],
                format!(
                    "the smallest chamber volume ({:.3} mL) relaxes at {lambda:.0} /s, too fast for a {} s substep (needs substep ≤ {:.2e} s)",
                    (v_min_m3 + v_dead_m3) * 1e6,
                    s.substep_s,
                    1.0 / lambda
                ),
            ));
        }
        // The reservoirs are integrated by the same explicit stages: the same bound on their rate
        // (`reservoir_rate`: a tiny reservoir went negative within milliseconds).
        for (name, kind, src) in [("supply", PumpKind::Supply, &model.supply), ("vacuum", PumpKind::Vacuum, &model.vacuum)] {
            let lambda = model.reservoir_rate(src);
            let z = lambda * s.substep_s;
            if z > 1.0 {
                return Err(PhysicsError::inconsistent(
                    &[Quantity::ReservoirVolume(kind), Quantity::Substep],
                    format!(
                        "the {name} reservoir of {} L relaxes through its valves at {lambda:.0} /s, too fast for a {} s substep: \
                         it needs at least {:.3e} L, or 0 for an ideal source",
                        src.volume_m3 * 1e3,
                        s.substep_s,
                        src.volume_m3 * 1e3 * z
                    ),
                ));
            }
        }
        Ok(model)
    }

    /// The fastest pressure relaxation rate of a source's reservoir under the valves it feeds,
    /// 1/s (0 for an ideal source): every chamber's valve on it open at once, drawing choked flow
    /// (ISO 6358: ṁ = C ρ0 p_up, so ∂ṁ/∂p_up = C ρ0), into the isothermal reservoir
    /// dp/dt = R T (ṁ_pump − ṁ_valves) / V: λ = n C ρ0 R T / V. That is when a reservoir empties
    /// fastest (a chamber far from the source's pressure); near equal pressures the flow is small
    /// and the chamber's own bound governs. The pump is left out: its flow is clamped between
    /// off and full, so a small reservoir chatters across the switch band instead of diverging.
    pub fn reservoir_rate(&self, src: &Source) -> f64 {
        if src.is_ideal() {
            return 0.0;
        }
        let feeds = match src.kind {
            PumpKind::Supply => true,
            PumpKind::Vacuum => self.exhaust == Exhaust::Vacuum,
        };
        if !feeds {
            return 0.0;
        }
        let c = match (self.kind, src.kind) {
            (ValveKind::Proportional, _) => self.prop.flow.c_m3_s_pa,
            (ValveKind::OnOff, PumpKind::Supply) => self.flow.c_m3_s_pa,
            (ValveKind::OnOff, PumpKind::Vacuum) => self.flow_out.c_m3_s_pa,
        };
        self.n as f64 * c * crate::consts::RHO0_ANR * self.rt / src.volume_m3
    }

    /// The fastest linearised chamber pressure relaxation rate λ = k R T |∂ṁ/∂p| / V_min, 1/s,
    /// of what the chamber's Heun stages integrate explicitly. With the delay model the valves
    /// act on the chamber directly. With the segmented line the valves act on node 0, which the
    /// line update treats implicitly, and the chamber sees the line's flow held over the substep:
    /// its rate is the slower of the last element's inertial coupling ω = √((A/dx) k R T / V) and
    /// its laminar conductance G = (A/dx)/g, k R T G / V; to it add the leak, and 1/τ of the
    /// heat transfer.
    pub fn fastest_rate(&self, v_min_m3: f64) -> f64 {
        let v = v_min_m3 + self.v_dead_m3;
        let k = self.gas.k_max();
        let krt = k * self.gas.rt;
        let leak = krt * self.leak[..self.n].iter().map(Iso6358::max_slope).fold(0.0, f64::max) / v;
        let thermal = if self.gas.thermal == chamber::ThermalModel::HeatTransfer { self.gas.inv_tau } else { 0.0 };
        if self.tube_model == TubeModel::Segmented {
            let l = &self.line;
            let a_dx = l.area_m2 / l.dx_m;
            let omega = (a_dx * krt / v).sqrt();
            let g_lam = l.friction_rate(0.0, self.p_atm);
            let laminar = krt * a_dx / g_lam / v;
            return omega.min(laminar) + leak + thermal;
        }
        let slope = match self.kind {
            // Two valves, each also relieving through its reverse lift (an opening ramp).
            ValveKind::OnOff => {
                (self.flow.max_slope() + self.flow_out.max_slope()) * (1.0 + (self.reverse_crack_pa + REVERSE_LIFT_PA) / REVERSE_LIFT_PA)
            }
            ValveKind::Proportional => {
                let choked = self.prop.flow.c_m3_s_pa * crate::consts::RHO0_ANR * self.supply.p_set;
                self.prop.flow.max_slope() + choked / self.prop.full_open_error_pa
            }
        };
        krt * slope / v + leak + thermal
    }

    /// The lowest and highest absolute pressure a chamber can reach: [exhaust, supply].
    pub fn pressure_bounds(&self) -> (f64, f64) {
        let lo = match self.exhaust {
            Exhaust::Vacuum => self.vacuum.p_set,
            Exhaust::Atmosphere => self.p_atm,
        };
        (lo, self.supply.p_set)
    }

    /// A state at rest: every chamber at the initial pressure with volume `v_var[i]` (m³,
    /// excluding dead volume), valves shut, sensors settled on the true pressure.
    pub fn init_state(&self, v_var: &Chambers) -> PneumaticState {
        self.init_state_at(v_var, &[self.p_initial; MAX_CHAMBERS])
    }

    /// A state at rest as [`PneumaticModel::init_state`], chamber i (and its line) at the
    /// absolute pressure `p_abs[i]`, Pa, its controller regulating to it.
    pub fn init_state_at(&self, v_var: &Chambers, p_abs: &Chambers) -> PneumaticState {
        let mut gas = GasState::zero();
        let mut gauge = [self.p_initial - self.p_atm; MAX_CHAMBERS];
        for i in 0..self.n {
            gas.p[i] = p_abs[i];
            gas.m[i] = p_abs[i] * (self.v_dead_m3 + v_var[i]) / self.rt;
            gauge[i] = p_abs[i] - self.p_atm;
        }
        gas.p_supply = self.supply.p_set;
        gas.p_vacuum = self.vacuum.p_set;
        let mut p_reg = [self.p_initial; MAX_CHAMBERS];
        p_reg[..self.n].copy_from_slice(&p_abs[..self.n]);
        PneumaticState {
            gas,
            valves: (0..2 * self.n).map(|_| ValveHistory::new(&self.timing)).collect(),
            p_ref: gauge,
            p_reg,
            p_ref_prev: gauge,
            ref_changed_s: 0.0,
            sensors: (0..self.n).map(|i| self.sensor.init(gauge[i])).collect(),
            lines: if self.tube_model == TubeModel::Segmented {
                (0..self.n).map(|i| self.line.at_rest(p_abs[i])).collect()
            } else {
                Box::new([])
            },
            ticks: 0,
            periods: 0,
            script: None,
        }
    }

    /// Checks that a state has this model's shape.
    pub fn check_state(&self, st: &PneumaticState) -> Result<()> {
        let lines = if self.tube_model == TubeModel::Segmented { self.n } else { 0 };
        if st.valves.len() != 2 * self.n
            || st.sensors.len() != self.n
            || st.lines.len() != lines
            || st.lines.iter().any(|l| !self.line.fits(l))
            || st.valves.iter().any(|v| v.on_times.len() != self.timing.history_len)
            || st.sensors.iter().any(|s| s.ring.len() != self.sensor.capacity)
        {
            return Err(Error::State(StateError::Mismatch {
                reason: "pneumatic state was made for a different model (chamber count, delays or sensor rate)".into(),
            }));
        }
        Ok(())
    }

    /// Checks a restored state's clocks against its time `t` (s): the controller ticks and PWM
    /// periods done are those due by `t` (within rounding), every valve's latched periods lie
    /// within them, and the pressure sensors have taken the samples due. A count that no step
    /// could have left would make the next step process events (or samples) without end.
    pub fn check_clock(&self, st: &PneumaticState, t: f64) -> std::result::Result<(), String> {
        let near = |count: i128, period: f64| (count as f64 - t / period).abs() <= 2.0;
        let on_off = self.kind == ValveKind::OnOff;
        let ticking = on_off && self.action_mode == ActionMode::Pressure;
        if (ticking && !near(st.ticks as i128, self.controller.period_s)) || (!ticking && st.ticks != 0) {
            return Err(format!("{} controller ticks at t = {t} s (period {} s)", st.ticks, self.controller.period_s));
        }
        if (on_off && !near(st.periods as i128, self.timing.period_s)) || (!on_off && st.periods != 0) || st.periods < 0 {
            return Err(format!("{} PWM periods at t = {t} s (period {} s)", st.periods, self.timing.period_s));
        }
        if let Some(v) = st.valves.iter().find(|v| v.last_period >= st.periods.max(0) || v.last_open > v.last_period || v.last_open < -1) {
            return Err(format!("a valve latched period {} (last open {}) of the {} periods done", v.last_period, v.last_open, st.periods));
        }
        for s in st.sensors.iter() {
            self.sensor.check(s, t)?;
        }
        Ok(())
    }

    /// The exhaust pressure outlets vent to, absolute Pa.
    #[inline(always)]
    fn p_exhaust<R: Real>(&self, y: &GasState<R>) -> R {
        match self.exhaust {
            Exhaust::Vacuum => y.p_vacuum,
            Exhaust::Atmosphere => R::splat(self.p_atm),
        }
    }

    /// Processes the controller ticks and PWM period starts that fall in [t0, t1), in time order.
    #[inline]
    pub fn events(&self, st: &mut PneumaticState, t0: f64, t1: f64) {
        if self.kind != ValveKind::OnOff {
            return;
        }
        let tc = self.controller.period_s;
        let tp = self.timing.period_s;
        loop {
            let t_tick = st.ticks as f64 * tc;
            let t_pwm = st.periods as f64 * tp;
            let tick_due = self.action_mode == ActionMode::Pressure && t_tick < t1;
            let pwm_due = t_pwm < t1;
            if tick_due && (!pwm_due || t_tick <= t_pwm) {
                let t = t_tick.max(t0);
                for i in 0..self.n {
                    let meas = self.sensor.read(&st.sensors[i], t);
                    let (d_in, d_out) = self.controller.duties(st.p_ref[i], meas);
                    st.valves[2 * i].duty_register = d_in;
                    st.valves[2 * i + 1].duty_register = d_out;
                }
                st.ticks += 1;
            } else if pwm_due {
                let j = st.periods;
                match st.script.as_deref_mut() {
                    None => {
                        for v in st.valves.iter_mut() {
                            v.latch(&self.timing, j);
                        }
                    }
                    Some(ValveScript::Record(rec)) => {
                        for v in st.valves.iter_mut() {
                            rec.push(v.latch(&self.timing, j));
                        }
                    }
                    Some(ValveScript::Replay(on)) => {
                        let nv = st.valves.len();
                        for (k, v) in st.valves.iter_mut().enumerate() {
                            let at = (j as usize).checked_mul(nv).and_then(|x| x.checked_add(k));
                            v.latch_on(&self.timing, at.and_then(|a| on.get(a)).copied().unwrap_or(0.0), j);
                        }
                    }
                }
                st.periods += 1;
            } else {
                break;
            }
        }
    }

    /// How the valves act over [t0, t1]: exact open fractions (on-off) or the regulated
    /// setpoint after the first-order lag (proportional; advanced here by t1 − t0).
    #[inline]
    pub fn drive(&self, st: &mut PneumaticState, t0: f64, t1: f64) -> Drive {
        let mut d = Drive::shut();
        let windows = self.valve_drive(st, t0, t1, &mut d);
        if self.tube_model == TubeModel::Segmented {
            self.advance_lines(st, t0, t1, &windows, &mut d);
        }
        d
    }

    /// The part of [`PneumaticModel::drive`] that is one plant's own logic: the on-off valves'
    /// open intervals in the substep (returned: the lines ask about parts of it) and open
    /// fractions, or the proportional valves' lagged setpoints, written into `d`.
    #[inline]
    pub fn valve_drive(&self, st: &mut PneumaticState, t0: f64, t1: f64, d: &mut Drive) -> [[OpenWindow; 2]; MAX_CHAMBERS] {
        let h = t1 - t0;
        let mut windows = [[OpenWindow::SHUT; 2]; MAX_CHAMBERS];
        match self.kind {
            ValveKind::OnOff => {
                for i in 0..self.n {
                    for (k, w) in windows[i].iter_mut().enumerate() {
                        *w = self.timing.window(&st.valves[2 * i + k], t0, t1);
                    }
                    d.open_in[i] = self.open_time(&st.valves, &windows, i, 0, t0, t1) / h;
                    d.open_out[i] = self.open_time(&st.valves, &windows, i, 1, t0, t1) / h;
                }
            }
            ValveKind::Proportional => {
                let a = self.prop.lag_factor(h);
                // Delay model: the command reaches the chamber's side a tube delay late (resolved to
                // the substep). The segmented line delays it physically.
                let delayed = self.tube_model == TubeModel::Delay && t0 < st.ref_changed_s + self.tube.delay_s;
                for i in 0..self.n {
                    let target = self.p_atm + if delayed { st.p_ref_prev[i] } else { st.p_ref[i] };
                    let before = st.p_reg[i];
                    st.p_reg[i] += a * (target - before);
                    // Trapezoidal average of the lagged setpoint over the substep.
                    d.p_reg[i] = 0.5 * (before + st.p_reg[i]);
                }
            }
        }
        windows
    }

    /// Time during [ta, tb] within the substep of `windows` that valve `k` (0 inlet, 1 outlet)
    /// of chamber i passes flow.
    #[inline(always)]
    pub fn open_time(
        &self,
        valves: &[ValveHistory],
        windows: &[[OpenWindow; 2]; MAX_CHAMBERS],
        i: usize,
        k: usize,
        ta: f64,
        tb: f64,
    ) -> f64 {
        windows[i][k].open_time(ta, tb).unwrap_or_else(|| self.timing.open_time(&valves[2 * i + k], ta, tb))
    }

    /// Opening of a shut poppet valve lifted by a reverse pressure `dp` (Pa), and its slope d/d(dp).
    #[inline(always)]
    fn lift<R: Real>(&self, dp: R) -> (R, R) {
        let x = (dp - R::splat(self.reverse_crack_pa)) / R::splat(REVERSE_LIFT_PA);
        let (shut, full) = (x.le(R::splat(0.0)), x.ge(R::splat(1.0)));
        let opening = R::select(shut, R::splat(0.0), R::select(full, R::splat(1.0), x));
        (opening, R::select(shut | full, R::splat(0.0), R::splat(1.0 / REVERSE_LIFT_PA)))
    }

    /// The valves' flows into node 0 of chamber i's line at node pressure `p0`, linearised in p0:
    /// (from supply, its slope, from exhaust, its slope), kg/s and kg/(s·Pa). `o_in`, `o_out`
    /// are the on-off valves' open fractions, `p_reg` the proportional valve's setpoint.
    #[inline(always)]
    fn valve_flows<R: Real>(&self, p0: R, p_sup: R, p_exh: R, o_in: R, o_out: R, p_reg: R) -> (R, R, R, R) {
        let t = self.t_gas;
        let zero = R::splat(0.0);
        match self.kind {
            ValveKind::OnOff => {
                // A shut poppet lifted by reverse pressure relieves backward (see `deriv`).
                let (li, dli) = self.lift(p0 - p_sup);
                let (lo, dlo) = self.lift(p_exh - p0);
                let (lifted_in, lifted_out) = (li.gt(o_in), lo.gt(o_out));
                let (oi, doi) = (R::select(lifted_in, li, o_in), R::select(lifted_in, dli, zero));
                let (oo, doo) = (R::select(lifted_out, lo, o_out), R::select(lifted_out, -dlo, zero));
                let (qi, si) = when2!(oi.gt(zero), self.flow.mass_flow_and_slope(p_sup, t, p0, t), (zero, zero));
                let (qe, se) = when2!(oo.gt(zero), self.flow_out.mass_flow_and_slope(p_exh, t, p0, t), (zero, zero));
                (oi * qi, oi * si + qi * doi, oo * qe, oo * se + qe * doo)
            }
            ValveKind::Proportional => {
                let e = self.prop.full_open_error_pa;
                let x = self.prop.opening(p_reg, p0);
                let dx = R::select(x.abs().lt(R::splat(1.0)), R::splat(-1.0 / e), zero);
                let (filling, venting) = (x.gt(zero), x.lt(zero));
                let (qi, si) = when2!(filling, self.prop.flow.mass_flow_and_slope(p_sup, t, p0, t), (zero, zero));
                let (qe, se) = when2!(venting, self.prop.flow.mass_flow_and_slope(p_exh, t, p0, t), (zero, zero));
                (
                    R::select(filling, x * qi, zero),
                    R::select(filling, x * si + qi * dx, zero),
                    R::select(venting, -x * qe, zero),
                    R::select(venting, -x * se - qe * dx, zero),
                )
            }
        }
    }

    crate::isa_dispatch! {
        /// Advances every segmented line through [t0, t1] in `line_substeps` equal steps, each with
        /// its valves' exact open fractions over that step, against the chamber pressures and the
        /// source pressures at t0 (the chamber is integrated by Heun with the resulting mean flow,
        /// so the air booked from the supply, through the line and into the chamber balances exactly).
        fn advance_lines / advance_lines_avx2 / advance_lines_avx512 = advance_lines_body(&self, st: &mut PneumaticState, t0: f64, t1: f64, windows: &[[OpenWindow; 2]; MAX_CHAMBERS], d: &mut Drive)
    }

    #[inline(always)]
    fn advance_lines_body(&self, st: &mut PneumaticState, t0: f64, t1: f64, windows: &[[OpenWindow; 2]; MAX_CHAMBERS], d: &mut Drive) {
        let PneumaticState { gas, valves, lines, .. } = st;
        let open = |i: usize, _j: usize, ta: f64, tb: f64| {
            (self.open_time(valves, windows, i, 0, ta, tb) / (tb - ta), self.open_time(valves, windows, i, 1, ta, tb) / (tb - ta))
        };
        self.lines_kernel(&mut PlantLines(lines), gas, t0, t1, open, d);
    }

    /// The segmented lines' sub-cycled steps through [t0, t1] of one plant or of a pack of plants,
    /// one per lane ([`PneumaticModel::advance_lines`]); `open(i, j, ta, tb)` gives chamber i's
    /// on-off valves' open fractions over its line's step j, [ta, tb].
    #[inline(always)]
    pub(crate) fn lines_kernel<R: Real, L: LineStore<R>>(
        &self,
        lines: &mut L,
        gas: &GasState<R>,
        t0: R,
        t1: R,
        mut open: impl FnMut(usize, usize, R, R) -> (R, R),
        d: &mut Drive<R>,
    ) {
        let k = self.line_substeps;
        let steps = LineSteps::new(t0, t1, k);
        let p_sup = gas.p_supply;
        let p_exh = self.p_exhaust(gas);
        let w = R::splat(1.0 / k as f64);
        let zero = R::splat(0.0);
        for i in 0..self.n {
            let p_ch = gas.p[i];
            // The modes' rates follow the line's mean density, taken once per substep.
            let modes =
                if self.line.has_modes() { Some(self.line.mode_factors(lines.mean_pressure(&self.line, i), steps.dt())) } else { None };
            for j in 0..k {
                let (ta, tb) = steps.at(j);
                let (o_in, o_out) = if self.kind == ValveKind::OnOff { open(i, j, ta, tb) } else { (zero, zero) };
                let (qi, si, qe, se) = self.valve_flows(lines.node0(i), p_sup, p_exh, o_in, o_out, d.p_reg[i]);
                let (delta, q_ch) = match &modes {
                    Some(f) => lines.step_modes(&self.line, i, f, qi + qe, si + se, p_ch, tb - ta),
                    None => lines.step(&self.line, i, qi + qe, si + se, p_ch, tb - ta),
                };
                d.valve_from_supply[i] = d.valve_from_supply[i] + w * (qi + si * delta);
                d.valve_to_exhaust[i] = d.valve_to_exhaust[i] - w * (qe + se * delta);
                d.line_to_chamber[i] = d.line_to_chamber[i] + w * q_ch;
            }
        }
    }

    /// Time derivative of the gas state for chamber volumes `vol` (m³, excluding dead volume)
    /// and their rates `dvol` (m³/s), with the valves acting as `drive`: of one plant or of a
    /// pack of plants, one per lane.
    #[inline(always)]
    pub fn deriv<R: Real>(
        &self,
        y: &GasState<R>,
        vol: &[R; MAX_CHAMBERS],
        dvol: &[R; MAX_CHAMBERS],
        drive: &Drive<R>,
        out: &mut GasState<R>,
        flows: &mut Flows<R>,
    ) {
        let t = self.t_gas;
        let zero = R::splat(0.0);
        let p_exh = self.p_exhaust(y);
        let (mut demand, mut vented, mut leaked) = (zero, zero, zero);
        let segmented = self.tube_model == TubeModel::Segmented;
        for i in 0..self.n {
            let p = y.p[i];
            let v = R::splat(self.v_dead_m3) + vol[i];
            let leak = &self.leak[i];
            let q_leak = if leak.c_m3_s_pa > 0.0 { leak.mass_flow(p, t, R::splat(self.p_atm), t) } else { zero };
            if segmented {
                // The valves feed the line (advanced in `drive`); the chamber receives its mean flow.
                let q = drive.line_to_chamber[i];
                let inflow = q.max(zero) + (-q_leak).max(zero);
                let outflow = (-q).max(zero) + q_leak.max(zero);
                out.p[i] = self.gas.dp_dt_energy(p, v, dvol[i], y.m[i], inflow, outflow);
                out.m[i] = q - q_leak;
                flows.from_supply[i] = drive.valve_from_supply[i];
                flows.to_exhaust[i] = drive.valve_to_exhaust[i];
                demand = demand + drive.valve_from_supply[i];
                vented = vented + drive.valve_to_exhaust[i];
                leaked = leaked + q_leak;
                continue;
            }
            let (q_in, q_out) = match self.kind {
                ValveKind::OnOff => {
                    // A shut poppet valve whose outlet side exceeds its inlet side by the crack
                    // pressure lifts off its seat and relieves backward: a chamber compressed
                    // above the supply (or expanded below the vacuum) vents into that source.
                    let lift = |dp: R| clamp((dp - R::splat(self.reverse_crack_pa)) / R::splat(REVERSE_LIFT_PA), 0.0, 1.0);
                    let o_in = drive.open_in[i].max(lift(p - y.p_supply));
                    let o_out = drive.open_out[i].max(lift(p_exh - p));
                    let q_in = when!(o_in.gt(zero), o_in * self.flow.mass_flow(y.p_supply, t, p, t), zero);
                    let q_out = when!(o_out.gt(zero), o_out * self.flow_out.mass_flow(p, t, p_exh, t), zero);
                    (q_in, q_out)
                }
                ValveKind::Proportional => {
                    let x = self.prop.opening(drive.p_reg[i], p);
                    let filling = x.gt(zero);
                    (
                        when!(filling, x * self.prop.flow.mass_flow(y.p_supply, t, p, t), zero),
                        when!(filling, zero, -x * self.prop.flow.mass_flow(p, t, p_exh, t)),
                    )
                }
            };
            let inflow = q_in.max(zero) + (-q_out).max(zero) + (-q_leak).max(zero);
            let outflow = (-q_in).max(zero) + q_out.max(zero) + q_leak.max(zero);
            out.p[i] = self.gas.dp_dt_energy(p, v, dvol[i], y.m[i], inflow, outflow);
            out.m[i] = q_in - q_out - q_leak;
            flows.from_supply[i] = q_in;
            flows.to_exhaust[i] = q_out;
            demand = demand + q_in;
            vented = vented + q_out;
            leaked = leaked + q_leak;
        }
        let pump_in = if self.supply.is_ideal() { zero } else { self.supply.pump_mass_flow(y.p_supply, self.p_atm, self.rt) };
        let pump_out = if self.vacuum.is_ideal() { zero } else { -self.vacuum.pump_mass_flow(y.p_vacuum, self.p_atm, self.rt) };
        out.p_supply = self.supply.dp_dt(y.p_supply, demand, self.p_atm, self.rt);
        let vac_demand = if self.exhaust == Exhaust::Vacuum { -vented } else { zero };
        out.p_vacuum = self.vacuum.dp_dt(y.p_vacuum, vac_demand, self.p_atm, self.rt);
        out.supplied_kg = demand;
        // Leaks vent to atmosphere: air lost from the system like the exhaust's.
        out.exhausted_kg = vented + leaked;
        out.pumped_in_kg = pump_in;
        out.pumped_out_kg = pump_out;
    }

    /// The gas spring of a chamber at absolute pressure `p` and variable volume `vol` (m³):
    /// −∂P/∂V = κ P/V at fixed mass and fast compression, Pa/m³ (κ: [`ChamberGas::volume_exponent`]).
    #[inline(always)]
    pub fn gas_spring<R: Real>(&self, p: R, vol: R) -> R {
        R::splat(self.gas.volume_exponent()) * p / (R::splat(self.v_dead_m3) + vol)
    }

    /// Proportional valves vent through an exhaust with an ideal anti-vacuum check: a chamber
    /// cannot fall below atmosphere (an expanding chamber draws ambient air in). Applied after
    /// each substep to chambers of volume `vol` (variable part); the air drawn in is booked as
    /// negative exhaust, so the mass balance still closes.
    #[inline(always)]
    pub fn anti_vacuum<R: Real>(&self, gas: &mut GasState<R>, vol: &[R; MAX_CHAMBERS]) {
        if self.kind != ValveKind::Proportional {
            return;
        }
        let p_atm = R::splat(self.p_atm);
        for i in 0..self.n {
            let below = gas.p[i].lt(p_atm);
            if R::any(below) {
                let dm = (p_atm - gas.p[i]) * (R::splat(self.v_dead_m3) + vol[i]) / R::splat(self.gas.k_in * self.rt);
                gas.p[i] = R::select(below, p_atm, gas.p[i]);
                gas.m[i] = R::select(below, gas.m[i] + dm, gas.m[i]);
                gas.exhausted_kg = R::select(below, gas.exhausted_kg - dm, gas.exhausted_kg);
            }
        }
    }

    /// Takes the pressure sensors' samples due by `t` from the true pressures.
    #[inline]
    pub fn sense<R: Rng + ?Sized>(&self, st: &mut PneumaticState, t: f64, rng: &mut R) {
        let manifold = self.senses_manifold();
        let mut p = [0.0; MAX_CHAMBERS];
        for (i, p) in p.iter_mut().enumerate().take(self.n) {
            *p = if manifold { st.lines[i].p[0] } else { st.gas.p[i] };
        }
        self.sense_at(st, t, &p, rng);
    }

    /// Whether the pressure sensors tap the manifold end of a segmented line (else the chamber).
    #[inline]
    pub fn senses_manifold(&self) -> bool {
        self.sensor_location == SensorLocation::Manifold && self.tube_model == TubeModel::Segmented
    }

    /// [`PneumaticModel::sense`] of the absolute pressures `p` at the sensors' taps.
    #[inline]
    pub fn sense_at<R: Rng + ?Sized>(&self, st: &mut PneumaticState, t: f64, p: &Chambers, rng: &mut R) {
        for i in 0..self.n {
            self.sensor.update(&mut st.sensors[i], t, p[i] - self.p_atm, rng);
        }
    }

    /// Heun's two stages of one substep's gas, of one plant or of a pack of plants, one per
    /// lane: with the valves acting as `drive` (whose lines have been advanced) and the
    /// chambers' variable volumes and rates `at0` at the substep's start and `at1` at its end,
    /// into `ws` (the result in `ws.next`, after the anti-vacuum check). Checks nothing: the
    /// caller checks the predictor and the result, plant by plant.
    #[allow(clippy::type_complexity)]
    #[inline(always)]
    pub fn stages<R: Real>(
        &self,
        y: &GasState<R>,
        drive: &Drive<R>,
        at0: (&[R; MAX_CHAMBERS], &[R; MAX_CHAMBERS]),
        at1: (&[R; MAX_CHAMBERS], &[R; MAX_CHAMBERS]),
        h: f64,
        ws: &mut GasStages<R>,
    ) {
        let [k1, k2] = &mut ws.k;
        let [f1, f2] = &mut ws.f;
        self.deriv(y, at0.0, at0.1, drive, k1, f1);
        ws.predicted = y.predict(h, k1, self.n);
        self.deriv(&ws.predicted, at1.0, at1.1, drive, k2, f2);
        ws.next = y.heun(h, k1, k2, self.n);
        self.anti_vacuum(&mut ws.next, at1.0);
    }

    /// Air held in the lines of a state, kg (0 with the delay model, whose tube air is counted
    /// in the chamber's mass).
    pub fn line_mass_kg(&self, st: &PneumaticState) -> f64 {
        st.lines.iter().map(|l| self.line.mass_kg(l)).sum()
    }

    /// The gas temperature of chamber i, K, for a variable volume `v_var` (m³): p V/(m R).
    pub fn gas_temperature_k(&self, st: &PneumaticState, i: usize, v_var: f64) -> f64 {
        st.gas.p[i] * (self.v_dead_m3 + v_var) / (st.gas.m[i] * crate::consts::R_AIR)
    }

    /// Pressure readings available at `t`, gauge Pa.
    pub fn readings(&self, st: &PneumaticState, t: f64, out: &mut Chambers) {
        for i in 0..self.n {
            out[i] = self.sensor.read(&st.sensors[i], t);
        }
    }
}

/// What [`PneumaticModel::stages`] computes: both stages' rates and flows, the Euler predictor
/// and the result.
#[derive(Debug, Clone, Copy)]
pub struct GasStages<R = f64> {
    /// The two stages' rates.
    pub k: [GasState<R>; 2],
    /// The two stages' flows.
    pub f: [Flows<R>; 2],
    /// The Euler predictor, where the second stage is evaluated.
    pub predicted: GasState<R>,
    /// The substep's result.
    pub next: GasState<R>,
}

impl<R: Real> GasStages<R> {
    /// All zero.
    pub fn zero() -> Self {
        Self { k: [GasState::zero(); 2], f: [Flows::zero(); 2], predicted: GasState::zero(), next: GasState::zero() }
    }
}

/// The lines' sub-cycled steps over a substep [t0, t1], of one plant or of a pack (each lane
/// its own clock): step j of k spans [t0 + j dt, t0 + (j + 1) dt], the last ending at t1
/// exactly. The one formula of the steps' times, which the valves' open fractions over them
/// must match bit for bit.
#[derive(Clone, Copy)]
pub struct LineSteps<R> {
    t0: R,
    t1: R,
    dt: R,
    k: usize,
}

impl<R: Real> LineSteps<R> {
    /// The `k` steps of [t0, t1].
    #[inline(always)]
    pub fn new(t0: R, t1: R, k: usize) -> Self {
        Self { t0, t1, dt: (t1 - t0) / R::splat(k as f64), k }
    }

    /// Each step's nominal length, (t1 − t0)/k.
    #[inline(always)]
    pub fn dt(&self) -> R {
        self.dt
    }

    /// Step j's [ta, tb].
    #[inline(always)]
    pub fn at(&self, j: usize) -> (R, R) {
        let ta = self.t0 + R::splat(j as f64) * self.dt;
        let tb = if j + 1 == self.k { self.t1 } else { self.t0 + R::splat((j + 1) as f64) * self.dt };
        (ta, tb)
    }
}

/// Where a kernel finds its segmented lines: one plant's ([`PlantLines`]), or a pack's, each
/// node and element a lane per plant.
pub(crate) trait LineStore<R: Real> {
    /// Chamber i's line's node 0 (manifold) pressure, Pa.
    fn node0(&self, i: usize) -> R;
    /// Chamber i's line advanced by `dt` ([`Line::advance`]): (δ of node 0, flow into the chamber).
    fn step(&mut self, line: &Line, i: usize, q0: R, s0: R, p_ch: R, dt: R) -> (R, R);
    /// The mean of chamber i's line's node pressures, Pa.
    fn mean_pressure(&self, line: &Line, i: usize) -> R;
    /// Chamber i's line (frequency-dependent losses) advanced by `dt` with its substep's modes'
    /// factors ([`Line::advance_modes`]).
    #[allow(clippy::too_many_arguments)]
    fn step_modes(&mut self, line: &Line, i: usize, f: &ModeFactors<R>, q0: R, s0: R, p_ch: R, dt: R) -> (R, R);
}

/// One plant's lines, each stepped in packs of its own elements ([`Line::advance`]).
pub(crate) struct PlantLines<'a>(pub &'a mut [LineState]);

impl LineStore<f64> for PlantLines<'_> {
    #[inline(always)]
    fn node0(&self, i: usize) -> f64 {
        self.0[i].p[0]
    }
    #[inline(always)]
    fn step(&mut self, line: &Line, i: usize, q0: f64, s0: f64, p_ch: f64, dt: f64) -> (f64, f64) {
        line.advance_body(&mut self.0[i], q0, s0, p_ch, dt)
    }
    #[inline(always)]
    fn mean_pressure(&self, line: &Line, i: usize) -> f64 {
        line.mean_pressure(&self.0[i].p)
    }
    #[inline(always)]
    fn step_modes(&mut self, line: &Line, i: usize, f: &ModeFactors<f64>, q0: f64, s0: f64, p_ch: f64, dt: f64) -> (f64, f64) {
        let LineState { p, q, y, th } = &mut self.0[i];
        line.advance_modes(p, q, y, th, f, q0, s0, p_ch, dt)
    }
}

impl Default for Flows {
    fn default() -> Self {
        Flows::zero()
    }
}

impl<R: Real> Flows<R> {
    /// No flow.
    pub fn zero() -> Self {
        Flows { from_supply: [R::splat(0.0); MAX_CHAMBERS], to_exhaust: [R::splat(0.0); MAX_CHAMBERS] }
    }
}

impl Default for GasState {
    fn default() -> Self {
        Self::zero()
    }
}
