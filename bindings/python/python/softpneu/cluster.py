"""softpneu on a Ray cluster: the ``backend="ray"`` of :func:`softpneu.evaluate`,
:func:`softpneu.compare` and :func:`softpneu.sweep`.

Past one machine the engine is `Ray <https://docs.ray.io>`_; softpneu adds no cluster code of
its own. Each (policy, env) evaluation is cut into chunks of consecutive episodes; each chunk
is one Ray task, which imports softpneu, builds the env from the *resolved* scenario (the TOML
text with every include, override and default applied, so no file is read on the workers) and
runs episodes ``first … first + n − 1`` with seeds ``seed + first …``. Episodes are fixed by
their index alone, so the chunks' records put together (in Rust, ``Evaluated::concat``) are
those of the local run bit for bit, whatever the chunking.

What travels: a built-in baseline by its name; any other policy by pickle (Ray uses
cloudpickle, so a lambda or a closure travels too), put in the object store once per call;
results come back as pickled native parts, joined and wrapped by :mod:`softpneu.evaluation`.

Ray is imported only when ``backend="ray"`` is asked for (``import softpneu`` never imports
it); without Ray installed that is a :class:`~softpneu.exceptions.ResourceError` saying how to
install it. If Ray is not initialised, ``ray.init()`` starts a local cluster (or joins the one
``RAY_ADDRESS`` names); call ``ray.init(address=...)`` first to use another.

Threads: a task's envs step on ``num_threads`` threads; left at None, that is the CPUs Ray
assigned to the task (``ray_options={"num_cpus": k}``, default 1), never every core of the
node (:func:`softpneu._config.ray_worker_cpus`).

Users' own Ray workers (RLlib's env runners, a task that makes an env) do not import softpneu
by themselves: make the env with the module-qualified id, which imports it first::

    gym.make("softpneu:softpneu/ExtenSA-Reach-v1")
    gym.make_vec("softpneu:softpneu/ExtenSA-Reach-v1", num_envs=8, vectorization_mode="vector_entry_point")
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from . import _config
from ._episodes import MAX_EPISODES, Job, Settings, drive
from ._softpneu import NativeEvaluation, NativeResult
from .exceptions import ResourceError, SoftpneuError

#: The pip requirement of the Ray backend (the range tests/run_all.sh installs).
RAY_REQUIREMENT = "ray>=2.40,<3"


def import_ray() -> Any:
    """The ``ray`` module, initialised (a local cluster is started if none is connected);
    ResourceError if Ray is not installed."""
    try:
        import ray
    except ImportError as e:
        err = ResourceError(
            f"backend='ray' needs Ray, which is not installed ({e}); install it with pip install '{RAY_REQUIREMENT}'"
        )
        err.resource, err.reason = "ray", str(e)
        raise err from e
    if not ray.is_initialized():
        ray.init(include_dashboard=False, log_to_driver=True)
    return ray


def _chunk(
    policy: Any,
    name: str,
    label: str,
    resolved: str,
    first: int,
    count: int,
    settings: Settings,
) -> NativeResult:
    """One Ray task: episodes ``first … first + count − 1`` of one (policy, env) evaluation."""
    native = NativeEvaluation(
        label,
        [],
        count,
        settings.seed,
        settings.num_envs,
        **settings.options._asdict(),
        num_threads=_config.threads("evaluate", settings.num_threads),
        first_episode=first,
        resolved=resolved,
    )
    return drive(native, policy, name, label, settings.normalize_actions)


def chunks(episodes: int, chunk_episodes: int) -> list[tuple[int, int]]:
    """(first, count) of consecutive chunks of at most ``chunk_episodes`` episodes."""
    return [(first, min(chunk_episodes, episodes - first)) for first in range(0, episodes, chunk_episodes)]


def run_jobs(
    function: str,
    jobs: Sequence[Job],
    settings: Settings,
    chunk_episodes: int | None,
    ray_options: Mapping[str, Any] | None,
) -> list[NativeResult]:
    """Every job's result, its chunks run as Ray tasks all submitted at once; in job order."""
    if chunk_episodes is not None:
        chunk_episodes = _config.integer(function, "chunk_episodes", chunk_episodes, 1, MAX_EPISODES)
    options = dict(ray_options or {})
    if not all(isinstance(k, str) for k in options):
        raise _config.invalid_argument(function, "ray_options", f"{options!r}: keys are Ray task options (str)")
    options.setdefault("num_cpus", 1)
    # Scenarios resolved here, where their files are (the workers may have none of them).
    resolved = [
        NativeEvaluation(
            j.source,
            j.overrides,
            settings.episodes,
            settings.seed,
            settings.num_envs,
            **settings.options._asdict(),
            env=(j.label, j.own),
        ).resolved_scenario()
        for j in jobs
    ]
    ray = import_ray()
    if chunk_episodes is None:
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1) // max(float(options["num_cpus"]), 1e-9)))
        chunk_episodes = max(1, math.ceil(settings.episodes / cpus))
    task = ray.remote(_chunk).options(**options)
    # One copy of each policy in the object store, however many chunks use it.
    policies: dict[int, Any] = {}
    refs: list[list[Any]] = []
    for job, text in zip(jobs, resolved):
        if isinstance(job.policy, str):
            policy = job.policy
        else:
            policy = policies.setdefault(id(job.policy), ray.put(job.policy))
        refs.append(
            [
                task.remote(policy, job.name, job.label, text, first, count, settings)
                for first, count in chunks(settings.episodes, chunk_episodes)
            ]
        )
    try:
        parts = [ray.get(r) for r in refs]
    except KeyboardInterrupt:
        for r in refs:
            for ref in r:
                ray.cancel(ref, force=True)
        raise
    except ray.exceptions.RayTaskError as e:
        # The worker's own error (PolicyError, a scenario error, ...) rather than Ray's wrapper.
        cause = getattr(e, "cause", None)
        if isinstance(cause, (SoftpneuError, ValueError, TypeError)):
            raise cause from e
        raise
    return [NativeResult.concat(p) for p in parts]


__all__ = ["RAY_REQUIREMENT", "chunks", "import_ray", "run_jobs"]
