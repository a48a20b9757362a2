"""softpneu.fit: the same numbers as `softpneu fit` on the same logs, typed errors for bad logs."""

from __future__ import annotations

import json
import pathlib
import subprocess

import pytest
import softpneu
from softpneu.exceptions import LogError, UnknownArgumentChoiceError

try:
    import tomllib
except ImportError:  # Python < 3.11
    tomllib = pytest.importorskip("tomli")

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "fit" / "extensa_valves.toml"
CLI = ROOT / "target" / "release" / "softpneu"
SHORT = ["program.duration_s=1.0"]
PARAMS = ["tube.length_m=0.5..5", "arm.damping_n_s_m=0.1..20"]


def cli(*args):
    if not CLI.exists():
        pytest.skip("needs the release CLI (`cargo build --release`, which tests/run_all.sh runs first)")
    subprocess.run([str(CLI), *map(str, args)], check=True, capture_output=True)


@pytest.fixture(scope="module")
def rig_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("rig")
    sets = [a for s in [*SHORT, "tube.length_m=3.0", "arm.damping_n_s_m=2.5"] for a in ("--set", s)]
    cli("run", EXAMPLE, "--quiet", "--seed", 2, "--out", out, *sets)
    return out / "extensa_valves.csv"


def test_python_and_cli_give_the_same_numbers(rig_log, tmp_path):
    args = [a for p in PARAMS for a in ("--param", p)] + [a for s in SHORT for a in ("--set", s)]
    cli("fit", EXAMPLE, "--log", rig_log, "--out", tmp_path, "--starts", 2, "--seed", 3, *args)
    from_cli = json.loads((tmp_path / "fit.json").read_text())
    r = softpneu.fit(EXAMPLE, [rig_log], PARAMS, overrides=SHORT, starts=2, seed=3)
    for key in ["params", "correlation", "signals", "cost_before", "cost_after", "sigma2", "starts", "warnings"]:
        assert r[key] == from_cli[key], key
    tube = r["params"]["tube.length_m"]
    # The fit moved to the truth: within four standard errors (a single 95 % interval misses one
    # log in twenty; tests/fit.rs holds the intervals' coverage over several rigs).
    assert len(tube["ci95"]) == 2 and abs(tube["value"] - 3.0) < 4.0 * tube["std"], tube
    fitted = tomllib.loads(r["fitted_toml"])
    assert fitted["tube"]["length_m"] == tube["value"]
    assert fitted["arm"]["damping_n_s_m"] == r["params"]["arm.damping_n_s_m"]["value"]


def test_a_bad_log_is_a_log_error_naming_file_column_and_row(rig_log, tmp_path):
    lines = rig_log.read_text().splitlines()
    header = lines[0].split(",")
    k = header.index("wire_length_m")
    cells = lines[4].split(",")
    cells[k] = "NaN"
    lines[4] = ",".join(cells)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError) as info:
        softpneu.fit(EXAMPLE, [bad], PARAMS, overrides=SHORT)
    e = info.value
    assert (e.file, e.column, e.row) == (str(bad), "wire_length_m", 4), (e.file, e.column, e.row)
    assert isinstance(e, ValueError) and "row 4" in str(e)
    with pytest.raises(UnknownArgumentChoiceError):
        softpneu.fit(EXAMPLE, [rig_log], ["no.such_field"], overrides=SHORT)


def test_an_npz_log_written_by_numpy_fits_as_its_csv(rig_log, tmp_path):
    import numpy as np

    header = rig_log.read_text().splitlines()[0].split(",")
    table = np.genfromtxt(rig_log, delimiter=",", skip_header=1)
    npz = tmp_path / "rig.npz"
    np.savez(npz, **{name: table[:, k] for k, name in enumerate(header)})
    from_csv = softpneu.fit(EXAMPLE, [rig_log], PARAMS, overrides=SHORT)
    from_npz = softpneu.fit(EXAMPLE, [npz], PARAMS, overrides=SHORT)
    assert from_npz["params"] == from_csv["params"]


# A fit that would take minutes (20 starts on the full 3 s log), interrupted a second in.
FIT_CHILD = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)  # never inherited as ignored
import softpneu

print("started", flush=True)
try:
    softpneu.fit(sys.argv[1], [sys.argv[2]], ["tube.length_m=0.5..5", "arm.damping_n_s_m=0.1..20"], starts=20)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", time.time(), flush=True)
"""


def test_ctrl_c_stops_a_fit_within_a_second(tmp_path):
    import signal
    import sys
    import time

    out = tmp_path / "rig"
    cli("run", EXAMPLE, "--quiet", "--seed", 2, "--out", out)
    child = subprocess.Popen(
        [sys.executable, "-c", FIT_CHILD, str(EXAMPLE), str(out / "extensa_valves.csv")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "started"
        time.sleep(1.5)
        sent = time.time()
        child.send_signal(signal.SIGINT)
        stdout, stderr = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode == 0, stderr
    line = stdout.splitlines()[0]
    assert line.startswith("interrupted"), stdout + stderr
    latency = float(line.split()[1]) - sent
    assert latency < 1.0, f"KeyboardInterrupt {latency:.2f} s after SIGINT"


BENCH = ROOT / "scenarios" / "pneumatic_demo.toml"


def test_a_closed_loop_log_replays_on_its_valve_log_or_averaged_without_it(tmp_path):
    out = tmp_path / "rig"
    cli(
        "run",
        BENCH,
        "--quiet",
        "--seed",
        5,
        "--out",
        out,
        "--set",
        "program.duration_s=2",
        "--set",
        "tube.length_m=3.0",
    )
    log = out / "pneumatic_demo.csv"
    assert (out / "pneumatic_demo.valves.csv").exists()
    r = softpneu.fit(BENCH, [log], ["tube.length_m=0.5..6"])
    assert r["replay"] == {"mode": "commanded", "noise_samples": 0, "commanded_logs": 1}
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "pneumatic_demo.csv").write_text(log.read_text())
    r = softpneu.fit(BENCH, [bare / "pneumatic_demo.csv"], ["tube.length_m=0.5..6"], noise_samples=2)
    assert r["replay"] == {"mode": "averaged", "noise_samples": 2, "commanded_logs": 0}
    assert set(r["diagnostics"]) == {
        "residual_autocorrelation",
        "basins",
        "curvature_ratio",
        "realisation_spread",
        "refits",
    }
    spread = r["diagnostics"]["realisation_spread"]
    assert spread["realisations"] == 64 and spread["widening"]["tube.length_m"] >= 1.0, spread
    # The averaged replay's value is the mean of the fit and its 3 refits.
    tubes = [x["tube.length_m"] for x in r["diagnostics"]["refits"]]
    assert len(tubes) == 4 and r["params"]["tube.length_m"]["value"] == pytest.approx(sum(tubes) / 4, rel=1e-12)
    r = softpneu.fit(BENCH, [bare / "pneumatic_demo.csv"], ["tube.length_m=0.5..6"], noise_samples=0)
    assert r["replay"]["mode"] == "noise-free"
    assert any("replayed noise-free" in w for w in r["warnings"]), r["warnings"]
    assert r["diagnostics"]["refits"] == []
    with pytest.raises(softpneu.exceptions.ArgumentError, match="deterministic"):
        softpneu.fit(BENCH, [log], ["tube.length_m=0.5..6"], refits=2)


@pytest.mark.parametrize("bad", [-1, 2.5, 1025, True])
def test_noise_samples_must_be_an_integer_in_range(rig_log, bad):
    with pytest.raises(softpneu.exceptions.SoftpneuError, match="noise_samples"):
        softpneu.fit(EXAMPLE, [rig_log], PARAMS, overrides=SHORT, noise_samples=bad)


@pytest.mark.parametrize("bad", [-1, 2.5, 65, True])
def test_refits_must_be_an_integer_in_range(rig_log, bad):
    with pytest.raises(softpneu.exceptions.SoftpneuError, match="refits"):
        softpneu.fit(EXAMPLE, [rig_log], PARAMS, overrides=SHORT, refits=bad)
