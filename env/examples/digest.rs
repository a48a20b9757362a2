//! Prints a digest of a fixed rollout of every env scenario, one env alone and a batch of 11
//! (packs of 8: its gas and mechanics in lanes); `tests/run_all.sh` compares the digests of a
//! debug and a release build and of the portable, AVX2 and AVX-512 kernels (they must be equal:
//! no fast-math, no FMA contraction, every lane kernel exactly rounded).
//! `--set FIELD=VALUE` (repeatable) applies overrides to every scenario, e.g.
//! `--set sim.mechanics=\"heun\"` for the explicit reference.
use softpneu::envs::{BatchEnv, Env};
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
        let mut env = Env::new(model.clone(), 0)?;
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
        println!("{name} batch {:016x}", batch_digest(&model)?);
    }
    Ok(())
}

/// The digest of 120 batched steps (1.2 s) of 11 envs (a full pack and one of three), each env
/// its own actions.
fn batch_digest(model: &Arc<Model>) -> Result<u64, softpneu::Error> {
    let n = 11;
    let mut b = BatchEnv::new(model.clone(), n, Some(1))?;
    let (ol, al) = (b.obs_len(), b.act_len());
    let space = b.envs()[0].action_space();
    let mut obs = vec![0.0f32; n * ol];
    let mut infos = vec![Info::default(); n];
    b.reset(Some(3), None, &mut obs, &mut infos)?;
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut h = DefaultHasher::new();
    for k in 0..120 {
        let a: Vec<f64> = (0..n * al)
            .map(|j| {
                let (env, i) = (j / al, j % al);
                space.low[i] + (space.high[i] - space.low[i]) * (((env * 5 + i * 3 + k) % 7) as f64 / 6.0)
            })
            .collect();
        b.step(&a, &mut obs, &mut r, &mut te, &mut tr, &mut infos)?;
        for x in &obs {
            h.write_u32(x.to_bits());
        }
        for x in &r {
            h.write_u64(x.to_bits());
        }
    }
    Ok(h.finish())
}
