"""examples/train.py at a tiny budget: both algorithms train on both Reach tasks, log return against
env steps and wall time with env-steps/s and the simulator's share, evaluate the agent through
NormalizedAgent, save it with its VecNormalize statistics, and draw the learning curves."""

from __future__ import annotations

import csv
import importlib.util
import json
import pathlib

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

ROOT = pathlib.Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("train", ROOT / "examples" / "train.py")
train = importlib.util.module_from_spec(spec)
spec.loader.exec_module(train)


@pytest.mark.parametrize("algo", ["ppo", "td3", "sac"])
@pytest.mark.parametrize("env_id", ["ExtenSA-Reach-v1", "BHA-Reach-v2"])
def test_a_tiny_training_run_logs_saves_and_evaluates(tmp_path, algo, env_id):
    steps = 4_096 if algo == "ppo" else 1_200
    s = train.train(
        algo,
        env_id,
        steps,
        seed=0,
        out=str(tmp_path),
        log_every=512,
        eval_episodes=2,
        hyper=None if algo == "ppo" else {"learning_starts": 256},
    )
    name = f"{env_id}_{algo}_s0"
    assert s["name"] == name and s["steps"] >= steps
    assert 0 < s["sim_share"] < 1 and s["steps_per_s"] > 0
    assert np.isfinite(s["eval_return_mean"]) and s["eval_return_mean"] < 0
    for suffix in (".csv", ".json", ".zip", "_vecnormalize.pkl"):
        assert (tmp_path / f"{name}{suffix}").exists(), suffix
    rows = list(csv.DictReader(open(tmp_path / f"{name}.csv")))
    assert list(rows[0]) == ["env_steps", "wall_s", "ep_return", "episodes", "steps_per_s", "sim_share"]
    x = [float(r["env_steps"]) for r in rows]
    t = [float(r["wall_s"]) for r in rows]
    assert x == sorted(x) and t == sorted(t) and len(rows) >= 3
    assert json.loads((tmp_path / f"{name}.json").read_text())["eval_episodes"] == 2


def test_the_curves_are_drawn_per_task_over_seeds(tmp_path):
    for seed in (0, 1):
        train.train("ppo", "ExtenSA-Reach-v1", 2_048, seed=seed, out=str(tmp_path), log_every=512, eval_episodes=1)
    # Episodes of 800 steps end within 2 048 steps of 8 envs only at the end: the curve has points.
    paths = train.plot(str(tmp_path))
    assert sorted(pathlib.Path(p).name for p in paths) == [
        "ExtenSA-Reach-v1_env_steps.png",
        "ExtenSA-Reach-v1_wall_s.png",
    ]
    assert all(pathlib.Path(p).stat().st_size > 5_000 for p in paths)

    # The saved agents against the baselines, on the same episodes.
    [(scenario, c)] = train.compare_trained(str(tmp_path), episodes=2)
    assert scenario == {}
    assert {r.policy for r in c.results} == {"ppo-s0", "ppo-s1", "random", "zeros", "model-ff"}
    conditions = [r.conditions() for r in c.results]
    assert all(x == conditions[0] for x in conditions)
    assert (tmp_path / "compare" / "compare.md").exists()
    # The observation scales VecNormalize measured: one row per observation, kPa far above rad.
    table = train.observation_scales(str(tmp_path))
    rows = [line for line in table.splitlines() if line.startswith("| ") and line.split("|")[1].strip().isdigit()]
    assert len(rows) == 12 and "(2 runs)" in table
    std = {r.split("`")[1]: float(r.split("|")[5]) for r in rows}
    assert std["pressure_0"] > 100 * std["imu_u"]
    # Through the env's fixed normalisation the scales are of one order.
    unit = {r.split("`")[1]: float(r.split("|")[7]) for r in rows}
    assert 0.1 < unit["pressure_0"] / unit["imu_u"] < 10


def test_runs_with_scenario_overrides_are_plotted_and_compared_on_their_own(tmp_path):
    scenario = {"sim.control_period_s": 0.1, "task.episode_s": 2.0}
    train.train("ppo", "BHA-Reach-v2", 512, seed=0, out=str(tmp_path), log_every=256, eval_episodes=1)
    s = train.train(
        "ppo",
        "BHA-Reach-v2",
        512,
        seed=0,
        out=str(tmp_path),
        log_every=256,
        eval_episodes=1,
        scenario=scenario,
        tag="_p100",
    )
    assert s["name"] == "BHA-Reach-v2_ppo_p100_s0" and s["scenario"] == scenario
    names = sorted(pathlib.Path(p).name for p in train.plot(str(tmp_path)))
    assert names == [
        "BHA-Reach-v2_control_period_s=0.1_episode_s=2.0_env_steps.png",
        "BHA-Reach-v2_control_period_s=0.1_episode_s=2.0_wall_s.png",
        "BHA-Reach-v2_env_steps.png",
        "BHA-Reach-v2_wall_s.png",
    ]
    groups = dict((json.dumps(sc, sort_keys=True), c) for sc, c in train.compare_trained(str(tmp_path), episodes=1))
    assert set(groups) == {"{}", json.dumps(scenario, sort_keys=True)}
    short = groups[json.dumps(scenario, sort_keys=True)]
    assert "ppo_p100-s0" in {r.policy for r in short.results} and "ppo-s0" not in {r.policy for r in short.results}


def test_reward_scales_cover_every_task():
    table = train.reward_scales(episodes=1)
    rows = [line.split("|") for line in table.splitlines()[2:]]
    assert sorted(r[1].strip() for r in rows) == sorted(i.split("/")[1] for i in train.softpneu_ids())
    reach = next(r for r in rows if r[1].strip() == "ExtenSA-Reach-v1")
    zeros, ff = float(reach[4].split("±")[0]), float(reach[5].split("`model-ff`")[1].split("±")[0])
    assert ff > zeros, "the paper's feed-forward beats doing nothing"


def test_the_command_line_runs_and_refuses_unknown_algorithms(tmp_path):
    train.main(
        [
            "--algo",
            "ppo",
            "--env",
            "ExtenSA-Reach-v1",
            "--steps",
            "2048",
            "--seeds",
            "3",
            "--out",
            str(tmp_path),
            "--log-every",
            "1024",
            "--eval-episodes",
            "1",
        ]
    )
    assert (tmp_path / "ExtenSA-Reach-v1_ppo_s3.json").exists()
    train.main(
        ["--env", "BHA-Reach-100ms-v0", "--steps", "512", "--seeds", "1", "--out", str(tmp_path), "--log-every", "256"]
        + ["--eval-episodes", "1", "--scenario", "task.episode_s=2.0", "--scenario", "task.observation=normalized"]
        + ["--tag", "_short"]
    )
    meta = json.loads((tmp_path / "BHA-Reach-100ms-v0_ppo_short_s1.json").read_text())
    assert meta["scenario"] == {"task.episode_s": 2.0, "task.observation": "normalized"}
    with pytest.raises(SystemExit):
        train.main(["--algo", "dqn"])
