"""softpneu: pneumatic soft robot arms (ExtenSA, BHA) as gymnasium environments.

``import softpneu`` registers the environments under the ``softpneu/`` namespace::

    import gymnasium as gym
    import softpneu  # noqa: F401

    env = gym.make("softpneu/ExtenSA-Reach-v0")
    envs = gym.make_vec("softpneu/ExtenSA-Reach-v0", num_envs=64)  # native, stepped in Rust

``softpneu.evaluate`` and ``softpneu.compare`` put a controller or agent next to the papers'
baselines on the same episodes (see ``softpneu.evaluation``); ``softpneu.sweep`` does so over
a grid of scenario overrides. All three run on a Ray cluster with ``backend="ray"`` (see
``softpneu.cluster``; Ray is imported only then).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from . import baselines, cluster, evaluation, exceptions
from ._softpneu import __version__, builtin_scenario, builtin_scenarios, env_specs
from .envs import (
    BHACompliant,
    BHAReach,
    BHAReachV1,
    ExtenSAEstimate,
    ExtenSAHold,
    ExtenSAReach,
    ExtenSATrack,
    SoftpneuEnv,
)
from .evaluation import MAX_THREADS, Comparison, EvaluationResult, Sweep, batched, compare, evaluate, sweep
from .fitting import fit
from .render import record_episode, save_gif
from .vector import SoftpneuVectorEnv

#: The registered ids (``"softpneu/ExtenSA-Reach-v0"``, ...) → (env class name in
#: ``softpneu.envs``, ``max_episode_steps`` at the scenario's control period), from the Rust
#: registry (``softpneu::envs::registry::ENVS``).
ENVS: dict[str, tuple[str, int]] = {s["full_id"]: (s["class"], s["max_episode_steps"]) for s in env_specs()}

for _id, (_cls, _steps) in ENVS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point=f"softpneu.envs:{_cls}",
            vector_entry_point=f"softpneu.vector:{_cls}Vector",
            max_episode_steps=_steps,
        )

__all__ = [
    "ENVS",
    "MAX_THREADS",
    "BHACompliant",
    "BHAReach",
    "BHAReachV1",
    "Comparison",
    "ExtenSAEstimate",
    "ExtenSAHold",
    "ExtenSAReach",
    "ExtenSATrack",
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
    "record_episode",
    "save_gif",
    "sweep",
]
