"""Ctrl-C during a long call: a baseline run entirely in Rust (GIL released) and a Python policy
stepped from Python both stop with KeyboardInterrupt within a second, and softpneu keeps working
in the same process afterwards."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

# Runs a long evaluation, reports when it starts and when (and how) it stopped, then checks that
# a new evaluation in the same process still works and gives the numbers a fresh process gives.
CHILD = """
import signal, sys, time
# A test run started in the background of a shell without job control inherits SIGINT ignored,
# and Python then keeps it ignored; Ctrl-C at a terminal is what is tested, so restore it.
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
import softpneu

policy = sys.argv[1]
if policy == "python":
    policy = lambda obs: np.zeros(6)
print("started", flush=True)
try:
    softpneu.evaluate(policy, "ExtenSA-Reach-v1", episodes=100000, num_envs=8)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", time.time(), flush=True)
r = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=2, scenario={"task.episode_s": 0.5})
print("after", repr(r.summary["rmse_alpha_deg"]["mean"]), flush=True)
"""


def _fresh_mean() -> str:
    import softpneu

    r = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=2, scenario={"task.episode_s": 0.5})
    return repr(r.summary["rmse_alpha_deg"]["mean"])


def _interrupted(code: str, *args: str, timeout: float = 120) -> list[str]:
    """Runs ``code`` in a child process, sends SIGINT a second after it prints "started", and
    returns its output lines after checking that the first says "interrupted" within a second
    of the signal."""
    child = subprocess.Popen(
        [sys.executable, "-c", code, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout.readline().strip() == "started"
        time.sleep(1.0)
        sent = time.time()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=timeout)
    finally:
        child.kill()
    assert child.returncode == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("interrupted"), out + err
    latency = float(lines[0].split()[1]) - sent
    assert latency < 1.0, f"KeyboardInterrupt {latency:.2f} s after SIGINT"
    return lines


@pytest.mark.parametrize("policy", ["model-ff", "python"])
def test_ctrl_c_stops_a_long_evaluation_quickly_and_softpneu_stays_usable(policy):
    lines = _interrupted(CHILD, policy)  # well into the run (it would take hours)
    assert lines[1] == f"after {_fresh_mean()}", "the same numbers after an interruption"


# Interrupts a baseline run on the native evaluation itself (SIGINT from a timer thread; the
# handler runs on the main thread, inside the Rust run's signal poll).
STOPPED = """
import os, signal, threading
signal.signal(signal.SIGINT, signal.default_int_handler)  # as in CHILD: never inherited as ignored
from softpneu._softpneu import NativeEvaluation, StateError

ev = NativeEvaluation("extensa_reach", [], 100000, 0, 8)
threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
try:
    ev.run_baseline("model-ff")
    print("finished")
except KeyboardInterrupt:
    print("interrupted")
for call in (lambda: ev.run_baseline("model-ff"), ev.next_wave, lambda: ev.result("e", "p")):
    try:
        call()
        print("went on")
    except StateError as e:
        print("refused:", "start a new one" in str(e))
"""


def test_an_interrupted_baseline_run_refuses_to_go_on_rather_than_skip_its_wave():
    out = subprocess.run([sys.executable, "-c", STOPPED], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ["interrupted"] + ["refused: True"] * 3, out.stdout + out.stderr


# One vector step that takes seconds (2048 envs at a 10 µs substep: 1 000 substeps per env per
# step, about 3 s on two cores), interrupted in the middle of it.
VECTOR_CHILD = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
import gymnasium as gym
import numpy as np
import softpneu
from softpneu import exceptions as ex

vec = gym.make_vec("softpneu/ExtenSA-Reach-v1", num_envs=2048, vectorization_mode="vector_entry_point",
                   scenario={"sim.substep_s": 1e-5, "sim.mechanics": "heun"})
vec.reset(seed=0)
actions = np.zeros((2048, 6))
print("started", flush=True)
try:
    for _ in range(1000):
        vec.step(actions)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", time.time(), flush=True)
try:
    vec.step(actions)
    print("stepped after the interruption", flush=True)
except ex.StateError as e:
    print("needs a reset:", type(e).__name__, flush=True)
obs, _ = vec.reset(seed=0)
print("after" if obs.shape == (2048, vec.single_observation_space.shape[0]) else "bad reset", flush=True)
"""


def test_ctrl_c_stops_one_long_vector_step_and_the_vector_env_asks_for_a_reset():
    lines = _interrupted(VECTOR_CHILD)
    assert lines[1].startswith("needs a reset"), lines
    assert lines[2] == "after", lines
