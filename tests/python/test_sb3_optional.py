"""softpneu imports without Stable-Baselines3, torch or Ray, and softpneu.sb3 says what it needs
where SB3 is missing (the adapter itself is tested by the opt-in suite, tests/run_rl.sh)."""

import subprocess
import sys


def run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


def test_importing_softpneu_imports_no_rl_library():
    out = run(
        "import sys, softpneu, softpneu.evaluation, softpneu.vector\n"
        "print(sorted(m for m in ('stable_baselines3', 'torch', 'ray') if m in sys.modules))"
    )
    assert out == "[]"


def test_softpneu_sb3_without_sb3_raises_an_import_error_naming_the_package():
    out = run(
        "import sys\n"
        "sys.modules['stable_baselines3'] = None  # as if it were not installed\n"
        "import softpneu\n"
        "try:\n"
        "    import softpneu.sb3\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    assert "softpneu.sb3 needs Stable-Baselines3" in out and "pip install stable-baselines3" in out
