#!/usr/bin/env bash
# Trains every shipped model with the committed trainer: the physical profile's five agents of the
# paper and the learned-dynamics agent at seeds 0, 1 and 2 (models/AGENT, models/AGENT-seedN), the
# paper-code profile's five agents at seeds 0–4 (models/paper-code/, scripts/train-paper-code.sh),
# the multi-objective models (scripts/train-ser.sh) and the flight profile's planner
# (scripts/train-flight.sh). 1,000,000 steps per agent, as the paper.
# Usage: bash scripts/train-all.sh [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1000000}
# Train with a frozen copy of the binary, so rebuilding the workspace meanwhile cannot change the trainer.
. scripts/train-common.sh
# The learned ideal dynamics that dist-err-learned measures its action error against.
"$bin" fit-model --steps 20000 --seed 0 --out models/dynamics
for seed in 0 1 2; do
  for agent in dist-err baseline dist dist-err-u lstm dist-err-learned; do
    "$bin" train --force --agent "$agent" --steps "$steps" --seed "$seed" --out "models/$(seeded "$agent" "$seed")" --quiet
  done
done
# The paper's experiment as its code ran it, with the same frozen binary.
MARQ_POLICY_BIN="$bin" bash scripts/train-paper-code.sh "$steps"
# Multi-objective, with the same frozen binary.
MARQ_POLICY_BIN="$bin" bash scripts/train-ser.sh "$steps"
# The flight profile's planner (models/default), 3× the steps of one agent.
MARQ_POLICY_BIN="$bin" bash scripts/train-flight.sh "$((3 * steps))"
