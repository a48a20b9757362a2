"""Stable-Baselines3 glue: the native vector env as an SB3 ``VecEnv``, and agents trained under
``VecNormalize`` as :func:`softpneu.compare` takes them.

Needs ``pip install stable-baselines3`` (``import softpneu`` does not import it; this module
does, and raises an ``ImportError`` saying so where it is missing)::

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    import softpneu
    from softpneu.sb3 import NormalizedAgent, make_vec_env

    torch.set_num_threads(1)  # torch's default thread count starves the simulator
    venv = VecNormalize(VecMonitor(make_vec_env("softpneu/ExtenSA-Reach-v1", num_envs=8, seed=0)))
    agent = PPO("MlpPolicy", venv, seed=0).learn(200_000)
    softpneu.compare({"ppo": NormalizedAgent(agent, venv), "ff": "model-ff"}, ["ExtenSA-Reach-v1"])

:class:`SoftpneuVecEnv` steps all envs in Rust in one call (no Python env objects, no
subprocesses) and gives SB3's semantics: ``step`` returns the next episode's first observation
for an env whose episode ended, with the last one in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]``; ``seed(s)`` seeds env i with ``s + i`` at the next
``reset()``. Its episodes are those of ``num_envs`` single envs (``gymnasium.make``) under SB3's
``DummyVecEnv`` seeded the same way, bit for bit (``tests/rl/test_sb3.py``).
"""

from __future__ import annotations

import copy
import os
import pickle
import time
from collections.abc import Iterable
from typing import Any, Callable, cast

import numpy as np

try:
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import VecEnv, VecNormalize
except ImportError as e:  # pragma: no cover - exercised by tests/python/test_sb3_optional.py
    raise ImportError(
        "softpneu.sb3 needs Stable-Baselines3: `pip install stable-baselines3` (softpneu itself imports without it)"
    ) from e

import gymnasium as gym

from . import _config
from .vector import SoftpneuVectorEnv

__all__ = ["NormalizedAgent", "SoftpneuVecEnv", "make_vec_env"]


class SoftpneuVecEnv(VecEnv):
    """A softpneu native vector env (:class:`softpneu.SoftpneuVectorEnv`) as an SB3 ``VecEnv``.

    Parameters
    ----------
    venv : SoftpneuVectorEnv
        What ``gymnasium.make_vec("softpneu/…", num_envs=n)`` returns (or :func:`make_vec_env`).
    info_keys : iterable of str, optional
        The ``info`` entries copied into each env's info dict at every step (default: all of
        them, as single envs give them; ``()`` for none, which saves a little time per step).
        ``terminal_observation`` and ``TimeLimit.truncated`` are always there.

    Attributes
    ----------
    native_seconds : float
        Wall time spent in the native vector env's ``step`` and ``reset`` (the simulator, with
        the mapping of actions onto physical units), since construction: divided by a training
        run's wall time, the share of time in the simulator.

    Notes
    -----
    Autoreset is SB3's: an env whose episode ends in a ``step`` is reset within that step; the
    returned observation is the new episode's first, the last one is in
    ``infos[i]["terminal_observation"]``, and ``infos[i]["TimeLimit.truncated"]`` says whether
    the episode was cut by its time limit (softpneu's tasks never terminate, so every episode
    end is a truncation: bootstrapping algorithms must use this flag). The next episode of env i
    continues env i's own stream (a masked reset without a seed), exactly as a single env's
    ``reset()`` does after its first seeded one.

    ``get_attr`` serves what every env shares (``render_mode``, ``observation_space``,
    ``action_space``, ``physical_action_space``, ``action_names``, ``observation_names``,
    ``dt``, ``spec``, ``metadata``; another name raises ``AttributeError``, as SB3's contract
    has it); ``set_attr`` and ``env_method`` raise an
    ``InvalidArgumentError``: the envs are Rust objects stepped together, with no per-env Python
    object to set or call. The native env does not render (use a single env for pictures);
    ``env_is_wrapped`` is False for every env (wrap the ``VecEnv`` in ``VecMonitor`` for
    episode statistics, not each env in ``Monitor``).
    """

    #: The attributes ``get_attr`` serves (each the same for every env).
    SHARED_ATTRS = (
        "render_mode",
        "observation_space",
        "action_space",
        "physical_action_space",
        "action_names",
        "observation_names",
        "dt",
        "spec",
        "metadata",
    )

    def __init__(self, venv: SoftpneuVectorEnv, info_keys: Iterable[str] | None = None):
        native = getattr(venv, "unwrapped", venv)
        if not isinstance(native, SoftpneuVectorEnv):
            raise _config.invalid_argument(
                "SoftpneuVecEnv",
                "venv",
                f"{type(venv).__name__}, expected softpneu's native vector env "
                '(gymnasium.make_vec("softpneu/…", num_envs=n))',
            )
        if native is not venv:
            raise _config.invalid_argument(
                "SoftpneuVecEnv",
                "venv",
                f"a wrapped vector env ({type(venv).__name__}); pass the native env itself: its "
                "gymnasium wrappers would be bypassed (use SB3's VecEnvWrappers on this VecEnv instead)",
            )
        self.venv = native
        self.info_keys = None if info_keys is None else tuple(info_keys)
        self._actions: np.ndarray | None = None
        self.native_seconds = 0.0
        low, high, _, _ = native._native.action_space()
        self._physical_action_space = gym.spaces.Box(
            np.asarray(low, np.float64), np.asarray(high, np.float64), dtype=np.float64
        )
        super().__init__(native.num_envs, native.single_observation_space, native.single_action_space)

    # -- the VecEnv interface ---------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Resets every env (with the seeds of the last ``seed()``, once); returns the observations."""
        options = [o for o in self._options if o]
        if options:
            raise _config.invalid_argument(
                "reset", "options", f"{options[0]!r}: the native vector env takes no per-env reset options"
            )
        seeds = list(self._seeds)
        t0 = time.perf_counter()
        given = np.array([s is not None for s in seeds], dtype=bool)
        if given.all():
            obs, infos = self.venv.reset(seed=[int(s) for s in seeds])
        elif not given.any():
            obs, infos = self.venv.reset()
        else:
            # Some envs seeded, the others continuing their own streams.
            self.venv.reset(seed=[int(s) if s is not None else 0 for s in seeds], options={"reset_mask": given})
            obs, infos = self.venv.reset(options={"reset_mask": ~given})
        self.native_seconds += time.perf_counter() - t0
        self.reset_infos = self._split(infos, range(self.num_envs))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise _config.invalid_argument("step_wait", "actions", "no actions: call step_async(actions) first")
        actions, self._actions = self._actions, None
        t0 = time.perf_counter()
        obs, rewards, terminated, truncated, infos = self.venv.step(actions)
        self.native_seconds += time.perf_counter() - t0
        dones = terminated | truncated
        out = self._split(infos, range(self.num_envs))
        for i, info in enumerate(out):
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if dones.any():
            ended = np.flatnonzero(dones)
            for j in ended:
                out[j]["terminal_observation"] = obs[j].copy()
            # The ended envs start their next episodes now (SB3), not at the next step (gymnasium).
            t0 = time.perf_counter()
            obs, reset = self.venv.reset(options={"reset_mask": dones})
            self.native_seconds += time.perf_counter() - t0
            for j, info in zip(ended, self._split(reset, ended)):
                self.reset_infos[j] = info
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The attribute ``attr_name`` of each env in ``indices`` (see :attr:`SHARED_ATTRS`)."""
        values: dict[str, Callable[[], Any]] = {
            "render_mode": lambda: None,
            "observation_space": lambda: self.venv.single_observation_space,
            "action_space": lambda: self.venv.single_action_space,
            "physical_action_space": lambda: self._physical_action_space,
            "action_names": lambda: list(self.venv.action_names),
            "observation_names": lambda: list(self.venv.observation_names),
            "dt": lambda: self.venv._native.control_period_s,
            "spec": lambda: getattr(self.venv, "spec", None),
            "metadata": lambda: dict(self.venv.metadata),
        }
        if attr_name not in values:
            # An AttributeError, as SB3's VecEnv contract has it (``has_attr`` relies on it).
            raise AttributeError(
                f"get_attr: `attr_name` = {attr_name!r}: the native envs share only {list(self.SHARED_ATTRS)}"
            )
        return [values[attr_name]() for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise _config.invalid_argument(
            "set_attr",
            "attr_name",
            f"{attr_name!r}: the native envs are Rust objects with no per-env Python attributes to set "
            "(change the scenario with make_vec(..., scenario={...}) instead)",
        )

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        raise _config.invalid_argument(
            "env_method",
            "method_name",
            f"{method_name!r}: the native envs are stepped together in Rust and have no per-env Python "
            "objects whose methods could be called (use single envs, gymnasium.make, for that)",
        )

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # -- helpers ---------------------------------------------------------------------------

    def _split(self, infos: dict[str, Any], rows: Iterable[int]) -> list[dict[str, Any]]:
        """The native dict-of-arrays infos as one dict per env (of ``rows``), masks dropped."""
        keys = [k for k in infos if not k.startswith("_")]
        if self.info_keys is not None:
            keys = [k for k in keys if k in self.info_keys]
        out = []
        for i in rows:
            d: dict[str, Any] = {}
            for k in keys:
                mask = infos.get("_" + k)
                if mask is None or mask[i]:
                    v = infos[k][i]
                    d[k] = v.item() if isinstance(v, np.generic) else v
            out.append(d)
        return out


def make_vec_env(
    env_id: str,
    num_envs: int = 8,
    *,
    seed: int | None = None,
    info_keys: Iterable[str] | None = None,
    **kwargs: Any,
) -> SoftpneuVecEnv:
    """``gymnasium.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point", **kwargs)``
    as a :class:`SoftpneuVecEnv`.

    Parameters
    ----------
    env_id : str
        A registered id (``"softpneu/ExtenSA-Reach-v1"``; the ``softpneu/`` prefix may be left out).
    num_envs : int
        Envs stepped together in Rust.
    seed : int, optional
        If given, ``seed(seed)``: env i is reset with ``seed + i`` at the first ``reset()``.
    info_keys : iterable of str, optional
        See :class:`SoftpneuVecEnv`.
    **kwargs
        The native vector env's arguments: ``scenario``, ``action_mode``, ``normalize_actions``,
        ``num_threads`` (threads stepping the envs; 1 keeps everything in the caller's thread,
        which is what one training process per core wants) and ``max_episode_steps``.
    """
    if not isinstance(env_id, str):
        raise _config.invalid_argument("make_vec_env", "env_id", f"{type(env_id).__name__} {env_id!r}, expected a str")
    if "/" not in env_id and ":" not in env_id:
        env_id = "softpneu/" + env_id
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    env = SoftpneuVecEnv(cast(SoftpneuVectorEnv, venv), info_keys=info_keys)
    if seed is not None:
        env.seed(_config.seed("make_vec_env", seed))
    return env


class NormalizedAgent:
    """An agent trained under SB3's ``VecNormalize``, acting on raw observations.

    ``softpneu.compare`` and ``softpneu.evaluate`` feed a policy the env's raw observations;
    an agent trained under ``VecNormalize`` expects them normalised with the statistics it was
    trained with. This wrapper applies that normalisation with the statistics frozen when it is
    made (a copy: further training does not change them) and calls ``agent.predict``.

    Parameters
    ----------
    agent : object with ``predict``
        The trained agent (``PPO``, ``SAC``, … or anything with SB3's ``predict``).
    normalization : VecNormalize or path
        The ``VecNormalize`` the agent was trained under, or the file ``VecNormalize.save`` wrote.

    Examples
    --------
    >>> venv = VecNormalize(make_vec_env("ExtenSA-Reach-v1", 8, seed=0))  # doctest: +SKIP
    >>> agent = PPO("MlpPolicy", venv).learn(200_000)  # doctest: +SKIP
    >>> softpneu.compare({"ppo": NormalizedAgent(agent, venv)}, ["ExtenSA-Reach-v1"])  # doctest: +SKIP
    """

    def __init__(self, agent: Any, normalization: VecNormalize | str | os.PathLike[str]):
        if not callable(getattr(agent, "predict", None)):
            raise _config.invalid_argument(
                "NormalizedAgent", "agent", f"{type(agent).__name__} has no predict(obs): expected an SB3 agent"
            )
        if isinstance(normalization, (str, os.PathLike)):
            # What VecNormalize.load does before attaching an env (the env is not needed here).
            with open(normalization, "rb") as f:
                normalization = pickle.load(f)
        if not isinstance(normalization, VecNormalize):
            raise _config.invalid_argument(
                "NormalizedAgent",
                "normalization",
                f"{type(normalization).__name__}, expected the VecNormalize the agent was trained under or its file",
            )
        if isinstance(normalization.obs_rms, dict):
            raise _config.invalid_argument(
                "NormalizedAgent", "normalization", "dict observations: softpneu's observations are one Box"
            )
        self.agent = agent
        self.norm_obs = bool(normalization.norm_obs)
        self.obs_rms: RunningMeanStd = copy.deepcopy(normalization.obs_rms)
        self.clip_obs = float(normalization.clip_obs)
        self.epsilon = float(normalization.epsilon)
        self.__name__ = type(agent).__name__

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` normalised as ``VecNormalize.normalize_obs`` does with the frozen statistics."""
        obs = np.asarray(obs)
        if not self.norm_obs:
            return obs
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        out: np.ndarray = np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)
        return out

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """``agent.predict`` on the normalised observations."""
        out: tuple[np.ndarray, Any] = self.agent.predict(
            self.normalize(observation), state=state, episode_start=episode_start, deterministic=deterministic
        )
        return out
