"""Every registered env: gymnasium's checker, determinism, pickling, rendering, info keys."""

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from gymnasium.utils.env_checker import check_env

EXTENSA_KEYS = {"alpha_deg", "beta_deg", "length_m", "pressure_kpa", "payload_kg", "tip_force_n"}
BHA_KEYS = {"chamber_length_m", "pressure_mbar", "push_force_n"}


def test_check_env_passes_without_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_sb3_check_env_where_installed(env_id):
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker", reason="Stable-Baselines3 is optional")
    sb3.check_env(gym.make(env_id).unwrapped, warn=True)


def test_spaces_and_info_keys(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert env.action_space.dtype == np.float32 and np.all(env.action_space.low == -1)
    keys = BHA_KEYS if "BHA" in env_id else EXTENSA_KEYS
    assert keys <= set(info), keys - set(info)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and type(terminated) is bool and type(truncated) is bool
    if "BHA" in env_id:
        assert info["chamber_length_m"].shape == (3, 3) and info["pressure_mbar"].shape == (3, 3)
        assert np.all(info["pressure_mbar"] >= 0.0)
    else:
        assert info["pressure_kpa"].shape == (6,)
    terms = [k for k in info if k.startswith("reward_")]
    assert reward == pytest.approx(sum(info[k] for k in terms), abs=1e-12)


def rollout(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs.copy()]
    for _ in range(steps):
        obs, reward, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(np.concatenate([obs, [reward]]))
    return out


def test_same_seed_gives_identical_rollouts(env_id):
    a = rollout(gym.make(env_id), 7, 150)
    b = rollout(gym.make(env_id), 7, 150)
    for x, y in zip(a, b):
        assert np.array_equal(
            x.view(np.uint32) if x.dtype == np.float32 else x, y.view(np.uint32) if y.dtype == np.float32 else y
        )
    c = rollout(gym.make(env_id), 8, 150)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_episode_truncates_at_the_registered_limit():
    env = gym.make("softpneu/ExtenSA-Reach-v1", scenario={"task.episode_s": 0.05})
    env.reset(seed=0)
    ends = [env.step(env.action_space.sample())[3] for _ in range(5)]
    assert ends == [False] * 4 + [True]


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_pickle_and_deepcopy_preserve_state_exactly(env_id, how):
    env = gym.make(env_id).unwrapped
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    actions = rng.uniform(-1, 1, (40,) + env.action_space.shape)
    for a in actions:
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = twin.step(a)
        assert np.array_equal(o1, o2) and r1 == r2


def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step(env.action_space.sample())
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[:2] == (320, 480)
    assert (img < 250).any(), "something is drawn"


def test_payload_is_drawn_and_gif_written(tmp_path):
    pytest.importorskip("PIL")
    env = gym.make("softpneu/ExtenSA-Hold-v1", render_mode="rgb_array", scenario={"payload.mass_kg": 1.0})
    env.reset(seed=0)
    img = env.render()
    assert (np.abs(img.astype(int) - [40, 120, 40]).sum(axis=2) == 0).any(), "the payload disc is drawn"
    path = tmp_path / "episode.gif"
    steps = softpneu.record_episode(
        env, lambda obs: env.action_space.sample(), str(path), seed=1, max_steps=40, every=10
    )
    assert steps == 40 and path.stat().st_size > 1000


def test_scenario_dict_and_action_mode():
    env = gym.make(
        "softpneu/ExtenSA-Hold-v1", scenario={"controller.deadzone_kpa": 0.0, "payload.events": []}, action_mode="valve"
    )
    assert env.action_space.shape == (12,)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(12, dtype=np.float32))
    assert info["payload_kg"] == 0.0


def test_scenario_file_path(tmp_path):
    text = softpneu.builtin_scenario("extensa_reach.toml").replace(
        'include = "extensa.toml"', 'include = "extensa.toml"\n[controller]\ndeadzone_kpa = 1.0'
    )
    path = tmp_path / "mine.toml"
    path.write_text(text)
    env = gym.make("softpneu/ExtenSA-Reach-v1", scenario=str(path))
    env.reset(seed=0)
    env.step(env.action_space.sample())


def test_physical_actions_when_not_normalized():
    env = gym.make("softpneu/ExtenSA-Reach-v1", normalize_actions=False)
    assert env.action_space.low[0] == -90.0 and env.action_space.high[0] == 200.0
    env.reset(seed=0)
    env.step(np.full(6, 20.0))


def test_reset_options_set_target_and_payload():
    env = gym.make("softpneu/ExtenSA-Reach-v1")
    _, info = env.reset(
        seed=0, options={"target_alpha_deg": 30.0, "target_beta_deg": 45.0, "target_length_m": 0.33, "payload_kg": 0.5}
    )
    assert info["target_alpha_deg"] == pytest.approx(30.0) and info["target_length_m"] == 0.33
    assert info["payload_kg"] == 0.5 and info["tip_force_n"] == pytest.approx(0.5 * 9.80665, rel=1e-3)
    bha = gym.make("softpneu/BHA-Reach-v2")
    target = np.full((3, 3), 0.25)
    obs, info = bha.reset(seed=0, options={"target_chamber_length_m": target})
    assert np.allclose(info["target_chamber_length_m"], target) and np.allclose(obs[18:], 0.25)
    with pytest.raises(softpneu.exceptions.UnknownArgumentChoiceError) as info:
        env.reset(options={"target_alpha": 3})
    assert info.value.argument == "options" and info.value.value == "target_alpha"
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="missing"):
        env.reset(options={"target_alpha_deg": 3})
    with pytest.raises(softpneu.exceptions.ArgumentOutOfRangeError) as info:
        env.reset(options={"payload_kg": -1.0})
    assert info.value.argument == "payload_kg" and info.value.value == -1.0


@pytest.mark.parametrize("env_id", ["softpneu/ExtenSA-Reach-v1", "softpneu/BHA-Reach-v2"])
def test_normalized_observations_map_the_physical_ranges(env_id):
    raw = gym.make(env_id)
    norm = gym.make(env_id, normalize_observations=True)
    same = gym.make(env_id, scenario={"task.observation": "normalized"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(norm.unwrapped)
    assert norm.unwrapped.observation_names == raw.unwrapped.observation_names
    assert norm.observation_space == same.observation_space
    o_raw, _ = raw.reset(seed=2)
    o_norm, _ = norm.reset(seed=2)
    np.testing.assert_array_equal(o_norm, same.reset(seed=2)[0])
    action = np.full(raw.action_space.shape, 0.3, dtype=np.float32)
    rows = [(o_raw, o_norm)]
    for _ in range(30):
        a = raw.step(action)
        b = norm.step(action)
        assert a[1] == b[1] and a[4]["time_s"] == b[4]["time_s"]
        rows.append((a[0], b[0]))
    x = np.array([r for r, _ in rows], dtype=np.float64)
    y = np.array([n for _, n in rows], dtype=np.float64)
    # One affine map per entry: y = (x − c)/h, with h > 0 and the raw bounds mapped the same way.
    lo_r, hi_r = raw.observation_space.low.astype(np.float64), raw.observation_space.high.astype(np.float64)
    lo_n, hi_n = norm.observation_space.low.astype(np.float64), norm.observation_space.high.astype(np.float64)
    h = (hi_r - lo_r) / (hi_n - lo_n)
    c = lo_r - h * lo_n
    assert np.all(h > 0)
    np.testing.assert_allclose(y, (x - c) / h, rtol=1e-5, atol=1e-5)
    assert np.abs(y).max() < 2.0, "order-one values"
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", normalize_observations=True)
    v_obs, _ = vec.reset(seed=2)
    np.testing.assert_array_equal(v_obs[0], o_norm)
    assert vec.single_observation_space == norm.observation_space
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="normalize_observations"):
        gym.make(env_id, normalize_observations="yes")


@pytest.mark.parametrize("kwargs", [{}, {"history": 3}, {"history": 2, "last_action": True}])
def test_the_observation_layout_names_every_entry_once(env_id, kwargs):
    # The blocks partition the observation in order, and each holds the entries its name says
    # (the names come from the same core layout the space is built from).
    env = gym.make(env_id, **kwargs).unwrapped
    layout, names = env.obs_layout, env.observation_names
    entry = {
        "pose": ["imu_u", "imu_v", "wire_length"],
        "target_pose": ["target_u", "target_v", "target_length"],
        "pressures": [f"pressure_{i}" for i in range(layout["pressures"].stop - layout["pressures"].start)],
        "lengths": [f"cable_length_{i}" for i in range(9)],
        "target_lengths": [f"target_length_{i}" for i in range(9)],
    }
    newest = {k: v for k, v in layout.items() if k != "last_action"}
    spans = sorted((s.start, s.stop) for s in newest.values())
    first = spans[0][0]
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:])), spans
    assert first == (kwargs.get("history", 1) - 1) * (spans[-1][1] - first)
    for name, s in newest.items():
        assert names[s] == entry[name], (name, names[s])
    if kwargs.get("last_action"):
        assert names[layout["last_action"]] == [f"last_action:{n}" for n in env.action_names]
        assert layout["last_action"].stop == len(names)
    else:
        assert spans[-1][1] == len(names)
    obs, _ = env.reset(seed=0)
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
    assert vec.unwrapped.obs_layout == layout
    assert softpneu.obs_layout(env_id.removeprefix("softpneu/"), **kwargs) == layout
    assert obs[layout["pressures"]].shape == (layout["pressures"].stop - layout["pressures"].start,)
