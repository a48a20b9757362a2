//! `softpneu sweep`: the built-in baselines over a grid of scenario overrides × envs, every grid
//! point on the same episodes; a Markdown and a CSV table with one row per grid point, policy
//! and env, and a figure per metric against each swept field (`softpneu.sweep` in Python runs
//! the same grid through the same tables).

use crate::compare::{load, with_bar, EvalArgs};
use anyhow::Result;
use softpneu::evaluate::sweep::{Grid, SweepRow};
use softpneu::evaluate::{self, Evaluated, Planned};
use std::path::PathBuf;
use std::time::Instant;

/// What `softpneu sweep` was asked.
#[derive(clap::Args)]
pub struct Args {
    /// Env ids (ExtenSA-Reach-v1), built-in scenario names (bha_reach) or TOML files.
    #[arg(required = true)]
    pub scenarios: Vec<String>,
    #[arg(long = "policy", value_name = "NAME", required = true, help = crate::compare::policy_help())]
    pub policies: Vec<String>,
    /// A swept field and its values, e.g. --grid task.payload_kg=0,0.2,0.4 (repeatable: the grid
    /// is every combination; values as --set takes them, commas inside [..] or quotes kept).
    #[arg(long = "grid", value_name = "FIELD=V1,V2,...", required = true)]
    pub grid: Vec<String>,
    /// Override a field of every scenario, before the grid's (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub overrides: Vec<String>,
    #[command(flatten)]
    pub eval: EvalArgs,
    /// Output directory (created if missing).
    #[arg(long, default_value = "results/sweep")]
    pub out: PathBuf,
    /// Skip the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// Runs the sweep, prints the Markdown table and writes the files.
pub fn run(args: &Args) -> Result<()> {
    let spec = args.eval.spec()?;
    let grid = Grid::parse("sweep", &args.grid)?;
    // Every point on every env checked before anything runs: an unknown field or a value out
    // of range is the scenario's error, naming the field.
    let points = grid.points();
    let with_point = |point: &Vec<(String, String)>| [args.overrides.clone(), Grid::overrides(point)].concat();
    let planned: Vec<_> = args.policies.iter().map(|p| (p.clone(), vec![Planned::Baseline(p); args.scenarios.len()])).collect();
    let models_at =
        |point: &Vec<(String, String)>| args.scenarios.iter().map(|label| load(label, &with_point(point))).collect::<Result<Vec<_>>>();
    // Every point planned before anything runs; its models are built again when it runs (a
    // grid's models are not all held at once).
    let mut plans = Vec::with_capacity(points.len());
    for point in &points {
        let models = models_at(point)?;
        plans.push(evaluate::plan("sweep", &args.scenarios, &models.iter().map(|m| &**m).collect::<Vec<_>>(), &planned)?);
    }
    let started = Instant::now();
    let mut rows: Vec<SweepRow> = Vec::new();
    for (point, pairs) in points.iter().zip(plans) {
        let models = models_at(point)?;
        let at = point.iter().map(|(f, v)| format!("{f}={v}")).collect::<Vec<_>>().join(" ");
        for (i, k) in pairs {
            let (label, name, model) = (&args.scenarios[i], &args.policies[k], &models[i]);
            let records = with_bar(&format!("{at}: {label}: {name}"), model, &spec, |progress| {
                Ok(evaluate::evaluate_baseline(model, name, &spec, progress)?)
            })?;
            let result = Evaluated { env: label.clone(), policy: name.clone(), metrics: evaluate::metrics_for(model), records };
            rows.push(SweepRow { point: point.clone(), result });
        }
    }
    // Held until the result set is written: a second run into the same folder waits.
    let _lock = softpneu_output::files::lock_dir(&args.out)?;
    let md = softpneu_output::sweep::markdown(&grid.axes, &rows);
    let write = |name: &str, text: &str| -> Result<PathBuf> {
        let p = args.out.join(name);
        softpneu_output::files::write(&p, text.as_bytes())?;
        Ok(p)
    };
    let md_path = write("sweep.md", &md)?;
    let csv_path = write("sweep.csv", &softpneu_output::sweep::csv(&grid.axes, &rows))?;
    let figures = if args.no_figures { vec![] } else { softpneu_output::sweep::figures(&grid.axes, &rows, &args.out)? };
    print!("{md}");
    println!(
        "\n{} grid points × {} (policy, env) pairs = {} rows, {} episodes each, in {:.1} s; seeds {}…{}",
        points.len(),
        rows.len() / points.len().max(1),
        rows.len(),
        args.eval.episodes,
        started.elapsed().as_secs_f64(),
        args.eval.seed,
        args.eval.seed.wrapping_add(args.eval.episodes as u64 - 1)
    );
    println!("table:    {}\n          {}", md_path.display(), csv_path.display());
    if !figures.is_empty() {
        println!("figures:  {} PNGs in {}", figures.len(), args.out.display());
    }
    Ok(())
}
