//! A fit's result as files (`softpneu fit` and `softpneu.fit`): the fitted values as an
//! include-able TOML, the whole result as JSON, and the Markdown report.

use softpneu::fit::FitResult;

/// The fitted values as an include-able override file (`include = ["fitted.toml"]` after
/// the scenario's own includes, or `--set`s).
pub fn toml(r: &FitResult, provenance: &str) -> String {
    let mut root = toml::Table::new();
    for p in &r.params {
        let segs: Vec<&str> = p.field.split('.').collect();
        let mut t = &mut root;
        for s in &segs[..segs.len() - 1] {
            t = t.entry(s.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new())).as_table_mut().expect("a table");
        }
        t.insert(segs[segs.len() - 1].to_string(), toml::Value::Float(p.value));
    }
    let mut s = String::new();
    for line in provenance.lines() {
        s.push_str(&format!("# {line}\n"));
    }
    for p in &r.params {
        s.push_str(&format!("# {} = {:.6e}, 95 % CI [{:.6e}, {:.6e}]\n", p.field, p.value, p.ci95[0], p.ci95[1]));
    }
    s.push_str(&toml::to_string_pretty(&root).unwrap_or_default());
    s
}

/// The result as JSON: `params.<field>.value`, `.ci95` (two numbers), `.std`, `.initial`,
/// `.bounds`; `correlation` (`fields` and `matrix`), `signals.<name>.rms_before/rms_after`,
/// the costs, the starts and `warnings`. Non-finite numbers are `null`.
pub fn json(r: &FitResult) -> serde_json::Value {
    use serde_json::{json, Map, Value};
    let num = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
    let mut params = Map::new();
    for p in &r.params {
        let mut entry = json!({"value": num(p.value), "ci95": [num(p.ci95[0]), num(p.ci95[1])], "std": num(p.std), "initial": num(p.initial), "bounds": [p.lo, p.hi]});
        if let Some(b) = p.ci95_bootstrap {
            entry["ci95_bootstrap"] = json!([num(b[0]), num(b[1])]);
        }
        params.insert(p.field.clone(), entry);
    }
    let mut signals = Map::new();
    for s in &r.signals {
        signals.insert(
            s.name.clone(),
            json!({"unit": s.unit, "weight": num(s.weight), "rms_before": num(s.rms_before), "rms_after": num(s.rms_after)}),
        );
    }
    json!({
        "params": params,
        "correlation": {
            "fields": r.params.iter().map(|p| p.field.clone()).collect::<Vec<_>>(),
            "matrix": r.correlation.iter().map(|r| r.iter().map(|&x| num(x)).collect::<Vec<_>>()).collect::<Vec<_>>(),
        },
        "signals": signals,
        "loss": r.loss.name(),
        "cost_before": num(r.cost_before),
        "cost_after": num(r.cost_after),
        "sigma2": num(r.sigma2),
        "condition": num(r.condition),
        "residuals": r.residuals,
        "rollouts": r.rollouts,
        "replay": {"mode": r.replay_mode(), "noise_samples": r.noise_samples, "commanded_logs": r.commanded},
        "diagnostics": {
            "residual_autocorrelation": r.autocorrelation.iter().map(|(n, lag, r)| (n.clone(), json!({"lag_rows": lag, "value": num(*r)}))).collect::<serde_json::Map<_, _>>(),
            "basins": r.basins,
            "realisation_spread": {
                "realisations": r.realisations,
                "widening": r.spread_widening.iter().map(|(n, w)| (n.clone(), num(*w))).collect::<serde_json::Map<_, _>>(),
            },
            "refits": r.refits.iter().map(|x| r.params.iter().zip(x).map(|(p, v)| (p.field.clone(), num(*v))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
            "curvature_ratio": r.curvature.iter().map(|(n, r)| (n.clone(), json!([num(r[0]), num(r[1])]))).collect::<serde_json::Map<_, _>>(),
        },
        "starts": r.starts.iter().map(|s| json!({"from": s.from, "to": s.to, "cost": num(s.cost), "iterations": s.iterations})).collect::<Vec<_>>(),
        "warnings": r.warnings,
    })
}

/// A Markdown report: the table of values and CIs, the correlations, the residuals per
/// signal, the warnings, and the figures named in `figures`.
pub fn markdown(r: &FitResult, title: &str, figures: &[String]) -> String {
    let boot = r.params.iter().any(|p| p.ci95_bootstrap.is_some());
    let mut s = format!(
        "# {title}\n\n| field | start | fitted | 95 % CI |{} box |\n|---|---|---|---|{}---|\n",
        if boot { " bootstrap 95 % CI |" } else { "" },
        if boot { "---|" } else { "" }
    );
    for p in &r.params {
        let b = p.ci95_bootstrap.map(|b| format!(" [{:.6}, {:.6}] |", b[0], b[1])).unwrap_or_default();
        s.push_str(&format!(
            "| `{}` | {:.6} | {:.6} | [{:.6}, {:.6}] |{b} {} … {} |\n",
            p.field, p.initial, p.value, p.ci95[0], p.ci95[1], p.lo, p.hi
        ));
    }
    s.push_str(&format!(
    "\nReplay {}. Loss {}, cost {:.6e} → {:.6e}, σ² = {:.4} (≈ 1 when the weights are the sensors' noise and the twin fits), {} residuals, {} rollouts, condition number {:.3e}.\n",
    r.replay_description(),
    r.loss.name(),
    r.cost_before,
    r.cost_after,
    r.sigma2,
    r.residuals,
    r.rollouts,
    r.condition
));
    if r.realisations > 0 {
        let widened: Vec<String> = r.spread_widening.iter().map(|(n, w)| format!("`{n}` ×{w:.2}")).collect();
        let refits = if r.refits.len() > 1 {
            format!(
                " and how far the fit moves from one set of noise realisations to another ({} sets, the value their mean)",
                r.refits.len()
            )
        } else {
            String::new()
        };
        s.push_str(&format!(
            "\nThe intervals carry how far one run of the closed loop strays from the mean run, estimated from {} further runs at the fit{refits}: their standard errors widened {}.\n",
            r.realisations,
            widened.join(", ")
        ));
    }
    if r.params.len() > 1 {
        s.push_str("\n## Correlation\n\n|   |");
        for p in &r.params {
            s.push_str(&format!(" `{}` |", p.field));
        }
        s.push_str(&format!("\n|---|{}\n", "---|".repeat(r.params.len())));
        for (p, row) in r.params.iter().zip(&r.correlation) {
            s.push_str(&format!("| `{}` |", p.field));
            for c in row {
                s.push_str(&format!(" {c:.3} |"));
            }
            s.push('\n');
        }
    }
    s.push_str("\n## Residual RMS per signal\n\n| signal | unit | weight | before | after |\n|---|---|---|---|---|\n");
    for x in &r.signals {
        s.push_str(&format!("| {} | {} | {:.4} | {:.6} | {:.6} |\n", x.name, x.unit, x.weight, x.rms_before, x.rms_after));
    }
    s.push_str("\n## Warnings\n\n");
    if r.warnings.is_empty() {
        s.push_str("None: every parameter is identified by these logs.\n");
    }
    for w in &r.warnings {
        s.push_str(&format!("- {w}\n"));
    }
    if !figures.is_empty() {
        s.push_str("\n## Measured against simulated\n\n");
        for f in figures {
            s.push_str(&format!("![{f}]({f})\n\n"));
        }
    }
    s
}
