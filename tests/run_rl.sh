#!/usr/bin/env bash
# The opt-in suite: the reinforcement-learning tests (tests/rl/), softpneu's Stable-Baselines3 adapter
# against SB3's DummyVecEnv and checker, a VecNormalize-trained agent through softpneu.compare,
# RLlib PPO on the new API stack through the native vector env (every registered id), and
# examples/train.py at a tiny budget. Needs what tests/run_all.sh needs, and brings the rest:
# it creates its own virtual environment (.venv-rl), installs softpneu from source and torch,
# stable-baselines3 and ray[rllib] from PyPI (a few GB the first time, torch's CUDA libraries
# included), then runs the tests (31 tests; 3 to 10 minutes on a shared 2-core machine with
# training runs going beside them; the installs are quick once .venv-rl has them); then the
# fit's coverage soak (env/tests/fit_coverage.rs, ignored in the main suite).
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
if [ ! -x .venv-rl/bin/python ]; then
  "$PY" -m venv .venv-rl
fi
echo "== .venv-rl: torch, stable-baselines3, ray[rllib] from PyPI; softpneu built from source"
.venv-rl/bin/python -m pip install --quiet --upgrade pip
.venv-rl/bin/python -m pip install --quiet "maturin>=1.5,<2" "numpy>=1.23" "gymnasium>=1.0" "pytest>=7" "pillow>=9" \
  "matplotlib>=3.5" "torch>=2.2" "stable-baselines3>=2.3" "ray[rllib]>=2.40"
.venv-rl/bin/python -m pip install --quiet ./bindings/python
echo "== versions"
.venv-rl/bin/python -c "import importlib.metadata as m; print(', '.join(f'{p} {m.version(p)}' for p in ('softpneu', 'torch', 'stable-baselines3', 'ray', 'gymnasium')))"
echo "== tests/rl"
.venv-rl/bin/python -m pytest tests/rl -q "$@"
echo "== the fit's coverage soak (env/tests/fit_coverage.rs, 60 rigs per case; about 45 minutes)"
cargo test --release -q --test fit_coverage -- --ignored --nocapture --test-threads 1
