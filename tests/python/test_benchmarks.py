"""The benchmarks cannot rot: the NumPy port of the ExtenSA plant follows softpneu's trajectory
within the stated tolerance and uses softpneu's documented defaults, and the peer and memory
benchmarks run end to end in their quick modes (timings are printed, never asserted)."""

from __future__ import annotations

import pathlib
import re
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy_extensa  # noqa: E402


def test_numpy_port_follows_softpneu_within_the_stated_tolerance():
    r = numpy_extensa.run_check(200)
    # The run must exercise the plant: regulation up to > 100 kPa, a bend past 25°, the payload.
    assert r["max_pressure_kpa"] > 100.0 and r["max_alpha_deg"] > 25.0
    assert r["max_dev_pressure_kpa"] <= numpy_extensa.CHECK_TOL_KPA, r
    assert r["max_dev_alpha_deg"] <= numpy_extensa.CHECK_TOL_ALPHA_DEG, r
    assert r["max_dev_length_m"] <= numpy_extensa.CHECK_TOL_LENGTH_M, r


def test_numpy_port_defaults_are_softpneus_documented_defaults():
    documented = {}
    for doc in ("docs/extensa.md", "docs/pneumatics.md"):
        for field, value in re.findall(r"^\| `([a-z_]+\.[a-z_0-9]+)` \| `([^`]+)` \|", (ROOT / doc).read_text(), re.M):
            documented[field] = value
    for field, value in numpy_extensa.DEFAULTS.items():
        assert field in documented, f"{field} is not a documented softpneu parameter"
        assert float(documented[field]) == value, f"{field}: port {value}, softpneu {documented[field]}"


def test_numpy_port_steps_envs_independently_of_batch_size():
    one = numpy_extensa.ExtensaNumpy(1, params={"pressure_sensor.noise_std_kpa": 0.0})
    three = numpy_extensa.ExtensaNumpy(3, params={"pressure_sensor.noise_std_kpa": 0.0})
    for k in range(5):
        sp = numpy_extensa.check_setpoints(k)
        one.step(sp[None])
        three.step(np.tile(sp, (3, 1)))
    assert np.array_equal(np.repeat(one.gas_p, 3, axis=0), three.gas_p)
    assert np.array_equal(np.repeat(one.q, 3, axis=0), three.q)


def test_peers_quick_run_prints_every_row(capsys):
    import peers

    peers.main(["--quick", "--markdown"])
    out = capsys.readouterr().out
    for name in (
        "single env via gymnasium.make",
        "first second",
        "native vector env",
        "SyncVectorEnv over softpneu",
        "CartPole-v1",
        "Hopper-v5",
        "HalfCheetah-v5",
        "EnvPool",
        "NumPy port",
    ):
        assert name in out, name
    rows = [line for line in out.splitlines() if line.startswith("| ") and "---" not in line][1:]
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[2] != "—" or "skipped" in cells[4], f"a row neither measured nor skipped with a reason: {line}"


@pytest.mark.skipif(not pathlib.Path("/proc/self/status").exists(), reason="peak RSS is read from /proc (Linux)")
def test_memory_benchmark_runs(capsys):
    import memory

    memory.main(["--num-envs", "4", "--markdown"])
    out = capsys.readouterr().out
    assert "extensa_hold" in out and "ExtenSA-Hold-v1" in out
