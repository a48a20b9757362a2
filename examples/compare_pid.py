"""A PID written in a few lines of Python, compared with the papers' baselines on ExtenSA-Reach-v1
and BHA-Reach-v2 over the same episodes (targets drawn by the same seeds).

Run: ``python examples/compare_pid.py [--episodes N] [--out DIR]``; docs/compare.md explains it.
"""

from __future__ import annotations

import argparse

import numpy as np
import softpneu
from softpneu.baselines import PaperModel

# Where each block of the observation sits (``obs[:, EXTENSA["pose"]]``), from the envs themselves.
EXTENSA = softpneu.obs_layout("ExtenSA-Reach-v1")
BHA = softpneu.obs_layout("BHA-Reach-v2")


class ExtenSAPI:
    """The paper's feed-forward (Eq. 8) on a command corrected by a PI on the measured (u, v, L):
    the integral removes the static model error that the open-loop feed-forward leaves."""

    batched = True  # called with all envs of a wave at once: obs (n, 12) -> setpoints (n, 6)
    normalize_actions = False  # physical setpoints, kPa gauge

    def __init__(self, ki=2.0, low=-90.0, high=200.0, dt=0.01):
        self.model, self.ki, self.low, self.high, self.dt = PaperModel(), ki, low, high, dt

    def reset(self, obs):
        self.integral = np.zeros((obs.shape[0], 3))

    def __call__(self, obs):
        measured, reference = obs[:, EXTENSA["pose"]], obs[:, EXTENSA["target_pose"]]  # (u, v, L), (u*, v*, L*)
        self.integral = np.clip(self.integral + (reference - measured) * self.dt, -0.2, 0.2)
        u, v, length = (reference + self.ki * self.integral).T
        p = [self.model.pressures(np.hypot(a, b), np.arctan2(b, a), c) for a, b, c in zip(u, v, length)]
        return np.clip(p, self.low, self.high)


class BHAPID:
    """A PI on the nine chamber lengths (mbar from m), stiffer than the paper's low-gain PID."""

    batched = True  # obs (n, 27): lengths, pressures, targets -> setpoints (n, 9)
    normalize_actions = False

    def __init__(self, kp=8000.0, ki=4000.0, dt=0.01):
        self.kp, self.ki, self.dt = kp, ki, dt
        self.high = np.repeat([80.0, 100.0, 120.0], 3)  # kPa, per segment

    def reset(self, obs):
        self.integral = np.zeros((obs.shape[0], 9))

    def __call__(self, obs):
        error = obs[:, BHA["target_lengths"]] - obs[:, BHA["lengths"]]
        self.integral = np.clip(self.integral + error * self.dt, -0.3, 0.3)
        return np.clip((self.kp * error + self.ki * self.integral) / 10.0, 0.0, self.high)


def main(episodes=8, out="results/compare"):
    comparison = softpneu.compare(
        {
            "my-pid": {"ExtenSA-Reach-v1": ExtenSAPI(), "BHA-Reach-v2": BHAPID()},
            "model-ff": "model-ff",
            "pid": "pid",
            "ff+pid-lm": "ff+pid-lm",
            "ff+pid-celm": "ff+pid-celm",
        },
        ["ExtenSA-Reach-v1", "BHA-Reach-v2"],
        episodes=episodes,
        seed=0,
        out=out,
    )
    print(comparison.markdown)
    return comparison


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--out", default="results/compare")
    args = parser.parse_args()
    main(args.episodes, args.out)
