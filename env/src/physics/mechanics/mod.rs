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
//!
//! The rooms: `params` (the parameter tables), `build` (the model from them), `checks` (the
//! consistency checks at construction), `forces` (generalised forces, their tangent, the internal
//! variables), `inertia` (mass matrix and equations of motion), `linalg` (the small SPD solves),
//! `kinematics`, `bellows` (the material laws), `hand`, `implicit` (the ROS2 step); this file
//! holds the model and state types and the geometry.

pub mod bellows;
mod build;
mod checks;
mod forces;
pub mod hand;
pub mod implicit;
pub mod inertia;
pub mod kinematics;
mod linalg;
mod params;

use crate::lanes::Real;
use crate::physics::{PhysicsError, Quantity};
use bellows::{creep_update, slip_force, slip_project, SpringLaw};
use inertia::{Accel, Coords, Hook, LoadState, PointMass, MAX_POINTS, MAX_Z};
use kinematics::{dot, mul, mv, tip_angles, vm, SectionKin, I3, M3, V3};
use nalgebra::SMatrix;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

pub(crate) use forces::StateLanes;
pub use params::*;

/// Most sections in a chain.
pub const MAX_SECTIONS: usize = 4;
/// Most bellows per section.
pub const MAX_BELLOWS: usize = 6;
/// Most generalised coordinates.
pub const MAX_Q: usize = 3 * MAX_SECTIONS;

type Mq = SMatrix<f64, MAX_Q, MAX_Q>;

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

/// A force pulse at a section end (a scheduled tip force).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pulse {
    /// Start, s.
    pub t0_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Raised-cosine ramp time at each end (0: a half-sine over the duration), s.
    pub ramp_s: f64,
    /// Peak force, base frame, N.
    pub peak_n: V3,
    /// The section end it acts at (0-based).
    pub end: usize,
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
    /// Force pulses at section ends.
    pub pulses: Vec<Pulse>,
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

impl ArmModel {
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

    /// Length of segment (s, i) at q (of one arm, or of a pack of arms lane by lane).
    #[inline(always)]
    pub fn segment_length<R: Real>(&self, q: &[R; MAX_Q], si: usize, i: usize) -> R {
        q[3 * si] - (q[3 * si + 1] * self.cos_t[i] + q[3 * si + 2] * self.sin_t[i]) * self.radius[si]
    }

    /// Chamber volumes (variable part, m³) and their rates at (q, q̇), of one arm or lane by lane.
    #[inline(always)]
    pub fn volumes<R: Real>(&self, q: &[R; MAX_Q], qd: &[R; MAX_Q], v: &mut [R], dv: &mut [R]) {
        for c in 0..self.n_chambers {
            v[c] = R::zero();
            dv[c] = R::zero();
        }
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let (a, b) = (self.radius[si] * self.cos_t[i], self.radius[si] * self.sin_t[i]);
                let lam = q[3 * si] - q[3 * si + 1] * a - q[3 * si + 2] * b;
                let lamd = qd[3 * si] - qd[3 * si + 1] * a - qd[3 * si + 2] * b;
                v[sg.chamber] = v[sg.chamber] + lam * sg.area;
                dv[sg.chamber] = dv[sg.chamber] + lamd * sg.area;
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
        let mut gas = implicit::GasSpring::zero();
        gas.p_gauge[..self.n_chambers].copy_from_slice(&p_gauge[..self.n_chambers]);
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
}

#[cfg(test)]
mod tests;
