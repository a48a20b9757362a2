//! Versions mean dynamics: every registered id's dynamics digest and score anchors are pinned
//! in `softpneu::envs::ENVS`, and CHANGELOG.md's table of ids lists each id with its digest.
//! A change to an id's physics, task or reward fails here until the id's version is bumped (a
//! new id, a new row): an id never has two digests in the table.

use softpneu::envs::registry::{normalized_score, EnvSpec, ENVS, RETIRED};
use softpneu::evaluate::reference::{anchors_of, reference_rows};
use std::collections::HashMap;

fn changelog_rows() -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../CHANGELOG.md")).unwrap();
    let start = text.find("### Ids and their dynamics digests").expect("CHANGELOG.md has the table of ids");
    text[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().trim_matches('`').to_string()).collect())
        .collect()
}

#[test]
fn every_id_steps_the_dynamics_its_digest_pins() {
    for spec in ENVS {
        let got = spec.dynamics_digest().unwrap();
        assert_eq!(
            got, spec.digest,
            "the dynamics of {} changed (digest {got:#018x}, pinned {:#018x}): bump its version (a new id in ENVS and \
             the Python docstring), pin the new digest and add its row to CHANGELOG.md's env version history",
            spec.id, spec.digest
        );
    }
}

#[test]
fn the_changelog_lists_every_id_once_with_its_digest_and_every_retired_id() {
    let rows = changelog_rows();
    let mut digests: HashMap<&str, Vec<&str>> = HashMap::new();
    for r in &rows {
        digests.entry(r[0].trim_start_matches("softpneu/")).or_default().push(r[2].as_str());
    }
    for spec in ENVS {
        let want = format!("{:#018x}", spec.digest);
        assert_eq!(digests.get(spec.id), Some(&vec![want.as_str()]), "{}: one row in CHANGELOG.md with digest {want}", spec.id);
    }
    for r in RETIRED {
        assert!(digests.contains_key(r.id), "the retired {} has its row in CHANGELOG.md", r.id);
    }
    for (id, d) in &digests {
        assert!(d.len() == 1, "{id} has {} rows: an id has one set of dynamics, a new one is a new version", d.len());
        assert!(
            EnvSpec::find(id).is_some() || RETIRED.iter().any(|r| r.id == *id),
            "{id} in CHANGELOG.md is neither registered nor retired"
        );
    }
}

/// The anchors are what the reference episodes give: `zero`'s mean return and the best paper
/// baseline's, bit for bit (`cargo run --release -p softpneu --example reference -- --pins`
/// prints them).
#[test]
fn the_score_anchors_are_the_reference_episodes_returns() {
    for spec in ENVS {
        let rows = reference_rows(spec, &|_| Ok(())).unwrap();
        let a = anchors_of(spec, &rows).unwrap();
        assert_eq!(a, spec.anchors, "{}: anchors from the reference episodes", spec.id);
        assert_eq!(normalized_score(spec.id, a.zero).unwrap(), 0.0);
        assert!((normalized_score(spec.id, a.best_return).unwrap() - 1.0).abs() < 1e-12);
        let random = rows.iter().find(|r| r.policy == "random").unwrap().summary.mean;
        assert!(random.is_finite(), "{}: random's return", spec.id);
    }
    assert!(normalized_score("ExtenSA-Reach-v1", f64::NAN).is_err());
    assert!(normalized_score("ExtenSA-Reach-v0", 0.0).unwrap_err().to_string().contains("use ExtenSA-Reach-v1"));
}
