//! The ExtenSA baselines as policies: the paper's model-based feed-forward (Eq. 8) on the
//! observed reference, optionally with a state-change load estimator (Eq. 16, ΔA or ΔE).

use super::Policy;
use crate::error::{ArgumentError, Error, Result};
use crate::paper_models::extensa::{FeedForward, LoadEstimator};
use crate::scenario::ScenarioParams;
use crate::sim::Model;
use crate::task::{ObsFamily, ObsLayout};

impl FeedForward {
    /// For a scenario: its paper-model parameters, chamber count and setpoint range (the
    /// scenario-level caller of [`FeedForward::new`]).
    pub fn for_scenario(p: &ScenarioParams) -> Self {
        Self::new(&p.paper_model, p.chamber.count, p.setpoint_range_kpa())
    }
}

/// Which change of angle the load estimator uses in Eq. 16.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delta {
    /// Δα = ΔA, the change of the measured angle (§3.2).
    A,
    /// Δα = ΔE, the change of the error between measured and modelled angle (§3.3.3).
    E,
}

/// The estimator's moving window, s (100 control periods at the paper's 10 ms).
const ESTIMATE_WINDOW_S: f64 = 1.0;
/// The free (unloaded) state is marked this long after the reset, s: the Estimate task hangs
/// its first payload later than that.
const FREE_STATE_AT_S: f64 = 10.0;

struct Estimation {
    estimator: LoadEstimator,
    delta: Delta,
    steps: u64,
    max_kg: f64,
}

/// `model-ff`, `ff+delta-a`, `ff+delta-e`: Eq. 8 on the observed reference (α*, β*, L*), and
/// with an estimator, the mass estimate as the last action entry.
pub struct ModelFf {
    ff: FeedForward,
    layout: ObsLayout,
    estimation: Option<Estimation>,
    free_at_step: u64,
    window_steps: usize,
    pa: Vec<f64>,
}

impl ModelFf {
    /// The feed-forward for `model`'s scenario; with `delta`, plus the load estimator (the
    /// estimate is clipped to the task's `estimate_max_kg`, the action's range). An error for
    /// a model without the ExtenSA observations (IMU, wire sensor, reference).
    pub fn new(model: &Model, delta: Option<Delta>) -> Result<Self> {
        let layout = ObsLayout::of(model);
        if layout.family != ObsFamily::Extensa {
            return Err(Error::Argument(ArgumentError::invalid(
                "ModelFf::new",
                "model",
                "needs the ExtenSA observations (an arm with IMU and wire sensor)",
            )));
        }
        let p = &model.scenario.params;
        let ff = FeedForward::for_scenario(p);
        let window_steps = ((ESTIMATE_WINDOW_S / model.control_period_s()).round() as usize).max(1);
        let estimation = delta.map(|delta| Estimation {
            // The standard gravity, not the scenario's `arm.gravity_m_s2` (which the experiments
            // use): the estimator believes in the paper's g whatever the simulated world.
            estimator: LoadEstimator::new(ff.model, crate::consts::G, window_steps),
            delta,
            steps: 0,
            max_kg: p.task.estimate_max_kg,
        });
        let free_at_step = (FREE_STATE_AT_S / model.control_period_s()).round() as u64;
        Ok(Self { ff, layout, estimation, free_at_step, window_steps, pa: vec![0.0; model.chambers()] })
    }
}

impl Policy for ModelFf {
    fn reset(&mut self, _obs: &[f32]) {
        if let Some(e) = &mut self.estimation {
            e.estimator = LoadEstimator::new(self.ff.model, crate::consts::G, self.window_steps);
            e.steps = 0;
        }
    }

    fn act(&mut self, obs: &[f32], action: &mut [f64]) {
        let n = self.layout.chambers;
        let (a, b, l) = self.layout.target_pose_of(obs).expect("ExtenSA layout checked in ModelFf::new");
        self.ff.setpoints(a, b, l, &mut action[..n]);
        if let Some(e) = &mut self.estimation {
            let (alpha, _, length) = self.layout.pose_of(obs).expect("ExtenSA layout checked in ModelFf::new");
            for (pa, kpa) in self.pa.iter_mut().zip(self.layout.pressures_of(obs)) {
                *pa = *kpa as f64 * 1e3;
            }
            e.estimator.push(alpha, length, &self.pa);
            e.steps += 1;
            if e.steps == self.free_at_step {
                e.estimator.mark_free();
            }
            let m = e.estimator.estimates().map_or(0.0, |est| match e.delta {
                Delta::A => est.delta_a_kg,
                Delta::E => est.delta_e_kg,
            });
            action[n] = if m.is_finite() { m.clamp(0.0, e.max_kg) } else { 0.0 };
        } else if action.len() > n {
            action[n] = 0.0;
        }
    }
}
