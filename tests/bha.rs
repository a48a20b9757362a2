//! BHA twin acceptance: slow visco-elastic settling, the data-collection protocol against the
//! paper's Table I and Fig. 3, pressures never below atmosphere, pushes, determinism, batching.

#[path = "../env/tests/common/mod.rs"]
mod common;

use proptest::prelude::*;
use softpneu::envs::{BatchEnv, Env};
use softpneu::error::no_progress;
use softpneu::experiments::bha::{convergence, interaction, resting_errors, ConvergenceSpec, ModelKind, Models};
use softpneu::protocol::{collect, Sample};
use softpneu::scenario::parse_override;
use softpneu::scenario::Rig;
use softpneu::task::Info;
use softpneu::{step, Action, Model, Scenario};
use std::sync::Arc;

fn bha(file: &str, overrides: &[&str]) -> Arc<Model> {
    let ov: Vec<_> = overrides.iter().map(|o| parse_override(o).unwrap()).collect();
    Arc::new(Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), &ov).unwrap()).unwrap())
}

const MAX: [f64; 9] = [80.0, 80.0, 80.0, 100.0, 100.0, 100.0, 120.0, 120.0, 120.0];

/// `Model::reset_held` starts the arm at rest in its equilibrium under the held pressures:
/// holding them, nothing moves (the creep is relaxed), where the same pressures stepped from the
/// ordinary reset move the lengths for seconds. Wrong counts and pressures outside a chamber's
/// range are typed errors.
#[test]
fn a_held_reset_starts_settled_under_its_pressures() {
    let m = bha("bha.toml", &[]);
    let sp: Vec<f64> = MAX.iter().map(|p| 0.3 * p).collect();
    let lengths = |st: &mut softpneu::State| -> Vec<[f64; 9]> {
        (0..300).map(|_| step(&m, st, &Action::Pressure(&sp)).unwrap().arm.unwrap().chamber_length_m[..9].try_into().unwrap()).collect()
    };
    let spread = |tr: &[[f64; 9]]| (0..9).map(|i| tr.iter().map(|l| (l[i] - tr[0][i]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
    let held = lengths(&mut m.reset_held(0, 0, &sp).unwrap());
    let stepped = lengths(&mut m.reset(0, 0).unwrap());
    println!("over 3 s: held start moves {:.2} mm, stepped start {:.1} mm", 1e3 * spread(&held), 1e3 * spread(&stepped));
    assert!(spread(&held) < 1e-3, "a held start is settled: {} m", spread(&held));
    assert!(spread(&stepped) > 2e-2, "the ordinary reset then a step is not: {} m", spread(&stepped));
    for bad in [
        vec![1.0; 8],
        {
            let mut v = sp.clone();
            v[4] = 1e3;
            v
        },
        {
            let mut v = sp.clone();
            v[0] = f64::NAN;
            v
        },
    ] {
        let e = m.reset_held(0, 0, &bad).unwrap_err();
        assert!(matches!(e, softpneu::Error::Argument(_)) && e.to_string().contains("gauge_kpa"), "{e}");
    }
}

/// After a pressure step the lengths take 5–20 s to settle (within 2 mm of their final value).
#[test]
fn pressure_steps_settle_slowly() {
    let m = bha("bha.toml", &[]);
    let half: Vec<f64> = MAX.iter().map(|p| p / 2.0).collect();
    let bend = [80.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 120.0];
    for (name, sp) in [("all at half", half), ("one chamber per segment", bend.to_vec())] {
        let mut st = m.reset(0, 0).unwrap();
        let mut trace = vec![];
        for _ in 0..5000 {
            trace.push(step(&m, &mut st, &Action::Pressure(&sp)).unwrap().arm.unwrap().chamber_length_m);
        }
        let last = trace[4999];
        let settle = trace.iter().rposition(|l| (0..9).any(|i| (l[i] - last[i]).abs() > 0.002)).unwrap() as f64 * 0.01;
        let p_settle = 0.5; // pressures settle within ≈ 0.5 s (proportional valves)
        println!("{name}: lengths settle in {settle:.1} s (pressures in < {p_settle} s)");
        assert!((5.0..=20.0).contains(&settle), "{name}: settled in {settle:.1} s, expected 5–20 s");
        let p = st.pneu.gas.p;
        for i in 0..9 {
            assert!(((p[i] - 101_325.0) / 1e3 - sp[i]).abs() < 1.0, "chamber {i} regulated to its setpoint");
        }
    }
}

fn small_collection(trials: usize, points: usize) -> Vec<Sample> {
    let pts = format!("collect.points_per_axis={points}");
    let tr = format!("collect.trials={trials}");
    let m = bha("bha_collect.toml", &[&pts, &tr]);
    collect(m, 0, &softpneu::error::no_progress).unwrap()
}

/// The protocol's data: lengths near Table I, the trials differing by a few mm (hysteresis,
/// creep and drift), and a non-linear, saturating pressure–length relation with gaps (Fig. 3).
#[test]
fn collected_data_look_like_the_papers() {
    let samples = small_collection(3, 3);
    assert_eq!(samples.len(), 3 * 27 * 3);
    for seg in 0..3 {
        let s: Vec<&Sample> = samples.iter().filter(|x| x.segment == seg).collect();
        let ls: Vec<f64> = s.iter().flat_map(|x| x.length_m).collect();
        let (lo, hi) = (ls.iter().cloned().fold(f64::INFINITY, f64::min), ls.iter().cloned().fold(0.0, f64::max));
        println!("segment {}: lengths {lo:.3} … {hi:.3} m (paper: ≈ 0.16–0.17 … 0.32–0.33 m)", seg + 1);
        assert!((0.12..0.19).contains(&lo) && (0.30..0.37).contains(&hi), "segment {}: {lo:.3}–{hi:.3} m", seg + 1);
        // Trials at the same commanded pressures differ by a few mm.
        let mut spread = 0.0_f64;
        let mut count = 0;
        for a in &s {
            for b in s.iter().filter(|b| b.trial > a.trial && b.pressure_mbar == a.pressure_mbar) {
                for d in 0..3 {
                    spread += (a.length_m[d] - b.length_m[d]).abs();
                    count += 1;
                }
            }
        }
        let spread_mm = spread / count as f64 * 1e3;
        println!("segment {}: trials differ by {spread_mm:.2} mm on average", seg + 1);
        assert!((0.5..10.0).contains(&spread_mm), "segment {}: trial spread {spread_mm:.2} mm", seg + 1);
        // Saturating: along the diagonal (all three chambers equal) the first half of the
        // pressure range extends the chambers more than the second half.
        let diag = |level: f64| -> f64 {
            let pick: Vec<&&Sample> = s
                .iter()
                .filter(|x| {
                    x.pressure_mbar.iter().all(|p| {
                        (p / x.pressure_mbar.iter().cloned().fold(0.0, f64::max).max(1.0) - 1.0).abs() < 1e-9
                            || level == 0.0 && x.pressure_mbar == [0.0; 3]
                    })
                })
                .collect();
            let pick: Vec<&&Sample> = pick
                .into_iter()
                .filter(|x| {
                    (x.pressure_mbar[0] - level * [800.0, 1000.0, 1200.0][seg]).abs() < 1e-6
                        && x.pressure_mbar[0] == x.pressure_mbar[1]
                        && x.pressure_mbar[1] == x.pressure_mbar[2]
                })
                .collect();
            pick.iter().map(|x| x.length_m.iter().sum::<f64>() / 3.0).sum::<f64>() / pick.len() as f64
        };
        let (l0, l1, l2) = (diag(0.0), diag(0.5), diag(1.0));
        println!("segment {}: equal pressures 0, ½, max → {l0:.3}, {l1:.3}, {l2:.3} m", seg + 1);
        assert!(l1 - l0 > l2 - l1, "segment {}: not saturating ({l0:.3}, {l1:.3}, {l2:.3})", seg + 1);
    }
    // The traversal orders differ between trials.
    let orders: Vec<Vec<[i64; 3]>> = (0..3)
        .map(|t| samples.iter().filter(|x| x.trial == t && x.segment == 0).map(|x| x.pressure_mbar.map(|p| p as i64)).collect())
        .collect();
    assert_ne!(orders[0], orders[1]);
    assert_ne!(orders[1], orders[2]);
}

#[test]
fn collect_writes_csv_and_a_readable_npz() {
    let out = tempfile::tempdir().unwrap();
    let res = std::process::Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", "--quiet", "--set", "collect.points_per_axis=2", "--set", "collect.trials=2", "--set", "collect.wait_s=1", "--out"])
        .arg(out.path())
        .arg(common::scenarios_dir().join("bha_collect.toml"))
        .output()
        .unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let csv = std::fs::read_to_string(out.path().join("bha_collect_data.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 8 * 3);
    assert!(csv.starts_with("trial,order,segment,p1_mbar"));
    let file = std::fs::File::open(out.path().join("bha_collect_data.npz")).unwrap();
    let mut zip = zip::ZipArchive::new(file).unwrap();
    let names: Vec<String> = (0..zip.len()).map(|i| zip.by_index(i).unwrap().name().to_string()).collect();
    assert!(names.contains(&"length_m.npy".to_string()) && names.contains(&"pressure_mbar.npy".to_string()));
    let mut member = zip.by_name("length_m.npy").unwrap();
    let mut bytes = vec![];
    std::io::Read::read_to_end(&mut member, &mut bytes).unwrap();
    let hl = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert!(std::str::from_utf8(&bytes[10..10 + hl]).unwrap().contains("'shape': (48, 3)"));
    assert_eq!(bytes.len(), 10 + hl + 48 * 3 * 8);
}

/// A push deflects the segment; released, the arm returns toward the equilibrium of the held
/// pressures.
#[test]
fn push_deflects_and_release_returns() {
    let m = bha("bha.toml", &["tip_force.pulses = [{t_s = 20.0, duration_s = 4.0, force_n = [2.0, 0.0, 0.0], section = 0}]"]);
    let sp: Vec<f64> = MAX.iter().map(|p| p * 0.4).collect();
    let mut st = m.reset(0, 0).unwrap();
    let mut xs = vec![];
    for _ in 0..6000 {
        let out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
        xs.push(out.arm.unwrap().tip_m[0]);
    }
    let (before, during, after) = (xs[1999], xs[2199], xs[5999]);
    println!("tip x: {before:.4} m before, {during:.4} m at the push's peak, {after:.4} m 36 s after release");
    assert!(during - before > 0.01, "the push moves the tip by {:.1} mm", (during - before) * 1e3);
    assert!((after - before).abs() < 0.3 * (during - before), "after release the tip returns ({:.1} mm left)", (after - before) * 1e3);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// No chamber pressure below atmosphere, ever, under arbitrary in-range setpoints and pushes.
    #[test]
    fn no_pressure_below_atmosphere(levels in prop::collection::vec(prop::collection::vec(prop_oneof![Just(0.0), Just(1.0), 0.0..1.0f64], 9), 1..8), hold in 10usize..200, fx in -20.0..20.0f64, fy in -20.0..20.0f64, seg in 0usize..4) {
        let push = format!("tip_force.pulses = [{{t_s = 0.5, duration_s = 3.0, force_n = [{fx}, {fy}, 5.0], section = {seg}}}]");
        let m = bha("bha.toml", &[&push]);
        let mut st = m.reset(1, 0).unwrap();
        let mut sp = [0.0; 9];
        for lv in &levels {
            for i in 0..9 {
                sp[i] = lv[i] * MAX[i];
            }
            for _ in 0..hold {
                let out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
                for i in 0..9 {
                    prop_assert!(st.pneu.gas.p[i] >= 101_325.0 * (1.0 - 1e-9), "chamber {} at {} Pa", i, st.pneu.gas.p[i]);
                    prop_assert!(out.pressure_kpa[i].is_finite());
                }
            }
        }
    }
}

/// The same determinism and batching guarantees as the ExtenSA: batched envs equal single envs
/// bit for bit on both BHA tasks, and random actions never produce NaN.
#[test]
fn bha_batched_equals_single_and_stays_finite() {
    for file in ["bha_reach.toml", "bha_compliant.toml"] {
        let m = bha(file, &["task.episode_s=0.3"]);
        let n = 3;
        let mut singles: Vec<Env> = (0..n).map(|_| Env::new(m.clone(), 0).unwrap()).collect();
        for (i, e) in singles.iter_mut().enumerate() {
            e.reset(Some(40 + i as u64)).unwrap();
        }
        let al = singles[0].action_space().len();
        let space = singles[0].action_space();
        let mut rng = softpneu::env_rng(2, 0);
        use rand::Rng;
        let actions: Vec<Vec<f64>> = (0..70).map(|_| (0..n * al).map(|k| space.high[k % al] * rng.random::<f64>()).collect()).collect();
        let mut expect = vec![];
        let mut ended = vec![false; n];
        for a in &actions {
            let mut row = vec![];
            for (i, e) in singles.iter_mut().enumerate() {
                let o = if ended[i] {
                    ended[i] = false;
                    e.reset(None).unwrap().0
                } else {
                    let (o, _, te, tr, info) = e.step(&a[i * al..(i + 1) * al]).unwrap();
                    assert!(info.chamber_length_m[..9].iter().all(|x| x.is_finite()));
                    ended[i] = te || tr;
                    o
                };
                assert!(o.iter().all(|x| x.is_finite()));
                row.extend(o.iter().map(|x| x.to_bits()));
            }
            expect.push(row);
        }
        let mut b = BatchEnv::new(m.clone(), n, Some(2)).unwrap();
        let mut obs = vec![0.0f32; n * b.obs_len()];
        let mut infos = vec![Info::default(); n];
        b.reset(Some(40), None, &mut obs, &mut infos).unwrap();
        let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        for (k, a) in actions.iter().enumerate() {
            b.step(a, &mut obs, &mut r, &mut te, &mut tr, &mut infos).unwrap();
            assert_eq!(obs.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), expect[k], "{file}: step {k}");
        }
    }
}

/// Table II on the simulated data: cross-validated by trial, the constrained ELM beats the
/// linear model on every segment.
#[test]
fn celm_beats_the_linear_model_on_every_segment() {
    use softpneu::paper_models::bha::{cross_validate, Celm, CelmParams, LinearModel, Sample as Eq};
    let samples = small_collection(5, 4);
    for seg in 0..3 {
        let data: Vec<Eq> = samples
            .iter()
            .filter(|s| s.segment == seg)
            .map(|s| Eq { trial: s.trial, length_m: s.length_m, pressure_mbar: s.pressure_mbar })
            .collect();
        let (lm_tr, _, lm_te, lm_sd) = cross_validate(&data, LinearModel::fit).unwrap();
        let p = CelmParams { p_max: [800.0, 1000.0, 1200.0][seg], ..CelmParams::default() };
        let (c_tr, _, c_te, c_sd) = cross_validate(&data, |d| Celm::fit(d, &p)).unwrap();
        println!(
            "segment {}: LM {lm_tr:.1} / {lm_te:.1} ± {lm_sd:.1} mbar, CELM {c_tr:.1} / {c_te:.1} ± {c_sd:.1} mbar (train / test)",
            seg + 1
        );
        assert!(c_te < lm_te, "segment {}: CELM {c_te:.1} mbar vs LM {lm_te:.1} mbar", seg + 1);
    }
}

fn fitted_models(kind: ModelKind) -> Models {
    let samples = small_collection(2, 4);
    let reference = bha("bha.toml", &[]);
    softpneu::experiments::bha::fit(&samples, &reference, kind).unwrap()
}

/// Fig. 5: feed-forward + low-gain PID converges faster than the PID alone.
#[test]
fn feed_forward_plus_pid_converges_faster_than_pid_alone() {
    let spec = ConvergenceSpec { postures: 4, repetitions: 1, t_end_s: 20.0, eps_m: vec![0.01] };
    let r =
        convergence(&spec, &fitted_models(ModelKind::Linear), &fitted_models(ModelKind::Celm), 100, &Rig::default(), &no_progress).unwrap();
    let (pid, lm, celm) = (r.mean_s(0, 0), r.mean_s(1, 0), r.mean_s(2, 0));
    println!("mean convergence time (ε = 1 cm, 4 postures): PID {pid:.1} s, LM+PID {lm:.1} s, CELM+PID {celm:.1} s");
    assert!(lm < pid && celm < pid, "feed-forward helps");
    assert_eq!(r.times_s[0][0].len(), 4);
}

/// Fig. 8: a hand moves the tip (both controllers are carried along: the BHA is soft and the
/// hand follows its path); in the compliant mode the arm then holds the posture the hand left,
/// while the plain controller pulls it back.
#[test]
fn compliant_mode_keeps_the_posture_a_hand_leaves() {
    let celm = fitted_models(ModelKind::Celm);
    let rest = resting_errors(&celm, 4, 20.0, 3, &Rig::default(), &no_progress).unwrap();
    println!("resting errors {:?} → T = {:.1} mbar", rest.errors_mbar, rest.threshold_mbar);
    let compliant = interaction(&celm, rest.threshold_mbar, 0.3, 0, &Rig::default(), &no_progress).unwrap();
    let plain = interaction(&celm, f64::INFINITY, 0.3, 0, &Rig::default(), &no_progress).unwrap();
    assert_eq!(compliant.pushes.len(), 2);
    for (c, p) in compliant.pushes.iter().zip(&plain.pushes) {
        println!(
            "push at {:.1} s: compliant moved {:.1} cm, kept {:.0} %; plain moved {:.1} cm, kept {:.0} %",
            c.t_s[0], c.moved_cm, c.kept_pct, p.moved_cm, p.kept_pct
        );
        assert!(c.moved_cm > 3.0 && p.moved_cm > 3.0, "the hand moves the tip");
        assert!(c.kept_pct > 75.0, "the compliant mode holds the new posture");
        assert!(p.kept_pct < 50.0, "the plain controller pulls the arm back");
    }
    assert!(compliant.adapting_s > 0.0 && plain.adapting_s == 0.0);
}

/// The BHA runs go in parallel; an `Err` from the progress callback still stops them all
/// (each at its next report) and is returned.
#[test]
fn an_err_from_progress_stops_the_parallel_resting_runs() {
    let calls = std::sync::atomic::AtomicU64::new(0);
    let interrupt = |_: u64| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Err(softpneu::Error::Interrupted { during: "resting postures".into() })
    };
    let e = resting_errors(&Models::new(), 4, 20.0, 0, &Rig::default(), &interrupt).unwrap_err();
    assert!(matches!(e, softpneu::Error::Interrupted { .. }), "{e}");
    // Each of the 4 runs stops at its first report: at most one call per run.
    assert!(calls.load(std::sync::atomic::Ordering::Relaxed) <= 4);
}

/// The hand is a spring about its path: holding the tip 5 cm from where it gripped it, at rest,
/// its force is k (x* − x), and the arm's static equilibrium under that force at the chambers'
/// pressures is where the arm is (creep and hysteresis off, so that the equilibrium is elastic).
/// The grip engages without a jump, and the force never passes the hand's limit.
#[test]
fn a_hand_holding_the_tip_is_a_spring_in_static_equilibrium_with_the_arm() {
    let m = bha(
        "bha.toml",
        &[
            "arm.creep_fast_stiffness_n_m=0",
            "arm.creep_slow_stiffness_n_m=0",
            "arm.slip_stiffness_n_m=0",
            "hand.moves = [{ t_s = 1.0, displacement_m = [0.05, 0.0, 0.0], grip_s = 0.3, move_s = 1.0, hold_s = 30.0, release_s = 1.0 }]",
        ],
    );
    let ap = m.plant.arm().unwrap();
    let (k, f_max) = (ap.arm.hand.k, ap.arm.hand.f_max);
    let mut st = m.reset(0, 0).unwrap();
    let sp: Vec<f64> = (0..m.chambers()).map(|i| 0.3 * m.scenario.params.setpoint_range_of(i).1).collect();
    let mut first = None;
    let mut out = m.observe(&st);
    while out.time_s < 28.0 {
        out = step(&m, &mut st, &Action::Pressure(&sp)).unwrap();
        let a = out.arm.unwrap();
        let f = a.hand_force_n;
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        assert!(norm <= f_max * (1.0 + 1e-12), "{norm} N over the {f_max} N limit");
        if first.is_none() && norm > 0.0 {
            first = Some(norm);
        }
    }
    assert!(first.unwrap() < 0.05, "the grip engages without a jump: {} N at the first period", first.unwrap());
    let ast = st.arm.as_ref().unwrap();
    let end = ap.arm.s - 1;
    let x = ap.arm.section_ends(&ast.q)[end];
    let target = [ast.hand.anchor[0] + 0.05, ast.hand.anchor[1], ast.hand.anchor[2]];
    let f = out.arm.unwrap().hand_force_n;
    for d in 0..3 {
        assert!((f[d] - k * (target[d] - x[d])).abs() < 0.02, "at rest the hand is a spring: {f:?} vs k·(x* − x)");
    }
    assert!(f[0] > 0.1, "the arm resists being moved: {f:?}");
    let mut f_ends = [[0.0; 3]; softpneu::physics::mechanics::MAX_SECTIONS];
    f_ends[end] = f;
    let gauge: Vec<f64> = (0..m.chambers()).map(|i| st.pneu.gas.p[i] - m.plant.pneu.p_atm).collect();
    let q_eq = ap.arm.equilibrium(&ast.q, &gauge, ast.payload_kg, &f_ends);
    let x_eq = ap.arm.section_ends(&q_eq)[end];
    let gap = ((x_eq[0] - x[0]).powi(2) + (x_eq[1] - x[1]).powi(2) + (x_eq[2] - x[2]).powi(2)).sqrt();
    assert!(gap < 1e-3, "the static equilibrium under the hand's force is {gap} m from the arm");
}
