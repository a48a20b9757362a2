//! The `softpneu` command line: runs, traces, and errors that name the field.

#[path = "../env/tests/common/mod.rs"]
mod common;

use std::process::Command;

fn softpneu() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softpneu"))
}

#[test]
fn run_writes_trace_and_summary() {
    let out = tempfile::tempdir().unwrap();
    let res = softpneu()
        .args(["run", "--quiet", "--seed", "3", "--set", "program.duration_s=2.0", "--out"])
        .arg(out.path())
        .arg(common::scenarios_dir().join("pneumatic_demo.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&res.stderr));
    assert!(stdout.contains("pneumatic_demo") && stdout.contains("seed 3"), "{stdout}");
    let csv = std::fs::read_to_string(out.path().join("pneumatic_demo.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "time_s");
    assert!(header.contains(&"pressure_0_kpa") && header.contains(&"pressure_setpoint_5_kpa"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 200, "2 s at 10 ms");
    assert!(rows.iter().all(|r| r.len() == header.len() && r.iter().all(|x| x.is_finite())));
    let col = header.iter().position(|h| *h == "pressure_3_kpa").unwrap();
    assert!(rows.last().unwrap()[col] > 150.0, "chamber 3 was driven toward 190 kPa");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("pneumatic_demo.summary.json")).unwrap()).unwrap();
    assert_eq!(summary["seed"], 3);
    assert!(summary["mean_valve_openings_per_s"].as_f64().unwrap() <= 351.0);
}

#[test]
fn bad_scenario_exits_nonzero_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[controller]\ndeadzone_kpa = -3.0\n").unwrap();
    let res = softpneu().arg("run").arg(&bad).output().unwrap();
    assert!(!res.status.success());
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("controller.deadzone_kpa") && err.contains("-3") && err.contains("bad.toml"), "{err}");
    let res = softpneu()
        .args(["run", "--set", "valve.critical_ratio=2"])
        .arg(common::scenarios_dir().join("pneumatic_demo.toml"))
        .output()
        .unwrap();
    assert!(!res.status.success());
    assert!(String::from_utf8_lossy(&res.stderr).contains("valve.critical_ratio"));
}

/// `softpneu sweep`: a row per grid point, policy and env, a figure per metric and swept field,
/// and a swept field the scenario does not have named in the error, before anything runs.
#[test]
fn sweep_writes_a_row_per_point_and_a_figure_per_metric_and_field() {
    let out = tempfile::tempdir().unwrap();
    let args = ["sweep", "ExtenSA-Reach-v1", "BHA-Reach-v2", "--policy", "model-ff", "--policy", "pid", "--episodes", "2"];
    let res = softpneu()
        .args(args)
        .args(["--grid", "pressure_sensor.noise_std_kpa=0.1,0.5", "--grid", "controller.rate_hz=100,200,300", "--num-threads", "2"])
        .args(["--set", "task.episode_s=0.5", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let csv = std::fs::read_to_string(out.path().join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(rows[0].starts_with("env,pressure_sensor.noise_std_kpa,controller.rate_hz,policy,episodes,return_mean"), "{}", rows[0]);
    assert_eq!(rows.len(), 1 + 2 * 3 * 2, "6 points × (model-ff on the ExtenSA, pid on the BHA)");
    assert!(rows[1].starts_with("ExtenSA-Reach-v1,0.1,100,model-ff,2,") && rows[2].starts_with("BHA-Reach-v2,0.1,100,pid,2,"));
    assert!(rows[12].starts_with("BHA-Reach-v2,0.5,300,pid,2,"));
    let md = std::fs::read_to_string(out.path().join("sweep.md")).unwrap();
    assert!(md.contains("### BHA-Reach-v2") && md.contains("| `pressure_sensor.noise_std_kpa` | `controller.rate_hz` | policy |"));
    let pngs =
        std::fs::read_dir(out.path()).unwrap().filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "png")).count();
    assert_eq!(pngs, (12 + 7) * 2, "ExtenSA's 12 and the BHA's 7 metrics, against each of 2 fields");
    assert!(out.path().join("sweep_ExtenSA-Reach-v1_valve_switches_vs_controller_rate_hz.png").exists());
    let res = softpneu().args(args).args(["--grid", "controller.nope=1,2", "--out"]).arg(out.path()).output().unwrap();
    assert!(!res.status.success());
    assert!(String::from_utf8_lossy(&res.stderr).contains("controller.nope"));
    let res = softpneu().args(args).args(["--grid", "pressure_sensor.noise_std_kpa=0.1,-3", "--out"]).arg(out.path()).output().unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && err.contains("pressure_sensor.noise_std_kpa") && err.contains("-3"), "{err}");
    // A field one of the rigs does not read would give it equal rows: refused, naming it.
    let res = softpneu().args(args).args(["--grid", "controller.deadzone_kpa=1,4", "--out"]).arg(out.path()).output().unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && err.contains("controller.deadzone_kpa") && err.contains("would change nothing"), "{err}");
}

#[test]
fn check_and_params_print() {
    let res = softpneu().arg("check").arg(common::scenarios_dir().join("pneumatic_demo.toml")).output().unwrap();
    assert!(res.status.success());
    assert!(String::from_utf8_lossy(&res.stdout).contains("deadzone_kpa = 2.0"));
    let res = softpneu().arg("params").output().unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(stdout.contains("| `controller.deadzone_kpa` | `2.0` | kPa |"));
    // An array of tables lists its elements' fields.
    assert!(stdout.contains("| `payload.events[].mass_kg` | `0.0` | kg |") && stdout.contains("| `hand.moves[].hold_s` |"), "{stdout}");
    // A rig's values beside the defaults, its draws on their rows.
    let res = softpneu()
        .args(["params", "task", "payload", "--scenario"])
        .arg(common::scenarios_dir().join("extensa_hold.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{stdout}");
    assert!(stdout.starts_with("| field | value | default | unit | range | meaning |"), "{stdout}");
    assert!(stdout.contains("| `task.episode_s` | `60.0` | `10.0` | s |"), "{stdout}");
    assert!(stdout.contains("`payload.events.0.mass_kg` ~ Uniform"), "{stdout}");
    assert!(!stdout.contains("| `arm."), "prefixes still filter");
    let res = softpneu().args(["params", "--set", "task.episode_s=5"]).output().unwrap();
    assert!(!res.status.success(), "--set needs --scenario");
}

/// Regression: `run scenarios/bha_reach.toml` simulated 10 s of the empty program, every
/// pressure at 0, and printed the ExtenSA's Eq. 5 angle and PWM limit.
#[test]
fn run_bha_task_drives_its_baseline_for_one_episode() {
    let out = tempfile::tempdir().unwrap();
    let res =
        softpneu().args(["run", "--quiet", "--out"]).arg(out.path()).arg(common::scenarios_dir().join("bha_reach.toml")).output().unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&res.stderr));
    assert!(
        stdout.contains("20.0 s simulated") && stdout.contains("ff+pid-celm"),
        "the episode (task.episode_s = 20) under its baseline:\n{stdout}"
    );
    assert!(!stdout.contains("Eq. 5") && !stdout.contains("PWM"), "no ExtenSA-only lines in a BHA summary:\n{stdout}");
    assert!(stdout.contains("chamber lengths"), "{stdout}");
    let csv = std::fs::read_to_string(out.path().join("bha_reach.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"chamber_length_8_m") && header.contains(&"target_chamber_length_0_m"), "{header:?}");
    assert_eq!(csv.lines().count(), 1 + 2000, "20 s at 10 ms");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("bha_reach.summary.json")).unwrap()).unwrap();
    let pressures: Vec<f64> = summary["final_pressure_kpa"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(pressures.iter().any(|p| *p > 10.0), "the baseline pressurised the chambers: {pressures:?}");
    assert!(summary["air_supplied_l_anr"].as_f64().unwrap() > 0.0);
    assert!(summary["chambers"]["rmse_length_mm"].as_f64().unwrap() < 50.0, "{summary}");
    assert_eq!(summary["episode"]["policy"], "ff+pid-celm");
    // Identifying the baseline's models (seconds) is reported apart from the episode's wall
    // time (which was 24 s "at 1× real time" with the fit in it).
    let (build, wall) = (summary["policy_build_s"].as_f64().unwrap(), summary["wall_s"].as_f64().unwrap());
    assert!(build > wall, "the fit dominates and is not in wall_s: build {build} s, run {wall} s");
    assert!(stdout.contains("building the baseline (identifying its models"), "{stdout}");
}

#[test]
fn run_policy_option_picks_the_baseline() {
    let out = tempfile::tempdir().unwrap();
    let res = softpneu()
        .args(["run", "--quiet", "--policy", "pid", "--set", "task.episode_s=1.0", "--out"])
        .arg(out.path())
        .arg(common::scenarios_dir().join("bha_reach.toml"))
        .output()
        .unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    assert!(String::from_utf8_lossy(&res.stdout).contains("1.0 s simulated"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("bha_reach.summary.json")).unwrap()).unwrap();
    assert_eq!(summary["episode"]["policy"], "pid");
    // A scenario without a task has no episode for a policy.
    let res = softpneu().args(["run", "--policy", "pid"]).arg(common::scenarios_dir().join("pneumatic_demo.toml")).output().unwrap();
    assert!(!res.status.success());
    assert!(String::from_utf8_lossy(&res.stderr).contains("has no task"), "{}", String::from_utf8_lossy(&res.stderr));
}

#[test]
fn run_refuses_a_task_nothing_drives() {
    // The ExtenSA's feed-forward gives pressures; in valve mode no baseline applies.
    let res = softpneu()
        .args(["run", "--quiet", "--set", "controller.action_mode=valve"])
        .arg(common::scenarios_dir().join("extensa_reach.toml"))
        .output()
        .unwrap();
    assert_eq!(res.status.code(), Some(2));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("extensa_reach.toml") && err.contains("no `[program]` steps") && err.contains("--policy"), "{err}");
}

/// The cells of one Markdown table row, `\|` kept inside its cell.
fn cells(row: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut chars = row.trim().trim_matches('|').chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => out.last_mut().unwrap().push(chars.next().unwrap()),
            '|' => out.push(String::new()),
            c => out.last_mut().unwrap().push(c),
        }
    }
    out.into_iter().map(|c| c.trim().to_string()).collect()
}

/// Regression: meanings were cut at the first ". ", so "area A in Eq. 1" read "area A in Eq",
/// and a `|` in a meaning split its row.
#[test]
fn params_meanings_are_whole_sentences() {
    let res = softpneu().arg("params").output().unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    let rows: Vec<&str> = stdout.lines().skip(2).collect();
    assert!(rows.len() > 100, "{stdout}");
    for row in rows {
        let cells = cells(row);
        assert_eq!(cells.len(), 5, "five cells: {row}");
        let meaning = &cells[4];
        assert!(!meaning.is_empty(), "{row}");
        let last_word = meaning.rsplit([' ', '(']).next().unwrap();
        assert!(!["Eq", "Eqs", "Fig", "Figs", "e.g", "i.e", "cf", "vs"].contains(&last_word), "cut after an abbreviation: {row}");
        for (open, close) in [('(', ')'), ('[', ']')] {
            assert_eq!(meaning.matches(open).count(), meaning.matches(close).count(), "cut inside a bracket: {row}");
        }
    }
    assert!(stdout.contains("| Bellows effective area A in Eq. 1 |"), "{stdout}");
}

/// The repository's root.
fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// The lines of the ```sh blocks of a Markdown file, comments cut.
fn shell_lines(markdown: &str) -> Vec<String> {
    let mut out = vec![];
    let mut inside = false;
    for line in markdown.lines() {
        if line.starts_with("```") {
            inside = line == "```sh";
            continue;
        }
        if inside {
            let code = line.split(" #").next().unwrap().trim();
            if !code.is_empty() {
                out.push(code.to_string());
            }
        }
    }
    out
}

/// Regression: the README ran `cargo run --release -- run …` in one place and `softpneu run` in
/// another, and nothing put a `softpneu` on the PATH.
#[test]
fn readme_installs_the_command_and_spells_it_one_way() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let lines = shell_lines(&readme);
    // Two set-up commands: the first installs `softpneu` and runs the main job, the second the tests.
    assert_eq!(lines.first().map(String::as_str), Some("cargo install --locked --path . && softpneu reproduce"), "{lines:?}");
    assert_eq!(lines.get(1).map(String::as_str), Some("bash tests/run_all.sh"), "{lines:?}");
    let mut subcommands = std::collections::BTreeSet::new();
    for doc in ["README.md", "docs/reproduction.md", "docs/bha.md", "docs/compare.md", "docs/cluster.md"] {
        for line in shell_lines(&std::fs::read_to_string(repo().join(doc)).unwrap()) {
            assert!(!line.starts_with("cargo run"), "{doc}: spelled `softpneu …` everywhere, not `{line}`");
            if let Some(rest) = line.strip_prefix("softpneu ") {
                subcommands.insert(rest.split_whitespace().next().unwrap().to_string());
            }
        }
    }
    assert!(subcommands.len() >= 4, "{subcommands:?}");
    for sub in subcommands {
        let res = softpneu().args([sub.as_str(), "--help"]).output().unwrap();
        assert!(res.status.success(), "`softpneu {sub}` in the docs is a subcommand");
    }
}

/// Regression: the README's `compare` example ran one policy per env, so nothing was compared.
#[test]
fn readme_compare_example_compares_two_policies_on_an_env() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let example = readme
        .split('`')
        .find(|s| s.starts_with("softpneu compare ") && s.contains("--policy"))
        .expect("the README has a `softpneu compare … --policy …` example");
    let words: Vec<&str> = example.split_whitespace().collect();
    let policies: Vec<&str> = words.windows(2).filter(|w| w[0] == "--policy").map(|w| w[1]).collect();
    let envs: Vec<&str> = words[2..].iter().take_while(|w| !w.starts_with("--")).copied().collect();
    assert!(!envs.is_empty(), "{example}");
    for env in envs {
        let spec = softpneu::envs::registry::EnvSpec::get(env).unwrap();
        let model = softpneu::Model::new(softpneu::Scenario::builtin(spec.scenario, &[]).unwrap()).unwrap();
        let applying: Vec<&&str> = policies.iter().filter(|p| softpneu::policy::baseline_applies(p, &model).unwrap()).collect();
        assert!(applying.len() >= 2, "`{example}`: on {env} only {applying:?} run");
    }
}

/// Concurrent runs into one `--out` left a torn result set (a trace of one run beside the summary
/// of another) in 4 of 12 trials. A run holds the folder while it writes: a second one waits,
/// says so, and writes once the first is done.
#[test]
fn a_run_waits_for_another_writing_into_the_same_folder() {
    use std::io::BufRead;
    let out = tempfile::tempdir().unwrap();
    let lock = softpneu_output::files::lock_dir(out.path()).unwrap();
    let mut child = softpneu()
        .args(["run", "scenarios/pneumatic_demo.toml", "--seed", "3", "--out"])
        .arg(out.path())
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr).lines().map_while(|l| l.ok()) {
            let _ = tx.send(line);
        }
    });
    let waiting = rx.iter().find(|l| l.contains("waiting for another softpneu run writing into"));
    assert!(waiting.is_some(), "the run says it waits for the folder");
    let written =
        || std::fs::read_dir(out.path()).unwrap().filter(|e| !e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.')).count();
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(child.try_wait().unwrap().is_none(), "the run waits while the folder is held");
    assert_eq!(written(), 0, "nothing written while waiting");
    drop(lock);
    let status = child.wait().unwrap();
    assert!(status.success());
    assert!(written() >= 2, "the trace and the summary once the folder was free");
}

/// A fourth adversarial pass (docs/reliability.md): a program shorter than a control period, a
/// `--set` value over two lines, program steps that set nothing or share a time, a sweep value
/// given twice in two spellings and a `params` prefix that names nothing each exit 2 with the
/// cause named, rather than running with NaN output or silently dropping text.
#[test]
fn mistakes_a_fourth_adversarial_pass_found_exit_2_naming_the_cause() {
    let demo = common::scenarios_dir().join("pneumatic_demo.toml");
    let text = std::fs::read_to_string(&demo).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let variant = |name: &str, from: &str, to: &str| {
        assert!(text.contains(from), "{from}");
        let p = dir.path().join(name);
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        p.to_string_lossy().into_owned()
    };
    let demo = demo.to_string_lossy().into_owned();
    let empty = variant("empty.toml", "pressure_kpa = [120.0]", "pressure_kpa = []");
    let same_time = variant("same.toml", "t_s = 10.0", "t_s = 5.0");
    let out = dir.path().join("out").to_string_lossy().into_owned();
    let sweep = |grid: &'static str| {
        vec![
            "sweep",
            "ExtenSA-Reach-100ms-v0",
            "--policy",
            "zero",
            "--episodes",
            "1",
            "--no-figures",
            "--out",
            out.as_str(),
            "--grid",
            grid,
        ]
    };
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["check", &demo, "--set", "program.duration_s=0"], "shorter than one control period"),
        (vec!["check", &demo, "--set", "program.duration_s=5e-324"], "shorter than one control period"),
        (vec!["check", &demo, "--set", "controller.deadzone_kpa=1\nsim.seed=3"], "spans several lines"),
        (vec!["check", &empty], "give 1 or"),
        (vec!["check", &same_time], "must increase"),
        (vec!["params", "zzz"], "no field is `zzz`"),
        (sweep("controller.deadzone_kpa=1.0,1"), "twice"),
        (sweep("controller.deadzone_kpa=-0.0,0.0"), "twice"),
    ];
    for (args, cause) in cases {
        let res = softpneu().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&res.stderr);
        assert_eq!(res.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(cause), "{args:?}: {stderr}");
    }
    assert!(softpneu().args(["params", "arm"]).output().unwrap().status.success());
}

/// `softpneu run` of the paper's static-load scenario (§4.3) reports what the experiment
/// measures: the three estimators read before each load change and at the end, on a paper
/// model identified on the twin first. With the model given, its numbers are the experiment's
/// (`experiments::extensa::static_load` at the same seed) to within the difference of their
/// drivers; a user's copy with other payloads is read at its own changes.
#[test]
fn run_of_a_load_scenario_reports_its_estimates() {
    use softpneu::experiments::extensa::{static_load, StaticLoadSpec};
    let out = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| -> serde_json::Value {
        let res = softpneu()
            .args(["run", "--quiet", "--seed", "3", "--out"])
            .arg(out.path())
            .arg(common::scenarios_dir().join("extensa_static_load.toml"))
            .args(extra)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&res.stdout);
        assert!(res.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&res.stderr));
        assert!(stdout.contains("load estimates") && stdout.contains("ΔE kg"), "{stdout}");
        let text = std::fs::read_to_string(out.path().join("extensa_static_load.summary.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()["load_estimates"].clone()
    };
    let identified = run(&[]);
    let k = identified["identified_paper_model"]["stiffness_n_m"].as_f64().unwrap();
    assert!((550.0..680.0).contains(&k), "identified k {k} N/m");
    let readings = identified["readings"].as_array().unwrap();
    let at: Vec<(f64, f64)> = readings.iter().map(|r| (r["t_s"].as_f64().unwrap(), r["payload_kg"].as_f64().unwrap())).collect();
    assert_eq!(at, [(103.0, 0.92), (140.0, 1.84)]);

    let given = run(&["--set", "paper_model.stiffness_n_m=610"]);
    assert!(given["identified_paper_model"].is_null());
    let rig = softpneu::scenario::Rig::shipped(&["paper_model.stiffness_n_m=610".to_string()]);
    let experiment = static_load(&StaticLoadSpec::paper(), 3, &rig, &softpneu::error::no_progress).unwrap();
    for (r, e) in given["readings"].as_array().unwrap().iter().zip(&experiment.results) {
        for (key, want) in [("direct_kg", e.direct_kg), ("delta_a_kg", e.delta_a_kg), ("delta_e_kg", e.delta_e_kg)] {
            let got = r[key].as_f64().unwrap();
            assert!((got - want).abs() < 0.05 * e.mass_kg, "{key} at {} s: run {got} kg, experiment {want} kg", e.t_s);
        }
    }

    let other = run(&[
        "--set",
        "payload.events=[{t_s = 20, mass_kg = 0.5}]",
        "--set",
        "task.episode_s=40",
        "--set",
        "paper_model.stiffness_n_m=610",
    ]);
    let r = &other["readings"][0];
    assert_eq!((r["t_s"].as_f64(), r["payload_kg"].as_f64(), other["readings"].as_array().unwrap().len()), (Some(40.0), Some(0.5), 1));
    assert!(r["delta_e_kg"].as_f64().unwrap() > 0.0 && r["delta_e_error_pct"].as_f64().unwrap().is_finite());

    // Under a baseline given by --policy the run is that baseline's episode, not the experiment:
    // no identification, no readings.
    let res = softpneu()
        .args(["run", "--quiet", "--policy", "model-ff", "--set", "task.episode_s=2", "--out"])
        .arg(out.path())
        .arg(common::scenarios_dir().join("extensa_static_load.toml"))
        .output()
        .unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let text = std::fs::read_to_string(out.path().join("extensa_static_load.summary.json")).unwrap();
    assert!(serde_json::from_str::<serde_json::Value>(&text).unwrap().get("load_estimates").is_none(), "{text}");
}

/// `softpneu run` of the compliant scenario (the BHA paper's Fig. 8) reports what each of the
/// hand's moves did to the tip, measured as reproduce's interaction experiment measures it: a
/// move the episode reaches, from grip to let-go (grip 0.3 s + move 1.5 s + hold 3.5 s + release
/// 1.0 s), and none for a move drawn after the episode's end.
#[test]
fn run_of_the_compliant_scenario_reports_what_each_hand_move_did() {
    let out = tempfile::tempdir().unwrap();
    let res = softpneu()
        .args(["run", "--quiet", "--set", "task.episode_s=25", "--out"])
        .arg(out.path())
        .arg(common::scenarios_dir().join("bha_compliant.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&res.stderr));
    assert!(stdout.contains("hand move 1 (") && !stdout.contains("hand move 2"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("bha_compliant.summary.json")).unwrap()).unwrap();
    let moves = summary["hand_moves"].as_array().unwrap();
    assert_eq!(moves.len(), 1, "{summary}");
    let (grip, let_go) = (moves[0]["grip_s"].as_f64().unwrap(), moves[0]["let_go_s"].as_f64().unwrap());
    assert!((9.0..=13.01).contains(&grip) && (let_go - grip - 6.3).abs() < 0.02, "grip {grip} s, let go {let_go} s");
    assert!(moves[0]["moved_cm"].as_f64().unwrap() > 1.0 && moves[0]["kept_pct"].as_f64().unwrap().is_finite(), "{moves:?}");
}
