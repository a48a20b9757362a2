//! The determinism matrix, for every env scenario: bit-identical rollouts across (a) two runs,
//! (b) 1 and 2 threads, (c) batch sizes 1, 7 and 64 with the same per-env seeds, and (d) a
//! snapshot serialised mid-episode and restored. (e) debug vs release builds is checked by
//! `tests/run_all.sh`, which diffs the digests of `cargo run --example digest` in both profiles.

mod common;

use softpneu::envs::{BatchEnv, EnvSnapshot};
use softpneu::scenario::parse_override;
use softpneu::task::Info;
use softpneu::{Model, Scenario};
use std::sync::Arc;

const SCENARIOS: [&str; 6] =
    ["extensa_reach.toml", "extensa_track.toml", "extensa_hold.toml", "extensa_estimate.toml", "bha_reach.toml", "bha_compliant.toml"];

fn model(file: &str) -> Arc<Model> {
    // Short episodes, so that every rollout crosses autoresets.
    let ov = [parse_override("task.episode_s=0.25").unwrap()];
    Arc::new(Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), &ov).unwrap()).unwrap())
}

/// The bits of every observation and reward of `steps` batched steps, per env.
fn rollout(m: &Arc<Model>, n: usize, threads: usize, steps: usize, seed: u64) -> Vec<Vec<u64>> {
    let mut b = BatchEnv::new(m.clone(), n, Some(threads)).unwrap();
    let (ol, al) = (b.obs_len(), b.act_len());
    let space = b.envs()[0].action_space();
    let mut obs = vec![0.0f32; n * ol];
    let mut infos = vec![Info::default(); n];
    b.reset(Some(seed), None, &mut obs, &mut infos).unwrap();
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut out = vec![Vec::new(); n];
    for k in 0..steps {
        // Per-env actions that depend only on (env, step), not on the batch size.
        let a: Vec<f64> = (0..n * al)
            .map(|j| {
                let (env, i) = (j / al, j % al);
                let phase = ((env * 7 + i * 3 + k) % 11) as f64 / 10.0;
                space.low[i] + (space.high[i] - space.low[i]) * phase
            })
            .collect();
        b.step(&a, &mut obs, &mut r, &mut te, &mut tr, &mut infos).unwrap();
        for e in 0..n {
            out[e].extend(obs[e * ol..(e + 1) * ol].iter().map(|x| x.to_bits() as u64));
            out[e].push(r[e].to_bits());
            out[e].push(infos[e].pressure_kpa[0].to_bits());
        }
    }
    out
}

#[test]
fn two_runs_threads_and_batch_sizes_agree() {
    for file in SCENARIOS {
        let m = model(file);
        let base = rollout(&m, 7, 1, 60, 5);
        assert_eq!(base, rollout(&m, 7, 1, 60, 5), "{file}: two runs");
        assert_eq!(base, rollout(&m, 7, 2, 60, 5), "{file}: 1 vs 2 threads");
        let one = rollout(&m, 1, 1, 60, 5);
        assert_eq!(one[0], base[0], "{file}: batch size 1 vs 7");
        let big = rollout(&m, 64, 2, 60, 5);
        assert_eq!(&big[..7], &base[..], "{file}: batch size 64 vs 7");
    }
}

#[test]
fn snapshot_restore_continues_bit_identically() {
    for file in SCENARIOS {
        let m = model(file);
        let mut env = softpneu::envs::Env::new(m.clone(), 0).unwrap();
        env.reset(Some(9)).unwrap();
        let space = env.action_space();
        let act = |k: usize| -> Vec<f64> {
            space.low.iter().zip(&space.high).enumerate().map(|(i, (l, h))| l + (h - l) * (((i + k) % 5) as f64 / 4.0)).collect()
        };
        for k in 0..13 {
            env.step(&act(k)).unwrap();
        }
        let json = serde_json::to_string(&env.snap).unwrap();
        let mut twin = softpneu::envs::Env::new(m.clone(), 0).unwrap();
        twin.snap = serde_json::from_str::<EnvSnapshot>(&json).unwrap();
        assert_eq!(serde_json::to_string(&twin.snap).unwrap(), json, "{file}: restored state re-serialises to the same bytes");
        for k in 13..60 {
            let (o1, r1, _, t1, _) = if env.snap.task.steps >= env.episode_steps() {
                let (o, _) = env.reset(None).unwrap();
                (o, 0.0, false, false, Info::default())
            } else {
                env.step(&act(k)).unwrap()
            };
            let (o2, r2, _, t2, _) = if twin.snap.task.steps >= twin.episode_steps() {
                let (o, _) = twin.reset(None).unwrap();
                (o, 0.0, false, false, Info::default())
            } else {
                twin.step(&act(k)).unwrap()
            };
            assert_eq!(
                (o1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), r1.to_bits(), t1),
                (o2.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), r2.to_bits(), t2),
                "{file}: step {k}"
            );
        }
    }
}
