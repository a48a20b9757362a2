//! Soak tests: long runs stay stable and do not grow in memory.
//!
//! By default a short version runs (1 simulated minute per robot, 10⁵ batched env-steps) so the
//! suite stays fast; `SOFTPNEU_SOAK=1 cargo test --release --test soak -- --nocapture` runs the
//! full figures of docs/reliability.md: 1 h simulated per robot and 10⁷ batched env-steps.

#![allow(clippy::needless_range_loop)] // numeric tests index parallel per-chamber arrays

mod common;

use softpneu::envs::BatchEnv;
use softpneu::paper_models::extensa::FeedForward;
use softpneu::scenario::parse_override;
use softpneu::sim::Body;
use softpneu::task::Info;
use softpneu::{step, Action, Model, Scenario};
use std::sync::Arc;

fn full() -> bool {
    std::env::var("SOFTPNEU_SOAK").is_ok_and(|v| v == "1")
}

fn model(file: &str, ov: &[&str]) -> Arc<Model> {
    let ov: Vec<_> = ov.iter().map(|o| parse_override(o).unwrap()).collect();
    Arc::new(Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), &ov).unwrap()).unwrap())
}

/// Resident set size, bytes (Linux).
fn rss() -> usize {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    statm.split_whitespace().nth(1).and_then(|p| p.parse::<usize>().ok()).unwrap_or(0) * 4096
}

/// Holding a posture for the soak time: after the first minute the pressures stay within the
/// deadzone band, α stops drifting and the held-pressure mechanical energy is stable.
#[test]
fn extensa_holds_for_an_hour() {
    let minutes = if full() { 60 } else { 3 };
    let m = model("extensa.toml", &[]);
    let ff = FeedForward::for_scenario(&m.scenario.params);
    let mut sp = [0.0; 6];
    ff.setpoints(57f64.to_radians(), 0.0, 0.35, &mut sp);
    let mut st = m.reset(4, 0).unwrap();
    let Body::Arm(ap) = &m.plant.body else { unreachable!() };
    let (mut alpha_at, mut energy_at) = (vec![], vec![]);
    let mut worst_band: f64 = 0.0;
    for k in 1..=minutes * 6000 {
        let out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
        if k > 6000 {
            for i in 0..6 {
                worst_band = worst_band.max((out.pressure_kpa[i] - sp[i]).abs());
            }
        }
        if k % 6000 == 0 {
            alpha_at.push(out.arm.unwrap().alpha_rad.to_degrees());
            // Stored mechanical energy: kinetic, elastic, creep, slip and gravity (the pressure
            // potential is left out: the pressures move inside the deadzone by design).
            energy_at.push(ap.arm.energy(st.arm.as_ref().unwrap(), &[0.0; 6]));
        }
    }
    let drift = alpha_at.iter().skip(1).fold(0.0_f64, |d, a| d.max((a - alpha_at[1]).abs()));
    let e_span = energy_at.iter().skip(1).fold(0.0_f64, |d, e| d.max((e - energy_at[1]).abs()));
    let e_ref = energy_at[1].abs();
    println!("ExtenSA, {minutes} min: pressures within {worst_band:.2} kPa of their setpoints, α drift {drift:.3}° after minute 2, stored energy {:.3} J ± {e_span:.4} J", energy_at[1]);
    assert!(worst_band < 3.5, "pressures stay near the deadzone ({worst_band:.2} kPa)");
    assert!(drift < 0.6, "α drifts {drift:.3}°");
    assert!(e_span < 0.02 * e_ref + 0.05, "stored energy changes by {e_span:.4} J of {e_ref:.3} J");
}

#[test]
fn bha_holds_for_an_hour() {
    let minutes = if full() { 60 } else { 3 };
    let m = model("bha.toml", &[]);
    let sp = [40.0, 20.0, 30.0, 50.0, 30.0, 40.0, 60.0, 50.0, 40.0];
    let mut st = m.reset(4, 0).unwrap();
    let mut lengths = vec![];
    let mut worst: f64 = 0.0;
    for k in 1..=minutes * 6000 {
        let out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
        if k > 6000 {
            for i in 0..9 {
                worst = worst.max((out.pressure_kpa[i] - sp[i]).abs());
                assert!(out.pressure_kpa[i] >= 0.0);
            }
        }
        if k % 6000 == 0 {
            lengths.push(out.arm.unwrap().chamber_length_m);
        }
    }
    let drift = lengths.iter().skip(1).map(|l| (0..9).map(|i| (l[i] - lengths[1][i]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
    println!("BHA, {minutes} min: pressures within {worst:.3} kPa of their setpoints, lengths drift {:.3} mm after minute 2", drift * 1e3);
    assert!(worst < 1.0 && drift < 0.002);
}

/// Many batched steps (with autoresets) do not grow the process's memory.
#[test]
fn batched_steps_do_not_grow_memory() {
    let (n, steps) = if full() { (1000, 10_000) } else { (100, 1000) };
    let m = model("extensa_hold.toml", &["task.episode_s=1.0"]);
    let mut b = BatchEnv::new(m, n, None).unwrap();
    let (ol, al) = (b.obs_len(), b.act_len());
    let mut obs = vec![0.0f32; n * ol];
    let mut infos = vec![Info::default(); n];
    b.reset(Some(0), None, &mut obs, &mut infos).unwrap();
    let actions: Vec<f64> = (0..n * al).map(|j| [-44.0, -31.0, -5.0, 7.0, -5.0, -31.0][j % 6]).collect();
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut samples = vec![];
    for k in 0..steps {
        b.step(&actions, &mut obs, &mut r, &mut te, &mut tr, &mut infos).unwrap();
        if k % (steps / 10) == 0 {
            samples.push(rss());
        }
    }
    let growth = samples.last().unwrap().saturating_sub(samples[1]);
    println!(
        "{} batched env-steps: RSS {:.1} MiB → {:.1} MiB (growth after warm-up {:.2} MiB)",
        n * steps,
        samples[1] as f64 / 1048576.0,
        *samples.last().unwrap() as f64 / 1048576.0,
        growth as f64 / 1048576.0
    );
    assert!(obs.iter().all(|x| x.is_finite()));
    assert!(growth < 2 << 20, "memory grew by {growth} bytes");
}
