//! Mechanics against closed forms: the paper's Eq. 5 for linear springs, virtual work = −∇V,
//! and the spring law along the axis.

use super::*;

fn arm(p: ArmParams) -> ArmModel {
    let n = match p.chamber_span {
        ChamberSpan::AllSections => p.bellows_per_section,
        ChamberSpan::OwnSection => p.bellows_per_section * p.sections,
    };
    ArmModel::new(&p, &PayloadParams::default(), &TipForceParams::default(), &hand::HandParams::default(), n, 1e-4, Integrator::Heun)
        .unwrap()
}

/// The paper's idealisation: linear springs, no limits, no gravity, no spread, no hysteresis.
fn ideal(sections: usize) -> ArmParams {
    ArmParams {
        sections,
        stiffness_extension_n_m: 540.0,
        limit_stiffness_n_m: 0.0,
        min_length_m: 0.01,
        max_length_m: 2.0,
        spread_stiffness: 0.0,
        spread_area: 0.0,
        spread_length_m: 0.0,
        slip_force_small_n: 0.0,
        slip_force_large_n: 0.0,
        gravity_m_s2: 0.0,
        ..ArmParams::default()
    }
}

/// ExtenSA Eq. 5: α = √(Φc² + Φs²)/C1, β = atan2(Φs, Φc) − π, L = R Φp/(2 C1) + l0 with
/// C1 = N k R/(2A); the virtual-work model with linear springs reproduces it exactly, for one
/// section and for a chain of three.
#[test]
fn linear_springs_reproduce_paper_eq5() {
    for sections in [1, 3] {
        let p = ideal(sections);
        let m = arm(p.clone());
        let pressures = [30e3, 12e3, -8e3, -20e3, -5e3, 18e3];
        let q = m.equilibrium(&m.rest_q(), &pressures, 0.0, &[[0.0; 3]; MAX_SECTIONS]);
        let mut st = m.init_state(&[0.0; 6], None);
        st.q = q;
        let pose = m.pose(&st);
        let (a, k, r, n) = (p.effective_area_cm2 * 1e-4, p.stiffness_compression_n_m, p.radius_m, 6.0);
        let c1 = n * k * r / (2.0 * a);
        let (mut pc, mut ps, mut pp) = (0.0, 0.0, 0.0);
        for (i, pi) in pressures.iter().enumerate() {
            let th = std::f64::consts::TAU * i as f64 / 6.0;
            pc += pi * th.cos();
            ps += pi * th.sin();
            pp += pi;
        }
        let alpha = (pc * pc + ps * ps).sqrt() / c1;
        let mut beta = ps.atan2(pc) - std::f64::consts::PI;
        if beta <= -std::f64::consts::PI {
            beta += std::f64::consts::TAU;
        }
        let length = r * pp / (2.0 * c1) + p.free_length_m;
        assert!((pose.alpha - alpha).abs() < 1e-6, "{sections} sections: α {} vs Eq. 5 {}", pose.alpha, alpha);
        assert!((pose.beta - beta).abs() < 1e-6, "β {} vs {}", pose.beta, beta);
        assert!((pose.length - length).abs() < 1e-7, "L {} vs {}", pose.length, length);
    }
}

#[test]
fn equal_pressures_do_not_bend_and_follow_the_spring_law() {
    let mut p = ideal(3);
    p.stiffness_extension_n_m = 5000.0;
    let m = arm(p.clone());
    for gauge in [-60e3, -20e3, 0.0, 40e3, 120e3] {
        let q = m.equilibrium(&m.rest_q(), &[gauge; 6], 0.0, &[[0.0; 3]; MAX_SECTIONS]);
        let mut st = m.init_state(&[0.0; 6], None);
        st.q = q;
        let pose = m.pose(&st);
        assert!(pose.alpha < 1e-9, "equal pressures bend by {}", pose.alpha);
        // Per bellows: P A = F(L − l0) with the asymmetric law of the whole bellows.
        let f = gauge * p.effective_area_cm2 * 1e-4;
        let x = pose.length - p.free_length_m;
        let law = m.seg[0][0].law;
        let f_model = law.force(x / 3.0);
        assert!((f_model - f).abs() < 1e-6 * (1.0 + f.abs()), "P = {gauge}: spring {f_model} vs pressure {f}");
    }
}

/// The generalised forces are −∂V/∂q of the energy (elastic + gravity + held pressure) at
/// bent poses with payload, and the tip force does virtual work F · ∂x_tip/∂q.
#[test]
fn generalised_forces_are_the_energy_gradient() {
    let m = arm(ArmParams::default());
    let pressures = [40e3, -10e3, 5e3, 25e3, 60e3, -30e3];
    let mut st = m.init_state(&[0.0; 6], None);
    st.payload_kg = 0.7;
    st.load.body_kg = 0.7;
    let mut q = m.rest_q();
    q[1] = 0.3;
    q[2] = -0.2;
    q[4] = 0.5;
    q[5] = 0.1;
    q[7] = -0.2;
    q[8] = 0.6;
    q[3] += 0.01;
    st.q = q;
    m.relax_internal(&mut st);
    // Perturb internal variables so creep and slip forces are non-zero (but slip not saturated).
    for (k, c) in st.creep.iter_mut().enumerate() {
        *c += 1e-3 * ((k % 3) as f64 - 1.0);
    }
    let mut qf = [0.0; MAX_Q];
    m.forces(&st.q, &[0.0; MAX_Q], &pressures, &st, &[[0.0; 3]; MAX_SECTIONS], &mut qf);
    let h = 1e-7;
    for k in 0..m.nq {
        let mut sp = st.clone();
        let mut sm = st.clone();
        sp.q[k] += h;
        sm.q[k] -= h;
        let grad = (m.energy(&sp, &pressures) - m.energy(&sm, &pressures)) / (2.0 * h);
        assert!((qf[k] + grad).abs() < 1e-4 * (1.0 + grad.abs()), "q[{k}]: Q = {} vs −∂V/∂q = {}", qf[k], -grad);
    }
    let f = [3.0, -2.0, 1.5];
    let mut qt = [0.0; MAX_Q];
    m.forces(&st.q, &[0.0; MAX_Q], &pressures, &st, &ArmModel::tip_only(&f, m.s), &mut qt);
    for k in 0..m.nq {
        let mut sp = st.clone();
        let mut sm = st.clone();
        sp.q[k] += h;
        sm.q[k] -= h;
        let (tp, tm) = (m.pose(&sp).tip, m.pose(&sm).tip);
        let work: f64 = (0..3).map(|d| f[d] * (tp[d] - tm[d]) / (2.0 * h)).sum();
        assert!((qt[k] - qf[k] - work).abs() < 1e-6, "tip force q[{k}]: {} vs {work}", qt[k] - qf[k]);
    }
}

/// A payload at the tip of a bent, hanging arm bends the sections unequally: the moment of the
/// weight grows toward the base, so the proximal section straightens most.
#[test]
fn tip_load_bends_sections_unequally() {
    let m = arm(ArmParams { spread_stiffness: 0.0, spread_area: 0.0, spread_length_m: 0.0, ..ArmParams::default() });
    let pressures = [30e3, 15e3, -15e3, -30e3, -15e3, 15e3];
    let free = m.equilibrium(&m.rest_q(), &pressures, 0.0, &[[0.0; 3]; MAX_SECTIONS]);
    let loaded = m.equilibrium(&free, &pressures, 1.0, &[[0.0; 3]; MAX_SECTIONS]);
    let bend = |q: &[f64; MAX_Q], s: usize| (q[3 * s + 1].powi(2) + q[3 * s + 2].powi(2)).sqrt();
    let (b0, b2) = (bend(&free, 0) - bend(&loaded, 0), bend(&free, 2) - bend(&loaded, 2));
    assert!(b0 > 0.0 && b2 > 0.0, "the load straightens every section");
    assert!(b0 > 1.5 * b2, "proximal section loses {b0:.4} rad, distal {b2:.4} rad");
}

#[test]
fn volumes_follow_bellows_lengths() {
    let m = arm(ArmParams::default());
    let mut q = m.rest_q();
    q[1] = 0.4;
    let (mut v, mut dv) = ([0.0; 6], [0.0; 6]);
    let qd = [0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    m.volumes(&q, &qd, &mut v, &mut dv);
    let lengths: f64 = (0..3).map(|s| m.segment_length(&q, s, 0)).sum();
    assert!((v[0] - m.seg[0][0].area * lengths).abs() < 1e-12);
    assert!((dv[0] + m.seg[0][0].area * m.radius[0] * 0.1).abs() < 1e-12, "bending toward θ = 0 shortens bellows 0");
    assert!(dv[3] > 0.0);
}

/// Force pulses: a half-sine F sin(π τ/d), and a held push whose raised-cosine ramps reach the
/// plateau after the ramp time; ramps longer than half the duration are refused.
#[test]
fn tip_pulses_are_half_sines_or_held_pushes() {
    let pulse = |ramp_s: f64| TipPulse { t_s: 1.0, duration_s: 4.0, ramp_s, force_n: vec![2.0, 0.0, 0.0], section: 0 };
    let make = |ramp_s: f64| {
        ArmModel::new(
            &ArmParams::default(),
            &PayloadParams::default(),
            &TipForceParams { pulses: vec![pulse(ramp_s)] },
            &hand::HandParams::default(),
            6,
            1e-4,
            Integrator::Heun,
        )
    };
    let sine = make(0.0).unwrap();
    let last = ArmParams::default().sections - 1;
    assert_eq!(sine.end_forces(0.5)[last][0], 0.0);
    assert!((sine.end_forces(3.0)[last][0] - 2.0).abs() < 1e-12, "peak at mid-pulse");
    assert!((sine.end_forces(2.0)[last][0] - 2.0 * (std::f64::consts::PI / 4.0).sin()).abs() < 1e-12);
    let held = make(1.0).unwrap();
    assert!((held.end_forces(1.5)[last][0] - 1.0).abs() < 1e-12, "half-way up the ramp: half the force");
    for t in [2.0, 2.5, 3.5, 4.0] {
        assert_eq!(held.end_forces(t)[last][0], 2.0, "plateau at {t} s");
    }
    assert!((held.end_forces(4.5)[last][0] - 1.0).abs() < 1e-12 && held.end_forces(5.5)[last][0] == 0.0);
    let e = make(2.5).unwrap_err();
    assert!(matches!(&e, PhysicsError::Inconsistent { quantities, .. } if quantities[0] == Quantity::PulseRamp(0)), "{e}");
}

/// A state with every dissipation off: no damping, creep, slip, drift or swing friction.
fn lossless(m: &mut ArmModel) {
    for si in 0..m.s {
        for i in 0..m.nb {
            let sg = &mut m.seg[si][i];
            sg.damping = 0.0;
            sg.creep_k = [0.0; 2];
            sg.loss_k = 0.0;
            sg.slip_k = 0.0;
            sg.slip_f = [0.0; 2];
            sg.slip_d = [0.0; 2];
        }
    }
    m.drift_max = 0.0;
    m.hook.swing_damping_ratio = 0.0;
}

/// A bent, stretched, moving three-section arm with a swinging payload.
fn moving_state(m: &ArmModel) -> ArmState {
    let mut st = m.init_state(&[0.0; 6], Some(0.6));
    st.q[1] += 0.35;
    st.q[2] -= 0.2;
    st.q[4] += 0.25;
    st.q[8] -= 0.3;
    st.q[3] += 0.01;
    for k in 0..m.nq {
        st.qd[k] = 0.4 * ((k % 4) as f64 - 1.5) * if k % 3 == 0 { 0.1 } else { 1.0 };
    }
    st.load.th = [0.3, -0.2];
    st.load.thd = [1.1, 0.7];
    st
}

/// The accelerations satisfy Lagrange's equations d/dt(∂T/∂ż) − ∂T/∂z = Q for T = ½ żᵀ M(z) ż,
/// with M's derivatives taken by central differences of [`ArmModel::mass_matrix`]: an
/// independent check of the velocity-product terms (Kane's form in the code).
#[test]
fn accelerations_satisfy_lagranges_equations() {
    let mut m = arm(ArmParams::default());
    lossless(&mut m);
    let st = moving_state(&m);
    let p = [40e3, -10e3, 5e3, 25e3, 60e3, -30e3];
    let z = inertia::Coords::of(&st);
    let mut a = inertia::Accel::default();
    m.accelerations(&z, &p, &st, &[[0.0; 3]; MAX_SECTIONS], 10.0, &mut a);
    let nq = m.nq;
    let n = nq + 2;
    let zvec = |q: &[f64; MAX_Q], th: &[f64; 2]| -> [f64; MAX_Z] {
        let mut v = [0.0; MAX_Z];
        v[..nq].copy_from_slice(&q[..nq]);
        v[nq] = th[0];
        v[nq + 1] = th[1];
        v
    };
    let (z0, zd, zdd) = (zvec(&z.q, &z.th), zvec(&z.qd, &z.thd), zvec(&a.qdd, &a.thdd));
    let split = |v: &[f64; MAX_Z]| -> ([f64; MAX_Q], [f64; 2]) {
        let mut q = [0.0; MAX_Q];
        q[..nq].copy_from_slice(&v[..nq]);
        (q, [v[nq], v[nq + 1]])
    };
    let mass = |v: &[f64; MAX_Z]| {
        let (q, th) = split(v);
        let mut mm = [0.0; MAX_Z * MAX_Z];
        m.mass_matrix(&q, &th, st.load.body_kg, st.load.chart, &mut mm);
        mm
    };
    let m0 = mass(&z0);
    let h = 1e-6;
    // dM/dt = Σ_c ∂M/∂z_c ż_c (a directional difference), ∂(żᵀ M ż)/∂z_c per coordinate.
    let (mut zp, mut zm) = (z0, z0);
    for c in 0..n {
        zp[c] += h * zd[c];
        zm[c] -= h * zd[c];
    }
    let (mp, mn) = (mass(&zp), mass(&zm));
    for r in 0..n {
        let mut lhs = 0.0;
        for b in 0..n {
            lhs += m0[r * MAX_Z + b] * zdd[b] + (mp[r * MAX_Z + b] - mn[r * MAX_Z + b]) / (2.0 * h) * zd[b];
        }
        let (mut zr_p, mut zr_m) = (z0, z0);
        zr_p[r] += h;
        zr_m[r] -= h;
        let (mrp, mrm) = (mass(&zr_p), mass(&zr_m));
        let mut dt = 0.0;
        for a2 in 0..n {
            for b in 0..n {
                dt += 0.5 * zd[a2] * (mrp[a2 * MAX_Z + b] - mrm[a2 * MAX_Z + b]) / (2.0 * h) * zd[b];
            }
        }
        lhs -= dt;
        // Q = −∂V/∂z of the potential (elastic, held pressures, gravity of the points and of
        // the swinging payload), by central differences of the energy less its kinetic part.
        let mut sp = st.clone();
        let mut sm = st.clone();
        if r < nq {
            sp.q[r] += h;
            sm.q[r] -= h;
        } else {
            sp.load.th[r - nq] += h;
            sm.load.th[r - nq] -= h;
        }
        let potential = |s: &ArmState| m.energy(s, &p) - m.kinetic_energy(s);
        let rhs = -(potential(&sp) - potential(&sm)) / (2.0 * h);
        assert!((lhs - rhs).abs() < 1e-5 * (1.0 + rhs.abs()), "row {r}: M z̈ + c = {lhs} vs Q = {rhs}");
    }
}

/// With every dissipation off and the pressures held, the total energy (kinetic + elastic +
/// gravity + the held pressures' potential) of a bent, moving arm with a swinging payload is
/// conserved over 10 s: to 3·10⁻⁴ of its initial kinetic energy at h = 50 µs, and what drift
/// there is is the integrator's own (an undamped mode grows by (ωh)⁴/8 per Heun substep, so
/// the drift over a fixed time falls as h³): halving h cuts it at least fourfold.
#[test]
fn energy_is_conserved_with_dissipation_off() {
    let mut m = arm(ArmParams::default());
    lossless(&mut m);
    let p = [40e3, -10e3, 5e3, 25e3, 60e3, -30e3];
    // From the equilibrium under the held pressures, kicked: moving ±0.6 rad/s in bend and
    // ±3 cm/s in length, the payload swinging at 1 rad/s, away from the stiff hard limits.
    let mut st0 = m.init_state(&p, Some(0.6));
    for k in 0..m.nq {
        st0.qd[k] = 0.4 * ((k % 4) as f64 - 1.5) * if k % 3 == 0 { 0.05 } else { 1.0 };
    }
    st0.load.thd = [1.0, -0.6];
    let (e0, ke0) = (m.energy(&st0, &p), m.kinetic_energy(&st0));
    let drift = |h: f64| {
        let mut st = st0.clone();
        let mut worst = 0.0_f64;
        for i in 0..(10.0 / h).round() as usize {
            m.step_held(&mut st, &p, &[[0.0; 3]; MAX_SECTIONS], 10.0 + i as f64 * h, h, &[0.0; 2]);
            if i % 100 == 0 {
                worst = worst.max((m.energy(&st, &p) - e0).abs());
            }
        }
        worst
    };
    let (d1, d2) = (drift(5e-5), drift(2.5e-5));
    println!("E0 {e0:.6} J, KE0 {ke0:.4} J, largest |ΔE| over 10 s: {d1:.3e} J at 50 µs, {d2:.3e} J at 25 µs");
    assert!(ke0 > 1e-3, "the test must move: KE0 = {ke0}");
    assert!(d1 < 3e-4 * ke0, "energy drifted by {d1:e} J (KE0 {ke0} J)");
    assert!(d2 < d1 / 4.0, "the drift is not the integrator's: {d1:e} → {d2:e} J when h halves");
}

/// The bending mode of one straight section under equal held pressures, linearised: stiffness
/// K = N k R²/2 (linear springs, no gravity) over inertia M_uu = m_end (l/2)² + m_plate r²/4
/// (the end mass moves l/2 per unit bend, the plate turns about its diameter). Pressure sets the
/// length l; the simulated period follows √(M_uu(l)/K) within 0.5 % from l = 0.14 to 0.45 m.
#[test]
fn bending_frequency_follows_length() {
    let pa = ideal(1);
    let mut m = arm(pa.clone());
    lossless(&mut m);
    let (k, r, n) = (pa.stiffness_extension_n_m, pa.radius_m, pa.bellows_per_section as f64);
    let mut seen = vec![];
    for gauge in [-40e3, 0.0, 40e3] {
        let p = [gauge; 6];
        let q = m.equilibrium(&m.rest_q(), &p, 0.0, &[[0.0; 3]; MAX_SECTIONS]);
        let mut st = m.init_state(&[0.0; 6], None);
        st.q = q;
        m.relax_internal(&mut st);
        let l = q[0];
        st.q[1] = 1e-3;
        let h = 1e-5;
        let (mut crossings, mut t_first, mut t_last, mut prev) = (0, 0.0, 0.0, st.q[1]);
        for i in 1..200_000 {
            m.step_held(&mut st, &p, &[[0.0; 3]; MAX_SECTIONS], 0.0, h, &[0.0; 2]);
            let u = st.q[1];
            if prev > 0.0 && u <= 0.0 {
                let t = i as f64 * h - h * u / (u - prev);
                if crossings == 0 {
                    t_first = t;
                }
                t_last = t;
                crossings += 1;
            }
            prev = u;
        }
        let period = (t_last - t_first) / (crossings - 1) as f64;
        let m_uu =
            (pa.tip_plate_mass_kg + n * pa.bellows_mass_kg) * (l / 2.0).powi(2) + pa.tip_plate_mass_kg * pa.plate_radius_m.powi(2) / 4.0;
        let expect = std::f64::consts::TAU * (m_uu / (n * k * r * r / 2.0)).sqrt();
        println!("l = {l:.3} m: period {period:.5} s, model {expect:.5} s");
        assert!((period / expect - 1.0).abs() < 5e-3, "l = {l}: period {period} vs {expect}");
        seen.push((l, period));
    }
    assert!(seen[2].0 > seen[0].0 + 0.2 && seen[2].1 > 1.5 * seen[0].1, "longer is slower: {seen:?}");
}

/// A hooked payload hangs plumb below its hook whatever the arm's bend, and at rest the hook
/// carries exactly its weight; the welded model's lever (the offset along the tip axis) is gone.
#[test]
fn hooked_payload_hangs_plumb() {
    let m = arm(ArmParams { spread_stiffness: 0.0, spread_area: 0.0, spread_length_m: 0.0, ..ArmParams::default() });
    let st = m.init_state(&[30e3, 15e3, -15e3, -30e3, -15e3, 15e3], Some(0.8));
    let pose = m.pose(&st);
    assert!(pose.alpha > 0.3, "bent: α = {}", pose.alpha);
    let d = [0, 1, 2].map(|k| pose.payload[k] - pose.hook[k]);
    assert!(d[0].abs() < 1e-12 && d[1].abs() < 1e-12 && (d[2] - m.hook.length).abs() < 1e-12, "plumb: {d:?}");
    let w = 0.8 * m.g;
    assert!((pose.mount_force[2] - w).abs() < 1e-12 && pose.mount_force[0] == 0.0, "{:?}", pose.mount_force);
}

/// A payload event hands the weight over along a smoothstep of `attach_s`: the hook carries
/// from + (to − from)(3x² − 2x³), the body has its final mass while lowering and keeps its
/// mass until a lift ends; a lift to 0 leaves nothing hanging.
#[test]
fn the_hand_hands_the_weight_over() {
    let payload = PayloadParams {
        events: vec![PayloadEvent { t_s: 1.0, mass_kg: 1.0 }, PayloadEvent { t_s: 5.0, mass_kg: 0.0 }],
        attach_s: 0.5,
        ..PayloadParams::default()
    };
    let m =
        ArmModel::new(&ArmParams::default(), &payload, &TipForceParams::default(), &hand::HandParams::default(), 6, 1e-4, Integrator::Heun)
            .unwrap();
    let mut st = m.init_state(&[0.0; 6], None);
    assert_eq!(st.load.body_kg, 0.0);
    m.advance_payload(&mut st, 1.0);
    assert_eq!((st.load.body_kg, m.hung_weight(&st, 1.0)), (1.0, 0.0));
    assert!((m.hung_weight(&st, 1.25) - 0.5).abs() < 1e-12 && (m.hung_weight(&st, 1.125) - 0.15625).abs() < 1e-12);
    assert_eq!(m.hung_weight(&st, 1.6), 1.0);
    m.advance_payload(&mut st, 5.0);
    assert_eq!(st.load.body_kg, 1.0, "the body stays while the hand lifts it");
    assert!((m.hung_weight(&st, 5.25) - 0.5).abs() < 1e-12);
    m.advance_payload(&mut st, 5.4);
    assert_eq!(st.load.body_kg, 1.0);
    m.advance_payload(&mut st, 5.5);
    assert_eq!(st.load.body_kg, 0.0, "lifted off");
}

/// The damping's source: the bellows' elastomer has a loss factor η (default 0.1, the low end of
/// the 0.1–0.3 acoustics handbooks list for rubber), carried by a Maxwell
/// branch per bellows tuned to the arm's first mode: τ = 1/ω_1 and k_d = 2 η k_dyn/(1 − η).
/// Without viscous damping, creep, slip or gravity, the first mode must then decay with the
/// damping ratio of its characteristic root (≈ η/2 for small η), which the simulated free
/// decay's logarithmic decrement shows, for η = 0.1 and 0.3.
#[test]
fn damping_is_the_loss_factor_at_the_first_mode() {
    let p = ArmParams::default();
    let m = arm(ArmParams { spread_stiffness: 0.0, spread_area: 0.0, spread_length_m: 0.0, ..p.clone() });
    let w1 = m.first_mode();
    let sg = m.seg[0][0];
    let scale = p.sections as f64;
    let k_dyn = (sg.law.force(1e-7) - sg.law.force(-1e-7)) / 2e-7 + sg.creep_k[0] + sg.creep_k[1] + 2.0 * sg.slip_k;
    println!(
        "ExtenSA: ω_1 {w1:.2} rad/s ({:.2} Hz), k_dyn {:.0} N/m and k_d {:.0} N/m per whole bellows, τ {:.4} s",
        w1 / std::f64::consts::TAU,
        k_dyn / scale,
        sg.loss_k / scale,
        m.loss_tau
    );
    assert!((m.loss_tau * w1 - 1.0).abs() < 1e-3, "τ = 1/ω_1");
    assert!((sg.loss_k / (2.0 * p.loss_factor * k_dyn / (1.0 - p.loss_factor)) - 1.0).abs() < 1e-9);
    for eta in [0.1, 0.3] {
        let q = ArmParams {
            gravity_m_s2: 0.0,
            slip_force_small_n: 0.0,
            slip_force_large_n: 0.0,
            slip_stiffness_n_m: 0.0,
            creep_fast_stiffness_n_m: 0.0,
            creep_slow_stiffness_n_m: 0.0,
            loss_factor: eta,
            ..ideal(3)
        };
        let mut m = arm(q);
        m.hook.swing_damping_ratio = 0.0;
        for si in 0..m.s {
            for i in 0..m.nb {
                assert!(m.seg[si][i].loss_k > 0.0);
                m.seg[si][i].damping = 0.0;
            }
        }
        // Excite the first mode alone (its shape from the mass-normalised dynamic stiffness)
        // and read the decay from successive peaks of the tip section's u.
        let mut st = m.init_state(&[0.0; 6], None);
        let nq = m.nq;
        let mut mz = [0.0; MAX_Z * MAX_Z];
        m.mass_matrix(&st.q, &[0.0; 2], 0.0, 0, &mut mz);
        let mm = nalgebra::DMatrix::<f64>::from_fn(nq, nq, |a, b| mz[a * MAX_Z + b]);
        let mut kk = nalgebra::DMatrix::<f64>::zeros(nq, nq);
        for si in 0..m.s {
            for i in 0..m.nb {
                let sg = &m.seg[si][i];
                let kd = (sg.law.force(1e-7) - sg.law.force(-1e-7)) / 2e-7 + 0.5 * sg.loss_k;
                let g = [1.0, -m.radius[si] * m.cos_t[i], -m.radius[si] * m.sin_t[i]];
                for a in 0..3 {
                    for b in 0..3 {
                        kk[(3 * si + a, 3 * si + b)] += kd * g[a] * g[b];
                    }
                }
            }
        }
        let li = mm.cholesky().unwrap().l().try_inverse().unwrap();
        let eig = (&li * kk * li.transpose()).symmetric_eigen();
        let j = (0..nq).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b])).unwrap();
        let phi = li.transpose() * eig.eigenvectors.column(j);
        let amp = 1e-3 / phi.amax();
        for k in 0..nq {
            st.q[k] += amp * phi[k];
        }
        let h = 1e-4;
        let mut peaks = vec![];
        let (mut a, mut b) = (0.0, 0.0);
        for i in 0..100_000 {
            m.step_held(&mut st, &[0.0; 6], &[[0.0; 3]; MAX_SECTIONS], 0.0, h, &[0.0; 2]);
            let u = st.q[3 * m.s - 2];
            if i > 2 && b > a && b > u && b > 0.0 {
                peaks.push((i as f64 * h, b));
            }
            (a, b) = (b, u);
        }
        let late: Vec<_> = peaks.iter().take(6).collect();
        assert!(late.len() >= 3, "peaks {peaks:?}");
        let delta = (late[0].1 / late[late.len() - 1].1).ln() / (late.len() - 1) as f64;
        let zeta = delta / (4.0 * std::f64::consts::PI * std::f64::consts::PI + delta * delta).sqrt();
        let w_seen = std::f64::consts::TAU * (late.len() - 1) as f64 / (late[late.len() - 1].0 - late[0].0);
        // The mode's exact root: with k_d ∝ k_dyn the mode's elastic stiffness ω_k² and branch
        // stiffness ω_d² = 2η/(1 − η) ω_k² give (s² + ω_k²)(1 + τ s) + ω_d² τ s = 0 (Newton
        // from the small-η root s ≈ ω_1 (−η/2 + i)).
        let w1 = m.first_mode();
        let wk2 = w1 * w1 / (1.0 + eta / (1.0 - eta));
        let (wd2, tau) = (2.0 * eta / (1.0 - eta) * wk2, m.loss_tau);
        let mut z = nalgebra::Complex::new(-0.5 * eta * w1, w1);
        for _ in 0..50 {
            let f = (z * z + wk2) * (1.0 + tau * z) + wd2 * tau * z;
            let df = 2.0 * z * (1.0 + tau * z) + (z * z + wk2) * tau + wd2 * tau;
            z -= f / df;
        }
        let zeta_exact = -z.re / z.norm();
        println!(
            "η = {eta}: ω_1 {w1:.2} rad/s, seen {w_seen:.2}, root {:.2}; decrement {delta:.4}: ζ {zeta:.4}, exact root {zeta_exact:.4}, η/2 = {}",
            z.im,
            eta / 2.0
        );
        assert!((zeta / zeta_exact - 1.0).abs() < 0.03, "η = {eta}: ζ_1 = {zeta}, the mode's root gives {zeta_exact}");
        assert!((zeta / (eta / 2.0) - 1.0).abs() < 0.15, "η = {eta}: ζ_1 = {zeta}, want ≈ η/2");
    }
}

/// A payload swung hard enough to rise above its hook crosses the swing angles' singular
/// directions; re-charting keeps it regular: with every dissipation off the energy is still
/// conserved through the chart switch, and the rod keeps its length.
#[test]
fn a_looping_payload_changes_charts_and_conserves_energy() {
    let mut m = arm(ArmParams::default());
    lossless(&mut m);
    let p = [40e3, -10e3, 5e3, 25e3, 60e3, -30e3];
    let mut st = m.init_state(&p, Some(0.4));
    // Past horizontal when (L θ̇)² > 2 g L, θ̇ > 20 rad/s here (the arm takes part of the energy).
    st.load.thd = [3.0, 40.0];
    let (e0, ke0) = (m.energy(&st, &p), m.kinetic_energy(&st));
    let (h, mut switches, mut chart, mut worst, mut top) = (2.5e-5, 0, st.load.chart, 0.0_f64, 0.0_f64);
    for i in 0..(4.0 / h) as usize {
        m.step_held(&mut st, &p, &[[0.0; 3]; MAX_SECTIONS], 10.0, h, &[0.0; 2]);
        if st.load.chart != chart {
            switches += 1;
            chart = st.load.chart;
        }
        if i % 100 == 0 {
            worst = worst.max((m.energy(&st, &p) - e0).abs());
            let pose = m.pose(&st);
            let d: f64 = (0..3).map(|k| (pose.payload[k] - pose.hook[k]).powi(2)).sum::<f64>().sqrt();
            assert!((d - m.hook.length).abs() < 1e-12, "rod length {d}");
            top = top.max((pose.hook[2] - pose.payload[2]) / m.hook.length);
        }
    }
    println!("KE0 {ke0:.3} J, {switches} chart switches, highest {top:.3} L above the hook, largest |ΔE| {worst:.3e} J");
    assert!(top > 0.5 && switches >= 2, "the payload must swing over the hook: {top} L, {switches} switches");
    assert!(worst < 1e-3 * ke0, "energy drifted by {worst:e} J (KE0 {ke0} J)");
}

/// The velocity products from the forward pass through the chain agree with the second
/// difference of the points' positions along ż (the independent check, relative error ≈ 10⁻⁸), on
/// a bent, moving arm with a swinging payload in either chart, and at rest (both zero).
#[test]
fn velocity_products_match_second_differences() {
    let m = arm(ArmParams::default());
    let st = moving_state(&m);
    for chart in [0u8, 1] {
        let z = inertia::Coords::of(&st);
        let (mut ch, mut an) = (inertia::Chain::zero(), [[0.0; 3]; inertia::MAX_POINTS + 1]);
        m.chain_and_bias(&z, Some(chart), &mut ch, &mut an);
        let fd = m.bias_by_differences(&z, Some(chart));
        let big = fd.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs()));
        assert!(big > 0.1, "a moving arm has velocity products ({big})");
        for i in 0..=4 * m.s {
            for d in 0..3 {
                assert!((an[i][d] - fd[i][d]).abs() < 1e-6 * big, "point {i} axis {d} chart {chart}: {} vs {}", an[i][d], fd[i][d]);
            }
        }
    }
    let rest = m.init_state(&[0.0; 6], Some(0.6));
    let (mut ch, mut an) = (inertia::Chain::zero(), [[0.0; 3]; inertia::MAX_POINTS + 1]);
    m.chain_and_bias(&inertia::Coords::of(&rest), Some(0), &mut ch, &mut an);
    assert!(an.iter().flatten().all(|x| *x == 0.0));
}

/// The linearly implicit step (ROS2) is second order: on a bent arm swinging towards a new
/// equilibrium with a swinging payload, its creep, loss and slip branches and held pressures,
/// the error after 0.2 s against Heun at 5 µs falls ≥ 3-fold per halving of the step from 2 to
/// 0.25 ms (measured 4.1, 4.1, 3.4; the last is near the reference's own error), and is 27 µm
/// at 2 ms.
#[test]
fn the_implicit_step_is_second_order() {
    let m = arm(ArmParams::default());
    let p = [40e3, -10e3, 5e3, 25e3, 60e3, -30e3];
    // From rest under other pressures, the payload swinging: the arm swings towards the new
    // equilibrium (a smooth motion; a kicked state would ring the stiff plate modes, which the
    // L-stable step damps instead of resolving).
    let mut st0 = m.init_state(&[10e3, 20e3, -5e3, 0.0, 30e3, 0.0], Some(0.6));
    st0.load.thd = [1.0, -0.6];
    let t_end: f64 = 0.2;
    let decay = |h: f64| [(-h / m.creep_tau[0]).exp(), (-h / m.creep_tau[1]).exp()];
    let mut reference = st0.clone();
    let h_ref: f64 = 5e-6;
    for i in 0..(t_end / h_ref).round() as usize {
        m.step_held(&mut reference, &p, &[[0.0; 3]; MAX_SECTIONS], i as f64 * h_ref, h_ref, &decay(h_ref));
    }
    let moved = (0..m.nq).map(|k| (reference.q[k] - st0.q[k]).abs()).fold(0.0, f64::max);
    // Lengths in m; bending (u, v, rad/m) weighted by 0.1 m, about a section's length.
    let err = |h: f64| {
        let mut st = st0.clone();
        for i in 0..(t_end / h).round() as usize {
            assert!(m.step_held_implicit(&mut st, &p, i as f64 * h, h, &decay(h)));
        }
        (0..m.nq).map(|k| (st.q[k] - reference.q[k]).abs() * if k % 3 == 0 { 1.0 } else { 0.1 }).fold(0.0, f64::max)
    };
    let e: Vec<f64> = [2e-3, 1e-3, 5e-4, 2.5e-4].iter().map(|&h| err(h)).collect();
    println!("largest coordinate moved {moved:.3}; error after {t_end} s at 2, 1, 0.5, 0.25 ms: {e:?}");
    assert!(moved > 0.1, "the test must move: {moved}");
    assert!(e[0] < 5e-5, "at 2 ms: {e:?}");
    for w in e.windows(2) {
        assert!(w[1] < w[0] / 3.0, "not second order: {e:?}");
    }
}
