//! `softpneu compare`: the built-in baselines on the same episodes of one or more tasks; a
//! Markdown and a CSV table, every episode's record and box-and-strip figures.

use anyhow::{bail, Result};
use softpneu::evaluate::{self, EvalParams, EvalSpec, Evaluated};
use softpneu::scenario::parse_override;
use softpneu::{Model, Scenario};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// What `softpneu compare` was asked.
pub struct Args {
    /// Env ids (`ExtenSA-Reach-v0`), built-in scenario names (`bha_reach`) or TOML files.
    pub scenarios: Vec<String>,
    /// Baseline names.
    pub policies: Vec<String>,
    /// Episodes per (policy, env).
    pub episodes: usize,
    /// Episode k is reset with seed + k.
    pub seed: u64,
    /// Envs stepped together.
    pub num_envs: usize,
    /// Field overrides applied to every scenario.
    pub overrides: Vec<String>,
    /// Output directory.
    pub out: PathBuf,
    /// No figures.
    pub no_figures: bool,
}

/// Loads an env by id, built-in name or path.
fn load(label: &str, overrides: &[String]) -> Result<Arc<Model>> {
    let ov = overrides.iter().map(|s| parse_override(s)).collect::<softpneu::Result<Vec<_>>>()?;
    let path = Path::new(label);
    let scenario = if let Some(name) = evaluate::scenario_of_id(label) {
        Scenario::builtin(name, &ov)?
    } else if path.is_file() {
        Scenario::load(Some(path), &ov)?
    } else if softpneu::scenario::builtin(label).is_some() {
        Scenario::builtin(label, &ov)?
    } else {
        let ids: Vec<&str> = evaluate::ENV_IDS.iter().map(|(i, _)| *i).collect();
        bail!("{label}: neither an env id ({}), a built-in scenario nor a file", ids.join(", "));
    };
    Ok(Arc::new(Model::new(scenario)?))
}

/// Runs the comparison, prints the Markdown table and writes the files.
pub fn run(args: &Args) -> Result<()> {
    let spec = EvalSpec { episodes: args.episodes, seed: args.seed, num_envs: args.num_envs, params: EvalParams::default() };
    let started = Instant::now();
    let mut results: Vec<Evaluated> = Vec::new();
    let mut used = vec![false; args.policies.len()];
    for label in &args.scenarios {
        let model = load(label, &args.overrides)?;
        for (k, name) in args.policies.iter().enumerate() {
            if !evaluate::baseline_applies(name, &model)? {
                continue;
            }
            used[k] = true;
            let t = Instant::now();
            let records = evaluate::evaluate_baseline(&model, name, &spec)?;
            eprintln!("{label}: {name}: {} episodes in {:.1} s", records.len(), t.elapsed().as_secs_f64());
            results.push(Evaluated { env: label.clone(), policy: name.clone(), metrics: evaluate::metrics_for(&model), records });
        }
    }
    for (name, used) in args.policies.iter().zip(used) {
        if !used {
            let runs_on = evaluate::BASELINES.iter().find(|b| b.0 == name).map_or("", |b| b.1);
            bail!("policy \"{name}\" runs on {runs_on} envs, and none of {:?} is one", args.scenarios);
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|e| anyhow::anyhow!("creating {}: {e}", args.out.display()))?;
    let md = evaluate::markdown(&results);
    let write = |name: &str, text: &str| -> Result<PathBuf> {
        let p = args.out.join(name);
        std::fs::write(&p, text).map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))?;
        Ok(p)
    };
    let md_path = write("compare.md", &md)?;
    let csv_path = write("compare.csv", &evaluate::csv(&results))?;
    let ep_path = write("episodes.csv", &evaluate::episodes_csv(&results))?;
    let figures = if args.no_figures { vec![] } else { evaluate::figures(&results, &args.out)? };
    print!("{md}");
    println!(
        "\n{} episodes of {} (policy, env) pairs in {:.1} s; seeds {}…{}",
        results.iter().map(|r| r.records.len()).sum::<usize>(),
        results.len(),
        started.elapsed().as_secs_f64(),
        args.seed,
        args.seed.wrapping_add(args.episodes as u64 - 1)
    );
    println!("table:    {}\n          {}\nepisodes: {}", md_path.display(), csv_path.display(), ep_path.display());
    if !figures.is_empty() {
        println!("figures:  {} PNGs in {}", figures.len(), args.out.display());
    }
    Ok(())
}
