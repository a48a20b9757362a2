//! Property tests: random scenarios within the documented ranges and random action sequences
//! never produce non-finite values or pressures outside [exhaust, supply].

mod common;

use proptest::prelude::*;
use softpneu::error::ScenarioError;
use softpneu::{step, Action, Error, Model};

#[derive(Debug, Clone)]
struct Rig {
    count: usize,
    volume_ml: f64,
    dead_ml: f64,
    tube_m: f64,
    tube_mm: f64,
    c: f64,
    b: f64,
    open_ms: f64,
    close_ms: f64,
    hz: f64,
    k_in: f64,
    k_out: f64,
    supply_kpa: f64,
    vacuum_kpa: f64,
    supply_res_l: f64,
    vacuum_res_l: f64,
    substep_s: f64,
    exhaust_atm: bool,
    proportional: bool,
}

fn rig() -> impl Strategy<Value = Rig> {
    (
        (1usize..=9, 5.0..2000.0f64, 0.0..100.0f64, 0.0..10.0f64, 1.0..8.0f64, 0.05..2.0f64, 0.0..0.5f64),
        (0.0..5.0f64, 0.0..5.0f64, 20.0..1000.0f64, 1.0..1.4f64, 1.0..1.4f64),
        (20.0..600.0f64, -95.0..-5.0f64, prop_oneof![Just(0.0), 0.05..5.0f64], prop_oneof![Just(0.0), 0.05..5.0f64]),
        (prop_oneof![Just(0.0001), Just(0.0005), Just(0.001)], any::<bool>(), any::<bool>()),
    )
        .prop_map(|(a, b, c, d)| Rig {
            count: a.0,
            volume_ml: a.1,
            dead_ml: a.2,
            tube_m: a.3,
            tube_mm: a.4,
            c: a.5,
            b: a.6,
            open_ms: b.0,
            close_ms: b.1,
            hz: b.2,
            k_in: b.3,
            k_out: b.4,
            supply_kpa: c.0,
            vacuum_kpa: c.1,
            supply_res_l: c.2,
            vacuum_res_l: c.3,
            substep_s: d.0,
            exhaust_atm: d.1 || d.2,
            proportional: d.2,
        })
}

fn build(r: &Rig, mode: &str) -> Result<Model, Error> {
    let text = format!(
        r#"
        valve_kind = "{kind}"
        [sim]
        substep_s = {substep}
        control_period_s = 0.01
        [supply]
        pressure_kpa = {sup}
        reservoir_volume_l = {sres}
        [vacuum]
        pressure_kpa = {vac}
        reservoir_volume_l = {vres}
        [valve]
        sonic_conductance_dm3_s_bar = {c}
        critical_ratio = {b}
        open_delay_s = {open}
        close_delay_s = {close}
        max_switching_hz = {hz}
        min_pulse_s = 0.0
        [proportional_valve]
        sonic_conductance_dm3_s_bar = {c}
        critical_ratio = {b}
        [tube]
        length_m = {tl}
        inner_diameter_mm = {td}
        [chamber]
        count = {n}
        dead_volume_ml = {dead}
        k_in = {kin}
        k_out = {kout}
        [controller]
        action_mode = "{mode}"
        exhaust = "{exh}"
        [bench]
        volume_ml = {vol}
        "#,
        kind = if r.proportional { "proportional" } else { "on_off" },
        substep = r.substep_s,
        sup = r.supply_kpa,
        sres = r.supply_res_l,
        vac = r.vacuum_kpa,
        vres = r.vacuum_res_l,
        c = r.c,
        b = r.b,
        open = r.open_ms * 1e-3,
        close = r.close_ms * 1e-3,
        hz = r.hz,
        tl = r.tube_m,
        td = r.tube_mm,
        n = r.count,
        dead = r.dead_ml,
        kin = r.k_in,
        kout = r.k_out,
        mode = if r.proportional { "pressure" } else { mode },
        exh = if r.exhaust_atm { "atmosphere" } else { "vacuum" },
        vol = r.volume_ml,
    );
    Model::new(common::scenario(&text)?)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// Arbitrary valve duties (bounds included) on random rigs: pressures stay within
    /// [exhaust, supply], every value finite, the mass bookkeeping closes.
    #[test]
    fn pressures_stay_between_exhaust_and_supply(r in rig(), actions in prop::collection::vec(prop::collection::vec(prop_oneof![Just(0.0), Just(1.0), 0.0..1.0f64], 18), 1..60), hold in 1usize..20) {
        let m = match build(&r, "valve") {
            Ok(m) => m,
            Err(Error::Scenario(ScenarioError::Inconsistent { .. })) => return Ok(()), // a substep too coarse for this rig: refused, as documented
            Err(e) => return Err(TestCaseError::fail(e.to_string())),
        };
        let pm = &m.plant.pneu;
        let (lo, hi) = pm.pressure_bounds();
        let mut st = m.reset(1, 0).unwrap();
        let n = m.chambers();
        let space = m.action_space();
        let mut buf = vec![0.0; space.len()];
        for a in &actions {
            for (k, x) in buf.iter_mut().enumerate() {
                let (lo, hi) = (space.low[k], space.high[k]);
                *x = lo + (hi - lo) * a[k % a.len()];
            }
            let action = if r.proportional { Action::Pressure(&buf) } else { Action::Valve(&buf) };
            for _ in 0..hold {
                step(&m, &mut st, &action).unwrap();
                let g = &st.pneu.gas;
                // The segmented line's air has momentum: a small chamber at the end of a long line
                // overshoots its source a little (water hammer), so the bounds carry a 2 % margin.
                let inertia = if st.pneu.lines.is_empty() { 0.0 } else { 0.02 * (hi - lo) };
                for i in 0..n {
                    prop_assert!(g.p[i].is_finite() && g.m[i].is_finite());
                    prop_assert!(g.p[i] >= lo * (1.0 - 1e-9) - inertia, "chamber {} at {} Pa below exhaust {} Pa", i, g.p[i], lo);
                    prop_assert!(g.p[i] <= hi * (1.0 + 1e-9) + inertia, "chamber {} at {} Pa above supply {} Pa", i, g.p[i], hi);
                    if r.proportional {
                        prop_assert!(g.p[i] >= pm.p_atm * (1.0 - 1e-9), "below atmosphere with an anti-vacuum check");
                    } else if r.exhaust_atm {
                        prop_assert!(g.p[i] >= pm.p_atm * (1.0 - 1e-9) - inertia, "below atmosphere with an atmospheric exhaust");
                    }
                }
                // Air in the chambers and in their lines (the segmented tube holds its own).
                let stored: f64 = g.m[..n].iter().sum::<f64>() + pm.line_mass_kg(&st.pneu);
                let v_line = if st.pneu.lines.is_empty() { 0.0 } else { pm.line.volume_m3() };
                let start = n as f64 * pm.p_initial * (pm.v_dead_m3 + v_line + r.volume_ml * 1e-6) / pm.rt;
                let residual = stored - start - (g.supplied_kg - g.exhausted_kg);
                prop_assert!(residual.abs() <= 1e-9 * (start + g.supplied_kg + g.exhausted_kg), "mass residual {}", residual);
            }
        }
    }
}

#[derive(Debug, Clone)]
struct ArmRig {
    bha: bool,
    k_c: f64,
    k_ratio: f64,
    area: f64,
    tip_mass: f64,
    payload: f64,
    deadzone: f64,
    tube_m: f64,
    conductance: f64,
    damping: f64,
    valve_mode: bool,
}

fn arm_rig() -> impl Strategy<Value = ArmRig> {
    (
        any::<bool>(),
        0.6..1.6f64,
        1.5..10.0f64,
        0.7..1.4f64,
        0.05..0.6f64,
        0.0..2.5f64,
        0.0..4.0f64,
        0.0..4.0f64,
        0.1..1.0f64,
        0.5..2.0f64,
        any::<bool>(),
    )
        .prop_map(|t| ArmRig {
            bha: t.0,
            k_c: t.1,
            k_ratio: t.2,
            area: t.3,
            tip_mass: t.4,
            payload: t.5,
            deadzone: t.6,
            tube_m: t.7,
            conductance: t.8,
            damping: t.9,
            valve_mode: t.10,
        })
}

fn build_arm(r: &ArmRig) -> Result<Model, Error> {
    let (file, k_c, area) = if r.bha { ("bha.toml", 400.0, 17.5) } else { ("extensa.toml", 540.0, 16.6) };
    let damping = if r.bha { 7.5 } else { 1.1 } * r.damping;
    let mut ov = vec![
        format!("arm.stiffness_compression_n_m={}", k_c * r.k_c),
        format!("arm.stiffness_extension_n_m={}", k_c * r.k_c * r.k_ratio),
        format!("arm.effective_area_cm2={}", area * r.area),
        format!("arm.tip_plate_mass_kg={}", r.tip_mass),
        format!("arm.damping_n_s_m={damping}"),
        format!("payload.mass_kg={}", r.payload),
        format!("controller.deadzone_kpa={}", r.deadzone),
        format!("tube.length_m={}", if r.bha { r.tube_m.min(3.0) } else { r.tube_m }),
        format!("valve.sonic_conductance_dm3_s_bar={}", r.conductance),
        format!("proportional_valve.sonic_conductance_dm3_s_bar={}", r.conductance),
    ];
    if r.valve_mode && !r.bha {
        ov.push("controller.action_mode=\"valve\"".into());
    }
    let ov: Vec<_> = ov.iter().map(|o| softpneu::scenario::parse_override(o).unwrap()).collect();
    Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), &ov)?)
}

use softpneu::Scenario;

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// Random ExtenSA and BHA rigs within the documented ranges, driven by random actions with
    /// the bounds included: no NaN or inf, pressures within [exhaust, supply] (BHA: never below
    /// atmosphere), bellows within their hard limits, and the air-mass bookkeeping closed.
    #[test]
    fn arms_stay_physical_under_random_rigs_and_actions(r in arm_rig(), actions in prop::collection::vec(prop::collection::vec(prop_oneof![Just(0.0), Just(1.0), 0.0..1.0f64], 12), 1..6), hold in 10usize..120) {
        let m = match build_arm(&r) {
            Ok(m) => m,
            Err(Error::Scenario(ScenarioError::Inconsistent { .. })) => return Ok(()), // refused as too stiff for the substep: documented
            Err(e) => return Err(TestCaseError::fail(e.to_string())),
        };
        let mut st = m.reset(3, 0).unwrap();
        let space = m.action_space();
        let (lo, hi) = m.plant.pneu.pressure_bounds();
        let n = m.chambers();
        let mut buf = vec![0.0; space.len()];
        let softpneu::sim::Body::Arm(ap) = &m.plant.body else { unreachable!() };
        let start: f64 = st.pneu.gas.m[..n].iter().sum::<f64>() + m.plant.pneu.line_mass_kg(&st.pneu);
        for a in &actions {
            for (k, x) in buf.iter_mut().enumerate() {
                *x = space.low[k] + (space.high[k] - space.low[k]) * a[k % a.len()];
            }
            let action = if space.len() == n { Action::Pressure(&buf) } else { Action::Valve(&buf) };
            for _ in 0..hold {
                let out = step(&m, &mut st, &action).unwrap();
                let g = &st.pneu.gas;
                for i in 0..n {
                    prop_assert!(g.p[i].is_finite() && out.pressure_meas_kpa[i].is_finite());
                    // Motion can compress a shut chamber above the supply (or expand it below the
                    // vacuum) until its valve lifts backward (2 kPa crack, 5 kPa ramp): a bounded excursion.
                    let crack = if r.bha { 0.0 } else { 12.0e3 };
                    prop_assert!(g.p[i] >= lo * (1.0 - 1e-9) - crack && g.p[i] <= hi * (1.0 + 1e-9) + crack, "chamber {} at {} Pa outside [{}, {}]", i, g.p[i], lo, hi);
                    if r.bha {
                        prop_assert!(g.p[i] >= m.plant.pneu.p_atm * (1.0 - 1e-9), "BHA chamber below atmosphere");
                    }
                }
                let arm = st.arm.as_ref().unwrap();
                prop_assert!(arm.q.iter().chain(&arm.qd).all(|x| x.is_finite()));
                for s in 0..ap.arm.s {
                    for b in 0..ap.arm.nb {
                        let sg = &ap.arm.seg[s][b];
                        let lam = ap.arm.segment_length(&arm.q, s, b);
                        // The limits are stiff springs (docs/extensa.md): the bellows may enter them by
                        // at most the largest force they can see over the limit stiffness.
                        let f_max = (hi - lo) * sg.area + 30.0 * 9.81;
                        let slack = f_max / sg.law.k_le.max(1.0) + 0.002;
                        prop_assert!(lam > sg.l0 + sg.law.x_min - slack && lam < sg.l0 + sg.law.x_max + slack, "segment ({}, {}) at {} m", s, b, lam);
                    }
                }
                let stored: f64 = g.m[..n].iter().sum::<f64>() + m.plant.pneu.line_mass_kg(&st.pneu);
                let residual = stored - start - (g.supplied_kg - g.exhausted_kg);
                prop_assert!(residual.abs() <= 1e-9 * (start + g.supplied_kg + g.exhausted_kg), "mass residual {}", residual);
            }
        }
    }
}
