"""The episode loop that both backends of :mod:`softpneu.evaluation` drive: the local one in
the calling process, and :mod:`softpneu.cluster`'s Ray tasks, each over its own chunk of
episodes. Neither backend imports the other; both import this module.
"""

from __future__ import annotations

import copy
import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple, Union

import numpy as np

from ._softpneu import NativeEnv, NativeEvaluation, NativeResult, evaluation_limits
from .exceptions import ActionError, PolicyError

Policy = Union[str, Callable[[Any], Any], Any]

#: The most episodes and the most ``num_envs`` of one evaluation.
MAX_EPISODES, MAX_NUM_ENVS = evaluation_limits()


class MetricOptions(NamedTuple):
    """The metric settings of an evaluation (None: the default), as ``NativeEvaluation`` takes
    them by keyword."""

    tube_angle_deg: float | None
    tube_length_mm: float | None
    steady_fraction: float | None
    estimate_settle_s: float | None


@dataclass(frozen=True)
class Settings:
    """What every (policy, env) evaluation of a call shares."""

    episodes: int
    seed: int
    num_envs: int
    options: MetricOptions
    num_threads: int | None
    normalize_actions: bool


@dataclass
class Job:
    """One policy on one env (source and overrides as resolved for it)."""

    label: str
    name: str
    policy: Policy
    source: str
    overrides: list[str]
    own: str


def drive(native: NativeEvaluation, policy: Policy, pname: str, label: str, normalize: bool) -> NativeResult:
    """Runs every episode of ``native`` with ``policy`` (a baseline by name in Rust, anything
    else through :class:`Runner`) and returns the result; the one loop of the local and the
    Ray backends."""
    if isinstance(policy, str):
        native.run_baseline(policy)
    else:
        runner = Runner(policy, pname, label, native, NativeEnv.from_resolved(native.resolved_scenario()), normalize)
        while native.next_wave():
            obs = native.obs()
            runner.reset(obs)
            step = 0
            while True:
                actions = runner.act(obs, step)
                try:
                    obs, done = native.step(actions, runner.normalize)
                except ActionError as e:
                    raise runner.rejected(step, e) from e
                except Exception as e:
                    raise runner.fail(step, None, f"the env rejected the action: {e}") from e
                step += 1
                if done:
                    break
    return native.result(label, pname)


class Runner:
    """Calls a Python policy on a wave's observations and checks what it returns."""

    def __init__(self, policy: Any, name: str, env_id: str, native: NativeEvaluation, env: NativeEnv, normalize: bool):
        self.policy, self.name, self.env_id, self.native = policy, name, env_id, native
        self.predict = getattr(policy, "predict", None) if not isinstance(policy, type) else None
        self.batched = self.predict is not None or bool(getattr(policy, "batched", False))
        if self.predict is None and not callable(policy):
            raise PolicyError(
                f"policy {name!r}: not a callable, an object with predict(obs), nor a baseline name "
                f"(got {type(policy).__name__})"
            )
        # predict's keywords, from its signature once (calling it twice on a TypeError would
        # step a stateful agent twice).
        self.predict_kw: set[str] = set()
        if self.predict is not None:
            try:
                params = inspect.signature(self.predict).parameters.values()
                if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
                    self.predict_kw = {"state", "episode_start", "deterministic"}
                else:
                    self.predict_kw = {p.name for p in params} & {"state", "episode_start", "deterministic"}
            except (TypeError, ValueError):  # no signature (a builtin): SB3's convention
                self.predict_kw = {"deterministic"}
        self.state: Any = None
        self.episode_start: np.ndarray | None = None
        self.slots: list[Any] = []
        self.act_dim = len(env.action_space()[0])
        #: Whether the policy's actions are in [−1, 1] (the native evaluation maps them) or in
        #: physical units.
        self.normalize = bool(getattr(policy, "normalize_actions", normalize))

    def fail(self, step: int, rows: Sequence[int] | None, cause: str) -> PolicyError:
        first, n = self.native.wave_first, self.native.wave_len
        rows = list(range(n)) if rows is None else list(rows)
        episodes = [first + r for r in rows]
        if len(episodes) == 1:
            where = f"episode {episodes[0]} (seed {self.native.seed_of(episodes[0])})"
        else:
            where = f"episodes {episodes[0]}–{episodes[-1]} (seeds {self.native.seed_of(episodes[0])}–{self.native.seed_of(episodes[-1])})"
        err = PolicyError(f"policy {self.name!r} on {self.env_id}, {where}, step {step}: {cause}")
        err.policy, err.env_id, err.step = self.name, self.env_id, step
        err.episode = episodes[0]
        err.seed = self.native.seed_of(episodes[0])
        return err

    def reset(self, obs: np.ndarray) -> None:
        """Starts a wave: a fresh copy of a per-env policy for each of its episodes, reset."""
        if self.predict is not None:
            self.state, self.episode_start = None, np.ones(obs.shape[0], dtype=bool)
            return
        if self.batched:
            reset = getattr(self.policy, "reset", None)
            if callable(reset):
                try:
                    reset(obs)
                except Exception as e:
                    raise self.fail(0, None, f"reset raised {type(e).__name__}: {e}") from e
            return
        self.slots = []
        for i, row in enumerate(obs):
            try:
                slot = copy.deepcopy(self.policy)
            except Exception as e:
                raise self.fail(
                    0,
                    [i],
                    f"a per-env policy is copied (copy.deepcopy) for every episode so that envs do not share "
                    f"its state, and copying raised {type(e).__name__}: {e}; make it copyable, or batched",
                ) from e
            reset = getattr(slot, "reset", None)
            if callable(reset):
                try:
                    reset(row)
                except Exception as e:
                    raise self.fail(0, [i], f"reset raised {type(e).__name__}: {e}") from e
            self.slots.append(slot)

    def _call(self, obs: np.ndarray) -> Any:
        if self.predict is not None:
            kw: dict[str, Any] = {}
            if "state" in self.predict_kw:
                kw["state"] = self.state
            if "episode_start" in self.predict_kw:
                kw["episode_start"] = self.episode_start
            if "deterministic" in self.predict_kw:
                kw["deterministic"] = True
            out = self.predict(obs, **kw)
            self.episode_start = np.zeros(obs.shape[0], dtype=bool)
            if isinstance(out, tuple):
                if len(out) > 1:
                    self.state = out[1]
                return out[0]
            return out
        return self.policy(obs)

    def act(self, obs: np.ndarray, step: int) -> np.ndarray:
        n = obs.shape[0]
        shape = (n, self.act_dim)
        if self.batched:
            try:
                raw = self._call(obs)
            except Exception as e:
                raise self.fail(step, None, f"raised {type(e).__name__}: {e}") from e
            a = self._array(raw, step, None)
            if a.shape != shape:
                raise self.fail(step, None, f"returned an action of shape {a.shape}, expected {shape}")
        else:
            a = np.empty(shape, dtype=np.float64)
            for i in range(n):
                try:
                    raw = self.slots[i](obs[i])
                except Exception as e:
                    raise self.fail(step, [i], f"raised {type(e).__name__}: {e}") from e
                row = self._array(raw, step, [i])
                if row.shape != (self.act_dim,):
                    raise self.fail(step, [i], f"returned an action of shape {row.shape}, expected ({self.act_dim},)")
                a[i] = row
        return np.ascontiguousarray(a)

    def rejected(self, step: int, e: ActionError) -> PolicyError:
        """The native evaluation's refusal of a step's actions (NaN/inf, out of range) as the
        policy's error, at the episode of the row it names."""
        row = e.env
        message = str(e).removeprefix(f"env {row}: ") if row is not None else str(e)
        return self.fail(step, None if row is None else [int(row)], message)

    def _array(self, raw: Any, step: int, rows: Sequence[int] | None) -> np.ndarray:
        try:
            a = np.asarray(raw)
            if a.dtype.kind == "c":
                raise TypeError(f"complex dtype {a.dtype} (the imaginary part would be dropped)")
            return a.astype(np.float64)
        except (TypeError, ValueError) as e:
            raise self.fail(step, rows, f"returned {type(raw).__name__}, not an array of real numbers ({e})") from e
