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
# Multi-objective (issue 9): the SER-conditioned policy (3× the steps; it covers every w) and the paper's
# literal array of fixed-weight policies, W = {0, 0.25, 0.5, 0.75, 1}.
"$bin" train --agent ser --steps "$((3 * steps))" --seed 0 --quiet
"$bin" train --agent ser --steps "$((3 * steps))" --seed 1 --quiet
for w in 0.00 0.25 0.50 0.75 1.00; do
  "$bin" train --agent "ser-w$w" --steps "$steps" --seed 0 --out "models/ser-array/w$w" --quiet
done
