"""Train reference agents (Stable-Baselines3 PPO or SAC) on softpneu's Reach tasks and log their
learning curves: return against env steps and wall time, env-steps/s, and the share of time
spent in the simulator.

Needs ``pip install stable-baselines3`` (torch). Every run trains on :mod:`softpneu.sb3`'s
native vector env under ``VecMonitor`` and ``VecNormalize`` (observations and rewards), with
torch on one thread, and ends with a deterministic ``softpneu.evaluate`` of the agent on fixed
episodes.

Run::

    python examples/train.py --algo ppo --env ExtenSA-Reach-v1 --steps 300000 --seeds 0 1 2
    python examples/train.py --plot results/train     # learning-curve PNGs from the logs there
    python examples/train.py --compare results/train  # the saved agents against the baselines

Writes into ``--out`` (default ``results/train``), per run ``{env}_{algo}_s{seed}``: ``.csv``
(one row per log point: env steps, wall s, mean return of the last 20 training episodes,
env-steps/s, simulator share), ``.json`` (settings, totals, the final evaluation), the agent
(``.zip``) and its ``VecNormalize`` statistics (``_vecnormalize.pkl``).
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import os
import pathlib
import time

import numpy as np

#: Hyper-parameters per algorithm (SB3 names), the same for every task. PPO: SB3's defaults except
#: a shorter horizon (γ = 0.98: the tasks reward the current pose, and an action's effect is over
#: in well under a second), 8 envs × 256 steps per update, 256×256 networks, a larger learning
#: rate and a smaller initial action noise (σ = e⁻¹ ≈ 0.37 of the [−1, 1] range instead of 1,
#: which clips about a third of the actions at the bounds); docs/rl.md has the trials that chose them. SAC: SB3's defaults (learning rate,
#: 256×256 networks) except the same γ, one gradient step per vector step of the 8 envs, a
#: smaller buffer and a shorter warm-up.
HYPER = {
    "ppo": dict(
        n_steps=256,
        batch_size=256,
        n_epochs=10,
        gamma=0.98,
        gae_lambda=0.95,
        learning_rate=1e-3,
        ent_coef=0.0,
        policy_kwargs=dict(log_std_init=-1.0, net_arch=[256, 256]),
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
    "td3": dict(
        gamma=0.98,
        learning_rate=1e-3,
        buffer_size=300_000,
        learning_starts=5_000,
        batch_size=256,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs=dict(net_arch=[256, 256]),
        noise_std=0.1,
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
    scenario: dict | None = None,
    tag: str = "",
):
    """Trains one agent; returns the run's summary (also written to ``{out}/{name}.json``).
    ``hyper`` overrides entries of :data:`HYPER` for this run; ``scenario`` (overrides by dotted
    field path) is passed to the env for training and evaluation; ``tag`` is appended to the
    run's name."""
    import softpneu
    import torch
    from softpneu.sb3 import NormalizedAgent, make_vec_env
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)
    short = env_id.split("/", 1)[-1]
    name = f"{short}_{algo}{tag}_s{seed}"
    os.makedirs(out, exist_ok=True)
    env = make_vec_env(short, NUM_ENVS, seed=seed, num_threads=1, info_keys=(), scenario=scenario or None)
    venv = VecNormalize(VecMonitor(env), gamma={**HYPER[algo], **(hyper or {})}["gamma"])
    cls = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]
    hyper = copy.deepcopy({**HYPER[algo], **(hyper or {})})  # SB3 writes into policy_kwargs
    kwargs = {k: v for k, v in hyper.items() if k != "noise_std"}
    if "noise_std" in hyper:  # TD3's exploration: Gaussian noise on the normalised actions
        dim = env.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(dim), np.full(dim, hyper["noise_std"]))
    agent = cls("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **kwargs)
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
    ev = softpneu.evaluate(
        NormalizedAgent(agent, venv), short, episodes=eval_episodes, seed=10_000, name=algo, scenario=scenario or None
    )
    returns = ev.values("return")
    summary = dict(
        name=name,
        algo=algo,
        env_id=short,
        seed=seed,
        steps=int(agent.num_timesteps),
        num_envs=NUM_ENVS,
        hyper=hyper,
        scenario=scenario or {},
        tag=tag,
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


def plot(out: str, references: bool = False) -> list[str]:
    """One PNG per task and x axis (env steps, wall time): mean and min–max over seeds per
    algorithm; with ``references``, dashed lines at the mean returns of random and zero actions
    and the task's baselines (:func:`reference_returns`, 16 episodes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # One figure per task and scenario (runs with scenario overrides, e.g. another control
    # period, have returns on another scale); one curve per algorithm and tag.
    runs: dict[tuple[str, str, str], list[dict[str, np.ndarray]]] = {}
    for path in sorted(pathlib.Path(out).glob("*.csv")):
        meta = path.with_suffix(".json")
        if not meta.exists():
            continue
        info = json.loads(meta.read_text())
        with open(path) as f:
            rows = list(csv.DictReader(f))
        cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
        key = (info["env_id"], json.dumps(info.get("scenario", {}), sort_keys=True), info["algo"] + info.get("tag", ""))
        runs.setdefault(key, []).append(cols)
    written = []
    for env_id, scen in sorted({(e, sc) for e, sc, _ in runs}):
        scenario = json.loads(scen)
        refs = reference_returns(env_id, scenario=scenario) if references else {}
        suffix = "".join(f"_{k.split('.')[-1]}={v}" for k, v in sorted(scenario.items()))
        for x, label in (("env_steps", "env steps"), ("wall_s", "wall time (s)")):
            fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
            for (e, sc, algo), seeds in sorted(runs.items()):
                if (e, sc) != (env_id, scen):
                    continue
                # Common grid: the log points of the shortest run (all runs log at the same steps).
                n = min(len(s["env_steps"]) for s in seeds)
                xs = np.mean([s[x][:n] for s in seeds], axis=0)
                ys = np.array([s["ep_return"][:n] for s in seeds])
                ok = np.isfinite(ys).all(axis=0)  # from the first log point where every seed has ended an episode
                xs, ys = xs[ok], ys[:, ok]
                ax.plot(xs, ys.mean(axis=0), label=f"{algo.upper()} ({len(seeds)} seeds)")
                ax.fill_between(xs, ys.min(axis=0), ys.max(axis=0), alpha=0.25)
            for k, (name, value) in enumerate(refs.items()):
                ax.axhline(value, color=f"C{k + 2}", ls="--", lw=1, label=f"{name} {value:.0f}")
            ax.set_xlabel(label + (" (mean over seeds)" if x == "wall_s" else ""))
            ax.set_ylabel("training episode return (last 20 episodes)")
            ax.set_title(f"{env_id}{suffix.replace('_', ' ')}: mean and min–max over seeds", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
            fig.tight_layout()
            path = os.path.join(out, f"{env_id}{suffix}_{x}.png")
            fig.savefig(path)
            plt.close(fig)
            written.append(path)
    return written


def random_policy(seed: int, act_dim: int):
    """Uniform actions in [−1, 1] (batched), from its own generator."""
    import softpneu

    rng = np.random.default_rng(seed)
    return softpneu.batched(lambda obs: rng.uniform(-1.0, 1.0, size=(obs.shape[0], act_dim)))


def zeros_policy(act_dim: int):
    """Action 0 everywhere: the middle of every setpoint range (batched)."""
    import softpneu

    return softpneu.batched(lambda obs: np.zeros((obs.shape[0], act_dim)))


def softpneu_ids() -> list[str]:
    """The registered ids (``softpneu/…``)."""
    import softpneu

    return sorted(softpneu.ENVS)


def baselines_for(env_id: str) -> list[str]:
    """The built-in baselines that run on ``env_id`` ("ExtenSA", "BHA" or "ExtenSA Estimate")."""
    import softpneu

    robot, task = env_id.split("-")[:2]
    names = []
    for name, (runs_on, _) in softpneu.evaluation.BASELINES.items():
        if runs_on == "every env":
            continue  # `zero` and `random`: reference_returns has its own
        words = runs_on.split()
        if words[0] == robot and (len(words) == 1 or words[1] == task):
            names.append(name)
    return names


def reference_returns(
    env_id: str, episodes: int = 16, seed: int = 20_000, scenario: dict | None = None
) -> dict[str, float]:
    """Mean episode returns of random and zero actions and of the baselines that run on
    ``env_id`` (with the ``scenario`` overrides), over the same episodes."""
    import gymnasium as gym
    import softpneu

    act = gym.make(f"softpneu/{env_id}").action_space.shape[0]
    policies = {"random": random_policy(seed, act), "zeros": zeros_policy(act)}
    policies.update({b: b for b in baselines_for(env_id)})
    c = softpneu.compare(policies, [env_id], episodes=episodes, seed=seed, figures=False, scenario=scenario or None)
    return {name: c.result(name, env_id).summary["return"]["mean"] for name in policies}


def reward_scales(episodes: int = 16, seed: int = 20_000) -> str:
    """A Markdown table: every registered task's episode length and mean episode return (± the
    95 % CI half-width) of a random policy, all-zero actions and each baseline that runs on it,
    over the same episodes (``softpneu.compare``)."""
    import gymnasium as gym
    import softpneu

    lines = ["| task | steps | random | zeros | baselines |", "|---|---:|---:|---:|---|"]
    for full_id in softpneu_ids():
        steps = softpneu.ENVS[full_id][1]
        env_id = full_id.split("/", 1)[1]
        act = gym.make(full_id).action_space.shape[0]
        policies = {"random": random_policy(seed, act), "zeros": zeros_policy(act)}
        policies.update({b: b for b in baselines_for(env_id)})
        c = softpneu.compare(policies, [env_id], episodes=episodes, seed=seed, figures=False)

        cells = {}
        for name in policies:
            s = c.result(name, env_id).summary["return"]
            cells[name] = f"{s['mean']:.0f} ± {s['mean'] - s['ci95_low']:.0f}"
        base = ", ".join(f"`{b}` {cells[b]}" for b in policies if b not in ("random", "zeros"))
        lines.append(f"| {env_id} | {steps} | {cells['random']} | {cells['zeros']} | {base} |")
    return "\n".join(lines)


def compare_trained(out: str, episodes: int = 16, seed: int = 20_000) -> list[tuple[dict, object]]:
    """``softpneu.compare`` of every agent saved in ``out`` (each seed on its own) against the
    papers' baselines, a random and an all-zeros policy, on the same episodes of each task;
    one comparison per set of scenario overrides the agents trained with (written to
    ``{out}/compare`` for none, ``{out}/compare_{field}={value}`` otherwise). Returns
    ``[(scenario, comparison), …]``."""
    import gymnasium as gym
    import softpneu
    import torch
    from softpneu.sb3 import NormalizedAgent
    from stable_baselines3 import PPO, SAC, TD3

    torch.set_num_threads(1)
    groups: dict[str, dict[str, dict[str, object]]] = {}
    for meta in sorted(pathlib.Path(out).glob("*.json")):
        info = json.loads(meta.read_text())
        if "algo" not in info:
            continue
        cls = {"ppo": PPO, "sac": SAC, "td3": TD3}[info["algo"]]
        agent = cls.load(meta.with_suffix(".zip"), device="cpu")
        policy = NormalizedAgent(agent, str(meta.with_name(info["name"] + "_vecnormalize.pkl")))
        scen = json.dumps(info.get("scenario", {}), sort_keys=True)
        name = f"{info['algo']}{info.get('tag', '')}-s{info['seed']}"
        groups.setdefault(scen, {}).setdefault(info["env_id"], {})[name] = policy
    results = []
    for scen, envs in sorted(groups.items()):
        scenario = json.loads(scen)
        policies: dict[str, dict[str, object]] = {}
        for env_id, agents in envs.items():
            for name, agent in agents.items():
                policies.setdefault(name, {})[env_id] = agent
        for env_id in envs:
            act = gym.make(f"softpneu/{env_id}").action_space.shape[0]
            policies.setdefault("random", {})[env_id] = random_policy(seed, act)
            policies.setdefault("zeros", {})[env_id] = zeros_policy(act)
            for name in baselines_for(env_id):
                policies.setdefault(name, {})[env_id] = name
        suffix = "".join(f"_{k.split('.')[-1]}={v}" for k, v in sorted(scenario.items()))
        comparison = softpneu.compare(
            policies,
            sorted(envs),
            episodes=episodes,
            seed=seed,
            out=os.path.join(out, "compare" + suffix),
            scenario=scenario or None,
        )
        results.append((scenario, comparison))
    return results


def observation_scales(out: str) -> str:
    """A Markdown table per task: each observation's bounds and the mean and standard deviation
    that ``VecNormalize`` measured over the training runs saved in ``out`` (averaged over them),
    in physical units and through the env's fixed normalisation (``normalize_observations``)."""
    import pickle

    import gymnasium as gym
    import softpneu  # noqa: F401  (registers the ids)

    stats: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for meta in sorted(pathlib.Path(out).glob("*.json")):
        info = json.loads(meta.read_text())
        if "algo" not in info:
            continue
        with open(meta.with_name(info["name"] + "_vecnormalize.pkl"), "rb") as f:
            rms = pickle.load(f).obs_rms
        stats.setdefault(info["env_id"], []).append((rms.mean, np.sqrt(rms.var)))
    lines = []
    for env_id, runs in sorted(stats.items()):
        env = gym.make(f"softpneu/{env_id}")
        names, space = env.unwrapped.observation_names, env.observation_space
        unit = gym.make(f"softpneu/{env_id}", normalize_observations=True).observation_space
        # The env's fixed map y = (x − c)/h, recovered from the two spaces' bounds.
        h = (space.high.astype(np.float64) - space.low) / (unit.high.astype(np.float64) - unit.low)
        c = space.low - h * unit.low
        mean = np.mean([m for m, _ in runs], axis=0)
        std = np.mean([s for _, s in runs], axis=0)
        lines += [
            f"{env_id} ({len(runs)} runs)",
            "",
            "| index | observation | bounds | mean | std | normalised (`normalize_observations=True`): mean | std |",
            "|---:|---|---|---:|---:|---:|---:|",
        ]
        for i, name in enumerate(names):
            lines.append(
                f"| {i} | `{name}` | [{space.low[i]:g}, {space.high[i]:g}] | {mean[i]:.4g} | {std[i]:.3g} "
                f"| {(mean[i] - c[i]) / h[i]:.3g} | {std[i] / h[i]:.3g} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=sorted(HYPER), default="ppo")
    parser.add_argument("--env", default="ExtenSA-Reach-v1")
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", default="results/train")
    parser.add_argument("--log-every", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=16)
    parser.add_argument("--plot", metavar="DIR", help="only draw the learning curves of the runs in DIR")
    parser.add_argument(
        "--compare", metavar="DIR", help="only compare the agents saved in DIR with the baselines (writes DIR/compare)"
    )
    parser.add_argument(
        "--set",
        metavar="KEY=JSON",
        action="append",
        default=[],
        help="override a hyper-parameter of HYPER, e.g. --set learning_rate=3e-4 --set 'policy_kwargs={\"net_arch\": [64, 64]}'",
    )
    parser.add_argument(
        "--scenario",
        metavar="FIELD=JSON",
        action="append",
        default=[],
        help="a scenario override for training and evaluation, e.g. --scenario sim.control_period_s=0.1",
    )
    parser.add_argument("--tag", default="", help="appended to the run names (runs with --scenario)")
    parser.add_argument("--scales", metavar="DIR", help="only print the observation scales the runs in DIR measured")
    parser.add_argument(
        "--reward-scales", action="store_true", help="only print every task's returns under random, zeros and baselines"
    )
    args = parser.parse_args(argv)
    if args.reward_scales:
        print(reward_scales(args.eval_episodes))
        return
    if args.scales:
        print(observation_scales(args.scales))
        return
    if args.plot:
        for p in plot(args.plot, references=True):
            print(p)
        return
    if args.compare:
        for scenario, comparison in compare_trained(args.compare, episodes=args.eval_episodes):
            print(f"scenario overrides: {scenario or 'none'}\n\n{comparison.markdown}")
        return
    hyper = {}
    if args.set:
        import inspect

        import stable_baselines3

        cls = getattr(stable_baselines3, args.algo.upper())
        allowed = sorted(
            set(inspect.signature(cls.__init__).parameters)
            - {"self", "policy", "env", "seed", "verbose", "device", "_init_setup_model"}
            | set(HYPER[args.algo])
        )
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or key not in allowed:
            parser.error(f"--set {item!r}: expected KEY=JSON with KEY one of {allowed}")
        try:
            hyper[key] = json.loads(value)
        except json.JSONDecodeError as e:
            parser.error(f"--set {item!r}: the value is not JSON ({e})")
    scenario = {}
    for item in args.scenario:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--scenario {item!r}: expected FIELD=JSON")
        try:
            scenario[key] = json.loads(value)
        except json.JSONDecodeError:
            scenario[key] = value  # a bare word: a string choice (task.observation=normalized)
    for seed in args.seeds:
        s = train(
            args.algo,
            args.env,
            args.steps,
            seed,
            args.out,
            args.log_every,
            args.eval_episodes,
            hyper,
            scenario,
            args.tag,
        )
        print(
            f"{s['name']}: {s['steps']} steps in {s['wall_s']:.0f} s ({s['steps_per_s']:.0f} steps/s, "
            f"simulator {100 * s['sim_share']:.0f} %), eval return {s['eval_return_mean']:.1f} ± {s['eval_return_std']:.1f}",
            flush=True,
        )
    plot(args.out)


if __name__ == "__main__":
    main()
