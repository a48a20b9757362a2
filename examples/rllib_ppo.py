"""RLlib PPO (the new API stack) on a softpneu task through the native vector env, and the trained
module scored with ``softpneu.compare``. Needs ``pip install "ray[rllib]" torch``.

Run: ``python examples/rllib_ppo.py [--env ExtenSA-Reach-v1] [--iterations N] [--env-runners K]
[--normalize-observations]``.

Three settings make it work and keep it fast:

- Ray starts with ``runtime_env=softpneu.rllib.runtime_env()``: RLlib's env runners are fresh
  processes that never ran ``import softpneu`` (the plain ``"softpneu/…"`` id fails there with
  ``NamespaceNotFound``), and that runtime env imports softpneu in every worker as it starts.
  Without it, module-qualify the id, ``"softpneu:softpneu/ExtenSA-Reach-v1"`` (gymnasium imports
  the module before the part after the colon);
- ``gym_env_vectorize_mode="vector_entry_point"``: each env runner's ``num_envs_per_env_runner``
  envs are one native vector env, stepped in Rust in one call, instead of that many Python envs;
- ``env_config={"num_threads": …}``, passed to the native vector env: the threads stepping one
  runner's envs. Give it the CPUs the runner has (``num_cpus_per_env_runner``, 1 here): the
  default, one thread per core of the machine in every runner, oversubscribes the cores as soon
  as there are several runners (or the learner shares the machine).

``--normalize-observations`` passes ``normalize_observations=True`` to the env (each entry's
physical range mapped onto [−1, 1] by a fixed affine map, docs/rl.md): RLlib's default PPO has
no observation filter, and the raw kPa, rad and m differ by factors up to 2 000. The trained
module is then scored on the env with ``scenario={"task.observation": "normalized"}``, where it
sees what it was trained on.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


class RLlibPolicy:
    """A trained RLlib module as a batched ``softpneu`` policy: the mean of PPO's Gaussian
    (deterministic), clipped to the normalised action bounds."""

    batched = True

    def __init__(self, module):
        self.module = module

    def __call__(self, obs):
        import torch

        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(obs, dtype=torch.float32)})
        inputs = out["action_dist_inputs"].numpy()
        mean = inputs[:, : inputs.shape[1] // 2]  # (mean, log std) per action entry
        return np.clip(mean, -1.0, 1.0)


def config(
    env: str = "ExtenSA-Reach-v1",
    env_runners: int = 1,
    num_envs: int = 8,
    batch: int = 4000,
    normalize_observations: bool = False,
):
    """The PPO configuration: native vector env, one simulator thread per runner's CPU."""
    from ray.rllib.algorithms.ppo import PPOConfig

    env_config = {"num_threads": 1}
    if normalize_observations:
        env_config["normalize_observations"] = True
    return (
        PPOConfig()
        .environment(f"softpneu/{env}", env_config=env_config)
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=num_envs,
            num_cpus_per_env_runner=1,
            gym_env_vectorize_mode="vector_entry_point",
        )
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=batch, minibatch_size=256, num_epochs=10, gamma=0.98, lambda_=0.95, lr=3e-4
        )
    )


def main(
    env="ExtenSA-Reach-v1",
    iterations=20,
    env_runners=1,
    num_envs=8,
    batch=4000,
    episodes=8,
    out=None,
    normalize_observations=False,
):
    import gymnasium as gym
    import ray
    import softpneu
    import torch

    torch.set_num_threads(1)
    import softpneu.rllib

    ray.init(
        num_cpus=max(2, env_runners + 1),
        include_dashboard=False,
        ignore_reinit_error=True,
        runtime_env=softpneu.rllib.runtime_env(),
    )
    try:
        algo = config(env, env_runners, num_envs, batch, normalize_observations).build_algo()
        t0 = time.perf_counter()
        history = []
        for i in range(iterations):
            result = algo.train()
            steps = result["num_env_steps_sampled_lifetime"]
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            history.append((steps, time.perf_counter() - t0, ret))
            print(f"iteration {i + 1}: {steps} env steps, {time.perf_counter() - t0:.0f} s, episode return {ret:.1f}")
        policy = RLlibPolicy(algo.get_module())
        act = gym.make(f"softpneu/{env}").action_space.shape[0]
        zeros = softpneu.batched(lambda obs: np.zeros((obs.shape[0], act)))
        comparison = softpneu.compare(
            {"rllib-ppo": policy, "zeros": zeros},
            [env],
            episodes=episodes,
            seed=1000,
            out=out,
            scenario={"task.observation": "normalized"} if normalize_observations else None,
        )
        print(comparison.markdown)
        algo.stop()
        return history, comparison
    finally:
        ray.shutdown()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ExtenSA-Reach-v1", help="a registered id without softpneu/")
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--env-runners", type=int, default=1)
    parser.add_argument("--num-envs", type=int, default=8, help="envs per runner (one native vector env)")
    parser.add_argument("--batch", type=int, default=4000, help="env steps per training iteration")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--out", default=None)
    parser.add_argument("--normalize-observations", action="store_true", help="the env's fixed [-1, 1] observation map")
    args = parser.parse_args()
    main(
        args.env,
        args.iterations,
        args.env_runners,
        args.num_envs,
        args.batch,
        args.episodes,
        args.out,
        args.normalize_observations,
    )
