//! Running an evaluation: the spec ([`EvalSpec`]), the waves of episodes on the batched env
//! ([`Evaluation`]) and the built-in baselines run by name ([`evaluate_baseline`]).

use super::metrics::{metrics_for, Accumulator, EpisodeRecord, EvalParams, MetricDef};
use super::out_of_range;
use crate::envs::{BatchEnv, Threads, MAX_THREADS};
use crate::error::{ArgumentError, Error, Progress, Result};
use crate::policy::{baseline, Policy};
use crate::sim::Model;
use crate::task::{ActionUnits, Info};
use std::sync::Arc;

/// The most episodes one evaluation runs (records are kept in memory, a few hundred bytes each).
pub const MAX_EPISODES: usize = 1_000_000;
/// The most envs stepped together (each holds a full simulator state).
pub const MAX_NUM_ENVS: usize = 4096;
/// [`Evaluation::run`] reports progress (and can be stopped) at least this often, in env steps:
/// a few milliseconds of simulation, so Ctrl-C answers promptly.
pub const REPORT_EVERY_ENV_STEPS: u64 = 256;

/// What to run: how many episodes, from which seed, how many at a time, on how many threads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalSpec {
    /// Episodes.
    pub episodes: usize,
    /// Episode k is reset with seed `seed + k`.
    pub seed: u64,
    /// Envs stepped together (does not change any number).
    pub num_envs: usize,
    /// Metric settings.
    pub params: EvalParams,
    /// Threads stepping the envs: None rayon's global pool (all cores), Some(1) the caller's
    /// thread, Some(k) a pool of k threads of this evaluation's own (does not change any number).
    pub num_threads: Option<usize>,
    /// The index of the first episode run: the evaluation runs episodes `first_episode ..
    /// first_episode + episodes` (0 for a whole evaluation; a chunk of one spread over
    /// workers starts elsewhere, and the chunks' records put together are the whole's).
    pub first_episode: usize,
}

impl Default for EvalSpec {
    fn default() -> Self {
        Self { episodes: 10, seed: 0, num_envs: 8, params: EvalParams::default(), num_threads: None, first_episode: 0 }
    }
}

impl EvalSpec {
    /// An [`ArgumentError::OutOfRange`] naming the field unless `episodes` is in 1..=[`MAX_EPISODES`],
    /// `num_envs` in 1..=[`MAX_NUM_ENVS`], the last episode's seed `seed + episodes − 1` fits in
    /// a u64 (seeds never wrap), and the metric settings are in [`EvalParams::RANGES`].
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_EPISODES).contains(&self.episodes) {
            return Err(out_of_range("episodes", self.episodes as f64, 1.0, MAX_EPISODES as f64, ""));
        }
        if !(1..=MAX_NUM_ENVS).contains(&self.num_envs) {
            return Err(out_of_range("num_envs", self.num_envs as f64, 1.0, MAX_NUM_ENVS as f64, ""));
        }
        if let Some(k) = self.num_threads.filter(|k| !(1..=MAX_THREADS).contains(k)) {
            return Err(out_of_range("num_threads", k as f64, 1.0, MAX_THREADS as f64, ""));
        }
        if self.first_episode > MAX_EPISODES - self.episodes {
            return Err(out_of_range("first_episode", self.first_episode as f64, 0.0, (MAX_EPISODES - self.episodes) as f64, ""));
        }
        let max_seed = u64::MAX - (self.first_episode as u64 + self.episodes as u64 - 1);
        if self.seed > max_seed {
            return Err(out_of_range("seed", self.seed as f64, 0.0, max_seed as f64, ""));
        }
        self.params.validate()
    }
}

/// An evaluation in progress: waves of episodes on the batched env, stepped by the caller (the
/// Python harness calls the policy between steps) or by [`Evaluation::run`].
pub struct Evaluation {
    model: Arc<Model>,
    spec: EvalSpec,
    defs: Vec<MetricDef>,
    episode_steps: u64,
    threads: Threads,
    batch: Option<BatchEnv>,
    first: usize,
    wave: usize,
    step: u64,
    obs: Vec<f32>,
    infos: Vec<Info>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    accs: Vec<Accumulator>,
    records: Vec<EpisodeRecord>,
}

impl Evaluation {
    /// An evaluation of `spec.episodes` episodes of `model`'s task; the spec is checked first
    /// ([`EvalSpec::validate`]).
    pub fn new(model: Arc<Model>, spec: EvalSpec) -> Result<Self> {
        spec.validate()?;
        let probe = crate::envs::Env::new(model.clone(), 0)?;
        let episode_steps = probe.episode_steps();
        let defs = metrics_for(&model);
        // One pool for the whole evaluation (its waves' batches share it).
        let threads = Threads::new("evaluate", spec.num_threads)?;
        Ok(Self {
            model,
            spec,
            defs,
            episode_steps,
            threads,
            batch: None,
            first: spec.first_episode,
            wave: 0,
            step: 0,
            obs: vec![],
            infos: vec![],
            rewards: vec![],
            terminated: vec![],
            truncated: vec![],
            accs: vec![],
            records: Vec::new(),
        })
    }

    /// The metrics, in record order.
    pub fn metrics(&self) -> &[MetricDef] {
        &self.defs
    }
    /// The model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }
    /// The spec.
    pub fn spec(&self) -> &EvalSpec {
        &self.spec
    }
    /// Steps per episode.
    pub fn episode_steps(&self) -> u64 {
        self.episode_steps
    }
    /// Envs in the current wave.
    pub fn wave_len(&self) -> usize {
        self.wave
    }
    /// The first episode of the current wave (env i runs episode `first + i`).
    pub fn wave_first(&self) -> usize {
        self.first
    }
    /// Steps taken in the current wave.
    pub fn step_index(&self) -> u64 {
        self.step
    }
    /// The current observations of the wave, `wave_len × obs_len`.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// Observation length per env.
    pub fn obs_len(&self) -> usize {
        self.obs.len() / self.wave.max(1)
    }
    /// The seed of episode `k`.
    pub fn seed_of(&self, k: usize) -> u64 {
        self.spec.seed.wrapping_add(k as u64)
    }

    /// The threads stepping the envs.
    pub fn threads(&self) -> &Threads {
        &self.threads
    }

    /// Resets the envs for the next wave of episodes; false when every episode has run. A wave
    /// left unfinished (an interrupted [`Evaluation::run`]) is reset and run again: episodes
    /// are fixed by their index, so it gives the records it would have given.
    pub fn next_wave(&mut self) -> Result<bool> {
        let next = match self.wave {
            0 => self.spec.first_episode,
            _ if self.step < self.episode_steps => self.first,
            n => self.first + n,
        };
        let end = self.spec.first_episode + self.spec.episodes;
        if next >= end {
            self.wave = 0;
            return Ok(false);
        }
        let n = self.spec.num_envs.min(end - next);
        if self.batch.as_ref().is_none_or(|b| b.len() != n) {
            self.batch = Some(BatchEnv::with_threads(self.model.clone(), n, self.threads.clone())?);
        }
        let batch = self.batch.as_mut().expect("batch built above");
        self.obs = vec![0.0; n * batch.obs_len()];
        self.infos = vec![Info::default(); n];
        self.rewards = vec![0.0; n];
        self.terminated = vec![false; n];
        self.truncated = vec![false; n];
        let seeds: Vec<u64> = (next..next + n).map(|k| self.spec.seed.wrapping_add(k as u64)).collect();
        batch.reset_seeds(&seeds, None, &mut self.obs, &mut self.infos)?;
        if self.accs.len() != n {
            self.accs = vec![Accumulator::new(&self.model, self.spec.params, self.episode_steps); n];
        }
        for (acc, info) in self.accs.iter_mut().zip(&self.infos) {
            acc.start(info);
        }
        self.first = next;
        self.wave = n;
        self.step = 0;
        Ok(true)
    }

    /// Steps the wave with actions (`wave_len × act_len`) in `units`; returns true when its
    /// episodes have ended (their records are then kept and [`Evaluation::next_wave`] is next).
    /// A bad action is the `ActionError::InEnv` of its row, and steps nothing.
    pub fn step(&mut self, actions: &[f64], units: ActionUnits) -> Result<bool> {
        let batch = self.batch.as_mut().filter(|_| self.wave > 0 && self.step < self.episode_steps).ok_or_else(|| {
            Error::Argument(ArgumentError::invalid("Evaluation::step", "actions", "evaluation step outside a wave: call next_wave first"))
        })?;
        if batch.action_units() != units {
            batch.set_action_units(units);
        }
        batch.step(actions, &mut self.obs, &mut self.rewards, &mut self.terminated, &mut self.truncated, &mut self.infos)?;
        self.step += 1;
        for ((acc, info), r) in self.accs.iter_mut().zip(&self.infos).zip(&self.rewards) {
            acc.push(info, *r);
        }
        let ended = self.truncated.iter().zip(&self.terminated).all(|(a, b)| *a || *b);
        if self.step < self.episode_steps && !ended {
            return Ok(false);
        }
        for (i, acc) in self.accs.iter().enumerate() {
            let (conditions, metrics) = acc.finish(&self.defs);
            let episode = self.first + i;
            self.records.push(EpisodeRecord { episode, seed: self.seed_of(episode), conditions, metrics });
        }
        self.step = self.episode_steps;
        Ok(true)
    }

    /// Runs every remaining episode with policies from `make` (one per env of a wave), calling
    /// `progress` with the env steps taken (one step of one env each) at least every
    /// [`REPORT_EVERY_ENV_STEPS`] and at the end of each wave. An `Err` from `progress`
    /// (Ctrl-C: [`Error::Interrupted`]) stops the run there and is returned; the records keep the
    /// finished waves, and the next [`Evaluation::next_wave`] (or `run`) starts the interrupted
    /// wave again from its reset, so its episodes are the same.
    pub fn run(&mut self, make: &mut dyn FnMut() -> Result<Box<dyn Policy>>, progress: Progress) -> Result<()> {
        let al = crate::envs::Env::new(self.model.clone(), 0)?.action_space().len();
        let mut policies: Vec<Box<dyn Policy>> = Vec::new();
        let mut actions = Vec::new();
        let mut pending = 0u64;
        while self.next_wave()? {
            let n = self.wave;
            while policies.len() < n {
                policies.push(make()?);
            }
            let ol = self.obs_len();
            for (i, p) in policies.iter_mut().take(n).enumerate() {
                p.seed(self.seed_of(self.first + i));
                p.reset(&self.obs[i * ol..(i + 1) * ol]);
            }
            actions.resize(n * al, 0.0);
            loop {
                for (i, p) in policies.iter_mut().take(n).enumerate() {
                    p.act(&self.obs[i * ol..(i + 1) * ol], &mut actions[i * al..(i + 1) * al]);
                }
                let ended = self.step(&actions, ActionUnits::Physical)?;
                pending += n as u64;
                if ended || pending >= REPORT_EVERY_ENV_STEPS {
                    progress(std::mem::take(&mut pending))?;
                }
                if ended {
                    break;
                }
            }
        }
        Ok(())
    }

    /// The records of the finished episodes, in episode order.
    pub fn records(&self) -> &[EpisodeRecord] {
        &self.records
    }

    /// Ends the evaluation: its records.
    pub fn into_records(self) -> Vec<EpisodeRecord> {
        self.records
    }
}

/// Evaluates a built-in baseline on `model`'s task, reporting progress (and stopping on an
/// `Err` from it) as [`Evaluation::run`] does.
pub fn evaluate_baseline(model: &Arc<Model>, name: &str, spec: &EvalSpec, progress: Progress) -> Result<Vec<EpisodeRecord>> {
    baseline(name, model)?;
    let mut ev = Evaluation::new(model.clone(), *spec)?;
    ev.run(&mut || baseline(name, model), progress)?;
    Ok(ev.into_records())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    /// `episodes = 10¹²` aborted the process preallocating the records; the counts, the seed
    /// range and the metric settings are checked with typed errors naming the field.
    #[test]
    fn out_of_range_episodes_num_envs_seeds_and_metric_settings_are_typed_errors() {
        let model = Arc::new(Model::new(Scenario::builtin("extensa_reach", &[]).unwrap()).unwrap());
        let field = |spec: EvalSpec| match Evaluation::new(model.clone(), spec).err() {
            Some(Error::Argument(ArgumentError::OutOfRange { argument: path, value, min, max, .. })) => (path, value, min, max),
            other => panic!("{other:?}"),
        };
        let d = EvalSpec::default();
        assert_eq!(field(EvalSpec { episodes: 1_000_000_000_000, ..d }), ("episodes".into(), 1e12, 1.0, MAX_EPISODES as f64));
        assert_eq!(field(EvalSpec { episodes: 0, ..d }).0, "episodes");
        assert_eq!(field(EvalSpec { num_envs: 1 << 40, ..d }).0, "num_envs");
        assert_eq!(field(EvalSpec { seed: u64::MAX - 3, ..d }).0, "seed", "the 10 seeds would wrap");
        assert!(EvalSpec { seed: u64::MAX - 9, ..d }.validate().is_ok());
        assert_eq!(field(EvalSpec { num_threads: Some(0), ..d }).0, "num_threads");
        assert_eq!(field(EvalSpec { num_threads: Some(MAX_THREADS + 1), ..d }).0, "num_threads");
        assert_eq!(field(EvalSpec { first_episode: MAX_EPISODES, ..d }).0, "first_episode");
        assert_eq!(field(EvalSpec { seed: u64::MAX - 12, first_episode: 5, ..d }).0, "seed", "episodes 5..15 would wrap");
        assert!(matches!(
            BatchEnv::new(model.clone(), 2, Some(0)),
            Err(Error::Argument(ArgumentError::OutOfRange { ref argument, .. })) if argument == "num_threads"
        ));
        for (name, bad) in [
            ("tube_angle_deg", EvalParams { tube_angle_deg: -1.0, ..EvalParams::default() }),
            ("tube_angle_deg", EvalParams { tube_angle_deg: 0.0, ..EvalParams::default() }),
            ("tube_length_mm", EvalParams { tube_length_mm: f64::NAN, ..EvalParams::default() }),
            ("tube_length_mm", EvalParams { tube_length_mm: f64::INFINITY, ..EvalParams::default() }),
            ("steady_fraction", EvalParams { steady_fraction: 0.0, ..EvalParams::default() }),
            ("steady_fraction", EvalParams { steady_fraction: 5.0, ..EvalParams::default() }),
            ("estimate_settle_s", EvalParams { estimate_settle_s: -5.0, ..EvalParams::default() }),
        ] {
            assert_eq!(field(EvalSpec { params: bad, ..d }).0, name);
        }
        assert!(EvalParams { steady_fraction: 1.0, estimate_settle_s: 0.0, ..EvalParams::default() }.validate().is_ok());
    }

    /// Ctrl-C from Python arrives as an `Err` from the progress callback: the run stops within
    /// REPORT_EVERY_ENV_STEPS env steps and returns it, and running again restarts the
    /// interrupted wave, so the records are those of an uninterrupted run.
    #[test]
    fn an_interrupted_run_stops_promptly_and_resumes_to_the_same_records() {
        use std::sync::atomic::{AtomicU64, Ordering};
        let ov = [crate::scenario::parse_override("task.episode_s=5").unwrap()];
        let model = Arc::new(Model::new(Scenario::builtin("extensa_reach", &ov).unwrap()).unwrap());
        let spec = EvalSpec { episodes: 3, seed: 4, num_envs: 2, ..EvalSpec::default() };
        let make = || crate::policy::baseline("model-ff", &model);
        let whole = evaluate_baseline(&model, "model-ff", &spec, &crate::error::no_progress).unwrap();
        let mut ev = Evaluation::new(model.clone(), spec).unwrap();
        let steps = AtomicU64::new(0);
        let stop_after_600 = |n: u64| {
            if steps.fetch_add(n, Ordering::Relaxed) + n >= 600 {
                return Err(Error::Interrupted { during: "evaluation".into() });
            }
            Ok(())
        };
        let e = ev.run(&mut || make(), &stop_after_600).unwrap_err();
        assert!(matches!(e, Error::Interrupted { .. }), "{e}");
        let taken = steps.load(Ordering::Relaxed);
        assert!((600..600 + REPORT_EVERY_ENV_STEPS).contains(&taken), "{taken} env steps before stopping");
        assert!(ev.records().is_empty(), "stopped inside the first wave of 2 × 500 env steps");
        ev.run(&mut || make(), &crate::error::no_progress).unwrap();
        assert_eq!(ev.into_records(), whole);
    }
}
