//! The segmented line against the dissipative laminar line of line theory (Nichols 1962, Brown
//! 1962; `softpneu::physics::pneumatics::line_theory`): a tube driven by a small sinusoidal
//! inlet pressure about 2 bar, ending in a small closed volume, for two tube lengths; gain and
//! phase of the end pressure from 1 to 500 Hz, and a step's arrival and settling.

use softpneu::physics::pneumatics::line_theory::{DissipativeLine, C64};
use softpneu::physics::pneumatics::tube::{Line, LineLosses, TubeParams};

const T_K: f64 = 293.15;
const P_MEAN: f64 = 201_325.0;
/// The closed volume at the end (a fitting and a pressure transducer), m³.
const END_M3: f64 = 2e-6;
const GAMMA: f64 = 1.4;

fn params(length_m: f64, losses: LineLosses) -> TubeParams {
    TubeParams { length_m, losses, segments: 16, ..TubeParams::default() }
}

fn theory(line: &Line, length_m: f64) -> DissipativeLine {
    DissipativeLine {
        length_m,
        radius_m: 0.5 * line.d_m,
        p_mean_pa: P_MEAN,
        rt: line.rt,
        mu_pa_s: line.mu_pa_s,
        gamma: GAMMA,
        prandtl: softpneu::physics::pneumatics::tube::PRANDTL_AIR,
    }
}

/// Steps the line with its inlet node held at `inlet(t)` and its end in the closed volume (the
/// line's last half-cell with it, adiabatic, as a chamber holds it), returning the end pressure
/// after each step and the step.
fn run(line: &Line, steps: usize, inlet: impl Fn(f64) -> f64) -> (Vec<f64>, f64) {
    let dt = line.max_dt_s();
    let mut s = line.at_rest(P_MEAN);
    let v_end = END_M3 + line.end_volume_m3();
    let mut p_end = P_MEAN;
    let mut out = Vec::with_capacity(steps);
    for n in 0..steps {
        s.p[0] = inlet(n as f64 * dt);
        let (_, q) = line.advance(&mut s, 0.0, 0.0, p_end, dt);
        p_end += dt * GAMMA * line.rt / v_end * q;
        out.push(p_end);
    }
    (out, dt)
}

/// The complex gain p_end/p_in of the simulated line at `f_hz`, measured over whole periods
/// after the start's transient has decayed.
fn simulated_gain(line: &Line, f_hz: f64) -> C64 {
    let w = std::f64::consts::TAU * f_hz;
    let amp = 200.0;
    let dt = line.max_dt_s();
    let period = 1.0 / f_hz;
    let settle = (0.8f64).max(3.0 * period);
    let span = (0.3 / period).ceil().max(2.0) * period;
    let steps = ((settle + span) / dt).ceil() as usize;
    let (p, _) = run(line, steps, |t| P_MEAN + amp * (w * t).sin());
    let first = (settle / dt) as usize;
    let last = first + (span / dt) as usize;
    let mean: f64 = p[first..last].iter().sum::<f64>() / (last - first) as f64;
    let (mut yo, mut uo) = (C64::new(0.0, 0.0), C64::new(0.0, 0.0));
    for (k, &pk) in p.iter().enumerate().take(last).skip(first) {
        // p[k] is the end pressure at t_{k+1}; the inlet there is amp·sin(w t_{k+1}).
        let t = (k + 1) as f64 * dt;
        let e = C64::new((w * t).cos(), -(w * t).sin());
        yo += e * (pk - mean);
        uo += e * (amp * (w * t).sin());
    }
    yo / uo
}

/// The theory's resonances (local maxima of |p_end/p_in|) below `f_max`.
fn resonances(th: &DissipativeLine, f_max: f64) -> Vec<f64> {
    let g = |f: f64| th.end_response(C64::new(0.0, std::f64::consts::TAU * f), END_M3, GAMMA).norm();
    let df = 0.05;
    let mut out = Vec::new();
    let mut f = df;
    while f < f_max {
        if g(f) > g(f - df) && g(f) > g(f + df) {
            out.push(f);
        }
        f += df;
    }
    out
}

/// Within 10 % in gain and 10° in phase of line theory up to 5 % past the third resonance, for
/// a 2 m and a 5 m tube of 4 mm bore at 16 segments; the quasi-steady line is far off at its
/// resonances (which is why the frequency-dependent line exists). Above, to 500 Hz, printed.
#[test]
fn the_frequency_dependent_line_follows_line_theory_to_its_third_resonance() {
    for length in [2.0, 5.0] {
        let line = Line::new(&params(length, LineLosses::FrequencyDependent), T_K);
        let th = theory(&line, length);
        let res = resonances(&th, 600.0);
        assert!(res.len() >= 3, "{res:?}");
        let top = 1.05 * res[2];
        // A log grid from 1 Hz to 500 Hz, and dense across each of the first three resonances.
        let mut freqs: Vec<f64> = (0..=60).map(|i| 10f64.powf(i as f64 * 2.7 / 60.0)).collect();
        for &r in &res[..3] {
            freqs.extend((-8..=8).map(|k| r * (1.0 + 0.01 * k as f64)));
        }
        freqs.sort_by(f64::total_cmp);
        let (mut worst_gain, mut worst_phase) = ((0.0, 0.0), (0.0, 0.0));
        for &f in &freqs {
            let want = th.end_response(C64::new(0.0, std::f64::consts::TAU * f), END_M3, GAMMA);
            let got = simulated_gain(&line, f);
            let gain = got.norm() / want.norm() - 1.0;
            let phase = (got / want).arg().to_degrees();
            if f <= top {
                if gain.abs() > f64::abs(worst_gain.0) {
                    worst_gain = (gain, f);
                }
                if phase.abs() > f64::abs(worst_phase.0) {
                    worst_phase = (phase, f);
                }
            } else if f <= 500.0 {
                println!("L = {length} m, {f:6.1} Hz (past the third resonance): gain {:+.3}, phase {phase:+.1}°", gain);
            }
        }
        println!(
            "L = {length} m: resonances {:.1} / {:.1} / {:.1} Hz; worst gain {:+.3} at {:.1} Hz, worst phase {:+.1}° at {:.1} Hz",
            res[0], res[1], res[2], worst_gain.0, worst_gain.1, worst_phase.0, worst_phase.1
        );
        assert!(f64::abs(worst_gain.0) < 0.10, "L = {length} m: gain off by {:+.3} at {:.1} Hz", worst_gain.0, worst_gain.1);
        assert!(f64::abs(worst_phase.0) < 10.0, "L = {length} m: phase off by {:+.1}° at {:.1} Hz", worst_phase.0, worst_phase.1);

        // The zero-frequency limits: resonances too sharp (the first peak well over the theory's).
        let old = Line::new(&params(length, LineLosses::QuasiSteady), T_K);
        let peak = |line: &Line| (0..=40).map(|k| simulated_gain(line, res[0] * (0.8 + 0.01 * k as f64)).norm()).fold(0.0, f64::max);
        let (p_new, p_old) = (peak(&line), peak(&old));
        let p_th = th.end_response(C64::new(0.0, std::f64::consts::TAU * res[0]), END_M3, GAMMA).norm();
        println!("L = {length} m: first peak {p_th:.2} (theory), {p_new:.2} (frequency-dependent), {p_old:.2} (quasi-steady)");
        assert!(p_old > 1.5 * p_th, "the quasi-steady line's peak {p_old} against the theory's {p_th}");
    }
}

/// A small inlet step: the end's arrival (first crossing of half the step) and settling (last
/// time outside ±5 % of it) within 10 % of line theory's.
#[test]
fn a_steps_arrival_and_settling_follow_line_theory() {
    for (length, horizon) in [(2.0, 0.6), (5.0, 1.5)] {
        let line = Line::new(&params(length, LineLosses::FrequencyDependent), T_K);
        let th = theory(&line, length);
        let step = 1000.0;
        let (p, dt) = run(&line, (horizon / line.max_dt_s()) as usize, |t| if t > 0.0 { P_MEAN + step } else { P_MEAN });
        // p[k] is at t_{k+1}; the step is applied from t_1 on (the inlet is held at t_0 = 0 first).
        let sim: Vec<(f64, f64)> = p.iter().enumerate().map(|(k, &x)| (k as f64 * dt, (x - P_MEAN) / step)).collect();
        let grid: Vec<f64> = (1..=(horizon / 2e-4) as usize).map(|k| k as f64 * 2e-4).collect();
        let y = th.step_response(END_M3, GAMMA, &grid, horizon, 10_000.0);
        let theory: Vec<(f64, f64)> = grid.iter().copied().zip(y).collect();
        let arrival = |r: &[(f64, f64)]| r.iter().find(|x| x.1 >= 0.5).map(|x| x.0).expect("arrives");
        let settling = |r: &[(f64, f64)]| r.iter().rev().find(|x| (x.1 - 1.0).abs() > 0.05).map(|x| x.0).expect("moves");
        let (a_sim, a_th) = (arrival(&sim), arrival(&theory));
        let (s_sim, s_th) = (settling(&sim), settling(&theory));
        println!(
            "L = {length} m: arrival {:.2} ms (theory {:.2}), settled within 5 % after {:.1} ms (theory {:.1})",
            a_sim * 1e3,
            a_th * 1e3,
            s_sim * 1e3,
            s_th * 1e3
        );
        assert!((a_sim / a_th - 1.0).abs() < 0.10, "L = {length}: arrival {a_sim} against {a_th}");
        assert!((s_sim / s_th - 1.0).abs() < 0.10, "L = {length}: settling {s_sim} against {s_th}");
        assert!((sim.last().unwrap().1 - 1.0).abs() < 0.01 && (theory.last().unwrap().1 - 1.0).abs() < 0.01);
    }
}

/// The steady law follows the developed flow: a steady flow at Re ≈ 24 000 meets the turbulent
/// (Haaland) friction, p_in² − p_out² = f q² R T L/(D A²) for isothermal flow, while a flow
/// oscillating at the first resonance with a larger peak Reynolds number but a Stokes-layer
/// Reynolds number U δ/ν of a few hundred (laminar: Hino, Sawamoto & Takasu 1976, J. Fluid
/// Mech. 75(2):193, saw the first turbulence near U δ/ν ≈ 500) keeps the laminar damping, so its
/// gain is the small-signal one.
#[test]
fn steady_flow_turns_turbulent_and_an_oscillating_one_stays_laminar() {
    use softpneu::physics::pneumatics::tube::friction_f_re;
    // Steady: 2 m, 1.5 bar into the atmosphere (Mach 0.2 at the exit: the line has no
    // convective term, so it holds to subsonic flow).
    let line = Line::new(&params(2.0, LineLosses::FrequencyDependent), T_K);
    let (p_in, p_out) = (150e3, 101_325.0);
    let mut s = line.at_rest(p_out);
    let dt = line.max_dt_s();
    let mut q = 0.0;
    for _ in 0..(1.0 / dt) as usize {
        s.p[0] = p_in;
        q = line.advance(&mut s, 0.0, 0.0, p_out, dt).1;
    }
    let re = line.reynolds(q);
    let f = friction_f_re(re) / re;
    let predicted = f * q * q * line.rt * 2.0 / (line.d_m * line.area_m2 * line.area_m2);
    let measured = p_in * p_in - p_out * p_out;
    println!("steady: Re = {re:.0}, f = {f:.4}, (p_in² − p_out²) {measured:.4e} against f q² R T L/(D A²) {predicted:.4e}");
    assert!(re > 4000.0, "turbulent: Re = {re}");
    assert!((measured / predicted - 1.0).abs() < 0.03);

    // Oscillating: 2 m at its first resonance, a small and a large inlet amplitude.
    let line = Line::new(&params(2.0, LineLosses::FrequencyDependent), T_K);
    let old = Line::new(&params(2.0, LineLosses::QuasiSteady), T_K);
    let th = theory(&line, 2.0);
    let f0 = resonances(&th, 60.0)[0];
    let w = std::f64::consts::TAU * f0;
    let response = |line: &Line, amp: f64| {
        let dt = line.max_dt_s();
        let mut s = line.at_rest(P_MEAN);
        let v_end = END_M3 + line.end_volume_m3();
        let mut p_end = P_MEAN;
        let (settle, span) = (1.0, 0.5);
        let (mut peak_p, mut peak_q): (f64, f64) = (0.0, 0.0);
        for k in 0..((settle + span) / dt) as usize {
            let t = k as f64 * dt;
            s.p[0] = P_MEAN + amp * (w * t).sin();
            let (_, q) = line.advance(&mut s, 0.0, 0.0, p_end, dt);
            p_end += dt * GAMMA * line.rt / v_end * q;
            if t > settle {
                peak_p = peak_p.max((p_end - P_MEAN).abs());
                peak_q = peak_q.max(s.q[0].abs());
            }
        }
        (peak_p / amp, line.reynolds(peak_q))
    };
    let (small, _) = response(&line, 100.0);
    // Scale the amplitude to a peak Reynolds number of about 7000 at the inlet.
    let (_, re_small) = response(&line, 100.0);
    let amp = 100.0 * 7000.0 / re_small;
    let (large, re_peak) = response(&line, amp);
    let nu = line.mu_pa_s * line.rt / P_MEAN;
    let stokes = (2.0 * nu / w).sqrt();
    let re_delta = re_peak * nu / line.d_m * stokes / nu;
    let (old_small, _) = response(&old, 100.0);
    let (old_large, _) = response(&old, amp);
    println!(
        "oscillating at {f0:.1} Hz: inlet amplitude {:.1} kPa, peak Re {re_peak:.0}, U δ/ν {re_delta:.0}; gain {small:.2} → {large:.2} (quasi-steady {old_small:.2} → {old_large:.2})",
        amp / 1e3
    );
    assert!(re_peak > 6000.0 && re_delta < 500.0);
    assert!((large / small - 1.0).abs() < 0.05, "the laminar damping holds: {small} → {large}");
    assert!(old_large < 0.8 * old_small, "the instantaneous-Reynolds law would have damped it");
}
