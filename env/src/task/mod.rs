//! Layer 6, the tasks: action and observation spaces, the observation layout, references,
//! rewards with each term in [`Info`], and what a task keeps per episode. The common frame is
//! here; what differs per robot family lives in [`extensa`] and [`bha`], chosen once when the
//! [`Task`] is built.

pub mod bha;
pub mod extensa;
mod layout;

pub use crate::scenario::{ObsScale, TaskKind, TaskParams};
pub use crate::sim::space::{ActionUnits, BoxSpace, MAX_ACTION_LEN};
pub use layout::{ObsBlock, ObsFamily, ObsLayout};

use crate::error::{Error, Result, ScenarioError};
use crate::physics::mechanics::MAX_SECTIONS;
use crate::physics::pneumatics::MAX_CHAMBERS;
use crate::scenario::Robot;
use crate::sim::{Model, State, StepOutput};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Ground truth and reward terms of one step, under fixed fields (no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Info {
    /// Simulated time, s.
    pub time_s: f64,
    /// True bending angle, deg.
    pub alpha_deg: f64,
    /// True bending direction, deg.
    pub beta_deg: f64,
    /// True centreline length, m.
    pub length_m: f64,
    /// Number of chambers.
    pub n_chambers: usize,
    /// True chamber gauge pressures, kPa (first `n_chambers` entries).
    pub pressure_kpa: [f64; MAX_CHAMBERS],
    /// Attached payload, kg.
    pub payload_kg: f64,
    /// Magnitude of the payload's force on its mount, N.
    pub tip_force_n: f64,
    /// The hook point the payload hangs from, base frame (z down along the hanging arm), m.
    pub hook_position_m: [f64; 3],
    /// The payload's centre of mass, base frame (the hook point when nothing hangs), m.
    pub payload_position_m: [f64; 3],
    /// Magnitude of the external forces on the arm (force pulses and the hand), N.
    pub push_force_n: f64,
    /// Magnitude of the hand's force on the arm (zero when no hand move acts), N.
    pub hand_force_n: f64,
    /// Work the hand has done on the arm since reset, J: Σ F · Δx over the control periods
    /// (the hand's force at the period's end, the gripped point's displacement over it);
    /// positive when the arm gives way to the hand, negative when it pushes the hand back.
    pub hand_work_j: f64,
    /// Reference bending angle, deg.
    pub target_alpha_deg: f64,
    /// Reference direction, deg.
    pub target_beta_deg: f64,
    /// Reference length, m.
    pub target_length_m: f64,
    /// Reward term: −w_angle · direction error.
    pub reward_angle: f64,
    /// Reward term: −w_length · length error.
    pub reward_length: f64,
    /// Reward term: −w_air · air drawn this step.
    pub reward_air: f64,
    /// Reward term: −w_estimate · mass-estimate error (Estimate).
    pub reward_estimate: f64,
    /// The mass estimate given in the action (Estimate), kg.
    pub mass_estimate_kg: f64,
    /// Air drawn from the supply since reset, g.
    pub air_used_g: f64,
    /// Valve openings since reset, all valves.
    pub valve_switches: u64,
    /// True chamber lengths, m (first `n_chambers` entries).
    pub chamber_length_m: [f64; MAX_CHAMBERS],
    /// Target chamber lengths (BHA), m.
    pub target_chamber_length_m: [f64; MAX_CHAMBERS],
    /// Whether every chamber is within the tube ε of its target (BHA Reach).
    pub converged: bool,
    /// Reward term: −w_time while not converged (BHA Reach).
    pub reward_time: f64,
    /// Reward term: +w · power of the push into the arm (BHA Compliant).
    pub reward_interaction: f64,
    /// Power the external push delivers into the arm, W: Σ F · ẋ over the pushed section ends,
    /// ẋ by finite difference over the control period (BHA Compliant; 0 elsewhere and between
    /// pushes). The ground truth behind `reward_interaction`, whatever its weight.
    pub push_power_w: f64,
    /// Reward term: −w · mean drift from the held posture (BHA Compliant).
    pub reward_hold: f64,
    /// Whether the task's success criterion holds at this step (gymnasium's `is_success`; an
    /// episode's success is its last step's). ExtenSA: the tip direction within
    /// `task.success_angle_deg` and the length within `task.success_length_m` of the reference,
    /// and for Estimate the mass estimate within `task.success_mass_kg` of the payload. BHA
    /// Reach: converged (every chamber within `task.tube_m` of its target). BHA Compliant: no
    /// hand acting and every chamber within `task.tube_m` of the posture to hold.
    pub is_success: bool,
}

/// The task's per-episode state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskState {
    /// Source of episode seeds and task draws (targets); continues across resets.
    pub episode_rng: ChaCha8Rng,
    /// Reach: this episode's target (α, β, L).
    pub target: (f64, f64, f64),
    /// Steps taken this episode.
    pub steps: u64,
    /// Air drawn at the previous step, kg.
    pub last_supplied_kg: f64,
    /// BHA: target chamber lengths (Reach) or the posture to hold (Compliant), m.
    pub target_lengths: [f64; MAX_CHAMBERS],
    /// Section-end positions at the previous step (for the push power), m.
    pub last_ends: [[f64; 3]; MAX_SECTIONS],
    /// Whether a push was active at the previous step.
    pub pushing: bool,
    /// Work the hand has done on the arm since reset, J.
    pub hand_work_j: f64,
}

impl TaskState {
    /// A fresh episode's task state.
    pub fn new(episode_rng: ChaCha8Rng, target: (f64, f64, f64)) -> Self {
        Self {
            episode_rng,
            target,
            steps: 0,
            last_supplied_kg: 0.0,
            target_lengths: [0.0; MAX_CHAMBERS],
            last_ends: [[0.0; 3]; MAX_SECTIONS],
            pushing: false,
            hand_work_j: 0.0,
        }
    }
}

/// The (centre, half-width) of each observation entry under [`ObsScale::Normalized`], in the
/// order of [`Task::observation_space`]: each maps a physical range to [−1, 1].
/// - Pressures: the chamber's setpoint range [exhaust, min(supply, max pressure)], kPa gauge.
/// - Lengths (ExtenSA wire and target length, BHA cables and target lengths): the bellows' hard
///   limits [`arm.min_length_m`, `arm.max_length_m`].
/// - ExtenSA angles (u, v and their targets): ±`task.reach_alpha_max_deg` (1 rad when that is 0).
pub(crate) fn observation_affine(model: &Model, params: &TaskParams, family: ObsFamily) -> Vec<(f64, f64)> {
    let arm = &model.scenario.params.arm;
    let length = (0.5 * (arm.min_length_m + arm.max_length_m), 0.5 * (arm.max_length_m - arm.min_length_m));
    let a_max = params.reach_alpha_max_deg.to_radians();
    let angle = (0.0, if a_max > 0.0 { a_max } else { 1.0 });
    let n = model.chambers();
    let mut out = Vec::with_capacity(3 * n + 6);
    match family {
        ObsFamily::Bha => out.extend(std::iter::repeat_n(length, n)),
        ObsFamily::Extensa => out.extend([angle, angle, length]),
        _ => {}
    }
    for i in 0..n {
        let (lo, hi) = model.scenario.params.setpoint_range_of(i);
        out.push((0.5 * (lo + hi), 0.5 * (hi - lo)));
    }
    match family {
        ObsFamily::Bha => out.extend(std::iter::repeat_n(length, n)),
        ObsFamily::Extensa => out.extend([angle, angle, length]),
        _ => {}
    }
    out
}

/// Options of a reset (gymnasium's `options`): override what the episode would draw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ResetOptions {
    /// ExtenSA: the target (α, β in rad, L in m) instead of the task's (Reach: instead of the draw).
    pub target: Option<(f64, f64, f64)>,
    /// BHA: target chamber lengths, m (one per chamber).
    pub target_lengths: Option<Vec<f64>>,
    /// The payload at reset, kg, instead of the scenario's (later payload events still apply).
    pub payload_kg: Option<f64>,
}

/// A task bound to a model: its parameters, its robot family and its observation layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The task's parameters (the scenario's `[task]`).
    pub params: TaskParams,
    /// Where each quantity sits in the observation.
    pub layout: ObsLayout,
    /// Per observation entry (centre, half-width) in physical units when the task returns
    /// normalised observations (`task.observation = "normalized"`); empty for raw ones.
    affine: Vec<(f64, f64)>,
}

impl Task {
    /// The task of `model`'s scenario; an error when the task is not defined for its robot.
    pub fn new(model: &Model) -> Result<Self> {
        let params = model.scenario.params.task.clone();
        let robot = model.scenario.params.scenario.robot;
        let bha = robot == Robot::Bha;
        let allowed = match params.kind {
            TaskKind::None => true,
            TaskKind::Reach => model.plant.arm().is_some(),
            TaskKind::Compliant => bha,
            _ => model.plant.arm().is_some() && !bha,
        };
        if !allowed {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: model.scenario.file_of("task.kind"),
                fields: vec!["task.kind".into(), "scenario.robot".into()],
                message: format!("task \"{}\" is not defined for robot \"{}\"", params.kind.as_str(), robot.as_str()),
            }));
        }
        if params.reach_length_min_m > params.reach_length_max_m {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: model.scenario.file_of("task.reach_length_min_m"),
                fields: vec!["task.reach_length_min_m".into(), "task.reach_length_max_m".into()],
                message: "reach_length_min_m exceeds reach_length_max_m".into(),
            }));
        }
        let layout = ObsLayout::of(model);
        let affine = match params.observation {
            ObsScale::Raw => Vec::new(),
            ObsScale::Normalized => observation_affine(model, &params, layout.family),
        };
        if params.kind == TaskKind::Reach && layout.family == ObsFamily::Extensa && !extensa::reach_range_has_targets(model, &params) {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: model.scenario.file_of("task.reach_length_min_m"),
                fields: [
                    "task.reach_length_min_m",
                    "task.reach_length_max_m",
                    "task.reach_alpha_max_deg",
                    "task.reach_margin_kpa",
                    "paper_model.stiffness_n_m",
                    "paper_model.area_cm2",
                    "paper_model.radius_m",
                    "paper_model.free_length_m",
                ]
                .map(String::from)
                .to_vec(),
                message: "fewer than 10 % of the Reach range's targets are reachable: the paper model's (Eq. 5) pressures for \
                          them leave the setpoint range less the margin. Widen the range or lower the margin, or check the paper \
                          model: its stiffness, area, radius and free length decide those pressures"
                    .into(),
            }));
        }
        Ok(Self { params, layout, affine })
    }

    /// The affine map of normalised observations: per entry (centre c, half-width h) in physical
    /// units, the env returning (x − c)/h; empty when the task returns raw observations.
    pub fn observation_affine(&self) -> &[(f64, f64)] {
        &self.affine
    }

    /// The action space: the model's (pressure setpoints in kPa gauge, or valve duties) plus a
    /// mass estimate (kg) for Estimate tasks.
    pub fn action_space(&self, model: &Model) -> BoxSpace {
        let mut s = model.action_space().clone();
        if self.params.kind == TaskKind::Estimate {
            s.push("mass_estimate", 0.0, self.params.estimate_max_kg, "kg");
        }
        s
    }

    /// The observation space, in the order of [`ObsLayout`] (float32 in Python).
    /// - ExtenSA: IMU u = α cos β and v = α sin β (rad), wire length L (m), the six pressure
    ///   sensors (kPa gauge), and the current reference u*, v* (rad), L* (m).
    /// - BHA: the nine cable-potentiometer lengths (m), the nine valve pressure sensors (kPa
    ///   gauge), and the nine target lengths (m).
    /// - The bench: its pressure sensors only.
    pub fn observation_space(&self, model: &Model) -> BoxSpace {
        let mut s = BoxSpace::default();
        let n = model.chambers();
        let (_, hi) = model.scenario.params.setpoint_range_kpa();
        for (block, _) in self.layout.blocks() {
            match block {
                ObsBlock::Pose => {
                    s.push("imu_u", -PI, PI, "rad");
                    s.push("imu_v", -PI, PI, "rad");
                    s.push("wire_length", 0.0, 5.0, "m");
                }
                ObsBlock::TargetPose => {
                    s.push("target_u", -PI, PI, "rad");
                    s.push("target_v", -PI, PI, "rad");
                    s.push("target_length", 0.0, 5.0, "m");
                }
                ObsBlock::Pressures => (0..n).for_each(|i| s.push(format!("pressure_{i}"), -150.0, hi + 150.0, "kPa")),
                ObsBlock::Lengths => (0..n).for_each(|i| s.push(format!("cable_length_{i}"), 0.0, 5.0, "m")),
                ObsBlock::TargetLengths => (0..n).for_each(|i| s.push(format!("target_length_{i}"), 0.0, 5.0, "m")),
            }
        }
        if !self.affine.is_empty() {
            for (i, &(c, h)) in self.affine.iter().enumerate() {
                s.low[i] = (s.low[i] - c) / h;
                s.high[i] = (s.high[i] - c) / h;
                s.units[i] = "1".into();
            }
        }
        s
    }

    /// The task state of a new episode on `sim` (already reset): the target drawn from
    /// `episode_rng` (Reach) or the task's, overridden by `options`.
    pub fn start(&self, model: &Model, sim: &State, mut episode_rng: ChaCha8Rng, options: &ResetOptions) -> TaskState {
        let p = &self.params;
        let target = match (p.kind, self.layout.family) {
            (TaskKind::Reach, ObsFamily::Extensa) => extensa::draw_reach_target(model, p, &mut episode_rng),
            _ => (p.target_alpha_deg.to_radians(), p.target_beta_deg.to_radians(), p.target_length_m),
        };
        let target = options.target.unwrap_or(target);
        let mut task = TaskState::new(episode_rng, target);
        if let (Some(ap), Some(ast)) = (model.plant_of(sim).arm(), sim.arm.as_ref()) {
            task.last_ends = ap.arm.section_ends(&ast.q);
            ap.arm.chamber_lengths(&ast.q, &mut task.target_lengths);
            // Compliant draws its first posture to hold as Reach draws a target: held at the
            // relaxed rest pose (the paper's Fig. 8), the zero action would be the ideal
            // compliant controller, yielding freely and springing back to where it was.
            if self.layout.family == ObsFamily::Bha && matches!(p.kind, TaskKind::Reach | TaskKind::Compliant) {
                task.target_lengths = bha::draw_length_target(model, sim, &mut task.episode_rng);
            }
            if let Some(t) = &options.target_lengths {
                task.target_lengths[..t.len()].copy_from_slice(t);
            }
        }
        task
    }

    /// The reference (α*, β*, L*) at time t (ExtenSA tasks).
    pub fn reference(&self, task: &TaskState, t: f64) -> (f64, f64, f64) {
        extensa::reference(&self.params, task.target, t)
    }

    /// Writes the observation of `out` in the layout's order.
    pub fn write_obs(&self, task: &TaskState, out: &StepOutput, obs: &mut [f32]) {
        let n = out.n;
        let lay = self.layout;
        let p0 = lay.pressures();
        for i in 0..n {
            obs[p0 + i] = out.pressure_meas_kpa[i] as f32;
        }
        let Some(a) = out.arm else { return };
        if let (Some(l0), Some(t0)) = (lay.lengths(), lay.target_lengths()) {
            for i in 0..n {
                obs[l0 + i] = a.cable_meas_m[i] as f32;
                obs[t0 + i] = task.target_lengths[i] as f32;
            }
        }
        if let (Some(k), Some(r)) = (lay.pose(), lay.target_pose()) {
            obs[k] = (a.imu_alpha_rad * a.imu_beta_rad.cos()) as f32;
            obs[k + 1] = (a.imu_alpha_rad * a.imu_beta_rad.sin()) as f32;
            obs[k + 2] = a.wire_length_m as f32;
            let (ra, rb, rl) = self.reference(task, out.time_s);
            obs[r] = (ra * rb.cos()) as f32;
            obs[r + 1] = (ra * rb.sin()) as f32;
            obs[r + 2] = rl as f32;
        }
        for (x, &(c, h)) in obs.iter_mut().zip(&self.affine) {
            *x = ((*x as f64 - c) / h) as f32;
        }
    }

    /// Writes the ground truth and the reward terms of `out` into `info`.
    pub fn write_info(&self, model: &Model, sim: &State, task: &TaskState, out: &StepOutput, info: &mut Info, mass_estimate: f64) {
        let (ra, rb, rl) = self.reference(task, out.time_s);
        *info = Info {
            time_s: out.time_s,
            n_chambers: out.n,
            pressure_kpa: out.pressure_kpa,
            target_alpha_deg: ra.to_degrees(),
            target_beta_deg: rb.to_degrees(),
            target_length_m: rl,
            mass_estimate_kg: mass_estimate,
            air_used_g: out.supplied_kg * 1e3,
            valve_switches: sim.pneu.valves.iter().map(|v| v.switches).sum(),
            target_chamber_length_m: task.target_lengths,
            ..Info::default()
        };
        let Some(a) = out.arm else { return };
        let norm = |f: [f64; 3]| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        info.alpha_deg = a.alpha_rad.to_degrees();
        info.beta_deg = a.beta_rad.to_degrees();
        info.length_m = a.length_m;
        info.payload_kg = a.payload_kg;
        info.tip_force_n = norm(a.mount_force_n);
        info.hook_position_m = a.hook_m;
        info.payload_position_m = a.payload_m;
        info.push_force_n = norm(a.push_force_n);
        info.hand_force_n = norm(a.hand_force_n);
        info.hand_work_j = task.hand_work_j;
        if info.hand_force_n > 0.0 {
            let plant = model.plant_of(sim);
            if let (Some(ap), Some(ast)) = (plant.arm(), sim.arm.as_ref()) {
                // The gripped point is the active move's section end.
                if let Some(m) = ap.arm.hand.active(out.time_s, &ast.hand) {
                    let x = ap.arm.section_ends(&ast.q)[m.end];
                    let last = task.last_ends[m.end];
                    info.hand_work_j += (0..3).map(|k| a.hand_force_n[k] * (x[k] - last[k])).sum::<f64>();
                }
            }
        }
        info.chamber_length_m = a.chamber_length_m;
        let t = &self.params;
        if t.kind == TaskKind::None {
            return;
        }
        let air_g = (out.supplied_kg - task.last_supplied_kg) * 1e3;
        info.reward_air = -t.air_weight_per_g * air_g;
        match self.layout.family {
            ObsFamily::Bha => bha::rewards(t, model, sim, task, out, &a, info),
            _ => extensa::rewards(t, (ra, rb, rl), &a, mass_estimate, info),
        }
    }

    /// Updates the task state after a step: section ends for the push power, and for the BHA
    /// Compliant task, the posture a released push left becomes the one to hold.
    pub fn after_step(&self, model: &Model, sim: &State, task: &mut TaskState, info: &Info) {
        task.last_supplied_kg = sim.pneu.gas.supplied_kg;
        task.hand_work_j = info.hand_work_j;
        let plant = model.plant_of(sim);
        if let (Some(ap), Some(ast)) = (plant.arm(), sim.arm.as_ref()) {
            task.last_ends = ap.arm.section_ends(&ast.q);
            let pushing = info.push_force_n > 0.0;
            if self.params.kind == TaskKind::Compliant && task.pushing && !pushing {
                // Released: the posture the push left is the one to hold.
                ap.arm.chamber_lengths(&ast.q, &mut task.target_lengths);
            }
            task.pushing = pushing;
        }
    }
}

/// The reward: the sum of the info's reward terms.
pub fn reward_of(info: &Info) -> f64 {
    info.reward_angle
        + info.reward_length
        + info.reward_air
        + info.reward_estimate
        + info.reward_time
        + info.reward_interaction
        + info.reward_hold
}
