//! Scenario files: includes, overrides, and one specific error per kind of wrong input.

mod common;

use common::{scenario, scenarios_dir};
use softpneu::error::ScenarioError;
use softpneu::scenario::parse_override;
use softpneu::{Error, Model, Scenario};
use std::path::Path;

fn err(text: &str) -> Error {
    match scenario(text).and_then(Model::new) {
        Ok(_) => panic!("scenario was accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn every_shipped_scenario_loads_and_builds() {
    let mut n = 0;
    for entry in std::fs::read_dir(scenarios_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            Model::new(s).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 2);
}

#[test]
fn include_then_override_and_provenance() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("rig.toml"), "[controller]\ndeadzone_kpa = 1.5\n[tube]\nlength_m = 3.0\n").unwrap();
    std::fs::write(dir.path().join("task.toml"), "include = \"rig.toml\"\n[tube]\nlength_m = 1.0\n").unwrap();
    let s = Scenario::load(Some(&dir.path().join("task.toml")), &[parse_override("valve.open_delay_s=0.002").unwrap()]).unwrap();
    assert_eq!(s.params.controller.deadzone_kpa, 1.5, "from the included rig");
    assert_eq!(s.params.tube.length_m, 1.0, "the including file wins");
    assert_eq!(s.params.valve.open_delay_s, 0.002, "the override wins");
    assert_eq!(s.params.chamber.count, 6, "untouched fields keep their defaults");
    assert!(s.file_of("controller.deadzone_kpa").ends_with("rig.toml"));
    assert!(s.file_of("tube.length_m").ends_with("task.toml"));
    assert_eq!(s.file_of("valve.open_delay_s"), "<overrides>");
    // An out-of-range value in the included file is reported against that file.
    std::fs::write(dir.path().join("rig.toml"), "[controller]\ndeadzone_kpa = 99.0\n").unwrap();
    match Scenario::from_file(dir.path().join("task.toml")).unwrap_err() {
        Error::Scenario(ScenarioError::OutOfRange { file, path, value, .. }) => {
            assert!(file.ends_with("rig.toml"), "{file}");
            assert_eq!((path.as_str(), value), ("controller.deadzone_kpa", 99.0));
        }
        e => panic!("{e}"),
    }
}

#[test]
fn resolved_scenario_round_trips_through_toml() {
    let s = Scenario::from_file(scenarios_dir().join("pneumatic_demo.toml")).unwrap();
    let text = s.to_toml_string();
    let again = Scenario::from_toml_str(&text, "<resolved>", Path::new("."), &[]).unwrap();
    assert_eq!(again.params, s.params);
}

#[test]
fn syntax_error_names_file() {
    assert!(matches!(err("[controller\ndeadzone_kpa = 1"), Error::Scenario(ScenarioError::Syntax { .. })));
}

/// A message quotes a little of what was wrong, never a 600 KB line or field name whole; the
/// error's fields keep the whole name.
#[test]
fn errors_quote_long_lines_and_names_in_part() {
    let long = "x".repeat(600_000);
    let e = err(&format!("[scenario]\nname = \"{long}\" junk"));
    let text = e.to_string();
    assert!(matches!(e, Error::Scenario(ScenarioError::Syntax { .. })));
    assert!(text.len() < 400 && text.contains("line 2, column 600011") && text.contains("junk"), "{text}");
    let e = err(&format!("[sim]\n{long} = 1"));
    let text = e.to_string();
    assert!(text.len() < 400 && text.contains("…"), "{text}");
    assert!(matches!(e, Error::Scenario(ScenarioError::UnknownField { path, .. }) if path.len() > 600_000));
    let e = parse_override(&long).unwrap_err().to_string();
    assert!(e.len() < 400, "{e}");
}

#[test]
fn unknown_field_names_path_and_suggests() {
    match err("[controller]\ndeadzon_kpa = 1.0") {
        Error::Scenario(ScenarioError::UnknownField { path, hint, .. }) => {
            assert_eq!(path, "controller.deadzon_kpa");
            assert!(hint.contains("deadzone_kpa"), "{hint}");
        }
        e => panic!("{e}"),
    }
    assert!(matches!(err("[nonsense]\nx = 1"), Error::Scenario(ScenarioError::UnknownField { path, .. }) if path == "nonsense"));
}

#[test]
fn wrong_type_names_expected_and_found() {
    match err("[valve]\nmax_switching_hz = \"fast\"") {
        Error::Scenario(ScenarioError::WrongType { path, expected, found, .. }) => {
            assert_eq!(path, "valve.max_switching_hz");
            assert!(expected.contains("number") && found.contains("string"), "{expected} / {found}");
        }
        e => panic!("{e}"),
    }
    assert!(matches!(err("valve = 3"), Error::Scenario(ScenarioError::WrongType { path, .. }) if path == "valve"));
    assert!(matches!(err("[chamber]\ncount = 2.5"), Error::Scenario(ScenarioError::WrongType { path, .. }) if path == "chamber.count"));
}

#[test]
fn out_of_range_names_value_and_range() {
    let e = err("[valve]\ncritical_ratio = 1.5");
    assert!(
        matches!(&e, Error::Scenario(ScenarioError::OutOfRange { path, value, min, max, .. }) if path == "valve.critical_ratio" && *value == 1.5 && *min == 0.0 && *max == 0.9)
    );
    assert!(e.to_string().contains("valve.critical_ratio") && e.to_string().contains("1.5") && e.to_string().contains("0.9"), "{e}");
    assert!(matches!(err("[chamber]\ncount = 13"), Error::Scenario(ScenarioError::OutOfRange { .. })));
    assert!(matches!(err("[tube]\nlength_m = nan"), Error::Scenario(ScenarioError::OutOfRange { .. })), "NaN is out of every range");
    assert!(matches!(err("[chamber]\ndead_volume_ml = -1.0"), Error::Scenario(ScenarioError::OutOfRange { .. })), "negative volume");
}

#[test]
fn unknown_choice_lists_allowed() {
    match err("[controller]\naction_mode = \"torque\"") {
        Error::Scenario(ScenarioError::UnknownVariant { path, allowed, .. }) => {
            assert_eq!(path, "controller.action_mode");
            assert!(allowed.contains("pressure") && allowed.contains("valve"));
        }
        e => panic!("{e}"),
    }
}

/// An inconsistency names the field the user changed: the BHA's section count (its chambers
/// follow from it), the paper model whose pressures make the Reach targets unreachable.
#[test]
fn inconsistencies_name_the_field_that_was_changed() {
    let built = |name: &str, set: &str| {
        let m = Model::new(Scenario::builtin(name, &[parse_override(set).unwrap()]).unwrap()).map(std::sync::Arc::new);
        m.and_then(|m| softpneu::envs::Env::new(m, 0).map(|_| ()))
    };
    match built("bha", "arm.sections=1") {
        Err(Error::Scenario(ScenarioError::Inconsistent { fields, message, .. })) => {
            assert!(fields.contains(&"arm.sections".to_string()), "{fields:?}");
            assert!(message.contains("1 section(s) × 3 bellows"), "{message}");
        }
        r => panic!("{r:?}"),
    }
    match built("extensa_reach", "paper_model.stiffness_n_m=100000") {
        Err(Error::Scenario(ScenarioError::Inconsistent { fields, .. })) => {
            assert!(fields.contains(&"paper_model.stiffness_n_m".to_string()), "{fields:?}");
        }
        r => panic!("{r:?}"),
    }
}

#[test]
fn inconsistent_values_name_both_fields() {
    match err("[vacuum]\npressure_kpa = 250.0") {
        Error::Scenario(ScenarioError::Inconsistent { fields, .. }) => assert!(fields.contains(&"vacuum.pressure_kpa".to_string())),
        e => panic!("{e}"),
    }
    assert!(
        matches!(err("[sim]\nsubstep_s = 0.0003\ncontrol_period_s = 0.001"), Error::Scenario(ScenarioError::Inconsistent { fields, .. }) if fields[0] == "sim.control_period_s")
    );
    assert!(
        matches!(err("[valve]\ncritical_ratio = 0.5\nlinear_ratio = 0.95\nmin_pulse_s = 0.002"), Error::Scenario(ScenarioError::Inconsistent { fields, .. }) if fields[0] == "valve.min_pulse_s")
    );
    assert!(matches!(err("[controller]\nmin_duty = 0.9\nmax_duty = 0.5"), Error::Scenario(ScenarioError::Inconsistent { .. })));
    assert!(
        matches!(err("valve_kind = \"proportional\""), Error::Scenario(ScenarioError::Inconsistent { fields, .. }) if fields.contains(&"valve_kind".to_string()))
    );
}

#[test]
fn substep_too_coarse_for_tiny_volume_is_rejected() {
    match err("[bench]\nvolume_ml = 0.01\n[chamber]\ndead_volume_ml = 0.0\n[tube]\nlength_m = 0.0\n[sim]\nsubstep_s = 0.005") {
        Error::Scenario(ScenarioError::Inconsistent { fields, message, .. }) => {
            assert_eq!(fields[0], "sim.substep_s");
            assert!(message.contains("substep"), "{message}");
        }
        e => panic!("{e}"),
    }
}

#[test]
fn bad_distributions_are_rejected() {
    for text in [
        "[tube]\nlength_m = { uniform = [3.0, 1.0] }",
        "[tube]\nlength_m = { uniform = [1.0, 99.0] }",
        "[tube]\nlength_m = { log_uniform = [0.0, 1.0] }",
        "[tube]\nlength_m = { normal = [2.0, -1.0] }",
        "[tube]\nlength_m = { gamma = [2.0, 1.0] }",
        "[tube]\nlength_m = { uniform = [1.0] }",
    ] {
        assert!(matches!(err(text), Error::Scenario(ScenarioError::BadDistribution { ref path, .. }) if path == "tube.length_m"), "{text}");
    }
}

#[test]
fn include_errors() {
    assert!(
        matches!(err("include = \"no_such_rig.toml\""), Error::Scenario(ScenarioError::Include { include, .. }) if include == "no_such_rig.toml")
    );
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.toml"), "include = \"b.toml\"\n").unwrap();
    std::fs::write(dir.path().join("b.toml"), "include = \"a.toml\"\n").unwrap();
    match Scenario::from_file(dir.path().join("a.toml")).unwrap_err() {
        Error::Scenario(ScenarioError::Include { reason, .. }) => assert!(reason.contains("circular")),
        e => panic!("{e}"),
    }
    assert!(matches!(err("include = 3"), Error::Scenario(ScenarioError::WrongType { path, .. }) if path == "include"));
}

#[test]
fn missing_file_is_an_io_error() {
    assert!(matches!(Scenario::from_file("/no/such/scenario.toml").unwrap_err(), Error::Scenario(ScenarioError::File { .. })));
}

#[test]
fn program_shape_and_range_are_checked() {
    assert!(
        matches!(err("[[program.steps]]\nt_s = 0.0\npressure_kpa = [1.0, 2.0]"), Error::Scenario(ScenarioError::Inconsistent { fields, .. }) if fields[0] == "program.steps.0.pressure_kpa")
    );
    assert!(
        matches!(err("[[program.steps]]\nt_s = 0.0\npressure_kpa = [250.0]"), Error::Scenario(ScenarioError::OutOfRange { path, max, .. }) if path == "program.steps.0.pressure_kpa.0" && max == 200.0)
    );
    assert!(matches!(
        err("[[program.steps]]\nt_s = 2.0\n[[program.steps]]\nt_s = 1.0"),
        Error::Scenario(ScenarioError::Inconsistent { .. })
    ));
}

#[test]
fn overrides_are_validated_like_files() {
    let load = |o: &str| Scenario::load(None, &[parse_override(o).unwrap()]);
    assert_eq!(load("controller.deadzone_kpa=0").unwrap().params.controller.deadzone_kpa, 0.0);
    assert!(
        matches!(load("controller.deadzone_kpa=-1").unwrap_err(), Error::Scenario(ScenarioError::OutOfRange { file, .. }) if file == "<overrides>")
    );
    assert!(matches!(load("controller.nope=1").unwrap_err(), Error::Scenario(ScenarioError::UnknownField { .. })));
    assert!(matches!(load("controller.deadzone_kpa.x=1").unwrap_err(), Error::Scenario(ScenarioError::BadDistribution { .. })));
    assert!(matches!(
        load("controller.action_mode=valve").unwrap().params.controller.action_mode,
        softpneu::physics::pneumatics::controller::ActionMode::Valve
    ));
}

#[test]
fn every_field_is_in_the_reference_and_the_docs() {
    let rows = Scenario::reference();
    assert!(rows.len() > 100);
    let docs_dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join("docs");
    let docs: String =
        ["pneumatics.md", "extensa.md", "bha.md"].iter().map(|f| std::fs::read_to_string(docs_dir.join(f)).unwrap()).collect();
    for r in rows.iter().filter(|r| !r.path.starts_with("program.") && !r.path.starts_with("scenario.")) {
        let line = docs
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", r.path)))
            .unwrap_or_else(|| panic!("docs/ lack a row for `{}`", r.path));
        assert!(line.contains(&format!("`{}`", r.default)), "docs: `{}` default should read `{}`: {line}", r.path, r.default);
    }
}

#[test]
fn every_scenario_file_is_built_in_and_loads_from_memory() {
    let mut names = vec![];
    for entry in std::fs::read_dir(scenarios_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let name = path.file_name().unwrap().to_str().unwrap().to_string();
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(softpneu::scenario::builtin(&name), Some(text.as_str()), "{name} is compiled in unchanged");
            names.push(name);
        }
    }
    assert_eq!(names.len(), softpneu::scenario::BUILTIN.len(), "every built-in is a file in scenarios/");
    let from_disk = Scenario::from_file(scenarios_dir().join("extensa_reach.toml")).unwrap();
    let from_memory = Scenario::builtin("extensa_reach", &[]).unwrap();
    assert_eq!(from_disk.params, from_memory.params, "includes resolve among the built-ins");
    assert!(matches!(Scenario::builtin("nope", &[]), Err(Error::Scenario(ScenarioError::File { .. }))));
}

#[test]
fn long_unicode_value_of_the_wrong_type_does_not_panic() {
    let text = format!("[valve]\nmax_switching_hz = \"{}\"", "é".repeat(60));
    assert!(matches!(err(&text), Error::Scenario(ScenarioError::WrongType { .. })));
}

#[test]
fn the_resolved_scenario_reads_back_equal_with_its_distributions() {
    let s = scenario(
        "include = \"extensa_reach.toml\"\n[tube]\nlength_m = { uniform = [1.0, 3.0] }\n[payload]\nmass_kg = { log_uniform = [0.01, 0.5] }\n[arm]\ndamping_n_s_m = { normal = [1.1, 0.1] }\n",
    )
    .unwrap();
    assert_eq!(s.randomized.len(), 3);
    let text = s.to_resolved_toml();
    let back = Scenario::from_toml_str(&text, "<copy>", Path::new("builtin:"), &[]).unwrap();
    assert_eq!(back.params, s.params);
    assert_eq!(back.randomized, s.randomized);
    assert!(!text.contains("include"), "{text}");
}

/// Per-chamber leaks need one value per chamber; a list of the wrong length is refused naming
/// both fields, and each value is range-checked like the scalar.
#[test]
fn per_chamber_leaks_need_one_value_per_chamber() {
    match err("include = \"pneumatic_bench.toml\"\n[chamber]\ncount = 3\nleak_per_chamber_dm3_s_bar = [0.0, 0.001]\n") {
        Error::Scenario(ScenarioError::Inconsistent { fields, message, .. }) => {
            assert_eq!(fields, vec!["chamber.leak_per_chamber_dm3_s_bar".to_string(), "chamber.count".into()]);
            assert!(message.contains("2 values for 3 chambers"), "{message}");
        }
        other => panic!("{other}"),
    }
    match err("include = \"pneumatic_bench.toml\"\n[chamber]\ncount = 2\nleak_per_chamber_dm3_s_bar = [0.0, 2.0]\n") {
        Error::Scenario(ScenarioError::OutOfRange { path, value, .. }) => {
            assert!(path.starts_with("chamber.leak_per_chamber_dm3_s_bar"), "{path}");
            assert_eq!(value, 2.0);
        }
        other => panic!("{other}"),
    }
}

/// One robot's randomisation preset on the other randomised fields its rig never reads, and
/// reported their draws as the episode's randomised values: refused, naming the field.
#[test]
fn randomising_a_field_the_rig_does_not_read_is_refused() {
    let dist = |f: &str| (f.to_string(), toml::Value::Table(toml::toml! { uniform = [0.06, 0.1] }));
    for (scenario, field) in [
        ("extensa_reach", "proportional_valve.lag_s"),
        ("extensa_reach", "cable_sensor.delay_s"),
        ("bha_reach", "valve.sonic_conductance_dm3_s_bar"),
        ("bha_reach", "controller.deadzone_kpa"),
    ] {
        let e = Scenario::builtin(scenario, &[dist(field)]).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("would change nothing"), "{scenario} {field}: {e}");
    }
    // Nor overridden with a fixed value: the override would change nothing.
    for (scenario, set) in [("extensa_reach", "proportional_valve.lag_s=0.1"), ("bha_reach", "controller.deadzone_kpa=1")] {
        let e = Scenario::builtin(scenario, &[parse_override(set).unwrap()]).unwrap_err().to_string();
        assert!(e.contains(set.split('=').next().unwrap()) && e.contains("would change nothing"), "{scenario} {set}: {e}");
    }
    // What the rig reads may be randomised.
    for (scenario, field) in [("extensa_reach", "valve.sonic_conductance_dm3_s_bar"), ("bha_reach", "proportional_valve.lag_s")] {
        let lo_hi = if field.starts_with("valve") {
            toml::toml! { uniform = [0.25, 0.35] }
        } else {
            toml::toml! { uniform = [0.06, 0.1] }
        };
        let s = Scenario::builtin(scenario, &[(field.to_string(), toml::Value::Table(lo_hi))]).unwrap();
        assert_eq!(s.randomized.len(), 1 + Scenario::builtin(scenario, &[]).unwrap().randomized.len());
    }
}

/// A randomised field whose draws could cross a cross-field limit (a supply drawn below
/// atmosphere, a vacuum drawn above the supply) is refused when the scenario is built, naming
/// the field and the draw; before, 22 of 300 resets failed inside a vector env's autoreset. The
/// supports' corners are checked jointly, so two fields that only clash together are refused too.
#[test]
fn randomised_ranges_that_cross_a_cross_field_limit_are_refused_at_build() {
    let set = |s: &str| parse_override(s).unwrap();
    let e = Scenario::builtin("extensa_reach", &[set("supply.pressure_kpa={uniform=[-100.0,1000.0]}")]).unwrap_err();
    assert!(matches!(e, softpneu::Error::Scenario(softpneu::error::ScenarioError::BadDistribution { .. })), "{e}");
    let e = e.to_string();
    assert!(e.contains("supply.pressure_kpa") && e.contains("-100") && e.contains("above atmosphere"), "{e}");
    // A normal's support is its mean ± 6σ within the field's range.
    let e = Scenario::builtin("extensa_reach", &[set("supply.pressure_kpa={normal=[300.0,100.0]}")]).unwrap_err().to_string();
    assert!(e.contains("supply.pressure_kpa"), "{e}");
    assert!(Scenario::builtin("extensa_reach", &[set("supply.pressure_kpa={normal=[300.0,20.0]}")]).is_ok());
    // Two fields that clash only together: a pulse of 1.2 ms at 500 Hz is over half the PWM
    // period, while each bound with the other field at its nominal (400 Hz; 0.75 ms) is not.
    let (pulse, rate) = (set("valve.min_pulse_s={uniform=[0.0003,0.0012]}"), set("valve.max_switching_hz={uniform=[300.0,500.0]}"));
    assert!(Scenario::builtin("extensa_reach", &[pulse.clone(), set("valve.max_switching_hz=400.0")]).is_ok());
    assert!(Scenario::builtin("extensa_reach", &[set("valve.min_pulse_s=0.00075"), rate.clone()]).is_ok());
    let e = Scenario::builtin("extensa_reach", &[pulse, rate]).unwrap_err().to_string();
    assert!(e.contains("valve.min_pulse_s = 0.0012") && e.contains("valve.max_switching_hz = 500"), "{e}");
}

/// A shipped experiment scenario on a user's rig file: the file takes the place of the rig the
/// scenario includes (its values win over the shipped rig's, the scenario's own tables over the
/// file's), or of the whole scenario when that is the rig; a file that sets an experiment's
/// protocol, or describes the other robot, is refused naming the field and the file.
#[test]
fn a_shipped_scenario_runs_on_a_users_rig_file() {
    let dir = tempfile::tempdir().unwrap();
    let bha = std::fs::read_to_string(scenarios_dir().join("bha.toml")).unwrap().replacen(
        "stiffness_compression_n_m = 400.0",
        "stiffness_compression_n_m = 450.0",
        1,
    );
    let rig = dir.path().join("my_bha.toml");
    std::fs::write(&rig, bha).unwrap();
    let reach = Scenario::builtin_on_rig("bha_reach", &rig, &[parse_override("task.episode_s=7").unwrap()]).unwrap();
    let shipped = Scenario::builtin("bha_reach", &[]).unwrap();
    assert_eq!(reach.params.arm.stiffness_compression_n_m, 450.0);
    assert_eq!(reach.params.task.kind, shipped.params.task.kind, "the scenario's own task");
    assert_eq!(reach.params.task.tube_m, shipped.params.task.tube_m);
    assert_eq!(reach.params.task.episode_s, 7.0, "overrides last");
    assert!(reach.file_of("arm.stiffness_compression_n_m").contains("my_bha.toml"));
    let whole = Scenario::builtin_on_rig("bha", &rig, &[]).unwrap();
    assert_eq!(whole.params.arm.stiffness_compression_n_m, 450.0);

    let with_task = dir.path().join("with_task.toml");
    std::fs::write(&with_task, "include = \"bha.toml\"\n[task]\ntime_weight = 0.5\n").unwrap();
    let e = Scenario::builtin_on_rig("bha_reach", &with_task, &[]).unwrap_err();
    assert!(
        matches!(&e, Error::Scenario(ScenarioError::Inconsistent { fields, file, .. }) if fields == &["task.time_weight"] && file.contains("with_task.toml")),
        "{e}"
    );
    let e = Scenario::builtin_on_rig("extensa", &rig, &[]).unwrap_err();
    assert!(e.to_string().contains("scenario.robot") && e.to_string().contains("describes the bha"), "{e}");
    // A scenario that includes another scenario, not the rig, is refused (its own tables would
    // be lost with the include).
    let extensa = dir.path().join("my_extensa.toml");
    std::fs::write(&extensa, std::fs::read_to_string(scenarios_dir().join("extensa.toml")).unwrap()).unwrap();
    assert!(Scenario::builtin_on_rig("extensa_reach", &extensa, &[]).is_ok());
    let e = Scenario::builtin_on_rig("extensa_track_100ms", &extensa, &[]).unwrap_err();
    assert!(matches!(&e, Error::Scenario(ScenarioError::Include { include, .. }) if include.contains("extensa_track.toml")), "{e}");
}
