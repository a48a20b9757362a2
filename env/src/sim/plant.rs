//! The derived plant: a scenario's parameters turned into the physics components' SI models
//! (the pneumatic chain and what its chambers drive). Built once per model, and once per
//! episode when the scenario randomises parameters; never part of the serialised state.

use crate::error::Result;
use crate::physics::mechanics::{ArmModel, Integrator, MAX_Q};
use crate::physics::pneumatics::chamber::GAMMA_AIR;
use crate::physics::pneumatics::tube::TubeModel;
use crate::physics::pneumatics::{Chambers, PneumaticModel, MAX_CHAMBERS};
use crate::physics::sensor::Sampler;
use crate::physics::{PhysicsError, Quantity};
use crate::scenario::{physics_error, Robot, ScenarioParams};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::sync::Arc;

/// The test bench: chamber i's swept volume V0 (1 + a (sin(ω t' + φ_i) − sin φ_i)), t' = t − t_start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BenchPlant {
    /// Swept volume at rest, m³.
    pub v0_m3: f64,
    /// Relative amplitude.
    pub amplitude: f64,
    /// Angular frequency, rad/s.
    pub omega: f64,
    /// Time the motion starts, s.
    pub start_s: f64,
}

impl BenchPlant {
    /// Chamber volumes and their rates at time `t`.
    #[inline]
    pub(crate) fn volumes(&self, t: f64, n: usize, v: &mut Chambers, dv: &mut Chambers) {
        let moving = t >= self.start_s && self.amplitude > 0.0;
        for i in 0..n {
            if moving {
                let s = self.omega * (t - self.start_s);
                let phase = TAU * i as f64 / n as f64;
                v[i] = self.v0_m3 * (1.0 + self.amplitude * ((s + phase).sin() - phase.sin()));
                dv[i] = self.v0_m3 * self.amplitude * self.omega * (s + phase).cos();
            } else {
                v[i] = self.v0_m3;
                dv[i] = 0.0;
            }
        }
    }
}

/// An arm plant: mechanics and its sensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmPlant {
    /// Mechanics.
    pub arm: ArmModel,
    /// IMU on u, v (rad).
    pub imu: Sampler,
    /// Wire sensor (m).
    pub wire: Sampler,
    /// Mount force sensor (N per axis).
    pub force: Sampler,
    /// Cable potentiometer per chamber (m).
    pub cable: Sampler,
    /// e^{−h/τ} of the creep branches over one mechanics step.
    pub creep_decay: [f64; 2],
    /// How the mechanics are integrated.
    pub integrator: Integrator,
    /// Substeps (of the pneumatics) per mechanics step: 1 under Heun, which steps both together.
    pub mech_substeps: u32,
}

/// What the chambers are attached to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Body {
    /// Rigid vessels with pistons.
    Bench(BenchPlant),
    /// An arm.
    Arm(Box<ArmPlant>),
}

/// The derived plant: everything `step` needs, in SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plant {
    /// The pneumatic chain (shared, like the arm's body, by plants built from equal values).
    pub pneu: Arc<PneumaticModel>,
    /// What the chambers drive.
    pub body: Body,
    /// Physics substep, s.
    pub substep_s: f64,
    /// Substeps per control period.
    pub substeps_per_control: u32,
}

/// The largest ω h of the chamber–line resonance a linearly implicit mechanics step may meet
/// at its free length (see `check_chamber_resonance`).
pub const MAX_CHAMBER_RESONANCE_OMEGA_H: f64 = 1.5;

/// Refuses a linearly implicit mechanics step too long for the fastest mode that moves a
/// chamber's pressure under a segmented line: the chamber's gas against the line's last
/// element, a Helmholtz resonator of the element's inertance dx/A and the chamber's
/// compliance V/(γ R T), ω = √((A/dx) γ R T / V). The mechanics take each chamber's pressure
/// as linear over their step and the pneumatics then follow the step's volumes: a staggered
/// coupling, stable for that mode only while ω h < 2 (the Störmer–Verlet bound for an
/// oscillator). ω is taken at the chambers' free length, and ω h ≤ 1.5 keeps ω h < 2 down to a
/// chamber compressed to (1.5/2)² = 56 % of that volume. Measured on the BHA with a 50 mm ×
/// 50 m segmented tube against the Heun mechanics (chamber lengths over a 20 s reach): ω h =
/// 1.95 agreed to 0.02 mm, 2.76 was 116 mm off, 3.9 went NaN at 9.3 s.
fn check_chamber_resonance(pm: &PneumaticModel, a: &ArmPlant, h: f64) -> std::result::Result<(), PhysicsError> {
    if a.integrator != Integrator::Rosenbrock || pm.tube_model != TubeModel::Segmented {
        return Ok(());
    }
    let arm = &a.arm;
    let (mut v, mut dv) = ([0.0; MAX_CHAMBERS], [0.0; MAX_CHAMBERS]);
    arm.volumes(&arm.rest_q(), &[0.0; MAX_Q], &mut v, &mut dv);
    let v_smallest = v[..pm.n].iter().fold(f64::INFINITY, |m, &x| m.min(x)).max(0.0) + pm.v_dead_m3;
    let line = &pm.line;
    let omega = (line.area_m2 / line.dx_m * GAMMA_AIR * line.rt / v_smallest).sqrt();
    if omega * h > MAX_CHAMBER_RESONANCE_OMEGA_H {
        return Err(PhysicsError::inconsistent(
            &[
                Quantity::MechanicsSubstep,
                Quantity::TubeInnerDiameter,
                Quantity::TubeLength,
                Quantity::TubeSegments,
                Quantity::DeadVolume,
                Quantity::MechanicsIntegrator,
            ],
            format!(
                "a chamber's gas rings against its line's last segment at ω = {omega:.0} rad/s, too fast for a {h} s mechanics step (needs ω h ≤ {MAX_CHAMBER_RESONANCE_OMEGA_H}: a mechanics step ≤ {:.2e} s, or the explicit Heun mechanics)",
                MAX_CHAMBER_RESONANCE_OMEGA_H / omega
            ),
        ));
    }
    Ok(())
}

impl Plant {
    /// Derives a plant from (possibly sampled) scenario parameters.
    pub fn new(p: &ScenarioParams, file: &dyn Fn(&str) -> String) -> Result<Self> {
        let (body, v_min) = match p.scenario.robot {
            Robot::Bench => {
                let b = BenchPlant {
                    v0_m3: p.bench.volume_ml * 1e-6,
                    amplitude: p.bench.volume_amplitude,
                    omega: TAU * p.bench.volume_frequency_hz,
                    start_s: p.bench.motion_start_s,
                };
                (Body::Bench(b), b.v0_m3 * (1.0 - 2.0 * b.amplitude).max(0.0))
            }
            Robot::Extensa | Robot::Bha => {
                let integrator = p.sim.mechanics;
                let (h, mech_substeps) = match integrator {
                    Integrator::Heun => (p.sim.substep_s, 1),
                    Integrator::Rosenbrock => (p.sim.mechanics_step_s(), p.sim.mechanics_substeps()),
                };
                let arm = ArmModel::new(&p.arm, &p.payload, &p.tip_force, &p.hand, p.chamber.count, h, integrator)
                    .map_err(|e| physics_error(e, file))?;
                let v_min = arm.min_chamber_volume();
                let creep_decay = [(-h / arm.creep_tau[0]).exp(), (-h / arm.creep_tau[1]).exp()];
                let plant = ArmPlant {
                    arm,
                    imu: Sampler::imu(&p.imu),
                    wire: Sampler::wire(&p.wire_sensor),
                    force: Sampler::force(&p.force_sensor),
                    cable: Sampler::cable(&p.cable_sensor),
                    creep_decay,
                    integrator,
                    mech_substeps,
                };
                (Body::Arm(Box::new(plant)), v_min)
            }
        };
        let pneu = Arc::new(PneumaticModel::new(&p.pneumatics(), v_min).map_err(|e| physics_error(e, file))?);
        if let Body::Arm(a) = &body {
            check_chamber_resonance(&pneu, a, p.sim.mechanics_step_s()).map_err(|e| physics_error(e, file))?;
        }
        Ok(Self { pneu, body, substep_s: p.sim.substep_s, substeps_per_control: (p.sim.control_period_s / p.sim.substep_s).round() as u32 })
    }

    /// Takes `nominal`'s pneumatic chain and arm body where they equal this plant's, so that the
    /// plant of an episode that drew only a schedule (payload events, hand moves) holds no copy
    /// of either: a batch of such envs keeps one.
    pub fn share_with(&mut self, nominal: &Plant) {
        if !Arc::ptr_eq(&self.pneu, &nominal.pneu) && self.pneu == nominal.pneu {
            self.pneu = Arc::clone(&nominal.pneu);
        }
        if let (Body::Arm(a), Some(b)) = (&mut self.body, nominal.arm()) {
            a.arm.share_body(&b.arm);
        }
    }

    /// The arm, if the plant has one.
    pub fn arm(&self) -> Option<&ArmPlant> {
        match &self.body {
            Body::Arm(a) => Some(a),
            Body::Bench(_) => None,
        }
    }
}
