#!/usr/bin/env bash
# The MuJoCo plant against the Python RK4 plant in real time, alternated:
# ROUNDS rounds of a DUR-second run of each under controller-proc at RATE,
# the order swapped each round; prints each run's summary line (misses by
# cause, round trip, the physics' own time a period). PY: a Python with
# examples/mujoco/requirements.txt (it has iceoryx2 too).
set -uo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
PY=${PY:-target/py-mujoco/bin/python}
RATE=${RATE:-1000}
DUR=${DUR:-10}
ROUNDS=${ROUNDS:-2}
out=$(mktemp -d)
"$B/bench" config --mjcf --rate "$RATE" > "$out/arm.xml"
one() {
  local p="mjvs-$$-$1-$2"
  "$B/controller-proc" --rate "$RATE" --duration "$DUR" --prefix "$p" --out "$out/$p" 2>/dev/null &
  if [ "$1" = mujoco ]; then
    "$PY" examples/mujoco/plant.py --model "$out/arm.xml" --rate "$RATE" --duration "$DUR" --prefix "$p"
  else
    "$PY" examples/python/plant.py --rate "$RATE" --duration "$DUR" --prefix "$p"
  fi
  wait
}
for r in $(seq 1 "$ROUNDS"); do
  if [ $((r % 2)) = 1 ]; then order="python mujoco"; else order="mujoco python"; fi
  for which in $order; do echo "== round $r: $which"; one "$which" "$r"; done
done
