"""softpneu: pneumatic soft robot arms (ExtenSA, BHA) as gymnasium environments.

``import softpneu`` registers the environments under the ``softpneu/`` namespace::

    import gymnasium as gym
    import softpneu  # noqa: F401

    env = gym.make("softpneu/ExtenSA-Reach-v1")
    envs = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=64)  # native, stepped in Rust

Each task is registered at the paper's 10 ms control period (``ExtenSA-Reach-v1``, ...) and at
100 ms (``ExtenSA-Reach-100ms-v0``, ...), where standard RL algorithms learn more easily.
``softpneu.normalized_score(env_id, episode_return)`` puts a return on the scale where the
zero action scores 0 and the best paper baseline 1 (``env.spec.reward_threshold`` is that
baseline's return); ``info["is_success"]`` says whether a step meets the task's criterion.

``softpneu.evaluate`` and ``softpneu.compare`` put a controller or agent next to the papers'
baselines on the same episodes (see ``softpneu.evaluation``); ``softpneu.sweep`` does so over
a grid of scenario overrides. All three run on a Ray cluster with ``backend="ray"`` (see
``softpneu.cluster``; Ray is imported only then).
"""

from __future__ import annotations

from typing import Any, cast

from gymnasium.envs.registration import register, registry

from . import baselines, cluster, evaluation, exceptions
from ._softpneu import __version__, builtin_scenario, builtin_scenarios, env_specs, retired_envs
from ._softpneu import normalized_score as _normalized_score
from .envs import (
    BHACompliant,
    BHACompliant100ms,
    BHAReach,
    BHAReach100ms,
    ExtenSAEstimate,
    ExtenSAEstimate100ms,
    ExtenSAHold,
    ExtenSAHold100ms,
    ExtenSAReach,
    ExtenSAReach100ms,
    ExtenSATrack,
    ExtenSATrack100ms,
    SoftpneuEnv,
)
from .evaluation import MAX_THREADS, Comparison, EvaluationResult, Sweep, batched, compare, evaluate, sweep
from .fitting import fit
from .render import record_episode, save_gif
from .vector import SoftpneuVectorEnv

#: The registered ids (``"softpneu/ExtenSA-Reach-v1"``, ...) → (env class name in
#: ``softpneu.envs``, steps per episode of the built-in scenario), from the Rust registry
#: (``softpneu::envs::registry::ENVS``).
ENVS: dict[str, tuple[str, int]] = {s["full_id"]: (s["class"], s["max_episode_steps"]) for s in env_specs()}

#: Per registered id: its score anchors (``zero_return``, ``best_baseline``, ``best_return``: the
#: mean returns of the zero action and of the best paper baseline on the reference episodes),
#: its pinned dynamics ``digest``, ``control_period_s`` and ``episode_s``.
SPECS: dict[str, dict[str, object]] = {s["full_id"]: s for s in env_specs()}


#: Domain-randomisation presets for sim-to-real work: scenario overrides (pass one as
#: ``scenario=`` to ``gym.make``, ``make_vec`` or ``softpneu.evaluate``) that draw, per episode,
#: the values an experimenter knows least well on a rebuilt rig of each robot, around the
#: twin's own. The ranges are chosen, not identified (docs/rl.md gives the reasons); the draws
#: are in ``privileged()`` (``privileged_info=True``) for an asymmetric critic.
RANDOMIZATION: dict[str, dict[str, dict[str, list[float]]]] = {
    "extensa": {
        "arm.effective_area_cm2": {"uniform": [15.8, 17.4]},
        "arm.stiffness_compression_n_m": {"uniform": [460.0, 620.0]},
        "arm.damping_n_s_m": {"log_uniform": [0.6, 2.2]},
        "arm.loss_factor": {"uniform": [0.05, 0.2]},
        "tube.length_m": {"uniform": [1.8, 2.2]},
        "valve.sonic_conductance_dm3_s_bar": {"uniform": [0.255, 0.345]},
        "controller.deadzone_kpa": {"uniform": [1.5, 2.5]},
        "pressure_sensor.noise_std_kpa": {"uniform": [0.15, 0.6]},
    },
    "bha": {
        "arm.effective_area_cm2": {"uniform": [16.6, 18.4]},
        "arm.stiffness_compression_n_m": {"uniform": [340.0, 460.0]},
        "arm.damping_n_s_m": {"log_uniform": [4.0, 14.0]},
        "tube.length_m": {"uniform": [1.2, 1.8]},
        "proportional_valve.lag_s": {"uniform": [0.06, 0.1]},
        "cable_sensor.delay_s": {"uniform": [0.02, 0.06]},
        "pressure_sensor.noise_std_kpa": {"uniform": [0.25, 1.0]},
    },
}


def normalized_score(env_id: str, episode_return: float) -> float:
    """``episode_return`` on the id's normalised scale: 0 is the zero action's mean return on
    the reference episodes, 1 the best paper baseline's (``SPECS[env_id]["best_baseline"]``),
    affine in between and beyond. ``env_id`` with or without the ``softpneu/`` namespace; an
    ``UnknownArgumentChoiceError`` for an unknown id (a retired one names its successor)."""
    import numbers

    import numpy as np

    from . import _config

    if not isinstance(env_id, str):
        raise _config.invalid_argument(
            "normalized_score", "env_id", f"{type(env_id).__name__} {env_id!r}, expected a str"
        )
    is_real = isinstance(episode_return, numbers.Real) or (
        hasattr(episode_return, "dtype")
        and getattr(episode_return, "shape", None) == ()
        and episode_return.dtype.kind in "iuf"
    )
    if not is_real or isinstance(episode_return, (bool, np.bool_)):
        raise _config.invalid_argument(
            "normalized_score",
            "episode_return",
            f"{type(episode_return).__name__} {episode_return!r}, expected a real number",
        )
    try:
        value = float(episode_return)
    except OverflowError:
        raise _config.invalid_argument(
            "normalized_score", "episode_return", f"{repr(episode_return)[:40]}… is beyond a float's range"
        ) from None
    return _normalized_score(env_id, value)


def obs_layout(env_id: str, **kwargs: Any) -> dict[str, slice]:
    """Where each block of ``env_id``'s observation sits, by name → ``slice``
    (``obs[..., layout["pose"]]``): the ``obs_layout`` of ``gym.make(env_id, **kwargs)``, for a
    policy written without an env at hand. ``env_id`` with or without the ``softpneu/``
    namespace; ``kwargs`` are the env's (``scenario``, ``history``, ``last_action``, ...)."""
    import gymnasium as gym

    full = env_id if "/" in str(env_id) else f"softpneu/{env_id}"
    env = gym.make(full, **kwargs)
    try:
        return dict(cast(SoftpneuEnv, env.unwrapped).obs_layout)
    finally:
        env.close()


def _retired(successor: str, why: str, **_: object) -> None:
    """The entry point of a retired id whose successor has another name (gymnasium itself
    points a retired version at the newest of its name)."""
    from . import _config

    raise _config.invalid_argument("gymnasium.make", "id", f"retired: {why}; use {successor}")


# No time limit in the registry: every env truncates at its scenario's `task.episode_s` itself,
# so a scenario override of the episode length holds in gym.make, make_vec and the SB3 helpers
# as in softpneu.evaluate; `env.spec.max_episode_steps` says the length.
for _spec in env_specs():
    if _spec["full_id"] not in registry:
        register(
            id=_spec["full_id"],
            entry_point=f"softpneu.envs:{_spec['class']}",
            vector_entry_point=f"softpneu.vector:{_spec['class']}Vector",
            reward_threshold=_spec["best_return"],
        )
for _old in retired_envs():
    if _old["full_id"] not in registry and _old["successor"].rsplit("-v", 1)[0] != _old["full_id"].rsplit("-v", 1)[0]:
        register(
            id=_old["full_id"],
            entry_point="softpneu:_retired",
            kwargs={"successor": _old["successor"], "why": _old["why"]},
        )

__all__ = [
    "ENVS",
    "MAX_THREADS",
    "RANDOMIZATION",
    "SPECS",
    "BHACompliant",
    "BHACompliant100ms",
    "BHAReach",
    "BHAReach100ms",
    "Comparison",
    "ExtenSAEstimate",
    "ExtenSAEstimate100ms",
    "ExtenSAHold",
    "ExtenSAHold100ms",
    "ExtenSAReach",
    "ExtenSAReach100ms",
    "ExtenSATrack",
    "ExtenSATrack100ms",
    "EvaluationResult",
    "SoftpneuEnv",
    "SoftpneuVectorEnv",
    "Sweep",
    "__version__",
    "baselines",
    "batched",
    "builtin_scenario",
    "builtin_scenarios",
    "cluster",
    "compare",
    "evaluate",
    "evaluation",
    "exceptions",
    "fit",
    "normalized_score",
    "obs_layout",
    "record_episode",
    "save_gif",
    "sweep",
]
