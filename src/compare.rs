//! `softpneu compare`: the built-in baselines on the same episodes of one or more tasks; a
//! Markdown and a CSV table, every episode's record and box-and-strip figures.

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use softpneu::evaluate::{self, EvalParams, EvalSpec, Evaluated, Evaluation, Planned};
use softpneu::policy;
use softpneu::scenario::parse_overrides;
use softpneu::Model;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// The evaluation settings `softpneu compare` and `softpneu sweep` share: how many episodes, from
/// which seed, how they are batched and threaded, and the metric settings.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Episodes per policy and env (per grid point for a sweep), 1 to 1000000.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Episode k is reset with seed + k, for every policy (and grid point).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Envs stepped together, 1 to 4096 (changes no number).
    #[arg(long, default_value_t = 8)]
    pub num_envs: usize,
    /// Threads stepping the envs, 1 to 1024 (default: all cores; changes no number).
    #[arg(long)]
    pub num_threads: Option<usize>,
    /// ExtenSA convergence tube on the tip direction, deg.
    #[arg(long, default_value_t = EvalParams::default().tube_angle_deg)]
    pub tube_angle_deg: f64,
    /// ExtenSA convergence tube on the length, mm.
    #[arg(long, default_value_t = EvalParams::default().tube_length_mm)]
    pub tube_length_mm: f64,
    /// Final fraction of each episode over which the steady-state errors are averaged.
    #[arg(long, default_value_t = EvalParams::default().steady_fraction)]
    pub steady_fraction: f64,
    /// Estimate tasks: the load error counts from this long after each payload change, s.
    #[arg(long, default_value_t = EvalParams::default().estimate_settle_s)]
    pub estimate_settle_s: f64,
}

impl EvalArgs {
    /// The evaluation spec these settings describe, validated (before any episode runs).
    pub fn spec(&self) -> Result<EvalSpec> {
        let params = EvalParams {
            tube_angle_deg: self.tube_angle_deg,
            tube_length_mm: self.tube_length_mm,
            steady_fraction: self.steady_fraction,
            estimate_settle_s: self.estimate_settle_s,
        };
        let spec = EvalSpec {
            episodes: self.episodes,
            seed: self.seed,
            num_envs: self.num_envs,
            params,
            num_threads: self.num_threads,
            first_episode: 0,
        };
        spec.validate()?;
        Ok(spec)
    }
}

/// What `softpneu compare` was asked.
#[derive(clap::Args)]
pub struct Args {
    /// Env ids (ExtenSA-Reach-v1), built-in scenario names (bha_reach) or TOML files.
    #[arg(required = true)]
    pub scenarios: Vec<String>,
    #[arg(long = "policy", value_name = "NAME", required = true, help = crate::compare::policy_help())]
    pub policies: Vec<String>,
    /// Override a field of every scenario (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub overrides: Vec<String>,
    #[command(flatten)]
    pub eval: EvalArgs,
    /// Output directory (created if missing).
    #[arg(long, default_value = "results/compare")]
    pub out: PathBuf,
    /// Skip the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// `--policy`'s help: the built-in baselines by name, from the core's table.
pub(crate) fn policy_help() -> String {
    format!("Baselines: {} (repeatable)", policy::baseline_names().collect::<Vec<_>>().join(", "))
}

/// Loads an env by id, built-in name or path.
pub(crate) fn load(label: &str, overrides: &[String]) -> Result<Arc<Model>> {
    let ov = parse_overrides(overrides)?;
    Ok(Arc::new(Model::new(evaluate::load_env(label, &ov)?)?))
}

/// Runs the comparison, prints the Markdown table and writes the files.
pub fn run(args: &Args) -> Result<()> {
    // Checked before any episode runs (a huge --episodes used to abort preallocating).
    let spec = args.eval.spec()?;
    let models = args.scenarios.iter().map(|label| load(label, &args.overrides)).collect::<Result<Vec<_>>>()?;
    let planned: Vec<_> = args.policies.iter().map(|p| (p.clone(), vec![Planned::Baseline(p); models.len()])).collect();
    let pairs = evaluate::plan("compare", &args.scenarios, &models.iter().map(|m| &**m).collect::<Vec<_>>(), &planned)?;
    let started = Instant::now();
    let mut results: Vec<Evaluated> = Vec::new();
    for (i, k) in pairs {
        let (label, name, model) = (&args.scenarios[i], &args.policies[k], &models[i]);
        // Built once first, so that identifying its models on the twin (the BHA's data
        // collection and fit, once per process) is reported apart from the episodes.
        let b = Instant::now();
        drop(policy::baseline(name, model)?);
        let build = b.elapsed().as_secs_f64();
        let t = Instant::now();
        let records =
            with_bar(&format!("{label}: {name}"), model, &spec, |progress| Ok(evaluate::evaluate_baseline(model, name, &spec, progress)?))?;
        let identified = if build >= 0.05 { format!(", after {build:.1} s identifying its models") } else { String::new() };
        eprintln!("{label}: {name}: {} episodes in {:.1} s{identified}", records.len(), t.elapsed().as_secs_f64());
        results.push(Evaluated { env: label.clone(), policy: name.clone(), metrics: evaluate::metrics_for(model), records });
    }
    // Held until the result set is written: a second run into the same folder waits.
    let _lock = softpneu_output::files::lock_dir(&args.out)?;
    let md = softpneu_output::tables::markdown(&results);
    let write = |name: &str, text: &str| -> Result<PathBuf> {
        let p = args.out.join(name);
        softpneu_output::files::write(&p, text.as_bytes())?;
        Ok(p)
    };
    let md_path = write("compare.md", &md)?;
    let csv_path = write("compare.csv", &softpneu_output::tables::csv(&results))?;
    let ep_path = write("episodes.csv", &softpneu_output::tables::episodes_csv(&results))?;
    let figures = if args.no_figures { vec![] } else { softpneu_output::tables::figures(&results, &args.out)? };
    print!("{md}");
    println!(
        "\n{} episodes of {} (policy, env) pairs in {:.1} s; seeds {}…{}",
        results.iter().map(|r| r.records.len()).sum::<usize>(),
        results.len(),
        started.elapsed().as_secs_f64(),
        args.eval.seed,
        args.eval.seed.wrapping_add(args.eval.episodes as u64 - 1)
    );
    println!("table:    {}\n          {}\nepisodes: {}", md_path.display(), csv_path.display(), ep_path.display());
    if !figures.is_empty() {
        println!("figures:  {} PNGs in {}", figures.len(), args.out.display());
    }
    Ok(())
}

/// Runs `f` with a progress bar over the env steps of `spec`'s episodes (hidden when stderr is
/// not a terminal); the bar's callback never stops the run.
pub(crate) fn with_bar<T>(
    what: &str,
    model: &Arc<Model>,
    spec: &EvalSpec,
    f: impl FnOnce(softpneu::error::Progress) -> Result<T>,
) -> Result<T> {
    let steps = Evaluation::new(model.clone(), *spec)?.episode_steps();
    let bar = ProgressBar::new(steps * spec.episodes as u64);
    bar.set_style(ProgressStyle::with_template("{msg} [{bar:40}] {percent:>3}% ({eta} left)").expect("valid template"));
    bar.set_message(what.to_string());
    let out = f(&|n| {
        bar.inc(n);
        Ok(())
    });
    bar.finish_and_clear();
    out
}
