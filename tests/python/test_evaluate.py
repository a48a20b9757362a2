"""The evaluation harness: same episodes for every policy, bit-identical reruns, Python and Rust
agree, clear errors from bad policies, and the comparison tables, figures and examples."""

from __future__ import annotations

import importlib.util
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
import softpneu
from softpneu.baselines import PaperModel
from softpneu.exceptions import InconsistentError, PolicyError, UnknownChoiceError

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHORT = {"task.episode_s": 1.0}


def model_ff_in_python():
    """The paper's feed-forward written in Python, in physical units (kPa)."""
    model = PaperModel()

    def policy(obs):
        us, vs, length = (float(x) for x in obs[9:12])
        return np.clip(model.pressures(np.hypot(us, vs), np.arctan2(vs, us), length), -90.0, 200.0)

    policy.normalize_actions = False
    return policy


def records_bits(result):
    return [{k: (np.float64(v).tobytes() if isinstance(v, float) else v) for k, v in r.items()} for r in result.records]


def test_python_policy_gives_the_rust_baselines_numbers_bit_for_bit():
    rust = softpneu.evaluate("model-ff", "ExtenSA-Reach-v0", episodes=3, seed=5, num_envs=2, scenario=SHORT)
    py = softpneu.evaluate(model_ff_in_python(), "ExtenSA-Reach-v0", episodes=3, seed=5, num_envs=3, scenario=SHORT)
    assert records_bits(py) == records_bits(rust)
    assert py.summary == rust.summary


def test_reruns_and_num_envs_are_bit_identical_and_seeds_are_per_episode():
    def wobble(obs):  # deterministic, depends on the observation
        return np.tanh(np.resize(obs[:3].astype(np.float64) * 3.0, 6))

    runs = [
        softpneu.evaluate(wobble, "ExtenSA-Reach-v0", episodes=5, seed=11, num_envs=n, scenario=SHORT)
        for n in (2, 2, 5)
    ]
    assert records_bits(runs[0]) == records_bits(runs[1]) == records_bits(runs[2])
    assert [r["seed"] for r in runs[0].records] == [11, 12, 13, 14, 15]


def test_every_policy_meets_the_same_targets_and_payloads():
    scenario = {"task.episode_s": 32.0}  # the payload is hung at 15–30 s

    @softpneu.batched
    def hold_mid(obs):
        return np.zeros((obs.shape[0], 7))

    results = [
        softpneu.evaluate(p, "ExtenSA-Estimate-v0", episodes=3, seed=2, num_envs=2, scenario=scenario)
        for p in ("model-ff", "ff+delta-e", hold_mid)
    ]
    conditions = [r.conditions() for r in results]
    assert conditions[0] == conditions[1] == conditions[2]
    payloads = [c["payload_events"] for c in conditions[0]]
    assert all(len(p) == 1 and p[0][1] > 0.0 for p in payloads), payloads
    assert len({tuple(p[0]) for p in payloads}) == 3, "each episode its own payload"
    reach = [
        softpneu.evaluate(p, "BHA-Reach-v0", episodes=3, seed=2, num_envs=3, scenario=SHORT).conditions()
        for p in ("pid", lambda obs: np.zeros(9))
    ]
    assert reach[0] == reach[1]
    assert len(reach[0][0]["target"]) == 9


class FakeAgent:
    """Stands in for a Stable-Baselines3 agent: batched predict(obs, deterministic) -> (action, state)."""

    def __init__(self):
        self.calls = 0

    def predict(self, obs, deterministic=False):
        assert deterministic and obs.ndim == 2
        self.calls += 1
        return np.zeros((obs.shape[0], 6), dtype=np.float32), None


def test_an_agent_with_predict_is_called_batched():
    agent = FakeAgent()
    r = softpneu.evaluate(agent, "ExtenSA-Reach-v0", episodes=3, num_envs=2, scenario=SHORT)
    assert agent.calls == 2 * 100, "one call per step and wave, not per env"
    assert r.policy == "FakeAgent" and len(r.records) == 3


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda: lambda obs: np.zeros(5), "shape (5,), expected (6,)"),
        (lambda: lambda obs: np.full(6, np.nan), "is not finite"),
        (lambda: lambda obs: np.full(6, 2.0), "outside -1.0..=1.0"),
        (lambda: lambda obs: "up", "not an array of numbers"),
        (lambda: lambda obs: 1 / 0, "raised ZeroDivisionError"),
        (lambda: softpneu.batched(lambda obs: np.zeros((1, 6))), "expected (2, 6)"),
    ],
)
def test_bad_actions_raise_a_policy_error_naming_policy_env_episode_and_step(make, needle):
    with pytest.raises(PolicyError) as info:
        softpneu.evaluate(make(), "ExtenSA-Reach-v0", episodes=2, num_envs=2, name="broken", scenario=SHORT)
    msg = str(info.value)
    assert needle in msg and "'broken'" in msg and "ExtenSA-Reach-v0" in msg and "step 0" in msg, msg
    assert info.value.policy == "broken" and info.value.step == 0 and info.value.episode == 0


def test_a_nan_late_in_one_episode_names_that_episode_and_step():
    class LateNaN:
        batched = True

        def reset(self, obs):
            self.k = 0

        def __call__(self, obs):
            a = np.zeros((obs.shape[0], 9))
            if self.k == 37:
                a[1, 4] = np.nan
            self.k += 1
            return a

    with pytest.raises(PolicyError) as info:
        softpneu.evaluate(LateNaN(), "BHA-Reach-v0", episodes=4, seed=100, num_envs=2, scenario=SHORT)
    e = info.value
    assert (e.episode, e.seed, e.step) == (1, 101, 37), str(e)
    assert "episode 1 (seed 101), step 37" in str(e) and "action[4]" in str(e)


def test_compare_tables_figures_and_skipped_baselines(tmp_path):
    def zeros(obs):
        return np.zeros(6)

    c = softpneu.compare(
        {"zeros": {"ExtenSA-Reach-v0": zeros}, "model-ff": "model-ff", "pid": "pid"},
        ["ExtenSA-Reach-v0", "BHA-Reach-v0"],
        episodes=2,
        num_envs=2,
        scenario=SHORT,
        out=tmp_path,
    )
    pairs = [(r.policy, r.env_id) for r in c.results]
    assert pairs == [("zeros", "ExtenSA-Reach-v0"), ("model-ff", "ExtenSA-Reach-v0"), ("pid", "BHA-Reach-v0")]
    assert "| zeros | 2 |" in c.markdown and "### BHA-Reach-v0" in c.markdown
    rows = c.csv.strip().splitlines()
    assert len(rows) == 4 and rows[3].startswith("BHA-Reach-v0,pid,2,")
    assert (tmp_path / "compare.md").read_text() == c.markdown
    assert (tmp_path / "compare.csv").read_text() == c.csv
    assert any(f.endswith("BHA-Reach-v0_rmse_chamber_length_mm.png") for f in c.figures)
    assert all(pathlib.Path(f).read_bytes()[:4] == b"\x89PNG" for f in c.figures)
    assert c.result("pid", "BHA-Reach-v0").summary["converged"]["n"] == 2
    with pytest.raises(UnknownChoiceError, match="my-agent"):
        softpneu.compare(["my-agent"], "ExtenSA-Reach-v0", episodes=1, scenario=SHORT)
    with pytest.raises(InconsistentError, match="pid"):
        softpneu.compare(["pid"], "ExtenSA-Reach-v0", episodes=1, scenario=SHORT)


def test_python_and_cli_give_the_same_table(tmp_path):
    exe = ROOT / "target" / "release" / "softpneu"
    if not exe.exists():
        pytest.skip("the release CLI is not built")
    c = softpneu.compare(["model-ff"], ["ExtenSA-Reach-v0"], episodes=2, seed=3, scenario=SHORT)
    cmd = [str(exe), "compare", "ExtenSA-Reach-v0", "--policy", "model-ff", "--episodes", "2", "--seed", "3"]
    cmd += ["--set", "task.episode_s=1.0", "--no-figures", "--out", str(tmp_path)]
    subprocess.run(cmd, check=True, capture_output=True)
    assert (tmp_path / "compare.csv").read_text() == c.csv


def test_the_example_comparison_runs_and_the_docs_show_it(tmp_path):
    path = ROOT / "examples" / "compare_pid.py"
    spec = importlib.util.spec_from_file_location("compare_pid", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    c = module.main(episodes=4, out=str(tmp_path))
    assert {r.policy for r in c.results} == {"my-pid", "model-ff", "pid", "ff+pid-lm", "ff+pid-celm"}
    mine, ff = c.result("my-pid", "ExtenSA-Reach-v0"), c.result("model-ff", "ExtenSA-Reach-v0")
    assert mine.summary["ss_error_length_mm"]["mean"] < ff.summary["ss_error_length_mm"]["mean"]
    assert c.result("my-pid", "BHA-Reach-v0").conditions() == c.result("pid", "BHA-Reach-v0").conditions()
    docs = (ROOT / "docs" / "compare.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", docs, flags=re.S)
    assert path.read_text() in blocks, "docs/compare.md shows examples/compare_pid.py as it is"


def test_the_sb3_example_runs_where_sb3_is_installed(tmp_path):
    pytest.importorskip("stable_baselines3")
    path = ROOT / "examples" / "compare_sb3.py"
    subprocess.run([sys.executable, str(path), "--quick", "--out", str(tmp_path)], check=True, timeout=600)
    assert (tmp_path / "compare.csv").exists()


def test_docs_define_every_metric_and_baseline():
    from softpneu._softpneu import NativeEvaluation, env_scenario

    docs = (ROOT / "docs" / "compare.md").read_text()
    for env_id in softpneu.ENVS:
        ev = NativeEvaluation(env_scenario(env_id), [], 1, 0, 1)
        for name, *_ in ev.metrics():
            assert f"`{name}`" in docs, f"{env_id}: metric {name} is not documented"
    for name in softpneu.evaluation.BASELINES:
        assert f"| `{name}` |" in docs, f"baseline {name} is not documented"
