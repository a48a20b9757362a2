"""Memory at N = 10⁴ envs: bytes per env (from the Rust `footprint` example, which counts every
heap byte with a counting allocator) and the peak RSS (VmHWM) of a Python process holding N
native vector envs, each in a fresh process so that every peak is its own.

    cargo build --release -p softpneu --example footprint
    .venv/bin/python benchmarks/memory.py [--num-envs 10000] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent
FOOTPRINT = HERE.parent / "target" / "release" / "examples" / "footprint"

# Run in a child: VmHWM after the imports, then after N envs are built, reset and stepped.
CHILD = r"""
import json, sys
import gymnasium as gym, numpy as np
import softpneu  # noqa: F401

def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])

env_id, n = sys.argv[1], int(sys.argv[2])
base = hwm()
envs = gym.make_vec(env_id, num_envs=n)
envs.reset(seed=0)
a = np.zeros(envs.action_space.shape, dtype=np.float32)
for _ in range(3):
    envs.step(a)
print(json.dumps({"env_id": env_id, "n": n, "hwm_imports_kb": base, "hwm_kb": hwm()}))
"""


def python_peak(env_id: str, n: int) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, env_id, str(n)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def rust_footprint(n: int, scenario: str) -> dict | None:
    if not FOOTPRINT.exists():
        return None
    out = subprocess.run([str(FOOTPRINT), str(n), scenario], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=10_000)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    n = args.num_envs
    rows = []
    for scenario, env_id in (("extensa", "softpneu/ExtenSA-Reach-v1"), ("extensa_hold", "softpneu/ExtenSA-Hold-v1")):
        fp = rust_footprint(n, scenario)
        py = python_peak(env_id, n)
        rows.append((scenario, env_id, fp, py))
    sep = " | " if args.markdown else "  "
    head = [
        "scenario",
        "State, B (inline + heap)",
        "Env, B",
        "batch per env, B (Env + buffers)",
        f"Rust peak RSS at N = {n}, MB",
        f"Python env id, peak RSS at N = {n}, MB (after imports)",
    ]
    print(("| " if args.markdown else "") + sep.join(head) + (" |" if args.markdown else ""))
    if args.markdown:
        print("|---|---:|---:|---:|---:|---|")
    for scenario, env_id, fp, py in rows:
        if fp is None:
            rust = ["(build the footprint example)"] * 4
        else:
            rust = [
                f"{fp['state_b']:,} ({fp['state_inline_b']:,} + {fp['state_heap_b']:,})",
                f"{fp['env_b']:,}",
                f"{fp['batch_heap_per_env_b']:,.0f}",
                f"{fp['vm_hwm_kb'] / 1024:,.0f}",
            ]
        pyc = f"{env_id}: {py['hwm_kb'] / 1024:,.0f} ({py['hwm_imports_kb'] / 1024:,.0f})"
        cells = [scenario, *rust, pyc]
        print(("| " if args.markdown else "") + sep.join(cells) + (" |" if args.markdown else ""))


if __name__ == "__main__":
    main()
