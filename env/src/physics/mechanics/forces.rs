//! The arm's generalised forces: the bellows' tensions (springs, creep, loss, slip, damping,
//! pressure) by virtual work, their tangent for the implicit step, gravity and the external
//! forces (pulses, the hand) at the section ends, the internal variables' update, and the static
//! equilibrium and energy built from them.

use super::*;
use crate::lanes::{F64s, Real};

/// Segments an arm can have.
pub(crate) const MAX_SEGMENTS: usize = MAX_SECTIONS * MAX_BELLOWS;

/// What the equations of motion read of an arm's state besides its coordinates: the bellows'
/// internal variables and what hangs on the hook; for one arm (`f64`) or lane by lane for a pack
/// of arms of one body that hang the same structure (a body or none, its swing in one chart).
#[derive(Debug, Clone, Copy)]
pub(crate) struct StateLanes<R = f64> {
    /// Creep branch lengths, `[segment][branch]`.
    pub creep: [R; 2 * MAX_SEGMENTS],
    /// Loss branch lengths.
    pub loss: [R; MAX_SEGMENTS],
    /// Slip element anchors, `[segment][element]`.
    pub slip: [R; 2 * MAX_SEGMENTS],
    /// Material drift per segment.
    pub drift: [R; MAX_SEGMENTS],
    /// The hung body's mass, kg.
    pub body_kg: R,
    /// The hand-over's start weight, kg.
    pub from_kg: R,
    /// The attached payload (the hand-over's end weight), kg.
    pub payload_kg: R,
    /// The hand-over's start, s.
    pub t0_s: R,
    /// Whether a body hangs.
    pub hung: bool,
    /// The swing's chart.
    pub chart: u8,
}

impl<R: Real> StateLanes<R> {
    #[inline(always)]
    fn empty(hung: bool, chart: u8) -> Self {
        let z = R::zero();
        Self {
            creep: [z; 2 * MAX_SEGMENTS],
            loss: [z; MAX_SEGMENTS],
            slip: [z; 2 * MAX_SEGMENTS],
            drift: [z; MAX_SEGMENTS],
            body_kg: z,
            from_kg: z,
            payload_kg: z,
            t0_s: z,
            hung,
            chart,
        }
    }
}

impl StateLanes {
    /// One arm's.
    #[inline]
    pub(crate) fn of(arm: &ArmModel, st: &ArmState) -> Self {
        let n = arm.s * arm.nb;
        let mut out = Self::empty(st.load.body_kg > 0.0, st.load.chart);
        out.creep[..2 * n].copy_from_slice(&st.creep[..2 * n]);
        out.slip[..2 * n].copy_from_slice(&st.slip[..2 * n]);
        out.loss[..n].copy_from_slice(&st.loss[..n]);
        out.drift[..n].copy_from_slice(&st.drift[..n]);
        (out.body_kg, out.from_kg, out.payload_kg, out.t0_s) = (st.load.body_kg, st.load.from_kg, st.payload_kg, st.load.t0_s);
        out
    }
}

impl<const N: usize> StateLanes<F64s<N>> {
    /// Lane l from `states[l]`: arms of one body, all hanging a body in `chart` or none.
    pub(crate) fn gather(arm: &ArmModel, states: &[&ArmState; N]) -> Self {
        let n = arm.s * arm.nb;
        let mut out = Self::empty(states[0].load.body_kg > 0.0, states[0].load.chart);
        for (l, st) in states.iter().enumerate() {
            for k in 0..2 * n {
                out.creep[k].0[l] = st.creep[k];
                out.slip[k].0[l] = st.slip[k];
            }
            for k in 0..n {
                out.loss[k].0[l] = st.loss[k];
                out.drift[k].0[l] = st.drift[k];
            }
            out.body_kg.0[l] = st.load.body_kg;
            out.from_kg.0[l] = st.load.from_kg;
            out.payload_kg.0[l] = st.payload_kg;
            out.t0_s.0[l] = st.load.t0_s;
        }
        out
    }
}

impl ArmModel {
    /// The external forces at each section end at time t (sums of the active pulses), N.
    #[inline]
    pub fn end_forces(&self, t: f64) -> [V3; MAX_SECTIONS] {
        use std::f64::consts::PI;
        let mut f = [[0.0; 3]; MAX_SECTIONS];
        for &Pulse { t0_s: t0, duration_s: d, ramp_s: ramp, peak_n: peak, end } in &self.pulses {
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

    pub(super) fn hand_force(&self, m: &hand::Move, t: f64, q: &[f64; MAX_Q], qd: &[f64; MAX_Q], hand_st: &hand::HandState) -> V3 {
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
        self.write_bellows_forces(q, qd, p_gauge, st, out);
        self.add_field_forces(q, st.payload_kg, f_ends, out);
    }

    /// The bellows' generalised forces (elastic, damping, creep, slip, pressure) into `out`
    /// (overwritten).
    #[inline]
    pub fn write_bellows_forces(&self, q: &[f64; MAX_Q], qd: &[f64; MAX_Q], p_gauge: &[f64], st: &ArmState, out: &mut [f64; MAX_Q]) {
        let mut pg = [0.0; MAX_SEGMENTS];
        pg[..self.n_chambers].copy_from_slice(&p_gauge[..self.n_chambers]);
        self.bellows_forces(q, qd, &pg, &StateLanes::of(self, st), None, out);
    }

    /// [`ArmModel::write_bellows_forces`] at a stage of a step whose start `adv` describes: the
    /// creep and loss branches relaxed from their values at the step's start to the stage, with
    /// each segment's length moving linearly from its start value to its value at `q` (the
    /// exact update [`ArmModel::update_internal`] applies at the step's end), so the branch
    /// forces are those of the state the step is heading to. The slip elements need nothing:
    /// a clamped force of a stale anchor is the projected anchor's force.
    #[inline]
    pub fn write_bellows_forces_advanced(
        &self,
        q: &[f64; MAX_Q],
        qd: &[f64; MAX_Q],
        p_gauge: &[f64],
        st: &ArmState,
        adv: &inertia::InternalAdvance,
        out: &mut [f64; MAX_Q],
    ) {
        let mut pg = [0.0; MAX_SEGMENTS];
        pg[..self.n_chambers].copy_from_slice(&p_gauge[..self.n_chambers]);
        self.bellows_forces(q, qd, &pg, &StateLanes::of(self, st), Some(adv), out);
    }

    /// The bellows' generalised forces into `out` (overwritten), lane by lane; `adv` as for
    /// [`ArmModel::write_bellows_forces_advanced`].
    #[inline(always)]
    pub(super) fn bellows_forces<R: Real>(
        &self,
        q: &[R; MAX_Q],
        qd: &[R; MAX_Q],
        p_gauge: &[R; MAX_SEGMENTS],
        st: &StateLanes<R>,
        adv: Option<&inertia::InternalAdvance<R>>,
        out: &mut [R; MAX_Q],
    ) {
        *out = [R::zero(); MAX_Q];
        for si in 0..self.s {
            let (l, u, v) = (3 * si, 3 * si + 1, 3 * si + 2);
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let (a, b) = (self.radius[si] * self.cos_t[i], self.radius[si] * self.sin_t[i]);
                let lam = q[l] - q[u] * a - q[v] * b;
                let lamd = qd[l] - qd[u] * a - qd[v] * b;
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
                let tension = (R::splat(1.0) - st.drift[j]) * sg.law.force(lam - sg.l0)
                    + lamd * sg.damping
                    + (lam - c0) * sg.creep_k[0]
                    + (lam - c1) * sg.creep_k[1]
                    + (lam - xl) * sg.loss_k
                    + slip_force(sg.slip_k, sg.slip_f[0], lam, st.slip[k])
                    + slip_force(sg.slip_k, sg.slip_f[1], lam, st.slip[k + 1])
                    - p_gauge[sg.chamber] * sg.area;
                // Q = −F ∂λ/∂q with ∂λ/∂(l, u, v) = (1, −a, −b).
                out[l] = out[l] - tension;
                out[u] = out[u] + tension * a;
                out[v] = out[v] + tension * b;
            }
        }
    }

    /// The bellows' tangent stiffness and damping in q at coordinates (q, q̇) with the internal
    /// variables `st`, for a step of `h`: each segment's spring slope (the stiffest within the step's reach), its creep and loss branches (their
    /// springs as the exact update over `h` sees them, k (τ/h)(1 − e^{−h/τ})) and its slip
    /// elements while stuck, along ∂λ/∂q = (1, −a, −b), plus each chamber's gas spring
    /// `gas_stiffness[c]` (Pa/m³, −∂p/∂V) along ∂V_c/∂q = Σ A ∂λ/∂q. `k` and `c` are written in
    /// the first `nq` rows and columns (row stride [`MAX_Z`]; the rest is not written; the
    /// damping `c` is the model's own, the same in every lane).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn tangent<R: Real>(
        &self,
        q: &[R; MAX_Q],
        qd: &[R; MAX_Q],
        st: &StateLanes<R>,
        gas_stiffness: &[R; MAX_SEGMENTS],
        h: f64,
        k: &mut [R; MAX_Z * MAX_Z],
        c: &mut [f64; MAX_Z * MAX_Z],
    ) {
        let nq = self.nq;
        for a in 0..nq {
            k[a * MAX_Z..a * MAX_Z + nq].fill(R::zero());
        }
        *c = [0.0; MAX_Z * MAX_Z];
        let relaxed = |tau: f64| if tau.is_finite() { -(tau / h) * (-h / tau).exp_m1() } else { 1.0 };
        let (r0, r1, rl) = (relaxed(self.creep_tau[0]), relaxed(self.creep_tau[1]), relaxed(self.loss_tau));
        let mut dv = [[0.0; MAX_Q]; MAX_SEGMENTS];
        for si in 0..self.s {
            for i in 0..self.nb {
                let sg = &self.seg[si][i];
                let (a, b) = (self.radius[si] * self.cos_t[i], self.radius[si] * self.sin_t[i]);
                let lam = self.segment_length(q, si, i);
                let lamd = qd[3 * si] - qd[3 * si + 1] * a - qd[3 * si + 2] * b;
                let j = (si * self.nb + i) * 2;
                // The spring's stiffest slope within its reach over the step (|λ̇| h and the limits'
                // engagement width): a hard limit the segment may meet during the step is in the
                // matrix before it engages, so the step is implicit in it (a W-method takes any
                // matrix; a stiffer one only damps that direction more).
                let (x, reach) = (lam - sg.l0, lamd.abs() * h + sg.law.w_l);
                let spring = sg.law.stiffness(x).max(sg.law.stiffness(x - reach)).max(sg.law.stiffness(x + reach));
                let mut kt = (R::splat(1.0) - st.drift[si * self.nb + i]) * spring
                    + sg.creep_k[0] * r0
                    + sg.creep_k[1] * r1
                    + if sg.loss_k > 0.0 { sg.loss_k * rl } else { 0.0 };
                if sg.slip_k > 0.0 {
                    for e in 0..2 {
                        let stuck = ((lam - st.slip[j + e]) * sg.slip_k).abs().lt(R::splat(sg.slip_f[e]));
                        kt = R::select(stuck, kt + sg.slip_k, kt);
                    }
                }
                let g = [1.0, -a, -b];
                for x in 0..3 {
                    dv[sg.chamber][3 * si + x] += sg.area * g[x];
                    for y in 0..3 {
                        let at = (3 * si + x) * MAX_Z + 3 * si + y;
                        k[at] = k[at] + kt * g[x] * g[y];
                        c[at] += sg.damping * g[x] * g[y];
                    }
                }
            }
        }
        for (ch, dvc) in dv.iter().enumerate().take(self.n_chambers) {
            let kg = gas_stiffness[ch];
            for x in 0..nq {
                if dvc[x] == 0.0 {
                    continue;
                }
                for y in 0..nq {
                    k[x * MAX_Z + y] = k[x * MAX_Z + y] + kg * dvc[x] * dvc[y];
                }
            }
        }
    }

    /// Adds gravity and the external point forces: V = −Σ_j f_j · x_j over the section ends,
    /// differentiated through the chain with a backward recursion (w_{t−1} = W_t p_t + R_t w_t).
    #[inline]
    pub(super) fn add_field_forces(&self, q: &[f64; MAX_Q], m_p: f64, f_ends: &[V3; MAX_SECTIONS], out: &mut [f64; MAX_Q]) {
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
