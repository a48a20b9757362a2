//! The linearly implicit mechanics (`sim.mechanics = "rosenbrock"`) against the
//! explicit Heun reference on every built-in arm scenario: the same actions, seed and sensor
//! noise, the pneumatics at the same substep. What it must hold to (docs/integration.md): over
//! a 3 s rollout with the actions changing every 0.3 s, the true tip within 2 mm of the
//! reference (the paper's tracking RMSE is 10 mm), every chamber pressure within 2 kPa (twice
//! the ExtenSA's 1 kPa sensor precision), the payload's force on the hook, as means over 0.1 s, within 0.3 N; and the
//! same seed gives bit-identical rollouts.

use softpneu::physics::pneumatics::controller::ActionMode;
use softpneu::scenario::parse_override;
use softpneu::sim::{step, Action};
use softpneu::{Model, Scenario};

struct Rollout {
    tip: Vec<[f64; 3]>,
    p: Vec<f64>,
    mount: Vec<[f64; 3]>,
}

fn rollout(name: &str, overrides: &[&str]) -> Rollout {
    let ov: Vec<_> = overrides.iter().map(|o| parse_override(o).unwrap()).collect();
    let model = Model::new(Scenario::builtin(name, &ov).unwrap()).unwrap();
    let mut st = model.reset(3, 0).unwrap();
    let space = model.action_space();
    let valve = model.action_mode() == ActionMode::Valve;
    let steps = (3.0 / model.control_period_s()).round() as usize;
    let mut out = Rollout { tip: vec![], p: vec![], mount: vec![] };
    for k in 0..steps {
        let w = (k as f64 * model.control_period_s() / 0.3) as usize;
        let a: Vec<f64> = space
            .low
            .iter()
            .zip(&space.high)
            .enumerate()
            .map(|(i, (lo, hi))| {
                let x = ((i * 3 + w) % 7) as f64 / 6.0;
                if valve {
                    x
                } else {
                    lo + (hi - lo) * (0.15 + 0.7 * x)
                }
            })
            .collect();
        let o = step(&model, &mut st, &if valve { Action::Valve(&a) } else { Action::Pressure(&a) }).unwrap();
        let arm = o.arm.expect("an arm scenario");
        out.tip.push(arm.tip_m);
        out.mount.push(arm.mount_force_n);
        out.p.extend_from_slice(&o.pressure_kpa[..model.chambers()]);
    }
    out
}

fn largest(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (0..3).map(|d| (x[d] - y[d]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max)
}

const IMPLICIT: &str = "sim.mechanics=\"rosenbrock\"";
const HEUN: &str = "sim.mechanics=\"heun\"";

/// Every built-in arm scenario, with its payload events and hand moves brought into the window
/// (so the hand-over, the swing and the grip are exercised), and a tip pulse on one.
#[test]
fn the_implicit_mechanics_follow_the_explicit_reference_on_every_arm_scenario() {
    let cases: &[(&str, &[&str])] = &[
        ("extensa_hold", &[]),
        ("extensa_reach", &[]),
        ("extensa_track", &[]),
        ("extensa_estimate", &[]),
        ("extensa_static_load", &["payload.events=[{t_s = 0.5, mass_kg = 0.92}, {t_s = 1.8, mass_kg = 1.84}]"]),
        ("extensa_sinusoid_05kg", &["payload.mass_kg=0.5", "tip_force.pulses=[{t_s = 1.0, duration_s = 0.2, force_n = [1.0, 0.5, 0.0]}]"]),
        ("extensa_sinusoid_09kg", &["payload.events=[{t_s = 0.4, mass_kg = 0.9}, {t_s = 2.0, mass_kg = 0.0}]"]),
        ("bha", &[]),
        ("bha_reach", &[]),
        ("bha_reach_100ms", &[]),
        ("bha_collect", &[]),
        (
            "bha_compliant",
            &["hand.moves=[{t_s = 0.3, displacement_m = [0.1, 0.0, 0.0], grip_s = 0.2, move_s = 1.0, hold_s = 0.8, release_s = 0.5}]"],
        ),
    ];
    let mut report = String::new();
    let mut worst = (0.0_f64, 0.0_f64, 0.0_f64);
    for (name, extra) in cases {
        let with_heun: Vec<&str> = extra.iter().copied().chain([HEUN]).collect();
        let reference = rollout(name, &with_heun);
        let with: Vec<&str> = extra.iter().copied().chain([IMPLICIT]).collect();
        let implicit = rollout(name, &with);
        let dtip = largest(&reference.tip, &implicit.tip);
        let dp = reference.p.iter().zip(&implicit.p).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        // The hook force sample by sample carries the stiff plate modes' ringing, which the
        // L-stable step damps: compared as means over 0.1 s (what a load estimator reads).
        let windows = |m: &[[f64; 3]]| -> Vec<[f64; 3]> {
            m.chunks(10).map(|c| [0, 1, 2].map(|d| c.iter().map(|v| v[d]).sum::<f64>() / c.len() as f64)).collect()
        };
        let dm = largest(&windows(&reference.mount), &windows(&implicit.mount));
        let hung = reference.mount.iter().any(|m| m[2].abs() > 0.1);
        let dm_sample = largest(&reference.mount, &implicit.mount);
        report += &format!(
            "{name}: tip {:.2} mm, pressure {dp:.2} kPa, mount (0.1 s means) {dm:.3} N, per sample {dm_sample:.2} N{}\n",
            dtip * 1e3,
            if hung { " (payload hung)" } else { "" }
        );
        worst = (worst.0.max(dtip), worst.1.max(dp), worst.2.max(dm));
    }
    println!("{report}");
    assert!(worst.0 < 2e-3, "tip off by {:.2} mm:\n{report}", worst.0 * 1e3);
    assert!(worst.1 < 2.0, "pressure off by {:.2} kPa:\n{report}", worst.1);
    assert!(worst.2 < 0.3, "mount force off by {:.3} N:\n{report}", worst.2);
}

/// The implicit step is deterministic: the same seed gives the same bits.
#[test]
fn the_implicit_mechanics_are_deterministic() {
    let extra = ["payload.mass_kg=0.6", IMPLICIT];
    let (a, b) = (rollout("extensa_hold", &extra), rollout("extensa_hold", &extra));
    let bits = |r: &Rollout| r.tip.iter().flatten().chain(&r.p).chain(r.mount.iter().flatten()).map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
}

/// The mechanics step is the most whole substeps, not longer than `sim.mechanics_substep_s`,
/// that divide the control period; a step that does not resolve the arm's first mode is refused
/// naming the field, and so is an unknown integrator.
#[test]
fn the_mechanics_step_divides_the_control_period_and_resolves_the_first_mode() {
    let substeps = |o: &[&str]| {
        let ov: Vec<_> = o.iter().map(|x| parse_override(x).unwrap()).collect();
        let model = Model::new(Scenario::builtin("extensa_hold", &ov).unwrap()).unwrap();
        let st = model.reset(0, 0).unwrap();
        model.plant_of(&st).arm().unwrap().mech_substeps
    };
    assert_eq!(substeps(&[IMPLICIT]), 4, "2 ms of 0.5 ms substeps in a 10 ms period");
    assert_eq!(substeps(&[IMPLICIT, "sim.mechanics_substep_s=0.0012"]), 2);
    assert_eq!(substeps(&[IMPLICIT, "sim.control_period_s=0.005"]), 2, "4 does not divide 10 substeps");
    assert_eq!(substeps(&[IMPLICIT, "sim.control_period_s=0.001"]), 2, "never longer than the period");
    assert_eq!(substeps(&[IMPLICIT, "sim.mechanics_substep_s=0.0001"]), 1, "at least one substep");
    assert_eq!(substeps(&["sim.mechanics=\"heun\""]), 1);
    let load = |o: &[&str]| {
        let ov: Vec<_> = o.iter().map(|x| parse_override(x).unwrap()).collect();
        Scenario::builtin("extensa_hold", &ov).and_then(Model::new).map(|_| ()).unwrap_err().to_string()
    };
    let e = load(&[IMPLICIT, "sim.mechanics_substep_s=0.05", "sim.control_period_s=0.05"]);
    assert!(e.contains("first mode") && e.contains("sim.mechanics_substep_s"), "{e}");
    let e = load(&["sim.mechanics=\"implicit\""]);
    assert!(e.contains("sim.mechanics") && e.contains("rosenbrock"), "{e}");
}
