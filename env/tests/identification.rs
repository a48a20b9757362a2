//! Identify, don't tune: the paper model's stiffness comes from the loading–unloading loop run on
//! the twin (pressures and sensor readings only), and agrees with the twin's effective bending
//! stiffness measured independently from its exact static equilibria; the loop's hysteresis band
//! follows the twin's slip forces.

use softpneu::error::no_progress;
use softpneu::experiments::identify::{equilibrium_bending_stiffness, paper_stiffness, IdentifySpec};
use softpneu::scenario::Rig;

#[test]
fn identified_stiffness_matches_the_twins_effective_bending_stiffness() {
    let spec = IdentifySpec::standard();
    let id = paper_stiffness(&spec, 0, &Rig::default(), &no_progress).unwrap();
    let eq = equilibrium_bending_stiffness(&spec, &Rig::default()).unwrap();
    eprintln!(
        "identified k = {:.1} N/m (ci95 {:.1}–{:.1}, rms {:.2}°), equilibrium k = {eq:.1} N/m, band {:.2}°, friction {:.2} N",
        id.stiffness_n_m,
        id.stiffness_ci95_n_m[0],
        id.stiffness_ci95_n_m[1],
        id.residual_rms_deg,
        id.hysteresis_band_deg,
        id.friction_equivalent_n
    );
    assert_eq!(id.holds.len(), 15);
    // Friction stiffens what a loop sees (the slip elements resist each step before they
    // slip), so the identified k sits a little above the relaxed equilibria's; without the
    // slip elements the two agree closely.
    assert!(id.stiffness_n_m > eq && id.stiffness_n_m < 1.10 * eq, "identified {} N/m vs equilibrium {eq} N/m", id.stiffness_n_m);
    let no_slip = ["arm.slip_force_small_n=0".to_string(), "arm.slip_force_large_n=0".to_string()];
    let id0 = paper_stiffness(&spec, 0, &Rig::shipped(&no_slip), &no_progress).unwrap();
    let eq0 = equilibrium_bending_stiffness(&spec, &Rig::shipped(&no_slip)).unwrap();
    assert!((id0.stiffness_n_m - eq0).abs() / eq0 < 0.02, "without slip: identified {} N/m vs equilibrium {eq0} N/m", id0.stiffness_n_m);
    assert!(id.stiffness_ci95_n_m[0] < id.stiffness_n_m && id.stiffness_n_m < id.stiffness_ci95_n_m[1]);
    // Not the bellows' own 540 N/m nor the old hand-set 660: the arm's weight, the stiffening in
    // extension and the three-section chain make the rig's effective k its own.
    assert!((id.stiffness_n_m - 540.0).abs() > 20.0 && (id.stiffness_n_m - 660.0).abs() > 10.0, "{}", id.stiffness_n_m);

    // A stiffer rig is identified stiffer, by about as much as its equilibrium says.
    let stiff = ["arm.stiffness_compression_n_m=700".to_string()];
    let id2 = paper_stiffness(&spec, 0, &Rig::shipped(&stiff), &no_progress).unwrap();
    let eq2 = equilibrium_bending_stiffness(&spec, &Rig::shipped(&stiff)).unwrap();
    assert!(id2.stiffness_n_m > id.stiffness_n_m + 80.0, "{} vs {}", id2.stiffness_n_m, id.stiffness_n_m);
    assert!(id2.stiffness_n_m > eq2 && id2.stiffness_n_m < 1.10 * eq2, "{} vs {eq2}", id2.stiffness_n_m);
}

#[test]
fn the_loops_hysteresis_band_follows_the_slip_forces() {
    let spec = IdentifySpec::quick();
    let run = |ov: &[&str]| {
        let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
        paper_stiffness(&spec, 0, &Rig::shipped(&ov), &no_progress).unwrap()
    };
    let (none, base) = (run(&["arm.slip_force_small_n=0", "arm.slip_force_large_n=0"]), run(&[]));
    eprintln!(
        "band: no slip {:.2}° ({:.2} N), default {:.2}° ({:.2} N)",
        none.hysteresis_band_deg, none.friction_equivalent_n, base.hysteresis_band_deg, base.friction_equivalent_n
    );
    // Unloading leaves the arm more bent than loading at the same measured pressures; without
    // slip elements what is left (creep not quite settled) is a fraction of it.
    assert!(base.hysteresis_band_deg > 2.0 && none.hysteresis_band_deg.abs() < 0.35 * base.hysteresis_band_deg);
    // The Coulomb force that opens the band is of the order of the twin's slip forces
    // (0.7 + 2.0 N per bellows at most, when both elements slip).
    assert!(base.friction_equivalent_n > 0.25 * 2.7 && base.friction_equivalent_n < 2.7, "{} N", base.friction_equivalent_n);
}

/// On a rig the slip forces would come from a recorded loop: the loop of
/// `examples/fit/extensa_loop.toml`, recorded on a "rig" (the twin with other slip forces, its
/// IMU's and wire sensor's noise on) and fitted with `softpneu::fit` from the twin's defaults,
/// gives back the large element's slip force. The loop is closed through the embedded controller, so the
/// replay is faithful only where the controller's input is: with the rig's pressure noise on, the
/// noise-free replay's on-off pulses fall elsewhere and the large force comes out about 10 % low
/// (docs/fitting.md, "The hysteresis from a loop"); this test records the pressures noise-free.
/// It runs on the earlier, cheaper pneumatic chain (the loop is 120 s of slow steps, and the
/// slip forces are mechanics).
/// The bellows' slip forces from a recorded loading–unloading loop through the embedded
/// controller, its sensors' noise on: with the run's valve log the loop replays open loop, so
/// both forces come back within 3 % and inside their intervals (on the cheaper chain: the
/// delay tube and the polytropic chamber).
#[test]
fn the_slip_forces_are_recovered_from_a_recorded_loop() {
    use softpneu::fit::{self, FitOptions, Log, ParamSpec};
    use softpneu::{Model, Scenario};
    use std::sync::Arc;
    let example = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join("examples/fit/extensa_loop.toml");
    let setup: Vec<_> = ["tube.model=\"delay\"", "chamber.thermal_model=\"polytropic\""]
        .iter()
        .map(|s| softpneu::scenario::parse_override(s).unwrap())
        .collect();
    let scenario = Scenario::load(Some(&example), &setup).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let truth: Vec<_> = ["arm.slip_force_small_n=1.0", "arm.slip_force_large_n=3.0"]
        .iter()
        .map(|s| softpneu::scenario::parse_override(s).unwrap())
        .collect();
    let rig = Arc::new(Model::new(Scenario::load(Some(&example), &[setup.clone(), truth].concat()).unwrap()).unwrap());
    let trace = softpneu::protocol::run(rig, 1, &no_progress).unwrap();
    let log = Log::from_trace("rig loop", &trace, &nominal, None).unwrap();
    assert!(log.valves.is_some());
    let params: Vec<ParamSpec> =
        ["arm.slip_force_small_n=0.05..5", "arm.slip_force_large_n=0.05..10"].iter().map(|s| ParamSpec::parse(s).unwrap()).collect();
    let r = fit::fit(&scenario, &[], &[log], &params, &FitOptions::default()).unwrap();
    assert_eq!(r.replay_mode(), "commanded");
    for (p, truth) in r.params.iter().zip([1.0, 3.0]) {
        eprintln!("{}: {} → {} (ci95 {:?})", p.field, p.initial, p.value, p.ci95);
        assert!((p.value / truth - 1.0).abs() < 0.03, "{}: fitted {}, truth {truth}", p.field, p.value);
        assert!(p.ci95[0] <= truth && truth <= p.ci95[1], "{}: truth {truth} outside {:?}", p.field, p.ci95);
    }
    let imu = r.signals.iter().find(|s| s.name == "imu_u_deg").unwrap();
    assert!(imu.rms_after < 0.7 * imu.rms_before, "imu_u: {} → {}", imu.rms_before, imu.rms_after);
}
