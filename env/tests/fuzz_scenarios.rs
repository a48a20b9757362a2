//! A proptest-based fuzzer of the scenario parser and model builder: random text, mutated
//! shipped scenarios and random overrides must give either a model or a typed error, never a
//! panic, and a model that builds must reset and step without panicking or producing NaN.
//! A fourth target writes random include graphs to disk (chains, diamonds, cycles, missing
//! targets, devices, directories) and requires the outcome the include rules predict.
//! Cases default to a CI-sized run; `SOFTPNEU_FUZZ_CASES=200000 cargo test --release --test
//! fuzz_scenarios` runs it for longer (figures in docs/reliability.md).

mod common;

use proptest::prelude::*;
use softpneu::envs::Env;
use softpneu::{Model, Scenario};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Arc;

fn cases() -> u32 {
    std::env::var("SOFTPNEU_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(400)
}

/// Builds, resets and steps; panics only if softpneu itself panics.
fn exercise(text: &str) {
    let result = catch_unwind(AssertUnwindSafe(|| {
        let Ok(s) = Scenario::from_toml_str(text, "<fuzz>", &common::scenarios_dir(), &[]) else { return };
        let Ok(m) = Model::new(s) else { return };
        let Ok(mut env) = Env::new(Arc::new(m), 0) else { return };
        if env.reset(Some(1)).is_err() {
            return;
        }
        let space = env.action_space();
        let a: Vec<f64> = space.low.iter().zip(&space.high).map(|(l, h)| 0.5 * (l + h)).collect();
        for _ in 0..3 {
            match env.step(&a) {
                Ok((obs, r, ..)) => assert!(obs.iter().all(|x| x.is_finite()) && r.is_finite(), "non-finite output"),
                Err(_) => return,
            }
        }
    }));
    if let Err(p) = result {
        let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
        panic!("softpneu panicked on this scenario:\n{text}\n--- {msg}");
    }
}

fn shipped() -> Vec<String> {
    softpneu::scenario::BUILTIN.iter().map(|(_, t)| t.to_string()).collect()
}

const EXTREMES: [&str; 14] =
    ["0", "-0.0", "1e308", "-1e308", "nan", "inf", "-inf", "1e-320", "9223372036854775807", "-1", "\"x\"", "[]", "{}", "true"];

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn random_text_never_panics(text in "\\PC{0,200}") {
        exercise(&text);
    }

    /// A shipped scenario with one value replaced by an extreme, a line dropped or a line duplicated.
    #[test]
    fn mutated_scenarios_never_panic(which in 0usize..64, line in 0usize..200, op in 0usize..3, extreme in 0usize..EXTREMES.len()) {
        let all = shipped();
        let text = &all[which % all.len()];
        let lines: Vec<&str> = text.lines().collect();
        let k = line % lines.len().max(1);
        let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        match op {
            0 => {
                if let Some((key, _)) = lines[k].split_once('=') {
                    out[k] = format!("{key}= {}", EXTREMES[extreme]);
                }
            }
            1 => {
                out.remove(k);
            }
            _ => out.insert(k, lines[k].to_string()),
        }
        exercise(&out.join("\n"));
    }

    /// Random dotted overrides of real fields with extreme values.
    #[test]
    fn random_overrides_never_panic(field in 0usize..400, extreme in 0usize..EXTREMES.len(), base in 0usize..3) {
        let rows = Scenario::reference();
        let path = &rows[field % rows.len()].path;
        let base = ["extensa_hold", "bha_reach", "pneumatic_demo"][base];
        let text = format!("include = \"{base}.toml\"\n");
        let with = format!("{text}\n# override\n");
        let ov = softpneu::scenario::parse_override(&format!("{path}={}", EXTREMES[extreme]));
        let result = catch_unwind(AssertUnwindSafe(|| {
            if let Ok(o) = ov {
                if let Ok(s) = Scenario::from_toml_str(&with, "<fuzz>", &common::scenarios_dir(), &[o]) {
                    if let Ok(m) = Model::new(s) {
                        if let Ok(mut env) = Env::new(Arc::new(m), 0) {
                            let _ = env.reset(Some(0));
                        }
                    }
                }
            }
        }));
        prop_assert!(result.is_ok(), "panic with {}={} on {}", path, EXTREMES[extreme], base);
        let _ = Path::new(".");
    }
}

/// What the loader must make of a random include graph, from the rules alone
/// (docs/reliability.md, "Hostile scenario files"): depth-first in list order; a file read
/// counts against [`MAX_INCLUDED_FILES`] each time; a file on the current chain is circular; a
/// file with includes at depth [`MAX_INCLUDE_DEPTH`] is too deep; a missing target, a device
/// or a directory is refused; otherwise `sim.seed` is the file's own, or the last include's.
#[derive(Debug, Clone, PartialEq)]
enum Expect {
    Seed(Option<i64>),
    TooLarge,
    Circular,
    TooDeep,
    Missing,
    NotRegular,
}

/// Targets that are not files of the graph.
const SPECIAL: [&str; 3] = ["missing.toml", "/dev/zero", "sub"];

fn predict(graph: &[(Vec<usize>, Option<i64>)], node: usize, stack: &mut Vec<usize>, reads: &mut u64) -> Result<Option<i64>, Expect> {
    use softpneu::scenario::{MAX_INCLUDED_FILES, MAX_INCLUDE_DEPTH};
    *reads += 1;
    if *reads > MAX_INCLUDED_FILES {
        return Err(Expect::TooLarge);
    }
    stack.push(node);
    let (incs, own) = &graph[node];
    let out = (|| {
        if !incs.is_empty() && stack.len() >= MAX_INCLUDE_DEPTH {
            return Err(Expect::TooDeep);
        }
        let mut seed = None;
        for &t in incs {
            if t >= graph.len() {
                return Err(match SPECIAL[t - graph.len()] {
                    "missing.toml" => Expect::Missing,
                    _ => Expect::NotRegular,
                });
            }
            if stack.contains(&t) {
                return Err(Expect::Circular);
            }
            if let Some(s) = predict(graph, t, stack, reads)? {
                seed = Some(s);
            }
        }
        Ok(own.or(seed))
    })();
    stack.pop();
    out
}

fn include_graph() -> impl Strategy<Value = Vec<(Vec<usize>, Option<i64>)>> {
    (1usize..32, any::<bool>()).prop_flat_map(|(n, dag)| {
        let edge = 0..n + SPECIAL.len();
        let node = (prop::collection::vec(edge, if dag { 1..3 } else { 0..4 }), prop::option::of(0i64..1000));
        prop::collection::vec(node, n).prop_map(move |mut g| {
            for (i, (incs, _)) in g.iter_mut().enumerate() {
                if dag {
                    // Forward edges only: deep chains and diamonds (the depth and read limits);
                    // the last file includes nothing.
                    for t in incs.iter_mut() {
                        *t = i + 1 + *t % 3;
                    }
                    incs.retain(|&t| t < n);
                } else {
                    // Mixed: three in four edges forward, the rest backward (cycles, self-includes),
                    // and the special targets.
                    for t in incs.iter_mut() {
                        if *t < n && *t <= i && (*t + i) % 4 != 0 {
                            *t = (i + 1 + *t % (n - i).max(1)).min(n - 1);
                        }
                    }
                }
            }
            g
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases() / 4, ..ProptestConfig::default() })]

    /// A random include graph on disk (chains, diamonds, cycles, self-includes, missing targets,
    /// devices, directories) gives exactly the outcome the rules predict, and quickly.
    #[test]
    fn random_include_graphs_follow_the_limits(graph in include_graph()) {
        use softpneu::error::ScenarioError;
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        let n = graph.len();
        for (i, (incs, seed)) in graph.iter().enumerate() {
            let names: Vec<String> = incs.iter().map(|&t| if t < n { format!("\"f{t}.toml\"") } else { format!("\"{}\"", SPECIAL[t - n]) }).collect();
            let mut text = format!("include = [{}]\n", names.join(", "));
            if let Some(s) = seed {
                text += &format!("[sim]\nseed = {s}\n");
            }
            std::fs::write(dir.path().join(format!("f{i}.toml")), text).unwrap();
        }
        let expect = match predict(&graph, 0, &mut Vec::new(), &mut 0) {
            Ok(s) => Expect::Seed(s),
            Err(e) => e,
        };
        let t = std::time::Instant::now();
        let got = match Scenario::load(Some(&dir.path().join("f0.toml")), &[]) {
            Ok(s) => Expect::Seed(Some(s.params.sim.seed as i64)),
            Err(softpneu::Error::Scenario(e)) => match e {
                ScenarioError::TooLarge { .. } => Expect::TooLarge,
                ScenarioError::Include { reason, .. } if reason == "circular include" => Expect::Circular,
                ScenarioError::Include { reason, .. } if reason.contains("nested deeper") => Expect::TooDeep,
                ScenarioError::Include { .. } => Expect::Missing,
                ScenarioError::File { reason, .. } if reason.contains("not a regular file") => Expect::NotRegular,
                other => panic!("unexpected error: {other}"),
            },
            Err(other) => panic!("not a scenario error: {other}"),
        };
        prop_assert!(t.elapsed().as_secs_f64() < 2.0, "took {:?}", t.elapsed());
        // A graph that sets no seed anywhere gives the default seed.
        let expect = if expect == Expect::Seed(None) { Expect::Seed(Some(softpneu::scenario::ScenarioParams::default().sim.seed as i64)) } else { expect };
        prop_assert_eq!(got, expect, "graph {:?}", graph);
    }
}
