//! Times the Rust ExtenSA-Hold env step (`Env::step_into`, 10 ms) for benchmarks/peers.py, so
//! that the Python rows can be set against the Rust step measured in the same run.
//!
//! `cargo run --release -p softpneu --example step_timing -- [--seconds S] [--repeats K] [--scenario FILE] [--set FIELD=VALUE]… [--batch N [--threads T]]`
//! prints `{"us": best µs per step, "steps": steps timed}` as JSON. `--scenario` names a file in
//! `scenarios/` (default `extensa_hold.toml`); another scenario gets the same normalised action
//! pattern, repeated to its action length and mapped onto its action space. `--batch N` times a
//! `BatchEnv` of N envs on T threads (default 1) instead: µs of wall time per env-step.

use softpneu::envs::Env;
use softpneu::task::Info;
use softpneu::{Model, Scenario};
use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: f64| {
        args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).and_then(|v| v.parse().ok()).unwrap_or(default)
    };
    let seconds = arg("--seconds", 2.0);
    let repeats = arg("--repeats", 3.0) as usize;
    let file = args.iter().position(|a| a == "--scenario").and_then(|i| args.get(i + 1)).map_or("extensa_hold.toml", |s| s.as_str());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(file);
    // --set FIELD=VALUE (repeatable): overrides, e.g. --set sim.mechanics=\"rosenbrock\".
    let overrides: Vec<_> =
        args.windows(2).filter(|w| w[0] == "--set").map(|w| softpneu::scenario::parse_override(&w[1]).expect("FIELD=VALUE")).collect();
    let model = Arc::new(Model::new(Scenario::load(Some(&path), &overrides).expect("scenario")).expect("model"));
    if let Some(n) = args.iter().position(|a| a == "--batch").and_then(|i| args.get(i + 1)).and_then(|v| v.parse::<usize>().ok()) {
        return batch(model, n, arg("--threads", 1.0) as usize, seconds, repeats);
    }
    let mut env = Env::new(model, 0).expect("env");
    env.reset(Some(0)).expect("reset");
    // The normalised action of benchmarks/peers.py, [0.4, 0.1, −0.5, −0.9, −0.5, 0.1], in kPa.
    let pattern = [0.4, 0.1, -0.5, -0.9, -0.5, 0.1];
    let action: Vec<f64> = if file == "extensa_hold.toml" {
        pattern.iter().map(|a| -90.0 + (a + 1.0) * 0.5 * 290.0).collect()
    } else {
        let space = env.action_space();
        (0..space.low.len()).map(|i| space.low[i] + (pattern[i % 6] + 1.0) * 0.5 * (space.high[i] - space.low[i])).collect()
    };
    let mut obs = vec![0.0f32; env.observation_space().len()];
    let mut info = Info::default();
    let (mut best, mut total) = (f64::INFINITY, 0u64);
    for _ in 0..repeats.max(1) {
        let (t0, mut n) = (Instant::now(), 0u64);
        while t0.elapsed().as_secs_f64() < seconds {
            if env.snap.task.steps + 1 >= env.episode_steps() {
                env.reset(None).expect("reset");
            }
            env.step_into(black_box(&action), &mut obs, &mut info).expect("step");
            n += 1;
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e6 / n as f64);
        total += n;
    }
    println!("{{\"us\": {best:.4}, \"steps\": {total}}}");
}

/// The normalised action pattern mapped onto an action space.
fn pattern_action(space: &softpneu::task::BoxSpace) -> Vec<f64> {
    let pattern = [0.4, 0.1, -0.5, -0.9, -0.5, 0.1];
    (0..space.low.len()).map(|i| space.low[i] + (pattern[i % 6] + 1.0) * 0.5 * (space.high[i] - space.low[i])).collect()
}

/// `--batch`: µs of wall time per env-step of a batch of `n` envs on `threads` threads, each env
/// a step further into its episode than the one before (so that the pack's lanes are at
/// different times, as in training).
fn batch(model: Arc<Model>, n: usize, threads: usize, seconds: f64, repeats: usize) {
    let mut b = softpneu::envs::BatchEnv::new(model, n, Some(threads)).expect("batch");
    let (ol, al) = (b.obs_len(), b.act_len());
    let one = pattern_action(&b.envs()[0].action_space());
    let actions: Vec<f64> = (0..n).flat_map(|_| one.iter().copied()).collect();
    let mut obs = vec![0.0f32; n * ol];
    let mut infos = vec![Info::default(); n];
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    b.reset(Some(0), None, &mut obs, &mut infos).expect("reset");
    debug_assert_eq!(actions.len(), n * al);
    // Env i restarts after i mod 8 steps (the lanes of a pack at different times).
    for k in 0..8 {
        b.step(&actions, &mut obs, &mut r, &mut te, &mut tr, &mut infos).expect("step");
        let mask: Vec<bool> = (0..n).map(|i| i % 8 == k).collect();
        b.reset(Some(1 + k as u64), Some(&mask), &mut obs, &mut infos).expect("reset");
    }
    let (mut best, mut total) = (f64::INFINITY, 0u64);
    for _ in 0..repeats.max(1) {
        let (t0, mut k) = (Instant::now(), 0u64);
        while t0.elapsed().as_secs_f64() < seconds {
            b.step(black_box(&actions), &mut obs, &mut r, &mut te, &mut tr, &mut infos).expect("step");
            k += 1;
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e6 / (k as f64 * n as f64));
        total += k * n as u64;
    }
    println!("{{\"us\": {best:.4}, \"steps\": {total}}}");
}
