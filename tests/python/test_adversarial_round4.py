"""The classes a fresh adversarial pass found (docs/reliability.md, "A fourth adversarial pass"):
each ends in a typed error that names the cause, or in the correct result."""

import copy
import json

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from softpneu import baselines
from softpneu import exceptions as ex

REACH = "softpneu/ExtenSA-Reach-v1"


def test_a_vector_reset_applies_the_single_envs_options_or_refuses_them():
    v = gym.make_vec(REACH, num_envs=2)
    _, info = v.reset(seed=0, options={"payload_kg": 0.3})
    assert np.all(info["payload_kg"] == 0.3)
    single = gym.make(REACH)
    _, one = single.reset(seed=0, options={"payload_kg": 0.3})
    obs, _ = v.reset(seed=0, options={"payload_kg": 0.3})
    first, _ = single.reset(seed=0, options={"payload_kg": 0.3})
    assert np.array_equal(obs[0], first), "env 0 of the vector env is the single env with the same seed and options"
    with pytest.raises(ex.ArgumentOutOfRangeError, match="payload_kg"):
        v.reset(seed=0, options={"payload_kg": float("nan")})
    with pytest.raises(ex.UnknownArgumentChoiceError, match="bogus"):
        v.reset(seed=0, options={"bogus": 1})
    for mask in (np.array([np.nan, 1.0]), np.array([2, 1]), ["a", "b"]):
        with pytest.raises(ex.InvalidArgumentError, match="reset_mask"):
            v.reset(options={"reset_mask": mask})
    obs, _ = v.reset(options={"reset_mask": np.array([0, 1])})
    assert obs.shape == (2, v.single_observation_space.shape[0])


def test_a_restored_state_with_impossible_task_or_plant_values_is_refused():
    e = gym.make(REACH).unwrapped
    e.reset(seed=1)
    good = e._native.get_state()
    for edit, cause in (
        (lambda d: d["sim"]["arm"].__setitem__("payload_kg", -1.0), "payload"),
        (lambda d: d["sim"]["arm"].__setitem__("payload_kg", 1e308), "payload"),
        (lambda d: d["sim"]["pneu"]["p_ref"].__setitem__(0, 1e9), "p_ref"),
        (lambda d: d["task"]["target"].__setitem__(0, 1e6), "target"),
    ):
        d = json.loads(good)
        edit(d)
        with pytest.raises(ex.CorruptStateError, match=cause):
            e._native.set_state(json.dumps(d))
    before = e._native.get_state()
    assert before == good, "a refused state changes nothing"
    for bad in (5, None, b"{}", "\ud800"):
        with pytest.raises(ex.InvalidArgumentError, match="state"):
            e._native.set_state(bad)
    b = gym.make("softpneu/BHA-Reach-v2").unwrapped
    b.reset(seed=0)
    d = json.loads(b._native.get_state())
    d["task"]["target_lengths"][0] = 5.0
    with pytest.raises(ex.CorruptStateError, match="target_lengths"):
        b._native.set_state(json.dumps(d))


@pytest.mark.parametrize("value", [None, "yes", 2, 1.0])
def test_bool_arguments_take_only_bools(value):
    with pytest.raises(ex.InvalidArgumentError, match="normalize_actions"):
        gym.make(REACH, normalize_actions=value)
    with pytest.raises(ex.InvalidArgumentError, match="normalize_actions"):
        gym.make_vec(REACH, num_envs=1, normalize_actions=value)
    with pytest.raises(ex.InvalidArgumentError, match="normalize_actions"):
        softpneu.evaluate("ExtenSA-Reach-v1", "zero", episodes=1, normalize_actions=value)
    with pytest.raises(ex.InvalidArgumentError, match="figures"):
        softpneu.compare(["zero"], "ExtenSA-Reach-v1", episodes=1, figures=value)
    assert gym.make(REACH, normalize_actions=np.bool_(False)).unwrapped.action_space.high[0] > 1


def test_scenario_dicts_take_numpy_scalars_and_refuse_a_field_set_twice():
    e = gym.make(REACH, scenario={"controller.deadzone_kpa": np.longdouble(1.5)})
    assert "deadzone_kpa = 1.5" in e.unwrapped._native.resolved_scenario()
    for twice in (
        {"controller.deadzone_kpa": 1, "controller": {"deadzone_kpa": 2}},
        {"controller.deadzone_kpa": 1, "controller.deadzone_kpa ": 2},
    ):
        with pytest.raises(ex.InvalidArgumentError, match="set twice"):
            gym.make(REACH, scenario=twice)


def test_the_papers_models_refuse_what_their_equations_cannot_take():
    m = baselines.PaperModel()
    cases = [
        (lambda: m.pressures(float("nan"), 0, 0.4), "alpha"),
        (lambda: m.pressures(0.1, float("inf"), 0.4), "beta"),
        (lambda: m.pressures(0.1, 0, -1), "length"),
        (lambda: m.configuration([10.0] * 5), "pressures_kpa"),
        (lambda: m.configuration([1e308] * 6), "pressures_kpa"),
        (lambda: m.configuration("abcdef"), "pressures_kpa"),
        (lambda: m.configuration(np.zeros((2, 6))), "pressures_kpa"),
        (lambda: m.state_change_mass(0.1, 0.2, 0.0), "length0"),
        (lambda: m.state_change_mass(0.0, 0.0, 0.4), "alpha_loaded"),
        (lambda: m.direct_mass([10.0] * 7, 0.3, 0.4), "pressures_kpa"),
        (lambda: m.direct_mass([10.0] * 6, 0.3, 0.4, g=float("nan")), "g"),
        (lambda: baselines.PaperModel(area_cm2=True), "area_cm2"),
        (lambda: baselines.PaperModel(area_cm2="1"), "area_cm2"),
        (lambda: baselines.LoadEstimator(m).mark_free(), "no measurement"),
        (lambda: baselines.LoadEstimator(m).push(float("nan"), 0.4, [10.0] * 6), "alpha"),
        (lambda: baselines.LoadEstimator(m).push(0.3, 0.4, [10.0] * 5), "pressures_kpa"),
        (lambda: baselines.LoadEstimator(None), "model"),
        (lambda: baselines.threshold_from_resting_errors([True, False]), "errors"),
        (lambda: baselines.threshold_from_resting_errors("12"), "errors"),
        (lambda: softpneu.normalized_score("ExtenSA-Reach-v1", 2**1100), "episode_return"),
        (lambda: softpneu.builtin_scenario(None), "name"),
    ]
    for call, cause in cases:
        with pytest.raises((ex.ArgumentError, TypeError), match=cause) as info:
            call()
        if cause != "model":  # a model of the wrong class is pyo3's own TypeError, as for any method
            assert isinstance(info.value, ex.ArgumentError), (cause, info.value)
    assert np.all(np.isfinite(m.pressures(0.3, 0.1, 0.4)))
    est = baselines.LoadEstimator(m)
    est.push(0.0, 0.4, [0.0] * 6)
    est.mark_free()
    assert all(v is None or np.isfinite(v) for v in est.estimates().values())


def test_the_bha_baselines_refuse_untyped_and_impossible_inputs():
    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.17, 0.32, (40, 3))
    pressures = 800 * ((lengths - 0.17) / 0.15) ** 1.8
    trials = [-1] * 20 + [1] * 20
    with pytest.raises(ex.ArgumentOutOfRangeError, match=r"trials\[0\]"):
        baselines.cross_validate("linear", lengths, pressures, trials)
    with pytest.raises(ex.InvalidArgumentError, match="lengths_m"):
        baselines.InverseEquilibriumModel.fit("linear", lengths * 1e300, pressures)
    model = baselines.InverseEquilibriumModel.fit("linear", lengths, pressures)
    with pytest.raises(ex.InvalidArgumentError, match="lengths_m"):
        model.predict(np.full((1, 3), 1e308))
    with pytest.raises(ex.InvalidArgumentError, match="times"):
        baselines.convergence_time([0.0, 2.0, 1.0], [[0.2]] * 3, [0.2], 0.01)
    env = gym.make("softpneu/BHA-Reach-v2")
    ctl = baselines.length_controller(env, [model] * 3, [0.25] * 9)
    for dt in (float("nan"), -1.0, "0.1"):
        with pytest.raises(ex.ArgumentError, match="dt"):
            ctl.act([0.25] * 9, dt)
    with pytest.raises(ex.ArgumentError, match="kp"):
        baselines.length_controller(env, [model] * 3, [0.25] * 9, kp=float("nan"))
    with pytest.raises(ex.InvalidArgumentError, match="env"):
        baselines.feed_forward(0.3, 0.0, 0.4, env)
    with pytest.raises(ex.InvalidArgumentError, match="env"):
        baselines.feed_forward(0.3, 0.0, 0.4, None)


def test_gif_writing_and_fit_arguments_are_typed():
    frame = np.zeros((4, 4, 3), np.uint8)
    for kwargs, cause in (({"fps": 0}, "fps"), ({"fps": float("nan")}, "fps")):
        with pytest.raises(ex.InvalidArgumentError, match=cause):
            softpneu.save_gif([frame], "/tmp/softpneu-never.gif", **kwargs)
    with pytest.raises(ex.InvalidArgumentError, match="frames"):
        softpneu.save_gif([], "/tmp/softpneu-never.gif")
    with pytest.raises(ex.OutputError):
        softpneu.save_gif([frame], "/nonexistent-folder/x.gif")
    plain = gym.make(REACH)
    with pytest.raises(ex.InvalidArgumentError, match="render_mode"):
        softpneu.record_episode(plain, lambda o: np.zeros(6, np.float32), "/tmp/softpneu-never.gif")
    drawn = gym.make(REACH, render_mode="rgb_array")
    for kwargs, cause in (({"every": 0}, "every"), ({"max_steps": -1}, "max_steps")):
        with pytest.raises(ex.ArgumentError, match=cause):
            softpneu.record_episode(drawn, lambda o: np.zeros(6, np.float32), "/tmp/softpneu-never.gif", **kwargs)
    for args, kwargs, cause in (
        ((None, [], []), {}, "scenario"),
        (("extensa", ["x.csv"], ["tube.length_m"]), {"weights": [1]}, "weights"),
        (("extensa", ["x.csv"], ["tube.length_m"]), {"weights": {"p": True}}, "weights"),
        (("extensa", [None], ["tube.length_m"]), {}, "logs"),
    ):
        with pytest.raises(ex.InvalidArgumentError, match=cause):
            softpneu.fit(*args, **kwargs)


def test_a_copy_renders_the_frame_its_original_renders():
    e = gym.make(REACH, render_mode="rgb_array")
    e.reset(seed=0)
    e.step(np.zeros(6, np.float32))
    for copied in (copy.deepcopy(e), __import__("pickle").loads(__import__("pickle").dumps(e))):
        assert np.array_equal(e.render(), copied.render())
    tampered = e.unwrapped.__getstate__()
    tampered["args"] = ("only", "two")
    fresh = object.__new__(type(e.unwrapped))
    with pytest.raises(ex.CorruptStateError):
        fresh.__setstate__(tampered)


def test_a_randomised_range_across_a_cross_field_limit_is_refused_before_any_reset():
    crossing = {"supply.pressure_kpa": {"uniform": [-100.0, 1000.0]}}
    with pytest.raises(ex.BadDistributionError, match="supply.pressure_kpa"):
        gym.make_vec(REACH, num_envs=4, scenario=crossing)
    v = gym.make_vec(REACH, num_envs=4, scenario={"supply.pressure_kpa": {"uniform": [150.0, 250.0]}})
    for s in range(20):
        v.reset(seed=4 * s)


def test_what_the_rerun_of_the_pass_still_found_is_refused():
    with pytest.raises(ex.InvalidArgumentError, match="bellows"):
        baselines.PaperModel(bellows=2)
    for model in (None, "x"):
        with pytest.raises(ex.InvalidArgumentError, match="model"):
            baselines.LoadEstimator(model)
    with pytest.raises(ex.InvalidArgumentError, match="column 0"):
        baselines.InverseEquilibriumModel.fit("linear", np.ones((10, 3)), np.ones((10, 3)))
    rng = np.random.default_rng(1)
    model = baselines.InverseEquilibriumModel.fit(
        "linear", rng.uniform(0.17, 0.3, (10, 3)), rng.uniform(0, 900, (10, 3))
    )
    with pytest.raises(ex.InvalidArgumentError, match="lengths_m"):
        model.predict(np.zeros(3))
    with pytest.raises(ex.InvalidArgumentError, match="rows"):
        baselines.cross_validate("linear", np.zeros((0, 3)), np.zeros((0, 3)), [])
    with pytest.raises(ex.UnknownArgumentChoiceError, match="bogus"):
        baselines.length_controller(gym.make("softpneu/BHA-Reach-v2"), None, [0.2] * 9, bogus=1)
