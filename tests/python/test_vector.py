"""The native vector env: registered for make_vec, equal to single envs, autoreset, masks."""

import gymnasium as gym
import numpy as np
import pytest
import softpneu

SHORT = {"task.episode_s": 0.2}


def test_make_vec_uses_the_native_vector_env(env_id):
    envs = gym.make_vec(env_id, num_envs=3)
    assert isinstance(envs, softpneu.SoftpneuVectorEnv)
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (3,) + envs.single_observation_space.shape and obs.dtype == np.float32
    obs, rew, term, trunc, infos = envs.step(envs.action_space.sample())
    assert rew.shape == (3,) and term.dtype == bool and trunc.dtype == bool
    key = "chamber_length_m" if "BHA" in env_id else "alpha_deg"
    assert infos[key].shape[0] == 3 and infos[f"_{key}"].all()


@pytest.mark.parametrize("threads", [1, 2])
def test_vector_equals_single_envs_including_autoreset(threads):
    n = 4
    vec = softpneu.vector.ExtenSAHoldVector(num_envs=n, scenario=SHORT, num_threads=threads)
    singles = [softpneu.ExtenSAHold(scenario=SHORT) for _ in range(n)]
    obs, _ = vec.reset(seed=10)
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=10 + i)
        assert np.array_equal(obs[i], o)
    rng = np.random.default_rng(5)
    ended = [False] * n
    for _ in range(60):
        a = rng.uniform(-1, 1, (n, 6)).astype(np.float32)
        obs, rew, term, trunc, _ = vec.step(a)
        for i, e in enumerate(singles):
            if ended[i]:
                o, _ = e.reset()
                r, t = 0.0, False
                ended[i] = False
            else:
                o, r, te, t, _ = e.step(a[i])
                ended[i] = te or t
            assert np.array_equal(obs[i], o) and rew[i] == r and trunc[i] == t


def test_reset_mask_and_seed_lists():
    vec = softpneu.vector.BHAReachVector(num_envs=3, scenario=SHORT)
    obs0, _ = vec.reset(seed=[1, 2, 3])
    obs1, _ = vec.reset(seed=[1, 2, 3])
    assert np.array_equal(obs0, obs1)
    for _ in range(5):
        vec.step(vec.action_space.sample())
    before, *_ = vec.step(np.zeros((3, 9), dtype=np.float32))
    after, _ = vec.reset(options={"reset_mask": np.array([True, False, False])})
    assert not np.array_equal(before[0], after[0])
    assert np.array_equal(before[1], after[1]) and np.array_equal(before[2], after[2])


def test_vector_bad_actions():
    vec = softpneu.vector.ExtenSAReachVector(num_envs=2)
    vec.reset(seed=0)
    with pytest.raises(softpneu.exceptions.ActionShapeError):
        vec.step(np.zeros((3, 6)))
    bad = np.zeros((2, 6))
    bad[1, 2] = np.nan
    with pytest.raises(softpneu.exceptions.ActionNotFiniteError):
        vec.step(bad)
    vec.step(np.zeros((2, 6)))


def test_every_row_is_checked_also_of_an_env_that_resets_at_this_step():
    # NEXT_STEP autoreset: the step after an episode's end resets that env and ignores its
    # action, but a NaN there is still a bad action (the whole step is refused, env named).
    envs = gym.make_vec(
        "softpneu/ExtenSA-Reach-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        scenario={"task.episode_s": 0.05},
    )
    envs.reset(seed=0)
    zero = np.zeros((2, 6), np.float32)
    for _ in range(5):
        *_, truncated, _ = envs.step(zero)
    assert truncated.all()
    bad = zero.copy()
    bad[1, 3] = np.nan
    with pytest.raises(softpneu.exceptions.ActionNotFiniteError) as info:
        envs.step(bad)
    assert (info.value.env, info.value.index) == (1, 3), info.value
    envs.step(zero)  # the refused step changed nothing: the autoreset happens now
