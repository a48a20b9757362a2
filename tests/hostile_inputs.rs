//! Hostile inputs (docs/reliability.md, "Hostile inputs" and the loader's limits): scenario
//! files that would overflow the stack, hang, read without bound or take quadratic time are
//! refused with typed errors; every mistake of a file is reported; a mistake inside `--set` is
//! blamed on the override; output names derived from a scenario stay inside `--out`.

#[path = "../env/tests/common/mod.rs"]
mod common;

use softpneu::error::ScenarioError;
use softpneu::scenario::{MAX_INCLUDED_FILES, MAX_INCLUDE_DEPTH, OVERRIDES};
use softpneu::{Error, Scenario};
use std::path::Path;
use std::process::Command;

fn scenario_error(r: softpneu::Result<Scenario>) -> ScenarioError {
    match r {
        Err(Error::Scenario(e)) => e,
        Err(other) => panic!("expected a scenario error, got {other}"),
        Ok(_) => panic!("expected a scenario error, the scenario was accepted"),
    }
}

#[test]
fn a_chain_of_thousands_of_includes_is_refused_not_a_stack_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let n = 3000;
    for k in 0..n {
        let text = if k + 1 < n { format!("include = \"f{}.toml\"\n", k + 1) } else { "[sim]\nseed = 1\n".into() };
        std::fs::write(dir.path().join(format!("f{k}.toml")), text).unwrap();
    }
    match scenario_error(Scenario::from_file(dir.path().join("f0.toml"))) {
        ScenarioError::Include { reason, .. } => assert!(reason.contains(&MAX_INCLUDE_DEPTH.to_string()), "{reason}"),
        other => panic!("{other}"),
    }
}

#[test]
fn a_diamond_of_includes_is_refused_by_the_file_count() {
    let dir = tempfile::tempdir().unwrap();
    // Within the depth limit, so that the file count is what stops it: 2^12 reads.
    let levels = 12;
    for k in 0..levels {
        let text = if k + 1 < levels { format!("include = [\"d{0}.toml\", \"d{0}.toml\"]\n", k + 1) } else { "[sim]\nseed = 1\n".into() };
        std::fs::write(dir.path().join(format!("d{k}.toml")), text).unwrap();
    }
    match scenario_error(Scenario::from_file(dir.path().join("d0.toml"))) {
        ScenarioError::TooLarge { limit, .. } => assert_eq!(limit, MAX_INCLUDED_FILES),
        other => panic!("{other}"),
    }
}

#[test]
fn devices_and_fifos_are_refused_without_reading() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.toml");
    let made = Command::new("mkfifo").arg(&fifo).status().map(|s| s.success()).unwrap_or(false);
    let mut targets = vec!["/dev/zero".to_string()];
    if made {
        targets.push(fifo.display().to_string());
    }
    for target in targets {
        let top = dir.path().join("top.toml");
        std::fs::write(&top, format!("include = \"{target}\"\n")).unwrap();
        match scenario_error(Scenario::from_file(&top)) {
            ScenarioError::File { file, reason } => {
                assert_eq!(file, target);
                assert!(reason.contains("not a regular file"), "{reason}");
            }
            other => panic!("{target}: {other}"),
        }
        assert!(matches!(scenario_error(Scenario::from_file(&target)), ScenarioError::File { .. }));
    }
}

#[test]
fn a_file_larger_than_the_byte_limit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.toml");
    let line = format!("# {}\n", "x".repeat(1000));
    std::fs::write(&big, line.repeat((softpneu::scenario::MAX_SCENARIO_BYTES / 1000) as usize + 10)).unwrap();
    assert!(matches!(scenario_error(Scenario::from_file(&big)), ScenarioError::TooLarge { .. }));
}

#[test]
fn a_hundred_thousand_keys_are_read_in_linear_time() {
    // Quadratic provenance bookkeeping made this take minutes; it now takes well under a second
    // (no timing assertion: a quadratic regression shows as a test that runs for minutes).
    let mut text = String::from("[unknown_table]\n");
    for k in 0..100_000 {
        text.push_str(&format!("k{k} = {k}\n"));
    }
    match scenario_error(common::scenario(&text)) {
        ScenarioError::UnknownField { path, .. } => assert_eq!(path, "unknown_table"),
        other => panic!("{other}"),
    }
    let mut text = String::from("[arm]\n");
    for k in 0..100_000 {
        text.push_str(&format!("k{k} = {k}\n"));
    }
    match scenario_error(common::scenario(&text)) {
        ScenarioError::Many { errors } => assert_eq!(errors.len(), softpneu::params::MAX_REPORTED_ERRORS),
        other => panic!("{other}"),
    }
}

#[test]
fn a_file_with_two_mistakes_reports_both() {
    let e = scenario_error(common::scenario("include = \"extensa.toml\"\n[arm]\ndampin_n_s_m = 1.0\n[chamber]\ncount = \"six\"\n"));
    let ScenarioError::Many { errors } = e else { panic!("expected both mistakes, got {e}") };
    assert_eq!(errors.len(), 2, "{errors:?}");
    assert!(matches!(&errors[0], ScenarioError::UnknownField { path, .. } if path == "arm.dampin_n_s_m"), "{errors:?}");
    assert!(matches!(&errors[1], ScenarioError::WrongType { path, .. } if path == "chamber.count"), "{errors:?}");
    let text = Error::Scenario(ScenarioError::Many { errors }).to_string();
    assert!(text.contains("dampin_n_s_m") && text.contains("chamber.count"), "{text}");
}

#[test]
fn a_single_mistake_is_reported_as_itself() {
    let e = scenario_error(common::scenario("[arm]\ndampin_n_s_m = 1.0\n"));
    assert!(matches!(e, ScenarioError::UnknownField { .. }), "{e}");
}

#[test]
fn a_typo_inside_set_is_blamed_on_the_override() {
    let file = common::scenarios_dir().join("extensa.toml");
    for set in ["arn.damping_n_s_m=1", "arm.dampin_n_s_m=1", "arm.limits.x=1"] {
        let o = softpneu::scenario::parse_override(set).unwrap();
        match scenario_error(Scenario::load(Some(&file), &[o])) {
            ScenarioError::UnknownField { file, .. } => assert_eq!(file, OVERRIDES, "{set}"),
            other => panic!("{set}: {other}"),
        }
    }
}

#[test]
fn output_names_from_the_scenario_stay_inside_out() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    let escape = root.path().join("escaped");
    for name in ["../escaped", &escape.display().to_string()] {
        let scenario = root.path().join("s.toml");
        std::fs::write(
            &scenario,
            format!("include = \"{}\"\n[scenario]\nname = \"{name}\"\n", common::scenarios_dir().join("pneumatic_demo.toml").display()),
        )
        .unwrap();
        let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
            .args(["run", "--quiet", "--set", "program.duration_s=0.1", "--out"])
            .arg(&out)
            .arg(&scenario)
            .output()
            .unwrap();
        assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
        let outside: Vec<_> =
            std::fs::read_dir(root.path()).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n != "out" && n != "s.toml").collect();
        assert!(outside.is_empty(), "{name}: wrote {outside:?} outside --out");
        assert!(!Path::new(&format!("{}.csv", escape.display())).exists());
    }
    let inside: Vec<String> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    // The folder's lock file stays (deleting it would race a run waiting on it); nothing else hidden.
    assert!(inside.iter().all(|n| !n.starts_with('.') || n == softpneu_output::files::LOCK_NAME), "no temporary left behind: {inside:?}");
    // Per run: the trace, its valve log and the summary; and the folder's lock file.
    assert_eq!(inside.len(), 7, "{inside:?}");
}

#[test]
fn a_chamber_maximum_above_the_supply_is_refused_not_capped() {
    let o = softpneu::scenario::parse_override("supply.pressure_kpa=100").unwrap();
    match scenario_error(Scenario::builtin("bha_reach", &[o])) {
        ScenarioError::Inconsistent { fields, .. } => {
            assert_eq!(fields, vec!["chamber.max_pressure_kpa.6".to_string(), "supply.pressure_kpa".into()])
        }
        other => panic!("{other}"),
    }
}

/// A program step's values for the other action mode (`duty` in pressure mode, `pressure_kpa`
/// in valve mode) were ignored: they are refused, naming the step's field and the mode.
#[test]
fn a_program_steps_values_for_the_other_action_mode_are_refused() {
    let o = softpneu::scenario::parse_override("controller.action_mode=\"valve\"").unwrap();
    match scenario_error(Scenario::builtin("pneumatic_demo", &[o])) {
        ScenarioError::Inconsistent { fields, message, .. } => {
            assert_eq!(fields, vec!["program.steps.0.pressure_kpa".to_string(), "controller.action_mode".into()]);
            assert!(message.contains("valve mode `duty`"), "{message}");
        }
        other => panic!("{other}"),
    }
    let text = "include = \"pneumatic_demo.toml\"\n[[program.steps]]\nt_s = 19.0\npressure_kpa = [10.0]\nduty = [0.5]\n";
    match scenario_error(common::scenario(text)) {
        ScenarioError::Inconsistent { fields, .. } => assert_eq!(fields[0], "program.steps.0.duty"),
        other => panic!("{other}"),
    }
}

/// A consistency check of the plant (a mode too stiff for the substep, an undamped mode, a
/// chamber that relaxes too fast) names the field
/// that was changed first, whichever it is, not `sim.substep_s` whenever the substep appears in
/// the check. The stiff-mode and undamped-mode checks are the explicit reference's (`heun`);
/// the rigs' linearly implicit step is L-stable and needs neither (`env/tests/accepted_scenarios.rs`
/// simulates such rigs).
#[test]
fn a_plant_check_names_the_field_that_was_changed_first() {
    let heun = "sim.mechanics=\"heun\"";
    for (base, pre, set) in [
        ("extensa_reach", Some(heun), "arm.limit_stiffness_n_m=1e7"),
        ("extensa_reach", Some(heun), "arm.constraint_plate_mass_kg=0.001"),
        ("extensa_reach", Some(heun), "sim.substep_s=0.002"),
        ("extensa_reach", Some(heun), "arm.damping_n_s_m=0"),
        ("bha_reach", Some(heun), "arm.limit_stiffness_n_m=1e7"),
        ("pneumatic_bench", None, "bench.volume_ml=0.01"),
    ] {
        let o: Vec<_> = pre.into_iter().chain([set]).map(|x| softpneu::scenario::parse_override(x).unwrap()).collect();
        let field = set.split('=').next().unwrap();
        let s = Scenario::builtin(base, &o).unwrap_or_else(|e| panic!("{base} {set}: the scenario itself is refused: {e}"));
        match softpneu::Model::new(s) {
            Err(Error::Scenario(ScenarioError::Inconsistent { fields, message, file })) => {
                assert_eq!(fields[0], field, "{base} {set}: {fields:?} {message}");
                assert_eq!(file, OVERRIDES, "{base} {set}: the override set it");
                assert!(message.contains(set.split('=').next().unwrap()), "{message}");
            }
            Err(other) => panic!("{base} {set}: {other}"),
            Ok(_) => panic!("{base} {set}: accepted"),
        }
    }
}

/// A run whose trace would not fit in memory is refused before it starts, naming the field
/// and the memory it needs (it was an abort on a failed allocation).
#[test]
fn a_run_too_long_for_memory_is_refused_up_front() {
    let o = softpneu::scenario::parse_override("program.duration_s=1e7").unwrap();
    let p = softpneu::scenario::parse_override("sim.control_period_s=0.001").unwrap();
    let q = softpneu::scenario::parse_override("sim.substep_s=0.0005").unwrap();
    let m = std::sync::Arc::new(softpneu::Model::new(Scenario::builtin("pneumatic_demo", &[o, p, q]).unwrap()).unwrap());
    let t = std::time::Instant::now();
    match softpneu::protocol::run(m, 0, &softpneu::error::no_progress) {
        Err(Error::Resource { resource, reason }) => {
            assert_eq!(resource, "memory");
            assert!(reason.contains("`program.duration_s` = 10000000"), "{reason}");
            assert!(reason.contains("10000000000 trace rows"), "{reason}");
            assert!(reason.contains("is available"), "{reason}");
        }
        Err(other) => panic!("{other}"),
        Ok(_) => panic!("a run of 1e10 rows was accepted"),
    }
    assert!(t.elapsed().as_secs_f64() < 5.0, "refused before running");
}

/// A batch whose envs would not fit is refused before any is copied, naming `num_envs`.
#[test]
fn a_batch_too_large_for_memory_is_refused_up_front() {
    let m = std::sync::Arc::new(softpneu::Model::new(Scenario::builtin("extensa_reach", &[]).unwrap()).unwrap());
    match softpneu::envs::BatchEnv::new(m, 1 << 40, Some(1)) {
        Err(Error::Resource { resource, reason }) => {
            assert_eq!(resource, "memory");
            assert!(reason.contains("`num_envs` = 1099511627776"), "{reason}");
        }
        Err(other) => panic!("{other}"),
        Ok(_) => panic!("2^40 envs accepted"),
    }
}

/// Under an address-space limit (`prlimit --as`, what a batch system sets) a run too large for
/// it is refused by name with the limit's memory, not aborted at the allocation: the estimate
/// reads RLIMIT_AS (and the memory cgroups), not only the machine's free memory.
#[test]
fn an_address_space_limit_bounds_what_a_run_may_take() {
    let Ok(probe) = Command::new("prlimit").arg("--version").output() else { return };
    if !probe.status.success() {
        return;
    }
    let out = std::env::temp_dir().join(format!("softpneu-prlimit-{}", std::process::id()));
    let o = Command::new("prlimit")
        .args(["--as=1500000000", "--"])
        .arg(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", "--quiet", "--set", "program.duration_s=200000", "--out"])
        .arg(&out)
        .arg(common::scenarios_dir().join("pneumatic_demo.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("`program.duration_s` = 200000") && err.contains("is available"), "{err}");
    let avail: f64 =
        err.split(" GB is available").next().and_then(|s| s.rsplit(' ').next()).and_then(|x| x.parse().ok()).unwrap_or(f64::NAN);
    assert!(avail <= 1.5, "the limit, not the machine's memory: {err}");
    let _ = std::fs::remove_dir_all(&out);
}
