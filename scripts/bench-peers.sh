#!/usr/bin/env bash
# The peer benchmark: marq's physics and closed loop against PyBullet and gym-pybullet-drones
# (its explicit DYN model, and PyBullet + its DSL PID), timed in one run on this machine, with the
# ratios. Not part of CI: the venv is about 600 MB (pybullet 3.2.7 has wheels for the common
# Pythons; where none fits, pip builds it from source, several minutes the first time), and the
# timing takes about a minute (--seconds per peer figure, default 5, plus marq's own bench).
#
# gym-pybullet-drones is not on PyPI: it is pip-installed (no dependencies; they are pinned in
# scripts/bench-peers-requirements.txt) from its git repository at the commit below, or taken from
# a checkout given as GPD_SRC=/path (offline machines).
#
# Usage: bash scripts/bench-peers.sh [--seconds S] [--json] [--readme README.md]
# (--readme writes the table into the README between its peer-benchmark markers)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${PEERS_VENV:-target/peers-venv}
GPD_REPO=https://github.com/learnsyslab/gym-pybullet-drones
GPD_COMMIT=90b178aba69b09085dd70e7a1e88bb58ca00b4c9
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install --quiet --disable-pip-version-check -r scripts/bench-peers-requirements.txt >&2
if [ -n "${GPD_SRC:-}" ]; then
  export PYTHONPATH="$GPD_SRC${PYTHONPATH:+:$PYTHONPATH}"
elif ! "$VENV/bin/python" -c "import gym_pybullet_drones" 2>/dev/null; then
  "$VENV/bin/pip" install --quiet --disable-pip-version-check --no-deps "git+$GPD_REPO@$GPD_COMMIT" >&2
fi
cargo build --release -p policy >&2
exec "$VENV/bin/python" scripts/bench-peers.py --marq target/release/policy --gpd-commit "$GPD_COMMIT" "$@"
