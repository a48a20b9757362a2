//! Well-formed but tampered states are refused when they are restored, with a typed error that
//! says what is wrong, never a hang or a panic: a substep count far from the state's clocks, an
//! empty or resized sensor ring, a sensor that is samples behind, a valve that latched a period
//! not yet started. And every state a run leaves behind restores (on every env scenario, at
//! reset and mid-episode).

mod common;

use softpneu::envs::{Env, EnvSnapshot};
use softpneu::error::StateError;
use softpneu::{Error, Model, Scenario};
use std::sync::Arc;

fn model(file: &str) -> Arc<Model> {
    Arc::new(Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), &[]).unwrap()).unwrap())
}

/// An env of `file` 37 steps into an episode, and its snapshot as JSON.
fn stepped(file: &str) -> (Env, serde_json::Value) {
    let mut env = Env::new(model(file), 0).unwrap();
    env.reset(Some(4)).unwrap();
    let space = env.action_space();
    let mid: Vec<f64> = space.low.iter().zip(&space.high).map(|(l, h)| 0.5 * (l + h)).collect();
    for _ in 0..37 {
        env.step(&mid).unwrap();
    }
    let json = serde_json::to_value(&env.snap).unwrap();
    (env, json)
}

fn restore(env: &mut Env, json: &serde_json::Value) -> softpneu::Result<()> {
    env.restore(serde_json::from_value::<EnvSnapshot>(json.clone()).unwrap())
}

fn corrupt(r: softpneu::Result<()>, what: &str) -> String {
    match r {
        Err(Error::State(StateError::Corrupt { reason })) => reason,
        other => panic!("{what}: expected a corrupt-state error, got {other:?}"),
    }
}

#[test]
fn every_state_a_run_leaves_restores() {
    for file in ["extensa_reach.toml", "extensa_hold.toml", "bha_reach.toml", "bha_compliant.toml", "pneumatic_demo.toml"] {
        let (mut env, json) = stepped(file);
        restore(&mut env, &json).unwrap_or_else(|e| panic!("{file}: {e}"));
        let fresh = serde_json::to_value(&Env::new(model(file), 0).unwrap().snap).unwrap();
        restore(&mut env, &fresh).unwrap_or_else(|e| panic!("{file} at reset: {e}"));
    }
}

#[test]
fn a_substep_count_far_past_the_clocks_is_refused_not_stepped_for_ever() {
    let (mut env, mut json) = stepped("extensa_reach.toml");
    json["sim"]["substep"] = serde_json::json!(9_007_199_254_740_993u64); // 2^53 + 1
    let reason = corrupt(restore(&mut env, &json), "substep 2^53 + 1");
    assert!(reason.contains("controller ticks") || reason.contains("PWM periods"), "{reason}");
}

#[test]
fn an_empty_or_resized_sensor_ring_is_refused_not_a_panic() {
    let (mut env, json) = stepped("extensa_reach.toml");
    for (ring, len) in [("arm_sensors", 0usize), ("arm_sensors", 40), ("pressure", 0)] {
        let mut bad = json.clone();
        let slot =
            if ring == "pressure" { &mut bad["sim"]["pneu"]["sensors"][2]["ring"] } else { &mut bad["sim"]["arm_sensors"][3]["ring"] };
        *slot = serde_json::json!(vec![0.0; len]);
        let r = restore(&mut env, &bad);
        assert!(matches!(r, Err(Error::State(_))), "{ring} ring of {len}: {r:?}");
    }
}

#[test]
fn a_sensor_samples_behind_its_clock_is_refused() {
    let (mut env, mut json) = stepped("extensa_reach.toml");
    json["sim"]["arm_sensors"][0]["next_sample"] = serde_json::json!(0);
    let reason = corrupt(restore(&mut env, &json), "an IMU with no samples");
    assert!(reason.contains("samples"), "{reason}");
}

#[test]
fn a_valve_that_latched_a_future_period_is_refused() {
    let (mut env, mut json) = stepped("extensa_reach.toml");
    let periods = json["sim"]["pneu"]["periods"].as_i64().unwrap();
    json["sim"]["pneu"]["valves"][1]["last_period"] = serde_json::json!(periods + 5);
    let reason = corrupt(restore(&mut env, &json), "a valve ahead of the PWM clock");
    assert!(reason.contains("valve latched"), "{reason}");
}
