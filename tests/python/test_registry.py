"""The Python package registers exactly the Rust registry's envs (softpneu::registry::ENVS):
ids, classes, scenarios and episode lengths are read from it, never written down again."""

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from softpneu import envs, vector
from softpneu._softpneu import NativeEnv, env_specs


def test_every_registry_entry_is_registered_with_gymnasium_as_the_registry_says():
    specs = env_specs()
    assert [s["full_id"] for s in specs] == list(softpneu.ENVS)
    for s in specs:
        assert s["full_id"] == f"softpneu/{s['id']}"
        reg = gym.spec(s["full_id"])
        assert reg.entry_point == f"softpneu.envs:{s['class']}"
        assert reg.vector_entry_point == f"softpneu.vector:{s['class']}Vector"
        # No registered time limit: the env truncates at its scenario's length itself.
        assert reg.max_episode_steps is None
        assert reg.reward_threshold == s["best_return"] == softpneu.SPECS[s["full_id"]]["best_return"]
        env = gym.make(s["full_id"])
        assert env.spec.max_episode_steps == s["max_episode_steps"] == softpneu.ENVS[s["full_id"]][1]
        assert env.spec.reward_threshold == s["best_return"]
        assert env.unwrapped.max_episode_steps == s["max_episode_steps"]
        assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(env))
        env.reset(seed=0)
        info = env.step(env.action_space.sample() * 0)[4]
        assert isinstance(info["is_success"], bool)


def _wrappers(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


@pytest.mark.parametrize("episode_s, steps", [(0.3, 30), (9.0, 900)])
def test_a_scenario_episode_length_holds_in_make_and_make_vec_as_in_evaluate(episode_s, steps):
    """The registered default is 800 steps (8 s): an override shortens or lengthens the episode
    in gym.make and make_vec alike, and evaluate runs the same length."""
    env = gym.make("softpneu/ExtenSA-Reach-v1", scenario={"task.episode_s": episode_s})
    assert env.spec.max_episode_steps == steps
    env.reset(seed=1)
    a = env.action_space.sample() * 0
    ends = [env.step(a)[3] for _ in range(steps)]
    assert ends[-1] and not any(ends[:-1])
    vec = gym.make_vec(
        "softpneu/ExtenSA-Reach-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        scenario={"task.episode_s": episode_s},
    )
    assert vec.max_episode_steps == steps
    vec.reset(seed=1)
    ends = [vec.step(vec.action_space.sample() * 0)[3] for _ in range(steps)]
    assert ends[-1].all() and not any(e.any() for e in ends[:-1])
    # The zero baseline is the physical zero action: its evaluated return is the sum of the
    # rewards of a gym.make episode of `steps` steps under that action.
    phys = gym.make("softpneu/ExtenSA-Reach-v1", scenario={"task.episode_s": episode_s}, normalize_actions=False)
    phys.reset(seed=7)
    total = sum(phys.step(np.zeros(6))[1] for _ in range(steps))
    r = softpneu.evaluate("zero", "ExtenSA-Reach-v1", episodes=1, seed=7, scenario={"task.episode_s": episode_s})
    assert r.values("return")[0] == pytest.approx(total, rel=1e-12)
    # gym.make's own max_episode_steps still cuts episodes short.
    short = gym.make("softpneu/ExtenSA-Reach-v1", max_episode_steps=5)
    assert short.spec.max_episode_steps == 5
    short.reset(seed=0)
    assert [short.step(a)[3] for _ in range(5)] == [False] * 4 + [True]


def test_scores_are_zero_for_the_zero_action_and_one_for_the_best_paper_baseline():
    for env_id, s in softpneu.SPECS.items():
        assert softpneu.normalized_score(env_id, s["zero_return"]) == 0.0
        assert softpneu.normalized_score(env_id, s["best_return"]) == pytest.approx(1.0, abs=1e-12)
        assert s["best_baseline"] in softpneu.evaluation.BASELINES
    zero = softpneu.evaluate("zero", "ExtenSA-Reach-100ms-v0", episodes=10, seed=1_000_000)
    assert zero.summary["return"]["mean"] == softpneu.SPECS["softpneu/ExtenSA-Reach-100ms-v0"]["zero_return"]
    with pytest.raises(softpneu.exceptions.UnknownArgumentChoiceError):
        softpneu.normalized_score("ExtenSA-Foo-v1", 0.0)
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="use ExtenSA-Reach-v1"):
        softpneu.normalized_score("softpneu/ExtenSA-Reach-v0", 0.0)
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="episode_return"):
        softpneu.normalized_score("ExtenSA-Reach-v1", float("nan"))


def test_retired_ids_name_their_successor():
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="BHA-Reach-100ms-v0"):
        gym.make("softpneu/BHA-Reach-v1")
    with pytest.raises(gym.error.DeprecatedEnv, match="ExtenSA-Reach-v1"):
        gym.make("softpneu/ExtenSA-Reach-v0")
    with pytest.raises(gym.error.DeprecatedEnv, match="BHA-Reach-v2"):
        gym.make("softpneu/BHA-Reach-v0")
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="use BHA-Compliant-v1"):
        softpneu.evaluate("zero", "BHA-Compliant-v0", episodes=1)


def test_clip_actions_clips_finite_actions_and_still_refuses_nan():
    a = np.full(6, 1.0, np.float32)
    plain = gym.make("softpneu/ExtenSA-Reach-v1")
    clipped = gym.make("softpneu/ExtenSA-Reach-v1", clip_actions=True)
    plain.reset(seed=3)
    clipped.reset(seed=3)
    assert np.array_equal(plain.step(a)[0], clipped.step(a * 1.7)[0])
    with pytest.raises(softpneu.exceptions.ActionOutOfRangeError):
        plain.step(a * 1.7)
    with pytest.raises(softpneu.exceptions.ActionNotFiniteError):
        clipped.step(np.full(6, np.nan, np.float32))
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="clip_actions"):
        gym.make("softpneu/ExtenSA-Reach-v1", clip_actions="yes")
    vec = gym.make_vec(
        "softpneu/ExtenSA-Reach-v1", num_envs=2, vectorization_mode="vector_entry_point", clip_actions=True
    )
    ref = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=3)
    ref.reset(seed=3)
    b = np.full((2, 6), 1.0, np.float32)
    assert np.array_equal(vec.step(b * -3)[0], ref.step(-b)[0])


def test_the_classes_take_their_scenario_and_documented_length_from_the_registry():
    for s in env_specs():
        cls, vec = getattr(envs, s["class"]), getattr(vector, f"{s['class']}Vector")
        assert cls._SCENARIO == vec._SCENARIO == s["scenario"]
        native = NativeEnv(s["scenario"])
        assert native.episode_steps == s["max_episode_steps"]
        assert s["max_episode_steps"] * native.control_period_s == pytest.approx(s["episode_s"], rel=1e-12)
        assert f"truncated after {s['max_episode_steps']} steps ({s['episode_s']:g} s)" in cls.__doc__
        assert "{" not in cls.__doc__, "every placeholder filled"


def test_the_base_classes_have_no_scenario_of_their_own():
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="scenario"):
        softpneu.SoftpneuEnv()


def test_privileged_information_is_the_episodes_draws_and_the_true_state():
    """Under the ExtenSA's randomisation preset the draws head ``privileged()``, then the true
    pressures (those of ``info``), the arm's coordinates and the payload."""
    preset = softpneu.RANDOMIZATION["extensa"]
    env = gym.make("softpneu/ExtenSA-Hold-v1", scenario=preset, privileged_info=True).unwrapped
    names = env.privileged_names
    drawn = [n for n in names if n.startswith("randomized:")]
    assert {f"randomized:{k}" for k in preset} <= set(drawn), "the preset's fields (and the task's payload draws)"
    _, info0 = env.reset(seed=1)
    first = env.privileged()
    assert np.array_equal(info0["privileged"], first) and first.shape == (len(names),)
    _, info1 = env.reset(seed=2)
    assert not np.array_equal(first[: len(drawn)], info1["privileged"][: len(drawn)]), "each episode draws anew"
    _, _, _, _, info = env.step(np.zeros(6, np.float32))
    p = dict(zip(names, info["privileged"]))
    assert [p[f"pressure_{i}_kpa"] for i in range(6)] == pytest.approx(info["pressure_kpa"], abs=1e-12)
    assert p["payload_kg"] == info["payload_kg"] and {"q_0", "qd_0", "creep_0"} <= set(p)
    plain = gym.make("softpneu/ExtenSA-Hold-v1")
    plain.reset(seed=2)
    assert "privileged" not in plain.step(np.zeros(6, np.float32))[4]
    vec = gym.make_vec(
        "softpneu/ExtenSA-Hold-v1",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        scenario=preset,
        privileged_info=True,
    )
    _, infos = vec.reset(seed=1)
    assert infos["privileged"].shape == (3, len(names)) and np.array_equal(infos["privileged"][0], first)
    assert vec.privileged_names == names


@pytest.mark.parametrize("robot, env_id", [("extensa", "ExtenSA-Reach-100ms-v0"), ("bha", "BHA-Reach-100ms-v0")])
def test_each_randomization_preset_draws_within_its_ranges(robot, env_id):
    preset = softpneu.RANDOMIZATION[robot]
    env = gym.make(f"softpneu/{env_id}", scenario=preset).unwrapped
    for seed in range(4):
        env.reset(seed=seed)
        p = dict(zip(env.privileged_names, env.privileged()))
        for field, dist in preset.items():
            lo, hi = next(iter(dist.values()))
            assert lo <= p[f"randomized:{field}"] <= hi, field
    env.step(np.zeros(env.action_space.shape, np.float32))
    other = softpneu.RANDOMIZATION["bha" if robot == "extensa" else "extensa"]
    with pytest.raises(softpneu.exceptions.InconsistentError, match="would change nothing"):
        gym.make(f"softpneu/{env_id}", scenario=other)


def test_history_and_last_action_extend_the_observation_and_restart_at_each_episode():
    import copy

    base = gym.make("softpneu/ExtenSA-Reach-100ms-v0", scenario={"task.episode_s": 0.3})
    env = gym.make("softpneu/ExtenSA-Reach-100ms-v0", scenario={"task.episode_s": 0.3}, history=3, last_action=True)
    d, a = base.observation_space.shape[0], base.action_space.shape[0]
    assert env.observation_space.shape == (3 * d + a,)
    names = env.unwrapped.observation_names
    assert (
        names[:2] == ["imu_u@-2", "imu_v@-2"]
        and names[2 * d] == "imu_u"
        and names[-1] == "last_action:" + env.unwrapped.action_names[-1]
    )
    o0, _ = base.reset(seed=4)
    x, _ = env.reset(seed=4)
    assert np.array_equal(x, np.concatenate([o0, o0, o0, np.zeros(a, np.float32)]))
    rng = np.random.default_rng(0)
    seen = [o0]
    for _ in range(2):
        act = rng.uniform(-1, 1, a).astype(np.float32)
        o = base.step(act)[0]
        x = env.step(act)[0]
        seen.append(o)
        assert np.array_equal(x, np.concatenate([*([seen[0]] * (3 - len(seen))), *seen[-3:], act]))
    twin = copy.deepcopy(env)
    act = np.zeros(a, np.float32)
    assert np.array_equal(twin.step(act)[0], env.step(act)[0])
    with pytest.raises(softpneu.exceptions.ArgumentOutOfRangeError, match="history"):
        gym.make("softpneu/ExtenSA-Reach-100ms-v0", history=0)
    # The vector env restarts each env's history at its autoreset (gymnasium's NEXT_STEP).
    vec = gym.make_vec(
        "softpneu/ExtenSA-Reach-100ms-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        scenario={"task.episode_s": 0.3},
        history=2,
        last_action=True,
    )
    x, _ = vec.reset(seed=4)
    assert x.shape == (2, 2 * d + a) and np.array_equal(x[0, :d], o0)
    ones = np.ones((2, a), np.float32) * 0.5
    for _ in range(3):
        x, _, _, trunc, _ = vec.step(ones)
    assert trunc.all() and np.array_equal(x[:, -a:], ones)
    x = vec.step(ones)[0]  # the reset step
    assert np.array_equal(x[:, :d], x[:, d : 2 * d]) and not x[:, -a:].any()


def test_scores_refuse_what_is_not_an_id_and_a_real_return():
    """Found by the adversarial pass: strings, bools and arrays were converted or raised
    untyped errors."""
    ok = softpneu.normalized_score("ExtenSA-Reach-v1", 0.0)
    assert softpneu.normalized_score("ExtenSA-Reach-v1", np.float64(0.0)) == ok
    assert np.isfinite(softpneu.normalized_score("ExtenSA-Reach-v1", -100))
    for bad in ("abc", "1.5", None, True, [1.0, 2.0], np.array([1.0, 2.0]), 1 + 2j, {}):
        with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="episode_return"):
            softpneu.normalized_score("ExtenSA-Reach-v1", bad)
    for bad in (None, 5, b"ExtenSA-Reach-v1"):
        with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="env_id"):
            softpneu.normalized_score(bad, 0.0)


def test_privileged_information_before_a_reset_is_not_reset_error_and_render_modes_are_typed():
    env = gym.make("softpneu/ExtenSA-Reach-100ms-v0", scenario=softpneu.RANDOMIZATION["extensa"]).unwrapped
    with pytest.raises(softpneu.exceptions.NotResetError):
        env.privileged()
    vec = gym.make_vec("softpneu/BHA-Reach-100ms-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(softpneu.exceptions.NotResetError):
        vec.privileged()
    vec.reset(seed=0)
    assert vec.privileged().shape == (2, len(vec.privileged_names))
    with pytest.raises(softpneu.exceptions.UnknownArgumentChoiceError, match="render_mode"):
        softpneu.ExtenSAReach100ms(render_mode="human")
    with pytest.raises(softpneu.exceptions.InvalidArgumentError, match="render_mode"):
        gym.make_vec(
            "softpneu/ExtenSA-Reach-100ms-v0",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            render_mode="rgb_array",
        )
