#!/usr/bin/env bash
# Trains the flight profile's planner (the product's default, models/default → models/flight) with
# the committed trainer: the preference-conditioned residual planner on the flight task, seeds 0
# (models/flight), 1 and 2 (models/flight-seed1, -seed2, for the spread), two runs at a time with a
# frozen binary. Then `policy arrival` flies them.
# Usage: bash scripts/train-flight.sh [STEPS]   (3,000,000 by default; ~2 min a run on one core)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-3000000}
. scripts/train-common.sh
flight() { # flight SEED
  "$bin" train --force --agent ser --profile flight --steps "$steps" --seed "$1" --out "models/$(seeded flight "$1")" --quiet
}
(
  flight 0
  flight 2
) &
lane=$!
flight 1
wait "$lane"
"$bin" arrival --policy models/flight --policy models/flight-seed1 --policy models/flight-seed2 --policy p-controller
