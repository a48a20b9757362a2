//! ExtenSA twin acceptance: statics against the paper's model, the deadzone effect under load,
//! hysteresis and creep, energy, limits, determinism and batching.
#![allow(clippy::needless_range_loop)] // numeric tests index parallel per-chamber arrays

mod common;

use softpneu::envs::{BatchEnv, Env};
use softpneu::paper_models::extensa::{FeedForward, PaperModel, PaperModelParams};
use softpneu::physics::mechanics::MAX_Q;
use softpneu::scenario::parse_override;
use softpneu::sim::Body;
use softpneu::task::Info;
use softpneu::{step, Action, Model, Scenario};
use std::sync::Arc;

fn extensa(overrides: &[&str]) -> Model {
    let ov: Vec<_> = overrides.iter().map(|o| parse_override(o).unwrap()).collect();
    Model::new(Scenario::load(Some(&common::scenarios_dir().join("extensa.toml")), &ov).unwrap()).unwrap()
}

/// Holds setpoints for `seconds`; returns the last output.
fn hold(m: &Model, st: &mut softpneu::State, sp: &[f64], seconds: f64) -> softpneu::StepOutput {
    let mut out = m.observe(st);
    for _ in 0..(seconds / m.control_period_s()).round() as usize {
        out = step(m, st, &Action::Pressure(sp)).unwrap();
    }
    out
}

const NO_SPREAD: [&str; 3] = ["arm.spread_stiffness=0", "arm.spread_area=0", "arm.spread_length_m=0"];

#[test]
fn equal_pressures_do_not_bend_and_span_the_length_range() {
    // The rig's full range, −100…+200 kPa (the default vacuum source is −90 kPa). Noise-free
    // pressure readings: with the sensor's noise on its 1 kPa quantum each chamber stops at its
    // own point of the deadzone, which bends the arm by a few hundredths of a degree; this test
    // is about the arm's symmetry.
    let m = extensa(&[&NO_SPREAD[..], &["vacuum.pressure_kpa=-99.5", "pressure_sensor.noise_std_kpa=0"]].concat());
    let mut lengths = vec![];
    for p in [-99.0, -50.0, 0.0, 100.0, 200.0] {
        let mut st = m.reset(0, 0).unwrap();
        let out = hold(&m, &mut st, &[p; 6], 15.0);
        let a = out.arm.unwrap();
        assert!(a.alpha_rad.to_degrees() < 0.05, "equal pressures {p} kPa bend the arm by {}°", a.alpha_rad.to_degrees());
        lengths.push(a.length_m);
    }
    println!("L at −99, −50, 0, 100, 200 kPa: {lengths:?}");
    assert!(lengths.windows(2).all(|w| w[1] > w[0]), "L grows with pressure");
    assert!((0.09..0.125).contains(&lengths[0]), "evacuated: {} m, expected ≈ 0.10 m", lengths[0]);
    assert!((0.38..0.43).contains(&lengths[2]), "free, hanging: {} m", lengths[2]);
    assert!(lengths[4] > 0.50, "pressurised: {} m, expected > 0.50 m", lengths[4]);
}

/// With ideal regulation (no deadzone, instant valves, no tube, no spread) the steady α and β
/// agree with the paper's Eq. 5 (evaluated with the bellows' compression stiffness, area and
/// radius) within the hysteresis band and the sag of the plate's weight.
#[test]
fn ideal_regulation_agrees_with_eq5() {
    let ideal = [
        "controller.deadzone_kpa=0",
        "valve.open_delay_s=0",
        "valve.close_delay_s=0",
        "valve.min_pulse_s=0",
        "tube.length_m=0",
        "pressure_sensor.noise_std_kpa=0",
        "pressure_sensor.quantum_kpa=0",
        // Eq. 5 is elastic: the hysteresis band (tested on its own below) is switched off here.
        "arm.slip_force_small_n=0",
        "arm.slip_force_large_n=0",
    ];
    let m = extensa(&[&ideal[..], &NO_SPREAD[..]].concat());
    let truth = PaperModel::new(&PaperModelParams { stiffness_n_m: 540.0, ..PaperModelParams::default() }, 6);
    let mut worst: f64 = 0.0;
    for (alpha_deg, beta_deg, length) in [(20.0, 0.0, 0.36), (35.0, 70.0, 0.33), (45.0, -120.0, 0.34)] {
        let mut sp = [0.0; 6];
        truth.pressures(f64::to_radians(alpha_deg), f64::to_radians(beta_deg), length, &mut sp);
        let sp: Vec<f64> = sp.iter().map(|p| p / 1e3).collect();
        let mut st = m.reset(0, 0).unwrap();
        let out = hold(&m, &mut st, &sp, 60.0);
        let a = out.arm.unwrap();
        let p: Vec<f64> = out.pressure_kpa[..6].iter().map(|x| x * 1e3).collect();
        let (ea, eb, _) = truth.configuration(&p);
        let (da, db) = ((a.alpha_rad - ea).to_degrees(), (a.beta_rad - eb).to_degrees());
        println!(
            "command α {alpha_deg}°, β {beta_deg}°: truth α {:.2}° β {:.2}°, Eq. 5 α {:.2}° β {:.2}°",
            a.alpha_rad.to_degrees(),
            a.beta_rad.to_degrees(),
            ea.to_degrees(),
            eb.to_degrees()
        );
        assert!(db.abs() < 0.5, "β differs by {db:.2}°");
        worst = worst.max(da.abs());
    }
    assert!(worst < 3.0, "α differs from Eq. 5 by up to {worst:.2}° (gravity sag ≈ 1–2°, creep)");
}

struct StaticLoad {
    alpha_free: f64,
    model_free: f64,
    alpha_loaded: f64,
    model_loaded: f64,
    max_pressure_shift_kpa: f64,
    max_deadzone_excess_kpa: f64,
}

/// The paper's static-load experiment: hold α = 57°, L = 0.35 m by the feed-forward
/// controller, hang 0.92 kg at 30 s; read the last 5 s before and after.
fn static_load(overrides: &[&str]) -> StaticLoad {
    let mut ov = vec!["payload.events = [{t_s = 30.0, mass_kg = 0.92}]"];
    ov.extend_from_slice(overrides);
    let m = extensa(&ov);
    let ff = FeedForward::for_scenario(&m.scenario.params);
    let mut sp = [0.0; 6];
    ff.setpoints(57f64.to_radians(), 0.0, 0.35, &mut sp);
    let mut st = m.reset(1, 0).unwrap();
    let (mut a0, mut m0, mut a1, mut m1, mut n0, mut n1) = (0.0, 0.0, 0.0, 0.0, 0, 0);
    let (mut p_free, mut shift, mut excess) = ([0.0; 6], 0.0_f64, 0.0_f64);
    let dz = m.scenario.params.controller.deadzone_kpa;
    for k in 1..=6000 {
        let out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
        let a = out.arm.unwrap();
        let meas: Vec<f64> = out.pressure_meas_kpa[..6].iter().map(|p| p * 1e3).collect();
        let (am, _, _) = ff.model.configuration(&meas);
        let t = k as f64 * 0.01;
        if (25.0..30.0).contains(&t) {
            a0 += a.alpha_rad;
            m0 += am;
            n0 += 1;
            p_free.copy_from_slice(&out.pressure_kpa[..6]);
        }
        if t >= 55.0 {
            a1 += a.alpha_rad;
            m1 += am;
            n1 += 1;
            for i in 0..6 {
                shift = shift.max((out.pressure_kpa[i] - p_free[i]).abs());
            }
        }
        if t >= 10.0 {
            for i in 0..6 {
                excess = excess.max((out.pressure_kpa[i] - sp[i]).abs() - dz);
            }
        }
    }
    StaticLoad {
        alpha_free: (a0 / n0 as f64).to_degrees(),
        model_free: (m0 / n0 as f64).to_degrees(),
        alpha_loaded: (a1 / n1 as f64).to_degrees(),
        model_loaded: (m1 / n1 as f64).to_degrees(),
        max_pressure_shift_kpa: shift,
        max_deadzone_excess_kpa: excess,
    }
}

/// Paper §4.3: measured ≈ 60° and modelled ≈ 52° at a 57° command; 0.92 kg drops α to ≈ 56°
/// while the closed chambers' pressures move inside the deadzone and the modelled α rises.
#[test]
fn static_load_shows_the_deadzone_effect() {
    let s = static_load(&[]);
    println!(
        "2 kPa deadzone: α {:.2}° → {:.2}°, Eq. 5 from measured pressures {:.2}° → {:.2}°, pressures moved ≤ {:.2} kPa, beyond deadzone by ≤ {:.2} kPa",
        s.alpha_free, s.alpha_loaded, s.model_free, s.model_loaded, s.max_pressure_shift_kpa, s.max_deadzone_excess_kpa
    );
    assert!((57.0..64.0).contains(&s.alpha_free), "free-state α {:.2}° (paper ≈ 60°)", s.alpha_free);
    assert!((49.0..57.0).contains(&s.model_free), "free-state modelled α {:.2}° (paper ≈ 52°)", s.model_free);
    assert!(s.alpha_free - s.model_free > 3.0, "free-state model error of several degrees");
    let drop = s.alpha_free - s.alpha_loaded;
    assert!((2.5..8.0).contains(&drop), "0.92 kg drops α by {drop:.2}° (paper ≈ 4°)");
    assert!(s.model_loaded > s.model_free + 1.0, "the deadzone raises the modelled α ({:.2}° → {:.2}°)", s.model_free, s.model_loaded);
    assert!(s.max_pressure_shift_kpa > 0.5, "the closed chambers' pressures move");
    assert!(s.max_deadzone_excess_kpa < 1.5, "…but stay near the deadzone (beyond it by {:.2} kPa)", s.max_deadzone_excess_kpa);

    if let Ok(extra) = std::env::var("SL_EXTRA") {
        for e in extra.split(';') {
            let a = static_load(&["controller.deadzone_kpa=0", e]);
            println!("{e}: no deadzone: α {:.2}° → {:.2}° (drop {:.2}°)", a.alpha_free, a.alpha_loaded, a.alpha_free - a.alpha_loaded);
        }
    }
    let ideal = static_load(&["controller.deadzone_kpa=0"]);
    let drop0 = ideal.alpha_free - ideal.alpha_loaded;
    // Eq. 13 with the paper model: α_L/α_0 = 2ARC1/(2ARC1 + m g L0).
    let pm = PaperModel::new(&PaperModelParams::default(), 6);
    let k2 = 2.0 * pm.area * pm.radius * pm.c1();
    let eq13 = ideal.alpha_free * (1.0 - k2 / (k2 + 0.92 * 9.80665 * 0.35));
    println!("no deadzone: α {:.2}° → {:.2}° (drop {drop0:.2}°; Eq. 13: {eq13:.2}°)", ideal.alpha_free, ideal.alpha_loaded);
    assert!(drop0 > drop + 1.0, "without the deadzone the drop is larger ({drop0:.2}° vs {drop:.2}°)");
    // Eq. 13 is frictionless and uses the paper model's stiffness; the twin's slip elements hold
    // back part of the sag of a weight the hand lowers gently (an instant load, which overshoots
    // through the friction, sags 0.3° more), so agreement is to 40 %.
    assert!((drop0 - eq13).abs() < 0.4 * eq13, "and close to Eq. 13 ({drop0:.2}° vs {eq13:.2}°)");
}

/// A slow up-and-down sweep of the bending pressure difference traces a loop in α; after a
/// pressure step the arm keeps moving once the pressure has settled (creep).
#[test]
fn hysteresis_loop_and_creep() {
    let m = extensa(&["controller.deadzone_kpa=0.5"]);
    let ff = FeedForward::for_scenario(&m.scenario.params);
    let mut st = m.reset(0, 0).unwrap();
    let mut sp = [0.0; 6];
    // Sweep the commanded α 10° → 50° → 10° over 2 × 60 s; record α at the 30° command each way.
    let (mut up, mut down) = (None, None);
    let steps = 12_000;
    for k in 0..steps {
        let phase = k as f64 / steps as f64;
        let cmd = 10.0 + 40.0 * (1.0 - (2.0 * phase - 1.0).abs());
        ff.setpoints(cmd.to_radians(), 0.0, 0.35, &mut sp);
        let out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
        let a = out.arm.unwrap().alpha_rad.to_degrees();
        if (cmd - 30.0).abs() < 0.05 {
            if phase < 0.5 {
                up = Some(a);
            } else {
                down = Some(a);
            }
        }
    }
    let width = down.unwrap() - up.unwrap();
    println!("hysteresis: α at a 30° command, rising {:.2}°, falling {:.2}°: loop width {width:.2}°", up.unwrap(), down.unwrap());
    assert!(width > 0.5, "a loop: falling branch above the rising one by {width:.2}°");

    // Creep: step to the 40° command, let the pressures settle for 3 s, then watch α.
    let mut st = m.reset(0, 0).unwrap();
    ff.setpoints(40f64.to_radians(), 0.0, 0.35, &mut sp);
    let mut alphas = vec![];
    let mut p_settled = vec![];
    for k in 1..=9000 {
        let out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
        alphas.push(out.arm.unwrap().alpha_rad.to_degrees());
        if k == 300 || k == 9000 {
            p_settled.push(out.pressure_kpa[0]);
        }
    }
    let (a3, a_end) = (alphas[299], alphas[8999]);
    let target = a3 + 0.632 * (a_end - a3);
    let t63 = alphas.iter().position(|&a| (a - target) * (a_end - a3).signum() >= 0.0).unwrap() as f64 * 0.01 - 3.0;
    println!(
        "creep: α {a3:.2}° at 3 s → {a_end:.2}° at 90 s with pressure {:.2} → {:.2} kPa; 63 % after {t63:.1} s",
        p_settled[0], p_settled[1]
    );
    assert!((p_settled[0] - p_settled[1]).abs() < 1.0, "pressures settled");
    assert!((a_end - a3).abs() > 0.5, "α keeps moving after the pressure settled");
    assert!((1.0..40.0).contains(&t63), "creep time constant {t63:.1} s");
}

/// With pressures held and damping on, mechanical energy never increases: under Heun at the
/// 0.5 ms substep (the reference) and under the rig's linearly implicit 2 ms step.
#[test]
fn energy_never_increases_with_pressures_held() {
    for integrator in ["heun", "rosenbrock"] {
        let m = extensa(&[&format!("sim.mechanics=\"{integrator}\"")]);
        let Body::Arm(ap) = &m.plant.body else { panic!("arm") };
        let arm = &ap.arm;
        let p = [30e3, -10e3, -40e3, 5e3, 60e3, -20e3];
        let mut st = arm.init_state(&[0.0; 6], None);
        st.payload_kg = 0.5;
        st.load.body_kg = 0.5;
        st.load.from_kg = 0.5;
        // A kick: bent, stretched and moving, the payload swinging.
        st.q[1] += 0.2;
        st.q[5] -= 0.15;
        st.q[6] += 0.01;
        for k in 0..MAX_Q {
            st.qd[k] = 0.3 * ((k % 4) as f64 - 1.5);
        }
        st.load.thd = [0.8, -0.5];
        // The mechanics' step, for which `creep_decay` is made.
        let h = m.plant.substep_s * ap.mech_substeps as f64;
        let mut e_prev = arm.energy(&st, &p);
        let e0 = e_prev;
        let mut rises = 0.0_f64;
        for i in 0..(20.0 / h).round() as usize {
            let t = i as f64 * h;
            if integrator == "heun" {
                arm.step_held(&mut st, &p, &[[0.0; 3]; softpneu::physics::mechanics::MAX_SECTIONS], t, h, &ap.creep_decay);
            } else {
                assert!(arm.step_held_implicit(&mut st, &p, t, h, &ap.creep_decay));
            }
            let e = arm.energy(&st, &p);
            rises = rises.max(e - e_prev);
            e_prev = e;
        }
        println!("{integrator}: energy {e0:.4} J → {e_prev:.4} J over 20 s; largest single-step rise {rises:e} J");
        assert!(e_prev < e0);
        assert!(rises <= 1e-9 * (1.0 + e0.abs()), "{integrator}: energy rose by {rises:e} J in one step");
    }
}

/// 10⁵ random in-bounds actions never produce NaN, pressures outside [vacuum, supply] or
/// lengths beyond the hard limits.
#[test]
fn random_actions_stay_physical() {
    for mode in ["pressure", "valve"] {
        let m = Arc::new(extensa(&[
            &format!("controller.action_mode={mode}"),
            "payload.events = [{t_s = 100.0, mass_kg = 2.0}, {t_s = 300.0, mass_kg = 0.0}]",
        ]));
        let mut env = Env::new(m.clone(), 0).unwrap();
        env.reset(Some(3)).unwrap();
        let space = env.action_space();
        let mut rng = softpneu::env_rng(99, 0);
        use rand::Rng;
        let mut a = vec![0.0; space.len()];
        let mut obs = vec![0.0f32; env.observation_space().len()];
        let mut info = Info::default();
        let (lo, hi) = m.plant.pneu.pressure_bounds();
        let steps = 50_000;
        for k in 0..steps {
            if k % 20 == 0 {
                for (i, x) in a.iter_mut().enumerate() {
                    let u: f64 = rng.random();
                    *x = space.low[i]
                        + (space.high[i] - space.low[i])
                            * if u < 0.1 {
                                0.0
                            } else if u > 0.9 {
                                1.0
                            } else {
                                u
                            };
                }
            }
            env.step_into(&a, &mut obs, &mut info).unwrap();
            assert!(obs.iter().all(|x| x.is_finite()), "finite observation");
            let g = &env.snap.sim.pneu.gas;
            for i in 0..6 {
                assert!(g.p[i] >= lo * (1.0 - 1e-9) && g.p[i] <= hi * (1.0 + 1e-9), "pressure {} Pa out of [{lo}, {hi}]", g.p[i]);
            }
            let Body::Arm(ap) = &m.plant.body else { unreachable!() };
            let st = env.snap.sim.arm.as_ref().unwrap();
            for s in 0..3 {
                for i in 0..6 {
                    let sg = &ap.arm.seg[s][i];
                    let lam = ap.arm.segment_length(&st.q, s, i);
                    let (lmin, lmax) = (sg.l0 + sg.law.x_min, sg.l0 + sg.law.x_max);
                    let slack = 0.02 / 3.0;
                    assert!(lam > lmin - slack && lam < lmax + slack, "segment ({s}, {i}) at {lam} m beyond its limits [{lmin}, {lmax}]");
                }
            }
            if info.n_chambers == 0 {
                unreachable!();
            }
        }
    }
}

/// Reset with the same seed gives the same observation; batched envs equal single envs bit
/// for bit, whatever the thread count, including across autoresets.
#[test]
fn batched_equals_single_bit_for_bit() {
    let m = Arc::new(
        Model::new(
            Scenario::load(Some(&common::scenarios_dir().join("extensa_hold.toml")), &[parse_override("task.episode_s=0.5").unwrap()])
                .unwrap(),
        )
        .unwrap(),
    );
    let n = 5;
    let mut singles: Vec<Env> = (0..n).map(|_| Env::new(m.clone(), 0).unwrap()).collect();
    let (o1, _) = singles[0].reset(Some(11)).unwrap();
    let (o2, _) = Env::new(m.clone(), 0).unwrap().reset(Some(11)).unwrap();
    assert_eq!(o1, o2, "same seed, same first observation");
    for (i, e) in singles.iter_mut().enumerate() {
        e.reset(Some(11 + i as u64)).unwrap();
    }
    let mut rng = softpneu::env_rng(5, 0);
    use rand::Rng;
    let al = singles[0].action_space().len();
    let actions: Vec<Vec<f64>> = (0..120).map(|_| (0..n * al).map(|_| -80.0 + 260.0 * rng.random::<f64>()).collect()).collect();
    // Singles: step; when an episode ends, the next step is a reset (gymnasium NEXT_STEP).
    let mut single_obs = vec![];
    let mut ended = vec![false; n];
    for a in &actions {
        let mut row = vec![];
        for (i, e) in singles.iter_mut().enumerate() {
            if ended[i] {
                let (o, _) = e.reset(None).unwrap();
                ended[i] = false;
                row.extend(o.iter().map(|x| x.to_bits()));
            } else {
                let (o, _, te, tr, _) = e.step(&a[i * al..(i + 1) * al]).unwrap();
                ended[i] = te || tr;
                row.extend(o.iter().map(|x| x.to_bits()));
            }
        }
        single_obs.push(row);
    }
    for threads in [1, 2] {
        let mut b = BatchEnv::new(m.clone(), n, Some(threads)).unwrap();
        let ol = b.obs_len();
        let mut obs = vec![0.0f32; n * ol];
        let mut infos = vec![Info::default(); n];
        b.reset(Some(11), None, &mut obs, &mut infos).unwrap();
        let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        for (k, a) in actions.iter().enumerate() {
            b.step(a, &mut obs, &mut r, &mut te, &mut tr, &mut infos).unwrap();
            let bits: Vec<u32> = obs.iter().map(|x| x.to_bits()).collect();
            assert_eq!(bits, single_obs[k], "{threads} threads, step {k}");
        }
    }
}
