//! The scenario schema: every parameter table of a scenario file, composed from the parameter
//! types of the layers below (physics components, the paper models) plus the tables that only
//! a scenario has (timing, task, scripted program, data collection), and the cross-field checks.
//! It imports nothing above the paper models: tasks, envs and protocols read it, never the reverse.

use crate::error::ScenarioError;
use crate::error::{Error, Result};
use crate::paper_models::extensa::PaperModelParams;
use crate::physics::mechanics::hand::HandParams;
use crate::physics::mechanics::{ArmParams, Integrator, PayloadParams, TipForceParams};
use crate::physics::pneumatics::chamber::ChamberParams;
use crate::physics::pneumatics::controller::{ActionMode, ControllerParams, Exhaust};
use crate::physics::pneumatics::source::{AtmosphereParams, SourceParams};
use crate::physics::pneumatics::tube::TubeParams;
use crate::physics::pneumatics::valve::{OnOffValveParams, ProportionalValveParams, ValveKind};
use crate::physics::pneumatics::PneumaticParams;
use crate::physics::sensor::{CableSensorParams, ForceSensorParams, ImuParams, PressureSensorParams, WireSensorParams};

crate::param_enum! {
    /// The plant a scenario describes.
    pub enum Robot {
        /// The pneumatic test bench: chambers of prescribed volume, no mechanics.
        Bench = "bench",
        /// The six-bellows extensible arm (ExtenSA), hanging downward.
        Extensa = "extensa",
        /// Festo's Bionic Handling Assistant: 3 segments × 3 chambers, proportional valves.
        Bha = "bha",
    }
}

crate::param_table! {
    /// What the scenario is.
    pub struct ScenarioInfo {
        /// Short name, shown in summaries.
        name: String = "unnamed".to_string();
        /// One-line description.
        description: String = String::new();
        /// Which plant to simulate.
        robot: Robot = Robot::Bench;
    }
}

crate::param_table! {
    /// Integration and control timing.
    pub struct SimParams {
        /// Physics substep of the fixed-step Heun (explicit trapezoidal) integrator; under `mechanics = "rosenbrock"` the pneumatics' (valves, lines, gas, sensors) alone.
        substep_s: f64 = 0.0005, range = [1e-6, 0.01], unit = "s";
        /// Period at which actions are applied and observations returned; a whole number of substeps.
        control_period_s: f64 = 0.01, range = [1e-4, 10.0], unit = "s";
        /// How an arm's mechanics are integrated: `heun` (explicit, coupled with the gas at the substep) or `rosenbrock` (linearly implicit, at `mechanics_substep_s`; docs/integration.md).
        mechanics: Integrator = Integrator::Heun;
        /// Longest mechanics step of the `rosenbrock` integrator: it takes the most whole substeps not longer than this that divide the control period (the pneumatics, valves and sensors keep the substep).
        mechanics_substep_s: f64 = 0.002, range = [1e-6, 0.05], unit = "s";
        /// Default seed of `softpneu run` (the API takes its seed from reset).
        seed: u64 = 0;
    }
}

impl SimParams {
    /// Substeps per mechanics step of the `rosenbrock` integrator: the most whole substeps, not
    /// longer in all than `mechanics_substep_s`, that divide the control period (at least one).
    pub fn mechanics_substeps(&self) -> u32 {
        let per_control = (self.control_period_s / self.substep_s).round().max(1.0) as u32;
        let most = ((self.mechanics_substep_s / self.substep_s) * (1.0 + 1e-9)).floor().max(1.0) as u32;
        (1..=most.min(per_control)).rev().find(|&m| per_control.is_multiple_of(m)).unwrap_or(1)
    }

    /// The `rosenbrock` integrator's mechanics step, s ([`SimParams::mechanics_substeps`]).
    pub fn mechanics_step_s(&self) -> f64 {
        self.mechanics_substeps() as f64 * self.substep_s
    }
}

crate::param_table! {
    /// One step of a scripted program: from `t_s` on, these actions hold.
    pub struct ProgramStep {
        /// Time the step starts.
        t_s: f64 = 0.0, range = [0.0, 1e7], unit = "s";
        /// Pressure setpoints, gauge (one per chamber, or one for all); pressure mode.
        pressure_kpa: Vec<f64> = Vec::new(), range = [-100.0, 1000.0], unit = "kPa";
        /// Valve duties (inlet, outlet per chamber; or one for all); valve mode.
        duty: Vec<f64> = Vec::new(), range = [0.0, 1.0];
    }
}

crate::param_table! {
    /// A scripted action sequence, run by `softpneu run`.
    pub struct ProgramParams {
        /// Simulated duration.
        duration_s: f64 = 10.0, range = [0.0, 1e7], unit = "s";
        /// Steps in time order.
        steps: Vec<ProgramStep> = Vec::new();
    }
}

crate::param_table! {
    /// The pneumatic test bench: each chamber a rigid vessel, optionally with a piston moving sinusoidally.
    pub struct BenchParams {
        /// Swept volume of each chamber at rest (added to dead and tube volume).
        volume_ml: f64 = 200.0, range = [0.01, 1e6], unit = "mL";
        /// Relative amplitude of the piston's sinusoidal volume change (0 = fixed volume).
        volume_amplitude: f64 = 0.0, range = [0.0, 0.45];
        /// Frequency of the piston motion.
        volume_frequency_hz: f64 = 0.5, range = [0.0, 1000.0], unit = "Hz";
        /// Time the piston starts moving (the volume is fixed before).
        motion_start_s: f64 = 0.0, range = [0.0, 1e7], unit = "s";
    }
}

crate::param_table! {
    /// A whole scenario: the root of every scenario file.
    pub struct ScenarioParams {
        /// What the scenario is.
        scenario: ScenarioInfo = ScenarioInfo::default();
        /// Integration and control timing.
        sim: SimParams = SimParams::default();
        /// Ambient air.
        atmosphere: AtmosphereParams = AtmosphereParams::default();
        /// Pressure supply (default +200 kPa gauge).
        supply: SourceParams = SourceParams::default();
        /// Vacuum source (default −90 kPa gauge).
        vacuum: SourceParams = SourceParams::default_vacuum();
        /// Valve type per chamber.
        valve_kind: ValveKind = ValveKind::OnOff;
        /// On-off valves (valve_kind = "on_off").
        valve: OnOffValveParams = OnOffValveParams::default();
        /// Proportional valves (valve_kind = "proportional").
        proportional_valve: ProportionalValveParams = ProportionalValveParams::default();
        /// Tubes from manifold to chambers.
        tube: TubeParams = TubeParams::default();
        /// Chambers and gas.
        chamber: ChamberParams = ChamberParams::default();
        /// Embedded pressure controller.
        controller: ControllerParams = ControllerParams::default();
        /// Chamber pressure sensors.
        pressure_sensor: PressureSensorParams = PressureSensorParams::default();
        /// Test-bench plant (robot = "bench").
        bench: BenchParams = BenchParams::default();
        /// Arm structure and bellows material (robot = "extensa").
        arm: ArmParams = ArmParams::default();
        /// Payload at the end plate and its changes.
        payload: PayloadParams = PayloadParams::default();
        /// External force pulses at the end plate.
        tip_force: TipForceParams = TipForceParams::default();
        /// A hand that grips a section end and moves it (an impedance with a force limit).
        hand: HandParams = HandParams::default();
        /// End-plate IMU (α, β).
        imu: ImuParams = ImuParams::default();
        /// Central wire sensor (L).
        wire_sensor: WireSensorParams = WireSensorParams::default();
        /// Payload-mount force sensor.
        force_sensor: ForceSensorParams = ForceSensorParams::default();
        /// Cable potentiometers along the chambers.
        cable_sensor: CableSensorParams = CableSensorParams::default();
        /// The task: reference, reward and episode length.
        task: TaskParams = TaskParams::default();
        /// The paper's simplified model as the baselines believe it (not the truth).
        paper_model: PaperModelParams = PaperModelParams::default();
        /// Data collection for inverse equilibrium models (BHA).
        collect: CollectParams = CollectParams::default();
        /// Scripted program for `softpneu run`.
        program: ProgramParams = ProgramParams::default();
    }
}

crate::param_enum! {
    /// What the agent is asked to do.
    pub enum TaskKind {
        /// No task: zero reward, the scripted program or the caller decides (`softpneu run`).
        None = "none",
        /// Reach a random target (α, β, L) in the reachable workspace, drawn per episode.
        Reach = "reach",
        /// Track a sinusoidal α reference (the paper's Fig. 7) at fixed β and L.
        Track = "track",
        /// Hold a posture while payloads are added and removed.
        Hold = "hold",
        /// Hold (or track, with track_amplitude_deg > 0) while the payload changes, and estimate its mass.
        Estimate = "estimate",
        /// BHA: yield to pushes (the scenario's `tip_force.pulses`), then hold the posture left when released.
        Compliant = "compliant",
    }
}

crate::param_enum! {
    /// The units of the observation the env returns.
    pub enum ObsScale {
        /// Physical units: rad, m, kPa gauge.
        Raw = "raw",
        /// Each entry mapped affinely so that its physical range is [−1, 1]: pressures by the
        /// setpoint range, lengths by the bellows' hard limits, angles by the Reach task's
        /// largest bending angle ([`crate::task::Task::observation_affine`]).
        Normalized = "normalized",
    }
}

crate::param_table! {
    /// The task: reference, reward weights and episode length.
    pub struct TaskParams {
        /// Task kind.
        kind: TaskKind = TaskKind::None;
        /// Units of the observation: "raw" (rad, m, kPa) or "normalized" (each physical range mapped to [−1, 1]).
        observation: ObsScale = ObsScale::Raw;
        /// Episode length; the env truncates after it.
        episode_s: f64 = 10.0, range = [0.01, 1e6], unit = "s";
        /// Reference bending angle (Hold, Estimate; Track: the sinusoid's centre).
        target_alpha_deg: f64 = 57.0, range = [0.0, 120.0], unit = "deg";
        /// Reference bending direction.
        target_beta_deg: f64 = 0.0, range = [-180.0, 180.0], unit = "deg";
        /// Reference centreline length.
        target_length_m: f64 = 0.35, range = [0.05, 2.0], unit = "m";
        /// Track: amplitude of the α sinusoid (Estimate: 0 = hold).
        track_amplitude_deg: f64 = 0.0, range = [0.0, 90.0], unit = "deg";
        /// Track: period of the α sinusoid (paper: 100 s).
        track_period_s: f64 = 100.0, range = [0.01, 1e5], unit = "s";
        /// Reach: largest target bending angle drawn.
        reach_alpha_max_deg: f64 = 60.0, range = [0.0, 120.0], unit = "deg";
        /// Reach: shortest target length drawn.
        reach_length_min_m: f64 = 0.28, range = [0.05, 2.0], unit = "m";
        /// Reach: longest target length drawn.
        reach_length_max_m: f64 = 0.45, range = [0.05, 2.0], unit = "m";
        /// Reach: a target is reachable when the paper model's pressures for it stay this far inside [vacuum, supply].
        reach_margin_kpa: f64 = 10.0, range = [0.0, 100.0], unit = "kPa";
        /// Reward per rad of tip-direction error, −w·|(u, v) − (u*, v*)|.
        angle_weight_per_rad: f64 = 1.0, range = [0.0, 1e6], unit = "1/rad";
        /// Reward per m of length error, −w·|L − L*|.
        length_weight_per_m: f64 = 10.0, range = [0.0, 1e6], unit = "1/m";
        /// Reward per g of air drawn from the supply in the step.
        air_weight_per_g: f64 = 0.0, range = [0.0, 1e6], unit = "1/g";
        /// Estimate: reward per kg of mass-estimate error, −w·|m̂ − m|.
        estimate_weight_per_kg: f64 = 1.0, range = [0.0, 1e6], unit = "1/kg";
        /// Estimate: upper bound of the mass estimate in the action.
        estimate_max_kg: f64 = 5.0, range = [0.01, 100.0], unit = "kg";
        /// BHA: convergence tube ε: converged when every chamber is within ε of its target (paper Fig. 4).
        tube_m: f64 = 0.0035, range = [1e-5, 0.1], unit = "m";
        /// ExtenSA: `info["is_success"]` needs the tip direction within this of the reference, |(u, v) − (u*, v*)|.
        success_angle_deg: f64 = 2.0, range = [0.0, 180.0], unit = "deg";
        /// ExtenSA: `info["is_success"]` needs the length within this of the reference.
        success_length_m: f64 = 0.005, range = [0.0, 1.0], unit = "m";
        /// ExtenSA Estimate: `info["is_success"]` also needs the mass estimate within this of the payload.
        success_mass_kg: f64 = 0.1, range = [0.0, 100.0], unit = "kg";
        /// BHA Reach: reward per step while not converged (rewards reaching quickly).
        time_weight: f64 = 0.1, range = [0.0, 1e6];
        /// BHA Compliant: reward per W of power the push delivers into the arm (yielding).
        interaction_weight_per_w: f64 = 1.0, range = [0.0, 1e6], unit = "1/W";
        /// BHA Compliant: reward per m of mean chamber-length drift from the posture at the last release.
        hold_weight_per_m: f64 = 10.0, range = [0.0, 1e6], unit = "1/m";
    }
}

crate::param_table! {
    /// Data collection for inverse equilibrium models (the BHA paper's protocol, §V-A): per
    /// segment a grid of pressures between 0 and each chamber's maximum, a wait at each point for
    /// the mechanical equilibrium, then the lengths are recorded; repeated in several traversal
    /// orders. All segments are driven through their grids at the same time.
    pub struct CollectParams {
        /// Run the collection instead of the program or task (`softpneu run`).
        enabled: bool = false;
        /// Grid points per chamber axis (5 → 5 × 5 × 5 = 125 per segment and trial).
        points_per_axis: usize = 5, range = [2, 20];
        /// Wait at each grid point before recording.
        wait_s: f64 = 20.0, range = [0.01, 1e4], unit = "s";
        /// Trials, each in its own traversal order: lexicographic, reversed, then random permutations.
        trials: usize = 5, range = [1, 100];
    }
}

impl ScenarioParams {
    /// Cross-field consistency. `file` maps a field path to the file that set it.
    pub fn check(&self, file: &dyn Fn(&str) -> String) -> Result<()> {
        let inconsistent = |fields: &[&str], message: String| {
            Error::Scenario(ScenarioError::Inconsistent {
                file: file(fields[0]),
                fields: fields.iter().map(|s| s.to_string()).collect(),
                message,
            })
        };
        let p_atm = self.atmosphere.pressure_kpa_abs;
        if self.vacuum.pressure_kpa <= -p_atm {
            return Err(inconsistent(
                &["vacuum.pressure_kpa", "atmosphere.pressure_kpa_abs"],
                format!("vacuum {} kPa gauge is at or below absolute zero ({} kPa gauge)", self.vacuum.pressure_kpa, -p_atm),
            ));
        }
        if self.vacuum.pressure_kpa >= 0.0 {
            return Err(inconsistent(
                &["vacuum.pressure_kpa"],
                format!("vacuum {} kPa gauge must be below atmosphere", self.vacuum.pressure_kpa),
            ));
        }
        if self.supply.pressure_kpa <= 0.0 {
            return Err(inconsistent(
                &["supply.pressure_kpa"],
                format!("supply {} kPa gauge must be above atmosphere", self.supply.pressure_kpa),
            ));
        }
        if self.valve.linear_ratio <= self.valve.outlet_critical_ratio {
            return Err(inconsistent(
                &["valve.linear_ratio", "valve.outlet_critical_ratio"],
                "linear_ratio must exceed outlet_critical_ratio".into(),
            ));
        }
        for (name, b, r) in [
            ("valve", self.valve.critical_ratio, self.valve.linear_ratio),
            ("proportional_valve", self.proportional_valve.critical_ratio, self.proportional_valve.linear_ratio),
        ] {
            if r <= b {
                let (fb, fr) = (format!("{name}.critical_ratio"), format!("{name}.linear_ratio"));
                return Err(inconsistent(&[&fr, &fb], format!("linear_ratio {r} must exceed critical_ratio {b}")));
            }
        }
        let period = 1.0 / self.valve.max_switching_hz;
        if self.valve.min_pulse_s >= 0.5 * period {
            return Err(inconsistent(
                &["valve.min_pulse_s", "valve.max_switching_hz"],
                format!("min pulse {} s must be under half the PWM period {} s", self.valve.min_pulse_s, period),
            ));
        }
        if self.controller.min_duty > self.controller.max_duty {
            return Err(inconsistent(&["controller.min_duty", "controller.max_duty"], "min_duty exceeds max_duty".into()));
        }
        let ratio = self.sim.control_period_s / self.sim.substep_s;
        if (ratio - ratio.round()).abs() > 1e-6 * ratio.max(1.0) || ratio.round() < 1.0 {
            return Err(inconsistent(
                &["sim.control_period_s", "sim.substep_s"],
                format!("control period {} s is not a whole number of substeps of {} s", self.sim.control_period_s, self.sim.substep_s),
            ));
        }
        if self.program.duration_s < self.sim.control_period_s {
            return Err(inconsistent(
                &["program.duration_s", "sim.control_period_s"],
                format!(
                    "a program of {} s is shorter than one control period of {} s (it runs whole control periods)",
                    self.program.duration_s, self.sim.control_period_s
                ),
            ));
        }
        let samples = self.pressure_sensor.delay_s * self.pressure_sensor.rate_hz;
        if samples > 4096.0 {
            return Err(inconsistent(
                &["pressure_sensor.delay_s", "pressure_sensor.rate_hz"],
                format!("delay × rate = {samples} samples exceeds the 4096-sample delay line"),
            ));
        }
        if self.valve_kind == ValveKind::Proportional {
            if self.controller.exhaust != Exhaust::Atmosphere {
                return Err(inconsistent(
                    &["controller.exhaust", "valve_kind"],
                    "proportional valves exhaust to atmosphere; set controller.exhaust = \"atmosphere\"".into(),
                ));
            }
            if self.controller.action_mode == ActionMode::Valve {
                return Err(inconsistent(
                    &["controller.action_mode", "valve_kind"],
                    "proportional valves take pressure setpoints, not PWM duties".into(),
                ));
            }
        }
        self.check_program(file)
    }

    /// The pneumatic chain's parameters, as the physics layer takes them.
    pub fn pneumatics(&self) -> PneumaticParams<'_> {
        PneumaticParams {
            atmosphere: &self.atmosphere,
            supply: &self.supply,
            vacuum: &self.vacuum,
            valve_kind: self.valve_kind,
            valve: &self.valve,
            proportional_valve: &self.proportional_valve,
            tube: &self.tube,
            chamber: &self.chamber,
            controller: &self.controller,
            pressure_sensor: &self.pressure_sensor,
            substep_s: self.sim.substep_s,
            control_period_s: self.sim.control_period_s,
        }
    }

    /// The gauge pressure range an action setpoint may take, kPa: [exhaust, supply].
    pub fn setpoint_range_kpa(&self) -> (f64, f64) {
        self.pneumatics().setpoint_range_kpa()
    }

    /// The setpoint range of chamber i, kPa gauge: [exhaust, min(supply, its max pressure)].
    pub fn setpoint_range_of(&self, i: usize) -> (f64, f64) {
        self.pneumatics().setpoint_range_of(i)
    }

    fn check_program(&self, file: &dyn Fn(&str) -> String) -> Result<()> {
        let n = self.chamber.count;
        if !self.chamber.max_pressure_kpa.is_empty() && self.chamber.max_pressure_kpa.len() != n {
            let f = "chamber.max_pressure_kpa";
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file(f),
                fields: vec![f.into(), "chamber.count".into()],
                message: format!("has {} values for {n} chambers", self.chamber.max_pressure_kpa.len()),
            }));
        }
        let leaks = &self.chamber.leak_per_chamber_dm3_s_bar;
        if !leaks.is_empty() && leaks.len() != n {
            let f = "chamber.leak_per_chamber_dm3_s_bar";
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file(f),
                fields: vec![f.into(), "chamber.count".into()],
                message: format!("has {} values for {n} chambers", leaks.len()),
            }));
        }
        // A chamber's maximum above the supply cannot be reached; it was capped silently.
        if let Some(i) = self.chamber.max_pressure_kpa.iter().position(|&m| m > self.supply.pressure_kpa) {
            let f = format!("chamber.max_pressure_kpa.{i}");
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file("chamber.max_pressure_kpa"),
                fields: vec![f, "supply.pressure_kpa".into()],
                message: format!(
                    "chamber {i}'s maximum {} kPa is above the supply's {} kPa, which no setpoint can exceed",
                    self.chamber.max_pressure_kpa[i], self.supply.pressure_kpa
                ),
            }));
        }
        let mut prev_t = 0.0;
        for (i, step) in self.program.steps.iter().enumerate() {
            let base = format!("program.steps.{i}");
            // Two steps at one time would leave only the later in force: times strictly increase.
            if i > 0 && step.t_s <= prev_t {
                let f = format!("{base}.t_s");
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: file(&f),
                    fields: vec![f],
                    message: format!("step times must increase ({} after {prev_t})", step.t_s),
                }));
            }
            prev_t = step.t_s;
            // A step's values for the other action mode would be ignored: refused by name.
            let (unused, mode) = match self.controller.action_mode {
                ActionMode::Pressure => ("duty", "pressure"),
                ActionMode::Valve => ("pressure_kpa", "valve"),
            };
            let given = if unused == "duty" { !step.duty.is_empty() } else { !step.pressure_kpa.is_empty() };
            if given {
                let f = format!("{base}.{unused}");
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: file(&f),
                    fields: vec![f, "controller.action_mode".into()],
                    message: format!(
                        "`{unused}` is not used with controller.action_mode = \"{mode}\" (pressure mode takes `pressure_kpa`, valve mode `duty`)"
                    ),
                }));
            }
            for (field, values, want) in [("pressure_kpa", &step.pressure_kpa, n), ("duty", &step.duty, 2 * n)] {
                let f = format!("{base}.{field}");
                // The field of the mode must hold 1 or `want` values (an empty list sets nothing).
                if (field != unused || !values.is_empty()) && values.len() != 1 && values.len() != want {
                    return Err(Error::Scenario(ScenarioError::Inconsistent {
                        file: file(&f),
                        fields: vec![f],
                        message: format!("has {} values; give 1 or {want}", values.len()),
                    }));
                }
            }
            for (j, &v) in step.pressure_kpa.iter().enumerate() {
                let (lo, hi) = self.setpoint_range_of(if step.pressure_kpa.len() == 1 { 0 } else { j });
                if v < lo || v > hi {
                    let f = format!("{base}.pressure_kpa.{j}");
                    return Err(Error::Scenario(ScenarioError::OutOfRange {
                        file: file(&f),
                        path: f,
                        value: v,
                        min: lo,
                        max: hi,
                        unit: "kPa".into(),
                    }));
                }
            }
        }
        Ok(())
    }
}
