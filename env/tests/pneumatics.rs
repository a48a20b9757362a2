//! Acceptance tests of the pneumatic layer against its physical laws (issue: pneumatic layer).

mod common;

use common::model;
use rand::{Rng, SeedableRng};
use softpneu::consts::R_AIR;
use softpneu::{step, Action, Model, State};

const P_ATM: f64 = 101_325.0;

/// A closed chamber (valves shut) whose volume swings by 10 % keeps P·V^k constant (the
/// polytropic thermal model, the limit case of the heat-transfer one).
#[test]
fn closed_chamber_follows_polytrope_through_full_step() {
    let m = model(
        r#"
        [chamber]
        thermal_model = "polytropic"
        count = 1
        initial_pressure_kpa = 50.0
        dead_volume_ml = 0.0
        k_volume = 1.2
        [tube]
        length_m = 0.0
        [controller]
        action_mode = "valve"
        [bench]
        volume_ml = 100.0
        volume_amplitude = 0.1
        volume_frequency_hz = 0.25
        "#,
    );
    let mut st = m.reset(0, 0).unwrap();
    let p0 = st.pneu.gas.p[0];
    let v0 = 100e-6;
    let mut worst: f64 = 0.0;
    let mut v_span = (f64::INFINITY, 0.0_f64);
    for k in 1..=400 {
        step(&m, &mut st, &Action::Valve(&[0.0, 0.0])).unwrap();
        let t = k as f64 * 0.01;
        let v = v0 * (1.0 + 0.1 * (std::f64::consts::TAU * 0.25 * t).sin());
        v_span = (v_span.0.min(v), v_span.1.max(v));
        let inv = st.pneu.gas.p[0] * v.powf(1.2) / (p0 * v0.powf(1.2));
        worst = worst.max((inv - 1.0).abs());
    }
    assert!(v_span.1 / v_span.0 > 1.2, "volume changed by ±10 %");
    assert!(worst < 0.005, "P·V^1.2 drifted by {:.3} %", worst * 100.0);
    assert!(worst < 1e-5, "Heun at 0.5 ms holds the polytrope to {worst:e}");
}

fn random_valve_run(extra: &str, losses: &str, seconds: f64, seed: u64) -> (Model, State) {
    let losses = format!("tube.losses={losses}");
    let m = common::model_with(
        &format!(
            r#"
        [controller]
        action_mode = "valve"
        {extra}
        "#
        ),
        &["tube.model=segmented", &losses],
    );
    let mut st = m.reset(seed, 0).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = m.chambers();
    let mut duties = vec![0.0; 2 * n];
    for _ in 0..(seconds / m.control_period_s()) as usize {
        for d in duties.iter_mut() {
            *d = if rng.random::<f64>() < 0.3 { rng.random::<f64>() } else { 0.0 };
        }
        step(&m, &mut st, &Action::Valve(&duties)).unwrap();
    }
    (m, st)
}

/// Over a 10 s random valve sequence, air in − air out = change of stored air (chambers and
/// lines) within 0.1 %. Isothermal exponents make the chamber's mass an independent quantity,
/// P·V/(R T), so this checks the pressure ODE (Eq. of Richer & Hurmuzlu with k = 1) and the
/// line's mass balance against the integrated valve flows, for both line losses (the
/// frequency-dependent line's nodes hold their air at their own temperatures).
#[test]
fn air_mass_is_conserved_through_the_line_over_random_valve_sequence() {
    for losses in ["quasi_steady", "frequency_dependent"] {
        air_mass_is_conserved_through_a_line_with(losses);
    }
}

fn air_mass_is_conserved_through_a_line_with(losses: &str) {
    let (m, st) = random_valve_run(
        "[chamber]\nthermal_model = \"polytropic\"\nk_in = 1.0\nk_out = 1.0\nk_volume = 1.0\n[bench]\nvolume_amplitude = 0.1\nvolume_frequency_hz = 0.3",
        losses,
        10.0,
        7,
    );
    let plant = m.plant_of(&st);
    let rt = R_AIR * 293.15;
    let n = m.chambers();
    let v_dead = plant.pneu.v_dead_m3;
    let t = st.substep as f64 * plant.substep_s;
    let mut stored_end = 0.0;
    for i in 0..n {
        let phase = std::f64::consts::TAU * i as f64 / n as f64;
        let v = 200e-6 * (1.0 + 0.1 * ((std::f64::consts::TAU * 0.3 * t + phase).sin() - phase.sin()));
        stored_end += st.pneu.gas.p[i] * (v + v_dead) / rt;
    }
    stored_end += plant.pneu.line_mass_kg(&st.pneu);
    let v_line = plant.pneu.line.volume_m3();
    let stored_start = n as f64 * P_ATM * (200e-6 + v_dead + v_line) / rt;
    let net_in = st.pneu.gas.supplied_kg - st.pneu.gas.exhausted_kg;
    let moved = st.pneu.gas.supplied_kg + st.pneu.gas.exhausted_kg;
    let residual = (stored_end - stored_start) - net_in;
    assert!(moved > 1e-3, "the sequence moved real air: {moved} kg");
    assert!(
        residual.abs() < 1e-3 * moved,
        "{losses}: residual {residual:e} kg of {moved:e} kg moved ({:.4} %)",
        residual.abs() / moved * 100.0
    );
}

/// With finite reservoirs and the default (non-isothermal) exponents the bookkeeping closes
/// too: chambers (with their lines, and the valve blocks' volumes at the lines' node 0) +
/// reservoirs = start + pumped in − pumped out.
#[test]
fn air_mass_balance_closes_with_reservoirs() {
    for (block, losses) in [(0.0, "quasi_steady"), (3.0, "quasi_steady"), (3.0, "frequency_dependent")] {
        air_mass_balance_closes_with_reservoirs_and_a_block_of(block, losses);
    }
}

fn air_mass_balance_closes_with_reservoirs_and_a_block_of(block_ml: f64, losses: &str) {
    let (m, st) = random_valve_run(
        &format!(
            "[supply]\nreservoir_volume_l = 0.5\npump_flow_l_min = 20.0\n[vacuum]\nreservoir_volume_l = 0.5\npump_flow_l_min = 40.0\n\
             [tube]\nmanifold_volume_ml = {block_ml:?}"
        ),
        losses,
        10.0,
        11,
    );
    let plant = m.plant_of(&st);
    let g = &st.pneu.gas;
    let rt = R_AIR * 293.15;
    let reservoirs = |ps: f64, pv: f64| ps * 0.5e-3 / rt + pv * 0.5e-3 / rt;
    let chambers: f64 = g.m[..m.chambers()].iter().sum::<f64>() + plant.pneu.line_mass_kg(&st.pneu);
    let chambers0 = m.chambers() as f64 * P_ATM * (200e-6 + plant.pneu.v_dead_m3 + plant.pneu.line.volume_m3()) / rt;
    let total = chambers + reservoirs(g.p_supply, g.p_vacuum);
    let total0 = chambers0 + reservoirs(plant.pneu.supply.p_set, plant.pneu.vacuum.p_set);
    let residual = total - total0 - (g.pumped_in_kg - g.pumped_out_kg);
    assert!(g.pumped_in_kg > 1e-4 && g.pumped_out_kg > 1e-4, "both pumps ran");
    assert!(g.p_supply < plant.pneu.supply.p_set, "the supply sagged under demand");
    assert!(residual.abs() < 1e-9, "{losses}, {block_ml} mL: residual {residual:e} kg");
}

/// With the delay model a pressure step through a 2 m tube reaches the chamber after L/c ≈ 5.8 ms, not before.
#[test]
fn delay_model_delays_the_pressure_step_by_length_over_c() {
    let first_response = |tube_m: f64| {
        let m = model(&format!(
            r#"
            [sim]
            substep_s = 0.0001
            control_period_s = 0.0001
            [valve]
            open_delay_s = 0.0
            [tube]
            model = "delay"
            length_m = {tube_m}
            [chamber]
            count = 1
            [controller]
            action_mode = "valve"
            "#
        ));
        let mut st = m.reset(0, 0).unwrap();
        for k in 1..=300 {
            step(&m, &mut st, &Action::Valve(&[1.0, 0.0])).unwrap();
            if st.pneu.gas.p[0] > P_ATM + 1.0 {
                return k as f64 * 1e-4;
            }
        }
        panic!("no response in 30 ms");
    };
    let t2 = first_response(2.0);
    assert!((0.0058..=0.0061).contains(&t2), "2 m tube: first response at {:.2} ms, expected ≈ 5.83 ms", t2 * 1e3);
    let t0 = first_response(0.0);
    assert!(t0 <= 0.0002, "no tube: immediate response, got {:.2} ms", t0 * 1e3);
}

struct Recorded {
    p_kpa: Vec<Vec<f64>>,
    mass_kg: Vec<Vec<f64>>,
    switches: Vec<Vec<u64>>,
}

fn run_setpoints(m: &Model, setpoints: &[f64], seconds: f64, seed: u64) -> Recorded {
    let mut st = m.reset(seed, 0).unwrap();
    let mut rec = Recorded { p_kpa: vec![], mass_kg: vec![], switches: vec![] };
    for _ in 0..(seconds / m.control_period_s()).round() as usize {
        let out = step(m, &mut st, &Action::Pressure(setpoints)).unwrap();
        rec.p_kpa.push(out.pressure_kpa[..m.chambers()].to_vec());
        rec.mass_kg.push(out.mass_kg[..m.chambers()].to_vec());
        rec.switches.push(st.pneu.valves.iter().map(|v| v.switches).collect());
    }
    rec
}

/// The 2 kPa-deadzone controller reaches setpoints across −90…+200 kPa and then holds them
/// within the deadzone plus sensor noise and half its quantum; with its valves shut a chamber
/// keeps its air (its pressure still relaxes as the gas exchanges heat with the wall).
#[test]
fn controller_reaches_and_holds_setpoints_across_range() {
    let m = model(r#"include = "pneumatic_bench.toml""#);
    let deadzone = 2.0;
    let tol = deadzone + 3.0 * 0.3 + 0.5;
    for set in [[-90.0, -60.0, -20.0, 0.0, 30.0, 60.0], [90.0, 120.0, 150.0, 175.0, 190.0, 200.0]] {
        let rec = run_setpoints(&m, &set, 8.0, 3);
        let settled = &rec.p_kpa[rec.p_kpa.len() - 200..];
        for (i, &target) in set.iter().enumerate() {
            let worst = settled.iter().map(|p| (p[i] - target).abs()).fold(0.0, f64::max);
            assert!(worst <= tol, "chamber {i}: setpoint {target} kPa, held within {worst:.2} kPa > {tol}");
        }
        // Wherever neither valve of a chamber switched for a whole second, its pressure is constant.
        let k0 = rec.p_kpa.len() - 100;
        for i in 0..6 {
            let quiet = rec.switches[k0 - 5][2 * i..2 * i + 2] == rec.switches[rec.p_kpa.len() - 1][2 * i..2 * i + 2];
            if quiet {
                let a = rec.mass_kg[k0][i];
                let b = rec.mass_kg[rec.p_kpa.len() - 1][i];
                // The line still breathes with the chamber as its gas cools (≈ 3e-5 of its air).
                assert!((a - b).abs() < 1e-4 * a, "chamber {i} with shut valves changed its air {a} → {b} kg");
            }
        }
    }
}

/// No valve switches faster than its maximum frequency, whatever the controller demands.
#[test]
fn no_valve_switches_faster_than_its_maximum() {
    let m = model(
        r#"
        include = "pneumatic_bench.toml"
        [sim]
        control_period_s = 0.0005
        [controller]
        deadzone_kpa = 0.0
        [pressure_sensor]
        noise_std_kpa = 2.0
        "#,
    );
    let mut st = m.reset(5, 0).unwrap();
    let period = 1.0 / 350.0;
    let n_valves = 12;
    let mut last_edge = vec![f64::NEG_INFINITY; n_valves];
    let mut prev = vec![0_u64; n_valves];
    let mut edges = 0;
    for k in 1..=4000 {
        step(&m, &mut st, &Action::Pressure(&[100.0, 0.0, -50.0, 150.0, 20.0, 190.0])).unwrap();
        let t = k as f64 * 0.0005;
        for (j, v) in st.pneu.valves.iter().enumerate() {
            let d = v.switches - prev[j];
            assert!(d <= 1, "valve {j} opened {d} times in one 0.5 ms substep");
            if d == 1 {
                assert!(t - last_edge[j] >= period - 0.0005 - 1e-12, "valve {j}: openings {:.3} ms apart", (t - last_edge[j]) * 1e3);
                last_edge[j] = t;
                edges += 1;
            }
            prev[j] = v.switches;
        }
    }
    assert!(edges > 1000, "a zero deadzone with noisy sensors keeps valves busy ({edges} openings)");
}

fn trajectory(substep: f64, mode: &str) -> Vec<f64> {
    let program = if mode == "valve" {
        "duty = [0.6, 0.0, 0.3, 0.2, 0.9, 0.0, 0.0, 0.7, 0.45, 0.45, 0.1, 0.8]"
    } else {
        "pressure_kpa = [150.0, -60.0, 80.0, 10.0, 190.0, -30.0]"
    };
    let m = model(&format!(
        r#"
        include = "pneumatic_bench.toml"
        [sim]
        substep_s = {substep}
        [controller]
        action_mode = "{mode}"
        [pressure_sensor]
        noise_std_kpa = 0.0
        quantum_kpa = 0.0
        [bench]
        volume_amplitude = 0.05
        volume_frequency_hz = 1.0
        [[program.steps]]
        t_s = 0.0
        {program}
        "#
    ));
    let mut st = m.reset(0, 0).unwrap();
    let mut buf = Vec::new();
    let mut out = Vec::new();
    for _ in 0..100 {
        softpneu::protocol::action_at(&m, &m.scenario.params.program, 0.0, &mut buf);
        let a = if mode == "valve" { Action::Valve(&buf) } else { Action::Pressure(&buf) };
        let o = step(&m, &mut st, &a).unwrap();
        out.extend_from_slice(&o.pressure_kpa[..6]);
    }
    out
}

/// Halving the substep changes a 1 s pressure trajectory by < 0.5 % (of its pressure span),
/// both open loop (PWM duties) and under the deadzone controller.
#[test]
fn halving_the_substep_changes_trajectories_below_half_percent() {
    for mode in ["valve", "pressure"] {
        let a = trajectory(0.0005, mode);
        let b = trajectory(0.00025, mode);
        let span = b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let diff = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let rel = diff / span;
        println!("{mode}: max |Δp| = {diff:.4} kPa of {span:.1} kPa ({:.3} %)", rel * 100.0);
        assert!(rel < 0.005, "{mode}: halving the substep moved the trajectory by {:.3} %", rel * 100.0);
    }
}

/// Same seed → bit-identical trajectories; a state serialised mid-run and restored continues
/// bit-identically; different env indices get different noise.
#[test]
fn deterministic_and_replayable_from_serialised_state() {
    let m = model(
        r#"
        include = "pneumatic_demo.toml"
        [supply]
        reservoir_volume_l = 1.0
        "#,
    );
    let bits = |st: &State| st.pneu.gas.p.iter().chain(&st.pneu.gas.m).map(|x| x.to_bits()).collect::<Vec<_>>();
    let run = |st: &mut State, from: usize, to: usize| {
        let mut buf = Vec::new();
        let mut obs = Vec::new();
        for k in from..to {
            softpneu::protocol::action_at(&m, &m.scenario.params.program, k as f64 * 0.01, &mut buf);
            let o = step(&m, st, &Action::Pressure(&buf)).unwrap();
            obs.extend(o.pressure_meas_kpa.iter().map(|x| x.to_bits()));
        }
        obs
    };
    let mut a = m.reset(9, 0).unwrap();
    let mut b = m.reset(9, 0).unwrap();
    let oa = run(&mut a, 0, 600);
    let ob = run(&mut b, 0, 300);
    let json = serde_json::to_string(&b).unwrap();
    let mut c: State = serde_json::from_str(&json).unwrap();
    assert_eq!(serde_json::to_string(&c).unwrap(), json, "re-serialising a restored state gives the same bytes");
    let oc = run(&mut c, 300, 600);
    assert_eq!(oa[..ob.len()], ob[..]);
    assert_eq!(oa[ob.len()..], oc[..], "restored state continues bit-identically");
    assert_eq!(bits(&a), bits(&c));
    let mut d = m.reset(9, 1).unwrap();
    let od = run(&mut d, 0, 600);
    assert_ne!(oa, od, "env index 1 has its own noise stream");
}

/// Domain randomisation: a distribution on any numeric field is sampled per episode from the
/// env's stream, inside its bounds, identically for the same (seed, env index).
#[test]
fn randomised_fields_are_sampled_per_episode() {
    let m = model(
        r#"
        include = "pneumatic_bench.toml"
        [controller]
        deadzone_kpa = { uniform = [0.5, 3.0] }
        [valve]
        sonic_conductance_dm3_s_bar = { log_uniform = [0.2, 0.5] }
        [tube]
        length_m = { normal = [2.0, 0.5] }
        "#,
    );
    assert_eq!(m.scenario.randomized.len(), 3);
    let mut seen = Vec::new();
    for env in 0..20 {
        let st = m.reset(1, env).unwrap();
        assert_eq!(st.sampled.len(), 3, "a randomised episode keeps what it drew");
        let plant = m.plant_of(&st);
        let dz = plant.pneu.controller.deadzone_pa / 1e3;
        assert!((0.5..=3.0).contains(&dz));
        assert!(plant.pneu.tube.delay_s > 0.0);
        seen.push(dz.to_bits());
        let again = m.reset(1, env).unwrap();
        assert_eq!(again.sampled, st.sampled);
        assert_eq!(m.plant_of(&again), plant);
    }
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), 20, "every env draws its own deadzone");
}

/// Open-loop pressure trajectory of one chamber filled and drained through its line (rounded
/// to nothing: raw true pressures every control period).
fn line_trajectory(extra: &str) -> Vec<f64> {
    let m = common::model_with(
        &format!(
            r#"
        include = "pneumatic_bench.toml"
        [controller]
        action_mode = "valve"
        [pressure_sensor]
        noise_std_kpa = 0.0
        quantum_kpa = 0.0
        {extra}
        "#
        ),
        common::FIDELITY,
    );
    let mut st = m.reset(0, 0).unwrap();
    let mut out = Vec::new();
    for k in 0..150 {
        let d = if k < 50 {
            [0.6, 0.0]
        } else if k < 100 {
            [0.0, 0.4]
        } else {
            [0.3, 0.2]
        };
        let duties: Vec<f64> = (0..6).flat_map(|_| d).collect();
        let o = step(&m, &mut st, &Action::Valve(&duties)).unwrap();
        out.extend_from_slice(&o.pressure_kpa[..6]);
    }
    out
}

fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let span = b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / span
}

/// The segmented line converges in its number of segments over a 1.5 s fill / drain / PWM
/// sequence (max |Δp| as a fraction of the pressure span): the quasi-steady line's default 16 is
/// within 0.5 % of 32; the frequency-dependent line, whose higher modes ring longer at the
/// valves' edges, needs 32, within 0.5 % of 64 (at 16 it is 1.0 % off 64, at 24 0.6 %).
#[test]
fn line_converges_in_the_number_of_segments() {
    for (losses, coarse) in [("quasi_steady", [4, 8, 16]), ("frequency_dependent", [8, 16, 32])] {
        let run = |n: usize| line_trajectory(&format!("[tube]\nsegments = {n}\nlosses = \"{losses}\""));
        let fine = run(2 * coarse[2]);
        let rel: Vec<f64> = coarse.iter().map(|&n| max_rel_diff(&run(n), &fine)).collect();
        println!(
            "{losses}: N = {coarse:?}: max |Δp| vs N = {}: {:.3} %, {:.3} %, {:.3} % of span",
            2 * coarse[2],
            rel[0] * 100.0,
            rel[1] * 100.0,
            rel[2] * 100.0
        );
        assert!(rel[0] > rel[1] && rel[1] > rel[2], "{losses}: refining the line brings it closer: {rel:?}");
        assert!(rel[2] < 0.005, "{losses}: N = {} differs from N = {} by {:.3} %", coarse[2], 2 * coarse[2], rel[2] * 100.0);
    }
}

/// With the segmented line the delay emerges from the segments: a valve step reaches the
/// chamber about L/c later (isothermal wave speed √(R T) ≈ 290 m/s: 6.9 ms for 2 m), and a
/// sensor at the manifold sees the step long before the chamber does.
#[test]
fn segmented_line_delays_the_step_and_the_manifold_leads() {
    let m = common::model_with(
        r#"
        [sim]
        substep_s = 0.0001
        control_period_s = 0.0001
        [valve]
        open_delay_s = 0.0
        [tube]
        segments = 32
        manifold_volume_ml = 1.0
        [chamber]
        count = 1
        [controller]
        action_mode = "valve"
        [pressure_sensor]
        location = "manifold"
        noise_std_kpa = 0.0
        quantum_kpa = 0.0
        "#,
        common::FIDELITY,
    );
    let mut st = m.reset(0, 0).unwrap();
    let (mut chamber_at, mut manifold_at) = (None, None);
    for k in 1..=300 {
        let o = step(&m, &mut st, &Action::Valve(&[1.0, 0.0])).unwrap();
        let t = k as f64 * 1e-4;
        if manifold_at.is_none() && o.pressure_meas_kpa[0] > 1.0 {
            manifold_at = Some(t);
        }
        // 1 % of the 100 kPa step: the lumped line's dispersive precursor is far below it.
        if chamber_at.is_none() && o.pressure_kpa[0] > 1.0 {
            chamber_at = Some(t);
        }
    }
    let (tc, tm) = (chamber_at.expect("chamber responds"), manifold_at.expect("manifold responds"));
    let l_over_c = 2.0 / (R_AIR * 293.15).sqrt();
    println!("manifold at {:.2} ms, chamber at {:.2} ms, L/c = {:.2} ms", tm * 1e3, tc * 1e3, l_over_c * 1e3);
    assert!(tm < 0.001, "the manifold sees the valve at once: {:.2} ms", tm * 1e3);
    assert!((0.8 * l_over_c..1.6 * l_over_c).contains(&tc), "chamber first responds at {:.2} ms, L/c = {:.2} ms", tc * 1e3, l_over_c * 1e3);
}

/// Heat transfer: a chamber filled fast and shut sags as its hot gas cools to the wall, and one
/// drained fast recovers as its cold gas warms; each relaxes with the stated time constant.
#[test]
fn pressure_sags_after_a_fill_and_recovers_after_a_drain() {
    let m = common::model_with(
        r#"
        include = "pneumatic_bench.toml"
        [chamber]
        count = 2
        initial_pressure_kpa = 50.0
        heat_time_constant_s = 1.0
        [controller]
        action_mode = "valve"
        "#,
        common::FIDELITY,
    );
    let mut st = m.reset(0, 0).unwrap();
    for _ in 0..20 {
        step(&m, &mut st, &Action::Valve(&[1.0, 0.0, 0.0, 1.0])).unwrap();
    }
    let mut p = Vec::new();
    for _ in 0..400 {
        let o = step(&m, &mut st, &Action::Valve(&[0.0; 4])).unwrap();
        p.push([o.pressure_kpa[0], o.pressure_kpa[1]]);
    }
    let (filled, drained) = (p[10], p[10]);
    let (f_end, d_end) = (p[399][0], p[399][1]);
    assert!(f_end < filled[0] - 2.0, "filled chamber sags: {:.2} → {f_end:.2} kPa", filled[0]);
    assert!(d_end > drained[1] + 2.0, "drained chamber recovers: {:.2} → {d_end:.2} kPa", drained[1]);
    // Exponential with τ = 1 s: the remaining deviation from the end value after 1 s is e^{-1}
    // of that at 0.1 s, give or take the line's ringing and the 4 s horizon's residual.
    let decay = |c: usize| (p[110][c] - p[399][c]) / (p[10][c] - p[399][c]);
    for c in [0, 1] {
        let ratio = decay(c);
        assert!((ratio - (-1.0f64).exp()).abs() < 0.05, "chamber {c}: decay ratio over 1 s {ratio:.3}, expected e⁻¹ = 0.368");
    }
}

/// A leak vents the chamber to atmosphere and its air is booked as exhausted: stored +
/// exhausted stays the starting air.
#[test]
fn a_leaking_chamber_loses_its_air_to_the_books() {
    let m = model(
        r#"
        include = "pneumatic_bench.toml"
        [chamber]
        count = 1
        initial_pressure_kpa = 100.0
        leak_conductance_dm3_s_bar = 0.002
        [controller]
        action_mode = "valve"
        "#,
    );
    let mut st = m.reset(0, 0).unwrap();
    let pm = &m.plant.pneu;
    let start = st.pneu.gas.m[0] + pm.line_mass_kg(&st.pneu);
    for _ in 0..200 {
        step(&m, &mut st, &Action::Valve(&[0.0, 0.0])).unwrap();
    }
    let g = &st.pneu.gas;
    let now = g.m[0] + pm.line_mass_kg(&st.pneu);
    assert!(g.p[0] < P_ATM + 98e3, "the leak lowered the pressure: {} Pa", g.p[0]);
    assert!(((now + g.exhausted_kg) - start).abs() < 1e-12 * start.max(1e-9) + 1e-15, "{now} + {} ≠ {start}", g.exhausted_kg);
}

fn tradeoff(extra: &[&str], deadzones: &[f64]) -> Vec<softpneu::experiments::deadzone::DeadzonePoint> {
    use softpneu::experiments::deadzone::{tradeoff, DeadzoneSpec};
    let spec = DeadzoneSpec { deadzones_kpa: deadzones.to_vec(), ..Default::default() };
    let ov: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    let points = tradeoff(&spec, 0, &softpneu::scenario::Rig::shipped(&ov), &softpneu::error::no_progress).unwrap();
    for p in &points {
        println!(
            "{extra:?} deadzone {:.1} kPa: true p-p {:.2} kPa, {:.1} openings/s/chamber, steady error {:.2} kPa, mean {:.2} kPa",
            p.deadzone_kpa, p.oscillation_kpa, p.openings_per_s, p.steady_error_kpa, p.mean_pressure_kpa
        );
    }
    points
}

/// The paper's §3.3.1 behaviour on the ExtenSA rig as shipped (segmented line, heat transfer,
/// 1 kPa sensor quantum, on-off law), holding 80 kPa: without a deadzone a sustained limit cycle
/// of the TRUE chamber pressure well above the sensor's 1 kPa precision; at the paper's 2 kPa the
/// pressure holds within it and the valves fall quiet; between, the steady error grows with the
/// deadzone while the oscillation shrinks.
#[test]
fn deadzone_trades_oscillation_for_steady_error_on_the_extensa_rig() {
    let p = tradeoff(&[], &[0.0, 1.0, 2.0, 3.0]);
    assert!(p[0].oscillation_kpa > 2.0, "limit cycle above twice the 1 kPa precision at 0 kPa: {:?}", p[0]);
    assert!(p[0].openings_per_s > 20.0, "the valves keep cycling at 0 kPa: {:?}", p[0]);
    assert!(p[2].oscillation_kpa < 1.0 && p[2].openings_per_s < 0.1 * p[0].openings_per_s, "steady at 2 kPa: {p:?}");
    assert!(
        p[2].steady_error_kpa > p[0].steady_error_kpa + 1.0 && p[3].steady_error_kpa > p[2].steady_error_kpa + 0.5,
        "steady error grows: {p:?}"
    );
    for w in p.windows(2) {
        assert!(w[1].oscillation_kpa < w[0].oscillation_kpa + 0.2, "oscillation does not grow with the deadzone: {w:?}");
    }
    for q in &p {
        assert!((q.mean_pressure_kpa - 80.0).abs() < q.deadzone_kpa + 1.0, "held near 80 kPa: {q:?}");
    }
}

/// The cycle's causes are the ones the paper names: it shrinks with a shorter tube (less
/// transport delay) and grows with a slower valve (a longer PWM period, so more air per decision).
#[test]
fn the_limit_cycle_follows_tube_delay_and_switching_limit() {
    let p = tradeoff(&[], &[0.0]);
    let short = tradeoff(&["tube.length_m=0.5"], &[0.0]);
    let slow = tradeoff(&["valve.max_switching_hz=100"], &[0.0]);
    assert!(short[0].oscillation_kpa < 0.6 * p[0].oscillation_kpa, "a shorter tube shrinks the cycle: {short:?} vs {:?}", p[0]);
    assert!(slow[0].oscillation_kpa > 1.2 * p[0].oscillation_kpa, "a slower valve grows it: {slow:?} vs {:?}", p[0]);
}

/// Under the saturated proportional duty law (`experiments::deadzone::PROPORTIONAL_LAW`, the
/// other reading of on-off PWM control) a decision just outside the band is a 0.3-duty pulse,
/// and the loop holds within the sensor's precision even without a deadzone, while the steady
/// error still grows with it: the law decides whether the paper's oscillation appears
/// (docs/pneumatics.md, "The deadzone trade-off").
#[test]
fn under_the_proportional_law_no_limit_cycle_emerges() {
    use softpneu::experiments::deadzone::PROPORTIONAL_LAW;
    let p = tradeoff(PROPORTIONAL_LAW, &[0.0, 2.0]);
    assert!(p[0].oscillation_kpa < 1.0, "no cycle above the precision at 0 kPa: {:?}", p[0]);
    assert!(p[1].steady_error_kpa > p[0].steady_error_kpa + 1.0, "steady error grows: {p:?}");
}

/// With the sensor at the manifold the controller sees the valves' pulses before the line filters
/// them: the loop keeps chattering even at the paper's 2 kPa (the documented reason the default
/// sensor sits at the chamber).
#[test]
fn manifold_sensor_keeps_the_loop_chattering_at_the_paper_deadzone() {
    let chamber = tradeoff(&[], &[2.0]);
    let manifold = tradeoff(&["pressure_sensor.location=manifold", "tube.manifold_volume_ml=5.0"], &[2.0]);
    assert!(manifold[0].openings_per_s > 10.0 * chamber[0].openings_per_s, "{manifold:?} vs {chamber:?}");
}

/// A per-chamber leak drains only the chamber it is given to, and its air is booked as
/// exhausted; the sealed chamber beside it keeps its pressure.
#[test]
fn a_per_chamber_leak_drains_only_its_chamber() {
    let m = model(
        r#"
        include = "pneumatic_bench.toml"
        [chamber]
        count = 2
        initial_pressure_kpa = 100.0
        leak_conductance_dm3_s_bar = 0.5
        leak_per_chamber_dm3_s_bar = [0.0, 0.002]
        [controller]
        action_mode = "valve"
        "#,
    );
    let mut st = m.reset(0, 0).unwrap();
    let pm = &m.plant.pneu;
    let start = st.pneu.gas.m[0] + st.pneu.gas.m[1] + pm.line_mass_kg(&st.pneu);
    let p0 = st.pneu.gas.p[0];
    for _ in 0..200 {
        step(&m, &mut st, &Action::Valve(&[0.0; 4])).unwrap();
    }
    let g = &st.pneu.gas;
    assert!((g.p[0] - p0).abs() < 1.0, "the sealed chamber keeps its pressure: {} → {} Pa", p0, g.p[0]);
    assert!(g.p[1] < P_ATM + 98e3, "the leaky chamber loses pressure: {} Pa", g.p[1]);
    let now = g.m[0] + g.m[1] + pm.line_mass_kg(&st.pneu);
    assert!(g.exhausted_kg > 0.0 && ((now + g.exhausted_kg) - start).abs() < 1e-12 * start + 1e-15, "{now} + {} ≠ {start}", g.exhausted_kg);
}

/// A sensor at the manifold reads node 0 of the line. With the valve block's volume there, what
/// it reads converges as the line is refined, and the loop holds its setpoint within the
/// deadzone: the chamber held at 80 kPa differs by less than 0.5 % between 16 and 32 segments.
/// Without a block volume node 0 is one segment, which vanishes as the line is refined (the held
/// pressure then rose with the segment count: 85.75 / 91.44 / 93.37 kPa at 8 / 16 / 32), so that
/// is refused naming both fields.
#[test]
fn a_manifold_sensor_converges_in_the_segments_with_the_valve_blocks_volume() {
    let text = |segments: usize, volume: f64| {
        format!(
            r#"
            include = "extensa.toml"
            [program]
            duration_s = 4.0
            [[program.steps]]
            t_s = 0.0
            pressure_kpa = [80.0]
            [pressure_sensor]
            location = "manifold"
            [tube]
            segments = {segments}
            manifold_volume_ml = {volume:?}
            "#
        )
    };
    let held = |segments: usize| {
        let m = std::sync::Arc::new(common::model_with(&text(segments, 5.0), &[]));
        let trace = softpneu::protocol::run(m, 0, &softpneu::error::no_progress).unwrap();
        let (t, p) = (trace.column("time_s").unwrap(), trace.column("pressure_0_kpa").unwrap());
        let last: Vec<f64> = t.iter().zip(&p).filter(|(t, _)| **t > 3.0).map(|(_, p)| *p).collect();
        last.iter().sum::<f64>() / last.len() as f64
    };
    let (p16, p32) = (held(16), held(32));
    println!("held at 80 kPa through a manifold sensor: {p16:.3} kPa (16 segments), {p32:.3} kPa (32)");
    assert!((p16 - p32).abs() < 0.005 * p32, "{p16} vs {p32} kPa");
    assert!((p32 - 80.0).abs() < 2.0, "holds within the 2 kPa deadzone: {p32} kPa");
    let s = softpneu::Scenario::from_toml_str(&text(16, 0.0), "<test>", &common::scenarios_dir(), &[]).unwrap();
    let e = Model::new(s).unwrap_err().to_string();
    assert!(e.contains("pressure_sensor.location") && e.contains("tube.manifold_volume_ml"), "{e}");
}

/// A reservoir that its valves empty faster than the explicit stages can follow is refused when
/// the scenario is built: with every chamber's valve drawing choked flow (ISO 6358, ṁ = C ρ0 p),
/// the isothermal reservoir relaxes at λ = n C ρ0 R T / V, and λ h ≤ 1 is asked of it as of the
/// chambers (`PneumaticModel::reservoir_rate`). The bound is where the physics diverges: just
/// inside it a full-range bang-bang holds for 2 s, while the plant changed past the check to a
/// third of it goes to a negative pressure within milliseconds.
#[test]
fn reservoirs_too_small_for_the_substep_are_refused_where_they_would_diverge() {
    use softpneu::error::ScenarioError;
    use softpneu::scenario::parse_override;
    use softpneu::Error;
    use std::sync::Arc;
    let build = |field: &str, v: f64| {
        softpneu::Scenario::builtin("extensa_reach", &[parse_override(&format!("{field}={v}")).unwrap()]).and_then(Model::new)
    };
    let bang_bang = |m: &Model| -> Result<(), Error> {
        let mut st = m.reset(0, 0)?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..200 {
            let sp: Vec<f64> = (0..m.chambers()).map(|_| if rng.random::<bool>() { -90.0 } else { 200.0 }).collect();
            step(m, &mut st, &Action::Pressure(&sp))?;
        }
        Ok(())
    };
    for field in ["supply.reservoir_volume_l", "vacuum.reservoir_volume_l"] {
        match build(field, 3e-4) {
            Err(Error::Scenario(ScenarioError::Inconsistent { fields, message, .. })) => {
                assert_eq!(fields, [field, "sim.substep_s"]);
                assert!(message.contains("needs at least"), "{message}");
            }
            r => panic!("{field} = 0.3 mL: {:?}", r.map(|_| ())),
        }
        // λ h = 0.9 at 1 mL: accepted, and it simulates.
        let m = build(field, 1e-3).unwrap();
        bang_bang(&m).unwrap_or_else(|e| panic!("{field} = 1 mL: {e}"));
        let mut past = build(field, 1e-3).unwrap();
        let pm = Arc::make_mut(&mut past.plant.pneu);
        if field.starts_with("supply") {
            pm.supply.volume_m3 = 0.3e-6;
        } else {
            pm.vacuum.volume_m3 = 0.3e-6;
        }
        assert!(matches!(bang_bang(&past), Err(Error::Numerical(_))), "{field}: a third of the bound diverges");
    }
}

/// A segmented line whose chamber rings against the line's last segment faster than the
/// linearly implicit mechanics step can follow is refused when the scenario is built
/// (`sim::plant::check_chamber_resonance`: ω = √((A/dx) γ R T / V) at the chambers' free length,
/// ω h ≤ 1.5 for a staggered coupling stable to ω h < 2). The BHA with a 50 mm × 50 m line at
/// 32 segments (ω ≈ 780 rad/s) went NaN at 9.3 s under its 5 ms step; at a 1 ms step it is
/// accepted and simulates, and the BHA's own 4 mm line made segmented (ω h ≈ 1.3) stays accepted.
#[test]
fn a_chamber_resonance_the_mechanics_step_cannot_follow_is_refused() {
    use softpneu::error::ScenarioError;
    use softpneu::scenario::parse_override;
    use softpneu::Error;
    let build = |extra: &[&str]| {
        let mut ov = vec!["tube.model=\"segmented\""];
        ov.extend_from_slice(extra);
        let ov: Vec<_> = ov.iter().map(|o| parse_override(o).unwrap()).collect();
        softpneu::Scenario::builtin("bha_reach", &ov).and_then(Model::new)
    };
    let wide = ["tube.length_m=50.0", "tube.inner_diameter_mm=50.0", "tube.segments=32"];
    match build(&wide) {
        Err(Error::Scenario(ScenarioError::Inconsistent { fields, message, .. })) => {
            for f in ["sim.mechanics_substep_s", "tube.segments", "tube.inner_diameter_mm", "tube.length_m"] {
                assert!(fields.iter().any(|x| x == f), "{f} in {fields:?}");
            }
            assert!(message.contains("rings against its line's last segment") && message.contains("ω h ≤ 1.5"), "{message}");
        }
        r => panic!("50 mm × 50 m at 32 segments and 5 ms: {:?}", r.map(|_| ())),
    }
    let m = build(&[&wide[..], &["sim.mechanics_substep_s=0.001"]].concat()).expect("a 1 ms mechanics step resolves it");
    let mut st = m.reset(0, 0).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for _ in 0..100 {
        let sp: Vec<f64> = (0..m.chambers()).map(|_| rng.random_range(0.0..60.0)).collect();
        step(&m, &mut st, &Action::Pressure(&sp)).expect("simulates");
    }
    build(&[]).expect("the BHA's own line, segmented, at its 5 ms step");
}

/// The frequency-dependent line holds under valves far larger than its bore: 3 s of random
/// setpoints on the ExtenSA rig with on-off valves of 10 dm³/(s·bar) (30× the rig's, the tube's
/// own conductance 0.76) and with proportional valves of 2 dm³/(s·bar), every node's pressure
/// positive and finite (the line's sonic and half-a-node limits on its elements; without them a
/// fill drove the flow past Mach 1 and a node below vacuum).
#[test]
fn the_frequency_dependent_line_holds_under_oversized_valves() {
    for overrides in [
        &["valve.sonic_conductance_dm3_s_bar=10.0", "valve.outlet_sonic_conductance_dm3_s_bar=10.0"][..],
        &["valve_kind=\"proportional\"", "controller.exhaust=\"atmosphere\"", "proportional_valve.sonic_conductance_dm3_s_bar=2.0"][..],
    ] {
        let mut all = vec!["tube.losses=\"frequency_dependent\""];
        all.extend_from_slice(overrides);
        let m = common::model_with("include = \"extensa_hold.toml\"", &all);
        let mut st = m.reset(1, 0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let space = m.action_space();
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for k in 0..300 {
            let a: Vec<f64> = space.low.iter().zip(&space.high).map(|(l, h)| l + (h - l) * rng.random::<f64>()).collect();
            step(&m, &mut st, &Action::Pressure(&a)).unwrap_or_else(|e| panic!("{overrides:?}, step {k}: {e}"));
            for line in st.pneu.lines.iter() {
                for &p in line.p.iter() {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
        }
        println!("{overrides:?}: line pressures within [{lo:.0}, {hi:.0}] Pa");
        assert!(lo > 0.0 && hi.is_finite(), "{overrides:?}: [{lo}, {hi}]");
    }
}
