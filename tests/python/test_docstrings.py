"""The env docstrings quote the built-in scenarios' numbers: each quoted number is checked
against the scenario it describes (regression: BHACompliant described a 2.5 N half-sine push
while the scenario pushes 8 N with ramps)."""

import numpy as np
import pytest
import softpneu

try:
    import tomllib
except ImportError:  # Python < 3.11
    tomllib = pytest.importorskip("tomli")


def scenario(name):
    return tomllib.loads(softpneu.builtin_scenario(name))


def g(x):
    return f"{x:g}"


def span(field):
    """A randomised field ``{uniform = [lo, hi]}`` as the docstrings write it, ``lo–hi``."""
    lo, hi = field["uniform"]
    return f"{g(lo)}–{g(hi)}"


def quotes_extensa_reach():
    t = scenario("extensa_reach")["task"]
    return [
        f"α ≤ {g(t['reach_alpha_max_deg'])}°",
        f"L ∈ [{g(t['reach_length_min_m'])}, {g(t['reach_length_max_m'])}] m",
    ]


def quotes_extensa_track():
    t = scenario("extensa_track")["task"]
    return [
        f"α*(t) = {g(t['target_alpha_deg'])}° + {g(t['track_amplitude_deg'])}° "
        f"sin(2πt / {g(t['track_period_s'])} s) at β* = {g(t['target_beta_deg'])}, L* = {g(t['target_length_m'])} m"
    ]


def quotes_extensa_hold():
    s = scenario("extensa_hold")
    t, (on, off) = s["task"], s["payload"]["events"]
    assert off["mass_kg"] == 0.0
    return [
        f"α* = {g(t['target_alpha_deg'])}°, β* = {g(t['target_beta_deg'])}, L* = {g(t['target_length_m'])} m",
        f"random mass ({span(on['mass_kg'])} kg) is hung at a random time ({span(on['t_s'])} s)",
        f"removed\n    later ({span(off['t_s'])} s)",
    ]


def quotes_extensa_estimate():
    s = scenario("extensa_estimate")
    t, (on,) = s["task"], s["payload"]["events"]
    return [
        f"α* = {g(t['target_alpha_deg'])}°, L* = {g(t['target_length_m'])} m",
        f"({span(on['mass_kg'])} kg) is hung at a random time ({span(on['t_s'])} s)",
        f"``reward_estimate = −{g(t['estimate_weight_per_kg'])}/kg · |m̂ − m|``",
    ]


def quotes_bha_reach():
    t = scenario("bha_reach")["task"]
    return [
        f"tube ε = {g(t['tube_m'] * 1e3)} mm",
        f"``reward_length = −{g(t['length_weight_per_m'])}/m",
        f"``reward_time = −{g(t['time_weight'])}``",
    ]


def quotes_100ms(base: str, base_cls: str):
    """A 100 ms id: its scenario is the base task's with only the control period changed."""

    def quotes():
        own = scenario(f"{base}_100ms")
        assert own["include"] == f"{base}.toml", "the variant is the base task with only the period changed"
        assert set(own) == {"include", "scenario", "sim"} and set(own["sim"]) == {"control_period_s"}
        period = own["sim"]["control_period_s"]
        episode_s = scenario(base).get("task", {}).get("episode_s")
        out = [f"``{base_cls}`` on a {g(period * 1e3)} ms control period"]
        if episode_s is not None:
            out.append(f"truncated after {round(episode_s / period)} steps")
        return out

    return quotes


def quotes_bha_compliant():
    hand = scenario("bha_compliant")["hand"]
    first, second = hand["moves"]
    keys = ("grip_s", "move_s", "hold_s", "release_s")
    for m in (first, second):
        # Both moves are written as one: check they agree before quoting the first.
        assert [m[k] for k in keys] == [first[k] for k in keys]
        assert np.linalg.norm(m["displacement_m"]) == np.linalg.norm(first["displacement_m"])
    assert np.dot(first["displacement_m"], second["displacement_m"]) == 0.0, "the docstring says perpendicular"
    return [
        f"grips the tip at a random time in {span(first['t_s'])} s and carries it "
        f"{g(np.linalg.norm(first['displacement_m']) * 100)} cm sideways",
        f"(grip {g(first['grip_s'])} s, move {g(first['move_s'])} s, hold {g(first['hold_s'])} s, "
        f"release {g(first['release_s'])} s)",
        f"gripping in {span(second['t_s'])} s",
        f"({g(hand['stiffness_n_m'])} N/m, {g(hand['damping_n_s_m'])} N·s/m, at most {g(hand['max_force_n'])} N)",
    ]


QUOTES = {
    softpneu.ExtenSAReach: quotes_extensa_reach,
    softpneu.ExtenSATrack: quotes_extensa_track,
    softpneu.ExtenSAHold: quotes_extensa_hold,
    softpneu.ExtenSAEstimate: quotes_extensa_estimate,
    softpneu.BHAReach: quotes_bha_reach,
    softpneu.BHACompliant: quotes_bha_compliant,
    softpneu.ExtenSAReach100ms: quotes_100ms("extensa_reach", "ExtenSAReach"),
    softpneu.ExtenSATrack100ms: quotes_100ms("extensa_track", "ExtenSATrack"),
    softpneu.ExtenSAHold100ms: quotes_100ms("extensa_hold", "ExtenSAHold"),
    softpneu.ExtenSAEstimate100ms: quotes_100ms("extensa_estimate", "ExtenSAEstimate"),
    softpneu.BHAReach100ms: quotes_100ms("bha_reach", "BHAReach"),
    softpneu.BHACompliant100ms: quotes_100ms("bha_compliant", "BHACompliant"),
}


@pytest.mark.parametrize("cls", list(QUOTES), ids=lambda c: c.__name__)
def test_docstring_numbers_match_the_scenario(cls):
    for quote in QUOTES[cls]():
        assert quote in cls.__doc__, f"{cls.__name__}'s docstring should say {quote!r}"


def test_every_env_class_is_checked():
    assert {getattr(softpneu, spec[0]) for spec in softpneu.ENVS.values()} == set(QUOTES)
