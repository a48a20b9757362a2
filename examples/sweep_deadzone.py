"""How the embedded controller's deadzone trades accuracy for valve wear: the paper's feed-forward
(ExtenSA) and a Python policy swept over ``controller.deadzone_kpa`` on the same episodes, on a
Ray cluster (a local one is started if none is running) or locally.

Run: ``python examples/sweep_deadzone.py [--backend ray|local] [--episodes N] [--out DIR]``;
docs/cluster.md explains it. The numbers are the same on either backend, bit for bit.
"""

from __future__ import annotations

import argparse

import numpy as np
import softpneu


class Sway:
    """A per-env policy with state: the bellows' setpoints swept slowly around their middle
    (copied for every episode, so its step counter starts at 0 in each)."""

    def __init__(self, period_steps: int = 200):
        self.period, self.t = period_steps, 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.t += 1
        phase = 2 * np.pi * (self.t / self.period + np.arange(6) / 6)
        return 0.3 * np.sin(phase)


def main(
    backend: str = "ray", episodes: int = 8, out: str | None = "results/sweep_deadzone", episode_s: float = 5.0
) -> softpneu.Sweep:
    sweep = softpneu.sweep(
        {"model-ff": "model-ff", "sway": Sway()},
        ["ExtenSA-Reach-v1"],
        grid={"controller.deadzone_kpa": [0.5, 2.0, 5.0, 10.0]},
        episodes=episodes,
        seed=0,
        scenario={"task.episode_s": episode_s},
        backend=backend,
        out=out,
    )
    print(sweep.markdown)
    return sweep


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["ray", "local"], default="ray")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--episode-s", type=float, default=5.0, help="episode length, s")
    parser.add_argument("--out", default="results/sweep_deadzone")
    args = parser.parse_args()
    main(args.backend, args.episodes, args.out, args.episode_s)
