"""RLlib's new API stack trains PPO on softpneu through the native vector env: the module-qualified
id lets the env runners (fresh processes) import softpneu, gymnasium's vector_entry_point path
builds one native vector env per runner with the thread count from env_config, and the trained
module is scored with softpneu.compare (examples/rllib_ppo.py)."""

from __future__ import annotations

import importlib.util
import pathlib

import gymnasium as gym
import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")

import softpneu  # noqa: E402
import softpneu.rllib  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("rllib_ppo", ROOT / "examples" / "rllib_ppo.py")
example = importlib.util.module_from_spec(spec)
spec.loader.exec_module(example)


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True, runtime_env=softpneu.rllib.runtime_env())
    yield
    ray.shutdown()


def runner_envs(algo):
    """(class name, MRO names, num_envs) of each remote runner's env."""

    def look(runner):
        env = runner.env.unwrapped
        return type(env).__name__, [c.__name__ for c in type(env).__mro__], env.num_envs

    return algo.env_runner_group.foreach_env_runner(look, local_env_runner=False)


def test_ppo_trains_on_the_native_vector_env_in_env_runners_and_is_compared(cluster):
    algo = example.config("ExtenSA-Reach-v1", env_runners=1, num_envs=4, batch=512).build_algo()
    try:
        looks = runner_envs(algo)
        assert len(looks) == 1
        name, mro, n = looks[0]
        assert name == "ExtenSAReachVector" and "SoftpneuVectorEnv" in mro and n == 4
        steps = []
        for _ in range(2):
            result = algo.train()
            steps.append(result["num_env_steps_sampled_lifetime"])
        assert steps[0] >= 512 and steps[1] >= 2 * 512
        policy = example.RLlibPolicy(algo.get_module())
        obs = np.zeros((3, 12), np.float32)
        a = policy(obs)
        assert a.shape == (3, 6) and np.all(np.abs(a) <= 1)
        c = softpneu.compare({"rllib": policy}, ["ExtenSA-Reach-v1"], episodes=2, scenario={"task.episode_s": 0.5})
        assert np.isfinite(c.result("rllib", "ExtenSA-Reach-v1").values("return")).all()
    finally:
        algo.stop()


@pytest.mark.parametrize("env_id", sorted(softpneu.ENVS))
def test_every_registered_id_runs_one_ppo_iteration(cluster, env_id):
    short = env_id.split("/", 1)[1]
    algo = example.config(short, env_runners=1, num_envs=2, batch=256).build_algo()
    try:
        assert runner_envs(algo)[0][0] == softpneu.ENVS[env_id][0] + "Vector"
        result = algo.train()
        assert result["num_env_steps_sampled_lifetime"] >= 256
        assert np.isfinite(result["learners"]["default_policy"]["total_loss"])
    finally:
        algo.stop()


def test_normalized_observations_reach_the_env_runners(cluster):
    algo = example.config(
        "BHA-Reach-100ms-v0", env_runners=1, num_envs=2, batch=256, normalize_observations=True
    ).build_algo()
    try:

        def bounds(runner):
            space = runner.env.unwrapped.single_observation_space
            return float(space.low.min()), float(space.high.max())

        [(low, high)] = algo.env_runner_group.foreach_env_runner(bounds, local_env_runner=False)
        raw = gym.make("softpneu/BHA-Reach-100ms-v0").observation_space
        # Raw bounds reach 300 kPa; normalised, the physical ranges are [-1, 1] (the loose length
        # bounds [0, 5] m map to about [-2.6, 49]).
        assert raw.high.max() >= 300 and -10 < low < -1 and 1 < high < 60
        result = algo.train()
        assert np.isfinite(result["learners"]["default_policy"]["total_loss"])
    finally:
        algo.stop()


def test_the_plain_id_is_what_fails_in_fresh_processes():
    """Why the example qualifies the id: a process that has not imported softpneu cannot resolve
    the plain id, and the module-qualified one imports softpneu itself."""
    import subprocess
    import sys

    code = (
        "import gymnasium as gym\n"
        "try:\n"
        "    gym.make_vec('softpneu/ExtenSA-Reach-v1', num_envs=2, vectorization_mode='vector_entry_point')\n"
        "    print('plain ok')\n"
        "except gym.error.NamespaceNotFound:\n"
        "    print('plain NamespaceNotFound')\n"
        "env = gym.make_vec('softpneu:softpneu/ExtenSA-Reach-v1', num_envs=2, vectorization_mode='vector_entry_point', num_threads=1)\n"
        "print(type(env).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["plain", "NamespaceNotFound", "ExtenSAReachVector"]


def test_the_plain_id_trains_in_env_runners_under_softpneus_runtime_env(cluster):
    """With ``ray.init(runtime_env=softpneu.rllib.runtime_env())`` (the fixture), every worker
    imports softpneu as it starts, so RLlib's env runners resolve the plain id."""
    from ray.rllib.algorithms.ppo import PPOConfig

    config = (
        PPOConfig()
        .environment("softpneu/ExtenSA-Reach-100ms-v0", env_config={"num_threads": 1})
        .env_runners(
            num_env_runners=1,
            num_envs_per_env_runner=2,
            num_cpus_per_env_runner=1,
            gym_env_vectorize_mode="vector_entry_point",
        )
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=256, minibatch_size=128, num_epochs=1)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
        assert result["num_env_steps_sampled_lifetime"] >= 256
    finally:
        algo.stop()
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="worker_process_setup_hook"):
        softpneu.rllib.runtime_env(worker_process_setup_hook="mine.hook")


def test_the_example_runs_as_a_script_would(tmp_path):
    """Last in this file: main() starts and shuts down Ray itself."""
    history, comparison = example.main(iterations=2, num_envs=2, batch=256, episodes=1, out=str(tmp_path))
    assert [h[0] for h in history] == sorted(h[0] for h in history) and history[-1][0] >= 512
    assert {r.policy for r in comparison.results} == {"rllib-ppo", "zeros"}
    assert (tmp_path / "compare.md").exists()
