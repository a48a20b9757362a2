//! The BHA tasks (Reach, Compliant): reachable chamber-length targets, convergence in the
//! paper's tube ε, the length and time rewards, and the interaction power of a push.

use super::{Info, TaskKind, TaskParams, TaskState};
use crate::physics::mechanics::MAX_SECTIONS;
use crate::physics::pneumatics::MAX_CHAMBERS;
use crate::sim::{ArmOutput, Model, State, StepOutput};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A Reach target: random pressures (uniform in each chamber's range) and the chamber lengths
/// of the arm's static equilibrium under them, so every target is reachable.
pub fn draw_length_target(model: &Model, sim: &State, rng: &mut ChaCha8Rng) -> [f64; MAX_CHAMBERS] {
    let p = &model.scenario.params;
    let plant = model.plant_of(sim);
    let mut out = [0.0; MAX_CHAMBERS];
    let (Some(ap), Some(ast)) = (plant.arm(), sim.arm.as_ref()) else { return out };
    let n = model.chambers();
    let mut gauge = [0.0; MAX_CHAMBERS];
    for (i, g) in gauge.iter_mut().enumerate().take(n) {
        let (lo, hi) = p.setpoint_range_of(i);
        *g = (lo + (hi - lo) * rng.random::<f64>()) * 1e3;
    }
    let q = ap.arm.equilibrium(&ast.q, &gauge[..n], ast.payload_kg, &[[0.0; 3]; MAX_SECTIONS]);
    ap.arm.chamber_lengths(&q, &mut out);
    out
}

/// Convergence (every chamber within ε of its target), success and the rewards: Reach −w_length·mean
/// error and −w_time while not converged; Compliant the push's power F·ẋ into the arm while
/// pushed, else −w_hold·mean drift from the posture at the last release.
pub fn rewards(t: &TaskParams, model: &Model, sim: &State, task: &TaskState, out: &StepOutput, a: &ArmOutput, info: &mut Info) {
    let n = out.n;
    let target = &task.target_lengths;
    let (mut sum, mut worst) = (0.0, 0.0_f64);
    for i in 0..n {
        let e = (a.chamber_length_m[i] - target[i]).abs();
        sum += e;
        worst = worst.max(e);
    }
    let mean = sum / n as f64;
    info.converged = worst < t.tube_m;
    match t.kind {
        TaskKind::Compliant => {
            // Power the push delivers into the arm: F · ẋ at each pushed section end.
            let plant = model.plant_of(sim);
            let (Some(ap), Some(ast)) = (plant.arm(), sim.arm.as_ref()) else { return };
            let ends = ap.arm.section_ends(&ast.q);
            let forces = ap.arm.external_forces(out.time_s, &ast.q, &ast.qd, &ast.hand);
            let dt = model.control_period_s();
            let mut power = 0.0;
            for e in 0..ap.arm.s {
                for k in 0..3 {
                    power += forces[e][k] * (ends[e][k] - task.last_ends[e][k]) / dt;
                }
            }
            if info.push_force_n > 0.0 {
                info.push_power_w = power;
                info.reward_interaction = t.interaction_weight_per_w * power;
            } else {
                info.reward_hold = -t.hold_weight_per_m * mean;
                info.is_success = info.converged;
            }
        }
        _ => {
            info.reward_length = -t.length_weight_per_m * mean;
            info.is_success = info.converged;
            if !info.converged {
                info.reward_time = -t.time_weight;
            }
        }
    }
}
