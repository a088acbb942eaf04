#!/usr/bin/env bash
# The whole test suite from a fresh clone: formatting, lints, Rust unit and end-to-end tests, and the
# Python tests (pymavlink, MAVSDK, MAVProxy, the marq package's Gymnasium envs and sweeps, Ray) in a
# venv built from pinned packages. Usage: bash scripts/test.sh [--busy]
#   --busy  the whole run beside two processes spinning on the cores (at this script's priority),
#           as on a loaded CI machine: every test must pass so. Run it for any change that touches
#           timing.
set -euo pipefail
cd "$(dirname "$0")/.."

busy=0
for arg in "$@"; do
  case "$arg" in
    --busy) busy=1 ;;
    -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "test.sh: unknown option $arg (the one option is --busy)" >&2; exit 2 ;;
  esac
done
if [ "$busy" = 1 ]; then
  spin() { while :; do :; done; }
  spin & spinner1=$!
  spin & spinner2=$!
  trap 'kill "$spinner1" "$spinner2" 2>/dev/null || true' EXIT
  echo "== busy: two spinning processes ($spinner1, $spinner2) for the whole run"
fi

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
  # MAVProxy without its GUI dependencies (opencv, vtk: ~1 GB), as docs/sources.md, "MAVLink": MAVProxy in tests found.
  .venv/bin/pip install --quiet --disable-pip-version-check --no-deps -r tests/python/requirements-nodeps.txt
  cargo build --release --bins
  echo "== the marq Python package (pip install ./python; maturin, the pinned backend, from the venv)"
  PATH="$PWD/.venv/bin:$PATH" .venv/bin/pip install --quiet --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./python
  .venv/bin/python -m pytest -q tests/python
fi
