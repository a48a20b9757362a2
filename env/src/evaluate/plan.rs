//! The plan of a comparison: which policy runs on which env, in table order. The one plan
//! `softpneu compare` and `softpneu sweep` (the CLI) and `softpneu.compare` and `softpneu.sweep`
//! (Python) share.

use crate::error::{ArgumentError, Error, Result};
use crate::policy::find_baseline;
use crate::sim::Model;

/// What one policy of a comparison is on one env.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Planned<'a> {
    /// A built-in baseline by name: it runs where it applies.
    Baseline(&'a str),
    /// The caller's own policy (a Python callable or agent): it runs here.
    Own,
    /// Nothing: the policy was given for other envs only.
    Absent,
}

/// The env ids of a comparison without the `softpneu/` namespace, as its tables name them.
pub fn env_label(id: &str) -> &str {
    id.strip_prefix("softpneu/").unwrap_or(id)
}

/// The (env, policy) index pairs of a comparison in table order: env by env, then the
/// policies as given, a baseline left out where it does not run. `models[i]` is env
/// `labels[i]`'s; `policies[k]` is policy k's name and what it is on each env, in the envs'
/// order.
///
/// Errors, before anything runs (`function` names the caller): no envs or no policies; an env
/// given twice (with or without the namespace) or a policy name given twice; an unknown
/// baseline; a policy that runs on none of the envs.
pub fn plan(function: &str, labels: &[String], models: &[&Model], policies: &[(String, Vec<Planned<'_>>)]) -> Result<Vec<(usize, usize)>> {
    let invalid = |argument: &str, reason: String| Error::Argument(ArgumentError::invalid(function, argument, &reason));
    if labels.is_empty() {
        return Err(invalid("env_ids", "no env ids given: a comparison needs at least one".into()));
    }
    if policies.is_empty() {
        return Err(invalid("policies", "no policies given: a comparison needs at least one".into()));
    }
    for (i, label) in labels.iter().enumerate() {
        if labels[..i].iter().any(|l| env_label(l) == env_label(label)) {
            return Err(invalid("env_ids", format!("{label} is given more than once: give each env once")));
        }
    }
    for (k, (name, _)) in policies.iter().enumerate() {
        if policies[..k].iter().any(|(n, _)| n == name) {
            return Err(invalid("policies", format!("policy \"{name}\" is given more than once: give each policy once")));
        }
    }
    let mut pairs = Vec::new();
    let mut used = vec![false; policies.len()];
    for (i, model) in models.iter().enumerate() {
        for (k, (_, per_env)) in policies.iter().enumerate() {
            let runs = match per_env.get(i).copied().unwrap_or(Planned::Absent) {
                Planned::Baseline(name) => find_baseline(name)?.applies_to(model),
                Planned::Own => true,
                Planned::Absent => false,
            };
            if runs {
                pairs.push((i, k));
                used[k] = true;
            }
        }
    }
    if let Some(k) = used.iter().position(|u| !u) {
        let (name, per_env) = &policies[k];
        // A baseline given for every env runs on its own kind of env; anything else was given
        // only for envs where it does not run.
        let everywhere = match per_env.first() {
            Some(Planned::Baseline(b)) if per_env.len() == labels.len() && per_env.iter().all(|p| *p == Planned::Baseline(b)) => {
                find_baseline(b).ok()
            }
            _ => None,
        };
        let reason = match everywhere {
            Some(b) => format!("policy \"{name}\" runs on {} envs, and none of {labels:?} is one", b.runs_on),
            None => format!("policy \"{name}\" runs on none of {labels:?}: it is given only for envs where it does not run"),
        };
        return Err(invalid("policies", reason));
    }
    Ok(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    fn model(name: &str) -> Model {
        Model::new(Scenario::builtin(name, &[]).unwrap()).unwrap()
    }

    #[test]
    fn baselines_run_where_they_apply_in_table_order() {
        let (e, b) = (model("extensa_reach"), model("bha_reach"));
        let labels = vec!["ExtenSA-Reach-v1".to_string(), "BHA-Reach-v2".to_string()];
        let policies = vec![
            ("pid".to_string(), vec![Planned::Baseline("pid"); 2]),
            ("zero".to_string(), vec![Planned::Baseline("zero"); 2]),
            ("mine".to_string(), vec![Planned::Own, Planned::Absent]),
        ];
        let pairs = plan("compare", &labels, &[&e, &b], &policies).unwrap();
        assert_eq!(pairs, [(0, 1), (0, 2), (1, 0), (1, 1)]);
    }

    #[test]
    fn what_cannot_be_planned_is_named() {
        let e = model("extensa_reach");
        let one = vec!["ExtenSA-Reach-v1".to_string()];
        let err = |labels: &[String], models: &[&Model], policies: &[(String, Vec<Planned>)]| {
            plan("compare", labels, models, policies).unwrap_err().to_string()
        };
        let pid = vec![("pid".to_string(), vec![Planned::Baseline("pid")])];
        assert!(err(&one, &[&e], &pid).contains("\"pid\" runs on BHA envs, and none of"));
        let twice = vec!["ExtenSA-Reach-v1".to_string(), "softpneu/ExtenSA-Reach-v1".to_string()];
        assert!(err(&twice, &[&e, &e], &pid).contains("softpneu/ExtenSA-Reach-v1 is given more than once"));
        let ff = ("model-ff".to_string(), vec![Planned::Baseline("model-ff")]);
        assert!(err(&one, &[&e], &[ff.clone(), ff]).contains("policy \"model-ff\" is given more than once"));
        let (e2, b2) = (model("extensa_reach"), model("bha_reach"));
        let two = vec!["ExtenSA-Reach-v1".to_string(), "BHA-Reach-v2".to_string()];
        let only_bha = vec![("x".to_string(), vec![Planned::Absent, Planned::Baseline("model-ff")])];
        assert!(err(&two, &[&e2, &b2], &only_bha).contains("\"x\" runs on none of"), "given only where it does not run");
        let bad = vec![("pdi".to_string(), vec![Planned::Baseline("pdi")])];
        assert!(matches!(plan("compare", &one, &[&e], &bad), Err(Error::Argument(ArgumentError::UnknownChoice { .. }))));
        assert!(err(&[], &[], &pid).contains("no env ids"));
        assert!(err(&one, &[&e], &[]).contains("no policies"));
    }
}
