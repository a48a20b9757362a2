//! Criterion benches of the arm twins: one physics substep (0.5 ms: pneumatics, mechanics and
//! sensors coupled), one ExtenSA env step (10 ms control period, 20 substeps), scenario load,
//! reset, batched steps for N = 1 … 4096 on 1 and 2 threads, and one BHA env step.

// criterion_group! generates a public function without a doc comment.
#![allow(missing_docs)]
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use softpneu::envs::{BatchEnv, Env};
use softpneu::scenario::parse_override;
use softpneu::sim::advance;
use softpneu::task::Info;
use softpneu::{Action, Model, Scenario};
use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;

fn model(name: &str) -> Arc<Model> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(name);
    Arc::new(Model::new(Scenario::from_file(path).unwrap()).unwrap())
}

fn bench(c: &mut Criterion) {
    let m = model("extensa_hold.toml");
    let mut env = Env::new(m.clone(), 0).unwrap();
    env.reset(Some(1)).unwrap();
    let action = [-44.0, -31.0, -5.0, 7.0, -5.0, -31.0];
    let mut obs = vec![0.0f32; env.observation_space().len()];
    let mut info = Info::default();
    for _ in 0..300 {
        env.step_into(&action, &mut obs, &mut info).unwrap();
    }
    let mut g = c.benchmark_group("extensa");
    g.bench_function("env_step_10ms", |b| {
        b.iter(|| {
            if env.snap.task.steps + 1 >= env.episode_steps() {
                env.reset(None).unwrap();
            }
            env.step_into(black_box(&action), &mut obs, &mut info).unwrap()
        })
    });
    // The same step under the explicit reference (Heun on the coupled state at the 0.5 ms
    // substep; the rig ships the linearly implicit 2 ms mechanics step, docs/integration.md).
    let heun = Model::new(
        Scenario::load(
            Some(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/extensa_hold.toml")),
            &[parse_override("sim.mechanics=\"heun\"").unwrap()],
        )
        .unwrap(),
    )
    .unwrap();
    let mut henv = Env::new(Arc::new(heun), 0).unwrap();
    henv.reset(Some(1)).unwrap();
    for _ in 0..300 {
        henv.step_into(&action, &mut obs, &mut info).unwrap();
    }
    g.bench_function("env_step_10ms_heun", |b| {
        b.iter(|| {
            if henv.snap.task.steps + 1 >= henv.episode_steps() {
                henv.reset(None).unwrap();
            }
            henv.step_into(black_box(&action), &mut obs, &mut info).unwrap()
        })
    });
    g.bench_function("reset", |b| b.iter(|| env.reset(black_box(Some(3))).unwrap()));
    g.bench_function("model_reset", |b| b.iter(|| m.reset(black_box(3), 0).unwrap()));
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/extensa_hold.toml");
    g.bench_function("scenario_load_and_model_build", |b| b.iter(|| Model::new(Scenario::from_file(black_box(&path)).unwrap()).unwrap()));
    // One physics substep: the rig with a control period of one 0.5 ms substep, advanced
    // without building the observation (action applied, one Heun substep of gas and arm, sensors;
    // the reference integrator, whose substep this is).
    let sub = Model::new(
        Scenario::load(
            Some(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/extensa.toml")),
            &[parse_override("sim.control_period_s=0.0005").unwrap(), parse_override("sim.mechanics=\"heun\"").unwrap()],
        )
        .unwrap(),
    )
    .unwrap();
    let mut st = sub.reset(0, 0).unwrap();
    for _ in 0..6000 {
        advance(&sub, &mut st, &Action::Pressure(&action)).unwrap();
    }
    g.bench_function("substep_0_5ms", |b| b.iter(|| advance(&sub, black_box(&mut st), &Action::Pressure(black_box(&action))).unwrap()));
    g.finish();

    // The BHA on the same machinery: 9 proportional valves, 3 segments × 3 chambers, 1 ms substep.
    let bm = model("bha_reach.toml");
    let mut benv = Env::new(bm, 0).unwrap();
    benv.reset(Some(1)).unwrap();
    let baction = [40.0, 20.0, 0.0, 50.0, 0.0, 30.0, 0.0, 60.0, 60.0];
    let mut bobs = vec![0.0f32; benv.observation_space().len()];
    c.bench_function("bha/env_step_10ms", |b| {
        b.iter(|| {
            if benv.snap.task.steps + 1 >= benv.episode_steps() {
                benv.reset(None).unwrap();
            }
            benv.step_into(black_box(&baction), &mut bobs, &mut info).unwrap()
        })
    });

    let mut g = c.benchmark_group("extensa_batch");
    for &n in &[1usize, 16, 256, 1024, 4096] {
        for &threads in &[1usize, 2] {
            let mut batch = BatchEnv::new(m.clone(), n, Some(threads)).unwrap();
            let mut obs = vec![0.0f32; n * batch.obs_len()];
            let mut infos = vec![Info::default(); n];
            batch.reset(Some(0), None, &mut obs, &mut infos).unwrap();
            let actions: Vec<f64> = (0..n).flat_map(|_| action).collect();
            let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
            g.throughput(Throughput::Elements(n as u64));
            g.bench_with_input(BenchmarkId::new(format!("step_{threads}thr"), n), &n, |b, _| {
                b.iter(|| batch.step(black_box(&actions), &mut obs, &mut r, &mut te, &mut tr, &mut infos).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
