//! The evaluation harness: the same seeds give every policy the same episodes, runs
//! are bit-identical whatever num_envs, the baselines rank as in the papers, and
//! `softpneu compare` writes its tables and figures.

#[path = "../env/tests/common/mod.rs"]
mod common;

use softpneu::envs::registry::EnvSpec;
use softpneu::error::no_progress;
use softpneu::evaluate::{self, EpisodeRecord, EvalSpec};
use softpneu::scenario::parse_override;
use softpneu::{Model, Scenario};
use std::process::Command;
use std::sync::Arc;

fn model(id: &str, overrides: &[&str]) -> Arc<Model> {
    let ov: Vec<_> = overrides.iter().map(|o| parse_override(o).unwrap()).collect();
    Arc::new(Model::new(Scenario::builtin(EnvSpec::get(id).unwrap().scenario, &ov).unwrap()).unwrap())
}

fn spec(episodes: usize, num_envs: usize) -> EvalSpec {
    EvalSpec { episodes, seed: 7, num_envs, ..EvalSpec::default() }
}

fn metric(model: &Model, records: &[EpisodeRecord], name: &str) -> Vec<f64> {
    let k = evaluate::metrics_for(model).iter().position(|d| d.name == name).unwrap();
    records.iter().map(|r| r.metrics[k]).collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn bits(records: &[EpisodeRecord]) -> Vec<Vec<u64>> {
    records.iter().map(|r| r.metrics.iter().map(|x| x.to_bits()).collect()).collect()
}

/// Every policy meets the same targets and payloads per episode (and the episodes differ from
/// each other, so the check is not vacuous); ΔE beats ΔA, which beats no estimate, as in the
/// ExtenSA paper's static-load experiment (≈ 20 % vs ≈ 60 %).
#[test]
fn same_seeds_give_every_policy_the_same_payloads_and_the_estimators_rank_as_in_the_paper() {
    let m = model("ExtenSA-Estimate-v1", &[]);
    let runs: Vec<Vec<EpisodeRecord>> = ["model-ff", "ff+delta-a", "ff+delta-e"]
        .iter()
        .map(|p| evaluate::evaluate_baseline(&m, p, &spec(4, 3), &no_progress).unwrap())
        .collect();
    for r in &runs[1..] {
        for (a, b) in r.iter().zip(&runs[0]) {
            assert_eq!((a.episode, a.seed), (b.episode, b.seed));
            assert_eq!(a.conditions, b.conditions, "episode {}", a.episode);
        }
    }
    let events: Vec<_> = runs[0].iter().map(|r| r.conditions.payload_events.clone()).collect();
    assert!(events.iter().all(|e| e.len() == 1 && e[0].1 > 0.0), "one payload hung per episode: {events:?}");
    assert!(events.windows(2).all(|w| w[0] != w[1]), "episodes draw their own payloads: {events:?}");
    let errors: Vec<f64> = runs.iter().map(|r| mean(&metric(&m, r, "load_error_pct"))).collect();
    println!("load error: no estimate {:.1} %, ΔA {:.1} %, ΔE {:.1} %", errors[0], errors[1], errors[2]);
    assert_eq!(errors[0], 100.0, "a zero estimate is 100 % wrong");
    assert!(errors[2] < errors[1] && errors[1] < errors[0], "ΔE < ΔA < none: {errors:?}");
    // Same feed-forward, so the tracking metrics agree exactly; only the estimate differs.
    assert_eq!(metric(&m, &runs[0], "rmse_alpha_deg"), metric(&m, &runs[2], "rmse_alpha_deg"));
}

/// Two runs, and runs with different num_envs (waves of 1, 2 and 5 envs, a partial last wave
/// included), give the same records bit for bit.
#[test]
fn records_are_bit_identical_across_runs_and_num_envs() {
    let m = model("ExtenSA-Reach-v1", &["task.episode_s=1.5"]);
    let base = evaluate::evaluate_baseline(&m, "model-ff", &spec(5, 2), &no_progress).unwrap();
    for n in [2, 5, 1] {
        let again = evaluate::evaluate_baseline(&m, "model-ff", &spec(5, n), &no_progress).unwrap();
        assert_eq!(bits(&again), bits(&base), "num_envs = {n}");
        assert_eq!(
            again.iter().map(|r| r.conditions.clone()).collect::<Vec<_>>(),
            base.iter().map(|r| r.conditions.clone()).collect::<Vec<_>>()
        );
    }
    let targets: Vec<_> = base.iter().map(|r| r.conditions.target.clone()).collect();
    assert!(targets.windows(2).all(|w| w[0] != w[1]), "each episode draws its own target");
    assert_eq!(base.iter().map(|r| r.seed).collect::<Vec<_>>(), vec![7, 8, 9, 10, 11]);
}

/// BHA: the same target lengths for every policy, feed-forward converges faster than the PID
/// alone (Fig. 5), and the compliant mode yields to the pushes that the plain controller resists
/// (Fig. 8), both policies meeting the same pushes.
#[test]
fn bha_baselines_meet_the_same_episodes_and_rank_as_in_the_paper() {
    let reach = model("BHA-Reach-v2", &[]);
    let pid = evaluate::evaluate_baseline(&reach, "pid", &spec(3, 3), &no_progress).unwrap();
    let celm = evaluate::evaluate_baseline(&reach, "ff+pid-celm", &spec(3, 2), &no_progress).unwrap();
    for (a, b) in pid.iter().zip(&celm) {
        assert_eq!(a.conditions.target, b.conditions.target);
        assert_eq!(a.conditions.target.len(), 9);
    }
    let (tp, tc) = (mean(&metric(&reach, &pid, "convergence_time_s")), mean(&metric(&reach, &celm, "convergence_time_s")));
    let (ep, ec) = (mean(&metric(&reach, &pid, "rmse_chamber_length_mm")), mean(&metric(&reach, &celm, "rmse_chamber_length_mm")));
    println!("BHA Reach: PID {tp:.1} s / {ep:.1} mm RMSE, CELM+PID {tc:.1} s / {ec:.1} mm");
    assert!(tc < tp && ec < ep, "feed-forward helps");

    // The compliant mode with a threshold below the errors the hand causes (the paper's own
    // 60 mbar) against the plain controller, on the same episodes: one hand move before 20 s.
    let comp = model("BHA-Compliant-v1", &["task.episode_s=20.0"]);
    let plain = evaluate::evaluate_baseline(&comp, "ff+pid-celm", &spec(2, 2), &no_progress).unwrap();
    let mut ev = evaluate::Evaluation::new(comp.clone(), spec(2, 2)).unwrap();
    let t_paper = softpneu::policy::bha::PAPER_THRESHOLD_MBAR;
    ev.run(
        &mut || {
            let celm = softpneu::policy::bha::bha_models(softpneu::policy::bha::ModelKind::Celm)?;
            Ok(Box::new(softpneu::policy::bha::BhaPolicy::compliant(celm, &comp, t_paper)?) as Box<dyn softpneu::policy::Policy>)
        },
        &no_progress,
    )
    .unwrap();
    let yielding = ev.into_records();
    for (a, b) in plain.iter().zip(&yielding) {
        // The same hand moves at the same times (the peak force is the arm's answer to the
        // hand's impedance, so it differs between controllers).
        let onsets = |r: &evaluate::EpisodeRecord| r.conditions.push_events.iter().map(|e| e.0).collect::<Vec<_>>();
        assert_eq!(onsets(a), onsets(b));
        assert_eq!(a.conditions.push_events.len(), 1, "one hand move before 20 s");
    }
    let (rp, rc) = (mean(&metric(&comp, &plain, "return")), mean(&metric(&comp, &yielding, "return")));
    let (sp, sc) = (mean(&metric(&comp, &plain, "posture_drift_mm")), mean(&metric(&comp, &yielding, "posture_drift_mm")));
    let (wp, wc) = (mean(&metric(&comp, &plain, "interaction_work_j")), mean(&metric(&comp, &yielding, "interaction_work_j")));
    println!("BHA Compliant: return {rp:.1} → {rc:.1}, drift after release {sp:.2} → {sc:.2} mm, hand's work {wp:.3} → {wc:.3} J (plain → compliant, T = {t_paper} mbar)");
    assert!(rc > rp && sc < sp && wc > wp, "the compliant mode gives way to the hand and keeps the posture it left");

    // The named baseline identifies T on the twin by the paper's procedure, as `reproduce` does.
    let t_twin = softpneu::policy::bha::twin_threshold_mbar().unwrap();
    assert!(t_twin.is_finite() && t_twin > 0.0 && t_twin != t_paper, "{t_twin}");
}

#[test]
fn baselines_on_the_wrong_env_and_unknown_names_are_errors() {
    let m = model("BHA-Reach-v2", &["task.episode_s=0.1"]);
    let e = evaluate::evaluate_baseline(&m, "model-ff", &spec(1, 1), &no_progress).err().unwrap().to_string();
    assert!(e.contains("model-ff") && e.contains("bha"), "{e}");
    let e = evaluate::evaluate_baseline(&m, "my-agent", &spec(1, 1), &no_progress).err().unwrap().to_string();
    assert!(e.contains("my-agent") && e.contains("ff+pid-celm"), "{e}");
    let e = evaluate::evaluate_baseline(&m, "pid", &spec(0, 1), &no_progress).err().unwrap().to_string();
    assert!(e.contains("episodes"), "{e}");
}

/// `interaction_work_j` was the interaction reward divided by its weight, NaN at weight 0 (an
/// allowed value); it now integrates the ground-truth push power, whatever the weight.
#[test]
fn interaction_work_does_not_depend_on_the_reward_weight() {
    let work = |w: &str| {
        let m = model("BHA-Compliant-v1", &["task.episode_s=20.0", &format!("task.interaction_weight_per_w={w}")]);
        let r = evaluate::evaluate_baseline(&m, "compliant-celm", &spec(1, 1), &no_progress).unwrap();
        (metric(&m, &r, "interaction_work_j")[0], metric(&m, &r, "return")[0])
    };
    let ((w1, r1), (w0, r0)) = (work("1.0"), work("0.0"));
    // The hand does work on the arm (its sign depends on whether the arm gave way in time).
    assert!(w1.is_finite() && w1 != 0.0, "{w1}");
    assert_eq!(w0.to_bits(), w1.to_bits(), "work at weight 0 {w0} vs 1 {w1}");
    assert_ne!(r0, r1, "the weight does change the reward");
}

/// A scenario of another robot or task under an env's label is an error, not a mislabelled row.
#[test]
fn a_scenario_file_of_another_task_is_rejected_for_an_env_id() {
    let bha = evaluate::load_scenario(EnvSpec::get("BHA-Reach-v2").unwrap().scenario, &[]).unwrap();
    let file = format!("{}/../scenarios/extensa_reach.toml", env!("CARGO_MANIFEST_DIR"));
    let file = if std::path::Path::new(&file).is_file() { file } else { "scenarios/extensa_reach.toml".into() };
    let extensa = evaluate::load_scenario(&file, &[]).unwrap();
    let e = evaluate::check_same_task("BHA-Reach-v2", &bha, &extensa, &file).unwrap_err().to_string();
    assert!(e.contains("BHA-Reach-v2 is robot bha, task reach") && e.contains("robot extensa"), "{e}");
    assert!(evaluate::check_same_task("BHA-Reach-v2", &bha, &bha, "x").is_ok());
    let e = evaluate::env_source("ExtenSA-Foo-v0").unwrap_err().to_string();
    assert!(e.contains("env_id") && e.contains("ExtenSA-Reach-v1") && e.contains("BHA-Compliant-v1"), "{e}");
    assert_eq!(evaluate::env_source("softpneu/BHA-Reach-v2").unwrap(), "bha_reach");
    assert_eq!(evaluate::env_source("bha_reach").unwrap(), "bha_reach");
}

fn compare(out: &std::path::Path, num_envs: &str, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["compare", "ExtenSA-Reach-v1", "BHA-Reach-v2", "--policy", "model-ff", "--policy", "pid", "--episodes", "3"])
        .args(["--set", "task.episode_s=1.0", "--num-envs", num_envs, "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// The command line writes the Markdown and CSV tables (one row per policy and env), every
/// episode's record and the figures; a second run gives the same CSV byte for byte.
#[test]
fn compare_cli_writes_tables_and_figures_and_repeats_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let res = compare(dir.path(), "2", &[]);
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&res.stderr));
    assert!(stdout.contains("### ExtenSA-Reach-v1") && stdout.contains("| model-ff | 3 |") && stdout.contains("| pid | 3 |"), "{stdout}");
    let csv = std::fs::read_to_string(dir.path().join("compare.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "header + one row per (policy, env): {csv}");
    assert!(lines[0].starts_with("env,policy,episodes,return_mean,return_std,return_n,return_ci95_low"));
    assert!(lines[1].starts_with("ExtenSA-Reach-v1,model-ff,3,") && lines[2].starts_with("BHA-Reach-v2,pid,3,"));
    let episodes = std::fs::read_to_string(dir.path().join("episodes.csv")).unwrap();
    assert!(episodes.lines().filter(|l| l.starts_with("BHA-Reach-v2,pid,2,2,")).count() > 3, "episode 2 has seed 0 + 2: {episodes}");
    for png in ["ExtenSA-Reach-v1_rmse_alpha_deg.png", "BHA-Reach-v2_convergence_time_s.png"] {
        let bytes = std::fs::read(dir.path().join(png)).unwrap();
        assert_eq!(&bytes[..4], b"\x89PNG", "{png}");
    }
    let again = tempfile::tempdir().unwrap();
    assert!(compare(again.path(), "3", &["--no-figures"]).status.success());
    assert_eq!(std::fs::read(again.path().join("compare.csv")).unwrap(), csv.as_bytes());
    assert_eq!(std::fs::read_to_string(again.path().join("episodes.csv")).unwrap(), episodes);
}

#[test]
fn compare_cli_rejects_unknown_and_inapplicable_policies() {
    let dir = tempfile::tempdir().unwrap();
    let res = compare(dir.path(), "2", &["--policy", "my-agent"]);
    assert_eq!(res.status.code(), Some(2));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("my-agent") && err.contains("model-ff"), "{err}");
    let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["compare", "ExtenSA-Reach-v1", "--policy", "pid", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(res.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&res.stderr).contains("\"pid\" runs on BHA"));
}

fn cli(args: &[&str]) -> (Option<i32>, String, String) {
    let res = Command::new(env!("CARGO_BIN_EXE_softpneu")).arg("compare").args(args).output().unwrap();
    (res.status.code(), String::from_utf8_lossy(&res.stdout).into(), String::from_utf8_lossy(&res.stderr).into())
}

/// `--episodes 1000000000000` aborted the process (a preallocation); counts and metric settings
/// outside their ranges, and an env given twice, are errors naming the field before anything runs.
#[test]
fn compare_cli_rejects_out_of_range_counts_and_settings_and_repeated_envs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    for (flag, value, needle) in [
        ("--episodes", "1000000000000", "`episodes` = 1000000000000 outside 1..=1000000"),
        ("--num-envs", "100000", "`num_envs` = 100000 outside 1..=4096"),
        ("--tube-angle-deg", "-1", "`tube_angle_deg` = -1"),
        ("--tube-length-mm", "NaN", "`tube_length_mm` = NaN"),
        ("--steady-fraction", "0", "`steady_fraction` = 0"),
        ("--estimate-settle-s", "-5", "`estimate_settle_s` = -5"),
    ] {
        let arg = format!("{flag}={value}");
        let (code, _, err) = cli(&["ExtenSA-Reach-v1", "--policy", "model-ff", "--no-figures", "--out", out, &arg]);
        assert_eq!(code, Some(2), "{flag} {value}: {err}");
        assert!(err.contains(needle), "{flag} {value}: {err}");
    }
    let (code, _, err) = cli(&["ExtenSA-Reach-v1", "softpneu/ExtenSA-Reach-v1", "--policy", "model-ff", "--out", out]);
    assert_eq!(code, Some(2));
    assert!(err.contains("given more than once"), "{err}");
    let (code, _, err) = cli(&["ExtenSA-Reach-v1", "--policy", "model-ff", "--policy", "model-ff", "--out", out]);
    assert_eq!(code, Some(2));
    assert!(err.contains("policy \"model-ff\" is given more than once"), "{err}");
    let (code, _, err) = cli(&["ExtenSA-Foo-v0", "--policy", "model-ff", "--out", out]);
    assert_eq!(code, Some(2));
    assert!(err.contains("`env_id` = \"ExtenSA-Foo-v0\"") && err.contains("BHA-Reach-v2"), "{err}");
}

/// The metric options reach the metrics: a tube wide enough holds every episode from the start.
#[test]
fn compare_cli_metric_options_change_the_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["ExtenSA-Reach-v1", "--policy", "model-ff", "--episodes", "2", "--set", "task.episode_s=1.0"];
        args.extend(["--no-figures", "--out", dir.path().to_str().unwrap()]);
        args.extend(extra);
        let (code, _, err) = cli(&args);
        assert_eq!(code, Some(0), "{err}");
        let csv = std::fs::read_to_string(dir.path().join("compare.csv")).unwrap();
        let (head, row) = csv.split_once('\n').unwrap();
        let col = head.split(',').position(|c| c == "converged_mean").unwrap();
        row.trim_end().split(',').nth(col).unwrap().parse::<f64>().unwrap()
    };
    assert_eq!(run(&[]), 0.0, "1 s is too short to converge into the default 2°/5 mm tube");
    assert_eq!(run(&["--tube-angle-deg", "180", "--tube-length-mm", "1000"]), 1.0);
}

/// An env id's robot and task are its own: an override that would change either is refused by
/// name in compare and sweep (whose rows carry the id), and in reproduce (whose experiments run
/// their own protocols' robots and tasks), never run under the id or recorded as applied.
#[test]
fn overrides_cannot_change_an_ids_robot_or_task() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let run = |args: &[&str]| {
        let res = Command::new(env!("CARGO_BIN_EXE_softpneu")).args(args).output().unwrap();
        (res.status.code(), String::from_utf8_lossy(&res.stderr).into_owned())
    };
    for set in ["scenario.robot=\"bha\"", "task.kind=\"none\""] {
        let (code, err) =
            run(&["compare", "ExtenSA-Reach-v1", "--policy", "model-ff", "--episodes", "1", "--set", set, "--no-figures", "--out", out]);
        assert_eq!(code, Some(2), "{set}: {err}");
        assert!(err.contains("ExtenSA-Reach-v1 is robot extensa, task reach") && err.contains("task.kind"), "{set}: {err}");
    }
    let (code, err) = run(&[
        "sweep",
        "ExtenSA-Reach-v1",
        "--policy",
        "model-ff",
        "--episodes",
        "1",
        "--grid",
        "task.kind=\"none\",\"reach\"",
        "--out",
        out,
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is robot extensa, task reach"), "{err}");
    let (code, err) = run(&["reproduce", "--quick", "--extensa-set", "task.kind=\"none\"", "--out", out]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("`task.kind` cannot be overridden"), "{err}");
}
