"""softpneu against what its users would otherwise run: one table, every row measured in this run.

Rows: softpneu's ExtenSA-Reach-v1 as a single gymnasium env, its raw native env and (when built)
the Rust step underneath; the pneumatic bench (the pneumatics without an arm: the cheap step,
where the Python path's own cost shows) likewise through gymnasium.make and raw; the native vector env at N = 64 and 1024 (and 1024 on one thread);
gymnasium's SyncVectorEnv over softpneu single envs; gymnasium's CartPole-v1, single and
SyncVectorEnv (the floor of a Python env); gymnasium's MuJoCo Hopper-v5 and HalfCheetah-v5,
single and SyncVectorEnv (skipped, saying so, without the `mujoco` package); EnvPool's Hopper-v4,
HalfCheetah-v4 and CartPole-v1 batched (skipped, saying so, where EnvPool is absent); the NumPy
port of the same ExtenSA plant (benchmarks/numpy_extensa.py) at N = 1, 64 and 1024.

softpneu's rows are timed in two phases of the episode: steady, after a warm-up of WARMUP_STEPS
steps into it (the default), and its first second (FIRST_STEPS steps after a reset, where the
lines' flows are turbulent and the step dearest); the latter rows say "first second". A reset's
own cost is in neither.

The ratio column is softpneu's env-steps/s over the row's: for single-env rows against softpneu's
single env through gymnasium, for batched rows against softpneu's native vector env at the same N
(both threads). Each row is the best of --repeats timings of --seconds each.

    .venv/bin/python benchmarks/peers.py              # full run (≈ 2 min on 2 cores)
    .venv/bin/python benchmarks/peers.py --markdown   # the table for benchmarks/README.md
    .venv/bin/python benchmarks/peers.py --quick      # seconds, N ≤ 64: the test's smoke run
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Callable

import gymnasium as gym
import numpy as np
import softpneu  # noqa: F401  (registers the ids)

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import numpy_extensa  # noqa: E402

ENV_ID = "softpneu/ExtenSA-Reach-v1"
#: Steps into an episode before the steady rows are timed (2 s: past the first second's transient).
WARMUP_STEPS = 200
#: The episode's first second, at the 10 ms control period.
FIRST_STEPS = 100
#: The pneumatics alone (rigid chambers, no arm), through the same env class: the cheap step.
BENCH = "pneumatic_bench"
# One fixed normalised action for every softpneu row (bends the arm: chambers in regulation).
ACTION = np.array([0.4, 0.1, -0.5, -0.9, -0.5, 0.1], dtype=np.float32)


@dataclass
class Row:
    name: str
    n: int
    rate: float | None  # env-steps/s; None: skipped
    us_per_call: float | None
    ref: str | None  # key of the softpneu row the ratio is taken against
    note: str = ""


def timed(fn: Callable[[], None], seconds: float, repeats: int) -> tuple[float, float]:
    """(calls/s, µs per call) of the best of `repeats` runs of ≥ `seconds` each."""
    best = 0.0
    for _ in range(repeats):
        n, t0 = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if dt >= seconds:
                break
        best = max(best, n / dt)
    return best, 1e6 / best


def loadavg() -> str:
    try:
        return " ".join(pathlib.Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "n/a"


def wait_for_quiet(limit: float, max_wait_s: float) -> None:
    """Waits (up to max_wait_s) until the 1-minute load average is below `limit`."""
    t0 = time.time()
    while time.time() - t0 < max_wait_s:
        try:
            if float(pathlib.Path("/proc/loadavg").read_text().split()[0]) < limit:
                return
        except OSError:
            return
        time.sleep(5)


def physical(action: np.ndarray) -> np.ndarray:
    """The normalised action in kPa (the same affine map the gymnasium env applies)."""
    env = gym.make(ENV_ID)
    low, high = env.unwrapped.physical_action_space.low, env.unwrapped.physical_action_space.high
    env.close()
    return low + (action.astype(np.float64) + 1.0) * 0.5 * (high - low)


def timed_single(env, seconds: float, repeats: int) -> tuple[float, float]:
    """`timed` of one gymnasium env stepping ACTION, reset at each episode's end."""
    env.reset(seed=0)

    def single():
        _, _, te, tr, _ = env.step(ACTION)
        if te or tr:
            env.reset()

    return timed(single, seconds, repeats)


def timed_phase(
    reset: Callable[[], None], step: Callable[[], None], skip: int, count: int, seconds: float, repeats: int
):
    """(steps/s, µs per step) of the best of `repeats` timings of ≥ `seconds` each, counting only
    steps `skip` … `skip + count` of an episode: reset, `skip` steps untimed, `count` timed, again."""
    best = 0.0
    for _ in range(repeats):
        n, spent = 0, 0.0
        while spent < seconds or n == 0:
            reset()
            for _ in range(skip):
                step()
            t0 = time.perf_counter()
            for _ in range(count):
                step()
            spent += time.perf_counter() - t0
            n += count
        best = max(best, n / spent)
    return best, 1e6 / best


def phase_rows(key: str, name: str, n: int, reset, step, episode_steps: int, args, rows: dict[str, Row]) -> None:
    """The steady row (`key`) and the first-second row (`key` + "first") of one softpneu env."""
    steady = max(1, min(episode_steps - WARMUP_STEPS - 1, 500 if n == 1 else 20))
    rate, us = timed_phase(reset, step, WARMUP_STEPS, steady, args.seconds, args.repeats)
    rows[key] = Row(name, n, rate * n, us, key)
    rate, us = timed_phase(reset, step, 0, FIRST_STEPS, args.seconds, args.repeats)
    rows[key + "first"] = Row(name + ", first second", n, rate * n, us, key + "first")


def softpneu_rows(args, rows: dict[str, Row]) -> None:
    s, k = args.seconds, args.repeats
    env = gym.make(ENV_ID)
    native = env.unwrapped._native  # takes the normalised action, as the gymnasium env does
    steps = native.episode_steps
    phase_rows(
        "sp1",
        f"softpneu {ENV_ID.split('/')[1]}, single env via gymnasium.make",
        1,
        lambda: env.reset(seed=0),
        lambda: env.step(ACTION),
        steps,
        args,
        rows,
    )
    phase_rows(
        "sp1raw",
        "softpneu, the native env's step (pyo3, no gymnasium wrappers)",
        1,
        lambda: native.reset(0),
        lambda: native.step(ACTION),
        steps,
        args,
        rows,
    )
    rows["sp1raw"].ref, rows["sp1rawfirst"].ref = "sp1", "sp1first"
    env.close()

    # The cheapest plant: the same pneumatics on rigid chambers, no arm. What the Python path
    # costs shows here (the ExtenSA's rows are mostly its Rust step).
    # Registered here under an id of its own (a registered id keeps its robot and task), with the
    # same wrappers gymnasium.make gives every id.
    bench_id = "softpneu-benchmarks/PneumaticBench-v0"
    if bench_id not in gym.registry:
        gym.register(
            bench_id, entry_point="softpneu.envs:SoftpneuEnv", kwargs={"scenario": BENCH}, max_episode_steps=2000
        )
    bench = gym.make(bench_id)
    rate, us = timed_single(bench, s, k)
    rows["spb1"] = Row(f"softpneu {BENCH}, single env via gymnasium.make", 1, rate, us, "spb1")
    bench_native = bench.unwrapped._native

    def bench_raw():
        if bench_native.step(ACTION)[3]:
            bench_native.reset(None)

    rate, us = timed(bench_raw, s, k)
    rows["spb1raw"] = Row(f"softpneu {BENCH}, the native env's step", 1, rate, us, "spb1")
    bench.close()

    exe = HERE.parent / "target" / "release" / "examples" / ("step_timing.exe" if os.name == "nt" else "step_timing")
    if exe.exists():
        out = json.loads(
            subprocess.run(
                [str(exe), "--seconds", str(s), "--scenario", "extensa_reach.toml"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        )
        rows["rust"] = Row("softpneu, the Rust `Env::step_into` (no Python)", 1, 1e6 / out["us"], out["us"], "sp1")
    else:
        rows["rust"] = Row(
            "softpneu, the Rust `Env::step_into` (no Python)",
            1,
            None,
            None,
            "sp1",
            "skipped: build it with `cargo build --release -p softpneu --example step_timing`",
        )

    for n in args.sizes:
        envs = gym.make_vec(ENV_ID, num_envs=n)
        acts = np.tile(ACTION, (n, 1))
        name = f"softpneu native vector env (gym.make_vec), {os.cpu_count()} threads"
        phase_rows(
            f"vec{n}",
            name,
            n,
            lambda envs=envs: envs.reset(seed=0),
            lambda envs=envs, acts=acts: envs.step(acts),
            steps,
            args,
            rows,
        )
        envs.close()
    n = args.sizes[-1]
    envs = gym.make_vec(ENV_ID, num_envs=n, num_threads=1)
    acts = np.tile(ACTION, (n, 1))
    phase_rows(
        f"vec{n}t1",
        "softpneu native vector env, 1 thread",
        n,
        lambda: envs.reset(seed=0),
        lambda: envs.step(acts),
        steps,
        args,
        rows,
    )
    rows[f"vec{n}t1"].ref, rows[f"vec{n}t1first"].ref = f"vec{n}", f"vec{n}first"
    envs.close()

    n = args.sizes[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sync = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID) for _ in range(n)])
    sync.reset(seed=0)
    acts = np.tile(ACTION, (n, 1))
    rate, us = timed(lambda: sync.step(acts), s, k)
    rows[f"sync{n}"] = Row("gymnasium SyncVectorEnv over softpneu single envs", n, rate * n, us, f"vec{n}")
    sync.close()


def cartpole_rows(args, rows: dict[str, Row]) -> None:
    s, k = args.seconds, args.repeats
    env = gym.make("CartPole-v1")
    env.reset(seed=0)

    def single():
        _, _, te, tr, _ = env.step(1)
        if te or tr:
            env.reset()

    rate, us = timed(single, s, k)
    rows["cp1"] = Row("gymnasium CartPole-v1, single env (pure Python)", 1, rate, us, "sp1")
    n = args.sizes[0]
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(n)])
    sync.reset(seed=0)
    acts = np.ones(n, dtype=np.int64)
    rate, us = timed(lambda: sync.step(acts), s, k)
    rows[f"cpsync{n}"] = Row("gymnasium CartPole-v1, SyncVectorEnv", n, rate * n, us, f"vec{n}")
    sync.close()


def mujoco_rows(args, rows: dict[str, Row]) -> None:
    """gymnasium's MuJoCo Hopper-v5 and HalfCheetah-v5 (the `mujoco` package), zero action."""
    s, k = args.seconds, args.repeats
    for task in ("Hopper-v5", "HalfCheetah-v5"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                env = gym.make(task)
        except Exception as e:  # noqa: BLE001  (no mujoco: say so in the row)
            rows[f"mj{task}"] = Row(
                f"gymnasium {task}, single env", 1, None, None, "sp1", f"skipped: {type(e).__name__}: {e}"
            )
            continue
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)

        def single(env=env, zero=zero):
            _, _, te, tr, _ = env.step(zero)
            if te or tr:
                env.reset()

        rate, us = timed(single, s, k)
        rows[f"mj{task}"] = Row(f"gymnasium {task} (MuJoCo), single env, zero action", 1, rate, us, "sp1")
        env.close()
        n = args.sizes[0]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sync = gym.vector.SyncVectorEnv([lambda task=task: gym.make(task) for _ in range(n)])
        sync.reset(seed=0)
        acts = np.zeros((n,) + sync.single_action_space.shape, dtype=sync.single_action_space.dtype)
        rate, us = timed(lambda sync=sync, acts=acts: sync.step(acts), s, k)
        rows[f"mjsync{task}{n}"] = Row(f"gymnasium {task} (MuJoCo), SyncVectorEnv", n, rate * n, us, f"vec{n}")
        sync.close()


def envpool_rows(args, rows: dict[str, Row]) -> None:
    s, k = args.seconds, args.repeats
    try:
        import envpool
    except Exception as e:  # noqa: BLE001  (any import failure means: no EnvPool rows)
        for task in ("Hopper-v4", "HalfCheetah-v4", "CartPole-v1"):
            for n in args.sizes:
                rows[f"ep{task}{n}"] = Row(
                    f"EnvPool {task}, batched",
                    n,
                    None,
                    None,
                    f"vec{n}",
                    f"skipped: `import envpool` failed ({type(e).__name__}: {e})",
                )
        return
    threads = os.cpu_count() or 1
    for task in ("Hopper-v4", "HalfCheetah-v4", "CartPole-v1"):
        for n in args.sizes:
            with warnings.catch_warnings():
                # EnvPool's spaces are float64 Boxes that gymnasium warns about casting.
                warnings.simplefilter("ignore")
                pool = envpool.make_gymnasium(task, num_envs=n, batch_size=n, num_threads=threads, seed=0)
                space = pool.action_space
                pool.reset()
            act = np.zeros((n,) + space.shape, dtype=space.dtype)
            rate, us = timed(lambda pool=pool, act=act: pool.step(act), s, k)
            name = f"EnvPool {envpool.__version__} {task}, batched, {threads} threads"
            rows[f"ep{task}{n}"] = Row(name, n, rate * n, us, f"vec{n}")
            pool.close()


def numpy_rows(args, rows: dict[str, Row]) -> None:
    s, k = args.seconds, args.repeats
    sp = physical(ACTION)
    for n in [1, *args.sizes]:
        port = numpy_extensa.ExtensaNumpy(n, params={"pressure_sensor.noise_std_kpa": 0.0})
        acts = np.tile(sp, (n, 1))
        port.step(acts)
        rate, us = timed(lambda port=port, acts=acts: port.step(acts), s, k)
        ref = "sp1" if n == 1 else f"vec{n}"
        rows[f"np{n}"] = Row("NumPy port of the ExtenSA plant (benchmarks/numpy_extensa.py)", n, rate * n, us, ref)


def table(rows: dict[str, Row], markdown: bool) -> str:
    head = ["benchmark", "N", "env-steps/s", "µs per call", "softpneu ÷ this"]
    lines = []
    for r in rows.values():
        if r.rate is None:
            lines.append([r.name, str(r.n), "—", "—", r.note])
            continue
        ref = rows.get(r.ref) if r.ref else None
        ratio = f"{ref.rate / r.rate:,.2f}×" if ref and ref.rate else ""
        lines.append([r.name, str(r.n), f"{r.rate:,.0f}", f"{r.us_per_call:,.1f}", ratio])
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|---|---:|---:|---:|---|"]
        out += ["| " + " | ".join(x) + " |" for x in lines]
        return "\n".join(out)
    widths = [max(len(x[i]) for x in [head, *lines]) for i in range(len(head))]
    fmt = lambda xs: "  ".join(x.ljust(w) for x, w in zip(xs, widths))  # noqa: E731
    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *map(fmt, lines)])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=2.0, help="measuring time of each timing")
    ap.add_argument("--repeats", type=int, default=3, help="timings per row (the best is kept)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 1024], help="batch sizes of the batched rows")
    ap.add_argument("--quick", action="store_true", help="0.05 s, one timing, N = 8: a smoke run")
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    ap.add_argument(
        "--quiet-load", type=float, default=0.0, help="first wait (≤ 5 min) for the 1-min load to drop below this"
    )
    args = ap.parse_args(argv)
    if args.quick:
        args.seconds, args.repeats, args.sizes = 0.05, 1, [8]
    if args.quiet_load > 0:
        wait_for_quiet(args.quiet_load, 300)
    load0 = loadavg()
    rows: dict[str, Row] = {}
    softpneu_rows(args, rows)
    cartpole_rows(args, rows)
    mujoco_rows(args, rows)
    envpool_rows(args, rows)
    numpy_rows(args, rows)
    print(table(rows, args.markdown))
    print()
    cp = rows["cp1"].rate
    print(
        "Single env via gymnasium.make ÷ gymnasium CartPole-v1 (same wrappers): "
        + ", ".join(
            f"{label} {rows[k].rate / cp:.2f}×" for label, k in ((ENV_ID.split("/")[1], "sp1"), (BENCH, "spb1"))
        )
        + "."
    )
    for task in ("Hopper-v5", "HalfCheetah-v5"):
        mj = rows.get(f"mj{task}")
        if mj and mj.rate:
            print(
                f"Single env via gymnasium.make ÷ gymnasium {task}: steady {rows['sp1'].rate / mj.rate:.2f}×, first second {rows['sp1first'].rate / mj.rate:.2f}×."
            )
    n = args.sizes[-1]
    for task in ("Hopper-v4", "HalfCheetah-v4"):
        ep = rows.get(f"ep{task}{n}")
        if ep and ep.rate:
            print(
                f"Native vector env ÷ EnvPool {task} at N = {n}: steady {rows[f'vec{n}'].rate / ep.rate:.2f}×, "
                f"first second {rows[f'vec{n}first'].rate / ep.rate:.2f}×."
            )
    cpu = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    print(
        f"Machine: {cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy {np.__version__}, "
        f"gymnasium {gym.__version__}, softpneu {softpneu.__version__}. Best of {args.repeats} × {args.seconds} s per row; "
        f"load average before {load0}, after {loadavg()}."
    )


if __name__ == "__main__":
    main()
