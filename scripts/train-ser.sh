#!/usr/bin/env bash
# Trains the multi-objective models with the committed trainer: the SER-conditioned policy
# at seeds 0, 1, 2 (2.5× the steps of one agent, policy::train_cost::ser_steps: one network covers every w; models/ser is the
# autopilot's default) and the paper's literal array of fixed-weight policies, W = {0, 0.25, 0.5,
# 0.75, 1} at seeds 0 (models/ser-array/wW) and 1 (models/ser-array-seed1/wW), two runs at a time.
# Then `policy pareto` evaluates them.
# Usage: bash scripts/train-ser.sh [STEPS]   (STEPS per single-objective agent, 1,000,000)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1000000}
. scripts/train-common.sh
array() { # array SEED WEIGHTS...: the fixed-weight members of one seed
  local seed=$1 dir=models/ser-array
  shift
  [ "$seed" = 0 ] || dir=models/ser-array-seed$seed
  for w in "$@"; do
    "$bin" train --force --agent "ser-w$w" --steps "$steps" --seed "$seed" --out "$dir/w$w" --quiet
  done
}
ser() { # ser SEED: the preference-conditioned policy
  "$bin" train --force --agent ser --steps "$((5 * steps / 2))" --seed "$1" --out "models/$(seeded ser "$1")" --quiet
}
(
  ser 0
  ser 2
  array 1 0.00 0.50 1.00
) &
lane=$!
ser 1
array 0 0.00 0.25 0.50 0.75 1.00
array 1 0.25 0.75
wait "$lane"
"$bin" pareto
