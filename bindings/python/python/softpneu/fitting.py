"""System identification: fit a scenario's parameters to a rig's logs (docs/fitting.md).

:func:`fit` is ``softpneu fit`` from Python: the same replay, solver and numbers.
"""

from __future__ import annotations

import json
import numbers
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import _config
from ._softpneu import fit_json


def fit(
    scenario: str | os.PathLike[str],
    logs: Sequence[str | os.PathLike[str]],
    params: Sequence[str],
    *,
    overrides: Sequence[str] = (),
    starts: int | None = None,
    seed: int = 0,
    loss: str = "linear",
    weights: Mapping[str, float] | None = None,
    signals: Sequence[str] | None = None,
    noise_samples: int | None = None,
    refits: int | None = None,
    bootstrap: int = 0,
) -> dict[str, Any]:
    """Fit scenario fields to recorded logs by replaying their inputs through the twin.

    Parameters
    ----------
    scenario : str or os.PathLike
        The twin: a scenario TOML file, or a built-in scenario name.
    logs : sequence of str or os.PathLike
        Logs in the columns ``softpneu run`` writes (``time_s``, the commanded inputs, the
        measured signals): CSV, or ``.npz`` with one 1-D float64 array per column
        (``np.savez``); several experiments on the same rig are fitted together.
    params : sequence of str
        Fields to fit, ``"FIELD"`` or ``"FIELD=LO..HI"`` (without a box, the documented range),
        e.g. ``"tube.length_m=0.5..5"``, ``"pressure_sensor.delay_s=0..0.02"``.
    overrides : sequence of str, optional
        ``"field=value"`` settings of the twin applied in every replay.
    starts : int, optional
        Starts: the first at the scenario's values, the others drawn in the box from ``seed``.
        By default one, and 5 more drawn when its end looks like a local minimum (σ² > 2,
        residuals correlated from row to row, a value on its bound).
    seed : int, default 0
        Seed of the drawn starts and of the replay's reset.
    loss : {"linear", "huber"}, default "linear"
        Least squares, or Huber's loss (threshold 1.345 noise standard deviations).
    weights : mapping of str to float, optional
        Weight per signal (``"pressure_meas_0_kpa"``, ``"imu_u_deg"``, ``"imu_v_deg"``,
        ``"wire_length_m"``) instead of 1 / the sensor's noise standard deviation.
    signals : sequence of str, optional
        Fit only these signals (default: every signal the logs have).
    noise_samples : int, optional
        Noise realisations each replay averages over (docs/fitting.md, "Closed-loop logs"):
        ``0`` is the noise-free replay; by default 8 for closed-loop logs (pressure mode, on-off
        valves, a noisy pressure sensor, no valve log) and 0 for open-loop ones. At most 1024.
    refits : int, optional
        Refits of an averaged replay, each from the fit's result on its own independent set of
        noise realisations (docs/fitting.md, "Closed-loop logs"): the estimate is their mean,
        the intervals carry their spread, and
        ``diagnostics["refits"]`` lists each one's estimate. By default 3 for an averaged
        replay; a deterministic replay takes none (any other number is an error). At most 64.
    bootstrap : int, default 0
        Parametric bootstrap replicates: logs simulated from the fitted twin with its sensors'
        noise, each refitted; ``params[field]["ci95_bootstrap"]`` is then the 2.5 and 97.5
        percentiles beside the linearised ``ci95``. Each replicate costs about one fit. At most
        1000.

    Returns
    -------
    dict
        What ``softpneu fit`` writes to ``fit.json``: ``params[field]["value"]``,
        ``["ci95"]`` (two numbers), ``["std"]``, ``["initial"]``, ``["bounds"]``;
        ``correlation`` (``fields``, ``matrix``); ``signals[name]["rms_before"]`` and
        ``["rms_after"]``; ``cost_before``, ``cost_after``, ``sigma2``, ``condition``,
        ``starts``, ``warnings``, ``replay`` (``mode``, ``noise_samples``, ``commanded_logs``),
        ``diagnostics``; and ``fitted_toml``, the include-able override file's text.

    Raises
    ------
    softpneu.exceptions.LogError
        A log that cannot be replayed; ``file``, ``column`` and ``row`` name where.
    softpneu.exceptions.ArgumentError
        An unknown field, a box outside the field's range, a bad loss or weight.
    softpneu.exceptions.ScenarioError
        A scenario that cannot be loaded.

    Examples
    --------
    >>> r = softpneu.fit("rig.toml", ["rig.csv"], ["tube.length_m=0.5..5"])  # doctest: +SKIP
    >>> r["params"]["tube.length_m"]["ci95"]  # doctest: +SKIP
    [2.98, 3.02]
    """
    text = fit_json(
        _path("scenario", scenario),
        [_path(f"logs[{k}]", p) for k, p in enumerate(_sequence("logs", logs))],
        _strings("params", params),
        _strings("overrides", overrides),
        None if starts is None else _config.integer("fit", "starts", starts, 1, 1000),
        _config.seed("fit", seed),
        _string("loss", loss),
        _weights(weights),
        None if signals is None else _strings("signals", signals),
        None if noise_samples is None else _config.integer("fit", "noise_samples", noise_samples, 0, 1024),
        None if refits is None else _config.integer("fit", "refits", refits, 0, 64),
        _config.integer("fit", "bootstrap", bootstrap, 0, 1000),
    )
    result: dict[str, Any] = json.loads(text)
    return result


def _path(argument: str, value: Any) -> str:
    if not isinstance(value, (str, os.PathLike)):
        raise _config.invalid_argument("fit", argument, f"{type(value).__name__} {value!r}, expected a path")
    return os.fspath(value)


def _sequence(argument: str, value: Any) -> list[Any]:
    if isinstance(value, (str, bytes, os.PathLike)) or not isinstance(value, Sequence):
        raise _config.invalid_argument("fit", argument, f"{type(value).__name__} {value!r}, expected a list")
    return list(value)


def _string(argument: str, value: Any) -> str:
    if not isinstance(value, str):
        raise _config.invalid_argument("fit", argument, f"{type(value).__name__} {value!r}, expected a str")
    return value


def _strings(argument: str, value: Any) -> list[str]:
    return [_string(f"{argument}[{k}]", v) for k, v in enumerate(_sequence(argument, value))]


def _weights(weights: Any) -> list[tuple[str, float]]:
    """``weights``: a mapping of signal names to finite numbers (not bools)."""
    if weights is None:
        return []
    if not isinstance(weights, Mapping):
        raise _config.invalid_argument(
            "fit", "weights", f"{type(weights).__name__} {weights!r}, expected a dict of signal: weight"
        )
    out = []
    for k, v in weights.items():
        name = _string("weights", k)
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.floating, np.integer)):
            raise _config.invalid_argument("fit", f"weights[{name!r}]", f"{type(v).__name__} {v!r}, expected a number")
        out.append((name, float(v)))
    return out
