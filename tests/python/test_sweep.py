"""``softpneu.sweep``: a grid of scenario overrides × policies × envs; each row is the evaluation
at its grid point, the tables and figures come from Rust (the same as ``softpneu sweep``), bad
grids are the scenario's typed errors naming the field; and ``backend="ray"`` without Ray
installed is a ResourceError saying how to install it."""

from __future__ import annotations

import csv
import io
import pathlib
import pickle
import re
import subprocess
import sys

import numpy as np
import pytest
import softpneu
from softpneu.exceptions import (
    ArgumentError,
    InconsistentError,
    OutOfRangeError,
    ResourceError,
    UnknownArgumentChoiceError,
    UnknownFieldError,
)

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHORT = {"task.episode_s": 0.5}
# Fields both rigs read (the BHA's proportional valves have no deadzone).
GRID = {"pressure_sensor.noise_std_kpa": [0.5, 0.1], "controller.rate_hz": np.array([100.0, 200.0])}


def test_a_sweep_has_one_row_per_point_policy_and_env_each_the_evaluation_there(tmp_path):
    envs = ["ExtenSA-Reach-v1", "BHA-Reach-v2"]
    s = softpneu.sweep(["model-ff", "pid"], envs, grid=GRID, episodes=2, seed=4, scenario=SHORT, out=tmp_path)
    # 4 points (the first field slowest) × 2 envs × the one baseline that runs on each.
    assert len(s.rows) == 8
    assert [r.point for r in s.rows[:4:2]] == [
        {"pressure_sensor.noise_std_kpa": 0.5, "controller.rate_hz": 100.0},
        {"pressure_sensor.noise_std_kpa": 0.5, "controller.rate_hz": 200.0},
    ]
    assert [(r.result.policy, r.result.env_id) for r in s.rows[:2]] == [("model-ff", envs[0]), ("pid", envs[1])]
    point = {"pressure_sensor.noise_std_kpa": 0.1, "controller.rate_hz": 200.0}
    alone = softpneu.evaluate("model-ff", envs[0], episodes=2, seed=4, scenario={**SHORT, **point}, name="model-ff")
    assert s.result("model-ff", envs[0], **point) == alone
    # The grid changes the numbers (the loop reads a noisier sensor) but never the episodes.
    other = s.result("model-ff", envs[0], **{"pressure_sensor.noise_std_kpa": 0.5, "controller.rate_hz": 200.0})
    assert other != alone and other.conditions() == alone.conditions()
    rows = list(csv.DictReader(io.StringIO(s.csv)))
    assert len(rows) == 8 and rows[0]["pressure_sensor.noise_std_kpa"] == "0.5" and rows[0]["policy"] == "model-ff"
    assert float(rows[6]["return_mean"]) == alone.summary["return"]["mean"]
    assert "| `pressure_sensor.noise_std_kpa` | `controller.rate_hz` | policy |" in s.markdown
    assert (tmp_path / "sweep.md").read_text() == s.markdown and (tmp_path / "sweep.csv").read_text() == s.csv
    metrics = len(s.rows[0].result.metrics) + len(s.rows[1].result.metrics)
    assert len(s.figures) == metrics * len(GRID)
    assert any(f.endswith("sweep_BHA-Reach-v2_air_kg_vs_controller_rate_hz.png") for f in s.figures)
    assert all(pathlib.Path(f).read_bytes()[:4] == b"\x89PNG" for f in s.figures)
    assert pickle.loads(pickle.dumps(s)) == s


def test_bad_grids_are_the_scenarios_typed_errors_naming_the_field():
    run = lambda grid: softpneu.sweep(["model-ff"], "ExtenSA-Reach-v1", grid=grid, episodes=1, scenario=SHORT)  # noqa: E731
    with pytest.raises(UnknownFieldError) as info:
        run({"controller.deadzone_kpa": [1.0], "controller.nope": [1]})
    assert info.value.path == "controller.nope"
    with pytest.raises(OutOfRangeError) as info:
        run({"controller.deadzone_kpa": [1.0, -5.0]})
    assert info.value.path == "controller.deadzone_kpa" and info.value.value == -5
    for bad in ({}, {"controller.deadzone_kpa": []}, {"controller.deadzone_kpa": [1.0, 1.0]}, {"x": "abc"}, [1]):
        with pytest.raises(ArgumentError) as info:
            run(bad)
        assert info.value.argument == "grid"
    # A field one of the rigs does not read would give it equal rows.
    with pytest.raises(InconsistentError, match="would change nothing"):
        softpneu.sweep(
            ["model-ff", "pid"],
            ["ExtenSA-Reach-v1", "BHA-Reach-v2"],
            grid={"controller.deadzone_kpa": [1.0, 2.0]},
            episodes=1,
            scenario=SHORT,
        )
    with pytest.raises(UnknownArgumentChoiceError, match="backend"):
        softpneu.sweep(["model-ff"], "ExtenSA-Reach-v1", grid={"controller.deadzone_kpa": [1.0]}, backend="dask")
    # The Ray-only options are refused with the local backend rather than ignored.
    for kw in ({"chunk_episodes": 2}, {"ray_options": {"num_cpus": 2}}):
        with pytest.raises(ArgumentError) as info:
            softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=1, scenario=SHORT, **kw)
        assert info.value.argument == next(iter(kw))


def test_python_and_cli_give_the_same_sweep(tmp_path):
    exe = ROOT / "target" / "release" / "softpneu"
    if not exe.exists():
        pytest.skip("the release CLI is not built")
    s = softpneu.sweep(
        ["model-ff"], ["ExtenSA-Reach-v1"], grid={"controller.deadzone_kpa": [1.0, 2.5]}, episodes=2, scenario=SHORT
    )
    cmd = [str(exe), "sweep", "ExtenSA-Reach-v1", "--policy", "model-ff", "--grid", "controller.deadzone_kpa=1.0,2.5"]
    cmd += ["--episodes", "2", "--set", "task.episode_s=0.5", "--no-figures", "--out", str(tmp_path)]
    subprocess.run(cmd, check=True, capture_output=True)
    assert (tmp_path / "sweep.csv").read_text() == s.csv
    bad = subprocess.run(cmd[:6] + ["controller.nope=1"], capture_output=True, text=True)
    assert bad.returncode != 0 and "controller.nope" in bad.stderr


def test_backend_ray_without_ray_is_a_resource_error_saying_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(ResourceError, match="pip install 'ray"):
        softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=1, scenario=SHORT, backend="ray")


def test_the_docs_sweep_example_runs():
    docs = (ROOT / "docs" / "cluster.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", docs, flags=re.S) if "softpneu.sweep(" in b)
    exec(compile(block, "docs/cluster.md", "exec"), {})
