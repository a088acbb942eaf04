#!/usr/bin/env bash
# The whole test suite from a fresh clone: formatting, lints, Rust unit and end-to-end tests, and the
# Python tests (pymavlink, MAVSDK, MAVProxy, the marq package's Gymnasium envs and sweeps, Ray) in a
# venv built from pinned packages. Usage: bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --release -- -D warnings
echo "== cargo test (release: the tests fly the physics and PPO for real)"
cargo test --workspace --release

if [ -f gcs-scripts/requirements.txt ] && [ -d tests/python ]; then
  echo "== python venv (pinned) and pytest"
  [ -x .venv/bin/python ] || python3 -m venv .venv
  .venv/bin/pip install --quiet --disable-pip-version-check -r gcs-scripts/requirements.txt -r tests/python/requirements.txt -r tests/python/requirements-marq.txt
  # MAVProxy without its GUI dependencies (opencv, vtk: ~1 GB), as reference/mavlink.md §6 found.
  .venv/bin/pip install --quiet --disable-pip-version-check --no-deps -r tests/python/requirements-nodeps.txt
  cargo build --release --bins
  echo "== the marq Python package (pip install ./python; maturin, the pinned backend, from the venv)"
  PATH="$PWD/.venv/bin:$PATH" .venv/bin/pip install --quiet --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./python
  .venv/bin/python -m pytest -q tests/python
fi
