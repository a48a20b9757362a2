//! The comparison's outputs: evaluation results ([`Evaluated`]) as Markdown and CSV tables,
//! every episode as CSV, and box-and-strip figures.

use softpneu::error::{Error, OutputError, Result};
use softpneu::evaluate::{Better, Evaluated, MetricDef, Stat, Summary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A number with 4 significant digits (tables); NaN as "–".
pub fn fmt_sig(x: f64) -> String {
    if !x.is_finite() {
        return "–".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let digits = 3 - x.abs().log10().floor() as i32;
    if digits <= 0 {
        format!("{x:.0}")
    } else {
        format!("{x:.*}", digits as usize)
    }
}

pub(crate) fn envs_in_order(results: &[Evaluated]) -> Vec<&str> {
    let mut envs: Vec<&str> = Vec::new();
    for r in results {
        if !envs.contains(&r.env.as_str()) {
            envs.push(&r.env);
        }
    }
    envs
}

pub(crate) fn header(d: &MetricDef) -> String {
    if d.unit.is_empty() {
        d.name.to_string()
    } else {
        format!("{} ({})", d.name, d.unit)
    }
}

/// A figure's axis label: the metric's name in words and its unit once
/// (`rmse_chamber_length_mm` → `rmse chamber length (mm)`, not `rmse_chamber_length_mm (mm)`).
pub(crate) fn axis_label(d: &MetricDef) -> String {
    let suffix = format!("_{}", if d.unit == "%" { "pct" } else { d.unit });
    let name = d.name.strip_suffix(suffix.as_str()).filter(|_| !d.unit.is_empty()).unwrap_or(d.name).replace('_', " ");
    if d.unit.is_empty() {
        name
    } else {
        format!("{name} ({})", d.unit)
    }
}

/// A name as Markdown table text: `|` escaped, line breaks as spaces.
pub(crate) fn md_text(s: &str) -> String {
    s.replace('|', "\\|").replace(['\r', '\n'], " ")
}

/// A table cell: mean ± the t half-width, a proportion with its Wilson interval in brackets, and
/// the censored count where there is one.
pub(crate) fn md_cell(x: &Summary) -> String {
    let mut c = match x.def.stat {
        Stat::Proportion if x.ci95_low.is_finite() => {
            format!("{} [{}, {}]", fmt_sig(x.mean), fmt_sig(x.ci95_low), fmt_sig(x.ci95_high))
        }
        _ if x.ci95_low.is_finite() => format!("{} ± {}", fmt_sig(x.mean), fmt_sig((x.ci95_high - x.ci95_low) / 2.0)),
        _ => fmt_sig(x.mean),
    };
    if let Some(k) = x.censored.filter(|k| *k > 0) {
        let _ = write!(c, " ({k} cens.)");
    }
    c
}

/// The comparison as Markdown: one table per env, one row per policy, each cell the mean ± the
/// 95 % CI half-width over the episodes (proportions: the Wilson interval; censored counts noted).
pub fn markdown(results: &[Evaluated]) -> String {
    let mut s = String::new();
    for env in envs_in_order(results) {
        let rows: Vec<&Evaluated> = results.iter().filter(|r| r.env == env).collect();
        let defs = &rows[0].metrics;
        let _ = writeln!(s, "### {}\n", md_text(env));
        let _ = writeln!(s, "| policy | episodes | {} |", defs.iter().map(header).collect::<Vec<_>>().join(" | "));
        let _ = writeln!(s, "|---|---:|{}", "---:|".repeat(defs.len()));
        for r in rows {
            let cells: Vec<String> = r.summary().iter().map(md_cell).collect();
            let _ = writeln!(s, "| {} | {} | {} |", md_text(&r.policy), r.records.len(), cells.join(" | "));
        }
        s.push('\n');
    }
    s.push_str(
        "Cells: mean ± half-width of the 95 % confidence interval of the mean (Student t), over the episodes; \
         `converged`: the fraction converged [its 95 % Wilson score interval]; `convergence_time_s`: \
         \"(k cens.)\" counts the episodes that ended outside the tube, counted at the episode length.\n",
    );
    s
}

/// A metric's summary as CSV cells after a comma each: mean, std, n, 95 % CI low and high.
pub(crate) fn summary_cells(s: &mut String, x: &Summary) {
    let _ = write!(s, ",{},{},{},{},{}", csv_field(x.mean), csv_field(x.std), x.n, csv_field(x.ci95_low), csv_field(x.ci95_high));
}

pub(crate) fn csv_field(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// A text field quoted as RFC 4180 asks: in double quotes, inner quotes doubled, where it holds
/// a comma, a quote or a line break.
pub(crate) fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\r', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The comparison as CSV, one row per (env, policy) and for every metric its mean, std, n and
/// the 95 % CI bounds (full precision: a CSV compares bit for bit), and for censored metrics
/// (`convergence_time_s`) a `_censored` count. Text fields are quoted per RFC 4180.
pub fn csv(results: &[Evaluated]) -> String {
    let mut defs: Vec<MetricDef> = Vec::new();
    for r in results {
        for d in &r.metrics {
            if !defs.iter().any(|x| x.name == d.name) {
                defs.push(*d);
            }
        }
    }
    let censored = |d: &MetricDef| matches!(d.stat, Stat::CensoredUnless(_));
    let mut s = String::from("env,policy,episodes");
    for d in &defs {
        let n = d.name;
        let _ = write!(s, ",{n}_mean,{n}_std,{n}_n,{n}_ci95_low,{n}_ci95_high");
        if censored(d) {
            let _ = write!(s, ",{n}_censored");
        }
    }
    s.push('\n');
    for r in results {
        let sum = r.summary();
        let _ = write!(s, "{},{},{}", csv_text(&r.env), csv_text(&r.policy), r.records.len());
        for d in &defs {
            match sum.iter().find(|x| x.def.name == d.name) {
                Some(x) => {
                    summary_cells(&mut s, x);
                    if censored(d) {
                        let _ = write!(s, ",{}", x.censored.map_or(String::new(), |k| k.to_string()));
                    }
                }
                None => s.push_str(if censored(d) { ",,,,,," } else { ",,,,," }),
            }
        }
        s.push('\n');
    }
    s
}

/// Every episode as CSV (long format): env, policy, episode, seed, the conditions, the metrics.
pub fn episodes_csv(results: &[Evaluated]) -> String {
    let mut s = String::from("env,policy,episode,seed,target,payload_kg,payload_events,push_events,metric,value\n");
    for r in results {
        for rec in &r.records {
            let c = &rec.conditions;
            let target = c.target.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(";");
            let pe = c.payload_events.iter().map(|(t, m)| format!("{t}@{m}")).collect::<Vec<_>>().join(";");
            let pu = c.push_events.iter().map(|(t, f)| format!("{t}@{f}")).collect::<Vec<_>>().join(";");
            for (d, v) in r.metrics.iter().zip(&rec.metrics) {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{target},{},{pe},{pu},{},{}",
                    csv_text(&r.env),
                    csv_text(&r.policy),
                    rec.episode,
                    rec.seed,
                    c.payload_kg,
                    d.name,
                    csv_field(*v)
                );
            }
        }
    }
    s
}

pub(crate) fn file_safe(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// Box-and-strip figures of the per-episode metric distributions, one PNG per env and metric
/// (every policy side by side), written into `dir` as `<env>_<metric>.png`. Two env labels
/// that make the same file name (`c_d/x.toml` and `c/d/x.toml`) get `__2`, `__3`, … after the
/// later ones' names, so that no figure overwrites another.
pub fn figures(results: &[Evaluated], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Output(OutputError::write(dir.display(), e)))?;
    let mut out = Vec::new();
    let mut stems: Vec<String> = Vec::new();
    for env in envs_in_order(results) {
        let base = file_safe(env);
        let taken = stems.iter().filter(|s| **s == base || s.strip_prefix(&base).is_some_and(|r| r.starts_with("__"))).count();
        let stem = if taken == 0 { base.clone() } else { format!("{base}__{}", taken + 1) };
        stems.push(stem.clone());
        let rows: Vec<&Evaluated> = results.iter().filter(|r| r.env == env).collect();
        for (k, d) in rows[0].metrics.iter().enumerate() {
            let groups: Vec<(String, Vec<f64>)> = rows.iter().map(|r| (r.policy.clone(), r.values(k))).collect();
            // A censored metric's values where its proportion metric is 0 (the event never happened).
            let censored: Vec<Vec<bool>> = match d.stat {
                Stat::CensoredUnless(flag) => match rows[0].metrics.iter().position(|m| m.name == flag) {
                    Some(j) => rows.iter().map(|r| r.values(j).iter().map(|f| *f == 0.0).collect()).collect(),
                    None => Vec::new(),
                },
                _ => Vec::new(),
            };
            let path = dir.join(format!("{stem}_{}.png", d.name));
            crate::plot::distributions(&path, &format!("{env}: {}", d.name), &axis_label(d), &groups, &censored)?;
            out.push(path);
        }
    }
    Ok(out)
}

/// The per-metric definitions of an env as a Markdown list (for documentation).
pub fn metrics_markdown(defs: &[MetricDef]) -> String {
    let mut s = String::new();
    for d in defs {
        let unit = if d.unit.is_empty() { String::new() } else { format!(" ({})", d.unit) };
        let better = match d.better {
            Better::Lower => "lower is better",
            Better::Higher => "higher is better",
        };
        let _ = writeln!(s, "- `{}`{unit}, {better}: {}", d.name, d.doc);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use softpneu::evaluate::metrics::{metrics_for, Conditions, EpisodeRecord};
    use softpneu::sim::Model;
    use softpneu::Scenario;

    /// Regression: figures were labelled `rmse_chamber_length_mm (mm)`.
    #[test]
    fn axis_labels_give_the_unit_once() {
        let model = Model::new(Scenario::builtin("bha_reach", &[]).unwrap()).unwrap();
        let defs = metrics_for(&model);
        let label = |name: &str| axis_label(defs.iter().find(|d| d.name == name).unwrap());
        assert_eq!(label("rmse_chamber_length_mm"), "rmse chamber length (mm)");
        assert_eq!(label("air_kg"), "air (kg)");
        assert_eq!(label("return"), "return");
        for d in &defs {
            let l = axis_label(d);
            assert!(d.unit.is_empty() || l.matches(d.unit).count() == 1, "{l}");
        }
    }

    fn evaluated(env: &str, policy: &str, converged: &[f64]) -> Evaluated {
        let model = Model::new(Scenario::builtin("extensa_reach", &[]).unwrap()).unwrap();
        let metrics = metrics_for(&model);
        let k = metrics.iter().position(|d| d.name == "converged").unwrap();
        let t = metrics.iter().position(|d| d.name == "convergence_time_s").unwrap();
        let records = converged
            .iter()
            .enumerate()
            .map(|(e, c)| {
                let mut v = vec![1.0; metrics.len()];
                v[k] = *c;
                v[t] = if *c == 1.0 { 2.0 } else { 8.0 };
                EpisodeRecord { episode: e, seed: e as u64, conditions: Conditions::default(), metrics: v }
            })
            .collect();
        Evaluated { env: env.into(), policy: policy.into(), metrics, records }
    }

    /// Env labels that make the same file name each get figures of their own (they overwrote
    /// each other: 22 figures reported, 11 written).
    #[test]
    fn figures_of_env_labels_with_the_same_file_name_do_not_collide() {
        let dir = std::env::temp_dir().join(format!("softpneu-figures-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let results = [evaluated("c_d/x.toml", "p", &[1.0, 0.0]), evaluated("c/d/x.toml", "p", &[1.0, 1.0])];
        let paths = figures(&results, &dir).unwrap();
        let unique: std::collections::HashSet<_> = paths.iter().collect();
        assert_eq!(unique.len(), paths.len(), "{paths:?}");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), paths.len());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Episodes that end outside the tube are counted at the episode length: the summary, the
    /// Markdown cell and a CSV column say how many.
    #[test]
    fn censored_convergence_times_are_counted_in_summaries_and_tables() {
        let r = evaluated("ExtenSA-Reach-v1", "p", &[1.0, 0.0, 0.0, 1.0]);
        let s = r.summary();
        let t = s.iter().find(|x| x.def.name == "convergence_time_s").unwrap();
        assert_eq!((t.censored, t.mean), (Some(2), 5.0));
        assert_eq!(s.iter().find(|x| x.def.name == "rmse_alpha_deg").unwrap().censored, None);
        let md = markdown(std::slice::from_ref(&r));
        assert!(md.contains(" (2 cens.) |") && md.contains("0.5000 ["), "{md}");
        let csv = csv(&[r]);
        let (head, row) = csv.split_once('\n').unwrap();
        let col = head.split(',').position(|c| c == "convergence_time_s_censored").unwrap();
        assert_eq!(row.trim_end().split(',').nth(col), Some("2"));
    }

    /// A policy named "pid, tuned" added a CSV column and "a|b" a Markdown one.
    #[test]
    fn names_with_commas_quotes_and_pipes_keep_the_table_columns() {
        let rs = vec![evaluated("ExtenSA-Reach-v1", "pid, tuned", &[1.0]), evaluated("ExtenSA-Reach-v1", "a|b \"x\"", &[1.0])];
        let csv = csv(&rs);
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[1].starts_with("ExtenSA-Reach-v1,\"pid, tuned\",1,"), "{}", lines[1]);
        assert!(lines[2].starts_with("ExtenSA-Reach-v1,a|b \"\"x\"\",1,") || lines[2].starts_with("ExtenSA-Reach-v1,\"a|b \"\"x\"\"\",1,"));
        // Unquoted commas: the header's count plus the one inside the quoted name.
        let commas = |l: &str| l.matches(',').count();
        assert_eq!(commas(lines[1]), commas(lines[0]) + 1);
        assert_eq!(commas(lines[2]), commas(lines[0]));
        let eps = episodes_csv(&rs);
        assert!(eps.lines().nth(1).unwrap().starts_with("ExtenSA-Reach-v1,\"pid, tuned\",0,0,"));
        let md = markdown(&rs);
        let header = md.lines().find(|l| l.starts_with("| policy")).unwrap();
        let row = md.lines().find(|l| l.starts_with("| a")).unwrap();
        let pipes = |l: &str| l.matches('|').count() - l.matches("\\|").count();
        assert_eq!(pipes(row), pipes(header), "{row}");
        assert!(row.starts_with("| a\\|b \"x\" | 1 |"), "{row}");
    }

    #[test]
    fn numbers_in_tables_have_four_significant_digits() {
        assert_eq!(fmt_sig(1234.5678), "1235");
        assert_eq!(fmt_sig(12.345678), "12.35");
        assert_eq!(fmt_sig(0.0043219), "0.004322");
        assert_eq!(fmt_sig(-3.0), "-3.000");
        assert_eq!(fmt_sig(f64::NAN), "–");
    }
}
