//! Arm mechanics: a chain of constant-curvature sections driven by bellows, with generalised
//! forces from virtual work (pressure, nonlinear springs, creep, hysteresis, damping, gravity,
//! payload, external tip force) and a lumped mass matrix.
//!
//! Coordinates: q = (l_s, u_s, v_s) per section s (see [`kinematics`]). Segment (s, i), the part
//! of bellows i inside section s, has length λ = l_s − R (u_s cos θ_i + v_s sin θ_i) and tension
//! F = F_el(λ − λ0) + c λ̇ + Σ_b k_b (λ − ξ_b) + Σ_j clamp(k_j (λ − z_j), ±f_j) − P A.
//! Its virtual work gives Q_q = −F ∂λ/∂q; gravity and the tip force enter through the exact
//! kinematics. The base frame's z axis points down along the hanging arm, so gravity is +g e_z.
//!
//! Inertia ([`inertia`]): the kinetic energy of lumped point masses (bellows at the section
//! ends, plates as rings of three points with the disc's inertia tensor) and of the payload,
//! a spherical pendulum hung from a hook on the end plate; M(z) and the velocity-product terms
//! follow the pose at every stage of every substep.

pub mod bellows;
pub mod hand;
pub mod implicit;
pub mod inertia;
pub mod kinematics;

use crate::error::ScenarioError;
use crate::error::{Error, Result};
use bellows::{creep_update, slip_force, slip_project, SpringLaw};
use inertia::{Accel, Coords, Hook, LoadState, PointMass, MAX_POINTS, MAX_Z};
use kinematics::{dot, mul, mv, tip_angles, vm, SectionKin, I3, M3, V3};
use nalgebra::SMatrix;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Most sections in a chain.
pub const MAX_SECTIONS: usize = 4;
/// Most bellows per section.
pub const MAX_BELLOWS: usize = 6;
/// Most generalised coordinates.
pub const MAX_Q: usize = 3 * MAX_SECTIONS;

type Mq = SMatrix<f64, MAX_Q, MAX_Q>;

crate::param_enum! {
    /// How the mechanics are integrated (issue 18).
    pub enum Integrator {
        /// Heun (explicit trapezoidal) on the coupled gas–arm state at the physics substep: the
        /// reference. Its step is pinned by the stiffest mode (the hard limits on the light plates).
        Heun = "heun",
        /// A linearly implicit two-stage Rosenbrock (W-)method, ROS2 (Verwer et al. 1999, SIAM J.
        /// Sci. Comput. 20(4):1456), at `sim.mechanics_substep_s`, with the bellows' analytic
        /// tangent stiffness and damping and the chambers' gas spring in its matrix; the
        /// pneumatics keep their substep, driven by the mechanics' cubic Hermite dense output.
        Rosenbrock = "rosenbrock",
    }
}

crate::param_enum! {
    /// Whether a chamber's bellows runs through every section or belongs to one.
    pub enum ChamberSpan {
        /// One bellows per chamber through all sections (ExtenSA: 6 chambers).
        AllSections = "all_sections",
        /// Each section has its own chambers (BHA: 3 × 3).
        OwnSection = "own_section",
    }
}

crate::param_enum! {
    /// Which way the arm points: gravity along the base frame's z axis or against it.
    pub enum Mount {
        /// Hanging from its base (ExtenSA): gravity along +z, stretching the arm.
        Hanging = "hanging",
        /// Standing on its base (BHA): gravity along −z, compressing the arm.
        Upright = "upright",
    }
}

crate::param_table! {
    /// The arm's structure and bellows material (defaults: the ExtenSA).
    pub struct ArmParams {
        /// Constant-curvature sections in the chain (ExtenSA: 3, between its constraint plates).
        sections: usize = 3, range = [1, 4];
        /// Bellows per section, equally spaced at θ_i = 2π i / n.
        bellows_per_section: usize = 6, range = [3, 6];
        /// Whether each chamber's bellows spans all sections or one.
        chamber_span: ChamberSpan = ChamberSpan::AllSections;
        /// Whether the arm hangs or stands.
        mount: Mount = Mount::Hanging;
        /// Distance from the arm's axis to each bellows' axis.
        radius_m: f64 = 0.07, range = [0.005, 0.5], unit = "m";
        /// Per-section radius overriding radius_m (one per section; empty: all radius_m).
        radius_per_section_m: Vec<f64> = Vec::new(), range = [0.005, 0.5], unit = "m";
        /// Per-section factor on the effective area (a tapering trunk; empty: all 1).
        area_scale_per_section: Vec<f64> = Vec::new(), range = [0.05, 20.0];
        /// Free (unpressurised, unloaded) length of a bellows, whole length.
        free_length_m: f64 = 0.40, range = [0.02, 3.0], unit = "m";
        /// Effective area A of a bellows: pressure force P·A, volume change A·dλ.
        effective_area_cm2: f64 = 16.6, range = [0.1, 500.0], unit = "cm²";
        /// Relaxed stiffness of a whole bellows in compression.
        stiffness_compression_n_m: f64 = 540.0, range = [1.0, 1e6], unit = "N/m";
        /// Relaxed stiffness of a whole bellows well into extension (stiffer than in compression).
        stiffness_extension_n_m: f64 = 5000.0, range = [1.0, 1e6], unit = "N/m";
        /// Extension beyond the free length (whole bellows) at which the stiffening starts.
        stiffening_onset_m: f64 = 0.04, range = [0.0, 1.0], unit = "m";
        /// Extension over which the stiffness goes from the compression to the extension value.
        stiffening_width_m: f64 = 0.04, range = [1e-4, 0.5], unit = "m";
        /// Hard limit: length of a fully collapsed bellows (whole length).
        min_length_m: f64 = 0.10, range = [0.0, 3.0], unit = "m";
        /// Hard limit: length of a fully stretched bellows (whole length).
        max_length_m: f64 = 0.55, range = [0.02, 5.0], unit = "m";
        /// Extra stiffness of a whole bellows beyond either hard limit.
        limit_stiffness_n_m: f64 = 3000.0, range = [0.0, 1e7], unit = "N/m";
        /// Length over which a hard limit engages.
        limit_width_m: f64 = 0.005, range = [1e-4, 0.1], unit = "m";
        /// Viscous damping of a whole bellows (not identified: the floor the stiff hard-limit modes need under the explicit step).
        damping_n_s_m: f64 = 1.1, range = [0.0, 1e5], unit = "N·s/m";
        /// Loss factor η of the bellows' elastomer at the arm's first mode, carried by a Maxwell branch tuned to that mode (0: none).
        loss_factor: f64 = 0.1, range = [0.0, 0.9];
        /// Creep: stiffness of the fast Maxwell branch (whole bellows).
        creep_fast_stiffness_n_m: f64 = 60.0, range = [0.0, 1e6], unit = "N/m";
        /// Creep: relaxation time of the fast Maxwell branch.
        creep_fast_time_s: f64 = 1.5, range = [0.001, 1e4], unit = "s";
        /// Creep: stiffness of the slow Maxwell branch (whole bellows).
        creep_slow_stiffness_n_m: f64 = 40.0, range = [0.0, 1e6], unit = "N/m";
        /// Creep: relaxation time of the slow Maxwell branch.
        creep_slow_time_s: f64 = 15.0, range = [0.001, 1e5], unit = "s";
        /// Hysteresis: stiffness of each of the two Maxwell-slip elements (whole bellows).
        slip_stiffness_n_m: f64 = 250.0, range = [0.0, 1e6], unit = "N/m";
        /// Hysteresis: slip force of the first element.
        slip_force_small_n: f64 = 0.7, range = [0.0, 1e4], unit = "N";
        /// Hysteresis: slip force of the second element.
        slip_force_large_n: f64 = 2.0, range = [0.0, 1e4], unit = "N";
        /// Material drift: largest relative softening that use accumulates (0 disables drift).
        drift_softening: f64 = 0.0, range = [0.0, 0.5];
        /// Material drift: segment travel (Σ|dλ|) over which the softening approaches its maximum.
        drift_travel_m: f64 = 20.0, range = [0.001, 1e6], unit = "m";
        /// Material drift: time constant of the recovery at rest.
        drift_recovery_s: f64 = 3600.0, range = [1.0, 1e8], unit = "s";
        /// Manufacturing spread: relative standard deviation of each bellows' stiffness.
        spread_stiffness: f64 = 0.06, range = [0.0, 0.5];
        /// Manufacturing spread: relative standard deviation of each bellows' effective area.
        spread_area: f64 = 0.03, range = [0.0, 0.3];
        /// Manufacturing spread: standard deviation of each bellows' free length.
        spread_length_m: f64 = 0.004, range = [0.0, 0.1], unit = "m";
        /// Seed of this particular robot's manufacturing spread (fixed per model, not per episode).
        spread_seed: u64 = 7;
        /// Mass of the end plate (with IMU and force-sensor mount).
        tip_plate_mass_kg: f64 = 0.25, range = [0.001, 100.0], unit = "kg";
        /// Mass of each intermediate constraint plate.
        constraint_plate_mass_kg: f64 = 0.03, range = [0.001, 100.0], unit = "kg";
        /// Mass of one whole bellows, lumped equally at the section ends it spans.
        bellows_mass_kg: f64 = 0.06, range = [0.0, 100.0], unit = "kg";
        /// Radius of the plates (their rotational inertia is that of a thin disc).
        plate_radius_m: f64 = 0.1, range = [0.001, 2.0], unit = "m";
        /// Gravitational acceleration along the hanging arm.
        gravity_m_s2: f64 = 9.80665, range = [0.0, 30.0], unit = "m/s²";
    }
}

crate::param_table! {
    /// A change of the attached payload.
    pub struct PayloadEvent {
        /// Time of the change.
        t_s: f64 = 0.0, range = [0.0, 1e7], unit = "s";
        /// Total payload mass from then on.
        mass_kg: f64 = 0.0, range = [0.0, 20.0], unit = "kg";
    }
}

crate::param_table! {
    /// The payload: a weight hung by a rod (cable) from a hook below the end plate's force
    /// sensor, swinging as a spherical pendulum; a hand lowers it onto the hook or lifts it off.
    pub struct PayloadParams {
        /// Payload at reset (hanging at rest).
        mass_kg: f64 = 0.0, range = [0.0, 20.0], unit = "kg";
        /// Distance of the hook below the end plate's centre along the tip axis (force sensor and hook).
        offset_m: f64 = 0.08, range = [0.0, 1.0], unit = "m";
        /// Length from the hook to the payload's centre of mass (cable and hanger), hanging plumb.
        cable_length_m: f64 = 0.05, range = [0.005, 2.0], unit = "m";
        /// Damping ratio of the payload's small swing (friction at the hook).
        swing_damping_ratio: f64 = 0.02, range = [0.0, 2.0];
        /// Time the hand takes to hand a payload change over to the hook (0: at once).
        attach_s: f64 = 0.5, range = [0.0, 60.0], unit = "s";
        /// Changes during the episode, in time order (times and masses may be randomised).
        events: Vec<PayloadEvent> = Vec::new();
    }
}

crate::param_table! {
    /// A force pulse at a section end: a half-sine F(t) = F sin(π (t − t0)/d), or, with a ramp
    /// time r > 0, a push that is held — raised-cosine ramps of r up and down around a plateau
    /// at F (as a hand pushes the arm to a posture, holds it there, and lets go).
    pub struct TipPulse {
        /// Start of the pulse.
        t_s: f64 = 0.0, range = [0.0, 1e7], unit = "s";
        /// Duration of the pulse.
        duration_s: f64 = 1.0, range = [1e-3, 1e5], unit = "s";
        /// Ramp time of a held push (0: a half-sine pulse); at most half the duration.
        ramp_s: f64 = 0.0, range = [0.0, 5e4], unit = "s";
        /// Peak force in the base frame (x, y lateral; z along the arm's base axis).
        force_n: Vec<f64> = vec![0.0, 0.0, 0.0], range = [-1000.0, 1000.0], unit = "N";
        /// Section whose end is pushed (1 = the first from the base; 0 = the last, the tip).
        section: usize = 0, range = [0, 4];
    }
}

crate::param_table! {
    /// External forces on the end plate.
    pub struct TipForceParams {
        /// Force pulses.
        pulses: Vec<TipPulse> = Vec::new();
    }
}

/// One bellows segment's derived laws (section-scaled).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Elastic law.
    pub law: SpringLaw,
    /// Free length, m.
    pub l0: f64,
    /// Effective area, m².
    pub area: f64,
    /// Damping, N·s/m.
    pub damping: f64,
    /// Creep branch stiffnesses, N/m.
    pub creep_k: [f64; 2],
    /// Stiffness of the loss branch (the Maxwell branch tuned to the first mode), N/m.
    pub loss_k: f64,
    /// Slip element stiffness, N/m.
    pub slip_k: f64,
    /// Slip forces, N.
    pub slip_f: [f64; 2],
    /// Slip half-widths f/k of the two elements (precomputed for the per-substep update), m.
    pub slip_d: [f64; 2],
    /// Chamber that pressurises this segment.
    pub chamber: usize,
}

/// The derived arm model: its structure and materials ([`ArmBody`], shared behind an `Arc` by
/// the episodes of a scenario that randomises only the schedule below, so that a batch of such
/// envs holds one body) and the schedule of what is done to it: payloads, pulses, the hand.
/// The body's fields read through [`ArmModel`] (`Deref`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmModel {
    /// Structure and materials.
    pub body: Arc<ArmBody>,
    /// Payload at reset, kg.
    pub payload0: f64,
    /// Payload changes (t, mass).
    pub payload_events: Vec<(f64, f64)>,
    /// Force pulses (t0, duration, ramp time (0: half-sine), peak force, section end index).
    pub pulses: Vec<(f64, f64, f64, V3, usize)>,
    /// The hand that moves the arm (no moves: none).
    pub hand: hand::Hand,
}

/// The arm's structure and materials: everything of [`ArmModel`] but its schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmBody {
    /// Sections.
    pub s: usize,
    /// Bellows per section.
    pub nb: usize,
    /// Generalised coordinates, 3 s.
    pub nq: usize,
    /// Chambers.
    pub n_chambers: usize,
    /// Bellows radius per section, m.
    pub radius: [f64; MAX_SECTIONS],
    /// cos θ_i.
    pub cos_t: [f64; MAX_BELLOWS],
    /// sin θ_i.
    pub sin_t: [f64; MAX_BELLOWS],
    /// Segments [section][bellows].
    pub seg: [[Segment; MAX_BELLOWS]; MAX_SECTIONS],
    /// Mass lumped at the end of each section (without payload), kg.
    pub m_end: [f64; MAX_SECTIONS],
    /// The lumped point masses: per section end, the centre then the plate's three ring points.
    pub points: [PointMass; MAX_POINTS],
    /// The hook and rod of the payload.
    pub hook: Hook,
    /// Each end's plate inertia about its centre, end frame (from its ring points), kg·m².
    pub plate_inertia: [M3; MAX_SECTIONS],
    /// Gravity, m/s².
    pub g: f64,
    /// Creep relaxation times, s.
    pub creep_tau: [f64; 2],
    /// Relaxation time of the loss branch, 1/ω_1 (s; infinite without one).
    pub loss_tau: f64,
    /// Largest drift softening.
    pub drift_max: f64,
    /// Drift travel scale, m (per segment, section-scaled).
    pub drift_travel: f64,
    /// Drift recovery time, s.
    pub drift_recovery: f64,
}

impl std::ops::Deref for ArmModel {
    type Target = ArmBody;
    #[inline(always)]
    fn deref(&self) -> &ArmBody {
        &self.body
    }
}

impl std::ops::DerefMut for ArmModel {
    /// Copies the body first if another model shares it (only construction writes to it).
    fn deref_mut(&mut self) -> &mut ArmBody {
        Arc::make_mut(&mut self.body)
    }
}

impl ArmModel {
    /// This model with `other`'s body when the two bodies are equal, so that models built from
    /// the same structure share one.
    pub fn share_body(&mut self, other: &ArmModel) {
        if !Arc::ptr_eq(&self.body, &other.body) && self.body == other.body {
            self.body = Arc::clone(&other.body);
        }
    }
}

/// The arm's dynamic state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmState {
    /// Generalised coordinates.
    pub q: [f64; MAX_Q],
    /// Generalised velocities.
    pub qd: [f64; MAX_Q],
    /// Creep branch internal lengths, `[section][bellows][branch]` flattened.
    pub creep: Box<[f64]>,
    /// Loss branch internal lengths, `[section][bellows]` flattened.
    pub loss: Box<[f64]>,
    /// Slip element anchors, `[section][bellows][element]` flattened.
    pub slip: Box<[f64]>,
    /// Material drift (softening fraction) per segment, `[section][bellows]` flattened.
    pub drift: Box<[f64]>,
    /// Attached payload, kg.
    pub payload_kg: f64,
    /// Payload events applied so far.
    pub events_done: usize,
    /// The hand's grip (where it took hold, how many moves have begun).
    pub hand: hand::HandState,
    /// What hangs on the hook: the body, the hand-over in progress, the swing.
    pub load: LoadState,
    /// Each chamber's pressure rate from its flows (at fixed volume) at the end of the last
    /// substep, Pa/s: the linearly implicit step's first-order pressure model (zero under Heun).
    #[serde(default)]
    pub chamber_rate_pa_s: [f64; MAX_SECTIONS * MAX_BELLOWS],
}

impl ArmState {
    /// Bytes this state owns on the heap (for up-front memory estimates).
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.creep)
            + std::mem::size_of_val(&*self.loss)
            + std::mem::size_of_val(&*self.slip)
            + std::mem::size_of_val(&*self.drift)
    }
}

impl ArmState {
    /// Whether this state has the shape of `arm`'s (internal-variable counts).
    pub fn fits(&self, arm: &ArmModel) -> bool {
        let n_int = arm.s * arm.nb * 2;
        self.creep.len() == n_int && self.slip.len() == n_int && self.drift.len() == arm.s * arm.nb && self.loss.len() == arm.s * arm.nb
    }
}

/// What the mechanics report at a state: ground truth for `info` and the sensors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmPose {
    /// Tip bending angle, rad.
    pub alpha: f64,
    /// Tip bending direction, rad.
    pub beta: f64,
    /// Centreline length Σ l_s, m.
    pub length: f64,
    /// Tip position in the base frame, m.
    pub tip: V3,
    /// Payload centre of mass in the base frame (the hook when nothing hangs), m.
    pub payload: V3,
    /// The hook point in the base frame, m.
    pub hook: V3,
    /// Force the payload exerts on its mount (base frame), N.
    pub mount_force: V3,
}

/// |R(hλ)| of Heun's method, R(z) = 1 + z + z²/2, for the slower-decaying root λ of
/// s² + c s + ω² = 0 (the one that limits stability).
fn heun_gain(c: f64, w2: f64, h: f64) -> f64 {
    let disc = c * c - 4.0 * w2;
    let roots: [(f64, f64); 2] = if disc >= 0.0 {
        let r = disc.sqrt();
        [(0.5 * (-c + r), 0.0), (0.5 * (-c - r), 0.0)]
    } else {
        let im = 0.5 * (-disc).sqrt();
        [(-0.5 * c, im), (-0.5 * c, -im)]
    };
    roots
        .iter()
        .map(|&(re, im)| {
            let (zr, zi) = (h * re, h * im);
            // 1 + z + z²/2 with z = zr + i zi.
            let (rr, ri) = (1.0 + zr + 0.5 * (zr * zr - zi * zi), zi + zr * zi);
            (rr * rr + ri * ri).sqrt()
        })
        .fold(0.0, f64::max)
}

/// A 3-vector field (`<table>.<name>`, base frame) and the section end it acts at
/// (`<table>.section`: 1 = the first from the base, 0 = the last), checked: three components, a
/// section the arm has. Returns the vector and the 0-based end index.
pub(crate) fn vector_at_section(
    table: &str,
    name: &str,
    v: &[f64],
    section: usize,
    sections: usize,
    file: &dyn Fn(&str) -> String,
) -> Result<(V3, usize)> {
    if v.len() != 3 {
        let f = format!("{table}.{name}");
        return Err(Error::Scenario(ScenarioError::Inconsistent {
            file: file(&f),
            fields: vec![f],
            message: format!("needs 3 components (x, y, z), got {}", v.len()),
        }));
    }
    if section > sections {
        let f = format!("{table}.section");
        return Err(Error::Scenario(ScenarioError::OutOfRange {
            file: file(&f),
            path: f,
            value: section as f64,
            min: 0.0,
            max: sections as f64,
            unit: String::new(),
        }));
    }
    Ok(([v[0], v[1], v[2]], if section == 0 { sections - 1 } else { section - 1 }))
}

impl ArmModel {
    /// Derives the arm from its parameters; `n_chambers` must match the chamber layout and
    /// `substep_s` is the mechanics' step under `integrator` (checked for it).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        a: &ArmParams,
        payload: &PayloadParams,
        tip: &TipForceParams,
        hand: &hand::HandParams,
        n_chambers: usize,
        substep_s: f64,
        integrator: Integrator,
        file: &dyn Fn(&str) -> String,
    ) -> Result<Self> {
        let (s, nb) = (a.sections, a.bellows_per_section);
        let want = match a.chamber_span {
            ChamberSpan::AllSections => nb,
            ChamberSpan::OwnSection => nb * s,
        };
        if n_chambers != want {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file("chamber.count"),
                fields: vec!["chamber.count".into(), "arm.bellows_per_section".into(), "arm.chamber_span".into()],
                message: format!("the arm's layout needs {want} chambers, the pneumatics have {n_chambers}"),
            }));
        }
        if a.min_length_m >= a.free_length_m || a.max_length_m <= a.free_length_m {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file("arm.min_length_m"),
                fields: vec!["arm.min_length_m".into(), "arm.free_length_m".into(), "arm.max_length_m".into()],
                message: format!("need min_length {} < free_length {} < max_length {}", a.min_length_m, a.free_length_m, a.max_length_m),
            }));
        }
        let scale = match a.chamber_span {
            ChamberSpan::AllSections => s as f64,
            ChamberSpan::OwnSection => 1.0,
        };
        // This robot's manufacturing spread, drawn once from its own seed.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.spread_seed);
        let mut draw = || -> f64 { StandardNormal.sample(&mut rng) };
        let blank = Segment {
            law: SpringLaw { k_c: 0.0, k_e: 0.0, x_k: 0.0, w_t: 1.0, x_min: 0.0, x_max: 0.0, k_lc: 0.0, k_le: 0.0, w_l: 1.0 },
            l0: 0.0,
            area: 0.0,
            damping: 0.0,
            creep_k: [0.0; 2],
            loss_k: 0.0,
            slip_k: 0.0,
            slip_f: [0.0; 2],
            slip_d: [0.0; 2],
            chamber: 0,
        };
        for (field, list) in
            [("arm.radius_per_section_m", &a.radius_per_section_m), ("arm.area_scale_per_section", &a.area_scale_per_section)]
        {
            if !list.is_empty() && list.len() != s {
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: file(field),
                    fields: vec![field.into(), "arm.sections".into()],
                    message: format!("has {} values for {s} sections", list.len()),
                }));
            }
        }
        let mut radius = [a.radius_m; MAX_SECTIONS];
        for (r, v) in radius.iter_mut().zip(&a.radius_per_section_m) {
            *r = *v;
        }
        let area_scale = |si: usize| a.area_scale_per_section.get(si).copied().unwrap_or(1.0);
        let mut seg = [[blank; MAX_BELLOWS]; MAX_SECTIONS];
        let mut factors = [[(1.0, 1.0, 0.0); MAX_BELLOWS]; MAX_SECTIONS];
        for (si, row) in factors.iter_mut().enumerate().take(s) {
            for (i, f) in row.iter_mut().enumerate().take(nb) {
                let shared = a.chamber_span == ChamberSpan::AllSections && si > 0;
                *f = if shared {
                    (0.0, 0.0, 0.0)
                } else {
                    (1.0 + a.spread_stiffness * draw(), 1.0 + a.spread_area * draw(), a.spread_length_m * draw())
                };
                let _ = i;
            }
        }
        for si in 0..s {
            for i in 0..nb {
                let (fk, fa, dl) = if a.chamber_span == ChamberSpan::AllSections { factors[0][i] } else { factors[si][i] };
                let (fk, fa) = (fk.max(0.2), fa.max(0.2));
                let l0 = (a.free_length_m + dl) / scale;
                seg[si][i] = Segment {
                    law: SpringLaw {
                        k_c: scale * fk * a.stiffness_compression_n_m,
                        k_e: scale * fk * a.stiffness_extension_n_m,
                        x_k: a.stiffening_onset_m / scale,
                        w_t: a.stiffening_width_m / scale,
                        x_min: a.min_length_m / scale - l0,
                        x_max: a.max_length_m / scale - l0,
                        k_lc: scale * a.limit_stiffness_n_m,
                        k_le: scale * a.limit_stiffness_n_m,
                        w_l: a.limit_width_m / scale,
                    },
                    l0,
                    area: fa * area_scale(si) * a.effective_area_cm2 * 1e-4,
                    damping: scale * a.damping_n_s_m,
                    creep_k: [scale * fk * a.creep_fast_stiffness_n_m, scale * fk * a.creep_slow_stiffness_n_m],
                    loss_k: 0.0,
                    slip_k: scale * a.slip_stiffness_n_m,
                    slip_f: [a.slip_force_small_n, a.slip_force_large_n],
                    slip_d: [a.slip_force_small_n, a.slip_force_large_n].map(|f| {
                        let k = scale * a.slip_stiffness_n_m;
                        if k > 0.0 {
                            f / k
                        } else {
                            0.0
                        }
                    }),
                    chamber: if a.chamber_span == ChamberSpan::AllSections { i } else { si * nb + i },
                };
            }
        }
        let mut cos_t = [0.0; MAX_BELLOWS];
        let mut sin_t = [0.0; MAX_BELLOWS];
        for i in 0..nb {
            let th = std::f64::consts::TAU * i as f64 / nb as f64;
            cos_t[i] = th.cos();
            sin_t[i] = th.sin();
        }
        let (mut m_end, mut plates) = ([0.0; MAX_SECTIONS], [0.0; MAX_SECTIONS]);
        for si in 0..s {
            plates[si] = if si + 1 == s { a.tip_plate_mass_kg } else { a.constraint_plate_mass_kg };
            m_end[si] = plates[si] + nb as f64 * a.bellows_mass_kg / scale;
        }
        let mut pulses = Vec::with_capacity(tip.pulses.len());
        for (k, p) in tip.pulses.iter().enumerate() {
            let (force, end) = vector_at_section(&format!("tip_force.pulses.{k}"), "force_n", &p.force_n, p.section, s, file)?;
            if 2.0 * p.ramp_s > p.duration_s {
                let f = format!("tip_force.pulses.{k}.ramp_s");
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: file(&f),
                    fields: vec![f, format!("tip_force.pulses.{k}.duration_s")],
                    message: format!("the ramps (2 × {} s) must fit in the duration ({} s)", p.ramp_s, p.duration_s),
                }));
            }
            pulses.push((p.t_s, p.duration_s, p.ramp_s, force, end));
        }
        let mut prev = 0.0;
        for (k, e) in payload.events.iter().enumerate() {
            if e.t_s < prev {
                let f = format!("payload.events.{k}.t_s");
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: file(&f),
                    fields: vec![f],
                    message: format!("payload events must be in time order ({} after {prev})", e.t_s),
                }));
            }
            prev = e.t_s;
        }
        let points = Self::lumped_points(&m_end, &plates, s, a.plate_radius_m);
        let mut m = Self {
            body: Arc::new(ArmBody {
                s,
                nb,
                nq: 3 * s,
                n_chambers,
                radius,
                cos_t,
                sin_t,
                seg,
                m_end,
                points,
                plate_inertia: Self::ring_inertia(&points, s),
                hook: Hook {
                    offset: payload.offset_m,
                    length: payload.cable_length_m,
                    swing_damping_ratio: payload.swing_damping_ratio,
                    attach_s: payload.attach_s,
                },
                g: match a.mount {
                    Mount::Hanging => a.gravity_m_s2,
                    Mount::Upright => -a.gravity_m_s2,
                },
                creep_tau: [a.creep_fast_time_s, a.creep_slow_time_s],
                loss_tau: f64::INFINITY,
                drift_max: a.drift_softening,
                drift_travel: a.drift_travel_m / scale,
                drift_recovery: a.drift_recovery_s,
            }),
            payload0: payload.mass_kg,
            payload_events: payload.events.iter().map(|e| (e.t_s, e.mass_kg)).collect(),
            pulses,
            hand: hand::Hand::new(hand, s, substep_s, &m_end, file)?,
        };
        if a.loss_factor > 0.0 {
            m.tune_loss_branch(a.loss_factor);
        }
        m.check_weight(a, file)?;
        match integrator {
            Integrator::Heun => m.check_stability(substep_s, file)?,
            Integrator::Rosenbrock => m.check_resolution(substep_s, file)?,
        }
        Ok(m)
    }

    /// The straight pose at free length.
    pub fn rest_q(&self) -> [f64; MAX_Q] {
        let mut q = [0.0; MAX_Q];
        for si in 0..self.s {
            let mean_l0: f64 = (0..self.nb).map(|i| self.seg[si][i].l0).sum::<f64>() / self.nb as f64;
            q[3 * si] = mean_l0;
        }
        q
    }

    /// Points along the centreline and along each bellows (at its radius and angle), `per_section`
    /// points per section, in the base frame: for drawing. Allocates (not for the hot path).
    pub fn render_lines(&self, q: &[f64; MAX_Q], per_section: usize) -> (Vec<V3>, Vec<Vec<V3>>) {
        let mut centre = vec![[0.0; 3]];
        let mut bellows: Vec<Vec<V3>> = (0..self.s * self.nb).map(|_| Vec::new()).collect();
        let (mut pos, mut rot) = ([0.0; 3], I3);
        for si in 0..self.s {
            let (l, u, v) = (q[3 * si], q[3 * si + 1], q[3 * si + 2]);
            for k in 0..=per_section {
                // A fraction f of a constant-curvature section is the section (f l, f u, f v).
                let f = k as f64 / per_section as f64;
                let kin = SectionKin::new(f * l, f * u, f * v);
                let p = mv(&rot, &kin.p);
                let here = [pos[0] + p[0], pos[1] + p[1], pos[2] + p[2]];
                let r = mul(&rot, &kin.r);
                if k > 0 {
                    centre.push(here);
                }
                for i in 0..self.nb {
                    let off = [self.radius[si] * self.cos_t[i], self.radius[si] * self.sin_t[i], 0.0];
                    let o = mv(&r, &off);
                    bellows[si * self.nb + i].push([here[0] + o[0], here[1] + o[1], here[2] + o[2]]);
                }
            }
            let kin = SectionKin::new(l, u, v);
            let p = mv(&rot, &kin.p);
            pos = [pos[0] + p[0], pos[1] + p[1], pos[2] + p[2]];
            rot = mul(&rot, &kin.r);
        }
        (centre, bellows)
    }

    /// The chamber of bellows line k of [`ArmModel::render_lines`].
    pub fn render_line_chamber(&self, k: usize) -> usize {
        self.seg[k / self.nb][k % self.nb].chamber
    }

    /// Positions of the section ends in the base frame, m.
    pub fn section_ends(&self, q: &[f64; MAX_Q]) -> [V3; MAX_SECTIONS] {
        self.frames(q).0
    }

    /// Positions of the section ends and the cumulative rotations after each section.
    fn frames(&self, q: &[f64; MAX_Q]) -> ([V3; MAX_SECTIONS], [M3; MAX_SECTIONS]) {
        let mut x = [[0.0; 3]; MAX_SECTIONS];
        let mut c = [I3; MAX_SECTIONS];
        let (mut pos, mut rot) = ([0.0; 3], I3);
        for si in 0..self.s {
            let (r, p) = SectionKin::pose(q[3 * si], q[3 * si + 1], q[3 * si + 2]);
            let dp = mv(&rot, &p);
            pos = [pos[0] + dp[0], pos[1] + dp[1], pos[2] + dp[2]];
            rot = mul(&rot, &r);
            x[si] = pos;
            c[si] = rot;
        }
        (x, c)
    }

    /// Each bellows segment's small-amplitude stiffness: the spring's slope at rest, both creep
    /// branches, both slip elements stuck, and the loss branch at half its stiffness (its
    /// storage at ωτ = 1), N/m.
    fn dynamic_stiffness(&self, sg: &Segment) -> f64 {
        let d = 1e-7;
        (sg.law.force(d) - sg.law.force(-d)) / (2.0 * d) + sg.creep_k[0] + sg.creep_k[1] + 2.0 * sg.slip_k + 0.5 * sg.loss_k
    }

    /// The lowest mode of the gravity-free arm at its straight rest pose under the segments'
    /// dynamic stiffness, rad/s.
    pub fn first_mode(&self) -> f64 {
        let nq = self.nq;
        let (mut k, mut m) = (Mq::zeros(), Mq::identity());
        let mut mz = [0.0; MAX_Z * MAX_Z];
        self.mass_matrix(&self.rest_q(), &[0.0; 2], 0.0, 0, &mut mz);
        for a in 0..nq {
            for b in 0..nq {
                m[(a, b)] = mz[a * MAX_Z + b];
            }
        }
        for si in 0..self.s {
            for i in 0..self.nb {
                let kd = self.dynamic_stiffness(&self.seg[si][i]);
                let g = [1.0, -self.radius[si] * self.cos_t[i], -self.radius[si] * self.sin_t[i]];
                for a in 0..3 {
                    for b in 0..3 {
                        k[(3 * si + a, 3 * si + b)] += kd * g[a] * g[b];
                    }
                }
            }
        }
        let l_inv = m.cholesky().expect("mass matrix is SPD").l().try_inverse().expect("invertible");
        let s = l_inv * k * l_inv.transpose();
        let s = (s + s.transpose()) * 0.5;
        // Padding coordinates have K = 0 and unit mass: skip the zero eigenvalues they add.
        s.symmetric_eigenvalues().iter().copied().filter(|&e| e > 1e-9).fold(f64::INFINITY, f64::min).sqrt()
    }

    /// The damping's source: the bellows' elastomer dissipates a fraction η of its stored energy
    /// per radian of a cycle (loss factor). A Maxwell branch (spring k_d in series with a
    /// dashpot, relaxation time τ) has loss k_d ωτ/(1 + ω²τ²) and storage k_d ω²τ²/(1 + ω²τ²);
    /// with τ = 1/ω_1 it is lossiest at the arm's first mode, where k_d/2 of loss over
    /// k_dyn + k_d/2 of storage is η for k_d = 2 η k_dyn/(1 − η). Far above ω_1 it is a spring,
    /// so it adds no stiff damping rate to the explicit step (unlike a dashpot of the same loss).
    /// ω_1 depends on k_d's storage, so the two are found together (a fixed point, 4 rounds).
    fn tune_loss_branch(&mut self, eta: f64) {
        for _ in 0..4 {
            let w1 = self.first_mode();
            for si in 0..self.s {
                for i in 0..self.nb {
                    let mut sg = self.seg[si][i];
                    sg.loss_k = 0.0;
                    sg.loss_k = 2.0 * eta * (self.dynamic_stiffness(&sg)) / (1.0 - eta);
                    self.seg[si][i] = sg;
                }
            }
            self.loss_tau = 1.0 / w1;
        }
    }

    /// Refuses an arm that cannot carry its own weight: the base section's bellows hold the
    /// whole arm and the heaviest payload; if their springs reach the compression (upright) or
    /// extension (hanging) limit before carrying it, the arm rests on its hard limits, where the
    /// chambers are squeezed towards their minimum volume and the gas diverges under actions.
    fn check_weight(&self, a: &ArmParams, file: &dyn Fn(&str) -> String) -> Result<()> {
        let payload = self.payload_events.iter().map(|e| e.1).fold(self.payload0, f64::max);
        let mass: f64 = self.m_end[..self.s].iter().sum::<f64>() + payload;
        let weight = mass * a.gravity_m_s2;
        let (limit, capacity) = match a.mount {
            Mount::Hanging => ("extension", (0..self.nb).map(|i| self.seg[0][i].law.force(self.seg[0][i].law.x_max)).sum::<f64>()),
            Mount::Upright => ("compression", (0..self.nb).map(|i| -self.seg[0][i].law.force(self.seg[0][i].law.x_min)).sum::<f64>()),
        };
        if weight > capacity {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file("arm.bellows_mass_kg"),
                fields: vec![
                    "arm.bellows_mass_kg".into(),
                    "arm.tip_plate_mass_kg".into(),
                    "arm.constraint_plate_mass_kg".into(),
                    "payload.mass_kg".into(),
                    "arm.gravity_m_s2".into(),
                    "arm.stiffness_compression_n_m".into(),
                ],
                message: format!(
                    "the arm and its payload ({mass:.3} kg, {weight:.1} N) are heavier than its base bellows carry at their \
                     {limit} limit ({capacity:.1} N): it would rest on its hard limits"
                ),
            }));
        }
        Ok(())
    }

    /// Refuses a substep that cannot resolve the stiffest mode (Heun needs ω h well inside its
    /// stability region, and the fastest damping rate c/m likewise) or under which a mode grows.
    /// The inertia follows the pose, so this is checked where the arm can rest: straight at its
    /// free length with every spring at its stiffest (the hard limits engaged), both criteria;
    /// and straight at its collapsed length, where bending inertia (∝ l²) is least, with the
    /// springs' stiffness there (the limits just reached), for stability only (an overdamped
    /// motion of a light section that decays within a substep is stable, if not resolved). The
    /// payload only adds inertia and a slow swing. A transient that presses a collapsed arm into
    /// its limits sideways is not covered: `tests/extensa.rs` `random_actions_stay_physical`
    /// drives 10⁵ random actions through it at the default substep.
    fn check_stability(&self, h: f64, file: &dyn Fn(&str) -> String) -> Result<()> {
        let mut short = self.rest_q();
        for si in 0..self.s {
            short[3 * si] = (0..self.nb).map(|i| self.seg[si][i].l0 + self.seg[si][i].law.x_min).fold(0.0, f64::max).max(1e-3);
        }
        self.check_stability_at(&self.rest_q(), |sg: &Segment| sg.law.max_stiffness(), h, true, file)?;
        self.check_stability_at(
            &short,
            |sg: &Segment| {
                let (x, d) = (sg.law.x_min, 1e-7);
                (sg.law.force(x + d) - sg.law.force(x - d)) / (2.0 * d)
            },
            h,
            false,
            file,
        )
    }

    /// Refuses a mechanics step of the linearly implicit integrator that does not resolve the
    /// arm's first mode (ω_1 h ≤ 0.5: at least 12 steps per period, where ROS2's phase and
    /// amplitude errors are below 0.1 % per period). ROS2 is L-stable, so the stiff modes
    /// (the hard limits on the light plates) bound nothing: they are damped, not resolved, as
    /// the physical damping of those modes also does within a few milliseconds.
    fn check_resolution(&self, h: f64, file: &dyn Fn(&str) -> String) -> Result<()> {
        let w1 = self.first_mode();
        if w1 * h > 0.5 {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file("sim.mechanics_substep_s"),
                fields: vec!["sim.mechanics_substep_s".into(), "arm.stiffness_extension_n_m".into(), "arm.bellows_mass_kg".into()],
                message: format!(
                    "the arm's first mode (ω = {w1:.1} rad/s) needs a mechanics step ≤ {:.2e} s (ω h ≤ 0.5); got {h} s",
                    0.5 / w1
                ),
            }));
        }
        Ok(())
    }

    fn check_stability_at(
        &self,
        q: &[f64; MAX_Q],
        spring: impl Fn(&Segment) -> f64,
        h: f64,
        resolve: bool,
        file: &dyn Fn(&str) -> String,
    ) -> Result<()> {
        let nq = self.nq;
        let mut k = Mq::identity();
        let mut c = Mq::identity();
        let mut m = Mq::identity();
        let mut mz = [0.0; MAX_Z * MAX_Z];
        self.mass_matrix(q, &[0.0; 2], 0.0, 0, &mut mz);
        for a in 0..nq {
            for b in 0..nq {
                k[(a, b)] = 0.0;
                c[(a, b)] = 0.0;
                m[(a, b)] = mz[a * MAX_Z + b];
            }
        }
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let kt = spring(sg) + sg.creep_k[0] + sg.creep_k[1] + sg.loss_k + 2.0 * sg.slip_k;
                let g = [1.0, -self.radius[si] * self.cos_t[i], -self.radius[si] * self.sin_t[i]];
                for a in 0..3 {
                    for b in 0..3 {
                        k[(3 * si + a, 3 * si + b)] += kt * g[a] * g[b];
                        c[(3 * si + a, 3 * si + b)] += sg.damping * g[a] * g[b];
                    }
                }
            }
        }
        let chol = m.cholesky().expect("mass matrix is SPD");
        let l_inv = chol.l().try_inverse().expect("invertible");
        let rate = |x: &Mq| -> f64 {
            let s = l_inv * x * l_inv.transpose();
            let sym = (s + s.transpose()) * 0.5;
            sym.symmetric_eigenvalues().iter().take(nq).fold(0.0_f64, |acc, e| acc.max(*e))
        };
        let mass_normalised = |x: &Mq| -> Mq {
            let s = l_inv * x * l_inv.transpose();
            (s + s.transpose()) * 0.5
        };
        // Unused (padding) coordinates have K = C = 0 and unit mass: they contribute 0.
        let omega = rate(&k).sqrt();
        let damp = rate(&c);
        if resolve && (omega * h > 1.0 || damp * h > 1.0) {
            return Err(Error::Scenario(ScenarioError::Inconsistent {
                file: file("sim.substep_s"),
                fields: vec![
                    "sim.substep_s".into(),
                    "arm.limit_stiffness_n_m".into(),
                    "arm.constraint_plate_mass_kg".into(),
                    "arm.damping_n_s_m".into(),
                ],
                message: format!(
                    "the stiffest mode (ω = {omega:.0} rad/s, damping rate {damp:.0} /s) needs substep ≤ {:.2e} s; got {h} s",
                    1.0 / omega.max(damp)
                ),
            }));
        }
        // Heun's amplification per substep for a mode s² + c s + ω² = 0 is |R(hλ)| with
        // R(z) = 1 + z + z²/2; on the imaginary axis |R(iωh)|² = 1 + (ωh)⁴/4 > 1, so an undamped
        // (or too lightly damped) mode grows without bound however small the substep. Each
        // mode of the mass-normalised stiffness (at its stiffest) is checked with its modal
        // damping; the creep branches also dissipate, so this errs on the side of refusing.
        let (kt, ct) = (mass_normalised(&k), mass_normalised(&c));
        let eig = kt.symmetric_eigen();
        for j in 0..MAX_Q {
            let w2 = eig.eigenvalues[j];
            if w2 <= 1e-9 * omega * omega {
                continue;
            }
            let phi = eig.eigenvectors.column(j);
            let cm = (phi.transpose() * ct * phi)[(0, 0)];
            let gain = heun_gain(cm, w2, h);
            if gain > 1.0 + 1e-12 {
                let w = w2.sqrt();
                return Err(Error::Scenario(ScenarioError::Inconsistent {
                    file: file("arm.damping_n_s_m"),
                    fields: vec![
                        "arm.damping_n_s_m".into(),
                        "sim.substep_s".into(),
                        "arm.stiffness_extension_n_m".into(),
                        "arm.limit_stiffness_n_m".into(),
                    ],
                    message: format!(
                        "a mode at ω = {w:.0} rad/s with damping rate {cm:.3} /s grows by {gain:.6} per substep of the \
                         explicit Heun step (an undamped mode always grows): more damping or a smaller substep"
                    ),
                }));
            }
        }
        Ok(())
    }

    /// A state at rest in static equilibrium under `gauge_pa` (per chamber, held) and the
    /// reset payload (or `payload_kg`); creep branches relaxed and slip elements unloaded.
    pub fn init_state(&self, gauge_pa: &[f64], payload_kg: Option<f64>) -> ArmState {
        let n_int = self.s * self.nb * 2;
        let mut st = ArmState {
            q: self.rest_q(),
            qd: [0.0; MAX_Q],
            creep: vec![0.0; n_int].into_boxed_slice(),
            loss: vec![0.0; self.s * self.nb].into_boxed_slice(),
            slip: vec![0.0; n_int].into_boxed_slice(),
            drift: vec![0.0; self.s * self.nb].into_boxed_slice(),
            payload_kg: payload_kg.unwrap_or(self.payload0),
            events_done: 0,
            hand: hand::HandState::default(),
            load: LoadState::default(),
            chamber_rate_pa_s: [0.0; MAX_SECTIONS * MAX_BELLOWS],
        };
        let m = st.payload_kg;
        // The reset payload hangs at rest, plumb, its weight on the hook.
        st.load = LoadState { body_kg: m, from_kg: m, t0_s: 0.0, th: [0.0; 2], thd: [0.0; 2], chart: 0, mount: [0.0, 0.0, m * self.g] };
        st.q = self.equilibrium(&st.q, gauge_pa, m, &[[0.0; 3]; MAX_SECTIONS]);
        self.relax_internal(&mut st);
        st
    }

    /// Sets every creep branch to its segment's length and every slip element unloaded.
    pub fn relax_internal(&self, st: &mut ArmState) {
        for si in 0..self.s {
            for i in 0..self.nb {
                let lam = self.segment_length(&st.q, si, i);
                let k = (si * self.nb + i) * 2;
                st.creep[k] = lam;
                st.creep[k + 1] = lam;
                st.loss[si * self.nb + i] = lam;
                st.slip[k] = lam;
                st.slip[k + 1] = lam;
            }
        }
    }

    /// Length of segment (s, i) at q.
    #[inline]
    pub fn segment_length(&self, q: &[f64; MAX_Q], si: usize, i: usize) -> f64 {
        q[3 * si] - self.radius[si] * (q[3 * si + 1] * self.cos_t[i] + q[3 * si + 2] * self.sin_t[i])
    }

    /// Chamber volumes (variable part, m³) and their rates at (q, q̇).
    #[inline]
    pub fn volumes(&self, q: &[f64; MAX_Q], qd: &[f64; MAX_Q], v: &mut [f64], dv: &mut [f64]) {
        for c in 0..self.n_chambers {
            v[c] = 0.0;
            dv[c] = 0.0;
        }
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let (a, b) = (self.radius[si] * self.cos_t[i], self.radius[si] * self.sin_t[i]);
                let lam = q[3 * si] - a * q[3 * si + 1] - b * q[3 * si + 2];
                let lamd = qd[3 * si] - a * qd[3 * si + 1] - b * qd[3 * si + 2];
                v[sg.chamber] += sg.area * lam;
                dv[sg.chamber] += sg.area * lamd;
            }
        }
    }

    /// Each chamber's length (the sum of its bellows segments), m: what a cable potentiometer
    /// along the chamber measures.
    #[inline]
    pub fn chamber_lengths(&self, q: &[f64; MAX_Q], out: &mut [f64]) {
        for c in out.iter_mut().take(self.n_chambers) {
            *c = 0.0;
        }
        for si in 0..self.s {
            for i in 0..self.nb {
                out[self.seg[si][i].chamber] += self.segment_length(q, si, i);
            }
        }
    }

    /// Smallest variable volume any chamber can have (at the compression limit), m³.
    pub fn min_chamber_volume(&self) -> f64 {
        let mut v = [0.0; 64];
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                v[sg.chamber] += sg.area * (sg.l0 + sg.law.x_min).max(0.0);
            }
        }
        v[..self.n_chambers].iter().fold(f64::INFINITY, |a, b| a.min(*b)).max(1e-9)
    }

    /// The external forces at each section end at time t (sums of the active pulses), N.
    #[inline]
    pub fn end_forces(&self, t: f64) -> [V3; MAX_SECTIONS] {
        use std::f64::consts::PI;
        let mut f = [[0.0; 3]; MAX_SECTIONS];
        for &(t0, d, ramp, peak, end) in &self.pulses {
            if t > t0 && t < t0 + d {
                let w = if ramp > 0.0 {
                    // Raised-cosine ramps around a plateau.
                    let edge = (t - t0).min(t0 + d - t);
                    if edge < ramp {
                        0.5 * (1.0 - (PI * edge / ramp).cos())
                    } else {
                        1.0
                    }
                } else {
                    (PI * (t - t0) / d).sin()
                };
                for k in 0..3 {
                    f[end][k] += w * peak[k];
                }
            }
        }
        f
    }

    /// The external forces at each section end at (t, q, q̇) with the hand in `hand_st`: the
    /// pulses ([`ArmModel::end_forces`]) plus the hand's grip ([`hand::Hand::force`]), N. The
    /// gripped point's velocity is J(q) q̇, taken as the central difference of its position
    /// along q̇ (second-order accurate; two extra kinematics evaluations while the hand acts).
    #[inline]
    pub fn external_forces(&self, t: f64, q: &[f64; MAX_Q], qd: &[f64; MAX_Q], hand_st: &hand::HandState) -> [V3; MAX_SECTIONS] {
        let mut f = if self.pulses.is_empty() { [[0.0; 3]; MAX_SECTIONS] } else { self.end_forces(t) };
        if let Some(m) = self.hand.active(t, hand_st) {
            let fh = self.hand_force(m, t, q, qd, hand_st);
            for k in 0..3 {
                f[m.end][k] += fh[k];
            }
        }
        f
    }

    /// The hand's force on its gripped point at (t, q, q̇) (zero when no move acts), N.
    #[inline]
    pub fn hand_force_at(&self, t: f64, q: &[f64; MAX_Q], qd: &[f64; MAX_Q], hand_st: &hand::HandState) -> V3 {
        match self.hand.active(t, hand_st) {
            Some(m) => self.hand_force(m, t, q, qd, hand_st),
            None => [0.0; 3],
        }
    }

    fn hand_force(&self, m: &hand::Move, t: f64, q: &[f64; MAX_Q], qd: &[f64; MAX_Q], hand_st: &hand::HandState) -> V3 {
        let x = self.section_ends(q)[m.end];
        // d/ds x(q + s q̇) at s = 0 by a central difference; s scaled so that s|q̇| ≈ 1e-6.
        let scale = qd[..self.nq].iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let v = if scale == 0.0 {
            [0.0; 3]
        } else {
            let s = 1e-6 / scale;
            let (mut qp, mut qm) = (*q, *q);
            for k in 0..self.nq {
                qp[k] += s * qd[k];
                qm[k] -= s * qd[k];
            }
            let (xp, xm) = (self.section_ends(&qp)[m.end], self.section_ends(&qm)[m.end]);
            [(xp[0] - xm[0]) / (2.0 * s), (xp[1] - xm[1]) / (2.0 * s), (xp[2] - xm[2]) / (2.0 * s)]
        };
        self.hand.force(m, hand_st, t, &x, &v)
    }

    /// The tip force: external forces applied at the last section's end only.
    pub fn tip_only(f: &V3, s: usize) -> [V3; MAX_SECTIONS] {
        let mut out = [[0.0; 3]; MAX_SECTIONS];
        out[s - 1] = *f;
        out
    }

    /// Static generalised forces at (q, q̇) with chamber gauge pressures `p_gauge` (Pa), the
    /// internal variables of `st`, its payload's weight `st.payload_kg` on the hook (hanging
    /// plumb), and external forces `f_ends` at the section ends: what equilibrium solves. The
    /// dynamics are [`ArmModel::accelerations`].
    #[inline]
    pub fn forces(
        &self,
        q: &[f64; MAX_Q],
        qd: &[f64; MAX_Q],
        p_gauge: &[f64],
        st: &ArmState,
        f_ends: &[V3; MAX_SECTIONS],
        out: &mut [f64; MAX_Q],
    ) {
        self.add_bellows_forces(q, qd, p_gauge, st, out);
        self.add_field_forces(q, st.payload_kg, f_ends, out);
    }

    /// The bellows' generalised forces (elastic, damping, creep, slip, pressure) into `out`
    /// (overwritten).
    #[inline]
    pub fn add_bellows_forces(&self, q: &[f64; MAX_Q], qd: &[f64; MAX_Q], p_gauge: &[f64], st: &ArmState, out: &mut [f64; MAX_Q]) {
        self.bellows_forces(q, qd, p_gauge, st, None, out);
    }

    /// [`ArmModel::add_bellows_forces`] at a stage of a step whose start `adv` describes: the
    /// creep and loss branches relaxed from their values at the step's start to the stage, with
    /// each segment's length moving linearly from its start value to its value at `q` (the
    /// exact update [`ArmModel::update_internal`] applies at the step's end), so the branch
    /// forces are those of the state the step is heading to. The slip elements need nothing:
    /// a clamped force of a stale anchor is the projected anchor's force.
    #[inline]
    pub fn add_bellows_forces_advanced(
        &self,
        q: &[f64; MAX_Q],
        qd: &[f64; MAX_Q],
        p_gauge: &[f64],
        st: &ArmState,
        adv: &inertia::InternalAdvance,
        out: &mut [f64; MAX_Q],
    ) {
        self.bellows_forces(q, qd, p_gauge, st, Some(adv), out);
    }

    #[inline]
    fn bellows_forces(
        &self,
        q: &[f64; MAX_Q],
        qd: &[f64; MAX_Q],
        p_gauge: &[f64],
        st: &ArmState,
        adv: Option<&inertia::InternalAdvance>,
        out: &mut [f64; MAX_Q],
    ) {
        *out = [0.0; MAX_Q];
        for si in 0..self.s {
            let (l, u, v) = (3 * si, 3 * si + 1, 3 * si + 2);
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let (a, b) = (self.radius[si] * self.cos_t[i], self.radius[si] * self.sin_t[i]);
                let lam = q[l] - a * q[u] - b * q[v];
                let lamd = qd[l] - a * qd[u] - b * qd[v];
                let k = (si * self.nb + i) * 2;
                let j = si * self.nb + i;
                // The creep and loss branches' internal lengths: the state's, or advanced to q.
                let (c0, c1, xl) = match adv {
                    None => (st.creep[k], st.creep[k + 1], st.loss[j]),
                    Some(adv) => {
                        let lam0 = self.segment_length(&adv.q0, si, i);
                        let c0 = creep_update(st.creep[k], lam0, lam, adv.creep_decay[0], self.creep_tau[0], adv.h);
                        let c1 = creep_update(st.creep[k + 1], lam0, lam, adv.creep_decay[1], self.creep_tau[1], adv.h);
                        let xl = if sg.loss_k > 0.0 {
                            creep_update(st.loss[j], lam0, lam, adv.loss_decay, self.loss_tau, adv.h)
                        } else {
                            st.loss[j]
                        };
                        (c0, c1, xl)
                    }
                };
                let tension = (1.0 - st.drift[j]) * sg.law.force(lam - sg.l0)
                    + sg.damping * lamd
                    + sg.creep_k[0] * (lam - c0)
                    + sg.creep_k[1] * (lam - c1)
                    + sg.loss_k * (lam - xl)
                    + slip_force(sg.slip_k, sg.slip_f[0], lam, st.slip[k])
                    + slip_force(sg.slip_k, sg.slip_f[1], lam, st.slip[k + 1])
                    - p_gauge[sg.chamber] * sg.area;
                // Q = −F ∂λ/∂q with ∂λ/∂(l, u, v) = (1, −a, −b).
                out[l] -= tension;
                out[u] += tension * a;
                out[v] += tension * b;
            }
        }
    }

    /// The bellows' tangent stiffness and damping in q at the state `st` (its coordinates),
    /// for a step of `h`: each segment's spring slope (the stiffest within the step's reach), its creep and loss branches (their
    /// springs as the exact update over `h` sees them, k (τ/h)(1 − e^{−h/τ})) and its slip
    /// elements while stuck, along ∂λ/∂q = (1, −a, −b), plus each chamber's gas spring
    /// `gas_stiffness[c]` (Pa/m³, −∂p/∂V) along ∂V_c/∂q = Σ A ∂λ/∂q. `k` and `c` are written in
    /// the first `nq` rows and columns (row stride [`MAX_Z`]); the rest is zeroed.
    pub(crate) fn tangent(&self, st: &ArmState, gas_stiffness: &[f64], h: f64, k: &mut [f64; MAX_Z * MAX_Z], c: &mut [f64; MAX_Z * MAX_Z]) {
        *k = [0.0; MAX_Z * MAX_Z];
        *c = [0.0; MAX_Z * MAX_Z];
        let q = &st.q;
        let relaxed = |tau: f64| if tau.is_finite() { -(tau / h) * (-h / tau).exp_m1() } else { 1.0 };
        let (r0, r1, rl) = (relaxed(self.creep_tau[0]), relaxed(self.creep_tau[1]), relaxed(self.loss_tau));
        let mut dv = [[0.0; MAX_Q]; MAX_SECTIONS * MAX_BELLOWS];
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let (a, b) = (self.radius[si] * self.cos_t[i], self.radius[si] * self.sin_t[i]);
                let lam = self.segment_length(q, si, i);
                let lamd = st.qd[3 * si] - a * st.qd[3 * si + 1] - b * st.qd[3 * si + 2];
                let j = (si * self.nb + i) * 2;
                // The spring's stiffest slope within its reach over the step (|λ̇| h and the limits'
                // engagement width): a hard limit the segment may meet during the step is in the
                // matrix before it engages, so the step is implicit in it (a W-method takes any
                // matrix; a stiffer one only damps that direction more).
                let (x, reach) = (lam - sg.l0, lamd.abs() * h + sg.law.w_l);
                let spring = sg.law.stiffness(x).max(sg.law.stiffness(x - reach)).max(sg.law.stiffness(x + reach));
                let mut kt = (1.0 - st.drift[si * self.nb + i]) * spring
                    + sg.creep_k[0] * r0
                    + sg.creep_k[1] * r1
                    + if sg.loss_k > 0.0 { sg.loss_k * rl } else { 0.0 };
                for e in 0..2 {
                    if sg.slip_k > 0.0 && (sg.slip_k * (lam - st.slip[j + e])).abs() < sg.slip_f[e] {
                        kt += sg.slip_k;
                    }
                }
                let g = [1.0, -a, -b];
                for x in 0..3 {
                    dv[sg.chamber][3 * si + x] += sg.area * g[x];
                    for y in 0..3 {
                        k[(3 * si + x) * MAX_Z + 3 * si + y] += kt * g[x] * g[y];
                        c[(3 * si + x) * MAX_Z + 3 * si + y] += sg.damping * g[x] * g[y];
                    }
                }
            }
        }
        let nq = self.nq;
        for (ch, dvc) in dv.iter().enumerate().take(self.n_chambers) {
            let kg = gas_stiffness[ch];
            for x in 0..nq {
                if dvc[x] == 0.0 {
                    continue;
                }
                for y in 0..nq {
                    k[x * MAX_Z + y] += kg * dvc[x] * dvc[y];
                }
            }
        }
    }

    /// Adds gravity and the external point forces: V = −Σ_j f_j · x_j over the section ends,
    /// differentiated through the chain with a backward recursion (w_{t−1} = W_t p_t + R_t w_t).
    #[inline]
    fn add_field_forces(&self, q: &[f64; MAX_Q], m_p: f64, f_ends: &[V3; MAX_SECTIONS], out: &mut [f64; MAX_Q]) {
        let s = self.s;
        let mut kin = [SectionKin::ZERO; MAX_SECTIONS];
        let mut c = [I3; MAX_SECTIONS]; // rotation from base to the start of section t
        let mut rot = I3;
        for t in 0..s {
            kin[t] = SectionKin::new(q[3 * t], q[3 * t + 1], q[3 * t + 2]);
            c[t] = rot;
            rot = mul(&rot, &kin[t].r);
        }
        // Mass at or beyond each section end.
        let mut m_beyond = [0.0; MAX_SECTIONS];
        let mut acc = m_p;
        for t in (0..s).rev() {
            acc += self.m_end[t];
            m_beyond[t] = acc;
        }
        // Gravity: the payload's weight acts at the hook, `offset` below the plate along the tip
        // axis, so it enters the recursion as the initial lever w_S = m_p d e_z (tip frame).
        let mut wg = [0.0, 0.0, m_p * self.hook.offset];
        for t in (0..s).rev() {
            let k = &kin[t];
            let dg = [c[t][2][0] * self.g, c[t][2][1] * self.g, c[t][2][2] * self.g]; // g e_zᵀ C_t
            out[3 * t] += m_beyond[t] * dot(&dg, &k.dp[0]);
            for j in 1..3 {
                out[3 * t + j] += m_beyond[t] * dot(&dg, &k.dp[j]) + dot(&dg, &mv(&k.dr[j - 1], &wg));
            }
            let rwg = mv(&k.r, &wg);
            wg = [m_beyond[t] * k.p[0] + rwg[0], m_beyond[t] * k.p[1] + rwg[1], m_beyond[t] * k.p[2] + rwg[2]];
        }
        // Point forces, each at the end of its section e: the same recursion over t ≤ e.
        for e in 0..s {
            let f = &f_ends[e];
            if f[0] == 0.0 && f[1] == 0.0 && f[2] == 0.0 {
                continue;
            }
            let mut wf = [0.0; 3];
            for t in (0..=e).rev() {
                let k = &kin[t];
                let df = vm(f, &c[t]);
                out[3 * t] += dot(&df, &k.dp[0]);
                for j in 1..3 {
                    out[3 * t + j] += dot(&df, &k.dp[j]) + dot(&df, &mv(&k.dr[j - 1], &wf));
                }
                let rwf = mv(&k.r, &wf);
                wf = [k.p[0] + rwf[0], k.p[1] + rwf[1], k.p[2] + rwf[2]];
            }
        }
    }

    /// Advances the creep branches and slip elements over a substep in which each segment's
    /// length went from its value at `q0` to its value at `q1`.
    #[inline]
    pub fn update_internal(&self, st: &mut ArmState, q0: &[f64; MAX_Q], h: f64, decay: &[f64; 2]) {
        let loss_decay = (-h / self.loss_tau).exp();
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let l0 = self.segment_length(q0, si, i);
                let l1 = self.segment_length(&st.q, si, i);
                let k = (si * self.nb + i) * 2;
                st.creep[k] = creep_update(st.creep[k], l0, l1, decay[0], self.creep_tau[0], h);
                st.creep[k + 1] = creep_update(st.creep[k + 1], l0, l1, decay[1], self.creep_tau[1], h);
                if sg.loss_k > 0.0 {
                    let x = &mut st.loss[si * self.nb + i];
                    *x = creep_update(*x, l0, l1, loss_decay, self.loss_tau, h);
                }
                if sg.slip_k > 0.0 {
                    st.slip[k] = slip_project(sg.slip_d[0], l1, st.slip[k]);
                    st.slip[k + 1] = slip_project(sg.slip_d[1], l1, st.slip[k + 1]);
                }
                if self.drift_max > 0.0 {
                    // Use softens the material (Mullins-like) toward drift_max with the travel
                    // Σ|dλ|; rest lets it recover slowly.
                    let d = &mut st.drift[si * self.nb + i];
                    *d += (self.drift_max - *d) * (l1 - l0).abs() / self.drift_travel - *d * h / self.drift_recovery;
                    *d = d.clamp(0.0, self.drift_max);
                }
            }
        }
    }

    /// One Heun substep of the mechanics alone with the chamber pressures held at `p_gauge`
    /// (the same stages as the coupled step; used to test energy and for pressure-held studies),
    /// at time `t` (the payload's hand-over).
    #[allow(clippy::too_many_arguments)]
    pub fn step_held(&self, st: &mut ArmState, p_gauge: &[f64], f_ends: &[V3; MAX_SECTIONS], t: f64, h: f64, decay: &[f64; 2]) {
        let z0 = Coords::of(st);
        let (mut a1, mut a2) = (Accel::default(), Accel::default());
        self.accelerations(&z0, p_gauge, st, f_ends, t, &mut a1);
        let zp = z0.predict(h, &a1, self.nq);
        self.accelerations(&zp, p_gauge, st, f_ends, t + h, &mut a2);
        let q0 = st.q;
        z0.correct(&zp, h, &a1, &a2, self.nq, st);
        self.rechart(st);
        self.update_internal(st, &q0, h, decay);
    }

    /// One linearly implicit (ROS2) step of the mechanics alone with the chamber pressures held
    /// at `p_gauge` ([`ArmModel::implicit_step`] with a gas that neither flows nor springs), at
    /// time `t`; `decay` as for [`ArmModel::step_held`]. False when the step failed (a matrix
    /// not positive definite).
    pub fn step_held_implicit(&self, st: &mut ArmState, p_gauge: &[f64], t: f64, h: f64, decay: &[f64; 2]) -> bool {
        let zero = [0.0; MAX_SECTIONS * MAX_BELLOWS];
        let gas = implicit::GasSpring { p_gauge, rate: &zero, stiffness: &zero, volume: &zero };
        let mut out = implicit::ImplicitStep { end: Coords::of(st), mount: [[0.0; 3]; 2] };
        let ok = self.implicit_step(st, &gas, t, h, decay, &mut out);
        let q0 = st.q;
        st.q = out.end.q;
        st.qd = out.end.qd;
        st.load.th = out.end.th;
        st.load.thd = out.end.thd;
        st.load.mount = out.mount[1];
        self.rechart(st);
        self.update_internal(st, &q0, h, decay);
        ok
    }

    /// The pose, tip position and payload mount force at a state.
    pub fn pose(&self, st: &ArmState) -> ArmPose {
        let (x, c) = self.frames(&st.q);
        let tip = x[self.s - 1];
        let (alpha, beta) = tip_angles(&c[self.s - 1]);
        let hook = self.hook_at(&x, &c);
        ArmPose {
            alpha,
            beta,
            length: self.length(&st.q),
            tip,
            payload: self.payload_at(st, &hook),
            hook,
            mount_force: self.mount_force(st),
        }
    }

    /// The tip's bending angle and direction (α, β), rad (what the IMU measures).
    pub fn tip_angles(&self, q: &[f64; MAX_Q]) -> (f64, f64) {
        let (_, c) = self.frames(q);
        tip_angles(&c[self.s - 1])
    }

    /// The centreline length, the sum of the sections' lengths, m (what the wire sensor measures).
    #[inline]
    pub fn length(&self, q: &[f64; MAX_Q]) -> f64 {
        (0..self.s).map(|si| q[3 * si]).sum()
    }

    /// The payload's force on its mount (the hook), base frame, N: the payload's momentum
    /// balance m_b (g e_z − a_P) less the hand's support, averaged over the last substep.
    #[inline]
    pub fn mount_force(&self, st: &ArmState) -> V3 {
        st.load.mount
    }

    /// Static equilibrium near `guess` under held gauge pressures, a payload and a tip force,
    /// with creep branches relaxed (ξ = λ) and slip elements unloaded: damped Newton on Q(q) = 0.
    pub fn equilibrium(&self, guess: &[f64; MAX_Q], p_gauge: &[f64], m_p: f64, f_ends: &[V3; MAX_SECTIONS]) -> [f64; MAX_Q] {
        let nq = self.nq;
        let zero = [0.0; MAX_Q];
        let residual = |q: &[f64; MAX_Q], out: &mut [f64; MAX_Q]| {
            let mut relaxed = ArmState {
                q: *q,
                qd: zero,
                creep: vec![0.0; self.s * self.nb * 2].into_boxed_slice(),
                loss: vec![0.0; self.s * self.nb].into_boxed_slice(),
                slip: vec![0.0; self.s * self.nb * 2].into_boxed_slice(),
                drift: vec![0.0; self.s * self.nb].into_boxed_slice(),
                payload_kg: m_p,
                events_done: 0,
                hand: hand::HandState::default(),
                load: LoadState::default(),
                chamber_rate_pa_s: [0.0; MAX_SECTIONS * MAX_BELLOWS],
            };
            self.relax_internal(&mut relaxed);
            self.forces(q, &zero, p_gauge, &relaxed, f_ends, out);
        };
        let mut q = *guess;
        let mut r = [0.0; MAX_Q];
        for _ in 0..60 {
            residual(&q, &mut r);
            let norm: f64 = r[..nq].iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm < 1e-10 {
                break;
            }
            let mut jac = Mq::identity();
            let h = 1e-7;
            for k in 0..nq {
                let mut qp = q;
                qp[k] += h;
                let mut rp = [0.0; MAX_Q];
                residual(&qp, &mut rp);
                for a in 0..nq {
                    jac[(a, k)] = (rp[a] - r[a]) / h;
                }
            }
            let mut rhs = nalgebra::SVector::<f64, MAX_Q>::zeros();
            for a in 0..nq {
                rhs[a] = -r[a];
            }
            let Some(dx) = jac.lu().solve(&rhs) else { break };
            // Damping: never move a length by more than 2 cm or a bend by more than 0.2 rad at once.
            let mut scale: f64 = 1.0;
            for k in 0..nq {
                let lim = if k % 3 == 0 { 0.02 } else { 0.2 };
                if dx[k].abs() * scale > lim {
                    scale = lim / dx[k].abs();
                }
            }
            for k in 0..nq {
                q[k] += scale * dx[k];
            }
        }
        q
    }

    /// Mechanical energy at a state with pressures held at `p_gauge`: kinetic (½ żᵀ M(z) ż,
    /// the payload's swing included) + elastic + creep-branch + slip-element + gravity (the
    /// lumped points and the hung payload) + the held pressures' potential −P A λ.
    pub fn energy(&self, st: &ArmState, p_gauge: &[f64]) -> f64 {
        let mut pe = 0.0;
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let lam = self.segment_length(&st.q, si, i);
                let k = (si * self.nb + i) * 2;
                pe += (1.0 - st.drift[si * self.nb + i]) * sg.law.energy(lam - sg.l0);
                pe += 0.5 * sg.creep_k[0] * (lam - st.creep[k]).powi(2) + 0.5 * sg.creep_k[1] * (lam - st.creep[k + 1]).powi(2);
                pe += 0.5 * sg.loss_k * (lam - st.loss[si * self.nb + i]).powi(2);
                for (e, z) in [(0, st.slip[k]), (1, st.slip[k + 1])] {
                    let f = slip_force(sg.slip_k, sg.slip_f[e], lam, z);
                    if sg.slip_k > 0.0 {
                        pe += 0.5 * f * f / sg.slip_k;
                    }
                }
                pe -= p_gauge[sg.chamber] * sg.area * lam;
            }
        }
        self.kinetic_energy(st) + pe + self.gravity_energy(st)
    }
}

#[cfg(test)]
mod tests;
