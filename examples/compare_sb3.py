"""Train a Stable-Baselines3 PPO agent on ExtenSA-Reach-v1 and compare it with the paper's
feed-forward and a random policy over the same episodes. Needs ``pip install stable-baselines3``.

Run: ``python examples/compare_sb3.py [--steps N] [--quick] [--out DIR]``.

PPO trains on the native vector env (8 envs stepped in Rust, :mod:`softpneu.sb3`) under
``VecNormalize`` (the observations mix kPa with radians and metres), with torch on one thread
(its default thread count starves the simulator and runs ten times slower).
``softpneu.compare`` then calls the agent through ``NormalizedAgent``, which applies the
training's observation statistics, frozen.
"""

from __future__ import annotations

import argparse

import numpy as np
import softpneu


def main(steps=300_000, episodes=16, out="results/compare_sb3", quick=False, seed=0):
    import torch
    from softpneu.sb3 import NormalizedAgent, make_vec_env
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)
    env_id = "ExtenSA-Reach-v1"
    if quick:
        steps, episodes = 4_096, 2
    venv = VecNormalize(VecMonitor(make_vec_env(env_id, num_envs=8, seed=seed, num_threads=1)), gamma=0.98)
    # SB3's defaults but a shorter horizon, larger networks and learning rate and less initial
    # action noise (examples/train.py's PPO; with the defaults, 300 k steps learn nothing).
    agent = PPO(
        "MlpPolicy",
        venv,
        n_steps=256,
        batch_size=256,
        gamma=0.98,
        learning_rate=1e-3,
        policy_kwargs=dict(log_std_init=-1.0, net_arch=[256, 256]),
        seed=seed,
        device="cpu",
        verbose=0,
    )
    agent.learn(total_timesteps=steps)

    rng = np.random.default_rng(seed)

    @softpneu.batched
    def random(obs):
        return rng.uniform(-1.0, 1.0, size=(obs.shape[0], 6))

    comparison = softpneu.compare(
        {"ppo": NormalizedAgent(agent, venv), "model-ff": "model-ff", "random": random},
        [env_id],
        episodes=episodes,
        seed=1000,
        out=out,
    )
    print(comparison.markdown)
    return comparison


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--out", default="results/compare_sb3")
    parser.add_argument("--quick", action="store_true", help="a few thousand steps, for the tests")
    args = parser.parse_args()
    main(args.steps, args.episodes, args.out, args.quick)
