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

use super::inertia::{Assembly, Coords, InternalAdvance, MAX_Z};
use super::kinematics::V3;
use super::linalg::{solve_spd, solve_spd_twice};
use super::{ArmModel, ArmState, MAX_BELLOWS, MAX_Q, MAX_SECTIONS};

/// γ of ROS2, 1 − 1/√2 (module docs).
const GAMMA: f64 = 1.0 - std::f64::consts::FRAC_1_SQRT_2;

/// Most chambers an arm can have.
const MAX_ARM_CHAMBERS: usize = MAX_SECTIONS * MAX_BELLOWS;

/// The chambers' pressures over a mechanics step, linearised at its start (module docs).
#[derive(Debug, Clone, Copy)]
pub struct GasSpring<'a> {
    /// Gauge pressures at the step's start, Pa.
    pub p_gauge: &'a [f64],
    /// Their rate from the flows at fixed volume, Pa/s.
    pub rate: &'a [f64],
    /// −∂p/∂V of a fast compression, κ p/V (κ = γ for a chamber exchanging heat slowly, the
    /// polytropic exponent otherwise), Pa/m³.
    pub stiffness: &'a [f64],
    /// Variable volumes at the step's start, m³.
    pub volume: &'a [f64],
}

/// What one linearly implicit step produces.
#[derive(Debug, Clone, Copy)]
pub struct ImplicitStep {
    /// Coordinates and rates at the step's end.
    pub end: Coords,
    /// The payload's force on the hook at the step's start and end, N.
    pub mount: [V3; 2],
}

/// Cubic Hermite interpolation of the coordinates and rates over a step of `h` from (q0, v0) to
/// (q1, v1), at the fraction `s` ∈ [0, 1]: positions third order, rates second.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn hermite(
    q0: &[f64; MAX_Q],
    v0: &[f64; MAX_Q],
    q1: &[f64; MAX_Q],
    v1: &[f64; MAX_Q],
    h: f64,
    s: f64,
    q: &mut [f64; MAX_Q],
    v: &mut [f64; MAX_Q],
) {
    let (s2, s3) = (s * s, s * s * s);
    let (h00, h10, h01, h11) = (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2);
    let (d00, d10, d01, d11) = (6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s);
    for k in 0..MAX_Q {
        q[k] = h00 * q0[k] + h * h10 * v0[k] + h01 * q1[k] + h * h11 * v1[k];
        v[k] = (d00 * q0[k] + d01 * q1[k]) / h + d10 * v0[k] + d11 * v1[k];
    }
}

impl ArmModel {
    /// The chambers' gauge pressures at coordinates `q`, `tau` into a step (module docs).
    #[inline]
    fn gauge_at(&self, gas: &GasSpring, q: &[f64; MAX_Q], tau: f64, out: &mut [f64; MAX_ARM_CHAMBERS]) {
        let (mut v, mut dv) = ([0.0; MAX_ARM_CHAMBERS], [0.0; MAX_ARM_CHAMBERS]);
        self.volumes(q, &[0.0; MAX_Q], &mut v, &mut dv);
        for c in 0..self.n_chambers {
            out[c] = gas.p_gauge[c] + tau * gas.rate[c] - gas.stiffness[c] * (v[c] - gas.volume[c]);
        }
    }

    /// The equations of motion at `z`, time t + h, of a step that began at `q0` and `t`: the
    /// pressures of `gas` there, the creep and loss branches advanced to `z`; their assembly
    /// and the accelerations (NaN when M is not positive definite).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn at_step_end(
        &self,
        st: &ArmState,
        gas: &GasSpring,
        z: &Coords,
        q0: &[f64; MAX_Q],
        t: f64,
        h: f64,
        decay: &[f64; 2],
    ) -> (Assembly, [f64; MAX_Z]) {
        let mut pg = [0.0; MAX_ARM_CHAMBERS];
        self.gauge_at(gas, &z.q, h, &mut pg);
        let adv = InternalAdvance { q0: *q0, h, creep_decay: *decay, loss_decay: (-h / self.loss_tau).exp() };
        let f = self.external_forces(t + h, &z.q, &z.qd, &st.hand);
        let mut a = Assembly::ZERO;
        self.assemble(z, &pg, st, &f, t + h, Some(&adv), &mut a);
        let mut zdd = a.rhs;
        if !solve_spd(a.n, &a.m, &mut zdd) {
            zdd = [f64::NAN; MAX_Z];
        }
        (a, zdd)
    }

    /// One linearly implicit (ROS2) step of `h` from `st` at time `t`, the chambers' pressures
    /// following `gas`; `decay` are the creep branches' e^{−h/τ} over `h`. Reads `st` only (the
    /// caller commits the step and advances the internal variables). Returns false when a
    /// matrix is not positive definite (a state gone non-physical); the result is then NaN.
    pub fn implicit_step(&self, st: &ArmState, gas: &GasSpring, t: f64, h: f64, decay: &[f64; 2], out: &mut ImplicitStep) -> bool {
        let nq = self.nq;
        let z0 = Coords::of(st);
        let mut pg = [0.0; MAX_ARM_CHAMBERS];
        pg[..self.n_chambers].copy_from_slice(&gas.p_gauge[..self.n_chambers]);
        // Stage 1 at the step's start.
        let mut a1 = Assembly::ZERO;
        let f1 = self.external_forces(t, &z0.q, &z0.qd, &st.hand);
        self.assemble(&z0, &pg, st, &f1, t, None, &mut a1);
        let n = a1.n;
        let hung = a1.hung();
        let (mut kk, mut cc) = ([0.0; MAX_Z * MAX_Z], [0.0; MAX_Z * MAX_Z]);
        self.tangent(st, gas.stiffness, h, &mut kk, &mut cc);
        let (gh, g2h2) = (GAMMA * h, GAMMA * GAMMA * h * h);
        let mut w = a1.m;
        for a in 0..nq {
            for b in 0..nq {
                w[a * MAX_Z + b] += gh * cc[a * MAX_Z + b] + g2h2 * kk[a * MAX_Z + b];
            }
        }
        let mut v0 = [0.0; MAX_Z];
        v0[..nq].copy_from_slice(&z0.qd[..nq]);
        v0[nq..nq + 2].copy_from_slice(&z0.thd);
        let k_times = |x: &[f64; MAX_Z]| -> [f64; MAX_Z] {
            let mut y = [0.0; MAX_Z];
            for a in 0..nq {
                y[a] = (0..nq).map(|b| kk[a * MAX_Z + b] * x[b]).sum();
            }
            y
        };
        if hung {
            let mut zdd = a1.rhs;
            if !solve_spd(n, &a1.m, &mut zdd) {
                zdd = [f64::NAN; MAX_Z];
            }
            out.mount[0] = a1.mount(&zdd);
        } else {
            out.mount[0] = [0.0; 3];
        }
        // (M + γhC + γ²h²K) k_ż = F − γhK ż for the first stage (M r_ż = F, r_z = ż).
        let kv0 = k_times(&v0);
        let mut kv1 = [0.0; MAX_Z];
        for a in 0..n {
            kv1[a] = a1.rhs[a] - gh * kv0[a];
        }
        let mut kq1 = [0.0; MAX_Z];
        let mut rq2 = [0.0; MAX_Z];
        let kv2 = solve_spd_twice(n, &w, &mut kv1, |kv1| {
            for a in 0..n {
                kq1[a] = v0[a] + gh * kv1[a];
            }
            // Stage 2 at y + h k₁, time t + h.
            let mut z2 = z0;
            for a in 0..nq {
                z2.q[a] += h * kq1[a];
                z2.qd[a] += h * kv1[a];
            }
            if hung {
                for a in 0..2 {
                    z2.th[a] += h * kq1[nq + a];
                    z2.thd[a] += h * kv1[nq + a];
                }
            }
            let (_, zdd) = self.at_step_end(st, gas, &z2, &z0.q, t, h, decay);
            // r = f(y + h k₁) − 2 k₁; the second stage's right-hand side is M r_ż − γhK r_z.
            let mut rv = [0.0; MAX_Z];
            for a in 0..n {
                let v2 = if a < nq { z2.qd[a] } else { z2.thd[a - nq] };
                rq2[a] = v2 - 2.0 * kq1[a];
                rv[a] = zdd[a] - 2.0 * kv1[a];
            }
            let krq = k_times(&rq2);
            let mut rhs = [0.0; MAX_Z];
            for a in 0..n {
                let mrv: f64 = (0..n).map(|b| a1.m[a * MAX_Z + b] * rv[b]).sum();
                rhs[a] = mrv - gh * krq[a];
            }
            rhs
        });
        out.mount[1] = [0.0; 3];
        let Some(kv2) = kv2 else {
            out.end = Coords { q: [f64::NAN; MAX_Q], qd: [f64::NAN; MAX_Q], th: [f64::NAN; 2], thd: [f64::NAN; 2] };
            return false;
        };
        // y_{n+1} = y_n + h (3/2 k₁ + 1/2 k₂), k₂ = (r_z + γh k_ż, k_ż).
        let mut end = z0;
        for a in 0..n {
            let kq2 = rq2[a] + gh * kv2[a];
            let dq = h * (1.5 * kq1[a] + 0.5 * kq2);
            let dv = h * (1.5 * kv1[a] + 0.5 * kv2[a]);
            if a < nq {
                end.q[a] += dq;
                end.qd[a] += dv;
            } else {
                end.th[a - nq] += dq;
                end.thd[a - nq] += dv;
            }
        }
        out.end = end;
        if hung {
            // The hook force at the step's end, from the accelerations there (the second stage's
            // point is only a first-order estimate of the end, and off in the stiff modes).
            let (a, zdd) = self.at_step_end(st, gas, &end, &z0.q, t, h, decay);
            out.mount[1] = a.mount(&zdd);
        }
        end.q.iter().chain(&end.qd).all(|x| x.is_finite())
    }
}
