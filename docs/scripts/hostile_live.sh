#!/usr/bin/env bash
# The loop beside hostile clients of `bench foxglove`: RUNS pairs of
# alternated runs of `bench pair --rt --duration DUR --rate RATE`, each
# served by `bench foxglove` to a real client that reads every channel
# (tests/viewers/foxglove_client.py, under PY), one run calm, the other
# with `bench hostile` going round its six attacks beside that client
# (each lasting attack EACH s); the order of each pair swapped every
# time. Prints each run's round-trip p50/p99 and misses, bench foxglove's
# own CPU, wake-ups and peak resident memory (VmHWM, kB), then the
# medians side by side (docs/reliability.md §12, "The live server against
# hostile clients"). Without root, set RT="" (no --rt).
set -uo pipefail
B=${B:-target/release/bench}
PY=${PY:-target/py-viewers/bin/python}
RUNS=${RUNS:-3}
RATE=${RATE:-1000}
DUR=${DUR:-12}
EACH=${EACH:-2}
RT=${RT---rt}
out=$(mktemp -d)
H="$(dirname "$0")/observer_cost.py"
prefix="hostile-$$"
port=${PORT:-18766}

# One run; $1 = without|with (hostile clients), $2 = its index.
run() {
  local dir="$out/$1-$2"
  "$B" pair --prefix "$prefix" --rate "$RATE" --duration "$DUR" $RT --json --out "$dir" >/dev/null 2>&1 &
  local pair=$!
  sleep 1
  "$B" foxglove --prefix "$prefix" --port "$port" --config "$dir/config.toml" >/dev/null 2>"$dir.fox.log" &
  local fox=$!
  sleep 0.5
  nice -n 19 "$PY" tests/viewers/foxglove_client.py "ws://127.0.0.1:$port" --seconds $((DUR - 3)) --out "$dir.client.json" >/dev/null 2>&1 &
  if [ "$1" = with ]; then
    sleep 0.5
    nice -n 19 "$B" hostile --server "127.0.0.1:$port" --each "$EACH" --duration $((DUR - 5)) >/dev/null 2>"$dir.hostile.log" &
  fi
  sleep $((DUR - 3))
  local own hwm
  own=$(python3 "$H" own "$fox")
  hwm=$(awk '/^VmHWM/ {print $2}' "/proc/$fox/status")
  wait "$pair"
  wait "$fox" 2>/dev/null
  wait
  python3 "$H" row "$dir/summary.json" "$1" "$2" "$own,${hwm}kB"
}

for i in $(seq 1 "$RUNS"); do
  if [ $((i % 2)) -eq 1 ]; then order="without with"; else order="with without"; fi
  for w in $order; do run "$w" "$i"; done
done | tee "$out/runs.txt"

python3 "$H" table "$out/runs.txt" "$RATE" "$DUR" "hostile clients beside a real one"
grep -h "turned away\|cut off" "$out"/with-*.fox.log
echo "runs in $out"
