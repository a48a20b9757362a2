//! The BHA paper's experiments: the data collection (§V-A), the cross-validation of Table II,
//! the convergence time of the length controller with and without a learned feed-forward model
//! (Fig. 5), the compliance threshold T from 25 resting postures (§VI-A) and the interaction
//! with the active compliant mode (Fig. 8).

use super::{builtin, mean_std, report, report_rest, Rig, Trace};
use crate::envs::Env;
use crate::error::ArgumentError;
use crate::error::{Error, Progress, Result};
use crate::paper_models::bha::{convergence_time, cross_validate, Celm, Compliant, LinearModel};
use crate::physics::pneumatics::MAX_CHAMBERS;
use crate::protocol::{collect, Sample};
use crate::sim::{step, Action, Model};
use crate::task::{Info, ResetOptions};
use rayon::prelude::*;
use std::sync::Arc;

// The controller, its gains and the model fits are the policy layer's, shared with the
// evaluation baselines; re-exported here where the experiments' callers know them.
pub use crate::paper_models::bha::{PID_KI, PID_KP};
pub use crate::policy::bha::{
    celm_params, fit, length_controller, resting_errors, segment_data, segment_errors, ModelKind, Models, RestingResult,
};
use crate::policy::bha::{copy_f64, lengths_of};

/// Runs the collection protocol of the built-in `bha_collect` scenario (on `rig`, e.g. with
/// `collect.trials=2`) from a reset with `seed`; an `Err` from `progress` stops it.
pub fn collection(seed: u64, rig: &Rig, progress: Progress) -> Result<Vec<Sample>> {
    let m = Arc::new(builtin("bha_collect", rig)?);
    collect(m, seed, progress)
}

/// One row of Table II: Eq. 6 errors over the folds (one per trial), mean and std, mbar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CvRow {
    /// Segment, 1-based as in the paper.
    pub segment: usize,
    /// Linear model: train mean, train std, test mean, test std.
    pub lm: [f64; 4],
    /// Constrained ELM: train mean, train std, test mean, test std.
    pub celm: [f64; 4],
}

/// Table II: each segment's models cross-validated by trial (segments, models and folds in
/// parallel; the result does not depend on the thread count).
pub fn table2(samples: &[Sample], model: &Model) -> Result<Vec<CvRow>> {
    let segments = model.chambers() / 3;
    (0..segments)
        .into_par_iter()
        .map(|seg| {
            let data = segment_data(samples, seg);
            let p = celm_params(model, seg);
            let (lm, celm) = rayon::join(|| cross_validate(&data, LinearModel::fit), || cross_validate(&data, |s| Celm::fit(s, &p)));
            let ((a, b, c, d), (e, f, g, h)) = (lm?, celm?);
            Ok(CvRow { segment: seg + 1, lm: [a, b, c, d], celm: [e, f, g, h] })
        })
        .collect()
}

/// The Fig. 5 protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceSpec {
    /// Random reachable target postures (the BHA Reach task's draws).
    pub postures: usize,
    /// Runs per posture (each with its own sensor noise and start).
    pub repetitions: usize,
    /// Length of each run, s (t_end of Fig. 4; runs that never settle count as t_end).
    pub t_end_s: f64,
    /// Tube sizes ε, m.
    pub eps_m: Vec<f64>,
}

impl Default for ConvergenceSpec {
    /// Five postures, ten repetitions and 10 s runs (the paper's t_end, §V-C), ε = 0.35 … 2 cm.
    fn default() -> Self {
        Self { postures: 5, repetitions: 10, t_end_s: 10.0, eps_m: vec![0.0035, 0.005, 0.0075, 0.01, 0.015, 0.02] }
    }
}

/// The controllers of Fig. 5, in order: no model (PID alone), linear model, CELM.
pub const CONTROLLERS: [&str; 3] = ["none", "lm", "celm"];

/// The result of the Fig. 5 protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceResult {
    /// Tube sizes, m.
    pub eps_m: Vec<f64>,
    /// `times_s[c][e][r]`: convergence time of controller `c` (see [`CONTROLLERS`]) into tube
    /// `e` on run `r` (runs ordered by posture, then repetition), t_end where it never settled.
    pub times_s: Vec<Vec<Vec<f64>>>,
    /// `converged[c][e]`: the runs that settled before t_end.
    pub converged: Vec<Vec<usize>>,
    /// Per tube: the share of runs in which CELM + PID converged strictly faster than LM + PID, %.
    pub celm_faster_pct: Vec<f64>,
    /// The first run of each controller every 0.1 s: time and the largest chamber-length error.
    pub trace: Trace,
}

impl ConvergenceResult {
    /// Mean convergence time of controller `c` into tube `e`, s.
    pub fn mean_s(&self, c: usize, e: usize) -> f64 {
        mean_std(&self.times_s[c][e]).0
    }
}

/// Fig. 5: each controller drives the arm from its reset posture to random reachable target
/// lengths (built-in `bha_reach` on `rig`); convergence is measured on the true lengths.
/// `lm` and `celm` are the fitted models. Runs go in parallel; the result does not depend on
/// the thread count.
pub fn convergence(
    spec: &ConvergenceSpec,
    lm: &Models,
    celm: &Models,
    seed: u64,
    rig: &Rig,
    progress: Progress,
) -> Result<ConvergenceResult> {
    // The controllers read the observation in physical units.
    let rig = rig.with([format!("task.episode_s = {}", spec.t_end_s), "task.observation = \"raw\"".into()]);
    let model = Arc::new(builtin("bha_reach", &rig)?);
    let n = model.chambers();
    let dt = model.control_period_s();
    let steps = (spec.t_end_s / dt).round() as usize;
    // Postures: the Reach task's draws for seeds seed, seed + 1, …
    let mut env = Env::new(model.clone(), 0)?;
    let targets: Vec<Vec<f64>> =
        (0..spec.postures).map(|p| Ok(env.reset(Some(seed + p as u64))?.1.target_chamber_length_m[..n].to_vec())).collect::<Result<_>>()?;
    let runs: Vec<(usize, usize, usize)> =
        (0..3).flat_map(|c| (0..spec.postures).flat_map(move |p| (0..spec.repetitions).map(move |r| (c, p, r)))).collect();
    let outcomes: Vec<(Vec<f64>, Vec<f64>)> = runs
        .par_iter()
        .map(|&(c, p, r)| {
            let models = match c {
                0 => Vec::new(),
                1 => lm.clone(),
                _ => celm.clone(),
            };
            let mut env = Env::new(model.clone(), 0)?;
            let options = ResetOptions { target_lengths: Some(targets[p].clone()), ..ResetOptions::default() };
            let mut obs = vec![0.0f32; env.observation_space().len()];
            let mut info = Info::default();
            env.reset_with(Some(seed ^ (0x5EED_0000 + 1000 * p as u64 + r as u64)), &options, &mut obs, &mut info)?;
            let mut ctl = length_controller(models, &model, &targets[p]);
            let layout = env.layout();
            let (mut times, mut lengths, mut worst) = (Vec::with_capacity(steps), Vec::with_capacity(steps), Vec::new());
            let mut sp = vec![0.0; n];
            let mut meas = vec![0.0; n];
            for k in 1..=steps {
                copy_f64(&mut meas, lengths_of(&layout, &obs)?);
                ctl.act(&meas, dt, &mut sp);
                env.step_into(&sp, &mut obs, &mut info)?;
                times.push(info.time_s);
                let l = info.chamber_length_m[..n].to_vec();
                if k % 10 == 0 && p == 0 && r == 0 {
                    worst.push(l.iter().zip(&targets[p]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
                }
                lengths.push(l);
                report(k, progress)?;
            }
            report_rest(steps, progress)?;
            let t: Vec<f64> =
                spec.eps_m.iter().map(|&e| convergence_time(&times, &lengths, &targets[p], e).unwrap_or(f64::INFINITY)).collect();
            Ok((t, worst))
        })
        .collect::<Result<_>>()?;
    let per = spec.postures * spec.repetitions;
    let mut times_s = vec![vec![Vec::with_capacity(per); spec.eps_m.len()]; 3];
    let mut converged = vec![vec![0; spec.eps_m.len()]; 3];
    for (&(c, _, _), (t, _)) in runs.iter().zip(&outcomes) {
        for (e, &te) in t.iter().enumerate() {
            converged[c][e] += te.is_finite() as usize;
            times_s[c][e].push(te.min(spec.t_end_s));
        }
    }
    let celm_faster_pct = (0..spec.eps_m.len())
        .map(|e| 100.0 * (0..per).filter(|&r| times_s[2][e][r] < times_s[1][e][r]).count() as f64 / per.max(1) as f64)
        .collect();
    let mut trace = Trace {
        columns: vec!["time_s".into(), "error_none_m".into(), "error_lm_m".into(), "error_celm_m".into()],
        rows: Vec::new(),
        valves: None,
    };
    let firsts: Vec<&Vec<f64>> = (0..3).map(|c| &outcomes[c * per].1).collect();
    for k in 0..firsts[0].len() {
        trace.rows.push(vec![(k + 1) as f64 * 10.0 * dt, firsts[0][k], firsts[1][k], firsts[2][k]]);
    }
    Ok(ConvergenceResult { eps_m: spec.eps_m.clone(), times_s, converged, celm_faster_pct, trace })
}

/// What one of the hand's moves did to the tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushOutcome {
    /// The move's grip and let-go times (the end of its release), s.
    pub t_s: [f64; 2],
    /// How far the move carried the tip (grip → let go), cm.
    pub moved_cm: f64,
    /// The share of that displacement still there when the next push starts (or the run
    /// ends), projected on the push's displacement, %: 100 holds the new posture, 0 returns.
    pub kept_pct: f64,
    /// How far the tip moved from 3 s after the push to the next push (or the end), mm.
    pub drift_after_mm: f64,
}

/// One interaction run.
#[derive(Debug, Clone, PartialEq)]
pub struct InteractionRun {
    /// The threshold used, mbar (∞: the plain length controller).
    pub threshold_mbar: f64,
    /// One per move of the hand, in order.
    pub pushes: Vec<PushOutcome>,
    /// Time during which some segment's error exceeded T (the set-point adapted), s.
    pub adapting_s: f64,
    /// The largest segment error the controller saw over the run, mbar.
    pub max_error_mbar: f64,
    /// Every control period, before the controller acts: time, tip position, push force, the
    /// largest segment error (what the compliant mode compares with T), the threshold, and
    /// whether the set-point adapted (1) or not (0).
    pub trace: Trace,
}

/// Fig. 8: the built-in `bha_compliant` scenario (a hand moves the tip twice) on `rig`.
/// The arm starts at rest, settled in its equilibrium under `hold_fraction` of each chamber's
/// pressure range (0: relaxed and deflated, as in the paper; [`crate::Model::reset_held`]), and
/// the CELM length controller holds that posture from t = 0, in the active compliant mode with
/// threshold `threshold_mbar` (∞ for the plain controller).
pub fn interaction(
    models: &Models,
    threshold_mbar: f64,
    hold_fraction: f64,
    seed: u64,
    rig: &Rig,
    progress: Progress,
) -> Result<InteractionRun> {
    let model = builtin("bha_compliant", rig)?;
    let n = model.chambers();
    let dt = model.control_period_s();
    let steps = (model.scenario.params.task.episode_s / dt).round() as usize;
    if !(0.0..=1.0).contains(&hold_fraction) {
        return Err(Error::Argument(ArgumentError::Invalid {
            function: "experiments::bha::interaction".into(),
            argument: "hold_fraction".into(),
            reason: format!("the hold fraction {hold_fraction} must be within 0..=1"),
        }));
    }
    let mut sp: Vec<f64> = (0..n).map(|i| hold_fraction * model.scenario.params.setpoint_range_of(i).1).collect();
    let mut st = model.reset_held(seed, 0, &sp)?;
    let mut out = model.observe(&st);
    let arm =
        out.arm.ok_or_else(|| Error::Argument(ArgumentError::invalid("experiments::bha::interaction", "scenario", "needs an arm")))?;
    let mut ctl = Compliant { control: length_controller(models.clone(), &model, &arm.cable_meas_m[..n]), threshold_mbar };
    // Bumpless: the controller takes over the open-loop setpoints rather than jumping to its own.
    ctl.control.take_over(&sp);
    let columns = ["time_s", "tip_x_m", "tip_y_m", "tip_z_m", "push_force_n", "model_error_mbar", "threshold_mbar", "adapting"];
    let mut trace = Trace { columns: columns.iter().map(|c| c.to_string()).collect(), rows: Vec::new(), valves: None };
    let mut seg = [0.0; MAX_CHAMBERS / 3];
    let mut adapting = 0usize;
    let mut max_error = 0.0f64;
    let mut samples: Vec<(f64, [f64; 3], f64)> = Vec::with_capacity(steps);
    let norm = |f: [f64; 3]| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    for k in 1..=steps {
        let a = out.arm.expect("arm checked");
        // The row shows what the controller saw and decided this period (every period: the
        // error crosses T for a few periods at a time, which a sparser trace would drop).
        segment_errors(models, &a.cable_meas_m[..n], &out.pressure_meas_kpa[..n], &mut seg);
        let worst = seg[..n / 3].iter().cloned().fold(0.0, f64::max);
        max_error = max_error.max(worst);
        let adapted = ctl.act(&a.cable_meas_m[..n], &out.pressure_meas_kpa[..n], dt, &mut sp);
        adapting += adapted as usize;
        trace.rows.push(vec![
            out.time_s,
            a.tip_m[0],
            a.tip_m[1],
            a.tip_m[2],
            norm(a.push_force_n),
            worst,
            threshold_mbar,
            adapted as u8 as f64,
        ]);
        out = step(&model, &mut st, &Action::Pressure(&sp))?;
        let a = out.arm.expect("arm checked");
        samples.push((out.time_s, a.tip_m, norm(a.push_force_n)));
        report(k, progress)?;
    }
    report_rest(steps, progress)?;
    Ok(InteractionRun {
        threshold_mbar,
        pushes: move_outcomes(&samples, &hand_moves(&model, &st)),
        adapting_s: adapting as f64 * dt,
        max_error_mbar: max_error,
        trace,
    })
}

/// The (grip, let go) times, s, of the hand's moves in the episode of `state` (its draws of the
/// moves' times); none without a hand.
pub fn hand_moves(model: &Model, state: &crate::sim::State) -> Vec<(f64, f64)> {
    match &model.plant_of(state).body {
        crate::sim::Body::Arm(ap) => ap.arm.hand.moves.iter().map(|m| (m.t0, m.end_s())).collect(),
        crate::sim::Body::Bench(_) => Vec::new(),
    }
}

/// Measures what each of the hand's moves did (Fig. 8) in a run's (time, tip position, push
/// force) samples, one per control period after each step; `moves` are the moves' (grip, let go)
/// times, s ([`hand_moves`]). A move that lets go after the last sample is left out.
pub fn move_outcomes(samples: &[(f64, [f64; 3], f64)], moves: &[(f64, f64)]) -> Vec<PushOutcome> {
    if samples.is_empty() {
        return Vec::new();
    }
    let at = |t: f64| samples.iter().position(|x| x.0 >= t).unwrap_or(samples.len() - 1);
    // A move the run ended before its let-go is not measured: what it kept is not yet known.
    let end = samples[samples.len() - 1].0;
    let intervals: Vec<(usize, usize)> =
        moves.iter().filter(|m| m.1 <= end + 1e-9).map(|&(t0, t1)| (at(t0), at(t1))).filter(|(s, e)| s < e).collect();
    let dist = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    intervals
        .iter()
        .enumerate()
        .map(|(j, &(s, e))| {
            let before = samples[s.saturating_sub(1)].1;
            let end = samples[e].1;
            let next = intervals.get(j + 1).map_or(samples.len() - 1, |n| n.0.saturating_sub(1));
            let later = samples[next].1;
            let d = [end[0] - before[0], end[1] - before[1], end[2] - before[2]];
            let d2 = d.iter().map(|x| x * x).sum::<f64>();
            let kept = (0..3).map(|i| (later[i] - before[i]) * d[i]).sum::<f64>() / d2.max(1e-30);
            let t_after = samples[e].0 + 3.0;
            let settled = samples[e..=next.max(e)].iter().find(|x| x.0 >= t_after).map_or(later, |x| x.1);
            PushOutcome {
                t_s: [samples[s].0, samples[e].0],
                moved_cm: d2.sqrt() * 100.0,
                kept_pct: 100.0 * kept,
                drift_after_mm: dist(settled, later) * 1e3,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_outcomes_measure_kept_displacement() {
        // A push from 1 s to 2 s moves the tip 10 cm in x; half of it stays.
        let samples: Vec<(f64, [f64; 3], f64)> = (0..500)
            .map(|k| {
                let t = k as f64 * 0.01;
                let x = if t < 1.0 {
                    0.0
                } else if t < 2.0 {
                    0.1 * (t - 1.0)
                } else {
                    0.05 + 0.05 * (-(t - 2.0) * 10.0).exp()
                };
                (t, [x, 0.0, 0.0], if (1.0..2.0).contains(&t) { 1.0 } else { 0.0 })
            })
            .collect();
        let p = move_outcomes(&samples, &[(1.0, 2.0)]);
        assert_eq!(p.len(), 1);
        assert!((p[0].moved_cm - 10.0).abs() < 0.2, "{p:?}");
        assert!((p[0].kept_pct - 50.0).abs() < 2.0, "{p:?}");
        assert!(p[0].drift_after_mm < 1.0, "{p:?}");
    }
}
