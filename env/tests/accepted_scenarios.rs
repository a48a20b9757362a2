//! Rule 1 of docs/reliability.md: every scenario that validation accepts simulates with finite
//! observations and rewards and absolute pressures above zero under any action in its action
//! space, or is refused at construction with an error naming the field(s). Random in-range
//! scenarios (every numeric field of the reference, both robots) are built and stepped under
//! random actions; a case fails when it is accepted and then diverges, or when anything panics.
//!
//! `SOFTPNEU_ACCEPTED_CASES` sets the number of cases (default 300), `SOFTPNEU_ACCEPTED_SEED`
//! the draw; failures are printed with the overrides that reproduce them, and
//! `SOFTPNEU_ACCEPTED_CASE="<base> path=value ..."` reruns one under several action sequences.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use softpneu::envs::Env;
use softpneu::{Error, Model, Scenario};
use std::sync::Arc;
use toml::Value;

/// A numeric field of the parameter reference: path, range, and whether it is an integer.
struct Field {
    path: String,
    min: f64,
    max: f64,
    integer: bool,
}

fn numeric_fields() -> Vec<Field> {
    Scenario::reference()
        .into_iter()
        .filter_map(|row| {
            let (lo, hi) = row.range.split_once(" … ")?;
            let (min, max) = (lo.trim().parse().ok()?, hi.trim().parse().ok()?);
            // The substep and control period set how many substeps a step costs, not what is
            // stable; they are drawn from a range the test can afford (see `draw`).
            let integer = !row.default.contains('.') && !row.default.contains('e');
            Some(Field { path: row.path, min, max, integer })
        })
        .filter(|f| !f.path.starts_with("bha_collect") && !f.path.starts_with("collect"))
        .collect()
}

/// A value for `f`: an end of its range, or a uniform or log-uniform draw inside it.
fn draw(f: &Field, rng: &mut ChaCha8Rng) -> Value {
    let (mut min, mut max) = (f.min, f.max);
    if f.path == "sim.substep_s" {
        min = min.max(1e-4);
    }
    if f.path == "sim.control_period_s" {
        max = max.min(0.05);
    }
    let x = match rng.random_range(0..4) {
        0 => min,
        1 => max,
        2 => rng.random_range(min..=max),
        _ if min > 0.0 => (rng.random_range(min.ln()..=max.ln())).exp().clamp(min, max),
        _ => rng.random_range(min..=max),
    };
    if f.integer {
        Value::Integer(x.round() as i64)
    } else {
        Value::Float(x)
    }
}

/// What one case did.
enum Outcome {
    Refused,
    Simulated,
    Failed(String),
}

fn run_case(base: &str, overrides: &[(String, Value)], rng: &mut ChaCha8Rng) -> Outcome {
    let Ok(scenario) = Scenario::builtin(base, overrides) else { return Outcome::Refused };
    let Ok(model) = Model::new(scenario) else { return Outcome::Refused };
    let Ok(mut env) = Env::new(Arc::new(model), 0) else { return Outcome::Refused };
    let per_step = (env.model().control_period_s() / env.model().plant.substep_s).round().max(1.0);
    // About two simulated seconds, within a budget of substeps the test can afford.
    let steps = ((2.0 / env.model().control_period_s()).ceil()).min(200_000.0 / per_step).max(1.0) as usize;
    let space = env.action_space();
    if let Err(e) = env.reset(Some(rng.random())) {
        return Outcome::Failed(format!("reset: {e}"));
    }
    let mut action = vec![0.0; space.low.len()];
    for k in 0..steps {
        if k % 10 == 0 {
            for (i, a) in action.iter_mut().enumerate() {
                let (lo, hi) = (space.low[i], space.high[i]);
                *a = match rng.random_range(0..3) {
                    0 => lo,
                    1 => hi,
                    _ => rng.random_range(lo..=hi),
                };
            }
        }
        match env.step(&action) {
            Ok((obs, reward, _, _, _)) => {
                if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
                    return Outcome::Failed(format!("step {k}: observation {i} = {}", obs[i]));
                }
                if !reward.is_finite() {
                    return Outcome::Failed(format!("step {k}: reward {reward}"));
                }
                let p_atm = env.model().plant.pneu.p_atm;
                let out = env.model().observe(&env.snap.sim);
                for i in 0..out.n {
                    if out.pressure_kpa[i] * 1e3 + p_atm <= 0.0 {
                        return Outcome::Failed(format!(
                            "step {k}: chamber {i} absolute pressure {} Pa",
                            out.pressure_kpa[i] * 1e3 + p_atm
                        ));
                    }
                }
            }
            Err(e @ Error::Numerical(_)) => {
                // A typed divergence, never a panic; the env must be usable after a reset.
                if let Err(r) = env.reset(Some(1)) {
                    return Outcome::Failed(format!("step {k}: {e}; then reset failed: {r}"));
                }
                return Outcome::Failed(format!("step {k}: {e}"));
            }
            Err(e) => return Outcome::Failed(format!("step {k}: untyped failure {e}")),
        }
    }
    Outcome::Simulated
}

/// Reruns one case as printed by the test (`SOFTPNEU_ACCEPTED_CASE="extensa_reach a.b=1 c.d=2"`),
/// with zero action and with random actions; prints what happened.
#[test]
fn accepted_scenarios_rerun_one_case() {
    let Ok(case) = std::env::var("SOFTPNEU_ACCEPTED_CASE") else { return };
    let mut words = case.split_whitespace();
    let base = words.next().expect("a base scenario");
    let overrides: Vec<(String, Value)> = words.map(|w| softpneu::scenario::parse_override(w).expect("path=value")).collect();
    match Scenario::builtin(base, &overrides).and_then(Model::new) {
        Err(e) => eprintln!("refused: {e}"),
        Ok(_) => {
            for seed in 0..20 {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let what = match run_case(base, &overrides, &mut rng) {
                    Outcome::Refused => "refused by the env".into(),
                    Outcome::Simulated => "simulated".into(),
                    Outcome::Failed(w) => w,
                };
                eprintln!("actions from seed {seed}: {what}");
            }
        }
    }
}

#[test]
fn accepted_scenarios_simulate_finitely_or_are_refused() {
    let cases: usize = std::env::var("SOFTPNEU_ACCEPTED_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(300);
    let fields = numeric_fields();
    assert!(fields.len() > 60, "the reference lists {} numeric fields", fields.len());
    let bases = ["extensa_reach", "bha_reach"];
    let seed = std::env::var("SOFTPNEU_ACCEPTED_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(20);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut refused, mut simulated, mut failures) = (0, 0, Vec::new());
    for case in 0..cases {
        let base = bases[case % bases.len()];
        let k = rng.random_range(1..=3);
        let overrides: Vec<(String, Value)> = (0..k)
            .map(|_| {
                let f = &fields[rng.random_range(0..fields.len())];
                (f.path.clone(), draw(f, &mut rng))
            })
            .collect();
        let mut case_rng = ChaCha8Rng::seed_from_u64(case as u64);
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_case(base, &overrides, &mut case_rng)))
            .unwrap_or_else(|_| Outcome::Failed("panic".into()));
        match outcome {
            Outcome::Refused => refused += 1,
            Outcome::Simulated => simulated += 1,
            Outcome::Failed(why) => {
                let set: Vec<String> = overrides.iter().map(|(p, v)| format!("{p}={v}")).collect();
                failures.push(format!("{base} --set {}: {why}", set.join(" --set ")));
            }
        }
    }
    eprintln!("{cases} cases: {simulated} simulated, {refused} refused, {} failed", failures.len());
    assert!(failures.is_empty(), "{} accepted scenarios diverged:\n{}", failures.len(), failures.join("\n"));
}
