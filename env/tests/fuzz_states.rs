//! A proptest fuzzer of restored states, beside the scenario fuzzer: what `set_state` and
//! unpickling do with a state a user or a file tampered with. A state a run left behind, with
//! one to three of its leaves mutated (a number replaced by an edge value or scaled, an array
//! resized, a key dropped, a value of another type), must either be refused (it does not
//! deserialise, or `Env::restore` returns a typed error) or restore and then step with finite
//! observations and rewards or a typed error: never a panic, a hang or a NaN in an observation.
//! Cases default to a CI-sized run; `SOFTPNEU_FUZZ_CASES=20000 cargo test --release --test
//! fuzz_states` runs it for longer (docs/reliability.md).

mod common;

use proptest::prelude::*;
use serde_json::{json, Value};
use softpneu::envs::{Env, EnvSnapshot};
use softpneu::{Model, Scenario};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Arc;

fn cases() -> u32 {
    std::env::var("SOFTPNEU_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(300)
}

const FILES: [&str; 4] = ["extensa_reach.toml", "extensa_hold.toml", "bha_reach.toml", "pneumatic_demo.toml"];

/// An env of `file` 23 steps into an episode (a payload or a hand move may be pending) and its
/// state as JSON.
fn stepped(file: &str) -> (Env, Value) {
    let m = Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), &[]).unwrap()).unwrap();
    let mut env = Env::new(Arc::new(m), 0).unwrap();
    env.reset(Some(4)).unwrap();
    let a = mid(&env);
    for _ in 0..23 {
        env.step(&a).unwrap();
    }
    let json = serde_json::to_value(&env.snap).unwrap();
    (env, json)
}

fn mid(env: &Env) -> Vec<f64> {
    let space = env.action_space();
    space.low.iter().zip(&space.high).map(|(l, h)| 0.5 * (l + h)).collect()
}

/// A step into a JSON tree.
#[derive(Debug, Clone)]
enum Seg {
    Key(String),
    Index(usize),
}

/// Every node's path below `v` (objects and arrays too, so that whole sub-trees are mutated).
fn paths(v: &Value, at: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    out.push(at.clone());
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                at.push(Seg::Key(k.clone()));
                paths(c, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                at.push(Seg::Index(i));
                paths(c, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(v: &'a mut Value, path: &[Seg]) -> &'a mut Value {
    path.iter().fold(v, |v, s| match s {
        Seg::Key(k) => &mut v[k.as_str()],
        Seg::Index(i) => &mut v[*i],
    })
}

/// Values a tampered number takes: zero, signs, the ends of f64 and of the integers, a tiny one.
const EDGES: [f64; 10] = [0.0, -1.0, 1.0, 1e308, -1e308, 1e-308, 9_007_199_254_740_993.0, 1.8e19, -1e6, 1e6];

/// Applies mutation `kind` (with the random `k`) to the node at `path`.
fn mutate(root: &mut Value, path: &[Seg], kind: u8, k: usize) {
    let v = node(root, path);
    match kind {
        // A number to an edge value, or scaled; anything else to a number.
        0 => *v = json!(EDGES[k % EDGES.len()]),
        1 => {
            if let Some(x) = v.as_f64() {
                *v = json!(x * [-1.0, 0.5, 2.0, 10.0, 1e3, -1e-3][k % 6]);
            }
        }
        // An array resized: emptied, cut, or grown by copies of its first element.
        2 => {
            if let Some(a) = v.as_array_mut() {
                match k % 3 {
                    0 => a.clear(),
                    1 => a.truncate(a.len() / 2),
                    _ => {
                        let first = a.first().cloned().unwrap_or(json!(0.0));
                        a.extend(std::iter::repeat_n(first, 1 + k % 40));
                    }
                }
            }
        }
        // A key dropped from its object.
        3 => {
            if let (Some(Seg::Key(key)), Some(parent)) = (path.last(), path.len().checked_sub(1)) {
                if let Some(m) = node(root, &path[..parent]).as_object_mut() {
                    m.remove(key);
                }
            }
        }
        // Another type.
        _ => *v = [json!(null), json!("x"), json!(true), json!([]), json!({}), json!(-1)][k % 6].clone(),
    }
}

/// What became of a tampered state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Outcome {
    /// It does not deserialise (a type or a key is wrong): refused before it reaches the env.
    NotAState,
    /// `Env::restore` refused it with a typed error.
    Refused,
    /// It restored and a step returned a typed error (a `NumericalError`, say).
    StepError,
    /// It restored and stepped with finite outputs.
    Stepped,
}

/// Restores a mutated state into `env` and steps it; panics only if softpneu itself panics or
/// lets a non-finite value out.
fn exercise(env: &mut Env, state: Value) -> Outcome {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let Ok(snap) = serde_json::from_value::<EnvSnapshot>(state) else { return Outcome::NotAState };
        if env.restore(snap).is_err() {
            return Outcome::Refused;
        }
        let a = mid(env);
        for _ in 0..4 {
            match env.step(&a) {
                Ok((obs, r, ..)) => assert!(obs.iter().all(|x| x.is_finite()) && r.is_finite(), "non-finite output"),
                Err(_) => return Outcome::StepError,
            }
        }
        Outcome::Stepped
    }));
    match outcome {
        Ok(o) => o,
        Err(p) => {
            let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
            panic!("a tampered state panicked: {msg:?}");
        }
    }
}

/// `state` with the mutations (node index, kind, parameter) applied in turn; a node an earlier
/// mutation removed or retyped is skipped.
fn tampered(json: &Value, muts: &[(usize, u8, usize)]) -> Value {
    let mut all = Vec::new();
    paths(json, &mut Vec::new(), &mut all);
    let mut state = json.clone();
    for &(at, kind, k) in muts {
        let path = &all[at % all.len()];
        let live = path
            .iter()
            .try_fold(&state, |v, s| match s {
                Seg::Key(key) => v.get(key.as_str()),
                Seg::Index(i) => v.get(*i),
            })
            .is_some();
        if live {
            mutate(&mut state, path, kind, k);
        }
    }
    state
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn tampered_states_are_refused_or_step_finitely(
        file in 0..FILES.len(),
        muts in prop::collection::vec((any::<usize>(), 0u8..5, 0usize..1000), 1..=3),
    ) {
        let (mut env, json) = stepped(FILES[file]);
        exercise(&mut env, tampered(&json, &muts));
    }
}

/// The fuzzer reaches every outcome, so it tests the restore and the steps, not only the
/// deserialiser: on a fixed set of 400 tampered states some do not deserialise, some are
/// refused by the restore's checks, some restore and step, and some restore and then fail with
/// a typed error.
#[test]
fn the_state_fuzzer_reaches_every_outcome() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut counts = std::collections::HashMap::new();
    let prepared: Vec<(Env, Value)> = FILES.iter().map(|f| stepped(f)).collect();
    for _ in 0..400 {
        let f = rng.random_range(0..FILES.len());
        let muts: Vec<(usize, u8, usize)> = (0..rng.random_range(1..=3))
            .map(|_| (rng.random::<u32>() as usize, rng.random_range(0..5u8), rng.random_range(0..1000)))
            .collect();
        let (env, json) = &prepared[f];
        let mut env = env.clone();
        *counts.entry(exercise(&mut env, tampered(json, &muts))).or_insert(0usize) += 1;
    }
    println!("400 tampered states: {counts:?}");
    for o in [Outcome::NotAState, Outcome::Refused, Outcome::Stepped, Outcome::StepError] {
        assert!(counts.get(&o).copied().unwrap_or(0) > 0, "no case ends as {o:?}: {counts:?}");
    }
}

/// The env a refused state was offered to is as it was: it steps on from its own state, bit for
/// bit as an untouched copy.
#[test]
fn a_refused_state_leaves_the_env_as_it_was() {
    let (mut env, json) = stepped("extensa_reach.toml");
    let (mut twin, _) = stepped("extensa_reach.toml");
    let mut bad = json.clone();
    bad["sim"]["substep"] = json!(9_007_199_254_740_993u64);
    let snap: EnvSnapshot = serde_json::from_value(bad).unwrap();
    assert!(env.restore(snap).is_err());
    let a = mid(&env);
    for _ in 0..5 {
        let (o1, r1, ..) = env.step(&a).unwrap();
        let (o2, r2, ..) = twin.step(&a).unwrap();
        assert_eq!(
            (o1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), r1.to_bits()),
            (o2.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), r2.to_bits())
        );
    }
}
