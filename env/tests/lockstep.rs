//! The packed kernel in lockstep with the single plant: states stepped as the lanes of a pack
//! (`sim::pack::advance_pack`) hold the bits of the same states stepped one by one
//! (`sim::advance`), on every registered id, on the bench, on the other valve and tube models, on
//! lanes at different times in their episodes, on packs whose arms differ in what hangs on them
//! and in their schedules (payloads, hand, pulses), on packs with empty lanes, on randomised plants
//! (which step alone), and on lanes that fail at different substeps (each with the single
//! plant's error and state, while the others go on).

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use softpneu::envs::registry::ENVS;
use softpneu::scenario::parse_override;
use softpneu::sim::pack::{advance_pack, PackScratch, PACK};
use softpneu::sim::{advance, Action, State};
use softpneu::{Model, Scenario};

fn builtin(name: &str, overrides: &[&str]) -> Model {
    let ov: Vec<_> = overrides.iter().map(|o| parse_override(o).unwrap()).collect();
    Model::new(Scenario::builtin(name, &ov).unwrap()).unwrap()
}

/// A state's bits, every float written exactly (serde_json writes the shortest form that
/// reads back to the same bits, and keeps −0).
fn bits(s: &State) -> String {
    serde_json::to_string(s).unwrap()
}

/// Random actions within the action space.
fn action(m: &Model, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let s = m.action_space();
    s.low.iter().zip(&s.high).map(|(lo, hi)| lo + (hi - lo) * rng.random::<f64>()).collect()
}

fn act<'a>(m: &Model, a: &'a [f64]) -> Action<'a> {
    match m.action_mode() {
        softpneu::physics::pneumatics::controller::ActionMode::Pressure => Action::Pressure(a),
        softpneu::physics::pneumatics::controller::ActionMode::Valve => Action::Valve(a),
    }
}

/// Steps `n` states `steps` control periods in packs and one by one, the states started at
/// different times (with `stagger`, state i first steps i periods alone); asserts the same bits
/// and the same errors after every period and returns how many lane-steps were packed.
fn lockstep(what: &str, m: &Model, n: usize, steps: usize, stagger: bool) -> (usize, Vec<Option<usize>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut packed_states: Vec<State> = (0..n).map(|i| m.reset(3 + i as u64, i as u64).unwrap()).collect();
    for (i, s) in packed_states.iter_mut().enumerate() {
        for _ in 0..if stagger { i } else { 0 } {
            let a = action(m, &mut rng);
            advance(m, s, &act(m, &a)).unwrap();
        }
    }
    let mut single = packed_states.clone();
    let mut alive = vec![true; n];
    let mut failed_at = vec![None; n];
    let mut scratch = PackScratch::default();
    let mut packed = 0;
    for step in 0..steps {
        let actions: Vec<Vec<f64>> = (0..n).map(|_| action(m, &mut rng)).collect();
        for (c, chunk) in packed_states.chunks_mut(PACK).enumerate() {
            let mut lanes: [Option<(&mut State, Action<'_>)>; PACK] = Default::default();
            for (k, s) in chunk.iter_mut().enumerate() {
                let i = c * PACK + k;
                if alive[i] {
                    lanes[k] = Some((s, act(m, &actions[i])));
                }
            }
            let mut results: [softpneu::Result<()>; PACK] = std::array::from_fn(|_| Ok(()));
            packed += advance_pack(m, &mut lanes, &mut results, &mut scratch);
            for (k, r) in results.into_iter().enumerate() {
                let i = c * PACK + k;
                if i >= n || !alive[i] {
                    continue;
                }
                let alone = advance(m, &mut single[i], &act(m, &actions[i]));
                assert_eq!(
                    r.as_ref().err().map(|e| e.to_string()),
                    alone.as_ref().err().map(|e| e.to_string()),
                    "{what}: state {i}, step {step}"
                );
                alive[i] = r.is_ok();
                if r.is_err() {
                    failed_at[i] = Some(step);
                }
            }
        }
        for i in 0..n {
            assert_eq!(bits(&packed_states[i]), bits(&single[i]), "{what}: state {i} after step {step}");
        }
    }
    (packed, failed_at)
}

#[test]
fn packs_step_every_registered_env_as_one_plant_does() {
    for spec in ENVS {
        let m = builtin(spec.scenario, &[]);
        // 11 states: a full pack and one with five empty lanes.
        let (packed, failed) = lockstep(spec.id, &m, 11, 40, true);
        assert!(failed.iter().all(Option::is_none), "{}: {failed:?}", spec.id);
        assert_eq!(packed, 11 * 40, "{}: every lane-step packed", spec.id);
    }
}

#[test]
fn packs_step_the_bench_and_the_other_valve_and_tube_models() {
    for (what, name, ov) in [
        ("bench", "pneumatic_demo", &[][..]),
        ("bench, segmented line, heat transfer", "pneumatic_demo", common::FIDELITY),
        ("bench, valve mode", "pneumatic_bench", &["controller.action_mode=\"valve\"", "tube.model=\"segmented\""][..]),
        ("bench, proportional valves", "pneumatic_bench", &["valve_kind=\"proportional\"", "controller.exhaust=\"atmosphere\""][..]),
        ("ExtenSA, delay tube", "extensa_reach", &["tube.model=\"delay\""][..]),
        ("ExtenSA, manifold sensor", "extensa_hold", &["pressure_sensor.location=\"manifold\"", "tube.manifold_volume_ml=5.0"][..]),
        ("ExtenSA, frequency-dependent line", "extensa_hold", &["tube.losses=\"frequency_dependent\""][..]),
        (
            "ExtenSA, frequency-dependent line, manifold sensor",
            "extensa_reach",
            &["tube.losses=\"frequency_dependent\"", "pressure_sensor.location=\"manifold\"", "tube.manifold_volume_ml=5.0"][..],
        ),
    ] {
        let m = builtin(name, ov);
        // 10 states: a full pack and one of two (a pack of one steps alone).
        let (packed, failed) = lockstep(what, &m, 10, 30, true);
        assert!(failed.iter().all(Option::is_none), "{what}: {failed:?}");
        assert_eq!(packed, 10 * 30, "{what}: every lane-step packed");
    }
}

#[test]
fn packs_step_arms_that_differ_in_what_hangs_and_in_their_schedules() {
    // Each episode draws its own schedule, so a pack holds arms with and without a payload (the
    // mechanics step them as separate lane groups), a hand gripping some tips and not others,
    // and pulses at each lane's own time.
    for (what, name, ov) in [
        (
            "payloads hung and lifted at times of their own",
            "extensa_estimate",
            &["payload.events = [{ t_s = { uniform = [0.02, 0.25] }, mass_kg = { uniform = [0.2, 2.0] } }, { t_s = { uniform = [0.26, 0.4] }, mass_kg = 0.0 }]"][..],
        ),
        (
            "a hand moving each tip on a schedule of its own",
            "bha_compliant",
            &["hand.moves = [{ t_s = { uniform = [0.02, 0.2] }, displacement_m = [0.05, 0.0, 0.0], grip_s = 0.05, move_s = 0.1, hold_s = 0.1, release_s = 0.05 }]"][..],
        ),
        ("force pulses", "extensa_hold", &["tip_force.pulses = [{ t_s = 0.05, duration_s = 0.2, force_n = [2.0, 0.0, 1.0], section = 2 }]"][..]),
    ] {
        let m = builtin(name, ov);
        let (packed, failed) = lockstep(what, &m, 11, 45, true);
        assert!(failed.iter().all(Option::is_none), "{what}: {failed:?}");
        assert_eq!(packed, 11 * 45, "{what}: every lane-step packed");
    }
}

#[test]
fn randomised_plants_step_alone_with_the_same_bits() {
    let m = builtin("extensa_reach", &["controller.deadzone_kpa={uniform=[0.5,3.0]}"]);
    assert_eq!(lockstep("randomised deadzone", &m, 9, 20, true).0, 0, "plants that share no chain step alone");
}

#[test]
fn a_failing_lane_stops_as_the_single_plant_does_and_the_others_go_on() {
    // A supply reservoir far too small for the valves (0.7 mL; a scenario asking for it is
    // refused, so the plant is changed past the check): each state diverges at a time of its own
    // (its own actions), from 0 to 22 periods in; each must stop with the single plant's error
    // and state.
    let mut m = builtin("extensa_reach", &["supply.reservoir_volume_l=1.0"]);
    std::sync::Arc::make_mut(&mut m.plant.pneu).supply.volume_m3 = 0.7e-6;
    let (_, failed) = lockstep("diverging supply", &m, 10, 30, false);
    let mut when: Vec<usize> = failed.iter().flatten().copied().collect();
    when.sort_unstable();
    when.dedup();
    assert!(when.len() >= 3, "lanes fail at different periods, some while others go on: {failed:?}");
}
