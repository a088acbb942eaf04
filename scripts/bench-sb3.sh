#!/usr/bin/env bash
# stable-baselines3's PPO against marq's own trainer on the same env (dist-err's training env by
# default): env steps/s while training and the mean return of the last 100 training episodes after
# the same number of steps, same hyperparameters (SB3's defaults with 8 envs x 256 steps). Also
# checks the env with SB3's own env checker. Not part of CI: the venv is ~5.4 GB (PyPI's torch is
# the CUDA build) and 200,000 steps of SB3 take a few minutes on 2 cores.
#
# Usage: bash scripts/bench-sb3.sh [--steps N] [--agent A] [--seed S] [--json]
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${SB3_VENV:-target/sb3-venv}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install --quiet --disable-pip-version-check -r scripts/bench-sb3-requirements.txt >&2
# maturin, the build backend, is found on PATH.
PATH="$VENV/bin:$PATH" "$VENV/bin/pip" install --quiet --disable-pip-version-check --no-build-isolation ./python >&2
exec "$VENV/bin/python" scripts/bench_sb3.py "$@"
