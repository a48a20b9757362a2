"""Reliability from Python: public functions validate their inputs with typed errors, states are
checked when restored, the vector env matches single envs in episode length and can be stepped
from several threads (docs/reliability.md, "Every accepted input simulates or is refused")."""

import json
import threading

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from softpneu import baselines
from softpneu import exceptions as ex


def _bha_data(n=60):
    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.17, 0.32, (n, 3))
    return lengths, 800 * ((lengths - 0.17) / 0.15) ** 1.8


def test_fit_and_predict_refuse_non_finite_data():
    lengths, pressures = _bha_data()
    pressures[7, 1] = np.nan
    for kind in ("linear", "celm"):
        with pytest.raises(ex.InvalidArgumentError, match="row 7"):
            baselines.InverseEquilibriumModel.fit(kind, lengths, pressures)
    model = baselines.InverseEquilibriumModel.fit("linear", *_bha_data())
    bad = lengths[:3].copy()
    bad[2, 0] = np.inf
    with pytest.raises(ex.InvalidArgumentError, match="not finite"):
        model.predict(bad)
    with pytest.raises(ex.InvalidArgumentError, match="expected"):
        model.predict(lengths[:, :2])


def test_length_controller_refuses_low_above_high():
    with pytest.raises(ex.InvalidArgumentError, match="chamber 1"):
        baselines.LengthController(None, [0.2] * 3, [0.0, 90.0, 0.0], [80.0, 10.0, 80.0])


def test_ragged_actions_and_string_options_are_typed_errors():
    env = gym.make("softpneu/ExtenSA-Reach-v1")
    env.reset(seed=0)
    with pytest.raises(ex.ActionError):
        env.step([[0.0, 0.1], [0.2]])
    with pytest.raises(ex.InvalidArgumentError, match="payload_kg"):
        env.reset(seed=0, options={"payload_kg": "heavy"})


def test_num_envs_and_seeds_are_checked():
    with pytest.raises(ex.ArgumentOutOfRangeError):
        gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=-1)
    with pytest.raises(ex.InvalidArgumentError):
        gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=2.5)
    env = gym.make("softpneu/ExtenSA-Reach-v1")
    with pytest.raises(ex.ArgumentOutOfRangeError):
        env.reset(seed=2**64 + 5)
    envs = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=2)
    with pytest.raises(ex.ArgumentOutOfRangeError):
        envs.reset(seed=2**64 + 5)
    with pytest.raises(ex.ArgumentOutOfRangeError):
        envs.reset(seed=[1, -1])


def test_a_vector_env_too_large_for_memory_is_refused_up_front():
    # It aborted the process on a failed allocation; now the count's memory is estimated first.
    with pytest.raises(ex.ResourceError, match=r"`num_envs` = 1000000000000 needs .* is available"):
        gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=10**12)


def test_baseline_sizes_are_checked_against_memory_not_allocated_blindly():
    # Each aborted the interpreter on a failed allocation (SIGABRT); now each size a user passes
    # goes through the memory estimate, and the counts and parameters through their ranges.
    model = baselines.PaperModel()
    with pytest.raises(ex.ResourceError, match=r"`window` = 1000000000 needs"):
        baselines.LoadEstimator(model, window=10**9)
    with pytest.raises(ex.ResourceError, match=r"`bellows` = 1000000000000 needs"):
        baselines.PaperModel(bellows=10**12)
    with pytest.raises(ex.ResourceError, match=r"`hidden` = 10000000000 needs"):
        baselines.InverseEquilibriumModel.fit("celm", *_bha_data(), hidden=10**10)
    with pytest.raises(ex.InvalidArgumentError, match="bellows"):
        baselines.PaperModel(bellows=0)
    with pytest.raises(ex.ArgumentOutOfRangeError, match="stiffness_n_m"):
        baselines.PaperModel(stiffness_n_m=float("nan"))
    with pytest.raises(ex.ArgumentOutOfRangeError, match="`g`"):
        baselines.LoadEstimator(model, window=3, g=-9.81)
    assert baselines.LoadEstimator(model, window=50) is not None


def test_baseline_counts_of_the_wrong_type_are_typed_errors_that_name_the_argument():
    # pyo3's own conversion raised an untyped TypeError or OverflowError; a bool was a count.
    import numpy as np

    model = baselines.PaperModel()
    for bad in (2.5, "3", True, [3]):
        with pytest.raises(ex.InvalidArgumentError, match=r"LoadEstimator.*`window`"):
            baselines.LoadEstimator(model, window=bad)
    with pytest.raises(ex.ArgumentOutOfRangeError, match=r"`window`"):
        baselines.LoadEstimator(model, window=-1)
    with pytest.raises(ex.InvalidArgumentError, match=r"`window`.*out of range"):
        baselines.LoadEstimator(model, window=10**40)
    with pytest.raises(ex.InvalidArgumentError, match=r"PaperModel.*`bellows`"):
        baselines.PaperModel(bellows=6.0)
    with pytest.raises(ex.InvalidArgumentError, match=r"`hidden`"):
        baselines.InverseEquilibriumModel.fit("celm", *_bha_data(), hidden=20.5)
    # Whole numbers of other types are counts.
    assert baselines.LoadEstimator(model, window=np.int64(4)) is not None
    assert baselines.LoadEstimator(model, window=None) is not None
    assert baselines.PaperModel(bellows=np.int32(6)) is not None


def test_set_state_refuses_foreign_and_tampered_states():
    extensa = softpneu.envs.ExtenSAReach()
    bha = softpneu.envs.BHAReach()
    extensa.reset(seed=0)
    bha.reset(seed=0)
    good = extensa._native.get_state()
    with pytest.raises(ex.StateError):
        extensa._native.set_state(bha._native.get_state())
    tampered = json.loads(good)
    tampered["sim"]["pneu"]["gas"]["p"][0] = -5.0
    with pytest.raises(ex.StateError):
        extensa._native.set_state(json.dumps(tampered))
    tampered = json.loads(good)
    tampered["task"]["steps"] = 10**9
    with pytest.raises(ex.StateError):
        extensa._native.set_state(json.dumps(tampered))
    assert extensa._native.get_state() == good
    extensa.step(extensa.action_space.sample())


def _step_from_threads(env, action, threads=4, steps=50):
    """Steps ``env`` ``steps`` times from each of ``threads`` threads at once; the errors raised."""
    errors = []

    def work():
        try:
            for _ in range(steps):
                env.step(action)
        except Exception as e:
            errors.append(e)

    running = [threading.Thread(target=work) for _ in range(threads)]
    for t in running:
        t.start()
    for t in running:
        t.join()
    return errors


def test_vector_env_steps_from_several_threads():
    envs = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=4)
    envs.reset(seed=0)
    assert not _step_from_threads(envs, np.zeros(envs.action_space.shape))


def test_a_single_env_steps_from_several_threads_as_if_one_after_another():
    """It raised an untyped ``RuntimeError: Already borrowed``; now the steps are serialised and
    the env ends where 200 steps in a row end."""
    env = gym.make("softpneu/ExtenSA-Reach-v1", scenario={"task.episode_s": 10.0})
    ref = gym.make("softpneu/ExtenSA-Reach-v1", scenario={"task.episode_s": 10.0})
    env.reset(seed=0)
    ref.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    assert not _step_from_threads(env, zero)
    for _ in range(200):
        last = ref.step(zero)[0]
    assert np.array_equal(env.step(zero)[0], ref.step(zero)[0]) and last is not None


def test_make_vec_keeps_a_shorter_scenario_episode():
    short = {"task.episode_s": 0.5}
    env = gym.make("softpneu/ExtenSA-Reach-v1", scenario=short)
    env.reset(seed=0)
    single = next(k for k in range(1, 10_000) if env.step(np.zeros(env.action_space.shape))[3])
    envs = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=2, scenario=short)
    envs.reset(seed=0)
    vector = next(k for k in range(1, 10_000) if envs.step(np.zeros(envs.action_space.shape))[3].all())
    assert single == vector == 50


def test_a_pickle_carries_the_resolved_scenario(tmp_path):
    import pickle

    path = tmp_path / "mine.toml"
    path.write_text(
        'include = "extensa_reach.toml"\n[arm]\ndamping_n_s_m = 1.5\n[payload]\nmass_kg = { uniform = [0.0, 0.3] }\n'
    )
    env = softpneu.envs.ExtenSAReach(scenario=str(path))
    env.reset(seed=3)
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape))
    blob = pickle.dumps(env)
    # The copy must not depend on the file: edit it, then delete it.
    path.write_text('include = "extensa_reach.toml"\n[arm]\ndamping_n_s_m = 9.0\n')
    copy_a = pickle.loads(blob)
    path.unlink()
    copy_b = pickle.loads(blob)
    a = np.full(env.action_space.shape, 0.3)
    want = env.step(a)
    for c in (copy_a, copy_b):
        got = c.step(a)
        assert np.array_equal(got[0], want[0]) and got[1] == want[1]
    # A fresh episode of the copy draws from the same distribution as the original.
    assert np.array_equal(copy_b.reset(seed=11)[0], env.reset(seed=11)[0])


@pytest.mark.parametrize(
    "value",
    [np.float64(1.5), np.float32(1.5), np.array(1.5), np.array([1.5])[0]],
    ids=["float64", "float32", "0-d array", "array item"],
)
def test_numpy_scalars_in_a_scenario_dict_count_as_their_values(value):
    """A NumPy scalar in ``scenario=`` is the number it holds (not its repr), in every entry
    point that takes a scenario dict."""
    plain = gym.make("softpneu/ExtenSA-Reach-v1", scenario={"controller.deadzone_kpa": 1.5})
    numpy = gym.make("softpneu/ExtenSA-Reach-v1", scenario={"controller.deadzone_kpa": value})
    a, _ = plain.reset(seed=3)
    b, _ = numpy.reset(seed=3)
    act = plain.action_space.sample() * 0 + 0.3
    for _ in range(5):
        a = plain.step(act)[0]
        b = numpy.step(act)[0]
    np.testing.assert_array_equal(a, b)
    vec = gym.make_vec(
        "softpneu/ExtenSA-Reach-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        scenario={"controller.deadzone_kpa": value, "sim.substep_s": np.float64(0.0005), "tube.segments": np.int64(16)},
    )
    vec.reset(seed=1)
    vec.close()
    scenario = {"controller.deadzone_kpa": value, "task.episode_s": np.float32(0.5)}
    result = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=1, scenario=scenario)
    assert len(result.records) == 1


@pytest.mark.parametrize(
    "override",
    [{"scenario.robot": "bha"}, {"task.kind": "none"}, {"task": {"kind": "track"}}],
    ids=["robot", "task", "task table"],
)
def test_an_ids_robot_and_task_cannot_be_overridden(override):
    """An override that would make ExtenSA-Reach-v1 another robot or task is refused by name in
    every entry point, never run (and reported) under the id."""
    with pytest.raises(ex.InconsistentError, match="ExtenSA-Reach-v1 is robot extensa, task reach"):
        gym.make("softpneu/ExtenSA-Reach-v1", scenario=override)
    with pytest.raises(ex.InconsistentError, match="ExtenSA-Reach-v1 is robot extensa, task reach"):
        gym.make_vec(
            "softpneu/ExtenSA-Reach-v1", num_envs=2, vectorization_mode="vector_entry_point", scenario=override
        )
    with pytest.raises(ex.InconsistentError, match="ExtenSA-Reach-v1 is robot extensa, task reach"):
        softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=1, scenario=override)
    # Overrides that keep the robot and task are the point of scenario=.
    gym.make("softpneu/ExtenSA-Reach-v1", scenario={"task.kind": "reach", "tube.length_m": 1.5}).reset(seed=0)


def test_a_vector_seed_that_would_wrap_and_a_fractional_fit_start_are_refused():
    """Env i of a vector env resets with seed + i: a seed within num_envs of 2**64 would wrap to
    another episode's seed (it gave env 2 the seed 0); ``starts=2.7`` was truncated to 2."""
    vec = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=3, vectorization_mode="vector_entry_point")
    with pytest.raises(ex.ArgumentOutOfRangeError, match="seed"):
        vec.reset(seed=2**64 - 2)
    vec.reset(seed=2**64 - 3)
    vec.close()
    with pytest.raises(ex.InvalidArgumentError, match="starts"):
        softpneu.fit("extensa_reach", [], ["tube.length_m=0.5..5"], starts=2.7)


def _with_arm_velocities(state: str, envs: bool, qd: float) -> str:
    """A state whose arm (the first env's, in a vector env's state) moves at ``qd`` in every
    coordinate: well-formed, so it is restored, but no arm moves so (a chamber's gas is
    compressed past vacuum within a substep)."""
    s = json.loads(state)
    sim = (s["envs"][0] if envs else s)["sim"]
    sim["arm"]["qd"] = [qd] * len(sim["arm"]["qd"])
    return json.dumps(s)


def test_a_numerical_error_carries_its_fields_and_in_a_vector_env_its_env():
    """``NumericalError`` has the documented ``time_s``, ``what`` and ``value`` (for a pressure
    that is not physically possible too), and from a vector env ``what`` names the env. No
    accepted scenario diverges (a too-small reservoir, say, is refused), so the arm is set
    moving at 10 km/s."""
    with pytest.raises(ex.ScenarioError, match="reservoir_volume_l"):
        gym.make("softpneu/ExtenSA-Reach-v1", scenario={"supply.reservoir_volume_l": 1e-4})
    env = gym.make("softpneu/ExtenSA-Reach-v1")
    env.reset(seed=0)
    native = env.unwrapped._native
    native.set_state(_with_arm_velocities(native.get_state(), False, 1e4))
    with pytest.raises(ex.NumericalError) as single:
        for _ in range(50):
            env.step(np.ones(6))
    e = single.value
    assert e.time_s > 0 and isinstance(e.what, str) and e.what and isinstance(e.value, float), vars(e)
    vec = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=3, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    vnative = vec.unwrapped._native if hasattr(vec.unwrapped, "_native") else vec._native
    vnative.set_state(_with_arm_velocities(vnative.get_state(), True, 1e4))
    with pytest.raises(ex.NumericalError) as batched:
        for _ in range(50):
            vec.step(np.ones((3, 6)))
    assert batched.value.what.startswith("env 0: "), batched.value.what
    assert batched.value.time_s == e.time_s


def test_a_reset_payload_the_scenario_would_refuse_is_refused_and_loses_nothing():
    """The BHA's base bellows carry about 2.6 kg of payload before resting on their limits: the
    scenario refuses `payload.mass_kg = 5`, and a reset option of 5 kg is refused the same way,
    naming the bound, with the env as it was."""
    env = gym.make("softpneu/BHA-Reach-v2")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ex.ScenarioError):
        gym.make("softpneu/BHA-Reach-v2", scenario={"payload.mass_kg": 5.0})
    with pytest.raises(ex.ArgumentOutOfRangeError, match="payload_kg") as e:
        env.reset(seed=1, options={"payload_kg": 5.0})
    assert 0.5 < e.value.max < 5.0
    env.reset(seed=1, options={"payload_kg": 0.9 * e.value.max})
    assert gym.make("softpneu/ExtenSA-Reach-v1").reset(seed=0, options={"payload_kg": 2.0})[1]["payload_kg"] == 2.0


def test_baseline_helpers_check_their_inputs():
    """Lists and float32 arrays are arrays (they raised pyo3's TypeError); an empty or NaN set of
    resting errors and ragged convergence data are typed errors (they gave NaN or an answer)."""
    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.17, 0.32, (60, 3))
    pressures = 1000.0 * (lengths - 0.17) / 0.15
    as_list = baselines.InverseEquilibriumModel.fit("linear", lengths.tolist(), pressures.tolist())
    as_f32 = baselines.InverseEquilibriumModel.fit("linear", lengths.astype(np.float32), pressures.astype(np.float32))
    ref = baselines.InverseEquilibriumModel.fit("linear", lengths, pressures)
    assert np.allclose(as_list.predict(lengths), ref.predict(lengths))
    assert np.allclose(as_f32.predict(lengths.tolist()), ref.predict(lengths), atol=1e-3)
    for bad in ([], [1.0], [1.0, float("nan")], [1.0, -2.0]):
        with pytest.raises(ex.InvalidArgumentError, match="errors"):
            baselines.threshold_from_resting_errors(bad)
    assert baselines.threshold_from_resting_errors([40.0, 50.0, 60.0]) == pytest.approx(
        50.0 + 2 * np.std([40.0, 50.0, 60.0])
    )
    t, good = [0.0, 1.0, 2.0], [[0.2, 0.2], [0.2, 0.2], [0.2, 0.2]]
    assert baselines.convergence_time(t, good, [0.2, 0.2], 0.01) is not None
    for args, name in (
        ((t, good[:2], [0.2, 0.2], 0.01), "lengths"),
        ((t, [[0.2], [0.2, 0.2], [0.2, 0.2]], [0.2, 0.2], 0.01), "lengths"),
        ((t, good, [0.2, 0.2], 0.0), "eps"),
        (([0.0, float("nan"), 2.0], good, [0.2, 0.2], 0.01), "times"),
    ):
        with pytest.raises(ex.InvalidArgumentError, match=name):
            baselines.convergence_time(*args)
