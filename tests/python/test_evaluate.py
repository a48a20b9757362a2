"""The evaluation harness: same episodes for every policy, bit-identical reruns, Python and Rust
agree, clear errors from bad policies, and the comparison tables, figures and examples."""

from __future__ import annotations

import csv
import importlib.util
import io
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
import softpneu
from softpneu.baselines import PaperModel
from softpneu.exceptions import (
    ArgumentOutOfRangeError,
    InconsistentError,
    InvalidArgumentError,
    OutputError,
    PolicyError,
    UnknownArgumentChoiceError,
)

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
    rust = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=3, seed=5, num_envs=2, scenario=SHORT)
    py = softpneu.evaluate(model_ff_in_python(), "ExtenSA-Reach-v1", episodes=3, seed=5, num_envs=3, scenario=SHORT)
    assert records_bits(py) == records_bits(rust)
    assert py.summary == rust.summary


def test_reruns_and_num_envs_are_bit_identical_and_seeds_are_per_episode():
    def wobble(obs):  # deterministic, depends on the observation
        return np.tanh(np.resize(obs[:3].astype(np.float64) * 3.0, 6))

    runs = [
        softpneu.evaluate(wobble, "ExtenSA-Reach-v1", episodes=5, seed=11, num_envs=n, scenario=SHORT)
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
        softpneu.evaluate(p, "ExtenSA-Estimate-v1", episodes=3, seed=2, num_envs=2, scenario=scenario)
        for p in ("model-ff", "ff+delta-e", hold_mid)
    ]
    conditions = [r.conditions() for r in results]
    assert conditions[0] == conditions[1] == conditions[2]
    payloads = [c["payload_events"] for c in conditions[0]]
    assert all(len(p) == 1 and p[0][1] > 0.0 for p in payloads), payloads
    assert len({tuple(p[0]) for p in payloads}) == 3, "each episode its own payload"
    reach = [
        softpneu.evaluate(p, "BHA-Reach-v2", episodes=3, seed=2, num_envs=3, scenario=SHORT).conditions()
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
    r = softpneu.evaluate(agent, "ExtenSA-Reach-v1", episodes=3, num_envs=2, scenario=SHORT)
    assert agent.calls == 2 * 100, "one call per step and wave, not per env"
    assert r.policy == "FakeAgent" and len(r.records) == 3


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda: lambda obs: np.zeros(5), "shape (5,), expected (6,)"),
        (lambda: lambda obs: np.full(6, np.nan), "is not finite"),
        (lambda: lambda obs: np.full(6, 2.0), "outside -1..=1 (normalised)"),
        (lambda: lambda obs: "up", "not an array of real numbers"),
        (lambda: lambda obs: np.zeros(6, complex), "complex dtype complex128"),
        (lambda: lambda obs: 1 / 0, "raised ZeroDivisionError"),
        (lambda: softpneu.batched(lambda obs: np.zeros((1, 6))), "expected (2, 6)"),
    ],
)
def test_bad_actions_raise_a_policy_error_naming_policy_env_episode_and_step(make, needle):
    with pytest.raises(PolicyError) as info:
        softpneu.evaluate(make(), "ExtenSA-Reach-v1", episodes=2, num_envs=2, name="broken", scenario=SHORT)
    msg = str(info.value)
    assert needle in msg and "'broken'" in msg and "ExtenSA-Reach-v1" in msg and "step 0" in msg, msg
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
        softpneu.evaluate(LateNaN(), "BHA-Reach-v2", episodes=4, seed=100, num_envs=2, scenario=SHORT)
    e = info.value
    assert (e.episode, e.seed, e.step) == (1, 101, 37), str(e)
    assert "episode 1 (seed 101), step 37" in str(e) and "action[4]" in str(e)


def test_a_policy_that_is_no_policy_is_refused_before_any_scenario_is_read(tmp_path):
    missing = str(tmp_path / "missing.toml")
    for policies in ({"bad": 3}, {"bad": {missing: 3}}):
        with pytest.raises(PolicyError, match="'bad': not a callable.*got int"):
            softpneu.compare(policies, missing)
    with pytest.raises(PolicyError, match="'bad': not a callable.*got int"):
        softpneu.evaluate(3, missing, name="bad")


def test_compare_tables_figures_and_skipped_baselines(tmp_path):
    def zeros(obs):
        return np.zeros(6)

    c = softpneu.compare(
        {"zeros": {"ExtenSA-Reach-v1": zeros}, "model-ff": "model-ff", "pid": "pid"},
        ["ExtenSA-Reach-v1", "BHA-Reach-v2"],
        episodes=2,
        num_envs=2,
        scenario=SHORT,
        out=tmp_path,
    )
    pairs = [(r.policy, r.env_id) for r in c.results]
    assert pairs == [("zeros", "ExtenSA-Reach-v1"), ("model-ff", "ExtenSA-Reach-v1"), ("pid", "BHA-Reach-v2")]
    assert "| zeros | 2 |" in c.markdown and "### BHA-Reach-v2" in c.markdown
    rows = c.csv.strip().splitlines()
    assert len(rows) == 4 and rows[3].startswith("BHA-Reach-v2,pid,2,")
    assert (tmp_path / "compare.md").read_text() == c.markdown
    assert (tmp_path / "compare.csv").read_text() == c.csv
    assert any(f.endswith("BHA-Reach-v2_rmse_chamber_length_mm.png") for f in c.figures)
    assert all(pathlib.Path(f).read_bytes()[:4] == b"\x89PNG" for f in c.figures)
    assert c.result("pid", "BHA-Reach-v2").summary["converged"]["n"] == 2
    with pytest.raises(UnknownArgumentChoiceError, match="my-agent"):
        softpneu.compare(["my-agent"], "ExtenSA-Reach-v1", episodes=1, scenario=SHORT)
    with pytest.raises(InvalidArgumentError, match="pid"):
        softpneu.compare(["pid"], "ExtenSA-Reach-v1", episodes=1, scenario=SHORT)


def test_python_and_cli_give_the_same_table(tmp_path):
    exe = ROOT / "target" / "release" / "softpneu"
    if not exe.exists():
        pytest.skip("the release CLI is not built")
    c = softpneu.compare(["model-ff"], ["ExtenSA-Reach-v1"], episodes=2, seed=3, scenario=SHORT)
    cmd = [str(exe), "compare", "ExtenSA-Reach-v1", "--policy", "model-ff", "--episodes", "2", "--seed", "3"]
    cmd += ["--set", "task.episode_s=1.0", "--no-figures", "--out", str(tmp_path)]
    subprocess.run(cmd, check=True, capture_output=True)
    assert (tmp_path / "compare.csv").read_text() == c.csv


def test_the_example_comparison_runs_and_the_docs_show_it(tmp_path):
    path = ROOT / "examples" / "compare_pid.py"
    spec = importlib.util.spec_from_file_location("compare_pid", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    c = module.main(out=str(tmp_path))  # the defaults, as the docs ran it
    assert {r.policy for r in c.results} == {"my-pid", "model-ff", "pid", "ff+pid-lm", "ff+pid-celm"}
    mine, ff = c.result("my-pid", "ExtenSA-Reach-v1"), c.result("model-ff", "ExtenSA-Reach-v1")
    assert mine.summary["ss_error_length_mm"]["mean"] < ff.summary["ss_error_length_mm"]["mean"]
    assert c.result("my-pid", "BHA-Reach-v2").conditions() == c.result("pid", "BHA-Reach-v2").conditions()
    docs = (ROOT / "docs" / "compare.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", docs, flags=re.S)
    assert path.read_text() in blocks, "docs/compare.md shows examples/compare_pid.py as it is"
    # The table in the docs is what the example prints (it went stale after a calibration).
    shown = re.search(r"<!-- compare_pid output -->\n(.*?)<!-- end compare_pid output -->", docs, flags=re.S)
    assert shown, "docs/compare.md marks the example's output"
    assert shown.group(1).strip() == c.markdown.strip(), (
        "docs/compare.md's example table is stale: paste the output of `python examples/compare_pid.py` "
        "between its markers (and check the prose after it)"
    )


def test_the_sb3_example_runs_where_sb3_is_installed(tmp_path):
    pytest.importorskip("stable_baselines3")
    path = ROOT / "examples" / "compare_sb3.py"
    subprocess.run([sys.executable, str(path), "--quick", "--out", str(tmp_path)], check=True, timeout=600)
    assert (tmp_path / "compare.csv").exists()


def test_docs_define_every_metric_and_baseline():
    from softpneu._softpneu import NativeEvaluation, env_specs

    docs = (ROOT / "docs" / "compare.md").read_text()
    for spec in env_specs():
        env_id = spec["id"]
        ev = NativeEvaluation(spec["scenario"], [], 1, 0, 1)
        for name, *_ in ev.metrics():
            assert f"`{name}`" in docs, f"{env_id}: metric {name} is not documented"
    for name in softpneu.evaluation.BASELINES:
        assert f"| `{name}` |" in docs, f"baseline {name} is not documented"


class StatefulPI:
    """A per-env PI that keeps its integral in an attribute: what a user writes first."""

    normalize_actions = False

    def __init__(self):
        self.integral = np.zeros(9)
        self.resets = 0

    def reset(self, obs):
        assert obs.shape == (27,)
        self.integral = np.zeros(9)
        self.resets += 1

    def __call__(self, obs):
        e = obs[18:27] - obs[0:9]
        self.integral = np.clip(self.integral + e * 0.01, -0.3, 0.3)
        return np.clip((8000 * e + 4000 * self.integral) / 10, 0, np.repeat([80.0, 100.0, 120.0], 3))


def test_a_stateful_per_env_policy_gives_the_same_numbers_at_any_num_envs():
    """One object used to serve every env of a wave (and be reset n times in a row), so its
    integral mixed the envs and the numbers changed with num_envs; each episode now gets its own copy."""
    policy = StatefulPI()
    runs = [
        softpneu.evaluate(policy, "BHA-Reach-v2", episodes=4, seed=0, num_envs=n, scenario=SHORT) for n in (1, 4, 3)
    ]
    assert records_bits(runs[0]) == records_bits(runs[1]) == records_bits(runs[2])
    assert policy.resets == 0 and not policy.integral.any(), "the object passed in is copied, never called"


def test_a_scenario_file_of_another_robot_under_an_env_id_is_an_error():
    toml = str(ROOT / "scenarios" / "extensa_reach.toml")
    with pytest.raises(InconsistentError, match="BHA-Reach-v2 is robot bha, task reach") as info:
        softpneu.compare(["model-ff"], ["ExtenSA-Reach-v1", "BHA-Reach-v2"], episodes=1, scenario=toml)
    assert info.value.fields == ["scenario.robot", "task.kind"]
    with pytest.raises(InconsistentError):
        softpneu.evaluate("pid", "BHA-Reach-v2", episodes=1, scenario=toml)
    r = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=1, scenario=toml)
    assert len(r.records[0]["target"]) == 3


def test_push_power_is_in_the_info_of_both_envs_and_the_work_ignores_the_reward_weight():
    import gymnasium as gym

    env = gym.make("softpneu/BHA-Compliant-v1")
    env.reset(seed=0)
    assert env.step(np.zeros(9))[4]["push_power_w"] == 0.0
    envs = gym.make_vec("softpneu/BHA-Compliant-v1", num_envs=2)
    envs.reset(seed=0)
    assert envs.step(np.zeros((2, 9)))[4]["push_power_w"].shape == (2,)
    work = [
        softpneu.evaluate(
            "compliant-celm",
            "BHA-Compliant-v1",
            episodes=1,
            scenario={"task.episode_s": 20.0, "task.interaction_weight_per_w": w},
        ).records[0]["interaction_work_j"]
        for w in (1.0, 0.0)
    ]
    assert np.isfinite(work[0]) and work[0] > 0 and work[1] == work[0], work


@pytest.mark.parametrize(
    "kwargs, cls, needle",
    [
        ({"episodes": 10**12}, ArgumentOutOfRangeError, "`episodes` = 1000000000000 outside 1..=1000000"),
        ({"episodes": 2.9}, InvalidArgumentError, "`episodes`: float 2.9"),
        ({"episodes": -1}, ArgumentOutOfRangeError, "`episodes` = -1"),
        ({"episodes": True}, InvalidArgumentError, "`episodes`: bool"),
        ({"num_envs": 10**12}, ArgumentOutOfRangeError, "`num_envs`"),
        ({"seed": -1}, ArgumentOutOfRangeError, "`seed` = -1"),
        ({"seed": 1.7}, InvalidArgumentError, "`seed`: float"),
        ({"seed": 2**64 - 1}, ArgumentOutOfRangeError, "`seed`"),  # seed + 1, the second episode, would wrap
        ({"tube_angle_deg": -1.0}, ArgumentOutOfRangeError, "`tube_angle_deg` = -1"),
        ({"tube_length_mm": float("inf")}, ArgumentOutOfRangeError, "`tube_length_mm` = inf"),
        ({"steady_fraction": 0.0}, ArgumentOutOfRangeError, "`steady_fraction` = 0"),
        ({"steady_fraction": float("nan")}, ArgumentOutOfRangeError, "`steady_fraction` = NaN"),
        ({"estimate_settle_s": -5.0}, ArgumentOutOfRangeError, "`estimate_settle_s` = -5"),
        ({"tube_angle_deg": "2"}, InvalidArgumentError, "`tube_angle_deg`: str"),
    ],
)
def test_out_of_range_and_mistyped_arguments_are_argument_errors_naming_the_argument(kwargs, cls, needle):
    """Python's checks (the integers) and Rust's (the metric settings) raise the same classes
    with the same fields, and no scenario error with a made-up file."""
    args = {"episodes": 2, **kwargs}
    with pytest.raises(cls) as info:
        softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", scenario=SHORT, **args)
    assert needle in str(info.value), str(info.value)
    assert info.value.function == "evaluate" and info.value.argument == next(iter(kwargs))
    assert not hasattr(info.value, "file")


def test_omitted_settings_take_the_rust_defaults():
    explicit = {name: default for name, (default, *_) in softpneu.evaluation.SETTINGS.items()}
    assert explicit == {"tube_angle_deg": 2.0, "tube_length_mm": 5.0, "steady_fraction": 0.2, "estimate_settle_s": 5.0}
    a = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=2, scenario=SHORT)
    b = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=2, scenario=SHORT, **explicit)
    assert records_bits(a) == records_bits(b)
    assert "default 2 deg, 0.001–180 deg" in softpneu.evaluate.__doc__


def test_names_with_commas_and_pipes_keep_the_table_columns():
    c = softpneu.compare({"pid, tuned": "model-ff", "a|b": "model-ff"}, "ExtenSA-Reach-v1", episodes=1, scenario=SHORT)
    rows = list(csv.reader(io.StringIO(c.csv)))
    assert [r[1] for r in rows[1:]] == ["pid, tuned", "a|b"]
    assert all(len(r) == len(rows[0]) for r in rows)
    assert [r[1] for r in csv.reader(io.StringIO(c.episodes_csv))][1] == "pid, tuned"
    lines = c.markdown.splitlines()
    header = next(x for x in lines if x.startswith("| policy"))
    row = next(x for x in lines if x.startswith("| a"))
    assert len(re.split(r"(?<!\\)\|", row)) == len(re.split(r"(?<!\\)\|", header)), row


def test_env_ids_and_per_env_keys_are_checked():
    for scenario in (None, SHORT):
        with pytest.raises(UnknownArgumentChoiceError, match="ExtenSA-Reach-v1") as info:
            softpneu.evaluate("model-ff", "ExtenSA-Foo-v0", episodes=1, scenario=scenario)
        assert info.value.argument == "env_id" and info.value.value == "ExtenSA-Foo-v0"
    # A built-in scenario name is an env too, with overrides (as the docs and the CLI say).
    assert softpneu.evaluate("model-ff", "extensa_reach", episodes=1, scenario=SHORT).records[0]["seed"] == 0
    zeros = lambda obs: np.zeros(6)  # noqa: E731
    with pytest.raises(UnknownArgumentChoiceError, match="BHA-Rech-v0"):
        softpneu.compare(
            {"mine": {"ExtenSA-Reach-v1": zeros, "BHA-Rech-v0": zeros}},
            ["ExtenSA-Reach-v1", "BHA-Reach-v2"],
            episodes=1,
            scenario=SHORT,
        )
    with pytest.raises(InvalidArgumentError, match="more than once"):
        softpneu.compare(["model-ff"], ["ExtenSA-Reach-v1", "softpneu/ExtenSA-Reach-v1"], episodes=1, scenario=SHORT)
    with pytest.raises(InvalidArgumentError, match="no policies"):
        softpneu.compare({}, ["ExtenSA-Reach-v1"], episodes=1, scenario=SHORT)
    with pytest.raises(InvalidArgumentError, match="no env ids"):
        softpneu.compare(["model-ff"], [], episodes=1, scenario=SHORT)
    with pytest.raises(TypeError):
        softpneu.compare(["model-ff"], "ExtenSA-Reach-v1", episodes=1, scenario=SHORT, tube_angel_deg=3.0)


class RecurrentAgent:
    """SB3's recurrent predict(obs, state, episode_start, deterministic) -> (action, state)."""

    def __init__(self):
        self.seen = []

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        assert deterministic
        self.seen.append((state, episode_start.copy()))
        return np.zeros((obs.shape[0], 6)), (0 if state is None else state + 1)


def test_a_recurrent_agent_gets_its_state_and_episode_starts_back():
    agent = RecurrentAgent()
    softpneu.evaluate(agent, "ExtenSA-Reach-v1", episodes=3, num_envs=2, scenario=SHORT)
    steps = 100
    assert len(agent.seen) == 2 * steps
    first, second = agent.seen[0], agent.seen[1]
    assert first[0] is None and first[1].tolist() == [True, True]
    assert second[0] == 0 and second[1].tolist() == [False, False]
    assert agent.seen[steps][0] is None and agent.seen[steps][1].tolist() == [True], "a new wave starts afresh"


def test_a_predict_that_raises_type_error_is_called_once():
    class Broken:
        calls = 0

        def predict(self, obs, deterministic=False):
            Broken.calls += 1
            raise TypeError("inside the agent")

    with pytest.raises(PolicyError, match="inside the agent"):
        softpneu.evaluate(Broken(), "ExtenSA-Reach-v1", episodes=1, scenario=SHORT)
    assert Broken.calls == 1


def test_summaries_give_a_wilson_interval_and_the_censored_count():
    r = softpneu.evaluate("model-ff", "ExtenSA-Reach-v1", episodes=3, scenario=SHORT)
    conv, time = r.summary["converged"], r.summary["convergence_time_s"]
    assert conv["mean"] == 0.0 and conv["ci95_low"] == 0.0 and 0.5 < conv["ci95_high"] < 0.6, conv
    assert time["censored"] == 3 and "censored" not in r.summary["rmse_alpha_deg"]
    bha = softpneu.evaluate("pid", "BHA-Reach-v2", episodes=1, scenario=SHORT)
    assert "valve_switches" not in bha.summary, "the BHA's proportional valves do not switch"


def test_outputs_that_cannot_be_written_raise_output_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    c = softpneu.compare(["model-ff"], "ExtenSA-Reach-v1", episodes=1, scenario=SHORT)
    with pytest.raises(OutputError) as info:
        c.write(blocker)
    assert str(blocker) in str(info.value)
    from softpneu._softpneu import comparison_figures

    with pytest.raises(OutputError):
        comparison_figures([r.native for r in c.results], str(blocker / "sub"))
