"""Train a Stable-Baselines3 PPO agent on ExtenSA-Reach-v0 and compare it with the paper's
feed-forward over the same episodes. Needs ``pip install stable-baselines3``.

Run: ``python examples/compare_sb3.py [--steps N] [--quick] [--out DIR]``.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import softpneu


def main(steps=200_000, episodes=8, out="results/compare_sb3", quick=False):
    from stable_baselines3 import PPO

    env_id = "softpneu/ExtenSA-Reach-v0"
    if quick:
        steps, episodes = 2_048, 2
    # SB3 trains on one gymnasium env; softpneu.compare then calls the agent's predict batched,
    # one call per step for all envs of a wave, on the native vector env (stepped in Rust).
    train = gym.make(env_id)
    agent = PPO("MlpPolicy", train, seed=0, verbose=0).learn(total_timesteps=steps)
    comparison = softpneu.compare(
        {"ppo": agent, "model-ff": "model-ff"}, [env_id], episodes=episodes, seed=1000, out=out
    )
    print(comparison.markdown)
    return comparison


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--out", default="results/compare_sb3")
    parser.add_argument("--quick", action="store_true", help="a few thousand steps, for the tests")
    args = parser.parse_args()
    main(args.steps, args.episodes, args.out, args.quick)
