//! N envs over one shared model, stepped in parallel with rayon into caller-owned contiguous
//! buffers, with gymnasium's NEXT_STEP autoreset. Results never depend on the thread count or
//! on how envs are batched: every env owns its random streams and is stepped independently.

use super::single::{Env, EnvSnapshot};
use crate::error::{ActionError, ArgumentError, Error, NumericalError, Result, StateError};
use crate::sim::pack::{advance_pack, PackScratch, PACK};
use crate::sim::{Action, Model, State};
use crate::task::{ActionUnits, Info, ResetOptions};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The most threads one batch (or evaluation) steps its envs on.
pub const MAX_THREADS: usize = 1024;

/// Which threads step a batch: rayon's global pool (all cores), the caller's thread alone, or
/// a pool of its own (shared by `Arc` between the batches of one evaluation). Results never
/// depend on it.
#[derive(Clone, Default)]
pub enum Threads {
    /// rayon's global pool (as many threads as cores, started on first use).
    #[default]
    Global,
    /// The caller's thread; no pool is started.
    One,
    /// A pool of its own.
    Pool(Arc<rayon::ThreadPool>),
}

impl Threads {
    /// `None`: the global pool; `Some(1)`: the caller's thread; `Some(k)`: a new pool of k
    /// threads. `k` outside 1..=[`MAX_THREADS`] is an [`ArgumentError::OutOfRange`] on
    /// `num_threads` of `function`.
    pub fn new(function: &str, threads: Option<usize>) -> Result<Self> {
        match threads {
            None => Ok(Threads::Global),
            Some(k) if !(1..=MAX_THREADS).contains(&k) => {
                Err(Error::Argument(ArgumentError::out_of_range(function, "num_threads", k as f64, 1.0, MAX_THREADS as f64, "")))
            }
            Some(1) => Ok(Threads::One),
            Some(k) => rayon::ThreadPoolBuilder::new()
                .num_threads(k)
                .thread_name(|i| format!("softpneu-{i}"))
                .build()
                .map(|p| Threads::Pool(Arc::new(p)))
                .map_err(|e| Error::Resource { resource: format!("thread pool of {k} threads"), reason: e.to_string() }),
        }
    }

    /// The number of threads it steps on (the global pool's current size for [`Threads::Global`]).
    pub fn count(&self) -> usize {
        match self {
            Threads::Global => rayon::current_num_threads(),
            Threads::One => 1,
            Threads::Pool(p) => p.current_num_threads(),
        }
    }
}

impl std::fmt::Debug for Threads {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Threads::Global => write!(f, "Threads::Global"),
            Threads::One => write!(f, "Threads::One"),
            Threads::Pool(p) => write!(f, "Threads::Pool({})", p.current_num_threads()),
        }
    }
}

/// A batch's complete state: every env's snapshot and which of them reset at their next step
/// (for pickling; restored with [`BatchEnv::restore`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchSnapshot {
    /// One per env.
    pub envs: Vec<EnvSnapshot>,
    /// Envs whose previous step ended their episode (NEXT_STEP autoreset pending).
    pub needs_reset: Vec<bool>,
}

/// N envs over one model, stepped in parallel into caller-owned buffers.
pub struct BatchEnv {
    envs: Vec<Env>,
    needs_reset: Vec<bool>,
    obs_len: usize,
    act_len: usize,
    threads: Threads,
    /// Packs per wave of [`BatchEnv::step_with`] (adapted to take 10-40 ms; 0: not yet set).
    wave_packs: usize,
    /// The units steps take actions in.
    units: ActionUnits,
    /// The step's actions in physical units when they come normalised (`n × act_len`, kept
    /// between steps: no allocation per step).
    mapped: Vec<f64>,
}

thread_local! {
    /// The scratch of the packs this thread steps (`sim::pack`): one per thread, not per pack,
    /// so that a batch's memory does not grow with it.
    static SCRATCH: std::cell::RefCell<PackScratch> = std::cell::RefCell::new(PackScratch::default());
}

impl BatchEnv {
    /// `n` envs; `threads` = None uses rayon's global pool, Some(1) the caller's thread, Some(k)
    /// a pool of k threads ([`Threads::new`]; outside 1..=[`MAX_THREADS`] an error naming
    /// `num_threads`).
    pub fn new(model: Arc<Model>, n: usize, threads: Option<usize>) -> Result<Self> {
        Self::with_threads(model, n, Threads::new("BatchEnv", threads)?)
    }

    /// `n` envs stepped on `threads` (a pool can be shared between batches).
    pub fn with_threads(model: Arc<Model>, n: usize, threads: Threads) -> Result<Self> {
        // One env built (and its task checked) once; the others are its copies, which equal
        // fresh ones (a new env's state is a deterministic reset) and cost no second check.
        let envs = if n == 0 {
            Vec::new()
        } else {
            let first = Env::new(model.clone(), 0)?;
            // The envs, their reset flags and the caller's step buffers (float32 observations,
            // reward, two flags, an Info), refused up front when they would not fit rather than
            // aborting on a failed allocation.
            let per_env = first.footprint_bytes() + 1 + 4 * first.observation_space().len() + 8 + 2 + std::mem::size_of::<Info>();
            crate::resources::check_fits("num_envs", n as f64, "envs", n as u64, per_env as u64)?;
            vec![first; n]
        };
        let obs_len = envs.first().map_or(0, |e| e.observation_space().len());
        let act_len = envs.first().map_or(0, |e| e.action_space().len());
        Ok(Self {
            needs_reset: vec![false; n],
            envs,
            obs_len,
            act_len,
            threads,
            wave_packs: 0,
            units: ActionUnits::Physical,
            mapped: Vec::new(),
        })
    }

    /// The threads it steps on.
    pub fn threads(&self) -> &Threads {
        &self.threads
    }

    /// The complete state of every env, for [`BatchEnv::restore`].
    pub fn snapshot(&self) -> BatchSnapshot {
        BatchSnapshot { envs: self.envs.iter().map(|e| e.snap.clone()).collect(), needs_reset: self.needs_reset.clone() }
    }

    /// Restores a [`BatchEnv::snapshot`] of a batch of as many envs over the same scenario; a
    /// snapshot of another size is a [`StateError::Corrupt`] and changes nothing.
    pub fn restore(&mut self, snap: BatchSnapshot) -> Result<()> {
        let n = self.envs.len();
        if snap.envs.len() != n || snap.needs_reset.len() != n {
            return Err(Error::State(StateError::Corrupt {
                reason: format!("a snapshot of {} envs ({} reset flags) for a batch of {n}", snap.envs.len(), snap.needs_reset.len()),
            }));
        }
        // Restored into copies first, so that a failing env leaves the batch as it was.
        let mut envs = self.envs.clone();
        for (env, s) in envs.iter_mut().zip(snap.envs) {
            env.restore(s)?;
        }
        self.envs = envs;
        self.needs_reset = snap.needs_reset;
        Ok(())
    }

    /// Every env's privileged information ([`Env::privileged_into`]), env-major, into `out`
    /// (`len() × privileged_names().len()` values).
    /// A [`StateError::NotReset`](crate::error::StateError::NotReset) while an env has not been
    /// reset (or diverged).
    pub fn privileged_into(&self, out: &mut Vec<f64>) -> Result<()> {
        out.clear();
        let mut one = Vec::new();
        for e in &self.envs {
            e.privileged_into(&mut one)?;
            out.extend_from_slice(&one);
        }
        Ok(())
    }

    /// The names of the privileged entries of each env ([`Env::privileged_names`]).
    pub fn privileged_names(&self) -> Vec<String> {
        self.envs.first().map(Env::privileged_names).unwrap_or_default()
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }
    /// Whether there are no envs.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }
    /// Observation length per env.
    pub fn obs_len(&self) -> usize {
        self.obs_len
    }
    /// Action length per env.
    pub fn act_len(&self) -> usize {
        self.act_len
    }

    /// The units steps take actions in (physical by default).
    pub fn action_units(&self) -> ActionUnits {
        self.units
    }

    /// Sets the units steps take actions in: [`ActionUnits::Normalized`] maps [−1, 1] onto the
    /// action space ([`crate::task::BoxSpace::to_physical`]). The batch checks its rows in its
    /// own units; its envs are set alike, for their own `validate` and `step_into`.
    pub fn set_action_units(&mut self, units: ActionUnits) {
        self.units = units;
        for env in &mut self.envs {
            env.set_action_units(units);
        }
        let len = if units == ActionUnits::Normalized { self.envs.len() * self.act_len } else { 0 };
        self.mapped.resize(len, 0.0);
    }
    /// The envs (for inspection and snapshots).
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }
    /// Mutable access to the envs.
    pub fn envs_mut(&mut self) -> &mut [Env] {
        &mut self.envs
    }

    /// Resets the envs selected by `mask` (all when None). With a seed s, env i is seeded
    /// s + i (gymnasium's convention); without, each continues its own episode stream.
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>, obs: &mut [f32], infos: &mut [Info]) -> Result<()> {
        self.reset_with(seed, mask, &ResetOptions::default(), obs, infos)
    }

    /// The options are checked against every selected env before any of them resets: an option
    /// one of them refuses is an error that leaves the whole batch as it was.
    fn check_options(&self, mask: Option<&[bool]>, options: &ResetOptions) -> Result<()> {
        if *options == ResetOptions::default() {
            return Ok(());
        }
        for (i, env) in self.envs.iter().enumerate() {
            if mask.is_none_or(|m| m[i]) {
                env.check_options(options)?;
            }
        }
        Ok(())
    }

    /// [`BatchEnv::reset`] with options ([`Env::reset_with`]), the same for every env it resets.
    pub fn reset_with(
        &mut self,
        seed: Option<u64>,
        mask: Option<&[bool]>,
        options: &ResetOptions,
        obs: &mut [f32],
        infos: &mut [Info],
    ) -> Result<()> {
        let n = self.envs.len();
        check_len("obs", obs.len(), n * self.obs_len)?;
        check_len("infos", infos.len(), n)?;
        if let Some(m) = mask {
            check_len("reset_mask", m.len(), n)?;
        }
        // Env i resets with seed + i: a seed that would wrap past 2^64 − 1 would give env i the
        // seed of another episode (2^64 − 2 + 2 = 0).
        if let Some(s) = seed.filter(|&s| n > 0 && s.checked_add(n as u64 - 1).is_none()) {
            let most = u64::MAX - (n as u64 - 1);
            return Err(Error::Argument(ArgumentError::out_of_range("BatchEnv::reset", "seed", s as f64, 0.0, most as f64, "")));
        }
        self.check_options(mask, options)?;
        let ol = self.obs_len;
        let (envs, flags) = (&mut self.envs, &mut self.needs_reset);
        if matches!(self.threads, Threads::One) {
            // One thread: in the caller's thread, as `step` does (no pool is started at all).
            let mut result = Ok(());
            let it = envs.iter_mut().zip(flags.iter_mut()).zip(obs.chunks_mut(ol.max(1))).zip(infos.iter_mut());
            for (i, (((env, flag), o), info)) in it.enumerate() {
                if mask.is_some_and(|m| !m[i]) {
                    continue;
                }
                *flag = false;
                let r = env.reset_with(seed.map(|s| s.wrapping_add(i as u64)), options, o, info);
                if result.is_ok() {
                    result = r;
                }
            }
            return result;
        }
        let result = {
            let mut work = || {
                envs.par_iter_mut()
                    .zip(flags.par_iter_mut())
                    .zip(obs.par_chunks_mut(ol.max(1)))
                    .zip(infos.par_iter_mut())
                    .enumerate()
                    .map(|(i, (((env, flag), o), info))| {
                        if mask.is_some_and(|m| !m[i]) {
                            return Ok(());
                        }
                        *flag = false;
                        env.reset_with(seed.map(|s| s.wrapping_add(i as u64)), options, o, info).map_err(|e| (i, e))
                    })
                    .reduce(|| Ok(()), first_error)
            };
            match &self.threads {
                Threads::Pool(p) => p.install(work),
                _ => work(),
            }
        };
        result.map_err(|(_, e)| e)
    }

    /// Resets with one explicit seed per env (gymnasium's list of seeds).
    pub fn reset_seeds(&mut self, seeds: &[u64], mask: Option<&[bool]>, obs: &mut [f32], infos: &mut [Info]) -> Result<()> {
        self.reset_seeds_with(seeds, mask, &ResetOptions::default(), obs, infos)
    }

    /// [`BatchEnv::reset_seeds`] with options, the same for every env it resets.
    pub fn reset_seeds_with(
        &mut self,
        seeds: &[u64],
        mask: Option<&[bool]>,
        options: &ResetOptions,
        obs: &mut [f32],
        infos: &mut [Info],
    ) -> Result<()> {
        check_len("seeds", seeds.len(), self.envs.len())?;
        if let Some(m) = mask {
            check_len("reset_mask", m.len(), self.envs.len())?;
        }
        self.check_options(mask, options)?;
        let ol = self.obs_len;
        for (i, (env, (o, info))) in self.envs.iter_mut().zip(obs.chunks_mut(ol.max(1)).zip(infos.iter_mut())).enumerate() {
            if mask.is_some_and(|m| !m[i]) {
                continue;
            }
            self.needs_reset[i] = false;
            env.reset_with(Some(seeds[i]), options, o, info)?;
        }
        Ok(())
    }

    /// Steps every env. Envs whose previous step ended their episode are reset instead (their
    /// action is ignored; reward 0, not terminated, not truncated): gymnasium's NEXT_STEP
    /// autoreset. All actions are validated before any env moves; an error names the env.
    pub fn step(
        &mut self,
        actions: &[f64],
        obs: &mut [f32],
        rewards: &mut [f64],
        terminated: &mut [bool],
        truncated: &mut [bool],
        infos: &mut [Info],
    ) -> Result<()> {
        self.step_with(actions, obs, rewards, terminated, truncated, infos, None)
    }

    /// [`BatchEnv::step`] that calls `progress` with the envs stepped, between waves of about
    /// 10-40 ms, so that a long step can be stopped: an `Err` from it stops the step there and is
    /// returned, and every env then needs a reset (the envs stepped and those not are at
    /// different times). The same bits as [`BatchEnv::step`].
    #[allow(clippy::too_many_arguments)]
    pub fn step_with(
        &mut self,
        actions: &[f64],
        obs: &mut [f32],
        rewards: &mut [f64],
        terminated: &mut [bool],
        truncated: &mut [bool],
        infos: &mut [Info],
        progress: Option<crate::error::Progress<'_>>,
    ) -> Result<()> {
        let n = self.envs.len();
        let (ol, al) = (self.obs_len, self.act_len);
        check_len("actions", actions.len(), n * al)?;
        check_len("obs", obs.len(), n * ol)?;
        check_len("rewards", rewards.len(), n)?;
        check_len("terminated", terminated.len(), n)?;
        check_len("truncated", truncated.len(), n)?;
        check_len("infos", infos.len(), n)?;
        // Every row checked (and mapped, when normalised) once, in the batch's units, before
        // any env steps: an invalid one changes nothing. The rows of envs that reset at this
        // step (their episode ended at the last one) are checked too, though not applied.
        let units = self.units;
        for (i, env) in self.envs.iter().enumerate() {
            let row = &actions[i * al..(i + 1) * al];
            let checked = match units {
                ActionUnits::Physical => env.space().check_action(row, units),
                ActionUnits::Normalized => env.space().to_physical(row, units, &mut self.mapped[i * al..(i + 1) * al]),
            };
            let ready = || if self.needs_reset[i] { Ok(()) } else { env.check_ready() };
            checked.map_err(Error::from).and_then(|()| ready()).map_err(|e| in_env(i, e))?;
        }
        let actions = match self.units {
            ActionUnits::Physical => actions,
            ActionUnits::Normalized => &self.mapped[..],
        };
        let model = match self.envs.first() {
            Some(e) => e.model().clone(),
            None => return Ok(()),
        };
        // Envs step in packs of PACK consecutive ones (`sim::pack`): the same bits as one by one.
        let chunk = |c: usize,
                     envs: &mut [Env],
                     flags: &mut [bool],
                     a: &[f64],
                     o: &mut [f32],
                     r: &mut [f64],
                     te: &mut [bool],
                     tr: &mut [bool],
                     info: &mut [Info]|
         -> std::result::Result<(), (usize, Error)> {
            let base = c * PACK;
            let mut stepping = [false; PACK];
            let mut mass = [0.0; PACK];
            let mut lanes: [Option<(&mut State, Action<'_>)>; PACK] = Default::default();
            let mut first: std::result::Result<(), (usize, Error)> = Ok(());
            for (k, env) in envs.iter_mut().enumerate() {
                let i = base + k;
                if flags[k] {
                    flags[k] = false;
                    (r[k], te[k], tr[k]) = (0.0, false, false);
                    if let Err(e) = env.reset_into(None, &mut o[k * ol..(k + 1) * ol], &mut info[k]) {
                        first = first_error(first, Err((i, in_env(i, e))));
                    }
                    continue;
                }
                let (action, m) = env.action_of(&a[k * al..(k + 1) * al]);
                stepping[k] = true;
                mass[k] = m;
                lanes[k] = Some((&mut env.snap.sim, action));
            }
            let mut results: [Result<()>; PACK] = std::array::from_fn(|_| Ok(()));
            SCRATCH.with(|s| advance_pack(&model, &mut lanes, &mut results, &mut s.borrow_mut()));
            for (k, (env, advanced)) in envs.iter_mut().zip(results).enumerate() {
                if !stepping[k] {
                    continue;
                }
                let i = base + k;
                match env.end_step(advanced, mass[k], &mut o[k * ol..(k + 1) * ol], &mut info[k]) {
                    Ok((rew, term, trunc)) => {
                        (r[k], te[k], tr[k]) = (rew, term, trunc);
                        flags[k] = term || trunc;
                    }
                    Err(e) => first = first_error(first, Err((i, in_env(i, e)))),
                }
            }
            first
        };
        let (ac, oc) = (PACK * al, PACK * ol);
        let threads = &self.threads;
        // The chunks c0..c1 of the batch (`base` is c0's first env), in the caller's thread or
        // on the pool.
        let wave = |c0: usize,
                    envs: &mut [Env],
                    flags: &mut [bool],
                    actions: &[f64],
                    obs: &mut [f32],
                    rewards: &mut [f64],
                    terminated: &mut [bool],
                    truncated: &mut [bool],
                    infos: &mut [Info]|
         -> Result<()> {
            if matches!(threads, Threads::One) {
                // One thread: step in the caller's thread (no hand-off to a pool).
                let it = envs.chunks_mut(PACK).zip(flags.chunks_mut(PACK)).zip(actions.chunks(ac.max(1))).zip(obs.chunks_mut(oc.max(1)));
                let it = it.zip(rewards.chunks_mut(PACK).zip(terminated.chunks_mut(PACK)).zip(truncated.chunks_mut(PACK)));
                let it = it.zip(infos.chunks_mut(PACK));
                for (c, (((((e, f), a), o), ((r, te), tr)), info)) in it.enumerate() {
                    chunk(c0 + c, e, f, a, o, r, te, tr, info).map_err(|(_, e)| e)?;
                }
                return Ok(());
            }
            let mut work = || {
                envs.par_chunks_mut(PACK)
                    .zip(flags.par_chunks_mut(PACK))
                    .zip(actions.par_chunks(ac.max(1)))
                    .zip(obs.par_chunks_mut(oc.max(1)))
                    .zip(rewards.par_chunks_mut(PACK).zip(terminated.par_chunks_mut(PACK)).zip(truncated.par_chunks_mut(PACK)))
                    .zip(infos.par_chunks_mut(PACK))
                    .enumerate()
                    .map(|(c, (((((e, f), a), o), ((r, te), tr)), info))| chunk(c0 + c, e, f, a, o, r, te, tr, info))
                    .reduce(|| Ok(()), first_error)
            };
            let result = match threads {
                Threads::Pool(p) => p.install(work),
                _ => work(),
            };
            result.map_err(|(_, e)| e)
        };
        let packs = n.div_ceil(PACK);
        let Some(progress) = progress else {
            return wave(0, &mut self.envs, &mut self.needs_reset, actions, obs, rewards, terminated, truncated, infos);
        };
        // With a progress callback: waves of chunks, the callback asked between them (on the
        // caller's thread, where Python runs its signal handlers). A wave is sized to take
        // about 10-40 ms; the envs are independent, so the waves change no bit.
        let mut size = if self.wave_packs > 0 { self.wave_packs } else { self.threads.count().max(1) * 4 };
        let mut c0 = 0;
        while c0 < packs {
            let c1 = (c0 + size).min(packs);
            let (e0, e1) = (c0 * PACK, (c1 * PACK).min(n));
            let started = std::time::Instant::now();
            wave(
                c0,
                &mut self.envs[e0..e1],
                &mut self.needs_reset[e0..e1],
                &actions[e0 * al..e1 * al],
                &mut obs[e0 * ol..e1 * ol],
                &mut rewards[e0..e1],
                &mut terminated[e0..e1],
                &mut truncated[e0..e1],
                &mut infos[e0..e1],
            )?;
            if let Err(e) = progress((e1 - e0) as u64) {
                // Stopped between waves: the envs are at different times, so none is stepped
                // again before a reset (the next step is a `StateError::NotReset`).
                for env in &mut self.envs {
                    env.snap.ready = false;
                }
                return Err(e);
            }
            let ms = started.elapsed().as_secs_f64() * 1e3;
            if ms < 10.0 && c1 - c0 == size {
                size *= 2;
            } else if ms > 40.0 && size > 1 {
                size /= 2;
            }
            self.wave_packs = size;
            c0 = c1;
        }
        Ok(())
    }
}

/// Of two results of a parallel pass, the error of the lowest env index (so the error reported
/// never depends on the thread count), without collecting the results (no allocation).
fn first_error(
    a: std::result::Result<(), (usize, Error)>,
    b: std::result::Result<(), (usize, Error)>,
) -> std::result::Result<(), (usize, Error)> {
    match (a, b) {
        (Err(x), Err(y)) => Err(if x.0 <= y.0 { x } else { y }),
        (Err(x), Ok(())) | (Ok(()), Err(x)) => Err(x),
        (Ok(()), Ok(())) => Ok(()),
    }
}

fn check_len(what: &str, got: usize, expected: usize) -> Result<()> {
    if got != expected {
        return Err(Error::Action(ActionError::Shape { expected, got, layout: format!("buffer `{what}`") }));
    }
    Ok(())
}

/// `e` as the error of env `i` of the batch: a bad action wrapped with its env, a numerical
/// failure with the env in what failed.
fn in_env(i: usize, e: Error) -> Error {
    match e {
        Error::Action(e) => Error::Action(ActionError::InEnv { env: i, error: Box::new(e) }),
        Error::Numerical(NumericalError::NonFinite { time_s, what, value }) => {
            Error::Numerical(NumericalError::NonFinite { time_s, what: format!("env {i}: {what}"), value })
        }
        Error::Numerical(NumericalError::Unphysical { time_s, what, value }) => {
            Error::Numerical(NumericalError::Unphysical { time_s, what: format!("env {i}: {what}"), value })
        }
        other => other,
    }
}
