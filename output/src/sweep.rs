//! A sweep's outputs ([`SweepRow`]s of [`softpneu::evaluate::sweep`]): a Markdown table per env
//! with one row per grid point and policy, a CSV with one row per grid point, policy and env
//! (full precision), and one PNG per env, metric and swept field: the metric's mean with its
//! 95 % interval against the field's values, one line per policy (and per combination of the
//! other fields' values).

use super::tables::{axis_label, csv_text, file_safe, header, md_cell, md_text, summary_cells};
use crate::plot::{self, Mark, Panel, Series};
use softpneu::error::{Error, OutputError, Result};
use softpneu::evaluate::sweep::{Axis, SweepRow};
use softpneu::evaluate::{MetricDef, Stat};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn envs_in_order(rows: &[SweepRow]) -> Vec<&str> {
    let mut envs: Vec<&str> = Vec::new();
    for r in rows {
        if !envs.contains(&r.result.env.as_str()) {
            envs.push(&r.result.env);
        }
    }
    envs
}

/// The sweep as Markdown: per env a table with the swept fields' values, the policy, the
/// episodes and each metric's mean ± 95 % CI half-width (as [`super::tables::markdown`]).
pub fn markdown(axes: &[Axis], rows: &[SweepRow]) -> String {
    let mut s = String::new();
    for env in envs_in_order(rows) {
        let here: Vec<&SweepRow> = rows.iter().filter(|r| r.result.env == env).collect();
        let defs = &here[0].result.metrics;
        let fields: Vec<String> = axes.iter().map(|a| format!("`{}`", md_text(&a.field))).collect();
        let _ = writeln!(s, "### {}\n", md_text(env));
        let _ = writeln!(s, "| {} | policy | episodes | {} |", fields.join(" | "), defs.iter().map(header).collect::<Vec<_>>().join(" | "));
        let _ = writeln!(s, "|{}---|---:|{}", "---|".repeat(axes.len()), "---:|".repeat(defs.len()));
        for r in here {
            let values: Vec<String> = r.point.iter().map(|(_, v)| md_text(v)).collect();
            let cells: Vec<String> = r.result.summary().iter().map(md_cell).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                values.join(" | "),
                md_text(&r.result.policy),
                r.result.records.len(),
                cells.join(" | ")
            );
        }
        s.push('\n');
    }
    s.push_str(
        "Cells: mean ± half-width of the 95 % confidence interval of the mean (Student t) over the episodes, which are \
         the same at every grid point (episode k is reset with seed + k); `converged`: the fraction [Wilson interval].\n",
    );
    s
}

/// The sweep as CSV: one row per grid point, policy and env: `env`, the swept fields, `policy`,
/// `episodes`, and per metric its mean, std, n and 95 % CI bounds (full precision; a metric an
/// env lacks is left empty).
pub fn csv(axes: &[Axis], rows: &[SweepRow]) -> String {
    let mut defs: Vec<MetricDef> = Vec::new();
    for r in rows {
        for d in &r.result.metrics {
            if !defs.iter().any(|x| x.name == d.name) {
                defs.push(*d);
            }
        }
    }
    let mut s = String::from("env");
    for a in axes {
        let _ = write!(s, ",{}", csv_text(&a.field));
    }
    s.push_str(",policy,episodes");
    for d in &defs {
        let n = d.name;
        let _ = write!(s, ",{n}_mean,{n}_std,{n}_n,{n}_ci95_low,{n}_ci95_high");
    }
    s.push('\n');
    for r in rows {
        let sum = r.result.summary();
        s.push_str(&csv_text(&r.result.env));
        for (_, v) in &r.point {
            let _ = write!(s, ",{}", csv_text(v));
        }
        let _ = write!(s, ",{},{}", csv_text(&r.result.policy), r.result.records.len());
        for d in &defs {
            match sum.iter().find(|x| x.def.name == d.name) {
                Some(x) => {
                    summary_cells(&mut s, x);
                }
                None => s.push_str(",,,,,"),
            }
        }
        s.push('\n');
    }
    s
}

/// One line of a sweep figure: a label and, per value of the swept field, the metric's mean
/// and interval (NaN where no row has that value).
struct Line {
    label: String,
    mean: Vec<f64>,
    low: Vec<f64>,
    high: Vec<f64>,
}

/// The positions of an axis's values on a figure's x axis: the numbers themselves where every
/// value is one, else 0, 1, 2, … (and the values listed in the axis label).
fn positions(axis: &Axis) -> (Vec<f64>, String) {
    let numbers: Option<Vec<f64>> = axis.values.iter().map(|v| v.trim().parse::<f64>().ok().filter(|x| x.is_finite())).collect();
    match numbers {
        Some(x) => (x, axis.field.clone()),
        None => {
            let listed = axis.values.iter().enumerate().map(|(k, v)| format!("{k}: {v}")).collect::<Vec<_>>().join(", ");
            ((0..axis.values.len()).map(|k| k as f64).collect(), format!("{} ({listed})", axis.field))
        }
    }
}

/// One PNG per env, metric and swept field, written into `dir` as
/// `sweep_<env>_<metric>_vs_<field>.png`: the metric's mean over the episodes at each value of
/// the field, with its 95 % interval as a band, one line per policy and combination of the other
/// fields' values. Their paths, in that order.
pub fn figures(axes: &[Axis], rows: &[SweepRow], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Output(OutputError::write(dir.display(), e)))?;
    let mut out = Vec::new();
    for env in envs_in_order(rows) {
        let here: Vec<&SweepRow> = rows.iter().filter(|r| r.result.env == env).collect();
        let summaries: Vec<_> = here.iter().map(|r| r.result.summary()).collect();
        let defs = &here[0].result.metrics;
        for (k, d) in defs.iter().enumerate() {
            for (ai, axis) in axes.iter().enumerate() {
                let (xs, x_label) = positions(axis);
                // A line per policy and values of the other fields, in first-seen order.
                let mut lines: Vec<Line> = Vec::new();
                for (r, sum) in here.iter().zip(&summaries) {
                    let others: Vec<String> =
                        r.point.iter().enumerate().filter(|(j, _)| *j != ai).map(|(_, (f, v))| format!("{f}={v}")).collect();
                    let label =
                        if others.is_empty() { r.result.policy.clone() } else { format!("{}, {}", r.result.policy, others.join(", ")) };
                    let at = axis.values.iter().position(|v| *v == r.point[ai].1).expect("a point's value is on its axis");
                    let n = axis.values.len();
                    let line = match lines.iter().position(|l| l.label == label) {
                        Some(i) => &mut lines[i],
                        None => {
                            lines.push(Line { label, mean: vec![f64::NAN; n], low: vec![f64::NAN; n], high: vec![f64::NAN; n] });
                            lines.last_mut().expect("just pushed")
                        }
                    };
                    let s = &sum[k];
                    line.mean[at] = s.mean;
                    line.low[at] = s.ci95_low;
                    line.high[at] = s.ci95_high;
                }
                // Lines through the values in increasing order; dots where two values fall on one x
                // (`1` and `1.0`).
                let mut increasing = xs.clone();
                increasing.sort_by(f64::total_cmp);
                let mark = if increasing.windows(2).all(|w| w[0] < w[1]) { Mark::Line } else { Mark::Points };
                let series = lines
                    .into_iter()
                    .map(|l| {
                        // In increasing x (grid values may be given in any order).
                        let mut idx: Vec<usize> = (0..xs.len()).collect();
                        idx.sort_by(|a, b| xs[*a].total_cmp(&xs[*b]));
                        let pick = |v: &[f64]| idx.iter().map(|i| v[*i]).collect::<Vec<_>>();
                        Series::new(l.label, pick(&xs), pick(&l.mean), mark).with_band(pick(&l.low), pick(&l.high))
                    })
                    .collect();
                let what = if matches!(d.stat, Stat::Proportion) { "fraction, 95 % Wilson interval" } else { "mean, 95 % CI" };
                let panel = Panel {
                    title: format!("{env}: {} against {} ({what})", d.name, axis.field),
                    x_label: x_label.clone(),
                    y_label: axis_label(d),
                    series,
                    ..Panel::default()
                };
                let path = dir.join(format!("sweep_{}_{}_vs_{}.png", file_safe(env), d.name, file_safe(&axis.field)));
                plot::lines(&path, &[panel])?;
                out.push(path);
            }
        }
    }
    Ok(out)
}
