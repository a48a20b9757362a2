#!/usr/bin/env bash
# Reproduces every figure in benchmarks/README.md on this machine: waits for a quiet machine
# (1-min load < ${QUIET_LOAD:-0.5}, at most 10 min), builds the timing and memory examples,
# runs the criterion benches, then the peer table and the memory table (Markdown on stdout).
# Needs .venv built by tests/run_all.sh (EnvPool and gymnasium's MuJoCo envs optional:
# `.venv/bin/pip install envpool mujoco imageio`).
set -euo pipefail
cd "$(dirname "$0")/.."
limit=${QUIET_LOAD:-0.5}
for _ in $(seq 120); do
  awk -v l="$limit" '{ exit !($1 < l) }' /proc/loadavg && break
  sleep 5
done
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
cargo build --release --locked -p softpneu --example step_timing --example footprint
cargo bench --locked -p softpneu --bench extensa -- --noplot
cargo bench --locked -p softpneu --bench pneumatics -- --noplot
.venv/bin/python benchmarks/peers.py --markdown
.venv/bin/python benchmarks/memory.py --markdown
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
