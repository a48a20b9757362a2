"""RLlib with softpneu's plain ids.

RLlib builds its envs in env runners, fresh Ray worker processes that have not imported
softpneu, so there gymnasium does not know the ``softpneu/`` namespace. Either name the module
in the id (``"softpneu:softpneu/ExtenSA-Reach-v1"``: gymnasium imports it first), or start Ray
with :func:`runtime_env`, which imports softpneu in every worker as it starts, and use the
plain id::

    import ray
    import softpneu.rllib
    from ray.rllib.algorithms.ppo import PPOConfig

    ray.init(runtime_env=softpneu.rllib.runtime_env())
    config = PPOConfig().environment("softpneu/ExtenSA-Reach-100ms-v0", env_config={"num_threads": 1})

Ray itself is not imported here.
"""

from __future__ import annotations

from typing import Any


def setup_worker() -> None:
    """Ray's ``worker_process_setup_hook``: registers softpneu's ids with gymnasium in the worker."""
    import softpneu  # noqa: F401


def runtime_env(**extra: Any) -> dict[str, Any]:
    """A Ray ``runtime_env`` whose workers import softpneu as they start (``extra`` entries are
    added; a ``worker_process_setup_hook`` of their own is refused, it would replace softpneu's)."""
    if "worker_process_setup_hook" in extra:
        from . import _config

        raise _config.invalid_argument(
            "runtime_env",
            "worker_process_setup_hook",
            "is softpneu's (softpneu.rllib.setup_worker); call yours from it",
        )
    return {"worker_process_setup_hook": "softpneu.rllib.setup_worker", **extra}
