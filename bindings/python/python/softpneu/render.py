"""Pictures of the arm: side and top views, each scaled so the arm fills it, with a scale bar,
view labels and the target (the ExtenSA's target tip, the BHA's target chamber lengths);
chambers coloured by pressure with the colour scale drawn, the payload drawn on its hook. NumPy only: the labels use a small built-in
bitmap font, so ``env.render()`` needs no Pillow (``save_gif`` does: the ``render`` extra)."""

from __future__ import annotations

import numbers
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import _config
from .exceptions import OutputError

WIDTH, HEIGHT = 480, 320

#: Pixels above each view for its label, and below the views for the BHA's length bars.
LABEL_H, BARS_H = 14, 56

_TARGET = np.array([200, 0, 200])
_INK = np.array([30, 30, 30])

# A 3×5 bitmap font for the labels: each glyph is five rows of three bits.
_GLYPHS = {
    "A": "010101111101101",
    "B": "110101110101110",
    "C": "011100100100011",
    "D": "110101101101110",
    "E": "111100110100111",
    "F": "111100110100100",
    "G": "011100101101011",
    "H": "101101111101101",
    "I": "111010010010111",
    "K": "101101110101101",
    "L": "100100100100111",
    "M": "101111111101101",
    "N": "110101101101101",
    "O": "010101101101010",
    "P": "110101110100100",
    "R": "110101110101101",
    "S": "011100010001110",
    "T": "111010010010010",
    "U": "101101101101111",
    "V": "101101101101010",
    "W": "101101111111101",
    "X": "101101010101101",
    "Y": "101101010010010",
    "Z": "111001010100111",
    "0": "111101101101111",
    "1": "010110010010111",
    "2": "110001010100111",
    "3": "110001010001110",
    "4": "101101111001001",
    "5": "111100110001110",
    "6": "011100111101111",
    "7": "111001010010010",
    "8": "111101111101111",
    "9": "111101111001110",
    ".": "000000000000010",
    "-": "000000111000000",
    "(": "010100100100010",
    ")": "010001001001010",
    "/": "001001010100100",
    " ": "000000000000000",
    "+": "000010111010000",
    ":": "000010000010000",
}


def text(img: np.ndarray, s: str, x: int, y: int, colour: np.ndarray = _INK, scale: int = 2) -> int:
    """Writes ``s`` (upper-cased; letters, digits and ``.-()/+:``) with its top-left corner at
    (x, y) in pixels; returns the x after the last glyph."""
    h, w, _ = img.shape
    for ch in s.upper():
        bits = _GLYPHS.get(ch, _GLYPHS[" "])
        for k, b in enumerate(bits):
            if b == "1":
                r, c = divmod(k, 3)
                y0, x0 = y + r * scale, x + c * scale
                img[max(0, y0) : min(h, y0 + scale), max(0, x0) : min(w, x0 + scale)] = colour
        x += 4 * scale
    return x


def _colour(p: float, lo: float, hi: float) -> np.ndarray:
    """Blue (vacuum) → grey (atmosphere) → red (supply)."""
    if p >= 0:
        t = min(1.0, p / max(hi, 1e-9))
        return np.array([150 + 105 * t, 150 - 110 * t, 150 - 110 * t])
    t = min(1.0, p / min(lo, -1e-9))
    return np.array([150 - 110 * t, 150 - 60 * t, 150 + 105 * t])


def _line(img: np.ndarray, pts: np.ndarray, colour: np.ndarray, width: int) -> None:
    h, w, _ = img.shape
    for a, b in zip(pts[:-1], pts[1:]):
        n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
        for t in np.linspace(0.0, 1.0, n):
            x, y = a + (b - a) * t
            x0, y0 = int(round(x)), int(round(y))
            img[max(0, y0 - width) : min(h, y0 + width + 1), max(0, x0 - width) : min(w, x0 + width + 1)] = colour


def _disc(img: np.ndarray, c: np.ndarray, r: float, colour: np.ndarray) -> None:
    h, w, _ = img.shape
    yy, xx = np.mgrid[0:h, 0:w]
    img[(xx - c[0]) ** 2 + (yy - c[1]) ** 2 <= r * r] = colour


def _cross(img: np.ndarray, c: np.ndarray, r: int, colour: np.ndarray) -> None:
    _line(img, np.array([c - [r, r], c + [r, r]]), colour, 1)
    _line(img, np.array([c - [r, -r], c + [r, -r]]), colour, 1)


def target_tip(alpha_deg: float, beta_deg: float, length_m: float) -> np.ndarray:
    """The tip of a constant-curvature arc of bending ``alpha_deg`` towards ``beta_deg`` and
    centreline length ``length_m`` from the base (m): the ExtenSA's target as a point."""
    a, b = np.radians(alpha_deg), np.radians(beta_deg)
    # Along the arc: sideways r (1 − cos α), along the base axis r sin α, with r = L / α.
    side = length_m * (1.0 - np.cos(a)) / a if abs(a) > 1e-9 else 0.0
    along = length_m * np.sin(a) / a if abs(a) > 1e-9 else length_m
    return np.array([side * np.cos(b), side * np.sin(b), along])


def _nice_length(span_m: float) -> float:
    """A round length (1, 2 or 5 × 10^k m) of about a quarter of ``span_m``."""
    raw = span_m / 4.0
    k = 10.0 ** np.floor(np.log10(raw))
    return float(max(m * k for m in (1.0, 2.0, 5.0) if m * k <= raw * 1.0001))


def _length_text(m: float) -> str:
    return f"{m * 100:g} CM" if m >= 0.01 else f"{m * 1000:g} MM"


class _View:
    """A panel of the picture: a projection of the arm's points scaled to fill it."""

    def __init__(self, x0: int, y0: int, w: int, h: int, pts2: np.ndarray, flip_y: bool) -> None:
        lo, hi = pts2.min(axis=0), pts2.max(axis=0)
        span = np.maximum(hi - lo, 0.05 * max(float((hi - lo).max()), 1e-3))
        pad = 0.08
        self.scale = min(w * (1 - 2 * pad) / span[0], h * (1 - 2 * pad) / span[1])
        self.centre = (lo + hi) / 2
        self.box = (x0, y0, w, h)
        self.flip = -1.0 if flip_y else 1.0

    def __call__(self, pts2: np.ndarray) -> np.ndarray:
        x0, y0, w, h = self.box
        d = (np.atleast_2d(pts2) - self.centre) * self.scale
        return np.stack([x0 + w / 2 + d[:, 0], y0 + h / 2 + self.flip * d[:, 1]], axis=1)


def draw(
    geometry: dict[str, Any], width: int = WIDTH, height: int = HEIGHT, target: dict[str, Any] | None = None
) -> np.ndarray:
    """An ``height × width × 3`` ``uint8`` picture: side view (x–z) left, top view (x–y) right,
    each labelled, scaled so the arm fills it and with a scale bar.

    ``target`` (optional): ``{"tip_m": (x, y, z)}`` draws the target tip as a magenta cross in
    both views; ``{"chamber_length_m": ..., "target_chamber_length_m": ...}`` draws a bar per
    chamber under the views, its target as a magenta tick.
    """
    img = np.full((height, width, 3), 255, dtype=np.uint8)
    if "centreline" not in geometry:
        text(img, "NO ARM", 8, 8)
        return img
    target = target or {}
    centre = np.asarray(geometry["centreline"])
    bellows = [np.asarray(b) for b in geometry["bellows"]]
    pressure = np.asarray(geometry["pressure_kpa"])
    lo, hi = geometry["pressure_range_kpa"]
    hanging = geometry["hanging"]
    bars = "target_chamber_length_m" in target
    views_h = height - LABEL_H - (BARS_H if bars else 0)
    half = width // 2
    pts = np.concatenate([centre, *bellows, np.zeros((1, 3))])
    tip = target.get("tip_m")
    if tip is not None:
        pts = np.concatenate([pts, np.asarray(tip, dtype=float)[None, :]])
    # Side view: x to the right, z down from the base (hanging) or up (upright).
    side = _View(0, LABEL_H, half, views_h, pts[:, [0, 2]], flip_y=not hanging)
    top = _View(half, LABEL_H, width - half, views_h, pts[:, [0, 1]], flip_y=True)
    img[:, half - 1 : half + 1] = 200
    text(img, "SIDE  X-Z", 6, 2)
    text(img, "TOP  X-Y", half + 6, 2)
    for view, axes in ((side, [0, 2]), (top, [0, 1])):
        for k, b in enumerate(bellows):
            ch = geometry["bellows_chamber"][k]
            _line(img, view(b[:, axes]), _colour(float(pressure[ch]), lo, hi), 2)
        _line(img, view(centre[:, axes]), _INK, 0)
        if tip is not None:
            _cross(img, view(np.asarray(tip, dtype=float)[axes])[0], 6, _TARGET)
        if geometry.get("payload_kg", 0.0) > 0:
            p = np.asarray(geometry["payload_m"], dtype=float)[axes]
            hook = np.asarray(geometry["hook_m"], dtype=float)[axes]
            _line(img, view(np.stack([hook, p])), _INK, 0)
            r = 4 + 6 * min(1.0, geometry["payload_kg"] / 2.0)
            _disc(img, view(p)[0], r, np.array([40, 120, 40]))
        # The scale bar, bottom left of the view.
        x0, y0, w, h = view.box
        bar_m = _nice_length(w / view.scale)
        y = y0 + h - 6
        _line(img, np.array([[x0 + 8, y], [x0 + 8 + bar_m * view.scale, y]]), _INK, 1)
        text(img, _length_text(bar_m), x0 + 8, y - 14)
    _pressure_bar(img, lo, hi, top.box)
    base = side(np.array([[-0.03, 0.0], [0.03, 0.0]]))
    _line(img, base, np.array([60, 60, 60]), 2)
    if tip is not None:
        text(img, "+ TARGET", width - 70, 2, _TARGET)
    if bars:
        _length_bars(img, target, height - BARS_H, BARS_H)
    return img


def _pressure_bar(img: np.ndarray, lo: float, hi: float, box: tuple[int, int, int, int]) -> None:
    """The bellows' colour scale, bottom right of the top view: a gradient from the setpoint
    range's lowest pressure (blue) through atmosphere (grey) to its highest (red), with both
    ends labelled in kPa gauge."""
    x0, y0, w, h = box
    width = 64
    x1, y = x0 + w - width - 8, y0 + h - 8
    for k in range(width):
        img[y : y + 5, x1 + k] = _colour(lo + (hi - lo) * k / (width - 1), lo, hi)
    text(img, f"{lo:.0f}", x1, y - 8, scale=1)
    label = f"{hi:.0f} KPA"
    text(img, label, x1 + width - 4 * len(label), y - 8, scale=1)


def _length_bars(img: np.ndarray, target: dict[str, Any], y0: int, h: int) -> None:
    """A bar per chamber (its length, on a common scale from a little below the shortest to
    the longest of lengths and targets) with the target length as a tick: the BHA's task is in
    chamber lengths."""
    lengths = np.ravel(target["chamber_length_m"])
    goals = np.ravel(target["target_chamber_length_m"])
    both = np.concatenate([lengths, goals])
    hi = float(both.max())
    lo = max(0.0, float(both.min()) - 0.1 * max(hi - float(both.min()), 1e-3))
    width = img.shape[1]
    text(img, "CHAMBER LENGTHS", 6, y0 + 2)
    text(img, "- TARGET", 140, y0 + 2, _TARGET)
    text(img, f"{lo * 100:.0f}-{hi * 100:.0f} CM", width - 100, y0 + 2)
    n = len(lengths)
    slot = (width - 12) / max(n, 1)
    base, tall = y0 + h - 3, h - 20
    for k in range(n):
        x = int(6 + k * slot)
        bar = int(round(tall * (lengths[k] - lo) / (hi - lo)))
        img[base - bar : base, x + 2 : int(x + slot) - 2] = [120, 150, 190]
        t = int(round(base - tall * (goals[k] - lo) / (hi - lo)))
        img[max(0, t - 1) : t + 1, x : int(x + slot)] = _TARGET


def save_gif(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float = 25.0) -> None:
    """Writes frames (``H×W×3`` ``uint8``, all of one size) as an animated GIF at ``fps`` frames per
    second (0 < fps ≤ 1000; needs Pillow: the ``render`` extra, ``pip install
    "./bindings/python[render]"``). Bad arguments raise ``InvalidArgumentError``; a file that
    cannot be written raises ``OutputError``."""
    try:
        from PIL import Image
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("save_gif needs Pillow: pip install pillow (or the softpneu[render] extra)") from e
    if not isinstance(path, (str, os.PathLike)):
        raise _config.invalid_argument("save_gif", "path", f"{type(path).__name__} {path!r}, expected a file path")
    if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not 0 < float(fps) <= 1000:
        raise _config.invalid_argument("save_gif", "fps", f"{fps!r}, expected a number in (0, 1000]")
    arrays = [np.asarray(f) for f in frames]
    if not arrays:
        raise _config.invalid_argument("save_gif", "frames", "no frames to write")
    for i, a in enumerate(arrays):
        if a.ndim != 3 or a.shape[2] != 3 or a.shape != arrays[0].shape or a.dtype != np.uint8:
            raise _config.invalid_argument(
                "save_gif",
                f"frames[{i}]",
                f"shape {a.shape} {a.dtype}, expected H×W×3 uint8 like frames[0] {arrays[0].shape}",
            )
    images = [Image.fromarray(a) for a in arrays]
    try:
        images[0].save(path, save_all=True, append_images=images[1:], duration=max(1, round(1000 / float(fps))), loop=0)
    except OSError as e:
        err = OutputError(f"{os.fspath(path)}: cannot write the GIF: {e.strerror or e}")
        err.file = os.fspath(path)
        raise err from None


def record_episode(
    env: Any, policy: Any, path: str, seed: int | None = None, max_steps: int | None = None, every: int = 4
) -> int:
    """Runs ``policy(obs) -> action`` on an env made with ``render_mode="rgb_array"`` and writes
    every ``every``-th frame (an integer ≥ 1) to an animated GIF, for at most ``max_steps`` steps
    (None: to the episode's end); returns the number of steps taken."""
    if getattr(env, "render_mode", None) != "rgb_array":
        raise _config.invalid_argument(
            "record_episode",
            "env",
            f'render_mode {getattr(env, "render_mode", None)!r}: make it with render_mode="rgb_array"',
        )
    every = _config.integer("record_episode", "every", every, 1, 2**31 - 1)
    if max_steps is not None:
        max_steps = _config.integer("record_episode", "max_steps", max_steps, 0, 2**63 - 1)
    obs, _ = env.reset(seed=seed)
    frames = [env.render()]
    steps = 0
    while max_steps is None or steps < max_steps:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        steps += 1
        if steps % every == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    dt = getattr(env.unwrapped, "dt", 0.01)
    save_gif(frames, path, fps=1.0 / (dt * every))
    return steps
