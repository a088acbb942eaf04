#!/usr/bin/env bash
# Trains the flight profile's planner (the product's default, models/default → models/flight) with
# the committed trainer: the preference-conditioned planner on the flight task, a residual on the
# trajectory follower, seeds 0 (models/flight), 1 and 2 (models/flight-seed1, -seed2, for the
# spread), two runs at a time with a frozen binary. Then `policy arrival` flies them beside the
# classical planners they correct and the p-controller.
# Usage: bash scripts/train-flight.sh [STEPS]   (6,000,000 by default; 5-8 min a run with two at once
# on this 2-core machine)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-6000000}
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
"$bin" arrival --policy models/flight --policy models/flight-seed1 --policy models/flight-seed2 \
  --policy follower:cruise=3,accel=6,jerk=40 --policy p-controller
