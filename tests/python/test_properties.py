"""Property tests (hypothesis): random action sequences, bounds included, on every env never give
NaN or inf, observations outside their space, or pressures outside the physical range."""

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

# Values in [-1, 1] with the bounds themselves drawn often.
entries = st.one_of(st.just(-1.0), st.just(1.0), st.floats(-1.0, 1.0, allow_nan=False, width=32))


@pytest.mark.parametrize("env_id", sorted(softpneu.ENVS))
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), seed=st.integers(0, 2**32 - 1))
def test_random_actions_stay_physical(env_id, data, seed):
    env = gym.make(env_id, scenario={"task.episode_s": 1.0})
    obs, _ = env.reset(seed=seed)
    n = env.action_space.shape[0]
    actions = data.draw(st.lists(st.lists(entries, min_size=n, max_size=n), min_size=1, max_size=6))
    for a in actions:
        for _ in range(15):
            obs, reward, terminated, truncated, info = env.step(np.asarray(a, dtype=np.float32))
            assert np.all(np.isfinite(obs)) and np.isfinite(reward)
            assert env.observation_space.contains(obs)
            if "BHA" in env_id:
                assert np.all(info["pressure_mbar"] >= 0.0) and np.all(info["pressure_mbar"] <= 1500.0)
            else:
                assert np.all(info["pressure_kpa"] >= -100.0) and np.all(info["pressure_kpa"] <= 215.0)
            if terminated or truncated:
                obs, _ = env.reset()


@pytest.mark.parametrize(
    "action",
    [
        np.zeros(6, dtype=np.int64),
        np.zeros(6, dtype=np.float16),
        [0.0] * 6,
        (0, 0, 0, 0, 0, 0),
        np.zeros(6, dtype=np.float64),
    ],
)
def test_numeric_dtypes_and_sequences_are_accepted(action):
    env = gym.make("softpneu/ExtenSA-Reach-v1")
    env.reset(seed=0)
    env.step(action)


@pytest.mark.parametrize("action", [np.array(["a"] * 6), [None] * 6, np.zeros(6, dtype=complex) + 1j, "abcdef"])
def test_non_numeric_actions_raise_action_errors(action):
    env = gym.make("softpneu/ExtenSA-Reach-v1").unwrapped
    env.reset(seed=0)
    with pytest.raises(softpneu.exceptions.ActionError):
        env.step(action)
    env.step(np.zeros(6, dtype=np.float32))
