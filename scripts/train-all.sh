#!/usr/bin/env bash
# Trains every shipped model with the committed trainer: the five agents of the paper at seed 0
# (models/AGENT), the learned-dynamics agent, and seeds 1 and 2 of the MLP agents (models/AGENT-seedN).
# 1,000,000 steps each, as the paper. Usage: bash scripts/train-all.sh [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1000000}
cargo build --release -p policy
# Train with a frozen copy of the binary, so rebuilding the workspace meanwhile cannot change the trainer.
bin=$(mktemp -d)/policy
cp target/release/policy "$bin"
MARQ_GIT_COMMIT=$(git rev-parse --short=12 HEAD)$(git diff --quiet HEAD -- . ':!models' || echo "-dirty")
export MARQ_GIT_COMMIT
# The learned ideal dynamics that dist-err-learned measures its action error against.
"$bin" fit-model --steps 20000 --seed 0 --out models/dynamics
for agent in dist-err baseline dist dist-err-u lstm dist-err-learned; do
  "$bin" train --agent "$agent" --steps "$steps" --seed 0 --quiet
done
for seed in 1 2; do
  for agent in dist-err baseline dist dist-err-u dist-err-learned; do
    "$bin" train --agent "$agent" --steps "$steps" --seed "$seed" --quiet
  done
done
# Multi-objective, with the same frozen binary.
MARQ_POLICY_BIN="$bin" bash scripts/train-ser.sh "$steps"
# The flight profile's planner (models/default), 3× the steps of one agent.
MARQ_POLICY_BIN="$bin" bash scripts/train-flight.sh "$((3 * steps))"
