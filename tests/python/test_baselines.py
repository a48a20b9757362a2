"""softpneu.baselines from Python: the ExtenSA model and estimators on a live env, the BHA models."""

import gymnasium as gym
import numpy as np
import pytest
from softpneu import baselines


def test_feed_forward_holds_the_papers_posture_and_estimators_see_a_load():
    env = gym.make(
        "softpneu/ExtenSA-Hold-v1",
        normalize_actions=False,
        scenario={"payload.events": [{"t_s": 20.0, "mass_kg": 0.92}]},
    )
    env.reset(seed=0)
    sp = baselines.feed_forward(np.deg2rad(57), 0.0, 0.35, env)
    model = baselines.PaperModel()
    est = baselines.LoadEstimator(model, window=1)
    for k in range(3500):
        _, _, _, _, info = env.step(sp)
        est.push(np.deg2rad(info["alpha_deg"]), info["length_m"], info["pressure_kpa"].tolist())
        if k == 1900:
            est.mark_free()
    e = est.estimates()
    assert 50 < info["alpha_deg"] < 62 and info["payload_kg"] == 0.92
    assert 0 < e["delta_a_kg"] < e["delta_e_kg"] < 1.5, e


def test_paper_model_round_trip_and_eq16():
    m = baselines.PaperModel()
    p = m.pressures(1.0, 0.3, 0.35)
    a, b, length = m.configuration(p.tolist())
    assert (a, b, length) == pytest.approx((1.0, 0.3, 0.35))
    k = 2 * 16.6e-4 * 0.07 * (6 * 660 * 0.07 / (2 * 16.6e-4))
    alpha_l = k / (k + 0.5 * 9.80665 * 0.35)
    assert m.state_change_mass(1.0, alpha_l, 0.35) == pytest.approx(0.5)


def test_bha_models_and_metrics():
    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.17, 0.32, (200, 3))
    pressures = 800 * ((lengths - 0.17) / 0.15) ** 1.8
    trials = [k % 5 for k in range(200)]
    lm = baselines.cross_validate("linear", lengths, pressures, trials)
    celm = baselines.cross_validate("celm", lengths, pressures, trials)
    assert celm[2] < lm[2]
    model = baselines.InverseEquilibriumModel.fit("celm", lengths, pressures)
    assert model.predict(lengths[:4]).shape == (4, 3)
    assert baselines.convergence_time([0.0, 1.0, 2.0], [[0.0], [0.9], [1.0]], [1.0], 0.2) == 1.0
    assert baselines.threshold_from_resting_errors([40.0, 50.0]) == pytest.approx(55.0)
    with pytest.raises(Exception, match="kind"):
        baselines.InverseEquilibriumModel.fit("spline", lengths, pressures)


def _collect(env, levels=3, hold_steps=600, trials=2):
    """A small version of the paper's protocol: every segment through a grid of pressures at once."""
    space = env.unwrapped.physical_action_space
    grid = [(a, b, c) for a in range(levels) for b in range(levels) for c in range(levels)]
    data = {s: ([], [], []) for s in range(3)}
    env.reset(seed=0)
    for trial in range(trials):
        for a, b, c in grid if trial % 2 == 0 else grid[::-1]:
            frac = np.tile(np.array([a, b, c]) / (levels - 1), 3)
            sp = space.low + frac * (space.high - space.low)
            for _ in range(hold_steps):
                obs, *_ = env.step(sp)
            for s in range(3):
                data[s][0].append(obs[3 * s : 3 * s + 3])
                data[s][1].append(sp[3 * s : 3 * s + 3] * 10.0)
                data[s][2].append(trial)
    return data, space


def test_bha_length_and_compliant_controllers():
    env = gym.make("softpneu/BHA-Reach-v2", normalize_actions=False, scenario={"task.episode_s": 1000.0})
    data, space = _collect(env)
    models = [
        baselines.InverseEquilibriumModel.fit(
            "celm", np.array(data[s][0], dtype=float), np.array(data[s][1]), p_max_mbar=float(space.high[3 * s]) * 10
        )
        for s in range(3)
    ]

    def final_error(ctl_models):
        obs, info = env.reset(seed=5)
        target = info["target_chamber_length_m"].reshape(-1)
        ctl = baselines.length_controller(env, ctl_models, target)
        for _ in range(800):
            obs, *_, info = env.step(ctl.act(obs[:9].astype(float).tolist(), 0.01))
        return np.abs(info["chamber_length_m"].reshape(-1) - target).max()

    with_ff, pid_only = final_error(models), final_error(None)
    assert with_ff < pid_only, (with_ff, pid_only)
    assert with_ff < 0.01

    # The compliant mode: pressures far from the model's equilibrium move the target to the
    # measured lengths; near it nothing changes.
    lengths = [0.25] * 9
    p_hat = np.concatenate([m.predict(np.array([lengths[:3]]))[0] for m in models]) / 10.0
    comp = baselines.compliant_controller(env, models, 60.0, [0.22] * 9)
    _, adapted = comp.act(lengths, p_hat.tolist(), 0.01)
    assert not adapted and comp.target_m == [0.22] * 9
    sp, adapted = comp.act(lengths, (p_hat + 30.0).tolist(), 0.01)
    assert adapted and comp.target_m == lengths and sp.shape == (9,)
    with pytest.raises(Exception, match="lengths_m"):
        comp.act([0.25] * 8, p_hat.tolist(), 0.01)
    with pytest.raises(Exception, match="threshold_mbar"):
        baselines.compliant_controller(env, models, float("nan"), [0.22] * 9)


def test_bha_reach_v1_is_v0_at_a_100_ms_period_and_the_papers_controllers_score_alike():
    import softpneu

    v0, v1 = gym.make("softpneu/BHA-Reach-v2"), gym.make("softpneu/BHA-Reach-100ms-v0")
    assert (v0.unwrapped.dt, v1.unwrapped.dt) == (0.01, 0.1)
    assert (v0.spec.max_episode_steps, v1.spec.max_episode_steps) == (2000, 200)
    assert v0.observation_space == v1.observation_space and v0.action_space == v1.action_space
    # The same targets for the same seeds: only the control period differs.
    _, i0 = v0.reset(seed=7)
    _, i1 = v1.reset(seed=7)
    np.testing.assert_array_equal(i0["target_chamber_length_m"], i1["target_chamber_length_m"])
    c = softpneu.compare(
        ["pid", "ff+pid-celm"], ["BHA-Reach-v2", "BHA-Reach-100ms-v0"], episodes=3, seed=11, figures=False
    )
    for policy in ("pid", "ff+pid-celm"):
        r0 = c.result(policy, "BHA-Reach-v2").summary["return"]["mean"]
        r1 = c.result(policy, "BHA-Reach-100ms-v0").summary["return"]["mean"]
        # Per-step rewards: ten times fewer steps, the same reward per second within 10 %.
        assert abs(10 * r1 - r0) < 0.1 * abs(r0), (policy, r0, r1)
