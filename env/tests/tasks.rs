//! The ExtenSA tasks: references, rewards, action validation and episode bookkeeping.

mod common;

use softpneu::envs::Env;
use softpneu::error::{ActionError, ScenarioError, StateError};
use softpneu::paper_models::extensa::FeedForward;
use softpneu::scenario::parse_override;
use softpneu::task::TaskKind;
use softpneu::{Error, Model, Scenario};
use std::sync::Arc;

fn env(file: &str, overrides: &[&str]) -> Env {
    let ov: Vec<_> = overrides.iter().map(|o| parse_override(o).unwrap()).collect();
    let m = Model::new(Scenario::load(Some(&common::scenarios_dir().join(file)), &ov).unwrap()).unwrap();
    Env::new(Arc::new(m), 0).unwrap()
}

#[test]
fn reach_targets_are_drawn_per_episode_inside_the_workspace() {
    let mut e = env("extensa_reach.toml", &[]);
    let ff = FeedForward::for_scenario(&e.model().scenario.params);
    let mut targets = vec![];
    e.reset(Some(4)).unwrap();
    for _ in 0..30 {
        let (_, info) = e.reset(None).unwrap();
        assert!(info.target_alpha_deg <= 60.0 + 1e-9 && (0.28..=0.45).contains(&info.target_length_m));
        assert!(!ff.saturated(info.target_alpha_deg.to_radians(), info.target_beta_deg.to_radians(), info.target_length_m));
        targets.push((info.target_alpha_deg, info.target_beta_deg));
    }
    targets.sort_by(|a, b| a.partial_cmp(b).unwrap());
    targets.dedup();
    assert_eq!(targets.len(), 30, "each episode draws a new target");
    // Reseeding replays the same sequence of targets.
    let (_, first) = e.reset(Some(4)).unwrap();
    let (_, again) = env("extensa_reach.toml", &[]).reset(Some(4)).unwrap();
    assert_eq!(first, again);
}

#[test]
fn feed_forward_on_reach_improves_the_reward_and_terms_add_up() {
    let mut e = env("extensa_reach.toml", &["task.air_weight_per_g=0.1"]);
    let ff = FeedForward::for_scenario(&e.model().scenario.params);
    let (_, info) = e.reset(Some(8)).unwrap();
    let mut sp = [0.0; 6];
    ff.setpoints(info.target_alpha_deg.to_radians(), info.target_beta_deg.to_radians(), info.target_length_m, &mut sp);
    let (_, r0, _, _, i0) = e.step(&sp).unwrap();
    let mut last = (r0, i0);
    let mut truncated = false;
    while !truncated {
        let (_, r, term, trunc, info) = e.step(&sp).unwrap();
        assert!(!term);
        truncated = trunc;
        assert!((r - (info.reward_angle + info.reward_length + info.reward_air + info.reward_estimate)).abs() < 1e-12);
        last = (r, info);
    }
    assert_eq!(e.snap.task.steps, e.episode_steps());
    assert!(last.0 > r0, "the reward improves as the arm reaches ({r0:.3} → {:.3})", last.0);
    assert!(last.1.reward_angle.abs() < 0.15, "feed-forward lands within ≈ 8° of the target ({:.3} rad)", last.1.reward_angle);
}

#[test]
fn estimate_action_carries_the_mass_and_is_rewarded_on_its_error() {
    let mut e = env("extensa_estimate.toml", &["payload.mass_kg=0.7", "payload.events=[]"]);
    assert_eq!(e.task().kind, TaskKind::Estimate);
    let space = e.action_space();
    assert_eq!(space.len(), 7);
    assert_eq!(space.names[6], "mass_estimate");
    e.reset(Some(1)).unwrap();
    let mut a = vec![0.0; 7];
    a[6] = 0.5;
    let (_, _, _, _, info) = e.step(&a).unwrap();
    assert!((info.reward_estimate - -(0.5_f64 - 0.7).abs()).abs() < 1e-12);
    assert_eq!(info.mass_estimate_kg, 0.5);
    a[6] = 9.0;
    assert!(matches!(e.step(&a), Err(Error::Action(ActionError::OutOfRange { index: 6, .. }))));
}

#[test]
fn track_reference_follows_the_sinusoid() {
    let mut e = env("extensa_track.toml", &[]);
    e.reset(Some(0)).unwrap();
    let quarter = (5.0 / 0.01) as usize;
    let mut info = None;
    for _ in 0..quarter {
        info = Some(e.step(&[0.0; 6]).unwrap().4);
    }
    let i = info.unwrap();
    assert!((i.target_alpha_deg - 60.0).abs() < 1e-6, "α* at a quarter period: {}", i.target_alpha_deg);
}

#[test]
fn invalid_actions_change_nothing_and_name_the_problem() {
    let mut e = env("extensa_hold.toml", &[]);
    assert!(matches!(e.step(&[0.0; 6]), Err(Error::State(StateError::NotReset))), "step before reset");
    e.reset(Some(2)).unwrap();
    e.step(&[10.0; 6]).unwrap();
    let before = serde_json::to_string(&e.snap).unwrap();
    let cases: Vec<(Vec<f64>, &str)> = vec![
        (vec![0.0; 5], "shape"),
        (vec![0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0], "nan"),
        (vec![0.0, 0.0, 0.0, f64::INFINITY, 0.0, 0.0], "inf"),
        (vec![0.0, 0.0, 0.0, 0.0, 250.0, 0.0], "range"),
    ];
    for (a, what) in cases {
        let err = e.step(&a).unwrap_err();
        match (what, &err) {
            ("shape", Error::Action(ActionError::Shape { expected: 6, got: 5, .. })) => {}
            ("nan" | "inf", Error::Action(ActionError::NotFinite { index, name, .. })) => {
                assert!(*index >= 2 && name.starts_with("pressure_setpoint_"))
            }
            ("range", Error::Action(ActionError::OutOfRange { index: 4, max, .. })) => assert_eq!(*max, 200.0),
            _ => panic!("{what}: {err}"),
        }
        assert_eq!(serde_json::to_string(&e.snap).unwrap(), before, "{what}: the state is untouched");
    }
    e.step(&[10.0; 6]).unwrap();
}

#[test]
fn a_task_on_the_bench_is_refused() {
    let m = Model::new(Scenario::load(None, &[parse_override("task.kind=reach").unwrap()]).unwrap()).unwrap();
    assert!(matches!(Env::new(Arc::new(m), 0), Err(Error::Scenario(ScenarioError::Inconsistent { .. }))));
}

#[test]
fn reset_options_override_target_and_payload() {
    use softpneu::task::{Info, ResetOptions};
    let mut e = env("extensa_reach.toml", &[]);
    let mut obs = vec![0.0f32; e.observation_space().len()];
    let mut info = Info::default();
    let opts = ResetOptions { target: Some((0.5, 1.0, 0.33)), payload_kg: Some(0.7), ..Default::default() };
    e.reset_with(Some(3), &opts, &mut obs, &mut info).unwrap();
    assert!((info.target_alpha_deg - 0.5f64.to_degrees()).abs() < 1e-9 && info.target_length_m == 0.33);
    assert_eq!(info.payload_kg, 0.7);
    assert!((info.tip_force_n - 0.7 * 9.80665).abs() < 0.01, "the arm starts at rest under the payload");
    let bad = ResetOptions { payload_kg: Some(-1.0), ..Default::default() };
    let before = serde_json::to_string(&e.snap).unwrap();
    assert!(matches!(
        e.reset_with(None, &bad, &mut obs, &mut info),
        Err(Error::Argument(softpneu::error::ArgumentError::OutOfRange { .. }))
    ));
    assert_eq!(serde_json::to_string(&e.snap).unwrap(), before, "a refused reset changes nothing");
}

/// Reach targets that cannot be reached were drawn when the Reach range lay outside the arm's
/// workspace (e.g. `reach_length_min_m` near the top of its range), though the docs promise
/// reachable targets: such a range is refused at construction, naming the Reach fields, and the
/// default range keeps well above the 10 % of reachable draws the check asks for.
#[test]
fn reach_ranges_without_reachable_targets_are_refused() {
    let ov = |s: &str| softpneu::scenario::parse_override(s).unwrap();
    let m =
        Model::new(Scenario::builtin("extensa_reach", &[ov("task.reach_length_min_m=1.9"), ov("task.reach_length_max_m=2.0")]).unwrap())
            .unwrap();
    match Env::new(Arc::new(m), 0) {
        Err(Error::Scenario(ScenarioError::Inconsistent { fields, .. })) => {
            assert!(fields.contains(&"task.reach_length_min_m".to_string()), "{fields:?}")
        }
        other => panic!("expected an Inconsistent error naming the Reach range, got {:?}", other.err()),
    }
    let m = Model::new(Scenario::builtin("extensa_reach", &[]).unwrap()).unwrap();
    let t = &m.scenario.params.task;
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
    let reachable = (0..200).filter(|_| {
        let (a, b, l) = softpneu::task::extensa::draw_reach_target(&m, t, &mut rng);
        let mut p = [0.0; 6];
        softpneu::paper_models::extensa::PaperModel::new(&m.scenario.params.paper_model, 6).pressures(a, b, l, &mut p);
        let (lo, hi) = m.scenario.params.setpoint_range_kpa();
        p.iter().all(|&x| x / 1e3 >= lo + t.reach_margin_kpa && x / 1e3 <= hi - t.reach_margin_kpa)
    });
    assert_eq!(reachable.count(), 200, "every drawn target of the default range is reachable");
    assert!(softpneu::task::extensa::reach_range_has_targets(&m, t));
}

/// `task.observation = "normalized"`: every entry is (x − c)/h of the raw one, with (c, h) the
/// setpoint range, the bellows' hard limits and the Reach task's largest angle; the bounds map
/// the same way; the physics, rewards and infos are those of the raw env.
#[test]
fn normalized_observations_are_the_raw_ones_mapped_by_their_physical_ranges() {
    for (file, n_obs) in [("extensa_reach.toml", 12), ("bha_reach.toml", 27), ("extensa_estimate.toml", 12)] {
        let mut raw = env(file, &[]);
        let mut norm = env(file, &["task.observation=\"normalized\""]);
        let model = raw.model().clone();
        let p = &model.scenario.params;
        let (lmin, lmax) = (p.arm.min_length_m, p.arm.max_length_m);
        let a_max = p.task.reach_alpha_max_deg.to_radians();
        let (rs, ns) = (raw.observation_space(), norm.observation_space());
        assert_eq!((rs.len(), ns.len()), (n_obs, n_obs));
        assert_eq!(rs.names, ns.names);
        let affine = |name: &str| -> (f64, f64) {
            if let Some(k) = name.strip_prefix("pressure_") {
                let (lo, hi) = p.setpoint_range_of(k.parse().unwrap());
                (0.5 * (lo + hi), 0.5 * (hi - lo))
            } else if name.contains("length") {
                (0.5 * (lmin + lmax), 0.5 * (lmax - lmin))
            } else {
                (0.0, a_max)
            }
        };
        for i in 0..n_obs {
            let (c, h) = affine(&rs.names[i]);
            assert!(((rs.low[i] - c) / h - ns.low[i]).abs() < 1e-12 && ((rs.high[i] - c) / h - ns.high[i]).abs() < 1e-12);
            assert_eq!(ns.units[i], "1");
        }
        let (o_raw, i_raw) = raw.reset(Some(3)).unwrap();
        let (o_norm, i_norm) = norm.reset(Some(3)).unwrap();
        assert_eq!(i_raw, i_norm);
        let action: Vec<f64> = raw.action_space().low.iter().zip(&raw.action_space().high).map(|(l, h)| l + 0.7 * (h - l)).collect();
        let (mut a, mut b) = ((o_raw, 0.0, i_raw), (o_norm, 0.0, i_norm));
        for _ in 0..50 {
            for i in 0..n_obs {
                let (c, h) = affine(&rs.names[i]);
                let expect = ((a.0[i] as f64 - c) / h) as f32;
                assert!(
                    (expect - b.0[i]).abs() <= 2.0 * f32::EPSILON * expect.abs().max(1.0),
                    "{file} {}: {expect} vs {}",
                    rs.names[i],
                    b.0[i]
                );
            }
            assert_eq!((a.1, &a.2), (b.1, &b.2), "{file}: same rewards and infos");
            let (o, r, _, _, i) = raw.step(&action).unwrap();
            a = (o, r, i);
            let (o, r, _, _, i) = norm.step(&action).unwrap();
            b = (o, r, i);
        }
        // Typical values are of order one: pressures within the setpoint range, lengths between
        // the limits.
        assert!(b.0.iter().all(|x| x.abs() < 2.0), "{file}: {:?}", b.0);
    }
}

/// The built-in baselines read physical units: on a normalised env they see the observation
/// mapped back, and score as on the raw env (within float32 rounding of their inputs).
#[test]
fn baselines_score_the_same_on_normalized_observations() {
    use softpneu::error::no_progress;
    use softpneu::evaluate::{evaluate_baseline, metrics_for, EvalSpec};
    for (file, name) in [("extensa_reach.toml", "model-ff"), ("bha_reach.toml", "ff+pid-celm")] {
        let ret = |ov: &[&str]| {
            let e = env(file, &[&["task.episode_s=3"], ov].concat());
            let spec = EvalSpec { episodes: 3, seed: 5, num_envs: 3, num_threads: Some(1), ..EvalSpec::default() };
            let k = metrics_for(e.model()).iter().position(|m| m.name == "return").unwrap();
            let rec = evaluate_baseline(e.model(), name, &spec, &no_progress).unwrap();
            rec.iter().map(|r| r.metrics[k]).collect::<Vec<_>>()
        };
        let (r, n) = (ret(&[]), ret(&["task.observation=\"normalized\""]));
        for (x, y) in r.iter().zip(&n) {
            assert!((x - y).abs() <= 0.01 * x.abs().max(1.0), "{file} {name}: raw {r:?} vs normalized {n:?}");
        }
    }
}

#[test]
fn normalised_actions_step_as_their_physical_map_and_are_checked_once_in_their_units() {
    use softpneu::task::ActionUnits;
    let mut physical = env("extensa_reach.toml", &[]);
    let mut normalised = physical.clone();
    normalised.set_action_units(ActionUnits::Normalized);
    let space = physical.action_space();
    physical.reset(Some(2)).unwrap();
    normalised.reset(Some(2)).unwrap();
    for k in 0..20 {
        let a: Vec<f64> = (0..space.len()).map(|i| ((k * 7 + i * 3) % 11) as f64 / 5.0 - 1.0).collect();
        let mut mapped = vec![0.0; space.len()];
        space.to_physical(&a, ActionUnits::Normalized, &mut mapped).unwrap();
        assert_eq!(normalised.step(&a).unwrap(), physical.step(&mapped).unwrap(), "step {k}");
    }
    // In normalised units the bounds are [−1, 1], whatever the physical ones.
    let before = normalised.snap.clone();
    let err = normalised.step(&[0.0, 0.0, 1.5, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(err, Error::Action(ActionError::OutOfRange { index: 2, min: -1.0, max: 1.0, .. })), "{err}");
    assert_eq!(normalised.snap, before, "a refused action changes nothing");
    assert!(physical.step(&[0.0, 0.0, 1.5, 0.0, 0.0, 0.0]).is_ok(), "1.5 kPa is a valid setpoint");
}

#[test]
fn the_observation_layout_builds_the_space_block_by_block() {
    for (file, blocks) in [
        ("extensa_reach.toml", &["pose", "pressures", "target_pose"][..]),
        ("bha_reach.toml", &["lengths", "pressures", "target_lengths"][..]),
        ("pneumatic_demo.toml", &["pressures"][..]),
    ] {
        let e = env(file, &[]);
        let (layout, space) = (e.layout(), e.observation_space());
        let ranges = layout.named_ranges();
        assert_eq!(ranges.iter().map(|r| r.0).collect::<Vec<_>>(), blocks, "{file}");
        assert_eq!(ranges.last().unwrap().1.end, space.len(), "{file}: the blocks cover the space");
        for w in ranges.windows(2) {
            assert_eq!(w[0].1.end, w[1].1.start, "{file}: consecutive blocks");
        }
        let (p, n) = (layout.pressures(), e.model().chambers());
        let names: Vec<_> = (0..n).map(|i| format!("pressure_{i}")).collect();
        assert_eq!(space.names[p..p + n], names[..], "{file}");
    }
}
