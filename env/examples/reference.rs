//! Every registered id's pins and reference table: its dynamics digest, and the returns and
//! success rates of the `zero`, `random` and paper baselines on the reference episodes (mean
//! with its 95 % interval), with the anchors they give. `env/tests/env_versions.rs` checks the pins
//! against `softpneu::envs::ENVS`; this prints what to pin after a deliberate change (a new
//! id, or a baseline that changed) and the table of docs/rl.md.
//!
//! ```sh
//! cargo run --release -p softpneu --example reference            # the Markdown table
//! cargo run --release -p softpneu --example reference -- --pins  # the ENVS lines
//! ```

use softpneu::envs::registry::ENVS;
use softpneu::evaluate::reference::{anchors_of, reference_rows};

fn main() -> softpneu::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let pins = args.iter().any(|a| a == "--pins");
    // `--id X`: that id alone.
    let only = args.iter().position(|a| a == "--id").and_then(|i| args.get(i + 1));
    if !pins {
        println!("| id | policy | return (mean [95 % CI]) | success rate [95 % CI] | normalised score |");
        println!("|---|---|---|---|---|");
    }
    for spec in ENVS.iter().filter(|s| only.is_none_or(|id| id == s.id)) {
        let digest = spec.dynamics_digest()?;
        let rows = reference_rows(spec, &|_| Ok(()))?;
        let a = match anchors_of(spec, &rows) {
            Ok(a) => a,
            Err(e) if !pins => {
                eprintln!("{}: {e}", spec.id);
                softpneu::envs::registry::Anchors { zero: f64::NAN, best: "", best_return: f64::NAN }
            }
            Err(e) => return Err(e),
        };
        if pins {
            println!(
                "    EnvSpec {{ id: {:?}, scenario: {:?}, class: {:?}, digest: {digest:#018x}, anchors: anchors({:?}, {:?}, {:?}) }},",
                spec.id, spec.scenario, spec.class, a.zero, a.best, a.best_return
            );
            continue;
        }
        for r in &rows {
            let s = &r.summary;
            let q = &r.success_rate;
            println!(
                "| {} | {} | {:.4} [{:.4}, {:.4}] | {:.2} [{:.2}, {:.2}] | {:.3} |",
                spec.id,
                r.policy,
                s.mean,
                s.ci95_low,
                s.ci95_high,
                q.mean,
                q.ci95_low,
                q.ci95_high,
                (s.mean - a.zero) / (a.best_return - a.zero)
            );
        }
    }
    Ok(())
}
