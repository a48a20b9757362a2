//! The registered environments: one table, read by the evaluation harness, the command line
//! and the Python package (which registers every id with gymnasium from it).

use crate::error::{ArgumentError, Error, Result};
use crate::scenario::Scenario;

/// One registered environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvSpec {
    /// The id without the `softpneu/` namespace (`"ExtenSA-Reach-v1"`).
    pub id: &'static str,
    /// Its built-in scenario (`"extensa_reach"`).
    pub scenario: &'static str,
    /// The Python env class in `softpneu.envs` (the vector class is `{class}Vector` in `softpneu.vector`).
    pub class: &'static str,
    /// The id's dynamics, pinned: [`EnvSpec::dynamics_digest`] of the built-in scenario. A
    /// change to the physics, the task or the reward that changes it fails the tests until the
    /// id's version is bumped (a new id) and the change is written in CHANGELOG.md's env version
    /// history: a number measured on an id belongs to one set of dynamics.
    pub digest: u64,
    /// The reference returns that [`normalized_score`] maps to 0 and 1, on the
    /// [`REFERENCE_EPISODES`] episodes from [`REFERENCE_SEED`].
    pub anchors: Anchors,
}

/// An id's reference returns: the mean episode return of the `zero` baseline (the score's 0)
/// and of the best paper baseline that runs on it (the score's 1, and gymnasium's
/// `reward_threshold`), over the reference episodes. `env/tests/env_versions.rs` recomputes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchors {
    /// Mean return of `zero` (every setpoint 0 kPa gauge).
    pub zero: f64,
    /// The paper baseline with the highest mean return on the id.
    pub best: &'static str,
    /// Its mean return.
    pub best_return: f64,
}

/// An id that is no longer registered, and where its task went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Retired {
    /// The retired id.
    pub id: &'static str,
    /// The id of the same task on the dynamics as shipped.
    pub successor: &'static str,
    /// Why it was retired.
    pub why: &'static str,
}

/// The gymnasium namespace of every id.
pub const NAMESPACE: &str = "softpneu";

/// The reference episodes: episode k is reset with seed `REFERENCE_SEED + k`.
pub const REFERENCE_SEED: u64 = 1_000_000;
/// How many reference episodes the anchors average.
pub const REFERENCE_EPISODES: usize = 10;
/// Control periods of the digest's rollout (fixed actions from a reset with seed 0).
pub const DIGEST_STEPS: u64 = 100;

const fn anchors(zero: f64, best: &'static str, best_return: f64) -> Anchors {
    Anchors { zero, best, best_return }
}

/// Every registered environment, in documentation order: the papers' tasks at their 10 ms
/// control period, then each task at a 100 ms period (`-100ms`), the period at which standard
/// RL algorithms learned BHA-Reach where they did not at 10 ms (docs/rl.md).
pub const ENVS: &[EnvSpec] = &[
    EnvSpec {
        id: "ExtenSA-Reach-v1",
        scenario: "extensa_reach",
        class: "ExtenSAReach",
        digest: 0x7c320dea1fec8c90,
        anchors: anchors(-1157.5647848016913, "model-ff", -236.02950923932258),
    },
    EnvSpec {
        id: "ExtenSA-Track-v1",
        scenario: "extensa_track",
        class: "ExtenSATrack",
        digest: 0xca35bb9930b93211,
        anchors: anchors(-4842.1435205966645, "model-ff", -809.0797043212157),
    },
    EnvSpec {
        id: "ExtenSA-Hold-v1",
        scenario: "extensa_hold",
        class: "ExtenSAHold",
        digest: 0xcfa4aaa4a65a206b,
        anchors: anchors(-9073.556400415617, "model-ff", -598.0142898085795),
    },
    EnvSpec {
        id: "ExtenSA-Estimate-v1",
        scenario: "extensa_estimate",
        class: "ExtenSAEstimate",
        digest: 0x2f9a51b400c3f0ba,
        anchors: anchors(-13436.677079909601, "ff+delta-e", -2463.848181551211),
    },
    EnvSpec {
        id: "BHA-Reach-v2",
        scenario: "bha_reach",
        class: "BHAReach",
        digest: 0xe262878449ef2ee5,
        anchors: anchors(-1941.373446105895, "ff+pid-celm", -241.83629623785168),
    },
    EnvSpec {
        id: "BHA-Compliant-v1",
        scenario: "bha_compliant",
        class: "BHACompliant",
        digest: 0xdf3b60cf7d9f2a34,
        anchors: anchors(-922.2859813353816, "compliant-celm", -94.21883995069427),
    },
    EnvSpec {
        id: "ExtenSA-Reach-100ms-v0",
        scenario: "extensa_reach_100ms",
        class: "ExtenSAReach100ms",
        digest: 0xc22b5625b24cc71d,
        anchors: anchors(-115.75647848016906, "model-ff", -23.027315309485594),
    },
    EnvSpec {
        id: "ExtenSA-Track-100ms-v0",
        scenario: "extensa_track_100ms",
        class: "ExtenSATrack100ms",
        digest: 0x07043acf2ef71213,
        anchors: anchors(-484.21435205966907, "model-ff", -81.31158996211308),
    },
    EnvSpec {
        id: "ExtenSA-Hold-100ms-v0",
        scenario: "extensa_hold_100ms",
        class: "ExtenSAHold100ms",
        digest: 0x818f1603594d3230,
        anchors: anchors(-907.3557335377216, "model-ff", -59.166588080995346),
    },
    EnvSpec {
        id: "ExtenSA-Estimate-100ms-v0",
        scenario: "extensa_estimate_100ms",
        class: "ExtenSAEstimate100ms",
        digest: 0x7196bf32bb4db7ef,
        anchors: anchors(-1344.2492524419438, "ff+delta-e", -247.75341712532304),
    },
    EnvSpec {
        id: "BHA-Reach-100ms-v0",
        scenario: "bha_reach_100ms",
        class: "BHAReach100ms",
        digest: 0xc8bbdff401760f92,
        anchors: anchors(-194.13734461059107, "ff+pid-celm", -24.569532484351527),
    },
    EnvSpec {
        id: "BHA-Compliant-100ms-v0",
        scenario: "bha_compliant_100ms",
        class: "BHACompliant100ms",
        digest: 0x2927ad1f0dc98305,
        anchors: anchors(-91.15671561345772, "compliant-celm", -8.385877326115876),
    },
];

/// The ids no longer registered (their dynamics changed, or they were renamed).
pub const RETIRED: &[Retired] = &[
    Retired { id: "ExtenSA-Reach-v0", successor: "ExtenSA-Reach-v1", why: DYNAMICS_CHANGED },
    Retired { id: "ExtenSA-Track-v0", successor: "ExtenSA-Track-v1", why: DYNAMICS_CHANGED },
    Retired { id: "ExtenSA-Hold-v0", successor: "ExtenSA-Hold-v1", why: DYNAMICS_CHANGED },
    Retired { id: "ExtenSA-Estimate-v0", successor: "ExtenSA-Estimate-v1", why: DYNAMICS_CHANGED },
    Retired { id: "BHA-Reach-v0", successor: "BHA-Reach-v2", why: DYNAMICS_CHANGED },
    Retired { id: "BHA-Compliant-v0", successor: "BHA-Compliant-v1", why: DYNAMICS_CHANGED },
    Retired {
        id: "BHA-Reach-v1",
        successor: "BHA-Reach-100ms-v0",
        why: "it was BHA-Reach at a 100 ms control period, a variant rather than a new version of the paper's 10 ms task; \
              the variant is now named by its period (its dynamics as of 2026-12-23, CHANGELOG.md)",
    },
];

/// An id without a module prefix (`softpneu:`, as RLlib writes it) or the `softpneu/` namespace.
fn bare(id: &str) -> &str {
    let id = id.rsplit_once(':').map_or(id, |(_, rest)| rest);
    id.strip_prefix("softpneu/").unwrap_or(id)
}

impl Retired {
    /// The retired id `id` names (with or without its namespace or module prefix), if any.
    pub fn find(id: &str) -> Option<&'static Retired> {
        let id = bare(id);
        RETIRED.iter().find(|r| r.id == id)
    }
}

const DYNAMICS_CHANGED: &str = "its dynamics changed after its first release (the segmented lines and the on-off \
     controller's law, the implicit mechanics: CHANGELOG.md's env version history), so numbers measured on it belong to \
     earlier dynamics";

impl EnvSpec {
    /// The spec of an id, with or without the `softpneu/` namespace (or a module prefix
    /// `softpneu:softpneu/…` as RLlib writes it).
    pub fn find(id: &str) -> Option<&'static EnvSpec> {
        let id = bare(id);
        ENVS.iter().find(|s| s.id == id)
    }

    /// The spec of an id, or an [`ArgumentError::UnknownChoice`] listing the registered ids
    /// (naming the successor of a retired id).
    pub fn get(id: &str) -> Result<&'static EnvSpec> {
        Self::find(id).ok_or_else(|| {
            if let Some(r) = Retired::find(id) {
                return Error::Argument(ArgumentError::Invalid {
                    function: "registry".into(),
                    argument: "env_id".into(),
                    reason: format!("{} is retired: {}; use {}", r.id, r.why, r.successor),
                });
            }
            Error::Argument(ArgumentError::UnknownChoice {
                function: "registry".into(),
                argument: "env_id".into(),
                value: id.into(),
                allowed: format!("{:?}", ENVS.iter().map(|s| s.id).collect::<Vec<_>>()),
            })
        })
    }

    /// The namespaced id (`"softpneu/ExtenSA-Reach-v0"`).
    pub fn full_id(&self) -> String {
        format!("{NAMESPACE}/{}", self.id)
    }

    /// Steps per episode: the scenario's `task.episode_s` over its control period (the time
    /// limit gymnasium applies; derived, never written down twice).
    pub fn max_episode_steps(&self) -> Result<u64> {
        let s = Scenario::builtin(self.scenario, &[])?;
        Ok(episode_steps(s.params.task.episode_s, s.params.sim.control_period_s))
    }
}

impl EnvSpec {
    /// The digest of the id's dynamics: FNV-1a over the bits of every observation, reward and
    /// truncation flag and of the true pose, lengths and pressures in `info`, over
    /// [`DIGEST_STEPS`] control periods from a reset with seed 0 under fixed actions (entry i at
    /// step k: low + (high − low)·(0.5 + 0.45 sin(0.37 k + 1.3 i)) in the physical action
    /// space). Bit-identical across thread counts, batch sizes and the SIMD paths, like every
    /// rollout.
    pub fn dynamics_digest(&self) -> Result<u64> {
        let model = std::sync::Arc::new(crate::sim::Model::new(Scenario::builtin(self.scenario, &[])?)?);
        let mut env = crate::envs::Env::new(model, 0)?;
        let space = env.action_space();
        let (mut obs, mut info) = env.reset(Some(0))?;
        let mut h = Fnv::default();
        h.f32s(&obs);
        let mut action = vec![0.0; space.len()];
        for k in 0..DIGEST_STEPS {
            for (i, a) in action.iter_mut().enumerate() {
                let x = 0.5 + 0.45 * (0.37 * k as f64 + 1.3 * i as f64).sin();
                *a = space.low[i] + (space.high[i] - space.low[i]) * x;
            }
            let (reward, terminated, truncated) = env.step_into(&action, &mut obs, &mut info)?;
            h.f32s(&obs);
            h.f64s(&[reward, info.time_s, info.alpha_deg, info.beta_deg, info.length_m, info.payload_kg]);
            h.f64s(&info.pressure_kpa[..info.n_chambers]);
            h.f64s(&info.chamber_length_m[..info.n_chambers]);
            h.bytes(&[u8::from(terminated), u8::from(truncated), u8::from(info.is_success)]);
        }
        Ok(h.0)
    }
}

/// FNV-1a, 64 bits.
struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 = (self.0 ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f32s(&mut self, v: &[f32]) {
        v.iter().for_each(|x| self.bytes(&x.to_bits().to_le_bytes()));
    }
    fn f64s(&mut self, v: &[f64]) {
        v.iter().for_each(|x| self.bytes(&x.to_bits().to_le_bytes()));
    }
}

/// The normalised score of an episode return on a registered id: 0 for the `zero` baseline's
/// mean return and 1 for the best paper baseline's, on the reference episodes (the id's
/// [`Anchors`]); affine in between and beyond.
pub fn normalized_score(id: &str, episode_return: f64) -> Result<f64> {
    let a = EnvSpec::get(id)?.anchors;
    if !episode_return.is_finite() {
        return Err(Error::Argument(ArgumentError::invalid(
            "normalized_score",
            "episode_return",
            format!("{episode_return}, expected a finite number"),
        )));
    }
    Ok((episode_return - a.zero) / (a.best_return - a.zero))
}

/// Steps in an episode of `episode_s` at `control_period_s` (at least one).
pub fn episode_steps(episode_s: f64, control_period_s: f64) -> u64 {
    (episode_s / control_period_s).round().max(1.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_registered_scenario_loads_with_its_episode_length_and_retired_ids_name_their_successor() {
        let steps: Vec<u64> = ENVS.iter().map(|s| s.max_episode_steps().unwrap()).collect();
        assert_eq!(steps, [800, 4000, 6000, 6000, 2000, 6000, 80, 400, 600, 600, 200, 600]);
        assert_eq!(EnvSpec::find("softpneu:softpneu/BHA-Reach-v2").unwrap().scenario, "bha_reach");
        assert!(EnvSpec::get("ExtenSA-Foo-v0").is_err());
        // A retired id names its successor.
        let e = EnvSpec::get("softpneu/BHA-Reach-v1").unwrap_err().to_string();
        assert!(e.contains("BHA-Reach-v1 is retired") && e.contains("use BHA-Reach-100ms-v0"), "{e}");
        assert!(RETIRED.iter().all(|r| EnvSpec::find(r.id).is_none() && EnvSpec::find(r.successor).is_some()));
    }
}
