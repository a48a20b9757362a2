"""The single env's per-step path: the native env checks and maps the action and builds ``info``
itself; whatever form the action takes, the result is the one the documented map gives."""

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from softpneu import _config
from softpneu import exceptions as ex

STEPS = 40


def _actions(env, steps=STEPS):
    rng = np.random.default_rng(5)
    return [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(steps)]


def _trace(env, actions, form=lambda a: a):
    obs, info = env.reset(seed=11)
    out = [(obs.tobytes(), repr(sorted((k, np.asarray(v).tolist()) for k, v in info.items())))]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(form(a))
        out.append(
            (
                obs.tobytes(),
                reward,
                terminated,
                truncated,
                repr(sorted((k, np.asarray(v).tolist()) for k, v in info.items())),
            )
        )
    return out


def _documented_map(env, a):
    """The documented map of [-1, 1] onto the physical bounds (README, envs' docstrings),
    written here as the test's own oracle."""
    low, high = env.physical_action_space.low, env.physical_action_space.high
    return np.clip(low + (np.asarray(a, np.float64) + 1.0) * 0.5 * (high - low), low, high)


def test_the_native_map_is_the_documented_affine_map_bit_for_bit(env_id):
    # Normalised actions mapped in Rust step exactly as the same actions mapped by the
    # documented formula and given in physical units.
    normalised = gym.make(env_id)
    physical = gym.make(env_id, normalize_actions=False)
    u = normalised.unwrapped
    actions = _actions(u)
    assert _trace(normalised, actions) == _trace(physical, actions, lambda a: _documented_map(u, a))
    # The bounds themselves map onto the physical bounds.
    low, high = u.physical_action_space.low, u.physical_action_space.high
    n = low.shape[0]
    np.testing.assert_array_equal(u._native.physical_action(np.full(n, -1.0)), low)
    np.testing.assert_array_equal(u._native.physical_action(np.full(n, 1.0)), high)


def test_the_native_map_equals_the_documented_map_value_for_value(env_id):
    # Direct: the physical action the native env would apply, for many values (the bounds, ±0,
    # the smallest steps inside them, random ones in float32 and float64), is the documented
    # map's bit for bit.
    u = gym.make(env_id).unwrapped
    n = u.action_space.shape[0]
    rng = np.random.default_rng(3)
    edges = np.array([-1.0, 1.0, 0.0, -0.0, np.nextafter(-1.0, 0), np.nextafter(1.0, 0), 1e-300, 0.5, -0.5])
    values = np.concatenate([edges, rng.uniform(-1, 1, 4000)])
    rows = np.resize(values, (len(values) // n + 1) * n).reshape(-1, n)  # every value, in rows of n
    for dtype in (np.float64, np.float32):
        for row in rows.astype(dtype):
            ours = u._native.physical_action(row)
            theirs = _documented_map(u, row)
            assert ours.tobytes() == theirs.tobytes(), (row, ours, theirs)
    assert u._native.physical_action([0.0] * n) is None


def test_the_vector_env_maps_as_the_single_env_does(env_id):
    # The vector env's actions are checked and mapped by the same native map: env 0 of a vector
    # env steps as the single env with the same seed and the same normalised actions.
    single = gym.make(env_id)
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    actions = _actions(single.unwrapped, 10)
    obs, _ = single.reset(seed=11)
    vobs, _ = envs.reset(seed=11)
    assert obs.tobytes() == vobs[0].tobytes()
    for a in actions:
        obs, reward, *_ = single.step(a)
        vobs, vreward, *_ = envs.step(np.stack([a, a]))
        assert obs.tobytes() == vobs[0].tobytes() and reward == vreward[0]


@pytest.mark.parametrize(
    "form",
    [
        lambda a: a.astype(np.float64),
        lambda a: [float(x) for x in a],
        lambda a: tuple(float(x) for x in a),
        lambda a: np.repeat(a, 2)[::2],  # a strided view
        lambda a: a.astype(">f8"),  # foreign byte order
        lambda a: a.reshape(1, -1)[0],
    ],
    ids=["float64", "list", "tuple", "strided", "big-endian", "row-view"],
)
def test_every_form_of_the_same_action_steps_identically(form):
    env_id = "softpneu/ExtenSA-Reach-v1"
    actions = _actions(gym.make(env_id).unwrapped, 15)
    assert _trace(gym.make(env_id), actions) == _trace(gym.make(env_id), actions, form)


def test_info_has_the_vector_envs_keys_dtypes_and_shapes(env_id):
    env = gym.make(env_id)
    _, single = env.reset(seed=0)
    envs = gym.make_vec(env_id, num_envs=2)
    _, batch = envs.reset(seed=0)
    assert list(single) == [k for k in batch if not k.startswith("_")]
    for k, v in single.items():
        b = batch[k]
        assert np.asarray(v).shape == b.shape[1:], k
        if isinstance(v, np.ndarray):
            assert v.dtype == b.dtype, k
        else:
            assert type(v) in (float, bool, int), (k, type(v))
    _, _, _, _, info = env.step(env.action_space.sample())
    assert list(info) == list(single)
    assert env.unwrapped._native.last_info is info


@pytest.mark.parametrize("normalize", [True, False])
def test_bad_actions_are_refused_by_the_native_path_too(normalize):
    env = gym.make("softpneu/ExtenSA-Reach-v1", normalize_actions=normalize)
    env.reset(seed=0)
    u = env.unwrapped
    ok = np.zeros(6, np.float32) if normalize else np.full(6, 10.0)
    env.step(ok)
    before = u._native.get_state()
    high = 1.0 if normalize else float(u.physical_action_space.high[2])
    cases = [
        (np.array([0, 0, np.nan, 0, 0, 0], np.float32), ex.ActionNotFiniteError, {"index": 2}),
        (np.array([0, 0, 0, -np.inf, 0, 0]), ex.ActionNotFiniteError, {"index": 3}),
        (np.zeros(7, np.float32), ex.ActionShapeError, {"expected": 6, "got": 7}),
        (np.zeros(5), ex.ActionShapeError, {"expected": 6, "got": 5}),
        (np.array([0, 0, high * 1.5, 0, 0, 0]), ex.ActionOutOfRangeError, {"index": 2, "max": high}),
    ]
    for action, error, attrs in cases:
        with pytest.raises(error) as info:
            env.step(action)
        for k, v in attrs.items():
            assert getattr(info.value, k) == v, (k, info.value)
        if "index" in attrs:  # the entry is named
            assert u.action_names[attrs["index"]] in str(info.value), info.value
        assert u._native.get_state() == before
    env.step(ok)


def test_the_native_step_hands_back_other_forms_unstepped():
    native = softpneu._softpneu.NativeEnv("extensa_reach")
    native.reset(0)
    state = native.get_state()
    for other in ([0.0] * 6, np.zeros(6, np.float16), np.zeros(6, np.int64), np.zeros((6, 1))):
        assert native.step(other) is None
    assert native.get_state() == state
    assert native.normalize is False
    native.normalize = True
    with pytest.raises(ex.ActionOutOfRangeError):
        native.step(np.full(6, 2.0))
    assert native.step(np.zeros(6))[0].dtype == np.float32


def test_the_wrapper_stack_is_gymnasiums_own_once_each():
    made = env = gym.make("softpneu/ExtenSA-Hold-v1")
    stack = []
    while isinstance(env, gym.Wrapper):
        stack.append(type(env).__name__)
        env = env.env
    # No TimeLimit: the native env truncates at its scenario's length itself, and the spec says it.
    assert stack == ["OrderEnforcing", "PassiveEnvChecker"]
    assert made.spec.max_episode_steps == env._native.episode_steps == softpneu.ENVS[made.spec.id][1]


def test_python_conversion_checks_still_apply():
    amap = _config.ActionForm([0.0] * 6, [1.0] * 6, True)
    with pytest.raises(ex.ActionError, match="rectangular"):
        amap.as_float64([[1, 2], [3]], (6,))
    with pytest.raises(ex.ActionError, match="real numbers"):
        amap.as_float64(np.array(["x"] * 6), (6,))
    assert amap.as_float64([1, 2, 3, 4, 5, 6], (6,)).dtype == np.float64
