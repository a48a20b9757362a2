"""Train reference agents (Stable-Baselines3 PPO or SAC) on softpneu's Reach tasks and log their
learning curves: return against env steps and wall time, env-steps/s, and the share of time
spent in the simulator.

Needs ``pip install stable-baselines3`` (torch). Every run trains on :mod:`softpneu.sb3`'s
native vector env under ``VecMonitor`` and ``VecNormalize`` (observations and rewards), with
torch on one thread, and ends with a deterministic ``softpneu.evaluate`` of the agent on fixed
episodes.

Run::

    python examples/train.py --algo ppo --env ExtenSA-Reach-v0 --steps 300000 --seeds 0 1 2
    python examples/train.py --plot results/train     # learning-curve PNGs from the logs there

Writes into ``--out`` (default ``results/train``), per run ``{env}_{algo}_s{seed}``: ``.csv``
(one row per log point: env steps, wall s, mean return of the last 20 training episodes,
env-steps/s, simulator share), ``.json`` (settings, totals, the final evaluation), the agent
(``.zip``) and its ``VecNormalize`` statistics (``_vecnormalize.pkl``).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import time

import numpy as np

#: Hyper-parameters per algorithm (SB3 names), the same for every task. PPO: SB3's defaults
#: except a shorter horizon (the tasks reward the current pose; an action's effect is over in
#: well under a second) and 8 envs × 256 steps per update. SAC: SB3's defaults (learning rate,
#: 256×256 networks) except the same γ, one gradient step per vector step of the 8 envs, a smaller
#: buffer and a shorter warm-up.
HYPER = {
    "ppo": dict(
        n_steps=256, batch_size=256, n_epochs=10, gamma=0.98, gae_lambda=0.95, learning_rate=3e-4, ent_coef=0.0
    ),
    "sac": dict(
        gamma=0.98,
        learning_rate=3e-4,
        buffer_size=300_000,
        learning_starts=5_000,
        batch_size=256,
        train_freq=1,
        gradient_steps=1,
        tau=0.005,
    ),
}
NUM_ENVS = 8


def train(
    algo: str,
    env_id: str,
    steps: int,
    seed: int,
    out: str,
    log_every: int = 10_000,
    eval_episodes: int = 16,
    hyper: dict | None = None,
):
    """Trains one agent; returns the run's summary (also written to ``{out}/{name}.json``).
    ``hyper`` overrides entries of :data:`HYPER` for this run."""
    import softpneu
    import torch
    from softpneu.sb3 import NormalizedAgent, make_vec_env
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)
    short = env_id.split("/", 1)[-1]
    name = f"{short}_{algo}_s{seed}"
    os.makedirs(out, exist_ok=True)
    env = make_vec_env(short, NUM_ENVS, seed=seed, num_threads=1, info_keys=())
    venv = VecNormalize(VecMonitor(env), gamma={**HYPER[algo], **(hyper or {})}["gamma"])
    cls = {"ppo": PPO, "sac": SAC}[algo]
    hyper = {**HYPER[algo], **(hyper or {})}
    agent = cls("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **hyper)
    rows: list[dict[str, float]] = []
    t0 = time.perf_counter()

    class Log(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next = 0

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next += log_every
                wall = time.perf_counter() - t0
                buf = [e["r"] for e in list(self.model.ep_info_buffer)[-20:]]
                rows.append(
                    dict(
                        env_steps=self.num_timesteps,
                        wall_s=wall,
                        ep_return=float(np.mean(buf)) if buf else float("nan"),
                        episodes=len(self.model.ep_info_buffer),
                        steps_per_s=self.num_timesteps / wall if wall > 0 else float("nan"),
                        sim_share=env.native_seconds / wall if wall > 0 else float("nan"),
                    )
                )
            return True

    agent.learn(total_timesteps=steps, callback=Log())
    wall = time.perf_counter() - t0
    buf = [e["r"] for e in list(agent.ep_info_buffer)[-20:]]
    rows.append(
        dict(
            env_steps=agent.num_timesteps,
            wall_s=wall,
            ep_return=float(np.mean(buf)) if buf else float("nan"),
            episodes=len(agent.ep_info_buffer),
            steps_per_s=agent.num_timesteps / wall,
            sim_share=env.native_seconds / wall,
        )
    )
    agent.save(os.path.join(out, f"{name}.zip"))
    venv.save(os.path.join(out, f"{name}_vecnormalize.pkl"))
    ev = softpneu.evaluate(NormalizedAgent(agent, venv), short, episodes=eval_episodes, seed=10_000, name=algo)
    returns = ev.values("return")
    summary = dict(
        name=name,
        algo=algo,
        env_id=short,
        seed=seed,
        steps=int(agent.num_timesteps),
        num_envs=NUM_ENVS,
        hyper=hyper,
        wall_s=wall,
        steps_per_s=agent.num_timesteps / wall,
        sim_share=env.native_seconds / wall,
        eval_seed=10_000,
        eval_episodes=eval_episodes,
        eval_return_mean=float(np.mean(returns)),
        eval_return_std=float(np.std(returns, ddof=1)) if len(returns) > 1 else float("nan"),
    )
    with open(os.path.join(out, f"{name}.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out, f"{name}.json"), "w") as f:
        json.dump(summary, f, indent=2)
    venv.close()
    return summary


def plot(out: str) -> list[str]:
    """One PNG per task and x axis (env steps, wall time): mean and min–max over seeds per algorithm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs: dict[tuple[str, str], list[dict[str, np.ndarray]]] = {}
    for path in sorted(pathlib.Path(out).glob("*.csv")):
        meta = path.with_suffix(".json")
        if not meta.exists():
            continue
        info = json.loads(meta.read_text())
        with open(path) as f:
            rows = list(csv.DictReader(f))
        cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
        runs.setdefault((info["env_id"], info["algo"]), []).append(cols)
    written = []
    for env_id in sorted({e for e, _ in runs}):
        for x, label in (("env_steps", "env steps"), ("wall_s", "wall time (s)")):
            fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
            for (e, algo), seeds in sorted(runs.items()):
                if e != env_id:
                    continue
                # Common grid: the log points of the shortest run (all runs log at the same steps).
                n = min(len(s["env_steps"]) for s in seeds)
                xs = np.mean([s[x][:n] for s in seeds], axis=0)
                ys = np.array([s["ep_return"][:n] for s in seeds])
                ok = np.isfinite(ys).all(axis=0)  # from the first log point where every seed has ended an episode
                xs, ys = xs[ok], ys[:, ok]
                ax.plot(xs, ys.mean(axis=0), label=f"{algo.upper()} ({len(seeds)} seeds)")
                ax.fill_between(xs, ys.min(axis=0), ys.max(axis=0), alpha=0.25)
            ax.set_xlabel(label + (" (mean over seeds)" if x == "wall_s" else ""))
            ax.set_ylabel("training episode return (last 20 episodes)")
            ax.set_title(f"{env_id}: mean and min–max over seeds")
            ax.grid(alpha=0.3)
            ax.legend()
            fig.tight_layout()
            path = os.path.join(out, f"{env_id}_{x}.png")
            fig.savefig(path)
            plt.close(fig)
            written.append(path)
    return written


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=sorted(HYPER), default="ppo")
    parser.add_argument("--env", default="ExtenSA-Reach-v0")
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", default="results/train")
    parser.add_argument("--log-every", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=16)
    parser.add_argument("--plot", metavar="DIR", help="only draw the learning curves of the runs in DIR")
    args = parser.parse_args(argv)
    if args.plot:
        for p in plot(args.plot):
            print(p)
        return
    for seed in args.seeds:
        s = train(args.algo, args.env, args.steps, seed, args.out, args.log_every, args.eval_episodes)
        print(
            f"{s['name']}: {s['steps']} steps in {s['wall_s']:.0f} s ({s['steps_per_s']:.0f} steps/s, "
            f"simulator {100 * s['sim_share']:.0f} %), eval return {s['eval_return_mean']:.1f} ± {s['eval_return_std']:.1f}",
            flush=True,
        )
    plot(args.out)


if __name__ == "__main__":
    main()
