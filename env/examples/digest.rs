//! Prints a digest of a fixed rollout of every env scenario; `tests/run_all.sh` compares the
//! digests of a debug and a release build (they must be equal: no fast-math, no FMA contraction).
//! `--set FIELD=VALUE` (repeatable) applies overrides to every scenario, e.g.
//! `--set sim.mechanics=\"heun\"` for the explicit reference.
use softpneu::envs::Env;
use softpneu::task::Info;
use softpneu::{Model, Scenario};
use std::hash::{DefaultHasher, Hasher};
use std::sync::Arc;

fn main() -> Result<(), softpneu::Error> {
    let args: Vec<String> = std::env::args().collect();
    let overrides =
        args.windows(2).filter(|w| w[0] == "--set").map(|w| softpneu::scenario::parse_override(&w[1])).collect::<Result<Vec<_>, _>>()?;
    for name in ["pneumatic_demo", "extensa_reach", "extensa_track", "extensa_hold", "extensa_estimate", "bha_reach", "bha_compliant"] {
        let model = Arc::new(Model::new(Scenario::builtin(name, &overrides)?)?);
        let mut env = Env::new(model, 0)?;
        env.reset(Some(1))?;
        let space = env.action_space();
        let mut obs = vec![0.0f32; env.observation_space().len()];
        let mut info = Info::default();
        let mut h = DefaultHasher::new();
        for k in 0..300 {
            let a: Vec<f64> =
                space.low.iter().zip(&space.high).enumerate().map(|(i, (l, hi))| l + (hi - l) * (((i * 3 + k) % 7) as f64 / 6.0)).collect();
            let (r, _, _) = env.step_into(&a, &mut obs, &mut info)?;
            for x in &obs {
                h.write_u32(x.to_bits());
            }
            h.write_u64(r.to_bits());
            h.write_u64(info.pressure_kpa[0].to_bits());
        }
        println!("{name} {:016x}", h.finish());
    }
    Ok(())
}
