//! One environment: a [`State`] and a [`Task`] over a shared [`Model`], with gymnasium's
//! `reset`/`step` semantics (seeding, truncation) and errors that leave it unchanged.

use crate::error::{ActionError, ArgumentError, Error, NumericalError, Result, StateError};
use crate::physics::pneumatics::controller::ActionMode;
use crate::sim::{advance, Action, Model, State};
use crate::task::{reward_of, ActionUnits, BoxSpace, Info, ObsLayout, ResetOptions, Task, TaskParams, TaskState, MAX_ACTION_LEN};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::Arc;

/// Everything an [`Env`] needs to resume exactly (for pickling and snapshots).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSnapshot {
    /// Physics state.
    pub sim: State,
    /// Task state.
    pub task: TaskState,
    /// Whether the env has been reset.
    pub ready: bool,
}

/// One environment.
#[derive(Debug, Clone)]
pub struct Env {
    model: Arc<Model>,
    /// Shared by the copies of this env (a batch's envs): derived from the model alone.
    task: Arc<Task>,
    action_space: Arc<BoxSpace>,
    /// The units [`Env::step_into`] takes actions in.
    units: ActionUnits,
    obs_len: usize,
    episode_steps: u64,
    /// Resumable state.
    pub snap: EnvSnapshot,
    stream: u64,
}

impl Env {
    /// A new env over `model`; call [`Env::reset`] before stepping. `stream` selects the
    /// physics random stream (0 for gymnasium-style envs, which differ by seed).
    pub fn new(model: Arc<Model>, stream: u64) -> Result<Self> {
        let task = Arc::new(Task::new(&model)?);
        let episode_steps = crate::envs::registry::episode_steps(task.params.episode_s, model.control_period_s());
        let sim = model.reset(0, stream)?;
        let snap = EnvSnapshot { sim, task: TaskState::new(ChaCha8Rng::seed_from_u64(0), (0.0, 0.0, 0.0)), ready: false };
        let action_space = Arc::new(task.action_space(&model));
        debug_assert!(action_space.len() <= MAX_ACTION_LEN, "two duties per chamber and a mass estimate at most");
        let obs_len = task.observation_space(&model).len();
        Ok(Self { model, task, action_space, units: ActionUnits::Physical, obs_len, episode_steps, snap, stream })
    }

    /// Bytes one more copy of this env takes (inline and on the heap; the model, the task and
    /// the action space are shared), for up-front memory estimates of batches. `env/tests/alloc.rs`
    /// checks it against a counting allocator.
    pub fn footprint_bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.snap.sim.heap_bytes()
    }

    /// The model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The task parameters.
    pub fn task(&self) -> &TaskParams {
        &self.task.params
    }

    /// Where each quantity sits in the observation.
    pub fn layout(&self) -> ObsLayout {
        self.task.layout
    }

    /// Steps per episode.
    pub fn episode_steps(&self) -> u64 {
        self.episode_steps
    }

    /// The action space: pressure setpoints (kPa gauge) or valve duties, plus a mass estimate
    /// (kg) for Estimate tasks. Out-of-bounds, non-finite or wrongly sized actions are errors.
    pub fn action_space(&self) -> BoxSpace {
        (*self.action_space).clone()
    }

    /// The observation space (float32 in Python); see [`Task::observation_space`].
    pub fn observation_space(&self) -> BoxSpace {
        self.task.observation_space(&self.model)
    }

    /// Resets. With a seed, the env's episode stream restarts from it; without, the next
    /// episode seed is drawn from the stream (gymnasium semantics). Writes the first
    /// observation into `obs` and the ground truth into `info`.
    pub fn reset_into(&mut self, seed: Option<u64>, obs: &mut [f32], info: &mut Info) -> Result<()> {
        self.reset_with(seed, &ResetOptions::default(), obs, info)
    }

    /// [`Env::reset_into`] with options. A target or payload outside the physical ranges is an
    /// error and leaves the env as it was.
    pub fn reset_with(&mut self, seed: Option<u64>, options: &ResetOptions, obs: &mut [f32], info: &mut Info) -> Result<()> {
        self.check_options(options)?;
        let mut episode_rng = match seed {
            Some(s) => ChaCha8Rng::seed_from_u64(s),
            None if self.snap.ready => self.snap.task.episode_rng.clone(),
            None => ChaCha8Rng::seed_from_u64(0),
        };
        let physics_seed = episode_rng.next_u64();
        let sim = self.model.reset_with_payload(physics_seed, self.stream, options.payload_kg)?;
        let task = self.task.start(&self.model, &sim, episode_rng, options);
        self.snap = EnvSnapshot { sim, task, ready: true };
        let out = self.model.observe(&self.snap.sim);
        self.task.write_obs(&self.snap.task, &out, obs);
        self.task.write_info(&self.model, &self.snap.sim, &self.snap.task, &out, info, 0.0);
        Ok(())
    }

    pub(crate) fn check_options(&self, options: &ResetOptions) -> Result<()> {
        let bad = |field: &str, value: f64, min: f64, max: f64, unit: &str| {
            Error::Argument(ArgumentError::out_of_range("reset", field, value, min, max, unit))
        };
        if let Some(m) = options.payload_kg {
            // The scenario's own bounds: `payload.mass_kg`'s range and what the arm carries
            // without resting on its hard limits (the scenario refuses a heavier payload).
            let p = &self.model.scenario.params;
            let max = match self.model.plant.arm() {
                Some(ap) => ap.arm.payload_capacity_kg(&p.arm).min(crate::sim::MAX_PAYLOAD_KG),
                None => crate::sim::MAX_PAYLOAD_KG,
            };
            if !(0.0..=max).contains(&m) {
                return Err(bad("payload_kg", m, 0.0, max, "kg"));
            }
        }
        if let Some((a, b, l)) = options.target {
            for (name, v, lo, hi, unit) in
                [("target.alpha", a, 0.0, PI, "rad"), ("target.beta", b, -PI, PI, "rad"), ("target.length", l, 0.01, 5.0, "m")]
            {
                if !(lo..=hi).contains(&v) {
                    return Err(bad(name, v, lo, hi, unit));
                }
            }
        }
        if let Some(t) = &options.target_lengths {
            if t.len() != self.model.chambers() {
                return Err(Error::Action(ActionError::Shape {
                    expected: self.model.chambers(),
                    got: t.len(),
                    layout: "target_lengths: one per chamber".into(),
                }));
            }
            // Lengths a chamber can have: from 1 cm to twice the bellows' longest (a chamber
            // is pressed a little past its hard limits, and a target may be taken from one).
            let (lo, hi) = (0.01, 2.0 * self.model.scenario.params.arm.max_length_m);
            if let Some(&v) = t.iter().find(|v| !(lo..=hi).contains(*v)) {
                return Err(bad("target_lengths", v, lo, hi, "m"));
            }
        }
        Ok(())
    }

    /// The reference (α*, β*, L*) at time t (ExtenSA tasks).
    pub fn reference(&self, t: f64) -> (f64, f64, f64) {
        self.task.reference(&self.snap.task, t)
    }

    /// The units [`Env::step_into`] and [`Env::validate`] take actions in (physical by default).
    pub fn action_units(&self) -> ActionUnits {
        self.units
    }

    /// Sets the units actions are taken in: [`ActionUnits::Normalized`] maps [−1, 1] onto the
    /// action space ([`BoxSpace::to_physical`]).
    pub fn set_action_units(&mut self, units: ActionUnits) {
        self.units = units;
    }

    /// Checks an action (in [`Env::action_units`]) against the action space without stepping.
    pub fn validate(&self, action: &[f64]) -> Result<()> {
        self.action_space.check_action(action, self.units)?;
        self.check_ready()
    }

    pub(crate) fn check_ready(&self) -> Result<()> {
        if !self.snap.ready {
            return Err(Error::State(StateError::NotReset));
        }
        Ok(())
    }

    /// `action` (in [`Env::action_units`]) checked once and in physical units: `action` itself,
    /// or its map written into `buf`.
    pub(crate) fn physical<'a>(&self, action: &'a [f64], buf: &'a mut [f64; MAX_ACTION_LEN]) -> Result<&'a [f64]> {
        let phys = match self.units {
            ActionUnits::Physical => {
                self.action_space.check_action(action, self.units)?;
                action
            }
            ActionUnits::Normalized => {
                // At most MAX_ACTION_LEN entries: two duties per chamber and a mass estimate.
                let out = &mut buf[..self.action_space.len()];
                self.action_space.to_physical(action, self.units, out)?;
                &*out
            }
        };
        self.check_ready()?;
        Ok(phys)
    }

    /// One control period: validates the action (an invalid action changes nothing), steps
    /// the physics, writes the observation and info; returns (reward, terminated, truncated).
    /// Rewards are the sum of the info's reward terms; episodes never terminate (the arm has no
    /// failure states) and are truncated after `task.episode_s`.
    pub fn step_into(&mut self, action: &[f64], obs: &mut [f32], info: &mut Info) -> Result<(f64, bool, bool)> {
        let mut buf = [0.0; MAX_ACTION_LEN];
        let phys = self.physical(action, &mut buf)?;
        let (a, mass_estimate) = self.action_of(phys);
        let advanced = advance(&self.model, &mut self.snap.sim, &a);
        self.end_step(advanced, mass_estimate, obs, info)
    }

    /// The action space, shared with the copies of this env (no clone).
    pub(crate) fn space(&self) -> &BoxSpace {
        &self.action_space
    }

    /// A step's action, already checked and in physical units, as the physics takes it, and the
    /// mass estimate it carries (Estimate tasks; 0 otherwise).
    pub(crate) fn action_of<'a>(&self, phys: &'a [f64]) -> (Action<'a>, f64) {
        let n_phys = match self.model.action_mode() {
            ActionMode::Pressure => self.model.chambers(),
            ActionMode::Valve => 2 * self.model.chambers(),
        };
        let a = match self.model.action_mode() {
            ActionMode::Pressure => Action::Pressure(&phys[..n_phys]),
            ActionMode::Valve => Action::Valve(&phys[..n_phys]),
        };
        let mass_estimate = if self.task.params.kind == crate::task::TaskKind::Estimate { phys[n_phys] } else { 0.0 };
        (a, mass_estimate)
    }

    /// What a step ends with once its physics `advanced`: the observation, info, reward and
    /// the episode's end, or the error (after which the env asks for a reset).
    pub(crate) fn end_step(
        &mut self,
        advanced: Result<()>,
        mass_estimate: f64,
        obs: &mut [f32],
        info: &mut Info,
    ) -> Result<(f64, bool, bool)> {
        if let Err(e) = advanced {
            // A diverged state is not stepped again: the next step asks for a reset.
            self.snap.ready = false;
            return Err(e);
        }
        self.snap.task.steps += 1;
        let out = self.model.observe(&self.snap.sim);
        self.task.write_obs(&self.snap.task, &out, obs);
        self.task.write_info(&self.model, &self.snap.sim, &self.snap.task, &out, info, mass_estimate);
        self.task.after_step(&self.model, &self.snap.sim, &mut self.snap.task, info);
        let reward = reward_of(info);
        // A finite f64 may still be too large for the float32 observation; and a reward is
        // checked on its own (a NaN reward can come from finite-looking observations).
        let bad_obs = obs.iter().position(|x| !x.is_finite());
        if bad_obs.is_some() || !reward.is_finite() {
            self.snap.ready = false;
            let time_s = out.time_s;
            return Err(Error::Numerical(match bad_obs {
                Some(i) => NumericalError::NonFinite {
                    time_s,
                    what: format!(
                        "observation {} ({}) as float32 (step {})",
                        i,
                        self.task.observation_space(&self.model).names.get(i).cloned().unwrap_or_default(),
                        self.snap.task.steps
                    ),
                    value: obs[i] as f64,
                },
                None => NumericalError::NonFinite { time_s, what: format!("reward (step {})", self.snap.task.steps), value: reward },
            }));
        }
        Ok((reward, false, self.snap.task.steps >= self.episode_steps))
    }

    /// Restores a snapshot (from [`Env::snap`], e.g. after pickling), refusing at once one made
    /// for another model (another robot, chamber count, randomised fields) or tampered with (a
    /// value no step could have produced); the env is unchanged when it is refused.
    pub fn restore(&mut self, mut snap: EnvSnapshot) -> Result<()> {
        let corrupt = |reason: String| Error::State(StateError::Corrupt { reason });
        self.model.restore(&mut snap.sim)?;
        let t = &snap.task;
        let finite = [t.target.0, t.target.1, t.target.2, t.last_supplied_kg]
            .into_iter()
            .chain(t.target_lengths)
            .chain(t.last_ends.iter().flatten().copied())
            .all(f64::is_finite);
        if !finite {
            return Err(corrupt("task state holds a non-finite value".into()));
        }
        if t.steps > self.episode_steps {
            return Err(corrupt(format!("task state is at step {}, past the episode's {} steps", t.steps, self.episode_steps)));
        }
        // After a reset, the targets within what `reset(options)` accepts (the BHA's per
        // chamber); before the first, the task state is a placeholder no step reads.
        if snap.ready {
            let bha = self.model.scenario.params.scenario.robot == crate::scenario::Robot::Bha;
            let lengths = bha.then(|| t.target_lengths[..self.model.chambers()].to_vec());
            self.check_options(&ResetOptions { target: Some(t.target), target_lengths: lengths, payload_kg: None })
                .map_err(|e| corrupt(format!("task state: {e}")))?;
        }
        self.snap = snap;
        Ok(())
    }

    /// The names of [`Env::privileged_into`]'s entries, in its order (fixed per model):
    /// `randomized:<field path>` for each randomised field, the true chamber gauge pressures
    /// `pressure_<i>_kpa` and air masses `air_<i>_g`, then for an arm its generalised
    /// coordinates `q_<k>` and velocities `qd_<k>` (the model's, per section: bending in x and
    /// y, extension, and the payload's swing), the material's hidden states `creep_<i>`,
    /// `slip_<i>`, `drift_<i>`, `loss_<i>` and `payload_kg`.
    pub fn privileged_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.model.scenario.randomized.iter().map(|r| format!("randomized:{}", r.path)).collect();
        let n = self.model.chambers();
        names.extend((0..n).map(|i| format!("pressure_{i}_kpa")));
        names.extend((0..n).map(|i| format!("air_{i}_g")));
        let sim = &self.snap.sim;
        if let (Some(ap), Some(a)) = (self.model.plant_of(sim).arm(), sim.arm.as_ref()) {
            let nq = ap.arm.nq;
            names.extend((0..nq).map(|k| format!("q_{k}")));
            names.extend((0..nq).map(|k| format!("qd_{k}")));
            for (label, v) in [("creep", &a.creep), ("slip", &a.slip), ("drift", &a.drift), ("loss", &a.loss)] {
                names.extend((0..v.len()).map(|i| format!("{label}_{i}")));
            }
            names.push("payload_kg".into());
        }
        names
    }

    /// Writes the privileged information of the current state into `out` (its length is
    /// `privileged_names().len()`): what partial observability hides from a policy (the
    /// episode's randomised values and the true plant state), for a critic of an asymmetric
    /// actor–critic or for a learned estimator's labels. Never part of the observation. A
    /// [`StateError::NotReset`] where a step would be one: before the first reset (no episode
    /// has drawn its values) and after a step that diverged.
    pub fn privileged_into(&self, out: &mut Vec<f64>) -> Result<()> {
        out.clear();
        if !self.snap.ready {
            return Err(Error::State(StateError::NotReset));
        }
        let sim = &self.snap.sim;
        out.extend_from_slice(&sim.sampled);
        let o = self.model.observe(sim);
        out.extend_from_slice(&o.pressure_kpa[..o.n]);
        out.extend(o.mass_kg[..o.n].iter().map(|m| m * 1e3));
        if let (Some(ap), Some(a)) = (self.model.plant_of(sim).arm(), sim.arm.as_ref()) {
            let nq = ap.arm.nq;
            out.extend_from_slice(&a.q[..nq]);
            out.extend_from_slice(&a.qd[..nq]);
            for v in [&a.creep, &a.slip, &a.drift, &a.loss] {
                out.extend_from_slice(v);
            }
            out.push(a.payload_kg);
        }
        Ok(())
    }

    /// Allocating convenience form of [`Env::reset_into`].
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info)> {
        let mut obs = vec![0.0; self.obs_len];
        let mut info = Info::default();
        self.reset_into(seed, &mut obs, &mut info)?;
        Ok((obs, info))
    }

    /// Allocating convenience form of [`Env::step_into`]: (obs, reward, terminated, truncated, info).
    pub fn step(&mut self, action: &[f64]) -> Result<(Vec<f32>, f64, bool, bool, Info)> {
        let mut obs = vec![0.0; self.obs_len];
        let mut info = Info::default();
        let (r, term, trunc) = self.step_into(action, &mut obs, &mut info)?;
        Ok((obs, r, term, trunc, info))
    }
}
