"""The rendered frame: the arm fills its views, and the target, a scale bar and the view labels
are drawn (regression: a small arm in a corner, no target, no scale, no labels); rendering
itself needs no Pillow."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
from softpneu import render

TARGET = np.array(render._TARGET)
INK = np.array(render._INK)


def frame(env_id, steps=50):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=3)
    for _ in range(steps):
        env.step(np.full(env.action_space.shape, 0.3, dtype=np.float32))
    return env, env.render()


def where(img, colour):
    return np.all(img.astype(int) == colour, axis=2)


def test_extensa_frame_shows_target_labels_and_scale_in_both_views():
    _, img = frame("softpneu/ExtenSA-Reach-v1")
    h, w, _ = img.shape
    half = w // 2
    target = where(img, TARGET)
    label = where(img[: render.LABEL_H], INK)
    for view in (slice(0, half), slice(half, w)):
        assert target[render.LABEL_H :, view].any(), "the target tip is marked in each view"
        assert label[:, view].any(), "each view is labelled"
        # The scale bar: a horizontal ink run of at least 20 px in the view's bottom rows.
        bottom = where(img[h - 10 :, view], INK)
        assert max(np.diff(np.flatnonzero(np.diff(np.r_[0, row, 0]))).max(initial=0) for row in bottom) >= 20


def test_the_arm_fills_its_view():
    env, img = frame("softpneu/ExtenSA-Reach-v1")
    h, w, _ = img.shape
    side = img[render.LABEL_H : h - 20, : w // 2].astype(int)
    # The bellows are drawn in pressure colours: neither white, grey nor ink.
    drawn = ~np.all(side == 255, axis=2) & (np.ptp(side, axis=2) > 30) & ~np.all(side == TARGET, axis=2)
    rows = np.flatnonzero(drawn.any(axis=1))
    assert rows.size and (rows[-1] - rows[0]) > 0.7 * side.shape[0], "the hanging arm spans most of the view's height"


def test_target_tip_is_the_arc_the_geometry_draws():
    env = gym.make("softpneu/ExtenSA-Reach-v1", render_mode="rgb_array")
    env.reset(seed=1)
    for _ in range(200):
        _, _, _, _, info = env.step(np.array([0.8, -0.5, 0.2, 0.1, 0.3, -0.2], dtype=np.float32))
    tip = np.asarray(env.unwrapped._native.render_geometry(24)["centreline"])[-1]
    assert np.allclose(render.target_tip(info["alpha_deg"], info["beta_deg"], info["length_m"]), tip, atol=2e-3)


def test_bha_frame_shows_each_chamber_length_against_its_target():
    _, img = frame("softpneu/BHA-Reach-v2")
    strip = where(img[-render.BARS_H :], TARGET)
    cols = np.flatnonzero(strip.any(axis=0))
    # Nine target ticks across the width (their columns cover most of it).
    assert cols.size > 0.8 * img.shape[1]


def test_render_needs_no_pillow():
    code = (
        "import sys; sys.modules['PIL'] = None\n"
        "import gymnasium as gym, softpneu\n"
        "env = gym.make('softpneu/BHA-Compliant-v1', render_mode='rgb_array'); env.reset(seed=0)\n"
        "assert env.render().shape == (320, 480, 3)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_pressure_colour_scale_is_drawn_with_both_ends():
    """The bellows are coloured by pressure; the frame carries the scale: a gradient from the
    setpoint range's lowest (blue) to its highest pressure (red), bottom right of the top view."""
    env, img = frame("softpneu/ExtenSA-Reach-v1", steps=1)
    lo, hi = env.unwrapped._native.render_geometry(24)["pressure_range_kpa"]
    h, w, _ = img.shape
    corner = img[h - 20 :, w - 80 :]
    for p in (lo, hi):
        assert where(corner, render._colour(p, lo, hi)).any(), f"the scale's end at {p} kPa"
