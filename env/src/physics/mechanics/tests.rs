//! Mechanics against closed forms: the paper's Eq. 5 for linear springs, virtual work = −∇V,
//! and the spring law along the axis.

use super::*;

fn arm(p: ArmParams) -> ArmModel {
    let n = match p.chamber_span {
        ChamberSpan::AllSections => p.bellows_per_section,
        ChamberSpan::OwnSection => p.bellows_per_section * p.sections,
    };
    ArmModel::new(&p, &PayloadParams::default(), &TipForceParams::default(), &hand::HandParams::default(), n, 1e-4, &|_| "<test>".into())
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
            &|_| "<test>".into(),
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
    assert!(e.to_string().contains("ramp_s"), "{e}");
}
