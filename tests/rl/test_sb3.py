"""softpneu.sb3: the native vector env as an SB3 VecEnv gives exactly what SB3's DummyVecEnv over
single envs gives (autoreset, terminal observations, truncation flags, infos, seeding), works
with SB3's own tools, and an agent trained under VecNormalize is scored by softpneu.compare
with the frozen statistics."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
import softpneu  # noqa: E402
import torch  # noqa: E402
from softpneu.exceptions import ArgumentOutOfRangeError, InvalidArgumentError  # noqa: E402
from softpneu.sb3 import NormalizedAgent, SoftpneuVecEnv, make_vec_env  # noqa: E402
from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

torch.set_num_threads(1)

IDS = sorted(softpneu.ENVS)
#: Short episodes for the 10 ms envs (0.3 s = 30 steps).
SHORT = {"task.episode_s": 0.3}


def short(env_id: str) -> dict:
    """Episodes of 30 steps (0.3 s at 10 ms, 3 s at BHA-Reach-100ms-v0's 100 ms), so that a few hundred
    steps cross several episode ends."""
    return {"task.episode_s": 30 * gym.make(env_id).unwrapped.dt}


def dummy(env_id: str, n: int) -> DummyVecEnv:
    return DummyVecEnv([lambda: gym.make(env_id, scenario=short(env_id)) for _ in range(n)])


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.tobytes() == np.asarray(b, dtype=a.dtype).tobytes()


@pytest.mark.parametrize("env_id", IDS)
def test_steps_equal_sb3s_dummy_vec_env_over_single_envs_bit_for_bit(env_id):
    n = 3
    ours, theirs = make_vec_env(env_id, n, scenario=short(env_id)), dummy(env_id, n)
    assert ours.observation_space == theirs.observation_space and ours.action_space == theirs.action_space
    assert ours.seed(11) == theirs.seed(11) == [11, 12, 13]
    o1, o2 = ours.reset(), theirs.reset()
    assert same(o1, o2)
    for a, b in zip(ours.reset_infos, theirs.reset_infos):
        assert a.keys() <= b.keys() and all(same(a[k], b[k]) for k in a)
    rng = np.random.default_rng(0)
    ends = 0
    for step in range(95):  # three episode ends per env, at steps 29, 59 and 89
        actions = rng.uniform(-1, 1, size=(n,) + ours.action_space.shape).astype(np.float32)
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = theirs.step(actions)
        assert same(o1, o2), f"step {step}: observations differ"
        assert same(r1, r2) and r1.dtype == r2.dtype == np.float32
        assert same(d1, d2) and d1.dtype == d2.dtype == bool
        for a, b in zip(i1, i2):
            assert a["TimeLimit.truncated"] is b["TimeLimit.truncated"]
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                assert same(a["terminal_observation"], b["terminal_observation"])
            shared = a.keys() & b.keys()
            assert len(shared) >= 5, (a.keys(), b.keys())
            assert all(same(a[k], b[k]) for k in shared), step
        ends += int(d1.sum())
        if d1.any():
            for i in np.flatnonzero(d1):
                assert i1[i]["TimeLimit.truncated"] is True  # softpneu's tasks only truncate
                assert same(ours.reset_infos[i]["time_s"], theirs.reset_infos[i]["time_s"])
    assert ends == 3 * n


def test_seed_none_and_partial_seeds_match_single_envs():
    n = 3
    ours, theirs = make_vec_env("ExtenSA-Reach-v1", n, scenario=SHORT), dummy("softpneu/ExtenSA-Reach-v1", n)
    ours.seed(5), theirs.seed(5)
    assert same(ours.reset(), theirs.reset())
    # A second reset without seeds continues each env's own stream, as single envs do.
    assert same(ours.reset(), theirs.reset())
    # Seeds for some envs only (what SB3's _seeds allows): those envs restart their streams.
    ours._seeds = theirs._seeds = [None, 40, None]
    assert same(ours.reset(), theirs.reset())
    # seed() applies once: the reset after is unseeded again.
    assert ours._seeds == [None, None, None]


def test_make_vec_env_seed_and_arguments():
    env = make_vec_env("softpneu/BHA-Reach-v2", 2, seed=7, scenario=SHORT, num_threads=1)
    single = gym.make("softpneu/BHA-Reach-v2", scenario=SHORT)
    assert same(env.reset()[1], single.reset(seed=8)[0])
    with pytest.raises(ArgumentOutOfRangeError, match="num_envs"):
        make_vec_env("ExtenSA-Reach-v1", 0)
    with pytest.raises(ArgumentOutOfRangeError, match="seed"):
        make_vec_env("ExtenSA-Reach-v1", 2, seed=-1)
    with pytest.raises(InvalidArgumentError, match="venv"):
        SoftpneuVecEnv(dummy("softpneu/ExtenSA-Reach-v1", 1))


def test_attributes_methods_options_and_rendering():
    env = make_vec_env("ExtenSA-Reach-v1", 2, scenario=SHORT)
    assert env.get_attr("render_mode") == [None, None]
    assert env.get_attr("observation_space", indices=1) == [env.observation_space]
    assert env.get_attr("dt") == [0.01, 0.01]
    single = gym.make("softpneu/ExtenSA-Reach-v1").unwrapped
    assert env.get_attr("action_names") == [list(single.action_names)] * 2
    assert env.get_attr("observation_names", indices=[0]) == [list(single.observation_names)]
    assert env.get_attr("physical_action_space")[0] == single.physical_action_space
    assert env.env_is_wrapped(gym.Wrapper) == [False, False]
    assert env.has_attr("render_mode") and not env.has_attr("nonsense")
    with pytest.raises(AttributeError, match="nonsense"):
        env.get_attr("nonsense")
    with pytest.raises(InvalidArgumentError, match="set_attr.*render_mode"):
        env.set_attr("render_mode", "rgb_array")
    with pytest.raises(InvalidArgumentError, match="env_method.*compute_reward"):
        env.env_method("compute_reward")
    env.set_options({"payload_kg": 1.0})
    with pytest.raises(InvalidArgumentError, match="options"):
        env.reset()
    env.set_options(None)
    env.reset()
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    info_less = make_vec_env("ExtenSA-Reach-v1", 2, scenario=SHORT, info_keys=("time_s",))
    info_less.reset()
    _, _, _, infos = info_less.step(np.zeros((2, 6), np.float32))
    assert set(infos[0]) == {"time_s", "TimeLimit.truncated"}
    assert info_less.native_seconds > 0


def test_sb3s_checker_passes_on_every_single_env():
    for env_id in IDS:
        check_env(gym.make(env_id, scenario=SHORT).unwrapped, warn=True)


def test_ppo_and_sac_train_on_the_adapter_and_sb3s_evaluation_runs():
    env = VecMonitor(make_vec_env("ExtenSA-Reach-v1", 4, seed=0, scenario=SHORT))
    PPO("MlpPolicy", env, n_steps=32, batch_size=64, seed=0, device="cpu").learn(256)
    sac = SAC("MlpPolicy", env, learning_starts=32, batch_size=32, seed=0, device="cpu").learn(256)
    # Truncations are timeouts in the replay buffer (not terminal: bootstrapped).
    buf = sac.replay_buffer
    filled = buf.pos if not buf.full else buf.buffer_size
    assert buf.dones[:filled].sum() > 0 and (buf.timeouts[:filled] == buf.dones[:filled]).all()
    mean, std = evaluate_policy(sac, env, n_eval_episodes=4)
    assert np.isfinite(mean) and mean < 0


def test_a_vecnormalize_agent_is_compared_with_its_frozen_statistics(tmp_path):
    venv = VecNormalize(VecMonitor(make_vec_env("ExtenSA-Reach-v1", 4, seed=0, scenario=SHORT)))
    agent = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, seed=0, device="cpu").learn(512)
    wrapped = NormalizedAgent(agent, venv)
    venv.save(tmp_path / "norm.pkl")
    from_file = NormalizedAgent(agent, tmp_path / "norm.pkl")
    obs = np.random.default_rng(1).normal(0, 100, size=(5, 12)).astype(np.float32)
    venv.training = False
    expected = venv.normalize_obs(obs)
    assert same(wrapped.normalize(obs), expected) and same(from_file.normalize(obs), expected)
    # The statistics are a copy: training on does not move them.
    venv.training = True
    agent.learn(256)
    assert same(wrapped.normalize(obs), expected)
    assert not same(venv.normalize_obs(obs), expected)

    # Through compare: the same numbers as a hand-written policy that normalises by the file.
    norm = VecNormalize.load(tmp_path / "norm.pkl", make_vec_env("ExtenSA-Reach-v1", 1))
    norm.training = False

    class ByHand:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return agent.predict(norm.normalize_obs(obs), state=state, episode_start=episode_start, deterministic=True)

    c = softpneu.compare(
        {"wrapped": from_file, "by-hand": ByHand(), "raw": agent}, ["ExtenSA-Reach-v1"], episodes=3, scenario=SHORT
    )
    a, b, raw = (c.result(p, "ExtenSA-Reach-v1").values("return") for p in ("wrapped", "by-hand", "raw"))
    assert same(a, b)
    # The raw agent sees unnormalised observations and acts differently. (Its returns on these
    # 0.3 s episodes can equal the wrapped agent's: under the rig's on-off law every valve is
    # fully open while its chamber is outside the deadzone, whatever the setpoint's distance.)
    first = make_vec_env("ExtenSA-Reach-v1", 1, scenario=SHORT).reset()
    wrapped_action = from_file.predict(first, deterministic=True)[0]
    raw_action = agent.predict(first, deterministic=True)[0]
    assert not same(wrapped_action, raw_action), "the raw agent sees unnormalised observations and acts differently"
    with pytest.raises(InvalidArgumentError, match="agent"):
        NormalizedAgent(object(), venv)
    with pytest.raises(InvalidArgumentError, match="normalization"):
        NormalizedAgent(agent, venv.venv)


def test_the_example_learns_something_and_compares(tmp_path):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[2] / "examples" / "compare_sb3.py"
    spec = importlib.util.spec_from_file_location("compare_sb3", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    c = module.main(out=str(tmp_path), quick=True)
    assert {r.policy for r in c.results} == {"ppo", "model-ff", "random"}
    assert (tmp_path / "compare.csv").exists()
