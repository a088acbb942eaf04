#!/usr/bin/env bash
# Trains every shipped model with the committed trainer: the five agents of the paper at seed 0
# (models/AGENT) and seeds 1 and 2 of the MLP agents (models/AGENT-seedN) for the report's spread.
# 1,000,000 steps each, as the paper. Usage: bash scripts/train-all.sh [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1000000}
cargo build --release -p policy
# Train with a frozen copy of the binary, so rebuilding the workspace meanwhile cannot change the trainer.
bin=$(mktemp -d)/policy
cp target/release/policy "$bin"
for agent in dist-err baseline dist dist-err-u lstm; do
  "$bin" train --agent "$agent" --steps "$steps" --seed 0 --quiet
done
for seed in 1 2; do
  for agent in dist-err baseline dist dist-err-u; do
    "$bin" train --agent "$agent" --steps "$steps" --seed "$seed" --quiet
  done
done
