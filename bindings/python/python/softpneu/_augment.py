"""Observations with their history and the last action (``history=k``, ``last_action=True``),
for single and vector envs alike: envs along the first axis."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _config


def check(function: str, history: Any, last_action: Any) -> tuple[int, bool]:
    """The checked options: ``history`` an int in 1..=64, ``last_action`` a bool."""
    k = _config.integer(function, "history", history, 1, 64)
    if not isinstance(last_action, (bool, np.bool_)):
        raise _config.invalid_argument(
            function, "last_action", f"{type(last_action).__name__} {last_action!r}, expected a bool"
        )
    return k, bool(last_action)


class Augment:
    """The last ``history`` observations (oldest first) and, with ``last_action``, the action
    that led to the newest, concatenated per env. After a reset the history is the reset
    observation repeated and the last action zero."""

    def __init__(self, history: int, last_action: bool, num_envs: int, obs_dim: int, act_dim: int):
        self.k, self.last_action = history, last_action
        self.obs = np.zeros((num_envs, history, obs_dim), np.float32)
        self.act = np.zeros((num_envs, act_dim), np.float32)

    @property
    def active(self) -> bool:
        return self.k > 1 or self.last_action

    def bounds(self, obs_low: Any, obs_high: Any, act_low: Any, act_high: Any) -> tuple[np.ndarray, np.ndarray]:
        """The augmented observation's bounds from one observation's and one action's."""
        low = [np.tile(np.asarray(obs_low, np.float32), self.k)]
        high = [np.tile(np.asarray(obs_high, np.float32), self.k)]
        if self.last_action:
            low.append(np.asarray(act_low, np.float32))
            high.append(np.asarray(act_high, np.float32))
        return np.concatenate(low), np.concatenate(high)

    def names(self, obs_names: list[str], act_names: list[str]) -> list[str]:
        """The augmented observation's entry names: ``name@-j`` for the observation j steps
        back (the newest keeps its name), ``last_action:name`` for the last action."""
        out = [f"{n}@-{j}" if j else n for j in range(self.k - 1, -1, -1) for n in obs_names]
        if self.last_action:
            out += [f"last_action:{n}" for n in act_names]
        return out

    def layout(self, blocks: list[tuple[str, int, int]], obs_dim: int, act_dim: int) -> dict[str, slice]:
        """The augmented observation's blocks by name: the newest observation's (its blocks
        shifted past the ``history - 1`` older ones) and, with ``last_action``, the last action."""
        shift = (self.k - 1) * obs_dim
        out = {name: slice(shift + start, shift + stop) for name, start, stop in blocks}
        if self.last_action:
            out["last_action"] = slice(self.k * obs_dim, self.k * obs_dim + act_dim)
        return out

    def reset(self, obs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Observations (num_envs, d) just reset (where ``mask``, else all) → augmented."""
        sel = slice(None) if mask is None else mask
        self.obs[sel] = np.asarray(obs)[sel][:, None, :]
        self.act[sel] = 0.0
        return self.compose()

    def step(self, obs: np.ndarray, actions: np.ndarray, reset: np.ndarray | None = None) -> np.ndarray:
        """Observations after a step with ``actions`` → augmented; ``reset`` marks the envs whose
        observation is a new episode's first (a vector env's autoreset)."""
        self.obs[:, :-1] = self.obs[:, 1:]
        self.obs[:, -1] = obs
        self.act[:] = actions
        if reset is not None and reset.any():
            self.obs[reset] = np.asarray(obs)[reset][:, None, :]
            self.act[reset] = 0.0
        return self.compose()

    def compose(self) -> np.ndarray:
        parts = [self.obs.reshape(self.obs.shape[0], -1)]
        if self.last_action:
            parts.append(self.act)
        return np.concatenate(parts, axis=1)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.obs.copy(), self.act.copy()

    def restore(self, state: tuple[np.ndarray, np.ndarray]) -> None:
        self.obs, self.act = state[0].copy(), state[1].copy()
