//! `softpneu reproduce`: the reduced run writes every figure, trace and summary key, the papers'
//! claims hold on it, it is deterministic, and its numbers come from the simulation (a changed
//! scenario parameter moves them).

use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn reproduce(out: &Path, extra: &[&str]) -> Value {
    let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["reproduce", "--quick", "--quiet", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&res.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn num(v: &Value, path: &str) -> f64 {
    let mut cur = v;
    for k in path.split('.') {
        cur = cur.get(k).unwrap_or_else(|| panic!("summary.json has no `{path}` (missing `{k}`)"));
    }
    cur.as_f64().unwrap_or_else(|| panic!("`{path}` = {cur} is not a number"))
}

/// The keys docs/reproduction.md documents, each a finite number in the quick run.
const KEYS: [&str; 28] = [
    "extensa.identification.paper_stiffness_n_m",
    "extensa.identification.hysteresis_band_deg",
    "extensa.tracking.rmse_alpha_deg",
    "extensa.tracking.rmse_beta_deg",
    "extensa.tracking.rmse_length_mm",
    "extensa.sinusoid.delta_a_error_pct_05kg",
    "extensa.sinusoid.delta_a_error_pct_09kg",
    "extensa.static_load.alpha_free_deg",
    "extensa.static_load.model_alpha_free_deg",
    "extensa.static_load.alpha_loaded_deg",
    "extensa.static_load.delta_a_error_pct",
    "extensa.static_load.delta_e_error_pct",
    "extensa.static_load.direct_error_pct",
    "extensa.deadzone_sweep.delta_a_error_pct_at_2",
    "extensa.payload_sweep.delta_e_error_pct_at_1",
    "extensa.deadzone_tradeoff.oscillation_kpa_at_0",
    "extensa.deadzone_tradeoff.openings_per_s_at_2",
    "extensa.deadzone_tradeoff.steady_error_kpa_at_2",
    "extensa.deadzone_tradeoff.proportional_oscillation_kpa_at_0",
    "bha.collection.segment1_length_min_m",
    "bha.table2.segment1_lm_test_mbar",
    "bha.table2.segment3_celm_test_mbar",
    "bha.convergence.celm_mean_s_at_1cm",
    "bha.convergence.celm_faster_pct",
    "bha.threshold.resting_error_mean_mbar",
    "bha.threshold.threshold_mbar",
    "bha.interaction.compliant_push1_moved_cm",
    "bha.interaction.plain_push1_kept_pct",
];

#[test]
fn quick_run_writes_everything_and_the_papers_claims_hold() {
    let dir = tempfile::tempdir().unwrap();
    let s = reproduce(dir.path(), &[]);
    for k in KEYS {
        assert!(num(&s, k).is_finite(), "{k}");
    }
    assert_eq!(num(&s, "paper.extensa.static_load.delta_a_error_pct"), 60.0);
    assert_eq!(num(&s, "paper.bha.threshold.threshold_mbar"), 60.0);
    let checks = s["checks"].as_object().unwrap();
    assert!(checks.len() >= 8);
    for (k, v) in checks {
        assert_eq!(v, &Value::Bool(true), "the papers' claim `{k}` fails on the quick run");
    }
    assert!(s["extensa"]["deadzone_tradeoff"].get("sensor_precision_kpa").is_none(), "an input is not reported as a result");
    for k in
        ["limit_cycle_without_deadzone", "steady_at_2kpa_deadzone", "valves_quiet_at_2kpa_deadzone", "steady_error_grows_with_deadzone"]
    {
        assert!(checks.contains_key(k), "the trade-off's claim `{k}` is checked");
    }
    let tradeoff = &s["extensa"]["deadzone_tradeoff"];
    assert_eq!(tradeoff["deadzone_kpa"].as_array().unwrap().len(), tradeoff["openings_per_s"].as_array().unwrap().len());
    let sweep = s["extensa"]["deadzone_sweep"]["deadzone_kpa"].as_array().unwrap();
    assert_eq!(sweep.len(), s["extensa"]["deadzone_sweep"]["delta_e_error_pct"].as_array().unwrap().len());
    for f in [
        "fig_extensa_identification.png",
        "fig_extensa_tracking.png",
        "fig_extensa_sinusoid.png",
        "fig_extensa_static_load.png",
        "fig_extensa_estimator_errors.png",
        "fig_extensa_deadzone_sweep.png",
        "fig_extensa_payload_sweep.png",
        "fig_extensa_deadzone_tradeoff.png",
        "fig_bha_table2.png",
        "fig_bha_convergence.png",
        "fig_bha_resting_errors.png",
        "fig_bha_interaction.png",
    ] {
        let bytes = std::fs::read(dir.path().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(&bytes[..4], b"\x89PNG", "{f}");
    }
    for f in [
        "extensa_identification.csv",
        "extensa_tracking.csv",
        "extensa_sinusoid_05kg.csv",
        "extensa_sinusoid_09kg.csv",
        "extensa_static_load.csv",
        "extensa_deadzone_sweep.csv",
        "extensa_payload_sweep.csv",
        "extensa_deadzone_tradeoff.csv",
        "bha_collection.csv",
        "bha_table2.csv",
        "bha_convergence_runs.csv",
        "bha_convergence_trace.csv",
        "bha_resting_errors.csv",
        "bha_interaction_compliant.csv",
        "bha_interaction_plain.csv",
    ] {
        let text = std::fs::read_to_string(dir.path().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        let mut lines = text.lines();
        let width = lines.next().unwrap().split(',').count();
        let rows: Vec<&str> = lines.collect();
        assert!(!rows.is_empty(), "{f} has rows");
        assert!(rows.iter().all(|r| r.split(',').count() == width), "{f}: ragged rows");
    }
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(report.contains("| quantity | paper | softpneu |") && report.contains("`extensa.static_load.delta_e_error_pct`"));

    // Deterministic: the same invocation gives the same numbers.
    let dir2 = tempfile::tempdir().unwrap();
    let mut again = reproduce(dir2.path(), &[]);
    let mut first = s.clone();
    first.as_object_mut().unwrap().remove("wall_s");
    again.as_object_mut().unwrap().remove("wall_s");
    assert_eq!(first, again, "two runs differ");
}

/// Every reproduced number carries a label, calibrated-on or held-out, in `summary.json`
/// (`labels`, mirroring `extensa` and `bha`) and in the tables of report.md; the numbers the
/// still-chosen values were set to match are calibrated-on, the rest held-out; and the paper
/// model the experiments use is the one identified on the twin in the same run.
#[test]
fn every_reproduced_key_has_a_label_and_the_paper_model_is_identified() {
    let dir = tempfile::tempdir().unwrap();
    let s = reproduce(dir.path(), &[]);
    let mut n = 0;
    for robot in ["extensa", "bha"] {
        for (exp, obj) in s[robot].as_object().unwrap() {
            for key in obj.as_object().unwrap().keys() {
                let label = &s["labels"][robot][exp][key];
                assert!(
                    label == "calibrated-on" || label == "held-out",
                    "summary key `{robot}.{exp}.{key}` has label {label} (want calibrated-on or held-out)"
                );
                n += 1;
            }
        }
        assert_eq!(
            s["labels"][robot].as_object().unwrap().len(),
            s[robot].as_object().unwrap().len(),
            "{robot}: labels for unknown sections"
        );
    }
    assert!(n > 120, "{n} keys");
    let label = |k: &str| s["labels"][k.split('.').next().unwrap()][k.split('.').nth(1).unwrap()][k.split('.').nth(2).unwrap()].clone();
    for k in
        ["extensa.static_load.delta_e_error_pct", "extensa.static_load.model_alpha_free_deg", "extensa.sinusoid.delta_a_error_pct_05kg"]
    {
        assert_eq!(label(k), "calibrated-on", "{k}");
    }
    for k in ["extensa.static_load.delta_e_error_pct_load2", "extensa.sinusoid.delta_a_error_pct_09kg", "extensa.tracking.rmse_alpha_deg"] {
        assert_eq!(label(k), "held-out", "{k}");
    }
    // Sweep points that repeat the calibration's protocol at (nearly) its settings are not
    // held-out: the quick sweep's 4 kPa deadzone and its 1 kg payload.
    for k in ["extensa.deadzone_sweep.delta_e_error_pct_at_4", "extensa.payload_sweep.delta_e_error_pct_at_1"] {
        assert_eq!(label(k), "calibrated-on", "{k}");
    }
    assert_eq!(label("extensa.deadzone_sweep.delta_e_error_pct_at_0"), "held-out");
    assert_eq!(label("bha.threshold.threshold_mbar"), "held-out");
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(report.contains("| unit | basis | key |") && !report.contains("unlabelled"));
    assert!(report.contains("| calibrated-on | `extensa.static_load.delta_e_error_pct` |"), "{report}");

    // The identification sees only the rig: a stiffer twin is identified stiffer, and the
    // experiments' model follows (the modelled free-state α drops with a stiffer model).
    let k = num(&s, "extensa.identification.paper_stiffness_n_m");
    assert!((550.0..700.0).contains(&k), "identified k = {k} N/m");
    let dir2 = tempfile::tempdir().unwrap();
    let stiff = reproduce(dir2.path(), &["--only", "static-load", "--extensa-set", "arm.stiffness_compression_n_m=700"]);
    let k2 = num(&stiff, "extensa.identification.paper_stiffness_n_m");
    assert!(k2 > k + 80.0, "{k2} vs {k}");
    assert_eq!(stiff["extensa_overrides"], serde_json::json!(["arm.stiffness_compression_n_m=700"]));
    // A run with overrides is a modified rig, in the summary and in the report.
    for (key, label) in stiff["labels"]["extensa"]["static_load"].as_object().unwrap() {
        assert_eq!(label, "modified-rig", "extensa.static_load.{key}");
    }
    let report2 = std::fs::read_to_string(dir2.path().join("report.md")).unwrap();
    assert!(report2.contains("| modified-rig | `extensa.static_load.delta_e_error_pct` |"), "{report2}");
    // An explicit paper-model stiffness overrides the identified one in the experiments.
    let dir3 = tempfile::tempdir().unwrap();
    let given = reproduce(dir3.path(), &["--only", "static-load", "--extensa-set", "paper_model.stiffness_n_m=900"]);
    // (its Eq. 8 asks for more pressure for the same 57° command, and the arm bends further)
    let (a_id, a_given) = (num(&s, "extensa.static_load.alpha_free_deg"), num(&given, "extensa.static_load.alpha_free_deg"));
    assert!(a_given > a_id + 5.0, "a 900 N/m model overdrives the arm: {a_given}° vs {a_id}°");
}

/// `--doc PAGE` rewrites each generated block of the page from the run (a section's rows with
/// their labels; `sensitivity`: the study of the still-fitted values), leaves the hand-written
/// text and the blocks of sections the run left out alone, and copies the figures beside it; a
/// page without blocks or with an unknown one is a clear error that leaves it untouched.
#[test]
fn doc_regenerates_the_generated_blocks_and_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("page.md");
    let block = |name: &str, body: &str| format!("<!-- begin generated: {name} -->\n{body}\n<!-- end generated -->\n");
    let before = format!(
        "# page\n\nhand-written\n\n{}\nbetween\n\n{}\n{}\ntail\n",
        block("extensa.static_load", "stale"),
        block("bha.table2", "kept"),
        block("sensitivity", "stale")
    );
    std::fs::write(&page, &before).unwrap();
    let out = dir.path().join("out");
    let s = reproduce(&out, &["--only", "static-load", "--doc", page.to_str().unwrap()]);
    let text = std::fs::read_to_string(&page).unwrap();
    assert!(text.starts_with("# page\n\nhand-written\n") && text.ends_with("<!-- end generated -->\n\ntail\n"), "{text}");
    assert!(!text.contains("stale") && text.contains("\nbetween\n") && text.contains(&block("bha.table2", "kept")), "{text}");
    let obj = s["extensa"]["static_load"].as_object().unwrap();
    assert!(obj.len() > 10);
    for key in obj.keys() {
        let line = text.lines().find(|l| l.ends_with(&format!("`extensa.static_load.{key}` |"))).unwrap_or_else(|| panic!("{key} missing"));
        assert!(line.contains(&format!("| {} |", s["labels"]["extensa"]["static_load"][key].as_str().unwrap())), "{line}");
    }
    let sens: Vec<&str> =
        text.lines().filter(|l| l.starts_with("| slip force") || l.starts_with("| payload offset") || l.starts_with("| bellows")).collect();
    assert_eq!(sens.len(), 8, "{text}");
    // ×0.5 and ×1.5 of the payload offset move the ΔE error (the table is computed, not copied).
    let offset: Vec<&str> = sens.iter().filter(|l| l.starts_with("| payload offset")).copied().collect();
    assert_ne!(offset[0].split('|').nth(6), offset[1].split('|').nth(6), "{offset:?}");
    for f in ["fig_extensa_identification.png", "fig_extensa_static_load.png"] {
        assert!(dir.path().join("figures").join(f).is_file(), "{f}");
    }

    for (name, body, want) in [
        ("bare.md", "no markers\n".to_string(), "no generated block"),
        ("typo.md", block("extensa.static_loads", "x"), "unknown generated block \"extensa.static_loads\""),
        ("open.md", "<!-- begin generated: sensitivity -->\nx\n".to_string(), "has no"),
    ] {
        let bad = dir.path().join(name);
        std::fs::write(&bad, &body).unwrap();
        let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
            .args(["reproduce", "--quick", "--quiet", "--only", "static-load", "--doc"])
            .arg(&bad)
            .arg("--out")
            .arg(dir.path().join("never"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&res.stderr);
        assert!(!res.status.success() && err.contains(name) && err.contains(want), "{name}: {err}");
        assert_eq!(std::fs::read_to_string(&bad).unwrap(), body);
        assert!(!dir.path().join("never").exists(), "{name}: the page is checked before the run");
    }
}

/// Regression: report.md neither showed nor linked a figure, and Fig. 8's trace kept one
/// control period in ten, so the model error never reached T in it although the compliant
/// mode adapted.
#[test]
fn report_shows_every_figure_and_the_interaction_trace_has_every_period() {
    let dir = tempfile::tempdir().unwrap();
    let s = reproduce(dir.path(), &["--only", "bha", "--only", "static-load"]);
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    let mut figures: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.starts_with("fig_") && f.ends_with(".png"))
        .collect();
    figures.sort();
    assert!(figures.len() >= 6, "{figures:?}");
    for f in &figures {
        assert!(report.contains(&format!("]({f})")), "report.md shows {f}");
    }
    let text = std::fs::read_to_string(dir.path().join("bha_interaction_compliant.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (t, err, thr, adapting) = (at("time_s"), at("model_error_mbar"), at("threshold_mbar"), at("adapting"));
    assert!(rows.windows(2).all(|w| (w[1][t] - w[0][t] - 0.01).abs() < 1e-6), "one row per 10 ms control period");
    assert!(num(&s, "bha.interaction.compliant_adapting_s") > 0.0);
    let adapted: Vec<&Vec<f64>> = rows.iter().filter(|r| r[adapting] == 1.0).collect();
    assert!(!adapted.is_empty(), "the periods that adapted are in the trace");
    assert!(adapted.iter().all(|r| r[err] > r[thr]), "each adapted where the error it saw exceeded T");
    assert!(rows.iter().filter(|r| r[adapting] == 0.0).all(|r| r[err] <= r[thr]));
}

/// Every number comes from a simulation run in the invocation: changing a scenario parameter
/// of either robot moves the numbers of that robot's experiments.
#[test]
fn a_changed_scenario_parameter_moves_the_numbers() {
    let base_dir = tempfile::tempdir().unwrap();
    let base = reproduce(base_dir.path(), &["--only", "static-load", "--only", "bha"]);
    let dir = tempfile::tempdir().unwrap();
    let changed = reproduce(
        dir.path(),
        &[
            "--only",
            "static-load",
            "--only",
            "bha",
            "--extensa-set",
            "arm.stiffness_compression_n_m=700",
            "--bha-set",
            "cable_sensor.noise_std_mm=3",
        ],
    );
    for k in [
        "extensa.static_load.alpha_free_deg",
        "extensa.static_load.delta_a_kg",
        "bha.table2.segment1_celm_test_mbar",
        "bha.threshold.threshold_mbar",
    ] {
        let (a, b) = (num(&base, k), num(&changed, k));
        println!("{k}: {a} → {b}");
        assert!((a - b).abs() > 1e-6 * a.abs().max(1.0), "{k} did not move ({a} → {b})");
    }
    assert_eq!(changed["extensa_overrides"][0], "arm.stiffness_compression_n_m=700");
    assert!(changed.get("extensa").unwrap().get("tracking").is_none(), "--only skips the other experiments");
}

/// `--extensa-rig` / `--bha-rig`: a rig file of the user's takes the shipped rig's place under
/// every experiment. A copy of the shipped rigs with one value changed gives, number for number,
/// what the same change as `--extensa-set` / `--bha-set` gives; a file with an experiment's
/// protocol or of the other robot is refused before anything runs, naming the field.
#[test]
fn a_users_rig_file_stands_in_for_the_shipped_rig() {
    let rigs = tempfile::tempdir().unwrap();
    let shipped = |name: &str| std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name)).unwrap();
    let extensa = shipped("extensa.toml").replacen("[arm]\n", "[arm]\nstiffness_compression_n_m = 700.0\n", 1);
    let bha = shipped("bha.toml").replacen("noise_std_mm = 0.8", "noise_std_mm = 3.0", 1);
    assert!(extensa.contains("= 700.0") && bha.contains("noise_std_mm = 3.0"));
    let (extensa_rig, bha_rig) = (rigs.path().join("my_extensa.toml"), rigs.path().join("my_bha.toml"));
    std::fs::write(&extensa_rig, extensa).unwrap();
    std::fs::write(&bha_rig, bha).unwrap();
    let only = ["--only", "static-load", "--only", "bha"];
    let by_file_dir = tempfile::tempdir().unwrap();
    let mut args = only.to_vec();
    let (e, b) = (extensa_rig.to_str().unwrap(), bha_rig.to_str().unwrap());
    args.extend(["--extensa-rig", e, "--bha-rig", b]);
    let by_file = reproduce(by_file_dir.path(), &args);
    let by_set_dir = tempfile::tempdir().unwrap();
    let mut args = only.to_vec();
    args.extend(["--extensa-set", "arm.stiffness_compression_n_m=700", "--bha-set", "cable_sensor.noise_std_mm=3"]);
    let by_set = reproduce(by_set_dir.path(), &args);
    for robot in ["extensa", "bha"] {
        assert_eq!(by_file[robot], by_set[robot], "{robot}: the rig file and the same overrides differ");
        assert_eq!(by_file["labels"][robot], by_set["labels"][robot]);
    }
    assert_eq!(by_file["extensa_rig"], e);
    assert_eq!(by_file["labels"]["extensa"]["static_load"]["delta_a_kg"], "modified-rig");
    let base_dir = tempfile::tempdir().unwrap();
    let base = reproduce(base_dir.path(), &only);
    assert_ne!(base["extensa"], by_file["extensa"], "the rig file changed nothing");

    let refused = |flag: &str, file: &Path| {
        let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
            .args(["reproduce", "--quick", "--quiet", "--only", "static-load", "--out"])
            .arg(by_file_dir.path())
            .arg(flag)
            .arg(file)
            .output()
            .unwrap();
        assert_eq!(res.status.code(), Some(2));
        String::from_utf8_lossy(&res.stderr).into_owned()
    };
    let scenarios = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let err = refused("--extensa-rig", &scenarios.join("extensa_static_load.toml"));
    assert!(err.contains("payload.events") && err.contains("protocol"), "{err}");
    let err = refused("--bha-rig", &extensa_rig);
    assert!(err.contains("scenario.robot") && err.contains("my_extensa.toml"), "{err}");
    // The overrides are held to the same: what hangs is the experiment's.
    let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["reproduce", "--quick", "--quiet", "--only", "payload-sweep", "--extensa-set", "payload.mass_kg=1.0", "--out"])
        .arg(by_file_dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.code() == Some(2) && err.contains("payload.mass_kg") && err.contains("protocol"), "{err}");
}

#[test]
fn unknown_experiment_and_bad_override_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["reproduce", "--quick", "--quiet", "--only", "fig99", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && err.contains("fig99") && err.contains("static-load"), "{err}");
    let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["reproduce", "--quick", "--quiet", "--only", "static-load", "--extensa-set", "controller.deadzone_kpa=-3", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && err.contains("controller.deadzone_kpa") && err.contains("-3"), "{err}");
}

/// Matches a key against a documented pattern: `{a,b,}` alternatives, `<k>` digits, `<x>`
/// digits and underscores.
fn matches(pattern: &str, key: &str) -> bool {
    if let Some(rest) = pattern.strip_prefix('{') {
        let close = rest.find('}').expect("closed alternative");
        return rest[..close].split(',').any(|alt| matches(&format!("{alt}{}", &rest[close + 1..]), key));
    }
    for (token, allowed) in [("<k>", "0123456789"), ("<x>", "0123456789_")] {
        if let Some(rest) = pattern.strip_prefix(token) {
            let run = key.chars().take_while(|c| allowed.contains(*c)).count();
            return (1..=run).any(|n| matches(rest, &key[n..]));
        }
    }
    match (pattern.chars().next(), key.chars().next()) {
        (None, None) => true,
        (Some(p), Some(k)) if p == k => matches(&pattern[p.len_utf8()..], &key[k.len_utf8()..]),
        _ => false,
    }
}

/// docs/reproduction.md documents every key of `summary.json` under `extensa` and `bha`, and
/// every documented pattern is used.
#[test]
fn docs_document_every_summary_key() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/reproduction.md")).unwrap();
    let block =
        doc.split("```text\n").find(|b| b.starts_with("extensa.identification")).expect("the key block").split("```").next().unwrap();
    let patterns: Vec<&str> = block.lines().filter(|l| !l.is_empty()).collect();
    assert!(matches("a{b,}<k>_{x,y}<x>cm", "a3_y0_35cm") && matches("a{b,}", "a") && !matches("a<k>", "a"));
    let dir = tempfile::tempdir().unwrap();
    let s = reproduce(dir.path(), &[]);
    let mut used = vec![false; patterns.len()];
    for robot in ["extensa", "bha"] {
        for (exp, obj) in s[robot].as_object().unwrap() {
            for key in obj.as_object().unwrap().keys() {
                let full = format!("{robot}.{exp}.{key}");
                let hit = patterns.iter().position(|p| matches(p, &full));
                assert!(hit.is_some(), "summary key `{full}` is not documented in docs/reproduction.md");
                used[hit.unwrap()] = true;
            }
        }
    }
    for (p, u) in patterns.iter().zip(used) {
        assert!(u, "documented pattern `{p}` matches no key of the run");
    }
    // Every section's numbers are a generated block of the page (so `--doc` keeps them current),
    // filled, and the sensitivity study of the still-chosen values is there.
    for robot in ["extensa", "bha"] {
        for exp in s[robot].as_object().unwrap().keys() {
            let marker = format!("<!-- begin generated: {robot}.{exp} -->\n");
            let body = doc.split(&marker).nth(1).unwrap_or_else(|| panic!("docs/reproduction.md has no generated block {robot}.{exp}"));
            assert!(
                body.split("<!-- end generated -->").next().unwrap().contains(&format!("`{robot}.{exp}.")),
                "{robot}.{exp}: empty block"
            );
        }
    }
    // The claims the page lists are the ones the run checks (a generated block).
    let block = doc.split("<!-- begin generated: checks -->\n").nth(1).expect("the checks block");
    let listed: Vec<&str> = block
        .split("<!-- end generated -->")
        .next()
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("| `").and_then(|r| r.split('`').next()))
        .collect();
    let run: Vec<&str> = s["checks"].as_object().unwrap().keys().map(String::as_str).collect();
    let mut sorted = listed.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, run, "docs/reproduction.md's claims against the run's");
    let sens = doc.split("<!-- begin generated: sensitivity -->\n").nth(1).expect("the sensitivity block");
    let rows =
        sens.split("<!-- end generated -->").next().unwrap().lines().filter(|l| l.starts_with("| ") && !l.starts_with("| value")).count();
    assert_eq!(rows, 9, "defaults and ×0.5, ×1.5 of four values");
}

/// The printed tables and every file of a run, the wall-time fields masked: `summary.json`'s
/// `wall_s`, `report.md`'s "N s wall time" and the closing "N s. Results in DIR" line.
fn run_at_threads(out: &Path, threads: &str, only: &[&str]) -> (String, Vec<(String, Vec<u8>)>) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_softpneu"));
    cmd.args(["reproduce", "--quick", "--quiet", "--num-threads", threads, "--out"]).arg(out);
    for o in only {
        cmd.args(["--only", o]);
    }
    let res = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout).into_owned();
    assert!(res.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&res.stderr));
    let printed: Vec<&str> = stdout.lines().filter(|l| !l.contains(" s. Results in ")).collect();
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| {
            let path = e.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let mut bytes = std::fs::read(&path).unwrap();
            if name == "summary.json" {
                let mut v: Value = serde_json::from_slice(&bytes).unwrap();
                assert!(v.as_object_mut().unwrap().remove("wall_s").is_some());
                bytes = serde_json::to_vec_pretty(&v).unwrap();
            } else if name == "report.md" {
                let text = String::from_utf8(bytes).unwrap();
                let (head, rest) = text.split_once(" s wall time.").expect("report.md states its wall time");
                bytes = format!("{}{rest}", head.rsplit_once(", ").unwrap().0).into_bytes();
            }
            (name, bytes)
        })
        .collect();
    files.sort();
    (printed.join("\n"), files)
}

/// Bit-identical for any thread count: every unit owns its seed and the results are assembled
/// in a fixed order, so one thread and two give the same tables, CSVs, figures and summary.
#[test]
fn one_thread_and_two_give_the_same_files_byte_for_byte() {
    let only = ["sinusoid", "deadzone-sweep", "deadzone-tradeoff", "bha"];
    let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (printed1, files1) = run_at_threads(d1.path(), "1", &only);
    let (printed2, files2) = run_at_threads(d2.path(), "2", &only);
    assert_eq!(printed1, printed2, "the printed tables differ");
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&files1), names(&files2));
    assert!(files1.iter().any(|(n, _)| n == "extensa_deadzone_tradeoff.csv") && files1.iter().any(|(n, _)| n == "bha_table2.csv"));
    for ((name, a), (_, b)) in files1.iter().zip(&files2) {
        assert!(a == b, "{name} differs between 1 and 2 threads");
    }
}

#[test]
fn a_bad_thread_count_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["reproduce", "--quick", "--quiet", "--only", "static-load", "--num-threads", "0", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && err.contains("num_threads") && err.contains("1024"), "{err}");
}
