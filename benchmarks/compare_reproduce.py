"""Compares two `softpneu reproduce` runs number by number (their summary.json files).

The band of docs/integration.md: every number of a run under `sim.mechanics = "rosenbrock"`
against the same run under the Heun reference. Counts (valve openings over a few seconds,
percentages of 50 trials) move by whole events, so each is reported against its resolution
as well as relatively.

    python benchmarks/compare_reproduce.py REFERENCE/summary.json OTHER/summary.json [--top 25] [--band]

`--band` exits non-zero unless every number is within the band of docs/integration.md: 5 %, or
for the counts and small amplitudes that move by whole events, within their resolution (valve
openings per second: two openings in the window, 0.34 /s; the deadzone trade-off's pressure
amplitudes and errors: 0.1 kPa, a tenth of the sensor's quantum; percentages of trials: two
trials of 50, 4 points).
"""

from __future__ import annotations

import argparse
import json
import math


def flatten(x, path=""):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from flatten(v, f"{path}.{k}" if path else k)
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from flatten(v, f"{path}[{i}]")
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield path, float(x)


SKIP = ("wall", "elapsed", "threads", "seconds_run", "seed")


def resolution(key: str) -> float:
    """The absolute difference a number may move by whole events (see the module docs)."""
    if "openings_per_s" in key:
        return 0.34
    if "deadzone_tradeoff" in key and ("oscillation_kpa" in key or "error_kpa" in key):
        return 0.1
    if key.endswith("_pct") or "_pct_at_" in key or "faster_pct" in key or "converged_at" in key:
        return 4.0
    return 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference")
    ap.add_argument("other")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--band", action="store_true", help="fail unless every number is within the band")
    args = ap.parse_args()
    with open(args.reference) as f:
        a = dict(flatten(json.load(f)))
    with open(args.other) as f:
        b = dict(flatten(json.load(f)))
    rows = []
    for k, v in a.items():
        if k not in b or any(s in k for s in SKIP) or not math.isfinite(v):
            continue
        w = b[k]
        rel = abs(w - v) / max(abs(v), 1e-12)
        rows.append((rel, k, v, w))
    rows.sort(reverse=True)
    # Scalars only (the list entries repeat the named `_at_` keys).
    named = [r for r in rows if "[" not in r[1]]
    exact = sum(1 for r in named if r[0] == 0.0)
    print(f"{len(named)} numbers; {exact} identical; largest relative differences:")
    print("| number | reference | other | relative |")
    print("|---|---:|---:|---:|")
    for rel, k, v, w in named[: args.top]:
        print(f"| `{k}` | {v:.4g} | {w:.4g} | {100 * rel:.1f} % |")
    for cut in (0.01, 0.02, 0.05, 0.1):
        n = sum(1 for r in named if r[0] > cut)
        print(f"numbers moved by more than {100 * cut:.0f} %: {n}")
    outside = [(k, v, w) for rel, k, v, w in named if rel > 0.05 and abs(w - v) > resolution(k)]
    print(f"outside the band (5 %, or the event resolution): {len(outside)}")
    for k, v, w in outside:
        print(f"  {k}: {v:.4g} -> {w:.4g}")
    if args.band and outside:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
