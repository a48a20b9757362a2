"""What a worker process needs or returns pickles: the native vector env (continuing bit for
bit, a pending autoreset included), evaluation results and comparisons (equal to their copies,
NaN metrics included), and the papers' models and controllers (equal, and answering the same).
Also the thread settings: any ``num_threads`` gives the same numbers; bad ones are typed errors."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
import softpneu
from softpneu import baselines
from softpneu._softpneu import NativeResult
from softpneu.exceptions import ArgumentError, CorruptStateError, InvalidArgumentError

SHORT = {"task.episode_s": 0.5}


def _same_step(a, b):
    for x, y in zip(a[:4], b[:4]):
        assert np.array_equal(x, y)
    assert a[4].keys() == b[4].keys()
    for k in a[4]:
        assert np.array_equal(a[4][k], b[4][k]), k


@pytest.mark.parametrize("num_threads", [None, 2])
def test_a_pickled_vector_env_continues_bit_for_bit_through_an_autoreset(num_threads):
    vec = gym.make_vec(
        "softpneu/ExtenSA-Reach-v1",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        max_episode_steps=4,
        num_threads=num_threads,
    )
    vec.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(4):  # the fourth step truncates: the next one is an autoreset
        *_, trunc, _ = vec.step(rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32))
    assert trunc.all()
    for copied in (pickle.loads(pickle.dumps(vec)), copy.deepcopy(vec)):
        assert copied.num_envs == 3 and copied.spec == vec.spec
        assert copied.action_space == vec.action_space and copied.observation_space == vec.observation_space
        if num_threads is not None:
            assert copied.num_threads == num_threads
        actions = rng.uniform(-1, 1, (6,) + vec.action_space.shape).astype(np.float32)
        theirs = [copied.step(a) for a in actions]
        first = theirs[0]
        assert not first[3].any() and (first[1] == 0).all(), "the autoreset step survived the pickle"
        # The original, stepped the same way from its own copy, gives the same steps.
        again = pickle.loads(pickle.dumps(vec))
        for a, t in zip(actions, theirs):
            _same_step(again.step(a), t)
    # A restored env reads no file: its scenario is the resolved text.
    assert "episode_s" in vec._native.resolved_scenario()


def test_a_vector_env_state_of_another_size_is_refused():
    a = softpneu.vector.ExtenSAReachVector(num_envs=2, scenario=SHORT)
    b = softpneu.vector.ExtenSAReachVector(num_envs=3, scenario=SHORT)
    with pytest.raises(CorruptStateError, match="2 envs"):
        b._native.set_state(a._native.get_state())


def test_results_and_comparisons_pickle_to_equal_objects_nan_metrics_included():
    r = softpneu.evaluate("model-ff", "ExtenSA-Estimate-v1", episodes=3, num_envs=2, scenario=SHORT)
    assert any(np.isnan(v) for rec in r.records for v in rec.values() if isinstance(v, float)), "a NaN metric"
    back = pickle.loads(pickle.dumps(r))
    assert back == r and back is not r
    assert back.summary.keys() == r.summary.keys() and back.metrics == r.metrics
    assert np.array_equal(back.values("return"), r.values("return"))
    other = softpneu.evaluate("model-ff", "ExtenSA-Estimate-v1", episodes=3, num_envs=2, seed=1, scenario=SHORT)
    assert other != r
    c = softpneu.compare(["model-ff", "pid"], ["ExtenSA-Reach-v1", "BHA-Reach-v2"], episodes=2, scenario=SHORT)
    c2 = pickle.loads(pickle.dumps(c))
    assert c2 == c and c2.markdown == c.markdown and c2.result("pid", "BHA-Reach-v2") == c.result("pid", "BHA-Reach-v2")
    with pytest.raises(CorruptStateError):
        NativeResult._from_state('{"env": "x"}')


def test_chunks_of_an_evaluation_put_together_are_the_whole():
    from softpneu._softpneu import NativeEvaluation

    whole = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=5, seed=3, num_envs=2, scenario=SHORT)
    text = NativeEvaluation("extensa_reach", ["task.episode_s=0.5"], 5, 3, 2).resolved_scenario()
    parts = []
    for first, count in [(0, 2), (2, 1), (3, 2)]:
        ev = NativeEvaluation("x", [], count, 3, 2, first_episode=first, resolved=text)
        ev.run_baseline("model-ff")
        parts.append(ev.result("ExtenSA-Reach-v1", "model-ff"))
    assert NativeResult.concat(parts) == whole.native
    with pytest.raises(InvalidArgumentError, match="episode"):
        NativeResult.concat([parts[0], parts[2]])


def test_the_papers_models_and_controllers_pickle_and_answer_the_same():
    pm = baselines.PaperModel(area_cm2=17.0, bellows=6)
    pm2 = pickle.loads(pickle.dumps(pm))
    assert pm2 == pm and pm2 != baselines.PaperModel()
    assert np.array_equal(pm2.pressures(0.4, 0.1, 0.3), pm.pressures(0.4, 0.1, 0.3))

    est = baselines.LoadEstimator(pm, window=3)
    for k in range(4):
        est.push(0.3 + 0.01 * k, 0.3, [10.0 * k] * 6)
    est.mark_free()
    est2 = copy.deepcopy(est)
    for e in (est, est2):
        e.push(0.5, 0.31, [40.0] * 6)
    assert est2 == est and est2.estimates() == est.estimates()

    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.17, 0.32, (60, 3))
    pressures = 800 * ((lengths - 0.17) / 0.15) ** 1.8
    models = [baselines.InverseEquilibriumModel.fit(kind, lengths, pressures) for kind in ("linear", "celm", "celm")]
    for m in models:
        m2 = pickle.loads(pickle.dumps(m))
        assert m2 == m and np.array_equal(m2.predict(lengths[:5]), m.predict(lengths[:5]))
    assert models[0] != models[1]

    low, high = [0.0] * 9, [80.0] * 9
    lc = baselines.LengthController(models, [0.25] * 9, low, high)
    cc = baselines.CompliantController(models, [0.25] * 9, low, high, 40.0)
    lc.act([0.24] * 9, 0.01)  # the PID's memory is part of the state
    cc.act([0.24] * 9, [30.0] * 9, 0.01)
    for ctl, step in ((lc, lambda c: c.act([0.23] * 9, 0.01)), (cc, lambda c: c.act([0.23] * 9, [35.0] * 9, 0.01))):
        ctl2 = pickle.loads(pickle.dumps(ctl))
        assert ctl2 == ctl
        a, b = step(ctl), step(ctl2)
        assert np.array_equal(
            np.asarray(a[0] if isinstance(a, tuple) else a), np.asarray(b[0] if isinstance(b, tuple) else b)
        )
        assert ctl2.target_m == ctl.target_m
    assert pickle.loads(pickle.dumps(baselines.LengthController(None, [0.25] * 9, low, high))).target_m == [0.25] * 9


@pytest.mark.parametrize("num_threads", [1, 3])
def test_any_thread_count_gives_the_same_numbers(num_threads):
    kw = dict(episodes=4, seed=2, num_envs=4, scenario=SHORT)
    assert softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", num_threads=num_threads, **kw) == softpneu.evaluate(
        "model-ff", "ExtenSA-Reach-v1", **kw
    )
    c = softpneu.compare(["pid"], ["BHA-Reach-v2"], num_threads=num_threads, **kw)
    assert c == softpneu.compare(["pid"], ["BHA-Reach-v2"], **kw)
    vec = softpneu.vector.BHAReachVector(num_envs=3, scenario=SHORT, num_threads=num_threads)
    ref = softpneu.vector.BHAReachVector(num_envs=3, scenario=SHORT)
    assert vec.num_threads == num_threads
    vec.reset(seed=4), ref.reset(seed=4)
    for a in np.random.default_rng(1).uniform(-1, 1, (5, 3, 9)).astype(np.float32):
        _same_step(vec.step(a), ref.step(a))


@pytest.mark.parametrize("bad", [0, -1, 2.5, "2", True, softpneu.MAX_THREADS + 1])
def test_bad_thread_counts_are_typed_errors_naming_num_threads(bad):
    for call in (
        lambda: softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=1, num_threads=bad),
        lambda: softpneu.compare(["model-ff"], ["ExtenSA-Reach-v1"], episodes=1, num_threads=bad),
        lambda: softpneu.vector.ExtenSAReachVector(num_envs=2, num_threads=bad),
    ):
        with pytest.raises(ArgumentError) as info:
            call()
        assert info.value.argument == "num_threads"


def test_a_pickled_state_that_does_not_fit_together_is_a_corrupt_state_error_not_a_crash():
    import json

    def tampered(obj, change):
        fn, (state,) = obj.__reduce__()
        d = json.loads(state)
        change(d)
        return lambda: fn(json.dumps(d))

    est = baselines.LoadEstimator(baselines.PaperModel(), window=3)
    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.17, 0.32, (60, 3))
    celm = baselines.InverseEquilibriumModel.fit("celm", lengths, 800 * ((lengths - 0.17) / 0.15) ** 1.8)
    lc = baselines.LengthController([celm] * 3, [0.25] * 9, [0.0] * 9, [80.0] * 9)
    for make in (
        tampered(est, lambda d: d.update(window=7)),
        tampered(celm, lambda d: d["Celm"]["bias"].pop()),
        tampered(lc, lambda d: d["pid"]["integral"].pop()),
        tampered(lc, lambda d: d["target_m"].pop()),
        lambda: baselines.PaperModel._from_state("not json"),
    ):
        with pytest.raises(CorruptStateError):
            make()
