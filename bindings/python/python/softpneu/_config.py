"""Turning the ``scenario=`` and ``action_mode=`` arguments into a scenario source and overrides."""

from __future__ import annotations

import json
import math
import numbers
import os
import sys
from collections.abc import Mapping
from typing import Any, Union

import numpy as np

from ._softpneu import action_modes, max_threads
from .exceptions import (
    ActionShapeError,
    ArgumentOutOfRangeError,
    InvalidArgumentError,
    UnknownArgumentChoiceError,
    WrongTypeError,
)

ScenarioArg = Union[str, "os.PathLike[str]", Mapping[str, Any], None]

#: What ``action_mode=`` takes (the choices of the scenario's ``controller.action_mode``).
ACTION_MODES = tuple(action_modes())


def toml_literal(value: Any) -> str:
    """A Python value as a TOML literal (for dotted overrides). NumPy scalars (``np.float64``,
    ``np.int32``, ``np.bool_``, …) and arrays count as the Python values they hold."""
    if isinstance(value, np.generic):
        # A NumPy scalar as the Python value it holds (``tolist`` keeps ``np.longdouble`` as it is).
        for kind, convert in ((np.bool_, bool), (np.integer, int), (np.floating, float), (np.str_, str)):
            if isinstance(value, kind):
                return toml_literal(convert(value))
        raise WrongTypeError(f"override value {value!r} of type {type(value).__name__} has no TOML form")
    if hasattr(value, "dtype") and hasattr(value, "tolist"):
        return toml_literal(value.tolist())
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {toml_literal(v)}" for k, v in value.items()) + "}"
    if hasattr(value, "tolist"):
        return toml_literal(value.tolist())
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    raise WrongTypeError(f"override value {value!r} of type {type(value).__name__} has no TOML form")


def invalid_argument(function: str, argument: str, reason: str) -> InvalidArgumentError:
    """An ``InvalidArgumentError`` as the Rust core words and fields it."""
    err = InvalidArgumentError(f"{function}: `{argument}`: {reason}")
    err.function, err.argument, err.reason = function, argument, reason
    return err


def argument_out_of_range(function: str, argument: str, value: Any, low: Any, high: Any) -> ArgumentOutOfRangeError:
    """An ``ArgumentOutOfRangeError`` as the Rust core words and fields it."""
    err = ArgumentOutOfRangeError(f"{function}: `{argument}` = {value} outside {low}..={high}")
    err.function, err.argument, err.value, err.min, err.max, err.unit = function, argument, value, low, high, ""
    return err


def unknown_argument_choice(function: str, argument: str, value: Any, allowed: Any) -> UnknownArgumentChoiceError:
    """An ``UnknownArgumentChoiceError`` as the Rust core words and fields it."""
    err = UnknownArgumentChoiceError(f'{function}: `{argument}` = "{value}" is not one of {allowed}')
    err.function, err.argument, err.value, err.allowed = function, argument, value, str(allowed)
    return err


def integer(function: str, argument: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int in low..=high: a float (2.5, even 2.0), a bool or a string is refused
    with a typed error rather than truncated, and a value out of range (-1) likewise rather than
    overflowing on its way to Rust."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise invalid_argument(function, argument, f"{type(value).__name__} {value!r}, expected an integer")
    v = int(value)
    if not low <= v <= high:
        raise argument_out_of_range(function, argument, v, low, high)
    return v


#: Seeds are unsigned 64-bit integers; a larger one is refused, never wrapped (2**64 + 5 is not 5).
MAX_SEED = 2**64 - 1


def seed(function: str, value: Any) -> int:
    """A seed in 0..=2**64 - 1 (see :data:`MAX_SEED`)."""
    return integer(function, "seed", value, 0, MAX_SEED)


#: The most threads of one vector env, evaluation or sweep (``num_threads``).
MAX_THREADS = max_threads()


def ray_worker_cpus() -> int | None:
    """Inside a Ray worker (a task or an actor), the CPUs Ray assigned to it (at least 1, as a
    whole number: 0.5 CPU is one thread); None in any other process (Ray not imported, not
    initialised, or this is the driver)."""
    ray = sys.modules.get("ray")
    if ray is None or not getattr(ray, "is_initialized", lambda: False)():
        return None
    context = ray.get_runtime_context()
    if getattr(context.worker, "mode", None) != getattr(ray, "WORKER_MODE", object()):
        return None
    return max(1, int(context.get_assigned_resources().get("CPU", 0)))


def threads(function: str, value: Any) -> int | None:
    """``num_threads``: an int in 1..=:data:`MAX_THREADS` (a typed error otherwise), or None for
    the default: inside a Ray worker the CPUs Ray assigned to it, elsewhere None (rayon's global
    pool, one thread per core). One thread steps in the caller's thread and starts no pool."""
    if value is None:
        return ray_worker_cpus()
    return integer(function, "num_threads", value, 1, MAX_THREADS)


def resolve(
    function: str,
    default: str | None,
    scenario: ScenarioArg,
    action_mode: str | None,
    normalize_observations: bool | None = None,
) -> tuple[str, list[str]]:
    """(source, overrides): a TOML path or built-in name, and ``field.path=value`` strings, for
    the ``scenario=``, ``action_mode=`` and ``normalize_observations=`` arguments of
    ``function``; ``default`` is the env's built-in scenario (None: a scenario file is required).
    ``normalize_observations`` True/False sets ``task.observation`` to ``"normalized"``/``"raw"``
    (after the scenario's own overrides); None keeps the scenario's."""
    overrides: list[str] = []
    if default is None and (scenario is None or isinstance(scenario, Mapping)):
        raise invalid_argument(function, "scenario", "this class has no built-in scenario: give a TOML file")
    if scenario is None:
        source = default
    elif isinstance(scenario, Mapping):
        source = default
        for key, value in scenario.items():
            if not isinstance(key, str):
                raise WrongTypeError(f"scenario override keys are dotted field paths, got {key!r}")
            overrides.append(f"{key}={toml_literal(value)}")
        _once_each(function, scenario)
    elif isinstance(scenario, (str, os.PathLike)):
        source = os.fspath(scenario)
    else:
        raise invalid_argument(
            function, "scenario", f"{type(scenario).__name__}, expected a TOML path or a dict of overrides"
        )
    if action_mode is not None:
        if action_mode not in ACTION_MODES:
            raise unknown_argument_choice(function, "action_mode", action_mode, list(ACTION_MODES))
        overrides.append(f'controller.action_mode="{action_mode}"')
    if normalize_observations is not None:
        if not isinstance(normalize_observations, bool):
            raise invalid_argument(
                function, "normalize_observations", f"{normalize_observations!r}: expected True, False or None"
            )
        overrides.append(f'task.observation="{"normalized" if normalize_observations else "raw"}"')
    assert source is not None  # the check above
    return source, overrides


def _once_each(function: str, scenario: Mapping[str, Any]) -> None:
    """Refuses a scenario dict that sets a field twice: as a dotted key and inside a table
    (``{"a.b": 1, "a": {"b": 2}}``), or under two spellings of one path (``"a.b"``, ``"a.b "``);
    otherwise the last would silently win."""
    leaves: dict[tuple[str, ...], str] = {}
    # Every proper prefix of a leaf, with the leaf's spelling (a linear-time check).
    inner: dict[tuple[str, ...], str] = {}

    def visit(path: tuple[str, ...], spelled: str, value: Any) -> None:
        if isinstance(value, Mapping) and value:
            for k, v in value.items():
                if isinstance(k, str):
                    visit(path + tuple(p.strip() for p in k.split(".")), f"{spelled}.{k}", v)
            return
        clash = next((path[:n] for n in range(1, len(path) + 1) if path[:n] in leaves), None)
        where = leaves.get(clash) if clash is not None else inner.get(path)
        if where is not None:
            field = ".".join(clash if clash is not None else path)
            raise invalid_argument(
                function, "scenario", f"the field `{field}` is set twice ({where!r} and {spelled!r})"
            )
        leaves[path] = spelled
        for n in range(1, len(path)):
            inner.setdefault(path[:n], spelled)

    for key, value in scenario.items():
        visit(tuple(p.strip() for p in key.split(".")), key, value)


def reset_options(options: dict[str, Any] | None, robot: str) -> dict[str, Any]:
    """gymnasium ``reset(options=...)`` → the native reset's keyword arguments (the single env's
    and, applied alike to every env reset, the vector env's)."""
    if not options:
        return {}
    allowed = {"payload_kg"} | (
        {"target_chamber_length_m"} if robot == "bha" else {"target_alpha_deg", "target_beta_deg", "target_length_m"}
    )
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise unknown_argument_choice("reset", "options", unknown[0], sorted(allowed))
    out: dict[str, Any] = {}

    def number(key: str) -> float:
        value = options[key]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
            raise invalid_argument("reset", f"options['{key}']", f"{type(value).__name__} {value!r}, expected a number")
        return float(value)

    if "payload_kg" in options:
        out["payload_kg"] = number("payload_kg")
    if robot == "bha" and "target_chamber_length_m" in options:
        try:
            raw = np.asarray(options["target_chamber_length_m"])
            if raw.dtype.kind not in "iuf":
                raise TypeError(raw.dtype)
            lengths = raw.astype(np.float64).ravel()
        except (TypeError, ValueError):
            raise invalid_argument(
                "reset", "options['target_chamber_length_m']", "expected a list of numbers"
            ) from None
        out["target_lengths"] = [float(x) for x in lengths]
    keys = ("target_alpha_deg", "target_beta_deg", "target_length_m")
    if any(k in options for k in keys):
        missing = [k for k in keys if k not in options]
        if missing:
            raise invalid_argument("reset", "options", f"a target needs all of {list(keys)}; missing {missing}")
        out["target"] = (np.deg2rad(number(keys[0])), np.deg2rad(number(keys[1])), number(keys[2]))
    return out


def flag(function: str, argument: str, value: Any) -> bool:
    """A bool argument: ``True``/``False`` or a NumPy bool, never a truthy stand-in (``None``,
    ``"no"``, ``2``), which would silently pick a mode."""
    if not isinstance(value, (bool, np.bool_)):
        raise invalid_argument(function, argument, f"{type(value).__name__} {value!r}, expected True or False")
    return bool(value)


def check_shape(action: Any, shape: tuple[int, ...]) -> None:
    """Raises ActionShapeError unless ``action`` has exactly ``shape``."""
    got = tuple(getattr(action, "shape", ()))
    if got != shape:
        size = int(math.prod(got)) if got else 1
        err = ActionShapeError(f"action has shape {got}, expected {shape}")
        err.expected, err.got = int(math.prod(shape)), size
        raise err


class ActionForm:
    """An action space as Python sees it: its gymnasium space (``Box(-1, 1)`` when normalised,
    else the physical bounds), the conversion of any array-like to a float64 array of the right
    shape, and the opt-in clip. What a valid action is, and the map of [−1, 1] onto the bounds,
    are the native env's (``BoxSpace::check_action`` and ``to_physical`` in the core)."""

    def __init__(self, low: Any, high: Any, normalize: bool):
        import numpy as np

        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        self.normalize = normalize

    def space(self, n_envs: int | None = None) -> Any:
        import numpy as np
        from gymnasium import spaces

        if self.normalize:
            return spaces.Box(-1.0, 1.0, shape=self.low.shape, dtype=np.float32)
        return spaces.Box(self.low, self.high, dtype=np.float64)

    def as_float64(self, action: Any, shape: tuple[int, ...] | None) -> Any:
        """``action`` as a float64 array of exactly ``shape``, its values unchecked; an
        ``ActionError`` for anything that is not a rectangular array of real numbers."""
        import numpy as np

        from .exceptions import ActionError

        try:
            raw = np.asarray(action)
        except ValueError as e:
            # A ragged list ([[1, 2], [3]]) cannot be an array: an action error, not ValueError.
            raise ActionError(f"action is not a rectangular array of numbers: {e}") from None
        if raw.dtype.kind not in "biuf":
            raise ActionError(f"action must be real numbers, got dtype {raw.dtype} ({type(action).__name__})")
        a = raw.astype(np.float64)
        check_shape(a, shape or ())
        return a

    def clip(self, action: Any, space: Any) -> Any:
        """``action`` (checked for shape and dtype) with its finite entries clipped to the
        bounds of ``space`` (``clip_actions=True``); NaN and inf stay, to raise when checked."""
        import numpy as np

        a = self.as_float64(action, space.shape)
        return np.where(np.isfinite(a), np.clip(a, space.low, space.high), a)
