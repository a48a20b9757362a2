//! Criterion benches of the pneumatic layer: one control step (10 ms, 20 substeps of 0.5 ms)
//! of the six-chamber bench, scenario loading, reset, and one step of a 16-segment line with
//! every element laminar and with every element turbulent (the roofline in benchmarks/README.md).

// criterion_group! generates a public function without a doc comment.
#![allow(missing_docs)]
use criterion::{criterion_group, criterion_main, Criterion};
use softpneu::physics::pneumatics::tube::{Line, LineState, TubeModel, TubeParams, RE_LAMINAR, RE_TURBULENT};
use softpneu::{step, Action, Model, Scenario};
use std::hint::black_box;
use std::path::Path;

fn scenario_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(name)
}

fn bench(c: &mut Criterion) {
    let model = Model::new(Scenario::from_file(scenario_path("pneumatic_bench.toml")).unwrap()).unwrap();
    let mut state = model.reset(0, 0).unwrap();
    let setpoints = [50.0, 120.0, -40.0, 190.0, 0.0, -80.0];
    // Warm into a regulating regime so the bench measures holding, not the first rise only.
    for _ in 0..100 {
        step(&model, &mut state, &Action::Pressure(&setpoints)).unwrap();
    }
    let mut g = c.benchmark_group("pneumatic_bench");
    g.bench_function("control_step_10ms_pressure_mode", |b| {
        b.iter(|| step(&model, black_box(&mut state), black_box(&Action::Pressure(&setpoints))).unwrap())
    });
    let vmodel = Model::new(
        Scenario::load(
            Some(&scenario_path("pneumatic_bench.toml")),
            &[softpneu::scenario::parse_override("controller.action_mode=valve").unwrap()],
        )
        .unwrap(),
    )
    .unwrap();
    let mut vstate = vmodel.reset(0, 0).unwrap();
    let duties = [0.5, 0.0, 0.0, 0.4, 0.7, 0.0, 0.2, 0.2, 1.0, 0.0, 0.0, 0.9];
    g.bench_function("control_step_10ms_valve_mode", |b| {
        b.iter(|| step(&vmodel, black_box(&mut vstate), black_box(&Action::Valve(&duties))).unwrap())
    });
    g.bench_function("scenario_load_with_include", |b| {
        b.iter(|| Scenario::from_file(black_box(scenario_path("pneumatic_demo.toml"))).unwrap())
    });
    g.bench_function("reset", |b| b.iter(|| model.reset(black_box(7), 0).unwrap()));
    g.finish();

    // One line step as the substep runs it (the widest instruction set here), under a steady
    // inflow: 1e-5 kg/s (Re ≈ 180 in the 4 mm bore) and 8e-4 kg/s (Re ≈ 14 000).
    let tube = TubeParams { model: TubeModel::Segmented, ..TubeParams::default() };
    let line = Line::new(&tube, 293.15);
    let dt = line.max_dt_s();
    let mut g = c.benchmark_group("line");
    for (name, q0) in [("advance_16_laminar", 1e-5), ("advance_16_turbulent", 8e-4)] {
        let mut s = LineState::at_rest(line.n, 150e3);
        for _ in 0..20_000 {
            line.advance_detected(&mut s, q0, 0.0, 150e3, dt);
        }
        let re = line.reynolds(s.q[0]);
        assert!(if q0 < 1e-4 { re < RE_LAMINAR } else { re > RE_TURBULENT }, "{name}: Re = {re}");
        g.bench_function(name, |b| b.iter(|| line.advance_detected(black_box(&mut s), q0, 0.0, 150e3, dt)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
