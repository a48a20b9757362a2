"""The papers' models and estimators (softpneu's Rust baselines), for use on any env.

ExtenSA (Chen et al.):

- ``PaperModel``: Eq. 4–8 with identified parameters; ``configuration`` (Eq. 5), ``pressures``
  (the minimum-norm Eq. 8), ``direct_mass`` (Eq. 11, may be negative), ``state_change_mass`` (Eq. 16).
- ``LoadEstimator``: streams (α, L, pressures) through a moving window and gives the direct, ΔA
  and ΔE estimates against a marked free state.
- ``feed_forward(alpha, beta, length, env)``: Eq. 8 setpoints clipped to an env's action range.

BHA (Queißer et al.):

- ``InverseEquilibriumModel.fit("linear" | "celm", lengths, pressures)``: Eq. 5 or the
  constrained ELM of Eq. 3–4 (a Clarabel QP with monotonicity and pressure bounds).
- ``cross_validate``: Eq. 6 with one fold per trial; ``convergence_time``: Fig. 4's tube metric;
  ``threshold_from_resting_errors``: the compliance threshold T = mean + 2σ.
- ``LengthController`` (Fig. 2): the models' feed-forward plus the low-gain PID on the chamber
  lengths; ``CompliantController`` (Fig. 6): the active compliant mode around it.
  ``length_controller(env, models, target_m)`` and ``compliant_controller(env, models,
  threshold_mbar)`` build them with an env's physical setpoint ranges.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._softpneu import (
    CompliantController,
    InverseEquilibriumModel,
    LengthController,
    LoadEstimator,
    PaperModel,
    convergence_time,
    cross_validate,
    threshold_from_resting_errors,
)


def feed_forward(alpha: float, beta: float, length: float, env: Any, model: PaperModel | None = None) -> np.ndarray:
    """The paper's model-based feed-forward (Eq. 8) for a configuration command (α, β in rad, L in
    m), as physical setpoints (kPa) clipped per bellows to ``env``'s physical action range; a
    command that needs more gets the nearest feasible pressure per bellows."""
    from . import _config

    robot = getattr(getattr(env, "unwrapped", None), "robot", None)
    if robot != "extensa":
        raise _config.invalid_argument(
            "feed_forward", "env", f"{type(env).__name__} (robot {robot!r}): the paper's model drives the ExtenSA"
        )
    space = getattr(env.unwrapped, "physical_action_space", env.unwrapped.action_space)
    p = (model or PaperModel()).pressures(alpha, beta, length)
    return np.clip(p, space.low[: p.size], space.high[: p.size])


def _gains(function: str, gains: dict[str, Any]) -> dict[str, Any]:
    """The PID gains a controller takes (``kp``, ``ki``, ``kd``); another name is refused."""
    from . import _config

    for name in gains:
        if name not in ("kp", "ki", "kd"):
            raise _config.unknown_argument_choice(function, "gains", name, ["kp", "ki", "kd"])
    return gains


def _ranges(env: Any) -> tuple[list[float], list[float]]:
    space = getattr(env.unwrapped, "physical_action_space", env.unwrapped.action_space)
    return [float(x) for x in space.low], [float(x) for x in space.high]


def length_controller(
    env: Any, models: list[InverseEquilibriumModel] | None, target_m: Any, **gains: float
) -> LengthController:
    """The BHA length controller (Fig. 2) for ``env``: feed-forward from ``models`` (one per
    segment; None for the PID alone) plus the low-gain PID, holding ``target_m`` (one length per
    chamber, m), its setpoints (kPa) clipped to the env's physical action range. ``gains``:
    ``kp``, ``ki``, ``kd`` in mbar per m, per m·s and per m/s."""
    low, high = _ranges(env)
    return LengthController(models, target_m, low, high, **_gains("length_controller", gains))


def compliant_controller(
    env: Any, models: list[InverseEquilibriumModel], threshold_mbar: float, target_m: Any, **gains: float
) -> CompliantController:
    """The active compliant mode (Fig. 6) around :func:`length_controller`: a segment whose
    measured pressures depart from its model's equilibrium by more than ``threshold_mbar`` takes
    its measured lengths as the new target."""
    low, high = _ranges(env)
    return CompliantController(
        models, list(target_m), low, high, threshold_mbar, **_gains("compliant_controller", gains)
    )


__all__ = [
    "CompliantController",
    "InverseEquilibriumModel",
    "LengthController",
    "LoadEstimator",
    "PaperModel",
    "compliant_controller",
    "convergence_time",
    "cross_validate",
    "feed_forward",
    "length_controller",
    "threshold_from_resting_errors",
]
