//! One policy's evaluation on one env as data: its records and their summaries (the tables and
//! figures of it are in `softpneu_output::tables`).

use super::metrics::{metric_named, Conditions, EpisodeRecord, MetricDef, Stat};
use super::stats::{summarise, Summary};
use crate::error::{ArgumentError, Error, Result, StateError};
use serde::{Deserialize, Serialize};

/// One policy's evaluation on one env, ready for tables and figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluated {
    /// The env's label (an id, a scenario name or file).
    pub env: String,
    /// The policy's name.
    pub policy: String,
    /// The metrics.
    pub metrics: Vec<MetricDef>,
    /// One record per episode.
    pub records: Vec<EpisodeRecord>,
}

impl Evaluated {
    /// The values of metric `k` over the episodes.
    pub fn values(&self, k: usize) -> Vec<f64> {
        self.records.iter().map(|r| r.metrics[k]).collect()
    }
    /// One summary per metric; a [`Stat::CensoredUnless`] metric counts its censored values
    /// (those of the episodes whose named proportion metric is 0).
    pub fn summary(&self) -> Vec<Summary> {
        self.metrics
            .iter()
            .enumerate()
            .map(|(k, d)| {
                let values = self.values(k);
                let mut s = summarise(*d, &values);
                if let Stat::CensoredUnless(by) = d.stat {
                    let flag = self.metrics.iter().position(|x| x.name == by).map(|j| self.values(j));
                    s.censored = flag.map(|f| values.iter().zip(&f).filter(|(v, f)| v.is_finite() && **f == 0.0).count());
                }
                s
            })
            .collect()
    }
}

/// [`Evaluated`] as data that serialises: metrics by name and definition, every float by its
/// bits (NaN marks an undefined metric, and JSON has no NaN), so a round trip is bit for bit.
#[derive(Serialize, Deserialize)]
struct Stored {
    env: String,
    policy: String,
    /// (name, definition) of each metric.
    metrics: Vec<(String, String)>,
    records: Vec<StoredRecord>,
}

#[derive(Serialize, Deserialize)]
struct StoredRecord {
    episode: usize,
    seed: u64,
    target: Vec<u64>,
    payload_kg: u64,
    payload_events: Vec<(u64, u64)>,
    push_events: Vec<(u64, u64)>,
    metrics: Vec<u64>,
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}
fn pairs(v: &[(f64, f64)]) -> Vec<(u64, u64)> {
    v.iter().map(|(a, b)| (a.to_bits(), b.to_bits())).collect()
}
fn unpairs(v: &[(u64, u64)]) -> Vec<(f64, f64)> {
    v.iter().map(|(a, b)| (f64::from_bits(*a), f64::from_bits(*b))).collect()
}

impl Evaluated {
    /// The evaluation as JSON, every value bit for bit ([`Evaluated::from_json`] reads it back);
    /// how a result leaves a worker process (pickling).
    pub fn to_json(&self) -> String {
        let stored = Stored {
            env: self.env.clone(),
            policy: self.policy.clone(),
            metrics: self.metrics.iter().map(|d| (d.name.to_string(), d.doc.to_string())).collect(),
            records: self
                .records
                .iter()
                .map(|r| StoredRecord {
                    episode: r.episode,
                    seed: r.seed,
                    target: bits(&r.conditions.target),
                    payload_kg: r.conditions.payload_kg.to_bits(),
                    payload_events: pairs(&r.conditions.payload_events),
                    push_events: pairs(&r.conditions.push_events),
                    metrics: bits(&r.metrics),
                })
                .collect(),
        };
        serde_json::to_string(&stored).expect("plain data serialises")
    }

    /// Reads [`Evaluated::to_json`]; text that is not one (or names a metric softpneu does not
    /// define, or records of another length) is a [`StateError::Corrupt`].
    pub fn from_json(text: &str) -> Result<Self> {
        let corrupt = |reason: String| Error::State(StateError::Corrupt { reason });
        let s: Stored = serde_json::from_str(text).map_err(|e| corrupt(format!("an evaluation result: {e}")))?;
        let metrics = s
            .metrics
            .iter()
            .map(|(name, doc)| {
                metric_named(name, doc).ok_or_else(|| corrupt(format!("an evaluation result names an unknown metric {name:?}")))
            })
            .collect::<Result<Vec<_>>>()?;
        let records = s
            .records
            .into_iter()
            .map(|r| {
                if r.metrics.len() != metrics.len() {
                    return Err(corrupt(format!("episode {}: {} metric values for {} metrics", r.episode, r.metrics.len(), metrics.len())));
                }
                Ok(EpisodeRecord {
                    episode: r.episode,
                    seed: r.seed,
                    conditions: Conditions {
                        target: r.target.iter().map(|x| f64::from_bits(*x)).collect(),
                        payload_kg: f64::from_bits(r.payload_kg),
                        payload_events: unpairs(&r.payload_events),
                        push_events: unpairs(&r.push_events),
                    },
                    metrics: r.metrics.iter().map(|x| f64::from_bits(*x)).collect(),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { env: s.env, policy: s.policy, metrics, records })
    }

    /// Whether two results are the same bit for bit (`==` says no where a metric is NaN).
    pub fn same_bits(&self, other: &Self) -> bool {
        self.to_json() == other.to_json()
    }

    /// The chunks of one evaluation (run as [`EvalSpec`](super::EvalSpec)s whose `first_episode`
    /// follow on from each other, e.g. on several workers) as the one evaluation: the same env,
    /// policy and metrics, records in episode order, each episode once. An
    /// [`ArgumentError::Invalid`] on `parts` names what does not fit.
    pub fn concat(parts: Vec<Evaluated>) -> Result<Self> {
        let invalid = |reason: String| Error::Argument(ArgumentError::invalid("Evaluated::concat", "parts", reason));
        let mut it = parts.into_iter();
        let mut whole = it.next().ok_or_else(|| invalid("no parts".into()))?;
        for part in it {
            if (&part.env, &part.policy) != (&whole.env, &whole.policy) || part.metrics != whole.metrics {
                return Err(invalid(format!(
                    "a part of {} on {} among the parts of {} on {}",
                    part.policy, part.env, whole.policy, whole.env
                )));
            }
            let next = whole.records.last().map(|r| r.episode + 1);
            if let (Some(next), Some(first)) = (next, part.records.first()) {
                if first.episode != next {
                    return Err(invalid(format!("a part starting at episode {} after episode {}", first.episode, next - 1)));
                }
            }
            whole.records.extend(part.records);
        }
        Ok(whole)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::{evaluate_baseline, metrics_for, EvalSpec};
    use crate::sim::Model;
    use crate::Scenario;
    use std::sync::Arc;

    /// Chunks of an evaluation run on their own (as Ray tasks do) and put together are the
    /// whole, bit for bit; the JSON a result leaves a worker as reads back to the same bits
    /// (NaN metrics of the Estimate task included); what is not one is a state error.
    #[test]
    fn chunks_concatenate_to_the_whole_and_json_round_trips_bit_for_bit() {
        let ov = [crate::scenario::parse_override("task.episode_s=0.5").unwrap()];
        let model = Arc::new(Model::new(Scenario::builtin("extensa_estimate", &ov).unwrap()).unwrap());
        let spec = EvalSpec { episodes: 5, seed: 7, num_envs: 2, ..EvalSpec::default() };
        let run = |spec: &EvalSpec| Evaluated {
            env: "ExtenSA-Estimate-v1".into(),
            policy: "model-ff".into(),
            metrics: metrics_for(&model),
            records: evaluate_baseline(&model, "model-ff", spec, &crate::error::no_progress).unwrap(),
        };
        let whole = run(&spec);
        assert!(whole.records.iter().flat_map(|r| &r.metrics).any(|x| x.is_nan()), "a NaN metric to carry");
        let parts: Vec<Evaluated> = [(0, 2), (2, 2), (4, 1)]
            .into_iter()
            .map(|(first, n)| run(&EvalSpec { episodes: n, first_episode: first, num_threads: Some(2), ..spec }))
            .collect();
        assert!(Evaluated::concat(parts.clone()).unwrap().same_bits(&whole));
        assert!(Evaluated::concat(vec![parts[0].clone(), parts[2].clone()]).is_err(), "episodes 2–3 missing");
        let back = Evaluated::from_json(&whole.to_json()).unwrap();
        assert!(back.same_bits(&whole) && back.metrics == whole.metrics);
        assert!(matches!(Evaluated::from_json("{\"env\": 1}"), Err(Error::State(StateError::Corrupt { .. }))));
    }
}
