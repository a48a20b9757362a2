//! The BHA paper's experiments, in sequence (each needs the one before): the data collection
//! (§V-A), the model fits and Table II, the convergence (Fig. 5) and the resting postures that
//! give the threshold T (§VI-A), and the interaction (Fig. 8).

use super::report::{row, Check, Section};
use super::{col, fmt_key, Ctx, Outcome, Plan};
use crate::write_csv;
use anyhow::Result;
use softpneu::experiments::bha::{self as bx, ModelKind, CONTROLLERS};
use softpneu::experiments::{mean_std, Trace};
use softpneu::protocol::Sample;
use softpneu_output::plot::{self, BarGroup, Mark, Panel, Series};
use std::path::Path;
use std::time::Instant;

/// Table II's columns per segment (LM, then CELM), in the order of `CvRow::{lm, celm}`.
const TABLE2_COLUMNS: [&str; 8] = [
    "lm_train_mbar",
    "lm_train_sd_mbar",
    "lm_test_mbar",
    "lm_test_sd_mbar",
    "celm_train_mbar",
    "celm_train_sd_mbar",
    "celm_test_mbar",
    "celm_test_sd_mbar",
];

/// Table II as the paper gives it, per segment in the order of [`TABLE2_COLUMNS`], mbar.
const TABLE2_PAPER: [[f64; 8]; 3] = [
    [48.9, 0.8, 52.7, 4.8, 27.8, 1.7, 36.5, 7.6],
    [74.9, 3.1, 83.0, 13.9, 46.0, 2.9, 61.7, 11.0],
    [74.7, 0.6, 78.4, 5.2, 41.4, 1.6, 54.6, 5.3],
];

/// The BHA experiments, in sequence (each needs the one before): the collection, the model fits
/// and Table II, the convergence and the resting postures, the interaction; their tables,
/// traces, figures and checks.
pub(super) fn run(ctx: &Ctx<'_>) -> Outcome {
    let (opts, plan, bar) = (ctx.opts, ctx.plan, ctx.bar);
    let ov = &opts.bha;
    let seed = ctx.seed;
    let sink = bar.sink();
    let dir = &opts.out;
    let (mut sections, mut checks) = (Vec::new(), Vec::new());

    // Data collection (§V-A).
    let t0 = Instant::now();
    let cov = ov.with(plan.collect.iter().cloned());
    let samples = bx::collection(seed, &cov, &sink)?;
    bar.done(&format!("BHA data collection ({} samples)", samples.len()), t0);
    write_csv(&dir.join("bha_collection.csv"), &softpneu::protocol::samples_trace(&samples))?;
    let reference = softpneu::Model::new(ov.scenario("bha")?)?;
    sections.push(collection_section(&samples, &reference));

    // Table II.
    let t0 = Instant::now();
    let (cv, fitted) = rayon::join(
        || bx::table2(&samples, &reference),
        || rayon::join(|| bx::fit(&samples, &reference, ModelKind::Linear), || bx::fit(&samples, &reference, ModelKind::Celm)),
    );
    let cv = cv?;
    let (lm, celm) = (fitted.0?, fitted.1?);
    bar.done("BHA cross-validation (Table II) and model fits", t0);
    sections.push(table2_section(&cv, &samples, dir, &mut checks)?);

    // Fig. 5, and the resting errors (threshold T), in parallel.
    let t0 = Instant::now();
    let (conv, rest) = rayon::join(
        || bx::convergence(&plan.convergence, &lm, &celm, seed + 10, ov, &sink),
        || bx::resting_errors(&celm, plan.resting_postures, plan.resting_settle_s, seed + 20, ov, &sink),
    );
    let (conv, rest) = (conv?, rest?);
    bar.done("BHA convergence (Fig. 5) and resting postures (§VI-A)", t0);
    sections.push(convergence_section(&conv, plan, dir, &mut checks)?);
    sections.push(threshold_section(&rest, plan, dir)?);

    // Fig. 8: interaction, compliant (threshold T from the resting errors) and plain.
    let t0 = Instant::now();
    // From a posture held at 30 % of each chamber's range, and from the paper's relaxed,
    // deflated start (module docs of `interaction_section`).
    let ((comp, plain), comp0) = rayon::join(
        || {
            rayon::join(
                || bx::interaction(&celm, rest.threshold_mbar, INTERACTION_HOLD, seed + 30, ov, &sink),
                || bx::interaction(&celm, f64::INFINITY, INTERACTION_HOLD, seed + 30, ov, &sink),
            )
        },
        || bx::interaction(&celm, rest.threshold_mbar, 0.0, seed + 30, ov, &sink),
    );
    let runs = Interaction { comp: comp?, plain: plain?, comp_deflated: comp0? };
    bar.done("BHA interaction (Fig. 8)", t0);
    sections.push(interaction_section(&runs, dir, &mut checks)?);
    Ok((sections, checks))
}

/// §V-A and Table I: the lengths the collection covered.
fn collection_section(samples: &[Sample], reference: &softpneu::Model) -> Section {
    let segments = reference.chambers() / 3;
    let mut s = Section::new("bha", "collection", "BHA: data collection (§V-A, Table I)");
    let table1 = [(0.17, 0.32), (0.16, 0.33), (0.16, 0.32)];
    for seg in 0..segments {
        let ls: Vec<f64> = samples.iter().filter(|x| x.segment == seg).flat_map(|x| x.length_m).collect();
        let lo = ls.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = ls.iter().cloned().fold(0.0, f64::max);
        let p = table1.get(seg).copied();
        s.rows.push(row(
            &format!("segment{}_length_min_m", seg + 1),
            &format!("segment {} shortest chamber length", seg + 1),
            "m",
            p.map(|p| p.0),
            lo,
        ));
        s.rows.push(row(
            &format!("segment{}_length_max_m", seg + 1),
            &format!("segment {} longest chamber length", seg + 1),
            "m",
            p.map(|p| p.1),
            hi,
        ));
    }
    s.rows.push(row("samples", "equilibrium samples (all segments)", "", Some(1875.0), samples.len() as f64));
    s
}

/// Table II: the cross-validated errors, their CSV and the check that CELM beats LM.
fn table2_section(cv: &[bx::CvRow], samples: &[Sample], dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let mut s = Section::new("bha", "table2", "BHA: 5-fold cross-validated inverse-equilibrium errors, Eq. 6 (Table II)");
    let mut t2 =
        Trace { columns: std::iter::once("segment").chain(TABLE2_COLUMNS).map(String::from).collect(), rows: vec![], valves: None };
    for r in cv {
        let p = TABLE2_PAPER.get(r.segment - 1);
        let g = r.segment;
        let vals = [r.lm, r.celm].concat();
        for (k, name) in TABLE2_COLUMNS.iter().enumerate() {
            let what = format!(
                "segment {g}: {} {} error{}",
                if k < 4 { "LM" } else { "CELM" },
                if k % 4 < 2 { "train" } else { "test" },
                if k % 2 == 1 { " (std over folds)" } else { "" }
            );
            s.rows.push(row(&format!("segment{g}_{name}"), &what, "mbar", p.map(|p| p[k]), vals[k]));
        }
        let mut line = vec![g as f64];
        line.extend_from_slice(&vals);
        t2.rows.push(line);
    }
    s.note = format!("Folds: one per collection trial ({}).", samples.iter().map(|s| s.trial).max().map_or(0, |t| t + 1));
    write_csv(&dir.join("bha_table2.csv"), &t2)?;
    checks.push(Check {
        key: "celm_beats_lm_every_segment",
        claim: "BHA: the constrained ELM has a lower cross-validated test error than the linear model on every segment",
        holds: cv.iter().all(|r| r.celm[2] < r.lm[2]),
    });
    table2_figure(cv, dir)?;
    Ok(s)
}

/// Table II as bars: the test errors, softpneu beside the paper.
fn table2_figure(cv: &[bx::CvRow], dir: &Path) -> Result<()> {
    let cats: Vec<String> = cv.iter().map(|r| format!("segment {}", r.segment)).collect();
    let paper = |k: usize| -> Vec<f64> { cv.iter().map(|r| TABLE2_PAPER.get(r.segment - 1).map_or(f64::NAN, |p| p[k])).collect() };
    plot::bars(
        &dir.join("fig_bha_table2.png"),
        "cross-validated test error (Eq. 6) — Table II",
        "test error (mbar), mean ± 1 std over the folds",
        &cats,
        &[
            BarGroup {
                errors: Some(cv.iter().map(|r| r.lm[3]).collect()),
                label: "LM, softpneu".into(),
                values: cv.iter().map(|r| r.lm[2]).collect(),
            },
            BarGroup { errors: Some(paper(3)), label: "LM, paper".into(), values: paper(2) },
            BarGroup {
                errors: Some(cv.iter().map(|r| r.celm[3]).collect()),
                label: "CELM, softpneu".into(),
                values: cv.iter().map(|r| r.celm[2]).collect(),
            },
            BarGroup { errors: Some(paper(7)), label: "CELM, paper".into(), values: paper(6) },
        ],
        None,
    )?;
    Ok(())
}

/// §V-C: CELM converges faster than LM in 68.25 % of the sample postures over all tube sizes,
/// and in 82.22 % at ε = 0.35 cm (the paper gives Fig. 5 itself as a plot).
const PAPER_CELM_FASTER_PCT: f64 = 68.25;
const PAPER_CELM_FASTER_PCT_AT_0_35CM: f64 = 82.22;

/// Fig. 5: the convergence times per controller and tube, their CSVs and the check that the
/// feed-forward helps.
fn convergence_section(conv: &bx::ConvergenceResult, plan: &Plan, dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let c = &plan.convergence;
    let mut s = Section::new(
        "bha",
        "convergence",
        format!(
            "BHA: convergence time of the length controller, {} postures × {} runs, t_end {} s (Fig. 5)",
            c.postures, c.repetitions, c.t_end_s
        ),
    );
    for (e, eps) in conv.eps_m.iter().enumerate() {
        let cm = (eps * 1e5).round() / 1e3;
        for (k, name) in CONTROLLERS.iter().enumerate() {
            let label = ["PID alone", "LM + PID", "CELM + PID"][k];
            s.rows.push(row(
                &format!("{name}_mean_s_at_{}cm", fmt_key(cm)),
                &format!("{label}, ε = {cm} cm: mean time"),
                "s",
                None,
                conv.mean_s(k, e),
            ));
            s.rows.push(row(
                &format!("{name}_converged_at_{}cm", fmt_key(cm)),
                &format!("{label}, ε = {cm} cm: runs converged"),
                "",
                None,
                conv.converged[k][e] as f64,
            ));
        }
        let paper = if (cm - 0.35).abs() < 1e-9 { Some(PAPER_CELM_FASTER_PCT_AT_0_35CM) } else { None };
        s.rows.push(row(
            &format!("celm_faster_pct_at_{}cm", fmt_key(cm)),
            &format!("CELM faster than LM, ε = {cm} cm"),
            "% of runs",
            paper,
            conv.celm_faster_pct[e],
        ));
    }
    let overall = mean_std(&conv.celm_faster_pct).0;
    s.rows.push(row("celm_faster_pct", "CELM faster than LM, all tube sizes", "% of runs", Some(PAPER_CELM_FASTER_PCT), overall));
    s.arrays = vec![("eps_m".into(), conv.eps_m.clone())];
    for (k, name) in CONTROLLERS.iter().enumerate() {
        s.arrays.push((format!("{name}_mean_s"), (0..conv.eps_m.len()).map(|e| conv.mean_s(k, e)).collect()));
    }
    s.note = format!(
        "t_end is the paper's {} s. Runs that never settle count as t_end (censored: the mean is then a lower bound, and \
         the figure marks it); a run in which neither LM nor CELM settles is not one in which CELM was faster. The paper \
         gives Fig. 5 as a plot; its percentages are quoted.",
        c.t_end_s
    );
    let mut runs = Trace { columns: vec!["controller".into(), "eps_m".into(), "run".into(), "time_s".into()], rows: vec![], valves: None };
    for k in 0..3 {
        for (e, eps) in conv.eps_m.iter().enumerate() {
            for (r, t) in conv.times_s[k][e].iter().enumerate() {
                runs.rows.push(vec![k as f64, *eps, r as f64, *t]);
            }
        }
    }
    write_csv(&dir.join("bha_convergence_runs.csv"), &runs)?;
    write_csv(&dir.join("bha_convergence_trace.csv"), &conv.trace)?;
    let over_tubes = |k: usize| mean_std(&(0..conv.eps_m.len()).map(|e| conv.mean_s(k, e)).collect::<Vec<_>>()).0;
    let faster = over_tubes(1) < over_tubes(0) && over_tubes(2) < over_tubes(0);
    checks.push(Check {
        key: "ff_pid_faster_than_pid",
        claim: "BHA: feed-forward + PID (LM and CELM) converges faster than the PID alone (mean over the tube sizes)",
        holds: faster,
    });
    convergence_figure(conv, c.t_end_s, dir)?;
    Ok(s)
}

/// Fig. 5: mean convergence time against the tube size, and the first posture's error. A run
/// that never settles counts as t_end (censored): a mean over such runs is a lower bound, drawn
/// as a dot, the bands are cut at t_end, and the legend says how many runs settled.
fn convergence_figure(conv: &bx::ConvergenceResult, t_end_s: f64, dir: &Path) -> Result<()> {
    let eps_cm: Vec<f64> = conv.eps_m.iter().map(|e| e * 100.0).collect();
    let ct = &conv.trace;
    let tt = col(ct, "time_s");
    let runs = conv.times_s.first().and_then(|c| c.first()).map_or(0, Vec::len);
    let mut series = Vec::new();
    let settled: Vec<usize> = (0..3).map(|k| conv.converged[k].iter().sum()).collect();
    for (k, l) in ["PID alone", "LM + PID", "CELM + PID"].iter().enumerate() {
        let label = l.to_string();
        let (lo, hi): (Vec<f64>, Vec<f64>) = (0..eps_cm.len())
            .map(|e| {
                let (m, sd) = mean_std(&conv.times_s[k][e]);
                ((m - sd).max(0.0), (m + sd).min(t_end_s))
            })
            .unzip();
        series
            .push(Series::new(label, eps_cm.clone(), (0..eps_cm.len()).map(|e| conv.mean_s(k, e)).collect(), Mark::Line).with_band(lo, hi));
    }
    let (cx, cy): (Vec<f64>, Vec<f64>) = (0..3)
        .flat_map(|k| (0..eps_cm.len()).map(move |e| (k, e)))
        .filter(|&(k, e)| conv.converged[k][e] < runs)
        .map(|(k, e)| (eps_cm[e], conv.mean_s(k, e)))
        .unzip();
    series.push(Series::new("censored (mean ≥)", cx, cy, Mark::Points));
    series.push(Series::new(
        format!("t_end = {t_end_s} s"),
        vec![eps_cm.first().copied().unwrap_or(0.0), eps_cm.last().copied().unwrap_or(1.0)],
        vec![t_end_s; 2],
        Mark::Dashed,
    ));
    plot::lines(
        &dir.join("fig_bha_convergence.png"),
        &[
            Panel {
                y2_label: String::new(),
                title: format!(
                    "Fig. 5: convergence time against tube size; settled PID {}, LM {}, CELM {} of {}; CELM faster {:.0} % (paper {PAPER_CELM_FASTER_PCT} %)",
                    settled[0],
                    settled[1],
                    settled[2],
                    runs * eps_cm.len(),
                    mean_std(&conv.celm_faster_pct).0
                ),
                x_label: "tube size ε (cm)".into(),
                y_label: "time (s), mean ± 1 std of the runs".into(),
                series,
            },
            Panel {
                y2_label: String::new(),
                title: "largest chamber-length error, first posture".into(),
                x_label: "time (s)".into(),
                y_label: "error (m)".into(),
                series: vec![
                    Series::new("PID alone", tt.clone(), col(ct, "error_none_m"), Mark::Line),
                    Series::new("LM + PID", tt.clone(), col(ct, "error_lm_m"), Mark::Line),
                    Series::new("CELM + PID", tt.clone(), col(ct, "error_celm_m"), Mark::Line),
                    Series::new(
                        "ε = 0.35 cm",
                        vec![tt.first().copied().unwrap_or(0.0), tt.last().copied().unwrap_or(1.0)],
                        vec![0.0035; 2],
                        Mark::Dashed,
                    ),
                ],
            },
        ],
    )?;
    Ok(())
}

/// §VI-A: the resting errors and the threshold T derived from them.
fn threshold_section(rest: &bx::RestingResult, plan: &Plan, dir: &Path) -> Result<Section> {
    let mut s = Section::new(
        "bha",
        "threshold",
        format!("BHA: resting model error of {} postures and the threshold T (§VI-A)", plan.resting_postures),
    );
    let [mean, sd, min, max] = rest.stats;
    s.rows.push(row("resting_error_mean_mbar", "resting error |p − p̂(l)| (Eq. 6 term), mean", "mbar", Some(44.4), mean));
    s.rows.push(row("resting_error_sd_mbar", "resting error, standard deviation", "mbar", Some(8.9), sd));
    s.rows.push(row("resting_error_min_mbar", "resting error, minimum", "mbar", Some(29.1), min));
    s.rows.push(row("resting_error_max_mbar", "resting error, maximum", "mbar", Some(58.7), max));
    s.rows.push(row("threshold_mbar", "threshold T = mean + 2σ", "mbar", Some(60.0), rest.threshold_mbar));
    s.arrays = vec![("resting_errors_mbar".into(), rest.errors_mbar.clone())];
    s.note = "Per posture: the largest segment's error (what the compliant mode compares with T), CELM + PID, \
              averaged over the last 2 s of the hold."
        .into();
    write_csv(
        &dir.join("bha_resting_errors.csv"),
        &Trace {
            columns: vec!["posture".into(), "error_mbar".into()],
            rows: rest.errors_mbar.iter().enumerate().map(|(k, e)| vec![k as f64, *e]).collect(),
            valves: None,
        },
    )?;
    resting_figure(rest, dir)?;
    Ok(s)
}

/// §VI-A: the resting error per posture against T.
fn resting_figure(rest: &bx::RestingResult, dir: &Path) -> Result<()> {
    let idx: Vec<f64> = (0..rest.errors_mbar.len()).map(|k| (k + 1) as f64).collect();
    let ends = vec![1.0, idx.len().max(1) as f64];
    plot::lines(
        &dir.join("fig_bha_resting_errors.png"),
        &[Panel {
            y2_label: String::new(),
            title: "resting model error per posture and the threshold T".into(),
            x_label: "posture".into(),
            y_label: "error (mbar)".into(),
            series: vec![
                Series::new("resting error", idx, rest.errors_mbar.clone(), Mark::Points),
                Series::new(
                    format!("T = {:.1} mbar (mean + 2σ)", rest.threshold_mbar),
                    ends.clone(),
                    vec![rest.threshold_mbar; 2],
                    Mark::Dashed,
                ),
                Series::new("paper's T = 60 mbar", ends, vec![60.0; 2], Mark::Dashed),
            ],
        }],
    )?;
    Ok(())
}

/// The held posture of the interaction experiment, a fraction of each chamber's pressure range.
const INTERACTION_HOLD: f64 = 0.3;

/// The interaction runs: compliant and plain from the held posture, and the compliant mode from
/// the paper's relaxed, deflated start (where it never adapts, it is the plain controller).
struct Interaction {
    comp: bx::InteractionRun,
    plain: bx::InteractionRun,
    comp_deflated: bx::InteractionRun,
}

/// Fig. 8: what each push did in the compliant and the plain run, from the held posture (the
/// check) and from the paper's deflated start (reported beside it), their traces and the check
/// that the compliant mode yields and holds.
fn interaction_section(runs: &Interaction, dir: &Path, checks: &mut Vec<Check>) -> Result<Section> {
    let mut s =
        Section::new("bha", "interaction", "BHA: a hand moves the tip twice, active compliant mode vs plain length control (Fig. 8)");
    let (comp, plain) = (&runs.comp, &runs.plain);
    for (tag, start, run) in
        [("compliant", "", comp), ("plain", "", plain), ("deflated_compliant", ", deflated start", &runs.comp_deflated)]
    {
        let name = tag.trim_start_matches("deflated_");
        for (k, p) in run.pushes.iter().enumerate() {
            let j = k + 1;
            s.rows.push(row(&format!("{tag}_push{j}_moved_cm"), &format!("{name}{start}: move {j} moved the tip"), "cm", None, p.moved_cm));
            s.rows.push(row(
                &format!("{tag}_push{j}_kept_pct"),
                &format!("{name}{start}: move {j}'s displacement kept until the next move/end"),
                "%",
                None,
                p.kept_pct,
            ));
            s.rows.push(row(
                &format!("{tag}_push{j}_drift_after_mm"),
                &format!("{name}{start}: drift from 3 s after move {j} on"),
                "mm",
                None,
                p.drift_after_mm,
            ));
        }
        s.rows.push(row(
            &format!("{tag}_adapting_s"),
            &format!("{name}{start}: time with the set-point adapting"),
            "s",
            None,
            run.adapting_s,
        ));
        s.rows.push(row(
            &format!("{tag}_max_error_mbar"),
            &format!("{name}{start}: largest model error seen (T = {:.1} mbar)", comp.threshold_mbar),
            "mbar",
            None,
            run.max_error_mbar,
        ));
    }
    s.note = format!(
        "The arm starts at rest, settled, and is held from t = 0; the hand grips the tip at ≈ 11 s and ≈ 45 s as in Fig. 8. \
         The check is on the start held at {:.0} % of each chamber's range. From the paper's relaxed, deflated start the \
         largest error the compliant mode sees is {:.1} mbar against T = {:.1} mbar{}. The paper shows Fig. 8 as a plot.",
        100.0 * INTERACTION_HOLD,
        runs.comp_deflated.max_error_mbar,
        comp.threshold_mbar,
        if runs.comp_deflated.adapting_s == 0.0 {
            ": the twin's T, from its wider resting errors, is above what the hand's moves cause there, so the compliant \
             mode never adapts and is the plain controller"
        } else {
            ""
        }
    );
    write_csv(&dir.join("bha_interaction_compliant.csv"), &comp.trace)?;
    write_csv(&dir.join("bha_interaction_plain.csv"), &plain.trace)?;
    write_csv(&dir.join("bha_interaction_deflated_compliant.csv"), &runs.comp_deflated.trace)?;
    // The hand carries the tip under both controllers (the BHA is soft; the hand follows its
    // path). Holds: in the compliant mode at least 75 % of the displacement is still there at
    // the next move (or the end); the plain controller pulls the arm back (under 50 % kept).
    let holds = !comp.pushes.is_empty()
        && comp.pushes.len() == plain.pushes.len()
        && comp.pushes.iter().zip(&plain.pushes).all(|(c, p)| c.kept_pct >= 75.0 && p.kept_pct < 50.0);
    checks.push(Check {
        key: "compliant_mode_holds_pushed_posture",
        claim: "BHA: after a hand moves the tip, the compliant mode holds the posture it left (≥ 75 % of the displacement kept) while the plain controller pulls the arm back (< 50 % kept), from a posture held at 30 % of the chambers' range",
        holds,
    });
    interaction_figure(runs, dir)?;
    Ok(s)
}

/// Fig. 8: the tip's displacement as the hand moves it (the hand's force on its own axis), and the
/// model error at every control period against T; the periods in which the compliant mode
/// moved its set-point are dots on its curves. A third panel: the same from the deflated start.
fn interaction_figure(runs: &Interaction, dir: &Path) -> Result<()> {
    let disp = |tr: &Trace| -> Vec<f64> {
        let (x, y, z) = (col(tr, "tip_x_m"), col(tr, "tip_y_m"), col(tr, "tip_z_m"));
        (0..x.len()).map(|k| 100.0 * ((x[k] - x[0]).powi(2) + (y[k] - y[0]).powi(2) + (z[k] - z[0]).powi(2)).sqrt()).collect()
    };
    // The periods that adapted, as dots on `ys`.
    let adapted = |tr: &Trace, ys: &[f64], label: &str| -> Series {
        let (t, a) = (col(tr, "time_s"), col(tr, "adapting"));
        let (xs, ys): (Vec<f64>, Vec<f64>) = (0..t.len()).filter(|&k| a[k] > 0.5).map(|k| (t[k], ys[k])).unzip();
        Series::new(label, xs, ys, Mark::Points)
    };
    let (comp, plain, defl) = (&runs.comp.trace, &runs.plain.trace, &runs.comp_deflated.trace);
    let ti = col(comp, "time_s");
    let (d_comp, e_comp) = (disp(comp), col(comp, "model_error_mbar"));
    let (td, e_defl) = (col(defl, "time_s"), col(defl, "model_error_mbar"));
    let count = |tr: &Trace| col(tr, "adapting").iter().filter(|a| **a > 0.5).count();
    let label = format!("adapts (error > T): {}", count(comp));
    let label_defl = format!("adapts, deflated: {}", count(defl));
    plot::lines(
        &dir.join("fig_bha_interaction.png"),
        &[
            Panel {
                title: format!(
                    "a hand moves the tip twice (Fig. 8): displacement from the posture held at {:.0} %",
                    100.0 * INTERACTION_HOLD
                ),
                x_label: "time (s)".into(),
                y_label: "displacement (cm)".into(),
                y2_label: "hand force (N)".into(),
                series: vec![
                    Series::new("compliant mode", ti.clone(), d_comp.clone(), Mark::Line),
                    Series::new("plain length control", col(plain, "time_s"), disp(plain), Mark::Line),
                    adapted(comp, &d_comp, &label),
                    Series::new("hand force (right axis)", ti.clone(), col(comp, "push_force_n"), Mark::Dashed).on_right(),
                ],
            },
            Panel {
                title: "model error ‖p − p̂(l)‖ of the compliant run and T".into(),
                x_label: "time (s)".into(),
                y_label: "error (mbar)".into(),
                y2_label: String::new(),
                series: vec![
                    Series::new("largest segment error", ti.clone(), e_comp.clone(), Mark::Line),
                    Series::new("threshold T", ti.clone(), col(comp, "threshold_mbar"), Mark::Dashed),
                    adapted(comp, &e_comp, &label),
                ],
            },
            Panel {
                title: match col(defl, "adapting").iter().filter(|a| **a > 0.5).count() {
                    0 => format!(
                        "the paper's deflated start: the error stays under T (at most {:.0} mbar)",
                        runs.comp_deflated.max_error_mbar
                    ),
                    k => format!("the paper's deflated start: the set-point adapts in {k} periods"),
                },
                x_label: "time (s)".into(),
                y_label: "error (mbar)".into(),
                y2_label: "displacement (cm)".into(),
                series: vec![
                    Series::new("largest segment error", td.clone(), e_defl.clone(), Mark::Line),
                    Series::new("threshold T", td.clone(), col(defl, "threshold_mbar"), Mark::Dashed),
                    adapted(defl, &e_defl, &label_defl),
                    Series::new("displacement (right axis)", td, disp(defl), Mark::Line).on_right(),
                ],
            },
        ],
    )?;
    Ok(())
}
