//! Pose-dependent inertia and the hooked payload.
//!
//! The arm's kinetic energy is that of point masses fixed in the section-end frames: at each
//! section end the lumped bellows mass on the centreline, and the plate as three equal masses
//! on a ring of radius r/√2, 120° apart. Three such points have the thin disc's mass, centre and
//! inertia tensor (m r²/4, m r²/4, m r²/2) exactly, and a rigid body's kinetic energy depends on
//! nothing else, so the plates' rotation (gyroscopic terms included) comes with the points.
//!
//! The payload is a point mass on a rod of length L from a hook on the end plate (`offset` along
//! the tip axis), a spherical pendulum with swing angles θ = (a, b):
//! P = hook + L σ n(θ), n = (sin a cos b, sin b, cos a cos b), σ = sign g, so θ = 0 hangs plumb.
//! That chart is singular with the rod along ±y (b = ±90°); when |cos b| falls below 1/2 the
//! swing is re-expressed in the chart with x and y exchanged (singular along ±x), and back, so a
//! payload thrown over the top of a violently moving arm loops without meeting a singularity.
//!
//! With z = (q, θ) and the positions x_i(z), T = ½ Σ m_i |ẋ_i|², Lagrange's equations are
//! M(z) z̈ = Q − Σ m_i J_iᵀ (J̇_i ż), M = Σ m_i J_iᵀ J_i (Kane's form of the Euler–Lagrange
//! equations for point masses; e.g. Siciliano et al., *Robotics*, 2009, §7.2). J_i is analytic
//! (the chain rule through [`SectionKin`]); J̇_i ż, the acceleration point i would have with
//! z̈ = 0, comes from one forward pass through the chain with each section's first and second
//! rates along ż (`ArmModel::chain_and_bias`; analytic, checked in the tests against the second
//! central difference of three position evaluations). M, the velocity products and the forces are
//! evaluated at every stage of every substep, and M z̈ = Q is solved by Cholesky.

use super::forces::StateLanes;
use super::kinematics::{dot, eye, mul, mv, SectionKin, SectionRates, I3, M3, V3};
use super::linalg::solve_spd;
use super::{ArmModel, ArmState, MAX_Q, MAX_SECTIONS};
use crate::lanes::{clamp, F64s, Real};
use serde::{Deserialize, Serialize};

/// Most lumped points of the arm (four per section end).
pub const MAX_POINTS: usize = 4 * MAX_SECTIONS;
/// Most generalised coordinates with the payload's two swing angles.
pub const MAX_Z: usize = MAX_Q + 2;

/// A point mass fixed in a section end's frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PointMass {
    /// The section end (0-based).
    pub end: usize,
    /// Offset in the end frame, m.
    pub rho: V3,
    /// Mass, kg.
    pub m: f64,
}

/// The hook and the rod the payload hangs from.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Hook {
    /// Hook point below the end plate's centre along the tip axis, m.
    pub offset: f64,
    /// Rod (cable) length from the hook to the payload's centre of mass, m.
    pub length: f64,
    /// Damping ratio of the small swing (friction at the hook), −.
    pub swing_damping_ratio: f64,
    /// Time the hand takes to lower a weight onto the hook or lift it off, s.
    pub attach_s: f64,
}

/// What hangs on the hook.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoadState {
    /// Mass of the hung body (0: nothing hangs), kg. While the hand lowers a weight the body
    /// already has its final mass (the hand holds the difference); while the hand lifts one off,
    /// the body keeps its mass until the lift ends.
    pub body_kg: f64,
    /// The weight the hook carried when the current hand-over began, kg.
    pub from_kg: f64,
    /// When the current hand-over began, s.
    pub t0_s: f64,
    /// Swing angles θ = (a, b), rad.
    pub th: [f64; 2],
    /// Swing rates, rad/s.
    pub thd: [f64; 2],
    /// The chart of the swing angles: 0 as in the module docs, 1 with x and y exchanged.
    pub chart: u8,
    /// The payload's force on the hook (what the force sensor carries), base frame, averaged
    /// over the last substep's stages, N.
    pub mount: V3,
}

/// A point of the generalised state: arm coordinates and velocities, swing angles and rates
/// (of one arm, or of a pack of arms lane by lane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coords<R = f64> {
    /// Arm coordinates.
    pub q: [R; MAX_Q],
    /// Arm velocities.
    pub qd: [R; MAX_Q],
    /// Swing angles.
    pub th: [R; 2],
    /// Swing rates.
    pub thd: [R; 2],
}

impl<R: Real> Coords<R> {
    /// Every coordinate `x`.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        let x = R::splat(x);
        Self { q: [x; MAX_Q], qd: [x; MAX_Q], th: [x; 2], thd: [x; 2] }
    }
}

/// The accelerations at a [`Coords`] and the payload's force on the hook there.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Accel {
    /// Arm accelerations.
    pub qdd: [f64; MAX_Q],
    /// Swing accelerations.
    pub thdd: [f64; 2],
    /// The payload's force on the hook, base frame, N.
    pub mount: V3,
}

/// One evaluation of the equations of motion, unsolved ([`ArmModel::assemble`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Assembly<R = f64> {
    /// M(z), n × n with row stride [`MAX_Z`], both triangles (the rest is not read).
    pub(crate) m: [R; MAX_Z * MAX_Z],
    /// Q − Σ m_i J_iᵀ J̇_i ż.
    pub(crate) rhs: [R; MAX_Z],
    /// Coordinates in use: the arm's, and the swing's while a body hangs.
    pub(crate) n: usize,
    /// Whether a body hangs (the swing's two coordinates are in use).
    pub(crate) hung: bool,
    /// The payload's Jacobian columns (hook point, then the swing), base frame.
    cols_p: [V3<R>; MAX_Z],
    /// The payload's velocity-product acceleration J̇_P ż.
    avp_p: V3<R>,
    /// The hung body's mass, kg.
    body: R,
    /// The weight the hand still holds, N.
    support: R,
    /// Gravity, m/s².
    g: f64,
}

impl<R: Real> Assembly<R> {
    /// An empty assembly.
    #[inline(always)]
    pub(crate) fn zero() -> Self {
        let z = R::zero();
        Self {
            m: [z; MAX_Z * MAX_Z],
            rhs: [z; MAX_Z],
            n: 0,
            hung: false,
            cols_p: [[z; 3]; MAX_Z],
            avp_p: [z; 3],
            body: z,
            support: z,
            g: 0.0,
        }
    }

    /// The payload's force on the hook for the accelerations `zdd` (its momentum balance: what
    /// the hook transmits is m_b (g e_z − a_P) less the hand's support, a_P = J_P z̈ + J̇_P ż).
    #[inline(always)]
    pub(crate) fn mount(&self, zdd: &[R; MAX_Z]) -> V3<R> {
        if !self.hung {
            return [R::zero(); 3];
        }
        let body = self.body;
        let mut a_p = self.avp_p;
        for (k, col) in self.cols_p[..self.n].iter().enumerate() {
            for d in 0..3 {
                a_p[d] = a_p[d] + col[d] * zdd[k];
            }
        }
        [-body * a_p[0], -body * a_p[1], body * (R::splat(self.g) - a_p[2]) - self.support]
    }
}

/// How far the creep and loss branches have relaxed at a stage of a step: the step began at
/// `q0`, `h` ago, and the branches' decays e^{−h/τ} over it.
#[derive(Debug, Clone, Copy)]
pub struct InternalAdvance<R = f64> {
    /// Coordinates at the step's start.
    pub q0: [R; MAX_Q],
    /// Time since the step's start, s.
    pub h: f64,
    /// e^{−h/τ} of the two creep branches.
    pub creep_decay: [f64; 2],
    /// e^{−h/τ} of the loss branch.
    pub loss_decay: f64,
}

impl<const N: usize> Coords<F64s<N>> {
    /// Lane l from `c[l]`.
    #[inline]
    pub fn gather(c: &[&Coords; N]) -> Self {
        let lanes = |f: &dyn Fn(&Coords) -> f64| F64s(std::array::from_fn(|l| f(c[l])));
        Self {
            q: std::array::from_fn(|k| lanes(&|c| c.q[k])),
            qd: std::array::from_fn(|k| lanes(&|c| c.qd[k])),
            th: std::array::from_fn(|k| lanes(&|c| c.th[k])),
            thd: std::array::from_fn(|k| lanes(&|c| c.thd[k])),
        }
    }

    /// Lane l.
    #[inline]
    pub fn lane(&self, l: usize) -> Coords {
        Coords { q: self.q.map(|x| x.0[l]), qd: self.qd.map(|x| x.0[l]), th: self.th.map(|x| x.0[l]), thd: self.thd.map(|x| x.0[l]) }
    }
}

impl Coords {
    /// The state's coordinates.
    #[inline]
    pub fn of(st: &ArmState) -> Self {
        Self { q: st.q, qd: st.qd, th: st.load.th, thd: st.load.thd }
    }

    /// Heun's Euler predictor (z + h ż, ż + h z̈) over the first `nq` arm coordinates and the swing.
    #[inline]
    pub fn predict(&self, h: f64, a: &Accel, nq: usize) -> Self {
        let mut p = *self;
        for k in 0..nq {
            p.q[k] += h * self.qd[k];
            p.qd[k] += h * a.qdd[k];
        }
        for k in 0..2 {
            p.th[k] += h * self.thd[k];
            p.thd[k] += h * a.thdd[k];
        }
        p
    }

    /// Heun's trapezoidal corrector from `self` (the substep's start) with the predictor `zp`
    /// and the two stages' accelerations, written into `st` (coordinates, swing, and the mount
    /// force as the stages' mean).
    #[inline]
    pub fn correct(&self, zp: &Coords, h: f64, a1: &Accel, a2: &Accel, nq: usize, st: &mut ArmState) {
        for k in 0..nq {
            st.q[k] = self.q[k] + 0.5 * h * (self.qd[k] + zp.qd[k]);
            st.qd[k] = self.qd[k] + 0.5 * h * (a1.qdd[k] + a2.qdd[k]);
        }
        for k in 0..2 {
            st.load.th[k] = self.th[k] + 0.5 * h * (self.thd[k] + zp.thd[k]);
            st.load.thd[k] = self.thd[k] + 0.5 * h * (a1.thdd[k] + a2.thdd[k]);
        }
        st.load.mount = [0, 1, 2].map(|d| 0.5 * (a1.mount[d] + a2.mount[d]));
    }
}

/// The rod's direction n(θ) and its derivatives ∂n/∂a, ∂n/∂b in `chart` (1: x and y exchanged).
#[inline(always)]
fn swing_dir<R: Real>(th: &[R; 2], chart: u8) -> (V3<R>, V3<R>, V3<R>) {
    let (sa, ca) = th[0].sin_cos();
    let (sb, cb) = th[1].sin_cos();
    let (mut n, mut na, mut nb) = ([sa * cb, sb, ca * cb], [ca * cb, R::zero(), -sa * cb], [-sa * sb, cb, -ca * sb]);
    if chart == 1 {
        n.swap(0, 1);
        na.swap(0, 1);
        nb.swap(0, 1);
    }
    (n, na, nb)
}

#[inline(always)]
fn add<R: Real>(a: &V3<R>, b: &V3<R>) -> V3<R> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn cross<R: Real>(a: &V3<R>, b: &V3<R>) -> V3<R> {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline(always)]
fn transpose<R: Real>(a: &M3<R>) -> M3<R> {
    [[a[0][0], a[1][0], a[2][0]], [a[0][1], a[1][1], a[2][1]], [a[0][2], a[1][2], a[2][2]]]
}

/// A model's vector in every lane.
#[inline(always)]
pub(crate) fn splat3<R: Real>(x: &V3) -> V3<R> {
    [R::splat(x[0]), R::splat(x[1]), R::splat(x[2])]
}

/// The chain's kinematics at q: each section's transform and derivatives, and the rotation
/// from the base to each section's start.
pub(crate) struct Chain<R = f64> {
    kin: [SectionKin<R>; MAX_SECTIONS],
    start: [M3<R>; MAX_SECTIONS],
}

impl<R: Real> Chain<R> {
    /// Straight sections of zero length (filled by [`ArmModel::chain_and_bias`]).
    #[inline(always)]
    pub(crate) fn zero() -> Self {
        Chain { kin: [SectionKin::zero(); MAX_SECTIONS], start: [eye(); MAX_SECTIONS] }
    }
}

impl ArmModel {
    /// The lumped points: per section end, the centre (bellows mass) then the plate's three
    /// ring points. Used by [`ArmModel::new`].
    pub(crate) fn lumped_points(
        m_end: &[f64; MAX_SECTIONS],
        plates: &[f64; MAX_SECTIONS],
        s: usize,
        plate_r: f64,
    ) -> [PointMass; MAX_POINTS] {
        let mut pts = [PointMass::default(); MAX_POINTS];
        let a = plate_r / 2f64.sqrt();
        for j in 0..s {
            pts[4 * j] = PointMass { end: j, rho: [0.0; 3], m: m_end[j] - plates[j] };
            for r in 0..3 {
                let th = std::f64::consts::TAU * r as f64 / 3.0;
                pts[4 * j + 1 + r] = PointMass { end: j, rho: [a * th.cos(), a * th.sin(), 0.0], m: plates[j] / 3.0 };
            }
        }
        pts
    }

    /// Each end's ring points' inertia tensor about its centre, in the end frame:
    /// Σ m (|ρ|² I − ρ ρᵀ), the thin disc's diag(m r²/4, m r²/4, m r²/2).
    pub(crate) fn ring_inertia(points: &[PointMass; MAX_POINTS], s: usize) -> [M3; MAX_SECTIONS] {
        let mut out = [[[0.0; 3]; 3]; MAX_SECTIONS];
        for p in &points[..4 * s] {
            let r2 = dot(&p.rho, &p.rho);
            for a in 0..3 {
                for b in 0..3 {
                    out[p.end][a][b] += p.m * (if a == b { r2 } else { 0.0 } - p.rho[a] * p.rho[b]);
                }
            }
        }
        out
    }

    #[inline(always)]
    fn chain(&self, q: &[f64; MAX_Q]) -> Chain {
        let mut ch = Chain { kin: [SectionKin::ZERO; MAX_SECTIONS], start: [I3; MAX_SECTIONS] };
        let mut rot = I3;
        for t in 0..self.s {
            ch.kin[t] = SectionKin::new(q[3 * t], q[3 * t + 1], q[3 * t + 2]);
            ch.start[t] = rot;
            rot = mul(&rot, &ch.kin[t].r);
        }
        ch
    }

    /// The chain at `z.q` and the velocity-product accelerations J̇_i ż of the lumped points
    /// and, when something hangs (`swing` is its chart), of the payload (last): what each point's
    /// acceleration would be with z̈ = 0. One forward pass with each section's rates
    /// ([`SectionKin::with_rates`]): with C_t the rotation to section t's start and x_t its
    /// position, C_{t+1} = C_t R_t and x_{t+1} = x_t + C_t p_t give
    /// C̈_{t+1} = C̈_t R_t + 2 Ċ_t Ṙ_t + C_t R̈_t and ẍ_{t+1} = ẍ_t + C̈_t p_t + 2 Ċ_t ṗ_t + C_t p̈_t;
    /// a point at ρ in end e's frame has ẍ_e + C̈_e ρ, and the payload adds L σ n̈ along θ̇.
    #[inline(always)]
    pub(crate) fn chain_and_bias<R: Real>(&self, z: &Coords<R>, swing: Option<u8>, ch: &mut Chain<R>, avp: &mut [V3<R>; MAX_POINTS + 1]) {
        let q = &z.q;
        let qd = &z.qd;
        let zero = R::zero();
        let mut rates = [SectionRates::zero(); MAX_SECTIONS];
        let (mut rot, mut cd, mut cdd, mut xdd) = (eye(), [[zero; 3]; 3], [[zero; 3]; 3], [zero; 3]);
        let (mut end_cdd, mut end_xdd) = ([[[zero; 3]; 3]; MAX_SECTIONS], [[zero; 3]; MAX_SECTIONS]);
        for t in 0..self.s {
            let (k, r) = SectionKin::with_rates(q[3 * t], q[3 * t + 1], q[3 * t + 2], qd[3 * t], qd[3 * t + 1], qd[3 * t + 2]);
            ch.kin[t] = k;
            rates[t] = r;
            ch.start[t] = rot;
            let (a, b, c) = (mv(&cdd, &k.p), mv(&cd, &r.pd), mv(&rot, &r.pdd));
            for d in 0..3 {
                xdd[d] = xdd[d] + (a[d] + b[d] * 2.0 + c[d]);
            }
            let (cr, crd, cdr, cdrd, crdd) = (mul(&cdd, &k.r), mul(&rot, &r.rd), mul(&cd, &k.r), mul(&cd, &r.rd), mul(&rot, &r.rdd));
            for i in 0..3 {
                for j in 0..3 {
                    cdd[i][j] = cr[i][j] + cdrd[i][j] * 2.0 + crdd[i][j];
                    cd[i][j] = cdr[i][j] + crd[i][j];
                }
            }
            rot = mul(&rot, &k.r);
            end_cdd[t] = cdd;
            end_xdd[t] = xdd;
        }
        for (i, p) in self.points[..4 * self.s].iter().enumerate() {
            avp[i] = add(&end_xdd[p.end], &mv(&end_cdd[p.end], &splat3(&p.rho)));
        }
        if let Some(chart) = swing {
            let e = self.s - 1;
            let hook = add(&end_xdd[e], &mv(&end_cdd[e], &splat3(&[0.0, 0.0, self.hook.offset])));
            // n̈ = n_aa ȧ² + 2 n_ab ȧ ḃ + n_bb ḃ² for n = (sin a cos b, sin b, cos a cos b).
            let (sa, ca) = z.th[0].sin_cos();
            let (sb, cb) = z.th[1].sin_cos();
            let (ad, bd) = (z.thd[0], z.thd[1]);
            let mut ndd = [
                -sa * cb * (ad * ad + bd * bd) - ca * 2.0 * sb * ad * bd,
                -sb * bd * bd,
                -ca * cb * (ad * ad + bd * bd) + sa * 2.0 * sb * ad * bd,
            ];
            if chart == 1 {
                ndd.swap(0, 1);
            }
            let l = self.hook.length * self.g.signum();
            avp[4 * self.s] = [hook[0] + ndd[0] * l, hook[1] + ndd[1] * l, hook[2] + ndd[2] * l];
        }
    }

    /// The velocity-product accelerations of [`ArmModel::chain_and_bias`] by the second central
    /// difference of the points' positions along ż (ε ‖ż‖∞ = 10⁻⁴): the independent check of the
    /// recursion in the tests.
    #[cfg(test)]
    pub(crate) fn bias_by_differences(&self, z: &Coords, swing: Option<u8>) -> [V3; MAX_POINTS + 1] {
        let mut avp = [[0.0; 3]; MAX_POINTS + 1];
        let scale = z.qd[..self.nq].iter().chain(&z.thd).fold(0.0_f64, |a, v| a.max(v.abs()));
        if scale == 0.0 {
            return avp;
        }
        let eps = 1e-4 / scale;
        let (mut qp, mut qm, mut tp, mut tm) = (z.q, z.q, z.th, z.th);
        for k in 0..self.nq {
            qp[k] += eps * z.qd[k];
            qm[k] -= eps * z.qd[k];
        }
        for k in 0..2 {
            tp[k] += eps * z.thd[k];
            tm[k] -= eps * z.thd[k];
        }
        let (mut x0, mut xp, mut xm) = ([[0.0; 3]; MAX_POINTS + 1], [[0.0; 3]; MAX_POINTS + 1], [[0.0; 3]; MAX_POINTS + 1]);
        self.point_positions(&z.q, &z.th, swing, &mut x0);
        self.point_positions(&qp, &tp, swing, &mut xp);
        self.point_positions(&qm, &tm, swing, &mut xm);
        for i in 0..4 * self.s + usize::from(swing.is_some()) {
            for d in 0..3 {
                avp[i][d] = (xp[i][d] - 2.0 * x0[i][d] + xm[i][d]) / (eps * eps);
            }
        }
        avp
    }

    /// The columns ∂x/∂q of a point at offset `rho` in the frame of section end `end` (base
    /// frame); columns of later sections are left as they are (zero). Returns 3 (end + 1).
    #[inline(always)]
    fn point_jacobian<R: Real>(ch: &Chain<R>, end: usize, rho: &V3<R>, cols: &mut [V3<R>; MAX_Z]) -> usize {
        // w: the point relative to the end of section t, in the frame after section t.
        let mut w = *rho;
        for t in (0..=end).rev() {
            let k = &ch.kin[t];
            cols[3 * t] = mv(&ch.start[t], &k.dp[0]);
            for j in 1..3 {
                cols[3 * t + j] = mv(&ch.start[t], &add(&k.dp[j], &mv(&k.dr[j - 1], &w)));
            }
            w = add(&k.p, &mv(&k.r, &w));
        }
        3 * (end + 1)
    }

    /// Positions of the lumped points and, when something hangs (`swing` is its chart), the
    /// payload (last), base frame.
    #[inline]
    fn point_positions(&self, q: &[f64; MAX_Q], th: &[f64; 2], swing: Option<u8>, out: &mut [V3; MAX_POINTS + 1]) {
        let (x, c) = self.frames(q);
        for (i, p) in self.points[..4 * self.s].iter().enumerate() {
            out[i] = add(&x[p.end], &mv(&c[p.end], &p.rho));
        }
        if let Some(chart) = swing {
            out[4 * self.s] = self.swung(&self.hook_at(&x, &c), th, chart);
        }
    }

    /// The hook point from the section ends' positions and rotations.
    #[inline]
    pub(crate) fn hook_at(&self, x: &[V3; MAX_SECTIONS], c: &[M3; MAX_SECTIONS]) -> V3 {
        let e = self.s - 1;
        add(&x[e], &mv(&c[e], &[0.0, 0.0, self.hook.offset]))
    }

    /// The payload's position, the rod's length from `hook` along n(θ) (plumb side σ = sign g).
    #[inline]
    fn swung(&self, hook: &V3, th: &[f64; 2], chart: u8) -> V3 {
        let (n, _, _) = swing_dir(th, chart);
        let l = self.hook.length * self.g.signum();
        [hook[0] + l * n[0], hook[1] + l * n[1], hook[2] + l * n[2]]
    }

    /// The hook point, base frame, m.
    pub fn hook_point(&self, q: &[f64; MAX_Q]) -> V3 {
        let (x, c) = self.frames(q);
        self.hook_at(&x, &c)
    }

    /// The payload's centre of mass, base frame (the hook point when nothing hangs), given its
    /// hook point, m.
    pub(crate) fn payload_at(&self, st: &ArmState, hook: &V3) -> V3 {
        if st.load.body_kg <= 0.0 {
            return *hook;
        }
        self.swung(hook, &st.load.th, st.load.chart)
    }

    /// The payload's centre of mass, base frame (the hook point when nothing hangs), m.
    pub fn payload_position(&self, st: &ArmState) -> V3 {
        self.payload_at(st, &self.hook_point(&st.q))
    }

    /// The weight the hook carries at t, kg: the hand hands it over along a smoothstep
    /// (3x² − 2x³) of `attach_s` from the last payload event.
    #[inline]
    pub fn hung_weight(&self, st: &ArmState, t: f64) -> f64 {
        self.weight_on_hook(st.load.from_kg, st.payload_kg, st.load.t0_s, t)
    }

    /// [`ArmModel::hung_weight`] from the hand-over's start weight, end weight and start time.
    #[inline(always)]
    pub(crate) fn weight_on_hook<R: Real>(&self, from_kg: R, to_kg: R, t0_s: R, t: R) -> R {
        let x = if self.hook.attach_s > 0.0 { clamp((t - t0_s) / self.hook.attach_s, 0.0, 1.0) } else { R::splat(1.0) };
        from_kg + (to_kg - from_kg) * x * x * (R::splat(3.0) - x * 2.0)
    }

    /// Applies the payload events due by `t` (a hand-over begins at each) and ends a lift that
    /// has completed (the hand takes the body away). Returns whether anything changed.
    pub fn advance_payload(&self, st: &mut ArmState, t: f64) -> bool {
        let mut changed = false;
        while let Some(&(te, m)) = self.payload_events.get(st.events_done) {
            if te > t + 1e-12 {
                break;
            }
            st.load.from_kg = self.hung_weight(st, te);
            st.load.t0_s = te;
            st.payload_kg = m;
            st.events_done += 1;
            if m > st.load.body_kg {
                if st.load.body_kg <= 0.0 {
                    // The hand brings the weight to the hook hanging plumb, moving with it.
                    st.load.th = [0.0; 2];
                    st.load.thd = [0.0; 2];
                    st.load.chart = 0;
                }
                st.load.body_kg = m;
            }
            changed = true;
        }
        if st.load.body_kg > st.payload_kg && t >= st.load.t0_s + self.hook.attach_s {
            st.load.body_kg = st.payload_kg;
            if st.load.body_kg <= 0.0 {
                st.load.th = [0.0; 2];
                st.load.thd = [0.0; 2];
                st.load.chart = 0;
            }
            changed = true;
        }
        changed
    }

    /// Generalised accelerations at `z` under chamber gauge pressures `p_gauge`, the internal
    /// variables and load of `st`, external forces `f_ends` at the section ends, at time `t`
    /// (for the hand-over of the payload's weight): M(z) z̈ = Q − Σ m_i J_iᵀ J̇_i ż (module docs).
    /// Allocation-free; the payload's swing is integrated when `st.load.body_kg > 0`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn accelerations(&self, z: &Coords, p_gauge: &[f64], st: &ArmState, f_ends: &[V3; MAX_SECTIONS], t: f64, out: &mut Accel) {
        let mut asm = Assembly::zero();
        let mut pg = [0.0; MAX_SECTIONS * super::MAX_BELLOWS];
        pg[..self.n_chambers].copy_from_slice(&p_gauge[..self.n_chambers]);
        self.assemble(z, &pg, &StateLanes::of(self, st), f_ends, t, None, &mut asm);
        let (nq, n) = (self.nq, asm.n);
        let mut rhs = asm.rhs;
        if !solve_spd(n, &asm.m, &mut rhs) {
            rhs = [f64::NAN; MAX_Z];
        }
        out.qdd = [0.0; MAX_Q];
        out.qdd[..nq].copy_from_slice(&rhs[..nq]);
        out.thdd = if asm.hung { [rhs[nq], rhs[nq + 1]] } else { [0.0; 2] };
        out.mount = asm.mount(&rhs);
    }

    /// The equations of motion at `z` as [`ArmModel::accelerations`] solves them: M(z) (upper
    /// and lower triangles) and the right-hand side Q − Σ m_i J_iᵀ J̇_i ż, with what the payload's
    /// momentum balance needs, for one arm or a pack of arms of this body (`st`: what the
    /// equations read of their states, one structure for the pack). `internal`, when given,
    /// advances the creep and loss branches from the step's start to `z` first
    /// ([`ArmModel::write_bellows_forces_advanced`]).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn assemble<R: Real>(
        &self,
        z: &Coords<R>,
        p_gauge: &[R; MAX_SECTIONS * super::MAX_BELLOWS],
        st: &StateLanes<R>,
        f_ends: &[V3<R>; MAX_SECTIONS],
        t: R,
        internal: Option<&InternalAdvance<R>>,
        out: &mut Assembly<R>,
    ) {
        let zero = R::zero();
        let nq = self.nq;
        let body = st.body_kg;
        let hung = st.hung;
        let n = nq + if hung { 2 } else { 0 };
        let np = 4 * self.s;
        let mut ch = Chain::zero();
        let mut avp = [[zero; 3]; MAX_POINTS + 1];
        self.chain_and_bias(z, hung.then_some(st.chart), &mut ch, &mut avp);
        let m = &mut out.m;
        for a in 0..n {
            m[a * MAX_Z..a * MAX_Z + n].fill(zero);
        }
        let rhs = &mut out.rhs;
        *rhs = [zero; MAX_Z];
        let mut qb = [zero; MAX_Q];
        self.bellows_forces(&z.q, &z.qd, p_gauge, st, internal, &mut qb);
        rhs[..nq].copy_from_slice(&qb[..nq]);
        let g = self.g;
        // Each section end is a rigid body (its centre and its plate's ring points): with its
        // centre's Jacobian J_c and the angular-velocity Jacobian J_ω, a point at r from the
        // centre has J = J_c − [r]× J_ω, so Σ m_i J_iᵀ J_i = m J_cᵀ J_c + J_ωᵀ I J_ω (no first
        // moment about the centre) and Σ J_iᵀ f_i = J_cᵀ Σ f_i + J_ωᵀ Σ r_i × f_i: the same
        // sums as point by point, for one point Jacobian per end. ∂ω/∂q of a section's
        // coordinates is vee(∂R/∂q Rᵀ) in its start frame, shared by every body beyond it.
        let mut jw = [[zero; 3]; MAX_Z];
        for t in 0..self.s {
            let k = &ch.kin[t];
            for j in 1..3 {
                // vee(∂R/∂q Rᵀ): only the three entries of the product that vee reads.
                let (d, r) = (&k.dr[j - 1], &k.r);
                let w = [dot(&d[2], &r[1]), dot(&d[0], &r[2]), dot(&d[1], &r[0])];
                jw[3 * t + j] = mv(&ch.start[t], &w);
            }
        }
        let mut cols_p = [[zero; 3]; MAX_Z];
        let mut c_tip = eye();
        for e in 0..self.s {
            let mut jc = [[zero; 3]; MAX_Z];
            let nc = Self::point_jacobian(&ch, e, &[zero; 3], &mut jc);
            let c_end = mul(&ch.start[e], &ch.kin[e].r);
            // The end's forces: gravity less the velocity-product inertia on each of its
            // points, the external force at its centre; their torque about the centre.
            let (mut f_tot, mut tau) = (f_ends[e], [zero; 3]);
            for i in 4 * e..4 * e + 4 {
                let p = &self.points[i];
                let f = [avp[i][0] * -p.m, avp[i][1] * -p.m, (R::splat(g) - avp[i][2]) * p.m];
                f_tot = add(&f_tot, &f);
                if i > 4 * e {
                    tau = add(&tau, &cross(&mv(&c_end, &splat3(&p.rho)), &f));
                }
            }
            let pi = &self.plate_inertia[e];
            let iw = mul(&mul(&c_end, &[splat3(&pi[0]), splat3(&pi[1]), splat3(&pi[2])]), &transpose(&c_end));
            let mut iwj = [[zero; 3]; MAX_Z];
            for a in 0..nc {
                iwj[a] = mv(&iw, &jw[a]);
            }
            let mass = self.m_end[e];
            for a in 0..nc {
                rhs[a] = rhs[a] + (dot(&jc[a], &f_tot) + dot(&jw[a], &tau));
                for b in a..nc {
                    m[a * MAX_Z + b] = m[a * MAX_Z + b] + (dot(&jc[a], &jc[b]) * mass + dot(&jw[a], &iwj[b]));
                }
            }
            if e + 1 == self.s {
                cols_p = jc;
                c_tip = c_end;
            }
        }
        let mut support = zero;
        if hung {
            // The hook is a point of the tip body: J_hook = J_c − [r]× J_ω.
            let r_h = mv(&c_tip, &splat3(&[0.0, 0.0, self.hook.offset]));
            for a in 0..nq {
                cols_p[a] = add(&cols_p[a], &cross(&jw[a], &r_h));
            }
            let (_, na, nb) = swing_dir(&z.th, st.chart);
            let l = self.hook.length * g.signum();
            cols_p[nq] = [na[0] * l, na[1] * l, na[2] * l];
            cols_p[nq + 1] = [nb[0] * l, nb[1] * l, nb[2] * l];
            // The hand holds what the hook does not yet carry: (m_b − w) g against gravity.
            support = (body - self.weight_on_hook(st.from_kg, st.payload_kg, st.t0_s, t)).max(zero) * g;
            let ap = &avp[np];
            let f = [-body * ap[0], -body * ap[1], body * (R::splat(g) - ap[2]) - support];
            for a in 0..n {
                rhs[a] = rhs[a] + dot(&cols_p[a], &f);
                for b in a..n {
                    m[a * MAX_Z + b] = m[a * MAX_Z + b] + body * dot(&cols_p[a], &cols_p[b]);
                }
            }
            // Friction at the hook damps the swing: a dashpot on the payload's velocity
            // relative to the hook, c = 2 ζ ω_p m_b with ω_p = √(|g|/L).
            let c = body * (2.0 * self.hook.swing_damping_ratio * (g.abs() / self.hook.length).sqrt());
            let (ca, cb) = (cols_p[nq], cols_p[nq + 1]);
            let v_rel = [ca[0] * z.thd[0] + cb[0] * z.thd[1], ca[1] * z.thd[0] + cb[1] * z.thd[1], ca[2] * z.thd[0] + cb[2] * z.thd[1]];
            rhs[nq] = rhs[nq] - c * dot(&cols_p[nq], &v_rel);
            rhs[nq + 1] = rhs[nq + 1] - c * dot(&cols_p[nq + 1], &v_rel);
        }
        for a in 0..n {
            for b in 0..a {
                m[a * MAX_Z + b] = m[b * MAX_Z + a];
            }
        }
        out.n = n;
        out.hung = hung;
        out.cols_p = cols_p;
        out.avp_p = avp[np];
        out.body = body;
        out.support = support;
        out.g = g;
    }

    /// The mass matrix M(z) at (q, θ) with `body` kg hung (0: none) and its swing in `chart`,
    /// n × n in the first rows and columns of `out` (row stride [`MAX_Z`]); n is returned.
    pub fn mass_matrix(&self, q: &[f64; MAX_Q], th: &[f64; 2], body: f64, chart: u8, out: &mut [f64; MAX_Z * MAX_Z]) -> usize {
        let nq = self.nq;
        let hung = body > 0.0;
        let n = nq + if hung { 2 } else { 0 };
        *out = [0.0; MAX_Z * MAX_Z];
        let ch = self.chain(q);
        let mut acc = |m: f64, cols: &[V3; MAX_Z], nc: usize| {
            for a in 0..nc {
                for b in 0..nc {
                    out[a * MAX_Z + b] += m * dot(&cols[a], &cols[b]);
                }
            }
        };
        for p in &self.points[..4 * self.s] {
            let mut cols = [[0.0; 3]; MAX_Z];
            let nc = Self::point_jacobian(&ch, p.end, &p.rho, &mut cols);
            acc(p.m, &cols, nc);
        }
        if hung {
            let mut cols = [[0.0; 3]; MAX_Z];
            Self::point_jacobian(&ch, self.s - 1, &[0.0, 0.0, self.hook.offset], &mut cols);
            let (_, na, nb) = swing_dir(th, chart);
            let l = self.hook.length * self.g.signum();
            cols[nq] = [l * na[0], l * na[1], l * na[2]];
            cols[nq + 1] = [l * nb[0], l * nb[1], l * nb[2]];
            acc(body, &cols, n);
        }
        n
    }

    /// Re-expresses the swing in the other chart when the rod nears this chart's singular
    /// direction (|cos b| < 1/2): the same direction and velocity, other angles.
    #[inline]
    pub fn rechart(&self, st: &mut ArmState) {
        let l = &mut st.load;
        if l.body_kg <= 0.0 || l.th[1].cos().abs() >= 0.5 {
            return;
        }
        let (n, na, nb) = swing_dir(&l.th, l.chart);
        let nd = [0, 1, 2].map(|d| na[d] * l.thd[0] + nb[d] * l.thd[1]);
        let chart = 1 - l.chart;
        // In the other chart x and y exchange roles: b = asin(n'_y), a = atan2(n'_x, n'_z).
        let (nx, ny, nz) = if chart == 1 { (n[1], n[0], n[2]) } else { (n[0], n[1], n[2]) };
        let th = [nx.atan2(nz), ny.clamp(-1.0, 1.0).asin()];
        let (_, ma, mb) = swing_dir(&th, chart);
        // ṅ = ∂n/∂a ȧ + ∂n/∂b ḃ (the columns are orthogonal): least squares per column.
        let thd = [dot(&ma, &nd) / dot(&ma, &ma), dot(&mb, &nd) / dot(&mb, &mb)];
        l.th = th;
        l.thd = thd;
        l.chart = chart;
    }

    /// Kinetic energy ½ żᵀ M(z) ż at a state, J.
    pub fn kinetic_energy(&self, st: &ArmState) -> f64 {
        let mut m = [0.0; MAX_Z * MAX_Z];
        let n = self.mass_matrix(&st.q, &st.load.th, st.load.body_kg, st.load.chart, &mut m);
        let mut zd = [0.0; MAX_Z];
        zd[..self.nq].copy_from_slice(&st.qd[..self.nq]);
        if n > self.nq {
            zd[self.nq] = st.load.thd[0];
            zd[self.nq + 1] = st.load.thd[1];
        }
        let mut ke = 0.0;
        for a in 0..n {
            for b in 0..n {
                ke += 0.5 * zd[a] * m[a * MAX_Z + b] * zd[b];
            }
        }
        ke
    }

    /// Gravitational potential of the lumped points and the hung payload, J.
    pub fn gravity_energy(&self, st: &ArmState) -> f64 {
        let hung = st.load.body_kg > 0.0;
        let mut x = [[0.0; 3]; MAX_POINTS + 1];
        self.point_positions(&st.q, &st.load.th, hung.then_some(st.load.chart), &mut x);
        let mut pe: f64 = self.points[..4 * self.s].iter().zip(&x).map(|(p, x)| -p.m * self.g * x[2]).sum();
        if hung {
            pe -= st.load.body_kg * self.g * x[4 * self.s][2];
        }
        pe
    }
}
