//! System identification (`softpneu::fit`, `softpneu fit`): parameters of a "rig" (a twin with
//! known perturbations and its sensors' noise on) recovered within their confidence intervals
//! from its logs; bad logs refused with the file, column and row; the CLI's files.

use softpneu::error::LogError;
use softpneu::fit::{self, FitOptions, FitResult, Log, ParamSpec};
use softpneu::scenario::parse_override;
use softpneu::{Error, Model, Scenario};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/fit/extensa_valves.toml")
}

fn overrides(sets: &[&str]) -> Vec<(String, toml::Value)> {
    sets.iter().map(|s| parse_override(s).unwrap()).collect()
}

/// The rig: the example scenario with `truth` overrides, noise at the scenario's levels.
fn rig_log(truth: &[&str], seed: u64, label: &str, nominal: &Model) -> Log {
    let rig = Arc::new(Model::new(Scenario::load(Some(&example()), &overrides(truth)).unwrap()).unwrap());
    let trace = softpneu::protocol::run(rig, seed, &softpneu::error::no_progress).unwrap();
    Log::from_trace(label, &trace, nominal, None).unwrap()
}

fn assert_recovered(r: &FitResult, truth: &[(&str, f64)]) {
    for (field, value) in truth {
        let p = r.params.iter().find(|p| p.field == *field).unwrap();
        assert!(p.ci95[0] <= *value && *value <= p.ci95[1], "{field}: truth {value} outside the CI {:?} (fitted {})", p.ci95, p.value);
        // The fit learnt something: the start lies outside the interval.
        assert!(!(p.ci95[0] <= p.initial && p.initial <= p.ci95[1]), "{field}: the start {} is inside the CI {:?}", p.initial, p.ci95);
    }
}

/// The rig's log from `softpneu run` of the valve example (CSV, 6 decimals) with `seed`.
fn valve_rig_csv(dir: &Path, seed: u64) -> PathBuf {
    let o = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", example().to_str().unwrap(), "--out", dir.to_str().unwrap(), "--seed", &seed.to_string(), "--quiet"])
        .args(["--set", "tube.length_m=3.0", "--set", "arm.damping_n_s_m=3.0", "--set", "pressure_sensor.delay_s=0.0037"])
        .output()
        .unwrap();
    assert!(o.status.success());
    dir.join("extensa_valves.csv")
}

#[test]
fn recovers_tube_length_damping_and_pressure_sensor_delay_within_their_cis() {
    let scenario = Scenario::from_file(example()).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let params: Vec<ParamSpec> = ["tube.length_m=0.5..5", "arm.damping_n_s_m=0.1..20", "pressure_sensor.delay_s=0..0.02"]
        .iter()
        .map(|s| ParamSpec::parse(s).unwrap())
        .collect();
    let truth = [("tube.length_m", 3.0), ("arm.damping_n_s_m", 3.0), ("pressure_sensor.delay_s", 0.0037)];
    // On the segmented line a longer tube and a later reading both delay the chamber's response,
    // so the two trade against each other: the worked example uses six starts.
    let opts = FitOptions { starts: 6, ..FitOptions::default() };
    // Three rigs (noise seeds 1–3): a 95 % interval misses now and then, so each truth must lie
    // in at least two of the three intervals and every estimate within four standard errors.
    let mut covered = [0usize; 3];
    let mut first = None;
    for seed in 1..=3u64 {
        let dir = tempfile::tempdir().unwrap();
        let log = Log::read_csv(&valve_rig_csv(dir.path(), seed), &nominal, None).unwrap();
        let r = fit::fit(&scenario, &[], &[log], &params, &opts).unwrap();
        for (k, (field, value)) in truth.iter().enumerate() {
            let p = &r.params[k];
            assert_eq!(p.field, *field);
            let se = (p.ci95[1] - p.ci95[0]) / (2.0 * 1.96);
            assert!((p.value - value).abs() < 4.0 * se, "seed {seed}, {field}: fitted {} is over 4 SE ({se}) from {value}", p.value);
            covered[k] += usize::from(p.ci95[0] <= *value && *value <= p.ci95[1]);
            assert!(!(p.ci95[0] <= p.initial && p.initial <= p.ci95[1]), "{field}: the start {} is inside the CI {:?}", p.initial, p.ci95);
        }
        assert!(r.warnings.iter().all(|w| w.contains("skipped")), "{:?}", r.warnings);
        // The weights are the sensors' noise, so a right twin leaves σ² ≈ 1.
        assert!((0.8..1.3).contains(&r.sigma2), "σ² = {}", r.sigma2);
        for s in &r.signals {
            assert!(s.rms_after <= s.rms_before * 1.02, "{}: {} → {}", s.name, s.rms_before, s.rms_after);
        }
        // The delay settles on a sample instant (1 kHz).
        let d = r.params[2].value * 1000.0;
        assert!((d - d.round()).abs() < 1e-9, "delay {d} ms");
        first.get_or_insert(r);
    }
    for (k, (field, _)) in truth.iter().enumerate() {
        assert!(covered[k] >= 2, "{field}: the truth is inside {} of 3 intervals", covered[k]);
    }
    // docs/fitting.md prints the seed-1 fit: its lines are these numbers.
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/fitting.md")).unwrap();
    for p in &first.unwrap().params {
        let line = format!("{:<36} {:>14.6} {:>14.6}   [{:>12.6}, {:>12.6}]", p.field, p.initial, p.value, p.ci95[0], p.ci95[1]);
        assert!(doc.contains(&line), "docs/fitting.md lacks `{line}`");
    }
}

#[test]
fn recovers_valve_conductance_stiffness_and_pressure_bias_from_two_logs_and_flags_a_flat_field() {
    let scenario = Scenario::from_file(example()).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let truth = ["valve.sonic_conductance_dm3_s_bar=0.22", "arm.stiffness_compression_n_m=650.0", "pressure_sensor.bias_kpa=0.8"];
    let mut logs = [rig_log(&truth, 3, "rig-a", &nominal), rig_log(&truth, 4, "rig-b", &nominal)];
    // A rig without the force sensor's columns.
    for l in logs.iter_mut() {
        l.signals.retain(|(s, _)| !matches!(s, softpneu::fit::Signal::Force(_)));
    }
    let params: Vec<ParamSpec> = [
        "valve.sonic_conductance_dm3_s_bar=0.05..1",
        "arm.stiffness_compression_n_m=200..2000",
        "force_sensor.bias_n=-1..1",
        "pressure_sensor.bias_kpa=-3..3",
    ]
    .iter()
    .map(|s| ParamSpec::parse(s).unwrap())
    .collect();
    let opts = FitOptions { starts: 2, seed: 5, ..Default::default() };
    let r = fit::fit(&scenario, &[], &logs, &params, &opts).unwrap();
    assert_recovered(
        &r,
        &[("valve.sonic_conductance_dm3_s_bar", 0.22), ("arm.stiffness_compression_n_m", 650.0), ("pressure_sensor.bias_kpa", 0.8)],
    );
    assert_eq!(r.starts.len(), 2);
    // No signal sees the force sensor: flat, its interval the box, and said so.
    assert_eq!(r.params[2].ci95, [-1.0, 1.0]);
    assert!(r.warnings.iter().any(|w| w.starts_with("force_sensor.bias_n") && w.contains("flat")), "{:?}", r.warnings);
    assert!(
        r.warnings.iter().all(|w| !w.contains("valve.sonic") && !w.contains("stiffness") && !w.contains("pressure_sensor")),
        "{:?}",
        r.warnings
    );
    // Deterministic: the same numbers, bit for bit, on one thread as on all.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let again = pool.install(|| fit::fit(&scenario, &[], &logs, &params, &opts).unwrap());
    assert_eq!(r.params, again.params);
    assert_eq!(r.starts, again.starts);
}

#[test]
fn strongly_correlated_fields_are_warned_about_and_weakly_correlated_ones_not() {
    // A log that fills chambers from the supply through choked valves: the mass flow goes
    // with C · p_supply, so the valve's conductance and the supply pressure trade off (the
    // log identifies their product); the dead volume and the tube's bore do not.
    let scenario = Scenario::from_file(example()).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let log = rig_log(&[], 1, "rig", &nominal);
    let fit_pair = |a: &str, b: &str| {
        let params = [ParamSpec::parse(a).unwrap(), ParamSpec::parse(b).unwrap()];
        fit::fit(&scenario, &[], std::slice::from_ref(&log), &params, &FitOptions::default()).unwrap()
    };
    let r = fit_pair("valve.sonic_conductance_dm3_s_bar=0.05..1", "supply.pressure_kpa=100..300");
    assert!(r.correlation[0][1] < -0.95, "{:?}", r.correlation);
    assert!(r.warnings.iter().any(|w| w.contains("strongly correlated") && w.contains("supply.pressure_kpa")), "{:?}", r.warnings);
    let r = fit_pair("chamber.dead_volume_ml=5..80", "tube.inner_diameter_mm=2..8");
    assert!(r.correlation[0][1].abs() < 0.95, "{:?}", r.correlation);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn an_npz_log_reads_as_its_trace_and_a_bad_one_names_the_array() {
    let model = Model::new(Scenario::load(Some(&example()), &overrides(&["program.duration_s=0.3"])).unwrap()).unwrap();
    let trace = softpneu::protocol::run(Arc::new(model.clone()), 1, &softpneu::error::no_progress).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cols: Vec<Vec<f64>> = (0..trace.columns.len()).map(|k| trace.rows.iter().map(|r| r[k]).collect()).collect();
    let write = |name: &str, skip: &str, shape2: bool| {
        let path = dir.path().join(name);
        let arrays: Vec<softpneu_output::npz::Array> = trace
            .columns
            .iter()
            .zip(&cols)
            .filter(|(c, _)| *c != skip)
            .map(|(c, v)| softpneu_output::npz::Array {
                name: c,
                shape: if shape2 && c == "wire_length_m" { vec![v.len() / 2, 2] } else { vec![v.len()] },
                data: v,
            })
            .collect();
        softpneu_output::npz::write_npz(&path, &arrays).unwrap();
        path
    };
    let path = write("rig.npz", "", false);
    let from_npz = Log::read(&path, &model, None).unwrap();
    let from_trace = Log::from_trace(&path.display().to_string(), &trace, &model, None).unwrap();
    assert_eq!(from_npz, from_trace, "bit for bit: NPZ holds the float64 values");
    let e = Log::read(&write("no_time.npz", "time_s", false), &model, None).unwrap_err();
    assert!(matches!(e, Error::Log(LogError::MissingColumn { ref column, .. }) if column == "time_s"), "{e:?}");
    let e = Log::read(&write("wide.npz", "", true), &model, None).unwrap_err();
    assert!(
        matches!(e, Error::Log(LogError::BadValue { ref column, row: 0, ref reason, .. }) if column == "wire_length_m" && reason.contains("1-D")),
        "{e:?}"
    );
}

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

#[test]
fn bad_logs_name_the_file_the_column_and_the_row() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let st = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", example().to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap(), "--set", "program.duration_s=0.2"])
        .output()
        .unwrap();
    assert!(st.status.success());
    let good = std::fs::read_to_string(out.join("extensa_valves.csv")).unwrap();
    let model = Model::new(Scenario::from_file(example()).unwrap()).unwrap();
    let header: Vec<&str> = good.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let edit = |name: &str, f: &dyn Fn(usize, Vec<String>) -> Vec<String>| -> Error {
        let mut lines = vec![good.lines().next().unwrap().to_string()];
        for (r, line) in good.lines().skip(1).enumerate() {
            lines.push(f(r + 1, line.split(',').map(String::from).collect()).join(","));
        }
        let path = dir.path().join(name);
        write(&path, &(lines.join("\n") + "\n"));
        Log::read_csv(&path, &model, None).unwrap_err()
    };
    let file_of = |name: &str| dir.path().join(name).display().to_string();

    // A column named twice (the second was ignored).
    let path = dir.path().join("twice.csv");
    write(&path, &good.replacen("inlet_duty_2", "inlet_duty_1", 1));
    match Log::read_csv(&path, &model, None).unwrap_err() {
        Error::Log(LogError::Read { file, reason }) => {
            assert_eq!(file, file_of("twice.csv"));
            assert!(reason.contains("column `inlet_duty_1` appears twice"), "{reason}");
        }
        other => panic!("{other:?}"),
    }

    // A misnamed input column.
    let path = dir.path().join("misnamed.csv");
    write(&path, &good.replacen("inlet_duty_2", "inlet_duty_two", 1));
    match Log::read_csv(&path, &model, None).unwrap_err() {
        Error::Log(LogError::MissingColumn { file, column, found, .. }) => {
            assert_eq!((file, column.as_str()), (path.display().to_string(), "inlet_duty_2"));
            assert!(found.contains("inlet_duty_two"));
        }
        e => panic!("{e:?}"),
    }
    // A NaN in a measured signal at row 5.
    let k = col("pressure_meas_1_kpa");
    let e = edit("nan.csv", &|r, mut c| {
        if r == 5 {
            c[k] = "NaN".into();
        }
        c
    });
    assert_eq!(
        e,
        Error::Log(LogError::BadValue {
            file: file_of("nan.csv"),
            column: "pressure_meas_1_kpa".into(),
            row: 5,
            reason: "NaN is not a finite number".into()
        })
    );
    // Time going backwards at row 7.
    let e = edit("backwards.csv", &|r, mut c| {
        if r == 7 {
            c[0] = "0.050000".into();
        }
        c
    });
    match e {
        Error::Log(LogError::Time { file, row, reason }) => {
            assert_eq!((file, row), (file_of("backwards.csv"), 7));
            assert!(reason.contains("does not increase"), "{reason}");
        }
        e => panic!("{e:?}"),
    }
    // A log at another rate (20 ms) than the scenario's control period (10 ms): row 2.
    let e = edit("rate.csv", &|r, mut c| {
        c[0] = format!("{:.6}", 0.01 + 0.02 * (r - 1) as f64);
        c
    });
    match e {
        Error::Log(LogError::Time { row, reason, .. }) => {
            assert_eq!(row, 2);
            assert!(reason.contains("control period 0.01 s"), "{reason}");
        }
        e => panic!("{e:?}"),
    }
    // A cell that is not a number, and a commanded duty outside 0..1.
    let k = col("inlet_duty_0");
    let e = edit("text.csv", &|r, mut c| {
        if r == 3 {
            c[k] = "open".into();
        }
        c
    });
    assert!(matches!(e, Error::Log(LogError::BadValue { ref column, row: 3, .. }) if column == "inlet_duty_0"), "{e:?}");
    let e = edit("range.csv", &|r, mut c| {
        if r == 4 {
            c[k] = "1.5".into();
        }
        c
    });
    assert!(matches!(e, Error::Log(LogError::BadValue { ref column, row: 4, .. }) if column == "inlet_duty_0"), "{e:?}");
    // Missing file.
    assert!(matches!(Log::read_csv(&dir.path().join("none.csv"), &model, None).unwrap_err(), Error::Log(LogError::Read { .. })));
    // A field that is not a real-valued scenario field, and a box outside its range.
    assert!(ParamSpec::parse("tube.model").is_err());
    assert!(matches!(ParamSpec::parse("tube.length_m=-1..2").unwrap_err(), Error::Argument(_)));
    assert!(ParamSpec::parse("tube.length_m=2..1").is_err());
    assert!(ParamSpec::parse("no.such_field").is_err());
}

#[test]
fn cli_writes_fit_json_fitted_toml_report_and_overlays_with_the_librarys_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("rig");
    let st = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", example().to_str().unwrap(), "--quiet", "--seed", "2", "--out", run_dir.to_str().unwrap()])
        .args(["--set", "tube.length_m=3.0", "--set", "program.duration_s=1.5"])
        .output()
        .unwrap();
    assert!(st.status.success());
    let log = run_dir.join("extensa_valves.csv");
    let out = dir.path().join("fit");
    let o = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["fit", example().to_str().unwrap(), "--log", log.to_str().unwrap(), "--param", "tube.length_m=0.5..5"])
        .args(["--set", "program.duration_s=1.5", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap();
    let p = &json["params"]["tube.length_m"];
    let value = p["value"].as_f64().unwrap();
    let ci: Vec<f64> = p["ci95"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(ci.len(), 2);
    assert!(ci[0] <= 3.0 && 3.0 <= ci[1], "{ci:?}");
    assert!(
        json["signals"]["pressure_meas_0_kpa"]["rms_after"].as_f64().unwrap()
            < json["signals"]["pressure_meas_0_kpa"]["rms_before"].as_f64().unwrap()
    );
    assert_eq!(json["correlation"]["matrix"][0][0].as_f64(), Some(1.0));
    assert!(json["warnings"].as_array().unwrap().is_empty());
    // The library on the same file gives the same numbers, bit for bit.
    let ov = overrides(&["program.duration_s=1.5"]);
    let scenario = Scenario::load(Some(&example()), &ov).unwrap();
    let model = Model::new(scenario.clone()).unwrap();
    let lib = fit::fit(
        &scenario,
        &ov,
        &[Log::read_csv(&log, &model, None).unwrap()],
        &[ParamSpec::parse("tube.length_m=0.5..5").unwrap()],
        &FitOptions::default(),
    )
    .unwrap();
    assert_eq!(lib.params[0].value, value);
    assert_eq!(lib.params[0].ci95.to_vec(), ci);
    // fitted.toml: an override file that sets the fitted value.
    let fitted: toml::Table = std::fs::read_to_string(out.join("fitted.toml")).unwrap().parse().unwrap();
    assert_eq!(fitted["tube"]["length_m"].as_float(), Some(value));
    let base = std::fs::read_to_string(example()).unwrap();
    let with = base
        .replacen("include = \"../../scenarios/extensa.toml\"", "include = [\"../../scenarios/extensa.toml\", \"FITTED\"]", 1)
        .replace("FITTED", &out.join("fitted.toml").display().to_string());
    let s = Scenario::from_toml_str(&with, "with-fitted", example().parent().unwrap(), &[]).unwrap();
    assert_eq!(s.params.tube.length_m, value);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("`tube.length_m`") && report.contains("overlay_0.png"));
    assert!(std::fs::read(out.join("overlay_0.png")).unwrap().starts_with(b"\x89PNG"));
    // A bad log through the CLI: exit status 2 and the file, column and row on stderr.
    let bad = dir.path().join("bad.csv");
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[3] = lines[3].replacen("0.030000", "0.020000", 1);
    write(&bad, &lines.join("\n"));
    let o = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["fit", example().to_str().unwrap(), "--log", bad.to_str().unwrap(), "--param", "tube.length_m"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.csv") && err.contains("time_s") && err.contains("row 3"), "{err}");
}

/// A weight so large that the squared residuals overflow gives no fit: a non-zero exit that
/// says what is not finite, and no fit.json (it used to exit 0 with a null cost and σ², an
/// interval of [−inf, inf] and the start value as the answer).
#[test]
fn a_non_finite_fit_is_an_error_not_a_result() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("rig");
    let st = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", example().to_str().unwrap(), "--quiet", "--seed", "2", "--out", run_dir.to_str().unwrap()])
        .args(["--set", "program.duration_s=0.5"])
        .output()
        .unwrap();
    assert!(st.status.success());
    let out = dir.path().join("fit");
    let o = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["fit", example().to_str().unwrap(), "--log", run_dir.join("extensa_valves.csv").to_str().unwrap()])
        .args(["--param", "tube.length_m=0.5..5", "--weight", "pressure_meas_0_kpa=1e300"])
        .args(["--set", "program.duration_s=0.5", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "exit 0: {err}");
    assert!(err.contains("overflow") && (err.contains("cost") || err.contains("σ²") || err.contains("CI")), "{err}");
    assert!(!out.join("fit.json").exists());
}

/// The replay's expected reading of a noisy quantised sensor equals the mean of many simulated
/// readings Q(x + n) (the sampler's own rounding), and its limits are the quantiser (σ = 0) and
/// the identity (q = 0).
#[test]
fn expected_reading_is_the_mean_of_noisy_quantised_readings() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    use softpneu::fit::expected_reading;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (q, n) = (1.0, 200_000);
    for &sigma in &[0.1, 0.3, 1.0] {
        for &x in &[0.0, 0.2, 0.5, 0.73, -1.4, 80.35] {
            let mean = (0..n)
                .map(|_| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    ((x + sigma * z) / q).round() * q
                })
                .sum::<f64>()
                / n as f64;
            // The sample mean's standard error is at most √(σ² + q²/4)/√n ≈ 0.0025 here.
            let e = expected_reading(x, q, sigma);
            assert!((e - mean).abs() < 0.01, "σ = {sigma}, x = {x}: expected {e}, simulated mean {mean}");
        }
    }
    assert_eq!(expected_reading(0.73, 1.0, 0.0), 1.0);
    assert_eq!(expected_reading(0.73, 0.0, 0.3), 0.73);
    // Wide noise dithers the quantiser away: E[Q(x + n)] → x.
    assert!((expected_reading(0.3, 1.0, 2.0) - 0.3).abs() < 1e-6);
}

fn bench_demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/pneumatic_demo.toml")
}

/// A closed-loop log without its valve log (the bench's embedded controller holding setpoints
/// on noisy readings): the default, averaged replay recovers a hidden tube and valve within their intervals and
/// within 1 %, with white residuals; the noise-free replay is biased (its controller does not
/// act as the rig's did in the deadzone) and says so: σ² and correlated residuals.
#[test]
fn a_closed_loop_log_is_fitted_without_the_noise_free_bias_and_a_biased_fit_warns() {
    let truth = [("tube.length_m", 3.2), ("valve.sonic_conductance_dm3_s_bar", 0.24)];
    let sets: Vec<String> = truth.iter().map(|(f, v)| format!("{f}={v}")).collect();
    let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
    let scenario = Scenario::from_file(bench_demo()).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let rig = Arc::new(Model::new(Scenario::load(Some(&bench_demo()), &overrides(&sets)).unwrap()).unwrap());
    let mut trace = softpneu::protocol::run(rig, 11, &softpneu::error::no_progress).unwrap();
    // A rig that logs only its setpoints and readings, not its valve commands.
    trace.valves = None;
    let log = Log::from_trace("rig", &trace, &nominal, None).unwrap();
    let params: Vec<ParamSpec> =
        ["tube.length_m=0.5..6", "valve.sonic_conductance_dm3_s_bar=0.05..1"].iter().map(|s| ParamSpec::parse(s).unwrap()).collect();
    let logs = [log];
    assert_eq!(fit::noise_samples_for(&nominal, &logs), fit::DEFAULT_NOISE_SAMPLES);
    let r = fit::fit(&scenario, &[], &logs, &params, &FitOptions::default()).unwrap();
    assert_eq!((r.replay_mode(), r.noise_samples), ("averaged", fit::DEFAULT_NOISE_SAMPLES));
    assert_recovered(&r, &truth);
    // The estimate is the mean of the fit and its refits, each on its own realisations (so
    // they differ), and their spread widened the intervals beyond the loop's spread alone.
    assert_eq!(r.refits.len(), fit::DEFAULT_REFITS + 1);
    let n = r.refits.len() as f64;
    for (i, p) in r.params.iter().enumerate() {
        let mean = r.refits.iter().map(|x| x[i]).sum::<f64>() / n;
        assert!((p.value - mean).abs() <= 1e-12 * mean, "{}: {} is not the refits' mean {mean}", p.field, p.value);
        assert!(r.refits.iter().any(|x| x[i] != r.refits[0][i]), "{}: every refit gave {}", p.field, r.refits[0][i]);
        let c = r.refits.iter().map(|x| (x[i] - mean).powi(2)).sum::<f64>() / (n - 1.0);
        assert!(p.std * p.std > c / n, "{}: std {} leaves out the refits' spread {}", p.field, p.std, (c / n).sqrt());
    }
    let once = fit::fit(&scenario, &[], &logs, &params, &FitOptions { refits: Some(0), ..FitOptions::default() }).unwrap();
    assert!(once.refits.is_empty());
    assert_eq!(once.params[0].value.to_bits(), r.refits[0][0].to_bits(), "refit 0 is the fit itself");
    let e = fit::fit(&scenario, &[], &logs, &params, &FitOptions { refits: Some(fit::MAX_REFITS + 1), ..FitOptions::default() })
        .unwrap_err()
        .to_string();
    assert!(e.contains("refits"), "{e}");
    for ((field, value), p) in truth.iter().zip(&r.params) {
        assert!((p.value / value - 1.0).abs() < 0.01, "{field}: {} for {value}", p.value);
    }
    assert!(r.sigma2 < fit::judge::SIGMA2_LIMIT, "σ² = {}", r.sigma2);
    assert!(r.autocorrelation.iter().all(|(_, _, rho)| *rho < fit::judge::WHITE_LIMIT), "{:?}", r.autocorrelation);
    assert!(!r.warnings.iter().any(|w| w.contains("correlated from sample to sample") || w.contains("σ²")), "{:?}", r.warnings);

    let free = fit::fit(&scenario, &[], &logs, &params, &FitOptions { noise_samples: Some(0), ..FitOptions::default() }).unwrap();
    assert_eq!(free.replay_mode(), "noise-free");
    let tube = &free.params[0];
    assert!(tube.ci95[0] > 3.2 && tube.value > 3.25, "the noise-free replay's tube {} {:?}", tube.value, tube.ci95);
    for needle in ["σ² = ", "correlated from sample to sample"] {
        assert!(free.warnings.iter().any(|w| w.contains(needle)), "no warning with `{needle}`: {:?}", free.warnings);
    }
}

/// The averaged replay is the mean of single replays from the fit's noise seed, bit for bit,
/// over a full pack and a part of one.
#[test]
fn the_averaged_replay_is_the_mean_of_single_replays() {
    let ov = overrides(&["program.duration_s=1.5"]);
    let model = Model::new(Scenario::load(Some(&bench_demo()), &ov).unwrap()).unwrap();
    let mut trace = softpneu::protocol::run(Arc::new(model.clone()), 4, &softpneu::error::no_progress).unwrap();
    trace.valves = None;
    let log = Log::from_trace("rig", &trace, &model, None).unwrap();
    let m = 10;
    let avg = fit::replay_averaged(&model, &log, 5, m, &softpneu::error::no_progress).unwrap();
    let mut sum: Vec<Vec<f64>> = log.signals.iter().map(|_| vec![0.0; log.len()]).collect();
    for j in 0..m {
        let mut st = model.reset(fit::noise_seed(5), j as u64).unwrap();
        for (k, input) in log.inputs.iter().enumerate() {
            let o = softpneu::sim::step(&model, &mut st, &softpneu::sim::Action::Pressure(input)).unwrap();
            for ((s, _), v) in log.signals.iter().zip(sum.iter_mut()) {
                v[k] += s.of(&o);
            }
        }
    }
    for (a, s) in avg.iter().zip(&sum) {
        for (x, y) in a.iter().zip(s) {
            assert_eq!(x.to_bits(), (y * (1.0 / m as f64)).to_bits());
        }
    }
    // The realisations differ (the noise is on), and none is the run's own (seed 4 vs 5).
    assert!(avg.iter().zip(&log.signals).any(|(a, (_, meas))| a.iter().zip(meas).any(|(x, y)| x != y)));
    // One by one (the spread's runs, at env indices after the averaged ones): each is the
    // single replay at its env index, bit for bit, a pack and a part of one.
    let each = fit::replay_each(&model, &log, 5, 8..19, |s, o| s.of(o), &softpneu::error::no_progress).unwrap();
    for (j, run) in (8..19).zip(&each) {
        let mut st = model.reset(fit::noise_seed(5), j).unwrap();
        for (k, input) in log.inputs.iter().enumerate() {
            let o = softpneu::sim::step(&model, &mut st, &softpneu::sim::Action::Pressure(input)).unwrap();
            for ((s, _), v) in log.signals.iter().zip(run) {
                assert_eq!(v[k].to_bits(), s.of(&o).to_bits(), "realisation {j}, row {k}");
            }
        }
    }
    assert!(fit::replay_averaged(&model, &log, 5, 0, &softpneu::error::no_progress).is_err(), "no realisations, no mean");
}

/// The bench's closed-loop rig with a hidden tube and valve, seed 11, and its trace.
fn bench_rig_trace(seed: u64) -> (Scenario, Model, softpneu::protocol::Trace) {
    let sets = overrides(&["tube.length_m=3.2", "valve.sonic_conductance_dm3_s_bar=0.24"]);
    let scenario = Scenario::from_file(bench_demo()).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let rig = Arc::new(Model::new(Scenario::load(Some(&bench_demo()), &sets).unwrap()).unwrap());
    let trace = softpneu::protocol::run(rig, seed, &softpneu::error::no_progress).unwrap();
    (scenario, nominal, trace)
}

/// A closed-loop run records what its controller latched, and replaying those on-times drives
/// the valves exactly as the run did: the rig's true pressures come back bit for bit from
/// another seed (whose sensor noise, and so whose controller, differ).
#[test]
fn a_runs_valve_log_replays_its_valves_bit_for_bit() {
    use softpneu::physics::pneumatics::valve::ValveScript;
    let sets = overrides(&["tube.length_m=3.2", "valve.sonic_conductance_dm3_s_bar=0.24", "program.duration_s=4"]);
    let rig = Model::new(Scenario::load(Some(&bench_demo()), &sets).unwrap()).unwrap();
    let trace = softpneu::protocol::run(Arc::new(rig.clone()), 11, &softpneu::error::no_progress).unwrap();
    let v = trace.valves.as_ref().expect("a closed-loop program records its valves");
    assert_eq!((v.valves, v.period_s), (12, rig.plant.pneu.timing.period_s));
    assert_eq!(v.periods(), (4.0 / v.period_s).ceil() as usize);
    assert!(v.on_times.iter().any(|&x| x > 0.0 && x < v.period_s), "some pulse is partial");
    let log = Log::from_trace("rig", &trace, &rig, None).unwrap();
    let n = rig.chambers();
    let true_p: Vec<Vec<f64>> = (0..n).map(|i| trace.column(&format!("pressure_{i}_kpa")).unwrap()).collect();
    for replayed in [true, false] {
        let mut st = rig.reset(99, 0).unwrap();
        if replayed {
            st.pneu.script = Some(Box::new(ValveScript::Replay(log.valves.clone().unwrap())));
        }
        let mut same = true;
        for (k, input) in log.inputs.iter().enumerate() {
            let o = softpneu::sim::step(&rig, &mut st, &softpneu::sim::Action::Pressure(input)).unwrap();
            same &= (0..n).all(|i| o.pressure_kpa[i].to_bits() == true_p[i][k].to_bits());
        }
        // Without the script, seed 99's noise makes its controller act otherwise.
        assert_eq!(same, replayed, "replayed: {replayed}");
    }
}

/// With its valve log a closed-loop log is fitted open loop: the cost is smooth (a parabola at
/// the interval's scale), the residuals white, σ² ≈ 1, and the truth inside tight intervals.
#[test]
fn a_closed_loop_log_with_its_valve_log_is_fitted_open_loop() {
    let (scenario, nominal, trace) = bench_rig_trace(11);
    let logs = [Log::from_trace("rig", &trace, &nominal, None).unwrap()];
    assert!(logs[0].valves.is_some());
    assert_eq!(fit::noise_samples_for(&nominal, &logs), 0);
    let params: Vec<ParamSpec> =
        ["tube.length_m=0.5..6", "valve.sonic_conductance_dm3_s_bar=0.05..1"].iter().map(|s| ParamSpec::parse(s).unwrap()).collect();
    let r = fit::fit(&scenario, &[], &logs, &params, &FitOptions::default()).unwrap();
    assert_eq!((r.replay_mode(), r.commanded), ("commanded", 1));
    let truth = [("tube.length_m", 3.2), ("valve.sonic_conductance_dm3_s_bar", 0.24)];
    assert_recovered(&r, &truth);
    for ((field, value), p) in truth.iter().zip(&r.params) {
        assert!((p.value / value - 1.0).abs() < 0.003, "{field}: {} for {value}", p.value);
    }
    assert!((0.8..1.3).contains(&r.sigma2), "σ² = {}", r.sigma2);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    for (field, ratio) in &r.curvature {
        assert!(ratio.iter().all(|x| (0.5..2.0).contains(x)), "{field}: {ratio:?}");
    }
    // A deterministic replay has no realisations to refit on: refits are refused, by name.
    assert!(r.refits.is_empty());
    let e = fit::fit(&scenario, &[], &logs, &params, &FitOptions { refits: Some(2), ..FitOptions::default() }).unwrap_err().to_string();
    assert!(e.contains("refits") && e.contains("deterministic"), "{e}");
}

/// `softpneu run` writes the valve log beside the trace, `softpneu fit` reads it back (exact
/// decimals: the replay is the run's), and a tampered valve log is refused naming file, column
/// and row.
#[test]
fn the_cli_writes_and_reads_the_valve_log_and_refuses_a_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("rig");
    let o = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", bench_demo().to_str().unwrap(), "--quiet", "--seed", "3", "--out", rig.to_str().unwrap()])
        .args(["--set", "program.duration_s=1", "--set", "tube.length_m=3.2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("pneumatic_demo.valves.csv"));
    let valves = rig.join("pneumatic_demo.valves.csv");
    let good = std::fs::read_to_string(&valves).unwrap();
    assert!(good.starts_with("period,time_s,inlet_on_s_0,outlet_on_s_0,"));
    let model = Model::new(Scenario::load(Some(&bench_demo()), &overrides(&["program.duration_s=1"])).unwrap()).unwrap();
    let csv = rig.join("pneumatic_demo.csv");
    let log = Log::read(&csv, &model, None).unwrap();
    let sets = overrides(&["program.duration_s=1", "tube.length_m=3.2"]);
    let m = Arc::new(Model::new(Scenario::load(Some(&bench_demo()), &sets).unwrap()).unwrap());
    let trace = softpneu::protocol::run(m, 3, &softpneu::error::no_progress).unwrap();
    let exact: Vec<u64> = trace.valves.unwrap().on_times.iter().map(|x| x.to_bits()).collect();
    assert_eq!(log.valves.as_ref().unwrap().iter().map(|x| x.to_bits()).collect::<Vec<_>>(), exact);
    let lines: Vec<&str> = good.lines().collect();
    let tampered = |edit: &dyn Fn(&mut Vec<String>)| {
        let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        edit(&mut l);
        std::fs::write(&valves, l.join("\n") + "\n").unwrap();
        match Log::read(&csv, &model, None) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted"),
        }
    };
    let e = tampered(&|l| l[0] = l[0].replace("inlet_on_s_0", "inlet_0"));
    assert!(e.contains("pneumatic_demo.valves.csv") && e.contains("header"), "{e}");
    let e = tampered(&|l| {
        l.remove(5);
    });
    assert!(e.contains("column `period`, row 5"), "{e}");
    let e = tampered(&|l| {
        let mut c: Vec<String> = l[3].split(',').map(String::from).collect();
        c[4] = "0.5".into();
        l[3] = c.join(",");
    });
    assert!(e.contains("column `inlet_on_s_1`, row 3") && e.contains("not in [0,"), "{e}");
    let e = tampered(&|l| l.truncate(100));
    assert!(e.contains("99 PWM periods logged"), "{e}");
    std::fs::write(&valves, good).unwrap();
    assert!(Log::read(&csv, &model, None).unwrap().valves.is_some());
}

/// One start whose end looks like a local minimum (here: on its bound, the truth outside the
/// box) is followed by drawn ones and says so; an explicit number of starts is kept.
#[test]
fn a_single_start_that_ends_in_trouble_gets_more_starts() {
    let sets = overrides(&["tube.length_m=3.2", "program.duration_s=2"]);
    let short = overrides(&["program.duration_s=2"]);
    let scenario = Scenario::load(Some(&bench_demo()), &short).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let rig = Arc::new(Model::new(Scenario::load(Some(&bench_demo()), &sets).unwrap()).unwrap());
    let trace = softpneu::protocol::run(rig, 2, &softpneu::error::no_progress).unwrap();
    let logs = [Log::from_trace("rig", &trace, &nominal, None).unwrap()];
    let params = [ParamSpec::parse("tube.length_m=0.5..2.5").unwrap()];
    let r = fit::fit(&scenario, &[], &logs, &params, &FitOptions::default()).unwrap();
    assert_eq!(r.starts.len(), 1 + fit::AUTO_STARTS);
    assert!(r.warnings.iter().any(|w| w.contains("a value on its bound") && w.contains("5 more starts were drawn")), "{:?}", r.warnings);
    let one = fit::fit(&scenario, &[], &logs, &params, &FitOptions { auto_starts: false, ..FitOptions::default() }).unwrap();
    assert_eq!(one.starts.len(), 1);
    let fine = fit::fit(&scenario, &[], &logs, &[ParamSpec::parse("tube.length_m=0.5..6").unwrap()], &FitOptions::default()).unwrap();
    assert_eq!(fine.starts.len(), 1, "{:?}", fine.warnings);
}

/// `bootstrap`: logs simulated from the fitted twin, each refitted; the percentile interval
/// holds the truth and agrees with the linearised one where the cost is a parabola (the bench
/// on its valve log).
#[test]
fn the_parametric_bootstrap_interval_agrees_with_the_linearised_one_on_a_smooth_cost() {
    let (scenario, nominal, trace) = bench_rig_trace(11);
    let logs = [Log::from_trace("rig", &trace, &nominal, None).unwrap()];
    let params: Vec<ParamSpec> =
        ["tube.length_m=0.5..6", "valve.sonic_conductance_dm3_s_bar=0.05..1"].iter().map(|s| ParamSpec::parse(s).unwrap()).collect();
    let r = fit::fit(&scenario, &[], &logs, &params, &FitOptions { bootstrap: 20, ..FitOptions::default() }).unwrap();
    let p = &r.params[0];
    let b = p.ci95_bootstrap.expect("asked for");
    assert!(b[0] <= 3.2 && 3.2 <= b[1], "bootstrap {b:?}");
    let ratio = (b[1] - b[0]) / (p.ci95[1] - p.ci95[0]);
    assert!((0.5..2.0).contains(&ratio), "bootstrap {b:?} against {:?}", p.ci95);
    assert!(softpneu_output::fit::json(&r)["params"]["tube.length_m"]["ci95_bootstrap"].is_array());
    let none = fit::fit(&scenario, &[], &logs, &params, &FitOptions::default()).unwrap();
    assert!(none.params[0].ci95_bootstrap.is_none());
}

/// Every signal a rig's sensors give can be fitted: the BHA's cable potentiometers identify its
/// bellows' extension stiffness (through its proportional valves, open loop), and a program run
/// writes each robot's own sensors (the BHA's cables, the ExtenSA's force sensor).
#[test]
fn the_bhas_cable_lengths_identify_its_stiffness_and_each_robot_logs_its_sensors() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/fit/bha_steps.toml");
    let scenario = Scenario::from_file(&example).unwrap();
    let nominal = Model::new(scenario.clone()).unwrap();
    let rig = Arc::new(Model::new(Scenario::load(Some(&example), &overrides(&["arm.stiffness_extension_n_m=1300"])).unwrap()).unwrap());
    let cables: Vec<String> = (0..9).map(|i| format!("cable_meas_{i}_m")).collect();
    // Three rigs (noise seeds 2–4): a 95 % interval misses now and then (seed 1's does, by 0.1 %).
    let mut covered = 0;
    for seed in 2..=4 {
        let trace = softpneu::protocol::run(rig.clone(), seed, &softpneu::error::no_progress).unwrap();
        assert!((0..9).all(|i| trace.columns.contains(&format!("cable_meas_{i}_m"))));
        assert!(!trace.columns.iter().any(|c| c.starts_with("force_meas")));
        let logs = [Log::from_trace("bha rig", &trace, &nominal, Some(&cables)).unwrap()];
        let r =
            fit::fit(&scenario, &[], &logs, &[ParamSpec::parse("arm.stiffness_extension_n_m=500..4000").unwrap()], &FitOptions::default())
                .unwrap();
        assert_eq!(r.replay_mode(), "noise-free", "proportional valves regulate without the sensor");
        let p = &r.params[0];
        assert!((p.value / 1300.0 - 1.0).abs() < 0.005, "seed {seed}: {}", p.value);
        covered += usize::from(p.ci95[0] <= 1300.0 && 1300.0 <= p.ci95[1]);
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        // A 50 Hz cable sensor in a 100 Hz log: its noise repeats at lag 1, so whiteness is judged at 2.
        assert!(r.autocorrelation.iter().all(|(_, lag, _)| *lag == 2), "{:?}", r.autocorrelation);
    }
    assert!(covered >= 2, "the truth is inside {covered} of 3 intervals");
    let extensa = Arc::new(
        Model::new(Scenario::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/fit/extensa_steps.toml")).unwrap()).unwrap(),
    );
    let t = softpneu::protocol::run(extensa.clone(), 1, &softpneu::error::no_progress).unwrap();
    assert!(["x", "y", "z"].iter().all(|a| t.columns.contains(&format!("force_meas_{a}_n"))));
    let log = Log::from_trace("extensa", &t, &extensa, None).unwrap();
    assert!(log.signals.iter().any(|(s, _)| s.name() == "force_meas_z_n"), "the force sensor is a signal");
}

/// Blank lines in a CSV log are skipped but counted: an error names the file's row (row r is
/// line r + 1), whichever check finds it (a cell, the time column, an action).
#[test]
fn a_bad_rows_number_counts_blank_lines() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let st = Command::new(env!("CARGO_BIN_EXE_softpneu"))
        .args(["run", example().to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap(), "--set", "program.duration_s=0.1"])
        .output()
        .unwrap();
    assert!(st.status.success());
    let good = std::fs::read_to_string(out.join("extensa_valves.csv")).unwrap();
    let model = Model::new(Scenario::from_file(example()).unwrap()).unwrap();
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    // Two blank lines after data row 2; data row 5 (file row 7) repeats row 4's time.
    let t4 = lines[4].split(',').next().unwrap().to_string();
    let mut cells: Vec<String> = lines[5].split(',').map(String::from).collect();
    cells[0] = t4;
    lines[5] = cells.join(",");
    lines.insert(3, String::new());
    lines.insert(3, "  ".into());
    let path = dir.path().join("blank.csv");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let e = Log::read_csv(&path, &model, None).unwrap_err().to_string();
    assert!(e.contains("column `time_s`, row 7"), "{e}");
}
