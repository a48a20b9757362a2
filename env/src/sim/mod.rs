//! Layer 5, the simulator: an immutable [`Model`], a complete [`State`], and [`step`], the one
//! physics entry point. The scenario is read only when the model is built (and, for randomised
//! fields, when an episode's plant is derived from its drawn values).

mod integrate;
pub mod pack;
pub mod plant;
pub mod space;

pub use plant::{ArmPlant, BenchPlant, Body, Plant};

use crate::error::{ActionError, ArgumentError, Error, Result, StateError};
use crate::physics::mechanics::kinematics::V3;
use crate::physics::mechanics::ArmState;
use crate::physics::pneumatics::controller::ActionMode;
use crate::physics::pneumatics::{Chambers, PneumaticState, MAX_CHAMBERS};
use crate::physics::sensor::SamplerState;
use crate::scenario::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
pub use space::{ActionUnits, BoxSpace};
use std::sync::{Arc, OnceLock};

/// The heaviest payload a scenario can hang, kg (the range of `payload.mass_kg` and of its
/// events' masses).
pub const MAX_PAYLOAD_KG: f64 = 20.0;

/// The per-env random stream for (seed, env index): ChaCha8 keyed by the seed, with the env
/// index as its stream number, so streams never overlap and never depend on batch layout.
pub fn env_rng(seed: u64, env_index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(env_index);
    rng
}

/// Names the field a user changed when a consistency check of the plant fails.
///
/// The checks (a stiff or undamped mode for the substep, a chamber that relaxes too fast, an arm
/// too heavy for its bellows) know which *kinds* of field they depend on, not which one the user
/// moved: a check that lists `sim.substep_s` first is wrong when the substep is the robot's own
/// and a plate mass was divided by 100. So each numeric field that differs from the robot's
/// shipped base scenario (`extensa.toml`, `bha.toml`; the defaults for the bench) is put back to
/// the base value alone, and the plant rebuilt: the fields whose restoration alone removes the
/// failure are named first, with their values, and the error's file is theirs. Runs only on the
/// failure path (one plant build per changed field).
fn blame(e: Error, scenario: &Scenario) -> Error {
    use crate::error::ScenarioError;
    use crate::params::TomlField;
    let Error::Scenario(ScenarioError::Inconsistent { file, fields, message }) = e else { return e };
    let base = match scenario.params.scenario.robot {
        crate::scenario::Robot::Extensa => Scenario::builtin("extensa", &[]).map(|s| s.params).ok(),
        crate::scenario::Robot::Bha => Scenario::builtin("bha", &[]).map(|s| s.params).ok(),
        crate::scenario::Robot::Bench => Some(crate::scenario::ScenarioParams::default()),
    };
    let Some(base) = base else { return Error::Scenario(ScenarioError::Inconsistent { file, fields, message }) };
    let mut changed = Vec::new();
    numeric_differences(&scenario.params.write(), &base.write(), "", &mut changed);
    let mut culprits = Vec::new();
    for (path, value, was) in changed {
        let mut trial = scenario.params.clone();
        let segs: Vec<&str> = path.split('.').collect();
        let Some(slot) = trial.f64_at(&segs) else { continue };
        *slot = was;
        if Plant::new(&trial, &|p: &str| scenario.file_of(p)).is_ok() {
            culprits.push((path, value, was));
        }
    }
    if culprits.is_empty() {
        return Error::Scenario(ScenarioError::Inconsistent { file, fields, message });
    }
    let named = culprits.iter().map(|(p, v, w)| format!("{p} = {v} (the robot's value: {w})")).collect::<Vec<_>>().join(", ");
    let mut order: Vec<String> = culprits.iter().map(|(p, ..)| p.clone()).collect();
    order.extend(fields.into_iter().filter(|f| !culprits.iter().any(|(p, ..)| p == f)));
    Error::Scenario(ScenarioError::Inconsistent {
        file: scenario.file_of(&order[0]),
        fields: order,
        message: format!("{message}; changed from the robot's base scenario, and alone enough to cause it: {named}"),
    })
}

/// The floating-point leaves (and float array entries) of `a` that differ from `b`:
/// (dotted path, value in `a`, value in `b`).
fn numeric_differences(a: &toml::Value, b: &toml::Value, path: &str, out: &mut Vec<(String, f64, f64)>) {
    use toml::Value;
    let join = |k: &str| if path.is_empty() { k.to_string() } else { format!("{path}.{k}") };
    match (a, b) {
        (Value::Table(ta), Value::Table(tb)) => {
            for (k, va) in ta {
                if let Some(vb) = tb.get(k) {
                    numeric_differences(va, vb, &join(k), out);
                }
            }
        }
        (Value::Array(xa), Value::Array(xb)) if xa.len() == xb.len() => {
            for (i, (va, vb)) in xa.iter().zip(xb).enumerate() {
                numeric_differences(va, vb, &join(&i.to_string()), out);
            }
        }
        (Value::Float(x), Value::Float(y)) if x != y => out.push((path.to_string(), *x, *y)),
        _ => {}
    }
}

/// Immutable model: the validated scenario and the plant derived from its nominal values.
/// Shared (`Arc`) by any number of [`State`]s.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The scenario it was built from.
    pub scenario: Scenario,
    /// The nominal plant (used by every state whose scenario has no randomised fields).
    pub plant: Plant,
    /// The action space, from the scenario's setpoint ranges or the valves' duties.
    actions: BoxSpace,
}

/// The base frame's axes, in the names of the force sensor's columns (`force_meas_x_n`, …).
pub const FORCE_AXES: [&str; 3] = ["x", "y", "z"];

/// An action for one control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action<'a> {
    /// Pressure setpoints, gauge kPa, one per chamber (action_mode = "pressure").
    Pressure(&'a [f64]),
    /// PWM duties in [0, 1]: inlet then outlet valve of each chamber (action_mode = "valve").
    Valve(&'a [f64]),
}

/// The complete dynamic state: enough for a bit-identical replay (RNG, valve timers, delay
/// lines, controller references, the arm's internal material variables and, when the scenario
/// randomises parameters, the values this episode drew). Quantities derived from it (the
/// episode's plant) are a cache, rebuilt at reset or restore and never serialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Substeps taken since reset.
    pub substep: u64,
    /// This env's random stream.
    pub rng: ChaCha8Rng,
    /// Pneumatic state.
    pub pneu: PneumaticState,
    /// Arm state (arm plants).
    pub arm: Option<ArmState>,
    /// Arm sensors: IMU u, IMU v, wire, force x, y, z, then one cable potentiometer per chamber.
    pub arm_sensors: Box<[SamplerState]>,
    /// The values this episode drew for the scenario's randomised fields, in the order of
    /// [`Scenario::randomized`] (empty when nothing is randomised).
    pub sampled: Box<[f64]>,
    /// Derived from the fields above and the model; rebuilt on demand after a restore.
    #[serde(skip)]
    derived: Derived,
}

/// What a state's plain data and its model determine: the episode's plant (randomised
/// scenarios). Not state: equal
/// states have equal caches, so it takes no part in comparisons and is never serialised.
#[derive(Clone, Default)]
struct Derived {
    /// The episode's plant, derived from `State::sampled`.
    plant: OnceLock<Arc<Plant>>,
    /// Whether [`Model::restore`] has run on this state.
    ready: bool,
}

impl PartialEq for Derived {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Derived {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.plant.get().is_some() { "Derived { plant, .. }" } else { "Derived { .. }" })
    }
}

/// Ground truth and readings of an arm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmOutput {
    /// True bending angle, rad.
    pub alpha_rad: f64,
    /// True bending direction, rad.
    pub beta_rad: f64,
    /// True centreline length, m.
    pub length_m: f64,
    /// True tip position in the base frame (z down), m.
    pub tip_m: V3,
    /// Attached payload, kg.
    pub payload_kg: f64,
    /// The hook point, base frame, m.
    pub hook_m: V3,
    /// The payload's centre of mass, base frame (the hook when nothing hangs), m.
    pub payload_m: V3,
    /// True force of the payload on its mount (base frame), N.
    pub mount_force_n: V3,
    /// The external forces on the arm summed over the section ends (pulses and the hand), base frame, N.
    pub push_force_n: V3,
    /// The hand's force on the arm (zero when no move acts), base frame, N.
    pub hand_force_n: V3,
    /// IMU bending angle, rad.
    pub imu_alpha_rad: f64,
    /// IMU bending direction, rad.
    pub imu_beta_rad: f64,
    /// Wire-sensor length, m.
    pub wire_length_m: f64,
    /// Force-sensor reading (base frame, axes [`FORCE_AXES`]), N.
    pub force_meas_n: V3,
    /// True chamber lengths, m.
    pub chamber_length_m: Chambers,
    /// Cable-potentiometer readings, m.
    pub cable_meas_m: Chambers,
}

/// What one control period produced: observation and ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Simulated time at the end of the period, s.
    pub time_s: f64,
    /// Number of chambers (entries beyond are zero).
    pub n: usize,
    /// Pressure sensor readings, gauge kPa (the observation).
    pub pressure_meas_kpa: Chambers,
    /// True chamber pressures, gauge kPa.
    pub pressure_kpa: Chambers,
    /// True chamber air masses, kg.
    pub mass_kg: Chambers,
    /// Air drawn from the supply since reset, kg.
    pub supplied_kg: f64,
    /// Air vented by outlet valves since reset, kg.
    pub exhausted_kg: f64,
    /// Arm ground truth and readings (arm plants).
    pub arm: Option<ArmOutput>,
}

impl State {
    /// Bytes this state owns on the heap, its derived cache included (the episode plant of a
    /// randomised scenario is shared with nothing else and counted by the caller that made it).
    /// For up-front memory estimates; `env/tests/alloc.rs` checks it against a counting allocator.
    pub fn heap_bytes(&self) -> usize {
        self.pneu.heap_bytes()
            + self.arm.as_ref().map_or(0, ArmState::heap_bytes)
            + std::mem::size_of_val(&*self.arm_sensors)
            + self.arm_sensors.iter().map(SamplerState::heap_bytes).sum::<usize>()
            + std::mem::size_of_val(&*self.sampled)
    }
}

impl Model {
    /// Builds and validates a model.
    pub fn new(scenario: Scenario) -> Result<Self> {
        let plant = Plant::new(&scenario.params, &|p: &str| scenario.file_of(p)).map_err(|e| blame(e, &scenario))?;
        let actions = action_space_of(&scenario, &plant);
        Ok(Self { scenario, plant, actions })
    }

    /// Number of chambers.
    pub fn chambers(&self) -> usize {
        self.plant.pneu.n
    }

    /// Control period, s.
    pub fn control_period_s(&self) -> f64 {
        self.plant.substep_s * self.plant.substeps_per_control as f64
    }

    /// The action interface.
    pub fn action_mode(&self) -> ActionMode {
        self.plant.pneu.action_mode
    }

    /// The action space: a pressure setpoint per chamber (kPa gauge, within its setpoint range)
    /// or an inlet and an outlet duty per chamber (0..=1), by the action mode.
    pub fn action_space(&self) -> &BoxSpace {
        &self.actions
    }

    /// A fresh state for `seed` and `env_index`: randomised fields sampled from the env's
    /// stream; chambers at their initial pressure, valves shut, the arm at rest in static
    /// equilibrium under those pressures with its creep relaxed.
    pub fn reset(&self, seed: u64, env_index: u64) -> Result<State> {
        self.reset_with_payload(seed, env_index, None)
    }

    /// [`Model::reset`] with the arm's payload at reset overridden (the arm then starts in
    /// equilibrium under it; later payload events still apply).
    pub fn reset_with_payload(&self, seed: u64, env_index: u64, payload_kg: Option<f64>) -> Result<State> {
        self.reset_inner(seed, env_index, payload_kg, None)
    }

    /// [`Model::reset`] with chamber i held at `gauge_kpa[i]` (kPa gauge, within its setpoint
    /// range) instead of the initial pressure: the arm at rest in static equilibrium under
    /// those pressures with its creep relaxed, the controller regulating to them. What an
    /// experimenter has after holding pressures until the arm stopped moving.
    pub fn reset_held(&self, seed: u64, env_index: u64, gauge_kpa: &[f64]) -> Result<State> {
        let n = self.chambers();
        let function = "Model::reset_held";
        if gauge_kpa.len() != n {
            return Err(Error::Argument(ArgumentError::invalid(
                function,
                "gauge_kpa",
                format!("needs one pressure per chamber ({n}), got {}", gauge_kpa.len()),
            )));
        }
        for (i, g) in gauge_kpa.iter().enumerate() {
            let (lo, hi) = self.scenario.params.setpoint_range_of(i);
            if !(lo..=hi).contains(g) {
                return Err(Error::Argument(ArgumentError::invalid(
                    function,
                    "gauge_kpa",
                    format!("chamber {i}'s {g} kPa is outside its setpoint range [{lo}, {hi}] kPa"),
                )));
            }
        }
        let mut abs = [0.0; MAX_CHAMBERS];
        let p_atm = self.plant.pneu.p_atm;
        for (a, g) in abs.iter_mut().zip(gauge_kpa) {
            *a = p_atm + g * 1e3;
        }
        self.reset_inner(seed, env_index, None, Some(&abs))
    }

    /// The reset, chambers at `held_pa` (absolute, Pa) or at the initial pressure.
    fn reset_inner(&self, seed: u64, env_index: u64, payload_kg: Option<f64>, held_pa: Option<&Chambers>) -> Result<State> {
        let mut rng = env_rng(seed, env_index);
        let sampled = self.scenario.draw(&mut rng);
        let derived = Derived::default();
        let episode = if sampled.is_empty() { None } else { Some(self.episode_plant(&sampled)?) };
        let plant = episode.as_deref().unwrap_or(&self.plant);
        let pm = &plant.pneu;
        let (mut v, mut dv) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
        let (arm, arm_sensors) = match &plant.body {
            Body::Bench(b) => {
                b.volumes(0.0, pm.n, &mut v, &mut dv);
                (None, Vec::new())
            }
            Body::Arm(ap) => {
                let mut gauge = [pm.p_initial - pm.p_atm; MAX_CHAMBERS];
                if let Some(p) = held_pa {
                    for (g, p) in gauge.iter_mut().zip(p) {
                        *g = p - pm.p_atm;
                    }
                }
                let st = ap.arm.init_state(&gauge[..pm.n], payload_kg);
                ap.arm.volumes(&st.q, &st.qd, &mut v, &mut dv);
                let pose = ap.arm.pose(&st);
                let mut sensors = vec![
                    ap.imu.init(pose.alpha * pose.beta.cos()),
                    ap.imu.init(pose.alpha * pose.beta.sin()),
                    ap.wire.init(pose.length),
                    ap.force.init(pose.mount_force[0]),
                    ap.force.init(pose.mount_force[1]),
                    ap.force.init(pose.mount_force[2]),
                ];
                let mut lengths = [0.0; MAX_CHAMBERS];
                ap.arm.chamber_lengths(&st.q, &mut lengths);
                sensors.extend(lengths[..pm.n].iter().map(|l| ap.cable.init(*l)));
                (Some(st), sensors)
            }
        };
        let pneu = match held_pa {
            Some(p) => pm.init_state_at(&v, p),
            None => pm.init_state(&v),
        };
        if let Some(e) = episode {
            // Set on a fresh cell: cannot already hold a value.
            let _ = derived.plant.set(e);
        }
        let (arm_sensors, sampled) = (arm_sensors.into_boxed_slice(), sampled.into_boxed_slice());
        let mut state = State { substep: 0, rng, pneu, arm, arm_sensors, sampled, derived };
        self.restore(&mut state)?;
        Ok(state)
    }

    /// The plant of an episode that drew `sampled` for the randomised fields.
    fn episode_plant(&self, sampled: &[f64]) -> Result<Arc<Plant>> {
        let params = self.scenario.apply(sampled)?;
        let mut plant = Plant::new(&params, &|p: &str| self.scenario.file_of(p))?;
        plant.share_with(&self.plant);
        Ok(Arc::new(plant))
    }

    /// Rebuilds what a state's plain data determines (the episode's plant) after it was
    /// deserialised or edited, and checks that the state fits this model.
    /// [`step`] calls it when the cache is empty, so a restored state steps without it; call it
    /// to have a foreign or tampered state refused at once.
    pub fn restore(&self, state: &mut State) -> Result<()> {
        if state.sampled.len() != self.scenario.randomized.len() {
            return Err(Error::State(StateError::Mismatch {
                reason: format!(
                    "state drew {} randomised values, the scenario randomises {} fields",
                    state.sampled.len(),
                    self.scenario.randomized.len()
                ),
            }));
        }
        if !state.sampled.is_empty() && state.derived.plant.get().is_none() {
            let plant = self.episode_plant(&state.sampled)?;
            let _ = state.derived.plant.set(plant);
        }
        let plant = state.derived.plant.get().map_or(&self.plant, |p| &**p);
        plant.pneu.check_state(&state.pneu)?;
        // A deserialised state may carry values no step could have produced (a negative
        // absolute pressure, a huge coordinate): refused here rather than diverging later.
        integrate::check_substep(&state.pneu.gas, state.arm.as_ref(), plant.pneu.n, state.substep, plant.substep_s)
            .map_err(|e| Error::State(StateError::Corrupt { reason: e.to_string() }))?;
        let t = state.substep as f64 * plant.substep_s;
        let corrupt = |reason: String| Error::State(StateError::Corrupt { reason });
        plant.pneu.check_clock(&state.pneu, t).map_err(corrupt)?;
        // The references are setpoints an action set: within the chambers' setpoint ranges, as
        // `validate_action` holds them (a tolerance for the kPa → Pa conversion).
        let params = &self.scenario.params;
        for i in 0..plant.pneu.n {
            let (lo, hi) = params.setpoint_range_of(i);
            let slack = 1e-9 * lo.abs().max(hi.abs()).max(1.0);
            for (name, v) in [("p_ref", state.pneu.p_ref[i]), ("p_ref_prev", state.pneu.p_ref_prev[i])] {
                let kpa = v / 1e3;
                if !(kpa >= lo - slack && kpa <= hi + slack) {
                    return Err(corrupt(format!("{name} of chamber {i} is {kpa} kPa, outside its setpoint range {lo}..={hi} kPa")));
                }
            }
        }
        match (&plant.body, &state.arm) {
            (Body::Arm(ap), Some(st)) => {
                if state.arm_sensors.len() != 6 + plant.pneu.n || !st.fits(&ap.arm) {
                    return Err(Error::State(StateError::Mismatch { reason: "arm state made for another arm".into() }));
                }
                // Within what a scenario may hang (`payload.mass_kg`'s range, which its events
                // share): no reset or event leaves a state outside it.
                if !(0.0..=MAX_PAYLOAD_KG).contains(&st.payload_kg) {
                    return Err(corrupt(format!("the payload is {} kg, outside 0..={MAX_PAYLOAD_KG} kg", st.payload_kg)));
                }
                let samplers =
                    [&ap.imu, &ap.imu, &ap.wire, &ap.force, &ap.force, &ap.force].into_iter().chain(std::iter::repeat(&ap.cable));
                for (sampler, s) in samplers.zip(state.arm_sensors.iter()) {
                    sampler.check(s, t).map_err(corrupt)?;
                }
            }
            (Body::Bench(_), None) => {}
            _ => return Err(Error::State(StateError::Mismatch { reason: "state made for another robot".into() })),
        }
        state.derived.ready = true;
        Ok(())
    }

    /// The plant a state runs on (its episode's, or the nominal one).
    pub fn plant_of<'a>(&'a self, state: &'a State) -> &'a Plant {
        if state.sampled.is_empty() {
            return &self.plant;
        }
        match state.derived.plant.get() {
            Some(p) => p,
            // A restored state whose cache is not yet rebuilt: derive it now (the values were
            // valid when drawn; `restore` reports a tampered set, stepping refuses it).
            None => match self.episode_plant(&state.sampled) {
                Ok(p) => state.derived.plant.get_or_init(|| p),
                Err(_) => &self.plant,
            },
        }
    }

    /// The observation and ground truth of a state, without stepping.
    pub fn observe(&self, state: &State) -> StepOutput {
        let plant = self.plant_of(state);
        let pm = &plant.pneu;
        let t = state.substep as f64 * plant.substep_s;
        let mut out = StepOutput {
            time_s: t,
            n: pm.n,
            pressure_meas_kpa: [0.0; MAX_CHAMBERS],
            pressure_kpa: [0.0; MAX_CHAMBERS],
            mass_kg: [0.0; MAX_CHAMBERS],
            supplied_kg: state.pneu.gas.supplied_kg,
            exhausted_kg: state.pneu.gas.exhausted_kg,
            arm: None,
        };
        pm.readings(&state.pneu, t, &mut out.pressure_meas_kpa);
        for i in 0..pm.n {
            out.pressure_meas_kpa[i] *= 1e-3;
            out.pressure_kpa[i] = (state.pneu.gas.p[i] - pm.p_atm) * 1e-3;
            out.mass_kg[i] = state.pneu.gas.m[i];
        }
        if let (Some(ap), Some(st)) = (plant.arm(), state.arm.as_ref()) {
            let pose = ap.arm.pose(st);
            let s = &state.arm_sensors;
            let (u, v) = (ap.imu.read(&s[0], t), ap.imu.read(&s[1], t));
            let mut chamber_length_m = [0.0; MAX_CHAMBERS];
            let mut cable_meas_m = [0.0; MAX_CHAMBERS];
            ap.arm.chamber_lengths(&st.q, &mut chamber_length_m);
            for i in 0..pm.n {
                cable_meas_m[i] = ap.cable.read(&s[6 + i], t);
            }
            let ends = ap.arm.external_forces(t, &st.q, &st.qd, &st.hand);
            let hand_force_n = ap.arm.hand_force_at(t, &st.q, &st.qd, &st.hand);
            let mut push = [0.0; 3];
            for f in &ends {
                for k in 0..3 {
                    push[k] += f[k];
                }
            }
            out.arm = Some(ArmOutput {
                alpha_rad: pose.alpha,
                beta_rad: pose.beta,
                length_m: pose.length,
                tip_m: pose.tip,
                payload_kg: st.payload_kg,
                hook_m: pose.hook,
                payload_m: pose.payload,
                mount_force_n: pose.mount_force,
                push_force_n: push,
                hand_force_n,
                imu_alpha_rad: (u * u + v * v).sqrt(),
                imu_beta_rad: v.atan2(u),
                wire_length_m: ap.wire.read(&s[2], t),
                force_meas_n: [ap.force.read(&s[3], t), ap.force.read(&s[4], t), ap.force.read(&s[5], t)],
                chamber_length_m,
                cable_meas_m,
            });
        }
        out
    }

    /// Checks an action against the action space: its interface (setpoints or duties), shape,
    /// finiteness, bounds ([`BoxSpace::check_action`]).
    pub fn validate_action(&self, action: &Action) -> Result<()> {
        let (values, mode) = match action {
            Action::Pressure(v) => (v, ActionMode::Pressure),
            Action::Valve(v) => (v, ActionMode::Valve),
        };
        if mode != self.action_mode() {
            return Err(Error::Action(ActionError::Shape {
                expected: self.actions.len(),
                got: values.len(),
                layout: format!(
                    "this model takes {} actions ({}), not {}",
                    self.action_mode().as_str(),
                    self.actions.names.join(", "),
                    mode.as_str()
                ),
            }));
        }
        Ok(self.actions.check_action(values, ActionUnits::Physical)?)
    }
}

/// The action space of a model of `scenario` with `plant`.
fn action_space_of(scenario: &Scenario, plant: &Plant) -> BoxSpace {
    let mut s = BoxSpace::default();
    let n = plant.pneu.n;
    match plant.pneu.action_mode {
        ActionMode::Pressure => {
            for i in 0..n {
                let (lo, hi) = scenario.params.setpoint_range_of(i);
                s.push(format!("pressure_setpoint_{i}"), lo, hi, "kPa");
            }
        }
        ActionMode::Valve => {
            for k in 0..2 * n {
                s.push(format!("{}_duty_{}", if k % 2 == 0 { "inlet" } else { "outlet" }, k / 2), 0.0, 1.0, "");
            }
        }
    }
    s
}

/// Advances `state` by one control period under `action`. The action is validated first; an
/// invalid action returns an error and leaves the state untouched. Allocates nothing.
pub fn step(model: &Model, state: &mut State, action: &Action) -> Result<StepOutput> {
    model.validate_action(action)?;
    advance(model, state, action)?;
    Ok(model.observe(state))
}

/// [`step`] without building the output (for batched stepping that reads the state itself).
pub fn advance(model: &Model, state: &mut State, action: &Action) -> Result<()> {
    if !state.derived.ready {
        model.restore(state)?;
    }
    let plant = state.derived.plant.get().cloned();
    integrate::step_plant(plant.as_deref().unwrap_or(&model.plant), state, action)
}
