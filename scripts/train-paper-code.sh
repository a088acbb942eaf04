#!/usr/bin/env bash
# Trains the paper-code profile's agents with the committed trainer: the paper's five agents
# (baseline, dist, dist-err, dist-err-u, lstm) at seeds 0–4 into models/paper-code/AGENT (seed 0)
# and models/paper-code/AGENT-seedN, the paper's experiment as its code ran it (50 Hz, one env,
# 1,000,000 steps each), two runs at a time with a frozen binary: one lane trains three LSTM seeds
# (~15 min each here), the other the twenty MLP runs (~40 s each) and the last two LSTM seeds.
# Usage: bash scripts/train-paper-code.sh [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1000000}
. scripts/train-common.sh
one() { # one AGENT SEED
  "$bin" train --force --agent "$1" --profile paper-code --steps "$steps" --seed "$2" \
    --out "models/paper-code/$(seeded "$1" "$2")" --quiet
}
(
  for seed in 0 1 2; do one lstm "$seed"; done
) &
lane=$!
for seed in 0 1 2 3 4; do
  for agent in dist-err baseline dist dist-err-u; do one "$agent" "$seed"; done
done
for seed in 3 4; do one lstm "$seed"; done
wait "$lane"
