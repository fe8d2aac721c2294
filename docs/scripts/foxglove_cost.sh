#!/usr/bin/env bash
# What `bench foxglove` costs the loop: RUNS pairs of alternated runs of
# `bench pair --duration DUR --rate RATE`, one without and one with
# `bench foxglove` serving it to a WebSocket client subscribed to every
# channel (tests/viewers/foxglove_client.py, under PY: the tests' viewers
# venv by default), the order of each pair swapped every time; prints each
# run's round-trip p50/p99 (EVERY=N: bench foxglove --every N) and misses (and the 1-min load average, and
# bench foxglove's own CPU time and wake-ups per second), then the medians
# side by side (docs/benchmarks.md, "11. What bench foxglove costs the loop").
set -uo pipefail
B=${B:-target/release/bench}
# The bench that serves (FOX=another build: two servers compared on one loop build).
FOX=${FOX:-$B}
PY=${PY:-target/py-viewers/bin/python}
RUNS=${RUNS:-3}
RATE=${RATE:-1000}
DUR=${DUR:-10}
out=$(mktemp -d)
H="$(dirname "$0")/observer_cost.py"  # the figures, shared with the other observer scripts
prefix="foxcost-$$"
port=${PORT:-18765}

# One run; $1 = with|without, $2 = its index.
run() {
  local dir="$out/$1-$2" fox=""
  "$B" pair --prefix "$prefix" --rate "$RATE" --duration "$DUR" --json --out "$dir" >/dev/null 2>&1 &
  local pair=$!
  if [ "$1" = with ]; then
    # Joins 1 s in (past the loop's start-up) with a client that reads to the end.
    sleep 1
    "$FOX" foxglove --prefix "$prefix" --port "$port" --every "${EVERY:-1}" --config "$dir/config.toml" >/dev/null 2>"$dir.fox.log" &
    fox=$!
    sleep 0.5
    # The client at nice 19 too, as anything beside a loop should run.
    nice -n 19 "$PY" tests/viewers/foxglove_client.py "ws://127.0.0.1:$port" --seconds $((DUR - 3)) --out "$dir.client.json" >/dev/null 2>&1 &
  fi
  local own="-"
  if [ -n "$fox" ]; then
    sleep $((DUR - 2))
    own=$(python3 "$H" own "$fox")
  fi
  wait "$pair"
  [ -n "$fox" ] && wait "$fox" 2>/dev/null
  python3 "$H" row "$dir/summary.json" "$1" "$2" "$own"
}

for i in $(seq 1 "$RUNS"); do
  if [ $((i % 2)) -eq 1 ]; then order="without with"; else order="with without"; fi
  for w in $order; do run "$w" "$i"; done
done | tee "$out/runs.txt"

python3 "$H" table "$out/runs.txt" "$RATE" "$DUR" "bench foxglove with one client"
echo "runs in $out"
