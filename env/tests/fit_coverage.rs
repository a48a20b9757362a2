//! The fit's intervals against the truth over many synthetic rigs (docs/fitting.md, "Coverage"):
//! for each case, 60 rigs that differ only in their sensors' noise (seeds 100–159), each fitted
//! at the fit's default settings; every estimate within 5 % of its truth (25 % for a weakly
//! identified damping), and each 95 % interval holding the truth in at least 90 % of the rigs
//! (54 of 60): every case reaches it today (a case that does not is marked in its call and
//! printed as a miss, and listed in the docs). Sixty, not twenty, so that a calibrated interval
//! rarely fails the count: an exact 95 % interval holds the truth in fewer than 18 of 20 rigs
//! 7.5 % of the time (binomial), in fewer than 54 of 60 3.0 % of the time. The count still
//! cannot tell a 95 % interval from a 90 % one (that takes hundreds of rigs); the error RMS in
//! standard errors, printed per field, is the sharper measure (1 when calibrated, about ±0.09
//! over 60 rigs). A soak of about 45 minutes on 2 cores (the averaged replay's 60 fits with
//! their refits are most of it): run by the opt-in suite (`bash tests/run_rl.sh`), or `cargo
//! test --release --test fit_coverage -- --ignored --nocapture`.

use softpneu::fit::{self, FitOptions, Log, ParamSpec};
use softpneu::scenario::parse_override;
use softpneu::{Model, Scenario};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const RIGS: u64 = 60;
const SEED0: u64 = 100;

fn file(rel: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(rel)
}

/// Fits `params` to each of the rigs of `scenario` with `truth` (its log's valve log dropped
/// where `with_valve_log` is false) and returns, per field, the estimates' largest relative
/// error and how many intervals held the truth; prints the table.
fn coverage(name: &str, scenario: &str, truth: &[(&str, f64)], params: &[&str], with_valve_log: bool) -> Vec<(f64, u64)> {
    let path = file(scenario);
    let nominal_s = Scenario::from_file(&path).unwrap();
    let nominal = Model::new(nominal_s.clone()).unwrap();
    let sets: Vec<_> = truth.iter().map(|(f, v)| parse_override(&format!("{f}={v:?}")).unwrap()).collect();
    let rig = Arc::new(Model::new(Scenario::load(Some(&path), &sets).unwrap()).unwrap());
    let specs: Vec<ParamSpec> = params.iter().map(|p| ParamSpec::parse(p).unwrap()).collect();
    let mut out = vec![(0.0f64, 0u64); truth.len()];
    // Σ ((estimate − truth) / standard error)² per field: an RMS of 1 is a calibrated error.
    let mut z2 = vec![0.0f64; truth.len()];
    for seed in SEED0..SEED0 + RIGS {
        let mut trace = softpneu::protocol::run(rig.clone(), seed, &softpneu::error::no_progress).unwrap();
        if !with_valve_log {
            trace.valves = None;
        }
        let log = Log::from_trace("rig", &trace, &nominal, None).unwrap();
        let r = fit::fit(&nominal_s, &[], &[log], &specs, &FitOptions::default()).unwrap();
        for (k, (field, value)) in truth.iter().enumerate() {
            let p = r.params.iter().find(|p| p.field == *field).unwrap();
            out[k].0 = out[k].0.max((p.value / value - 1.0).abs());
            out[k].1 += u64::from(p.ci95[0] <= *value && *value <= p.ci95[1]);
            // A flat field's std is infinite and a delay's interval is not ±1.96 std: neither
            // is a case here.
            assert!(p.std.is_finite() && p.std > 0.0, "{field}: standard error {}", p.std);
            z2[k] += ((p.value - value) / p.std).powi(2);
        }
    }
    for (((field, value), (err, held)), z2) in truth.iter().zip(&out).zip(&z2) {
        let rms = (z2 / RIGS as f64).sqrt();
        println!(
            "{name}: {field} = {value}: largest error {:.2} %, truth in {held} of {RIGS} intervals, error RMS {rms:.2} standard errors",
            100.0 * err
        );
    }
    out
}

/// Asserts every estimate within its limit of its truth, and prints each field's coverage
/// against the 90 % target; `held_target` says for each field whether the fit reaches it
/// today, and those are asserted. The others are measured misses (docs/fitting.md,
/// "Coverage"), printed until the fit reaches them.
fn assert_coverage(rows: &[(f64, u64)], fields: &[(&str, f64)], err_limit: &[f64], held_target: &[bool]) {
    for ((((field, _), (err, held)), limit), asserted) in fields.iter().zip(rows).zip(err_limit).zip(held_target) {
        assert!(*err < *limit, "{field}: largest error {:.2} %", 100.0 * err);
        let target = RIGS * 9 / 10;
        if *asserted {
            assert!(*held >= target, "{field}: truth in {held} of {RIGS} intervals");
        } else if *held < target {
            println!("MISSED TARGET {field}: truth in {held} of {RIGS} intervals (target {target})");
        }
    }
}

/// Open loop: the ExtenSA valve experiment (tube, damping). The damping is weakly identified
/// by it (intervals of ±13 %): its estimates are held to 25 %.
#[test]
#[ignore = "a soak of minutes: the opt-in suite runs it"]
fn open_loop_extensa_valves() {
    let truth = [("tube.length_m", 3.0), ("arm.damping_n_s_m", 3.0)];
    let rows = coverage(
        "open loop, ExtenSA valves",
        "examples/fit/extensa_valves.toml",
        &truth,
        &["tube.length_m=0.5..5", "arm.damping_n_s_m=0.1..20"],
        true,
    );
    assert_coverage(&rows, &truth, &[0.05, 0.25], &[true, true]);
}

/// Closed loop on the valve log: the bench (tube, valve) and the ExtenSA steps (tube, valve).
#[test]
#[ignore = "a soak of minutes: the opt-in suite runs it"]
fn closed_loop_on_the_valve_log() {
    let truth = [("tube.length_m", 3.2), ("valve.sonic_conductance_dm3_s_bar", 0.24)];
    let params = ["tube.length_m=0.5..6", "valve.sonic_conductance_dm3_s_bar=0.05..1"];
    let rows = coverage("closed loop on the valve log, bench", "scenarios/pneumatic_demo.toml", &truth, &params, true);
    assert_coverage(&rows, &truth, &[0.05, 0.05], &[true, true]);
    let truth = [("tube.length_m", 1.7), ("valve.sonic_conductance_dm3_s_bar", 0.21)];
    let params = ["tube.length_m=0.5..5", "valve.sonic_conductance_dm3_s_bar=0.05..1"];
    let rows = coverage("closed loop on the valve log, ExtenSA steps", "examples/fit/extensa_steps.toml", &truth, &params, true);
    assert_coverage(&rows, &truth, &[0.05, 0.05], &[true, true]);
}

/// Closed loop without a valve log (the averaged replay): the bench.
#[test]
#[ignore = "a soak of minutes: the opt-in suite runs it"]
fn closed_loop_averaged() {
    let truth = [("tube.length_m", 3.2), ("valve.sonic_conductance_dm3_s_bar", 0.24)];
    let params = ["tube.length_m=0.5..6", "valve.sonic_conductance_dm3_s_bar=0.05..1"];
    let rows = coverage("closed loop averaged, bench", "scenarios/pneumatic_demo.toml", &truth, &params, false);
    assert_coverage(&rows, &truth, &[0.05, 0.05], &[true, true]);
}
