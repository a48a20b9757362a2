//! `softpneu fit`: identify a scenario's parameters from recorded logs (docs/fitting.md). Writes
//! `fit.json`, `fitted.toml` (an include-able override file), `report.md` and a PNG per log of
//! the measured signals against the twin's before and after the fit.

use anyhow::{Context, Result};
use softpneu::fit::{self, FitOptions, Log, Loss, ParamSpec};
use softpneu::scenario::parse_overrides;
use softpneu::{Model, Scenario};
use softpneu_output::files;
use softpneu_output::plot::{self, Mark, Panel, Series};
use std::path::PathBuf;
use std::time::Instant;

/// What `softpneu fit` was asked.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario TOML file of the twin (the rig's nominal description).
    pub scenario: PathBuf,
    /// A log to fit against (CSV in the columns `softpneu run` writes, or `.npz` with an array
    /// per column; repeatable: several experiments on the same rig are fitted together).
    #[arg(long = "log", value_name = "FILE", required = true)]
    pub logs: Vec<PathBuf>,
    /// A field to fit, with its box: `valve.conductance_lpm_bar=5..40`; without a box, the
    /// field's documented range (repeatable; see `softpneu params`).
    #[arg(long = "param", value_name = "FIELD[=LO..HI]", required = true)]
    pub params: Vec<String>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "results/fit")]
    pub out: PathBuf,
    /// Seed of the extra starts and of the replay's reset.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Starts: the first at the scenario's values, the others drawn in the box. Without it,
    /// one start, and 5 more drawn when its end looks like a local minimum (σ² > 2, residuals
    /// correlated, a value on its bound).
    #[arg(long)]
    pub starts: Option<usize>,
    /// Loss on the weighted residuals: linear (least squares) or huber (robust to outliers).
    #[arg(long, default_value = "linear")]
    pub loss: String,
    /// Weight of a signal's residuals instead of 1 / its noise level, e.g.
    /// --weight pressure_meas_0_kpa=2 (repeatable).
    #[arg(long = "weight", value_name = "SIGNAL=W")]
    pub weights: Vec<String>,
    /// Fit only these signals (repeatable; default: every signal the logs have).
    #[arg(long = "signal", value_name = "NAME")]
    pub signals: Vec<String>,
    /// Noise realisations each replay averages over (docs/fitting.md "Closed-loop logs"): 0 is
    /// the noise-free replay; default 8 for closed-loop logs, 0 for open-loop ones.
    #[arg(long = "noise-samples", value_name = "M")]
    pub noise_samples: Option<usize>,
    /// Refits of an averaged replay, each from the fit's result on its own independent set of
    /// noise realisations; the estimate is their mean and the intervals carry their spread
    /// (docs/fitting.md "Closed-loop logs"; default 3 for an averaged replay, else 0; at most 64).
    #[arg(long, value_name = "K")]
    pub refits: Option<usize>,
    /// Parametric bootstrap replicates: logs simulated from the fitted twin with its sensors'
    /// noise, each refitted, for a percentile interval beside the linearised one (0: none; each
    /// replicate costs about one fit).
    #[arg(long, default_value_t = 0)]
    pub bootstrap: usize,
    /// Override a field of the twin in every replay (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub overrides: Vec<String>,
}

pub fn run(args: &Args) -> Result<()> {
    let ov = parse_overrides(&args.overrides)?;
    let scenario = Scenario::load(Some(&args.scenario), &ov)?;
    let model = Model::new(scenario.clone())?;
    let params = args.params.iter().map(|s| ParamSpec::parse(s)).collect::<softpneu::Result<Vec<_>>>()?;
    let mut weights = Vec::new();
    for w in &args.weights {
        let (name, v) = w.split_once('=').with_context(|| format!("--weight {w}: not of the form SIGNAL=W"))?;
        let v: f64 = v.trim().parse().with_context(|| format!("--weight {w}: `{v}` is not a number"))?;
        weights.push((name.trim().to_string(), v));
    }
    let wanted = (!args.signals.is_empty()).then_some(args.signals.as_slice());
    let logs = args.logs.iter().map(|p| Log::read(p, &model, wanted)).collect::<softpneu::Result<Vec<_>>>()?;
    let opts = FitOptions {
        starts: args.starts.unwrap_or(1),
        auto_starts: args.starts.is_none(),
        seed: args.seed,
        loss: Loss::parse(&args.loss)?,
        weights,
        noise_samples: args.noise_samples,
        refits: args.refits,
        bootstrap: args.bootstrap,
        ..Default::default()
    };
    let started = Instant::now();
    let result = fit::fit(&scenario, &ov, &logs, &params, &opts)?;
    let wall = started.elapsed().as_secs_f64();

    // Held until the result set is written: a second run into the same folder waits.
    let _lock = softpneu_output::files::lock_dir(&args.out)?;
    let mut figures = Vec::new();
    for (k, o) in result.overlays.iter().enumerate() {
        let name = format!("overlay_{k}.png");
        let panels: Vec<Panel> = o
            .signals
            .iter()
            .map(|s| Panel {
                title: format!("{} — {}", o.file, s.name),
                x_label: "time (s)".into(),
                y_label: format!("{} ({})", s.name, s.unit),
                y2_label: String::new(),
                series: vec![
                    Series::new("measured", o.time_s.clone(), s.measured.clone(), Mark::Points),
                    Series::new("twin before", o.time_s.clone(), s.before.clone(), Mark::Dashed),
                    Series::new("twin after", o.time_s.clone(), s.after.clone(), Mark::Line),
                ],
            })
            .collect();
        plot::lines(&args.out.join(&name), &panels)?;
        figures.push(name);
    }
    let logs_list = args.logs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
    let provenance = format!(
        "softpneu fit {} on {logs_list}\ninclude after the scenario's own settings (or pass each as --set)",
        args.scenario.display()
    );
    let mut json = softpneu_output::fit::json(&result);
    json["scenario"] = serde_json::json!(args.scenario.display().to_string());
    json["logs"] = serde_json::json!(args.logs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>());
    json["seed"] = serde_json::json!(args.seed);
    json["wall_s"] = serde_json::json!(wall);
    files::write(&args.out.join("fit.json"), (serde_json::to_string_pretty(&json)? + "\n").as_bytes())?;
    files::write(&args.out.join("fitted.toml"), softpneu_output::fit::toml(&result, &provenance).as_bytes())?;
    let title = format!("Fit of {} to {logs_list}", args.scenario.display());
    files::write(&args.out.join("report.md"), softpneu_output::fit::markdown(&result, &title, &figures).as_bytes())?;

    println!("{:<36} {:>14} {:>14} {:>31}", "field", "start", "fitted", "95 % CI");
    for p in &result.params {
        println!("{:<36} {:>14.6} {:>14.6}   [{:>12.6}, {:>12.6}]", p.field, p.initial, p.value, p.ci95[0], p.ci95[1]);
    }
    for p in result.params.iter().filter_map(|p| p.ci95_bootstrap.map(|b| (p, b))) {
        println!("{:<36} bootstrap 95 % CI [{:>12.6}, {:>12.6}]", p.0.field, p.1[0], p.1[1]);
    }
    println!("{:<36} {:>14} {:>14}", "signal (RMS)", "before", "after");
    for s in &result.signals {
        println!("{:<36} {:>14.6} {:>14.6}", format!("{} ({})", s.name, s.unit), s.rms_before, s.rms_after);
    }
    for w in &result.warnings {
        println!("warning: {w}");
    }
    println!("replay: {}", result.replay_description());
    println!(
        "{} rollouts in {wall:.1} s; wrote {}/fit.json, fitted.toml, report.md and {} overlay(s)",
        result.rollouts,
        args.out.display(),
        figures.len()
    );
    Ok(())
}
