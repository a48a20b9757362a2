"""Evaluate a controller or an RL agent on softpneu's tasks and compare it with the papers' baselines.

``softpneu.evaluate`` runs one policy on one env for a number of episodes; ``softpneu.compare``
runs several (the built-in baselines by name among them) on several envs and gives a table
(Markdown and CSV) and figures (PNG) of the metric distributions.

Every metric is defined once, in Rust (``softpneu::evaluate``), and computed from the ground truth
of each step (``info``), never from the noisy observations; the command line
``softpneu compare`` runs the same code and gives the same numbers.

``softpneu.sweep`` runs them over a grid of scenario overrides (a table row per grid point,
policy and env). All three take ``num_threads`` (the threads stepping the envs; any count gives
the same numbers) and ``backend="ray"`` (chunks of episodes as Ray tasks, the local numbers bit
for bit; see :mod:`softpneu.cluster` and docs/cluster.md).

Episode k of an evaluation with ``seed=s`` is reset with seed ``s + k`` whatever ``num_envs``, so
every policy meets the same targets, payloads and pushes, and two runs give the same numbers bit
for bit. Each record carries the episode's conditions (``target``, ``payload_kg``,
``payload_events``, ``push_events``) so that this can be checked.

The policy protocol
-------------------
A policy is any of:

- a callable ``obs -> action`` for one env (``obs`` of shape ``(obs_dim,)``, float32), called
  once per env and step. Every episode gets its own ``copy.deepcopy`` of it, so a policy that
  keeps state in its attributes (a PID's integral) serves one episode at a time and the numbers
  do not depend on ``num_envs``; the object passed in is never called (state kept in a closure's
  shared variables or a global is not copied, and is then shared);
- a batched callable (``batched = True`` as an attribute, or decorated with
  :func:`batched`) taking ``(n, obs_dim)`` and returning ``(n, act_dim)``; it is not copied;
- an object with ``predict`` (Stable-Baselines3 agents): batched, called once per step as
  ``predict(obs, state=state, episode_start=episode_start, deterministic=True)`` with the
  arguments its signature takes; the first element of a returned tuple is the action, the
  second the recurrent state passed back at the next step (``None`` and ``episode_start`` all
  true at each wave's first step);
- the name of a built-in baseline (``"model-ff"``, ``"pid"``, ``"ff+pid-lm"``, …; see
  :data:`BASELINES`), run entirely in Rust.

Optional: a ``reset(obs)`` method, called at the start of every episode with its first
observation (a per-env policy's copy, with ``(obs_dim,)``) or of every wave with the first
observations (a batched callable, with ``(n, obs_dim)``); it is not called on objects with
``predict``, whose episode starts are ``episode_start``. A ``normalize_actions`` attribute
overrides the call's ``normalize_actions`` (``True``: actions in [−1, 1] as the gymnasium envs
take them; ``False``: physical units, kPa setpoints and kg).

A policy that raises, returns NaN/inf, a value outside the action space or a wrongly shaped action
stops the evaluation with a :class:`~softpneu.exceptions.PolicyError` naming the policy, the env,
the episode (with its seed) and the step.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _config, cluster
from ._config import argument_out_of_range, invalid_argument, unknown_argument_choice
from ._episodes import MAX_EPISODES, MAX_NUM_ENVS, Job, MetricOptions, Policy, Settings, drive
from ._softpneu import (
    NativeEvaluation,
    NativeResult,
    baseline_names,
    compare_plan,
    comparison_csv,
    comparison_episodes_csv,
    comparison_figures,
    comparison_markdown,
    env_source,
    evaluation_settings,
    sweep_csv,
    sweep_figures,
    sweep_markdown,
    sweep_points,
)
from .exceptions import OutputError, PolicyError

#: A policy given as a mapping with no entry for an env.
_ABSENT = object()

#: The built-in baselines: name → (the envs it runs on, what it is).
BASELINES: dict[str, tuple[str, str]] = {name: (runs_on, doc) for name, runs_on, doc in baseline_names()}

#: The most ``num_threads`` of an evaluation, comparison, sweep or vector env.
MAX_THREADS = _config.MAX_THREADS
_MAX_SEED = 2**64 - 1

#: The metric settings of :func:`evaluate`: name → (default, min, max, unit), from Rust
#: (``EvalParams::default()`` and ``EvalParams::RANGES``).
SETTINGS: dict[str, tuple[float, float, float, str]] = {
    name: (default, low, high, unit) for name, default, low, high, unit in evaluation_settings()
}


def _integer(function: str, name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int in low..=high; floats (2.9), bools and other types are rejected."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise invalid_argument(function, name, f"{type(value).__name__} {value!r}, expected an integer")
    v = int(value)
    if not low <= v <= high:
        raise argument_out_of_range(function, name, v, low, high)
    return v


def _real(function: str, name: str, value: Any) -> float | None:
    """``value`` as a float, or None for Rust's default (its range is checked in Rust,
    ``EvalParams::RANGES``)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise invalid_argument(function, name, f"{type(value).__name__} {value!r}, expected a number")
    return float(value)


def _setting_doc(name: str) -> str:
    default, low, high, unit = SETTINGS[name]
    unit = f" {unit}" if unit else ""
    return f"default {default:g}{unit}, {low:g}–{high:g}{unit}"


def batched(policy: Any) -> Any:
    """Marks a callable as batched (``(n, obs_dim) -> (n, act_dim)``); returns it.

    Examples
    --------
    >>> @softpneu.batched
    ... def zero(obs):
    ...     return np.zeros((obs.shape[0], 6))
    """
    policy.batched = True
    return policy


@dataclass(eq=False)
class EvaluationResult:
    """One policy's episodes on one env.

    Attributes
    ----------
    policy, env_id : str
        The policy's name and the env's id (or scenario label).
    records : list of dict
        One per episode: ``episode``, ``seed``, the conditions (``target``: ExtenSA
        ``[α* deg, β* deg, L* m]`` or the BHA's nine target lengths in m; ``payload_kg`` at reset;
        ``payload_events`` as (time s, kg); ``push_events`` as (onset s, peak N)) and every metric.
    summary : dict
        Per metric: ``mean``, ``std`` (n − 1), ``n`` (episodes with a finite value),
        ``ci95_low``, ``ci95_high`` (Student t; ``converged``: the Wilson score interval of the
        fraction) and ``unit``; ``convergence_time_s`` also ``censored``, the number of episodes
        that ended outside the tube and count at the episode length.
    metrics : list of tuple
        (name, unit, "lower"/"higher" is better, definition), in table order.
    """

    policy: str
    env_id: str
    records: list[dict[str, Any]]
    summary: dict[str, dict[str, Any]]
    metrics: list[tuple[str, str, str, str]]
    native: NativeResult = field(repr=False)

    def __eq__(self, other: object) -> bool:
        """The same policy on the same env with the same records, bit for bit (an undefined
        metric, NaN, equals NaN: a result equals its pickled copy)."""
        if not isinstance(other, EvaluationResult):
            return NotImplemented
        return (self.policy, self.env_id) == (other.policy, other.env_id) and self.native == other.native

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def _of(cls, native: NativeResult) -> EvaluationResult:
        return cls(native.policy, native.env, native.records(), native.summary(), native.metrics(), native)

    def values(self, metric: str) -> np.ndarray:
        """The per-episode values of ``metric`` (NaN where undefined)."""
        return np.array([r[metric] for r in self.records], dtype=np.float64)

    def conditions(self) -> list[dict[str, Any]]:
        """What each episode presented: seed, target, payload and push events."""
        keys = ("episode", "seed", "target", "payload_kg", "payload_events", "push_events")
        return [{k: r[k] for k in keys} for r in self.records]


@dataclass
class Comparison:
    """Several policies on several envs, over the same episodes.

    It pickles and compares equal to its copy (``==``: the same results bit for bit, the same
    tables and figure paths).

    Attributes
    ----------
    results : list of EvaluationResult
        One per (policy, env) pair run.
    markdown : str
        One table per env, one row per policy, cells ``mean ± 95 % CI half-width``.
    csv : str
        One row per (env, policy): per metric its mean, std, n and CI bounds, full precision.
    episodes_csv : str
        Every episode's conditions and metrics (long format).
    figures : list of str
        The PNG files written (one per env and metric), if an output directory was given.
    """

    results: list[EvaluationResult]
    markdown: str
    csv: str
    episodes_csv: str
    figures: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        return self.markdown

    def result(self, policy: str, env_id: str) -> EvaluationResult:
        """The result of ``policy`` on ``env_id``."""
        for r in self.results:
            if r.policy == policy and r.env_id == env_id:
                return r
        raise KeyError(f"no result for policy {policy!r} on {env_id!r}")

    def write(self, out: str | os.PathLike[str], figures: bool = True) -> dict[str, str]:
        """Writes ``compare.md``, ``compare.csv``, ``episodes.csv`` and (with ``figures``) the
        PNGs into ``out``; returns the paths by kind."""
        out = os.fspath(out)
        paths = {}
        try:
            os.makedirs(out, exist_ok=True)
            for key, name, text in (
                ("markdown", "compare.md", self.markdown),
                ("csv", "compare.csv", self.csv),
                ("episodes", "episodes.csv", self.episodes_csv),
            ):
                paths[key] = os.path.join(out, name)
                with open(paths[key], "w", encoding="utf-8") as f:
                    f.write(text)
        except OSError as e:
            err = OutputError(f"{e.filename or out}: cannot write the comparison: {e.strerror or e}")
            err.file = os.fspath(e.filename or out)
            raise err from e
        if figures:
            self.figures = comparison_figures([r.native for r in self.results], out)
        return paths


def _label(function: str, env_id: Any) -> str:
    if not isinstance(env_id, (str, os.PathLike)):
        raise invalid_argument(function, "env_id", f"{type(env_id).__name__} {env_id!r}, expected a str")
    path: str = os.fspath(env_id)
    return path.split("/", 1)[1] if path.startswith("softpneu/") else path


def _source(label: str, scenario: _config.ScenarioArg) -> tuple[str, list[str], str]:
    """(source, overrides, the env's own source): a registered id, a built-in scenario name or a
    TOML file as the env (else UnknownArgumentChoiceError listing the ids), with ``scenario=`` applied."""
    own = env_source(label)
    source, overrides = _config.resolve("evaluate", own, scenario, None)
    return source, overrides, own


def _name_of(policy: Any) -> str:
    if isinstance(policy, str):
        return policy
    return getattr(policy, "__name__", None) or type(policy).__name__


def evaluate(
    policy: Policy,
    env_id: str,
    *,
    episodes: int = 10,
    seed: int = 0,
    num_envs: int = 8,
    scenario: _config.ScenarioArg = None,
    name: str | None = None,
    normalize_actions: bool = True,
    tube_angle_deg: float | None = None,
    tube_length_mm: float | None = None,
    steady_fraction: float | None = None,
    estimate_settle_s: float | None = None,
    num_threads: int | None = None,
    backend: str = "local",
    chunk_episodes: int | None = None,
    ray_options: Mapping[str, Any] | None = None,
) -> EvaluationResult:
    """Runs ``policy`` for ``episodes`` episodes of ``env_id`` on the native vector env.

    Parameters
    ----------
    policy : callable, batched callable, object with ``predict``, or str
        See the module's policy protocol; a string names a built-in baseline (:data:`BASELINES`).
    env_id : str
        A registered id (``"ExtenSA-Reach-v1"``, with or without ``softpneu/``), or a built-in
        scenario name or TOML path; anything else raises UnknownArgumentChoiceError listing the ids.
    episodes : int
        Number of episodes, 1 to :data:`MAX_EPISODES` (an int: 2.9 is an InvalidArgumentError).
    seed : int
        Episode k is reset with seed ``seed + k``, for every policy and whatever ``num_envs``;
        a non-negative int, with ``seed + episodes − 1`` below 2⁶⁴ (seeds never wrap).
    num_envs : int
        Envs stepped together (in Rust, in parallel), 1 to :data:`MAX_NUM_ENVS`; changes no number.
    scenario : str, dict or None
        As for the envs: a TOML file, or a dict of overrides of the env's scenario. A file must be
        of the env's robot and task (InconsistentError otherwise).
    name : str, optional
        The policy's name in the results (default: the baseline name, ``__name__`` or the class name).
    normalize_actions : bool
        Whether the policy's actions are in [−1, 1] (as the gymnasium envs take them, the default)
        or physical units; a policy's own ``normalize_actions`` attribute takes precedence.
    tube_angle_deg, tube_length_mm : float, optional
        ExtenSA convergence tube on the tip direction ({tube_angle_deg}) and the length
        ({tube_length_mm}); the BHA's is ``task.tube_m``.
    steady_fraction : float, optional
        The final fraction of each episode over which the steady-state errors are averaged
        ({steady_fraction}).
    estimate_settle_s : float, optional
        Estimate tasks: the load error counts from this long after each payload change
        ({estimate_settle_s}). Omitted (None): the default; outside these ranges (NaN
        included): ArgumentOutOfRangeError naming the option. (:data:`SETTINGS` has them all.)
    num_threads : int, optional
        Threads stepping the envs, 1 to :data:`MAX_THREADS` (1: the calling thread, no pool); changes
        no number. None: inside a Ray worker the CPUs Ray assigned to it, else one per core.
    backend : {"local", "ray"}
        ``"ray"`` spreads the episodes over Ray tasks, ``chunk_episodes`` each, on the cluster
        ``ray.init`` connected to (a local one is started if none is); the result is the local
        one bit for bit. Each task builds the env from the resolved scenario (no file is read
        on the workers); a baseline travels by name, any other policy by pickle (cloudpickle).
        Without Ray installed: ResourceError.
    chunk_episodes : int, optional
        ``backend="ray"``: episodes per task (default: the episodes spread evenly over the
        cluster's CPUs).
    ray_options : dict, optional
        ``backend="ray"``: options of each task (``.options(**ray_options)``; default
        ``{"num_cpus": 1}``); a task's default ``num_threads`` is its ``num_cpus``.

    Returns
    -------
    EvaluationResult
        Per-episode records (conditions and metrics) and a summary per metric with its 95 % CI.

    Raises
    ------
    PolicyError
        The policy raised, or returned NaN/inf, a complex, out-of-range or wrongly shaped action.
    softpneu.exceptions.SoftpneuError
        A bad env id, scenario or argument (an ArgumentError naming it: InvalidArgumentError,
        ArgumentOutOfRangeError, UnknownArgumentChoiceError), or a baseline that does not run
        on this env.

    Examples
    --------
    >>> r = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=4, seed=0)
    >>> r.summary["rmse_alpha_deg"]["mean"]  # doctest: +SKIP
    """
    label = _label("evaluate", env_id)
    normalize_actions = _config.flag("evaluate", "normalize_actions", normalize_actions)
    episodes = _integer("evaluate", "episodes", episodes, 1, MAX_EPISODES)
    seed = _integer("evaluate", "seed", seed, 0, _MAX_SEED)
    num_envs = _integer("evaluate", "num_envs", num_envs, 1, MAX_NUM_ENVS)
    options = _metric_options("evaluate", (tube_angle_deg, tube_length_mm, steady_fraction, estimate_settle_s))
    threads = _threads_arg("evaluate", num_threads)
    backend = _backend("evaluate", backend, chunk_episodes, ray_options)
    if name is not None and not isinstance(name, str):
        raise _config.invalid_argument("evaluate", "name", f"{type(name).__name__} {name!r}, expected a str")
    pname = name or _name_of(policy)
    _check_policy(pname, policy)
    source, overrides, own = _source(label, scenario)
    if backend == "ray":
        job = Job(label, pname, policy, source, overrides, own)
        settings = Settings(episodes, seed, num_envs, options, threads, normalize_actions)
        return EvaluationResult._of(cluster.run_jobs("evaluate", [job], settings, chunk_episodes, ray_options)[0])
    native = NativeEvaluation(
        source,
        overrides,
        episodes,
        seed,
        num_envs,
        **options._asdict(),
        env=(label, own),
        num_threads=_config.threads("evaluate", threads),
    )
    return EvaluationResult._of(drive(native, policy, pname, label, normalize_actions))


def _check_policy(name: str, policy: Any) -> None:
    """What a policy is (a baseline name, a callable, an object with ``predict``), checked
    before any scenario is read: a PolicyError naming it otherwise."""
    if not isinstance(policy, str) and not callable(policy) and getattr(policy, "predict", None) is None:
        raise PolicyError(
            f"policy {name!r}: not a callable, an object with predict(obs), nor a baseline name "
            f"(got {type(policy).__name__})"
        )


def _threads_arg(function: str, num_threads: Any) -> int | None:
    """``num_threads`` checked (a typed error naming it), None kept as None: the default is
    resolved where the envs run (a Ray worker's CPUs there)."""
    return None if num_threads is None else _config.threads(function, num_threads)


BACKENDS = ("local", "ray")


def _backend(function: str, backend: Any, chunk_episodes: Any, ray_options: Any) -> str:
    """``backend`` checked, and the Ray-only options refused with the local one (they would be
    silently ignored)."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise unknown_argument_choice(function, "backend", backend, list(BACKENDS))
    if backend == "local":
        for name, value in (("chunk_episodes", chunk_episodes), ("ray_options", ray_options)):
            if value is not None:
                raise invalid_argument(
                    function, name, f"{value!r} is an option of backend='ray', not of backend='local'"
                )
    return backend


def compare(
    policies: Mapping[str, Policy | Mapping[str, Policy]] | Sequence[str],
    env_ids: Sequence[str] | str,
    *,
    episodes: int = 10,
    seed: int = 0,
    num_envs: int = 8,
    scenario: _config.ScenarioArg = None,
    out: str | os.PathLike[str] | None = None,
    figures: bool = True,
    normalize_actions: bool = True,
    tube_angle_deg: float | None = None,
    tube_length_mm: float | None = None,
    steady_fraction: float | None = None,
    estimate_settle_s: float | None = None,
    num_threads: int | None = None,
    backend: str = "local",
    chunk_episodes: int | None = None,
    ray_options: Mapping[str, Any] | None = None,
) -> Comparison:
    """Runs every policy on every env over the same episodes and tabulates the results.

    Parameters
    ----------
    policies : dict or list of str
        ``{name: policy}``; a policy may be a baseline name (``{"ff": "model-ff"}``), any policy of
        the protocol, or a dict ``{env_id: policy}`` for policies that only run on some envs (its
        keys must be among ``env_ids``). A list of names runs those baselines. A baseline is left
        out of envs it does not run on (``"model-ff"`` on the BHA, ``"pid"`` on the ExtenSA).
    env_ids : str or list of str
        Registered ids (``"ExtenSA-Reach-v1"``, ``"BHA-Reach-v2"``, …), built-in scenario names or
        TOML files, each once.
    episodes, seed, num_envs, scenario, normalize_actions
        As for :func:`evaluate`; the same for every policy.
    out : path, optional
        If given, ``compare.md``, ``compare.csv``, ``episodes.csv`` and (with ``figures``) one PNG
        per env and metric are written there (OutputError if they cannot be).
    figures : bool
        Whether to draw the figures when ``out`` is given.
    tube_angle_deg, tube_length_mm, steady_fraction, estimate_settle_s : float
        As for :func:`evaluate`.
    num_threads, backend, chunk_episodes, ray_options
        As for :func:`evaluate`; with ``backend="ray"`` every (policy, env) pair's chunks are
        submitted at once, and the comparison is the local one bit for bit.

    Returns
    -------
    Comparison
        The results, the Markdown and CSV tables and the figure paths.
    """
    figures = _config.flag("compare", "figures", figures)
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise _config.invalid_argument("compare", "out", f"{type(out).__name__} {out!r}, expected a folder path")
    backend = _backend("compare", backend, chunk_episodes, ray_options)
    jobs, settings = _plan(
        "compare",
        policies,
        env_ids,
        scenario,
        episodes,
        seed,
        num_envs,
        normalize_actions,
        (tube_angle_deg, tube_length_mm, steady_fraction, estimate_settle_s),
        num_threads,
    )
    results = _run_jobs("compare", jobs, settings, backend, chunk_episodes, ray_options)
    comparison = _comparison(results)
    if out is not None:
        comparison.write(out, figures=figures)
    return comparison


def _comparison(results: list[EvaluationResult]) -> Comparison:
    natives = [r.native for r in results]
    return Comparison(results, comparison_markdown(natives), comparison_csv(natives), comparison_episodes_csv(natives))


def _run_jobs(
    function: str,
    jobs: list[Job],
    settings: Settings,
    backend: str,
    chunk_episodes: int | None,
    ray_options: Mapping[str, Any] | None,
) -> list[EvaluationResult]:
    """Every job's result, in order: one after the other here, or all at once on Ray."""
    if backend == "ray":
        return [
            EvaluationResult._of(r) for r in cluster.run_jobs(function, jobs, settings, chunk_episodes, ray_options)
        ]
    out = []
    for job in jobs:
        native = NativeEvaluation(
            job.source,
            job.overrides,
            settings.episodes,
            settings.seed,
            settings.num_envs,
            **settings.options._asdict(),
            env=(job.label, job.own),
            num_threads=_config.threads(function, settings.num_threads),
        )
        out.append(EvaluationResult._of(drive(native, job.policy, job.name, job.label, settings.normalize_actions)))
    return out


def _metric_options(function: str, values: Sequence[Any]) -> MetricOptions:
    """The metric settings checked (each None or a finite real number in its range)."""
    return MetricOptions(*(_real(function, k, v) for k, v in zip(MetricOptions._fields, values)))


def _plan(
    function: str,
    policies: Any,
    env_ids: Any,
    scenario: _config.ScenarioArg,
    episodes: Any,
    seed: Any,
    num_envs: Any,
    normalize_actions: bool,
    settings: tuple[Any, Any, Any, Any],
    num_threads: Any,
    extra_overrides: Sequence[str] = (),
) -> tuple[list[Job], Settings]:
    """The (policy, env) pairs of a comparison, checked, in table order (env by env, then the
    policies as given; a baseline left out where it does not run), and what they share."""
    episodes = _integer(function, "episodes", episodes, 1, MAX_EPISODES)
    seed = _integer(function, "seed", seed, 0, _MAX_SEED)
    num_envs = _integer(function, "num_envs", num_envs, 1, MAX_NUM_ENVS)
    options = _metric_options(function, settings)
    threads = _threads_arg(function, num_threads)
    if isinstance(env_ids, (str, os.PathLike)):
        env_ids = [env_ids]
    labels = [_label(function, e) for e in env_ids]
    if isinstance(policies, Mapping):
        named = dict(policies)
    else:
        policies = [policies] if isinstance(policies, str) else list(policies)
        named = {p: p for p in policies}
        names = list(policies)  # with any name given twice: the plan's error names it
    normalize_actions = _config.flag(function, "normalize_actions", normalize_actions)
    for pname, p in named.items():
        if not isinstance(pname, str):
            raise invalid_argument(
                function, "policies", f"the name {pname!r} is a {type(pname).__name__}, expected a str"
            )
        if isinstance(p, Mapping):
            stray = [k for k in p if not isinstance(k, str) or _label(function, k) not in labels]
            if stray:
                raise unknown_argument_choice(function, f"policies[{pname!r}]", stray, labels)
        for q in p.values() if isinstance(p, Mapping) else [p]:
            _check_policy(pname, q)
    envs: list[tuple[str, str, list[str], str]] = []
    per_policy: dict[str, list[tuple[str, str]]] = {pname: [] for pname in named}
    for label in labels:
        source, overrides, own = _source(label, scenario)
        overrides = overrides + list(extra_overrides)
        # Checks the scenario, the seeds and the settings once per env before anything runs.
        NativeEvaluation(source, overrides, episodes, seed, num_envs, **options._asdict(), env=(label, own))
        envs.append((label, source, overrides, own))
        for pname, p in named.items():
            if isinstance(p, Mapping):
                per_env = {_label(function, k): v for k, v in p.items()}
                p = per_env.get(label, _ABSENT)
            if p is _ABSENT:
                per_policy[pname].append(("absent", ""))
            elif isinstance(p, str):
                per_policy[pname].append(("baseline", p))
            else:
                per_policy[pname].append(("own", ""))
    order = list(named) if isinstance(policies, Mapping) else names
    planned = [(pname, per_policy.get(pname, [])) for pname in order]
    jobs: list[Job] = []
    for i, k in compare_plan(function, envs, planned):
        label, source, overrides, own = envs[i]
        pname = order[k]
        p = named[pname]
        if isinstance(p, Mapping):
            p = {_label(function, e): v for e, v in p.items()}[label]
        jobs.append(Job(label, pname, p, source, overrides, own))
    return jobs, Settings(episodes, seed, num_envs, options, threads, normalize_actions)


@dataclass(eq=False)
class SweepRow:
    """One grid point, policy and env of a sweep.

    Attributes
    ----------
    point : dict
        The swept fields' values at this point (as given in ``grid``).
    result : EvaluationResult
        The policy's episodes on the env there.
    """

    point: dict[str, Any]
    result: EvaluationResult

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SweepRow):
            return NotImplemented
        return self.point == other.point and self.result == other.result

    __hash__ = None  # type: ignore[assignment]


@dataclass
class Sweep:
    """A grid of scenario overrides × policies × envs over the same episodes (:func:`sweep`).

    It pickles and compares equal to its copy.

    Attributes
    ----------
    grid : dict
        The swept fields and their values, as given.
    rows : list of SweepRow
        One per grid point, policy and env: grid points in order (the first field varying
        slowest), then envs, then policies.
    markdown : str
        One table per env: the fields' values, the policy, each metric's mean ± 95 % CI half-width.
    csv : str
        One row per grid point, policy and env, per metric its mean, std, n and CI bounds.
    figures : list of str
        The PNGs written (one per env, metric and swept field), if an output directory was given.
    """

    grid: dict[str, list[Any]]
    rows: list[SweepRow]
    markdown: str
    csv: str
    figures: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        return self.markdown

    def result(self, policy: str, env_id: str, **point: Any) -> EvaluationResult:
        """The result of ``policy`` on ``env_id`` at the grid point ``field=value, ...`` (a dotted
        field as ``**{"task.payload_kg": 0.2}``)."""
        for r in self.rows:
            if r.result.policy == policy and r.result.env_id == env_id and r.point == point:
                return r.result
        raise KeyError(f"no result for policy {policy!r} on {env_id!r} at {point}")

    def _axes(self) -> list[tuple[str, list[str]]]:
        return [(f, [_config.toml_literal(v) for v in values]) for f, values in self.grid.items()]

    def _native_rows(self) -> list[tuple[list[tuple[str, str]], NativeResult]]:
        return [([(f, _config.toml_literal(v)) for f, v in r.point.items()], r.result.native) for r in self.rows]

    def write(self, out: str | os.PathLike[str], figures: bool = True) -> dict[str, str]:
        """Writes ``sweep.md``, ``sweep.csv`` and (with ``figures``) the PNGs into ``out``;
        returns the paths by kind."""
        out = os.fspath(out)
        paths = {}
        try:
            os.makedirs(out, exist_ok=True)
            for key, name, text in (("markdown", "sweep.md", self.markdown), ("csv", "sweep.csv", self.csv)):
                paths[key] = os.path.join(out, name)
                with open(paths[key], "w", encoding="utf-8") as f:
                    f.write(text)
        except OSError as e:
            err = OutputError(f"{e.filename or out}: cannot write the sweep: {e.strerror or e}")
            err.file = os.fspath(e.filename or out)
            raise err from e
        if figures:
            self.figures = sweep_figures(self._axes(), self._native_rows(), out)
        return paths


def sweep(
    policies: Mapping[str, Policy | Mapping[str, Policy]] | Sequence[str],
    env_ids: Sequence[str] | str,
    grid: Mapping[str, Sequence[Any]],
    *,
    episodes: int = 10,
    seed: int = 0,
    num_envs: int = 8,
    scenario: _config.ScenarioArg = None,
    out: str | os.PathLike[str] | None = None,
    figures: bool = True,
    normalize_actions: bool = True,
    tube_angle_deg: float | None = None,
    tube_length_mm: float | None = None,
    steady_fraction: float | None = None,
    estimate_settle_s: float | None = None,
    num_threads: int | None = None,
    backend: str = "local",
    chunk_episodes: int | None = None,
    ray_options: Mapping[str, Any] | None = None,
) -> Sweep:
    """Runs every policy on every env at every point of a grid of scenario overrides, over the
    same episodes, and tabulates the results (the command line's ``softpneu sweep``).

    Parameters
    ----------
    policies, env_ids
        As for :func:`compare` (a baseline is left out of envs it does not run on).
    grid : dict
        ``{field: values}``: scenario field paths (those ``scenario={...}`` and ``--set`` take,
        e.g. ``"task.payload_kg"``) and the values each takes; the grid is every combination,
        the first field varying slowest. The point's overrides apply after ``scenario``'s. An
        unknown field or a value out of its range is the scenario's error naming the field
        (UnknownFieldError, OutOfRangeError, ...), raised before anything runs; an empty grid, a
        field without values or more than 10 000 points an ArgumentError on ``grid``.
    episodes, seed, num_envs, scenario, normalize_actions
        As for :func:`evaluate`; the same at every grid point (episode k is reset with seed
        ``seed + k`` everywhere).
    out : path, optional
        If given, ``sweep.md``, ``sweep.csv`` and (with ``figures``) a PNG per env, metric and
        swept field (the metric's mean and 95 % interval against the field, a line per policy)
        are written there.
    figures : bool
        Whether to draw the figures when ``out`` is given.
    tube_angle_deg, tube_length_mm, steady_fraction, estimate_settle_s : float
        As for :func:`evaluate`.
    num_threads, backend, chunk_episodes, ray_options
        As for :func:`evaluate`; with ``backend="ray"`` every grid point, policy, env and chunk
        of episodes is a Ray task, all submitted at once, and the sweep is the local one bit
        for bit.

    Returns
    -------
    Sweep
        The rows, the Markdown and CSV tables and the figure paths.

    Examples
    --------
    >>> s = softpneu.sweep(["model-ff"], "ExtenSA-Reach-v1", grid={"task.payload_kg": [0.0, 0.2]},
    ...                    episodes=4)  # doctest: +SKIP
    >>> print(s.markdown)  # doctest: +SKIP
    """
    backend = _backend("sweep", backend, chunk_episodes, ray_options)
    if not isinstance(grid, Mapping):
        raise invalid_argument("sweep", "grid", f"{type(grid).__name__}, expected a dict {{field: values}}")
    given: dict[str, list[Any]] = {}
    for f, values in grid.items():
        if not isinstance(f, str):
            raise invalid_argument("sweep", "grid", f"key {f!r}: fields are dotted paths (str)")
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) and not hasattr(values, "tolist"):
            raise invalid_argument("sweep", "grid", f"grid[{f!r}] = {values!r}: expected a list of values")
        values = values.tolist() if hasattr(values, "tolist") else values
        given[f] = [v.item() if isinstance(v, np.generic) else v for v in values]
    axes = [(f, [_config.toml_literal(v) for v in values]) for f, values in given.items()]
    points = sweep_points(axes)  # checks the grid's shape (Rust: evaluate::sweep::Grid)
    by_text = {f: dict(zip(texts, given[f])) for f, texts in axes}
    jobs: list[Job] = []
    where: list[dict[str, Any]] = []
    settings = None
    for point in points:
        extra = [f"{f}={v}" for f, v in point]
        point_jobs, settings = _plan(
            "sweep",
            policies,
            env_ids,
            scenario,
            episodes,
            seed,
            num_envs,
            normalize_actions,
            (tube_angle_deg, tube_length_mm, steady_fraction, estimate_settle_s),
            num_threads,
            extra_overrides=extra,
        )
        jobs += point_jobs
        where += [{f: by_text[f][v] for f, v in point}] * len(point_jobs)
    assert settings is not None  # the grid has at least one point
    results = _run_jobs("sweep", jobs, settings, backend, chunk_episodes, ray_options)
    result = Sweep(given, [SweepRow(p, r) for p, r in zip(where, results)], "", "")
    result.markdown = sweep_markdown(axes, result._native_rows())
    result.csv = sweep_csv(axes, result._native_rows())
    if out is not None:
        result.write(out, figures=figures)
    return result


for _f in (evaluate, compare, sweep):
    # The settings' defaults and ranges in the docstrings come from Rust, like the values.
    for _name in SETTINGS:
        _f.__doc__ = (_f.__doc__ or "").replace("{" + _name + "}", _setting_doc(_name))

__all__ = [
    "BASELINES",
    "MAX_EPISODES",
    "MAX_NUM_ENVS",
    "MAX_THREADS",
    "SETTINGS",
    "Comparison",
    "EvaluationResult",
    "Sweep",
    "SweepRow",
    "batched",
    "compare",
    "evaluate",
    "sweep",
]
