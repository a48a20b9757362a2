"""softpneu on a local Ray cluster (2 CPUs, started once for the module): ``backend="ray"`` gives
the local numbers bit for bit for evaluate, compare and sweep, whatever the chunking; what a
worker needs or returns goes through ``ray.put``/``ray.get``; a worker's default thread count is
the CPUs Ray assigned it; a policy's error in a worker is the PolicyError it would be locally."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import ray
import softpneu
from softpneu import _config, baselines
from softpneu.exceptions import PolicyError

SHORT = {"task.episode_s": 0.5}


@pytest.fixture(scope="module", autouse=True)
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    # The policies below are defined in this test module, which the workers cannot import: they
    # travel by value (as a script's own classes do; docs/cluster.md).
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray.shutdown()


class Hold:
    """A per-env policy with state (copied for every episode, locally and on the workers)."""

    def __init__(self):
        self.t = 0

    def __call__(self, obs):
        self.t += 1
        return np.full(6, np.sin(0.05 * self.t), dtype=np.float32)


def test_evaluate_on_ray_is_the_local_run_whatever_the_chunks():
    kw = dict(episodes=5, seed=9, num_envs=2, scenario=SHORT)
    local = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", **kw)
    assert softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", backend="ray", chunk_episodes=2, **kw) == local
    assert softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", backend="ray", **kw) == local
    # A Python policy travels by pickle (cloudpickle: a lambda too).
    mine = softpneu.evaluate(Hold(), "ExtenSA-Reach-v1", name="hold", **kw)
    assert softpneu.evaluate(Hold(), "ExtenSA-Reach-v1", name="hold", backend="ray", chunk_episodes=3, **kw) == mine
    zero = softpneu.batched(lambda obs: np.zeros((obs.shape[0], 6)))
    assert softpneu.evaluate(zero, "ExtenSA-Reach-v1", name="z", backend="ray", **kw) == softpneu.evaluate(
        zero, "ExtenSA-Reach-v1", name="z", **kw
    )


def test_compare_and_sweep_on_ray_are_the_local_ones():
    policies = {"ff": "model-ff", "pid": "pid", "hold": {"ExtenSA-Reach-v1": Hold()}}
    envs = ["ExtenSA-Reach-v1", "BHA-Reach-v2"]
    kw = dict(episodes=3, seed=1, num_envs=2, scenario=SHORT)
    local = softpneu.compare(policies, envs, **kw)
    remote = softpneu.compare(policies, envs, backend="ray", chunk_episodes=2, **kw)
    assert remote == local and remote.markdown == local.markdown and remote.csv == local.csv
    grid = {"pressure_sensor.noise_std_kpa": [0.1, 0.5]}  # a field both rigs read
    s_local = softpneu.sweep(["model-ff", "pid"], envs, grid=grid, **kw)
    s_ray = softpneu.sweep(["model-ff", "pid"], envs, grid=grid, backend="ray", chunk_episodes=1, **kw)
    assert s_ray == s_local and s_ray.csv == s_local.csv


def test_what_workers_need_and_return_goes_through_the_object_store():
    vec = softpneu.vector.ExtenSAReachVector(num_envs=2, scenario=SHORT)
    vec.reset(seed=3)
    vec.step(np.zeros((2, 6), dtype=np.float32))
    r = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=2, scenario=SHORT)
    c = softpneu.compare(["pid"], "BHA-Reach-v2", episodes=2, scenario=SHORT)
    pm = baselines.PaperModel(area_cm2=15.0)
    back = ray.get(ray.put((vec, r, c, pm)))
    assert back[1] == r and back[2] == c and back[3] == pm
    a = np.full((2, 6), 0.3, dtype=np.float32)
    copy = back[0]
    for x, y in zip(copy.step(a)[:4], vec.step(a)[:4]):
        assert np.array_equal(x, y)

    @ray.remote
    def step_there(env, actions):
        return env.step(actions)[0], env

    # Stepped in a task and sent back, it goes on as the copy stepped here does.
    obs, moved = ray.get(step_there.remote(vec, a))
    assert np.array_equal(obs, copy.step(a)[0])
    assert np.array_equal(moved.step(a)[0], copy.step(a)[0])


def test_a_workers_default_threads_are_the_cpus_ray_gave_it():
    @ray.remote
    def threads():
        from softpneu._softpneu import NativeEvaluation

        vec = softpneu.vector.ExtenSAReachVector(num_envs=2, scenario=SHORT)
        ev = NativeEvaluation("extensa_reach", [], 1, 0, 1, num_threads=_config.threads("evaluate", None))
        return _config.ray_worker_cpus(), vec.num_threads, ev.num_threads

    assert ray.get(threads.options(num_cpus=2).remote()) == (2, 2, 2)
    assert ray.get(threads.options(num_cpus=1).remote()) == (1, 1, 1)
    assert ray.get(threads.options(num_cpus=0.5).remote())[1] == 1

    @ray.remote(num_cpus=2)
    class Runner:
        """An actor (an RLlib env runner, say) holding a vector env."""

        def __init__(self):
            self.vec = softpneu.vector.ExtenSAReachVector(num_envs=4, scenario=SHORT)

        def threads(self):
            return self.vec.num_threads

    actor = Runner.remote()
    assert ray.get(actor.threads.remote()) == 2
    ray.kill(actor)
    assert _config.ray_worker_cpus() is None, "the driver is no worker: its default is every core"


def test_a_policy_failing_in_a_worker_is_the_policy_error_it_is_locally():
    def broken(obs):
        raise ValueError("boom")

    with pytest.raises(PolicyError, match="boom") as info:
        softpneu.evaluate(broken, "ExtenSA-Reach-v1", episodes=4, scenario=SHORT, backend="ray", chunk_episodes=2)
    assert info.value.policy == "broken" and info.value.episode in (0, 2) and info.value.step == 0


def test_the_sweep_example_runs_on_ray_and_gives_the_local_numbers(tmp_path):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[2] / "examples" / "sweep_deadzone.py"
    spec = importlib.util.spec_from_file_location("sweep_deadzone", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["sweep_deadzone"] = module
    spec.loader.exec_module(module)
    ray.cloudpickle.register_pickle_by_value(module)  # the example's module is not importable on the workers
    on_ray = module.main(backend="ray", episodes=3, out=str(tmp_path))
    local = module.main(backend="local", episodes=3, out=None)
    assert on_ray.rows == local.rows and on_ray.markdown == local.markdown and on_ray.csv == local.csv
    # What the example is about: a wider deadzone switches the valves less and holds less precisely.
    narrow, wide = (
        on_ray.result("model-ff", "ExtenSA-Reach-v1", **{"controller.deadzone_kpa": d}) for d in (0.5, 10.0)
    )
    assert narrow.summary["valve_switches"]["mean"] > wide.summary["valve_switches"]["mean"]
    assert narrow.summary["ss_error_direction_deg"]["mean"] < wide.summary["ss_error_direction_deg"]["mean"]
    assert (tmp_path / "sweep.md").exists() and len(on_ray.figures) == 12


def test_the_module_qualified_id_works_in_a_process_that_never_imported_softpneu():
    import subprocess

    code = (
        "import sys, gymnasium as gym\n"
        "assert 'softpneu' not in sys.modules\n"
        "e = gym.make_vec('softpneu:softpneu/ExtenSA-Reach-v1', num_envs=2, vectorization_mode='vector_entry_point')\n"
        "print(type(e).__name__, e.num_envs)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ExtenSAReachVector", "2"]
