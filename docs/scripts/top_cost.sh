#!/usr/bin/env bash
# What `bench top` costs the loop: RUNS pairs of alternated runs of
# `bench pair --duration DUR --rate RATE`, one without and one with
# `bench top` attached (its terminal screen, in a pseudo-terminal of
# script(1), MODE=tui; or its line-a-second output, MODE=lines), the order
# of each pair swapped every time; prints each run's round-trip p50/p99 and
# misses (and the machine's 1-min load average, and bench top's own CPU
# time and wake-ups per second), then the medians side by side
# (docs/benchmarks.md, "5. What bench top costs the loop").
set -uo pipefail
B=${B:-target/release/bench}
RUNS=${RUNS:-3}
RATE=${RATE:-1000}
DUR=${DUR:-10}
MODE=${MODE:-tui}
out=$(mktemp -d)
H="$(dirname "$0")/observer_cost.py"  # the figures, shared with the other observer scripts
prefix="topcost-$$"

# One run; $1 = with|without, $2 = its index.
run() {
  local dir="$out/$1-$2" top=""
  # bench pair exits 1 when it misses a file, 0 or 1 on the budget: the
  # summary is what counts here.
  "$B" pair --prefix "$prefix" --rate "$RATE" --duration "$DUR" --json --out "$dir" >/dev/null 2>&1 &
  local pair=$!
  if [ "$1" = with ]; then
    # Joins the running loop (1 s in: past its start-up, so that the two
    # never race to create a service) and stays to its end.
    sleep 1
    if [ "$MODE" = tui ]; then
      script -qfc "stty cols 100 rows 30; exec $B top --prefix $prefix" /dev/null >/dev/null 2>&1 &
    else
      "$B" top --prefix "$prefix" >/dev/null 2>&1 &
    fi
    top=$!
  fi
  wait "$pair"
  local own="-"
  if [ -n "$top" ]; then
    # bench top's own CPU and wake-ups over its life (under script(1): its child).
    local tp
    tp=$(pgrep -P "$top" -x bench || echo "$top")
    own=$(python3 "$H" own "$tp")
    kill -INT "$top" 2>/dev/null
    wait "$top" 2>/dev/null
  fi
  python3 "$H" row "$dir/summary.json" "$1" "$2" "$own"
}

for i in $(seq 1 "$RUNS"); do
  if [ $((i % 2)) -eq 1 ]; then order="without with"; else order="with without"; fi
  for w in $order; do run "$w" "$i"; done
done | tee "$out/runs.txt"

python3 "$H" table "$out/runs.txt" "$RATE" "$DUR" "bench top as $MODE"
echo "runs in $out"
