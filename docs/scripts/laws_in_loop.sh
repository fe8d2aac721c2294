#!/usr/bin/env bash
# Every law's tuned gains in the real loop (issue 41, item 4): bench pair
# at each of RATES, the laws alternated within each round
# (docs/scripts/wait_rounds.sh), so the VM's drift hits them all alike.
# The compute leg is the controller's work between the sample's arrival
# and the torque's send, the law's output() in it; the law's advance()
# runs after the send. Prints each run and the medians per law.
#   ROUNDS=3 DUR=10 RATES="1000 10000" docs/scripts/laws_in_loop.sh
#   LAWS="paper pd-gravity" docs/scripts/laws_in_loop.sh --rt
# Extra arguments go to every run.
set -euo pipefail
D=${D:-docs}
LAWS=${LAWS:-paper paper-frozen-gains paper-no-sliding pd-gravity lqg adrc singular-perturbation}
variants=()
for law in $LAWS; do
  variants+=("--config $D/tuned-$law.toml $*")
done
for rate in ${RATES:-1000 10000}; do
  echo "== $rate Hz"
  RATE=$rate ROUNDS=${ROUNDS:-3} DUR=${DUR:-10} "$(dirname "$0")/wait_rounds.sh" "${variants[@]}"
done
