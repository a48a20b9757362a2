//! The BHA baselines as policies: the feed-forward + low-gain PID length controller of Fig. 2
//! (with no model: the PID alone) and its active compliant mode (Fig. 6), built once here for
//! the evaluation and the experiments, and the inverse equilibrium models they use.

use super::Policy;
use crate::envs::Env;
use crate::error::{ArgumentError, Error, Progress, Result};
use crate::paper_models::bha::{
    equilibrium_error, threshold_from_resting_errors, Celm, CelmParams, Compliant, FeedForwardPid, InverseModel, LinearModel,
    Sample as Equilibrium,
};
use crate::paper_models::mean_std;
use crate::physics::pneumatics::MAX_CHAMBERS;
use crate::protocol::{report, report_rest, Sample};
use crate::scenario::{parse_overrides, Rig, Scenario};
use crate::sim::Model;
use crate::task::{Info, ResetOptions};
use crate::task::{ObsFamily, ObsLayout};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// One inverse equilibrium model per segment, shareable across threads.
pub type Models = Vec<Arc<dyn InverseModel + Send + Sync>>;

/// Which inverse equilibrium model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// Eq. 5.
    Linear,
    /// Eq. 3–4.
    Celm,
}

/// The paper's compliance threshold T (§VI-A: mean + 2σ of its 25 resting errors), mbar: its
/// rig's. The `compliant-celm` baseline identifies its own on the twin by the same procedure
/// ([`twin_threshold_mbar`]), as do the experiments.
pub const PAPER_THRESHOLD_MBAR: f64 = 60.0;

/// The samples of segment `seg` as the models take them (measured lengths, commanded pressures).
pub fn segment_data(samples: &[Sample], seg: usize) -> Vec<Equilibrium> {
    samples
        .iter()
        .filter(|s| s.segment == seg)
        .map(|s| Equilibrium { trial: s.trial, length_m: s.length_m, pressure_mbar: s.pressure_mbar })
        .collect()
}

/// CELM hyper-parameters for segment `seg` of `model`: the defaults with the segment's
/// setpoint range as pressure bounds (kPa → mbar; the lower end at no less than 0 mbar, the
/// exhaust to atmosphere, since the collection commands no vacuum).
pub fn celm_params(model: &Model, seg: usize) -> CelmParams {
    let (lo, hi) = model.scenario.params.setpoint_range_of(3 * seg);
    CelmParams::with_bounds(lo.max(0.0) * 10.0, hi * 10.0)
}

/// Fits the `kind` model of segment `seg` on `samples` (bounds from `model`, see [`celm_params`]).
pub fn fit_segment(samples: &[Sample], model: &Model, seg: usize, kind: ModelKind) -> Result<Arc<dyn InverseModel + Send + Sync>> {
    let data = segment_data(samples, seg);
    Ok(match kind {
        ModelKind::Linear => Arc::new(LinearModel::fit(&data)?),
        ModelKind::Celm => Arc::new(Celm::fit(&data, &celm_params(model, seg))?),
    })
}

/// Fits one model per segment on all samples (segments in parallel).
pub fn fit(samples: &[Sample], model: &Model, kind: ModelKind) -> Result<Models> {
    (0..model.chambers() / 3).into_par_iter().map(|seg| fit_segment(samples, model, seg, kind)).collect()
}

/// Fig. 2: the length controller for `model`, feed-forward from `models` (none: the PID alone)
/// plus the low-gain PID ([`crate::paper_models::bha::PID_KP`], `PID_KI`), each chamber clipped to
/// its setpoint range, holding `target` (m per chamber).
pub fn length_controller(models: Models, model: &Model, target: &[f64]) -> FeedForwardPid {
    let n = model.chambers();
    let range_kpa = (0..n).map(|i| model.scenario.params.setpoint_range_of(i)).collect();
    FeedForwardPid::new(models, range_kpa, target[..n].to_vec())
}

/// How the evaluation baselines' inverse equilibrium models are fitted: the paper's protocol
/// (`protocol::collect`) on the built-in `bha_collect` rig, shrunk to this grid (points per
/// axis), number of trials and wait per point (s), run once per process with seed 0 and cached.
pub const BHA_FIT: (usize, usize, f64) = (4, 2, 20.0);

/// The fitted inverse equilibrium models of the three BHA segments for the evaluation
/// baselines, from the collection of [`BHA_FIT`] with seed 0, fitted once per process.
pub fn bha_models(kind: ModelKind) -> Result<Models> {
    static CACHE: OnceLock<Mutex<HashMap<ModelKind, Models>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    // The lock is held while fitting so that concurrent callers fit once; a poisoned lock only
    // means another fit panicked, and the map is still valid.
    let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(m) = map.get(&kind) {
        return Ok(m.clone());
    }
    let (points, trials, wait) = BHA_FIT;
    let ov = parse_overrides(&[
        format!("collect.points_per_axis={points}"),
        format!("collect.trials={trials}"),
        format!("collect.wait_s={wait}"),
    ])?;
    let model = Arc::new(Model::new(Scenario::builtin("bha_collect", &ov)?)?);
    // One collection serves both model kinds.
    static SAMPLES: OnceLock<Vec<Sample>> = OnceLock::new();
    let samples = match SAMPLES.get() {
        Some(s) => s,
        None => {
            let s = crate::protocol::collect(model.clone(), 0, &crate::error::no_progress)?;
            SAMPLES.get_or_init(|| s)
        }
    };
    // Segment by segment on this thread: the lock is held, and a rayon worker waiting on a
    // parallel fit could pick up another caller's task that blocks on the same lock.
    let out = (0..model.chambers() / 3).map(|seg| fit_segment(samples, &model, seg, kind)).collect::<Result<Models>>()?;
    map.insert(kind, out.clone());
    Ok(out)
}

enum Controller {
    Plain(FeedForwardPid),
    Compliant(Compliant),
}

/// `pid`, `ff+pid-lm`, `ff+pid-celm` and `compliant-celm`: the length controller on the
/// observed chamber lengths, its set-point the episode's target as observed at reset.
pub struct BhaPolicy {
    controller: Controller,
    layout: ObsLayout,
    dt: f64,
    lengths: Vec<f64>,
    pressures: Vec<f64>,
    /// The task's tube ε, m: the compliant mode starts holding once every measured chamber
    /// length has been within it of the target.
    tube_m: f64,
    /// Whether the arm has reached its target this episode (the compliant mode is on).
    holding: bool,
}

impl BhaPolicy {
    fn new(controller: impl FnOnce(FeedForwardPid) -> Controller, models: Models, model: &Model) -> Result<Self> {
        let layout = ObsLayout::of(model);
        if layout.family != ObsFamily::Bha {
            return Err(Error::Argument(ArgumentError::invalid("BhaPolicy::new", "model", "needs the BHA observations (chamber lengths)")));
        }
        let n = model.chambers();
        let control = length_controller(models, model, &vec![0.0; n]);
        Ok(Self {
            controller: controller(control),
            layout,
            dt: model.control_period_s(),
            lengths: vec![0.0; n],
            pressures: vec![0.0; n],
            tube_m: model.scenario.params.task.tube_m,
            holding: false,
        })
    }

    /// The length controller with `models` (empty: the PID alone).
    pub fn plain(models: Models, model: &Model) -> Result<Self> {
        Self::new(Controller::Plain, models, model)
    }

    /// The active compliant mode with threshold `threshold_mbar` over the controller with
    /// `models` (one per segment). The mode holds a posture, as in the paper's experiments
    /// (Fig. 8: the arm at rest in its posture when the hand takes it): it switches on once the
    /// measured lengths have first come within the task's tube ε of the target, and until then
    /// the plain controller reaches for it (a reach's own transient errors exceed T and would
    /// otherwise be taken for a push).
    pub fn compliant(models: Models, model: &Model, threshold_mbar: f64) -> Result<Self> {
        Self::new(|control| Controller::Compliant(Compliant { control, threshold_mbar }), models, model)
    }
}

impl Policy for BhaPolicy {
    fn reset(&mut self, obs: &[f32]) {
        // The set-point is the episode's target as observed at reset; the compliant mode then
        // moves its own set-point when it detects a push.
        let target = self.layout.target_lengths_of(obs).expect("BHA layout checked in BhaPolicy::new");
        let c = match &mut self.controller {
            Controller::Plain(c) => c,
            Controller::Compliant(c) => &mut c.control,
        };
        copy_f64(&mut c.target_m, target);
        c.pid.reset();
        self.holding = false;
    }

    fn act(&mut self, obs: &[f32], action: &mut [f64]) {
        copy_f64(&mut self.lengths, self.layout.lengths_of(obs).expect("BHA layout checked in BhaPolicy::new"));
        match &mut self.controller {
            Controller::Plain(c) => c.act(&self.lengths, self.dt, action),
            Controller::Compliant(c) => {
                if !self.holding {
                    let tube = self.tube_m;
                    self.holding = self.lengths.iter().zip(&c.control.target_m).all(|(l, t)| (l - t).abs() < tube);
                }
                if self.holding {
                    copy_f64(&mut self.pressures, self.layout.pressures_of(obs));
                    c.act(&self.lengths, &self.pressures, self.dt, action);
                } else {
                    c.control.act(&self.lengths, self.dt, action);
                }
            }
        }
    }
}

/// Observation entries (float32) into f64.
pub(crate) fn copy_f64(out: &mut [f64], obs: &[f32]) {
    for (o, x) in out.iter_mut().zip(obs) {
        *o = *x as f64;
    }
}

/// The measured chamber lengths of a BHA observation (an error for another robot's).
pub(crate) fn lengths_of<'a>(layout: &crate::task::ObsLayout, obs: &'a [f32]) -> Result<&'a [f32]> {
    layout.lengths_of(obs).ok_or_else(|| Error::Argument(ArgumentError::invalid("policy::bha", "scenario", "needs the BHA observations")))
}

/// Each segment's [`equilibrium_error`] (mbar) from measured lengths (m) and pressures (kPa gauge).
pub fn segment_errors(models: &Models, lengths_m: &[f64], pressures_kpa: &[f64], out: &mut [f64]) {
    for (s, m) in models.iter().enumerate() {
        let l = [lengths_m[3 * s], lengths_m[3 * s + 1], lengths_m[3 * s + 2]];
        let p = [pressures_kpa[3 * s] * 10.0, pressures_kpa[3 * s + 1] * 10.0, pressures_kpa[3 * s + 2] * 10.0];
        out[s] = equilibrium_error(m.as_ref(), &l, &p);
    }
}

/// §VI-A: resting model errors of random postures and the threshold derived from them.
#[derive(Debug, Clone, PartialEq)]
pub struct RestingResult {
    /// Per posture, the largest of its segments' resting errors, mbar (what the compliant
    /// mode compares with T).
    pub errors_mbar: Vec<f64>,
    /// Mean, standard deviation, minimum and maximum of `errors_mbar`.
    pub stats: [f64; 4],
    /// T = mean + 2 σ ([`threshold_from_resting_errors`]), mbar.
    pub threshold_mbar: f64,
}

/// §VI-A: the controller with `models` holds `postures` random reachable postures (built-in
/// `bha_reach` draws, on `rig`) for `settle_s`; each posture's error is averaged over the last 2 s.
pub fn resting_errors(models: &Models, postures: usize, settle_s: f64, seed: u64, rig: &Rig, progress: Progress) -> Result<RestingResult> {
    // The controller below reads the observation in physical units.
    let rig = rig.with([format!("task.episode_s = {settle_s}"), "task.observation = \"raw\"".into()]);
    let model = Arc::new(Model::new(rig.scenario("bha_reach")?)?);
    let n = model.chambers();
    let dt = model.control_period_s();
    let steps = (settle_s / dt).round() as usize;
    let avg = ((2.0 / dt).round() as usize).clamp(1, steps.max(1));
    let errors_mbar: Vec<f64> = (0..postures)
        .into_par_iter()
        .map(|p| {
            let mut env = Env::new(model.clone(), 0)?;
            let mut obs = vec![0.0f32; env.observation_space().len()];
            let mut info = Info::default();
            env.reset_with(Some(seed + 7919 * p as u64), &ResetOptions::default(), &mut obs, &mut info)?;
            let target = info.target_chamber_length_m[..n].to_vec();
            let mut ctl = length_controller(models.clone(), &model, &target);
            let layout = env.layout();
            let (mut sp, mut l, mut pr) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let mut seg = [0.0; MAX_CHAMBERS / 3];
            let mut acc = vec![0.0; n / 3];
            for k in 1..=steps {
                copy_f64(&mut l, lengths_of(&layout, &obs)?);
                ctl.act(&l, dt, &mut sp);
                env.step_into(&sp, &mut obs, &mut info)?;
                if k > steps - avg {
                    copy_f64(&mut l, lengths_of(&layout, &obs)?);
                    copy_f64(&mut pr, layout.pressures_of(&obs));
                    segment_errors(models, &l, &pr, &mut seg);
                    for (a, e) in acc.iter_mut().zip(&seg) {
                        *a += e / avg as f64;
                    }
                }
                report(k, progress)?;
            }
            report_rest(steps, progress)?;
            Ok(acc.iter().cloned().fold(0.0, f64::max))
        })
        .collect::<Result<_>>()?;
    let (mean, sd) = mean_std(&errors_mbar);
    let min = errors_mbar.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = errors_mbar.iter().cloned().fold(0.0, f64::max);
    let threshold_mbar = threshold_from_resting_errors(&errors_mbar);
    Ok(RestingResult { errors_mbar, stats: [mean, sd, min, max], threshold_mbar })
}

/// The paper's resting-error protocol (§VI-A) as the compliant baseline runs it: 25 random
/// reachable postures, each held 30 s, on the built-in twin, seed 0.
pub const BHA_RESTING: (usize, f64) = (25, 30.0);

/// The `compliant-celm` baseline's threshold T, mbar: identified on the twin by the paper's
/// procedure ([`resting_errors`] with [`BHA_RESTING`] and the baseline's own CELM models,
/// [`bha_models`]), as an experimenter would on the rig, rather than the paper's 60 mbar
/// ([`PAPER_THRESHOLD_MBAR`], which is its rig's). Run once per process and cached.
pub fn twin_threshold_mbar() -> Result<f64> {
    static CACHE: Mutex<Option<f64>> = Mutex::new(None);
    let mut slot = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(t) = *slot {
        return Ok(t);
    }
    let models = bha_models(ModelKind::Celm)?;
    let (postures, settle_s) = BHA_RESTING;
    let t = resting_errors(&models, postures, settle_s, 0, &Rig::default(), &crate::error::no_progress)?.threshold_mbar;
    *slot = Some(t);
    Ok(t)
}
