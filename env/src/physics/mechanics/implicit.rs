//! The linearly implicit mechanics step: ROS2, the two-stage Rosenbrock W-method of
//! Verwer, Spee, Blom & Hundsdorfer (1999, SIAM J. Sci. Comput. 20(4):1456), for the first-order
//! form y = (z, ż), f = (ż, M(z)⁻¹ Q):
//!
//! (I − γhJ) k₁ = f(yₙ),  (I − γhJ) k₂ = f(yₙ + h k₁) − 2k₁,  yₙ₊₁ = yₙ + h (3/2 k₁ + 1/2 k₂),
//!
//! with γ = 1 − 1/√2. It is second order for *any* matrix J (a W-method), and L-stable, so the
//! stiff modes (the hard limits on the light constraint plates, ω ≈ 1800 rad/s) bound nothing
//! and are damped instead of resolved. Of the two roots of its order condition Verwer et al.
//! recommend 1 + 1/√2 for stiff chemistry; for a lightly damped structure the smaller root is
//! the one to take: |R(iy)| ≈ 1 − c y⁴ with c = 0.0037 against 4.25, so a mode at 200 rad/s loses
//! 0.05 /s to the method at 2 ms instead of 54 /s (its physical decay is ≈ 10 /s), while the
//! plate modes still decay (|R| ≈ 0.85 per step at 2 ms). J = [[0, I], [−M⁻¹K, −M⁻¹C]] carries what makes the
//! system stiff, analytically (`ArmModel::tangent`): each bellows segment's tangent stiffness
//! and damping and the chambers' gas springs; geometric stiffness (gravity on the bent chain)
//! and M's own derivatives are soft and left out. With that J a stage is one n × n solve:
//! (M + γhC + γ²h²K) k_ż = M r_ż − γhK r_z, then k_z = r_z + γh k_ż, where (r_z, r_ż) is the
//! stage's right-hand side; the matrix is factored once per step.
//!
//! The pressures within a step follow the gas's own law to first order: chamber c's gauge
//! pressure p_c + τ ṗ_c − κ_c (V_c(z) − V_c) (the flows' rate at fixed volume, plus the gas spring
//! κ p/V of a fast compression, adiabatic or polytropic), so the gas spring is implicit with the
//! mechanics; the pneumatics then integrate along the step's cubic Hermite dense output at their
//! own substep, and the next step starts from the pressures they reached.

use super::forces::StateLanes;
use super::inertia::{Assembly, Coords, InternalAdvance, MAX_Z};
use super::kinematics::V3;
use super::linalg::{cholesky, cholesky_solve};
use super::{ArmModel, ArmState, MAX_BELLOWS, MAX_Q, MAX_SECTIONS};
use crate::lanes::{F64s, Lanes, Real};

/// γ of ROS2, 1 − 1/√2 (module docs).
const GAMMA: f64 = 1.0 - std::f64::consts::FRAC_1_SQRT_2;

/// Most chambers an arm can have.
pub const MAX_ARM_CHAMBERS: usize = MAX_SECTIONS * MAX_BELLOWS;

/// The chambers' pressures over a mechanics step, linearised at its start (module docs), per
/// chamber (the first `n_chambers` entries are read).
#[derive(Debug, Clone, Copy)]
pub struct GasSpring<R = f64> {
    /// Gauge pressures at the step's start, Pa.
    pub p_gauge: [R; MAX_ARM_CHAMBERS],
    /// Their rate from the flows at fixed volume, Pa/s.
    pub rate: [R; MAX_ARM_CHAMBERS],
    /// −∂p/∂V of a fast compression, κ p/V (κ = γ for a chamber exchanging heat slowly, the
    /// polytropic exponent otherwise), Pa/m³.
    pub stiffness: [R; MAX_ARM_CHAMBERS],
    /// Variable volumes at the step's start, m³.
    pub volume: [R; MAX_ARM_CHAMBERS],
}

impl<R: Real> GasSpring<R> {
    /// A gas that neither flows nor springs, held at zero gauge.
    #[inline(always)]
    pub fn zero() -> Self {
        let z = [R::zero(); MAX_ARM_CHAMBERS];
        Self { p_gauge: z, rate: z, stiffness: z, volume: z }
    }
}

impl GasSpring {
    /// The first `n` chambers' gauge pressures, rates, stiffnesses and volumes (slices of at
    /// least `n`).
    #[inline]
    pub fn of(n: usize, p_gauge: &[f64], rate: &[f64], stiffness: &[f64], volume: &[f64]) -> Self {
        let mut g = Self::zero();
        g.p_gauge[..n].copy_from_slice(&p_gauge[..n]);
        g.rate[..n].copy_from_slice(&rate[..n]);
        g.stiffness[..n].copy_from_slice(&stiffness[..n]);
        g.volume[..n].copy_from_slice(&volume[..n]);
        g
    }
}

impl<const N: usize> GasSpring<F64s<N>> {
    /// Lane l from `g[l]`.
    #[inline]
    pub fn gather(g: &[&GasSpring; N]) -> Self {
        let lanes = |f: &dyn Fn(&GasSpring) -> f64| F64s(std::array::from_fn(|l| f(g[l])));
        Self {
            p_gauge: std::array::from_fn(|c| lanes(&|g| g.p_gauge[c])),
            rate: std::array::from_fn(|c| lanes(&|g| g.rate[c])),
            stiffness: std::array::from_fn(|c| lanes(&|g| g.stiffness[c])),
            volume: std::array::from_fn(|c| lanes(&|g| g.volume[c])),
        }
    }
}

/// The working storage of a step: its assemblies and matrices (only their first n rows and
/// columns are written and read, so a scratch is reused from step to step without clearing).
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepScratch<R = f64> {
    a1: Assembly<R>,
    a2: Assembly<R>,
    kk: [R; MAX_Z * MAX_Z],
    w: [R; MAX_Z * MAX_Z],
    m: [R; MAX_Z * MAX_Z],
}

impl<R: Real> StepScratch<R> {
    /// A fresh scratch.
    pub(crate) fn zero() -> Self {
        let z = [R::zero(); MAX_Z * MAX_Z];
        Self { a1: Assembly::zero(), a2: Assembly::zero(), kk: z, w: z, m: z }
    }
}

/// `x` where `ok`, else `or`, lane by lane, in place.
#[inline(always)]
fn keep<R: Real, const K: usize>(ok: R::Mask, x: &mut [R; K], or: R) {
    for v in x.iter_mut() {
        *v = R::select(ok, *v, or);
    }
}

/// Copies the first `n` rows and columns of a matrix of row stride [`MAX_Z`].
#[inline(always)]
fn copy_block<R: Real>(n: usize, from: &[R; MAX_Z * MAX_Z], to: &mut [R; MAX_Z * MAX_Z]) {
    for a in 0..n {
        to[a * MAX_Z..a * MAX_Z + n].copy_from_slice(&from[a * MAX_Z..a * MAX_Z + n]);
    }
}

/// What one linearly implicit step produces.
#[derive(Debug, Clone, Copy)]
pub struct ImplicitStep<R = f64> {
    /// Coordinates and rates at the step's end.
    pub end: Coords<R>,
    /// The payload's force on the hook at the step's start and end, N.
    pub mount: [V3<R>; 2],
}

impl<const N: usize> ImplicitStep<F64s<N>> {
    /// Lane l.
    #[inline]
    pub fn lane(&self, l: usize) -> ImplicitStep {
        ImplicitStep { end: self.end.lane(l), mount: self.mount.map(|v| v.map(|x| x.0[l])) }
    }
}

/// Cubic Hermite interpolation of the coordinates and rates over a step of `h` from (q0, v0) to
/// (q1, v1), at the fraction `s` ∈ [0, 1]: positions third order, rates second.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn hermite<R: Real>(
    q0: &[R; MAX_Q],
    v0: &[R; MAX_Q],
    q1: &[R; MAX_Q],
    v1: &[R; MAX_Q],
    h: f64,
    s: f64,
    q: &mut [R; MAX_Q],
    v: &mut [R; MAX_Q],
) {
    let (s2, s3) = (s * s, s * s * s);
    let (h00, h10, h01, h11) = (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2);
    let (d00, d10, d01, d11) = (6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s);
    for k in 0..MAX_Q {
        q[k] = q0[k] * h00 + v0[k] * (h * h10) + q1[k] * h01 + v1[k] * (h * h11);
        v[k] = (q0[k] * d00 + q1[k] * d01) / h + v0[k] * d10 + v1[k] * d11;
    }
}

/// Σ_b k[a][b] x[b] over the first `nq` rows and columns, summed as `Iterator::sum` sums.
#[inline(always)]
fn k_times<R: Real>(nq: usize, kk: &[R; MAX_Z * MAX_Z], x: &[R; MAX_Z]) -> [R; MAX_Z] {
    let mut y = [R::zero(); MAX_Z];
    for a in 0..nq {
        let mut acc = R::splat(-0.0);
        for b in 0..nq {
            acc = acc + kk[a * MAX_Z + b] * x[b];
        }
        y[a] = acc;
    }
    y
}

impl ArmModel {
    /// The chambers' gauge pressures at coordinates `q`, `tau` into a step (module docs).
    #[inline(always)]
    fn gauge_at<R: Real>(&self, gas: &GasSpring<R>, q: &[R; MAX_Q], tau: f64, out: &mut [R; MAX_ARM_CHAMBERS]) {
        let zero = R::zero();
        let (mut v, mut dv) = ([zero; MAX_ARM_CHAMBERS], [zero; MAX_ARM_CHAMBERS]);
        self.volumes(q, &[zero; MAX_Q], &mut v, &mut dv);
        for c in 0..self.n_chambers {
            out[c] = gas.p_gauge[c] + gas.rate[c] * tau - gas.stiffness[c] * (v[c] - gas.volume[c]);
        }
    }

    /// The equations of motion at `z`, time t + h, of a step that began at `q0` and `t`: the
    /// pressures of `gas` there, the creep and loss branches advanced to `z`, the external
    /// forces `ext` gives there; their assembly into `a` (its matrix left factored) and the
    /// accelerations (NaN where M is not positive definite).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn at_step_end<R: Real, E: Fn(R, &Coords<R>) -> [V3<R>; MAX_SECTIONS]>(
        &self,
        st: &StateLanes<R>,
        gas: &GasSpring<R>,
        z: &Coords<R>,
        q0: &[R; MAX_Q],
        t: R,
        h: f64,
        decay: &[f64; 2],
        ext: &E,
        a: &mut Assembly<R>,
    ) -> [R; MAX_Z] {
        let mut pg = [R::zero(); MAX_ARM_CHAMBERS];
        self.gauge_at(gas, &z.q, h, &mut pg);
        let adv = InternalAdvance { q0: *q0, h, creep_decay: *decay, loss_decay: (-h / self.loss_tau).exp() };
        let f = ext(t + h, z);
        self.assemble(z, &pg, st, &f, t + h, Some(&adv), a);
        let mut zdd = a.rhs;
        let ok = cholesky(a.n, &mut a.m);
        cholesky_solve(a.n, &a.m, &mut zdd);
        keep(ok, &mut zdd, R::splat(f64::NAN));
        zdd
    }

    /// One linearly implicit (ROS2) step of `h` from `st` at time `t`, the chambers' pressures
    /// following `gas`; `decay` are the creep branches' e^{−h/τ} over `h`. Reads `st` only (the
    /// caller commits the step and advances the internal variables). Returns false when a
    /// matrix is not positive definite (a state gone non-physical); the result is then NaN.
    pub fn implicit_step(&self, st: &ArmState, gas: &GasSpring, t: f64, h: f64, decay: &[f64; 2], out: &mut ImplicitStep) -> bool {
        let ext = |t: f64, z: &Coords| self.external_forces(t, &z.q, &z.qd, &st.hand);
        let mut scratch = StepScratch::zero();
        self.implicit_step_lanes(&Coords::of(st), &StateLanes::of(self, st), gas, t, h, decay, &ext, &mut scratch, out)
    }

    /// [`ArmModel::implicit_step`] from coordinates `z0` with what the equations read of the
    /// state in `st`, the external forces at (t, z) from `ext`, for one arm or, lane by lane, a
    /// pack of arms of this body and one hung structure: the one source of the step. Returns
    /// the lanes whose step succeeded (the others are NaN, as the single arm's would be).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn implicit_step_lanes<R: Real, E: Fn(R, &Coords<R>) -> [V3<R>; MAX_SECTIONS]>(
        &self,
        z0: &Coords<R>,
        st: &StateLanes<R>,
        gas: &GasSpring<R>,
        t: R,
        h: f64,
        decay: &[f64; 2],
        ext: &E,
        scratch: &mut StepScratch<R>,
        out: &mut ImplicitStep<R>,
    ) -> R::Mask {
        let zero = R::zero();
        let nq = self.nq;
        let StepScratch { a1, a2, kk, w, m } = scratch;
        // Stage 1 at the step's start.
        let f1 = ext(t, z0);
        self.assemble(z0, &gas.p_gauge, st, &f1, t, None, a1);
        let n = a1.n;
        let hung = a1.hung;
        let mut cc = [0.0; MAX_Z * MAX_Z];
        self.tangent(&z0.q, &z0.qd, st, &gas.stiffness, h, kk, &mut cc);
        let (gh, g2h2) = (GAMMA * h, GAMMA * GAMMA * h * h);
        copy_block(n, &a1.m, w);
        for a in 0..nq {
            for b in 0..nq {
                let at = a * MAX_Z + b;
                w[at] = w[at] + (kk[at] * g2h2 + gh * cc[at]);
            }
        }
        let mut v0 = [zero; MAX_Z];
        v0[..nq].copy_from_slice(&z0.qd[..nq]);
        v0[nq..nq + 2].copy_from_slice(&z0.thd);
        if hung {
            let mut zdd = a1.rhs;
            copy_block(n, &a1.m, m);
            let ok = cholesky(n, m);
            cholesky_solve(n, m, &mut zdd);
            keep(ok, &mut zdd, R::splat(f64::NAN));
            out.mount[0] = a1.mount(&zdd);
        } else {
            out.mount[0] = [zero; 3];
        }
        // (M + γhC + γ²h²K) k_ż = F − γhK ż for the first stage (M r_ż = F, r_z = ż).
        let kv0 = k_times(nq, kk, &v0);
        let mut kv1 = [zero; MAX_Z];
        for a in 0..n {
            kv1[a] = a1.rhs[a] - kv0[a] * gh;
        }
        let w_ok = cholesky(n, w);
        cholesky_solve(n, w, &mut kv1);
        let mut kq1 = [zero; MAX_Z];
        for a in 0..n {
            kq1[a] = v0[a] + kv1[a] * gh;
        }
        // Stage 2 at y + h k₁, time t + h.
        let mut z2 = *z0;
        for a in 0..nq {
            z2.q[a] = z2.q[a] + kq1[a] * h;
            z2.qd[a] = z2.qd[a] + kv1[a] * h;
        }
        if hung {
            for a in 0..2 {
                z2.th[a] = z2.th[a] + kq1[nq + a] * h;
                z2.thd[a] = z2.thd[a] + kv1[nq + a] * h;
            }
        }
        let zdd = self.at_step_end(st, gas, &z2, &z0.q, t, h, decay, ext, a2);
        // r = f(y + h k₁) − 2 k₁; the second stage's right-hand side is M r_ż − γhK r_z.
        let (mut rq2, mut rv) = ([zero; MAX_Z], [zero; MAX_Z]);
        for a in 0..n {
            let v2 = if a < nq { z2.qd[a] } else { z2.thd[a - nq] };
            rq2[a] = v2 - kq1[a] * 2.0;
            rv[a] = zdd[a] - kv1[a] * 2.0;
        }
        let krq = k_times(nq, kk, &rq2);
        let mut kv2 = [zero; MAX_Z];
        for a in 0..n {
            let mut mrv = R::splat(-0.0);
            for b in 0..n {
                mrv = mrv + a1.m[a * MAX_Z + b] * rv[b];
            }
            kv2[a] = mrv - krq[a] * gh;
        }
        cholesky_solve(n, w, &mut kv2);
        // y_{n+1} = y_n + h (3/2 k₁ + 1/2 k₂), k₂ = (r_z + γh k_ż, k_ż).
        let mut end = *z0;
        for a in 0..n {
            let kq2 = rq2[a] + kv2[a] * gh;
            let dq = (kq1[a] * 1.5 + kq2 * 0.5) * h;
            let dv = (kv1[a] * 1.5 + kv2[a] * 0.5) * h;
            if a < nq {
                end.q[a] = end.q[a] + dq;
                end.qd[a] = end.qd[a] + dv;
            } else {
                end.th[a - nq] = end.th[a - nq] + dq;
                end.thd[a - nq] = end.thd[a - nq] + dv;
            }
        }
        // A lane whose step matrix is not positive definite ends in NaN with no hook force.
        let nan = R::splat(f64::NAN);
        keep(w_ok, &mut end.q, nan);
        keep(w_ok, &mut end.qd, nan);
        keep(w_ok, &mut end.th, nan);
        keep(w_ok, &mut end.thd, nan);
        out.end = end;
        out.mount[1] = [zero; 3];
        if hung {
            // The hook force at the step's end, from the accelerations there (the second stage's
            // point is only a first-order estimate of the end, and off in the stiff modes).
            let zdd = self.at_step_end(st, gas, &end, &z0.q, t, h, decay, ext, a2);
            out.mount[1] = a2.mount(&zdd);
            keep(w_ok, &mut out.mount[1], zero);
        }
        let mut ok = w_ok;
        for x in end.q.iter().chain(&end.qd) {
            ok = ok & x.finite();
        }
        ok
    }
}

/// The external forces at the section ends at (t, z), lane by lane.
pub(crate) trait ExternalForces<R>: Fn(R, &Coords<R>) -> [V3<R>; MAX_SECTIONS] {}
impl<R, E: Fn(R, &Coords<R>) -> [V3<R>; MAX_SECTIONS]> ExternalForces<R> for E {}

impl ArmModel {
    /// [`ArmModel::implicit_step_lanes`] over a pack of N arms, compiled for the instruction
    /// set [`crate::isa::detected`] returns (the same bits on each).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn implicit_step_pack<const N: usize, E: ExternalForces<F64s<N>>>(
        &self,
        z0: &Coords<F64s<N>>,
        st: &StateLanes<F64s<N>>,
        gas: &GasSpring<F64s<N>>,
        t: F64s<N>,
        h: f64,
        decay: &[f64; 2],
        ext: &E,
        scratch: &mut StepScratch<F64s<N>>,
        out: &mut ImplicitStep<F64s<N>>,
    ) -> Lanes<N> {
        match crate::isa::detected() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX-512F, AVX2 and FMA (detected).
            crate::isa::Isa::Avx512 => unsafe { self.implicit_step_avx512(z0, st, gas, t, h, decay, ext, scratch, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX2 and FMA (detected).
            crate::isa::Isa::Avx2 => unsafe { self.implicit_step_avx2(z0, st, gas, t, h, decay, ext, scratch, out) },
            _ => self.implicit_step_lanes(z0, st, gas, t, h, decay, ext, scratch, out),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    fn implicit_step_avx2<const N: usize, E: ExternalForces<F64s<N>>>(
        &self,
        z0: &Coords<F64s<N>>,
        st: &StateLanes<F64s<N>>,
        gas: &GasSpring<F64s<N>>,
        t: F64s<N>,
        h: f64,
        decay: &[f64; 2],
        ext: &E,
        scratch: &mut StepScratch<F64s<N>>,
        out: &mut ImplicitStep<F64s<N>>,
    ) -> Lanes<N> {
        self.implicit_step_lanes(z0, st, gas, t, h, decay, ext, scratch, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    fn implicit_step_avx512<const N: usize, E: ExternalForces<F64s<N>>>(
        &self,
        z0: &Coords<F64s<N>>,
        st: &StateLanes<F64s<N>>,
        gas: &GasSpring<F64s<N>>,
        t: F64s<N>,
        h: f64,
        decay: &[f64; 2],
        ext: &E,
        scratch: &mut StepScratch<F64s<N>>,
        out: &mut ImplicitStep<F64s<N>>,
    ) -> Lanes<N> {
        self.implicit_step_lanes(z0, st, gas, t, h, decay, ext, scratch, out)
    }
}
