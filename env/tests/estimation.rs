//! The ExtenSA paper's estimation claims on the twin: ΔE beats ΔA under the 2 kPa deadzone, the
//! two agree as the deadzone goes to 0, ΔA and ΔE are never negative under load, and the numbers
//! come from the simulation (a changed parameter moves them).

use softpneu::error::no_progress;
use softpneu::experiments::extensa::{sinusoid, static_load, EstimateResult, StaticLoadSpec};
use softpneu::experiments::REPORT_EVERY;
use softpneu::scenario::Rig;
use softpneu::Error;
use std::sync::atomic::{AtomicU64, Ordering};

fn single(mass: f64, overrides: &[String]) -> EstimateResult {
    static_load(&StaticLoadSpec::single(mass, 30.0, 3.0), 1, &Rig::shipped(overrides), &no_progress).unwrap().results[0]
}

#[test]
fn delta_e_beats_delta_a_under_the_deadzone_and_they_agree_without_it() {
    let with = single(0.92, &[]);
    println!(
        "2 kPa: α {:.2}° → {:.2}°, Eq. 5 {:.2}° → {:.2}°; ΔA {:.3} kg ({:.0} %), ΔE {:.3} kg ({:.0} %), direct {:.3} kg ({:.0} %)",
        with.alpha_free_deg,
        with.alpha_loaded_deg,
        with.model_free_deg,
        with.model_loaded_deg,
        with.delta_a_kg,
        100.0 * with.delta_a_error(),
        with.delta_e_kg,
        100.0 * with.delta_e_error(),
        with.direct_kg,
        100.0 * with.direct_error()
    );
    assert!(with.delta_a_kg > 0.0 && with.delta_e_kg > 0.0, "never negative under load");
    assert!(with.delta_e_error() < with.delta_a_error(), "ΔE beats ΔA under the deadzone");
    let without = single(0.92, &["controller.deadzone_kpa=0".into()]);
    println!("0 kPa: ΔA {:.3} kg, ΔE {:.3} kg", without.delta_a_kg, without.delta_e_kg);
    let gap = |r: &EstimateResult| (r.delta_e_kg - r.delta_a_kg).abs() / r.delta_e_kg;
    assert!(gap(&without) < 0.5 * gap(&with), "ΔA and ΔE come together as the deadzone goes to 0");
    // A parameter change moves the numbers: a stiffer arm bends less under the same load.
    let stiff = single(0.92, &["arm.stiffness_compression_n_m=700".into()]);
    assert!(stiff.delta_a_kg < with.delta_a_kg);
}

#[test]
fn sinusoid_state_change_estimate_after_one_period() {
    let light = sinusoid(0.5, 100.0, 1, 2, &Rig::default(), &no_progress).unwrap().results[0];
    let heavy = sinusoid(0.9, 100.0, 1, 2, &Rig::default(), &no_progress).unwrap().results[0];
    println!(
        "sinusoid, ΔA after one loaded period: 0.5 kg → {:.3} kg ({:.0} %), 0.9 kg → {:.3} kg ({:.0} %)  [paper: 8 %, 37 %]",
        light.delta_a_kg,
        100.0 * light.delta_a_error(),
        heavy.delta_a_kg,
        100.0 * heavy.delta_a_error()
    );
    assert!(light.delta_a_kg > 0.0 && heavy.delta_a_kg > light.delta_a_kg, "more load, larger estimate");
}

/// Ctrl-C from Python arrives as an `Err` from the progress callback: the experiment stops at
/// its next report (every REPORT_EVERY control periods) and returns it.
#[test]
fn an_err_from_progress_stops_an_experiment_at_its_next_report() {
    let reported = AtomicU64::new(0);
    let interrupt = |n: u64| {
        reported.fetch_add(n, Ordering::Relaxed);
        Err(Error::Interrupted { during: "sinusoid".into() })
    };
    let e = sinusoid(0.5, 100.0, 1, 2, &Rig::default(), &interrupt).unwrap_err();
    assert!(matches!(e, Error::Interrupted { .. }), "{e}");
    assert_eq!(reported.load(Ordering::Relaxed), REPORT_EVERY as u64, "stopped at the first report");
}
