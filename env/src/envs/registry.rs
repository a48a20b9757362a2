//! The registered environments: one table, read by the evaluation harness, the command line
//! and the Python package (which registers every id with gymnasium from it).

use crate::error::{ArgumentError, Error, Result};
use crate::scenario::Scenario;

/// One registered environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnvSpec {
    /// The id without the `softpneu/` namespace (`"ExtenSA-Reach-v0"`).
    pub id: &'static str,
    /// Its built-in scenario (`"extensa_reach"`).
    pub scenario: &'static str,
    /// The Python env class in `softpneu.envs` (the vector class is `{class}Vector` in `softpneu.vector`).
    pub class: &'static str,
}

/// The gymnasium namespace of every id.
pub const NAMESPACE: &str = "softpneu";

/// Every registered environment, in documentation order.
pub const ENVS: &[EnvSpec] = &[
    EnvSpec { id: "ExtenSA-Reach-v0", scenario: "extensa_reach", class: "ExtenSAReach" },
    EnvSpec { id: "ExtenSA-Track-v0", scenario: "extensa_track", class: "ExtenSATrack" },
    EnvSpec { id: "ExtenSA-Hold-v0", scenario: "extensa_hold", class: "ExtenSAHold" },
    EnvSpec { id: "ExtenSA-Estimate-v0", scenario: "extensa_estimate", class: "ExtenSAEstimate" },
    EnvSpec { id: "BHA-Reach-v0", scenario: "bha_reach", class: "BHAReach" },
    EnvSpec { id: "BHA-Reach-v1", scenario: "bha_reach_100ms", class: "BHAReachV1" },
    EnvSpec { id: "BHA-Compliant-v0", scenario: "bha_compliant", class: "BHACompliant" },
];

impl EnvSpec {
    /// The spec of an id, with or without the `softpneu/` namespace (or a module prefix
    /// `softpneu:softpneu/…` as RLlib writes it).
    pub fn find(id: &str) -> Option<&'static EnvSpec> {
        let id = id.rsplit_once(':').map_or(id, |(_, rest)| rest);
        let id = id.strip_prefix("softpneu/").unwrap_or(id);
        ENVS.iter().find(|s| s.id == id)
    }

    /// The spec of an id, or an [`ArgumentError::UnknownChoice`] listing the registered ids.
    pub fn get(id: &str) -> Result<&'static EnvSpec> {
        Self::find(id).ok_or_else(|| {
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

/// Steps in an episode of `episode_s` at `control_period_s` (at least one).
pub fn episode_steps(episode_s: f64, control_period_s: f64) -> u64 {
    (episode_s / control_period_s).round().max(1.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_registered_scenario_loads_and_has_the_episode_length_python_registered() {
        let steps: Vec<u64> = ENVS.iter().map(|s| s.max_episode_steps().unwrap()).collect();
        assert_eq!(steps, [800, 4000, 6000, 6000, 2000, 200, 6000]);
        assert_eq!(EnvSpec::find("softpneu:softpneu/BHA-Reach-v0").unwrap().scenario, "bha_reach");
        assert!(EnvSpec::get("ExtenSA-Foo-v0").is_err());
    }
}
