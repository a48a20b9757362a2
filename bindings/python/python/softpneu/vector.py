"""A native ``gymnasium.vector.VectorEnv``: all envs stepped in Rust (rayon) with the GIL released."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _augment, _config
from ._softpneu import NativeBatch, env_specs, evaluation_limits
from .exceptions import StateError

#: The most envs one vector env holds (the same limit as an evaluation's ``num_envs``).
MAX_NUM_ENVS = evaluation_limits()[1]
#: The largest ``num_envs`` of a native vector env the arguments accept (2**40); below it, the
#: memory available decides (a ``ResourceError`` names the memory a count would need).
MAX_VECTOR_ENVS = 2**40


class SoftpneuVectorEnv(VectorEnv):
    """``num_envs`` softpneu envs over one shared model, stepped together in Rust.

    Autoreset is gymnasium's ``NEXT_STEP``: the step after an episode ends resets that env (its
    action is ignored; reward 0, not terminated, not truncated). ``reset(seed=s)`` seeds env i
    with s + i, or pass a list of seeds; ``options={"reset_mask": mask}`` resets only some envs.
    ``infos`` are dicts of arrays with ``_key`` masks. Results equal ``num_envs`` single envs
    seeded the same way, bit for bit, whatever ``num_threads``.

    ``scenario``, ``action_mode``, ``normalize_actions``, ``normalize_observations``,
    ``clip_actions``, ``privileged_info``, ``history`` and ``last_action`` are the single env's
    arguments (the history restarts at each env's autoreset) (``help(softpneu.envs.SoftpneuEnv)``). The
    episode length is the scenario's (``max_episode_steps`` says how many steps); a
    ``max_episode_steps`` argument can only shorten it.

    ``num_threads``: the threads stepping the envs, 1 to ``softpneu.MAX_THREADS`` (1 steps in
    the caller's thread and starts no pool; k > 1 a pool of this env's own). None (the default):
    inside a Ray worker the CPUs Ray assigned to that task or actor, elsewhere one thread per
    core (rayon's global pool). ``vec.num_threads`` says how many it uses.

    It pickles (and ``copy.deepcopy``s): the copy carries the resolved scenario (no file is read
    again) and every env's complete state, and continues bit for bit; a default ``num_threads``
    is resolved again where it is unpickled (a Ray worker's CPUs).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    #: The built-in scenario; set on each registered env's vector class (below).
    _SCENARIO: str | None = None
    #: The registered id (a scenario file or overrides must keep its robot and task).
    _ID: str | None = None

    def __init__(
        self,
        num_envs: int = 1,
        scenario: _config.ScenarioArg = None,
        action_mode: str | None = None,
        render_mode: str | None = None,
        normalize_actions: bool = True,
        normalize_observations: bool | None = None,
        num_threads: int | None = None,
        max_episode_steps: int | None = None,
        clip_actions: bool = False,
        privileged_info: bool = False,
        history: int = 1,
        last_action: bool = False,
    ):
        if render_mode is not None:
            raise _config.invalid_argument(
                "make_vec",
                "render_mode",
                f"{render_mode!r}: the native vector env does not render; use single envs for pictures",
            )
        # No fixed cap: the native batch refuses a count whose envs and buffers would not fit in
        # the memory available (ResourceError naming `num_envs` and the memory it needs).
        num_envs = _config.integer("make_vec", "num_envs", num_envs, 1, MAX_VECTOR_ENVS)
        self._num_threads_arg = None if num_threads is None else _config.threads("make_vec", num_threads)
        num_threads = _config.threads("make_vec", num_threads)
        source, overrides = _config.resolve(
            type(self).__name__, self._SCENARIO, scenario, action_mode, normalize_observations
        )
        env = (self._ID, self._SCENARIO) if self._ID is not None and self._SCENARIO is not None else None
        self._native = NativeBatch(source, num_envs, overrides, num_threads, env)
        if max_episode_steps is not None:
            # make_vec passes the registered time limit. Like gym.make's TimeLimit over a single
            # env, it can only shorten the episode: a scenario whose `task.episode_s` is shorter
            # keeps its own length (the registered limit is the default scenario's).
            steps = _config.integer("make_vec", "max_episode_steps", max_episode_steps, 1, 2**63 - 1)
            dt = self._native.control_period_s
            if steps < round(self._episode_s(source, overrides) / dt):
                overrides = overrides + [f"task.episode_s={steps * dt!r}"]
                self._native = NativeBatch(source, num_envs, overrides, num_threads, env)
        for name, flag in (
            ("normalize_actions", normalize_actions),
            ("clip_actions", clip_actions),
            ("privileged_info", privileged_info),
        ):
            _config.flag("make_vec", name, flag)
        self._clip = bool(clip_actions)
        self._privileged = bool(privileged_info)
        #: The names of ``privileged()``'s columns, in order.
        self.privileged_names = self._native.privileged_names()
        #: Steps per episode: the scenario's ``task.episode_s`` over its control period (each
        #: env truncates there; the ids are registered without a time limit of their own).
        self.max_episode_steps = int(self._native.episode_steps)
        self._history = _augment.check("make_vec", history, last_action)
        self.num_envs = num_envs
        self._normalize_actions = bool(normalize_actions)
        self._setup()
        self._closed = False
        self._seeded = False

    def _setup(self) -> None:
        """Spaces and names from the native batch (after construction and unpickling)."""
        normalize_actions = self._normalize_actions
        low, high, names, _ = self._native.action_space()
        self._actions = _config.ActionForm(low, high, normalize_actions)
        self._native.normalize = normalize_actions
        self.single_action_space = self._actions.space()
        olow, ohigh, onames, _ = self._native.observation_space()
        self.single_observation_space = spaces.Box(
            np.asarray(olow, np.float32), np.asarray(ohigh, np.float32), dtype=np.float32
        )
        act = self.single_action_space
        self._augment = _augment.Augment(*self._history, self.num_envs, len(olow), act.shape[0])
        self._ended = np.zeros(self.num_envs, dtype=bool)
        if self._augment.active:
            aug_low, aug_high = self._augment.bounds(olow, ohigh, act.low, act.high)
            self.single_observation_space = spaces.Box(aug_low, aug_high, dtype=np.float32)
        onames = self._augment.names(onames, names)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_names, self.observation_names = names, onames
        #: Where each block of one env's observation sits, by name → ``slice`` along the last
        #: axis (``obs[:, layout["pose"]]``); see ``SoftpneuEnv.obs_layout``.
        self.obs_layout = self._augment.layout(self._native.obs_layout(), len(olow), act.shape[0])
        self.render_mode = None
        # Stepping from several threads at once is serialised (the native batch releases the
        # GIL while it steps; a second caller waits instead of failing with "Already borrowed").
        self._lock = threading.Lock()

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._check_open()
        mask = None
        options = dict(options or {})
        if "reset_mask" in options:
            mask = _reset_mask(options.pop("reset_mask"), self.num_envs)
        # The other options are the single env's, applied alike to every env this call resets.
        kwargs = _config.reset_options(options, self._native.robot)
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise _config.invalid_argument("reset", "seed", f"{len(seed)} seeds for {self.num_envs} envs")
            seeds = [_config.seed("reset", s) for s in seed]
            with self._lock:
                obs, infos = self._native.reset(seeds=seeds, mask=mask, **kwargs)
        else:
            if seed is None and not self._seeded:
                # Env i takes seed + i, which must not pass 2**64 - 1.
                drawn = int(np.random.SeedSequence().generate_state(1, np.uint64)[0])
                seed = drawn % (_config.MAX_SEED - self.num_envs + 2)
            seed = None if seed is None else _config.seed("reset", seed)
            with self._lock:
                obs, infos = self._native.reset(seed=seed, mask=mask, **kwargs)
        self._seeded = True
        self._add_privileged(infos)
        if self._augment.active:
            obs = self._augment.reset(obs, mask)
        self._ended[slice(None) if mask is None else mask] = False
        return obs, infos

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        self._check_open()
        if self._clip:
            actions = self._actions.clip(actions, self.action_space)
        # The native batch checks every env's action (NaN/inf, range: typed errors naming the
        # env and the entry) and maps it from [-1, 1], before any env steps.
        a = self._actions.as_float64(actions, self.action_space.shape)
        with self._lock:
            out = self._native.step(a)
        self._add_privileged(out[4])
        if self._augment.active:
            # Gymnasium's NEXT_STEP autoreset: an env whose episode ended at the last step was
            # reset by this one, its observation a new episode's first.
            obs = self._augment.step(out[0], np.asarray(actions, np.float32), self._ended)
            out = (obs, *out[1:])
        self._ended = np.logical_or(out[2], out[3])
        return out

    def privileged(self) -> np.ndarray:
        """Every env's privileged information, (num_envs, len(privileged_names)) float64 (see
        ``softpneu.envs.SoftpneuEnv.privileged``)."""
        self._check_open()
        with self._lock:
            return self._native.privileged()

    def _add_privileged(self, infos: dict[str, Any]) -> None:
        if self._privileged:
            infos["privileged"] = self._native.privileged()
            infos["_privileged"] = np.ones(self.num_envs, dtype=bool)

    @staticmethod
    def _episode_s(source: str, overrides: list[str]) -> float:
        from ._softpneu import NativeEnv

        env = NativeEnv(source, overrides)
        return env.episode_steps * env.control_period_s

    @property
    def num_threads(self) -> int:
        """The threads stepping the envs (one per core for rayon's global pool)."""
        return self._native.num_threads

    # Pickling and deepcopy: the resolved scenario (a copy never re-reads a file that may have
    # changed or gone, and a Ray worker needs none), every env's complete state, and the rest of
    # the Python attributes (spaces, seeding, spec) as they are.
    def __getstate__(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("_native", "_lock")}
        d["_native_state"] = (
            self._native.resolved_scenario(),
            self._native.num_envs,
            self._native.get_state(),
        )
        return d

    def __setstate__(self, d: dict[str, Any]) -> None:
        d = dict(d)
        scenario, num_envs, state = d.pop("_native_state")
        self.__dict__.update(d)
        threads = _config.threads("make_vec", self._num_threads_arg)
        self._native = NativeBatch.from_resolved(scenario, num_envs, threads)
        self._native.set_state(state)
        self._native.normalize = self._normalize_actions
        self._lock = threading.Lock()

    def close_extras(self, **kwargs: Any) -> None:
        self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise StateError("the vector env is closed")


def _reset_mask(value: Any, n: int) -> np.ndarray:
    """``options["reset_mask"]``: n booleans (a bool array, or integers or floats that are each
    0 or 1); anything else, NaN included, would reset envs the caller did not mean to."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise _config.invalid_argument("reset", "options['reset_mask']", f"{value!r}: expected {n} booleans") from None
    if raw.shape != (n,):
        raise _config.invalid_argument("reset", "options['reset_mask']", f"shape {raw.shape}, expected ({n},)")
    if raw.dtype.kind != "b" and not (raw.dtype.kind in "iuf" and np.all((raw == 0) | (raw == 1))):
        raise _config.invalid_argument(
            "reset", "options['reset_mask']", f"{raw.tolist()!r}: expected booleans (or entries 0 and 1)"
        )
    return raw.astype(bool)


def _vector(name: str, scenario: str, env_id: str) -> type[SoftpneuVectorEnv]:
    return type(
        name,
        (SoftpneuVectorEnv,),
        {"_SCENARIO": scenario, "_ID": env_id, "__doc__": f"Native vector env of {scenario}.toml."},
    )


# One vector class per registered env (``{class}Vector``, the registry's vector entry point).
for _spec in env_specs():
    _name = f"{_spec['class']}Vector"
    globals()[_name] = _vector(_name, _spec["scenario"], _spec["id"])
