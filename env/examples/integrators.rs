//! Compares the linearly implicit mechanics (`sim.mechanics = "rosenbrock"`) with the explicit
//! Heun reference on every arm scenario: the same actions, seed and noise; prints the largest
//! differences of the true tip position, pressures and mount force over a rollout, each against
//! the reference's span, and the time per control period of each.
//!
//! `cargo run --release -p softpneu --example integrators -- [--seconds 6] [--step 0.002] [--reference-substep H (default: each scenario's)] [--against-heun H2] [--set FIELD=VALUE]… [--only NAME]…`
//!
//! Any two numerical settings can be compared the same way: `--ref FIELD=VALUE` (repeatable)
//! replaces the reference's `sim.mechanics = "heun"`, `--cand FIELD=VALUE` the candidate's
//! settings; e.g. the rigs as shipped against themselves at a quarter of the substep (the
//! on-off loop's own sensitivity): `--ref 'sim.substep_s=0.000125' --cand 'sim.substep_s=0.0005' --only extensa_hold`.
use softpneu::physics::pneumatics::controller::ActionMode;
use softpneu::scenario::parse_override;
use softpneu::sim::{step, Action};
use softpneu::{Model, Scenario};
use std::time::Instant;

fn arg(name: &str, default: f64) -> f64 {
    let a: Vec<String> = std::env::args().collect();
    a.iter().position(|x| x == name).and_then(|i| a.get(i + 1)).map(|v| v.parse().expect("a number")).unwrap_or(default)
}

struct Run {
    tip: Vec<[f64; 3]>,
    p: Vec<f64>,
    mount: Vec<[f64; 3]>,
    us: f64,
}

fn run(name: &str, overrides: &[String], seconds: f64) -> Result<Run, softpneu::Error> {
    let ov = overrides.iter().map(|o| parse_override(o)).collect::<Result<Vec<_>, _>>()?;
    let model = Model::new(Scenario::builtin(name, &ov)?)?;
    let mut st = model.reset(1, 0)?;
    let n = model.chambers();
    let space = model.action_space();
    let steps = (seconds / model.control_period_s()).round() as usize;
    let mut out = Run { tip: vec![], p: vec![], mount: vec![], us: 0.0 };
    let valve = model.action_mode() == ActionMode::Valve;
    let _ = n;
    let t = Instant::now();
    for k in 0..steps {
        // A new action every 0.5 s: each chamber at one of seven levels of its range.
        let w = k * 100 / steps.max(1) / 8;
        let a: Vec<f64> = space
            .low
            .iter()
            .zip(&space.high)
            .enumerate()
            .map(|(i, (lo, hi))| {
                let x = ((i * 3 + w) % 7) as f64 / 6.0;
                let x = if std::env::var("BINARY").is_ok() {
                    if x > 0.5 {
                        1.0
                    } else {
                        0.0
                    }
                } else {
                    x
                };
                if valve {
                    x
                } else {
                    lo + (hi - lo) * (0.2 + 0.6 * x)
                }
            })
            .collect();
        let o = step(&model, &mut st, &if valve { Action::Valve(&a) } else { Action::Pressure(&a) })?;
        let arm = o.arm.expect("an arm scenario");
        out.tip.push(arm.tip_m);
        out.mount.push(arm.mount_force_n);
        out.p.extend_from_slice(&o.pressure_kpa[..n]);
    }
    out.us = t.elapsed().as_secs_f64() * 1e6 / steps as f64;
    Ok(out)
}

fn span3(x: &[[f64; 3]]) -> f64 {
    (0..3).map(|d| x.iter().map(|v| v[d]).fold(f64::MIN, f64::max) - x.iter().map(|v| v[d]).fold(f64::MAX, f64::min)).fold(0.0, f64::max)
}

fn main() -> Result<(), softpneu::Error> {
    let seconds = arg("--seconds", 6.0);
    let h = arg("--step", 0.002);
    // The substep of both runs (0: each scenario's own).
    let h_ref = arg("--reference-substep", 0.0);
    let sub = |v: &mut Vec<String>| {
        if h_ref > 0.0 {
            v.insert(0, format!("sim.substep_s={h_ref}"));
        }
    };
    // --against-heun H2: compare the reference with Heun at substep H2 instead (its own convergence).
    let against = arg("--against-heun", 0.0);
    // --set FIELD=VALUE (repeatable): applied to both runs.
    let argv: Vec<String> = std::env::args().collect();
    let extra: Vec<String> = argv.windows(2).filter(|w| w[0] == "--set").map(|w| w[1].clone()).collect();
    let only: Vec<String> = argv.windows(2).filter(|w| w[0] == "--only").map(|w| w[1].clone()).collect();
    let ref_set: Vec<String> = argv.windows(2).filter(|w| w[0] == "--ref").map(|w| w[1].clone()).collect();
    let cand_set: Vec<String> = argv.windows(2).filter(|w| w[0] == "--cand").map(|w| w[1].clone()).collect();
    println!("| scenario | max Δtip, mm (of span) | max Δp, kPa (of span) | max Δmount, N | µs per 10 ms, reference → compared |");
    println!("|---|---|---|---|---|");
    for name in [
        "extensa_hold",
        "extensa_reach",
        "extensa_track",
        "extensa_estimate",
        "extensa_static_load",
        "extensa_sinusoid_05kg",
        "extensa_sinusoid_09kg",
        "bha",
        "bha_reach",
        "bha_reach_100ms",
        "bha_compliant",
        "bha_collect",
    ] {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        let with = |mut v: Vec<String>| -> Vec<String> {
            sub(&mut v);
            extra.iter().cloned().chain(v).collect()
        };
        let reference =
            run(name, &with(if ref_set.is_empty() { vec!["sim.mechanics=\"heun\"".into()] } else { ref_set.clone() }), seconds)?;
        let compared = if !cand_set.is_empty() {
            run(name, &with(cand_set.clone()), seconds)?
        } else if against > 0.0 {
            run(name, &with(vec!["sim.mechanics=\"heun\"".into(), format!("sim.substep_s={against}")]), seconds)?
        } else {
            run(name, &with(vec!["sim.mechanics=\"rosenbrock\"".into(), format!("sim.mechanics_substep_s={h}")]), seconds)?
        };
        if let Ok(path) = std::env::var("DUMP") {
            let mut text = String::from("k,ref_x,ref_y,ref_z,imp_x,imp_y,imp_z,ref_p0,imp_p0\n");
            let n = reference.p.len() / reference.tip.len();
            for k in 0..reference.tip.len() {
                let (a, b) = (reference.tip[k], compared.tip[k]);
                text +=
                    &format!("{k},{},{},{},{},{},{},{},{}\n", a[0], a[1], a[2], b[0], b[1], b[2], reference.p[k * n], compared.p[k * n]);
            }
            std::fs::write(format!("{path}_{name}.csv"), text).expect("writable");
        }
        let dtip = reference
            .tip
            .iter()
            .zip(&compared.tip)
            .map(|(a, b)| (0..3).map(|d| (a[d] - b[d]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        let dp = reference.p.iter().zip(&compared.p).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let dm = reference
            .mount
            .iter()
            .zip(&compared.mount)
            .map(|(a, b)| (0..3).map(|d| (a[d] - b[d]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        let pspan = reference.p.iter().fold(f64::MIN, |a, b| a.max(*b)) - reference.p.iter().fold(f64::MAX, |a, b| a.min(*b));
        let tspan = span3(&reference.tip);
        println!(
            "| {name} | {:.3} ({:.2} %) | {:.3} ({:.2} %) | {:.4} | {:.0} → {:.0} |",
            dtip * 1e3,
            100.0 * dtip / tspan,
            dp,
            100.0 * dp / pspan,
            dm,
            reference.us,
            compared.us
        );
    }
    Ok(())
}
