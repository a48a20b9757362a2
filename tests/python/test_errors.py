"""Bad input: each gets its specific exception, naming what was wrong; the env stays usable."""

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from softpneu import exceptions as ex


@pytest.fixture
def env():
    e = gym.make("softpneu/ExtenSA-Reach-v1").unwrapped
    e.reset(seed=0)
    return e


@pytest.mark.parametrize(
    "action, error, attr",
    [
        (np.array([0, 0, np.nan, 0, 0, 0.0]), ex.ActionNotFiniteError, {"index": 2}),
        (np.array([0, 0, 0, np.inf, 0, 0.0]), ex.ActionNotFiniteError, {"index": 3}),
        (np.zeros(5), ex.ActionShapeError, {"expected": 6, "got": 5}),
        (np.zeros((6, 1)), ex.ActionShapeError, {}),
        (np.array([0, 0, 0, 0, 1.5, 0.0]), ex.ActionOutOfRangeError, {"index": 4, "max": 1.0}),
    ],
)
def test_bad_actions_raise_and_change_nothing(env, action, error, attr):
    before = env._native.get_state()
    with pytest.raises(error) as info:
        env.step(action)
    for k, v in attr.items():
        assert getattr(info.value, k) == v
    assert isinstance(info.value, ex.ActionError) and isinstance(info.value, ValueError)
    assert env._native.get_state() == before
    env.step(np.zeros(6))


def test_physical_out_of_range_names_the_bound():
    e = gym.make("softpneu/ExtenSA-Reach-v1", normalize_actions=False).unwrapped
    e.reset(seed=0)
    with pytest.raises(ex.ActionOutOfRangeError, match="pressure_setpoint_1") as info:
        e.step(np.array([0, 250.0, 0, 0, 0, 0]))
    assert info.value.max == 200.0


def test_step_before_reset_and_after_close():
    e = gym.make("softpneu/BHA-Reach-v2").unwrapped
    with pytest.raises(ex.NotResetError, match="reset"):
        e.step(np.zeros(9, dtype=np.float32))
    e.reset(seed=0)
    e.close()
    with pytest.raises(ex.StateError, match="closed"):
        e.step(np.zeros(9, dtype=np.float32))


@pytest.mark.parametrize(
    "scenario, error, path",
    [
        ({"controller.deadzon_kpa": 1.0}, ex.UnknownFieldError, "controller.deadzon_kpa"),
        ({"controller.deadzone_kpa": "wide"}, ex.WrongTypeError, "controller.deadzone_kpa"),
        ({"controller.deadzone_kpa": -1.0}, ex.OutOfRangeError, "controller.deadzone_kpa"),
        ({"controller.deadzone_kpa": float("nan")}, ex.OutOfRangeError, "controller.deadzone_kpa"),
        ({"chamber.dead_volume_ml": -5.0}, ex.OutOfRangeError, "chamber.dead_volume_ml"),
        ({"arm.tip_plate_mass_kg": -1.0}, ex.OutOfRangeError, "arm.tip_plate_mass_kg"),
        ({"controller.action_mode": "torque"}, ex.UnknownChoiceError, "controller.action_mode"),
        ({"vacuum.pressure_kpa": 300.0}, ex.InconsistentError, None),
        ({"tube.length_m": {"uniform": [3.0, 1.0]}}, ex.BadDistributionError, "tube.length_m"),
    ],
)
def test_bad_scenarios_raise_specific_errors(scenario, error, path):
    with pytest.raises(error) as info:
        gym.make("softpneu/ExtenSA-Reach-v1", scenario=scenario)
    assert isinstance(info.value, ex.ScenarioError)
    if path is not None:
        assert info.value.path == path and path in str(info.value)


def test_missing_file_and_bad_arguments(tmp_path):
    with pytest.raises(ex.ScenarioFileError):
        gym.make("softpneu/ExtenSA-Reach-v1", scenario=str(tmp_path / "missing.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("[controller\n")
    with pytest.raises(ex.ScenarioSyntaxError):
        gym.make("softpneu/ExtenSA-Reach-v1", scenario=str(bad))
    with pytest.raises(ex.UnknownArgumentChoiceError) as info:
        gym.make("softpneu/ExtenSA-Reach-v1", action_mode="torque")
    assert info.value.argument == "action_mode" and info.value.value == "torque"
    with pytest.raises(ex.InconsistentError):
        gym.make("softpneu/BHA-Reach-v2", action_mode="valve")
    with pytest.raises(ValueError, match="render_mode"):
        softpneu.ExtenSAReach(render_mode="human")


KINDS = {
    ex.ScenarioError: (
        ValueError,
        [
            "ScenarioFileError",
            "ScenarioSyntaxError",
            "UnknownFieldError",
            "WrongTypeError",
            "OutOfRangeError",
            "UnknownChoiceError",
            "InconsistentError",
            "BadDistributionError",
            "IncludeError",
        ],
    ),
    ex.ActionError: (ValueError, ["ActionShapeError", "ActionNotFiniteError", "ActionOutOfRangeError"]),
    ex.StateError: (RuntimeError, ["StateMismatchError", "NotResetError", "CorruptStateError"]),
    ex.ArgumentError: (ValueError, ["ArgumentOutOfRangeError", "UnknownArgumentChoiceError", "InvalidArgumentError"]),
    ex.NumericalError: (ArithmeticError, []),
    ex.OutputError: (OSError, []),
    ex.LogError: (ValueError, []),
    ex.ResourceError: (RuntimeError, []),
    ex.InternalError: (RuntimeError, []),
    ex.PolicyError: (RuntimeError, []),
}


def test_every_variant_class_subclasses_its_kind_and_the_builtin_it_is():
    named = {ex.SoftpneuError}
    for kind, (builtin, variants) in KINDS.items():
        assert kind.__bases__[0] is ex.SoftpneuError and issubclass(kind, builtin), kind
        named.add(kind)
        for name in variants:
            cls = getattr(ex, name)
            assert cls.__bases__[0] is kind and issubclass(cls, builtin), name
            named.add(cls)
    assert issubclass(ex.ScenarioFileError, OSError) and issubclass(ex.UnknownFieldError, KeyError)
    assert {getattr(ex, n) for n in ex.__all__} == named, "every class is in the table above"
    for name in ex.__all__:
        assert name in ex.__doc__, f"the module docstring's tree names {name}"


def test_the_classes_are_created_once_by_the_extension_and_named_by_the_documented_module():
    from softpneu import _softpneu

    for name in ex.__all__:
        cls = getattr(ex, name)
        assert cls is getattr(_softpneu, name) and cls.__module__ == "softpneu.exceptions", name
        assert cls.__doc__, name
    with pytest.raises(ex.ScenarioFileError) as one:
        softpneu.builtin_scenario("nope")
    with pytest.raises(ex.ScenarioFileError) as two:
        softpneu.builtin_scenario("nope")
    assert type(one.value) is type(two.value) is ex.ScenarioFileError
    assert one.value.file == "nope" and "no such built-in scenario" in one.value.reason


def test_an_unknown_field_prints_its_message_unquoted():
    with pytest.raises(ex.UnknownFieldError) as info:
        gym.make("softpneu/ExtenSA-Reach-v1", scenario={"controller.deadzon_kpa": 1.0})
    assert str(info.value).startswith("<overrides>: unknown field"), str(info.value)


def test_exceptions_pickle_with_their_fields():
    import pickle

    with pytest.raises(ex.OutOfRangeError) as info:
        gym.make("softpneu/ExtenSA-Reach-v1", scenario={"controller.deadzone_kpa": -1.0})
    back = pickle.loads(pickle.dumps(info.value))
    assert type(back) is ex.OutOfRangeError and str(back) == str(info.value)
    assert (back.path, back.value, back.min) == ("controller.deadzone_kpa", -1.0, info.value.min)


def test_a_foreign_state_is_a_corrupt_state_error_and_the_env_stays_usable(env):
    before = env._native.get_state()
    with pytest.raises(ex.CorruptStateError) as info:
        env._native.set_state('{"not": "a state"}')
    assert isinstance(info.value, ex.StateError) and info.value.reason
    assert env._native.get_state() == before
    env.step(np.zeros(6))


def test_baseline_arguments_are_argument_errors():
    from softpneu import baselines

    lengths = np.full((8, 3), 0.2)
    with pytest.raises(ex.UnknownArgumentChoiceError) as info:
        baselines.InverseEquilibriumModel.fit("cubic", lengths, lengths)
    assert (info.value.function, info.value.argument, info.value.value) == (
        "InverseEquilibriumModel.fit",
        "kind",
        "cubic",
    )
    with pytest.raises(ex.InvalidArgumentError) as info:
        baselines.InverseEquilibriumModel.fit("linear", np.zeros((8, 2)), np.zeros((8, 2)))
    assert info.value.argument == "lengths_m"
    with pytest.raises(ex.InvalidArgumentError, match="lengths_m"):
        baselines.LengthController(None, [0.2] * 9, [0.0] * 9, [80.0] * 9).act([0.2] * 8, 0.01)
