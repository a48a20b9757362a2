#!/usr/bin/env bash
# Every test softpneu has: Rust formatting, lints, unit/integration/property/doc tests; then the
# Python package built from source into a fresh virtual environment (.venv) and its test suite
# (the .pyi stub against the compiled module, gymnasium's check_env on every id, determinism,
# vector env, pickling, errors, Ctrl-C, rendering, the README quick start, sweeps, and the Ray
# backend on a local cluster of 2 CPUs). Needs the Rust
# toolchain and Python ≥ 3.9 with venv; everything else comes from crates.io and PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy -D warnings (core, output, CLI, bindings)"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo doc -D warnings (core, output, bindings: every intra-doc link resolves)"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --workspace --lib --locked --quiet
echo "== cargo test"
# Property tests draw from a fixed seed here, so that a run is reproducible and CI cannot turn red
# by chance; set PROPTEST_RNG_SEED to explore others (the opt-in soaks draw fresh cases).
export PROPTEST_RNG_SEED=${PROPTEST_RNG_SEED:-20261215}
cargo test --release --locked
echo "== determinism: a debug and a release build give bit-identical rollouts"
cargo run -q --locked -p softpneu --example digest > target/digest-debug.txt
cargo run -q --locked --release -p softpneu --example digest > target/digest-release.txt
diff target/digest-debug.txt target/digest-release.txt && echo "debug and release digests agree"
echo "== determinism: the portable, AVX2 and AVX-512 builds of the kernels give the same bits (those this CPU has)"
for isa in portable avx2; do
  SOFTPNEU_ISA=$isa cargo run -q --locked --release -p softpneu --example digest > "target/digest-$isa.txt"
  diff "target/digest-$isa.txt" target/digest-release.txt
done
echo "the portable and AVX2 kernels agree with the widest this CPU has"

echo "== Python: venv, package built from source, linters, tests"
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
# Ray: the backend="ray" of evaluate/compare/sweep, tested on a local 2-CPU cluster (test_ray.py).
.venv/bin/python -m pip install --quiet "maturin>=1.5,<2" "numpy>=1.23" "gymnasium>=1.0" "pytest>=7" "pillow>=9" "ruff>=0.5" "mypy>=1.10" "hypothesis>=6" "ray>=2.40,<3"
.venv/bin/python -m pip install --quiet ./bindings/python
.venv/bin/ruff check bindings/python tests/python
.venv/bin/ruff format --check bindings/python tests/python
echo "== Python: mypy --strict on the package (bindings/python/pyproject.toml)"
(cd bindings/python && ../../.venv/bin/python -m mypy)
echo "== Python: the type stub (_softpneu.pyi) matches the compiled module"
.venv/bin/python -m pytest tests/python/test_stub.py -q
.venv/bin/python -m pytest tests/python -q --ignore=tests/python/test_stub.py
